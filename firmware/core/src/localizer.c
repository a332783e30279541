/* One localizer cycle: predict, extract, match, update (paper Fig. 1). See localizer.h and
 * docs/localizer.md. */
#include "lineloc/localizer.h"

#include <string.h>

#include "localizer_priv.h"

static void prv_become_lost(lloc_localizer_t *loc, uint8_t reason, bool was_lost);
static void prv_search_start(lloc_localizer_t *loc);

/* The module state points into its own config copy: re-point every step, so a localizer that
 * was copied as a whole (memcpy, struct assignment) still uses its own configuration. */
static void prv_bind(lloc_localizer_t *loc)
{
    loc->odom.cfg = &loc->cfg.odom;
    loc->ekf.cfg = &loc->cfg.ekf;
}

lloc_status_t lloc_loc_init(lloc_localizer_t *loc, const lloc_config_t *cfg, const lloc_pose_t *pose0)
{
    if (loc == NULL || cfg == NULL || pose0 == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_config_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    if (!lloc_isfinite(pose0->x_m) || !lloc_isfinite(pose0->y_m) || !lloc_isfinite(pose0->theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    loc->cfg = *cfg;
    lloc_odom_init(&loc->odom, &loc->cfg.odom);
    const lloc_status_t st = lloc_ekf_init(&loc->ekf, &loc->cfg.ekf, loc->cfg.odom.track_m, pose0);
    lloc_map_init(&loc->map);
    (void)memset(&loc->view, 0, sizeof loc->view);
    lloc_lines_work_init(&loc->work);
    (void)memset(&loc->prev_delta, 0, sizeof loc->prev_delta);
    (void)memset(loc->hist_dtheta_rad, 0, sizeof loc->hist_dtheta_rad);
    (void)memset(&loc->clk, 0, sizeof loc->clk);
    (void)memset(&loc->cnt, 0, sizeof loc->cnt);
    lloc_integ_init(&loc->integ);
#if LLOC_CFG_RELOC
    lloc_reloc_init(&loc->reloc);
    loc->reloc_motion = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
#endif
    loc->pose_pending = 0u;
    (void)memset(&loc->pending_pose, 0, sizeof loc->pending_pose);
    loc->pending_sigma_xy_m = LLOC_R(0.0);
    loc->pending_sigma_theta_rad = LLOC_R(0.0);
    if (loc->cfg.loc.start_unknown != 0u) {
        prv_become_lost(loc, LLOC_INTEG_R_START, false);  /* the search starts once there is a map */
    }
    return st;  /* LLOC_OK: config and pose were checked above */
}

lloc_status_t lloc_loc_set_map(lloc_localizer_t *loc, const lloc_map_t *map)
{
    if (loc == NULL || map == NULL || map->n > LLOC_CFG_MAX_MAP_LINES) {
        return LLOC_ERR_ARG;
    }
    for (uint16_t i = 0; i < map->n; ++i) {
        if (!lloc_segment_finite(&lloc_map_lines(map)[i])) {
            return LLOC_ERR_NONFINITE;
        }
    }
    if (map != &loc->map) {
        (void)memcpy(&loc->map, map, sizeof loc->map);
    }
    /* a new map: its lines' errors are independent of the pose error so far, its anchor (a map
     * built elsewhere from one pose) too */
    lloc_ekf_consider_reset(&loc->ekf, &loc->map.anchor);
    loc->cnt.map_lines = loc->map.n;
    if (loc->integ.state == LLOC_INTEG_LOST) {
        prv_search_start(loc);  /* search the new map (an unknown start waits for one) */
    }
    return LLOC_OK;
}

const lloc_map_t *lloc_loc_map(const lloc_localizer_t *loc) { return loc != NULL ? &loc->map : NULL; }

/* ---- lost and found (integrity.h, reloc.h; docs/integrity.md) ------------------------------- */

/* The covariance of a lost estimate: the position anywhere within lost_sigma_xy_m, the heading
 * unknown (a camera heading, the only measurement fused while lost, brings it back). */
static void prv_lost_cov(const lloc_localizer_t *loc, lloc_real_t P[LLOC_NX][LLOC_NX])
{
    const lloc_real_t s = loc->cfg.integ.lost_sigma_xy_m;
    (void)memset(P, 0, sizeof(lloc_real_t) * LLOC_NX * LLOC_NX);
    P[LLOC_IX][LLOC_IX] = s * s;
    P[LLOC_IY][LLOC_IY] = s * s;
    P[LLOC_ITH][LLOC_ITH] = LLOC_R(3.14159265) * LLOC_R(3.14159265);
}

#if LLOC_CFG_RELOC
/* Does the search run while lost? Always when asked for (command, unknown start), else by config. */
static bool prv_search_wanted(const lloc_localizer_t *loc)
{
    return loc->integ.state == LLOC_INTEG_LOST &&
           (loc->cfg.loc.reloc_auto != 0u ||
            (loc->integ.reasons & (LLOC_INTEG_R_COMMAND | LLOC_INTEG_R_START)) != 0u);
}
#endif

/* (Re)start the search against the current map if it is wanted. */
static void prv_search_start(lloc_localizer_t *loc)
{
#if LLOC_CFG_RELOC
    lloc_reloc_init(&loc->reloc);
    loc->reloc_motion = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    if (!prv_search_wanted(loc) || loc->map.n == 0u) {
        return;  /* IDLE: an empty map waits for lloc_loc_set_map */
    }
    if (lloc_reloc_start(&loc->reloc, &loc->cfg.reloc, &loc->map) != LLOC_OK) {
        loc->cnt.reloc_refused++;  /* REFUSED with its reason: stays lost, says why */
    }
#else
    (void)loc;
#endif
}

/* The estimate is lost (was_lost: it already was before this verdict): say so in P, stop fusing
 * lines (prv_fuse_scan), search. reason: forced with this reason; 0: the monitor's own verdict. */
static void prv_become_lost(lloc_localizer_t *loc, uint8_t reason, bool was_lost)
{
    if (reason != 0u) {
        lloc_integ_force_lost(&loc->integ, reason);
    }
    if (!was_lost) {
        loc->cnt.lost++;
        lloc_pose_t pose;
        lloc_real_t P[LLOC_NX][LLOC_NX];
        lloc_ekf_get_pose(&loc->ekf, &pose);
        prv_lost_cov(loc, P);
        const lloc_status_t st = lloc_ekf_set_state(&loc->ekf, &pose, &P[0][0]);
        (void)st;  /* a finite pose (the EKF keeps no other) and a diagonal P: cannot fail */
    }
    prv_search_start(loc);
}

/* A new pose (found by the search, or from the host): the EKF restarts there. */
static lloc_status_t prv_new_pose(lloc_localizer_t *loc, const lloc_pose_t *pose, const lloc_real_t *P)
{
    const lloc_status_t st = lloc_ekf_set_state(&loc->ekf, pose, P);
    if (st == LLOC_OK) {
        lloc_integ_new_pose(&loc->integ);
#if LLOC_CFG_RELOC
        lloc_reloc_init(&loc->reloc);
#endif
    }
    return st;
}

lloc_status_t lloc_loc_set_pose(lloc_localizer_t *loc, const lloc_pose_t *pose, lloc_real_t sigma_xy_m,
                                lloc_real_t sigma_theta_rad)
{
    if (loc == NULL || pose == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(pose->x_m) || !lloc_isfinite(pose->y_m) || !lloc_isfinite(pose->theta_rad) ||
        !lloc_isfinite(sigma_xy_m) || !lloc_isfinite(sigma_theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    if (!(sigma_xy_m > LLOC_R(0.0)) || sigma_xy_m > LLOC_R(1000.0) || !(sigma_theta_rad > LLOC_R(0.0)) ||
        sigma_theta_rad > LLOC_R(3.14159265) || !lloc_in_abs(pose->x_m, LLOC_APP_MAX_POSE0_M) ||
        !lloc_in_abs(pose->y_m, LLOC_APP_MAX_POSE0_M)) {
        return LLOC_ERR_RANGE;
    }
    loc->pending_pose = *pose;
    loc->pending_pose.theta_rad = lloc_wrap_pi(pose->theta_rad);
    loc->pending_sigma_xy_m = sigma_xy_m;
    loc->pending_sigma_theta_rad = sigma_theta_rad;
    loc->pose_pending = 1u;
    return LLOC_OK;
}

lloc_status_t lloc_loc_relocalize(lloc_localizer_t *loc)
{
    if (loc == NULL) {
        return LLOC_ERR_ARG;
    }
#if LLOC_CFG_RELOC
    if (loc->map.n == 0u) {
        return LLOC_ERR_STATE;
    }
    /* the map must be able to fix a pose before the estimate is given up */
    lloc_reloc_t *r = &loc->reloc;
    if (lloc_reloc_start(r, &loc->cfg.reloc, &loc->map) != LLOC_OK) {
        const uint8_t why = r->reason;
        lloc_reloc_init(r);
        if (loc->integ.state == LLOC_INTEG_LOST) {
            r->status = LLOC_RELOC_REFUSED;  /* a running search is no better off */
            r->reason = why;
        }
        return LLOC_ERR_DEGENERATE;
    }
    loc->pose_pending = 0u;
    prv_become_lost(loc, LLOC_INTEG_R_COMMAND, loc->integ.state == LLOC_INTEG_LOST);
    return LLOC_OK;
#else
    (void)loc;
    return LLOC_ERR_STATE;
#endif
}

/* The arc of one odometry piece (midpoint rule), composed onto the search's motion. */
static void prv_motion_add(lloc_localizer_t *loc, const lloc_odom_delta_t *d)
{
#if LLOC_CFG_RELOC
    lloc_pose_t *m = &loc->reloc_motion;
    const lloc_real_t half = m->theta_rad + LLOC_R(0.5) * d->dtheta_rad;
    m->x_m += d->ds_m * LLOC_COS(half);
    m->y_m += d->ds_m * LLOC_SIN(half);
    m->theta_rad = lloc_wrap_pi(m->theta_rad + d->dtheta_rad);
#else
    (void)loc;
    (void)d;
#endif
}

/* One step of the search: with this scan's segments (robot frame) or none. FOUND restarts the EKF
 * at the hypothesis's pose. @return true when it did. */
static bool prv_search_step(lloc_localizer_t *loc, const lloc_segment_t *seg, size_t n, const lloc_scan_t *scan,
                            const lloc_pose_t *sensor, lloc_loc_diag_t *diag)
{
#if LLOC_CFG_RELOC
    lloc_reloc_t *r = &loc->reloc;
    if (r->status == LLOC_RELOC_IDLE || r->status == LLOC_RELOC_REFUSED) {
        return false;
    }
    /* the camera's absolute heading, as the EKF holds it while lost (only headings are fused) */
    lloc_reloc_heading_t h = {0u, LLOC_R(0.0), LLOC_R(0.0)};
    const lloc_real_t pth = loc->ekf.P[LLOC_ITH][LLOC_ITH];
    if (loc->cfg.loc.mode == LLOC_LOC_MODE_LRF_CAMERA && loc->clk.have_heading && pth < LLOC_R(0.25)) {
        h.valid = 1u;
        h.heading_rad = loc->ekf.x[LLOC_ITH];
        h.var_rad2 = pth;
    }
    lloc_reloc_result_t res;
    const lloc_status_t st = lloc_reloc_step(r, &loc->cfg.reloc, &loc->map, seg, n, scan, sensor,
                                             &loc->reloc_motion, &h, &res);
    loc->reloc_motion = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    diag->integ.reloc_ops = res.ops;
    if (st != LLOC_OK || res.status != LLOC_RELOC_FOUND) {
        return false;
    }
    if (prv_new_pose(loc, &res.pose, &res.P[0][0]) != LLOC_OK) {
        return false;  /* a non-finite or non-PD result: the search goes on (reloc re-initialised) */
    }
    lloc_loc_event(&diag->flags, LLOC_LOC_F_RELOC_FOUND, &loc->cnt.reloc_found);
    return true;
#else
    (void)loc, (void)seg, (void)n, (void)scan, (void)sensor, (void)diag;
    return false;
#endif
}

/* The integrity evidence of one fused scan (integrity.h): each wall-long segment explained (fused),
 * contradicting (the map has a wall at it or in front of it, at the pose it was matched at) or no
 * evidence; the line updates' NIS. */
static void prv_scan_evidence(lloc_localizer_t *loc, const lloc_pose_t *pose, const lloc_pose_t *sensor,
                              const lloc_segment_t *seg, size_t m, const lloc_loc_diag_t *diag, uint64_t t_us)
{
    const lloc_integ_cfg_t *ic = &loc->cfg.integ;
    for (uint16_t k = 0; k < diag->n_updates; ++k) {
        if (diag->upd[k].rec.kind == LLOC_MEAS_LINE) {
            lloc_integ_line_nis(&loc->integ, ic, diag->upd[k].rec.nis);
        }
    }
    const lloc_real_t c = LLOC_COS(pose->theta_rad);
    const lloc_real_t sn = LLOC_SIN(pose->theta_rad);
    const lloc_point_t o = {pose->x_m + c * sensor->x_m - sn * sensor->y_m,
                            pose->y_m + sn * sensor->x_m + c * sensor->y_m};
    lloc_integ_scan_t ev;
    (void)memset(&ev, 0, sizeof ev);
    uint32_t fused_bits[(LLOC_LOC_MAX_SEGMENTS + 31u) / 32u] = {0u};  /* one pass over the updates */
    for (uint16_t k = 0; k < diag->n_updates; ++k) {
        const uint16_t li = diag->upd[k].local_idx;
        if (li < LLOC_LOC_MAX_SEGMENTS && diag->upd[k].rec.result == LLOC_OK) {
            fused_bits[li / 32u] |= 1u << (li % 32u);
        }
    }
    for (size_t i = 0; i < m && i < LLOC_LOC_MAX_SEGMENTS; ++i) {
        const lloc_real_t dx = seg[i].p2.x_m - seg[i].p1.x_m;
        const lloc_real_t dy = seg[i].p2.y_m - seg[i].p1.y_m;
        const lloc_real_t len = LLOC_SQRT(dx * dx + dy * dy);
        if (!(len >= ic->min_wall_length_m)) {
            continue;
        }
        const bool fused = (fused_bits[i / 32u] >> (i % 32u) & 1u) != 0u;
        bool agrees = fused;
        if (!fused) {
            /* the segment's middle in the world, and the first map wall along the ray to it */
            const lloc_real_t mx = LLOC_R(0.5) * (seg[i].p1.x_m + seg[i].p2.x_m);
            const lloc_real_t my = LLOC_R(0.5) * (seg[i].p1.y_m + seg[i].p2.y_m);
            const lloc_point_t mw = {pose->x_m + c * mx - sn * my, pose->y_m + sn * mx + c * my};
            const lloc_real_t ox = mw.x_m - o.x_m;
            const lloc_real_t oy = mw.y_m - o.y_m;
            const lloc_real_t d = LLOC_SQRT(ox * ox + oy * oy);
            if (!(d > LLOC_R(1e-3))) {
                continue;
            }
            const lloc_real_t tol = ic->through_margin_m / d;
            size_t j = 0;
            const lloc_real_t hit = lloc_integ_ray_hit(&o, &mw, lloc_map_lines(&loc->map),
                                                       lloc_map_view_ids(&loc->view), loc->view.n,
                                                       LLOC_R(1e6), &j);
            if (hit < LLOC_R(0.0)) {
                continue;  /* outside the map: no evidence */
            }
            if (hit > LLOC_R(1.0) + tol) {  /* in the map's free space */
                if (ic->free_space == 0u || loc->cfg.loc.map_source != LLOC_LOC_MAP_GIVEN) {
                    continue;  /* a first-scan map does not hold what its scan did not see */
                }
            } else if (hit >= LLOC_R(1.0) - tol) {  /* at a map wall: agrees when it runs the same way */
                const lloc_real_t d_psi = lloc_wrap_pi(LLOC_R(2.0) * (seg[i].line.angle_rad + pose->theta_rad -
                                                                      lloc_map_lines(&loc->map)[j].line.angle_rad));
                agrees = LLOC_FABS(d_psi) <= LLOC_R(2.0) * ic->agree_angle_rad;  /* lines: angles mod pi */
            }
        }
        /* len n n^T, n = (-dy, dx) / len: which way this wall faces (the robot's frame serves) */
        const lloc_real_t inv = LLOC_R(1.0) / len;
        const lloc_real_t nn[3] = {dy * dy * inv, -dx * dy * inv, dx * dx * inv};
        ev.wall_length_m += len;
        ev.n_wall_segments++;
        for (size_t q = 0; q < 3u; ++q) {
            ev.wall_nn[q] += nn[q];
            if (agrees) {
                ev.fused_nn[q] += nn[q];
            }
        }
        if (agrees) {
            ev.fused_length_m += len;
        }
    }
    lloc_integ_scan(&loc->integ, ic, t_us, &ev);
}

static void prv_integ_report(const lloc_localizer_t *loc, lloc_loc_integ_t *o)
{
    const lloc_integ_t *m = &loc->integ;
    o->state = m->state;
    o->reasons = m->reasons;
    o->bad_ms = m->bad_ms;
    o->explained_share = m->explained_share;
    o->nis_mean = m->nis_mean;
#if LLOC_CFG_RELOC
    const lloc_reloc_t *r = &loc->reloc;
    o->reloc_status = r->status;
    o->reloc_reason = r->reason;
    uint8_t n = 0u;
    lloc_real_t best = LLOC_R(-1e9);
    lloc_real_t second = LLOC_R(-1e9);
    const size_t n_slots = r->status == LLOC_RELOC_IDLE ? 0u : LLOC_CFG_RELOC_MAX_HYP; /* none alive */
    for (size_t i = 0; i < n_slots; ++i) {
        const lloc_reloc_hyp_t *hp = &r->hyp[i];
        if (hp->alive == 0u) {
            continue;
        }
        ++n;
        const lloc_real_t sc = hp->age > 0u ? hp->score_sum / (lloc_real_t)hp->age : hp->last_score;
        if (sc > best) {
            second = best;
            best = sc;
            o->best_pose = hp->pose;
        } else if (sc > second) {
            second = sc;
        }
    }
    o->n_hyp = n;
    o->best_score = n > 0u ? best : LLOC_R(0.0);
    o->second_score = n > 1u ? second : LLOC_R(0.0);
#else
    o->reloc_status = LLOC_RELOC_IDLE;
    o->reloc_reason = m->state == LLOC_INTEG_LOST ? LLOC_RELOC_WHY_NOT_BUILT : LLOC_RELOC_WHY_NONE;
#endif
}

/* ---- the cycle ------------------------------------------------------------------------------ */

static void prv_diag_begin(lloc_loc_diag_t *diag, uint64_t t_us)
{
    diag->t_us = t_us;
    diag->status = LLOC_OK;
    diag->flags = 0u;
    diag->scan_frac = LLOC_R(1.0);
    diag->n_segments = 0u;
    diag->segments_dropped = 0u;
    diag->n_pairs = 0u;
    diag->n_updates = 0u;
    (void)memset(&diag->lines, 0, sizeof diag->lines);
    (void)memset(&diag->match, 0, sizeof diag->match);
    (void)memset(&diag->integ, 0, sizeof diag->integ);
}

static void prv_diag_end(const lloc_localizer_t *loc, lloc_loc_diag_t *diag, lloc_status_t st)
{
    diag->status = st;
    lloc_ekf_get_pose(&loc->ekf, &diag->pose);
    lloc_ekf_world_cov(&loc->ekf, diag->P);  /* with a first-scan map: + its anchor's uncertainty */
    prv_integ_report(loc, &diag->integ);
    if (loc->integ.state == LLOC_INTEG_LOST) {
        diag->flags |= LLOC_LOC_F_LOST;
    }
    diag->counters = loc->cnt;
}

/* Does the scan have a geometry the extractor can take (the extractor checks it again)? */
static bool prv_scan_sane(const lloc_scan_t *sc)
{
    return sc->n_beams >= 1u && sc->n_beams <= LLOC_CFG_MAX_BEAMS && lloc_isfinite(sc->start_angle_rad) &&
           lloc_isfinite(sc->increment_rad) && sc->increment_rad != LLOC_R(0.0);
}

static lloc_odom_delta_t prv_scaled(const lloc_odom_delta_t *d, lloc_real_t f)
{
    lloc_odom_delta_t o;
    o.d_left_m = f * d->d_left_m;
    o.d_right_m = f * d->d_right_m;
    o.ds_m = f * d->ds_m;
    o.dtheta_rad = f * d->dtheta_rad;
    o.dt_s = f * d->dt_s;
    return o;
}

static void prv_predict(lloc_localizer_t *loc, const lloc_odom_delta_t *d)
{
    if (lloc_ekf_predict(&loc->ekf, d) != LLOC_OK) {
        loc->cnt.predict_failed++;  /* state unchanged: the next cycle predicts from here */
    }
    if (loc->integ.state == LLOC_INTEG_LOST) {
        prv_motion_add(loc, d);  /* carries the search's hypotheses */
    }
}

/* Extract, carry into the robot frame, then build the map or match and fuse. */
/*
 * Where the sensor was, at the scan's time, in the robot frame of the fusion time: the mount,
 * composed with the motion from the scan's time to t_prev for a late scan (g = share of the
 * previous cycle's odometry that lies after the scan's time; 0 = no motion). The motion is the
 * midpoint arc of that odometry share; its own uncertainty (a few mm at most, over < Ts) is not
 * added to the lines' covariance.
 */
static lloc_pose_t prv_sensor_pose(const lloc_localizer_t *loc, lloc_real_t g)
{
    const lloc_loc_cfg_t *lc = &loc->cfg.loc;
    const lloc_real_t ds = g * loc->prev_delta.ds_m;
    const lloc_real_t dth = g * loc->prev_delta.dtheta_rad;
    /* forward motion scan-time -> t_prev, in the frame of the scan time */
    const lloc_real_t fx = ds * LLOC_COS(LLOC_R(0.5) * dth);
    const lloc_real_t fy = ds * LLOC_SIN(LLOC_R(0.5) * dth);
    /* the scan-time frame seen from t_prev: the inverse of that motion */
    const lloc_real_t c = LLOC_COS(dth);
    const lloc_real_t sn = LLOC_SIN(dth);
    const lloc_real_t rx = -(c * fx + sn * fy);
    const lloc_real_t ry = -(-sn * fx + c * fy);
    const lloc_real_t rth = -dth;
    const lloc_real_t cr = LLOC_COS(rth);
    const lloc_real_t sr = LLOC_SIN(rth);
    lloc_pose_t p;
    p.x_m = rx + cr * lc->lrf_x_m - sr * lc->lrf_y_m;
    p.y_m = ry + sr * lc->lrf_x_m + cr * lc->lrf_y_m;
    p.theta_rad = lloc_wrap_pi(rth + lc->lrf_yaw_rad);
    return p;
}

/* The LRF's velocity in its own frame while the scan was taken (lloc_lines_twist_t), from the
 * odometry step around it: the robot's (ds/dt, 0, dtheta/dt) moved to the mount (lever arm) and
 * turned into the sensor's axes. Zero for a step without time. */
static lloc_lines_twist_t prv_sensor_twist(const lloc_loc_cfg_t *lc, const lloc_odom_delta_t *d)
{
    lloc_lines_twist_t tw = {LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    if (!(d->dt_s > LLOC_R(0.0))) {
        return tw;
    }
    const lloc_real_t v = d->ds_m / d->dt_s;
    const lloc_real_t w = d->dtheta_rad / d->dt_s;
    const lloc_real_t vx = v - w * lc->lrf_y_m;  /* v + w x r_mount, robot axes */
    const lloc_real_t vy = w * lc->lrf_x_m;
    const lloc_real_t c = LLOC_COS(lc->lrf_yaw_rad);
    const lloc_real_t sn = LLOC_SIN(lc->lrf_yaw_rad);
    tw.vx_m_s = c * vx + sn * vy;
    tw.vy_m_s = -sn * vx + c * vy;
    tw.w_rad_s = w;
    return tw;
}

/* cov - sigma_b^2 J_b J_b^T: the part of each segment's covariance that is not the range offset
 * common to its beams (lines.h, "Correlated range error"), kept positive semi-definite. */
static void prv_drop_offset_part(const lloc_lines_cfg_t *lc, lloc_segment_t *seg, size_t n)
{
    const lloc_real_t v = lc->sigma_bias_m * lc->sigma_bias_m;
    for (size_t i = 0; i < n; ++i) {
        lloc_cov2_t c = seg[i].line.cov;
        c.aa -= v * seg[i].dbias[0] * seg[i].dbias[0];
        c.ab -= v * seg[i].dbias[0] * seg[i].dbias[1];
        c.bb -= v * seg[i].dbias[1] * seg[i].dbias[1];
        if (lloc_cov2_is_psd(&c)) {
            seg[i].line.cov = c;  /* else (float rounding of a tiny remainder): keep the whole */
        }
    }
}

static void prv_fuse_scan(lloc_localizer_t *loc, const lloc_scan_t *scan, uint64_t scan_t_us, const lloc_pose_t *sensor,
                          const lloc_odom_delta_t *motion, lloc_loc_diag_t *diag)
{
    /* the segments live in the diag only: extracted there (sensor frame), carried into the robot
     * frame in place, matched from there (docs/localizer.md, "Memory"); each beam moved to where
     * the sensor was at the scan's time (lines.deskew) */
    lloc_segment_t *seg = diag->seg;
    size_t n = 0;
    const lloc_lines_twist_t tw = prv_sensor_twist(&loc->cfg.loc, motion);
    lloc_status_t st = lloc_lines_extract_moving(&loc->cfg.lines, scan, &tw, &loc->work, seg, LLOC_LOC_MAX_SEGMENTS,
                                                 &n, &diag->lines);
    if (st != LLOC_OK && st != LLOC_ERR_FULL && st != LLOC_ERR_DEGENERATE) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_SCAN_BAD, &loc->cnt.scans_bad);  /* a geometry prv_scan_sane let through */
        return;
    }
    uint32_t dropped = diag->lines.n_full;

    /* sensor -> robot frame: the same rigid transform (and Jacobian) as robot -> world, with the
     * sensor pose (mount, plus the carry of a late scan) as the "pose" and no pose uncertainty */
    size_t m = 0;
    for (size_t i = 0; i < n; ++i) {
        const lloc_segment_t s_sensor = seg[i];  /* m <= i: seg[m] may be seg[i] */
        if (lloc_map_segment_to_world(&s_sensor, sensor, NULL, &seg[m]) == LLOC_OK) {
            ++m;
        } else {
            ++dropped;
        }
    }
    diag->n_segments = (uint16_t)m;
    diag->segments_dropped = (uint16_t)(dropped > UINT16_MAX ? UINT16_MAX : dropped);

    lloc_pose_t pose;
    lloc_ekf_get_pose(&loc->ekf, &pose);
    if (loc->map.n == 0u) {
        if (loc->cfg.loc.map_source != LLOC_LOC_MAP_FIRST_SCAN) {
            lloc_loc_event(&diag->flags, LLOC_LOC_F_NO_MAP, &loc->cnt.scans_no_map);
            return;
        }
        /* paper §III.A.2: the map is the first scan, placed at the pose estimate; that pose's error
         * is shared by every line: the map's anchor, a consider state of the EKF (docs/ekf.md).
         * The part of each line's covariance that the LRF's range offset gives it is left out:
         * every later scan of the same wall carries nearly the same offset (it is in R there). */
        prv_drop_offset_part(&loc->cfg.lines, seg, m);
        size_t added = 0;
        st = lloc_map_build_anchored(&loc->map, seg, m, &pose, &loc->ekf.P[0][0], &added);
        lloc_ekf_consider_anchor(&loc->ekf, &loc->map.anchor);  /* the state is now in the map's frame */
        if (st == LLOC_ERR_FULL) {
            diag->flags |= LLOC_LOC_F_MAP_FULL;
        }
        if (added > 0u) {
            diag->flags |= LLOC_LOC_F_MAP_BUILT_NOW;
        }
        loc->cnt.map_lines = loc->map.n;
        loc->cnt.scans_used++;
        return;
    }

    if (loc->integ.state == LLOC_INTEG_LOST) {
        /* no line is fused into a lost estimate: the search gets the scan; when it accepts a
         * hypothesis the EKF restarts there and this scan's lines are fused at once */
        loc->searched = 1u;
        if (!prv_search_step(loc, seg, m, scan, sensor, diag)) {
            loc->cnt.scans_used++;
            return;
        }
        lloc_ekf_get_pose(&loc->ekf, &pose);
    }

    /* the lines seen from around the pose (all of them without an index), 3 sigma of x, y */
    const lloc_point_t at = {pose.x_m, pose.y_m};
    const lloc_real_t var_xy = loc->ekf.P[0][0] > loc->ekf.P[1][1] ? loc->ekf.P[0][0] : loc->ekf.P[1][1];
    const uint32_t clipped0 = loc->view.clipped;
    if (lloc_map_view(&loc->map, &at, LLOC_R(3.0) * LLOC_SQRT(var_xy), &loc->view) != LLOC_OK) {
        loc->view.n = 0u;  /* a non-finite pose: the EKF never keeps one */
    }
    loc->cnt.view_clipped += loc->view.clipped - clipped0;
    if (loc->view.outside != 0u) {
        loc->cnt.scans_off_grid++;
    }
    size_t np = 0;
    st = lloc_match_run(&loc->cfg.match, &loc->map, &loc->view, &pose, &loc->ekf.P[0][0], seg, m, diag->pairs,
                        LLOC_LOC_MAX_PAIRS, &np, &diag->match);
    if (st != LLOC_OK && st != LLOC_ERR_FULL) {
        np = 0u;  /* only a non-finite pose gets here, and the EKF never keeps one; FULL pairs are valid */
    }
    for (size_t k = 0; k < np; ++k) {
        const lloc_match_pair_t *pr = &diag->pairs[k];
        lloc_loc_update_t *u = &diag->upd[diag->n_updates++];
        u->local_idx = pr->local_idx;
        u->map_idx = pr->map_idx;
        /* eqs. 13-16 with the measured line and the map line, the map's error a consider state */
        if (lloc_ekf_update_map_line(&loc->ekf, &seg[pr->local_idx].line, &loc->map, pr->map_idx, &u->rec) ==
            LLOC_OK) {
            loc->cnt.lines_fused++;
        } else {
            loc->cnt.lines_rejected++;
        }
    }
    diag->n_pairs = (uint16_t)np;
    lloc_loc_event(&diag->flags, LLOC_LOC_F_SCAN_USED, &loc->cnt.scans_used);
    prv_scan_evidence(loc, &pose, sensor, seg, m, diag, scan_t_us);
}

/* The odometry's heading change from t_h to the newest entry (the cycle time), the cycle that holds
 * t_h taken pro rata (the time search: lloc_loc_hist_find). False when t_h lies before what the
 * history covers. */
static bool prv_hist_carry(const lloc_localizer_t *loc, uint64_t t_h64, lloc_real_t *dth)
{
    size_t n_after = 0u;
    int32_t num = 0;
    int32_t den = 0;
    if (!lloc_loc_hist_find(&loc->clk, t_h64, &n_after, &num, &den)) {
        return false;
    }
    lloc_real_t sum = LLOC_R(0.0);
    size_t k = loc->clk.hist_head;
    for (size_t n = 0; n < n_after; ++n) {
        sum += loc->hist_dtheta_rad[k];
        k = lloc_loc_hist_older(k);
    }
    if (den == 0) {
        *dth = sum;
    } else {
        const lloc_real_t f = (lloc_real_t)num / (lloc_real_t)den;
        *dth = sum + f * loc->hist_dtheta_rad[k];
    }
    return true;
}

static void prv_heading(lloc_localizer_t *loc, const lloc_loc_input_t *in, lloc_loc_diag_t *diag)
{
    if (!lloc_isfinite(in->heading_rad) || !lloc_isfinite(in->heading_var_rad2)) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_BAD, &loc->cnt.heading_nonfinite);
        return;
    }
    uint64_t age_us = 0u;
    if (!lloc_loc_heading_fresh(&loc->clk, &loc->cnt, &diag->flags, in->t_us, in->heading_t_us,
                                loc->cfg.loc.max_heading_age_us, &age_us)) {
        return;  /* stale or repeated */
    }
    /* the heading at its sample time, carried to the cycle time by the odometry since (its error
     * is already in P: S = P_theta + var stays on the safe side, docs/localizer.md) */
    lloc_real_t carry = LLOC_R(0.0);
    if (loc->cfg.loc.latency_comp != 0u && age_us > 0u && !prv_hist_carry(loc, in->heading_t_us, &carry)) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_STALE, &loc->cnt.headings_stale);
        return;
    }
    lloc_loc_heading_taken(&loc->clk, in->heading_t_us);
    const lloc_real_t var = in->heading_var_rad2 == LLOC_R(0.0) ? loc->cfg.ekf.heading_var_rad2 : in->heading_var_rad2;
    lloc_loc_update_t *u = &diag->upd[diag->n_updates++];
    u->local_idx = LLOC_LOC_IDX_NONE;
    u->map_idx = LLOC_LOC_IDX_NONE;
    const bool ok = lloc_ekf_update_heading(&loc->ekf, lloc_wrap_pi(in->heading_rad + carry), var, &u->rec) == LLOC_OK;
    if (ok) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_USED, &loc->cnt.headings_used);
    } else {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_REJECTED, &loc->cnt.headings_rejected);
    }
    if (loc->integ.state != LLOC_INTEG_LOST) {
        lloc_integ_heading(&loc->integ, &loc->cfg.integ, ok ? 1u : 0u);
    }
}

