/* Pose EKF (paper §II); equations and differences from the paper in docs/ekf.md. */
#include "lineloc/ekf.h"

#include <string.h>

/* ---------------------------------------------------------------------------------------- */
/* configuration                                                                              */
/* ---------------------------------------------------------------------------------------- */

void lloc_ekf_cfg_default(lloc_ekf_cfg_t *cfg)
{
    cfg->predict_mode = LLOC_PREDICT_MIDPOINT;
    cfg->input_noise_delta = LLOC_R(0.01);      /* paper eq. 7 */
    cfg->q_floor_xy_m2_s = LLOC_R(1e-6);        /* (1 mm)^2 per second */
    cfg->q_floor_theta_rad2_s = LLOC_R(1e-6);   /* (1 mrad)^2 per second */
    cfg->heading_var_rad2 = LLOC_R(0.0265);     /* paper §III.B */
    cfg->gate_prob = LLOC_R(0.999);
    cfg->init_sigma_xy_m = LLOC_R(0.05);
    cfg->init_sigma_theta_rad = LLOC_R(0.05);
    cfg->odo_model = LLOC_ODO_DISTANCE;         /* docs/ekf.md, "Odometry noise" */
    cfg->wheel_var_m2_per_m = LLOC_R(1e-4);     /* (1 cm)^2 after 1 m of a wheel's travel */
    cfg->turn_var_rad2_per_rad = LLOC_R(1e-4);  /* (0.57 deg)^2 per radian turned */
    cfg->wheel_scale_sigma = LLOC_R(0.005);     /* 0.5 % per wheel: tyre wear, load, calibration */
    cfg->track_sigma = LLOC_R(0.01);            /* 1 %: the contact patches' effective track */
    cfg->map_model = LLOC_MAP_ERR_CONSIDER;
    cfg->lrf_bias_sigma_m = LLOC_R(0.01);       /* docs/ekf.md, "The LRF's bias per wall" */
}

static bool prv_in(lloc_real_t v, lloc_real_t lo, lloc_real_t hi)
{
    return v >= lo && v <= hi;  /* false for NaN */
}

