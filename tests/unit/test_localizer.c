/* The localizer cycle: a simulated differential-drive robot (exact arcs, encoder counters with
 * an injected wheel-radius error) in a rectangular room, LMS-like 361-beam scans ray-cast from the
 * true sensor pose (-90..+90 deg, 0.5 deg, whole mm, 10 mm noise); then odometry-only kinematics,
 * LRF localization vs odometry drift, the map from the first scan, a given map, heading fusion,
 * stale/repeated/late inputs, the latency split, the LRF mount, and bad input. */
#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "lineloc/localizer.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)

/* Tolerances (float build). */
#define TOL_ODOM_M 2e-4            /* odometry-only vs an independent double integration */
#define TOL_ODOM_RAD 2e-4
#define LRF_MAX_ERR_M 0.025        /* LRF localization, worst position error over the run */
#define LRF_MAX_ERR_RAD 0.01
#define ODOM_DRIFT_MIN_M 0.20      /* odometry alone must be at least this far off at the end */
#define MAP_TOL_PSI_RAD 0.01       /* map built from the first scan vs the true walls */
#define MAP_TOL_R_M 0.01
#define CONVERGE_M 0.01            /* given map, stationary, wrong start */
#define CONVERGE_RAD 0.005
#define HEADING_TOL_RAD 1e-5       /* heading update vs the closed form */
#define LATENCY_ON_MAX_M 0.01      /* latency split, scan at mid-cycle */
#define MOUNT_TOL_M 0.01           /* LRF at 0.2 m vs at 0: same pose */

/* ---- the world ------------------------------------------------------------------------------ */

/* A 6 m x 4 m room, walls as segments (world frame). */
static const double k_room[4][4] = {
    {-3.0, -2.0, 3.0, -2.0}, {3.0, -2.0, 3.0, 2.0}, {3.0, 2.0, -3.0, 2.0}, {-3.0, 2.0, -3.0, -2.0}};
/* The same room with its north-east corner cut away (an L: no symmetry), for lost and found. */
static const double k_lroom[6][4] = {{-3.0, -2.0, 3.0, -2.0}, {3.0, -2.0, 3.0, 0.5}, {3.0, 0.5, 1.0, 0.5},
                                     {1.0, 0.5, 1.0, 2.0},    {1.0, 2.0, -3.0, 2.0}, {-3.0, 2.0, -3.0, -2.0}};
/* The walls prv_render casts and prv_room_map maps (k_room unless a test says otherwise). */
static const double (*g_walls)[4] = k_room;
static int g_n_walls = 4;

/* big state: static, not on a cmocka test's stack */
static lloc_localizer_t g_loc, g_loc2;
static lloc_loc_diag_t g_diag;
static lloc_scan_t g_scan;
static lloc_scan_t g_scan_prev;

typedef struct {
    double x, y, th;          /* true pose */
    double cum_l, cum_r;      /* true wheel travel, m */
    double kl, kr;            /* true wheel radius / configured radius */
    uint64_t t_us;
} sim_t;

static double prv_mpt(void) { return PI * 0.10 / 2048.0; }  /* the default odometry config */

static void prv_sim_init(sim_t *s, double x, double y, double th, double kr)
{
    memset(s, 0, sizeof *s);
    s->x = x;
    s->y = y;
    s->th = th;
    s->kl = 1.0;
    s->kr = kr;
    s->t_us = 1000000u;
}

/* Exact constant-(v, w) arc of the midpoint of the axle. */
static void prv_arc(double *x, double *y, double *th, double v, double w, double dt)
{
    if (fabs(w) < 1e-12) {
        *x += v * dt * cos(*th);
        *y += v * dt * sin(*th);
    } else {
        const double r = v / w;
        *x += r * (sin(*th + w * dt) - sin(*th));
        *y += -r * (cos(*th + w * dt) - cos(*th));
    }
    *th += w * dt;
}

static void prv_sim_move(sim_t *s, double v, double w, double dt)
{
    prv_arc(&s->x, &s->y, &s->th, v, w, dt);
    s->cum_l += (v - 0.5 * 0.60 * w) * dt;
    s->cum_r += (v + 0.5 * 0.60 * w) * dt;
    s->t_us += (uint64_t)llround(dt * 1e6);
}

/* The counters a wheel k times larger than configured produces for its true travel. */
static uint32_t prv_ticks(double cum_m, double k) { return (uint32_t)(int64_t)floor(cum_m / (prv_mpt() * k)); }

static double prv_wrap(double a)
{
    while (a > PI) {
        a -= 2 * PI;
    }
    while (a <= -PI) {
        a += 2 * PI;
    }
    return a;
}

/* Ray-cast the room from a robot pose with an LRF mounted at mount = (x, y, yaw) in the robot frame. */
static void prv_render(lloc_scan_t *sc, double x, double y, double th, const double mount[3], uint64_t t_us,
                       double sigma_m, lloc_rng_t *rng)
{
    memset(sc, 0, sizeof *sc);
    const double sx = x + cos(th) * mount[0] - sin(th) * mount[1];
    const double sy = y + sin(th) * mount[0] + cos(th) * mount[1];
    const double sth = th + mount[2];
    sc->t_us = (uint32_t)t_us;
    sc->n_beams = 361u;
    sc->start_angle_rad = (lloc_real_t)(-PI / 2);
    sc->increment_rad = (lloc_real_t)(0.5 * DEG);
    for (unsigned i = 0; i < 361u; ++i) {
        const double a = sth - PI / 2 + i * 0.5 * DEG;
        const double dx = cos(a), dy = sin(a);
        double best = 1e30;
        for (int j = 0; j < g_n_walls; ++j) {
            const double x1 = g_walls[j][0] - sx, y1 = g_walls[j][1] - sy;
            const double ex = g_walls[j][2] - g_walls[j][0], ey = g_walls[j][3] - g_walls[j][1];
            const double den = dx * ey - dy * ex;
            if (fabs(den) < 1e-12) {
                continue;
            }
            const double t = (x1 * ey - y1 * ex) / den;
            const double s = (x1 * dy - y1 * dx) / den;
            if (t > 1e-9 && s >= 0.0 && s <= 1.0 && t < best) {
                best = t;
            }
        }
        const double r = best + (sigma_m > 0.0 ? sigma_m * lloc_rng_normal(rng) : 0.0);
        const double mm = floor(r * 1000.0 + 0.5);
        if (best > 1e29 || mm < 1.0 || mm > 65535.0) {
            sc->status[i] = LLOC_BEAM_NO_RETURN;
            continue;
        }
        sc->range_mm[i] = (uint16_t)mm;
        sc->status[i] = LLOC_BEAM_OK;
    }
}

/* The room as a given map, survey sigma 5 mm. */
static void prv_room_map(lloc_map_t *map)
{
    lloc_map_init(map);
    for (int j = 0; j < g_n_walls; ++j) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = (lloc_real_t)g_walls[j][0];
        s.p1.y_m = (lloc_real_t)g_walls[j][1];
        s.p2.x_m = (lloc_real_t)g_walls[j][2];
        s.p2.y_m = (lloc_real_t)g_walls[j][3];
        assert_int_equal(lloc_map_line_from_points(&s.p1, &s.p2, LLOC_R(0.005), &s.line), LLOC_OK);
        assert_int_equal(lloc_map_add(map, &s), LLOC_OK);
    }
}

static lloc_config_t prv_cfg(uint8_t mode, uint8_t map_source)
{
    lloc_config_t c;
    lloc_config_default(&c);
    c.loc.mode = mode;
    c.loc.map_source = map_source;
    c.lines.deskew = 0u;  /* prv_render casts every beam from one pose (test_scan_while_turning: timed) */
    return c;
}

static void prv_init(lloc_localizer_t *loc, const lloc_config_t *c, double x, double y, double th)
{
    const lloc_pose_t p0 = {(lloc_real_t)x, (lloc_real_t)y, (lloc_real_t)th};
    assert_int_equal(lloc_loc_init(loc, c, &p0), LLOC_OK);
}

static lloc_loc_input_t prv_input(const sim_t *s)
{
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = s->t_us;
    in.left_raw = prv_ticks(s->cum_l, s->kl);
    in.right_raw = prv_ticks(s->cum_r, s->kr);
    return in;
}

static double prv_pos_err(const lloc_loc_diag_t *d, const sim_t *s)
{
    return hypot((double)d->pose.x_m - s->x, (double)d->pose.y_m - s->y);
}

static void prv_step_ok(lloc_localizer_t *loc, const lloc_loc_input_t *in)
{
    const lloc_status_t st = lloc_loc_step(loc, in, &g_diag);
    if (st != LLOC_OK) {
        fail_msg("step at %llu us: %s", (unsigned long long)in->t_us, lloc_status_str(st));
    }
    assert_int_equal(g_diag.status, LLOC_OK);
}

/* ---- configuration -------------------------------------------------------------------------- */

