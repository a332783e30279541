/* Line extraction: synthetic scans of known geometry (ray-cast, range noise 0 and 10 mm) through
 * both extractors and both fits; covariance calibration by Monte Carlo; bad input. */
#include "test_util.h"

#include <string.h>

#include "lineloc/lines.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)

/* Tolerances (float build; quantisation of ranges to 1 mm included). */
#define TOL0_PSI_RAD 2e-3      /* noise-free */
#define TOL0_RHO_M 3e-3
#define TOL0_END_M 0.03        /* an end away from a corner (one beam spacing + projection) */
#define TOLN_PSI_RAD 0.01      /* sigma = 10 mm */
#define TOLN_RHO_M 0.012
#define TOLN_END_M 0.05
#define TOL_CORNER_END_M 0.10  /* LSQ can take a few points past a corner (within disT of both walls) */
#define MATCH_PSI_RAD 0.15     /* a segment "is" a wall when this close */
#define MATCH_RHO_M 0.15

typedef struct {
    double x1, y1, x2, y2;
} wall_t;

/* scratch shared by the tests (too large for the stack of a cmocka test) */
static lloc_scan_t g_scan;
static lloc_lines_work_t g_work;
static lloc_segment_t g_seg[64];

/* Ray-cast walls (robot frame) into a scan; noise N(0, sigma_m) on each range, then whole mm. */
static void prv_cast(lloc_scan_t *sc, unsigned nb, double start, double inc, const wall_t *w, size_t nw,
                     double sigma_m, lloc_rng_t *rng, int *hit_wall)
{
    memset(sc, 0, sizeof *sc);
    sc->n_beams = (uint16_t)nb;
    sc->start_angle_rad = (lloc_real_t)start;
    sc->increment_rad = (lloc_real_t)inc;
    for (unsigned i = 0; i < nb; ++i) {
        const double a = start + i * inc;
        const double dx = cos(a), dy = sin(a);
        double best = 1e30;
        int bw = -1;
        for (size_t j = 0; j < nw; ++j) {
            const double ex = w[j].x2 - w[j].x1, ey = w[j].y2 - w[j].y1;
            const double den = dx * ey - dy * ex;
            if (fabs(den) < 1e-12) {
                continue;
            }
            /* t d = p1 + s e */
            const double t = (w[j].x1 * ey - w[j].y1 * ex) / den;
            const double s = (w[j].x1 * dy - w[j].y1 * dx) / den;
            if (t > 1e-9 && s >= 0.0 && s <= 1.0 && t < best) {
                best = t;
                bw = (int)j;
            }
        }
        if (hit_wall != NULL) {
            hit_wall[i] = bw;
        }
        if (bw < 0) {
            sc->status[i] = LLOC_BEAM_NO_RETURN;
            continue;
        }
        const double r = best + (sigma_m > 0.0 ? sigma_m * lloc_rng_normal(rng) : 0.0);
        const double mm = floor(r * 1000.0 + 0.5);
        if (mm < 1.0 || mm > 65535.0) {
            sc->status[i] = LLOC_BEAM_NO_RETURN;
            continue;
        }
        sc->range_mm[i] = (uint16_t)mm;
        sc->status[i] = LLOC_BEAM_OK;
    }
}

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

/* Canonical normal form of a wall (rho >= 0). */
static void prv_truth(const wall_t *w, double *psi, double *rho)
{
    double nx = -(w->y2 - w->y1), ny = w->x2 - w->x1;
    const double l = hypot(nx, ny);
    nx /= l;
    ny /= l;
    double c = nx * w->x1 + ny * w->y1;
    if (c < 0) {
        nx = -nx;
        ny = -ny;
        c = -c;
    }
    *psi = atan2(ny, nx);
    *rho = c;
}

static double prv_dist_pt(lloc_point_t p, double x, double y) { return hypot((double)p.x_m - x, (double)p.y_m - y); }

static void prv_rotate(wall_t *w, size_t n, double ang)
{
    const double c = cos(ang), s = sin(ang);
    for (size_t i = 0; i < n; ++i) {
        const wall_t o = w[i];
        w[i].x1 = c * o.x1 - s * o.y1;
        w[i].y1 = s * o.x1 + c * o.y1;
        w[i].x2 = c * o.x2 - s * o.y2;
        w[i].y2 = s * o.x2 + c * o.y2;
    }
}

/* Index of the segment lying on wall w (closest (psi, rho)), or -1. */
static int prv_find(const lloc_segment_t *seg, size_t n, const wall_t *w)
{
    double psi, rho;
    prv_truth(w, &psi, &rho);
    int best = -1;
    double bestd = 1e30;
    for (size_t i = 0; i < n; ++i) {
        const double dp = fabs(prv_wrap((double)seg[i].line.angle_rad - psi));
        const double dr = fabs((double)seg[i].line.dist_m - rho);
        if (dp < MATCH_PSI_RAD && dr < MATCH_RHO_M && dp + dr < bestd) {
            bestd = dp + dr;
            best = (int)i;
        }
    }
    return best;
}

/* Noise-free hit points of the first and last beam that reach wall j: the truth of the ends. */
static void prv_truth_ends(unsigned nb, double start, double inc, const int *hit, int j, const wall_t *w,
                           double e[4])
{
    int i0 = -1, i1 = -1;
    for (unsigned i = 0; i < nb; ++i) {
        if (hit[i] == j) {
            if (i0 < 0) {
                i0 = (int)i;
            }
            i1 = (int)i;
        }
    }
    assert_true(i0 >= 0);
    double psi, rho;
    prv_truth(&w[j], &psi, &rho);
    const int idx[2] = {i0, i1};
    for (int k = 0; k < 2; ++k) {
        const double a = start + idx[k] * inc;
        const double t = rho / cos(a - psi);
        e[2 * k] = t * cos(a);
        e[2 * k + 1] = t * sin(a);
    }
}


static void prv_dump(size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        print_error("  seg %zu: psi %.4f rho %.4f n %u beams %u-%u (%.3f,%.3f)-(%.3f,%.3f) thr %.3f\n", i,
                    (double)g_seg[i].line.angle_rad, (double)g_seg[i].line.dist_m, g_seg[i].n_points,
                    g_seg[i].first_beam, g_seg[i].last_beam, (double)g_seg[i].p1.x_m, (double)g_seg[i].p1.y_m,
                    (double)g_seg[i].p2.x_m, (double)g_seg[i].p2.y_m, (double)g_seg[i].threshold_m);
    }
}

/* Segment count check that shows the segments when it fails. */
#define expect_n(n, want)                                   \
    do {                                                    \
        if ((size_t)(n) != (size_t)(want)) {                \
            prv_dump(n);                                    \
        }                                                   \
        assert_int_equal((n), (want));                      \
    } while (0)

static lloc_lines_cfg_t prv_cfg(uint8_t algo, uint8_t fit, bool dyn)
{
    lloc_lines_cfg_t c;
    lloc_lines_cfg_default(&c);
    c.algorithm = algo;
    c.fit = fit;
    c.dynamic_threshold = dyn;
    return c;
}

static size_t prv_extract(const lloc_lines_cfg_t *c, lloc_lines_stats_t *st)
{
    size_t n = 99;
    const lloc_status_t rc = lloc_lines_extract(c, &g_scan, &g_work, g_seg, 64, &n, st);
    assert_int_equal(rc, LLOC_OK);
    for (size_t i = 0; i < n; ++i) {
        const lloc_segment_t *s = &g_seg[i];
        assert_true(s->line.dist_m >= 0.0f);
        assert_true(s->line.angle_rad > -(lloc_real_t)PI - 1e-6f && s->line.angle_rad <= (lloc_real_t)PI + 1e-6f);
        assert_true(s->line.cov.aa > 0.0f && s->line.cov.bb > 0.0f);
        assert_true(s->line.cov.ab * s->line.cov.ab <= s->line.cov.aa * s->line.cov.bb * 1.0001f);
        assert_true(s->first_beam <= s->last_beam);
        assert_true(s->n_points >= c->min_points);
    }
    return n;
}

/* Check every wall in walls[] hit by >= min_hits beams is found once, with its ends; no extra segment. */
static void prv_check_room(const lloc_lines_cfg_t *c, const wall_t *walls, size_t nw, unsigned nb, double start,
                           double inc, double sigma_m, uint64_t seed, double tol_psi, double tol_rho, double tol_end)
{
    static int hit[LLOC_CFG_MAX_BEAMS];
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    prv_cast(&g_scan, nb, start, inc, walls, nw, sigma_m, &rng, hit);
    lloc_lines_stats_t st;
    const size_t n = prv_extract(c, &st);
    size_t expected = 0;
    for (size_t j = 0; j < nw; ++j) {
        unsigned hits = 0;
        for (unsigned i = 0; i < nb; ++i) {
            hits += hit[i] == (int)j;
        }
        if (hits < 20u) {
            continue;
        }
        expected++;
        const int k = prv_find(g_seg, n, &walls[j]);
        if (k < 0) {
            print_error("wall %zu (%u hits) not found among %zu segments (algo %u fit %u)\n", j, hits, n,
                        c->algorithm, c->fit);
            fail();
        }
        double psi, rho, e[4];
        prv_truth(&walls[j], &psi, &rho);
        assert_near(prv_wrap((double)g_seg[k].line.angle_rad - psi), 0.0, tol_psi);
        assert_near(g_seg[k].line.dist_m, rho, tol_rho);
        prv_truth_ends(nb, start, inc, hit, (int)j, walls, e);
        /* an end next to another wall (a corner) gets the corner tolerance */
        const bool c1 = g_seg[k].first_beam > 0 && hit[g_seg[k].first_beam - 1] >= 0;
        const bool c2 = g_seg[k].last_beam + 1u < nb && hit[g_seg[k].last_beam + 1u] >= 0;
        /* corner tolerance grows with the beam spacing (181 beams: 1 degree) */
        const double tc = TOL_CORNER_END_M * fmax(1.0, fabs(inc) / (0.5 * DEG));
        const double t1 = c1 ? tc : tol_end;
        const double t2 = c2 ? tc : tol_end;
        /* at a corner the truth is the corner itself (the last hit can be a grazing beam spacing short) */
        for (int q = 0; q < 2; ++q) {
            if (q == 0 ? c1 : c2) {
                const double da = hypot(e[2 * q] - walls[j].x1, e[2 * q + 1] - walls[j].y1);
                const double db = hypot(e[2 * q] - walls[j].x2, e[2 * q + 1] - walls[j].y2);
                e[2 * q] = da < db ? walls[j].x1 : walls[j].x2;
                e[2 * q + 1] = da < db ? walls[j].y1 : walls[j].y2;
            }
        }
        if (prv_dist_pt(g_seg[k].p1, e[0], e[1]) > t1 || prv_dist_pt(g_seg[k].p2, e[2], e[3]) > t2) {
            print_error("wall %zu algo %u dyn %d sigma %.3f: seg (%.3f,%.3f)-(%.3f,%.3f) beams %u-%u n %u, "
                        "truth (%.3f,%.3f)-(%.3f,%.3f)\n", j, c->algorithm, c->dynamic_threshold, sigma_m,
                        (double)g_seg[k].p1.x_m, (double)g_seg[k].p1.y_m, (double)g_seg[k].p2.x_m,
                        (double)g_seg[k].p2.y_m, g_seg[k].first_beam, g_seg[k].last_beam, g_seg[k].n_points,
                        e[0], e[1], e[2], e[3]);
        }
        assert_near(prv_dist_pt(g_seg[k].p1, e[0], e[1]), 0.0, t1);
        assert_near(prv_dist_pt(g_seg[k].p2, e[2], e[3]), 0.0, t2);
    }
    expect_n(n, expected);
}

