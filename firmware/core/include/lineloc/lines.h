/**
 * @file lines.h
 * @brief Line segments from one polar laser scan (paper §III.A.1), with the (psi, rho) covariance
 *        of each segment (§III.A.3, eq. 24 re-derived; see docs/lines.md).
 *
 * Two extractors with one output type (lloc_segment_t, robot frame):
 *   - LLOC_LINES_ALGO_LSQ: the paper's. A group of N1 consecutive points is fitted; when at least
 *     N2 = ceil(n2_frac * N1) of them lie within the threshold a line is born, refitted on those
 *     points, the inlier with the smallest index is one end; the segment grows over the following
 *     points (each inlier refits the line from running sums); a point too far from the last inlier
 *     (max_gap_m) or more than max_skip consecutive outliers end it, the last inlier is the other
 *     end; the next group starts after it. A failed group advances by one point.
 *     Threshold: fixed (dist_thresh_m, the paper's disT) or dynamic (the N2-th smallest distance
 *     in the group, accepted when below dist_thresh_max_m, the paper's disTmax; see dyn_scale).
 *   - LLOC_LINES_ALGO_SPLIT_MERGE: iterative end-point fit (split at the farthest point from the
 *     chord while it is farther than dist_thresh_m) on each gap-free run, then adjacent collinear
 *     pieces are merged when their joint fit keeps every point within dist_thresh_m.
 *
 * Fit: total least squares in normal form (default), or the paper's slope/intercept regression
 * (eqs. 19-20, converted by eqs. 22-23) as a reference variant. The latter regresses y on x, so
 * it breaks down for walls parallel to the robot's y axis (x = const, "vertical" in the x-y plot):
 * kept only to show why the normal form is used.
 *
 * Every segment: end points = first/last inlier projected onto the fitted line; normal form
 * p . (cos psi, sin psi) = rho with rho >= 0, psi in (-pi, pi]; covariance of (psi, rho) by
 * first-order propagation of per-beam noise (sigma_r = a + b * range along the beam, sigma_phi
 * across it) through the TLS solution, plus the part of a range error common to all beams of the
 * segment (sigma_bias_m, "Correlated range error" below), whose Jacobian comes out in dbias.
 * Segments with fewer than min_points points or shorter than min_length_m are dropped.
 *
 * Per-beam timing (lloc_lines_extract_moving): the beams of one scan are not measured at one
 * instant. With ns = n_sweeps, T = sweep_s, s = fov_share, N = n_beams, beam i is measured at
 *     off_i = (i mod ns) * T + (i / (N - 1)) * s * T        after beam 0 (off_i = 0 when N = 1):
 * the LMS 2xx at 0.5 deg interlaces ns = 2 mirror sweeps of T = 1/75 s (beam i from sweep i mod 2)
 * and covers the 180 deg field in s = 0.5 of a sweep. The scan's reference time (lloc_scan_t.t_us,
 * "the middle") is t_ref = (min_i off_i + max_i off_i) / 2, and tau_i = off_i - t_ref.
 * (This is beam_offsets_s() of host/lineloc/sim/lrf.py, the simulator's truth; checked by
 * tests/host/test_lines_timing.py.)
 *
 * Correlated range error: a range offset b shared by every beam of a segment (an LMS 2xx's
 * systematic error) moves point k by b along its beam. With the fit's direction t, centroid c,
 * u_k = t . (p_k - c), e0 = t . c, h = lambda_max - lambda_min and c_k = cos(phi_k - psi), to
 * first order (the same propagation as the per-beam noise, docs/lines.md "Covariance"):
 *     dpsi/db = -sum(u_k c_k) / h,    drho/db = e0 dpsi/db + mean(c_k).
 * lloc_segment_t.dbias = J_b = (dpsi/db, drho/db); the covariance includes sigma_bias_m^2 J_b J_b^T
 * (it does not shrink with the number of points). A filter that carries the range offset as a
 * (consider) state uses dbias and takes cov - sigma_bias_m^2 J_b J_b^T as the independent part.
 * The same error also differs along a wall (the LMS's systematic error changes with range and
 * beam angle): a difference D between the two ends moves point k by (u_k / len) D along its beam,
 * len = sqrt(12 var(u)) the segment's length as the fit sees it, so
 *     dpsi/dD = -sum(u_k^2 c_k) / (h len),    drho/dD = e0 dpsi/dD + sum(u_k c_k) / (n len),
 * and the covariance includes sigma_tilt_m^2 K K^T too: a wall's angle is not trusted beyond
 * sigma_tilt_m / len.
 *
 * No allocation: the caller owns the configuration, a scratch lloc_lines_work_t (18 B per beam in
 * float with the direction table, 10 B without, plus 0.3 kB: 13.4 kB at 722 beams, 6.9 kB at 362;
 * docs/lines.md, "Memory"; reusable across scans, initialised once by lloc_lines_work_init) and
 * the output array. The scan must stay unchanged during the call (ranges are read from it again).
 * Not re-entrant on one work.
 */
