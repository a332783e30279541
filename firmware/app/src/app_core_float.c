/* app_core.h for the float (or double) localizer, lloc_localizer_t (LLOC_CFG_FIXED 0): the calls
 * and the telemetry packing the app files made themselves before the fixed build existed, moved
 * here unchanged (the float firmware's bytes on every link are the same). */
#include "app_core.h"

#if !LLOC_CFG_FIXED

#include <string.h>

const lloc_config_t *lloc_app_core_cfg(const lloc_app_t *app) { return &app->loc.cfg; }

lloc_status_t lloc_app_core_cfg_check(const lloc_config_t *cfg, const char **bad_field)
{
    (void)cfg;
    if (bad_field != NULL) {
        *bad_field = NULL;
    }
    return LLOC_OK;  /* the float core runs every valid configuration */
}

lloc_status_t lloc_app_core_init(lloc_app_t *app, const lloc_config_t *cfg)
{
    const lloc_pose_t pose0 = {cfg->app.x0_m, cfg->app.y0_m, cfg->app.theta0_rad};
    return lloc_loc_init(&app->loc, cfg, &pose0);
}

lloc_status_t lloc_app_core_set_cfg(lloc_app_t *app, const lloc_config_t *run)
{
    app->loc.cfg = *run;  /* the localizer re-reads its config copy every step */
    return LLOC_OK;
}

lloc_status_t lloc_app_core_set_map(lloc_app_t *app, const lloc_map_t *map)
{
    return lloc_loc_set_map(&app->loc, map);
}

#if LLOC_CFG_MAP_STORE
lloc_status_t lloc_app_core_use_stored(lloc_app_t *app, const lloc_map_store_t *ms)
{
    /* in place: the localizer's own map attaches the bank */
    lloc_status_t st = lloc_map_store_attach(ms, &app->loc.map);
    if (st == LLOC_OK) {
        st = lloc_loc_set_map(&app->loc, &app->loc.map);
    }
    return st;
}

void lloc_app_core_clear_map(lloc_app_t *app)
{
    lloc_map_init(&app->loc.map);
    if (lloc_loc_set_map(&app->loc, &app->loc.map) != LLOC_OK) {
        app->stats.loc_errors++;  /* an empty map is always taken */
    }
}
#endif

uint16_t lloc_app_core_map_lines(const lloc_app_t *app) { return lloc_loc_map(&app->loc)->n; }

/* The first argument lloc_loc_set_pose refuses, in its order: non-finite, then the ranges. */
static uint8_t prv_bad_arg(const lloc_real_t a[5])
{
    for (uint8_t i = 0; i < 5u; ++i) {
        if (!lloc_isfinite(a[i])) {
            return (uint8_t)(LLOC_HL_CMD_ARG_X + i);
        }
    }
    if (!(a[0] >= -LLOC_APP_CORE_MAX_XY_M && a[0] <= LLOC_APP_CORE_MAX_XY_M)) {
        return LLOC_HL_CMD_ARG_X;
    }
    if (!(a[1] >= -LLOC_APP_CORE_MAX_XY_M && a[1] <= LLOC_APP_CORE_MAX_XY_M)) {
        return LLOC_HL_CMD_ARG_Y;
    }
    if (!(a[3] > LLOC_R(0.0) && a[3] <= LLOC_APP_CORE_MAX_SIGMA_XY_M)) {
        return LLOC_HL_CMD_ARG_SIGMA_XY;
    }
    return LLOC_HL_CMD_ARG_SIGMA_THETA;  /* the only one left */
}

lloc_status_t lloc_app_core_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *bad_arg)
{
    const lloc_pose_t pose = {a[0], a[1], a[2]};
    const lloc_status_t st = lloc_loc_set_pose(&app->loc, &pose, a[3], a[4]);
    *bad_arg = st == LLOC_ERR_NONFINITE || st == LLOC_ERR_RANGE ? prv_bad_arg(a) : LLOC_HL_CMD_ARG_NONE;
    return st;
}

lloc_status_t lloc_app_core_relocalize(lloc_app_t *app) { return lloc_loc_relocalize(&app->loc); }

