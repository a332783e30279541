/**
 * @file reloc.h
 * @brief Global localization against the line map: where is the robot when the pose estimate is
 *        lost (a kidnap) or was never known (power-on at an unknown pose)? docs/reloc.md.
 *
 * Method (Arras, Castellanos & Siegwart, ICRA 2002; Grimson & Lozano-Pérez 1987: an
 * interpretation-tree search with geometric constraints; ../shared/reference/global_localization.md):
 *   1. Hypotheses: a pair of non-parallel scan segments (a, b) is matched to a pair of map lines
 *      (i, j) whose angle difference equals the segments' (within angle_tol_rad) and that are at
 *      least as long as the segments seen of them (length_slack_m). The two line correspondences
 *      fix the pose: theta from the normals (alpha_i = psi_a + theta, up to the normal's sign),
 *      x, y from the two line distances (a 2x2 solve). With a camera heading (world, variance)
 *      every theta farther than heading_gate_sigmas from it is pruned, which collapses the tree.
 *      Tree levels: (a, sign of a, map line i) -> (sign of b, map line j) -> the segments' extent
 *      on i and j at that pose -> the other kept segments (depth 3: a cheap pre-score) -> step 2.
 *   2. Score of a pose against the whole scan: the share of the scan's segment length that map
 *      lines explain at that pose (angle within match_psi_rad, the segment's midpoint within
 *      match_rho_m of the line, and only the part that overlaps the map segment's extent), and
 *      the share of sampled beams whose measured range passes through a map wall by more than
 *      through_margin_m (negative information: a beam that goes through a wall says the pose is
 *      wrong, however many lines it matches). score = match share - through share.
 *   3. Verification: the best hypotheses (at most LLOC_CFG_RELOC_MAX_HYP, near-duplicates merged)
 *      are carried by the odometry, scored again on every new scan and nudged onto the lines they
 *      match (one Gauss-Newton step); those that stop explaining the scan die. One is accepted
 *      when the generation is complete, it has survived verify_cycles scans and its mean score
 *      beats every other survivor's by accept_margin (and by more than nothing); several equally
 *      good survivors are AMBIGUOUS (a symmetric room, a corridor): reported, never guessed, and
 *      the verification goes on while the robot moves. No survivor: the next scan starts a new
 *      generation.
 *
 * Work: every step does at most budget_ops units of work (one unit = one ray-wall or segment-line
 * test, or an equivalent share of other work; measured 25-55 Cortex-M4F instructions per unit,
 * docs/reloc.md "Work budget"); the generation resumes where it stopped on the next step, so a
 * 100 ms cycle is never missed. ops_last <= budget_ops always.
 * Memory: static, in lloc_reloc_t (no malloc); 1.1 kB of stack at most for a step (M4F, -O2).
 *
 * Frames: world (map), robot (segments), sensor (the scan's beams; the sensor's pose in the robot
 * frame is given). Angles CCW, REP 103.
 */
#ifndef LINELOC_RELOC_H
#define LINELOC_RELOC_H

#include "lineloc/map.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** 0: the build has no global localization (a small target: the integrity monitor still says LOST,
 * a pose must come from the host). reloc.c still compiles; the localizer does not call it. */
#ifndef LLOC_CFG_RELOC
#define LLOC_CFG_RELOC 1
#endif

/** Hypotheses kept and verified at once. [2, 32] */
#ifndef LLOC_CFG_RELOC_MAX_HYP
#define LLOC_CFG_RELOC_MAX_HYP 16u
#endif
/** Scan segments one generation uses (the longest ones). [2, 32] */
#ifndef LLOC_CFG_RELOC_MAX_LOCAL
#define LLOC_CFG_RELOC_MAX_LOCAL 12u
#endif
/** Scan segments a step scores (more are counted in lloc_reloc_t.rejected_input and ignored). */
#ifndef LLOC_CFG_RELOC_MAX_SCAN_SEG
#define LLOC_CFG_RELOC_MAX_SCAN_SEG 64u
#endif
/** Angle buckets of the map-line index (the tree's angle constraints look up only the buckets a
 * window touches instead of every map line). [8, 255] */
#ifndef LLOC_CFG_RELOC_BUCKETS
#define LLOC_CFG_RELOC_BUCKETS 64u
#endif
/** Two hypotheses closer than this (both) are one (the younger is merged into the older). */
#ifndef LLOC_CFG_RELOC_MERGE_XY_M
#define LLOC_CFG_RELOC_MERGE_XY_M 0.2
#endif
#ifndef LLOC_CFG_RELOC_MERGE_THETA_RAD
#define LLOC_CFG_RELOC_MERGE_THETA_RAD 0.0872664626 /* 5 deg */
#endif

