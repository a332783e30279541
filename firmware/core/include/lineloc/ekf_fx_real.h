/**
 * @file ekf_fx_real.h
 * @brief The fixed-point EKF's configuration and inputs from the real build's (ekf.h, types.h), for
 *        hosts, tests and the comparison with the float/double builds. Not part of a fixed-point
 *        target's image (it computes in floating point).
 */
#ifndef LINELOC_EKF_FX_REAL_H
#define LINELOC_EKF_FX_REAL_H

#include "lineloc/ekf.h"
#include "lineloc/ekf_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * The fixed configuration of a real one: m -> mm, rad -> mrad, variances x 10^6 (relative sigmas in
 * per mille, squared), the chi-square thresholds from lloc_chi2_quantile(1 and 2, gate_prob).
 * @return LLOC_OK; LLOC_ERR_ARG (NULL); LLOC_ERR_RANGE (in does not validate; *out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_cfg_from_real(const lloc_ekf_cfg_t *in, lloc_ekf_fx_cfg_t *out);

/** A measured line (robot frame: psi rad, rho m, cov rad^2, rad m, m^2) as the fixed EKF's. rho
 * beyond +-131 m or a covariance beyond Q40.24 is LLOC_ERR_OVERFLOW (saturated); non-finite
 * LLOC_ERR_NONFINITE. */
LLOC_MUST_CHECK lloc_status_t lloc_ekf_fx_line_from_real(const lloc_nline_t *in, lloc_ekf_fx_line_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_EKF_FX_REAL_H */
