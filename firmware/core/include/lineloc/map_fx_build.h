/**
 * @file map_fx_build.h
 * @brief Segments between frames, and a map built from a scan, in fixed point (issue 16): the
 *        twins of lloc_map_segment_to_world (without a pose covariance) and lloc_map_build_anchored
 *        (map.h), for the fixed-point localizer (localizer_fx.h). docs/fixed-point.md.
 *
 * A rigid transform by a pose (x, y Q18.14 mm, theta BAM32) of a fixed segment (lines_fx.h):
 *   end points p' = R(theta) p + t;  psi' = psi + theta;  rho' = rho + x cos psi' + y sin psi',
 *   flipped to (psi' + pi, -rho') when rho' < 0 (sg = -1);  k = -x sin psi' + y cos psi' (mm/rad),
 *   the covariance through J = [[1, 0], [sg k, sg]] in the segment's own formats:
 *   aa' = aa, ab' = sg (k aa + ab), bb' = k^2 aa + 2 k ab + bb;  dbias' = (dpsi/db, sg (k dpsi/db + drho/db)).
 * Every product is taken in 128 bits and rounded once per term; a result beyond its format saturates
 * and is counted in *fx (the caller drops such a segment).
 */
#ifndef LINELOC_MAP_FX_BUILD_H
#define LINELOC_MAP_FX_BUILD_H

#include "lineloc/fixed.h"
#include "lineloc/lines_fx.h"
#include "lineloc/map_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** seg carried by pose (frame of seg -> frame of pose). out may alias seg.
 * @return LLOC_OK, LLOC_ERR_ARG (NULL), LLOC_ERR_OVERFLOW (a field saturated: counted in *fx, which
 *         may be NULL; *out is then complete but not to be used). */
LLOC_MUST_CHECK lloc_status_t lloc_fx_segment_rigid(const lloc_fx_segment_t *seg, const lloc_fx_pose_t *pose,
                                                    lloc_fx_segment_t *out, lloc_fx_stats_t *fx);

/** A world-frame segment as a map line: (psi, rho) -> (alpha, r), its covariance from the segment's
 * formats (Q14.50 rad^2, Q24.40 rad mm, Q36.28 mm^2) to Q40.24 milli-units (mrad^2, mrad mm, mm^2),
 * each rounded once. @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_OVERFLOW (counted in *fx). */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_line_from_segment(const lloc_fx_segment_t *seg_world,
                                                            lloc_fx_mapline_t *out, lloc_fx_stats_t *fx);

/**
 * lloc_map_build_anchored in fixed point (paper §III.A.2, the map is the first scan): the map is
 * emptied, then every robot-frame segment is placed at pose (lloc_fx_segment_rigid) and added
 * (lloc_map_fx_add: invalid or overflowing ones refused and counted); with P3x3 (Q40.24 mm/mrad,
 * symmetrised) and at least one line the map is anchored on pose. *n_added (may be NULL): lines added.
 * @return LLOC_OK; LLOC_ERR_FULL when the map filled; the first other error of a refused segment
 *         (the rest are still tried); LLOC_ERR_ARG for NULL map or pose.
 */
LLOC_MUST_CHECK lloc_status_t lloc_map_fx_build_anchored(lloc_fx_map_t *map, const lloc_fx_segment_t *segs_robot,
                                                         size_t n, const lloc_fx_pose_t *pose,
                                                         const lloc_q40_24_t *P3x3, size_t *n_added,
                                                         lloc_fx_stats_t *fx);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_MAP_FX_BUILD_H */