static void test_config_validation(void **state)
{
    (void)state;
    lloc_loc_cfg_t c;
    lloc_loc_cfg_default(&c);
    assert_int_equal(c.mode, LLOC_LOC_MODE_LRF_CAMERA);
    assert_int_equal(c.map_source, LLOC_LOC_MAP_FIRST_SCAN);
    assert_int_equal(c.latency_comp, 1);
    assert_int_equal(c.max_scan_age_us, 200000u);
    assert_int_equal(c.max_heading_age_us, 300000u);
    const char *bad = "x";
    assert_int_equal(lloc_loc_cfg_validate(&c, &bad), LLOC_OK);
    assert_null(bad);
    static const char *const names[] = {"loc.mode",     "loc.map_source", "loc.latency_comp",
                                        "loc.max_scan_age_us", "loc.max_heading_age_us", "loc.lrf_x_m",
                                        "loc.lrf_y_m",  "loc.lrf_yaw_rad"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        lloc_loc_cfg_t b = c;
        switch (i) {
        case 0: b.mode = 3u; break;
        case 1: b.map_source = 2u; break;
        case 2: b.latency_comp = 2u; break;
        case 3: b.max_scan_age_us = 999u; break;
        case 4: b.max_heading_age_us = 10000001u; break;
        case 5: b.lrf_x_m = LLOC_R(NAN); break;
        case 6: b.lrf_y_m = LLOC_R(-5.5); break;
        default: b.lrf_yaw_rad = LLOC_R(3.2); break;
        }
        assert_int_equal(lloc_loc_cfg_validate(&b, &bad), LLOC_ERR_RANGE);
        assert_string_equal(bad, names[i]);
        /* the whole config names it too, and init refuses it leaving the localizer untouched */
        lloc_config_t full;
        lloc_config_default(&full);
        full.loc = b;
        assert_int_equal(lloc_config_validate(&full, &bad), LLOC_ERR_RANGE);
        assert_string_equal(bad, names[i]);
        memset(&g_loc, 0x5A, sizeof g_loc);
        memset(&g_loc2, 0x5A, sizeof g_loc2);
        const lloc_pose_t p0 = {0};
        assert_int_equal(lloc_loc_init(&g_loc, &full, &p0), LLOC_ERR_RANGE);
        assert_memory_equal(&g_loc, &g_loc2, sizeof g_loc);
    }
    assert_int_equal(lloc_loc_cfg_validate(NULL, NULL), LLOC_ERR_ARG);
    /* a non-finite start pose is refused, the localizer untouched */
    lloc_config_t full;
    lloc_config_default(&full);
    const lloc_pose_t nan_pose = {LLOC_R(NAN), LLOC_R(0.0), LLOC_R(0.0)};
    memset(&g_loc, 0x5A, sizeof g_loc);
    assert_int_equal(lloc_loc_init(&g_loc, &full, &nan_pose), LLOC_ERR_NONFINITE);
    assert_memory_equal(&g_loc, &g_loc2, sizeof g_loc);
    assert_int_equal(lloc_loc_init(NULL, &full, &nan_pose), LLOC_ERR_ARG);
}

/* ---- odometry only -------------------------------------------------------------------------- */

/* ODOM mode equals the kinematics: straight line, turn in place, and an arc against an
 * independent double-precision midpoint integration of the same tick counts. */
static void test_odom_only_equals_kinematics(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_ODOM, LLOC_LOC_MAP_GIVEN);
    const double mpt = prv_mpt();
    /* straight: 300 ticks per 100 ms on both wheels (0.46 m/s), 50 steps */
    prv_init(&g_loc, &c, 0.5, -0.2, 0.3);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = 5000u;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_PRIMED) != 0u);
    for (int k = 1; k <= 50; ++k) {
        in.t_us += 100000u;
        in.left_raw += 300u;
        in.right_raw += 300u;
        prv_step_ok(&g_loc, &in);
        assert_int_equal(g_diag.n_updates, 0);
    }
    const double dist = 50 * 300 * mpt;
    assert_near(g_diag.pose.x_m, 0.5 + dist * cos(0.3), TOL_ODOM_M);
    assert_near(g_diag.pose.y_m, -0.2 + dist * sin(0.3), TOL_ODOM_M);
    assert_near(g_diag.pose.theta_rad, 0.3, TOL_ODOM_RAD);
    assert_int_equal(g_diag.counters.cycles, 51);

    /* turn in place: -100 / +100 ticks per step, 40 steps */
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    memset(&in, 0, sizeof in);
    in.left_raw = 1000000u;
    in.right_raw = 7u;
    prv_step_ok(&g_loc, &in);
    for (int k = 1; k <= 40; ++k) {
        in.t_us += 100000u;
        in.left_raw -= 100u;
        in.right_raw += 100u;
        prv_step_ok(&g_loc, &in);
    }
    assert_near(g_diag.pose.x_m, 0.0, TOL_ODOM_M);
    assert_near(g_diag.pose.y_m, 0.0, TOL_ODOM_M);
    assert_near(g_diag.pose.theta_rad, prv_wrap(40 * 200 * mpt / 0.60), TOL_ODOM_RAD);

    /* arc: 250 / 350 ticks per step, 60 steps, vs the midpoint rule in double */
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    memset(&in, 0, sizeof in);
    prv_step_ok(&g_loc, &in);
    double x = 0.0, y = 0.0, th = 0.0;
    for (int k = 1; k <= 60; ++k) {
        in.t_us += 100000u;
        in.left_raw += 250u;
        in.right_raw += 350u;
        prv_step_ok(&g_loc, &in);
        const double dl = 250 * mpt, dr = 350 * mpt, ds = 0.5 * (dl + dr), dth = (dr - dl) / 0.60;
        x += ds * cos(th + 0.5 * dth);
        y += ds * sin(th + 0.5 * dth);
        th += dth;
    }
    assert_near(g_diag.pose.x_m, x, TOL_ODOM_M);
    assert_near(g_diag.pose.y_m, y, TOL_ODOM_M);
    assert_near(g_diag.pose.theta_rad, prv_wrap(th), TOL_ODOM_RAD);
    /* odometry only: P only grows */
    assert_true(g_diag.P[2][2] > (lloc_real_t)(0.05 * 0.05));
}

/* ---- LRF localization vs odometry drift ------------------------------------------------------- */

/* Drive a 1 m circle three times with the right wheel 1% larger than configured. Returns the
 * worst position error and the final one; mode ODOM or LRF with the room as a given map. */
static void prv_circle_run(uint8_t mode, double *worst_m, double *final_m, double *worst_rad)
{
    lloc_config_t c = prv_cfg(mode, LLOC_LOC_MAP_GIVEN);
    sim_t s;
    prv_sim_init(&s, 1.0, 0.0, PI / 2, 1.01);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 42u);
    const double zero[3] = {0.0, 0.0, 0.0};
    *worst_m = 0.0;
    *worst_rad = 0.0;
    for (int k = 0; k < 630; ++k) {
        if (k > 0) {
            prv_sim_move(&s, 0.3, 0.3, 0.1);
        }
        lloc_loc_input_t in = prv_input(&s);
        prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.010, &rng);
        in.scan = &g_scan;
        prv_step_ok(&g_loc, &in);
        if (mode != LLOC_LOC_MODE_ODOM) {
            assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
        }
        const double e = prv_pos_err(&g_diag, &s);
        *worst_m = e > *worst_m ? e : *worst_m;
        const double eth = fabs(prv_wrap((double)g_diag.pose.theta_rad - s.th));
        *worst_rad = eth > *worst_rad ? eth : *worst_rad;
        *final_m = e;
    }
}

static void test_lrf_bounds_odometry_drift(void **state)
{
    (void)state;
    double w_odom, f_odom, r_odom, w_lrf, f_lrf, r_lrf;
    prv_circle_run(LLOC_LOC_MODE_ODOM, &w_odom, &f_odom, &r_odom);
    const lloc_loc_counters_t c_odom = g_diag.counters;
    prv_circle_run(LLOC_LOC_MODE_LRF, &w_lrf, &f_lrf, &r_lrf);
    print_message("# circle x3, right wheel +1%%: odometry final %.3f m (worst %.3f rad); "
                  "LRF worst %.4f m, %.4f rad, final %.4f m; lines fused %u rejected %u\n",
                  f_odom, r_odom, w_lrf, r_lrf, f_lrf, (unsigned)g_diag.counters.lines_fused,
                  (unsigned)g_diag.counters.lines_rejected);
    assert_true(f_odom > ODOM_DRIFT_MIN_M);
    assert_true(w_lrf < LRF_MAX_ERR_M);
    assert_true(r_lrf < LRF_MAX_ERR_RAD);
    assert_int_equal(c_odom.scans_used, 0);  /* ODOM mode ignores scans */
    assert_int_equal(g_diag.counters.scans_used, 630);
    assert_true(g_diag.counters.lines_fused > 630u);
}

/* ---- maps ------------------------------------------------------------------------------------ */

