/*
 * The fixed-point line extractor (lines_fx.h) against the real one (lines.h) on every scan of a
 * CARMEN log, for each extractor configuration: the same decisions (segments found, with the same
 * beams and points; every counter of lloc_lines_stats_t), the (psi, rho), end point, covariance and
 * range-offset Jacobian differences, and every overflow status. `make fixed-compare` builds it
 * twice (docs/fixed-point.md, "Proof on the CSAIL scans"):
 *   compare_lines_f64 LOG.clf OUT.md DUMP    the reference: the double build vs fixed point; writes
 *                                            OUT.md and the double segments to DUMP
 *   compare_lines_f32 LOG.clf OUT.md DUMP    the float build vs the double segments of DUMP, for
 *                                            scale (appended to OUT.md)
 * Exit status 1 when the double comparison misses the bounds (psi 0.05 deg, rho 1 mm, the
 * same decisions in 99.9 % of the scans, no overflow status). Host tool: stdio and malloc.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/fixed_real.h"
#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"
#include "../common/clf.h"

#define MAX_SEG 128
#define MAX_LISTED 40
#define PI 3.14159265358979323846
/* the bounds of issue 16 */
#define BOUND_PSI_DEG 0.05
#define BOUND_RHO_MM 1.0
#define BOUND_SAME 0.999

/* one segment in double, whichever build made it */
typedef struct {
    uint16_t first, last, npts;
    double psi, rho, p1x, p1y, p2x, p2y, aa, ab, bb, db0, db1;
} rec_t;

#define N_COUNTERS 9
typedef struct {
    int32_t status;
    uint32_t n_overflow;
    uint16_t counters[N_COUNTERS];
    uint16_t nseg;
    rec_t seg[MAX_SEG];
} scan_res_t;

typedef struct {
    const char *name;
    uint8_t algo, fit;
    bool dyn;
    double dyn_scale, dist_thresh_min_m;
} cfg_row_t;

static const cfg_row_t CFGS[] = {
    {"LSQ, fixed threshold (default)", LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, false, 3.0, 0.02},
    {"LSQ, dynamic threshold (3 d_N2, >= 2 cm)", LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, true, 3.0, 0.02},
    {"LSQ, the paper's dynamic threshold (d_N2)", LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_TLS, true, 1.0, 0.0},
    {"split-and-merge", LLOC_LINES_ALGO_SPLIT_MERGE, LLOC_LINES_FIT_TLS, false, 3.0, 0.02},
    {"LSQ, the paper's slope fit (eqs. 19-20)", LLOC_LINES_ALGO_LSQ, LLOC_LINES_FIT_SLOPE, false, 3.0, 0.02},
};
#define N_CFGS (sizeof CFGS / sizeof CFGS[0])

static void cfg_real(const cfg_row_t *row, lloc_lines_cfg_t *cfg)
{
    lloc_lines_cfg_default(cfg);
    cfg->algorithm = row->algo;
    cfg->fit = row->fit;
    cfg->dynamic_threshold = row->dyn ? 1u : 0u;
    cfg->dyn_scale = (lloc_real_t)row->dyn_scale;
    cfg->dist_thresh_min_m = (lloc_real_t)row->dist_thresh_min_m;
}

static void counters(const lloc_lines_stats_t *st, uint16_t *c)
{
    const uint16_t v[N_COUNTERS] = {st->n_points, st->n_invalid, st->n_too_near, st->n_too_far, st->n_groups,
                                    st->n_groups_rejected, st->n_short, st->n_merged, st->n_full};
    memcpy(c, v, sizeof v);
}
static const char *const COUNTER_NAMES[N_COUNTERS] = {"n_points", "n_invalid", "n_too_near", "n_too_far", "n_groups",
                                                      "n_groups_rejected", "n_short", "n_merged", "n_full"};

static rec_t rec_of(const lloc_segment_t *s)
{
    rec_t r = {s->first_beam, s->last_beam, s->n_points, (double)s->line.angle_rad, (double)s->line.dist_m,
               (double)s->p1.x_m, (double)s->p1.y_m, (double)s->p2.x_m, (double)s->p2.y_m, (double)s->line.cov.aa,
               (double)s->line.cov.ab, (double)s->line.cov.bb, (double)s->dbias[0], (double)s->dbias[1]};
    return r;
}

static void run_real(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan, scan_res_t *res)
{
    static lloc_lines_work_t work;
    static lloc_segment_t seg[MAX_SEG];
    static bool init;
    if (!init) {
        lloc_lines_work_init(&work);
        init = true;
    }
    size_t n = 0;
    lloc_lines_stats_t st;
    res->status = lloc_lines_extract(cfg, scan, &work, seg, MAX_SEG, &n, &st);
    res->n_overflow = 0;
    counters(&st, res->counters);
    res->nseg = (uint16_t)n;
    for (size_t i = 0; i < n; ++i) {
        res->seg[i] = rec_of(&seg[i]);
    }
}

