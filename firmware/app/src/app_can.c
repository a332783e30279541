/* CAN: camera headings, parameter requests and commands in; pose, covariance, status, integrity,
 * parameter responses and command acknowledgements out (docs/app.md, "CAN"; frames:
 * docs/protocol/can.md). */
#include <string.h>

#include "app_core.h"
#include "app_priv.h"
#include "lineloc/hal.h"

/* The frames lloc_app_can_poll consumes, and so the port's receive filter: the one list a port
 * learns them from (lineloc/hal.h lloc_hal_can_set_filter; no port includes the CAN database). */
static const uint16_t prv_rx_ids[] = {LLOC_CAN_ID_CAMERA_HEADING, LLOC_CAN_ID_PARAM_REQUEST, LLOC_CAN_ID_SET_POSE,
                                      LLOC_CAN_ID_SET_POSE_SIGMA, LLOC_CAN_ID_RELOCALIZE};
_Static_assert(sizeof prv_rx_ids / sizeof prv_rx_ids[0] <= LLOC_HAL_CAN_FILTER_MAX, "one filter list");
_Static_assert(LLOC_CAN_ID_SET_POSE_SIGMA == LLOC_CAN_ID_SET_POSE + 1u &&
                   LLOC_CAN_ID_RELOCALIZE == LLOC_CAN_ID_SET_POSE + 2u, "the command range of the poll");

void lloc_app_can_start(lloc_app_t *app)
{
    /* LLOC_ERR_IO (no controller) only: then every send fails too and is counted there */
    (void)lloc_hal_can_set_filter(prv_rx_ids, sizeof prv_rx_ids / sizeof prv_rx_ids[0]);
    lloc_can_heading_cfg_default(&app->heading_cfg);
    lloc_can_heading_rx_init(&app->heading_rx, &app->heading_cfg);
    lloc_can_tx_init(&app->can_tx);
    app->heading_next_valid = false;
    app->can_pose_countdown = 0u;
    app->can_sigma_seq = 0xFFu;
}

static void prv_send(lloc_app_t *app, const lloc_can_frame_t *f)
{
    lloc_hal_can_frame_t h;
    h.id = f->id;
    h.dlc = f->dlc;
    memcpy(h.data, f->data, sizeof h.data);
    if (lloc_hal_can_send(&h) == LLOC_OK) {
        app->stats.can_tx_frames++;
    } else {
        app->stats.can_tx_failed++;
    }
}

static void prv_heading(lloc_app_t *app, const lloc_hal_can_frame_t *f, uint64_t now)
{
    lloc_can_heading_t h;
    if (lloc_can_heading_decode(&app->heading_rx, f->id, f->dlc, f->data, (uint32_t)now, &h) != LLOC_OK) {
        return;  /* counted by the receiver (stale, repeated, out of range, ...) */
    }
    app->stats.headings_received++;
    if (app->heading_next_valid) {
        app->stats.headings_superseded++;
    }
    /* stamp = arrival - SampleAge (the receiver's t_sample_us, unwrapped to 64 bit here) */
    const uint64_t age_us = (uint64_t)h.age_ms * 1000u;
    app->heading_next_t_us = now > age_us ? now - age_us : 0u;
    app->heading_next_rad = lloc_app_wire_real(h.heading_rad);
    app->heading_next_var_rad2 = lloc_app_wire_real(h.var_rad2);
    app->heading_next_counter = h.counter;
    app->heading_next_valid = true;
}

