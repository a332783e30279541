/* Local-to-global segment matching in fixed point (match_fx.h): match.c function for function,
 * the decisions taken on integers. Formats, bounds and what is exact: docs/fixed-point-match.md. */
#include "lineloc/match_fx.h"

#include <string.h>

#define PRV_MM(mm) ((int32_t)(mm) * LLOC_Q14_ONE)   /* integer millimetres in Q18.14 */
#define PRV_MM2_Q28(mm2) ((uint64_t)(mm2) << 28)     /* integer mm^2 in Q28 */
/* mrad in Q24 per BAM32 unit, in Q32: 2 pi 1000 2^24 / 2^32 = 24.5437 (nu_psi of the Mahalanobis form) */
#define PRV_MRAD_Q24_PER_BAM_Q32 ((int64_t)105414357067)
/* (pi/2)^2 - eps = 2.4674 rad^2 in BAM32^2: round(2.4674 (2^32 / 2 pi)^2) (match.c's bound) */
#define PRV_T_PSI_MAX_BAM2 ((uint64_t)1152920990491958784u)
#define PRV_LOCAL_MAX_Q14 ((int64_t)65536 * LLOC_Q14_ONE)  /* the scan type's reach, 65536 mm */
#define PRV_P_MAX ((int64_t)4611686018427387904)          /* 2^62: |P_ij| bound (the S sums fit) */

/* LLOC_FX_NOINLINE (fixed.h) in this file: kept out of line where inlining would put sibling
 * frames on one chain (as in lines_fx.c); no effect on a result. */

/* The exact 128-bit product, a call (fixed.h) */
static inline lloc_fx_i128_t prv_mul(int64_t a, int64_t b) { return lloc_fx_i128_mul(a, b); }

void lloc_match_fx_cfg_default(lloc_match_fx_cfg_t *cfg)
{
    /* lloc_match_cfg_default in fixed units (values and reasons in match.c) */
    cfg->overlap_t_mm_q14 = PRV_MM(2500);
    cfg->t_rho_mm2_q28 = PRV_MM2_Q28(90000);                   /* (0.30 m)^2 */
    cfg->t_psi_bam2 = (uint64_t)32007411789210984u;            /* 0.0685 rad^2 = (15 deg)^2 */
    cfg->use_mahalanobis = 0u;
    cfg->chi2_q24 = 231785805;                                 /* chi2_2(0.999) = 13.8155 */
    cfg->ambiguity_ratio_q30 = LLOC_Q30_ONE / 2;
    cfg->overlap_sigmas_q16 = 3u * (uint32_t)LLOC_Q16_ONE;
    cfg->overlap_margin_mm_q14 = PRV_MM(150);
}

/* The first field out of its range, in match.c's order, or NULL (early returns: one tail in
 * lloc_match_fx_cfg_validate, the compiler would otherwise copy its store of the name into every
 * branch) */
static LLOC_FX_NOINLINE const char *prv_bad_field(const lloc_match_fx_cfg_t *cfg)
{
    if (cfg->overlap_t_mm_q14 <= 0 || cfg->overlap_t_mm_q14 > PRV_MM(20000)) {
        return "match.overlap_t_m";
    }
    if (cfg->overlap_sigmas_q16 > 10u * (uint32_t)LLOC_Q16_ONE) {
        return "match.overlap_sigmas";
    }
    if (cfg->overlap_margin_mm_q14 <= 0 || cfg->overlap_margin_mm_q14 > PRV_MM(20000)) {
        return "match.overlap_margin_m";
    }
    if (cfg->t_rho_mm2_q28 == 0u || cfg->t_rho_mm2_q28 > PRV_MM2_Q28(100000000)) {
        return "match.t_rho_m2";
    }
    if (cfg->t_psi_bam2 == 0u || cfg->t_psi_bam2 > PRV_T_PSI_MAX_BAM2) {
        return "match.t_psi_rad2";
    }
    if (cfg->use_mahalanobis > 1u) {
        return "match.use_mahalanobis";
    }
    if (cfg->chi2_q24 <= 0 || cfg->chi2_q24 > 64 * LLOC_Q24_ONE) {
        return "match.mahal_prob";
    }
    if (cfg->ambiguity_ratio_q30 <= 0 || cfg->ambiguity_ratio_q30 > LLOC_Q30_ONE) {
        return "match.ambiguity_ratio";
    }
    return NULL;
}

