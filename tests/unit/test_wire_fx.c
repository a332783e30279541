/* The app's binary32 conversions around the fixed core (wire_fx.h, cfg_fx.h's
 * lloc_loc_fx_cfg_from_f32), integers only, against:
 *   - out (fixed -> binary32): the exact value, checked in long double (64-bit significand: the
 *     products and differences below are exact there) or __int128, and C's own conversion;
 *   - in (binary32 -> fixed): this build's host conversions (fixed_real.c, map_fx_real.c,
 *     localizer_fx_real.c, localizer.c's checks) bit for bit, with the mode of this build
 *     (float: LLOC_CFG_FX_AS_F32; built with -DLLOC_CFG_REAL_DOUBLE: LLOC_CFG_FX_EXACT);
 *   - the chi-square quantiles: a long double bisection on erfl / logl (independent) and this
 *     build's lloc_chi2_quantile.
 * The figures printed are those of docs/fixed-point-misc.md, "The app's conversions". */
#include "test_util.h"

#include <float.h>
#include <stdio.h>
#include <string.h>

#include "lineloc/cfg_fx.h"
#include "lineloc/config.h"
#include "lineloc/ekf.h"
#include "lineloc/fixed_real.h"
#include "lineloc/localizer.h"
#include "lineloc/localizer_fx_real.h"
#include "lineloc/map_fx_real.h"
#include "lineloc/wire_fx.h"

#include "../../firmware/core/src/wire_fx_priv.h" /* lloc_wire_fx_priv_to_u64 on its own */

#if defined(LLOC_CFG_REAL_DOUBLE)
#define MODE_OF_BUILD LLOC_CFG_FX_EXACT
#define BUILD_NAME "double"
#else
#define MODE_OF_BUILD LLOC_CFG_FX_AS_F32
#define BUILD_NAME "float"
#endif

static uint32_t fbits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}
static float bfloat(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

/* a segment's fields as binary32 patterns (what lloc_fx_segment_to_real_f32 holds) */
typedef struct {
    uint32_t p1_x_m, p1_y_m, p2_x_m, p2_y_m, angle_rad, dist_m, cov_aa, cov_ab, cov_bb, threshold_m;
} lloc_fx_segment_f32_t;
static uint64_t rnd64(lloc_rng_t *r)
{
    const uint64_t a = (uint64_t)(lloc_rng_uniform(r) * 4294967296.0);
    const uint64_t b = (uint64_t)(lloc_rng_uniform(r) * 4294967296.0);
    return (a << 32) ^ b;
}
static uint32_t rnd32(lloc_rng_t *r) { return (uint32_t)rnd64(r); }

/* an int64 with a random magnitude of 0..63 bits and a random sign */
static int64_t rnd_i64(lloc_rng_t *r)
{
    const unsigned bits = (unsigned)(lloc_rng_uniform(r) * 64.0);
    uint64_t m = rnd64(r);
    m = bits >= 64u ? m : (m & (((uint64_t)1u << bits) - 1u));
    m &= 0x7FFFFFFFFFFFFFFFu;
    return (rnd64(r) & 1u) != 0u ? -(int64_t)m : (int64_t)m;
}

/* a binary32 pattern: every kind (random bits, plausible magnitudes of both signs, specials) */
static uint32_t rnd_f32(lloc_rng_t *r, double lo_exp10, double hi_exp10)
{
    const double u = lloc_rng_uniform(r);
    if (u < 0.25) {
        return rnd32(r);
    }
    if (u < 0.3) {
        static const uint32_t k_sp[] = {0x00000000u, 0x80000000u, 0x7F800000u, 0xFF800000u, 0x7FC00000u, 0xFFC00001u,
                                        0x7F800001u, 0x00000001u, 0x80000001u, 0x007FFFFFu, 0x00800000u, 0x7F7FFFFFu,
                                        0xFF7FFFFFu, 0x3F000000u, 0xBF000000u, 0x3F800000u};
        return k_sp[rnd32(r) % (sizeof k_sp / sizeof k_sp[0])];
    }
    float f = (float)pow(10.0, lloc_rng_range(r, lo_exp10, hi_exp10));
    if (lloc_rng_uniform(r) < 0.3) {
        f = -f;
    }
    return fbits(f);
}

/* ---- out: fixed -> binary32 ------------------------------------------------------------------- */

/* |x - f| is minimal over f and its two neighbours (ties: f even), x = num / den exactly, checked
 * with long double products f * den (exact: den has few significant bits); +0 for zero results */
static int is_nearest(uint32_t got, long double num, long double den)
{
    const float f = bfloat(got);
    if (got == 0x80000000u) {
        return 0;  /* -0 is never produced */
    }
    if (isinf(f)) {
        return fabsl(num / den) >= (long double)FLT_MAX;
    }
    const float lo = nextafterf(f, -INFINITY);
    const float hi = nextafterf(f, INFINITY);
    const long double d0 = fabsl(num - (long double)f * den);
    const long double dl = fabsl(num - (long double)lo * den);
    const long double dh = fabsl(num - (long double)hi * den);
    if (d0 > dl || d0 > dh) {
        return 0;
    }
    if ((d0 == dl || d0 == dh) && (got & 1u) != 0u && f != 0.0f) {
        return 0;  /* a tie must go to the even significand */
    }
    return 1;
}

static void test_f32_from_q(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 11u);
    unsigned n = 0u;
    unsigned n_ties = 0u;
    unsigned n_double_eq = 0u;
    unsigned n_double = 0u;
    static const int64_t k_edge[] = {0, 1, -1, 2, 3, 0xFFFFFF, 0x1000000, 0x1000001, 0x1000003, 0x2000002, INT64_MAX,
                                     INT64_MIN, INT64_MIN + 1, (int64_t)1 << 62, -((int64_t)1 << 62), 0x7FFFFFFF,
                                     (int64_t)INT32_MIN};
    for (int frac = -100; frac <= 200; ++frac) {
        for (size_t i = 0; i < sizeof k_edge / sizeof k_edge[0]; ++i) {
            const int64_t v = k_edge[i];
            const uint32_t got = lloc_fx_f32_bits_from_q(v, frac);
            const float want = (float)ldexpl((long double)v, -frac);
            const uint32_t wb = want == 0.0f ? 0u : fbits(want);
            if (got != wb) {
                printf("v %lld frac %d: got 0x%08x want 0x%08x\n", (long long)v, frac, (unsigned)got, (unsigned)wb);
                fail();
            }
            n++;
        }
    }
    for (unsigned i = 0; i < 2000000u; ++i) {
        int64_t v = rnd_i64(&r);
        const int frac = (int)(lloc_rng_uniform(&r) * 260.0) - 60;
        if ((i & 7u) == 0u) {
            /* an exact tie: 24 significant bits, then a 1, then zeros */
            const uint64_t m = (rnd64(&r) & 0xFFFFFFu) | 0x800000u;
            const unsigned sh = (unsigned)(lloc_rng_uniform(&r) * 38.0);
            v = (int64_t)(((m << 1) | 1u) << sh);
            v = (rnd64(&r) & 1u) != 0u ? -v : v;
            n_ties++;
        }
        const uint32_t got = lloc_fx_f32_bits_from_q(v, frac);
        /* (long double)v is exact and the scaling too: one rounding, C's */
        const float want = (float)ldexpl((long double)v, -frac);
        const uint32_t wb = want == 0.0f ? 0u : fbits(want);
        if (got != wb) {
            printf("v %lld frac %d: got 0x%08x want 0x%08x\n", (long long)v, frac, (unsigned)got, (unsigned)wb);
            fail();
        }
        if (v > -((int64_t)1 << 53) && v < ((int64_t)1 << 53) && frac > -100 && frac < 100) {
            const float wd = (float)((double)v * ldexp(1.0, -frac));
            n_double++;
            n_double_eq += (wd == 0.0f ? 0u : fbits(wd)) == got ? 1u : 0u;
        }
        n++;
    }
    printf("f32_bits_from_q: %u values (%u exact ties) equal to the long double conversion; "
           "(float)((double)v 2^-frac) equal in %u of %u\n", n, n_ties, n_double_eq, n_double);
    assert_int_equal(n_double_eq, n_double);
}

