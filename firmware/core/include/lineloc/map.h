/**
 * @file map.h
 * @brief The global line map (paper §III.A.2): a fixed-capacity set of world-frame segments,
 *        each with its own (alpha, r) covariance.
 *
 * A map is never exact. Every map line carries the covariance of its normal form
 * (alpha rad, r m) — from the first scan's fits when the map is built the paper's way (the pose
 * uncertainty of that scan is then the map's anchor, shared by all lines), or from a survey
 * accuracy when a floor plan is loaded. That error is a bias (the same wall is off by the same
 * amount in every cycle): the EKF carries it as a consider state (docs/ekf.md); the matching gate
 * adds it to the measurement's covariance.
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

/**
 * The shared error of a map placed from one pose estimate (a first-scan map, paper §III.A.2):
 * every line was carried into the world frame from the same pose, so every line is off by that
 * pose's error. The lines' own covariances then hold only their fit part, and the shared part is
 * this pose's covariance P, carried through G_i = d(alpha_i, r_i)/d(pose) (lloc_map_anchor_jacobian).
 * The EKF treats the anchor pose error as a consider state (docs/ekf.md, "Map error as a bias").
 */
typedef struct {
    uint8_t on;                        /**< 1: the map is anchored (all its lines) */
    lloc_pose_t pose;                  /**< the pose estimate the lines were placed from (world) */
    lloc_real_t P[3][3];               /**< its covariance then (m^2, m rad, rad^2) */
} lloc_map_anchor_t;

/** The map (caller-owned; lloc_map_init before use). */
typedef struct {
    lloc_segment_t seg[LLOC_CFG_MAX_MAP_LINES]; /**< world frame; seg[i].line = (alpha, r) + cov */
    uint16_t n;                                 /**< lines in use, seg[0 .. n-1] */
    lloc_map_anchor_t anchor;                   /**< off unless built by lloc_map_build_anchored */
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

/** A map row, the layout map files, the host tools and their shims exchange: x1 y1 x2 y2 (m,
 * world) alpha (rad) r (m) cov_aa (rad^2) cov_ab (m rad) cov_bb (m^2). */
#define LLOC_MAP_ROW_N 9u

/** lloc_map_add of the segment a row describes (its line and covariance as given). */
LLOC_MUST_CHECK lloc_status_t lloc_map_add_row(lloc_map_t *map, const lloc_real_t row[LLOC_MAP_ROW_N]);

/**
 * The normal form of the line through p1, p2 and the covariance of a surveyed wall: its offset
 * along the normal off by N(0, sigma_perp_m^2) at the wall's middle and its direction off by
 * N(0, sigma_angle_rad^2), independently (a floor plan's "position and angle accuracy"):
 * var(alpha) = sigma_angle^2, the offset at the midpoint m has variance sigma_perp^2, carried
 * into r (r = n . m, dr = d(offset) + k d(alpha), k = dr/d(alpha) at m).
 * @return LLOC_OK, LLOC_ERR_NONFINITE, LLOC_ERR_DEGENERATE (L < LLOC_MAP_MIN_LENGTH_M or a sigma
 *         < 0), LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_line_from_survey(const lloc_point_t *p1, const lloc_point_t *p2,
                                                        lloc_real_t sigma_perp_m, lloc_real_t sigma_angle_rad,
                                                        lloc_nline_t *out);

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
 * P3x3, row-major, is not NULL), with J_l = d(alpha, r)/d(psi, rho) and J_p = d(alpha, r)/d(pose);
 * the range-offset sensitivity dbias goes through J_l too.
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

/**
 * The paper's way with the shared error kept apart: as lloc_map_build_from_scan_segments, but every
 * line keeps only its fit covariance and the map records the pose and its covariance P3x3 (NULL:
 * an exactly known pose, the anchor stays off) as its anchor. Any earlier lines and anchor are
 * replaced (the map is emptied first; its counters are kept).
 * @return as lloc_map_build_from_scan_segments.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_build_anchored(lloc_map_t *map, const lloc_segment_t *segs_robot,
                                                      size_t n, const lloc_pose_t *pose,
                                                      const lloc_real_t *P3x3, size_t *n_added);

/**
 * G = d(alpha, r)/d(anchor pose) of line i of an anchored map (2x3): [[0, 0, 1],
 * [cos alpha, sin alpha, -x0 sin alpha + y0 cos alpha]] with the stored (canonical) alpha.
 * @return LLOC_OK; LLOC_ERR_STATE (map not anchored: G is zero); LLOC_ERR_ARG (NULL, i >= n).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_anchor_jacobian(const lloc_map_t *map, uint16_t i, lloc_real_t G[2][3]);

/**
 * The whole covariance of line i: its own, plus G P G^T of the anchor when the map is anchored.
 * @return LLOC_OK or LLOC_ERR_ARG (NULL, i >= n).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_line_cov_total(const lloc_map_t *map, uint16_t i, lloc_cov2_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MAP_H */
