/* What wire_fx.c and cfg_fx.c share: a binary32 value taken apart, the one rounding to binary32
 * (to nearest, ties to even, subnormals included) and its packing, and the double build's
 * arithmetic on binary32 values for cfg_fx.c's EKF and matcher configuration (their host
 * conversions compute in double in both builds: ekf_fx_real.c, map_fx_real.c). */
#ifndef LINELOC_WIRE_FX_PRIV_H
#define LINELOC_WIRE_FX_PRIV_H

#include "lineloc/wire_fx.h"

#define LLOC_WIRE_FX_PRIV_ZERO 0u
#define LLOC_WIRE_FX_PRIV_FIN 1u
#define LLOC_WIRE_FX_PRIV_INF 2u
#define LLOC_WIRE_FX_PRIV_NAN 3u

/* a binary32 value: (neg ? -1 : 1) m 2^e, m < 2^24 (subnormals: e = -149); cls one of the above */
typedef struct {
    uint8_t cls;
    bool neg;
    uint32_t m;
    int32_t e;
} lloc_wire_fx_priv_f32_t;

lloc_wire_fx_priv_f32_t lloc_wire_fx_priv_decode(uint32_t bits);

/* m 2^e (m >= 0) rounded to binary32 in place: to nearest, ties to even, quantum >= 2^-149; the
 * result m 2^e again, m <= 2^24, not normalised (0 stays 0) */
void lloc_wire_fx_priv_rn_f32(uint64_t *m, int32_t *e);

/* the bit pattern of a rounded binary32 value +-m 2^e (m <= 2^24); a zero m gives +0, beyond
 * FLT_MAX +-Inf */
uint32_t lloc_wire_fx_priv_pack_f32(bool neg, uint64_t m, int32_t e);

/* the roundings of lloc_wire_fx_priv_to_u64 */
#define LLOC_WIRE_FX_PRIV_FLOOR 0u
#define LLOC_WIRE_FX_PRIV_HALF_UP 1u   /* floor(x + 1/2) */
#define LLOC_WIRE_FX_PRIV_HALF_DOWN 2u /* ceil(x - 1/2) */
#define LLOC_WIRE_FX_PRIV_CEIL 3u

/* m 2^e (m >= 0) rounded to an integer as rnd says: true and *out, or false and *out UINT64_MAX at
 * 2^64 and beyond; a quantum beyond 2^127 (e < -127) gives 0 (m 2^e below 1/2 for every use:
 * m < 2^126) */
bool lloc_wire_fx_priv_to_u64(lloc_fx_i128_t m, int32_t e, uint8_t rnd, uint64_t *out);

/* +-(m 2^e) (neg: minus) with the magnitude rounded as rnd says (lloc_wire_fx_priv_to_u64), as
 * int64: beyond it saturated and counted in st (-2^63 itself fits) */
int64_t lloc_wire_fx_priv_to_i64(lloc_fx_i128_t m, int32_t e, bool neg, uint8_t rnd, lloc_fx_stats_t *st);

/* what lloc_wire_fx_priv_cmp gives when either value is NaN (every C comparison is false) */
#define LLOC_WIRE_FX_PRIV_UNORDERED LLOC_FX_F32_UNORDERED

/* sign of x - c (-1, 0, 1) for binary32 x and c compared as the float build compares them (their
 * sign-magnitude keys: -0 = +0), LLOC_WIRE_FX_PRIV_UNORDERED if either is NaN; with mode
 * LLOC_CFG_FX_EXACT and x equal to c, cdir instead: c is then float(d) of a decimal bound d and
 * cdir the sign of float(d) - d (the double build's decision; 0 for two binary32 values) */
int lloc_wire_fx_priv_cmp(uint32_t x, uint32_t c, int cdir, uint8_t mode);

/* llround(ldexp((double)x * mul, frac)) of a finite x >= 0 (x * mul exact in double: mul < 2^29) */
int64_t lloc_wire_fx_priv_llround(uint32_t bits, uint32_t mul, int32_t frac);

/* llround(ldexp(s * s, frac)), s = (double)x * mul, the square rounded to binary64 */
int64_t lloc_wire_fx_priv_llround_sq(uint32_t bits, uint32_t mul, int32_t frac);

/* llround(((double)x * c) * c), each product rounded to binary64; c = cm 2^ce, cm < 2^53 */
int64_t lloc_wire_fx_priv_llround_mul2(uint32_t bits, uint64_t cm, int32_t ce);

#endif /* LINELOC_WIRE_FX_PRIV_H */
