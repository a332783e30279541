/* Line segments from a polar scan in fixed point (lines_fx.h): the control flow is one text with
 * lines.c, lines_flow_priv.h (the LSQ's groups, seed and growth, prv_emit's end trimming,
 * split-and-merge); this file holds the integer arithmetic under it, function for function with
 * lines.c's, the same decisions taken on integers. Units, scaling and what is still written twice:
 * docs/fixed-point.md ("One set of algorithms"). Each function below says which one of lines.c
 * it mirrors where the name alone does not. */
#include "lineloc/lines_fx.h"

#include <string.h>

#include "bits_priv.h"

#define PRV_MM(mm) ((int32_t)(mm) * LLOC_Q14_ONE)   /* integer millimetres in Q18.14 */
#define PRV_Q30_TENTH 107374182                      /* 0.1 in Q2.30 */
#define PRV_TRIM_FLOOR ((int64_t)2 * LLOC_Q14_ONE)   /* LLOC_LINES_TRIM_FLOOR_M */
/* lloc_lines_extract's field-of-view bound 2 pi + 1e-3 rad, in Q16.48 turns */
#define PRV_FOV_MAX (LLOC_Q48_TURN + LLOC_Q48_TURN / 6283)

/* ---- configuration ------------------------------------------------------------------------ */

void lloc_lines_fx_cfg_default(lloc_lines_fx_cfg_t *cfg)
{
    /* lloc_lines_cfg_default, in fixed units */
    cfg->algorithm = LLOC_LINES_ALGO_LSQ;
    cfg->fit = LLOC_LINES_FIT_TLS;
    cfg->dynamic_threshold = 0u;
    cfg->refine_ends = 1u;
    cfg->n1 = 10u;
    cfg->n2 = 8u;  /* ceil(0.75 * 10) */
    cfg->min_points = 8u;
    cfg->max_skip = 2u;
    cfg->min_range_mm_q14 = PRV_MM(400);
    cfg->max_range_mm_q14 = PRV_MM(30000);
    cfg->dist_thresh_mm_q14 = PRV_MM(50);
    cfg->dist_thresh_max_mm_q14 = PRV_MM(100);
    cfg->dist_thresh_min_mm_q14 = PRV_MM(20);
    cfg->dyn_scale_q16 = 3u * (uint32_t)LLOC_Q16_ONE;
    cfg->max_gap_mm_q14 = PRV_MM(250);
    cfg->sigma_r0_mm_q14 = PRV_MM(10);
    cfg->sigma_r1_q30 = 0;
    cfg->sigma_phi_rad_q30 = 0;
    cfg->sigma_tilt_mm_q14 = PRV_MM(10);
    cfg->sigma_bias_mm_q14 = PRV_MM(20);
    cfg->min_length_mm_q14 = PRV_MM(300);
}

/* LLOC_FX_NOINLINE (fixed.h) in this file: kept out of line where inlining would put sibling
 * frames on one chain (docs/fixed-point.md, "Stack"), or where one copy serves every caller; no
 * effect on a result. */

static bool prv_in(int32_t v, int32_t lo, int32_t hi) { return v >= lo && v <= hi; }

/* The first field out of its range, in lines.c's order, or NULL; early returns, one tail in the
 * caller (the compiler would otherwise copy the store of the name into every branch). */
static LLOC_FX_NOINLINE const char *prv_bad_field(const lloc_lines_fx_cfg_t *cfg)
{
    if (cfg->algorithm > LLOC_LINES_ALGO_MAX) {
        return "lines.algorithm";
    }
    if (cfg->fit > (LLOC_CFG_FX_LINES_SLOPE_FIT != 0 ? LLOC_LINES_FIT_SLOPE : LLOC_LINES_FIT_TLS)) {
        return "lines.fit";  /* the slope fit is not in this build when LLOC_CFG_FX_LINES_SLOPE_FIT is 0 */
    }
    if (cfg->dynamic_threshold > (LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD != 0 ? 1u : 0u)) {
        return "lines.dynamic_threshold";
    }
    if (cfg->refine_ends > 1u) {
        return "lines.refine_ends";
    }
    if (cfg->n1 < 3u || cfg->n1 > LLOC_LINES_MAX_N1) {
        return "lines.n1";
    }
    if (cfg->min_points < 2u || cfg->min_points > 1000u) {
        return "lines.min_points";
    }
    if (cfg->max_skip > 100u) {
        return "lines.max_skip";
    }
    if (!prv_in(cfg->min_range_mm_q14, 0, PRV_MM(10000))) {
        return "lines.min_range_m";
    }
    if (!(cfg->max_range_mm_q14 > cfg->min_range_mm_q14 && cfg->max_range_mm_q14 <= PRV_MM(131071))) {
        return "lines.max_range_m";
    }
    if (!(cfg->dist_thresh_mm_q14 > 0 && cfg->dist_thresh_mm_q14 <= PRV_MM(5000))) {
        return "lines.dist_thresh_m";
    }
    if (!prv_in(cfg->dist_thresh_min_mm_q14, 0, PRV_MM(5000))) {
        return "lines.dist_thresh_min_m";
    }
    if (!(cfg->dist_thresh_max_mm_q14 > 0 && cfg->dist_thresh_max_mm_q14 >= cfg->dist_thresh_min_mm_q14 &&
          cfg->dist_thresh_max_mm_q14 <= PRV_MM(5000))) {
        return "lines.dist_thresh_max_m";
    }
    if (cfg->dyn_scale_q16 < (uint32_t)LLOC_Q16_ONE || cfg->dyn_scale_q16 > 10u * (uint32_t)LLOC_Q16_ONE) {
        return "lines.dyn_scale";
    }
    if (!(cfg->max_gap_mm_q14 > 0 && cfg->max_gap_mm_q14 <= PRV_MM(100000))) {
        return "lines.max_gap_m";
    }
    if (!prv_in(cfg->sigma_r0_mm_q14, 0, PRV_MM(1000))) {
        return "lines.sigma_r0_m";
    }
    if (!prv_in(cfg->sigma_r1_q30, 0, PRV_Q30_TENTH)) {
        return "lines.sigma_r1";
    }
    if (!prv_in(cfg->sigma_phi_rad_q30, 0, PRV_Q30_TENTH)) {
        return "lines.sigma_phi_rad";
    }
    if (!prv_in(cfg->sigma_tilt_mm_q14, 0, PRV_MM(500))) {
        return "lines.sigma_tilt_m";
    }
    if (!prv_in(cfg->sigma_bias_mm_q14, 0, PRV_MM(500))) {
        return "lines.sigma_bias_m";
    }
    if (!prv_in(cfg->min_length_mm_q14, 0, PRV_MM(100000))) {
        return "lines.min_length_m";
    }
    if (cfg->n2 < 2u || cfg->n2 > cfg->n1) {
        return "lines.n2_frac";
    }
    return NULL;
}

lloc_status_t lloc_lines_fx_cfg_validate(const lloc_lines_fx_cfg_t *cfg, const char **bad_field)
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

/* ---- small integer helpers --------------------------------------------------------------- */


static int64_t prv_sq_i32(int64_t v) { return v * v; }  /* |v| < 2^31.5 */

/* *a += v for a 64-bit value v (a product that fits 64 bits, every caller's does): added
 * inline in both builds (three per point in the line sums, prv_sums_step: a call of a 128-bit
 * multiply-accumulate here cost 129k instructions a cycle for 144 B, make fixed-m3-cycle-bench) */
LLOC_FX_ALWAYS_INLINE void prv_acc_i64(lloc_fx_i128_t *a, int64_t v)
{
    const uint64_t u = (uint64_t)v;
    const uint64_t lo = a->lo + u;
    a->hi += ((uint64_t)0u - (u >> 63)) + (lo < a->lo ? 1u : 0u);  /* the sign extension, the carry */
    a->lo = lo;
}

/* a * n for a small count n (exact; the results of this file stay far below 2^127) */
LLOC_FX_INLINE lloc_fx_i128_t prv_mul_n(lloc_fx_i128_t a, uint32_t n)
{
    const lloc_fx_i128_t p = lloc_fx_u128_mul_u64(a.lo, (uint64_t)n);
    lloc_fx_i128_t r;
    r.lo = p.lo;
    r.hi = p.hi + a.hi * (uint64_t)n;  /* modulo 2^128: right for negative a too */
    return r;
}

/* round(num / den), 0 < den < 2^32, |num| < 2^63 - den: every divisor of this file fits 32 bits
 * (a count, a range in Q14, a root of at most 2^31.5), so the division is lloc_fx_udiv64_u32 (the
 * M3's hardware divide), not libgcc's 64-bit one. A divisor of whole Q14 units (a range r 2^14 with
 * r < 2^16 mm; the scan path's covariance cosine has its own division, prv_cos_mm) is divided as
 * floor(floor(m / 2^14) / r), the same quotient (floor(floor(a / b) / c) = floor(a / (b c)) for
 * integers a >= 0, b, c > 0), by its 16-bit r: lloc_fx_udiv64_u32's three hardware divisions
 * instead of its normalised long division. The other divisors (a count below 2^14, a root) keep
 * low bits and take the plain division; a dividend that fits 32 bits (the put-off refits' centroid
 * move, most of the time) one hardware division here, without the call. */
LLOC_FX_INLINE int64_t prv_div_round(int64_t num, uint32_t den)
{
    uint64_t m = (num < 0 ? (uint64_t)0u - (uint64_t)num : (uint64_t)num) + (uint64_t)(den / 2u);
    uint32_t d = den;
    if ((d & 0x3FFFu) == 0u) {
        m >>= 14;
        d >>= 14;
    }
    const int64_t q = (int64_t)((m >> 32) == 0u ? (uint64_t)((uint32_t)m / d) : lloc_fx_udiv64_u32(m, d));
    return num < 0 ? -q : q;
}

/* round(a b / 2^s) for a product a b that fits 64 bits (every caller's does): one copy in the size
 * build */
static LLOC_FX_OUTLINE int64_t prv_mulr(int64_t a, int64_t b, unsigned s) { return lloc_fx_rshr64(a * b, s); }
/* prv_mulr inline, for the per-point sites with a constant s (a few instructions there; a call of
 * the out-of-line one with its variable shift costs some 35 on the M3) */
LLOC_FX_ALWAYS_INLINE int64_t prv_mulr_hot(int64_t a, int64_t b, unsigned s) { return lloc_fx_rshr64_hot(a * b, s); }
/* round(v / 2^s) of a non-negative v < 2^62, 1 <= s <= 62: lloc_fx_rshr64's value without its sign
 * tests */
LLOC_FX_ALWAYS_INLINE int64_t prv_urshr_hot(int64_t v, unsigned s)
{
    const unsigned s1 = s - 1u;
    return (int64_t)(((uint64_t)v + ((uint64_t)1u << s1)) >> s);
}

/* Scale two 128-bit values v[0], v[1] of magnitude below 2^96 by one power of two so that the
 * larger magnitude has 31 bits: v[i] = o[i] 2^shift, each rounded on its magnitude (half away from
 * zero) and held to +-INT32_MAX (the rounding may reach 2^31). False when both are zero. The
 * refit's values are below 2^96: a - c, 2b and a of moments a, c = sum over pairs of (x_i - x_j)^2
 * (Lagrange's identity: a, c < n^2 2^63 < 2^95 for n < 2^16 points of int32 coordinates) and
 * |b| <= sqrt(a c). So the magnitudes are one 32-bit word above one 64-bit one, and the 64 bits
 * at the top of the pair (the high word and the upper half of the low one where any high word is
 * set, else the low one) hold every bit the result reads: one bit length of 64 bits and one
 * 64-bit shift a component, no 128-bit arithmetic (the same values as the general one of
 * before, tests/unit/test_lines_fx_div.c). */
static LLOC_FX_NOINLINE bool prv_norm2(const lloc_fx_i128_t *v, int32_t *o, int32_t *shift)
{
    uint32_t hi[2];
    uint64_t lo[2];
    for (unsigned i = 0; i < 2u; ++i) {
        /* |v[i]| < 2^96: the negation's high word taken mod 2^32 */
        const bool neg = lloc_fx_i128_is_neg(v[i]);
        lo[i] = neg ? (uint64_t)0u - v[i].lo : v[i].lo;
        hi[i] = neg ? (uint32_t)0u - (uint32_t)v[i].hi - (v[i].lo != 0u ? 1u : 0u) : (uint32_t)v[i].hi;
    }
    const bool top = (hi[0] | hi[1]) != 0u;
    uint64_t win[2];  /* the 64-bit windows: the bits 32 .. 95 (top) or 0 .. 63 */
    for (unsigned i = 0; i < 2u; ++i) {
        win[i] = top ? ((uint64_t)hi[i] << 32) | (lo[i] >> 32) : lo[i];
    }
    const unsigned wl = lloc_fx_u64_bitlen(win[0] | win[1]);  /* the larger bit length in the window */
    if (wl == 0u) {
        return false;
    }
    for (unsigned i = 0; i < 2u; ++i) {
        uint32_t m;
        if (wl > 31u) {
            /* the 32 bits below the top one, then halved with its rounding bit: (t + 1) / 2 =
             * t / 2 + (t & 1) without the carry out of 32 bits (at most 2^31) */
            const uint32_t t = (uint32_t)(win[i] >> (wl - 32u));
            m = (t >> 1) + (t & 1u);
        } else {
            m = (uint32_t)win[i] << (31u - wl);  /* only when !top: |v| < 2^wl <= 2^31, exact */
        }
        const int32_t r = (int32_t)(m > (uint32_t)INT32_MAX ? (uint32_t)INT32_MAX : m);
        o[i] = lloc_fx_i128_is_neg(v[i]) ? -r : r;
    }
    *shift = (int32_t)wl + (top ? 32 : 0) - 31;
    return true;
}

/* ---- fitting -------------------------------------------------------------------------------- */

/* Exact running sums of the points (Q18.14 mm): no origin is needed, nothing cancels. */
typedef struct {
    uint32_t n;
    int64_t s1[2];             /* Sx, Sy: Q14, |.| < 2^40 */
    lloc_fx_i128_t s2[3];      /* Sxx, Sxy, Syy: Q28, |.| < 2^70; s2[i] sums v[i >> 1] v[(i + 1) >> 1] */
} prv_fx_sums_t;

/* A line n . p = c: unit normal in Q2.30, c in Q20.44 mm (either sign until canonicalised). */
typedef struct {
    int32_t nx, ny;
    int64_t c;
} prv_fx_line_t;

/* n times the central moments: exact, Q28 mm^2; a = n Sxx - Sx^2 >= 0, b = n Sxy - Sx Sy,
 * c = n Syy - Sy^2 >= 0 (Cauchy-Schwarz, exact on integers), in the order of the sums' s2 */
enum { PRV_MA = 0, PRV_MB = 1, PRV_MC = 2 };
typedef struct {
    lloc_fx_i128_t m[3];
} prv_fx_mom_t;

/* the direction's magnitude h = n (lambda_max - lambda_min) as hn 2^shift */
typedef struct {
    uint32_t hn;
    int32_t shift;
} prv_fx_h_t;

/* no origin needed (lines_flow_priv.h's prv_sums_reset takes one for the float build) */
static void prv_sums_reset(prv_fx_sums_t *s, lloc_fx_point_t o)
{
    (void)o;
    (void)memset(s, 0, sizeof *s);
}

/* p added to the sums (sub false) or taken out of them (sub true: the inverse, exact since the
 * sums are integers); one body for both, -(x x) being (-x) x */
static LLOC_FX_OUTLINE void prv_sums_step(prv_fx_sums_t *s, lloc_fx_point_t p, bool sub)
{
    /* written out, each product one 32 x 32 -> 64-bit multiply of the int32 coordinates
     * (|.| <= 2^62: negated exactly) */
    const int32_t x = p.x_mm_q14;
    const int32_t y = p.y_mm_q14;
    const int64_t q[3] = {(int64_t)x * x, (int64_t)x * y, (int64_t)y * y};
    s->n = sub ? s->n - 1u : s->n + 1u;
    s->s1[0] += sub ? -(int64_t)x : (int64_t)x;
    s->s1[1] += sub ? -(int64_t)y : (int64_t)y;
    for (unsigned i = 0; i < 3u; ++i) {
        prv_acc_i64(&s->s2[i], sub ? -q[i] : q[i]);
    }
}

