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

void lloc_ekf_fx_priv_mac(lloc_fx_i128_t *acc, int64_t a, int64_t b, lloc_fx_stats_t *st)
{
    const lloc_fx_i128_t p = lloc_fx_i128_mul_i64(a, b);
    const lloc_fx_i128_t s = lloc_fx_i128_add(*acc, p);
    const bool na = lloc_fx_i128_is_neg(*acc);
    if (na == lloc_fx_i128_is_neg(p) && na != lloc_fx_i128_is_neg(s)) {
        st->n_overflow++;  /* two of the same sign gave the other sign: beyond 2^127 */
        *acc = na ? lloc_fx_i128_make((uint64_t)1u << 63, 0u) : lloc_fx_i128_make(((uint64_t)1u << 63) - 1u, UINT64_MAX);
        return;
    }
    *acc = s;
}

int64_t lloc_ekf_fx_priv_q24(lloc_fx_i128_t acc, lloc_fx_stats_t *st)
{
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(acc, LLOC_EKF_FX_JF), st);
}

void lloc_ekf_fx_priv_jx(int64_t *out, int ldo, const int64_t *J, int ldj, const int64_t *X, int ldx,
                         int r, int n, int c, lloc_fx_stats_t *st)
{
    for (int i = 0; i < r; ++i) {
        for (int j = 0; j < c; ++j) {
            lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
            for (int l = 0; l < n; ++l) {
                lloc_ekf_fx_priv_mac(&acc, J[i * ldj + l], X[l * ldx + j], st);
            }
            out[i * ldo + j] = lloc_ekf_fx_priv_q24(acc, st);
        }
    }
}

void lloc_ekf_fx_priv_xcov_predict(int64_t *C, int ldc, int k, const int64_t *A9, lloc_fx_stats_t *st)
{
    for (int j = 0; j < k; ++j) {
        const int64_t c2 = C[2 * ldc + j];
        for (int i = 0; i < 2; ++i) {
            lloc_fx_i128_t acc = lloc_fx_i128_shl(lloc_fx_i128_from_i64(C[i * ldc + j]), LLOC_EKF_FX_JF, st);
            lloc_ekf_fx_priv_mac(&acc, A9[i * LLOC_NX + 2], c2, st);
            C[i * ldc + j] = lloc_ekf_fx_priv_q24(acc, st);
        }
    }
}

/* pivot > margin: p (a value in LSB, as xf) against the absolute and the relative margin of diag */
static bool prv_pivot_ok(const lloc_fx_xf_t *p, int64_t diag, lloc_fx_stats_t *st)
{
    const int64_t rel = lloc_fx_asr64(diag, PRV_PD_MARGIN_SHIFT);
    lloc_fx_xf_t m;
    lloc_fx_xf_from_i64(&m, (rel > PRV_PD_MARGIN_LSB ? rel : PRV_PD_MARGIN_LSB), 0);
    lloc_fx_xf_t d;
    lloc_fx_xf_sub(&d, p, &m, st);
    return d.m > 0;
}

/* The last pivot det / M2, det from its cofactor expansion (the cofactors exact in 128 bits, the
 * three products summed in the mantissa form); out of line: its frame and prv_pivot_ok's apart. */
#define P(i, j) P9[(i) * LLOC_NX + (j)]
static LLOC_EKF_FX_NOINLINE void prv_pivot2(const int64_t *P9, const lloc_fx_xf_t *xm2, lloc_fx_xf_t *d, lloc_fx_stats_t *st)
{
    /* det = P00 (P11 P22 - P12^2) - P01 (P01 P22 - P12 P02) + P02 (P01 P12 - P11 P02) */
    const int64_t row[3] = {P(0, 0), -P(0, 1), P(0, 2)};
    const int64_t cf[3][4] = {{P(1, 1), P(2, 2), P(1, 2), P(1, 2)}, {P(0, 1), P(2, 2), P(1, 2), P(0, 2)},
                              {P(0, 1), P(1, 2), P(1, 1), P(0, 2)}};
    lloc_fx_xf_t det = {0, 0};
    for (int k = 0; k < 3; ++k) {
        const lloc_fx_i128_t c = lloc_fx_i128_sub(lloc_fx_i128_mul_i64(cf[k][0], cf[k][1]), lloc_fx_i128_mul_i64(cf[k][2], cf[k][3]));
        lloc_fx_xf_t t;
        lloc_fx_xf_t a;
        lloc_fx_xf_from_i128(&t, c, 0);
        lloc_fx_xf_from_i64(&a, row[k], 0);
        lloc_fx_xf_mul(&t, &a, &t, st);
        lloc_fx_xf_add(&det, &det, &t, st);
    }
    lloc_fx_xf_div(d, &det, xm2, st);
}

