/* The fixed-point line extractor (lines_fx.h): the overflow cases of issue 16 on purpose (8 m walls
 * at grazing incidence, 1 mm walls, a 30 m corridor, the largest sums a scan can make), agreement
 * with the float extractor on synthetic scans and on an excerpt of the MIT CSAIL log (read from
 * ../shared/data at test time; skipped when absent), configuration and bad input.
 * The full proof against the double build is `make fixed-compare` (docs/results/fixed-lines.md). */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/fixed_real.h"
#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"
#include "lineloc/config.h"
#include "lineloc/localizer_fx_real.h"

/* the CARMEN reader of the host tools (tools/common/clf.c), compiled into this test */
#include "../../tools/common/clf.c"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)

/* Fixed vs float (the float build's own error dominates: docs/results/fixed-lines.md) */
#define TOL_PSI_RAD (0.05 * DEG)   /* issue 16's bound */
#define TOL_RHO_M 1.0e-3
#define TOL_END_M 2.0e-3
#define TOL_COV_REL 1.0e-3
#define CSAIL_SCANS 300            /* the excerpt: scans 0, 6, 12, ... */
#define CSAIL_SAME_MIN 0.99        /* the same segments in at least this share of the excerpt */

typedef struct {
    double x1, y1, x2, y2;
} wall_t;

static lloc_scan_t g_scan;
static lloc_fx_scan_t g_fscan;
static lloc_lines_work_t g_work;
static lloc_lines_fx_work_t g_fwork;
static lloc_segment_t g_seg[64];
static lloc_fx_segment_t g_fseg[64];
static lloc_fx_point_t g_pts[LLOC_CFG_MAX_BEAMS];
static lloc_scan_t *g_csail;  /* freed by main (also when an assertion ends a test early) */

/* ray-cast walls into a scan, whole millimetres, no noise */
static void prv_cast(lloc_scan_t *sc, unsigned nb, double start, double inc, const wall_t *w, size_t nw)
{
    memset(sc, 0, sizeof *sc);
    sc->n_beams = (uint16_t)nb;
    sc->start_angle_rad = (lloc_real_t)start;
    sc->increment_rad = (lloc_real_t)inc;
    for (unsigned i = 0; i < nb; ++i) {
        const double a = start + i * inc;
        const double dx = cos(a), dy = sin(a);
        double best = 1e30;
        for (size_t j = 0; j < nw; ++j) {
            const double ex = w[j].x2 - w[j].x1, ey = w[j].y2 - w[j].y1;
            const double den = dx * ey - dy * ex;
            if (fabs(den) < 1e-12) {
                continue;
            }
            const double t = (w[j].x1 * ey - w[j].y1 * ex) / den;
            const double s = (w[j].x1 * dy - w[j].y1 * dx) / den;
            if (t > 1e-9 && s >= 0.0 && s <= 1.0 && t < best) {
                best = t;
            }
        }
        const double mm = floor(best * 1000.0 + 0.5);
        if (best > 1e29 || mm < 1.0 || mm > 65535.0) {
            sc->status[i] = LLOC_BEAM_NO_RETURN;
            continue;
        }
        sc->range_mm[i] = (uint16_t)mm;
        sc->status[i] = LLOC_BEAM_OK;
    }
}

static double prv_wrap(double a)
{
    while (a > PI) {
        a -= 2 * PI;
    }
    while (a <= -PI) {
        a += 2 * PI;
    }
    return a;
}

/* fixed and float extraction of g_scan with cfg; asserts the fixed status is want_fx (and no
 * saturation unless that is LLOC_ERR_OVERFLOW); returns the number of fixed segments (converted
 * into fx_real) and the float ones in *n_real */
static size_t prv_both(const lloc_lines_cfg_t *cfg, lloc_status_t want_fx, lloc_segment_t *fx_real, size_t *n_real,
                       lloc_fx_stats_t *fx)
{
    lloc_lines_fx_cfg_t fcfg;
    assert_int_equal(lloc_lines_fx_cfg_from_real(cfg, &fcfg), LLOC_OK);
    assert_int_equal(lloc_fx_scan_from_real(&g_scan, &g_fscan), LLOC_OK);
    size_t nf = 0;
    lloc_lines_stats_t st;
    lloc_fx_stats_reset(fx);
    const lloc_status_t rc = lloc_lines_fx_extract(&fcfg, &g_fscan, &g_fwork, g_fseg, 64, &nf, &st, fx);
    if (rc != want_fx) {
        fail_msg("fixed extractor: %s, want %s", lloc_status_str(rc), lloc_status_str(want_fx));
    }
    if (want_fx != LLOC_ERR_OVERFLOW) {
        assert_int_equal(lloc_fx_stats_status(fx), LLOC_OK);
    }
    for (size_t i = 0; i < nf; ++i) {
        lloc_fx_segment_to_real(&g_fseg[i], &fx_real[i]);
    }
    lloc_lines_work_init(&g_work);
    const lloc_status_t rr = lloc_lines_extract(cfg, &g_scan, &g_work, g_seg, 64, n_real, NULL);
    assert_true(rr == LLOC_OK || rr == LLOC_ERR_DEGENERATE);
    return nf;
}