static void test_m_cov_from_fixed(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 12u);
    unsigned n_m = 0u;
    unsigned n_c = 0u;
    unsigned n_ties = 0u;
    for (unsigned i = 0; i < 1000000u; ++i) {
        int64_t v = (i & 1u) != 0u ? (int64_t)(int32_t)rnd32(&r) : rnd_i64(&r);
        if ((i % 5u) == 0u) {
            /* a tie: a float's midpoint times 16384000 */
            /* ulp >= 2^-16 (|f| >= 128 m) makes mid 16384000 an integer; |f| < 2^39 keeps it in int64 */
            const float f = bfloat(0x43000000u + rnd32(&r) % 0x0C000000u);
            const long double mid = ((long double)f + (long double)nextafterf(f, INFINITY)) / 2.0L * 16384000.0L;
            if (mid < 9.2e18L && mid == floorl(mid)) {
                v = (int64_t)mid;
                n_ties++;
            }
        }
        const uint32_t got = lloc_fx_f32_bits_m_from_mm_q14(v);
        if (!is_nearest(got, (long double)v, 16384000.0L)) {
            printf("mm_q14 %lld: got 0x%08x (%.9g)\n", (long long)v, (unsigned)got, (double)bfloat(got));
            fail();
        }
        n_m++;
        const uint32_t gc = lloc_fx_f32_bits_from_q40_24_milli(v);
        if (!is_nearest(gc, (long double)v, 16777216000000.0L)) {
            printf("q40_24 %lld: got 0x%08x\n", (long long)v, (unsigned)gc);
            fail();
        }
        n_c++;
    }
    assert_int_equal(lloc_fx_f32_bits_m_from_mm_q14(0), 0u);
    assert_int_equal(lloc_fx_f32_bits_m_from_mm_q14(-1), fbits(-1.0f / 16384000.0f));
    assert_int_equal(lloc_fx_f32_bits_from_q40_24_milli(0), 0u);
    printf("m_from_mm_q14: %u values (%u ties), q40_24_milli: %u values: each the nearest binary32\n", n_m, n_ties,
           n_c);
}

static void test_rad_from_bam32(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 13u);
    const long double pi = 3.14159265358979323846264338327950288L;
    unsigned n = 0u;
    unsigned n_undecided = 0u;
    for (uint64_t i = 0; i < 3000000u; ++i) {
        int32_t a;
        if (i < 1024u) {
            const int32_t k_e[] = {0, 1, -1, INT32_MAX, INT32_MIN, INT32_MIN + 1, 1 << 30, -(1 << 30), 1 << 29};
            a = i < 9u ? k_e[i] : (int32_t)(((uint32_t)1u << (i % 31u)) + (uint32_t)(i / 31u) - 16u);
        } else {
            a = (int32_t)rnd32(&r);
            if ((i & 3u) == 0u) {
                a >>= (unsigned)(lloc_rng_uniform(&r) * 31.0);
            }
        }
        const uint32_t got = lloc_fx_f32_bits_rad_from_bam32(a);
        if (a == INT32_MIN) {
            assert_int_equal(got, fbits(3.14159265358979f));
            continue;
        }
        const long double x = (long double)a * pi / 2147483648.0L;
        /* undecidable in long double: x within 2^-36 of a unit from a midpoint */
        const float f = (float)x;
        const float nb = (x > (long double)f) ? nextafterf(f, INFINITY) : nextafterf(f, -INFINITY);
        const long double mid = ((long double)f + (long double)nb) / 2.0L;
        const long double ulp = fabsl((long double)nb - (long double)f);
        if (fabsl(x - mid) < ulp * 0x1p-36L) {
            n_undecided++;
            continue;
        }
        if (got != (f == 0.0f ? 0u : fbits(f))) {
            printf("bam %d: got 0x%08x want 0x%08x\n", a, (unsigned)got, (unsigned)fbits(f));
            fail();
        }
        n++;
    }
    printf("rad_from_bam32: %u angles equal to the long double a pi / 2^31 rounded once (%u too near a tie to "
           "decide there)\n", n, n_undecided);
    assert_int_equal(n_undecided, 0u);
}

static void test_struct_helpers(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 14u);
    unsigned n_ulp[3] = {0u, 0u, 0u};
    unsigned n_vals = 0u;
    for (unsigned i = 0; i < 20000u; ++i) {
        lloc_fx_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_mm_q14 = (int32_t)rnd32(&r);
        s.p1.y_mm_q14 = (int32_t)rnd32(&r);
        s.p2.x_mm_q14 = (int32_t)rnd32(&r);
        s.p2.y_mm_q14 = (int32_t)rnd32(&r) >> 4;
        s.psi_bam32 = (int32_t)rnd32(&r);
        s.rho_mm_q14 = (int32_t)(rnd32(&r) >> 1);
        s.cov_psi2_q50 = rnd_i64(&r);
        s.cov_psi_rho_q40 = rnd_i64(&r);
        s.cov_rho2_q28 = rnd_i64(&r);
        s.threshold_mm_q14 = (int32_t)(rnd32(&r) >> 8);
        s.n_points = (uint16_t)rnd32(&r);
        s.first_beam = (uint16_t)rnd32(&r);
        s.last_beam = (uint16_t)rnd32(&r);
        lloc_segment_t os;
        memset(&os, 0, sizeof os);
        os.dbias[0] = LLOC_R(7.0);
        lloc_fx_segment_to_real_f32(&s, &os);
        const lloc_fx_segment_f32_t o = {fbits((float)os.p1.x_m),        fbits((float)os.p1.y_m),
                                         fbits((float)os.p2.x_m),        fbits((float)os.p2.y_m),
                                         fbits((float)os.line.angle_rad), fbits((float)os.line.dist_m),
                                         fbits((float)os.line.cov.aa),    fbits((float)os.line.cov.ab),
                                         fbits((float)os.line.cov.bb),    fbits((float)os.threshold_m)};
        /* binary32 values held exactly, the integers copied, dbias left as it was */
        assert_true((lloc_real_t)bfloat(o.p2_x_m) == os.p2.x_m && (lloc_real_t)bfloat(o.cov_ab) == os.line.cov.ab);
        assert_int_equal(os.n_points, s.n_points);
        assert_int_equal(os.first_beam, s.first_beam);
        assert_int_equal(os.last_beam, s.last_beam);
        assert_true(os.dbias[0] == LLOC_R(7.0));
        assert_int_equal(o.p1_x_m, lloc_fx_f32_bits_m_from_mm_q14(s.p1.x_mm_q14));
        assert_int_equal(o.p2_y_m, lloc_fx_f32_bits_m_from_mm_q14(s.p2.y_mm_q14));
        assert_int_equal(o.angle_rad, lloc_fx_f32_bits_rad_from_bam32(s.psi_bam32));
        assert_int_equal(o.cov_aa, lloc_fx_f32_bits_from_q(s.cov_psi2_q50, 50));
        assert_true(is_nearest(o.cov_ab, (long double)s.cov_psi_rho_q40, 1000.0L * 1099511627776.0L));
        assert_true(is_nearest(o.cov_bb, (long double)s.cov_rho2_q28, 1e6L * 268435456.0L));
        /* the host conversion (lloc_real_t arithmetic: two roundings in the float build) within 1 ulp */
        lloc_segment_t h;
        lloc_fx_segment_to_real(&s, &h);
        const float hv[] = {(float)h.p1.x_m, (float)h.p1.y_m, (float)h.p2.x_m, (float)h.p2.y_m,
                            (float)h.line.angle_rad, (float)h.line.dist_m, (float)h.line.cov.aa,
                            (float)h.line.cov.ab, (float)h.line.cov.bb, (float)h.threshold_m};
        const uint32_t ov[] = {o.p1_x_m, o.p1_y_m, o.p2_x_m, o.p2_y_m, o.angle_rad,
                               o.dist_m, o.cov_aa, o.cov_ab, o.cov_bb, o.threshold_m};
        for (unsigned k = 0; k < 10u; ++k) {
            const float g = bfloat(ov[k]);
            const float w = hv[k] == 0.0f ? 0.0f : hv[k];
            n_vals++;
            /* the float build rounds (float)v, then products by 0.001f and by 0.001f * 0.001f (itself
             * rounded): a few ulp from the exact value */
            const int64_t du = (int64_t)fbits(g) - (int64_t)fbits(w);
            const unsigned d = (unsigned)(du < 0 ? -du : du);
            if (d > 3u || (g < 0.0f) != (w < 0.0f)) {
                printf("segment field %u: 0x%08x vs host %.9g\n", k, (unsigned)ov[k], (double)w);
                fail();
            }
            n_ulp[d > 2u ? 2u : d]++;
        }
        lloc_fx_pose_t p = {s.p1.x_mm_q14, s.p1.y_mm_q14, s.psi_bam32};
        lloc_q40_24_t P[3][3];
        for (unsigned k = 0; k < 9u; ++k) {
            P[k / 3u][k % 3u] = rnd_i64(&r);
        }
        lloc_pose_t pr;
        lloc_real_t Pr3[3][3];
        lloc_fx_pose_cov_to_real_f32(&p, (const lloc_q40_24_t(*)[3])P, &pr, Pr3);
        const lloc_real_t *Pr = &Pr3[0][0];
        assert_int_equal(fbits((float)pr.x_m), o.p1_x_m);
        assert_int_equal(fbits((float)pr.y_m), o.p1_y_m);
        assert_int_equal(fbits((float)pr.theta_rad), o.angle_rad);
        for (unsigned k = 0; k < 9u; ++k) {
            assert_int_equal(fbits((float)Pr[k]), lloc_fx_f32_bits_from_q40_24_milli(P[k / 3u][k % 3u]));
            assert_true((lloc_real_t)(float)Pr[k] == Pr[k]);
        }
    }
    printf("segment_to_f32 (" BUILD_NAME " build): %u fields: %u equal to the host conversion's (float)(result), "
           "%u 1 ulp and %u 2-3 ulp from it\n", n_vals, n_ulp[0], n_ulp[1], n_ulp[2]);
}

