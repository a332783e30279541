/* Fixed-point arithmetic (fixed.h): saturating operations with counters, 128-bit integers,
 * integer square roots, sin/cos from a quarter-wave table, CORDIC atan2, and the 62-bit
 * mantissa/exponent number. Integers only. Accuracy and the choices: docs/fixed-point.md. */
/* the size build's one definition of fixed.h's LLOC_FX_HELPER operations is this file's */
#define LLOC_FX_DEFINE_HELPERS
#include "lineloc/fixed.h"

/* ---- counters ------------------------------------------------------------------------------ */

void lloc_fx_stats_reset(lloc_fx_stats_t *st)
{
    st->n_overflow = 0u;
    st->n_div_zero = 0u;
}

lloc_status_t lloc_fx_stats_status(const lloc_fx_stats_t *st)
{
    if (st == NULL) {
        return LLOC_ERR_ARG;
    }
    return (st->n_overflow == 0u && st->n_div_zero == 0u) ? LLOC_OK : LLOC_ERR_OVERFLOW;
}

static void prv_overflow(lloc_fx_stats_t *st)
{
    if (st->n_overflow < UINT32_MAX) {
        st->n_overflow++;
    }
}

static void prv_div_zero(lloc_fx_stats_t *st)
{
    if (st->n_div_zero < UINT32_MAX) {
        st->n_div_zero++;
    }
}

/* ---- two's complement without implementation-defined conversions --------------------------- */

/* The int64 whose two's-complement bits are u (C leaves the conversion of values >= 2^63 to the
 * implementation; this spells it out). */
static int64_t prv_u64_to_i64(uint64_t u)
{
    if (u <= (uint64_t)LLOC_FX_I64_MAX) {
        return (int64_t)u;
    }
    return -(int64_t)(~u) - 1;  /* ~u <= LLOC_FX_I64_MAX */
}

/* |v| as uint64, exact for LLOC_FX_I64_MIN */
static uint64_t prv_abs64(int64_t v) { return v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v; }

/* ---- saturating 32/64-bit arithmetic ------------------------------------------------------- */

LLOC_FX_OUTLINE int32_t lloc_fx_sat32(int64_t v, lloc_fx_stats_t *st)
{
    if (v > (int64_t)INT32_MAX) {
        prv_overflow(st);
        return INT32_MAX;
    }
    if (v < (int64_t)INT32_MIN) {
        prv_overflow(st);
        return INT32_MIN;
    }
    return (int32_t)v;
}

LLOC_FX_OUTLINE int32_t lloc_fx_add32(int32_t a, int32_t b, lloc_fx_stats_t *st) { return lloc_fx_sat32((int64_t)a + (int64_t)b, st); }
LLOC_FX_OUTLINE int32_t lloc_fx_sub32(int32_t a, int32_t b, lloc_fx_stats_t *st) { return lloc_fx_sat32((int64_t)a - (int64_t)b, st); }

/* lloc_fx_asr64 and lloc_fx_rshr64 are in fixed.h (called per point in the hot loops) */

LLOC_FX_OUTLINE int64_t lloc_fx_shl64(int64_t v, unsigned s, lloc_fx_stats_t *st)
{
    if (v == 0) {
        return 0;
    }
    const uint64_t m = prv_abs64(v);
    const uint64_t lim = v < 0 ? (uint64_t)1u << 63 : (uint64_t)LLOC_FX_I64_MAX;  /* largest magnitude */
    if (s >= 64u || m > (lim >> s)) {
        prv_overflow(st);
        return v < 0 ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    const uint64_t r = m << s;
    return v < 0 ? prv_u64_to_i64((uint64_t)0u - r) : (int64_t)r;
}

LLOC_FX_OUTLINE int32_t lloc_fx_mul32(int32_t a, int32_t b, unsigned frac, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(lloc_fx_rshr64((int64_t)a * (int64_t)b, frac), st);
}

LLOC_FX_OUTLINE int32_t lloc_fx_div32(int32_t a, int32_t b, unsigned frac, lloc_fx_stats_t *st)
{
    if (b == 0) {
        prv_div_zero(st);
        return a > 0 ? INT32_MAX : (a < 0 ? INT32_MIN : 0);
    }
    const int64_t num = lloc_fx_shl64((int64_t)a, frac > 31u ? 31u : frac, st);
    const uint64_t un = prv_abs64(num);
    const uint64_t ud = prv_abs64((int64_t)b);
    const uint64_t q = lloc_fx_udiv64_u32(un + ud / 2u, (uint32_t)ud);  /* un <= 2^62, no wrap; ud <= 2^31 */
    const bool neg = (a < 0) != (b < 0);
    return lloc_fx_sat32(neg ? -(int64_t)q : (int64_t)q, st);
}

LLOC_FX_OUTLINE int64_t lloc_fx_add64(int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    if ((b > 0 && a > LLOC_FX_I64_MAX - b) || (b < 0 && a < LLOC_FX_I64_MIN - b)) {
        prv_overflow(st);
        return b > 0 ? LLOC_FX_I64_MAX : LLOC_FX_I64_MIN;
    }
    return a + b;
}

LLOC_FX_OUTLINE int64_t lloc_fx_sub64(int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    if ((b < 0 && a > LLOC_FX_I64_MAX + b) || (b > 0 && a < LLOC_FX_I64_MIN + b)) {
        prv_overflow(st);
        return b < 0 ? LLOC_FX_I64_MAX : LLOC_FX_I64_MIN;
    }
    return a - b;
}

LLOC_FX_OUTLINE int64_t lloc_fx_mul64(int64_t a, int64_t b, unsigned frac, lloc_fx_stats_t *st)
{
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(lloc_fx_i128_mul_i64(a, b), frac), st);
}

LLOC_FX_OUTLINE int64_t lloc_fx_div64(int64_t a, int64_t b, unsigned frac, lloc_fx_stats_t *st)
{
    if (b == 0) {
        prv_div_zero(st);
        return a > 0 ? LLOC_FX_I64_MAX : (a < 0 ? LLOC_FX_I64_MIN : 0);
    }
    const lloc_fx_i128_t num = lloc_fx_i128_shl(lloc_fx_i128_from_i64(a), frac > 63u ? 63u : frac, st);
    return lloc_fx_i128_to_i64(lloc_fx_i128_div_round(num, lloc_fx_i128_from_i64(b), st), st);
}