/*
 * LDL^T pivots of a symmetric 3x3 from its leading minors: d0 = P00, d1 = M2 / P00 with the 2x2
 * minor M2 exact in 128 bits, d2 = det / M2 with the determinant from its cofactor expansion
 * (the cofactors exact in 128 bits, the three products summed in the 61-bit mantissa form).
 */
bool lloc_ekf_fx_priv_pd3(const int64_t *P9)
{
    lloc_fx_stats_t st = {0u, 0u};
    if (P(0, 1) != P(1, 0) || P(0, 2) != P(2, 0) || P(1, 2) != P(2, 1)) {
        return false;
    }
    if (P(0, 0) <= PRV_PD_MARGIN_LSB || P(1, 1) <= 0 || P(2, 2) <= 0 || P(0, 1) == LLOC_FX_I64_MIN) {
        return false;
    }
    const lloc_fx_i128_t m2 = lloc_fx_i128_sub(lloc_fx_i128_mul_i64(P(0, 0), P(1, 1)), lloc_fx_i128_mul_i64(P(0, 1), P(0, 1)));
    lloc_fx_xf_t xm2;
    lloc_fx_xf_t x00;
    lloc_fx_xf_t d;
    lloc_fx_xf_from_i128(&xm2, m2, 0);
    lloc_fx_xf_from_i64(&x00, P(0, 0), 0);
    lloc_fx_xf_div(&d, &xm2, &x00, &st);
    if (!prv_pivot_ok(&d, P(1, 1), &st)) {
        return false;
    }
    prv_pivot2(P9, &xm2, &d, &st);
    return prv_pivot_ok(&d, P(2, 2), &st) && st.n_overflow == 0u && st.n_div_zero == 0u;
}
#undef P

int64_t lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_bam32_t a)
{
    /* |a| <= 2^31 times 2^61: exact in 128 bits, one rounding; the result < 2^60 always fits */
    lloc_fx_stats_t st = {0u, 0u};
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(lloc_fx_i128_mul_i64(a, PRV_BAM2MRAD_Q56), 56u), &st);
}

lloc_bam32_t lloc_ekf_fx_priv_mrad_to_bam(const lloc_fx_xf_t *mrad, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t k;
    lloc_fx_xf_t b;
    lloc_fx_xf_from_i64(&k, PRV_MRAD2BAM_Q40, 40);
    lloc_fx_xf_mul(&b, mrad, &k, st);
    /* a correction of more than 2^62 units (10^9 turns) saturates, counted; modulo a turn after */
    return lloc_fx_bam32_from_i64(lloc_fx_xf_to_q(&b, 0, st));
}

/* 2^72 / 1000, rounded */
#define PRV_INV1000_Q72 ((int64_t)4722366482869645214)

int64_t lloc_ekf_fx_priv_div1000(lloc_fx_i128_t x, unsigned sh, lloc_fx_stats_t *st)
{
    const int64_t y = lloc_fx_i128_to_i64(lloc_fx_i128_rshr(x, sh), st);
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(lloc_fx_i128_mul_i64(y, PRV_INV1000_Q72), 72u), st);
}

void lloc_ekf_fx_priv_slots_free(lloc_ekf_fx_consider_t *cs)
{
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        (void)memset(cs->slot[i].C, 0, sizeof cs->slot[i].C);
        cs->slot[i].map_idx = LLOC_EKF_SLOT_FREE;
        cs->slot[i].used = 0u;
    }
    cs->stamp = 0u;
}
