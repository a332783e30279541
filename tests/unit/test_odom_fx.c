/* Odometry in fixed point (odom_fx.h) against lloc_odom (the build's float odometry) and against
 * the exact travel of the same tick streams (long double): 16/32-bit counters with wraps,
 * reversals, glitches and counter resets (jumps, re-anchoring), the jump bound to the tick,
 * the accumulated error over 10^5 steps, configuration conversion and bad configurations. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/cfg_fx.h"
#include "lineloc/odom.h"
#include "lineloc/odom_fx.h"

#define LSB_MM (1.0L / 16384.0L)        /* one unit of Q18.14 mm */
/* one step: the rounding with the carried remainder, and the per-tick constant's error (2^-45 mm) */
#define STEP_TOL_MM(ticks) (1.0L * LSB_MM + (long double)(ticks) * 2.9e-14L)
/* the sum over a stream: half a unit + the per-tick constant's error (2^-45 mm) for every tick */
#define SUM_TOL_MM(ticks) (0.5L * LSB_MM + (long double)(ticks) * 2.9e-14L)
#define STEP_TOL_BAM(ticks, bam_per_mm) (1.0L + (long double)(ticks) * 2.9e-14L * (bam_per_mm) + 1e-6L)
/* accumulated dtheta, BAM32 units: half a unit + the constants' errors through 2^32 / (2 pi L) */
#define SUM_TOL_BAM(ticks, bam_per_mm) (0.5L + (long double)(ticks) * 2.9e-14L * (bam_per_mm) + 1e-6L)
#define PI_L 3.141592653589793238462643383279502884L

static uint32_t prv_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

static lloc_odom_cfg_f32_t prv_f32_of(const lloc_odom_cfg_t *c)
{
    lloc_odom_cfg_f32_t o;
    o.wheel_diameter_m = prv_bits((float)c->wheel_diameter_m);
    o.track_m = prv_bits((float)c->track_m);
    o.ticks_per_rev = c->ticks_per_rev;
    o.counter_bits = c->counter_bits;
    o.left_sign = c->left_sign;
    o.right_sign = c->right_sign;
    o.max_wheel_speed_m_s = prv_bits((float)c->max_wheel_speed_m_s);
    o.wheel_ratio = prv_bits((float)c->wheel_ratio);
    return o;
}

/* the exact mm per tick of each wheel for the binary32 configuration */
static void prv_exact_mpt(const lloc_odom_cfg_t *c, long double *l, long double *r)
{
    const long double d_mm = (long double)(float)c->wheel_diameter_m * 1000.0L;
    const long double q = (long double)(float)c->wheel_ratio;
    const long double base = PI_L * d_mm / (long double)c->ticks_per_rev;
    *l = base * 2.0L / (1.0L + q);
    *r = base * 2.0L * q / (1.0L + q);
}

static void test_defaults_match_the_float_defaults(void **state)
{
    (void)state;
    lloc_odom_cfg_t c;
    lloc_odom_cfg_default(&c);
    const lloc_odom_cfg_f32_t b = prv_f32_of(&c);
    lloc_odom_fx_cfg_t x;
    lloc_odom_fx_cfg_t d;
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &x, NULL), LLOC_OK);
    lloc_odom_fx_cfg_default(&d);
    assert_true(x.mm_per_tick_left_q44 == d.mm_per_tick_left_q44 && x.mm_per_tick_right_q44 == d.mm_per_tick_right_q44 &&
                x.slack_q44 == d.slack_q44 && x.max_speed_mm_s_q32 == d.max_speed_mm_s_q32 &&
                x.bam_per_mm_q32 == d.bam_per_mm_q32 && x.counter_bits == d.counter_bits &&
                x.left_sign == d.left_sign && x.right_sign == d.right_sign);
    /* the constants within one unit of their exact values */
    long double ml;
    long double mr;
    prv_exact_mpt(&c, &ml, &mr);
    assert_true(fabsl((long double)x.mm_per_tick_left_q44 - ml * 17592186044416.0L) <= 1.0L);
    assert_true(fabsl((long double)x.mm_per_tick_right_q44 - mr * 17592186044416.0L) <= 1.0L);
    const long double bam = 18446744073709551616.0L / (2.0L * PI_L * (long double)(float)c.track_m * 1000.0L);
    assert_true(fabsl((long double)x.bam_per_mm_q32 - bam) <= 1.0L);
    assert_true(x.max_speed_mm_s_q32 == (uint64_t)2000u << 32);
    const char *bad = "x";
    assert_int_equal(lloc_odom_fx_cfg_validate(&x, &bad), LLOC_OK);
    assert_null(bad);
}

