/* The fixed-point EKF's corrections (ekf.c's second half, function for function): the generic fused
 * update with consider blocks, the line, map-line and heading measurements, the map-line slots.
 * Formats, the update's form and the guards: docs/fixed-point-ekf.md. */
#include "ekf_fx_priv.h"

#include <string.h>

/* Floor of a measurement variance, absolute (the float build's is relative to H P H^T: float's
 * resolution is relative, Q40.24's absolute): 256 LSB = 1.5e-5 mm^2 / mrad^2 (3.9 um, 3.9 urad),
 * so an update always leaves its measured direction with a variance of hundreds of LSB. */
#define PRV_R_FLOOR_Q24 ((int64_t)256)
/* S positive definite: det S > 2^-40 S00 S11 (the float build: eps S00 S11) */
#define PRV_S_DET_SHIFT 40u

static void prv_rec_init(lloc_ekf_fx_rec_t *rec, uint8_t kind, uint8_t dim)
{
    (void)memset(rec, 0, sizeof *rec);
    rec->kind = kind;
    rec->dim = dim;
}

/* One consider block (ekf.c's prv_fx_blk_t): C = cov(pose error, c) (3 x k, stride ldc, Q24), Sig its
 * parameters' covariance (k x k, Q24), D = d(measurement)/d(c) (m x k, Q40). */
typedef lloc_ekf_fx_blk_t prv_fx_blk_t;  /* (public for lloc_ekf_fx_line_work_t) */

/* What one update computes before the gate. */
typedef struct {
    int m;
    int64_t U[LLOC_NX][2];   /* cov(pose error, innovation) = P H^T + Z, Q24 */
    int64_t Z[LLOC_NX][2];   /* sum of C D^T over the blocks */
    int64_t S[2][2];
    int64_t A[2][2];         /* S^-1 = A inv: A = adj(S) (Q24) and inv = 2^24 / det (Q48); m = 1: A = 1, inv = 2^24 / S */
    lloc_fx_xf_t inv;
    lloc_ekf_fx_gain_t G;    /* K = U S^-1 as integers (lloc_ekf_fx_gain_t) */
} prv_fx_terms_t;

/* Z = sum C D^T and the blocks' D Sig D^T into acc (Q64) */
static LLOC_FX_NOINLINE void prv_blocks(const prv_fx_blk_t *blk, int nb, int m, prv_fx_terms_t *t, lloc_fx_i128_t rt[2][2],
                       lloc_fx_stats_t *st)
{
    lloc_fx_i128_t z[LLOC_NX][2];
    for (int i = 0; i < LLOC_NX; ++i) {  /* (a loop, not memset: no library frame on this chain) */
        z[i][0] = lloc_fx_i128_make(0u, 0u);
        z[i][1] = lloc_fx_i128_make(0u, 0u);
    }
    for (int b = 0; b < nb; ++b) {
        const prv_fx_blk_t *q = &blk[b];
        for (int a = 0; a < m; ++a) {
            int64_t ds[3];  /* (D Sig)[a][.] */
            for (int j = 0; j < q->k; ++j) {
                lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
                for (int l = 0; l < q->k; ++l) {
                    lloc_ekf_fx_priv_mac(&acc, &q->D[a][l], &q->Sig[l * q->k + j], st);
                }
                ds[j] = lloc_ekf_fx_priv_q24(&acc, st);
            }
            for (int i = 0; i < LLOC_NX; ++i) {
                for (int j = 0; j < q->k; ++j) {
                    lloc_ekf_fx_priv_mac(&z[i][a], &q->C[i * q->ldc + j], &q->D[a][j], st);
                }
            }
            for (int c = 0; c < m; ++c) {
                for (int j = 0; j < q->k; ++j) {
                    lloc_ekf_fx_priv_mac(&rt[a][c], &ds[j], &q->D[c][j], st);
                }
            }
        }
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int a = 0; a < m; ++a) {
            t->Z[i][a] = lloc_ekf_fx_priv_q24(&z[i][a], st);
        }
    }
}

