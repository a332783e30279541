/* binary32 configuration values to fixed point with integers only (cfg_fx.h): exact, or as the
 * float build rounds them. Why two modes and what each one matches: docs/fixed-point-misc.md. */
#include "lineloc/cfg_fx.h"

#include <string.h>

#include "wire_fx_priv.h"

/* LLOC_FX_NOINLINE (fixed.h) in this file: kept out of line: each section's fixed copy is in a
 * sibling frame, not beside the configuration being built (the F103's stack, docs/app.md "Static
 * stack"); no effect on a result. */

/* ---- binary32, taken apart (wire_fx.c's: one decoder, one rounding to binary32) ------------- */

typedef lloc_wire_fx_priv_f32_t prv_f32_t;

#define PRV_F32_ZERO LLOC_WIRE_FX_PRIV_ZERO
#define PRV_F32_FINITE LLOC_WIRE_FX_PRIV_FIN
#define PRV_F32_INF LLOC_WIRE_FX_PRIV_INF
#define PRV_F32_NAN LLOC_WIRE_FX_PRIV_NAN

static prv_f32_t prv_decode(uint32_t bits) { return lloc_wire_fx_priv_decode(bits); }

/* floor(x + 1/2) of x = +-m 2^s, m < 2^62 (a tie of a negative x goes up, to the smaller
 * magnitude); saturated and counted beyond int64 (-2^63 itself fits) */
static int64_t prv_round_half_up(bool neg, uint64_t m, int32_t s, lloc_fx_stats_t *st)
{
    return lloc_wire_fx_priv_to_i64(lloc_fx_i128_from_u64(m), s, neg,
                                    neg ? LLOC_WIRE_FX_PRIV_HALF_DOWN : LLOC_WIRE_FX_PRIV_HALF_UP, st);
}

