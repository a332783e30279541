/* EKF core: Jacobians against central finite differences, prediction, line and heading
 * updates (wrap, opposite normals, map covariance), NIS gating, rejection of non-finite and
 * non-PD input, a long random robustness run, configuration validation.
 *
 * The unit tests use the float build: finite-difference tolerances are a truncation term plus
 * a bound on the float rounding of the function values (FD_ROUND_ULPS ulps of their magnitude,
 * divided by the step actually taken, measured in double from the float inputs). */
#include "test_util.h"

#include <float.h>
#include <string.h>

#include "lineloc/config.h"
#include "lineloc/ekf.h"

#define PI_D 3.14159265358979323846
#define DEG_D (PI_D / 180.0)

/* finite differences */
#define FD_STEP_M 1e-2           /* state x, y step, metres */
#define FD_STEP_RAD 1e-2         /* state theta / map alpha step, radians */
#define FD_STEP_WHEEL_M 5e-3     /* wheel travel step, metres */
#define FD_ROUND_ULPS 8.0        /* rounding of one float function value, in ulps of its magnitude */
#define TOL_FD_TRUNC 1e-5        /* truncation floor, in the derivative's units */

/* state and covariance comparisons (float build) */
#define TOL_POS_M 1e-5
#define TOL_ANG_RAD 2e-6
#define TOL_P_ABS 1e-9           /* m^2, m rad, rad^2 for P entries of order 1e-3 */
#define TOL_P_REL 1e-5           /* relative, for P entries compared between two float runs */
#define TOL_COV_REL 2e-3         /* map covariance propagation against FD, relative to its trace */
#define TOL_CHI2 2e-3            /* chi-square quantiles, absolute */
#define TOL_NIS_REL 1e-4
#define TOL_CFG 1e-7             /* a float config value against its decimal literal, relative ~1 ulp */

static double prv_wrap_d(double a)
{
    a = fmod(a + PI_D, 2.0 * PI_D);
    if (a <= 0.0) {
        a += 2.0 * PI_D;
    }
    return a - PI_D;
}

/* Default cfg, given mode; a fresh filter at pose with a diagonal P. */
static void prv_make(lloc_ekf_t *ekf, const lloc_ekf_cfg_t *cfg, double x, double y, double th,
                     double pxx, double pyy, double pth)
{
    const lloc_pose_t p = {LLOC_R(x), LLOC_R(y), LLOC_R(th)};
    assert_int_equal(lloc_ekf_init(ekf, cfg, LLOC_R(0.6), &p), LLOC_OK);
    const lloc_real_t P0[9] = {LLOC_R(pxx), 0, 0, 0, LLOC_R(pyy), 0, 0, 0, LLOC_R(pth)};
    assert_int_equal(lloc_ekf_set_state(ekf, &p, P0), LLOC_OK);
}

/* Cholesky in double: true when every pivot is > 0 (Sylvester's criterion). */
/* P: row-major 3x3 (a flat pointer: C11 refuses const on a 2-D array parameter) */
static bool prv_pd(const lloc_real_t *P)
{
    double L[3][3] = {{0}};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j <= i; ++j) {
            double s = (double)P[i * 3 + j];
            for (int k = 0; k < j; ++k) {
                s -= L[i][k] * L[j][k];
            }
            if (i == j) {
                if (!(s > 0.0)) {
                    return false;
                }
                L[i][i] = sqrt(s);
            } else {
                L[i][j] = s / L[j][j];
            }
        }
    }
    return true;
}

static double prv_fd_tol(double magnitude, double step)
{
    return TOL_FD_TRUNC + FD_ROUND_ULPS * (double)LLOC_EPS * magnitude / step;
}

/* ---------------------------------------------------------------------------------------- */
/* 1. Jacobians                                                                              */
/* ---------------------------------------------------------------------------------------- */

static double prv_random_theta(lloc_rng_t *rng)
{
    const double u = lloc_rng_uniform(rng);
    if (u < 0.15) {
        return PI_D - lloc_rng_range(rng, 0.0, 0.02);   /* just below +pi */
    }
    if (u < 0.3) {
        return -PI_D + lloc_rng_range(rng, 1e-6, 0.02); /* just above -pi */
    }
    return lloc_rng_range(rng, -PI_D, PI_D);
}

static void prv_check_motion_jacobians(uint8_t mode, uint64_t seed, int n)
{
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    for (int it = 0; it < n; ++it) {
        const lloc_real_t track = LLOC_R(lloc_rng_range(&rng, 0.4, 1.0));
        const lloc_real_t x[3] = {LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  lloc_wrap_pi(LLOC_R(prv_random_theta(&rng)))};
        const lloc_real_t u[2] = {LLOC_R(lloc_rng_range(&rng, -0.05, 0.05)),
                                  LLOC_R(lloc_rng_range(&rng, -0.05, 0.05))};
        lloc_real_t f0[3], A[3][3], W[3][2];
        lloc_ekf_motion(mode, track, x, u[0], u[1], f0, A, W);
        const double mag[3] = {fabs((double)x[0]) + 0.1, fabs((double)x[1]) + 0.1, PI_D};

        /* A = df/dx */
        for (int j = 0; j < 3; ++j) {
            lloc_real_t xp[3], xm[3], fp[3], fm[3];
            memcpy(xp, x, sizeof xp);
            memcpy(xm, x, sizeof xm);
            const lloc_real_t h = (j == 2) ? LLOC_R(FD_STEP_RAD) : LLOC_R(FD_STEP_M);
            xp[j] += h;
            xm[j] -= h;
            if (j == 2) {
                xp[2] = lloc_wrap_pi(xp[2]);
                xm[2] = lloc_wrap_pi(xm[2]);
            }
            lloc_ekf_motion(mode, track, xp, u[0], u[1], fp, NULL, NULL);
            lloc_ekf_motion(mode, track, xm, u[0], u[1], fm, NULL, NULL);
            double step = (double)xp[j] - (double)xm[j];
            if (j == 2) {
                step = prv_wrap_d(step);
            }
            for (int i = 0; i < 3; ++i) {
                double df = (double)fp[i] - (double)fm[i];
                if (i == 2) {
                    df = prv_wrap_d(df);
                }
                const double tol = prv_fd_tol(mag[i], step);
                if (fabs(df / step - (double)A[i][j]) > tol) {
                    print_error("mode %u it %d A[%d][%d]\n", mode, it, i, j);
                }
                assert_near(df / step, A[i][j], tol);
            }
        }
        /* W = df/d(dl, dr) */
        for (int j = 0; j < 2; ++j) {
            lloc_real_t up[2] = {u[0], u[1]}, um[2] = {u[0], u[1]};
            up[j] += LLOC_R(FD_STEP_WHEEL_M);
            um[j] -= LLOC_R(FD_STEP_WHEEL_M);
            lloc_real_t fp[3], fm[3];
            lloc_ekf_motion(mode, track, x, up[0], up[1], fp, NULL, NULL);
            lloc_ekf_motion(mode, track, x, um[0], um[1], fm, NULL, NULL);
            const double step = (double)up[j] - (double)um[j];
            for (int i = 0; i < 3; ++i) {
                double df = (double)fp[i] - (double)fm[i];
                if (i == 2) {
                    df = prv_wrap_d(df);
                }
                const double tol = prv_fd_tol(mag[i], step);
                if (fabs(df / step - (double)W[i][j]) > tol) {
                    print_error("mode %u it %d W[%d][%d]\n", mode, it, i, j);
                }
                assert_near(df / step, W[i][j], tol);
            }
        }
        /* x_out may alias x, and NULL Jacobians change nothing */
        lloc_real_t xa[3];
        memcpy(xa, x, sizeof xa);
        lloc_ekf_motion(mode, track, xa, u[0], u[1], xa, NULL, NULL);
        assert_memory_equal(xa, f0, sizeof xa);
    }
}

static void test_motion_jacobians_euler(void **state)
{
    (void)state;
    prv_check_motion_jacobians(LLOC_PREDICT_EULER, 11u, 2000);
}

static void test_motion_jacobians_midpoint(void **state)
{
    (void)state;
    prv_check_motion_jacobians(LLOC_PREDICT_MIDPOINT, 12u, 2000);
}

/* The two predict modes really differ (the FD tests above would not notice a swapped mode). */
static void test_motion_modes_differ(void **state)
{
    (void)state;
    const lloc_real_t x[3] = {0, 0, 0};
    lloc_real_t fe[3], fmid[3];
    /* dl = 0, dr = 0.06, L = 0.6: s = 0.03, dth = 0.1 */
    lloc_ekf_motion(LLOC_PREDICT_EULER, LLOC_R(0.6), x, LLOC_R(0.0), LLOC_R(0.06), fe, NULL, NULL);
    lloc_ekf_motion(LLOC_PREDICT_MIDPOINT, LLOC_R(0.6), x, LLOC_R(0.0), LLOC_R(0.06), fmid, NULL, NULL);
    assert_near(fe[0], 0.03, TOL_POS_M);
    assert_near(fe[1], 0.0, TOL_POS_M);
    assert_near(fmid[0], 0.03 * cos(0.05), 1e-7);
    assert_near(fmid[1], 0.03 * sin(0.05), 1e-7);
    assert_near(fe[2], 0.1, TOL_ANG_RAD);
    assert_near(fmid[2], 0.1, TOL_ANG_RAD);
}

