/* Wheel odometry in fixed point (odom_fx.h): odom.c step for step, on integers. Units and the
 * error feedback of the outputs: docs/fixed-point-misc.md. */
#include "lineloc/odom_fx.h"

#define PRV_US_PER_S 1000000u
/* an accepted step's wheel travel must stay below 2^31 - 2 units of Q18.14 once rounded (131 m) */
#define PRV_TRAVEL_MAX_Q44 ((int64_t)2305843007066210304)  /* (2^31 - 2) 2^30 */
#define PRV_MPT_MAX_Q44 ((int64_t)144115188075855872)  /* 2^57: 8192 mm per tick */
#define PRV_SPEED_MAX_Q32 ((uint64_t)20000u << 32)  /* 20 m/s */
#define PRV_BAM_PER_MM_MAX_Q32 ((int64_t)72057594037927936)  /* 2^56; track above 50 mm: 1.37e7 units per mm */

/* LLOC_FX_NOINLINE (fixed.h) in this file: out of line where one copy serves every caller (the
 * validation's first failing field: one tail in lloc_odom_fx_cfg_validate, the compiler would
 * otherwise copy its store of the name into every branch); no effect on a result. */

/* The first field out of its range, in odom.c's order, or NULL (early returns) */
static LLOC_FX_NOINLINE const char *prv_bad_field(const lloc_odom_fx_cfg_t *cfg)
{
    const int64_t mpt_max = cfg->mm_per_tick_left_q44 > cfg->mm_per_tick_right_q44 ? cfg->mm_per_tick_left_q44
                                                                                    : cfg->mm_per_tick_right_q44;
    if (cfg->mm_per_tick_left_q44 <= 0 || cfg->mm_per_tick_left_q44 > PRV_MPT_MAX_Q44 ||
        cfg->mm_per_tick_right_q44 <= 0 || cfg->mm_per_tick_right_q44 > PRV_MPT_MAX_Q44) {
        return "odom.wheel_diameter_m";
    }
    if (cfg->slack_q44 < mpt_max || cfg->slack_q44 > PRV_MPT_MAX_Q44) {
        return "odom.wheel_ratio";
    }
    if (cfg->bam_per_mm_q32 <= 0 || cfg->bam_per_mm_q32 > PRV_BAM_PER_MM_MAX_Q32) {
        return "odom.track_m";
    }
    if (cfg->counter_bits != 16u && cfg->counter_bits != 32u) {
        return "odom.counter_bits";
    }
    if (cfg->left_sign != 1 && cfg->left_sign != -1) {
        return "odom.left_sign";
    }
    if (cfg->right_sign != 1 && cfg->right_sign != -1) {
        return "odom.right_sign";
    }
    if (cfg->max_speed_mm_s_q32 == 0u || cfg->max_speed_mm_s_q32 > PRV_SPEED_MAX_Q32) {
        return "odom.max_wheel_speed_m_s";
    }
    return NULL;  /* all fields in range */
}

lloc_status_t lloc_odom_fx_cfg_validate(const lloc_odom_fx_cfg_t *cfg, const char **bad_field)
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

void lloc_odom_fx_init(lloc_odom_fx_t *od, const lloc_odom_fx_cfg_t *cfg)
{
    od->cfg = cfg;
    od->anchor_left = 0u;
    od->anchor_right = 0u;
    od->since_anchor_us = 0u;
    od->primed = false;
    od->n_steps = 0u;
    od->n_jumps = 0u;
    od->n_reanchors = 0u;
    od->consecutive_jumps = 0u;
    od->rem_left_q44 = 0;
    od->rem_right_q44 = 0;
    od->rem_ds_q45 = 0;
    od->rem_theta_q16 = 0;
}

int32_t lloc_odom_fx_counter_diff(uint32_t cur, uint32_t prev, uint8_t bits)
{
    /* lloc_odom_counter_diff */
    if (bits >= 32u) {
        const uint32_t d = cur - prev;
        return (d & 0x80000000u) != 0u ? -(int32_t)(~d) - 1 : (int32_t)d;  /* two's complement, no UB */
    }
    const uint32_t mask = (1u << bits) - 1u;
    const uint32_t half = 1u << (bits - 1u);
    const uint32_t d = (cur - prev) & mask;
    return (d & half) != 0u ? (int32_t)d - (int32_t)(mask + 1u) : (int32_t)d;
}

static void prv_zero(lloc_odom_fx_delta_t *out, uint32_t dt_us)
{
    out->d_left_mm_q14 = 0;
    out->d_right_mm_q14 = 0;
    out->ds_mm_q14 = 0;
    out->dtheta_bam = 0;
    out->dt_us = dt_us;
}

static uint32_t prv_abs32(int32_t v) { return v < 0 ? 0u - (uint32_t)v : (uint32_t)v; }

/* |ticks| mm_per_tick 1e6 > v_max span + slack 1e6, exactly (mm * 2^44 * 1e6 on both sides; the
 * float build's |d| > max_wheel_speed span + m_per_tick max(kl, kr)), for both wheels: the right
 * side once */
