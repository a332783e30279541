/* The integrity monitor in fixed point (integrity_fx.h): integrity.c function for function, every
 * decision an exact integer comparison. Formats: docs/fixed-point-misc.md. */
#include "lineloc/integrity_fx.h"

#include <string.h>

/* the state machine and the integer settings' checks, shared with integrity.c */
#define LLOC_INTEG_SM_MON lloc_integ_fx_t
#define LLOC_INTEG_SM_CFG lloc_integ_fx_cfg_t
#include "integ_sm_priv.h"

#define PRV_MM(mm) ((int32_t)(mm) * LLOC_Q14_ONE)
#define PRV_Q24(v) ((int64_t)(v) * LLOC_Q24_ONE)
#define PRV_SQRT_HALF_Q30 759250125  /* round(2^30 / sqrt(2)) */
/* the float build's parallel test |den| > 1e-9 m^2: 1e-3 mm^2 = 268435.456 units of Q28 mm^2 */
#define PRV_PARALLEL_Q28 268435

/* ---- configuration -------------------------------------------------------------------------- */

/* LLOC_FX_NOINLINE (fixed.h) in this file: out of line where one copy serves every caller (the
 * validation's first failing field: one tail in lloc_integ_fx_cfg_validate, the compiler would
 * otherwise copy its store of the name into every branch); no effect on a result. */

static bool prv_in32(int32_t v, int32_t lo, int32_t hi) { return v >= lo && v <= hi; }
static bool prv_in64(int64_t v, int64_t lo, int64_t hi) { return v >= lo && v <= hi; }

/* The first field out of its range, in integrity.c's order, or NULL (early returns) */
static LLOC_FX_NOINLINE const char *prv_bad_field(const lloc_integ_fx_cfg_t *cfg)
{
    const char *runs = prv_sm_bad_run_field(cfg);  /* lost_after_ms .. min_wall_segments */
    if (runs != NULL) {
        return runs;
    }
    /* 1 rad in BAM32: 2^31 / pi = 683565275.6 */
    const lloc_bam32_t one_rad = 683565276;
    if (!prv_in32(cfg->min_wall_length_mm_q14, PRV_MM(100), PRV_MM(10000))) {
        return "integ.min_wall_length_m";
    }
    if (!prv_in32(cfg->min_explained_share_q30, 0, LLOC_Q30_ONE)) {
        return "integ.min_explained_share";
    }
    if (!prv_in32(cfg->good_share_q30, cfg->min_explained_share_q30, LLOC_Q30_ONE)) {
        return "integ.good_share";
    }
    if (cfg->free_space > 1u) {
        return "integ.free_space";
    }
    if (!prv_in32(cfg->through_margin_mm_q14, PRV_MM(10), PRV_MM(5000))) {
        return "integ.through_margin_m";
    }
    if (!prv_in32(cfg->agree_angle_bam32, 1, one_rad)) {
        return "integ.agree_angle_rad";
    }
    if (!prv_in64(cfg->nis_mean_max_q24, PRV_Q24(1), PRV_Q24(1000))) {
        return "integ.nis_mean_max";
    }
    if (!prv_in64(cfg->nis_cap_q24, PRV_Q24(1), PRV_Q24(1000000))) {
        return "integ.nis_cap";
    }
    if (cfg->heading_reject_count < 1u || cfg->heading_reject_count > 1000u) {
        return "integ.heading_reject_count";
    }
    if (cfg->max_var_xy_mm2_q24 == 0u) {
        return "integ.max_sigma_xy_m";
    }
    /* 3.2 rad = 3200 mrad: 1.024e7 mrad^2 */
    if (!prv_in64(cfg->max_var_theta_mrad2_q24, 1, PRV_Q24(10240000) + LLOC_Q24_ONE)) {
        return "integ.max_sigma_theta_rad";
    }
    if (!prv_in64(cfg->lost_sigma_xy_mm_q14, 1, (int64_t)1000000 * LLOC_Q14_ONE)) {
        return "integ.lost_sigma_xy_m";
    }
    if (cfg->blind_after_ms > 600000u) {
        return "integ.blind_after_ms";
    }
    return NULL;
}

