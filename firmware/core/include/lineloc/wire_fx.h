/**
 * @file wire_fx.h
 * @brief What the fixed-point image exchanges with the outside as IEEE-754 binary32 (hostlink and
 *        CAN fields, the configuration's and the map's lloc_real_t values), converted with integer
 *        arithmetic only: no floating-point operation and no soft-float helper (docs/fixed-point-misc.md,
 *        "The app's conversions"). A float is only ever handled as its bit pattern (memcpy).
 *
 * Two directions:
 *   - out (telemetry): fixed values -> binary32 bit patterns, correctly rounded (to nearest, ties to
 *     even) from the exact value of the fixed number; a result that rounds to zero is +0 (never -0);
 *     beyond FLT_MAX +-Inf (no fixed value of the core reaches it);
 *   - in (commands, configuration, map): binary32 -> the fixed formats, as the host conversions of
 *     fixed_real.h / map_fx_real.h compute them, bit for bit, in the build the mode names
 *     (cfg_fx.h): LLOC_CFG_FX_AS_F32 the float build (x * 1000.0f, v + 0.5f, rad / 2 pi rounded to
 *     binary32), LLOC_CFG_FX_EXACT the double build given the same binary32 values (the same
 *     expressions rounded to binary64; exact but for the angle's division by 2 pi).
 */
#ifndef LINELOC_WIRE_FX_H
#define LINELOC_WIRE_FX_H

#include "lineloc/cfg_fx.h"
#include "lineloc/fixed.h"
#include "lineloc/lines_fx.h"
#include "lineloc/localizer.h"
#include "lineloc/map.h"
#include "lineloc/map_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** What lloc_fx_f32_bits_cmp gives when a or b is NaN (every C comparison is false). */
#define LLOC_FX_F32_UNORDERED 2

/** The float comparison of the binary32 values a and b as integers (their sign-magnitude keys):
 * -1 (a < b), 0 (a == b, -0 == +0), 1 (a > b), LLOC_FX_F32_UNORDERED when either is NaN. The one
 * comparison of the fixed image's binary32 patterns (wire_fx.c, cfg_fx.c, f32i.c). */
int lloc_fx_f32_bits_cmp(uint32_t a, uint32_t b);

/* ---- out: fixed -> binary32 ------------------------------------------------------------------ */

/** The binary32 pattern of v 2^-frac, correctly rounded (any int64 v, any frac; (float)((double)v *
 * 2^-frac) whenever (double)v is exact, |v| <= 2^53). 0 and results below half the smallest
 * subnormal give +0. */
uint32_t lloc_fx_f32_bits_from_q(int64_t v, int frac);

/** A Q18.14 (or wider Q14) millimetre value as binary32 metres: v / (1000 2^14), correctly rounded. */
uint32_t lloc_fx_f32_bits_m_from_mm_q14(int64_t v_mm_q14);

/** A BAM32 angle as binary32 radians: a pi / 2^31 correctly rounded (pi to 126 bits: the result is
 * the correct rounding unless the exact value lies within 2^-70 of a unit of the result from a tie).
 * -2^31 gives +pi (as lloc_fx_bam32_to_rad: (-pi, pi]). */
uint32_t lloc_fx_f32_bits_rad_from_bam32(lloc_bam32_t a);

/** A Q40.24 covariance entry in milli-units (mm^2, mm mrad, mrad^2) as binary32 m^2, m rad, rad^2:
 * v / (10^6 2^24), correctly rounded. */
uint32_t lloc_fx_f32_bits_from_q40_24_milli(lloc_q40_24_t v);

/** A pose and its 3x3 Q40.24 covariance (mm^2, mm mrad, mrad^2) as the hostlink/CAN messages carry
 * them: every value rounded once, correctly, to binary32 m, m, rad and m^2, m rad, rad^2 (row-major),
 * held as lloc_real_t (a double build's fields hold the binary32 values exactly). */
void lloc_fx_pose_cov_to_real_f32(const lloc_fx_pose_t *pose, const lloc_q40_24_t P[3][3], lloc_pose_t *out,
                                  lloc_real_t out_P[3][3]);

