/* The pose EKF in fixed point: configuration, state, the consider states' bookkeeping, the world
 * covariance, the motion model and the prediction (ekf.c's first half, function for function;
 * formats and guards in docs/fixed-point-ekf.md). The updates are in ekf_fx_update.c. */
#include "ekf_fx_priv.h"

#include <stddef.h>
#include <string.h>

/* 2^32 / (2 pi) in Q30: BAM32 units per radian (60-digit arithmetic) */
#define PRV_TURN_BAM_Q30 ((int64_t)733972625820500307)

/* ---------------------------------------------------------------------------------------- */
/* configuration                                                                              */
/* ---------------------------------------------------------------------------------------- */

/* The int64 fields' ranges of lloc_ekf_cfg_validate in fixed units (m -> mm, rad -> mrad), in the
 * order they are checked: [lo, hi_m 2^hi_sh] (a table: one compare loop instead of one compare
 * and literal pool entries per field). */
typedef struct {
    const char *name;
    uint32_t hi_m;
    uint8_t hi_sh;
    uint8_t lo;
    uint8_t off;  /* offsetof the field, an int64_t member (aligned as one) */
} prv_range_t;

#define PRV_RANGE(field, name, lo, hi_m, hi_sh) {(name), (hi_m), (hi_sh), (lo), (uint8_t)offsetof(lloc_ekf_fx_cfg_t, field)}
static const prv_range_t k_ranges[] = {
    PRV_RANGE(q_floor_xy_mm2_per_s, "ekf.q_floor_xy_m2_s", 0u, 1000000u, 40u),  /* 1 m^2/s */
    PRV_RANGE(q_floor_theta_mrad2_per_s, "ekf.q_floor_theta_rad2_s", 0u, 1000000u, 40u),  /* 1 rad^2/s */
    PRV_RANGE(heading_var_mrad2, "ekf.heading_var_rad2", 1u, 10000000u, 24u),  /* 10 rad^2 */
    /* above the 2-dof quantile of p = 0.99999 (23.0) */
    PRV_RANGE(gate_chi2_1, "ekf.gate_prob", 1u, 100u, 24u),
    PRV_RANGE(gate_chi2_2, "ekf.gate_prob", 1u, 100u, 24u),
    PRV_RANGE(init_var_xy_mm2, "ekf.init_sigma_xy_m", 1u, 9765625u, 34u),  /* (100 m)^2 = 10^10 mm^2 */
    PRV_RANGE(init_var_theta_mrad2, "ekf.init_sigma_theta_rad", 1u, 16000000u, 24u),  /* (4 rad)^2 */
    /* 0.1 m^2/m = 100 mm^2/mm; 0.1 rad^2/rad */
    PRV_RANGE(wheel_var_mm2_per_mm, "ekf.wheel_var_m2_per_m", 0u, 100u, 40u),
    PRV_RANGE(turn_var_mrad2_per_mrad, "ekf.turn_var_rad2_per_rad", 0u, 100u, 40u),
    PRV_RANGE(wheel_scale_var_pm2, "ekf.wheel_scale_sigma", 0u, 40000u, 24u),  /* (0.2 = 200 per mille)^2 */
    PRV_RANGE(track_var_pm2, "ekf.track_sigma", 0u, 40000u, 24u),
    PRV_RANGE(lrf_bias_var_mm2, "ekf.lrf_bias_sigma_m", 0u, 1000000u, 24u),  /* (1 m)^2 */
};
#undef PRV_RANGE

static const char *prv_validate_ranges(const lloc_ekf_fx_cfg_t *cfg)
{
    const unsigned char *base = (const unsigned char *)cfg;
    for (size_t i = 0; i < sizeof k_ranges / sizeof k_ranges[0]; ++i) {
        const prv_range_t *r = &k_ranges[i];
        const int64_t *v = (const int64_t *)(const void *)&base[r->off];  /* the member itself */
        const int64_t hi = (int64_t)((uint64_t)r->hi_m << r->hi_sh);  /* < 2^60 */
        if (*v < (int64_t)r->lo || *v > hi) {
            return r->name;
        }
    }
    return NULL;
}

