/**
 * @file localizer_fx.h
 * @brief The localizer cycle in fixed point (issue 16): predict from the encoders, extract the
 *        scan's lines, match them to the map, fuse them and the camera heading -- lloc_loc_step
 *        (localizer.h) for a core without an FPU, in the units of the fixed-point modules:
 *        odometry odom_fx.h, extractor lines_fx.h, map map_fx.h / map_fx_build.h, matcher
 *        match_fx.h, EKF ekf_fx.h (positions Q18.14 mm, angles BAM32, covariances Q40.24 in mm and
 *        mrad). docs/fixed-point.md, "The localizer".
 *
 * The same cycle as lloc_loc_step, decision for decision: the refused steps (time backwards), the
 * first step priming the encoders, an encoder jump predicting no motion, the scan checks (bad,
 * stale by max_scan_age_us, repeated, late), the prediction split at the scan's time (latency_comp),
 * the late scan carried by the share of the previous cycle's motion after its time, the segments
 * carried from the LRF's frame (mount and carry) to the robot's, the first-scan map with its anchor
 * (dropping the part of each line's covariance that the common range offset gives it), matching and
 * one update per pair, the camera heading carried from its sample time by the odometry history
 * (stale, repeated, the configured variance for 0), the pose from the host at the start of a cycle.
 * Differences, by design (docs/fixed-point.md):
 *   - the split of a step at the scan's time is exact: the first part is d * num / den rounded, the
 *     second d minus the first (the float build scales both and their sum may differ by rounding);
 *   - the de-skew's twist (the LRF's velocity from the odometry step, with the mount's lever arm)
 *     is computed in integers from the step's travel and time; the extractor moves each beam with
 *     lloc_lines_fx_extract_moving, the float build's second-order model;
 *   - no global localization (LLOC_CFG_RELOC: the F103 has none either): LOST stays LOST until a
 *     pose comes from the host (lloc_loc_fx_set_pose); no map index and no map view (every line of
 *     the map is tried: the F103 keeps a room of 24 lines).
 * The integrity monitor (integrity_fx.h) takes the same evidence as in localizer.c: every line
 * update's NIS, each wall-long segment explained (fused, or at a map wall running the same way) or
 * contradicting (a map wall in front of it, or free space in a given map), the camera's verdicts,
 * P at the end of the cycle; LOST sets P to lost_sigma_xy / pi and fuses no line.
 */
#ifndef LINELOC_LOCALIZER_FX_H
#define LINELOC_LOCALIZER_FX_H

#include "lineloc/ekf_fx.h"
#include "lineloc/integrity_fx.h"
#include "lineloc/lines_fx.h"
#include "lineloc/localizer.h"
#include "lineloc/map_fx.h"
#include "lineloc/match_fx.h"
#include "lineloc/odom_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The localizer's own settings in fixed units (lloc_loc_cfg_t; the widest first: no padding). */
typedef struct {
    int64_t sweep_s_q32;           /**< lines.sweep_s, (0, 1] s in Q32 */
    uint32_t max_scan_age_us;      /**< [1e3, 1e7] */
    uint32_t max_heading_age_us;   /**< [1e3, 1e7] */
    lloc_fx_pose_t lrf_mount;      /**< the LRF's origin and x axis in the robot frame (|x|, |y| <= 5 m) */
    lloc_q2_30_t fov_share_q30;    /**< lines.fov_share, (0, 1] */
    uint8_t mode;                  /**< LLOC_LOC_MODE_* */
    uint8_t map_source;            /**< LLOC_LOC_MAP_* */
    uint8_t latency_comp;          /**< 0/1 */
    uint8_t deskew;                /**< 0/1: lines.deskew, each beam moved to the scan's time */
    uint8_t n_sweeps;              /**< lines.n_sweeps, [1, 4] */
} lloc_loc_fx_own_cfg_t;

/** Everything the fixed localizer is configured with. */
typedef struct {
    lloc_loc_fx_own_cfg_t loc;
    lloc_odom_fx_cfg_t odom;
    lloc_lines_fx_cfg_t lines;
    lloc_match_fx_cfg_t match;
    lloc_ekf_fx_cfg_t ekf;
    lloc_integ_fx_cfg_t integ;
    lloc_q18_14_t track_mm_q14;    /**< the odometry's track (the EKF's turn Jacobian) */
} lloc_loc_fx_cfg_t;

/** LLOC_OK, LLOC_ERR_ARG, or LLOC_ERR_RANGE with *bad_field (if not NULL) the real parameter's name. */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_cfg_validate(const lloc_loc_fx_cfg_t *cfg, const char **bad_field);

/** One EKF update of the cycle. */
typedef struct {
    lloc_ekf_fx_rec_t rec;
    uint16_t local_idx;  /**< into lloc_loc_fx_diag_t.seg (LLOC_LOC_IDX_NONE: heading) */
    uint16_t map_idx;
} lloc_loc_fx_update_t;

/** A cycle's pairs and update records. They are written after the extraction, into the memory of
 * its scratch (lloc_localizer_fx_t.work): lloc_loc_fx_diag_t points at them. */
