/**
 * @file parse.h
 * Decimal text -> numbers, without the C library's strtod/strtof/strtoll and errno: the text of a
 * parameter value (`lineloc-fw --set name=value`, lloc_app_set_param; docs/app.md, "Parameters
 * as text").
 *
 * Grammar, the whole text and nothing else (no white space, no hexadecimal, no digit separators):
 *
 *     real    = [sign] (digits ["." [digits]] | "." digits) [("e" | "E") [sign] digits]
 *     integer = [sign] digits
 *     sign    = "+" | "-"
 *
 * Reals are rounded correctly (to nearest, ties to even), subnormal results included, for any
 * number of digits; so every value printed with enough digits (`%.9g` of a float, `%.17g` of a
 * double, or the shortest text that reads back, as the host tool prints them) reads back exactly.
 *
 * Results: LLOC_OK; LLOC_ERR_ARG for a NULL pointer; LLOC_ERR_FORMAT for text outside the
 * grammar (empty, junk, trailing characters); LLOC_ERR_NONFINITE for "inf", "infinity" and
 * "nan" (any case, signed, "nan(...)" too); LLOC_ERR_RANGE for a real beyond the largest finite
 * value (it would round to infinity), for a nonzero real that rounds to zero, and for an integer
 * outside [min, max] (however many digits it has). *out is written only on LLOC_OK.
 *
 * Work and memory: linear in the length of the text plus a bounded number of passes over the
 * digits kept (at most LLOC_PARSE_F32_DIGITS / LLOC_PARSE_F64_DIGITS, on the stack); digits
 * beyond those are folded into one "more follows" bit, which is all rounding needs of them.
 */
#ifndef LINELOC_PARSE_H
#define LINELOC_PARSE_H

#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Significant digits kept (bytes of stack) when reading a float / a double. Every float's and
 * every double's rounding boundary (the midpoint of two neighbours) has at most 112 / 767
 * significant digits; keeping more makes the result exact. */
#define LLOC_PARSE_F32_DIGITS 160u
#define LLOC_PARSE_F64_DIGITS 800u

/** text -> the nearest float (IEEE 754 binary32). */
LLOC_MUST_CHECK lloc_status_t lloc_parse_f32(const char *text, float *out);

/** text -> the nearest double (binary64). Pure integer arithmetic: no double operation is done,
 * so a float-only target links no double-precision library code for it. */
LLOC_MUST_CHECK lloc_status_t lloc_parse_f64(const char *text, double *out);

/** text -> lloc_real_t: lloc_parse_f32 in the float build, lloc_parse_f64 with
 * LLOC_CFG_REAL_DOUBLE. */
LLOC_MUST_CHECK lloc_status_t lloc_parse_real(const char *text, lloc_real_t *out);

/** text -> an integer in [min, max] (decimal; "-0" is 0). */
LLOC_MUST_CHECK lloc_status_t lloc_parse_int(const char *text, int64_t min, int64_t max, int64_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_PARSE_H */