/* every fixed segment equals its float one: beams, points, (psi, rho), ends, covariance, dbias */
static void prv_assert_same(const lloc_segment_t *a, size_t na, const lloc_segment_t *b, size_t nb, const char *what)
{
    if (na != nb) {
        fail_msg("%s: %zu fixed segments, %zu float", what, na, nb);
    }
    for (size_t i = 0; i < na; ++i) {
        assert_int_equal(a[i].first_beam, b[i].first_beam);
        assert_int_equal(a[i].last_beam, b[i].last_beam);
        assert_int_equal(a[i].n_points, b[i].n_points);
        assert_near(prv_wrap((double)a[i].line.angle_rad - (double)b[i].line.angle_rad), 0.0, TOL_PSI_RAD);
        assert_near(a[i].line.dist_m, b[i].line.dist_m, TOL_RHO_M);
        assert_near(a[i].p1.x_m, b[i].p1.x_m, TOL_END_M);
        assert_near(a[i].p1.y_m, b[i].p1.y_m, TOL_END_M);
        assert_near(a[i].p2.x_m, b[i].p2.x_m, TOL_END_M);
        assert_near(a[i].p2.y_m, b[i].p2.y_m, TOL_END_M);
        assert_near(a[i].line.cov.aa / b[i].line.cov.aa, 1.0, TOL_COV_REL);
        assert_near(a[i].line.cov.bb / b[i].line.cov.bb, 1.0, TOL_COV_REL);
        assert_near(a[i].line.cov.ab, b[i].line.cov.ab, TOL_COV_REL * sqrt((double)b[i].line.cov.aa * (double)b[i].line.cov.bb));
        assert_near(a[i].dbias[0], b[i].dbias[0], 1e-3 * (fabs((double)b[i].dbias[0]) + 1e-3));
        assert_near(a[i].dbias[1], b[i].dbias[1], 1e-3);
        assert_near(a[i].threshold_m, b[i].threshold_m, 1e-6);
    }
}

/* ---- the overflow cases of issue 16 -------------------------------------------------------- */

/* An 8 m wall 0.5 m to the left, beams meeting it down to 3.4 degrees (grazing); and the same 8 m
 * wall 60 m away, seen across 7.6 degrees (the largest coordinates a scan holds, 722 beams). */
static void test_overflow_8m_wall_grazing(void **state)
{
    (void)state;
    lloc_lines_cfg_t cfg;
    lloc_lines_cfg_default(&cfg);
    static lloc_segment_t fr[64];
    size_t nr = 0;
    lloc_fx_stats_t fx;
    const wall_t near[1] = {{0.5, 0.5, 8.5, 0.5}};
    prv_cast(&g_scan, 361, -PI / 2, PI / 360, near, 1);
    size_t nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
    prv_assert_same(fr, nf, g_seg, nr, "8 m wall, grazing");
    assert_true(nf >= 1u);
    assert_near(fr[0].line.dist_m, 0.5, 2e-3);
    /* far: 722 beams over 7.6 deg, the wall at 60 m (ranges up to 60.5 m) */
    cfg.max_range_m = LLOC_R(65.5);
    const wall_t far[1] = {{60.0, -4.0, 60.5, 4.0}};
    prv_cast(&g_scan, 722, -3.8 * DEG, 7.6 * DEG / 721, far, 1);
    nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
    prv_assert_same(fr, nf, g_seg, nr, "8 m wall at 60 m");
    assert_true(nf >= 1u);
    /* the fit alone at the ends of the coordinate range: 722 points on x = 65535 mm, y over
     * +-65535 mm (the largest sums the fixed types have to hold) */
    lloc_lines_fx_cfg_t fcfg;
    lloc_lines_fx_cfg_default(&fcfg);
    for (size_t i = 0; i < 722u; ++i) {
        g_pts[i].x_mm_q14 = 65535 * LLOC_Q14_ONE;
        g_pts[i].y_mm_q14 = (int32_t)(((int64_t)i * 2 * 65535 / 721 - 65535) * LLOC_Q14_ONE);
    }
    lloc_fx_segment_t s;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_lines_fx_fit(&fcfg, g_pts, 722, &s, &fx), LLOC_OK);
    assert_int_equal(lloc_fx_stats_status(&fx), LLOC_OK);
    assert_int_equal(s.psi_bam32, 0);
    assert_int_equal(s.rho_mm_q14, 65535 * LLOC_Q14_ONE);
    assert_true(s.cov_psi2_q50 > 0 && s.cov_rho2_q28 > 0);
}