#ifndef LINELOC_LINES_H
#define LINELOC_LINES_H

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Largest group size N1 (the dynamic threshold selects from an array of this size; also the
 * upper bound of the parameter lines.n1). */
#ifndef LLOC_CFG_LINES_MAX_N1
#define LLOC_CFG_LINES_MAX_N1 64u
#endif
#define LLOC_LINES_MAX_N1 LLOC_CFG_LINES_MAX_N1

/** End trimming (refine_ends): at most this many refits per segment, and no point nearer than
 * LLOC_LINES_TRIM_FLOOR_M to the line is trimmed by the residual test (the 1 mm range resolution). */
#define LLOC_LINES_TRIM_MAX 24u
#define LLOC_LINES_TRIM_FLOOR_M LLOC_R(0.002)

/** Extractors (lloc_lines_cfg_t.algorithm). */
#define LLOC_LINES_ALGO_LSQ         0u  /**< the paper's sequential least squares (default) */
#define LLOC_LINES_ALGO_SPLIT_MERGE 1u  /**< iterative end-point fit + merge */
/** 0: the build has only the paper's extractor (a small target; split-and-merge is for comparing
 * them on the host): lines.algorithm SPLIT_MERGE is refused. */
#ifndef LLOC_CFG_LINES_SPLIT_MERGE
#define LLOC_CFG_LINES_SPLIT_MERGE 1
#endif
/** The largest lines.algorithm this build takes. */
#define LLOC_LINES_ALGO_MAX (LLOC_CFG_LINES_SPLIT_MERGE ? LLOC_LINES_ALGO_SPLIT_MERGE : LLOC_LINES_ALGO_LSQ)

/** Line fits (lloc_lines_cfg_t.fit). */
#define LLOC_LINES_FIT_TLS   0u  /**< total least squares, normal form (default) */
#define LLOC_LINES_FIT_SLOPE 1u  /**< paper eqs. 19-20 (y = m x + k), then eqs. 22-23 */

/** Extractor settings (const; the caller owns them). Ranges are for lloc_lines_cfg_validate. */
typedef struct {
    uint8_t algorithm;              /**< LLOC_LINES_ALGO_* */
    uint8_t fit;                    /**< LLOC_LINES_FIT_* */
    uint8_t dynamic_threshold;      /**< 0/1, LSQ only: the paper's dynamic threshold; default 0 */
    uint8_t refine_ends;            /**< 0/1: claim unclaimed on-line neighbours before a segment's first
                                         point (LSQ) / of dropped stubs (split-merge), and trim end
                                         points off the final fit (corners: farther than
                                         max(thr/2, 3 sigma), or a studentised residual above 3;
                                         up to LLOC_LINES_TRIM_MAX refits); paper: 0; default 1 */
    uint8_t deskew;                 /**< 0/1: lloc_lines_extract_moving moves each point to the
                                         reference time (see above); default 1 */
    uint8_t n_sweeps;               /**< ns: interlaced sweeps per scan, [1, 4]; LMS 2xx 0.5 deg: 2 */
    uint32_t n1;                    /**< group size N1, [3, LLOC_LINES_MAX_N1]; default 10 */
    uint32_t min_points;            /**< fewer points: no segment, [2, 1000]; default 8 */
    uint32_t max_skip;              /**< LSQ growth: consecutive outliers tolerated, [0, 100]; default 2 */
    lloc_real_t n2_frac;            /**< N2 = ceil(n2_frac * N1) >= 2, (0, 1]; paper 0.75 */
    lloc_real_t min_range_m;        /**< nearer beams dropped, [0, 10]; paper 0.40 */
    lloc_real_t max_range_m;        /**< farther beams dropped, (min_range_m, 1000]; default 30 */
    lloc_real_t dist_thresh_m;      /**< disT: point-to-line threshold, (0, 5]; default 0.05 */
    lloc_real_t dist_thresh_max_m;  /**< disTmax (dynamic), [dist_thresh_min_m, 5]; default 0.10 */
    lloc_real_t dyn_scale;          /**< dynamic threshold = dyn_scale * N2-th distance, [1, 10];
                                         paper 1; default 3 (see docs/lines.md) */
    lloc_real_t dist_thresh_min_m;  /**< floor of the dynamic threshold, [0, 5]; paper 0; default 0.02 */
    lloc_real_t max_gap_m;          /**< larger jump between neighbours ends a segment, (0, 100]; default 0.25 */
    lloc_real_t sigma_r0_m;         /**< range noise sigma_r = sigma_r0_m + sigma_r1 * range, [0, 1]; default 0.01 */
    lloc_real_t sigma_r1;           /**< range-proportional part (m/m), [0, 0.1]; default 0 */
    lloc_real_t sigma_phi_rad;      /**< bearing noise, [0, 0.1]; default 0 */
    lloc_real_t sigma_tilt_m;       /**< 1 sigma of how much that error differs between a segment's
                                         two ends (a tilt of sigma_tilt_m / length), [0, 0.5] m;
                                         default 0.01 (docs/lines.md, "Correlated range error") */
    lloc_real_t sigma_bias_m;       /**< 1 sigma of a range error common to all beams of a segment,
                                         [0, 0.5]; default 0.02 (LMS 211/221/291 mm mode: systematic
                                         +-35 mm, data sheet 8 008 970; uniform in +-35 mm has
                                         sigma 35 / sqrt(3) = 20 mm) */
    lloc_real_t min_length_m;       /**< shorter segments (|p2 - p1|) dropped, [0, 100]; default 0.3 */
    lloc_real_t sweep_s;            /**< T: one mirror sweep, (0, 1] s; LMS 2xx: 1/75 s */
    lloc_real_t fov_share;          /**< s: share of a sweep the field of view takes, (0, 1]; LMS 2xx
                                         180 deg of a 360 deg revolution: 0.5 */
} lloc_lines_cfg_t;

