/* The integrity monitor in fixed point (integrity_fx.h) beside the float monitor (integrity.h) on
 * the same evidence: the cases of test_integrity.c run on both, the fixed one asserted as the
 * float one is there and both compared after every call (state, reasons, runs, counts); random
 * sequences of scans, NIS values, headings, covariances and new poses, the decisions counted;
 * the direction share and the ray test against the float functions; the configuration. */
#include "test_util.h"

#include <float.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/cfg_fx.h"
#include "lineloc/integrity.h"
#include "lineloc/integrity_fx.h"

#define HALF_PI 1.5707963267948966
#define PI_D 3.14159265358979323846
#define MS 1000u /* us */
#define Q14_PER_M 16384000.0
#define Q24 16777216.0
#define SHARE_TOL 2e-6       /* dir_share fixed vs float (the float's own rounding) */
#define RAY_T_TOL 1e-4       /* ray parameter, relative */
#define MIN_AGREEMENT 0.999  /* the share of equal decisions */

static uint32_t prv_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

static lloc_integ_cfg_f32_t prv_cfg_bits(const lloc_integ_cfg_t *c)
{
    lloc_integ_cfg_f32_t b;
    b.lost_after_ms = c->lost_after_ms;
    b.degraded_after_ms = c->degraded_after_ms;
    b.good_after_scans = c->good_after_scans;
    b.min_wall_segments = c->min_wall_segments;
    b.min_wall_length_m = prv_bits((float)c->min_wall_length_m);
    b.min_explained_share = prv_bits((float)c->min_explained_share);
    b.good_share = prv_bits((float)c->good_share);
    b.free_space = c->free_space;
    b.through_margin_m = prv_bits((float)c->through_margin_m);
    b.agree_angle_rad = prv_bits((float)c->agree_angle_rad);
    b.nis_mean_max = prv_bits((float)c->nis_mean_max);
    b.nis_cap = prv_bits((float)c->nis_cap);
    b.heading_reject_count = c->heading_reject_count;
    b.max_sigma_xy_m = prv_bits((float)c->max_sigma_xy_m);
    b.max_sigma_theta_rad = prv_bits((float)c->max_sigma_theta_rad);
    b.lost_sigma_xy_m = prv_bits((float)c->lost_sigma_xy_m);
    b.blind_after_ms = c->blind_after_ms;
    return b;
}

/* float value -> Q format, rounded, saturated; NaN -> nan_to */
static int64_t prv_q(double v, double scale, int64_t nan_to)
{
    if (isnan(v)) {
        return nan_to;
    }
    const double x = floor(v * scale + 0.5);
    if (x >= 9.2e18) {
        return INT64_MAX;
    }
    if (x <= -9.2e18) {
        return INT64_MIN;
    }
    return (int64_t)x;
}

static void prv_ev_fx(const lloc_integ_scan_t *ev, lloc_integ_fx_scan_t *x)
{
    /* a NaN length is no wall (the fixed localizer cannot make one): 0 */
    x->wall_length_mm_q14 = prv_q((double)ev->wall_length_m, Q14_PER_M, 0);
    x->fused_length_mm_q14 = prv_q((double)ev->fused_length_m, Q14_PER_M, 0);
    x->n_wall_segments = ev->n_wall_segments;
    for (int q = 0; q < 3; ++q) {
        x->wall_nn_mm_q14[q] = prv_q((double)ev->wall_nn[q], Q14_PER_M, 0);
        x->fused_nn_mm_q14[q] = prv_q((double)ev->fused_nn[q], Q14_PER_M, 0);
    }
}

/* the twin: both monitors, one clock, one P */
typedef struct {
    lloc_integ_cfg_t cfg;
    lloc_integ_t m;
    lloc_integ_fx_t x;
    uint64_t t_us;
    lloc_real_t P[9];
    uint32_t n_calls;
    uint32_t n_diff;   /* calls after which a decision differed */
    bool strict;       /* fail at the first difference (the ported cases) */
} tw_t;

/* the configuration as a binary32 store holds it (a no-op in the float build; in the double build
 * the monitor must see the same values as the fixed one converts) */
static void prv_round_cfg(lloc_integ_cfg_t *c)
{
    lloc_real_t *r[] = {&c->min_wall_length_m, &c->min_explained_share, &c->good_share, &c->through_margin_m,
                        &c->agree_angle_rad, &c->nis_mean_max, &c->nis_cap, &c->max_sigma_xy_m,
                        &c->max_sigma_theta_rad, &c->lost_sigma_xy_m};
    for (size_t i = 0; i < sizeof r / sizeof r[0]; ++i) {
        *r[i] = (lloc_real_t)(float)*r[i];
    }
}

static void prv_fxcfg(tw_t *f, lloc_integ_fx_cfg_t *c)
{
    prv_round_cfg(&f->cfg);
    const lloc_integ_cfg_f32_t b = prv_cfg_bits(&f->cfg);
    assert_int_equal(lloc_integ_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, c, NULL), LLOC_OK);
}

static void prv_compare(tw_t *f)
{
    f->n_calls++;
    const bool same = f->m.state == f->x.state && f->m.reasons == f->x.reasons && f->m.bad_run == f->x.bad_run &&
                      f->m.bad_ms == f->x.bad_ms && f->m.good_scans == f->x.good_scans &&
                      f->m.heading_rejects == f->x.heading_rejects && f->m.lost_count == f->x.lost_count &&
                      f->m.degraded_count == f->x.degraded_count && f->m.nis_n == f->x.nis_n;
    if (!same) {
        f->n_diff++;
        if (getenv("TW_VERBOSE") != NULL && f->n_diff < 40u) {
            printf("diff call %u: float state %u reasons 0x%x run %u %u ms good %u nis %u h %u | fixed %u 0x%x %u %u ms %u nis %u h %u; "
                   "share f %.9f x %.9f nis mean f %.9f x %.9f sig f %.9f x %.9f\n",
                   (unsigned)f->n_calls, f->m.state, f->m.reasons, f->m.bad_run, (unsigned)f->m.bad_ms,
                   f->m.good_scans, f->m.nis_n, f->m.heading_rejects, f->x.state, f->x.reasons, f->x.bad_run, (unsigned)f->x.bad_ms, f->x.good_scans, f->x.nis_n, f->x.heading_rejects,
                   (double)f->m.explained_share, f->x.explained_share_q30 / 1073741824.0, (double)f->m.nis_mean, f->x.nis_mean_q24 / Q24,
                   (double)f->m.sigma_xy_m, f->x.sigma_xy_mm_q14 / Q14_PER_M);
        }
        if (f->strict) {
            printf("call %u: float state %u reasons 0x%x run %u %u ms good %u | fixed %u 0x%x %u %u ms %u\n",
                   (unsigned)f->n_calls, f->m.state, f->m.reasons, f->m.bad_run, (unsigned)f->m.bad_ms,
                   f->m.good_scans, f->x.state, f->x.reasons, f->x.bad_run, (unsigned)f->x.bad_ms, f->x.good_scans);
            fail();
        }
    }
}

static void prv_tw(tw_t *f)
{
    memset(f, 0, sizeof *f);
    lloc_integ_cfg_default(&f->cfg);
    lloc_integ_init(&f->m);
    lloc_integ_fx_init(&f->x);
    f->t_us = 5000000u;
    f->P[0] = f->P[4] = LLOC_R(1e-4);
    f->P[8] = LLOC_R(1e-4);
    f->strict = true;
}

static void tw_scan(tw_t *f, uint64_t t_us, const lloc_integ_scan_t *ev)
{
    lloc_integ_fx_cfg_t c;
    prv_fxcfg(f, &c);
    lloc_integ_fx_scan_t x;
    prv_ev_fx(ev, &x);
    lloc_integ_scan(&f->m, &f->cfg, t_us, ev);
    lloc_integ_fx_scan(&f->x, &c, t_us, &x);
    prv_compare(f);
}

