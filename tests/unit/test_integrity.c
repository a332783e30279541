/* The integrity monitor on its own (integrity.h): the state machine driven by synthetic evidence
 * on a synthetic clock, every threshold from the configuration, bad input. The monitor inside the
 * localizer (kidnap, people, no walls in view) is in test_localizer.c. */
#include "test_util.h"

#include <string.h>

#include "lineloc/integrity.h"

#define HALF_PI 1.5707963267948966

/* a scan's evidence by length only (no directional sums) */
#define SCAN_EV(wall, fused, n) {.wall_length_m = (wall), .fused_length_m = (fused), .n_wall_segments = (n)}

#define MS 1000u /* us */

typedef struct {
    lloc_integ_cfg_t cfg;
    lloc_integ_t m;
    uint64_t t_us;
    lloc_real_t P[9];
} fx_t;

static void prv_fx(fx_t *f)
{
    lloc_integ_cfg_default(&f->cfg);
    lloc_integ_init(&f->m);
    f->t_us = 5000000u;
    memset(f->P, 0, sizeof f->P);
    f->P[0] = f->P[4] = LLOC_R(1e-4);  /* 1 cm */
    f->P[8] = LLOC_R(1e-4);            /* 0.6 deg */
}

/* One cycle of period_ms with a scan of three 2 m walls, share of their length fused (< 0: no
 * walls in view). */
static void prv_cycle(fx_t *f, double share, uint32_t period_ms)
{
    f->t_us += (uint64_t)period_ms * MS;
    lloc_integ_scan_t ev = SCAN_EV(LLOC_R(6.0), (lloc_real_t)(6.0 * share), 3u);
    if (share < 0.0) {
        ev.n_wall_segments = 0u;
        ev.wall_length_m = LLOC_R(0.0);
        ev.fused_length_m = LLOC_R(0.0);
    }
    lloc_integ_scan(&f->m, &f->cfg, f->t_us, &ev);
    lloc_integ_cycle(&f->m, &f->cfg, f->P, f->t_us);
}

/* Cycles of 100 ms with that share until the state is want; the elapsed ms, or -1 after limit_ms. */
static int prv_until(fx_t *f, double share, uint8_t want, int limit_ms)
{
    for (int t = 100; t <= limit_ms; t += 100) {
        prv_cycle(f, share, 100u);
        if (f->m.state == want) {
            return t;
        }
    }
    return -1;
}

static void test_cfg_defaults_and_every_range(void **state)
{
    (void)state;
    lloc_integ_cfg_t good;
    lloc_integ_cfg_default(&good);
    const char *bad = "x";
    assert_int_equal(lloc_integ_cfg_validate(&good, &bad), LLOC_OK);
    assert_null(bad);
    assert_int_equal(lloc_integ_cfg_validate(NULL, &bad), LLOC_ERR_ARG);
    enum { N = 17 };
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
    cases[15].field = "integ.blind_after_ms";      cases[15].c.blind_after_ms = UINT32_MAX;
    cases[16].field = "integ.blind_after_ms";      cases[16].c.blind_after_ms = 600001u;
    for (int i = 0; i < N; ++i) {
        bad = NULL;
        assert_int_equal(lloc_integ_cfg_validate(&cases[i].c, &bad), LLOC_ERR_RANGE);
        assert_non_null(bad);
        assert_string_equal(bad, cases[i].field);
    }
    lloc_integ_cfg_t edge = good;  /* 0 (never) and both ends of the range are taken */
    for (uint32_t v = 0u; v <= 2u; ++v) {
        edge.blind_after_ms = v == 0u ? 0u : (v == 1u ? 1u : 600000u);
        assert_int_equal(lloc_integ_cfg_validate(&edge, &bad), LLOC_OK);
    }
}

static void test_good_scans_keep_tracking(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 600; ++i) {  /* one minute, every share at or above the threshold */
        prv_cycle(&f, i % 3 == 0 ? 0.3 : 0.9, 100u);
        assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    }
    assert_int_equal(f.m.lost_count, 0u);
    assert_int_equal(f.m.degraded_count, 0u);
    assert_near(f.m.explained_share, 0.9, 1e-6);
}