/* At (0, 0, 0) the LMS sees the front wall and the halves of both side walls: a map of 3 lines,
 * placed where the walls are; the next scan matches all three. */
static void test_map_from_first_scan(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_FIRST_SCAN);
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.0, 1.0);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    const double zero[3] = {0.0, 0.0, 0.0};
    lloc_loc_input_t in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_MAP_BUILT_NOW) != 0u);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) == 0u);
    assert_int_equal(g_diag.n_updates, 0);
    assert_int_equal(g_diag.counters.map_lines, 3);
    const lloc_map_t *m = lloc_loc_map(&g_loc);
    assert_int_equal(m->n, 3);
    /* expected (alpha, r): y = -2 -> (-pi/2, 2), x = 3 -> (0, 3), y = 2 -> (pi/2, 2) */
    const double want[3][2] = {{-PI / 2, 2.0}, {0.0, 3.0}, {PI / 2, 2.0}};
    for (int j = 0; j < 3; ++j) {
        bool found = false;
        for (uint16_t i = 0; i < m->n; ++i) {
            if (fabs(prv_wrap((double)lloc_map_lines(m)[i].line.angle_rad - want[j][0])) < MAP_TOL_PSI_RAD &&
                fabs((double)lloc_map_lines(m)[i].line.dist_m - want[j][1]) < MAP_TOL_R_M) {
                found = true;
            }
        }
        if (!found) {
            fail_msg("wall %d not in the map", j);
        }
    }
    /* the next scan is matched against it */
    prv_sim_move(&s, 0.2, 0.0, 0.1);
    in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    assert_int_equal(g_diag.n_pairs, 3);
    assert_int_equal(g_diag.n_updates, 3);
    for (uint16_t k = 0; k < g_diag.n_updates; ++k) {
        assert_int_equal(g_diag.upd[k].rec.result, LLOC_OK);
        assert_int_equal(g_diag.upd[k].rec.kind, LLOC_MEAS_LINE);
        assert_int_equal(g_diag.upd[k].map_idx, g_diag.pairs[k].map_idx);
        assert_int_equal(g_diag.upd[k].local_idx, g_diag.pairs[k].local_idx);
    }
    assert_int_equal(g_diag.counters.map_lines, 3);
    assert_true(prv_pos_err(&g_diag, &s) < CONVERGE_M);
}

/* Given map, robot standing still, start estimate 10 cm and 3 deg off: converges to the truth.
 * Without a map in GIVEN mode the scan is flagged and counted, and nothing is built. */
static void test_given_map_converges(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    sim_t s;
    prv_sim_init(&s, -0.5, 0.4, 0.2, 1.0);
    prv_init(&g_loc, &c, s.x + 0.08, s.y - 0.06, s.th + 3.0 * DEG);
    const double zero[3] = {0.0, 0.0, 0.0};
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 7u);
    lloc_loc_input_t in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.010, &rng);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_NO_MAP) != 0u);
    assert_int_equal(g_diag.counters.scans_no_map, 1);
    assert_int_equal(lloc_loc_map(&g_loc)->n, 0);

    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    assert_int_equal(lloc_loc_map(&g_loc)->n, 4);
    for (int k = 0; k < 20; ++k) {
        prv_sim_move(&s, 0.0, 0.0, 0.1);
        in = prv_input(&s);
        prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.010, &rng);
        in.scan = &g_scan;
        prv_step_ok(&g_loc, &in);
        assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    }
    assert_true(prv_pos_err(&g_diag, &s) < CONVERGE_M);
    assert_near(g_diag.pose.theta_rad, s.th, CONVERGE_RAD);
    /* x is seen on one wall only (x = 3 m; the LRF looks forward): twenty scans of it cannot know x
     * better than that wall's error, its map variance (end points 5 mm: 1.25e-5 m^2) plus the LRF's
     * bias on it (ekf.lrf_bias_sigma_m^2). The map error is a bias: P stays at that floor (with the
     * map error as fresh noise it would fall below it, test_consider_given_map_floor). */
    const double floor_xx = 0.5 * 0.005 * 0.005 + (double)c.ekf.lrf_bias_sigma_m * (double)c.ekf.lrf_bias_sigma_m;
    print_message("# given map: P_xx %.3g m^2, the one-wall floor %.3g m^2\n", (double)g_diag.P[0][0], floor_xx);
    assert_true((double)g_diag.P[0][0] > 0.95 * floor_xx);
    assert_true((double)g_diag.P[0][0] < 1.5 * floor_xx);

    /* a map with a NaN line is refused and the old one stays */
    map.store[2].line.dist_m = LLOC_R(NAN);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_ERR_NONFINITE);
    assert_int_equal(lloc_loc_map(&g_loc)->n, 4);
    assert_true(lloc_isfinite(lloc_map_lines(lloc_loc_map(&g_loc))[2].line.dist_m));
    map.n = (uint16_t)(LLOC_CFG_MAX_MAP_LINES + 1u);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_set_map(NULL, &map), LLOC_ERR_ARG);
}

/* ---- timing: a heading at its sample time, a scan measured over two sweeps ------------------------ */

/* The robot turns on the spot at 1 rad/s (exact odometry, no scans) and the camera reports the
 * exact heading it had age_us before each cycle. Carried from its sample time, the heading agrees
 * with the odometry whatever its age; fused as if taken now (the paper's variant, latency_comp 0)
 * it lags by age x 1 rad/s and drags the estimate back. Returns the worst heading error. */
static double prv_heading_age_run(uint32_t age_us, uint8_t latency_comp)
{
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MAP_GIVEN);
    c.loc.latency_comp = latency_comp;
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.0, 1.0);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    const double w = 1.0;
    double worst = 0.0;
    for (int k = 0; k < 50; ++k) {
        prv_sim_move(&s, 0.0, w, 0.1);
        in = prv_input(&s);
        if (k >= 3) {  /* the history covers the age from the fourth cycle on */
            in.heading_valid = 1u;
            in.heading_t_us = s.t_us - age_us;
            in.heading_rad = (lloc_real_t)prv_wrap(s.th - w * (double)age_us * 1e-6);
            in.heading_var_rad2 = LLOC_R(0.0265);
        }
        prv_step_ok(&g_loc, &in);
        if (k >= 3) {
            assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
        }
        const double e = fabs(prv_wrap((double)g_diag.pose.theta_rad - s.th));
        worst = e > worst ? e : worst;
    }
    return worst;
}

static void test_heading_at_sample_time(void **state)
{
    (void)state;
    static const uint32_t ages_us[] = {0u, 20000u, 50000u, 100000u, 150000u, 230000u, 300000u};
    for (size_t i = 0; i < sizeof ages_us / sizeof ages_us[0]; ++i) {
        const double with = prv_heading_age_run(ages_us[i], 1u);
        const double without = prv_heading_age_run(ages_us[i], 0u);
        print_message("# heading %3u ms old at 1 rad/s: worst error carried %.5f rad, fused as now %.4f rad\n",
                      (unsigned)(ages_us[i] / 1000u), with, without);
        assert_true(with < 2e-3);  /* the odometry's own quantisation and float rounding */
        if (ages_us[i] >= 100000u) {
            assert_true(without > 10.0 * with);
        }
    }
    /* a heading older than the kept odometry (16 cycles) cannot be carried: stale, counted */
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MAP_GIVEN);
    c.loc.max_heading_age_us = 5000000u;
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.0, 1.0);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    for (int k = 0; k < 30; ++k) {
        prv_sim_move(&s, 0.0, 0.5, 0.1);
        in = prv_input(&s);
        prv_step_ok(&g_loc, &in);
    }
    in.heading_valid = 1u;
    in.heading_t_us = s.t_us - 2000000u;  /* 20 cycles ago */
    in.heading_rad = LLOC_R(0.0);
    in.heading_var_rad2 = LLOC_R(0.0265);
    prv_sim_move(&s, 0.0, 0.5, 0.1);
    in.t_us = s.t_us;
    in.left_raw = prv_input(&s).left_raw;
    in.right_raw = prv_input(&s).right_raw;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_STALE) != 0u);
    assert_int_equal(g_diag.counters.headings_stale, 1);
    assert_int_equal(g_diag.n_updates, 0);
}

/* Ray-cast the room as an LMS 2xx does while the robot moves at (v, w): beam i from the pose at
 * its own time, two interlaced sweeps of 1/75 s, the field in half a sweep (lines.h "Per-beam
 * timing"), the scan stamped with its middle; s is the robot at that middle. */