/* 1 mm walls: ten points over 1 mm, 2 m and 60 m away. Near, the (huge) variances still fit their
 * formats and agree with the float fit; far, var rho (e0^2 var psi: 1e11 mm^2) does not: a clean
 * LLOC_ERR_OVERFLOW, the output untouched, the saturation counted. */
static void test_overflow_1mm_wall(void **state)
{
    (void)state;
    lloc_lines_cfg_t cfg;
    lloc_lines_cfg_default(&cfg);
    lloc_lines_fx_cfg_t fcfg;
    assert_int_equal(lloc_lines_fx_cfg_from_real(&cfg, &fcfg), LLOC_OK);
    const double dist_m[2] = {2.0, 60.0};
    for (int c = 0; c < 2; ++c) {
        lloc_point_t rp[10];
        for (int i = 0; i < 10; ++i) {
            /* an oblique 1 mm wall: 45 degrees to the beam */
            const double x = dist_m[c] + 0.0007071 * i / 9.0;
            const double y = 0.3 + 0.0007071 * i / 9.0;
            g_pts[i].x_mm_q14 = (int32_t)floor(x * 1000.0 * LLOC_Q14_ONE + 0.5);
            g_pts[i].y_mm_q14 = (int32_t)floor(y * 1000.0 * LLOC_Q14_ONE + 0.5);
            rp[i].x_m = (lloc_real_t)(g_pts[i].x_mm_q14 / 16384.0 / 1000.0);
            rp[i].y_m = (lloc_real_t)(g_pts[i].y_mm_q14 / 16384.0 / 1000.0);
        }
        lloc_fx_segment_t s;
        memset(&s, 0x5A, sizeof s);
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        const lloc_status_t rc = lloc_lines_fx_fit(&fcfg, g_pts, 10, &s, &fx);
        lloc_segment_t ref;
        assert_int_equal(lloc_lines_fit(&cfg, rp, 10, &ref), LLOC_OK);
        printf("1 mm wall at %.0f m: fixed %s, float var psi %.3g rad^2, var rho %.3g m^2\n", dist_m[c],
               lloc_status_str(rc), (double)ref.line.cov.aa, (double)ref.line.cov.bb);
        if (c == 0) {
            assert_int_equal(rc, LLOC_OK);
            assert_int_equal(lloc_fx_stats_status(&fx), LLOC_OK);
            lloc_segment_t r;
            lloc_fx_segment_to_real(&s, &r);
            /* the TLS line of the same (rounded) points in double, as the reference: float points
             * 2 m away are 0.24 um apart, too coarse for a 1 mm wall */
            double mx = 0.0, my = 0.0;
            for (int i = 0; i < 10; ++i) {
                mx += g_pts[i].x_mm_q14 / 16384.0 / 10.0;
                my += g_pts[i].y_mm_q14 / 16384.0 / 10.0;
            }
            double sa = 0.0, sb = 0.0, sc = 0.0;
            for (int i = 0; i < 10; ++i) {
                const double x = g_pts[i].x_mm_q14 / 16384.0 - mx, y = g_pts[i].y_mm_q14 / 16384.0 - my;
                sa += x * x;
                sb += x * y;
                sc += y * y;
            }
            double psi = 0.5 * atan2(2.0 * sb, sa - sc) + PI / 2;
            double rho = cos(psi) * mx + sin(psi) * my;
            if (rho < 0.0) {
                psi += PI;
                rho = -rho;
            }
            assert_near(prv_wrap((double)r.line.angle_rad - psi), 0.0, 1e-6);
            assert_near((double)r.line.dist_m * 1000.0, rho, 1e-4);
            assert_near(r.line.cov.aa / ref.line.cov.aa, 1.0, 0.05);  /* the float fit's own error */
            assert_near(r.line.cov.bb / ref.line.cov.bb, 1.0, 0.05);
        } else {
            assert_int_equal(rc, LLOC_ERR_OVERFLOW);
            assert_true(fx.n_overflow > 0u);
            const unsigned char *b = (const unsigned char *)&s;
            for (size_t i = 0; i < sizeof s; ++i) {
                assert_int_equal(b[i], 0x5A);  /* nothing written */
            }
        }
    }
    /* coincident points: no line (not an overflow) */
    for (int i = 0; i < 10; ++i) {
        g_pts[i].x_mm_q14 = 1000 * LLOC_Q14_ONE;
        g_pts[i].y_mm_q14 = -5 * LLOC_Q14_ONE;
    }
    lloc_fx_segment_t s;
    assert_int_equal(lloc_lines_fx_fit(&fcfg, g_pts, 10, &s, NULL), LLOC_ERR_DEGENERATE);
}

/* A 30 m corridor, 2.4 m wide, seen from one end (361 beams), and from its middle with a full
 * circle of 722 beams (both walls 30 m long within range): no saturation, the same segments as
 * the float build, the walls where they are. */