static void prv_sums_add(prv_fx_sums_t *s, lloc_fx_point_t p) { prv_sums_step(s, p, false); }
static void prv_sums_sub(prv_fx_sums_t *s, lloc_fx_point_t p) { prv_sums_step(s, p, true); }

/* the words of v = h 2^32 + l with l the signed low word, for |v| < 2^40 (|h| <= 2^8 + 1):
 * so that every product of two words is one signed 32 x 32 -> 64-bit multiply */
LLOC_FX_ALWAYS_INLINE void prv_words_s(int64_t v, int32_t *h, int32_t *l)
{
    *l = lloc_fx_priv_i32_bits((uint32_t)v);
    *h = lloc_fx_priv_i32_bits((uint32_t)((uint64_t)(v - *l) >> 32));  /* v - l: a multiple of 2^32 */
}

/* a b exactly from the words (prv_words_s) of |a|, |b| < 2^40 (the sums Sx, Sy; or a Q2.30
 * component and a sum): four signed 32 x 32-bit products of the words, p0 + p1 2^32 + p2 2^64 (|p0| <= 2^62, |p1| < 2^41,
 * |p2| < 2^17), instead of the general 64 x 64 -> 128-bit lloc_fx_i128_mac_i64 (a call of some
 * 40 instructions) */
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t prv_mul_w(int32_t ah, int32_t al, int32_t bh, int32_t bl)
{
    const int64_t p0 = (int64_t)al * bl;
    const int64_t p1 = (int64_t)ah * bl + (int64_t)al * bh;
    const int32_t p2 = ah * bh;
    const uint64_t p1s = (uint64_t)p1 << 32;
    lloc_fx_i128_t r;
    r.lo = (uint64_t)p0 + p1s;
    const int64_t hi = (p0 < 0 ? -1 : 0) + (int64_t)lloc_fx_priv_i32_bits((uint32_t)((uint64_t)p1 >> 32)) + p2 + (r.lo < p1s ? 1 : 0);
    r.hi = (uint64_t)hi;
    return r;
}
/* prv_mul_w of two values not yet split */
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t prv_mul_s1(int64_t a, int64_t b)
{
    int32_t ah;
    int32_t al;
    int32_t bh;
    int32_t bl;
    prv_words_s(a, &ah, &al);
    prv_words_s(b, &bh, &bl);
    return prv_mul_w(ah, al, bh, bl);
}

/* a n modulo 2^128 for n < 2^16 and |a| < 2^94 (a sum S2 < 2^70): the high word a.hi as an
 * int32 (no 64 x 64-bit multiply), the low one by two 32 x 32 -> 64-bit ones */
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t prv_mul_n_hot(lloc_fx_i128_t a, uint32_t n)
{
    const uint64_t p0 = (uint64_t)(uint32_t)a.lo * n;
    const uint64_t p1 = (uint64_t)(uint32_t)(a.lo >> 32) * n + (p0 >> 32);
    lloc_fx_i128_t r;
    r.lo = (p1 << 32) | (uint32_t)p0;
    r.hi = (uint64_t)((int64_t)lloc_fx_priv_i32_bits((uint32_t)a.hi) * (int32_t)n) + (p1 >> 32);
    return r;
}

/* n S2 - S1 S1' for each moment, exact (the same values as prv_mul_n and lloc_fx_i128_mac_i64
 * gave), inline, written out: Sx and Sy split into words once for their three products */
static LLOC_FX_NOINLINE void prv_moments(const prv_fx_sums_t *s, prv_fx_mom_t *m)
{
    int32_t w[2][2];  /* the high and low words of Sx, Sy */
    prv_words_s(s->s1[0], &w[0][0], &w[0][1]);
    prv_words_s(s->s1[1], &w[1][0], &w[1][1]);
    const lloc_fx_i128_t pp[3] = {prv_mul_w(w[0][0], w[0][1], w[0][0], w[0][1]), prv_mul_w(w[0][0], w[0][1], w[1][0], w[1][1]),
                                  prv_mul_w(w[1][0], w[1][1], w[1][0], w[1][1])};
    for (unsigned i = 0; i < 3u; ++i) {
        m->m[i] = lloc_fx_i128_sub_hot(prv_mul_n_hot(s->s2[i], s->n), pp[i]);
    }
}

/* hn 2^(shift + 46) > tr, exactly (the float build's h > 64 eps tr: 64 eps = 2^-46): with
 * k = shift + 46 >= 0, hn 2^k > tr  <=>  hn > floor(tr / 2^k) for an integer hn, a 128-bit shift
 * and a one-word comparison (no product of up to 2^159 to form). k >= 16 here (prv_norm2's shift
 * is at least -30); a negative k would compare hn with floor(tr / 2^-k), as this function always
 * has. Where tr < 2^(30 + k) (tr's bits above 2^(bl + 45), bl prv_norm2's bit length: all but a
 * cloud isotropic to 2^-45) the answer is known without the 128-bit variable shift: hn >= 2^30, so
 * hn 2^k > tr, the same decision on the same integers (tests/unit/test_lines_fx_div.c). */
static bool prv_h_above(prv_fx_h_t h, lloc_fx_i128_t tr)
{
    if (h.shift >= -12) {
        /* hn 2^k >= 2^(30 + k) = 2^(64 + s) for s = shift + 12; tr < 2^96 (prv_norm2), so its high
         * word is one 32-bit word: tr < 2^(64 + s) when that word shifted by s is zero (or s >= 32) */
        const unsigned sh = (unsigned)(h.shift + 12);
        if (sh >= 32u || ((uint32_t)tr.hi >> sh) == 0u) {
            return true;
        }
    }
    const int32_t k = h.shift + 46;
    const lloc_fx_i128_t q = lloc_fx_u128_shr_hot(tr, (unsigned)(k >= 0 ? k : -k));
    return q.hi == 0u && q.lo < (uint64_t)h.hn;
}

/* The seed of prv_rsqrt: for x in [k 2^27, (k + 1) 2^27), k = 8 .. 31, 2^31 / sqrt of the
 * interval's geometric mean, rounded (python: round(2**47 / (k (k + 1) 2**54) ** 0.25 / 2**16)):
 * within 2^-5.06 of 2^47 / sqrt(x) on the interval, relative */
static const uint16_t prv_rsqrt_seed[24] = {
    63634u, 60182u, 57237u, 54687u, 52450u, 50467u, 48693u, 47095u, 45644u, 44319u, 43104u, 41984u,
    40946u, 39982u, 39083u, 38242u, 37453u, 36711u, 36011u, 35350u, 34724u, 34131u, 33566u, 33029u,
};

/* floor(a b / 2^32) for int32 a, b: the high word of one signed multiply (its bits) */
LLOC_FX_ALWAYS_INLINE int32_t prv_mulhi(int32_t a, int32_t b)
{
    return lloc_fx_priv_i32_bits((uint32_t)((uint64_t)((int64_t)a * b) >> 32));
}

/* floor(d / 2^s) in an int32 for d = 2^62 - p modulo 2^64 with |d| < 2^(31 + s), s <= 32: the low
 * word of the logical shift is that of the arithmetic one */
LLOC_FX_ALWAYS_INLINE int32_t prv_resid(uint64_t p, unsigned s)
{
    return lloc_fx_priv_i32_bits((uint32_t)((((uint64_t)1u << 62) - p) >> s));
}

/*
 * z ~ 2^63 / sqrt(sn) for sn in [2^62, 2^64), z < 2^32 (the true value is in (2^31, 2^32]), with
 * no division: a 24-entry seed on x = floor(sn / 2^32) (relative error 2^-5.06), then three Newton
 * steps z <- z + z (1 - e) / 2, e = sn z^2 / 2^126 (2^-9.5, 2^-18.4, 2^-36: delta' = 1.5 delta^2),
 * the last one on the whole sn. Each step: t = floor(z^2 / 2^32) >= 2^30, p = x t ~ e 2^62, the
 * residual d = 2^62 - p (|d| < 2^58, 2^53.5, 2^44.6), the correction z d / 2^63 = floor((z / 2)
 * floor(d / 2^30) / 2^32) (a high word) in the first two, floor((z / 2) floor(d / 2^14) / 2^48) in
 * the last. Arithmetic: t is up to 2^-30 low (the residual 2^-30 high, z 2^-31 high), the floors
 * a unit of z each: z within 2^-30.4 of 2^63 / sqrt(sn), relative (measured 2^-31.0;
 * tests/unit/test_lines_fx_div.c).
 */
static uint32_t prv_rsqrt(uint64_t sn)
{
    const uint32_t x = (uint32_t)(sn >> 32);
    uint32_t z = (uint32_t)prv_rsqrt_seed[(x >> 27) - 8u] << 16;
    for (unsigned i = 0; i < 2u; ++i) {
        const uint32_t t = (uint32_t)(((uint64_t)z * z) >> 32);
        z += (uint32_t)prv_mulhi((int32_t)(z >> 1), prv_resid((uint64_t)x * t, 30u));
    }
    const uint32_t t = (uint32_t)(((uint64_t)z * z) >> 32);
    const uint64_t p = (uint64_t)x * t + (((uint64_t)(uint32_t)sn * t) >> 32);  /* floor(sn t / 2^32) - {0, 1} */
    const int32_t h = prv_mulhi((int32_t)(z >> 1), prv_resid(p, 14u));
    const int64_t zf = (int64_t)z + ((int64_t)((((uint32_t)h + 0x80000000u) >> 16)) - 32768);  /* + floor(h / 2^16) */
    return zf > (int64_t)UINT32_MAX ? UINT32_MAX : (uint32_t)zf;  /* sn = 2^62: the value 2^32 */
}

/* round(a z / 2^33) with u's sign, for a = |u| 2^j < 2^32 */
LLOC_FX_ALWAYS_INLINE int32_t prv_unit_c(int32_t u, uint32_t a, uint32_t z)
{
    const int32_t q = (int32_t)((((uint64_t)a * z) + ((uint64_t)1u << 32)) >> 33);
    return u < 0 ? -q : q;
}

/*
 * (u, v) / |(u, v)| in Q2.30 for 31-bit u, v with the larger magnitude in [2^30, 2^31) (prv_norm2's
 * and prv_w31's output), by one inverse root (prv_rsqrt) and two multiplies: S = u^2 + v^2 in
 * [2^60, 2^63) is brought to sn = S 4^j in [2^62, 2^64), z ~ 2^63 / sqrt(sn), and each component is
 * round(|u| 2^j z / 2^33) with u's sign (|u| 2^j < 2^32). Both components carry the same factor z,
 * so z's error (2^-30.4) moves only the length; the direction is off by the two roundings alone,
 * 2^-30.5 rad, and each component is within 1.3 of its exact value (0.76 from z, 0.5 the
 * rounding; measured 0.98): tested against long double.
 */
static LLOC_FX_OUTLINE void prv_unit(int32_t u, int32_t v, int32_t *ux, int32_t *uy)
{
    const uint64_t s = (uint64_t)prv_sq_i32(u) + (uint64_t)prv_sq_i32(v);
    const bool small = (s >> 62) == 0u;
    const uint32_t z = prv_rsqrt(small ? s << 2 : s);
    const uint32_t au = u < 0 ? (uint32_t)0u - (uint32_t)u : (uint32_t)u;
    const uint32_t av = v < 0 ? (uint32_t)0u - (uint32_t)v : (uint32_t)v;
    *ux = prv_unit_c(u, small ? au << 1 : au, z);
    *uy = prv_unit_c(v, small ? av << 1 : av, z);
}

/* one digit of prv_dot_mean's long division: floor((r 2^16 + d) / n), r the remainder */
LLOC_FX_ALWAYS_INLINE uint32_t prv_digit(uint32_t *r, uint32_t d, uint32_t n)
{
    const uint32_t t = (*r << 16) | d;
    const uint32_t q = t / n;
    *r = t - q * n;
    return q;
}

/*
 * round((a . S) / n) in Q44, half away from zero: a Q2.30 vector (|a_i| <= 2^30 + 1) dotted with
 * the sums S (Q14, |S_i| < 2^40), i.e. a times the centroid, with one division (exact product,
 * one rounding) instead of the centroid's two and a rounded dot product. |a . S| < 2^71.5, so its
 * magnitude plus n / 2 has a top word below n / 4 (the quotient, |a . centroid|, is below 2^62
 * for int32 coordinates, 2^61 for a scan's)
 * and four 16-bit digits below it; n < 2^16 (LLOC_CFG_MAX_BEAMS <= 65000, asserted at
 * prv_end_off), so each partial dividend r 2^16 + digit is below n 2^16 <= 2^32: one hardware
 * division a digit, each quotient digit below 2^16.
 */
static int64_t prv_dot_mean(int32_t ax, int32_t ay, const prv_fx_sums_t *s)
{
    const lloc_fx_i128_t d = lloc_fx_i128_add_hot(prv_mul_s1(ax, s->s1[0]), prv_mul_s1(ay, s->s1[1]));
    const bool neg = lloc_fx_i128_is_neg(d);
    const uint32_t n = s->n;
    const lloc_fx_i128_t a = lloc_fx_i128_add_hot(neg ? lloc_fx_i128_sub_hot(lloc_fx_i128_make(0u, 0u), d) : d,
                                                  lloc_fx_i128_make(0u, (uint64_t)(n / 2u)));
    /* the top word (below n / 4: the quotient is below 2^62) is the first remainder; then the
     * four 16-bit digits of the low 64 bits */
    const uint32_t w1 = (uint32_t)(a.lo >> 32);
    const uint32_t w0 = (uint32_t)a.lo;
    uint32_t r = (uint32_t)a.hi;
    const uint32_t q3 = prv_digit(&r, w1 >> 16, n);
    const uint32_t q2 = prv_digit(&r, w1 & 0xFFFFu, n);
    const uint32_t q1 = prv_digit(&r, w0 >> 16, n);
    const uint32_t q0 = prv_digit(&r, w0 & 0xFFFFu, n);
    const uint64_t q = ((uint64_t)((q3 << 16) | q2) << 32) | (uint64_t)((q1 << 16) | q0);
    return neg ? -(int64_t)q : (int64_t)q;
}

/* The shift of the TLS normal w = (w0, w1) (the larger magnitude big in [2^30, 2^33)) to
 * prv_unit's 31 bits: w / 2^k for the k in {0, 1, 2} that brings big below 2^31, each component
 * rounded (half away from zero) and held to INT32_MAX, as prv_norm2 does */
static void prv_w31(int64_t w0, int64_t w1, uint64_t big, int32_t *o)
{
    const int64_t w[2] = {w0, w1};
    for (unsigned i = 0; i < 2u; ++i) {
        /* each k its own constant shift (a variable 64-bit one costs some 20 instructions) */
        const int64_t r = (big >> 32) != 0u   ? lloc_fx_rshr64_hot(w[i], 2u)
                          : (big >> 31) != 0u ? lloc_fx_rshr64_hot(w[i], 1u)
                                              : w[i];
        o[i] = (int32_t)(r > INT32_MAX ? INT32_MAX : r < -INT32_MAX ? -INT32_MAX : r);
    }
}

