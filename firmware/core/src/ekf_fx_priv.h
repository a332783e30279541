/* Helpers shared by the fixed-point EKF's files (ekf_fx.c, ekf_fx_update.c, ekf_fx_mat.c); not a
 * public interface. Formats: covariances Q40.24, Jacobians Q24.40 (ekf_fx.h). */
#ifndef LINELOC_EKF_FX_PRIV_H
#define LINELOC_EKF_FX_PRIV_H

#include "lineloc/ekf_fx.h"

#define LLOC_EKF_FX_CF 24u  /* fraction bits of a covariance (Q40.24) */
#define LLOC_EKF_FX_JF 40u  /* fraction bits of a Jacobian (Q24.40) */
#define LLOC_EKF_FX_J_ONE ((int64_t)1099511627776)  /* 1.0 in Q24.40 (2^40) */

/* Kept out of line where inlining would put sibling frames on one chain (the stack of the F103,
 * docs/fixed-point-ekf.md, "On the Cortex-M3"); no effect on a result. */
#if defined(__GNUC__)
#define LLOC_EKF_FX_NOINLINE __attribute__((noinline))
#define LLOC_EKF_FX_INLINE inline __attribute__((always_inline))
#else
#define LLOC_EKF_FX_NOINLINE
#define LLOC_EKF_FX_INLINE inline
#endif
/* (-Os keeps a static inline function out of line: the few primitives of every product are forced
 * inline, the rest left to the compiler) */

/* The three operations every matrix product is made of, inline (a call each would cost as much
 * as the operation on the M3):
 *   lloc_ekf_fx_priv_mul128  the exact int64 x int64 product;
 *   lloc_ekf_fx_priv_mac     acc += a b, exact; a 128-bit signed overflow saturates acc and counts
 *                            in *st (never a wrap);
 *   lloc_ekf_fx_priv_q24     a Q64 accumulator (covariance x Jacobian) as Q40.24: rounded (half
 *                            up), saturated and counted. */
/* The exact product of two int64 as a two's-complement 128-bit value, from 32-bit limbs (four
 * UMULL on the M3, no call): the unsigned product of the bit patterns, then 2^64 b subtracted for
 * a < 0 and 2^64 a for b < 0. */
static LLOC_EKF_FX_INLINE void lloc_ekf_fx_priv_mul128(int64_t a, int64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t ua = (uint64_t)a;
    const uint64_t ub = (uint64_t)b;
    const uint32_t a0 = (uint32_t)ua;
    const uint32_t a1 = (uint32_t)(ua >> 32);
    const uint32_t b0 = (uint32_t)ub;
    const uint32_t b1 = (uint32_t)(ub >> 32);
    const uint64_t p00 = (uint64_t)a0 * b0;
    const uint64_t p01 = (uint64_t)a0 * b1;
    const uint64_t p10 = (uint64_t)a1 * b0;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
    uint64_t h = (uint64_t)a1 * b1 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
    if (a < 0) {
        h -= ub;
    }
    if (b < 0) {
        h -= ua;
    }
    *hi = h;
    *lo = (p00 & 0xFFFFFFFFu) | (mid << 32);
}

static inline void lloc_ekf_fx_priv_mac(lloc_fx_i128_t *acc, int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    if (a == 0 || b == 0) {
        return;  /* the Jacobians are sparse (H of a heading: two zeros of three) */
    }
    uint64_t ph;
    uint64_t pl;
    lloc_ekf_fx_priv_mul128(a, b, &ph, &pl);
    const uint64_t lo = acc->lo + pl;
    const uint64_t hi = acc->hi + ph + (lo < pl ? 1u : 0u);
    const uint64_t sa = acc->hi >> 63;
    if (sa == (ph >> 63) && sa != (hi >> 63)) {
        st->n_overflow++;  /* two of the same sign gave the other sign: beyond 2^127 */
        *acc = sa != 0u ? lloc_fx_i128_make((uint64_t)1u << 63, 0u) : lloc_fx_i128_make(((uint64_t)1u << 63) - 1u, UINT64_MAX);
        return;
    }
    acc->hi = hi;
    acc->lo = lo;
}

