/* Counters at their wrap (issue 15 item 6, docs/reliability.md "Counters at their wrap"): the EKF's
 * 16-bit consider-slot stamps (LRU order across the wrap, and a slot unused for more than 2^16
 * updates is still the oldest), the localizer's 32-bit counters and the EKF's and odometry's
 * statistics at UINT32_MAX, the 32-bit scan stamps and heading history across 2^32 us, and the
 * integrity monitor's 16/32-bit runs that saturate instead of wrapping. The wraps the other test
 * programs cover are listed in docs/reliability.md. */
#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/integrity.h"
#include "lineloc/localizer.h"
#include "lineloc/map.h"

/* a scan's evidence by length only (no directional sums) */
#define SCAN_EV(wall, fused, n) {.wall_length_m = (wall), .fused_length_m = (fused), .n_wall_segments = (n)}

#define PI_D 3.14159265358979323846
#define DEG_D (PI_D / 180.0)
#define TRACK_M 0.6
#define T_WRAP_US 0x100000000ull
#define POSE_TOL_M 0.02     /* a still robot in the room, after the wraps */
#define POSE_TOL_RAD 0.01

/* big state: static, not on a cmocka test's stack */
static lloc_map_t g_map;
static lloc_localizer_t g_loc;
static lloc_loc_diag_t g_diag;
static lloc_scan_t g_scan;

/* A 5 m x 4 m room, walls as segments (world frame). */
static const double k_room[4][4] = {{0.0, 0.0, 5.0, 0.0}, {5.0, 0.0, 5.0, 4.0}, {5.0, 4.0, 0.0, 4.0}, {0.0, 4.0, 0.0, 0.0}};

static void prv_room_map(lloc_map_t *map)
{
    lloc_map_init(map);
    for (int j = 0; j < 4; ++j) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = (lloc_real_t)k_room[j][0];
        s.p1.y_m = (lloc_real_t)k_room[j][1];
        s.p2.x_m = (lloc_real_t)k_room[j][2];
        s.p2.y_m = (lloc_real_t)k_room[j][3];
        assert_int_equal(lloc_map_line_from_points(&s.p1, &s.p2, LLOC_R(0.005), &s.line), LLOC_OK);
        assert_int_equal(lloc_map_add(map, &s), LLOC_OK);
    }
}

/* ---- EKF consider slots: the uint16 LRU stamp ---------------------------------------------- */

static void prv_ekf(lloc_ekf_t *e, lloc_ekf_cfg_t *cfg)
{
    lloc_ekf_cfg_default(cfg);
    const lloc_pose_t p = {LLOC_R(2.0), LLOC_R(1.5), LLOC_R(0.2)};
    assert_int_equal(lloc_ekf_init(e, cfg, LLOC_R(TRACK_M), &p), LLOC_OK);
}

/* The line map[idx] as the robot sees it from the EKF's pose: innovation zero, always fused. */
static void prv_fuse_exact(lloc_ekf_t *e, const lloc_map_t *map, uint16_t idx)
{
    const lloc_nline_t *ml = &lloc_map_lines(map)[idx].line;
    const double x = (double)e->x[0], y = (double)e->x[1], th = (double)e->x[2];
    double psi = (double)ml->angle_rad - th;
    double rho = (double)ml->dist_m - x * cos((double)ml->angle_rad) - y * sin((double)ml->angle_rad);
    if (rho < 0.0) {
        rho = -rho;
        psi += PI_D;
    }
    lloc_nline_t z;
    z.angle_rad = (lloc_real_t)atan2(sin(psi), cos(psi));
    z.dist_m = (lloc_real_t)rho;
    z.cov.aa = LLOC_R(1e-4);
    z.cov.ab = LLOC_R(0.0);
    z.cov.bb = LLOC_R(1e-4);
    lloc_ekf_rec_t rec;
    assert_int_equal(lloc_ekf_update_map_line(e, &z, map, idx, &rec), LLOC_OK);
}

/* Fill every slot with a made-up map line 100 + i used at stamp used[i] (never matched by the
 * room's lines 0..3, so fusing one of those takes a slot). */
static void prv_fill_slots(lloc_ekf_t *e, const uint16_t *used)
{
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        e->cs.slots.map_idx[i] = (uint16_t)(100u + i);
        e->cs.slots.used[i] = used[i];
    }
}

/* Just after the stamp wrapped: the slot used longest ago is the one taken, although its stamp
 * (65500) is the largest number; a comparison of the stamps themselves would take stamp 0. */
