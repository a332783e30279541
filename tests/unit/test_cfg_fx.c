/* binary32 bit patterns to fixed point (cfg_fx.h): lloc_fx_from_f32_bits against the C compiler's
 * conversion (long double: x 2^frac is exact there, floor(x + 1/2) rounds as the function must)
 * over every special pattern, ties, a dense sweep and random patterns; the lines configuration
 * from its binary32 fields bit for bit what this build's lloc_lines_fx_cfg_from_real gives (built
 * as float: mode LLOC_CFG_FX_AS_F32; built with -DLLOC_CFG_REAL_DOUBLE: mode LLOC_CFG_FX_EXACT),
 * and the exact mode against the exact value. */
#include "test_util.h"

#include <float.h>
#include <stdio.h>
#include <string.h>

#include "lineloc/cfg_fx.h"
#include "lineloc/fixed_real.h"
#include "lineloc/config.h"
#include "lineloc/lines.h"

#if defined(LLOC_CFG_REAL_DOUBLE)
#define MODE_OF_BUILD LLOC_CFG_FX_EXACT
#else
#define MODE_OF_BUILD LLOC_CFG_FX_AS_F32
#endif

#define N_RANDOM_PATTERNS 1000000u  /* per frac */
#define N_RANDOM_CONFIGS 300000u

static uint32_t prv_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}
static float prv_float(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

/* the reference: the C compiler's conversion in long double (64-bit significand) */
static int64_t prv_ref(uint32_t bits, int frac, int *counted)
{
    const float f = prv_float(bits);
    *counted = 0;
    if (isnan(f)) {
        *counted = 1;
        return 0;
    }
    if (isinf(f)) {
        *counted = 1;
        return f < 0.0f ? INT64_MIN : INT64_MAX;
    }
    const long double v = floorl(ldexpl((long double)f, frac) + 0.5L);
    if (v >= 9223372036854775808.0L) {
        *counted = 1;
        return INT64_MAX;
    }
    if (v < -9223372036854775808.0L) {
        *counted = 1;
        return INT64_MIN;
    }
    return (int64_t)v;
}

static const int k_fracs[] = {-30, -1, 0, 1, 14, 16, 24, 28, 30, 40, 44, 48, 50, 60, 62, 63, 64, 100, 150, 200};
#define N_FRACS (sizeof k_fracs / sizeof k_fracs[0])

static uint32_t s_n_checked;

static void prv_check(uint32_t bits, int frac)
{
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    int counted;
    const int64_t want = prv_ref(bits, frac, &counted);
    const int64_t got = lloc_fx_from_f32_bits(bits, frac, &st);
    if (got != want || st.n_overflow != (uint32_t)counted) {
        printf("bits 0x%08x frac %d: got %lld (counted %u), want %lld (counted %d)\n", (unsigned)bits, frac,
               (long long)got, (unsigned)st.n_overflow, (long long)want, counted);
        fail();
    }
    s_n_checked++;
}

static void test_special_patterns(void **state)
{
    (void)state;
    static const uint32_t special[] = {
        0x00000000u, 0x80000000u,                          /* +-0 */
        0x00000001u, 0x80000001u, 0x007FFFFFu, 0x807FFFFFu, /* subnormal extremes */
        0x00400000u, 0x00000002u, 0x00000003u,             /* subnormals */
        0x00800000u, 0x80800000u, 0x00800001u,             /* smallest normals */
        0x7F7FFFFFu, 0xFF7FFFFFu,                          /* largest finite */
        0x7F800000u, 0xFF800000u,                          /* +-Inf */
        0x7FC00000u, 0xFFC00000u, 0x7F800001u, 0x7FFFFFFFu, 0xFFFFFFFFu, /* NaNs, signalling and quiet */
        0x3F000000u, 0xBF000000u, 0x3F800000u, 0xBF800000u, /* +-0.5, +-1 */
        0x5F000000u, 0xDF000000u, 0x5EFFFFFFu, 0xDEFFFFFFu, /* +-2^63 and just below */
        0x3DCCCCCDu, 0x3F19999Au, 0x428311ECu,             /* 0.1f, 0.6f, 65.535f */
    };
    for (size_t i = 0; i < sizeof special / sizeof special[0]; ++i) {
        for (int frac = -200; frac <= 200; ++frac) {
            prv_check(special[i], frac);
        }
    }
    /* -2^63 fits (not counted), 2^63 does not */
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    assert_true(lloc_fx_from_f32_bits(0xDF000000u, 0, &st) == INT64_MIN);
    assert_int_equal(st.n_overflow, 0u);
    assert_true(lloc_fx_from_f32_bits(0x5F000000u, 0, &st) == INT64_MAX);
    assert_int_equal(st.n_overflow, 1u);
}

/* every tie k + 1/2 rounds up (towards +inf), as lloc_fx_q_from_real: 2.5 -> 3, -2.5 -> -2 */
static void test_ties_round_half_up(void **state)
{
    (void)state;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    assert_true(lloc_fx_from_f32_bits(prv_bits(2.5f), 0, &st) == 3);
    assert_true(lloc_fx_from_f32_bits(prv_bits(-2.5f), 0, &st) == -2);
    assert_true(lloc_fx_from_f32_bits(prv_bits(-0.5f), 0, &st) == 0);
    assert_true(lloc_fx_from_f32_bits(prv_bits(0.5f), 0, &st) == 1);
    assert_true(lloc_fx_from_f32_bits(prv_bits(-1.5f), 0, &st) == -1);
    for (int k = -(1 << 20); k <= (1 << 20); ++k) {
        const float f = (float)k + 0.5f;  /* exact below 2^23 */
        for (int frac = -3; frac <= 3; ++frac) {
            prv_check(prv_bits(ldexpf(f, -frac)), frac);
        }
    }
    assert_int_equal(st.n_overflow, 0u);
}

/* a dense sweep: 2^24 patterns spread over all 2^32 (every exponent, sign and low-bit pattern:
 * bits = i * 256 + (i mod 251)), at the formats the core uses */
static void test_dense_sweep(void **state)
{
    (void)state;
    static const int fracs[] = {14, 16, 30, 44};
    s_n_checked = 0u;
    for (size_t j = 0; j < sizeof fracs / sizeof fracs[0]; ++j) {
        for (uint32_t i = 0; i < (1u << 24); ++i) {
            prv_check(i * 256u + i % 251u, fracs[j]);
        }
    }
    printf("  dense sweep: %u patterns x frac in {14, 16, 30, 44}: all equal\n", (unsigned)(s_n_checked / 4u));
}

static void test_random_patterns(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 77u);
    for (size_t j = 0; j < N_FRACS; ++j) {
        for (uint32_t i = 0; i < N_RANDOM_PATTERNS / 4u; ++i) {
            prv_check((uint32_t)(lloc_rng_uniform(&rng) * 4294967296.0), k_fracs[j]);
        }
    }
    /* the values where rounding decides: within a few units of a tie, at every scale */
    for (uint32_t i = 0; i < N_RANDOM_PATTERNS; ++i) {
        const int frac = (int)(lloc_rng_uniform(&rng) * 70.0) - 5;
        const int64_t k = (int64_t)(lloc_rng_uniform(&rng) * 16777216.0) - 8388608;
        const float tie = ldexpf((float)k + 0.5f, -frac);
        const uint32_t b = prv_bits(tie);
        for (uint32_t d = 0; d < 3u; ++d) {
            prv_check(b + d, frac);
            prv_check(b - d, frac);
        }
    }
}

