/**
 * @file fixed.h
 * @brief Fixed-point arithmetic for cores without an FPU (STM32F103, Cortex-M3): Q types with the
 *        format in their names, saturating arithmetic that counts every saturation, a 128-bit
 *        integer, integer square roots, sin/cos and atan2 in a binary angle unit, and a 62-bit
 *        mantissa/exponent number for quantities that span many decades (docs/fixed-point.md).
 *
 * Integers only: no float or double is declared, computed or converted here (lineloc/fixed_real.h
 * holds the conversions to and from lloc_real_t for hosts and tests). Plain C99 with <stdint.h>;
 * no allocation, no state outside the caller's objects.
 *
 * Q formats. lloc_qI_F_t is a two's-complement integer of I + F bits (32 or 64) whose value is
 * raw / 2^F; I counts the sign bit, so lloc_q18_14_t spans [-2^17, 2^17) with a step of 2^-14.
 * The quantity and its unit are in the variable name (`rho_mm_q14`: millimetres in Q18.14):
 *   lloc_q16_16_t  general purpose, [-32768, 32768), step 1.5e-5
 *   lloc_q2_30_t   sines, cosines, unit-vector components, dimensionless ratios: [-2, 2), 9.3e-10
 *   lloc_q18_14_t  lengths in millimetres: +-131 m, step 61 nm (2^-14 mm)
 *   lloc_q16_48_t  angle increments in turns (2^48 per turn): a beam increment to 3.6e-15 turn
 *   lloc_q14_50_t, lloc_q24_40_t, lloc_q34_30_t, lloc_q36_28_t: 64-bit Q formats of the line
 *                  covariance and its Jacobians (lines_fx.h says which is which)
 * Angles: lloc_bam32_t, a binary angle of 2^32 units per turn (BAM32; 1 unit = 1.46e-9 rad =
 * 8.4e-8 deg), [-pi, pi) as int32. Angle sums and differences are taken modulo one turn
 * (lloc_fx_angle_add/sub): that is what an angle is, not an overflow. +pi is -2^31 (= -pi).
 *
 * Saturation. Every operation that can leave its result type saturates to the type's limit,
 * increments a counter of the caller's lloc_fx_stats_t and never wraps; lloc_fx_stats_status()
 * turns the counters into LLOC_OK or LLOC_ERR_OVERFLOW. Rounding is to nearest, halves away from
 * zero, unless a function says floor.
 *
 * Accuracy (measured over the whole domain, tests/unit/test_fixed.c; docs/fixed-point.md):
 *   lloc_fx_isqrt32/64/128   exact floor(sqrt(x)) (every 32-bit input; 64/128 dense sweeps)
 *   lloc_fx_sincos           within 0.8 unit of Q2.30 (7.5e-10) of the exact value (2^22 inputs
 *                            spread over the turn, every input near a table node or a quadrant edge)
 *   lloc_fx_atan2            within 0.55 BAM32 unit (8e-10 rad) of the exact angle of its integer
 *                            inputs, 0.5 of it the final rounding (all radii, all directions)
 *   lloc_fx_xf_*             relative error below 2^-60 per operation
 */
#ifndef LINELOC_FIXED_H
#define LINELOC_FIXED_H

#include <stdbool.h>
#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------ */
/* Types                                                                                       */
/* ------------------------------------------------------------------------------------------ */

typedef int32_t lloc_q16_16_t;  /**< Q16.16, general purpose */
typedef int32_t lloc_q2_30_t;   /**< Q2.30: sin, cos, unit-vector components, ratios in [-2, 2) */
typedef int32_t lloc_q18_14_t;  /**< Q18.14: millimetres (lengths, coordinates, distances) */
typedef int64_t lloc_q16_48_t;  /**< Q16.48: turns (angle increments) */
typedef int64_t lloc_q14_50_t;  /**< Q14.50 (64-bit) */
typedef int64_t lloc_q24_40_t;  /**< Q24.40 (64-bit) */
typedef int64_t lloc_q34_30_t;  /**< Q34.30 (64-bit) */
typedef int64_t lloc_q36_28_t;  /**< Q36.28 (64-bit) */
typedef int32_t lloc_bam32_t;   /**< binary angle: 2^32 units per turn, [-pi, pi) */

