/* The core's own sinf / cosf (types.h, LLOC_CFG_OWN_TRIG, the STM32F103 build) against the
 * double-precision libm: error over the angles the core uses, special values. */
#include "test_util.h"

#include <stdio.h>

#include "lineloc/types.h"

/* |own - exact| <= 2 ulp of the float result's magnitude, or 6e-8 absolute near a zero */
static double prv_err_ulps(float got, double want)
{
    const double ulp = fmax((double)nextafterf(fabsf((float)want), INFINITY) - fabs((double)(float)want), 6e-8);
    return fabs((double)got - want) / ulp;
}

static void test_accuracy_over_the_core_angles(void **state)
{
    (void)state;
    double worst_s = 0.0, worst_c = 0.0, at_s = 0.0, at_c = 0.0;
    for (long i = -2000000; i <= 2000000; ++i) {
        const float x = (float)i * 5e-5f;  /* [-100, 100] rad */
        const double es = prv_err_ulps(lloc_sinf(x), sin((double)x));
        const double ec = prv_err_ulps(lloc_cosf(x), cos((double)x));
        if (es > worst_s) {
            worst_s = es;
            at_s = (double)x;
        }
        if (ec > worst_c) {
            worst_c = ec;
            at_c = (double)x;
        }
    }
    printf("# lloc_sinf worst %.2f ulp at %.5f, lloc_cosf worst %.2f ulp at %.5f over [-100, 100] rad\n", worst_s,
           at_s, worst_c, at_c);
    assert_true(worst_s <= 2.0);
    assert_true(worst_c <= 2.0);
    /* large but finite: still a sine (the reduction loses digits, not sense) */
    const float big[] = {1e4f, -3.3e4f, 99999.0f, 2e5f, -7e6f};
    for (size_t k = 0; k < sizeof big / sizeof big[0]; ++k) {
        const float s = lloc_sinf(big[k]);
        const float c = lloc_cosf(big[k]);
        assert_true(fabsf(s) <= 1.0001f && fabsf(c) <= 1.0001f);
        assert_near(s * s + c * c, 1.0, 1e-5);
        if (fabsf(big[k]) <= 1e5f) {
            assert_near(s, sin((double)big[k]), 2e-3);
        }
    }
}

static void test_special_values(void **state)
{
    (void)state;
    assert_true(isnan(lloc_sinf(NAN)) && isnan(lloc_cosf(NAN)));
    assert_true(isnan(lloc_sinf(INFINITY)) && isnan(lloc_cosf(-INFINITY)));
    assert_true(lloc_sinf(0.0f) == 0.0f && lloc_cosf(0.0f) == 1.0f);
    assert_near(lloc_sinf(1.5707963f), 1.0, 1e-7);
    assert_near(lloc_cosf(3.14159265f), -1.0, 1e-7);
    assert_near(lloc_sinf(-1e-20f), -1e-20, 1e-27);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_accuracy_over_the_core_angles),
        cmocka_unit_test(test_special_values),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