/* ---- in: binary32 -> fixed, as this build's host conversions -------------------------------- */

static void test_q_from_f32_as(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 21u);
    static const uint32_t k_mul[] = {1u, 1000u, 1000000u};
    static const unsigned k_frac[] = {0u, 14u, 16u, 24u, 28u, 30u, 32u, 40u, 50u, 60u};
    unsigned n = 0u;
    unsigned n_counted = 0u;
    for (unsigned i = 0; i < 3000000u; ++i) {
        uint32_t b = rnd_f32(&r, -12.0, 14.0);
        if ((i & 15u) == 0u) {
            /* a value whose scaled form is k + 1/2 exactly, or one step beside it */
            const double k = floor(lloc_rng_range(&r, -1e7, 1e7));
            const unsigned fr = k_frac[rnd32(&r) % 4u];
            b = fbits((float)ldexp(k + 0.5, -(int)fr));
            b += (rnd32(&r) % 3u) - 1u;
        }
        const uint32_t mul = k_mul[rnd32(&r) % 3u];
        const unsigned frac = k_frac[rnd32(&r) % (sizeof k_frac / sizeof k_frac[0])];
        lloc_fx_stats_t a;
        lloc_fx_stats_t h;
        lloc_fx_stats_reset(&a);
        lloc_fx_stats_reset(&h);
        const int64_t got = lloc_fx_q_from_f32_as(b, mul, (int)frac, MODE_OF_BUILD, &a);
        const int64_t want = lloc_fx_q_from_real((lloc_real_t)bfloat(b) * (lloc_real_t)mul, frac, &h);
        if (got != want || a.n_overflow != h.n_overflow) {
            printf("0x%08x * %u Q%u: got %lld (%u) want %lld (%u)\n", (unsigned)b, (unsigned)mul, frac,
                   (long long)got, (unsigned)a.n_overflow, (long long)want, (unsigned)h.n_overflow);
            fail();
        }
        n_counted += h.n_overflow;
        n++;
    }
    printf("q_from_f32_as (" BUILD_NAME "): %u conversions (%u counted) equal to lloc_fx_q_from_real(x * mul, frac)\n",
           n, n_counted);
}

static void test_bam32_from_f32_as(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 22u);
    unsigned n = 0u;
    for (unsigned i = 0; i < 3000000u; ++i) {
        uint32_t b = rnd_f32(&r, -9.0, 9.0);
        if ((i & 7u) == 0u) {
            /* near multiples of pi / 2^k: the fraction's and the +0.5's roundings at their edges */
            const double k = floor(lloc_rng_range(&r, -3000.0, 3000.0));
            b = fbits((float)(k * 3.14159265358979323846 / ldexp(1.0, (int)(rnd32(&r) % 24u)))) + (rnd32(&r) % 5u) - 2u;
        }
        const lloc_bam32_t got = lloc_fx_bam32_from_f32_as(b, MODE_OF_BUILD);
        const lloc_bam32_t want = lloc_fx_bam32_from_rad((lloc_real_t)bfloat(b));
        if (got != want) {
            printf("0x%08x (%.9g): got %d want %d\n", (unsigned)b, (double)bfloat(b), got, want);
            fail();
        }
        n++;
    }
    printf("bam32_from_f32_as (" BUILD_NAME "): %u angles equal to lloc_fx_bam32_from_rad\n", n);
}

static void test_pose_from_f32(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 23u);
    unsigned n_st[4] = {0u, 0u, 0u, 0u};
    for (unsigned i = 0; i < 500000u; ++i) {
        const uint32_t x = rnd_f32(&r, -6.0, 3.0);
        const uint32_t y = rnd_f32(&r, -6.0, 3.0);
        const uint32_t t = rnd_f32(&r, -6.0, 3.0);
        lloc_fx_stats_t a;
        lloc_fx_stats_t h;
        lloc_fx_stats_reset(&a);
        lloc_fx_stats_reset(&h);
        lloc_fx_pose_t pg;
        lloc_fx_pose_t pw;
        memset(&pg, 0, sizeof pg);
        memset(&pw, 0, sizeof pw);
        const lloc_status_t sg = lloc_fx_pose_from_f32(x, y, t, MODE_OF_BUILD, &pg, &a);
        const lloc_pose_t in = {(lloc_real_t)bfloat(x), (lloc_real_t)bfloat(y), (lloc_real_t)bfloat(t)};
        const lloc_status_t sw = lloc_fx_pose_from_real(&in, &pw, &h);
        assert_int_equal(sg, sw);
        assert_int_equal(a.n_overflow, h.n_overflow);
        if (sg != LLOC_ERR_NONFINITE) {
            assert_int_equal(pg.x_mm_q14, pw.x_mm_q14);
            assert_int_equal(pg.y_mm_q14, pw.y_mm_q14);
            assert_int_equal(pg.theta_bam32, pw.theta_bam32);
        }
        n_st[sg == LLOC_OK ? 0 : (sg == LLOC_ERR_NONFINITE ? 1 : 2)]++;
    }
    assert_int_equal(lloc_fx_pose_from_f32(0u, 0u, 0u, 7u, &(lloc_fx_pose_t){0, 0, 0}, NULL), LLOC_ERR_ARG);
    printf("pose_from_f32 (" BUILD_NAME "): ok %u, non-finite %u, overflow %u: status, counter and pose equal to "
           "lloc_fx_pose_from_real\n", n_st[0], n_st[1], n_st[2]);
}

