/* lines_fx.c's divisions against the compiler's 128-bit arithmetic, in one program that includes
 * lines_fx.c to reach its file-local helpers (the library's copy is then not linked: nothing else
 * this program uses refers to it):
 *   - prv_div_round: round(num / den) half away from zero, for the divisors of whole Q14 units that
 *     it divides by their 16-bit (or wider) quotient r = den / 2^14 (a scan's range r 2^14), for the
 *     other divisors (counts, roots), and for dividends at the ties, at the extremes (|num| up to
 *     2^63 - den - 1) and at random (branch fxspd3a);
 *   - prv_norm2 on 32-bit words against its definition on __int128 (branch fxspd3b);
 *   - the normalisation by an inverse root without division (prv_rsqrt, prv_unit) against long
 *     double: z's relative error, each component's and the direction's (branch fx5d);
 *   - the refit's word products (prv_moments: n S2 - S1 S1') and prv_dot_mean's division by n on
 *     16-bit digits against __int128, across their input bounds (branch fx5b).
 */
#include "test_util.h"

#include <math.h>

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

/* prv_rsqrt against long double: within 2^-30.4 of 2^63 / sqrt(sn), relative, and below 2^32 */
static void check_rsqrt(uint64_t sn)
{
    const uint32_t z = prv_rsqrt(sn);
    const long double ref = 9223372036854775808.0L / sqrtl((long double)sn);
    const long double rel = fabsl((long double)z / ref - 1.0L);
    if (!(rel <= 0x1.86p-31L)) {  /* 2^-30.4 */
        print_error("prv_rsqrt(%llu) = %u, relative error %Lg\n", (unsigned long long)sn, z, rel);
    }
    assert_true(rel <= 0x1.86p-31L);
}

static void test_rsqrt_bounds(void **state)
{
    (void)state;
    /* the ends, the seed's interval edges and their neighbours */
    check_rsqrt((uint64_t)1u << 62);
    check_rsqrt(((uint64_t)1u << 62) + 1u);
    check_rsqrt(UINT64_MAX);
    for (uint64_t k = 8u; k <= 32u; ++k) {
        const uint64_t e = k << 59;
        if (k > 8u) {
            check_rsqrt(e - 1u);
        }
        if (k < 32u) {
            check_rsqrt(e);
            check_rsqrt(e + 0xFFFFFFFFu);
        }
    }
    lloc_rng_t s;
    lloc_rng_seed(&s, 0x5EEDF00Du);
    for (int i = 0; i < 2000000; ++i) {
        check_rsqrt(lloc_rng_u64(&s) | ((uint64_t)1u << 62));
    }
}

/* prv_unit: each component within 1.3 of round's exact value u 2^30 / |(u, v)|, the direction
 * within 2^-30.5 rad (the cross product with (u, v)) */
static void check_unit(int32_t u, int32_t v)
{
    int32_t ux;
    int32_t uy;
    prv_unit(u, v, &ux, &uy);
    const long double len = sqrtl((long double)u * u + (long double)v * v);
    const long double ex = (long double)u * 1073741824.0L / len;
    const long double ey = (long double)v * 1073741824.0L / len;
    const long double ang = fabsl((long double)ux * v - (long double)uy * u) /
                            (len * sqrtl((long double)ux * ux + (long double)uy * uy));
    if (!(fabsl((long double)ux - ex) <= 1.3L && fabsl((long double)uy - ey) <= 1.3L && ang <= 0x1.6b8p-31L)) {
        print_error("prv_unit(%d, %d) = (%lld, %lld), exact (%.3Lf, %.3Lf), angle %Lg\n", u, v, (long long)ux,
                    (long long)uy, ex, ey, ang);
    }
    assert_true(fabsl((long double)ux - ex) <= 1.3L);
    assert_true(fabsl((long double)uy - ey) <= 1.3L);
    assert_true(ang <= 0x1.6b8p-31L);  /* 2^-30.5 (1 + 2^-9): the roundings, 0.5 each, over a length of 2^30 (1 +- 2^-30.4) */
}

