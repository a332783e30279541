/* lines_fx.c's put-off refits of the LSQ growth (prv_lazy_*, LLOC_CFG_FX_LINES_LAZY_REFIT), in one
 * program that includes lines_fx.c to reach its file-local helpers (the library's copy is then not
 * linked: nothing else this program uses refers to it). The growth with the refits put off,
 * prv_lsq_grow, against t_grow_every below, the growth as it was before (a refit after every
 * inlier, the float build's loop), on the same seed and points: the inliers' bits, the last
 * inlier, the sums and the line must be equal bit for bit, on
 *   - random walls with noise, outliers, corners and gaps, at ranges up to 120 m, with thresholds
 *     from 1 mm to 5 m; one in four a zigzag about the line at 0.8 to 1.05 thresholds;
 *   - points placed on purpose at the threshold of the line of refitting every inlier (thr and
 *     thr +- a few Q14 units): the decisions a bound cannot prove;
 *   - walls longer than PRV_LAZY_MAX_M inliers, and the slope fit (which refits every inlier);
 *   - an isotropic cloud, where a refit finds no line and the growth replays its inliers.
 * And the mechanism itself: on a plain wall most decisions are proven (no refit), near the
 * threshold none is; the replay switches the growth to a refit every inlier; the frame coordinates'
 * rounding to Q8 (prv_rnd36, which the beams' rotation shares) against its definition.
 * tools/fixed/lines_fx_fingerprint.c compares the two ways on every CSAIL scan (make
 * fixed-lazy-check).
 */
#include "test_util.h"

#include <math.h>

#include "../../firmware/core/src/lines_fx.c"

#define T_Q14(mm) ((int32_t)lround((mm) * 16384.0))

/* prv_lsq_grow before the put-off refits: a refit after every inlier */
static void t_grow_every(const lloc_lines_fx_cfg_t *cfg, lloc_lines_fx_work_t *w, size_t from, size_t n_pts, prv_seed_t *sd)
{
    const uint64_t g2 = prv_gap2_max(cfg);
    size_t skip = 0;
    for (size_t j = from; j < n_pts; ++j) {
        const lloc_fx_point_t p = w->pt[j];
        if (prv_dist(&sd->l, p) <= sd->thr) {
            if (prv_gap2(p, w->pt[sd->last]) > g2) {
                break;
            }
            prv_sums_add(&sd->s, p);
            prv_fx_line_t ln;
            if (prv_sums_line(cfg->fit, &sd->s, &ln)) {
                sd->l = ln;
            }
            lloc_bits_set(w->bits, j);
            sd->last = j;
            skip = 0;
        } else if (++skip > cfg->max_skip) {
            break;
        }
    }
}

static lloc_lines_fx_work_t g_w[2];

/* A seed of the first k points (all inliers) for thr; false when they make no line */
static bool t_seed(uint8_t fit, lloc_lines_fx_work_t *w, size_t k, lloc_q18_14_t thr, prv_seed_t *sd)
{
    (void)memset(w->bits, 0, sizeof w->bits);
    if (!prv_run_line(fit, w->pt, 0u, k - 1u, &sd->s, &sd->l)) {
        return false;
    }
    for (size_t j = 0; j < k; ++j) {
        lloc_bits_set(w->bits, j);
    }
    sd->thr = thr;
    sd->first = 0u;
    sd->last = k - 1u;
    return true;
}

static bool t_sums_equal(const prv_fx_sums_t *a, const prv_fx_sums_t *b)
{
    bool eq = a->n == b->n && a->s1[0] == b->s1[0] && a->s1[1] == b->s1[1];
    for (unsigned i = 0; i < 3u; ++i) {
        eq = eq && a->s2[i].lo == b->s2[i].lo && a->s2[i].hi == b->s2[i].hi;
    }
    return eq;
}