static void prv_render_timed(lloc_scan_t *sc, const sim_t *s, double v, double w, double sigma_m, lloc_rng_t *rng)
{
    static lloc_scan_t one;
    const double T = 1.0 / 75.0;
    const double t_ref = 0.5 * (0.0 + (T + 359.0 / 360.0 * 0.5 * T));  /* min: beam 0, max: beam 359 */
    const double zero[3] = {0.0, 0.0, 0.0};
    memset(sc, 0, sizeof *sc);
    for (unsigned i = 0; i < 361u; ++i) {
        const double tau = (double)(i % 2u) * T + (double)i / 360.0 * 0.5 * T - t_ref;
        double x = s->x, y = s->y, th = s->th;
        prv_arc(&x, &y, &th, v, w, tau);
        prv_render(&one, x, y, th, zero, s->t_us, sigma_m, rng);  /* all beams from here; keep beam i */
        sc->range_mm[i] = one.range_mm[i];
        sc->status[i] = one.status[i];
    }
    sc->t_us = (uint32_t)s->t_us;
    sc->n_beams = one.n_beams;
    sc->start_angle_rad = one.start_angle_rad;
    sc->increment_rad = one.increment_rad;
}

/* Turning at 1 rad/s while driving 0.3 m/s, the beams of one scan span 20 ms and the two sweeps
 * disagree by 0.013 rad: with the de-skew the lines are those of one pose; without, every wall is
 * two interleaved lines and the pose estimate suffers. Returns the RMS position error over the
 * run, *rms_rad the heading's. */
static double prv_turning_run(uint8_t deskew, double *rms_rad)
{
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    c.lines.deskew = deskew;
    sim_t s;
    prv_sim_init(&s, -1.0, -0.5, 0.0, 1.0);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 11u);
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    const double v = 0.3, w = 1.0;
    double se = 0.0, sth = 0.0;
    const int n = 40;
    for (int k = 0; k < n; ++k) {
        prv_sim_move(&s, v, w, 0.1);
        prv_render_timed(&g_scan, &s, v, w, 0.005, &rng);
        in = prv_input(&s);
        in.scan = &g_scan;
        prv_step_ok(&g_loc, &in);
        const double e = prv_pos_err(&g_diag, &s);
        const double eth = prv_wrap((double)g_diag.pose.theta_rad - s.th);
        se += e * e;
        sth += eth * eth;
    }
    *rms_rad = sqrt(sth / n);
    return sqrt(se / n);
}

static void test_scan_while_turning(void **state)
{
    (void)state;
    double rad_on, rad_off;
    const double on = prv_turning_run(1u, &rad_on);
    const double off = prv_turning_run(0u, &rad_off);
    print_message("# turning 1 rad/s, two interlaced sweeps: RMS error de-skewed %.4f m %.4f rad, "
                  "as one instant %.4f m %.4f rad\n", on, rad_on, off, rad_off);
    assert_true(on < 0.005);
    assert_true(rad_on < 0.002);
    assert_true(off > 1.5 * on);
}

/* ---- heading ----------------------------------------------------------------------------------- */

static void test_heading_fusion(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = 1000u;
    prv_step_ok(&g_loc, &in);
    const double p0 = (double)g_diag.P[2][2];
    in.t_us += 100000u;
    in.heading_valid = 1u;
    in.heading_t_us = in.t_us - 20000u;
    in.heading_rad = LLOC_R(0.05);
    in.heading_var_rad2 = LLOC_R(0.0265);
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
    assert_int_equal(g_diag.n_updates, 1);
    assert_int_equal(g_diag.upd[0].map_idx, LLOC_LOC_IDX_NONE);
    assert_int_equal(g_diag.upd[0].rec.kind, LLOC_MEAS_HEADING);
    /* Kalman on theta alone (x, y uncorrelated with theta at rest): */
    const double pp = p0 + 1e-6 * 0.1;  /* + the process-noise floor over 100 ms */
    const double k = pp / (pp + 0.0265);
    assert_near(g_diag.pose.theta_rad, k * 0.05, HEADING_TOL_RAD);
    assert_near(g_diag.P[2][2], pp * (1.0 - k), HEADING_TOL_RAD);
    assert_true((double)g_diag.P[2][2] < p0);
    assert_int_equal(g_diag.counters.headings_used, 1);
    /* the same heading again: repeated, not fused twice */
    in.t_us += 100000u;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_REPEATED) != 0u);
    assert_int_equal(g_diag.n_updates, 0);
    /* variance 0: the configured one */
    in.t_us += 100000u;
    in.heading_t_us = in.t_us;
    in.heading_var_rad2 = LLOC_R(0.0);
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
    /* S = P_theta + R with R the configured 0.0265 rad^2 and P_theta well under 0.01 rad^2 */
    assert_true(g_diag.upd[0].rec.S.aa > c.ekf.heading_var_rad2);
    assert_true(g_diag.upd[0].rec.S.aa < c.ekf.heading_var_rad2 + LLOC_R(0.01));
    assert_int_equal(g_diag.counters.headings_used, 2);
    /* a negative variance: the EKF refuses it, counted */
    in.t_us += 100000u;
    in.heading_t_us = in.t_us;
    in.heading_var_rad2 = LLOC_R(-1.0);
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_REJECTED) != 0u);
    assert_int_equal(g_diag.counters.headings_rejected, 1);

    /* LRF mode ignores headings */
    const lloc_config_t c2 = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c2, 0.0, 0.0, 0.0);
    in.t_us = 1000u;
    in.heading_t_us = 1000u;
    in.heading_var_rad2 = LLOC_R(0.0265);
    prv_step_ok(&g_loc, &in);
    assert_int_equal(g_diag.n_updates, 0);
    assert_near(g_diag.pose.theta_rad, 0.0, 0.0);
}

static void test_heading_nonfinite_and_stale(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    prv_init(&g_loc2, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    lloc_loc_input_t ref = in;
    const lloc_real_t bad_h[3] = {LLOC_R(NAN), LLOC_R(INFINITY), LLOC_R(0.1)};
    const lloc_real_t bad_v[3] = {LLOC_R(0.03), LLOC_R(0.03), LLOC_R(NAN)};
    for (int k = 0; k < 3; ++k) {
        in.t_us = ref.t_us = 1000u + (uint64_t)k * 100000u;
        in.heading_valid = 1u;
        in.heading_t_us = in.t_us;
        in.heading_rad = bad_h[k];
        in.heading_var_rad2 = bad_v[k];
        prv_step_ok(&g_loc, &in);
        assert_true((g_diag.flags & LLOC_LOC_F_HEADING_BAD) != 0u);
        assert_int_equal(g_diag.n_updates, 0);
        lloc_loc_diag_t d2;
        assert_int_equal(lloc_loc_step(&g_loc2, &ref, &d2), LLOC_OK);
        assert_memory_equal(&g_diag.P, &d2.P, sizeof d2.P);  /* exactly as if no heading came */
    }
    assert_int_equal(g_diag.counters.heading_nonfinite, 3);
    assert_int_equal(g_diag.counters.headings_used, 0);
    /* stale: 300 ms + 1 us old */
    in.t_us += 100000u;
    in.heading_rad = LLOC_R(0.1);
    in.heading_var_rad2 = LLOC_R(0.03);
    in.heading_t_us = in.t_us - 300001u;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_STALE) != 0u);
    assert_int_equal(g_diag.counters.headings_stale, 1);
    assert_int_equal(g_diag.n_updates, 0);
    /* exactly at the limit: fresh */
    in.t_us += 100000u;
    in.heading_t_us = in.t_us - 300000u;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
}

/* ---- scans: stale, repeated, bad --------------------------------------------------------------- */

static void test_stale_repeated_and_bad_scans(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    const double zero[3] = {0.0, 0.0, 0.0};
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.0, 1.0);
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    /* stale: 200 ms + 1 us old */
    prv_sim_move(&s, 0.0, 0.0, 0.1);
    in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us - 200001u, 0.0, NULL);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_STALE) != 0u);
    assert_int_equal(g_diag.counters.scans_stale, 1);
    assert_int_equal(g_diag.n_segments, 0);
    assert_int_equal(g_diag.n_updates, 0);
    /* fresh, then the same scan again next cycle: repeated */
    prv_sim_move(&s, 0.0, 0.0, 0.1);
    in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    assert_int_equal(g_diag.n_segments, 3);
    prv_sim_move(&s, 0.0, 0.0, 0.1);
    in = prv_input(&s);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_REPEATED) != 0u);
    assert_int_equal(g_diag.counters.scans_repeated, 1);
    assert_int_equal(g_diag.counters.scans_used, 1);

    /* bad scans: counted, the cycle still predicts the motion */
    for (int k = 0; k < 4; ++k) {
        prv_sim_move(&s, 0.3, 0.0, 0.1);
        in = prv_input(&s);
        prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
        switch (k) {
        case 0: g_scan.n_beams = 0u; break;
        case 1: g_scan.n_beams = (uint16_t)(LLOC_CFG_MAX_BEAMS + 1u); break;
        case 2: g_scan.start_angle_rad = LLOC_R(NAN); break;
        default: g_scan.increment_rad = LLOC_R(INFINITY); break;
        }
        in.scan = &g_scan;
        const lloc_real_t x_before = g_loc.ekf.x[LLOC_IX];
        prv_step_ok(&g_loc, &in);
        assert_true((g_diag.flags & LLOC_LOC_F_SCAN_BAD) != 0u);
        assert_int_equal(g_diag.counters.scans_bad, (uint32_t)k + 1u);
        assert_near((double)g_diag.pose.x_m - (double)x_before, 0.03, 1e-3);
    }
    /* a scan with no usable beam is no error: zero segments */
    prv_sim_move(&s, 0.0, 0.0, 0.1);
    in = prv_input(&s);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
    memset(g_scan.status, LLOC_BEAM_NO_RETURN, sizeof g_scan.status);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_int_equal(g_diag.n_segments, 0);
    assert_int_equal(g_diag.counters.scans_bad, 4);
}

