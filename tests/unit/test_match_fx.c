/* The fixed-point matcher (match_fx.h) against the float build's lloc_match_run on the same inputs:
 * synthetic worlds (the 6 m x 4 m room, a room with a doubled partition, a 30 m corridor, the room
 * near the +-131 m edge of the fixed world) with random pose errors and clutter, and segments of
 * the MIT CSAIL scans from both extractors against a map built from an earlier scan (read from
 * ../shared/data at test time; skipped when absent). "The same decisions": the same status, the
 * same pairs and the same counters of lloc_match_stats_t. Then the fixtures of test_match.c
 * (ambiguity, one-to-one, rho ~ 0, the wrap at pi), the exactness of the Mahalanobis gate, the
 * world's edges, abnormal covariances (overflow counted) and bad input. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/fixed_real.h"
#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"
#include "lineloc/map.h"
#include "lineloc/map_fx.h"
#include "lineloc/map_fx_real.h"
#include "lineloc/match.h"
#include "lineloc/match_fx.h"

/* the CARMEN reader of the host tools (tools/common/clf.c), compiled into this test */
#include "../../tools/common/clf.c"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)

/* fixed vs float records of the same pair (the float build's own error dominates) */
#define TOL_DPSI_RAD 5.0e-6
#define TOL_DRHO_M 2.0e-5          /* plus 1e-6 of the pose's distance from the origin */
#define TOL_O_M 1.0e-4             /* overlap rates: differences of sums of float roots */
/* sqrt(mahal2) and sqrt(cost): the whitened innovation's length, in sigmas; the float build's
 * innovation carries its coordinates' rounding (7.6e-6 m at 125 m), hence the reach term */
#define TOL_SQRT_M2 1.0e-3         /* plus 2e-5 per metre of the pose's distance from the origin
                                      and 1e-4 of sqrt(mahal2) itself (float's relative error) */
#define SAME_MIN 0.999             /* issue 16: the same decisions in >= 99.9 % of the runs */
#define ROOM_TRIALS 1500
#define CSAIL_SCANS 300            /* scans 0, 6, 12, ... each a map for the next two */

typedef struct {
    size_t runs;
    size_t same;
    double dpsi, drho, o, m2;      /* the largest record differences among equal pairs */
    size_t pairs, fail_psi, fail_rho, fail_overlap, fail_mahal, ambiguous, lost;  /* what was decided */
} tally_t;

static lloc_scan_t *g_csail;
static lloc_map_t g_map;
static lloc_fx_map_t g_fmap;
static lloc_lines_work_t g_work;
static lloc_lines_fx_work_t g_fwork;
static lloc_fx_scan_t g_fscan;

/* ---- synthetic geometry (double; test_match.c's) ------------------------------------------ */

static void prv_ref_line(double x1, double y1, double x2, double y2, double *psi, double *rho)
{
    const double len = hypot(x2 - x1, y2 - y1);
    double nx = -(y2 - y1) / len, ny = (x2 - x1) / len;
    double d = nx * x1 + ny * y1;
    if (d < 0) {
        nx = -nx;
        ny = -ny;
        d = -d;
    }
    *psi = atan2(ny, nx);
    *rho = d;
}

static lloc_segment_t prv_local(double x1, double y1, double x2, double y2, double sigma)
{
    lloc_segment_t s;
    memset(&s, 0, sizeof s);
    s.p1.x_m = (lloc_real_t)x1;
    s.p1.y_m = (lloc_real_t)y1;
    s.p2.x_m = (lloc_real_t)x2;
    s.p2.y_m = (lloc_real_t)y2;
    double psi, rho;
    prv_ref_line(x1, y1, x2, y2, &psi, &rho);
    s.line.angle_rad = (lloc_real_t)psi;
    s.line.dist_m = (lloc_real_t)rho;
    const double len = hypot(x2 - x1, y2 - y1);
    const double mx = 0.5 * (x1 + x2), my = 0.5 * (y1 + y2);
    const double k = -sin(psi) * mx + cos(psi) * my;
    const double va = 2 * sigma * sigma / (len * len);
    s.line.cov.aa = (lloc_real_t)va;
    s.line.cov.ab = (lloc_real_t)(k * va);
    s.line.cov.bb = (lloc_real_t)(0.5 * sigma * sigma + k * k * va);
    s.n_points = 40;
    return s;
}

static void prv_to_robot(const double pose[3], double xw, double yw, double *xr, double *yr)
{
    const double c = cos(pose[2]), s = sin(pose[2]);
    *xr = c * (xw - pose[0]) + s * (yw - pose[1]);
    *yr = -s * (xw - pose[0]) + c * (yw - pose[1]);
}

static void prv_maps_from(const double (*walls)[4], int n, double sigma)
{
    lloc_map_init(&g_map);
    for (int w = 0; w < n; ++w) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = (lloc_real_t)walls[w][0];
        s.p1.y_m = (lloc_real_t)walls[w][1];
        s.p2.x_m = (lloc_real_t)walls[w][2];
        s.p2.y_m = (lloc_real_t)walls[w][3];
        size_t added = 0;
        assert_int_equal(lloc_map_load(&g_map, &s, 1, (lloc_real_t)sigma, &added), LLOC_OK);
    }
    assert_int_equal(lloc_map_fx_from_real(&g_map, &g_fmap, NULL), LLOC_OK);
}

/* Local segments of the walls seen from the true pose (test_match.c's prv_scan_room for any walls):
 * 180 deg field of view, ends cut by up to 30 %, pieces under 0.5 m dropped, end points off by
 * N(0, sigma) along the normal, random end-point order; then up to two clutter segments (people,
 * furniture: 0.3-1 m long, anywhere within 6 m in front). */
static size_t prv_scan(lloc_rng_t *rng, const double (*walls)[4], int nw, const double pose[3], double sigma,
                       lloc_segment_t *out, size_t cap)
{
    size_t n = 0;
    for (int w = 0; w < nw && n < cap; ++w) {
        double x1, y1, x2, y2;
        prv_to_robot(pose, walls[w][0], walls[w][1], &x1, &y1);
        prv_to_robot(pose, walls[w][2], walls[w][3], &x2, &y2);
        const double xmin = 0.05;
        if ((x1 < xmin && x2 < xmin) || hypot(x1, y1) > 30.0 || hypot(x2, y2) > 30.0) {
            continue;
        }
        if (x1 < xmin || x2 < xmin) {
            const double t = (xmin - x1) / (x2 - x1);
            const double yc = y1 + t * (y2 - y1);
            if (x1 < xmin) {
                x1 = xmin;
                y1 = yc;
            } else {
                x2 = xmin;
                y2 = yc;
            }
        }
        const double len = hypot(x2 - x1, y2 - y1);
        const double c1 = lloc_rng_range(rng, 0.0, 0.3), c2 = lloc_rng_range(rng, 0.0, 0.3);
        if ((1.0 - c1 - c2) * len < 0.5) {
            continue;
        }
        const double ux = (x2 - x1) / len, uy = (y2 - y1) / len;
        const double e1 = sigma * lloc_rng_normal(rng), e2 = sigma * lloc_rng_normal(rng);
        const double a1x = x1 + c1 * len * ux - uy * e1, a1y = y1 + c1 * len * uy + ux * e1;
        const double a2x = x2 - c2 * len * ux - uy * e2, a2y = y2 - c2 * len * uy + ux * e2;
        out[n++] = lloc_rng_uniform(rng) < 0.5 ? prv_local(a1x, a1y, a2x, a2y, sigma)
                                               : prv_local(a2x, a2y, a1x, a1y, sigma);
    }
    const int clutter = (int)(lloc_rng_uniform(rng) * 3.0);
    for (int c = 0; c < clutter && n < cap; ++c) {
        const double cx = lloc_rng_range(rng, 0.5, 6.0), cy = lloc_rng_range(rng, -4.0, 4.0);
        const double a = lloc_rng_range(rng, -PI, PI), l = lloc_rng_range(rng, 0.3, 1.0);
        out[n++] = prv_local(cx, cy, cx + l * cos(a), cy + l * sin(a), sigma);
    }
    return n;
}

