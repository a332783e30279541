/**
 * @file localizer.h
 * @brief One localizer cycle (paper Fig. 1): predict from the wheel encoders, extract lines from
 *        the laser scan, match them against the map, correct the pose; then the camera heading.
 *        With a diagnostics record of everything the cycle did (docs/localizer.md).
 *
 * Modes (the paper's three Fig. 9 configurations): odometry only; EKF + LRF lines;
 * EKF + LRF lines + camera heading.
 *
 * Time: the cycle time t_us is when the encoder counters were sampled; it must grow strictly.
 * A scan carries its own time. With latency compensation the cycle's odometry is split at the
 * scan's time, (t_prev, t_scan] then the lines, then (t_scan, t_now]; without it (the paper's
 * variant) the lines are fused after the whole prediction, as if the scan were taken at t_now.
 * A camera heading carries its sample time too: with latency compensation it is carried to the
 * cycle time by the odometry's heading change since then (the last LLOC_CFG_LOC_HEADING_HISTORY
 * cycles are kept); without it, it is fused as if taken at t_now (the paper's variant).
 * lloc_scan_t.t_us is 32 bit: the localizer reads it as the 64-bit time within +-2^31 us
 * (35 min) of the cycle time.
 *
 * Ownership: the caller owns lloc_localizer_t (about 10 kB in float at 362 beams, 17 kB at the
 * default 722, see docs/localizer.md, "Memory"; no malloc, no globals) and the lloc_loc_diag_t
 * (5 kB) and may place them in static storage. Not re-entrant on one instance.
 *
 * Header layout: config.h embeds lloc_loc_cfg_t, so this header has two parts. The first defines
 * the configuration only (config.h includes it with LLOC_LOC_CFG_ONLY defined); the second, the
 * localizer itself, needs the complete lloc_config_t.
 */
#ifndef LINELOC_LOCALIZER_CFG_H
#define LINELOC_LOCALIZER_CFG_H

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** lloc_loc_cfg_t.mode */
#define LLOC_LOC_MODE_ODOM       0u  /**< odometry only: predict, nothing fused */
#define LLOC_LOC_MODE_LRF        1u  /**< EKF with the LRF lines */
#define LLOC_LOC_MODE_LRF_CAMERA 2u  /**< EKF with the LRF lines and the camera heading */

/** lloc_loc_cfg_t.map_source */
#define LLOC_LOC_MAP_FIRST_SCAN 0u  /**< the paper's: the map is built from the first scan */
#define LLOC_LOC_MAP_GIVEN      1u  /**< set with lloc_loc_set_map (a floor plan, a saved map) */

/** Largest |lrf_x_m|, |lrf_y_m| and |lrf_yaw_rad| the configuration accepts. */
#define LLOC_LOC_MAX_MOUNT_M   LLOC_R(5.0)
#define LLOC_LOC_MAX_YAW_RAD   LLOC_R(3.14159265)
/** Range of the two input ages, microseconds. */
#define LLOC_LOC_MIN_AGE_US 1000u
#define LLOC_LOC_MAX_AGE_US 10000000u

/** Localizer settings (parameters 0x06xx, "loc.<field>"). */
typedef struct {
    uint8_t mode;               /**< LLOC_LOC_MODE_*, default LRF_CAMERA */
    uint8_t map_source;         /**< LLOC_LOC_MAP_*, default FIRST_SCAN */
    uint8_t latency_comp;       /**< 0/1: split the prediction at the scan time; default 1 */
    uint32_t max_scan_age_us;   /**< older scans are rejected (stale), [1e3, 1e7]; default 200000 */
    uint32_t max_heading_age_us;/**< older headings are rejected (stale), [1e3, 1e7]; default 300000 */
    lloc_real_t lrf_x_m;        /**< LRF origin in the robot frame, [-5, 5]; default 0 */
    lloc_real_t lrf_y_m;        /**< [-5, 5]; default 0 */
    lloc_real_t lrf_yaw_rad;    /**< LRF x axis vs robot x axis, CCW, [-pi, pi]; default 0 */
    uint8_t start_unknown;      /**< 0/1: the start pose is unknown: start LOST and search the (given)
                                     map first; needs map_source GIVEN; default 0 */
    uint8_t reloc_auto;         /**< 0/1: search the map whenever the integrity monitor says LOST;
                                     0 = only when asked (lloc_loc_relocalize); default 1 */
} lloc_loc_cfg_t;