/* Step 1: U, Z and S = H P H^T + H Z + Z^T H^T + D Sig D^T + R (R's diagonal floored). */
static LLOC_FX_NOINLINE void prv_innovation_cov(const lloc_ekf_fx_t *ekf, const int64_t *H, const lloc_fx_cov2_t *R,
                               const prv_fx_blk_t *blk, int nb, prv_fx_terms_t *t, lloc_fx_stats_t *st)
{
    const int m = t->m;
    lloc_fx_i128_t s[2][2];
    (void)memset(s, 0, sizeof s);  /* t->Z and t->U: zeroed with *t by prv_fuse, the one caller */
    prv_blocks(blk, nb, m, t, s, st);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int a = 0; a < m; ++a) {
            lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
            for (int j = 0; j < LLOC_NX; ++j) {
                lloc_ekf_fx_priv_mac(&acc, &ekf->P[i][j], &H[a * LLOC_NX + j], st);
            }
            t->U[i][a] = lloc_fx_add64(lloc_ekf_fx_priv_q24(&acc, st), t->Z[i][a], st);
        }
    }
    for (int a = 0; a < m; ++a) {
        for (int c = 0; c < m; ++c) {
            for (int j = 0; j < LLOC_NX; ++j) {
                lloc_ekf_fx_priv_mac(&s[a][c], &H[a * LLOC_NX + j], &t->U[j][c], st);  /* H P H^T + H Z */
                lloc_ekf_fx_priv_mac(&s[a][c], &t->Z[j][a], &H[c * LLOC_NX + j], st);  /* Z^T H^T */
            }
        }
    }
    const int64_t r_diag[2] = {R->aa, R->bb};
    for (int a = 0; a < m; ++a) {
        t->S[a][a] = lloc_fx_add64(lloc_ekf_fx_priv_q24(&s[a][a], st), r_diag[a] < PRV_R_FLOOR_Q24 ? PRV_R_FLOOR_Q24 : r_diag[a], st);
    }
    if (m == 2) {  /* the two orders' sum, halved in the one rounding: symmetric */
        const lloc_fx_i128_t both = lloc_fx_i128_add(lloc_fx_i128_asr(s[0][1], 1u), lloc_fx_i128_asr(s[1][0], 1u));
        t->S[0][1] = lloc_fx_add64(lloc_ekf_fx_priv_q24(&both, st), R->ab, st);
        t->S[1][0] = t->S[0][1];
    }
}

/* Step 2: S positive definite (else NOT_PD) and S^-1 = A inv with A = adj(S) (integers) and
 * inv = 2^24 / det S, the one division of the update, in the mantissa form. */
static LLOC_FX_NOINLINE lloc_status_t prv_invert(prv_fx_terms_t *t, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t num;
    lloc_fx_xf_t den;
    lloc_fx_xf_from_i64(&num, 1, -(int32_t)LLOC_EKF_FX_CF);  /* 2^24 */
    (void)memset(t->A, 0, sizeof t->A);
    lloc_fx_i128_t det = lloc_fx_i128_from_i64(t->S[0][0]);  /* m = 1: S itself, A = 1 */
    if (t->m == 1) {
        if (t->S[0][0] <= 0) {
            return LLOC_ERR_NOT_PD;
        }
        t->A[0][0] = 1;
    } else {
        const lloc_fx_i128_t d0 = lloc_ekf_fx_priv_mul(t->S[0][0], t->S[1][1]);
        det = lloc_fx_i128_sub(d0, lloc_ekf_fx_priv_mul(t->S[0][1], t->S[0][1]));  /* exact */
        if (t->S[0][0] <= 0 || t->S[1][1] <= 0 || lloc_fx_i128_cmp(det, lloc_fx_i128_asr(d0, PRV_S_DET_SHIFT)) <= 0) {
            return LLOC_ERR_NOT_PD;
        }
        t->A[0][0] = t->S[1][1];
        t->A[1][1] = t->S[0][0];
        t->A[0][1] = -t->S[0][1];  /* |S01| < sqrt(S00 S11): no INT64_MIN */
        t->A[1][0] = t->A[0][1];
    }
    lloc_fx_xf_from_i128(&den, det, 0);  /* (of a sign-extended int64: lloc_fx_xf_from_i64's value) */
    lloc_fx_xf_div(&t->inv, &num, &den, st);
    return LLOC_OK;
}

/* acc_b = sum_a x_a A[a][b] exact for the m columns b (a in order), and bits[b] raised to each
 * one's magnitude's bit length: one row of x A, shared by the gate's nu A and the gain's U A */