static void test_bad_scans_degrade_then_lose_on_the_configured_times(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    prv_cycle(&f, 1.0, 100u);
    /* the run starts with the first bad scan: DEGRADED 300 ms later, LOST 1000 ms later */
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(prv_until(&f, 0.1, LLOC_INTEG_DEGRADED, 5000), 300);
    assert_true((f.m.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
    assert_int_equal(prv_until(&f, 0.1, LLOC_INTEG_LOST, 5000), 700);
    assert_int_equal(f.m.bad_ms, 1000u);
    assert_int_equal(f.m.lost_count, 1u);
    assert_int_equal(f.m.degraded_count, 1u);
    /* LOST is sticky: good scans do not bring it back, only a new pose does */
    for (int i = 0; i < 50; ++i) {
        prv_cycle(&f, 1.0, 100u);
        assert_int_equal(f.m.state, LLOC_INTEG_LOST);
    }
    lloc_integ_new_pose(&f.m);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_RECOVERED);
    /* confirmed by good_after_scans good scans */
    prv_cycle(&f, 1.0, 100u);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.m.reasons, 0u);

    /* other times from the configuration, on a slower scan rate */
    prv_fx(&f);
    f.cfg.lost_after_ms = 2500u;
    f.cfg.degraded_after_ms = 0u;
    prv_cycle(&f, 0.0, 250u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);  /* at once */
    int t = 0;
    while (f.m.state != LLOC_INTEG_LOST && t < 10000) {
        prv_cycle(&f, 0.0, 250u);
        t += 250;
    }
    assert_int_equal(t, 2500);
}

static void test_a_good_scan_ends_the_run_and_recovery_needs_a_few(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int k = 0; k < 20; ++k) {  /* 0.8 s bad, one good: never LOST */
        for (int i = 0; i < 8; ++i) {
            prv_cycle(&f, 0.0, 100u);
        }
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.m.state, LLOC_INTEG_LOST);
        assert_int_equal(f.m.bad_ms, 0u);
    }
    assert_int_equal(f.m.lost_count, 0u);
    /* DEGRADED until good_after_scans good scans in a row */
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
}

static void test_no_walls_in_view_is_no_evidence(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    f.cfg.min_wall_segments = 2u;  /* the default is 1: ask for two to see the threshold work */
    /* 0.5 s bad, then 10 s of open space (one long segment only: below min_wall_segments), then bad
     * again: the run paused, it did not end and did not grow */
    for (int i = 0; i < 5; ++i) {
        prv_cycle(&f, 0.0, 100u);
    }
    const uint32_t before = f.m.bad_ms;
    for (int i = 0; i < 100; ++i) {
        f.t_us += 100u * MS;
        const lloc_integ_scan_t one = SCAN_EV(LLOC_R(5.0), LLOC_R(0.0), 1u);
        lloc_integ_scan(&f.m, &f.cfg, f.t_us, &one);
        lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
        prv_cycle(&f, -1.0, 100u);
        assert_int_not_equal(f.m.state, LLOC_INTEG_LOST);
    }
    assert_int_equal(f.m.bad_ms, before);
    /* the run goes on from where it paused: one scan period more, then the rest of lost_after_ms */
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.m.bad_ms, before + 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(prv_until(&f, 0.0, LLOC_INTEG_LOST, 5000), (int)(f.cfg.lost_after_ms - before - 100u));
}