/** A segment in the real build's units (lloc_fx_segment_to_real's fields: end points, psi, rho,
 * its covariance in rad^2 (Q50), rad m (Q40 rad mm), m^2 (Q28 mm^2), the threshold), every value
 * rounded once, correctly, to binary32; n_points, first_beam, last_beam copied; dbias untouched. */
void lloc_fx_segment_to_real_f32(const lloc_fx_segment_t *in, lloc_segment_t *out);

/* ---- in: binary32 -> fixed, as a build's host conversion ------------------------------------ */

/**
 * lloc_fx_q_from_real(x * mul, frac) of the binary32 value x with these bits as the mode's build
 * computes it: x * mul and each doubling rounded to the build's precision, then floor(v + 0.5) with
 * v + 0.5 rounded too; NaN, Inf and an x * mul beyond FLT_MAX (AS_F32) give 0, beyond int64 the
 * limit, each counted in st. mul: an integer the build holds exactly (1, 1000, 10^6); frac as
 * lloc_fx_q_from_real's (>= 0 there; negative scales down). st not NULL.
 */
int64_t lloc_fx_q_from_f32_as(uint32_t bits, uint32_t mul, int frac, uint8_t mode, lloc_fx_stats_t *st);

/** lloc_fx_bam32_from_rad of the binary32 value with these bits as the mode's build computes it
 * (turns = rad / 2 pi rounded, its fraction, floor(turns 2^32 + 0.5) rounded; non-finite: 0). */
lloc_bam32_t lloc_fx_bam32_from_f32_as(uint32_t bits, uint8_t mode);

/** lloc_fx_pose_from_real of binary32 x, y (m) and theta (rad) as the mode's build: LLOC_OK,
 * LLOC_ERR_NONFINITE, LLOC_ERR_OVERFLOW (beyond +-131 m: saturated, counted in fx, may be NULL),
 * LLOC_ERR_ARG (NULL out or unknown mode). */
LLOC_MUST_CHECK lloc_status_t lloc_fx_pose_from_f32(uint32_t x_m, uint32_t y_m, uint32_t theta_rad, uint8_t mode,
                                                    lloc_fx_pose_t *out, lloc_fx_stats_t *fx);

/** Indices of the set-pose arguments (the hostlink's order: LLOC_HL_CMD_ARG_X + index). */
#define LLOC_FX_SETPOSE_X 0u
#define LLOC_FX_SETPOSE_Y 1u
#define LLOC_FX_SETPOSE_THETA 2u
#define LLOC_FX_SETPOSE_SIGMA_XY 3u
#define LLOC_FX_SETPOSE_SIGMA_THETA 4u
#define LLOC_FX_SETPOSE_N 5u

/**
 * A set-pose command (x m, y m, theta rad, sigma_xy m, sigma_theta rad as binary32) for
 * lloc_loc_fx_set_pose: the checks of lloc_loc_set_pose (any non-finite: LLOC_ERR_NONFINITE; sigma_xy
 * outside (0, 1000], sigma_theta outside (0, 3.14159265], |x| or |y| above 500 m: LLOC_ERR_RANGE; the
 * bounds compared as the mode's build compares them), then what the fixed core cannot hold:
 * |x| or |y| beyond Q18.14 (131.07 m) and sigma_xy above 741.455 m ((1000 sigma)^2 2^24 beyond
 * int64) are LLOC_ERR_RANGE too. *bad_arg (not NULL) = the index of the argument refused, chosen as
 * the float app's prv_bad_arg does (the first non-finite one, else x, y, sigma_xy, sigma_theta);
 * LLOC_FX_SETPOSE_N on LLOC_OK. The pose as lloc_fx_pose_from_f32 (mode); the variances exact:
 * round((1000 sigma)^2 2^24), halves up (Q40.24 mm^2 and mrad^2). Outputs written only on LLOC_OK.
 * @return LLOC_OK, LLOC_ERR_NONFINITE, LLOC_ERR_RANGE, LLOC_ERR_ARG (NULL, unknown mode).
 */