static void test_status_form(void **state)
{
    (void)state;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    int64_t v = 99;
    assert_int_equal(lloc_fx_q_from_f32_bits(prv_bits(1.25f), 14, 0, INT32_MAX, &v, &st), LLOC_OK);
    assert_true(v == 20480);
    assert_int_equal(lloc_fx_q_from_f32_bits(0x7FC00000u, 14, 0, INT32_MAX, &v, &st), LLOC_ERR_NONFINITE);
    assert_true(v == 0);
    assert_int_equal(lloc_fx_q_from_f32_bits(0xFF800000u, 14, -5, 5, &v, &st), LLOC_ERR_NONFINITE);
    assert_true(v == -5);
    assert_int_equal(lloc_fx_q_from_f32_bits(prv_bits(131072.0f), 14, INT32_MIN, INT32_MAX, &v, &st), LLOC_ERR_OVERFLOW);
    assert_true(v == INT32_MAX);
    assert_int_equal(lloc_fx_q_from_f32_bits(prv_bits(1e30f), 40, INT64_MIN, INT64_MAX, &v, &st), LLOC_ERR_OVERFLOW);
    assert_true(v == INT64_MAX);
    assert_int_equal(st.n_overflow, 4u);
    assert_int_equal(lloc_fx_q_from_f32_bits(0u, 0, 1, 0, &v, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_fx_q_from_f32_bits(0u, 0, 0, 1, NULL, &st), LLOC_ERR_ARG);
}

/* this build's conversion, where the float build is exact too (|x 2^frac| < 2^22) */
static void test_equals_q_from_real_where_exact(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 5u);
    for (uint32_t i = 0; i < 200000u; ++i) {
        const unsigned frac = (unsigned)(lloc_rng_uniform(&rng) * 31.0);
        const float f = (float)lloc_rng_range(&rng, -1.0, 1.0) * ldexpf(1.0f, 21 - (int)frac);
        lloc_fx_stats_t a;
        lloc_fx_stats_t b;
        lloc_fx_stats_reset(&a);
        lloc_fx_stats_reset(&b);
        assert_true(lloc_fx_from_f32_bits(prv_bits(f), (int)frac, &a) == lloc_fx_q_from_real((lloc_real_t)f, frac, &b));
    }
}

/* binary64 -> binary32 against the compiler's (float) */
static void prv_check_d2f(uint64_t b)
{
    double d;
    memcpy(&d, &b, sizeof d);
    const float want = (float)d;
    const uint32_t got = lloc_fx_f32_bits_from_f64_bits(b);
    if (isnan(want)) {
        if (!isnan(prv_float(got))) {
            printf("0x%016llx: NaN expected, got 0x%08x\n", (unsigned long long)b, (unsigned)got);
            fail();
        }
        return;
    }
    if (got != prv_bits(want)) {
        printf("0x%016llx (%.17g): got 0x%08x, want 0x%08x\n", (unsigned long long)b, d, (unsigned)got,
               (unsigned)prv_bits(want));
        fail();
    }
}

static uint64_t prv_dbits(double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    return b;
}

static void test_f64_to_f32_as_the_compiler(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 64u);
    uint32_t n = 0u;
    /* random patterns over the whole space, and over the exponents a float can hold */
    for (uint32_t i = 0; i < 2000000u; ++i) {
        const uint64_t hi = (uint64_t)(lloc_rng_uniform(&rng) * 4294967296.0);
        const uint64_t lo = (uint64_t)(lloc_rng_uniform(&rng) * 4294967296.0);
        uint64_t b = (hi << 32) | lo;
        prv_check_d2f(b);
        const uint64_t ex = 1023u - 160u + (uint64_t)(lloc_rng_uniform(&rng) * 300.0);  /* 2^-160 .. 2^140 */
        b = (b & 0x800FFFFFFFFFFFFFu) | (ex << 52);
        prv_check_d2f(b);
        n += 2u;
    }
    /* every binary32 value's neighbours in binary64: the value, the ties half-way to the next
     * float and one binary64 step either side of them (a dense sweep of 2^22 floats) */
    for (uint32_t i = 0; i < (1u << 22); ++i) {
        const uint32_t fb = i * 1024u + i % 1021u;
        const float f = prv_float(fb);
        if (isnan(f) || isinf(f)) {
            continue;
        }
        const float g = nextafterf(f, FLT_MAX);
        const double mid = ((double)f + (double)g) / 2.0;  /* exact: both have 24 bits */
        const uint64_t bm = prv_dbits(mid);
        const uint64_t bf = prv_dbits((double)f);
        const uint64_t cand[] = {bf, bf + 1u, bf - 1u, bm, bm + 1u, bm - 1u};
        for (size_t k = 0; k < sizeof cand / sizeof cand[0]; ++k) {
            prv_check_d2f(cand[k]);
            n++;
        }
    }
    static const double special[] = {0.0, -0.0, 1.0, -1.0, 0.1, 65.535, 3.4028234663852886e38, 3.4028235677973366e38,
                                     3.4028235677973362e38, 1e39, -1e300, 1.1754943508222875e-38, 1.401298464324817e-45,
                                     7.006492321624085e-46, 7.006492321624087e-46, 2.1019476964872256e-45, 1e-50,
                                     4.9406564584124654e-324, 2.2250738585072014e-308};
    for (size_t k = 0; k < sizeof special / sizeof special[0]; ++k) {
        prv_check_d2f(prv_dbits(special[k]));
        prv_check_d2f(prv_dbits(special[k]) + 1u);
        prv_check_d2f(prv_dbits(special[k]) - 1u);
        prv_check_d2f(prv_dbits(-special[k]));
    }
    prv_check_d2f(0x7FF0000000000000u);  /* +Inf */
    prv_check_d2f(0xFFF0000000000000u);
    prv_check_d2f(0x7FF8000000000000u);  /* NaNs */
    prv_check_d2f(0x7FF0000000000001u);
    prv_check_d2f(0xFFFFFFFFFFFFFFFFu);
    printf("  binary64 -> binary32: %u patterns (random, every float's ties, specials): all as (float)\n",
           (unsigned)n);
}