/**
 * The sensor's velocity at the scan's reference time, in the sensor frame (x forward, y left,
 * REP 103): vx_m_s, vy_m_s in m/s, w_rad_s counter-clockwise in rad/s; taken constant over the
 * scan. The sensor pose at tau (s, later than the reference when > 0) relative to the sensor at the
 * reference time is the constant-twist motion, theta = w tau, t(tau) = tau (vx, vy) (the exact
 * one's tau theta / 2 terms are left out); a point p measured at tau in the sensor frame at tau is
 *     p_ref = R(theta) p + t(tau),   R to second order: cos = 1 - theta^2 / 2, sin = theta
 * in the sensor frame at the reference time: within 0.1 mm of the exact motion at 8 m, 1 m/s and
 * 2 rad/s (a scan lasts 20 ms). For an LRF off the robot's centre, the sensor's vx, vy include the
 * lever arm: v_sensor = R(-yaw_mount) (v_robot + w x r_mount).
 */
typedef struct {
    lloc_real_t vx_m_s;
    lloc_real_t vy_m_s;
    lloc_real_t w_rad_s;
} lloc_lines_twist_t;

/** Counters of one extraction (all reset by every call). */
typedef struct {
    uint16_t n_points;          /**< beams that became points */
    uint16_t n_invalid;         /**< beams with a status other than LLOC_BEAM_OK */
    uint16_t n_too_near;        /**< below min_range_m */
    uint16_t n_too_far;         /**< above max_range_m */
    uint16_t n_groups;          /**< LSQ groups tried / split-merge intervals examined */
    uint16_t n_groups_rejected; /**< LSQ groups without N2 inliers (or degenerate) */
    uint16_t n_short;           /**< candidate segments dropped for < min_points or < min_length_m */
    uint16_t n_merged;          /**< split-merge: merges done */
    uint16_t n_full;            /**< segments lost because the output array was full */
} lloc_lines_stats_t;

/** Keep a table of the beam directions in lloc_lines_work_t (2 x 4 B per beam in float) while the
 * scan geometry repeats, instead of cos/sin of every usable beam on every scan. Either way the
 * points are bit for bit the same (the same angle through the same functions); 0 trades the
 * table's RAM for about 2 x 361 cosf/sinf calls per scan (a small target without the CPU budget
 * of the M4F cycle). */
#ifndef LLOC_CFG_LINES_TRIG_TABLE
#define LLOC_CFG_LINES_TRIG_TABLE 1
#endif

/** 32-bit words of one bit per beam. */
#define LLOC_LINES_BIT_WORDS ((LLOC_CFG_MAX_BEAMS + 31u) / 32u)

/** Scratch of one extraction (caller-owned; contents are meaningless between calls except the
 * direction table, which lloc_lines_work_init invalidates). What must persist per point across the
 * passes: its position, its beam (for the segment's beam indices and its range, read again from the
 * scan), whether a gap-free run ends there, one more bit. */