static void test_counter_diff_as_float_build(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 11u);
    static const uint32_t edge[] = {0u, 1u, 2u, 0x7FFFu, 0x8000u, 0x8001u, 0xFFFFu, 0x10000u, 0x7FFFFFFFu,
                                    0x80000000u, 0x80000001u, 0xFFFFFFFEu, 0xFFFFFFFFu};
    for (size_t i = 0; i < sizeof edge / sizeof edge[0]; ++i) {
        for (size_t j = 0; j < sizeof edge / sizeof edge[0]; ++j) {
            assert_int_equal(lloc_odom_fx_counter_diff(edge[i], edge[j], 16), lloc_odom_counter_diff(edge[i], edge[j], 16));
            assert_int_equal(lloc_odom_fx_counter_diff(edge[i], edge[j], 32), lloc_odom_counter_diff(edge[i], edge[j], 32));
        }
    }
    for (int k = 0; k < 100000; ++k) {
        const uint32_t a = (uint32_t)(lloc_rng_uniform(&rng) * 4294967296.0);
        const uint32_t b = (uint32_t)(lloc_rng_uniform(&rng) * 4294967296.0);
        assert_int_equal(lloc_odom_fx_counter_diff(a, b, 16), lloc_odom_counter_diff(a, b, 16));
        assert_int_equal(lloc_odom_fx_counter_diff(a, b, 32), lloc_odom_counter_diff(a, b, 32));
    }
}

/* ---- tick streams --------------------------------------------------------------------------- */

#define KIND_STEADY 0   /* constant speed: the same rounding every step (the worst case without the carry) */
#define KIND_WANDER 1   /* random speeds with reversals, jittered periods */
#define KIND_GLITCH 2   /* WANDER plus single-reading glitches and counter resets */

typedef struct {
    const char *name;
    uint8_t bits;
    float diameter_m;
    float track_m;
    float ratio;
    uint32_t tpr;
    int8_t ls;
    int8_t rs;
    uint32_t start;   /* first counter value (near a wrap) */
    int kind;
    uint32_t n_steps;
} prv_case_t;

static const prv_case_t k_cases[] = {
    {"steady 32 bit from near the top", 32u, 0.10f, 0.60f, 1.0f, 2048u, 1, 1, 0xFFFFF000u, KIND_STEADY, 100000u},
    {"steady 16 bit, unequal wheels, signs", 16u, 0.10f, 0.60f, 1.013f, 2048u, -1, 1, 0xFF00u, KIND_STEADY, 100000u},
    {"wander 16 bit, reversals", 16u, 0.10f, 0.60f, 1.0f, 2048u, 1, 1, 0u, KIND_WANDER, 100000u},
    {"wander 32 bit, odd geometry", 32u, 0.1537f, 0.4123f, 0.9871f, 1000u, 1, -1, 0x80000000u, KIND_WANDER, 100000u},
    {"wander 32 bit, coarse encoder", 32u, 0.25f, 1.2f, 1.2f, 90u, 1, 1, 0xFFFFFFFFu, KIND_WANDER, 100000u},
    {"glitches and resets 16 bit", 16u, 0.10f, 0.60f, 1.0f, 2048u, 1, 1, 0xFFF0u, KIND_GLITCH, 100000u},
    {"glitches and resets 32 bit, fine encoder", 32u, 0.08f, 0.35f, 1.1f, 16777216u, 1, 1, 5u, KIND_GLITCH, 100000u},
};

