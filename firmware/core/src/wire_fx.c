/* binary32 in and out of the fixed image with integers only (wire_fx.h): telemetry, commands, the
 * map, and the emulation of the host conversions' binary32/binary64 roundings. Why and what each
 * one matches: docs/fixed-point-misc.md, "The app's conversions". */
#include "lineloc/wire_fx.h"

#include <string.h>

#include "wire_fx_priv.h"

/* LLOC_FX_NOINLINE (fixed.h) in this file: kept out of line where inlining would put sibling
 * frames on one chain (the F103's stack, docs/app.md "Static stack"); no effect on a result. */

/* ---- numbers as sign, integer significand and binary exponent -------------------------------- */

typedef lloc_fx_i128_t prv_u128_t;  /* used unsigned here */

/* the rounding of a build: p significand bits, quantum not below 2^emin, values from 2^emax Inf */
typedef struct {
    unsigned p;
    int32_t emin;
    int32_t emax;
} prv_rfmt_t;

static const prv_rfmt_t k_f32 = {24u, -149, 128};
static const prv_rfmt_t k_f64 = {53u, -1074, 1024};

static const prv_rfmt_t *prv_fmt(uint8_t mode)
{
    return mode == LLOC_CFG_FX_AS_F32 ? &k_f32 : &k_f64;
}

lloc_wire_fx_priv_f32_t lloc_wire_fx_priv_decode(uint32_t bits)
{
    lloc_wire_fx_priv_f32_t f;
    const uint32_t ex = (bits >> 23) & 0xFFu;
    const uint32_t fr = bits & 0x7FFFFFu;
    f.neg = (bits >> 31) != 0u;
    f.m = 0u;
    f.e = 0;
    if (ex == 0xFFu) {
        f.cls = fr != 0u ? LLOC_WIRE_FX_PRIV_NAN : LLOC_WIRE_FX_PRIV_INF;
    } else if (ex == 0u) {
        f.m = fr;  /* subnormal: 0.fr 2^-126 = fr 2^-149 */
        f.e = -149;
        f.cls = fr != 0u ? LLOC_WIRE_FX_PRIV_FIN : LLOC_WIRE_FX_PRIV_ZERO;
    } else {
        f.m = fr | 0x800000u;
        f.e = (int32_t)ex - 150;
        f.cls = LLOC_WIRE_FX_PRIV_FIN;
    }
    return f;
}

static prv_u128_t prv_u(uint64_t v) { return lloc_fx_i128_from_u64(v); }

/* the part of m below bit k (1 <= k <= 128) against half its unit, 2^(k-1): *half when bit k-1 is
 * set, *rest when any bit below k-1 is (m's low k bits moved to the top of the 128 by one shift).
 * Inline: out of line its frame put the image's deepest stack chain (the configuration's
 * conversion at a live parameter set, through prv_floor_half and lloc_wire_fx_priv_to_u64) at
 * 1,820 B; no effect on a result. */
LLOC_FX_ALWAYS_INLINE void prv_below(prv_u128_t m, unsigned k, bool *half, bool *rest)
{
    const prv_u128_t t = lloc_fx_u128_shl(m, 128u - k);
    *half = (t.hi >> 63u) != 0u;
    *rest = (t.hi << 1u) != 0u || t.lo != 0u;
}

/*
 * m 2^e, plus a part below m's last bit when sticky (then m must have at least p + 2 bits), rounded
 * to fmt: to nearest, ties to even, quantum >= 2^emin. The result is m 2^e again (m <= 2^p).
 */
static void prv_rn(prv_u128_t *m, int32_t *e, bool sticky, const prv_rfmt_t *fmt)
{
    const unsigned bl = lloc_fx_u128_bitlen(*m);
    if (bl == 0u) {
        return;
    }
    int32_t sh = (int32_t)bl - (int32_t)fmt->p;
    if (*e + sh < fmt->emin) {
        sh = fmt->emin - *e;
    }
    if (sh <= 0) {
        return;  /* exact (a sticky part always comes with two spare bits: sh >= 2) */
    }
    if ((unsigned)sh > bl) {
        *m = prv_u(0u);  /* below half the quantum */
        *e += sh;
        return;
    }
    /* the dropped part against half the quantum, from m's bits (prv_below): above half when bit
     * sh-1 is set and any bit below it, half when only bit sh-1 */
    bool half_bit;
    bool below;
    prv_below(*m, (unsigned)sh, &half_bit, &below);
    const prv_u128_t q = lloc_fx_u128_shr(*m, (unsigned)sh);
    const bool up = half_bit && (below || sticky || (q.lo & 1u) != 0u);
    *m = up ? lloc_fx_i128_add(q, prv_u(1u)) : q;
    *e += sh;
}

/* m 2^e of the format beyond its largest finite value (Inf after the rounding) */
static bool prv_is_inf(prv_u128_t m, int32_t e, const prv_rfmt_t *fmt)
{
    const unsigned bl = lloc_fx_u128_bitlen(m);
    return bl != 0u && (int32_t)bl + e > fmt->emax;
}

/* a rounded binary32 value +-m 2^e (m <= 2^24: what prv_rn gives at k_f32, one word) as its bit
 * pattern; 0 is +0 */
static uint32_t prv_pack_f32(bool neg, uint64_t m, int32_t e)
{
    if (m == 0u) {
        return 0u;
    }
    const uint32_t sign = neg ? 0x80000000u : 0u;
    int32_t bl = (int32_t)lloc_fx_u64_bitlen(m);
    if (bl > 24) {
        m >>= (unsigned)(bl - 24);  /* 2^24 after a carry: exact */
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
        return sign | (uint32_t)m;  /* subnormal */
    }
    const int32_t biased = e + 150;
    if (biased >= 255) {
        return sign | 0x7F800000u;
    }
    return sign | ((uint32_t)biased << 23) | ((uint32_t)m & 0x7FFFFFu);
}