LLOC_MUST_CHECK lloc_status_t lloc_fx_set_pose_from_f32(const uint32_t arg[LLOC_FX_SETPOSE_N], uint8_t mode,
                                                        lloc_fx_pose_t *pose, lloc_q40_24_t *var_xy_mm2,
                                                        lloc_q40_24_t *var_theta_mrad2, uint8_t *bad_arg);

/**
 * A camera heading (world rad, variance rad^2, binary32) for lloc_loc_fx_input_t, as
 * lloc_loc_fx_input_from_real converts it in the mode's build: BAM32, and the variance through
 * lloc_fx_q40_24_from_real (x 10^6 in Q40.24 mrad^2). @return LLOC_OK; LLOC_ERR_NONFINITE (either
 * value); LLOC_ERR_OVERFLOW (the variance beyond Q40.24: saturated, counted; the host conversion
 * does not report it); LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_fx_heading_from_f32(uint32_t heading_rad, uint32_t var_rad2, uint8_t mode,
                                                       lloc_bam32_t *heading_bam32, lloc_q40_24_t *var_mrad2,
                                                       lloc_fx_stats_t *fx);

/**
 * One cycle's inputs in fixed units as the fixed firmware takes them (app_core_fx.c; the host
 * library's fixed path, lloc_host_loc.c, the same): t_us and the encoders copied, scan as given
 * (already fixed: lloc_sick_decode_b0_fx, or the host's conversion; may be NULL), a valid heading
 * through lloc_fx_heading_from_f32 in mode (in's lloc_real_t fields as binary32 bit patterns,
 * lloc_fx_f32_bits_of_real). A heading the fixed formats cannot take is dropped (heading_valid 0)
 * and its status returned (LLOC_ERR_NONFINITE, LLOC_ERR_OVERFLOW); else LLOC_OK (no heading: OK).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_input_from_f32(const lloc_loc_input_t *in, const lloc_fx_scan_t *scan,
                                                         uint8_t mode, lloc_loc_fx_input_t *out);

/** lloc_fx_mapline_from_segment (map_fx_real.h) in the mode's build, reading the segment's
 * lloc_real_t fields as bit patterns (a double build's binary64 values are first narrowed to the
 * binary32 a float build holds: lloc_fx_f32_bits_from_f64_bits). The same statuses. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_mapline_from_segment_as(const lloc_segment_t *in, uint8_t mode,
                                                              lloc_fx_mapline_t *out, lloc_fx_stats_t *fx);

/** lloc_map_fx_from_real (map_fx_real.h) without floating point: the map's lines (store or attached)
 * and its anchor (pose, covariance), the same result and statuses in the mode's build. */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_from_map_as(const lloc_map_t *in, uint8_t mode, lloc_fx_map_t *out,
                                                      lloc_fx_stats_t *fx);

/** The binary32 pattern of an lloc_real_t as this build holds it (a double narrowed by
 * lloc_fx_f32_bits_from_f64_bits, integers only). */
uint32_t lloc_fx_f32_bits_of_real(const lloc_real_t *v);

/* ---- the chi-square quantiles, without floating point ---------------------------------------- */

/**
 * lloc_chi2_quantile(dof, p) in Q24 for dof 1 or 2 and the binary32 p in [0.5, 0.99999] (else
 * LLOC_ERR_RANGE): dof 2 = -2 ln(1 - p), dof 1 = 2 erfinv(p)^2, computed in 61-bit mantissa
 * arithmetic (lloc_fx_xf_t) and rounded once: mode EXACT round-half-up of the value in Q24 (the
 * double build's llround of its double result but where that lies within ~1e-5 unit of a half);
 * AS_F32 for dof 2 the value rounded to binary32 first (the float build's -2 logf(1 - p) with a
 * correctly rounded logf), for dof 1 as EXACT (the float build's bisection on a float erf
 * wanders by up to thousands of Q24 units around the quantile: docs/fixed-point-misc.md).
 */
LLOC_MUST_CHECK lloc_status_t lloc_fx_chi2_quantile_q24(unsigned dof, uint32_t p_bits, uint8_t mode, lloc_q40_24_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_WIRE_FX_H */