lloc_status_t lloc_integ_fx_cfg_validate(const lloc_integ_fx_cfg_t *cfg, const char **bad_field)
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

/* ---- does a segment contradict the map? ------------------------------------------------------ */

/* The exact products, out of line (inline each is some 90 B of code; the call a few instructions) */
static LLOC_FX_NOINLINE lloc_fx_i128_t prv_mul(int64_t a, int64_t b) { return lloc_fx_i128_mul_i64(a, b); }
static LLOC_FX_NOINLINE lloc_fx_i128_t prv_umul(uint64_t a, uint64_t b) { return lloc_fx_u128_mul_u64(a, b); }
#define PRV_2P30 ((int64_t)1073741824)  /* x 2^30 as an exact product */
#define PRV_2P31 ((int64_t)2147483648)

/* a b - c d, exact (each factor below 2^33 in magnitude: -c does not overflow) */
static lloc_fx_i128_t prv_cross(int64_t a, int64_t b, int64_t c, int64_t d)
{
    return lloc_map_fx_dot2(a, b, -c, d);
}

/* 0 <= num / den <= 1 for den != 0, exactly */
static bool prv_in_unit(lloc_fx_i128_t num, lloc_fx_i128_t den)
{
    const lloc_fx_i128_t zero = lloc_fx_i128_make(0u, 0u);
    if (lloc_fx_i128_is_neg(den)) {
        return lloc_fx_i128_cmp(num, zero) <= 0 && lloc_fx_i128_cmp(num, den) >= 0;
    }
    return lloc_fx_i128_cmp(num, zero) >= 0 && lloc_fx_i128_cmp(num, den) <= 0;
}

int64_t lloc_integ_fx_ray_hit(const lloc_fx_point_t *o, const lloc_fx_point_t *m, const lloc_fx_mapline_t *lines,
                              const uint16_t *ids, size_t n, int64_t max_factor_q32, size_t *idx)
{
    /* lloc_integ_ray_hit: the ray o + t u, t = 1 at m; t = (w x e) / (u x e), s = (w x u) / (u x e) */
    const int64_t ux = (int64_t)m->x_mm_q14 - o->x_mm_q14;
    const int64_t uy = (int64_t)m->y_mm_q14 - o->y_mm_q14;
    const lloc_fx_i128_t par = lloc_fx_i128_from_i64(PRV_PARALLEL_Q28);
    lloc_fx_stats_t st;  /* |t| < 2^33 2^32 once it beats max_factor: nothing saturates that counts */
    lloc_fx_stats_reset(&st);
    int64_t best = max_factor_q32;
    bool hit = false;
    for (size_t k = 0; k < n; ++k) {
        const size_t i = ids != NULL ? ids[k] : k;
        const lloc_fx_mapline_t *g = &lines[i];
        const int64_t ex = (int64_t)g->p2.x_mm_q14 - g->p1.x_mm_q14;
        const int64_t ey = (int64_t)g->p2.y_mm_q14 - g->p1.y_mm_q14;
        const lloc_fx_i128_t den = prv_cross(ux, ey, uy, ex);
        if (lloc_fx_u128_cmp(lloc_fx_i128_abs(den), par) <= 0) {
            continue;  /* parallel */
        }
        const int64_t wx = (int64_t)g->p1.x_mm_q14 - o->x_mm_q14;
        const int64_t wy = (int64_t)g->p1.y_mm_q14 - o->y_mm_q14;
        const lloc_fx_i128_t tn = prv_cross(wx, ey, wy, ex);
        const lloc_fx_i128_t sn = prv_cross(wx, uy, wy, ux);
        if (!prv_in_unit(sn, den) || lloc_fx_i128_is_zero(tn) || (lloc_fx_i128_is_neg(tn) != lloc_fx_i128_is_neg(den))) {
            continue;  /* beside the map segment, or behind o (t <= 0) */
        }
        const lloc_fx_i128_t t = lloc_fx_i128_div_round(lloc_fx_u128_shl(tn, 32u), den, &st);  /* |tn| < 2^67 */
        const int64_t t_q32 = lloc_fx_i128_to_i64(t, &st);
        if (t_q32 > 0 && t_q32 < best) {
            best = t_q32;
            hit = true;
            *idx = i;
        }
    }
    return hit ? best : LLOC_INTEG_FX_NO_HIT;
}