#if defined(LLOC_CFG_REAL_DOUBLE)
static void run_fixed(const lloc_lines_fx_cfg_t *cfg, const lloc_scan_t *scan, scan_res_t *res)
{
    static lloc_lines_fx_work_t work;
    static lloc_fx_scan_t fscan;
    static lloc_fx_segment_t seg[MAX_SEG];
    if (lloc_fx_scan_from_real(scan, &fscan) != LLOC_OK) {
        res->status = LLOC_ERR_ARG;
        res->nseg = 0;
        return;
    }
    size_t n = 0;
    lloc_lines_stats_t st;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    res->status = lloc_lines_fx_extract(cfg, &fscan, &work, seg, MAX_SEG, &n, &st, &fx);
    res->n_overflow = fx.n_overflow + fx.n_div_zero;
    counters(&st, res->counters);
    res->nseg = (uint16_t)n;
    for (size_t i = 0; i < n; ++i) {
        lloc_segment_t s;
        lloc_fx_segment_to_real(&seg[i], &s);
        res->seg[i] = rec_of(&s);
    }
}
#endif

/* ---- the comparison ------------------------------------------------------------------------- */

typedef struct {
    size_t scans, same_seg, same_counters, nseg_ref, nseg_cmp, matched, overflow_scans, status_diff;
    double psi_max, psi_ss, rho_max, rho_ss, end_max, aa_rel, bb_rel, ab_rel, db0_max, db1_max;
    size_t psi_at, rho_at;
    size_t n_listed;
    char listed[MAX_LISTED][512];
} acc_t;

static double wrap(double a)
{
    while (a > PI) {
        a -= 2 * PI;
    }
    while (a <= -PI) {
        a += 2 * PI;
    }
    return a;
}

static double rel(double a, double b) { return fabs(a - b) / fmax(fabs(b), 1e-300); }

static void seg_list(char *buf, size_t cap, const scan_res_t *r)
{
    size_t o = (size_t)snprintf(buf, cap, "%u:", (unsigned)r->nseg);
    for (unsigned i = 0; i < r->nseg && o < cap; ++i) {
        o += (size_t)snprintf(buf + o, cap - o, " %u-%u/%u", r->seg[i].first, r->seg[i].last, r->seg[i].npts);
    }
}

/* ref: the double build; cmp: the build under test */
static void compare(size_t scan_idx, const scan_res_t *ref, const scan_res_t *cmp, acc_t *a)
{
    a->scans++;
    a->nseg_ref += ref->nseg;
    a->nseg_cmp += cmp->nseg;
    a->overflow_scans += (cmp->n_overflow > 0u || cmp->status == LLOC_ERR_OVERFLOW) ? 1u : 0u;
    a->status_diff += ref->status != cmp->status ? 1u : 0u;
    bool same = ref->nseg == cmp->nseg && ref->status == cmp->status;
    for (unsigned i = 0; same && i < ref->nseg; ++i) {
        same = ref->seg[i].first == cmp->seg[i].first && ref->seg[i].last == cmp->seg[i].last &&
               ref->seg[i].npts == cmp->seg[i].npts;
    }
    const bool same_c = memcmp(ref->counters, cmp->counters, sizeof ref->counters) == 0;
    a->same_seg += same ? 1u : 0u;
    a->same_counters += same_c ? 1u : 0u;
    if (same) {
        for (unsigned i = 0; i < ref->nseg; ++i) {
            const rec_t *r = &ref->seg[i];
            const rec_t *c = &cmp->seg[i];
            const double dpsi = fabs(wrap(c->psi - r->psi)) * 180.0 / PI;
            const double drho = fabs(c->rho - r->rho) * 1000.0;
            const double dend = fmax(hypot(c->p1x - r->p1x, c->p1y - r->p1y), hypot(c->p2x - r->p2x, c->p2y - r->p2y)) * 1000.0;
            if (dpsi > a->psi_max) {
                a->psi_max = dpsi;
                a->psi_at = scan_idx;
            }
            if (drho > a->rho_max) {
                a->rho_max = drho;
                a->rho_at = scan_idx;
            }
            a->psi_ss += dpsi * dpsi;
            a->rho_ss += drho * drho;
            a->end_max = fmax(a->end_max, dend);
            a->aa_rel = fmax(a->aa_rel, rel(c->aa, r->aa));
            a->bb_rel = fmax(a->bb_rel, rel(c->bb, r->bb));
            a->ab_rel = fmax(a->ab_rel, fabs(c->ab - r->ab) / sqrt(r->aa * r->bb));  /* relative to sigma_psi sigma_rho */
            a->db0_max = fmax(a->db0_max, fabs(c->db0 - r->db0));
            a->db1_max = fmax(a->db1_max, fabs(c->db1 - r->db1));
            a->matched++;
        }
    }
    if ((!same || !same_c) && a->n_listed < MAX_LISTED) {
        char sr[200];
        char sc[200];
        seg_list(sr, sizeof sr, ref);
        seg_list(sc, sizeof sc, cmp);
        char cd[160] = "";
        size_t o = 0;
        for (int k = 0; k < N_COUNTERS; ++k) {
            if (ref->counters[k] != cmp->counters[k] && o < sizeof cd) {
                o += (size_t)snprintf(cd + o, sizeof cd - o, "%s%s %u/%u", o ? ", " : "", COUNTER_NAMES[k],
                                      ref->counters[k], cmp->counters[k]);
            }
        }
        snprintf(a->listed[a->n_listed++], sizeof a->listed[0], "| %zu | %s | %s | %s | %s |", scan_idx,
                 same ? "same" : "**differ**", sr, sc, cd[0] ? cd : "-");
    }
}