/*
 * prv_line_from_moments of lines.c: the line through the centroid with the moments m. TLS: the
 * normal is the eigenvector of lambda_min, from (u, v) = (a - c, 2b) taken to 31 bits (2^-31 of
 * the direction) and hn = floor(|(u, v)|): (u - hn, v) and (-v, hn + u) are both multiples of it
 * (2 hn sin phi (-sin phi, cos phi) and 2 hn cos phi (-sin phi, cos phi), phi the direction's
 * angle: cos 2phi = u / hn, sin 2phi = v / hn), the first taken for u < 0 and the second for
 * u >= 0 so that nothing cancels (the larger component hn + |u| >= hn); one normalisation
 * (prv_unit) instead of the half-angle formulas' root and division after the unit (u, v). The
 * sign is that of those formulas' (-sin phi, cos phi) on either branch. Error: u, v within 2^-31
 * of the direction (2 phi: 2^-31.5 rad of phi), hn within 1 (hn >= 2^30: the larger within 2^-30 of
 * |w|: 2^-30 rad), the rounding to 31 bits 2^-31 rad, prv_unit's two roundings 2^-30.5 rad (its
 * inverse root moves the length only, 2^-30.4): below 2^-28.6 rad (4e-7 deg) in all. Slope
 * variant (eq. 19): the normal is (-b, a) / |.|. False when no unique line.
 */
static LLOC_FX_NOINLINE bool prv_line_from_moments(uint8_t fit, const prv_fx_sums_t *s, const prv_fx_mom_t *m, prv_fx_line_t *l,
                                               prv_fx_h_t *h_out)
{
    const lloc_fx_i128_t tr = lloc_fx_i128_add_hot(m->m[PRV_MA], m->m[PRV_MC]);
    if (lloc_fx_i128_is_zero(tr) || lloc_fx_i128_is_neg(tr)) {
        return false;  /* coincident points */
    }
    int32_t uv[2];
    prv_fx_h_t h;
    const lloc_fx_i128_t d[2] = {lloc_fx_i128_sub_hot(m->m[PRV_MA], m->m[PRV_MC]), lloc_fx_i128_add_hot(m->m[PRV_MB], m->m[PRV_MB])};
    if (!prv_norm2(d, uv, &h.shift)) {
        return false;  /* an isotropic cloud: no direction */
    }
    const int64_t u = uv[0];
    const int64_t v = uv[1];
    h.hn = lloc_fx_isqrt64((uint64_t)prv_sq_i32(u) + (uint64_t)prv_sq_i32(v));  /* floor(|(u, v)|), exact: the tests' integer */
    if (!prv_h_above(h, tr)) {
        return false;
    }
    int32_t w[2];
#if LLOC_CFG_FX_LINES_SLOPE_FIT
    if (fit == LLOC_LINES_FIT_SLOPE) {
        /* a > 64 eps tr, i.e. a 2^46 > tr (a < 2^81: the shift fits) */
        if (!(lloc_fx_i128_cmp(lloc_fx_u128_shl(m->m[PRV_MA], 46u), tr) > 0)) {
            return false;  /* eq. 19's denominator vanishes: a line parallel to the y axis */
        }
        int32_t sh;
        const lloc_fx_i128_t nb[2] = {lloc_fx_i128_neg(m->m[PRV_MB]), m->m[PRV_MA]};
        if (!prv_norm2(nb, w, &sh)) {
            return false;  /* not reached: a > 0 */
        }
    } else
#else
    (void)fit;  /* TLS only: lloc_lines_fx_cfg_validate refused the slope fit */
#endif
    {
        const int64_t big = (int64_t)h.hn + (u < 0 ? -u : u);  /* in [2^30, 2^32.3) */
        prv_w31(u < 0 ? -big : -v, u < 0 ? v : big, (uint64_t)big, w);
    }
    prv_unit(w[0], w[1], &l->nx, &l->ny);  /* |n| <= 2^30 (+ 2) */
    l->c = prv_dot_mean(l->nx, l->ny, s);  /* c = n . centroid in Q44 (|c| <= 65535 mm: 2^60): the line passes through it */
    if (h_out != NULL) {
        *h_out = h;
    }
    return true;
}

/* The line of the sums; the moments into *m and the direction's magnitude into *h (may be NULL:
 * the put-off refits' reference keeps both) */
static bool prv_sums_line_mh(uint8_t fit, const prv_fx_sums_t *s, prv_fx_line_t *l, prv_fx_mom_t *m, prv_fx_h_t *h)
{
    if (s->n < 2u) {
        return false;
    }
    prv_moments(s, m);
    return prv_line_from_moments(fit, s, m, l, h);
}

static bool prv_sums_line(uint8_t fit, const prv_fx_sums_t *s, prv_fx_line_t *l)
{
    prv_fx_mom_t m;
    return prv_sums_line_mh(fit, s, l, &m, NULL);
}

/* n . p - c in Q44 (|.| < 2^62) */
static int64_t prv_signed_dist44(const prv_fx_line_t *l, lloc_fx_point_t p)
{
    return (int64_t)l->nx * p.x_mm_q14 + (int64_t)l->ny * p.y_mm_q14 - l->c;
}

/* |n . p - c| in Q18.14 mm (< 2^31 for every point the scan type can hold) */
static lloc_q18_14_t prv_dist(const prv_fx_line_t *l, lloc_fx_point_t p)
{
    const int64_t d = lloc_fx_rshr64_hot(prv_signed_dist44(l, p), 30u);
    const int64_t a = d < 0 ? -d : d;
    return (lloc_q18_14_t)(a > INT32_MAX ? INT32_MAX : a);
}

/* |p - q|^2 in Q28 for two points of a scan (|x|, |y| < 2^30, so each difference fits 32 bits and
 * its square is one 32 x 32 -> 64-bit multiply) */
/* The squared distance of two points, in 64 bits: a point saturated at the int32 limits (an
 * over-range de-skew, already counted) may lie 2^32 from its neighbour, so the differences are
 * taken in 64 bits and the sum saturates (a gap either way) instead of overflowing. */
static uint64_t prv_abs_diff(int32_t a, int32_t b)
{
    const int64_t d = (int64_t)a - (int64_t)b;
    return d < 0 ? (uint64_t)(-d) : (uint64_t)d;
}
static uint64_t prv_gap2(lloc_fx_point_t p, lloc_fx_point_t q)
{
    const uint64_t ax = prv_abs_diff(p.x_mm_q14, q.x_mm_q14);
    const uint64_t ay = prv_abs_diff(p.y_mm_q14, q.y_mm_q14);
    const uint64_t x2 = ax * ax;  /* ax < 2^32: x2 < 2^64 */
    const uint64_t y2 = ay * ay;
    return (x2 > UINT64_MAX - y2) ? UINT64_MAX : x2 + y2;
}

/* the range of point k in Q14: the scan's range (integer mm), or |p| when range_mm is NULL */
static LLOC_FX_OUTLINE int64_t prv_range14(const uint16_t *range_mm, const uint16_t *beam, size_t k, lloc_fx_point_t p)
{
    if (range_mm != NULL) {
        return (int64_t)range_mm[beam[k]] * LLOC_Q14_ONE;
    }
    return (int64_t)lloc_fx_isqrt64((uint64_t)prv_sq_i32(p.x_mm_q14) + (uint64_t)prv_sq_i32(p.y_mm_q14));
}

typedef struct {
    const lloc_fx_point_t *pt;
    const uint16_t *range_mm;
    const uint16_t *beam;
    const uint32_t *mark;
    size_t k0, k1;
} prv_fx_set_t;

static bool prv_set_has(const prv_fx_set_t *s, size_t k) { return s->mark == NULL || lloc_bits_get(s->mark, k); }

/* The fit of a set (prv_fx_fit_t of lines.c): the canonical line, the centroid, n lambda_min and
 * n lambda_max (exact to 2^-31 of lambda_min: from the determinant, no cancellation). */
typedef struct {
    prv_fx_line_t l;              /* canonical: c >= 0 */
    uint32_t n;
    int64_t e0_44;             /* t . centroid, Q44 mm */
    lloc_fx_i128_t ssr;        /* n lambda_min, Q28 mm^2 */
    lloc_fx_i128_t suu;        /* n lambda_max */
    lloc_fx_i128_t hh;         /* n (lambda_max - lambda_min) */
    size_t first, last;
} prv_fx_fit_t;

static bool prv_set_run(const prv_fx_set_t *set, size_t k, size_t *s, size_t *e)
{
    return lloc_bits_run(set->mark, set->k1, k, s, e);
}

/* n lambda_min = 2 (AC - B^2) / (A + C + H), with A, B, C the moments taken to 61 bits by one
 * shift (their product then fits 128 bits) and H = n h from the direction's magnitude. */
static LLOC_FX_NOINLINE lloc_fx_i128_t prv_ssr(const prv_fx_mom_t *m, prv_fx_h_t h)
{
    unsigned bl = 0u;
    for (unsigned i = 0; i < 3u; ++i) {
        const unsigned b = lloc_fx_u128_bitlen(lloc_fx_i128_abs(m->m[i]));  /* a, c >= 0 */
        bl = b > bl ? b : bl;
    }
    const unsigned t = bl > 61u ? bl - 61u : 0u;
    lloc_fx_stats_t dummy;  /* the moments by 2^t fit 61 bits */
    lloc_fx_stats_reset(&dummy);
    int64_t v[3];
    for (unsigned i = 0; i < 3u; ++i) {
        v[i] = lloc_fx_i128_to_i64(lloc_fx_i128_rshr(m->m[i], t), &dummy);
    }
    const int64_t a = v[PRV_MA];
    const int64_t c = v[PRV_MC];
    lloc_fx_i128_t det = lloc_fx_i128_sub(lloc_fx_i128_mul_i64(a, c), lloc_fx_i128_mul_i64(v[PRV_MB], v[PRV_MB]));
    if (lloc_fx_i128_is_neg(det)) {
        return lloc_fx_i128_from_u64(0u);  /* a rounding of collinear points */
    }
    /* H / 2^t */
    const int32_t k = h.shift - (int32_t)t;
    const uint64_t hv = k >= 0 ? (uint64_t)h.hn << (unsigned)k : (uint64_t)lloc_fx_rshr64((int64_t)h.hn, (unsigned)(-k));
    const uint64_t den = (uint64_t)a + (uint64_t)c + hv;  /* < 2^63 */
    /* One 128-by-64-bit division: a, c >= 0 (n Sxx >= Sx^2 on integers, kept by the rounding
     * shift) and det <= a c, so det / den <= a c / (a + c) <= min(a, c) < 2^61 whenever a + c > 0;
     * a + c = 0 leaves det = -b^2, < 0 (returned above) since the largest of a, |b|, c has 61 bits.
     * Hence det.hi < den, as lloc_fx_udiv128_u64 needs. Should that ever fail, the largest
     * lambda_min can be is returned, tr / 2 (lambda_min <= lambda_max), the caller's cap. */
    if (det.hi >= den) {
        return lloc_fx_u128_shr(lloc_fx_i128_add(m->m[PRV_MA], m->m[PRV_MC]), 1u);
    }
    uint64_t rem;
    uint64_t q = lloc_fx_udiv128_u64(det.hi, det.lo, den, &rem);
    if (rem >= den - rem) {  /* rounded */
        q++;  /* q < 2^61: no carry */
    }
    return lloc_fx_u128_shl(lloc_fx_i128_from_u64(q), t + 1u);
}

/* the sums of a set's members, its first and last member */
static LLOC_FX_NOINLINE void prv_set_sums(const prv_fx_set_t *set, prv_fx_sums_t *sm, size_t *first_out, size_t *last_out)
{
    const lloc_fx_point_t *pt = set->pt;
    prv_sums_reset(sm, pt[set->k0]);
    size_t first = set->k0;
    size_t last = first;
    bool any = false;
    size_t s;
    size_t e;
    for (size_t k = set->k0; prv_set_run(set, k, &s, &e); k = e + 1u) {
        if (!any) {
            first = s;
            any = true;
        }
        last = e;
        for (size_t j = s; j <= e; ++j) {
            prv_sums_add(sm, pt[j]);
        }
    }
    *first_out = first;
    *last_out = last;
}

/* known: the sums of the set's members when the caller has them (then k0 and k1 are members), or
 * NULL: summed here */
static LLOC_FX_NOINLINE bool prv_fit_line(uint8_t fit, const prv_fx_set_t *set, const prv_fx_sums_t *known, prv_fx_fit_t *f)
{
    prv_fx_sums_t sm;
    size_t first;
    size_t last;
    if (known != NULL) {
        sm = *known;
        first = set->k0;
        last = set->k1;
    } else {
        prv_set_sums(set, &sm, &first, &last);
    }
    if (sm.n < 2u) {
        return false;
    }
    prv_fx_mom_t m;
    prv_moments(&sm, &m);
    prv_fx_line_t l;
    prv_fx_h_t h;
    if (!prv_line_from_moments(fit, &sm, &m, &l, &h)) {
        return false;
    }
    if (l.c < 0) {  /* canonical: rho >= 0 */
        l.nx = -l.nx;
        l.ny = -l.ny;
        l.c = -l.c;
    }
    f->l = l;
    f->n = sm.n;
    f->e0_44 = prv_dot_mean(-l.ny, l.nx, &sm);  /* t . centroid, t = (-ny, nx) */
    const lloc_fx_i128_t tr = lloc_fx_i128_add(m.m[PRV_MA], m.m[PRV_MC]);
    lloc_fx_i128_t ssr = prv_ssr(&m, h);
    const lloc_fx_i128_t half = lloc_fx_u128_shr(tr, 1u);
    if (lloc_fx_i128_cmp(ssr, half) > 0) {
        ssr = half;
    }
    f->ssr = ssr;
    f->suu = lloc_fx_i128_sub(tr, ssr);
    f->hh = lloc_fx_i128_sub(f->suu, ssr);
    f->first = first;
    f->last = last;
    return true;
}

/* p projected onto the line, saturated and counted when beyond Q18.14 */
static void prv_project(const prv_fx_line_t *l, lloc_fx_point_t p, lloc_fx_point_t *out, lloc_fx_stats_t *fx)
{
    const int64_t d = lloc_fx_rshr64(prv_signed_dist44(l, p), 30u);  /* Q14, < 2^32 */
    const int32_t pv[2] = {p.x_mm_q14, p.y_mm_q14};
    const int32_t nv[2] = {l->nx, l->ny};
    int32_t q[2];
    for (unsigned k = 0; k < 2u; ++k) {
        q[k] = lloc_fx_sat32((int64_t)pv[k] - prv_mulr(d, nv[k], 30u), fx);
    }
    out->x_mm_q14 = q[0];
    out->y_mm_q14 = q[1];
}

/* The covariance sums of prv_fit_out over the members (lines.c: same terms), indexed by PRV_CS_*.
 * Each is a 64-bit sum of 32 x 32 -> 64-bit products of factors scaled per segment
 * (prv_fx_cov_scale_t): u to 26 bits from a bound on |u| known before the loop, s^2 to 27 bits
 * from the configuration's bound, u^2 = u u / 2^26, cos in Q26 (< 2 in magnitude, held there and
 * counted otherwise). Every product is then below 2^53 and a sum of n <= LLOC_CFG_MAX_BEAMS < 2^10
 * of them below 2^63 (the formats: prv_cov_scale). */
enum {
    PRV_CS_SU2S2,  /* sum u^2 s^2 */
    PRV_CS_SUS2,   /* sum u s^2 */
    PRV_CS_SS2,    /* sum s^2 */
    PRV_CS_SUC,    /* sum u cos */
    PRV_CS_SU2C,   /* sum u^2 cos */
    PRV_CS_SC,     /* sum cos, Q26 */
    PRV_CS_N
};
typedef struct {
    int64_t v[PRV_CS_N];
} prv_fx_cov_sums_t;
_Static_assert(LLOC_CFG_MAX_BEAMS < 1024u, "the covariance sums: n products below 2^53 each fit 63 bits");

#define PRV_CU_BITS 26u   /* |u| <= 2^26 */
#define PRV_CS2_BITS 27u  /* s^2 < 2^27 */
#define PRV_CC_FRAC 26    /* cos in Q26, |cos| < 2 (2^27) */
#define PRV_CC_MAX 0x07FFFFFFu  /* 2^(PRV_CC_FRAC + 1) - 1: the largest |cos| held (just below 2) */
_Static_assert(PRV_CC_FRAC == 26, "PRV_CC_MAX is 2^(PRV_CC_FRAC + 1) - 1");

