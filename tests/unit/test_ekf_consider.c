/* EKF consider states and the odometry noise model (docs/ekf.md, "Map error as a bias",
 * "Odometry noise"): a map line's error is a bias, so fusing the same wall again yields only what
 * is new; a first-scan map shares its build pose's error; the odometry's variance grows with the
 * distance, whatever the cycle rate. Closed with a Monte-Carlo over perturbed maps: NEES inside its
 * 95 % chi-square band for an exact map, maps off by 0.5 deg / 2 cm and by 1 deg / 5 cm, and a
 * first-scan map; the same runs with the map error as fresh noise fall far outside it. */
#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/map.h"

#define PI_D 3.14159265358979323846
#define DEG_D (PI_D / 180.0)
#define TRACK_M 0.6

/* big state: static, not on a cmocka test's stack */
static lloc_map_t g_map;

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

static void prv_make(lloc_ekf_t *e, const lloc_ekf_cfg_t *cfg, double x, double y, double th, double var_xy,
                     double var_th)
{
    const lloc_pose_t p = {LLOC_R(x), LLOC_R(y), LLOC_R(th)};
    assert_int_equal(lloc_ekf_init(e, cfg, LLOC_R(TRACK_M), &p), LLOC_OK);
    const lloc_real_t P0[9] = {LLOC_R(var_xy), 0, 0, 0, LLOC_R(var_xy), 0, 0, 0, LLOC_R(var_th)};
    assert_int_equal(lloc_ekf_set_state(e, &p, P0), LLOC_OK);
}

/* The room of the Monte-Carlo: 6 m x 4 m around the origin, four walls (alpha, r, end points). */
static const double k_walls[4][6] = {
    {0.0, 3.0, 3.0, -2.0, 3.0, 2.0},            /* x = 3 */
    {PI_D, 3.0, -3.0, 2.0, -3.0, -2.0},         /* x = -3 */
    {0.5 * PI_D, 2.0, 3.0, 2.0, -3.0, 2.0},     /* y = 2 */
    {-0.5 * PI_D, 2.0, -3.0, -2.0, 3.0, -2.0},  /* y = -2 */
};

/* A map of the room, wall j off by dalpha[j], dr[j] (NULL: exact), each with covariance cov[j]. */
static void prv_room_map(lloc_map_t *map, const double *dalpha, const double *dr, const lloc_cov2_t *cov)
{
    lloc_map_init(map);
    for (int j = 0; j < 4; ++j) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = LLOC_R(k_walls[j][2]);
        s.p1.y_m = LLOC_R(k_walls[j][3]);
        s.p2.x_m = LLOC_R(k_walls[j][4]);
        s.p2.y_m = LLOC_R(k_walls[j][5]);
        s.line = prv_nline(k_walls[j][0] + (dalpha ? dalpha[j] : 0.0), k_walls[j][1] + (dr ? dr[j] : 0.0), 0, 0, 0);
        s.line.cov = cov[j];
        assert_int_equal(lloc_map_add(map, &s), LLOC_OK);
    }
}

/* (psi, rho) of world line (alpha, r) seen from pose x (double; r - x.n > 0 inside the room). */
static void prv_observe(const double x[3], double alpha, double r, double *psi, double *rho)
{
    double p = alpha - x[2];
    double d = r - x[0] * cos(alpha) - x[1] * sin(alpha);
    if (d < 0.0) {
        d = -d;
        p += PI_D;
    }
    *psi = atan2(sin(p), cos(p));
    *rho = d;
}

/* ---- 1. a single update: consider = noise ---------------------------------------------------- */

/* A line never fused before has no correlation with the pose: its first update is exactly the
 * update with the map's covariance as noise. */
