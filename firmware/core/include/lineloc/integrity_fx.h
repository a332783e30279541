/**
 * @file integrity_fx.h
 * @brief The integrity monitor of integrity.h in fixed point, for cores without an FPU
 *        (docs/fixed-point-misc.md). Integers only.
 *
 * The same evidence, the same state machine (TRACKING / DEGRADED / LOST, the reasons, the bad and
 * the partial runs timed on the scans' clock, the NIS window, the camera count, the covariance
 * check) as lloc_integ_*: the discrete part is one text for both builds (integ_sm_priv.h), each
 * build keeping only its numeric tests (integrity_fx.c beside integrity.c). Every
 * decision is an exact integer comparison: shares are compared as cross products
 * (fused 2^30 < share_q30 wall), the windowed NIS mean as sum > max n, the position sigma of P
 * without a square root ((a - c)^2 + (P01 + P10)^2 > (2 T - a - c)^2).
 *
 * Units and formats:
 *   lengths        Q18.14 mm (segment ends, margins), sums of lengths in int64 Q18.14 mm
 *   wall_nn        sum len n n^T, int64 Q18.14 mm (len dy^2 / len^2 ...: as the localizer builds it)
 *   shares         Q2.30 in [0, 1] (-2^30: none); a binary32 share >= 2^-7 is exact in Q2.30
 *   angles         BAM32
 *   NIS            lloc_q40_24_t (int64 Q40.24, dimensionless): the EKF's NIS in the covariance
 *                  format. Q16.16 would saturate at 32768 and nis_cap may be 1e6; 2^-24 (6e-8) is
 *                  below any NIS that matters. A saturated NIS (INT64_MAX) counts as nis_cap.
 *   P              3x3 row-major lloc_q40_24_t in mm^2, mm mrad, mrad^2 (the shared design).
 *                  An entry of magnitude 2^62 or more (sigma >= 523 m / 523 rad) counts as too
 *                  large (the float build's non-finite P).
 *   time           t_us (uint64), bad_ms (uint32): integers already in the float build
 *   ray parameter  Q32.32 multiples of |m - o| (lloc_integ_fx_ray_hit)
 */
#ifndef LINELOC_INTEGRITY_FX_H
#define LINELOC_INTEGRITY_FX_H

#include "lineloc/fixed.h"
#include "lineloc/integrity.h"
#include "lineloc/lines_fx.h"
#include "lineloc/map_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LLOC_INTEG_FX_SHARE_NONE (-LLOC_Q30_ONE)  /**< no share (-1 in Q2.30) */
#define LLOC_INTEG_FX_NO_HIT ((int64_t)-4294967296)  /**< lloc_integ_fx_ray_hit: no map wall (-1 in Q32.32) */
/** An entry of P at or beyond this magnitude (2^62 in Q40.24) counts as too large. */
#define LLOC_INTEG_FX_P_LIMIT ((int64_t)4611686018427387904)  /* 2^62 */

/** Settings in fixed units (lloc_integ_cfg_t; made by lloc_integ_fx_cfg_from_f32, cfg_fx.h). */
typedef struct {
    uint32_t lost_after_ms;
    uint32_t degraded_after_ms;
    uint16_t good_after_scans;
    uint16_t min_wall_segments;
    lloc_q18_14_t min_wall_length_mm_q14;   /**< [100 mm, 10 m] */
    lloc_q2_30_t min_explained_share_q30;   /**< [0, 1] */
    lloc_q2_30_t good_share_q30;            /**< [min_explained_share, 1] */
    uint8_t free_space;
    lloc_q18_14_t through_margin_mm_q14;    /**< [10 mm, 5 m] */
    lloc_bam32_t agree_angle_bam32;         /**< (0, 1 rad] */
    lloc_q40_24_t nis_mean_max_q24;         /**< [1, 1000] */
    lloc_q40_24_t nis_cap_q24;              /**< [1, 1e6] */
    uint16_t heading_reject_count;
    uint64_t max_var_xy_mm2_q24;            /**< floor(max_sigma_xy^2), mm^2 in Q24 (UINT64_MAX: beyond) */
    int64_t max_var_theta_mrad2_q24;        /**< floor(max_sigma_theta^2), mrad^2 in Q24 */
    int64_t lost_sigma_xy_mm_q14;           /**< the sigma reported while LOST, mm Q14 */
    uint32_t blind_after_ms;                /**< [0, 600000], 0: never */
} lloc_integ_fx_cfg_t;