/* Map line (alpha, r) canonical (r >= 0) whose rho seen from x is rho_target. */
static lloc_nline_t prv_line_with_rho(const lloc_real_t x[3], double alpha, double rho_target)
{
    double r = (double)x[0] * cos(alpha) + (double)x[1] * sin(alpha) + rho_target;
    if (r < 0.0) {  /* same line, other normal */
        r = -r;
        alpha = prv_wrap_d(alpha + PI_D);
    }
    lloc_nline_t l;
    memset(&l, 0, sizeof l);
    l.angle_rad = LLOC_R(alpha);
    l.dist_m = LLOC_R(r);
    return l;
}

static void test_line_jacobian_fd(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 21u);
    int n_canon = 0, n_flip = 0, n_near = 0, n_pi = 0;
    for (int it = 0; it < 3000; ++it) {
        const lloc_real_t x[3] = {LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  lloc_wrap_pi(LLOC_R(prv_random_theta(&rng)))};
        /* a third of the lines pass 1-5 cm from the robot, on either side */
        const bool near = (it % 3) == 0;
        const double sign = lloc_rng_uniform(&rng) < 0.5 ? -1.0 : 1.0;
        const double rho_t = near ? sign * lloc_rng_range(&rng, 0.01, 0.05) : sign * lloc_rng_range(&rng, 0.2, 6.0);
        const lloc_nline_t map = prv_line_with_rho(x, lloc_rng_range(&rng, -PI_D, PI_D), rho_t);
        lloc_nline_t e;
        lloc_real_t H[2][3];
        lloc_ekf_line_expected(x, &map, &e, H);
        assert_true(e.dist_m >= LLOC_R(0.0));
        assert_near(e.dist_m, fabs(rho_t), 1e-5 + 4.0 * (double)LLOC_EPS * (double)map.dist_m);
        /* which branch: the canonical one has psi = alpha - theta */
        const bool flipped = fabs(prv_wrap_d((double)e.angle_rad - ((double)map.angle_rad - (double)x[2]))) > 1.0;
        n_flip += flipped;
        n_canon += !flipped;
        n_near += near;
        n_pi += fabs((double)x[2]) > PI_D - 0.02;
        const double mag[2] = {PI_D + 0.1, (double)map.dist_m + fabs((double)x[0]) + fabs((double)x[1])};
        for (int j = 0; j < 3; ++j) {
            /* a step that cannot carry rho across zero (|drho/dx| <= 1) */
            const double hd = (j == 2) ? FD_STEP_RAD : fmin(FD_STEP_M, 0.25 * fabs(rho_t));
            lloc_real_t xp[3], xm[3];
            memcpy(xp, x, sizeof xp);
            memcpy(xm, x, sizeof xm);
            xp[j] += LLOC_R(hd);
            xm[j] -= LLOC_R(hd);
            xp[2] = lloc_wrap_pi(xp[2]);
            xm[2] = lloc_wrap_pi(xm[2]);
            lloc_nline_t ep, em;
            lloc_ekf_line_expected(xp, &map, &ep, NULL);
            lloc_ekf_line_expected(xm, &map, &em, NULL);
            double step = (double)xp[j] - (double)xm[j];
            if (j == 2) {
                step = prv_wrap_d(step);
            }
            const double d_psi = prv_wrap_d((double)ep.angle_rad - (double)em.angle_rad) / step;
            const double d_rho = ((double)ep.dist_m - (double)em.dist_m) / step;
            assert_near(d_psi, H[0][j], prv_fd_tol(mag[0], step));
            assert_near(d_rho, H[1][j], prv_fd_tol(mag[1], step));
        }
    }
    assert_true(n_canon > 500);
    assert_true(n_flip > 500);
    assert_true(n_near >= 1000);
    assert_true(n_pi > 300);
}

/* out->cov = J C J^T with J = d(psi, rho)/d(alpha, r), J from FD of the map line. */
static void test_line_map_cov_fd(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 22u);
    int n_flip = 0;
    for (int it = 0; it < 2000; ++it) {
        const lloc_real_t x[3] = {LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  LLOC_R(lloc_rng_range(&rng, -5.0, 5.0)),
                                  lloc_wrap_pi(LLOC_R(prv_random_theta(&rng)))};
        /* |d rho / d alpha| <= |x| + |y| <= 7.1 m: |rho| >= 0.3 m keeps the FD on one branch */
        const double sign = lloc_rng_uniform(&rng) < 0.5 ? -1.0 : 1.0;
        lloc_nline_t map = prv_line_with_rho(x, lloc_rng_range(&rng, -PI_D, PI_D),
                                             sign * lloc_rng_range(&rng, 0.3, 6.0));
        const double saa = exp(lloc_rng_range(&rng, log(1e-6), log(1e-2)));
        const double sbb = exp(lloc_rng_range(&rng, log(1e-6), log(1e-1)));
        const double corr = lloc_rng_range(&rng, -0.95, 0.95);
        map.cov.aa = LLOC_R(saa);
        map.cov.bb = LLOC_R(sbb);
        map.cov.ab = LLOC_R(corr * sqrt(saa * sbb));
        lloc_nline_t e;
        lloc_ekf_line_expected(x, &map, &e, NULL);
        n_flip += fabs(prv_wrap_d((double)e.angle_rad - ((double)map.angle_rad - (double)x[2]))) > 1.0;

        double J[2][2];
        for (int j = 0; j < 2; ++j) {
            lloc_nline_t mp = map, mm = map;
            const lloc_real_t h = (j == 0) ? LLOC_R(FD_STEP_RAD) : LLOC_R(FD_STEP_M);
            if (j == 0) {
                mp.angle_rad += h;
                mm.angle_rad -= h;
            } else {
                mp.dist_m += h;
                mm.dist_m -= h;
            }
            lloc_nline_t ep, em;
            lloc_ekf_line_expected(x, &mp, &ep, NULL);
            lloc_ekf_line_expected(x, &mm, &em, NULL);
            const double step = (j == 0) ? (double)mp.angle_rad - (double)mm.angle_rad
                                         : (double)mp.dist_m - (double)mm.dist_m;
            J[0][j] = prv_wrap_d((double)ep.angle_rad - (double)em.angle_rad) / step;
            J[1][j] = ((double)ep.dist_m - (double)em.dist_m) / step;
        }
        const double C[2][2] = {{(double)map.cov.aa, (double)map.cov.ab}, {(double)map.cov.ab, (double)map.cov.bb}};
        double R[2][2];
        for (int a = 0; a < 2; ++a) {
            for (int b = 0; b < 2; ++b) {
                double acc = 0.0;
                for (int k = 0; k < 2; ++k) {
                    for (int l = 0; l < 2; ++l) {
                        acc += J[a][k] * C[k][l] * J[b][l];
                    }
                }
                R[a][b] = acc;
            }
        }
        const double tol = TOL_COV_REL * (R[0][0] + R[1][1]);
        assert_near(e.cov.aa, R[0][0], tol);
        assert_near(e.cov.ab, R[0][1], tol);
        assert_near(e.cov.bb, R[1][1], tol);
    }
    assert_true(n_flip > 300);
}

/* ---------------------------------------------------------------------------------------- */
/* 2. Prediction                                                                              */
/* ---------------------------------------------------------------------------------------- */

static lloc_odom_delta_t prv_delta(double dl, double dr, double dt)
{
    lloc_odom_delta_t d;
    memset(&d, 0, sizeof d);
    d.d_left_m = LLOC_R(dl);
    d.d_right_m = LLOC_R(dr);
    d.ds_m = LLOC_R(0.5 * (dl + dr));
    d.dtheta_rad = LLOC_R((dr - dl) / 0.6);
    d.dt_s = LLOC_R(dt);
    return d;
}

static double prv_trace(const lloc_ekf_t *e)
{
    return (double)e->P[0][0] + (double)e->P[1][1] + (double)e->P[2][2];
}