static inline int64_t lloc_ekf_fx_priv_q24(lloc_fx_i128_t acc, lloc_fx_stats_t *st)
{
    /* + 2^39, then the bits 40..103: rounded half up; it fits when bits 103..127 are all equal */
    const uint64_t half = (uint64_t)1u << 39;
    const uint64_t lo = acc.lo + half;
    /* cppcheck-suppress knownConditionTrueFalse ; false only where a caller's acc is known small */
    const uint64_t hi = acc.hi + (lo < acc.lo ? 1u : 0u);  /* the carry */
    const uint64_t top = hi >> 39;  /* 25 bits */
    if (top != 0u && top != 0x1FFFFFFu) {
        st->n_overflow++;
        return (hi >> 63) != 0u ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    const uint64_t q = (lo >> 40) | (hi << 24);
    return q <= (uint64_t)LLOC_FX_I64_MAX ? (int64_t)q : -(int64_t)(~q) - 1;  /* two's complement, no UB */
}


/* round(v / 2^s) of a two's-complement 128-bit v = hi 2^64 + lo, s <= 127, as int64 (half up);
 * saturated and counted when it does not fit. Inline: the generic 128-bit shift and conversion of
 * fixed.c cost 150 instructions on the M3, this about 30. */
static inline int64_t lloc_ekf_fx_priv_rshr_i64(uint64_t hi, uint64_t lo, unsigned s, lloc_fx_stats_t *st)
{
    if (s > 0u) {  /* + 2^(s-1) */
        const unsigned sh = s - 1u;
        uint64_t h = 0u;
        uint64_t l = 0u;
        if (sh >= 64u) {
            const unsigned k = sh - 64u;
            h = (uint64_t)1u << k;
        } else {
            l = (uint64_t)1u << sh;
        }
        lo += l;
        hi += h + (lo < l ? 1u : 0u);
    }
    /* q = bits s .. s + 63; it fits when the bits from s + 63 up are all equal (the sign) */
    uint64_t q;
    bool ok = true;
    if (s == 0u) {
        q = lo;
        ok = hi == ((lo >> 63) != 0u ? UINT64_MAX : 0u);
    } else if (s < 64u) {
        const unsigned sm1 = s - 1u;
        const unsigned rest = 64u - s;
        const uint64_t top = hi >> sm1;  /* 65 - s bits */
        q = (lo >> s) | (hi << rest);
        ok = top == 0u || top == (UINT64_MAX >> sm1);
    } else {  /* |q| < 2^(127 - s) <= 2^63: always fits */
        const unsigned k = s - 64u;
        q = k == 0u ? hi : (((hi >> 63) != 0u) ? ~(~hi >> k) : hi >> k);
    }
    if (!ok) {
        st->n_overflow++;
        return (hi >> 63) != 0u ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    return q <= (uint64_t)LLOC_FX_I64_MAX ? (int64_t)q : -(int64_t)(~q) - 1;
}

/* a + b, saturated and counted (inline: lloc_fx_add64 is a call) */
static inline int64_t lloc_ekf_fx_priv_add(int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    if ((b > 0 && a > LLOC_FX_I64_MAX - b) || (b < 0 && a < LLOC_FX_I64_MIN - b)) {
        st->n_overflow++;
        return b > 0 ? LLOC_FX_I64_MAX : LLOC_FX_I64_MIN;
    }
    return a + b;
}

static inline int64_t lloc_ekf_fx_priv_sub(int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    if ((b < 0 && a > LLOC_FX_I64_MAX + b) || (b > 0 && a < LLOC_FX_I64_MIN + b)) {
        st->n_overflow++;
        return b < 0 ? LLOC_FX_I64_MAX : LLOC_FX_I64_MIN;
    }
    return a - b;
}

/* round(a b / 2^s), s <= 127: the product of two Q numbers, inline (lloc_fx_mul64 costs 230). */
static inline int64_t lloc_ekf_fx_priv_mulq(int64_t a, int64_t b, unsigned s, lloc_fx_stats_t *st)
{
    uint64_t hi;
    uint64_t lo;
    lloc_ekf_fx_priv_mul128(a, b, &hi, &lo);
    return lloc_ekf_fx_priv_rshr_i64(hi, lo, s, st);
}

/* out = J X for 3x3 row-major matrices, J Q24.40, X Q40.24, each entry rounded once; out must not
 * alias X. */
void lloc_ekf_fx_priv_jx33(int64_t *out, const int64_t *J, const int64_t *X, lloc_fx_stats_t *st);

/* C <- A C for a 3 x k cross-covariance (stride ldc), A (3x3 row-major) = I but A[0][2], A[1][2]
 * (the motion's). */
void lloc_ekf_fx_priv_xcov_predict(int64_t *C, int ldc, int k, const int64_t *A9, lloc_fx_stats_t *st);

/* P (3x3 row-major) exactly symmetric with LDL^T pivots above the margin (docs/fixed-point-ekf.md,
 * "Guards"). */
bool lloc_ekf_fx_priv_pd3(const int64_t *P9);

/* A BAM32 angle (difference) in mrad, Q40.24; and a correction in mrad (Q40.24) as BAM32 units. */
int64_t lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_bam32_t a);
lloc_bam32_t lloc_ekf_fx_priv_mrad_q24_to_bam(int64_t mrad_q24, lloc_fx_stats_t *st);

/* round(x / (1000 2^sh)): x rounded to 2^sh, then times 2^72 / 1000 (no division; within 1 LSB) */
int64_t lloc_ekf_fx_priv_div1000(lloc_fx_i128_t x, unsigned sh, lloc_fx_stats_t *st);

/* A gain as integers: K[i][a] = k[i][a] 2^e[a] (K in milli-units per milli-unit), |k| < 2^62, each
 * column on one exponent: the many products of the covariance, state and consider updates are then
 * exact 128-bit ones with one rounding each, not mantissa operations. */
typedef struct {
    int64_t k[LLOC_NX][2];
    int32_t e[2];
    int m;
    /* the same on one exponent ec for both columns (kc = k 2^(e - ec)), when the columns' exponents
     * differ by at most LLOC_EKF_FX_GAIN_SPREAD bits (common = 1): one shift per entry of K v */
    int64_t kc[LLOC_NX][2];
    int32_t ec;
    uint8_t common;
} lloc_ekf_fx_gain_t;

/* Up to 30 bits between the columns' exponents a column keeps 32 bits and more of its own: the
 * consider cross-covariances are updated with 2^-32 relative error per term (float keeps 24). */
#define LLOC_EKF_FX_GAIN_SPREAD 30
/* kc, ec, common from k and e */
void lloc_ekf_fx_priv_gain_common(lloc_ekf_fx_gain_t *g);
/* round(sum_a K[i][a] v[a]) for v in Q40.24: Q40.24, each term rounded once, saturated and counted */
int64_t lloc_ekf_fx_priv_gain_apply(const lloc_ekf_fx_gain_t *g, int i, const int64_t v[2], lloc_fx_stats_t *st);

/* Free every map-line slot. */
void lloc_ekf_fx_priv_slots_free(lloc_ekf_fx_consider_t *cs);

#endif /* LINELOC_EKF_FX_PRIV_H */
