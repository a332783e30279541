/* lines_fx.c's covariance sums (prv_cov_scale, prv_cov_run) against the same sums in long double
 * over the same points and line, in one program that includes lines_fx.c to reach its file-local
 * helpers (as test_lines_fx_div.c): the per-segment scales of the 32 x 32 -> 64-bit products must
 * hold every sum below 2^63 and keep it close on the extreme segments of issue
 * 16 (to 1e-6 of its magnitude: an 8 m wall at grazing incidence, a 1 mm wall, a 30 m corridor, 65 m ranges, the most points
 * a set can have, points at the corners of the point domain), for the default configuration and
 * the largest sigmas lloc_lines_fx_cfg_validate admits; and the held, counted cosine (branch fx5c).
 */
#include "test_util.h"

#include <math.h>

#include "../../firmware/core/src/lines_fx.c"

#define T_TOL 1.0e-6
#define T_MAXN ((size_t)LLOC_CFG_MAX_BEAMS)

static lloc_fx_point_t t_pt[LLOC_CFG_MAX_BEAMS];
static uint16_t t_rng[LLOC_CFG_MAX_BEAMS];
static uint16_t t_beam[LLOC_CFG_MAX_BEAMS];

/* point k at (x, y) mm, its range round(|p|) mm (1 at least) */
static void t_put(size_t k, double x, double y)
{
    t_pt[k].x_mm_q14 = (int32_t)llround(x * 16384.0);
    t_pt[k].y_mm_q14 = (int32_t)llround(y * 16384.0);
    const double r = floor(hypot(x, y) + 0.5);
    t_rng[k] = (uint16_t)(r < 1.0 ? 1.0 : (r > 65535.0 ? 65535.0 : r));
    t_beam[k] = (uint16_t)k;
}

/* n points of the segment (x0, y0)-(x1, y1), evenly spaced, with a +-noise mm zigzag across it */
static void t_wall(size_t n, double x0, double y0, double x1, double y1, double noise)
{
    const double len = hypot(x1 - x0, y1 - y0);
    for (size_t k = 0; k < n; ++k) {
        const double a = (double)k / (double)(n - 1u);
        const double z = (k & 1u) != 0u ? noise : -noise;
        t_put(k, x0 + a * (x1 - x0) - z * (y1 - y0) / len, y0 + a * (y1 - y0) + z * (x1 - x0) / len);
    }
}

/* the sums of prv_cov_run and their long double reference, compared */
static void t_check(const lloc_lines_fx_cfg_t *cfg, size_t n, bool ranges, double tol, const char *what)
{
    const prv_fx_set_t set = {t_pt, ranges ? t_rng : NULL, ranges ? t_beam : NULL, NULL, 0u, n - 1u};
    prv_fx_fit_t f;
    assert_true(prv_fit_line(cfg->fit, &set, NULL, &f));
    prv_fx_cov_scale_t sc;
    prv_cov_scale(cfg, &set, &f, &sc);
    prv_fx_cov_sums_t cs;
    memset(&cs, 0, sizeof cs);
    bool ovf = false;
    prv_cov_run(cfg, &f, &set, 0u, n - 1u, &sc, &cs, &ovf);
    assert_false(ovf);
    long double ref[PRV_CS_N] = {0};
    long double mag[PRV_CS_N] = {0};
    const long double nx = (long double)f.l.nx / 1073741824.0L;
    const long double ny = (long double)f.l.ny / 1073741824.0L;
    const long double e0 = (long double)f.e0_44 / 17592186044416.0L;
    for (size_t k = 0; k < n; ++k) {
        const long double x = (long double)t_pt[k].x_mm_q14 / 16384.0L;
        const long double y = (long double)t_pt[k].y_mm_q14 / 16384.0L;
        const long double r = ranges ? (long double)t_rng[k] : (long double)prv_range14(NULL, NULL, k, t_pt[k]) / 16384.0L;
        const long double c = (nx * x + ny * y) / r;
        const long double pt = -ny * x + nx * y;
        const long double u = pt - e0;
        const long double sr = (long double)cfg->sigma_r0_mm_q14 / 16384.0L + (long double)cfg->sigma_r1_q30 / 1073741824.0L * r;
        const long double sp = (long double)cfg->sigma_phi_rad_q30 / 1073741824.0L * pt;
        const long double s2 = sr * sr * c * c + sp * sp;
        const long double t[PRV_CS_N] = {u * u * s2, u * s2, s2, u * c, u * u * c, c};
        for (unsigned i = 0; i < PRV_CS_N; ++i) {
            ref[i] += t[i];
            mag[i] += fabsl(t[i]);
        }
    }
    for (unsigned i = 0; i < PRV_CS_N; ++i) {
        const long double got = ldexpl((long double)cs.v[i], -sc.frac[i]);
        const long double err = mag[i] > 0.0L ? fabsl(got - ref[i]) / mag[i] : fabsl(got);
        if (!(err <= tol)) {
            print_error("%s: sum %u = %Lg, want %Lg (error %Lg of its magnitude; shu %u, shs %u)\n", what, i, got, ref[i], err,
                        sc.shu, sc.shs);
        }
        assert_true(err <= tol);
    }
}

