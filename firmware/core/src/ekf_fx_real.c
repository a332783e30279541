/* The fixed-point EKF's configuration and inputs from real values (hosts and tests only: this file
 * computes in double; a fixed-point image converts its configuration at load, cfg_fx). */
#include "lineloc/ekf_fx_real.h"

#include <math.h>

#include "lineloc/fixed_real.h"

/* round(v 2^frac) as int64, v finite and in range (the callers' ranges are validated) */
static int64_t prv_q(double v, int frac)
{
    return (int64_t)llround(ldexp(v, frac));
}

lloc_status_t lloc_ekf_fx_cfg_from_real(const lloc_ekf_cfg_t *in, lloc_ekf_fx_cfg_t *out)
{
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_ekf_cfg_validate(in, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    const double sxy_mm = (double)in->init_sigma_xy_m * 1e3;
    const double sth_mrad = (double)in->init_sigma_theta_rad * 1e3;
    const double ss_pm = (double)in->wheel_scale_sigma * 1e3;
    const double st_pm = (double)in->track_sigma * 1e3;
    const double sb_mm = (double)in->lrf_bias_sigma_m * 1e3;
    out->predict_mode = in->predict_mode;
    out->odo_model = in->odo_model;
    out->map_model = in->map_model;
    out->input_noise_delta_q30 = (lloc_q2_30_t)prv_q((double)in->input_noise_delta, 30);
    out->q_floor_xy_mm2_per_s = prv_q((double)in->q_floor_xy_m2_s * 1e6, 40);           /* m^2 -> mm^2 */
    out->q_floor_theta_mrad2_per_s = prv_q((double)in->q_floor_theta_rad2_s * 1e6, 40);
    out->heading_var_mrad2 = prv_q((double)in->heading_var_rad2 * 1e6, 24);
    out->gate_chi2_1 = prv_q((double)lloc_chi2_quantile(1u, in->gate_prob), 24);
    out->gate_chi2_2 = prv_q((double)lloc_chi2_quantile(2u, in->gate_prob), 24);
    out->init_var_xy_mm2 = prv_q(sxy_mm * sxy_mm, 24);
    out->init_var_theta_mrad2 = prv_q(sth_mrad * sth_mrad, 24);
    out->wheel_var_mm2_per_mm = prv_q((double)in->wheel_var_m2_per_m * 1e3, 40);       /* m^2/m -> mm^2/mm */
    out->turn_var_mrad2_per_mrad = prv_q((double)in->turn_var_rad2_per_rad * 1e3, 40);
    out->wheel_scale_var_pm2 = prv_q(ss_pm * ss_pm, 24);
    out->track_var_pm2 = prv_q(st_pm * st_pm, 24);
    out->lrf_bias_var_mm2 = prv_q(sb_mm * sb_mm, 24);
    return LLOC_OK;
}

/* v (m^2, rad m, rad^2) x 10^6 in Q40.24, saturated and counted */
static int64_t prv_cov(lloc_real_t v, lloc_fx_stats_t *st)
{
    const double q = ldexp((double)v * 1e6, 24);
    if (!(fabs(q) < 9.2e18)) {
        st->n_overflow++;
        return q < 0.0 ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    return (int64_t)llround(q);
}

lloc_status_t lloc_ekf_fx_line_from_real(const lloc_nline_t *in, lloc_ekf_fx_line_t *out)
{
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(in->angle_rad) || !lloc_isfinite(in->dist_m) || !lloc_cov2_finite(&in->cov)) {
        return LLOC_ERR_NONFINITE;
    }
    lloc_fx_stats_t st = {0u, 0u};
    out->psi_bam32 = lloc_fx_bam32_from_rad(in->angle_rad);
    const double rho = ldexp((double)in->dist_m * 1e3, 14);
    if (!(fabs(rho) < 2147483647.0)) {
        st.n_overflow++;
        out->rho_mm_q14 = rho < 0.0 ? INT32_MIN : INT32_MAX;
    } else {
        out->rho_mm_q14 = (lloc_q18_14_t)llround(rho);
    }
    out->cov.aa = prv_cov(in->cov.aa, &st);
    out->cov.ab = prv_cov(in->cov.ab, &st);
    out->cov.bb = prv_cov(in->cov.bb, &st);
    return lloc_fx_stats_status(&st);
}