static void test_between_the_shares_neither_starts_nor_ends_a_run(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    /* shares between min_explained_share (0.3) and good_share (0.6) from TRACKING: a partial
     * run, DEGRADED after lost_after_ms of it (a wrong pose that fuses one wall of a few: found
     * by make soak), never LOST by itself, and back to TRACKING only after good scans */
    int k = 0;
    for (; k < 50 && f.m.state == LLOC_INTEG_TRACKING; ++k) {
        prv_cycle(&f, 0.45, 100u);
    }
    assert_int_equal(f.m.bad_run, LLOC_INTEG_RUN_PARTIAL);
    assert_int_equal(k, (int)(f.cfg.lost_after_ms / 100u) + 1);  /* the first scan starts it at 0 ms */
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_true((f.m.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
    for (int i = 0; i < 50; ++i) {
        prv_cycle(&f, 0.45, 100u);
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    }
    for (uint16_t i = 0; i + 1u < f.cfg.good_after_scans; ++i) {
        prv_cycle(&f, 0.7, 100u);
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    }
    prv_cycle(&f, 0.7, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.m.bad_run, LLOC_INTEG_RUN_NONE);
    /* a person in front of a wall: a few in-between scans, then good ones: nothing happens */
    prv_fx(&f);
    for (int i = 0; i < 5; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    prv_cycle(&f, 0.7, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.m.bad_run, LLOC_INTEG_RUN_NONE);
    /* a partial run does not count towards LOST: a bad scan after it starts its run at 0 */
    prv_fx(&f);
    for (int i = 0; i < 8; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(f.m.bad_run, LLOC_INTEG_RUN_BAD);
    assert_int_equal(f.m.bad_ms, 0u);
    prv_fx(&f);
    /* a bad scan starts a run; the in-between ones carry its time on (a lost estimate that
     * happens to explain half a scan is not found again by it) */
    prv_cycle(&f, 0.0, 100u);
    for (int i = 0; i < 5; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    assert_int_equal(f.m.bad_ms, 500u);
    assert_int_equal(prv_until(&f, 0.45, LLOC_INTEG_LOST, 5000), (int)(f.cfg.lost_after_ms - 500u));
    /* one good scan ends a run that is not yet LOST */
    prv_fx(&f);
    prv_cycle(&f, 0.0, 100u);
    prv_cycle(&f, 0.45, 100u);
    prv_cycle(&f, 0.7, 100u);
    assert_int_equal(f.m.bad_run, 0u);
    assert_int_equal(f.m.bad_ms, 0u);
    /* the band is configuration: good_share at min_explained_share removes it */
    prv_fx(&f);
    f.cfg.good_share = f.cfg.min_explained_share;
    prv_cycle(&f, 0.0, 100u);
    prv_cycle(&f, 0.45, 100u);
    assert_int_equal(f.m.bad_run, 0u);
    for (int i = 0; i < 30; ++i) {
        prv_cycle(&f, 0.45, 100u);
    }
    assert_int_equal(f.m.bad_run, 0u);
}

static void test_windowed_nis_degrades_but_does_not_lose(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 100; ++i) {
        lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(2.0));
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_near(f.m.nis_mean, 2.0, 1e-5);
    /* consistently large innovations the gate lets through: DEGRADED while they last */
    for (unsigned i = 0; i < LLOC_CFG_INTEG_WINDOW / 2u; ++i) {
        lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(20.0));
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_NIS);
    for (int i = 0; i < 100; ++i) {
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.m.state, LLOC_INTEG_LOST);
    }
    /* a NaN or a huge NIS counts as nis_cap, a negative one as 0 */
    lloc_integ_init(&f.m);
    lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(NAN));
    assert_near(f.m.nis_mean, f.cfg.nis_cap, 1e-4);
    lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(1e30));
    lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(-5.0));
    assert_near(f.m.nis_mean, 2.0 * f.cfg.nis_cap / 3.0, 1e-4);
    /* the window forgets: after a window of good values the mean is theirs */
    for (unsigned i = 0; i < LLOC_CFG_INTEG_WINDOW; ++i) {
        lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(1.0));
    }
    assert_near(f.m.nis_mean, 1.0, 1e-5);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
}