typedef struct {
    uint32_t n_ok;
    uint32_t n_jump;
    uint32_t n_status_diff;
    long double worst_step_mm;
    long double sum_err_mm;       /* |sum fixed - exact|, left wheel */
    long double sum_err_r_mm;
    long double sum_err_ds_mm;
    long double sum_err_bam;
    long double float_sum_err_mm; /* the float build's, for scale */
    long double travel_mm;
    long double ticks;            /* |ticks| summed over both wheels */
    long double bam_per_mm;
} prv_result_t;

static uint32_t prv_mask(uint8_t bits, int64_t v) { return bits == 16u ? (uint32_t)v & 0xFFFFu : (uint32_t)v; }

static void prv_run(const prv_case_t *cs, prv_result_t *res)
{
    lloc_odom_cfg_t fc;
    lloc_odom_cfg_default(&fc);
    fc.counter_bits = cs->bits;
    fc.wheel_diameter_m = cs->diameter_m;
    fc.track_m = cs->track_m;
    fc.wheel_ratio = cs->ratio;
    fc.ticks_per_rev = cs->tpr;
    fc.left_sign = cs->ls;
    fc.right_sign = cs->rs;
    assert_int_equal(lloc_odom_cfg_validate(&fc, NULL), LLOC_OK);
    const lloc_odom_cfg_f32_t b = prv_f32_of(&fc);
    lloc_odom_fx_cfg_t xc;
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &xc, NULL), LLOC_OK);
    long double ml;
    long double mr;
    prv_exact_mpt(&fc, &ml, &mr);
    const long double bam_per_mm = 4294967296.0L / (2.0L * PI_L * (long double)cs->track_m * 1000.0L);

    lloc_odom_t fo;
    lloc_odom_fx_t xo;
    lloc_odom_init(&fo, &fc);
    lloc_odom_fx_init(&xo, &xc);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 1234u + (uint64_t)cs->kind);
    memset(res, 0, sizeof *res);

    int64_t cl = (int64_t)cs->start;  /* the true counts (unwrapped) */
    int64_t cr = (int64_t)cs->start + 77;
    long double vl = 0.0L;            /* wheel speeds, m/s */
    long double vr = 0.0L;
    long double frac_l = 0.0L;
    long double frac_r = 0.0L;
    int64_t sum_l = 0;
    int64_t sum_r = 0;
    int64_t sum_ds = 0;
    int64_t sum_th = 0;
    long double ex_l = 0.0L;
    long double ex_r = 0.0L;
    long double fl_l = 0.0L;
    int64_t anchor_l = cl;            /* the true counts at the fixed odometry's anchor */
    int64_t anchor_r = cr;
    const int64_t glitch = (int64_t)(60.0L / ml) + 1;  /* 60 mm: far beyond 2 m/s in 11 ms */
    const int64_t reset = (int64_t)(100.0L / ml) + 1;
    for (uint32_t k = 0; k <= cs->n_steps; ++k) {
        uint32_t dt_us = 10000u;
        if (cs->kind == KIND_STEADY) {
            cl += 19;
            cr += 21;
        } else {
            dt_us = 9000u + (uint32_t)(lloc_rng_uniform(&rng) * 2000.0);
            vl += (long double)lloc_rng_range(&rng, -0.05, 0.05);
            vr += (long double)lloc_rng_range(&rng, -0.05, 0.05);
            vl = vl > 1.5L ? 1.5L : (vl < -1.5L ? -1.5L : vl);
            vr = vr > 1.5L ? 1.5L : (vr < -1.5L ? -1.5L : vr);
            /* ticks this period, keeping the fraction (a real encoder) */
            frac_l += vl * (long double)dt_us * 1e-3L / ml * (long double)cs->ls;
            frac_r += vr * (long double)dt_us * 1e-3L / mr * (long double)cs->rs;
            const int64_t tl = (int64_t)floorl(frac_l);
            const int64_t tr = (int64_t)floorl(frac_r);
            frac_l -= (long double)tl;
            frac_r -= (long double)tr;
            cl += tl;
            cr += tr;
        }
        int64_t off = 0;
        if (cs->kind == KIND_GLITCH && k % 997u == 500u) {
            off = glitch;  /* one bad reading */
        }
        if (cs->kind == KIND_GLITCH && k % 5003u == 2000u) {
            cl += reset;  /* the counter reset: jumps until re-anchored */
        }
        const uint32_t rl = prv_mask(cs->bits, cl + off);
        const uint32_t rr = prv_mask(cs->bits, cr);
        lloc_odom_delta_t fd;
        lloc_odom_fx_delta_t xd;
        const lloc_status_t sf = lloc_odom_update(&fo, rl, rr, (lloc_real_t)((double)dt_us * 1e-6), &fd);
        const lloc_status_t sx = lloc_odom_fx_update(&xo, rl, rr, dt_us, &xd, &st);
        if (sf != sx) {
            res->n_status_diff++;
        }
        if (sx == LLOC_ERR_JUMP) {
            res->n_jump++;
            if (xo.since_anchor_us == 0u) {  /* re-anchored at this reading */
                anchor_l = cl + off;
                anchor_r = cr;
            }
            continue;
        }
        assert_int_equal(sx, LLOC_OK);
        /* the exact travel since the anchor, from the true counts (independent of the diff) */
        const long double el = (long double)cs->ls * (long double)(cl + off - anchor_l) * ml;
        const long double er = (long double)cs->rs * (long double)(cr - anchor_r) * mr;
        anchor_l = cl + off;
        anchor_r = cr;
        if (k == 0u) {
            continue;  /* priming */
        }
        res->n_ok++;
        const long double dl = (long double)xd.d_left_mm_q14 * LSB_MM;
        const long double dr = (long double)xd.d_right_mm_q14 * LSB_MM;
        const long double e1 = fabsl(dl - el);
        const long double e2 = fabsl(dr - er);
        res->worst_step_mm = fmaxl(res->worst_step_mm, fmaxl(e1, e2));
        const long double step_ticks = fabsl(el / ml) + fabsl(er / mr);
        assert_true(e1 <= STEP_TOL_MM(step_ticks) && e2 <= STEP_TOL_MM(step_ticks));
        assert_true(fabsl((long double)xd.ds_mm_q14 * LSB_MM - 0.5L * (el + er)) <= STEP_TOL_MM(step_ticks));
        assert_true(fabsl((long double)xd.dtheta_bam - (er - el) * bam_per_mm) <= STEP_TOL_BAM(step_ticks, bam_per_mm));
        assert_int_equal(xd.dt_us, (uint32_t)(fd.dt_s * 1e6 + 0.5));
        res->ticks += step_ticks;
        sum_l += xd.d_left_mm_q14;
        sum_r += xd.d_right_mm_q14;
        sum_ds += xd.ds_mm_q14;
        sum_th += xd.dtheta_bam;
        ex_l += el;
        ex_r += er;
        fl_l += (long double)fd.d_left_m * 1000.0L;
    }
    res->sum_err_mm = fabsl((long double)sum_l * LSB_MM - ex_l);
    res->sum_err_r_mm = fabsl((long double)sum_r * LSB_MM - ex_r);
    res->sum_err_ds_mm = fabsl((long double)sum_ds * LSB_MM - 0.5L * (ex_l + ex_r));
    res->sum_err_bam = fabsl((long double)sum_th - (ex_r - ex_l) * bam_per_mm);
    res->float_sum_err_mm = fabsl(fl_l - ex_l);
    res->travel_mm = ex_l;
    res->bam_per_mm = bam_per_mm;
    assert_int_equal(st.n_overflow, 0u);
    assert_int_equal(xo.n_jumps, fo.n_jumps);
    assert_int_equal(xo.n_reanchors, fo.n_reanchors);
    assert_int_equal(xo.n_steps, fo.n_steps);
}

