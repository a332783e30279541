/**
 * @file ekf.h
 * @brief The pose EKF of the paper (§II): state [x y theta], 3x3 covariance, prediction from
 *        wheel travel, correction from matched wall lines and from the camera heading.
 *
 * Units: metres, radians, seconds. World frame: x, y in metres, theta CCW from +x (REP 103).
 * All equations as implemented, and every difference from the paper, are in docs/ekf.md.
 *
 * Prediction (eqs. 1, 3-7), inputs u = (d_left, d_right) = wheel travel over one step:
 *   Euler   (paper):  x' = x + s cos(theta),           s = (dl + dr)/2, dth = (dr - dl)/L
 *   midpoint:         x' = x + s cos(theta + dth/2)    (exact for constant curvature to 2nd order)
 *   P' = A P A^T + W Q W^T + g q_turn g^T + (systematic part) + Q_floor dt
 * W is the Jacobian with respect to the wheel inputs, g = df/d(dth). Input noise (ekf.odo_model):
 *   LLOC_ODO_DISTANCE (default): Q = diag(k |dl|, k |dr|), q_turn = k_turn |dth| -- variance grows
 *     with the distance travelled, whatever the cycle rate; plus the systematic wheel-scale and
 *     track errors as consider parameters (below);
 *   LLOC_ODO_PAPER: Q = diag(delta dl^2, delta dr^2), the paper's eq. 7 (with wheel speeds w_i and
 *     travel d_i = (D/2) Ts w_i, var(w_i) = delta w_i^2 is var(d_i) = delta d_i^2). Kept for
 *     comparison with the paper: its variance per metre falls with the cycle rate.
 *
 * Consider (Schmidt-Kalman) states, docs/ekf.md: errors the filter must account for but cannot
 * (or should not) estimate. Their own covariance never changes; the filter carries the
 * cross-covariance C_c = cov(pose error, c) and updates it with every prediction and update, so
 * fusing the same map line again yields only what is new:
 *   - per map line i, its error (alpha, r) with the map line's covariance (plus the per-wall LRF
 *     bias budget on r), one slot per line seen (LLOC_CFG_EKF_CONSIDER_SLOTS, least recently
 *     fused evicted when full);
 *   - the anchor of a first-scan map (the pose error all its lines share, lloc_map_anchor_t): the
 *     state is then the pose in the map's frame, and the anchor enters only the camera's update
 *     and the world covariance (lloc_ekf_world_cov);
 *   - the odometry's systematic errors: left and right wheel scale, track.
 * A line update then uses S = H P H^T + H Z + Z^T H^T + D Sigma D^T + R, K = (P H^T + Z) S^-1,
 * Z = C D^T, D = d(measurement)/d(consider); the covariance update is the Joseph form with these
 * terms (valid for any gain), and C_c <- (I - K H) C_c - K D_c Sigma_c.
 *
 * Line correction: a world line (alpha, r) seen from pose (x, y, theta) has, in the robot frame,
 *   psi = alpha - theta,  rho = r - x cos(alpha) - y sin(alpha)      (normal form, eqs. 8-9)
 * flipped to (psi + pi, -rho) when rho < 0. This is eqs. 11-13 without the slope/intercept detour.
 *
 * Every update computes the innovation nu and its covariance S once, gates nu^T S^-1 nu with a
 * chi-square threshold for the configured probability, and applies a Joseph-form covariance update.
 * Numerics: one update shrinks an innovation variance by at most a factor 1/(64 eps) of lloc_real_t
 * (the measurement variance is floored there), and an update that would leave P not positive
 * definite with a margin is refused (LLOC_ERR_NOT_PD); both matter only far from normal operation.
 */
#ifndef LINELOC_EKF_H
#define LINELOC_EKF_H

#include "lineloc/ekf_slots.h"
#include "lineloc/map.h"
#include "lineloc/odom.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Named state indices. */
#define LLOC_IX  0
#define LLOC_IY  1
#define LLOC_ITH 2
#define LLOC_NX  3

/** Prediction form. */
#define LLOC_PREDICT_EULER    0u  /**< the paper's eq. 1 (heading at the start of the step) */
#define LLOC_PREDICT_MIDPOINT 1u  /**< heading at the middle of the step (second order) */

/** Odometry input noise (lloc_ekf_cfg_t.odo_model). */
#define LLOC_ODO_PAPER    0u  /**< var(d_i) = delta d_i^2 per step (eq. 7): depends on the cycle rate */
#define LLOC_ODO_DISTANCE 1u  /**< var grows with distance and turn + systematic consider errors */

/** Map error model (lloc_ekf_cfg_t.map_model). */
#define LLOC_MAP_ERR_NOISE    0u  /**< map line covariance added to R as fresh noise every update */
#define LLOC_MAP_ERR_CONSIDER 1u  /**< map line error as a consider state (a bias; default) */