static void test_camera_disagreement_halves_the_time_to_lost(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 4; ++i) {
        lloc_integ_heading(&f.m, &f.cfg, 0u);
    }
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);  /* 4 < heading_reject_count */
    lloc_integ_heading(&f.m, &f.cfg, 0u);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_HEADING);
    /* the camera alone never loses the estimate */
    for (int i = 0; i < 100; ++i) {
        lloc_integ_heading(&f.m, &f.cfg, 0u);
        prv_cycle(&f, 1.0, 100u);
        assert_int_not_equal(f.m.state, LLOC_INTEG_LOST);
    }
    /* with the scans against it too: LOST after lost_after_ms / 2 */
    prv_cycle(&f, 0.0, 100u);
    assert_int_equal(prv_until(&f, 0.0, LLOC_INTEG_LOST, 5000), 500);
    /* one accepted heading ends the camera's run */
    prv_fx(&f);
    for (int i = 0; i < 10; ++i) {
        lloc_integ_heading(&f.m, &f.cfg, 0u);
    }
    lloc_integ_heading(&f.m, &f.cfg, 1u);
    assert_int_equal(f.m.heading_rejects, 0u);
}

static void test_covariance_growth_degrades(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    /* position sigma along the diagonal: 0.6 m along (1, 1) from a correlated block */
    f.P[0] = f.P[4] = LLOC_R(0.18);
    f.P[1] = f.P[3] = LLOC_R(0.18);
    prv_cycle(&f, 1.0, 100u);
    assert_near(f.m.sigma_xy_m, 0.6, 1e-4);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_COV);
    prv_fx(&f);
    f.P[8] = LLOC_R(0.4 * 0.4);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_COV);
    prv_fx(&f);
    f.P[4] = LLOC_R(NAN);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_COV);  /* NaN is not small */
    prv_fx(&f);
    prv_cycle(&f, 1.0, 100u);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
}

static void test_forced_lost_and_bad_evidence(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    lloc_integ_force_lost(&f.m, LLOC_INTEG_R_COMMAND);
    assert_int_equal(f.m.state, LLOC_INTEG_LOST);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_COMMAND);
    lloc_integ_force_lost(&f.m, LLOC_INTEG_R_START);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_COMMAND | LLOC_INTEG_R_START);
    assert_int_equal(f.m.lost_count, 1u);
    /* NaN lengths, a fused length above the wall length, time going backwards: no crash, clamped */
    prv_fx(&f);
    const lloc_integ_scan_t nan_ev = SCAN_EV(LLOC_R(NAN), LLOC_R(1.0), 3u);
    lloc_integ_scan(&f.m, &f.cfg, f.t_us, &nan_ev);
    assert_near(f.m.explained_share, -1.0, 0.0);  /* no walls: no evidence */
    const lloc_integ_scan_t over = SCAN_EV(LLOC_R(1.0), LLOC_R(5.0), 3u);
    lloc_integ_scan(&f.m, &f.cfg, f.t_us, &over);
    assert_near(f.m.explained_share, 1.0, 0.0);
    const lloc_integ_scan_t nan_fused = SCAN_EV(LLOC_R(1.0), LLOC_R(NAN), 3u);
    lloc_integ_scan(&f.m, &f.cfg, f.t_us, &nan_fused);
    assert_near(f.m.explained_share, 0.0, 0.0);
    lloc_integ_scan(&f.m, &f.cfg, f.t_us - 5000000u, &nan_fused);
    assert_int_equal(f.m.bad_ms, 0u);
    assert_string_equal(lloc_integ_state_str(LLOC_INTEG_LOST), "LOST");
    assert_string_equal(lloc_integ_state_str(7u), "?");
}

/* Adds a wall of len_m whose normal points at normal_rad, agreeing (fused) or contradicting. */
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

/* make soak, seed 1, cycle 975 868: the estimate 0.97 m off along the x walls of the 5 m x 4 m
 * room. The two walls along x (normal y, 4.9 m and 1.8 m) are fused, the 3.93 m wall across x
 * (normal x) contradicts: 63 % of the length is explained, a good scan by length, and three of them
 * took the monitor back to TRACKING 0.97 m off. Across x nothing is explained: such a scan is not
 * good, only in between, so DEGRADED after lost_after_ms and never TRACKING again; not LOST (an
 * open door the map holds shut leaves one direction unexplained too: reloc-eval, door open). */