static void tw_cyc(tw_t *f)
{
    lloc_integ_fx_cfg_t c;
    prv_fxcfg(f, &c);
    lloc_q40_24_t P[9];
    for (int i = 0; i < 9; ++i) {
        P[i] = prv_q((double)f->P[i], 1e6 * Q24, INT64_MAX);  /* m^2 -> mm^2, m rad -> mm mrad, rad^2 -> mrad^2 */
    }
    lloc_integ_cycle(&f->m, &f->cfg, f->P, f->t_us);
    lloc_integ_fx_cycle(&f->x, &c, P, f->t_us);
    prv_compare(f);
}

static void tw_nis(tw_t *f, lloc_real_t nis)
{
    lloc_integ_fx_cfg_t c;
    prv_fxcfg(f, &c);
    lloc_integ_line_nis(&f->m, &f->cfg, nis);
    lloc_integ_fx_line_nis(&f->x, &c, prv_q((double)nis, Q24, INT64_MAX));
    prv_compare(f);
}

static void tw_heading(tw_t *f, uint8_t acc)
{
    lloc_integ_fx_cfg_t c;
    prv_fxcfg(f, &c);
    lloc_integ_heading(&f->m, &f->cfg, acc);
    lloc_integ_fx_heading(&f->x, &c, acc);
    prv_compare(f);
}

static void tw_new_pose(tw_t *f)
{
    lloc_integ_new_pose(&f->m);
    lloc_integ_fx_new_pose(&f->x);
    prv_compare(f);
}

static void tw_force_lost(tw_t *f, uint8_t r)
{
    lloc_integ_force_lost(&f->m, r);
    lloc_integ_fx_force_lost(&f->x, r);
    prv_compare(f);
}

#define SCAN_EV(wall, fused, n) {.wall_length_m = (wall), .fused_length_m = (fused), .n_wall_segments = (n)}

/* test_integrity.c's prv_cycle: three 2 m walls, share of their length fused (< 0: none in view) */
static void prv_cycle(tw_t *f, double share, uint32_t period_ms)
{
    f->t_us += (uint64_t)period_ms * MS;
    lloc_integ_scan_t ev = SCAN_EV(LLOC_R(6.0), (lloc_real_t)(6.0 * share), 3u);
    if (share < 0.0) {
        ev.n_wall_segments = 0u;
        ev.wall_length_m = LLOC_R(0.0);
        ev.fused_length_m = LLOC_R(0.0);
    }
    tw_scan(f, f->t_us, &ev);
    tw_cyc(f);
}

static int prv_until(tw_t *f, double share, uint8_t want, int limit_ms)
{
    for (int t = 100; t <= limit_ms; t += 100) {
        prv_cycle(f, share, 100u);
        if (f->x.state == want) {
            return t;
        }
    }
    return -1;
}

/* ---- configuration ---------------------------------------------------------------------------- */

static void test_cfg_defaults_and_every_range(void **state)
{
    (void)state;
    lloc_integ_cfg_t good;
    lloc_integ_cfg_default(&good);
    const lloc_integ_cfg_f32_t gb = prv_cfg_bits(&good);
    lloc_integ_fx_cfg_t a;
    lloc_integ_fx_cfg_t d;
    assert_int_equal(lloc_integ_fx_cfg_from_f32(&gb, LLOC_CFG_FX_EXACT, &a, NULL), LLOC_OK);
    lloc_integ_fx_cfg_default(&d);
    assert_true(a.min_wall_length_mm_q14 == d.min_wall_length_mm_q14 && a.good_share_q30 == d.good_share_q30 &&
                a.min_explained_share_q30 == d.min_explained_share_q30 && a.agree_angle_bam32 == d.agree_angle_bam32 &&
                a.nis_cap_q24 == d.nis_cap_q24 && a.max_var_xy_mm2_q24 == d.max_var_xy_mm2_q24 &&
                a.max_var_theta_mrad2_q24 == d.max_var_theta_mrad2_q24 && a.lost_sigma_xy_mm_q14 == d.lost_sigma_xy_mm_q14 && a.blind_after_ms == d.blind_after_ms);
    assert_int_equal(d.blind_after_ms, 1000u);
    assert_int_equal(d.min_wall_length_mm_q14, 500 * 16384);
    assert_int_equal(d.nis_mean_max_q24, 8 * 16777216);
    assert_true(d.max_var_xy_mm2_q24 == (uint64_t)250000u * 16777216u);       /* (500 mm)^2 */
    assert_true(fabs((double)d.agree_angle_bam32 - 0.17f * 4294967296.0 / (2.0 * PI_D)) <= 0.5 + 1e-6);
    const char *bad = "x";
    assert_int_equal(lloc_integ_fx_cfg_validate(&d, &bad), LLOC_OK);
    assert_null(bad);
    assert_int_equal(lloc_integ_fx_cfg_validate(NULL, &bad), LLOC_ERR_ARG);
    /* test_integrity.c's table: each refused with the same field, in both modes */
    enum { N = 16 };
    struct {
        const char *field;
        lloc_integ_cfg_t c;
    } cases[N];
    for (int i = 0; i < N; ++i) {
        cases[i].c = good;
    }
    cases[0].field = "integ.lost_after_ms";        cases[0].c.lost_after_ms = 99u;
    cases[1].field = "integ.lost_after_ms";        cases[1].c.lost_after_ms = 60001u;
    cases[2].field = "integ.degraded_after_ms";    cases[2].c.degraded_after_ms = good.lost_after_ms + 1u;
    cases[3].field = "integ.good_after_scans";     cases[3].c.good_after_scans = 0u;
    cases[4].field = "integ.min_wall_segments";    cases[4].c.min_wall_segments = 17u;
    cases[5].field = "integ.min_wall_length_m";    cases[5].c.min_wall_length_m = LLOC_R(NAN);
    cases[6].field = "integ.min_explained_share";  cases[6].c.min_explained_share = LLOC_R(1.01);
    cases[7].field = "integ.nis_mean_max";         cases[7].c.nis_mean_max = LLOC_R(0.5);
    cases[8].field = "integ.nis_cap";              cases[8].c.nis_cap = LLOC_R(INFINITY);
    cases[9].field = "integ.heading_reject_count"; cases[9].c.heading_reject_count = 0u;
    cases[10].field = "integ.max_sigma_xy_m";      cases[10].c.max_sigma_xy_m = LLOC_R(0.0);
    cases[11].field = "integ.max_sigma_theta_rad"; cases[11].c.max_sigma_theta_rad = LLOC_R(3.3);
    cases[12].field = "integ.lost_sigma_xy_m";     cases[12].c.lost_sigma_xy_m = LLOC_R(-1.0);
    cases[13].field = "integ.min_explained_share"; cases[13].c.min_explained_share = LLOC_R(NAN);
    cases[14].field = "integ.max_sigma_xy_m";      cases[14].c.max_sigma_xy_m = LLOC_R(NAN);
    cases[15].field = "integ.blind_after_ms";      cases[15].c.blind_after_ms = 600001u;
    for (int i = 0; i < N; ++i) {
        const lloc_integ_cfg_f32_t b = prv_cfg_bits(&cases[i].c);
        for (uint8_t mode = 0u; mode <= 1u; ++mode) {
            bad = NULL;
            assert_int_equal(lloc_integ_fx_cfg_from_f32(&b, mode, &a, &bad), LLOC_ERR_RANGE);
            assert_non_null(bad);
            assert_string_equal(bad, cases[i].field);
        }
    }
    /* the bounds at their binary32 neighbours, as this build's validation has them */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 3u);
    uint32_t n = 0u;
    for (int k = 0; k < 20000; ++k) {
        lloc_integ_cfg_t c = good;
        static const float edges[] = {0.0f, 0.01f, 0.1f, 1.0f, 3.2f, 5.0f, 10.0f, 1000.0f, 1e6f};
        float e = edges[(size_t)(lloc_rng_uniform(&rng) * 9.0)];
        const int steps = (int)(lloc_rng_uniform(&rng) * 5.0) - 2;
        for (int s = 0; s < (steps < 0 ? -steps : steps); ++s) {
            e = nextafterf(e, steps < 0 ? -FLT_MAX : FLT_MAX);
        }
        lloc_real_t *fields[] = {&c.min_wall_length_m, &c.min_explained_share, &c.good_share, &c.through_margin_m,
                                 &c.agree_angle_rad, &c.nis_mean_max, &c.nis_cap, &c.max_sigma_xy_m,
                                 &c.max_sigma_theta_rad, &c.lost_sigma_xy_m};
        *fields[(size_t)(lloc_rng_uniform(&rng) * 10.0)] = (lloc_real_t)e;
        const lloc_integ_cfg_f32_t b = prv_cfg_bits(&c);
        const uint8_t mode = sizeof(lloc_real_t) == sizeof(float) ? LLOC_CFG_FX_AS_F32 : LLOC_CFG_FX_EXACT;
        const lloc_status_t want = lloc_integ_cfg_validate(&c, NULL);
        const lloc_status_t got = lloc_integ_fx_cfg_from_f32(&b, mode, &a, NULL);
        assert_int_equal(got, want);
        n++;
    }
    printf("  %u configurations at the bounds: the same status as lloc_integ_cfg_validate\n", (unsigned)n);
}