/* Answer one ParamRequest with exactly one ParamResponse (docs/protocol/can.md). */
static void prv_param(lloc_app_t *app, const lloc_hal_can_frame_t *f)
{
    lloc_can_param_req_t req;
    memset(&req, 0, sizeof req);
    lloc_status_t st = lloc_can_param_request_decode(f->id, f->dlc, f->data, &req);
    if (st == LLOC_ERR_ARG || (st == LLOC_ERR_FORMAT && (f->dlc == 0u || LLOC_CFG_ANSWER_MALFORMED == 0))) {
        app->stats.can_param_refused++;  /* DLC 0: no seq to echo, an answer could match nothing */
        return;
    }
    const lloc_param_desc_t *d = st == LLOC_ERR_FORMAT ? NULL : lloc_params_by_id(req.param_id);
    if (st == LLOC_OK) {
        switch (req.op) {
        case LLOC_CAN_PARAM_GET:
            st = d != NULL ? LLOC_OK : LLOC_ERR_NOT_FOUND;
            break;
        case LLOC_CAN_PARAM_SET: {
            lloc_param_value_t v;
            st = d == NULL ? LLOC_ERR_NOT_FOUND : lloc_app_param_from_real(d, req.value, &v);
            if (st == LLOC_OK) {
                st = lloc_app_param_set(app, req.param_id, &v, LLOC_APP_SRC_CAN);
            }
            break;
        }
        case LLOC_CAN_PARAM_SAVE:
            st = lloc_app_param_save(app);
            break;
        case LLOC_CAN_PARAM_RESET_DEFAULTS:
            lloc_app_param_reset(app);
            st = LLOC_OK;
            break;
        default:
            st = LLOC_ERR_RANGE;
            break;
        }
    }
    /* the value in force after the operation (0 for SAVE/RESET without a known id) */
    lloc_real_t value = LLOC_R(0.0);
    lloc_param_value_t cur;
    if (d != NULL && lloc_params_get(&app->cfg, d->id, &cur) == LLOC_OK) {
        value = lloc_app_param_to_real(&cur);
    }
    lloc_can_frame_t out;
    app->stats.can_param_requests++;
    if (st != LLOC_OK) {
        app->stats.can_param_refused++;
    }
    if (lloc_can_param_response_encode(&req, st, value, &out) == LLOC_OK) {
        prv_send(app, &out);
    }
}

/* SetPose (with the sigmas of a SetPoseSigma of the same CmdSeq, else ekf.init_sigma_*),
 * SetPoseSigma (staged), Relocalize: each answered by one CommandAck. */
static void prv_cmd(lloc_app_t *app, const lloc_hal_can_frame_t *f)
{
    lloc_can_cmd_t c;
    lloc_status_t st = lloc_can_cmd_decode(f->id, f->dlc, f->data, &c);
    if (st == LLOC_ERR_FORMAT) {
        app->stats.can_cmd_refused++;  /* wrong DLC: no seq to echo, not answered */
        return;
    }
    uint8_t detail = c.bad_arg;
    if (st == LLOC_OK && c.kind == LLOC_CAN_CMD_SET_POSE_SIGMA) {
        app->can_sigma_seq = c.seq;
        app->can_sigma_xy_m = c.sigma_xy_m;
        app->can_sigma_theta_rad = c.sigma_theta_rad;
    } else if (st == LLOC_OK && c.kind == LLOC_CAN_CMD_SET_POSE) {
        const bool staged = app->can_sigma_seq == c.seq;
        const lloc_real_t a[5] = {c.x_m, c.y_m, c.theta_rad,
                                  staged ? app->can_sigma_xy_m : lloc_app_core_cfg(app)->ekf.init_sigma_xy_m,
                                  staged ? app->can_sigma_theta_rad : lloc_app_core_cfg(app)->ekf.init_sigma_theta_rad};
        app->can_sigma_seq = 0xFFu;  /* the sigmas belong to this pose only */
        st = lloc_app_cmd_set_pose(app, a, &detail);
    } else if (st == LLOC_OK) {
        st = lloc_app_cmd_relocalize(app, &detail);
    }
    app->stats.can_cmd_requests++;
    if (st != LLOC_OK) {
        app->stats.can_cmd_refused++;
    }
    uint8_t state, reloc;
    lloc_app_integ_now(app, &state, &reloc);
    lloc_can_frame_t out;
    if (lloc_can_cmd_ack_encode(&c, st, detail, state, reloc, &out) == LLOC_OK) {
        prv_send(app, &out);
    }
}

void lloc_app_can_poll(lloc_app_t *app)
{
    unsigned i = 0u;
    for (; i < LLOC_APP_MAX_CAN_FRAMES_PER_POLL; ++i) {
        lloc_hal_can_frame_t f;
        if (!lloc_hal_can_recv(&f)) {
            break;
        }
        app->stats.can_rx_frames++;
        const uint64_t now = lloc_hal_time_us();
        /* lineloc uses 11-bit ids only: an extended frame is ignored like an id it does not use */
        const bool ours = (f.id & LLOC_HAL_CAN_EFF) == 0u;
        if (ours && f.id == LLOC_CAN_ID_CAMERA_HEADING) {
            prv_heading(app, &f, now);
        } else if (ours && f.id == LLOC_CAN_ID_PARAM_REQUEST) {
            prv_param(app, &f);
        } else if (ours && f.id >= LLOC_CAN_ID_SET_POSE && f.id <= LLOC_CAN_ID_RELOCALIZE) {
            prv_cmd(app, &f);
        } else {
            app->stats.can_rx_ignored++;
        }
    }
    if (i == LLOC_APP_MAX_CAN_FRAMES_PER_POLL) {
        app->stats.can_drain_limited++;
    }
}

