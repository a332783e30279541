/* Decimal text -> numbers (see lineloc/parse.h).
 *
 * Reals: the digits are kept as a decimal number 0.d1d2... x 10^dp and scaled by powers of two,
 * digit by digit, until the binary exponent and the mantissa bits can be read off; the digits
 * left over decide the rounding. Every step is exact while the digits fit the buffer, and what
 * falls off the end is only ever a "more follows" bit (trunc), so the result is the correctly
 * rounded one. This is the "simple decimal conversion" of Nigel Tao's and Go's strconv (the
 * fallback of their fast paths); a fast path is not worth its tables here: a parameter is read
 * once, at start-up. No floating-point operation is done: the IEEE bits are assembled as
 * integers. */
#include "lineloc/parse.h"

#include <stdbool.h>
#include <string.h>

/* Bits per shift step: a digit times 2^28 plus the carry stays below 10 * 2^28 < 2^32. */
#define PRV_MAX_SHIFT 28u
/* |decimal exponent| is saturated here: far beyond either format's range (1e-330..1e310), and
 * 10 * PRV_DP_LIMIT + 9 fits an int32_t. */
#define PRV_DP_LIMIT 100000

typedef struct {
    uint8_t *d;       /* digit values 0..9, most significant first; d[0] != 0 while nd > 0 */
    uint32_t cap;     /* digits d can hold */
    uint32_t nd;      /* digits in d */
    int32_t dp;       /* value = 0.d[0]d[1]...d[nd-1] x 10^dp */
    bool trunc;       /* nonzero digits were dropped beyond d: the value is a little more */
} prv_dec_t;

typedef struct {
    uint32_t mant_bits; /* stored mantissa bits (23, 52) */
    uint32_t exp_bits;  /* exponent bits (8, 11) */
    int32_t bias;       /* -(the exponent bias): -127, -1023 */
    int32_t exp_inf;    /* the biased exponent of infinity: 2^exp_bits - 1 */
    int32_t dp_max;     /* dp beyond this: at least 10^dp_max, above the largest finite value */
    int32_t dp_min;     /* dp below this: under half the smallest subnormal, rounds to zero */
} prv_fmt_t;

static const prv_fmt_t prv_f32_fmt = {23u, 8u, -127, 255, 39, -46};
static const prv_fmt_t prv_f64_fmt = {52u, 11u, -1023, 2047, 310, -330};

static bool prv_is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static bool prv_is_letter(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
}

/* Past the word at s, in lower or upper case letter by letter (lower and upper spell it alike);
 * NULL when s does not start with it. Stops at the first difference, so it never reads past the
 * text's terminator. */
static const char *prv_word(const char *s, const char *lower, const char *upper)
{
    for (size_t i = 0u; lower[i] != '\0'; i++) {
        if (s[i] != lower[i] && s[i] != upper[i]) {
            return NULL;
        }
    }
    return s + strlen(lower);
}

/* The whole of s is "inf", "infinity", "nan" or "nan(chars)" (what strtod reads as nonfinite). */
static bool prv_nonfinite(const char *s)
{
    const char *e = prv_word(s, "infinity", "INFINITY");
    if (e == NULL) {
        e = prv_word(s, "inf", "INF");
    }
    if (e != NULL) {
        return *e == '\0';
    }
    e = prv_word(s, "nan", "NAN");
    if (e == NULL) {
        return false;
    }
    if (*e == '(') {
        e++;
        while (prv_is_digit(*e) || prv_is_letter(*e) || *e == '_') {
            e++;
        }
        if (*e != ')') {
            return false;
        }
        e++;
    }
    return *e == '\0';
}

static int32_t prv_clamp_dp(int32_t v)
{
    return v > PRV_DP_LIMIT ? PRV_DP_LIMIT : (v < -PRV_DP_LIMIT ? -PRV_DP_LIMIT : v);
}

static void prv_trim(prv_dec_t *a)
{
    while (a->nd > 0u && a->d[a->nd - 1u] == 0u) {
        a->nd--;
    }
    if (a->nd == 0u) {
        a->dp = 0;
    }
}