/* ---- time ------------------------------------------------------------------------------------- */

static void test_time_backwards_and_null(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_ODOM, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = 500000u;
    prv_step_ok(&g_loc, &in);
    in.t_us = 600000u;
    in.left_raw = in.right_raw = 500u;
    prv_step_ok(&g_loc, &in);
    memcpy(&g_loc2, &g_loc, sizeof g_loc);
    const uint64_t bad_t[2] = {600000u, 599999u};
    for (int k = 0; k < 2; ++k) {
        in.t_us = bad_t[k];
        in.left_raw = in.right_raw = 900u;
        assert_int_equal(lloc_loc_step(&g_loc, &in, &g_diag), LLOC_ERR_STATE);
        assert_int_equal(g_diag.status, LLOC_ERR_STATE);
        assert_true((g_diag.flags & LLOC_LOC_F_TIME_BACKWARDS) != 0u);
        assert_int_equal(g_diag.counters.time_backwards, (uint32_t)k + 1u);
        /* nothing else changed: the filter, the odometry anchor, the cycle count */
        assert_memory_equal(&g_loc.ekf.x, &g_loc2.ekf.x, sizeof g_loc.ekf.x);
        assert_memory_equal(&g_loc.ekf.P, &g_loc2.ekf.P, sizeof g_loc.ekf.P);
        assert_int_equal(g_loc.odom.anchor_left, g_loc2.odom.anchor_left);
        assert_int_equal(g_diag.counters.cycles, 2);
    }
    /* time moves on: the 900 ticks are integrated from the last accepted reading */
    in.t_us = 700000u;
    prv_step_ok(&g_loc, &in);
    assert_near(g_diag.pose.x_m, 900 * prv_mpt(), TOL_ODOM_M);

    assert_int_equal(lloc_loc_step(NULL, &in, &g_diag), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_step(&g_loc, NULL, &g_diag), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_step(&g_loc, &in, NULL), LLOC_ERR_ARG);
    assert_null(lloc_loc_map(NULL));
}

/* An encoder jump: flagged and counted, the filter predicts zero motion. */
static void test_odometry_jump(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_ODOM, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    prv_step_ok(&g_loc, &in);
    in.t_us = 100000u;
    in.left_raw = 100u;
    in.right_raw = 100u;
    prv_step_ok(&g_loc, &in);
    const lloc_real_t x1 = g_diag.pose.x_m;
    const lloc_real_t pxx = g_diag.P[0][0];
    in.t_us = 200000u;
    in.left_raw = 100u + 50000u;  /* 7.7 m in 100 ms */
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_ODOM_REJECTED) != 0u);
    assert_int_equal(g_diag.counters.odom_rejected, 1);
    assert_true(g_diag.pose.x_m == x1);
    assert_true(g_diag.P[0][0] >= pxx);  /* still predicted: the floor noise grew */
}

/* An encoder jump during an LRF dropout (make soak seed 6, docs/reliability.md): the robot turns in
 * place at 1 rad/s, the LRF is silent, the left counter jumps by 5000 ticks for good. The odometry
 * rejects three steps (up to 2 m/s x 0.3 s) and re-anchors: 0.3 rad of turning is lost, not late.
 * From the re-anchor on P must say so: the error within 3 sigma at every cycle (without the fix
 * 17 deg off with sigma 0.45 deg), so the camera (the paper's variance, 9.3 deg) pulls the heading
 * back at once instead of 0.4 deg a cycle, and the monitor is never TRACKING more than 10 deg off.
 * The scans, back after the dropout, end it TRACKING within 1 deg and 3 cm. All on the plant's
 * clock (the simulated t_us). */
static void test_encoder_jump_in_lrf_dropout(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MAP_GIVEN);
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.3, 1.0);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 6u);
    const double zero[3] = {0.0, 0.0, 0.0};
    const uint32_t jump_ticks = 5000u;  /* 0.77 m of a wheel */
    const int k_drop = 30, k_jump = 32, k_back = 80, k_end = 120;
    int lost_flags = 0, rejected = 0;
    for (int k = 0; k < k_end; ++k) {
        if (k > 0) {
            prv_sim_move(&s, 0.0, 1.0, 0.1);
        }
        lloc_loc_input_t in = prv_input(&s);
        if (k >= k_jump) {
            in.left_raw += jump_ticks;
        }
        if (k < k_drop || k >= k_back) {
            prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.010, &rng);
            in.scan = &g_scan;
        }
        in.heading_valid = 1u;
        in.heading_t_us = s.t_us;
        in.heading_rad = (lloc_real_t)prv_wrap(s.th);
        in.heading_var_rad2 = LLOC_R(0.0265);
        prv_step_ok(&g_loc, &in);
        rejected += (g_diag.flags & LLOC_LOC_F_ODOM_REJECTED) != 0u ? 1 : 0;
        if ((g_diag.flags & LLOC_LOC_F_ODOM_LOST) != 0u) {
            lost_flags++;
            assert_int_equal(k, k_jump + 2);  /* the third rejection re-anchors */
        }
        if (k < k_jump + 2) {
            continue;  /* the two steps the odometry holds back still hope for the good anchor: late, not lost */
        }
        const double eth = fabs(prv_wrap((double)g_diag.pose.theta_rad - s.th));
        const double sth = sqrt((double)g_diag.P[2][2]);
        if (eth > 3.0 * sth) {
            fail_msg("cycle %d: heading %.2f deg off, sigma %.2f deg", k, eth / DEG, sth / DEG);
        }
        if (g_diag.integ.state == LLOC_INTEG_TRACKING && eth > 10.0 * DEG) {
            fail_msg("cycle %d: TRACKING %.2f deg off", k, eth / DEG);
        }
    }
    assert_int_equal(rejected, 3);
    assert_int_equal(lost_flags, 1);
    assert_int_equal(g_loc.odom.n_reanchors, 1u);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    assert_true(fabs(prv_wrap((double)g_diag.pose.theta_rad - s.th)) < 1.0 * DEG);
    assert_true(prv_pos_err(&g_diag, &s) < 0.03);
}

/* ---- latency compensation ---------------------------------------------------------------------- */

/* 25 cycles at 1 m/s (arc rate omega_rad_s) in the room map, from (x0, y0, 0); each scan is
 * rendered at the mid-cycle pose and stamped with its time, then handed over in its own cycle, or
 * one cycle late (taken mid-cycle k-1, handed over at cycle k). Returns the worst position error
 * over the run; g_diag holds the last step. */
static double prv_latency_run(uint8_t latency_comp, double x0, double y0, double omega_rad_s, bool one_cycle_late)
{
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    c.loc.latency_comp = latency_comp;
    sim_t s;
    prv_sim_init(&s, x0, y0, 0.0, 1.0);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    const double zero[3] = {0.0, 0.0, 0.0};
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    double worst = 0.0;
    for (int k = 0; k < 25; ++k) {
        prv_sim_move(&s, 1.0, omega_rad_s, 0.05);
        prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us, 0.0, NULL);
        prv_sim_move(&s, 1.0, omega_rad_s, 0.05);
        in = prv_input(&s);
        if (one_cycle_late) {
            in.scan = k > 0 ? &g_scan_prev : NULL;
        } else {
            in.scan = &g_scan;
        }
        prv_step_ok(&g_loc, &in);
        if (one_cycle_late) {
            g_scan_prev = g_scan;
        } else {
            assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
        }
        const double e = prv_pos_err(&g_diag, &s);
        worst = e > worst ? e : worst;
    }
    return worst;
}

static void test_latency_split(void **state)
{
    (void)state;
    const double e_on = prv_latency_run(1u, -2.0, 0.3, 0.0, false);
    const lloc_real_t f_on = g_diag.scan_frac;
    const lloc_pose_t p_on = g_diag.pose;
    assert_true((g_diag.flags & LLOC_LOC_F_SPLIT) != 0u);
    const double e_off = prv_latency_run(0u, -2.0, 0.3, 0.0, false);
    const lloc_real_t f_off = g_diag.scan_frac;
    assert_true((g_diag.flags & LLOC_LOC_F_SPLIT) == 0u);
    print_message("# latency: scan at mid-cycle, 1 m/s: worst error with the split %.4f m, without %.4f m\n", e_on,
                  e_off);
    assert_near(f_on, 0.5, 1e-6);
    assert_near(f_off, 1.0, 0.0);
    assert_true(p_on.x_m != g_diag.pose.x_m);
    assert_true(e_on < LATENCY_ON_MAX_M);
    assert_true(e_on < 0.5 * e_off);
}