typedef struct {
    lloc_match_fx_pair_t pairs[LLOC_LOC_MAX_PAIRS];
    lloc_loc_fx_update_t upd[LLOC_LOC_MAX_UPDATES];
    lloc_ekf_fx_line_work_t ekf_line;  /**< the inputs of the line update being run (not a record) */
} lloc_loc_fx_records_t;

/** What one step did (lloc_loc_diag_t in fixed units); also the cycle's storage for its segments.
 * Its pairs and updates are the localizer's (lloc_localizer_fx_t.work.rec): they are valid until
 * the next lloc_loc_fx_step of the same localizer; a copy of the diag that must outlive it copies
 * pairs[0 .. n_pairs - 1] and upd[0 .. n_updates - 1] too. */
typedef struct {
    uint64_t t_us;
    lloc_status_t status;
    uint32_t flags;                                   /**< LLOC_LOC_F_* */
    lloc_fx_pose_t pose;                              /**< after the step (world) */
    uint32_t scan_frac_q32;                           /**< f of the split in Q0.32 (2^32 - 1: not split) */
    lloc_q40_24_t P[LLOC_NX][LLOC_NX];                /**< its covariance (world; mm, mrad) */
    uint16_t n_segments;
    uint16_t segments_dropped;
    uint16_t n_pairs;
    uint16_t n_updates;
    lloc_fx_segment_t seg[LLOC_LOC_MAX_SEGMENTS];     /**< robot frame */
    lloc_q40_24_t nis_mean_q24;
    lloc_fx_pose_t match_pose;                        /**< the pose the pairs were matched at (world) */
    const lloc_match_fx_pair_t *pairs;                /**< [n_pairs], in the localizer (above); never NULL */
    const lloc_loc_fx_update_t *upd;                  /**< [n_updates], in the localizer; never NULL */
    uint32_t integ_bad_ms;
    lloc_q2_30_t explained_share_q30;                 /**< of the last scan with walls (LLOC_INTEG_FX_SHARE_NONE) */
    uint8_t integ_state;                              /**< LLOC_INTEG_* after the cycle */
    uint8_t integ_reasons;                            /**< LLOC_INTEG_R_* */
    lloc_lines_stats_t lines;
    lloc_match_stats_t match;
    lloc_fx_stats_t fx;                               /**< saturations of this cycle (0 in normal operation) */
    lloc_loc_counters_t counters;                     /**< cumulative */
} lloc_loc_fx_diag_t;

/** The fixed localizer (caller-owned). */
typedef struct {
    lloc_loc_fx_cfg_t cfg;                    /**< copy taken by lloc_loc_fx_init */
    lloc_odom_fx_t odom;
    lloc_ekf_fx_t ekf;
    lloc_fx_map_t map;
    union {
        lloc_lines_fx_work_t lines;           /**< the extractor's scratch, during the extraction */
        lloc_loc_fx_records_t rec;            /**< after it: the cycle's pairs and updates (the diag's) */
    } work;
    lloc_odom_fx_delta_t prev_delta;          /**< odometry of (t_prev2, t_prev] */
    int32_t hist_dtheta_bam[LLOC_CFG_LOC_HEADING_HISTORY]; /**< odometry heading changes, BAM32 (clk's ring) */
    lloc_loc_clock_t clk;                     /**< times, and the history's ring (localizer.h) */
    uint8_t pose_pending;
    lloc_fx_pose_t pending_pose;
    lloc_q40_24_t pending_var_xy_mm2;
    lloc_q40_24_t pending_var_theta_mrad2;
    lloc_integ_fx_t integ;                    /**< the integrity monitor */
    lloc_loc_counters_t cnt;
    uint32_t fx_overflow_total;               /**< saturations since init, all modules */
} lloc_localizer_fx_t;

/** One cycle's inputs (lloc_loc_input_t in fixed units). */
typedef struct {
    uint64_t t_us;
    uint32_t left_raw;
    uint32_t right_raw;
    const lloc_fx_scan_t *scan;     /**< newest scan of this cycle, or NULL */
    uint8_t heading_valid;
    uint64_t heading_t_us;
    lloc_bam32_t heading_bam32;     /**< world frame, CCW */
    lloc_q40_24_t heading_var_mrad2;/**< > 0; 0: the configured ekf heading variance */
} lloc_loc_fx_input_t;

/** Validate *cfg and start at pose0 with an empty map. LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_RANGE. */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_init(lloc_localizer_fx_t *loc, const lloc_loc_fx_cfg_t *cfg,
                                               const lloc_fx_pose_t *pose0);

/** Use map (copied; lines checked by lloc_map_fx_line_valid). LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_RANGE
 * (a line the map would not keep). The consider states of the old map are reset. */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_set_map(lloc_localizer_fx_t *loc, const lloc_fx_map_t *map);

/** The pose from the host, taken at the start of the next step (variances in Q40.24 mm^2, mrad^2 > 0). */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_set_pose(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *pose,
                                                   lloc_q40_24_t var_xy_mm2, lloc_q40_24_t var_theta_mrad2);

/** One cycle. @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_STATE (t_us did not grow: refused, counted). */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_step(lloc_localizer_fx_t *loc, const lloc_loc_fx_input_t *in,
                                               lloc_loc_fx_diag_t *diag);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LOCALIZER_FX_H */