#define LLOC_Q30_ONE   ((int32_t)1073741824)        /**< 1.0 in Q2.30 (2^30) */
#define LLOC_Q14_ONE   ((int32_t)16384)             /**< 1 mm in Q18.14 (2^14) */
#define LLOC_Q16_ONE   ((int32_t)65536)             /**< 1.0 in Q16.16 (2^16) */
#define LLOC_Q48_TURN  ((int64_t)281474976710656)   /**< one turn in Q16.48 (2^48) */
#define LLOC_BAM32_QUARTER ((int32_t)1073741824)    /**< pi/2 (2^30) */
#define LLOC_BAM32_MIN (-(int32_t)2147483647 - 1)   /**< -pi (and +pi) */
#define LLOC_FX_I64_MAX ((int64_t)0x7FFFFFFFFFFFFFFF)  /**< INT64_MAX, spelt as a signed constant */
#define LLOC_FX_I64_MIN (-LLOC_FX_I64_MAX - 1)

/** Saturation counters (the caller owns them; several operations may share one). */
typedef struct {
    uint32_t n_overflow;  /**< results that did not fit their type and were saturated */
    uint32_t n_div_zero;  /**< divisions by zero (saturated to the sign's limit, 0/0 to 0) */
} lloc_fx_stats_t;

/** Zero the counters. */
void lloc_fx_stats_reset(lloc_fx_stats_t *st);

/** LLOC_OK when no counter is set, else LLOC_ERR_OVERFLOW. st NULL: LLOC_ERR_ARG. */
lloc_status_t lloc_fx_stats_status(const lloc_fx_stats_t *st);

/** A 128-bit two's-complement integer (value hi * 2^64 + lo, hi's top bit the sign); the same
 * layout holds an unsigned 128-bit value where a function says so. */
typedef struct {
    uint64_t hi;
    uint64_t lo;
} lloc_fx_i128_t;

/* ------------------------------------------------------------------------------------------ */
/* Saturating arithmetic (every saturation counted in *st, which must not be NULL)             */
/* ------------------------------------------------------------------------------------------ */

int32_t lloc_fx_sat32(int64_t v, lloc_fx_stats_t *st);            /**< clamp to int32 */
int32_t lloc_fx_add32(int32_t a, int32_t b, lloc_fx_stats_t *st); /**< a + b */
int32_t lloc_fx_sub32(int32_t a, int32_t b, lloc_fx_stats_t *st); /**< a - b */
/** round(a * b / 2^frac), frac <= 62: the product of two Q numbers with frac fraction bits in all. */
int32_t lloc_fx_mul32(int32_t a, int32_t b, unsigned frac, lloc_fx_stats_t *st);
/** round(a * 2^frac / b), frac <= 31; b = 0: the sign's limit (0 for a = 0), counted. */
int32_t lloc_fx_div32(int32_t a, int32_t b, unsigned frac, lloc_fx_stats_t *st);

int64_t lloc_fx_add64(int64_t a, int64_t b, lloc_fx_stats_t *st);
int64_t lloc_fx_sub64(int64_t a, int64_t b, lloc_fx_stats_t *st);
/** round(a * b / 2^frac), frac <= 126, through the exact 128-bit product. */
int64_t lloc_fx_mul64(int64_t a, int64_t b, unsigned frac, lloc_fx_stats_t *st);
/** round(a * 2^frac / b), frac <= 63; b = 0 as lloc_fx_div32. */
int64_t lloc_fx_div64(int64_t a, int64_t b, unsigned frac, lloc_fx_stats_t *st);

