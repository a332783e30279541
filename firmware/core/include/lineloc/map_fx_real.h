/**
 * @file map_fx_real.h
 * @brief Conversions between the fixed map, pose and covariances (map_fx.h, match_fx.h) and the
 *        real build's (map.h, types.h), for hosts, tests and the comparison with the float/double
 *        builds. Not part of a fixed-point target's image (it computes in lloc_real_t).
 *
 * Every conversion rounds to nearest and counts a value beyond its fixed format in *fx (may be
 * NULL) and returns LLOC_ERR_OVERFLOW (never a wrapped value); non-finite input is
 * LLOC_ERR_NONFINITE. Covariances: the real build's (m, rad) entries times 1e6 are the fixed
 * build's (mm, mrad) ones, in Q40.24.
 */
#ifndef LINELOC_MAP_FX_REAL_H
#define LINELOC_MAP_FX_REAL_H

#include "lineloc/fixed_real.h"
#include "lineloc/map_fx.h"
#include "lineloc/match_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** A pose: x, y beyond +-131 m is LLOC_ERR_OVERFLOW (out saturated), theta reduced mod 2 pi. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_pose_from_real(const lloc_pose_t *in, lloc_fx_pose_t *out, lloc_fx_stats_t *fx);
void lloc_fx_pose_to_real(const lloc_fx_pose_t *in, lloc_pose_t *out);

/** One variance/covariance entry in milli-units: v (m^2, m rad or rad^2) * 1e6 in Q40.24, and back. */
lloc_q40_24_t lloc_fx_q40_24_from_real(lloc_real_t v, lloc_fx_stats_t *fx);
lloc_real_t lloc_fx_q40_24_to_real(lloc_q40_24_t v);

/** A 2x2 covariance of (angle rad, length m) or any (m, rad) pair. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_cov2_from_real(const lloc_cov2_t *in, lloc_fx_cov2_t *out, lloc_fx_stats_t *fx);
void lloc_fx_cov2_to_real(const lloc_fx_cov2_t *in, lloc_cov2_t *out);

/** A 3x3 pose covariance, row-major (m^2, m rad, rad^2) <-> Q40.24 (mm^2, mm mrad, mrad^2). */
LLOC_MUST_CHECK lloc_status_t lloc_fx_cov3_from_real(const lloc_real_t *P3x3, lloc_q40_24_t out[3][3], lloc_fx_stats_t *fx);
void lloc_fx_cov3_to_real(const lloc_q40_24_t in[3][3], lloc_real_t *P3x3);

/** A world map segment (lloc_map_t entry) as a fixed map line; LLOC_ERR_DEGENERATE when the
 * result is not one lloc_map_fx_line_valid keeps. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_mapline_from_segment(const lloc_segment_t *in, lloc_fx_mapline_t *out, lloc_fx_stats_t *fx);
void lloc_fx_mapline_to_segment(const lloc_fx_mapline_t *in, lloc_segment_t *out);

/**
 * A real map as a fixed one: its lines into out->store (LLOC_ERR_FULL when in->n exceeds
 * LLOC_CFG_MAP_STORE_LINES: use lloc_fx_maplines_from_real and lloc_map_fx_attach) and its anchor.
 * On error out is emptied (lloc_map_fx_init).
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_from_real(const lloc_map_t *in, lloc_fx_map_t *out, lloc_fx_stats_t *fx);

/** The lines of a real map into a caller's array of cap lines (for lloc_map_fx_attach). */
LLOC_MUST_CHECK lloc_status_t lloc_fx_maplines_from_real(const lloc_map_t *in, lloc_fx_mapline_t *out, size_t cap,
                                                         lloc_fx_stats_t *fx);

/** An expected observation in the real build's units: line (rad, m, cov rad^2, rad m, m^2) and H
 * (2x3, d(psi, rho)/d(x, y, theta): rad/m... as lloc_ekf_line_expected gives it; may be NULL). */
void lloc_fx_expected_to_real(const lloc_fx_expected_t *in, lloc_nline_t *line, lloc_real_t H[2][3]);

/** A robot-frame segment of the real build as a fixed one (the inverse of lloc_fx_segment_to_real;
 * for tests that feed the fixed matcher the float extractor's segments). */
LLOC_MUST_CHECK lloc_status_t lloc_fx_segment_from_real(const lloc_segment_t *in, lloc_fx_segment_t *out, lloc_fx_stats_t *fx);

/**
 * The fixed matcher's configuration of a real one: lengths in Q18.14 mm, T_rho in Q28 mm^2, T_psi in
 * BAM32^2, chi2 = lloc_chi2_quantile(2, mahal_prob) in Q24 (the gate probability is configuration:
 * the quantile is computed here, on the host), the ratio in Q2.30, k in Q16.16. Scalings in double.
 * @return LLOC_OK, LLOC_ERR_ARG (NULL), LLOC_ERR_RANGE (in or the result does not validate; out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_match_fx_cfg_from_real(const lloc_match_cfg_t *in, lloc_match_fx_cfg_t *out);

/** A fixed pair in the real build's units (m, rad; mahal2 and cost as numbers; -1: not computable).
 * The fixed pair does not carry the expected line and the map segment in the robot frame: with the
 * pose the pair was matched at and its map (both not NULL) they are recomputed exactly as the
 * matcher computed them (lloc_map_fx_line_robot, lloc_match_fx_transform_point); else left 0. */
void lloc_match_fx_pair_to_real(const lloc_match_fx_pair_t *in, const lloc_fx_pose_t *pose, const lloc_fx_map_t *map,
                                lloc_match_pair_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MAP_FX_REAL_H */
