/**
 * @file cfg_fx.h
 * @brief The configuration of a target without float: IEEE-754 binary32 values (the parameter
 *        table's and the configuration store's LLOC_PARAM_REAL records, params.h, config_store.h)
 *        converted to the fixed formats with integer arithmetic only (docs/fixed-point-misc.md).
 *
 * A binary32 value is taken apart into sign, 24-bit significand M and exponent E (value
 * M 2^E; subnormals M < 2^23 with E = -149) and scaled by integer shifts and products: no
 * floating-point operation and no soft-float helper.
 *
 * Rounding (as lloc_fx_q_from_real, fixed_real.h): to nearest, halves up (floor(x + 1/2));
 * NaN gives 0 and +-Inf or a value beyond int64 the int64 limit, each counted in st->n_overflow.
 *
 * Two modes for the conversion of a whole module configuration, because the float and the double
 * build's lloc_lines_fx_cfg_from_real do not give the same result for every binary32 value:
 *   LLOC_CFG_FX_EXACT   the exact value (the double build: a binary32 value, widened to double, is
 *                       multiplied by 1000 and by 2^k without rounding, and compared with the
 *                       decimal bounds of the validation exactly);
 *   LLOC_CFG_FX_AS_F32  the float build bit for bit: m * 1000.0f and x + 0.5f rounded to binary32
 *                       (to nearest, ties to even) as the float build rounds them, the bounds as
 *                       their binary32 values (0.1f > 0.1 and its real validation passes
 *                       sigma_r1 = 0.1f, the double build's does not).
 * AS_F32 takes the decisions the float firmware took on the same store; EXACT the double build's
 * (they differ only for a value equal to a bound's binary32 rounding, e.g. through_margin_m = 0.01f,
 * and in the last bits of lengths above 0.512 m, which the float build's conversion rounds to 24 bits).
 */
#ifndef LINELOC_CFG_FX_H
#define LINELOC_CFG_FX_H

#include "lineloc/config.h"
#include "lineloc/fixed.h"
#include "lineloc/integrity_fx.h"
#include "lineloc/lines_fx.h"
#include "lineloc/localizer_fx.h"
#include "lineloc/odom_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LLOC_CFG_FX_EXACT  0u  /**< the exact value: what the double build computes */
#define LLOC_CFG_FX_AS_F32 1u  /**< what the float build computes, bit for bit */

/**
 * round(x 2^frac) of the binary32 value x with these bits, halves up, as int64 (x 2^frac in
 * Q-frac). frac may be negative. NaN: 0, counted; +-Inf and |x 2^frac| beyond int64: the limit,
 * counted (-2^63 itself fits). Subnormals exact. st must not be NULL.
 */
int64_t lloc_fx_from_f32_bits(uint32_t bits, int frac, lloc_fx_stats_t *st);

/** As lloc_fx_from_f32_bits with a status: LLOC_ERR_NONFINITE (NaN, Inf), LLOC_ERR_OVERFLOW
 * (outside [lo, hi]: *out clamped), LLOC_OK. Each non-OK result is counted in st. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_q_from_f32_bits(uint32_t bits, int frac, int64_t lo, int64_t hi, int64_t *out,
                                                      lloc_fx_stats_t *st);

/**
 * The binary32 pattern of (float)x for the binary64 value x with these bits: round to nearest,
 * ties to even, subnormal results and overflow to +-Inf as C's conversion; NaN stays a (quiet)
 * NaN. For the store's 8-byte REAL records (a double build's image): the fixed target converts
 * them to the binary32 a float build would have held, without __aeabi_d2f.
 */
uint32_t lloc_fx_f32_bits_from_f64_bits(uint64_t bits);