lloc_status_t lloc_match_fx_cfg_validate(const lloc_match_fx_cfg_t *cfg, const char **bad_field)
{
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_bad_field(cfg);
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

/* ---- 192-bit integers: the Mahalanobis gate's products need up to 191 bits ---------------- */

typedef struct {
    uint64_t w[3];  /* two's complement, w[0] least significant */
} prv_i192_t;

/* r += a * b, exact products (|a| < 2^127, |b| < 2^63), modulo 2^192 (the callers' sums stay
 * below 2^191): the product's magnitude in three words, added as is or as its two's complement
 * (each word inverted, one carried in) */
static LLOC_FX_NOINLINE void prv_i192_mac(prv_i192_t *r, lloc_fx_i128_t a, int64_t b)
{
    const lloc_fx_i128_t ua = lloc_fx_i128_abs(a);
    const uint64_t ub = b < 0 ? (uint64_t)0u - (uint64_t)b : (uint64_t)b;
    const lloc_fx_i128_t lo = lloc_fx_u128_mul_u64(ua.lo, ub);
    const lloc_fx_i128_t hi = lloc_fx_u128_mul_u64(ua.hi, ub);
    const uint64_t mid = lo.hi + hi.lo;
    const uint64_t p[3] = {lo.lo, mid, hi.hi + (mid < lo.hi ? 1u : 0u)};
    const bool neg = lloc_fx_i128_is_neg(a) != (b < 0);
    const uint64_t inv = neg ? UINT64_MAX : 0u;
    uint64_t carry = neg ? 1u : 0u;
    for (int i = 0; i < 3; ++i) {
        const uint64_t x = p[i] ^ inv;
        const uint64_t s = r->w[i] + x;
        const uint64_t c1 = s < x ? 1u : 0u;
        r->w[i] = s + carry;
        carry = c1 | (r->w[i] < s ? 1u : 0u);
    }
}

/* a non-negative a / 2^frac as a mantissa number: shifted right until it fits 126 bits (the
 * mantissa keeps 61 of them anyway; a < 2^191: at most 65 steps, none for the usual sizes) */
static void prv_i192_to_xf(lloc_fx_xf_t *r, prv_i192_t a, int32_t frac)
{
    int32_t s = 0;
    while (a.w[2] != 0u || (a.w[1] >> 62) != 0u) {
        a.w[0] = (a.w[0] >> 1) | (a.w[1] << 63);
        a.w[1] = (a.w[1] >> 1) | (a.w[2] << 63);
        a.w[2] >>= 1;
        ++s;
    }
    lloc_fx_xf_from_i128(r, lloc_fx_i128_make(a.w[1], a.w[0]), frac - s);
}

/* ---- geometry ------------------------------------------------------------------------------ */

/* eq. 21, corrected: world -> robot is R(theta)^T (p - t); Q14 x Q30 products exact in 64 bits
 * (|p - t| < 2^32, |c| + |s| <= sqrt(2) 2^30: each sum < 2^62.5), one rounding to Q14 */
static void prv_to_robot(lloc_q2_30_t c, lloc_q2_30_t s, const lloc_fx_pose_t *pose, const lloc_fx_point_t *pw,
                         lloc_fx_point64_t *pr)
{
    const int64_t dx = (int64_t)pw->x_mm_q14 - (int64_t)pose->x_mm_q14;
    const int64_t dy = (int64_t)pw->y_mm_q14 - (int64_t)pose->y_mm_q14;
    int64_t out[2];
    lloc_map_fx_rot(c, -s, dx, dy, 30u, out);  /* R(theta)^T = R(-theta): (c dx + s dy, -s dx + c dy) */
    pr->x_mm_q14 = out[0];
    pr->y_mm_q14 = out[1];
}

void lloc_match_fx_transform_point(const lloc_fx_pose_t *pose, const lloc_fx_point_t *p_world,
                                   lloc_fx_point64_t *p_robot)
{
    lloc_q2_30_t s;
    lloc_q2_30_t c;
    lloc_fx_sincos(pose->theta_bam32, &s, &c);
    prv_to_robot(c, s, pose, p_world, p_robot);
}

/* |(dx, dy)| in Q20 mm for differences in Q14 (|d| < 2^35), within 2^-20 mm below the exact value:
 * r = floor(sqrt(sq)) in Q14 by the 64-bit root (sq < 2^64: distances below 262 m; beyond, the
 * 128-bit root), then the six fraction bits from the remainder, delta = rem / (r + sqrt(sq)) in
 * [rem / (2r + 1), rem / (2r)]: floor(64 rem / (2r + 1)) is at most one unit of Q20 low */
static int64_t prv_norm_q20(int64_t dx, int64_t dy)
{
    const lloc_fx_i128_t sq = lloc_map_fx_dot2(dx, dx, dy, dy);
    if (sq.hi != 0u) {
        return (int64_t)lloc_fx_isqrt128(lloc_fx_u128_shl(sq, 12u));
    }
    const uint64_t r = lloc_fx_isqrt64(sq.lo);  /* floor(sqrt) */
    const uint64_t rem = sq.lo - r * r;  /* <= 2r < 2^33 */
    return (int64_t)((r << 6) + lloc_fx_udiv64(rem << 6, 2u * r + 1u));
}

static int64_t prv_dist_q20(const lloc_fx_point_t *a, const lloc_fx_point64_t *b)
{
    return prv_norm_q20((int64_t)a->x_mm_q14 - b->x_mm_q14, (int64_t)a->y_mm_q14 - b->y_mm_q14);
}

/* The paper's overlap rate of a local end point p against g1-g2 of length len (Q20 mm) */
static LLOC_FX_NOINLINE int64_t prv_overlap_q20(const lloc_fx_point_t *p, const lloc_fx_point64_t *g1, const lloc_fx_point64_t *g2,
                               int64_t len_q20)
{
    const int64_t o = prv_dist_q20(p, g1) + prv_dist_q20(p, g2) - len_q20;
    return o < 0 ? -o : o;
}

/* (p - g1) . (g2 - g1): the exact dot product, mm^2 in Q28 (< 2^71); out of line (inlined twice
 * by LTO before: 150 B) */
static LLOC_FX_NOINLINE lloc_fx_i128_t prv_dot_q28(const lloc_fx_point_t *p, const lloc_fx_point64_t *g1, const lloc_fx_point64_t *g2)
{
    const int64_t ux = g2->x_mm_q14 - g1->x_mm_q14;
    const int64_t uy = g2->y_mm_q14 - g1->y_mm_q14;
    return lloc_map_fx_dot2(ux, (int64_t)p->x_mm_q14 - g1->x_mm_q14, uy, (int64_t)p->y_mm_q14 - g1->y_mm_q14);
}

/* The extent-overlap test of match.c (prv_extent_overlaps): the local segment must overlap the
 * map segment's extent widened by margin + k (sig_xy + r sig_th), r = the farther end point's
 * range; sig_xy < 0: not tested. Lengths in Q20 mm, sig_th in Q20 mrad, k in Q16.16. The float
 * build's t = dot / len against -tol and len + tol is compared as dot 2^12 against -tol len and
 * (len + tol) len (all Q40, exact in 128 bits): no division. */
static LLOC_FX_NOINLINE bool prv_extent_overlaps(const lloc_match_fx_cfg_t *cfg, const lloc_fx_segment_t *L,
                                             const lloc_fx_point64_t *g1, const lloc_fx_point64_t *g2,
                                             int64_t len_q20, int64_t sig_xy_q20, int64_t sig_th_q20,
                                             lloc_fx_stats_t *fx)
{
    if (sig_xy_q20 < 0 || len_q20 <= 0) {
        return true;
    }
    const lloc_fx_i128_t d1 = prv_dot_q28(&L->p1, g1, g2);
    const lloc_fx_i128_t d2 = prv_dot_q28(&L->p2, g1, g2);
    const bool first_lower = lloc_fx_i128_cmp(d1, d2) < 0;
    lloc_fx_i128_t lo = lloc_fx_u128_shl(first_lower ? d1 : d2, 12u);  /* Q40, < 2^83: no overflow */
    lloc_fx_i128_t hi = lloc_fx_u128_shl(first_lower ? d2 : d1, 12u);
    const int64_t x1 = L->p1.x_mm_q14, y1 = L->p1.y_mm_q14, x2 = L->p2.x_mm_q14, y2 = L->p2.y_mm_q14;
    const int64_t r1 = x1 * x1 + y1 * y1;  /* < 2^61: local points within +-2^30 */
    const int64_t r2 = x2 * x2 + y2 * y2;
    /* the range in Q14 (61 nm; it is multiplied by sig_th, mrad) */
    const int64_t r_q20 = (int64_t)lloc_fx_isqrt64((uint64_t)(r1 > r2 ? r1 : r2)) * 64;
    /* r sig_th: mm x mrad / 1000 = mm */
    const int64_t r_th = lloc_fx_sdiv64(lloc_fx_mul64(r_q20, sig_th_q20, 20u, fx), 1000);
    const int64_t k_sig = lloc_fx_mul64((int64_t)cfg->overlap_sigmas_q16, lloc_fx_add64(sig_xy_q20, r_th, fx), 16u, fx);
    const int64_t tol = lloc_fx_add64((int64_t)cfg->overlap_margin_mm_q14 * 64, k_sig, fx);
    /* hi >= -tol len and lo <= (len + tol) len as the signs of hi + tol len and lo - (len + tol) len
     * (each product below 2^126 in magnitude, hi and lo below 2^83: no wrap; len > 0, so the
     * saturated len + tol is above INT64_MIN and its negation exact) */
    lloc_fx_i128_mac_i64(&hi, tol, len_q20);
    lloc_fx_i128_mac_i64(&lo, -lloc_fx_add64(len_q20, tol, fx), len_q20);
    return !lloc_fx_i128_is_neg(hi) && (lloc_fx_i128_is_neg(lo) || lloc_fx_i128_is_zero(lo));
}

/* An angle difference folded to [-pi/2, pi/2] (match.c prv_fold_half_pi), BAM32 in int64 */
static int64_t prv_fold_half_pi(lloc_bam32_t d)
{
    int64_t v = d;
    if (v > (int64_t)LLOC_BAM32_QUARTER) {
        v -= (int64_t)2 * LLOC_BAM32_QUARTER;
    } else if (v < -(int64_t)LLOC_BAM32_QUARTER) {
        v += (int64_t)2 * LLOC_BAM32_QUARTER;
    }
    return v;
}

/* ---- covariances and the Mahalanobis gate ------------------------------------------------- */

/* S += H P H^T: each entry one sum of nine exact products H_aj H_bk P_jk (Q30 Q30 Q24 = Q84,
 * |.| < 2^123 each, the sum < 2^127), rounded once to Q24 */
static LLOC_FX_NOINLINE void prv_add_hph(const lloc_fx_expected_t *e, const lloc_q40_24_t *P, lloc_fx_cov2_t *S, lloc_fx_stats_t *fx)
{
    static const uint8_t rows[3][2] = {{0u, 0u}, {0u, 1u}, {1u, 1u}};
    int64_t add[3];
    for (int n = 0; n < 3; ++n) {
        lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
        for (int j = 0; j < 3; ++j) {
            for (int k = 0; k < 3; ++k) {
                const int64_t hh = (int64_t)e->H_q30[rows[n][0]][j] * (int64_t)e->H_q30[rows[n][1]][k];
                if (hh != 0) {  /* H has three zeros: 7 of the 27 products remain */
                    lloc_fx_i128_mac_i64(&acc, hh, P[3 * j + k]);
                }
            }
        }
        add[n] = lloc_fx_i128_to_i64(lloc_fx_i128_rshr(acc, 60u), fx);
    }
    const lloc_fx_cov2_t hph = {add[0], add[1], add[2]};
    lloc_map_fx_cov2_add(S, &hph, fx);
}

/* The chi-square gate nu^T S^-1 nu < chi2 as nu^T adj(S) nu < chi2 det(S), exact (192 bits), and
 * nu^T S^-1 nu in Q32.32 for the record and the cost. nu in Q24 (mrad, mm). false: S is not
 * positive definite (aa <= 0 or det <= 0, exact), *m2 = -1.0. */
static LLOC_FX_NOINLINE bool prv_mahal2(const lloc_fx_cov2_t *S, int64_t nu_psi, int64_t nu_rho, lloc_q40_24_t chi2_q24,
                       bool *pass, int64_t *m2_q32, lloc_fx_stats_t *fx)
{
    *pass = false;
    *m2_q32 = -LLOC_MATCH_FX_COST_ONE;
    const lloc_fx_i128_t det = lloc_fx_i128_sub(prv_mul(S->aa, S->bb), prv_mul(S->ab, S->ab));
    if (S->aa <= 0 || lloc_fx_i128_is_neg(det) || lloc_fx_i128_is_zero(det)) {
        return false;
    }
    /* nu_psi^2 bb - 2 nu_psi nu_rho ab + nu_rho^2 aa (Q72, >= 0: S is positive definite);
     * |2 nu_psi nu_rho| < 2^75 (|nu_psi| < 2^36, |nu_rho| < 2^38 after the T_rho gate) */
    /* the terms (nu_psi nu_psi) bb, (nu_psi (-2 nu_rho)) ab, (nu_rho nu_rho) aa in that order;
     * -2 nu_rho fits (|nu_rho| < 2^42: a Q14 difference below 2^32 units, in Q24) and the product
     * is -(2 nu_psi nu_rho) exactly */
    const int64_t u[3] = {nu_psi, nu_psi, nu_rho};
    const int64_t v[3] = {nu_psi, -2 * nu_rho, nu_rho};
    const int64_t w[3] = {S->bb, S->ab, S->aa};
    prv_i192_t acc = {{0u, 0u, 0u}};
    for (int k = 0; k < 3; ++k) {
        prv_i192_mac(&acc, prv_mul(u[k], v[k]), w[k]);
    }
    lloc_fx_xf_t xn;
    prv_i192_to_xf(&xn, acc, 72);
    prv_i192_mac(&acc, det, -chi2_q24);  /* num - chi2 det: Q48 x Q24 = Q72 */
    *pass = (acc.w[2] >> 63) != 0u;      /* num < chi2 det */
    lloc_fx_xf_t xd;
    lloc_fx_xf_from_i128(&xd, det, 48);
    lloc_fx_xf_div(&xn, &xn, &xd, fx);
    *m2_q32 = lloc_fx_xf_to_q(&xn, 32, fx);
    return true;
}

/* v^2 for |v| < 2^32, as uint64 */
static uint64_t prv_sq_u64(int64_t v)
{
    const uint64_t u = v < 0 ? (uint64_t)0u - (uint64_t)v : (uint64_t)v;
    return u * u;
}

/* d^2 / T in Q32.32 for d^2 < T (after the gates: < 1.0), floor, with one 64-bit division: both
 * shifted right until T fits 31 bits (relative error 2^-30; the costs only order the candidates) */
static LLOC_FX_NOINLINE int64_t prv_ratio_q32(uint64_t d2, uint64_t t)
{
    const unsigned bits = lloc_fx_u64_bitlen(t);
    const unsigned s = bits > 31u ? bits - 31u : 0u;
    const uint64_t ts = t >> s;
    const uint64_t ds = d2 >> s;
    return (ds >= ts) ? LLOC_MATCH_FX_COST_ONE : (int64_t)lloc_fx_udiv64_u32(ds << 32, (uint32_t)ts);
}

/* ---- one (local, map) trial ----------------------------------------------------------------- */

/* What every trial of one run shares */
typedef struct {
    const lloc_match_fx_cfg_t *cfg;
    const lloc_fx_pose_t *pose;
    const lloc_q40_24_t *P;     /* NULL: no H P H^T */
    lloc_q2_30_t c;             /* cos, sin of theta */
    lloc_q2_30_t s;
    int64_t sig_xy_q20;         /* the extent test's position sigma (< 0: test off), mm Q20 */
    int64_t sig_th_q20;         /* heading sigma, mrad Q20 */
} prv_ctx_t;

/* The expected line and the local one in the normal nearest it (lloc_ekf_update_line's rule);
 * false when the map line is beyond Q18.14 from the robot (rho saturated at 131 m: the local line
 * is within 65.5 m, so T_rho <= 10 m fails whatever the exact value) */
static LLOC_FX_NOINLINE bool prv_expect(const prv_ctx_t *cx, const lloc_fx_segment_t *L, const lloc_fx_mapline_t *G,
                                    lloc_fx_expected_t *e, lloc_match_fx_pair_t *pr, bool *flip, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t lfx;
    lloc_fx_stats_reset(&lfx);
    const lloc_status_t es = lloc_map_fx_line_robot_st(cx->pose, G, e, &lfx);
    if (e->rho_mm_q14 == INT32_MAX) {
        return false;
    }
    if (es != LLOC_OK) {
        fx->n_overflow += lfx.n_overflow;  /* the carried covariance: an abnormal map line */
    }
    const lloc_bam32_t d = lloc_fx_angle_sub(L->psi_bam32, e->psi_bam32);
    *flip = d > LLOC_BAM32_QUARTER || d < -LLOC_BAM32_QUARTER;  /* |wrap(d)| > pi/2 */
    const lloc_bam32_t zpsi = *flip ? lloc_fx_angle_add(L->psi_bam32, LLOC_BAM32_MIN) : L->psi_bam32;
    const int64_t zrho = *flip ? -(int64_t)L->rho_mm_q14 : (int64_t)L->rho_mm_q14;
    pr->d_psi_bam32 = lloc_fx_angle_sub(zpsi, e->psi_bam32);
    pr->d_rho_mm_q14 = zrho - (int64_t)e->rho_mm_q14;
    return true;
}

/* S, the Mahalanobis form and the cost; false when the gate (if on) rejects */
static LLOC_FX_NOINLINE bool prv_gate_cost(const prv_ctx_t *cx, const lloc_fx_segment_t *L, bool flip,
                                       const lloc_fx_expected_t *e, lloc_match_fx_pair_t *pr, lloc_fx_stats_t *fx)
{
    const uint32_t sat_before = fx->n_overflow;
    /* the local segment's covariance, ab with the sign of the consistent normal (|ab| < 2^57:
     * never saturated, so negating the rounded value is rounding the negated one) */
    lloc_fx_cov2_t S;
    lloc_map_fx_seg_cov(L, &S, fx);
    S.ab = flip ? -S.ab : S.ab;
    lloc_map_fx_cov2_add(&S, &e->cov, fx);
    if (cx->P != NULL) {
        prv_add_hph(e, cx->P, &S, fx);
    }
    /* nu in Q24: psi BAM32 -> mrad, rho Q14 -> Q24 (|d rho| < 10 m after the T_rho gate) */
    const int64_t nu_psi = lloc_fx_mul64(pr->d_psi_bam32, PRV_MRAD_Q24_PER_BAM_Q32, 32u, fx);
    const int64_t nu_rho = pr->d_rho_mm_q14 * 1024;
    bool pass = false;
    const bool s_ok = prv_mahal2(&S, nu_psi, nu_rho, cx->cfg->chi2_q24, &pass, &pr->mahal2_q32, fx) &&
                      fx->n_overflow == sat_before;  /* a saturated S decides nothing */
    if (cx->cfg->use_mahalanobis != 0u) {
        if (!s_ok || !pass) {
            return false;
        }
        pr->cost_q32 = pr->mahal2_q32;
    } else {
        const uint64_t drho2 = prv_sq_u64(pr->d_rho_mm_q14);
        const int64_t dpsi = pr->d_psi_bam32;
        pr->cost_q32 = prv_ratio_q32(drho2, cx->cfg->t_rho_mm2_q28) +
                       prv_ratio_q32((uint64_t)(dpsi * dpsi), cx->cfg->t_psi_bam2);
    }
    return true;
}

/* All tests of one trial in match.c's order (cheap first); fills *pr, true when every gate passes */
static LLOC_FX_NOINLINE bool prv_trial(const prv_ctx_t *cx, const lloc_fx_segment_t *L, const lloc_fx_mapline_t *G,
                                   lloc_match_fx_pair_t *pr, lloc_match_stats_t *st, lloc_fx_stats_t *fx)
{
    /* T_psi on the angle between the lines: wrap(psi_L - (alpha_G - theta)) folded, squared exactly */
    const int64_t fold = prv_fold_half_pi(lloc_fx_angle_sub(L->psi_bam32,
                                                            lloc_fx_angle_sub(G->alpha_bam32, cx->pose->theta_bam32)));
    if ((uint64_t)(fold * fold) >= cx->cfg->t_psi_bam2) {
        st->fail_psi++;
        return false;
    }
    bool flip = false;
    lloc_fx_expected_t e;
    if (!prv_expect(cx, L, G, &e, pr, &flip, fx) ||
        prv_sq_u64(pr->d_rho_mm_q14) >= cx->cfg->t_rho_mm2_q28) {
        st->fail_rho++;  /* |d rho| < 2^32 units: the square fits uint64 */
        return false;
    }
    lloc_fx_point64_t g1;
    lloc_fx_point64_t g2;
    prv_to_robot(cx->c, cx->s, cx->pose, &G->p1, &g1);
    prv_to_robot(cx->c, cx->s, cx->pose, &G->p2, &g2);
    const int64_t len = prv_norm_q20(g2.x_mm_q14 - g1.x_mm_q14, g2.y_mm_q14 - g1.y_mm_q14);
    pr->o_ab_mm_q20 = prv_overlap_q20(&L->p1, &g1, &g2, len);
    pr->o_cd_mm_q20 = prv_overlap_q20(&L->p2, &g1, &g2, len);
    const int64_t t_q20 = (int64_t)cx->cfg->overlap_t_mm_q14 * 64;
    if (!(pr->o_ab_mm_q20 < t_q20 && pr->o_cd_mm_q20 < t_q20) ||
        !prv_extent_overlaps(cx->cfg, L, &g1, &g2, len, cx->sig_xy_q20, cx->sig_th_q20, fx)) {
        st->fail_overlap++;
        return false;
    }
    if (!prv_gate_cost(cx, L, flip, &e, pr, fx)) {
        st->fail_mahal++;
        return false;
    }
    return true;
}

/* ---- the run -------------------------------------------------------------------------------- */

/* A local segment within the ranges the fixed extractor can deliver (lloc_segment_finite's twin) */
static bool prv_local_valid(const lloc_fx_segment_t *L)
{
    const int64_t v[4] = {L->p1.x_mm_q14, L->p1.y_mm_q14, L->p2.x_mm_q14, L->p2.y_mm_q14};
    for (int i = 0; i < 4; ++i) {
        if (v[i] > PRV_LOCAL_MAX_Q14 || v[i] < -PRV_LOCAL_MAX_Q14) {
            return false;
        }
    }
    return L->rho_mm_q14 >= 0 && (int64_t)L->rho_mm_q14 <= PRV_LOCAL_MAX_Q14 && L->cov_psi2_q50 >= 0 &&
           L->cov_rho2_q28 >= 0;
}

/* The pose and P inside their formats: a saturated coordinate has left the fixed world; P's
 * entries within 2^62 (sigma 1e5 km: abnormal beyond) and its diagonal >= 0 */
static bool prv_pose_ok(const lloc_fx_pose_t *pose, const lloc_q40_24_t *P)
{
    if (pose->x_mm_q14 == INT32_MAX || pose->x_mm_q14 == INT32_MIN || pose->y_mm_q14 == INT32_MAX ||
        pose->y_mm_q14 == INT32_MIN) {
        return false;
    }
    for (int i = 0; P != NULL && i < 9; ++i) {
        if (P[i] > PRV_P_MAX || P[i] < -PRV_P_MAX || ((i % 4) == 0 && P[i] < 0)) {
            return false;
        }
    }
    return true;
}

/* floor(sqrt(x)) of an unsigned 128-bit x to 31 significant bits: x shifted right by an even
 * 2k until it fits 62 bits, the 64-bit root shifted back by k (the extent test's sigmas: a
 * tolerance, not a decision) */
static uint64_t prv_sqrt128_approx(lloc_fx_i128_t x)
{
    const unsigned bits = lloc_fx_u128_bitlen(x);
    const unsigned s = bits > 62u ? (bits - 61u) & ~1u : 0u;
    const uint64_t root = lloc_fx_isqrt64(lloc_fx_u128_shr(x, s).lo);
    const unsigned back = s / 2u;
    return root << back;
}

/* The extent test's sigmas (match.c): position = sqrt of the xy block's largest eigenvalue
 * (tr + sqrt((Pxx - Pyy)^2 + (Pxy + Pyx)^2)) / 2, exact sums in 128 bits; heading = sqrt(Ptt) */
static LLOC_FX_NOINLINE void prv_pose_sigmas(const lloc_q40_24_t *P, int64_t *sig_xy_q20, int64_t *sig_th_q20)
{
    const int64_t d = P[0] - P[4];         /* |.| <= 2^62 */
    const int64_t b = P[1] + P[3];         /* |.| <= 2^63 - 2 */
    const lloc_fx_i128_t disc = lloc_map_fx_dot2(d, d, b, b);
    const lloc_fx_i128_t tr = lloc_fx_i128_add(lloc_fx_i128_from_i64(P[0]), lloc_fx_i128_from_i64(P[4]));
    const lloc_fx_i128_t twice = lloc_fx_i128_add(tr, lloc_fx_i128_from_u64(prv_sqrt128_approx(disc)));
    /* sqrt(lmax) in Q20 = sqrt(2 lmax 2^15) (lmax Q24 x 2^16 = Q40) */
    *sig_xy_q20 = (int64_t)prv_sqrt128_approx(lloc_fx_u128_shl(twice, 15u));
    *sig_th_q20 = (int64_t)prv_sqrt128_approx(lloc_fx_u128_shl(lloc_fx_i128_from_i64(P[8]), 16u));
}

/* best >= ratio * second, exactly on the Q32 costs (Q62 products in 128 bits) */
static bool prv_ambiguous(int64_t best, int64_t second, lloc_q2_30_t ratio_q30)
{
    /* best 2^30 - second ratio: |.| < 2^95, no wrap */
    return !lloc_fx_i128_is_neg(lloc_map_fx_dot2(best, LLOC_Q30_ONE, second, -(int64_t)ratio_q30));
}

/* Offer one local segment's best pair: one-to-one, the map segment keeps the cheaper proposal.
 * The pairs stay sorted by local index: the offers come in its order, and a replacement (the
 * newest, highest index) moves to the end (what a stable sort after the replacement gives). */
static lloc_status_t prv_offer(const lloc_match_fx_pair_t *best, lloc_match_fx_pair_t *pairs, size_t cap,
                               size_t *np, lloc_match_stats_t *st)
{
    size_t k = 0;
    while (k < *np && pairs[k].map_idx != best->map_idx) {
        ++k;
    }
    if (k < *np) {
        st->lost_one_to_one++;
        if (best->cost_q32 >= pairs[k].cost_q32) {
            return LLOC_OK;
        }
        (void)memmove(&pairs[k], &pairs[k + 1u], (*np - k - 1u) * sizeof *pairs);
        (*np)--;
    } else if (*np >= cap) {
        st->dropped_full++;
        return LLOC_ERR_FULL;
    }
    pairs[*np] = *best;
    (*np)++;
    return LLOC_OK;
}

/* One local segment against every line in view: its best pair (false: none or ambiguous) */
static LLOC_FX_NOINLINE bool prv_best_for(const prv_ctx_t *cx, const lloc_fx_map_t *map, const lloc_map_fx_view_t *view,
                                      const lloc_fx_segment_t *L, uint16_t li, lloc_match_fx_pair_t *best,
                                      lloc_match_stats_t *st, lloc_fx_stats_t *fx)
{
    const lloc_fx_mapline_t *lines = lloc_map_fx_lines(map);
    const uint16_t n_visit = view != NULL ? view->n : map->n;
    lloc_match_fx_pair_t trial;
    bool have_best = false;
    bool have_second = false;
    int64_t second = 0;
    for (uint16_t k = 0; k < n_visit; ++k) {
        const uint16_t j = (view != NULL && view->id != NULL) ? view->id[k] : k;
        if (!prv_trial(cx, L, &lines[j], &trial, st, fx)) {
            continue;
        }
        trial.local_idx = li;
        trial.map_idx = j;
        if (!have_best || trial.cost_q32 < best->cost_q32) {
            if (have_best) {
                second = best->cost_q32;
                have_second = true;
            }
            *best = trial;
            have_best = true;
        } else if (!have_second || trial.cost_q32 < second) {
            second = trial.cost_q32;
            have_second = true;
        }
    }
    if (!have_best) {
        st->no_candidate++;
        return false;
    }
    if (have_second && cx->cfg->ambiguity_ratio_q30 < LLOC_Q30_ONE &&
        prv_ambiguous(best->cost_q32, second, cx->cfg->ambiguity_ratio_q30)) {
        st->ambiguous++;
        return false;
    }
    return true;
}

/* The arguments of lloc_match_fx_run: LLOC_OK, LLOC_ERR_ARG or LLOC_ERR_RANGE */
static lloc_status_t prv_args_ok(const lloc_match_fx_cfg_t *cfg, const lloc_fx_map_t *map,
                                 const lloc_map_fx_view_t *view, const lloc_fx_pose_t *pose,
                                 const lloc_q40_24_t *P3x3, const lloc_fx_segment_t *local, size_t n_local,
                                 const lloc_match_fx_pair_t *pairs, size_t cap, const size_t *n_pairs)
{
    if (cfg == NULL || map == NULL || pose == NULL || n_pairs == NULL || (local == NULL && n_local > 0u) ||
        (pairs == NULL && cap > 0u) || n_local > UINT16_MAX) {
        return LLOC_ERR_ARG;
    }
    for (uint16_t k = 0; view != NULL && k < view->n; ++k) {
        const uint16_t id = view->id != NULL ? view->id[k] : k;
        if (id >= map->n) {
            return LLOC_ERR_ARG;  /* a view of another map */
        }
    }
    return prv_pose_ok(pose, P3x3) ? LLOC_OK : LLOC_ERR_RANGE;
}

lloc_status_t lloc_match_fx_run(const lloc_match_fx_cfg_t *cfg, const lloc_fx_map_t *map,
                                const lloc_map_fx_view_t *view, const lloc_fx_pose_t *pose,
                                const lloc_q40_24_t *P3x3, const lloc_fx_segment_t *local, size_t n_local,
                                lloc_match_fx_pair_t *pairs, size_t cap, size_t *n_pairs,
                                lloc_match_stats_t *stats, lloc_fx_stats_t *fx)
{
    lloc_match_stats_t scratch;
    /* cppcheck-suppress uninitvar ; only its address is taken here, the memset below writes it */
    lloc_match_stats_t *st = stats != NULL ? stats : &scratch;
    (void)memset(st, 0, sizeof *st);
    if (n_pairs != NULL) {
        *n_pairs = 0;
    }
    const lloc_status_t arg = prv_args_ok(cfg, map, view, pose, P3x3, local, n_local, pairs, cap, n_pairs);
    if (arg != LLOC_OK) {
        return arg;
    }
    lloc_fx_stats_t lfx;
    lloc_fx_stats_reset(&lfx);
    prv_ctx_t cx = {cfg, pose, P3x3, 0, 0, -1, 0};
    lloc_fx_sincos(pose->theta_bam32, &cx.s, &cx.c);
    if (P3x3 != NULL && cfg->overlap_sigmas_q16 > 0u && map->anchor_on == 0u) {
        prv_pose_sigmas(P3x3, &cx.sig_xy_q20, &cx.sig_th_q20);
    }
    st->n_local = (uint16_t)n_local;
    st->n_map = view != NULL ? view->n : map->n;
    size_t np = 0;
    lloc_status_t result = LLOC_OK;
    for (size_t i = 0; i < n_local; ++i) {
        lloc_match_fx_pair_t best;
        if (!prv_local_valid(&local[i])) {
            st->local_invalid++;
        } else if (prv_best_for(&cx, map, view, &local[i], (uint16_t)i, &best, st, &lfx) &&
                   prv_offer(&best, pairs, cap, &np, st) != LLOC_OK) {
            result = LLOC_ERR_FULL;
        }
    }
    *n_pairs = np;
    st->n_pairs = (uint16_t)np;
    if (fx != NULL) {
        fx->n_overflow += lfx.n_overflow;
        fx->n_div_zero += lfx.n_div_zero;
    }
    return lloc_fx_stats_status(&lfx) != LLOC_OK ? LLOC_ERR_OVERFLOW : result;
}