/* ---- the lines configuration ------------------------------------------------------------------ */

#define REAL_FIELDS(X) \
    X(n2_frac) X(min_range_m) X(max_range_m) X(dist_thresh_m) X(dist_thresh_max_m) X(dyn_scale) \
    X(dist_thresh_min_m) X(max_gap_m) X(sigma_r0_m) X(sigma_r1) X(sigma_phi_rad) X(sigma_tilt_m) \
    X(sigma_bias_m) X(min_length_m) X(sweep_s) X(fov_share)

/* the bounds of each real field as lloc_lines_cfg_validate has them */
typedef struct {
    float lo;
    float hi;
} prv_range_t;

static const prv_range_t k_ranges[] = {
    {0.0f, 1.0f},   /* n2_frac */
    {0.0f, 10.0f},  /* min_range_m */
    {0.0f, 1000.0f},/* max_range_m */
    {0.0f, 5.0f},   /* dist_thresh_m */
    {0.0f, 5.0f},   /* dist_thresh_max_m */
    {1.0f, 10.0f},  /* dyn_scale */
    {0.0f, 5.0f},   /* dist_thresh_min_m */
    {0.0f, 100.0f}, /* max_gap_m */
    {0.0f, 1.0f},   /* sigma_r0_m */
    {0.0f, 0.1f},   /* sigma_r1 */
    {0.0f, 0.1f},   /* sigma_phi_rad */
    {0.0f, 0.5f},   /* sigma_tilt_m */
    {0.0f, 0.5f},   /* sigma_bias_m */
    {0.0f, 100.0f}, /* min_length_m */
    {0.0f, 1.0f},   /* sweep_s */
    {0.0f, 1.0f},   /* fov_share */
};
#define N_REAL (sizeof k_ranges / sizeof k_ranges[0])

static float prv_draw(lloc_rng_t *rng, prv_range_t r, int mostly_valid)
{
    const double u = lloc_rng_uniform(rng);
    if (mostly_valid != 0 || u < 0.85) {
        /* valid: uniform, often of a "round" decimal value as a user types it */
        const double x = lloc_rng_range(rng, (double)r.lo, (double)r.hi);
        if (lloc_rng_uniform(rng) < 0.5) {
            return (float)(floor(x * 1000.0 + 0.5) / 1000.0);
        }
        return (float)x;
    }
    if (u < 0.95) {
        /* at a bound or one or two binary32 steps beside it */
        const float b = lloc_rng_uniform(rng) < 0.5 ? r.lo : r.hi;
        const int d = (int)(lloc_rng_uniform(rng) * 5.0) - 2;
        float f = b;
        for (int i = 0; i < (d < 0 ? -d : d); ++i) {
            f = nextafterf(f, d < 0 ? -FLT_MAX : FLT_MAX);
        }
        return f;
    }
    return prv_float((uint32_t)(lloc_rng_uniform(rng) * 4294967296.0));  /* anything, NaN included */
}

static void prv_make(lloc_rng_t *rng, int mostly_valid, lloc_lines_cfg_t *c, lloc_lines_cfg_f32_t *b)
{
    lloc_lines_cfg_default(c);
    float v[N_REAL];
    for (size_t i = 0; i < N_REAL; ++i) {
        v[i] = lloc_rng_uniform(rng) < 0.3 && mostly_valid == 0 ? prv_float(0u) : prv_draw(rng, k_ranges[i], mostly_valid);
        if (lloc_rng_uniform(rng) < 0.4) {
            v[i] = prv_draw(rng, k_ranges[i], mostly_valid);
        }
    }
    /* keep the pairs in order most of the time, as a real configuration has them */
    if (lloc_rng_uniform(rng) < 0.9 && v[2] <= v[1]) {
        v[2] = v[1] + (float)lloc_rng_range(rng, 0.001, 100.0);
    }
    if (lloc_rng_uniform(rng) < 0.9 && v[4] < v[6]) {
        const float t = v[4];
        v[4] = v[6];
        v[6] = t;
    }
    size_t i = 0;
#define SET(name) \
    c->name = (lloc_real_t)v[i];  \
    b->name = prv_bits(v[i]);     \
    ++i;
    REAL_FIELDS(SET)
#undef SET
    c->algorithm = (uint8_t)(lloc_rng_uniform(rng) < 0.97 ? (lloc_rng_uniform(rng) < 0.5 ? 0u : LLOC_LINES_ALGO_MAX) : 9u);
    c->fit = (uint8_t)(lloc_rng_uniform(rng) < 0.97 ? (lloc_rng_uniform(rng) < 0.5 ? 0u : 1u) : 2u);
    c->dynamic_threshold = (uint8_t)(lloc_rng_uniform(rng) < 0.97 ? (lloc_rng_uniform(rng) < 0.5 ? 0u : 1u) : 2u);
    c->refine_ends = (uint8_t)(lloc_rng_uniform(rng) < 0.97 ? (lloc_rng_uniform(rng) < 0.5 ? 0u : 1u) : 3u);
    c->deskew = (uint8_t)(lloc_rng_uniform(rng) < 0.97 ? (lloc_rng_uniform(rng) < 0.5 ? 0u : 1u) : 2u);
    c->n_sweeps = (uint8_t)(lloc_rng_uniform(rng) * 5.5);
    c->n1 = (uint32_t)(lloc_rng_uniform(rng) * (double)(LLOC_LINES_MAX_N1 + 3u));
    c->min_points = (uint32_t)(lloc_rng_uniform(rng) * 1005.0);
    c->max_skip = (uint32_t)(lloc_rng_uniform(rng) * 103.0);
    if (mostly_valid != 0) {
        c->n_sweeps = (uint8_t)(1u + c->n_sweeps % 4u);
        c->n1 = 3u + c->n1 % (LLOC_LINES_MAX_N1 - 2u);
        c->min_points = 2u + c->min_points % 999u;
        c->max_skip %= 101u;
        c->algorithm = c->algorithm > LLOC_LINES_ALGO_MAX ? 0u : c->algorithm;
        c->fit = c->fit > 1u ? 1u : c->fit;
        c->dynamic_threshold = c->dynamic_threshold > 1u ? 1u : c->dynamic_threshold;
        c->refine_ends = c->refine_ends > 1u ? 1u : c->refine_ends;
        c->deskew = c->deskew > 1u ? 1u : c->deskew;
    }
    b->algorithm = c->algorithm;
    b->fit = c->fit;
    b->dynamic_threshold = c->dynamic_threshold;
    b->refine_ends = c->refine_ends;
    b->deskew = c->deskew;
    b->n_sweeps = c->n_sweeps;
    b->n1 = c->n1;
    b->min_points = c->min_points;
    b->max_skip = c->max_skip;
}