/* the defaults, and the largest sigmas of lloc_lines_fx_cfg_validate (the largest s^2) */
static void t_both_cfgs(size_t n, bool ranges, double tol, const char *what)
{
    lloc_lines_fx_cfg_t cfg;
    lloc_lines_fx_cfg_default(&cfg);
    t_check(&cfg, n, ranges, tol, what);
    cfg.sigma_r0_mm_q14 = PRV_MM(1000);
    cfg.sigma_r1_q30 = PRV_Q30_TENTH;
    cfg.sigma_phi_rad_q30 = PRV_Q30_TENTH;
    t_check(&cfg, n, ranges, tol, what);
}

static void test_cov_sums_extreme_segments(void **state)
{
    (void)state;
    t_wall(181, 8000.0, 500.0, 0.0, 500.0, 0.0);  /* 8 m wall 0.5 m away: grazing at its far end */
    t_both_cfgs(181, true, T_TOL, "8 m wall, grazing");
    t_wall(11, 5000.0, -0.5, 5000.0, 0.5, 0.0);  /* a 1 mm wall at 5 m */
    t_both_cfgs(11, true, T_TOL, "1 mm wall");
    t_wall(5, 400.0, 0.0, 400.0, 0.001, 0.0);  /* 1 um, 5 points, at the minimum range */
    t_both_cfgs(5, true, T_TOL, "1 um wall");
    t_wall(361, 30000.0, 1200.0, 100.0, 1200.0, 3.0);  /* a 30 m corridor's wall, noisy */
    t_both_cfgs(361, true, T_TOL, "30 m corridor");
    t_wall(T_MAXN, 60000.0, -25000.0, 60000.0, 25000.0, 30.0);  /* ranges to 65 m, every point a set can hold */
    t_both_cfgs(T_MAXN, true, T_TOL, "65 m, most points");
    t_wall(T_MAXN, -65535.0, 65535.0, 65535.0, 65535.0, 0.0);  /* lloc_lines_fx_fit's domain: |p| to 92.7 m */
    t_both_cfgs(T_MAXN, false, T_TOL, "the point domain's edge, r = |p|");
    t_wall(T_MAXN, -65535.0, -65535.0, 65535.0, 65535.0, 100.0);  /* through the origin, corner to corner */
    /* a line through the sensor (no scan's: rho >= the minimum range) puts s^2 at the origin, where
     * u^2, to 2^-26 of the largest, is coarse: 1.1e-4 of the magnitude measured; the bound here
     * is the scaling's (a wrap or a lost bit would be far off) */
    t_both_cfgs(T_MAXN, false, 1.0e-3, "the point domain's diagonal");
}

/* a cosine of 2 or more (a point the de-skew moved by more than its range) is held below 2 and
 * flagged, so that prv_fit_out counts an overflow; below 2 it is round(n . p / r) */
static void test_cos_held_and_counted(void **state)
{
    (void)state;
    bool ovf = false;
    const int64_t one44 = (int64_t)1 << 44;  /* 1 mm in Q44 */
    assert_int_equal(prv_cos_mm(1000 * one44, 1000u, &ovf), 1 << 26);
    assert_int_equal(prv_cos_mm(-999 * one44, 1000u, &ovf), -(int32_t)llround(0.999 * 67108864.0));
    assert_int_equal(prv_cos_mm(65535 * one44, 65535u, &ovf), 1 << 26);
    assert_int_equal(prv_cos_mm(2 * one44 - (one44 >> 20), 1u, &ovf), (1 << 27) - 64);
    assert_false(ovf);
    assert_int_equal(prv_cos_mm(2 * one44, 1u, &ovf), (1 << 27) - 1);
    assert_true(ovf);
    ovf = false;
    assert_int_equal(prv_cos_mm(-(INT64_MAX / 2), 1u, &ovf), -((1 << 27) - 1));
    assert_true(ovf);
    ovf = false;
    assert_int_equal(prv_cos_q14(3 * one44, 3 * 16384, &ovf), 1 << 26);
    assert_false(ovf);
    assert_int_equal(prv_cos_q14(-3 * one44, 16384, &ovf), -((1 << 27) - 1));
    assert_true(ovf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cov_sums_extreme_segments),
        cmocka_unit_test(test_cos_held_and_counted),
    };
    return cmocka_run_group_tests_name("lines_fx_cov", tests, NULL, NULL);
}