static void test_first_update_equals_noise(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.lrf_bias_sigma_m = LLOC_R(0.0);
    const lloc_cov2_t c = {LLOC_R(3e-5), LLOC_R(2e-5), LLOC_R(4e-4)};
    const lloc_cov2_t cs[4] = {c, c, c, c};
    prv_room_map(&g_map, NULL, NULL, cs);
    lloc_ekf_t a, b;
    prv_make(&a, &cfg, 0.3, -0.2, 0.4, 1e-3, 1e-3);
    prv_make(&b, &cfg, 0.3, -0.2, 0.4, 1e-3, 1e-3);
    const double x[3] = {0.31, -0.18, 0.41};
    double psi, rho;
    prv_observe(x, k_walls[0][0], k_walls[0][1], &psi, &rho);
    const lloc_nline_t z = prv_nline(psi, rho, 1e-5, 0.0, 1e-5);
    lloc_ekf_rec_t ra, rb;
    assert_int_equal(lloc_ekf_update_map_line(&a, &z, &g_map, 0u, &ra), LLOC_OK);
    assert_int_equal(lloc_ekf_update_line(&b, &z, &g_map.store[0].line, &rb), LLOC_OK);
    for (int i = 0; i < 3; ++i) {
        assert_near(a.x[i], b.x[i], 1e-6);
        for (int j = 0; j < 3; ++j) {
            assert_near(a.P[i][j], b.P[i][j], 1e-6 * fabs((double)b.P[i][j]) + 1e-12);
        }
    }
    assert_near(ra.nis, rb.nis, 1e-4 * (double)rb.nis + 1e-9);
    /* the line now has a slot with a non-zero cross-covariance */
    int used = 0;
    for (size_t k = 0; k < LLOC_CFG_EKF_CONSIDER_SLOTS; ++k) {
        if (a.cs.slots.map_idx[k] == 0u) {
            used++;
            assert_true(fabs((double)a.cs.slot_C[k][LLOC_IX][1]) > 1e-7);
        }
    }
    assert_int_equal(used, 1);
    assert_int_equal(a.stats.line_fused, 1);
}

/* ---- 2. the same wall again and again --------------------------------------------------------- */

/* A robot standing in the room fuses the same two walls 300 times with precise measurements.
 * x is seen on one wall only (x = 3): with the map's error as a bias, var(x) stays at that wall's
 * map variance; as fresh noise it falls as 1/N far below it -- the overconfidence this guards. */
static void test_given_map_floor(void **state)
{
    (void)state;
    const double var_r = 1e-4;  /* each wall's r known to 1 cm */
    const lloc_cov2_t c = {LLOC_R(1e-6), LLOC_R(0.0), LLOC_R(var_r)};
    const lloc_cov2_t cs[4] = {c, c, c, c};
    prv_room_map(&g_map, NULL, NULL, cs);
    double pxx[2];
    for (int model = 0; model < 2; ++model) {
        lloc_ekf_cfg_t cfg;
        lloc_ekf_cfg_default(&cfg);
        cfg.map_model = model == 0 ? LLOC_MAP_ERR_NOISE : LLOC_MAP_ERR_CONSIDER;
        cfg.lrf_bias_sigma_m = LLOC_R(0.0);
        lloc_ekf_t e;
        prv_make(&e, &cfg, 0.0, 0.0, 0.0, 0.01, 0.01);
        const double x[3] = {0.0, 0.0, 0.0};
        for (int k = 0; k < 300; ++k) {
            for (uint16_t j = 0; j < 4u; j += 2u) {  /* walls x = 3 and y = 2 */
                double psi, rho;
                prv_observe(x, k_walls[j][0], k_walls[j][1], &psi, &rho);
                const lloc_nline_t z = prv_nline(psi, rho, 1e-6, 0.0, 1e-6);
                assert_int_equal(lloc_ekf_update_map_line(&e, &z, &g_map, j, NULL), LLOC_OK);
            }
        }
        pxx[model] = (double)e.P[0][0];
    }
    print_message("# one wall fused 300 times, map var(r) %.3g: P_xx consider %.3g, as noise %.3g m^2\n", var_r,
                  pxx[1], pxx[0]);
    assert_true(pxx[1] > 0.95 * var_r && pxx[1] < 1.05 * var_r);
    assert_true(pxx[0] < var_r / 50.0);
}

/* An anchored (first-scan) map seen again from the pose it was built from: the robot learns
 * nothing about where the map is, so P stays at the build pose's covariance. */