static void test_streams_against_float_and_exact(void **state)
{
    (void)state;
    printf("  %-42s %7s %5s %4s %11s %11s %11s %11s %10s %12s\n", "stream (1e5 steps)", "ok", "jump", "diff",
           "step max mm", "sum L mm", "sum ds mm", "sum dth BAM", "float L mm", "travel L m");
    for (size_t i = 0; i < sizeof k_cases / sizeof k_cases[0]; ++i) {
        prv_result_t r;
        prv_run(&k_cases[i], &r);
        printf("  %-42s %7u %5u %4u %11.3Le %11.3Le %11.3Le %11.3Lf %10.3Le %12.3Lf\n", k_cases[i].name, r.n_ok,
               r.n_jump, r.n_status_diff, r.worst_step_mm, r.sum_err_mm, r.sum_err_ds_mm, r.sum_err_bam,
               r.float_sum_err_mm, r.travel_mm * 1e-3L);
        assert_int_equal(r.n_status_diff, 0u);
        assert_true(r.sum_err_mm <= SUM_TOL_MM(r.ticks));
        assert_true(r.sum_err_r_mm <= SUM_TOL_MM(r.ticks));
        assert_true(r.sum_err_ds_mm <= SUM_TOL_MM(r.ticks));
        assert_true(r.sum_err_bam <= SUM_TOL_BAM(r.ticks, r.bam_per_mm));
        if (k_cases[i].kind == KIND_GLITCH) {
            assert_true(r.n_jump > 100u);
        }
    }
}