static void test_unit_edges(void **state)
{
    (void)state;
    const int32_t big[] = {1073741824, 1073741825, 1518500249, 1518500250, 2147483646, INT32_MAX};
    const int32_t small[] = {0, 1, 2, 536870912, 1073741823, 1073741824, 1518500249, 2147483646, INT32_MAX};
    for (size_t i = 0; i < sizeof big / sizeof big[0]; ++i) {
        for (size_t j = 0; j < sizeof small / sizeof small[0]; ++j) {
            if (small[j] > big[i]) {
                continue;
            }
            for (int sg = 0; sg < 4; ++sg) {
                const int32_t a = (sg & 1) != 0 ? -big[i] : big[i];
                const int32_t b = (sg & 2) != 0 ? -small[j] : small[j];
                check_unit(a, b);
                check_unit(b, a);
            }
        }
    }
}

static void test_unit_random(void **state)
{
    (void)state;
    lloc_rng_t s;
    lloc_rng_seed(&s, 0x9E3779B97F4A7C15u);
    /* prv_unit's inputs: the larger component in [2^30, 2^31) */
    for (int i = 0; i < 2000000; ++i) {
        const uint64_t x = lloc_rng_u64(&s);
        int32_t u = (int32_t)(1073741824u + (uint32_t)(x & 0x3FFFFFFFu));
        int32_t v = (int32_t)((uint32_t)(x >> 33) % ((uint32_t)u + 1u));
        u = (x & 1u) != 0u ? -u : u;
        v = (x & 2u) != 0u ? -v : v;
        if ((x & 4u) != 0u) {
            check_unit(v, u);
        } else {
            check_unit(u, v);
        }
    }
}

/* prv_norm2's definition on __int128: the larger magnitude to 31 bits, each rounded on its
 * magnitude, held to INT32_MAX */
static void ref_norm2(t_i128_t a, t_i128_t b, int32_t *o, int32_t *sh, bool *ok)
{
    const t_u128_t m[2] = {a < 0 ? (t_u128_t)(-a) : (t_u128_t)a,
                                    b < 0 ? (t_u128_t)(-b) : (t_u128_t)b};
    const t_u128_t any = m[0] | m[1];
    unsigned bl = 0;
    while (bl < 128u && (any >> bl) != 0u) {
        bl++;
    }
    *ok = bl != 0u;
    for (int i = 0; i < 2; ++i) {
        const t_u128_t t = bl > 31u ? ((m[i] >> (bl - 32u)) + 1u) >> 1 : m[i] << (31u - bl);
        const int32_t r = (int32_t)(t > (t_u128_t)INT32_MAX ? (t_u128_t)INT32_MAX : t);
        o[i] = (i == 0 ? a : b) < 0 ? -r : r;
    }
    *sh = (int32_t)bl - 31;
}

static lloc_fx_i128_t to_fx(t_i128_t v)
{
    const t_u128_t u = (t_u128_t)v;
    return lloc_fx_i128_make((uint64_t)(u >> 64), (uint64_t)u);
}

static void check_norm2(t_i128_t a, t_i128_t b)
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
    lloc_rng_t s;
    lloc_rng_seed(&s, 0xD1B54A32D192ED03u);
    /* the refit's values are below 2^96 (prv_norm2's contract) */
    for (unsigned bits = 1; bits <= 96u; ++bits) {
        for (int i = 0; i < 4000; ++i) {
            const t_u128_t x = ((t_u128_t)lloc_rng_u64(&s) << 64) | lloc_rng_u64(&s);
            const t_u128_t y = ((t_u128_t)lloc_rng_u64(&s) << 64) | lloc_rng_u64(&s);
            const t_u128_t mask = (((t_u128_t)1u) << bits) - 1u;
            /* the second of a random length at most bits, sometimes all ones below bits (rounds to 2^31) */
            t_i128_t a = (t_i128_t)(x & mask);
            t_i128_t b = (t_i128_t)((i & 7) == 0 ? mask : (y & mask) >> (lloc_rng_u64(&s) % (bits + 1u)));
            a = (lloc_rng_u64(&s) & 1u) != 0u ? -a : a;
            b = (lloc_rng_u64(&s) & 1u) != 0u ? -b : b;
            check_norm2(a, b);
            check_norm2(b, a);
        }
    }
}