/* ---- the comparison ----------------------------------------------------------------------- */

static bool prv_stats_equal(const lloc_match_stats_t *a, const lloc_match_stats_t *b)
{
    return a->n_local == b->n_local && a->n_map == b->n_map && a->n_pairs == b->n_pairs &&
           a->local_invalid == b->local_invalid && a->no_candidate == b->no_candidate &&
           a->ambiguous == b->ambiguous && a->lost_one_to_one == b->lost_one_to_one &&
           a->dropped_full == b->dropped_full && a->fail_psi == b->fail_psi && a->fail_rho == b->fail_rho &&
           a->fail_overlap == b->fail_overlap && a->fail_mahal == b->fail_mahal;
}

static void prv_print_stats(const char *who, lloc_status_t rc, const lloc_match_stats_t *s, const void *pairs,
                            size_t np, bool fixed)
{
    printf("    %s %s: %zu pairs [", who, lloc_status_str(rc), np);
    for (size_t k = 0; k < np; ++k) {
        const unsigned li = fixed ? ((const lloc_match_fx_pair_t *)pairs)[k].local_idx
                                  : ((const lloc_match_pair_t *)pairs)[k].local_idx;
        const unsigned mi = fixed ? ((const lloc_match_fx_pair_t *)pairs)[k].map_idx
                                  : ((const lloc_match_pair_t *)pairs)[k].map_idx;
        printf(" %u-%u", li, mi);
    }
    printf(" ] psi %u rho %u ovl %u mahal %u amb %u lost %u none %u\n", (unsigned)s->fail_psi,
           (unsigned)s->fail_rho, (unsigned)s->fail_overlap, (unsigned)s->fail_mahal, (unsigned)s->ambiguous,
           (unsigned)s->lost_one_to_one, (unsigned)s->no_candidate);
}

/* The record of an equal pair within the tolerances (the float build's error), maxima tallied */
static void prv_check_record(const lloc_match_pair_t *f, const lloc_match_fx_pair_t *x, const lloc_fx_pose_t *fp,
                             double reach_m, tally_t *t)
{
    lloc_match_pair_t g;
    lloc_match_fx_pair_to_real(x, fp, &g_fmap, &g);
    /* the expected line and the map segment in the robot frame, recomputed from the pose matched at
     * (the fixed pair does not carry them), against the float matcher's record of the same pair */
    assert_true(fabs(remainder((double)g.expected.angle_rad - (double)f->expected.angle_rad, 2.0 * PI)) <= TOL_DPSI_RAD);
    assert_true(fabs((double)g.expected.dist_m - (double)f->expected.dist_m) <= TOL_DRHO_M + 1e-6 * reach_m);
    const double dg = fmax(fmax(fabs((double)g.g1_robot.x_m - (double)f->g1_robot.x_m),
                                fabs((double)g.g1_robot.y_m - (double)f->g1_robot.y_m)),
                           fmax(fabs((double)g.g2_robot.x_m - (double)f->g2_robot.x_m),
                                fabs((double)g.g2_robot.y_m - (double)f->g2_robot.y_m)));
    assert_true(dg <= TOL_O_M + 1e-6 * reach_m);
    lloc_match_pair_t bare;
    lloc_match_fx_pair_to_real(x, NULL, NULL, &bare);  /* without the pose: the same record, no line */
    assert_true(bare.d_rho_m == g.d_rho_m && bare.cost == g.cost && bare.expected.dist_m == 0 &&
                bare.g1_robot.x_m == 0);
    const double dpsi = fabs(remainder((double)g.d_psi_rad - (double)f->d_psi_rad, 2.0 * PI));
    const double drho = fabs((double)g.d_rho_m - (double)f->d_rho_m);
    const double o = fmax(fabs((double)g.o_ab_m - (double)f->o_ab_m), fabs((double)g.o_cd_m - (double)f->o_cd_m));
    assert_true(((double)g.mahal2 < 0.0) == ((double)f->mahal2 < 0.0));  /* S PD in both or neither */
    const double m2 = fabs(sqrt(fmax((double)g.mahal2, 0.0)) - sqrt(fmax((double)f->mahal2, 0.0)));
    const double cost = fabs(sqrt((double)g.cost) - sqrt((double)f->cost));
    t->dpsi = fmax(t->dpsi, dpsi);
    t->drho = fmax(t->drho, drho);
    t->o = fmax(t->o, o);
    t->m2 = fmax(t->m2, fmax(m2, cost));
    assert_true(dpsi <= TOL_DPSI_RAD);
    assert_true(drho <= TOL_DRHO_M + 1e-6 * reach_m);
    assert_true(o <= TOL_O_M + 1e-6 * reach_m);
    const double tol_m2 = TOL_SQRT_M2 + 2e-5 * reach_m + 1e-4 * sqrt(fmax((double)f->mahal2, 0.0));
    if (!(m2 <= tol_m2 && cost <= tol_m2)) {
        printf("  mahal2 float %.9g fixed %.9g, cost float %.9g fixed %.9g\n", (double)f->mahal2, (double)g.mahal2,
               (double)f->cost, (double)g.cost);
    }
    assert_true(m2 <= tol_m2 && cost <= tol_m2);
}

/* Both matchers on one input (g_map / g_fmap); floc: the fixed segments (NULL: loc converted).
 * true when the decisions are the same. */