lloc_status_t lloc_ekf_cfg_validate(const lloc_ekf_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (cfg->predict_mode != LLOC_PREDICT_EULER && cfg->predict_mode != LLOC_PREDICT_MIDPOINT) {
        bad = "ekf.predict_mode";
    } else if (!prv_in(cfg->input_noise_delta, LLOC_R(0.0), LLOC_R(1.0))) {
        bad = "ekf.input_noise_delta";
    } else if (!prv_in(cfg->q_floor_xy_m2_s, LLOC_R(0.0), LLOC_R(1.0))) {
        bad = "ekf.q_floor_xy_m2_s";
    } else if (!prv_in(cfg->q_floor_theta_rad2_s, LLOC_R(0.0), LLOC_R(1.0))) {
        bad = "ekf.q_floor_theta_rad2_s";
    } else if (!(cfg->heading_var_rad2 > LLOC_R(0.0) && cfg->heading_var_rad2 <= LLOC_R(10.0))) {
        bad = "ekf.heading_var_rad2";
    } else if (!prv_in(cfg->gate_prob, LLOC_R(0.5), LLOC_R(0.99999))) {
        bad = "ekf.gate_prob";
    } else if (!(cfg->init_sigma_xy_m > LLOC_R(0.0) && cfg->init_sigma_xy_m <= LLOC_R(100.0))) {
        bad = "ekf.init_sigma_xy_m";
    } else if (!(cfg->init_sigma_theta_rad > LLOC_R(0.0) && cfg->init_sigma_theta_rad <= LLOC_R(4.0))) {
        bad = "ekf.init_sigma_theta_rad";
    } else if (cfg->odo_model != LLOC_ODO_PAPER && cfg->odo_model != LLOC_ODO_DISTANCE) {
        bad = "ekf.odo_model";
    } else if (!prv_in(cfg->wheel_var_m2_per_m, LLOC_R(0.0), LLOC_R(0.1))) {
        bad = "ekf.wheel_var_m2_per_m";
    } else if (!prv_in(cfg->turn_var_rad2_per_rad, LLOC_R(0.0), LLOC_R(0.1))) {
        bad = "ekf.turn_var_rad2_per_rad";
    } else if (!prv_in(cfg->wheel_scale_sigma, LLOC_R(0.0), LLOC_R(0.2))) {
        bad = "ekf.wheel_scale_sigma";
    } else if (!prv_in(cfg->track_sigma, LLOC_R(0.0), LLOC_R(0.2))) {
        bad = "ekf.track_sigma";
    } else if (cfg->map_model != LLOC_MAP_ERR_NOISE && cfg->map_model != LLOC_MAP_ERR_CONSIDER) {
        bad = "ekf.map_model";
    } else if (!prv_in(cfg->lrf_bias_sigma_m, LLOC_R(0.0), LLOC_R(1.0))) {
        bad = "ekf.lrf_bias_sigma_m";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

/* erf(x) for 0 <= x <= 8 from its series of positive terms (no cancellation, full precision in
 * float and double): erf x = 2/sqrt(pi) exp(-x^2) sum_n 2^n x^(2n+1) / (1 3 5 ... (2n+1)).
 * Used once at init; it spares the images libm's erf (2.5 kB of flash on the Cortex-M). */
static lloc_real_t prv_erf(lloc_real_t x)
{
    const lloc_real_t x2 = x * x;
    lloc_real_t term = x;
    lloc_real_t sum = x;
    for (int n = 1; n < 400 && term > LLOC_EPS * sum; ++n) {
        term *= LLOC_R(2.0) * x2 / (lloc_real_t)(2 * n + 1);
        sum += term;
    }
    return LLOC_R(1.1283791670955125739) * LLOC_EXP(-x2) * sum;
}

lloc_real_t lloc_chi2_quantile(unsigned dof, lloc_real_t p)
{
    if (!(p > LLOC_R(0.0) && p < LLOC_R(1.0))) {
        return LLOC_R(0.0);
    }
    if (dof == 2u) {
        return -LLOC_R(2.0) * LLOC_LOG(LLOC_R(1.0) - p);  /* exponential with mean 2 */
    }
    if (dof != 1u) {
        return LLOC_R(0.0);
    }
    /* CDF_1(x) = erf(sqrt(x / 2)) is monotone: bisection, once at init, not in the cycle. */
    lloc_real_t lo = LLOC_R(0.0);
    lloc_real_t hi = LLOC_R(100.0);
    for (int i = 0; i < 60; ++i) {
        const lloc_real_t mid = LLOC_R(0.5) * (lo + hi);
        if (prv_erf(LLOC_SQRT(LLOC_R(0.5) * mid)) < p) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return LLOC_R(0.5) * (lo + hi);
}

/* ---------------------------------------------------------------------------------------- */
/* small matrix helpers                                                                       */
/* ---------------------------------------------------------------------------------------- */

static void prv_symmetrize(lloc_real_t P[LLOC_NX][LLOC_NX])
{
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = i + 1; j < LLOC_NX; ++j) {
            const lloc_real_t m = LLOC_R(0.5) * (P[i][j] + P[j][i]);
            P[i][j] = m;
            P[j][i] = m;
        }
    }
}

static bool prv_all_finite(const lloc_real_t *v, int n)
{
    for (int i = 0; i < n; ++i) {
        if (!lloc_isfinite(v[i])) {
            return false;
        }
    }
    return true;
}

/*
 * Numerics of the float build (eps 1.2e-7): a P whose entries are of order 50 cannot hold an
 * eigenvalue of 1e-8, so one update may not shrink an innovation variance by more than
 * 1 / PRV_R_FLOOR_REL (the measurement variance is floored at that fraction of the rest of S:
 * H P H^T plus the consider terms, prv_innovation_cov), and an
 * update whose P would fail a Cholesky test with a relative margin is refused (NOT_PD) rather
 * than leaving an indefinite P behind. Neither bites in normal operation (reductions ~1e-2).
 */
#define PRV_R_FLOOR_REL (LLOC_R(64.0) * LLOC_EPS)
#define PRV_PD_MARGIN_REL (LLOC_R(8.0) * LLOC_EPS)

/* LDL^T of a symmetric 3x3 (row-major): every pivot positive and above its margin of the diagonal. */
static bool prv_pd3(const lloc_real_t *P)
{
    const lloc_real_t d0 = P[0];
    if (!(d0 > LLOC_R(0.0))) {
        return false;
    }
    const lloc_real_t l10 = P[3] / d0;
    const lloc_real_t l20 = P[6] / d0;
    const lloc_real_t d1 = P[4] - l10 * P[3];
    if (!(d1 > PRV_PD_MARGIN_REL * P[4])) {
        return false;
    }
    const lloc_real_t l21 = (P[7] - l20 * P[3]) / d1;
    const lloc_real_t d2 = P[8] - l20 * P[6] - l21 * l21 * d1;
    return d2 > PRV_PD_MARGIN_REL * P[8];
}

/* ---------------------------------------------------------------------------------------- */
/* state                                                                                      */
/* ---------------------------------------------------------------------------------------- */

static void prv_anchor_copy(lloc_ekf_consider_t *cs, const lloc_map_anchor_t *anchor)
{
    cs->anchor_on = (anchor != NULL && anchor->on != 0u) ? 1u : 0u;
    if (cs->anchor_on != 0u) {
        cs->anchor_pose = anchor->pose;
        (void)memcpy(cs->anchor_P, anchor->P, sizeof cs->anchor_P);
    } else {
        (void)memset(&cs->anchor_pose, 0, sizeof cs->anchor_pose);
        (void)memset(cs->anchor_P, 0, sizeof cs->anchor_P);
    }
    (void)memset(cs->anchor_C, 0, sizeof cs->anchor_C);
}

static void prv_slots_free(lloc_ekf_consider_t *cs)
{
    (void)memset(cs->slot_C, 0, sizeof cs->slot_C);
    lloc_ekf_slots_reset(&cs->slots);
}

void lloc_ekf_consider_reset(lloc_ekf_t *ekf, const lloc_map_anchor_t *anchor)
{
    if (ekf == NULL) {
        return;
    }
    prv_slots_free(&ekf->cs);
    prv_anchor_copy(&ekf->cs, anchor);  /* odo_C is kept: the odometry did not change */
}

void lloc_ekf_consider_anchor(lloc_ekf_t *ekf, const lloc_map_anchor_t *anchor)
{
    if (ekf == NULL) {
        return;
    }
    prv_slots_free(&ekf->cs);
    prv_anchor_copy(&ekf->cs, anchor);
    if (ekf->cs.anchor_on == 0u) {
        return;
    }
    /* the map frame is defined by the pose the map was placed from: here, now */
    (void)memset(ekf->P, 0, sizeof ekf->P);
    ekf->P[LLOC_IX][LLOC_IX] = LLOC_EKF_ANCHOR_P_M2;
    ekf->P[LLOC_IY][LLOC_IY] = LLOC_EKF_ANCHOR_P_M2;
    ekf->P[LLOC_ITH][LLOC_ITH] = LLOC_EKF_ANCHOR_P_RAD2;
    (void)memset(ekf->cs.odo_C, 0, sizeof ekf->cs.odo_C);
}

/* J = d(world pose)/d(anchor error) at x: the map frame turned about the anchor point. */
static void prv_anchor_jacobian(const lloc_ekf_consider_t *cs, const lloc_real_t x[LLOC_NX],
                                lloc_real_t J[LLOC_NX][LLOC_NX])
{
    (void)memset(J, 0, sizeof(lloc_real_t) * LLOC_NX * LLOC_NX);
    J[0][0] = LLOC_R(1.0);
    J[1][1] = LLOC_R(1.0);
    J[2][2] = LLOC_R(1.0);
    J[0][2] = -(x[LLOC_IY] - cs->anchor_pose.y_m);
    J[1][2] = x[LLOC_IX] - cs->anchor_pose.x_m;
}

void lloc_ekf_world_cov(const lloc_ekf_t *ekf, lloc_real_t Pw[LLOC_NX][LLOC_NX])
{
    (void)memcpy(Pw, ekf->P, sizeof ekf->P);
    const lloc_ekf_consider_t *cs = &ekf->cs;
    if (cs->anchor_on == 0u) {
        return;
    }
    lloc_real_t J[LLOC_NX][LLOC_NX];
    prv_anchor_jacobian(cs, ekf->x, J);
    lloc_real_t JP[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int k = 0; k < LLOC_NX; ++k) {
                acc += J[i][k] * cs->anchor_P[k][j];
            }
            JP[i][j] = acc;
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = Pw[i][j];
            for (int k = 0; k < LLOC_NX; ++k) {
                acc += JP[i][k] * J[j][k] + J[i][k] * cs->anchor_C[j][k] + cs->anchor_C[i][k] * J[j][k];
            }
            Pw[i][j] = acc;
        }
    }
    prv_symmetrize(Pw);
}