/* LLOC_FX_NOINLINE (fixed.h) in this file: out of line where one copy serves every caller (the
 * validation's first failing field: one tail in lloc_ekf_fx_cfg_validate, the compiler would
 * otherwise copy its store of the name into every branch); no effect on a result. */

/* The first field out of its range, in ekf.c's order, or NULL (early returns) */
static LLOC_FX_NOINLINE const char *prv_bad_field(const lloc_ekf_fx_cfg_t *cfg)
{
    if (cfg->predict_mode != LLOC_PREDICT_EULER && cfg->predict_mode != LLOC_PREDICT_MIDPOINT) {
        return "ekf.predict_mode";
    }
    if (cfg->odo_model != LLOC_ODO_PAPER && cfg->odo_model != LLOC_ODO_DISTANCE) {
        return "ekf.odo_model";
    }
    if (cfg->map_model != LLOC_MAP_ERR_NOISE && cfg->map_model != LLOC_MAP_ERR_CONSIDER) {
        return "ekf.map_model";
    }
    if (cfg->input_noise_delta_q30 < 0 || cfg->input_noise_delta_q30 > LLOC_Q30_ONE) {
        return "ekf.input_noise_delta";
    }
    return prv_validate_ranges(cfg);
}

lloc_status_t lloc_ekf_fx_cfg_validate(const lloc_ekf_fx_cfg_t *cfg, const char **bad_field)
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

static void prv_track_recips(lloc_q18_14_t track_mm_q14, int64_t *bam_per_mm_q32, int64_t *inv_track_q60);

/* ---------------------------------------------------------------------------------------- */
/* state                                                                                      */
/* ---------------------------------------------------------------------------------------- */

static void prv_anchor_copy(lloc_ekf_fx_consider_t *cs, const lloc_fx_map_t *map)
{
    cs->anchor_on = (map != NULL && map->anchor_on != 0u) ? 1u : 0u;
    if (cs->anchor_on != 0u) {
        cs->anchor_pose = map->anchor_pose;
        (void)memcpy(cs->anchor_P, map->anchor_P, sizeof cs->anchor_P);
    } else {
        (void)memset(&cs->anchor_pose, 0, sizeof cs->anchor_pose);
        (void)memset(cs->anchor_P, 0, sizeof cs->anchor_P);
    }
    (void)memset(cs->anchor_C, 0, sizeof cs->anchor_C);
}

void lloc_ekf_fx_consider_reset(lloc_ekf_fx_t *ekf, const lloc_fx_map_t *map)
{
    if (ekf == NULL) {
        return;
    }
    lloc_ekf_fx_priv_slots_free(&ekf->cs);
    prv_anchor_copy(&ekf->cs, map);  /* odo_C is kept: the odometry did not change */
}

void lloc_ekf_fx_consider_anchor(lloc_ekf_fx_t *ekf, const lloc_fx_map_t *map)
{
    if (ekf == NULL) {
        return;
    }
    lloc_ekf_fx_priv_slots_free(&ekf->cs);
    prv_anchor_copy(&ekf->cs, map);
    if (ekf->cs.anchor_on == 0u) {
        return;
    }
    /* the map frame is defined by the pose the map was placed from: here, now */
    lloc_ekf_fx_priv_diag3(&ekf->P[0][0], LLOC_EKF_FX_ANCHOR_P_Q24, LLOC_EKF_FX_ANCHOR_P_Q24);
    (void)memset(ekf->cs.odo_C, 0, sizeof ekf->cs.odo_C);
}

/* A Q18.14 mm difference as mm/mrad in Q24.40 (divided by 1000): the lever arm of a rotation. */
static int64_t prv_lever_q40(int64_t d_mm_q14)
{
    lloc_fx_stats_t st = {0u, 0u};  /* |d| < 2^33 Q14: the result always fits */
    /* d 2^26 (Q40) in 64 bits: |d| 2^26 < 2^59, exactly the 128-bit shift's value */
    const lloc_fx_i128_t x = lloc_fx_i128_from_i64(d_mm_q14 * (int64_t)67108864);  /* 2^(40 - 14) */
    return lloc_ekf_fx_priv_div1000(&x, 0u, &st);
}