static uint8_t prv_health(const lloc_app_t *app)
{
    const uint32_t fl = app->flags;
    uint8_t h = 0u;
    if ((fl & LLOC_APP_F_LOC_PRIMED) != 0u) {
        h |= LLOC_CAN_HEALTH_EKF_INIT;
    }
    if ((fl & LLOC_APP_F_LRF_STREAMING) != 0u && (fl & LLOC_APP_F_LRF_TIMEOUT) == 0u) {
        h |= LLOC_CAN_HEALTH_LRF_OK;
    }
    if ((fl & LLOC_APP_F_HEADING_OK) != 0u) {
        h |= LLOC_CAN_HEALTH_HEADING_OK;
    }
    if ((fl & LLOC_APP_F_ODOM_REJECTED) == 0u && (fl & LLOC_APP_F_LOC_PRIMED) != 0u) {
        h |= LLOC_CAN_HEALTH_ODOM_OK;
    }
    if ((fl & LLOC_APP_F_CONFIG_DEFAULTS) != 0u) {
        h |= LLOC_CAN_HEALTH_CONFIG_DEFAULTS;
    }
    if ((fl & LLOC_APP_F_LOST) != 0u) {
        h |= LLOC_CAN_HEALTH_LOST;
    }
    if ((fl & LLOC_APP_F_RESTART_PENDING) != 0u) {
        h |= LLOC_CAN_HEALTH_RESTART_PENDING;
    }
    if ((fl & LLOC_APP_F_DEGRADED) != 0u) {
        h |= LLOC_CAN_HEALTH_DEGRADED;
    }
    return h;
}

void lloc_app_can_cycle(lloc_app_t *app)
{
    lloc_can_frame_t f1, f2;
    const uint8_t period = lloc_app_core_cfg(app)->app.can_pose_period;
    if (period > 0u) {
        if (app->can_pose_countdown == 0u) {
            app->can_pose_countdown = period;
            lloc_pose_t pose;
            lloc_real_t P[9];
            lloc_app_core_pose_real(app, &pose, P);
            if (lloc_can_pose_encode(&app->can_tx, &pose, P, &f1, &f2) == LLOC_OK) {
                prv_send(app, &f1);
                prv_send(app, &f2);
            } else {
                app->stats.can_pose_refused++;
            }
        }
        app->can_pose_countdown--;
    }
    lloc_can_status_t s;
    memset(&s, 0, sizeof s);
    s.health = prv_health(app);
    const lloc_loc_counters_t *c = lloc_app_core_counters(app);
    s.heading_fused = c->headings_used;
    s.heading_rejected = lloc_can_heading_rejected(&app->heading_rx.stats) + c->headings_rejected +
                         c->headings_stale + c->heading_nonfinite;
    s.lines_fused = lloc_app_core_lines_fused(app);
    s.lrf_errors = app->sick_parser.stats.crc_errors + app->sick.stats.timeouts + lloc_hal_uart_errors(LLOC_HAL_UART_LRF);
    if (lloc_can_status_encode(&app->can_tx, &s, &f1) == LLOC_OK) {
        prv_send(app, &f1);
    }
    lloc_hl_integ_t ig;
    lloc_app_core_integ_msg(app, &ig);  /* the INTEG message's fields (binary32, as the wire) */
    const lloc_can_integ_t g = {ig.state, ig.reasons, ig.reloc_status, ig.reloc_reason,
                                (ig.flags & LLOC_LOC_F_POSE_SET) != 0u ? 1u : 0u,
                                (ig.flags & LLOC_LOC_F_RELOC_FOUND) != 0u ? 1u : 0u,
                                ig.n_hyp, ig.best_score, ig.second_score, ig.explained_share, ig.bad_ms};
    if (lloc_can_integ_encode(&app->can_tx, &g, &f1) == LLOC_OK) {
        prv_send(app, &f1);
    }
}
