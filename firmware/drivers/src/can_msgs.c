/* The CAN frames in our types, over the cantools-generated pack/unpack (see can_msgs.h), and the
 * integer scaling between wire integers and physical values (issue 16). */
#include "lineloc/can_msgs.h"

#include <string.h>

#include "lineloc/f32i.h"
#include "lineloc/le_bytes.h"
#include "lineloc/lineloc_can.h"
#include "lineloc/lineloc_can_scale.h"

/* Our ids and length must be the DBC's (a regenerated header with other ids fails to build). */
_Static_assert(LLOC_CAN_ID_CAMERA_HEADING == LINELOC_CAN_CAMERA_HEADING_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_POSE == LINELOC_CAN_LOCALIZER_POSE_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_POSE_COV == LINELOC_CAN_LOCALIZER_POSE_COV_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_STATUS == LINELOC_CAN_LOCALIZER_STATUS_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_PARAM_REQUEST == LINELOC_CAN_PARAM_REQUEST_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_PARAM_RESPONSE == LINELOC_CAN_PARAM_RESPONSE_FRAME_ID, "id");
_Static_assert(LINELOC_CAN_CAMERA_HEADING_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_POSE_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_POSE_COV_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_STATUS_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_PARAM_REQUEST_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_PARAM_RESPONSE_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LLOC_CAN_PARAM_RESET_DEFAULTS == LINELOC_CAN_PARAM_REQUEST_PARAM_OP_RESET_DEFAULTS_CHOICE,
               "op");
_Static_assert(LLOC_CAN_ID_INTEGRITY == LINELOC_CAN_LOCALIZER_INTEGRITY_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_SET_POSE == LINELOC_CAN_LOCALIZER_SET_POSE_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_SET_POSE_SIGMA == LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_RELOCALIZE == LINELOC_CAN_LOCALIZER_RELOCALIZE_FRAME_ID, "id");
_Static_assert(LLOC_CAN_ID_CMD_ACK == LINELOC_CAN_LOCALIZER_COMMAND_ACK_FRAME_ID, "id");
_Static_assert(LINELOC_CAN_LOCALIZER_INTEGRITY_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_SET_POSE_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_RELOCALIZE_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LINELOC_CAN_LOCALIZER_COMMAND_ACK_LENGTH == LLOC_CAN_DLC, "dlc");
_Static_assert(LLOC_CAN_CMD_SET_POSE == LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_KIND_SET_POSE_CHOICE &&
                   LLOC_CAN_CMD_SET_POSE_SIGMA == LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_KIND_SET_POSE_SIGMA_CHOICE &&
                   LLOC_CAN_CMD_RELOCALIZE == LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_KIND_RELOCALIZE_CHOICE,
               "command kinds");

#define PRV_HEADING_NOT_AVAILABLE_RAW INT16_MIN  /* the camera's "no heading" (DBC comment) */

/* ------------------------------------------------------------------------------------------ */
/* Scaling (docs/protocol/can.md, "Scaling")                                                   */
/* ------------------------------------------------------------------------------------------ */

_Static_assert(LINELOC_CAN_MAX_DECIMALS == 5u, "one row per scale 10^0 ... 10^-5 below");

static int32_t prv_clamp(int64_t v, int32_t lo, int32_t hi)
{
    return v < (int64_t)lo ? lo : (v > (int64_t)hi ? hi : (int32_t)v);
}

/* NaN: 0 clamped into the range; +-Inf: the nearer end */
static lloc_status_t prv_nonfinite(bool is_nan, bool negative, int32_t lo, int32_t hi, int32_t *raw)
{
    *raw = is_nan ? prv_clamp(0, lo, hi) : (negative ? lo : hi);
    return LLOC_ERR_NONFINITE;
}

static lloc_status_t prv_saturate(int64_t v, int32_t lo, int32_t hi, int32_t *raw)
{
    *raw = prv_clamp(v, lo, hi);
    return (v < (int64_t)lo || v > (int64_t)hi) ? LLOC_ERR_RANGE : LLOC_OK;
}

#if defined(LLOC_CFG_REAL_DOUBLE)
/* The host reference build computes cantools' own expression: value / scale in double, rounded
 * half to even (rint in the default rounding mode is Python's round). */