/* Consider slots for map lines (LLOC_CFG_EKF_CONSIDER_SLOTS, LLOC_EKF_SLOT_FREE): ekf_slots.h. */

/** Consider parameters of the odometry (indices into lloc_ekf_consider_t.odo_C columns). */
#define LLOC_ODO_C_SCALE_L 0
#define LLOC_ODO_C_SCALE_R 1
#define LLOC_ODO_C_TRACK   2

/** Filter configuration (const; the caller owns it). Ranges are checked by lloc_ekf_cfg_validate. */
typedef struct {
    uint8_t predict_mode;              /**< LLOC_PREDICT_EULER or LLOC_PREDICT_MIDPOINT */
    lloc_real_t input_noise_delta;     /**< LLOC_ODO_PAPER: var(d_wheel) = delta * d_wheel^2, [0, 1]; paper 0.01 */
    lloc_real_t q_floor_xy_m2_s;       /**< process-noise floor on x and y, m^2/s, [0, 1] */
    lloc_real_t q_floor_theta_rad2_s;  /**< process-noise floor on theta, rad^2/s, [0, 1] */
    lloc_real_t heading_var_rad2;      /**< camera heading variance, (0, 10]; paper 0.0265 */
    lloc_real_t gate_prob;             /**< chi-square gate probability, [0.5, 0.99999] */
    lloc_real_t init_sigma_xy_m;       /**< initial standard deviation of x and y, (0, 100] */
    lloc_real_t init_sigma_theta_rad;  /**< initial standard deviation of theta, (0, 4] */
    uint8_t odo_model;                 /**< LLOC_ODO_*; default LLOC_ODO_DISTANCE */
    lloc_real_t wheel_var_m2_per_m;    /**< DISTANCE: random wheel travel variance per metre of that
                                            wheel's travel, m^2/m, [0, 0.1]; default 1e-4 (1 cm after 1 m) */
    lloc_real_t turn_var_rad2_per_rad; /**< DISTANCE: heading variance per radian turned, rad^2/rad,
                                            [0, 0.1]; default 1e-4 */
    lloc_real_t wheel_scale_sigma;     /**< DISTANCE: systematic wheel travel scale error per wheel,
                                            1 sigma, relative, [0, 0.2]; default 0.005 */
    lloc_real_t track_sigma;           /**< DISTANCE: systematic error of the effective track, 1 sigma,
                                            relative, [0, 0.2]; default 0.01 */
    uint8_t map_model;                 /**< LLOC_MAP_ERR_*; default LLOC_MAP_ERR_CONSIDER */
    lloc_real_t lrf_bias_sigma_m;      /**< CONSIDER: the LRF's systematic range error as one wall sees
                                            it, 1 sigma, carried with the wall's map error on r,
                                            [0, 1] m; default 0.01 (docs/ekf.md) */
} lloc_ekf_cfg_t;

/** Counters; they only grow (telemetry carries them). */
typedef struct {
    uint32_t predicts;            /**< accepted predictions */
    uint32_t line_fused;
    uint32_t line_gated;          /**< rejected by the NIS gate */
    uint32_t heading_fused;
    uint32_t heading_gated;
    uint32_t rejected_nonfinite;  /**< any input or result with NaN/Inf */
    uint32_t rejected_not_pd;     /**< S, an input covariance or the updated P not positive definite */
    uint32_t consider_evicted;    /**< map-line consider slots taken from a less recently fused line */
} lloc_ekf_stats_t;

/** The consider states' cross-covariances (the map lines' own covariances live in the map, the
 * odometry's in the configuration; the anchor's is copied here, the EKF needs it for headings). */
typedef struct {
    lloc_ekf_slots_t slots;           /**< which line holds which slot, LRU stamps (ekf_slots.h) */
    uint8_t anchor_on;                /**< the state is the pose in an anchored map's frame */
    /** per map-line slot: cov(pose error, (alpha, r) error of slots.map_idx[i]): m rad, m^2 / rad^2, rad m */
    lloc_real_t slot_C[LLOC_CFG_EKF_CONSIDER_SLOTS][LLOC_NX][2];
    lloc_pose_t anchor_pose;          /**< that map's anchor: the pose it was placed from ... */
    lloc_real_t anchor_P[LLOC_NX][LLOC_NX]; /**< ... and that pose's covariance (world) */
    lloc_real_t anchor_C[LLOC_NX][3]; /**< cov(pose error in the map frame, anchor pose error) */
    lloc_real_t odo_C[LLOC_NX][3];    /**< cov(pose error, (scale_l, scale_r, track) errors) */
} lloc_ekf_consider_t;