static bool prv_compare(const lloc_match_cfg_t *cfg, const lloc_pose_t *pose, const lloc_real_t *P,
                        const lloc_segment_t *loc, size_t n, const lloc_fx_segment_t *floc, const char *label,
                        tally_t *t)
{
    static lloc_fx_segment_t conv[64];
    lloc_match_fx_cfg_t fcfg;
    assert_int_equal(lloc_match_fx_cfg_from_real(cfg, &fcfg), LLOC_OK);
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(pose, &fp, NULL), LLOC_OK);
    lloc_q40_24_t fP[9];
    if (P != NULL) {
        assert_int_equal(lloc_fx_cov3_from_real(P, (lloc_q40_24_t(*)[3])fP, NULL), LLOC_OK);
    }
    if (floc == NULL) {
        for (size_t i = 0; i < n; ++i) {
            assert_int_equal(lloc_fx_segment_from_real(&loc[i], &conv[i], NULL), LLOC_OK);
        }
        floc = conv;
    }
    lloc_match_pair_t fr[16];
    lloc_match_fx_pair_t xr[16];
    size_t nf = 0, nx = 0;
    lloc_match_stats_t sf, sx;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    const lloc_status_t rf = lloc_match_run(cfg, &g_map, NULL, pose, P, loc, n, fr, 16, &nf, &sf);
    const lloc_status_t rx = lloc_match_fx_run(&fcfg, &g_fmap, NULL, &fp, P != NULL ? fP : NULL, floc, n, xr, 16,
                                               &nx, &sx, &fx);
    assert_int_equal(fx.n_overflow, 0);  /* normal input: no saturation */
    t->runs++;
    bool same = rf == rx && nf == nx && prv_stats_equal(&sf, &sx);
    for (size_t k = 0; same && k < nf; ++k) {
        same = fr[k].local_idx == xr[k].local_idx && fr[k].map_idx == xr[k].map_idx;
    }
    if (!same) {
        printf("  differs: %s (pose %.3f %.3f %.4f)\n", label, (double)pose->x_m, (double)pose->y_m,
               (double)pose->theta_rad);
        prv_print_stats("float", rf, &sf, fr, nf, false);
        prv_print_stats("fixed", rx, &sx, xr, nx, true);
        return false;
    }
    t->same++;
    t->pairs += nf;
    t->fail_psi += sf.fail_psi;
    t->fail_rho += sf.fail_rho;
    t->fail_overlap += sf.fail_overlap;
    t->fail_mahal += sf.fail_mahal;
    t->ambiguous += sf.ambiguous;
    t->lost += sf.lost_one_to_one;
    const double reach = hypot((double)pose->x_m, (double)pose->y_m);
    for (size_t k = 0; k < nf; ++k) {
        prv_check_record(&fr[k], &xr[k], &fp, reach, t);
    }
    return true;
}

static void prv_report(const char *what, const tally_t *t)
{
    printf("%s: the same decisions in %zu / %zu runs (%.3f %%); equal pairs' records: d_psi %.2e rad, "
           "d_rho %.2e m, O %.2e m, sqrt(mahal2), sqrt(cost) %.2e\n",
           what, t->same, t->runs, 100.0 * (double)t->same / (double)(t->runs > 0 ? t->runs : 1), t->dpsi, t->drho,
           t->o, t->m2);
    printf("    decided alike: %zu pairs; trials failing T_psi %zu, T_rho %zu, overlap %zu, chi2 %zu; "
           "ambiguous %zu, lost one-to-one %zu\n", t->pairs, t->fail_psi, t->fail_rho, t->fail_overlap,
           t->fail_mahal, t->ambiguous, t->lost);
    assert_true((double)t->same >= SAME_MIN * (double)t->runs);
}

/* ---- synthetic worlds ---------------------------------------------------------------------- */

static const double prv_room[4][4] = {{0.0, 0.0, 6.0, 0.0}, {6.0, 0.0, 6.0, 4.0}, {6.0, 4.0, 0.0, 4.0},
                                      {0.0, 4.0, 0.0, 0.0}};
/* 8 m x 6 m with a partition 10 cm thick from the south wall (both faces), a door in it */
static const double prv_partition[7][4] = {{0.0, 0.0, 8.0, 0.0}, {8.0, 0.0, 8.0, 6.0}, {8.0, 6.0, 0.0, 6.0},
                                           {0.0, 6.0, 0.0, 0.0}, {3.95, 0.0, 3.95, 3.0}, {4.05, 3.0, 4.05, 0.0},
                                           {4.0, 4.0, 4.0, 6.0}};
/* a corridor 30 m x 2.4 m */
static const double prv_corridor[4][4] = {{0.0, 0.0, 30.0, 0.0}, {30.0, 0.0, 30.0, 2.4}, {30.0, 2.4, 0.0, 2.4},
                                          {0.0, 2.4, 0.0, 0.0}};

typedef struct {
    const char *name;
    const double (*walls)[4];
    int n;
    double x0, y0, w, h;  /* where the robot may stand (world) */
    double ox, oy;        /* the world shifted by this (the room near the fixed world's edge) */
} world_t;

static void prv_world_trials(const world_t *wd, int cfg_kind, uint64_t seed, tally_t *t)
{
    double walls[8][4];
    for (int w = 0; w < wd->n; ++w) {
        walls[w][0] = wd->walls[w][0] + wd->ox;
        walls[w][1] = wd->walls[w][1] + wd->oy;
        walls[w][2] = wd->walls[w][2] + wd->ox;
        walls[w][3] = wd->walls[w][3] + wd->oy;
    }
    prv_maps_from((const double(*)[4])walls, wd->n, 0.01);
    lloc_match_cfg_t cfg;
    lloc_match_cfg_default(&cfg);
    cfg.use_mahalanobis = (uint8_t)(cfg_kind >= 2);
    /* configuration 3: P 25 times too small for the pose errors, so that the gate rejects often */
    const double p_scale = cfg_kind == 3 ? 1.0 / 25.0 : 1.0;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    const double max_pos = 0.20, max_head = 10.0 * DEG;
    for (int k = 0; k < ROOM_TRIALS; ++k) {
        const double truth[3] = {wd->ox + wd->x0 + lloc_rng_range(&rng, 0.0, wd->w),
                                 wd->oy + wd->y0 + lloc_rng_range(&rng, 0.0, wd->h), lloc_rng_range(&rng, -PI, PI)};
        lloc_segment_t loc[12];
        const size_t n = prv_scan(&rng, (const double(*)[4])walls, wd->n, truth, 0.005, loc, 12);
        const double dir = lloc_rng_range(&rng, -PI, PI), er = max_pos * sqrt(lloc_rng_uniform(&rng));
        const lloc_pose_t est = {(lloc_real_t)(truth[0] + er * cos(dir)), (lloc_real_t)(truth[1] + er * sin(dir)),
                                 (lloc_real_t)remainder(truth[2] + lloc_rng_range(&rng, -max_head, max_head), 2.0 * PI)};
        lloc_real_t P[9] = {0};
        P[0] = P[4] = (lloc_real_t)(p_scale * max_pos * max_pos / 3.0);
        P[1] = P[3] = (lloc_real_t)(p_scale * 0.2 * max_pos * max_pos / 3.0);
        P[8] = (lloc_real_t)(p_scale * max_head * max_head / 3.0);
        char label[96];
        snprintf(label, sizeof label, "%s, configuration %d, trial %d", wd->name, cfg_kind, k);
        (void)prv_compare(&cfg, &est, cfg_kind == 0 ? NULL : P, loc, n, NULL, label, t);
    }
}

