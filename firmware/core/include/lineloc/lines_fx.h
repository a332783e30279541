/**
 * @file lines_fx.h
 * @brief The line extractor of lines.h in fixed point, for cores without an FPU (docs/fixed-point.md).
 *
 * The same algorithms as lloc_lines_extract (the paper's sequential least squares with the fixed
 * or the dynamic threshold, split-and-merge, the TLS or the slope fit, the end trimming and the
 * covariance): the control flow is one text with lines.c (lines_flow_priv.h), the arithmetic under
 * it is lines_fx.c's, function for function with lines.c's, taking the same decisions from
 * integers. Not in this build yet: the de-skew of a moving sensor
 * (lloc_lines_extract_moving; the fixed extractor is the twist-NULL call).
 *
 * Units and scaling (every length in millimetres):
 *   ranges       integer mm (lloc_fx_scan_t.range_mm, as the LRF gives them)
 *   beam angles  BAM32 (2^32 per turn) for the start, Q16.48 turns for the increment
 *   points       Q18.14 mm (x = r cos(phi) rounded to 2^-14 mm, |x| <= 65535 mm < 2^30 units)
 *   line sums    exact integers: n, sum x, sum y in 64 bits (< 2^40), sum x^2, xy, y^2 in 128 bits
 *                (< 2^70: 722 beams of 65.5 m in Q14); central moments n Sxx - Sx^2 in 128 bits
 *   line         unit normal in Q2.30, distance in Q20.44 mm (int64) while fitting; output
 *                psi in BAM32, rho in Q18.14 mm
 *   distances    Q18.14 mm (point to line, thresholds)
 *   covariance   of (psi, rho): aa in rad^2 Q14.50, ab in rad mm Q24.40, bb in mm^2 Q36.28;
 *                dbias: dpsi/db in rad/mm Q24.40, drho/db (mm/mm) Q34.30
 * Nothing in it can overflow for any input the scan type can hold, except an output of a
 * meaningless fit (a 1 mm "wall" far away with metres of noise: a variance beyond its Q format,
 * an end point beyond 131 m): such a set is dropped like a non-finite fit of the float build,
 * counted in the lloc_fx_stats_t and reported as LLOC_ERR_OVERFLOW; never wrapped.
 *
 * Memory: lloc_lines_fx_work_t is 10 B per beam + 0.35 kB (3964 B at 361 beams; no direction table:
 * lloc_fx_sincos is a table lookup and a few products).
 */
#ifndef LINELOC_LINES_FX_H
#define LINELOC_LINES_FX_H

#include "lineloc/fixed.h"
#include "lineloc/lines.h"

/* Compile-time features of the fixed extractor (docs/config.md, "Compile-time capacities";
 * docs/fixed-point-localizer.md, "Features left out on the F103"): 1 (the default) builds the
 * feature, 0 leaves its code out and lloc_lines_fx_cfg_validate refuses a configuration that asks
 * for it (LLOC_ERR_RANGE with the parameter's name). */
#ifndef LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD /* lines.dynamic_threshold 1 (default 0) */
#define LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD 1
#endif
#ifndef LLOC_CFG_FX_LINES_DESKEW /* lines.deskew 1 (the default: a build without it needs lines.deskew 0) */
#define LLOC_CFG_FX_LINES_DESKEW 1
#endif
#ifndef LLOC_CFG_FX_LINES_SLOPE_FIT /* lines.fit 1, the paper's eqs. 19-20 (default 0, TLS) */
#define LLOC_CFG_FX_LINES_SLOPE_FIT 1
#endif
/* Not a feature but a speed-up with the same results (docs/fixed-point.md, "The growth's put-off
 * refits"): 1 (the default) lets the LSQ growth skip the refit after an inlier while a bound proves
 * that the refit could not change the next decision; 0 refits after every inlier, as the float
 * build does (tools/fixed/lines_fx_fingerprint.c compares the two). */
#ifndef LLOC_CFG_FX_LINES_LAZY_REFIT
#define LLOC_CFG_FX_LINES_LAZY_REFIT 1
#endif