static const double prv_scale_d[LINELOC_CAN_MAX_DECIMALS + 1u] = {1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5};

lloc_status_t lloc_can_raw_from_real(lloc_real_t value, uint8_t decimals, int32_t raw_min, int32_t raw_max,
                                     int32_t *raw)
{
    if (raw == NULL || decimals > LINELOC_CAN_MAX_DECIMALS || raw_min > raw_max) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_isfinite(value)) {
        return prv_nonfinite(isnan(value) != 0, value < 0.0, raw_min, raw_max, raw);
    }
    const double q = rint(value / prv_scale_d[decimals]);
    const double lim = 1099511627776.0;  /* 2^40: far outside every range, exact in int64 */
    return prv_saturate((int64_t)(q < -lim ? -lim : (q > lim ? lim : q)), raw_min, raw_max, raw);
}

lloc_real_t lloc_can_real_from_raw(int32_t raw, uint8_t decimals)
{
    return decimals > LINELOC_CAN_MAX_DECIMALS ? 0.0 : (double)raw * prv_scale_d[decimals];
}
#else
static const uint32_t prv_pow10[LINELOC_CAN_MAX_DECIMALS + 1u] = {1u, 10u, 100u, 1000u, 10000u, 100000u};
static const uint32_t prv_tie_q31[LINELOC_CAN_MAX_DECIMALS + 1u] = LINELOC_CAN_TIE_TOWARD_ZERO_Q31;
#define PRV_MAG_MAX ((uint64_t)1u << 40)  /* far outside every range (int32) */

/* the bits of a single (C11 6.5.2.3: reading the other member reinterprets them) */
typedef union {
    float f;
    uint32_t u;
} prv_f32_bits_t;
_Static_assert(sizeof(float) == sizeof(uint32_t), "IEEE single");

/* An exact tie n + 1/2 (n < 2^31) that cantools' double quotient puts just below the tie:
 * its significand (2n + 1 normalised to [2^31, 2^32)) above the threshold of the scale. */
static bool prv_tie_toward_zero(uint64_t n, uint8_t k)
{
    if (n >= ((uint64_t)1u << 31)) {
        return false;  /* beyond int32: saturated whichever way it goes */
    }
    uint32_t x = (uint32_t)(2u * (uint32_t)n + 1u);
    while ((x & 0x80000000u) == 0u) {
        x <<= 1u;
    }
    return x > prv_tie_q31[k];
}

/* |value| * 10^k rounded as cantools rounds it (ties to even, but see prv_tie_toward_zero),
 * from the value's IEEE bits: |value| = m * 2^e exactly, m < 2^24, so the product
 * m * 10^k < 2^41 is exact in 64 bits and the rounding is that of its binary fraction.
 * Saturates at PRV_MAG_MAX. */
static uint64_t prv_scaled_mag(uint32_t bits, uint8_t k)
{
    const uint32_t bexp = (bits >> 23) & 0xFFu;
    uint32_t m = bits & 0x7FFFFFu;
    int32_t e = -149;  /* subnormal */
    if (bexp != 0u) {
        m |= 0x800000u;
        e = (int32_t)bexp - 150;
    }
    const uint64_t t = (uint64_t)m * prv_pow10[k];
    if (e >= 0) {
        return e > 20 ? PRV_MAG_MAX : ((t << (uint32_t)e) > PRV_MAG_MAX ? PRV_MAG_MAX : (t << (uint32_t)e));
    }
    const uint32_t sh = (uint32_t)(-e);
    if (sh > 41u) {
        return 0u;  /* t < 2^41: below 1/2, not a tie */
    }
    const uint32_t sh_half = sh - 1u;
    const uint64_t half = (uint64_t)1u << sh_half;
    const uint64_t n = t >> sh;
    const uint64_t rem = t & ((half << 1u) - 1u);
    if (rem != half) {
        return rem > half ? n + 1u : n;
    }
    return ((n & 1u) == 0u || prv_tie_toward_zero(n, k)) ? n : n + 1u;
}