/* A 6 m x 4 m room around the robot; rotated by ang. */
static void prv_room(wall_t w[4], double ang)
{
    const wall_t r[4] = {{-2.0, -1.5, 4.0, -1.5}, {4.0, -1.5, 4.0, 2.5}, {4.0, 2.5, -2.0, 2.5}, {-2.0, 2.5, -2.0, -1.5}};
    memcpy(w, r, sizeof r);
    prv_rotate(w, 4, ang);
}

static const uint8_t k_algos[2] = {LLOC_LINES_ALGO_LSQ, LLOC_LINES_ALGO_SPLIT_MERGE};

/* ---- tests ----------------------------------------------------------------------------------- */

static void test_defaults_and_validation(void **state)
{
    (void)state;
    lloc_lines_cfg_t c;
    lloc_lines_cfg_default(&c);
    assert_near(c.min_range_m, 0.40, 1e-7);
    assert_near(c.n2_frac, 0.75, 1e-7);
    const char *bad = "x";
    assert_int_equal(lloc_lines_cfg_validate(&c, &bad), LLOC_OK);
    assert_null(bad);
    assert_int_equal(lloc_lines_n2(&c), 8);  /* ceil(0.75 * 10) */
    c.n1 = 8;
    assert_int_equal(lloc_lines_n2(&c), 6);
    c.n1 = 10;
    c.n2_frac = 0.7f;
    assert_int_equal(lloc_lines_n2(&c), 7);  /* 0.7f * 10 is 7.0000005f: still 7 */
#define CASE(stmt, name)                                                    \
    do {                                                                    \
        lloc_lines_cfg_default(&c);                                         \
        stmt;                                                               \
        assert_int_equal(lloc_lines_cfg_validate(&c, &bad), LLOC_ERR_RANGE); \
        assert_string_equal(bad, name);                                     \
    } while (0)
    CASE(c.algorithm = 2, "lines.algorithm");
    CASE(c.fit = 7, "lines.fit");
    CASE(c.n1 = 2, "lines.n1");
    CASE(c.n1 = LLOC_LINES_MAX_N1 + 1, "lines.n1");
    CASE(c.min_points = 1, "lines.min_points");
    CASE(c.max_skip = 101, "lines.max_skip");
    CASE(c.n2_frac = 0.0f, "lines.n2_frac");
    CASE(c.n2_frac = NAN, "lines.n2_frac");
    CASE(c.min_range_m = NAN, "lines.min_range_m");
    CASE(c.min_range_m = -0.1f, "lines.min_range_m");
    CASE(c.max_range_m = 0.3f, "lines.max_range_m");
    CASE(c.max_range_m = INFINITY, "lines.max_range_m");
    CASE(c.dist_thresh_m = 0.0f, "lines.dist_thresh_m");
    CASE(c.dist_thresh_m = NAN, "lines.dist_thresh_m");
    CASE(c.dist_thresh_max_m = 0.001f, "lines.dist_thresh_max_m");  /* below the floor 0.01 */
    CASE(c.dist_thresh_min_m = NAN, "lines.dist_thresh_min_m");
    CASE(c.dyn_scale = 0.5f, "lines.dyn_scale");
    CASE(c.max_gap_m = 0.0f, "lines.max_gap_m");
    CASE(c.sigma_r0_m = NAN, "lines.sigma_r0_m");
    CASE(c.sigma_r1 = -1.0f, "lines.sigma_r1");
    CASE(c.sigma_phi_rad = 1.0f, "lines.sigma_phi_rad");
    CASE(c.deskew = 2, "lines.deskew");
    CASE(c.n_sweeps = 0, "lines.n_sweeps");
    CASE(c.n_sweeps = 5, "lines.n_sweeps");
    CASE(c.sweep_s = 0.0f, "lines.sweep_s");
    CASE(c.sweep_s = NAN, "lines.sweep_s");
    CASE(c.sweep_s = 1.5f, "lines.sweep_s");
    CASE(c.fov_share = 0.0f, "lines.fov_share");
    CASE(c.fov_share = 1.01f, "lines.fov_share");
    CASE(c.sigma_bias_m = -0.001f, "lines.sigma_bias_m");
    CASE(c.sigma_bias_m = 0.51f, "lines.sigma_bias_m");
    CASE(c.sigma_bias_m = NAN, "lines.sigma_bias_m");
    CASE(c.min_length_m = -0.1f, "lines.min_length_m");
    CASE(c.min_length_m = NAN, "lines.min_length_m");
    CASE(c.min_length_m = 101.0f, "lines.min_length_m");
#undef CASE
    /* the new fields' documented defaults */
    lloc_lines_cfg_default(&c);
    assert_int_equal(c.deskew, 1);
    assert_int_equal(c.n_sweeps, 2);
    assert_near(c.sweep_s, 1.0 / 75.0, 1e-9);
    assert_near(c.fov_share, 0.5, 0.0);
    assert_near(c.sigma_bias_m, 0.02, 1e-9);
    assert_near(c.min_length_m, 0.3, 1e-7);
    /* the edges are inside */
    c.n_sweeps = 1;
    c.fov_share = 1.0f;
    c.sweep_s = 1.0f;
    c.sigma_bias_m = 0.5f;
    c.min_length_m = 0.0f;
    assert_int_equal(lloc_lines_cfg_validate(&c, &bad), LLOC_OK);
    assert_int_equal(lloc_lines_cfg_validate(NULL, &bad), LLOC_ERR_ARG);
}

/* Rectangular room, axis-aligned and turned, 0 and 10 mm noise, both extractors (TLS). */
static void test_room(void **state)
{
    (void)state;
    const double angles[3] = {0.0, 30.0 * DEG, -57.0 * DEG};
    for (int ai = 0; ai < 3; ++ai) {
        wall_t w[4];
        prv_room(w, angles[ai]);
        for (int a = 0; a < 2; ++a) {
            for (int dyn = 0; dyn < 2; ++dyn) {
                const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, dyn != 0);
                prv_check_room(&c, w, 4, 361, -PI / 2, 0.5 * DEG, 0.0, 1, TOL0_PSI_RAD, TOL0_RHO_M, TOL0_END_M);
                for (uint64_t seed = 1; seed <= 5; ++seed) {
                    prv_check_room(&c, w, 4, 361, -PI / 2, 0.5 * DEG, 0.010, seed, TOLN_PSI_RAD, TOLN_RHO_M,
                                   TOLN_END_M);
                }
            }
        }
    }
}

/* The front wall x = 4 is "vertical" in the robot frame: eq. 19's denominator is noise only. */
static void test_vertical_wall_breaks_slope_fit(void **state)
{
    (void)state;
    wall_t w[4];
    prv_room(w, 0.0);
    const wall_t *front = &w[1];
    for (int a = 0; a < 2; ++a) {
        for (int noisy = 0; noisy < 2; ++noisy) {
            lloc_rng_t rng;
            lloc_rng_seed(&rng, 42);
            prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, noisy ? 0.010 : 0.0, &rng, NULL);
            lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
            size_t n = prv_extract(&c, NULL);
            const int kt = prv_find(g_seg, n, front);
            assert_true(kt >= 0);
            assert_true(g_seg[kt].n_points > 100);
            /* the paper's fit: the front wall is lost or comes out wrong */
            c.fit = LLOC_LINES_FIT_SLOPE;
            n = prv_extract(&c, NULL);
            double psi, rho;
            prv_truth(front, &psi, &rho);
            size_t good_pts = 0;
            for (size_t i = 0; i < n; ++i) {
                if (fabs(prv_wrap((double)g_seg[i].line.angle_rad - psi)) < TOLN_PSI_RAD &&
                    fabs((double)g_seg[i].line.dist_m - rho) < TOLN_RHO_M) {
                    good_pts += g_seg[i].n_points;
                }
            }
            /* TLS explains > 100 points of that wall; the slope fit at most a sliver of it */
            assert_true(good_pts < g_seg[kt].n_points / 4u || good_pts == 0u);
        }
    }
    /* directly: exactly vertical points are degenerate for eq. 19, fine for TLS */
    lloc_point_t p[5];
    for (int i = 0; i < 5; ++i) {
        p[i].x_m = 2.0f;
        p[i].y_m = (float)(i - 2) * 0.1f;
    }
    lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_SLOPE, false);
    lloc_segment_t s;
    assert_int_equal(lloc_lines_fit(&c, p, 5, &s), LLOC_ERR_DEGENERATE);
    c.fit = LLOC_LINES_FIT_TLS;
    assert_int_equal(lloc_lines_fit(&c, p, 5, &s), LLOC_OK);
    assert_near(s.line.angle_rad, 0.0, 1e-6);
    assert_near(s.line.dist_m, 2.0, 1e-6);
}

