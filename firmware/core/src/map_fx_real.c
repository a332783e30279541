/* Conversions between the fixed map/pose/covariances and lloc_real_t (map_fx_real.h): host tools
 * and tests. Not part of a fixed-point image. */
#include "lineloc/map_fx_real.h"

#include <string.h>

#define PRV_MILLI LLOC_R(1000.0)
#define PRV_MICRO_INV LLOC_R(1.0e6)

static lloc_fx_stats_t *prv_st(lloc_fx_stats_t *fx, lloc_fx_stats_t *local)
{
    lloc_fx_stats_reset(local);
    return fx != NULL ? fx : local;
}

/* metres -> Q18.14 mm, saturated and counted */
static lloc_q18_14_t prv_mm_q14(lloc_real_t m, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(lloc_fx_q_from_real(m * PRV_MILLI, 14u, st), st);
}

static lloc_real_t prv_m(lloc_q18_14_t v)
{
    return lloc_fx_q_to_real(v, 14u) / PRV_MILLI;
}

static lloc_status_t prv_status(const lloc_fx_stats_t *st, uint32_t before)
{
    return st->n_overflow != before ? LLOC_ERR_OVERFLOW : LLOC_OK;
}

lloc_status_t lloc_fx_pose_from_real(const lloc_pose_t *in, lloc_fx_pose_t *out, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_st(fx, &local);
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(in->x_m) || !lloc_isfinite(in->y_m) || !lloc_isfinite(in->theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    out->x_mm_q14 = prv_mm_q14(in->x_m, st);
    out->y_mm_q14 = prv_mm_q14(in->y_m, st);
    out->theta_bam32 = lloc_fx_bam32_from_rad(in->theta_rad);
    return prv_status(st, before);
}

void lloc_fx_pose_to_real(const lloc_fx_pose_t *in, lloc_pose_t *out)
{
    out->x_m = prv_m(in->x_mm_q14);
    out->y_m = prv_m(in->y_mm_q14);
    out->theta_rad = lloc_fx_bam32_to_rad(in->theta_bam32);
}

lloc_q40_24_t lloc_fx_q40_24_from_real(lloc_real_t v, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    return lloc_fx_q_from_real(v * PRV_MICRO_INV, 24u, prv_st(fx, &local));
}

lloc_real_t lloc_fx_q40_24_to_real(lloc_q40_24_t v)
{
    return lloc_fx_q_to_real(v, 24u) / PRV_MICRO_INV;
}

lloc_status_t lloc_fx_cov2_from_real(const lloc_cov2_t *in, lloc_fx_cov2_t *out, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_st(fx, &local);
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_cov2_finite(in)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    out->aa = lloc_fx_q40_24_from_real(in->aa, st);
    out->ab = lloc_fx_q40_24_from_real(in->ab, st);
    out->bb = lloc_fx_q40_24_from_real(in->bb, st);
    return prv_status(st, before);
}

void lloc_fx_cov2_to_real(const lloc_fx_cov2_t *in, lloc_cov2_t *out)
{
    out->aa = lloc_fx_q40_24_to_real(in->aa);
    out->ab = lloc_fx_q40_24_to_real(in->ab);
    out->bb = lloc_fx_q40_24_to_real(in->bb);
}

lloc_status_t lloc_fx_cov3_from_real(const lloc_real_t *P3x3, lloc_q40_24_t out[3][3], lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_st(fx, &local);
    if (P3x3 == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    for (int i = 0; i < 9; ++i) {
        if (!lloc_isfinite(P3x3[i])) {
            return LLOC_ERR_NONFINITE;
        }
    }
    const uint32_t before = st->n_overflow;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            out[i][j] = lloc_fx_q40_24_from_real(P3x3[3 * i + j], st);
        }
    }
    return prv_status(st, before);
}

void lloc_fx_cov3_to_real(const lloc_q40_24_t in[3][3], lloc_real_t *P3x3)
{
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            P3x3[3 * i + j] = lloc_fx_q40_24_to_real(in[i][j]);
        }
    }
}

static void prv_point_from_real(const lloc_point_t *in, lloc_fx_point_t *out, lloc_fx_stats_t *st)
{
    out->x_mm_q14 = prv_mm_q14(in->x_m, st);
    out->y_mm_q14 = prv_mm_q14(in->y_m, st);
}