/* The exponent part after 'e'/'E': [sign] digits, added to a->dp; *s moves past it. */
static lloc_status_t prv_scan_exp(const char **s, prv_dec_t *a)
{
    const char *p = *s;
    bool neg = false;
    if (*p == '+' || *p == '-') {
        neg = *p == '-';
        p++;
    }
    if (!prv_is_digit(*p)) {
        return LLOC_ERR_FORMAT;
    }
    int32_t e = 0;
    for (; prv_is_digit(*p); p++) {
        if (e < PRV_DP_LIMIT) {
            e = e * 10 + (int32_t)(*p - '0');
        }
    }
    e = prv_clamp_dp(e);
    a->dp = prv_clamp_dp(neg ? a->dp - e : a->dp + e);
    *s = p;
    return LLOC_OK;
}

/* Text -> sign and decimal digits. LLOC_ERR_FORMAT / LLOC_ERR_NONFINITE as parse.h says. */
static lloc_status_t prv_scan(const char *s, prv_dec_t *a, bool *neg)
{
    *neg = false;
    if (*s == '+' || *s == '-') {
        *neg = *s == '-';
        s++;
    }
    if (prv_nonfinite(s)) {
        return LLOC_ERR_NONFINITE;
    }
    bool digits = false;
    bool dot = false;
    while (prv_is_digit(*s) || (*s == '.' && !dot)) {
        const char c = *s;
        s++;
        if (c == '.') {
            dot = true;
        } else if (c == '0' && a->nd == 0u) {
            digits = true;
            if (dot && a->dp > -PRV_DP_LIMIT) {
                a->dp--;  /* a zero between the point and the first significant digit */
            }
        } else {
            digits = true;
            if (!dot && a->dp < PRV_DP_LIMIT) {
                a->dp++;  /* a significant digit before the point */
            }
            if (a->nd < a->cap) {
                a->d[a->nd] = (uint8_t)(c - '0');
                a->nd++;
            } else if (c != '0') {
                a->trunc = true;
            }
        }
    }
    if (!digits) {
        return LLOC_ERR_FORMAT;
    }
    if (*s == 'e' || *s == 'E') {
        s++;
        const lloc_status_t st = prv_scan_exp(&s, a);
        if (st != LLOC_OK) {
            return st;
        }
    }
    if (*s != '\0') {
        return LLOC_ERR_FORMAT;
    }
    prv_trim(a);
    return LLOC_OK;
}

/* Put down the lowest digit of n at w - 1 (dropped, as trunc, past the buffer); n / 10 back. */
static uint32_t prv_put_low(prv_dec_t *a, uint32_t *w, uint32_t n)
{
    const uint32_t q = n / 10u;
    const uint32_t rem = n - 10u * q;
    (*w)--;
    if (*w < a->cap) {
        a->d[*w] = (uint8_t)rem;
    } else if (rem != 0u) {
        a->trunc = true;
    }
    return q;
}

/* a *= 2^k, 1 <= k <= PRV_MAX_SHIFT. Written from the least significant digit, in place: digit
 * r moves to r + delta, a place already read. */
static void prv_lshift(prv_dec_t *a, uint32_t k)
{
    uint32_t n = 0u;
    for (uint32_t r = a->nd; r > 0u; r--) {  /* a dry run: how many digits the product gains */
        n = (n + ((uint32_t)a->d[r - 1u] << k)) / 10u;
    }
    uint32_t delta = 0u;
    for (; n > 0u; n /= 10u) {
        delta++;
    }
    uint32_t w = a->nd + delta;
    for (uint32_t r = a->nd; r > 0u; r--) {
        n = prv_put_low(a, &w, n + ((uint32_t)a->d[r - 1u] << k));
    }
    while (n > 0u) {  /* the carry's own digits */
        n = prv_put_low(a, &w, n);
    }
    a->nd = a->nd + delta < a->cap ? a->nd + delta : a->cap;
    a->dp += (int32_t)delta;
    prv_trim(a);
}

/* a /= 2^k, 1 <= k <= PRV_MAX_SHIFT; digits past the buffer set trunc. */
static void prv_rshift(prv_dec_t *a, uint32_t k)
{
    uint32_t r = 0u;
    uint32_t w = 0u;
    uint32_t n = 0u;
    while ((n >> k) == 0u) {  /* enough leading digits for the first quotient digit */
        if (r >= a->nd) {
            while ((n >> k) == 0u) {
                n *= 10u;
                r++;
            }
            break;
        }
        n = n * 10u + a->d[r];
        r++;
    }
    a->dp -= (int32_t)r - 1;
    const uint32_t mask = (1u << k) - 1u;
    for (; r < a->nd; r++) {  /* one digit out, one in: w < r */
        const uint32_t c = a->d[r];
        a->d[w] = (uint8_t)(n >> k);
        w++;
        n = (n & mask) * 10u + c;
    }
    while (n > 0u) {  /* the remainder's digits */
        const uint32_t dig = n >> k;
        n = (n & mask) * 10u;
        if (w < a->cap) {
            a->d[w] = (uint8_t)dig;
            w++;
        } else if (dig > 0u) {
            a->trunc = true;
        }
    }
    a->nd = w;
    prv_trim(a);
}

