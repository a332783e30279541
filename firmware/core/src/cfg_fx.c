/* binary32 configuration values to fixed point with integers only (cfg_fx.h): exact, or as the
 * float build rounds them. Why two modes and what each one matches: docs/fixed-point-misc.md. */
#include "lineloc/cfg_fx.h"

#include <string.h>

#include "wire_fx_priv.h"

/* Kept out of line: each section's binary32 copy is in a sibling frame, not beside the
 * configuration being built (the F103's stack, docs/app.md "Static stack"); no effect on a result. */
#if defined(__GNUC__)
#define PRV_NOINLINE __attribute__((noinline))
#else
#define PRV_NOINLINE
#endif

/* ---- binary32, taken apart ------------------------------------------------------------------ */

#define PRV_F32_ZERO 0u
#define PRV_F32_FINITE 1u
#define PRV_F32_INF 2u
#define PRV_F32_NAN 3u

/* value = (neg ? -1 : 1) * m * 2^e */
typedef struct {
    uint8_t cls;
    bool neg;
    uint32_t m;
    int32_t e;
} prv_f32_t;

static prv_f32_t prv_decode(uint32_t bits)
{
    prv_f32_t f;
    const uint32_t ex = (bits >> 23) & 0xFFu;
    const uint32_t fr = bits & 0x7FFFFFu;
    f.neg = (bits >> 31) != 0u;
    f.m = 0u;
    f.e = 0;
    if (ex == 0xFFu) {
        f.cls = fr != 0u ? PRV_F32_NAN : PRV_F32_INF;
    } else if (ex == 0u) {
        f.m = fr;  /* subnormal: 0.fr * 2^-126 = fr * 2^-149 */
        f.e = -149;
        f.cls = fr != 0u ? PRV_F32_FINITE : PRV_F32_ZERO;
    } else {
        f.m = fr | 0x800000u;
        f.e = (int32_t)ex - 150;
        f.cls = PRV_F32_FINITE;
    }
    return f;
}

