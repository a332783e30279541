/* Fixed-point arithmetic (fixed.h) against exact references: the compiler's 128-bit integers for
 * the integer operations, libm in double (and long double) for sin/cos/atan2, over the whole
 * domain in dense sweeps; saturation and its counters at every edge. The measured worst errors
 * are printed (docs/fixed-point.md quotes them). */
#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "lineloc/fixed.h"

#define PI 3.14159265358979323846
#define TWO32 4294967296.0
#define Q30 1073741824.0

/* Accuracy bounds this test holds the functions to (docs/fixed-point.md) */
#define TOL_SINCOS_LSB 0.8   /* units of Q2.30 (measured 0.777) */
#define TOL_ATAN2_BAM 0.55   /* BAM32 units (measured 0.532; 0.5 of it is the final rounding) */
#define TOL_XF_REL 1.0e-17   /* relative, per operation (2^-56; the format holds 2^-61) */

__extension__ typedef __int128 i128_t;
__extension__ typedef unsigned __int128 u128_t;

static i128_t prv_to(lloc_fx_i128_t a) { return (i128_t)(((u128_t)a.hi << 64) | (u128_t)a.lo); }
static lloc_fx_i128_t prv_from(i128_t v)
{
    lloc_fx_i128_t r;
    r.hi = (uint64_t)((u128_t)v >> 64);
    r.lo = (uint64_t)(u128_t)v;
    return r;
}

static uint64_t prv_rand64(lloc_rng_t *r)
{
    /* the rng's own state step (xorshift64*), full 64 bits */
    (void)lloc_rng_uniform(r);
    return r->s * 0x2545F4914F6CDD1DULL;
}

/* a random value of random width (so small and large magnitudes are both common) */
static uint64_t prv_rand_width(lloc_rng_t *r)
{
    const unsigned w = (unsigned)(prv_rand64(r) % 65u);
    const uint64_t v = prv_rand64(r);
    return w == 0u ? 0u : (w == 64u ? v : v & ((1ULL << w) - 1u));
}

static i128_t prv_rand128(lloc_rng_t *r)
{
    const unsigned w = (unsigned)(prv_rand64(r) % 129u);
    u128_t v = ((u128_t)prv_rand64(r) << 64) | prv_rand64(r);
    if (w < 128u) {
        v &= (((u128_t)1) << w) - 1u;
    }
    return (prv_rand64(r) & 1u) ? -(i128_t)(v >> 1) : (i128_t)(v >> 1);
}

/* ---- saturation ---------------------------------------------------------------------------- */