static void test_worlds_random_pose_errors(void **state)
{
    (void)state;
    const world_t worlds[4] = {
        {"room 6 x 4 m", prv_room, 4, 0.8, 0.8, 4.4, 2.4, 0.0, 0.0},
        {"room with a partition", prv_partition, 7, 0.6, 0.6, 6.8, 4.8, 0.0, 0.0},
        {"corridor 30 m", prv_corridor, 4, 0.5, 0.6, 29.0, 1.2, 0.0, 0.0},
        {"room at (120 m, -125 m)", prv_room, 4, 0.8, 0.8, 4.4, 2.4, 120.0, -125.0},
    };
    /* 0: the paper's tests, no P; 1: with P (the extent test); 2: the Mahalanobis gate with P;
     * 3: the gate with a P too small (many trials near and beyond the gate) */
    for (int c = 0; c < 4; ++c) {
        tally_t t;
        memset(&t, 0, sizeof t);
        for (int w = 0; w < 4; ++w) {
            prv_world_trials(&worlds[w], c, 100u + (uint64_t)(10 * c + w), &t);
        }
        char what[64];
        snprintf(what, sizeof what, "synthetic worlds, configuration %d", c);
        prv_report(what, &t);
    }
}

/* ---- the CSAIL scans ---------------------------------------------------------------------- */

static size_t prv_extract_float(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan, lloc_segment_t *out)
{
    size_t n = 0;
    lloc_lines_work_init(&g_work);
    const lloc_status_t rc = lloc_lines_extract(cfg, scan, &g_work, out, 64, &n, NULL);
    assert_true(rc == LLOC_OK || rc == LLOC_ERR_DEGENERATE);
    return n;
}

static size_t prv_extract_fixed(const lloc_lines_fx_cfg_t *cfg, const lloc_scan_t *scan, lloc_fx_segment_t *out)
{
    size_t n = 0;
    assert_int_equal(lloc_fx_scan_from_real(scan, &g_fscan), LLOC_OK);
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    const lloc_status_t rc = lloc_lines_fx_extract(cfg, &g_fscan, &g_fwork, out, 64, &n, NULL, &fx);
    assert_true(rc == LLOC_OK || rc == LLOC_ERR_DEGENERATE);
    return n;
}

static void test_csail_scans_both_extractors(void **state)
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
    size_t n_scans = 0;
    g_csail = lloc_tool_clf_load(path, &n_scans);
    assert_non_null(g_csail);
    lloc_lines_cfg_t lcfg;
    lloc_lines_cfg_default(&lcfg);
    lloc_lines_fx_cfg_t lfcfg;
    assert_int_equal(lloc_lines_fx_cfg_from_real(&lcfg, &lfcfg), LLOC_OK);
    static lloc_segment_t mseg[64], lseg[64];
    static lloc_fx_segment_t xseg[64];
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 1988u);
    tally_t same_in[3], own[3];
    memset(same_in, 0, sizeof same_in);
    memset(own, 0, sizeof own);
    size_t extractors_differ = 0;
    for (size_t k = 0; k < CSAIL_SCANS && k * 6u + 2u < n_scans; ++k) {
        /* the map: scan 6k's segments placed at the origin (the paper's first-scan map) */
        const size_t nm = prv_extract_float(&lcfg, &g_csail[k * 6u], mseg);
        const lloc_pose_t origin = {LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
        lloc_map_init(&g_map);
        size_t added = 0;
        const lloc_status_t bs = lloc_map_build_from_scan_segments(&g_map, mseg, nm, &origin, NULL, &added);
        assert_true(bs == LLOC_OK || bs == LLOC_ERR_DEGENERATE || bs == LLOC_ERR_FULL);
        assert_int_equal(lloc_map_fx_from_real(&g_map, &g_fmap, NULL), LLOC_OK);
        for (size_t j = 1; j <= 2; ++j) {
            const lloc_scan_t *scan = &g_csail[k * 6u + j];
            const size_t nl = prv_extract_float(&lcfg, scan, lseg);
            const size_t nx = prv_extract_fixed(&lfcfg, scan, xseg);
            bool ex_same = nl == nx;
            for (size_t i = 0; ex_same && i < nl; ++i) {
                ex_same = lseg[i].first_beam == xseg[i].first_beam && lseg[i].last_beam == xseg[i].last_beam;
            }
            extractors_differ += ex_same ? 0u : 1u;
            /* the estimate of the next scan's pose: the origin off by N(0, 3 cm), N(0, 1.5 deg) */
            const lloc_pose_t est = {(lloc_real_t)(0.03 * lloc_rng_normal(&rng)),
                                     (lloc_real_t)(0.03 * lloc_rng_normal(&rng)),
                                     (lloc_real_t)(1.5 * DEG * lloc_rng_normal(&rng))};
            lloc_real_t P[9] = {0};
            P[0] = P[4] = LLOC_R(0.0025);   /* 5 cm */
            P[8] = (lloc_real_t)(3.0 * DEG * 3.0 * DEG);
            for (int c = 0; c < 3; ++c) {
                lloc_match_cfg_t cfg;
                lloc_match_cfg_default(&cfg);
                cfg.use_mahalanobis = (uint8_t)(c == 2);
                const lloc_real_t *Pc = c == 0 ? NULL : P;
                char label[96];
                snprintf(label, sizeof label, "CSAIL map %zu, scan %zu, configuration %d", k * 6u, k * 6u + j, c);
                /* the float extractor's segments into both matchers */
                (void)prv_compare(&cfg, &est, Pc, lseg, nl, NULL, label, &same_in[c]);
                /* each build's own segments: the float chain against the fixed chain */
                if (ex_same) {
                    (void)prv_compare(&cfg, &est, Pc, lseg, nl, xseg, label, &own[c]);
                }
            }
        }
    }
    printf("CSAIL: %zu scans where the extractors differ (left out of the second comparison)\n", extractors_differ);
    for (int c = 0; c < 3; ++c) {
        char what[96];
        snprintf(what, sizeof what, "CSAIL, configuration %d, the same segments", c);
        prv_report(what, &same_in[c]);
        snprintf(what, sizeof what, "CSAIL, configuration %d, each extractor's own", c);
        prv_report(what, &own[c]);
    }
}

/* ---- test_match.c's fixtures, through both ------------------------------------------------- */