static void test_offset_along_the_walls_is_seen_across_them(void **state)
{
    (void)state;
    for (int turn = 0; turn < 12; ++turn) {  /* any heading of the robot: the frame does not matter */
        const double rot = turn * 0.29;
        lloc_integ_scan_t ev;
        memset(&ev, 0, sizeof ev);
        prv_add_wall(&ev, rot + HALF_PI, 4.9, true);
        prv_add_wall(&ev, rot - HALF_PI, 1.8, true);
        prv_add_wall(&ev, rot, 3.93, false);
        assert_true(ev.fused_length_m / ev.wall_length_m > 0.6);  /* good by length alone */
        const lloc_real_t across = lloc_integ_dir_share(&ev, LLOC_R(0.5));
        assert_true(across >= LLOC_R(0.0) && across < LLOC_R(0.1));
        fx_t f;
        prv_fx(&f);
        int ms;
        int degraded_ms = -1;
        for (ms = 100; ms <= 30000; ms += 100) {
            f.t_us += 100u * MS;
            lloc_integ_scan(&f.m, &f.cfg, f.t_us, &ev);
            lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
            if (degraded_ms < 0 && f.m.state == LLOC_INTEG_DEGRADED) {
                degraded_ms = ms;
            }
            if (degraded_ms >= 0) {
                assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);  /* for good, with its reason */
                assert_true((f.m.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
            }
        }
        assert_in_range(degraded_ms, 1000, 1200);  /* lost_after_ms after the first such scan */
        assert_true(f.m.explained_share > LLOC_R(0.6));  /* the share of the lengths, as reported */
    }
}

/* What is not evidence across: a corridor's two 10 m walls fused and a 1 m wall across it that the
 * map does not hold (a cart, an unmapped door): 5 % of the wall faces x, below the 20 % a direction
 * needs. The scan stays good and TRACKING stays. No walls, NaN sums: -1 (no directional evidence). */
static void test_too_little_wall_across_is_no_evidence(void **state)
{
    (void)state;
    lloc_integ_scan_t ev;
    memset(&ev, 0, sizeof ev);
    prv_add_wall(&ev, HALF_PI, 10.0, true);
    prv_add_wall(&ev, -HALF_PI, 10.0, true);
    prv_add_wall(&ev, 0.0, 1.0, false);
    assert_true(lloc_integ_dir_share(&ev, LLOC_R(0.5)) > LLOC_R(0.9));
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 100; ++i) {
        f.t_us += 100u * MS;
        lloc_integ_scan(&f.m, &f.cfg, f.t_us, &ev);
        lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
        assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    }
    /* walls across both ways, a third of the x wall contradicting: a person's shadow is short, a
     * cabinet long; share 0.67 across x, good */
    memset(&ev, 0, sizeof ev);
    prv_add_wall(&ev, HALF_PI, 4.0, true);
    prv_add_wall(&ev, 0.0, 2.0, true);
    prv_add_wall(&ev, 0.0, 1.0, false);
    const lloc_real_t across = lloc_integ_dir_share(&ev, LLOC_R(0.5));
    assert_true(across > LLOC_R(0.6) && across < LLOC_R(0.7));
    memset(&ev, 0, sizeof ev);
    assert_near(lloc_integ_dir_share(&ev, LLOC_R(0.5)), -1.0, 0.0);
    ev.wall_length_m = LLOC_R(4.0);
    ev.wall_nn[0] = LLOC_R(NAN);
    ev.wall_nn[2] = LLOC_R(4.0);
    ev.fused_nn[2] = LLOC_R(NAN);
    const lloc_real_t nan_share = lloc_integ_dir_share(&ev, LLOC_R(0.5));
    assert_true(nan_share == LLOC_R(-1.0) || (nan_share >= LLOC_R(0.0) && nan_share <= LLOC_R(1.0)));
}