/** One scan's evidence (lloc_integ_scan_t in fixed units; lloc_integ_fx_scan_add builds it). */
typedef struct {
    int64_t wall_length_mm_q14;
    int64_t fused_length_mm_q14;
    uint16_t n_wall_segments;
    int64_t wall_nn_mm_q14[3];   /**< sum len n n^T (xx, xy, yy) over agreeing and contradicting segments */
    int64_t fused_nn_mm_q14[3];  /**< ... over the agreeing ones */
} lloc_integ_fx_scan_t;

/** The monitor (lloc_integ_t in fixed units; caller-owned). */
typedef struct {
    uint8_t state;
    uint8_t reasons;
    uint16_t good_scans;
    uint16_t heading_rejects;
    uint8_t bad_run;
    uint64_t last_bad_us;
    uint32_t bad_ms;
    uint64_t walls_us;                         /**< the blind clock (lloc_integ_t.walls_us) */
    uint8_t walls_known;
    lloc_q2_30_t explained_share_q30;          /**< of the last scan with walls (LLOC_INTEG_FX_SHARE_NONE: none yet) */
    lloc_q40_24_t nis_win_q24[LLOC_CFG_INTEG_WINDOW];
    uint16_t nis_n;
    uint16_t nis_head;
    lloc_q40_24_t nis_mean_q24;                /**< sum / n rounded (telemetry; the decision uses the sum) */
    lloc_q40_24_t nis_sum_q24;                 /**< exact */
    int64_t sigma_xy_mm_q14;                   /**< of the last P seen (INT64_MAX: too large) */
    int64_t sigma_theta_mrad_q14;
    uint32_t lost_count;
    uint32_t degraded_count;
} lloc_integ_fx_t;

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field "integ.<field>". */
LLOC_MUST_CHECK lloc_status_t lloc_integ_fx_cfg_validate(const lloc_integ_fx_cfg_t *cfg, const char **bad_field);

/** |p2 - p1| in Q18.14 mm (floor of the exact root; the localizer's len). */
lloc_q18_14_t lloc_integ_fx_seg_length(const lloc_fx_point_t *p1, const lloc_fx_point_t *p2);

/** Add one wall-long segment (p1, p2 in any one frame; agrees: fused or explained by the map) to
 * the evidence: its length and len n n^T = (dy^2, -dx dy, dx^2) / len, rounded to Q14 each.
 * Segments of zero length are ignored. */
void lloc_integ_fx_scan_add(lloc_integ_fx_scan_t *ev, const lloc_fx_point_t *p1, const lloc_fx_point_t *p2,
                            bool agrees);

/** lloc_integ_dir_share: the smallest explained share over the 8 sampled directions with enough
 * wall, Q2.30 (rounded; LLOC_INTEG_FX_SHARE_NONE when no direction has enough wall). */
lloc_q2_30_t lloc_integ_fx_dir_share(const lloc_integ_fx_scan_t *ev, lloc_q18_14_t min_wall_length_mm_q14);

/** lloc_integ_ray_hit on the fixed map lines: the ray parameter of the first map line met, Q32.32
 * (1 = at m), or LLOC_INTEG_FX_NO_HIT; lines whose direction is within 1e-3 mm^2 of the ray's
 * (|cross| <= 1e-9 m^2, as the float build) are parallel. */
int64_t lloc_integ_fx_ray_hit(const lloc_fx_point_t *o, const lloc_fx_point_t *m, const lloc_fx_mapline_t *lines,
                              const uint16_t *ids, size_t n, int64_t max_factor_q32, size_t *idx);

/** TRACKING, no evidence. */
void lloc_integ_fx_init(lloc_integ_fx_t *m);

/** One line update's NIS, Q40.24 (above nis_cap or saturated: nis_cap; negative: 0). */
void lloc_integ_fx_line_nis(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, lloc_q40_24_t nis_q24);

/** One camera heading: accepted (1) or rejected (0). */
void lloc_integ_fx_heading(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, uint8_t accepted);

/** One scan's evidence at time t_us. */
void lloc_integ_fx_scan(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, uint64_t t_us,
                        const lloc_integ_fx_scan_t *ev);

/** End of the cycle at t_us: the covariance and blind checks and the state decision. P: 3x3
 *  row-major Q40.24. */
void lloc_integ_fx_cycle(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, const lloc_q40_24_t *P, uint64_t t_us);

/** Force LOST with this reason. */
void lloc_integ_fx_force_lost(lloc_integ_fx_t *m, uint8_t reason);

/** A new pose was set: evidence forgotten, DEGRADED (RECOVERED) until good scans confirm it. */
void lloc_integ_fx_new_pose(lloc_integ_fx_t *m);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_INTEGRITY_FX_H */