lloc_status_t lloc_ekf_fx_world_cov(const lloc_ekf_fx_t *ekf, lloc_q40_24_t Pw[LLOC_NX][LLOC_NX])
{
    if (ekf == NULL || Pw == NULL) {
        return LLOC_ERR_ARG;
    }
    (void)memcpy(Pw, ekf->P, sizeof ekf->P);
    const lloc_ekf_fx_consider_t *cs = &ekf->cs;
    if (cs->anchor_on == 0u) {
        return LLOC_OK;
    }
    /* J = d(world pose)/d(anchor error): the map frame turned about the anchor point */
    int64_t J[LLOC_NX][LLOC_NX];
    lloc_ekf_fx_priv_diag3(&J[0][0], LLOC_EKF_FX_J_ONE, LLOC_EKF_FX_J_ONE);
    J[0][2] = -prv_lever_q40((int64_t)ekf->x.y_mm_q14 - cs->anchor_pose.y_mm_q14);
    J[1][2] = prv_lever_q40((int64_t)ekf->x.x_mm_q14 - cs->anchor_pose.x_mm_q14);
    lloc_fx_stats_t st = {0u, 0u};
    int64_t JP[LLOC_NX][LLOC_NX];
    lloc_ekf_fx_priv_jx33(&JP[0][0], &J[0][0], &cs->anchor_P[0][0], &st);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = i; j < LLOC_NX; ++j) {
            lloc_fx_i128_t acc = lloc_fx_i128_shl(lloc_fx_i128_from_i64(ekf->P[i][j]), LLOC_EKF_FX_JF, &st);
            for (int k = 0; k < LLOC_NX; ++k) {
                lloc_ekf_fx_priv_mac(&acc, &JP[i][k], &J[j][k], &st);
                lloc_ekf_fx_priv_mac(&acc, &J[i][k], &cs->anchor_C[j][k], &st);
                lloc_ekf_fx_priv_mac(&acc, &cs->anchor_C[i][k], &J[j][k], &st);
            }
            Pw[i][j] = lloc_ekf_fx_priv_q24(&acc, &st);
            Pw[j][i] = Pw[i][j];
        }
    }
    return lloc_fx_stats_status(&st);
}

lloc_status_t lloc_ekf_fx_set_state(lloc_ekf_fx_t *ekf, const lloc_fx_pose_t *pose, const lloc_q40_24_t *P0)
{
    if (ekf == NULL || ekf->cfg == NULL || pose == NULL) {
        return LLOC_ERR_ARG;
    }
    /* integers: a symmetric P0 converted entry by entry is exactly symmetric, so no tolerance */
    if (P0 != NULL && !lloc_ekf_fx_priv_pd3(P0)) {
        ekf->stats.rejected_not_pd++;
        return LLOC_ERR_NOT_PD;
    }
    ekf->x = *pose;
    if (P0 != NULL) {
        (void)memcpy(ekf->P, P0, sizeof ekf->P);
    } else {
        lloc_ekf_fx_priv_diag3(&ekf->P[0][0], ekf->cfg->init_var_xy_mm2, ekf->cfg->init_var_theta_mrad2);
    }
    /* a pose from outside: its error is independent of every consider parameter's */
    lloc_ekf_fx_priv_slots_free(&ekf->cs);
    (void)memset(ekf->cs.anchor_C, 0, sizeof ekf->cs.anchor_C);
    (void)memset(ekf->cs.odo_C, 0, sizeof ekf->cs.odo_C);
    return LLOC_OK;
}

lloc_status_t lloc_ekf_fx_init(lloc_ekf_fx_t *ekf, const lloc_ekf_fx_cfg_t *cfg, lloc_q18_14_t track_mm_q14,
                               const lloc_fx_pose_t *pose0)
{
    if (ekf == NULL || cfg == NULL || pose0 == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_ekf_fx_cfg_validate(cfg, NULL) != LLOC_OK || track_mm_q14 < LLOC_Q14_ONE) {
        return LLOC_ERR_RANGE;
    }
    (void)memset(ekf, 0, sizeof *ekf);
    ekf->cfg = cfg;
    ekf->track_mm_q14 = track_mm_q14;
    prv_track_recips(track_mm_q14, &ekf->bam_per_mm_q32, &ekf->inv_track_q60);
    return lloc_ekf_fx_set_state(ekf, pose0, NULL);
}