lloc_status_t lloc_can_raw_from_real(lloc_real_t value, uint8_t decimals, int32_t raw_min, int32_t raw_max,
                                     int32_t *raw)
{
    if (raw == NULL || decimals > LINELOC_CAN_MAX_DECIMALS || raw_min > raw_max) {
        return LLOC_ERR_ARG;
    }
    prv_f32_bits_t pun;
    pun.f = value;
    const uint32_t bits = pun.u;
    const bool negative = (bits >> 31) != 0u;
    if ((bits & 0x7F800000u) == 0x7F800000u) {
        return prv_nonfinite((bits & 0x7FFFFFu) != 0u, negative, raw_min, raw_max, raw);
    }
    const int64_t mag = (int64_t)prv_scaled_mag(bits, decimals);
    return prv_saturate(negative ? -mag : mag, raw_min, raw_max, raw);
}

lloc_real_t lloc_can_real_from_raw(int32_t raw, uint8_t decimals)
{
    /* correctly rounded, hence the float nearest cantools' double raw * scale (|raw| < 2^24) */
    return decimals > LINELOC_CAN_MAX_DECIMALS
               ? 0.0f
               : lloc_rop_div(lloc_rop_from_i64(raw), lloc_rop_from_i64((int64_t)prv_pow10[decimals]));
}
#endif

void lloc_can_heading_cfg_default(lloc_can_heading_cfg_t *cfg)
{
    cfg->max_age_ms = 200u;            /* two camera periods */
    cfg->max_var_rad2 = LLOC_R(0.5);   /* sigma 40 deg: a heading worse than that is no help */
    cfg->max_counter_jump = 10u;       /* 1 s of frames at 10 Hz */
}