/* the bound of the jump test, to the tick: default geometry, 2 m/s, 10 ms: 20 mm + one tick of
 * slack = 131.37 ticks: 131 pass, 132 are a jump, in both builds */
static void test_jump_bound_to_the_tick(void **state)
{
    (void)state;
    lloc_odom_cfg_t fc;
    lloc_odom_cfg_default(&fc);
    lloc_odom_fx_cfg_t xc;
    lloc_odom_fx_cfg_default(&xc);
    static const struct {
        uint32_t ticks;
        uint32_t dt_us;
        lloc_status_t want;
    } rows[] = {{131u, 10000u, LLOC_OK}, {132u, 10000u, LLOC_ERR_JUMP}, {1304u, 100000u, LLOC_OK},
                {1305u, 100000u, LLOC_ERR_JUMP}, {1u, 0u, LLOC_OK}, {2u, 0u, LLOC_ERR_JUMP}};
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        for (int dir = -1; dir <= 1; dir += 2) {
            lloc_odom_t fo;
            lloc_odom_fx_t xo;
            lloc_odom_init(&fo, &fc);
            lloc_odom_fx_init(&xo, &xc);
            lloc_fx_stats_t st;
            lloc_fx_stats_reset(&st);
            lloc_odom_delta_t fd;
            lloc_odom_fx_delta_t xd;
            assert_int_equal(lloc_odom_update(&fo, 100u, 100u, 0.01f, &fd), LLOC_OK);
            assert_int_equal(lloc_odom_fx_update(&xo, 100u, 100u, 10000u, &xd, &st), LLOC_OK);
            const uint32_t r = 100u + (uint32_t)((int32_t)rows[i].ticks * dir);
            const lloc_status_t sf = lloc_odom_update(&fo, 100u, r, (lloc_real_t)((double)rows[i].dt_us * 1e-6), &fd);
            const lloc_status_t sx = lloc_odom_fx_update(&xo, 100u, r, rows[i].dt_us, &xd, &st);
            assert_int_equal(sx, rows[i].want);
            assert_int_equal(sf, rows[i].want);
        }
    }
}

