/* Helpers shared by the fixed-point EKF's files (ekf_fx.c, ekf_fx_update.c, ekf_fx_mat.c); not a
 * public interface. Formats: covariances Q40.24, Jacobians Q24.40 (ekf_fx.h). */
#ifndef LINELOC_EKF_FX_PRIV_H
#define LINELOC_EKF_FX_PRIV_H

#include "lineloc/ekf_fx.h"

#define LLOC_EKF_FX_CF 24u  /* fraction bits of a covariance (Q40.24) */
#define LLOC_EKF_FX_JF 40u  /* fraction bits of a Jacobian (Q24.40) */
#define LLOC_EKF_FX_J_ONE ((int64_t)1099511627776)  /* 1.0 in Q24.40 (2^40) */

/* Out of line where inlining would put sibling frames on one chain (the stack of the F103,
 * docs/fixed-point-ekf.md, "On the Cortex-M3"): LLOC_FX_NOINLINE (fixed.h); no effect on a result.
 * LLOC_EKF_FX_INLINE: */
#if defined(__GNUC__)
#define LLOC_EKF_FX_INLINE inline __attribute__((always_inline))
#else
#define LLOC_EKF_FX_INLINE inline
#endif
/* (-Os keeps a static inline function out of line: the few primitives of every product are forced
 * inline, the rest left to the compiler) */

/* The operations every matrix product is made of, each defined once in ekf_fx_mat.c (out of line:
 * inline at every call site they made up a third of the EKF's code on the M3):
 *   lloc_ekf_fx_priv_mac     acc += *a *b, exact; a 128-bit signed overflow saturates acc and counts
 *                            in *st (never a wrap); the factors by address (nearly all are array
 *                            entries: four registers, no stacked arguments at the call);
 *   lloc_ekf_fx_priv_q24     a Q64 accumulator (covariance x Jacobian) as Q40.24: rounded (half
 *                            up), saturated and counted (the accumulator by address);
 *   lloc_ekf_fx_priv_rshr_i64  round(v / 2^s) of the 128-bit v (by address), s <= 127,
 *                            as int64 (half up), saturated and counted;
 *   (a +- b saturated and counted: fixed.h's lloc_fx_add64 / lloc_fx_sub64);
 *   lloc_ekf_fx_priv_mulq    round(a b / 2^s), s <= 127: the product of two Q numbers;
 *   lloc_ekf_fx_priv_mul     the exact 128-bit product (fixed.h's, once);
 *   (round(a b / 2^s) as fixed.c rounds, half away from zero, saturated: fixed.h's lloc_fx_mul64);
 *   lloc_ekf_fx_priv_bits    the bit length of |v|. */
lloc_fx_i128_t lloc_ekf_fx_priv_mul(int64_t a, int64_t b);
unsigned lloc_ekf_fx_priv_bits(lloc_fx_i128_t v);
void lloc_ekf_fx_priv_mac(lloc_fx_i128_t *acc, const int64_t *a, const int64_t *b, lloc_fx_stats_t *st);
int64_t lloc_ekf_fx_priv_q24(const lloc_fx_i128_t *acc, lloc_fx_stats_t *st);
int64_t lloc_ekf_fx_priv_rshr_i64(const lloc_fx_i128_t *v, unsigned s, lloc_fx_stats_t *st);
int64_t lloc_ekf_fx_priv_mulq(int64_t a, int64_t b, unsigned s, lloc_fx_stats_t *st);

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
int64_t lloc_ekf_fx_priv_div1000(const lloc_fx_i128_t *x, unsigned sh, lloc_fx_stats_t *st);
/* lloc_ekf_fx_priv_div1000 of the exact product a b */
int64_t lloc_ekf_fx_priv_mul_div1000(int64_t a, int64_t b, unsigned sh, lloc_fx_stats_t *st);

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

/* A9 (3x3 row-major) = diag(xy, xy, th): a diagonal P or, with 2^40 twice, the identity in Q40 */
void lloc_ekf_fx_priv_diag3(int64_t *A9, int64_t xy, int64_t th);

/* Free every map-line slot. */
void lloc_ekf_fx_priv_slots_free(lloc_ekf_fx_consider_t *cs);

#endif /* LINELOC_EKF_FX_PRIV_H */