#ifdef __cplusplus
extern "C" {
#endif

/** A point in the robot frame, Q18.14 mm. */
typedef struct {
    lloc_q18_14_t x_mm_q14;
    lloc_q18_14_t y_mm_q14;
} lloc_fx_point_t;

/** One polar scan (lloc_scan_t with integer angles): beam i at start_bam32 + i * increment_turn_q48. */
typedef struct {
    uint32_t t_us;
    uint16_t n_beams;                       /**< <= LLOC_CFG_MAX_BEAMS */
    lloc_bam32_t start_bam32;               /**< first beam, BAM32 */
    lloc_q16_48_t increment_turn_q48;       /**< between beams, turns in Q16.48 (LMS 0.5 deg: 2^48 / 720) */
    uint16_t range_mm[LLOC_CFG_MAX_BEAMS];  /**< valid only where status is LLOC_BEAM_OK */
    uint8_t status[LLOC_CFG_MAX_BEAMS];     /**< LLOC_BEAM_* */
} lloc_fx_scan_t;

/** Extractor settings in fixed units; the fields and ranges of lloc_lines_cfg_t (lines.h), with
 * N2 given as a count (lloc_lines_n2 of the real configuration). */
typedef struct {
    uint8_t algorithm;                      /**< LLOC_LINES_ALGO_* */
    uint8_t fit;                            /**< LLOC_LINES_FIT_* */
    uint8_t dynamic_threshold;              /**< 0/1 */
    uint8_t refine_ends;                    /**< 0/1 */
    uint32_t n1;                            /**< [3, LLOC_LINES_MAX_N1] */
    uint32_t n2;                            /**< [2, n1] */
    uint32_t min_points;                    /**< [2, 1000] */
    uint32_t max_skip;                      /**< [0, 100] */
    lloc_q18_14_t min_range_mm_q14;         /**< [0, 10 m] */
    lloc_q18_14_t max_range_mm_q14;         /**< (min_range, 131 m]; ranges stop at 65.535 m anyway */
    lloc_q18_14_t dist_thresh_mm_q14;       /**< (0, 5 m] */
    lloc_q18_14_t dist_thresh_max_mm_q14;   /**< [dist_thresh_min, 5 m], > 0 */
    lloc_q18_14_t dist_thresh_min_mm_q14;   /**< [0, 5 m] */
    uint32_t dyn_scale_q16;                 /**< [1, 10] in Q16.16 */
    lloc_q18_14_t max_gap_mm_q14;           /**< (0, 100 m] */
    lloc_q18_14_t sigma_r0_mm_q14;          /**< [0, 1 m] */
    lloc_q2_30_t sigma_r1_q30;              /**< [0, 0.1] */
    lloc_q2_30_t sigma_phi_rad_q30;         /**< [0, 0.1] rad */
    lloc_q18_14_t sigma_tilt_mm_q14;        /**< [0, 0.5 m] */
    lloc_q18_14_t sigma_bias_mm_q14;        /**< [0, 0.5 m] */
    lloc_q18_14_t min_length_mm_q14;        /**< [0, 100 m] */
} lloc_lines_fx_cfg_t;

/** A segment (lloc_segment_t in fixed units; robot frame). */
typedef struct {
    lloc_fx_point_t p1;                 /**< first member projected onto the line (lower beam) */
    lloc_fx_point_t p2;                 /**< last member projected */
    lloc_bam32_t psi_bam32;             /**< normal angle, [-pi, pi) (pi is -2^31) */
    lloc_q18_14_t rho_mm_q14;           /**< distance >= 0 */
    lloc_q14_50_t cov_psi2_q50;         /**< var psi, rad^2 */
    lloc_q24_40_t cov_psi_rho_q40;      /**< cov(psi, rho), rad mm */
    lloc_q36_28_t cov_rho2_q28;         /**< var rho, mm^2 */
    lloc_q24_40_t dpsi_db_q40;          /**< dpsi/db, rad/mm (lines.h, "Correlated range error") */
    lloc_q34_30_t drho_db_q30;          /**< drho/db, mm/mm */
    uint16_t n_points;
    uint16_t first_beam;
    uint16_t last_beam;
    lloc_q18_14_t threshold_mm_q14;     /**< the distance threshold used */
} lloc_fx_segment_t;

#define LLOC_LINES_FX_BIT_WORDS ((LLOC_CFG_MAX_BEAMS + 31u) / 32u)

/** Scratch of one extraction (caller-owned, meaningless between calls). */
typedef struct {
    lloc_fx_point_t pt[LLOC_CFG_MAX_BEAMS];  /**< usable points, scan order */
    uint16_t beam[LLOC_CFG_MAX_BEAMS];       /**< beam index of each point */
    uint32_t gap[LLOC_LINES_FX_BIT_WORDS];   /**< bit k: a gap-free run ends at point k */
    uint32_t bits[LLOC_LINES_FX_BIT_WORDS];  /**< LSQ: inliers of the segment being built; split: starts */
    lloc_q18_14_t dist[LLOC_LINES_MAX_N1];   /**< group distances for the dynamic threshold */
} lloc_lines_fx_work_t;

/** The defaults of lloc_lines_cfg_default in fixed units. */
void lloc_lines_fx_cfg_default(lloc_lines_fx_cfg_t *cfg);

/** Check every field; LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field (if not NULL)
 * the "lines.<field>" name of the real configuration. */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_cfg_validate(const lloc_lines_fx_cfg_t *cfg, const char **bad_field);

/**
 * Extract the segments of one scan: lloc_lines_extract in fixed point.
 * @param stats may be NULL; @param fx the saturation counters (may be NULL: then only the status
 *        says that one happened).
 * @return as lloc_lines_extract (LLOC_OK, LLOC_ERR_FULL, LLOC_ERR_DEGENERATE, LLOC_ERR_RANGE,
 *         LLOC_ERR_ARG), plus LLOC_ERR_OVERFLOW when a fit's output did not fit its format: that
 *         set was dropped (counted in stats->n_groups_rejected and fx->n_overflow), every segment
 *         in out is complete and correct. Overflow takes precedence over FULL in the status.
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_extract(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                                    lloc_lines_fx_work_t *work, lloc_fx_segment_t *out, size_t cap,
                                                    size_t *n_out, lloc_lines_stats_t *stats, lloc_fx_stats_t *fx);

/**
 * The sensor's motion while the scan was taken and the scan's timing, for the de-skew
 * (lloc_lines_fx_extract_moving; lines.h "Per-beam timing" and lloc_lines_twist_t): beam i measured
 * at off_i = (i mod ns) T + (i / (N - 1)) s T after beam 0, tau_i = off_i - t_ref with t_ref half the
 * largest offset; the point moved to the sensor at t_ref, p_ref = R(w tau) p + tau (vx, vy), to second
 * order in w tau (cos = 1 - th^2/2, sin = th) exactly as the float build.
 */
typedef struct {
    int64_t vx_mm_s_q16;          /**< the sensor's velocity in its own axes, mm/s in Q16 (|v| <= 20 m/s) */
    int64_t vy_mm_s_q16;
    int64_t w_rad_s_q30;          /**< its turn rate, rad/s in Q30 (|w| <= 8 rad/s) */
    uint8_t n_sweeps;             /**< ns, [1, 4] (lines.n_sweeps) */
    int64_t sweep_s_q32;          /**< T, seconds in Q32, (0, 1] (lines.sweep_s) */
    lloc_q2_30_t fov_share_q30;   /**< s, (0, 1] (lines.fov_share) */
} lloc_lines_fx_motion_t;

/**
 * lloc_lines_fx_extract for a moving sensor (lloc_lines_extract_moving): motion NULL, or a sensor at
 * rest (all three rates zero), gives lloc_lines_fx_extract's result bit for bit; otherwise every
 * usable point is de-skewed as it is made (the range and the beam direction of its covariance stay
 * the measured ones, as in the float build). @return as lloc_lines_fx_extract; LLOC_ERR_RANGE for
 * a motion outside the stated bounds.
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_extract_moving(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                                           const lloc_lines_fx_motion_t *motion,
                                                           lloc_lines_fx_work_t *work, lloc_fx_segment_t *out,
                                                           size_t cap, size_t *n_out, lloc_lines_stats_t *stats,
                                                           lloc_fx_stats_t *fx);

/**
 * lloc_lines_fit in fixed point: one line through n points (Q18.14 mm, |coordinate| < 2^30), the
 * points taken as beams from the origin (range = |p|). @return LLOC_OK, LLOC_ERR_ARG (NULL, n < 2,
 * n > LLOC_CFG_MAX_BEAMS, a coordinate beyond +-65535 mm), LLOC_ERR_DEGENERATE (no unique line),
 * LLOC_ERR_OVERFLOW (an output beyond its format: *seg untouched; counted in fx if not NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_fit(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_point_t *pts, size_t n,
                                                lloc_fx_segment_t *seg, lloc_fx_stats_t *fx);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LINES_FX_H */