static void test_saturation_counts(void **state)
{
    (void)state;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    assert_int_equal(lloc_fx_add32(INT32_MAX, 1, &st), INT32_MAX);
    assert_int_equal(lloc_fx_sub32(INT32_MIN, 1, &st), INT32_MIN);
    assert_int_equal(st.n_overflow, 2);
    assert_int_equal(lloc_fx_add32(5, -7, &st), -2);
    assert_int_equal(lloc_fx_add64(INT64_MAX, 1, &st), INT64_MAX);
    assert_int_equal(lloc_fx_add64(INT64_MIN, -1, &st), INT64_MIN);
    assert_int_equal(lloc_fx_sub64(INT64_MIN, 1, &st), INT64_MIN);
    assert_int_equal(lloc_fx_sub64(INT64_MAX, -1, &st), INT64_MAX);
    assert_int_equal(lloc_fx_sub64(-5, INT64_MAX, &st), INT64_MIN);
    assert_int_equal(st.n_overflow, 7);
    assert_int_equal(lloc_fx_sub64(-1, INT64_MAX, &st), INT64_MIN);  /* exactly INT64_MIN: fits */
    assert_int_equal(st.n_overflow, 7);
    assert_int_equal(lloc_fx_stats_status(&st), LLOC_ERR_OVERFLOW);
    assert_int_equal(lloc_fx_stats_status(NULL), LLOC_ERR_ARG);
    lloc_fx_stats_reset(&st);
    assert_int_equal(lloc_fx_stats_status(&st), LLOC_OK);
    /* Q16.16: 1.5 * 2.25 = 3.375; 300 * 300 saturates; 7 / 2 = 3.5; 1 / 3 rounded */
    assert_int_equal(lloc_q16_16_mul(3 * 32768, 9 * 16384, &st), (int32_t)(3.375 * 65536));
    assert_int_equal(lloc_q16_16_mul(-3 * 32768, 9 * 16384, &st), -(int32_t)(3.375 * 65536));
    assert_int_equal(lloc_q16_16_mul(300 * 65536, 300 * 65536, &st), INT32_MAX);
    assert_int_equal(lloc_q16_16_mul(-300 * 65536, 300 * 65536, &st), INT32_MIN);
    assert_int_equal(lloc_q16_16_div(7 * 65536, 2 * 65536, &st), 7 * 32768);
    assert_int_equal(lloc_q16_16_div(65536, 3 * 65536, &st), 21845);
    assert_int_equal(lloc_q16_16_div(-65536, 3 * 65536, &st), -21845);
    assert_int_equal(lloc_q16_16_div(30000 * 65536, 65536 / 4, &st), INT32_MAX);
    assert_int_equal(st.n_overflow, 3);
    assert_int_equal(lloc_q16_16_div(1, 0, &st), INT32_MAX);
    assert_int_equal(lloc_q16_16_div(-1, 0, &st), INT32_MIN);
    assert_int_equal(lloc_q16_16_div(0, 0, &st), 0);
    assert_int_equal(st.n_div_zero, 3);
    assert_int_equal(lloc_fx_div64(1, 0, 10u, &st), INT64_MAX);
    assert_int_equal(st.n_div_zero, 4);
    /* 64-bit: (2^40 * 3) * (2^40 / 3) / 2^80 ~ 1; a product that does not fit saturates */
    assert_int_equal(lloc_fx_mul64((int64_t)3 << 40, ((int64_t)1 << 40) / 3, 80u, &st), 1);
    assert_int_equal(lloc_fx_mul64(INT64_MAX, INT64_MAX, 10u, &st), INT64_MAX);
    assert_int_equal(lloc_fx_mul64(INT64_MIN, INT64_MAX, 10u, &st), INT64_MIN);
    assert_int_equal(lloc_fx_div64((int64_t)1 << 40, 3, 20u, &st), (int64_t)((((i128_t)1 << 60) + 1) / 3));
    assert_int_equal(lloc_fx_div64(INT64_MAX, 1, 2u, &st), INT64_MAX);
    assert_int_equal(st.n_overflow, 6);
    /* shifts */
    assert_int_equal(lloc_fx_asr64(-5, 1u), -3);
    assert_int_equal(lloc_fx_asr64(5, 1u), 2);
    assert_int_equal(lloc_fx_asr64(INT64_MIN, 63u), -1);
    assert_int_equal(lloc_fx_asr64(-1, 70u), -1);
    assert_int_equal(lloc_fx_rshr64(-5, 1u), -3);   /* -2.5 -> -3 (half away from zero) */
    assert_int_equal(lloc_fx_rshr64(5, 1u), 3);
    assert_int_equal(lloc_fx_rshr64(-4, 1u), -2);
    assert_int_equal(lloc_fx_rshr64(INT64_MIN, 63u), -1);
    assert_int_equal(lloc_fx_rshr64(INT64_MAX, 70u), 0);
    assert_int_equal(lloc_fx_shl64(-1, 63u, &st), INT64_MIN);
    assert_int_equal(st.n_overflow, 6);
    assert_int_equal(lloc_fx_shl64(1, 63u, &st), INT64_MAX);
    assert_int_equal(lloc_fx_shl64(3, 62u, &st), INT64_MAX);
    assert_int_equal(lloc_fx_shl64(-3, 62u, &st), INT64_MIN);
    assert_int_equal(st.n_overflow, 9);
    assert_int_equal(lloc_fx_sat32((int64_t)INT32_MAX + 1, &st), INT32_MAX);
    assert_int_equal(lloc_fx_sat32((int64_t)INT32_MIN, &st), INT32_MIN);
    assert_int_equal(st.n_overflow, 10);
}

/* the 32/64-bit rounding operations against exact rational arithmetic, random operands */
static void test_mul_div_random(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 11u);
    for (int i = 0; i < 200000; ++i) {
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        const int32_t a = (int32_t)(uint32_t)prv_rand_width(&r);
        const int32_t b = (int32_t)(uint32_t)prv_rand_width(&r);
        const unsigned f = (unsigned)(prv_rand64(&r) % 32u);
        /* mul: round(a b / 2^f) half away from zero, then clamp */
        const int64_t p = (int64_t)a * b;
        const int64_t m = (p >= 0) ? (int64_t)(((uint64_t)p + (f ? (1ULL << (f - 1u)) : 0u)) >> f)
                                   : -(int64_t)(((uint64_t)(-p) + (f ? (1ULL << (f - 1u)) : 0u)) >> f);
        const int64_t mc = m > INT32_MAX ? INT32_MAX : (m < INT32_MIN ? INT32_MIN : m);
        assert_int_equal(lloc_fx_mul32(a, b, f, &st), mc);
        assert_int_equal(st.n_overflow, m != mc ? 1u : 0u);
        if (b != 0) {
            lloc_fx_stats_reset(&st);
            const i128_t num = (i128_t)a * ((i128_t)1 << f);
            const i128_t ab = num < 0 ? -num : num;
            const i128_t bb = b < 0 ? -(i128_t)b : (i128_t)b;
            i128_t q = (ab + bb / 2) / bb;
            q = ((num < 0) != (b < 0)) ? -q : q;
            const i128_t qc = q > INT32_MAX ? INT32_MAX : (q < INT32_MIN ? INT32_MIN : q);
            assert_int_equal(lloc_fx_div32(a, b, f, &st), (int64_t)qc);
            assert_int_equal(st.n_overflow, q != qc ? 1u : 0u);
        }
        /* 64-bit */
        lloc_fx_stats_reset(&st);
        const int64_t a6 = (int64_t)prv_rand_width(&r) * ((prv_rand64(&r) & 1u) ? -1 : 1);
        const int64_t b6 = (int64_t)(prv_rand_width(&r) >> 1) * ((prv_rand64(&r) & 1u) ? -1 : 1);
        const unsigned f6 = (unsigned)(prv_rand64(&r) % 64u);
        if (b6 != 0) {
            const i128_t num = (i128_t)a6 * ((i128_t)1 << f6);
            const bool ok = (f6 < 63u) || a6 == 0;  /* the numerator fits 128 bits */
            if (ok) {
                const i128_t ab = num < 0 ? -num : num;
                const i128_t bb = b6 < 0 ? -(i128_t)b6 : (i128_t)b6;
                i128_t q = (ab + bb / 2) / bb;
                q = ((num < 0) != (b6 < 0)) ? -q : q;
                const i128_t qc = q > INT64_MAX ? INT64_MAX : (q < INT64_MIN ? INT64_MIN : q);
                assert_true(lloc_fx_div64(a6, b6, f6, &st) == (int64_t)qc);
            }
        }
    }
}

