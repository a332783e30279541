/* The fixed localizer's configuration and inputs from the real ones (localizer_fx_real.h). */
#include "lineloc/localizer_fx_real.h"

#include <string.h>

#include "lineloc/cfg_fx.h"
#include "lineloc/ekf_fx_real.h"
#include "lineloc/fixed_real.h"
#include "lineloc/map_fx_real.h"

static uint32_t prv_bits(lloc_real_t v)
{
    const float f = (float)v;
    uint32_t u;
    (void)memcpy(&u, &f, sizeof u);
    return u;
}

/* the odometry through the target's own path: binary32 fields -> lloc_odom_fx_cfg_from_f32 */
static uint8_t prv_mode(void);

static lloc_status_t prv_odom(const lloc_odom_cfg_t *in, lloc_odom_fx_cfg_t *out, const char **bad)
{
    lloc_odom_cfg_f32_t f;
    (void)memset(&f, 0, sizeof f);
    f.wheel_diameter_m = prv_bits(in->wheel_diameter_m);
    f.track_m = prv_bits(in->track_m);
    f.ticks_per_rev = in->ticks_per_rev;
    f.counter_bits = in->counter_bits;
    f.left_sign = in->left_sign;
    f.right_sign = in->right_sign;
    f.max_wheel_speed_m_s = prv_bits(in->max_wheel_speed_m_s);
    f.wheel_ratio = prv_bits(in->wheel_ratio);
    return lloc_odom_fx_cfg_from_f32(&f, prv_mode(), out, bad);
}

static uint8_t prv_mode(void)
{
#ifdef LLOC_CFG_REAL_DOUBLE
    return LLOC_CFG_FX_EXACT;
#else
    return LLOC_CFG_FX_AS_F32;
#endif
}

/* the integrity monitor through the binary32 path too */
static lloc_status_t prv_integ(const lloc_integ_cfg_t *in, lloc_integ_fx_cfg_t *out, const char **bad)
{
    lloc_integ_cfg_f32_t f;
    (void)memset(&f, 0, sizeof f);
    f.lost_after_ms = in->lost_after_ms;
    f.degraded_after_ms = in->degraded_after_ms;
    f.good_after_scans = in->good_after_scans;
    f.min_wall_segments = in->min_wall_segments;
    f.min_wall_length_m = prv_bits(in->min_wall_length_m);
    f.min_explained_share = prv_bits(in->min_explained_share);
    f.good_share = prv_bits(in->good_share);
    f.free_space = in->free_space;
    f.through_margin_m = prv_bits(in->through_margin_m);
    f.agree_angle_rad = prv_bits(in->agree_angle_rad);
    f.nis_mean_max = prv_bits(in->nis_mean_max);
    f.nis_cap = prv_bits(in->nis_cap);
    f.heading_reject_count = in->heading_reject_count;
    f.max_sigma_xy_m = prv_bits(in->max_sigma_xy_m);
    f.max_sigma_theta_rad = prv_bits(in->max_sigma_theta_rad);
    f.lost_sigma_xy_m = prv_bits(in->lost_sigma_xy_m);
    f.blind_after_ms = in->blind_after_ms;
    return lloc_integ_fx_cfg_from_f32(&f, prv_mode(), out, bad);
}

lloc_status_t lloc_loc_fx_cfg_from_real(const lloc_config_t *in, lloc_loc_fx_cfg_t *out, const char **bad_field)
{
    const char *bad = NULL;
    lloc_status_t st = LLOC_OK;
    if (in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    (void)memset(out, 0, sizeof *out);
    if (lloc_lines_fx_cfg_from_real(&in->lines, &out->lines) != LLOC_OK) {
        bad = "lines";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && lloc_match_fx_cfg_from_real(&in->match, &out->match) != LLOC_OK) {
        bad = "match";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && lloc_ekf_fx_cfg_from_real(&in->ekf, &out->ekf) != LLOC_OK) {
        bad = "ekf";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK) {
        st = prv_odom(&in->odom, &out->odom, &bad);
    }
    if (st == LLOC_OK) {
        st = prv_integ(&in->integ, &out->integ, &bad);
    }
    if (st == LLOC_OK) {
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        const lloc_loc_cfg_t *lc = &in->loc;
        out->loc.mode = lc->mode;
        out->loc.map_source = lc->map_source;
        out->loc.latency_comp = lc->latency_comp;
        out->loc.max_scan_age_us = lc->max_scan_age_us;
        out->loc.max_heading_age_us = lc->max_heading_age_us;
        const lloc_pose_t mount = {lc->lrf_x_m, lc->lrf_y_m, lc->lrf_yaw_rad};
        if (lloc_fx_pose_from_real(&mount, &out->loc.lrf_mount, &fx) != LLOC_OK) {
            bad = "loc.lrf_x_m";
            st = LLOC_ERR_RANGE;
        }
        out->track_mm_q14 = (lloc_q18_14_t)lloc_fx_q_from_real(in->odom.track_m * LLOC_R(1000.0), 14u, &fx);
        out->loc.deskew = in->lines.deskew;
        out->loc.n_sweeps = in->lines.n_sweeps;
        out->loc.sweep_s_q32 = lloc_fx_q_from_real(in->lines.sweep_s, 32u, &fx);
        out->loc.fov_share_q30 = lloc_fx_sat32(lloc_fx_q_from_real(in->lines.fov_share, 30u, &fx), &fx);
        if (st == LLOC_OK && lc->start_unknown != 0u) {
            bad = "loc.start_unknown";  /* no global localization in the fixed build */
            st = LLOC_ERR_RANGE;
        }
    }
    if (st == LLOC_OK) {
        st = lloc_loc_fx_cfg_validate(out, &bad);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return st;
}

lloc_status_t lloc_loc_fx_input_from_real(const lloc_loc_input_t *in, lloc_fx_scan_t *scan_buf,
                                          lloc_loc_fx_input_t *out)
{
    if (in == NULL || out == NULL || (in->scan != NULL && scan_buf == NULL)) {
        return LLOC_ERR_ARG;
    }
    (void)memset(out, 0, sizeof *out);
    out->t_us = in->t_us;
    out->left_raw = in->left_raw;
    out->right_raw = in->right_raw;
    if (in->scan != NULL) {
        const lloc_status_t st = lloc_fx_scan_from_real(in->scan, scan_buf);
        if (st != LLOC_OK) {
            return st;
        }
        out->scan = scan_buf;
    }
    if (in->heading_valid != 0u) {
        if (!lloc_isfinite(in->heading_rad) || !lloc_isfinite(in->heading_var_rad2)) {
            return LLOC_ERR_NONFINITE;
        }
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        out->heading_valid = 1u;
        out->heading_t_us = in->heading_t_us;
        out->heading_bam32 = lloc_fx_bam32_from_rad(in->heading_rad);
        out->heading_var_mrad2 = lloc_fx_q40_24_from_real(in->heading_var_rad2, &fx);
    }
    return LLOC_OK;
}
