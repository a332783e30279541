/* posix port: the HAL CAN. The firmware plays the slcan ADAPTER on a tty/pty (the host, e.g.
 * python-can's slcan interface, is the other end), or uses an AF_CAN socket (can_socketcan.c).
 *
 * slcan direction: frames the host transmits (t/T lines, answered z/Z) are frames the firmware
 * receives from the bus; frames the firmware sends are sent to the host as t/T lines, as an
 * adapter forwards what it receives. While the host has not opened the channel (O/L), there is no
 * bus: lloc_hal_can_send answers LLOC_ERR_IO.
 *
 * Receive filter (lloc_hal_can_set_filter, the app's list): applied in software by the receive
 * queue (can_rxq.c), to frames from either transport, as the STM32 ports' bxCAN filters do in hardware: only data frames with
 * a listed 11-bit id reach lloc_hal_can_recv, none before the list is set; the rest is counted
 * (the exit log's "filtered"). */
#include "posix_port.h"

#include <stdio.h>
#include <string.h>

#include "slcan.h"

static lloc_posix_can_mode_t prv_mode;
static lloc_posix_chan_t prv_chan;
static char prv_what[LLOC_POSIX_PATH_MAX + 16u];
static lloc_slcan_rx_t prv_rx;
static lloc_slcan_adapter_t prv_ad;
static const lloc_slcan_adapter_cfg_t prv_ad_cfg = {
    .version = "1006",   /* hw 1.0, sw 0.6 (python-can's get_version: hw 10, sw 6) */
    .fw_version = "0600",
    .serial = "LL01",
};

static uint32_t prv_rtr_ignored;  /* remote frames from the host: the HAL frame has no RTR bit */
static uint32_t prv_tx_frames;

lloc_posix_can_mode_t lloc_posix_can_mode(void) { return prv_mode; }

lloc_posix_chan_t *lloc_posix_can_chan(void) { return prv_mode == LLOC_POSIX_CAN_SLCAN ? &prv_chan : NULL; }

uint32_t lloc_posix_can_take_tx_frames(void)
{
    const uint32_t n = prv_tx_frames;
    prv_tx_frames = 0u;
    return n;
}

lloc_status_t lloc_hal_can_set_filter(const uint16_t *ids, size_t n)
{
    if (!lloc_hal_can_filter_ok(ids, n)) {
        return LLOC_ERR_ARG;
    }
    lloc_posix_can_rx_set_filter(ids, n);
    return prv_mode == LLOC_POSIX_CAN_NONE ? LLOC_ERR_IO : LLOC_OK;  /* no --can: no bus */
}

static void prv_reply(const char *s, size_t n)
{
    if (lloc_posix_ring_put(&prv_chan.tx, (const uint8_t *)s, n) != n) {
        prv_ad.status_flags |= LLOC_SLCAN_F_TX_FULL;
    }
}

void lloc_posix_slcan_sink(void *ctx, const uint8_t *p, size_t n)
{
    (void)ctx;
    for (size_t i = 0u; i < n; i++) {
        const lloc_status_t st = lloc_slcan_rx_byte(&prv_rx, p[i]);
        char reply[LLOC_SLCAN_MAX_ENCODED];
        size_t len = 0u;
        if (st == LLOC_NEED_MORE) {
            continue;
        }
        if (st == LLOC_FRAME_READY) {
            bool to_bus = false;
            if (lloc_slcan_adapter_handle(&prv_ad, &prv_rx.cmd, reply, sizeof(reply), &len, &to_bus) != LLOC_OK) {
                continue;
            }
            if (to_bus) {
                const lloc_slcan_frame_t *sf = &prv_rx.cmd.frame;
                if (sf->rtr) {
                    prv_rtr_ignored++;
                } else {
                    lloc_hal_can_frame_t f;
                    memset(&f, 0, sizeof(f));
                    f.id = sf->id | (sf->ext ? LLOC_HAL_CAN_EFF : 0u);
                    f.dlc = sf->dlc;
                    memcpy(f.data, sf->data, sizeof(f.data));
                    if (!lloc_posix_can_rx_push(&f)) {
                        prv_ad.status_flags |= (uint8_t)(LLOC_SLCAN_F_OVERRUN | LLOC_SLCAN_F_RX_FULL);
                    }
                }
            }
        } else if (lloc_slcan_adapter_reject(&prv_ad, reply, sizeof(reply), &len) != LLOC_OK) {
            continue;
        }
        prv_reply(reply, len);
    }
}