/* A scan stamped before the previous cycle: fused at the state on entry, flagged late. */
static void test_late_scan(void **state)
{
    (void)state;
    const lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    sim_t s;
    prv_sim_init(&s, 0.0, 0.0, 0.0, 1.0);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    const double zero[3] = {0.0, 0.0, 0.0};
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);
    prv_render(&g_scan, s.x, s.y, s.th, zero, s.t_us - 30000u, 0.0, NULL);  /* 30 ms before t_prev */
    prv_sim_move(&s, 0.5, 0.0, 0.1);
    in = prv_input(&s);
    in.scan = &g_scan;
    prv_step_ok(&g_loc, &in);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_LATE) != 0u);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    assert_int_equal(g_diag.counters.scans_late, 1);
    assert_near(g_diag.scan_frac, 0.0, 0.0);
    assert_true(prv_pos_err(&g_diag, &s) < CONVERGE_M);
}

/* Every scan arrives one cycle late while the robot drives an arc: the carry of the previous
 * cycle's motion puts the lines where the scan was taken. */
static void test_late_scan_carried(void **state)
{
    (void)state;
    const double e_on = prv_latency_run(1u, -1.5, 0.0, 0.6, true);
    const uint32_t late_on = g_diag.counters.scans_late;
    const double e_off = prv_latency_run(0u, -1.5, 0.0, 0.6, true);
    const uint32_t late_off = g_diag.counters.scans_late;
    print_message("# late scans (one cycle late, 1 m/s, 0.6 rad/s): worst error with the carry %.4f m, "
                  "without latency compensation %.4f m\n", e_on, e_off);
    assert_int_equal(late_on, 24);
    assert_int_equal(late_off, 24);
    assert_true(e_on < LATENCY_ON_MAX_M);
    assert_true(e_on < 0.5 * e_off);
}

/* ---- LRF mount ---------------------------------------------------------------------------------- */

static void prv_mount_run(const double render_mount[3], const double cfg_mount[3], lloc_pose_t *out)
{
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    c.loc.lrf_x_m = (lloc_real_t)cfg_mount[0];
    c.loc.lrf_y_m = (lloc_real_t)cfg_mount[1];
    c.loc.lrf_yaw_rad = (lloc_real_t)cfg_mount[2];
    sim_t s;
    prv_sim_init(&s, 0.5, -0.3, 0.4, 1.01);
    prv_init(&g_loc, &c, s.x, s.y, s.th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 99u);
    for (int k = 0; k < 100; ++k) {
        if (k > 0) {
            prv_sim_move(&s, 0.3, 0.3, 0.1);
        }
        lloc_loc_input_t in = prv_input(&s);
        prv_render(&g_scan, s.x, s.y, s.th, render_mount, s.t_us, 0.005, &rng);
        in.scan = &g_scan;
        prv_step_ok(&g_loc, &in);
    }
    *out = g_diag.pose;
    /* the truth at the end, for the caller */
    out->x_m -= (lloc_real_t)s.x;
    out->y_m -= (lloc_real_t)s.y;
    out->theta_rad = (lloc_real_t)prv_wrap((double)out->theta_rad - s.th);
}

static void test_mount_transform(void **state)
{
    (void)state;
    const double zero[3] = {0.0, 0.0, 0.0};
    const double fwd[3] = {0.2, 0.0, 0.0};
    const double odd[3] = {0.15, -0.1, 0.3};
    lloc_pose_t e0, e_fwd, e_odd, e_wrong;
    prv_mount_run(zero, zero, &e0);
    prv_mount_run(fwd, fwd, &e_fwd);
    prv_mount_run(odd, odd, &e_odd);
    prv_mount_run(fwd, zero, &e_wrong);  /* mounted at 0.2 m, configured at 0 */
    print_message("# mount: error at 0 %.4f m, at 0.2 m %.4f m, at (0.15,-0.1,0.3) %.4f m, "
                  "misconfigured %.4f m\n",
                  hypot((double)e0.x_m, (double)e0.y_m), hypot((double)e_fwd.x_m, (double)e_fwd.y_m),
                  hypot((double)e_odd.x_m, (double)e_odd.y_m), hypot((double)e_wrong.x_m, (double)e_wrong.y_m));
    assert_true(hypot((double)e0.x_m, (double)e0.y_m) < MOUNT_TOL_M);
    assert_near(e_fwd.x_m, e0.x_m, MOUNT_TOL_M);
    assert_near(e_fwd.y_m, e0.y_m, MOUNT_TOL_M);
    assert_near(e_fwd.theta_rad, e0.theta_rad, 0.005);
    assert_true(hypot((double)e_odd.x_m, (double)e_odd.y_m) < MOUNT_TOL_M);
    assert_true(hypot((double)e_wrong.x_m, (double)e_wrong.y_m) > 5.0 * MOUNT_TOL_M);
}

/* A localizer copied as a whole keeps working on its own configuration. */
static void test_copy_is_independent(void **state)
{
    (void)state;
    lloc_config_t c = prv_cfg(LLOC_LOC_MODE_ODOM, LLOC_LOC_MAP_GIVEN);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    memcpy(&g_loc2, &g_loc, sizeof g_loc);
    memset(&g_loc, 0, sizeof g_loc);  /* the original is gone */
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    assert_int_equal(lloc_loc_step(&g_loc2, &in, &g_diag), LLOC_OK);
    in.t_us = 100000u;
    in.left_raw = in.right_raw = 200u;
    assert_int_equal(lloc_loc_step(&g_loc2, &in, &g_diag), LLOC_OK);
    assert_near(g_diag.pose.x_m, 200 * prv_mpt(), TOL_ODOM_M);
}


/* ---- lost and found (integrity.h, reloc.h) -------------------------------------------------- */

static int prv_restore_room(void **state)
{
    (void)state;
    g_walls = k_room;
    g_n_walls = 4;
    return 0;
}

static void prv_use_lroom(void)
{
    g_walls = k_lroom;
    g_n_walls = 6;
}

/* One 100 ms cycle: the robot moves at (v, w), the LRF scans at the cycle time, the camera (when on)
 * gives the true heading + N(0, 2 deg). */
static void prv_cycle(lloc_localizer_t *loc, sim_t *s, double v, double w, bool camera, lloc_rng_t *rng)
{
    static const double zero[3] = {0.0, 0.0, 0.0};
    prv_sim_move(s, v, w, 0.1);
    lloc_loc_input_t in = prv_input(s);
    prv_render(&g_scan, s->x, s->y, s->th, zero, s->t_us, 0.010, rng);
    in.scan = &g_scan;
    if (camera) {
        in.heading_valid = 1u;
        in.heading_t_us = s->t_us;
        in.heading_rad = (lloc_real_t)prv_wrap(s->th + 2.0 * DEG * lloc_rng_normal(rng));
        in.heading_var_rad2 = (lloc_real_t)((2.0 * DEG) * (2.0 * DEG));
    }
    prv_step_ok(loc, &in);
}

/* Carry the robot (wheels still: no ticks): the truth jumps. */
static void prv_kidnap(sim_t *s, double dx, double dy, double dth)
{
    s->x += dx;
    s->y += dy;
    s->th = prv_wrap(s->th + dth);
}

static lloc_config_t prv_lost_cfg(bool camera)
{
    lloc_config_t c = prv_cfg(camera ? LLOC_LOC_MODE_LRF_CAMERA : LLOC_LOC_MODE_LRF, LLOC_LOC_MAP_GIVEN);
    return c;
}