/** Map lines, segments and poses farther than this from the origin are not used (float range). */
#define LLOC_RELOC_MAX_COORD_M LLOC_R(1.0e5)

/** Work units every step keeps for its bookkeeping: carrying the hypotheses and the generation's
 * frame (MAX_HYP + 1), checking the segments (MAX_SCAN_SEG), merging (one unit per pair of
 * survivors) and ranking (MAX_HYP). The phases that search and score use budget_ops minus this,
 * so ops_last <= budget_ops always (no slack). 217 units with the default capacities. */
#define LLOC_RELOC_OPS_RESERVE                                                                        \
    (2u * LLOC_CFG_RELOC_MAX_HYP + 1u + LLOC_CFG_RELOC_MAX_SCAN_SEG +                                \
     (LLOC_CFG_RELOC_MAX_HYP * (LLOC_CFG_RELOC_MAX_HYP - 1u)) / 2u)

/** Settings (parameters 0x09xx, "reloc.<field>"; ranges checked by lloc_reloc_cfg_validate). */
typedef struct {
    lloc_real_t min_pair_angle_rad;   /**< segment pairs at least this far from parallel, [0.05, 1.5]; default 0.35 (20 deg) */
    lloc_real_t angle_tol_rad;        /**< |angle difference of the segments - of the map lines|, (0, 0.3]; default 0.05 */
    lloc_real_t length_slack_m;       /**< a map line may be this much shorter than a segment seen of it, [0, 5]; default 0.3 */
    lloc_real_t min_seg_length_m;     /**< shorter segments build no hypothesis, [0.05, 10]; default 0.4 */
    lloc_real_t heading_gate_sigmas;  /**< camera prune, |theta - phi| <= k sigma_phi; 0 = off, [0, 10]; default 3 */
    lloc_real_t match_psi_rad;        /**< scoring: a segment explained by a map line within this angle, (0, 0.3]; default 0.05 */
    lloc_real_t match_rho_m;          /**< ... with its midpoint this close to the line, (0, 1]; default 0.10 */
    lloc_real_t through_margin_m;     /**< a beam this much beyond the map's wall went through it, (0, 5]; default 0.30 */
    uint32_t beam_stride;             /**< beams 0, k, 2k, ... (the usable ones) in the free-space check, [1, 64]; default 6 */
    uint32_t budget_ops;              /**< work units per step, [1000, 10^7]; default 25000 (docs/reloc.md "Work budget") */
    uint32_t verify_cycles;           /**< scans a hypothesis must survive before it may be accepted, [1, 100]; default 5 */
    lloc_real_t min_match_share;      /**< a survivor explains at least this share of the scan's segments, (0, 1]; default 0.6 */
    lloc_real_t max_through_share;    /**< ... and at most this share of its beams go through walls, [0, 1]; default 0.05 */
    lloc_real_t accept_margin;        /**< the best's mean score exceeds every other survivor's by this, [0, 1]; default 0.15 */
    lloc_real_t accept_min_score;     /**< ... and is at least this (a lone survivor explaining little is no pose), [0, 1]; default 0.85 */
    lloc_real_t init_sigma_xy_m;      /**< the accepted pose's covariance before its lines are fused, (0, 10]; default 0.15 */
    lloc_real_t init_sigma_theta_rad; /**< (0, 3.2]; default 0.05 */
} lloc_reloc_cfg_t;

/** lloc_reloc_t.status */
#define LLOC_RELOC_IDLE       0u  /**< not searching */
#define LLOC_RELOC_SEARCHING  1u  /**< generating hypotheses (resumes over several steps), or waiting
                                       for a scan to generate from (nothing survives) */
#define LLOC_RELOC_VERIFYING  2u  /**< generation done: carrying candidates over scans */
#define LLOC_RELOC_FOUND      3u  /**< one hypothesis accepted: lloc_reloc_result_t.pose/P */
#define LLOC_RELOC_AMBIGUOUS  4u  /**< verified survivors equally good (within accept_margin): not resolved (yet) */
#define LLOC_RELOC_REFUSED    5u  /**< the map cannot give a pose (reason in lloc_reloc_t.reason) */

/** lloc_reloc_t.reason when REFUSED */
#define LLOC_RELOC_WHY_NONE          0u
#define LLOC_RELOC_WHY_MAP_PARALLEL  1u  /**< fewer than two non-parallel map lines */
#define LLOC_RELOC_WHY_NO_MAP        2u  /**< the map is empty (or holds no usable line) */
#define LLOC_RELOC_WHY_NOT_BUILT     3u  /**< this build has no search (LLOC_CFG_RELOC 0): a pose must come from the host */

