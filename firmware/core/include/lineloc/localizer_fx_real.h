/**
 * @file localizer_fx_real.h
 * @brief The fixed localizer's configuration and inputs from the real (float/double) ones, and its
 *        pose back: for hosts and tests (the replay through the fixed core, the comparison with the
 *        double build). Not part of a fixed-point image: it reads lloc_real_t.
 */
#ifndef LINELOC_LOCALIZER_FX_REAL_H
#define LINELOC_LOCALIZER_FX_REAL_H

#include "lineloc/config.h"
#include "lineloc/localizer_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Every module's configuration in fixed units (lines, matching, EKF, odometry through the binary32
 * path the target takes: cfg_fx.h, the localizer's own fields). The real configuration must have
 * passed lloc_config_validate.
 * @return LLOC_OK; LLOC_ERR_RANGE with *bad_field for what the fixed build cannot take
 *         (a field beyond its fixed format; "loc.start_unknown": no search in this build).
 */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_cfg_from_real(const lloc_config_t *in, lloc_loc_fx_cfg_t *out,
                                                        const char **bad_field);

/** One cycle's inputs: the scan into *scan_buf (lloc_fx_scan_from_real), the heading to BAM32 and
 * mrad^2 Q40.24. @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_NONFINITE (scan geometry or heading). */
LLOC_MUST_CHECK lloc_status_t lloc_loc_fx_input_from_real(const lloc_loc_input_t *in, lloc_fx_scan_t *scan_buf,
                                                          lloc_loc_fx_input_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LOCALIZER_FX_REAL_H */