/* cos 2phi, sin 2phi for phi = k 22.5 deg (Q2.30) */
static const int32_t k_dir_c2s2[8][2] = {
    {LLOC_Q30_ONE, 0},                              {PRV_SQRT_HALF_Q30, PRV_SQRT_HALF_Q30},
    {0, LLOC_Q30_ONE},                              {-PRV_SQRT_HALF_Q30, PRV_SQRT_HALF_Q30},
    {-LLOC_Q30_ONE, 0},                             {-PRV_SQRT_HALF_Q30, -PRV_SQRT_HALF_Q30},
    {0, -LLOC_Q30_ONE},                             {PRV_SQRT_HALF_Q30, -PRV_SQRT_HALF_Q30},
};

/* 2 u^T A u in Q44 (mm): (xx + yy) + (xx - yy) cos 2phi + 2 xy sin 2phi */
static lloc_fx_i128_t prv_quad2(const int64_t *a, const int32_t *c2s2)
{
    lloc_fx_i128_t q = lloc_map_fx_dot2(a[0] + a[2], PRV_2P30, a[0] - a[2], c2s2[0]);
    lloc_fx_i128_mac_i64(&q, 2 * a[1], c2s2[1]);
    return q;
}

/* the directions with enough wall (5 all >= L, all >= min: the float build's all >= max(0.2 L,
 * min)); per such direction its quadratic forms (2x, Q44) */
static bool prv_dir_ok(const lloc_integ_fx_scan_t *ev, lloc_q18_14_t min_len, size_t k, lloc_fx_i128_t *qa,
                       lloc_fx_i128_t *qf)
{
    *qa = prv_quad2(ev->wall_nn_mm_q14, k_dir_c2s2[k]);
    const lloc_fx_i128_t five_qa = lloc_fx_i128_add(lloc_fx_u128_shl(*qa, 2u), *qa);  /* |qa| < 2^120 */
    const lloc_fx_i128_t two_l = prv_mul(ev->wall_length_mm_q14, PRV_2P31);
    const lloc_fx_i128_t two_min = prv_mul(min_len, PRV_2P31);
    if (lloc_fx_i128_cmp(five_qa, two_l) < 0 || lloc_fx_i128_cmp(*qa, two_min) < 0) {
        return false;
    }
    *qf = prv_quad2(ev->fused_nn_mm_q14, k_dir_c2s2[k]);
    return true;
}

lloc_q2_30_t lloc_integ_fx_dir_share(const lloc_integ_fx_scan_t *ev, lloc_q18_14_t min_wall_length_mm_q14)
{
    lloc_q2_30_t worst = LLOC_INTEG_FX_SHARE_NONE;
    for (size_t k = 0; k < 8u; ++k) {
        lloc_fx_i128_t qa;
        lloc_fx_i128_t qf;
        if (!prv_dir_ok(ev, min_wall_length_mm_q14, k, &qa, &qf)) {
            continue;
        }
        int32_t share;
        if (lloc_fx_i128_is_neg(qf)) {
            share = 0;
        } else if (lloc_fx_i128_cmp(qf, qa) >= 0) {
            share = LLOC_Q30_ONE;
        } else {
            lloc_fx_stats_t st;  /* 0 <= qf < qa: cannot saturate */
            lloc_fx_stats_reset(&st);
            const lloc_fx_i128_t s = lloc_fx_i128_div_round(lloc_fx_u128_shl(qf, 30u), qa, &st);
            share = (int32_t)s.lo;  /* in [0, 2^30] */
        }
        if (worst < 0 || share < worst) {
            worst = share;
        }
    }
    return worst;
}

