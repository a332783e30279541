/*
 * The fixed-point matcher (match_fx.h) against the double build's lloc_match_run, on the same
 * inputs: synthetic worlds with random pose errors and clutter (the worlds of
 * tests/unit/test_match_fx.c), and every scan of a CARMEN log matched against a map built from the
 * scan before it (the paper's first-scan map), with the segments of the double extractor in both
 * matchers and, separately, each build's own chain (double extractor + double matcher against the
 * fixed extractor + fixed matcher). Four matcher configurations: the paper's tests; with P (the
 * extent test); the Mahalanobis gate with P; the gate with a P too small (many trials at the gate).
 * "The same decisions": the same status, the same pairs and every counter of lloc_match_stats_t.
 * Built with the double core by `make fixed-compare-match` (docs/fixed-point-match.md):
 *   compare_match_f64 LOG.clf OUT.md
 * Exit status 1 below 99.9 % of the same decisions in any row, or on any saturation. Host tool.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/fixed_real.h"
#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"
#include "lineloc/map.h"
#include "lineloc/map_fx.h"
#include "lineloc/map_fx_real.h"
#include "lineloc/match.h"
#include "lineloc/match_fx.h"
#include "../common/clf.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)
#define BOUND_SAME 0.999
#define TRIALS 5000
#define MAX_SEG 64
#define N_CFG 4
#define MAX_LISTED 12

typedef struct {
    size_t runs, same, pairs, overflow;
    double dpsi, drho, o, m2;
} tally_t;

static uint64_t g_rng = 0x9E3779B97F4A7C15u;
static double prv_uniform(void)
{
    g_rng ^= g_rng >> 12;
    g_rng ^= g_rng << 25;
    g_rng ^= g_rng >> 27;
    return (double)((g_rng * 2685821657736338717u) >> 11) / 9007199254740992.0;
}
static double prv_range(double lo, double hi) { return lo + (hi - lo) * prv_uniform(); }
static double prv_normal(void)
{
    const double u = prv_uniform() + 1e-300, v = prv_uniform();
    return sqrt(-2.0 * log(u)) * cos(2.0 * PI * v);
}

static lloc_map_t g_map;
static lloc_fx_map_t g_fmap;
static char g_listed[MAX_LISTED][200];
static size_t g_n_listed;

static lloc_segment_t prv_local(double x1, double y1, double x2, double y2, double sigma)
{
    lloc_segment_t s;
    memset(&s, 0, sizeof s);
    s.p1.x_m = x1;
    s.p1.y_m = y1;
    s.p2.x_m = x2;
    s.p2.y_m = y2;
    const double len = hypot(x2 - x1, y2 - y1);
    double nx = -(y2 - y1) / len, ny = (x2 - x1) / len, d = nx * x1 + ny * y1;
    if (d < 0) {
        nx = -nx;
        ny = -ny;
        d = -d;
    }
    const double psi = atan2(ny, nx);
    s.line.angle_rad = psi;
    s.line.dist_m = d;
    const double k = -sin(psi) * 0.5 * (x1 + x2) + cos(psi) * 0.5 * (y1 + y2);
    const double va = 2 * sigma * sigma / (len * len);
    s.line.cov.aa = va;
    s.line.cov.ab = k * va;
    s.line.cov.bb = 0.5 * sigma * sigma + k * k * va;
    s.n_points = 40;
    return s;
}

static bool prv_stats_equal(const lloc_match_stats_t *a, const lloc_match_stats_t *b)
{
    return a->n_pairs == b->n_pairs && a->local_invalid == b->local_invalid && a->no_candidate == b->no_candidate &&
           a->ambiguous == b->ambiguous && a->lost_one_to_one == b->lost_one_to_one &&
           a->dropped_full == b->dropped_full && a->fail_psi == b->fail_psi && a->fail_rho == b->fail_rho &&
           a->fail_overlap == b->fail_overlap && a->fail_mahal == b->fail_mahal;
}

/* Both matchers on g_map / g_fmap; floc NULL: loc converted. */
static void prv_compare(const lloc_match_cfg_t *cfg, const lloc_pose_t *pose, const lloc_real_t *P,
                        const lloc_segment_t *loc, size_t n, const lloc_fx_segment_t *floc, const char *label,
                        tally_t *t)
{
    static lloc_fx_segment_t conv[MAX_SEG];
    lloc_match_fx_cfg_t fcfg;
    lloc_fx_pose_t fp;
    lloc_q40_24_t fP[3][3];
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    if (lloc_match_fx_cfg_from_real(cfg, &fcfg) != LLOC_OK || lloc_fx_pose_from_real(pose, &fp, &fx) != LLOC_OK ||
        (P != NULL && lloc_fx_cov3_from_real(P, fP, &fx) != LLOC_OK)) {
        fprintf(stderr, "conversion failed: %s\n", label);
        exit(2);
    }
    if (floc == NULL) {
        for (size_t i = 0; i < n; ++i) {
            if (lloc_fx_segment_from_real(&loc[i], &conv[i], &fx) != LLOC_OK) {
                fprintf(stderr, "segment conversion failed: %s\n", label);
                exit(2);
            }
        }
        floc = conv;
    }
    lloc_match_pair_t fr[16];
    lloc_match_fx_pair_t xr[16];
    size_t nf = 0, nx = 0;
    lloc_match_stats_t sf, sx;
    const lloc_status_t rf = lloc_match_run(cfg, &g_map, NULL, pose, P, loc, n, fr, 16, &nf, &sf);
    const lloc_status_t rx =
        lloc_match_fx_run(&fcfg, &g_fmap, NULL, &fp, P != NULL ? &fP[0][0] : NULL, floc, n, xr, 16, &nx, &sx, &fx);
    t->runs++;
    t->overflow += fx.n_overflow;
    bool same = rf == rx && nf == nx && prv_stats_equal(&sf, &sx);
    for (size_t k = 0; same && k < nf; ++k) {
        same = fr[k].local_idx == xr[k].local_idx && fr[k].map_idx == xr[k].map_idx;
    }
    if (!same) {
        if (g_n_listed < MAX_LISTED) {
            snprintf(g_listed[g_n_listed++], sizeof g_listed[0],
                     "%s: double %zu pairs (psi %u rho %u ovl %u chi2 %u amb %u), fixed %zu (%u %u %u %u %u)", label,
                     nf, sf.fail_psi, sf.fail_rho, sf.fail_overlap, sf.fail_mahal, sf.ambiguous, nx, sx.fail_psi,
                     sx.fail_rho, sx.fail_overlap, sx.fail_mahal, sx.ambiguous);
        }
        return;
    }
    t->same++;
    t->pairs += nf;
    for (size_t k = 0; k < nf; ++k) {
        lloc_match_pair_t g;
        lloc_match_fx_pair_to_real(&xr[k], &fp, &g_fmap, &g);
        t->dpsi = fmax(t->dpsi, fabs(remainder(g.d_psi_rad - fr[k].d_psi_rad, 2.0 * PI)));
        t->drho = fmax(t->drho, fabs(g.d_rho_m - fr[k].d_rho_m));
        t->o = fmax(t->o, fmax(fabs(g.o_ab_m - fr[k].o_ab_m), fabs(g.o_cd_m - fr[k].o_cd_m)));
        if (fr[k].mahal2 >= 0.0) {
            t->m2 = fmax(t->m2, fabs(g.mahal2 - fr[k].mahal2) / fmax(1.0, fr[k].mahal2));
        }
    }
}