void lloc_wire_fx_priv_rn_f32(uint64_t *m, int32_t *e)
{
    prv_u128_t q = prv_u(*m);
    prv_rn(&q, e, false, &k_f32);
    *m = q.lo;  /* <= 2^24 */
}

uint32_t lloc_wire_fx_priv_pack_f32(bool neg, uint64_t m, int32_t e) { return prv_pack_f32(neg, m, e); }

/* num / den 2^ex correctly rounded to binary32 (num < 2^64, 0 < den < 2^32): a quotient of at least
 * 27 bits and the remainder as sticky. num 2^s has 27 + bitlen(den) <= 59 bits when s > 0 (num
 * itself when s = 0): one division of 64 by 32 bits, exact */
static uint32_t prv_f32_ratio(bool neg, uint64_t num, uint32_t den, int32_t ex)
{
    if (num == 0u) {
        return 0u;
    }
    const int32_t s0 = 27 + (int32_t)lloc_fx_u64_bitlen(den) - (int32_t)lloc_fx_u64_bitlen(num);
    const unsigned s = s0 > 0 ? (unsigned)s0 : 0u;
    const uint64_t n = num << s;
    const uint64_t qw = lloc_fx_udiv64_u32(n, den);
    prv_u128_t q = prv_u(qw);
    int32_t e = ex - (int32_t)s;
    prv_rn(&q, &e, qw * den != n, &k_f32);  /* qw den <= n: no wrap */
    return prv_pack_f32(neg, q.lo, e);  /* q <= 2^24 */
}

static uint64_t prv_mag(int64_t v)
{
    return v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
}

bool lloc_wire_fx_priv_to_u64(prv_u128_t m, int32_t e, uint8_t rnd, uint64_t *out)
{
    *out = UINT64_MAX;
    const unsigned bl = lloc_fx_u128_bitlen(m);
    if (bl == 0u) {
        *out = 0u;
        return true;
    }
    if (e >= 0) {
        if ((int32_t)bl + e > 64) {
            return false;
        }
        *out = lloc_fx_u128_shl(m, (unsigned)e).lo;
        return true;
    }
    const unsigned k = (unsigned)(-e);
    if (k > 127u) {
        *out = 0u;
        return true;
    }
    /* floor(m 2^-k) and the part below, rem = m mod 2^k, against half the unit 2^(k-1) from m's
     * bits (floor((m + add) / 2^k) with add < 2^k is the floor plus one when rem + add >= 2^k):
     * halves up when rem >= 2^(k-1), halves down when rem > 2^(k-1), the ceiling when rem > 0 */
    const prv_u128_t q = lloc_fx_u128_shr(m, k);
    bool half_bit;
    bool below;
    prv_below(m, k, &half_bit, &below);
    bool up = false;
    if (rnd == LLOC_WIRE_FX_PRIV_HALF_UP) {
        up = half_bit;
    } else if (rnd == LLOC_WIRE_FX_PRIV_HALF_DOWN) {
        up = half_bit && below;
    } else if (rnd == LLOC_WIRE_FX_PRIV_CEIL) {
        up = half_bit || below;
    } else {
        /* floor: never up */
    }
    if (q.hi != 0u || (up && q.lo == UINT64_MAX)) {
        return false;
    }
    *out = q.lo + (up ? 1u : 0u);
    return true;
}

/* ---- out ------------------------------------------------------------------------------------ */

uint32_t lloc_fx_f32_bits_from_q(int64_t v, int frac)
{
    /* |frac| beyond 400 puts every int64 beyond FLT_MAX or below the subnormals anyway */
    const int32_t f = frac > 400 ? 400 : (frac < -400 ? -400 : (int32_t)frac);
    return prv_f32_ratio(v < 0, prv_mag(v), 1u, -f);
}

uint32_t lloc_fx_f32_bits_m_from_mm_q14(int64_t v_mm_q14)
{
    return prv_f32_ratio(v_mm_q14 < 0, prv_mag(v_mm_q14), 1000u, -14);
}

uint32_t lloc_fx_f32_bits_from_q40_24_milli(lloc_q40_24_t v)
{
    return prv_f32_ratio(v < 0, prv_mag(v), 1000000u, -24);
}

/* pi in Q126 as two words: floor(pi 2^62), the next 64 bits */
#define PRV_PI_HI 0xC90FDAA22168C234u
#define PRV_PI_LO 0xC4C6628B80DC1CD1u

uint32_t lloc_fx_f32_bits_rad_from_bam32(lloc_bam32_t a)
{
    if (a == 0) {
        return 0u;
    }
    /* -2^31 is +pi: the same magnitude, positive */
    const bool neg = a < 0 && a != LLOC_BAM32_MIN;
    const uint64_t u = prv_mag((int64_t)a);
    /* u pi 2^94 = u PI_HI 2^32 + u PI_LO 2^-32, truncated to within 2 units: the exact value is
     * above it (pi is irrational), hence the sticky bit */
    prv_u128_t m = lloc_fx_u128_shl(lloc_fx_u128_mul_u64(u, PRV_PI_HI), 32u);
    m = lloc_fx_i128_add(m, prv_u(lloc_fx_u128_shr(lloc_fx_u128_mul_u64(u, PRV_PI_LO), 32u).lo));
    int32_t e = -94 - 31;
    prv_rn(&m, &e, true, &k_f32);
    return prv_pack_f32(neg, m.lo, e);  /* m <= 2^24 */
}

/* the binary32 value with these bits as lloc_real_t (exact in both builds) */
static lloc_real_t prv_real(uint32_t bits)
{
    float f;
    (void)memcpy(&f, &bits, sizeof f);
    return (lloc_real_t)f;
}

static lloc_real_t prv_m(int64_t v_mm_q14) { return prv_real(lloc_fx_f32_bits_m_from_mm_q14(v_mm_q14)); }

