/**
 * @file match_fx.h
 * @brief The matcher of match.h in fixed point (docs/fixed-point-match.md): local segments of the
 *        fixed extractor (lines_fx.h) against the fixed map (map_fx.h) at the fixed pose and P.
 *
 * The same rules as lloc_match_run, in the same order (match.h's file comment): the T_psi test on
 * the folded angle between the lines, the expected line (lloc_map_fx_line_robot), the local line
 * in the normal nearest the expected one, the T_rho test, the end points of the map segment in the
 * robot frame (eq. 21, corrected), the overlap rates O(a, b), O(c, d) < T, the extent-overlap test
 * (overlap_sigmas, overlap_margin), the optional Mahalanobis gate with S = C_local + C_map,robot
 * (+ H P H^T), the cost, the ambiguity ratio and the one-to-one pairing; the same counters
 * (lloc_match_stats_t).
 *
 * Decisions as integer comparisons:
 *   T_psi, T_rho       exact: squares of the BAM32 / Q18.14 differences against thresholds in the
 *                      same units (BAM32^2, Q28 mm^2)
 *   Mahalanobis gate   exact: nu^T adj(S) nu < chi2 det(S) in 192 bits (S in Q40.24, nu in Q24
 *                      mrad and mm: the products need up to 191 bits, more than 128), chi2 in Q24;
 *                      S positive definite (aa > 0, det > 0) exact in 128 bits
 *   overlap, extent    on distances in Q20 mm from exact squares (the 64-bit root and six fraction
 *                      bits from its remainder: within 2e-6 mm below the exact value each); the
 *                      extent test without division, its sigmas to 31 significant bits
 *   pairing            on costs in Q32.32 (mahal2's quotient in lloc_fx_xf_t, 61 bits; the plain
 *                      cost's ratios with one 64-bit division each, 2^-30 relative)
 * Every input is checked: a local segment with a value out of range (rho < 0 or beyond 65536 mm,
 * an end point beyond +-65536 mm, a negative variance) is skipped and counted (local_invalid); a
 * pose at the limit of its format (a saturated coordinate) or a P with a negative or saturated
 * diagonal is refused (LLOC_ERR_RANGE). Saturations (only with abnormal covariances) are counted
 * in the caller's lloc_fx_stats_t and reported as LLOC_ERR_OVERFLOW.
 */
#ifndef LINELOC_MATCH_FX_H
#define LINELOC_MATCH_FX_H

#include "lineloc/lines_fx.h"
#include "lineloc/map_fx.h"
#include "lineloc/match.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Matching thresholds in fixed units (lloc_match_cfg_t's fields; lloc_match_fx_cfg_from_real). */
typedef struct {
    lloc_q18_14_t overlap_t_mm_q14;      /**< T, (0, 20 m] */
    uint64_t t_rho_mm2_q28;              /**< T_rho on d_rho^2, mm^2 in Q28: (0, 100 m^2] */
    uint64_t t_psi_bam2;                 /**< T_psi on d_psi^2 in BAM32 units squared: (0, 2.4674 rad^2] */
    uint8_t use_mahalanobis;             /**< 0 or 1 */
    lloc_q40_24_t chi2_q24;              /**< chi2_2(mahal_prob), (0, 64], from the host (lloc_chi2_quantile) */
    lloc_q2_30_t ambiguity_ratio_q30;    /**< (0, 1]; 1 = off */
    uint32_t overlap_sigmas_q16;         /**< k of the extent test, [0, 10] in Q16.16; 0 = off */
    lloc_q18_14_t overlap_margin_mm_q14; /**< (0, 20 m] */
} lloc_match_fx_cfg_t;

/** The lines one run visits: ids (ascending, the order ties are broken in) or NULL for 0 .. n-1. */
typedef struct {
    uint16_t n;
    const uint16_t *id;
} lloc_map_fx_view_t;

/** A point in the robot frame that may lie beyond +-131 m (a map end point far away): Q50.14 mm. */
typedef struct {
    int64_t x_mm_q14;
    int64_t y_mm_q14;
} lloc_fx_point64_t;

#define LLOC_MATCH_FX_COST_ONE ((int64_t)4294967296)  /**< 1.0 of a cost or mahal2 (Q32.32) */

/** One accepted pair (lloc_match_pair_t in fixed units), what the telemetry sends and the pairing
 * compares. Unlike lloc_match_pair_t it does not carry the expected line or the map segment's end
 * points in the robot frame (the F103's RAM): both follow exactly from the pose matched at and the
 * map line (lloc_map_fx_line_robot, lloc_match_fx_transform_point; lloc_match_fx_pair_to_real
 * recomputes them), and the EKF computes its own. */
typedef struct {
    uint16_t local_idx;
    uint16_t map_idx;
    lloc_bam32_t d_psi_bam32;       /**< wrap(psi_L - psi_G), the consistent normal */
    int64_t o_ab_mm_q20;            /**< O(a, b) of the local end point p1, mm in Q20 */
    int64_t o_cd_mm_q20;            /**< O(c, d) of p2 */
    int64_t d_rho_mm_q14;           /**< rho_L - rho_G, mm in Q14 */
    int64_t mahal2_q32;             /**< nu^T S^-1 nu in Q32.32 (-1.0: S not positive definite) */
    int64_t cost_q32;               /**< the pairing cost (match.h), Q32.32 */
} lloc_match_fx_pair_t;

/** lloc_match_cfg_default in fixed units. */
void lloc_match_fx_cfg_default(lloc_match_fx_cfg_t *cfg);

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field the "match.<field>" name. */
LLOC_MUST_CHECK lloc_status_t lloc_match_fx_cfg_validate(const lloc_match_fx_cfg_t *cfg, const char **bad_field);

/** Eq. 21 (corrected): p_robot = R(theta)^T (p_world - t), exact products, one rounding. */
void lloc_match_fx_transform_point(const lloc_fx_pose_t *pose, const lloc_fx_point_t *p_world,
                                   lloc_fx_point64_t *p_robot);

/**
 * Match local segments against the map: lloc_match_run in fixed point.
 * @param view  the lines to try, or NULL: every line of the map
 * @param P3x3  the pose covariance, row-major Q40.24 (mm^2, mm mrad, mrad^2), or NULL
 * @param fx    saturation counters (may be NULL)
 * @return as lloc_match_run (LLOC_OK, LLOC_ERR_FULL, LLOC_ERR_ARG: NULL, n_local > UINT16_MAX, a
 *         view id past the map); LLOC_ERR_RANGE for a pose or P at the limits of their formats;
 *         LLOC_ERR_OVERFLOW when a saturation was counted (the pairs are valid; a trial whose S
 *         saturated failed the Mahalanobis gate). Pairs sorted by local_idx.
 */
LLOC_MUST_CHECK lloc_status_t lloc_match_fx_run(const lloc_match_fx_cfg_t *cfg, const lloc_fx_map_t *map,
                                                const lloc_map_fx_view_t *view, const lloc_fx_pose_t *pose,
                                                const lloc_q40_24_t *P3x3, const lloc_fx_segment_t *local,
                                                size_t n_local, lloc_match_fx_pair_t *pairs, size_t cap,
                                                size_t *n_pairs, lloc_match_stats_t *stats, lloc_fx_stats_t *fx);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MATCH_FX_H */