static void test_consider_lru_across_stamp_wrap(void **state)
{
    (void)state;
    static lloc_ekf_t e;
    lloc_ekf_cfg_t cfg;
    prv_ekf(&e, &cfg);
    prv_room_map(&g_map);
    uint16_t used[LLOC_CFG_EKF_CONSIDER_SLOTS];
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        used[i] = (uint16_t)(65530u + i % 12u);  /* 65530..65535, 0..5: ages 1..11 */
    }
    const size_t oldest = LLOC_CFG_EKF_CONSIDER_SLOTS / 2u;
    used[oldest] = 65500u;  /* age 42 */
    e.cs.slots.stamp = 6u;
    prv_fill_slots(&e, used);
    const uint32_t evicted0 = e.stats.consider_evicted;
    prv_fuse_exact(&e, &g_map, 0u);
    assert_int_equal(e.stats.consider_evicted, evicted0 + 1u);
    assert_int_equal(e.cs.slots.map_idx[oldest], 0u);
    assert_int_equal(e.cs.slots.used[oldest], 7u);
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (i != oldest) {
            assert_int_equal(e.cs.slots.map_idx[i], 100u + i);  /* nobody else evicted */
        }
    }
    /* the stamp itself: 65535 -> 0 on the next fused line, and the slot is stamped 0 */
    e.cs.slots.stamp = 65535u;
    prv_fuse_exact(&e, &g_map, 0u);
    assert_int_equal(e.cs.slots.stamp, 0u);
    assert_int_equal(e.cs.slots.used[oldest], 0u);
    assert_int_equal(e.stats.consider_evicted, evicted0 + 1u);  /* its own slot: no eviction */
}

/* A slot left unused for more than 2^16 updates is still the oldest: its age must not alias to a
 * small one (70000 updates of another line, then a new line; slots used 5000..5062 updates ago
 * must stay, the one unused for 70000 must go). */
static void test_consider_lru_after_more_than_2_16_updates(void **state)
{
    (void)state;
    static lloc_ekf_t e;
    lloc_ekf_cfg_t cfg;
    prv_ekf(&e, &cfg);
    prv_room_map(&g_map);
    prv_fuse_exact(&e, &g_map, 0u);  /* line 0: a slot, then never again */
    prv_fuse_exact(&e, &g_map, 1u);  /* line 1: a slot, fused on and on */
    int s0 = -1;
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (e.cs.slots.map_idx[i] == 0u) {
            s0 = (int)i;
        }
    }
    assert_true(s0 >= 0);
    for (uint32_t k = 0; k < 70000u; ++k) {
        prv_fuse_exact(&e, &g_map, 1u);
    }
    /* every other slot: a made-up line used 5000 + i updates ago */
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (e.cs.slots.map_idx[i] != 0u && e.cs.slots.map_idx[i] != 1u) {
            e.cs.slots.map_idx[i] = (uint16_t)(100u + i);
            e.cs.slots.used[i] = (uint16_t)(e.cs.slots.stamp - 5000u - i);
        }
    }
    prv_fuse_exact(&e, &g_map, 2u);
    assert_int_equal(e.cs.slots.map_idx[s0], 2u);  /* line 0's slot, unused for 70000 updates */
}

/* ---- the localizer: counters at UINT32_MAX, stamps across 2^32 us -------------------------- */

static void prv_render(lloc_scan_t *sc, double x, double y, double th, uint32_t t_us)
{
    memset(sc, 0, sizeof *sc);
    sc->t_us = t_us;
    sc->n_beams = 361u;
    sc->start_angle_rad = (lloc_real_t)(-PI_D / 2);
    sc->increment_rad = (lloc_real_t)(0.5 * DEG_D);
    for (unsigned i = 0; i < 361u; ++i) {
        const double a = th - PI_D / 2 + i * 0.5 * DEG_D;
        const double dx = cos(a), dy = sin(a);
        double best = 1e30;
        for (int j = 0; j < 4; ++j) {
            const double x1 = k_room[j][0] - x, y1 = k_room[j][1] - y;
            const double ex = k_room[j][2] - k_room[j][0], ey = k_room[j][3] - k_room[j][1];
            const double den = dx * ey - dy * ex;
            if (fabs(den) < 1e-12) {
                continue;
            }
            const double t = (x1 * ey - y1 * ex) / den;
            const double s = (x1 * dy - y1 * dx) / den;
            if (t > 1e-9 && s >= 0.0 && s <= 1.0 && t < best) {
                best = t;
            }
        }
        if (best > 8.0) {
            sc->status[i] = LLOC_BEAM_NO_RETURN;
            continue;
        }
        sc->range_mm[i] = (uint16_t)floor(best * 1000.0 + 0.5);
        sc->status[i] = LLOC_BEAM_OK;
    }
}

