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
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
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
        if (LLOC_ERF(LLOC_SQRT(LLOC_R(0.5) * mid)) < p) {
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

static bool prv_cov2_finite(const lloc_cov2_t *c)
{
    return lloc_isfinite(c->aa) && lloc_isfinite(c->ab) && lloc_isfinite(c->bb);
}

/*
 * Numerics of the float build (eps 1.2e-7): a P whose entries are of order 50 cannot hold an
 * eigenvalue of 1e-8, so one update may not shrink an innovation variance by more than
 * 1 / PRV_R_FLOOR_REL (the measurement variance is floored at that fraction of H P H^T), and an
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

/* Positive semi-definite 2x2 (a zero map covariance is allowed). */
static bool prv_cov2_psd(const lloc_cov2_t *c)
{
    return c->aa >= LLOC_R(0.0) && c->bb >= LLOC_R(0.0) && c->aa * c->bb - c->ab * c->ab >= -LLOC_EPS * c->aa * c->bb;
}

/* ---------------------------------------------------------------------------------------- */
/* state                                                                                      */
/* ---------------------------------------------------------------------------------------- */

lloc_status_t lloc_ekf_set_state(lloc_ekf_t *ekf, const lloc_pose_t *pose, const lloc_real_t *P0)
{
    if (ekf == NULL || ekf->cfg == NULL || pose == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_real_t xv[LLOC_NX] = {pose->x_m, pose->y_m, pose->theta_rad};
    if (!prv_all_finite(xv, LLOC_NX) || (P0 != NULL && !prv_all_finite(P0, LLOC_NX * LLOC_NX))) {
        return LLOC_ERR_NONFINITE;
    }
    if (P0 != NULL) {
        /* Diagonal must be positive and the matrix symmetric enough to mean something. */
        for (int i = 0; i < LLOC_NX; ++i) {
            if (!(P0[i * LLOC_NX + i] > LLOC_R(0.0))) {
                return LLOC_ERR_NOT_PD;
            }
        }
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
        memset(ekf->P, 0, sizeof ekf->P);
        ekf->P[LLOC_IX][LLOC_IX] = sxy * sxy;
        ekf->P[LLOC_IY][LLOC_IY] = sxy * sxy;
        ekf->P[LLOC_ITH][LLOC_ITH] = sth * sth;
    }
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
    memset(ekf, 0, sizeof *ekf);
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
    lloc_real_t A[LLOC_NX][LLOC_NX];
    lloc_real_t W[LLOC_NX][2];
    lloc_real_t xn[LLOC_NX];
    lloc_ekf_motion(cfg->predict_mode, ekf->track_m, ekf->x, d->d_left_m, d->d_right_m, xn, A, W);

    /* eq. 7 as wheel-travel variances: var(d_i) = delta * d_i^2 */
    const lloc_real_t ql = cfg->input_noise_delta * d->d_left_m * d->d_left_m;
    const lloc_real_t qr = cfg->input_noise_delta * d->d_right_m * d->d_right_m;

    /* eq. 4: P = A P A^T + W Q W^T (+ floor) */
    lloc_real_t AP[LLOC_NX][LLOC_NX];
    lloc_real_t Pn[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int m = 0; m < LLOC_NX; ++m) {
                acc += A[i][m] * ekf->P[m][j];
            }
            AP[i][j] = acc;
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int m = 0; m < LLOC_NX; ++m) {
                acc += AP[i][m] * A[j][m];
            }
            Pn[i][j] = acc + W[i][0] * ql * W[j][0] + W[i][1] * qr * W[j][1];
        }
    }
    Pn[LLOC_IX][LLOC_IX] += cfg->q_floor_xy_m2_s * d->dt_s;
    Pn[LLOC_IY][LLOC_IY] += cfg->q_floor_xy_m2_s * d->dt_s;
    Pn[LLOC_ITH][LLOC_ITH] += cfg->q_floor_theta_rad2_s * d->dt_s;
    prv_symmetrize(Pn);

    if (!prv_all_finite(xn, LLOC_NX) || !prv_all_finite(&Pn[0][0], LLOC_NX * LLOC_NX)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    memcpy(ekf->x, xn, sizeof xn);
    memcpy(ekf->P, Pn, sizeof Pn);
    ekf->stats.predicts++;
    return LLOC_OK;
}

/* ---------------------------------------------------------------------------------------- */
/* correction (eqs. 13-16), shared by both measurement kinds                                  */
/* ---------------------------------------------------------------------------------------- */

static void prv_rec_init(lloc_ekf_rec_t *rec, uint8_t kind, uint8_t dim)
{
    memset(rec, 0, sizeof *rec);
    rec->kind = kind;
    rec->dim = dim;
}