static void prv_cfg(int c, lloc_match_cfg_t *cfg, lloc_real_t P[9], double pos_var, double head_var)
{
    lloc_match_cfg_default(cfg);
    cfg->use_mahalanobis = (uint8_t)(c >= 2);
    const double s = c == 3 ? 1.0 / 25.0 : 1.0;
    memset(P, 0, 9 * sizeof P[0]);
    P[0] = P[4] = (lloc_real_t)(s * pos_var);
    P[1] = P[3] = (lloc_real_t)(0.2 * s * pos_var);
    P[8] = (lloc_real_t)(s * head_var);
}

/* ---- synthetic worlds ---------------------------------------------------------------------- */

static const double prv_room[4][4] = {{0, 0, 6, 0}, {6, 0, 6, 4}, {6, 4, 0, 4}, {0, 4, 0, 0}};
static const double prv_partition[7][4] = {{0, 0, 8, 0}, {8, 0, 8, 6}, {8, 6, 0, 6}, {0, 6, 0, 0},
                                           {3.95, 0, 3.95, 3}, {4.05, 3, 4.05, 0}, {4, 4, 4, 6}};
static const double prv_corridor[4][4] = {{0, 0, 30, 0}, {30, 0, 30, 2.4}, {30, 2.4, 0, 2.4}, {0, 2.4, 0, 0}};