static lloc_real_t prv_rad(lloc_bam32_t a) { return prv_real(lloc_fx_f32_bits_rad_from_bam32(a)); }

void lloc_fx_pose_cov_to_real_f32(const lloc_fx_pose_t *pose, const lloc_q40_24_t P[3][3], lloc_pose_t *out,
                                  lloc_real_t out_P[3][3])
{
    out->x_m = prv_m(pose->x_mm_q14);
    out->y_m = prv_m(pose->y_mm_q14);
    out->theta_rad = prv_rad(pose->theta_bam32);
    for (unsigned i = 0u; i < 9u; ++i) {
        out_P[i / 3u][i % 3u] = prv_real(lloc_fx_f32_bits_from_q40_24_milli(P[i / 3u][i % 3u]));
    }
}

void lloc_fx_segment_to_real_f32(const lloc_fx_segment_t *in, lloc_segment_t *out)
{
    out->p1.x_m = prv_m(in->p1.x_mm_q14);
    out->p1.y_m = prv_m(in->p1.y_mm_q14);
    out->p2.x_m = prv_m(in->p2.x_mm_q14);
    out->p2.y_m = prv_m(in->p2.y_mm_q14);
    out->line.angle_rad = prv_rad(in->psi_bam32);
    out->line.dist_m = prv_m(in->rho_mm_q14);
    out->line.cov.aa = prv_real(lloc_fx_f32_bits_from_q(in->cov_psi2_q50, 50));
    out->line.cov.ab = prv_real(prv_f32_ratio(in->cov_psi_rho_q40 < 0, prv_mag(in->cov_psi_rho_q40), 1000u, -40));
    out->line.cov.bb = prv_real(prv_f32_ratio(in->cov_rho2_q28 < 0, prv_mag(in->cov_rho2_q28), 1000000u, -28));
    out->threshold_m = prv_m(in->threshold_mm_q14);
    out->n_points = in->n_points;
    out->first_beam = in->first_beam;
    out->last_beam = in->last_beam;
}

#define PRV_2P63 ((uint64_t)1u << 63)

int64_t lloc_wire_fx_priv_to_i64(prv_u128_t m, int32_t e, bool neg, uint8_t rnd, lloc_fx_stats_t *st)
{
    uint64_t u;
    const bool ok = lloc_wire_fx_priv_to_u64(m, e, rnd, &u);
    if (neg && ok && u <= PRV_2P63) {
        return u == PRV_2P63 ? LLOC_FX_I64_MIN : -(int64_t)u;
    }
    if (!neg && ok && u < PRV_2P63) {
        return (int64_t)u;
    }
    st->n_overflow++;
    return neg ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
}

/* ---- in: the host conversions' arithmetic, emulated ---------------------------------------- */

/*
 * floor(v + 0.5) of v = +-t 2^ev (t < 2^54), v + 0.5 rounded to fmt, as lloc_fx_q_from_real ends:
 * >= 2^63 gives INT64_MAX, < -2^63 INT64_MIN, both counted.
 */
static int64_t prv_floor_half(bool neg, prv_u128_t t, int32_t ev, const prv_rfmt_t *fmt, lloc_fx_stats_t *st)
{
    const unsigned bl = lloc_fx_u128_bitlen(t);
    if (bl == 0u) {
        return 0;
    }
    if ((int32_t)bl + ev > 64) {
        st->n_overflow++;
        return neg ? LLOC_FX_I64_MIN : LLOC_FX_I64_MAX;
    }
    if ((int32_t)bl + ev < -60) {
        return 0;  /* |v| < 2^-60: v + 0.5 rounds to 0.5 in both formats */
    }
    const int32_t g = ev < -1 ? ev : -1;
    prv_u128_t a = lloc_fx_u128_shl(t, (unsigned)(ev - g));
    const prv_u128_t h = lloc_fx_u128_shl(prv_u(1u), (unsigned)(-1 - g));
    bool rneg = false;
    if (!neg) {
        a = lloc_fx_i128_add(a, h);
    } else if (lloc_fx_u128_cmp(a, h) >= 0) {
        a = lloc_fx_i128_sub(a, h);
        rneg = true;
    } else {
        a = lloc_fx_i128_sub(h, a);
    }
    int32_t e = g;
    prv_rn(&a, &e, false, fmt);
    if (lloc_fx_i128_is_zero(a)) {
        return 0;
    }
    /* floor(w): the magnitude's floor for w >= 0, its ceiling for w < 0 */
    return lloc_wire_fx_priv_to_i64(a, e, rneg, rneg ? LLOC_WIRE_FX_PRIV_CEIL : LLOC_WIRE_FX_PRIV_FLOOR, st);
}

int64_t lloc_fx_q_from_f32_as(uint32_t bits, uint32_t mul, int frac, uint8_t mode, lloc_fx_stats_t *st)
{
    const prv_rfmt_t *fmt = prv_fmt(mode);
    const lloc_wire_fx_priv_f32_t x = lloc_wire_fx_priv_decode(bits);
    if (x.cls == LLOC_WIRE_FX_PRIV_NAN || x.cls == LLOC_WIRE_FX_PRIV_INF) {
        st->n_overflow++;
        return 0;
    }
    prv_u128_t t = lloc_fx_u128_mul_u64(x.m, mul);
    int32_t e = x.e;
    prv_rn(&t, &e, false, fmt);
    if (prv_is_inf(t, e, fmt)) {
        st->n_overflow++;  /* x * mul is Inf: lloc_fx_q_from_real's non-finite case */
        return 0;
    }
    /* |frac| beyond 400 moves every value beyond int64 or below 2^-60 anyway */
    const int32_t f = frac > 400 ? 400 : (frac < -400 ? -400 : (int32_t)frac);
    return prv_floor_half(x.neg, t, e + f, fmt, st);
}

