/* app_core.h for the fixed-point localizer, lloc_localizer_fx_t (LLOC_CFG_FIXED 1; docs/app.md,
 * "The core: float or fixed point"). The app keeps lloc_config_t as the parameter store's master
 * copy and the float build's units on its links; this file converts between them and the core's
 * fixed units, and is the only app file that does.
 *
 * The conversions here are the real ones of the host tools (localizer_fx_real.h, map_fx_real.h,
 * fixed_real.h): they compute in lloc_real_t, soft float on a part without an FPU. Each is called
 * from one prv_ function below so that the integer-only ones (cfg_fx.h and its successors) can
 * replace them in one place. */
#include "app_core.h"

#if LLOC_CFG_FIXED

#include <stddef.h>

#include "lineloc/localizer_fx_real.h"
#include "lineloc/map_fx_real.h"

#if LLOC_CFG_RELOC
#error "the fixed core has no global localization: build it with LLOC_CFG_RELOC 0"
#endif

/* ---- the conversions (the one place to swap them for integer ones) ------------------------- */

static lloc_status_t prv_cfg_to_fx(const lloc_config_t *in, lloc_loc_fx_cfg_t *out, const char **bad_field)
{
    return lloc_loc_fx_cfg_from_real(in, out, bad_field);
}

static lloc_status_t prv_pose_to_fx(const lloc_pose_t *in, lloc_fx_pose_t *out)
{
    lloc_fx_stats_t fx = {0u, 0u};
    return lloc_fx_pose_from_real(in, out, &fx) == LLOC_OK ? LLOC_OK : LLOC_ERR_RANGE;
}

/* a variance in m^2 or rad^2 as Q40.24 mm^2 or mrad^2; LLOC_ERR_RANGE beyond the format */
static lloc_status_t prv_var_to_fx(lloc_real_t var, lloc_q40_24_t *out)
{
    lloc_fx_stats_t fx = {0u, 0u};
    *out = lloc_fx_q40_24_from_real(var, &fx);
    return fx.n_overflow == 0u && *out > 0 ? LLOC_OK : LLOC_ERR_RANGE;
}

static lloc_status_t prv_map_to_fx(const lloc_map_t *in, lloc_fx_map_t *out)
{
    lloc_fx_stats_t fx = {0u, 0u};
    return lloc_map_fx_from_real(in, out, &fx);
}

static lloc_status_t prv_input_to_fx(const lloc_loc_input_t *in, lloc_fx_scan_t *scan, lloc_loc_fx_input_t *out)
{
    return lloc_loc_fx_input_from_real(in, scan, out);
}

static void prv_pose_to_real(const lloc_fx_pose_t *in, lloc_pose_t *out) { lloc_fx_pose_to_real(in, out); }

static void prv_cov3_to_real(const lloc_q40_24_t in[3][3], lloc_real_t P[9]) { lloc_fx_cov3_to_real(in, P); }

/* Q40.24 milli-units (mrad, mm) to units (rad, m) */
static float prv_milli(lloc_q40_24_t v) { return (float)(lloc_fx_q_to_real(v, 24u) / LLOC_R(1000.0)); }

/* Q40.24 squared milli-units (mrad^2, mrad mm, mm^2) to units */
static float prv_micro(lloc_q40_24_t v) { return (float)lloc_fx_q40_24_to_real(v); }

/* Q40.24 plain numbers (NIS, ratios), Q2.30 shares */
static float prv_q24(lloc_q40_24_t v) { return (float)lloc_fx_q_to_real(v, 24u); }
static float prv_q30(lloc_q2_30_t v) { return (float)lloc_fx_q_to_real(v, 30u); }

static void prv_segment_to_real(const lloc_fx_segment_t *in, lloc_segment_t *out) { lloc_fx_segment_to_real(in, out); }

static void prv_pair_to_real(const lloc_match_fx_pair_t *in, lloc_match_pair_t *out)
{
    lloc_match_fx_pair_to_real(in, NULL, NULL, out);  /* the app sends no expected line */
}