static size_t prv_scan(const double (*walls)[4], int nw, const double pose[3], lloc_segment_t *out)
{
    size_t n = 0;
    const double c = cos(pose[2]), s = sin(pose[2]);
    for (int w = 0; w < nw; ++w) {
        double x1 = c * (walls[w][0] - pose[0]) + s * (walls[w][1] - pose[1]);
        double y1 = -s * (walls[w][0] - pose[0]) + c * (walls[w][1] - pose[1]);
        double x2 = c * (walls[w][2] - pose[0]) + s * (walls[w][3] - pose[1]);
        double y2 = -s * (walls[w][2] - pose[0]) + c * (walls[w][3] - pose[1]);
        if ((x1 < 0.05 && x2 < 0.05) || hypot(x1, y1) > 30.0 || hypot(x2, y2) > 30.0) {
            continue;
        }
        if (x1 < 0.05 || x2 < 0.05) {
            const double tt = (0.05 - x1) / (x2 - x1), yc = y1 + tt * (y2 - y1);
            if (x1 < 0.05) {
                x1 = 0.05;
                y1 = yc;
            } else {
                x2 = 0.05;
                y2 = yc;
            }
        }
        const double len = hypot(x2 - x1, y2 - y1), c1 = prv_range(0, 0.3), c2 = prv_range(0, 0.3);
        if ((1.0 - c1 - c2) * len < 0.5) {
            continue;
        }
        const double ux = (x2 - x1) / len, uy = (y2 - y1) / len, e1 = 0.005 * prv_normal(), e2 = 0.005 * prv_normal();
        const double a1x = x1 + c1 * len * ux - uy * e1, a1y = y1 + c1 * len * uy + ux * e1;
        const double a2x = x2 - c2 * len * ux - uy * e2, a2y = y2 - c2 * len * uy + ux * e2;
        out[n++] = prv_uniform() < 0.5 ? prv_local(a1x, a1y, a2x, a2y, 0.005) : prv_local(a2x, a2y, a1x, a1y, 0.005);
    }
    const int clutter = (int)(prv_uniform() * 3.0);
    for (int k = 0; k < clutter; ++k) {
        const double cx = prv_range(0.5, 6), cy = prv_range(-4, 4), a = prv_range(-PI, PI), l = prv_range(0.3, 1);
        out[n++] = prv_local(cx, cy, cx + l * cos(a), cy + l * sin(a), 0.005);
    }
    return n;
}