static void test_overflow_30m_corridor(void **state)
{
    (void)state;
    lloc_lines_cfg_t cfg;
    lloc_lines_cfg_default(&cfg);
    cfg.max_range_m = LLOC_R(65.5);
    static lloc_segment_t fr[64];
    size_t nr = 0;
    lloc_fx_stats_t fx;
    const wall_t end[3] = {{0.3, 1.2, 30.3, 1.2}, {0.3, -1.2, 30.3, -1.2}, {30.3, -1.2, 30.3, 1.2}};
    prv_cast(&g_scan, 361, -PI / 2, PI / 360, end, 3);
    size_t nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
    prv_assert_same(fr, nf, g_seg, nr, "30 m corridor from its end");
    int found = 0;
    for (size_t i = 0; i < nf; ++i) {
        found += fabs((double)fr[i].line.dist_m - 1.2) < 2e-3 ? 1 : 0;
    }
    assert_true(found >= 2);
    const wall_t mid[4] = {{-15.0, 1.2, 15.0, 1.2}, {-15.0, -1.2, 15.0, -1.2}, {15.0, -1.2, 15.0, 1.2}, {-15.0, -1.2, -15.0, 1.2}};
    prv_cast(&g_scan, 722, -PI, 2 * PI / 722, mid, 4);
    nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
    prv_assert_same(fr, nf, g_seg, nr, "30 m corridor from its middle");
    assert_true(nf >= 4u);
}

/* An output beyond its format through the extractor: a 2 cm wall 30 m away at 45 degrees, about 10
 * beams on it, with the largest range noise the configuration takes (1 m): its var rho (some 1e5 m^2)
 * has no Q36.28 value. The set is dropped, counted, and the status says so; the float build keeps
 * it. */
static void test_overflow_reported_by_extractor(void **state)
{
    (void)state;
    lloc_lines_cfg_t cfg;
    lloc_lines_cfg_default(&cfg);
    cfg.sigma_r0_m = LLOC_R(1.0);
    cfg.min_length_m = LLOC_R(0.0);
    cfg.n1 = 8u;
    cfg.min_points = 8u;
    cfg.refine_ends = 0u;
    cfg.max_range_m = LLOC_R(65.0);
    /* 722 beams over 2 degrees: 1.45 mm apart at 30 m */
    const double c = cos(45 * DEG), s = sin(45 * DEG);
    const wall_t w[1] = {{30.0 - 0.01 * c, -0.01 * s, 30.0 + 0.01 * c, 0.01 * s}};
    prv_cast(&g_scan, 722, -1.0 * DEG, 2.0 * DEG / 721, w, 1);
    static lloc_segment_t fr[64];
    size_t nr = 0;
    lloc_fx_stats_t fx;
    const size_t nf = prv_both(&cfg, LLOC_ERR_OVERFLOW, fr, &nr, &fx);
    assert_true(fx.n_overflow > 0u);
    assert_int_equal(nf, 0);
    assert_true(nr >= 1u);
    printf("2 cm wall at 30 m, sigma_r 1 m: float var rho %.3g m^2 (Q36.28 ends at 3.4e4 m^2); fixed: %s\n",
           (double)g_seg[0].line.cov.bb, lloc_status_str(LLOC_ERR_OVERFLOW));
}

/* ---- agreement on synthetic scans ---------------------------------------------------------- */

static void test_rooms_match_float(void **state)
{
    (void)state;
    static lloc_segment_t fr[64];
    size_t nr = 0;
    lloc_fx_stats_t fx;
    const wall_t room[4] = {{-2.0, -1.5, 4.0, -1.5}, {4.0, -1.5, 4.0, 2.5}, {4.0, 2.5, -2.0, 2.5}, {-2.0, 2.5, -2.0, -1.5}};
    for (int algo = 0; algo < 2; ++algo) {
        for (int dyn = 0; dyn < 2; ++dyn) {
            for (int fit = 0; fit < 2; ++fit) {
                if ((dyn != 0 && LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD == 0) || (fit != 0 && LLOC_CFG_FX_LINES_SLOPE_FIT == 0)) {
                    continue;  /* not in this build: test_config_and_bad_input checks the refusal */
                }
                for (int turn = 0; turn < 3; ++turn) {
                    const double ang = turn * 0.5236 - 0.3;
                    wall_t w[4];
                    for (int k = 0; k < 4; ++k) {
                        w[k].x1 = cos(ang) * room[k].x1 - sin(ang) * room[k].y1;
                        w[k].y1 = sin(ang) * room[k].x1 + cos(ang) * room[k].y1;
                        w[k].x2 = cos(ang) * room[k].x2 - sin(ang) * room[k].y2;
                        w[k].y2 = sin(ang) * room[k].x2 + cos(ang) * room[k].y2;
                    }
                    prv_cast(&g_scan, 361, -PI / 2, PI / 360, w, 4);
                    lloc_lines_cfg_t cfg;
                    lloc_lines_cfg_default(&cfg);
                    cfg.algorithm = (uint8_t)algo;
                    cfg.dynamic_threshold = (uint8_t)(dyn && algo == 0);
                    cfg.fit = (uint8_t)fit;
                    const size_t nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
                    prv_assert_same(fr, nf, g_seg, nr, "room");
                    assert_true(nf >= 2u);
                }
            }
        }
    }
}

