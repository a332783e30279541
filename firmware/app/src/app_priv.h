/* Internal interface between the application's source files (not installed, not for ports). */
#ifndef LINELOC_APP_PRIV_H
#define LINELOC_APP_PRIV_H

#include "lineloc/app.h"
#include "lineloc/hal.h"
#include "lineloc/params.h"

/* A port whose UARTs can lose their device (posix: a USB adapter, a pty) reports it through
 * lloc_hal_uart_state; an on-chip UART never does, and a port may leave the handling out (F103:
 * no flash left, docs/reliability.md). */
#ifndef LLOC_CFG_APP_UART_LINK
#define LLOC_CFG_APP_UART_LINK 1
#endif
/* LLOC_CFG_ANSWER_MALFORMED (hostlink.h, can_msgs.h): every malformed request answered. */

/* Where a parameter request came from (decides where its change record goes, docs/app.md). */
#define LLOC_APP_SRC_TEXT     0u  /* lloc_app_set_param (before start) */
#define LLOC_APP_SRC_HOSTLINK 1u
#define LLOC_APP_SRC_CAN      2u

/* A real as it travels in a binary32 wire field (a no-op in the float build): what the app hands
 * the localizer is exactly what the hostlink carries, so a replay reproduces it. */
static inline lloc_real_t lloc_app_wire_real(lloc_real_t x) { return (lloc_real_t)(float)x; }

/* The parts, lowest layer first. Calls run one way (docs/app.md, "Sources and layers"): a file
 * calls only files of the layers listed before its own, never one of its own layer or a later
 * one, and never app.c, which calls them all. tools/lint/call_cycles.py (make lint-c) fails on a
 * cycle between files. */

/* ==== lowest layer: helpers with no call into another app file ================================ */

/* ---- app_util.c: the cycle grid and the UART drain ---- */
/* next_cycle_us = the first grid point (k * loc.cfg.app.cycle_us) strictly after now. */
void lloc_app_grid_restart(lloc_app_t *app, uint64_t now);
/* What a drained UART's bytes go to (called once per chunk read). */
typedef void (*lloc_app_feed_fn)(lloc_app_t *app, const uint8_t *p, size_t n);
/* Read uart through app->rx_chunk into feed, at most LLOC_APP_MAX_UART_BYTES_PER_POLL bytes.
 * @return true when it stopped at that bound (the caller counts it). */
bool lloc_app_uart_drain(lloc_app_t *app, lloc_hal_uart_t uart, lloc_app_feed_fn feed);

/* ---- app_param_value.c: parameter values to and from the wires ---- */
/* value -> wire: a real as f32, integers as i32 */
void lloc_app_param_to_hl(const lloc_param_value_t *v, lloc_hl_value_t *out);
lloc_real_t lloc_app_param_to_real(const lloc_param_value_t *v);
/* wire -> value of row d; LLOC_ERR_ARG (wrong vtype), LLOC_ERR_RANGE (negative for unsigned),
 * LLOC_ERR_FORMAT (not an integer for an integer row), LLOC_ERR_NONFINITE */
LLOC_MUST_CHECK lloc_status_t lloc_app_param_from_hl(const lloc_param_desc_t *d, const lloc_hl_value_t *in,
                                                     lloc_param_value_t *out);
LLOC_MUST_CHECK lloc_status_t lloc_app_param_from_real(const lloc_param_desc_t *d, lloc_real_t x,
                                                       lloc_param_value_t *out);

/* ---- app_cmd.c: the host's commands, from either link ---- */
/* a = x_m, y_m, theta_rad, sigma_xy_m, sigma_theta_rad (world); *detail: LLOC_HL_CMD_ARG_* of a refusal.
 * @return lloc_loc_set_pose's status (the pose takes effect at the next cycle). */
LLOC_MUST_CHECK lloc_status_t lloc_app_cmd_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *detail);
/* *detail: LLOC_HL_CMD_WHY_* of a refusal. @return lloc_loc_relocalize's status. */
LLOC_MUST_CHECK lloc_status_t lloc_app_cmd_relocalize(lloc_app_t *app, uint8_t *detail);
/* The integrity state and the search's status right now (for the answers). */
void lloc_app_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status);

/* ==== hostlink output ========================================================================= */

/* ---- app_hl_tx.c: the ring, log lines, parameter answers ---- */
void lloc_app_hl_flush(lloc_app_t *app);
/* queue app->hl_msg as one frame (dropped whole and counted when it does not fit) */
void lloc_app_hl_send(lloc_app_t *app);
void lloc_app_hl_log(lloc_app_t *app, uint8_t level, const char *text, const char *arg, bool with_num, uint32_t num);
/* PARAM_RESP for every parameter from first_id upwards, then the terminator */
void lloc_app_hl_param_list(lloc_app_t *app, uint16_t req_seq, uint16_t first_id);
/* one PARAM_RESP with the current value of id (vtype NONE when id is unknown or 0) */
void lloc_app_hl_param_resp(lloc_app_t *app, uint16_t req_seq, uint8_t op, uint16_t id, lloc_status_t result);

/* ==== services: parameters, the stored map, the LRF ============================================ */

/* ---- app_params.c ---- */
LLOC_MUST_CHECK lloc_status_t lloc_app_param_set(lloc_app_t *app, uint16_t id, const lloc_param_value_t *v,
                                                 uint8_t source);
void lloc_app_param_reset(lloc_app_t *app);
LLOC_MUST_CHECK lloc_status_t lloc_app_param_save(lloc_app_t *app);
void lloc_app_flash_bind(lloc_app_t *app);

/* ---- app_map.c: the map kept in flash and its upload (issue 14) ---- */
/* bind the HAL's map banks and load the stored map (lloc_app_init) */
void lloc_app_map_init(lloc_app_t *app);
/* give the stored map to the localizer when loc.map_source is GIVEN (lloc_app_start) */
void lloc_app_map_start(lloc_app_t *app);
/* answer the MAP_REQ in app->hl_msg (read in place: the answer reuses hl_msg); refused != OK:
 * the receiver refused its layout, only hl_msg.u.map_req.op is set, answered with that status */
void lloc_app_hl_map_req(lloc_app_t *app, uint16_t req_seq, lloc_status_t refused);

/* ---- app_lrf.c ---- */
LLOC_MUST_CHECK lloc_status_t lloc_app_lrf_start(lloc_app_t *app);
void lloc_app_lrf_poll(lloc_app_t *app);

/* ==== the links' requests and telemetry ======================================================= */

/* ---- app_can.c ---- */
void lloc_app_can_start(lloc_app_t *app);
void lloc_app_can_poll(lloc_app_t *app);
void lloc_app_can_cycle(lloc_app_t *app);

/* ---- app_hostlink.c: requests in, telemetry out ---- */
void lloc_app_hl_start(lloc_app_t *app);
void lloc_app_hl_poll(lloc_app_t *app);
/* the per-cycle telemetry (scan may be NULL; heading from app->in) and, when due, STATUS */
void lloc_app_hl_cycle(lloc_app_t *app, const lloc_app_scan_t *scan);

/* app.c (app.h's functions) calls the parts; none of them calls it. */

#endif /* LINELOC_APP_PRIV_H */