/* a *= 2^k (k may be negative) in steps of PRV_MAX_SHIFT. */
static void prv_shift(prv_dec_t *a, int32_t k)
{
    if (a->nd == 0u) {
        return;
    }
    while (k > 0) {
        const uint32_t s = k > (int32_t)PRV_MAX_SHIFT ? PRV_MAX_SHIFT : (uint32_t)k;
        prv_lshift(a, s);
        k -= (int32_t)s;
    }
    while (k < 0) {
        const uint32_t s = -k > (int32_t)PRV_MAX_SHIFT ? PRV_MAX_SHIFT : (uint32_t)-k;
        prv_rshift(a, s);
        k += (int32_t)s;
    }
}

/* Round the integer part up? Digit i is the first after the point: above half, or exactly half
 * with more dropped (trunc), or exactly half and the integer part odd (ties to even). */
static bool prv_round_up(const prv_dec_t *a, int32_t i)
{
    if (i < 0 || (uint32_t)i >= a->nd) {
        return false;  /* no fraction (or only dropped digits of less than half a unit) */
    }
    const uint32_t u = (uint32_t)i;
    if (a->d[u] == 5u && u + 1u == a->nd) {
        return a->trunc || (u > 0u && (a->d[u - 1u] & 1u) != 0u);
    }
    return a->d[u] >= 5u;
}

/* The integer part of a, rounded (a < 2^54 here: dp <= 17). */
static uint64_t prv_rounded(const prv_dec_t *a)
{
    uint64_t n = 0u;
    int32_t i = 0;
    for (; i < a->dp && (uint32_t)i < a->nd; i++) {
        n = n * 10u + a->d[i];
    }
    for (; i < a->dp; i++) {
        n *= 10u;
    }
    return prv_round_up(a, a->dp) ? n + 1u : n;
}

/* The digits -> the format's bits without the sign (the nearest value, ties to even).
 * LLOC_ERR_RANGE when it is beyond the largest finite value or a nonzero value rounds to 0. */
static lloc_status_t prv_to_bits(prv_dec_t *a, const prv_fmt_t *f, uint64_t *bits)
{
    /* binary shifts that take 10^dp (dp = 1..8) below 1: 2^1 > 10^0.3, ... */
    static const uint8_t pow2_of_10[9] = {1u, 3u, 6u, 9u, 13u, 16u, 19u, 23u, 26u};
    *bits = 0u;
    if (a->nd == 0u) {
        return LLOC_OK;  /* zero (any number of zero digits, any exponent) */
    }
    if (a->dp > f->dp_max || a->dp < f->dp_min) {
        return LLOC_ERR_RANGE;
    }
    int32_t exp = 0;
    while (a->dp > 0) {  /* scale into [0.5, 1) x 2^exp */
        const int32_t n = a->dp >= 9 ? 27 : (int32_t)pow2_of_10[a->dp];
        prv_shift(a, -n);
        exp += n;
    }
    while (a->dp < 0 || (a->dp == 0 && a->d[0] < 5u)) {
        const int32_t n = -a->dp >= 9 ? 27 : (int32_t)pow2_of_10[-a->dp];
        prv_shift(a, n);
        exp -= n;
    }
    exp--;  /* [1, 2) x 2^exp */
    if (exp < f->bias + 1) {  /* below the normal range: a subnormal, at the smallest exponent */
        const int32_t n = f->bias + 1 - exp;
        prv_shift(a, -n);
        exp += n;
    }
    if (exp - f->bias >= f->exp_inf) {
        return LLOC_ERR_RANGE;
    }
    prv_shift(a, (int32_t)f->mant_bits + 1);
    uint64_t mant = prv_rounded(a);
    if (mant == (uint64_t)2u << f->mant_bits) {  /* rounding carried into a new bit */
        mant >>= 1;
        exp++;
        if (exp - f->bias >= f->exp_inf) {
            return LLOC_ERR_RANGE;
        }
    }
    if (mant == 0u) {
        return LLOC_ERR_RANGE;  /* below half the smallest subnormal */
    }
    if ((mant & ((uint64_t)1u << f->mant_bits)) == 0u) {
        exp = f->bias;  /* subnormal: exponent field 0 */
    }
    const int32_t biased = exp - f->bias;  /* 0 (subnormal) .. exp_inf - 1 */
    *bits = (mant & (((uint64_t)1u << f->mant_bits) - 1u)) | ((uint64_t)(uint32_t)biased << f->mant_bits);
    return LLOC_OK;
}