static void prv_world(const double (*walls0)[4], int nw, const double box[4], double ox, double oy,
                      const char *name, tally_t t[N_CFG])
{
    double walls[8][4];
    lloc_map_init(&g_map);
    for (int w = 0; w < nw; ++w) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = walls[w][0] = walls0[w][0] + ox;
        s.p1.y_m = walls[w][1] = walls0[w][1] + oy;
        s.p2.x_m = walls[w][2] = walls0[w][2] + ox;
        s.p2.y_m = walls[w][3] = walls0[w][3] + oy;
        size_t added = 0;
        if (lloc_map_load(&g_map, &s, 1, 0.01, &added) != LLOC_OK) {
            exit(2);
        }
    }
    if (lloc_map_fx_from_real(&g_map, &g_fmap, NULL) != LLOC_OK) {
        exit(2);
    }
    for (int c = 0; c < N_CFG; ++c) {
        for (int k = 0; k < TRIALS; ++k) {
            const double truth[3] = {ox + box[0] + prv_range(0, box[2]), oy + box[1] + prv_range(0, box[3]),
                                     prv_range(-PI, PI)};
            lloc_segment_t loc[12];
            const size_t n = prv_scan((const double(*)[4])walls, nw, truth, loc);
            const double dir = prv_range(-PI, PI), er = 0.2 * sqrt(prv_uniform());
            const lloc_pose_t est = {truth[0] + er * cos(dir), truth[1] + er * sin(dir),
                                     remainder(truth[2] + prv_range(-10 * DEG, 10 * DEG), 2 * PI)};
            lloc_match_cfg_t cfg;
            lloc_real_t P[9];
            prv_cfg(c, &cfg, P, 0.04 / 3.0, 100 * DEG * DEG / 3.0);
            char label[96];
            snprintf(label, sizeof label, "%s, configuration %d, trial %d", name, c, k);
            prv_compare(&cfg, &est, c == 0 ? NULL : P, loc, n, NULL, label, &t[c]);
        }
    }
}

/* ---- the CARMEN log ------------------------------------------------------------------------ */

static lloc_lines_work_t g_work;
static lloc_lines_fx_work_t g_fwork;
static lloc_fx_scan_t g_fscan;

static void prv_log(const lloc_scan_t *scans, size_t n_scans, tally_t same_in[N_CFG], tally_t own[N_CFG],
                    size_t *ex_differ)
{
    lloc_lines_cfg_t lcfg;
    lloc_lines_cfg_default(&lcfg);
    lloc_lines_fx_cfg_t lfcfg;
    if (lloc_lines_fx_cfg_from_real(&lcfg, &lfcfg) != LLOC_OK) {
        exit(2);
    }
    static lloc_segment_t lseg[MAX_SEG];
    static lloc_fx_segment_t xseg[MAX_SEG];
    size_t nm = 0;
    for (size_t k = 0; k < n_scans; ++k) {
        size_t nl = 0, nx = 0;
        lloc_lines_work_init(&g_work);
        const lloc_status_t rl = lloc_lines_extract(&lcfg, &scans[k], &g_work, lseg, MAX_SEG, &nl, NULL);
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        if (lloc_fx_scan_from_real(&scans[k], &g_fscan) != LLOC_OK) {
            exit(2);
        }
        const lloc_status_t rx = lloc_lines_fx_extract(&lfcfg, &g_fscan, &g_fwork, xseg, MAX_SEG, &nx, NULL, &fx);
        if ((rl != LLOC_OK && rl != LLOC_ERR_DEGENERATE) || (rx != LLOC_OK && rx != LLOC_ERR_DEGENERATE)) {
            fprintf(stderr, "scan %zu: extractors %d %d\n", k, (int)rl, (int)rx);
        }
        if (k > 0) {
            bool ex_same = nl == nx;
            for (size_t i = 0; ex_same && i < nl; ++i) {
                ex_same = lseg[i].first_beam == xseg[i].first_beam && lseg[i].last_beam == xseg[i].last_beam;
            }
            *ex_differ += ex_same ? 0u : 1u;
            const lloc_pose_t est = {0.03 * prv_normal(), 0.03 * prv_normal(), 1.5 * DEG * prv_normal()};
            for (int c = 0; c < N_CFG; ++c) {
                lloc_match_cfg_t cfg;
                lloc_real_t P[9];
                prv_cfg(c, &cfg, P, 0.0025, 9.0 * DEG * DEG);
                char label[96];
                snprintf(label, sizeof label, "scan %zu against scan %zu, configuration %d", k, k - 1, c);
                prv_compare(&cfg, &est, c == 0 ? NULL : P, lseg, nl, NULL, label, &same_in[c]);
                if (ex_same) {
                    prv_compare(&cfg, &est, c == 0 ? NULL : P, lseg, nl, xseg, label, &own[c]);
                }
            }
        }
        /* this scan is the next one's map (at the origin: consecutive scans are centimetres apart) */
        const lloc_pose_t origin = {0.0, 0.0, 0.0};
        lloc_map_init(&g_map);
        const lloc_status_t rb = lloc_map_build_from_scan_segments(&g_map, lseg, nl, &origin, NULL, &nm);
        (void)rb;  /* a short or degenerate segment is left out of the map, counted by it */
        if (lloc_map_fx_from_real(&g_map, &g_fmap, NULL) != LLOC_OK) {
            exit(2);
        }
    }
}

