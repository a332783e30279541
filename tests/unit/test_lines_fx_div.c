/* lines_fx.c's division by a shared reciprocal (prv_div_recip, prv_recip62) against the division
 * it replaces (prv_div_round) and the compiler's 128-bit integers, and prv_norm2 on 32-bit words
 * against its definition on __int128; the file is included so that its static helpers are seen. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "../../firmware/core/src/lines_fx.c"

__extension__ typedef __int128 i128;
__extension__ typedef unsigned __int128 u128;

static uint64_t prv_rng(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

/* round(u 2^30 / len) half away from zero, on __int128 */
static int64_t ref_q30(int32_t u, uint32_t len)
{
    const i128 a = u < 0 ? -(i128)u : (i128)u;
    const i128 q = ((a << 30) + (i128)(len / 2u)) / (i128)len;
    return (int64_t)(u < 0 ? -q : q);
}

static void check_q30(int32_t u, uint32_t len)
{
    const uint32_t r = prv_recip62(len);
    assert_true((uint64_t)r == (((uint64_t)1u << 62) - 1u) / len);
    const int64_t got = prv_div_recip(u, len, r);
    assert_true(got == ref_q30(u, len));
    assert_true(got == prv_div_round((int64_t)u * LLOC_Q30_ONE, len));
}

static void test_div_recip_edges(void **state)
{
    (void)state;
    const uint32_t lens[] = {1073741824u, 1073741825u, 1518500249u, 2147483647u, 2147483648u,
                             3037000499u, 4294967294u, 4294967295u};
    const int32_t us[] = {0, 1, -1, 2, 536870912, -536870912, 1073741823, 1073741824, -1073741824,
                          2147483647, -2147483647, INT32_MIN};
    for (size_t i = 0; i < sizeof lens / sizeof lens[0]; ++i) {
        for (size_t j = 0; j < sizeof us / sizeof us[0]; ++j) {
            check_q30(us[j], lens[i]);
            /* the rounding's ties and their neighbours: u 2^30 = (k + 1/2) len +- 1 where it is an integer */
            check_q30((int32_t)((int64_t)us[j] / 2), lens[i] | 1u);
        }
    }
}

static void test_div_recip_random(void **state)
{
    (void)state;
    uint64_t s = 0x9E3779B97F4A7C15u;
    for (int i = 0; i < 2000000; ++i) {
        const uint64_t x = prv_rng(&s);
        const uint32_t len = (uint32_t)(1073741824u + (uint32_t)(x % 3221225472u));  /* [2^30, 2^32) */
        int32_t u = (int32_t)(uint32_t)(x >> 32);
        if (u == INT32_MIN) {
            u = 0;
        }
        check_q30(u, len);
    }
    /* prv_unit's own inputs: the larger component in [2^30, 2^31), len their root */
    for (int i = 0; i < 1000000; ++i) {
        const uint64_t x = prv_rng(&s);
        int32_t u = (int32_t)(1073741824u + (uint32_t)(x & 0x3FFFFFFFu));
        int32_t v = (int32_t)(uint32_t)(x >> 33);
        u = (x & 1u) != 0u ? -u : u;
        v = (x & 2u) != 0u ? -v : v;
        int64_t ux;
        int64_t uy;
        const uint32_t len = prv_unit(u, v, &ux, &uy);
        assert_true(ux == prv_div_round((int64_t)u * LLOC_Q30_ONE, len));
        assert_true(uy == prv_div_round((int64_t)v * LLOC_Q30_ONE, len));
    }
}

/* prv_norm2's definition on __int128: the larger magnitude to 31 bits, each rounded on its
 * magnitude, held to INT32_MAX */
static void ref_norm2(i128 a, i128 b, int32_t *o, int32_t *sh, bool *ok)
{
    const u128 m[2] = {a < 0 ? (u128)(-a) : (u128)a,
                                    b < 0 ? (u128)(-b) : (u128)b};
    const u128 any = m[0] | m[1];
    unsigned bl = 0;
    while (bl < 128u && (any >> bl) != 0u) {
        bl++;
    }
    *ok = bl != 0u;
    for (int i = 0; i < 2; ++i) {
        const u128 t = bl > 31u ? ((m[i] >> (bl - 32u)) + 1u) >> 1 : m[i] << (31u - bl);
        const int32_t r = (int32_t)(t > (u128)INT32_MAX ? (u128)INT32_MAX : t);
        o[i] = (i == 0 ? a : b) < 0 ? -r : r;
    }
    *sh = (int32_t)bl - 31;
}

static lloc_fx_i128_t to_fx(i128 v)
{
    const u128 u = (u128)v;
    return lloc_fx_i128_make((uint64_t)(u >> 64), (uint64_t)u);
}

static void check_norm2(i128 a, i128 b)
{
    const lloc_fx_i128_t v[2] = {to_fx(a), to_fx(b)};
    int32_t o[2] = {0, 0};
    int32_t sh = 0;
    int32_t ro[2];
    int32_t rsh;
    bool rok;
    ref_norm2(a, b, ro, &rsh, &rok);
    const bool ok = prv_norm2(v, o, &sh);
    assert_true(ok == rok);
    if (ok) {
        assert_int_equal(o[0], ro[0]);
        assert_int_equal(o[1], ro[1]);
        assert_int_equal(sh, rsh);
    }
}

static void test_norm2_matches_int128(void **state)
{
    (void)state;
    check_norm2(0, 0);
    check_norm2(1, 0);
    check_norm2(0, -1);
    uint64_t s = 0xD1B54A32D192ED03u;
    for (unsigned bits = 1; bits <= 126u; ++bits) {
        for (int i = 0; i < 4000; ++i) {
            const u128 x = ((u128)prv_rng(&s) << 64) | prv_rng(&s);
            const u128 y = ((u128)prv_rng(&s) << 64) | prv_rng(&s);
            const u128 mask = (((u128)1u) << bits) - 1u;
            /* the second of a random length at most bits, sometimes all ones below bits (rounds to 2^31) */
            i128 a = (i128)(x & mask);
            i128 b = (i128)((i & 7) == 0 ? mask : (y & mask) >> (prv_rng(&s) % (bits + 1u)));
            a = (prv_rng(&s) & 1u) != 0u ? -a : a;
            b = (prv_rng(&s) & 1u) != 0u ? -b : b;
            check_norm2(a, b);
            check_norm2(b, a);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_div_recip_edges),
        cmocka_unit_test(test_div_recip_random),
        cmocka_unit_test(test_norm2_matches_int128),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