static void report(FILE *md, const char *name, const acc_t *a)
{
    const double m = a->matched ? (double)a->matched : 1.0;
    fprintf(md, "| %s | %zu | %zu (%.2f %%) | %zu (%.2f %%) | %zu / %zu | %.2e / %.2e | %.2e / %.2e | %.2e | %.1e / %.1e / %.1e | %.1e / %.1e | %zu |\n",
            name, a->scans, a->same_seg, 100.0 * (double)a->same_seg / (double)a->scans, a->same_counters,
            100.0 * (double)a->same_counters / (double)a->scans, a->nseg_ref, a->nseg_cmp, a->psi_max,
            sqrt(a->psi_ss / m), a->rho_max, sqrt(a->rho_ss / m), a->end_max, a->aa_rel, a->ab_rel, a->bb_rel,
            a->db0_max, a->db1_max, a->overflow_scans);
}

static const char *HEAD =
    "| configuration | scans | same segments | same counters | segments ref / cmp | psi max / RMS (deg) | "
    "rho max / RMS (mm) | end points max (mm) | cov aa / ab / bb (rel.) | dbias (rad/m, m/m) | overflow scans |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";

static void listing(FILE *md, const char *name, const acc_t *a)
{
    if (a->n_listed == 0) {
        return;
    }
    fprintf(md, "\n%s: scans with a different decision (segments as first-last beam/points, double first; "
                "counters double/compared)%s\n\n| scan | segments | double | compared | counters |\n|---:|---|---|---|---|\n",
            name, a->n_listed == MAX_LISTED ? " (the first " "40)" : "");
    for (size_t i = 0; i < a->n_listed; ++i) {
        fprintf(md, "%s\n", a->listed[i]);
    }
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: %s LOG.clf OUT.md DUMP\n", argv[0]);
        return 2;
    }
    size_t n = 0;
    lloc_scan_t *scans = lloc_tool_clf_load(argv[1], &n);
    if (scans == NULL) {
        return 1;
    }
    static scan_res_t ref;
    static scan_res_t cmp;
    acc_t *acc = calloc(N_CFGS, sizeof *acc);
#if defined(LLOC_CFG_REAL_DOUBLE)
    FILE *md = fopen(argv[2], "w");
    FILE *dump = fopen(argv[3], "wb");
#else
    FILE *md = fopen(argv[2], "a");
    FILE *dump = fopen(argv[3], "rb");
#endif
    if (md == NULL || dump == NULL || acc == NULL) {
        perror("open");
        return 1;
    }
    int rc = 0;
    for (size_t c = 0; c < N_CFGS; ++c) {
        lloc_lines_cfg_t cfg;
        cfg_real(&CFGS[c], &cfg);
#if defined(LLOC_CFG_REAL_DOUBLE)
        lloc_lines_fx_cfg_t fcfg;
        if (lloc_lines_fx_cfg_from_real(&cfg, &fcfg) != LLOC_OK) {
            fprintf(stderr, "%s: no fixed configuration\n", CFGS[c].name);
            return 1;
        }
#endif
        for (size_t i = 0; i < n; ++i) {
#if defined(LLOC_CFG_REAL_DOUBLE)
            run_real(&cfg, &scans[i], &ref);
            run_fixed(&fcfg, &scans[i], &cmp);
            if (fwrite(&ref, offsetof(scan_res_t, seg), 1, dump) != 1 ||
                fwrite(ref.seg, sizeof ref.seg[0], ref.nseg, dump) != ref.nseg) {
                perror("dump");
                return 1;
            }
#else
            if (fread(&ref, offsetof(scan_res_t, seg), 1, dump) != 1 || ref.nseg > MAX_SEG ||
                fread(ref.seg, sizeof ref.seg[0], ref.nseg, dump) != ref.nseg) {
                fprintf(stderr, "%s: short dump (make fixed-compare writes it)\n", argv[3]);
                return 1;
            }
            run_real(&cfg, &scans[i], &cmp);
#endif
            compare(i, &ref, &cmp, &acc[c]);
        }
    }