/** Q16.16 shorthands. */
static inline lloc_q16_16_t lloc_q16_16_mul(lloc_q16_16_t a, lloc_q16_16_t b, lloc_fx_stats_t *st)
{
    return lloc_fx_mul32(a, b, 16u, st);
}
static inline lloc_q16_16_t lloc_q16_16_div(lloc_q16_16_t a, lloc_q16_16_t b, lloc_fx_stats_t *st)
{
    return lloc_fx_div32(a, b, 16u, st);
}

/* LLOC_CFG_FX_SPEED_INLINE (docs/config.md, "Compile-time capacities"): 1 (default) forces the
 * small operations below inline everywhere: at -Os GCC would otherwise keep one out-of-line copy
 * per file and call it (the call, with a 64- or 128-bit value in and out, costs as much on the M3
 * as the operation itself; they run several times per point in the extractor). 0 is the code the
 * F103 image can afford (f1_caps.h): the cheapest ones stay plain `static inline` (the compiler's
 * choice), the larger ones (LLOC_FX_HELPER below) become ordinary functions defined once, in
 * fixed.c. The results are the same integers either way; only size and speed differ. */
#ifndef LLOC_CFG_FX_SPEED_INLINE
#define LLOC_CFG_FX_SPEED_INLINE 1
#endif
#if defined(__GNUC__)
#define LLOC_FX_ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define LLOC_FX_ALWAYS_INLINE static inline
#endif
#if LLOC_CFG_FX_SPEED_INLINE
#define LLOC_FX_INLINE LLOC_FX_ALWAYS_INLINE
#else
#define LLOC_FX_INLINE static inline
#endif
/* In the size build, the out-of-line functions of fixed.c stay out of line (link-time
 * optimisation would otherwise copy the saturating ones into every caller). */
#if defined(__GNUC__) && !LLOC_CFG_FX_SPEED_INLINE
#define LLOC_FX_OUTLINE __attribute__((noinline))
#else
#define LLOC_FX_OUTLINE
#endif
/* LLOC_FX_NOINLINE: out of line in every build, for the fixed modules' own functions (one copy
 * serving every caller, or a frame kept off its caller's stack chain: docs/app.md "Static stack");
 * no effect on a result. */
#if defined(__GNUC__)
#define LLOC_FX_NOINLINE __attribute__((noinline))
#else
#define LLOC_FX_NOINLINE
#endif
/* LLOC_FX_HELPER: the linkage of the header's 64/128-bit operations that are not one or two
 * instructions (the 128-bit products, comparisons, sums, negation, |x|, shifts and
 * lloc_fx_rshr64; the per-point and per-fit paths call their always-inline _hot twins). Their
 * bodies are written once, at the end of the 128-bit section: inline in every file in the speed
 * build; in the size build only fixed.c (which defines LLOC_FX_DEFINE_HELPERS before including
 * this header) compiles them, as external functions kept out of line, and every other file sees
 * the prototypes: one copy in the image instead of one per file that link-time optimisation kept
 * out of line (or one per call site). */
#if LLOC_CFG_FX_SPEED_INLINE
#define LLOC_FX_HELPER LLOC_FX_ALWAYS_INLINE
#define LLOC_FX_HELPER_BODIES 1
#else
#define LLOC_FX_HELPER LLOC_FX_OUTLINE
#if defined(LLOC_FX_DEFINE_HELPERS)
#define LLOC_FX_HELPER_BODIES 1
#else
#define LLOC_FX_HELPER_BODIES 0
#endif
#endif

/** Shifts of signed values without the undefined or implementation-defined cases of C's own:
 * floor(v / 2^s) and round(v / 2^s) for s <= 63 (s >= 64 gives 0 or -1 / 0). */
LLOC_FX_INLINE int64_t lloc_fx_asr64(int64_t v, unsigned s)
{
    if (s >= 64u) {
        return v < 0 ? -1 : 0;
    }
    if (v >= 0) {
        return (int64_t)((uint64_t)v >> s);
    }
    /* floor(v / 2^s) = ~(~v >> s) for negative v; ~v = -v - 1 in [0, 2^63) */
    const uint64_t w = ~(uint64_t)v;
    return -(int64_t)(w >> s) - 1;
}
/* lloc_fx_rshr64_hot is lloc_fx_rshr64 inline in every build: for the few per-beam and per-point
 * call sites (sin/cos, the points) where the size build would otherwise call it thousands of
 * times a scan; with a constant s its inline code is a handful of instructions. */
