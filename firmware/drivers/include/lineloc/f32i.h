/**
 * @file f32i.h
 * @brief IEEE-754 binary32 arithmetic on bit patterns with integer code only, and the operations
 *        on lloc_real_t of the files outside the core that handle real values (the CAN codec,
 *        the parameter table and its values, the configuration store).
 *
 * The fixed-point image on a part without an FPU (the F103) must link no soft-float routine
 * (tests/target/test_no_soft_float.py): the app's and the drivers' few real operations go
 * through lloc_rop_*, which are the C operators and libm functions in the float and double
 * builds and the lloc_f32i_* functions below in the fixed build (LLOC_CFG_F32I). Each
 * lloc_f32i_* function gives the bits the C operation on float gives (round to nearest, ties to
 * even; subnormals, signed zeros, infinities and overflow as IEEE 754; -std=c11, no contraction),
 * for every input but NaN: a NaN result is the quiet NaN 0x7FC00000 whatever the NaN operands
 * (no caller passes a NaN on: each refuses a non-finite value). tests/unit/test_f32i.c checks
 * every function against the host's float operations, bit for bit, on millions of inputs.
 */
#ifndef LINELOC_F32I_H
#define LINELOC_F32I_H

#include <string.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** 1: lloc_rop_* are the integer lloc_f32i_* (default: the fixed build with binary32
 * lloc_real_t, LLOC_CFG_FIXED 1); 0: the C operators. */
#ifndef LLOC_CFG_F32I
#if defined(LLOC_CFG_FIXED) && !defined(LLOC_CFG_REAL_DOUBLE)
#define LLOC_CFG_F32I LLOC_CFG_FIXED
#else
#define LLOC_CFG_F32I 0
#endif
#endif

#if LLOC_CFG_F32I
#include "lineloc/cfg_fx.h"  /* lloc_fx_f32_bits_from_f64_bits */
#endif

#define LLOC_F32I_QNAN 0x7FC00000u  /**< the NaN every NaN result is */

uint32_t lloc_f32i_add(uint32_t a, uint32_t b);  /**< a + b */
uint32_t lloc_f32i_mul(uint32_t a, uint32_t b);  /**< a * b */
uint32_t lloc_f32i_div(uint32_t a, uint32_t b);  /**< a / b */
uint32_t lloc_f32i_sqrt(uint32_t a);             /**< sqrtf(a) */
uint32_t lloc_f32i_floor(uint32_t a);            /**< floorf(a) (a NaN is returned as it is) */
uint32_t lloc_f32i_from_i64(int64_t v);          /**< (float)v (lloc_fx_f32_bits_from_q) */
/** (int64_t)a, truncated toward zero, for |a| < 2^63 (else: not defined in C either; here the
 * value modulo 2^64 of the shifted significand, 0 for NaN). */
int64_t lloc_f32i_trunc(uint32_t a);
/** The float comparison of a and b: -1 (a < b), 0 (a == b, -0 == +0), 1 (a > b), 2 (a NaN). */
int32_t lloc_f32i_cmp(uint32_t a, uint32_t b);
/** lloc_wrap_pi (types.h) of the float build: the same operations in the same order. */
uint32_t lloc_f32i_wrap_pi(uint32_t a);

/** isfinite(a) */
static inline bool lloc_f32i_finite(uint32_t a) { return (a & 0x7F800000u) != 0x7F800000u; }
static inline bool lloc_f32i_lt(uint32_t a, uint32_t b) { return lloc_f32i_cmp(a, b) < 0; }   /**< a < b */
static inline bool lloc_f32i_le(uint32_t a, uint32_t b) { return lloc_f32i_cmp(a, b) <= 0; }  /**< a <= b */
static inline bool lloc_f32i_eq(uint32_t a, uint32_t b) { return lloc_f32i_cmp(a, b) == 0; }  /**< a == b */

/* ---- lloc_real_t operations: one source for the three builds ----------------------------- */

#if LLOC_CFG_F32I
_Static_assert(sizeof(lloc_real_t) == sizeof(uint32_t), "LLOC_CFG_F32I needs binary32 lloc_real_t");

