#include "test_util.h"

#include <stdio.h>

void lloc_test_assert_near(double a, double b, double tol, const char *sa, const char *sb,
                           const char *file, int line)
{
    if (!(fabs(a - b) <= tol)) {
        print_error("%s = %.9g, %s = %.9g, |diff| = %.3g > tol %.3g\n", sa, a, sb, b, fabs(a - b), tol);
        _fail(file, line);
    }
}

void lloc_rng_seed(lloc_rng_t *r, uint64_t seed) { r->s = seed ? seed : 0x9E3779B97F4A7C15ull; }

static uint64_t prv_next(lloc_rng_t *r)
{
    uint64_t x = r->s;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    r->s = x;
    return x * 0x2545F4914F6CDD1Dull;
}

uint64_t lloc_rng_u64(lloc_rng_t *r) { return prv_next(r); }

double lloc_rng_uniform(lloc_rng_t *r) { return (double)(prv_next(r) >> 11) * (1.0 / 9007199254740992.0); }

double lloc_rng_range(lloc_rng_t *r, double lo, double hi) { return lo + (hi - lo) * lloc_rng_uniform(r); }

double lloc_rng_normal(lloc_rng_t *r)
{
    double u1 = lloc_rng_uniform(r);
    double u2 = lloc_rng_uniform(r);
    if (u1 < 1e-300) {
        u1 = 1e-300;
    }
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}