static void prv_row_adj(const prv_fx_terms_t *t, const int64_t x[2], lloc_fx_i128_t acc[2], unsigned bits[2], lloc_fx_stats_t *st)
{
    const int m = t->m == 2 ? 2 : 1;  /* (the dimension, as the analyzer can see it) */
    for (int b = 0; b < m; ++b) {
        acc[b] = lloc_fx_i128_make(0u, 0u);
        for (int a = 0; a < m; ++a) {
            lloc_ekf_fx_priv_mac(&acc[b], &x[a], &t->A[a][b], st);
        }
        const unsigned n = lloc_ekf_fx_priv_bits(acc[b]);
        bits[b] = n > bits[b] ? n : bits[b];
    }
}

/* w = sum_a x_a A[a][.] exact, brought to 62 bits: w_b 2^sh (the products and the gain below) */
static void prv_times_adj(const prv_fx_terms_t *t, const int64_t x[2], int64_t w[2], unsigned *sh, lloc_fx_stats_t *st)
{
    const int m = t->m == 2 ? 2 : 1;  /* (the dimension, as the analyzer can see it) */
    lloc_fx_i128_t acc[2] = {{0u, 0u}, {0u, 0u}};
    unsigned nb[2] = {0u, 0u};
    prv_row_adj(t, x, acc, nb, st);
    const unsigned bits = nb[1] > nb[0] ? nb[1] : nb[0];  /* (nb[1] stays 0 when m = 1) */
    *sh = bits > 62u ? bits - 62u : 0u;
    for (int b = 0; b < m; ++b) {
        w[b] = lloc_ekf_fx_priv_rshr_i64(&acc[b], *sh, st);
    }
}

/* Step 3: NIS = nu^T S^-1 nu = (nu^T A nu) inv 2^-24 against the gate; the decision on the Q40.24
 * integers. */
static LLOC_FX_NOINLINE lloc_status_t prv_gate(const prv_fx_terms_t *t, const int64_t nu[2], int64_t gate,
                                                  lloc_ekf_fx_rec_t *rec, lloc_fx_stats_t *st)
{
    int64_t w[2] = {0, 0};
    unsigned sh = 0u;
    prv_times_adj(t, nu, w, &sh, st);
    lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
    for (int b = 0; b < (t->m == 2 ? 2 : 1); ++b) {
        lloc_ekf_fx_priv_mac(&acc, &w[b], &nu[b], st);  /* >= 0: A is PD */
    }
    lloc_fx_xf_t nis;
    lloc_fx_xf_from_i128(&nis, acc, -(int32_t)sh);
    lloc_fx_xf_mul(&nis, &nis, &t->inv, st);  /* nu^T A nu inv = NIS 2^48: Q24 after 2^-24 */
    /* an NIS beyond Q40.24 (5.5e11) is a wild outlier, not an overflow of the filter: saturated
     * in the record, gated, not counted */
    lloc_fx_stats_t local = {0u, 0u};
    rec->nis = lloc_fx_xf_to_q(&nis, -(int32_t)LLOC_EKF_FX_CF, &local);
    /* for telemetry: nis / gate in Q40.24 by one 64-bit division (gate >= 1 LSB, validated);
     * an NIS of 2^15 and more saturates the ratio at 2^39 */
    const int64_t top = (int64_t)549755813888;  /* 2^39 */
    rec->test_ratio = rec->nis < top ? lloc_fx_sdiv64(rec->nis * LLOC_Q24_ONE + gate / 2, gate) : LLOC_FX_I64_MAX;
    return rec->nis > gate ? LLOC_ERR_GATE : LLOC_OK;
}

/* Step 4: the gain K = U S^-1 = (U A) inv as integers, column by column on one exponent
 * (lloc_ekf_fx_gain_t): N = U A exact in 128 bits on a 62-bit scale, times inv's 62-bit mantissa;
 * then P' = P - K U^T (= the Joseph form for this gain), upper triangle, mirrored: the subtraction
 * exact, each product exact and rounded once. */