void lloc_ekf_fx_get_pose(const lloc_ekf_fx_t *ekf, lloc_fx_pose_t *pose)
{
    *pose = ekf->x;
}

/* ---------------------------------------------------------------------------------------- */
/* prediction (eqs. 1, 3-7)                                                                   */
/* ---------------------------------------------------------------------------------------- */

/* round(num / den) of a 128-bit numerator as int64 (saturated, counted). */
static int64_t prv_div(lloc_fx_i128_t num, int64_t den, lloc_fx_stats_t *st)
{
    return lloc_fx_i128_to_i64(lloc_fx_i128_div_round(num, lloc_fx_i128_from_i64(den), st), st);
}

/* The track's two reciprocals (L >= 1 mm: both fit): BAM32 units per mm of dr - dl in Q32,
 * 2^32 2^32 / (2 pi L_mm) = 2^32/(2 pi) in Q30 times 2^16 2^14 / L_q14; and 2^60 / L_mm. */
static void prv_track_recips(lloc_q18_14_t track_mm_q14, int64_t *bam_per_mm_q32, int64_t *inv_track_q60)
{
    lloc_fx_stats_t st = {0u, 0u};
    /* the numerators as constants: PRV_TURN_BAM_Q30 2^16 (< 2^76) and 2^74 */
    const uint64_t turn = (uint64_t)PRV_TURN_BAM_Q30;
    *bam_per_mm_q32 = prv_div(lloc_fx_i128_make(turn >> 48, turn << 16), track_mm_q14, &st);
    *inv_track_q60 = prv_div(lloc_fx_i128_make((uint64_t)1u << 10, 0u), track_mm_q14, &st);
}

/* x + round(ssum c / 2^31): a Q18.14 coordinate moved by s cos (ssum = 2 s in Q14, c Q2.30). */
static lloc_q18_14_t prv_move(lloc_q18_14_t x, int64_t ssum, lloc_q2_30_t c, lloc_fx_stats_t *st)
{
    const int64_t d = lloc_ekf_fx_priv_mulq(ssum, c, 31u, st);
    return lloc_fx_sat32((int64_t)x + d, st);
}

/* The Jacobians of the motion (eqs. 5, 6) at the heading thm. */
static void prv_motion_jac(bool mid, int64_t inv_track_q60, int64_t ssum, lloc_q2_30_t sn, lloc_q2_30_t c,
                           lloc_q24_40_t A[LLOC_NX][LLOC_NX], lloc_q24_40_t W[LLOC_NX][2], lloc_fx_stats_t *st)
{
    if (A != NULL) {  /* eq. 5: d(x mm)/d(theta mrad) = -s sin(thm) / 1000 */
        lloc_ekf_fx_priv_diag3(&A[0][0], LLOC_EKF_FX_J_ONE, LLOC_EKF_FX_J_ONE);
        /* ssum (Q14, = 2 s) sin (Q30) = s sin in Q45; / 1000 and to Q40: / (1000 2^5); x: -s sin, y: s cos */
        const lloc_q2_30_t f[2] = {sn, c};
        for (int k = 0; k < 2; ++k) {
            const int64_t v = lloc_ekf_fx_priv_mul_div1000(ssum, f[k], 5u, st);
            A[k][2] = k == 0 ? -v : v;
        }
    }
    if (W != NULL) {  /* eq. 6, written for the wheel inputs (dl, dr) */
        /* g = k s / L, k = 1/2 (midpoint) or 0: ssum / (4 L) = ssum_q14 inv_track_q60 / 2^(14 + 60 + 2 - 40) */
        const int64_t g = mid ? lloc_fx_mul64(ssum, inv_track_q60, 36u, st) : 0;
        const int64_t hc = (int64_t)c * 512;  /* cos / 2 in Q40 */
        const int64_t hs = (int64_t)sn * 512;
        /* rows (hc + gs, hc - gs), (hs - gc, hs + gc) with gs = g sin, gc = g cos: the sum on the
         * diagonal (a loop: one call site of each) */
        for (int r = 0; r < 2; ++r) {
            const int64_t base = r == 0 ? hc : hs;
            const int64_t t = lloc_ekf_fx_priv_mulq(g, r == 0 ? sn : c, 30u, st);
            for (int k = 0; k < 2; ++k) {
                W[r][k] = r == k ? lloc_fx_add64(base, t, st) : lloc_fx_sub64(base, t, st);
            }
        }
        /* d(theta mrad)/d(d mm) = 1000 / L_mm in Q40 */
        W[2][1] = lloc_fx_rshr64(inv_track_q60, 20u) * 1000;
        W[2][0] = -W[2][1];
    }
}