/* The per-segment scales of the factors: u = (t . p - e0) / 2^shu, rounded (e0r = e0 less half a
 * step, so that the floor of the shift rounds), s^2 = round(s^2 (Q34) / 2^shs); frac[] the sums'
 * formats for prv_cov. */
typedef struct {
    int64_t e0r;
    uint64_t s2half;
    unsigned shu;
    unsigned shs;
    int32_t sr14;  /* sigma_r when sigma_r1 is 0 (a constant) */
    int32_t frac[PRV_CS_N];
} prv_fx_cov_scale_t;

/* p in the line's frame, Q44: pv[0] = n . p, pv[1] = t . p with t = (-ny, nx) (|.| < 2^62). Inline
 * in both builds: once a point in the covariance sums, where the call and pv through memory cost
 * more than its four multiplies */
LLOC_FX_ALWAYS_INLINE void prv_line_frame(const prv_fx_line_t *l, lloc_fx_point_t p, int64_t *pv)
{
    pv[0] = (int64_t)l->nx * p.x_mm_q14 + (int64_t)l->ny * p.y_mm_q14;
    pv[1] = -(int64_t)l->ny * p.x_mm_q14 + (int64_t)l->nx * p.y_mm_q14;
}

/* sigma_r = sigma_r0 + sigma_r1 r in Q14 for a range r in Q14 (a zero sigma_r1, the default,
 * skips the product: 0 either way) */
static LLOC_FX_OUTLINE int64_t prv_sigma_r(const lloc_lines_fx_cfg_t *cfg, int64_t r14)
{
    return (int64_t)cfg->sigma_r0_mm_q14 + (cfg->sigma_r1_q30 != 0 ? prv_mulr(cfg->sigma_r1_q30, r14, 30u) : 0);
}

/*
 * The scales of prv_fx_cov_scale_t for fit f, from bounds known before the loop:
 * - u: a first pass over the members takes the largest high word of |u| in Q44 (u = t . p - e0,
 *   as prv_cov_run's): |u| <= (m + 1) 2^32 <= 2^(32 + bitlen(m)), within a factor 2 of the largest
 *   (a bound from the moments alone, sum u^2, is sqrt(n) loose: the measured cov aa error rose
 *   from 2e-6 to 5e-6 with it); shu = 6 + bitlen(m) makes |u| <= 2^26 with its rounding.
 * - s^2 = (sigma_r cos)^2 + (sigma_phi t . p)^2 in Q34: a range r < 2^16.5 mm (a scan's 16-bit
 *   range, or |p| of lloc_lines_fx_fit's points) gives sigma_r <= sigma_r0 + 1.5 sigma_r1 2^30 (Q14,
 *   rounded up: < 2^27.4), and |cos| < 2, so |sigma_r cos| < 16 that in Q17 (< 2^31.4); a point
 *   of int32 Q14 coordinates has |t . p| <= |p| < 2^17.5 mm, so |sigma_phi t . p| < 23 sigma_phi
 *   (Q30) in Q17 (< 2^31.2): each a 32-bit magnitude, s^2 below their squares' sum (< 2^63.7,
 *   uint64). The bound is the configuration's (no segment's ranges are known before the loop):
 *   for the defaults (sigma_r1 = sigma_phi = 0) 2 sigma_r0, two bits of slack in the 27.
 */
static LLOC_FX_NOINLINE void prv_cov_scale(const lloc_lines_fx_cfg_t *cfg, const prv_fx_set_t *set, const prv_fx_fit_t *f,
                                           prv_fx_cov_scale_t *sc)
{
    uint32_t m = 0u;
    size_t s;
    size_t e;
    for (size_t k = f->first; prv_set_run(set, k, &s, &e); k = e + 1u) {
        for (size_t j = s; j <= e; ++j) {
            int64_t pv[2];
            prv_line_frame(&f->l, set->pt[j], pv);
            const int32_t hi = (int32_t)lloc_fx_asr64(pv[1] - f->e0_44, 32u);  /* floor(u / 2^32): |.| < 2^31 */
            const uint32_t a = (uint32_t)(hi < 0 ? -(hi + 1) : hi);             /* |u| <= (a + 1) 2^32 */
            m = a > m ? a : m;
        }
    }
    sc->shu = 6u + lloc_fx_u64_bitlen((uint64_t)m);
    sc->e0r = f->e0_44 - (int64_t)((uint64_t)1u << (sc->shu - 1u));
    const uint64_t r1 = (uint32_t)cfg->sigma_r1_q30;
    const uint64_t srm = 16u * ((uint64_t)cfg->sigma_r0_mm_q14 + r1 + r1 / 2u + 1u);
    const uint64_t spm = (uint64_t)cfg->sigma_phi_rad_q30 * 23u + 1u;
    const unsigned bs = lloc_fx_u64_bitlen(srm * srm + spm * spm);  /* < 2^63.6 */
    sc->shs = bs > PRV_CS2_BITS ? bs - PRV_CS2_BITS : 0u;
    sc->s2half = sc->shs > 0u ? (uint64_t)1u << (sc->shs - 1u) : 0u;
    sc->sr14 = cfg->sigma_r0_mm_q14;
    /* u in Q(44 - shu), u^2 in Q(2 qu - 26), s^2 in Q(34 - shs), cos in Q26 */
    const int32_t qu = 44 - (int32_t)sc->shu;
    const int32_t qs = 34 - (int32_t)sc->shs;
    sc->frac[PRV_CS_SU2S2] = 2 * qu - (int32_t)PRV_CU_BITS + qs;
    sc->frac[PRV_CS_SUS2] = qu + qs;
    sc->frac[PRV_CS_SS2] = qs;
    sc->frac[PRV_CS_SUC] = qu + PRV_CC_FRAC;
    sc->frac[PRV_CS_SU2C] = 2 * qu - (int32_t)PRV_CU_BITS + PRV_CC_FRAC;
    sc->frac[PRV_CS_SC] = PRV_CC_FRAC;
}

/* cos = n . p / r in Q26 for the scan's integer range r_mm > 0: round(|n . p| (Q26) / r) by two
 * 32-bit hardware divisions (the 16-bit divisor: the high quotient, then the remainder with the
 * low 16 bits). |cos| >= 2 (a point the de-skew moved by more than its range) is held below 2 and
 * *ovf set. */
LLOC_FX_ALWAYS_INLINE int32_t prv_cos_mm(int64_t pn44, uint32_t r_mm, bool *ovf)
{
    const uint64_t m = ((pn44 < 0 ? (uint64_t)0u - (uint64_t)pn44 : (uint64_t)pn44) >> 18) + (uint64_t)(r_mm / 2u);  /* < 2^44.1 */
    const uint32_t hi = (uint32_t)(m >> 16);
    const uint32_t q1 = hi / r_mm;
    const uint32_t lo = ((hi - q1 * r_mm) << 16) | (uint32_t)(m & 0xFFFFu);  /* remainder < 2^16 */
    uint32_t q = (q1 << 16) + lo / r_mm;
    if (q1 > (PRV_CC_MAX >> 16)) {
        *ovf = true;
        q = PRV_CC_MAX;
    }
    return pn44 < 0 ? -(int32_t)q : (int32_t)q;
}

/* cos in Q26 for a range r14 in Q14 (the points of lloc_lines_fx_fit: r = |p|), as prv_cos_mm */
static LLOC_FX_OUTLINE int32_t prv_cos_q14(int64_t pn44, int64_t r14, bool *ovf)
{
    if (r14 <= 0) {
        return 0;
    }
    const int64_t q = prv_div_round(lloc_fx_asr64(pn44, 4u), (uint32_t)r14);  /* Q40 / Q14 */
    const int64_t lim = (int64_t)PRV_CC_MAX;
    if (q > lim || q < -lim) {
        *ovf = true;
        return (int32_t)(q < 0 ? -lim : lim);
    }
    return (int32_t)q;
}

/* The sums over the members s..e of the set (one run) into *cs, at the scales of *sc; *ovf set when
 * a cosine was held (prv_cos_mm). One call a run, the loop inside: the sums stay in its frame. */
static LLOC_FX_NOINLINE void prv_cov_run(const lloc_lines_fx_cfg_t *cfg, const prv_fx_fit_t *f, const prv_fx_set_t *set, size_t s,
                                         size_t e, const prv_fx_cov_scale_t *sc, prv_fx_cov_sums_t *cs, bool *ovf)
{
    const prv_fx_line_t *l = &f->l;
    for (size_t j = s; j <= e; ++j) {
        const lloc_fx_point_t p = set->pt[j];
        int64_t pv[2];
        prv_line_frame(l, p, pv);  /* n . p = r cos(phi - psi), t . p = r sin(phi - psi) */
        int64_t r14;
        int32_t c26;
        if (set->range_mm != NULL) {
            const uint32_t r = set->range_mm[set->beam[j]];
            r14 = (int64_t)r * LLOC_Q14_ONE;
            c26 = r > 0u ? prv_cos_mm(pv[0], r, ovf) : 0;
        } else {
            r14 = prv_range14(NULL, NULL, j, p);
            c26 = prv_cos_q14(pv[0], r14, ovf);
        }
        /* a zero sigma_r1 or sigma_phi (the defaults) skips its products: the same value */
        const int64_t sr14 = cfg->sigma_r1_q30 != 0 ? prv_sigma_r(cfg, r14) : (int64_t)sc->sr14;  /* < 2^27.4 */
        const int64_t sc17 = lloc_fx_rshr64_hot((int64_t)(int32_t)sr14 * c26, 23u);               /* Q14 Q26 -> Q17 */
        const int64_t sp17 = cfg->sigma_phi_rad_q30 != 0 ? prv_mulr(cfg->sigma_phi_rad_q30, lloc_fx_rshr64(pv[1], 30u), 27u) : 0;
        /* both below 2^31.4 in magnitude, s^2 below 2^63.7 (prv_cov_scale) */
        const uint32_t msc = (uint32_t)(sc17 < 0 ? -sc17 : sc17);
        const uint32_t msp = (uint32_t)(sp17 < 0 ? -sp17 : sp17);
        const uint64_t s2q = (uint64_t)msc * msc + (uint64_t)msp * msp;        /* Q34 mm^2 */
        const int32_t s2 = (int32_t)((s2q + sc->s2half) >> sc->shs);            /* <= 2^27 */
        const int32_t u = (int32_t)lloc_fx_asr64(pv[1] - sc->e0r, sc->shu);    /* t . (p - c), |.| <= 2^26 */
        const int32_t u2 = (int32_t)prv_urshr_hot((int64_t)u * u, 26u);  /* round(u^2 / 2^26) <= 2^26 */
        /* each product below 2^53 (32 x 32 -> 64-bit multiplies), the sums below 2^63 */
        cs->v[PRV_CS_SU2S2] += (int64_t)u2 * s2;
        cs->v[PRV_CS_SUS2] += (int64_t)u * s2;
        cs->v[PRV_CS_SS2] += s2;
        cs->v[PRV_CS_SUC] += (int64_t)u * c26;
        cs->v[PRV_CS_SU2C] += (int64_t)u2 * c26;
        cs->v[PRV_CS_SC] += c26;
    }
}

/*
 * The terms of prv_fit_out's covariance in the mantissa/exponent form (docs/fixed-point.md, "Why a
 * mantissa for the covariance"), in millimetres and radians: the formulas of lines.c, written as
 * one program of mantissa operations on a file of registers (3 bytes an operation where each call
 * written out costs 10 to 14), run by prv_xf_run. The registers below; an input's register is
 * reused for the value computed from it once the input is dead.
 */
enum {
    PRV_X_N,     /* n (points); then the output var psi */
    PRV_X_H,     /* n h (Q28), then h = lambda_max - lambda_min (mm^2); then the output cov(psi, rho) */
    PRV_X_E0,    /* t . centroid (mm) */
    PRV_X_VPSI,  /* sum u^2 s^2, then var psi = sum u^2 s^2 / h^2 */
    PRV_X_CPN,   /* sum u s^2, then cov(psi, nu) = -sum u s^2 / (n h) */
    PRV_X_VNU,   /* sum s^2, then var nu = sum s^2 / n^2 */
    PRV_X_SUC,   /* sum u cos; then the output var rho */
    PRV_X_SC,    /* sum cos, then mean cos */
    PRV_X_LEN,   /* n lambda_max (Q28), then len = sqrt(12 lambda_max) + 1 mm */
    PRV_X_KPSI,  /* sum u^2 cos, then dpsi/dD = -sum u^2 cos / (h len) (the tilt) */
    PRV_X_WB,    /* sigma_bias^2 */
    PRV_X_WT,    /* sigma_tilt^2 */
    PRV_X_JPSI,  /* dpsi/db = -sum u cos / h */
    PRV_X_JRHO,  /* drho/db = e0 dpsi/db + mean cos */
    PRV_X_KRHO,  /* drho/dD = e0 kpsi + sum u cos / (n len) */
    PRV_X_T,     /* scratch */
    PRV_X_D,     /* scratch */
    PRV_X_COUNT
};
enum { PRV_XF_MUL, PRV_XF_DIV, PRV_XF_ADD, PRV_XF_NEG, PRV_XF_SQRT, PRV_XF_K };
/* one operation: x[r] = x[a] op x[b] (x[a] alone for NEG and SQRT; K: x[r] = the integer a); op in
 * the top 3 bits of the first byte, r in its low 5 */
typedef struct {
    uint8_t op_r;
    uint8_t a;
    uint8_t b;
} prv_xf_op_t;
#define PRV_OP(op, r, a, b) {(uint8_t)(((unsigned)(op) << 5) | (unsigned)(r)), (uint8_t)(a), (uint8_t)(b)}
/* *r = a + sigma_b^2 x1 y1 + sigma_t^2 x2 y2 (the correlated range error's two terms; D scratch;
 * r none of a, x2, y2) */
#define PRV_OP_TERMS(r, a, x1, y1, x2, y2)                                                                  \
    PRV_OP(PRV_XF_MUL, PRV_X_D, x1, y1), PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_WB, PRV_X_D),                   \
        PRV_OP(PRV_XF_ADD, r, a, PRV_X_D), PRV_OP(PRV_XF_MUL, PRV_X_D, x2, y2),                           \
        PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_WT, PRV_X_D), PRV_OP(PRV_XF_ADD, r, r, PRV_X_D)