/* ---- 128-bit integers ---------------------------------------------------------------------- */

static void test_i128_against_compiler(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 7u);
    for (int i = 0; i < 300000; ++i) {
        const i128_t a = prv_rand128(&r);
        const i128_t b = prv_rand128(&r);
        const lloc_fx_i128_t fa = prv_from(a);
        const lloc_fx_i128_t fb = prv_from(b);
        assert_true((u128_t)prv_to(lloc_fx_i128_add(fa, fb)) == (u128_t)a + (u128_t)b);  /* modulo 2^128 */
        assert_true((u128_t)prv_to(lloc_fx_i128_sub(fa, fb)) == (u128_t)a - (u128_t)b);
        assert_true(prv_to(lloc_fx_i128_neg(fa)) == -a);
        assert_int_equal(lloc_fx_i128_cmp(fa, fb), (a > b) - (a < b));
        assert_int_equal(lloc_fx_u128_cmp(fa, fb), ((u128_t)a > (u128_t)b) - ((u128_t)a < (u128_t)b));
        const unsigned s = (unsigned)(prv_rand64(&r) % 130u);
        assert_true((u128_t)prv_to(lloc_fx_u128_shl(fa, s)) == (s >= 128u ? 0u : (u128_t)a << s));
        assert_true((u128_t)prv_to(lloc_fx_u128_shr(fa, s)) == (s >= 128u ? 0u : (u128_t)a >> s));
        /* the _hot twins (inline bodies in the speed build, calls in the size build) */
        assert_true((u128_t)prv_to(lloc_fx_u128_shl_hot(fa, s)) == (s >= 128u ? 0u : (u128_t)a << s));
        assert_true((u128_t)prv_to(lloc_fx_u128_shr_hot(fa, s)) == (s >= 128u ? 0u : (u128_t)a >> s));
        const unsigned s7 = s % 127u;
        assert_true(prv_to(lloc_fx_i128_asr(fa, s7)) == (a >> s7));  /* gcc: arithmetic */
        assert_true(lloc_fx_asr64((int64_t)a, s % 64u) == ((int64_t)a >> (s % 64u)));  /* a helper in the size build */
        if (s7 > 0u) {
            const i128_t m = a < 0 ? -a : a;
            const i128_t rr = (m >> s7) + ((m >> (s7 - 1u)) & 1);
            assert_true(prv_to(lloc_fx_i128_rshr(fa, s7)) == (a < 0 ? -rr : rr));
        }
        const int64_t x = (int64_t)prv_rand64(&r) >> (prv_rand64(&r) % 64u);
        const int64_t y = (int64_t)prv_rand64(&r) >> (prv_rand64(&r) % 64u);
        assert_true(prv_to(lloc_fx_i128_mul_i64(x, y)) == (i128_t)x * y);
        assert_true((u128_t)prv_to(lloc_fx_u128_mul_u64((uint64_t)x, (uint64_t)y)) == (u128_t)(uint64_t)x * (uint64_t)y);
        lloc_fx_i128_t acc = fb;  /* the multiply-accumulate, modulo 2^128 */
        lloc_fx_i128_mac_i64(&acc, x, y);
        assert_true((u128_t)prv_to(acc) == (u128_t)b + (u128_t)((i128_t)x * y));
        /* i128 x i64 with overflow detection */
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        const lloc_fx_i128_t p = lloc_fx_i128_mul_i128_i64(fa, y, &st);
        const i128_t lim = (i128_t)(((u128_t)1 << 127) - 1u);
        i128_t prod;
        const bool fits = !__builtin_mul_overflow(a, (i128_t)y, &prod);
        if (fits) {
            assert_true(prv_to(p) == prod);
            assert_int_equal(st.n_overflow, 0);
        } else {
            assert_int_equal(st.n_overflow, 1);
            assert_true(((a < 0) != (y < 0)) ? prv_to(p) == -lim - 1 : prv_to(p) == lim);
        }
        /* division */
        if (b != 0) {
            lloc_fx_i128_t rem;
            const u128_t ua = (u128_t)a;
            const u128_t ub = (u128_t)b;
            const lloc_fx_i128_t q = lloc_fx_u128_div(fa, fb, &rem);
            assert_true((u128_t)prv_to(q) == ua / ub);
            assert_true((u128_t)prv_to(rem) == ua % ub);
            lloc_fx_stats_reset(&st);
            const i128_t ma = a < 0 ? -a : a;
            const i128_t mb = b < 0 ? -b : b;
            i128_t qq = ma / mb;
            if (ma % mb >= mb - ma % mb) {
                qq++;
            }
            qq = ((a < 0) != (b < 0)) ? -qq : qq;
            assert_true(prv_to(lloc_fx_i128_div_round(fa, fb, &st)) == qq);
        }
        /* to int64 */
        lloc_fx_stats_reset(&st);
        const int64_t t = lloc_fx_i128_to_i64(fa, &st);
        if (a >= INT64_MIN && a <= INT64_MAX) {
            assert_true(t == (int64_t)a);
            assert_int_equal(st.n_overflow, 0);
        } else {
            assert_true(t == (a < 0 ? INT64_MIN : INT64_MAX));
            assert_int_equal(st.n_overflow, 1);
        }
        /* saturating shift */
        lloc_fx_stats_reset(&st);
        const unsigned sl = (unsigned)(prv_rand64(&r) % 128u);
        const lloc_fx_i128_t sh = lloc_fx_i128_shl(fa, sl, &st);
        const u128_t mag = (u128_t)(a < 0 ? -a : a);
        const bool sfits = a == 0 || sl == 0u || (sl < 127u && mag <= ((((u128_t)1) << 127) - 1u) >> sl);
        if (sfits) {
            assert_true(prv_to(sh) == (i128_t)((u128_t)a << sl));
        } else {
            assert_int_equal(st.n_overflow, 1);
        }
    }
    /* the products at the edges of their paths (a factor below 2^32 takes two multiplies, else
     * four): every pair of these magnitudes and signs, against the compiler */
    const uint64_t edge[] = {0u, 1u, 0xFFFFFFFFu, 0x100000000u, 0x1FFFFFFFFu, 0xFFFFFFFF00000000u,
                             0x7FFFFFFFFFFFFFFFu, 0x8000000000000000u, UINT64_MAX};
    const size_t n_edge = sizeof edge / sizeof edge[0];
    for (size_t i = 0; i < n_edge; ++i) {
        for (size_t j = 0; j < n_edge; ++j) {
            const uint64_t ua = edge[i];
            const uint64_t ub = edge[j];
            assert_true((u128_t)prv_to(lloc_fx_u128_mul_u64(ua, ub)) == (u128_t)ua * ub);
            for (unsigned sg = 0u; sg < 4u; ++sg) {
                const int64_t x = (int64_t)((sg & 1u) != 0u ? (uint64_t)0u - ua : ua);  /* gcc: modulo 2^64 */
                const int64_t y = (int64_t)((sg & 2u) != 0u ? (uint64_t)0u - ub : ub);
                assert_true(prv_to(lloc_fx_i128_mul_i64(x, y)) == (i128_t)x * y);
                const i128_t a0 = (i128_t)(ua ^ ub) - ((i128_t)1 << 100);
                lloc_fx_i128_t acc = prv_from(a0);
                lloc_fx_i128_mac_i64(&acc, x, y);
                assert_true((u128_t)prv_to(acc) == (u128_t)a0 + (u128_t)((i128_t)x * y));
            }
        }
    }
    /* the ends of the range */
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const i128_t mn = -(i128_t)(((u128_t)1 << 127) - 1u) - 1;
    assert_true(prv_to(lloc_fx_i128_abs(prv_from(mn))) == mn);  /* |INT128_MIN| as unsigned 2^127 */
    assert_true(prv_to(lloc_fx_i128_div_round(prv_from(mn), lloc_fx_i128_from_i64(-1), &st)) == -(mn + 1));
    assert_int_equal(st.n_overflow, 1);
    assert_true(prv_to(lloc_fx_i128_div_round(prv_from(mn), lloc_fx_i128_from_i64(1), &st)) == mn);
    assert_int_equal(st.n_overflow, 1);
    assert_true(prv_to(lloc_fx_i128_div_round(lloc_fx_i128_from_i64(3), lloc_fx_i128_from_i64(0), &st)) > 0);
    assert_int_equal(st.n_div_zero, 1);
    assert_int_equal(lloc_fx_u128_bitlen(lloc_fx_i128_from_u64(0u)), 0);
    assert_int_equal(lloc_fx_u128_bitlen(prv_from(mn)), 128);
}