/* the binary32 form of a real configuration whose fields hold binary32 values */
static void prv_bits_of(const lloc_lines_cfg_t *c, lloc_lines_cfg_f32_t *b)
{
#define SETB(name) b->name = prv_bits((float)c->name);
    REAL_FIELDS(SETB)
#undef SETB
    b->algorithm = c->algorithm;
    b->fit = c->fit;
    b->dynamic_threshold = c->dynamic_threshold;
    b->refine_ends = c->refine_ends;
    b->deskew = c->deskew;
    b->n_sweeps = c->n_sweeps;
    b->n1 = c->n1;
    b->min_points = c->min_points;
    b->max_skip = c->max_skip;
}

static bool prv_same(const lloc_lines_fx_cfg_t *a, const lloc_lines_fx_cfg_t *b)
{
    return a->algorithm == b->algorithm && a->fit == b->fit && a->dynamic_threshold == b->dynamic_threshold &&
           a->refine_ends == b->refine_ends && a->n1 == b->n1 && a->n2 == b->n2 && a->min_points == b->min_points &&
           a->max_skip == b->max_skip && a->min_range_mm_q14 == b->min_range_mm_q14 &&
           a->max_range_mm_q14 == b->max_range_mm_q14 && a->dist_thresh_mm_q14 == b->dist_thresh_mm_q14 &&
           a->dist_thresh_max_mm_q14 == b->dist_thresh_max_mm_q14 &&
           a->dist_thresh_min_mm_q14 == b->dist_thresh_min_mm_q14 && a->dyn_scale_q16 == b->dyn_scale_q16 &&
           a->max_gap_mm_q14 == b->max_gap_mm_q14 && a->sigma_r0_mm_q14 == b->sigma_r0_mm_q14 &&
           a->sigma_r1_q30 == b->sigma_r1_q30 && a->sigma_phi_rad_q30 == b->sigma_phi_rad_q30 &&
           a->sigma_tilt_mm_q14 == b->sigma_tilt_mm_q14 && a->sigma_bias_mm_q14 == b->sigma_bias_mm_q14 &&
           a->min_length_mm_q14 == b->min_length_mm_q14;
}

/* the exact mode against the exact values (long double: f 1000 2^14 has 34 significant bits) */
static int32_t prv_exact_mm(uint32_t bits) { return (int32_t)floorl((long double)prv_float(bits) * 16384000.0L + 0.5L); }

static void prv_check_exact_fields(const lloc_lines_cfg_f32_t *b, const lloc_lines_fx_cfg_t *x)
{
    assert_int_equal(x->min_range_mm_q14, prv_exact_mm(b->min_range_m));
    assert_int_equal(x->dist_thresh_mm_q14, prv_exact_mm(b->dist_thresh_m));
    assert_int_equal(x->dist_thresh_max_mm_q14, prv_exact_mm(b->dist_thresh_max_m));
    assert_int_equal(x->dist_thresh_min_mm_q14, prv_exact_mm(b->dist_thresh_min_m));
    assert_int_equal(x->max_gap_mm_q14, prv_exact_mm(b->max_gap_m));
    assert_int_equal(x->sigma_r0_mm_q14, prv_exact_mm(b->sigma_r0_m));
    assert_int_equal(x->sigma_tilt_mm_q14, prv_exact_mm(b->sigma_tilt_m));
    assert_int_equal(x->sigma_bias_mm_q14, prv_exact_mm(b->sigma_bias_m));
    assert_int_equal(x->min_length_mm_q14, prv_exact_mm(b->min_length_m));
    assert_int_equal(x->sigma_r1_q30, (int32_t)floorl(ldexpl((long double)prv_float(b->sigma_r1), 30) + 0.5L));
    assert_int_equal(x->sigma_phi_rad_q30, (int32_t)floorl(ldexpl((long double)prv_float(b->sigma_phi_rad), 30) + 0.5L));
    assert_int_equal((int64_t)x->dyn_scale_q16, (int64_t)floorl(ldexpl((long double)prv_float(b->dyn_scale), 16) + 0.5L));
    const long double n2x = ceill((long double)prv_float(b->n2_frac) * (long double)b->n1 - 1e-4L);
    const uint32_t n2 = n2x < 2.0L ? 2u : (n2x > (long double)b->n1 ? b->n1 : (uint32_t)n2x);
    assert_int_equal(x->n2, n2);
}