/* floor(x + 1/2) of x = +-m 2^s, m < 2^62; saturated and counted beyond int64 */
static int64_t prv_round_half_up(bool neg, uint64_t m, int32_t s, lloc_fx_stats_t *st)
{
    if (m == 0u) {
        return 0;
    }
    if (s >= 0) {
        const unsigned bl = lloc_fx_u64_bitlen(m);
        const unsigned top = bl - 1u;  /* m >= 1 */
        if (bl + (unsigned)s > 63u) {
            if (neg && (bl + (unsigned)s == 64u) && m == ((uint64_t)1u << top)) {
                return LLOC_FX_I64_MIN;  /* -2^63 fits */
            }
            st->n_overflow++;
            return neg ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
        }
        const int64_t v = (int64_t)(m << (unsigned)s);
        return neg ? -v : v;
    }
    const unsigned k = (unsigned)(-s);
    if (k > 62u) {
        return 0;  /* |x| < 2^(62 - k) / 2 <= 1/2 (m < 2^62): both signs round to 0 */
    }
    const unsigned km1 = k - 1u;
    const uint64_t half = (uint64_t)1u << km1;
    if (!neg) {
        return (int64_t)((m + half) >> k);
    }
    /* floor(-a + 1/2) = -ceil(a - 1/2): a tie goes up, to the smaller magnitude */
    return -(int64_t)((m + half - 1u) >> k);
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

/* ---- the float build's roundings, emulated (mode LLOC_CFG_FX_AS_F32) -------------------------- */

/* m 2^e (m >= 0) rounded to binary32, to nearest, ties to even (the subnormal quantum 2^-149
 * included); the result again as m 2^e (m <= 2^24), not normalised */
static void prv_to_f32(uint64_t *m, int32_t *e)
{
    if (*m == 0u) {
        return;
    }
    int32_t sh = (int32_t)lloc_fx_u64_bitlen(*m) - 24;
    if (*e + sh < -149) {
        sh = -149 - *e;
    }
    if (sh <= 0) {
        return;  /* exact already */
    }
    if (sh > 62) {
        /* far below the quantum: keep 63 - (sh - 62) bits and a sticky one, so that the rounding
         * below (now by 62) sees the same half and the same "more than half" */
        const int32_t d = sh - 62;
        const uint64_t lost = d >= 64 ? *m : (*m & (((uint64_t)1u << (unsigned)d) - 1u));
        *m = (d >= 64 ? 0u : (*m >> (unsigned)d)) | (lost != 0u ? 1u : 0u);
        *e += d;
        sh = 62;
    }
    uint64_t q = *m >> (unsigned)sh;
    const uint64_t r = *m & (((uint64_t)1u << (unsigned)sh) - 1u);
    const uint64_t half = (uint64_t)1u << (unsigned)(sh - 1);
    if (r > half || (r == half && (q & 1u) != 0u)) {
        q++;
    }
    *m = q;
    *e += sh;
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
    prv_to_f32(&m, &e);
    if (m == 0u) {
        return sign;
    }
    /* normalise to [2^23, 2^24) unless subnormal */
    const int32_t bl = (int32_t)lloc_fx_u64_bitlen(m);
    if (bl > 24) {
        m >>= (unsigned)(bl - 24);  /* m = 2^24 after rounding up: exact */
        e += bl - 24;
    } else if (bl < 24) {
        int32_t up = 24 - bl;
        if (e - up < -149) {
            up = e + 149;
        }
        m <<= (unsigned)up;
        e -= up;
    } else {
        /* normal already */
    }
    if (m < 0x800000u) {
        return sign | (uint32_t)m;  /* subnormal (e = -149) */
    }
    const int32_t biased = e + 150;
    if (biased >= 255) {
        return sign | 0x7F800000u;  /* beyond FLT_MAX: Inf, as (float) rounds it */
    }
    return sign | ((uint32_t)biased << 23) | ((uint32_t)m & 0x7FFFFFu);
}

/* the float build's lloc_fx_q_from_real(x, frac): v = x 2^frac (exact), floor(float(v + 0.5f)),
 * for x = m 2^e >= 0 (validated) */
static int64_t prv_f32_round_half(uint64_t m, int32_t e, int32_t frac)
{
    uint64_t sm;
    int32_t se;
    const int32_t ve = e + frac;
    if (m == 0u) {
        return 0;
    }
    if (ve >= -1) {
        if (ve > 36) {
            return LLOC_FX_I64_MAX;  /* not reached by a validated field (< 2^40 units) */
        }
        sm = (m << (unsigned)(ve + 1)) + 1u;  /* (v + 1/2) 2^1, exact: m < 2^25 */
        se = -1;
    } else {
        const int32_t k = -1 - ve;  /* 1/2 = 2^k units of 2^ve */
        if (k > 38) {
            return 0;  /* v < 2^(25 - 40): v + 0.5f rounds to 0.5f or just above, floor 0 */
        }
        sm = m + ((uint64_t)1u << (unsigned)k);
        se = ve;
    }
    prv_to_f32(&sm, &se);
    if (se >= 0) {
        return (int64_t)(sm << (unsigned)se);
    }
    return se <= -63 ? 0 : (int64_t)(sm >> (unsigned)(-se));
}

/* round(x mul 2^frac) of a validated x >= 0 as the mode says: exactly, or as the float build's
 * lloc_fx_q_from_real(x * mul, frac) (x * mul rounded to binary32 first) */
static int64_t prv_q(uint32_t bits, uint32_t mul, int32_t frac, uint8_t mode, lloc_fx_stats_t *st)
{
    const prv_f32_t f = prv_decode(bits);
    if (f.cls == PRV_F32_ZERO) {
        return 0;
    }
    if (f.cls != PRV_F32_FINITE || f.neg) {
        st->n_overflow++;  /* not reached after the validation */
        return 0;
    }
    uint64_t m = (uint64_t)f.m * mul;
    int32_t e = f.e;
    if (mode == LLOC_CFG_FX_EXACT) {
        return prv_round_half_up(false, m, e + frac, st);
    }
    prv_to_f32(&m, &e);
    return prv_f32_round_half(m, e, frac);
}

/* ---- comparisons with the validation's bounds ------------------------------------------------ */

/* a bound: its binary32 value and the sign of (that value - the decimal bound) */
typedef struct {
    uint32_t bits;
    int32_t dir;
} prv_bound_t;

#define PRV_NAN_CMP 2

static int32_t prv_key(uint32_t bits)
{
    const int32_t mag = (int32_t)(bits & 0x7FFFFFFFu);
    return (bits >> 31) != 0u ? -mag : mag;  /* -0 and +0 are both 0 */
}

static bool prv_is_nan(uint32_t bits) { return (bits & 0x7FFFFFFFu) > 0x7F800000u; }

/* sign of x - y for two binary32 values (PRV_NAN_CMP if either is NaN) */
static int prv_cmp_ff(uint32_t x, uint32_t y)
{
    if (prv_is_nan(x) || prv_is_nan(y)) {
        return PRV_NAN_CMP;
    }
    const int32_t a = prv_key(x);
    const int32_t b = prv_key(y);
    return a < b ? -1 : (a > b ? 1 : 0);
}

/* sign of x - bound: against its binary32 value (the float build), or against the decimal value
 * exactly (the double build; no binary32 value lies between the two, so only x equal to the
 * binary32 bound compares otherwise) */
static int prv_cmp_b(uint32_t x, prv_bound_t b, uint8_t mode)
{
    int c = prv_cmp_ff(x, b.bits);
    if (c == 0 && mode == LLOC_CFG_FX_EXACT) {
        c = (int)b.dir;
    }
    return c;
}

static bool prv_ge(uint32_t x, prv_bound_t b, uint8_t mode)
{
    const int c = prv_cmp_b(x, b, mode);
    return c == 0 || c == 1;
}
static bool prv_gt(uint32_t x, prv_bound_t b, uint8_t mode) { return prv_cmp_b(x, b, mode) == 1; }
static bool prv_le(uint32_t x, prv_bound_t b, uint8_t mode)
{
    const int c = prv_cmp_b(x, b, mode);
    return c == 0 || c == -1;
}
/* lo <= x <= hi */
static bool prv_in(uint32_t x, prv_bound_t lo, prv_bound_t hi, uint8_t mode)
{
    return prv_ge(x, lo, mode) && prv_le(x, hi, mode);
}
/* lo < x <= hi */
static bool prv_in_open(uint32_t x, prv_bound_t lo, prv_bound_t hi, uint8_t mode)
{
    return prv_gt(x, lo, mode) && prv_le(x, hi, mode);
}

/* the bounds of lloc_lines_cfg_validate and lloc_odom_cfg_validate (binary32 bits; dir: tools:
 * the sign of float(c) - c, checked by tests/unit/test_cfg_fx.c) */
static const prv_bound_t k_0 = {0x00000000u, 0};
static const prv_bound_t k_0_01 = {0x3C23D70Au, -1};
static const prv_bound_t k_0_05 = {0x3D4CCCCDu, 1};
static const prv_bound_t k_0_1 = {0x3DCCCCCDu, 1};
static const prv_bound_t k_0_5 = {0x3F000000u, 0};
static const prv_bound_t k_0_8 = {0x3F4CCCCDu, 1};
static const prv_bound_t k_1 = {0x3F800000u, 0};
static const prv_bound_t k_1_25 = {0x3FA00000u, 0};
static const prv_bound_t k_2 = {0x40000000u, 0};
static const prv_bound_t k_5 = {0x40A00000u, 0};
static const prv_bound_t k_10 = {0x41200000u, 0};
static const prv_bound_t k_20 = {0x41A00000u, 0};
static const prv_bound_t k_65_535 = {0x428311ECu, 1};
static const prv_bound_t k_100 = {0x42C80000u, 0};
static const prv_bound_t k_1000 = {0x447A0000u, 0};
static const prv_bound_t k_3_2 = {0x404CCCCDu, 1};
static const prv_bound_t k_1e6 = {0x49742400u, 0};
/* and of lloc_ekf_cfg_validate and lloc_match_cfg_validate */
static const prv_bound_t k_0_2 = {0x3E4CCCCDu, 1};
static const prv_bound_t k_4 = {0x40800000u, 0};
static const prv_bound_t k_2_4674 = {0x401DE9E2u, 1};
static const prv_bound_t k_0_99999 = {0x3F7FFF58u, -1};

/* ---- the lines configuration --------------------------------------------------------------- */

/* lloc_lines_cfg_validate's real fields (the integer ones: prv_lines_ints) */
static const char *prv_lines_reals(const lloc_lines_cfg_f32_t *c, uint8_t mode)
{
    const int cmp_range = prv_cmp_ff(c->max_range_m, c->min_range_m);
    const int cmp_thr = prv_cmp_ff(c->dist_thresh_max_m, c->dist_thresh_min_m);
    if (!prv_in_open(c->n2_frac, k_0, k_1, mode)) {
        return "lines.n2_frac";
    }
    if (!prv_in(c->min_range_m, k_0, k_10, mode)) {
        return "lines.min_range_m";
    }
    if (!(cmp_range == 1 && prv_le(c->max_range_m, k_1000, mode))) {
        return "lines.max_range_m";
    }
    if (!prv_in_open(c->dist_thresh_m, k_0, k_5, mode)) {
        return "lines.dist_thresh_m";
    }
    if (!prv_in(c->dist_thresh_min_m, k_0, k_5, mode)) {
        return "lines.dist_thresh_min_m";
    }
    if (!(prv_in_open(c->dist_thresh_max_m, k_0, k_5, mode) && (cmp_thr == 0 || cmp_thr == 1))) {
        return "lines.dist_thresh_max_m";
    }
    if (!prv_in(c->dyn_scale, k_1, k_10, mode)) {
        return "lines.dyn_scale";
    }
    if (!prv_in_open(c->max_gap_m, k_0, k_100, mode)) {
        return "lines.max_gap_m";
    }
    if (!prv_in(c->sigma_r0_m, k_0, k_1, mode)) {
        return "lines.sigma_r0_m";
    }
    if (!prv_in(c->sigma_r1, k_0, k_0_1, mode)) {
        return "lines.sigma_r1";
    }
    if (!prv_in(c->sigma_phi_rad, k_0, k_0_1, mode)) {
        return "lines.sigma_phi_rad";
    }
    return NULL;
}

/* lines.c's prv_validate_more */
static const char *prv_lines_more(const lloc_lines_cfg_f32_t *c, uint8_t mode)
{
    if (c->deskew > 1u) {
        return "lines.deskew";
    }
    if (c->n_sweeps < 1u || c->n_sweeps > 4u) {
        return "lines.n_sweeps";
    }
    if (!prv_in_open(c->sweep_s, k_0, k_1, mode)) {
        return "lines.sweep_s";
    }
    if (!prv_in_open(c->fov_share, k_0, k_1, mode)) {
        return "lines.fov_share";
    }
    if (!prv_in(c->sigma_tilt_m, k_0, k_0_5, mode)) {
        return "lines.sigma_tilt_m";
    }
    if (!prv_in(c->sigma_bias_m, k_0, k_0_5, mode)) {
        return "lines.sigma_bias_m";
    }
    if (!prv_in(c->min_length_m, k_0, k_100, mode)) {
        return "lines.min_length_m";
    }
    return NULL;
}

static const char *prv_lines_validate(const lloc_lines_cfg_f32_t *c, uint8_t mode)
{
    const char *bad = NULL;
    if (c->algorithm > LLOC_LINES_ALGO_MAX) {
        bad = "lines.algorithm";
    } else if (c->fit > LLOC_LINES_FIT_SLOPE) {
        bad = "lines.fit";
    } else if (c->dynamic_threshold > 1u) {
        bad = "lines.dynamic_threshold";
    } else if (c->refine_ends > 1u) {
        bad = "lines.refine_ends";
    } else if (c->n1 < 3u || c->n1 > LLOC_LINES_MAX_N1) {
        bad = "lines.n1";
    } else if (c->min_points < 2u || c->min_points > 1000u) {
        bad = "lines.min_points";
    } else if (c->max_skip > 100u) {
        bad = "lines.max_skip";
    } else {
        bad = prv_lines_reals(c, mode);
        if (bad == NULL) {
            bad = prv_lines_more(c, mode);
        }
    }
    return bad;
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
    prv_to_f32(&pm, &pe);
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
    prv_to_f32(&dm, &e);
    if (e >= 0) {
        return (uint32_t)(dm << (unsigned)e);
    }
    if (e <= -40) {
        return 1u;  /* 0 < f < 1 */
    }
    const uint64_t one = (uint64_t)1u << (unsigned)(-e);
    return (uint32_t)((dm + one - 1u) >> (unsigned)(-e));
}

static lloc_q18_14_t prv_mm_q14(uint32_t bits, uint8_t mode, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(prv_q(bits, 1000u, 14, mode, st), st);
}

static void prv_lines_convert(const lloc_lines_cfg_f32_t *in, uint8_t mode, lloc_lines_fx_cfg_t *c,
                              lloc_fx_stats_t *st)
{
    c->algorithm = in->algorithm;
    c->fit = in->fit;
    c->dynamic_threshold = in->dynamic_threshold;
    c->refine_ends = in->refine_ends;
    c->n1 = in->n1;
    const prv_f32_t n2f = prv_decode(in->n2_frac);
    uint32_t n2 = mode == LLOC_CFG_FX_EXACT ? prv_n2_exact(n2f, in->n1) : prv_n2_f32(n2f, in->n1);
    n2 = n2 < 2u ? 2u : n2;
    c->n2 = n2 > in->n1 ? in->n1 : n2;
    c->min_points = in->min_points;
    c->max_skip = in->max_skip;
    c->min_range_mm_q14 = prv_mm_q14(in->min_range_m, mode, st);
    c->max_range_mm_q14 = prv_ge(in->max_range_m, k_65_535, mode) ? 65535 * LLOC_Q14_ONE
                                                                   : prv_mm_q14(in->max_range_m, mode, st);
    if (c->max_range_mm_q14 <= c->min_range_mm_q14) {
        c->max_range_mm_q14 = c->min_range_mm_q14 + 1;
    }
    c->dist_thresh_mm_q14 = prv_mm_q14(in->dist_thresh_m, mode, st);
    c->dist_thresh_max_mm_q14 = prv_mm_q14(in->dist_thresh_max_m, mode, st);
    c->dist_thresh_min_mm_q14 = prv_mm_q14(in->dist_thresh_min_m, mode, st);
    c->dyn_scale_q16 = (uint32_t)prv_q(in->dyn_scale, 1u, 16, mode, st);
    c->max_gap_mm_q14 = prv_mm_q14(in->max_gap_m, mode, st);
    c->sigma_r0_mm_q14 = prv_mm_q14(in->sigma_r0_m, mode, st);
    c->sigma_r1_q30 = lloc_fx_sat32(prv_q(in->sigma_r1, 1u, 30, mode, st), st);
    c->sigma_phi_rad_q30 = lloc_fx_sat32(prv_q(in->sigma_phi_rad, 1u, 30, mode, st), st);
    c->sigma_tilt_mm_q14 = prv_mm_q14(in->sigma_tilt_m, mode, st);
    c->sigma_bias_mm_q14 = prv_mm_q14(in->sigma_bias_m, mode, st);
    c->min_length_mm_q14 = prv_mm_q14(in->min_length_m, mode, st);
}

lloc_status_t lloc_lines_fx_cfg_from_f32(const lloc_lines_cfg_f32_t *in, uint8_t mode, lloc_lines_fx_cfg_t *out,
                                         const char **bad_field)
{
    if (in == NULL || out == NULL || (mode != LLOC_CFG_FX_EXACT && mode != LLOC_CFG_FX_AS_F32)) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_lines_validate(in, mode);
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    if (bad != NULL) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;  /* every validated value fits its fixed field */
    lloc_fx_stats_reset(&st);
    lloc_lines_fx_cfg_t c;
    prv_lines_convert(in, mode, &c, &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_lines_fx_cfg_validate(&c, bad_field) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

/* ---- the odometry configuration ------------------------------------------------------------ */

static const char *prv_odom_validate(const lloc_odom_cfg_f32_t *c, uint8_t mode)
{
    const char *bad = NULL;
    if (!(prv_gt(c->wheel_diameter_m, k_0_01, mode) && prv_le(c->wheel_diameter_m, k_2, mode))) {
        bad = "odom.wheel_diameter_m";
    } else if (!(prv_gt(c->track_m, k_0_05, mode) && prv_le(c->track_m, k_5, mode))) {
        bad = "odom.track_m";
    } else if (c->ticks_per_rev < 1u || c->ticks_per_rev > (1u << 24)) {
        bad = "odom.ticks_per_rev";
    } else if (c->counter_bits != 16u && c->counter_bits != 32u) {
        bad = "odom.counter_bits";
    } else if (c->left_sign != 1 && c->left_sign != -1) {
        bad = "odom.left_sign";
    } else if (c->right_sign != 1 && c->right_sign != -1) {
        bad = "odom.right_sign";
    } else if (!prv_in_open(c->max_wheel_speed_m_s, k_0, k_20, mode)) {
        bad = "odom.max_wheel_speed_m_s";
    } else if (!prv_in(c->wheel_ratio, k_0_8, k_1_25, mode)) {
        bad = "odom.wheel_ratio";
    } else {
        /* valid */
    }
    return bad;
}

/* a validated positive binary32 value times mul, as a mantissa number */
static void prv_xf_of(lloc_fx_xf_t *r, uint32_t bits, int64_t mul)
{
    const prv_f32_t f = prv_decode(bits);
    lloc_fx_xf_from_i64(r, (int64_t)f.m * mul, -f.e);
}

#define PRV_PI_Q60 ((int64_t)3622009729038561421)  /* round(pi 2^60) */

static void prv_odom_convert(const lloc_odom_cfg_f32_t *in, lloc_odom_fx_cfg_t *c, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t pi;
    lloc_fx_xf_t d_mm;
    lloc_fx_xf_t q;
    lloc_fx_xf_t t;
    lloc_fx_xf_t base;
    lloc_fx_xf_t k;
    lloc_fx_xf_from_i64(&pi, PRV_PI_Q60, 60);
    prv_xf_of(&d_mm, in->wheel_diameter_m, 1000);
    prv_xf_of(&q, in->wheel_ratio, 1);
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
    prv_xf_of(&d_mm, in->track_m, 1000);
    lloc_fx_xf_mul(&t, &pi, &d_mm, st);
    lloc_fx_xf_from_i64(&k, 1, 0);
    lloc_fx_xf_div(&k, &k, &t, st);
    c->bam_per_mm_q32 = lloc_fx_xf_to_q(&k, 63, st);
    /* max speed, mm/s in Q32.32, exact */
    const prv_f32_t v = prv_decode(in->max_wheel_speed_m_s);
    c->max_speed_mm_s_q32 = (uint64_t)prv_round_half_up(false, (uint64_t)v.m * 1000u, v.e + 32, st);
    c->counter_bits = in->counter_bits;
    c->left_sign = in->left_sign;
    c->right_sign = in->right_sign;
}

lloc_status_t lloc_odom_fx_cfg_from_f32(const lloc_odom_cfg_f32_t *in, uint8_t mode, lloc_odom_fx_cfg_t *out,
                                        const char **bad_field)
{
    if (in == NULL || out == NULL || (mode != LLOC_CFG_FX_EXACT && mode != LLOC_CFG_FX_AS_F32)) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_odom_validate(in, mode);
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    if (bad != NULL) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_odom_fx_cfg_t c;
    prv_odom_convert(in, &c, &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_odom_fx_cfg_validate(&c, bad_field) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

void lloc_odom_fx_cfg_default(lloc_odom_fx_cfg_t *cfg)
{
    /* lloc_odom_cfg_default: 0.10f m, 0.60f m, 2048 ticks, 32 bits, +1, +1, 2.0f m/s, 1.0f */
    static const lloc_odom_cfg_f32_t k_def = {0x3DCCCCCDu, 0x3F19999Au, 2048u, 32u, 1, 1, 0x40000000u, 0x3F800000u};
    const lloc_status_t s = lloc_odom_fx_cfg_from_f32(&k_def, LLOC_CFG_FX_EXACT, cfg, NULL);
    (void)s;  /* LLOC_OK: the defaults validate (tests/unit/test_odom_fx.c) */
}

/* ---- the integrity configuration ----------------------------------------------------------- */

static const char *prv_integ_reals(const lloc_integ_cfg_f32_t *c, uint8_t mode)
{
    const int cmp_share = prv_cmp_ff(c->good_share, c->min_explained_share);
    if (!prv_in(c->min_wall_length_m, k_0_1, k_10, mode)) {
        return "integ.min_wall_length_m";
    }
    if (!prv_in(c->min_explained_share, k_0, k_1, mode)) {
        return "integ.min_explained_share";
    }
    if (!((cmp_share == 0 || cmp_share == 1) && prv_le(c->good_share, k_1, mode))) {
        return "integ.good_share";
    }
    if (c->free_space > 1u) {
        return "integ.free_space";
    }
    if (!prv_in(c->through_margin_m, k_0_01, k_5, mode)) {
        return "integ.through_margin_m";
    }
    if (!prv_in_open(c->agree_angle_rad, k_0, k_1, mode)) {
        return "integ.agree_angle_rad";
    }
    if (!prv_in(c->nis_mean_max, k_1, k_1000, mode)) {
        return "integ.nis_mean_max";
    }
    if (!prv_in(c->nis_cap, k_1, k_1e6, mode)) {
        return "integ.nis_cap";
    }
    if (c->heading_reject_count < 1u || c->heading_reject_count > 1000u) {
        return "integ.heading_reject_count";
    }
    if (!prv_in_open(c->max_sigma_xy_m, k_0, k_1000, mode)) {
        return "integ.max_sigma_xy_m";
    }
    if (!prv_in_open(c->max_sigma_theta_rad, k_0, k_3_2, mode)) {
        return "integ.max_sigma_theta_rad";
    }
    if (!prv_in_open(c->lost_sigma_xy_m, k_0, k_1000, mode)) {
        return "integ.lost_sigma_xy_m";
    }
    return NULL;
}

static const char *prv_integ_validate(const lloc_integ_cfg_f32_t *c, uint8_t mode)
{
    if (c->lost_after_ms < 100u || c->lost_after_ms > 60000u) {
        return "integ.lost_after_ms";
    }
    if (c->degraded_after_ms > c->lost_after_ms) {
        return "integ.degraded_after_ms";
    }
    if (c->good_after_scans < 1u || c->good_after_scans > 100u) {
        return "integ.good_after_scans";
    }
    if (c->min_wall_segments < 1u || c->min_wall_segments > 16u) {
        return "integ.min_wall_segments";
    }
    return prv_integ_reals(c, mode);
}

/* floor((1000 x)^2 2^24) of a validated x > 0, saturated at UINT64_MAX */
static uint64_t prv_var_q24(uint32_t bits)
{
    const prv_f32_t f = prv_decode(bits);
    const uint64_t a = (uint64_t)f.m * 1000u;  /* < 2^34 */
    const lloc_fx_i128_t sq = lloc_fx_u128_mul_u64(a, a);  /* value sq 2^(2e), < 2^68 */
    const int32_t s = 2 * f.e + 24;
    lloc_fx_i128_t v;
    if (s >= 0) {
        if (s >= 60) {
            return UINT64_MAX;
        }
        v = lloc_fx_u128_shl(sq, (unsigned)s);
    } else {
        v = lloc_fx_u128_shr(sq, (unsigned)(-s));
    }
    return v.hi != 0u ? UINT64_MAX : v.lo;
}

static void prv_integ_convert(const lloc_integ_cfg_f32_t *in, lloc_integ_fx_cfg_t *c, lloc_fx_stats_t *st)
{
    c->lost_after_ms = in->lost_after_ms;
    c->degraded_after_ms = in->degraded_after_ms;
    c->good_after_scans = in->good_after_scans;
    c->min_wall_segments = in->min_wall_segments;
    c->min_wall_length_mm_q14 = prv_mm_q14(in->min_wall_length_m, LLOC_CFG_FX_EXACT, st);
    c->min_explained_share_q30 = lloc_fx_sat32(prv_q(in->min_explained_share, 1u, 30, LLOC_CFG_FX_EXACT, st), st);
    c->good_share_q30 = lloc_fx_sat32(prv_q(in->good_share, 1u, 30, LLOC_CFG_FX_EXACT, st), st);
    c->free_space = in->free_space;
    c->through_margin_mm_q14 = prv_mm_q14(in->through_margin_m, LLOC_CFG_FX_EXACT, st);
    /* rad -> BAM32: x 2^31 / pi */
    lloc_fx_xf_t a;
    lloc_fx_xf_t pi;
    lloc_fx_xf_t k;
    prv_xf_of(&a, in->agree_angle_rad, 1);
    lloc_fx_xf_from_i64(&pi, PRV_PI_Q60, 60);
    lloc_fx_xf_from_i64(&k, 1, -31);
    lloc_fx_xf_div(&k, &k, &pi, st);
    lloc_fx_xf_mul(&a, &a, &k, st);
    c->agree_angle_bam32 = lloc_fx_sat32(lloc_fx_xf_to_q(&a, 0, st), st);
    /* a positive value below one unit of its format is the smallest positive one, not 0 (which
     * the validation refuses where the real one is accepted) */
    c->agree_angle_bam32 = c->agree_angle_bam32 < 1 ? 1 : c->agree_angle_bam32;
    c->nis_mean_max_q24 = prv_q(in->nis_mean_max, 1u, 24, LLOC_CFG_FX_EXACT, st);
    c->nis_cap_q24 = prv_q(in->nis_cap, 1u, 24, LLOC_CFG_FX_EXACT, st);
    c->heading_reject_count = in->heading_reject_count;
    c->max_var_xy_mm2_q24 = prv_var_q24(in->max_sigma_xy_m);
    const uint64_t vt = prv_var_q24(in->max_sigma_theta_rad);
    c->max_var_theta_mrad2_q24 = vt > (uint64_t)LLOC_FX_I64_MAX ? LLOC_FX_I64_MAX : (int64_t)vt;
    c->lost_sigma_xy_mm_q14 = prv_q(in->lost_sigma_xy_m, 1000u, 14, LLOC_CFG_FX_EXACT, st);
    c->max_var_xy_mm2_q24 = c->max_var_xy_mm2_q24 < 1u ? 1u : c->max_var_xy_mm2_q24;
    c->max_var_theta_mrad2_q24 = c->max_var_theta_mrad2_q24 < 1 ? 1 : c->max_var_theta_mrad2_q24;
    c->lost_sigma_xy_mm_q14 = c->lost_sigma_xy_mm_q14 < 1 ? 1 : c->lost_sigma_xy_mm_q14;
}

lloc_status_t lloc_integ_fx_cfg_from_f32(const lloc_integ_cfg_f32_t *in, uint8_t mode, lloc_integ_fx_cfg_t *out,
                                         const char **bad_field)
{
    if (in == NULL || out == NULL || (mode != LLOC_CFG_FX_EXACT && mode != LLOC_CFG_FX_AS_F32)) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_integ_validate(in, mode);
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    if (bad != NULL) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_integ_fx_cfg_t c;
    prv_integ_convert(in, &c, &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_integ_fx_cfg_validate(&c, bad_field) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

void lloc_integ_fx_cfg_default(lloc_integ_fx_cfg_t *cfg)
{
    /* lloc_integ_cfg_default: 1000 ms, 300 ms, 3, 1, 0.5f, 0.3f, 0.6f, 1, 0.2f, 0.17f, 8, 50, 5,
     * 0.5f, 0.35f, 10 */
    static const lloc_integ_cfg_f32_t k_def = {1000u,       300u,        3u, 1u,          0x3F000000u, 0x3E99999Au,
                                               0x3F19999Au, 1u,          0x3E4CCCCDu, 0x3E2E147Bu, 0x41000000u,
                                               0x42480000u, 5u,          0x3F000000u, 0x3EB33333u, 0x41200000u};
    const lloc_status_t s = lloc_integ_fx_cfg_from_f32(&k_def, LLOC_CFG_FX_EXACT, cfg, NULL);
    (void)s;  /* LLOC_OK: the defaults validate (tests/unit/test_integrity_fx.c) */
}

/* ---- the whole localizer configuration ------------------------------------------------------ */

static uint32_t prv_rb(const lloc_real_t *v) { return lloc_fx_f32_bits_of_real(v); }

/* lloc_ekf_cfg_validate on the binary32 values */
static bool prv_ekf_valid(const lloc_ekf_cfg_t *c, uint8_t mode)
{
    return (c->predict_mode == LLOC_PREDICT_EULER || c->predict_mode == LLOC_PREDICT_MIDPOINT) &&
           prv_in(prv_rb(&c->input_noise_delta), k_0, k_1, mode) && prv_in(prv_rb(&c->q_floor_xy_m2_s), k_0, k_1, mode) &&
           prv_in(prv_rb(&c->q_floor_theta_rad2_s), k_0, k_1, mode) &&
           prv_in_open(prv_rb(&c->heading_var_rad2), k_0, k_10, mode) &&
           prv_in(prv_rb(&c->gate_prob), k_0_5, k_0_99999, mode) &&
           prv_in_open(prv_rb(&c->init_sigma_xy_m), k_0, k_100, mode) &&
           prv_in_open(prv_rb(&c->init_sigma_theta_rad), k_0, k_4, mode) &&
           (c->odo_model == LLOC_ODO_PAPER || c->odo_model == LLOC_ODO_DISTANCE) &&
           prv_in(prv_rb(&c->wheel_var_m2_per_m), k_0, k_0_1, mode) &&
           prv_in(prv_rb(&c->turn_var_rad2_per_rad), k_0, k_0_1, mode) &&
           prv_in(prv_rb(&c->wheel_scale_sigma), k_0, k_0_2, mode) && prv_in(prv_rb(&c->track_sigma), k_0, k_0_2, mode) &&
           (c->map_model == LLOC_MAP_ERR_NOISE || c->map_model == LLOC_MAP_ERR_CONSIDER) &&
           prv_in(prv_rb(&c->lrf_bias_sigma_m), k_0, k_1, mode);
}

/* lloc_ekf_fx_cfg_from_real (ekf_fx_real.c: double arithmetic in both builds) */
static PRV_NOINLINE lloc_status_t prv_ekf(const lloc_ekf_cfg_t *in, uint8_t mode, lloc_ekf_fx_cfg_t *out)
{
    if (!prv_ekf_valid(in, mode)) {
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

/* lloc_match_cfg_validate on the binary32 values */
static bool prv_match_valid(const lloc_match_cfg_t *c, uint8_t mode)
{
    return prv_in_open(prv_rb(&c->overlap_t_m), k_0, k_20, mode) && prv_in(prv_rb(&c->overlap_sigmas), k_0, k_10, mode) &&
           prv_in_open(prv_rb(&c->overlap_margin_m), k_0, k_20, mode) &&
           prv_in_open(prv_rb(&c->t_rho_m2), k_0, k_100, mode) && prv_in_open(prv_rb(&c->t_psi_rad2), k_0, k_2_4674, mode) &&
           c->use_mahalanobis <= 1u && prv_in(prv_rb(&c->mahal_prob), k_0_5, k_0_99999, mode) &&
           prv_in_open(prv_rb(&c->ambiguity_ratio), k_0, k_1, mode);
}

/* 4294967296.0 / 6.283185307179586476925 as the double build holds it: 0x41C45F306DC9C883 */
#define PRV_BAM_PER_RAD_M ((uint64_t)0x145F306DC9C883u)
#define PRV_BAM_PER_RAD_E (-23)

/* lloc_match_fx_cfg_from_real (map_fx_real.c): lengths in lloc_real_t, the rest in double */
static PRV_NOINLINE lloc_status_t prv_match(const lloc_match_cfg_t *in, uint8_t mode, lloc_match_fx_cfg_t *out)
{
    if (!prv_match_valid(in, mode)) {
        return LLOC_ERR_RANGE;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_match_fx_cfg_t c;
    c.overlap_t_mm_q14 = lloc_fx_sat32(lloc_fx_q_from_f32_as(prv_rb(&in->overlap_t_m), 1000u, 14, mode, &st), &st);
    c.t_rho_mm2_q28 = (uint64_t)lloc_wire_fx_priv_llround(prv_rb(&in->t_rho_m2), 1000000u, 28);
    c.t_psi_bam2 = (uint64_t)lloc_wire_fx_priv_llround_mul2(prv_rb(&in->t_psi_rad2), PRV_BAM_PER_RAD_M, PRV_BAM_PER_RAD_E);
    c.use_mahalanobis = in->use_mahalanobis;
    if (lloc_fx_chi2_quantile_q24(2u, prv_rb(&in->mahal_prob), mode, &c.chi2_q24) != LLOC_OK) {
        return LLOC_ERR_RANGE;  /* not reached: mahal_prob validated */
    }
    c.ambiguity_ratio_q30 = (lloc_q2_30_t)lloc_wire_fx_priv_llround(prv_rb(&in->ambiguity_ratio), 1u, 30);
    c.overlap_sigmas_q16 = (uint32_t)lloc_wire_fx_priv_llround(prv_rb(&in->overlap_sigmas), 1u, 16);
    c.overlap_margin_mm_q14 = lloc_fx_sat32(lloc_fx_q_from_f32_as(prv_rb(&in->overlap_margin_m), 1000u, 14, mode, &st), &st);
    if (lloc_fx_stats_status(&st) != LLOC_OK || lloc_match_fx_cfg_validate(&c, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    *out = c;
    return LLOC_OK;
}

static void prv_lines_bits(const lloc_lines_cfg_t *in, lloc_lines_cfg_f32_t *f)
{
    (void)memset(f, 0, sizeof *f);
    f->algorithm = in->algorithm;
    f->fit = in->fit;
    f->dynamic_threshold = in->dynamic_threshold;
    f->refine_ends = in->refine_ends;
    f->deskew = in->deskew;
    f->n_sweeps = in->n_sweeps;
    f->n1 = in->n1;
    f->min_points = in->min_points;
    f->max_skip = in->max_skip;
    f->n2_frac = prv_rb(&in->n2_frac);
    f->min_range_m = prv_rb(&in->min_range_m);
    f->max_range_m = prv_rb(&in->max_range_m);
    f->dist_thresh_m = prv_rb(&in->dist_thresh_m);
    f->dist_thresh_max_m = prv_rb(&in->dist_thresh_max_m);
    f->dyn_scale = prv_rb(&in->dyn_scale);
    f->dist_thresh_min_m = prv_rb(&in->dist_thresh_min_m);
    f->max_gap_m = prv_rb(&in->max_gap_m);
    f->sigma_r0_m = prv_rb(&in->sigma_r0_m);
    f->sigma_r1 = prv_rb(&in->sigma_r1);
    f->sigma_phi_rad = prv_rb(&in->sigma_phi_rad);
    f->sigma_tilt_m = prv_rb(&in->sigma_tilt_m);
    f->sigma_bias_m = prv_rb(&in->sigma_bias_m);
    f->min_length_m = prv_rb(&in->min_length_m);
    f->sweep_s = prv_rb(&in->sweep_s);
    f->fov_share = prv_rb(&in->fov_share);
}

static void prv_odom_bits(const lloc_odom_cfg_t *in, lloc_odom_cfg_f32_t *f)
{
    (void)memset(f, 0, sizeof *f);
    f->wheel_diameter_m = prv_rb(&in->wheel_diameter_m);
    f->track_m = prv_rb(&in->track_m);
    f->ticks_per_rev = in->ticks_per_rev;
    f->counter_bits = in->counter_bits;
    f->left_sign = in->left_sign;
    f->right_sign = in->right_sign;
    f->max_wheel_speed_m_s = prv_rb(&in->max_wheel_speed_m_s);
    f->wheel_ratio = prv_rb(&in->wheel_ratio);
}

static void prv_integ_bits(const lloc_integ_cfg_t *in, lloc_integ_cfg_f32_t *f)
{
    (void)memset(f, 0, sizeof *f);
    f->lost_after_ms = in->lost_after_ms;
    f->degraded_after_ms = in->degraded_after_ms;
    f->good_after_scans = in->good_after_scans;
    f->min_wall_segments = in->min_wall_segments;
    f->min_wall_length_m = prv_rb(&in->min_wall_length_m);
    f->min_explained_share = prv_rb(&in->min_explained_share);
    f->good_share = prv_rb(&in->good_share);
    f->free_space = in->free_space;
    f->through_margin_m = prv_rb(&in->through_margin_m);
    f->agree_angle_rad = prv_rb(&in->agree_angle_rad);
    f->nis_mean_max = prv_rb(&in->nis_mean_max);
    f->nis_cap = prv_rb(&in->nis_cap);
    f->heading_reject_count = in->heading_reject_count;
    f->max_sigma_xy_m = prv_rb(&in->max_sigma_xy_m);
    f->max_sigma_theta_rad = prv_rb(&in->max_sigma_theta_rad);
    f->lost_sigma_xy_m = prv_rb(&in->lost_sigma_xy_m);
}

/* the localizer's own fields (localizer_fx_real.c) */
static PRV_NOINLINE const char *prv_loc_own(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *c)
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

static PRV_NOINLINE lloc_status_t prv_lines_conv(const lloc_lines_cfg_t *in, uint8_t mode, lloc_lines_fx_cfg_t *out)
{
    lloc_lines_cfg_f32_t lf;
    prv_lines_bits(in, &lf);
    return lloc_lines_fx_cfg_from_f32(&lf, mode, out, NULL);
}

static PRV_NOINLINE lloc_status_t prv_odom_conv(const lloc_odom_cfg_t *in, uint8_t mode, lloc_odom_fx_cfg_t *out,
                                                const char **bad)
{
    lloc_odom_cfg_f32_t of;
    prv_odom_bits(in, &of);
    return lloc_odom_fx_cfg_from_f32(&of, mode, out, bad);
}

static PRV_NOINLINE lloc_status_t prv_integ_conv(const lloc_integ_cfg_t *in, uint8_t mode, lloc_integ_fx_cfg_t *out,
                                                 const char **bad)
{
    lloc_integ_cfg_f32_t itf;
    prv_integ_bits(in, &itf);
    return lloc_integ_fx_cfg_from_f32(&itf, mode, out, bad);
}

lloc_status_t lloc_loc_fx_cfg_from_f32(const lloc_config_t *in, uint8_t mode, lloc_loc_fx_cfg_t *out,
                                       const char **bad_field)
{
    if (in == NULL || out == NULL || (mode != LLOC_CFG_FX_EXACT && mode != LLOC_CFG_FX_AS_F32)) {
        return LLOC_ERR_ARG;
    }
    lloc_loc_fx_cfg_t c;
    (void)memset(&c, 0, sizeof c);
    const char *bad = NULL;
    lloc_status_t st = LLOC_OK;
    if (prv_lines_conv(&in->lines, mode, &c.lines) != LLOC_OK) {
        bad = "lines";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && prv_match(&in->match, mode, &c.match) != LLOC_OK) {
        bad = "match";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK && prv_ekf(&in->ekf, mode, &c.ekf) != LLOC_OK) {
        bad = "ekf";
        st = LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK) {
        st = prv_odom_conv(&in->odom, mode, &c.odom, &bad);
    }
    if (st == LLOC_OK) {
        st = prv_integ_conv(&in->integ, mode, &c.integ, &bad);
    }
    if (st == LLOC_OK) {
        bad = prv_loc_own(in, mode, &c);
        st = bad != NULL ? LLOC_ERR_RANGE : LLOC_OK;
    }
    if (st == LLOC_OK) {
        st = lloc_loc_fx_cfg_validate(&c, &bad);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    if (st == LLOC_OK) {
        *out = c;
    }
    return st;
}