/* Away from vertical, the paper's slope/intercept fit (eqs. 19-20, 22-23) agrees with TLS. */
static void test_slope_fit_matches_tls_on_oblique_wall(void **state)
{
    (void)state;
    const wall_t w = {0.5, 2.0, 3.0, 0.8};
    double psi, rho;
    prv_truth(&w, &psi, &rho);
    for (int a = 0; a < 2; ++a) {
        lloc_rng_t rng;
        lloc_rng_seed(&rng, 7);
        prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, &w, 1, 0.0, &rng, NULL);
        lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_SLOPE, false);
        const size_t n = prv_extract(&c, NULL);
        expect_n(n, 1);
        assert_near(prv_wrap((double)g_seg[0].line.angle_rad - psi), 0.0, TOL0_PSI_RAD);
        assert_near(g_seg[0].line.dist_m, rho, TOL0_RHO_M);
    }
}

/* One wall; and a wall across the middle of the scan (beam 180 looks straight at it). */
static void test_single_wall_and_middle(void **state)
{
    (void)state;
    const wall_t walls[3] = {{-3.0, 1.2, 3.0, 1.2}, {2.0, -1.0, 2.0, 1.0}, {1.0, -2.5, 3.5, 1.0}};
    for (int wi = 0; wi < 3; ++wi) {
        for (int a = 0; a < 2; ++a) {
            for (int dyn = 0; dyn < 2; ++dyn) {
                const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, dyn != 0);
                prv_check_room(&c, &walls[wi], 1, 361, -PI / 2, 0.5 * DEG, 0.0, 3, TOL0_PSI_RAD, TOL0_RHO_M,
                               TOL0_END_M);
                prv_check_room(&c, &walls[wi], 1, 361, -PI / 2, 0.5 * DEG, 0.010, 3, TOLN_PSI_RAD, TOLN_RHO_M,
                               TOLN_END_M);
            }
        }
    }
    /* the middle wall spans beams either side of 180 in one piece */
    const lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 3);
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, &walls[1], 1, 0.010, &rng, NULL);
    assert_int_equal(prv_extract(&c, NULL), 1);
    assert_true(g_seg[0].first_beam < 180 && g_seg[0].last_beam > 180);
}

/* The scan's seam: a full-circle scan (721 beams from -pi) sees a wall behind the robot in two
 * pieces, beam 0.. and ..beam 720; both lie on the wall (no wrap-around merge: documented). */
static void test_full_circle_seam(void **state)
{
    (void)state;
    const wall_t w = {-1.5, -2.0, -1.5, 2.0};
    double psi, rho;
    prv_truth(&w, &psi, &rho);
    for (int a = 0; a < 2; ++a) {
        lloc_rng_t rng;
        lloc_rng_seed(&rng, 5);
        prv_cast(&g_scan, 721, -PI, 0.5 * DEG, &w, 1, 0.010, &rng, NULL);
        const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
        const size_t n = prv_extract(&c, NULL);
        expect_n(n, 2);
        assert_true(g_seg[0].first_beam < 5);
        assert_true(g_seg[1].last_beam > 715);
        for (size_t i = 0; i < n; ++i) {
            assert_near(prv_wrap((double)g_seg[i].line.angle_rad - psi), 0.0, 2 * TOLN_PSI_RAD);
            assert_near(g_seg[i].line.dist_m, rho, TOLN_RHO_M);
        }
    }
}

/* Corners at 90 and 120 degrees: two segments whose lines intersect at the corner. */
static void test_corners(void **state)
{
    (void)state;
    const double cx = 3.0, cy = 0.3;
    const double inner[2] = {90.0 * DEG, 120.0 * DEG};
    for (int ci = 0; ci < 2; ++ci) {
        /* a concave corner seen from inside: both walls run from the corner back past the robot */
        const double d0 = PI + inner[ci] / 2, d1 = PI - inner[ci] / 2;
        const wall_t w[2] = {{cx + 3.5 * cos(d0), cy + 3.5 * sin(d0), cx, cy}, {cx, cy, cx + 3.5 * cos(d1), cy + 3.5 * sin(d1)}};
        for (int a = 0; a < 2; ++a) {
            for (int noisy = 0; noisy < 2; ++noisy) {
                const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
                prv_check_room(&c, w, 2, 361, -PI / 2, 0.5 * DEG, noisy ? 0.010 : 0.0, 11,
                               noisy ? TOLN_PSI_RAD : TOL0_PSI_RAD, noisy ? TOLN_RHO_M : TOL0_RHO_M,
                               noisy ? TOLN_END_M : TOL0_END_M);
                /* intersection of the two fitted lines vs the true corner */
                const int k0 = prv_find(g_seg, 2, &w[0]);
                const int k1 = prv_find(g_seg, 2, &w[1]);
                assert_true(k0 >= 0 && k1 >= 0 && k0 != k1);
                const double a0 = g_seg[k0].line.angle_rad, r0 = g_seg[k0].line.dist_m;
                const double a1 = g_seg[k1].line.angle_rad, r1 = g_seg[k1].line.dist_m;
                const double det = cos(a0) * sin(a1) - sin(a0) * cos(a1);
                const double x = (r0 * sin(a1) - r1 * sin(a0)) / det;
                const double y = (cos(a0) * r1 - cos(a1) * r0) / det;
                assert_near(hypot(x - cx, y - cy), 0.0, noisy ? 0.02 : 0.005);
            }
        }
    }
}

/* A wall with short clutter in front (a 6 cm post, 5 beams) and a chair leg: no segment for the
 * clutter; the wall comes out in two pieces (the jump to the clutter breaks it). */
static void test_short_clutter(void **state)
{
    (void)state;
    const wall_t w[3] = {{3.0, -3.0, 3.0, 3.0}, {1.5, 0.20, 1.5, 0.26}, {1.0, -0.6, 1.02, -0.6}};
    for (int a = 0; a < 2; ++a) {
        for (int noisy = 0; noisy < 2; ++noisy) {
            lloc_rng_t rng;
            lloc_rng_seed(&rng, 9);
            prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 3, noisy ? 0.010 : 0.0, &rng, NULL);
            const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
            lloc_lines_stats_t st;
            const size_t n = prv_extract(&c, &st);
            double psi, rho;
            prv_truth(&w[0], &psi, &rho);
            assert_true(n >= 2 && n <= 3);
            for (size_t i = 0; i < n; ++i) {
                assert_near(prv_wrap((double)g_seg[i].line.angle_rad - psi), 0.0, TOLN_PSI_RAD);
                assert_near(g_seg[i].line.dist_m, rho, TOLN_RHO_M);
            }
        }
    }
}

/* Missing returns: scattered invalid beams (no return, 0x1FFx dazzle codes) inside a wall leave one
 * segment; a long dropout (a 0.6 m hole at 2 m) splits it; counters tell what was dropped. */
static void test_missing_returns(void **state)
{
    (void)state;
    const wall_t w = {2.0, -2.5, 2.0, 2.5};
    for (int a = 0; a < 2; ++a) {
        lloc_rng_t rng;
        lloc_rng_seed(&rng, 13);
        prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, &w, 1, 0.010, &rng, NULL);
        unsigned n_bad = 0;
        for (unsigned i = 100; i < 260; i += 7) {
            g_scan.status[i] = (i % 2) ? LLOC_BEAM_DAZZLE : LLOC_BEAM_NO_RETURN;
            n_bad++;
        }
        g_scan.range_mm[150] = 200;  /* below min range: dropped, not a point */
        g_scan.range_mm[151] = 0;
        lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
        lloc_lines_stats_t st;
        size_t n = prv_extract(&c, &st);
        expect_n(n, 1);
        assert_int_equal(st.n_too_near, 2);
        unsigned inv = 0;
        for (unsigned i = 0; i < 361; ++i) {
            inv += g_scan.status[i] != LLOC_BEAM_OK;
        }
        assert_int_equal(st.n_invalid, inv);
        assert_true(inv >= n_bad);
        /* a hole of 20 beams around the middle (about 0.7 m of wall at 2 m) */
        for (unsigned i = 170; i < 190; ++i) {
            g_scan.status[i] = LLOC_BEAM_ERROR;
        }
        n = prv_extract(&c, &st);
        expect_n(n, 2);
        assert_true(g_seg[0].last_beam < 170 && g_seg[1].first_beam >= 190);
        /* a far beam beyond max_range is counted as such */
        c.max_range_m = 2.2f;
        n = prv_extract(&c, &st);
        assert_true(st.n_too_far > 0);
    }
}

/* 181, 361, 401, 660, 682 beams (SICK 1 deg, SICK 0.5 deg, 100 deg at 0.25, 232 deg, Hokuyo 240 deg). */
static void test_beam_counts(void **state)
{
    (void)state;
    const struct {
        unsigned nb;
        double fov_deg;
    } geo[5] = {{181, 180.0}, {361, 180.0}, {401, 100.0}, {660, 232.0}, {682, 239.6}};
    wall_t w[4];
    prv_room(w, 20.0 * DEG);
    for (int g = 0; g < 5; ++g) {
        const double inc = geo[g].fov_deg * DEG / (geo[g].nb - 1);
        for (int a = 0; a < 2; ++a) {
            const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
            prv_check_room(&c, w, 4, geo[g].nb, -0.5 * geo[g].fov_deg * DEG, inc, 0.010, 21, TOLN_PSI_RAD,
                           TOLN_RHO_M, geo[g].nb == 181 ? 2 * TOLN_END_M : TOLN_END_M);
        }
    }
}

