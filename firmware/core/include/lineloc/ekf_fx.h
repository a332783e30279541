/**
 * @file ekf_fx.h
 * @brief The pose EKF of ekf.h in fixed point, function for function, for cores without an FPU
 *        (issue 16; formats, the update's form, the guards and the measured agreement with the
 *        double build: docs/fixed-point-ekf.md).
 *
 * Integers only (no float or double here or in ekf_fx*.c but ekf_fx_real.c, which converts a
 * real configuration on hosts and in tests).
 *
 * Units and formats (the shared design of the fixed core, map_fx.h):
 *   pose          x, y Q18.14 mm (world, +-131 m), theta BAM32 (lloc_fx_pose_t)
 *   covariances   every one int64 Q40.24 in milli-units (lloc_q40_24_t): mm^2, mm mrad, mrad^2;
 *                 the odometry's relative errors in per mille (P, the consider cross-covariances,
 *                 their own covariances, the measurement noise, S)
 *   Jacobians     int64 Q24.40 in the same milli-units (mm/mrad, mrad/mm, mm/per mille, ...)
 *   innovations   int64 Q40.24 (psi and heading in mrad, rho in mm)
 *   NIS, gates    int64 Q40.24 (dimensionless)
 *
 * The update is the float build's (S once, gate, gain, Schmidt consider terms), with the covariance
 * in the form P' = P - U S^-1 U^T, U = P H^T + Z = cov(pose error, innovation): for the gain
 * K = U S^-1 it equals the generalized Joseph form of ekf.c exactly, and in fixed point it is the
 * better one: the subtraction is exact in integers and each term of the correction K U^T is an
 * exact 128-bit product rounded once (the gain as integers per column on one exponent, from adj(S)
 * and one division 1/det S in the mantissa form lloc_fx_xf_t). P is computed on its upper triangle
 * and mirrored (symmetric by construction), and an update that would leave P without positive
 * LDL^T pivots (above a margin of a few LSB) is refused (LLOC_ERR_NOT_PD). An intermediate or a
 * result beyond its format is LLOC_ERR_OVERFLOW (stats.rejected_overflow), the state unchanged.
 */
#ifndef LINELOC_EKF_FX_H
#define LINELOC_EKF_FX_H

#include "lineloc/ekf.h"
#include "lineloc/fixed.h"
#include "lineloc/map_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Filter configuration in fixed units (const; the caller owns it). lloc_ekf_fx_cfg_from_real
 * (ekf_fx_real.h) converts an lloc_ekf_cfg_t, chi-square thresholds included. */
typedef struct {
    uint8_t predict_mode;                  /**< LLOC_PREDICT_EULER or LLOC_PREDICT_MIDPOINT */
    uint8_t odo_model;                     /**< LLOC_ODO_PAPER or LLOC_ODO_DISTANCE */
    uint8_t map_model;                     /**< LLOC_MAP_ERR_NOISE or LLOC_MAP_ERR_CONSIDER */
    lloc_q2_30_t input_noise_delta_q30;    /**< PAPER: var(d) = delta d^2, [0, 1] */
    lloc_q24_40_t q_floor_xy_mm2_per_s;    /**< process-noise floor on x, y, mm^2/s (Q24.40) */
    lloc_q24_40_t q_floor_theta_mrad2_per_s; /**< on theta, mrad^2/s (Q24.40) */
    lloc_q40_24_t heading_var_mrad2;       /**< camera heading variance, mrad^2 */
    lloc_q40_24_t gate_chi2_1;             /**< chi-square threshold, 1 degree of freedom */
    lloc_q40_24_t gate_chi2_2;             /**< chi-square threshold, 2 degrees of freedom */
    lloc_q40_24_t init_var_xy_mm2;         /**< initial variance of x and y, mm^2 (sigma <= 100 m) */
    lloc_q40_24_t init_var_theta_mrad2;    /**< initial variance of theta, mrad^2 */
    lloc_q24_40_t wheel_var_mm2_per_mm;    /**< DISTANCE: random wheel travel variance per mm (Q24.40) */
    lloc_q24_40_t turn_var_mrad2_per_mrad; /**< DISTANCE: heading variance per mrad turned (Q24.40) */
    lloc_q40_24_t wheel_scale_var_pm2;     /**< DISTANCE: systematic wheel scale variance, per mille^2 */
    lloc_q40_24_t track_var_pm2;           /**< DISTANCE: systematic track variance, per mille^2 */
    lloc_q40_24_t lrf_bias_var_mm2;        /**< CONSIDER: the LRF's bias per wall on r, mm^2 */
} lloc_ekf_fx_cfg_t;