/* lloc_fx_udiv64_u32 against the compiler's division: random operands of random width, the
 * quotient digits' correction cases (divisors with all ones or a single bit below the top half,
 * dividends just below a multiple), the quotient at 2^32 - 1 and above, division by zero. */
static void test_udiv64_u32(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 11u);
    for (int i = 0; i < 1000000; ++i) {
        uint32_t v = (uint32_t)prv_rand_width(&r);
        switch (i % 4) {
        case 1:
            v |= 0xFFFFu;  /* the low digit of the normalised divisor all ones */
            break;
        case 2:
            v = (v | 1u) << (prv_rand64(&r) % 32u);
            break;
        default:
            break;
        }
        if (v == 0u) {
            v = 1u;
        }
        uint64_t u = prv_rand_width(&r);
        if (i % 3 == 0) {
            /* a multiple of v, or one below, with a quotient below 2^32 */
            const uint64_t q = prv_rand64(&r) >> 32;
            u = q * v - (uint64_t)(i % 2);
        }
        assert_true(lloc_fx_udiv64_u32(u, v) == u / v);
    }
    assert_true(lloc_fx_udiv64_u32(UINT64_MAX, 1u) == UINT64_MAX);
    assert_true(lloc_fx_udiv64_u32(UINT64_MAX, UINT32_MAX) == UINT64_MAX / UINT32_MAX);
    assert_true(lloc_fx_udiv64_u32(((uint64_t)UINT32_MAX << 32) - 1u, UINT32_MAX) == ((uint64_t)UINT32_MAX << 32) / UINT32_MAX - 1u);
    assert_true(lloc_fx_udiv64_u32(0u, 7u) == 0u);
    assert_true(lloc_fx_udiv64_u32(5u, 0u) == UINT64_MAX);
}