static void test_anchor_standing_learns_nothing(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.lrf_bias_sigma_m = LLOC_R(0.0);
    lloc_ekf_t e;
    const double var0 = 0.05 * 0.05;
    prv_make(&e, &cfg, 0.2, 0.1, 0.1, var0, var0);
    const double x[3] = {0.2, 0.1, 0.1};
    lloc_segment_t seg[4];
    for (int j = 0; j < 4; ++j) {
        double psi, rho;
        prv_observe(x, k_walls[j][0], k_walls[j][1], &psi, &rho);
        memset(&seg[j], 0, sizeof seg[j]);
        seg[j].line = prv_nline(psi, rho, 1e-6, 0.0, 1e-6);
        /* end points: the foot of the normal +- 1 m along the line */
        const double fx = rho * cos(psi), fy = rho * sin(psi);
        seg[j].p1.x_m = LLOC_R(fx - sin(psi));
        seg[j].p1.y_m = LLOC_R(fy + cos(psi));
        seg[j].p2.x_m = LLOC_R(fx + sin(psi));
        seg[j].p2.y_m = LLOC_R(fy - cos(psi));
    }
    lloc_pose_t pose;
    lloc_ekf_get_pose(&e, &pose);
    size_t added = 0;
    assert_int_equal(lloc_map_build_anchored(&g_map, seg, 4u, &pose, &e.P[0][0], &added), LLOC_OK);
    assert_int_equal(added, 4u);
    assert_int_equal(g_map.anchor.on, 1u);
    lloc_ekf_consider_anchor(&e, &g_map.anchor);
    /* the state is now the pose in the map's frame, where the robot is exactly at its origin */
    assert_true((double)e.P[0][0] <= 1.01 * (double)LLOC_EKF_ANCHOR_P_M2);
    for (int k = 0; k < 100; ++k) {
        for (uint16_t j = 0; j < 4u; ++j) {
            assert_int_equal(lloc_ekf_update_map_line(&e, &seg[j].line, &g_map, j, NULL), LLOC_OK);
        }
    }
    lloc_real_t Pw[3][3];
    lloc_ekf_world_cov(&e, Pw);
    print_message("# anchored map seen from its build pose 100 times: world P diag %.3g %.3g %.3g (P0 %.3g)\n",
                  (double)Pw[0][0], (double)Pw[1][1], (double)Pw[2][2], var0);
    for (int i = 0; i < 3; ++i) {
        assert_true((double)Pw[i][i] > 0.95 * var0);
        assert_true((double)Pw[i][i] < 1.05 * var0);
    }
    /* the same map without its anchor (lines placed as if the pose were exact) claims millimetres */
    g_map.anchor.on = 0u;
    lloc_ekf_t f;
    prv_make(&f, &cfg, 0.2, 0.1, 0.1, var0, var0);
    for (int k = 0; k < 100; ++k) {
        for (uint16_t j = 0; j < 4u; ++j) {
            assert_int_equal(lloc_ekf_update_map_line(&f, &seg[j].line, &g_map, j, NULL), LLOC_OK);
        }
    }
    assert_true((double)f.P[0][0] < 0.01 * var0);
    /* the whole covariance of an anchored line: its own + G P G^T */
    g_map.anchor.on = 1u;
    lloc_cov2_t tot;
    assert_int_equal(lloc_map_line_cov_total(&g_map, 2u, &tot), LLOC_OK);
    assert_true((double)tot.aa > 0.95 * var0);  /* alpha = psi + theta0 */
}

/* ---- 3. odometry noise ------------------------------------------------------------------------ */

static lloc_odom_delta_t prv_delta(double dl, double dr, double dt)
{
    lloc_odom_delta_t d;
    d.d_left_m = LLOC_R(dl);
    d.d_right_m = LLOC_R(dr);
    d.ds_m = LLOC_R(0.5 * (dl + dr));
    d.dtheta_rad = LLOC_R((dr - dl) / TRACK_M);
    d.dt_s = LLOC_R(dt);
    return d;
}

/* One step of the distance model by hand (Euler, theta 0, no floors, no systematic part):
 * dl = 0.1, dr = 0.2, k = 1e-4 m: Q = diag(1e-5, 2e-5); dth = 1/6, turn var 1e-4/6;
 * W = [[.5, .5], [0, 0], [-1/L, 1/L]], g = [0, 0, 1] (Euler);
 * P = W Q W^T + g q g^T: xx = .25 (3e-5), x-th = .5 (2e-5 - 1e-5)/L, th-th = 3e-5/L^2 + 1e-4/6. */