/* some direction with enough wall has a share below good_share (exact: qf 2^30 < g qa; the float
 * build's clamping to [0, 1] changes no answer of it, g being in [0, 1]) */
static bool prv_one_way_unexplained(const lloc_integ_fx_scan_t *ev, const lloc_integ_fx_cfg_t *cfg)
{
    for (size_t k = 0; k < 8u; ++k) {
        lloc_fx_i128_t qa;
        lloc_fx_i128_t qf;
        if (!prv_dir_ok(ev, cfg->min_wall_length_mm_q14, k, &qa, &qf)) {
            continue;
        }
        lloc_fx_stats_t st;  /* |qa| < 2^90, g <= 2^30: exact */
        lloc_fx_stats_reset(&st);
        const lloc_fx_i128_t lhs = lloc_fx_u128_shl(qf, 30u);
        const lloc_fx_i128_t rhs = lloc_fx_i128_mul_i128_i64(qa, cfg->good_share_q30, &st);
        if (lloc_fx_i128_cmp(lhs, rhs) < 0) {
            return true;
        }
    }
    return false;
}

lloc_q18_14_t lloc_integ_fx_seg_length(const lloc_fx_point_t *p1, const lloc_fx_point_t *p2)
{
    const int64_t dx = (int64_t)p2->x_mm_q14 - p1->x_mm_q14;
    const int64_t dy = (int64_t)p2->y_mm_q14 - p1->y_mm_q14;
    const lloc_fx_i128_t d2 = lloc_map_fx_dot2(dx, dx, dy, dy);  /* < 2^67 */
    const uint64_t len = lloc_fx_isqrt128(d2);  /* < 2^33.5: beyond Q18.14 only for ends 131 m apart */
    return len > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)len;
}

void lloc_integ_fx_scan_add(lloc_integ_fx_scan_t *ev, const lloc_fx_point_t *p1, const lloc_fx_point_t *p2,
                            bool agrees)
{
    const int64_t dx = (int64_t)p2->x_mm_q14 - p1->x_mm_q14;
    const int64_t dy = (int64_t)p2->y_mm_q14 - p1->y_mm_q14;
    const int64_t len = lloc_integ_fx_seg_length(p1, p2);
    if (len <= 0) {
        return;
    }
    /* len n n^T, n = (-dy, dx) / len: (dy^2, -dx dy, dx^2) / len, Q28 / Q14 = Q14 */
    lloc_fx_stats_t st;  /* |entry| <= len: cannot saturate */
    lloc_fx_stats_reset(&st);
    const int64_t f[3][2] = {{dy, dy}, {-dx, dy}, {dx, dx}};
    int64_t nn[3];
    for (size_t q = 0; q < 3u; ++q) {
        nn[q] = lloc_fx_i128_to_i64(lloc_fx_i128_div_round(prv_mul(f[q][0], f[q][1]), lloc_fx_i128_from_i64(len), &st),
                                    &st);
    }
    ev->wall_length_mm_q14 += len;
    ev->n_wall_segments++;
    for (size_t q = 0; q < 3u; ++q) {
        ev->wall_nn_mm_q14[q] += nn[q];
        if (agrees) {
            ev->fused_nn_mm_q14[q] += nn[q];
        }
    }
    if (agrees) {
        ev->fused_length_mm_q14 += len;
    }
}

/* ---- the monitor ---------------------------------------------------------------------------- */

/* the discrete memory (integ_sm_priv.h) and the numeric evidence forgotten; then this state */
static void prv_forget(lloc_integ_fx_t *m, uint8_t state, uint8_t reasons)
{
    prv_sm_reset(m, state, reasons);
    m->explained_share_q30 = LLOC_INTEG_FX_SHARE_NONE;
    (void)memset(m->nis_win_q24, 0, sizeof m->nis_win_q24);
    m->nis_n = 0u;
    m->nis_head = 0u;
    m->nis_mean_q24 = 0;
    m->nis_sum_q24 = 0;
}