/* Dynamic threshold: every segment carries its own threshold within [floor, disTmax]; with the
 * paper's exact rule (scale 1, no floor) the extractor still runs and stays within disTmax. */
static void test_dynamic_threshold(void **state)
{
    (void)state;
    wall_t w[4];
    prv_room(w, 30.0 * DEG);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 17);
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, 0.010, &rng, NULL);
    lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, true);
    size_t n = prv_extract(&c, NULL);
    assert_true(n >= 3);
    bool differ = false;
    for (size_t i = 0; i < n; ++i) {
        assert_true(g_seg[i].threshold_m >= c.dist_thresh_min_m && g_seg[i].threshold_m <= c.dist_thresh_max_m);
        differ |= g_seg[i].threshold_m != g_seg[0].threshold_m;
    }
    assert_true(differ);
    c.dyn_scale = 1.0f;
    c.dist_thresh_min_m = 0.0f;
    n = prv_extract(&c, NULL);
    assert_true(n >= 3);
    for (size_t i = 0; i < n; ++i) {
        assert_true(g_seg[i].threshold_m < c.dist_thresh_max_m);
        assert_true(g_seg[i].threshold_m < 0.03f);  /* about the 75th percentile of 10 mm noise */
    }
    /* fixed threshold: all segments carry disT */
    c.dynamic_threshold = false;
    n = prv_extract(&c, NULL);
    for (size_t i = 0; i < n; ++i) {
        assert_near(g_seg[i].threshold_m, c.dist_thresh_m, 0.0);
    }
}

/* Monte Carlo: empirical variances of (psi, rho) vs the predicted covariance, ratio in [0.8, 1.25]. */
static void prv_mc(uint8_t algo, const wall_t *w, double s0, double s1, double sphi, double sb)
{
    enum { N = 3000 };
    lloc_lines_cfg_t c = prv_cfg(algo, LLOC_LINES_FIT_TLS, false);
    c.sigma_r0_m = (lloc_real_t)s0;
    c.sigma_r1 = (lloc_real_t)s1;
    c.sigma_phi_rad = (lloc_real_t)sphi;
    c.sigma_bias_m = (lloc_real_t)sb;  /* 0: independent beams only */
    c.sigma_tilt_m = 0.0f;             /* the draws below have no tilt (test_tilt_term_finite_difference) */
    c.dist_thresh_m = 0.10f;  /* every point an inlier: the same set each trial */
    c.max_gap_m = 0.5f;
    double psi0, rho0;
    prv_truth(w, &psi0, &rho0);
    double sp = 0, sr = 0, spp = 0, srr = 0, spr = 0, paa = 0, pab = 0, pbb = 0;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 1234);
    int cnt = 0;
    for (int t = 0; t < N; ++t) {
        /* noise-free cast, then noise applied in double per the model (range and bearing) */
        memset(&g_scan, 0, sizeof g_scan);
        const unsigned nb = 361;
        g_scan.n_beams = nb;
        g_scan.start_angle_rad = (lloc_real_t)(-PI / 2);
        g_scan.increment_rad = (lloc_real_t)(0.5 * DEG);
        const double bias = sb * lloc_rng_normal(&rng);  /* one offset for every beam of this scan */
        for (unsigned i = 0; i < nb; ++i) {
            const double a = -PI / 2 + i * 0.5 * DEG + sphi * lloc_rng_normal(&rng);
            const double den = cos(a - psi0);
            const double r = den > 0.05 ? rho0 / den : -1.0;
            const double y = r * sin(a), x = r * cos(a);
            const bool on = r > 0 && x >= fmin(w->x1, w->x2) - 1e-9 && x <= fmax(w->x1, w->x2) + 1e-9 &&
                            y >= fmin(w->y1, w->y2) - 1e-9 && y <= fmax(w->y1, w->y2) + 1e-9;
            if (!on) {
                g_scan.status[i] = LLOC_BEAM_NO_RETURN;
                continue;
            }
            const double rn = r + bias + (s0 + s1 * r) * lloc_rng_normal(&rng);
            /* keep sub-mm resolution out of it: ranges are whole mm, so use sigma >> 1 mm */
            g_scan.range_mm[i] = (uint16_t)floor(rn * 1000.0 + 0.5);
            g_scan.status[i] = LLOC_BEAM_OK;
        }
        size_t n = 0;
        assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, NULL), LLOC_OK);
        if (n != 1) {
            continue;
        }
        const double dp = prv_wrap((double)g_seg[0].line.angle_rad - psi0);
        const double dr = (double)g_seg[0].line.dist_m - rho0;
        sp += dp;
        sr += dr;
        spp += dp * dp;
        srr += dr * dr;
        spr += dp * dr;
        paa += g_seg[0].line.cov.aa;
        pab += g_seg[0].line.cov.ab;
        pbb += g_seg[0].line.cov.bb;
        cnt++;
    }
    assert_true(cnt > N * 9 / 10);
    const double vp = spp / cnt - (sp / cnt) * (sp / cnt);
    const double vr = srr / cnt - (sr / cnt) * (sr / cnt);
    const double cpr = spr / cnt - (sp / cnt) * (sr / cnt);
    const double ratio_p = vp / (paa / cnt);
    const double ratio_r = vr / (pbb / cnt);
    print_message("# mc algo %u wall (%.1f,%.1f)-(%.1f,%.1f) s0 %.3f s1 %.3f sphi %.4f sb %.3f: var psi ratio %.3f, "
                  "var rho ratio %.3f, corr emp %.3f pred %.3f\n",
                  algo, w->x1, w->y1, w->x2, w->y2, s0, s1, sphi, sb, ratio_p, ratio_r, cpr / sqrt(vp * vr),
                  pab / sqrt(paa * pbb));
    assert_true(ratio_p >= 0.8 && ratio_p <= 1.25);
    assert_true(ratio_r >= 0.8 && ratio_r <= 1.25);
    /* the correlation matters for the EKF: empirical and predicted within 0.1 */
    assert_near(cpr / sqrt(vp * vr), pab / sqrt(paa * pbb), 0.1);
}

static void test_covariance_monte_carlo(void **state)
{
    (void)state;
    const wall_t oblique = {0.8, 2.2, 3.5, 0.4};  /* centroid off the foot point: psi/rho correlated */
    const wall_t front = {2.0, -1.0, 2.0, 1.5};
    for (int a = 0; a < 2; ++a) {
        prv_mc(k_algos[a], &oblique, 0.010, 0.0, 0.0, 0.0);
        prv_mc(k_algos[a], &front, 0.010, 0.0, 0.0, 0.0);
        prv_mc(k_algos[a], &oblique, 0.005, 0.005, 0.002, 0.0);
        /* a range offset common to the scan on top: the predicted covariance includes it */
        prv_mc(k_algos[a], &oblique, 0.010, 0.0, 0.0, 0.020);
        prv_mc(k_algos[a], &front, 0.010, 0.0, 0.0, 0.020);
    }
}

/* ---- correlated range error (lines.h, "Correlated range error") ----------------------------- */

/* Add b_mm to every valid range of g_scan. */
static void prv_shift_ranges(const lloc_scan_t *src, int b_mm)
{
    g_scan = *src;
    for (unsigned i = 0; i < g_scan.n_beams; ++i) {
        if (g_scan.status[i] == LLOC_BEAM_OK) {
            g_scan.range_mm[i] = (uint16_t)((int)g_scan.range_mm[i] + b_mm);
        }
    }
}

/* dbias = d(psi, rho)/db against a central difference: every range +-B, the same points refitted. */
static void test_bias_jacobian_finite_difference(void **state)
{
    (void)state;
    static lloc_scan_t base;
    const wall_t walls[] = {
        {1.0, -1.5, 1.0, 1.5},   /* straight ahead, near */
        {3.0, -2.0, 3.0, 2.0},   /* ahead, farther */
        {6.0, -1.0, 6.0, 3.0},   /* far, off-centre: oblique incidence */
        {0.8, 2.2, 3.5, 0.4},    /* oblique, foot point off the segment */
        {-2.0, 1.2, 3.0, 1.2},   /* to the left, grazing at one end */
        {0.5, -3.0, 4.0, -0.6},  /* to the right, steep */
    };
    enum { B_MM = 20 };
    const double tol_rel = 0.02;
    for (size_t wi = 0; wi < sizeof walls / sizeof walls[0]; ++wi) {
        for (int a = 0; a < 2; ++a) {
            lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
            c.dist_thresh_m = 0.10f;  /* every point an inlier: the same set in the three fits */
            c.max_gap_m = 1.0f;
            c.refine_ends = 0u;
            c.min_length_m = 0.0f;
            prv_cast(&base, 361, -PI / 2, 0.5 * DEG, &walls[wi], 1, 0.0, NULL, NULL);
            lloc_segment_t s0, sp, sm;
            prv_shift_ranges(&base, 0);
            expect_n(prv_extract(&c, NULL), 1);
            s0 = g_seg[0];
            prv_shift_ranges(&base, B_MM);
            expect_n(prv_extract(&c, NULL), 1);
            sp = g_seg[0];
            prv_shift_ranges(&base, -B_MM);
            expect_n(prv_extract(&c, NULL), 1);
            sm = g_seg[0];
            assert_int_equal(sp.n_points, s0.n_points);
            assert_int_equal(sm.n_points, s0.n_points);
            const double b = B_MM * 1e-3;
            const double fd_psi = prv_wrap((double)sp.line.angle_rad - (double)sm.line.angle_rad) / (2.0 * b);
            const double fd_rho = ((double)sp.line.dist_m - (double)sm.line.dist_m) / (2.0 * b);
            print_message("# dbias wall %zu algo %d: dpsi/db %.5f (fd %.5f) rad/m, drho/db %.5f (fd %.5f)\n", wi, a,
                          (double)s0.dbias[0], fd_psi, (double)s0.dbias[1], fd_rho);
            assert_near(s0.dbias[0], fd_psi, tol_rel * fabs(fd_psi) + 2e-4);
            assert_near(s0.dbias[1], fd_rho, tol_rel * fabs(fd_rho) + 2e-4);
            /* the covariance gains exactly sigma_b^2 J J^T */
            lloc_lines_cfg_t c0 = c;
            c0.sigma_bias_m = 0.0f;
            prv_shift_ranges(&base, 0);
            expect_n(prv_extract(&c0, NULL), 1);
            const double sb2 = (double)c.sigma_bias_m * (double)c.sigma_bias_m;
            const double j0 = s0.dbias[0], j1 = s0.dbias[1];
            assert_near(s0.line.cov.aa, (double)g_seg[0].line.cov.aa + sb2 * j0 * j0, 1e-6 * (double)s0.line.cov.aa);
            assert_near(s0.line.cov.ab, (double)g_seg[0].line.cov.ab + sb2 * j0 * j1,
                        1e-6 * sqrt((double)s0.line.cov.aa * (double)s0.line.cov.bb));
            assert_near(s0.line.cov.bb, (double)g_seg[0].line.cov.bb + sb2 * j1 * j1, 1e-6 * (double)s0.line.cov.bb);
            assert_near(g_seg[0].dbias[0], s0.dbias[0], 0.0);  /* J does not depend on sigma_b */
        }
    }
    /* lloc_lines_fit (points as beams from the origin) gives the same J as the extractor */
    lloc_point_t p[50];
    for (int i = 0; i < 50; ++i) {
        p[i].x_m = (lloc_real_t)(0.8 + 2.7 * i / 49.0);
        p[i].y_m = (lloc_real_t)(2.2 - 1.8 * i / 49.0);
    }
    lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
    lloc_segment_t s0, sp;
    assert_int_equal(lloc_lines_fit(&c, p, 50, &s0), LLOC_OK);
    for (int i = 0; i < 50; ++i) {  /* every point 1 mm farther along its own beam */
        const double r = hypot((double)p[i].x_m, (double)p[i].y_m);
        p[i].x_m = (lloc_real_t)((double)p[i].x_m * (r + 1e-3) / r);
        p[i].y_m = (lloc_real_t)((double)p[i].y_m * (r + 1e-3) / r);
    }
    assert_int_equal(lloc_lines_fit(&c, p, 50, &sp), LLOC_OK);
    assert_near(s0.dbias[0], prv_wrap((double)sp.line.angle_rad - (double)s0.line.angle_rad) / 1e-3, 0.01);
    assert_near(s0.dbias[1], ((double)sp.line.dist_m - (double)s0.line.dist_m) / 1e-3, 0.01);
}