/* The de-skew (lloc_lines_fx_extract_moving) against the float build's lloc_lines_extract_moving:
 * rooms seen by a sensor moving at random velocities and turn rates, the default timing of an LMS
 * 2xx (2 interlaced sweeps of 1/75 s, 180 of 360 deg); a sensor at rest gives the static result bit
 * for bit; a motion beyond the bounds is refused; and the de-skew does move the points. */
static lloc_lines_fx_motion_t prv_motion(const lloc_lines_cfg_t *cfg, double vx, double vy, double w)
{
    lloc_lines_fx_motion_t m;
    m.vx_mm_s_q16 = (int64_t)llround(vx * 1000.0 * 65536.0);
    m.vy_mm_s_q16 = (int64_t)llround(vy * 1000.0 * 65536.0);
    m.w_rad_s_q30 = (int64_t)llround(w * 1073741824.0);
    m.n_sweeps = cfg->n_sweeps;
    m.sweep_s_q32 = (int64_t)llround((double)cfg->sweep_s * 4294967296.0);
    m.fov_share_q30 = (lloc_q2_30_t)llround((double)cfg->fov_share * 1073741824.0);
    return m;
}

static void test_deskew_matches_float(void **state)
{
    (void)state;
    static lloc_segment_t fr[64];
    static lloc_fx_segment_t still[64];
    const wall_t room[4] = {{-2.0, -1.5, 4.0, -1.5}, {4.0, -1.5, 4.0, 2.5}, {4.0, 2.5, -2.0, 2.5}, {-2.0, 2.5, -2.0, -1.5}};
    lloc_lines_cfg_t cfg;
    lloc_lines_cfg_default(&cfg);
    assert_int_equal(cfg.deskew, 1u);
    lloc_lines_fx_cfg_t fcfg;
    assert_int_equal(lloc_lines_fx_cfg_from_real(&cfg, &fcfg), LLOC_OK);
#if !LLOC_CFG_FX_LINES_DESKEW
    /* a build without the de-skew: a moving sensor is refused, one at rest is the static result;
     * the localizer's configuration refuses lines.deskew 1 by name, and takes lines.deskew 0 */
    prv_cast(&g_scan, 361, -PI / 2, PI / 360, room, 4);
    assert_int_equal(lloc_fx_scan_from_real(&g_scan, &g_fscan), LLOC_OK);
    const lloc_lines_fx_motion_t moving = prv_motion(&cfg, 0.5, 0.0, 0.5);
    const lloc_lines_fx_motion_t at_rest = prv_motion(&cfg, 0.0, 0.0, 0.0);
    size_t nm = 0;
    size_t nst = 0;
    assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &moving, &g_fwork, g_fseg, 64, &nm, NULL, NULL),
                     LLOC_ERR_RANGE);
    assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &at_rest, &g_fwork, g_fseg, 64, &nm, NULL, NULL),
                     LLOC_OK);
    assert_int_equal(lloc_lines_fx_extract(&fcfg, &g_fscan, &g_fwork, still, 64, &nst, NULL, NULL), LLOC_OK);
    assert_int_equal(nm, nst);
    assert_true(nm >= 2u);  /* the walls in the 180 deg view */
    assert_memory_equal(g_fseg, still, nm * sizeof g_fseg[0]);
    static lloc_config_t lc;
    static lloc_loc_fx_cfg_t lfx;
    lloc_config_default(&lc);
    const char *bad = NULL;
    assert_int_equal(lloc_loc_fx_cfg_from_real(&lc, &lfx, &bad), LLOC_ERR_RANGE);
    assert_non_null(bad);
    assert_string_equal(bad, "lines.deskew");
    lc.lines.deskew = 0u;
    assert_int_equal(lloc_loc_fx_cfg_from_real(&lc, &lfx, &bad), LLOC_OK);
    (void)fr;
