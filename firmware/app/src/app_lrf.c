/* The LRF: drain the UART into the SICK parser, drive the session (handshake, streaming,
 * reconnect), keep the newest complete scan for the next cycle (docs/app.md, "LRF"). */
#include <string.h>

#include "app_core.h"
#include "app_priv.h"
#include "lineloc/hal.h"

/* At most this many session actions follow one event or tick (a step yields at most one; the
 * longest chain seen is SET_BAUD then SEND). */
#define PRV_MAX_ACTIONS 8u

lloc_status_t lloc_app_lrf_start(lloc_app_t *app)
{
    lloc_sick_session_cfg_t sc;
    lloc_sick_session_cfg_default(&sc);
    sc.baud = lloc_app_core_cfg(app)->app.lrf_baud;
    lloc_sick_parser_init(&app->sick_parser);
    lloc_sick_parser_set_adr_filter(&app->sick_parser, (uint16_t)(LLOC_SICK_ADDR_REPLY | sc.lms_addr));
    app->scan_next_valid = false;
    return lloc_sick_session_init(&app->sick, &sc, &app->scan_next);
}

/* The session decoded a scan into app->scan_next (its buffer, see lloc_app_lrf_start): it replaces
 * any scan still pending there. Cycles run between polls, never during one, so the buffer is
 * never the input of a running cycle. */
static void prv_take_scan(lloc_app_t *app, const lloc_app_scan_t *scan, uint64_t rx_us)
{
    if (app->scan_next_valid) {
        app->stats.scans_superseded++;
    }
    lloc_app_scan_t *dst = &app->scan_next;
    if (scan != dst) {  /* not reached with the session wired to scan_next; kept for safety */
        *dst = *scan;
    }
#if !LLOC_CFG_FIXED
    /* the float build's angles as the wire's binary32 (the fixed build's are integers) */
    dst->start_angle_rad = lloc_app_wire_real(scan->start_angle_rad);
    dst->increment_rad = lloc_app_wire_real(scan->increment_rad);
#endif
    /* stamp: arrival of the last byte minus the LMS's sweep-to-output delay; the low 32 bits are
     * what lloc_scan_t and the SCAN message carry (the localizer unwraps around the cycle time) */
    dst->t_us = (uint32_t)(rx_us - lloc_app_core_cfg(app)->app.lrf_latency_us);
    app->scan_next_valid = true;
    app->stats.scans_received++;
    app->flags &= ~LLOC_APP_F_LRF_TIMEOUT;
}

static void prv_do(lloc_app_t *app, const lloc_sick_action_t *act, uint64_t now)
{
    switch (act->kind) {
    case LLOC_SICK_ACT_SEND: {
        const size_t w = lloc_hal_uart_write(LLOC_HAL_UART_LRF, act->tx, act->tx_len);
        if (w < act->tx_len) {
            app->stats.lrf_tx_dropped += (uint32_t)(act->tx_len - w);  /* the session retries on timeout */
        }
        break;
    }
    case LLOC_SICK_ACT_SET_BAUD:
        if (lloc_hal_uart_set_baud(LLOC_HAL_UART_LRF, act->baud) != LLOC_OK) {
            app->stats.lrf_baud_errors++;  /* the handshake then times out and starts over */
        }
        lloc_sick_parser_flush(&app->sick_parser);  /* bytes so far were at the old rate */
        break;
    case LLOC_SICK_ACT_SCAN:
        if (act->scan != NULL) {
            prv_take_scan(app, act->scan, now);
        }
        break;
    default:
        break;
    }
}

static void prv_note(lloc_app_t *app, lloc_status_t st)
{
    if (st == LLOC_ERR_TIMEOUT || st == LLOC_ERR_IO) {
        app->stats.lrf_failures++;
        const bool was = (app->flags & LLOC_APP_F_LRF_TIMEOUT) != 0u;
        app->flags |= LLOC_APP_F_LRF_TIMEOUT;
        if (!was) {
            const lloc_sick_failure_t *f = lloc_sick_session_failure(&app->sick);
            lloc_app_hl_log(app, LLOC_HL_LEVEL_WARN, "lrf: lost at step ", lloc_sick_step_str(f->step), true,
                            f->baud);
        }
    }
    /* LLOC_ERR_FORMAT (a refused B0) is counted by the session */
}