static bool prv_is_jump(const lloc_odom_fx_cfg_t *cfg, int32_t dl, int32_t dr, uint32_t span_us)
{
    const lloc_fx_i128_t speed = lloc_fx_u128_shl(lloc_fx_u128_mul_u64(cfg->max_speed_mm_s_q32, span_us), 12u);
    const lloc_fx_i128_t rhs =
        lloc_fx_i128_add(speed, lloc_fx_u128_mul_u64((uint64_t)cfg->slack_q44, PRV_US_PER_S));
    const uint32_t ticks[2] = {prv_abs32(dl), prv_abs32(dr)};
    const int64_t mpt[2] = {cfg->mm_per_tick_left_q44, cfg->mm_per_tick_right_q44};
    for (int w = 0; w < 2; ++w) {
        const lloc_fx_i128_t lhs = lloc_fx_u128_mul_u64((uint64_t)ticks[w] * PRV_US_PER_S, (uint64_t)mpt[w]);
        if (lloc_fx_u128_cmp(lhs, rhs) > 0) {
            return true;
        }
    }
    return false;
}

/* sign * ticks * mm_per_tick in Q44; false when beyond PRV_TRAVEL_MAX_Q44 */
static bool prv_travel(int8_t sign, int32_t ticks, int64_t mpt_q44, int64_t *travel_q44)
{
    const lloc_fx_i128_t p = lloc_fx_u128_mul_u64(prv_abs32(ticks), (uint64_t)mpt_q44);
    if (p.hi != 0u || p.lo > (uint64_t)PRV_TRAVEL_MAX_Q44) {
        return false;
    }
    const int64_t mag = (int64_t)p.lo;
    *travel_q44 = ((ticks < 0) != (sign < 0)) ? -mag : mag;
    return true;
}

/* round((v + *rem) / 2^s) with the new remainder left in *rem (error feedback); out of line:
 * inline at its four call sites it was four copies */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static int64_t prv_carry(int64_t v, int64_t *rem, unsigned s)
{
    const int64_t t = v + *rem;
    const int64_t q = lloc_fx_rshr64(t, s);
    *rem = t - q * (int64_t)((uint64_t)1u << s);
    return q;
}

static void prv_accept(lloc_odom_fx_t *od, uint32_t left_raw, uint32_t right_raw)
{
    od->anchor_left = left_raw;
    od->anchor_right = right_raw;
    od->since_anchor_us = 0u;
    od->consecutive_jumps = 0u;
}

lloc_status_t lloc_odom_fx_update(lloc_odom_fx_t *od, uint32_t left_raw, uint32_t right_raw, uint32_t dt_us,
                                  lloc_odom_fx_delta_t *out, lloc_fx_stats_t *st)
{
    if (od == NULL || od->cfg == NULL || out == NULL || st == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_odom_fx_cfg_t *cfg = od->cfg;
    if (!od->primed) {
        prv_accept(od, left_raw, right_raw);
        od->primed = true;
        prv_zero(out, dt_us);
        return LLOC_OK;
    }
    uint32_t span_us = od->since_anchor_us + dt_us;
    if (span_us < dt_us) {
        span_us = UINT32_MAX;  /* 71 minutes without an accepted step */
        st->n_overflow++;
    }
    const int32_t dl = lloc_odom_fx_counter_diff(left_raw, od->anchor_left, cfg->counter_bits);
    const int32_t dr = lloc_odom_fx_counter_diff(right_raw, od->anchor_right, cfg->counter_bits);
    if (prv_is_jump(cfg, dl, dr, span_us)) {
        od->n_jumps++;
        od->consecutive_jumps++;
        if (od->consecutive_jumps >= LLOC_ODOM_REANCHOR_AFTER) {
            /* the counter really moved (reset, swapped encoder): start over from here */
            prv_accept(od, left_raw, right_raw);
            od->n_reanchors++;
        } else {
            od->since_anchor_us = span_us;  /* a glitch: measure the next step from the good anchor */
        }
        prv_zero(out, dt_us);
        return LLOC_ERR_JUMP;
    }
    int64_t l_q44 = 0;
    int64_t r_q44 = 0;
    const bool fits = prv_travel(cfg->left_sign, dl, cfg->mm_per_tick_left_q44, &l_q44) &&
                      prv_travel(cfg->right_sign, dr, cfg->mm_per_tick_right_q44, &r_q44);
    prv_accept(od, left_raw, right_raw);
    if (!fits) {
        st->n_overflow++;
        prv_zero(out, span_us);
        return LLOC_ERR_OVERFLOW;
    }
    od->n_steps++;
    out->d_left_mm_q14 = (int32_t)prv_carry(l_q44, &od->rem_left_q44, 30u);
    out->d_right_mm_q14 = (int32_t)prv_carry(r_q44, &od->rem_right_q44, 30u);
    out->ds_mm_q14 = (int32_t)prv_carry(l_q44 + r_q44, &od->rem_ds_q45, 31u);
    /* (right - left) / track: Q44 mm x Q32 units per mm = Q76, taken to Q16 */
    const lloc_fx_i128_t th_q76 = lloc_fx_i128_mul_i64(r_q44 - l_q44, cfg->bam_per_mm_q32);
    const int64_t th_q16 = lloc_fx_i128_to_i64(lloc_fx_i128_rshr(th_q76, 60u), st);
    out->dtheta_bam = prv_carry(th_q16, &od->rem_theta_q16, 16u);
    out->dt_us = span_us;
    return LLOC_OK;
}