typedef struct {
#if LLOC_CFG_LINES_TRIG_TABLE
    lloc_real_t cos_b[LLOC_CFG_MAX_BEAMS];  /**< beam direction table, kept while geometry repeats */
    lloc_real_t sin_b[LLOC_CFG_MAX_BEAMS];
#endif
    lloc_real_t trig_start_rad;
    lloc_real_t trig_inc_rad;
    uint16_t trig_n;                        /**< beams in the table (0: table invalid) */
    uint16_t trig_check;                    /**< trig_n ^ 0xA5A5: guards an uninitialised work */
    lloc_point_t pt[LLOC_CFG_MAX_BEAMS];    /**< usable points, scan order */
    uint16_t beam[LLOC_CFG_MAX_BEAMS];      /**< beam index of each point */
    uint32_t gap[LLOC_LINES_BIT_WORDS];     /**< bit k: a gap-free run ends at point k */
    uint32_t bits[LLOC_LINES_BIT_WORDS];    /**< one bit per point: LSQ, an inlier of the segment being
                                                 built; split-merge, an interval starts there (stack) */
    lloc_real_t dist[LLOC_LINES_MAX_N1];    /**< group distances for the dynamic threshold */
} lloc_lines_work_t;

/** The defaults documented in lloc_lines_cfg_t (paper values where the paper gives one). */
void lloc_lines_cfg_default(lloc_lines_cfg_t *cfg);

/** Prepare a work area before its first use (marks the direction table invalid). A work that was
 * never initialised still works (the table carries a check word), but this is the documented way. */
void lloc_lines_work_init(lloc_lines_work_t *work);

/**
 * Check every field. @return LLOC_OK, LLOC_ERR_ARG (cfg NULL) or LLOC_ERR_RANGE with *bad_field
 * (if non-NULL) set to a constant "lines.<field>" name; NaN fails every range.
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_cfg_validate(const lloc_lines_cfg_t *cfg, const char **bad_field);

/** N2 for this configuration: ceil(n2_frac * n1), at least 2 and at most n1. */
uint16_t lloc_lines_n2(const lloc_lines_cfg_t *cfg);

/**
 * Extract the segments of one scan into out[0 .. *n_out-1], in scan order.
 * @param stats may be NULL.
 * @return LLOC_OK (possibly zero segments);
 *         LLOC_ERR_FULL when more than cap segments were found: out holds the first cap, the rest
 *           are counted in stats->n_full, nothing is overwritten;
 *         LLOC_ERR_DEGENERATE when no beam of the scan is usable (*n_out = 0);
 *         LLOC_ERR_RANGE for a configuration that does not validate;
 *         LLOC_ERR_ARG for NULL pointers, n_beams 0 or above LLOC_CFG_MAX_BEAMS, an increment of 0
 *           or a field of view beyond 2 pi; LLOC_ERR_NONFINITE for a NaN/Inf angle.
 *         On any error other than LLOC_ERR_FULL, *n_out is 0 (when n_out is not NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_extract(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan,
                                                 lloc_lines_work_t *work, lloc_segment_t *out, size_t cap,
                                                 size_t *n_out, lloc_lines_stats_t *stats);

/**
 * lloc_lines_extract for a moving sensor: with cfg->deskew = 1 and twist non-NULL every usable
 * point is first moved to where it would have been seen at the reference time (the timing model
 * and lloc_lines_twist_t above); the extractor is otherwise the same. twist NULL or deskew = 0: bit
 * for bit lloc_lines_extract (which is this function with twist NULL). The covariance still uses
 * each beam's measured range and the moved point's direction; the shift itself (a few mm) is not
 * propagated into it (the twist's own error is not known here).
 * @return as lloc_lines_extract, plus LLOC_ERR_NONFINITE for a non-finite twist.
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_extract_moving(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan,
                                                        const lloc_lines_twist_t *twist, lloc_lines_work_t *work,
                                                        lloc_segment_t *out, size_t cap, size_t *n_out,
                                                        lloc_lines_stats_t *stats);

/** Time of beam i after beam 0 per the timing model above (s); 0 for n_beams < 2 or i >= n_beams. */
lloc_real_t lloc_lines_beam_offset_s(const lloc_lines_cfg_t *cfg, uint16_t n_beams, uint16_t i);

/** The scan's reference time after beam 0: (min + max of the beam offsets) / 2 (s). */
lloc_real_t lloc_lines_ref_offset_s(const lloc_lines_cfg_t *cfg, uint16_t n_beams);

/**
 * Fit one line to n points (TLS or the slope variant per cfg->fit) with the covariance of
 * (psi, rho) from the noise model of cfg, the points taken as beams from the origin.
 * p1/p2 of *seg are the first/last point projected; beams and threshold fields are zero.
 * @return LLOC_OK, LLOC_ERR_ARG (NULL, n < 2, n > LLOC_CFG_MAX_BEAMS), LLOC_ERR_NONFINITE,
 *         LLOC_ERR_DEGENERATE (no unique line: coincident points, or the slope variant on a
 *         line parallel to the y axis).
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fit(const lloc_lines_cfg_t *cfg, const lloc_point_t *pts, size_t n,
                                             lloc_segment_t *seg);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LINES_H */
