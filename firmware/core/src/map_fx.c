/* The line map in fixed point and the expected observation of a map line (map_fx.h): map.c's
 * storage rules and ekf.c's prv_line_expected on integers. Formats and bounds:
 * docs/fixed-point-match.md. */
#include "lineloc/map_fx.h"

#include <string.h>

/* LLOC_MAP_MIN_LENGTH_M (10 mm) in Q18.14 */
#define PRV_MIN_LEN_Q14 ((int64_t)10 * LLOC_Q14_ONE)
/* Q20.44 mm / 16000 = Q24.40 mm per mrad (2^4 for the format, 1000 for rad -> mrad), as a
 * product with round(2^64 / 16000) and a shift: within one unit of Q24.40 of the exact quotient */
#define PRV_INV_16000_Q64 ((int64_t)1152921504606847)

void lloc_map_fx_init(lloc_fx_map_t *map)
{
    if (map != NULL) {
        (void)memset(map, 0, sizeof *map);
    }
}

/* |v| of an int64 that is not INT64_MIN, as uint64 */
static uint64_t prv_abs64(int64_t v)
{
    return v < 0 ? (uint64_t)0u - (uint64_t)v : (uint64_t)v;
}

/* The map's PSD test (types.h lloc_cov2_is_psd) exactly in 128 bits: aa, bb >= 0 and
 * ab^2 <= aa bb (1 + 2^-16); the real build admits det >= -1e-5 aa bb (2^-16 = 1.5e-5). */
bool lloc_map_fx_cov2_psd(const lloc_fx_cov2_t *c)
{
    if (c->aa < 0 || c->bb < 0) {
        return false;
    }
    const lloc_fx_i128_t p = lloc_fx_u128_mul_u64((uint64_t)c->aa, (uint64_t)c->bb);  /* < 2^126 */
    const lloc_fx_i128_t q = lloc_fx_u128_mul_u64(prv_abs64(c->ab), prv_abs64(c->ab));
    return lloc_fx_u128_cmp(lloc_fx_i128_add(p, lloc_fx_u128_shr(p, 16u)), q) >= 0;
}

lloc_fx_i128_t lloc_map_fx_dot2(int64_t a, int64_t b, int64_t c, int64_t d)
{
    lloc_fx_i128_t r = lloc_fx_i128_mul_i64(a, b);
    lloc_fx_i128_mac_i64(&r, c, d);
    return r;
}

void lloc_map_fx_rot(lloc_q2_30_t c, lloc_q2_30_t s, int64_t x, int64_t y, unsigned sh, int64_t out[2])
{
    const int64_t row[2][2] = {{c, -(int64_t)s}, {s, c}};
    for (int k = 0; k < 2; ++k) {
        out[k] = lloc_fx_rshr64(row[k][0] * x + row[k][1] * y, sh);
    }
}

void lloc_map_fx_to_world(const lloc_fx_pose_t *pose, lloc_q2_30_t c, lloc_q2_30_t s, int64_t x, int64_t y,
                          unsigned sh, lloc_fx_point_t *out, lloc_fx_stats_t *st)
{
    int64_t r[2];
    lloc_map_fx_rot(c, s, x, y, sh, r);
    out->x_mm_q14 = lloc_fx_sat32((int64_t)pose->x_mm_q14 + r[0], st);
    out->y_mm_q14 = lloc_fx_sat32((int64_t)pose->y_mm_q14 + r[1], st);
}

void lloc_map_fx_cov2_add(lloc_fx_cov2_t *acc, const lloc_fx_cov2_t *b, lloc_fx_stats_t *st)
{
    acc->aa = lloc_fx_add64(acc->aa, b->aa, st);
    acc->ab = lloc_fx_add64(acc->ab, b->ab, st);
    acc->bb = lloc_fx_add64(acc->bb, b->bb, st);
}