int64_t lloc_fx_from_f32_bits(uint32_t bits, int frac, lloc_fx_stats_t *st)
{
    const prv_f32_t f = prv_decode(bits);
    if (f.cls == PRV_F32_NAN) {
        st->n_overflow++;
        return 0;
    }
    if (f.cls == PRV_F32_INF) {
        st->n_overflow++;
        return f.neg ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    /* |frac| beyond 400 moves every binary32 value past int64 or below 2^-63 anyway */
    const int32_t fr = frac > 400 ? 400 : (frac < -400 ? -400 : (int32_t)frac);
    return prv_round_half_up(f.neg, f.m, f.e + fr, st);
}

lloc_status_t lloc_fx_q_from_f32_bits(uint32_t bits, int frac, int64_t lo, int64_t hi, int64_t *out,
                                      lloc_fx_stats_t *st)
{
    if (out == NULL || st == NULL || lo > hi) {
        return LLOC_ERR_ARG;
    }
    const prv_f32_t f = prv_decode(bits);
    if (f.cls == PRV_F32_NAN || f.cls == PRV_F32_INF) {
        st->n_overflow++;
        *out = f.cls == PRV_F32_NAN ? 0 : (f.neg ? lo : hi);
        return LLOC_ERR_NONFINITE;
    }
    lloc_fx_stats_t mine;
    lloc_fx_stats_reset(&mine);
    int64_t v = lloc_fx_from_f32_bits(bits, frac, &mine);
    const bool out_of_range = mine.n_overflow != 0u || v < lo || v > hi;
    v = v < lo ? lo : (v > hi ? hi : v);
    *out = v;
    if (out_of_range) {
        st->n_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    return LLOC_OK;
}

uint32_t lloc_fx_f32_bits_from_f64_bits(uint64_t bits)
{
    const uint32_t sign = (uint32_t)(bits >> 63) << 31;
    const uint32_t ex = (uint32_t)(bits >> 52) & 0x7FFu;
    const uint64_t fr = bits & 0xFFFFFFFFFFFFFu;
    if (ex == 0x7FFu) {
        /* NaN: quiet, the top payload bits kept (as the Cortex-M4F and x86 conversions); Inf */
        return fr != 0u ? (sign | 0x7FC00000u | (uint32_t)(fr >> 29)) : (sign | 0x7F800000u);
    }
    uint64_t m = ex == 0u ? fr : (fr | ((uint64_t)1u << 52));
    int32_t e = ex == 0u ? -1074 : (int32_t)ex - 1075;
    lloc_wire_fx_priv_rn_f32(&m, &e);
    /* a zero keeps its sign (C's conversion); beyond FLT_MAX +-Inf */
    return m == 0u ? sign : lloc_wire_fx_priv_pack_f32(sign != 0u, m, e);
}

/* ---- comparisons with the validation's bounds ------------------------------------------------ */

/* ---- the checks of lloc_config_validate, as a table --------------------------------------------- */

/* The decimal bounds of the validators as binary32 bits, and the sign of float(c) - c (checked by
 * tests/unit/test_cfg_fx.c against the compiler) */
static const uint32_t k_bnd[] = {
    0x00000000u, 0x3C23D70Au, 0x3D4CCCCDu, 0x3DCCCCCDu, 0x3E4CCCCDu, 0x3F000000u, 0x3F4CCCCDu,
    0x3F7FFF58u, 0x3F800000u, 0x3FA00000u, 0x40000000u, 0x401DE9E2u, 0x40490FDBu, 0x404CCCCDu,
    0x40800000u, 0x40A00000u, 0x41200000u, 0x41A00000u, 0x42C80000u, 0x43FA0000u, 0x447A0000u,
    0x49742400u, 0xC0A00000u, 0xC0490FDBu, 0xC3FA0000u, 0x428311ECu,
};
static const int8_t k_bnd_dir[] = {0, -1, 1, 1, 1, 0, 1, -1, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1, 0, 1};
_Static_assert(sizeof k_bnd / sizeof k_bnd[0] == sizeof k_bnd_dir, "one direction a bound");

/* sign of x - bound k: against its binary32 value (the float build), or against the decimal value
 * exactly (the double build; no binary32 value lies between the two, so only x equal to the
 * binary32 bound compares otherwise); LLOC_WIRE_FX_PRIV_UNORDERED if x is NaN */
static int prv_cmp_b(uint32_t x, size_t k, uint8_t mode)
{
    return lloc_wire_fx_priv_cmp(x, k_bnd[k], (int)k_bnd_dir[k], mode);
}

static bool prv_ge(uint32_t x, size_t k, uint8_t mode)
{
    const int c = prv_cmp_b(x, k, mode);
    return c == 0 || c == 1;
}

#define B_0 0u
#define B_0_01 1u
#define B_0_05 2u
#define B_0_1 3u
#define B_0_2 4u
#define B_0_5 5u
#define B_0_8 6u
#define B_0_99999 7u
#define B_1 8u
#define B_1_25 9u
#define B_2 10u
#define B_2_4674 11u
#define B_PI8 12u  /* 3.14159265 */
#define B_3_2 13u
#define B_4 14u
#define B_5 15u
#define B_10 16u
#define B_20 17u
#define B_100 18u
#define B_500 19u
#define B_1000 20u
#define B_1E6 21u
#define B_M5 22u
#define B_MPI8 23u
#define B_M500 24u
#define B_65_535 25u /* lloc_lines_cfg_validate's bound of max_range_m's Q14 clamp */

/* the integer bounds and sets (a set: the values k_int[lo..hi]) */
static const uint32_t k_int[] = {0u,
                                 1u,
                                 0xFFu, /* (uint8_t)(int8_t)-1: the sign fields read as bytes */
                                 2u,
                                 3u,
                                 4u,
                                 16u,
                                 32u,
                                 100u,
                                 1000u,
                                 60000u,
                                 1u << 24,
                                 LLOC_APP_MIN_CYCLE_US,
                                 LLOC_APP_MAX_CYCLE_US,
                                 LLOC_LOC_MAX_AGE_US,
                                 LLOC_LINES_MAX_N1,
                                 LLOC_LINES_ALGO_MAX,
                                 LLOC_APP_LRF_BAUD_9600,
                                 LLOC_APP_LRF_BAUD_19200,
                                 LLOC_APP_LRF_BAUD_38400,
                                 LLOC_APP_LRF_BAUD_500K,
                                 LLOC_APP_MAX_LRF_LATENCY_US,
                                 600000u};
#define I_0 0u
#define I_1 1u
#define I_M1 2u
#define I_2 3u
#define I_3 4u
#define I_4 5u
#define I_16 6u
#define I_32 7u
#define I_100 8u
#define I_1000 9u
#define I_60000 10u
#define I_2P24 11u
#define I_CYC_MIN 12u
#define I_CYC_MAX 13u
#define I_AGE_MAX 14u
#define I_N1_MAX 15u
#define I_ALGO_MAX 16u
#define I_BAUD_FIRST 17u
#define I_BAUD_LAST 20u
#define I_LAT_MAX 21u
#define I_600000 22u

/* the enumerations and limits the check table writes as ranges (one assertion each: clang-tidy
 * takes two equal expansions in one expression for a slip) */
_Static_assert(LLOC_PREDICT_EULER == 0u, "ekf.predict_mode from 0");
_Static_assert(LLOC_PREDICT_MIDPOINT == 1u, "ekf.predict_mode to 1");
_Static_assert(LLOC_ODO_PAPER == 0u, "ekf.odo_model from 0");
_Static_assert(LLOC_ODO_DISTANCE == 1u, "ekf.odo_model to 1");
_Static_assert(LLOC_MAP_ERR_NOISE == 0u, "ekf.map_model from 0");
_Static_assert(LLOC_MAP_ERR_CONSIDER == 1u, "ekf.map_model to 1");
_Static_assert(LLOC_LINES_FIT_SLOPE == 1u, "lines.fit to 1");
_Static_assert(LLOC_LOC_MODE_LRF_CAMERA == 2u, "loc.mode to 2");
_Static_assert(LLOC_LOC_MAP_GIVEN == 1u, "loc.map_source to 1");
_Static_assert(LLOC_LOC_MIN_AGE_US == 1000u, "the ages from 1000 us");
_Static_assert(LLOC_APP_MAX_CAN_POSE_PERIOD == 100u, "app.can_pose_period to 100");

/* flags of a check */
#define F_OPEN 0x01u /* a real: lo < x (else lo <= x) */
#define F_PREV 0x02u /* a real: the previous entry's field is lo; an integer: the previous one is hi */
#define F_INT 0x04u  /* an unsigned integer of 1, 2 or 4 bytes, else lloc_real_t */
#define F_SET 0x08u  /* an integer in the set k_int[lo..hi] (else in [k_int[lo], k_int[hi]]) */

/* the sections, in lloc_config_validate's order */
#define S_TOP 0u
#define S_ODOM 1u
#define S_EKF 2u
#define S_LINES 3u
#define S_MATCH 4u
#define S_LOC 5u
#define S_INTEG 6u
#define S_APP 7u

/* a check: the validator's name of the field and one word, packed (8 bytes an entry, not 12):
 * bits 0-9 offsetof(lloc_config_t, field), 10-12 the section, 13-16 the flags, 17-18 log2 of an
 * integer's size, 19-23 lo, 24-28 hi (indices into k_bnd or k_int) */
typedef struct {
    const char *name;
    uint32_t w;
} prv_chk_t;

#define W_OFF(w) ((w) & 0x3FFu)
#define W_SEC(w) (((w) >> 10) & 0x7u)
#define W_FL(w) (((w) >> 13) & 0xFu)
#define W_SZLOG(w) (((w) >> 17) & 0x3u)
#define W_LO(w) (((w) >> 19) & 0x1Fu)
#define W_HI(w) (((w) >> 24) & 0x1Fu)

_Static_assert(sizeof(lloc_config_t) <= 0x400u && sizeof k_bnd / sizeof k_bnd[0] <= 32u &&
                   sizeof k_int / sizeof k_int[0] <= 32u,
               "a check's offset and bound indices fit their bits");

#define PRV_SZLOG(f) (sizeof(((const lloc_config_t *)NULL)->f) == 4u ? 2u : (sizeof(((const lloc_config_t *)NULL)->f) == 2u ? 1u : 0u))
#define PRV_W(f, sec, fl, szlog, lo, hi)                                                                     \
    ((uint32_t)offsetof(lloc_config_t, f) | ((uint32_t)(sec) << 10) | ((uint32_t)(fl) << 13) |             \
     ((uint32_t)(szlog) << 17) | ((uint32_t)(lo) << 19) | ((uint32_t)(hi) << 24))
#define CHK_R(sec, f, lo, hi) {#f, PRV_W(f, sec, 0u, 0u, lo, hi)}
#define CHK_RO(sec, f, lo, hi) {#f, PRV_W(f, sec, F_OPEN, 0u, lo, hi)}
#define CHK_RF(sec, f, fl, lo, hi) {#f, PRV_W(f, sec, fl, 0u, lo, hi)}
#define CHK_IN(sec, f, fl, lo, hi, name) {(name), PRV_W(f, sec, F_INT | (fl), PRV_SZLOG(f), lo, hi)}
#define CHK_I(sec, f, lo, hi) CHK_IN(sec, f, 0u, lo, hi, #f)

/* every check of lloc_config_validate but the two across sections (loc.start_unknown with
 * loc.map_source; none with LLOC_CFG_RELOC), in its order: the first that fails names the field */
static const prv_chk_t k_chk[] = {
    CHK_R(S_TOP, ts_s, B_0_01, B_1),
    /* lloc_odom_cfg_validate */
    CHK_RO(S_ODOM, odom.wheel_diameter_m, B_0_01, B_2),
    CHK_RO(S_ODOM, odom.track_m, B_0_05, B_5),
    CHK_I(S_ODOM, odom.ticks_per_rev, I_1, I_2P24),
    CHK_IN(S_ODOM, odom.counter_bits, F_SET, I_16, I_32, "odom.counter_bits"),
    CHK_IN(S_ODOM, odom.left_sign, F_SET, I_1, I_M1, "odom.left_sign"),
    CHK_IN(S_ODOM, odom.right_sign, F_SET, I_1, I_M1, "odom.right_sign"),
    CHK_RO(S_ODOM, odom.max_wheel_speed_m_s, B_0, B_20),
    CHK_R(S_ODOM, odom.wheel_ratio, B_0_8, B_1_25),
    /* lloc_ekf_cfg_validate */
    CHK_I(S_EKF, ekf.predict_mode, I_0, I_1),
    CHK_R(S_EKF, ekf.input_noise_delta, B_0, B_1),
    CHK_R(S_EKF, ekf.q_floor_xy_m2_s, B_0, B_1),
    CHK_R(S_EKF, ekf.q_floor_theta_rad2_s, B_0, B_1),
    CHK_RO(S_EKF, ekf.heading_var_rad2, B_0, B_10),
    CHK_R(S_EKF, ekf.gate_prob, B_0_5, B_0_99999),
    CHK_RO(S_EKF, ekf.init_sigma_xy_m, B_0, B_100),
    CHK_RO(S_EKF, ekf.init_sigma_theta_rad, B_0, B_4),
    CHK_I(S_EKF, ekf.odo_model, I_0, I_1),
    CHK_R(S_EKF, ekf.wheel_var_m2_per_m, B_0, B_0_1),
    CHK_R(S_EKF, ekf.turn_var_rad2_per_rad, B_0, B_0_1),
    CHK_R(S_EKF, ekf.wheel_scale_sigma, B_0, B_0_2),
    CHK_R(S_EKF, ekf.track_sigma, B_0, B_0_2),
    CHK_I(S_EKF, ekf.map_model, I_0, I_1),
    CHK_R(S_EKF, ekf.lrf_bias_sigma_m, B_0, B_1),
    /* lloc_lines_cfg_validate */
    CHK_I(S_LINES, lines.algorithm, I_0, I_ALGO_MAX),
    CHK_I(S_LINES, lines.fit, I_0, I_1),
    CHK_I(S_LINES, lines.dynamic_threshold, I_0, I_1),
    CHK_I(S_LINES, lines.refine_ends, I_0, I_1),
    CHK_I(S_LINES, lines.n1, I_3, I_N1_MAX),
    CHK_I(S_LINES, lines.min_points, I_2, I_1000),
    CHK_I(S_LINES, lines.max_skip, I_0, I_100),
    CHK_RO(S_LINES, lines.n2_frac, B_0, B_1),
    CHK_R(S_LINES, lines.min_range_m, B_0, B_10),
    CHK_RF(S_LINES, lines.max_range_m, F_OPEN | F_PREV, 0u, B_1000), /* (min_range_m, 1000] */
    CHK_RO(S_LINES, lines.dist_thresh_m, B_0, B_5),
    CHK_R(S_LINES, lines.dist_thresh_min_m, B_0, B_5),
    CHK_RF(S_LINES, lines.dist_thresh_max_m, F_PREV, 0u, B_5), /* [dist_thresh_min_m, 5] */
    CHK_RO(S_LINES, lines.dist_thresh_max_m, B_0, B_5),          /* and > 0 */
    CHK_R(S_LINES, lines.dyn_scale, B_1, B_10),
    CHK_RO(S_LINES, lines.max_gap_m, B_0, B_100),
    CHK_R(S_LINES, lines.sigma_r0_m, B_0, B_1),
    CHK_R(S_LINES, lines.sigma_r1, B_0, B_0_1),
    CHK_R(S_LINES, lines.sigma_phi_rad, B_0, B_0_1),
    CHK_I(S_LINES, lines.deskew, I_0, I_1),
    CHK_I(S_LINES, lines.n_sweeps, I_1, I_4),
    CHK_RO(S_LINES, lines.sweep_s, B_0, B_1),
    CHK_RO(S_LINES, lines.fov_share, B_0, B_1),
    CHK_R(S_LINES, lines.sigma_tilt_m, B_0, B_0_5),
    CHK_R(S_LINES, lines.sigma_bias_m, B_0, B_0_5),
    CHK_R(S_LINES, lines.min_length_m, B_0, B_100),
    /* lloc_match_cfg_validate */
    CHK_RO(S_MATCH, match.overlap_t_m, B_0, B_20),
    CHK_R(S_MATCH, match.overlap_sigmas, B_0, B_10),
    CHK_RO(S_MATCH, match.overlap_margin_m, B_0, B_20),
    CHK_RO(S_MATCH, match.t_rho_m2, B_0, B_100),
    CHK_RO(S_MATCH, match.t_psi_rad2, B_0, B_2_4674),
    CHK_I(S_MATCH, match.use_mahalanobis, I_0, I_1),
    CHK_R(S_MATCH, match.mahal_prob, B_0_5, B_0_99999),
    CHK_RO(S_MATCH, match.ambiguity_ratio, B_0, B_1),
    /* lloc_loc_cfg_validate */
    CHK_I(S_LOC, loc.mode, I_0, I_2),
    CHK_I(S_LOC, loc.map_source, I_0, I_1),
    CHK_I(S_LOC, loc.latency_comp, I_0, I_1),
    CHK_I(S_LOC, loc.max_scan_age_us, I_1000, I_AGE_MAX),
    CHK_I(S_LOC, loc.max_heading_age_us, I_1000, I_AGE_MAX),
    CHK_R(S_LOC, loc.lrf_x_m, B_M5, B_5),
    CHK_R(S_LOC, loc.lrf_y_m, B_M5, B_5),
    CHK_R(S_LOC, loc.lrf_yaw_rad, B_MPI8, B_PI8),
    CHK_I(S_LOC, loc.start_unknown, I_0, I_1),
    CHK_I(S_LOC, loc.reloc_auto, I_0, I_1),
    /* lloc_integ_cfg_validate */
    CHK_I(S_INTEG, integ.lost_after_ms, I_100, I_60000),
    CHK_IN(S_INTEG, integ.degraded_after_ms, F_PREV, I_0, 0u, "integ.degraded_after_ms"), /* <= lost_after_ms */
    CHK_I(S_INTEG, integ.good_after_scans, I_1, I_100),
    CHK_I(S_INTEG, integ.min_wall_segments, I_1, I_16),
    CHK_R(S_INTEG, integ.min_wall_length_m, B_0_1, B_10),
    CHK_R(S_INTEG, integ.min_explained_share, B_0, B_1),
    CHK_RF(S_INTEG, integ.good_share, F_PREV, 0u, B_1), /* [min_explained_share, 1] */
    CHK_I(S_INTEG, integ.free_space, I_0, I_1),
    CHK_R(S_INTEG, integ.through_margin_m, B_0_01, B_5),
    CHK_RO(S_INTEG, integ.agree_angle_rad, B_0, B_1),
    CHK_R(S_INTEG, integ.nis_mean_max, B_1, B_1000),
    CHK_R(S_INTEG, integ.nis_cap, B_1, B_1E6),
    CHK_I(S_INTEG, integ.heading_reject_count, I_1, I_1000),
    CHK_RO(S_INTEG, integ.max_sigma_xy_m, B_0, B_1000),
    CHK_RO(S_INTEG, integ.max_sigma_theta_rad, B_0, B_3_2),
    CHK_RO(S_INTEG, integ.lost_sigma_xy_m, B_0, B_1000),
    CHK_I(S_INTEG, integ.blind_after_ms, I_0, I_600000),
    /* lloc_app_cfg_validate */
    CHK_I(S_APP, app.cycle_us, I_CYC_MIN, I_CYC_MAX),
    CHK_R(S_APP, app.x0_m, B_M500, B_500),
    CHK_R(S_APP, app.y0_m, B_M500, B_500),
    CHK_R(S_APP, app.theta0_rad, B_MPI8, B_PI8),
    CHK_I(S_APP, app.telemetry, I_0, I_1),
    CHK_I(S_APP, app.can_pose_period, I_0, I_100),
    CHK_IN(S_APP, app.lrf_baud, F_SET, I_BAUD_FIRST, I_BAUD_LAST, "lrf.baud"),
    CHK_IN(S_APP, app.lrf_latency_us, 0u, I_0, I_LAT_MAX, "lrf.latency_us"),
};
#define PRV_N_CHK (sizeof k_chk / sizeof k_chk[0])

static uint32_t prv_uint_at(const lloc_config_t *c, uint32_t w)
{
    const uint8_t *p = (const uint8_t *)c + W_OFF(w);
    const uint32_t szlog = W_SZLOG(w);
    if (szlog == 0u) {
        return *p;
    }
    if (szlog == 1u) {
        uint16_t v;
        (void)memcpy(&v, p, sizeof v);
        return v;
    }
    uint32_t v;
    (void)memcpy(&v, p, sizeof v);
    return v;
}

static uint32_t prv_real_at(const lloc_config_t *c, uint32_t w)
{
    lloc_real_t v;
    (void)memcpy(&v, (const uint8_t *)c + W_OFF(w), sizeof v);
    return lloc_fx_f32_bits_of_real(&v);
}

static bool prv_chk_ok(const lloc_config_t *c, size_t i, uint8_t mode)
{
    const uint32_t w = k_chk[i].w;
    const uint32_t fl = W_FL(w);
    const uint32_t lo = W_LO(w);
    const uint32_t hi = W_HI(w);
    const bool prev = (fl & F_PREV) != 0u;
    if ((fl & F_INT) != 0u) {
        const uint32_t v = prv_uint_at(c, w);
        if ((fl & F_SET) != 0u) {
            bool in = false;
            for (uint32_t j = lo; j <= hi; ++j) {
                in = in || v == k_int[j];
            }
            return in;
        }
        const uint32_t top = prev ? prv_uint_at(c, k_chk[i - 1u].w) : k_int[hi];
        return v >= k_int[lo] && v <= top;
    }
    const uint32_t x = prv_real_at(c, w);
    const int cl = prev ? lloc_wire_fx_priv_cmp(x, prv_real_at(c, k_chk[i - 1u].w), 0, mode) : prv_cmp_b(x, lo, mode);
    const int ch = prv_cmp_b(x, hi, mode);
    return (cl == 1 || (cl == 0 && (fl & F_OPEN) == 0u)) && (ch == -1 || ch == 0);
}

/* the first check of section sec that c fails (its field's name), NULL if none */
static const char *prv_check(const lloc_config_t *c, uint8_t sec, uint8_t mode)
{
    for (size_t i = 0u; i < PRV_N_CHK; ++i) {
        if (W_SEC(k_chk[i].w) == sec && !prv_chk_ok(c, i, mode)) {
            return k_chk[i].name;
        }
    }
    return NULL;
}

lloc_status_t lloc_config_fx_validate(const lloc_config_t *cfg, uint8_t mode, const char **bad_field)
{
    if (cfg == NULL || (mode != LLOC_CFG_FX_EXACT && mode != LLOC_CFG_FX_AS_F32)) {
        return LLOC_ERR_ARG;
    }
    const char *bad = NULL;
    for (uint8_t sec = S_TOP; bad == NULL && sec <= S_INTEG; ++sec) {
        bad = prv_check(cfg, sec, mode);
    }
    if (bad == NULL && cfg->loc.start_unknown != 0u && cfg->loc.map_source != LLOC_LOC_MAP_GIVEN) {
        bad = "loc.start_unknown";  /* a first-scan map is placed at the start pose: it must be known */
    }
    if (bad == NULL) {
        bad = prv_check(cfg, S_APP, mode);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

/* ---- the lines configuration --------------------------------------------------------------- */

static uint32_t prv_rb(const lloc_real_t *v) { return lloc_fx_f32_bits_of_real(v); }

/* round(x mul 2^frac) of a validated x >= 0 as the mode's build (wire_fx.h) */
static int64_t prv_q(const lloc_real_t *v, uint32_t mul, int32_t frac, uint8_t mode, lloc_fx_stats_t *st)
{
    return lloc_fx_q_from_f32_as(prv_rb(v), mul, (int)frac, mode, st);
}

static lloc_q18_14_t prv_mm_q14(const lloc_real_t *v, uint8_t mode, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(prv_q(v, 1000u, 14, mode, st), st);
}

/* lloc_lines_n2 = clamp(ceil(n2_frac n1 - 1e-4), 2, n1), exact: the smallest k with
 * (1e4 k + 1) >= 1e4 n2_frac n1 */
static uint32_t prv_n2_exact(prv_f32_t f, uint32_t n1)
{
    const uint64_t t = (uint64_t)f.m * n1 * 10000u;  /* 1e4 n2_frac n1 = t 2^e, t < 2^45 */
    uint32_t k = 0u;
    if (f.e >= 0) {
        while (k < n1 && (uint64_t)10000u * k + 1u < (t << (unsigned)f.e)) {
            k++;
        }
    } else if (f.e > -64) {
        const unsigned sh = (unsigned)(-f.e);
        while (k < n1 &&
               lloc_fx_u128_cmp(lloc_fx_u128_shl(lloc_fx_i128_from_u64((uint64_t)10000u * k + 1u), sh),
                                lloc_fx_i128_from_u64(t)) < 0) {
            k++;
        }
    } else {
        /* 1e4 n2_frac n1 < 2^45 2^-64 < 1: k = 0 */
    }
    return k;
}

/* the float build's: f = float(float(n2_frac n1) - 1e-4f), n2 = ceil(f) (f > 0; else 0) */
static uint32_t prv_n2_f32(prv_f32_t f, uint32_t n1)
{
    uint64_t pm = (uint64_t)f.m * n1;
    int32_t pe = f.e;
    lloc_wire_fx_priv_rn_f32(&pm, &pe);
    const uint64_t cm = 0xD1B717u;  /* 1e-4f = 0xD1B717 2^-37 */
    const int32_t ce = -37;
    if (pm == 0u || pe < ce - 30) {
        return 0u;  /* n2_frac n1 < 1e-4: f < 0 */
    }
    /* p - c exactly, at the smaller exponent (the shifts stay below 2^55) */
    uint64_t a;
    uint64_t b;
    int32_t e;
    if (pe >= ce) {
        a = pm << (unsigned)(pe - ce);
        b = cm;
        e = ce;
    } else {
        a = pm;
        b = cm << (unsigned)(ce - pe);
        e = pe;
    }
    if (a <= b) {
        return 0u;  /* f <= 0: (uint16_t)f is 0 and 0 < f is false */
    }
    uint64_t dm = a - b;
    lloc_wire_fx_priv_rn_f32(&dm, &e);
    if (e >= 0) {
        return (uint32_t)(dm << (unsigned)e);
    }
    if (e <= -40) {
        return 1u;  /* 0 < f < 1 */
    }
    const uint64_t one = (uint64_t)1u << (unsigned)(-e);
    return (uint32_t)((dm + one - 1u) >> (unsigned)(-e));
}

/* a real field to a 32-bit fixed one: sat32(round(x mul 2^frac)) as the mode's build (prv_q) */
typedef struct {
    uint8_t src;   /* offset of the lloc_real_t field */
    uint8_t dst;   /* offset of the int32_t/uint32_t field */
    uint8_t frac;
    uint8_t milli; /* 1: mul 1000 (m -> mm), 0: mul 1 */
} prv_conv_t;

#define PRV_CONV(tin, fin, tout, fout, frac, milli) \
    {(uint8_t)offsetof(tin, fin), (uint8_t)offsetof(tout, fout), (uint8_t)(frac), (uint8_t)(milli)}
#define PRV_LC(fin, fout, frac, milli) PRV_CONV(lloc_lines_cfg_t, fin, lloc_lines_fx_cfg_t, fout, frac, milli)
#define PRV_GC(fin, fout, frac, milli) PRV_CONV(lloc_integ_cfg_t, fin, lloc_integ_fx_cfg_t, fout, frac, milli)

_Static_assert(sizeof(lloc_lines_cfg_t) <= 256u && sizeof(lloc_lines_fx_cfg_t) <= 256u &&
                   sizeof(lloc_integ_cfg_t) <= 256u && sizeof(lloc_integ_fx_cfg_t) <= 256u,
               "the offsets of prv_conv_t fit a byte");

static void prv_convert(const void *in, void *out, const prv_conv_t *t, size_t n, uint8_t mode, lloc_fx_stats_t *st)
{
    for (size_t i = 0u; i < n; ++i) {
        lloc_real_t v;
        (void)memcpy(&v, (const uint8_t *)in + t[i].src, sizeof v);
        const int32_t q = lloc_fx_sat32(prv_q(&v, t[i].milli != 0u ? 1000u : 1u, (int32_t)t[i].frac, mode, st), st);
        (void)memcpy((uint8_t *)out + t[i].dst, &q, sizeof q);
    }
}

/* the lines section's plain fields (dyn_scale_q16 <= 10 2^16: the saturation never acts) */
static const prv_conv_t k_lines_conv[] = {
    PRV_LC(min_range_m, min_range_mm_q14, 14, 1),      PRV_LC(dist_thresh_m, dist_thresh_mm_q14, 14, 1),
    PRV_LC(dist_thresh_max_m, dist_thresh_max_mm_q14, 14, 1),
    PRV_LC(dist_thresh_min_m, dist_thresh_min_mm_q14, 14, 1), PRV_LC(dyn_scale, dyn_scale_q16, 16, 0),
    PRV_LC(max_gap_m, max_gap_mm_q14, 14, 1),          PRV_LC(sigma_r0_m, sigma_r0_mm_q14, 14, 1),
    PRV_LC(sigma_r1, sigma_r1_q30, 30, 0),             PRV_LC(sigma_phi_rad, sigma_phi_rad_q30, 30, 0),
    PRV_LC(sigma_tilt_m, sigma_tilt_mm_q14, 14, 1),    PRV_LC(sigma_bias_m, sigma_bias_mm_q14, 14, 1),
    PRV_LC(min_length_m, min_length_mm_q14, 14, 1),
};

static void prv_lines_convert(const lloc_lines_cfg_t *in, uint8_t mode, lloc_lines_fx_cfg_t *c,
                              lloc_fx_stats_t *st)
{
    c->algorithm = in->algorithm;
    c->fit = in->fit;
    c->dynamic_threshold = in->dynamic_threshold;
    c->refine_ends = in->refine_ends;
    c->n1 = in->n1;
    const prv_f32_t n2f = prv_decode(prv_rb(&in->n2_frac));
    uint32_t n2 = mode == LLOC_CFG_FX_EXACT ? prv_n2_exact(n2f, in->n1) : prv_n2_f32(n2f, in->n1);
    n2 = n2 < 2u ? 2u : n2;
    c->n2 = n2 > in->n1 ? in->n1 : n2;
    c->min_points = in->min_points;
    c->max_skip = in->max_skip;
    prv_convert(in, c, k_lines_conv, sizeof k_lines_conv / sizeof k_lines_conv[0], mode, st);
    c->max_range_mm_q14 = prv_ge(prv_rb(&in->max_range_m), B_65_535, mode) ? 65535 * LLOC_Q14_ONE
                                                                           : prv_mm_q14(&in->max_range_m, mode, st);
    if (c->max_range_mm_q14 <= c->min_range_mm_q14) {
        c->max_range_mm_q14 = c->min_range_mm_q14 + 1;
    }
}

/* ---- the odometry configuration ------------------------------------------------------------ */

/* a validated positive binary32 value times mul, as a mantissa number */
static void prv_xf_of(lloc_fx_xf_t *r, const lloc_real_t *v, int64_t mul)
{
    const prv_f32_t f = prv_decode(prv_rb(v));
    lloc_fx_xf_from_i64(r, (int64_t)f.m * mul, -f.e);
}

#define PRV_PI_Q60 ((int64_t)3622009729038561421)  /* round(pi 2^60) */

static LLOC_FX_NOINLINE void prv_odom_convert(const lloc_odom_cfg_t *in, lloc_odom_fx_cfg_t *c, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t pi;
    lloc_fx_xf_t d_mm;
    lloc_fx_xf_t q;
    lloc_fx_xf_t t;
    lloc_fx_xf_t base;
    lloc_fx_xf_t k;
    lloc_fx_xf_from_i64(&pi, PRV_PI_Q60, 60);
    prv_xf_of(&d_mm, &in->wheel_diameter_m, 1000);
    prv_xf_of(&q, &in->wheel_ratio, 1);
    lloc_fx_xf_from_i64(&t, (int64_t)in->ticks_per_rev, 0);
    /* base = pi D / ticks, mm per tick of the mean wheel */
    lloc_fx_xf_mul(&base, &pi, &d_mm, st);
    lloc_fx_xf_div(&base, &base, &t, st);
    /* kl = 2 / (1 + q), kr = 2 q / (1 + q) */
    lloc_fx_xf_from_i64(&t, 1, 0);
    lloc_fx_xf_add(&t, &t, &q, st);
    lloc_fx_xf_from_i64(&k, 2, 0);
    lloc_fx_xf_div(&k, &k, &t, st);
    lloc_fx_xf_mul(&t, &base, &k, st);
    c->mm_per_tick_left_q44 = lloc_fx_xf_to_q(&t, 44, st);
    lloc_fx_xf_mul(&k, &k, &q, st);
    lloc_fx_xf_mul(&t, &base, &k, st);
    c->mm_per_tick_right_q44 = lloc_fx_xf_to_q(&t, 44, st);
    c->slack_q44 = c->mm_per_tick_left_q44 > c->mm_per_tick_right_q44 ? c->mm_per_tick_left_q44
                                                                      : c->mm_per_tick_right_q44;
    /* 2^32 / (2 pi L_mm) in Q32 = 2^63 / (pi L_mm) */
    prv_xf_of(&d_mm, &in->track_m, 1000);
    lloc_fx_xf_mul(&t, &pi, &d_mm, st);
    lloc_fx_xf_from_i64(&k, 1, 0);
    lloc_fx_xf_div(&k, &k, &t, st);
    c->bam_per_mm_q32 = lloc_fx_xf_to_q(&k, 63, st);
    /* max speed, mm/s in Q32.32, exact */
    const prv_f32_t v = prv_decode(prv_rb(&in->max_wheel_speed_m_s));
    c->max_speed_mm_s_q32 = (uint64_t)prv_round_half_up(false, (uint64_t)v.m * 1000u, v.e + 32, st);
    c->counter_bits = in->counter_bits;
    c->left_sign = in->left_sign;
    c->right_sign = in->right_sign;
}

/* ---- the integrity configuration ----------------------------------------------------------- */

/* floor((1000 x)^2 2^24) of a validated x > 0, saturated at UINT64_MAX */
static uint64_t prv_var_q24(const lloc_real_t *x)
{
    const prv_f32_t f = prv_decode(prv_rb(x));
    const uint64_t a = (uint64_t)f.m * 1000u;  /* < 2^34 */
    const int32_t s = 2 * f.e + 24;
    uint64_t v;
    if (s >= 60) {
        return UINT64_MAX;
    }
    (void)lloc_wire_fx_priv_to_u64(lloc_fx_u128_mul_u64(a, a), s, LLOC_WIRE_FX_PRIV_FLOOR, &v);  /* UINT64_MAX beyond */
    return v;
}

/* the integrity section's plain fields (every one exact: there is no float conversion to match) */
static const prv_conv_t k_integ_conv[] = {
    PRV_GC(min_wall_length_m, min_wall_length_mm_q14, 14, 1), PRV_GC(min_explained_share, min_explained_share_q30, 30, 0),
    PRV_GC(good_share, good_share_q30, 30, 0),                PRV_GC(through_margin_m, through_margin_mm_q14, 14, 1),
};

static void prv_integ_convert(const lloc_integ_cfg_t *in, lloc_integ_fx_cfg_t *c, lloc_fx_stats_t *st)
{
    c->lost_after_ms = in->lost_after_ms;
    c->degraded_after_ms = in->degraded_after_ms;
    c->good_after_scans = in->good_after_scans;
    c->min_wall_segments = in->min_wall_segments;
    prv_convert(in, c, k_integ_conv, sizeof k_integ_conv / sizeof k_integ_conv[0], LLOC_CFG_FX_EXACT, st);
    c->free_space = in->free_space;
    /* rad -> BAM32: x 2^31 / pi */
    lloc_fx_xf_t a;
    lloc_fx_xf_t pi;
    lloc_fx_xf_t k;
    prv_xf_of(&a, &in->agree_angle_rad, 1);
    lloc_fx_xf_from_i64(&pi, PRV_PI_Q60, 60);
    lloc_fx_xf_from_i64(&k, 1, -31);
    lloc_fx_xf_div(&k, &k, &pi, st);
    lloc_fx_xf_mul(&a, &a, &k, st);
    c->agree_angle_bam32 = lloc_fx_sat32(lloc_fx_xf_to_q(&a, 0, st), st);
    /* a positive value below one unit of its format is the smallest positive one, not 0 (which
     * the validation refuses where the real one is accepted) */
    c->agree_angle_bam32 = c->agree_angle_bam32 < 1 ? 1 : c->agree_angle_bam32;
    c->nis_mean_max_q24 = prv_q(&in->nis_mean_max, 1u, 24, LLOC_CFG_FX_EXACT, st);
    c->nis_cap_q24 = prv_q(&in->nis_cap, 1u, 24, LLOC_CFG_FX_EXACT, st);
    c->heading_reject_count = in->heading_reject_count;
    c->blind_after_ms = in->blind_after_ms;
    c->max_var_xy_mm2_q24 = prv_var_q24(&in->max_sigma_xy_m);
    const uint64_t vt = prv_var_q24(&in->max_sigma_theta_rad);
    c->max_var_theta_mrad2_q24 = vt > (uint64_t)LLOC_FX_I64_MAX ? LLOC_FX_I64_MAX : (int64_t)vt;
    c->lost_sigma_xy_mm_q14 = prv_q(&in->lost_sigma_xy_m, 1000u, 14, LLOC_CFG_FX_EXACT, st);
    c->max_var_xy_mm2_q24 = c->max_var_xy_mm2_q24 < 1u ? 1u : c->max_var_xy_mm2_q24;
    c->max_var_theta_mrad2_q24 = c->max_var_theta_mrad2_q24 < 1 ? 1 : c->max_var_theta_mrad2_q24;
    c->lost_sigma_xy_mm_q14 = c->lost_sigma_xy_mm_q14 < 1 ? 1 : c->lost_sigma_xy_mm_q14;
}

/* 4294967296.0 / 6.283185307179586476925 as the double build holds it: 0x41C45F306DC9C883 */
#define PRV_BAM_PER_RAD_M ((uint64_t)0x145F306DC9C883u)
#define PRV_BAM_PER_RAD_E (-23)

/* lloc_match_fx_cfg_from_real (map_fx_real.c): lengths in lloc_real_t, the rest in double; false
 * (not reached: mahal_prob validated) if the quantile is refused */
static bool prv_match_convert(const lloc_match_cfg_t *in, uint8_t mode, lloc_match_fx_cfg_t *c, lloc_fx_stats_t *st)
{
    c->overlap_t_mm_q14 = prv_mm_q14(&in->overlap_t_m, mode, st);
    c->t_rho_mm2_q28 = (uint64_t)lloc_wire_fx_priv_llround(prv_rb(&in->t_rho_m2), 1000000u, 28);
    c->t_psi_bam2 = (uint64_t)lloc_wire_fx_priv_llround_mul2(prv_rb(&in->t_psi_rad2), PRV_BAM_PER_RAD_M, PRV_BAM_PER_RAD_E);
    c->use_mahalanobis = in->use_mahalanobis;
    if (lloc_fx_chi2_quantile_q24(2u, prv_rb(&in->mahal_prob), mode, &c->chi2_q24) != LLOC_OK) {
        return false;
    }
    c->ambiguity_ratio_q30 = (lloc_q2_30_t)lloc_wire_fx_priv_llround(prv_rb(&in->ambiguity_ratio), 1u, 30);
    c->overlap_sigmas_q16 = (uint32_t)lloc_wire_fx_priv_llround(prv_rb(&in->overlap_sigmas), 1u, 16);
    c->overlap_margin_mm_q14 = prv_mm_q14(&in->overlap_margin_m, mode, st);
    return true;
}

/* The sections with a fixed module's own validation (lines, odometry, integrity, matcher): the
 * table's checks (*bad_field the field's name), the conversion into sec's member of *w, the fixed
 * module's own validation (its names). One body for the four (they differed only in their types);
 * the member's contents are unspecified unless it returns LLOC_OK (lloc_loc_fx_cfg_from_f32_into's
 * contract: no copy of a section on the stack). */
static LLOC_FX_NOINLINE lloc_status_t prv_section(const lloc_config_t *cfg, uint8_t sec, uint8_t mode, lloc_loc_fx_cfg_t *w,
                                              const char **bad_field)
{
    const char *bad = prv_check(cfg, sec, mode);
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    if (bad != NULL) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;  /* every validated value fits its fixed field */
    lloc_fx_stats_reset(&st);
    bool conv = true;
    if (sec == S_LINES) {
        prv_lines_convert(&cfg->lines, mode, &w->lines, &st);
    } else if (sec == S_ODOM) {
        prv_odom_convert(&cfg->odom, &w->odom, &st);
    } else if (sec == S_INTEG) {
        prv_integ_convert(&cfg->integ, &w->integ, &st);
    } else {
        conv = prv_match_convert(&cfg->match, mode, &w->match, &st);
    }
    if (!conv || lloc_fx_stats_status(&st) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    lloc_status_t v;
    if (sec == S_LINES) {
        v = lloc_lines_fx_cfg_validate(&w->lines, bad_field);
    } else if (sec == S_ODOM) {
        v = lloc_odom_fx_cfg_validate(&w->odom, bad_field);
    } else if (sec == S_INTEG) {
        v = lloc_integ_fx_cfg_validate(&w->integ, bad_field);
    } else {
        v = lloc_match_fx_cfg_validate(&w->match, bad_field);
    }
    return v != LLOC_OK ? LLOC_ERR_RANGE : LLOC_OK;
}

/* ---- one section from its binary32 form (host and tests: the firmware converts lloc_config_t) --- */

/* the real with these bits: exact in both builds (a double holds every binary32 value) */
static lloc_real_t prv_real_of_bits(uint32_t bits)
{
    float f;
    (void)memcpy(&f, &bits, sizeof f);
    return (lloc_real_t)f;
}

static bool prv_mode_ok(uint8_t mode) { return mode == LLOC_CFG_FX_EXACT || mode == LLOC_CFG_FX_AS_F32; }

lloc_status_t lloc_lines_fx_cfg_from_f32(const lloc_lines_cfg_f32_t *in, uint8_t mode, lloc_lines_fx_cfg_t *out,
                                         const char **bad_field)
{
    if (in == NULL || out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    lloc_config_t c;
    (void)memset(&c, 0, sizeof c);
    lloc_lines_cfg_t *l = &c.lines;
    l->algorithm = in->algorithm;
    l->fit = in->fit;
    l->dynamic_threshold = in->dynamic_threshold;
    l->refine_ends = in->refine_ends;
    l->deskew = in->deskew;
    l->n_sweeps = in->n_sweeps;
    l->n1 = in->n1;
    l->min_points = in->min_points;
    l->max_skip = in->max_skip;
    l->n2_frac = prv_real_of_bits(in->n2_frac);
    l->min_range_m = prv_real_of_bits(in->min_range_m);
    l->max_range_m = prv_real_of_bits(in->max_range_m);
    l->dist_thresh_m = prv_real_of_bits(in->dist_thresh_m);
    l->dist_thresh_max_m = prv_real_of_bits(in->dist_thresh_max_m);
    l->dyn_scale = prv_real_of_bits(in->dyn_scale);
    l->dist_thresh_min_m = prv_real_of_bits(in->dist_thresh_min_m);
    l->max_gap_m = prv_real_of_bits(in->max_gap_m);
    l->sigma_r0_m = prv_real_of_bits(in->sigma_r0_m);
    l->sigma_r1 = prv_real_of_bits(in->sigma_r1);
    l->sigma_phi_rad = prv_real_of_bits(in->sigma_phi_rad);
    l->sigma_tilt_m = prv_real_of_bits(in->sigma_tilt_m);
    l->sigma_bias_m = prv_real_of_bits(in->sigma_bias_m);
    l->min_length_m = prv_real_of_bits(in->min_length_m);
    l->sweep_s = prv_real_of_bits(in->sweep_s);
    l->fov_share = prv_real_of_bits(in->fov_share);
    lloc_loc_fx_cfg_t w;  /* *out written on LLOC_OK only */
    const lloc_status_t st = prv_section(&c, S_LINES, mode, &w, bad_field);
    if (st == LLOC_OK) {
        *out = w.lines;
    }
    return st;
}

lloc_status_t lloc_odom_fx_cfg_from_f32(const lloc_odom_cfg_f32_t *in, uint8_t mode, lloc_odom_fx_cfg_t *out,
                                        const char **bad_field)
{
    if (in == NULL || out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    lloc_config_t c;
    (void)memset(&c, 0, sizeof c);
    lloc_odom_cfg_t *o = &c.odom;
    o->wheel_diameter_m = prv_real_of_bits(in->wheel_diameter_m);
    o->track_m = prv_real_of_bits(in->track_m);
    o->ticks_per_rev = in->ticks_per_rev;
    o->counter_bits = in->counter_bits;
    o->left_sign = in->left_sign;
    o->right_sign = in->right_sign;
    o->max_wheel_speed_m_s = prv_real_of_bits(in->max_wheel_speed_m_s);
    o->wheel_ratio = prv_real_of_bits(in->wheel_ratio);
    lloc_loc_fx_cfg_t w;  /* *out written on LLOC_OK only */
    const lloc_status_t st = prv_section(&c, S_ODOM, mode, &w, bad_field);
    if (st == LLOC_OK) {
        *out = w.odom;
    }
    return st;
}

void lloc_odom_fx_cfg_default(lloc_odom_fx_cfg_t *cfg)
{
    /* lloc_odom_cfg_default: 0.10f m, 0.60f m, 2048 ticks, 32 bits, +1, +1, 2.0f m/s, 1.0f */
    static const lloc_odom_cfg_f32_t k_def = {0x3DCCCCCDu, 0x3F19999Au, 2048u, 32u, 1, 1, 0x40000000u, 0x3F800000u};
    const lloc_status_t s = lloc_odom_fx_cfg_from_f32(&k_def, LLOC_CFG_FX_EXACT, cfg, NULL);
    (void)s;  /* LLOC_OK: the defaults validate (tests/unit/test_odom_fx.c) */
}

lloc_status_t lloc_integ_fx_cfg_from_f32(const lloc_integ_cfg_f32_t *in, uint8_t mode, lloc_integ_fx_cfg_t *out,
                                         const char **bad_field)
{
    if (in == NULL || out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    lloc_config_t c;
    (void)memset(&c, 0, sizeof c);
    lloc_integ_cfg_t *g = &c.integ;
    g->lost_after_ms = in->lost_after_ms;
    g->degraded_after_ms = in->degraded_after_ms;
    g->good_after_scans = in->good_after_scans;
    g->min_wall_segments = in->min_wall_segments;
    g->min_wall_length_m = prv_real_of_bits(in->min_wall_length_m);
    g->min_explained_share = prv_real_of_bits(in->min_explained_share);
    g->good_share = prv_real_of_bits(in->good_share);
    g->free_space = in->free_space;
    g->through_margin_m = prv_real_of_bits(in->through_margin_m);
    g->agree_angle_rad = prv_real_of_bits(in->agree_angle_rad);
    g->nis_mean_max = prv_real_of_bits(in->nis_mean_max);
    g->nis_cap = prv_real_of_bits(in->nis_cap);
    g->heading_reject_count = in->heading_reject_count;
    g->blind_after_ms = in->blind_after_ms;
    g->max_sigma_xy_m = prv_real_of_bits(in->max_sigma_xy_m);
    g->max_sigma_theta_rad = prv_real_of_bits(in->max_sigma_theta_rad);
    g->lost_sigma_xy_m = prv_real_of_bits(in->lost_sigma_xy_m);
    lloc_loc_fx_cfg_t w;  /* *out written on LLOC_OK only */
    const lloc_status_t st = prv_section(&c, S_INTEG, mode, &w, bad_field);
    if (st == LLOC_OK) {
        *out = w.integ;
    }
    return st;
}

void lloc_integ_fx_cfg_default(lloc_integ_fx_cfg_t *cfg)
{
    /* lloc_integ_cfg_default: 1000 ms, 300 ms, 3, 1, 0.5f, 0.3f, 0.6f, 1, 0.2f, 0.17f, 8, 50, 5,
     * 0.5f, 0.35f, 10, 1000 ms */
    static const lloc_integ_cfg_f32_t k_def = {1000u,       300u,        3u, 1u,          0x3F000000u, 0x3E99999Au,
                                               0x3F19999Au, 1u,          0x3E4CCCCDu, 0x3E2E147Bu, 0x41000000u,
                                               0x42480000u, 5u,          0x3F000000u, 0x3EB33333u, 0x41200000u,
                                               1000u};
    const lloc_status_t s = lloc_integ_fx_cfg_from_f32(&k_def, LLOC_CFG_FX_EXACT, cfg, NULL);
    (void)s;  /* LLOC_OK: the defaults validate (tests/unit/test_integrity_fx.c) */
}

/* ---- the whole localizer configuration ------------------------------------------------------ */

/* lloc_ekf_fx_cfg_from_real (ekf_fx_real.c: double arithmetic in both builds) */
static LLOC_FX_NOINLINE lloc_status_t prv_ekf(const lloc_config_t *cfg, uint8_t mode, lloc_ekf_fx_cfg_t *out)
{
    const lloc_ekf_cfg_t *in = &cfg->ekf;
    if (prv_check(cfg, S_EKF, mode) != NULL) {
        return LLOC_ERR_RANGE;
    }
    out->predict_mode = in->predict_mode;
    out->odo_model = in->odo_model;
    out->map_model = in->map_model;
    out->input_noise_delta_q30 = (lloc_q2_30_t)lloc_wire_fx_priv_llround(prv_rb(&in->input_noise_delta), 1u, 30);
    out->q_floor_xy_mm2_per_s = lloc_wire_fx_priv_llround(prv_rb(&in->q_floor_xy_m2_s), 1000000u, 40);
    out->q_floor_theta_mrad2_per_s = lloc_wire_fx_priv_llround(prv_rb(&in->q_floor_theta_rad2_s), 1000000u, 40);
    out->heading_var_mrad2 = lloc_wire_fx_priv_llround(prv_rb(&in->heading_var_rad2), 1000000u, 24);
    if (lloc_fx_chi2_quantile_q24(1u, prv_rb(&in->gate_prob), mode, &out->gate_chi2_1) != LLOC_OK ||
        lloc_fx_chi2_quantile_q24(2u, prv_rb(&in->gate_prob), mode, &out->gate_chi2_2) != LLOC_OK) {
        return LLOC_ERR_RANGE;  /* not reached: gate_prob validated */
    }
    out->init_var_xy_mm2 = lloc_wire_fx_priv_llround_sq(prv_rb(&in->init_sigma_xy_m), 1000u, 24);
    out->init_var_theta_mrad2 = lloc_wire_fx_priv_llround_sq(prv_rb(&in->init_sigma_theta_rad), 1000u, 24);
    out->wheel_var_mm2_per_mm = lloc_wire_fx_priv_llround(prv_rb(&in->wheel_var_m2_per_m), 1000u, 40);
    out->turn_var_mrad2_per_mrad = lloc_wire_fx_priv_llround(prv_rb(&in->turn_var_rad2_per_rad), 1000u, 40);
    out->wheel_scale_var_pm2 = lloc_wire_fx_priv_llround_sq(prv_rb(&in->wheel_scale_sigma), 1000u, 24);
    out->track_var_pm2 = lloc_wire_fx_priv_llround_sq(prv_rb(&in->track_sigma), 1000u, 24);
    out->lrf_bias_var_mm2 = lloc_wire_fx_priv_llround_sq(prv_rb(&in->lrf_bias_sigma_m), 1000u, 24);
    return LLOC_OK;
}

/* the localizer's own fields (localizer_fx_real.c) */
static LLOC_FX_NOINLINE const char *prv_loc_own(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *c)
{
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    const lloc_loc_cfg_t *lc = &in->loc;
    const char *bad = NULL;
    c->loc.mode = lc->mode;
    c->loc.map_source = lc->map_source;
    c->loc.latency_comp = lc->latency_comp;
    c->loc.max_scan_age_us = lc->max_scan_age_us;
    c->loc.max_heading_age_us = lc->max_heading_age_us;
    if (lloc_fx_pose_from_f32(prv_rb(&lc->lrf_x_m), prv_rb(&lc->lrf_y_m), prv_rb(&lc->lrf_yaw_rad), mode,
                              &c->loc.lrf_mount, &fx) != LLOC_OK) {
        bad = "loc.lrf_x_m";
    }
    /* (lloc_q18_14_t) of the int64: the validated track (<= 5 m) fits */
    c->track_mm_q14 = lloc_fx_sat32(lloc_fx_q_from_f32_as(prv_rb(&in->odom.track_m), 1000u, 14, mode, &fx), &fx);
    c->loc.deskew = in->lines.deskew;
    c->loc.n_sweeps = in->lines.n_sweeps;
    c->loc.sweep_s_q32 = lloc_fx_q_from_f32_as(prv_rb(&in->lines.sweep_s), 1u, 32, mode, &fx);
    c->loc.fov_share_q30 = lloc_fx_sat32(lloc_fx_q_from_f32_as(prv_rb(&in->lines.fov_share), 1u, 30, mode, &fx), &fx);
    if (bad == NULL && lc->start_unknown != 0u) {
        bad = "loc.start_unknown";  /* no global localization in the fixed build */
    }
    return bad;
}

lloc_status_t lloc_loc_fx_cfg_from_f32_into(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *work,
                                            const char **bad_field)
{
    if (in == NULL || work == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    (void)memset(work, 0, sizeof *work);
    const char *bad = NULL;
    lloc_status_t st = LLOC_OK;
    if (prv_section(in, S_LINES, mode, work, NULL) != LLOC_OK) {
        bad = "lines";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && prv_section(in, S_MATCH, mode, work, NULL) != LLOC_OK) {
        bad = "match";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && prv_ekf(in, mode, &work->ekf) != LLOC_OK) {
        bad = "ekf";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK) {
        st = prv_section(in, S_ODOM, mode, work, &bad);
    }
    if (st == LLOC_OK) {
        st = prv_section(in, S_INTEG, mode, work, &bad);
    }
    if (st == LLOC_OK) {
        bad = prv_loc_own(in, mode, work);
        st = bad != NULL ? LLOC_ERR_RANGE : LLOC_OK;
    }
    if (st == LLOC_OK) {
        st = lloc_loc_fx_cfg_validate(work, &bad);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return st;
}

lloc_status_t lloc_loc_fx_cfg_from_f32(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *out,
                                       const char **bad_field)
{
    if (out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_loc_fx_cfg_t c;
    const lloc_status_t st = lloc_loc_fx_cfg_from_f32_into(in, mode, &c, bad_field);
    if (st == LLOC_OK) {
        *out = c;
    }
    return st;
}