#else
    uint32_t rng = 16u;
    int same = 0;
    int runs = 0;
    double psi_max = 0.0;
    double rho_max = 0.0;
    double moved_max = 0.0;
    for (int k = 0; k < 200; ++k) {
        rng = rng * 1664525u + 1013904223u;
        const double ang = (double)(rng >> 8) / 16777216.0 * 2.0 * PI;
        wall_t w[4];
        for (int j = 0; j < 4; ++j) {
            w[j].x1 = cos(ang) * room[j].x1 - sin(ang) * room[j].y1;
            w[j].y1 = sin(ang) * room[j].x1 + cos(ang) * room[j].y1;
            w[j].x2 = cos(ang) * room[j].x2 - sin(ang) * room[j].y2;
            w[j].y2 = sin(ang) * room[j].x2 + cos(ang) * room[j].y2;
        }
        prv_cast(&g_scan, 361, -PI / 2, PI / 360, w, 4);
        rng = rng * 1664525u + 1013904223u;
        const double vx = ((double)(rng >> 8) / 16777216.0 - 0.3) * 2.0;   /* -0.6 .. 1.4 m/s */
        rng = rng * 1664525u + 1013904223u;
        const double vy = ((double)(rng >> 8) / 16777216.0 - 0.5) * 0.4;
        rng = rng * 1664525u + 1013904223u;
        const double wr = ((double)(rng >> 8) / 16777216.0 - 0.5) * 3.0;   /* +-1.5 rad/s */
        const lloc_lines_twist_t tw = {(lloc_real_t)vx, (lloc_real_t)vy, (lloc_real_t)wr};
        const lloc_lines_fx_motion_t m = prv_motion(&cfg, vx, vy, wr);
        assert_int_equal(lloc_fx_scan_from_real(&g_scan, &g_fscan), LLOC_OK);
        size_t nf = 0;
        size_t ns = 0;
        size_t nr = 0;
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &m, &g_fwork, g_fseg, 64, &nf, NULL, &fx), LLOC_OK);
        assert_int_equal(lloc_fx_stats_status(&fx), LLOC_OK);
        assert_int_equal(lloc_lines_fx_extract(&fcfg, &g_fscan, &g_fwork, still, 64, &ns, NULL, NULL), LLOC_OK);
        lloc_lines_work_init(&g_work);
        assert_int_equal(lloc_lines_extract_moving(&cfg, &g_scan, &tw, &g_work, g_seg, 64, &nr, NULL), LLOC_OK);
        runs++;
        for (size_t i = 0; nf == ns && i < nf; ++i) {
            if (g_fseg[i].first_beam == still[i].first_beam && g_fseg[i].last_beam == still[i].last_beam) {
                moved_max = fmax(moved_max, fabs((double)(g_fseg[i].rho_mm_q14 - still[i].rho_mm_q14)) / 16384.0);
            }
        }
        bool eq = nf == nr;
        for (size_t i = 0; eq && i < nf; ++i) {
            lloc_fx_segment_to_real(&g_fseg[i], &fr[i]);
            eq = fr[i].first_beam == g_seg[i].first_beam && fr[i].last_beam == g_seg[i].last_beam;
        }
        if (!eq) {
            continue;
        }
        same++;
        for (size_t i = 0; i < nf; ++i) {
            psi_max = fmax(psi_max, fabs(prv_wrap((double)fr[i].line.angle_rad - (double)g_seg[i].line.angle_rad)));
            rho_max = fmax(rho_max, fabs((double)fr[i].line.dist_m - (double)g_seg[i].line.dist_m));
        }
    }
    printf("  de-skew: %d/%d rooms the same segments as the float build, psi %.2e deg, rho %.2e mm; "
           "the de-skew moved rho by up to %.1f mm\n", same, runs, psi_max / DEG, rho_max * 1e3, moved_max);
    assert_true(same >= runs - 2);
    assert_true(psi_max < TOL_PSI_RAD && rho_max < TOL_RHO_M);
    assert_true(moved_max > 5.0);  /* the de-skew is not a no-op at these speeds */
    /* at rest: lloc_lines_fx_extract bit for bit */
    const lloc_lines_fx_motion_t rest = prv_motion(&cfg, 0.0, 0.0, 0.0);
    size_t n1 = 0;
    size_t n2 = 0;
    assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &rest, &g_fwork, g_fseg, 64, &n1, NULL, NULL), LLOC_OK);
    assert_int_equal(lloc_lines_fx_extract(&fcfg, &g_fscan, &g_fwork, still, 64, &n2, NULL, NULL), LLOC_OK);
    assert_int_equal(n1, n2);
    assert_memory_equal(g_fseg, still, n1 * sizeof g_fseg[0]);
    /* beyond the bounds: refused */
    lloc_lines_fx_motion_t bad = prv_motion(&cfg, 30.0, 0.0, 0.0);
    assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &bad, &g_fwork, g_fseg, 64, &n1, NULL, NULL),
                     LLOC_ERR_RANGE);
    bad = prv_motion(&cfg, 1.0, 0.0, 0.1);
    bad.n_sweeps = 0u;
    assert_int_equal(lloc_lines_fx_extract_moving(&fcfg, &g_fscan, &bad, &g_fwork, g_fseg, 64, &n1, NULL, NULL),
                     LLOC_ERR_RANGE);
#endif
}