static void test_predict_straight_and_rotation(void **state)
{
    (void)state;
    static const uint8_t modes[2] = {LLOC_PREDICT_EULER, LLOC_PREDICT_MIDPOINT};
    for (int m = 0; m < 2; ++m) {
        lloc_ekf_cfg_t cfg;
        lloc_ekf_cfg_default(&cfg);
        cfg.predict_mode = modes[m];
        lloc_ekf_t e;
        prv_make(&e, &cfg, 1.0, 2.0, 0.5, 1e-4, 1e-4, 1e-4);
        /* straight: 10 steps of 10 cm along theta = 0.5 */
        double tr = prv_trace(&e);
        for (int i = 0; i < 10; ++i) {
            const lloc_odom_delta_t d = prv_delta(0.1, 0.1, 0.1);
            assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
            assert_true(prv_trace(&e) > tr);  /* P grows */
            tr = prv_trace(&e);
        }
        assert_near(e.x[0], 1.0 + cos(0.5), TOL_POS_M);
        assert_near(e.x[1], 2.0 + sin(0.5), TOL_POS_M);
        assert_near(e.x[2], 0.5, TOL_ANG_RAD);
        /* the uncertainty across the path grows from theta: P_perp > P_along */
        const double c = cos(0.5), s = sin(0.5);
        const double p_along = c * c * e.P[0][0] + 2 * c * s * e.P[0][1] + s * s * e.P[1][1];
        const double p_perp = s * s * e.P[0][0] - 2 * c * s * e.P[0][1] + c * c * e.P[1][1];
        assert_true(p_perp > p_along);
        assert_true(prv_pd(&e.P[0][0]));
        /* pure rotation across +pi: theta 3.0 + 3 x (0.2 / 0.6) wraps to 4.0 - 2 pi */
        prv_make(&e, &cfg, 1.0, 2.0, 3.0, 1e-4, 1e-4, 1e-4);
        for (int i = 0; i < 3; ++i) {
            const lloc_odom_delta_t d = prv_delta(-0.1, 0.1, 0.1);
            assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
        }
        assert_near(e.x[0], 1.0, TOL_POS_M);
        assert_near(e.x[1], 2.0, TOL_POS_M);
        assert_near(e.x[2], 4.0 - 2.0 * PI_D, 1e-5);
        assert_true(e.P[2][2] > LLOC_R(1e-4));
        assert_int_equal(e.stats.predicts, 3u);
    }
}

/* Standing still: only the floor Q_floor dt is added, every step, and it adds up. */
static void test_predict_noise_floor_standing(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 1e-10, 1e-10, 1e-10);
    const lloc_odom_delta_t d = prv_delta(0.0, 0.0, 0.1);
    for (int i = 0; i < 100; ++i) {  /* 10 s */
        const double pxx = (double)e.P[0][0];
        assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
        assert_near(e.P[0][0], pxx + 1e-7, 1e-12);
        assert_true(e.P[0][0] > LLOC_R(pxx));
    }
    assert_near(e.P[0][0], 1e-10 + 1e-5, 1e-9);
    assert_near(e.P[1][1], 1e-10 + 1e-5, 1e-9);
    assert_near(e.P[2][2], 1e-10 + 1e-5, 1e-9);
    assert_near(e.P[0][1], 0.0, 0.0);
    assert_near(e.x[0], 0.0, 0.0);
    /* a zero-length step adds nothing */
    lloc_ekf_t before;
    memcpy(&before, &e, sizeof e);
    const lloc_odom_delta_t z = prv_delta(0.0, 0.0, 0.0);
    assert_int_equal(lloc_ekf_predict(&e, &z), LLOC_OK);
    assert_memory_equal(e.P, before.P, sizeof e.P);
}

/* Euler, theta = 0, dl = 0.1, dr = 0.2, L = 0.6, delta = 0.01, P0 = 1e-6 I, no floor:
 *   s = 0.15; A = [[1,0,0],[0,1,0.15],[0,0,1]]; W = [[.5,.5],[0,0],[-1/L,1/L]]; Q = diag(1e-4, 4e-4)
 *   A P A^T = 1e-6 [[1,0,0],[0,1.0225,0.15],[0,0.15,1]]
 *   W Q W^T: xx = .25 (1e-4 + 4e-4) = 1.25e-4, x-th = .5 (-1e-4 + 4e-4)/L = 2.5e-4,
 *            th-th = (1e-4 + 4e-4)/L^2 = 1.38889e-3, y-anything = 0 */
static void test_predict_input_noise_by_hand(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.predict_mode = LLOC_PREDICT_EULER;
    cfg.odo_model = LLOC_ODO_PAPER;  /* eq. 7 */
    cfg.q_floor_xy_m2_s = LLOC_R(0.0);
    cfg.q_floor_theta_rad2_s = LLOC_R(0.0);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 1e-6, 1e-6, 1e-6);
    const lloc_odom_delta_t d = prv_delta(0.1, 0.2, 0.1);
    assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
    const double L = 0.6;
    const double expect[3][3] = {
        {1e-6 + 1.25e-4, 0.0, 2.5e-4},
        {0.0, 1.0225e-6, 0.15e-6},
        {2.5e-4, 0.15e-6, 1e-6 + 5e-4 / (L * L)},
    };
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            assert_near(e.P[i][j], expect[i][j], TOL_P_ABS + 1e-6 * fabs(expect[i][j]));
        }
    }
    assert_near(e.x[0], 0.15, TOL_POS_M);
    assert_near(e.x[2], 0.1 / L, TOL_ANG_RAD);
}

/* Unseen motion (an encoder re-anchor): P grows by the uniform bound's variance b^2/3 per wheel
 * through W at zero motion, written out by hand: dP = b^2/3 [c^2/2, cs/2, 0; cs/2, s^2/2, 0;
 * 0, 0, 2/L^2]; the state and the consider cross-covariances stay; bad bounds change nothing. */
static void test_unseen_motion_by_hand(void **state)
{
    (void)state;
    for (uint8_t mode = LLOC_PREDICT_EULER; mode <= LLOC_PREDICT_MIDPOINT; ++mode) {
        lloc_ekf_cfg_t cfg;
        lloc_ekf_cfg_default(&cfg);
        cfg.predict_mode = mode;
        lloc_ekf_t e;
        const double th = 0.7, b = 0.6, L = 0.6;
        prv_make(&e, &cfg, 1.0, 2.0, th, 1e-4, 2e-4, 3e-4);
        e.cs.odo_C[0][0] = LLOC_R(1e-5);
        const lloc_ekf_t before = e;
        assert_int_equal(lloc_ekf_unseen_motion(&e, LLOC_R(b)), LLOC_OK);
        const double q = b * b / 3.0, c = cos(th), sn = sin(th);
        const double expect[3][3] = {
            {1e-4 + q * c * c / 2.0, q * c * sn / 2.0, 0.0},
            {q * c * sn / 2.0, 2e-4 + q * sn * sn / 2.0, 0.0},
            {0.0, 0.0, 3e-4 + q * 2.0 / (L * L)},
        };
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                assert_near(e.P[i][j], expect[i][j], TOL_P_ABS + 1e-6 * fabs(expect[i][j]));
            }
            assert_true(e.x[i] == before.x[i]);
        }
        assert_memory_equal(&e.cs, &before.cs, sizeof e.cs);
        /* no bound, no growth; a bad one is refused and changes nothing */
        const lloc_ekf_t grown = e;
        assert_int_equal(lloc_ekf_unseen_motion(&e, LLOC_R(0.0)), LLOC_OK);
        assert_memory_equal(e.P, grown.P, sizeof e.P);
        assert_int_equal(lloc_ekf_unseen_motion(&e, LLOC_R(-0.1)), LLOC_ERR_ARG);
        assert_int_equal(lloc_ekf_unseen_motion(&e, (lloc_real_t)NAN), LLOC_ERR_NONFINITE);
        assert_int_equal(lloc_ekf_unseen_motion(&e, (lloc_real_t)INFINITY), LLOC_ERR_NONFINITE);
        assert_int_equal(e.stats.rejected_nonfinite, grown.stats.rejected_nonfinite + 2u);
        assert_memory_equal(e.P, grown.P, sizeof e.P);
        assert_int_equal(lloc_ekf_unseen_motion(NULL, LLOC_R(0.1)), LLOC_ERR_ARG);
    }
}

/* ---------------------------------------------------------------------------------------- */
/* 3. Line update                                                                            */
/* ---------------------------------------------------------------------------------------- */

static lloc_nline_t prv_nline(double a, double d, double aa, double ab, double bb)
{
    lloc_nline_t l;
    l.angle_rad = LLOC_R(a);
    l.dist_m = LLOC_R(d);
    l.cov.aa = LLOC_R(aa);
    l.cov.ab = LLOC_R(ab);
    l.cov.bb = LLOC_R(bb);
    return l;
}

/* Wall at alpha = 0.7, r = 2, isotropic P in x, y: the update shrinks the variance along the
 * normal, leaves it along the wall, and moves the robot only along the normal. */
static void test_line_update_normal_only(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.3, -0.2, 0.1, 0.04, 0.04, 0.01);
    const lloc_nline_t map = prv_nline(0.7, 2.0, 0.0, 0.0, 0.0);
    lloc_nline_t ex;
    lloc_ekf_line_expected(e.x, &map, &ex, NULL);
    /* measured 2 cm further than expected */
    const lloc_nline_t z = prv_nline(ex.angle_rad, (double)ex.dist_m + 0.02, 1e-4, 0.0, 1e-4);
    const double n[2] = {cos(0.7), sin(0.7)}, t[2] = {-sin(0.7), cos(0.7)};
    const double x0[2] = {(double)e.x[0], (double)e.x[1]};
    lloc_ekf_rec_t rec;
    assert_int_equal(lloc_ekf_update_line(&e, &z, &map, &rec), LLOC_OK);
    assert_int_equal(rec.result, LLOC_OK);
    assert_int_equal(rec.kind, LLOC_MEAS_LINE);
    assert_int_equal(e.stats.line_fused, 1u);
    const double pnn = n[0] * n[0] * e.P[0][0] + 2 * n[0] * n[1] * e.P[0][1] + n[1] * n[1] * e.P[1][1];
    const double ptt = t[0] * t[0] * e.P[0][0] + 2 * t[0] * t[1] * e.P[0][1] + t[1] * t[1] * e.P[1][1];
    /* 1 / (1/0.04 + 1/1e-4) */
    assert_near(pnn, 1.0 / (1.0 / 0.04 + 1.0 / 1e-4), 1e-8);
    assert_near(ptt, 0.04, 1e-7);
    const double dn = n[0] * ((double)e.x[0] - x0[0]) + n[1] * ((double)e.x[1] - x0[1]);
    const double dt = t[0] * ((double)e.x[0] - x0[0]) + t[1] * ((double)e.x[1] - x0[1]);
    /* rho = r - n.p: a longer rho means the robot is 2 cm (times the gain) further back */
    assert_near(dn, -0.02 * 0.04 / (0.04 + 1e-4), 1e-6);
    assert_near(dt, 0.0, 1e-6);
    assert_near(e.x[2], 0.1, TOL_ANG_RAD);  /* psi innovation was zero */
    assert_near(rec.innov[1], 0.02, 1e-6);
    assert_true(prv_pd(&e.P[0][0]));
}