/* Odometry over (t_prev, t_now] into *d: zero motion on a jump (flagged, counted). At a re-anchor
 * the odometry gave up the last good reading: the wheels' travel since it is lost, not late. Zero
 * motion was predicted for that time, so P must hold what the wheels could have done in it (make
 * soak seed 6: 17 deg lost while turning, P still saying 1.5 deg, and the camera's one-sided
 * innovations taken as noise). */
static void prv_odometry(lloc_localizer_t *loc, const lloc_loc_input_t *in, lloc_real_t dt_s, lloc_odom_delta_t *d,
                         lloc_loc_diag_t *diag)
{
    const uint32_t reanchors = loc->odom.n_reanchors;
    const lloc_real_t unseen_s = loc->odom.since_anchor_s + dt_s;  /* since the last accepted reading */
    if (lloc_odom_update(&loc->odom, in->left_raw, in->right_raw, dt_s, d) == LLOC_OK) {
        return;
    }
    (void)memset(d, 0, sizeof *d);  /* a jump: the filter still predicts, with zero motion */
    d->dt_s = dt_s;
    lloc_loc_event(&diag->flags, LLOC_LOC_F_ODOM_REJECTED, &loc->cnt.odom_rejected);
    if (loc->odom.n_reanchors != reanchors) {
        diag->flags |= LLOC_LOC_F_ODOM_LOST;
        if (lloc_ekf_unseen_motion(&loc->ekf, loc->cfg.odom.max_wheel_speed_m_s * unseen_s) != LLOC_OK) {
            loc->cnt.predict_failed++;
        }
    }
}