/* The tilt term: a range error that grows linearly along the wall, D u_k / len along each beam
 * (u_k the point's place along the line from the centroid, len the segment's length as the fit
 * sees it, sqrt(12 var(u))), refitted, against what the covariance gains, sigma_t^2 K K^T. */
static void test_tilt_term_finite_difference(void **state)
{
    (void)state;
    static const double ends[3][4] = {{0.8, 2.2, 3.5, 0.4}, {3.0, -2.0, 3.0, 2.0}, {0.5, -3.0, 4.0, -0.6}};
    for (int w = 0; w < 3; ++w) {
        enum { N = 80 };
        lloc_point_t p[N], q[N];
        for (int i = 0; i < N; ++i) {
            p[i].x_m = (lloc_real_t)(ends[w][0] + (ends[w][2] - ends[w][0]) * i / (N - 1.0));
            p[i].y_m = (lloc_real_t)(ends[w][1] + (ends[w][3] - ends[w][1]) * i / (N - 1.0));
        }
        lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
        c.sigma_tilt_m = 0.0f;
        lloc_segment_t s0, s1, sp, sm;
        assert_int_equal(lloc_lines_fit(&c, p, N, &s0), LLOC_OK);
        c.sigma_tilt_m = 0.02f;
        assert_int_equal(lloc_lines_fit(&c, p, N, &s1), LLOC_OK);
        const double st2 = 0.02 * 0.02;
        const double k2psi = ((double)s1.line.cov.aa - (double)s0.line.cov.aa) / st2;
        const double k2rho = ((double)s1.line.cov.bb - (double)s0.line.cov.bb) / st2;
        const double kpr = ((double)s1.line.cov.ab - (double)s0.line.cov.ab) / st2;
        /* the perturbation: u_k along the fitted direction from the centroid */
        const double psi = (double)s0.line.angle_rad;
        const double tx = -sin(psi), ty = cos(psi);
        double cx = 0.0, cy = 0.0, suu = 0.0;
        for (int i = 0; i < N; ++i) {
            cx += (double)p[i].x_m / N;
            cy += (double)p[i].y_m / N;
        }
        for (int i = 0; i < N; ++i) {
            const double u = tx * ((double)p[i].x_m - cx) + ty * ((double)p[i].y_m - cy);
            suu += u * u;
        }
        const double len = sqrt(12.0 * suu / N) + 1e-3;
        const double D = 2e-3;
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            for (int i = 0; i < N; ++i) {
                const double u = tx * ((double)p[i].x_m - cx) + ty * ((double)p[i].y_m - cy);
                const double r = hypot((double)p[i].x_m, (double)p[i].y_m);
                const double dr = sgn * D * u / len;
                q[i].x_m = (lloc_real_t)((double)p[i].x_m * (r + dr) / r);
                q[i].y_m = (lloc_real_t)((double)p[i].y_m * (r + dr) / r);
            }
            assert_int_equal(lloc_lines_fit(&c, q, N, sgn > 0 ? &sp : &sm), LLOC_OK);
        }
        const double fd_psi = prv_wrap((double)sp.line.angle_rad - (double)sm.line.angle_rad) / (2.0 * D);
        const double fd_rho = ((double)sp.line.dist_m - (double)sm.line.dist_m) / (2.0 * D);
        print_message("# tilt wall %d: K_psi^2 %.5f (fd %.5f), K_rho^2 %.5f (fd %.5f), K_psi K_rho %.5f (fd %.5f)\n", w,
                      k2psi, fd_psi * fd_psi, k2rho, fd_rho * fd_rho, kpr, fd_psi * fd_rho);
        assert_near(k2psi, fd_psi * fd_psi, 0.03 * fd_psi * fd_psi + 1e-4);
        assert_near(k2rho, fd_rho * fd_rho, 0.03 * fd_rho * fd_rho + 1e-4);
        assert_near(kpr, fd_psi * fd_rho, 0.03 * fabs(fd_psi * fd_rho) + 1e-4);
    }
}

/* A long wall's covariance stops shrinking at the sigma_b level as points are added (denser
 * beams over the same wall); with sigma_b = 0 it keeps shrinking like 1/N. */
static void test_bias_floor_long_wall(void **state)
{
    (void)state;
    const wall_t w = {3.0, -4.0, 3.0, 4.0};  /* 8 m wall, 3 m ahead: 106 degrees of the field */
    const unsigned nbs[3] = {181, 361, 721};
    double var_rho[2][3], var_psi[2][3], jr[3];
    for (int with_bias = 0; with_bias < 2; ++with_bias) {
        for (int k = 0; k < 3; ++k) {
            lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
            c.sigma_bias_m = with_bias ? 0.02f : 0.0f;
            c.dist_thresh_m = 0.10f;
            c.max_gap_m = 1.0f;
            prv_cast(&g_scan, nbs[k], -PI / 2, PI / (nbs[k] - 1), &w, 1, 0.0, NULL, NULL);
            expect_n(prv_extract(&c, NULL), 1);
            var_rho[with_bias][k] = g_seg[0].line.cov.bb;
            var_psi[with_bias][k] = g_seg[0].line.cov.aa;
            jr[k] = g_seg[0].dbias[1];
            print_message("# long wall %u beams, %u points, sigma_b %.2f: sigma_rho %.2f mm, sigma_psi %.3f mrad\n",
                          nbs[k], g_seg[0].n_points, (double)c.sigma_bias_m, 1e3 * sqrt(var_rho[with_bias][k]),
                          1e3 * sqrt(var_psi[with_bias][k]));
        }
    }
    for (int k = 0; k < 3; ++k) {
        /* never below the common part: sigma_b^2 (drho/db)^2, and drho/db is about mean cos = 0.6 .. 1 */
        assert_true(jr[k] > 0.5 && jr[k] < 1.0);
        assert_true(var_rho[1][k] >= 0.02 * 0.02 * jr[k] * jr[k]);
    }
    /* independent beams: 4x the points, about 1/4 of the variance; with the common part: > 0.9 */
    assert_true(var_rho[0][2] < 0.35 * var_rho[0][0]);
    assert_true(var_rho[1][2] > 0.9 * var_rho[1][0]);
    assert_true(sqrt(var_rho[1][2]) > 0.01);  /* 1 cm at least, whatever the number of points */
}

/* ---- the work area ------------------------------------------------------------------------ */

static void test_work_init(void **state)
{
    (void)state;
    wall_t w[4];
    prv_room(w, 0.2);
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, 0.0, NULL, NULL);
    const lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
    size_t n = prv_extract(&c, NULL);
    static lloc_segment_t ref[64];
    memcpy(ref, g_seg, sizeof ref);
    /* garbage that happens to look like a valid table for this geometry, then init: rebuilt */
    memset(&g_work, 0x5A, sizeof g_work);
    g_work.trig_n = 361;
    g_work.trig_check = (uint16_t)(361u ^ 0xA5A5u);
    g_work.trig_start_rad = g_scan.start_angle_rad;
    g_work.trig_inc_rad = g_scan.increment_rad;
    lloc_lines_work_init(&g_work);
    assert_int_equal(g_work.trig_n, 0);
    assert_int_equal(prv_extract(&c, NULL), n);
    assert_memory_equal(ref, g_seg, n * sizeof g_seg[0]);
}

/* ---- per-beam timing and de-skew (lines.h, lloc_lines_twist_t) --------------------------- */

/* The timing model against its formula (and, for 361 beams / 2 sweeps, the simulator's: even
 * beams from the first sweep, odd from the second, 0.5 deg of field per 1/720 of a sweep). */