/* lloc_ekf_fx_motion with the track's reciprocals given (the prediction keeps them). */
static lloc_status_t prv_motion(uint8_t mode, int64_t bam_per_mm_q32, int64_t inv_track_q60, const lloc_fx_pose_t *x,
                                lloc_q18_14_t d_left_mm_q14, lloc_q18_14_t d_right_mm_q14, lloc_fx_pose_t *x_out,
                                lloc_q24_40_t A[LLOC_NX][LLOC_NX], lloc_q24_40_t W[LLOC_NX][2], lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t st = {0u, 0u};
    const int64_t ssum = (int64_t)d_left_mm_q14 + d_right_mm_q14;   /* 2 s, Q14 mm */
    const int64_t ddiff = (int64_t)d_right_mm_q14 - d_left_mm_q14;  /* CCW positive; eq. 1 has L-R */
    /* dth = (dr - dl) / L in BAM32 units (not reduced: a step may turn more than half a turn) */
    const int64_t dth_u = lloc_fx_mul64(ddiff, bam_per_mm_q32, 46u, &st);
    const bool mid = (mode == LLOC_PREDICT_MIDPOINT);
    /* midpoint: heading half-way through the step; Euler (eq. 1): heading at its start */
    const lloc_bam32_t thm = lloc_fx_angle_add(x->theta_bam32, mid ? lloc_fx_bam32_from_i64(lloc_fx_rshr64(dth_u, 1u)) : 0);
    lloc_q2_30_t sn;
    lloc_q2_30_t c;
    lloc_fx_sincos(thm, &sn, &c);
    prv_motion_jac(mid, inv_track_q60, ssum, sn, c, A, W, &st);
    const lloc_q18_14_t from[2] = {x->x_mm_q14, x->y_mm_q14};
    const lloc_q2_30_t dir[2] = {c, sn};
    lloc_q18_14_t to[2];
    for (int k = 0; k < 2; ++k) {  /* x by s cos, y by s sin */
        to[k] = prv_move(from[k], ssum, dir[k], &st);
    }
    x_out->theta_bam32 = lloc_fx_angle_add(x->theta_bam32, lloc_fx_bam32_from_i64(dth_u));
    x_out->x_mm_q14 = to[0];
    x_out->y_mm_q14 = to[1];
    fx->n_overflow += st.n_overflow;
    fx->n_div_zero += st.n_div_zero;
    return lloc_fx_stats_status(&st) == LLOC_OK ? LLOC_OK : LLOC_ERR_OVERFLOW;
}

lloc_status_t lloc_ekf_fx_motion(uint8_t mode, lloc_q18_14_t track_mm_q14, const lloc_fx_pose_t *x,
                                 lloc_q18_14_t d_left_mm_q14, lloc_q18_14_t d_right_mm_q14, lloc_fx_pose_t *x_out,
                                 lloc_q24_40_t A[LLOC_NX][LLOC_NX], lloc_q24_40_t W[LLOC_NX][2], lloc_fx_stats_t *fx)
{
    if (x == NULL || x_out == NULL || fx == NULL || track_mm_q14 < LLOC_Q14_ONE) {
        return LLOC_ERR_ARG;
    }
    int64_t bam_q32;
    int64_t inv_q60;
    prv_track_recips(track_mm_q14, &bam_q32, &inv_q60);
    return prv_motion(mode, bam_q32, inv_q60, x, d_left_mm_q14, d_right_mm_q14, x_out, A, W, fx);
}

/* The inputs' noise of one step (ekf.c's prv_input_noise): wheel variances q[0..1] (mm^2), the turn
 * variance q[2] (mrad^2), the systematic errors' Jacobian B (Q40, state per per mille) and their
 * variances sig (per mille^2). */