static void test_lines_cfg_bit_for_bit(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 2024u);
    uint32_t n_ok = 0u;
    uint32_t n_range = 0u;
    uint32_t n_mode_diff = 0u;   /* the two modes' results differ (status or a field) */
    uint32_t n_status_diff_modes = 0u;
    for (uint32_t k = 0; k < N_RANDOM_CONFIGS; ++k) {
        lloc_lines_cfg_t c;
        lloc_lines_cfg_f32_t b;
        prv_make(&rng, (k % 2u == 0u) ? 1 : 0, &c, &b);
        lloc_lines_fx_cfg_t want;
        lloc_lines_fx_cfg_t got;
        lloc_lines_fx_cfg_t other;
        memset(&want, 0, sizeof want);
        memset(&got, 0, sizeof got);
        memset(&other, 0, sizeof other);
        const lloc_status_t sw = lloc_lines_fx_cfg_from_real(&c, &want);
        const lloc_status_t sg = lloc_lines_fx_cfg_from_f32(&b, MODE_OF_BUILD, &got, NULL);
        if (sw != sg || (sw == LLOC_OK && !prv_same(&want, &got))) {
            printf("config %u: status %d vs %d\n", (unsigned)k, (int)sw, (int)sg);
            fail();
        }
        n_ok += sw == LLOC_OK ? 1u : 0u;
        n_range += sw == LLOC_ERR_RANGE ? 1u : 0u;
        const uint8_t om = MODE_OF_BUILD == LLOC_CFG_FX_EXACT ? LLOC_CFG_FX_AS_F32 : LLOC_CFG_FX_EXACT;
        const lloc_status_t so = lloc_lines_fx_cfg_from_f32(&b, om, &other, NULL);
        if (so != sg) {
            n_status_diff_modes++;
        }
        if (so != sg || (so == LLOC_OK && !prv_same(&other, &got))) {
            n_mode_diff++;
        }
        if (so == LLOC_OK || sg == LLOC_OK) {
            prv_check_exact_fields(&b, om == LLOC_CFG_FX_EXACT ? &other : &got);
        }
    }
    printf("  %u random configurations: %u valid, %u refused, all bit for bit as this build's "
           "lloc_lines_fx_cfg_from_real (mode %s); the other mode differs in %u (status in %u)\n",
           (unsigned)N_RANDOM_CONFIGS, (unsigned)n_ok, (unsigned)n_range,
           MODE_OF_BUILD == LLOC_CFG_FX_EXACT ? "EXACT" : "AS_F32", (unsigned)n_mode_diff,
           (unsigned)n_status_diff_modes);
    assert_true(n_ok > N_RANDOM_CONFIGS / 4u);
    assert_true(n_range > N_RANDOM_CONFIGS / 4u);
}

/* every field on its own over its whole valid range (and a little beyond), the rest the defaults:
 * 2^18 binary32 values per field, evenly spaced in bit patterns, so every binade is in */
static void test_lines_cfg_field_sweeps(void **state)
{
    (void)state;
    uint32_t n = 0u;
    uint32_t n_ok = 0u;
    for (size_t fi = 0; fi < N_REAL; ++fi) {
        const uint32_t lo = prv_bits(k_ranges[fi].lo) == 0u ? 0u : prv_bits(k_ranges[fi].lo) - 4u;
        const uint32_t hi = prv_bits(k_ranges[fi].hi) + 4u;
        const uint32_t step = (hi - lo) / (1u << 18) + 1u;
        for (uint32_t b = lo; b <= hi; b += step) {
            lloc_lines_cfg_t c;
            lloc_lines_cfg_default(&c);
            lloc_lines_cfg_f32_t x;
            prv_bits_of(&c, &x);
            size_t i = 0;
#define SETF(name)                                   \
    if (i == fi) {                                   \
        c.name = (lloc_real_t)prv_float(b);          \
        x.name = b;                                  \
    }                                                \
    ++i;
            REAL_FIELDS(SETF)
#undef SETF
            lloc_lines_fx_cfg_t want;
            lloc_lines_fx_cfg_t got;
            memset(&want, 0, sizeof want);
            memset(&got, 0, sizeof got);
            const lloc_status_t sw = lloc_lines_fx_cfg_from_real(&c, &want);
            const lloc_status_t sg = lloc_lines_fx_cfg_from_f32(&x, MODE_OF_BUILD, &got, NULL);
            if (sw != sg || (sw == LLOC_OK && !prv_same(&want, &got))) {
                printf("field %u, bits 0x%08x: status %d vs %d\n", (unsigned)fi, (unsigned)b, (int)sw, (int)sg);
                fail();
            }
            n++;
            n_ok += sw == LLOC_OK ? 1u : 0u;
        }
    }
    printf("  field sweeps: %u single-field configurations (%u valid), all bit for bit\n", (unsigned)n, (unsigned)n_ok);
}

/* N2 where it is decided: every n2_frac within 3 binary32 steps of (k + 1e-4) / n1 */
static void test_n2_at_its_edges(void **state)
{
    (void)state;
    uint32_t n = 0u;
    for (uint32_t n1 = 3u; n1 <= LLOC_LINES_MAX_N1; ++n1) {
        for (uint32_t k = 1u; k <= n1; ++k) {
            const float x0 = (float)(((double)k + 1e-4) / (double)n1);
            for (int d = -3; d <= 3; ++d) {
                const uint32_t bits = prv_bits(x0) + (uint32_t)d;
                const float f = prv_float(bits);
                if (!(f > 0.0f && f <= 1.0f)) {
                    continue;
                }
                lloc_lines_cfg_t c;
                lloc_lines_cfg_default(&c);
                c.n1 = n1;
                c.n2_frac = (lloc_real_t)f;
                lloc_lines_fx_cfg_t want;
                lloc_lines_fx_cfg_t got;
                lloc_lines_cfg_f32_t b;
                prv_bits_of(&c, &b);
                assert_int_equal(lloc_lines_fx_cfg_from_real(&c, &want), LLOC_OK);
                assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, MODE_OF_BUILD, &got, NULL), LLOC_OK);
                assert_int_equal(got.n2, want.n2);
                assert_int_equal(got.n2, lloc_lines_n2(&c) < 2u ? 2u : lloc_lines_n2(&c));
                n++;
            }
        }
    }
    printf("  N2: %u n2_frac values at the edges of ceil(n2_frac N1 - 1e-4), N1 = 3..%u: all equal\n", (unsigned)n,
           (unsigned)LLOC_LINES_MAX_N1);
}

/* where the two modes differ: the float build rounds f * 1000 to binary32 and its Q14 value keeps 24
 * bits (4.2009387f m: 68828176 units, exactly 68828180.4); sigma_r1 = 0.1f passes the float build's
 * real validation (0.1f <= 0.1f) but not its fixed one (107374184 > 0.1 in Q30): refused in both */