static void test_beam_timing(void **state)
{
    (void)state;
    lloc_lines_cfg_t c;
    lloc_lines_cfg_default(&c);
    const double T = 1.0 / 75.0;
    double hi = 0.0;
    for (unsigned i = 0; i < 361; ++i) {
        const double sim = (i % 2) * T + (0.5 * i) / 360.0 * T;  /* host/lineloc/sim/lrf.py */
        assert_near(lloc_lines_beam_offset_s(&c, 361, (uint16_t)i), sim, 1e-7);
        hi = fmax(hi, sim);
    }
    assert_near(lloc_lines_ref_offset_s(&c, 361), 0.5 * hi, 1e-7);
    assert_near(hi, T + 359.0 / 720.0 * T, 1e-12);  /* the last beam of the second sweep */
    /* one sweep over the whole revolution (a scanner without interlacing) */
    c.n_sweeps = 1;
    c.fov_share = 1.0f;
    assert_near(lloc_lines_beam_offset_s(&c, 181, 180), T, 1e-7);
    assert_near(lloc_lines_ref_offset_s(&c, 181), 0.5 * T, 1e-7);
    /* four sweeps of 721 beams: the latest is beam 719 (sweep 3) */
    c.n_sweeps = 4;
    c.fov_share = 0.5f;
    assert_near(lloc_lines_ref_offset_s(&c, 721), 0.5 * (3.0 * T + 719.0 / 720.0 * 0.5 * T), 1e-7);
    /* degenerate counts */
    assert_near(lloc_lines_beam_offset_s(&c, 1, 0), 0.0, 0.0);
    assert_near(lloc_lines_ref_offset_s(&c, 1), 0.0, 0.0);
    assert_near(lloc_lines_beam_offset_s(&c, 361, 361), 0.0, 0.0);
    c.n_sweeps = 2;
    assert_near(lloc_lines_ref_offset_s(&c, 2), 0.5 * (T + 0.5 * T), 1e-7);
}

/* The pose at tau of a sensor moving with the constant twist (vx, vy, w), exact. */
static void prv_twist_pose(double vx, double vy, double w, double tau, double pose[3])
{
    const double th = w * tau;
    const double a = fabs(th) > 1e-12 ? sin(th) / th : 1.0;
    const double b = fabs(th) > 1e-12 ? (1.0 - cos(th)) / th : 0.0;
    pose[0] = tau * (a * vx - b * vy);
    pose[1] = tau * (b * vx + a * vy);
    pose[2] = th;
}

/* Ray-cast walls (given in the frame of the sensor at the reference time) with every beam taken
 * from the sensor pose at its own time; noise-free, whole mm. */
static void prv_cast_moving(lloc_scan_t *sc, const lloc_lines_cfg_t *c, const wall_t *walls, size_t nw, double vx,
                            double vy, double w)
{
    const unsigned nb = 361;
    const double t_ref = lloc_lines_ref_offset_s(c, (uint16_t)nb);
    memset(sc, 0, sizeof *sc);
    sc->n_beams = (uint16_t)nb;
    sc->start_angle_rad = (lloc_real_t)(-PI / 2);
    sc->increment_rad = (lloc_real_t)(0.5 * DEG);
    for (unsigned i = 0; i < nb; ++i) {
        double pose[3];
        prv_twist_pose(vx, vy, w, (double)lloc_lines_beam_offset_s(c, (uint16_t)nb, (uint16_t)i) - t_ref, pose);
        /* the walls in the beam's own sensor frame */
        wall_t local[8];
        const double cs = cos(pose[2]), sn = sin(pose[2]);
        for (size_t j = 0; j < nw; ++j) {
            const double x1 = walls[j].x1 - pose[0], y1 = walls[j].y1 - pose[1];
            const double x2 = walls[j].x2 - pose[0], y2 = walls[j].y2 - pose[1];
            local[j] = (wall_t){cs * x1 + sn * y1, -sn * x1 + cs * y1, cs * x2 + sn * y2, -sn * x2 + cs * y2};
        }
        static lloc_scan_t one;
        prv_cast(&one, nb, -PI / 2, 0.5 * DEG, local, nw, 0.0, NULL, NULL);
        sc->range_mm[i] = one.range_mm[i];
        sc->status[i] = one.status[i];
    }
}

/* Worst (psi, rho) error of the walls that 20 beams or more see, in the reference frame (a wall
 * not found: pi and 1 km). */
static void prv_wall_errors(size_t n, const wall_t *walls, size_t nw, double *e_psi, double *e_rho, size_t *n_walls)
{
    static lloc_scan_t tmp;
    static int hit[LLOC_CFG_MAX_BEAMS];
    prv_cast(&tmp, 361, -PI / 2, 0.5 * DEG, walls, nw, 0.0, NULL, hit);
    *e_psi = 0.0;
    *e_rho = 0.0;
    *n_walls = 0;
    for (size_t j = 0; j < nw; ++j) {
        unsigned hits = 0;
        for (unsigned i = 0; i < 361; ++i) {
            hits += hit[i] == (int)j;
        }
        if (hits < 20u) {
            continue;
        }
        (*n_walls)++;
        const int k = prv_find(g_seg, n, &walls[j]);
        if (k < 0) {  /* lost: the worst error there is */
            *e_psi = PI;
            *e_rho = 1e3;
            continue;
        }
        double psi, rho;
        prv_truth(&walls[j], &psi, &rho);
        *e_psi = fmax(*e_psi, fabs(prv_wrap((double)g_seg[k].line.angle_rad - psi)));
        *e_rho = fmax(*e_rho, fabs((double)g_seg[k].line.dist_m - rho));
    }
}

static void test_deskew_moving_sensor(void **state)
{
    (void)state;
    wall_t w[4];
    prv_room(w, 25.0 * DEG);
    const struct {
        double vx, vy, w;
    } tw[4] = {{1.5, 0.0, 0.0}, {0.0, 0.0, 2.0}, {1.0, 0.3, -1.2}, {-0.8, 0.0, 3.0}};
    for (int a = 0; a < 2; ++a) {
        for (int t = 0; t < 4; ++t) {
            lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
            prv_cast_moving(&g_scan, &c, w, 4, tw[t].vx, tw[t].vy, tw[t].w);
            const lloc_lines_twist_t twist = {(lloc_real_t)tw[t].vx, (lloc_real_t)tw[t].vy, (lloc_real_t)tw[t].w};
            size_t n = 0;
            assert_int_equal(lloc_lines_extract_moving(&c, &g_scan, &twist, &g_work, g_seg, 64, &n, NULL), LLOC_OK);
            double ep, er;
            size_t nw;
            prv_wall_errors(n, w, 4, &ep, &er, &nw);
            /* without de-skew: the scan as if taken at one instant */
            size_t n0 = 0;
            assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n0, NULL), LLOC_OK);
            double ep0 = 0.0, er0 = 0.0;
            prv_wall_errors(n0, w, 4, &ep0, &er0, &nw);
            print_message("# deskew algo %d twist (%.1f, %.1f, %.1f): psi err %.2f mrad (%.4g without), "
                          "rho err %.2f mm (%.4g without), %zu segments (%zu without)\n", a, tw[t].vx, tw[t].vy, tw[t].w, 1e3 * ep,
                          1e3 * ep0, 1e3 * er, 1e3 * er0, n, n0);
            expect_n(n, nw);
            assert_true(ep < TOL0_PSI_RAD);
            assert_true(er < TOL0_RHO_M);
            assert_true(ep0 > 2.0 * ep || er0 > 2.0 * er);  /* de-skew mattered */
        }
    }
}

/* Field by field, bit for bit (the struct's padding is not compared). */
static void prv_assert_same_seg(const lloc_segment_t *a, const lloc_segment_t *b)
{
    assert_memory_equal(&a->p1, &b->p1, sizeof a->p1);
    assert_memory_equal(&a->p2, &b->p2, sizeof a->p2);
    assert_memory_equal(&a->line, &b->line, sizeof a->line);
    assert_int_equal(a->n_points, b->n_points);
    assert_int_equal(a->first_beam, b->first_beam);
    assert_int_equal(a->last_beam, b->last_beam);
    assert_memory_equal(&a->threshold_m, &b->threshold_m, sizeof a->threshold_m);
    assert_memory_equal(a->dbias, b->dbias, sizeof a->dbias);
}

/* twist NULL, deskew = 0 or a zero twist: bit for bit lloc_lines_extract; a non-finite twist is refused. */
static void test_deskew_off_is_identical(void **state)
{
    (void)state;
    wall_t w[4];
    prv_room(w, -0.4);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 31);
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, 0.010, &rng, NULL);
    static lloc_segment_t ref[64], got[64];
    for (int a = 0; a < 2; ++a) {
        lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, a == 0);
        size_t n_ref = 0, n = 0;
        lloc_lines_stats_t st_ref, st;
        memset(ref, 0, sizeof ref);
        assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, ref, 64, &n_ref, &st_ref), LLOC_OK);
        const lloc_lines_twist_t zero = {0.0f, 0.0f, 0.0f};
        const lloc_lines_twist_t fast = {2.0f, 0.5f, 3.0f};
        for (int k = 0; k < 3; ++k) {
            c.deskew = k == 1 ? 0u : 1u;
            const lloc_lines_twist_t *tw = k == 0 ? NULL : k == 1 ? &fast : &zero;
            memset(got, 0, sizeof got);
            assert_int_equal(lloc_lines_extract_moving(&c, &g_scan, tw, &g_work, got, 64, &n, &st), LLOC_OK);
            assert_int_equal(n, n_ref);
            for (size_t i = 0; i < n; ++i) {
                prv_assert_same_seg(&got[i], &ref[i]);
            }
            assert_memory_equal(&st, &st_ref, sizeof st);
        }
        c.deskew = 1u;
        const lloc_lines_twist_t bad = {NAN, 0.0f, 0.0f};
        n = 5;
        assert_int_equal(lloc_lines_extract_moving(&c, &g_scan, &bad, &g_work, got, 64, &n, NULL),
                         LLOC_ERR_NONFINITE);
        assert_int_equal(n, 0);
        const lloc_lines_twist_t bad_w = {0.0f, 0.0f, INFINITY};
        assert_int_equal(lloc_lines_extract_moving(&c, &g_scan, &bad_w, &g_work, got, 64, &n, NULL),
                         LLOC_ERR_NONFINITE);
        /* a spin beyond the series' range (libm branch) still gives finite output */
        const lloc_lines_twist_t spin = {0.0f, 0.0f, 40.0f};
        assert_true(lloc_lines_extract_moving(&c, &g_scan, &spin, &g_work, got, 64, &n, NULL) == LLOC_OK);
        for (size_t i = 0; i < n; ++i) {
            assert_true(isfinite(got[i].line.angle_rad) && isfinite(got[i].line.cov.bb));
        }
    }
}