/** Map-line indices are uint16_t; this one is never a line. */
#define LLOC_RELOC_NONE 0xFFFFu

/** One hypothesis. */
typedef struct {
    lloc_pose_t pose;          /**< the robot's pose (world) */
    lloc_real_t score_sum;     /**< sum of its scores over the scans it survived */
    lloc_real_t last_score;    /**< match share - through share of the last scan */
    lloc_real_t match_share;   /**< of the last scan */
    lloc_real_t through_share; /**< of the last scan */
    uint32_t scan_seen;        /**< lloc_reloc_t.scans when it was last scored */
    uint16_t age;              /**< scans survived (saturates; the mean stays a running mean) */
    uint8_t alive;
} lloc_reloc_hyp_t;

/** A scan segment kept for the generation (robot frame): the part of lloc_segment_t it uses. */
typedef struct {
    lloc_point_t p1;
    lloc_point_t p2;
    lloc_real_t psi_rad;       /**< its line's normal angle, as given */
    lloc_real_t rho_m;         /**< its line's distance, as given */
    lloc_real_t len_m;
    lloc_real_t var_psi_rad2;  /**< angle variance (weights the two thetas of a pairing) */
} lloc_reloc_seg_t;

/** A resumable walk over the map lines whose angle is within half_rad of center_rad (and, when
 * ranged, whose distance dist_m lies in [r_lo_m, r_hi_m]: a binary search in each bucket). */
typedef struct {
    lloc_real_t center_rad;
    lloc_real_t half_rad;
    lloc_real_t r_lo_m;
    lloc_real_t r_hi_m;
    uint16_t pos;              /**< current position in lloc_reloc_t.order */
    uint16_t end;              /**< end of the current bucket's run */
    uint16_t passed;           /**< lines found inside the window so far */
    uint8_t first;             /**< first bucket */
    uint8_t n_buckets;         /**< buckets to visit */
    uint8_t k;                 /**< buckets done */
    uint8_t loaded;            /**< pos/end are set for bucket k */
    uint8_t ranged;            /**< the distance range applies */
} lloc_reloc_win_t;

/** Where the generation (the interpretation-tree walk) stands. */
typedef struct {
    uint8_t a;                 /**< segment pair (indices into gen_seg, a < b; b = n_gen_seg: done) */
    uint8_t b;
    uint8_t sa;                /**< normal sign of a (0: as given, 1: flipped) */
    uint8_t sb;                /**< normal sign of b */
    uint8_t level;             /**< 0: open (a, b, sa); 1: walk map lines i (w1); 2: walk lines j (w2) */
    uint8_t retry;             /**< the current candidate's part ran out of work once (a second time: skipped) */
    uint8_t pend;              /**< the current candidate passed its pre-score; its full score is next */
    lloc_pose_t pend_pose;     /**< that candidate (at the generation's scan, nudged onto its lines) */
    uint16_t i;                /**< the map line a is paired with (level 2) */
    lloc_real_t theta_a_rad;   /**< theta of a <-> i */
    lloc_real_t ni_x;          /**< normal of line i (cos, sin of its angle) */
    lloc_real_t ni_y;
    lloc_real_t ci_m;          /**< n_i . t = ci_m (the pose's offset from line i) */
    lloc_real_t tau_lo_m;      /**< the pose's position along line i that keeps segment a on i's */
    lloc_real_t tau_hi_m;      /**< extent: the level-2 walk looks only at lines j this allows */
    uint8_t tau_ok;            /**< the range above applies (line i's end points agree with its angle) */
    lloc_real_t cth_a;         /**< cos, sin of theta_a_rad */
    lloc_real_t sth_a;
    lloc_real_t c_psi_a;       /**< cos, sin of segment a's angle (per pair: the level-1 thetas */
    lloc_real_t s_psi_a;       /**< follow from each line's normal by angle addition) */
    lloc_real_t c_dseg;        /**< cos, sin of psi_a - psi_b (the level-2 windows' turn) */
    lloc_real_t s_dseg;
    lloc_real_t nt_x;          /**< normal of the level-2 window's angle */
    lloc_real_t nt_y;
    lloc_reloc_win_t w1;       /**< level 1 walk */
    lloc_reloc_win_t w2;       /**< level 2 walk */
} lloc_reloc_cursor_t;