/* app_cmd.c's prv_bad_arg, on indices */
static uint8_t ref_bad_arg(const lloc_real_t a[5])
{
    for (uint8_t i = 0; i < 5u; ++i) {
        if (!lloc_isfinite(a[i])) {
            return i;
        }
    }
    if (!(a[0] >= -LLOC_APP_MAX_POSE0_M && a[0] <= LLOC_APP_MAX_POSE0_M)) {
        return 0u;
    }
    if (!(a[1] >= -LLOC_APP_MAX_POSE0_M && a[1] <= LLOC_APP_MAX_POSE0_M)) {
        return 1u;
    }
    if (!(a[3] > LLOC_R(0.0) && a[3] <= LLOC_R(1000.0))) {
        return 3u;
    }
    return 4u;
}

__extension__ typedef unsigned __int128 u128_t;

/* round((1000 s)^2 2^24) halves up in __int128 (independent of wire_fx.c's 128-bit helpers) */
static int ref_var(float s, int64_t *out)
{
    int e;
    const float fr = frexpf(s, &e);  /* s = fr 2^e, fr in [0.5, 1) */
    const u128_t m = (u128_t)(uint64_t)ldexpf(fr, 24) * 1000u;
    u128_t sq = m * m;  /* (1000 s)^2 = sq 2^(2(e - 24)) */
    const int sh = 2 * (e - 24) + 24;
    if (sh >= 0) {
        if (sh > 63 || (sq >> (63 - sh)) != 0u) {
            return 0;
        }
        sq <<= sh;
    } else if (-sh >= 128) {
        sq = 0u;
    } else {
        sq = (sq + ((u128_t)1 << (-sh - 1))) >> -sh;
    }
    if (sq > (u128_t)INT64_MAX) {
        return 0;
    }
    *out = (int64_t)sq;
    return 1;
}

/* the one binary32 comparison (wire_fx.h) against C's on the floats: every kind of pattern, pairs
 * of neighbours and of equal magnitudes of both signs */
static void test_f32_bits_cmp(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 0x636d7032u);
    unsigned long n_eq = 0u;
    for (unsigned long i = 0u; i < 3000000u; ++i) {
        const uint32_t a = rnd_f32(&r, -40.0, 40.0);
        const unsigned kind = (unsigned)(rnd64(&r) % 4u);
        uint32_t b = rnd32(&r);
        if (kind == 0u) {
            b = rnd_f32(&r, -40.0, 40.0);
        } else if (kind == 1u) {
            b = a ^ 0x80000000u;  /* the same magnitude, the other sign */
        } else if (kind == 2u) {
            b = a + (uint32_t)(rnd64(&r) % 3u) - 1u;  /* a neighbour or a itself */
        } else {
            /* random bits */
        }
        const float fa = bfloat(a);
        const float fb = bfloat(b);
        const int want = (isnan(fa) || isnan(fb)) ? LLOC_FX_F32_UNORDERED : (fa < fb ? -1 : (fa > fb ? 1 : 0));
        const int got = lloc_fx_f32_bits_cmp(a, b);
        if (got != want) {
            fail_msg("cmp %08x %08x: %d, C %d", (unsigned)a, (unsigned)b, got, want);
        }
        n_eq += got == 0 ? 1u : 0u;
    }
    assert_int_equal(lloc_fx_f32_bits_cmp(0x80000000u, 0u), 0);
    assert_true(n_eq > 1000u);
}

/* lloc_wire_fx_priv_to_u64's reference: the code before fxwire3, floor((m + add) / 2^k) with add
 * 0, 2^(k-1), 2^(k-1) - 1 or 2^k - 1 as rnd says, in __int128 (m < 2^127: m + add does not wrap) */
static bool ref_to_u64(u128_t m, int32_t e, uint8_t rnd, uint64_t *out)
{
    *out = UINT64_MAX;
    if (m == 0u) {
        *out = 0u;
        return true;
    }
    unsigned bl = 0u;
    for (u128_t t = m; t != 0u; t >>= 1) {
        bl++;
    }
    if (e >= 0) {
        if ((int32_t)bl + e > 64) {
            return false;
        }
        *out = (uint64_t)(m << e);
        return true;
    }
    const unsigned k = (unsigned)(-e);
    if (k > 127u) {
        *out = 0u;
        return true;
    }
    const u128_t one = (u128_t)1 << k;
    const u128_t add = rnd == LLOC_WIRE_FX_PRIV_HALF_UP ? one / 2u
                       : rnd == LLOC_WIRE_FX_PRIV_HALF_DOWN ? one / 2u - 1u
                       : rnd == LLOC_WIRE_FX_PRIV_CEIL ? one - 1u
                                                       : 0u;
    const u128_t r = (m + add) >> k;
    if ((r >> 64) != 0u) {
        return false;
    }
    *out = (uint64_t)r;
    return true;
}

/* the integer rounding of m 2^e (the rest below the unit from m's bits, fxwire3) against the
 * 128-bit sum it replaced: random m of every width below 2^127, exponents around each width (and
 * both ends), every rounding, and the ties, the ones just above and below them, near 2^64 */
static void test_to_u64_as_128(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 0x70753634u);
    unsigned long n = 0u;
    unsigned long n_false = 0u;
    for (unsigned long i = 0u; i < 2000000u; ++i) {
        const unsigned bits = 1u + (unsigned)(lloc_rng_uniform(&r) * 127.0);  /* 1..127 */
        u128_t m = ((u128_t)rnd64(&r) << 64) | rnd64(&r);
        m &= bits >= 128u ? ~(u128_t)0 : (((u128_t)1 << bits) - 1u);
        const unsigned kind = (unsigned)(rnd64(&r) % 8u);
        int32_t e = (int32_t)(rnd64(&r) % 300u) - 200;  /* -200..99 */
        if (kind < 4u) {
            e = (int32_t)(rnd64(&r) % 70u) - (int32_t)bits;  /* the unit near the top of m */
        }
        if (kind == 4u && e < 0 && -e < 128) {
            /* a tie, or one unit away from it */
            const unsigned k = (unsigned)(-e);
            m = (m >> k << k) | ((u128_t)1 << (k - 1u));
            m += (u128_t)(rnd64(&r) % 3u) - 1u;
            m &= ~((u128_t)1 << 127);
        }
        if (kind == 5u) {
            m = ((u128_t)UINT64_MAX << 3) + (rnd64(&r) % 16u);  /* 2^64 at e = -3 */
            e = -3;
        }
        const lloc_fx_i128_t mm = lloc_fx_i128_make((uint64_t)(m >> 64), (uint64_t)m);
        for (uint8_t rnd = 0u; rnd < 4u; ++rnd) {
            uint64_t got;
            uint64_t want;
            const bool ok = lloc_wire_fx_priv_to_u64(mm, e, rnd, &got);
            const bool ok_ref = ref_to_u64(m, e, rnd, &want);
            if (ok != ok_ref || got != want) {
                fail_msg("to_u64 m=%016llx%016llx e=%d rnd=%u: %d %llu, reference %d %llu",
                         (unsigned long long)(m >> 64), (unsigned long long)m, (int)e, (unsigned)rnd, (int)ok,
                         (unsigned long long)got, (int)ok_ref, (unsigned long long)want);
            }
            n_false += ok ? 0u : 1u;
            n++;
        }
    }
    assert_true(n_false > 1000u);  /* both outcomes reached */
    printf("to_u64 against the 128-bit sum: %lu cases, %lu beyond 2^64\n", n, n_false);
}