/* make soak seed 4, cycle 202 172: a kidnap, four bad scans (the run 300 ms, not yet DEGRADED by
 * itself), then the LRF silent for seconds. The camera's headings were rejected (DEGRADED, heading)
 * and then accepted again: the monitor went TRACKING 0.6 m off with no good scan since. With an
 * open run of bad scans only good scans end DEGRADED. */
/* A new pose forgets the NIS window, sum included: the first NIS after it is the whole mean (the sum
 * was once kept until the window's next lap, so a recovered estimate inherited the lost one's NIS;
 * found by the fixed-point twin's comparison, issue 16). */
static void test_new_pose_forgets_the_nis_sum(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 3; ++i) {
        lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(400.0));  /* lost: huge innovations */
    }
    lloc_integ_new_pose(&f.m);
    lloc_integ_line_nis(&f.m, &f.cfg, LLOC_R(1.5));
    assert_int_equal(f.m.nis_n, 1u);
    assert_true(fabs((double)f.m.nis_mean - 1.5) < 1e-6);
    assert_true(fabs((double)f.m.nis_sum - 1.5) < 1e-6);
}

static void test_degraded_with_an_open_bad_run_waits_for_good_scans(void **state)
{
    (void)state;
    fx_t f;
    prv_fx(&f);
    for (int i = 0; i < 3; ++i) {
        prv_cycle(&f, 0.0, 100u);  /* bad, 200 ms < degraded_after_ms */
    }
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    for (uint16_t i = 0; i < f.cfg.heading_reject_count; ++i) {
        lloc_integ_heading(&f.m, &f.cfg, 0u);
    }
    f.t_us += 100u * MS;
    lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);  /* the LRF silent from here */
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    assert_int_equal(f.m.reasons, LLOC_INTEG_R_HEADING);
    lloc_integ_heading(&f.m, &f.cfg, 1u);
    for (int i = 0; i < 50; ++i) {  /* 5 s of camera agreeing, no scans */
        lloc_integ_heading(&f.m, &f.cfg, 1u);
        f.t_us += 100u * MS;
        lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
        assert_true((f.m.reasons & LLOC_INTEG_R_UNEXPLAINED) != 0u);
        assert_true((f.m.reasons & LLOC_INTEG_R_HEADING) == 0u);  /* that reason is over */
    }
    for (uint16_t i = 0; i < f.cfg.good_after_scans; ++i) {
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
        prv_cycle(&f, 1.0, 100u);
    }
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(f.m.reasons, 0u);
    /* without the open run (a good scan last), the camera's reason ends with the camera's */
    for (uint16_t i = 0; i < f.cfg.heading_reject_count; ++i) {
        lloc_integ_heading(&f.m, &f.cfg, 0u);
    }
    f.t_us += 100u * MS;
    lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
    assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
    lloc_integ_heading(&f.m, &f.cfg, 1u);
    f.t_us += 100u * MS;
    lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
    assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
}

/* Blind (make soak seeds 8 and 9: a kidnap while the LRF was silent, TRACKING 0.7 m off): no scan
 * with walls in view for blind_after_ms of the cycles' clock makes DEGRADED (BLIND), whether the
 * LRF is silent or its scans show no walls; walls seen again, it waits for good_after_scans good
 * scans (the pose is unconfirmed until then); 0 turns it off; a new pose restarts its clock. */
