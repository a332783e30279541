/* posix port: the queue of frames received from the bus, waiting for lloc_hal_can_recv. Both CAN
 * backends fill it (can_slcan.c from the slcan host's lines, can_socketcan.c from the socket); in
 * its own file so that the two call it and never each other back. */
#include "posix_port.h"

#define PRV_RXQ 256u  /* received frames waiting for lloc_hal_can_recv */

static lloc_hal_can_frame_t prv_q[PRV_RXQ];
static size_t prv_q_head;
static size_t prv_q_count;
static uint32_t prv_q_dropped;
static uint16_t prv_filter[LLOC_HAL_CAN_FILTER_MAX];
static size_t prv_filter_n;    /* 0 until lloc_hal_can_set_filter: nothing is received */
static uint32_t prv_filtered;  /* frames whose id is not in the list */

void lloc_posix_can_rx_set_filter(const uint16_t *ids, size_t n)
{
    size_t i = 0u;
    for (; i < n && i < LLOC_HAL_CAN_FILTER_MAX; i++) {  /* n checked by lloc_hal_can_set_filter */
        prv_filter[i] = ids[i];
    }
    prv_filter_n = i;
}

static bool prv_accepted(uint32_t id)
{
    for (size_t i = 0u; i < prv_filter_n; i++) {
        if (id == prv_filter[i]) {  /* an extended id (LLOC_HAL_CAN_EFF set) never equals one */
            return true;
        }
    }
    return false;
}

bool lloc_posix_can_rx_push(const lloc_hal_can_frame_t *f)
{
    if (!prv_accepted(f->id)) {
        prv_filtered++;
        return true;  /* not for this firmware: counted, not a queue overrun */
    }
    if (prv_q_count >= PRV_RXQ) {
        prv_q_dropped++;
        return false;
    }
    prv_q[(prv_q_head + prv_q_count) % PRV_RXQ] = *f;
    prv_q_count++;
    return true;
}

bool lloc_posix_can_rx_pop(lloc_hal_can_frame_t *f)
{
    if (prv_q_count == 0u) {
        return false;
    }
    *f = prv_q[prv_q_head];
    prv_q_head = (prv_q_head + 1u) % PRV_RXQ;
    prv_q_count--;
    return true;
}

uint32_t lloc_posix_can_rx_dropped(void) { return prv_q_dropped; }

uint32_t lloc_posix_can_rx_filtered(void) { return prv_filtered; }