/* ---- the cases of test_integrity.c, on both monitors ------------------------------------------------ */

static void test_good_scans_keep_tracking(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (int i = 0; i < 600; ++i) {
        prv_cycle(&f, i % 3 == 0 ? 0.3 : 0.9, 100u);
        assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    }
    assert_int_equal(f.x.lost_count, 0u);
    assert_int_equal(f.x.degraded_count, 0u);
    assert_near((double)f.x.explained_share_q30 / 1073741824.0, 0.9, 1e-6);
}

static void test_bad_scans_degrade_then_lose_on_the_configured_times(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    prv_cycle(&f, 1.0, 100u);
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    assert_int_equal(prv_until(&f, 0.1, LLOC_INTEG_DEGRADED, 5000), 300);
    assert_true((f.x.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
    assert_int_equal(prv_until(&f, 0.1, LLOC_INTEG_LOST, 5000), 700);
    assert_int_equal(f.x.bad_ms, 1000u);
    assert_int_equal(f.x.lost_count, 1u);
    assert_int_equal(f.x.degraded_count, 1u);
    for (int i = 0; i < 50; ++i) {
        prv_cycle(&f, 1.0, 100u);
        assert_int_equal(f.x.state, LLOC_INTEG_LOST);
    }
    tw_new_pose(&f);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_RECOVERED);
    prv_cycle(&f, 1.0, 100u);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.x.reasons, 0u);
    prv_tw(&f);
    f.cfg.lost_after_ms = 2500u;
    f.cfg.degraded_after_ms = 0u;
    prv_cycle(&f, 0.0, 250u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    int t = 0;
    while (f.x.state != LLOC_INTEG_LOST && t < 10000) {
        prv_cycle(&f, 0.0, 250u);
        t += 250;
    }
    assert_int_equal(t, 2500);
}

static void test_a_good_scan_ends_the_run_and_recovery_needs_a_few(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (int k = 0; k < 20; ++k) {
        for (int i = 0; i < 8; ++i) {
            prv_cycle(&f, 0.0, 100u);
        }
        assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.x.state, LLOC_INTEG_LOST);
        assert_int_equal(f.x.bad_ms, 0u);
    }
    assert_int_equal(f.x.lost_count, 0u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
}

static void test_no_walls_in_view_is_no_evidence(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    f.cfg.min_wall_segments = 2u;
    for (int i = 0; i < 5; ++i) {
        prv_cycle(&f, 0.0, 100u);
    }
    const uint32_t before = f.x.bad_ms;
    for (int i = 0; i < 100; ++i) {
        f.t_us += 100u * MS;
        const lloc_integ_scan_t one = SCAN_EV(LLOC_R(5.0), LLOC_R(0.0), 1u);
        tw_scan(&f, f.t_us, &one);
        tw_cyc(&f);
        prv_cycle(&f, -1.0, 100u);
        assert_int_not_equal(f.x.state, LLOC_INTEG_LOST);
    }
    assert_int_equal(f.x.bad_ms, before);
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.x.bad_ms, before + 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(prv_until(&f, 0.0, LLOC_INTEG_LOST, 5000), (int)(f.cfg.lost_after_ms - before - 100u));
}

static void test_between_the_shares_neither_starts_nor_ends_a_run(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    int k = 0;
    for (; k < 50 && f.x.state == LLOC_INTEG_TRACKING; ++k) {
        prv_cycle(&f, 0.45, 100u);
    }
    assert_int_equal(f.x.bad_run, LLOC_INTEG_RUN_PARTIAL);
    assert_int_equal(k, (int)(f.cfg.lost_after_ms / 100u) + 1);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    for (int i = 0; i < 50; ++i) {
        prv_cycle(&f, 0.45, 100u);
        assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    }
    for (uint16_t i = 0; i + 1u < f.cfg.good_after_scans; ++i) {
        prv_cycle(&f, 0.7, 100u);
        assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    }
    prv_cycle(&f, 0.7, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    prv_tw(&f);
    for (int i = 0; i < 8; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.x.bad_run, LLOC_INTEG_RUN_BAD);
    assert_int_equal(f.x.bad_ms, 0u);
    prv_tw(&f);
    prv_cycle(&f, 0.0, 100u);
    for (int i = 0; i < 5; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    assert_int_equal(f.x.bad_ms, 500u);
    assert_int_equal(prv_until(&f, 0.45, LLOC_INTEG_LOST, 5000), (int)(f.cfg.lost_after_ms - 500u));
    prv_tw(&f);
    f.cfg.good_share = f.cfg.min_explained_share;
    prv_cycle(&f, 0.0, 100u);
    prv_cycle(&f, 0.45, 100u);
    assert_int_equal(f.x.bad_run, 0u);
    /* at the shares (fused = (float)(6 x 0.6), 0.3): whatever the float build decides, the fixed
     * one decides the same (the twin compares after every call) */
    prv_tw(&f);
    prv_cycle(&f, 0.6, 100u);
    prv_cycle(&f, 0.3, 100u);
    prv_cycle(&f, 0.6 + 1e-7, 100u);
    prv_cycle(&f, 0.3 - 1e-7, 100u);
}

static void test_windowed_nis_degrades_but_does_not_lose(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (int i = 0; i < 100; ++i) {
        tw_nis(&f, LLOC_R(2.0));
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    assert_true(f.x.nis_mean_q24 == 2 * 16777216);
    for (unsigned i = 0; i < LLOC_CFG_INTEG_WINDOW / 2u; ++i) {
        tw_nis(&f, LLOC_R(20.0));
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_NIS);
    for (int i = 0; i < 100; ++i) {
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.x.state, LLOC_INTEG_LOST);
    }
    /* a saturated (the float's NaN) or huge NIS counts as nis_cap, a negative one as 0 */
    lloc_integ_init(&f.m);
    lloc_integ_fx_init(&f.x);
    tw_nis(&f, LLOC_R(NAN));
    assert_true(f.x.nis_mean_q24 == 50 * 16777216);
    tw_nis(&f, LLOC_R(1e30));
    tw_nis(&f, LLOC_R(-5.0));
    assert_true(llabs((long long)f.x.nis_mean_q24 - (long long)(100.0 / 3.0 * Q24)) <= 1);
    for (unsigned i = 0; i < LLOC_CFG_INTEG_WINDOW; ++i) {
        tw_nis(&f, LLOC_R(1.0));
    }
    assert_true(f.x.nis_mean_q24 == 16777216);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    /* exactly at the mean's bound: 8 is not above 8 */
    prv_tw(&f);
    for (unsigned i = 0; i < LLOC_CFG_INTEG_WINDOW; ++i) {
        tw_nis(&f, LLOC_R(8.0));
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
}

static void test_camera_disagreement_halves_the_time_to_lost(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (int i = 0; i < 4; ++i) {
        tw_heading(&f, 0u);
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    tw_heading(&f, 0u);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_HEADING);
    for (int i = 0; i < 100; ++i) {
        tw_heading(&f, 0u);
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.x.state, LLOC_INTEG_LOST);
    }
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(prv_until(&f, 0.0, LLOC_INTEG_LOST, 5000), 500);
}

static void test_covariance_growth_degrades(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    f.P[0] = f.P[4] = LLOC_R(0.18);
    f.P[1] = f.P[3] = LLOC_R(0.18);
    prv_cycle(&f, 1.0, 100u);
    assert_near((double)f.x.sigma_xy_mm_q14 / 16384.0, 600.0, 0.1);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_COV);
    prv_tw(&f);
    f.P[8] = LLOC_R(0.4 * 0.4);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_COV);
    prv_tw(&f);
    f.P[4] = LLOC_R(NAN);  /* the fixed P saturated */
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_COV);
    prv_tw(&f);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    /* P near its format's limits: an entry of 2^62 (sigma 523 m) or a negative extreme is too
     * large, never wrapped into a small one */
    lloc_integ_fx_cfg_t c;
    lloc_integ_fx_cfg_default(&c);
    static const int64_t big[] = {LLOC_INTEG_FX_P_LIMIT, INT64_MAX, -LLOC_INTEG_FX_P_LIMIT, INT64_MIN};
    for (size_t i = 0; i < sizeof big / sizeof big[0]; ++i) {
        for (int e = 0; e < 9; e += 1) {
            if (e == 2 || e == 5 || e == 6 || e == 7) {
                continue;  /* entries the check does not read */
            }
            lloc_integ_fx_t x;
            lloc_integ_fx_init(&x);
            lloc_q40_24_t P[9] = {0};
            P[0] = P[4] = P[8] = 16777216;  /* 1 mm^2, 1 mrad^2 */
            P[e] = big[i];
            lloc_integ_fx_cycle(&x, &c, P, 0u);
            assert_int_equal(x.reasons, LLOC_INTEG_R_COV);
        }
    }
    /* the largest P below the limit with a threshold of 1000 m: exact, no overflow (D beyond 2^64) */
    c.max_var_xy_mm2_q24 = UINT64_MAX;
    lloc_integ_fx_t x;
    lloc_integ_fx_init(&x);
    lloc_q40_24_t P[9] = {0};
    P[0] = P[4] = LLOC_INTEG_FX_P_LIMIT - 1;
    P[1] = P[3] = LLOC_INTEG_FX_P_LIMIT - 1;
    P[8] = 16777216;
    lloc_integ_fx_cycle(&x, &c, P, 0u);
    assert_int_equal(x.reasons, 0u);  /* lmax = 2^63 - 2 < 2^64 - 1 (D, the squares near 2^126: no wrap) */
    P[1] = -(LLOC_INTEG_FX_P_LIMIT - 1);
    lloc_integ_fx_init(&x);
    lloc_integ_fx_cycle(&x, &c, P, 0u);
    assert_int_equal(x.reasons, 0u);  /* lmax = 1.5 (2^62 - 1) */
    lloc_integ_fx_cfg_default(&c);
    lloc_integ_fx_init(&x);
    lloc_integ_fx_cycle(&x, &c, P, 0u);
    assert_int_equal(x.reasons, LLOC_INTEG_R_COV);
}