/* ---- 128-bit integers ---------------------------------------------------------------------- */

/* In-place operations on the two words of a 128-bit value: the arithmetic below is written with
 * them instead of calls that return structures, so that it needs a few registers and no
 * temporaries on the stack (the fixed-point extractor's deepest call chain runs through here). */
LLOC_FX_INLINE void prv_w_neg(uint64_t *hi, uint64_t *lo)
{
    /* -(hi 2^64 + lo) = (~hi + [lo == 0]) 2^64 + (2^64 - lo) */
    const uint64_t carry = *lo == 0u ? 1u : 0u;
    *lo = (uint64_t)0u - *lo;
    *hi = ~*hi + carry;
}

LLOC_FX_INLINE void prv_w_inc(uint64_t *hi, uint64_t *lo)
{
    (*lo)++;
    if (*lo == 0u) {
        (*hi)++;
    }
}

/* fixed.h's 128-bit shifts on the two words in place: the right one inline (its one user,
 * prv_w_rshr, runs per mantissa operation), the left one a function of its own (pointers in and
 * out: a cheaper call than one returning the structure) */
LLOC_FX_ALWAYS_INLINE void prv_w_shr(uint64_t *hi, uint64_t *lo, unsigned s)
{
    const lloc_fx_i128_t r = lloc_fx_u128_shr_hot(lloc_fx_i128_make(*hi, *lo), s);
    *hi = r.hi;
    *lo = r.lo;
}

#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void prv_w_shl(uint64_t *hi, uint64_t *lo, unsigned s)
{
    const lloc_fx_i128_t r = lloc_fx_u128_shl_hot(lloc_fx_i128_make(*hi, *lo), s);
    *hi = r.hi;
    *lo = r.lo;
}

/* round(v / 2^s) of the unsigned value v = hi 2^64 + lo, 1 <= s (halves up): for lloc_fx_i128_rshr
 * and the mantissa's normalisation */
LLOC_FX_INLINE void prv_w_rshr(uint64_t *hi, uint64_t *lo, unsigned s)
{
    /* floor(v / 2^(s - 1)), whose low bit is bit s - 1 of v (the rounding bit), then one more */
    prv_w_shr(hi, lo, s - 1u);
    const uint64_t half = *lo & (uint64_t)1u;
    *lo = (*lo >> 1) | (*hi << 63);
    *hi >>= 1;
    if (half != 0u) {
        prv_w_inc(hi, lo);
    }
}

LLOC_FX_INLINE bool prv_w_ge(uint64_t ahi, uint64_t alo, uint64_t bhi, uint64_t blo)
{
    return ahi > bhi || (ahi == bhi && alo >= blo);
}

LLOC_FX_INLINE void prv_w_sub(uint64_t *ahi, uint64_t *alo, uint64_t bhi, uint64_t blo)
{
    const uint64_t borrow = *alo < blo ? 1u : 0u;
    *alo -= blo;
    *ahi -= bhi + borrow;
}

#if LLOC_CFG_FX_SPEED_INLINE /* the size build's lloc_fx_i128_mul is lloc_fx_i128_mul_i64 (fixed.h) */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
lloc_fx_i128_t lloc_fx_i128_mul(int64_t a, int64_t b)
{
    return lloc_fx_i128_mul_i64(a, b);
}
#endif

LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_i128_mul_i128_i64(lloc_fx_i128_t a, int64_t b, lloc_fx_stats_t *st)
{
    const bool neg = lloc_fx_i128_is_neg(a) != (b < 0);
    const lloc_fx_i128_t ma = lloc_fx_i128_abs(a);
    const uint64_t mb = prv_abs64(b);
    const lloc_fx_i128_t p0 = lloc_fx_u128_mul_u64(ma.lo, mb);
    const lloc_fx_i128_t p1 = lloc_fx_u128_mul_u64(ma.hi, mb);  /* weight 2^64 */
    const uint64_t hi = p0.hi + p1.lo;
    const bool carry = hi < p0.hi;
    const uint64_t lim = (uint64_t)1u << 63;  /* magnitude limit of the high word */
    if (p1.hi != 0u || carry || hi > lim || (hi == lim && (!neg || p0.lo != 0u))) {
        prv_overflow(st);
        return neg ? lloc_fx_i128_make(lim, 0u) : lloc_fx_i128_make(lim - 1u, UINT64_MAX);
    }
    const lloc_fx_i128_t m = lloc_fx_i128_make(hi, p0.lo);
    return neg ? lloc_fx_i128_neg(m) : m;
}

LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_i128_asr(lloc_fx_i128_t a, unsigned s)
{
    if (!lloc_fx_i128_is_neg(a)) {
        return lloc_fx_u128_shr(a, s);
    }
    /* floor for negative a: ~(~a >> s) */
    const lloc_fx_i128_t w = lloc_fx_u128_shr(lloc_fx_i128_make(~a.hi, ~a.lo), s);
    return lloc_fx_i128_make(~w.hi, ~w.lo);
}

LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_i128_rshr(lloc_fx_i128_t a, unsigned s)
{
    if (s == 0u) {
        return a;
    }
    uint64_t hi = a.hi;
    uint64_t lo = a.lo;
    const bool neg = (hi >> 63) != 0u;
    if (neg) {
        prv_w_neg(&hi, &lo);  /* the magnitude (2^127 for the most negative value) */
    }
    prv_w_rshr(&hi, &lo, s);
    if (neg) {
        prv_w_neg(&hi, &lo);
    }
    return lloc_fx_i128_make(hi, lo);
}

unsigned lloc_fx_u64_bitlen(uint64_t a)
{
    unsigned n = 0u;
#if defined(__GNUC__)
    if (a != 0u) {
        n = 64u - (unsigned)__builtin_clzll(a);
    }
#else
    while (a != 0u) {
        a >>= 1;
        n++;
    }
#endif
    return n;
}