LLOC_FX_ALWAYS_INLINE int64_t lloc_fx_rshr64_hot(int64_t v, unsigned s)
{
    if (s == 0u) {
        return v;
    }
    if (s >= 64u) {
        return 0;
    }
    /* round half away from zero on the magnitude m = |v| <= 2^63: floor(m / 2^s) plus bit s - 1
     * of m, which is floor((m + 2^(s - 1)) / 2^s) (no carry out of 64 bits: s <= 63) */
    const uint64_t m = v < 0 ? (uint64_t)0u - (uint64_t)v : (uint64_t)v;
    const unsigned s1 = s - 1u;
    const uint64_t r = (m + ((uint64_t)1u << s1)) >> s;
    return v < 0 ? -(int64_t)r : (int64_t)r;  /* r <= 2^62: fits */
}
/** round(v / 2^s): lloc_fx_rshr64_hot as one function in the size build (its off-path callers) */
LLOC_FX_HELPER int64_t lloc_fx_rshr64(int64_t v, unsigned s);
/** v * 2^s, saturated and counted when it does not fit. */
int64_t lloc_fx_shl64(int64_t v, unsigned s, lloc_fx_stats_t *st);

/* ------------------------------------------------------------------------------------------ */
/* 128-bit integers (exact; the caller keeps values in range where a function says so)        */
/* ------------------------------------------------------------------------------------------ */

/* The small operations are inline (the LLOC_FX_HELPER ones in the speed build): returned by value
 * through a call they would each need a temporary on the stack; inline, the compiler keeps the
 * two words in registers. */
LLOC_FX_INLINE lloc_fx_i128_t lloc_fx_i128_make(uint64_t hi, uint64_t lo)
{
    lloc_fx_i128_t r;
    r.hi = hi;
    r.lo = lo;
    return r;
}
LLOC_FX_INLINE lloc_fx_i128_t lloc_fx_i128_from_i64(int64_t v) { return lloc_fx_i128_make(v < 0 ? UINT64_MAX : 0u, (uint64_t)v); }
LLOC_FX_INLINE lloc_fx_i128_t lloc_fx_i128_from_u64(uint64_t v) { return lloc_fx_i128_make(0u, v); }
/** a + b, a - b modulo 2^128; the _hot ones inline in every build (for the per-fit paths of the
 * extractor), the others out of line in the size build (inline at the core's other call sites,
 * each with the copies of its operands, they cost the F103 image 352 B more) */
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t lloc_fx_i128_add_hot(lloc_fx_i128_t a, lloc_fx_i128_t b)
{
    const uint64_t lo = a.lo + b.lo;
    return lloc_fx_i128_make(a.hi + b.hi + (lo < a.lo ? 1u : 0u), lo);
}
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t lloc_fx_i128_sub_hot(lloc_fx_i128_t a, lloc_fx_i128_t b)
{
    return lloc_fx_i128_make(a.hi - b.hi - (a.lo < b.lo ? 1u : 0u), a.lo - b.lo);
}
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_add(lloc_fx_i128_t a, lloc_fx_i128_t b);
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_sub(lloc_fx_i128_t a, lloc_fx_i128_t b);
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_neg(lloc_fx_i128_t a);
LLOC_FX_INLINE bool lloc_fx_i128_is_neg(lloc_fx_i128_t a) { return (a.hi >> 63) != 0u; }
LLOC_FX_INLINE bool lloc_fx_i128_is_zero(lloc_fx_i128_t a) { return a.hi == 0u && a.lo == 0u; }
/** -1, 0, 1 as a < b, a == b, a > b, unsigned */
LLOC_FX_HELPER int lloc_fx_u128_cmp(lloc_fx_i128_t a, lloc_fx_i128_t b);
/** -1, 0, 1 as a < b, a == b, a > b, signed */
LLOC_FX_HELPER int lloc_fx_i128_cmp(lloc_fx_i128_t a, lloc_fx_i128_t b);
/** |a| as an unsigned value (exact for every a, -2^127 included) */
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_abs(lloc_fx_i128_t a);
/** exact uint64 x uint64 */
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_mul_u64(uint64_t a, uint64_t b);
/** exact int64 x int64 */
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_mul_i64(int64_t a, int64_t b);
/** *acc += a b for any int64 a, b (exact, modulo 2^128): a sum of products without a 128-bit
 * value returned per term */