/* One session step with ev (or a tick), then the actions it asks for. */
static void prv_step(lloc_app_t *app, uint64_t now, const lloc_sick_event_t *ev)
{
    lloc_sick_action_t act;
    lloc_status_t st = lloc_sick_session_step(&app->sick, (uint32_t)now, ev, &act);
    prv_note(app, st);
    for (unsigned i = 0; i < PRV_MAX_ACTIONS && act.kind != LLOC_SICK_ACT_NONE; ++i) {
        prv_do(app, &act, now);
        st = lloc_sick_session_step(&app->sick, (uint32_t)now, NULL, &act);
        prv_note(app, st);
    }
}

/* Bytes just taken from the HAL: a scan ending in them arrived now. */
static void prv_feed(lloc_app_t *app, const uint8_t *p, size_t n)
{
    const uint64_t now = lloc_hal_time_us();
    size_t off = 0u;
    /* every event consumes input or drains the parser's bounded re-scan buffer */
    const size_t guard = n + LLOC_SICK_MAX_TELEGRAM + 4u;
    for (size_t i = 0; i < guard; ++i) {
        size_t used = 0u;
        const lloc_status_t st = lloc_sick_feed(&app->sick_parser, p + off, n - off, &used);
        off += used;
        if (st != LLOC_FRAME_READY) {
            break;
        }
        prv_step(app, now, lloc_sick_parser_event(&app->sick_parser));
    }
}

/* The UART's device failed (down) or is back: the link's state follows the HAL's. While down the
 * session is not stepped (nothing can reach the LMS); when the device is back the session starts
 * over from power-up, handshake and all: the LMS may have been power-cycled or kept its rate. */
static bool prv_link(lloc_app_t *app)
{
#if !LLOC_CFG_APP_UART_LINK
    (void)app;
    return true;
#else
    const bool down = lloc_hal_uart_state(LLOC_HAL_UART_LRF) != LLOC_OK;
    const bool was = (app->flags & LLOC_APP_F_LRF_DOWN) != 0u;
    if (down && !was) {
        app->flags = (app->flags | LLOC_APP_F_LRF_DOWN | LLOC_APP_F_LRF_TIMEOUT) & ~LLOC_APP_F_LRF_STREAMING;
        app->scan_next_valid = false;
        lloc_app_hl_log(app, LLOC_HL_LEVEL_WARN, "lrf: device failed, link down", NULL, true,
                        lloc_hal_uart_errors(LLOC_HAL_UART_LRF));
    } else if (!down && was) {
        app->flags &= ~LLOC_APP_F_LRF_DOWN;
        /* a new session and parser; their counters go on growing */
        const lloc_sick_session_stats_t ss = app->sick.stats;
        const lloc_sick_parser_stats_t ps = app->sick_parser.stats;
        if (lloc_app_lrf_start(app) != LLOC_OK) {
            app->stats.lrf_failures++;  /* unreachable: the config was validated at the first start */
        }
        app->sick.stats = ss;
        app->sick_parser.stats = ps;
        lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "lrf: device back, handshake", NULL, false, 0u);
    }
    return !down;
#endif
}

void lloc_app_lrf_poll(lloc_app_t *app)
{
    if (!prv_link(app)) {
        return;
    }
    if (lloc_app_uart_drain(app, LLOC_HAL_UART_LRF, prv_feed)) {
        app->stats.lrf_drain_limited++;
    }
    prv_step(app, lloc_hal_time_us(), NULL);  /* timeouts, due requests */
    const bool was = (app->flags & LLOC_APP_F_LRF_STREAMING) != 0u;
    if (app->sick.step == LLOC_SICK_STEP_STREAMING) {
        app->flags |= LLOC_APP_F_LRF_STREAMING;
        if (!was) {
            lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "lrf: streaming", NULL, true, app->sick.uart_baud);
        }
    } else {
        app->flags &= ~LLOC_APP_F_LRF_STREAMING;
    }
}
