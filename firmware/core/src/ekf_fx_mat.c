/* The fixed-point EKF's small matrix arithmetic: exact 128-bit products of Q40.24 covariances and
 * Q24.40 Jacobians, one rounding per entry, saturation counted (docs/fixed-point-ekf.md). */
#include "ekf_fx_priv.h"

#include <string.h>

/* 2000 pi / 2^8 in Q56: mrad per BAM32 unit times 2^24 (for Q40.24), 60-digit arithmetic */
#define PRV_BAM2MRAD_Q56 ((int64_t)1768559438007110069)
/* 2^32 / (2000 pi) in Q40: BAM32 units per mrad */
#define PRV_MRAD2BAM_Q40 ((int64_t)751587968840192314)

/* PD margin: every LDL^T pivot above this many LSB (2.4e-7 mm^2 / mrad^2) and above 2^-48 of
 * its diagonal entry; the relative part covers the 61-bit mantissa's rounding of the 3x3
 * determinant (2^-60 relative), the absolute part the rounding of P's entries (0.5 LSB each). */
#define PRV_PD_MARGIN_LSB 4
#define PRV_PD_MARGIN_SHIFT 48u

/* ---- the primitives of every product (ekf_fx_priv.h) ---------------------------------------- */

/* The exact product of two int64 as a two's-complement 128-bit value, from 32-bit limbs (four
 * UMULL on the M3, no call): the unsigned product of the bit patterns, then 2^64 b subtracted for
 * a < 0 and 2^64 a for b < 0. */
static LLOC_EKF_FX_INLINE void prv_mul128(int64_t a, int64_t b, uint64_t *hi, uint64_t *lo)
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

lloc_fx_i128_t lloc_ekf_fx_priv_mul(int64_t a, int64_t b)
{
    return lloc_fx_i128_mul_i64(a, b);
}

unsigned lloc_ekf_fx_priv_bits(lloc_fx_i128_t v)
{
    return lloc_fx_u128_bitlen(lloc_fx_i128_abs(v));
}

void lloc_ekf_fx_priv_mac(lloc_fx_i128_t *acc, const int64_t *pa, const int64_t *pb, lloc_fx_stats_t *st)
{
    const int64_t a = *pa;
    const int64_t b = *pb;
    if (a == 0 || b == 0) {
        return;  /* the Jacobians are sparse (H of a heading: two zeros of three) */
    }
    uint64_t ph;
    uint64_t pl;
    prv_mul128(a, b, &ph, &pl);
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

int64_t lloc_ekf_fx_priv_q24(const lloc_fx_i128_t *pacc, lloc_fx_stats_t *st)
{
    const lloc_fx_i128_t acc = *pacc;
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


/* v >> k, arithmetic, of a 64-bit two's-complement pattern (k <= 63): ~(~v >> k) for v < 0, as
 * ((v ^ m) >> k) ^ m with m the sign mask (one variable 64-bit shift, not two) */
static LLOC_EKF_FX_INLINE uint64_t prv_asr_u64(uint64_t v, unsigned k)
{
    const uint64_t m = (v >> 63) != 0u ? UINT64_MAX : 0u;
    return ((v ^ m) >> k) ^ m;
}

/* round(v / 2^s) of a two's-complement 128-bit v = hi 2^64 + lo, s <= 127, as int64 (half up);
 * saturated and counted when it does not fit. The generic 128-bit shift and conversion of fixed.c
 * cost 150 instructions on the M3, this about 50. */
int64_t lloc_ekf_fx_priv_rshr_i64(const lloc_fx_i128_t *v, unsigned s, lloc_fx_stats_t *st)
{
    uint64_t h = v->hi;
    uint64_t l = v->lo;
    if (s > 64u) {  /* + 2^(s-1), modulo 2^128 */
        const unsigned k = s - 65u;
        h += (uint64_t)1u << k;
    } else if (s > 0u) {
        const unsigned k = s - 1u;
        const uint64_t half = (uint64_t)1u << k;
        l += half;
        h += l < half ? 1u : 0u;
    } else {
        /* s = 0: exact */
    }
    /* s >= 64: q = h >> (s - 64), |q| < 2^(127 - s) <= 2^63: always fits; else q = bits s .. s + 63,
     * and it fits when the bits above, h >> s, are its sign */
    const uint64_t a = prv_asr_u64(h, s >= 64u ? s - 64u : s);
    uint64_t q = a;
    if (s < 64u) {
        const unsigned rest = 64u - s;  /* (s = 0: unused) */
        q = s == 0u ? l : (l >> s) | (h << rest);
        if (a != ((q >> 63) != 0u ? UINT64_MAX : 0u)) {
            st->n_overflow++;
            return (h >> 63) != 0u ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
        }
    }
    return q <= (uint64_t)LLOC_FX_I64_MAX ? (int64_t)q : -(int64_t)(~q) - 1;
}

/* round(a b / 2^s), s <= 127: the product of two Q numbers (lloc_fx_mul64 costs 230). The exact
 * product is lloc_ekf_fx_priv_mac's into a zero accumulator (one product below 2^126: no
 * saturation; a zero factor leaves the zero), so the limb product has one body. */
int64_t lloc_ekf_fx_priv_mulq(int64_t a, int64_t b, unsigned s, lloc_fx_stats_t *st)
{
    lloc_fx_i128_t p = {0u, 0u};
    lloc_ekf_fx_priv_mac(&p, &a, &b, st);
    return lloc_ekf_fx_priv_rshr_i64(&p, s, st);
}

void lloc_ekf_fx_priv_jx33(int64_t *out, const int64_t *J, const int64_t *X, lloc_fx_stats_t *st)
{
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
            for (int l = 0; l < LLOC_NX; ++l) {
                lloc_ekf_fx_priv_mac(&acc, &J[i * LLOC_NX + l], &X[l * LLOC_NX + j], st);
            }
            out[i * LLOC_NX + j] = lloc_ekf_fx_priv_q24(&acc, st);
        }
    }
}