/* prv_h_above against hn 2^(shift + 46) > tr on __int128 (shifts of -30 .. 66: prv_norm2's range
 * for values below 2^96; the fast path for shift >= 20 included), tr below 2^96 */
static void check_h_above(uint32_t hn, int32_t shift, t_u128_t tr)
{
    const prv_fx_h_t h = {hn, shift};
    const int32_t k = shift + 46;
    const bool ref = k >= 0 ? ((t_u128_t)hn << k) > tr : (t_u128_t)hn > (tr >> -k);
    assert_true(prv_h_above(h, to_fx((t_i128_t)tr)) == ref);
}

static void test_h_above_matches_int128(void **state)
{
    (void)state;
    lloc_rng_t s;
    lloc_rng_seed(&s, 0xA5A5F00DBEEFu);
    const t_u128_t tmax = ((t_u128_t)1u << 96) - 1u;
    for (int32_t shift = -30; shift <= 66; ++shift) {
        for (int i = 0; i < 20000; ++i) {
            const uint32_t hn = 1073741824u + (uint32_t)(lloc_rng_u64(&s) % 1963225676u);  /* [2^30, 2^31.5) */
            const int32_t k = shift + 46;
            /* tr near hn 2^k (the decision's edge) or anywhere below 2^96 */
            t_u128_t tr = ((t_u128_t)lloc_rng_u64(&s) << 64 | lloc_rng_u64(&s)) & tmax;
            if ((i & 1) == 0 && k < 66) {
                const t_u128_t e = (t_u128_t)hn << k;
                tr = e + (t_u128_t)(lloc_rng_u64(&s) % 5u) - 2u;
            }
            check_h_above(hn, shift, tr & tmax);
        }
    }
    check_h_above(1073741824u, 20, tmax);  /* the fast path's edge: 2^96 > tr */
}

static t_i128_t from_fx(lloc_fx_i128_t v) { return (t_i128_t)(((t_u128_t)v.hi << 64) | v.lo); }

/* a random int64 of magnitude below 2^bits (either sign; sometimes the bound itself less one) */
static int64_t t_rand_bits(lloc_rng_t *s, unsigned bits, int i)
{
    const uint64_t m = ((uint64_t)1u << bits) - 1u;
    const uint64_t a = (i & 7) == 0 ? m : (lloc_rng_u64(s) & m) >> (lloc_rng_u64(s) % (bits + 1u));
    return (lloc_rng_u64(s) & 1u) != 0u ? -(int64_t)a : (int64_t)a;
}

/* prv_moments (inline 32 x 32-bit word products) equals n S2 - S1 S1' on __int128 for n < 2^16,
 * |S1| < 2^40, |S2| < 2^70 */
static void test_moments_match_int128(void **state)
{
    (void)state;
    lloc_rng_t s;
    lloc_rng_seed(&s, 0x5EED5B0Bu);
    for (int i = 0; i < 200000; ++i) {
        prv_fx_sums_t sm;
        sm.n = 1u + (uint32_t)(lloc_rng_u64(&s) % 65000u);
        t_i128_t s2[3];
        for (unsigned k = 0; k < 2u; ++k) {
            sm.s1[k] = t_rand_bits(&s, 40u, i + (int)k);
        }
        for (unsigned k = 0; k < 3u; ++k) {
            const t_i128_t hi = (t_i128_t)t_rand_bits(&s, 6u, i + (int)k);
            s2[k] = hi * ((t_i128_t)1 << 64) + (t_i128_t)lloc_rng_u64(&s);  /* |.| < 2^70 */
            sm.s2[k] = to_fx(s2[k]);
        }
        prv_fx_mom_t m;
        prv_moments(&sm, &m);
        for (unsigned k = 0; k < 3u; ++k) {
            const t_i128_t want = (t_i128_t)sm.n * s2[k] - (t_i128_t)sm.s1[k >> 1] * sm.s1[(k + 1u) >> 1];
            assert_true(from_fx(m.m[k]) == want);
        }
    }
}