/**
 * lloc_config_validate (config.h, a build without LLOC_CFG_RELOC) on the binary32 values of the
 * lloc_real_t fields (a double build's narrowed first, lloc_fx_f32_bits_of_real) with integers
 * only: one table of checks in the validators' order, the bounds compared as the mode says
 * (AS_F32: with their binary32 values, what the float build's comparisons decide; EXACT: with the
 * decimal bounds). The same statuses and *bad_field (if not NULL) names as lloc_config_validate.
 * The fixed image's lloc_config_validate is this function (config.c), and each section of
 * lloc_loc_fx_cfg_from_f32 starts with the same table's checks. @return LLOC_OK, LLOC_ERR_ARG
 * (NULL, unknown mode), LLOC_ERR_RANGE.
 */
LLOC_MUST_CHECK lloc_status_t lloc_config_fx_validate(const lloc_config_t *cfg, uint8_t mode, const char **bad_field);

/** lloc_lines_cfg_t as the configuration store holds it: every lloc_real_t field as its binary32
 * bit pattern (same names, same meaning). */
typedef struct {
    uint8_t algorithm;
    uint8_t fit;
    uint8_t dynamic_threshold;
    uint8_t refine_ends;
    uint8_t deskew;
    uint8_t n_sweeps;
    uint32_t n1;
    uint32_t min_points;
    uint32_t max_skip;
    uint32_t n2_frac;
    uint32_t min_range_m;
    uint32_t max_range_m;
    uint32_t dist_thresh_m;
    uint32_t dist_thresh_max_m;
    uint32_t dyn_scale;
    uint32_t dist_thresh_min_m;
    uint32_t max_gap_m;
    uint32_t sigma_r0_m;
    uint32_t sigma_r1;
    uint32_t sigma_phi_rad;
    uint32_t sigma_tilt_m;
    uint32_t sigma_bias_m;
    uint32_t min_length_m;
    uint32_t sweep_s;
    uint32_t fov_share;
} lloc_lines_cfg_f32_t;

/**
 * lloc_lines_fx_cfg_from_real from the binary32 fields: the same validation (lloc_lines_cfg_validate,
 * its bounds as the mode says), the same values bit for bit (mode LLOC_CFG_FX_AS_F32: the float
 * build's lloc_lines_fx_cfg_from_real; LLOC_CFG_FX_EXACT: the double build's), then
 * lloc_lines_fx_cfg_validate. @return LLOC_OK, LLOC_ERR_ARG (NULL, unknown mode), LLOC_ERR_RANGE
 * with *bad_field (if not NULL) "lines.<field>" (out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_cfg_from_f32(const lloc_lines_cfg_f32_t *in, uint8_t mode,
                                                         lloc_lines_fx_cfg_t *out, const char **bad_field);

/** lloc_odom_cfg_t with its lloc_real_t fields as binary32 bit patterns. */
typedef struct {
    uint32_t wheel_diameter_m;
    uint32_t track_m;
    uint32_t ticks_per_rev;
    uint8_t counter_bits;
    int8_t left_sign;
    int8_t right_sign;
    uint32_t max_wheel_speed_m_s;
    uint32_t wheel_ratio;
} lloc_odom_cfg_f32_t;

/**
 * The fixed odometry configuration (odom_fx.h) of a binary32 one: lloc_odom_cfg_validate's checks
 * (the bounds as the mode says: track_m = 0.05f passes in the double build, not in the float one),
 * then pi D / ticks_per_rev and 2^32 / (2 pi L) through lloc_fx_xf_t (61 bits: every
 * constant within 1 unit of its format of the exact value). @return LLOC_OK, LLOC_ERR_ARG,
 * LLOC_ERR_RANGE with *bad_field "odom.<field>" (out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_odom_fx_cfg_from_f32(const lloc_odom_cfg_f32_t *in, uint8_t mode,
                                                        lloc_odom_fx_cfg_t *out, const char **bad_field);

/** lloc_integ_cfg_t with its lloc_real_t fields as binary32 bit patterns. */
typedef struct {
    uint32_t lost_after_ms;
    uint32_t degraded_after_ms;
    uint16_t good_after_scans;
    uint16_t min_wall_segments;
    uint32_t min_wall_length_m;
    uint32_t min_explained_share;
    uint32_t good_share;
    uint8_t free_space;
    uint32_t through_margin_m;
    uint32_t agree_angle_rad;
    uint32_t nis_mean_max;
    uint32_t nis_cap;
    uint16_t heading_reject_count;
    uint32_t max_sigma_xy_m;
    uint32_t max_sigma_theta_rad;
    uint32_t lost_sigma_xy_m;
    uint32_t blind_after_ms;
} lloc_integ_cfg_f32_t;