static void test_distance_model_by_hand(void **state)
{
    (void)state;
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.predict_mode = LLOC_PREDICT_EULER;
    cfg.q_floor_xy_m2_s = LLOC_R(0.0);
    cfg.q_floor_theta_rad2_s = LLOC_R(0.0);
    cfg.wheel_scale_sigma = LLOC_R(0.0);
    cfg.track_sigma = LLOC_R(0.0);
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 1e-12, 1e-12);
    const lloc_odom_delta_t d = prv_delta(0.1, 0.2, 0.1);
    assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
    const double L = TRACK_M;
    assert_near(e.P[0][0], 0.25 * 3e-5, 1e-10);
    assert_near(e.P[0][2], 0.5 * 1e-5 / L, 1e-10);
    assert_near(e.P[2][2], 3e-5 / (L * L) + 1e-4 / 6.0, 1e-9);
    assert_near(e.P[1][1], 0.0, 1e-10);
    /* the systematic part: a straight metre with 1 % scale error per wheel adds (1 cm)^2 / 2 to x
     * (both wheels independent, each half of s) and correlates x with both scale errors */
    cfg.wheel_var_m2_per_m = LLOC_R(0.0);
    cfg.turn_var_rad2_per_rad = LLOC_R(0.0);
    cfg.wheel_scale_sigma = LLOC_R(0.01);
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 1e-12, 1e-12);
    for (int k = 0; k < 10; ++k) {
        const lloc_odom_delta_t s = prv_delta(0.1, 0.1, 0.1);
        assert_int_equal(lloc_ekf_predict(&e, &s), LLOC_OK);
    }
    assert_near(e.P[0][0], 0.5 * 1e-4, 1e-8);
    assert_near(e.cs.odo_C[0][LLOC_ODO_C_SCALE_L], 0.5 * 1e-4, 1e-8);
    assert_near(e.cs.odo_C[0][LLOC_ODO_C_SCALE_R], 0.5 * 1e-4, 1e-8);
    /* systematic errors add up linearly, not as a random walk: 10 m gives 100x the variance of 1 m */
    for (int k = 0; k < 90; ++k) {
        const lloc_odom_delta_t s = prv_delta(0.1, 0.1, 0.1);
        assert_int_equal(lloc_ekf_predict(&e, &s), LLOC_OK);
    }
    assert_near(e.P[0][0], 100.0 * 0.5 * 1e-4, 1e-6);
}

/* The final P of one trajectory (a straight, an arc, a turn on the spot, a straight) driven at
 * rate_hz with the given model. */
static void prv_drive(uint8_t odo_model, double rate_hz, lloc_real_t P[3][3])
{
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.odo_model = odo_model;
    lloc_ekf_t e;
    prv_make(&e, &cfg, 0.0, 0.0, 0.0, 1e-6, 1e-6);
    const double dt = 1.0 / rate_hz;
    /* legs: (left speed, right speed, duration) in m/s and s */
    static const double legs[4][3] = {{0.5, 0.5, 4.0}, {0.3, 0.5, 5.0}, {-0.3, 0.3, 3.0}, {0.4, 0.4, 4.0}};
    for (int l = 0; l < 4; ++l) {
        const int n = (int)lround(legs[l][2] * rate_hz);
        for (int k = 0; k < n; ++k) {
            const lloc_odom_delta_t d = prv_delta(legs[l][0] * dt, legs[l][1] * dt, dt);
            assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
        }
    }
    memcpy(P, e.P, sizeof e.P);
}

/* The distance model gives the same final covariance whatever the cycle rate (within 10 %); the
 * paper's delta d^2 per cycle gives 5x less variance at 50 Hz than at 10 Hz. */
static void test_rate_independent(void **state)
{
    (void)state;
    lloc_real_t P10[3][3], P50[3][3], Q10[3][3], Q50[3][3];
    prv_drive(LLOC_ODO_DISTANCE, 10.0, P10);
    prv_drive(LLOC_ODO_DISTANCE, 50.0, P50);
    prv_drive(LLOC_ODO_PAPER, 10.0, Q10);
    prv_drive(LLOC_ODO_PAPER, 50.0, Q50);
    print_message("# final P diag at 10 / 50 Hz: distance model %.4g %.4g %.4g / %.4g %.4g %.4g; "
                  "paper %.4g %.4g %.4g / %.4g %.4g %.4g\n",
                  (double)P10[0][0], (double)P10[1][1], (double)P10[2][2], (double)P50[0][0], (double)P50[1][1],
                  (double)P50[2][2], (double)Q10[0][0], (double)Q10[1][1], (double)Q10[2][2], (double)Q50[0][0],
                  (double)Q50[1][1], (double)Q50[2][2]);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            const double scale = sqrt((double)P10[i][i] * (double)P10[j][j]);
            assert_near(P50[i][j], P10[i][j], 0.10 * scale);
        }
        assert_true((double)Q50[i][i] < 0.3 * (double)Q10[i][i]);
    }
}

