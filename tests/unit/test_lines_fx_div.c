/* The fixed-point extractor's rounded division (lines_fx.c's prv_div_round) against the
 * compiler's 128-bit arithmetic: round(num / den) half away from zero, for the divisors of whole
 * Q14 units that it divides by their 16-bit (or wider) quotient r = den / 2^14 (a scan's range
 * r 2^14), for the other divisors (counts, roots), and for dividends at the ties, at the extremes
 * (|num| up to 2^63 - den - 1) and at random.
 *
 * lines_fx.c is compiled into this program to reach its file-local helper; the library's copy is
 * then not linked (nothing else this program uses refers to it). */
#include "test_util.h"

#include "../../firmware/core/src/lines_fx.c"

__extension__ typedef __int128 t_i128_t;
__extension__ typedef unsigned __int128 t_u128_t;

/* round(num / den), half away from zero, exactly: floor((2 |num| + den) / (2 den)) */
static int64_t t_ref(int64_t num, uint32_t den)
{
    const t_u128_t a = num < 0 ? (t_u128_t)(-(t_i128_t)num) : (t_u128_t)num;
    const t_u128_t q = (2u * a + den) / (2u * (t_u128_t)den);
    return num < 0 ? -(int64_t)q : (int64_t)q;
}

static void t_check(int64_t num, uint32_t den)
{
    const int64_t got = prv_div_round(num, den);
    const int64_t want = t_ref(num, den);
    if (got != want) {
        print_error("prv_div_round(%lld, %u) = %lld, want %lld\n", (long long)num, den, (long long)got, (long long)want);
    }
    assert_true(got == want);
}

/* every kind of dividend for one divisor: 0, +-1, around the ties k den +- den / 2, the extremes,
 * random ones below the bound */
static void t_dividends(uint32_t den, lloc_rng_t *rng)
{
    const int64_t lim = INT64_MAX - (int64_t)den;  /* |num| < 2^63 - den */
    static const int64_t ks[] = {0, 1, 2, 3, 7, 1000, 65535, 1 << 30, (int64_t)1 << 40};
    t_check(0, den);
    for (int sg = -1; sg <= 1; sg += 2) {
        t_check(sg, den);
        t_check(sg * (lim - 1), den);
        t_check(sg * (lim - (int64_t)den / 2), den);
        for (size_t i = 0; i < sizeof ks / sizeof ks[0]; ++i) {
            const t_i128_t c = (t_i128_t)ks[i] * den + den / 2u;  /* a tie for an even den */
            for (int d = -2; d <= 2; ++d) {
                const t_i128_t v = c + d;
                if (v >= 0 && v < (t_i128_t)lim) {
                    t_check(sg * (int64_t)v, den);
                }
            }
        }
        for (int j = 0; j < 2000; ++j) {
            const int64_t v = (int64_t)(lloc_rng_u64(rng) >> (1u + (unsigned)(j % 40)));
            if (v < lim) {
                t_check(sg * v, den);
            }
        }
    }
}

static void test_div_round_range_divisors(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 16u);
    /* r 2^14: the 16-bit r of every scan range, and wider r (a multiple of 2^14 that is no range) */
    static const uint32_t rs[] = {1u, 2u, 3u, 5u, 200u, 4096u, 8191u, 32768u, 65534u, 65535u, 65536u, 65537u, 131071u, 262143u};
    for (size_t i = 0; i < sizeof rs / sizeof rs[0]; ++i) {
        t_dividends(rs[i] << 14, &rng);
    }
    for (int j = 0; j < 200; ++j) {
        t_dividends((uint32_t)(1u + lloc_rng_u64(&rng) % 65535u) << 14, &rng);
    }
}

static void test_div_round_other_divisors(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 17u);
    /* counts, the low bits of a Q14 range off by one, roots of 2^29 .. 2^32 */
    static const uint32_t ds[] = {1u, 2u, 3u, 722u, 16383u, 16385u, 32767u, 49153u, 65535u, 65536u, 65537u,
                                  (1u << 14) - 1u, (65535u << 14) + 1u, (65535u << 14) - 1u, 1u << 29, (1u << 30) + 12345u,
                                  0x80000000u, 0xFFFFFFFFu};
    for (size_t i = 0; i < sizeof ds / sizeof ds[0]; ++i) {
        t_dividends(ds[i], &rng);
    }
    for (int j = 0; j < 200; ++j) {
        t_dividends((uint32_t)(1u + lloc_rng_u64(&rng) % 0xFFFFFFFFu), &rng);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_div_round_range_divisors),
        cmocka_unit_test(test_div_round_other_divisors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