unsigned lloc_fx_u128_bitlen(lloc_fx_i128_t a)
{
    return a.hi != 0u ? 64u + lloc_fx_u64_bitlen(a.hi) : lloc_fx_u64_bitlen(a.lo);
}

LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_i128_shl(lloc_fx_i128_t a, unsigned s, lloc_fx_stats_t *st)
{
    const unsigned bl = lloc_fx_u128_bitlen(lloc_fx_i128_abs(a));
    if (bl == 0u || s == 0u) {
        return a;
    }
    if (bl + s > 127u) {
        prv_overflow(st);
        const uint64_t top = (uint64_t)1u << 63;
        return lloc_fx_i128_is_neg(a) ? lloc_fx_i128_make(top, 0u) : lloc_fx_i128_make(top - 1u, UINT64_MAX);
    }
    /* |a| 2^s < 2^127: the two's-complement words shifted are a 2^s (modulo 2^128, exact here) */
    return lloc_fx_u128_shl(a, s);
}

/*
 * floor((u1 2^32 + u0) / v) for u1 < v (the quotient fits 32 bits): Knuth's algorithm D with
 * 16-bit digits, as divlu of Hacker's Delight (2nd ed., fig. 9-3). v is normalised (top bit
 * set); each quotient digit is estimated by one 32-bit division by the divisor's top half and
 * corrected at most twice.
 */
LLOC_FX_ALWAYS_INLINE uint32_t prv_divlu(uint32_t u1, uint32_t u0, uint32_t v)
{
    const uint32_t b = 65536u;
    const unsigned s = 32u - (unsigned)lloc_fx_u64_bitlen((uint64_t)v);  /* v != 0 */
    const uint32_t vn = v << s;
    const uint32_t vn1 = vn >> 16;
    const uint32_t vn0 = vn & 0xFFFFu;
    const uint32_t un32 = s == 0u ? u1 : ((u1 << s) | (u0 >> (32u - s)));
    const uint32_t un10 = u0 << s;
    const uint32_t un1 = un10 >> 16;
    const uint32_t un0 = un10 & 0xFFFFu;
    uint32_t q1 = un32 / vn1;
    uint32_t rhat = un32 - q1 * vn1;
    while (q1 >= b || q1 * vn0 > b * rhat + un1) {
        q1--;
        rhat += vn1;
        if (rhat >= b) {
            break;
        }
    }
    const uint32_t un21 = un32 * b + un1 - q1 * vn;  /* modulo 2^32: the true value is below vn */
    uint32_t q0 = un21 / vn1;
    rhat = un21 - q0 * vn1;
    while (q0 >= b || q0 * vn0 > b * rhat + un0) {
        q0--;
        rhat += vn1;
        if (rhat >= b) {
            break;
        }
    }
    return q1 * b + q0;
}

uint64_t lloc_fx_udiv64_u32(uint64_t u, uint32_t v)
{
    if (v == 0u) {
        return UINT64_MAX;
    }
    const uint32_t hi = (uint32_t)(u >> 32);
    const uint32_t lo = (uint32_t)u;
    if (hi == 0u) {
        return (uint64_t)(lo / v);  /* a dividend of 32 bits: one hardware division */
    }
    if (v <= 0xFFFFu) {
        /* a 16-bit divisor (a count of points): schoolbook on 32-, 16- and 16-bit digits, each
         * partial dividend below v 2^16 <= 2^32, so one hardware division per digit */
        const uint32_t q2 = hi / v;
        const uint32_t m1 = ((hi - q2 * v) << 16) | (lo >> 16);
        const uint32_t q1 = m1 / v;
        const uint32_t m0 = ((m1 - q1 * v) << 16) | (lo & 0xFFFFu);
        return ((uint64_t)q2 << 32) + ((uint64_t)q1 << 16) + (uint64_t)(m0 / v);
    }
    /* the high quotient digit when hi >= v, then divlu once (inline: its one call) */
    const uint32_t qh = hi < v ? 0u : hi / v;
    return ((uint64_t)qh << 32) | (uint64_t)prv_divlu(hi - qh * v, lo, v);
}

/*
 * floor((u1 2^64 + u0) / v) for u1 < v (the quotient fits 64 bits), and the remainder: divlu
 * (above) one level up, with 32-bit digits on 64-bit words. Each digit estimate is a 64-by-32-bit
 * division (lloc_fx_udiv64_u32) by the normalised divisor's top word, corrected at most twice;
 * no product below leaves 64 bits (q < b where q vn0 is formed, rhat < b where b rhat is).
 */
/* one quotient digit: floor((*un 2^32 + d) / vn) (d < 2^32, *un < vn, vn normalised); *un
 * becomes the partial remainder (below vn) */
static uint64_t prv_div_digit(uint64_t *un, uint64_t d, uint64_t vn)
{
    const uint64_t b = (uint64_t)1u << 32;
    const uint64_t vn1 = vn >> 32;
    const uint64_t vn0 = vn & 0xFFFFFFFFu;
    uint64_t q = lloc_fx_udiv64_u32(*un, (uint32_t)vn1);
    uint64_t rhat = *un - q * vn1;  /* q vn1 <= *un */
    while (q >= b || q * vn0 > b * rhat + d) {
        q--;
        rhat += vn1;
        if (rhat >= b) {
            break;
        }
    }
    *un = *un * b + d - q * vn;  /* modulo 2^64: the true value is below vn */
    return q;
}

LLOC_FX_OUTLINE uint64_t lloc_fx_udiv128_u64(uint64_t u1, uint64_t u0, uint64_t v, uint64_t *rem)
{
    if (v == 0u) {
        if (rem != NULL) {
            *rem = 0u;
        }
        return UINT64_MAX;  /* not reached: every caller divides by a non-zero value (v > u1 >= 0) */
    }
    const unsigned s = 64u - lloc_fx_u64_bitlen(v);
    const unsigned s_right = 64u - s;  /* used only when s != 0 */
    const uint64_t vn = v << s;
    uint64_t un = s == 0u ? u1 : ((u1 << s) | (u0 >> s_right));
    const uint64_t un10 = u0 << s;
    const uint64_t q1 = prv_div_digit(&un, un10 >> 32, vn);
    const uint64_t q0 = prv_div_digit(&un, un10 & 0xFFFFFFFFu, vn);
    if (rem != NULL) {
        *rem = un >> s;
    }
    return (q1 << 32) + q0;
}