/* lloc_fx_udiv128_u64 against the compiler's 128-bit division: random divisors of random width
 * (and with all-ones or single-bit low words), dividends below v 2^64, exact multiples and one
 * below; the remainder too. lloc_fx_u128_div with divisors of 2 to 128 bits likewise. */
static void test_udiv128_u64(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 12u);
    for (int i = 0; i < 400000; ++i) {
        uint64_t v = prv_rand_width(&r);
        switch (i % 4) {
        case 1:
            v |= 0xFFFFFFFFu;
            break;
        case 2:
            v = (v | 1u) << (prv_rand64(&r) % 64u);
            break;
        default:
            break;
        }
        if (v == 0u) {
            v = 1u;
        }
        u128_t u = ((u128_t)prv_rand_width(&r) << 64) | prv_rand64(&r);
        if (i % 3 == 0) {
            u = (u128_t)prv_rand_width(&r) * v - (u128_t)(i % 2 == 0 && u != 0u ? 1u : 0u);
        }
        u %= (u128_t)v << 64;  /* u1 < v */
        uint64_t rem = 0u;
        const uint64_t q = lloc_fx_udiv128_u64((uint64_t)(u >> 64), (uint64_t)u, v, &rem);
        assert_true(q == (uint64_t)(u / v));
        assert_true(rem == (uint64_t)(u % v));
        /* a divisor of 2 to 128 bits (mostly above 64: the doubleword path) */
        const u128_t b = ((u128_t)(prv_rand_width(&r) | 1u) << (prv_rand64(&r) % 64u + 1u)) | prv_rand64(&r);
        const u128_t a = i % 5 == 0 ? b * (prv_rand64(&r) >> (prv_rand64(&r) % 64u)) : ((u128_t)prv_rand64(&r) << 64) | prv_rand64(&r);
        lloc_fx_i128_t r128;
        const lloc_fx_i128_t q128 = lloc_fx_u128_div(prv_from((i128_t)a), prv_from((i128_t)b), &r128);
        assert_true((u128_t)prv_to(q128) == a / b);
        assert_true((u128_t)prv_to(r128) == a % b);
    }
    uint64_t rem = 0u;
    assert_true(lloc_fx_udiv128_u64(UINT64_MAX - 1u, UINT64_MAX, UINT64_MAX, &rem) == UINT64_MAX);
    assert_true(rem == UINT64_MAX - 1u);
    assert_true(lloc_fx_udiv128_u64(0u, 5u, 7u, &rem) == 0u && rem == 5u);
    lloc_fx_i128_t r128;
    const lloc_fx_i128_t all = lloc_fx_i128_make(UINT64_MAX, UINT64_MAX);
    assert_true((u128_t)prv_to(lloc_fx_u128_div(all, lloc_fx_i128_make(1u, 0u), &r128)) == (u128_t)UINT64_MAX);
    assert_true(r128.hi == 0u && r128.lo == UINT64_MAX);
    assert_true((u128_t)prv_to(lloc_fx_u128_div(all, lloc_fx_i128_make(1u, 1u), &r128)) == ~(u128_t)0 / (((u128_t)1 << 64) + 1u));
    assert_true((u128_t)prv_to(lloc_fx_u128_div(all, all, &r128)) == 1u && r128.hi == 0u && r128.lo == 0u);
    assert_true((u128_t)prv_to(lloc_fx_u128_div(all, lloc_fx_i128_make(UINT64_MAX >> 1, UINT64_MAX), &r128)) == 2u);
}

/* ---- square roots -------------------------------------------------------------------------- */