/* Expected psi = 179 deg, measured -179 deg: the innovation is +2 deg, and theta = alpha - psi
 * moves down by 2 deg times the gain. */
static void test_line_innovation_wraps(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e;
    const double th0 = 0.2;
    prv_make(&e, &cfg, 0.0, 0.0, th0, 0.01, 0.01, 0.01);
    const lloc_nline_t map = prv_nline(prv_wrap_d(179.0 * DEG_D + th0), 1.5, 0.0, 0.0, 0.0);
    lloc_nline_t ex;
    lloc_ekf_line_expected(e.x, &map, &ex, NULL);
    assert_near(ex.angle_rad, 179.0 * DEG_D, 1e-5);
    const double raa = 1e-3;
    const lloc_nline_t z = prv_nline(-179.0 * DEG_D, 1.5, raa, 0.0, 1e-4);
    lloc_ekf_rec_t rec;
    assert_int_equal(lloc_ekf_update_line(&e, &z, &map, &rec), LLOC_OK);
    assert_near(rec.innov[0], 2.0 * DEG_D, 1e-5);
    assert_near(e.x[2], th0 - 2.0 * DEG_D * 0.01 / (0.01 + raa), 1e-5);
    assert_near(e.P[2][2], 0.01 * raa / (0.01 + raa), 1e-8);
}

/* The same line given with the other normal (psi + pi, -rho; the psi-rho covariance changes
 * sign) must give the same update, far from the robot and close to it. */
static void test_line_opposite_normal_same_update(void **state)
{
    (void)state;
    static const struct {
        double rho_exp_m;   /* expected rho of the map line */
        double rho_meas_m;  /* measured rho, canonical form may be negative: then it is flipped */
    } cases[] = {
        {2.0, 2.03}, {2.0, 1.97}, {0.03, 0.05}, {0.01, -0.01}, {0.02, 0.0},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        lloc_ekf_cfg_t cfg;
        lloc_ekf_cfg_default(&cfg);
        lloc_ekf_t a, b;
        prv_make(&a, &cfg, 0.4, 0.1, -0.3, 0.01, 0.02, 0.005);
        a.P[0][1] = a.P[1][0] = LLOC_R(0.004);
        memcpy(&b, &a, sizeof a);
        const lloc_nline_t map = prv_line_with_rho(a.x, 1.1, cases[k].rho_exp_m);
        lloc_nline_t ex;
        lloc_ekf_line_expected(a.x, &map, &ex, NULL);
        const double psi = (double)ex.angle_rad + 0.01;
        const double rho = cases[k].rho_meas_m;
        const lloc_nline_t z1 = prv_nline(prv_wrap_d(psi), rho, 2e-4, 5e-5, 1e-4);
        const lloc_nline_t z2 = prv_nline(prv_wrap_d(psi + PI_D), -rho, 2e-4, -5e-5, 1e-4);
        lloc_ekf_rec_t ra, rb;
        assert_int_equal(lloc_ekf_update_line(&a, &z1, &map, &ra), LLOC_OK);
        assert_int_equal(lloc_ekf_update_line(&b, &z2, &map, &rb), LLOC_OK);
        for (int i = 0; i < 3; ++i) {
            assert_near(a.x[i], b.x[i], 1e-6);
            for (int j = 0; j < 3; ++j) {
                assert_near(a.P[i][j], b.P[i][j], TOL_P_REL * fabs((double)a.P[i][j]) + 1e-10);
            }
        }
        assert_near(ra.innov[0], rb.innov[0], 1e-6);
        assert_near(ra.innov[1], rb.innov[1], 1e-6);
        assert_near(ra.nis, rb.nis, TOL_NIS_REL * (double)ra.nis + 1e-6);
        assert_near(ra.innov[1], rho - cases[k].rho_exp_m, 1e-6);
    }
}

/* A map line with its own covariance makes the same measurement count for less. */
static void test_line_map_cov_weakens_update(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t perfect, uncertain;
    prv_make(&perfect, &cfg, 1.0, 1.0, 0.2, 0.01, 0.01, 0.01);
    memcpy(&uncertain, &perfect, sizeof perfect);
    const lloc_nline_t map0 = prv_nline(0.0, 3.0, 0.0, 0.0, 0.0);
    const lloc_nline_t map1 = prv_nline(0.0, 3.0, 1e-4, 0.0, 4e-4);
    lloc_nline_t ex;
    lloc_ekf_line_expected(perfect.x, &map1, &ex, NULL);
    const lloc_nline_t z = prv_nline(ex.angle_rad, (double)ex.dist_m + 0.05, 1e-4, 0.0, 1e-4);
    lloc_ekf_rec_t r0, r1;
    assert_int_equal(lloc_ekf_update_line(&perfect, &z, &map0, &r0), LLOC_OK);
    assert_int_equal(lloc_ekf_update_line(&uncertain, &z, &map1, &r1), LLOC_OK);
    assert_true(fabs((double)uncertain.x[0] - 1.0) < fabs((double)perfect.x[0] - 1.0));
    assert_true(uncertain.P[0][0] > perfect.P[0][0]);
    assert_true(uncertain.P[2][2] > perfect.P[2][2]);
    /* the map's (alpha, r) covariance, carried into (psi, rho), adds to S */
    assert_near((double)r1.S.bb - (double)r0.S.bb, ex.cov.bb, 1e-8);
    assert_near((double)r1.S.aa - (double)r0.S.aa, ex.cov.aa, 1e-8);
    assert_near(ex.cov.bb, 4e-4 + 1e-4 * 1.0, 1e-9);  /* drho/dalpha = x sin a - y cos a = -1 */
}

/* ---------------------------------------------------------------------------------------- */
/* 4. Heading update                                                                         */
/* ---------------------------------------------------------------------------------------- */

static void test_heading_update_wraps(void **state)
{
    (void)state;
    static const struct {
        double th_deg, meas_deg, innov_deg;
    } cases[] = {
        {179.0, -179.0, 2.0}, {-179.0, 179.0, -2.0}, {180.0, -178.0, 2.0}, {10.0, 12.0, 2.0}, {-1.0, 1.0, 2.0},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        lloc_ekf_cfg_t cfg;
        lloc_ekf_cfg_default(&cfg);
        lloc_ekf_t e;
        const double p = 0.01, r = (double)cfg.heading_var_rad2;
        prv_make(&e, &cfg, 0.0, 0.0, cases[k].th_deg * DEG_D, 0.01, 0.01, p);
        e.P[0][2] = e.P[2][0] = LLOC_R(0.002);
        lloc_ekf_rec_t rec;
        assert_int_equal(lloc_ekf_update_heading(&e, LLOC_R(cases[k].meas_deg * DEG_D), cfg.heading_var_rad2, &rec),
                         LLOC_OK);
        assert_int_equal(rec.kind, LLOC_MEAS_HEADING);
        assert_int_equal(rec.dim, 1);
        assert_near(rec.innov[0], cases[k].innov_deg * DEG_D, 1e-5);
        assert_near(rec.S.aa, p + r, 1e-7);
        const double th1 = cases[k].th_deg * DEG_D + cases[k].innov_deg * DEG_D * p / (p + r);
        assert_near(prv_wrap_d((double)e.x[2] - th1), 0.0, 1e-5);
        assert_true(e.x[2] > -LLOC_PI && e.x[2] <= LLOC_PI);
        /* P' = P - P H^T H P / (p + r): theta variance p r / (p + r), cross terms scale by r / (p + r) */
        assert_near(e.P[2][2], p * r / (p + r), 1e-8);
        assert_near(e.P[0][2], 0.002 * r / (p + r), 1e-8);
        assert_near(e.P[0][0], 0.01 - 0.002 * 0.002 / (p + r), 1e-8);
        assert_int_equal(e.stats.heading_fused, 1u);
    }
}

/* ---------------------------------------------------------------------------------------- */
/* 5. Gating                                                                                  */
/* ---------------------------------------------------------------------------------------- */