#define STILL_X 2.0
#define STILL_Y 1.5
#define STILL_TH 0.3

static void prv_loc_init(uint8_t counter_bits)
{
    lloc_config_t c;
    lloc_config_default(&c);
    c.loc.mode = LLOC_LOC_MODE_LRF_CAMERA;
    c.loc.map_source = LLOC_LOC_MAP_GIVEN;
    c.lines.deskew = 0u;
    c.odom.counter_bits = counter_bits;
    const lloc_pose_t p0 = {LLOC_R(STILL_X), LLOC_R(STILL_Y), LLOC_R(STILL_TH)};
    assert_int_equal(lloc_loc_init(&g_loc, &c, &p0), LLOC_OK);
    prv_room_map(&g_map);
    assert_int_equal(lloc_loc_set_map(&g_loc, &g_map), LLOC_OK);
}

/* One cycle of a robot standing still at STILL_*: counters as given, a scan stamped scan_back_us
 * before t (32 bits), a heading sampled head_back_us before t. */
static void prv_still_step(uint64_t t_us, uint32_t enc, uint32_t scan_back_us, uint32_t head_back_us)
{
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = t_us;
    in.left_raw = enc;
    in.right_raw = enc;
    prv_render(&g_scan, STILL_X, STILL_Y, STILL_TH, (uint32_t)(t_us - scan_back_us));
    in.scan = &g_scan;
    in.heading_valid = 1u;
    in.heading_t_us = t_us - head_back_us;
    in.heading_rad = LLOC_R(STILL_TH);
    assert_int_equal(lloc_loc_step(&g_loc, &in, &g_diag), LLOC_OK);
}

static void prv_assert_still_pose(void)
{
    assert_near(g_diag.pose.x_m, STILL_X, POSE_TOL_M);
    assert_near(g_diag.pose.y_m, STILL_Y, POSE_TOL_M);
    assert_near(g_diag.pose.theta_rad, STILL_TH, POSE_TOL_RAD);
}

/* Every counter of lloc_loc_counters_t (map_lines aside: not a count), the EKF's statistics and
 * the odometry's at UINT32_MAX: the next cycle wraps them to 0 and nothing else changes (no
 * decision reads them). */
static void test_localizer_counters_at_uint32_max(void **state)
{
    (void)state;
    prv_loc_init(32u);
    uint64_t t = 10000000u;
    for (int k = 0; k < 5; ++k, t += 100000u) {
        prv_still_step(t, 1000u, 30000u, 20000u);
    }
    uint32_t *c = (uint32_t *)(void *)&g_loc.cnt;
    const size_t n = sizeof g_loc.cnt / sizeof(uint32_t);
    const size_t i_map = (size_t)(&g_loc.cnt.map_lines - c);
    for (size_t i = 0; i < n; ++i) {
        if (i != i_map) {
            c[i] = UINT32_MAX;
        }
    }
    memset(&g_loc.ekf.stats, 0xFF, sizeof g_loc.ekf.stats);
    g_loc.odom.n_steps = UINT32_MAX;
    g_loc.odom.n_jumps = UINT32_MAX;
    g_loc.odom.n_reanchors = UINT32_MAX;
    g_loc.integ.lost_count = UINT32_MAX;
    g_loc.integ.degraded_count = UINT32_MAX;
    prv_still_step(t, 1000u, 30000u, 20000u);
    t += 100000u;
    assert_int_equal(g_diag.counters.cycles, 0u);          /* wrapped */
    assert_int_equal(g_diag.counters.scans_used, 0u);
    assert_int_equal(g_diag.counters.headings_used, 0u);
    assert_int_equal(g_diag.counters.map_lines, 4u);
    assert_int_equal(g_loc.ekf.stats.predicts, 1u);  /* two: the cycle is split at the scan's time */
    assert_int_equal(g_loc.odom.n_steps, 0u);
    assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
    assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
    for (int k = 0; k < 5; ++k, t += 100000u) {
        prv_still_step(t, 1000u, 30000u, 20000u);
        assert_int_equal(g_diag.counters.cycles, (uint32_t)k + 1u);
        assert_int_equal(g_diag.integ.state, LLOC_INTEG_TRACKING);
        prv_assert_still_pose();
    }
}