void lloc_integ_fx_init(lloc_integ_fx_t *m)
{
    (void)memset(m, 0, sizeof *m);
    prv_forget(m, LLOC_INTEG_TRACKING, 0u);
}

void lloc_integ_fx_line_nis(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, lloc_q40_24_t nis_q24)
{
    lloc_q40_24_t v = nis_q24;
    if (v > cfg->nis_cap_q24) {
        v = cfg->nis_cap_q24;  /* also a saturated NIS: the float build's non-finite one */
    } else if (v < 0) {
        v = 0;
    } else {
        /* as it is */
    }
    const lloc_q40_24_t leaving = m->nis_n == LLOC_CFG_INTEG_WINDOW ? m->nis_win_q24[m->nis_head] : 0;
    m->nis_win_q24[m->nis_head] = v;
    m->nis_head = (uint16_t)(m->nis_head + 1u == LLOC_CFG_INTEG_WINDOW ? 0u : m->nis_head + 1u);
    if (m->nis_n < LLOC_CFG_INTEG_WINDOW) {
        m->nis_n++;
    }
    m->nis_sum_q24 += v - leaving;  /* exact: no lap refresh needed (< 24 x 1e6 x 2^24 < 2^49) */
    m->nis_mean_q24 = lloc_fx_sdiv64(m->nis_sum_q24 + (int64_t)(m->nis_n / 2u), (int64_t)m->nis_n);
}

void lloc_integ_fx_heading(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, uint8_t accepted)
{
    (void)cfg;
    prv_sm_heading(m, accepted);
}

/* fused / wall clamped to [0, 1]: the clamped fused length (wall > 0) */
static int64_t prv_fused_clamped(const lloc_integ_fx_scan_t *ev)
{
    const int64_t f = ev->fused_length_mm_q14;
    return f < 0 ? 0 : (f > ev->wall_length_mm_q14 ? ev->wall_length_mm_q14 : f);
}

/* share >= q (share = f / w, q in Q30): f 2^30 - q w >= 0 (|.| < 2^95: no wrap) */
static bool prv_share_ge(int64_t f, int64_t w, lloc_q2_30_t q)
{
    return !lloc_fx_i128_is_neg(lloc_map_fx_dot2(f, PRV_2P30, -(int64_t)q, w));
}

void lloc_integ_fx_scan(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, uint64_t t_us,
                        const lloc_integ_fx_scan_t *ev)
{
    if (ev->n_wall_segments < cfg->min_wall_segments || ev->wall_length_mm_q14 <= 0) {
        prv_sm_scan_no_walls(m, t_us);  /* no walls in view: the run pauses */
        return;
    }
    prv_sm_scan_walls(m, t_us);
    const int64_t w = ev->wall_length_mm_q14;
    const int64_t f = prv_fused_clamped(ev);
    lloc_fx_stats_t st;  /* 0 <= f <= w, w > 0 */
    lloc_fx_stats_reset(&st);
    const lloc_fx_i128_t s = lloc_fx_i128_div_round(prv_mul(f, PRV_2P30),
                                                    lloc_fx_i128_from_i64(w), &st);
    m->explained_share_q30 = (int32_t)s.lo;  /* [0, 2^30] */
    if (prv_share_ge(f, w, cfg->good_share_q30) && !prv_one_way_unexplained(ev, cfg)) {
        prv_sm_scan_good(m);
    } else {
        prv_sm_scan_bad(m, t_us, !prv_share_ge(f, w, cfg->min_explained_share_q30));
    }
}

static bool prv_p_big(int64_t v) { return v >= LLOC_INTEG_FX_P_LIMIT || v <= -LLOC_INTEG_FX_P_LIMIT; }

/* sqrt(var) of a Q24 value in Q14 (var < 2^62) */
static int64_t prv_sigma_q14(int64_t var_q24)
{
    if (var_q24 <= 0) {
        return 0;
    }
    return (int64_t)lloc_fx_isqrt128(lloc_fx_u128_shl(lloc_fx_i128_from_u64((uint64_t)var_q24), 4u));
}

