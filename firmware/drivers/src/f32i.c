/* binary32 arithmetic on bit patterns, integers only (f32i.h). Each operation computes the exact
 * result (or one with a sticky bit standing for the rest, below the rounding position) as an
 * integer times a power of two and rounds it once with lloc_fx_f32_bits_from_q (wire_fx.h:
 * correctly rounded, ties to even, subnormals, beyond FLT_MAX infinity, zero as +0), of the
 * magnitude; the sign is put on afterwards, so a zero keeps the sign IEEE gives it. */
#include "lineloc/f32i.h"

#include "lineloc/fixed.h"
#include "lineloc/wire_fx.h"

#define PRV_SIGN 0x80000000u
#define PRV_MAG 0x7FFFFFFFu
#define PRV_INF 0x7F800000u
#define PRV_PI 0x40490FDBu      /* LLOC_PI in binary32, 3.14159274 */
#define PRV_TWO_PI 0x40C90FDBu  /* LLOC_TWO_PI, 6.28318548 */

static bool prv_nan(uint32_t a) { return (a & PRV_MAG) > PRV_INF; }
static bool prv_inf(uint32_t a) { return (a & PRV_MAG) == PRV_INF; }

/* the significand of a finite value: |a| = m 2^e, m < 2^24 */
static uint32_t prv_sig(uint32_t a, int32_t *e)
{
    const uint32_t bexp = (a >> 23) & 0xFFu;
    const uint32_t f = a & 0x7FFFFFu;
    *e = bexp == 0u ? -149 : (int32_t)bexp - 150;
    return bexp == 0u ? f : (f | 0x800000u);
}

/* the same, normalised to m in [2^23, 2^24) (a is finite and not zero) */
static uint32_t prv_sig_norm(uint32_t a, int32_t *e)
{
    uint32_t m = prv_sig(a, e);
    while (m < 0x800000u) {
        m <<= 1u;
        (*e)--;
    }
    return m;
}

/* mag 2^e (mag < 2^63) rounded once, with the sign bit sign */
static uint32_t prv_round(uint32_t sign, uint64_t mag, int32_t e)
{
    return lloc_fx_f32_bits_from_q((int64_t)mag, (int)-e) | sign;
}

uint32_t lloc_f32i_add(uint32_t a, uint32_t b)
{
    if (prv_nan(a) || prv_nan(b) || (prv_inf(a) && prv_inf(b) && ((a ^ b) & PRV_SIGN) != 0u)) {
        return LLOC_F32I_QNAN;
    }
    if (prv_inf(a) || prv_inf(b)) {
        return prv_inf(a) ? a : b;
    }
    if ((b & PRV_MAG) > (a & PRV_MAG)) {  /* a the larger magnitude, so ea >= eb */
        const uint32_t t = a;
        a = b;
        b = t;
    }
    int32_t ea;
    int32_t eb;
    const uint32_t ma = prv_sig(a, &ea);
    const uint32_t mb = prv_sig(b, &eb);
    /* a's significand at 2^38 (< 2^62); b's aligned to it exactly when the exponents differ by
     * at most 38, else (a is then normal: its significand >= 2^23) b is below 2^23 units of
     * 2^(ea - 38), far below half a unit of the result (>= 2^36): one sticky unit rounds the same */
    const int32_t gap = ea - eb;
    const uint32_t d = (uint32_t)gap;
    const uint64_t ua = (uint64_t)ma << 38u;
    uint64_t ub = (mb != 0u) ? 1u : 0u;
    if (d <= 38u) {
        const uint32_t sh = 38u - d;
        ub = (uint64_t)mb << sh;
    }
    int64_t va = (int64_t)ua;
    int64_t vb = (int64_t)ub;
    if ((a & PRV_SIGN) != 0u) {
        va = -va;
    }
    if ((b & PRV_SIGN) != 0u) {
        vb = -vb;
    }
    const int64_t s = va + vb;
    if (s == 0) {
        return a & b & PRV_SIGN;  /* an exact zero is +0 but for (-0) + (-0) */
    }
    const uint64_t us = (uint64_t)s;
    return prv_round(s < 0 ? PRV_SIGN : 0u, s < 0 ? 0u - us : us, ea - 38);
}

uint32_t lloc_f32i_mul(uint32_t a, uint32_t b)
{
    const uint32_t sign = (a ^ b) & PRV_SIGN;
    if (prv_nan(a) || prv_nan(b)) {
        return LLOC_F32I_QNAN;
    }
    if (prv_inf(a) || prv_inf(b)) {
        return ((a & PRV_MAG) == 0u || (b & PRV_MAG) == 0u) ? LLOC_F32I_QNAN : (sign | PRV_INF);
    }
    int32_t ea;
    int32_t eb;
    const uint32_t ma = prv_sig(a, &ea);
    const uint32_t mb = prv_sig(b, &eb);
    return prv_round(sign, (uint64_t)ma * mb, ea + eb);  /* exact: < 2^48 */
}