/*
 * Fuse a measurement of dimension m (1 or 2) with Jacobian H (m x 3), innovation nu and total
 * measurement covariance R (measurement + map). Computes S once, gates, then Joseph form:
 *   K = P H^T S^-1,  x += K nu,  P = (I - K H) P (I - K H)^T + K R K^T
 */
static lloc_status_t prv_fuse(lloc_ekf_t *ekf, int m, const lloc_real_t *H, /* m x 3, row-major */
                              const lloc_real_t nu[2], const lloc_cov2_t *R, lloc_real_t gate,
                              lloc_ekf_rec_t *rec)
{
    lloc_real_t PHt[LLOC_NX][2] = {{0}};
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int k = 0; k < m; ++k) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int j = 0; j < LLOC_NX; ++j) {
                acc += ekf->P[i][j] * H[k * LLOC_NX + j];
            }
            PHt[i][k] = acc;
        }
    }
    lloc_real_t S[2][2] = {{0}};
    for (int a = 0; a < m; ++a) {
        for (int b = 0; b < m; ++b) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int j = 0; j < LLOC_NX; ++j) {
                acc += H[a * LLOC_NX + j] * PHt[j][b];
            }
            S[a][b] = acc;
        }
    }
    /* the measurement variance, floored (see PRV_R_FLOOR_REL); a larger diagonal keeps R PSD */
    lloc_cov2_t Rf = *R;
    if (Rf.aa < PRV_R_FLOOR_REL * S[0][0]) {
        Rf.aa = PRV_R_FLOOR_REL * S[0][0];
    }
    if (m == 2 && Rf.bb < PRV_R_FLOOR_REL * S[1][1]) {
        Rf.bb = PRV_R_FLOOR_REL * S[1][1];
    }
    R = &Rf;
    S[0][0] += R->aa;
    if (m == 2) {
        const lloc_real_t s01 = LLOC_R(0.5) * (S[0][1] + S[1][0]) + R->ab;
        S[0][1] = s01;
        S[1][0] = s01;
        S[1][1] += R->bb;
    }
    rec->S.aa = S[0][0];
    rec->S.ab = (m == 2) ? S[0][1] : LLOC_R(0.0);
    rec->S.bb = (m == 2) ? S[1][1] : LLOC_R(0.0);
    rec->innov[0] = nu[0];
    rec->innov[1] = (m == 2) ? nu[1] : LLOC_R(0.0);

    /* S^-1 */
    lloc_real_t Si[2][2] = {{0}};
    if (m == 1) {
        if (!lloc_isfinite(S[0][0])) {
            ekf->stats.rejected_nonfinite++;
            return LLOC_ERR_NONFINITE;
        }
        if (!(S[0][0] > LLOC_R(0.0))) {
            ekf->stats.rejected_not_pd++;
            return LLOC_ERR_NOT_PD;
        }
        Si[0][0] = LLOC_R(1.0) / S[0][0];
    } else {
        const lloc_real_t det = S[0][0] * S[1][1] - S[0][1] * S[1][0];
        if (!lloc_isfinite(det)) {
            ekf->stats.rejected_nonfinite++;
            return LLOC_ERR_NONFINITE;
        }
        if (!(S[0][0] > LLOC_R(0.0) && S[1][1] > LLOC_R(0.0) &&
              det > LLOC_EPS * S[0][0] * S[1][1])) {
            ekf->stats.rejected_not_pd++;
            return LLOC_ERR_NOT_PD;
        }
        Si[0][0] = S[1][1] / det;
        Si[1][1] = S[0][0] / det;
        Si[0][1] = -S[0][1] / det;
        Si[1][0] = Si[0][1];
    }

    /* NIS and the gate */
    lloc_real_t nis = LLOC_R(0.0);
    for (int a = 0; a < m; ++a) {
        for (int b = 0; b < m; ++b) {
            nis += nu[a] * Si[a][b] * nu[b];
        }
    }
    rec->nis = nis;
    rec->test_ratio = nis / gate;
    if (!lloc_isfinite(nis)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (nis > gate) {
        return LLOC_ERR_GATE;  /* counted by the caller, which knows the kind */
    }

    /* K = P H^T S^-1 (3 x m) */
    lloc_real_t K[LLOC_NX][2] = {{0}};
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int b = 0; b < m; ++b) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int a = 0; a < m; ++a) {
                acc += PHt[i][a] * Si[a][b];
            }
            K[i][b] = acc;
        }
    }
    lloc_real_t xn[LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        lloc_real_t acc = ekf->x[i];
        for (int a = 0; a < m; ++a) {
            acc += K[i][a] * nu[a];
        }
        xn[i] = acc;
    }
    xn[LLOC_ITH] = lloc_wrap_pi(xn[LLOC_ITH]);

    /* Joseph form */
    lloc_real_t IKH[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = (i == j) ? LLOC_R(1.0) : LLOC_R(0.0);
            for (int a = 0; a < m; ++a) {
                acc -= K[i][a] * H[a * LLOC_NX + j];
            }
            IKH[i][j] = acc;
        }
    }
    lloc_real_t T[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int l = 0; l < LLOC_NX; ++l) {
                acc += IKH[i][l] * ekf->P[l][j];
            }
            T[i][j] = acc;
        }
    }
    const lloc_real_t Rm[2][2] = {{R->aa, R->ab}, {R->ab, R->bb}};
    lloc_real_t Pn[LLOC_NX][LLOC_NX];
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_real_t acc = LLOC_R(0.0);
            for (int l = 0; l < LLOC_NX; ++l) {
                acc += T[i][l] * IKH[j][l];
            }
            for (int a = 0; a < m; ++a) {
                for (int b = 0; b < m; ++b) {
                    acc += K[i][a] * Rm[a][b] * K[j][b];
                }
            }
            Pn[i][j] = acc;
        }
    }
    prv_symmetrize(Pn);
    if (!prv_all_finite(xn, LLOC_NX) || !prv_all_finite(&Pn[0][0], LLOC_NX * LLOC_NX)) {
        ekf->stats.rejected_nonfinite++;
        return LLOC_ERR_NONFINITE;
    }
    if (!prv_pd3(&Pn[0][0])) {  /* beyond what lloc_real_t can represent: keep the old, valid P */
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    memcpy(ekf->x, xn, sizeof xn);
    memcpy(ekf->P, Pn, sizeof Pn);
    return LLOC_OK;
}