/* g_w[0]'s points grown both ways from a seed of k: equal. The number of inliers grown. */
static size_t t_compare(const lloc_lines_fx_cfg_t *cfg, size_t k, size_t n, lloc_q18_14_t thr)
{
    g_w[1] = g_w[0];
    prv_seed_t a;
    prv_seed_t b;
    if (!t_seed(cfg->fit, &g_w[0], k, thr, &a) || !t_seed(cfg->fit, &g_w[1], k, thr, &b)) {
        return 0u;
    }
    prv_lsq_grow(cfg, &g_w[0], k, n, &a);
    t_grow_every(cfg, &g_w[1], k, n, &b);
    if (a.last != b.last || a.l.nx != b.l.nx || a.l.ny != b.l.ny || a.l.c != b.l.c || !t_sums_equal(&a.s, &b.s) ||
        memcmp(g_w[0].bits, g_w[1].bits, sizeof g_w[0].bits) != 0) {
        print_error("k %zu n %zu thr %d: last %zu / %zu, line (%d %d %lld) / (%d %d %lld), n %u / %u\n", k, n, (int)thr, a.last,
                    b.last, (int)a.l.nx, (int)a.l.ny, (long long)a.l.c, (int)b.l.nx, (int)b.l.ny, (long long)b.l.c,
                    (unsigned)a.s.n, (unsigned)b.s.n);
        fail();
    }
    return a.s.n - k;
}

static void t_cfg(lloc_lines_fx_cfg_t *cfg, uint32_t max_skip, double max_gap_mm)
{
    lloc_lines_fx_cfg_default(cfg);
    cfg->max_skip = max_skip;
    cfg->max_gap_mm_q14 = T_Q14(max_gap_mm);
}

/* n points of a wall from (x0, y0) along direction a, spacing dl, noise sigma (a negative sigma: a
 * zigzag of |sigma|); an outlier with probability p_out, a corner (the direction turned by turn)
 * after point corner */
static void t_wall(lloc_rng_t *rng, size_t n, double x0, double y0, double a, double dl, double sigma, double p_out, size_t corner,
                   double turn)
{
    double x = x0;
    double y = y0;
    for (size_t j = 0; j < n; ++j) {
        if (j == corner) {
            a += turn;
        }
        x += dl * cos(a);
        y += dl * sin(a);
        double off = sigma * lloc_rng_normal(rng);
        if (sigma < 0.0) {
            /* a zigzag: alternately -sigma and +sigma times 0.8 .. 1.05 off the line (the largest
             * sum s^2 and cross terms a wall of inliers can have) */
            off = ((j & 1u) ? sigma : -sigma) * lloc_rng_range(rng, 0.8, 1.05);
        }
        if (lloc_rng_uniform(rng) < p_out) {
            off += lloc_rng_range(rng, -10.0, 10.0) * (sigma + 5.0);
        }
        g_w[0].pt[j].x_mm_q14 = T_Q14(x - off * sin(a));
        g_w[0].pt[j].y_mm_q14 = T_Q14(y + off * cos(a));
    }
}

static void test_lazy_random_walls(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x1a2e0001u);
    static const double thr_mm[] = {1.0, 5.0, 20.0, 50.0, 100.0, 400.0, 5000.0};
    size_t grown = 0;
    for (unsigned it = 0; it < 3000u; ++it) {
        lloc_lines_fx_cfg_t cfg;
        t_cfg(&cfg, (uint32_t)(lloc_rng_u64(&rng) % 4u), lloc_rng_range(&rng, 30.0, 3000.0));
        const double thr = thr_mm[lloc_rng_u64(&rng) % (sizeof thr_mm / sizeof thr_mm[0])];
        const size_t n = 20u + (size_t)(lloc_rng_u64(&rng) % 300u);
        const double r = lloc_rng_range(&rng, 400.0, 120000.0);
        const double b = lloc_rng_range(&rng, -3.14159, 3.14159);
        /* one wall in four a zigzag at the threshold (a negative sigma: t_wall) */
        const double sigma = (it % 4u) == 3u ? -thr : thr * lloc_rng_range(&rng, 0.0, 0.6);
        t_wall(&rng, n, r * cos(b), r * sin(b), lloc_rng_range(&rng, -3.14159, 3.14159), lloc_rng_range(&rng, 2.0, 80.0),
               sigma, lloc_rng_range(&rng, 0.0, 0.1), (size_t)(lloc_rng_u64(&rng) % n), lloc_rng_range(&rng, -2.0, 2.0));
        grown += t_compare(&cfg, 10u, n, T_Q14(thr));
    }
    assert_true(grown > 100000u);  /* the walls grew: the comparisons are not of empty growths */
}