static void test_set_pose(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 24u);
    static lloc_localizer_t loc;
    unsigned n_ok = 0u;
    unsigned n_refused = 0u;
    unsigned n_reach = 0u;
    for (unsigned i = 0; i < 300000u; ++i) {
        uint32_t a[5];
        for (unsigned k = 0; k < 5u; ++k) {
            a[k] = lloc_rng_uniform(&r) < 0.7 ? fbits((float)lloc_rng_range(&r, -150.0, 150.0)) : rnd_f32(&r, -3.0, 3.2);
        }
        if ((i & 3u) == 0u) {
            a[3] = fbits((float)pow(10.0, lloc_rng_range(&r, -4.0, 3.1)));
            a[4] = fbits((float)lloc_rng_range(&r, 0.0, 3.2));
        }
        if ((i % 97u) == 0u) {
            static const uint32_t k_b[] = {0x43FA0000u, 0xC3FA0000u, 0x447A0000u, 0x40490FDBu, 0x40490FDAu, 0x40490FDCu,
                                           0x447A0001u, 0x43FA0001u, 0x4303126Fu, 0x43031270u};
            a[rnd32(&r) % 5u] = k_b[rnd32(&r) % 10u];
        }
        lloc_real_t ar[5];
        for (unsigned k = 0; k < 5u; ++k) {
            ar[k] = (lloc_real_t)bfloat(a[k]);
        }
        const lloc_pose_t pose = {ar[0], ar[1], ar[2]};
        const lloc_status_t sw = lloc_loc_set_pose(&loc, &pose, ar[3], ar[4]);
        lloc_fx_pose_t p;
        lloc_q40_24_t vxy;
        lloc_q40_24_t vth;
        uint8_t bad = 99u;
        const lloc_status_t sg = lloc_fx_set_pose_from_f32(a, MODE_OF_BUILD, &p, &vxy, &vth, &bad);
        if (sw != LLOC_OK) {
            assert_int_equal(sg, sw);
            assert_int_equal(bad, ref_bad_arg(ar));
            n_refused++;
            continue;
        }
        /* accepted by the float/double localizer: the fixed one refuses only what it cannot hold */
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        lloc_fx_pose_t pw;
        const lloc_status_t ps = lloc_fx_pose_from_real(&pose, &pw, &fx);
        int64_t wxy = 0;
        int64_t wth = 0;
        const int vx_ok = ref_var(bfloat(a[3]), &wxy);
        assert_true(ref_var(bfloat(a[4]), &wth));
        if (ps != LLOC_OK || !vx_ok) {
            assert_int_equal(sg, LLOC_ERR_RANGE);
            const lloc_fx_stats_t z = {0u, 0u};
            lloc_fx_stats_t sx = z;
            (void)lloc_fx_q_from_real(ar[0] * LLOC_R(1000.0), 14u, &sx);
            const int x_out = sx.n_overflow != 0u || fabs((double)lloc_fx_q_from_real(ar[0] * LLOC_R(1000.0), 14u, &sx)) > 2147483647.0;
            assert_int_equal(bad, x_out ? 0u : (ps != LLOC_OK ? 1u : 3u));
            n_reach++;
            continue;
        }
        assert_int_equal(sg, LLOC_OK);
        assert_int_equal(bad, LLOC_FX_SETPOSE_N);
        assert_int_equal(p.x_mm_q14, pw.x_mm_q14);
        assert_int_equal(p.y_mm_q14, pw.y_mm_q14);
        assert_int_equal(p.theta_bam32, pw.theta_bam32);
        assert_int_equal(vxy, wxy);
        assert_int_equal(vth, wth);
        n_ok++;
    }
    printf("set_pose_from_f32 (" BUILD_NAME "): %u accepted as the host's, %u refused with its status and "
           "argument, %u refused beyond the fixed core's reach (131 m, sigma_xy 741 m)\n", n_ok, n_refused, n_reach);
    assert_true(n_ok > 1000u && n_refused > 1000u && n_reach > 100u);
}

static void test_heading(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 25u);
    unsigned n = 0u;
    unsigned n_ovf = 0u;
    for (unsigned i = 0; i < 500000u; ++i) {
        const uint32_t h = rnd_f32(&r, -6.0, 2.0);
        const uint32_t v = rnd_f32(&r, -9.0, 8.0);
        lloc_loc_input_t in;
        memset(&in, 0, sizeof in);
        in.heading_valid = 1u;
        in.heading_rad = (lloc_real_t)bfloat(h);
        in.heading_var_rad2 = (lloc_real_t)bfloat(v);
        lloc_loc_fx_input_t out;
        const lloc_status_t sw = lloc_loc_fx_input_from_real(&in, NULL, &out);
        lloc_bam32_t b;
        lloc_q40_24_t q;
        const lloc_status_t sg = lloc_fx_heading_from_f32(h, v, MODE_OF_BUILD, &b, &q, NULL);
        if (sw != LLOC_OK) {
            assert_int_equal(sg, sw);
            continue;
        }
        assert_true(sg == LLOC_OK || sg == LLOC_ERR_OVERFLOW);
        n_ovf += sg == LLOC_ERR_OVERFLOW ? 1u : 0u;
        assert_int_equal(b, out.heading_bam32);
        assert_int_equal(q, out.heading_var_mrad2);
        n++;
    }
    printf("heading_from_f32 (" BUILD_NAME "): %u headings equal to lloc_loc_fx_input_from_real (%u with a variance "
           "beyond Q40.24, reported here, not there)\n", n, n_ovf);
}

static lloc_real_t rreal(lloc_rng_t *r, double lo, double hi)
{
    const double u = lloc_rng_uniform(r);
    if (u < 0.02) {
        return (lloc_real_t)bfloat(rnd_f32(r, -3.0, 3.0));
    }
    return (lloc_real_t)(float)lloc_rng_range(r, lo, hi);
}

/* x rounded to binary32 through its bit pattern (gcc 12 -O2 kept the double value of a plain
 * (lloc_real_t)(float) cast here in the double build) */
static lloc_real_t f32r(double x)
{
    const float f = (float)x;
    return (lloc_real_t)bfloat(fbits(f));
}

static void rnd_segment(lloc_rng_t *r, lloc_segment_t *s)
{
    memset(s, 0, sizeof *s);
    const double a = lloc_rng_range(r, -3.2, 3.2);
    const double d = lloc_rng_range(r, -1.0, 60.0);
    const double t1 = lloc_rng_range(r, -20.0, 20.0);
    const double t2 = t1 + lloc_rng_range(r, -10.0, 10.0);
    s->p1.x_m = f32r(d * cos(a) - t1 * sin(a));
    s->p1.y_m = f32r(d * sin(a) + t1 * cos(a));
    s->p2.x_m = f32r(d * cos(a) - t2 * sin(a));
    s->p2.y_m = f32r(d * sin(a) + t2 * cos(a));
    s->line.angle_rad = f32r(a);
    s->line.dist_m = f32r(d);
    s->line.cov.aa = rreal(r, 0.0, 1e-3);
    s->line.cov.bb = rreal(r, 0.0, 1e-2);
    s->line.cov.ab = rreal(r, -1e-4, 1e-4);
    if (lloc_rng_uniform(r) < 0.05) {
        lloc_real_t *f[] = {&s->p1.x_m, &s->p2.y_m, &s->line.angle_rad, &s->line.dist_m, &s->line.cov.ab};
        *f[rnd32(r) % 5u] = (lloc_real_t)bfloat(rnd_f32(r, -3.0, 12.0));
    }
}

/* the double build's lloc_map_add stores (alpha + pi, -r) for r < 0: back to binary32 values */
static void narrow_seg(lloc_segment_t *s)
{
    lloc_real_t *f[] = {&s->p1.x_m, &s->p1.y_m, &s->p2.x_m, &s->p2.y_m, &s->line.angle_rad,
                        &s->line.dist_m, &s->line.cov.aa, &s->line.cov.ab, &s->line.cov.bb};
    for (unsigned k = 0; k < 9u; ++k) {
        *f[k] = f32r((double)*f[k]);
    }
}

static int mapline_eq(const lloc_fx_mapline_t *a, const lloc_fx_mapline_t *b)
{
    return a->p1.x_mm_q14 == b->p1.x_mm_q14 && a->p1.y_mm_q14 == b->p1.y_mm_q14 && a->p2.x_mm_q14 == b->p2.x_mm_q14 &&
           a->p2.y_mm_q14 == b->p2.y_mm_q14 && a->alpha_bam32 == b->alpha_bam32 && a->r_mm_q14 == b->r_mm_q14 &&
           a->cov.aa == b->cov.aa && a->cov.ab == b->cov.ab && a->cov.bb == b->cov.bb;
}