static LLOC_FX_NOINLINE void prv_cov_update(const lloc_ekf_fx_t *ekf, prv_fx_terms_t *t, int64_t Pn[LLOC_NX][LLOC_NX],
                                               lloc_fx_stats_t *st)
{
    const int m = t->m;
    lloc_fx_i128_t acc[LLOC_NX][2];
    unsigned bits[2] = {0u, 0u};
    for (int i = 0; i < LLOC_NX; ++i) {
        prv_row_adj(t, t->U[i], acc[i], bits, st);
    }
    t->G.m = m;
    for (int b = 0; b < m; ++b) {
        /* N on a 62-bit scale, down or up: the column's largest k then has 61 bits of its own */
        const unsigned down = bits[b] > 62u ? bits[b] - 62u : 0u;
        const unsigned up = (bits[b] < 62u && bits[b] > 0u) ? 62u - bits[b] : 0u;
        for (int i = 0; i < LLOC_NX; ++i) {  /* k = round(N 2^(up - down) inv.m 2^-62), |k| < 2^62 */
            const int64_t n = lloc_fx_shl64(lloc_ekf_fx_priv_rshr_i64(&acc[i][b], down, st), up, st);
            t->G.k[i][b] = lloc_ekf_fx_priv_mulq(n, t->inv.m, 62u, st);
        }
        /* K = U A inv 2^-24 */
        t->G.e[b] = (int32_t)down - (int32_t)up + t->inv.e + 62 - (int32_t)LLOC_EKF_FX_CF;
    }
    for (int i = 0; m == 1 && i < LLOC_NX; ++i) {  /* a 1-d measurement: no second column */
        t->G.k[i][1] = 0;
    }
    t->G.e[1] = m == 1 ? t->G.e[0] : t->G.e[1];
    lloc_ekf_fx_priv_gain_common(&t->G);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = i; j < LLOC_NX; ++j) {
            Pn[i][j] = lloc_fx_sub64(ekf->P[i][j], lloc_ekf_fx_priv_gain_apply(&t->G, i, t->U[j], st), st);
            Pn[j][i] = Pn[i][j];
        }
    }
}

/* Step 5: x' = x + K nu (x, y in Q18.14 mm from the Q24 correction; theta by its BAM32 units). */
static LLOC_FX_NOINLINE void prv_state_update(const lloc_ekf_fx_t *ekf, const prv_fx_terms_t *t, const int64_t nu[2],
                                                 lloc_fx_pose_t *xn, lloc_fx_stats_t *st)
{
    const int32_t from[2] = {ekf->x.x_mm_q14, ekf->x.y_mm_q14};
    int32_t to[2];
    for (int i = 0; i < 2; ++i) {  /* x, y (LLOC_IX, LLOC_IY) */
        const int64_t d = lloc_ekf_fx_priv_gain_apply(&t->G, i, nu, st);
        to[i] = lloc_fx_sat32((int64_t)from[i] + lloc_fx_rshr64(d, 10u), st);
    }
    const int64_t dth = lloc_ekf_fx_priv_gain_apply(&t->G, LLOC_ITH, nu, st);
    xn->x_mm_q14 = to[0];
    xn->y_mm_q14 = to[1];
    xn->theta_bam32 = lloc_fx_angle_add(ekf->x.theta_bam32, lloc_ekf_fx_priv_mrad_q24_to_bam(dth, st));
}

/* C <- C - K V for one 3 x k block, V = H C (+ D Sig for the measurement's own blocks): the float
 * build's M C - K D Sig. By Cauchy-Schwarz |C'_ij| <= sqrt(P'_ii Sig_jj): it cannot saturate. */
static LLOC_FX_NOINLINE void prv_xcov_apply(int64_t *C, int ldc, int k, const int64_t *H, const prv_fx_blk_t *own,
                                               const prv_fx_terms_t *t, lloc_fx_stats_t *st)
{
    const lloc_ekf_fx_gain_t *g = &t->G;
    const bool common = g->common != 0u && g->ec <= 0;
    const unsigned sh = (unsigned)(g->ec < -127 ? 127 : -g->ec);
    for (int j = 0; j < k; ++j) {
        int64_t v[2] = {0, 0};
        for (int a = 0; a < t->m; ++a) {
            lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
            for (int i = 0; i < LLOC_NX; ++i) {
                lloc_ekf_fx_priv_mac(&acc, &H[a * LLOC_NX + i], &C[i * ldc + j], st);
            }
            for (int l = 0; own != NULL && l < own->k; ++l) {
                lloc_ekf_fx_priv_mac(&acc, &own->D[a][l], &own->Sig[l * own->k + j], st);
            }
            v[a] = lloc_ekf_fx_priv_q24(&acc, st);
        }
        for (int i = 0; i < LLOC_NX; ++i) {
            int64_t w;
            if (common) {  /* both terms exact on one exponent (< 2^125 each: no overflow), one shift */
                lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
                lloc_ekf_fx_priv_mac(&acc, &g->kc[i][0], &v[0], st);
                lloc_ekf_fx_priv_mac(&acc, &g->kc[i][1], &v[1], st);
                w = lloc_ekf_fx_priv_rshr_i64(&acc, sh, st);
            } else {
                w = lloc_ekf_fx_priv_gain_apply(g, i, v, st);
            }
            C[i * ldc + j] = lloc_fx_sub64(C[i * ldc + j], w, st);
        }
    }
}