static void prv_point_to_real(const lloc_fx_point_t *in, lloc_point_t *out)
{
    out->x_m = prv_m(in->x_mm_q14);
    out->y_m = prv_m(in->y_mm_q14);
}

lloc_status_t lloc_fx_mapline_from_segment(const lloc_segment_t *in, lloc_fx_mapline_t *out, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_st(fx, &local);
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_segment_finite(in)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    prv_point_from_real(&in->p1, &out->p1, st);
    prv_point_from_real(&in->p2, &out->p2, st);
    out->alpha_bam32 = lloc_fx_bam32_from_rad(in->line.angle_rad);
    out->r_mm_q14 = prv_mm_q14(in->line.dist_m, st);
    const lloc_status_t cs = lloc_fx_cov2_from_real(&in->line.cov, &out->cov, st);
    if (cs != LLOC_OK || st->n_overflow != before) {
        return LLOC_ERR_OVERFLOW;
    }
    return lloc_map_fx_line_valid(out) ? LLOC_OK : LLOC_ERR_DEGENERATE;
}

void lloc_fx_mapline_to_segment(const lloc_fx_mapline_t *in, lloc_segment_t *out)
{
    (void)memset(out, 0, sizeof *out);
    prv_point_to_real(&in->p1, &out->p1);
    prv_point_to_real(&in->p2, &out->p2);
    out->line.angle_rad = lloc_fx_bam32_to_rad(in->alpha_bam32);
    out->line.dist_m = prv_m(in->r_mm_q14);
    lloc_fx_cov2_to_real(&in->cov, &out->line.cov);
}

lloc_status_t lloc_fx_maplines_from_real(const lloc_map_t *in, lloc_fx_mapline_t *out, size_t cap, lloc_fx_stats_t *fx)
{
    if (in == NULL || (out == NULL && in->n > 0u)) {
        return LLOC_ERR_ARG;
    }
    if ((size_t)in->n > cap) {
        return LLOC_ERR_FULL;
    }
    const lloc_segment_t *lines = lloc_map_lines(in);
    for (uint16_t i = 0; i < in->n; ++i) {
        const lloc_status_t s = lloc_fx_mapline_from_segment(&lines[i], &out[i], fx);
        if (s != LLOC_OK) {
            return s;
        }
    }
    return LLOC_OK;
}

lloc_status_t lloc_map_fx_from_real(const lloc_map_t *in, lloc_fx_map_t *out, lloc_fx_stats_t *fx)
{
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_map_fx_init(out);
    lloc_status_t s = lloc_fx_maplines_from_real(in, out->store, LLOC_CFG_MAP_STORE_LINES, fx);
    if (s == LLOC_OK && in->anchor.on != 0u) {
        s = lloc_fx_pose_from_real(&in->anchor.pose, &out->anchor_pose, fx);
        if (s == LLOC_OK) {
            s = lloc_fx_cov3_from_real(&in->anchor.P[0][0], out->anchor_P, fx);
        }
        out->anchor_on = 1u;
    }
    if (s != LLOC_OK) {
        lloc_map_fx_init(out);
        return s;
    }
    out->n = in->n;
    return LLOC_OK;
}

void lloc_fx_expected_to_real(const lloc_fx_expected_t *in, lloc_nline_t *line, lloc_real_t H[2][3])
{
    line->angle_rad = lloc_fx_bam32_to_rad(in->psi_bam32);
    line->dist_m = prv_m(in->rho_mm_q14);
    lloc_fx_cov2_to_real(&in->cov, &line->cov);
    if (H != NULL) {
        /* mm/mm and mrad/mrad are m/m and rad/rad */
        for (int i = 0; i < 2; ++i) {
            for (int j = 0; j < 3; ++j) {
                H[i][j] = lloc_fx_q_to_real(in->H_q30[i][j], 30u);
            }
        }
    }
}