/** Measurement kinds in an update record. */
#define LLOC_MEAS_LINE    1u
#define LLOC_MEAS_HEADING 2u

/** What one update did, for telemetry. Unused second components are zero. */
typedef struct {
    uint8_t kind;          /**< LLOC_MEAS_LINE or LLOC_MEAS_HEADING */
    uint8_t dim;           /**< 2 for a line (psi, rho), 1 for a heading */
    int16_t result;        /**< LLOC_OK when fused, else why it was rejected (LLOC_ERR_*) */
    lloc_real_t innov[2];  /**< nu: (psi rad, rho m) or (heading rad) */
    lloc_cov2_t S;         /**< innovation covariance (for a heading only S.aa) */
    lloc_real_t nis;       /**< nu^T S^-1 nu */
    lloc_real_t test_ratio;/**< nis / gate threshold: > 1 means rejected by the gate */
} lloc_ekf_rec_t;

/** Filter state (caller-owned). */
typedef struct {
    const lloc_ekf_cfg_t *cfg;
    lloc_real_t track_m;               /**< wheel track L (from the odometry config) */
    lloc_real_t x[LLOC_NX];            /**< [x_m, y_m, theta_rad], theta in (-pi, pi] */
    lloc_real_t P[LLOC_NX][LLOC_NX];   /**< covariance, symmetric positive definite */
    lloc_real_t gate_chi2_1;           /**< chi-square threshold, 1 degree of freedom */
    lloc_real_t gate_chi2_2;           /**< chi-square threshold, 2 degrees of freedom */
    lloc_ekf_consider_t cs;            /**< consider states (map lines, map anchor, odometry) */
    lloc_ekf_stats_t stats;
} lloc_ekf_t;

/** The paper's defaults (delta 0.01, heading variance 0.0265 rad^2) and ours for the rest. */
void lloc_ekf_cfg_default(lloc_ekf_cfg_t *cfg);

/** LLOC_OK, or LLOC_ERR_RANGE with *bad_field (if non-NULL) naming the first bad field ("module.field"). */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_cfg_validate(const lloc_ekf_cfg_t *cfg, const char **bad_field);

/**
 * Initialise at pose0 with P = diag(init_sigma_xy^2, init_sigma_xy^2, init_sigma_theta^2).
 * cfg must have passed validation; track_m > 0.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_init(lloc_ekf_t *ekf, const lloc_ekf_cfg_t *cfg,
                                            lloc_real_t track_m, const lloc_pose_t *pose0);

/**
 * Set pose and covariance (P0 row-major 3x3, or NULL for the configured initial one). A pose set
 * from outside has an error of its own: every consider cross-covariance is reset to zero (the
 * map's anchor, if tracked, stays tracked with a zero cross-covariance).
 * @return LLOC_OK; LLOC_ERR_ARG (NULL); LLOC_ERR_NONFINITE; LLOC_ERR_NOT_PD (P0 not symmetric
 *         positive definite: not symmetric to 1e-5 relative, or an LDL^T pivot not positive).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_set_state(lloc_ekf_t *ekf, const lloc_pose_t *pose,
                                                 const lloc_real_t *P0);

/** A new map whose lines' errors are independent of the pose error so far: every map-line slot
 * is freed. anchor (NULL or off: none) is the map's anchor when it was placed elsewhere: the
 * state is then taken as the pose in that map's frame with the same P (on the safe side) and a
 * zero cross-covariance. The odometry's consider cross-covariance is kept (the odometry did not
 * change). */
void lloc_ekf_consider_reset(lloc_ekf_t *ekf, const lloc_map_anchor_t *anchor);

/**
 * A map was just placed from the current pose estimate (lloc_map_build_anchored with this P):
 * from now on the state is the pose in that map's frame (docs/ekf.md §3.1, "A first-scan map").
 * At this instant the robot is at the frame's defining pose, so P becomes LLOC_EKF_ANCHOR_P_M2 /
 * _RAD2 and every cross-covariance zero; the world's view of the pose (lloc_ekf_world_cov) adds
 * the anchor's covariance. The camera's heading is a world heading: its update carries the
 * anchor's heading error as a consider state.
 */
void lloc_ekf_consider_anchor(lloc_ekf_t *ekf, const lloc_map_anchor_t *anchor);

/** P right after an anchored map was placed: the robot is at the map frame's defining pose. */
#define LLOC_EKF_ANCHOR_P_M2   LLOC_R(1e-8)  /**< (0.1 mm)^2 on x and y */
#define LLOC_EKF_ANCHOR_P_RAD2 LLOC_R(1e-8)  /**< (0.1 mrad)^2 on theta */

/**
 * The covariance of the pose in the world (what telemetry and a user see): P itself, or with an
 * anchored map P + J P_a J^T + J C_a^T + C_a J^T, J = d(world pose)/d(anchor error) = [[1, 0,
 * -(y - y0)], [0, 1, x - x0], [0, 0, 1]] at the estimate. Pw row-major 3x3.
 */