/* ---- 4. Monte-Carlo over perturbed maps -------------------------------------------------------- */

#define MC_RUNS 40        /* given maps */
#define MC_RUNS_FIRST 200 /* first-scan maps: the anchor's error is drawn once per run and stays */
/* A first-scan map placed from a pose known to 5 cm / 2.9 deg (the default ekf.init_sigma_*). */
#define MC_INIT_FIRST 0.05
#define MC_STEPS 300
#define MC_TS 0.1
#define MC_SIG_PSI 0.005   /* measured line noise, rad */
#define MC_SIG_RHO 0.005   /* m */
#define MC_SIG_BIAS 0.01   /* per-wall LRF range bias, m (given maps) */
#define MC_HEAD_VAR 0.0265 /* the paper's camera, every other step */

typedef struct {
    double sigma_perp_m;   /* survey accuracy of the given map (1 sigma) */
    double sigma_angle_rad;
    int first_scan;        /* 1: the map is built from the first scan at the estimated pose */
    uint8_t map_model;
    int runs;
    double init_sigma;     /* of x, y (m) and theta (rad) at the start */
} mc_case_t;

typedef struct {
    double anees_time;     /* ANEES averaged over steps */
    double inside_share;   /* share of steps whose ANEES lies in the band */
    double lo, hi;         /* the 95 % band of ANEES over the runs (3 dof) */
    double pos_rms_m;
    double pos_sd_m;       /* what the filter claims, RMS over runs and steps */
} mc_result_t;

/* chi-square quantile by Wilson-Hilferty (accurate to < 1 % at these dof). */
static double prv_chi2_wh(double dof, double z)
{
    const double a = 2.0 / (9.0 * dof);
    const double t = 1.0 - a + z * sqrt(a);
    return dof * t * t * t;
}

/* The wheel speeds of the loop at time t: 3.6 m straights at 0.5 m/s, 90 deg turns on the spot
 * at 1 rad/s, around a 3.6 m x 2 m rectangle. */
static void prv_loop_input(double t, double *vl, double *vr)
{
    const double t_long = 3.6 / 0.5, t_short = 2.0 / 0.5, t_turn = 0.5 * PI_D;
    const double period = 2.0 * (t_long + t_short + 2.0 * t_turn);
    double u = fmod(t, period);
    const double seq[4] = {t_long, t_turn, t_short, t_turn};
    for (int k = 0; k < 8; ++k) {
        const double d = seq[k % 4];
        if (u < d) {
            const bool turn = (k % 2) == 1;
            *vl = turn ? -0.3 : 0.5;
            *vr = turn ? 0.3 : 0.5;
            return;
        }
        u -= d;
    }
    *vl = *vr = 0.5;
}

/* Midpoint motion in double with the true wheel travel and track. */
static void prv_truth_step(double x[3], double dl, double dr, double track, double dth_noise)
{
    const double s = 0.5 * (dl + dr);
    const double dth = (dr - dl) / track + dth_noise;
    const double thm = x[2] + 0.5 * dth;
    x[0] += s * cos(thm);
    x[1] += s * sin(thm);
    x[2] = atan2(sin(x[2] + dth), cos(x[2] + dth));
}

/* Draw (da, dr) from the survey covariance of wall j (lloc_map_line_from_survey's model). */
static void prv_draw_wall_error(lloc_rng_t *rng, int j, double sp, double sa, double *da, double *dr,
                                lloc_cov2_t *cov)
{
    const lloc_point_t p1 = {LLOC_R(k_walls[j][2]), LLOC_R(k_walls[j][3])};
    const lloc_point_t p2 = {LLOC_R(k_walls[j][4]), LLOC_R(k_walls[j][5])};
    lloc_nline_t l;
    assert_int_equal(lloc_map_line_from_survey(&p1, &p2, LLOC_R(sp), LLOC_R(sa), &l), LLOC_OK);
    *cov = l.cov;
    const double n1 = lloc_rng_normal(rng), n2 = lloc_rng_normal(rng);
    /* offset at the midpoint and angle, independent; r = n . m moves by offset + k dalpha */
    const double mx = 0.5 * (k_walls[j][2] + k_walls[j][4]), my = 0.5 * (k_walls[j][3] + k_walls[j][5]);
    const double k = -sin(k_walls[j][0]) * mx + cos(k_walls[j][0]) * my;
    *da = sa * n1;
    *dr = sp * n2 + k * *da;
}