#if defined(LLOC_CFG_REAL_DOUBLE)
    fprintf(md, "# Fixed-point line extraction against the double build\n\n"
                "Written by `make fixed-compare` (tools/fixed/compare_lines.c, docs/fixed-point.md): every scan of\n"
                "`%s` (%zu scans) through `lloc_lines_extract` of the double build (`LLOC_CFG_REAL_DOUBLE`, the\n"
                "reference) and `lloc_lines_fx_extract` (integers only), one row per configuration (the defaults\n"
                "of `lloc_lines_cfg_default` otherwise).\n\n"
                "- *same segments*: the same status and segments, each with the same first and last beam and number\n"
                "  of points; *same counters*: every counter of `lloc_lines_stats_t` equal too (groups tried and\n"
                "  rejected, segments dropped as short, merges, ...): the same discrete decisions throughout;\n"
                "- differences over the segments of the scans with the same segments: psi (wrapped), rho, end points,\n"
                "  the covariance (aa, bb relative; ab relative to sigma_psi sigma_rho) and `dbias`;\n"
                "- *overflow scans*: scans where any fixed-point result saturated (an `LLOC_ERR_OVERFLOW` status or a\n"
                "  counter of `lloc_fx_stats_t`).\n\n"
                "## Fixed point vs double\n\n%s",
            argv[1], n, HEAD);
    for (size_t c = 0; c < N_CFGS; ++c) {
        report(md, CFGS[c].name, &acc[c]);
        printf("fixed vs double, %s: same segments %zu/%zu, psi max %.2e deg, rho max %.2e mm, overflow scans %zu\n",
               CFGS[c].name, acc[c].same_seg, acc[c].scans, acc[c].psi_max, acc[c].rho_max, acc[c].overflow_scans);
        const bool ok = acc[c].psi_max <= BOUND_PSI_DEG && acc[c].rho_max <= BOUND_RHO_MM &&
                        (double)acc[c].same_seg >= BOUND_SAME * (double)acc[c].scans && acc[c].overflow_scans == 0u;
        if (!ok) {
            fprintf(stderr, "%s: outside the bounds of issue 16 (psi %.2f deg, rho %.1f mm, %.1f %% the same, no overflow)\n",
                    CFGS[c].name, BOUND_PSI_DEG, BOUND_RHO_MM, 100.0 * BOUND_SAME);
            rc = 1;
        }
    }
    fprintf(md, "\nBounds of issue 16: psi <= %.2f deg and rho <= %.1f mm against the double build, the same decisions\n"
                "in >= %.1f %% of the scans, no overflow status: %s (the largest psi difference of the default row is\n"
                "at scan %zu, the largest rho difference at scan %zu).\n",
            BOUND_PSI_DEG, BOUND_RHO_MM, 100.0 * BOUND_SAME, rc == 0 ? "**met in every row**" : "**MISSED**",
            acc[0].psi_at, acc[0].rho_at);
    for (size_t c = 0; c < N_CFGS; ++c) {
        listing(md, CFGS[c].name, &acc[c]);
    }
#else
    fprintf(md, "\n## For scale: the float build vs double\n\n"
                "The same scans through the float build (`lloc_real_t` = float, the Cortex-M4F's numbers) against the\n"
                "same double segments:\n\n%s",
            HEAD);
    for (size_t c = 0; c < N_CFGS; ++c) {
        report(md, CFGS[c].name, &acc[c]);
        printf("float vs double, %s: same segments %zu/%zu, psi max %.2e deg, rho max %.2e mm\n", CFGS[c].name,
               acc[c].same_seg, acc[c].scans, acc[c].psi_max, acc[c].rho_max);
    }
    for (size_t c = 0; c < N_CFGS; ++c) {
        listing(md, CFGS[c].name, &acc[c]);
    }
#endif
    fclose(md);
    fclose(dump);
    free(acc);
    free(scans);
    return rc;
}