/* ---- configuration ------------------------------------------------------------------------ */

const lloc_config_t *lloc_app_core_cfg(const lloc_app_t *app) { return &app->run_cfg; }

lloc_status_t lloc_app_core_cfg_check(const lloc_config_t *cfg, const char **bad_field)
{
    lloc_loc_fx_cfg_t fx;
    const lloc_status_t st = prv_cfg_to_fx(cfg, &fx, bad_field);
    if (st != LLOC_OK) {
        return st;
    }
    /* the start pose too: the fixed world is +-131 m (the float build takes LLOC_APP_MAX_POSE0_M) */
    if (!lloc_in_abs(cfg->app.x0_m, LLOC_APP_CORE_MAX_XY_M) || !lloc_in_abs(cfg->app.y0_m, LLOC_APP_CORE_MAX_XY_M)) {
        if (bad_field != NULL) {
            *bad_field = lloc_in_abs(cfg->app.x0_m, LLOC_APP_CORE_MAX_XY_M) ? "app.y0_m" : "app.x0_m";
        }
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

lloc_status_t lloc_app_core_init(lloc_app_t *app, const lloc_config_t *cfg)
{
    lloc_loc_fx_cfg_t fx;
    lloc_status_t st = prv_cfg_to_fx(cfg, &fx, NULL);
    const lloc_pose_t pose0 = {cfg->app.x0_m, cfg->app.y0_m, cfg->app.theta0_rad};
    lloc_fx_pose_t p0;
    if (st == LLOC_OK) {
        st = prv_pose_to_fx(&pose0, &p0);
    }
    if (st == LLOC_OK) {
        st = lloc_loc_fx_init(&app->loc, &fx, &p0);
    }
    if (st == LLOC_OK) {
        app->run_cfg = *cfg;
    }
    return st;
}

lloc_status_t lloc_app_core_set_cfg(lloc_app_t *app, const lloc_config_t *run)
{
    lloc_loc_fx_cfg_t fx;
    const lloc_status_t st = prv_cfg_to_fx(run, &fx, NULL);
    if (st != LLOC_OK) {
        return st;  /* the core keeps the configuration it has */
    }
    /* in place: the EKF and the monitor hold pointers into loc.cfg; the fields derived from the
     * restart-only parameters are those of the start (run keeps them) */
    app->loc.cfg = fx;
    app->run_cfg = *run;
    return LLOC_OK;
}

/* ---- map, pose, commands ------------------------------------------------------------------ */

lloc_status_t lloc_app_core_set_map(lloc_app_t *app, const lloc_map_t *map)
{
    lloc_status_t st = map->grid != NULL ? LLOC_ERR_RANGE : LLOC_OK;  /* no map index in the fixed core */
    if (st == LLOC_OK) {
        st = prv_map_to_fx(map, &app->loc.map);  /* in place; emptied on error */
    }
    if (st != LLOC_OK) {
        lloc_map_fx_init(&app->loc.map);
    }
    const lloc_status_t set = lloc_loc_fx_set_map(&app->loc, &app->loc.map);  /* resets the consider states */
    return st != LLOC_OK ? st : set;
}

#if LLOC_CFG_MAP_STORE
lloc_status_t lloc_app_core_use_stored(lloc_app_t *app, const lloc_map_store_t *ms)
{
    /* a real map that only attaches the bank's lines (its own store stays unused; posix only:
     * no fixed-point target has a map store yet) */
    lloc_map_t view;
    lloc_map_init(&view);
    const lloc_status_t st = lloc_map_store_attach(ms, &view);
    return st != LLOC_OK ? st : lloc_app_core_set_map(app, &view);
}

void lloc_app_core_clear_map(lloc_app_t *app)
{
    lloc_map_fx_init(&app->loc.map);
    if (lloc_loc_fx_set_map(&app->loc, &app->loc.map) != LLOC_OK) {
        app->stats.loc_errors++;  /* an empty map is always taken */
    }
}
#endif

uint16_t lloc_app_core_map_lines(const lloc_app_t *app) { return app->loc.map.n; }

lloc_status_t lloc_app_core_set_pose(lloc_app_t *app, const lloc_pose_t *pose, lloc_real_t sigma_xy_m,
                                     lloc_real_t sigma_theta_rad)
{
    /* lloc_loc_set_pose's checks in its order, then what the fixed formats hold */
    if (!lloc_isfinite(pose->x_m) || !lloc_isfinite(pose->y_m) || !lloc_isfinite(pose->theta_rad) ||
        !lloc_isfinite(sigma_xy_m) || !lloc_isfinite(sigma_theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    if (!(sigma_xy_m > LLOC_R(0.0)) || sigma_xy_m > LLOC_APP_CORE_MAX_SIGMA_XY_M || !(sigma_theta_rad > LLOC_R(0.0)) ||
        sigma_theta_rad > LLOC_R(3.14159265) || !lloc_in_abs(pose->x_m, LLOC_APP_CORE_MAX_XY_M) ||
        !lloc_in_abs(pose->y_m, LLOC_APP_CORE_MAX_XY_M)) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_pose_t p;
    lloc_q40_24_t var_xy = 0;
    lloc_q40_24_t var_th = 0;
    lloc_status_t st = prv_pose_to_fx(pose, &p);
    if (st == LLOC_OK) {
        st = prv_var_to_fx(sigma_xy_m * sigma_xy_m, &var_xy);
    }
    if (st == LLOC_OK) {
        st = prv_var_to_fx(sigma_theta_rad * sigma_theta_rad, &var_th);
    }
    return st != LLOC_OK ? st : lloc_loc_fx_set_pose(&app->loc, &p, var_xy, var_th);
}

lloc_status_t lloc_app_core_relocalize(lloc_app_t *app)
{
    (void)app;
    return LLOC_ERR_STATE;  /* no search in the fixed core: a pose must come from the host */
}

void lloc_app_core_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status)
{
    *state = app->loc.integ.state;
    *reloc_status = LLOC_RELOC_IDLE;
}

/* ---- the cycle ---------------------------------------------------------------------------- */

lloc_status_t lloc_app_core_step(lloc_app_t *app)
{
    lloc_loc_fx_input_t in;
    lloc_status_t conv = prv_input_to_fx(&app->in, &app->scan_fx, &in);
    if (conv != LLOC_OK) {
        /* a scan or heading the fixed formats cannot take (non-finite: the drivers never give
         * one): the cycle runs on the encoders alone, and the status says why */
        lloc_loc_input_t bare = app->in;
        bare.scan = NULL;
        bare.heading_valid = 0u;
        if (prv_input_to_fx(&bare, &app->scan_fx, &in) != LLOC_OK) {
            app->diag.status = conv;
            return conv;  /* unreachable: the encoder counters always convert */
        }
    }
    const lloc_status_t st = lloc_loc_fx_step(&app->loc, &in, &app->diag);
    if (conv != LLOC_OK && st == LLOC_OK) {
        app->diag.status = conv;  /* LOC_ERROR in the app's flags, counted in loc_errors */
    }
    return conv != LLOC_OK ? conv : st;
}

void lloc_app_core_summary(const lloc_app_t *app, lloc_app_core_sum_t *out)
{
    out->t_us = app->diag.t_us;
    out->status = app->diag.status;
    out->flags = app->diag.flags;
    out->integ_state = app->diag.integ_state;
    out->primed = app->loc.primed;
}

const lloc_loc_counters_t *lloc_app_core_counters(const lloc_app_t *app) { return &app->diag.counters; }

/* ---- telemetry ---------------------------------------------------------------------------- */

void lloc_app_core_pose_real(const lloc_app_t *app, lloc_pose_t *pose, lloc_real_t P[9])
{
    prv_pose_to_real(&app->diag.pose, pose);
    prv_cov3_to_real(app->diag.P, P);
}

void lloc_app_core_pose_msg(const lloc_app_t *app, lloc_hl_pose_t *p)
{
    lloc_pose_t pose;
    lloc_real_t P[9];
    lloc_app_core_pose_real(app, &pose, P);
    p->x_m = (float)pose.x_m;
    p->y_m = (float)pose.y_m;
    p->theta_rad = (float)pose.theta_rad;
    p->p_xx_m2 = (float)P[0];
    p->p_xy_m2 = (float)P[1];
    p->p_xt_m_rad = (float)P[2];
    p->p_yy_m2 = (float)P[4];
    p->p_yt_m_rad = (float)P[5];
    p->p_tt_rad2 = (float)P[8];
}

void lloc_app_core_integ_msg(const lloc_app_t *app, lloc_hl_integ_t *g)
{
    const lloc_loc_fx_diag_t *dg = &app->diag;
    g->flags = dg->flags;
    g->state = dg->integ_state;
    g->reasons = dg->integ_reasons;
    g->reloc_status = LLOC_RELOC_IDLE;  /* no search: the float build's values without one */
    g->reloc_reason = 0u;
    g->n_hyp = 0u;
    g->bad_ms = dg->integ_bad_ms;
    g->explained_share = prv_q30(dg->explained_share_q30);  /* none: -1, as the float build */
    g->nis_mean = prv_q24(dg->nis_mean_q24);
    g->best_score = 0.0f;
    g->second_score = 0.0f;
    g->best_x_m = 0.0f;
    g->best_y_m = 0.0f;
    g->best_theta_rad = 0.0f;
    g->reloc_ops = 0u;
    g->lost = dg->counters.lost;
    g->degraded = dg->counters.degraded;
    g->reloc_found = dg->counters.reloc_found;
    g->reloc_refused = dg->counters.reloc_refused;
    g->poses_set = dg->counters.poses_set;
}

uint16_t lloc_app_core_n_segments(const lloc_app_t *app)
{
    const uint16_t n = app->diag.n_segments;
    return n > LLOC_LOC_MAX_SEGMENTS ? (uint16_t)LLOC_LOC_MAX_SEGMENTS : n;
}

void lloc_app_core_segment(const lloc_app_t *app, uint16_t i, lloc_hl_segment_t *o)
{
    lloc_segment_t g;
    prv_segment_to_real(&app->diag.seg[i], &g);
    o->x1_m = (float)g.p1.x_m;
    o->y1_m = (float)g.p1.y_m;
    o->x2_m = (float)g.p2.x_m;
    o->y2_m = (float)g.p2.y_m;
    o->psi_rad = (float)g.line.angle_rad;
    o->rho_m = (float)g.line.dist_m;
    o->cov_pp_rad2 = (float)g.line.cov.aa;
    o->cov_pr_rad_m = (float)g.line.cov.ab;
    o->cov_rr_m2 = (float)g.line.cov.bb;
    o->n_points = g.n_points;
    o->first_beam = g.first_beam;
    o->last_beam = g.last_beam;
}

uint16_t lloc_app_core_n_pairs(const lloc_app_t *app)
{
    const uint16_t n = app->diag.n_pairs;
    return n > LLOC_LOC_MAX_PAIRS ? (uint16_t)LLOC_LOC_MAX_PAIRS : n;
}

void lloc_app_core_pair(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o)
{
    const lloc_loc_fx_diag_t *dg = &app->diag;
    lloc_match_pair_t m;
    prv_pair_to_real(&dg->pairs[i], &m);
    o->local_idx = m.local_idx;
    o->map_idx = m.map_idx;
    o->flags = (uint8_t)(LLOC_HL_PAIR_OVERLAP | LLOC_HL_PAIR_PSI | LLOC_HL_PAIR_RHO |
                         (app->run_cfg.match.use_mahalanobis != 0u ? LLOC_HL_PAIR_MAHAL : 0u));
    for (uint16_t u = 0; u < dg->n_updates && u < LLOC_LOC_MAX_UPDATES; ++u) {
        const lloc_loc_fx_update_t *up = &dg->upd[u];
        if (up->local_idx == m.local_idx && up->map_idx == m.map_idx && up->rec.result == LLOC_OK) {
            o->flags = (uint8_t)(o->flags | LLOC_HL_PAIR_ACCEPTED);
        }
    }
    o->d_psi_rad = (float)m.d_psi_rad;
    o->d_rho_m = (float)m.d_rho_m;
    o->overlap_m = (float)(m.o_ab_m > m.o_cd_m ? m.o_ab_m : m.o_cd_m);
    o->mahal2 = (float)m.mahal2;
}

uint16_t lloc_app_core_n_updates(const lloc_app_t *app)
{
    const uint16_t n = app->diag.n_updates;
    return n > LLOC_LOC_MAX_UPDATES ? (uint16_t)LLOC_LOC_MAX_UPDATES : n;
}

void lloc_app_core_update(const lloc_app_t *app, uint16_t i, lloc_hl_update_t *o)
{
    const lloc_ekf_fx_rec_t *r = &app->diag.upd[i].rec;
    o->kind = r->kind;
    o->dim = r->dim;
    o->result = r->result;
    o->innov[0] = prv_milli(r->innov[0]);  /* psi mrad or heading mrad */
    o->innov[1] = r->dim == 2u ? prv_milli(r->innov[1]) : 0.0f;  /* rho mm */
    o->s_aa = prv_micro(r->S.aa);
    o->s_ab = r->dim == 2u ? prv_micro(r->S.ab) : 0.0f;
    o->s_bb = r->dim == 2u ? prv_micro(r->S.bb) : 0.0f;
    o->nis = prv_q24(r->nis);
    o->test_ratio = prv_q24(r->test_ratio);
}

uint32_t lloc_app_core_lines_fused(const lloc_app_t *app)
{
    uint32_t lines = 0u;
    for (uint16_t i = 0; i < app->diag.n_updates && i < LLOC_LOC_MAX_UPDATES; ++i) {
        if (app->diag.upd[i].rec.kind == LLOC_MEAS_LINE && app->diag.upd[i].rec.result == LLOC_OK) {
            lines++;
        }
    }
    return lines;
}

/* the EKF's counters are lloc_ekf_stats_t's in its order, then rejected_overflow (0x0108) */
_Static_assert(sizeof(lloc_ekf_fx_stats_t) == sizeof(lloc_ekf_stats_t) + sizeof(uint32_t) &&
                   offsetof(lloc_ekf_fx_stats_t, rejected_overflow) == sizeof(lloc_ekf_stats_t),
               "fixed EKF stats extend the float ones");
_Static_assert(sizeof(((lloc_localizer_fx_t *)NULL)->fx_overflow_total) == sizeof(uint32_t), "one u32 counter");

size_t lloc_app_core_cnt_blocks(const lloc_app_t *app, lloc_app_cnt_block_t out[LLOC_APP_CORE_CNT_BLOCKS])
{
    out[0].base = LLOC_HL_CNT_EKF_BASE;
    out[0].fields = &app->loc.ekf.stats;
    out[0].size = sizeof app->loc.ekf.stats;
    out[1].base = LLOC_APP_CNT_LOC_BASE;
    out[1].fields = &app->diag.counters;
    out[1].size = sizeof app->diag.counters;
    out[2].base = LLOC_APP_CNT_FX_BASE;
    out[2].fields = &app->loc.fx_overflow_total;
    out[2].size = sizeof app->loc.fx_overflow_total;
    return 3u;
}

#else
/* the float build: app_core_float.c (ISO C wants a declaration in every translation unit) */
typedef int lloc_app_core_fx_unused_t;
#endif