/** Defaults as documented in lloc_loc_cfg_t. */
void lloc_loc_cfg_default(lloc_loc_cfg_t *cfg);

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field = "loc.<field>". */
LLOC_MUST_CHECK lloc_status_t lloc_loc_cfg_validate(const lloc_loc_cfg_t *cfg, const char **bad_field);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LOCALIZER_CFG_H */

#ifndef LLOC_LOC_CFG_ONLY
#ifndef LINELOC_LOCALIZER_H
#define LINELOC_LOCALIZER_H

#include "lineloc/config.h"
#include "lineloc/ekf.h"
#include "lineloc/integrity.h"
#include "lineloc/lines.h"
#include "lineloc/map.h"
#include "lineloc/match.h"
#include "lineloc/odom.h"
#include "lineloc/reloc.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Capacities of one cycle (more segments are counted in lloc_loc_diag_t.segments_dropped).
 * Compile-time: a small target may lower them (LLOC_CFG_LOC_MAX_SEGMENTS / _PAIRS). */
#ifndef LLOC_CFG_LOC_MAX_SEGMENTS
#define LLOC_CFG_LOC_MAX_SEGMENTS 32u
#endif
#ifndef LLOC_CFG_LOC_MAX_PAIRS
#define LLOC_CFG_LOC_MAX_PAIRS 32u
#endif
#define LLOC_LOC_MAX_SEGMENTS LLOC_CFG_LOC_MAX_SEGMENTS
#define LLOC_LOC_MAX_PAIRS    LLOC_CFG_LOC_MAX_PAIRS
#define LLOC_LOC_MAX_UPDATES  (LLOC_LOC_MAX_PAIRS + 1u)  /**< every pair + the heading */

/** map_idx / local_idx of the heading's update record. */
#define LLOC_LOC_IDX_NONE 0xFFFFu

/** lloc_loc_diag_t.flags: what happened in this cycle. */
#define LLOC_LOC_F_PRIMED          (1u << 0)  /**< this step primed the odometry (first step) */
#define LLOC_LOC_F_SCAN_USED       (1u << 1)  /**< a scan's lines were matched and fused */
#define LLOC_LOC_F_SCAN_STALE      (1u << 2)  /**< the scan was older than max_scan_age_us: rejected */
#define LLOC_LOC_F_SCAN_LATE       (1u << 3)  /**< the scan was taken before t_prev: fused at the start state,
                                                   its lines carried forward by the previous cycle's odometry */
#define LLOC_LOC_F_MAP_BUILT_NOW   (1u << 4)  /**< the map was built from this scan (no line update) */
#define LLOC_LOC_F_HEADING_USED    (1u << 5)  /**< the heading was fused */
#define LLOC_LOC_F_HEADING_STALE   (1u << 6)  /**< the heading was older than max_heading_age_us, or than the
                                                   odometry history that carries it to now: rejected */
#define LLOC_LOC_F_ODOM_REJECTED   (1u << 7)  /**< encoder jump: zero motion predicted */
#define LLOC_LOC_F_SCAN_BAD        (1u << 8)  /**< scan refused: beams 0 / > max, non-finite or zero angles */
#define LLOC_LOC_F_SCAN_REPEATED   (1u << 9)  /**< the scan was not newer than the last one fused: ignored */
#define LLOC_LOC_F_HEADING_BAD     (1u << 10) /**< heading or variance NaN/Inf: refused */
#define LLOC_LOC_F_HEADING_REJECTED (1u << 11)/**< the EKF refused the heading (gate, variance) */
#define LLOC_LOC_F_HEADING_REPEATED (1u << 12)/**< the heading was not newer than the last one: ignored */
#define LLOC_LOC_F_NO_MAP          (1u << 13) /**< a scan came, but the map is empty (GIVEN, none set) */
#define LLOC_LOC_F_SPLIT           (1u << 14) /**< the prediction was split at the scan time */
#define LLOC_LOC_F_TIME_BACKWARDS  (1u << 15) /**< t_us did not grow: the step was refused */
#define LLOC_LOC_F_MAP_FULL        (1u << 16) /**< building the map ran out of capacity */
#define LLOC_LOC_F_LOST            (1u << 17) /**< the integrity monitor says LOST: no line was fused, the
                                                   pose is not to be used, P is the lost covariance */
