/* posix port: the queue of frames received from the bus, waiting for lloc_hal_can_recv. Both CAN
 * backends fill it (can_slcan.c from the slcan host's lines, can_socketcan.c from the socket); in
 * its own file so that the two call it and never each other back. */
#include "posix_port.h"

#define PRV_RXQ 256u  /* received frames waiting for lloc_hal_can_recv */

static lloc_hal_can_frame_t prv_q[PRV_RXQ];
static size_t prv_q_head;
static size_t prv_q_count;
static uint32_t prv_q_dropped;

bool lloc_posix_can_rx_push(const lloc_hal_can_frame_t *f)
{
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