void lloc_map_fx_seg_cov(const lloc_fx_segment_t *seg, lloc_fx_cov2_t *out, lloc_fx_stats_t *st)
{
    out->aa = lloc_fx_mul64(seg->cov_psi2_q50, 1000000, 26u, st);
    out->ab = lloc_fx_mul64(seg->cov_psi_rho_q40, 1000, 16u, st);
    out->bb = lloc_fx_rshr64(seg->cov_rho2_q28, 4u);
}

bool lloc_map_fx_line_valid(const lloc_fx_mapline_t *ml)
{
    if (ml == NULL || ml->r_mm_q14 < 0 || ml->cov.ab == LLOC_FX_I64_MIN || !lloc_map_fx_cov2_psd(&ml->cov)) {
        return false;
    }
    /* length >= 10 mm, compared squared (each difference < 2^32, so one of them decides when it
     * alone is long enough, and the squares of two short ones are small) */
    const int64_t dx = (int64_t)ml->p2.x_mm_q14 - (int64_t)ml->p1.x_mm_q14;
    const int64_t dy = (int64_t)ml->p2.y_mm_q14 - (int64_t)ml->p1.y_mm_q14;
    if (prv_abs64(dx) >= (uint64_t)PRV_MIN_LEN_Q14 || prv_abs64(dy) >= (uint64_t)PRV_MIN_LEN_Q14) {
        return true;
    }
    return (uint64_t)(dx * dx) + (uint64_t)(dy * dy) >= (uint64_t)(PRV_MIN_LEN_Q14 * PRV_MIN_LEN_Q14);
}

lloc_status_t lloc_map_fx_add(lloc_fx_map_t *map, const lloc_fx_mapline_t *ml)
{
    if (map == NULL || ml == NULL) {
        return LLOC_ERR_ARG;
    }
    if (map->ext != NULL) {
        return LLOC_ERR_STATE;
    }
    if (!lloc_map_fx_line_valid(ml)) {
        map->rejected_invalid++;
        return LLOC_ERR_DEGENERATE;
    }
    if (map->n >= LLOC_CFG_MAP_STORE_LINES) {
        map->rejected_full++;
        return LLOC_ERR_FULL;
    }
    map->store[map->n] = *ml;
    map->n++;
    return LLOC_OK;
}

lloc_status_t lloc_map_fx_attach(lloc_fx_map_t *map, const lloc_fx_mapline_t *lines, uint32_t n)
{
    if (map == NULL || (lines == NULL && n > 0u)) {
        return LLOC_ERR_ARG;
    }
    if (n > LLOC_CFG_MAX_MAP_LINES) {
        return LLOC_ERR_RANGE;
    }
    for (uint32_t i = 0; i < n; ++i) {
        if (!lloc_map_fx_line_valid(&lines[i])) {
            return LLOC_ERR_DEGENERATE;
        }
    }
    map->ext = lines;
    map->n = (uint16_t)n;
    map->anchor_on = 0u;
    return LLOC_OK;
}

/* ---- a map row as float32 bit patterns, decoded with integers ------------------------------ */

#define PRV_F32_INF_EXP 255u
/* 2^42 / (2 pi): radians -> BAM32 with 10 more bits (times 2^-10) */
#define PRV_BAM_PER_RAD_Q10 ((uint64_t)699970842190u)

/* round(f k 2^ke) of the binary32 f (bits), k < 2^40, saturated to int64 and counted;
 * false for NaN and Inf */