static void test_blind_degrades_until_good_scans(void **state)
{
    (void)state;
    for (int kind = 0; kind < 2; ++kind) {  /* 0: no scans at all, 1: scans without walls */
        fx_t f;
        prv_fx(&f);
        prv_cycle(&f, 1.0, 100u);  /* walls seen at t0 */
        const uint64_t t0 = f.t_us;
        int degraded_ms = -1;
        for (int ms = 100; ms <= 3000; ms += 100) {
            if (kind == 0) {
                f.t_us += 100u * MS;
                lloc_integ_cycle(&f.m, &f.cfg, f.P, f.t_us);
            } else {
                prv_cycle(&f, -1.0, 100u);
            }
            if (f.m.state != LLOC_INTEG_TRACKING && degraded_ms < 0) {
                degraded_ms = ms;
                assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
                assert_int_equal(f.m.reasons, LLOC_INTEG_R_BLIND);
            }
        }
        assert_int_equal(degraded_ms, (int)f.cfg.blind_after_ms);  /* at blind_after_ms, not before */
        assert_int_equal(f.t_us - t0, 3000u * MS);
        assert_int_equal(f.m.degraded_count, 1u);
        /* walls again: scans in between do not confirm it, good ones do, good_after_scans of them */
        prv_cycle(&f, 0.45, 100u);
        assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
        assert_true((f.m.reasons & LLOC_INTEG_R_BLIND) != 0u);
        for (uint16_t i = 0; i < f.cfg.good_after_scans; ++i) {
            assert_int_equal(f.m.state, LLOC_INTEG_DEGRADED);
            prv_cycle(&f, 1.0, 100u);
        }
        assert_int_equal(f.m.state, LLOC_INTEG_TRACKING);
        assert_int_equal(f.m.reasons, 0u);
    }
    /* off: a minute without walls stays TRACKING */
    fx_t g;
    prv_fx(&g);
    g.cfg.blind_after_ms = 0u;
    for (int i = 0; i < 600; ++i) {
        g.t_us += 100u * MS;
        lloc_integ_cycle(&g.m, &g.cfg, g.P, g.t_us);
        assert_int_equal(g.m.state, LLOC_INTEG_TRACKING);
    }
    /* a new pose: DEGRADED (RECOVERED), and the blind clock starts at the next cycle, not at the
     * last walls before it */
    lloc_integ_new_pose(&g.m);
    g.cfg.blind_after_ms = 1000u;
    for (int i = 0; i < 9; ++i) {
        g.t_us += 100u * MS;
        lloc_integ_cycle(&g.m, &g.cfg, g.P, g.t_us);
        assert_int_equal(g.m.reasons, LLOC_INTEG_R_RECOVERED);
    }
    g.t_us += 200u * MS;
    lloc_integ_cycle(&g.m, &g.cfg, g.P, g.t_us);
    assert_int_equal(g.m.reasons, LLOC_INTEG_R_RECOVERED | LLOC_INTEG_R_BLIND);
    /* time going back restarts the clock rather than wrapping it into a huge blind spell */
    fx_t h;
    prv_fx(&h);
    prv_cycle(&h, 1.0, 100u);
    lloc_integ_cycle(&h.m, &h.cfg, h.P, h.t_us - 50u * MS);
    assert_int_equal(h.m.state, LLOC_INTEG_TRACKING);
    lloc_integ_cycle(&h.m, &h.cfg, h.P, h.t_us + 900u * MS);
    assert_int_equal(h.m.state, LLOC_INTEG_TRACKING);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cfg_defaults_and_every_range),
        cmocka_unit_test(test_good_scans_keep_tracking),
        cmocka_unit_test(test_bad_scans_degrade_then_lose_on_the_configured_times),
        cmocka_unit_test(test_a_good_scan_ends_the_run_and_recovery_needs_a_few),
        cmocka_unit_test(test_no_walls_in_view_is_no_evidence),
        cmocka_unit_test(test_between_the_shares_neither_starts_nor_ends_a_run),
        cmocka_unit_test(test_windowed_nis_degrades_but_does_not_lose),
        cmocka_unit_test(test_camera_disagreement_halves_the_time_to_lost),
        cmocka_unit_test(test_covariance_growth_degrades),
        cmocka_unit_test(test_forced_lost_and_bad_evidence),
        cmocka_unit_test(test_offset_along_the_walls_is_seen_across_them),
        cmocka_unit_test(test_too_little_wall_across_is_no_evidence),
        cmocka_unit_test(test_degraded_with_an_open_bad_run_waits_for_good_scans),
        cmocka_unit_test(test_new_pose_forgets_the_nis_sum),
        cmocka_unit_test(test_blind_degrades_until_good_scans),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
