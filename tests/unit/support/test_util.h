/* Shared helpers for the cmocka unit tests. Include after the cmocka prerequisites. */
#ifndef LLOC_TEST_UTIL_H
#define LLOC_TEST_UTIL_H

#include <math.h>
#include <stdint.h>

/* cmocka prerequisites, in the order it wants them */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

/* Assert |a - b| <= tol (doubles); prints the values on failure. */
#define assert_near(a, b, tol) lloc_test_assert_near((double)(a), (double)(b), (double)(tol), #a, #b, __FILE__, __LINE__)
void lloc_test_assert_near(double a, double b, double tol, const char *sa, const char *sb,
                           const char *file, int line);

/* Deterministic PRNG (xorshift64*), so every failure reproduces from its seed. */
typedef struct {
    uint64_t s;
} lloc_rng_t;
void lloc_rng_seed(lloc_rng_t *r, uint64_t seed);
uint64_t lloc_rng_u64(lloc_rng_t *r);                   /* all 64 bits */
double lloc_rng_uniform(lloc_rng_t *r);                 /* [0, 1) */
double lloc_rng_range(lloc_rng_t *r, double lo, double hi);
double lloc_rng_normal(lloc_rng_t *r);                  /* N(0, 1), Box-Muller */

/* One bound of a configuration validator, lloc_status_t validate(const T *, const char **): base
 * with field f = ok is accepted, with f = bad refused (LLOC_ERR_RANGE) naming the field. */
#define LLOC_TEST_FIELD_BOUND(T, validate, base, f, ok, bad, name)          \
    do {                                                                   \
        T c_ = (base);                                                     \
        c_.f = (ok);                                                       \
        assert_int_equal(validate(&c_, NULL), LLOC_OK);                    \
        c_.f = (bad);                                                      \
        const char *b_ = NULL;                                             \
        assert_int_equal(validate(&c_, &b_), LLOC_ERR_RANGE);              \
        assert_non_null(b_);                                               \
        assert_string_equal(b_, (name));                                   \
    } while (0)

#endif