static bool prv_f32_scale(uint32_t bits, uint64_t k, int32_t ke, int64_t *out, lloc_fx_stats_t *fx)
{
    const uint32_t ex = (bits >> 23) & 0xFFu;
    if (ex == PRV_F32_INF_EXP) {
        return false;
    }
    const uint64_t m = ex == 0u ? (uint64_t)(bits & 0x7FFFFFu) : (uint64_t)((bits & 0x7FFFFFu) | 0x800000u);
    const int32_t e = (ex == 0u ? -149 : (int32_t)ex - 150) + ke;  /* value = m k 2^e */
    const uint64_t p = m * k;                                      /* < 2^64 */
    uint64_t v;
    if (e >= 0) {
        if (p != 0u && lloc_fx_u64_bitlen(p) + (unsigned)e > 63u) {
            fx->n_overflow++;
            v = (uint64_t)LLOC_FX_I64_MAX;
        } else {
            v = p << (unsigned)e;
        }
    } else if (e <= -64) {
        v = 0u;  /* below half a unit (p < 2^64) */
    } else {
        const unsigned s = (unsigned)-e;
        const unsigned s_half = s - 1u;
        const uint64_t half_bit = (p >> s_half) & (uint64_t)1u;
        v = (p >> s) + half_bit;  /* halves away from zero */
    }
    if (v > (uint64_t)LLOC_FX_I64_MAX) {
        fx->n_overflow++;
        v = (uint64_t)LLOC_FX_I64_MAX;
    }
    *out = (bits >> 31) != 0u ? -(int64_t)v : (int64_t)v;
    return true;
}