LLOC_FX_HELPER void lloc_fx_i128_mac_i64(lloc_fx_i128_t *acc, int64_t a, int64_t b);
/** exact int64 x int64 as a call in every build: for code with many products off the per-point
 * paths (the matcher, the localizer), where each inline one would be some 90 B of code. In the
 * speed build a function of fixed.c (lloc_fx_i128_mul_i64 is inline there); in the size build
 * lloc_fx_i128_mul_i64 itself, already a call. */
#if LLOC_CFG_FX_SPEED_INLINE
lloc_fx_i128_t lloc_fx_i128_mul(int64_t a, int64_t b);
#else
static inline lloc_fx_i128_t lloc_fx_i128_mul(int64_t a, int64_t b) { return lloc_fx_i128_mul_i64(a, b); }
#endif
/** Logical shifts of the 128 bits (s >= 128 gives 0): the _hot ones inline in every build (the
 * extractor's per-fit scaling, fixed.c's word operations), the others out of line in the size
 * build (one copy for the core's other call sites). */
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t lloc_fx_u128_shl_hot(lloc_fx_i128_t a, unsigned s)
{
    if (s == 0u) {
        return a;
    }
    if (s >= 128u) {
        return lloc_fx_i128_make(0u, 0u);
    }
    if (s >= 64u) {
        return lloc_fx_i128_make(a.lo << (s - 64u), 0u);
    }
    return lloc_fx_i128_make((a.hi << s) | (a.lo >> (64u - s)), a.lo << s);
}
LLOC_FX_ALWAYS_INLINE lloc_fx_i128_t lloc_fx_u128_shr_hot(lloc_fx_i128_t a, unsigned s)
{
    if (s == 0u) {
        return a;
    }
    if (s >= 128u) {
        return lloc_fx_i128_make(0u, 0u);
    }
    if (s >= 64u) {
        return lloc_fx_i128_make(0u, a.hi >> (s - 64u));
    }
    return lloc_fx_i128_make(a.hi >> s, (a.lo >> s) | (a.hi << (64u - s)));
}
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_shl(lloc_fx_i128_t a, unsigned s);
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_shr(lloc_fx_i128_t a, unsigned s);
/** a * b; counted and saturated when the result leaves the signed 128-bit range. */
lloc_fx_i128_t lloc_fx_i128_mul_i128_i64(lloc_fx_i128_t a, int64_t b, lloc_fx_stats_t *st);
/** Floor and round shifts of a signed value. */
lloc_fx_i128_t lloc_fx_i128_asr(lloc_fx_i128_t a, unsigned s);
lloc_fx_i128_t lloc_fx_i128_rshr(lloc_fx_i128_t a, unsigned s);
/** a * 2^s, saturated and counted when it leaves the signed range. */
lloc_fx_i128_t lloc_fx_i128_shl(lloc_fx_i128_t a, unsigned s, lloc_fx_stats_t *st);
/** Bits of an unsigned value: 0 for 0, else floor(log2) + 1. */
unsigned lloc_fx_u128_bitlen(lloc_fx_i128_t a);
unsigned lloc_fx_u64_bitlen(uint64_t a);
/** floor(u / v) for v != 0 (v = 0: all ones): a 64-by-32-bit division from the M3's 32-bit
 * hardware divide (two for a quotient below 2^32, three above), exact; not the libgcc routine. */