/* ---- an excerpt of the MIT CSAIL log ------------------------------------------------------- */

static void test_csail_excerpt_matches_float(void **state)
{
    (void)state;
    const char *dir = getenv("LINELOC_DATA_DIR");
    char path[512];
    snprintf(path, sizeof path, "%s/mit_csail/mit-csail.clf", dir != NULL ? dir : "../shared/data");
    FILE *probe = fopen(path, "r");
    if (probe == NULL) {
        printf("no %s (../shared/data/README.md): skipped\n", path);
        skip();
    }
    fclose(probe);
    size_t n = 0;
    g_csail = lloc_tool_clf_load(path, &n);
    const lloc_scan_t *scans = g_csail;
    assert_non_null(scans);
    assert_int_equal(n, 1988);
    static lloc_segment_t fr[64];
    /* the default, the dynamic threshold, the paper's dynamic threshold (its threshold is one of the
     * group's own distances: the <= of the inlier test decides), split-and-merge */
    for (int c = 0; c < 4; ++c) {
        lloc_lines_cfg_t cfg;
        lloc_lines_cfg_default(&cfg);
        cfg.dynamic_threshold = (uint8_t)(c == 1 || c == 2);
        if (cfg.dynamic_threshold != 0u && LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD == 0) {
            continue;  /* not in this build */
        }
        if (c == 2) {
            cfg.dyn_scale = LLOC_R(1.0);
            cfg.dist_thresh_min_m = LLOC_R(0.0);
        }
        cfg.algorithm = c == 3 ? LLOC_LINES_ALGO_SPLIT_MERGE : LLOC_LINES_ALGO_LSQ;
        size_t same = 0;
        size_t used = 0;
        double psi_max = 0.0;
        double rho_max = 0.0;
        for (size_t k = 0; k < CSAIL_SCANS && k * 6u < n; ++k) {
            g_scan = scans[k * 6u];
            size_t nr = 0;
            lloc_fx_stats_t fx;
            const size_t nf = prv_both(&cfg, LLOC_OK, fr, &nr, &fx);
            used++;
            bool eq = nf == nr;
            for (size_t i = 0; eq && i < nf; ++i) {
                eq = fr[i].first_beam == g_seg[i].first_beam && fr[i].last_beam == g_seg[i].last_beam &&
                     fr[i].n_points == g_seg[i].n_points;
            }
            if (!eq) {
                continue;
            }
            same++;
            for (size_t i = 0; i < nf; ++i) {
                psi_max = fmax(psi_max, fabs(prv_wrap((double)fr[i].line.angle_rad - (double)g_seg[i].line.angle_rad)));
                rho_max = fmax(rho_max, fabs((double)fr[i].line.dist_m - (double)g_seg[i].line.dist_m));
            }
        }
        printf("CSAIL excerpt, configuration %d: %zu/%zu scans with the same segments as the float build, "
               "psi max %.2e deg, rho max %.3f mm\n", c, same, used, psi_max / DEG, rho_max * 1e3);
        assert_true((double)same >= CSAIL_SAME_MIN * (double)used);
        assert_true(psi_max <= TOL_PSI_RAD);
        assert_true(rho_max <= TOL_RHO_M);
    }
}

/* ---- configuration and bad input ---------------------------------------------------------- */