/* ---- the paper's rules, each decided by a scan built for it (§III.A.1) ------------------------ */

/* A scan with exactly N1 = 10 usable points, beams 175..184, on the wall x = 2 m moved by
 * off_m[k] along x: one group, so its fate is the extractor's verdict on that group. */
static void prv_rule_scan(const double off_m[10])
{
    memset(&g_scan, 0, sizeof g_scan);
    g_scan.n_beams = 361;
    g_scan.start_angle_rad = (lloc_real_t)(-PI / 2);
    g_scan.increment_rad = (lloc_real_t)(0.5 * DEG);
    for (unsigned i = 0; i < 361; ++i) {
        g_scan.status[i] = LLOC_BEAM_NO_RETURN;
    }
    for (unsigned k = 0; k < 10; ++k) {
        const double phi = -PI / 2 + (175 + k) * 0.5 * DEG;
        g_scan.range_mm[175 + k] = (uint16_t)floor((2.0 + off_m[k]) / cos(phi) * 1000.0 + 0.5);
        g_scan.status[175 + k] = LLOC_BEAM_OK;
    }
}

/* The distances of the 10 points to their own TLS line (computed here, in double), ascending. */
static void prv_rule_dists(double d[10])
{
    double x[10], y[10], mx = 0, my = 0;
    for (unsigned k = 0; k < 10; ++k) {
        const double phi = -PI / 2 + (175 + k) * 0.5 * DEG;
        x[k] = g_scan.range_mm[175 + k] * 1e-3 * cos(phi);
        y[k] = g_scan.range_mm[175 + k] * 1e-3 * sin(phi);
        mx += x[k] / 10;
        my += y[k] / 10;
    }
    double a = 0, b = 0, c = 0;
    for (unsigned k = 0; k < 10; ++k) {
        a += (x[k] - mx) * (x[k] - mx);
        b += (x[k] - mx) * (y[k] - my);
        c += (y[k] - my) * (y[k] - my);
    }
    const double ph = 0.5 * atan2(2 * b, a - c);
    const double nx = -sin(ph), ny = cos(ph);
    for (unsigned k = 0; k < 10; ++k) {
        d[k] = fabs(nx * (x[k] - mx) + ny * (y[k] - my));
    }
    for (unsigned i = 1; i < 10; ++i) {  /* insertion sort */
        for (unsigned j = i; j > 0 && d[j] < d[j - 1]; --j) {
            const double t = d[j];
            d[j] = d[j - 1];
            d[j - 1] = t;
        }
    }
}

/* N1 = 10, N2 = 8, nothing of ours in the way (no end refinement, no length or count minimum). */
static lloc_lines_cfg_t prv_rule_cfg(bool dyn)
{
    lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, dyn);
    c.refine_ends = 0u;
    c.min_points = 2u;
    c.min_length_m = 0.0f;
    c.max_gap_m = 0.5f;
    c.dyn_scale = 1.0f;          /* the paper's threshold: d_N2 itself */
    c.dist_thresh_min_m = 0.0f;
    assert_int_equal(lloc_lines_n2(&c), 8);
    return c;
}

static size_t prv_rule_run(const lloc_lines_cfg_t *c, lloc_lines_stats_t *st)
{
    size_t n = 99;
    assert_int_equal(lloc_lines_extract(c, &g_scan, &g_work, g_seg, 64, &n, st), LLOC_OK);
    assert_int_equal(st->n_groups, 1);
    assert_int_equal(st->n_groups_rejected, n == 0u ? 1 : 0);
    return n;
}

/* (a) The dynamic threshold is the N2-th smallest distance of the group. Sorted distances here
 * are about 0.3 0.5 1.4 3.8 4.2 5.7 6.4 | 17.4 | 57.6 61.9 mm: with disTmax = 40 mm only the
 * 8th (N2-th) gives a line: the 9th, 10th (largest) are above disTmax, the 7th leaves 7 < N2
 * inliers. The segment's threshold is d_N2 (and dyn_scale * d_N2 with a scale). */
static void test_rule_dynamic_threshold_is_n2th_distance(void **state)
{
    (void)state;
    const double off[10] = {0, 0, 0, 0, 0.02, 0, 0, 0, 0.06, -0.06};
    prv_rule_scan(off);
    double d[10];
    prv_rule_dists(d);
    lloc_lines_cfg_t c = prv_rule_cfg(true);
    c.dist_thresh_max_m = 0.04f;
    /* the construction: d_7 well below d_8 < disTmax < d_9 */
    assert_true(d[6] < 0.5 * d[7] && d[7] < 0.035 && d[8] > 0.045);
    lloc_lines_stats_t st;
    expect_n(prv_rule_run(&c, &st), 1);
    assert_int_equal(g_seg[0].n_points, 8);
    assert_near(g_seg[0].threshold_m, d[7], 2e-4);
    /* with a scale: 3 d_N2 (52 mm, below d_9 = 58 mm: still 8 inliers) when disTmax allows it */
    c.dyn_scale = 3.0f;
    c.dist_thresh_max_m = 0.10f;
    assert_true(3.0 * d[7] < d[8] - 0.003);
    expect_n(prv_rule_run(&c, &st), 1);
    assert_int_equal(g_seg[0].n_points, 8);
    assert_near(g_seg[0].threshold_m, 3.0 * d[7], 6e-4);
}

/* (b) N2 inliers make a line, N2 - 1 do not (fixed threshold 40 mm; the outliers are > 70 mm
 * from the group's line, the inliers < 10 mm). */
static void test_rule_n2_inliers(void **state)
{
    (void)state;
    lloc_lines_cfg_t c = prv_rule_cfg(false);
    c.dist_thresh_m = 0.04f;
    lloc_lines_stats_t st;
    double d[10];
    const double two_out[10] = {-0.08, 0.08, 0, 0, 0, 0, 0, 0, 0, 0};    /* 8 = N2 inliers */
    prv_rule_scan(two_out);
    prv_rule_dists(d);
    assert_true(d[7] < 0.01 && d[8] > 0.07);
    expect_n(prv_rule_run(&c, &st), 1);
    assert_int_equal(g_seg[0].n_points, 8);
    const double three_out[10] = {0.08, -0.08, 0, -0.08, 0, 0, 0, 0, 0, 0};  /* 7 = N2 - 1 */
    prv_rule_scan(three_out);
    prv_rule_dists(d);
    assert_true(d[6] < 0.01 && d[7] > 0.07);
    expect_n(prv_rule_run(&c, &st), 0);
    /* the same 7 inliers make a line when N2 is 7 (n2_frac 0.7): it is the count that decided */
    c.n2_frac = 0.7f;
    expect_n(prv_rule_run(&c, &st), 1);
    assert_int_equal(g_seg[0].n_points, 7);
}

/* (c) "If the N2-th distance was smaller than disTmax, it would be chosen": d_N2 >= disTmax
 * rejects the group, even at equality, and even when every point is within 1.5 disTmax. */
static void test_rule_dist_thresh_max_rejects(void **state)
{
    (void)state;
    const double off[10] = {0, 0, 0, 0, 0.02, 0, 0, 0, 0.06, -0.06};
    prv_rule_scan(off);
    lloc_lines_cfg_t c = prv_rule_cfg(true);
    lloc_lines_stats_t st;
    c.dist_thresh_max_m = 0.10f;
    expect_n(prv_rule_run(&c, &st), 1);
    const lloc_real_t dn2 = g_seg[0].threshold_m;  /* d_N2 exactly as the extractor computes it */
    c.dist_thresh_max_m = dn2;                     /* equal: not smaller, rejected */
    expect_n(prv_rule_run(&c, &st), 0);
#if defined(LLOC_CFG_REAL_DOUBLE)
    c.dist_thresh_max_m = nextafter(dn2, 1.0);
#else
    c.dist_thresh_max_m = nextafterf(dn2, 1.0f);   /* one ulp above: accepted, threshold d_N2 */
#endif
    expect_n(prv_rule_run(&c, &st), 1);
    assert_true(g_seg[0].threshold_m == dn2);
    /* well above: every point within 1.5 disTmax, d_N2 (17 mm) above disTmax (15 mm) */
    const double near_all[10] = {0, 0.005, -0.005, 0.0, 0.018, -0.018, 0.0, 0.005, 0.018, -0.018};
    prv_rule_scan(near_all);
    double d[10];
    prv_rule_dists(d);
    c.dist_thresh_max_m = 0.015f;
    assert_true(d[7] > 0.0155 && d[9] < 1.5 * 0.015);
    expect_n(prv_rule_run(&c, &st), 0);
    c.dist_thresh_max_m = 0.025f;  /* the same group with a larger disTmax: a line */
    expect_n(prv_rule_run(&c, &st), 1);
}

/* ---- short segments ------------------------------------------------------------------------- */