/** Counters (as lloc_ekf_stats_t, plus the fixed build's overflow). */
typedef struct {
    uint32_t predicts;
    uint32_t line_fused;
    uint32_t line_gated;
    uint32_t heading_fused;
    uint32_t heading_gated;
    uint32_t rejected_nonfinite;  /**< kept for the twin's layout: integers are always finite (0) */
    uint32_t rejected_not_pd;     /**< S, an input covariance or the updated P not positive definite */
    uint32_t consider_evicted;
    uint32_t rejected_overflow;   /**< an intermediate or result beyond its format: refused, unchanged */
} lloc_ekf_fx_stats_t;

/** The consider states' cross-covariances (ekf.h's lloc_ekf_consider_t in fixed units). */
typedef struct {
    lloc_ekf_slots_t slots;                    /**< the slot table both builds share (ekf_slots.h) */
    uint8_t anchor_on;
    lloc_q40_24_t slot_C[LLOC_CFG_EKF_CONSIDER_SLOTS][LLOC_NX][2]; /**< cov(pose error, (alpha mrad, r mm) error) */
    lloc_fx_pose_t anchor_pose;
    lloc_q40_24_t anchor_P[LLOC_NX][LLOC_NX];  /**< mm^2, mm mrad, mrad^2 */
    lloc_q40_24_t anchor_C[LLOC_NX][LLOC_NX];  /**< cov(pose error in the map frame, anchor error) */
    lloc_q40_24_t odo_C[LLOC_NX][3];           /**< cov(pose error, (scale_l, scale_r, track) in per mille) */
} lloc_ekf_fx_consider_t;

/** What one update did (lloc_ekf_rec_t in fixed units). */
typedef struct {
    uint8_t kind;              /**< LLOC_MEAS_LINE or LLOC_MEAS_HEADING */
    uint8_t dim;
    int16_t result;            /**< LLOC_OK, or why it was rejected */
    lloc_q40_24_t innov[2];    /**< (psi mrad, rho mm) or (heading mrad) */
    lloc_fx_cov2_t S;          /**< innovation covariance (a heading: S.aa) */
    lloc_q40_24_t nis;         /**< nu^T S^-1 nu (saturated at the format's top) */
    lloc_q40_24_t test_ratio;  /**< nis / gate */
} lloc_ekf_fx_rec_t;

/** A measured line in the robot frame, as the EKF takes it: (psi, rho) and its covariance. */
typedef struct {
    lloc_bam32_t psi_bam32;
    lloc_q18_14_t rho_mm_q14;
    lloc_fx_cov2_t cov;        /**< mrad^2, mrad mm, mm^2 (Q40.24) */
} lloc_ekf_fx_line_t;

/** Filter state (caller-owned). */
typedef struct {
    const lloc_ekf_fx_cfg_t *cfg;
    lloc_q18_14_t track_mm_q14;
    int64_t bam_per_mm_q32;     /**< from the track at init: 2^32 / (2 pi L) BAM32 units per mm of dr - dl */
    int64_t inv_track_q60;      /**< from the track at init: 2^60 / L_mm (no division in the prediction) */
    lloc_fx_pose_t x;
    lloc_q40_24_t P[LLOC_NX][LLOC_NX];
    lloc_ekf_fx_consider_t cs;
    lloc_ekf_fx_stats_t stats;
} lloc_ekf_fx_t;