/** The search's state (caller-owned; lloc_reloc_init before use). */
typedef struct {
    uint8_t status;            /**< LLOC_RELOC_* */
    uint8_t reason;            /**< LLOC_RELOC_WHY_* when REFUSED */
    uint8_t gen_active;        /**< generation of hypotheses from gen_seg[] is under way */
    uint16_t n_gen_seg;        /**< segments kept for the generation (robot frame of its scan) */
    lloc_reloc_seg_t gen_seg[LLOC_CFG_RELOC_MAX_LOCAL]; /**< longest first */
    lloc_real_t gen_seg_total_m;   /**< their summed length */
    lloc_pose_t gen_motion;    /**< the robot's motion since the generation's scan (that robot frame) */
    lloc_reloc_cursor_t gen;   /**< resumable position of the generation */
    lloc_reloc_hyp_t hyp[LLOC_CFG_RELOC_MAX_HYP];
    uint16_t n_map;            /**< map->n at lloc_reloc_start (a changed map needs a new start) */
    uint16_t n_map_valid;      /**< usable map lines (finite, long enough, inside LLOC_RELOC_MAX_COORD_M) */
    uint16_t order[LLOC_CFG_MAX_MAP_LINES];          /**< usable map lines by angle bucket, then by dist_m */
    uint16_t bucket_start[LLOC_CFG_RELOC_BUCKETS + 1u]; /**< bucket b is order[bucket_start[b] .. [b + 1]) */
    /** The collinear run map line j belongs to, along j from its p1 (j itself is [0, length]): the
     * map lines on j's line (within match_psi_rad, match_rho_m) that overlap or leave gaps of at
     * most length_slack_m, joined. A wall built of plates, or split where the map's author split
     * it, is one wall to the generation's length and extent constraints (a segment the LRF saw
     * across a joint is longer than any one plate); scoring still uses the lines themselves. */
    lloc_real_t run_lo_m[LLOC_CFG_MAX_MAP_LINES];
    lloc_real_t run_hi_m[LLOC_CFG_MAX_MAP_LINES];
    uint16_t map_joined;       /**< usable map lines whose run is longer than the line */
    uint8_t verify_next;       /**< round-robin start of the verification */
    uint32_t steps;            /**< steps since the search started */
    uint32_t scans;            /**< steps with segments since the search started */
    uint32_t generations;      /**< generations started */
    uint32_t generated;        /**< candidate poses computed: pairings that passed the angle, length
                                    and heading constraints and the trigonometry-free extent checks
                                    (before the pose's extent test, merging and scoring) */
    uint32_t pruned_heading;   /**< map-line branches (segment, sign, line) the camera heading cut,
                                    candidates outside its gate and survivors killed by it */
    uint32_t rejected_length;  /**< map-line branches the unary constraint cut (line shorter than
                                    the segment seen of it minus length_slack_m) */
    uint32_t rejected_extent;  /**< branches and candidates whose segments cannot lie on their map
                                    segments' extent (level 1 range, level 2 check, the pose's test) */
    uint32_t rejected_score;   /**< candidates the other generation segments (pre-score) or the scan did not confirm */
    uint32_t merged;           /**< candidates and survivors merged into a near-duplicate */
    uint32_t scored;           /**< full scores computed (candidates and verifications) */
    uint32_t score_skipped;    /**< candidates dropped because their pre-score or score did not fit a
                                    step's budget twice (budget_ops too small for the map) */
    uint32_t killed;           /**< hypotheses that stopped explaining the scan (or left the float
                                    range, or gave their slot to a better candidate in a full pool) */
    uint32_t rejected_input;   /**< segments, motions, headings or scans with NaN/Inf, out-of-range
                                    values or beyond capacity (skipped) */
    uint32_t map_skipped;      /**< map lines not usable at lloc_reloc_start */
    uint32_t ops_last;         /**< work units of the last step */
    uint32_t ops_max;          /**< largest step so far */
} lloc_reloc_t;

/** The camera's heading for pruning (world, CCW), if any. */
typedef struct {
    uint8_t valid;
    lloc_real_t heading_rad;   /**< |.| <= 100 rad */
    lloc_real_t var_rad2;      /**< (0, 100]; otherwise the heading is not used (rejected_input) */
} lloc_reloc_heading_t;