lloc_status_t lloc_loc_step(lloc_localizer_t *loc, const lloc_loc_input_t *in, lloc_loc_diag_t *diag)
{
    if (loc == NULL || in == NULL || diag == NULL) {
        return LLOC_ERR_ARG;
    }
    prv_bind(loc);
    prv_diag_begin(diag, in->t_us);
    if (lloc_loc_time_backwards(&loc->clk, in->t_us)) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_TIME_BACKWARDS, &loc->cnt.time_backwards);
        prv_diag_end(loc, diag, LLOC_ERR_STATE);
        return LLOC_ERR_STATE;
    }
    const bool first = !loc->clk.primed;
    const lloc_loc_cfg_t *lc = &loc->cfg.loc;
    loc->cnt.cycles++;

    /* odometry over (t_prev, t_now]; the first step only primes the counters */
    const lloc_real_t dt_s = first ? LLOC_R(0.0) : (lloc_real_t)(in->t_us - loc->clk.t_prev_us) * LLOC_R(1e-6);
    lloc_odom_delta_t d;
    prv_odometry(loc, in, dt_s, &d, diag);
    if (first) {
        diag->flags |= LLOC_LOC_F_PRIMED;
    }
    if (loc->pose_pending != 0u) {
        loc->pose_pending = 0u;  /* the host's pose, at the start of the cycle it was given in */
        lloc_real_t P[LLOC_NX][LLOC_NX] = {{LLOC_R(0.0)}};
        P[LLOC_IX][LLOC_IX] = loc->pending_sigma_xy_m * loc->pending_sigma_xy_m;
        P[LLOC_IY][LLOC_IY] = P[LLOC_IX][LLOC_IX];
        P[LLOC_ITH][LLOC_ITH] = loc->pending_sigma_theta_rad * loc->pending_sigma_theta_rad;
        if (prv_new_pose(loc, &loc->pending_pose, &P[0][0]) == LLOC_OK) {
            lloc_loc_event(&diag->flags, LLOC_LOC_F_POSE_SET, &loc->cnt.poses_set);
        }
    }
    loc->searched = 0u;

    /* which scan, if any, is fused this cycle, and where in the cycle it lies */
    const lloc_scan_t *scan = NULL;
    lloc_real_t f = LLOC_R(1.0);
    lloc_real_t g = LLOC_R(0.0); /* share of the previous cycle's motion after a late scan's time */
    lloc_loc_when_t w;
    if (in->scan != NULL && lc->mode >= LLOC_LOC_MODE_LRF &&
        lloc_loc_pick_scan(&loc->clk, &loc->cnt, &diag->flags, in->t_us, in->scan->t_us, prv_scan_sane(in->scan),
                           lc->max_scan_age_us, lc->latency_comp, &w)) {
        scan = in->scan;
        /* the same quotients as the fractions' (x / x = 1, 0 / x = 0 exactly) */
        if (w.fnum != w.fden) {
            f = (lloc_real_t)w.fnum / (lloc_real_t)w.fden;
        }
        if (w.gnum != 0u) {
            g = w.gnum >= w.gden ? LLOC_R(1.0) : (lloc_real_t)w.gnum / (lloc_real_t)w.gden;
        }
    }

    /* predict (eqs. 1, 3-7), split at the scan's time when compensating latency */
    if (scan != NULL && f < LLOC_R(1.0)) {
        const lloc_odom_delta_t d1 = prv_scaled(&d, f);
        const lloc_odom_delta_t d2 = prv_scaled(&d, LLOC_R(1.0) - f);
        diag->flags |= LLOC_LOC_F_SPLIT;
        diag->scan_frac = f;
        if (!first) {
            prv_predict(loc, &d1);
        }
        const lloc_pose_t sensor = prv_sensor_pose(loc, g);
        prv_fuse_scan(loc, scan, loc->clk.last_scan_t_us, &sensor,
                      (diag->flags & LLOC_LOC_F_SCAN_LATE) != 0u ? &loc->prev_delta : &d, diag);
        if (!first) {
            prv_predict(loc, &d2);
        }
    } else {
        if (!first) {
            prv_predict(loc, &d);
        }
        if (scan != NULL) {
            const lloc_pose_t sensor = prv_sensor_pose(loc, LLOC_R(0.0));
            prv_fuse_scan(loc, scan, loc->clk.last_scan_t_us, &sensor,
                          (diag->flags & LLOC_LOC_F_SCAN_LATE) != 0u ? &loc->prev_delta : &d, diag);
        }
    }

    loc->hist_dtheta_rad[lloc_loc_hist_push(&loc->clk, in->t_us)] = d.dtheta_rad;
    if (in->heading_valid != 0u && lc->mode == LLOC_LOC_MODE_LRF_CAMERA) {
        prv_heading(loc, in, diag);
    }

    if (loc->integ.state == LLOC_INTEG_LOST && loc->searched == 0u) {
        (void)prv_search_step(loc, NULL, 0u, NULL, NULL, diag);  /* no scan: the search goes on working */
    }
    const uint8_t was = loc->integ.state;
    lloc_integ_cycle(&loc->integ, &loc->cfg.integ, &loc->ekf.P[0][0], in->t_us);
    if (was != LLOC_INTEG_LOST && loc->integ.state == LLOC_INTEG_LOST) {
        prv_become_lost(loc, 0u, false);  /* the monitor's verdict: P says so, the search starts */
    }
    loc->cnt.degraded = loc->integ.degraded_count;

    lloc_loc_clock_step_done(&loc->clk, in->t_us);
    loc->prev_delta = d;
    prv_diag_end(loc, diag, LLOC_OK);
    return LLOC_OK;
}