static void test_fixtures_as_float(void **state)
{
    (void)state;
    lloc_match_cfg_t cfg;
    lloc_match_cfg_default(&cfg);
    tally_t t;
    memset(&t, 0, sizeof t);
    const lloc_pose_t origin = {LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    /* two parallel walls 10 cm apart: in between is ambiguous (an exact tie of the costs), 5 mm
     * nearer one still is (ratio 0.67 > 0.5), on the first one it is matched to it */
    const double par[2][4] = {{-2.0, 2.0, 3.0, 2.0}, {-2.0, 2.1, 3.0, 2.1}};
    prv_maps_from(par, 2, 0.01);
    const lloc_segment_t amb[3] = {prv_local(-1.0, 2.05, 2.0, 2.05, 0.01), prv_local(-1.0, 2.045, 2.0, 2.045, 0.01),
                                   prv_local(-1.0, 2.0, 2.0, 2.0, 0.01)};
    for (int i = 0; i < 3; ++i) {
        assert_true(prv_compare(&cfg, &origin, NULL, &amb[i], 1, NULL, "parallel walls", &t));
    }
    lloc_match_cfg_t off = cfg;
    off.ambiguity_ratio = LLOC_R(1.0);
    assert_true(prv_compare(&off, &origin, NULL, &amb[1], 1, NULL, "parallel walls, ratio 1", &t));
    /* one wall seen as two pieces: the better one keeps it (one-to-one), in either order */
    const double two[2][4] = {{-2.0, 2.0, 4.0, 2.0}, {-2.0, 2.25, 4.0, 2.25}};
    prv_maps_from(two, 2, 0.01);
    const lloc_segment_t pieces[2] = {prv_local(-1.5, 2.03, 0.0, 2.03, 0.01), prv_local(1.0, 2.005, 3.0, 2.005, 0.01)};
    const lloc_segment_t rev[2] = {pieces[1], pieces[0]};
    assert_true(prv_compare(&cfg, &origin, NULL, pieces, 2, NULL, "one-to-one", &t));
    assert_true(prv_compare(&cfg, &origin, NULL, rev, 2, NULL, "one-to-one reversed", &t));
    /* a wall through the robot (rho ~ 0, the normal's side flips) and walls at psi = +-pi */
    const double thru[2][4] = {{-3.0, 0.0, 3.0, 0.0}, {-2.0, -3.0, -2.0, 3.0}};
    prv_maps_from(thru, 2, 0.01);
    const lloc_segment_t near0[3] = {prv_local(-1.0, 0.002, 2.0, -0.001, 0.005),
                                     prv_local(2.0, -0.001, -1.0, 0.002, 0.005),
                                     prv_local(-2.003, -1.0, -1.998, 1.5, 0.005)};
    for (int i = 0; i < 3; ++i) {
        assert_true(prv_compare(&cfg, &origin, NULL, &near0[i], 1, NULL, "rho ~ 0 / psi ~ pi", &t));
    }
    const lloc_pose_t turned = {LLOC_R(0.0), LLOC_R(0.0), (lloc_real_t)(PI - 1e-4)};
    const lloc_segment_t behind = prv_local(2.0, -1.0, 2.0, 1.0, 0.005);  /* the wall at x = -2 seen turned */
    assert_true(prv_compare(&cfg, &turned, NULL, &behind, 1, NULL, "wrap at pi", &t));
    printf("fixtures: %zu / %zu the same\n", t.same, t.runs);
}

/* The fixed matcher alone on g_fmap, from real inputs (for the rules pinned one by one) */
static lloc_status_t prv_fx_run(const lloc_match_cfg_t *cfg, const lloc_pose_t *pose, const lloc_real_t *P,
                                const lloc_segment_t *loc, size_t n, lloc_match_fx_pair_t *pr, size_t cap, size_t *np,
                                lloc_match_stats_t *st)
{
    lloc_match_fx_cfg_t fcfg;
    assert_int_equal(lloc_match_fx_cfg_from_real(cfg, &fcfg), LLOC_OK);
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(pose, &fp, NULL), LLOC_OK);
    lloc_q40_24_t fP[9];
    if (P != NULL) {
        assert_int_equal(lloc_fx_cov3_from_real(P, (lloc_q40_24_t(*)[3])fP, NULL), LLOC_OK);
    }
    lloc_fx_segment_t fl[8];
    assert_true(n <= 8u);
    for (size_t i = 0; i < n; ++i) {
        assert_int_equal(lloc_fx_segment_from_real(&loc[i], &fl[i], NULL), LLOC_OK);
    }
    return lloc_match_fx_run(&fcfg, &g_fmap, NULL, &fp, P != NULL ? fP : NULL, fl, n, pr, cap, np, st, NULL);
}