/* A 0.25 m board 1 m ahead (29 points): dropped below min_length_m, kept above; counted as short. */
static void test_min_length(void **state)
{
    (void)state;
    const wall_t w = {1.0, -0.125, 1.0, 0.125};
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, &w, 1, 0.0, NULL, NULL);
    for (int a = 0; a < 2; ++a) {
        lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
        lloc_lines_stats_t st;
        c.min_length_m = 0.3f;
        expect_n(prv_extract(&c, &st), 0);
        assert_true(st.n_short >= 1);
        c.min_length_m = 0.2f;
        expect_n(prv_extract(&c, &st), 1);
        assert_true(g_seg[0].n_points > 20);
        c.min_length_m = 0.0f;
        expect_n(prv_extract(&c, &st), 1);
    }
}

/* Short walls that end at corners, noise-free (whole mm): the corner's points of the next wall
 * that lie within disT of this one are trimmed, so the fitted angle stays within the noise-free
 * tolerance: worst 0.55 mrad here, 8.6 mrad without the studentised end test (lines.c,
 * prv_end_off). The back wall (0.45 m) of a niche 0.8 / 1.1 / 1.5 m deep, turned by -18..18 deg;
 * both extractors. */
static void test_short_walls_at_corners(void **state)
{
    (void)state;
    const double depth[3] = {0.8, 1.1, 1.5};
    double worst = 0.0;
    for (int di = 0; di < 3; ++di) {
        for (int rot = -2; rot <= 2; ++rot) {
            const double d = depth[di];
            wall_t w[3] = {{0.3, 0.25, d, 0.25}, {d, 0.25, d, -0.2}, {d, -0.2, 0.3, -0.2}};
            prv_rotate(w, 3, rot * 9.0 * DEG);
            prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 3, 0.0, NULL, NULL);
            for (int a = 0; a < 2; ++a) {
                const lloc_lines_cfg_t c = prv_cfg(k_algos[a], LLOC_LINES_FIT_TLS, false);
                const size_t n = prv_extract(&c, NULL);
                const int k = prv_find(g_seg, n, &w[1]);
                if (k < 0) {
                    prv_dump(n);
                }
                assert_true(k >= 0);
                double psi, rho;
                prv_truth(&w[1], &psi, &rho);
                const double e = fabs(prv_wrap((double)g_seg[k].line.angle_rad - psi));
                worst = fmax(worst, e);
                if (e >= TOL0_PSI_RAD) {
                    print_error("niche depth %.1f rot %d algo %d: psi error %.4f rad\n", d, rot, a, e);
                    prv_dump(n);
                }
                assert_true(e < TOL0_PSI_RAD);
                assert_near(g_seg[k].line.dist_m, rho, TOL0_RHO_M);
            }
        }
    }
    print_message("# short walls at corners: worst psi error %.2f mrad\n", 1e3 * worst);
}

static void test_bad_input(void **state)
{
    (void)state;
    lloc_lines_cfg_t c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
    wall_t w[4];
    prv_room(w, 0.3);
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, 0.0, NULL, NULL);
    size_t n = 77;
    lloc_lines_stats_t st;
    /* NaN configuration */
    c.dist_thresh_m = NAN;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_RANGE);
    assert_int_equal(n, 0);
    c = prv_cfg(LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false);
    /* NULLs */
    assert_int_equal(lloc_lines_extract(NULL, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_lines_extract(&c, NULL, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_lines_extract(&c, &g_scan, NULL, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, NULL, 64, &n, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, NULL, &st), LLOC_ERR_ARG);
    /* geometry */
    g_scan.n_beams = LLOC_CFG_MAX_BEAMS + 1;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    g_scan.n_beams = 0;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    g_scan.n_beams = 361;
    g_scan.increment_rad = 0.0f;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    g_scan.increment_rad = 0.1f;  /* 36 degrees of field of view per 10 beams: 2 pi exceeded */
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_ARG);
    g_scan.increment_rad = NAN;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_NONFINITE);
    g_scan.increment_rad = (float)(0.5 * DEG);
    g_scan.start_angle_rad = INFINITY;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_NONFINITE);
    g_scan.start_angle_rad = (float)(-PI / 2);
    /* a good call works after the bad ones (the trig table follows the geometry) */
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_OK);
    const size_t n_all = n;
    assert_int_equal(n_all, 3);
    /* a full output: the first cap kept, the rest counted, nothing written past cap */
    memset(g_seg, 0xAB, sizeof g_seg);
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 2, &n, &st), LLOC_ERR_FULL);
    assert_int_equal(n, 2);
    assert_int_equal(st.n_full, n_all - 2);
    const unsigned char *raw = (const unsigned char *)&g_seg[2];
    for (size_t i = 0; i < sizeof g_seg[2]; ++i) {
        assert_int_equal(raw[i], 0xAB);
    }
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, NULL, 0, &n, &st), LLOC_ERR_FULL);
    assert_int_equal(n, 0);
    /* all beams invalid / all too near */
    for (unsigned i = 0; i < 361; ++i) {
        g_scan.status[i] = (i & 1) ? LLOC_BEAM_DAZZLE : LLOC_BEAM_NO_RETURN;
    }
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_DEGENERATE);
    assert_int_equal(n, 0);
    assert_int_equal(st.n_invalid, 361);
    for (unsigned i = 0; i < 361; ++i) {
        g_scan.status[i] = LLOC_BEAM_OK;
        g_scan.range_mm[i] = 100;
    }
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_ERR_DEGENERATE);
    assert_int_equal(st.n_too_near, 361);
    /* all points identical range in a tiny arc: no crash, no NaN */
    for (unsigned i = 0; i < 361; ++i) {
        g_scan.range_mm[i] = 1000;
    }
    c.algorithm = LLOC_LINES_ALGO_SPLIT_MERGE;
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_OK);
    /* garbage work memory is fine (the trig cache guards itself) */
    memset(&g_work, 0x5A, sizeof g_work);
    c.algorithm = LLOC_LINES_ALGO_LSQ;
    prv_cast(&g_scan, 361, -PI / 2, 0.5 * DEG, w, 4, 0.0, NULL, NULL);
    assert_int_equal(lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, &st), LLOC_OK);
    assert_int_equal(n, 3);
    /* lloc_lines_fit argument checks */
    lloc_point_t p[3] = {{1.0f, 1.0f}, {1.0f, 1.0f}, {1.0f, 1.0f}};
    lloc_segment_t s;
    assert_int_equal(lloc_lines_fit(&c, p, 3, &s), LLOC_ERR_DEGENERATE);
    assert_int_equal(lloc_lines_fit(&c, p, 1, &s), LLOC_ERR_ARG);
    p[1].x_m = NAN;
    assert_int_equal(lloc_lines_fit(&c, p, 3, &s), LLOC_ERR_NONFINITE);
}

/* Random scans (random walls, clutter, invalid beams): never a crash, every output finite. */
static void test_random_scans_are_safe(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 99);
    for (int t = 0; t < 300; ++t) {
        const unsigned nb = 2 + (unsigned)(lloc_rng_uniform(&rng) * (LLOC_CFG_MAX_BEAMS - 2));
        g_scan.n_beams = (uint16_t)nb;
        g_scan.start_angle_rad = (float)lloc_rng_range(&rng, -PI, 0);
        g_scan.increment_rad = (float)(lloc_rng_range(&rng, 0.1, 1.0) * 2 * PI / nb);
        for (unsigned i = 0; i < nb; ++i) {
            g_scan.range_mm[i] = (uint16_t)(lloc_rng_uniform(&rng) < 0.5 ? 2000 + (i % 17) * 3
                                                                         : lloc_rng_uniform(&rng) * 65535);
            g_scan.status[i] = lloc_rng_uniform(&rng) < 0.1 ? LLOC_BEAM_DAZZLE : LLOC_BEAM_OK;
        }
        for (int a = 0; a < 2; ++a) {
            lloc_lines_cfg_t c = prv_cfg(k_algos[a], (uint8_t)(t & 1), (t & 2) != 0);
            c.n1 = (uint16_t)(3 + t % 40);
            c.min_points = (uint16_t)(2 + t % 9);
            c.max_range_m = 70.0f;
            size_t n;
            const lloc_status_t rc = lloc_lines_extract(&c, &g_scan, &g_work, g_seg, 64, &n, NULL);
            assert_true(rc == LLOC_OK || rc == LLOC_ERR_FULL || rc == LLOC_ERR_DEGENERATE);
            for (size_t i = 0; i < n; ++i) {
                assert_true(isfinite(g_seg[i].line.angle_rad) && isfinite(g_seg[i].line.dist_m));
                assert_true(isfinite(g_seg[i].line.cov.aa) && isfinite(g_seg[i].line.cov.bb));
                assert_true(isfinite(g_seg[i].p1.x_m) && isfinite(g_seg[i].p2.y_m));
                assert_true(g_seg[i].last_beam < nb);
            }
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_and_validation),
        cmocka_unit_test(test_room),
        cmocka_unit_test(test_vertical_wall_breaks_slope_fit),
        cmocka_unit_test(test_slope_fit_matches_tls_on_oblique_wall),
        cmocka_unit_test(test_single_wall_and_middle),
        cmocka_unit_test(test_full_circle_seam),
        cmocka_unit_test(test_corners),
        cmocka_unit_test(test_short_clutter),
        cmocka_unit_test(test_missing_returns),
        cmocka_unit_test(test_beam_counts),
        cmocka_unit_test(test_dynamic_threshold),
        cmocka_unit_test(test_covariance_monte_carlo),
        cmocka_unit_test(test_bias_jacobian_finite_difference),
        cmocka_unit_test(test_bias_floor_long_wall),
        cmocka_unit_test(test_tilt_term_finite_difference),
        cmocka_unit_test(test_work_init),
        cmocka_unit_test(test_beam_timing),
        cmocka_unit_test(test_deskew_moving_sensor),
        cmocka_unit_test(test_deskew_off_is_identical),
        cmocka_unit_test(test_rule_dynamic_threshold_is_n2th_distance),
        cmocka_unit_test(test_rule_n2_inliers),
        cmocka_unit_test(test_rule_dist_thresh_max_rejects),
        cmocka_unit_test(test_min_length),
        cmocka_unit_test(test_short_walls_at_corners),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_random_scans_are_safe),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