/* Symmetric to PRV_SYM_TOL_REL of the larger diagonal and positive definite (LDL^T pivots). */
#define PRV_SYM_TOL_REL LLOC_R(1e-5)
static bool prv_p0_ok(const lloc_real_t *P0)
{
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = i + 1; j < LLOC_NX; ++j) {
            const lloc_real_t d = LLOC_FABS(P0[i * LLOC_NX + j] - P0[j * LLOC_NX + i]);
            const lloc_real_t di = LLOC_FABS(P0[i * LLOC_NX + i]);
            const lloc_real_t dj = LLOC_FABS(P0[j * LLOC_NX + j]);
            if (d > PRV_SYM_TOL_REL * (di > dj ? di : dj)) {
                return false;
            }
        }
    }
    return prv_pd3(P0);
}

lloc_status_t lloc_ekf_set_state(lloc_ekf_t *ekf, const lloc_pose_t *pose, const lloc_real_t *P0)
{
    if (ekf == NULL || ekf->cfg == NULL || pose == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_real_t xv[LLOC_NX] = {pose->x_m, pose->y_m, pose->theta_rad};
    if (!prv_all_finite(xv, LLOC_NX) || (P0 != NULL && !prv_all_finite(P0, LLOC_NX * LLOC_NX))) {
        return LLOC_ERR_NONFINITE;
    }
    if (P0 != NULL && !prv_p0_ok(P0)) {
        return LLOC_ERR_NOT_PD;
    }
    ekf->x[LLOC_IX] = xv[0];
    ekf->x[LLOC_IY] = xv[1];
    ekf->x[LLOC_ITH] = lloc_wrap_pi(xv[2]);
    if (P0 != NULL) {
        for (int i = 0; i < LLOC_NX; ++i) {
            for (int j = 0; j < LLOC_NX; ++j) {
                ekf->P[i][j] = P0[i * LLOC_NX + j];
            }
        }
        prv_symmetrize(ekf->P);
    } else {
        const lloc_real_t sxy = ekf->cfg->init_sigma_xy_m;
        const lloc_real_t sth = ekf->cfg->init_sigma_theta_rad;
        (void)memset(ekf->P, 0, sizeof ekf->P);
        ekf->P[LLOC_IX][LLOC_IX] = sxy * sxy;
        ekf->P[LLOC_IY][LLOC_IY] = sxy * sxy;
        ekf->P[LLOC_ITH][LLOC_ITH] = sth * sth;
    }
    /* a pose from outside: its error is independent of every consider parameter's; with an
     * anchored map the pose is taken as in its frame with this P (on the safe side) */
    prv_slots_free(&ekf->cs);
    (void)memset(ekf->cs.anchor_C, 0, sizeof ekf->cs.anchor_C);
    (void)memset(ekf->cs.odo_C, 0, sizeof ekf->cs.odo_C);
    return LLOC_OK;
}

lloc_status_t lloc_ekf_init(lloc_ekf_t *ekf, const lloc_ekf_cfg_t *cfg, lloc_real_t track_m,
                            const lloc_pose_t *pose0)
{
    if (ekf == NULL || cfg == NULL || pose0 == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_ekf_cfg_validate(cfg, NULL) != LLOC_OK || !(track_m > LLOC_R(0.0))) {
        return LLOC_ERR_RANGE;
    }
    (void)memset(ekf, 0, sizeof *ekf);
    ekf->cfg = cfg;
    ekf->track_m = track_m;
    ekf->gate_chi2_1 = lloc_chi2_quantile(1u, cfg->gate_prob);
    ekf->gate_chi2_2 = lloc_chi2_quantile(2u, cfg->gate_prob);
    return lloc_ekf_set_state(ekf, pose0, NULL);
}

void lloc_ekf_get_pose(const lloc_ekf_t *ekf, lloc_pose_t *pose)
{
    pose->x_m = ekf->x[LLOC_IX];
    pose->y_m = ekf->x[LLOC_IY];
    pose->theta_rad = ekf->x[LLOC_ITH];
}

/* ---------------------------------------------------------------------------------------- */
/* prediction (eqs. 1, 3-7)                                                                   */
/* ---------------------------------------------------------------------------------------- */

void lloc_ekf_motion(uint8_t mode, lloc_real_t track_m, const lloc_real_t x[LLOC_NX],
                     lloc_real_t d_left_m, lloc_real_t d_right_m, lloc_real_t x_out[LLOC_NX],
                     lloc_real_t A[LLOC_NX][LLOC_NX], lloc_real_t W[LLOC_NX][2])
{
    const lloc_real_t s = LLOC_R(0.5) * (d_left_m + d_right_m);
    const lloc_real_t dth = (d_right_m - d_left_m) / track_m;  /* CCW positive; eq. 1 has L-R */
    /* midpoint: heading half-way through the step; Euler (eq. 1): heading at its start */
    const lloc_real_t k = (mode == LLOC_PREDICT_MIDPOINT) ? LLOC_R(0.5) : LLOC_R(0.0);
    const lloc_real_t th = x[LLOC_ITH];
    const lloc_real_t thm = th + k * dth;
    const lloc_real_t c = LLOC_COS(thm);
    const lloc_real_t sn = LLOC_SIN(thm);

    if (A != NULL) {  /* eq. 5 */
        A[0][0] = LLOC_R(1.0); A[0][1] = LLOC_R(0.0); A[0][2] = -s * sn;
        A[1][0] = LLOC_R(0.0); A[1][1] = LLOC_R(1.0); A[1][2] = s * c;
        A[2][0] = LLOC_R(0.0); A[2][1] = LLOC_R(0.0); A[2][2] = LLOC_R(1.0);
    }
    if (W != NULL) {  /* eq. 6, written for the wheel inputs (dl, dr) instead of (v, w) */
        const lloc_real_t g = k * s / track_m;  /* d(thm)/d(dr) = k/L, times s */
        W[0][0] = LLOC_R(0.5) * c + g * sn;  W[0][1] = LLOC_R(0.5) * c - g * sn;
        W[1][0] = LLOC_R(0.5) * sn - g * c;  W[1][1] = LLOC_R(0.5) * sn + g * c;
        W[2][0] = -LLOC_R(1.0) / track_m;    W[2][1] = LLOC_R(1.0) / track_m;
    }
    x_out[LLOC_IX] = x[LLOC_IX] + s * c;
    x_out[LLOC_IY] = x[LLOC_IY] + s * sn;
    x_out[LLOC_ITH] = lloc_wrap_pi(th + dth);
}

/* g = df/d(dth) at a fixed s: how a heading change moves the state (turn noise, track error):
 * [-k s sin(thm), k s cos(thm), 1] = [k A[0][2], k A[1][2], 1] with A from lloc_ekf_motion. */
static void prv_turn_jacobian(uint8_t mode, lloc_real_t A[LLOC_NX][LLOC_NX], lloc_real_t g[LLOC_NX])
{
    const lloc_real_t k = (mode == LLOC_PREDICT_MIDPOINT) ? LLOC_R(0.5) : LLOC_R(0.0);
    g[LLOC_IX] = k * A[0][2];
    g[LLOC_IY] = k * A[1][2];
    g[LLOC_ITH] = LLOC_R(1.0);
}

/* C <- A C for a 3 x k cross-covariance (row stride ldc); A = I except A[0][2], A[1][2]. */
static void prv_xcov_predict(lloc_real_t *C, int ldc, int k, lloc_real_t A[LLOC_NX][LLOC_NX])
{
    for (int j = 0; j < k; ++j) {
        const lloc_real_t c2 = C[2 * ldc + j];
        C[j] += A[0][2] * c2;
        C[ldc + j] += A[1][2] * c2;
    }
}

/* The inputs' noise of one step (docs/ekf.md, "Odometry noise"): wheel variances ql, qr, the
 * turn variance qt, the systematic errors' Jacobian B (3x3) and their variances sig (3). */
static void prv_input_noise(const lloc_ekf_cfg_t *cfg, const lloc_odom_delta_t *d, lloc_real_t track_m,
                            lloc_real_t W[LLOC_NX][2], const lloc_real_t g[LLOC_NX], lloc_real_t q[3],
                            lloc_real_t B[LLOC_NX][3], lloc_real_t sig[3])
{
    const lloc_real_t dth = (d->d_right_m - d->d_left_m) / track_m;
    if (cfg->odo_model == LLOC_ODO_PAPER) {  /* eq. 7 as wheel-travel variances */
        q[0] = cfg->input_noise_delta * d->d_left_m * d->d_left_m;
        q[1] = cfg->input_noise_delta * d->d_right_m * d->d_right_m;
        q[2] = LLOC_R(0.0);
        (void)memset(B, 0, sizeof(lloc_real_t) * LLOC_NX * 3u);
        sig[0] = sig[1] = sig[2] = LLOC_R(0.0);
        return;
    }
    q[0] = cfg->wheel_var_m2_per_m * LLOC_FABS(d->d_left_m);
    q[1] = cfg->wheel_var_m2_per_m * LLOC_FABS(d->d_right_m);
    q[2] = cfg->turn_var_rad2_per_rad * LLOC_FABS(dth);
    /* true travel d_i (1 + e_i), true track L (1 + e_t): df/de = [W_l d_l, W_r d_r, -dth g] */
    for (int i = 0; i < LLOC_NX; ++i) {
        B[i][LLOC_ODO_C_SCALE_L] = W[i][0] * d->d_left_m;
        B[i][LLOC_ODO_C_SCALE_R] = W[i][1] * d->d_right_m;
        B[i][LLOC_ODO_C_TRACK] = -dth * g[i];
    }
    sig[LLOC_ODO_C_SCALE_L] = cfg->wheel_scale_sigma * cfg->wheel_scale_sigma;
    sig[LLOC_ODO_C_SCALE_R] = sig[LLOC_ODO_C_SCALE_L];
    sig[LLOC_ODO_C_TRACK] = cfg->track_sigma * cfg->track_sigma;
}

/* eq. 4 with the consider odometry errors c (cov(e, c) = C, cov(c) = diag(sig)):
 *   P' = A P A^T + A C B^T + B C^T A^T + B diag(sig) B^T + W Q W^T + g qt g^T,  C' = A C + B diag(sig) */
static void prv_propagate(lloc_real_t P[LLOC_NX][LLOC_NX], lloc_real_t A[LLOC_NX][LLOC_NX],
                          lloc_real_t W[LLOC_NX][2], const lloc_real_t g[LLOC_NX], const lloc_real_t q[3],
                          lloc_real_t B[LLOC_NX][3], const lloc_real_t sig[3],
                          lloc_real_t C[LLOC_NX][3], lloc_real_t Pn[LLOC_NX][LLOC_NX])
{
    lloc_real_t AP[LLOC_NX][LLOC_NX];
    lloc_real_t AC[LLOC_NX][3];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            lloc_real_t acc_c = LLOC_R(0.0);
            for (int m = 0; m < LLOC_NX; ++m) {
                acc += A[i][m] * P[m][j];
                acc_c += A[i][m] * C[m][j];
            }
            AP[i][j] = acc;
            AC[i][j] = acc_c;
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int m = 0; m < LLOC_NX; ++m) {
                acc += AP[i][m] * A[j][m];
                acc += AC[i][m] * B[j][m] + B[i][m] * AC[j][m] + B[i][m] * sig[m] * B[j][m];
            }
            Pn[i][j] = acc + W[i][0] * q[0] * W[j][0] + W[i][1] * q[1] * W[j][1] + g[i] * q[2] * g[j];
        }
    }
}