/* 2 pi as each build holds LLOC_TWO_PI: float 0x40C90FDB, double 0x401921FB54442D18 */
#define PRV_TWO_PI_F32_M 0xC90FDBu
#define PRV_TWO_PI_F32_E (-21)
#define PRV_TWO_PI_F64_M 0x1921FB54442D18u
#define PRV_TWO_PI_F64_E (-50)

/* turns - floor(turns) of turns = +-m 2^e (rounded to fmt): [0, 1] as m 2^e */
static LLOC_FX_NOINLINE void prv_frac_part(bool neg, prv_u128_t *m, int32_t *e, const prv_rfmt_t *fmt)
{
    if (*e >= 0 || lloc_fx_i128_is_zero(*m)) {
        *m = prv_u(0u);  /* an integer: its fraction is +0 */
        *e = 0;
        return;
    }
    const unsigned k = (unsigned)(-*e);
    const prv_u128_t ip = lloc_fx_u128_shr(*m, k);
    const prv_u128_t fr = lloc_fx_i128_sub(*m, lloc_fx_u128_shl(ip, k));
    if (!neg || lloc_fx_i128_is_zero(fr)) {
        *m = fr;  /* exact: fewer bits than m */
        return;
    }
    /* 1 - fr 2^e: when fr 2^e <= 2^-(p+1) it rounds to 1 (a tie goes to 1, the even one) */
    const int32_t frbits = (int32_t)lloc_fx_u128_bitlen(fr) + *e;  /* fr 2^e < 2^frbits */
    if (frbits <= -(int32_t)fmt->p - 1 || k > 120u) {
        *m = prv_u(1u);
        *e = 0;
        return;
    }
    prv_u128_t d = lloc_fx_i128_sub(lloc_fx_u128_shl(prv_u(1u), k), fr);
    prv_rn(&d, e, false, fmt);
    *m = d;
}

#define PRV_TWO32 ((int64_t)4294967296)

lloc_bam32_t lloc_fx_bam32_from_f32_as(uint32_t bits, uint8_t mode)
{
    const prv_rfmt_t *fmt = prv_fmt(mode);
    const lloc_wire_fx_priv_f32_t x = lloc_wire_fx_priv_decode(bits);
    if (x.cls == LLOC_WIRE_FX_PRIV_NAN || x.cls == LLOC_WIRE_FX_PRIV_INF) {
        return 0;
    }
    if (x.cls == LLOC_WIRE_FX_PRIV_ZERO) {
        return 0;
    }
    const bool f32 = mode == LLOC_CFG_FX_AS_F32;
    const uint64_t tm = f32 ? PRV_TWO_PI_F32_M : PRV_TWO_PI_F64_M;
    const int32_t te = f32 ? PRV_TWO_PI_F32_E : PRV_TWO_PI_F64_E;
    /* turns = rad / 2pi: a quotient of at least p + 3 bits and the remainder's sticky bit */
    const int32_t s = (int32_t)fmt->p + 3 + (int32_t)lloc_fx_u64_bitlen(tm) - (int32_t)lloc_fx_u64_bitlen(x.m);
    prv_u128_t rem;
    prv_u128_t q = lloc_fx_u128_div(lloc_fx_u128_shl(prv_u(x.m), (unsigned)s), prv_u(tm), &rem);
    int32_t e = x.e - s - te;
    prv_rn(&q, &e, !lloc_fx_i128_is_zero(rem), fmt);
    prv_frac_part(x.neg, &q, &e, fmt);
    lloc_fx_stats_t st;  /* turns in [0, 1]: nothing to count */
    lloc_fx_stats_reset(&st);
    int64_t u = prv_floor_half(false, q, e + 32, fmt, &st);
    if (u >= PRV_TWO32) {
        u -= PRV_TWO32;  /* a fraction that rounded up to one turn */
    }
    return lloc_fx_bam32_from_i64(u);
}

static bool prv_finite(uint32_t bits) { return (bits & 0x7F800000u) != 0x7F800000u; }

static lloc_fx_stats_t *prv_stats(lloc_fx_stats_t *fx, lloc_fx_stats_t *local)
{
    lloc_fx_stats_reset(local);
    return fx != NULL ? fx : local;
}

/* prv_mm_q14 of fixed_real.c / map_fx_real.c: sat32(lloc_fx_q_from_real(m * 1000, 14)) */
static lloc_q18_14_t prv_mm_q14(uint32_t bits, uint8_t mode, lloc_fx_stats_t *st)
{
    return lloc_fx_sat32(lloc_fx_q_from_f32_as(bits, 1000u, 14, mode, st), st);
}

static bool prv_mode_ok(uint8_t mode) { return mode == LLOC_CFG_FX_EXACT || mode == LLOC_CFG_FX_AS_F32; }