uint64_t lloc_fx_udiv64_u32(uint64_t u, uint32_t v);
/** floor((u1 2^64 + u0) / v) for u1 < v (the quotient fits 64 bits), the remainder in *rem (may
 * be NULL): Knuth's algorithm D on 32-bit digits over lloc_fx_udiv64_u32, exact (v = 0: all ones,
 * remainder 0). */
uint64_t lloc_fx_udiv128_u64(uint64_t u1, uint64_t u0, uint64_t v, uint64_t *rem);
/** floor(u / v) (v = 0: all ones): lloc_fx_udiv64_u32 for a divisor of 32 bits, else
 * lloc_fx_udiv128_u64; exact. The core's 64-bit divisions go through this (or lloc_fx_sdiv64) so
 * that libgcc's __udivmoddi4 (702 B on the M3) is not linked. */
uint64_t lloc_fx_udiv64(uint64_t u, uint64_t v);
/** a / b truncated toward zero, as C's / (b != 0; INT64_MIN / -1 is not asked for). */
int64_t lloc_fx_sdiv64(int64_t a, int64_t b);
/** Unsigned division a / b (b != 0): quotient, remainder in *rem (may be NULL). b = 0: all ones. */
lloc_fx_i128_t lloc_fx_u128_div(lloc_fx_i128_t a, lloc_fx_i128_t b, lloc_fx_i128_t *rem);
/** Signed division rounded to nearest; b = 0 saturates (0/0 = 0) and is counted. */
lloc_fx_i128_t lloc_fx_i128_div_round(lloc_fx_i128_t a, lloc_fx_i128_t b, lloc_fx_stats_t *st);
/** The value as int64, saturated and counted when it does not fit. */
int64_t lloc_fx_i128_to_i64(lloc_fx_i128_t a, lloc_fx_stats_t *st);

/* The bodies of the LLOC_FX_HELPER operations (declared above): every file in the speed build,
 * only fixed.c in the size build. */
#if LLOC_FX_HELPER_BODIES
LLOC_FX_HELPER int lloc_fx_u128_cmp(lloc_fx_i128_t a, lloc_fx_i128_t b)
{
    if (a.hi != b.hi) {
        return a.hi < b.hi ? -1 : 1;
    }
    if (a.lo != b.lo) {
        return a.lo < b.lo ? -1 : 1;
    }
    return 0;
}
LLOC_FX_HELPER int lloc_fx_i128_cmp(lloc_fx_i128_t a, lloc_fx_i128_t b)
{
    /* flipping the sign bit maps the signed order onto the unsigned one */
    const uint64_t sign = (uint64_t)1u << 63;
    return lloc_fx_u128_cmp(lloc_fx_i128_make(a.hi ^ sign, a.lo), lloc_fx_i128_make(b.hi ^ sign, b.lo));
}
/* hi 2^64 + lo = a b, exact: the one body of the 128-bit products (inline in the two below). A
 * factor below 2^32 (a count, a Q30 cosine, most 32-bit magnitudes) takes two 32 x 32 -> 64-bit
 * multiplies, else four; each partial sum is a product plus a 32-bit word (UMLAL's form; GCC -Os
 * emits UMULL and an add), and none leaves 64 bits ((2^32 - 1)^2 + 2 (2^32 - 1) = 2^64 - 1). */