lloc_status_t lloc_ekf_predict(lloc_ekf_t *ekf, const lloc_odom_delta_t *d)
{
    if (ekf == NULL || ekf->cfg == NULL || d == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(d->d_left_m) || !lloc_isfinite(d->d_right_m) || !lloc_isfinite(d->dt_s)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (d->dt_s < LLOC_R(0.0)) {
        return LLOC_ERR_ARG;
    }
    const lloc_ekf_cfg_t *cfg = ekf->cfg;
    lloc_ekf_consider_t *cs = &ekf->cs;
    lloc_real_t A[LLOC_NX][LLOC_NX];
    lloc_real_t W[LLOC_NX][2];
    lloc_real_t xn[LLOC_NX];
    lloc_ekf_motion(cfg->predict_mode, ekf->track_m, ekf->x, d->d_left_m, d->d_right_m, xn, A, W);
    lloc_real_t g[LLOC_NX];
    prv_turn_jacobian(cfg->predict_mode, A, g);
    lloc_real_t q[3];
    lloc_real_t B[LLOC_NX][3];
    lloc_real_t sig[3];
    prv_input_noise(cfg, d, ekf->track_m, W, g, q, B, sig);

    lloc_real_t Pn[LLOC_NX][LLOC_NX];
    prv_propagate(ekf->P, A, W, g, q, B, sig, cs->odo_C, Pn);
    Pn[LLOC_IX][LLOC_IX] += cfg->q_floor_xy_m2_s * d->dt_s;
    Pn[LLOC_IY][LLOC_IY] += cfg->q_floor_xy_m2_s * d->dt_s;
    Pn[LLOC_ITH][LLOC_ITH] += cfg->q_floor_theta_rad2_s * d->dt_s;
    prv_symmetrize(Pn);

    if (!prv_all_finite(xn, LLOC_NX) || !prv_all_finite(&Pn[0][0], LLOC_NX * LLOC_NX)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    (void)memcpy(ekf->x, xn, sizeof xn);
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    /* consider cross-covariances: C <- A C (the map and its anchor do not move), and the odometry's
     * own errors C <- A C + B diag(sig) */
    prv_xcov_predict(&cs->odo_C[0][0], 3, 3, A);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < 3; ++j) {
            cs->odo_C[i][j] += B[i][j] * sig[j];
        }
    }
    if (cs->anchor_on != 0u) {
        prv_xcov_predict(&cs->anchor_C[0][0], 3, 3, A);
    }
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (cs->slots.map_idx[i] != LLOC_EKF_SLOT_FREE) {
            prv_xcov_predict(&cs->slot_C[i][0][0], 2, 2, A);
        }
    }
    ekf->stats.predicts++;
    return LLOC_OK;
}