#define LLOC_LOC_F_RELOC_FOUND     (1u << 18) /**< the global localization was accepted this cycle: the
                                                   EKF restarted at its pose */
#define LLOC_LOC_F_POSE_SET        (1u << 19) /**< a pose from the host (lloc_loc_set_pose) took effect */
#define LLOC_LOC_F_ODOM_LOST       (1u << 20) /**< the odometry re-anchored after repeated jumps: the wheels'
                                                   travel since the last accepted reading is lost, and P
                                                   grew by what they could have travelled in that time
                                                   (odom.max_wheel_speed_m_s; lloc_ekf_unseen_motion) */

/** Cycles of odometry kept to carry a camera heading from its sample time to the cycle time
 * (docs/localizer.md, "Camera heading at its sample time"); a heading older than what they cover
 * is stale. 16 cycles = 1.6 s at the paper's 100 ms. */
#ifndef LLOC_CFG_LOC_HEADING_HISTORY
#define LLOC_CFG_LOC_HEADING_HISTORY 16u
#endif

/** The cycle's clock, the same in both builds (lloc_localizer_t.clk, lloc_localizer_fx_t.clk;
 * worked by localizer_priv.h): the steps' times, the last scan's and heading's, and the times of
 * the odometry history, a ring whose heading changes each build keeps in its own units (hist_dtheta_*
 * [k] is the change over (hist_t_us[k - 1], hist_t_us[k]]). A history time is the cycle time's low
 * 32 bits (differences modulo 2^32: the history spans seconds). */
typedef struct {
    uint64_t t_prev_us;                        /**< time of the last accepted step */
    uint64_t t_prev2_us;                       /**< time of the step before it */
    uint64_t last_scan_t_us;                   /**< time of the last scan fused */
    uint64_t last_heading_t_us;                /**< time of the last heading tried */
    uint32_t hist_t_us[LLOC_CFG_LOC_HEADING_HISTORY]; /**< the history's cycle times, a ring */
    uint16_t hist_n;                           /**< entries in use */
    uint16_t hist_head;                        /**< index of the newest entry */
    bool primed;                               /**< a step was accepted */
    bool have_scan;                            /**< last_scan_t_us holds one */
    bool have_heading;                         /**< last_heading_t_us holds one */
} lloc_loc_clock_t;

/** Counters since lloc_loc_init; they only grow. */
typedef struct {
    uint32_t cycles;            /**< accepted steps */
    uint32_t time_backwards;    /**< steps refused for a t_us that did not grow */
    uint32_t odom_rejected;     /**< encoder jumps (zero motion predicted) */
    uint32_t predict_failed;    /**< predictions the EKF refused (non-finite) */
    uint32_t scans_used;        /**< scans matched and fused (or that built the map) */
    uint32_t scans_stale;
    uint32_t scans_late;
    uint32_t scans_bad;         /**< malformed scans, or the extractor refused them */
    uint32_t scans_repeated;
    uint32_t scans_no_map;
    uint32_t lines_fused;       /**< line updates accepted by the EKF */
    uint32_t lines_rejected;    /**< line updates refused by the EKF (gate, not PD, ...) */
    uint32_t headings_used;
    uint32_t headings_stale;
    uint32_t heading_nonfinite;
    uint32_t headings_rejected; /**< refused by the EKF (gate, variance <= 0) */
    uint32_t headings_repeated;
    uint32_t map_lines;         /**< lines in the map now (not cumulative) */
    uint32_t lost;              /**< times the integrity monitor entered LOST */
    uint32_t degraded;          /**< times it went from TRACKING to DEGRADED */
    uint32_t reloc_found;       /**< global localizations accepted */
    uint32_t reloc_refused;     /**< searches the map could not serve (too few non-parallel lines) */
    uint32_t poses_set;         /**< poses set from the host */
    uint32_t view_clipped;      /**< indexed map: lines in view left out for nearer ones (map.h) */
    uint32_t scans_off_grid;    /**< indexed map: scans at a pose off the index's grid (no line) */
} lloc_loc_counters_t;

