/* Conversions between fixed point and lloc_real_t (fixed_real.h): host tools and tests. */
#include "lineloc/fixed_real.h"

#include <string.h>

#define PRV_TWO32 LLOC_R(4294967296.0)

lloc_real_t lloc_fx_bam32_to_rad(lloc_bam32_t a)
{
    if (a == LLOC_BAM32_MIN) {
        return LLOC_PI;
    }
    return (lloc_real_t)a * (LLOC_TWO_PI / PRV_TWO32);
}

lloc_bam32_t lloc_fx_bam32_from_rad(lloc_real_t rad)
{
    if (!lloc_isfinite(rad)) {
        return 0;
    }
    lloc_real_t turns = rad / LLOC_TWO_PI;
    turns -= LLOC_FLOOR(turns);  /* [0, 1] */
    lloc_real_t u = LLOC_FLOOR(turns * PRV_TWO32 + LLOC_R(0.5));
    if (u >= PRV_TWO32) {
        u -= PRV_TWO32;
    }
    return lloc_fx_bam32_from_i64((int64_t)u);
}

lloc_q16_48_t lloc_fx_turn_q48_from_rad(lloc_real_t rad)
{
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    return lloc_fx_q_from_real(rad / LLOC_TWO_PI, 48u, &st);
}

lloc_real_t lloc_fx_q_to_real(int64_t v, unsigned frac)
{
    lloc_real_t scale = LLOC_R(1.0);
    for (unsigned i = 0; i < frac; ++i) {
        scale *= LLOC_R(0.5);
    }
    return (lloc_real_t)v * scale;
}

int64_t lloc_fx_q_from_real(lloc_real_t x, unsigned frac, lloc_fx_stats_t *st)
{
    if (!lloc_isfinite(x)) {
        st->n_overflow++;
        return 0;
    }
    lloc_real_t v = x;
    for (unsigned i = 0; i < frac; ++i) {
        v *= LLOC_R(2.0);
    }
    v = LLOC_FLOOR(v + LLOC_R(0.5));
    if (v >= LLOC_R(9223372036854775807.0)) {
        st->n_overflow++;
        return LLOC_FX_I64_MAX;
    }
    if (v < LLOC_R(-9223372036854775808.0)) {
        st->n_overflow++;
        return LLOC_FX_I64_MIN;
    }
    return (int64_t)v;
}

static int32_t prv_mm_q14(lloc_real_t m, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(lloc_fx_q_from_real(m * LLOC_R(1000.0), 14u, st), st);
}

lloc_status_t lloc_lines_fx_cfg_from_real(const lloc_lines_cfg_t *in, lloc_lines_fx_cfg_t *out)
{
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_lines_cfg_validate(in, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;  /* every validated value fits its fixed field */
    lloc_fx_stats_reset(&st);
    lloc_lines_fx_cfg_t c;
    c.algorithm = in->algorithm;
    c.fit = in->fit;
    c.dynamic_threshold = in->dynamic_threshold;
    c.refine_ends = in->refine_ends;
    c.n1 = in->n1;
    c.n2 = lloc_lines_n2(in);
    c.min_points = in->min_points;
    c.max_skip = in->max_skip;
    c.min_range_mm_q14 = prv_mm_q14(in->min_range_m, &st);
    c.max_range_mm_q14 = in->max_range_m >= LLOC_R(65.535) ? 65535 * LLOC_Q14_ONE : prv_mm_q14(in->max_range_m, &st);
    if (c.max_range_mm_q14 <= c.min_range_mm_q14) {
        c.max_range_mm_q14 = c.min_range_mm_q14 + 1;
    }
    c.dist_thresh_mm_q14 = prv_mm_q14(in->dist_thresh_m, &st);
    c.dist_thresh_max_mm_q14 = prv_mm_q14(in->dist_thresh_max_m, &st);
    c.dist_thresh_min_mm_q14 = prv_mm_q14(in->dist_thresh_min_m, &st);
    c.dyn_scale_q16 = (uint32_t)lloc_fx_q_from_real(in->dyn_scale, 16u, &st);
    c.max_gap_mm_q14 = prv_mm_q14(in->max_gap_m, &st);
    c.sigma_r0_mm_q14 = prv_mm_q14(in->sigma_r0_m, &st);
    c.sigma_r1_q30 = lloc_fx_sat32(lloc_fx_q_from_real(in->sigma_r1, 30u, &st), &st);
    c.sigma_phi_rad_q30 = lloc_fx_sat32(lloc_fx_q_from_real(in->sigma_phi_rad, 30u, &st), &st);
    c.sigma_tilt_mm_q14 = prv_mm_q14(in->sigma_tilt_m, &st);
    c.sigma_bias_mm_q14 = prv_mm_q14(in->sigma_bias_m, &st);
    c.min_length_mm_q14 = prv_mm_q14(in->min_length_m, &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_lines_fx_cfg_validate(&c, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

lloc_status_t lloc_fx_scan_from_real(const lloc_scan_t *in, lloc_fx_scan_t *out)
{
    if (in == NULL || out == NULL || in->n_beams > LLOC_CFG_MAX_BEAMS) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(in->start_angle_rad) || !lloc_isfinite(in->increment_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    out->t_us = in->t_us;
    out->n_beams = in->n_beams;
    out->start_bam32 = lloc_fx_bam32_from_rad(in->start_angle_rad);
    out->increment_turn_q48 = lloc_fx_turn_q48_from_rad(in->increment_rad);
    (void)memcpy(out->range_mm, in->range_mm, sizeof out->range_mm);
    (void)memcpy(out->status, in->status, sizeof out->status);
    return LLOC_OK;
}

void lloc_fx_segment_to_real(const lloc_fx_segment_t *in, lloc_segment_t *out)
{
    const lloc_real_t mm = LLOC_R(0.001);
    (void)memset(out, 0, sizeof *out);
    out->p1.x_m = lloc_fx_q_to_real(in->p1.x_mm_q14, 14u) * mm;
    out->p1.y_m = lloc_fx_q_to_real(in->p1.y_mm_q14, 14u) * mm;
    out->p2.x_m = lloc_fx_q_to_real(in->p2.x_mm_q14, 14u) * mm;
    out->p2.y_m = lloc_fx_q_to_real(in->p2.y_mm_q14, 14u) * mm;
    out->line.angle_rad = lloc_fx_bam32_to_rad(in->psi_bam32);
    out->line.dist_m = lloc_fx_q_to_real(in->rho_mm_q14, 14u) * mm;
    out->line.cov.aa = lloc_fx_q_to_real(in->cov_psi2_q50, 50u);
    out->line.cov.ab = lloc_fx_q_to_real(in->cov_psi_rho_q40, 40u) * mm;
    out->line.cov.bb = lloc_fx_q_to_real(in->cov_rho2_q28, 28u) * (mm * mm);
    out->dbias[0] = lloc_fx_q_to_real(in->dpsi_db_q40, 40u) * LLOC_R(1000.0);
    out->dbias[1] = lloc_fx_q_to_real(in->drho_db_q30, 30u);
    out->n_points = in->n_points;
    out->first_beam = in->first_beam;
    out->last_beam = in->last_beam;
    out->threshold_m = lloc_fx_q_to_real(in->threshold_mm_q14, 14u) * mm;
}