/* The cycle time crosses 2^32 us (71.6 min after boot, and every 71.6 min after): the 32-bit scan
 * stamps (lloc_scan_t.t_us) and the heading history's 32-bit times wrap between two cycles and
 * within one. Every scan is fused (never stale or late), every heading too, the 16- and 32-bit
 * encoder counters wrap at the same time. */
static void test_localizer_stamps_across_2_32_us(void **state)
{
    (void)state;
    for (unsigned bits = 16u; bits <= 32u; bits += 16u) {
        prv_loc_init((uint8_t)bits);
        const uint32_t enc = bits == 16u ? 0xFFF0u : 0xFFFFFFF0u;
        for (int k = -10; k <= 10; ++k) {
            const uint64_t t = T_WRAP_US + (uint64_t)((int64_t)k * 100000 + 50000);
            /* a scan 70 ms old and a heading 150 ms old: for k = 0 both were taken before the
             * wrap, the cycle is after it (the heading is carried across it by the history) */
            prv_still_step(t, enc, 70000u, 150000u);
            if (k > -8) {  /* (the first two cycles' history does not reach 150 ms back) */
                assert_true((g_diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
                assert_true((g_diag.flags & (LLOC_LOC_F_SCAN_STALE | LLOC_LOC_F_SCAN_LATE)) == 0u);
                assert_true((g_diag.flags & LLOC_LOC_F_HEADING_USED) != 0u);
                assert_true((g_diag.flags & LLOC_LOC_F_HEADING_STALE) == 0u);
                assert_true((g_diag.flags & LLOC_LOC_F_ODOM_REJECTED) == 0u);
                prv_assert_still_pose();
            }
        }
        /* turning in place across the counters' wrap: left +20 ticks a cycle through 0xFFFF..F -> 0,
         * right -20 through 0 -> 0xFFFF..F; nothing rejected, the heading turns by what they say */
        const uint64_t t1 = T_WRAP_US + 2000000u;
        uint32_t l = bits == 16u ? 0xFF00u : 0xFFFFFF00u;
        double th0 = 0.0;
        for (int k = 0; k < 20; ++k) {
            lloc_loc_input_t in;
            memset(&in, 0, sizeof in);
            in.t_us = t1 + (uint64_t)k * 100000u;
            in.left_raw = l;
            in.right_raw = (uint32_t)(0u - l);
            assert_int_equal(lloc_loc_step(&g_loc, &in, &g_diag), LLOC_OK);
            assert_true((g_diag.flags & LLOC_LOC_F_ODOM_REJECTED) == 0u);
            if (k == 0) {
                th0 = (double)g_diag.pose.theta_rad;
            }
            l += 20u;
        }
        const double mpt = (double)lloc_odom_m_per_tick(&g_loc.cfg.odom);
        assert_near(g_diag.pose.theta_rad, th0 - 19.0 * 40.0 * mpt / TRACK_M, 1e-4);
        assert_int_equal(g_loc.odom.n_jumps, 0u);
    }
}

/* ---- the integrity monitor: runs saturate, they do not wrap -------------------------------- */

static void test_integrity_runs_saturate(void **state)
{
    (void)state;
    lloc_integ_cfg_t cfg;
    lloc_integ_cfg_default(&cfg);
    lloc_integ_t m;
    lloc_integ_init(&m);
    const lloc_real_t P[9] = {LLOC_R(1e-4), 0, 0, 0, LLOC_R(1e-4), 0, 0, 0, LLOC_R(1e-4)};
    const lloc_integ_scan_t good = SCAN_EV(LLOC_R(4.0), LLOC_R(4.0), 3u);
    const lloc_integ_scan_t bad = SCAN_EV(LLOC_R(4.0), LLOC_R(0.0), 3u);
    /* good scans in a row: at UINT16_MAX they stay there (a wrap to 0 would count as none) */
    m.good_scans = UINT16_MAX - 1u;
    lloc_integ_scan(&m, &cfg, 1000000u, &good);
    lloc_integ_scan(&m, &cfg, 1100000u, &good);
    assert_int_equal(m.good_scans, UINT16_MAX);
    lloc_integ_cycle(&m, &cfg, P, 1100000u);
    assert_int_equal(m.state, LLOC_INTEG_TRACKING);
    /* rejected headings in a row: the same */
    m.heading_rejects = UINT16_MAX - 1u;
    lloc_integ_heading(&m, &cfg, 0u);
    lloc_integ_heading(&m, &cfg, 0u);
    assert_int_equal(m.heading_rejects, UINT16_MAX);
    lloc_integ_cycle(&m, &cfg, P, 1100000u);
    assert_true((m.reasons & LLOC_INTEG_R_HEADING) != 0u);
    lloc_integ_heading(&m, &cfg, 1u);
    assert_int_equal(m.heading_rejects, 0u);
    /* the bad run's length in ms: saturates at UINT32_MAX (a wrap would end LOST's evidence) */
    lloc_integ_init(&m);
    lloc_integ_scan(&m, &cfg, 1000000u, &bad);
    m.bad_ms = UINT32_MAX - 10u;
    lloc_integ_scan(&m, &cfg, 1000000u + 200000000ull, &bad);
    assert_int_equal(m.bad_ms, UINT32_MAX);
    lloc_integ_cycle(&m, &cfg, P, 1000000u + 200000000ull);
    assert_int_equal(m.state, LLOC_INTEG_LOST);
    /* lost_count at UINT32_MAX wraps to 0 (a statistic; the state is what counts) */
    lloc_integ_init(&m);
    m.lost_count = UINT32_MAX;
    lloc_integ_force_lost(&m, LLOC_INTEG_R_COMMAND);
    assert_int_equal(m.lost_count, 0u);
    assert_int_equal(m.state, LLOC_INTEG_LOST);
}

/* Found by make soak (seed 3, 32-bit counters, cycle 196247): a robot moved 0.9 m without its
 * wheels counting fused one wall of three, its NIS window calmed down while its scans stayed
 * between min_explained_share and good_share, and DEGRADED (reason NIS) went back to TRACKING
 * 0.9 m off. DEGRADED returns to TRACKING only after good_after_scans good scans
 * (docs/integrity.md): for the NIS reason too. */
static void test_integrity_nis_degraded_waits_for_good_scans(void **state)
{
    (void)state;
    lloc_integ_cfg_t cfg;
    lloc_integ_cfg_default(&cfg);
    lloc_integ_t m;
    lloc_integ_init(&m);
    const lloc_real_t P[9] = {LLOC_R(1e-4), 0, 0, 0, LLOC_R(1e-4), 0, 0, 0, LLOC_R(1e-4)};
    const lloc_integ_scan_t good = SCAN_EV(LLOC_R(4.0), LLOC_R(4.0), 3u);
    const lloc_integ_scan_t between = SCAN_EV(LLOC_R(4.0), LLOC_R(1.8), 3u);  /* share 0.45 */
    uint64_t t = 1000000u;
    for (int k = 0; k < 5; ++k, t += 100000u) {
        lloc_integ_scan(&m, &cfg, t, &good);
        lloc_integ_line_nis(&m, &cfg, LLOC_R(1.0));
        lloc_integ_cycle(&m, &cfg, P, t);
    }
    assert_int_equal(m.state, LLOC_INTEG_TRACKING);
    for (unsigned k = 0; k < LLOC_CFG_INTEG_WINDOW; ++k) {
        lloc_integ_line_nis(&m, &cfg, cfg.nis_cap);
    }
    lloc_integ_scan(&m, &cfg, t, &between);
    t += 100000u;
    lloc_integ_cycle(&m, &cfg, P, t);
    assert_int_equal(m.state, LLOC_INTEG_DEGRADED);
    assert_true((m.reasons & LLOC_INTEG_R_NIS) != 0u);
    /* the NIS window calms down (the one wall it fuses agrees), the scans stay in between */
    for (int k = 0; k < 50; ++k, t += 100000u) {
        lloc_integ_line_nis(&m, &cfg, LLOC_R(0.5));
        lloc_integ_scan(&m, &cfg, t, &between);
        lloc_integ_cycle(&m, &cfg, P, t);
        assert_int_equal(m.state, LLOC_INTEG_DEGRADED);
    }
    /* good scans confirm it */
    for (uint16_t k = 0; k < cfg.good_after_scans; ++k, t += 100000u) {
        lloc_integ_line_nis(&m, &cfg, LLOC_R(0.5));
        lloc_integ_scan(&m, &cfg, t, &good);
        lloc_integ_cycle(&m, &cfg, P, t);
    }
    assert_int_equal(m.state, LLOC_INTEG_TRACKING);
    assert_int_equal(m.reasons, 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_consider_lru_across_stamp_wrap),
        cmocka_unit_test(test_consider_lru_after_more_than_2_16_updates),
        cmocka_unit_test(test_localizer_counters_at_uint32_max),
        cmocka_unit_test(test_localizer_stamps_across_2_32_us),
        cmocka_unit_test(test_integrity_runs_saturate),
        cmocka_unit_test(test_integrity_nis_degraded_waits_for_good_scans),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
