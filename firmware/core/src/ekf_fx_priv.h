/* Helpers shared by the fixed-point EKF's files (ekf_fx.c, ekf_fx_update.c, ekf_fx_mat.c); not a
 * public interface. Formats: covariances Q40.24, Jacobians Q24.40 (ekf_fx.h). */
#ifndef LINELOC_EKF_FX_PRIV_H
#define LINELOC_EKF_FX_PRIV_H

#include "lineloc/ekf_fx.h"

#define LLOC_EKF_FX_CF 24u  /* fraction bits of a covariance (Q40.24) */
#define LLOC_EKF_FX_JF 40u  /* fraction bits of a Jacobian (Q24.40) */
#define LLOC_EKF_FX_J_ONE ((int64_t)1 << 40)

/* Kept out of line where inlining would put sibling frames on one chain (the stack of the F103,
 * docs/fixed-point-ekf.md, "On the Cortex-M3"); no effect on a result. */
#if defined(__GNUC__)
#define LLOC_EKF_FX_NOINLINE __attribute__((noinline))
#else
#define LLOC_EKF_FX_NOINLINE
#endif

/* acc += a b, exact; a 128-bit signed overflow saturates acc and counts in *st (never a wrap). */
void lloc_ekf_fx_priv_mac(lloc_fx_i128_t *acc, int64_t a, int64_t b, lloc_fx_stats_t *st);

/* A Q64 accumulator (covariance x Jacobian) as Q40.24: rounded, saturated and counted. */
int64_t lloc_ekf_fx_priv_q24(lloc_fx_i128_t acc, lloc_fx_stats_t *st);

/* out (r x c, row stride ldo) = J (r x n, Q24.40, stride ldj) X (n x c, Q40.24, stride ldx),
 * each entry rounded once. out must not alias X. */
void lloc_ekf_fx_priv_jx(int64_t *out, int ldo, const int64_t *J, int ldj, const int64_t *X, int ldx,
                         int r, int n, int c, lloc_fx_stats_t *st);

/* C <- A C for a 3 x k cross-covariance (stride ldc), A (3x3 row-major) = I but A[0][2], A[1][2]
 * (the motion's). */
void lloc_ekf_fx_priv_xcov_predict(int64_t *C, int ldc, int k, const int64_t *A9, lloc_fx_stats_t *st);

/* P (3x3 row-major) exactly symmetric with LDL^T pivots above the margin (docs/fixed-point-ekf.md,
 * "Guards"). */
bool lloc_ekf_fx_priv_pd3(const int64_t *P9);

/* A BAM32 angle (difference) in mrad, Q40.24; and a correction in mrad (xf) as BAM32 units. */
int64_t lloc_ekf_fx_priv_bam_to_mrad_q24(lloc_bam32_t a);
lloc_bam32_t lloc_ekf_fx_priv_mrad_to_bam(const lloc_fx_xf_t *mrad, lloc_fx_stats_t *st);

/* round(x / (1000 2^sh)): x rounded to 2^sh, then times 2^72 / 1000 (no division; within 1 LSB) */
int64_t lloc_ekf_fx_priv_div1000(lloc_fx_i128_t x, unsigned sh, lloc_fx_stats_t *st);

/* Free every map-line slot. */
void lloc_ekf_fx_priv_slots_free(lloc_ekf_fx_consider_t *cs);

#endif /* LINELOC_EKF_FX_PRIV_H */