static LLOC_FX_NOINLINE void prv_input_noise(const lloc_ekf_fx_t *ekf, lloc_q18_14_t dl, lloc_q18_14_t dr,
                            int64_t W[LLOC_NX][2], const int64_t g[LLOC_NX], int64_t q[3],
                            int64_t B[LLOC_NX][3], int64_t sig[3], lloc_fx_stats_t *st)
{
    const lloc_ekf_fx_cfg_t *cfg = ekf->cfg;
    (void)memset(B, 0, sizeof(int64_t) * LLOC_NX * 3u);
    (void)memset(sig, 0, sizeof(int64_t) * 3u);
    const bool paper = cfg->odo_model == LLOC_ODO_PAPER;
    const int64_t d[2] = {dl, dr};
    for (int w = 0; w < 2; ++w) {
        /* eq. 7: delta (Q30) d^2 (Q28) -> Q24; the distance model: Q40 Q14 -> Q24 */
        const int64_t ad = d[w] < 0 ? -d[w] : d[w];
        q[w] = paper ? lloc_fx_mul64(cfg->input_noise_delta_q30, d[w] * d[w], 34u, st)
                     : lloc_ekf_fx_priv_mulq(cfg->wheel_var_mm2_per_mm, ad, 30u, st);
    }
    q[2] = 0;
    if (paper) {
        return;
    }
    /* dth in mrad, Q40: (dr - dl) 1000 / L = (dr - dl)_q14 W[2][1] / 2^14 */
    const int64_t dth = lloc_fx_mul64((int64_t)dr - dl, W[2][1], 14u, st);
    const int64_t adth = dth < 0 ? -dth : dth;
    q[2] = lloc_ekf_fx_priv_mulq(cfg->turn_var_mrad2_per_mrad, adth, 56u, st);  /* Q40 Q40 -> Q24 */
    /* true travel d_i (1 + e_i), true track L (1 + e_t): df/de = [W_l d_l, W_r d_r, -dth g], per mille */
    for (int i = 0; i < LLOC_NX; ++i) {
        B[i][LLOC_ODO_C_SCALE_L] = lloc_ekf_fx_priv_mul_div1000(W[i][0], dl, 14u, st);
        B[i][LLOC_ODO_C_SCALE_R] = lloc_ekf_fx_priv_mul_div1000(W[i][1], dr, 14u, st);
        B[i][LLOC_ODO_C_TRACK] = -lloc_ekf_fx_priv_mul_div1000(dth, g[i], 40u, st);
    }
    sig[LLOC_ODO_C_SCALE_L] = cfg->wheel_scale_var_pm2;
    sig[LLOC_ODO_C_SCALE_R] = cfg->wheel_scale_var_pm2;
    sig[LLOC_ODO_C_TRACK] = cfg->track_var_pm2;
}

/* The terms that P' and C' share: AP = A P, AC = A C, BS = B diag(sig), WQ = W diag(q), gq = g qt. */
typedef struct {
    int64_t AP[LLOC_NX][LLOC_NX];
    int64_t AC[LLOC_NX][3];
    int64_t BS[LLOC_NX][3];
    int64_t WQ[LLOC_NX][2];
    int64_t gq[LLOC_NX];
} prv_prop_t;

/* eq. 4 with the consider odometry errors (ekf.c's prv_propagate), upper triangle, mirrored:
 *   P' = A P A^T + A C B^T + B C^T A^T + B diag(sig) B^T + W Q W^T + g qt g^T,  C' = A C + B diag(sig) */