static void test_isqrt(void **state)
{
    (void)state;
    /* every perfect square and its neighbours (the only places where floor(sqrt) changes) */
    for (uint32_t k = 1u; k <= 65535u; ++k) {
        const uint32_t sq = k * k;
        assert_int_equal(lloc_fx_isqrt32(sq), k);
        assert_int_equal(lloc_fx_isqrt32(sq - 1u), k - 1u);
        if (k < 65535u) {
            assert_int_equal(lloc_fx_isqrt32(sq + 2u * k), k);  /* (k + 1)^2 - 1 */
        }
    }
    assert_int_equal(lloc_fx_isqrt32(0u), 0);
    assert_int_equal(lloc_fx_isqrt32(UINT32_MAX), 65535);
    /* a sweep of the whole 32-bit domain, 2^22 inputs, checked by the definition */
    for (uint64_t x = 3u; x <= UINT32_MAX; x += 1021u) {
        const uint64_t rr = lloc_fx_isqrt32((uint32_t)x);
        assert_true(rr * rr <= x && (rr + 1u) * (rr + 1u) > x);
    }
    /* 64 bits: squares of random k and their neighbours, random values, the top */
    lloc_rng_t r;
    lloc_rng_seed(&r, 3u);
    for (int i = 0; i < 400000; ++i) {
        const uint64_t k = prv_rand64(&r) >> (prv_rand64(&r) % 33u);
        const uint32_t kk = (uint32_t)(k > 0xFFFFFFFFu ? 0xFFFFFFFFu : k);
        const uint64_t sq = (uint64_t)kk * kk;
        assert_int_equal(lloc_fx_isqrt64(sq), kk);
        if (kk > 0u) {
            assert_int_equal(lloc_fx_isqrt64(sq - 1u), kk - 1u);
        }
        const uint64_t x = prv_rand_width(&r);
        const u128_t rr = lloc_fx_isqrt64(x);
        assert_true(rr * rr <= x && (rr + 1u) * (rr + 1u) > x);
        /* 128 bits */
        const u128_t x2 = ((u128_t)prv_rand_width(&r) << (prv_rand64(&r) % 65u)) | prv_rand64(&r);
        const u128_t r2 = lloc_fx_isqrt128(prv_from((i128_t)x2));
        assert_true(r2 * r2 <= x2);
        assert_true(r2 == UINT64_MAX || (r2 + 1u) * (r2 + 1u) > x2);
        /* squares of random 64-bit k and their neighbours (where the corrections decide) */
        const uint64_t k2 = prv_rand64(&r) >> (prv_rand64(&r) % 32u);
        const u128_t sq2 = (u128_t)k2 * k2;
        assert_true(lloc_fx_isqrt128(prv_from((i128_t)sq2)) == k2);
        if (k2 > 0u) {
            assert_true(lloc_fx_isqrt128(prv_from((i128_t)(sq2 - 1u))) == k2 - 1u);
        }
    }
    assert_int_equal(lloc_fx_isqrt64(UINT64_MAX), UINT32_MAX);
    lloc_fx_i128_t all;
    all.hi = UINT64_MAX;
    all.lo = UINT64_MAX;
    assert_true(lloc_fx_isqrt128(all) == UINT64_MAX);
}

/* ---- sin, cos, atan2 ----------------------------------------------------------------------- */

static double prv_lsb_err(int32_t got, double exact) { return fabs((double)got - exact * Q30); }

static void prv_sincos_check(uint32_t u, double *emax)
{
    lloc_q2_30_t s;
    lloc_q2_30_t c;
    lloc_fx_sincos((lloc_bam32_t)u, &s, &c);
    const long double a = (long double)u * (2.0L * 3.14159265358979323846264338327950288L) / 4294967296.0L;
    const double es = prv_lsb_err(s, (double)sinl(a));
    const double ec = prv_lsb_err(c, (double)cosl(a));
    *emax = es > *emax ? es : *emax;
    *emax = ec > *emax ? ec : *emax;
    assert_true(s >= -LLOC_Q30_ONE && s <= LLOC_Q30_ONE && c >= -LLOC_Q30_ONE && c <= LLOC_Q30_ONE);
}

static void test_sincos_whole_domain(void **state)
{
    (void)state;
    double emax = 0.0;
    /* the whole turn in 2^22 evenly spaced inputs, offset so that every low bit pattern occurs */
    for (uint64_t u = 0u; u < (1ULL << 32); u += 1021u) {
        prv_sincos_check((uint32_t)u, &emax);
    }
    /* every input within 2^12 of each table node and each half-way point (the largest offset),
     * in all four quadrants */
    for (uint32_t q = 0u; q < 4u; ++q) {
        for (uint32_t k = 0u; k <= 256u; ++k) {
            const uint32_t centre = (q << 30) + (k << 22);
            for (uint32_t j = 0u; j < 8192u; j += 7u) {
                prv_sincos_check(centre + j - 4096u, &emax);
            }
        }
    }
    /* exact values */
    lloc_q2_30_t s;
    lloc_q2_30_t c;
    lloc_fx_sincos(0, &s, &c);
    assert_int_equal(s, 0);
    assert_int_equal(c, LLOC_Q30_ONE);
    lloc_fx_sincos(LLOC_BAM32_QUARTER, &s, &c);
    assert_int_equal(s, LLOC_Q30_ONE);
    assert_int_equal(c, 0);
    lloc_fx_sincos(LLOC_BAM32_MIN, &s, &c);
    assert_int_equal(s, 0);
    assert_int_equal(c, -LLOC_Q30_ONE);
    printf("sincos: max error %.3f LSB of Q2.30 (%.2e)\n", emax, emax / Q30);
    assert_true(emax <= TOL_SINCOS_LSB);
}

static double prv_bam_err(lloc_bam32_t got, double exact_rad)
{
    double d = (double)got * (2.0 * PI / TWO32) - exact_rad;
    while (d > PI) {
        d -= 2.0 * PI;
    }
    while (d < -PI) {
        d += 2.0 * PI;
    }
    return fabs(d) * TWO32 / (2.0 * PI);
}