void lloc_ekf_fx_priv_xcov_predict(int64_t *C, int ldc, int k, const int64_t *A9, lloc_fx_stats_t *st)
{
    for (int j = 0; j < k; ++j) {
        const int64_t c2 = C[2 * ldc + j];
        for (int i = 0; i < 2; ++i) {
            C[i * ldc + j] = lloc_fx_add64(C[i * ldc + j], lloc_ekf_fx_priv_mulq(A9[i * LLOC_NX + 2], c2, LLOC_EKF_FX_JF, st), st);
        }
    }
}

/* the margin of a pivot: max(4 LSB, 2^-48 of its diagonal entry) */
static int64_t prv_margin(int64_t diag)
{
    const int64_t rel = lloc_fx_asr64(diag, PRV_PD_MARGIN_SHIFT);
    return rel > PRV_PD_MARGIN_LSB ? rel : PRV_PD_MARGIN_LSB;
}

/* The last pivot's test det > margin M2 (det / M2 is the pivot; M2 > 0), det from its cofactor
 * expansion: the cofactors exact in 128 bits, brought with M2 to one 62-bit scale, the sum exact;
 * no division. Out of line: its frame apart from the caller's. */
#define PRV_P(i, j) P9[(i) * LLOC_NX + (j)]
static LLOC_FX_NOINLINE bool prv_pivot2_ok(const int64_t *P9, lloc_fx_i128_t m2, lloc_fx_stats_t *st)
{
    /* det = P00 (P11 P22 - P12^2) - P01 (P01 P22 - P12 P02) + P02 (P01 P12 - P11 P02): the row's
     * entries (P01 negated) times the cofactors a b - c d, their indices into P9 */
    static const uint8_t cf[3][4] = {{4u, 8u, 5u, 5u}, {1u, 8u, 5u, 2u}, {1u, 5u, 4u, 2u}};
    lloc_fx_i128_t c[3];
    unsigned bits = lloc_ekf_fx_priv_bits(m2);
    for (int k = 0; k < 3; ++k) {
        lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
        const int64_t neg = -P9[cf[k][2]];
        lloc_ekf_fx_priv_mac(&acc, &P9[cf[k][0]], &P9[cf[k][1]], st);
        lloc_ekf_fx_priv_mac(&acc, &neg, &P9[cf[k][3]], st);  /* |.| < 2^127: exact */
        c[k] = acc;
        const unsigned b = lloc_ekf_fx_priv_bits(acc);
        bits = b > bits ? b : bits;
    }
    /* the cofactors and M2 on one scale of 62 bits (relative 2^-61 of the largest), then
     * det - margin M2 exact in 128 bits: 3 products below 2^125 and one below 2^125 */
    const unsigned sh = bits > 62u ? bits - 62u : 0u;
    lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
    for (int k = 0; k < 3; ++k) {
        const int64_t row = k == 1 ? -P9[1] : P9[k];
        const int64_t cs = lloc_ekf_fx_priv_rshr_i64(&c[k], sh, st);
        lloc_ekf_fx_priv_mac(&acc, &row, &cs, st);
    }
    const int64_t mneg = -prv_margin(PRV_P(2, 2));
    const int64_t m2s = lloc_ekf_fx_priv_rshr_i64(&m2, sh, st);
    lloc_ekf_fx_priv_mac(&acc, &mneg, &m2s, st);
    return !lloc_fx_i128_is_neg(acc) && !lloc_fx_i128_is_zero(acc);
}

/*
 * LDL^T pivots of a symmetric 3x3 from its leading minors, each test without a division:
 * d0 = P00 > margin; d1 = M2 / P00 > margin as M2 > margin P00 with the 2x2 minor M2 exact in
 * 128 bits; d2 = det / M2 > margin as det > margin M2 (prv_pivot2_ok).
 */