/* Robot-frame segments of the four walls measured from the true pose (the first scan). */
static void prv_first_scan(lloc_rng_t *rng, const double xt[3], lloc_segment_t seg[4])
{
    for (int j = 0; j < 4; ++j) {
        double psi, rho;
        prv_observe(xt, k_walls[j][0], k_walls[j][1], &psi, &rho);
        psi += MC_SIG_PSI * lloc_rng_normal(rng);
        rho += MC_SIG_RHO * lloc_rng_normal(rng);
        memset(&seg[j], 0, sizeof seg[j]);
        seg[j].line = prv_nline(psi, rho, MC_SIG_PSI * MC_SIG_PSI, 0.0, MC_SIG_RHO * MC_SIG_RHO);
        const double fx = rho * cos(psi), fy = rho * sin(psi);
        seg[j].p1.x_m = LLOC_R(fx - sin(psi));
        seg[j].p1.y_m = LLOC_R(fy + cos(psi));
        seg[j].p2.x_m = LLOC_R(fx + sin(psi));
        seg[j].p2.y_m = LLOC_R(fy - cos(psi));
    }
}

/* The filter's start: the true start pose plus a draw from P0; the map, given or first-scan. */
static void prv_mc_start(const mc_case_t *mc, lloc_rng_t *rng, const lloc_ekf_cfg_t *cfg, const double xt[3],
                         double wall_bias[4], lloc_ekf_t *e)
{
    const double s0 = mc->init_sigma;
    prv_make(e, cfg, xt[0] + s0 * lloc_rng_normal(rng), xt[1] + s0 * lloc_rng_normal(rng),
             xt[2] + s0 * lloc_rng_normal(rng), s0 * s0, s0 * s0);
    if (mc->first_scan) {
        lloc_segment_t seg[4];
        prv_first_scan(rng, xt, seg);
        lloc_pose_t pose;
        lloc_ekf_get_pose(e, &pose);
        size_t added = 0;
        assert_int_equal(lloc_map_build_anchored(&g_map, seg, 4u, &pose, &e->P[0][0], &added), LLOC_OK);
        lloc_ekf_consider_anchor(e, &g_map.anchor);
        for (int j = 0; j < 4; ++j) {
            wall_bias[j] = 0.0;  /* a map measured by the same LRF holds its bias: see the file comment */
        }
        return;
    }
    double da[4], dr[4];
    lloc_cov2_t cov[4];
    for (int j = 0; j < 4; ++j) {
        prv_draw_wall_error(rng, j, mc->sigma_perp_m, mc->sigma_angle_rad, &da[j], &dr[j], &cov[j]);
        wall_bias[j] = MC_SIG_BIAS * lloc_rng_normal(rng);
    }
    prv_room_map(&g_map, da, dr, cov);
}

