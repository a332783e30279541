/**
 * @file integrity.h
 * @brief Is the estimate still right? The integrity monitor reads the evidence every cycle leaves
 *        (which scan segments the map explains, the updates' NIS, the camera's innovations, the
 *        size of P) and says TRACKING, DEGRADED or LOST, with the reasons. docs/integrity.md.
 *
 * Evidence, per scan: each segment of at least min_wall_length_m (people and chair legs are shorter)
 * agrees with the map, contradicts it, or is no evidence. Fused (a pair of it accepted by the EKF):
 * agrees. Otherwise the ray from the LRF through the segment's middle, at the pose the scan was
 * matched at, is followed through the map; the first map wall it meets decides:
 *   - at the segment (within through_margin_m) and within agree_angle_rad of its direction: agrees
 *     (a wall the matcher could not pair one to one, e.g. a row of plates seen as one line);
 *   - at it at another angle, or nearer (the LRF saw through a wall of the map): contradicts;
 *   - farther: the segment stands in the map's free space. With a given map (a floor plan, which
 *     holds the walls) and free_space 1 it contradicts; with a first-scan map (which holds only
 *     what the first scan saw) it is no evidence;
 *   - none (outside the map): no evidence. What the map does not hold cannot disagree with it.
 * Walls are in view when at least min_wall_segments segments agree or contradict.
 *   - explained share = agreeing length / (agreeing + contradicting length). A scan below
 *     min_explained_share is bad, one at or above good_share good, one between neither. A run of
 *     bad scans, timed on the scans' clock, makes DEGRADED after degraded_after_ms and LOST after
 *     lost_after_ms (the run's length from its first bad scan to its last scan; a good scan ends
 *     it, one in between does not). A scan that leaves one direction unexplained (its share across
 *     that direction, lloc_integ_dir_share, below good_share) is at best in between.
 *   - windowed NIS: the mean NIS of the last LLOC_CFG_INTEG_WINDOW line updates (accepted or not,
 *     each capped at nis_cap) above nis_mean_max: DEGRADED (consistently large innovations that the
 *     gate still lets through: a slow drift, a map a little wrong).
 * Without walls in view (open space, the LRF blocked) a scan is no evidence either way: the run
 * pauses (that time is not counted), the state holds.
 *   - camera: heading_reject_count consecutive rejected headings: DEGRADED; with bad scans, LOST
 *     after lost_after_ms / 2 (two independent sensors disagree with the estimate).
 *   - P: sqrt of the largest eigenvalue of P's position block above max_sigma_xy_m, or sigma_theta
 *     above max_sigma_theta_rad: DEGRADED (the estimate is honest but no longer useful).
 *   - blind: no scan with walls in view for blind_after_ms of the cycles' clock (the LRF silent or
 *     blocked, open space, the odometry-only mode): DEGRADED. The pose rests on the wheels (and the
 *     camera's heading) alone, and what the wheels cannot see (a kidnap, a slip) no sensor could
 *     tell: the estimate is unconfirmed, not wrong (make soak seeds 8 and 9: a kidnap while the LRF
 *     was silent, 0.7 m off in TRACKING). Like a run of bad scans, it waits for good scans.
 * DEGRADED returns to TRACKING after good_after_scans good scans in a row (and no other reason);
 * while a run of bad or in-between scans is open, no reason ends before them (UNEXPLAINED stays).
 * LOST is left only by a new pose: a global localization that was accepted (then DEGRADED until
 * good scans confirm it) or a pose set from the host.
 *
 * Memory: static, in lloc_integ_t. Time: the cycle's t_us (the plant's clock), never the wall clock.
 */
#ifndef LINELOC_INTEGRITY_H
#define LINELOC_INTEGRITY_H

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Line updates in the NIS window. */
#ifndef LLOC_CFG_INTEG_WINDOW
#define LLOC_CFG_INTEG_WINDOW 24u
#endif

/** lloc_integ_t.state */
#define LLOC_INTEG_TRACKING 0u  /**< the estimate agrees with what the sensors see */
#define LLOC_INTEG_DEGRADED 1u  /**< some evidence against it (or not yet confirmed): use with care */
#define LLOC_INTEG_LOST     2u  /**< the estimate is wrong or unknown: do not use; a search runs */