/** What a step reports. */
typedef struct {
    uint8_t status;            /**< LLOC_RELOC_* after this step */
    uint8_t n_alive;           /**< survivors */
    lloc_pose_t pose;          /**< FOUND: the accepted pose; otherwise the best survivor's (if any) */
    lloc_real_t P[3][3];       /**< FOUND: its covariance (init_sigma_*), for the EKF's re-initialisation; else 0 */
    lloc_real_t best_score;    /**< mean score of the best survivor (0 if none) */
    lloc_real_t second_score;  /**< of the second */
    uint16_t best_age;         /**< scans the best survivor has survived */
    uint32_t ops;              /**< work units spent */
} lloc_reloc_result_t;

void lloc_reloc_cfg_default(lloc_reloc_cfg_t *cfg);

/** LLOC_OK or LLOC_ERR_RANGE with *bad_field = "reloc.<field>"; LLOC_ERR_ARG for NULL. */
LLOC_MUST_CHECK lloc_status_t lloc_reloc_cfg_validate(const lloc_reloc_cfg_t *cfg, const char **bad_field);

/** Nothing searched, nothing kept (status IDLE). */
void lloc_reloc_init(lloc_reloc_t *r);

/**
 * Begin a search against map (every hypothesis forgotten). Indexes the map's usable lines by angle
 * bucket and distance (a counting sort and a heap sort per bucket: O(n log n)) and checks that
 * two of them are at least min_pair_angle_rad from parallel (O(n); O(n^2) comparisons only for
 * min_pair_angle_rad above 60 deg on a map whose lines are all within it of the first one).
 * Not budgeted (one call per search; docs/reloc.md gives its measured cost). The map must not
 * change until the next start.
 * @return LLOC_OK (SEARCHING); LLOC_ERR_DEGENERATE when the map cannot fix a pose (status
 *         REFUSED, reason set: no usable line, or fewer than two non-parallel lines);
 *         LLOC_ERR_ARG (NULL, map->n above capacity, cfg out of range: status IDLE).
 */
LLOC_MUST_CHECK lloc_status_t lloc_reloc_start(lloc_reloc_t *r, const lloc_reloc_cfg_t *cfg, const lloc_map_t *map);

/**
 * One cycle of the search. The motion is applied first (hypotheses and the generation's frame);
 * then, when the step has usable segments (a new scan), the survivors are scored on it, a new
 * generation starts from it if nothing survives and none is under way, and the generation goes
 * on, every candidate scored on this scan. Steps without segments only carry.
 * @param seg_robot   this cycle's scan segments (robot frame), n_seg of them (0: none this cycle;
 *                    then the hypotheses are only carried)
 * @param scan        the scan they came from (beams for the free-space check), or NULL (no
 *                    negative information: weaker)
 * @param sensor      the LRF's pose in the robot frame (the localizer's mount), or NULL (at the
 *                    robot's origin, facing forward)
 * @param motion      the robot's motion since the previous step, as the pose of the robot now in
 *                    the robot frame of the previous step (carries the hypotheses), or NULL (none)
 * @param heading     the camera's heading, or NULL
 * @param out         what happened (status, best pose, its P when FOUND)
 * @return LLOC_OK (the status says the rest); LLOC_ERR_STATE when not started (IDLE/REFUSED) or
 *         the map's line count changed since the start (start again); LLOC_ERR_ARG for NULL
 *         pointers other than the optional ones (seg_robot may be NULL when n_seg is 0) or a cfg
 *         out of range. Non-finite inputs are skipped and counted (rejected_input), never errors.
 */
LLOC_MUST_CHECK lloc_status_t lloc_reloc_step(lloc_reloc_t *r, const lloc_reloc_cfg_t *cfg, const lloc_map_t *map,
                                              const lloc_segment_t *seg_robot, size_t n_seg, const lloc_scan_t *scan,
                                              const lloc_pose_t *sensor, const lloc_pose_t *motion,
                                              const lloc_reloc_heading_t *heading, lloc_reloc_result_t *out);

/**
 * The score of one pose against a scan (step 2 above): *match_share (of the usable segments'
 * length; the first LLOC_CFG_RELOC_MAX_SCAN_SEG segments) and *through_share (of the sampled
 * beams), work units used in *ops. scan and sensor may be NULL as in lloc_reloc_step; any other
 * NULL, or a pose with NaN/Inf, gives 0, 0. No work limit. Exposed for tests and tools.
 */
void lloc_reloc_score(const lloc_reloc_cfg_t *cfg, const lloc_map_t *map, const lloc_pose_t *pose,
                      const lloc_segment_t *seg_robot, size_t n_seg, const lloc_scan_t *scan,
                      const lloc_pose_t *sensor, lloc_real_t *match_share, lloc_real_t *through_share,
                      uint32_t *ops);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_RELOC_H */