lloc_status_t lloc_ekf_unseen_motion(lloc_ekf_t *ekf, lloc_real_t max_travel_m)
{
    if (ekf == NULL || ekf->cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(max_travel_m)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (max_travel_m < LLOC_R(0.0)) {
        return LLOC_ERR_ARG;
    }
    lloc_real_t W[LLOC_NX][2];
    lloc_real_t xn[LLOC_NX];
    lloc_ekf_motion(ekf->cfg->predict_mode, ekf->track_m, ekf->x, LLOC_R(0.0), LLOC_R(0.0), xn, NULL, W);
    const lloc_real_t q = max_travel_m * max_travel_m / LLOC_R(3.0);  /* uniform on [-b, b] */
    lloc_real_t Pn[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            Pn[i][j] = ekf->P[i][j] + q * (W[i][0] * W[j][0] + W[i][1] * W[j][1]);
        }
    }
    prv_symmetrize(Pn);
    if (!prv_all_finite(&Pn[0][0], LLOC_NX * LLOC_NX)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    return LLOC_OK;
}

/* ---------------------------------------------------------------------------------------- */
/* correction (eqs. 13-16), shared by both measurement kinds, with consider states            */
/* ---------------------------------------------------------------------------------------- */

static void prv_rec_init(lloc_ekf_rec_t *rec, uint8_t kind, uint8_t dim)
{
    (void)memset(rec, 0, sizeof *rec);
    rec->kind = kind;
    rec->dim = dim;
}

/* One consider block of an update: the cross-covariance C = cov(pose error, c) (3 x k, row stride
 * ldc), the parameters' own covariance Sig (k x k, row-major) and D = d(measurement)/d(c) (m x k). */
typedef struct {
    lloc_real_t *C;
    int ldc;
    const lloc_real_t *Sig;
    lloc_real_t D[2][3];
    int k;
} prv_blk_t;

/* What one update computes before the gate (m = 1 or 2). */
typedef struct {
    int m;
    lloc_real_t U[LLOC_NX][2];   /* cov(pose error, innovation) = P H^T + Z */
    lloc_real_t Z[LLOC_NX][2];   /* sum of C D^T over the blocks */
    lloc_real_t Rt[2][2];        /* total noise in the innovation: sum of D Sig D^T + R (floored) */
    lloc_real_t S[2][2];
    lloc_real_t Si[2][2];
} prv_terms_t;

/* Step 1: U, Z, Rt and S = H P H^T + H Z + Z^T H^T + D Sig D^T + R. The measurement variance is
 * floored (see PRV_R_FLOOR_REL) relative to the rest of S. */
static void prv_innovation_cov(const lloc_ekf_t *ekf, const lloc_real_t *H, const lloc_cov2_t *R,
                               const prv_blk_t *blk, int nb, prv_terms_t *t)
{
    const int m = t->m;
    (void)memset(t->Z, 0, sizeof t->Z);
    (void)memset(t->Rt, 0, sizeof t->Rt);
    for (int b = 0; b < nb; ++b) {
        const prv_blk_t *q = &blk[b];
        for (int a = 0; a < m; ++a) {
            for (int i = 0; i < LLOC_NX; ++i) {
                for (int j = 0; j < q->k; ++j) {
                    t->Z[i][a] += q->C[i * q->ldc + j] * q->D[a][j];
                }
            }
            for (int c = 0; c < m; ++c) {
                for (int i = 0; i < q->k; ++i) {
                    for (int j = 0; j < q->k; ++j) {
                        t->Rt[a][c] += q->D[a][i] * q->Sig[i * q->k + j] * q->D[c][j];
                    }
                }
            }
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int a = 0; a < m; ++a) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int j = 0; j < LLOC_NX; ++j) {
                acc += ekf->P[i][j] * H[a * LLOC_NX + j];
            }
            t->U[i][a] = acc + t->Z[i][a];
        }
    }
    (void)memset(t->S, 0, sizeof t->S);
    for (int a = 0; a < m; ++a) {
        for (int c = 0; c < m; ++c) {
            lloc_real_t hu = LLOC_R(0.0);  /* H U = H P H^T + H Z */
            lloc_real_t zh = LLOC_R(0.0);  /* Z^T H^T */
            for (int j = 0; j < LLOC_NX; ++j) {
                hu += H[a * LLOC_NX + j] * t->U[j][c];
                zh += t->Z[j][a] * H[c * LLOC_NX + j];
            }
            t->S[a][c] = hu + zh + t->Rt[a][c];
        }
    }
    const lloc_real_t r_diag[2] = {R->aa, R->bb};
    for (int a = 0; a < m; ++a) {
        const lloc_real_t floor = PRV_R_FLOOR_REL * t->S[a][a];
        const lloc_real_t r = r_diag[a] < floor ? floor : r_diag[a];
        t->S[a][a] += r;
        t->Rt[a][a] += r;
    }
    if (m == 2) {
        const lloc_real_t s01 = LLOC_R(0.5) * (t->S[0][1] + t->S[1][0]) + R->ab;
        t->S[0][1] = s01;
        t->S[1][0] = s01;
        t->Rt[0][1] += R->ab;
        t->Rt[1][0] = t->Rt[0][1];
    }
}