/* a step beyond Q18.14 (more than 131 m in one step, only possible after a long dt): reported */
static void test_overflow_reported_not_wrapped(void **state)
{
    (void)state;
    lloc_odom_cfg_t fc;
    lloc_odom_cfg_default(&fc);
    fc.wheel_diameter_m = 2.0f;
    fc.ticks_per_rev = 1u;  /* 6283 mm per tick */
    fc.max_wheel_speed_m_s = 20.0f;
    const lloc_odom_cfg_f32_t b = prv_f32_of(&fc);
    lloc_odom_fx_cfg_t xc;
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &xc, NULL), LLOC_OK);
    lloc_odom_fx_t xo;
    lloc_odom_fx_init(&xo, &xc);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_odom_fx_delta_t xd;
    assert_int_equal(lloc_odom_fx_update(&xo, 0u, 0u, 0u, &xd, &st), LLOC_OK);
    /* 20 ticks = 125.7 m: fits */
    assert_int_equal(lloc_odom_fx_update(&xo, 20u, 20u, 100000000u, &xd, &st), LLOC_OK);
    assert_true(xd.d_left_mm_q14 > 2000000000);
    assert_int_equal(st.n_overflow, 0u);
    /* 21 more = 131.9 m: beyond, counted, zero motion, the anchor moved on */
    assert_int_equal(lloc_odom_fx_update(&xo, 41u, 41u, 100000000u, &xd, &st), LLOC_ERR_OVERFLOW);
    assert_int_equal(xd.d_left_mm_q14, 0);
    assert_int_equal(st.n_overflow, 1u);
    assert_int_equal(lloc_odom_fx_update(&xo, 42u, 42u, 1000000u, &xd, &st), LLOC_OK);
    assert_true(llabs((long long)xd.d_left_mm_q14 - 6283 * 16384LL) < 16384LL);
    /* 71 minutes without an accepted step: the span saturates and is counted */
    lloc_fx_stats_reset(&st);
    xo.since_anchor_us = UINT32_MAX - 5u;
    assert_int_equal(lloc_odom_fx_update(&xo, 42u, 42u, 10u, &xd, &st), LLOC_OK);
    assert_int_equal(xd.dt_us, UINT32_MAX);
    assert_int_equal(st.n_overflow, 1u);
}