/* The next point at distance thr + delta (Q14 units) from the line of refitting every inlier,
 * beyond the last one along it: every decision at the threshold */
static void test_lazy_at_threshold(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x1a2e0002u);
    lloc_lines_fx_cfg_t cfg;
    t_cfg(&cfg, 3u, 100000.0);
    size_t grown = 0;
    for (unsigned it = 0; it < 300u; ++it) {
        const double thr = lloc_rng_range(&rng, 5.0, 200.0);
        const lloc_q18_14_t thr14 = T_Q14(thr);
        const size_t k = 10u;
        const size_t n = 120u;
        t_wall(&rng, k, lloc_rng_range(&rng, -20000.0, 20000.0), lloc_rng_range(&rng, -20000.0, 20000.0),
               lloc_rng_range(&rng, -3.14159, 3.14159), 30.0, thr * 0.2, 0.0, k, 0.0);
        prv_seed_t sd;
        if (!t_seed(cfg.fit, &g_w[0], k, thr14, &sd)) {
            continue;
        }
        lloc_lines_fx_work_t *w = &g_w[1];
        *w = g_w[0];
        double along = 30.0;
        for (size_t j = k; j < n; ++j) {
            /* the line of every refit so far: n . p = c, t = (-ny, nx) */
            const double nx = sd.l.nx / 1073741824.0;
            const double ny = sd.l.ny / 1073741824.0;
            const double c = (double)sd.l.c / 17592186044416.0;  /* Q44 mm */
            const double lx = w->pt[sd.last].x_mm_q14 / 16384.0;
            const double ly = w->pt[sd.last].y_mm_q14 / 16384.0;
            const double t0 = -ny * lx + nx * ly + along;
            const int32_t delta = (int32_t)(lloc_rng_u64(&rng) % 9u) - 4;
            const double side = (lloc_rng_u64(&rng) & 1u) ? 1.0 : -1.0;
            const double d = side * (thr + delta / 16384.0);
            /* p = c n + d n + t0 t */
            lloc_fx_point_t p = {T_Q14((c + d) * nx - t0 * ny), T_Q14((c + d) * ny + t0 * nx)};
            g_w[0].pt[j] = p;
            w->pt[j] = p;
            /* advance the every-refit line by this one point (its decision and refit) */
            t_grow_every(&cfg, w, j, j + 1u, &sd);
        }
        grown += t_compare(&cfg, k, n, thr14);
    }
    assert_true(grown > 3000u);
}

static void test_lazy_long_walls_and_slope(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x1a2e0003u);
    size_t grown = 0;
    for (unsigned it = 0; it < 40u; ++it) {
        lloc_lines_fx_cfg_t cfg;
        t_cfg(&cfg, 2u, 500.0);
        const size_t n = LLOC_CFG_MAX_BEAMS;  /* beyond PRV_LAZY_MAX_M inliers */
        t_wall(&rng, n, lloc_rng_range(&rng, -5000.0, 5000.0), lloc_rng_range(&rng, -5000.0, 5000.0),
               lloc_rng_range(&rng, -3.14159, 3.14159), 10.0, 3.0, 0.01, n, 0.0);
        grown += t_compare(&cfg, 10u, n, T_Q14(50.0));
        cfg.fit = LLOC_LINES_FIT_SLOPE;
        grown += t_compare(&cfg, 10u, n, T_Q14(50.0));
    }
    assert_true(grown > 40u * 2u * (size_t)PRV_LAZY_MAX_M);
}