lloc_status_t lloc_can_heading_cfg_validate(const lloc_can_heading_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (cfg->max_age_ms == 0u) {
        bad = "can_heading.max_age_ms";
    } else if (!lloc_rop_finite(cfg->max_var_rad2) || !lloc_rop_lt(LLOC_R(0.0), cfg->max_var_rad2)) {
        bad = "can_heading.max_var_rad2";
    } else if (cfg->max_counter_jump == 0u) {
        bad = "can_heading.max_counter_jump";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

void lloc_can_heading_rx_init(lloc_can_heading_rx_t *rx, const lloc_can_heading_cfg_t *cfg)
{
    memset(rx, 0, sizeof(*rx));
    rx->cfg = cfg;
}

uint32_t lloc_can_heading_rejected(const lloc_can_heading_stats_t *s)
{
    return s->wrong_id + s->wrong_dlc + s->repeated + s->resync + s->not_available +
           s->out_of_range + s->stale;
}

/* The step from ref to c (mod 256) when it is in sequence (1..max_jump), else 0. */
static uint8_t prv_step_in_seq(uint8_t c, uint8_t ref, uint8_t max_jump)
{
    const uint8_t step = (uint8_t)(c - ref);
    return step <= max_jump ? step : 0u;
}

/* The checks on the values of a well-formed frame: LLOC_OK, or the rejection (not yet counted). */
static lloc_status_t prv_heading_values(const lloc_can_heading_rx_t *rx, const struct lineloc_can_camera_heading_t *m,
                                        lloc_real_t var_rad2)
{
    if (m->heading == PRV_HEADING_NOT_AVAILABLE_RAW) {
        return LLOC_ERR_NONFINITE;
    }
    if (!lineloc_can_camera_heading_heading_is_in_range(m->heading) ||
        !lineloc_can_camera_heading_heading_var_is_in_range(m->heading_var) ||
        !lineloc_can_camera_heading_quality_is_in_range(m->quality) || lloc_rop_lt(rx->cfg->max_var_rad2, var_rad2)) {
        return LLOC_ERR_RANGE;
    }
    return m->sample_age > rx->cfg->max_age_ms ? LLOC_ERR_TIMEOUT : LLOC_OK;
}

/* Rolling counter of a well-formed frame whose values are good (or not: good): the step that
 * puts it in sequence (1..max_jump), or 0 (repeated / out of sequence, counted; an
 * out-of-sequence frame with good values becomes the candidate restart). */
static uint8_t prv_heading_sequence(lloc_can_heading_rx_t *rx, uint8_t c, bool good)
{
    const uint8_t mj = rx->cfg->max_counter_jump;
    if (!rx->have_counter) {
        return 1u;  /* the first frame with good values is accepted with any counter */
    }
    if (c == rx->last_counter) {
        rx->stats.repeated++;
        return 0u;
    }
    const uint8_t a = prv_step_in_seq(c, rx->last_counter, mj);
    const uint8_t b = prv_step_in_seq(c, rx->last_seen, mj);
    if (a != 0u || b != 0u) {
        return (a == 0u || (b != 0u && b < a)) ? b : a;
    }
    const uint8_t k = prv_step_in_seq(c, rx->cand_counter, mj);
    if (k != 0u) {
        /* follows the candidate (never when there is none: cand == last): the camera restarted;
         * the candidate's own frame stays dropped */
        rx->last_counter = rx->cand_counter;
        rx->last_seen = rx->cand_counter;
        return k;
    }
    rx->stats.resync++;
    if (good) {
        rx->cand_counter = c;  /* garbage or a restart: the next frame tells */
    }
    return 0u;
}

lloc_status_t lloc_can_heading_decode(lloc_can_heading_rx_t *rx, uint32_t id, uint8_t dlc,
                                      const uint8_t *data, uint32_t now_us, lloc_can_heading_t *out)
{
    if (rx == NULL || rx->cfg == NULL || data == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_can_heading_stats_t *s = &rx->stats;
    if (id != LLOC_CAN_ID_CAMERA_HEADING) {
        s->wrong_id++;
        return LLOC_ERR_NOT_FOUND;
    }
    struct lineloc_can_camera_heading_t m;
    if (dlc != LLOC_CAN_DLC || lineloc_can_camera_heading_unpack(&m, data, dlc) != 0) {
        s->wrong_dlc++;
        return LLOC_ERR_FORMAT;
    }
    const lloc_real_t var_rad2 =
        lloc_can_real_from_raw((int32_t)m.heading_var, LINELOC_CAN_CAMERA_HEADING_HEADING_VAR_DECIMALS);
    const lloc_status_t vst = prv_heading_values(rx, &m, var_rad2);
    const uint8_t step = prv_heading_sequence(rx, m.counter, vst == LLOC_OK);
    if (step == 0u) {
        return LLOC_ERR_STATE;
    }
    if (vst != LLOC_OK) {
        uint32_t *c = vst == LLOC_ERR_NONFINITE ? &s->not_available : (vst == LLOC_ERR_RANGE ? &s->out_of_range : &s->stale);
        (*c)++;
        if (rx->have_counter) {
            rx->last_seen = m.counter;  /* in sequence: a stretch of such frames keeps the chain */
        }
        return vst;
    }
    const uint8_t lost_before = rx->have_counter ? (uint8_t)(step - 1u) : 0u;
    rx->have_counter = true;
    rx->last_counter = m.counter;
    rx->last_seen = m.counter;
    rx->cand_counter = m.counter;  /* no candidate */
    s->lost += lost_before;

    /* raw +-31416 is +-3.1416 rad, just past pi: wrap into (-pi, pi] */
    out->heading_rad =
        lloc_rop_wrap_pi(lloc_can_real_from_raw(m.heading, LINELOC_CAN_CAMERA_HEADING_HEADING_DECIMALS));
    out->var_rad2 = var_rad2;
    out->quality_pct = m.quality;
    out->counter = m.counter;
    out->age_ms = m.sample_age;
    out->t_sample_us = now_us - (uint32_t)m.sample_age * 1000u;
    out->lost_before = lost_before;
    s->accepted++;
    return LLOC_OK;
}

void lloc_can_tx_init(lloc_can_tx_t *tx) { memset(tx, 0, sizeof(*tx)); }

/* The raw value of a saturating signal: the status only says whether it saturated. */
static int32_t prv_sat(lloc_real_t v, uint8_t decimals, int32_t raw_min, int32_t raw_max)
{
    int32_t raw = 0;
    (void)lloc_can_raw_from_real(v, decimals, raw_min, raw_max, &raw);
    return raw;
}

/* The arguments of lloc_can_raw_from_real for one signal of lineloc_can_scale.h */
#define PRV_SCALE(sig) sig##_DECIMALS, sig##_RAW_MIN, sig##_RAW_MAX

static void prv_frame(lloc_can_frame_t *f, uint32_t id) { f->id = id; f->dlc = LLOC_CAN_DLC; }

/* sqrt of a variance, saturated at the field maximum (the wire says "at least that") */
static lloc_real_t prv_sigma(lloc_real_t var)
{
    const lloc_real_t s = lloc_rop_sqrt(var);
    return lloc_rop_lt(LLOC_CAN_SIGMA_MAX, s) ? LLOC_CAN_SIGMA_MAX : s;
}

/* correlation from the unsaturated sigmas, clamped (rounding can push it just past 1) */
static lloc_real_t prv_corr(lloc_real_t pij, lloc_real_t pii, lloc_real_t pjj)
{
    const lloc_real_t den = lloc_rop_mul(lloc_rop_sqrt(pii), lloc_rop_sqrt(pjj));
    if (!lloc_rop_lt(LLOC_R(0.0), den)) {
        return LLOC_R(0.0);
    }
    lloc_real_t c = lloc_rop_div(pij, den);
    if (lloc_rop_lt(LLOC_R(1.0), c)) {
        c = LLOC_R(1.0);
    } else if (lloc_rop_lt(c, LLOC_R(-1.0))) {
        c = LLOC_R(-1.0);
    }
    return c;
}

#define PRV_P9_UPPER 0x137u /* the bits of P9's entries 0, 1, 2, 4, 5 and 8 */

lloc_status_t lloc_can_pose_encode(lloc_can_tx_t *tx, const lloc_pose_t *pose, const lloc_real_t *P9,
                                   lloc_can_frame_t *pose_frame, lloc_can_frame_t *cov_frame)
{
    if (tx == NULL || pose == NULL || P9 == NULL || pose_frame == NULL || cov_frame == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_rop_finite(pose->x_m) || !lloc_rop_finite(pose->y_m) || !lloc_rop_finite(pose->theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    /* upper triangle and diagonal: xx xy xt / yy yt / tt (P9's entries 0, 1, 2, 4, 5, 8) */
    for (unsigned i = 0u; i < 9u; ++i) {
        if (((PRV_P9_UPPER >> i) & 1u) != 0u && !lloc_rop_finite(P9[i])) {
            return LLOC_ERR_NONFINITE;
        }
    }
    const lloc_real_t pxx = P9[0], pxy = P9[1], pxt = P9[2], pyy = P9[4], pyt = P9[5], ptt = P9[8];
    /* checked before encoding: the pack would wrap an out-of-range raw value silently; a theta
     * so large (float: beyond about 2e9 rad) that lloc_wrap_pi cannot bring it into (-pi, pi]
     * is out of range too (it overflowed the int16 conversion once: tools/fuzz/regress/can/) */
    const lloc_real_t theta = lloc_rop_wrap_pi(pose->theta_rad);
    int32_t x_raw = 0;
    int32_t y_raw = 0;
    int32_t th_raw = 0;
    if (lloc_can_raw_from_real(pose->x_m, PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_POSE_X), &x_raw) != LLOC_OK ||
        lloc_can_raw_from_real(pose->y_m, PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_POSE_Y), &y_raw) != LLOC_OK ||
        lloc_can_raw_from_real(theta, PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_POSE_THETA), &th_raw) != LLOC_OK ||
        lloc_rop_lt(pxx, LLOC_R(0.0)) || lloc_rop_lt(pyy, LLOC_R(0.0)) || lloc_rop_lt(ptt, LLOC_R(0.0))) {
        return LLOC_ERR_RANGE;
    }

    struct lineloc_can_localizer_pose_t p;
    p.pose_x = x_raw;
    p.pose_y = y_raw;
    p.pose_theta = (int16_t)th_raw;
    p.counter = tx->pose_counter;

    struct lineloc_can_localizer_pose_cov_t c;
    c.sigma_x = (uint16_t)prv_sat(prv_sigma(pxx), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_X));
    c.sigma_y = (uint16_t)prv_sat(prv_sigma(pyy), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_Y));
    c.sigma_theta = (uint16_t)prv_sat(prv_sigma(ptt), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_THETA));
    c.corr_xy = (int8_t)prv_sat(prv_corr(pxy, pxx, pyy), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_CORR_XY));
    c.corr_x_theta = (int8_t)prv_sat(prv_corr(pxt, pxx, ptt), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_CORR_X_THETA));
    c.corr_y_theta = (int8_t)prv_sat(prv_corr(pyt, pyy, ptt), PRV_SCALE(LINELOC_CAN_LOCALIZER_POSE_COV_CORR_Y_THETA));
    c.counter = (uint8_t)(tx->pose_counter & 0x0Fu);

    prv_frame(pose_frame, LLOC_CAN_ID_POSE);
    prv_frame(cov_frame, LLOC_CAN_ID_POSE_COV);
    if (lineloc_can_localizer_pose_pack(pose_frame->data, &p, sizeof(pose_frame->data)) != (int)LLOC_CAN_DLC ||
        lineloc_can_localizer_pose_cov_pack(cov_frame->data, &c, sizeof(cov_frame->data)) != (int)LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;  /* cannot happen with 8-byte buffers; kept so a DBC change shows */
    }
    tx->pose_counter++;
    return LLOC_OK;
}