uint32_t lloc_f32i_div(uint32_t a, uint32_t b)
{
    const uint32_t sign = (a ^ b) & PRV_SIGN;
    const bool za = (a & PRV_MAG) == 0u;
    const bool zb = (b & PRV_MAG) == 0u;
    if (prv_nan(a) || prv_nan(b) || (prv_inf(a) && prv_inf(b)) || (za && zb)) {
        return LLOC_F32I_QNAN;
    }
    if (prv_inf(a) || zb) {
        return sign | PRV_INF;
    }
    if (prv_inf(b) || za) {
        return sign;
    }
    int32_t ea;
    int32_t eb;
    const uint32_t ma = prv_sig_norm(a, &ea);
    const uint32_t mb = prv_sig_norm(b, &eb);
    /* ma / mb in (1/2, 2) by long division: q = floor(ma 2^26 / mb) in [2^25, 2^27), r < 2 mb */
    uint32_t r = ma;
    uint32_t q = 0u;
    for (unsigned i = 0u; i < 27u; ++i) {
        q <<= 1u;
        if (r >= mb) {
            r -= mb;
            q |= 1u;
        }
        r <<= 1u;
    }
    const uint64_t mag = ((uint64_t)q << 1u) | (r != 0u ? 1u : 0u);  /* the remainder as sticky */
    return prv_round(sign, mag, ea - eb - 27);
}

uint32_t lloc_f32i_sqrt(uint32_t a)
{
    if ((a & PRV_MAG) == 0u) {
        return a;  /* sqrt(-0) = -0 */
    }
    if (prv_nan(a) || (a & PRV_SIGN) != 0u) {
        return LLOC_F32I_QNAN;
    }
    if (prv_inf(a)) {
        return a;
    }
    int32_t e;
    uint32_t m = prv_sig_norm(a, &e);
    if (((uint32_t)e & 1u) != 0u) {
        m <<= 1u;  /* e even: m in [2^23, 2^25) */
        e--;
    }
    /* sqrt(m 2^30) in [2^26.5, 2^27.5): the root floored, the remainder as sticky (never a tie) */
    const uint64_t x = (uint64_t)m << 30u;
    const uint32_t root = lloc_fx_isqrt64(x);
    const uint64_t mag = ((uint64_t)root << 1u) | ((uint64_t)root * root != x ? 1u : 0u);
    return prv_round(0u, mag, (e - 30) / 2 - 1);
}

uint32_t lloc_f32i_floor(uint32_t a)
{
    const uint32_t bexp = (a >> 23) & 0xFFu;
    if (bexp >= 150u) {
        return a;  /* an integer already (or Inf, NaN) */
    }
    if (bexp < 127u) {  /* |a| < 1: +-0, or -1 for a negative non-zero value */
        return ((a & PRV_SIGN) != 0u && (a & PRV_MAG) != 0u) ? 0xBF800000u : (a & PRV_SIGN);
    }
    const uint32_t frac = 0x7FFFFFu >> (bexp - 127u);
    if ((a & frac) == 0u) {
        return a;
    }
    /* truncated; a negative one a unit further from zero (a carry into the exponent is the
     * next binade's pattern) */
    const uint32_t t = a & ~frac;
    return (a & PRV_SIGN) != 0u ? t + frac + 1u : t;
}

uint32_t lloc_f32i_from_i64(int64_t v) { return lloc_fx_f32_bits_from_q(v, 0); }

int64_t lloc_f32i_trunc(uint32_t a)
{
    if (prv_nan(a)) {
        return 0;
    }
    int32_t e;
    const uint32_t m = prv_sig(a, &e);
    uint64_t mag = 0u;
    if (e >= 0) {
        mag = e < 40 ? ((uint64_t)m << (uint32_t)e) : 0u;
    } else if (e > -24) {
        mag = (uint64_t)(m >> (uint32_t)-e);
    } else {
        mag = 0u;
    }
    return (a & PRV_SIGN) != 0u ? -(int64_t)mag : (int64_t)mag;
}

/* the one binary32 comparison of the fixed image (wire_fx.h): the sign-magnitude keys */
int32_t lloc_f32i_cmp(uint32_t a, uint32_t b) { return (int32_t)lloc_fx_f32_bits_cmp(a, b); }

uint32_t lloc_f32i_wrap_pi(uint32_t a)
{
    if (!lloc_f32i_finite(a)) {
        return a;
    }
    const uint32_t neg_pi = PRV_PI | PRV_SIGN;
    if (lloc_f32i_lt(PRV_PI, a) || lloc_f32i_le(a, neg_pi)) {
        /* a -= 2 pi floor((a + pi) / 2 pi) */
        const uint32_t k = lloc_f32i_floor(lloc_f32i_div(lloc_f32i_add(a, PRV_PI), PRV_TWO_PI));
        a = lloc_f32i_add(a, lloc_f32i_mul(PRV_TWO_PI, k) ^ PRV_SIGN);
        if (lloc_f32i_le(a, neg_pi)) {
            a = lloc_f32i_add(a, PRV_TWO_PI);
        }
        if (lloc_f32i_lt(PRV_PI, a)) {
            a = lloc_f32i_add(a, PRV_TWO_PI | PRV_SIGN);
        }
    }
    return a;
}