/* A plain wall: the decisions are proven and the reference stays (m counts every inlier); a
 * point at the threshold is not proven */
static void test_lazy_proves_and_refuses(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x1a2e0004u);
    t_wall(&rng, 60u, 3000.0, -1000.0, 1.0, 30.0, 2.0, 0.0, 60u, 0.0);
    prv_seed_t sd;
    assert_true(t_seed(LLOC_LINES_FIT_TLS, &g_w[0], 10u, T_Q14(50.0), &sd));
    prv_fx_lazy_t lz;
    prv_lazy_start(LLOC_LINES_FIT_TLS, &lz, &sd.s, &sd.l, sd.last);
    assert_false(lz.every);
    unsigned refits = 0;
    for (size_t j = 10u; j < 40u; ++j) {
        assert_true(prv_lazy_in(&lz, &g_w[0], &sd.s, &sd.l, sd.last, sd.thr, g_w[0].pt[j]));
        prv_sums_add(&sd.s, g_w[0].pt[j]);
        prv_lazy_add(LLOC_LINES_FIT_TLS, &lz, &sd.s, &sd.l, g_w[0].pt[j]);
        lloc_bits_set(g_w[0].bits, j);
        sd.last = j;
        refits += lz.a.m == 1u ? 1u : 0u;  /* the reference moved to the sums before this point */
    }
    assert_true(refits <= 3u);  /* 30 inliers: at most 3 refits (the first point's, 2 more) */
    assert_true(lz.a.m >= 5u);
    /* a point 50 mm + 1 unit off the wall's line (the refit of every inlier): not proven */
    prv_fx_line_t now;
    assert_true(prv_sums_line(LLOC_LINES_FIT_TLS, &sd.s, &now));
    const lloc_fx_point_t q = {(int32_t)(g_w[0].pt[39].x_mm_q14 + (int64_t)now.nx * (T_Q14(50.0) + 1) / 1073741824),
                               (int32_t)(g_w[0].pt[39].y_mm_q14 + (int64_t)now.ny * (T_Q14(50.0) + 1) / 1073741824)};
    assert_int_equal(prv_lazy_decide(&lz, &sd.l, q, sd.thr), 0);
    /* the test refitted: the reference is the line of the current sums */
    (void)prv_lazy_in(&lz, &g_w[0], &sd.s, &sd.l, sd.last, sd.thr, q);
    assert_int_equal(lz.a.m, 0u);
    assert_true(sd.l.nx == now.nx && sd.l.ny == now.ny && sd.l.c == now.c);
}

/* (-2U, 0), (2U, 0), then (0, 2U), (0, -2U): the four make an isotropic cloud (no line). Refitting
 * every inlier keeps the line of the first three; the put-off refit finds none and replays. */