lloc_status_t lloc_can_status_encode(lloc_can_tx_t *tx, const lloc_can_status_t *st, lloc_can_frame_t *out)
{
    if (tx == NULL || st == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    struct lineloc_can_localizer_status_t m;
    m.health_ekf_init = (st->health & LLOC_CAN_HEALTH_EKF_INIT) != 0u ? 1u : 0u;
    m.health_lrf_ok = (st->health & LLOC_CAN_HEALTH_LRF_OK) != 0u ? 1u : 0u;
    m.health_heading_ok = (st->health & LLOC_CAN_HEALTH_HEADING_OK) != 0u ? 1u : 0u;
    m.health_odom_ok = (st->health & LLOC_CAN_HEALTH_ODOM_OK) != 0u ? 1u : 0u;
    m.health_config_defaults = (st->health & LLOC_CAN_HEALTH_CONFIG_DEFAULTS) != 0u ? 1u : 0u;
    m.health_lost = (st->health & LLOC_CAN_HEALTH_LOST) != 0u ? 1u : 0u;
    m.health_restart_pending = (st->health & LLOC_CAN_HEALTH_RESTART_PENDING) != 0u ? 1u : 0u;
    m.health_degraded = (st->health & LLOC_CAN_HEALTH_DEGRADED) != 0u ? 1u : 0u;
    m.counter = tx->status_counter;
    m.heading_fused = (uint16_t)(st->heading_fused & 0xFFFFu);
    m.heading_rejected = (uint16_t)(st->heading_rejected & 0xFFFFu);
    m.lines_fused = st->lines_fused > 255u ? 255u : (uint8_t)st->lines_fused;
    m.lrf_errors = (uint8_t)(st->lrf_errors & 0xFFu);
    prv_frame(out, LLOC_CAN_ID_STATUS);
    if (lineloc_can_localizer_status_pack(out->data, &m, sizeof(out->data)) != (int)LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;
    }
    tx->status_counter++;
    return LLOC_OK;
}

/* 0.1 s from whole milliseconds, rounded half to even (Python's round(ms / 100), exact here),
 * saturating at 25.5 s */
static uint8_t prv_tenths(uint32_t ms)
{
    if (ms >= 25500u) {
        return 255u;
    }
    uint32_t t = ms / 100u;
    const uint32_t r = ms % 100u;
    if (r > 50u || (r == 50u && (t & 1u) != 0u)) {
        t++;
    }
    return (uint8_t)t;
}

static uint8_t prv_bit(uint8_t bits, unsigned b) { return (uint8_t)((bits >> b) & 1u); }

lloc_status_t lloc_can_integ_encode(lloc_can_tx_t *tx, const lloc_can_integ_t *in, lloc_can_frame_t *out)
{
    if (tx == NULL || in == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    struct lineloc_can_localizer_integrity_t m;
    m.integ_state = in->state > 2u ? 2u : in->state;
    m.reloc_status = in->reloc_status > 5u ? 5u : in->reloc_status;
    m.reloc_reason = in->reloc_reason > 3u ? 3u : in->reloc_reason;
    m.pose_set = in->pose_set != 0u ? 1u : 0u;
    m.reason_unexplained = prv_bit(in->reasons, 0u);
    m.reason_nis = prv_bit(in->reasons, 1u);
    m.reason_heading = prv_bit(in->reasons, 2u);
    m.reason_cov = prv_bit(in->reasons, 3u);
    m.reason_command = prv_bit(in->reasons, 4u);
    m.reason_start = prv_bit(in->reasons, 5u);
    m.reason_recovered = prv_bit(in->reasons, 6u);
    m.reason_blind = prv_bit(in->reasons, 7u);
    m.reloc_found = in->reloc_found != 0u ? 1u : 0u;
    m.n_hyp = in->n_hyp > 127u ? 127u : (uint8_t)in->n_hyp;
    /* clamped to [-1, 1], NaN sent as 0 (lloc_can_raw_from_real saturates) */
    m.best_score = (int8_t)prv_sat(in->best_score, PRV_SCALE(LINELOC_CAN_LOCALIZER_INTEGRITY_BEST_SCORE));
    m.second_score = (int8_t)prv_sat(in->second_score, PRV_SCALE(LINELOC_CAN_LOCALIZER_INTEGRITY_SECOND_SCORE));
    m.explained_share =
        (int8_t)prv_sat(in->explained_share, PRV_SCALE(LINELOC_CAN_LOCALIZER_INTEGRITY_EXPLAINED_SHARE));
    m.bad_time = prv_tenths(in->bad_ms);
    m.counter = tx->integ_counter;
    prv_frame(out, LLOC_CAN_ID_INTEGRITY);
    if (lineloc_can_localizer_integrity_pack(out->data, &m, sizeof(out->data)) != (int)LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;
    }
    tx->integ_counter++;
    return LLOC_OK;
}

/* The three command frames: unpack, convert, check what the wire itself can get wrong. */
static lloc_status_t prv_cmd_set_pose(const uint8_t *data, lloc_can_cmd_t *out)
{
    struct lineloc_can_localizer_set_pose_t m;
    if (lineloc_can_localizer_set_pose_unpack(&m, data, LLOC_CAN_DLC) != 0) {
        return LLOC_ERR_FORMAT;
    }
    out->kind = LLOC_CAN_CMD_SET_POSE;
    out->seq = m.cmd_seq;
    out->x_m = lloc_can_real_from_raw(m.pose_x, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_X_DECIMALS);
    out->y_m = lloc_can_real_from_raw(m.pose_y, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_Y_DECIMALS);
    out->theta_rad = lloc_can_real_from_raw(m.pose_theta, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_THETA_DECIMALS);
    if (!lineloc_can_localizer_set_pose_pose_theta_is_in_range(m.pose_theta)) {
        out->bad_arg = LLOC_CAN_ARG_THETA;
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

static lloc_status_t prv_cmd_sigma(const uint8_t *data, lloc_can_cmd_t *out)
{
    struct lineloc_can_localizer_set_pose_sigma_t m;
    if (lineloc_can_localizer_set_pose_sigma_unpack(&m, data, LLOC_CAN_DLC) != 0) {
        return LLOC_ERR_FORMAT;
    }
    out->kind = LLOC_CAN_CMD_SET_POSE_SIGMA;
    out->seq = m.cmd_seq;
    out->sigma_xy_m =
        lloc_can_real_from_raw((int32_t)m.sigma_xy, LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_SIGMA_XY_DECIMALS);
    out->sigma_theta_rad =
        lloc_can_real_from_raw((int32_t)m.sigma_theta, LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_SIGMA_THETA_DECIMALS);
    if (m.sigma_xy == 0u) {
        out->bad_arg = LLOC_CAN_ARG_SIGMA_XY;  /* a sigma of 0 would claim a perfect pose */
        return LLOC_ERR_RANGE;
    }
    if (!lineloc_can_localizer_set_pose_sigma_sigma_theta_is_in_range(m.sigma_theta)) {
        out->bad_arg = LLOC_CAN_ARG_SIGMA_THETA;
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

lloc_status_t lloc_can_cmd_decode(uint32_t id, uint8_t dlc, const uint8_t *data, lloc_can_cmd_t *out)
{
    if (data == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (id != LLOC_CAN_ID_SET_POSE && id != LLOC_CAN_ID_SET_POSE_SIGMA && id != LLOC_CAN_ID_RELOCALIZE) {
        return LLOC_ERR_NOT_FOUND;
    }
    if (dlc != LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;
    }
    memset(out, 0, sizeof *out);
    if (id == LLOC_CAN_ID_SET_POSE) {
        return prv_cmd_set_pose(data, out);
    }
    if (id == LLOC_CAN_ID_SET_POSE_SIGMA) {
        return prv_cmd_sigma(data, out);
    }
    struct lineloc_can_localizer_relocalize_t m;
    if (lineloc_can_localizer_relocalize_unpack(&m, data, LLOC_CAN_DLC) != 0) {
        return LLOC_ERR_FORMAT;
    }
    out->kind = LLOC_CAN_CMD_RELOCALIZE;
    out->seq = m.cmd_seq;
    return LLOC_OK;
}

lloc_status_t lloc_can_cmd_ack_encode(const lloc_can_cmd_t *cmd, lloc_status_t result, uint8_t detail,
                                      uint8_t state, uint8_t reloc_status, lloc_can_frame_t *out)
{
    if (cmd == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    struct lineloc_can_localizer_command_ack_t m;
    m.cmd_kind = (uint8_t)(cmd->kind & 0x0Fu);
    m.cmd_seq = (uint8_t)(cmd->seq & 0x0Fu);
    m.cmd_result = (int8_t)(result < INT8_MIN ? INT8_MIN : (result > INT8_MAX ? INT8_MAX : result));
    m.cmd_detail = detail;
    m.integ_state = state > 2u ? 2u : state;
    m.reloc_status = reloc_status > 5u ? 5u : reloc_status;
    prv_frame(out, LLOC_CAN_ID_CMD_ACK);
    if (lineloc_can_localizer_command_ack_pack(out->data, &m, sizeof(out->data)) != (int)LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;
    }
    return LLOC_OK;
}

lloc_status_t lloc_can_param_request_decode(uint32_t id, uint8_t dlc, const uint8_t *data,
                                            lloc_can_param_req_t *out)
{
    if (data == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    if (id != LLOC_CAN_ID_PARAM_REQUEST) {
        return LLOC_ERR_NOT_FOUND;
    }
    struct lineloc_can_param_request_t m;
    if (dlc != LLOC_CAN_DLC || lineloc_can_param_request_unpack(&m, data, dlc) != 0) {
#if LLOC_CFG_ANSWER_MALFORMED
        /* what came of the op, seq and id, so that the answer can name the request */
        out->op = dlc >= 1u ? (uint8_t)(data[0] & 0x0Fu) : 0u;
        out->seq = dlc >= 1u ? (uint8_t)(data[0] >> 4) : 0u;
        out->param_id = dlc >= 3u ? lloc_le_get_u16(&data[1]) : 0u;
        out->value = LLOC_R(0.0);
#endif
        return LLOC_ERR_FORMAT;
    }
    out->op = m.param_op;
    out->seq = m.param_seq;
    out->param_id = m.param_id;
    out->value = (lloc_real_t)m.param_value;
    if (!lineloc_can_param_request_param_op_is_in_range(m.param_op)) {
        return LLOC_ERR_RANGE;
    }
    if (m.param_op == LLOC_CAN_PARAM_SET && !lloc_rop_finite(out->value)) {
        return LLOC_ERR_NONFINITE;
    }
    return LLOC_OK;
}

lloc_status_t lloc_can_param_response_encode(const lloc_can_param_req_t *req, lloc_status_t result,
                                             lloc_real_t value, lloc_can_frame_t *out)
{
    if (req == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    struct lineloc_can_param_response_t m;
    m.param_op = (uint8_t)(req->op & 0x0Fu);
    m.param_seq = (uint8_t)(req->seq & 0x0Fu);
    m.param_id = req->param_id;
    m.param_result = (int8_t)(result < INT8_MIN ? INT8_MIN : (result > INT8_MAX ? INT8_MAX : result));
    m.param_value = (float)value;
    prv_frame(out, LLOC_CAN_ID_PARAM_RESPONSE);
    if (lineloc_can_param_response_pack(out->data, &m, sizeof(out->data)) != (int)LLOC_CAN_DLC) {
        return LLOC_ERR_FORMAT;
    }
    return LLOC_OK;
}