static void test_modes_differ_where_the_builds_do(void **state)
{
    (void)state;
    lloc_lines_cfg_t c;
    lloc_lines_cfg_default(&c);
    lloc_lines_cfg_f32_t b;
    prv_bits_of(&c, &b);
    lloc_lines_fx_cfg_t x;
    lloc_lines_fx_cfg_t d;
    lloc_lines_fx_cfg_default(&d);
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &x, NULL), LLOC_OK);
    assert_true(prv_same(&x, &d));  /* the defaults, in both modes */
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &x, NULL), LLOC_OK);
    assert_true(prv_same(&x, &d));
    b.max_gap_m = prv_bits(4.2009387f);
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &x, NULL), LLOC_OK);
    assert_int_equal(x.max_gap_mm_q14, 68828180);
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &x, NULL), LLOC_OK);
    assert_int_equal(x.max_gap_mm_q14, 68828176);
    b.sigma_r1 = prv_bits(0.1f);
    const char *bad = NULL;
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &x, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.sigma_r1");
    bad = NULL;
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &x, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.sigma_r1");
    c.sigma_r1 = 0.1f;
    assert_int_equal(lloc_lines_fx_cfg_from_real(&c, &x), LLOC_ERR_RANGE);
    b.sigma_r1 = 0x7FC00000u;
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &x, &bad), LLOC_ERR_RANGE);
    assert_int_equal(lloc_lines_fx_cfg_from_f32(NULL, LLOC_CFG_FX_AS_F32, &x, &bad), LLOC_ERR_ARG);
    assert_int_equal(lloc_lines_fx_cfg_from_f32(&b, 2u, &x, &bad), LLOC_ERR_ARG);
}

/* ---- lloc_config_fx_validate against lloc_config_validate ------------------------------------- */

/* every field lloc_config_validate checks, listed here apart from cfg_fx.c's table (a field the
 * table lacks fails below) */
#define CFG_REALS(X)                                                                                            \
    X(ts_s) X(odom.wheel_diameter_m) X(odom.track_m) X(odom.max_wheel_speed_m_s) X(odom.wheel_ratio)           \
    X(ekf.input_noise_delta) X(ekf.q_floor_xy_m2_s) X(ekf.q_floor_theta_rad2_s) X(ekf.heading_var_rad2)        \
    X(ekf.gate_prob) X(ekf.init_sigma_xy_m) X(ekf.init_sigma_theta_rad) X(ekf.wheel_var_m2_per_m)              \
    X(ekf.turn_var_rad2_per_rad) X(ekf.wheel_scale_sigma) X(ekf.track_sigma) X(ekf.lrf_bias_sigma_m)           \
    X(lines.n2_frac) X(lines.min_range_m) X(lines.max_range_m) X(lines.dist_thresh_m)                          \
    X(lines.dist_thresh_max_m) X(lines.dyn_scale) X(lines.dist_thresh_min_m) X(lines.max_gap_m)                \
    X(lines.sigma_r0_m) X(lines.sigma_r1) X(lines.sigma_phi_rad) X(lines.sigma_tilt_m) X(lines.sigma_bias_m)   \
    X(lines.min_length_m) X(lines.sweep_s) X(lines.fov_share) X(match.overlap_t_m) X(match.overlap_sigmas)     \
    X(match.overlap_margin_m) X(match.t_rho_m2) X(match.t_psi_rad2) X(match.mahal_prob)                        \
    X(match.ambiguity_ratio) X(loc.lrf_x_m) X(loc.lrf_y_m) X(loc.lrf_yaw_rad) X(integ.min_wall_length_m)      \
    X(integ.min_explained_share) X(integ.good_share) X(integ.through_margin_m) X(integ.agree_angle_rad)        \
    X(integ.nis_mean_max) X(integ.nis_cap) X(integ.max_sigma_xy_m) X(integ.max_sigma_theta_rad)                \
    X(integ.lost_sigma_xy_m) X(app.x0_m) X(app.y0_m) X(app.theta0_rad)
#define CFG_INTS(X)                                                                                             \
    X(odom.ticks_per_rev) X(odom.counter_bits) X(odom.left_sign) X(odom.right_sign) X(ekf.predict_mode)       \
    X(ekf.odo_model) X(ekf.map_model) X(lines.algorithm) X(lines.fit) X(lines.dynamic_threshold)               \
    X(lines.refine_ends) X(lines.deskew) X(lines.n_sweeps) X(lines.n1) X(lines.min_points) X(lines.max_skip)   \
    X(match.use_mahalanobis) X(loc.mode) X(loc.map_source) X(loc.latency_comp) X(loc.max_scan_age_us)          \
    X(loc.max_heading_age_us) X(loc.start_unknown) X(loc.reloc_auto) X(integ.lost_after_ms)                    \
    X(integ.degraded_after_ms) X(integ.good_after_scans) X(integ.min_wall_segments) X(integ.free_space)        \
    X(integ.heading_reject_count) X(integ.blind_after_ms) X(app.cycle_us) X(app.telemetry)                   \
    X(app.can_pose_period) X(app.lrf_baud) X(app.lrf_latency_us)

/* the decimal bounds of the validators and their neighbours */
static const double k_cfg_decimals[] = {0.0,  0.01, 0.05, 0.1,  0.2,  0.3,  0.5,     0.6,  0.8,        0.99999,
                                        1.0,  1.25, 2.0,  2.4674, 3.14159265, 3.2, 4.0, 5.0, 10.0, 20.0,
                                        30.0, 65.535, 100.0, 131.0, 500.0, 1000.0, 1e6, 1e7};
static const uint32_t k_cfg_ints[] = {0u,     1u,     2u,     3u,     4u,     5u,      15u,     16u,     17u,
                                      31u,    32u,    33u,    99u,    100u,   101u,    254u,    255u,    999u,
                                      1000u,  1001u,  9599u,  9600u,  19200u, 38400u,  9999u,   10000u,  10001u,
                                      59999u, 60000u, 60001u, 65535u, 499999u, 500000u, 599999u, 600000u, 600001u, 999999u, 1000000u,
                                      1000001u, 9999999u, 10000000u, 10000001u, 16777215u, 16777216u, 16777217u,
                                      4294967295u};