static void test_mapline_and_map(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 26u);
    unsigned n_st[8] = {0u};
    for (unsigned i = 0; i < 300000u; ++i) {
        lloc_segment_t s;
        rnd_segment(&r, &s);
        lloc_fx_mapline_t g;
        lloc_fx_mapline_t w;
        memset(&g, 0, sizeof g);
        memset(&w, 0, sizeof w);
        lloc_fx_stats_t a = {0u, 0u};
        lloc_fx_stats_t h = {0u, 0u};
        const lloc_status_t sg = lloc_fx_mapline_from_segment_as(&s, MODE_OF_BUILD, &g, &a);
        const lloc_status_t sw = lloc_fx_mapline_from_segment(&s, &w, &h);
        assert_int_equal(sg, sw);
        assert_int_equal(a.n_overflow, h.n_overflow);
        if (sw != LLOC_ERR_NONFINITE && !mapline_eq(&g, &w)) {
            printf("line %u: p1 %d/%d %d/%d p2 %d/%d %d/%d alpha %d/%d r %d/%d cov %lld/%lld %lld/%lld %lld/%lld\n", i,
                   g.p1.x_mm_q14, w.p1.x_mm_q14, g.p1.y_mm_q14, w.p1.y_mm_q14, g.p2.x_mm_q14, w.p2.x_mm_q14,
                   g.p2.y_mm_q14, w.p2.y_mm_q14, g.alpha_bam32, w.alpha_bam32, g.r_mm_q14, w.r_mm_q14,
                   (long long)g.cov.aa, (long long)w.cov.aa, (long long)g.cov.ab, (long long)w.cov.ab,
                   (long long)g.cov.bb, (long long)w.cov.bb);
            fail();
        }
        n_st[sw == LLOC_OK ? 0 : (sw == LLOC_ERR_NONFINITE ? 1 : (sw == LLOC_ERR_OVERFLOW ? 2 : 3))]++;
    }
    /* whole maps with their anchors */
    static lloc_map_t m;
    static lloc_fx_map_t fg;
    static lloc_fx_map_t fw;
    unsigned n_maps = 0u;
    unsigned n_maps_ok = 0u;
    for (unsigned i = 0; i < 2000u; ++i) {
        lloc_map_init(&m);
        const unsigned n = 1u + rnd32(&r) % LLOC_CFG_MAP_STORE_LINES;
        for (unsigned k = 0; k < n; ++k) {
            lloc_segment_t s;
            do {
                rnd_segment(&r, &s);
            } while (lloc_fx_mapline_from_segment(&s, &(lloc_fx_mapline_t){0}, NULL) != LLOC_OK &&
                     lloc_rng_uniform(&r) < 0.995);
            if (lloc_map_add(&m, &s) != LLOC_OK) {
                m.store[m.n++] = s;  /* what lloc_map_add refuses is still a map a caller may hand in */
            }
            narrow_seg(&m.store[m.n - 1u]);
        }
        if (lloc_rng_uniform(&r) < 0.5) {
            m.anchor.on = 1u;
            m.anchor.pose.x_m = rreal(&r, -50.0, 50.0);
            m.anchor.pose.y_m = rreal(&r, -50.0, 50.0);
            m.anchor.pose.theta_rad = rreal(&r, -4.0, 4.0);
            for (unsigned k = 0; k < 9u; ++k) {
                m.anchor.P[k / 3u][k % 3u] = rreal(&r, -1e-3, 1e-2);
            }
        }
        lloc_fx_stats_t a = {0u, 0u};
        lloc_fx_stats_t h = {0u, 0u};
        const lloc_status_t sg = lloc_map_fx_from_map_as(&m, MODE_OF_BUILD, &fg, &a);
        const lloc_status_t sw = lloc_map_fx_from_real(&m, &fw, &h);
        assert_int_equal(sg, sw);
        assert_int_equal(a.n_overflow, h.n_overflow);
        assert_int_equal(fg.n, fw.n);
        assert_int_equal(fg.anchor_on, fw.anchor_on);
        for (unsigned k = 0; k < fg.n; ++k) {
            assert_true(mapline_eq(&fg.store[k], &fw.store[k]));
        }
        if (fg.anchor_on != 0u) {
            assert_int_equal(fg.anchor_pose.x_mm_q14, fw.anchor_pose.x_mm_q14);
            assert_int_equal(fg.anchor_pose.theta_bam32, fw.anchor_pose.theta_bam32);
            assert_memory_equal(fg.anchor_P, fw.anchor_P, sizeof fg.anchor_P);
        }
        n_maps++;
        n_maps_ok += sw == LLOC_OK ? 1u : 0u;
    }
    printf("mapline_from_segment_as (" BUILD_NAME "): ok %u, non-finite %u, overflow %u, degenerate %u; maps %u "
           "(%u ok): all equal to the host conversion\n", n_st[0], n_st[1], n_st[2], n_st[3], n_maps, n_maps_ok);
}

/* ---- the chi-square quantiles ----------------------------------------------------------------- */