void lloc_ekf_world_cov(const lloc_ekf_t *ekf, lloc_real_t Pw[LLOC_NX][LLOC_NX]);

/** The current estimate. */
void lloc_ekf_get_pose(const lloc_ekf_t *ekf, lloc_pose_t *pose);

/**
 * The motion model, a pure function: x_out = f(x, dl, dr) and its Jacobians
 * A = df/dx (3x3) and W = df/d(dl, dr) (3x2). A or W may be NULL. x_out may alias x.
 */
void lloc_ekf_motion(uint8_t mode, lloc_real_t track_m, const lloc_real_t x[LLOC_NX],
                     lloc_real_t d_left_m, lloc_real_t d_right_m, lloc_real_t x_out[LLOC_NX],
                     lloc_real_t A[LLOC_NX][LLOC_NX], lloc_real_t W[LLOC_NX][2]);

/**
 * Predict with one odometry step (wheel travel and the time it covers).
 * @return LLOC_OK, or LLOC_ERR_NONFINITE (counted) / LLOC_ERR_ARG (NULL or dt < 0); the state is
 *         unchanged on either.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_predict(lloc_ekf_t *ekf, const lloc_odom_delta_t *d);

/**
 * The robot may have moved without the odometry seeing it (the encoders jumped and the odometry
 * re-anchored, odom.h: the travel since the last accepted reading is lost). Each wheel travelled
 * an unknown distance within +-max_travel_m (the wheels' speed bound times the time lost): P grows
 * by that bound's variance as a uniform, max_travel_m^2 / 3 per wheel, independent, through the
 * motion Jacobian W at zero motion (eq. 6). The state is unchanged (zero motion was predicted); the
 * consider cross-covariances too (the unseen travel is independent of every error they hold).
 * @return LLOC_OK, LLOC_ERR_ARG (NULL, max_travel_m < 0) or LLOC_ERR_NONFINITE (counted); P is
 *         unchanged on an error.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_unseen_motion(lloc_ekf_t *ekf, lloc_real_t max_travel_m);

/**
 * The expected observation of a world line from pose x, in canonical robot-frame form
 * (dist_m >= 0): out->angle_rad = psi, out->dist_m = rho, out->cov = the map line's covariance
 * carried into (psi, rho). H (2x3, may be NULL) = d(psi, rho)/d(x, y, theta).
 */
void lloc_ekf_line_expected(const lloc_real_t x[LLOC_NX], const lloc_nline_t *map_world,
                            lloc_nline_t *out, lloc_real_t H[2][LLOC_NX]);

/**
 * Fuse one matched line, the map line's error as fresh noise (no consider state: what a single
 * update with an independent map line is; the localizer uses lloc_ekf_update_map_line).
 * meas_robot: (psi, rho) in the robot frame with its covariance;
 * map_world: the map line (alpha, r) with its own covariance (zero for a perfect map).
 * rec (may be NULL) receives the update record whatever the outcome.
 * @return LLOC_OK (fused), LLOC_ERR_GATE, LLOC_ERR_NOT_PD, LLOC_ERR_NONFINITE or LLOC_ERR_ARG;
 *         on any error the state is unchanged and the matching counter grows.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_update_line(lloc_ekf_t *ekf, const lloc_nline_t *meas_robot,
                                                   const lloc_nline_t *map_world, lloc_ekf_rec_t *rec);

/**
 * Fuse one line matched to map line map_idx, the map's error as configured (ekf.map_model):
 * LLOC_MAP_ERR_CONSIDER carries it as a consider state (the line's slot); LLOC_MAP_ERR_NOISE adds
 * the line's covariance to R as lloc_ekf_update_line does. (An anchored map's shared error does
 * not enter: the state is then the pose in that map's frame; see lloc_ekf_consider_anchor.)
 * @return as lloc_ekf_update_line (LLOC_ERR_ARG also for map_idx >= map->n).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_update_map_line(lloc_ekf_t *ekf, const lloc_nline_t *meas_robot,
                                                       const lloc_map_t *map, uint16_t map_idx,
                                                       lloc_ekf_rec_t *rec);

/**
 * Fuse an absolute heading (the camera's), variance in rad^2 (> 0).
 * @return as lloc_ekf_update_line.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_update_heading(lloc_ekf_t *ekf, lloc_real_t heading_rad,
                                                      lloc_real_t var_rad2, lloc_ekf_rec_t *rec);

/** Chi-square quantile for 1 or 2 degrees of freedom at probability p in (0, 1). */
lloc_real_t lloc_chi2_quantile(unsigned dof, lloc_real_t p);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_EKF_H */