static void test_atan2_whole_domain(void **state)
{
    (void)state;
    double emax[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
    const double radius[5] = {4.0e18, 1.0e12, 1.0e6, 3.0e4, 1.0e3};
    /* 2^18 directions per radius over the whole turn; the exact angle of the rounded vector */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 19u);
    for (int ri = 0; ri < 5; ++ri) {
        for (uint32_t j = 0u; j < (1u << 18); ++j) {
            /* a grid over the turn, each direction moved by a random part of its cell */
            const long double t = ((long double)j + (long double)lloc_rng_uniform(&rng)) * 2.0L *
                                  3.14159265358979323846264338327950288L / 262144.0L;
            const int64_t x = (int64_t)llroundl((long double)radius[ri] * cosl(t));
            const int64_t y = (int64_t)llroundl((long double)radius[ri] * sinl(t));
            const double e = prv_bam_err(lloc_fx_atan2(y, x), (double)atan2l((long double)y, (long double)x));
            emax[ri] = e > emax[ri] ? e : emax[ri];
        }
    }
    /* every small integer vector (the coarsest directions) */
    double esmall = 0.0;
    for (int64_t x = -300; x <= 300; ++x) {
        for (int64_t y = -300; y <= 300; ++y) {
            if (x == 0 && y == 0) {
                continue;
            }
            const double e = prv_bam_err(lloc_fx_atan2(y, x), atan2((double)y, (double)x));
            esmall = e > esmall ? e : esmall;
        }
    }
    /* the extremes of int64 */
    const int64_t ext[6] = {INT64_MIN, INT64_MIN + 1, -1, 1, INT64_MAX - 1, INT64_MAX};
    for (int i = 0; i < 6; ++i) {
        for (int k = 0; k < 6; ++k) {
            const double e = prv_bam_err(lloc_fx_atan2(ext[i], ext[k]), (double)atan2l((long double)ext[i], (long double)ext[k]));
            esmall = e > esmall ? e : esmall;
        }
    }
    assert_int_equal(lloc_fx_atan2(0, 0), 0);
    assert_int_equal(lloc_fx_atan2(0, 5), 0);
    assert_int_equal(lloc_fx_atan2(5, 0), LLOC_BAM32_QUARTER);
    assert_int_equal(lloc_fx_atan2(-5, 0), -LLOC_BAM32_QUARTER);
    assert_int_equal(lloc_fx_atan2(0, -5), LLOC_BAM32_MIN);  /* +pi is -2^31 */
    assert_int_equal(lloc_fx_atan2(7, 7), LLOC_BAM32_QUARTER / 2);
    double all = esmall;
    for (int ri = 0; ri < 5; ++ri) {
        printf("atan2: radius %.0e: max error %.3f BAM32 units\n", radius[ri], emax[ri]);
        all = emax[ri] > all ? emax[ri] : all;
    }
    printf("atan2: |x|, |y| <= 300 and int64 extremes: %.3f units; worst %.3f units = %.2e rad\n", esmall, all,
           all * 2.0 * PI / TWO32);
    assert_true(all <= TOL_ATAN2_BAM);
}

static void test_angle_arithmetic_and_tables(void **state)
{
    (void)state;
    assert_int_equal(lloc_fx_angle_add(INT32_MAX, 1), INT32_MIN);  /* a turn wraps, by definition */
    assert_int_equal(lloc_fx_angle_sub(INT32_MIN, 1), INT32_MAX);
    assert_int_equal(lloc_fx_angle_add(LLOC_BAM32_QUARTER, LLOC_BAM32_QUARTER), LLOC_BAM32_MIN);
    assert_int_equal(lloc_fx_angle_sub(-LLOC_BAM32_QUARTER, LLOC_BAM32_QUARTER), LLOC_BAM32_MIN);
    /* at the sine table's nodes sincos is the correctly rounded value (the table is Q1.31, the
     * result Q2.30: one rounding of a value half an LSB finer; a tie could go either way) */
    for (uint32_t k = 0u; k <= 128u; ++k) {
        lloc_q2_30_t s;
        lloc_q2_30_t c;
        lloc_fx_sincos((lloc_bam32_t)(k << 23), &s, &c);
        const double exact = sin((double)k * PI / 256.0) * Q30;
        assert_true(fabs((double)s - exact) <= 0.75);
        assert_true(fabs((double)c - cos((double)k * PI / 256.0) * Q30) <= 0.75);
    }
}

/* ---- the mantissa/exponent number ---------------------------------------------------------- */

static long double prv_xf_val(lloc_fx_xf_t a) { return ldexpl((long double)a.m, a.e); }

static void prv_xf_rel(lloc_fx_xf_t got, long double want, double *emax)
{
    if (want == 0.0L) {
        assert_true(got.m == 0);
        return;
    }
    const double e = (double)fabsl((prv_xf_val(got) - want) / want);
    *emax = e > *emax ? e : *emax;
    const int64_t am = got.m < 0 ? -got.m : got.m;
    assert_true(am >= (1LL << 61) && am < (1LL << 62));
}