static void prv_start_in_lroom(const lloc_config_t *c, sim_t *s, double x, double y, double th)
{
    prv_use_lroom();
    prv_sim_init(s, x, y, th, 1.0);
    prv_init(&g_loc, c, x, y, th);
    lloc_map_t map;
    prv_room_map(&map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
}

static void test_normal_runs_stay_tracking(void **state)
{
    (void)state;
    /* a minute of driving in circles in the L room, camera on and off: never LOST, TRACKING at the
     * end and for nearly all of it */
    for (int cam = 0; cam < 2; ++cam) {
        const lloc_config_t c = prv_lost_cfg(cam != 0);
        sim_t s;
        prv_start_in_lroom(&c, &s, -1.0, -0.6, 0.0);  /* a 1 m circle around (-1, 0.4) */
        lloc_rng_t rng;
        lloc_rng_seed(&rng, 11u + (uint64_t)cam);
        int tracking = 0;
        for (int k = 0; k < 600; ++k) {
            prv_cycle(&g_loc, &s, 0.25, 0.25, cam != 0, &rng);
            assert_int_not_equal(g_diag.integ.state, LLOC_INTEG_LOST);
            assert_true((g_diag.flags & LLOC_LOC_F_LOST) == 0u);
            tracking += g_diag.integ.state == LLOC_INTEG_TRACKING;
        }
        print_message("# normal run (camera %d): TRACKING %d of 600 cycles, explained share %.2f, NIS mean %.2f\n",
                      cam, tracking, (double)g_diag.integ.explained_share, (double)g_diag.integ.nis_mean);
        assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
        assert_true(tracking >= 570);
        assert_int_equal(g_diag.counters.lost, 0u);
        assert_true(prv_pos_err(&g_diag, &s) < LRF_MAX_ERR_M);
    }
}

static void test_kidnap_is_detected_and_said(void **state)
{
    (void)state;
    const lloc_config_t c = prv_lost_cfg(true);
    sim_t s;
    prv_start_in_lroom(&c, &s, -1.5, -0.8, 0.4);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 5u);
    for (int k = 0; k < 20; ++k) {
        prv_cycle(&g_loc, &s, 0.0, 0.0, true, &rng);
        assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    }
    /* carried 1 m and turned 45 deg while standing (the measured case) */
    prv_kidnap(&s, 0.8, 0.6, 45.0 * DEG);
    const uint64_t t_kidnap = s.t_us;
    uint64_t t_lost = 0u;
    uint32_t fused_at_lost = 0u;
    for (int k = 0; k < 30 && t_lost == 0u; ++k) {
        prv_cycle(&g_loc, &s, 0.0, 0.0, true, &rng);
        if (g_diag.integ.state == LLOC_INTEG_LOST) {
            t_lost = g_diag.t_us;
            fused_at_lost = g_diag.counters.lines_fused;
        }
    }
    assert_true(t_lost != 0u);
    const double detect_s = (double)(t_lost - t_kidnap) * 1e-6;
    print_message("# kidnap 1 m / 45 deg standing: LOST after %.1f s\n", detect_s);
    assert_true(detect_s <= 2.0);
    assert_true((g_diag.integ.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
    assert_true((g_diag.flags & LLOC_LOC_F_LOST) != 0u);
    assert_int_equal(g_diag.counters.lost, 1u);
    /* a lost robot says so in P too: the lost covariance, not centimetres */
    assert_true((double)g_diag.P[0][0] >= 0.99 * (double)(c.integ.lost_sigma_xy_m * c.integ.lost_sigma_xy_m));
    /* and fuses no line while lost, whatever the search does */
    if (LLOC_CFG_RELOC == 0) {
        for (int k = 0; k < 20; ++k) {
            prv_cycle(&g_loc, &s, 0.0, 0.0, true, &rng);
            assert_int_equal(g_diag.integ.state, LLOC_INTEG_LOST);
            assert_int_equal(g_diag.counters.lines_fused, fused_at_lost);
        }
    } else {
        prv_cycle(&g_loc, &s, 0.0, 0.0, true, &rng);
        if (g_diag.integ.state == LLOC_INTEG_LOST) {  /* else found at once */
            assert_int_equal(g_diag.n_updates, 1);  /* the camera heading only */
            assert_int_equal(g_diag.upd[0].rec.kind, LLOC_MEAS_HEADING);
            assert_int_equal(g_diag.counters.lines_fused, fused_at_lost);
        }
    }
}

static void test_set_pose(void **state)
{
    (void)state;
    const lloc_config_t c = prv_lost_cfg(false);
    sim_t s;
    prv_start_in_lroom(&c, &s, -1.0, -1.0, 0.0);
    const lloc_pose_t bad_nan = {LLOC_R(NAN), LLOC_R(0.0), LLOC_R(0.0)};
    const lloc_pose_t far = {LLOC_R(600.0), LLOC_R(0.0), LLOC_R(0.0)};
    const lloc_pose_t p = {LLOC_R(-2.0), LLOC_R(-1.2), LLOC_R(0.5)};
    assert_int_equal(lloc_loc_set_pose(NULL, &p, LLOC_R(0.1), LLOC_R(0.1)), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_set_pose(&g_loc, NULL, LLOC_R(0.1), LLOC_R(0.1)), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &bad_nan, LLOC_R(0.1), LLOC_R(0.1)), LLOC_ERR_NONFINITE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(NAN), LLOC_R(0.1)), LLOC_ERR_NONFINITE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(0.0), LLOC_R(0.1)), LLOC_ERR_RANGE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(0.1), LLOC_R(-1.0)), LLOC_ERR_RANGE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(1001.0), LLOC_R(0.1)), LLOC_ERR_RANGE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(0.1), LLOC_R(3.2)), LLOC_ERR_RANGE);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &far, LLOC_R(0.1), LLOC_R(0.1)), LLOC_ERR_RANGE);

    lloc_rng_t rng;
    lloc_rng_seed(&rng, 3u);
    for (int k = 0; k < 10; ++k) {
        prv_cycle(&g_loc, &s, 0.0, 0.0, false, &rng);
        assert_true((g_diag.flags & LLOC_LOC_F_POSE_SET) == 0u);
    }
    assert_int_equal(g_diag.counters.poses_set, 0u);
    /* the robot is carried to p; the operator says where, to 5 cm / 3 deg: the next step takes it */
    prv_kidnap(&s, (double)p.x_m - s.x, (double)p.y_m - s.y, (double)p.theta_rad - s.th);
    assert_int_equal(lloc_loc_set_pose(&g_loc, &p, LLOC_R(0.05), LLOC_R(3.0 * DEG)), LLOC_OK);
    prv_sim_move(&s, 0.0, 0.0, 0.1);
    lloc_loc_input_t in = prv_input(&s);
    prv_step_ok(&g_loc, &in);  /* no scan: the pose as given, P as given */
    assert_true((g_diag.flags & LLOC_LOC_F_POSE_SET) != 0u);
    assert_int_equal(g_diag.counters.poses_set, 1u);
    assert_near(g_diag.pose.x_m, p.x_m, 1e-4);
    assert_near(g_diag.pose.theta_rad, p.theta_rad, 1e-4);
    assert_near(g_diag.P[0][0], 0.05 * 0.05, 1e-5);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(g_diag.integ.reasons, LLOC_INTEG_R_RECOVERED);
    /* confirmed by good scans: TRACKING, and the lines pull it to the truth */
    for (int k = 0; k < 10; ++k) {
        prv_cycle(&g_loc, &s, 0.0, 0.0, false, &rng);
    }
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    assert_true(prv_pos_err(&g_diag, &s) < CONVERGE_M);
    /* a pose set while lost ends it */
    assert_int_equal(lloc_loc_relocalize(&g_loc), LLOC_CFG_RELOC ? LLOC_OK : LLOC_ERR_STATE);
    if (LLOC_CFG_RELOC) {
        prv_cycle(&g_loc, &s, 0.0, 0.0, false, &rng);
        assert_int_equal(g_diag.integ.state, LLOC_INTEG_LOST);
        const lloc_pose_t here = {(lloc_real_t)s.x, (lloc_real_t)s.y, (lloc_real_t)s.th};
        assert_int_equal(lloc_loc_set_pose(&g_loc, &here, LLOC_R(0.05), LLOC_R(0.05)), LLOC_OK);
        prv_cycle(&g_loc, &s, 0.0, 0.0, false, &rng);
        assert_int_not_equal(g_diag.integ.state, LLOC_INTEG_LOST);
        assert_int_equal(g_diag.integ.reloc_status, LLOC_RELOC_IDLE);
    }
}

