/**
 * @file app.h
 * The firmware application: the Ts cycle and the glue between the HAL (lineloc/hal.h), the
 * drivers (SICK session, CAN messages, hostlink, config store) and the localizer.
 *
 * A port's main() owns one lloc_app_t (static storage) and calls, in this order:
 *
 *     lloc_app_init(&app);                      // config from flash (defaults + flag if none)
 *     lloc_app_set_param(&app, "name", "1.5");  // optional start-up overrides (posix --set)
 *     lloc_app_start(&app);                     // localizer up, LRF session begins
 *     for (;;) { lloc_app_poll(&app); lloc_hal_watchdog_kick(); <port waits> }
 *
 * lloc_app_poll() never blocks and does bounded work: it drains what the HAL has buffered
 * (LRF bytes, CAN frames, hostlink bytes), advances the LRF session, answers parameter requests,
 * and runs the localizer cycle when one is due. Cycles run on a grid anchored at time 0:
 * t = k * cycle_us, k >= 1, the first one after lloc_app_start(). See docs/app.md, docs/sil.md.
 */
#ifndef LINELOC_APP_H
#define LINELOC_APP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LLOC_APP_VERSION "0.7.0"  /* 0.7: hostlink version 2, CAN "lineloc 2" (issue 13) */

/* The application state. Its members are defined in app_state.h (internal to firmware/app and
 * its unit tests); ports only need its size and address. */
#include "lineloc/app_state.h"

/* lloc_app_flags(): the application's state bits (also sent in STATUS as counter
 * LLOC_HL_CNT_APP_BASE and summarized in the CAN LocalizerStatus health bits). */
#define LLOC_APP_F_CONFIG_DEFAULTS (1u << 0)  /**< no valid stored configuration: defaults in force */
#define LLOC_APP_F_STARTED         (1u << 1)  /**< lloc_app_start succeeded */
#define LLOC_APP_F_LRF_STREAMING   (1u << 2)  /**< the LRF session streams scans */
#define LLOC_APP_F_LRF_TIMEOUT     (1u << 3)  /**< the LRF session failed or lost the stream; cleared by the next scan */
#define LLOC_APP_F_LOC_PRIMED      (1u << 4)  /**< the localizer has run its first step */
#define LLOC_APP_F_HEADING_OK      (1u << 5)  /**< a heading was fused in the last LLOC_APP_HEADING_OK_US */
#define LLOC_APP_F_ODOM_REJECTED   (1u << 6)  /**< the last cycle's encoder step was rejected as a jump */
#define LLOC_APP_F_LOST            (1u << 7)  /**< the integrity monitor says LOST (the pose is not to be used) */
#define LLOC_APP_F_FLASH_ERROR     (1u << 8)  /**< the flash is unusable, or the last save failed */
#define LLOC_APP_F_OVERRUN         (1u << 9)  /**< the last cycle ran more than one cycle late */
#define LLOC_APP_F_RESTART_PENDING (1u << 10) /**< a parameter that takes effect at the next start changed */
#define LLOC_APP_F_ENCODER_BITS    (1u << 11) /**< odom.counter_bits differs from lloc_hal_encoder_bits() */
#define LLOC_APP_F_LOC_ERROR       (1u << 12) /**< the last lloc_loc_step returned an error */
#define LLOC_APP_F_DEGRADED        (1u << 13) /**< the integrity monitor says DEGRADED (use with care) */
#define LLOC_APP_F_LRF_DOWN        (1u << 14) /**< the LRF's UART device failed (lloc_hal_uart_state): odometry + camera only */
#define LLOC_APP_F_HOST_DOWN       (1u << 15) /**< the hostlink's UART device failed (lloc_hal_uart_state) */

/** Bounds of one lloc_app_poll (watchdog-friendly: the work per pass is bounded). */
#define LLOC_APP_MAX_UART_BYTES_PER_POLL 4096u  /**< per UART (LRF, hostlink) */
#define LLOC_APP_MAX_CAN_FRAMES_PER_POLL 64u

