/* The telemetry packing of app_core.h that does not depend on the core (docs/app.md, "The core:
 * float or fixed point"): one piece of code for both builds. The values come in the float build's
 * types from the core file (app_core_float.c, or app_core_fx.c: its fixed values rounded once to
 * binary32, wire_fx.h), the counts and the pairs' flags from the diagnostics, whose fields have the
 * same names in both builds (lloc_loc_diag_t, lloc_loc_fx_diag_t). Calls the core file only. */
#include "app_core.h"

/* a count of the diagnostics, at most its array's capacity */
static uint16_t prv_count(uint16_t n, size_t cap) { return n > cap ? (uint16_t)cap : n; }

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

uint16_t lloc_app_core_n_segments(const lloc_app_t *app)
{
    return prv_count(app->diag.n_segments, LLOC_LOC_MAX_SEGMENTS);
}

void lloc_app_core_segment(const lloc_app_t *app, uint16_t i, lloc_hl_segment_t *o)
{
    lloc_segment_t g;
    lloc_app_core_segment_real(app, i, &g);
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
    return prv_count(app->diag.n_pairs, LLOC_LOC_MAX_PAIRS);
}

void lloc_app_core_pair(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o)
{
    const uint16_t local = app->diag.pairs[i].local_idx;
    const uint16_t map = app->diag.pairs[i].map_idx;
    o->local_idx = local;
    o->map_idx = map;
    /* every listed pair passed the matching tests */
    o->flags = (uint8_t)(LLOC_HL_PAIR_OVERLAP | LLOC_HL_PAIR_PSI | LLOC_HL_PAIR_RHO |
                         (lloc_app_core_cfg(app)->match.use_mahalanobis != 0u ? LLOC_HL_PAIR_MAHAL : 0u));
    for (uint16_t u = 0; u < app->diag.n_updates && u < LLOC_LOC_MAX_UPDATES; ++u) {
        if (app->diag.upd[u].local_idx == local && app->diag.upd[u].map_idx == map &&
            app->diag.upd[u].rec.result == LLOC_OK) {
            o->flags = (uint8_t)(o->flags | LLOC_HL_PAIR_ACCEPTED);
        }
    }
    lloc_app_core_pair_real(app, i, o);
}

uint16_t lloc_app_core_n_updates(const lloc_app_t *app)
{
    return prv_count(app->diag.n_updates, LLOC_LOC_MAX_UPDATES);
}

void lloc_app_core_update(const lloc_app_t *app, uint16_t i, lloc_hl_update_t *o)
{
    lloc_ekf_rec_t r;
    lloc_app_core_update_real(app, i, &r);
    o->kind = r.kind;
    o->dim = r.dim;
    o->result = r.result;
    o->innov[0] = (float)r.innov[0];
    o->innov[1] = r.dim == 2u ? (float)r.innov[1] : 0.0f;
    o->s_aa = (float)r.S.aa;
    o->s_ab = r.dim == 2u ? (float)r.S.ab : 0.0f;
    o->s_bb = r.dim == 2u ? (float)r.S.bb : 0.0f;
    o->nis = (float)r.nis;
    o->test_ratio = (float)r.test_ratio;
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

const lloc_loc_counters_t *lloc_app_core_counters(const lloc_app_t *app) { return &app->diag.counters; }
