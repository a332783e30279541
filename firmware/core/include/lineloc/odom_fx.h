/**
 * @file odom_fx.h
 * @brief Wheel odometry in fixed point: lloc_odom (odom.h) for cores without an FPU
 *        (docs/fixed-point-misc.md). Integers only.
 *
 * The same steps as lloc_odom_update: free-running 16/32-bit counters differenced modulo 2^bits,
 * each wheel's own diameter (wheel_ratio), the jump test against max_wheel_speed (one tick of
 * slack), re-anchoring after LLOC_ODOM_REANCHOR_AFTER rejections, and the same counters. Units:
 *   time          integer microseconds (dt_us; a step after rejections covers their time too)
 *   wheel travel  per step, Q18.14 mm (61 nm; a tick of the paper's wheel is 153 um)
 *   ds            Q18.14 mm, midpoint of the axle
 *   dtheta        BAM32 units (2^32 per turn) in an int64, NOT reduced modulo a turn (a step after
 *                 rejections may turn by more than half a turn; reduce with lloc_fx_bam32_from_i64
 *                 where it is added to a heading)
 * Exactness: internally the travel of a tick is held in Q20.44 mm (5.7e-14 mm) and a step's
 * travel exactly (ticks x that constant), and each output carries its rounding remainder into the
 * next step (error feedback): the sum of the outputs over any number of steps is the exact travel
 * of the summed ticks within half an output unit plus the per-tick constant's error (at most
 * 2^-45 mm per tick: 6e-8 mm after 10^6 ticks), dtheta likewise within half a BAM32 unit plus
 * that error through 2^32 / (2 pi L). One step's output is within one unit (61 nm; 1 BAM32 unit)
 * of the exact value of that step alone.
 * The jump test is an exact integer comparison (128-bit products), so it decides as the exact
 * arithmetic would; the float build can differ only where its own rounding crosses the bound.
 */
#ifndef LINELOC_ODOM_FX_H
#define LINELOC_ODOM_FX_H

#include "lineloc/fixed.h"
#include "lineloc/odom.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Geometry and encoder setup in fixed units (lloc_odom_cfg_t; made by lloc_odom_fx_cfg_from_f32,
 * cfg_fx.h, from the binary32 configuration). */
typedef struct {
    int64_t mm_per_tick_left_q44;   /**< pi D 2/(1+q) / ticks_per_rev, mm in Q20.44, > 0 */
    int64_t mm_per_tick_right_q44;  /**< pi D 2q/(1+q) / ticks_per_rev */
    int64_t slack_q44;              /**< one tick of the larger wheel, mm Q20.44 (the jump test's slack) */
    uint64_t max_speed_mm_s_q32;    /**< max_wheel_speed, mm/s in Q32.32, (0, 20000] mm/s */
    int64_t bam_per_mm_q32;         /**< 2^32 / (2 pi track_mm): BAM32 units per mm of wheel
                                         difference, Q32.32 (track (50, 5000] mm) */
    uint8_t counter_bits;           /**< 16 or 32 */
    int8_t left_sign;               /**< +1 or -1 */
    int8_t right_sign;
} lloc_odom_fx_cfg_t;

/** Mutable state (caller-owned). */
typedef struct {
    const lloc_odom_fx_cfg_t *cfg;
    uint32_t anchor_left;           /**< counts of the last accepted reading */
    uint32_t anchor_right;
    uint32_t since_anchor_us;       /**< time since the anchor reading (saturates at UINT32_MAX, counted) */
    bool primed;
    uint32_t n_steps;               /**< accepted steps */
    uint32_t n_jumps;               /**< rejected steps */
    uint32_t n_reanchors;
    uint32_t consecutive_jumps;
    int64_t rem_left_q44;           /**< the rounding remainders carried to the next step (|.| <= 2^29) */
    int64_t rem_right_q44;
    int64_t rem_ds_q45;             /**< of ds = (left + right) / 2, in Q45 */
    int64_t rem_theta_q16;          /**< of dtheta, BAM32 units in Q16 */
} lloc_odom_fx_t;

/** One step (lloc_odom_delta_t in fixed units). */
typedef struct {
    lloc_q18_14_t d_left_mm_q14;    /**< left wheel travel, forward positive */
    lloc_q18_14_t d_right_mm_q14;
    lloc_q18_14_t ds_mm_q14;        /**< travel of the axle midpoint */
    int64_t dtheta_bam;             /**< heading change, CCW positive, BAM32 units (not reduced) */
    uint32_t dt_us;                 /**< time covered by this step */
} lloc_odom_fx_delta_t;

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field (if not NULL) "odom.<field>". */
LLOC_MUST_CHECK lloc_status_t lloc_odom_fx_cfg_validate(const lloc_odom_fx_cfg_t *cfg, const char **bad_field);

/** Start with no reading; the first lloc_odom_fx_update() only primes the counters. */
void lloc_odom_fx_init(lloc_odom_fx_t *od, const lloc_odom_fx_cfg_t *cfg);

/**
 * Take a new pair of raw counter readings, dt_us after the previous call (lloc_odom_update).
 * @return LLOC_OK with *out filled (zero motion on the priming call),
 *         LLOC_ERR_JUMP as lloc_odom_update (out zero motion, n_jumps, re-anchoring),
 *         LLOC_ERR_OVERFLOW when an accepted step's travel is beyond Q18.14 (131 m in one step:
 *           only after a very long dt): out zero motion, counted in *st, the anchor moved on,
 *         LLOC_ERR_ARG for NULL arguments (state unchanged).
 * @param st saturation counters (not NULL).
 */
LLOC_MUST_CHECK lloc_status_t lloc_odom_fx_update(lloc_odom_fx_t *od, uint32_t left_raw, uint32_t right_raw,
                                                  uint32_t dt_us, lloc_odom_fx_delta_t *out, lloc_fx_stats_t *st);

/** lloc_odom_counter_diff: cur - prev of a counter of `bits` bits (16 or 32), sign-extended. */
int32_t lloc_odom_fx_counter_diff(uint32_t cur, uint32_t prev, uint8_t bits);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_ODOM_FX_H */