static void test_config_and_bad_input(void **state)
{
    (void)state;
    lloc_lines_cfg_t rc;
    lloc_lines_cfg_default(&rc);
    lloc_lines_fx_cfg_t a;
    lloc_lines_fx_cfg_t b;
    lloc_lines_fx_cfg_default(&a);
    assert_int_equal(lloc_lines_fx_cfg_from_real(&rc, &b), LLOC_OK);
    assert_memory_equal(&a, &b, sizeof a);  /* the defaults are the same numbers */
    assert_int_equal(lloc_lines_fx_cfg_validate(&a, NULL), LLOC_OK);
    assert_int_equal(lloc_lines_fx_cfg_validate(NULL, NULL), LLOC_ERR_ARG);
    const char *bad = NULL;
    b = a;
    b.n2 = b.n1 + 1u;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.n2_frac");
    b = a;
    b.max_range_mm_q14 = b.min_range_mm_q14;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.max_range_m");
    b = a;
    b.dyn_scale_q16 = 11u << 16;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.dyn_scale");
    /* the features a build may leave out (LLOC_CFG_FX_LINES_*: the _sz build leaves them out as the
     * F103 does) are refused with their parameter's name, and accepted where built */
    b = a;
    b.fit = LLOC_LINES_FIT_SLOPE;
    bad = NULL;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad), LLOC_CFG_FX_LINES_SLOPE_FIT != 0 ? LLOC_OK : LLOC_ERR_RANGE);
    assert_string_equal(bad != NULL ? bad : "", LLOC_CFG_FX_LINES_SLOPE_FIT != 0 ? "" : "lines.fit");
    b = a;
    b.dynamic_threshold = 1u;
    bad = NULL;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad),
                     LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD != 0 ? LLOC_OK : LLOC_ERR_RANGE);
    assert_string_equal(bad != NULL ? bad : "", LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD != 0 ? "" : "lines.dynamic_threshold");
    rc.fit = LLOC_LINES_FIT_SLOPE;  /* the conversion refuses it too (it validates its result) */
    assert_int_equal(lloc_lines_fx_cfg_from_real(&rc, &b), LLOC_CFG_FX_LINES_SLOPE_FIT != 0 ? LLOC_OK : LLOC_ERR_RANGE);
    lloc_lines_cfg_default(&rc);
    b = a;
    b.sigma_phi_rad_q30 = -1;
    assert_int_equal(lloc_lines_fx_cfg_validate(&b, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "lines.sigma_phi_rad");
    rc.n1 = 2u;
    assert_int_equal(lloc_lines_fx_cfg_from_real(&rc, &b), LLOC_ERR_RANGE);
    lloc_lines_cfg_default(&rc);
    rc.max_range_m = LLOC_R(1000.0);  /* beyond the scan type's ranges: the same as 65.535 m */
    assert_int_equal(lloc_lines_fx_cfg_from_real(&rc, &b), LLOC_OK);
    assert_int_equal(b.max_range_mm_q14, 65535 * LLOC_Q14_ONE);

    /* bad scans */
    const wall_t w[1] = {{1.0, -2.0, 1.0, 2.0}};
    prv_cast(&g_scan, 361, -PI / 2, PI / 360, w, 1);
    assert_int_equal(lloc_fx_scan_from_real(&g_scan, &g_fscan), LLOC_OK);
    size_t n = 7;
    lloc_lines_stats_t st;
    assert_int_equal(lloc_lines_fx_extract(NULL, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_ARG);
    assert_int_equal(n, 0);
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, NULL, 64, &n, &st, NULL), LLOC_ERR_ARG);
    b = a;
    b.n1 = 1u;
    assert_int_equal(lloc_lines_fx_extract(&b, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_RANGE);
    g_fscan.increment_turn_q48 = 0;
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_ARG);
    g_fscan.increment_turn_q48 = LLOC_Q48_TURN / 300;  /* 361 beams over 1.2 turns */
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_ARG);
    g_fscan.increment_turn_q48 = LLOC_Q48_TURN / 720;
    g_fscan.n_beams = 0u;
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_ARG);
    g_fscan.n_beams = 361u;
    memset(g_fscan.status, LLOC_BEAM_NO_RETURN, sizeof g_fscan.status);
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, g_fseg, 64, &n, &st, NULL), LLOC_ERR_DEGENERATE);
    assert_int_equal(st.n_invalid, 361);
    /* a full output: the first cap kept, the rest counted, nothing written past cap */
    const wall_t room[4] = {{-2.0, -1.5, 4.0, -1.5}, {4.0, -1.5, 4.0, 2.5}, {4.0, 2.5, -2.0, 2.5}, {-2.0, 2.5, -2.0, -1.5}};
    prv_cast(&g_scan, 361, -PI / 2, PI / 360, room, 4);
    assert_int_equal(lloc_fx_scan_from_real(&g_scan, &g_fscan), LLOC_OK);
    memset(g_fseg, 0x3C, sizeof g_fseg);
    assert_int_equal(lloc_lines_fx_extract(&a, &g_fscan, &g_fwork, g_fseg, 1, &n, &st, NULL), LLOC_ERR_FULL);
    assert_int_equal(n, 1);
    assert_true(st.n_full >= 1u);
    const unsigned char *p = (const unsigned char *)&g_fseg[1];
    for (size_t i = 0; i < sizeof g_fseg[1]; ++i) {
        assert_int_equal(p[i], 0x3C);
    }
    /* the fit's arguments */
    lloc_fx_segment_t s;
    assert_int_equal(lloc_lines_fx_fit(&a, g_pts, 1, &s, NULL), LLOC_ERR_ARG);
    g_pts[0].x_mm_q14 = 65536 * LLOC_Q14_ONE;
    g_pts[1].x_mm_q14 = 0;
    assert_int_equal(lloc_lines_fx_fit(&a, g_pts, 2, &s, NULL), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_overflow_8m_wall_grazing),
        cmocka_unit_test(test_overflow_1mm_wall),
        cmocka_unit_test(test_overflow_30m_corridor),
        cmocka_unit_test(test_overflow_reported_by_extractor),
        cmocka_unit_test(test_rooms_match_float),
        cmocka_unit_test(test_deskew_matches_float),
        cmocka_unit_test(test_csail_excerpt_matches_float),
        cmocka_unit_test(test_config_and_bad_input),
    };
    const int rc = cmocka_run_group_tests(tests, NULL, NULL);
    free(g_csail);
    return rc;
}
