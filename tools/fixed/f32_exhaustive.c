/* lloc_fx_from_f32_bits (cfg_fx.h) against the C compiler's conversion over all 2^32 binary32
 * patterns at one Q format (docs/fixed-point-misc.md): the reference is
 * floor(ldexpl((long double)f, frac) + 0.5L), exact in the 64-bit significand for every value that
 * fits int64. Takes minutes per format; not part of make test.
 *   gcc -std=c11 -O2 -Ifirmware/core/include tools/fixed/f32_exhaustive.c firmware/core/src/cfg_fx.c \
 *       firmware/core/src/fixed.c firmware/core/src/lines_fx.c firmware/core/src/odom_fx.c \
 *       firmware/core/src/integrity_fx.c firmware/core/src/lines.c firmware/core/src/types.c -lm -o f32_exhaustive && ./f32_exhaustive 14
 * Exit status 0 when every pattern agrees (value and counter). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/cfg_fx.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s FRAC\n", argv[0]);
        return 2;
    }
    const int frac = atoi(argv[1]);
    unsigned long long bad = 0;
    uint32_t b = 0u;
    do {
        float f;
        memcpy(&f, &b, sizeof f);
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        const int64_t got = lloc_fx_from_f32_bits(b, frac, &st);
        int64_t want;
        unsigned cnt = 0u;
        if (isnan(f)) {
            want = 0;
            cnt = 1u;
        } else if (isinf(f)) {
            want = f < 0.0f ? INT64_MIN : INT64_MAX;
            cnt = 1u;
        } else {
            const long double v = floorl(ldexpl((long double)f, frac) + 0.5L);
            if (v >= 9223372036854775808.0L) {
                want = INT64_MAX;
                cnt = 1u;
            } else if (v < -9223372036854775808.0L) {
                want = INT64_MIN;
                cnt = 1u;
            } else {
                want = (int64_t)v;
            }
        }
        if (got != want || st.n_overflow != cnt) {
            if (bad++ < 5u) {
                printf("0x%08x: got %lld, want %lld\n", (unsigned)b, (long long)got, (long long)want);
            }
        }
        b++;
    } while (b != 0u);
    printf("frac %d: all 2^32 patterns, %llu differ\n", frac, bad);
    return bad != 0u;
}