/* Step 6, after the update is accepted: every cross-covariance moves (ekf.c's prv_consider_update). */
static LLOC_FX_NOINLINE void prv_consider_update(lloc_ekf_fx_t *ekf, const int64_t *H, const prv_fx_terms_t *t, prv_fx_blk_t *blk,
                                int nb, lloc_fx_stats_t *st)
{
    lloc_ekf_fx_consider_t *cs = &ekf->cs;
    const prv_fx_blk_t *own_anchor = NULL;
    prv_fx_blk_t *own_line = NULL;
    for (int b = 0; b < nb; ++b) {
        if (blk[b].C == &cs->anchor_C[0][0]) {
            own_anchor = &blk[b];
        } else {
            own_line = &blk[b];  /* a map line's block: its slot or the caller's fresh one */
        }
    }
    prv_xcov_apply(&cs->odo_C[0][0], 3, 3, H, NULL, t, st);
    if (cs->anchor_on != 0u) {
        prv_xcov_apply(&cs->anchor_C[0][0], 3, 3, H, own_anchor, t, st);
    }
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        int64_t *C = &cs->slot_C[i][0][0];
        if (cs->slots.map_idx[i] != LLOC_EKF_SLOT_FREE && (own_line == NULL || own_line->C != C)) {
            prv_xcov_apply(C, 2, 2, H, NULL, t, st);
        }
    }
    if (own_line != NULL) {
        prv_xcov_apply(own_line->C, own_line->ldc, own_line->k, H, own_line, t, st);
    }
}

/* Steps 4 to 6 of an update that passed the gate: the new covariance and state, kept only when
 * no product overflowed and P' is positive definite, then the cross-covariances. Out of line: P'
 * is not on the chain of the steps before. */