static const prv_xf_op_t PRV_COV_PROG[] = {
    /* the moments' terms */
    PRV_OP(PRV_XF_DIV, PRV_X_H, PRV_X_H, PRV_X_N),            /* h = (n h) / n */
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_H, PRV_X_H),
    PRV_OP(PRV_XF_DIV, PRV_X_VPSI, PRV_X_VPSI, PRV_X_D),      /* sum u^2 s^2 / h^2 */
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_N, PRV_X_H),
    PRV_OP(PRV_XF_DIV, PRV_X_CPN, PRV_X_CPN, PRV_X_D),
    PRV_OP(PRV_XF_NEG, PRV_X_CPN, PRV_X_CPN, 0),              /* -sum u s^2 / (n h) */
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_N, PRV_X_N),
    PRV_OP(PRV_XF_DIV, PRV_X_VNU, PRV_X_VNU, PRV_X_D),        /* sum s^2 / n^2 */
    /* the Jacobians */
    PRV_OP(PRV_XF_DIV, PRV_X_T, PRV_X_SUC, PRV_X_H),
    PRV_OP(PRV_XF_NEG, PRV_X_JPSI, PRV_X_T, 0),               /* dpsi/db = -sum u c / h */
    PRV_OP(PRV_XF_MUL, PRV_X_T, PRV_X_E0, PRV_X_JPSI),
    PRV_OP(PRV_XF_DIV, PRV_X_SC, PRV_X_SC, PRV_X_N),
    PRV_OP(PRV_XF_ADD, PRV_X_JRHO, PRV_X_T, PRV_X_SC),        /* drho/db = e0 dpsi/db + mean c */
    /* a tilt: len = sqrt(12 suu / n) + 1 mm with suu = (n lambda_max) / n */
    PRV_OP(PRV_XF_K, PRV_X_D, 12, 0),
    PRV_OP(PRV_XF_MUL, PRV_X_LEN, PRV_X_LEN, PRV_X_D),
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_N, PRV_X_N),
    PRV_OP(PRV_XF_DIV, PRV_X_LEN, PRV_X_LEN, PRV_X_D),
    PRV_OP(PRV_XF_SQRT, PRV_X_LEN, PRV_X_LEN, 0),
    PRV_OP(PRV_XF_K, PRV_X_D, 1, 0),
    PRV_OP(PRV_XF_ADD, PRV_X_LEN, PRV_X_LEN, PRV_X_D),
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_H, PRV_X_LEN),
    PRV_OP(PRV_XF_DIV, PRV_X_KPSI, PRV_X_KPSI, PRV_X_D),
    PRV_OP(PRV_XF_NEG, PRV_X_KPSI, PRV_X_KPSI, 0),            /* -sum u^2 c / (h len) */
    PRV_OP(PRV_XF_MUL, PRV_X_T, PRV_X_E0, PRV_X_KPSI),
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_N, PRV_X_LEN),
    PRV_OP(PRV_XF_DIV, PRV_X_D, PRV_X_SUC, PRV_X_D),
    PRV_OP(PRV_XF_ADD, PRV_X_KRHO, PRV_X_T, PRV_X_D),         /* e0 kpsi + sum u c / (n len) */
    /* aa, ab, bb of lines.c (N, H, SUC are dead: they take the three outputs) */
    PRV_OP_TERMS(PRV_X_N, PRV_X_VPSI, PRV_X_JPSI, PRV_X_JPSI, PRV_X_KPSI, PRV_X_KPSI),
    PRV_OP(PRV_XF_MUL, PRV_X_T, PRV_X_E0, PRV_X_VPSI),
    PRV_OP(PRV_XF_ADD, PRV_X_T, PRV_X_T, PRV_X_CPN),          /* e0 var psi + cov(psi, nu) */
    PRV_OP_TERMS(PRV_X_H, PRV_X_T, PRV_X_JPSI, PRV_X_JRHO, PRV_X_KPSI, PRV_X_KRHO),
    /* e0^2 var psi + 2 e0 cov_pn + var nu = e0 (e0 var psi + cov_pn) + e0 cov_pn + var nu */
    PRV_OP(PRV_XF_MUL, PRV_X_T, PRV_X_E0, PRV_X_T),
    PRV_OP(PRV_XF_MUL, PRV_X_D, PRV_X_E0, PRV_X_CPN),
    PRV_OP(PRV_XF_ADD, PRV_X_T, PRV_X_T, PRV_X_D),
    PRV_OP(PRV_XF_ADD, PRV_X_T, PRV_X_T, PRV_X_VNU),
    PRV_OP_TERMS(PRV_X_SUC, PRV_X_T, PRV_X_JRHO, PRV_X_JRHO, PRV_X_KRHO, PRV_X_KRHO),
};

static LLOC_FX_NOINLINE void prv_xf_run(lloc_fx_xf_t *x, lloc_fx_stats_t *st)
{
    for (size_t i = 0; i < sizeof PRV_COV_PROG / sizeof PRV_COV_PROG[0]; ++i) {
        const prv_xf_op_t *o = &PRV_COV_PROG[i];
        lloc_fx_xf_t *r = &x[o->op_r & 31u];
        const lloc_fx_xf_t *a = &x[o->a];
        const lloc_fx_xf_t *b = &x[o->b];
        switch (o->op_r >> 5) {
        case PRV_XF_MUL:
            lloc_fx_xf_mul(r, a, b, st);
            break;
        case PRV_XF_DIV:
            lloc_fx_xf_div(r, a, b, st);
            break;
        case PRV_XF_ADD:
            lloc_fx_xf_add(r, a, b, st);
            break;
        case PRV_XF_NEG:
            lloc_fx_xf_neg(r, a);
            break;
        case PRV_XF_SQRT:
            lloc_fx_xf_sqrt(r, a, st);
            break;
        default:
            lloc_fx_xf_from_i64(r, (int64_t)o->a, 0);
            break;
        }
    }
}

/* The covariance sums, then the program's registers in the same memory (one frame for both: the
 * extraction's deepest stack chain runs through here). Sum i is read before register
 * PRV_CS_REG(i) is written over it: prv_cov loads them last first, and no sum's register is one of
 * the sums still to be read (PRV_CS_REG(i) >= i, asserted below). */
typedef union {
    prv_fx_cov_sums_t cs;
    lloc_fx_xf_t x[PRV_X_COUNT];
} prv_fx_cov_mem_t;
_Static_assert(sizeof(int64_t) <= sizeof(lloc_fx_xf_t), "sum i lies below register i");
_Static_assert((int)PRV_X_VPSI >= (int)PRV_CS_SU2S2 && (int)PRV_X_CPN >= (int)PRV_CS_SUS2 &&
                   (int)PRV_X_VNU >= (int)PRV_CS_SS2 && (int)PRV_X_SUC >= (int)PRV_CS_SUC &&
                   (int)PRV_X_KPSI >= (int)PRV_CS_SU2C && (int)PRV_X_SC >= (int)PRV_CS_SC,
               "no sum is overwritten before it is read");

/* the covariance and the range-offset Jacobian into *seg, in their Q formats, from the sums in
 * mem->cs (mem->x afterwards) */
static LLOC_FX_NOINLINE void prv_cov(const lloc_lines_fx_cfg_t *cfg, const prv_fx_fit_t *f, prv_fx_cov_mem_t *mem,
                                 const int32_t *frac, lloc_fx_segment_t *seg, lloc_fx_stats_t *st)
{
    static const uint8_t reg[PRV_CS_N] = {PRV_X_VPSI, PRV_X_CPN, PRV_X_VNU, PRV_X_SUC, PRV_X_KPSI, PRV_X_SC};
    lloc_fx_xf_t *x = mem->x;
    for (unsigned i = (unsigned)PRV_CS_N; i-- > 0u;) {
        const int64_t v = mem->cs.v[i];  /* read before x[reg[i]] is written */
        lloc_fx_xf_from_i64(&x[reg[i]], v, frac[i]);
    }
    lloc_fx_xf_from_i64(&x[PRV_X_N], (int64_t)f->n, 0);
    lloc_fx_xf_from_i128(&x[PRV_X_H], f->hh, 28);
    lloc_fx_xf_from_i64(&x[PRV_X_E0], f->e0_44, 44);
    lloc_fx_xf_from_i128(&x[PRV_X_LEN], f->suu, 28);
    lloc_fx_xf_from_i64(&x[PRV_X_WB], prv_sq_i32(cfg->sigma_bias_mm_q14), 28);
    lloc_fx_xf_from_i64(&x[PRV_X_WT], prv_sq_i32(cfg->sigma_tilt_mm_q14), 28);
    prv_xf_run(x, st);
    seg->cov_psi2_q50 = lloc_fx_xf_to_q(&x[PRV_X_N], 50, st);
    seg->cov_psi_rho_q40 = lloc_fx_xf_to_q(&x[PRV_X_H], 40, st);
    seg->cov_rho2_q28 = lloc_fx_xf_to_q(&x[PRV_X_SUC], 28, st);
    seg->dpsi_db_q40 = lloc_fx_xf_to_q(&x[PRV_X_JPSI], 40, st);
    seg->drho_db_q30 = lloc_fx_xf_to_q(&x[PRV_X_JRHO], 30, st);
}

/* prv_fit_out of lines.c: covariance, psi, end points (the first and last member projected onto
 * the line) into *seg. False when an output does not fit its format (the float build's "not
 * finite"; an end point beyond Q18.14 is a point far off a meaningless fit): then a counter of *fx
 * (never NULL) went up during the call. */
static LLOC_FX_NOINLINE bool prv_fit_out(const lloc_lines_fx_cfg_t *cfg, const prv_fx_set_t *set, const prv_fx_fit_t *f, lloc_fx_segment_t *seg,
                        lloc_fx_stats_t *fx)
{
    const lloc_fx_stats_t before = *fx;  /* 32-bit counters: one call cannot wrap them */
    prv_fx_cov_mem_t mem;
    (void)memset(&mem.cs, 0, sizeof mem.cs);
    size_t s;
    size_t e;
    prv_fx_cov_scale_t sc;
    prv_cov_scale(cfg, set, f, &sc);
    bool ovf = false;
    for (size_t k = f->first; prv_set_run(set, k, &s, &e); k = e + 1u) {
        prv_cov_run(cfg, f, set, s, e, &sc, &mem.cs, &ovf);
    }
    if (ovf) {
        fx->n_overflow++;  /* a cosine held below 2 (prv_cos_mm) */
    }
    prv_cov(cfg, f, &mem, sc.frac, seg, fx);
    seg->psi_bam32 = lloc_fx_atan2((int64_t)f->l.ny, (int64_t)f->l.nx);
    seg->rho_mm_q14 = lloc_fx_sat32(lloc_fx_rshr64(f->l.c, 30u), fx);
    prv_project(&f->l, set->pt[f->first], &seg->p1, fx);
    prv_project(&f->l, set->pt[f->last], &seg->p2, fx);
    seg->n_points = (uint16_t)f->n;
    seg->first_beam = (uint16_t)f->first;  /* point indices; the caller maps them to beams */
    seg->last_beam = (uint16_t)f->last;
    seg->threshold_mm_q14 = 0;
    return fx->n_overflow == before.n_overflow && fx->n_div_zero == before.n_div_zero;
}

static void prv_stats_add(lloc_fx_stats_t *fx, const lloc_fx_stats_t *st)
{
    if (fx != NULL) {
        fx->n_overflow += st->n_overflow;
        fx->n_div_zero += st->n_div_zero;
    }
}