static void test_chi2_quantiles(void **state)
{
    (void)state;
    assert_near(lloc_chi2_quantile(1u, LLOC_R(0.95)), 3.8415, TOL_CHI2);
    assert_near(lloc_chi2_quantile(2u, LLOC_R(0.95)), 5.9915, TOL_CHI2);
    assert_near(lloc_chi2_quantile(1u, LLOC_R(0.999)), 10.828, TOL_CHI2);
    assert_near(lloc_chi2_quantile(2u, LLOC_R(0.999)), 13.816, TOL_CHI2);
    assert_near(lloc_chi2_quantile(1u, LLOC_R(0.6826895)), 1.0, TOL_CHI2);  /* 1 sigma */
    assert_near(lloc_chi2_quantile(1u, LLOC_R(0.5)), 0.45494, TOL_CHI2);
    /* outside the domain: 0, never NaN */
    assert_near(lloc_chi2_quantile(1u, LLOC_R(1.0)), 0.0, 0.0);
    assert_near(lloc_chi2_quantile(2u, LLOC_R(NAN)), 0.0, 0.0);
    assert_near(lloc_chi2_quantile(3u, LLOC_R(0.9)), 0.0, 0.0);
    /* the filter uses the configured probability */
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0, 0, 0, 0.01, 0.01, 0.01);
    assert_near(e.gate_chi2_1, 10.828, TOL_CHI2);
    assert_near(e.gate_chi2_2, 13.816, TOL_CHI2);
}

/* Snapshot of a filter, compared bit for bit after a rejected call. */
static void prv_assert_same(const lloc_ekf_t *a, const lloc_ekf_t *b)
{
    assert_memory_equal(a->x, b->x, sizeof a->x);
    assert_memory_equal(a->P, b->P, sizeof a->P);
    assert_memory_equal(a, b, sizeof *a);
}

static void test_gate_line(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e, before;
    prv_make(&e, &cfg, 0.5, 0.5, 0.3, 0.01, 0.01, 0.01);
    const lloc_nline_t map = prv_nline(-0.4, 4.0, 0.0, 0.0, 0.0);
    lloc_nline_t ex;
    lloc_ekf_line_expected(e.x, &map, &ex, NULL);
    const double rbb = 1e-4, raa = 1e-4;
    const double sbb = 0.01 + rbb;  /* isotropic P: the normal variance is 0.01 */
    /* 10 sigma in rho, then in psi */
    for (int which = 0; which < 2; ++which) {
        const double sig = which == 0 ? sqrt(sbb) : sqrt(0.01 + raa);
        const lloc_nline_t z = which == 0 ? prv_nline(ex.angle_rad, (double)ex.dist_m + 10.0 * sig, raa, 0.0, rbb)
                                          : prv_nline((double)ex.angle_rad - 10.0 * sig, ex.dist_m, raa, 0.0, rbb);
        memcpy(&before, &e, sizeof e);
        lloc_ekf_rec_t rec;
        assert_int_equal(lloc_ekf_update_line(&e, &z, &map, &rec), LLOC_ERR_GATE);
        assert_int_equal(rec.result, LLOC_ERR_GATE);
        assert_near(rec.nis, 100.0, 100.0 * TOL_NIS_REL);
        assert_true(rec.test_ratio > LLOC_R(1.0));
        assert_near(rec.test_ratio, 100.0 / 13.816, 1e-3);
        before.stats.line_gated++;
        prv_assert_same(&e, &before);
    }
    assert_int_equal(e.stats.line_gated, 2u);
    assert_int_equal(e.stats.line_fused, 0u);
    /* 1 sigma in rho: accepted, NIS 1 */
    const lloc_nline_t z1 = prv_nline(ex.angle_rad, (double)ex.dist_m + sqrt(sbb), raa, 0.0, rbb);
    lloc_ekf_rec_t rec;
    assert_int_equal(lloc_ekf_update_line(&e, &z1, &map, &rec), LLOC_OK);
    assert_near(rec.nis, 1.0, 1e-4);
    assert_true(rec.test_ratio < LLOC_R(1.0));
    assert_int_equal(e.stats.line_fused, 1u);
}

static void test_gate_heading(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e, before;
    prv_make(&e, &cfg, 0.0, 0.0, 3.0, 0.01, 0.01, 0.01);
    const double var = 0.0265, sig = sqrt(0.01 + var);
    memcpy(&before, &e, sizeof e);
    lloc_ekf_rec_t rec;
    /* 10 sigma away, across +pi */
    assert_int_equal(lloc_ekf_update_heading(&e, lloc_wrap_pi(LLOC_R(3.0 + 10.0 * sig)), LLOC_R(var), &rec),
                     LLOC_ERR_GATE);
    assert_int_equal(rec.result, LLOC_ERR_GATE);
    assert_near(rec.innov[0], 10.0 * sig, 1e-5);
    assert_near(rec.nis, 100.0, 100.0 * TOL_NIS_REL);
    assert_true(rec.test_ratio > LLOC_R(1.0));
    before.stats.heading_gated++;
    prv_assert_same(&e, &before);
    /* 1 sigma: accepted */
    assert_int_equal(lloc_ekf_update_heading(&e, LLOC_R(3.0 - sig), LLOC_R(var), &rec), LLOC_OK);
    assert_near(rec.nis, 1.0, 1e-4);
    assert_near(rec.test_ratio, 1.0 / 10.828, 1e-3);
    assert_int_equal(e.stats.heading_fused, 1u);
    assert_int_equal(e.stats.heading_gated, 1u);
}

/* ---------------------------------------------------------------------------------------- */
/* 6. Non-finite, non-PD and NULL input                                                      */
/* ---------------------------------------------------------------------------------------- */

enum { F_MEAS_A, F_MEAS_D, F_MEAS_AA, F_MEAS_AB, F_MEAS_BB, F_MAP_A, F_MAP_D, F_MAP_AA, F_MAP_AB, F_MAP_BB, F_N };

static void prv_set_field(lloc_nline_t *z, lloc_nline_t *map, int f, lloc_real_t v)
{
    lloc_real_t *p[F_N] = {&z->angle_rad, &z->dist_m, &z->cov.aa, &z->cov.ab, &z->cov.bb,
                           &map->angle_rad, &map->dist_m, &map->cov.aa, &map->cov.ab, &map->cov.bb};
    *p[f] = v;
}

static void prv_prepared(lloc_ekf_t *e, lloc_ekf_cfg_t *cfg, lloc_nline_t *z, lloc_nline_t *map)
{
    lloc_ekf_cfg_default(cfg);
    prv_make(e, cfg, 0.2, -0.1, 0.4, 0.01, 0.02, 0.003);
    e->P[0][1] = e->P[1][0] = LLOC_R(0.001);
    *map = prv_nline(1.0, 2.0, 1e-5, 1e-6, 1e-4);
    lloc_nline_t ex;
    lloc_ekf_line_expected(e->x, map, &ex, NULL);
    *z = prv_nline(ex.angle_rad, (double)ex.dist_m + 0.01, 1e-4, 1e-6, 1e-4);
}

static void test_nonfinite_rejected(void **state)
{
    (void)state;
    const lloc_real_t bad[3] = {LLOC_R(NAN), LLOC_R(INFINITY), -LLOC_R(INFINITY)};
    lloc_ekf_cfg_t cfg;
    lloc_ekf_t e, before;
    lloc_nline_t z, map;
    for (int b = 0; b < 3; ++b) {
        for (int f = 0; f < F_N; ++f) {
            prv_prepared(&e, &cfg, &z, &map);
            prv_set_field(&z, &map, f, bad[b]);
            memcpy(&before, &e, sizeof e);
            lloc_ekf_rec_t rec;
            assert_int_equal(lloc_ekf_update_line(&e, &z, &map, &rec), LLOC_ERR_NONFINITE);
            assert_int_equal(rec.result, LLOC_ERR_NONFINITE);
            before.stats.rejected_nonfinite++;
            prv_assert_same(&e, &before);
        }
        /* heading and its variance */
        for (int f = 0; f < 2; ++f) {
            prv_prepared(&e, &cfg, &z, &map);
            memcpy(&before, &e, sizeof e);
            const lloc_real_t h = f == 0 ? bad[b] : LLOC_R(0.4);
            const lloc_real_t v = f == 1 ? bad[b] : LLOC_R(0.0265);
            assert_int_equal(lloc_ekf_update_heading(&e, h, v, NULL), LLOC_ERR_NONFINITE);
            before.stats.rejected_nonfinite++;
            prv_assert_same(&e, &before);
        }
        /* prediction: either wheel or dt */
        for (int f = 0; f < 3; ++f) {
            prv_prepared(&e, &cfg, &z, &map);
            memcpy(&before, &e, sizeof e);
            lloc_odom_delta_t d = prv_delta(0.01, 0.02, 0.1);
            if (f == 0) {
                d.d_left_m = bad[b];
            } else if (f == 1) {
                d.d_right_m = bad[b];
            } else {
                d.dt_s = bad[b];
            }
            assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_ERR_NONFINITE);
            before.stats.rejected_nonfinite++;
            prv_assert_same(&e, &before);
        }
    }
    /* finite input whose result overflows is refused too */
    prv_prepared(&e, &cfg, &z, &map);
    memcpy(&before, &e, sizeof e);
    const lloc_odom_delta_t huge = prv_delta(3e38, 3e38, 0.1);
    assert_int_equal(lloc_ekf_predict(&e, &huge), LLOC_ERR_NONFINITE);
    before.stats.rejected_nonfinite++;
    prv_assert_same(&e, &before);
}