uint64_t lloc_fx_udiv64(uint64_t u, uint64_t v)
{
    return v <= UINT32_MAX ? lloc_fx_udiv64_u32(u, (uint32_t)v) : lloc_fx_udiv128_u64(0u, u, v, NULL);
}

int64_t lloc_fx_sdiv64(int64_t a, int64_t b)
{
    const uint64_t ua = a < 0 ? (uint64_t)0u - (uint64_t)a : (uint64_t)a;
    const uint64_t ub = b < 0 ? (uint64_t)0u - (uint64_t)b : (uint64_t)b;
    const uint64_t q = lloc_fx_udiv64(ua, ub);
    return ((a < 0) != (b < 0)) ? (int64_t)((uint64_t)0u - q) : (int64_t)q;
}

/*
 * a / b for b != 0 on lloc_fx_udiv128_u64, exact. A divisor of 64 bits: two digits, the high
 * one only when a.hi >= b. A wider divisor (the quotient below 2^64): Hacker's Delight's
 * doubleword division (2nd ed., fig. 9-5, divDu) one level up: with n = the leading zeros of
 * b.hi and v1 the top 64 bits of b 2^n, q1 = floor((a / 2) / v1) (no overflow: a / 2 < 2^127 <=
 * v1 2^64), then q = floor(q1 / 2^(63 - n)) is the true quotient or one above it; one less, then
 * the remainder a - q b, and q one up when that remainder is still >= b.
 */
LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_u128_div(lloc_fx_i128_t a, lloc_fx_i128_t b, lloc_fx_i128_t *rem)
{
    if (b.hi == 0u && b.lo == 0u) {
        if (rem != NULL) {
            *rem = a;
        }
        return lloc_fx_i128_make(UINT64_MAX, UINT64_MAX);
    }
    lloc_fx_i128_t q;
    lloc_fx_i128_t r;
    if (b.hi == 0u) {
        uint64_t k = a.hi;  /* the high digit's remainder, below b */
        q.hi = a.hi >= b.lo ? lloc_fx_udiv128_u64(0u, a.hi, b.lo, &k) : 0u;
        q.lo = lloc_fx_udiv128_u64(k, a.lo, b.lo, &r.lo);
        r.hi = 0u;
    } else {
        const unsigned n = 64u - lloc_fx_u64_bitlen(b.hi);  /* 0..63 */
        const uint64_t v1 = lloc_fx_u128_shl(b, n).hi;       /* top bit set */
        uint64_t q0 = lloc_fx_udiv128_u64(a.hi >> 1, (a.lo >> 1) | (a.hi << 63), v1, NULL) >> (63u - n);
        if (q0 != 0u) {
            q0--;
        }
        /* q0 b <= a: its low 128 bits are the product */
        const lloc_fx_i128_t p = lloc_fx_u128_mul_u64(q0, b.lo);
        r = lloc_fx_i128_sub(a, lloc_fx_i128_make(p.hi + q0 * b.hi, p.lo));
        if (lloc_fx_u128_cmp(r, b) >= 0) {
            q0++;
            r = lloc_fx_i128_sub(r, b);
        }
        q = lloc_fx_i128_make(0u, q0);
    }
    if (rem != NULL) {
        *rem = r;
    }
    return q;
}

LLOC_FX_OUTLINE lloc_fx_i128_t lloc_fx_i128_div_round(lloc_fx_i128_t a, lloc_fx_i128_t b, lloc_fx_stats_t *st)
{
    const bool na = (a.hi >> 63) != 0u;
    const bool nb = (b.hi >> 63) != 0u;
    const uint64_t top = (uint64_t)1u << 63;
    if (b.hi == 0u && b.lo == 0u) {
        prv_div_zero(st);
        if (a.hi == 0u && a.lo == 0u) {
            return a;
        }
        return na ? lloc_fx_i128_make(top, 0u) : lloc_fx_i128_make(top - 1u, UINT64_MAX);
    }
    lloc_fx_i128_t ma = a;
    lloc_fx_i128_t mb = b;
    if (na) {
        prv_w_neg(&ma.hi, &ma.lo);
    }
    if (nb) {
        prv_w_neg(&mb.hi, &mb.lo);
    }
    lloc_fx_i128_t r;
    lloc_fx_i128_t q = lloc_fx_u128_div(ma, mb, &r);
    /* round half away from zero: 2 r >= |b|, i.e. r >= |b| - r */
    uint64_t dhi = mb.hi;
    uint64_t dlo = mb.lo;
    prv_w_sub(&dhi, &dlo, r.hi, r.lo);
    if (prv_w_ge(r.hi, r.lo, dhi, dlo)) {
        prv_w_inc(&q.hi, &q.lo);
    }
    const bool neg = na != nb;
    if ((q.hi >> 63) != 0u && !(neg && q.hi == top && q.lo == 0u)) {
        prv_overflow(st);  /* |q| >= 2^127: only -2^127 is representable */
        return neg ? lloc_fx_i128_make(top, 0u) : lloc_fx_i128_make(top - 1u, UINT64_MAX);
    }
    if (neg) {
        prv_w_neg(&q.hi, &q.lo);
    }
    return q;
}

