/* f32i.h: the integer binary32 operations against the host's float operations (SSE: binary32,
 * round to nearest, ties to even, subnormals kept), bit for bit, on the same inputs: random bit
 * patterns, values of random sign, exponent and significand shapes (the ties of the sums and
 * products, cancellation, exponent gaps around the alignment's 38 bits, results at the overflow
 * and subnormal ends), every special value against every other, and the angles of the CAN codec
 * (every heading raw value, multiples of 2 pi +- a few ulps up to FLT_MAX). A NaN result only has
 * to be a NaN (f32i.h: 0x7FC00000). F32I_EXHAUSTIVE=1 in the environment runs the one-argument
 * functions (sqrt, floor, wrap_pi, trunc) on all 2^32 patterns instead of a sample. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/f32i.h"

#define N_RANDOM 1500000u  /* per operation and generator */

static uint64_t g_rng = 0x9E3779B97F4A7C15u;

static uint64_t prv_next(void)
{
    uint64_t z = (g_rng += 0x9E3779B97F4A7C15u);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

static float prv_f(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t prv_u(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static bool prv_isnan(uint32_t u) { return (u & 0x7FFFFFFFu) > 0x7F800000u; }

/* A value with structure: random sign; exponent anywhere, or near 0, the subnormals or the top;
 * significand random, all ones, a single bit, or ones in the low bits (sums that tie). */
static uint32_t prv_shaped(void)
{
    const uint64_t r = prv_next();
    uint32_t bexp;
    switch (r & 3u) {
    case 0u: bexp = (uint32_t)((r >> 8) & 0xFFu); break;
    case 1u: bexp = 112u + (uint32_t)((r >> 8) % 32u); break;
    case 2u: bexp = (uint32_t)((r >> 8) % 8u); break;
    default: bexp = 246u + (uint32_t)((r >> 8) % 10u); break;
    }
    if (bexp > 254u) {
        bexp = 254u;
    }
    uint32_t m = (uint32_t)(r >> 20) & 0x7FFFFFu;
    switch ((r >> 16) & 3u) {
    case 0u: m = 0x7FFFFFu >> ((r >> 44) % 24u); break;
    case 1u: m = (1u << ((r >> 44) % 23u)) & 0x7FFFFFu; break;
    case 2u: m &= ~(0x7FFFFFu >> ((r >> 50) % 24u)); break;  /* low bits clear */
    default: break;
    }
    return (uint32_t)((r >> 63) << 31) | (bexp << 23) | m;
}

/* b with its exponent within [-45, 45] of a's (cancellation, alignment, ties) */
static uint32_t prv_near(uint32_t a)
{
    const uint64_t r = prv_next();
    const int32_t ea = (int32_t)((a >> 23) & 0xFFu);
    int32_t eb = ea + (int32_t)(r % 91u) - 45;
    eb = eb < 0 ? 0 : (eb > 254 ? 254 : eb);
    uint32_t m = (uint32_t)(r >> 20) & 0x7FFFFFu;
    if (((r >> 8) & 3u) == 0u) {
        m = a & 0x7FFFFFu;  /* the same significand: exact cancellation, exact doubling */
    }
    return (uint32_t)((r >> 63) << 31) | ((uint32_t)eb << 23) | m;
}

static const uint32_t k_special[] = {
    0x00000000u, 0x80000000u, 0x00000001u, 0x80000001u, 0x007FFFFFu, 0x807FFFFFu, 0x00800000u,
    0x80800000u, 0x3F800000u, 0xBF800000u, 0x3F000000u, 0xBF000000u, 0x3FC00000u, 0x40000000u,
    0x7F7FFFFFu, 0xFF7FFFFFu, 0x7F800000u, 0xFF800000u, 0x7FC00000u, 0xFFC00000u, 0x7F800001u,
    0x40490FDBu, 0xC0490FDBu, 0x40490FDAu, 0x40490FDCu, 0x40C90FDBu, 0xC0C90FDBu, 0x4B000000u,
    0x4AFFFFFFu, 0xCB000000u, 0x3F7FFFFFu, 0xBF7FFFFFu, 0x5F000000u, 0xDF000000u, 0x34000000u,
};
#define N_SPECIAL (sizeof k_special / sizeof k_special[0])

typedef uint32_t (*prv_op2_fn)(uint32_t, uint32_t);

static float prv_ref2(unsigned op, float a, float b)
{
    volatile float x = a;
    volatile float y = b;
    switch (op) {
    case 0u: return x + y;
    case 1u: return x * y;
    default: return x / y;
    }
}

static void prv_check2(unsigned op, prv_op2_fn fn, uint32_t a, uint32_t b, unsigned *bad)
{
    const uint32_t want = prv_u(prv_ref2(op, prv_f(a), prv_f(b)));
    const uint32_t got = fn(a, b);
    if (prv_isnan(want) ? !prv_isnan(got) : got != want) {
        if (*bad < 10u) {
            printf("op %u: %08x, %08x -> %08x, want %08x\n", op, a, b, got, want);
        }
        (*bad)++;
    }
}

static void prv_binary(unsigned op, prv_op2_fn fn)
{
    unsigned bad = 0u;
    for (size_t i = 0; i < N_SPECIAL; ++i) {
        for (size_t j = 0; j < N_SPECIAL; ++j) {
            prv_check2(op, fn, k_special[i], k_special[j], &bad);
        }
    }
    for (uint32_t i = 0; i < N_RANDOM; ++i) {
        const uint64_t r = prv_next();
        prv_check2(op, fn, (uint32_t)r, (uint32_t)(r >> 32), &bad);
        const uint32_t a = prv_shaped();
        prv_check2(op, fn, a, prv_shaped(), &bad);
        prv_check2(op, fn, a, prv_near(a), &bad);
        prv_check2(op, fn, a, k_special[r % N_SPECIAL], &bad);
    }
    assert_int_equal(bad, 0);
}

static void test_add_as_float(void **state)
{
    (void)state;
    prv_binary(0u, lloc_f32i_add);
}

static void test_mul_as_float(void **state)
{
    (void)state;
    prv_binary(1u, lloc_f32i_mul);
}

static void test_div_as_float(void **state)
{
    (void)state;
    prv_binary(2u, lloc_f32i_div);
}

/* the one-argument functions of x: the reference and the integer result equal (NaN: both NaN) */
static unsigned prv_check1(uint32_t a)
{
    const float x = prv_f(a);
    unsigned bad = 0u;
    const uint32_t ref[4] = {prv_u(sqrtf(x)), prv_u(floorf(x)), prv_u(lloc_wrap_pi(x)), 0u};
    const uint32_t got[4] = {lloc_f32i_sqrt(a), lloc_f32i_floor(a), lloc_f32i_wrap_pi(a), 0u};
    for (unsigned k = 0u; k < 3u; ++k) {
        if (prv_isnan(ref[k]) ? !prv_isnan(got[k]) : got[k] != ref[k]) {
            if (bad == 0u) {
                printf("fn %u: %08x -> %08x, want %08x\n", k, a, got[k], ref[k]);
            }
            bad++;
        }
    }
    if (!prv_isnan(a) && fabsf(x) < 9.2e18f && lloc_f32i_trunc(a) != (int64_t)x) {
        printf("trunc: %08x -> %lld\n", a, (long long)lloc_f32i_trunc(a));
        bad++;
    }
    return bad;
}

static void test_unary_as_float(void **state)
{
    (void)state;
    unsigned bad = 0u;
    const char *ex = getenv("F32I_EXHAUSTIVE");
    if (ex != NULL && ex[0] == '1') {
        for (uint64_t a = 0; a <= UINT32_MAX && bad < 10u; ++a) {
            bad += prv_check1((uint32_t)a);
        }
        printf("all 2^32 patterns: %u mismatches\n", bad);
    } else {
        for (size_t i = 0; i < N_SPECIAL; ++i) {
            bad += prv_check1(k_special[i]);
        }
        for (uint32_t i = 0; i < N_RANDOM; ++i) {
            bad += prv_check1((uint32_t)prv_next());
            bad += prv_check1(prv_shaped());
        }
        /* every float in [-8, 8] around the wrap's edges +-pi, +-3 pi: 2^16 patterns each */
        const uint32_t edge[4] = {0x40490FDBu, 0xC0490FDBu, 0x4116CBE4u, 0xC116CBE4u};
        for (unsigned k = 0u; k < 4u; ++k) {
            for (uint32_t d = 0u; d < 65536u; ++d) {
                bad += prv_check1(edge[k] - 32768u + d);
            }
        }
    }
    assert_int_equal(bad, 0);
}

/* the angles the CAN codec wraps: every heading raw value / 10^4 (the receiver's input), and
 * the multiples k 2 pi (k up to 2^40 and beyond FLT_MAX / 2 pi) +- 16 ulps: the float reduction's
 * rounding near a turn */
static void test_wrap_pi_on_the_codec_angles(void **state)
{
    (void)state;
    unsigned bad = 0u;
    for (int32_t raw = -32768; raw <= 32767; ++raw) {
        const uint32_t v = lloc_f32i_div(lloc_f32i_from_i64(raw), lloc_f32i_from_i64(10000));
        assert_int_equal(v, prv_u((float)raw / 10000.0f));
        bad += prv_check1(v);
    }
    for (uint32_t i = 0; i < 200000u; ++i) {
        const uint64_t r = prv_next();
        const float k = floorf(ldexpf((float)(r & 0xFFFFFFu), (int)((r >> 24) % 110u) - 23));
        const uint32_t c = prv_u(6.28318548f * k) + (uint32_t)((r >> 40) % 33u) - 16u;
        bad += prv_check1(c);
        bad += prv_check1(c | 0x80000000u);
    }
    assert_int_equal(bad, 0);
}

static void test_compare_as_float(void **state)
{
    (void)state;
    unsigned bad = 0u;
    for (uint32_t i = 0; i < N_RANDOM + N_SPECIAL * N_SPECIAL; ++i) {
        uint32_t a;
        uint32_t b;
        if (i < N_SPECIAL * N_SPECIAL) {
            a = k_special[i / N_SPECIAL];
            b = k_special[i % N_SPECIAL];
        } else {
            a = prv_shaped();
            b = (i & 1u) != 0u ? prv_near(a) : (uint32_t)prv_next();
        }
        const float x = prv_f(a);
        const float y = prv_f(b);
        bad += lloc_f32i_lt(a, b) != (x < y) ? 1u : 0u;
        bad += lloc_f32i_le(a, b) != (x <= y) ? 1u : 0u;
        bad += lloc_f32i_eq(a, b) != (x == y) ? 1u : 0u;
        bad += lloc_f32i_finite(a) != (isfinite(x) != 0) ? 1u : 0u;
    }
    assert_int_equal(bad, 0);
}

static void test_from_i64_as_float(void **state)
{
    (void)state;
    unsigned bad = 0u;
    const int64_t ends[] = {0, 1, -1, INT32_MAX, INT32_MIN, (int64_t)UINT32_MAX, 16777216, 16777217,
                            -16777217, 16777219, INT64_MAX, INT64_MIN, (int64_t)1 << 62};
    for (size_t i = 0; i < sizeof ends / sizeof ends[0]; ++i) {
        bad += lloc_f32i_from_i64(ends[i]) != prv_u((float)ends[i]) ? 1u : 0u;
    }
    for (uint32_t i = 0; i < N_RANDOM; ++i) {
        const uint64_t r = prv_next();
        const int64_t v = (int64_t)(r >> (r & 63u)) * ((r & 64u) != 0u ? -1 : 1);
        bad += lloc_f32i_from_i64(v) != prv_u((float)v) ? 1u : 0u;
        bad += lloc_f32i_from_i64((int32_t)r) != prv_u((float)(int32_t)r) ? 1u : 0u;
    }
    assert_int_equal(bad, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_add_as_float),
        cmocka_unit_test(test_mul_as_float),
        cmocka_unit_test(test_div_as_float),
        cmocka_unit_test(test_unary_as_float),
        cmocka_unit_test(test_wrap_pi_on_the_codec_angles),
        cmocka_unit_test(test_compare_as_float),
        cmocka_unit_test(test_from_i64_as_float),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