static LLOC_FX_NOINLINE void prv_propagate(const lloc_ekf_fx_t *ekf, int64_t A[LLOC_NX][LLOC_NX], int64_t W[LLOC_NX][2],
                          const int64_t g[LLOC_NX], const int64_t q[3], int64_t B[LLOC_NX][3],
                          const int64_t sig[3], int64_t Pn[LLOC_NX][LLOC_NX], int64_t Cn[LLOC_NX][3],
                          lloc_fx_stats_t *st)
{
    prv_prop_t tt;
    prv_prop_t *t = &tt;
    lloc_ekf_fx_priv_jx33(&t->AP[0][0], &A[0][0], &ekf->P[0][0], st);
    lloc_ekf_fx_priv_jx33(&t->AC[0][0], &A[0][0], &ekf->cs.odo_C[0][0], st);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int m = 0; m < 3; ++m) {
            t->BS[i][m] = lloc_ekf_fx_priv_mulq(B[i][m], sig[m], LLOC_EKF_FX_JF, st);
        }
        for (int w = 0; w < 2; ++w) {
            t->WQ[i][w] = lloc_ekf_fx_priv_mulq(W[i][w], q[w], LLOC_EKF_FX_JF, st);
        }
        t->gq[i] = lloc_ekf_fx_priv_mulq(g[i], q[2], LLOC_EKF_FX_JF, st);
    }
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = i; j < LLOC_NX; ++j) {
            lloc_fx_i128_t acc = lloc_fx_i128_make(0u, 0u);
            for (int m = 0; m < LLOC_NX; ++m) {
                lloc_ekf_fx_priv_mac(&acc, &t->AP[i][m], &A[j][m], st);
                lloc_ekf_fx_priv_mac(&acc, &t->AC[i][m], &B[j][m], st);
                lloc_ekf_fx_priv_mac(&acc, &t->AC[j][m], &B[i][m], st);
                lloc_ekf_fx_priv_mac(&acc, &t->BS[i][m], &B[j][m], st);
            }
            for (int w = 0; w < 2; ++w) {
                lloc_ekf_fx_priv_mac(&acc, &t->WQ[i][w], &W[j][w], st);
            }
            lloc_ekf_fx_priv_mac(&acc, &t->gq[i], &g[j], st);
            Pn[i][j] = lloc_ekf_fx_priv_q24(&acc, st);
            Pn[j][i] = Pn[i][j];
        }
        for (int j = 0; j < 3; ++j) {
            Cn[i][j] = lloc_fx_add64(t->AC[i][j], t->BS[i][j], st);
        }
    }
}

/* The floor's variance over dt: rate (Q40 per s) dt_us / 10^6, in Q24. */
static int64_t prv_floor_q24(int64_t rate_q40, uint32_t dt_us, lloc_fx_stats_t *st)
{
    const int64_t per_ms = lloc_ekf_fx_priv_mul_div1000(rate_q40, (int64_t)dt_us, 0u, st);
    const lloc_fx_i128_t x = lloc_fx_i128_from_i64(per_ms);
    return lloc_ekf_fx_priv_div1000(&x, 16u, st);
}

lloc_status_t lloc_ekf_fx_unseen_motion(lloc_ekf_fx_t *ekf, lloc_q18_14_t max_travel_mm_q14)
{
    if (ekf == NULL || ekf->cfg == NULL || max_travel_mm_q14 < 0) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t st = {0u, 0u};
    /* W at zero motion (eq. 6, both modes): rows (c/2, c/2), (s/2, s/2), (-1000/L, 1000/L), so
     * q W W^T = 2 q v v^T with v = (c/2, s/2, 1000/L) but for the x-theta and y-theta terms, which
     * cancel exactly: no cross terms with theta */
    lloc_q2_30_t sn;
    lloc_q2_30_t c;
    lloc_fx_sincos(ekf->x.theta_bam32, &sn, &c);
    const int64_t v[LLOC_NX] = {(int64_t)c * 512, (int64_t)sn * 512,  /* Q40 */
                                lloc_fx_rshr64(ekf->inv_track_q60, 20u) * 1000};
    /* uniform on [-b, b] per wheel: q = b^2 / 3 mm^2; b Q14, b^2 Q28 (< 2^62) -> 2 q in Q24: / 24 */
    const int64_t b2 = (int64_t)max_travel_mm_q14 * max_travel_mm_q14;
    const int64_t q2 = (int64_t)lloc_fx_udiv64_u32((uint64_t)b2 + 12u, 24u);
    int64_t Pn[LLOC_NX][LLOC_NX];
    (void)memcpy(Pn, ekf->P, sizeof Pn);
    for (int i = 0; i < LLOC_NX; ++i) {
        const int64_t qv = lloc_ekf_fx_priv_mulq(v[i], q2, LLOC_EKF_FX_JF, &st);  /* Q24 */
        for (int j = i; j < (i == LLOC_ITH ? LLOC_NX : LLOC_ITH); ++j) {
            Pn[i][j] = lloc_fx_add64(Pn[i][j], lloc_ekf_fx_priv_mulq(qv, v[j], LLOC_EKF_FX_JF, &st), &st);
            Pn[j][i] = Pn[i][j];
        }
    }
    if (lloc_fx_stats_status(&st) != LLOC_OK) {  /* as the prediction: refused, P unchanged */
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    return LLOC_OK;
}

/* C <- A C for every consider block but the odometry's (the map and its anchor do not move). By
 * Cauchy-Schwarz |C'_ij| <= sqrt(P'_ii Sig_jj): with P' in range these cannot saturate. */
static void prv_consider_predict(lloc_ekf_fx_t *ekf, const int64_t *A9, lloc_fx_stats_t *st)
{
    lloc_ekf_fx_consider_t *cs = &ekf->cs;
    if (cs->anchor_on != 0u) {
        lloc_ekf_fx_priv_xcov_predict(&cs->anchor_C[0][0], 3, 3, A9, st);
    }
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (cs->slots.map_idx[i] != LLOC_EKF_SLOT_FREE) {
            lloc_ekf_fx_priv_xcov_predict(&cs->slot_C[i][0][0], 2, 2, A9, st);
        }
    }
}