/* text -> the IEEE bits of format f, sign included; a: empty, over the caller's digit buffer. */
static lloc_status_t prv_parse(const char *text, const prv_fmt_t *f, prv_dec_t *a, uint64_t *bits)
{
    bool neg = false;
    lloc_status_t st = prv_scan(text, a, &neg);
    if (st == LLOC_OK) {
        st = prv_to_bits(a, f, bits);
    }
    if (st == LLOC_OK && neg) {
        *bits |= (uint64_t)1u << (f->mant_bits + f->exp_bits);
    }
    return st;
}

lloc_status_t lloc_parse_f32(const char *text, float *out)
{
    if (text == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    /* cppcheck-suppress unassignedVariable ; written through a.d (prv_scan, the shifts) */
    uint8_t digits[LLOC_PARSE_F32_DIGITS];
    prv_dec_t a = {digits, LLOC_PARSE_F32_DIGITS, 0u, 0, false};
    uint64_t bits = 0u;
    const lloc_status_t st = prv_parse(text, &prv_f32_fmt, &a, &bits);
    if (st == LLOC_OK) {
        /* the bits as a float: a union member read back as the other is C11's reinterpretation */
        union {
            uint32_t u;
            float f;
        } v;
        _Static_assert(sizeof v.f == sizeof v.u, "binary32");
        v.u = (uint32_t)bits;
        *out = v.f;
    }
    return st;
}

lloc_status_t lloc_parse_f64(const char *text, double *out)
{
    if (text == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    /* cppcheck-suppress unassignedVariable ; written through a.d (prv_scan, the shifts) */
    uint8_t digits[LLOC_PARSE_F64_DIGITS];
    prv_dec_t a = {digits, LLOC_PARSE_F64_DIGITS, 0u, 0, false};
    uint64_t bits = 0u;
    const lloc_status_t st = prv_parse(text, &prv_f64_fmt, &a, &bits);
    if (st == LLOC_OK) {
        union {
            uint64_t u;
            double f;
        } v;
        _Static_assert(sizeof v.f == sizeof v.u, "binary64");
        v.u = bits;
        *out = v.f;
    }
    return st;
}

lloc_status_t lloc_parse_real(const char *text, lloc_real_t *out)
{
#if defined(LLOC_CFG_REAL_DOUBLE)
    return lloc_parse_f64(text, out);
#else
    return lloc_parse_f32(text, out);
#endif
}

lloc_status_t lloc_parse_int(const char *text, int64_t min, int64_t max, int64_t *out)
{
    if (text == NULL || out == NULL || min > max) {
        return LLOC_ERR_ARG;
    }
    const char *s = text;
    bool neg = false;
    if (*s == '+' || *s == '-') {
        neg = *s == '-';
        s++;
    }
    if (!prv_is_digit(*s)) {
        return LLOC_ERR_FORMAT;
    }
    uint64_t mag = 0u;
    bool big = false;  /* beyond 2^64 - 1: out of any int64 range, but the grammar is still checked */
    for (; prv_is_digit(*s); s++) {
        const uint64_t dig = (uint64_t)(*s - '0');
        if (big || mag > (UINT64_MAX - dig) / 10u) {
            big = true;
        } else {
            mag = mag * 10u + dig;
        }
    }
    if (*s != '\0') {
        return LLOC_ERR_FORMAT;
    }
    const uint64_t lim = neg ? (uint64_t)INT64_MAX + 1u : (uint64_t)INT64_MAX;
    if (big || mag > lim) {
        return LLOC_ERR_RANGE;
    }
    /* -(2^63) without overflowing: -(mag - 1) - 1 */
    const uint64_t below = mag - 1u;  /* used only when mag > 0 */
    const int64_t v = neg ? (mag == 0u ? 0 : -(int64_t)below - 1) : (int64_t)mag;
    if (v < min || v > max) {
        return LLOC_ERR_RANGE;
    }
    *out = v;
    return LLOC_OK;
}