static void test_forced_lost_and_bad_evidence(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    tw_force_lost(&f, LLOC_INTEG_R_COMMAND);
    assert_int_equal(f.x.state, LLOC_INTEG_LOST);
    tw_force_lost(&f, LLOC_INTEG_R_START);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_COMMAND | LLOC_INTEG_R_START);
    assert_int_equal(f.x.lost_count, 1u);
    prv_tw(&f);
    const lloc_integ_scan_t nan_ev = SCAN_EV(LLOC_R(NAN), LLOC_R(1.0), 3u);
    tw_scan(&f, f.t_us, &nan_ev);
    assert_int_equal(f.x.explained_share_q30, LLOC_INTEG_FX_SHARE_NONE);
    const lloc_integ_scan_t over = SCAN_EV(LLOC_R(1.0), LLOC_R(5.0), 3u);
    tw_scan(&f, f.t_us, &over);
    assert_int_equal(f.x.explained_share_q30, LLOC_Q30_ONE);
    const lloc_integ_scan_t nan_fused = SCAN_EV(LLOC_R(1.0), LLOC_R(NAN), 3u);
    tw_scan(&f, f.t_us, &nan_fused);
    assert_int_equal(f.x.explained_share_q30, 0);
    tw_scan(&f, f.t_us - 5000000u, &nan_fused);
    assert_int_equal(f.x.bad_ms, 0u);
}

static void prv_add_wall(lloc_integ_scan_t *ev, double normal_rad, double len_m, bool agrees)
{
    const double nx = cos(normal_rad), ny = sin(normal_rad);
    const lloc_real_t nn[3] = {(lloc_real_t)(len_m * nx * nx), (lloc_real_t)(len_m * nx * ny),
                               (lloc_real_t)(len_m * ny * ny)};
    ev->wall_length_m += (lloc_real_t)len_m;
    ev->n_wall_segments++;
    for (int q = 0; q < 3; ++q) {
        ev->wall_nn[q] += nn[q];
        if (agrees) {
            ev->fused_nn[q] += nn[q];
        }
    }
    if (agrees) {
        ev->fused_length_m += (lloc_real_t)len_m;
    }
}