static long double ref_chi2_1(long double p)
{
    long double lo = 0.0L;
    long double hi = 100.0L;
    for (int i = 0; i < 200; ++i) {
        const long double mid = 0.5L * (lo + hi);
        if (erfl(sqrtl(0.5L * mid)) < p) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5L * (lo + hi);
}

static void test_chi2(void **state)
{
    (void)state;
    /* dof 2, float build: every 16th binary32 p in [0.5, 0.99999] (and the ends) */
    unsigned n2 = 0u;
    unsigned n2_build = 0u;
    unsigned n2_libm = 0u;
    for (uint32_t b = 0x3F000000u; b <= 0x3F7FFF58u; b += (b < 0x3F7FFF00u ? 16u : 1u)) {
        lloc_q40_24_t got;
        assert_int_equal(lloc_fx_chi2_quantile_q24(2u, b, MODE_OF_BUILD, &got), LLOC_OK);
        const lloc_real_t p = (lloc_real_t)bfloat(b);
        const int64_t want = (int64_t)llround(ldexp((double)lloc_chi2_quantile(2u, p), 24));
        const long double ex = -2.0L * logl(1.0L - (long double)bfloat(b));
#if defined(LLOC_CFG_REAL_DOUBLE)
        const long double exq = ex * 16777216.0L;
        if (fabsl((long double)got - exq) > 0.5L + 1e-6L) {
            printf("chi2_2 p 0x%08x: got %lld, exact %.6Lf\n", (unsigned)b, (long long)got, exq);
            fail();
        }
#else
        const float exf = (float)ex;
        if (got != (int64_t)ldexp((double)exf, 24)) {
            printf("chi2_2 p 0x%08x: got %lld, float(exact) %.9g\n", (unsigned)b, (long long)got, (double)exf);
            fail();
        }
#endif
        if (got != want) {
            n2_build++;
            /* the build's libm does not round this one as the exact value does */
#if !defined(LLOC_CFG_REAL_DOUBLE)
            n2_libm += (float)logl(1.0L - (long double)bfloat(b)) != logf(1.0f - bfloat(b)) ? 1u : 0u;
#else
            n2_libm += fabsl(fabsl(ex * 16777216.0L - floorl(ex * 16777216.0L)) - 0.5L) < 1e-5L ? 1u : 0u;
#endif
        }
        n2++;
    }
    printf("chi2 dof 2 (" BUILD_NAME "): %u p, %u differ from lloc_chi2_quantile, %u of them where libm's log is not "
           "the correct rounding / the value within 1e-5 of a tie\n", n2, n2_build, n2_libm);
    assert_int_equal(n2_build, n2_libm);
    /* dof 1: against the long double bisection on erfl (independent) and this build's quantile */
    lloc_rng_t r;
    lloc_rng_seed(&r, 31u);
    unsigned n1 = 0u;
    unsigned n1_build = 0u;
    unsigned n1_near_tie = 0u;
    double worst_build = 0.0;
    double worst_ref = 0.0;
    for (unsigned i = 0; i < 1500u; ++i) {
        uint32_t b = 0x3F000000u + rnd32(&r) % (0x3F7FFF58u - 0x3F000000u + 1u);
        if (i < 4u) {
            const uint32_t k_e[] = {0x3F000000u, 0x3F7FFF58u, fbits(0.999f), fbits(0.99f)};
            b = k_e[i];
        }
        lloc_q40_24_t got;
        assert_int_equal(lloc_fx_chi2_quantile_q24(1u, b, MODE_OF_BUILD, &got), LLOC_OK);
        const long double ref = ref_chi2_1((long double)bfloat(b)) * 16777216.0L;
        const double dr = (double)fabsl((long double)got - ref);
        worst_ref = dr > worst_ref ? dr : worst_ref;
        if (dr > 0.5 + 1e-3) {
            printf("chi2_1 p %.9g: got %lld ref %.4Lf\n", (double)bfloat(b), (long long)got, ref);
            fail();
        }
        const int64_t want = (int64_t)llround(ldexp((double)lloc_chi2_quantile(1u, (lloc_real_t)bfloat(b)), 24));
        const double db = fabs((double)(got - want));
        worst_build = db > worst_build ? db : worst_build;
        if (got != want) {
            n1_build++;
            n1_near_tie += fabsl(ref - floorl(ref) - 0.5L) < 1e-3L ? 1u : 0u;
        }
        n1++;
    }
    printf("chi2 dof 1 (" BUILD_NAME "): %u p within %.4f Q24 units of the long double quantile; %u differ from "
           "lloc_chi2_quantile (%u of them within 1e-3 of a tie), by up to %.0f units\n", n1, worst_ref, n1_build,
           n1_near_tie, worst_build);
#if defined(LLOC_CFG_REAL_DOUBLE)
    assert_int_equal(n1_build, n1_near_tie);
#endif
    lloc_q40_24_t q;
    assert_int_equal(lloc_fx_chi2_quantile_q24(1u, 0x3EFFFFFFu, MODE_OF_BUILD, &q), LLOC_ERR_RANGE);
    assert_int_equal(lloc_fx_chi2_quantile_q24(2u, 0x3F7FFF59u, MODE_OF_BUILD, &q), LLOC_ERR_RANGE);
    assert_int_equal(lloc_fx_chi2_quantile_q24(2u, 0x7FC00000u, MODE_OF_BUILD, &q), LLOC_ERR_RANGE);
    assert_int_equal(lloc_fx_chi2_quantile_q24(3u, 0x3F400000u, MODE_OF_BUILD, &q), LLOC_ERR_ARG);
}

/* ---- the whole localizer configuration ------------------------------------------------------- */

#define EQ(f) (a->f == b->f)

static int lines_eq(const lloc_lines_fx_cfg_t *a, const lloc_lines_fx_cfg_t *b)
{
    return EQ(algorithm) && EQ(fit) && EQ(dynamic_threshold) && EQ(refine_ends) && EQ(n1) && EQ(n2) &&
           EQ(min_points) && EQ(max_skip) && EQ(min_range_mm_q14) && EQ(max_range_mm_q14) &&
           EQ(dist_thresh_mm_q14) && EQ(dist_thresh_max_mm_q14) && EQ(dist_thresh_min_mm_q14) &&
           EQ(dyn_scale_q16) && EQ(max_gap_mm_q14) && EQ(sigma_r0_mm_q14) && EQ(sigma_r1_q30) &&
           EQ(sigma_phi_rad_q30) && EQ(sigma_tilt_mm_q14) && EQ(sigma_bias_mm_q14) && EQ(min_length_mm_q14);
}
static int odom_eq(const lloc_odom_fx_cfg_t *a, const lloc_odom_fx_cfg_t *b)
{
    return EQ(mm_per_tick_left_q44) && EQ(mm_per_tick_right_q44) && EQ(slack_q44) && EQ(max_speed_mm_s_q32) &&
           EQ(bam_per_mm_q32) && EQ(counter_bits) && EQ(left_sign) && EQ(right_sign);
}
static int integ_eq(const lloc_integ_fx_cfg_t *a, const lloc_integ_fx_cfg_t *b)
{
    return EQ(lost_after_ms) && EQ(degraded_after_ms) && EQ(good_after_scans) && EQ(min_wall_segments) &&
           EQ(min_wall_length_mm_q14) && EQ(min_explained_share_q30) && EQ(good_share_q30) && EQ(free_space) &&
           EQ(through_margin_mm_q14) && EQ(agree_angle_bam32) && EQ(nis_mean_max_q24) && EQ(nis_cap_q24) &&
           EQ(heading_reject_count) && EQ(max_var_xy_mm2_q24) && EQ(max_var_theta_mrad2_q24) &&
           EQ(lost_sigma_xy_mm_q14) && EQ(blind_after_ms);
}
static int match_eq(const lloc_match_fx_cfg_t *a, const lloc_match_fx_cfg_t *b)
{
    return EQ(overlap_t_mm_q14) && EQ(t_rho_mm2_q28) && EQ(t_psi_bam2) && EQ(use_mahalanobis) && EQ(chi2_q24) &&
           EQ(ambiguity_ratio_q30) && EQ(overlap_sigmas_q16) && EQ(overlap_margin_mm_q14);
}
/* every field but gate_chi2_1 (compared apart) */
static int ekf_eq(const lloc_ekf_fx_cfg_t *a, const lloc_ekf_fx_cfg_t *b)
{
    return EQ(predict_mode) && EQ(odo_model) && EQ(map_model) && EQ(input_noise_delta_q30) &&
           EQ(q_floor_xy_mm2_per_s) && EQ(q_floor_theta_mrad2_per_s) && EQ(heading_var_mrad2) && EQ(gate_chi2_2) &&
           EQ(init_var_xy_mm2) && EQ(init_var_theta_mrad2) && EQ(wheel_var_mm2_per_mm) &&
           EQ(turn_var_mrad2_per_mrad) && EQ(wheel_scale_var_pm2) && EQ(track_var_pm2) && EQ(lrf_bias_var_mm2);
}
static int own_eq(const lloc_loc_fx_cfg_t *a, const lloc_loc_fx_cfg_t *b)
{
    return EQ(loc.mode) && EQ(loc.map_source) && EQ(loc.latency_comp) && EQ(loc.max_scan_age_us) &&
           EQ(loc.max_heading_age_us) && EQ(loc.lrf_mount.x_mm_q14) && EQ(loc.lrf_mount.y_mm_q14) &&
           EQ(loc.lrf_mount.theta_bam32) && EQ(loc.deskew) && EQ(loc.n_sweeps) && EQ(loc.sweep_s_q32) &&
           EQ(loc.fov_share_q30) && EQ(track_mm_q14);
}
#undef EQ

/* every lloc_real_t field of the sections lloc_loc_fx_cfg_from_real reads */
#define F(s, f) offsetof(lloc_config_t, s.f)
static const size_t k_real_fields[] = {
    F(lines, n2_frac), F(lines, min_range_m), F(lines, max_range_m), F(lines, dist_thresh_m),
    F(lines, dist_thresh_max_m), F(lines, dyn_scale), F(lines, dist_thresh_min_m), F(lines, max_gap_m),
    F(lines, sigma_r0_m), F(lines, sigma_r1), F(lines, sigma_phi_rad), F(lines, sigma_tilt_m), F(lines, sigma_bias_m),
    F(lines, min_length_m), F(lines, sweep_s), F(lines, fov_share), F(match, overlap_t_m), F(match, t_rho_m2),
    F(match, t_psi_rad2), F(match, mahal_prob), F(match, ambiguity_ratio), F(match, overlap_sigmas),
    F(match, overlap_margin_m), F(ekf, input_noise_delta), F(ekf, q_floor_xy_m2_s), F(ekf, q_floor_theta_rad2_s),
    F(ekf, heading_var_rad2), F(ekf, gate_prob), F(ekf, init_sigma_xy_m), F(ekf, init_sigma_theta_rad),
    F(ekf, wheel_var_m2_per_m), F(ekf, turn_var_rad2_per_rad), F(ekf, wheel_scale_sigma), F(ekf, track_sigma),
    F(ekf, lrf_bias_sigma_m), F(odom, wheel_diameter_m), F(odom, track_m), F(odom, max_wheel_speed_m_s),
    F(odom, wheel_ratio), F(integ, min_wall_length_m), F(integ, min_explained_share), F(integ, good_share),
    F(integ, through_margin_m), F(integ, agree_angle_rad), F(integ, nis_mean_max), F(integ, nis_cap),
    F(integ, max_sigma_xy_m), F(integ, max_sigma_theta_rad), F(integ, lost_sigma_xy_m), F(loc, lrf_x_m),
    F(loc, lrf_y_m), F(loc, lrf_yaw_rad)};
#undef F
#define N_REAL_FIELDS (sizeof k_real_fields / sizeof k_real_fields[0])

/* the validations' bounds and values near them */
static float rnd_cfg_value(lloc_rng_t *r, float old)
{
    static const float k_c[] = {0.0f,  0.01f, 0.05f, 0.1f, 0.2f,        0.5f,  0.8f,   0.99f, 0.999f,
                                0.99999f, 1.0f, 1.25f, 2.0f, 2.4674f,    3.14159265f, 3.2f, 4.0f,
                                5.0f,  10.0f, 20.0f, 65.535f, 100.0f, 131.0f, 1000.0f, 1e6f};
    const double u = lloc_rng_uniform(r);
    if (u < 0.35) {
        float c = k_c[rnd32(r) % (sizeof k_c / sizeof k_c[0])];
        const int steps = (int)(rnd32(r) % 5u) - 2;
        for (int k = 0; k < steps; ++k) {
            c = nextafterf(c, INFINITY);
        }
        for (int k = 0; k > steps; --k) {
            c = nextafterf(c, -INFINITY);
        }
        return c;
    }
    if (u < 0.75) {
        return old * (float)lloc_rng_range(r, 0.25, 4.0);
    }
    if (u < 0.95) {
        return (float)pow(10.0, lloc_rng_range(r, -5.0, 3.0));
    }
    return bfloat(rnd_f32(r, -3.0, 3.0));
}

static unsigned s_chi2_1_diff;
static double s_chi2_1_worst;

static void check_cfg(const lloc_config_t *c, unsigned *n_ok, unsigned *n_bad)
{
    static lloc_loc_fx_cfg_t g;
    static lloc_loc_fx_cfg_t w;
    const char *bg = "unset";
    const char *bw = "unset";
    memset(&g, 0, sizeof g);
    const lloc_status_t sg = lloc_loc_fx_cfg_from_f32(c, MODE_OF_BUILD, &g, &bg);
    const lloc_status_t sw = lloc_loc_fx_cfg_from_real(c, &w, &bw);
    if (sg != sw || (bg == NULL) != (bw == NULL) || (bg != NULL && strcmp(bg, bw) != 0)) {
        printf("status %d '%s', host %d '%s'\n", sg, bg != NULL ? bg : "-", sw, bw != NULL ? bw : "-");
        fail();
    }
    if (sw != LLOC_OK) {
        (*n_bad)++;
        return;
    }
    assert_true(lines_eq(&g.lines, &w.lines));
    assert_true(odom_eq(&g.odom, &w.odom));
    assert_true(integ_eq(&g.integ, &w.integ));
    assert_true(match_eq(&g.match, &w.match));
    assert_true(ekf_eq(&g.ekf, &w.ekf));
    assert_true(own_eq(&g, &w));
    if (g.ekf.gate_chi2_1 != w.ekf.gate_chi2_1) {
        s_chi2_1_diff++;
        const double d = fabs((double)(g.ekf.gate_chi2_1 - w.ekf.gate_chi2_1));
        s_chi2_1_worst = d > s_chi2_1_worst ? d : s_chi2_1_worst;
    }
    (*n_ok)++;
}

#define N_CFG_RANDOM 6000u

static void test_loc_cfg(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 41u);
    static lloc_config_t def;
    static lloc_config_t c;
    lloc_config_default(&def);
    def.loc.start_unknown = 0u;
    for (size_t k = 0; k < N_REAL_FIELDS; ++k) {
        /* the double build from binary32 values (a no-op in the float build) */
        lloc_real_t *f = (lloc_real_t *)(void *)((unsigned char *)&def + k_real_fields[k]);
        *f = f32r((double)*f);
    }
    unsigned n_ok = 0u;
    unsigned n_bad = 0u;
    check_cfg(&def, &n_ok, &n_bad);
    assert_int_equal(n_ok, 1u);
    for (unsigned i = 0; i < N_CFG_RANDOM; ++i) {
        c = def;
        const unsigned k = 1u + rnd32(&r) % 3u;
        for (unsigned j = 0; j < k; ++j) {
            lloc_real_t *f = (lloc_real_t *)(void *)((unsigned char *)&c + k_real_fields[rnd32(&r) % N_REAL_FIELDS]);
            *f = (lloc_real_t)rnd_cfg_value(&r, (float)*f);
        }
        if (lloc_rng_uniform(&r) < 0.05) {
            c.loc.start_unknown = 1u;
        }
        if (lloc_rng_uniform(&r) < 0.05) {
            c.loc.max_scan_age_us = rnd32(&r) % 20000000u;
        }
        if (lloc_rng_uniform(&r) < 0.03) {
            c.ekf.predict_mode = (uint8_t)(rnd32(&r) % 3u);
        }
        check_cfg(&c, &n_ok, &n_bad);
    }
    printf("loc_fx_cfg_from_f32 (" BUILD_NAME "): defaults and %u random configurations: %u valid, %u refused, "
           "status, bad_field and every field equal to lloc_loc_fx_cfg_from_real but gate_chi2_1 in %u "
           "(by up to %.0f Q24 units)\n", N_CFG_RANDOM, n_ok, n_bad, s_chi2_1_diff, s_chi2_1_worst);
    assert_true(n_ok > N_CFG_RANDOM / 5u && n_bad > N_CFG_RANDOM / 5u);
    const char *bad = NULL;
    static lloc_loc_fx_cfg_t out;
    assert_int_equal(lloc_loc_fx_cfg_from_f32(&def, 9u, &out, &bad), LLOC_ERR_ARG);
    assert_int_equal(lloc_loc_fx_cfg_from_f32(NULL, MODE_OF_BUILD, &out, &bad), LLOC_ERR_ARG);
    c = def;
    c.loc.lrf_yaw_rad = (lloc_real_t)bfloat(0x7FC00000u);
    assert_int_equal(lloc_loc_fx_cfg_from_f32(&c, MODE_OF_BUILD, &out, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "loc.lrf_x_m");
    c = def;
    c.odom.track_m = (lloc_real_t)bfloat(0x7F800000u);
    assert_int_equal(lloc_loc_fx_cfg_from_f32(&c, MODE_OF_BUILD, &out, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "odom.track_m");
    c = def;
    c.ekf.gate_prob = (lloc_real_t)bfloat(0x7FC00000u);
    assert_int_equal(lloc_loc_fx_cfg_from_f32(&c, MODE_OF_BUILD, &out, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "ekf");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_f32_from_q),
        cmocka_unit_test(test_m_cov_from_fixed),
        cmocka_unit_test(test_rad_from_bam32),
        cmocka_unit_test(test_struct_helpers),
        cmocka_unit_test(test_q_from_f32_as),
        cmocka_unit_test(test_bam32_from_f32_as),
        cmocka_unit_test(test_pose_from_f32),
        cmocka_unit_test(test_f32_bits_cmp),
        cmocka_unit_test(test_to_u64_as_128),
        cmocka_unit_test(test_set_pose),
        cmocka_unit_test(test_heading),
        cmocka_unit_test(test_mapline_and_map),
        cmocka_unit_test(test_chi2),
        cmocka_unit_test(test_loc_cfg),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