/** The integrity state and the search, for telemetry (one cycle's view). */
typedef struct {
    uint8_t state;              /**< LLOC_INTEG_* */
    uint8_t reasons;            /**< LLOC_INTEG_R_* */
    uint8_t reloc_status;       /**< LLOC_RELOC_* (IDLE when not searching) */
    uint8_t reloc_reason;       /**< LLOC_RELOC_WHY_* when REFUSED */
    uint8_t n_hyp;              /**< hypotheses alive */
    uint32_t bad_ms;            /**< the run of bad scans so far, ms */
    lloc_real_t explained_share;/**< of the last scan with walls in view (-1: none yet) */
    lloc_real_t nis_mean;       /**< windowed mean line NIS (0: none) */
    lloc_real_t best_score;     /**< the search's best hypothesis (mean score), 0 if none */
    lloc_real_t second_score;   /**< its runner-up */
    lloc_pose_t best_pose;      /**< the best hypothesis's pose (valid when n_hyp > 0) */
    uint32_t reloc_ops;         /**< work units the search spent this cycle */
} lloc_loc_integ_t;

/** One EKF update of the cycle. */
typedef struct {
    lloc_ekf_rec_t rec;
    uint16_t local_idx;  /**< index into lloc_loc_diag_t.seg (LLOC_LOC_IDX_NONE: heading) */
    uint16_t map_idx;    /**< index into the map (LLOC_LOC_IDX_NONE: heading) */
} lloc_loc_update_t;

/** What one step did; filled by every lloc_loc_step (also on an error return). It is also the
 * cycle's working storage for the segments and pairs: entries past n_segments / n_pairs are
 * meaningless. */
typedef struct {
    uint64_t t_us;                                  /**< the cycle time */
    lloc_status_t status;                           /**< what lloc_loc_step returned */
    uint32_t flags;                                 /**< LLOC_LOC_F_* */
    lloc_pose_t pose;                               /**< estimate after the step (world) */
    lloc_real_t P[LLOC_NX][LLOC_NX];                /**< its covariance */
    lloc_real_t scan_frac;                          /**< f of the latency split (1: not split) */
    uint16_t n_segments;                            /**< segments, robot frame */
    uint16_t segments_dropped;                      /**< over LLOC_LOC_MAX_SEGMENTS or invalid after the mount */
    uint16_t n_pairs;
    uint16_t n_updates;
    lloc_segment_t seg[LLOC_LOC_MAX_SEGMENTS];      /**< robot frame */
    lloc_match_pair_t pairs[LLOC_LOC_MAX_PAIRS];
    lloc_loc_update_t upd[LLOC_LOC_MAX_UPDATES];    /**< in the order applied */
    lloc_lines_stats_t lines;                       /**< this cycle's extraction (zero if none) */
    lloc_match_stats_t match;                       /**< this cycle's matching (zero if none) */
    lloc_loc_integ_t integ;                         /**< integrity state and the search */
    lloc_loc_counters_t counters;                   /**< cumulative */
} lloc_loc_diag_t;

/** The localizer (caller-owned; everything inside, no pointers out except to itself and to the
 * lines of an attached map, lloc_map_attach, which must outlive it). A cycle's
 * segments and pairs are not kept here: lloc_loc_step builds them in its lloc_loc_diag_t (the
 * extractor's output is carried into the robot frame in place there and matched from there). */
