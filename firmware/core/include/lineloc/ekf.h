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
 *   P' = A P A^T + W Q W^T + Q_floor dt,  Q = diag(delta dl^2, delta dr^2)
 * W is the Jacobian with respect to the wheel inputs, and Q the matching input covariance:
 * with wheel speeds w_i and travel d_i = (D/2) Ts w_i, the paper's var(w_i) = delta w_i^2 is
 * exactly var(d_i) = delta d_i^2.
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

/** Filter configuration (const; the caller owns it). Ranges are checked by lloc_ekf_cfg_validate. */
typedef struct {
    uint8_t predict_mode;              /**< LLOC_PREDICT_EULER or LLOC_PREDICT_MIDPOINT */
    lloc_real_t input_noise_delta;     /**< delta: var(d_wheel) = delta * d_wheel^2, [0, 1]; paper 0.01 */
    lloc_real_t q_floor_xy_m2_s;       /**< process-noise floor on x and y, m^2/s, [0, 1] */
    lloc_real_t q_floor_theta_rad2_s;  /**< process-noise floor on theta, rad^2/s, [0, 1] */
    lloc_real_t heading_var_rad2;      /**< camera heading variance, (0, 10]; paper 0.0265 */
    lloc_real_t gate_prob;             /**< chi-square gate probability, [0.5, 0.99999] */
    lloc_real_t init_sigma_xy_m;       /**< initial standard deviation of x and y, (0, 100] */
    lloc_real_t init_sigma_theta_rad;  /**< initial standard deviation of theta, (0, 4] */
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
} lloc_ekf_stats_t;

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

/** Set pose and covariance (P0 row-major 3x3, or NULL for the configured initial one). */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_set_state(lloc_ekf_t *ekf, const lloc_pose_t *pose,
                                                 const lloc_real_t *P0);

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
 * @return LLOC_OK, or LLOC_ERR_NONFINITE / LLOC_ERR_ARG (state unchanged, counted).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_predict(lloc_ekf_t *ekf, const lloc_odom_delta_t *d);

/**
 * The expected observation of a world line from pose x, in canonical robot-frame form
 * (dist_m >= 0): out->angle_rad = psi, out->dist_m = rho, out->cov = the map line's covariance
 * carried into (psi, rho). H (2x3, may be NULL) = d(psi, rho)/d(x, y, theta).
 */
void lloc_ekf_line_expected(const lloc_real_t x[LLOC_NX], const lloc_nline_t *map_world,
                            lloc_nline_t *out, lloc_real_t H[2][LLOC_NX]);

/**
 * Fuse one matched line. meas_robot: (psi, rho) in the robot frame with its covariance;
 * map_world: the map line (alpha, r) with its own covariance (zero for a perfect map).
 * rec (may be NULL) receives the update record whatever the outcome.
 * @return LLOC_OK (fused), LLOC_ERR_GATE, LLOC_ERR_NOT_PD, LLOC_ERR_NONFINITE or LLOC_ERR_ARG;
 *         on any error the state is unchanged and the matching counter grows.
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_update_line(lloc_ekf_t *ekf, const lloc_nline_t *meas_robot,
                                                   const lloc_nline_t *map_world, lloc_ekf_rec_t *rec);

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