static void prv_monte_carlo(const mc_case_t *mc, uint64_t seed, mc_result_t *res)
{
    static double anees[MC_STEPS];
    memset(anees, 0, sizeof anees);
    double se2 = 0.0, sp2 = 0.0;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    lloc_ekf_cfg_t cfg;
    lloc_ekf_cfg_default(&cfg);
    cfg.map_model = mc->map_model;
    cfg.lrf_bias_sigma_m = LLOC_R(mc->first_scan ? 0.0 : MC_SIG_BIAS);
    for (int run = 0; run < mc->runs; ++run) {
        double xt[3] = {-1.8, -1.0, 0.0};
        /* this run's odometry errors, drawn from the filter's own model */
        const double el = (double)cfg.wheel_scale_sigma * lloc_rng_normal(&rng);
        const double er = (double)cfg.wheel_scale_sigma * lloc_rng_normal(&rng);
        const double et = (double)cfg.track_sigma * lloc_rng_normal(&rng);
        double bias[4];
        lloc_ekf_t e;
        prv_mc_start(mc, &rng, &cfg, xt, bias, &e);
        for (int k = 0; k < MC_STEPS; ++k) {
            double vl, vr;
            prv_loop_input(k * MC_TS, &vl, &vr);
            const double dl = vl * MC_TS, dr = vr * MC_TS;
            const double wl = sqrt((double)cfg.wheel_var_m2_per_m * fabs(dl)) * lloc_rng_normal(&rng);
            const double wr = sqrt((double)cfg.wheel_var_m2_per_m * fabs(dr)) * lloc_rng_normal(&rng);
            const double wt = sqrt((double)cfg.turn_var_rad2_per_rad * fabs((dr - dl) / TRACK_M)) *
                              lloc_rng_normal(&rng);
            prv_truth_step(xt, dl * (1.0 + el) + wl, dr * (1.0 + er) + wr, TRACK_M * (1.0 + et), wt);
            const lloc_odom_delta_t d = prv_delta(dl, dr, MC_TS);
            assert_int_equal(lloc_ekf_predict(&e, &d), LLOC_OK);
            for (uint16_t j = 0; j < 4u; ++j) {
                double psi, rho;
                prv_observe(xt, k_walls[j][0], k_walls[j][1], &psi, &rho);
                if (fabs(atan2(sin(psi), cos(psi))) > 0.6 * PI_D) {
                    continue;  /* behind the robot: the LRF sees 216 deg at most */
                }
                const lloc_nline_t z = prv_nline(psi + MC_SIG_PSI * lloc_rng_normal(&rng),
                                                 rho + bias[j] + MC_SIG_RHO * lloc_rng_normal(&rng),
                                                 MC_SIG_PSI * MC_SIG_PSI, 0.0, MC_SIG_RHO * MC_SIG_RHO);
                const lloc_status_t st = lloc_ekf_update_map_line(&e, &z, &g_map, j, NULL);
                assert_true(st == LLOC_OK || st == LLOC_ERR_GATE);  /* a gated tail draw is allowed */
            }
            if ((k % 2) == 1) {
                const double h = xt[2] + sqrt(MC_HEAD_VAR) * lloc_rng_normal(&rng);
                const lloc_status_t st = lloc_ekf_update_heading(&e, LLOC_R(atan2(sin(h), cos(h))), LLOC_R(MC_HEAD_VAR), NULL);
                assert_true(st == LLOC_OK || st == LLOC_ERR_GATE);
            }
            const double ev[3] = {(double)e.x[0] - xt[0], (double)e.x[1] - xt[1],
                                  atan2(sin((double)e.x[2] - xt[2]), cos((double)e.x[2] - xt[2]))};
            /* e^T P^-1 e by the adjugate (double) */
            lloc_real_t Pw[3][3];
            lloc_ekf_world_cov(&e, Pw);  /* = P without an anchored map */
            double P[3][3];
            for (int i = 0; i < 3; ++i) {
                for (int j = 0; j < 3; ++j) {
                    P[i][j] = (double)Pw[i][j];
                }
            }
            const double c00 = P[1][1] * P[2][2] - P[1][2] * P[2][1], c01 = P[0][2] * P[2][1] - P[0][1] * P[2][2],
                         c02 = P[0][1] * P[1][2] - P[0][2] * P[1][1], c11 = P[0][0] * P[2][2] - P[0][2] * P[2][0],
                         c12 = P[0][2] * P[1][0] - P[0][0] * P[1][2], c22 = P[0][0] * P[1][1] - P[0][1] * P[1][0];
            const double det = P[0][0] * c00 + P[0][1] * (P[1][2] * P[2][0] - P[1][0] * P[2][2]) +
                               P[0][2] * (P[1][0] * P[2][1] - P[1][1] * P[2][0]);
            const double q = (ev[0] * (c00 * ev[0] + c01 * ev[1] + c02 * ev[2]) +
                              ev[1] * (c01 * ev[0] + c11 * ev[1] + c12 * ev[2]) +
                              ev[2] * (c02 * ev[0] + c12 * ev[1] + c22 * ev[2])) / det;
            anees[k] += q / mc->runs;
            se2 += ev[0] * ev[0] + ev[1] * ev[1];
            sp2 += P[0][0] + P[1][1];
        }
    }
    res->lo = prv_chi2_wh(3.0 * mc->runs, -1.959964) / mc->runs;
    res->hi = prv_chi2_wh(3.0 * mc->runs, 1.959964) / mc->runs;
    double sum = 0.0;
    int inside = 0;
    for (int k = 0; k < MC_STEPS; ++k) {
        sum += anees[k];
        inside += (anees[k] >= res->lo && anees[k] <= res->hi) ? 1 : 0;
    }
    res->anees_time = sum / MC_STEPS;

    res->inside_share = (double)inside / MC_STEPS;
    res->pos_rms_m = sqrt(se2 / (mc->runs * MC_STEPS));
    res->pos_sd_m = sqrt(sp2 / (mc->runs * MC_STEPS));
}