static void test_offset_along_the_walls_is_seen_across_them(void **state)
{
    (void)state;
    for (int turn = 0; turn < 12; ++turn) {
        const double rot = turn * 0.29;
        lloc_integ_scan_t ev;
        memset(&ev, 0, sizeof ev);
        prv_add_wall(&ev, rot + HALF_PI, 4.9, true);
        prv_add_wall(&ev, rot - HALF_PI, 1.8, true);
        prv_add_wall(&ev, rot, 3.93, false);
        lloc_integ_fx_scan_t xe;
        prv_ev_fx(&ev, &xe);
        const lloc_q2_30_t across = lloc_integ_fx_dir_share(&xe, 500 * 16384);
        assert_true(across >= 0 && across < LLOC_Q30_ONE / 10);
        assert_near((double)across / 1073741824.0, (double)lloc_integ_dir_share(&ev, LLOC_R(0.5)), SHARE_TOL);
        tw_t f;
        prv_tw(&f);
        int degraded_ms = -1;
        for (int ms = 100; ms <= 30000; ms += 100) {
            f.t_us += 100u * MS;
            tw_scan(&f, f.t_us, &ev);
            tw_cyc(&f);
            if (degraded_ms < 0 && f.x.state == LLOC_INTEG_DEGRADED) {
                degraded_ms = ms;
            }
            if (degraded_ms >= 0) {
                assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
                assert_true((f.x.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
            }
        }
        assert_in_range(degraded_ms, 1000, 1200);
    }
}

static void test_too_little_wall_across_is_no_evidence(void **state)
{
    (void)state;
    lloc_integ_scan_t ev;
    memset(&ev, 0, sizeof ev);
    prv_add_wall(&ev, HALF_PI, 10.0, true);
    prv_add_wall(&ev, -HALF_PI, 10.0, true);
    prv_add_wall(&ev, 0.0, 1.0, false);
    lloc_integ_fx_scan_t xe;
    prv_ev_fx(&ev, &xe);
    assert_true(lloc_integ_fx_dir_share(&xe, 500 * 16384) > LLOC_Q30_ONE / 10 * 9);
    tw_t f;
    prv_tw(&f);
    for (int i = 0; i < 100; ++i) {
        f.t_us += 100u * MS;
        tw_scan(&f, f.t_us, &ev);
        tw_cyc(&f);
        assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    }
    memset(&ev, 0, sizeof ev);
    prv_add_wall(&ev, HALF_PI, 4.0, true);
    prv_add_wall(&ev, 0.0, 2.0, true);
    prv_add_wall(&ev, 0.0, 1.0, false);
    prv_ev_fx(&ev, &xe);
    const lloc_q2_30_t across = lloc_integ_fx_dir_share(&xe, 500 * 16384);
    assert_true(across > LLOC_Q30_ONE / 10 * 6 && across < LLOC_Q30_ONE / 10 * 7);
    memset(&xe, 0, sizeof xe);
    assert_int_equal(lloc_integ_fx_dir_share(&xe, 500 * 16384), LLOC_INTEG_FX_SHARE_NONE);
}

static void test_degraded_with_an_open_bad_run_waits_for_good_scans(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (int i = 0; i < 3; ++i) {
        prv_cycle(&f, 0.0, 100u);
    }
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    for (uint16_t i = 0; i < f.cfg.heading_reject_count; ++i) {
        tw_heading(&f, 0u);
    }
    f.t_us += 100u * MS;
    tw_cyc(&f);
    assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.x.reasons, LLOC_INTEG_R_HEADING);
    tw_heading(&f, 1u);
    for (int i = 0; i < 50; ++i) {
        tw_heading(&f, 1u);
        f.t_us += 100u * MS;
        tw_cyc(&f);
        assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
        assert_true((f.x.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
    }
    for (uint16_t i = 0; i < f.cfg.good_after_scans; ++i) {
        assert_int_equal(f.x.state, LLOC_INTEG_DEGRADED);
        prv_cycle(&f, 1.0, 100u);
    }
    assert_int_equal(f.x.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.x.reasons, 0u);
}

/* ---- evidence helpers, the direction share and the ray test against the float functions ------- */

static void test_scan_add_and_dir_share_match_the_float(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 99u);
    double worst = 0.0;
    uint32_t n_none_diff = 0u;
    for (int k = 0; k < 20000; ++k) {
        lloc_integ_scan_t ev;
        lloc_integ_fx_scan_t xe;
        memset(&ev, 0, sizeof ev);
        memset(&xe, 0, sizeof xe);
        const int nseg = 1 + (int)(lloc_rng_uniform(&rng) * 8.0);
        for (int s = 0; s < nseg; ++s) {
            const double x1 = lloc_rng_range(&rng, -20.0, 20.0);
            const double y1 = lloc_rng_range(&rng, -20.0, 20.0);
            const double a = lloc_rng_range(&rng, -PI_D, PI_D);
            const double len = lloc_rng_range(&rng, 0.1, 12.0);
            const lloc_fx_point_t p1 = {(int32_t)floor(x1 * Q14_PER_M + 0.5), (int32_t)floor(y1 * Q14_PER_M + 0.5)};
            const lloc_fx_point_t p2 = {(int32_t)floor((x1 + len * cos(a)) * Q14_PER_M + 0.5),
                                        (int32_t)floor((y1 + len * sin(a)) * Q14_PER_M + 0.5)};
            const bool agrees = lloc_rng_uniform(&rng) < 0.6;
            lloc_integ_fx_scan_add(&xe, &p1, &p2, agrees);
            /* the float build's, as the localizer computes it (from the same end points) */
            const double dx = ((double)p2.x_mm_q14 - p1.x_mm_q14) / Q14_PER_M;
            const double dy = ((double)p2.y_mm_q14 - p1.y_mm_q14) / Q14_PER_M;
            const double l = sqrt(dx * dx + dy * dy);
            assert_near((double)lloc_integ_fx_seg_length(&p1, &p2) / Q14_PER_M, l, 1e-7);
            const double nn[3] = {dy * dy / l, -dx * dy / l, dx * dx / l};
            ev.wall_length_m += (lloc_real_t)l;
            ev.n_wall_segments++;
            for (int q = 0; q < 3; ++q) {
                ev.wall_nn[q] += (lloc_real_t)nn[q];
                if (agrees) {
                    ev.fused_nn[q] += (lloc_real_t)nn[q];
                }
            }
            if (agrees) {
                ev.fused_length_m += (lloc_real_t)l;
            }
        }
        for (int q = 0; q < 3; ++q) {
            assert_near((double)xe.wall_nn_mm_q14[q] / Q14_PER_M, (double)ev.wall_nn[q], 1e-5);
        }
        const double minlen = lloc_rng_range(&rng, 0.1, 3.0);
        const lloc_real_t fs = lloc_integ_dir_share(&ev, (lloc_real_t)minlen);
        const lloc_q2_30_t xs = lloc_integ_fx_dir_share(&xe, (int32_t)floor(minlen * Q14_PER_M + 0.5));
        if ((fs < LLOC_R(0.0)) != (xs < 0)) {
            n_none_diff++;  /* a direction at the 20 % floor: the float's rounding */
            continue;
        }
        if (xs >= 0) {
            const double d = fabs((double)xs / 1073741824.0 - (double)fs);
            worst = d > worst ? d : worst;
        }
    }
    printf("  dir_share: 20000 random scans, worst |fixed - float| %.2e, 'no direction' differs in %u\n", worst,
           (unsigned)n_none_diff);
    assert_true(n_none_diff <= 20u);  /* 0.1 % */
    assert_true(worst <= 1e-3);       /* a direction at the floor can change the minimum */
}

static void test_ray_hit_matches_the_float(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 7u);
    enum { NL = 40 };
    lloc_segment_t fl[NL];
    lloc_fx_mapline_t xl[NL];
    uint32_t n_same = 0u;
    uint32_t n_diff = 0u;
    uint32_t n_hits = 0u;
    double worst = 0.0;
    for (int k = 0; k < 5000; ++k) {
        for (int i = 0; i < NL; ++i) {
            memset(&fl[i], 0, sizeof fl[i]);
            memset(&xl[i], 0, sizeof xl[i]);
            const double x1 = lloc_rng_range(&rng, -30.0, 30.0);
            const double y1 = lloc_rng_range(&rng, -30.0, 30.0);
            const double a = lloc_rng_range(&rng, -PI_D, PI_D);
            const double len = lloc_rng_range(&rng, 0.05, 15.0);
            xl[i].p1.x_mm_q14 = (int32_t)floor(x1 * Q14_PER_M + 0.5);
            xl[i].p1.y_mm_q14 = (int32_t)floor(y1 * Q14_PER_M + 0.5);
            xl[i].p2.x_mm_q14 = (int32_t)floor((x1 + len * cos(a)) * Q14_PER_M + 0.5);
            xl[i].p2.y_mm_q14 = (int32_t)floor((y1 + len * sin(a)) * Q14_PER_M + 0.5);
            fl[i].p1.x_m = (lloc_real_t)(xl[i].p1.x_mm_q14 / Q14_PER_M);
            fl[i].p1.y_m = (lloc_real_t)(xl[i].p1.y_mm_q14 / Q14_PER_M);
            fl[i].p2.x_m = (lloc_real_t)(xl[i].p2.x_mm_q14 / Q14_PER_M);
            fl[i].p2.y_m = (lloc_real_t)(xl[i].p2.y_mm_q14 / Q14_PER_M);
        }
        const lloc_fx_point_t xo = {(int32_t)floor(lloc_rng_range(&rng, -10.0, 10.0) * Q14_PER_M),
                                    (int32_t)floor(lloc_rng_range(&rng, -10.0, 10.0) * Q14_PER_M)};
        const lloc_fx_point_t xm = {(int32_t)(xo.x_mm_q14 + floor(lloc_rng_range(&rng, -8.0, 8.0) * Q14_PER_M)),
                                    (int32_t)(xo.y_mm_q14 + floor(lloc_rng_range(&rng, -8.0, 8.0) * Q14_PER_M))};
        const lloc_point_t fo = {(lloc_real_t)(xo.x_mm_q14 / Q14_PER_M), (lloc_real_t)(xo.y_mm_q14 / Q14_PER_M)};
        const lloc_point_t fm = {(lloc_real_t)(xm.x_mm_q14 / Q14_PER_M), (lloc_real_t)(xm.y_mm_q14 / Q14_PER_M)};
        size_t fi = 999u;
        size_t xi = 999u;
        const lloc_real_t ft = lloc_integ_ray_hit(&fo, &fm, fl, NULL, NL, LLOC_R(1e6), &fi);
        const int64_t xt = lloc_integ_fx_ray_hit(&xo, &xm, xl, NULL, NL, (int64_t)1000000 << 32, &xi);
        if ((ft < LLOC_R(0.0)) == (xt < 0) && (ft < LLOC_R(0.0) || fi == xi)) {
            n_same++;
            if (xt >= 0) {
                n_hits++;
                const double d = fabs((double)xt / 4294967296.0 - (double)ft) / fmax(1.0, (double)ft);
                worst = d > worst ? d : worst;
            }
        } else {
            n_diff++;
        }
    }
    /* with ids: only those lines */
    const uint16_t ids[] = {3u, 7u};
    size_t xi = 999u;
    const lloc_fx_point_t o = {0, 0};
    const lloc_fx_point_t m = {1000 * 16384, 0};
    xl[3].p1 = (lloc_fx_point_t){2000 * 16384, -1000 * 16384};
    xl[3].p2 = (lloc_fx_point_t){2000 * 16384, 1000 * 16384};
    xl[7].p1 = (lloc_fx_point_t){3000 * 16384, -1000 * 16384};
    xl[7].p2 = (lloc_fx_point_t){3000 * 16384, 1000 * 16384};
    assert_true(lloc_integ_fx_ray_hit(&o, &m, xl, ids, 2u, (int64_t)1000000 << 32, &xi) == (int64_t)2 << 32);
    assert_int_equal(xi, 3u);
    assert_true(lloc_integ_fx_ray_hit(&o, &m, xl, ids + 1, 1u, (int64_t)1000000 << 32, &xi) == (int64_t)3 << 32);
    assert_true(lloc_integ_fx_ray_hit(&o, &m, xl, ids + 1, 1u, (int64_t)2 << 32, &xi) == LLOC_INTEG_FX_NO_HIT);
    /* parallel: no hit */
    xl[3].p1 = (lloc_fx_point_t){0, 16384};
    xl[3].p2 = (lloc_fx_point_t){5000 * 16384, 16384};
    assert_true(lloc_integ_fx_ray_hit(&o, &m, xl, ids, 1u, (int64_t)1000000 << 32, &xi) == LLOC_INTEG_FX_NO_HIT);
    printf("  ray_hit: 5000 random rays x 40 lines: the same line met in %u (%u hits, worst relative t %.1e), "
           "differs in %u\n",
           (unsigned)n_same, (unsigned)n_hits, worst, (unsigned)n_diff);
    assert_true((double)n_same >= MIN_AGREEMENT * 5000.0);
    assert_true(worst <= RAY_T_TOL);
}

/* exact ties decide as the float build's comparisons: share == good_share is good (>=), share ==
 * min_explained_share is not bad (<); built on the fixed evidence directly (wall 2^24 units) */
static void test_ties_at_the_shares(void **state)
{
    (void)state;
    lloc_integ_fx_cfg_t c;
    lloc_integ_fx_cfg_default(&c);
    const int64_t w = (int64_t)1 << 24;
    lloc_integ_fx_scan_t ev;
    memset(&ev, 0, sizeof ev);
    ev.wall_length_mm_q14 = w;
    ev.n_wall_segments = 3u;
    lloc_integ_fx_t x;
    lloc_integ_fx_init(&x);
    ev.fused_length_mm_q14 = (int64_t)c.good_share_q30 >> 6;  /* exactly good_share: 0.6f = 10066330 / 2^24 */
    assert_true(((int64_t)c.good_share_q30 & 63) == 0);
    lloc_integ_fx_scan(&x, &c, 1000000u, &ev);
    assert_int_equal(x.good_scans, 1u);
    ev.fused_length_mm_q14 -= 1;
    lloc_integ_fx_scan(&x, &c, 1100000u, &ev);
    assert_int_equal(x.bad_run, LLOC_INTEG_RUN_PARTIAL);
    lloc_integ_fx_init(&x);
    ev.fused_length_mm_q14 = (int64_t)c.min_explained_share_q30 >> 6;  /* exactly min_explained_share */
    assert_true(((int64_t)c.min_explained_share_q30 & 63) == 0);
    lloc_integ_fx_scan(&x, &c, 1000000u, &ev);
    assert_int_equal(x.bad_run, LLOC_INTEG_RUN_PARTIAL);
    ev.fused_length_mm_q14 -= 1;
    lloc_integ_fx_scan(&x, &c, 1100000u, &ev);
    assert_int_equal(x.bad_run, LLOC_INTEG_RUN_BAD);
    /* the bounds' modes: through_margin_m = 0.01f (< 0.01) passes the float build, not the double */
    lloc_integ_cfg_t rc;
    lloc_integ_cfg_default(&rc);
    rc.through_margin_m = 0.01f;
    const lloc_integ_cfg_f32_t b = prv_cfg_bits(&rc);
    lloc_integ_fx_cfg_t out;
    const char *bad = NULL;
    assert_int_equal(lloc_integ_fx_cfg_from_f32(&b, LLOC_CFG_FX_AS_F32, &out, &bad), LLOC_OK);
    assert_int_equal(lloc_integ_fx_cfg_from_f32(&b, LLOC_CFG_FX_EXACT, &out, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "integ.through_margin_m");
}

/* a new pose forgets the NIS window and its running sum (integrity.c's prv_forget kept nis_sum until
 * main 40916be, found by this comparison): the next mean is the new values' only, in both */
static void test_new_pose_forgets_the_nis_sum(void **state)
{
    (void)state;
    tw_t f;
    prv_tw(&f);
    for (unsigned i = 0; i < 10u; ++i) {
        tw_nis(&f, LLOC_R(40.0));
    }
    tw_new_pose(&f);
    tw_nis(&f, LLOC_R(1.0));
    assert_near((double)f.m.nis_mean, 1.0, 1e-6);
    assert_true(f.x.nis_mean_q24 == 16777216);
    prv_cycle(&f, 1.0, 100u);
    assert_true((f.x.reasons & LLOC_INTEG_R_NIS) == 0u);
}

/* ---- random sequences ------------------------------------------------------------------------- */

static double prv_share_draw(lloc_rng_t *rng)
{
    const double u = lloc_rng_uniform(rng);
    if (u < 0.08) {
        return -1.0;  /* no walls */
    }
    if (u < 0.5) {
        return lloc_rng_uniform(rng);
    }
    if (u < 0.75) {
        return lloc_rng_range(rng, 0.6, 1.0);
    }
    if (u < 0.9) {
        return lloc_rng_range(rng, 0.0, 0.3);
    }
    return lloc_rng_range(rng, 0.3, 0.6);
}

/* the float monitor's windowed mean against the mean of its own window (a float build before main
 * 40916be kept nis_sum over a new pose: its mean carried the old window's sum for a lap of the
 * ring); a difference found with a stale float mean is counted apart */
static bool prv_float_nis_stale(const lloc_integ_t *m)
{
    if (m->nis_n == 0u) {
        return false;
    }
    double sum = 0.0;
    for (uint16_t i = 0; i < m->nis_n; ++i) {
        sum += (double)m->nis_win[i];
    }
    const double mean = sum / (double)m->nis_n;
    return fabs((double)m->nis_mean - mean) > 1e-3 * fmax(1.0, mean);
}

static void prv_random_run(uint64_t seed, uint32_t n_cycles, uint32_t *calls, uint32_t *diffs, uint32_t *cyc_diff,
                           uint32_t *cyc_stale)
{
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    tw_t f;
    prv_tw(&f);
    f.strict = false;
    if (seed % 3u == 1u) {
        f.cfg.lost_after_ms = 500u + (uint32_t)(lloc_rng_uniform(&rng) * 3000.0);
        f.cfg.degraded_after_ms = (uint32_t)(lloc_rng_uniform(&rng) * (double)f.cfg.lost_after_ms);
        f.cfg.good_after_scans = (uint16_t)(1u + (uint32_t)(lloc_rng_uniform(&rng) * 6.0));
        f.cfg.min_wall_segments = (uint16_t)(1u + (uint32_t)(lloc_rng_uniform(&rng) * 3.0));
        f.cfg.min_explained_share = (lloc_real_t)lloc_rng_range(&rng, 0.1, 0.5);
        f.cfg.good_share = (lloc_real_t)lloc_rng_range(&rng, (double)f.cfg.min_explained_share, 0.9);
        f.cfg.nis_mean_max = (lloc_real_t)lloc_rng_range(&rng, 2.0, 20.0);
        f.cfg.heading_reject_count = (uint16_t)(1u + (uint32_t)(lloc_rng_uniform(&rng) * 8.0));
    }
    uint32_t prev_diff = 0u;
    for (uint32_t k = 0; k < n_cycles; ++k) {
        const uint32_t n_nis = (uint32_t)(lloc_rng_uniform(&rng) * 4.0);
        for (uint32_t i = 0; i < n_nis; ++i) {
            const double u = lloc_rng_uniform(&rng);
            const double nis = u < 0.02 ? (double)NAN : (u < 0.05 ? 1e9 : -log(1.0 - lloc_rng_uniform(&rng)) *
                                                                             (k % 500u < 100u ? 12.0 : 2.0));
            tw_nis(&f, (lloc_real_t)nis);
        }
        if (lloc_rng_uniform(&rng) < 0.3) {
            tw_heading(&f, lloc_rng_uniform(&rng) < (k % 700u < 150u ? 0.1 : 0.9) ? 1u : 0u);
        }
        const uint32_t period = 50u + (uint32_t)(lloc_rng_uniform(&rng) * 200.0);
        f.t_us += (uint64_t)period * MS;
        if (lloc_rng_uniform(&rng) < 0.01) {
            f.t_us -= 300u * MS;  /* a stamp going backwards */
        }
        /* a scan of 1..6 walls in random directions, a share of them agreeing */
        const double share = prv_share_draw(&rng);
        lloc_integ_scan_t ev;
        memset(&ev, 0, sizeof ev);
        if (share >= 0.0) {
            const int nw = 1 + (int)(lloc_rng_uniform(&rng) * 6.0);
            for (int w = 0; w < nw; ++w) {
                prv_add_wall(&ev, lloc_rng_range(&rng, -PI_D, PI_D), lloc_rng_range(&rng, 0.5, 8.0),
                             lloc_rng_uniform(&rng) < share);
            }
        }
        tw_scan(&f, f.t_us, &ev);
        /* P: mostly small, sometimes growing through the limits */
        const double s = k % 900u < 60u ? lloc_rng_range(&rng, 0.3, 0.8) : lloc_rng_range(&rng, 0.005, 0.1);
        const double r = lloc_rng_range(&rng, -0.9, 0.9);
        f.P[0] = (lloc_real_t)(s * s);
        f.P[4] = (lloc_real_t)(s * s * lloc_rng_range(&rng, 0.2, 1.5));
        f.P[1] = f.P[3] = (lloc_real_t)(r * sqrt((double)f.P[0] * (double)f.P[4]));
        f.P[8] = (lloc_real_t)(k % 1100u < 30u ? 0.2 : 0.001);
        tw_cyc(&f);
        if (f.n_diff != prev_diff) {
            (*cyc_diff)++;
            if (prv_float_nis_stale(&f.m)) {
                (*cyc_stale)++;
            } else if (getenv("TW_VERBOSE") != NULL) {
                printf("  unexplained difference, seed %u cycle %u\n", (unsigned)seed, (unsigned)k);
            }
            prev_diff = f.n_diff;
            /* resynchronise the two so one difference is counted once, not for the rest of the run */
            lloc_integ_fx_cfg_t c;
            prv_fxcfg(&f, &c);
            lloc_integ_init(&f.m);
            lloc_integ_fx_init(&f.x);
        }
        if (f.x.state == LLOC_INTEG_LOST && lloc_rng_uniform(&rng) < 0.05) {
            tw_new_pose(&f);
        }
        if (lloc_rng_uniform(&rng) < 0.0005) {
            tw_force_lost(&f, LLOC_INTEG_R_COMMAND);
        }
    }
    *calls += f.n_calls;
    *diffs += f.n_diff;
}

static void test_random_sequences_same_decisions(void **state)
{
    (void)state;
    uint32_t calls = 0u;
    uint32_t diffs = 0u;
    uint32_t cyc = 0u;
    uint32_t stale = 0u;
    const uint32_t n_seeds = 6u;
    const uint32_t n_cycles = 50000u;
    for (uint64_t seed = 1u; seed <= n_seeds; ++seed) {
        prv_random_run(seed, n_cycles, &calls, &diffs, &cyc, &stale);
    }
    const double n = (double)(n_seeds * n_cycles);
    const double agree = 1.0 - (double)cyc / n;
    const double agree_expl = 1.0 - (double)(cyc - stale) / n;
    printf("  random sequences: %u cycles (%u calls): the decisions differ in %u cycles (%.4f %% equal); %u of them "
           "with a stale float NIS sum: %u otherwise (%.4f %% equal)\n",
           (unsigned)n, (unsigned)calls, (unsigned)cyc, 100.0 * agree, (unsigned)stale, (unsigned)(cyc - stale),
           100.0 * agree_expl);
    assert_true(agree >= MIN_AGREEMENT);
    assert_int_equal(stale, 0u);
}

/* Blind (integrity.c's test_blind_degrades_until_good_scans) in both monitors, strictly equal at
 * every call: silent LRF, scans without walls, walls back (in between, then good), blind off, a
 * new pose, time going back; each with blind_after_ms 1000 and 250. */
static void test_twin_blind(void **state)
{
    (void)state;
    static const uint32_t k_blind[] = {1000u, 250u, 0u};
    for (size_t b = 0; b < sizeof k_blind / sizeof k_blind[0]; ++b) {
        tw_t f;
        prv_tw(&f);
        f.cfg.blind_after_ms = k_blind[b];
        const lloc_integ_scan_t good = SCAN_EV(LLOC_R(6.0), LLOC_R(6.0), 3u);
        const lloc_integ_scan_t between = SCAN_EV(LLOC_R(6.0), LLOC_R(2.7), 3u);
        const lloc_integ_scan_t none = SCAN_EV(LLOC_R(0.0), LLOC_R(0.0), 0u);
        bool seen_blind = false;
        for (int k = 0; k < 200; ++k) {
            f.t_us += 100u * MS;
            const int phase = (k / 25) % 4;  /* 2.5 s each: silent, no walls, in between, good */
            if (phase == 1) {
                tw_scan(&f, f.t_us - 30u * MS, &none);
            } else if (phase == 2) {
                tw_scan(&f, f.t_us - 30u * MS, &between);
            } else if (phase == 3) {
                tw_scan(&f, f.t_us - 30u * MS, &good);
            }
            if (k == 130) {
                tw_new_pose(&f);
            }
            tw_cyc(&f);
            seen_blind = seen_blind || (f.x.reasons & LLOC_INTEG_R_BLIND) != 0u;
        }
        assert_true(seen_blind == (k_blind[b] != 0u));
        const uint64_t back = f.t_us - 500u * MS;  /* the cycles' clock going back */
        f.t_us = back;
        tw_cyc(&f);
        assert_int_equal(f.n_diff, 0u);
    }
}

/* every check of lloc_integ_fx_cfg_validate on the fixed fields themselves, in its order: each
 * field at its bound is accepted and one unit beyond it refused with the field's name (the
 * conversion's tests above reach only what the configuration table lets through); two bad fields
 * name the first */
static void test_fx_validate_names_each_field(void **state)
{
    (void)state;
    lloc_integ_fx_cfg_t good;
    lloc_integ_fx_cfg_default(&good);
    good.degraded_after_ms = 100u;  /* <= every lost_after_ms below */
    const char *bf = "unset";
    assert_int_equal(lloc_integ_fx_cfg_validate(&good, &bf), LLOC_OK);
    assert_null(bf);
    const int32_t mm = LLOC_Q14_ONE;
    const int64_t q24 = LLOC_Q24_ONE;
    int n = 0;
#define PRV_CASE(f, ok, bad, name) \
    do { \
        LLOC_TEST_FIELD_BOUND(lloc_integ_fx_cfg_t, lloc_integ_fx_cfg_validate, good, f, ok, bad, name); \
        ++n; \
    } while (0)
    PRV_CASE(lost_after_ms, 100u, 99u, "integ.lost_after_ms");
    PRV_CASE(lost_after_ms, 60000u, 60001u, "integ.lost_after_ms");
    PRV_CASE(degraded_after_ms, good.lost_after_ms, good.lost_after_ms + 1u, "integ.degraded_after_ms");
    PRV_CASE(good_after_scans, 1u, 0u, "integ.good_after_scans");
    PRV_CASE(good_after_scans, 100u, 101u, "integ.good_after_scans");
    PRV_CASE(min_wall_segments, 1u, 0u, "integ.min_wall_segments");
    PRV_CASE(min_wall_segments, 16u, 17u, "integ.min_wall_segments");
    PRV_CASE(min_wall_length_mm_q14, 100 * mm, 100 * mm - 1, "integ.min_wall_length_m");
    PRV_CASE(min_wall_length_mm_q14, 10000 * mm, 10000 * mm + 1, "integ.min_wall_length_m");
    PRV_CASE(min_explained_share_q30, 0, -1, "integ.min_explained_share");
    PRV_CASE(min_explained_share_q30, good.good_share_q30, LLOC_Q30_ONE + 1, "integ.min_explained_share");
    PRV_CASE(good_share_q30, good.min_explained_share_q30, good.min_explained_share_q30 - 1, "integ.good_share");
    PRV_CASE(good_share_q30, LLOC_Q30_ONE, LLOC_Q30_ONE + 1, "integ.good_share");
    PRV_CASE(free_space, 1u, 2u, "integ.free_space");
    PRV_CASE(through_margin_mm_q14, 10 * mm, 10 * mm - 1, "integ.through_margin_m");
    PRV_CASE(through_margin_mm_q14, 5000 * mm, 5000 * mm + 1, "integ.through_margin_m");
    PRV_CASE(agree_angle_bam32, 1, 0, "integ.agree_angle_rad");
    PRV_CASE(agree_angle_bam32, 683565276, 683565277, "integ.agree_angle_rad");
    PRV_CASE(nis_mean_max_q24, q24, q24 - 1, "integ.nis_mean_max");
    PRV_CASE(nis_mean_max_q24, 1000 * q24, 1000 * q24 + 1, "integ.nis_mean_max");
    PRV_CASE(nis_cap_q24, q24, q24 - 1, "integ.nis_cap");
    PRV_CASE(nis_cap_q24, 1000000 * q24, 1000000 * q24 + 1, "integ.nis_cap");
    PRV_CASE(heading_reject_count, 1u, 0u, "integ.heading_reject_count");
    PRV_CASE(heading_reject_count, 1000u, 1001u, "integ.heading_reject_count");
    PRV_CASE(max_var_xy_mm2_q24, 1u, 0u, "integ.max_sigma_xy_m");
    PRV_CASE(max_var_theta_mrad2_q24, 1, 0, "integ.max_sigma_theta_rad");
    PRV_CASE(max_var_theta_mrad2_q24, 10240001 * q24, 10240001 * q24 + 1, "integ.max_sigma_theta_rad");
    PRV_CASE(lost_sigma_xy_mm_q14, 1, 0, "integ.lost_sigma_xy_m");
    PRV_CASE(lost_sigma_xy_mm_q14, (int64_t)1000000 * mm, (int64_t)1000000 * mm + 1, "integ.lost_sigma_xy_m");
    PRV_CASE(blind_after_ms, 600000u, 600001u, "integ.blind_after_ms");
#undef PRV_CASE
    assert_int_equal(n, 30);
    lloc_integ_fx_cfg_t c = good;
    c.free_space = 2u;
    c.blind_after_ms = 600001u;
    assert_int_equal(lloc_integ_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "integ.free_space");
    assert_int_equal(lloc_integ_fx_cfg_validate(NULL, &bf), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cfg_defaults_and_every_range),
        cmocka_unit_test(test_fx_validate_names_each_field),
        cmocka_unit_test(test_good_scans_keep_tracking),
        cmocka_unit_test(test_bad_scans_degrade_then_lose_on_the_configured_times),
        cmocka_unit_test(test_a_good_scan_ends_the_run_and_recovery_needs_a_few),
        cmocka_unit_test(test_no_walls_in_view_is_no_evidence),
        cmocka_unit_test(test_between_the_shares_neither_starts_nor_ends_a_run),
        cmocka_unit_test(test_windowed_nis_degrades_but_does_not_lose),
        cmocka_unit_test(test_camera_disagreement_halves_the_time_to_lost),
        cmocka_unit_test(test_covariance_growth_degrades),
        cmocka_unit_test(test_forced_lost_and_bad_evidence),
        cmocka_unit_test(test_twin_blind),
        cmocka_unit_test(test_offset_along_the_walls_is_seen_across_them),
        cmocka_unit_test(test_too_little_wall_across_is_no_evidence),
        cmocka_unit_test(test_degraded_with_an_open_bad_run_waits_for_good_scans),
        cmocka_unit_test(test_scan_add_and_dir_share_match_the_float),
        cmocka_unit_test(test_ray_hit_matches_the_float),
        cmocka_unit_test(test_ties_at_the_shares),
        cmocka_unit_test(test_new_pose_forgets_the_nis_sum),
        cmocka_unit_test(test_random_sequences_same_decisions),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