static void test_not_pd_rejected(void **state)
{
    (void)state;
    /* (field, value): negative variances and |ab| > sqrt(aa bb) = 1e-4 (meas) / sqrt(1e-9) (map) */
    static const struct {
        int f;
        double v;
    } cases[] = {
        {F_MEAS_AA, -1e-4}, {F_MEAS_BB, -1e-9}, {F_MEAS_AB, 1.01e-4}, {F_MEAS_AB, -1.01e-4},
        {F_MAP_AA, -1e-5},  {F_MAP_BB, -1e-12}, {F_MAP_AB, 1e-3},     {F_MAP_AB, -1e-3},
    };
    lloc_ekf_cfg_t cfg;
    lloc_ekf_t e, before;
    lloc_nline_t z, map;
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        prv_prepared(&e, &cfg, &z, &map);
        prv_set_field(&z, &map, cases[k].f, LLOC_R(cases[k].v));
        memcpy(&before, &e, sizeof e);
        lloc_ekf_rec_t rec;
        assert_int_equal(lloc_ekf_update_line(&e, &z, &map, &rec), LLOC_ERR_NOT_PD);
        assert_int_equal(rec.result, LLOC_ERR_NOT_PD);
        before.stats.rejected_not_pd++;
        prv_assert_same(&e, &before);
    }
    /* heading variance zero or negative */
    static const double vars[] = {0.0, -0.0265, -1e-30};
    for (size_t k = 0; k < sizeof vars / sizeof vars[0]; ++k) {
        prv_prepared(&e, &cfg, &z, &map);
        memcpy(&before, &e, sizeof e);
        assert_int_equal(lloc_ekf_update_heading(&e, LLOC_R(0.4), LLOC_R(vars[k]), NULL), LLOC_ERR_NOT_PD);
        before.stats.rejected_not_pd++;
        prv_assert_same(&e, &before);
    }
    /* a correlated but valid covariance (|ab| just under sqrt(aa bb)) is accepted */
    prv_prepared(&e, &cfg, &z, &map);
    z.cov.ab = LLOC_R(0.99e-4);
    assert_int_equal(lloc_ekf_update_line(&e, &z, &map, NULL), LLOC_OK);
}