static void test_rules_pinned(void **state)
{
    (void)state;
    lloc_match_cfg_t cfg;
    lloc_match_cfg_default(&cfg);
    lloc_match_fx_pair_t pr[2];
    size_t np = 9;
    lloc_match_stats_t st;
    const lloc_pose_t origin = {LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    /* ambiguity: between two parallel walls 10 cm apart (a tie) and 5 mm nearer one (cost ratio
     * 0.67 > 0.5) no pair; on the first wall, that one; with the ratio at 1 the nearer wins */
    const double par[2][4] = {{-2.0, 2.0, 3.0, 2.0}, {-2.0, 2.1, 3.0, 2.1}};
    prv_maps_from(par, 2, 0.01);
    const lloc_segment_t mid = prv_local(-1.0, 2.05, 2.0, 2.05, 0.01);
    const lloc_segment_t near_mid = prv_local(-1.0, 2.045, 2.0, 2.045, 0.01);
    const lloc_segment_t on = prv_local(-1.0, 2.0, 2.0, 2.0, 0.01);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &mid, 1, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 0);
    assert_int_equal(st.ambiguous, 1);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &near_mid, 1, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(st.ambiguous, 1);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &on, 1, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    assert_int_equal(pr[0].map_idx, 0);
    lloc_match_cfg_t off = cfg;
    off.ambiguity_ratio = LLOC_R(1.0);
    assert_int_equal(prv_fx_run(&off, &origin, NULL, &near_mid, 1, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    assert_int_equal(pr[0].map_idx, 0);
    /* one-to-one: the better of two pieces keeps the wall */
    const double two[2][4] = {{-2.0, 2.0, 4.0, 2.0}, {-2.0, 2.25, 4.0, 2.25}};
    prv_maps_from(two, 2, 0.01);
    const lloc_segment_t pieces[2] = {prv_local(-1.5, 2.03, 0.0, 2.03, 0.01), prv_local(1.0, 2.005, 3.0, 2.005, 0.01)};
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, pieces, 2, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    assert_int_equal(pr[0].local_idx, 1);
    assert_int_equal(pr[0].map_idx, 0);
    assert_int_equal(st.lost_one_to_one, 1);
    /* the pairs stay sorted by local index after a replacement: piece 0 takes wall 0, piece 1
     * wall 1, piece 2 takes wall 0 from piece 0 (nearer) and comes after piece 1 */
    const lloc_segment_t three[3] = {prv_local(-1.5, 2.03, 0.0, 2.03, 0.01), prv_local(0.5, 2.25, 2.5, 2.25, 0.01),
                                     prv_local(1.0, 2.005, 3.0, 2.005, 0.01)};
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, three, 3, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 2);
    assert_int_equal(st.lost_one_to_one, 1);
    assert_int_equal(pr[0].local_idx, 1);
    assert_int_equal(pr[0].map_idx, 1);
    assert_int_equal(pr[1].local_idx, 2);
    assert_int_equal(pr[1].map_idx, 0);
    /* a wall through the robot seen with the other normal (rho ~ 0): matched, d_psi ~ 0 */
    const double thru[1][4] = {{-3.0, 0.0, 3.0, 0.0}};
    prv_maps_from(thru, 1, 0.01);
    const lloc_segment_t flipped = prv_local(2.0, -0.001, -1.0, 0.002, 0.005);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &flipped, 1, pr, 2, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    assert_true(llabs((long long)pr[0].d_psi_bam32) < 1500000);  /* 2 mrad */
    /* the extent test: a person 3 m ahead, wholly beyond the end of a 25 cm niche wall, passes the
     * paper's overlap rates (O < T) but not the extent test with a pose known to 2.5 cm */
    const double niche[1][4] = {{3.0, 1.6, 3.0, 1.85}};
    prv_maps_from(niche, 1, 0.01);
    const lloc_pose_t pe = {LLOC_R(0.0), LLOC_R(0.8), LLOC_R(0.0)};
    const lloc_segment_t person = prv_local(3.0, -0.2, 3.0, 0.1, 0.01);
    lloc_real_t P[9] = {0};
    P[0] = P[4] = LLOC_R(0.025 * 0.025);
    P[8] = LLOC_R(1e-5);
    assert_int_equal(prv_fx_run(&cfg, &pe, P, &person, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 0);
    assert_int_equal(st.fail_overlap, 1);
    lloc_match_cfg_t paper = cfg;
    paper.overlap_sigmas = LLOC_R(0.0);
    assert_int_equal(prv_fx_run(&paper, &pe, P, &person, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    assert_true(pr[0].o_ab_mm_q20 > ((int64_t)1500 << 20) && pr[0].o_ab_mm_q20 < ((int64_t)2500 << 20));
    assert_int_equal(prv_fx_run(&cfg, &pe, NULL, &person, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    g_fmap.anchor_on = 1u;  /* a first-scan map: its extents are only what its scan saw */
    assert_int_equal(prv_fx_run(&cfg, &pe, P, &person, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    g_fmap.anchor_on = 0u;
    P[0] = P[4] = LLOC_R(0.25);  /* known to 0.5 m: the widened extent reaches the person */
    assert_int_equal(prv_fx_run(&cfg, &pe, P, &person, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    P[0] = P[4] = LLOC_R(0.025 * 0.025);
    const lloc_segment_t longer = prv_local(3.0, 0.85, 3.0, 1.5, 0.01);  /* overlaps and runs past */
    assert_int_equal(prv_fx_run(&cfg, &pe, P, &longer, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(np, 1);
    /* T_psi, T_rho and the overlap rate, each alone: a wall 20 deg off, 35 cm off, and one 1.4 m
     * beyond the map wall's end (O = 2.8 m > T = 2.5 m) */
    prv_maps_from(two, 1, 0.01);
    const lloc_segment_t tilted = prv_local(0.0, 2.0, 2.0, 2.0 + 2.0 * tan(20.0 * DEG), 0.01);
    const lloc_segment_t shifted = prv_local(0.0, 2.35, 2.0, 2.35, 0.01);
    const lloc_segment_t past = prv_local(5.4, 2.0, 6.4, 2.0, 0.01);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &tilted, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(st.fail_psi, 1);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &shifted, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(st.fail_rho, 1);
    assert_int_equal(prv_fx_run(&cfg, &origin, NULL, &past, 1, pr, 1, &np, &st), LLOC_OK);
    assert_int_equal(st.fail_overlap, 1);
}

/* ---- exactness of the Mahalanobis gate ----------------------------------------------------- */

static void test_mahalanobis_gate_exact(void **state)
{
    (void)state;
    prv_maps_from(prv_room, 4, 0.01);
    lloc_match_cfg_t rcfg;
    lloc_match_cfg_default(&rcfg);
    rcfg.use_mahalanobis = 1u;
    lloc_match_fx_cfg_t cfg;
    assert_int_equal(lloc_match_fx_cfg_from_real(&rcfg, &cfg), LLOC_OK);
    const lloc_pose_t pose = {LLOC_R(3.0), LLOC_R(2.0), LLOC_R(0.0)};
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(&pose, &fp, NULL), LLOC_OK);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 3u);
    int checked = 0;
    for (int k = 0; k < 200; ++k) {
        /* the east wall 3 m ahead, seen a little off */
        const double off = 0.005 * lloc_rng_normal(&rng), tilt = 0.005 * lloc_rng_normal(&rng);
        const double x0 = 3.0 + off;
        lloc_segment_t L = prv_local(x0 - tilt, -1.0, x0 + tilt, 1.0, 0.01);
        lloc_fx_segment_t fl;
        assert_int_equal(lloc_fx_segment_from_real(&L, &fl, NULL), LLOC_OK);
        lloc_match_fx_pair_t pr[2];
        size_t np = 0;
        lloc_match_stats_t st;
        assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, &fl, 1, pr, 2, &np, &st, NULL), LLOC_OK);
        if (np != 1) {
            continue;
        }
        /* the gate at the pair's own value, one unit of Q24 either side: it must decide exactly */
        const int64_t m2_q24 = pr[0].mahal2_q32 >> 8;
        lloc_match_fx_cfg_t lo = cfg, hi = cfg;
        lo.chi2_q24 = m2_q24 - 1;
        hi.chi2_q24 = m2_q24 + 2;
        if (lo.chi2_q24 <= 0) {
            continue;
        }
        assert_int_equal(lloc_match_fx_run(&lo, &g_fmap, NULL, &fp, NULL, &fl, 1, pr, 2, &np, &st, NULL), LLOC_OK);
        assert_int_equal(np, 0);
        assert_int_equal(st.fail_mahal, 1);
        assert_int_equal(lloc_match_fx_run(&hi, &g_fmap, NULL, &fp, NULL, &fl, 1, pr, 2, &np, &st, NULL), LLOC_OK);
        assert_int_equal(np, 1);
        checked++;
    }
    printf("Mahalanobis gate decided at +-1 unit of Q24 around the pair's own value: %d pairs\n", checked);
    assert_true(checked > 150);
}

/* ---- the edges of the fixed world, abnormal covariances, bad input -------------------------- */

static void test_world_edges_and_overflow(void **state)
{
    (void)state;
    /* a 6 x 4 m room at the corner of the fixed world and a long wall across it 250 m away from
     * the robot's corner: the far line's rho saturates (beyond 131 m) and fails T_rho; not an
     * overflow (the local line is within 65.5 m, so the decision is certain) */
    const double walls[5][4] = {{124.0, -130.0, 130.0, -130.0}, {130.0, -130.0, 130.0, -126.0},
                                {130.0, -126.0, 124.0, -126.0}, {124.0, -126.0, 124.0, -130.0},
                                {-130.0, 100.0, 100.0, 130.0}};
    prv_maps_from(walls, 5, 0.01);
    lloc_match_cfg_t rcfg;
    lloc_match_cfg_default(&rcfg);
    lloc_match_fx_cfg_t cfg;
    assert_int_equal(lloc_match_fx_cfg_from_real(&rcfg, &cfg), LLOC_OK);
    const lloc_pose_t pose = {LLOC_R(127.0), LLOC_R(-128.0), LLOC_R(0.0)};
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(&pose, &fp, NULL), LLOC_OK);
    lloc_segment_t L = prv_local(3.0, -1.0, 3.0, 1.0, 0.01);  /* the east wall */
    L.line.angle_rad = LLOC_R(0.0);                           /* parallel to the far wall's... */
    lloc_fx_segment_t fl;
    assert_int_equal(lloc_fx_segment_from_real(&L, &fl, NULL), LLOC_OK);
    lloc_match_fx_pair_t pr[4];
    size_t np = 0;
    lloc_match_stats_t st;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, &fl, 1, pr, 4, &np, &st, &fx), LLOC_OK);
    assert_int_equal(fx.n_overflow, 0);
    assert_int_equal(np, 1);
    assert_int_equal(pr[0].map_idx, 1);
    /* a map line with an absurd covariance (sigma_alpha 1e5 rad: its carried var rho leaves Q40.24):
     * counted, LLOC_ERR_OVERFLOW, the trial fails the Mahalanobis gate, never a wrapped S */
    static lloc_fx_mapline_t lines[5];
    memcpy(lines, lloc_map_fx_lines(&g_fmap), sizeof lines);
    lines[1].cov.aa = (int64_t)1 << 61;
    lloc_fx_map_t bad;
    lloc_map_fx_init(&bad);
    assert_int_equal(lloc_map_fx_attach(&bad, lines, 5u), LLOC_OK);
    cfg.use_mahalanobis = 1u;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_match_fx_run(&cfg, &bad, NULL, &fp, NULL, &fl, 1, pr, 4, &np, &st, &fx), LLOC_ERR_OVERFLOW);
    assert_true(fx.n_overflow >= 1u);
    assert_int_equal(np, 0);
    assert_int_equal(st.fail_mahal, 1);
    /* a diagonal wall across the whole fixed world, seen near its end: its far end point is 365 m
     * from the robot (the distances' 128-bit root path); matched, with the same record as float */
    const double diag[1][4] = {{-130.0, -130.0, 130.0, 130.0}};
    prv_maps_from(diag, 1, 0.01);
    const lloc_pose_t dpose = {LLOC_R(128.0), LLOC_R(127.0), LLOC_R(0.0)};
    /* robot frame: the wall y = x + 1 m, a piece of it beside the robot */
    const lloc_segment_t dseg = prv_local(-1.0, 0.0, 1.0, 2.0, 0.005);
    tally_t dt;
    memset(&dt, 0, sizeof dt);
    assert_true(prv_compare(&rcfg, &dpose, NULL, &dseg, 1, NULL, "diagonal wall", &dt));
    assert_int_equal(dt.pairs, 1);
    prv_maps_from(walls, 5, 0.01);
    /* P near its limit (2^62 in Q24, sigma 2e6 m): refused beyond, accepted at it */
    lloc_q40_24_t P[9] = {0};
    P[0] = P[4] = P[8] = (int64_t)1 << 62;
    cfg.use_mahalanobis = 0u;
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, P, &fl, 1, pr, 4, &np, &st, &fx), LLOC_OK);
    P[4] = ((int64_t)1 << 62) + 1;
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, P, &fl, 1, pr, 4, &np, &st, &fx), LLOC_ERR_RANGE);
    P[4] = -1;
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, P, &fl, 1, pr, 4, &np, &st, &fx), LLOC_ERR_RANGE);
    /* a pose beyond the world (a saturated coordinate) */
    lloc_fx_pose_t out = fp;
    out.x_mm_q14 = INT32_MAX;
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &out, NULL, &fl, 1, pr, 4, &np, &st, &fx), LLOC_ERR_RANGE);
    out = fp;
    out.y_mm_q14 = INT32_MIN;
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &out, NULL, &fl, 1, pr, 4, &np, &st, &fx), LLOC_ERR_RANGE);
    assert_int_equal(np, 0);
}