lloc_status_t lloc_ekf_fx_predict(lloc_ekf_fx_t *ekf, lloc_q18_14_t d_left_mm_q14, lloc_q18_14_t d_right_mm_q14,
                                  uint32_t dt_us)
{
    if (ekf == NULL || ekf->cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_ekf_fx_cfg_t *cfg = ekf->cfg;
    lloc_fx_stats_t st = {0u, 0u};
    int64_t A[LLOC_NX][LLOC_NX];
    int64_t W[LLOC_NX][2];
    lloc_fx_pose_t xn;
    /* its status is the counters in st, checked with the rest below */
    const lloc_status_t ms = prv_motion(cfg->predict_mode, ekf->bam_per_mm_q32, ekf->inv_track_q60, &ekf->x,
                                        d_left_mm_q14, d_right_mm_q14, &xn, A, W, &st);
    /* g = df/d(dth) at fixed s = [k A02, k A12, 1] (turn noise, track error) */
    const bool mid = cfg->predict_mode == LLOC_PREDICT_MIDPOINT;
    int64_t g[LLOC_NX];
    for (int k = 0; k < 2; ++k) {
        g[k] = mid ? lloc_fx_rshr64(A[k][2], 1u) : 0;
    }
    g[LLOC_ITH] = LLOC_EKF_FX_J_ONE;
    int64_t q[3];
    int64_t B[LLOC_NX][3];
    int64_t sig[3];
    prv_input_noise(ekf, d_left_mm_q14, d_right_mm_q14, W, g, q, B, sig, &st);
    int64_t Pn[LLOC_NX][LLOC_NX];
    int64_t Cn[LLOC_NX][3];
    prv_propagate(ekf, A, W, g, q, B, sig, Pn, Cn, &st);
    for (int i = 0; i < LLOC_NX; ++i) {  /* the floors: x and y the same, theta its own */
        const int64_t rate = i == LLOC_ITH ? cfg->q_floor_theta_mrad2_per_s : cfg->q_floor_xy_mm2_per_s;
        Pn[i][i] = lloc_fx_add64(Pn[i][i], prv_floor_q24(rate, dt_us, &st), &st);
    }
    if (ms != LLOC_OK || lloc_fx_stats_status(&st) != LLOC_OK) {  /* the float build's non-finite guard */
        ekf->stats.rejected_overflow++;
        return LLOC_ERR_OVERFLOW;
    }
    ekf->x = xn;
    (void)memcpy(ekf->P, Pn, sizeof Pn);
    (void)memcpy(ekf->cs.odo_C, Cn, sizeof Cn);
    prv_consider_predict(ekf, &A[0][0], &st);
    if (st.n_overflow != 0u) {  /* not expected (see prv_consider_predict): counted all the same */
        ekf->stats.rejected_overflow++;
    }
    ekf->stats.predicts++;
    return LLOC_OK;
}