/* Step 2: S^-1 (S finite and positive definite, else the status). */
static lloc_status_t prv_invert(lloc_ekf_t *ekf, prv_terms_t *t)
{
    (void)memset(t->Si, 0, sizeof t->Si);
    if (t->m == 1) {
        if (!lloc_isfinite(t->S[0][0])) {
            ekf->stats.rejected_nonfinite++;
            return LLOC_ERR_NONFINITE;
        }
        if (!(t->S[0][0] > LLOC_R(0.0))) {
            ekf->stats.rejected_not_pd++;
            return LLOC_ERR_NOT_PD;
        }
        t->Si[0][0] = LLOC_R(1.0) / t->S[0][0];
        return LLOC_OK;
    }
    const lloc_real_t det = t->S[0][0] * t->S[1][1] - t->S[0][1] * t->S[1][0];
    if (!lloc_isfinite(det)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (!(t->S[0][0] > LLOC_R(0.0) && t->S[1][1] > LLOC_R(0.0) && det > LLOC_EPS * t->S[0][0] * t->S[1][1])) {
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    t->Si[0][0] = t->S[1][1] / det;
    t->Si[1][1] = t->S[0][0] / det;
    t->Si[0][1] = -t->S[0][1] / det;
    t->Si[1][0] = t->Si[0][1];
    return LLOC_OK;
}

/* Step 3: NIS = nu^T S^-1 nu against the gate. */
static lloc_status_t prv_gate(lloc_ekf_t *ekf, const prv_terms_t *t, const lloc_real_t nu[2], lloc_real_t gate,
                              lloc_ekf_rec_t *rec)
{
    lloc_real_t nis = LLOC_R(0.0);
    for (int a = 0; a < t->m; ++a) {
        for (int b = 0; b < t->m; ++b) {
            nis += nu[a] * t->Si[a][b] * nu[b];
        }
    }
    rec->nis = nis;
    rec->test_ratio = nis / gate;
    if (!lloc_isfinite(nis)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    return nis > gate ? LLOC_ERR_GATE : LLOC_OK;  /* a gated update is counted by the caller */
}

/* Step 4: K = U S^-1 and the generalized Joseph form, valid for any gain:
 *   P' = M P M^T - M Z K^T - K Z^T M^T + K Rt K^T,  M = I - K H. */
static void prv_joseph(const lloc_ekf_t *ekf, const lloc_real_t *H, const prv_terms_t *t,
                       lloc_real_t K[LLOC_NX][2], lloc_real_t M[LLOC_NX][LLOC_NX], lloc_real_t Pn[LLOC_NX][LLOC_NX])
{
    const int m = t->m;
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int b = 0; b < 2; ++b) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int a = 0; a < m; ++a) {
                acc += t->U[i][a] * t->Si[a][b];
            }
            K[i][b] = b < m ? acc : LLOC_R(0.0);
        }
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = (i == j) ? LLOC_R(1.0) : LLOC_R(0.0);
            for (int a = 0; a < m; ++a) {
                acc -= K[i][a] * H[a * LLOC_NX + j];
            }
            M[i][j] = acc;
        }
    }
    lloc_real_t MP[LLOC_NX][LLOC_NX];
    lloc_real_t MZ[LLOC_NX][2];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int l = 0; l < LLOC_NX; ++l) {
                acc += M[i][l] * ekf->P[l][j];
            }
            MP[i][j] = acc;
        }
        for (int a = 0; a < 2; ++a) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int l = 0; l < LLOC_NX; ++l) {
                acc += M[i][l] * t->Z[l][a];
            }
            MZ[i][a] = acc;
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int l = 0; l < LLOC_NX; ++l) {
                acc += MP[i][l] * M[j][l];
            }
            for (int a = 0; a < m; ++a) {
                acc -= MZ[i][a] * K[j][a] + K[i][a] * MZ[j][a];
                for (int b = 0; b < m; ++b) {
                    acc += K[i][a] * t->Rt[a][b] * K[j][b];
                }
            }
            Pn[i][j] = acc;
        }
    }
    prv_symmetrize(Pn);
}

/* C <- M C for a 3 x k cross-covariance (row stride ldc). */
static void prv_xcov_apply(lloc_real_t *C, int ldc, int k, lloc_real_t M[LLOC_NX][LLOC_NX])
{
    for (int j = 0; j < k; ++j) {
        const lloc_real_t c0 = C[j];
        const lloc_real_t c1 = C[ldc + j];
        const lloc_real_t c2 = C[2 * ldc + j];
        for (int i = 0; i < LLOC_NX; ++i) {
            C[i * ldc + j] = M[i][0] * c0 + M[i][1] * c1 + M[i][2] * c2;
        }
    }
}

/* Step 5, after the update is accepted: every cross-covariance C <- M C, and the blocks this
 * measurement depends on also C <- C - K D Sig. */
static void prv_consider_update(lloc_ekf_t *ekf, lloc_real_t K[LLOC_NX][2], lloc_real_t M[LLOC_NX][LLOC_NX],
                                int m, const prv_blk_t *blk, int nb)
{
    lloc_ekf_consider_t *cs = &ekf->cs;
    prv_xcov_apply(&cs->odo_C[0][0], 3, 3, M);
    if (cs->anchor_on != 0u) {
        prv_xcov_apply(&cs->anchor_C[0][0], 3, 3, M);
    }
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (cs->slots.map_idx[i] != LLOC_EKF_SLOT_FREE) {
            prv_xcov_apply(&cs->slot_C[i][0][0], 2, 2, M);
        }
    }
    for (int b = 0; b < nb; ++b) {
        const prv_blk_t *q = &blk[b];
        for (int j = 0; j < q->k; ++j) {
            for (int a = 0; a < m; ++a) {  /* (D Sig)[a][j] */
                lloc_real_t ds = LLOC_R(0.0);
                for (int l = 0; l < q->k; ++l) {
                    ds += q->D[a][l] * q->Sig[l * q->k + j];
                }
                for (int i = 0; i < LLOC_NX; ++i) {
                    q->C[i * q->ldc + j] -= K[i][a] * ds;
                }
            }
        }
    }
}

/*
 * Fuse a measurement of dimension m (1 or 2) with Jacobian H (m x 3), innovation nu, measurement
 * noise R and the consider blocks it depends on: S once, the gate, the gain, the Joseph form; the
 * state and the cross-covariances change only when everything passed.
 */