/**
 * The fixed integrity configuration (integrity_fx.h) of a binary32 one: lloc_integ_cfg_validate's
 * checks (the bounds as the mode says), then every value exactly: lengths round(x 1000 2^14),
 * shares round(x 2^30) (exact for x >= 2^-7), NIS round(x 2^24) (exact), the sigma limits as
 * floor((1000 x)^2 2^24) (mm^2, mrad^2: the comparison sigma <= max becomes var <= that, exact but
 * for the 2^-24 below the exact square), the agree angle in BAM32 (61-bit mantissa arithmetic,
 * within 0.5 unit + 2^-40). There is no float build's conversion to match bit for bit here, so the
 * mode decides the validation only. @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_RANGE with *bad_field.
 */
LLOC_MUST_CHECK lloc_status_t lloc_integ_fx_cfg_from_f32(const lloc_integ_cfg_f32_t *in, uint8_t mode,
                                                         lloc_integ_fx_cfg_t *out, const char **bad_field);

/** lloc_integ_cfg_default in fixed units. */
void lloc_integ_fx_cfg_default(lloc_integ_fx_cfg_t *cfg);

/** lloc_odom_cfg_default in fixed units (through lloc_odom_fx_cfg_from_f32). */
void lloc_odom_fx_cfg_default(lloc_odom_fx_cfg_t *cfg);

/**
 * The whole fixed localizer configuration (localizer_fx.h) of a real one whose lloc_real_t fields are
 * read as bit patterns (binary32 in the float build; a double build's values are narrowed to binary32
 * first, lloc_fx_f32_bits_of_real), with integer arithmetic only: what lloc_loc_fx_cfg_from_real
 * (localizer_fx_real.h) gives, field for field, in the build the mode names (AS_F32: the float build;
 * EXACT: the double build on the same binary32 values), with the same refusals and the same
 * *bad_field: "lines", "match", "ekf" for a section the real conversion refuses as a whole, the field's
 * name for the odometry and integrity sections, "loc.lrf_x_m" for the LRF mount (either coordinate
 * or its yaw non-finite or beyond Q18.14), "loc.start_unknown", then lloc_loc_fx_cfg_validate's names.
 * The EKF's and the matcher's conversions compute in double in both builds: emulated in integers
 * (wire_fx_priv.h). One difference by design: the chi-square thresholds (gate_chi2_1, gate_chi2_2,
 * match chi2_q24) come from lloc_fx_chi2_quantile_q24 (wire_fx.h), not from libm; they equal the
 * float build's for dof 2 (a correctly rounded logf) and the double build's but within ~1e-5 of a
 * rounding tie; the float build's dof-1 bisection differs (docs/fixed-point-misc.md).
 * NaN, Inf and out-of-range values are refused by the section's validation with its name.
 * @return LLOC_OK; LLOC_ERR_ARG (NULL, unknown mode); LLOC_ERR_RANGE with *bad_field (if not NULL).
 *         *out is written on LLOC_OK only.
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_cfg_from_f32(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *out,
                                                       const char **bad_field);
/**
 * lloc_loc_fx_cfg_from_f32 without its own copy of the result: converts straight into *work,
 * whose contents are unspecified unless it returns LLOC_OK. For callers whose result is a
 * throwaway local (the app's configuration check and start), so that only one 440 B
 * lloc_loc_fx_cfg_t is on the stack chain (docs/app.md "Static stack"). Same statuses.
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_cfg_from_f32_into(const lloc_config_t *in, uint8_t mode,
                                                            lloc_loc_fx_cfg_t *work, const char **bad_field);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_CFG_FX_H */