static LLOC_FX_NOINLINE lloc_status_t prv_apply(lloc_ekf_fx_t *ekf, const int64_t *H, const int64_t nu[2],
                                                    prv_fx_terms_t *t, prv_fx_blk_t *blk, int nb, lloc_fx_stats_t *st)
{
    int64_t Pn[LLOC_NX][LLOC_NX];
    prv_cov_update(ekf, t, Pn, st);
    lloc_fx_pose_t xn;
    prv_state_update(ekf, t, nu, &xn, st);
    if (lloc_fx_stats_status(st) != LLOC_OK) {
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    if (!lloc_ekf_fx_priv_pd3(&Pn[0][0])) {  /* keep the old, valid P */
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    ekf->x = xn;
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    prv_consider_update(ekf, H, t, blk, nb, st);
    if (st->n_overflow != 0u) {  /* not expected (Cauchy-Schwarz, above): counted all the same */
        ekf->stats.rejected_overflow++;
    }
    return LLOC_OK;
}

/*
 * Fuse a measurement of dimension m (1 or 2): H (m x 3, Q40), innovation nu (Q24), noise R, the
 * consider blocks it depends on. The state and the cross-covariances change only when everything
 * passed; an overflow anywhere before that is LLOC_ERR_OVERFLOW with the state unchanged.
 */
static lloc_status_t prv_fuse(lloc_ekf_fx_t *ekf, int m, const int64_t *H, const int64_t nu[2], const lloc_fx_cov2_t *R,
                              int64_t gate, prv_fx_blk_t *blk, int nb, lloc_ekf_fx_rec_t *rec)
{
    lloc_fx_stats_t st = {0u, 0u};
    prv_fx_terms_t t;
    (void)memset(&t, 0, sizeof t);
    t.m = m;
    prv_innovation_cov(ekf, H, R, blk, nb, &t, &st);
    rec->S.aa = t.S[0][0];
    rec->S.ab = (m == 2) ? t.S[0][1] : 0;
    rec->S.bb = (m == 2) ? t.S[1][1] : 0;
    rec->innov[0] = nu[0];
    rec->innov[1] = (m == 2) ? nu[1] : 0;
    if (lloc_fx_stats_status(&st) != LLOC_OK) {
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    lloc_status_t s = prv_invert(&t, &st);
    if (s == LLOC_ERR_NOT_PD) {
        ekf->stats.rejected_not_pd++;
        return s;
    }
    s = prv_gate(&t, nu, gate, rec, &st);
    if (s != LLOC_OK) {
        return s;  /* a gated update is counted by the caller */
    }
    return prv_apply(ekf, H, nu, &t, blk, nb, &st);
}

/* ---------------------------------------------------------------------------------------- */
/* line measurement                                                                           */
/* ---------------------------------------------------------------------------------------- */

/* The expected line and the input checks shared by both line updates; H to Q40. */
static lloc_status_t prv_line_prepare(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas, const lloc_fx_mapline_t *ml,
                                      lloc_fx_expected_t *e, int64_t H[2][LLOC_NX])
{
    /* PSD as lloc_cov2_is_psd and map_fx's line check: aa, bb >= 0, det >= -2^-16 aa bb (exact) */
    if (!lloc_map_fx_cov2_psd(&meas->cov) || !lloc_map_fx_cov2_psd(&ml->cov)) {
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    if (lloc_map_fx_line_robot(&ekf->x, ml, e) != LLOC_OK) {  /* rho or the covariance saturated */
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    const int32_t *h30 = &e->H_q30[0][0];
    int64_t *h = &H[0][0];
    for (int k = 0; k < 2 * LLOC_NX; ++k) {  /* Q30 -> Q40, exact (one loop: -Os unrolled two) */
        h[k] = (int64_t)h30[k] * 1024;
    }
    return LLOC_OK;
}

/* The innovation of a measured line against the expected one (ekf.c's prv_line_innovation): a
 * line near the robot may come with the opposite normal; it is taken with the normal nearest the
 * expected one, (psi + pi, -rho), before differencing; *zab is its cross term in that form. */
static void prv_line_innovation(const lloc_ekf_fx_line_t *meas, const lloc_fx_expected_t *e, int64_t nu[2], int64_t *zab)
{
    lloc_bam32_t zpsi = meas->psi_bam32;
    int64_t zrho = meas->rho_mm_q14;
    *zab = meas->cov.ab;
    const lloc_bam32_t d = lloc_fx_angle_sub(zpsi, e->psi_bam32);
    if (d > LLOC_BAM32_QUARTER || d < -LLOC_BAM32_QUARTER) {  /* |d| > pi/2 (-pi included) */
        zpsi = lloc_fx_angle_add(zpsi, LLOC_BAM32_MIN);
        zrho = -zrho;
        *zab = -*zab;
    }
    nu[0] = lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_fx_angle_sub(zpsi, e->psi_bam32));
    nu[1] = (zrho - e->rho_mm_q14) * 1024;  /* Q14 -> Q24, exact (|.| < 2^33) */
}

static void prv_count_line(lloc_ekf_fx_t *ekf, lloc_status_t st)
{
    if (st == LLOC_OK) {
        ekf->stats.line_fused++;
    } else if (st == LLOC_ERR_GATE) {
        ekf->stats.line_gated++;
    }
}

/* The consider block of map line ml: its slot's cross-covariance (or the zero one `fresh` of a line
 * never fused), Sig = the line's covariance + the LRF's bias on r, D = J (Q40). */
static void prv_line_block(lloc_ekf_fx_t *ekf, const lloc_fx_mapline_t *ml, const lloc_fx_expected_t *e, int slot,
                           int64_t fresh[LLOC_NX][2], int64_t Sig[4], prv_fx_blk_t *blk, lloc_fx_stats_t *st)
{
    Sig[0] = ml->cov.aa;
    Sig[1] = ml->cov.ab;
    Sig[2] = ml->cov.ab;
    Sig[3] = lloc_fx_add64(ml->cov.bb, ekf->cfg->lrf_bias_var_mm2, st);
    (void)memset(blk, 0, sizeof *blk);
    blk->C = slot >= 0 ? &ekf->cs.slot_C[slot][0][0] : &fresh[0][0];
    blk->ldc = 2;
    blk->Sig = Sig;
    blk->k = 2;
    for (int a = 0; a < 2; ++a) {
        blk->D[a][0] = e->J_q40[a][0];
        blk->D[a][1] = e->J_q40[a][1];
    }
}

/* After a fused map-line update: the line keeps (or takes) its slot, stamped. */
static void prv_slot_commit(lloc_ekf_fx_t *ekf, uint16_t map_idx, int slot, int64_t fresh[LLOC_NX][2])
{
    lloc_ekf_fx_consider_t *cs = &ekf->cs;
    const int s = lloc_ekf_slots_commit(&cs->slots, map_idx, slot, &ekf->stats.consider_evicted);
    if (slot < 0) {
        (void)memcpy(cs->slot_C[s], fresh, sizeof cs->slot_C[s]);
    }
}

/* What a line update hands to prv_fuse (lloc_ekf_fx_line_work_t, in the caller's memory). */
typedef lloc_ekf_fx_line_work_t prv_line_in_t;

/* The inputs of a line update (the expected line, the checks, the noise or the consider block):
 * LLOC_OK, or the status of a refused update (counted). Out of line: the expected line and the
 * checks' 128-bit temporaries are not on prv_fuse's chain. */
static LLOC_FX_NOINLINE lloc_status_t prv_line_inputs(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                                          const lloc_fx_mapline_t *ml, bool consider, uint16_t map_idx,
                                                          prv_line_in_t *in)
{
    lloc_fx_expected_t e;
    const lloc_status_t st = prv_line_prepare(ekf, meas, ml, &e, in->H);
    if (st != LLOC_OK) {
        return st;
    }
    int64_t zab = 0;
    prv_line_innovation(meas, &e, in->nu, &zab);
    in->R.aa = meas->cov.aa;
    in->R.ab = zab;
    in->R.bb = meas->cov.bb;
    in->slot = -1;
    lloc_fx_stats_t fx = {0u, 0u};
    if (consider) {
        in->slot = lloc_ekf_slots_find(&ekf->cs.slots, map_idx);
        (void)memset(in->fresh, 0, sizeof in->fresh);
        prv_line_block(ekf, ml, &e, in->slot, in->fresh, in->Sig, &in->blk, &fx);
    } else {
        lloc_map_fx_cov2_add(&in->R, &e.cov, &fx);
    }
    if (fx.n_overflow != 0u) {
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    return LLOC_OK;
}

/* Both line updates (ekf.c's lloc_ekf_update_line and _update_map_line's consider path): the map
 * line's error as fresh noise (consider = false: R = R_z + J Sigma_map J^T, saturating: an overflow
 * here is one of the update) or as the consider state of its slot (map_idx's). Out of line so that
 * its frame and its callers' are never on one chain. */
static LLOC_FX_NOINLINE lloc_status_t prv_line_update(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                                          const lloc_fx_mapline_t *ml, bool consider, uint16_t map_idx,
                                                          lloc_ekf_fx_rec_t *rec, prv_line_in_t *in)
{
    lloc_status_t st = prv_line_inputs(ekf, meas, ml, consider, map_idx, in);
    if (st != LLOC_OK) {
        return st;  /* NOT_PD or OVERFLOW, counted: neither is a fused or gated line */
    }
    st = prv_fuse(ekf, 2, &in->H[0][0], in->nu, &in->R, ekf->cfg->gate_chi2_2, consider ? &in->blk : NULL,
                  consider ? 1 : 0, rec);
    if (consider && st == LLOC_OK) {
        prv_slot_commit(ekf, map_idx, in->slot, in->fresh);
    }
    prv_count_line(ekf, st);
    return st;
}

/* The record initialized, the arguments checked, the update run: every line entry point (rec and
 * in given). */
static lloc_status_t prv_line_entry(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas, const lloc_fx_mapline_t *ml,
                                    bool consider, uint16_t map_idx, lloc_ekf_fx_rec_t *rec, prv_line_in_t *in)
{
    prv_rec_init(rec, LLOC_MEAS_LINE, 2u);
    const lloc_status_t st = (ekf == NULL || ekf->cfg == NULL || meas == NULL || ml == NULL)
                                 ? LLOC_ERR_ARG
                                 : prv_line_update(ekf, meas, ml, consider, map_idx, rec, in);
    rec->result = (int16_t)st;
    return st;
}

lloc_status_t lloc_ekf_fx_update_line(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas, const lloc_fx_mapline_t *ml,
                                      lloc_ekf_fx_rec_t *rec)
{
    lloc_ekf_fx_rec_t local;
    prv_line_in_t in;
    return prv_line_entry(ekf, meas, ml, false, 0u, rec != NULL ? rec : &local, &in);
}

/* Map line map_idx of map (NULL when out of range) and how its error enters the update. */
static const lloc_fx_mapline_t *prv_map_line(const lloc_ekf_fx_t *ekf, const lloc_fx_map_t *map, uint16_t map_idx,
                                             bool *consider)
{
    *consider = ekf == NULL || ekf->cfg == NULL || ekf->cfg->map_model != LLOC_MAP_ERR_NOISE;
    return (map != NULL && map_idx < map->n) ? &lloc_map_fx_lines(map)[map_idx] : NULL;
}

lloc_status_t lloc_ekf_fx_update_map_line(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas, const lloc_fx_map_t *map,
                                          uint16_t map_idx, lloc_ekf_fx_rec_t *rec)
{
    lloc_ekf_fx_rec_t local;
    prv_line_in_t in;
    bool consider = false;
    const lloc_fx_mapline_t *ml = prv_map_line(ekf, map, map_idx, &consider);
    return prv_line_entry(ekf, meas, ml, consider, map_idx, rec != NULL ? rec : &local, &in);
}

lloc_status_t lloc_ekf_fx_update_map_line_w(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_line_t *meas,
                                            const lloc_fx_map_t *map, uint16_t map_idx, lloc_ekf_fx_rec_t *rec,
                                            lloc_ekf_fx_line_work_t *work)
{
    if (rec == NULL || work == NULL) {
        return LLOC_ERR_ARG;
    }
    bool consider = false;
    const lloc_fx_mapline_t *ml = prv_map_line(ekf, map, map_idx, &consider);
    return prv_line_entry(ekf, meas, ml, consider, map_idx, rec, work);
}

/* ---------------------------------------------------------------------------------------- */
/* heading measurement (the camera)                                                           */
/* ---------------------------------------------------------------------------------------- */

lloc_status_t lloc_ekf_fx_update_heading(lloc_ekf_fx_t *ekf, lloc_bam32_t heading_bam32, lloc_q40_24_t var_mrad2,
                                         lloc_ekf_fx_rec_t *rec)
{
    lloc_ekf_fx_rec_t local;
    if (rec == NULL) {
        rec = &local;
    }
    prv_rec_init(rec, LLOC_MEAS_HEADING, 1u);
    if (ekf == NULL || ekf->cfg == NULL) {
        rec->result = (int16_t)LLOC_ERR_ARG;
        return LLOC_ERR_ARG;
    }
    lloc_status_t st;
    if (var_mrad2 <= 0) {
        ekf->stats.rejected_not_pd++;
        st = LLOC_ERR_NOT_PD;
    } else {
        int64_t H[2][LLOC_NX];  /* d(heading)/d(theta) = 1 */
        (void)memset(H, 0, sizeof H);
        H[0][LLOC_ITH] = LLOC_EKF_FX_J_ONE;
        const int64_t nu[2] = {lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_fx_angle_sub(heading_bam32, ekf->x.theta_bam32)), 0};
        const lloc_fx_cov2_t R = {var_mrad2, 0, 0};
        /* the camera sees the world's heading: in an anchored map's frame that is theta plus the
         * anchor's heading error, D = [0 0 1] on the anchor (docs/ekf.md §3.1) */
        prv_fx_blk_t blk;
        (void)memset(&blk, 0, sizeof blk);
        blk.C = &ekf->cs.anchor_C[0][0];
        blk.ldc = 3;
        blk.Sig = &ekf->cs.anchor_P[0][0];
        blk.k = 3;
        blk.D[0][2] = LLOC_EKF_FX_J_ONE;
        st = prv_fuse(ekf, 1, &H[0][0], nu, &R, ekf->cfg->gate_chi2_1, &blk, ekf->cs.anchor_on != 0u ? 1 : 0, rec);
        if (st == LLOC_OK) {
            ekf->stats.heading_fused++;
        } else if (st == LLOC_ERR_GATE) {
            ekf->stats.heading_gated++;
        }
    }
    rec->result = (int16_t)st;
    return st;
}

/* ---------------------------------------------------------------------------------------- */
/* a fixed extractor's segment as a measured line                                            */
/* ---------------------------------------------------------------------------------------- */

lloc_status_t lloc_ekf_fx_line_from_segment(const lloc_fx_segment_t *seg, lloc_ekf_fx_line_t *out)
{
    if (seg == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t st = {0u, 0u};
    out->psi_bam32 = seg->psi_bam32;
    out->rho_mm_q14 = seg->rho_mm_q14;
    lloc_map_fx_seg_cov(seg, &out->cov, &st);  /* rad^2 Q50, rad mm Q40, mm^2 Q28 -> Q24 milli-units */
    return lloc_fx_stats_status(&st);
}