static void check_dot_mean(int32_t ax, int32_t ay, int64_t sx, int64_t sy, uint32_t n)
{
    prv_fx_sums_t sm;
    const lloc_fx_point_t o = {0, 0};  /* the origin the fixed sums do not use */
    prv_sums_reset(&sm, o);
    sm.n = n;
    sm.s1[0] = sx;
    sm.s1[1] = sy;
    const t_i128_t d = (t_i128_t)ax * sx + (t_i128_t)ay * sy;
    const t_u128_t a = d < 0 ? (t_u128_t)(-d) : (t_u128_t)d;
    const t_u128_t q = (2u * a + n) / (2u * (t_u128_t)n);  /* round half away from zero */
    const int64_t want = d < 0 ? -(int64_t)q : (int64_t)q;
    const int64_t got = prv_dot_mean(ax, ay, &sm);
    if (got != want) {
        print_error("prv_dot_mean(%d, %d, %lld, %lld, %u) = %lld, want %lld\n", ax, ay, (long long)sx, (long long)sy, n,
                    (long long)got, (long long)want);
    }
    assert_true(got == want);
}

/* prv_dot_mean equals round((a . S) / n) on __int128 for |a_i| <= 2^30 + 1, n < 2^16 and sums of
 * n int32 coordinates (|S_i| <= n 2^31): the extremes, the ties (a . S = k n + n / 2) and random */
static void test_dot_mean_matches_int128(void **state)
{
    (void)state;
    const int32_t amax = (1 << 30) + 1;
    const uint32_t ns[] = {1u, 2u, 3u, 7u, 361u, 722u, 65000u};
    for (size_t j = 0; j < sizeof ns / sizeof ns[0]; ++j) {
        const int64_t smax = (int64_t)ns[j] * INT32_MAX;
        const int64_t smin = (int64_t)ns[j] * INT32_MIN;
        check_dot_mean(amax, amax, smax, smax, ns[j]);
        check_dot_mean(-amax, amax, smax, smin, ns[j]);
        check_dot_mean(amax, -amax, smin, smin, ns[j]);
        check_dot_mean(0, amax, 0, smin, ns[j]);
        check_dot_mean(1, 0, (int64_t)ns[j] / 2, 0, ns[j]);  /* a tie when n is odd: 1/2 up */
        check_dot_mean(-1, 0, (int64_t)ns[j] / 2, 0, ns[j]);
        check_dot_mean(0, 0, smax, smax, ns[j]);
    }
    lloc_rng_t s;
    lloc_rng_seed(&s, 0xF5B0B5EEDu);
    for (int i = 0; i < 300000; ++i) {
        const uint32_t n = 1u + (uint32_t)(lloc_rng_u64(&s) % 65000u);
        const int32_t ax = (int32_t)(lloc_rng_u64(&s) % (2u * (uint32_t)amax + 1u)) - amax;
        const int32_t ay = (int32_t)(lloc_rng_u64(&s) % (2u * (uint32_t)amax + 1u)) - amax;
        const uint64_t span = 2u * (uint64_t)n * (uint64_t)INT32_MAX;
        const int64_t sx = (int64_t)(lloc_rng_u64(&s) % span) - (int64_t)n * INT32_MAX;
        const int64_t sy = (int64_t)(lloc_rng_u64(&s) % span) - (int64_t)n * INT32_MAX;
        check_dot_mean(ax, ay, sx >> ((unsigned)i % 32u), sy >> ((unsigned)(i / 32) % 32u), n);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_div_round_range_divisors),
        cmocka_unit_test(test_div_round_other_divisors),
        cmocka_unit_test(test_rsqrt_bounds),
        cmocka_unit_test(test_unit_edges),
        cmocka_unit_test(test_unit_random),
        cmocka_unit_test(test_norm2_matches_int128),
        cmocka_unit_test(test_h_above_matches_int128),
        cmocka_unit_test(test_moments_match_int128),
        cmocka_unit_test(test_dot_mean_matches_int128),
    };
    return cmocka_run_group_tests_name("lines_fx_div", tests, NULL, NULL);
}