static void test_bad_configuration_and_arguments(void **state)
{
    (void)state;
    lloc_odom_cfg_t fc;
    lloc_odom_cfg_default(&fc);
    const lloc_odom_cfg_f32_t good = prv_f32_of(&fc);
    static const struct {
        const char *field;
        float d, l, v, q;
        uint32_t tpr;
        uint8_t bits;
        int8_t ls;
    } rows[] = {
        {"odom.wheel_diameter_m", 0.01f, 0.6f, 2.0f, 1.0f, 2048u, 32u, 1},
        {"odom.wheel_diameter_m", 2.0001f, 0.6f, 2.0f, 1.0f, 2048u, 32u, 1},
        {"odom.track_m", 0.1f, 0.0499f, 2.0f, 1.0f, 2048u, 32u, 1},
        {"odom.track_m", 0.1f, 5.001f, 2.0f, 1.0f, 2048u, 32u, 1},
        {"odom.ticks_per_rev", 0.1f, 0.6f, 2.0f, 1.0f, 0u, 32u, 1},
        {"odom.ticks_per_rev", 0.1f, 0.6f, 2.0f, 1.0f, (1u << 24) + 1u, 32u, 1},
        {"odom.counter_bits", 0.1f, 0.6f, 2.0f, 1.0f, 2048u, 24u, 1},
        {"odom.left_sign", 0.1f, 0.6f, 2.0f, 1.0f, 2048u, 32u, 0},
        {"odom.max_wheel_speed_m_s", 0.1f, 0.6f, 0.0f, 1.0f, 2048u, 32u, 1},
        {"odom.max_wheel_speed_m_s", 0.1f, 0.6f, 20.01f, 1.0f, 2048u, 32u, 1},
        {"odom.wheel_ratio", 0.1f, 0.6f, 2.0f, 0.79f, 2048u, 32u, 1},
        {"odom.wheel_ratio", 0.1f, 0.6f, 2.0f, 1.2501f, 2048u, 32u, 1},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        lloc_odom_cfg_t c = fc;
        c.wheel_diameter_m = rows[i].d;
        c.track_m = rows[i].l;
        c.max_wheel_speed_m_s = rows[i].v;
        c.wheel_ratio = rows[i].q;
        c.ticks_per_rev = rows[i].tpr;
        c.counter_bits = rows[i].bits;
        c.left_sign = rows[i].ls;
        const char *bf = NULL;
        assert_int_equal(lloc_odom_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
        assert_string_equal(bf, rows[i].field);
        const lloc_odom_cfg_f32_t b = prv_f32_of(&c);
        lloc_odom_fx_cfg_t out;
        unsigned char before[sizeof out];
        memset(&out, 0x5A, sizeof out);
        memcpy(before, &out, sizeof out);
        const char *bx = NULL;
        assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &out, &bx), LLOC_ERR_RANGE);
        assert_string_equal(bx, rows[i].field);
        assert_memory_equal(&out, before, sizeof out);
    }
    /* NaN and Inf are refused */
    lloc_odom_cfg_f32_t b = good;
    lloc_odom_fx_cfg_t out;
    b.wheel_diameter_m = 0x7FC00000u;
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &out, NULL), LLOC_ERR_RANGE);
    b = good;
    b.max_wheel_speed_m_s = 0x7F800000u;
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &out, NULL), LLOC_ERR_RANGE);
    assert_int_equal(lloc_odom_fx_cfg_from_f32(NULL, LLOC_CFG_FX_EXACT, &out, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&good, 7u, &out, NULL), LLOC_ERR_ARG);
    /* the one bound where the two builds differ: track 0.05f (> 0.05 exactly, not > 0.05f) */
    b = good;
    b.track_m = prv_bits(0.05f);
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &out, NULL), LLOC_OK);
    assert_int_equal(lloc_odom_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &out, NULL), LLOC_ERR_RANGE);
    lloc_odom_cfg_t c = fc;
    c.track_m = 0.05f;
    assert_int_equal(lloc_odom_cfg_validate(&c, NULL),
                     (sizeof(lloc_real_t) == sizeof(float)) ? LLOC_ERR_RANGE : LLOC_OK);
    /* a broken fixed configuration is refused by its own validation */
    lloc_odom_fx_cfg_t x;
    lloc_odom_fx_cfg_default(&x);
    x.bam_per_mm_q32 = 0;
    const char *bx = NULL;
    assert_int_equal(lloc_odom_fx_cfg_validate(&x, &bx), LLOC_ERR_RANGE);
    assert_string_equal(bx, "odom.track_m");
    assert_int_equal(lloc_odom_fx_cfg_validate(NULL, NULL), LLOC_ERR_ARG);
    /* NULL arguments leave the state alone */
    lloc_odom_fx_cfg_default(&x);
    lloc_odom_fx_t od;
    lloc_odom_fx_init(&od, &x);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_odom_fx_delta_t d;
    assert_int_equal(lloc_odom_fx_update(NULL, 0u, 0u, 0u, &d, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_odom_fx_update(&od, 0u, 0u, 0u, NULL, &st), LLOC_ERR_ARG);
    assert_int_equal(lloc_odom_fx_update(&od, 0u, 0u, 0u, &d, NULL), LLOC_ERR_ARG);
    assert_false(od.primed);
}

/* without the carried remainder the steady stream's error grows with the steps: the carry is what
 * keeps the sum within half a unit (this pins it: a constant 19 ticks is 2.914 mm = 47,746.8
 * units per step, rounded the same way every step) */
static void test_carry_keeps_the_sum(void **state)
{
    (void)state;
    lloc_odom_fx_cfg_t x;
    lloc_odom_fx_cfg_default(&x);
    lloc_odom_fx_t od;
    lloc_odom_fx_init(&od, &x);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_odom_fx_delta_t d;
    assert_int_equal(lloc_odom_fx_update(&od, 0u, 0u, 10000u, &d, &st), LLOC_OK);
    int64_t sum = 0;
    int32_t lo = INT32_MAX;
    int32_t hi = INT32_MIN;
    for (uint32_t k = 1; k <= 1000u; ++k) {
        assert_int_equal(lloc_odom_fx_update(&od, 19u * k, 19u * k, 10000u, &d, &st), LLOC_OK);
        sum += d.d_left_mm_q14;
        lo = d.d_left_mm_q14 < lo ? d.d_left_mm_q14 : lo;
        hi = d.d_left_mm_q14 > hi ? d.d_left_mm_q14 : hi;
    }
    const long double exact = 19000.0L * (long double)x.mm_per_tick_left_q44 / 17592186044416.0L * 16384.0L;
    assert_true(fabsl((long double)sum - exact) <= 0.5L);
    assert_int_equal(hi - lo, 1);  /* the steps alternate between the two neighbours */
}