/** lloc_integ_t.reasons: why the state is not TRACKING (bits; several may hold). */
#define LLOC_INTEG_R_UNEXPLAINED (1u << 0)  /**< scans whose segments the map does not explain */
#define LLOC_INTEG_R_NIS         (1u << 1)  /**< windowed NIS above nis_mean_max */
#define LLOC_INTEG_R_HEADING     (1u << 2)  /**< the camera heading rejected heading_reject_count times in a row */
#define LLOC_INTEG_R_COV         (1u << 3)  /**< P above max_sigma_xy_m / max_sigma_theta_rad */
#define LLOC_INTEG_R_COMMAND     (1u << 4)  /**< a relocalization was asked for */
#define LLOC_INTEG_R_START       (1u << 5)  /**< the start pose is unknown (loc.start_unknown) */
#define LLOC_INTEG_R_RECOVERED   (1u << 6)  /**< a new pose (search or host) not yet confirmed by good scans */
#define LLOC_INTEG_R_BLIND       (1u << 7)  /**< no scan with walls in view for blind_after_ms */

/** Settings (parameters 0x08xx, "integ.<field>"). */
typedef struct {
    uint32_t lost_after_ms;         /**< bad scans in a row for this long: LOST, [100, 60000]; default 1000 */
    uint32_t degraded_after_ms;     /**< ... for this long: DEGRADED, [0, lost_after_ms]; default 300 */
    uint16_t good_after_scans;      /**< good scans in a row back to TRACKING, [1, 100]; default 3 */
    uint16_t min_wall_segments;     /**< walls in view: at least this many segments ..., [1, 16]; default 2 */
    lloc_real_t min_wall_length_m;  /**< ... at least this long, [0.1, 10]; default 0.5 */
    lloc_real_t min_explained_share;/**< a scan with a smaller explained share is bad, [0, 1]; default 0.3 */
    lloc_real_t good_share;         /**< ... one with at least this share is good (ends a run of bad ones),
                                         [min_explained_share, 1]; default 0.6 */
    uint8_t free_space;             /**< 0/1: with a given map, a wall segment in the map's free space (in
                                         front of the map's wall) contradicts it; default 1 */
    lloc_real_t through_margin_m;   /**< a map wall this near a segment is at it, [0.01, 5]; default 0.2 */
    lloc_real_t agree_angle_rad;    /**< ... and agrees with it within this angle, (0, 1]; default 0.17 (10 deg) */
    lloc_real_t nis_mean_max;       /**< windowed mean line NIS above this: DEGRADED, [1, 1000]; default 8 (E = 2) */
    lloc_real_t nis_cap;            /**< one update's NIS counts at most this, [1, 1e6]; default 50 */
    uint16_t heading_reject_count;  /**< camera headings rejected in a row: evidence, [1, 1000]; default 5 */
    lloc_real_t max_sigma_xy_m;     /**< P's position sigma above this: DEGRADED, (0, 1000]; default 0.5 */
    lloc_real_t max_sigma_theta_rad;/**< P's heading sigma above this: DEGRADED, (0, 3.2]; default 0.35 */
    lloc_real_t lost_sigma_xy_m;    /**< the covariance reported while LOST: sigma x, y, (0, 1000]; default 10 */
    uint32_t blind_after_ms;        /**< no scan with walls in view for this long: DEGRADED, [0, 600000],
                                         0: never; default 1000 (as long as bad scans take to LOST) */
} lloc_integ_cfg_t;

/** What one scan showed, for lloc_integ_scan. */
typedef struct {
    lloc_real_t wall_length_m;      /**< length of the agreeing and the contradicting segments */
    lloc_real_t fused_length_m;     /**< of the agreeing ones */
    uint16_t n_wall_segments;       /**< how many segments that is */
    /** sum of length * n n^T over the agreeing and contradicting segments (n: the unit normal, in any
     *  one frame; xx, xy, yy), m: how much wall faces each direction. All zero: no directional
     *  evidence (only the share of the lengths counts) */
    lloc_real_t wall_nn[3];
    lloc_real_t fused_nn[3];        /**< ... over the agreeing ones */
} lloc_integ_scan_t;

/** A direction is evidence of its own when at least this share of the scan's wall length faces it
 *  (sum len (n.u)^2, and at least min_wall_length_m): lloc_integ_dir_share. */
#define LLOC_INTEG_DIR_MIN_SHARE LLOC_R(0.2)

/**
 * The smallest explained share over the directions u of the plane with enough wall facing them:
 * sum_fused len (n.u)^2 / sum_all len (n.u)^2, sampled every 22.5 degrees. A pose off along a wall
 * leaves the walls parallel to the offset explained and those across it contradicted: its share of
 * the lengths can look good, its share across the offset is 0. -1 when no direction has enough wall.
 */
