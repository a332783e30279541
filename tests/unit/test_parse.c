/* The decimal parser (drivers/parse.c) against the C library's: glibc's strtof/strtod/strtoll
 * round correctly, so every real must come out bit for bit the same. A table of edge cases, every
 * bad input, then deterministic pseudo-random sweeps: floats and doubles printed the ways the
 * project prints them (%.9g, %.17g, the shortest text that reads back, as the host tool shows a
 * parameter), every precision, the exact midpoints between neighbours (ties to even) and texts a
 * hair above and below them, digit strings longer than the parser keeps. */
#include "test_util.h"

#include <errno.h>
#include <float.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/parse.h"

/* xorshift64: the sweeps are the same on every run (the seed is printed with a failure) */
static uint64_t prv_rng = 0x2545F4914F6CDD1Dull;
static uint64_t prv_next(void)
{
    prv_rng ^= prv_rng << 13;
    prv_rng ^= prv_rng >> 7;
    prv_rng ^= prv_rng << 17;
    return prv_rng;
}

static uint32_t prv_bits32(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

static uint64_t prv_bits64(double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    return b;
}

static float prv_float(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static double prv_double(uint64_t b)
{
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

static long prv_checked32, prv_checked64;

/* What strtof makes of text, as a parse result: LLOC_ERR_RANGE where it overflows to infinity
 * or a nonzero text underflows to zero (glibc sets ERANGE for both). */
static lloc_status_t prv_libc32(const char *text, float *want)
{
    char *end = NULL;
    errno = 0;
    *want = strtof(text, &end);
    if (end == text || *end != '\0') {
        return LLOC_ERR_FORMAT;
    }
    if (isinf(*want) || (*want == 0.0f && errno == ERANGE)) {
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

static lloc_status_t prv_libc64(const char *text, double *want)
{
    char *end = NULL;
    errno = 0;
    *want = strtod(text, &end);
    if (end == text || *end != '\0') {
        return LLOC_ERR_FORMAT;
    }
    if (isinf(*want) || (*want == 0.0 && errno == ERANGE)) {
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

/* text: lloc_parse_f32 agrees with strtof (a finite decimal text, so nan/inf never come here) */
static void prv_same32(const char *text)
{
    float want = 0.0f;
    const lloc_status_t want_st = prv_libc32(text, &want);
    float got = -1.0f;
    const lloc_status_t st = lloc_parse_f32(text, &got);
    if (st != want_st || (st == LLOC_OK && prv_bits32(got) != prv_bits32(want))) {
        print_message("# f32 \"%.200s\": got %d %a, strtof %d %a\n", text, (int)st, (double)got, (int)want_st,
                      (double)want);
        fail();
    }
    prv_checked32++;
}

static void prv_same64(const char *text)
{
    double want = 0.0;
    const lloc_status_t want_st = prv_libc64(text, &want);
    double got = -1.0;
    const lloc_status_t st = lloc_parse_f64(text, &got);
    if (st != want_st || (st == LLOC_OK && prv_bits64(got) != prv_bits64(want))) {
        print_message("# f64 \"%.200s\": got %d %a, strtod %d %a\n", text, (int)st, got, (int)want_st, want);
        fail();
    }
    prv_checked64++;
}

static void prv_same(const char *text)
{
    prv_same32(text);
    prv_same64(text);
}

/* ---- the table ---------------------------------------------------------------------------- */

static void test_real_edge_cases(void **state)
{
    (void)state;
    static const char *const rows[] = {
        /* forms */
        "0", "-0", "+0", "0.0", "000", ".0", "0.", "0e0", "0e-999999", "0e+999999999999", "-0.000e5",
        "1", "-1", "+1", "1.", ".5", "-.5", "5.e1", "1e0", "1E0", "1e+0", "1e-0", "1e0005", "00001.2500",
        "0.1", "0.2", "0.3", "0.6", "1.5", "2.5", "1e-06", "1e-6", "500000", "500000.0", "3.14159265358979",
        "123456789", "1234567890123456789012345678901234567890", "0.000000000000000000000000000001",
        /* float boundaries */
        "3.4028235e38", "3.40282347e+38", "3.4028234663852886e38", "3.4028235677973365e38",
        "3.4028235677973366e38", "3.4028235677973367e38", "3.5e38", "1e38", "9.99e38", "1e39", "-1e39",
        "1.17549435e-38", "1.1754942e-38", "1.17549421e-38", "1.4e-45", "1.401298464324817e-45",
        "7.006492321624085e-46", "7.006492321624086e-46", "7.0064923216240854e-46", "7e-46", "1e-46",
        "2.1e-45", "2.10194769648722e-45", "1e-40", "-1e-40", "1e-45", "1e-50", "-1e-50",
        "16777216", "16777217", "16777218", "16777219", "33554434", "33554435", "8388608.5", "8388609.5",
        "0.50000002980232238769531250", "0.5000000298023223876953125000000000000000000000000000000001",
        "0.500000029802322387695312499999999999999999999999999999999",
        /* double boundaries */
        "1.7976931348623157e308", "1.7976931348623158e308", "1.797693134862315807937289714053e308",
        "1.7976931348623159e308", "1e309", "2.2250738585072014e-308", "2.2250738585072011e-308",
        "4.9406564584124654e-324", "4.9e-324", "5e-324", "2.4703282292062327e-324",
        "2.4703282292062328e-324", "1e-324", "1e-400", "9007199254740993", "9007199254740995",
        "18014398509481985", "0.1000000000000000055511151231257827021181583404541015625",
        "0.10000000000000000555111512312578270211815834045410156250000000000000000000000000001",
        /* exponents beyond any range, with and without digits that matter */
        "1e999999999999999999", "1e-999999999999999999", "-1e999999", "0.0000000000000000000000001e25",
        "100000000000000000000000000000000000000000e-41",
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        prv_same(rows[i]);
    }
    /* the statuses spelled out for the ones the table above only compares */
    float f = 0.0f;
    assert_int_equal(lloc_parse_f32("3.4028235e38", &f), LLOC_OK);
    assert_true(f == FLT_MAX);
    assert_int_equal(lloc_parse_f32("3.5e38", &f), LLOC_ERR_RANGE);
    assert_int_equal(lloc_parse_f32("-1e39", &f), LLOC_ERR_RANGE);
    assert_int_equal(lloc_parse_f32("1e-50", &f), LLOC_ERR_RANGE);          /* nonzero, rounds to 0 */
    assert_int_equal(lloc_parse_f32("7.006492321624085e-46", &f), LLOC_ERR_RANGE); /* half the least: tie, to 0 */
    assert_int_equal(lloc_parse_f32("7.006492321624086e-46", &f), LLOC_OK);
    assert_true(f == 0x1p-149f);
    assert_int_equal(lloc_parse_f32("0e-999999", &f), LLOC_OK);
    assert_true(f == 0.0f);
    assert_int_equal(lloc_parse_f32("-0", &f), LLOC_OK);
    assert_true(f == 0.0f && signbit(f));
    assert_int_equal(lloc_parse_f32("16777217", &f), LLOC_OK);  /* tie: to the even 2^24 */
    assert_true(f == 16777216.0f);
    double d = 0.0;
    assert_int_equal(lloc_parse_f64("1e309", &d), LLOC_ERR_RANGE);
    assert_int_equal(lloc_parse_f64("1e-400", &d), LLOC_ERR_RANGE);
    assert_int_equal(lloc_parse_f64("4.9e-324", &d), LLOC_OK);
    assert_true(d == 0x1p-1074);
    /* the build's own type */
    lloc_real_t r = 0;
    assert_int_equal(lloc_parse_real("0.25", &r), LLOC_OK);
    assert_true(r == LLOC_R(0.25));
}

/* Every input outside the grammar, and the nonfinite words. */
static void test_real_bad_input(void **state)
{
    (void)state;
    static const struct {
        const char *text;
        lloc_status_t want;
    } rows[] = {
        {"", LLOC_ERR_FORMAT},        {"+", LLOC_ERR_FORMAT},         {"-", LLOC_ERR_FORMAT},
        {".", LLOC_ERR_FORMAT},       {"-.", LLOC_ERR_FORMAT},        {"e5", LLOC_ERR_FORMAT},
        {".e5", LLOC_ERR_FORMAT},     {"1e", LLOC_ERR_FORMAT},        {"1e+", LLOC_ERR_FORMAT},
        {"1e-", LLOC_ERR_FORMAT},     {"1e+-5", LLOC_ERR_FORMAT},     {"1e5.5", LLOC_ERR_FORMAT},
        {"1.2.3", LLOC_ERR_FORMAT},   {"1..2", LLOC_ERR_FORMAT},      {" 1", LLOC_ERR_FORMAT},
        {"1 ", LLOC_ERR_FORMAT},      {"\t1", LLOC_ERR_FORMAT},       {"1\n", LLOC_ERR_FORMAT},
        {"1,5", LLOC_ERR_FORMAT},     {"1_000", LLOC_ERR_FORMAT},     {"0x10", LLOC_ERR_FORMAT},
        {"0x1p3", LLOC_ERR_FORMAT},   {"1f", LLOC_ERR_FORMAT},        {"1.5f", LLOC_ERR_FORMAT},
        {"--1", LLOC_ERR_FORMAT},     {"+-1", LLOC_ERR_FORMAT},       {"abc", LLOC_ERR_FORMAT},
        {"0.5x", LLOC_ERR_FORMAT},    {"1e5x", LLOC_ERR_FORMAT},      {"1ee5", LLOC_ERR_FORMAT},
        {"in", LLOC_ERR_FORMAT},      {"infx", LLOC_ERR_FORMAT},      {"infinit", LLOC_ERR_FORMAT},
        {"infinityy", LLOC_ERR_FORMAT}, {"na", LLOC_ERR_FORMAT},      {"nan(", LLOC_ERR_FORMAT},
        {"nan(1", LLOC_ERR_FORMAT},   {"nan(1))", LLOC_ERR_FORMAT},   {"nan(-)", LLOC_ERR_FORMAT},
        {"nanx", LLOC_ERR_FORMAT},    {" inf", LLOC_ERR_FORMAT},      {"1e99999x", LLOC_ERR_FORMAT},
        {"inf", LLOC_ERR_NONFINITE},  {"-inf", LLOC_ERR_NONFINITE},   {"+INF", LLOC_ERR_NONFINITE},
        {"Infinity", LLOC_ERR_NONFINITE}, {"-INFINITY", LLOC_ERR_NONFINITE}, {"nan", LLOC_ERR_NONFINITE},
        {"NaN", LLOC_ERR_NONFINITE},  {"-nan", LLOC_ERR_NONFINITE},   {"nan()", LLOC_ERR_NONFINITE},
        {"nan(0x7fc)", LLOC_ERR_NONFINITE}, {"NAN(a_1)", LLOC_ERR_NONFINITE},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        float f = 42.0f;
        double d = 42.0;
        const lloc_status_t s32 = lloc_parse_f32(rows[i].text, &f);
        const lloc_status_t s64 = lloc_parse_f64(rows[i].text, &d);
        if (s32 != rows[i].want || s64 != rows[i].want) {
            print_message("# \"%s\": f32 %d, f64 %d, want %d\n", rows[i].text, (int)s32, (int)s64, (int)rows[i].want);
        }
        assert_int_equal(s32, rows[i].want);
        assert_int_equal(s64, rows[i].want);
        assert_true(f == 42.0f && d == 42.0);  /* *out untouched on error */
        /* what the C library says, where it says anything: it reads a prefix, or nonfinite */
        char *end = NULL;
        const double lib = strtod(rows[i].text, &end);
        assert_true(rows[i].want == LLOC_ERR_NONFINITE ? (!isfinite(lib) && *end == '\0')
                                                       : (end == rows[i].text || *end != '\0' ||
                                                          rows[i].text[0] == ' ' || rows[i].text[0] == '\t' ||
                                                          strncmp(rows[i].text, "0x", 2) == 0));
    }
    float f = 0.0f;
    double d = 0.0;
    lloc_real_t r = 0;
    assert_int_equal(lloc_parse_f32(NULL, &f), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_f32("1", NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_f64(NULL, &d), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_f64("1", NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_real(NULL, &r), LLOC_ERR_ARG);
}

/* Texts longer than the digits kept: the dropped ones still decide a tie. */
static void test_real_long_texts(void **state)
{
    (void)state;
    static char buf[4096];
    /* 2^-24 + 1 = the midpoint of 1 and its successor: exactly it ties to 1, a 1 in the 3000th
     * digit makes it round up, and a long run of 9s just below rounds down */
    const char *mid = "1.000000059604644775390625";
    for (int tail = 0; tail < 3; ++tail) {
        size_t n = (size_t)snprintf(buf, sizeof buf, "%s", mid);
        for (; n < 3000u; ++n) {
            buf[n] = '0';
        }
        buf[n++] = tail == 1 ? '1' : '0';
        buf[n] = '\0';
        prv_same(buf);
        float f = 0.0f;
        assert_int_equal(lloc_parse_f32(buf, &f), LLOC_OK);
        assert_true(f == (tail == 1 ? 1.00000012f : 1.0f));
    }
    size_t n = (size_t)snprintf(buf, sizeof buf, "1.0000000596046447753906249");
    for (; n < 3000u; ++n) {
        buf[n] = '9';
    }
    buf[n] = '\0';
    prv_same(buf);
    /* 3000 leading zeros, 3000 integer digits scaled back by the exponent */
    n = 0u;
    buf[n++] = '0';
    buf[n++] = '.';
    for (int i = 0; i < 3000; ++i) {
        buf[n++] = '0';
    }
    (void)snprintf(buf + n, sizeof buf - n, "15e3001");
    prv_same(buf);
    n = 0u;
    for (int i = 0; i < 3000; ++i) {
        buf[n++] = (char)('1' + i % 9);
    }
    (void)snprintf(buf + n, sizeof buf - n, "e-2980");
    prv_same(buf);
    (void)snprintf(buf + n, sizeof buf - n, "e-3030");
    prv_same(buf);
    (void)snprintf(buf + n, sizeof buf - n, "e-3300");
    prv_same(buf);
    /* more integer digits than any range: overflow, not a wrapped count */
    buf[n] = '\0';
    prv_same(buf);
}

/* ---- sweeps ------------------------------------------------------------------------------- */

/* The shortest %.*g text of f that reads back (what the host tool prints for a parameter,
 * Python's repr of the float32: 0.6, 1e-06, 3.4028235e+38). */
static void prv_shortest32(float f, char *buf, size_t cap)
{
    for (int p = 1; p <= 9; ++p) {
        (void)snprintf(buf, cap, "%.*g", p, (double)f);
        if (strtof(buf, NULL) == f) {
            return;
        }
    }
}

/* A float's midpoint with its successor (exact in double: 25 bits), printed exactly, and the
 * same text a hair above (a 1 after 60 more zeros) and below (the last digit 1 less, then 9s). */
static void prv_midpoints32(float f)
{
    const float g = nextafterf(f, INFINITY);
    if (!isfinite(g)) {
        return;
    }
    char buf[400], alt[600];
    (void)snprintf(buf, sizeof buf, "%.160e", ((double)f + (double)g) / 2.0);
    prv_same32(buf);
    char *e = strchr(buf, 'e');
    assert_non_null(e);
    const size_t head = (size_t)(e - buf);
    (void)snprintf(alt, sizeof alt, "%.*s%060d1%s", (int)head, buf, 0, e);
    prv_same32(alt);
    /* below: strip trailing zeros of the mantissa, decrement its last digit, append 9s */
    size_t last = head;
    while (last > 0u && buf[last - 1u] == '0') {
        last--;
    }
    if (last > 0u && buf[last - 1u] >= '1' && buf[last - 1u] <= '9') {
        memcpy(alt, buf, last);
        alt[last - 1u] = (char)(alt[last - 1u] - 1);
        (void)snprintf(alt + last, sizeof alt - last, "99999999999999999999%s", e);
        prv_same32(alt);
    }
}

static void prv_one_float(float f)
{
    char buf[64];
    (void)snprintf(buf, sizeof buf, "%.9g", (double)f);
    prv_same32(buf);
    float back = 0.0f;
    assert_int_equal(lloc_parse_f32(buf, &back), LLOC_OK);  /* %.9g reads back exactly */
    assert_true(prv_bits32(back) == prv_bits32(f));
    prv_shortest32(f, buf, sizeof buf);
    assert_int_equal(lloc_parse_f32(buf, &back), LLOC_OK);  /* so does the shortest text */
    assert_true(prv_bits32(back) == prv_bits32(f));
    (void)snprintf(buf, sizeof buf, "%.*e", (int)(prv_next() % 12u), (double)f);
    prv_same32(buf);
    (void)snprintf(buf, sizeof buf, "%.*f", (int)(prv_next() % 8u), (double)f);
    prv_same32(buf);
}

static void test_float_sweep(void **state)
{
    (void)state;
    /* every binade: its first, second, middle and last float, and a random one */
    for (uint32_t e = 0u; e < 255u; ++e) {
        const uint32_t base = e << 23;
        const uint32_t m[5] = {0u, 1u, 0x400000u, 0x7FFFFFu, (uint32_t)(prv_next() & 0x7FFFFFu)};
        for (int k = 0; k < 5; ++k) {
            for (uint32_t s = 0u; s < 2u; ++s) {
                const float f = prv_float(base | m[k] | (s << 31));
                prv_one_float(f);
                prv_midpoints32(f);
            }
        }
    }
    /* random bit patterns (all magnitudes alike) and random values of parameter magnitudes */
    for (int i = 0; i < 40000; ++i) {
        const float f = prv_float((uint32_t)prv_next());
        if (isfinite(f)) {
            prv_one_float(f);
            prv_midpoints32(f);
        }
        const float p = (float)((double)(prv_next() >> 11) * 0x1p-53 * pow(10.0, (double)(prv_next() % 16u) - 8.0));
        prv_one_float(p);
    }
    /* short decimals as people type them: up to 8 digits, a point anywhere, an exponent */
    char buf[64];
    for (int i = 0; i < 40000; ++i) {
        const unsigned nd = 1u + (unsigned)(prv_next() % 8u);
        size_t n = 0u;
        const unsigned point = (unsigned)(prv_next() % (nd + 1u));
        for (unsigned k = 0u; k < nd; ++k) {
            if (k == point) {
                buf[n++] = '.';
            }
            buf[n++] = (char)('0' + prv_next() % 10u);
        }
        if (prv_next() % 2u != 0u) {
            n += (size_t)snprintf(buf + n, sizeof buf - n, "e%d", (int)(prv_next() % 90u) - 45);
        }
        buf[n] = '\0';
        prv_same(buf);
    }
    print_message("# %ld float texts compared with strtof\n", prv_checked32);
}

static void prv_one_double(double d)
{
    char buf[64];
    (void)snprintf(buf, sizeof buf, "%.17g", d);
    prv_same64(buf);
    double back = 0.0;
    assert_int_equal(lloc_parse_f64(buf, &back), LLOC_OK);  /* %.17g reads back exactly */
    assert_true(prv_bits64(back) == prv_bits64(d));
    (void)snprintf(buf, sizeof buf, "%.*g", 1 + (int)(prv_next() % 17u), d);
    prv_same64(buf);
    /* a double's midpoint is exact in long double (64-bit mantissa), printed exactly */
    const double g = nextafter(d, INFINITY);
    if (isfinite(g)) {
        static char mid[1200];
        (void)snprintf(mid, sizeof mid, "%.800Le", ((long double)d + (long double)g) / 2.0L);
        prv_same64(mid);
    }
}

static void test_double_sweep(void **state)
{
    (void)state;
    for (uint64_t e = 0u; e < 2047u; e += 1u) {
        const uint64_t base = e << 52;
        const uint64_t m[3] = {0u, 1u, prv_next() & 0xFFFFFFFFFFFFFull};
        for (int k = 0; k < 3; ++k) {
            prv_one_double(prv_double(base | m[k]));
        }
    }
    for (int i = 0; i < 8000; ++i) {
        const double d = prv_double(prv_next());
        if (isfinite(d)) {
            prv_one_double(d);
        }
    }
    print_message("# %ld double texts compared with strtod\n", prv_checked64);
}

/* ---- integers ----------------------------------------------------------------------------- */

static void test_int(void **state)
{
    (void)state;
    static const struct {
        const char *text;
        int64_t min, max;
        lloc_status_t want;
        int64_t value;
    } rows[] = {
        {"0", 0, 10, LLOC_OK, 0},
        {"-0", 0, 10, LLOC_OK, 0},
        {"+7", 0, 10, LLOC_OK, 7},
        {"007", 0, 10, LLOC_OK, 7},
        {"-1", 0, 10, LLOC_ERR_RANGE, 0},
        {"11", 0, 10, LLOC_ERR_RANGE, 0},
        {"-1", -1, 1, LLOC_OK, -1},
        {"2147483647", INT32_MIN, INT32_MAX, LLOC_OK, INT32_MAX},
        {"2147483648", INT32_MIN, INT32_MAX, LLOC_ERR_RANGE, 0},
        {"-2147483648", INT32_MIN, INT32_MAX, LLOC_OK, INT32_MIN},
        {"-2147483649", INT32_MIN, INT32_MAX, LLOC_ERR_RANGE, 0},
        {"4294967295", 0, UINT32_MAX, LLOC_OK, UINT32_MAX},
        {"4294967296", 0, UINT32_MAX, LLOC_ERR_RANGE, 0},
        {"9223372036854775807", INT64_MIN, INT64_MAX, LLOC_OK, INT64_MAX},
        {"-9223372036854775808", INT64_MIN, INT64_MAX, LLOC_OK, INT64_MIN},
        {"9223372036854775808", INT64_MIN, INT64_MAX, LLOC_ERR_RANGE, 0},
        {"-9223372036854775809", INT64_MIN, INT64_MAX, LLOC_ERR_RANGE, 0},
        {"18446744073709551615", INT64_MIN, INT64_MAX, LLOC_ERR_RANGE, 0},
        {"18446744073709551616", INT64_MIN, INT64_MAX, LLOC_ERR_RANGE, 0},
        {"99999999999999999999999999999999", 0, 10, LLOC_ERR_RANGE, 0},
        {"-99999999999999999999999999999999", 0, 10, LLOC_ERR_RANGE, 0},
        {"00000000000000000000000000000000000000001", 0, 10, LLOC_OK, 1},
        {"99999999999999999999999999999999x", 0, 10, LLOC_ERR_FORMAT, 0},
        {"", 0, 10, LLOC_ERR_FORMAT, 0},
        {"+", 0, 10, LLOC_ERR_FORMAT, 0},
        {"-", 0, 10, LLOC_ERR_FORMAT, 0},
        {"--1", 0, 10, LLOC_ERR_FORMAT, 0},
        {" 1", 0, 10, LLOC_ERR_FORMAT, 0},
        {"1 ", 0, 10, LLOC_ERR_FORMAT, 0},
        {"1.5", 0, 10, LLOC_ERR_FORMAT, 0},
        {"1.", 0, 10, LLOC_ERR_FORMAT, 0},
        {"1e3", 0, 10000, LLOC_ERR_FORMAT, 0},
        {"0x10", 0, 100, LLOC_ERR_FORMAT, 0},
        {"inf", 0, 10, LLOC_ERR_FORMAT, 0},
        {"nan", 0, 10, LLOC_ERR_FORMAT, 0},
        {"abc", 0, 10, LLOC_ERR_FORMAT, 0},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        int64_t v = 42;
        const lloc_status_t st = lloc_parse_int(rows[i].text, rows[i].min, rows[i].max, &v);
        if (st != rows[i].want) {
            print_message("# \"%s\": %d, want %d\n", rows[i].text, (int)st, (int)rows[i].want);
        }
        assert_int_equal(st, rows[i].want);
        assert_true(v == (st == LLOC_OK ? rows[i].value : 42));
    }
    int64_t v = 0;
    assert_int_equal(lloc_parse_int(NULL, 0, 1, &v), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_int("1", 0, 1, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_parse_int("1", 2, 1, &v), LLOC_ERR_ARG);
    /* random integers of every length against strtoll */
    char buf[32];
    for (int i = 0; i < 100000; ++i) {
        const int64_t x = (int64_t)(prv_next() >> (prv_next() % 64u)) * ((prv_next() & 1u) != 0u ? -1 : 1);
        (void)snprintf(buf, sizeof buf, "%" PRId64, x);
        assert_int_equal(lloc_parse_int(buf, INT64_MIN, INT64_MAX, &v), LLOC_OK);
        assert_true(v == strtoll(buf, NULL, 10));
        assert_true(v == x);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_real_edge_cases), cmocka_unit_test(test_real_bad_input),
        cmocka_unit_test(test_real_long_texts), cmocka_unit_test(test_float_sweep),
        cmocka_unit_test(test_double_sweep),    cmocka_unit_test(test_int),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