/* ---------------------------------------------------------------------------------------- */
/* line measurement                                                                           */
/* ---------------------------------------------------------------------------------------- */

void lloc_ekf_line_expected(const lloc_real_t x[LLOC_NX], const lloc_nline_t *map_world,
                            lloc_nline_t *out, lloc_real_t H[2][LLOC_NX])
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
    lloc_status_t st;
    if (!lloc_isfinite(meas_robot->angle_rad) || !lloc_isfinite(meas_robot->dist_m) ||
        !prv_cov2_finite(&meas_robot->cov) || !lloc_isfinite(map_world->angle_rad) ||
        !lloc_isfinite(map_world->dist_m) || !prv_cov2_finite(&map_world->cov)) {
        ekf->stats.rejected_nonfinite++;
        st = LLOC_ERR_NONFINITE;
    } else if (!prv_cov2_psd(&meas_robot->cov) || !prv_cov2_psd(&map_world->cov)) {
        ekf->stats.rejected_not_pd++;
        st = LLOC_ERR_NOT_PD;
    } else {
        lloc_nline_t e;
        lloc_real_t H[2][LLOC_NX];
        lloc_ekf_line_expected(ekf->x, map_world, &e, H);
        /* A measured line near the robot may come with the opposite normal (rho ~ 0): express
         * it with the normal nearest the expected one, (psi + pi, -rho), before differencing. */
        lloc_real_t zpsi = meas_robot->angle_rad;
        lloc_real_t zrho = meas_robot->dist_m;
        lloc_real_t zab = meas_robot->cov.ab;
        if (LLOC_FABS(lloc_wrap_pi(zpsi - e.angle_rad)) > LLOC_R(0.5) * LLOC_PI) {
            zpsi += LLOC_PI;
            zrho = -zrho;
            zab = -zab;
        }
        const lloc_real_t nu[2] = {lloc_wrap_pi(zpsi - e.angle_rad), zrho - e.dist_m};
        const lloc_cov2_t R = {meas_robot->cov.aa + e.cov.aa, zab + e.cov.ab,
                               meas_robot->cov.bb + e.cov.bb};
        st = prv_fuse(ekf, 2, &H[0][0], nu, &R, ekf->gate_chi2_2, rec);
        if (st == LLOC_OK) {
            ekf->stats.line_fused++;
        } else if (st == LLOC_ERR_GATE) {
            ekf->stats.line_gated++;
        }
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
        st = prv_fuse(ekf, 1, &H[0][0], nu, &R, ekf->gate_chi2_1, rec);
        if (st == LLOC_OK) {
            ekf->stats.heading_fused++;
        } else if (st == LLOC_ERR_GATE) {
            ekf->stats.heading_gated++;
        }
    }
    rec->result = (int16_t)st;
    return st;
}