bool lloc_ekf_fx_priv_pd3(const int64_t *P9)
{
    lloc_fx_stats_t st = {0u, 0u};
    /* exactly symmetric, no off-diagonal entry INT64_MIN (their negation is taken): the three
     * pairs (01, 10), (02, 20), (12, 21) by their indices (a loop: one test, not six) */
    static const uint8_t off[3][2] = {{1u, 3u}, {2u, 6u}, {5u, 7u}};
    for (int k = 0; k < 3; ++k) {
        if (P9[off[k][0]] != P9[off[k][1]] || P9[off[k][0]] == LLOC_FX_I64_MIN) {
            return false;
        }
    }
    if (PRV_P(0, 0) <= PRV_PD_MARGIN_LSB || PRV_P(1, 1) <= 0 || PRV_P(2, 2) <= 0) {
        return false;
    }
    const lloc_fx_i128_t m2 = lloc_fx_i128_sub(lloc_ekf_fx_priv_mul(PRV_P(0, 0), PRV_P(1, 1)), lloc_ekf_fx_priv_mul(PRV_P(0, 1), PRV_P(0, 1)));
    if (lloc_fx_i128_cmp(m2, lloc_ekf_fx_priv_mul(prv_margin(PRV_P(1, 1)), PRV_P(0, 0))) <= 0) {
        return false;
    }
    return prv_pivot2_ok(P9, m2, &st) && st.n_overflow == 0u && st.n_div_zero == 0u;
}
#undef PRV_P

int64_t lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_bam32_t a)
{
    /* |a| <= 2^31 times 2^61: exact in 128 bits, one rounding; the result < 2^60 always fits */
    lloc_fx_stats_t st = {0u, 0u};
    return lloc_fx_mul64(a, PRV_BAM2MRAD_Q56, 56u, &st);
}

lloc_bam32_t lloc_ekf_fx_priv_mrad_q24_to_bam(int64_t mrad_q24, lloc_fx_stats_t *st)
{
    /* Q24 mrad times BAM32 units per mrad (Q40): a correction of 2^63 units saturates, counted;
     * modulo a turn after */
    return lloc_fx_bam32_from_i64(lloc_ekf_fx_priv_mulq(mrad_q24, PRV_MRAD2BAM_Q40, 64u, st));
}

int64_t lloc_ekf_fx_priv_gain_apply(const lloc_ekf_fx_gain_t *g, int i, const int64_t v[2], lloc_fx_stats_t *st)
{
    int64_t out = 0;
    for (int a = 0; a < g->m; ++a) {
        const int32_t e = g->e[a];
        int64_t term;
        if (e <= 0) {  /* always, but for gains of 2^61 and more */
            term = lloc_ekf_fx_priv_mulq(g->k[i][a], v[a], (unsigned)(e < -127 ? 127 : -e), st);
        } else {
            term = lloc_fx_i128_to_i64(lloc_fx_i128_shl(lloc_ekf_fx_priv_mul(g->k[i][a], v[a]), (unsigned)(e > 127 ? 127 : e), st), st);
        }
        out = lloc_fx_add64(out, term, st);
    }
    return out;
}

void lloc_ekf_fx_priv_gain_common(lloc_ekf_fx_gain_t *g)
{
    const int32_t ec = (g->m == 2 && g->e[1] > g->e[0]) ? g->e[1] : g->e[0];
    g->ec = ec;
    g->common = 1u;
    for (int a = 0; a < g->m; ++a) {
        const int32_t d = ec - g->e[a];
        if (d > LLOC_EKF_FX_GAIN_SPREAD) {
            g->common = 0u;
        }
        for (int i = 0; i < LLOC_NX; ++i) {
            g->kc[i][a] = d > 63 ? 0 : lloc_fx_rshr64(g->k[i][a], (unsigned)d);
        }
    }
}

/* 2^72 / 1000, rounded */
#define PRV_INV1000_Q72 ((int64_t)4722366482869645214)

int64_t lloc_ekf_fx_priv_div1000(const lloc_fx_i128_t *x, unsigned sh, lloc_fx_stats_t *st)
{
    const int64_t y = lloc_ekf_fx_priv_rshr_i64(x, sh, st);
    return lloc_ekf_fx_priv_mulq(y, PRV_INV1000_Q72, 72u, st);
}

int64_t lloc_ekf_fx_priv_mul_div1000(int64_t a, int64_t b, unsigned sh, lloc_fx_stats_t *st)
{
    const lloc_fx_i128_t p = lloc_fx_i128_mul_i64(a, b);
    return lloc_ekf_fx_priv_div1000(&p, sh, st);
}

void lloc_ekf_fx_priv_diag3(int64_t *A9, int64_t xy, int64_t th)
{
    for (int k = 0; k < LLOC_NX * LLOC_NX; ++k) {
        A9[k] = (k % (LLOC_NX + 1)) != 0 ? 0 : (k == LLOC_NX * LLOC_NX - 1 ? th : xy);
    }
}

void lloc_ekf_fx_priv_slots_free(lloc_ekf_fx_consider_t *cs)
{
    (void)memset(cs->slot_C, 0, sizeof cs->slot_C);
    lloc_ekf_slots_reset(&cs->slots);
}