static void test_relocalize_command(void **state)
{
    (void)state;
    lloc_config_t c = prv_lost_cfg(false);
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    assert_int_equal(lloc_loc_relocalize(NULL), LLOC_ERR_ARG);
    /* no map: nothing to search */
    assert_int_equal(lloc_loc_relocalize(&g_loc), LLOC_ERR_STATE);
    if (LLOC_CFG_RELOC == 0) {
        return;
    }
    /* a corridor of two parallel walls cannot fix a pose: refused, the state stays */
    lloc_map_t map;
    lloc_map_init(&map);
    const double walls[2][4] = {{-5.0, -1.0, 5.0, -1.0}, {5.0, 1.0, -5.0, 1.0}};
    for (int j = 0; j < 2; ++j) {
        lloc_segment_t sg;
        memset(&sg, 0, sizeof sg);
        sg.p1 = (lloc_point_t){(lloc_real_t)walls[j][0], (lloc_real_t)walls[j][1]};
        sg.p2 = (lloc_point_t){(lloc_real_t)walls[j][2], (lloc_real_t)walls[j][3]};
        assert_int_equal(lloc_map_line_from_points(&sg.p1, &sg.p2, LLOC_R(0.005), &sg.line), LLOC_OK);
        assert_int_equal(lloc_map_add(&map, &sg), LLOC_OK);
    }
    assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
    assert_int_equal(lloc_loc_relocalize(&g_loc), LLOC_ERR_DEGENERATE);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = 1000u;
    prv_step_ok(&g_loc, &in);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    /* the L room: LOST at once with the reason, the search under way */
    sim_t s;
    prv_start_in_lroom(&c, &s, 0.0, -1.0, 0.0);
    assert_int_equal(lloc_loc_relocalize(&g_loc), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 9u);
    prv_cycle(&g_loc, &s, 0.0, 0.0, false, &rng);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_LOST);
    assert_true((g_diag.integ.reasons & LLOC_INTEG_R_COMMAND) != 0u);
    assert_true(g_diag.integ.reloc_status == LLOC_RELOC_SEARCHING || g_diag.integ.reloc_status == LLOC_RELOC_VERIFYING);
    /* a lost robot with no map line in view (every beam without a return) stays LOST, never guesses */
    for (int k = 0; k < 100; ++k) {
        prv_sim_move(&s, 0.0, 0.0, 0.1);
        lloc_loc_input_t in2 = prv_input(&s);
        memset(&g_scan, 0, sizeof g_scan);
        g_scan.t_us = (uint32_t)s.t_us;
        g_scan.n_beams = 361u;
        g_scan.start_angle_rad = (lloc_real_t)(-PI / 2);
        g_scan.increment_rad = (lloc_real_t)(0.5 * DEG);
        for (unsigned i = 0; i < 361u; ++i) {
            g_scan.status[i] = LLOC_BEAM_NO_RETURN;
        }
        in2.scan = &g_scan;
        prv_step_ok(&g_loc, &in2);
        assert_int_equal(g_diag.integ.state, LLOC_INTEG_LOST);
        assert_true((g_diag.flags & LLOC_LOC_F_RELOC_FOUND) == 0u);
    }
    assert_int_equal(g_diag.counters.reloc_found, 0u);
}

static void test_start_unknown(void **state)
{
    (void)state;
    lloc_config_t c = prv_lost_cfg(true);
    c.loc.start_unknown = 1u;
    c.loc.map_source = LLOC_LOC_MAP_FIRST_SCAN;
    const char *bad = NULL;
    assert_int_equal(lloc_config_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "loc.start_unknown");  /* a first-scan map needs a known start */
    c.loc.map_source = LLOC_LOC_MAP_GIVEN;
    prv_use_lroom();
    prv_init(&g_loc, &c, 0.0, 0.0, 0.0);
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = 1000u;
    prv_step_ok(&g_loc, &in);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_LOST);
    assert_int_equal(g_diag.integ.reasons, LLOC_INTEG_R_START);
    assert_int_equal(g_diag.integ.reloc_status, LLOC_RELOC_IDLE);  /* no map yet: nothing to search */
    assert_true((double)g_diag.P[0][0] >= 99.0 && (double)g_diag.P[2][2] >= 9.8);
    if (LLOC_CFG_RELOC) {
        lloc_map_t map;
        prv_room_map(&map);
        assert_int_equal(lloc_loc_set_map(&g_loc, &map), LLOC_OK);
        in.t_us = 2000u;
        prv_step_ok(&g_loc, &in);
        assert_int_not_equal(g_diag.integ.reloc_status, LLOC_RELOC_IDLE);
    }
}

/* Kidnapped in the L room (standing or driving, camera on or off): detected, found again by the
 * global localization, and back to the truth; the time from detection to <= 5 cm / 1 deg. */
static void prv_kidnap_recovery(bool camera, double v, double dx, double dy, double dth, double *detect_s,
                                double *recover_s)
{
    const lloc_config_t c = prv_lost_cfg(camera);
    sim_t s;
    prv_start_in_lroom(&c, &s, -1.0, -0.6, 0.0);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 21u);
    const double w = v > 0.0 ? v : 0.0;  /* a circle of 1 m radius around (-1, 0.4) */
    for (int k = 0; k < 20; ++k) {
        prv_cycle(&g_loc, &s, v, w, camera, &rng);
    }
    prv_kidnap(&s, dx, dy, dth);
    const uint64_t t0 = s.t_us;
    uint64_t t_lost = 0u, t_ok = 0u;
    uint32_t ops_max = 0u;
    for (int k = 0; k < 200 && t_ok == 0u; ++k) {
        prv_cycle(&g_loc, &s, v, w, camera, &rng);
        ops_max = g_diag.integ.reloc_ops > ops_max ? g_diag.integ.reloc_ops : ops_max;
        if (t_lost == 0u && g_diag.integ.state == LLOC_INTEG_LOST) {
            t_lost = g_diag.t_us;
        }
        const double e_th = fabs(prv_wrap((double)g_diag.pose.theta_rad - s.th));
        if (t_lost != 0u && g_diag.integ.state != LLOC_INTEG_LOST && prv_pos_err(&g_diag, &s) <= 0.05 &&
            e_th <= 1.0 * DEG) {
            t_ok = g_diag.t_us;
        }
    }
    *detect_s = t_lost != 0u ? (double)(t_lost - t0) * 1e-6 : -1.0;
    *recover_s = t_ok != 0u ? (double)(t_ok - t_lost) * 1e-6 : -1.0;
    print_message("# kidnap (%.1f, %.1f) m / %.0f deg, v %.1f m/s, camera %d: LOST after %.1f s, "
                  "within 5 cm / 1 deg %.1f s later, search work per cycle at most %u units\n",
                  dx, dy, dth / DEG, v, (int)camera, *detect_s, *recover_s, (unsigned)ops_max);
    /* found: confirmed by the scans, TRACKING, and it stays there */
    for (int k = 0; k < 20; ++k) {
        prv_cycle(&g_loc, &s, v, w, camera, &rng);
    }
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    assert_true(prv_pos_err(&g_diag, &s) <= 0.05);
    assert_true(ops_max <= c.reloc.budget_ops + c.reloc.budget_ops / 10u);
}

static void test_kidnap_recovers(void **state)
{
    (void)state;
    if (LLOC_CFG_RELOC == 0) {
        skip();
    }
    double det, rec;
    prv_kidnap_recovery(true, 0.0, 2.8, 0.1, 100.0 * DEG, &det, &rec);
    assert_true(det >= 0.0 && det <= 2.0);
    assert_true(rec >= 0.0 && rec <= 10.0);
    prv_kidnap_recovery(false, 0.0, 2.8, 0.1, 100.0 * DEG, &det, &rec);
    assert_true(det >= 0.0 && det <= 2.0);
    assert_true(rec >= 0.0 && rec <= 10.0);
    prv_kidnap_recovery(true, 0.2, 0.3, -0.2, -20.0 * DEG, &det, &rec);
    assert_true(det >= 0.0 && det <= 2.0);
    assert_true(rec >= 0.0 && rec <= 10.0);
}

int main(void)
{
    printf("# sizeof(lloc_localizer_t) = %zu (of which lloc_lines_work_t %zu, lloc_integ_t %zu, the search %zu), "
           "sizeof(lloc_loc_diag_t) = %zu (lloc_real_t %zu bytes, %u beams)\n",
           sizeof(lloc_localizer_t), sizeof(lloc_lines_work_t), sizeof(lloc_integ_t),
#if LLOC_CFG_RELOC
           sizeof(lloc_reloc_t) + sizeof(lloc_pose_t),
#else
           (size_t)0,
#endif
           sizeof(lloc_loc_diag_t), sizeof(lloc_real_t), (unsigned)LLOC_CFG_MAX_BEAMS);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_validation),
        cmocka_unit_test(test_odom_only_equals_kinematics),
        cmocka_unit_test(test_lrf_bounds_odometry_drift),
        cmocka_unit_test(test_map_from_first_scan),
        cmocka_unit_test(test_given_map_converges),
        cmocka_unit_test(test_heading_fusion),
        cmocka_unit_test(test_heading_at_sample_time),
        cmocka_unit_test(test_scan_while_turning),
        cmocka_unit_test(test_heading_nonfinite_and_stale),
        cmocka_unit_test(test_stale_repeated_and_bad_scans),
        cmocka_unit_test(test_time_backwards_and_null),
        cmocka_unit_test(test_odometry_jump),
        cmocka_unit_test(test_encoder_jump_in_lrf_dropout),
        cmocka_unit_test(test_latency_split),
        cmocka_unit_test(test_late_scan),
        cmocka_unit_test(test_late_scan_carried),
        cmocka_unit_test(test_mount_transform),
        cmocka_unit_test(test_copy_is_independent),
        cmocka_unit_test_teardown(test_normal_runs_stay_tracking, prv_restore_room),
        cmocka_unit_test_teardown(test_kidnap_is_detected_and_said, prv_restore_room),
        cmocka_unit_test_teardown(test_set_pose, prv_restore_room),
        cmocka_unit_test_teardown(test_relocalize_command, prv_restore_room),
        cmocka_unit_test_teardown(test_start_unknown, prv_restore_room),
        cmocka_unit_test_teardown(test_kidnap_recovers, prv_restore_room),
    };
    return cmocka_run_group_tests_name("localizer", tests, NULL, NULL);
}
