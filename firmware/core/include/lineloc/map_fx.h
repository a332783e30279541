/**
 * @file map_fx.h
 * @brief The global line map (map.h) in fixed point, and the expected observation of a map line
 *        from a pose with its Jacobians (lloc_ekf_line_expected of ekf.h), for cores without an FPU
 *        (docs/fixed-point-match.md).
 *
 * Integers only (no float or double here or in map_fx.c); the conversions from and to the real
 * build's map, pose and covariances are in lineloc/map_fx_real.h (hosts and tests).
 *
 * Units and formats (the shared design of the fixed core, issue 16):
 *   pose         x, y in Q18.14 mm (world frame, +-131 m: the fixed build's world), theta BAM32
 *   map line     end points Q18.14 mm (world), alpha BAM32, r Q18.14 mm (r >= 0)
 *   covariances  int64 Q40.24 in milli-units: lengths in mm, angles in mrad (lloc_q40_24_t):
 *                range +-5.5e11 (sigma 741 m / 741 rad), step 6e-8
 *   H            d(psi mrad, rho mm)/d(x mm, y mm, theta mrad) in Q2.30 (entries 0, -1, -+cos, -+sin)
 *   J            d(psi mrad, rho mm)/d(alpha mrad, r mm) in Q24.40 (mm/mrad; 1 and +-1 exact)
 *
 * A world line (alpha, r) seen from (x, y, theta) (ekf.h, "Line correction"):
 *     psi = alpha - theta,  rho = r - x cos(alpha) - y sin(alpha)
 * flipped to (psi + pi, -rho) when rho < 0 (the robot is on the other side of the line). rho is
 * exact in Q20.44 before its one rounding to Q18.14 (the sign test is taken on the exact value);
 * it saturates beyond +-131 m (a pose and a line far apart in a world bigger than the fixed
 * build's): counted, reported as LLOC_ERR_OVERFLOW, never wrapped.
 */
#ifndef LINELOC_MAP_FX_H
#define LINELOC_MAP_FX_H

#include <stddef.h>
#include <stdint.h>

#include "lineloc/fixed.h"
#include "lineloc/lines_fx.h"
#include "lineloc/map.h"