static inline uint32_t lloc_rop_bits(lloc_real_t x)
{
    uint32_t u;
    (void)memcpy(&u, &x, sizeof u);
    return u;
}
static inline lloc_real_t lloc_rop_real(uint32_t u)
{
    lloc_real_t x;
    (void)memcpy(&x, &u, sizeof x);
    return x;
}
static inline bool lloc_rop_finite(lloc_real_t x) { return lloc_f32i_finite(lloc_rop_bits(x)); }
static inline bool lloc_rop_lt(lloc_real_t a, lloc_real_t b) { return lloc_f32i_lt(lloc_rop_bits(a), lloc_rop_bits(b)); }
static inline bool lloc_rop_le(lloc_real_t a, lloc_real_t b) { return lloc_f32i_le(lloc_rop_bits(a), lloc_rop_bits(b)); }
static inline bool lloc_rop_eq(lloc_real_t a, lloc_real_t b) { return lloc_f32i_eq(lloc_rop_bits(a), lloc_rop_bits(b)); }
static inline lloc_real_t lloc_rop_mul(lloc_real_t a, lloc_real_t b)
{
    return lloc_rop_real(lloc_f32i_mul(lloc_rop_bits(a), lloc_rop_bits(b)));
}
static inline lloc_real_t lloc_rop_div(lloc_real_t a, lloc_real_t b)
{
    return lloc_rop_real(lloc_f32i_div(lloc_rop_bits(a), lloc_rop_bits(b)));
}
static inline lloc_real_t lloc_rop_sqrt(lloc_real_t a) { return lloc_rop_real(lloc_f32i_sqrt(lloc_rop_bits(a))); }
static inline lloc_real_t lloc_rop_floor(lloc_real_t a) { return lloc_rop_real(lloc_f32i_floor(lloc_rop_bits(a))); }
static inline lloc_real_t lloc_rop_wrap_pi(lloc_real_t a) { return lloc_rop_real(lloc_f32i_wrap_pi(lloc_rop_bits(a))); }
/** (lloc_real_t)v for v in [-2^31, 2^32) (the other builds convert through int32 / uint32) */
static inline lloc_real_t lloc_rop_from_i64(int64_t v) { return lloc_rop_real(lloc_f32i_from_i64(v)); }
/** (int64_t)(int32_t)a for a < 0, (int64_t)(uint32_t)a else: a integral in [-2^31, 2^32) */
static inline int64_t lloc_rop_to_i64(lloc_real_t a) { return lloc_f32i_trunc(lloc_rop_bits(a)); }
/** (lloc_real_t) of the binary64 value with these bits (a NaN: a quiet NaN) */
static inline lloc_real_t lloc_rop_from_f64_bits(uint64_t bits)
{
    return lloc_rop_real(lloc_fx_f32_bits_from_f64_bits(bits));
}
#else
static inline bool lloc_rop_finite(lloc_real_t x) { return lloc_isfinite(x); }
static inline bool lloc_rop_lt(lloc_real_t a, lloc_real_t b) { return a < b; }
static inline bool lloc_rop_le(lloc_real_t a, lloc_real_t b) { return a <= b; }
static inline bool lloc_rop_eq(lloc_real_t a, lloc_real_t b) { return a == b; }
static inline lloc_real_t lloc_rop_mul(lloc_real_t a, lloc_real_t b) { return a * b; }
static inline lloc_real_t lloc_rop_div(lloc_real_t a, lloc_real_t b) { return a / b; }
static inline lloc_real_t lloc_rop_sqrt(lloc_real_t a) { return LLOC_SQRT(a); }
static inline lloc_real_t lloc_rop_floor(lloc_real_t a) { return LLOC_FLOOR(a); }
static inline lloc_real_t lloc_rop_wrap_pi(lloc_real_t a) { return lloc_wrap_pi(a); }
/* v and a in [-2^31, 2^32): through int32 / uint32 (libgcc converts 64 bits in soft double) */
static inline lloc_real_t lloc_rop_from_i64(int64_t v)
{
    return v < 0 ? (lloc_real_t)(int32_t)v : (lloc_real_t)(uint32_t)v;
}
static inline int64_t lloc_rop_to_i64(lloc_real_t a)
{
    return a < LLOC_R(0.0) ? (int64_t)(int32_t)a : (int64_t)(uint32_t)a;
}
static inline lloc_real_t lloc_rop_from_f64_bits(uint64_t bits)
{
    double d;
    (void)memcpy(&d, &bits, sizeof d);
    return (lloc_real_t)d;
}
#endif

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_F32I_H */