static lloc_status_t prv_fuse(lloc_ekf_t *ekf, int m, const lloc_real_t *H, /* m x 3, row-major */
                              const lloc_real_t nu[2], const lloc_cov2_t *R, lloc_real_t gate,
                              const prv_blk_t *blk, int nb, lloc_ekf_rec_t *rec)
{
    prv_terms_t t;
    t.m = m;
    prv_innovation_cov(ekf, H, R, blk, nb, &t);
    rec->S.aa = t.S[0][0];
    rec->S.ab = (m == 2) ? t.S[0][1] : LLOC_R(0.0);
    rec->S.bb = (m == 2) ? t.S[1][1] : LLOC_R(0.0);
    rec->innov[0] = nu[0];
    rec->innov[1] = (m == 2) ? nu[1] : LLOC_R(0.0);
    lloc_status_t st = prv_invert(ekf, &t);
    if (st == LLOC_OK) {
        st = prv_gate(ekf, &t, nu, gate, rec);
    }
    if (st != LLOC_OK) {
        return st;
    }
    lloc_real_t K[LLOC_NX][2];
    lloc_real_t M[LLOC_NX][LLOC_NX];
    lloc_real_t Pn[LLOC_NX][LLOC_NX];
    prv_joseph(ekf, H, &t, K, M, Pn);
    lloc_real_t xn[LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        xn[i] = ekf->x[i] + K[i][0] * nu[0] + (m == 2 ? K[i][1] * nu[1] : LLOC_R(0.0));
    }
    xn[LLOC_ITH] = lloc_wrap_pi(xn[LLOC_ITH]);
    if (!prv_all_finite(xn, LLOC_NX) || !prv_all_finite(&Pn[0][0], LLOC_NX * LLOC_NX)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (!prv_pd3(&Pn[0][0])) {  /* beyond what lloc_real_t can represent: keep the old, valid P */
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    (void)memcpy(ekf->x, xn, sizeof xn);
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    prv_consider_update(ekf, K, M, m, blk, nb);
    return LLOC_OK;
}

/* ---------------------------------------------------------------------------------------- */
/* line measurement                                                                           */
/* ---------------------------------------------------------------------------------------- */

/* The expected line, H = d(psi, rho)/d(x, y, theta) and J = d(psi, rho)/d(alpha, r). */
static void prv_line_expected(const lloc_real_t x[LLOC_NX], const lloc_nline_t *map_world, lloc_nline_t *out,
                              lloc_real_t H[2][LLOC_NX], lloc_real_t J[2][2])
{
    const lloc_real_t ca = LLOC_COS(map_world->angle_rad);
    const lloc_real_t sa = LLOC_SIN(map_world->angle_rad);
    lloc_real_t psi = map_world->angle_rad - x[LLOC_ITH];
    lloc_real_t rho = map_world->dist_m - x[LLOC_IX] * ca - x[LLOC_IY] * sa;
    /* d(rho)/d(alpha) = x sin(alpha) - y cos(alpha); d(rho)/d(r) = 1; d(psi)/d(alpha) = 1 */
    lloc_real_t jr_a = x[LLOC_IX] * sa - x[LLOC_IY] * ca;
    lloc_real_t sgn = LLOC_R(1.0);
    if (rho < LLOC_R(0.0)) {  /* the robot is on the other side: same line, flipped normal */
        sgn = -LLOC_R(1.0);
        rho = -rho;
        psi += LLOC_PI;
        jr_a = -jr_a;
    }
    out->angle_rad = lloc_wrap_pi(psi);
    out->dist_m = rho;
    /* map covariance carried through J = [[1, 0], [jr_a, sgn]] */
    const lloc_cov2_t *C = &map_world->cov;
    out->cov.aa = C->aa;
    out->cov.ab = jr_a * C->aa + sgn * C->ab;
    out->cov.bb = jr_a * jr_a * C->aa + LLOC_R(2.0) * jr_a * sgn * C->ab + C->bb;
    if (H != NULL) {
        H[0][0] = LLOC_R(0.0); H[0][1] = LLOC_R(0.0); H[0][2] = -LLOC_R(1.0);
        H[1][0] = -sgn * ca;   H[1][1] = -sgn * sa;   H[1][2] = LLOC_R(0.0);
    }
    if (J != NULL) {
        J[0][0] = LLOC_R(1.0); J[0][1] = LLOC_R(0.0);
        J[1][0] = jr_a;        J[1][1] = sgn;
    }
}

void lloc_ekf_line_expected(const lloc_real_t x[LLOC_NX], const lloc_nline_t *map_world,
                            lloc_nline_t *out, lloc_real_t H[2][LLOC_NX])
{
    prv_line_expected(x, map_world, out, H, NULL);
}

/* Checks shared by both line updates; on failure the counter grows and the status is returned. */
static lloc_status_t prv_line_inputs_ok(lloc_ekf_t *ekf, const lloc_nline_t *meas, const lloc_nline_t *map_line)
{
    if (!lloc_isfinite(meas->angle_rad) || !lloc_isfinite(meas->dist_m) || !lloc_cov2_finite(&meas->cov) ||
        !lloc_isfinite(map_line->angle_rad) || !lloc_isfinite(map_line->dist_m) ||
        !lloc_cov2_finite(&map_line->cov)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (!lloc_cov2_is_psd(&meas->cov) || !lloc_cov2_is_psd(&map_line->cov)) {
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    return LLOC_OK;
}

/* The innovation of a measured line against the expected one e. A measured line near the robot
 * may come with the opposite normal (rho ~ 0): it is expressed with the normal nearest the
 * expected one, (psi + pi, -rho), before differencing; *zab is its cross term in that form. */
static void prv_line_innovation(const lloc_nline_t *meas, const lloc_nline_t *e, lloc_real_t nu[2], lloc_real_t *zab)
{
    lloc_real_t zpsi = meas->angle_rad;
    lloc_real_t zrho = meas->dist_m;
    *zab = meas->cov.ab;
    if (LLOC_FABS(lloc_wrap_pi(zpsi - e->angle_rad)) > LLOC_R(0.5) * LLOC_PI) {
        zpsi += LLOC_PI;
        zrho = -zrho;
        *zab = -*zab;
    }
    nu[0] = lloc_wrap_pi(zpsi - e->angle_rad);
    nu[1] = zrho - e->dist_m;
}

static void prv_count_line(lloc_ekf_t *ekf, lloc_status_t st)
{
    if (st == LLOC_OK) {
        ekf->stats.line_fused++;
    } else if (st == LLOC_ERR_GATE) {
        ekf->stats.line_gated++;
    }
}

lloc_status_t lloc_ekf_update_line(lloc_ekf_t *ekf, const lloc_nline_t *meas_robot,
                                   const lloc_nline_t *map_world, lloc_ekf_rec_t *rec)
{
    lloc_ekf_rec_t local;
    if (rec == NULL) {
        rec = &local;
    }
    prv_rec_init(rec, LLOC_MEAS_LINE, 2u);
    if (ekf == NULL || ekf->cfg == NULL || meas_robot == NULL || map_world == NULL) {
        rec->result = (int16_t)LLOC_ERR_ARG;
        return LLOC_ERR_ARG;
    }
    lloc_status_t st = prv_line_inputs_ok(ekf, meas_robot, map_world);
    if (st == LLOC_OK) {
        lloc_nline_t e;
        lloc_real_t H[2][LLOC_NX];
        prv_line_expected(ekf->x, map_world, &e, H, NULL);
        lloc_real_t nu[2];
        lloc_real_t zab;
        prv_line_innovation(meas_robot, &e, nu, &zab);
        /* the map line's covariance as fresh noise: R = R_z + J Sigma_map J^T */
        const lloc_cov2_t R = {meas_robot->cov.aa + e.cov.aa, zab + e.cov.ab, meas_robot->cov.bb + e.cov.bb};
        st = prv_fuse(ekf, 2, &H[0][0], nu, &R, ekf->gate_chi2_2, NULL, 0, rec);
        prv_count_line(ekf, st);
    }
    rec->result = (int16_t)st;
    return st;
}

/* The consider block of map line idx: its own error (slot, or the zero cross-covariance `fresh` of
 * a line never fused). With an anchored map the state is the pose in its frame: the anchor does
 * not enter a line update. */
static void prv_line_block(lloc_ekf_t *ekf, const lloc_map_t *map, uint16_t idx, lloc_real_t J[2][2], int slot,
                           lloc_real_t fresh[LLOC_NX][2], lloc_real_t Sig[4], prv_blk_t *blk)
{
    lloc_ekf_consider_t *cs = &ekf->cs;  /* the block points into it; written only on success */
    const lloc_cov2_t *c = &lloc_map_lines(map)[idx].line.cov;
    /* the LRF's bias as this wall sees it travels with the wall's error (docs/ekf.md §3.1: a map
     * built by the same LRF from elsewhere saw a different part of the bias, so it applies there too) */
    const lloc_real_t vb = ekf->cfg->lrf_bias_sigma_m * ekf->cfg->lrf_bias_sigma_m;
    Sig[0] = c->aa;
    Sig[1] = c->ab;
    Sig[2] = c->ab;
    Sig[3] = c->bb + vb;
    (void)memset(blk, 0, sizeof *blk);
    blk->C = slot >= 0 ? &cs->slot_C[slot][0][0] : &fresh[0][0];
    blk->ldc = 2;
    blk->Sig = Sig;
    blk->k = 2;
    for (int a = 0; a < 2; ++a) {  /* D = d(psi, rho)/d(alpha, r) of the line's own error */
        blk->D[a][0] = J[a][0];
        blk->D[a][1] = J[a][1];
    }
}

lloc_status_t lloc_ekf_update_map_line(lloc_ekf_t *ekf, const lloc_nline_t *meas_robot, const lloc_map_t *map,
                                       uint16_t map_idx, lloc_ekf_rec_t *rec)
{
    lloc_ekf_rec_t local;
    if (rec == NULL) {
        rec = &local;
    }
    prv_rec_init(rec, LLOC_MEAS_LINE, 2u);
    if (ekf == NULL || ekf->cfg == NULL || meas_robot == NULL || map == NULL || map_idx >= map->n) {
        rec->result = (int16_t)LLOC_ERR_ARG;
        return LLOC_ERR_ARG;
    }
    const lloc_nline_t *ml = &lloc_map_lines(map)[map_idx].line;
    if (ekf->cfg->map_model == LLOC_MAP_ERR_NOISE) {
        return lloc_ekf_update_line(ekf, meas_robot, ml, rec);  /* the line's own covariance as noise */
    }
    lloc_status_t st = prv_line_inputs_ok(ekf, meas_robot, ml);
    if (st == LLOC_OK) {
        lloc_nline_t e;
        lloc_real_t H[2][LLOC_NX];
        lloc_real_t J[2][2];
        prv_line_expected(ekf->x, ml, &e, H, J);
        lloc_real_t nu[2];
        lloc_real_t zab;
        prv_line_innovation(meas_robot, &e, nu, &zab);
        const lloc_cov2_t R = {meas_robot->cov.aa, zab, meas_robot->cov.bb};
        const int slot = lloc_ekf_slots_find(&ekf->cs.slots, map_idx);
        lloc_real_t fresh[LLOC_NX][2] = {{0}};
        lloc_real_t Sig[4];
        prv_blk_t blk;
        prv_line_block(ekf, map, map_idx, J, slot, fresh, Sig, &blk);
        st = prv_fuse(ekf, 2, &H[0][0], nu, &R, ekf->gate_chi2_2, &blk, 1, rec);
        if (st == LLOC_OK) {
            const int s = lloc_ekf_slots_commit(&ekf->cs.slots, map_idx, slot, &ekf->stats.consider_evicted);
            if (slot < 0) {
                (void)memcpy(ekf->cs.slot_C[s], fresh, sizeof fresh);
            }
        }
        prv_count_line(ekf, st);
    }
    rec->result = (int16_t)st;
    return st;
}

/* ---------------------------------------------------------------------------------------- */
/* heading measurement (the camera)                                                           */
/* ---------------------------------------------------------------------------------------- */

lloc_status_t lloc_ekf_update_heading(lloc_ekf_t *ekf, lloc_real_t heading_rad, lloc_real_t var_rad2,
                                      lloc_ekf_rec_t *rec)
{
    lloc_ekf_rec_t local;
    if (rec == NULL) {
        rec = &local;
    }
    prv_rec_init(rec, LLOC_MEAS_HEADING, 1u);
    if (ekf == NULL || ekf->cfg == NULL) {
        rec->result = (int16_t)LLOC_ERR_ARG;
        return LLOC_ERR_ARG;
    }
    lloc_status_t st;
    if (!lloc_isfinite(heading_rad) || !lloc_isfinite(var_rad2)) {
        ekf->stats.rejected_nonfinite++;
        st = LLOC_ERR_NONFINITE;
    } else if (!(var_rad2 > LLOC_R(0.0))) {
        ekf->stats.rejected_not_pd++;
        st = LLOC_ERR_NOT_PD;
    } else {
        const lloc_real_t H[2][LLOC_NX] = {{LLOC_R(0.0), LLOC_R(0.0), LLOC_R(1.0)}, {0}};
        const lloc_real_t nu[2] = {lloc_wrap_pi(heading_rad - ekf->x[LLOC_ITH]), LLOC_R(0.0)};
        const lloc_cov2_t R = {var_rad2, LLOC_R(0.0), LLOC_R(0.0)};
        /* the camera sees the world's heading: in an anchored map's frame that is theta plus the
         * anchor's heading error, D = [0 0 1] on the anchor (docs/ekf.md §3.1) */
        prv_blk_t blk;
        (void)memset(&blk, 0, sizeof blk);
        blk.C = &ekf->cs.anchor_C[0][0];
        blk.ldc = 3;
        blk.Sig = &ekf->cs.anchor_P[0][0];
        blk.k = 3;
        blk.D[0][2] = LLOC_R(1.0);
        st = prv_fuse(ekf, 1, &H[0][0], nu, &R, ekf->gate_chi2_1, &blk, ekf->cs.anchor_on != 0u ? 1 : 0, rec);
        if (st == LLOC_OK) {
            ekf->stats.heading_fused++;
        } else if (st == LLOC_ERR_GATE) {
            ekf->stats.heading_gated++;
        }
    }
    rec->result = (int16_t)st;
    return st;
}