static uint32_t s_n_cfg;

static void prv_cfg_agree(const lloc_config_t *c)
{
    const char *want = NULL;
    const char *got = NULL;
    const lloc_status_t sw = lloc_config_validate(c, &want);
    const lloc_status_t sg = lloc_config_fx_validate(c, MODE_OF_BUILD, &got);
    if (sw != sg || (want == NULL) != (got == NULL) || (want != NULL && strcmp(want, got) != 0)) {
        printf("status %d '%s' vs %d '%s'\n", (int)sw, want != NULL ? want : "-", (int)sg, got != NULL ? got : "-");
        fail();
    }
    s_n_cfg++;
}

/* a real field set to v: the float value and its neighbours, both signs, and the specials */
static void prv_cfg_sweep_real(lloc_real_t *f, const lloc_config_t *c)
{
    const lloc_real_t keep = *f;
    for (size_t i = 0; i < sizeof k_cfg_decimals / sizeof k_cfg_decimals[0]; ++i) {
        for (int sign = -1; sign <= 1; sign += 2) {
            const uint32_t b = prv_bits((float)(sign * k_cfg_decimals[i]));
            for (int d = -2; d <= 2; ++d) {
                if ((b & 0x7FFFFFFFu) == 0u && d < 0) {
                    continue;
                }
                *f = (lloc_real_t)prv_float(b + (uint32_t)d);
                prv_cfg_agree(c);
            }
        }
    }
    static const uint32_t special[] = {0x7FC00000u, 0xFFC00000u, 0x7F800000u, 0xFF800000u, 0x00000001u, 0x80000001u};
    for (size_t i = 0; i < sizeof special / sizeof special[0]; ++i) {
        *f = (lloc_real_t)prv_float(special[i]);
        prv_cfg_agree(c);
    }
    *f = keep;
}

static void prv_cfg_set_int(void *f, size_t size, uint32_t v)
{
    if (size == 1u) {
        const uint8_t b = (uint8_t)v;
        memcpy(f, &b, 1u);
    } else if (size == 2u) {
        const uint16_t h = (uint16_t)v;
        memcpy(f, &h, 2u);
    } else {
        memcpy(f, &v, 4u);
    }
}

static void prv_cfg_sweep_int(void *f, size_t size, const lloc_config_t *c)
{
    uint8_t keep[4];
    memcpy(keep, f, size);
    for (size_t i = 0; i < sizeof k_cfg_ints / sizeof k_cfg_ints[0]; ++i) {
        prv_cfg_set_int(f, size, k_cfg_ints[i]);
        prv_cfg_agree(c);
    }
    memcpy(f, keep, size);
}

/* the defaults with every real field a binary32 value (the double build's defaults are decimals
 * rounded to double: lloc_config_fx_validate takes the binary32 values a store holds, and a double
 * between two of them would compare with its narrowed value, not itself) */
static void prv_cfg_default_f32(lloc_config_t *c)
{
    lloc_config_default(c);
#define NARROW_R(name) c->name = (lloc_real_t)(float)c->name;
    CFG_REALS(NARROW_R)
#undef NARROW_R
    c->loc.start_unknown = 0u;
}

/* every field on its own over the bounds, then random configurations of several fields at once:
 * the same status and the same name as lloc_config_validate (this build's comparisons: the float
 * build's with mode AS_F32, the double build's, test_cfg_fx_f64, with mode EXACT) */
static void test_config_validate_as_the_real_one(void **state)
{
    (void)state;
    lloc_config_t c;
    prv_cfg_default_f32(&c);
    s_n_cfg = 0u;
    prv_cfg_agree(&c);
#define SWEEP_R(name) prv_cfg_sweep_real(&c.name, &c);
    CFG_REALS(SWEEP_R)
#undef SWEEP_R
#define SWEEP_I(name) prv_cfg_sweep_int(&c.name, sizeof c.name, &c);
    CFG_INTS(SWEEP_I)
#undef SWEEP_I
    const uint32_t n_single = s_n_cfg;
    /* several fields at once: up to 4 fields per configuration from the sweep values */
    lloc_real_t *reals[] = {
#define PTR_R(name) &c.name,
        CFG_REALS(PTR_R)
#undef PTR_R
    };
    void *ints[] = {
#define PTR_I(name) (void *)&c.name,
        CFG_INTS(PTR_I)
#undef PTR_I
    };
    const size_t int_size[] = {
#define SZ_I(name) sizeof c.name,
        CFG_INTS(SZ_I)
#undef SZ_I
    };
    const size_t n_reals = sizeof reals / sizeof reals[0];
    const size_t n_ints = sizeof ints / sizeof ints[0];
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 77u);
    uint32_t n_ok = 0u;
    for (uint32_t k = 0; k < 200000u; ++k) {
        prv_cfg_default_f32(&c);
        const unsigned nf = 1u + (unsigned)(lloc_rng_uniform(&rng) * 4.0);
        for (unsigned j = 0; j < nf; ++j) {
            if (lloc_rng_uniform(&rng) < 0.6) {
                const size_t fi = (size_t)(lloc_rng_uniform(&rng) * (double)n_reals) % n_reals;
                const size_t di = (size_t)(lloc_rng_uniform(&rng) * 28.0) % 28u;
                const double sgn = lloc_rng_uniform(&rng) < 0.2 ? -1.0 : 1.0;
                const int d = (int)(lloc_rng_uniform(&rng) * 5.0) - 2;
                const uint32_t b = prv_bits((float)(sgn * k_cfg_decimals[di]));
                *reals[fi] = (lloc_real_t)prv_float(d < 0 && (b & 0x7FFFFFFFu) == 0u ? b : b + (uint32_t)d);
            } else {
                const size_t fi = (size_t)(lloc_rng_uniform(&rng) * (double)n_ints) % n_ints;
                const size_t vi = (size_t)(lloc_rng_uniform(&rng) * 43.0) % 43u;
                prv_cfg_set_int(ints[fi], int_size[fi], k_cfg_ints[vi]);
            }
        }
        const char *bad = NULL;
        n_ok += lloc_config_validate(&c, &bad) == LLOC_OK ? 1u : 0u;
        prv_cfg_agree(&c);
    }
    c.loc.start_unknown = 1u;
    c.loc.map_source = LLOC_LOC_MAP_FIRST_SCAN;
    prv_cfg_agree(&c);
    c.loc.map_source = LLOC_LOC_MAP_GIVEN;
    prv_cfg_agree(&c);
    assert_int_equal(lloc_config_fx_validate(NULL, MODE_OF_BUILD, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_config_fx_validate(&c, 9u, NULL), LLOC_ERR_ARG);
    printf("  lloc_config_fx_validate: %u single-field and %u multi-field configurations (%u valid), the same "
           "status and name as lloc_config_validate\n",
           (unsigned)n_single, (unsigned)(s_n_cfg - n_single), (unsigned)n_ok);
    assert_true(n_ok > 10000u && n_ok < 190000u);
}