static void test_bad_input_and_capacity(void **state)
{
    (void)state;
    prv_maps_from(prv_room, 4, 0.01);
    lloc_match_fx_cfg_t cfg;
    lloc_match_fx_cfg_default(&cfg);
    const lloc_pose_t pose = {LLOC_R(3.0), LLOC_R(2.0), LLOC_R(0.0)};
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(&pose, &fp, NULL), LLOC_OK);
    /* facing +x from the middle: the east wall and the north and south ones */
    const lloc_segment_t loc[3] = {prv_local(3.0, -1.5, 3.0, 1.5, 0.005), prv_local(0.5, 2.0, 2.5, 2.0, 0.005),
                                   prv_local(2.5, -2.0, 0.5, -2.0, 0.005)};
    lloc_fx_segment_t fl[8];
    for (int i = 0; i < 3; ++i) {
        assert_int_equal(lloc_fx_segment_from_real(&loc[i], &fl[i], NULL), LLOC_OK);
    }
    /* out-of-range segments: skipped and counted, the rest matched */
    fl[3] = fl[0];
    fl[3].rho_mm_q14 = -1;
    fl[4] = fl[0];
    fl[4].p2.x_mm_q14 = 65537 * LLOC_Q14_ONE;
    fl[5] = fl[0];
    fl[5].cov_rho2_q28 = -5;
    fl[6] = fl[0];
    fl[6].rho_mm_q14 = 65537 * LLOC_Q14_ONE;
    fl[7] = fl[0];
    fl[7].cov_psi2_q50 = -1;
    lloc_match_fx_pair_t pr[8];
    size_t np = 0;
    lloc_match_stats_t st;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, fl, 8, pr, 8, &np, &st, &fx), LLOC_OK);
    assert_int_equal(np, 3);
    assert_int_equal(st.local_invalid, 5);
    assert_int_equal(fx.n_overflow, 0);
    /* output too small: LLOC_ERR_FULL, what fits is valid */
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, fl, 3, pr, 2, &np, &st, NULL), LLOC_ERR_FULL);
    assert_int_equal(np, 2);
    assert_int_equal(st.dropped_full, 1);
    /* a view: only lines 1 and 2 (the north and east walls... ids ascending) */
    const uint16_t ids[2] = {1u, 2u};
    const lloc_map_fx_view_t view = {2u, ids};
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, &view, &fp, NULL, fl, 3, pr, 8, &np, &st, NULL), LLOC_OK);
    assert_int_equal(st.n_map, 2);
    for (size_t k = 0; k < np; ++k) {
        assert_true(pr[k].map_idx == 1u || pr[k].map_idx == 2u);
    }
    const uint16_t bad_ids[1] = {4u};
    const lloc_map_fx_view_t bad_view = {1u, bad_ids};
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, &bad_view, &fp, NULL, fl, 3, pr, 8, &np, &st, NULL), LLOC_ERR_ARG);
    /* NULLs, empty inputs */
    assert_int_equal(lloc_match_fx_run(NULL, &g_fmap, NULL, &fp, NULL, fl, 3, pr, 8, &np, &st, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_match_fx_run(&cfg, NULL, NULL, &fp, NULL, fl, 3, pr, 8, &np, &st, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, NULL, NULL, fl, 3, pr, 8, &np, &st, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, NULL, 3, pr, 8, &np, &st, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_match_fx_run(&cfg, &g_fmap, NULL, &fp, NULL, NULL, 0, NULL, 0, &np, NULL, NULL), LLOC_OK);
    assert_int_equal(np, 0);
}

static void test_cfg_and_transform(void **state)
{
    (void)state;
    lloc_match_cfg_t r;
    lloc_match_cfg_default(&r);
    lloc_match_fx_cfg_t a, b;
    lloc_match_fx_cfg_default(&a);
    assert_int_equal(lloc_match_fx_cfg_from_real(&r, &b), LLOC_OK);
    /* the defaults are the real defaults (T_psi and chi2 within the float values' rounding: the
     * float build's 0.999 is 0.99900001, its chi2 2.6e-5 relative above the exact 13.8155) */
    assert_int_equal(a.overlap_t_mm_q14, b.overlap_t_mm_q14);
    assert_true(llabs((long long)a.t_rho_mm2_q28 - (long long)b.t_rho_mm2_q28) <= (long long)(a.t_rho_mm2_q28 >> 22));
    assert_true(llabs((long long)a.t_psi_bam2 - (long long)b.t_psi_bam2) <= (long long)(a.t_psi_bam2 >> 22));
    assert_true(llabs((long long)(a.chi2_q24 - b.chi2_q24)) <= (long long)(a.chi2_q24 >> 14));
    assert_int_equal(a.ambiguity_ratio_q30, b.ambiguity_ratio_q30);
    assert_int_equal(a.overlap_sigmas_q16, b.overlap_sigmas_q16);
    assert_int_equal(a.overlap_margin_mm_q14, b.overlap_margin_mm_q14);
    assert_int_equal(a.use_mahalanobis, b.use_mahalanobis);
    /* every field out of range is named */
    const char *bad = NULL;
    lloc_match_fx_cfg_t c = a;
    c.overlap_t_mm_q14 = 0;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.overlap_t_m");
    c = a;
    c.t_psi_bam2 = (uint64_t)1 << 61;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.t_psi_rad2");
    c = a;
    c.t_rho_mm2_q28 = 0u;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.t_rho_m2");
    c = a;
    c.chi2_q24 = 0;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.mahal_prob");
    c = a;
    c.ambiguity_ratio_q30 = LLOC_Q30_ONE + 1;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.ambiguity_ratio");
    c = a;
    c.overlap_sigmas_q16 = 11u << 16;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.overlap_sigmas");
    c = a;
    c.use_mahalanobis = 2u;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "match.use_mahalanobis");
    assert_int_equal(lloc_match_fx_cfg_validate(&a, &bad), LLOC_OK);
    assert_null(bad);
    r.t_psi_rad2 = LLOC_R(3.0);
    assert_int_equal(lloc_match_fx_cfg_from_real(&r, &b), LLOC_ERR_RANGE);
    /* eq. 21 against double, over the fixed world */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 21u);
    double worst = 0.0;
    for (int k = 0; k < 5000; ++k) {
        const lloc_fx_pose_t p = {(int32_t)lloc_rng_range(&rng, -2.1e9, 2.1e9), (int32_t)lloc_rng_range(&rng, -2.1e9, 2.1e9),
                                  (int32_t)lloc_rng_range(&rng, -2.1e9, 2.1e9)};
        const lloc_fx_point_t w = {(int32_t)lloc_rng_range(&rng, -2.1e9, 2.1e9), (int32_t)lloc_rng_range(&rng, -2.1e9, 2.1e9)};
        lloc_fx_point64_t q;
        lloc_match_fx_transform_point(&p, &w, &q);
        const double th = (double)p.theta_bam32 * (2.0 * PI / 4294967296.0);
        const double dx = ((double)w.x_mm_q14 - (double)p.x_mm_q14) / 16384.0;
        const double dy = ((double)w.y_mm_q14 - (double)p.y_mm_q14) / 16384.0;
        const double xr = cos(th) * dx + sin(th) * dy, yr = -sin(th) * dx + cos(th) * dy;
        worst = fmax(worst, fmax(fabs((double)q.x_mm_q14 / 16384.0 - xr), fabs((double)q.y_mm_q14 / 16384.0 - yr)));
    }
    printf("eq. 21 over the fixed world: worst %.2e mm from double\n", worst);
    assert_true(worst < 5e-4);  /* sin/cos 7.5e-10 x 370 m + rounding */
}

