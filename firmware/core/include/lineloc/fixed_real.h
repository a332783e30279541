/**
 * @file fixed_real.h
 * @brief Conversions between the fixed-point types (fixed.h, lines_fx.h) and lloc_real_t, for the
 *        host tool, tests and the comparison against the float/double builds. Not part of a
 *        fixed-point target's image (it is the only fixed-point file that computes in floating point).
 */
#ifndef LINELOC_FIXED_REAL_H
#define LINELOC_FIXED_REAL_H

#include "lineloc/fixed.h"
#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** BAM32 <-> radians: to (-pi, pi] (-2^31 gives +pi, as atan2 would), and from any finite angle
 * (reduced modulo one turn, rounded to the nearest unit; non-finite gives 0). */
lloc_real_t lloc_fx_bam32_to_rad(lloc_bam32_t a);
lloc_bam32_t lloc_fx_bam32_from_rad(lloc_real_t rad);
/** Radians -> turns in Q16.48 (|rad| below 2^15 turns; beyond saturates; non-finite gives 0). */
lloc_q16_48_t lloc_fx_turn_q48_from_rad(lloc_real_t rad);

/** v / 2^frac, and round(x 2^frac) saturated to int64 (counted in st; NaN gives 0, counted). */
lloc_real_t lloc_fx_q_to_real(int64_t v, unsigned frac);
int64_t lloc_fx_q_from_real(lloc_real_t x, unsigned frac, lloc_fx_stats_t *st);

/**
 * The fixed configuration of a real one: lengths in Q18.14 mm (max_range_m above 65.535 m becomes
 * 65535 mm: no range of the scan type is longer), N2 = lloc_lines_n2(in). The de-skew fields are
 * the localizer's (lloc_loc_fx_own_cfg_t; lloc_lines_fx_motion_t), not the extractor's. @return LLOC_OK, LLOC_ERR_ARG (NULL) or
 * LLOC_ERR_RANGE (in does not validate; *out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_lines_fx_cfg_from_real(const lloc_lines_cfg_t *in, lloc_lines_fx_cfg_t *out);

/** The fixed scan of a real one (the same beams; angles to BAM32 and Q16.48 turns). LLOC_ERR_ARG
 * for NULL or more than LLOC_CFG_MAX_BEAMS beams, LLOC_ERR_NONFINITE for a non-finite angle. */
LLOC_MUST_CHECK lloc_status_t lloc_fx_scan_from_real(const lloc_scan_t *in, lloc_fx_scan_t *out);

/** A fixed segment in the real build's units (m, rad, m^2, rad m, rad/m). threshold_m too. */
void lloc_fx_segment_to_real(const lloc_fx_segment_t *in, lloc_segment_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_FIXED_REAL_H */