lloc_status_t lloc_fx_segment_from_real(const lloc_segment_t *in, lloc_fx_segment_t *out, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_st(fx, &local);
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_segment_finite(in)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    (void)memset(out, 0, sizeof *out);
    prv_point_from_real(&in->p1, &out->p1, st);
    prv_point_from_real(&in->p2, &out->p2, st);
    out->psi_bam32 = lloc_fx_bam32_from_rad(in->line.angle_rad);
    out->rho_mm_q14 = prv_mm_q14(in->line.dist_m, st);
    out->cov_psi2_q50 = lloc_fx_q_from_real(in->line.cov.aa, 50u, st);
    out->cov_psi_rho_q40 = lloc_fx_q_from_real(in->line.cov.ab * PRV_MILLI, 40u, st);
    out->cov_rho2_q28 = lloc_fx_q_from_real(in->line.cov.bb * (PRV_MILLI * PRV_MILLI), 28u, st);
    out->dpsi_db_q40 = lloc_fx_q_from_real(in->dbias[0] / PRV_MILLI, 40u, st);
    out->drho_db_q30 = lloc_fx_q_from_real(in->dbias[1], 30u, st);
    out->n_points = in->n_points;
    out->first_beam = in->first_beam;
    out->last_beam = in->last_beam;
    out->threshold_mm_q14 = prv_mm_q14(in->threshold_m, st);
    return prv_status(st, before);
}

/* round(v) of a double known to fit */
static int64_t prv_round_d(double v)
{
    return (int64_t)llround(v);
}

lloc_status_t lloc_match_fx_cfg_from_real(const lloc_match_cfg_t *in, lloc_match_fx_cfg_t *out)
{
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_match_cfg_validate(in, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const double bam_per_rad = 4294967296.0 / 6.283185307179586476925;
    lloc_match_fx_cfg_t c;
    c.overlap_t_mm_q14 = prv_mm_q14(in->overlap_t_m, &st);
    c.t_rho_mm2_q28 = (uint64_t)prv_round_d((double)in->t_rho_m2 * 1.0e6 * 268435456.0);
    c.t_psi_bam2 = (uint64_t)prv_round_d((double)in->t_psi_rad2 * bam_per_rad * bam_per_rad);
    c.use_mahalanobis = in->use_mahalanobis;
    c.chi2_q24 = prv_round_d((double)lloc_chi2_quantile(2u, in->mahal_prob) * 16777216.0);
    c.ambiguity_ratio_q30 = (lloc_q2_30_t)prv_round_d((double)in->ambiguity_ratio * 1073741824.0);
    c.overlap_sigmas_q16 = (uint32_t)prv_round_d((double)in->overlap_sigmas * 65536.0);
    c.overlap_margin_mm_q14 = prv_mm_q14(in->overlap_margin_m, &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_match_fx_cfg_validate(&c, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

static lloc_real_t prv_m64(int64_t v_q14)
{
    return lloc_fx_q_to_real(v_q14, 14u) / PRV_MILLI;
}

void lloc_match_fx_pair_to_real(const lloc_match_fx_pair_t *in, const lloc_fx_pose_t *pose, const lloc_fx_map_t *map,
                                lloc_match_pair_t *out)
{
    (void)memset(out, 0, sizeof *out);
    out->local_idx = in->local_idx;
    out->map_idx = in->map_idx;
    out->o_ab_m = lloc_fx_q_to_real(in->o_ab_mm_q20, 20u) / PRV_MILLI;
    out->o_cd_m = lloc_fx_q_to_real(in->o_cd_mm_q20, 20u) / PRV_MILLI;
    out->d_psi_rad = lloc_fx_bam32_to_rad(in->d_psi_bam32);
    out->d_rho_m = prv_m64(in->d_rho_mm_q14);
    out->mahal2 = lloc_fx_q_to_real(in->mahal2_q32, 32u);
    out->cost = lloc_fx_q_to_real(in->cost_q32, 32u);
    if (pose == NULL || map == NULL || in->map_idx >= map->n) {
        return;
    }
    const lloc_fx_mapline_t *ml = &lloc_map_fx_lines(map)[in->map_idx];
    lloc_fx_expected_t e;
    const lloc_status_t es = lloc_map_fx_line_robot(pose, ml, &e);
    (void)es;  /* a saturation shows in the values, as in the matcher's record */
    lloc_fx_expected_to_real(&e, &out->expected, NULL);
    lloc_fx_point64_t g;
    lloc_match_fx_transform_point(pose, &ml->p1, &g);
    out->g1_robot.x_m = prv_m64(g.x_mm_q14);
    out->g1_robot.y_m = prv_m64(g.y_mm_q14);
    lloc_match_fx_transform_point(pose, &ml->p2, &g);
    out->g2_robot.x_m = prv_m64(g.x_mm_q14);
    out->g2_robot.y_m = prv_m64(g.y_mm_q14);
}