void lloc_app_core_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status)
{
    *state = app->loc.integ.state;
#if LLOC_CFG_RELOC
    *reloc_status = app->loc.reloc.status;
#else
    *reloc_status = LLOC_RELOC_IDLE;
#endif
}

lloc_status_t lloc_app_core_step(lloc_app_t *app, const lloc_app_scan_t *scan)
{
    app->in.scan = scan;
    return lloc_loc_step(&app->loc, &app->in, &app->diag);
}

lloc_status_t lloc_app_core_scan_chunk(const lloc_app_scan_t *scan, uint16_t scan_id, uint16_t first_beam,
                                       lloc_hl_msg_t *msg)
{
    return lloc_hostlink_scan_chunk(scan, scan_id, first_beam, msg);
}

void lloc_app_core_summary(const lloc_app_t *app, lloc_app_core_sum_t *out)
{
    out->t_us = app->diag.t_us;
    out->status = app->diag.status;
    out->flags = app->diag.flags;
    out->integ_state = app->diag.integ.state;
    out->primed = app->loc.clk.primed;
}

void lloc_app_core_pose_real(const lloc_app_t *app, lloc_pose_t *pose, lloc_real_t P[9])
{
    *pose = app->diag.pose;
    (void)memcpy(P, &app->diag.P[0][0], 9u * sizeof P[0]);
}

void lloc_app_core_integ_msg(const lloc_app_t *app, lloc_hl_integ_t *g)
{
    const lloc_loc_diag_t *dg = &app->diag;
    const lloc_loc_integ_t *ig = &dg->integ;
    g->flags = dg->flags;
    g->state = ig->state;
    g->reasons = ig->reasons;
    g->reloc_status = ig->reloc_status;
    g->reloc_reason = ig->reloc_reason;
    g->n_hyp = ig->n_hyp;
    g->bad_ms = ig->bad_ms;
    g->explained_share = (float)ig->explained_share;
    g->nis_mean = (float)ig->nis_mean;
    g->best_score = (float)ig->best_score;
    g->second_score = (float)ig->second_score;
    g->best_x_m = (float)ig->best_pose.x_m;
    g->best_y_m = (float)ig->best_pose.y_m;
    g->best_theta_rad = (float)ig->best_pose.theta_rad;
    g->reloc_ops = ig->reloc_ops;
    g->lost = dg->counters.lost;
    g->degraded = dg->counters.degraded;
    g->reloc_found = dg->counters.reloc_found;
    g->reloc_refused = dg->counters.reloc_refused;
    g->poses_set = dg->counters.poses_set;
}

void lloc_app_core_segment_real(const lloc_app_t *app, uint16_t i, lloc_segment_t *s) { *s = app->diag.seg[i]; }

void lloc_app_core_update_real(const lloc_app_t *app, uint16_t i, lloc_ekf_rec_t *r) { *r = app->diag.upd[i].rec; }

void lloc_app_core_pair_real(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o)
{
    const lloc_match_pair_t *m = &app->diag.pairs[i];
    o->d_psi_rad = (float)m->d_psi_rad;
    o->d_rho_m = (float)m->d_rho_m;
    o->overlap_m = (float)(m->o_ab_m > m->o_cd_m ? m->o_ab_m : m->o_cd_m);  /* both must be < T */
    o->mahal2 = (float)m->mahal2;
}

_Static_assert(sizeof(lloc_loc_counters_t) % sizeof(uint32_t) == 0u, "localizer counters are u32 fields");
_Static_assert(sizeof(lloc_ekf_stats_t) % sizeof(uint32_t) == 0u, "ekf stats are u32 fields");

size_t lloc_app_core_cnt_blocks(const lloc_app_t *app, lloc_app_cnt_block_t out[LLOC_APP_CORE_CNT_BLOCKS])
{
    out[0].base = LLOC_HL_CNT_EKF_BASE;
    out[0].fields = &app->loc.ekf.stats;
    out[0].size = sizeof app->loc.ekf.stats;
    out[1].base = LLOC_APP_CNT_LOC_BASE;
    out[1].fields = &app->diag.counters;
    out[1].size = sizeof app->diag.counters;
    return 2u;
}

#else
/* the fixed build: app_core_fx.c (ISO C wants a declaration in every translation unit) */
typedef int lloc_app_core_float_unused_t;
#endif