static void prv_mc_report(const char *name, const mc_result_t *r)
{
    print_message("# MC %-28s ANEES %.3f (band [%.3f, %.3f]), %.0f %% of steps inside; position RMS %.1f mm, "
                  "claimed %.1f mm\n",
                  name, r->anees_time, r->lo, r->hi, 100.0 * r->inside_share, 1000.0 * r->pos_rms_m,
                  1000.0 * r->pos_sd_m);
}

static void prv_mc_consistent(const char *name, const mc_case_t *mc, uint64_t seed)
{
    mc_result_t r;
    prv_monte_carlo(mc, seed, &r);
    prv_mc_report(name, &r);
    assert_true(r.anees_time >= r.lo && r.anees_time <= r.hi);
    assert_true(r.inside_share >= 0.85);
}

static void test_mc_exact_map(void **state)
{
    (void)state;
    const mc_case_t mc = {0.0, 0.0, 0, LLOC_MAP_ERR_CONSIDER, MC_RUNS, 0.05};
    prv_mc_consistent("exact map", &mc, 101u);
}

static void test_mc_map_2cm_half_deg(void **state)
{
    (void)state;
    const mc_case_t mc = {0.02, 0.5 * DEG_D, 0, LLOC_MAP_ERR_CONSIDER, MC_RUNS, 0.05};
    prv_mc_consistent("map 2 cm / 0.5 deg", &mc, 102u);
}

static void test_mc_map_5cm_one_deg(void **state)
{
    (void)state;
    const mc_case_t mc = {0.05, 1.0 * DEG_D, 0, LLOC_MAP_ERR_CONSIDER, MC_RUNS, 0.05};
    prv_mc_consistent("map 5 cm / 1 deg", &mc, 103u);
}

static void test_mc_first_scan_map(void **state)
{
    (void)state;
    const mc_case_t mc = {0.0, 0.0, 1, LLOC_MAP_ERR_CONSIDER, MC_RUNS_FIRST, MC_INIT_FIRST};
    prv_mc_consistent("first-scan map", &mc, 104u);
}

/* The same runs with the map error as fresh noise in every update: far overconfident. */
static void test_mc_noise_model_overconfident(void **state)
{
    (void)state;
    const mc_case_t given = {0.02, 0.5 * DEG_D, 0, LLOC_MAP_ERR_NOISE, MC_RUNS, 0.05};
    mc_result_t r;
    prv_monte_carlo(&given, 102u, &r);
    prv_mc_report("map 2 cm / 0.5 deg as noise", &r);
    assert_true(r.anees_time > 3.0 * r.hi);
    /* a first-scan map placed from an exactly known pose (the anchor does not hide the rest):
     * consistent with the consider state, overconfident as noise */
    const mc_case_t first_c = {0.0, 0.0, 1, LLOC_MAP_ERR_CONSIDER, MC_RUNS_FIRST, 0.001};
    prv_monte_carlo(&first_c, 105u, &r);
    prv_mc_report("first-scan map, start known", &r);
    assert_true(r.anees_time >= r.lo && r.anees_time <= r.hi);
    const mc_case_t first = {0.0, 0.0, 1, LLOC_MAP_ERR_NOISE, MC_RUNS_FIRST, 0.001};
    prv_monte_carlo(&first, 105u, &r);
    prv_mc_report("first-scan map, start known, as noise", &r);
    assert_true(r.anees_time > 2.0 * r.hi);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_update_equals_noise),
        cmocka_unit_test(test_given_map_floor),
        cmocka_unit_test(test_anchor_standing_learns_nothing),
        cmocka_unit_test(test_distance_model_by_hand),
        cmocka_unit_test(test_rate_independent),
        cmocka_unit_test(test_mc_exact_map),
        cmocka_unit_test(test_mc_map_2cm_half_deg),
        cmocka_unit_test(test_mc_map_5cm_one_deg),
        cmocka_unit_test(test_mc_first_scan_map),
        cmocka_unit_test(test_mc_noise_model_overconfident),
    };
    return cmocka_run_group_tests_name("ekf_consider", tests, NULL, NULL);
}