static void test_null_args(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_t e;
    lloc_nline_t z, map;
    prv_prepared(&e, &cfg, &z, &map);
    const lloc_pose_t p = {0, 0, 0};
    const lloc_odom_delta_t d = prv_delta(0.01, 0.01, 0.1);
    lloc_ekf_rec_t rec;
    const char *bad = NULL;
    assert_int_equal(lloc_ekf_cfg_validate(NULL, &bad), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_init(NULL, &cfg, LLOC_R(0.6), &p), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_init(&e, NULL, LLOC_R(0.6), &p), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_init(&e, &cfg, LLOC_R(0.6), NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_set_state(NULL, &p, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_set_state(&e, NULL, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_predict(NULL, &d), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_predict(&e, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_line(NULL, &z, &map, &rec), LLOC_ERR_ARG);
    assert_int_equal(rec.result, LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_line(&e, NULL, &map, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_line(&e, &z, NULL, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_heading(NULL, LLOC_R(0.0), LLOC_R(0.1), &rec), LLOC_ERR_ARG);
    assert_int_equal(rec.result, LLOC_ERR_ARG);
    /* a negative dt is an argument error, state unchanged */
    lloc_ekf_t before;
    memcpy(&before, &e, sizeof e);
    const lloc_odom_delta_t back = prv_delta(0.01, 0.01, -0.1);
    assert_int_equal(lloc_ekf_predict(&e, &back), LLOC_ERR_ARG);
    prv_assert_same(&e, &before);
    /* an uninitialised filter (cfg NULL) is refused, not dereferenced */
    lloc_ekf_t blank;
    memset(&blank, 0, sizeof blank);
    assert_int_equal(lloc_ekf_predict(&blank, &d), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_line(&blank, &z, &map, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_update_heading(&blank, LLOC_R(0.0), LLOC_R(0.1), NULL), LLOC_ERR_ARG);
}

/* ---------------------------------------------------------------------------------------- */
/* 7. Robustness: a long random mix of everything                                            */
/* ---------------------------------------------------------------------------------------- */

#define ROBUST_STEPS 100000

static double prv_log_uniform(lloc_rng_t *rng, double lo, double hi)
{
    return exp(lloc_rng_range(rng, log(lo), log(hi)));
}

/* A random 2x2 covariance with variances from lo to hi and any correlation below 1. */
static lloc_cov2_t prv_random_cov(lloc_rng_t *rng, double lo, double hi)
{
    const double aa = prv_log_uniform(rng, lo, hi);
    const double bb = prv_log_uniform(rng, lo, hi);
    const double corr = lloc_rng_range(rng, -0.99, 0.99);
    const lloc_cov2_t c = {LLOC_R(aa), LLOC_R(corr * sqrt(aa * bb)), LLOC_R(bb)};
    return c;
}

static void prv_check_healthy(const lloc_ekf_t *e, int step)
{
    bool ok = true;
    for (int i = 0; i < 3; ++i) {
        ok = ok && isfinite(e->x[i]);
        for (int j = 0; j < 3; ++j) {
            ok = ok && isfinite(e->P[i][j]) && e->P[i][j] == e->P[j][i];  /* exactly symmetric */
        }
    }
    ok = ok && prv_pd(&e->P[0][0]);
    ok = ok && e->x[2] > -LLOC_PI && e->x[2] <= LLOC_PI;
    if (!ok) {
        print_error("step %d: x = (%g %g %g)\nP = [%g %g %g; %g %g %g; %g %g %g]\n", step, (double)e->x[0],
                    (double)e->x[1], (double)e->x[2], (double)e->P[0][0], (double)e->P[0][1], (double)e->P[0][2],
                    (double)e->P[1][0], (double)e->P[1][1], (double)e->P[1][2], (double)e->P[2][0],
                    (double)e->P[2][1], (double)e->P[2][2]);
        fail();
    }
}

/* steps random operations; var_lo_m2: smallest measurement variance; reset_prob: chance per step
 * of a reset to the configured initial P (init_sigma_xy_m, as after a kidnapping). */
static void prv_robust_run(uint64_t seed, int steps, double init_sigma_xy_m, double var_lo, double reset_prob)
{
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.init_sigma_xy_m = LLOC_R(init_sigma_xy_m);
    cfg.init_sigma_theta_rad = LLOC_R(fmin(init_sigma_xy_m, 4.0));
    lloc_ekf_t e;
    const lloc_pose_t p0 = {0, 0, 0};
    assert_int_equal(lloc_ekf_init(&e, &cfg, LLOC_R(0.6), &p0), LLOC_OK);
    uint32_t n_ok = 0, n_gate = 0, n_other = 0;
    for (int step = 0; step < steps; ++step) {
        if (lloc_rng_uniform(&rng) < reset_prob) {
            lloc_pose_t p;
            lloc_ekf_get_pose(&e, &p);
            assert_int_equal(lloc_ekf_set_state(&e, &p, NULL), LLOC_OK);
        }
        const double u = lloc_rng_uniform(&rng);
        lloc_status_t st;
        if (u < 0.4) {
            const bool zero = lloc_rng_uniform(&rng) < 0.1;
            const lloc_odom_delta_t d = zero ? prv_delta(0.0, 0.0, 0.1)
                                             : prv_delta(lloc_rng_range(&rng, -0.05, 0.05),
                                                         lloc_rng_range(&rng, -0.05, 0.05),
                                                         lloc_rng_uniform(&rng) < 0.05 ? 0.0 : 0.1);
            st = lloc_ekf_predict(&e, &d);
            assert_int_equal(st, LLOC_OK);
        } else if (u < 0.8) {
            /* a random map line somewhere around the robot */
            lloc_nline_t map;
            map.angle_rad = LLOC_R(lloc_rng_range(&rng, -PI_D, PI_D));
            map.dist_m = LLOC_R(lloc_rng_range(&rng, 0.0, 10.0));
            if (lloc_rng_uniform(&rng) < 0.3) {
                memset(&map.cov, 0, sizeof map.cov);  /* a perfect map */
            } else {
                map.cov = prv_random_cov(&rng, 1e-8, 1e-2);
            }
            lloc_nline_t ex;
            lloc_ekf_line_expected(e.x, &map, &ex, NULL);
            lloc_nline_t z;
            z.cov = prv_random_cov(&rng, var_lo, 1.0);
            const double k = lloc_rng_uniform(&rng) < 0.1 ? 30.0 : 1.0;  /* some outliers */
            const double sa = sqrt((double)z.cov.aa + (double)ex.cov.aa + (double)e.P[2][2]);
            const double sd = sqrt((double)z.cov.bb + (double)ex.cov.bb + (double)e.P[0][0] + (double)e.P[1][1]);
            double psi = (double)ex.angle_rad + k * sa * lloc_rng_normal(&rng);
            double rho = (double)ex.dist_m + k * sd * lloc_rng_normal(&rng);
            if (rho < 0.0 || lloc_rng_uniform(&rng) < 0.1) {  /* the other normal, as an extractor may report */
                psi += PI_D;
                rho = -rho;
                z.cov.ab = -z.cov.ab;
            }
            z.angle_rad = LLOC_R(prv_wrap_d(psi));
            z.dist_m = LLOC_R(rho);
            lloc_ekf_rec_t rec;
            st = lloc_ekf_update_line(&e, &z, &map, &rec);
            assert_int_equal(rec.result, st);
        } else {
            const double var = prv_log_uniform(&rng, var_lo, 1.0);
            const double k = lloc_rng_uniform(&rng) < 0.1 ? 30.0 : 1.0;
            const double h = (double)e.x[2] + k * sqrt(var + (double)e.P[2][2]) * lloc_rng_normal(&rng);
            st = lloc_ekf_update_heading(&e, LLOC_R(prv_wrap_d(h)), LLOC_R(var), NULL);
        }
        n_ok += st == LLOC_OK;
        n_gate += st == LLOC_ERR_GATE;
        n_other += st != LLOC_OK && st != LLOC_ERR_GATE;
        prv_check_healthy(&e, step);
    }
    print_message("robust: %u ok, %u gated, %u other; P diag %g %g %g\n", n_ok, n_gate, n_other,
                  (double)e.P[0][0], (double)e.P[1][1], (double)e.P[2][2]);
    /* the run exercised both outcomes */
    assert_true(n_ok > (uint32_t)steps / 2u);
    assert_true(n_gate > (uint32_t)steps / 100u);
    assert_int_equal(e.stats.line_gated + e.stats.heading_gated, n_gate);
    assert_int_equal(e.stats.rejected_not_pd, n_other);
}

/* The brief's run: default filter, measurement variances from 1e-8 up. */
static void test_robust_random_steps(void **state)
{
    (void)state;
    prv_robust_run(7u, ROBUST_STEPS, 0.05, 1e-8, 0.0);
}

/* A pose known to 100 m meeting lines known to 1e-6 m: a condition number float cannot hold.
 * Before the R floor and the PD check in prv_fuse this left P indefinite within 3000 steps. */
static void test_robust_huge_prior_tiny_noise(void **state)
{
    (void)state;
    prv_robust_run(6u, ROBUST_STEPS / 2, 100.0, 1e-12, 0.01);
}

/* A very precise line on a very uncertain pose: fused with the measurement variance floored at
 * 64 eps of H P H^T (float cannot hold more contrast), P stays positive definite. */
static void test_precise_line_on_uncertain_pose(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 100.0, 100.0, 1.0);
    const lloc_nline_t map = prv_nline(0.8, 3.0, 0.0, 0.0, 0.0);
    lloc_nline_t ex;
    lloc_ekf_line_expected(e.x, &map, &ex, NULL);
    const lloc_nline_t z = prv_nline(ex.angle_rad, ex.dist_m, 1e-10, 0.0, 1e-10);
    lloc_ekf_rec_t rec;
    for (int k = 0; k < 3; ++k) {  /* the first is fused; repeats may be refused, never break P */
        const lloc_status_t st = lloc_ekf_update_line(&e, &z, &map, &rec);
        assert_true(k == 0 ? st == LLOC_OK : (st == LLOC_OK || st == LLOC_ERR_NOT_PD));
        assert_true(prv_pd(&e.P[0][0]));
        if (k == 0) {
            assert_true((double)rec.S.bb >= 100.0 * (1.0 + 60.0 * (double)LLOC_EPS));
            assert_true((double)rec.S.aa >= 1.0 * (1.0 + 60.0 * (double)LLOC_EPS));
        }
    }
    assert_true(e.P[0][0] < LLOC_R(60.0));  /* the normal direction did shrink */
}

/* ---------------------------------------------------------------------------------------- */
/* 8. Configuration                                                                           */
/* ---------------------------------------------------------------------------------------- */

static void test_cfg_defaults(void **state)
{
    (void)state;
    lloc_ekf_cfg_t c;
    lloc_ekf_cfg_default(&c);
    assert_near(c.input_noise_delta, 0.01, TOL_CFG);      /* paper eq. 7 */
    assert_near(c.heading_var_rad2, 0.0265, TOL_CFG);     /* paper §III.B */
    const char *bad = "x";
    assert_int_equal(lloc_ekf_cfg_validate(&c, &bad), LLOC_OK);
    assert_null(bad);
    /* init: P from the configured sigmas, theta wrapped */
    lloc_ekf_t e;
    const lloc_pose_t p = {LLOC_R(1.0), LLOC_R(2.0), LLOC_R(3.5)};
    assert_int_equal(lloc_ekf_init(&e, &c, LLOC_R(0.6), &p), LLOC_OK);
    assert_near(e.P[0][0], (double)c.init_sigma_xy_m * (double)c.init_sigma_xy_m, 1e-9);
    assert_near(e.P[2][2], (double)c.init_sigma_theta_rad * (double)c.init_sigma_theta_rad, 1e-9);
    assert_near(e.x[2], 3.5 - 2.0 * PI_D, 1e-6);
    lloc_pose_t q;
    lloc_ekf_get_pose(&e, &q);
    assert_near(q.x_m, 1.0, 0.0);
    assert_near(q.y_m, 2.0, 0.0);
}

static void test_cfg_validate_each_field(void **state)
{
    (void)state;
    lloc_ekf_cfg_t c;
    const char *bad = NULL;
#define BAD(stmt, name)                                                    \
    do {                                                                   \
        lloc_ekf_cfg_default(&c);                                          \
        stmt;                                                              \
        bad = NULL;                                                        \
        assert_int_equal(lloc_ekf_cfg_validate(&c, &bad), LLOC_ERR_RANGE); \
        assert_non_null(bad);                                              \
        assert_string_equal(bad, name);                                    \
        lloc_ekf_t e_;                                                     \
        const lloc_pose_t p_ = {0, 0, 0};                                  \
        assert_int_equal(lloc_ekf_init(&e_, &c, LLOC_R(0.6), &p_), LLOC_ERR_RANGE); \
    } while (0)
#define GOOD(stmt)                                                         \
    do {                                                                   \
        lloc_ekf_cfg_default(&c);                                          \
        stmt;                                                              \
        assert_int_equal(lloc_ekf_cfg_validate(&c, NULL), LLOC_OK);        \
    } while (0)
    BAD(c.predict_mode = 2u, "ekf.predict_mode");
    BAD(c.predict_mode = 255u, "ekf.predict_mode");
    BAD(c.input_noise_delta = LLOC_R(-1e-6), "ekf.input_noise_delta");
    BAD(c.input_noise_delta = LLOC_R(1.001), "ekf.input_noise_delta");
    BAD(c.input_noise_delta = LLOC_R(NAN), "ekf.input_noise_delta");
    BAD(c.q_floor_xy_m2_s = LLOC_R(-1e-9), "ekf.q_floor_xy_m2_s");
    BAD(c.q_floor_xy_m2_s = LLOC_R(1.5), "ekf.q_floor_xy_m2_s");
    BAD(c.q_floor_xy_m2_s = LLOC_R(NAN), "ekf.q_floor_xy_m2_s");
    BAD(c.q_floor_theta_rad2_s = LLOC_R(-1e-9), "ekf.q_floor_theta_rad2_s");
    BAD(c.q_floor_theta_rad2_s = LLOC_R(INFINITY), "ekf.q_floor_theta_rad2_s");
    BAD(c.q_floor_theta_rad2_s = LLOC_R(NAN), "ekf.q_floor_theta_rad2_s");
    BAD(c.heading_var_rad2 = LLOC_R(0.0), "ekf.heading_var_rad2");
    BAD(c.heading_var_rad2 = LLOC_R(-0.0265), "ekf.heading_var_rad2");
    BAD(c.heading_var_rad2 = LLOC_R(10.5), "ekf.heading_var_rad2");
    BAD(c.heading_var_rad2 = LLOC_R(NAN), "ekf.heading_var_rad2");
    BAD(c.gate_prob = LLOC_R(0.49), "ekf.gate_prob");
    BAD(c.gate_prob = LLOC_R(1.0), "ekf.gate_prob");
    BAD(c.gate_prob = LLOC_R(NAN), "ekf.gate_prob");
    BAD(c.init_sigma_xy_m = LLOC_R(0.0), "ekf.init_sigma_xy_m");
    BAD(c.init_sigma_xy_m = LLOC_R(101.0), "ekf.init_sigma_xy_m");
    BAD(c.init_sigma_xy_m = LLOC_R(NAN), "ekf.init_sigma_xy_m");
    BAD(c.init_sigma_theta_rad = LLOC_R(0.0), "ekf.init_sigma_theta_rad");
    BAD(c.init_sigma_theta_rad = LLOC_R(4.5), "ekf.init_sigma_theta_rad");
    BAD(c.init_sigma_theta_rad = LLOC_R(-INFINITY), "ekf.init_sigma_theta_rad");
    BAD(c.init_sigma_theta_rad = LLOC_R(NAN), "ekf.init_sigma_theta_rad");
    BAD(c.odo_model = 2u, "ekf.odo_model");
    BAD(c.wheel_var_m2_per_m = LLOC_R(-1e-9), "ekf.wheel_var_m2_per_m");
    BAD(c.wheel_var_m2_per_m = LLOC_R(0.11), "ekf.wheel_var_m2_per_m");
    BAD(c.wheel_var_m2_per_m = LLOC_R(NAN), "ekf.wheel_var_m2_per_m");
    BAD(c.turn_var_rad2_per_rad = LLOC_R(-1e-9), "ekf.turn_var_rad2_per_rad");
    BAD(c.turn_var_rad2_per_rad = LLOC_R(NAN), "ekf.turn_var_rad2_per_rad");
    BAD(c.wheel_scale_sigma = LLOC_R(0.21), "ekf.wheel_scale_sigma");
    BAD(c.wheel_scale_sigma = LLOC_R(NAN), "ekf.wheel_scale_sigma");
    BAD(c.track_sigma = LLOC_R(-0.01), "ekf.track_sigma");
    BAD(c.track_sigma = LLOC_R(INFINITY), "ekf.track_sigma");
    BAD(c.map_model = 2u, "ekf.map_model");
    BAD(c.lrf_bias_sigma_m = LLOC_R(-1e-3), "ekf.lrf_bias_sigma_m");
    BAD(c.lrf_bias_sigma_m = LLOC_R(1.5), "ekf.lrf_bias_sigma_m");
    BAD(c.lrf_bias_sigma_m = LLOC_R(NAN), "ekf.lrf_bias_sigma_m");
    /* the documented range ends are accepted */
    GOOD(c.odo_model = LLOC_ODO_PAPER);
    GOOD(c.wheel_var_m2_per_m = LLOC_R(0.1));
    GOOD(c.turn_var_rad2_per_rad = LLOC_R(0.0));
    GOOD(c.wheel_scale_sigma = LLOC_R(0.2));
    GOOD(c.track_sigma = LLOC_R(0.0));
    GOOD(c.map_model = LLOC_MAP_ERR_NOISE);
    GOOD(c.lrf_bias_sigma_m = LLOC_R(1.0));
    GOOD(c.predict_mode = LLOC_PREDICT_EULER);
    GOOD(c.input_noise_delta = LLOC_R(0.0));
    GOOD(c.input_noise_delta = LLOC_R(1.0));
    GOOD(c.q_floor_xy_m2_s = LLOC_R(0.0));
    GOOD(c.q_floor_theta_rad2_s = LLOC_R(1.0));
    GOOD(c.heading_var_rad2 = LLOC_R(10.0));
    GOOD(c.gate_prob = LLOC_R(0.5));
    GOOD(c.gate_prob = LLOC_R(0.99999));
    GOOD(c.init_sigma_xy_m = LLOC_R(100.0));
    GOOD(c.init_sigma_theta_rad = LLOC_R(4.0));
#undef BAD
#undef GOOD
    /* a valid cfg with an invalid track */
    lloc_ekf_cfg_default(&c);
    lloc_ekf_t e;
    const lloc_pose_t p = {0, 0, 0};
    assert_int_equal(lloc_ekf_init(&e, &c, LLOC_R(0.0), &p), LLOC_ERR_RANGE);
    assert_int_equal(lloc_ekf_init(&e, &c, LLOC_R(NAN), &p), LLOC_ERR_RANGE);
    /* set_state refuses a non-finite pose or P, and a non-positive diagonal */
    assert_int_equal(lloc_ekf_init(&e, &c, LLOC_R(0.6), &p), LLOC_OK);
    const lloc_pose_t pn = {LLOC_R(NAN), 0, 0};
    assert_int_equal(lloc_ekf_set_state(&e, &pn, NULL), LLOC_ERR_NONFINITE);
    const lloc_real_t Pbad[9] = {LLOC_R(1e-2), 0, 0, 0, LLOC_R(-1e-2), 0, 0, 0, LLOC_R(1e-2)};
    assert_int_equal(lloc_ekf_set_state(&e, &p, Pbad), LLOC_ERR_NOT_PD);
    /* ... and a P0 with a positive diagonal that is not positive definite (|rho_xy| > 1), or not
     * symmetric: the filter would otherwise start from a covariance no update accepts */
    const lloc_real_t Pcorr[9] = {LLOC_R(1e-2), LLOC_R(1.1e-2), 0, LLOC_R(1.1e-2), LLOC_R(1e-2), 0, 0, 0,
                                  LLOC_R(1e-2)};
    assert_int_equal(lloc_ekf_set_state(&e, &p, Pcorr), LLOC_ERR_NOT_PD);
    const lloc_real_t Pasym[9] = {LLOC_R(1e-2), LLOC_R(5e-3), 0, 0, LLOC_R(1e-2), 0, 0, 0, LLOC_R(1e-2)};
    assert_int_equal(lloc_ekf_set_state(&e, &p, Pasym), LLOC_ERR_NOT_PD);
    assert_near(e.P[0][1], 0.0, 0.0);  /* refused: P unchanged */
    const lloc_real_t Pok[9] = {LLOC_R(1e-2), LLOC_R(5e-3), 0, LLOC_R(5e-3), LLOC_R(1e-2), 0, 0, 0, LLOC_R(1e-2)};
    assert_int_equal(lloc_ekf_set_state(&e, &p, Pok), LLOC_OK);
}

static void test_config_apply_keeps_active(void **state)
{
    (void)state;
    lloc_config_t active, cand, snap;
    memset(&active, 0, sizeof active);
    memset(&cand, 0, sizeof cand);
    lloc_config_default(&active);
    const char *bad = "x";
    assert_int_equal(lloc_config_validate(&active, &bad), LLOC_OK);
    assert_null(bad);
    assert_near(active.ts_s, 0.1, TOL_CFG);
    assert_near(active.odom.track_m, 0.60, TOL_CFG);
    assert_near(active.ekf.input_noise_delta, 0.01, TOL_CFG);
    active.ekf.gate_prob = LLOC_R(0.99);  /* an active config that is not the default */
    memcpy(&snap, &active, sizeof active);
    static const char *const names[] = {"ts_s", "ts_s", "ts_s", "odom.track_m", "odom.wheel_diameter_m",
                                        "ekf.gate_prob", "ekf.heading_var_rad2"};
    for (size_t k = 0; k < sizeof names / sizeof names[0]; ++k) {
        lloc_config_default(&cand);
        switch (k) {
        case 0: cand.ts_s = LLOC_R(0.005); break;
        case 1: cand.ts_s = LLOC_R(1.5); break;
        case 2: cand.ts_s = LLOC_R(NAN); break;
        case 3: cand.odom.track_m = LLOC_R(-1.0); break;
        case 4: cand.odom.wheel_diameter_m = LLOC_R(NAN); break;
        case 5: cand.ekf.gate_prob = LLOC_R(1.0); break;
        default: cand.ekf.heading_var_rad2 = LLOC_R(0.0); break;
        }
        bad = NULL;
        assert_int_equal(lloc_config_validate(&cand, &bad), LLOC_ERR_RANGE);
        assert_string_equal(bad, names[k]);
        bad = NULL;
        assert_int_equal(lloc_config_apply(&active, &cand, &bad), LLOC_ERR_RANGE);
        assert_string_equal(bad, names[k]);
        assert_memory_equal(&active, &snap, sizeof active);
    }
    /* a valid candidate replaces the active config */
    lloc_config_default(&cand);
    cand.ekf.heading_var_rad2 = LLOC_R(0.05);
    assert_int_equal(lloc_config_apply(&active, &cand, &bad), LLOC_OK);
    assert_null(bad);
    assert_memory_equal(&active, &cand, sizeof active);
    assert_int_equal(lloc_config_apply(NULL, &cand, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_config_apply(&active, NULL, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_config_validate(NULL, NULL), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_motion_jacobians_euler),
        cmocka_unit_test(test_motion_jacobians_midpoint),
        cmocka_unit_test(test_motion_modes_differ),
        cmocka_unit_test(test_line_jacobian_fd),
        cmocka_unit_test(test_line_map_cov_fd),
        cmocka_unit_test(test_predict_straight_and_rotation),
        cmocka_unit_test(test_predict_noise_floor_standing),
        cmocka_unit_test(test_predict_input_noise_by_hand),
        cmocka_unit_test(test_unseen_motion_by_hand),
        cmocka_unit_test(test_line_update_normal_only),
        cmocka_unit_test(test_line_innovation_wraps),
        cmocka_unit_test(test_line_opposite_normal_same_update),
        cmocka_unit_test(test_line_map_cov_weakens_update),
        cmocka_unit_test(test_heading_update_wraps),
        cmocka_unit_test(test_chi2_quantiles),
        cmocka_unit_test(test_gate_line),
        cmocka_unit_test(test_gate_heading),
        cmocka_unit_test(test_nonfinite_rejected),
        cmocka_unit_test(test_not_pd_rejected),
        cmocka_unit_test(test_null_args),
        cmocka_unit_test(test_robust_random_steps),
        cmocka_unit_test(test_robust_huge_prior_tiny_noise),
        cmocka_unit_test(test_precise_line_on_uncertain_pose),
        cmocka_unit_test(test_cfg_defaults),
        cmocka_unit_test(test_cfg_validate_each_field),
        cmocka_unit_test(test_config_apply_keeps_active),
    };
    return cmocka_run_group_tests_name("ekf", tests, NULL, NULL);
}