lloc_status_t lloc_fx_pose_from_f32(uint32_t x_m, uint32_t y_m, uint32_t theta_rad, uint8_t mode, lloc_fx_pose_t *out,
                                    lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_stats(fx, &local);
    if (out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_finite(x_m) || !prv_finite(y_m) || !prv_finite(theta_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    out->x_mm_q14 = prv_mm_q14(x_m, mode, st);
    out->y_mm_q14 = prv_mm_q14(y_m, mode, st);
    out->theta_bam32 = lloc_fx_bam32_from_f32_as(theta_rad, mode);
    return st->n_overflow != before ? LLOC_ERR_OVERFLOW : LLOC_OK;
}

/* ---- the set-pose command -------------------------------------------------------------------- */

/* binary32 order as integers: sign and magnitude to a signed key (IEEE 754 totalOrder on the
 * non-NaN values but for -0 = +0, which is the order of the float comparisons) */
static int32_t prv_key(uint32_t bits)
{
    const int32_t mag = (int32_t)(bits & 0x7FFFFFFFu);
    return (bits >> 31) != 0u ? -mag : mag;  /* -0 and +0 are both 0 */
}

static bool prv_is_nan(uint32_t bits) { return (bits & 0x7FFFFFFFu) > 0x7F800000u; }

int lloc_fx_f32_bits_cmp(uint32_t a, uint32_t b)
{
    if (prv_is_nan(a) || prv_is_nan(b)) {
        return LLOC_FX_F32_UNORDERED;
    }
    const int32_t ka = prv_key(a);
    const int32_t kb = prv_key(b);
    return ka < kb ? -1 : (ka > kb ? 1 : 0);
}

int lloc_wire_fx_priv_cmp(uint32_t x, uint32_t c, int cdir, uint8_t mode)
{
    int r = lloc_fx_f32_bits_cmp(x, c);
    if (r == 0 && mode == LLOC_CFG_FX_EXACT) {
        r = cdir;
    }
    return r;
}

#define PRV_F32_500 0x43FA0000u
#define PRV_F32_M500 0xC3FA0000u
#define PRV_F32_1000 0x447A0000u
#define PRV_F32_PI8 0x40490FDBu  /* 3.14159265f, above 3.14159265 */
#define PRV_F32_PI8_DIR 1

/* round((1000 x)^2 2^24) halves up of a finite x > 0; false when beyond int64 */
static bool prv_var_q24(uint32_t bits, lloc_q40_24_t *out)
{
    const lloc_wire_fx_priv_f32_t f = lloc_wire_fx_priv_decode(bits);
    const uint64_t a = (uint64_t)f.m * 1000u;  /* < 2^34 */
    uint64_t u;
    if (!lloc_wire_fx_priv_to_u64(lloc_fx_u128_mul_u64(a, a), 2 * f.e + 24, LLOC_WIRE_FX_PRIV_HALF_UP, &u) ||
        u >= PRV_2P63) {
        return false;
    }
    *out = (lloc_q40_24_t)u;
    return true;
}

static uint8_t prv_setpose_bad(const uint32_t a[LLOC_FX_SETPOSE_N], uint8_t mode, lloc_status_t *st)
{
    for (uint8_t i = 0u; i < LLOC_FX_SETPOSE_N; ++i) {
        if (!prv_finite(a[i])) {
            *st = LLOC_ERR_NONFINITE;
            return i;
        }
    }
    *st = LLOC_ERR_RANGE;
    for (uint8_t i = 0u; i < 2u; ++i) {
        if (lloc_wire_fx_priv_cmp(a[i], PRV_F32_M500, 0, mode) < 0 || lloc_wire_fx_priv_cmp(a[i], PRV_F32_500, 0, mode) > 0) {
            return i;
        }
    }
    if (lloc_wire_fx_priv_cmp(a[3], 0u, 0, mode) <= 0 || lloc_wire_fx_priv_cmp(a[3], PRV_F32_1000, 0, mode) > 0) {
        return LLOC_FX_SETPOSE_SIGMA_XY;
    }
    if (lloc_wire_fx_priv_cmp(a[4], 0u, 0, mode) <= 0 || lloc_wire_fx_priv_cmp(a[4], PRV_F32_PI8, PRV_F32_PI8_DIR, mode) > 0) {
        return LLOC_FX_SETPOSE_SIGMA_THETA;
    }
    *st = LLOC_OK;
    return LLOC_FX_SETPOSE_N;
}

lloc_status_t lloc_fx_set_pose_from_f32(const uint32_t arg[LLOC_FX_SETPOSE_N], uint8_t mode, lloc_fx_pose_t *pose,
                                        lloc_q40_24_t *var_xy_mm2, lloc_q40_24_t *var_theta_mrad2, uint8_t *bad_arg)
{
    if (arg == NULL || pose == NULL || var_xy_mm2 == NULL || var_theta_mrad2 == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    lloc_status_t st;
    uint8_t bad = prv_setpose_bad(arg, mode, &st);
    lloc_fx_pose_t p = {0, 0, 0};
    lloc_q40_24_t vxy = 0;
    lloc_q40_24_t vth = 0;
    if (st == LLOC_OK) {
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        /* the fixed core's reach: Q18.14 mm is +-131 m, not the float build's 500 m */
        p.x_mm_q14 = prv_mm_q14(arg[0], mode, &fx);
        if (fx.n_overflow != 0u) {
            bad = LLOC_FX_SETPOSE_X;
        } else {
            p.y_mm_q14 = prv_mm_q14(arg[1], mode, &fx);
            p.theta_bam32 = lloc_fx_bam32_from_f32_as(arg[2], mode);
            if (fx.n_overflow != 0u) {
                bad = LLOC_FX_SETPOSE_Y;
            } else if (!prv_var_q24(arg[3], &vxy)) {
                bad = LLOC_FX_SETPOSE_SIGMA_XY;
            } else if (!prv_var_q24(arg[4], &vth)) {
                bad = LLOC_FX_SETPOSE_SIGMA_THETA;  /* not reached: (pi rad)^2 fits */
            } else {
                bad = LLOC_FX_SETPOSE_N;
            }
        }
        st = bad == LLOC_FX_SETPOSE_N ? LLOC_OK : LLOC_ERR_RANGE;
    }
    if (st == LLOC_OK) {
        *pose = p;
        *var_xy_mm2 = vxy;
        *var_theta_mrad2 = vth;
    }
    if (bad_arg != NULL) {
        *bad_arg = bad;
    }
    return st;
}

/* ---- the camera heading ---------------------------------------------------------------------- */

lloc_status_t lloc_fx_heading_from_f32(uint32_t heading_rad, uint32_t var_rad2, uint8_t mode,
                                       lloc_bam32_t *heading_bam32, lloc_q40_24_t *var_mrad2, lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_stats(fx, &local);
    if (heading_bam32 == NULL || var_mrad2 == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_finite(heading_rad) || !prv_finite(var_rad2)) {
        return LLOC_ERR_NONFINITE;
    }
    const uint32_t before = st->n_overflow;
    *heading_bam32 = lloc_fx_bam32_from_f32_as(heading_rad, mode);
    *var_mrad2 = lloc_fx_q_from_f32_as(var_rad2, 1000000u, 24, mode, st);
    return st->n_overflow != before ? LLOC_ERR_OVERFLOW : LLOC_OK;
}

lloc_status_t lloc_loc_fx_input_from_f32(const lloc_loc_input_t *in, const lloc_fx_scan_t *scan, uint8_t mode,
                                         lloc_loc_fx_input_t *out)
{
    (void)memset(out, 0, sizeof *out);
    out->t_us = in->t_us;
    out->left_raw = in->left_raw;
    out->right_raw = in->right_raw;
    out->scan = scan;
    out->heading_t_us = in->heading_t_us;
    if (in->heading_valid == 0u) {
        return LLOC_OK;
    }
    const lloc_status_t st = lloc_fx_heading_from_f32(lloc_fx_f32_bits_of_real(&in->heading_rad),
                                                      lloc_fx_f32_bits_of_real(&in->heading_var_rad2), mode,
                                                      &out->heading_bam32, &out->heading_var_mrad2, NULL);
    out->heading_valid = st == LLOC_OK ? 1u : 0u;
    return st;
}

/* ---- the map --------------------------------------------------------------------------------- */

uint32_t lloc_fx_f32_bits_of_real(const lloc_real_t *v)
{
    _Static_assert(sizeof(lloc_real_t) == 4u || sizeof(lloc_real_t) == 8u, "lloc_real_t is binary32 or binary64");
    if (sizeof(lloc_real_t) == 4u) {
        uint32_t b;
        (void)memcpy(&b, v, sizeof b);
        return b;
    }
    uint64_t d;
    (void)memcpy(&d, v, sizeof d);
    return lloc_fx_f32_bits_from_f64_bits(d);
}

static uint32_t prv_rb(const lloc_real_t *v) { return lloc_fx_f32_bits_of_real(v); }

/* lloc_fx_q40_24_from_real: v * 1e6 in Q24 */
static lloc_q40_24_t prv_q24_milli(const lloc_real_t *v, uint8_t mode, lloc_fx_stats_t *st)
{
    return lloc_fx_q_from_f32_as(prv_rb(v), 1000000u, 24, mode, st);
}

lloc_status_t lloc_fx_mapline_from_segment_as(const lloc_segment_t *in, uint8_t mode, lloc_fx_mapline_t *out,
                                              lloc_fx_stats_t *fx)
{
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_stats(fx, &local);
    if (in == NULL || out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    const lloc_real_t *f[9] = {&in->p1.x_m,      &in->p1.y_m,        &in->p2.x_m,
                               &in->p2.y_m,      &in->line.angle_rad, &in->line.dist_m,
                               &in->line.cov.aa, &in->line.cov.ab,    &in->line.cov.bb};
    uint32_t b[9];
    for (unsigned i = 0u; i < 9u; ++i) {
        b[i] = prv_rb(f[i]);
        if (!prv_finite(b[i])) {
            return LLOC_ERR_NONFINITE;  /* lloc_segment_finite */
        }
    }
    const uint32_t before = st->n_overflow;
    out->p1.x_mm_q14 = prv_mm_q14(b[0], mode, st);
    out->p1.y_mm_q14 = prv_mm_q14(b[1], mode, st);
    out->p2.x_mm_q14 = prv_mm_q14(b[2], mode, st);
    out->p2.y_mm_q14 = prv_mm_q14(b[3], mode, st);
    out->alpha_bam32 = lloc_fx_bam32_from_f32_as(b[4], mode);
    out->r_mm_q14 = prv_mm_q14(b[5], mode, st);
    out->cov.aa = lloc_fx_q_from_f32_as(b[6], 1000000u, 24, mode, st);
    out->cov.ab = lloc_fx_q_from_f32_as(b[7], 1000000u, 24, mode, st);
    out->cov.bb = lloc_fx_q_from_f32_as(b[8], 1000000u, 24, mode, st);
    if (st->n_overflow != before) {
        return LLOC_ERR_OVERFLOW;
    }
    return lloc_map_fx_line_valid(out) ? LLOC_OK : LLOC_ERR_DEGENERATE;
}

static lloc_status_t prv_anchor(const lloc_map_t *in, uint8_t mode, lloc_fx_map_t *out, lloc_fx_stats_t *fx)
{
    const lloc_pose_t *p = &in->anchor.pose;
    lloc_status_t s = lloc_fx_pose_from_f32(prv_rb(&p->x_m), prv_rb(&p->y_m), prv_rb(&p->theta_rad), mode,
                                            &out->anchor_pose, fx);
    if (s != LLOC_OK) {
        return s;
    }
    for (unsigned i = 0u; i < 3u; ++i) {
        for (unsigned j = 0u; j < 3u; ++j) {
            if (!prv_finite(prv_rb(&in->anchor.P[i][j]))) {
                return LLOC_ERR_NONFINITE;
            }
        }
    }
    lloc_fx_stats_t local;
    lloc_fx_stats_t *st = prv_stats(fx, &local);
    const uint32_t before = st->n_overflow;
    for (unsigned i = 0u; i < 3u; ++i) {
        for (unsigned j = 0u; j < 3u; ++j) {
            out->anchor_P[i][j] = prv_q24_milli(&in->anchor.P[i][j], mode, st);
        }
    }
    return st->n_overflow != before ? LLOC_ERR_OVERFLOW : LLOC_OK;
}

lloc_status_t lloc_map_fx_from_map_as(const lloc_map_t *in, uint8_t mode, lloc_fx_map_t *out, lloc_fx_stats_t *fx)
{
    if (in == NULL || out == NULL || !prv_mode_ok(mode)) {
        return LLOC_ERR_ARG;
    }
    lloc_map_fx_init(out);
    lloc_status_t s = LLOC_OK;
    if (in->n > LLOC_CFG_MAP_STORE_LINES) {
        s = LLOC_ERR_FULL;
    }
    const lloc_segment_t *lines = lloc_map_lines(in);
    for (uint16_t i = 0u; s == LLOC_OK && i < in->n; ++i) {
        s = lloc_fx_mapline_from_segment_as(&lines[i], mode, &out->store[i], fx);
    }
    if (s == LLOC_OK && in->anchor.on != 0u) {
        s = prv_anchor(in, mode, out, fx);
        out->anchor_on = 1u;
    }
    if (s != LLOC_OK) {
        lloc_map_fx_init(out);
        return s;
    }
    out->n = in->n;
    return LLOC_OK;
}

/* ---- the chi-square quantiles ---------------------------------------------------------------- */

#define PRV_LN2_Q62 ((int64_t)3196577161300663914)       /* round(ln 2 2^62) */
#define PRV_2_SQRTPI_Q61 ((int64_t)2601865214189558307)  /* round(2 / sqrt(pi) 2^61) */

static void prv_xi(lloc_fx_xf_t *r, int64_t v) { lloc_fx_xf_from_i64(r, v, 0); }

/* |a| < 2^-k |b| (or a = 0) */
static bool prv_xf_small(const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, int32_t k)
{
    return a->m == 0 || (b->m != 0 && a->e + k < b->e);  /* mantissas are normalised to 62 bits */
}

/* sum += the terms t_n, n = 1, 2, ... below nmax, until one is below 2^-64 of the sum: term is
 * multiplied by x each step and t_n = term / (a n + b); with cum, term becomes t_n (a series whose
 * terms carry the divisions: exp, erf), else it keeps the powers (atanh) */
static void prv_series(lloc_fx_xf_t *sum, lloc_fx_xf_t *term, const lloc_fx_xf_t *x, int64_t a, int64_t b, bool cum,
                       int64_t nmax, lloc_fx_stats_t *st)
{
    for (int64_t n = 1; n < nmax; ++n) {
        lloc_fx_xf_t d;
        lloc_fx_xf_t t;
        lloc_fx_xf_mul(term, term, x, st);
        prv_xi(&d, a * n + b);
        lloc_fx_xf_div(&t, term, &d, st);
        if (cum) {
            *term = t;
        }
        lloc_fx_xf_add(sum, sum, &t, st);
        if (prv_xf_small(&t, sum, 64)) {
            break;
        }
    }
}

/* -ln(q) for q = qm 2^-24, 1 <= qm < 2^24: k ln 2 - ln(m), qm = 2^k' m, m in [sqrt(1/2), sqrt(2)],
 * ln m = 2 atanh(z), z = (m - 1) / (m + 1) = (qm - 2^k') / (qm + 2^k') */
static void prv_neg_ln(lloc_fx_xf_t *r, uint32_t qm, lloc_fx_stats_t *st)
{
    int32_t k = (int32_t)lloc_fx_u64_bitlen(qm) - 1;
    if ((uint64_t)qm * qm > ((uint64_t)1u << (unsigned)(2 * k + 1))) {
        k++;  /* m > sqrt(2): halve it */
    }
    lloc_fx_xf_t z;
    lloc_fx_xf_t t;
    lloc_fx_xf_t z2;
    lloc_fx_xf_t sum;
    const int64_t pk = (int64_t)((uint64_t)1u << (unsigned)k);
    prv_xi(&z, (int64_t)qm - pk);
    prv_xi(&t, (int64_t)qm + pk);
    lloc_fx_xf_div(&z, &z, &t, st);
    lloc_fx_xf_mul(&z2, &z, &z, st);
    sum = z;
    lloc_fx_xf_t term = z;
    prv_series(&sum, &term, &z2, 2, 1, false, 40, st);
    /* -ln q = (24 - k) ln 2 - 2 sum */
    lloc_fx_xf_from_i64(&t, PRV_LN2_Q62, 62);
    lloc_fx_xf_t n;
    prv_xi(&n, 24 - k);
    lloc_fx_xf_mul(&t, &t, &n, st);
    lloc_fx_xf_add(&sum, &sum, &sum, st);
    lloc_fx_xf_sub(r, &t, &sum, st);
}

/* exp(-t), 0 <= t < 64: 2^-k exp(-(t - k ln 2)), the rest |r| <= ln 2 / 2 by its series */
static void prv_exp_neg(lloc_fx_xf_t *r, const lloc_fx_xf_t *t, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t ln2;
    lloc_fx_xf_t a;
    lloc_fx_xf_t term;
    lloc_fx_xf_t sum;
    lloc_fx_xf_from_i64(&ln2, PRV_LN2_Q62, 62);
    lloc_fx_xf_div(&a, t, &ln2, st);
    const int64_t k = lloc_fx_xf_to_q(&a, 0, st);
    prv_xi(&a, k);
    lloc_fx_xf_mul(&a, &a, &ln2, st);
    lloc_fx_xf_sub(&a, &a, t, st);  /* -(t - k ln 2) */
    prv_xi(&sum, 1);
    prv_xi(&term, 1);
    prv_series(&sum, &term, &a, 1, 0, true, 40, st);
    lloc_fx_xf_from_i64(&a, 1, (int32_t)k);  /* 2^-k */
    lloc_fx_xf_mul(r, &sum, &a, st);
}

/* erf(y), 0 <= y <= 6, and its derivative 2/sqrt(pi) exp(-y^2): the series of positive terms of
 * ekf.c's prv_erf, erf y = 2/sqrt(pi) exp(-y^2) sum_n 2^n y^(2n+1) / (1 3 5 ... (2n+1)) */
static void prv_erf(lloc_fx_xf_t *erf, lloc_fx_xf_t *deriv, const lloc_fx_xf_t *y, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t y2;
    lloc_fx_xf_t two_y2;
    lloc_fx_xf_t term = *y;
    lloc_fx_xf_t sum = *y;
    lloc_fx_xf_mul(&y2, y, y, st);
    lloc_fx_xf_add(&two_y2, &y2, &y2, st);
    prv_series(&sum, &term, &two_y2, 2, 1, true, 400, st);
    lloc_fx_xf_t c;
    lloc_fx_xf_from_i64(&c, PRV_2_SQRTPI_Q61, 61);
    prv_exp_neg(deriv, &y2, st);
    lloc_fx_xf_mul(deriv, deriv, &c, st);
    lloc_fx_xf_mul(erf, deriv, &sum, st);
}

/* 2 y^2 for erf(y) = p = pm 2^-24: Newton from y = 0 (erf is concave for y > 0: every step stays
 * below the root and the steps shrink) */
static void prv_chi2_1(lloc_fx_xf_t *r, uint32_t pm, lloc_fx_stats_t *st)
{
    lloc_fx_xf_t p;
    lloc_fx_xf_t y;
    lloc_fx_xf_from_i64(&p, (int64_t)pm, 24);
    prv_xi(&y, 0);
    for (int i = 0; i < 100; ++i) {
        lloc_fx_xf_t e;
        lloc_fx_xf_t d;
        prv_erf(&e, &d, &y, st);
        lloc_fx_xf_sub(&e, &p, &e, st);
        lloc_fx_xf_div(&e, &e, &d, st);
        lloc_fx_xf_add(&y, &y, &e, st);
        if (prv_xf_small(&e, &y, 60)) {
            break;
        }
    }
    lloc_fx_xf_mul(r, &y, &y, st);
    lloc_fx_xf_add(r, r, r, st);
}

#define PRV_F32_HALF 0x3F000000u
#define PRV_F32_P_MAX 0x3F7FFF58u  /* 0.99999f, below 0.99999 */
#define PRV_F32_P_MAX_DIR (-1)

lloc_status_t lloc_fx_chi2_quantile_q24(unsigned dof, uint32_t p_bits, uint8_t mode, lloc_q40_24_t *out)
{
    if (out == NULL || !prv_mode_ok(mode) || (dof != 1u && dof != 2u)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_finite(p_bits) || lloc_wire_fx_priv_cmp(p_bits, PRV_F32_HALF, 0, mode) < 0 ||
        lloc_wire_fx_priv_cmp(p_bits, PRV_F32_P_MAX, PRV_F32_P_MAX_DIR, mode) > 0) {
        return LLOC_ERR_RANGE;
    }
    const lloc_wire_fx_priv_f32_t f = lloc_wire_fx_priv_decode(p_bits);  /* p = m 2^-24, m in [2^23, 2^24) */
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_fx_xf_t x;
    if (dof == 2u) {
        prv_neg_ln(&x, (1u << 24) - f.m, &st);
        lloc_fx_xf_add(&x, &x, &x, &st);
    } else {
        prv_chi2_1(&x, f.m, &st);
    }
    if (dof == 2u && mode == LLOC_CFG_FX_AS_F32) {
        /* the float build's -2 logf(1 - p): the value rounded to binary32 (>= 1.38: Q24 exact) */
        uint64_t m = (uint64_t)x.m;  /* x > 0 */
        int32_t e = x.e;
        lloc_wire_fx_priv_rn_f32(&m, &e);
        /* 1.38 <= m 2^e <= 23.1 with m in [2^23, 2^24]: e + 24 in [1, 5], m 2^(e + 24) <= 2^29 */
        *out = (lloc_q40_24_t)(m << (unsigned)(e + 24));
    } else {
        *out = lloc_fx_xf_to_q(&x, 24, &st);
    }
    return lloc_fx_stats_status(&st);
}

/* ---- the double build's arithmetic for cfg_fx.c (wire_fx_priv.h) ------------------------------ */

/* llround of m 2^e (m >= 0 exact): halves up, saturated at INT64_MAX (not reached by a validated
 * field) */
static int64_t prv_llround_u(prv_u128_t m, int32_t e)
{
    uint64_t u;
    const bool ok = lloc_wire_fx_priv_to_u64(m, e, LLOC_WIRE_FX_PRIV_HALF_UP, &u);
    return ok && u < PRV_2P63 ? (int64_t)u : LLOC_FX_I64_MAX;
}

int64_t lloc_wire_fx_priv_llround(uint32_t bits, uint32_t mul, int32_t frac)
{
    const lloc_wire_fx_priv_f32_t x = lloc_wire_fx_priv_decode(bits);
    return prv_llround_u(lloc_fx_u128_mul_u64(x.m, mul), x.e + frac);
}

int64_t lloc_wire_fx_priv_llround_sq(uint32_t bits, uint32_t mul, int32_t frac)
{
    const lloc_wire_fx_priv_f32_t x = lloc_wire_fx_priv_decode(bits);
    const uint64_t s = (uint64_t)x.m * mul;  /* < 2^54 */
    prv_u128_t q = lloc_fx_u128_mul_u64(s, s);
    int32_t e = 2 * x.e;
    prv_rn(&q, &e, false, &k_f64);
    return prv_llround_u(q, e + frac);
}

int64_t lloc_wire_fx_priv_llround_mul2(uint32_t bits, uint64_t cm, int32_t ce)
{
    const lloc_wire_fx_priv_f32_t x = lloc_wire_fx_priv_decode(bits);
    prv_u128_t q = lloc_fx_u128_mul_u64(x.m, cm);
    int32_t e = x.e + ce;
    prv_rn(&q, &e, false, &k_f64);
    q = lloc_fx_u128_mul_u64(q.lo, cm);
    e += ce;
    prv_rn(&q, &e, false, &k_f64);
    return prv_llround_u(q, e);
}