bool lloc_posix_can_open(const char *spec, char *err, size_t errlen)
{
    (void)snprintf(prv_what, sizeof(prv_what), "--can %s", spec);
    lloc_posix_chan_init(&prv_chan, prv_what);
    lloc_slcan_rx_init(&prv_rx);
    if (lloc_slcan_adapter_init(&prv_ad, &prv_ad_cfg) != LLOC_OK) {
        (void)snprintf(err, errlen, "%s: slcan adapter init failed", prv_what);
        return false;
    }
    if (strncmp(spec, "slcan:", 6) == 0 && spec[6] != '\0') {
        if (!lloc_posix_chan_open_path(&prv_chan, spec + 6, err, errlen)) {
            return false;
        }
        prv_mode = LLOC_POSIX_CAN_SLCAN;
        return true;
    }
    if (strncmp(spec, "slcan-pty:", 10) == 0 && spec[10] != '\0') {
        if (!lloc_posix_chan_open_pty(&prv_chan, spec + 10, err, errlen)) {
            return false;
        }
        prv_mode = LLOC_POSIX_CAN_SLCAN;
        return true;
    }
    if (strncmp(spec, "socketcan:", 10) == 0 && spec[10] != '\0') {
        if (!lloc_posix_socketcan_open(spec + 10, err, errlen)) {
            return false;
        }
        prv_mode = LLOC_POSIX_CAN_SOCKETCAN;
        return true;
    }
    (void)snprintf(err, errlen, "%s: expected slcan:PATH, slcan-pty:LINK or socketcan:IFACE", prv_what);
    return false;
}

void lloc_posix_can_close(void)
{
    if (prv_mode == LLOC_POSIX_CAN_SLCAN) {
        lloc_posix_chan_close(&prv_chan);
    } else if (prv_mode == LLOC_POSIX_CAN_SOCKETCAN) {
        lloc_posix_socketcan_close();
    }
    prv_mode = LLOC_POSIX_CAN_NONE;
}

void lloc_posix_can_log_stats(void)
{
    if (prv_mode == LLOC_POSIX_CAN_NONE) {
        return;
    }
    const uint32_t dropped = lloc_posix_can_rx_dropped();
    const uint32_t filtered = lloc_posix_can_rx_filtered();
    if (dropped != 0u || prv_rtr_ignored != 0u || filtered != 0u) {
        lloc_posix_log("%s: %u received frames dropped (queue full), %u remote frames ignored, %u filtered "
                       "(an id the firmware does not consume)",
                       prv_what, dropped, prv_rtr_ignored, filtered);
    }
    if (prv_mode == LLOC_POSIX_CAN_SLCAN && (prv_rx.cnt.bad != 0u || prv_rx.cnt.too_long != 0u)) {
        lloc_posix_log("%s: slcan lines refused: %u malformed, %u too long; %u commands answered BEL", prv_what,
                       prv_rx.cnt.bad, prv_rx.cnt.too_long, prv_ad.cnt.cmd_errors);
    }
}

bool lloc_hal_can_recv(lloc_hal_can_frame_t *f)
{
    return f != NULL && lloc_posix_can_rx_pop(f);
}

lloc_status_t lloc_hal_can_send(const lloc_hal_can_frame_t *f)
{
    if (!lloc_hal_can_frame_ok(f)) {
        return LLOC_ERR_ARG;
    }
    const bool ext = (f->id & LLOC_HAL_CAN_EFF) != 0u;
    const uint32_t id = f->id & ~LLOC_HAL_CAN_EFF;
    if (prv_mode == LLOC_POSIX_CAN_SOCKETCAN) {
        const lloc_status_t st = lloc_posix_socketcan_send(f);
        if (st == LLOC_OK) {
            prv_tx_frames++;
        }
        return st;
    }
    if (prv_mode != LLOC_POSIX_CAN_SLCAN || !prv_ad.open) {
        return LLOC_ERR_IO;
    }
    lloc_slcan_frame_t sf;
    memset(&sf, 0, sizeof(sf));
    sf.id = id;
    sf.ext = ext;
    sf.dlc = f->dlc;
    memcpy(sf.data, f->data, sizeof(sf.data));
    char line[LLOC_SLCAN_MAX_ENCODED];
    size_t len = 0u;
    const uint32_t now_ms = (uint32_t)((lloc_hal_time_us() / 1000u) % LLOC_SLCAN_TS_MOD_MS);
    const lloc_status_t st = lloc_slcan_adapter_from_bus(&prv_ad, &sf, now_ms, line, sizeof(line), &len);
    if (st != LLOC_OK) {
        return st == LLOC_ERR_STATE ? LLOC_ERR_IO : st;
    }
    if (lloc_posix_ring_free(&prv_chan.tx) < len) {
        prv_ad.status_flags |= LLOC_SLCAN_F_TX_FULL;
        return LLOC_ERR_FULL;
    }
    (void)lloc_posix_ring_put(&prv_chan.tx, (const uint8_t *)line, len);
    prv_tx_frames++;
    return LLOC_OK;
}