LLOC_FX_ALWAYS_INLINE void lloc_fx_priv_umul128(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t m32 = 0xFFFFFFFFu;
    const uint32_t a1 = (uint32_t)(a >> 32);
    const uint32_t b1 = (uint32_t)(b >> 32);
    if (a1 == 0u || b1 == 0u) {
        const uint32_t x = a1 == 0u ? (uint32_t)a : (uint32_t)b;  /* the factor below 2^32 */
        const uint64_t y = a1 == 0u ? b : a;
        const uint64_t p0 = (uint64_t)x * (uint32_t)y;
        const uint64_t p1 = (uint64_t)x * (uint32_t)(y >> 32) + (p0 >> 32);
        *hi = p1 >> 32;
        *lo = (p1 << 32) | (p0 & m32);
        return;
    }
    const uint32_t a0 = (uint32_t)a;
    const uint32_t b0 = (uint32_t)b;
    const uint64_t p00 = (uint64_t)a0 * b0;
    const uint64_t t = (uint64_t)a0 * b1 + (p00 >> 32);
    const uint64_t u = (uint64_t)a1 * b0 + (t & m32);
    *hi = (uint64_t)a1 * b1 + (t >> 32) + (u >> 32);
    *lo = (u << 32) | (p00 & m32);
}
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_mul_u64(uint64_t a, uint64_t b)
{
    uint64_t hi;
    uint64_t lo;
    lloc_fx_priv_umul128(a, b, &hi, &lo);
    return lloc_fx_i128_make(hi, lo);
}
LLOC_FX_HELPER void lloc_fx_i128_mac_i64(lloc_fx_i128_t *acc, int64_t a, int64_t b)
{
    const uint64_t ua = a < 0 ? (uint64_t)0u - (uint64_t)a : (uint64_t)a;
    const uint64_t ub = b < 0 ? (uint64_t)0u - (uint64_t)b : (uint64_t)b;
    uint64_t hi;
    uint64_t lo;
    lloc_fx_priv_umul128(ua, ub, &hi, &lo);
    if ((a < 0) != (b < 0)) {  /* acc - |a b|, modulo 2^128 */
        const uint64_t borrow = acc->lo < lo ? 1u : 0u;
        acc->lo -= lo;
        acc->hi -= hi + borrow;
    } else {
        acc->lo += lo;
        acc->hi += hi + (acc->lo < lo ? 1u : 0u);
    }
}
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_mul_i64(int64_t a, int64_t b)
{
    lloc_fx_i128_t r = lloc_fx_i128_make(0u, 0u);
    lloc_fx_i128_mac_i64(&r, a, b);
    return r;
}
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_add(lloc_fx_i128_t a, lloc_fx_i128_t b) { return lloc_fx_i128_add_hot(a, b); }
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_sub(lloc_fx_i128_t a, lloc_fx_i128_t b) { return lloc_fx_i128_sub_hot(a, b); }
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_shl(lloc_fx_i128_t a, unsigned s) { return lloc_fx_u128_shl_hot(a, s); }
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_u128_shr(lloc_fx_i128_t a, unsigned s) { return lloc_fx_u128_shr_hot(a, s); }
LLOC_FX_HELPER int64_t lloc_fx_rshr64(int64_t v, unsigned s) { return lloc_fx_rshr64_hot(v, s); }
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_neg(lloc_fx_i128_t a) { return lloc_fx_i128_sub_hot(lloc_fx_i128_make(0u, 0u), a); }
LLOC_FX_HELPER lloc_fx_i128_t lloc_fx_i128_abs(lloc_fx_i128_t a)
{
    return lloc_fx_i128_is_neg(a) ? lloc_fx_i128_sub_hot(lloc_fx_i128_make(0u, 0u), a) : a;
}
#endif /* LLOC_FX_HELPER_BODIES */

/* ------------------------------------------------------------------------------------------ */
/* Square roots, sin/cos, atan2                                                                */
/* ------------------------------------------------------------------------------------------ */

uint32_t lloc_fx_isqrt32(uint32_t x);             /**< floor(sqrt(x)) <= 65535 */
uint32_t lloc_fx_isqrt64(uint64_t x);             /**< floor(sqrt(x)) <= 2^32 - 1 */
uint64_t lloc_fx_isqrt128(lloc_fx_i128_t x);      /**< floor(sqrt(x)), x unsigned */

/** sin and cos of a BAM32 angle in Q2.30 (both in [-2^30, 2^30]): a 129-entry quarter-wave table
 * (pi/256 apart, Q1.31) and the Taylor series to the fourth power about the nearest entry. */
