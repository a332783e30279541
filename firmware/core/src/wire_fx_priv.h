/* The double build's arithmetic on binary32 values, for cfg_fx.c's EKF and matcher configuration
 * (their host conversions compute in double in both builds: ekf_fx_real.c, map_fx_real.c). */
#ifndef LINELOC_WIRE_FX_PRIV_H
#define LINELOC_WIRE_FX_PRIV_H

#include "lineloc/wire_fx.h"

/* llround(ldexp((double)x * mul, frac)) of a finite x >= 0 (x * mul exact in double: mul < 2^29) */
int64_t lloc_wire_fx_priv_llround(uint32_t bits, uint32_t mul, int32_t frac);

/* llround(ldexp(s * s, frac)), s = (double)x * mul, the square rounded to binary64 */
int64_t lloc_wire_fx_priv_llround_sq(uint32_t bits, uint32_t mul, int32_t frac);

/* llround(((double)x * c) * c), each product rounded to binary64; c = cm 2^ce, cm < 2^53 */
int64_t lloc_wire_fx_priv_llround_mul2(uint32_t bits, uint64_t cm, int32_t ce);

#endif /* LINELOC_WIRE_FX_PRIV_H */