/** Health threshold: HEADING_OK means a fused heading within this. (LOST and DEGRADED are the
 * integrity monitor's: integ.* parameters, docs/integrity.md.) */
#define LLOC_APP_HEADING_OK_US      1000000u

/** STATUS is sent with the first cycle at least this long after the previous one. */
#define LLOC_APP_STATUS_PERIOD_US 1000000u

/** Load the configuration (flash; defaults and LLOC_APP_F_CONFIG_DEFAULTS when none is stored).
 * @return LLOC_OK; LLOC_ERR_ARG for NULL. Never fails otherwise: a bad store falls back. */
LLOC_MUST_CHECK lloc_status_t lloc_app_init(lloc_app_t *app);

/** Set one parameter by name from text (as `lineloc-fw --set name=value`), validated with the
 * whole config. @return LLOC_OK; LLOC_ERR_NOT_FOUND (name); LLOC_ERR_FORMAT (text);
 * LLOC_ERR_RANGE (refused, old value kept); LLOC_ERR_STATE after lloc_app_start. */
LLOC_MUST_CHECK lloc_status_t lloc_app_set_param(lloc_app_t *app, const char *name, const char *text);

/** Start the localizer and the LRF session. @return LLOC_OK or the localizer's init error. */
LLOC_MUST_CHECK lloc_status_t lloc_app_start(lloc_app_t *app);

/** Give the localizer a map (a floor plan, a survey; lloc_loc_set_map) after lloc_app_start and
 * before the first cycle, e.g. the posix port's --map FILE. With loc.map_source FIRST_SCAN a
 * non-empty map means no map is built. @return LLOC_OK; LLOC_ERR_STATE before lloc_app_start;
 * lloc_loc_set_map's errors (the old map stays). */
LLOC_MUST_CHECK lloc_status_t lloc_app_set_map(lloc_app_t *app, const lloc_map_t *map);

/** One pass of the main loop (see above). */
void lloc_app_poll(lloc_app_t *app);

/** LLOC_APP_F_* (0 for NULL). */
uint32_t lloc_app_flags(const lloc_app_t *app);

/** The counters (read only; NULL for NULL). */
const lloc_app_stats_t *lloc_app_stats(const lloc_app_t *app);

/** The active configuration (read only; NULL for NULL). */
const lloc_config_t *lloc_app_config(const lloc_app_t *app);

/* ---- a port's own messages, before the app runs ------------------------------------------ */

/** Levels of lloc_app_log_frame (the hostlink Log levels, docs/protocol/hostlink.md). */
#define LLOC_APP_LOG_INFO  1u
#define LLOC_APP_LOG_WARN  2u
#define LLOC_APP_LOG_ERROR 3u
/** Longest text of one message (longer text is cut). */
#define LLOC_APP_LOG_MAX_TEXT 200u
/** Bytes of the largest frame lloc_app_log_frame writes (COBS and the delimiter included). */
#define LLOC_APP_LOG_FRAME_MAX LLOC_APP_HL_FRAME_MAX(LLOC_HL_LOG_HDR_SIZE + LLOC_APP_LOG_MAX_TEXT)

/**
 * One hostlink Log message (level, t_us, the NUL-terminated text) as a whole encoded frame with
 * sequence number seq, for a port to write to LLOC_HAL_UART_HOST itself while the app is not
 * running: the stm32f4 port's boot report (reset cause, clock, the fault record of the previous
 * run), sent before lloc_app_init so that it goes out even if the app never does. The hostlink
 * framing stays the app's business; a port needs no drivers header. Stateless.
 * @return LLOC_OK and *len; LLOC_ERR_ARG for NULL or a level above LLOC_APP_LOG_ERROR;
 *         LLOC_ERR_FULL when cap is too small for the frame.
 */
LLOC_MUST_CHECK lloc_status_t lloc_app_log_frame(uint8_t level, uint16_t seq, uint32_t t_us, const char *text,
                                                 uint8_t *dst, size_t cap, size_t *len);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_APP_H */