void lloc_fx_sincos(lloc_bam32_t a, lloc_q2_30_t *s, lloc_q2_30_t *c);

/** The angle of the vector (x, y) in BAM32 (atan2(y, x); any int64 scale, only the ratio counts):
 * 64-bit CORDIC (vectoring, 36 steps) in the first octant. (0, 0) gives 0; (x < 0, 0) gives -2^31. */
lloc_bam32_t lloc_fx_atan2(int64_t y, int64_t x);

/* The int32 whose two's-complement bits are u (C leaves the conversion of values >= 2^31 to the
 * implementation; this spells it out, and compiles to nothing). */
LLOC_FX_ALWAYS_INLINE int32_t lloc_fx_priv_i32_bits(uint32_t u)
{
    return u <= (uint32_t)INT32_MAX ? (int32_t)u : -(int32_t)(~u) - 1;
}
/** Angle arithmetic modulo one turn (never an overflow: see above). Inline: one instruction. */
LLOC_FX_INLINE lloc_bam32_t lloc_fx_angle_add(lloc_bam32_t a, lloc_bam32_t b)
{
    return lloc_fx_priv_i32_bits((uint32_t)a + (uint32_t)b);
}
LLOC_FX_INLINE lloc_bam32_t lloc_fx_angle_sub(lloc_bam32_t a, lloc_bam32_t b)
{
    return lloc_fx_priv_i32_bits((uint32_t)a - (uint32_t)b);
}
/** An angle counted in BAM32 units by a wider integer, reduced modulo one turn. */
LLOC_FX_INLINE lloc_bam32_t lloc_fx_bam32_from_i64(int64_t units)
{
    return lloc_fx_priv_i32_bits((uint32_t)((uint64_t)units & 0xFFFFFFFFu));
}

/* ------------------------------------------------------------------------------------------ */
/* A 62-bit mantissa with a binary exponent, for quantities spanning many decades              */
/* ------------------------------------------------------------------------------------------ */

/**
 * value = m * 2^e with |m| in [2^61, 2^62) (m = 0, e = 0 for zero): an integer-only "block
 * floating" number with 61 bits of precision, for the line covariance (20 decades between a 30 m
 * wall and a 1 mm one; docs/fixed-point.md, "Why a mantissa for the covariance"). Exponents are
 * clamped to +-LLOC_FX_XF_EMAX; results beyond that saturate and are counted. Nothing here
 * decides anything in the extractor: its decisions are taken on fixed-point integers.
 */
typedef struct {
    int64_t m;
    int32_t e;
} lloc_fx_xf_t;

#define LLOC_FX_XF_EMAX 4000

/* *r = the result; r may be one of the operands. Pointers, not values, so that a chain of these
 * needs no hidden temporaries on the stack. */
void lloc_fx_xf_from_i64(lloc_fx_xf_t *r, int64_t v, int32_t frac);             /**< v / 2^frac */
void lloc_fx_xf_from_i128(lloc_fx_xf_t *r, lloc_fx_i128_t v, int32_t frac);     /**< v / 2^frac */
void lloc_fx_xf_mul(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st);
/** a / b; b = 0 saturates (0/0 = 0) and is counted. */
void lloc_fx_xf_div(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st);
void lloc_fx_xf_add(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st);
void lloc_fx_xf_sub(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, const lloc_fx_xf_t *b, lloc_fx_stats_t *st);
void lloc_fx_xf_neg(lloc_fx_xf_t *r, const lloc_fx_xf_t *a);
/** sqrt(a), a >= 0 (a negative one gives 0, counted as an overflow). */
void lloc_fx_xf_sqrt(lloc_fx_xf_t *r, const lloc_fx_xf_t *a, lloc_fx_stats_t *st);
/** round(a * 2^frac) as int64, saturated and counted when it does not fit. */
int64_t lloc_fx_xf_to_q(const lloc_fx_xf_t *a, int32_t frac, lloc_fx_stats_t *st);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_FIXED_H */