lloc_status_t lloc_map_fx_line_from_row_f32(const uint32_t row[LLOC_MAP_ROW_N], lloc_fx_mapline_t *out,
                                            lloc_fx_stats_t *fx)
{
    if (row == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t local;
    lloc_fx_stats_reset(&local);
    int64_t v[LLOC_MAP_ROW_N];
    /* x1 y1 x2 y2 r: m -> mm Q14 = x 1000 2^14 = x 125 2^17; alpha rad -> BAM32; cov x 1e6 2^24 */
    static const uint64_t k[LLOC_MAP_ROW_N] = {125u, 125u, 125u, 125u, PRV_BAM_PER_RAD_Q10, 125u, 15625u, 15625u, 15625u};
    static const int8_t ke[LLOC_MAP_ROW_N] = {17, 17, 17, 17, -10, 17, 30, 30, 30};
    for (unsigned i = 0; i < LLOC_MAP_ROW_N; ++i) {
        if (!prv_f32_scale(row[i], k[i], ke[i], &v[i], &local)) {
            return LLOC_ERR_NONFINITE;
        }
    }
    if (((row[4] >> 23) & 0xFFu) >= 133u) {  /* |alpha| >= 64 rad */
        local.n_overflow++;
    }
    lloc_fx_mapline_t ml;
    ml.p1.x_mm_q14 = lloc_fx_sat32(v[0], &local);
    ml.p1.y_mm_q14 = lloc_fx_sat32(v[1], &local);
    ml.p2.x_mm_q14 = lloc_fx_sat32(v[2], &local);
    ml.p2.y_mm_q14 = lloc_fx_sat32(v[3], &local);
    ml.alpha_bam32 = lloc_fx_bam32_from_i64(v[4]);
    ml.r_mm_q14 = lloc_fx_sat32(v[5], &local);
    ml.cov.aa = v[6];
    ml.cov.ab = v[7];
    ml.cov.bb = v[8];
    if (ml.r_mm_q14 < 0) {  /* map.c prv_canonical: the same line with the other normal */
        ml.r_mm_q14 = ml.r_mm_q14 == INT32_MIN ? INT32_MAX : -ml.r_mm_q14;
        ml.alpha_bam32 = lloc_fx_angle_add(ml.alpha_bam32, LLOC_BAM32_MIN);
        ml.cov.ab = lloc_fx_sub64(0, ml.cov.ab, &local);
    }
    if (fx != NULL) {
        fx->n_overflow += local.n_overflow;
    }
    if (lloc_fx_stats_status(&local) != LLOC_OK) {
        return LLOC_ERR_OVERFLOW;
    }
    if (!lloc_map_fx_line_valid(&ml)) {
        return LLOC_ERR_DEGENERATE;
    }
    *out = ml;
    return LLOC_OK;
}

/* ---- expected observation (ekf.c prv_line_expected) --------------------------------------- */

/* The map covariance carried through J = [[1, 0], [j10, j11]] (j11 = +-1, j10 in Q24.40 mm/mrad):
 * aa' = aa, ab' = j10 aa + j11 ab, bb' = j10^2 aa + 2 j10 j11 ab + bb (ekf.c, the same order). */
static void prv_carry_cov(const lloc_fx_cov2_t *c, lloc_q24_40_t j10, int32_t j11, lloc_fx_cov2_t *out,
                          lloc_fx_stats_t *fx)
{
    const int64_t j_aa = lloc_fx_mul64(j10, c->aa, 40u, fx);           /* mm mrad, Q24 */
    const int64_t s_ab = j11 < 0 ? lloc_fx_sub64(0, c->ab, fx) : c->ab;
    const int64_t two_j_ab = lloc_fx_mul64(j10, s_ab, 39u, fx);        /* 2 j10 j11 ab, mm^2 */
    out->aa = c->aa;
    out->ab = lloc_fx_add64(j_aa, s_ab, fx);
    out->bb = lloc_fx_add64(lloc_fx_add64(lloc_fx_mul64(j10, j_aa, 40u, fx), two_j_ab, fx), c->bb, fx);
}

lloc_status_t lloc_map_fx_line_robot_st(const lloc_fx_pose_t *pose, const lloc_fx_mapline_t *ml,
                                        lloc_fx_expected_t *out, lloc_fx_stats_t *fx)
{
    if (pose == NULL || ml == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t local;
    lloc_fx_stats_reset(&local);
    lloc_q2_30_t sa;
    lloc_q2_30_t ca;
    lloc_fx_sincos(ml->alpha_bam32, &sa, &ca);
    const int64_t x = pose->x_mm_q14;
    const int64_t y = pose->y_mm_q14;
    /* Q14 x Q30 = Q44, every product < 2^61 and each sum < 2^63: exact */
    int64_t rho_q44 = (int64_t)ml->r_mm_q14 * (int64_t)LLOC_Q30_ONE - (x * ca + y * sa);
    /* d rho / d alpha = x sin(alpha) - y cos(alpha), mm per rad */
    int64_t jr_q44 = x * sa - y * ca;
    lloc_bam32_t psi = lloc_fx_angle_sub(ml->alpha_bam32, pose->theta_bam32);
    int32_t sgn = 1;
    if (rho_q44 < 0) {  /* the robot is on the other side: the same line, flipped normal */
        sgn = -1;
        rho_q44 = -rho_q44;
        jr_q44 = -jr_q44;
        psi = lloc_fx_angle_add(psi, LLOC_BAM32_MIN);
    }
    out->psi_bam32 = psi;
    out->rho_mm_q14 = lloc_fx_sat32(lloc_fx_rshr64(rho_q44, 30u), &local);
    out->flipped = (uint8_t)(sgn < 0 ? 1u : 0u);
    /* H: d psi / d theta = -1 (mrad/mrad), d rho / d(x, y) = -sgn (cos, sin) (mm/mm) */
    out->H_q30[0][0] = 0;
    out->H_q30[0][1] = 0;
    out->H_q30[0][2] = -LLOC_Q30_ONE;
    out->H_q30[1][0] = sgn < 0 ? ca : -ca;
    out->H_q30[1][1] = sgn < 0 ? sa : -sa;
    out->H_q30[1][2] = 0;
    const lloc_q24_40_t one_q40 = (int64_t)1099511627776;  /* 1.0 in Q24.40 */
    out->J_q40[0][0] = one_q40;
    out->J_q40[0][1] = 0;
    out->J_q40[1][0] = lloc_fx_mul64(jr_q44, PRV_INV_16000_Q64, 64u, &local);  /* (the same rounding) */
    out->J_q40[1][1] = sgn < 0 ? -one_q40 : one_q40;
    prv_carry_cov(&ml->cov, out->J_q40[1][0], sgn, &out->cov, &local);
    if (fx != NULL) {
        fx->n_overflow += local.n_overflow;
        fx->n_div_zero += local.n_div_zero;
    }
    return lloc_fx_stats_status(&local);
}

lloc_status_t lloc_map_fx_line_robot(const lloc_fx_pose_t *pose, const lloc_fx_mapline_t *ml,
                                     lloc_fx_expected_t *out)
{
    return lloc_map_fx_line_robot_st(pose, ml, out, NULL);
}