/* every check of lloc_odom_fx_cfg_validate on the fixed fields themselves, in its order: each
 * field at its bound is accepted and one unit beyond it refused with the field's name; two bad
 * fields name the first */
static void test_fx_validate_names_each_field(void **state)
{
    (void)state;
    lloc_odom_fx_cfg_t good;
    lloc_odom_fx_cfg_default(&good);
    const char *bf = "unset";
    assert_int_equal(lloc_odom_fx_cfg_validate(&good, &bf), LLOC_OK);
    assert_null(bf);
    const int64_t mpt_max = (int64_t)1 << 57;
    int n = 0;
    lloc_odom_fx_cfg_t base = good;  /* each case from the slack at its largest */
    base.slack_q44 = mpt_max;
#define PRV_CASE(f, ok, bad, name) \
    do { \
        LLOC_TEST_FIELD_BOUND(lloc_odom_fx_cfg_t, lloc_odom_fx_cfg_validate, base, f, ok, bad, name); \
        ++n; \
    } while (0)
    PRV_CASE(mm_per_tick_left_q44, 1, 0, "odom.wheel_diameter_m");
    PRV_CASE(mm_per_tick_left_q44, mpt_max, mpt_max + 1, "odom.wheel_diameter_m");
    PRV_CASE(mm_per_tick_right_q44, 1, 0, "odom.wheel_diameter_m");
    PRV_CASE(mm_per_tick_right_q44, mpt_max, mpt_max + 1, "odom.wheel_diameter_m");
    PRV_CASE(slack_q44, good.slack_q44, good.slack_q44 - 1, "odom.wheel_ratio");
    PRV_CASE(slack_q44, mpt_max, mpt_max + 1, "odom.wheel_ratio");
    PRV_CASE(bam_per_mm_q32, 1, 0, "odom.track_m");
    PRV_CASE(bam_per_mm_q32, (int64_t)1 << 56, ((int64_t)1 << 56) + 1, "odom.track_m");
    PRV_CASE(counter_bits, 16u, 24u, "odom.counter_bits");
    PRV_CASE(counter_bits, 32u, 0u, "odom.counter_bits");
    PRV_CASE(left_sign, -1, 0, "odom.left_sign");
    PRV_CASE(left_sign, 1, 2, "odom.left_sign");
    PRV_CASE(right_sign, -1, 0, "odom.right_sign");
    PRV_CASE(right_sign, 1, -2, "odom.right_sign");
    PRV_CASE(max_speed_mm_s_q32, 1u, 0u, "odom.max_wheel_speed_m_s");
    PRV_CASE(max_speed_mm_s_q32, (uint64_t)20000u << 32, ((uint64_t)20000u << 32) + 1u, "odom.max_wheel_speed_m_s");
#undef PRV_CASE
    assert_int_equal(n, 16);
    lloc_odom_fx_cfg_t c = good;
    c.counter_bits = 24u;
    c.right_sign = 0;
    assert_int_equal(lloc_odom_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "odom.counter_bits");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_match_the_float_defaults),
        cmocka_unit_test(test_fx_validate_names_each_field),
        cmocka_unit_test(test_counter_diff_as_float_build),
        cmocka_unit_test(test_streams_against_float_and_exact),
        cmocka_unit_test(test_jump_bound_to_the_tick),
        cmocka_unit_test(test_overflow_reported_not_wrapped),
        cmocka_unit_test(test_bad_configuration_and_arguments),
        cmocka_unit_test(test_carry_keeps_the_sum),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