static int prv_row(FILE *f, const char *what, int c, const tally_t *t)
{
    const double share = t->runs > 0 ? (double)t->same / (double)t->runs : 1.0;
    fprintf(f, "| %s | %d | %zu / %zu (%.3f %%) | %zu | %.1e | %.1e | %.1e | %.1e | %zu |\n", what, c, t->same,
            t->runs, 100.0 * share, t->pairs, t->dpsi / DEG, t->drho * 1e3, t->o * 1e3, t->m2, t->overflow);
    return share >= BOUND_SAME && t->overflow == 0u ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: %s LOG.clf OUT.md\n", argv[0]);
        return 2;
    }
    tally_t world[N_CFG], same_in[N_CFG], own[N_CFG];
    memset(world, 0, sizeof world);
    memset(same_in, 0, sizeof same_in);
    memset(own, 0, sizeof own);
    const double b_room[4] = {0.8, 0.8, 4.4, 2.4}, b_part[4] = {0.6, 0.6, 6.8, 4.8}, b_corr[4] = {0.5, 0.6, 29, 1.2};
    prv_world(prv_room, 4, b_room, 0, 0, "room", world);
    prv_world(prv_partition, 7, b_part, 0, 0, "partition", world);
    prv_world(prv_corridor, 4, b_corr, 0, 0, "corridor", world);
    prv_world(prv_room, 4, b_room, 120.0, -125.0, "room at (120, -125) m", world);
    size_t n_scans = 0, ex_differ = 0;
    lloc_scan_t *scans = lloc_tool_clf_load(argv[1], &n_scans);
    if (scans == NULL) {
        return 2;
    }
    prv_log(scans, n_scans, same_in, own, &ex_differ);
    free(scans);
    FILE *f = fopen(argv[2], "w");
    if (f == NULL) {
        return 2;
    }
    fprintf(f, "# The fixed-point matcher against the double build\n\n"
               "Written by `make fixed-compare-match` (tools/fixed/compare_match.c; docs/fixed-point-match.md). "
               "Configurations: 0 the paper's tests, 1 with P (the extent test), 2 the Mahalanobis gate with P, "
               "3 the gate with P 25 times too small. \"Same\": the same status, pairs and counters of "
               "lloc_match_stats_t. The record columns are the largest differences of equal pairs.\n\n"
               "| input | cfg | same decisions | pairs | d_psi max (deg) | d_rho max (mm) | O max (mm) | "
               "mahal2 rel. | saturations |\n|---|---|---|---|---|---|---|---|---|\n");
    int rc = 0;
    for (int c = 0; c < N_CFG; ++c) {
        rc |= prv_row(f, "synthetic worlds (room, partition, 30 m corridor, room at 120 m)", c, &world[c]);
    }
    for (int c = 0; c < N_CFG; ++c) {
        rc |= prv_row(f, "CSAIL, the double extractor's segments in both", c, &same_in[c]);
    }
    for (int c = 0; c < N_CFG; ++c) {
        rc |= prv_row(f, "CSAIL, each build's own extractor", c, &own[c]);
    }
    fprintf(f, "\n%zu CSAIL scans (of %zu) where the extractors differ are left out of the last rows.\n", ex_differ,
            n_scans);
    fprintf(f, "\nRuns that differ (the first %d):\n\n", MAX_LISTED);
    for (size_t i = 0; i < g_n_listed; ++i) {
        fprintf(f, "- %s\n", g_listed[i]);
    }
    if (g_n_listed == 0u) {
        fprintf(f, "- none\n");
    }
    fclose(f);
    printf("wrote %s%s\n", argv[2], rc != 0 ? " (outside the bounds)" : "");
    return rc;
}