/* every check of lloc_loc_fx_cfg_validate on the localizer's own fixed fields, in its order: each
 * field at its bounds accepted, one unit beyond refused with the field's name; the first of two bad
 * fields is named; then the sections' validations are called (a bad section's field named) */
static void test_loc_fx_validate_names_each_field(void **state)
{
    (void)state;
    lloc_config_t rc;
    lloc_config_default(&rc);
    lloc_loc_fx_cfg_t good;
    assert_int_equal(lloc_loc_fx_cfg_from_f32(&rc, LLOC_CFG_FX_EXACT, &good, NULL), LLOC_OK);
    const char *bf = "unset";
    assert_int_equal(lloc_loc_fx_cfg_validate(&good, &bf), LLOC_OK);
    assert_null(bf);
    const int32_t mount = 81920000;  /* 5 m in Q18.14 mm */
    int n = 0;
#define PRV_CASE(f, ok, bad, name) \
    do { \
        LLOC_TEST_FIELD_BOUND(lloc_loc_fx_cfg_t, lloc_loc_fx_cfg_validate, good, f, ok, bad, name); \
        ++n; \
    } while (0)
    PRV_CASE(loc.mode, LLOC_LOC_MODE_LRF_CAMERA, LLOC_LOC_MODE_LRF_CAMERA + 1u, "loc.mode");
    PRV_CASE(loc.map_source, LLOC_LOC_MAP_GIVEN, LLOC_LOC_MAP_GIVEN + 1u, "loc.map_source");
    PRV_CASE(loc.latency_comp, 1u, 2u, "loc.latency_comp");
    PRV_CASE(loc.max_scan_age_us, 1000u, 999u, "loc.max_scan_age_us");
    PRV_CASE(loc.max_scan_age_us, LLOC_LOC_MAX_AGE_US, LLOC_LOC_MAX_AGE_US + 1u, "loc.max_scan_age_us");
    PRV_CASE(loc.max_heading_age_us, 1000u, 999u, "loc.max_heading_age_us");
    PRV_CASE(loc.max_heading_age_us, LLOC_LOC_MAX_AGE_US, LLOC_LOC_MAX_AGE_US + 1u, "loc.max_heading_age_us");
    PRV_CASE(loc.lrf_mount.x_mm_q14, -mount, -mount - 1, "loc.lrf_x_m");
    PRV_CASE(loc.lrf_mount.x_mm_q14, mount, mount + 1, "loc.lrf_x_m");
    PRV_CASE(loc.lrf_mount.y_mm_q14, -mount, -mount - 1, "loc.lrf_y_m");
    PRV_CASE(loc.lrf_mount.y_mm_q14, mount, mount + 1, "loc.lrf_y_m");
    PRV_CASE(track_mm_q14, 1, 0, "odom.track_m");
    PRV_CASE(loc.deskew, LLOC_CFG_FX_LINES_DESKEW != 0 ? 1u : 0u, LLOC_CFG_FX_LINES_DESKEW != 0 ? 2u : 1u,
             "lines.deskew");
    PRV_CASE(loc.n_sweeps, 1u, 0u, "lines.n_sweeps");
    PRV_CASE(loc.n_sweeps, 4u, 5u, "lines.n_sweeps");
    PRV_CASE(loc.sweep_s_q32, 1, 0, "lines.sweep_s");
    PRV_CASE(loc.sweep_s_q32, (int64_t)4294967296, (int64_t)4294967297, "lines.sweep_s");
    PRV_CASE(loc.fov_share_q30, 1, 0, "lines.fov_share");
    PRV_CASE(loc.fov_share_q30, LLOC_Q30_ONE, LLOC_Q30_ONE + 1, "lines.fov_share");
    /* then the sections, odometry first */
    PRV_CASE(odom.counter_bits, 16u, 24u, "odom.counter_bits");
    PRV_CASE(lines.refine_ends, 1u, 2u, "lines.refine_ends");
    PRV_CASE(match.use_mahalanobis, 1u, 2u, "match.use_mahalanobis");
    PRV_CASE(ekf.map_model, LLOC_MAP_ERR_NOISE, 2u, "ekf.map_model");
    PRV_CASE(integ.free_space, 0u, 2u, "integ.free_space");
#undef PRV_CASE
    assert_int_equal(n, 24);
    lloc_loc_fx_cfg_t c = good;
    c.loc.n_sweeps = 0u;
    c.odom.counter_bits = 24u;
    assert_int_equal(lloc_loc_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "lines.n_sweeps");
    c = good;
    c.odom.counter_bits = 24u;
    c.integ.free_space = 2u;
    assert_int_equal(lloc_loc_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "odom.counter_bits");
    assert_int_equal(lloc_loc_fx_cfg_validate(NULL, &bf), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_special_patterns),
        cmocka_unit_test(test_loc_fx_validate_names_each_field),
        cmocka_unit_test(test_ties_round_half_up),
        cmocka_unit_test(test_dense_sweep),
        cmocka_unit_test(test_random_patterns),
        cmocka_unit_test(test_status_form),
        cmocka_unit_test(test_equals_q_from_real_where_exact),
        cmocka_unit_test(test_f64_to_f32_as_the_compiler),
        cmocka_unit_test(test_lines_cfg_bit_for_bit),
        cmocka_unit_test(test_lines_cfg_field_sweeps),
        cmocka_unit_test(test_n2_at_its_edges),
        cmocka_unit_test(test_modes_differ_where_the_builds_do),
        cmocka_unit_test(test_config_validate_as_the_real_one),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