static void test_lazy_replay(void **state)
{
    (void)state;
    const int32_t u = T_Q14(1000.0);
    const lloc_fx_point_t pts[] = {{-2 * u, 0}, {2 * u, 0}, {0, 2 * u}, {0, -2 * u}, {4 * u, u / 8}, {5 * u, u / 4}};
    const size_t n = sizeof pts / sizeof pts[0];
    for (size_t j = 0; j < n; ++j) {
        g_w[0].pt[j] = pts[j];
    }
    lloc_lines_fx_cfg_t cfg;
    t_cfg(&cfg, 2u, 100000.0);
    const lloc_q18_14_t thr = T_Q14(5000.0);
    assert_int_equal(t_compare(&cfg, 2u, n, thr), n - 2u);
    /* the mechanism: after the four, the refit fails and the growth refits every inlier */
    prv_seed_t sd;
    assert_true(t_seed(cfg.fit, &g_w[0], 2u, thr, &sd));
    prv_fx_lazy_t lz;
    prv_lazy_start(cfg.fit, &lz, &sd.s, &sd.l, sd.last);
    for (size_t j = 2u; j < 4u; ++j) {
        assert_true(prv_lazy_in(&lz, &g_w[0], &sd.s, &sd.l, sd.last, sd.thr, pts[j]));
        prv_sums_add(&sd.s, pts[j]);
        prv_lazy_add(cfg.fit, &lz, &sd.s, &sd.l, pts[j]);
        lloc_bits_set(g_w[0].bits, j);
        sd.last = j;
    }
    prv_fx_line_t none;
    assert_false(prv_sums_line(cfg.fit, &sd.s, &none));  /* isotropic */
    (void)prv_lazy_in(&lz, &g_w[0], &sd.s, &sd.l, sd.last, sd.thr, pts[4]);
    assert_true(lz.every);
    /* the line of the first three: horizontal (n = (0, +-1)) through y = 2U/3 */
    assert_int_equal(sd.l.nx, 0);
    assert_true(sd.l.ny == (1 << 30) || sd.l.ny == -(1 << 30));
}

/* prv_rnd36 (the frame coordinates' rounding to Q8, and the beams' rotation's) against
 * floor(v / 2^36 + 1/2) on __int128, over its domain (quotients in (-2^27, 2^27)): the ends, the
 * ties and their neighbours, random */
static void t_q8(int64_t v)
{
    __extension__ typedef __int128 t_i128_t;
    const t_i128_t num = (t_i128_t)v + ((t_i128_t)1 << 35);
    const t_i128_t den = (t_i128_t)1 << 36;
    t_i128_t want = num / den;
    if (num % den != 0 && num < 0) {
        want -= 1;  /* floor, not C's truncation */
    }
    const int32_t got = prv_rnd36(v);
    if ((t_i128_t)got != want) {
        print_error("prv_rnd36(%lld) = %d, want %lld\n", (long long)v, (int)got, (long long)want);
        fail();
    }
}

static void test_rnd36(void **state)
{
    (void)state;
    const int64_t unit = (int64_t)1 << 36;
    const int64_t half = (int64_t)1 << 35;
    const int64_t qmax = ((int64_t)1 << 27) - 1;
    static const int64_t q_ends[] = {0, 1, -1, 2, -2, (1 << 26), -(1 << 26), ((int64_t)1 << 27) - 2, -((int64_t)1 << 27) + 1};
    for (size_t i = 0; i < sizeof q_ends / sizeof q_ends[0]; ++i) {
        for (int64_t d = -2; d <= 2; ++d) {
            /* a tie (q - 1/2) and its neighbours, and the integer itself */
            t_q8(q_ends[i] * unit - half + d);
            t_q8(q_ends[i] * unit + d);
        }
    }
    t_q8(qmax * unit + half - 1);          /* the largest v of the domain */
    t_q8(-(qmax + 1) * unit + half);       /* the smallest: the quotient -2^27 + 1 */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x1a2e0005u);
    for (unsigned k = 0; k < 200000u; ++k) {
        const int64_t v = (int64_t)(lloc_rng_u64(&rng) >> 1) % ((qmax - 1) * unit);
        t_q8((lloc_rng_u64(&rng) & 1u) ? -v : v);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lazy_random_walls),
        cmocka_unit_test(test_lazy_at_threshold),
        cmocka_unit_test(test_lazy_long_walls_and_slope),
        cmocka_unit_test(test_lazy_proves_and_refuses),
        cmocka_unit_test(test_lazy_replay),
        cmocka_unit_test(test_rnd36),
    };
    return cmocka_run_group_tests_name("lines_fx_lazy", tests, NULL, NULL);
}