/** The P of lloc_ekf_fx_consider_anchor (LLOC_EKF_ANCHOR_P_M2 / _RAD2: 0.01 mm^2, 0.01 mrad^2). */
#define LLOC_EKF_FX_ANCHOR_P_Q24 ((int64_t)167772)

/** LLOC_OK, or LLOC_ERR_RANGE (*bad_field names it) / LLOC_ERR_ARG: the ranges of
 * lloc_ekf_cfg_validate in fixed units. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_cfg_validate(const lloc_ekf_fx_cfg_t *cfg, const char **bad_field);

/** Initialise at pose0, P = diag(init_var_xy, init_var_xy, init_var_theta); track >= 1 mm (the
 * float build: > 0; the reciprocals of the track must fit their formats), else LLOC_ERR_RANGE. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_init(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_cfg_t *cfg,
                                               lloc_q18_14_t track_mm_q14, const lloc_fx_pose_t *pose0);

/**
 * Set pose and covariance (P0 3x3 row-major Q40.24, or NULL for the configured one); every consider
 * cross-covariance is reset (an anchor stays tracked). @return LLOC_OK; LLOC_ERR_ARG;
 * LLOC_ERR_NOT_PD (P0 not exactly symmetric, or an LDL^T pivot not above the margin).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_set_state(lloc_ekf_fx_t *ekf, const lloc_fx_pose_t *pose,
                                                    const lloc_q40_24_t *P0);

/** A new map: every slot freed; map (NULL, or anchor off: none) gives the anchor (ekf.h). */
void lloc_ekf_fx_consider_reset(lloc_ekf_fx_t *ekf, const lloc_fx_map_t *map);

/** A map was just placed from the current estimate (lloc_ekf_consider_anchor): the state becomes
 * the pose in its frame, P = LLOC_EKF_FX_ANCHOR_P_Q24 on the diagonal, cross-covariances zero. */
void lloc_ekf_fx_consider_anchor(lloc_ekf_fx_t *ekf, const lloc_fx_map_t *map);

/** The world covariance (lloc_ekf_world_cov). @return LLOC_OK or LLOC_ERR_OVERFLOW (Pw saturated). */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_world_cov(const lloc_ekf_fx_t *ekf, lloc_q40_24_t Pw[LLOC_NX][LLOC_NX]);

/** The current estimate. */
void lloc_ekf_fx_get_pose(const lloc_ekf_fx_t *ekf, lloc_fx_pose_t *pose);