/* every check of lloc_match_fx_cfg_validate on the fixed fields themselves, in its order: each
 * field at its bound is accepted and one unit beyond it refused with the field's name; two bad
 * fields name the first */
static void test_fx_validate_names_each_field(void **state)
{
    (void)state;
    lloc_match_fx_cfg_t good;
    lloc_match_fx_cfg_default(&good);
    const char *bf = "unset";
    assert_int_equal(lloc_match_fx_cfg_validate(&good, &bf), LLOC_OK);
    assert_null(bf);
    const int32_t mm = LLOC_Q14_ONE;
    int n = 0;
#define PRV_CASE(f, ok, bad, name) \
    do { \
        LLOC_TEST_FIELD_BOUND(lloc_match_fx_cfg_t, lloc_match_fx_cfg_validate, good, f, ok, bad, name); \
        ++n; \
    } while (0)
    PRV_CASE(overlap_t_mm_q14, 1, 0, "match.overlap_t_m");
    PRV_CASE(overlap_t_mm_q14, 20000 * mm, 20000 * mm + 1, "match.overlap_t_m");
    PRV_CASE(overlap_sigmas_q16, 10u * (uint32_t)LLOC_Q16_ONE, 10u * (uint32_t)LLOC_Q16_ONE + 1u, "match.overlap_sigmas");
    PRV_CASE(overlap_margin_mm_q14, 1, 0, "match.overlap_margin_m");
    PRV_CASE(overlap_margin_mm_q14, 20000 * mm, 20000 * mm + 1, "match.overlap_margin_m");
    PRV_CASE(t_rho_mm2_q28, 1u, 0u, "match.t_rho_m2");
    PRV_CASE(t_rho_mm2_q28, (uint64_t)100000000u << 28, ((uint64_t)100000000u << 28) + 1u, "match.t_rho_m2");
    PRV_CASE(t_psi_bam2, 1u, 0u, "match.t_psi_rad2");
    PRV_CASE(t_psi_bam2, (uint64_t)1152920990491958784u, (uint64_t)1152920990491958785u, "match.t_psi_rad2");
    PRV_CASE(use_mahalanobis, 1u, 2u, "match.use_mahalanobis");
    PRV_CASE(chi2_q24, 1, 0, "match.mahal_prob");
    PRV_CASE(chi2_q24, 64 * LLOC_Q24_ONE, 64 * LLOC_Q24_ONE + 1, "match.mahal_prob");
    PRV_CASE(ambiguity_ratio_q30, 1, 0, "match.ambiguity_ratio");
    PRV_CASE(ambiguity_ratio_q30, LLOC_Q30_ONE, LLOC_Q30_ONE + 1, "match.ambiguity_ratio");
#undef PRV_CASE
    assert_int_equal(n, 14);
    lloc_match_fx_cfg_t c = good;
    c.overlap_margin_mm_q14 = 0;
    c.ambiguity_ratio_q30 = 0;
    assert_int_equal(lloc_match_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "match.overlap_margin_m");
    assert_int_equal(lloc_match_fx_cfg_validate(NULL, &bf), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_worlds_random_pose_errors),
        cmocka_unit_test(test_fx_validate_names_each_field),
        cmocka_unit_test(test_csail_scans_both_extractors),
        cmocka_unit_test(test_fixtures_as_float),
        cmocka_unit_test(test_rules_pinned),
        cmocka_unit_test(test_mahalanobis_gate_exact),
        cmocka_unit_test(test_world_edges_and_overflow),
        cmocka_unit_test(test_bad_input_and_capacity),
        cmocka_unit_test(test_cfg_and_transform),
    };
    const int rc = cmocka_run_group_tests(tests, NULL, NULL);
    free(g_csail);
    return rc;
}
