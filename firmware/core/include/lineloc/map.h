/**
 * @file map.h
 * @brief The global line map (paper §III.A.2): a fixed-capacity set of world-frame segments,
 *        each with its own (alpha, r) covariance.
 *
 * A map is never exact. Every map line carries the covariance of its normal form
 * (alpha rad, r m) — from the first scan's fits (plus the pose uncertainty of that scan) when the
 * map is built the paper's way, or from a survey sigma when a floor plan is loaded — and the
 * matching gate and the EKF update add it to the measurement's covariance.
 *
 * Frames: world, x/y in metres, angles CCW from +x (REP 103). A world line is
 * { p : p . (cos alpha, sin alpha) = r }, stored canonical (r >= 0, alpha in (-pi, pi]).
 * Robot-frame segments use (psi, rho) in the same form (see ekf.h).
 *
 * Capacity: LLOC_CFG_MAX_MAP_LINES. A full map is LLOC_ERR_FULL and a counter; nothing is
 * overwritten. Segments with NaN/Inf, shorter than LLOC_MAP_MIN_LENGTH_M or with a covariance
 * that is not positive semi-definite are refused and counted.
 */
#ifndef LINELOC_MAP_H
#define LINELOC_MAP_H

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef LLOC_CFG_MAX_MAP_LINES
#define LLOC_CFG_MAX_MAP_LINES 64u
#endif

/** Shortest segment the map accepts, m (shorter ones have no usable direction). */
#define LLOC_MAP_MIN_LENGTH_M LLOC_R(0.01)

/** The map (caller-owned; lloc_map_init before use). */
typedef struct {
    lloc_segment_t seg[LLOC_CFG_MAX_MAP_LINES]; /**< world frame; seg[i].line = (alpha, r) + cov */
    uint16_t n;                                 /**< lines in use, seg[0 .. n-1] */
    uint32_t rejected_full;                     /**< adds refused because the map was full */
    uint32_t rejected_invalid;                  /**< adds refused: non-finite, degenerate, cov not PSD */
} lloc_map_t;

/** Empty the map and zero its counters. */
void lloc_map_init(lloc_map_t *map);

/**
 * Add one world-frame segment as given (end points, line, covariance). The line is stored
 * canonical (r >= 0, alpha wrapped to (-pi, pi]; cov.ab changes sign with a flip).
 * @return LLOC_OK; LLOC_ERR_FULL (map unchanged, rejected_full++); LLOC_ERR_NONFINITE or
 *         LLOC_ERR_DEGENERATE (rejected_invalid++); LLOC_ERR_ARG for NULL.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_add(lloc_map_t *map, const lloc_segment_t *seg_world);

/**
 * The normal form of the line through p1, p2 and its covariance when each end point is off by
 * an independent N(0, sigma_m^2) perpendicular to the line (a survey error):
 * var(alpha) = 2 sigma^2 / L^2, the midpoint offset has variance sigma^2 / 2, carried into r.
 * @return LLOC_OK, LLOC_ERR_NONFINITE, LLOC_ERR_DEGENERATE (L < LLOC_MAP_MIN_LENGTH_M or
 *         sigma_m < 0), LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_line_from_points(const lloc_point_t *p1, const lloc_point_t *p2,
                                                        lloc_real_t sigma_m, lloc_nline_t *out);

/**
 * Load a list of world segments (a floor plan). For each: the line is computed from its end
 * points; its covariance is segs[i].line.cov when that is non-zero, otherwise the one
 * lloc_map_line_from_points gives for default_sigma_m (a few centimetres for a survey).
 * Invalid entries are skipped and counted; loading stops at the first LLOC_ERR_FULL.
 * @param n_added (may be NULL) lines actually added.
 * @return LLOC_OK when all were added, else the first error met.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_load(lloc_map_t *map, const lloc_segment_t *segs_world, size_t n,
                                            lloc_real_t default_sigma_m, size_t *n_added);

/**
 * Carry one robot-frame segment seen from pose into the world frame (the inverse of eq. 21):
 * p_world = R(theta) p_robot + t; alpha = psi + theta, r = rho + x cos(alpha) + y sin(alpha)
 * (flipped to (alpha + pi, -r) when r < 0). The covariance is J_l C_l J_l^T (+ J_p P J_p^T when
 * P3x3, row-major, is not NULL), with J_l = d(alpha, r)/d(psi, rho) and J_p = d(alpha, r)/d(pose).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_segment_to_world(const lloc_segment_t *seg_robot,
                                                        const lloc_pose_t *pose,
                                                        const lloc_real_t *P3x3,
                                                        lloc_segment_t *seg_world);

/**
 * The paper's way: build (add to) the map from the segments of one scan taken at a known pose
 * (with its 3x3 covariance, row-major, or NULL for an exactly known pose). Each segment goes
 * through lloc_map_segment_to_world and lloc_map_add; invalid ones are skipped and counted.
 * @return LLOC_OK when all were added, else the first error met (LLOC_ERR_FULL stops).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_build_from_scan_segments(lloc_map_t *map,
                                                                const lloc_segment_t *segs_robot,
                                                                size_t n, const lloc_pose_t *pose,
                                                                const lloc_real_t *P3x3,
                                                                size_t *n_added);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MAP_H */