lloc_status_t lloc_lines_fx_fit(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_point_t *pts, size_t n,
                                lloc_fx_segment_t *seg, lloc_fx_stats_t *fx)
{
    if (cfg == NULL || pts == NULL || seg == NULL || n < 2u || n > LLOC_CFG_MAX_BEAMS) {
        return LLOC_ERR_ARG;
    }
    for (size_t k = 0; k < n; ++k) {
        const int32_t v[2] = {pts[k].x_mm_q14, pts[k].y_mm_q14};
        for (unsigned i = 0; i < 2u; ++i) {
            if (!prv_in(v[i], -PRV_MM(65535), PRV_MM(65535))) {
                return LLOC_ERR_ARG;
            }
        }
    }
    const prv_fx_set_t set = {pts, NULL, NULL, NULL, 0u, n - 1u};
    lloc_fx_segment_t s;
    (void)memset(&s, 0, sizeof s);
    prv_fx_fit_t f;
    if (!prv_fit_line(cfg->fit, &set, NULL, &f)) {
        return LLOC_ERR_DEGENERATE;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const bool ok = prv_fit_out(cfg, &set, &f, &s, &st);
    prv_stats_add(fx, &st);
    if (!ok) {
        return LLOC_ERR_OVERFLOW;
    }
    s.first_beam = 0u;
    s.last_beam = 0u;
    *seg = s;
    return LLOC_OK;
}

/* ---- scan -> points ------------------------------------------------------------------------ */

#if LLOC_CFG_FX_LINES_DESKEW
/* The de-skew of one scan, prepared once (lines.c's prv_fx_deskew_t): beam i's time after t_ref is
 * (i mod ns) T + i per_beam - t_ref, per_beam = s T / (N - 1) in Q48 seconds (one rounding, no
 * division per beam). */
typedef struct {
    int64_t rate[3];  /* the motion's vx, vy (mm/s in Q16) and w (rad/s in Q30) */
    int64_t t_ref_q32;
    int64_t sweep_q32;
    int64_t per_beam_q48;
    uint32_t n_sweeps;
} prv_fx_deskew_t;

static int64_t prv_beam_off_q32(const prv_fx_deskew_t *d, uint16_t i)
{
    return (int64_t)(i % d->n_sweeps) * d->sweep_q32 + prv_urshr_hot((int64_t)i * d->per_beam_q48, 16u);  /* i per_beam < 2^49 */
}

/* From the motion: bounds checked (|v| <= 20 m/s, |w| <= 8 rad/s, the timing's ranges), the
 * timing of an N-beam scan. false: outside. */
static bool prv_deskew_prepare(const lloc_lines_fx_motion_t *m, uint16_t nb, prv_fx_deskew_t *d)
{
    const int64_t t_one = (int64_t)4294967296;        /* 1 s in Q32 */
    d->rate[0] = m->vx_mm_s_q16;
    d->rate[1] = m->vy_mm_s_q16;
    d->rate[2] = m->w_rad_s_q30;
    for (unsigned k = 0; k < 3u; ++k) {
        /* 20 m/s in mm/s Q16, 8 rad/s in Q30 */
        const int64_t lim = k < 2u ? (int64_t)20000 * 65536 : (int64_t)8 * LLOC_Q30_ONE;
        if (d->rate[k] < -lim || d->rate[k] > lim) {
            return false;
        }
    }
    if (m->n_sweeps < 1u || m->n_sweeps > 4u || m->sweep_s_q32 <= 0 || m->sweep_s_q32 > t_one || m->fov_share_q30 <= 0 ||
        m->fov_share_q30 > LLOC_Q30_ONE) {
        return false;
    }
    d->sweep_q32 = m->sweep_s_q32;
    d->n_sweeps = m->n_sweeps;
    /* s T: Q30 x Q32 = Q62 (< 2^62) -> Q48, over N - 1 rounded */
    const int64_t st_q48 = prv_mulr(m->fov_share_q30, m->sweep_s_q32, 14u);
    d->per_beam_q48 = nb >= 2u ? prv_div_round(st_q48, nb - 1u) : 0;  /* st_q48 >= 0 */
    /* t_ref: half the latest offset, which is among the last ns beams (lines.c) */
    int64_t hi = 0;
    for (uint16_t k = 0; k < d->n_sweeps && k < nb; ++k) {
        const int64_t o = nb >= 2u ? prv_beam_off_q32(d, (uint16_t)(nb - 1u - k)) : 0;
        hi = o > hi ? o : hi;
    }
    d->t_ref_q32 = lloc_fx_rshr64(hi, 1u);
    /* |tau| <= t_ref (beam 0 and the latest beam are the extremes): the per-point products in 64
     * bits when |tau| |v| and |tau| |w| stay below 2^62 -- any LRF of a sweep below 1.6 s at the
     * bounds' 20 m/s and 8 rad/s; a scan timing beyond that is refused. Each rate on its own:
     * floor(2^62 / a) does not grow with a, so this is the test on the larger of |vx|, |vy|. */
    const int64_t tr = d->t_ref_q32 + 1;
    for (unsigned k = 0; k < 3u; ++k) {
        const int64_t a = d->rate[k] < 0 ? -d->rate[k] : d->rate[k];  /* bounded above */
        if (a != 0 && tr > lloc_fx_sdiv64(4611686018427387904, a)) {  /* 2^62 */
            return false;
        }
    }
    return true;
}

/* Point p of beam i moved to the sensor at t_ref (lines.c's prv_deskew, the same second-order
 * rotation): th = w tau in Q30, cos = 1 - th^2/2. |th| is below 0.2 rad for any real LRF (T of a
 * few tens of ms); beyond 2 rad (the model meaningless) it saturates and is counted. Products:
 * Q30 x Q14 < 2^61; w tau and tau v below 2^62 by prv_deskew_prepare's check. */
static lloc_fx_point_t prv_deskew(const prv_fx_deskew_t *d, uint16_t i, lloc_fx_point_t p, lloc_fx_stats_t *st)
{
    const int64_t tau = prv_beam_off_q32(d, i) - d->t_ref_q32;
    int64_t th = prv_mulr_hot(d->rate[2], tau, 32u);  /* |w tau| < 2^62 (prv_deskew_prepare) */
    if (th > INT32_MAX || th < -(int64_t)INT32_MAX) {  /* |w tau| >= 2 rad: no second-order model */
        st->n_overflow++;
        th = th > 0 ? INT32_MAX : -(int64_t)INT32_MAX;
    }
    /* th in [-INT32_MAX, INT32_MAX], cs in (2^30 - 2^31, 2^30]: both int32, so each product of
     * the rotation is one 32 x 32 -> 64-bit multiply (the same values) */
    const int32_t th32 = (int32_t)th;
    const int32_t cs = (int32_t)((int64_t)LLOC_Q30_ONE - prv_urshr_hot(th * th, 31u));  /* th^2 < 2^62 */
    const int32_t x = p.x_mm_q14;
    const int32_t y = p.y_mm_q14;
    int32_t q[2];
    for (unsigned k = 0; k < 2u; ++k) {
        /* row k of the rotation (cs, -th; th, cs), then the shift tau v (|tau v| < 2^62) */
        const int32_t a = k == 0u ? cs : th32;
        const int32_t b = k == 0u ? -th32 : cs;
        const int64_t v = lloc_fx_rshr64_hot((int64_t)a * x + (int64_t)b * y, 30u) + prv_mulr_hot(tau, d->rate[k], 34u);
        q[k] = (v >= (int64_t)INT32_MIN && v <= (int64_t)INT32_MAX) ? (int32_t)v : lloc_fx_sat32(v, st);  /* counted */
    }
    p.x_mm_q14 = q[0];
    p.y_mm_q14 = q[1];
    return p;
}
#else
typedef struct {
    int64_t unused;  /* no de-skew in this build: prv_points is never given one */
} prv_fx_deskew_t;
#endif

/* ---- the beams' directions: a rotation recurrence ----------------------------------------- */

/*
 * Beam i's direction (cos, sin) of start + i inc (eqs. 17-18). lloc_fx_sincos (some 180
 * instructions on the M3) is taken for a beam only every PRV_DIR_K beam indices (a seed, the
 * exact angle of that beam); between seeds the direction is rotated by the increment once per
 * beam index, skipped beams included (four 32 x 32 -> 64-bit products, a few tens of
 * instructions), so that it follows i, not the count of points. A run of more than PRV_DIR_GAP
 * skipped beams is seeded instead (cheaper than its rotations). Increments above 2^-8 turn (no
 * LRF has one) seed every beam: the values of lloc_fx_sincos as before.
 *
 * The error bound (Q2.30 LSBs, 2^-30; a direction error e moves a point at range r by r e):
 *  - the increment: 1 - cos and sin in Q36 from |inc| in rad in Q36 (|inc| rounded to Q40 turns,
 *    2 pi in Q29, one rounding: 0.95 unit of 2^-36 together) by their series to the fifth power
 *    (remainder below 2^-41 for |inc| <= 2^-8 turn = 0.0245 rad; each term's rounding, 1.2 units
 *    together): each within 2.2 units of 2^-36, 0.035 LSB. The rotation uses one (1 - cos, sin)
 *    pair for both rows, so its error is a scaled rotation: per step at most 0.035 LSB of
 *    |(c, s)| and 0.035 LSB (2^-30 rad) of angle;
 *  - each step rounds c and s once (floor(x + 1/2)): at most 0.5 LSB each, 0.71 LSB as a vector,
 *    both of its radial (|(c, s)|) and its tangential (angle) part;
 *  - so per step at most 0.75 LSB of |(c, s)| and 0.75 LSB of angle; the rotation by the exact
 *    angle keeps the errors' length, so over the K - 1 = 31 steps from a seed at most 23.3 LSB
 *    of each (both 1.4e-6 m at 65 m range), 23.5 LSB as a vector, plus the seed's own error
 *    (lloc_fx_sincos: 0.8 LSB a component, 1.13 as a vector).
 *  - Against lloc_fx_sincos of beam i's own angle (what prv_points took before): also the two
 *    angles' BAM32 rounding (0.5 unit each, 1.57 LSB together) and that call's 0.8 LSB: at most
 *    1.13 + 23.5 + 1.57 + 0.8 = 27.0 LSB a component, 1.6e-6 m at 65 m range (the points' Q14 is
 *    6.1e-8 m; the bounds of issue 16 are 1 mm). test_lines_fx_dir.c checks this bound on whole
 *    scans.
 * Nothing accumulates beyond one seed's K beams: every seed restarts from the exact value.
 */
#define PRV_DIR_K 32                                 /* beam indices per seed */
#define PRV_DIR_GAP 8                                /* skipped beams above which a seed is cheaper */
#define PRV_DIR_INC_MAX ((uint64_t)1 << 40)          /* 2^-8 turn in Q16.48 */
#define PRV_TWO_PI_Q29 ((uint64_t)3373259426u)      /* round(2 pi 2^29), < 2^32 */

typedef struct {
    int32_t omc_q36;  /* 1 - cos inc, Q36 (< 2^25.3) */
    int32_t sin_q36;  /* sin inc, Q36 (|.| < 2^30.7) */
    int32_t c;        /* cos, sin of beam index at, Q2.30 */
    int32_t s;
    int32_t at;       /* the beam index of (c, s) */
    int32_t seed;     /* the beam index of the last seed */
    int32_t k;        /* beam indices per seed: PRV_DIR_K, or 1 (every beam seeded) */
} prv_fx_dir_t;

/* round(v / 2^36), floor(v / 2^36 + 1/2), for a v whose quotient lies in (-2^27, 2^27) (every
 * |v| < 2^62.99): from the high word of v + 2^35 taken modulo 2^64 (the quotient modulo 2^28),
 * sign-extended by an xor and a subtraction; no sign tests. The rotation below and the put-off
 * refits' frame (prv_lazy_ts) round with it. */
LLOC_FX_ALWAYS_INLINE int32_t prv_rnd36(int64_t v)
{
    const uint32_t w = (uint32_t)(((uint64_t)v + ((uint64_t)1u << 35)) >> 36);  /* < 2^28 */
    return (int32_t)(w ^ 0x08000000u) - (int32_t)0x08000000;
}

/* (c, s) rotated by the increment: c - ((1 - cos) c + sin s), s + (sin c - (1 - cos) s). |c|, |s|
 * <= 2^30 + 28 (the bound above): each sum below 2^30.1 2^30.7 < 2^61. */
LLOC_FX_ALWAYS_INLINE void prv_dir_step(prv_fx_dir_t *d)
{
    const int64_t c = d->c;
    const int64_t s = d->s;
    const int32_t dc = prv_rnd36(c * d->omc_q36 + s * d->sin_q36);
    const int32_t ds = prv_rnd36(c * d->sin_q36 - s * d->omc_q36);
    d->c -= dc;
    d->s += ds;
    d->at++;
}

/* The increment's rotation from scan->increment_turn_q48 (the bound above), and no seed yet */
static void prv_dir_init(const lloc_fx_scan_t *scan, prv_fx_dir_t *d)
{
    const int64_t inc = scan->increment_turn_q48;
    const uint64_t mag = inc < 0 ? (uint64_t)0 - (uint64_t)inc : (uint64_t)inc;
    d->c = LLOC_Q30_ONE;
    d->s = 0;
    d->seed = -PRV_DIR_K;  /* beam 0 and any other are seeded first */
    d->at = d->seed;
    d->k = 1;
    d->omc_q36 = 0;
    d->sin_q36 = 0;
    if (mag > PRV_DIR_INC_MAX) {
        return;  /* no LRF: every beam seeded */
    }
    d->k = PRV_DIR_K;
    const uint64_t m40 = (mag + 128u) >> 8;  /* Q40 turns, <= 2^32: m40 2 pi Q29 + 2^32 < 2^64 */
    const int64_t t = (int64_t)((m40 * PRV_TWO_PI_Q29 + ((uint64_t)1 << 32)) >> 33);  /* rad, Q36, < 2^30.7 */
    const int64_t t2 = prv_urshr_hot(t * t, 36u);   /* < 2^25.3 */
    const int64_t t3 = prv_urshr_hot(t * t2, 36u);  /* < 2^20 */
    const int64_t t4 = prv_urshr_hot(t2 * t2, 36u); /* < 2^14.6 */
    const int64_t t5 = prv_urshr_hot(t2 * t3, 36u); /* < 2^9.3 */
    /* sin = t - t^3/6 + t^5/120, 1 - cos = t^2/2 - t^4/24; the quotients of 32-bit values */
    const int64_t sn = t - (int64_t)(((uint32_t)t3 + 3u) / 6u) + (int64_t)(((uint32_t)t5 + 60u) / 120u);
    d->sin_q36 = (int32_t)(inc < 0 ? -sn : sn);
    d->omc_q36 = (int32_t)((((uint32_t)t2 + 1u) / 2u) - (((uint32_t)t4 + 12u) / 24u));
}

/* The direction of beam i (i not below the last call's): a seed, or rotations up to i */
static void prv_dir_at(const lloc_fx_scan_t *scan, prv_fx_dir_t *d, uint16_t i, lloc_q2_30_t dir[2])
{
    const int32_t ii = (int32_t)i;
    if (ii - d->seed >= d->k || ii - d->at > PRV_DIR_GAP) {
        /* the exact angle start + i inc (the increment rounded once, not summed) */
        const int64_t off = lloc_fx_rshr64_hot((int64_t)i * scan->increment_turn_q48, 16u);
        const lloc_bam32_t ang = lloc_fx_angle_add(scan->start_bam32, lloc_fx_bam32_from_i64(off));
        lloc_fx_sincos(ang, &d->s, &d->c);
        d->seed = ii;
        d->at = ii;
    }
    while (d->at < ii) {
        prv_dir_step(d);
    }
    dir[0] = d->c;
    dir[1] = d->s;
}

static LLOC_FX_NOINLINE lloc_status_t prv_points(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                             const prv_fx_deskew_t *dsk, lloc_lines_fx_work_t *w, size_t *n_pts,
                                             lloc_lines_stats_t *st, lloc_fx_stats_t *fx)
{
#if !LLOC_CFG_FX_LINES_DESKEW
    (void)dsk;  /* always NULL without the de-skew */
    (void)fx;
#endif
    const uint16_t nb = scan->n_beams;
    const uint64_t g2 = (uint64_t)prv_sq_i32(cfg->max_gap_mm_q14);  /* Q28, < 2^62 */
    (void)memset(w->gap, 0, ((nb + 31u) / 32u) * sizeof w->gap[0]);
    lloc_fx_point_t prev = {0, 0};
    size_t n = 0;
    prv_fx_dir_t bd;
    prv_dir_init(scan, &bd);
    for (uint16_t i = 0; i < nb; ++i) {
        if (scan->status[i] != LLOC_BEAM_OK) {
            st->n_invalid++;
            continue;
        }
        const int32_t r32 = (int32_t)scan->range_mm[i];  /* 32 x 32 -> 64-bit products */
        if (r32 * LLOC_Q14_ONE < cfg->min_range_mm_q14) {  /* < 2^30 */
            st->n_too_near++;
            continue;
        }
        if (r32 * LLOC_Q14_ONE > cfg->max_range_mm_q14) {
            st->n_too_far++;
            continue;
        }
        lloc_q2_30_t dir[2];  /* eqs. 17-18: (cos, sin) of start + i inc */
        prv_dir_at(scan, &bd, i, dir);
        int32_t xy[2];
        for (unsigned k = 0; k < 2u; ++k) {
            xy[k] = (int32_t)lloc_fx_rshr64_hot((int64_t)r32 * dir[k], 16u);  /* Q30 mm -> Q14, below 2^30.01 (|dir| <= 2^30 + 28) */
        }
        lloc_fx_point_t p = {xy[0], xy[1]};
#if LLOC_CFG_FX_LINES_DESKEW
        if (dsk != NULL) {
            p = prv_deskew(dsk, i, p, fx);
        }
#endif
        if (n > 0u) {
            if (prv_gap2(p, prev) > g2) {
                lloc_bits_set(w->gap, n - 1u);
            }
        }
        w->pt[n] = p;
        w->beam[n] = i;
        prev = p;
        n++;
    }
    (void)memset(w->bits, 0, ((n + 31u) / 32u) * sizeof w->bits[0]);
    st->n_points = (uint16_t)n;
    if (n == 0u) {
        return LLOC_ERR_DEGENERATE;
    }
    lloc_bits_set(w->gap, n - 1u);
    *n_pts = n;
    return LLOC_OK;
}

/*
 * prv_end_off of lines.c: is the end point k an outlier of the fit? The two tests, rearranged so
 * that they need no division and no square root, on exact products (128 bits):
 *  - d > thr / 2 and d^2 > 9 s^2, s^2 = sr^2 pn^2 / r^2 + sphi^2 pt^2:
 *        2 d > thr and d^2 r^2 > 9 ((sr pn)^2 + (sphi pt r)^2);
 *  - the studentised residual: with w = 1 - h_k = ((n - 1) Suu - n^2 u^2) / (n Suu) (n-scaled
 *    moments) and s_(k)^2 = (SSR - d^2 / w) / (n - 3), the test d^2 > 9 w max(s_(k)^2, 0) is
 *        (n + 6) n d^2 > 9 w SSR
 *    (where s_(k)^2 <= 0 both are true, since n > 3).
 */
_Static_assert(LLOC_CFG_MAX_BEAMS <= 65000u, "prv_end_off: (n + 6) n 2^32 must fit 64 bits");
static LLOC_FX_NOINLINE bool prv_end_off(const lloc_lines_fx_cfg_t *cfg, const prv_fx_set_t *set, const prv_fx_fit_t *f, size_t k,
                                     lloc_q18_14_t thr)
{
    const prv_fx_line_t *l = &f->l;
    const lloc_fx_point_t p = set->pt[k];
    const int64_t d = (int64_t)prv_dist(l, p);
    int64_t pv[2];  /* Q44 */
    prv_line_frame(l, p, pv);
    const int64_t ptq = pv[1];
    if (2 * d > (int64_t)thr) {
        const int64_t r = prv_range14(set->range_mm, set->beam, k, p);  /* < 2^31.5 */
        const int64_t sr = prv_sigma_r(cfg, r);
        const int64_t pn = lloc_fx_rshr64(pv[0], 30u);
        const int64_t pt = lloc_fx_rshr64(ptq, 30u);
        /* 9 (a1^2 + a2^2) as (3 a1)^2 + (3 a2)^2, Q56: a1 = sr pn < 2^27 2^31.5 and
         * a2 = (sphi pt) r < 2^28.2 2^31.5 (Q28), so 3 a fits 64 bits; d r < 2^31 2^31.5 */
        const int64_t a1 = prv_mulr(3 * sr, pn, 0u);
        const int64_t a2 = prv_mulr(3 * prv_mulr(cfg->sigma_phi_rad_q30, pt, 30u), r, 0u);
        const lloc_fx_i128_t dr = lloc_fx_u128_mul_u64((uint64_t)(d * r), (uint64_t)(d * r));  /* d, r >= 0 */
        lloc_fx_i128_t s2r2 = lloc_fx_i128_mul_i64(a1, a1);
        lloc_fx_i128_mac_i64(&s2r2, a2, a2);
        if (lloc_fx_u128_cmp(dr, s2r2) > 0) {
            return true;
        }
    }
    if (!(d > PRV_TRIM_FLOOR) || !(f->n > 3u)) {
        return false;
    }
    const int64_t u = lloc_fx_rshr64(ptq - f->e0_44, 30u);
    const int64_t n = (int64_t)f->n;
    const lloc_fx_i128_t nu2 = lloc_fx_u128_mul_u64((uint64_t)(u * u), (uint64_t)(n * n));  /* both below 2^63 */
    const lloc_fx_i128_t nsuu = prv_mul_n(f->suu, f->n);
    const lloc_fx_i128_t lhs = lloc_fx_i128_sub(nsuu, f->suu);  /* (n - 1) Suu */
    if (!(lloc_fx_i128_cmp(lhs, nu2) > 0)) {
        return false;  /* h_k >= 1 */
    }
    /* w 2^32 <= 2^32 (lhs < n Suu), so 9 w32 fits 64 bits and 9 w32 SSR < 2^36 2^80 */
    const lloc_fx_i128_t w32 = lloc_fx_u128_div(lloc_fx_u128_shl(lloc_fx_i128_sub(lhs, nu2), 32u), nsuu, NULL);
    /* (n + 6) n d^2 2^32 as one product: (n + 6) n < 2^32 (n <= LLOC_CFG_MAX_BEAMS, asserted), so
     * its 2^32 multiple fits 64 bits, and the product (< 2^126) is the shifted one exactly */
    const lloc_fx_i128_t left = lloc_fx_u128_mul_u64((uint64_t)(d * d), (uint64_t)((n + 6) * n) << 32);  /* both >= 0 */
    lloc_fx_stats_t dummy;  /* nothing saturates (above) */
    lloc_fx_stats_reset(&dummy);
    const lloc_fx_i128_t right = lloc_fx_i128_mul_i128_i64(f->ssr, 9 * (int64_t)w32.lo, &dummy);
    return lloc_fx_u128_cmp(left, right) > 0;
}

/* Output of one extraction: the array, its fill and the counters. */
typedef struct {
    lloc_fx_segment_t *seg;
    size_t cap;
    size_t *n;
    lloc_lines_stats_t *st;
    lloc_fx_stats_t *fx;
} prv_fx_out_t;

/* ---- the paper's extractor ---------------------------------------------------------------- */

/* The numeric interface of lines_flow_priv.h (its comment), in Q18.14 mm; inline, so that the
 * shared text compiles to the code of before. */
LLOC_FX_ALWAYS_INLINE size_t prv_n2(const lloc_lines_fx_cfg_t *cfg) { return cfg->n2; }
LLOC_FX_ALWAYS_INLINE lloc_q18_14_t prv_cfg_thr(const lloc_lines_fx_cfg_t *cfg) { return cfg->dist_thresh_mm_q14; }
#if LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD
LLOC_FX_ALWAYS_INLINE lloc_q18_14_t prv_cfg_thr_min(const lloc_lines_fx_cfg_t *cfg) { return cfg->dist_thresh_min_mm_q14; }
LLOC_FX_ALWAYS_INLINE lloc_q18_14_t prv_cfg_thr_max(const lloc_lines_fx_cfg_t *cfg) { return cfg->dist_thresh_max_mm_q14; }
/* d dyn_scale: below disTmax (5 m) times at most 10, < 2^30.3 */
LLOC_FX_ALWAYS_INLINE lloc_q18_14_t prv_thr_scaled(const lloc_lines_fx_cfg_t *cfg, lloc_q18_14_t d)
{
    return (lloc_q18_14_t)lloc_fx_rshr64((int64_t)cfg->dyn_scale_q16 * d, 16u);
}
#endif
LLOC_FX_ALWAYS_INLINE uint64_t prv_gap2_max(const lloc_lines_fx_cfg_t *cfg)
{
    return (uint64_t)prv_sq_i32(cfg->max_gap_mm_q14);
}

/* The seed's inliers' sums as the group's less its outliers (exact: the sums are integers, and
 * prv_sums_sub is prv_sums_add's inverse); when every point is an inlier they are the group's
 * sums, whose line l already is, so that refit is skipped (the same sums give the same line). */
LLOC_FX_ALWAYS_INLINE void prv_seed_start(prv_fx_sums_t *in, const prv_fx_sums_t *group, lloc_fx_point_t p)
{
    (void)p;
    *in = *group;
}

LLOC_FX_ALWAYS_INLINE void prv_seed_in(prv_fx_sums_t *in, lloc_fx_point_t p, bool first)
{
    (void)in;
    (void)p;
    (void)first;
}

LLOC_FX_ALWAYS_INLINE void prv_seed_out(prv_fx_sums_t *in, lloc_fx_point_t p) { prv_sums_sub(in, p); }

LLOC_FX_ALWAYS_INLINE bool prv_seed_refit(uint8_t fit, const prv_fx_sums_t *in, size_t n_in, size_t n1, prv_fx_line_t *l)
{
    return n_in >= n1 || prv_sums_line(fit, in, l);
}

/* The members' sums of an LSQ set (prv_emit's sums) are kept up to date, so that no fit sums the
 * members again: a point claimed by the end refinement joins them, a trimmed end leaves them (sums
 * NULL: each fit sums the members). Either way the fits are the same: the sums are integers. */
LLOC_FX_ALWAYS_INLINE void prv_members_claim(prv_fx_sums_t *s, lloc_fx_point_t p) { prv_sums_add(s, p); }

LLOC_FX_ALWAYS_INLINE void prv_members_drop(prv_fx_sums_t *s, lloc_fx_point_t p)
{
    if (s != NULL) {
        prv_sums_sub(s, p);
    }
}

LLOC_FX_ALWAYS_INLINE uint32_t prv_fit_count(const prv_fx_fit_t *f) { return f->n; }

/* h >= 1e-6 m^2 of lines.c is n h >= n 2^28 here (Q28 mm^2) */
LLOC_FX_ALWAYS_INLINE bool prv_fit_thin(const prv_fx_fit_t *f)
{
    const lloc_fx_i128_t h_floor = lloc_fx_i128_from_u64((uint64_t)f->n << 28);  /* n < 2^16 */
    return lloc_fx_i128_cmp(f->hh, h_floor) < 0;
}

LLOC_FX_ALWAYS_INLINE bool prv_fit_emit(const lloc_lines_fx_cfg_t *cfg, const prv_fx_set_t *set, const prv_fx_fit_t *f,
                                        lloc_fx_segment_t *seg, prv_fx_out_t *o)
{
    return prv_fit_out(cfg, set, f, seg, o->fx);
}

LLOC_FX_ALWAYS_INLINE bool prv_seg_short(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_segment_t *seg)
{
    const int64_t dx = (int64_t)seg->p2.x_mm_q14 - seg->p1.x_mm_q14;
    const int64_t dy = (int64_t)seg->p2.y_mm_q14 - seg->p1.y_mm_q14;
    return (uint64_t)(dx * dx) + (uint64_t)(dy * dy) < (uint64_t)prv_sq_i32(cfg->min_length_mm_q14);
}

LLOC_FX_ALWAYS_INLINE void prv_seg_thr(lloc_fx_segment_t *seg, lloc_q18_14_t thr) { seg->threshold_mm_q14 = thr; }

#if LLOC_CFG_LINES_SPLIT_MERGE
/* The farthest point of (s, e) from the chord p_s -> p_e, and whether it is farther than thr:
 * |cross| / len > thr as cross^2 > thr^2 len^2 (exact); a chord of 1e-6 m or less (len^2 <= 268
 * in Q28, the float build's test) compares the distance to p_s instead. */
static bool prv_chord_split(const lloc_lines_fx_work_t *w, size_t s, size_t e, lloc_q18_14_t thr, size_t *kmax)
{
    const lloc_fx_point_t a = w->pt[s];
    const int64_t dx = (int64_t)w->pt[e].x_mm_q14 - a.x_mm_q14;
    const int64_t dy = (int64_t)w->pt[e].y_mm_q14 - a.y_mm_q14;
    const uint64_t len2 = (uint64_t)(dx * dx) + (uint64_t)(dy * dy);
    const bool chord = len2 > 268u;
    lloc_fx_i128_t dmax = lloc_fx_i128_from_u64(0u);
    *kmax = s;
    for (size_t j = s + 1u; j < e; ++j) {
        const int64_t px = (int64_t)w->pt[j].x_mm_q14 - a.x_mm_q14;
        const int64_t py = (int64_t)w->pt[j].y_mm_q14 - a.y_mm_q14;
        const lloc_fx_i128_t d = chord ? lloc_fx_i128_abs(lloc_fx_i128_sub(lloc_fx_i128_mul_i64(dx, py), lloc_fx_i128_mul_i64(dy, px)))
                                       : lloc_fx_i128_from_u64((uint64_t)(px * px) + (uint64_t)(py * py));
        if (lloc_fx_u128_cmp(d, dmax) > 0) {
            dmax = d;
            *kmax = j;
        }
    }
    const lloc_fx_i128_t t2 = lloc_fx_i128_from_u64((uint64_t)prv_sq_i32(thr));
    if (chord) {
        /* dmax < 2^63.5: its square fits */
        const lloc_fx_i128_t d2 = lloc_fx_u128_mul_u64(dmax.lo, dmax.lo);
        const bool big = dmax.hi != 0u;
        return big || lloc_fx_u128_cmp(d2, lloc_fx_u128_mul_u64(t2.lo, len2)) > 0;
    }
    return lloc_fx_u128_cmp(dmax, t2) > 0;
}
#endif /* LLOC_CFG_LINES_SPLIT_MERGE */

#if LLOC_CFG_FX_LINES_LAZY_REFIT
/*
 * ---- the growth's put-off refits (docs/fixed-point.md, "The growth's put-off refits") --------
 *
 * prv_lsq_grow refits the TLS line after every inlier and decides the next point by d <= thr on
 * that line. Here the line of the last refit, the reference (centroid c0, unit normal u0,
 * h0 = lambda_max - lambda_min of its scatter C0), is kept while a bound proves that the line of
 * the current sums decides the next point the same way. In u0's frame (t along the line, s across
 * it, both from c0) the m inliers added since the reference, q_i = (t_i, s_i), change the scatter
 * by C - C0 = sum q_i q_i' - (sum q_i)(sum q_i)' / n (n points now: the parallel axes), and so the
 * direction w = (Cxx - Cyy, 2 Cxy) = (lambda_max - lambda_min)(cos 2phi, sin 2phi), which is
 * (h0, 0) in that frame, by (T, S: the sums of t and s)
 *   along w0:  D_par  = (sum t^2 - T^2 / n) - (sum s^2 - S^2 / n) >= -sum s^2   (Cauchy-Schwarz)
 *   across it: |D_perp| = |2 sum t s - 2 T S / n| <= 2 |sum t s| + 2 |T| |S| / n.
 * Where den = h0 - sum s^2 > 0 the line turned by at most dpsi = atan2(|D_perp|, h0 + D_par) / 2
 * <= |D_perp| / (2 den) and its centroid moved across it by |S| / n, so for a point p at |p - c|
 * from the new centroid |d_now(p) - d_ref(p)| <= dpsi |p - c| + |S| / n. A point whose d_ref is
 * beyond thr by more than that, and 1/16 mm for the roundings (the reference's and the refit's
 * distances are each within 2^-10 mm of their exact values: 2^-28.6 rad at 2^18.5 mm), is decided
 * without the refit; any other point gets the refit, which becomes the reference. den above 2^-38
 * of the trace also proves that each refit put off would have found a line (|w| >= den, and
 * prv_line_from_moments asks for 2^-46 of the trace, prv_h_above): the line refitted when the
 * growth ends is the one of refitting every inlier. Where a refit fails (an isotropic cloud; no
 * scan has one) the inliers since the reference are refitted one by one as prv_lsq_grow does, and
 * the rest of the growth refits every inlier. The slope fit (its line is not the scatter's axis)
 * refits every inlier.
 *
 * Arithmetic: t, s in Q8 mm (|t| < 2^26.5 for int32 Q14 points; an inlier's |s| <= thr + 1 unit,
 * thr <= 5000 mm < 2^20.3), at most PRV_LAZY_MAX_M inliers a reference: the sums and products
 * below 2^62 in int64. Each rounded t, s is within 0.75 of a unit of its value in the reference's
 * computed frame (0.5 the rounding, 0.16 its normal's length error, 2^-29.1 (prv_unit: 1.3 a
 * component) at 2^26.5 units), which moves a point's s^2 by at most 1.5 |s| + 0.6 and its t s by
 * 0.75 (|t| + |s|) + 0.6 (the sum e1 bounds both), T and S by 0.75 m. That frame is the exact one
 * turned by at most 2^-28.6 rad (prv_line_from_moments) and scaled by 1 +- 2^-29.1: with
 * |C - C0| <= 2 sum |q|^2 (sum t^2 + s^2: sr), D_par and D_perp move by at most (2^-27.6 + 2^-28.1)
 * 2 sr < 2^-25 sr (the frame term), a distance by 2^-10 mm (in the 1/16 mm), |S| / n by 0.35 of a
 * unit (in qs's one). Every such term is added against the proof; the last test,
 * num |p - c| < 2 den g, is exact (96-bit products).
 */
#define PRV_LAZY_MAX_M 256u  /* inliers a reference may lag (the sums' bounds above) */
#define PRV_LAZY_EPS8 16     /* 1/16 mm in Q8: the roundings' allowance on a distance */

/* the sums over the inliers since the reference (all zero at a reference) */
typedef struct {
    int64_t sp;       /* sum t s (Q16) */
    int64_t ss2;      /* sum s^2 (Q16) */
    int64_t sr;       /* sum t^2 + s^2 (Q16) */
    int64_t st;       /* T = sum t (Q8) */
    int64_t e1;       /* sum 2 (|t| + |s| + 1): the roundings of t s and s^2 (Q16) */
    int32_t ss;       /* S = sum s (Q8; |.| < 2^28.3: an inlier's |s| <= thr + 1 unit) */
    uint32_t m;       /* their number */
} prv_fx_lazy_sums_t;

typedef struct {
    int64_t e0;       /* t . c0 of the reference, Q44 (its line's c is u0 . c0) */
    int64_t h_lb;     /* h0 in Q16 mm^2, rounded down (held at 2^61) */
    int64_t tr_ub;    /* the trace of C0 in Q16 mm^2, rounded up (above 2^61: no proof) */
    prv_fx_lazy_sums_t a;
    /* the figures the next point's test shares (prv_lazy_state) */
    int32_t dct;      /* round(T / n), the centroid's move along the line (Q8; |.| < 2^26.5) */
    uint64_t num;     /* |D_perp| from above (Q16) */
    uint64_t den2;    /* 2 den (Q16; 0: no proof) */
    uint32_t qs;      /* |S| / n from above, Q8 */
    int32_t s8;       /* the last point's s and t, when have_ts */
    int32_t t8;
    size_t ref_last;  /* the last inlier at the reference */
    bool have_ts;     /* s8, t8 are the point being decided, in this reference's frame */
    bool every;       /* refit every inlier: the slope fit, or after a refit found no line */
} prv_fx_lazy_t;

/* v 2^e for a non-negative v < 2^32 (e < 0: rounded down), held at 2^61 */
static int64_t prv_lazy_pow2(uint32_t v, int32_t e)
{
    const int64_t cap = (int64_t)((uint64_t)1u << 61);
    if (e < 0) {
        return e <= -32 ? 0 : (int64_t)(v >> (unsigned)(-e));
    }
    return (e > 29 || ((uint64_t)v << (unsigned)e) >= (uint64_t)cap) ? cap : (int64_t)((uint64_t)v << (unsigned)e);
}

/* the trace of the scatter from above, Q16 (tr: n times it in Q28, < 2^96): the top 32 bits of
 * tr rounded up, over n rounded up */
static int64_t prv_lazy_trace(lloc_fx_i128_t tr, uint32_t n)
{
    const unsigned b = lloc_fx_u128_bitlen(tr);
    const unsigned k = b > 32u ? b - 32u : 0u;
    const uint64_t top = lloc_fx_u128_shr_hot(tr, k).lo + 1u;  /* > tr / 2^k, <= 2^32 */
    return prv_lazy_pow2((uint32_t)((top + n - 1u) / n), (int32_t)k - 12) + 1;
}

LLOC_FX_ALWAYS_INLINE uint64_t prv_lazy_abs(int64_t v) { return v < 0 ? (uint64_t)0u - (uint64_t)v : (uint64_t)v; }

/* The figures of the next point's test from the sums, for n points (the comment above) */
static LLOC_FX_NOINLINE void prv_lazy_state(prv_fx_lazy_t *lz, uint32_t n)
{
    const prv_fx_lazy_sums_t *a = &lz->a;
    const uint32_t as = (uint32_t)(a->ss < 0 ? -a->ss : a->ss);  /* < 2^28.3 */
    lz->qs = (as + n - 1u) / n + 1u;                              /* >= (|S| + 0.75 m) / n */
    lz->dct = (int32_t)prv_div_round(a->st, n);  /* |T| / n <= max |t| < 2^26.5 */
    const int64_t frame = (int64_t)((uint64_t)a->sr >> 25) + 1;  /* sr >= 0: 2^-25 sum |q|^2, above */
    /* h0 + D_par from below: h0 - sum s^2, less the roundings of s^2 and the frame's; a trace
     * beyond 2^61 (not met by int32 points: below 2^60 for 722 of them) proves nothing */
    const int64_t cap = (int64_t)((uint64_t)1u << 61);
    const int64_t den = lz->h_lb - a->ss2 - a->e1 - frame;
    const bool ok = lz->tr_ub <= cap && den > 0 && den > (int64_t)((uint64_t)(lz->tr_ub + a->sr + a->e1) >> 38);  /* each >= 0 */
    lz->den2 = ok ? 2u * (uint64_t)den : 0u;
    /* |D_perp| from above: 2 |sum t s| with its roundings, 2 (|T| + m) (|S| + m) / n, the frame */
    lz->num = 2u * prv_lazy_abs(a->sp) + (uint64_t)a->e1 + 2u * (prv_lazy_abs(a->st) + a->m) * lz->qs + (uint64_t)frame;
}

/* The line of the sums s (a refit, as prv_sums_line's) into *l, and it the reference; false (l
 * and the reference untouched) when there is none */
static LLOC_FX_NOINLINE bool prv_lazy_ref(prv_fx_lazy_t *lz, const prv_fx_sums_t *s, prv_fx_line_t *l)
{
    prv_fx_mom_t mo;
    prv_fx_h_t h;
    prv_fx_line_t ln;
    if (!prv_sums_line_mh(LLOC_LINES_FIT_TLS, s, &ln, &mo, &h)) {
        return false;
    }
    *l = ln;
    /* n h0 >= (hn - 2) 2^shift in Q28 (hn >= 2^30 is floor(|(u, v)|) of the 31-bit direction,
     * each component within half a unit: prv_norm2), so h0 >= floor((hn - 2) / n) 2^(shift - 12)
     * in Q16 */
    lz->h_lb = prv_lazy_pow2((h.hn - 2u) / s->n, h.shift - 12);
    lz->tr_ub = prv_lazy_trace(lloc_fx_i128_add_hot(mo.m[PRV_MA], mo.m[PRV_MC]), s->n);
    lz->e0 = prv_dot_mean(-ln.ny, ln.nx, s);  /* t = (-ny, nx) */
    (void)memset(&lz->a, 0, sizeof lz->a);
    lz->den2 = 0u;  /* no figures yet: prv_lazy_state sets them with the first inlier */
    lz->have_ts = false;
    return true;
}

/* p in the reference's frame, Q8 mm: s = u0 . p - u0 . c0, t = t0 . p - t0 . c0 (|.| < 2^26.5),
 * each within half a unit (prv_rnd36: a tie rounds up; the bound needs no more) */
LLOC_FX_ALWAYS_INLINE void prv_lazy_ts(prv_fx_lazy_t *lz, const prv_fx_line_t *l, lloc_fx_point_t p)
{
    int64_t pv[2];
    prv_line_frame(l, p, pv);  /* each below 2^61.5, as c and e0: the differences fit */
    lz->s8 = prv_rnd36(pv[0] - l->c);
    lz->t8 = prv_rnd36(pv[1] - lz->e0);
    lz->have_ts = true;
}

/* The decision on p of the line of the current sums, from the reference *l and the figures of
 * prv_lazy_state: 1 in, -1 out, 0 not proven */
static LLOC_FX_NOINLINE int prv_lazy_decide(prv_fx_lazy_t *lz, const prv_fx_line_t *l, lloc_fx_point_t p, lloc_q18_14_t thr)
{
    prv_lazy_ts(lz, l, p);
    if (lz->den2 == 0u) {
        return 0;
    }
    /* in 32 bits: s, t and the centroid's move below 2^26.5, |S| / n below 2^20.4 */
    const uint32_t d8 = (uint32_t)(lz->s8 < 0 ? -lz->s8 : lz->s8);
    const int32_t dt = lz->t8 - lz->dct;
    /* |p - c| from above: along the line from the moved centroid, across it |s| + |S| / n, and the
     * roundings (< 2^28.2) */
    const uint32_t r = (uint32_t)(dt < 0 ? -dt : dt) + d8 + lz->qs + 5u;
    const uint32_t cs = lz->qs + (uint32_t)PRV_LAZY_EPS8;  /* |S| / n and the allowance */
    const uint32_t lo = (uint32_t)thr >> 6;                 /* thr (> 0) rounded down, Q8 */
    const uint32_t hi = ((uint32_t)thr + 63u) >> 6;         /* up */
    int dec;
    uint32_t g;
    if (d8 + cs < lo) {
        dec = 1;  /* in: d_ref + M <= thr */
        g = lo - d8 - cs;
    } else if (d8 > hi + cs) {
        dec = -1;  /* out: d_ref - M > thr */
        g = d8 - hi - cs;
    } else {
        return 0;
    }
    /* M - cs = dpsi |p - c| <= num r / den2 < g (g < 2^27) */
    return lloc_fx_u128_cmp(lloc_fx_u128_mul_u64(lz->num, r), lloc_fx_u128_mul_u64(lz->den2, g)) < 0 ? dec : 0;
}

/* Each inlier after the reference (the set bits of (ref_last, last]) refitted in turn, as
 * prv_lsq_grow does: *l the line that gives; from now on every inlier refits */
static LLOC_FX_NOINLINE void prv_lazy_replay(prv_fx_lazy_t *lz, const lloc_lines_fx_work_t *w, const prv_fx_sums_t *s,
                                             prv_fx_line_t *l, size_t last)
{
    prv_fx_sums_t r = *s;
    for (size_t k = lz->ref_last + 1u; k <= last; ++k) {
        if (lloc_bits_get(w->bits, k)) {
            prv_sums_sub(&r, w->pt[k]);
        }
    }
    for (size_t k = lz->ref_last + 1u; k <= last; ++k) {
        if (lloc_bits_get(w->bits, k)) {
            prv_sums_add(&r, w->pt[k]);
            prv_fx_line_t ln;
            if (prv_sums_line(LLOC_LINES_FIT_TLS, &r, &ln)) {
                *l = ln;
            }
        }
    }
    lz->every = true;
}

/* The refit put off: *l the line of the current sums, the new reference (or the replay) */
static void prv_lazy_rebase(prv_fx_lazy_t *lz, const lloc_lines_fx_work_t *w, const prv_fx_sums_t *s, prv_fx_line_t *l,
                            size_t last)
{
    if (prv_lazy_ref(lz, s, l)) {
        lz->ref_last = last;
    } else {
        prv_lazy_replay(lz, w, s, l, last);
    }
}

/* The seed's line is the one of its sums (prv_seed_refit): the first reference */
static void prv_lazy_start(uint8_t fit, prv_fx_lazy_t *lz, const prv_fx_sums_t *s, prv_fx_line_t *l, size_t last)
{
    lz->ref_last = last;
    lz->every = fit != LLOC_LINES_FIT_TLS || !prv_lazy_ref(lz, s, l);
}

static bool prv_lazy_in(prv_fx_lazy_t *lz, const lloc_lines_fx_work_t *w, const prv_fx_sums_t *s, prv_fx_line_t *l, size_t last,
                        lloc_q18_14_t thr, lloc_fx_point_t p)
{
    lz->have_ts = false;
    if (!lz->every && lz->a.m != 0u) {
        if (lz->a.m < PRV_LAZY_MAX_M) {
            const int dec = prv_lazy_decide(lz, l, p, thr);
            if (dec != 0) {
                return dec > 0;
            }
        }
        prv_lazy_rebase(lz, w, s, l, last);  /* the reference moves: p's s, t are taken again */
    }
    return prv_dist(l, p) <= thr;  /* the line of the current sums, or (every) prv_lsq_grow's */
}

/* p joined the sums s */
static void prv_lazy_add(uint8_t fit, prv_fx_lazy_t *lz, const prv_fx_sums_t *s, prv_fx_line_t *l, lloc_fx_point_t p)
{
    if (lz->every) {
        prv_fx_line_t ln;
        if (prv_sums_line(fit, s, &ln)) {
            *l = ln;
        }
        return;
    }
    if (!lz->have_ts) {
        prv_lazy_ts(lz, l, p);
    }
    /* |t|, |s| < 2^26.5: each product one 32 x 32 -> 64-bit multiply, |t| + |s| in 32 bits */
    const int32_t t8 = lz->t8;
    const int32_t s8 = lz->s8;
    prv_fx_lazy_sums_t *a = &lz->a;
    const int64_t tt = (int64_t)t8 * t8;
    const int64_t ss = (int64_t)s8 * s8;
    a->sp += (int64_t)t8 * s8;
    a->ss2 += ss;
    a->sr += tt + ss;
    a->st += t8;
    a->ss += s8;
    const uint32_t at = (uint32_t)(t8 < 0 ? -t8 : t8);
    const uint32_t as = (uint32_t)(s8 < 0 ? -s8 : s8);
    a->e1 += (int64_t)(2u * (at + as + 1u));  /* < 2^28.6 */
    a->m++;
    prv_lazy_state(lz, s->n);
}

static void prv_lazy_end(prv_fx_lazy_t *lz, const lloc_lines_fx_work_t *w, const prv_fx_sums_t *s, prv_fx_line_t *l, size_t last)
{
    if (!lz->every && lz->a.m != 0u) {
        prv_lazy_rebase(lz, w, s, l, last);
    }
}
#define LLOC_LINES_FLOW_LAZY 1
#define LLOC_LINES_FLOW_LAZY_T prv_fx_lazy_t
#else
#define LLOC_LINES_FLOW_LAZY 0
#endif /* LLOC_CFG_FX_LINES_LAZY_REFIT */

/* prv_emit, prv_select, prv_lsq_seed, prv_lsq_grow, prv_lsq; prv_split_merge */
#define LLOC_LINES_FLOW_CFG lloc_lines_fx_cfg_t
#define LLOC_LINES_FLOW_WORK lloc_lines_fx_work_t
#define LLOC_LINES_FLOW_POINT lloc_fx_point_t
#define LLOC_LINES_FLOW_SUMS prv_fx_sums_t
#define LLOC_LINES_FLOW_LINE prv_fx_line_t
#define LLOC_LINES_FLOW_SET prv_fx_set_t
#define LLOC_LINES_FLOW_FIT prv_fx_fit_t
#define LLOC_LINES_FLOW_SEG lloc_fx_segment_t
#define LLOC_LINES_FLOW_OUT prv_fx_out_t
#define LLOC_LINES_FLOW_DIST lloc_q18_14_t
#define LLOC_LINES_FLOW_GAP2 uint64_t
#define LLOC_LINES_FLOW_DYNAMIC LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD
#define LLOC_LINES_FLOW_NOINLINE LLOC_FX_NOINLINE
#include "lines_flow_priv.h"

/* ---- split and merge: lines_flow_priv.h (prv_chord_split above it) ------------------------ */

/* ---- entry point ---------------------------------------------------------------------------- */

static bool prv_scan_ok(const lloc_fx_scan_t *scan)
{
    if (scan->n_beams == 0u || scan->n_beams > LLOC_CFG_MAX_BEAMS || scan->increment_turn_q48 == 0) {
        return false;
    }
    const int64_t inc = scan->increment_turn_q48;
    const uint64_t mag = inc < 0 ? (uint64_t)0 - (uint64_t)inc : (uint64_t)inc;
    /* |inc| (n - 1) <= one turn + 1e-3 rad; |inc| above a turn fails on its own */
    return mag <= (uint64_t)PRV_FOV_MAX && mag * (uint64_t)(scan->n_beams - 1u) <= (uint64_t)PRV_FOV_MAX;
}

/* The usable points (prv_points), each beam de-skewed for a moving sensor (LLOC_ERR_RANGE when its
 * motion cannot be). Out of line: the de-skew's terms are not on the chain of the fits. */
static LLOC_FX_NOINLINE lloc_status_t prv_points_at(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                                const lloc_lines_fx_motion_t *motion, lloc_lines_fx_work_t *work,
                                                size_t *n_pts, lloc_lines_stats_t *st, lloc_fx_stats_t *fx)
{
    prv_fx_deskew_t dsk;
    /* a sensor at rest needs no de-skew: the same points, without the work (lines.c) */
    const bool moving = motion != NULL && (motion->vx_mm_s_q16 != 0 || motion->vy_mm_s_q16 != 0 ||
                                           motion->w_rad_s_q30 != 0);
#if LLOC_CFG_FX_LINES_DESKEW
    if (moving && !prv_deskew_prepare(motion, scan->n_beams, &dsk)) {
        return LLOC_ERR_RANGE;
    }
#else
    if (moving) {
        return LLOC_ERR_RANGE;  /* no de-skew in this build (LLOC_CFG_FX_LINES_DESKEW 0) */
    }
#endif
    return prv_points(cfg, scan, moving ? &dsk : NULL, work, n_pts, st, fx);
}

lloc_status_t lloc_lines_fx_extract_moving(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                           const lloc_lines_fx_motion_t *motion, lloc_lines_fx_work_t *work,
                                           lloc_fx_segment_t *out, size_t cap, size_t *n_out,
                                           lloc_lines_stats_t *stats, lloc_fx_stats_t *fx)
{
    lloc_lines_stats_t st;
    (void)memset(&st, 0, sizeof st);
    if (stats != NULL) {
        *stats = st;
    }
    if (n_out != NULL) {
        *n_out = 0;
    }
    if (cfg == NULL || scan == NULL || work == NULL || n_out == NULL || (out == NULL && cap > 0u)) {
        return LLOC_ERR_ARG;
    }
    if (lloc_lines_fx_cfg_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    if (!prv_scan_ok(scan)) {
        return LLOC_ERR_ARG;
    }
    lloc_fx_stats_t fst;
    lloc_fx_stats_reset(&fst);
    size_t n_pts = 0;
    lloc_status_t rc = prv_points_at(cfg, scan, motion, work, &n_pts, &st, &fst);  /* RANGE: no count, no point */
    prv_fx_out_t o = {out, cap, n_out, &st, &fst};
    if (rc == LLOC_OK) {
#if LLOC_CFG_LINES_SPLIT_MERGE
        if (cfg->algorithm == LLOC_LINES_ALGO_SPLIT_MERGE) {
            prv_split_merge(cfg, work, scan->range_mm, n_pts, &o);
        } else
#endif
        {
            prv_lsq(cfg, work, scan->range_mm, n_pts, &o);
        }
        if (lloc_fx_stats_status(&fst) != LLOC_OK) {
            rc = LLOC_ERR_OVERFLOW;
        } else {
            rc = st.n_full > 0u ? LLOC_ERR_FULL : LLOC_OK;
        }
    }
    prv_stats_add(fx, &fst);
    if (stats != NULL) {
        *stats = st;
    }
    return rc;
}

lloc_status_t lloc_lines_fx_extract(const lloc_lines_fx_cfg_t *cfg, const lloc_fx_scan_t *scan,
                                    lloc_lines_fx_work_t *work, lloc_fx_segment_t *out, size_t cap, size_t *n_out,
                                    lloc_lines_stats_t *stats, lloc_fx_stats_t *fx)
{
    return lloc_lines_fx_extract_moving(cfg, scan, NULL, work, out, cap, n_out, stats, fx);
}