static void test_xf_against_long_double(void **state)
{
    (void)state;
    lloc_rng_t r;
    lloc_rng_seed(&r, 5u);
    double emax = 0.0;
    /* a mantissa that rounds up to 2^62 (62 one bits, then a one): renormalised to 2^61 */
    lloc_fx_xf_t c62;
    lloc_fx_xf_from_i64(&c62, LLOC_FX_I64_MAX, 0);
    prv_xf_rel(c62, ldexpl(1.0L, 63), &emax);
    assert_true(c62.m == (1LL << 61) && c62.e == 2);
    lloc_fx_xf_from_i128(&c62, lloc_fx_i128_make(0u, UINT64_MAX), 0);
    assert_true(c62.m == (1LL << 61) && c62.e == 3);
    lloc_fx_xf_from_i64(&c62, -LLOC_FX_I64_MAX, 10);
    assert_true(c62.m == -(1LL << 61) && c62.e == 2 - 10);
    for (int i = 0; i < 200000; ++i) {
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        /* 63-bit values with random scale: exact in long double's 64-bit mantissa */
        const int64_t ma = (int64_t)(prv_rand_width(&r) >> 1) * ((prv_rand64(&r) & 1u) ? -1 : 1);
        const int64_t mb = (int64_t)(prv_rand_width(&r) >> 1) * ((prv_rand64(&r) & 1u) ? -1 : 1);
        const int32_t fa = (int32_t)(prv_rand64(&r) % 400u) - 200;
        const int32_t fb = (int32_t)(prv_rand64(&r) % 400u) - 200;
        lloc_fx_xf_t a;
        lloc_fx_xf_t b;
        lloc_fx_xf_t x;
        lloc_fx_xf_from_i64(&a, ma, fa);
        lloc_fx_xf_from_i64(&b, mb, fb);
        const long double va = ldexpl((long double)ma, -fa);
        const long double vb = ldexpl((long double)mb, -fb);
        prv_xf_rel(a, va, &emax);
        lloc_fx_xf_mul(&x, &a, &b, &st);
        prv_xf_rel(x, va * vb, &emax);
        if (mb != 0) {
            lloc_fx_xf_div(&x, &a, &b, &st);
            prv_xf_rel(x, va / vb, &emax);
        }
        /* in place: r may be an operand */
        lloc_fx_xf_t c = a;
        lloc_fx_xf_mul(&c, &c, &b, &st);
        lloc_fx_xf_mul(&x, &a, &b, &st);
        assert_true(c.m == x.m && c.e == x.e);
        /* a sum with cancellation keeps the relative error of its inputs' rounding only: check
         * against the sum of the rounded inputs */
        const long double sa = prv_xf_val(a) + prv_xf_val(b);
        lloc_fx_xf_t s;
        lloc_fx_xf_add(&s, &a, &b, &st);
        lloc_fx_xf_t s2;
        lloc_fx_xf_sub(&s2, &s, &b, &st);  /* (a + b) - b */
        (void)s2;
        if (sa != 0.0L) {
            const double e = (double)fabsl((prv_xf_val(s) - sa) / sa);
            assert_true(e <= TOL_XF_REL || fabsl(sa) < fabsl(prv_xf_val(a)) * 1e-15L);
        }
        if (ma > 0) {
            lloc_fx_xf_sqrt(&x, &a, &st);
            prv_xf_rel(x, sqrtl(prv_xf_val(a)), &emax);
        }
        /* to Q: round(a 2^q) where it fits */
        const int32_t q = (int32_t)(prv_rand64(&r) % 80u) - 20;
        const long double want = va * ldexpl(1.0L, q);
        lloc_fx_stats_reset(&st);
        const int64_t got = lloc_fx_xf_to_q(&a, q, &st);
        if (fabsl(want) >= 9.2e18L && fabsl(want) < 9.3e18L) {
            continue;  /* at the edge of int64: either answer is right */
        }
        if (fabsl(want) < 9.2e18L) {
            assert_true(fabsl((long double)got - want) <= 0.5L + fabsl(want) * 1e-18L);
        } else {
            assert_int_equal(st.n_overflow, 1);
            assert_true(got == (want < 0 ? INT64_MIN : INT64_MAX));
        }
        assert_true(lloc_fx_stats_status(&st) == LLOC_OK || fabsl(want) >= 9.2e18L);
    }
    printf("xf: max relative error %.2e per operation (2^%.1f)\n", emax, log2(emax > 0 ? emax : 1e-300));
    assert_true(emax <= TOL_XF_REL);
    /* saturation at the exponent's end; division by zero */
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_fx_xf_t big;
    lloc_fx_xf_t t;
    lloc_fx_xf_from_i64(&big, 1, -3000);
    lloc_fx_xf_mul(&big, &big, &big, &st);
    assert_int_equal(st.n_overflow, 1);
    assert_int_equal(big.e, LLOC_FX_XF_EMAX);
    lloc_fx_xf_from_i64(&t, 0, 0);
    lloc_fx_xf_div(&t, &big, &t, &st);
    assert_int_equal(st.n_div_zero, 1);
    lloc_fx_xf_from_i64(&t, -4, 0);
    lloc_fx_xf_sqrt(&t, &t, &st);
    assert_int_equal(st.n_overflow, 2);
    lloc_fx_xf_from_i64(&t, 1, 3000);
    lloc_fx_xf_mul(&t, &t, &t, &st);
    assert_true(t.m == 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_saturation_counts),
        cmocka_unit_test(test_mul_div_random),
        cmocka_unit_test(test_i128_against_compiler),
        cmocka_unit_test(test_udiv64_u32),
        cmocka_unit_test(test_udiv128_u64),
        cmocka_unit_test(test_isqrt),
        cmocka_unit_test(test_sincos_whole_domain),
        cmocka_unit_test(test_atan2_whole_domain),
        cmocka_unit_test(test_angle_arithmetic_and_tables),
        cmocka_unit_test(test_xf_against_long_double),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
