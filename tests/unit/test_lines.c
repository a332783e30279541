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
#undef CASE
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
static void prv_mc(uint8_t algo, const wall_t *w, double s0, double s1, double sphi)
{
    enum { N = 3000 };
    lloc_lines_cfg_t c = prv_cfg(algo, LLOC_LINES_FIT_TLS, false);
    c.sigma_r0_m = (lloc_real_t)s0;
    c.sigma_r1 = (lloc_real_t)s1;
    c.sigma_phi_rad = (lloc_real_t)sphi;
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
            const double rn = r + (s0 + s1 * r) * lloc_rng_normal(&rng);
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
    print_message("# mc algo %u wall (%.1f,%.1f)-(%.1f,%.1f) s0 %.3f s1 %.3f sphi %.4f: var psi ratio %.3f, "
                  "var rho ratio %.3f, corr emp %.3f pred %.3f\n",
                  algo, w->x1, w->y1, w->x2, w->y2, s0, s1, sphi, ratio_p, ratio_r, cpr / sqrt(vp * vr),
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
        prv_mc(k_algos[a], &oblique, 0.010, 0.0, 0.0);
        prv_mc(k_algos[a], &front, 0.010, 0.0, 0.0);
        prv_mc(k_algos[a], &oblique, 0.005, 0.005, 0.002);
    }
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
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_random_scans_are_safe),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