/* the position block's largest eigenvalue above T = max_var_xy, without a root: 2 lmax = a + c +
 * sqrt((a - c)^2 + (2b)^2) > 2 T  <=>  D = 2 T - a - c < 0 or (a - c)^2 + (2b)^2 > D^2; and its
 * sigma for telemetry */
static bool prv_cov_xy_big(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, const lloc_q40_24_t *P)
{
    const int64_t a = P[0];
    const int64_t c = P[4];
    if (prv_p_big(a) || prv_p_big(c) || prv_p_big(P[1]) || prv_p_big(P[3])) {
        m->sigma_xy_mm_q14 = INT64_MAX;  /* as large as can be, never "small" */
        return true;
    }
    const int64_t b2 = P[1] + P[3];                            /* 2b, |.| < 2^63 */
    const int64_t amc = a - c;                                 /* |.| < 2^63 */
    const lloc_fx_i128_t lhs = lloc_map_fx_dot2(amc, amc, b2, b2);  /* < 2^127: the squares' sum */
    const uint64_t root = lloc_fx_isqrt128(lhs);               /* < 2^63.5 */
    const lloc_fx_i128_t two_lmax = lloc_fx_i128_add(lloc_fx_i128_from_i64(a + c), lloc_fx_i128_from_u64(root));
    const lloc_fx_i128_t lmax = lloc_fx_i128_asr(two_lmax, 1u);
    m->sigma_xy_mm_q14 = lloc_fx_i128_is_neg(lmax) ? 0 : prv_sigma_q14((int64_t)lmax.lo);
    /* D = 2 T - (a + c) */
    const lloc_fx_i128_t d = lloc_fx_i128_sub(lloc_fx_u128_shl(lloc_fx_i128_from_u64(cfg->max_var_xy_mm2_q24), 1u),
                                              lloc_fx_i128_from_i64(a + c));
    if (lloc_fx_i128_is_neg(d)) {
        return true;
    }
    if (d.hi != 0u) {
        return false;  /* D >= 2^64: D^2 >= 2^128 > lhs */
    }
    return lloc_fx_u128_cmp(lhs, prv_umul(d.lo, d.lo)) > 0;
}

static bool prv_cov_theta_big(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, const lloc_q40_24_t *P)
{
    if (prv_p_big(P[8])) {
        m->sigma_theta_mrad_q14 = INT64_MAX;
        return true;
    }
    m->sigma_theta_mrad_q14 = prv_sigma_q14(P[8]);
    return P[8] > cfg->max_var_theta_mrad2_q24;
}

void lloc_integ_fx_cycle(lloc_integ_fx_t *m, const lloc_integ_fx_cfg_t *cfg, const lloc_q40_24_t *P, uint64_t t_us)
{
    prv_sm_cycle_clock(m, t_us);
    const bool xy_big = prv_cov_xy_big(m, cfg, P);
    const bool th_big = prv_cov_theta_big(m, cfg, P);
    if (m->state == LLOC_INTEG_LOST) {
        return;  /* only a new pose leaves LOST */
    }
    uint8_t numeric = 0u;
    /* mean > max <=> sum > max n, exactly */
    if (m->nis_n > 0u && m->nis_sum_q24 > cfg->nis_mean_max_q24 * (int64_t)m->nis_n) {
        numeric |= LLOC_INTEG_R_NIS;
    }
    if (xy_big || th_big) {
        numeric |= LLOC_INTEG_R_COV;
    }
    prv_sm_cycle_decide(m, cfg, t_us, numeric);
}

void lloc_integ_fx_force_lost(lloc_integ_fx_t *m, uint8_t reason)
{
    prv_sm_force_lost(m, reason);
}

void lloc_integ_fx_new_pose(lloc_integ_fx_t *m)
{
    prv_forget(m, LLOC_INTEG_DEGRADED, LLOC_INTEG_R_RECOVERED);
}