LLOC_FX_OUTLINE int64_t lloc_fx_i128_to_i64(lloc_fx_i128_t a, lloc_fx_stats_t *st)
{
    const uint64_t ext = (a.lo >> 63) != 0u ? UINT64_MAX : 0u;
    if (a.hi != ext) {
        prv_overflow(st);
        return lloc_fx_i128_is_neg(a) ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    return prv_u64_to_i64(a.lo);
}

/* ---- square roots -------------------------------------------------------------------------- */

/*
 * floor(sqrt(xn)) for xn in [2^30, 2^32), i.e. in [2^15, 2^16): two integer Newton steps
 * g <- floor((g + floor(xn / g)) / 2) from a linear first guess, each one hardware division on the
 * M3. The guess 34133 + (xn - 2^30) / (3 2^15) (a chord of sqrt on [2^30, 2^32) moved up by half
 * its error) is within 4.2 % of the root; one step leaves 8.8e-4, the second 3.9e-7 of 2^16 =
 * 0.03. An integer Newton step from any guess is >= floor(sqrt(xn)), so the second one is that
 * root or one above it: one correction. Exact (tests/unit/test_fixed.c: every square and its
 * neighbours; every 32-bit input checked once when it was written).
 */
static uint32_t prv_isqrt32_norm(uint32_t xn)
{
    uint32_t g = 34133u + ((xn - ((uint32_t)1u << 30)) >> 15) / 3u;  /* < 66902 */
    g = (g + xn / g) >> 1;
    g = (g + xn / g) >> 1;
    if ((uint64_t)g * g > (uint64_t)xn) {
        g--;
    }
    return g;
}

/* the even shift that brings the top bit of x (x != 0) to bit 63 or 62 */
static unsigned prv_even_norm64(uint64_t x) { return (64u - lloc_fx_u64_bitlen(x)) & ~1u; }

/* floor(sqrt(x)): x scaled by 4^k into [2^30, 2^32), then floor(floor(sqrt(4^k x)) / 2^k), which
 * is floor(sqrt(x)) exactly */
uint32_t lloc_fx_isqrt32(uint32_t x)
{
    if (x == 0u) {
        return 0u;
    }
    const unsigned sh = prv_even_norm64((uint64_t)x) - 32u;
    return prv_isqrt32_norm(x << sh) >> (sh / 2u);
}

/*
 * floor(sqrt(x)) for 64 bits: x scaled by 4^k into [2^62, 2^64) (hi, lo its 32-bit words), the
 * root r1 of hi exact (above), then one step of the "Karatsuba" square root (Zimmermann): with
 * rem = hi - r1^2 <= 2 r1 the root is r1 2^16 + q, q = floor((rem 2^15 + floor(lo / 2^17)) / r1)
 * (a 32-bit division: rem 2^15 < 2^32 - 2^16), within one of floor(sqrt) either way (the
 * neglected E^2 / 8A^3 term is below 1, the truncations below 1). Then corrected exactly.
 */
LLOC_FX_OUTLINE uint32_t lloc_fx_isqrt64(uint64_t x)
{
    if ((x >> 32) == 0u) {
        return lloc_fx_isqrt32((uint32_t)x);
    }
    const unsigned sh = prv_even_norm64(x);  /* <= 30 */
    const uint64_t xn = x << sh;
    const uint32_t hi = (uint32_t)(xn >> 32);
    const uint32_t lo = (uint32_t)xn;
    const uint32_t r1 = prv_isqrt32_norm(hi);
    const uint32_t rem = hi - r1 * r1;
    const uint32_t q = ((rem << 15) + (lo >> 17)) / r1;
    uint64_t r = ((uint64_t)r1 << 16) + q;
    if (r > (uint64_t)UINT32_MAX) {
        r = UINT32_MAX;  /* the root of a 64-bit value is below 2^32 */
    }
    while (r * r > xn) {
        r--;
    }
    uint64_t left = xn - r * r;  /* (r + 1)^2 <= xn  <=>  xn - r^2 >= 2 r + 1 */
    while (left > 2u * r) {
        left -= 2u * r + 1u;
        r++;
    }
    const unsigned half = sh / 2u;
    return (uint32_t)(r >> half);
}

/* floor(sqrt(x)) for 128 bits: lloc_fx_isqrt64's Karatsuba step one level up. x scaled by 4^k
 * so that its top bit is bit 127 or 126; r1 = floor(sqrt(hi)) (exact, < 2^32), rem = hi - r1^2 <=
 * 2 r1, q = floor((rem 2^31 + floor(lo / 2^33)) / r1) (rem 2^31 < 2^64 - 2^32), the root r1 2^32 + q
 * within one of floor(sqrt) (the same bounds as there), then corrected exactly on 128 bits. */
LLOC_FX_OUTLINE uint64_t lloc_fx_isqrt128(lloc_fx_i128_t x)
{
    if (x.hi == 0u) {
        return (uint64_t)lloc_fx_isqrt64(x.lo);
    }
    const unsigned sh = (128u - lloc_fx_u128_bitlen(x)) & ~1u;  /* <= 62 */
    const lloc_fx_i128_t xn = lloc_fx_u128_shl(x, sh);
    const uint64_t r1 = (uint64_t)lloc_fx_isqrt64(xn.hi);  /* xn.hi >= 2^62: r1 >= 2^31 */
    const uint64_t rem = xn.hi - r1 * r1;
    const uint64_t q = lloc_fx_udiv64_u32((rem << 31) + (xn.lo >> 33), (uint32_t)r1);
    const uint64_t top = r1 << 32;
    uint64_t r = q > UINT64_MAX - top ? UINT64_MAX : top + q;  /* the root of 128 bits is below 2^64 */
    while (lloc_fx_u128_cmp(lloc_fx_u128_mul_u64(r, r), xn) > 0) {
        r--;
    }
    /* (r + 1)^2 <= xn; r = 2^64 - 1 is the largest root */
    while (r < UINT64_MAX && lloc_fx_u128_cmp(lloc_fx_u128_mul_u64(r + 1u, r + 1u), xn) <= 0) {
        r++;
    }
    const unsigned half = sh / 2u;
    return r >> half;
}

/* ---- sin, cos ------------------------------------------------------------------------------ */

/* round(sin(k pi / 256) * 2^31), k = 0..128, unsigned Q1.31 (tools/fixed/gen_tables.py;
 * test_fixed checks them): a table half an output LSB finer than the Q2.30 results */
static const uint32_t prv_sin_tab[129] = {
    0u, 26352928u, 52701887u, 79042909u, 105372028u, 131685278u, 157978697u, 184248325u,
    210490206u, 236700388u, 262874923u, 289009871u, 315101295u, 341145265u, 367137861u, 393075166u,
    418953276u, 444768294u, 470516330u, 496193509u, 521795963u, 547319836u, 572761285u, 598116479u,
    623381598u, 648552838u, 673626408u, 698598533u, 723465451u, 748223418u, 772868706u, 797397602u,
    821806413u, 846091463u, 870249095u, 894275671u, 918167572u, 941921200u, 965532978u, 988999351u,
    1012316784u, 1035481766u, 1058490808u, 1081340445u, 1104027237u, 1126547765u, 1148898640u, 1171076495u,
    1193077991u, 1214899813u, 1236538675u, 1257991320u, 1279254516u, 1300325060u, 1321199781u, 1341875533u,
    1362349204u, 1382617710u, 1402678000u, 1422527051u, 1442161874u, 1461579514u, 1480777044u, 1499751576u,
    1518500250u, 1537020244u, 1555308768u, 1573363068u, 1591180426u, 1608758157u, 1626093616u, 1643184191u,
    1660027308u, 1676620432u, 1692961062u, 1709046739u, 1724875040u, 1740443581u, 1755750017u, 1770792044u,
    1785567396u, 1800073849u, 1814309216u, 1828271356u, 1841958164u, 1855367581u, 1868497586u, 1881346202u,
    1893911494u, 1906191570u, 1918184581u, 1929888720u, 1941302225u, 1952423377u, 1963250501u, 1973781967u,
    1984016189u, 1993951625u, 2003586779u, 2012920201u, 2021950484u, 2030676269u, 2039096241u, 2047209133u,
    2055013723u, 2062508835u, 2069693342u, 2076566160u, 2083126254u, 2089372638u, 2095304370u, 2100920556u,
    2106220352u, 2111202959u, 2115867626u, 2120213651u, 2124240380u, 2127947206u, 2131333572u, 2134398966u,
    2137142927u, 2139565043u, 2141664948u, 2143442326u, 2144896910u, 2146028480u, 2146836866u, 2147321946u,
    2147483648u,
/* round(atan(2^-i) / (2 pi) * 2^40), i = 0..35 (tools/fixed/gen_tables.py) */
};

#define PRV_TWO_PI_Q28 1686629713  /* round(2 pi * 2^28) */

/* round(v / 2^s) for 1 <= s <= 63 and v + 2^(s - 1) < 2^64 (lloc_fx_rshr64 of a non-negative value) */
static uint64_t prv_urshr64(uint64_t v, unsigned s)
{
    const unsigned s1 = s - 1u;
    return (v + ((uint64_t)1u << s1)) >> s;
}

static int32_t prv_clamp_unit(int64_t v)
{
    if (v > (int64_t)LLOC_Q30_ONE) {
        return LLOC_Q30_ONE;
    }
    if (v < -(int64_t)LLOC_Q30_ONE) {
        return -LLOC_Q30_ONE;
    }
    return (int32_t)v;
}

/* The Taylor terms about a node for one table value t (Q31, <= 2^31): even = t (1 - d^2/2 +
 * d^4/24), odd = t (d - d^3/6), both in Q36. A Q31 times a Q36 is a Q67 (below 2^60); the d^4 and
 * d^3 terms are below 2^6.8 and 2^14.1. The even term is non-negative: rounded as an unsigned
 * value (the same result, fewer steps). Index 0: sin x's table value, 1: cos x's. */
typedef struct {
    int64_t even[2];
    int64_t odd[2];
} prv_sc_terms_t;

LLOC_FX_OUTLINE void lloc_fx_sincos(lloc_bam32_t a, lloc_q2_30_t *s, lloc_q2_30_t *c)
{
    const uint32_t u = (uint32_t)a;              /* the angle as 0 .. 2^32 - 1 (one turn) */
    const uint32_t quad = u >> 30;               /* quadrant */
    const uint32_t r = u & 0x3FFFFFFFu;          /* angle within it: 2^30 = pi/2 */
    const uint32_t k = (r + ((uint32_t)1u << 22)) >> 23;  /* nearest node, 0..128 (pi/256 apart) */
    const int32_t du = (int32_t)r - (int32_t)(k << 23);   /* [-2^22, 2^22] units of 2^-32 turn */
    /* the offset d in rad, Q36: du * 2 pi / 2^32 = du * (2 pi 2^28) / 2^24 in Q36. d and its powers
     * are held in 32 bits (their bounds below), so each product is one 32 x 32 -> 64 multiply and
     * the small quotients one 32-bit division; the values are those of the 64-bit expressions.
     * The odd powers of d carry its sign: every rounding here is symmetric (half away from zero),
     * so they are taken on |d| unsigned (no sign tests) and the sign put back on the odd terms. */
    const bool neg = du < 0;
    const uint32_t adu = neg ? (uint32_t)0u - (uint32_t)du : (uint32_t)du;
    const uint32_t d = (uint32_t)prv_urshr64((uint64_t)adu * PRV_TWO_PI_Q28, 24u);  /* |d| <= pi/512: < 2^28.7 */
    const uint32_t d2 = (uint32_t)prv_urshr64((uint64_t)d * d, 36u);   /* < 2^21.4 */
    const uint32_t d3 = (uint32_t)prv_urshr64((uint64_t)d * d2, 36u);  /* |d^3| < 2^14.1 */
    const uint32_t d4 = (uint32_t)prv_urshr64((uint64_t)d2 * d2, 36u); /* < 2^6.8 */
    /* sin(x + d) = S (1 - d^2/2 + d^4/24) + C (d - d^3/6), cos(x + d) = C (...) - S (...), in Q36
     * (S = sin x, C = cos x from the table); the two terms of each table value in one loop */
    prv_sc_terms_t tm;
    for (unsigned j = 0u; j < 2u; ++j) {  /* one body for both table values, no call */
        const uint64_t tk = (uint64_t)prv_sin_tab[j == 0u ? k : 128u - k];
        tm.even[j] = (int64_t)(tk * 32u - prv_urshr64(tk * d2, 32u) + ((uint32_t)prv_urshr64(tk * d4, 31u) + 12u) / 24u);
        const int64_t odd = (int64_t)prv_urshr64(tk * d, 31u) - (int64_t)(((uint32_t)prv_urshr64(tk * d3, 31u) + 3u) / 6u);
        tm.odd[j] = neg ? -odd : odd;
    }
    const int32_t sv = prv_clamp_unit(lloc_fx_rshr64_hot(tm.even[0] + tm.odd[1], 6u));
    const int32_t cv = prv_clamp_unit(lloc_fx_rshr64_hot(tm.even[1] - tm.odd[0], 6u));
    switch (quad) {
    case 0u:
        *s = sv;
        *c = cv;
        break;
    case 1u:
        *s = cv;
        *c = -sv;
        break;
    case 2u:
        *s = -sv;
        *c = -cv;
        break;
    default:
        *s = -cv;
        *c = sv;
        break;
    }
}

/* ---- atan2 --------------------------------------------------------------------------------- */

/* round(atan(2^-i) / (2 pi) * 2^40), i = 0..35 (tools/fixed/gen_tables.py) */
#define PRV_CORDIC_STEPS 36u
static const int64_t prv_atan_tab[PRV_CORDIC_STEPS] = {
    137438953472, 81134951838, 42869480287, 21761217566,
    10922836750, 5466743129, 2734038620, 1367102738,
    683561799, 341782203, 170891265, 85445653,
    42722829, 21361415, 10680707, 5340354,
    2670177, 1335088, 667544, 333772,
    166886, 83443, 41722, 20861,
    10430, 5215, 2608, 1304,
    652, 326, 163, 81,
    41, 20, 10, 5,
};

/* atan(y / x) for 0 <= y <= x, x in [2^60, 2^61), in units of 2^-40 turn: CORDIC vectoring. The
 * residual after 36 steps is below atan(2^-35) (0.02 BAM32 units), the table's rounding below
 * 18 * 2^-40 turn (0.07 units); x stays below 2^62.3 (gain 1.65 of a vector up to sqrt 2 * 2^61).
 * Each step is x += sgn(y) floor(y / 2^i), y -= sgn(y) floor(x / 2^i), z += sgn(y) atan(2^-i)
 * (sgn(0) = 1), written without branches on the two's-complement words: m is all ones for y < 0,
 * (v ^ m) - m is v or -v, and floor(y / 2^i) = ((y ^ m) >> i) ^ m (the complement's shift for a
 * negative y). x never decreases (x > 0: its shift is the logical one), and every value fits its
 * signed type, so the words modulo 2^64 are the exact values. */
static int64_t prv_cordic_atan(uint64_t x, uint64_t y)
{
    uint64_t z = 0u;
    for (unsigned i = 0u; i < PRV_CORDIC_STEPS; ++i) {
        const uint64_t m = (uint64_t)0u - (y >> 63);
        const uint64_t xs = x >> i;
        x += ((y ^ m) >> i) - m;  /* sgn(y) floor(y / 2^i) */
        y -= (xs ^ m) - m;
        z += ((uint64_t)prv_atan_tab[i] ^ m) - m;
    }
    return prv_u64_to_i64(z);
}

LLOC_FX_OUTLINE lloc_bam32_t lloc_fx_atan2(int64_t y, int64_t x)
{
    const uint64_t ux = prv_abs64(x);
    const uint64_t uy = prv_abs64(y);
    if (ux == 0u && uy == 0u) {
        return 0;
    }
    /* first octant: the larger magnitude is the x of the CORDIC, scaled into [2^60, 2^61) */
    const bool swap = uy > ux;
    const uint64_t big = swap ? uy : ux;
    const uint64_t small = swap ? ux : uy;
    const unsigned bl = lloc_fx_u64_bitlen(big);
    uint64_t bx;
    uint64_t by;
    if (bl <= 61u) {
        const unsigned sh = 61u - bl;
        bx = big << sh;
        by = small << sh;
    } else {  /* at most 3 bits off (big <= 2^63: no carry out); rounding keeps the ratio to 2^-60 */
        const unsigned sh = bl - 61u;
        bx = prv_urshr64(big, sh);
        by = prv_urshr64(small, sh);
        if (bx > ((uint64_t)1u << 61)) {
            bx = (uint64_t)1u << 61;
        }
        by = by > bx ? bx : by;
    }
    int64_t t = prv_cordic_atan(bx, by);            /* [0, 2^37]: 0 .. pi/4 */
    const int64_t quarter = (int64_t)274877906944;  /* pi/2 in 2^-40 turn: 2^38 */
    if (swap) {
        t = quarter - t;
    }
    /* quadrant from the signs: [0, pi/2] -> (-pi, pi] */
    if (x < 0) {
        t = 2 * quarter - t;
    }
    if (y < 0) {
        t = -t;
    }
    /* to BAM32, modulo one turn (+pi becomes -2^31) */
    return lloc_fx_bam32_from_i64(lloc_fx_rshr64(t, 8u));
}

/* lloc_fx_angle_add, _sub and lloc_fx_bam32_from_i64 are in fixed.h (inline: one instruction) */

/* ---- the 62-bit mantissa number ------------------------------------------------------------ */

#define PRV_XF_MBITS 62u                          /* |m| in [2^61, 2^62) */
#define PRV_XF_TOP ((int64_t)0x3FFFFFFFFFFFFFFF)   /* 2^62 - 1 */

/* *r = (-1)^neg (hi 2^64 + lo) 2^e, normalised; saturates beyond the exponent range. */
static void prv_xf_norm(lloc_fx_xf_t *r, bool neg, uint64_t hi, uint64_t lo, int32_t e, lloc_fx_stats_t *st)
{
    const unsigned bl = hi != 0u ? 64u + lloc_fx_u64_bitlen(hi) : lloc_fx_u64_bitlen(lo);
    if (bl == 0u) {
        r->m = 0;
        r->e = 0;
        return;
    }
    int32_t ee = e;
    if (bl > PRV_XF_MBITS) {
        const unsigned sh = bl - PRV_XF_MBITS;
        prv_w_rshr(&hi, &lo, sh);  /* <= 2^62: hi is 0 */
        ee += (int32_t)sh;
        if ((lo >> PRV_XF_MBITS) != 0u) {  /* rounding carried into a new bit: 2^62 */
            lo >>= 1;
            ee += 1;
        }
    } else {
        prv_w_shl(&hi, &lo, PRV_XF_MBITS - bl);
        ee -= (int32_t)(PRV_XF_MBITS - bl);
    }
    if (ee > LLOC_FX_XF_EMAX) {
        if (st != NULL) {
            prv_overflow(st);
        }
        r->m = neg ? -PRV_XF_TOP : PRV_XF_TOP;
        r->e = LLOC_FX_XF_EMAX;
        return;
    }
    if (ee < -LLOC_FX_XF_EMAX) {
        r->m = 0;  /* below 2^-3938: zero (no quantity of ours comes near) */
        r->e = 0;
        return;
    }
    const int64_t m = (int64_t)lo;  /* < 2^62 */
    r->m = neg ? -m : m;
    r->e = ee;
}

LLOC_FX_OUTLINE void lloc_fx_xf_from_i128(lloc_fx_xf_t *r, lloc_fx_i128_t v, int32_t frac)
{
    uint64_t hi = v.hi;
    uint64_t lo = v.lo;
    const bool neg = (hi >> 63) != 0u;
    if (neg) {
        prv_w_neg(&hi, &lo);  /* the magnitude, unsigned */
    }
    prv_xf_norm(r, neg, hi, lo, -frac, NULL);
}

LLOC_FX_OUTLINE void lloc_fx_xf_from_i64(lloc_fx_xf_t *r, int64_t v, int32_t frac)
{
    prv_xf_norm(r, v < 0, 0u, prv_abs64(v), -frac, NULL);
}

void lloc_fx_xf_neg(lloc_fx_xf_t *r, const lloc_fx_xf_t *a)
{
    r->m = -a->m;
    r->e = a->e;
}

LLOC_FX_OUTLINE void lloc_fx_xf_mul(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st)
{
    const int64_t am = a->m;
    const int64_t bm = b->m;
    const int32_t e = a->e + b->e;
    if (am == 0 || bm == 0) {
        r->m = 0;
        r->e = 0;
        return;
    }
    const lloc_fx_i128_t p = lloc_fx_u128_mul_u64(prv_abs64(am), prv_abs64(bm));
    prv_xf_norm(r, (am < 0) != (bm < 0), p.hi, p.lo, e, st);
}

LLOC_FX_OUTLINE void lloc_fx_xf_div(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st)
{
    const int64_t am = a->m;
    const int64_t bm = b->m;
    const int32_t e = a->e - b->e - 62;
    if (bm == 0) {
        prv_div_zero(st);
        r->m = am == 0 ? 0 : (am < 0 ? -PRV_XF_TOP : PRV_XF_TOP);
        r->e = am == 0 ? 0 : LLOC_FX_XF_EMAX;
        return;
    }
    if (am == 0) {
        r->m = 0;
        r->e = 0;
        return;
    }
    /* (|ma| 2^62) / |mb| in (2^61, 2^63) (both mantissas in [2^61, 2^62)), rounded to nearest */
    const uint64_t den = prv_abs64(bm);
    const uint64_t num = prv_abs64(am);
    uint64_t rem;
    uint64_t q = lloc_fx_udiv128_u64(num >> 2, num << 62, den, &rem);  /* num / 4 < den */
    if (rem >= den - rem) {
        q++;  /* q < 2^63: no carry out */
    }
    const lloc_fx_i128_t qq = lloc_fx_i128_make(0u, q);
    prv_xf_norm(r, (am < 0) != (bm < 0), qq.hi, qq.lo, e, st);
}

LLOC_FX_OUTLINE void lloc_fx_xf_add(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st)
{
    /* the one with the larger exponent first */
    const bool swap = a->e < b->e;
    const int64_t am = swap ? b->m : a->m;
    const int32_t ae = swap ? b->e : a->e;
    const int64_t bm = swap ? a->m : b->m;
    const int32_t be = swap ? a->e : b->e;
    if (am == 0 || bm == 0) {
        r->m = am == 0 ? bm : am;
        r->e = am == 0 ? be : ae;
        return;
    }
    const int32_t diff = ae - be;
    if (diff > 64) {
        r->m = am;  /* b is below 2^-3 of a's last bit */
        r->e = ae;
        return;
    }
    /* the exact sum at b's exponent, |a.m| 2^diff < 2^126, as sign and magnitude on two words */
    uint64_t hi = 0u;
    uint64_t lo = prv_abs64(am);
    prv_w_shl(&hi, &lo, (unsigned)diff);
    const uint64_t ub = prv_abs64(bm);
    bool neg = am < 0;
    if ((am < 0) == (bm < 0)) {
        lo += ub;
        hi += lo < ub ? 1u : 0u;
    } else if (prv_w_ge(hi, lo, 0u, ub)) {
        prv_w_sub(&hi, &lo, 0u, ub);
    } else {
        lo = ub - lo;  /* hi is 0 here */
        neg = !neg;
    }
    prv_xf_norm(r, neg, hi, lo, be, st);
}

LLOC_FX_OUTLINE void lloc_fx_xf_sub(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t nb;
    lloc_fx_xf_neg(&nb, b);
    lloc_fx_xf_add(r, a, &nb, st);
}

LLOC_FX_OUTLINE void lloc_fx_xf_sqrt(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, lloc_fx_stats_t *st)
{
    const int64_t m = a->m;
    const int32_t e = a->e;
    if (m <= 0) {
        if (m < 0) {
            prv_overflow(st);
        }
        r->m = 0;
        r->e = 0;
        return;
    }
    /* m 2^e = (m 2^L) 2^(e - L) with e - L even and m 2^L < 2^125 */
    const unsigned l = ((e % 2) != 0) ? 63u : 62u;
    uint64_t hi = 0u;
    uint64_t lo = (uint64_t)m;
    prv_w_shl(&hi, &lo, l);
    const uint64_t root = lloc_fx_isqrt128(lloc_fx_i128_make(hi, lo));
    prv_xf_norm(r, false, 0u, root, (e - (int32_t)l) / 2, st);
}

LLOC_FX_OUTLINE int64_t lloc_fx_xf_to_q(const lloc_fx_xf_t *a, int32_t frac, lloc_fx_stats_t *st)
{
    if (a->m == 0) {
        return 0;
    }
    const int32_t s = a->e + frac;
    if (s >= 0) {
        return lloc_fx_shl64(a->m, (unsigned)(s > 64 ? 64 : s), st);
    }
    return lloc_fx_rshr64(a->m, (unsigned)(-s > 64 ? 64 : -s));
}