#ifdef __cplusplus
extern "C" {
#endif

/** A covariance entry: Q40.24 in milli-units (mm^2, mm mrad, mrad^2; per mille for ratios). */
typedef int64_t lloc_q40_24_t;

#define LLOC_Q24_ONE ((int64_t)16777216)  /**< 1.0 in Q40.24 (2^24) */

/** Symmetric 2x2 covariance [[aa, ab], [ab, bb]] in Q40.24 milli-units. */
typedef struct {
    lloc_q40_24_t aa;
    lloc_q40_24_t ab;
    lloc_q40_24_t bb;
} lloc_fx_cov2_t;

/** Robot pose in the world frame: mm in Q18.14 (+-131 m), heading BAM32 (CCW, REP 103). */
typedef struct {
    lloc_q18_14_t x_mm_q14;
    lloc_q18_14_t y_mm_q14;
    lloc_bam32_t theta_bam32;
} lloc_fx_pose_t;

/** A map line (the fixed twin of a lloc_map_t entry; world frame, canonical: r >= 0). */
typedef struct {
    lloc_fx_point_t p1;         /**< end points, Q18.14 mm */
    lloc_fx_point_t p2;
    lloc_bam32_t alpha_bam32;   /**< normal angle */
    lloc_q18_14_t r_mm_q14;     /**< distance from the origin, >= 0 */
    lloc_fx_cov2_t cov;         /**< of (alpha mrad, r mm): aa mrad^2, ab mrad mm, bb mm^2 */
} lloc_fx_mapline_t;

/** The expected observation of a map line from a pose (lloc_map_fx_line_robot). */
typedef struct {
    lloc_bam32_t psi_bam32;       /**< robot-frame normal angle */
    lloc_q18_14_t rho_mm_q14;     /**< >= 0 (saturated at 131 m: see the status) */
    uint8_t flipped;              /**< 1: the map normal points away from the robot (psi + pi, -rho) */
    lloc_q2_30_t H_q30[2][3];     /**< d(psi mrad, rho mm)/d(x mm, y mm, theta mrad), Q2.30 */
    lloc_q24_40_t J_q40[2][2];    /**< d(psi mrad, rho mm)/d(alpha mrad, r mm), Q24.40 (mm/mrad) */
    lloc_fx_cov2_t cov;           /**< the map line's covariance carried into (psi mrad, rho mm): J C J^T */
} lloc_fx_expected_t;

/** The fixed map (caller-owned; lloc_map_fx_init before use). As lloc_map_t: lines added one by one
 * live in store; a bigger map is attached read-only (ext). Read lines through lloc_map_fx_lines(). */
typedef struct {
    lloc_fx_mapline_t store[LLOC_CFG_MAP_STORE_LINES];  /**< lloc_map_fx_add */
    const lloc_fx_mapline_t *ext;   /**< attached lines (lloc_map_fx_attach), NULL: store */
    uint16_t n;                     /**< lines in use */
    uint8_t anchor_on;              /**< 1: a first-scan map anchored on anchor_pose (map.h) */
    lloc_fx_pose_t anchor_pose;     /**< the pose the lines were placed from */
    lloc_q40_24_t anchor_P[3][3];   /**< its covariance then, Q40.24 (mm^2, mm mrad, mrad^2) */
    uint32_t rejected_full;         /**< adds refused: full */
    uint32_t rejected_invalid;      /**< adds refused: not canonical, too short, cov not PSD */
} lloc_fx_map_t;

/** The map's lines [0 .. map->n - 1]. */
static inline const lloc_fx_mapline_t *lloc_map_fx_lines(const lloc_fx_map_t *map)
{
    return map->ext != NULL ? map->ext : map->store;
}

/** Empty the map, anchor off, counters zero. */
void lloc_map_fx_init(lloc_fx_map_t *map);

/** Is a line one the map keeps: r >= 0, p1 - p2 at least LLOC_MAP_MIN_LENGTH_M (10 mm), cov PSD
 * (aa >= 0, bb >= 0, aa bb - ab^2 >= -2^-16 aa bb: the real build's relative tolerance, about). */
bool lloc_map_fx_line_valid(const lloc_fx_mapline_t *ml);

/** Add one line (copied). @return LLOC_OK; LLOC_ERR_FULL (rejected_full++); LLOC_ERR_DEGENERATE
 * (not valid, rejected_invalid++); LLOC_ERR_STATE (an attached map is read only); LLOC_ERR_ARG. */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_add(lloc_fx_map_t *map, const lloc_fx_mapline_t *ml);

/** The PSD test of lloc_map_fx_line_valid on a covariance alone, exact in 128 bits: aa >= 0,
 * bb >= 0 and ab^2 <= aa bb (1 + 2^-16) (the EKF checks its measured lines with it too). */
bool lloc_map_fx_cov2_psd(const lloc_fx_cov2_t *c);

/** a b + c d exact in 128 bits (two's complement, modulo 2^128 as lloc_fx_i128_add of the two
 * lloc_fx_i128_mul_i64 products, so the same bits for every int64 a, b, c, d; exact whenever
 * |a b + c d| < 2^127): the dot and cross products of the localizer, matcher and monitor. */
lloc_fx_i128_t lloc_map_fx_dot2(int64_t a, int64_t b, int64_t c, int64_t d);

/** (c x - s y, s x + c y) / 2^sh, each rounded by lloc_fx_rshr64, into out[0], out[1]: (x, y)
 * turned by the angle whose cosine and sine are (c, s) in Q2.30 (|c|, |s| <= 2^30); the callers'
 * |x|, |y| < 2^32 keep each sum within 64 bits (|c| + |s| <= sqrt(2) 2^30). The localizer's
 * frames, the matcher's world -> robot (c, -s) and the segments' rigid transform. */
void lloc_map_fx_rot(lloc_q2_30_t c, lloc_q2_30_t s, int64_t x, int64_t y, unsigned sh, int64_t out[2]);

/** (pose x, pose y) + lloc_map_fx_rot(c, s, x, y, sh) as a Q18.14 point, each coordinate saturated
 * (counted in *st): a point of the frame at pose (c, s its heading's cosine and sine) in the world. */
void lloc_map_fx_to_world(const lloc_fx_pose_t *pose, lloc_q2_30_t c, lloc_q2_30_t s, int64_t x, int64_t y,
                          unsigned sh, lloc_fx_point_t *out, lloc_fx_stats_t *st);

/** acc += b entry by entry (aa, ab, bb), each sum saturated and counted in *st. */
void lloc_map_fx_cov2_add(lloc_fx_cov2_t *acc, const lloc_fx_cov2_t *b, lloc_fx_stats_t *st);

/** A segment's (psi, rho) covariance in Q40.24 milli-units: aa = cov_psi2 (rad^2 Q50) 10^6 2^-26
 * mrad^2, ab = cov_psi_rho (rad mm Q40) 1000 2^-16 mrad mm, bb = cov_rho2 (mm^2 Q28) 2^-4 mm^2,
 * each rounded once (lloc_fx_mul64, lloc_fx_rshr64), a saturation counted in *st. */
void lloc_map_fx_seg_cov(const lloc_fx_segment_t *seg, lloc_fx_cov2_t *out, lloc_fx_stats_t *st);

/** Make the map the n read-only lines at lines (each checked). @return LLOC_OK; LLOC_ERR_RANGE
 * (n > LLOC_CFG_MAX_MAP_LINES); LLOC_ERR_DEGENERATE (a bad line; map unchanged); LLOC_ERR_ARG. */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_attach(lloc_fx_map_t *map, const lloc_fx_mapline_t *lines, uint32_t n);

/**
 * A map line from one row of a map upload (map.h's row: x1 y1 x2 y2 m, alpha rad, r m, cov_aa rad^2,
 * cov_ab m rad, cov_bb m^2, as the IEEE 754 binary32 bit patterns map_store.h's stream carries),
 * without floating point: each value decoded from its sign, exponent and mantissa and scaled by an
 * integer (m -> Q18.14 mm: x 125 2^17; rad^2, m rad, m^2 -> Q40.24 milli-units: x 15625 2^30; both
 * exact, one rounding) or by 2^32 / (2 pi) in 40 bits (rad -> BAM32, within 1 unit for |alpha| <
 * 64 rad). Stored canonical as lloc_map_segment_from_row stores it (r < 0: (alpha + pi, -r), ab
 * negated) and checked with lloc_map_fx_line_valid.
 * @return LLOC_OK; LLOC_ERR_NONFINITE (NaN, Inf); LLOC_ERR_OVERFLOW (a value beyond its format: a
 *         point beyond 131 m, |alpha| >= 64 rad; counted in fx, may be NULL); LLOC_ERR_DEGENERATE
 *         (short, cov not PSD); LLOC_ERR_ARG. *out is written only on LLOC_OK.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_line_from_row_f32(const uint32_t row[LLOC_MAP_ROW_N], lloc_fx_mapline_t *out,
                                                            lloc_fx_stats_t *fx);

/**
 * The expected observation of map line ml from pose (lloc_ekf_line_expected in fixed point):
 * psi, rho, the flip, H, J and the map covariance carried into (psi, rho).
 * @return LLOC_OK; LLOC_ERR_OVERFLOW (rho or a covariance entry beyond its format: saturated, out
 *         filled with the saturated values, never wrapped); LLOC_ERR_ARG (NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_line_robot(const lloc_fx_pose_t *pose, const lloc_fx_mapline_t *ml,
                                                     lloc_fx_expected_t *out);

/** lloc_map_fx_line_robot counting every saturation in *fx (may be NULL). */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_line_robot_st(const lloc_fx_pose_t *pose, const lloc_fx_mapline_t *ml,
                                                        lloc_fx_expected_t *out, lloc_fx_stats_t *fx);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MAP_FX_H */