typedef struct {
    lloc_config_t cfg;                         /**< copy taken by lloc_loc_init */
    lloc_odom_t odom;
    lloc_ekf_t ekf;
    lloc_map_t map;
    lloc_map_view_t view;                      /**< the map lines the scan's cycle visits */
    lloc_lines_work_t work;
    lloc_odom_delta_t prev_delta;              /**< odometry of (t_prev2, t_prev]: carries late scans */
    lloc_real_t hist_dtheta_rad[LLOC_CFG_LOC_HEADING_HISTORY]; /**< odometry heading changes (clk's ring) */
    lloc_loc_clock_t clk;                      /**< times, and the history's ring */
    lloc_integ_t integ;                        /**< the integrity monitor */
#if LLOC_CFG_RELOC
    lloc_reloc_t reloc;                        /**< the global localization (runs while LOST) */
    lloc_pose_t reloc_motion;                  /**< odometry since the search's last step (its robot frame) */
#endif
    uint8_t searched;                          /**< the search had its step in this cycle */
    uint8_t pose_pending;                      /**< a host pose waits for the next step */
    lloc_pose_t pending_pose;
    lloc_real_t pending_sigma_xy_m;
    lloc_real_t pending_sigma_theta_rad;
    lloc_loc_counters_t cnt;
} lloc_localizer_t;

/** One cycle's inputs. */
typedef struct {
    uint64_t t_us;                 /**< cycle time = when the encoder counters were sampled */
    uint32_t left_raw;             /**< encoder counters */
    uint32_t right_raw;
    const lloc_scan_t *scan;       /**< newest scan that arrived this cycle, or NULL; scan->t_us = its time */
    uint8_t heading_valid;         /**< 1: heading_* hold a camera heading */
    uint64_t heading_t_us;         /**< when the heading was measured */
    lloc_real_t heading_rad;       /**< world frame, CCW */
    lloc_real_t heading_var_rad2;  /**< > 0; 0 means the configured ekf.heading_var_rad2 */
} lloc_loc_input_t;

/**
 * Validate *cfg and start at pose0 (P from ekf.init_sigma_*) with an empty map.
 * @return LLOC_OK; LLOC_ERR_ARG (NULL); LLOC_ERR_RANGE (config; *loc untouched);
 *         LLOC_ERR_NONFINITE (pose0; *loc untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_init(lloc_localizer_t *loc, const lloc_config_t *cfg,
                                            const lloc_pose_t *pose0);

/**
 * Replace the map by a copy of *map (GIVEN mode; in FIRST_SCAN mode a non-empty map means no map
 * is built). @return LLOC_OK; LLOC_ERR_ARG (NULL, n above capacity); LLOC_ERR_NONFINITE (a line
 * with NaN/Inf); on error the old map stays.
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_set_map(lloc_localizer_t *loc, const lloc_map_t *map);

/**
 * Set the pose from outside (the host, an operator): x, y, theta with sigma_xy_m, sigma_theta_rad.
 * Takes effect at the next lloc_loc_step (flag POSE_SET): the EKF restarts there, a search stops,
 * the integrity monitor waits for good scans to confirm it (DEGRADED, RECOVERED).
 * @return LLOC_OK; LLOC_ERR_ARG (NULL); LLOC_ERR_NONFINITE; LLOC_ERR_RANGE (sigma <= 0, sigma_xy
 *         above 1000 m or sigma_theta above pi, |x|, |y| above LLOC_APP_MAX_POSE0_M).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_set_pose(lloc_localizer_t *loc, const lloc_pose_t *pose,
                                                lloc_real_t sigma_xy_m, lloc_real_t sigma_theta_rad);

/**
 * Ask for a global localization now: the state becomes LOST (reason COMMAND) and the search starts
 * at the next step. @return LLOC_OK; LLOC_ERR_ARG; LLOC_ERR_STATE when this build has no search
 * (LLOC_CFG_RELOC 0) or the map is empty; LLOC_ERR_DEGENERATE when the map cannot fix a pose
 * (fewer than two non-parallel lines; the state stays as it was).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_relocalize(lloc_localizer_t *loc);

/** The current map (read only). */
const lloc_map_t *lloc_loc_map(const lloc_localizer_t *loc);

/**
 * One cycle. The first step only primes the odometry (and may build the map or fuse a heading).
 * @return LLOC_OK (bad or stale inputs are flagged and counted, not errors);
 *         LLOC_ERR_ARG (a NULL pointer; nothing touched);
 *         LLOC_ERR_STATE (t_us not later than the last step: counted, state unchanged, diag filled).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_step(lloc_localizer_t *loc, const lloc_loc_input_t *in,
                                            lloc_loc_diag_t *diag);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LOCALIZER_H */
#endif /* LLOC_LOC_CFG_ONLY */