lloc_real_t lloc_integ_dir_share(const lloc_integ_scan_t *ev, lloc_real_t min_wall_length_m);

/**
 * Where the ray from o through m (the middle of a segment, both world frame) first meets one of the
 * n map segments map_seg[ids[k]] (ids NULL: map_seg[0 .. n-1]): the distance from o, as a multiple of |m - o| (1 = at the segment), or a
 * negative value when no map segment is met within max_factor; *idx = the segment met. Non-finite
 * segments are skipped.
 */
lloc_real_t lloc_integ_ray_hit(const lloc_point_t *o, const lloc_point_t *m, const lloc_segment_t *map_seg,
                               const uint16_t *ids, size_t n, lloc_real_t max_factor, size_t *idx);

/** lloc_integ_t.bad_run */
#define LLOC_INTEG_RUN_NONE    0u  /**< the last scan with walls was good */
#define LLOC_INTEG_RUN_BAD     1u  /**< a run with a bad scan in it (< min_explained_share) */
#define LLOC_INTEG_RUN_PARTIAL 2u  /**< only scans between the two shares so far: lost_after_ms of
                                        them make it DEGRADED (never LOST by themselves) */

/** The monitor (caller-owned). Read state / reasons; the rest is its memory and the evidence. */
typedef struct {
    uint8_t state;                  /**< LLOC_INTEG_* */
    uint8_t reasons;                /**< LLOC_INTEG_R_* bits */
    uint16_t good_scans;            /**< good scans in a row */
    uint16_t heading_rejects;       /**< camera headings rejected in a row */
    uint8_t bad_run;                /**< LLOC_INTEG_RUN_*: a run of bad (or only partly explained) scans */
    uint64_t last_bad_us;           /**< time of its last scan (or of a scan without walls during it) */
    uint32_t bad_ms;                /**< how long the run has lasted, pauses without walls not counted, ms */
    uint64_t walls_us;              /**< time of the last scan with walls in view (or of the first cycle
                                         since init or a new pose): the blind clock */
    uint8_t walls_known;            /**< walls_us is set */
    lloc_real_t explained_share;    /**< of the last scan with walls in view (-1: none yet) */
    lloc_real_t nis_win[LLOC_CFG_INTEG_WINDOW]; /**< the last line NIS values (capped), a ring */
    uint16_t nis_n;                 /**< entries in use */
    uint16_t nis_head;              /**< next slot to write */
    lloc_real_t nis_mean;           /**< their mean (0: none) */
    lloc_real_t nis_sum;            /**< their sum, kept running (summed afresh once per lap of the ring) */
    lloc_real_t sigma_xy_m;         /**< of the last P seen */
    lloc_real_t sigma_theta_rad;
    uint32_t lost_count;            /**< times LOST was entered (since init) */
    uint32_t degraded_count;        /**< times DEGRADED was entered from TRACKING */
} lloc_integ_t;

void lloc_integ_cfg_default(lloc_integ_cfg_t *cfg);

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field = "integ.<field>". */
LLOC_MUST_CHECK lloc_status_t lloc_integ_cfg_validate(const lloc_integ_cfg_t *cfg, const char **bad_field);

/** TRACKING, no evidence. */
void lloc_integ_init(lloc_integ_t *m);

/** One line update's NIS (accepted or rejected by the EKF; non-finite counts as nis_cap). */
void lloc_integ_line_nis(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, lloc_real_t nis);

/** One camera heading: accepted (1) or rejected by the EKF (0). */
void lloc_integ_heading(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, uint8_t accepted);

/** One scan's evidence at time t_us (after its updates were fused). */
void lloc_integ_scan(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, uint64_t t_us, const lloc_integ_scan_t *ev);

/** End of the cycle at t_us: the covariance and blind checks and the state decision. P is 3x3
 *  row-major (the EKF's). */
void lloc_integ_cycle(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, const lloc_real_t *P, uint64_t t_us);

/** Force LOST with this reason (LLOC_INTEG_R_COMMAND, LLOC_INTEG_R_START). */
void lloc_integ_force_lost(lloc_integ_t *m, uint8_t reason);

/** A new pose was set (found by the search or given by the host): the evidence is forgotten and
 * the state is DEGRADED (reason RECOVERED) until good scans confirm it. */
void lloc_integ_new_pose(lloc_integ_t *m);

/** "TRACKING", "DEGRADED", "LOST" or "?" */
const char *lloc_integ_state_str(uint8_t state);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_INTEGRITY_H */