/**
 * The motion model (lloc_ekf_motion): x_out = f(x, dl, dr) (may alias x) and the Jacobians
 * A = df/dx, W = df/d(dl, dr) in Q24.40 milli-units (A or W NULL: not wanted).
 * @return LLOC_OK, or LLOC_ERR_OVERFLOW (x_out beyond +-131 m or a Jacobian beyond Q24.40:
 *         saturated, counted in *fx) / LLOC_ERR_ARG (track < 1 mm, NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_motion(uint8_t mode, lloc_q18_14_t track_mm_q14, const lloc_fx_pose_t *x,
                                                 lloc_q18_14_t d_left_mm_q14, lloc_q18_14_t d_right_mm_q14,
                                                 lloc_fx_pose_t *x_out, lloc_q24_40_t A[LLOC_NX][LLOC_NX],
                                                 lloc_q24_40_t W[LLOC_NX][2], lloc_fx_stats_t *fx);

/**
 * Predict with one odometry step: wheel travel (Q18.14 mm) over dt_us microseconds.
 * @return LLOC_OK; LLOC_ERR_OVERFLOW (counted; state unchanged); LLOC_ERR_ARG (NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_predict(lloc_ekf_fx_t *ekf, lloc_q18_14_t d_left_mm_q14,
                                                  lloc_q18_14_t d_right_mm_q14, uint32_t dt_us);

/**
 * The robot may have moved without the odometry seeing it (lloc_ekf_unseen_motion): each wheel
 * travelled an unknown distance within +-max_travel_mm_q14 (Q18.14 mm, >= 0); P grows by
 * q W W^T, q = b^2 / 3 mm^2, W the motion Jacobian at zero motion (eq. 6): P[x][x] += q c^2 / 2,
 * P[x][y] += q c s / 2, P[y][y] += q s^2 / 2, P[th][th] += 2 q 10^6 / L_mm^2 (mrad^2), no cross
 * terms with theta. The state and the consider cross-covariances are unchanged.
 * @return LLOC_OK; LLOC_ERR_ARG (NULL, max_travel_mm_q14 < 0); LLOC_ERR_OVERFLOW (an entry beyond
 *         Q40.24: counted in stats.rejected_overflow, P unchanged).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_unseen_motion(lloc_ekf_fx_t *ekf, lloc_q18_14_t max_travel_mm_q14);

/** Fuse a matched line, the map line's error as fresh noise (lloc_ekf_update_line).
 * @return LLOC_OK, LLOC_ERR_GATE, LLOC_ERR_NOT_PD, LLOC_ERR_OVERFLOW or LLOC_ERR_ARG; on error the
 *         state is unchanged and the matching counter grows. rec (may be NULL) is always filled. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_update_line(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                                      const lloc_fx_mapline_t *ml, lloc_ekf_fx_rec_t *rec);

/** Fuse a line matched to map line map_idx, the map error as cfg->map_model says (consider slot
 * or fresh noise; lloc_ekf_update_map_line). @return as lloc_ekf_fx_update_line. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_update_map_line(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                                          const lloc_fx_map_t *map, uint16_t map_idx,
                                                          lloc_ekf_fx_rec_t *rec);

/** One consider block of an update: C = cov(pose error, c) (3 x k, stride ldc, Q24), Sig its
 * parameters' covariance (k x k, Q24), D = d(measurement)/d(c) (m x k, Q40). Internal to the update;
 * public only as a member of lloc_ekf_fx_line_work_t. */
typedef struct {
    int64_t *C;
    int ldc;
    const int64_t *Sig;
    int64_t D[2][3];
    int k;
} lloc_ekf_fx_blk_t;

/** A line update's inputs (H in Q40, the innovation, the noise, the map line's consider block: its
 * slot, or the zero cross-covariance `fresh` of a line never fused), in the caller's memory so that
 * they are not on the update's stack (lloc_ekf_fx_update_map_line_w). Meaningless between calls. */
typedef struct {
    int64_t H[2][LLOC_NX];
    int64_t nu[2];
    lloc_fx_cov2_t R;
    int64_t fresh[LLOC_NX][2];
    int64_t Sig[4];
    lloc_ekf_fx_blk_t blk;
    int slot;
} lloc_ekf_fx_line_work_t;

/** lloc_ekf_fx_update_map_line with its inputs in *work (the localizer's scratch) instead of on the
 * stack, and a record that must be given: the same result and the same record. @return as
 * lloc_ekf_fx_update_map_line; LLOC_ERR_ARG also for rec or work NULL (no record written then). */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_update_map_line_w(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                                            const lloc_fx_map_t *map, uint16_t map_idx,
                                                            lloc_ekf_fx_rec_t *rec, lloc_ekf_fx_line_work_t *work);

/** Fuse an absolute heading (BAM32) with its variance (mrad^2, > 0). @return as above. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_update_heading(lloc_ekf_fx_t *ekf, lloc_bam32_t heading_bam32,
                                                         lloc_q40_24_t var_mrad2, lloc_ekf_fx_rec_t *rec);

/** A fixed extractor's segment (lines_fx.h: var psi Q14.50 rad^2, cov Q24.40 rad mm, var rho
 * Q36.28 mm^2) as the EKF's measured line. @return LLOC_OK or LLOC_ERR_OVERFLOW (saturated). */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_line_from_segment(const lloc_fx_segment_t *seg, lloc_ekf_fx_line_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_EKF_FX_H */
