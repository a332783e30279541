/*
 * A fingerprint of the fixed extractor (lines_fx.c): FNV-1a hashes of every output of
 * lloc_lines_fx_extract_moving (segments, counters, status, saturations) over a CARMEN log with 12
 * configurations and 4 motions, 3,000 random scans, 20,000 lloc_lines_fx_fit point sets and 200,000
 * mutated configurations' lloc_lines_fx_cfg_validate results. Built from two versions of lines_fx.c,
 * equal hashes say a refactoring changed no result (docs/fixed-point-localizer.md, "Size on the F103"):
 *   gcc -std=c11 -O1 -fsanitize=undefined,address -Ifirmware/core/include -Ifirmware/drivers/include \
 *       [-DLLOC_CFG_FX_SPEED_INLINE=0] tools/fixed/lines_fx_fingerprint.c tools/common/clf.c \
 *       firmware/core/src/*.c -lm -o fp && ./fp ../shared/data/mit_csail/mit-csail.clf
 * Host tool: stdio and malloc.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "lineloc/fixed_real.h"
#include "lineloc/lines_fx.h"
#include "../common/clf.h"

static uint64_t H = 1469598103934665603ull;
static void hb(const void *p, size_t n) { const unsigned char *c = p; for (size_t i = 0; i < n; ++i) { H ^= c[i]; H *= 1099511628211ull; } }
#define HV(v) do { __typeof__(v) t_ = (v); hb(&t_, sizeof t_); } while (0)
static void hseg(const lloc_fx_segment_t *s)
{
    HV(s->p1.x_mm_q14); HV(s->p1.y_mm_q14); HV(s->p2.x_mm_q14); HV(s->p2.y_mm_q14); HV(s->psi_bam32); HV(s->rho_mm_q14);
    HV(s->cov_psi2_q50); HV(s->cov_psi_rho_q40); HV(s->cov_rho2_q28); HV(s->dpsi_db_q40); HV(s->drho_db_q30);
    HV(s->n_points); HV(s->first_beam); HV(s->last_beam); HV(s->threshold_mm_q14);
}
static void hst(const lloc_lines_stats_t *st)
{
    HV(st->n_points); HV(st->n_invalid); HV(st->n_too_near); HV(st->n_too_far); HV(st->n_groups);
    HV(st->n_groups_rejected); HV(st->n_short); HV(st->n_merged); HV(st->n_full);
}
static uint64_t rs = 88172645463325252ull;
static uint64_t rnd(void) { rs ^= rs << 13; rs ^= rs >> 7; rs ^= rs << 17; return rs; }
static lloc_lines_fx_work_t work;
static lloc_fx_segment_t seg[64];
static unsigned long nsegs;
static void run(const lloc_lines_fx_cfg_t *c, const lloc_fx_scan_t *s, const lloc_lines_fx_motion_t *m, size_t cap)
{
    size_t n = 0; lloc_lines_stats_t st; lloc_fx_stats_t fx; lloc_fx_stats_reset(&fx);
    memset(&st, 0xA5, sizeof st);
    lloc_status_t rc = lloc_lines_fx_extract_moving(c, s, m, &work, seg, cap, &n, &st, &fx);
    HV(rc); HV(n); hst(&st); HV(fx.n_overflow); HV(fx.n_div_zero);
    for (size_t i = 0; i < n; ++i) hseg(&seg[i]);
    nsegs += n;
}
int main(int argc, char **argv)
{
    size_t ns = 0;
    lloc_scan_t *sc = lloc_tool_clf_load(argv[1], &ns);
    if (sc == NULL) return 2;
    static lloc_fx_scan_t fs;
    lloc_lines_fx_cfg_t cfgs[12];
    for (int i = 0; i < 12; ++i) lloc_lines_fx_cfg_default(&cfgs[i]);
    cfgs[1].dynamic_threshold = 1;
    cfgs[2].dynamic_threshold = 1; cfgs[2].dyn_scale_q16 = 65536; cfgs[2].dist_thresh_min_mm_q14 = 0;
    cfgs[3].algorithm = LLOC_LINES_ALGO_SPLIT_MERGE;
    cfgs[4].fit = LLOC_LINES_FIT_SLOPE;
    cfgs[5].refine_ends = 0;
    cfgs[6].sigma_r1_q30 = 10737418; cfgs[6].sigma_phi_rad_q30 = 9370;  /* 0.01, ~0.5e-5 rad... */
    cfgs[7].sigma_r1_q30 = 107374182; cfgs[7].sigma_phi_rad_q30 = 107374182; cfgs[7].sigma_r0_mm_q14 = 0;
    cfgs[8].n1 = 5; cfgs[8].n2 = 4; cfgs[8].min_points = 4; cfgs[8].max_skip = 0; cfgs[8].dist_thresh_mm_q14 = 20 * 16384;
    cfgs[9].algorithm = LLOC_LINES_ALGO_SPLIT_MERGE; cfgs[9].refine_ends = 0; cfgs[9].sigma_r1_q30 = 5368709;
    cfgs[10].min_length_mm_q14 = 0; cfgs[10].min_points = 2; cfgs[10].n2 = 2; cfgs[10].max_gap_mm_q14 = 100000*16384;
    cfgs[11].max_range_mm_q14 = 5000 * 16384; cfgs[11].min_range_mm_q14 = 1000 * 16384; cfgs[11].sigma_tilt_mm_q14 = 0; cfgs[11].sigma_bias_mm_q14 = 500*16384;
    lloc_lines_fx_motion_t mo[4] = {
        {0, 0, 0, 1, (int64_t)(0.0133 * 4294967296.0), 1 << 30},
        {1000LL << 16, -(300LL << 16), 1 << 29, 1, (int64_t)(0.0133 * 4294967296.0), 1 << 29},
        {-(20000LL << 16), 20000LL << 16, -(8LL << 30), 4, (int64_t)(0.05 * 4294967296.0), 1 << 30},
        {500LL << 16, 0, (int64_t)(-0.3 * 1073741824.0), 2, (int64_t)(0.026 * 4294967296.0), 3 << 28},
    };
    uint64_t hs[6] = {0};
    size_t step = argc > 2 ? (size_t)atoi(argv[2]) : 1;
    for (size_t k = 0; k < ns; k += step) {
        if (lloc_fx_scan_from_real(&sc[k], &fs) != LLOC_OK) { HV(k); continue; }
        for (int c = 0; c < 12; ++c) run(&cfgs[c], &fs, NULL, (c == 10) ? 3 : 64);
        for (int m = 0; m < 4; ++m) run(&cfgs[m == 3 ? 6 : 0], &fs, &mo[m], 64);
    }
    hs[0] = H;
    /* synthetic scans: random rooms, noise, far ranges, invalid beams */
    for (int it = 0; it < 3000; ++it) {
        memset(&fs, 0, sizeof fs);
        fs.n_beams = (uint16_t)(2 + rnd() % (LLOC_CFG_MAX_BEAMS - 1));
        fs.start_bam32 = (lloc_bam32_t)rnd();
        int64_t inc = (int64_t)((1ULL << 48) / (uint64_t)(fs.n_beams * (1 + rnd() % 3)));
        fs.increment_turn_q48 = (rnd() & 1) ? inc : -inc;
        double base = 500 + (double)(rnd() % 60000);
        int mode = (int)(rnd() % 4);
        for (int i = 0; i < fs.n_beams; ++i) {
            double r;
            if (mode == 0) r = base + (double)(rnd() % 40) - 20;
            else if (mode == 1) r = (double)(rnd() % 65536);
            else if (mode == 2) r = base * (1.0 + 0.3 * ((i / 40) % 3)) + (double)(rnd() % 10);
            else r = 65535 - (double)(rnd() % 3);
            if (r < 0) r = 0;
            if (r > 65535) r = 65535;
            fs.range_mm[i] = (uint16_t)r;
            fs.status[i] = (rnd() % 50 == 0) ? 1 : 0;
        }
        const lloc_lines_fx_cfg_t *c = &cfgs[rnd() % 12];
        lloc_lines_fx_cfg_t cc = *c;
        cc.max_range_mm_q14 = 131071 * 16384;
        run(&cc, &fs, NULL, 64);
        run(&cc, &fs, &mo[1 + rnd() % 3], 64);
    }
    hs[1] = H;
    /* lloc_lines_fx_fit on random sets */
    for (int it = 0; it < 20000; ++it) {
        static lloc_fx_point_t p[400];
        size_t n = (size_t)(rnd() % 400);
        int kind = (int)(rnd() % 5);
        int32_t cx = (int32_t)(rnd() % (2u * 65535u * 16384u)) - 65535 * 16384;
        int32_t cy = (int32_t)(rnd() % (2u * 65535u * 16384u)) - 65535 * 16384;
        for (size_t j = 0; j < n; ++j) {
            int64_t x, y;
            if (kind == 0) { x = (int64_t)(rnd() % 2000000000) - 1000000000; y = (int64_t)(rnd() % 2000000000) - 1000000000; }
            else if (kind == 1) { x = cx + (int64_t)j * 16384 * 5; y = cy + (int64_t)(rnd() % 800) - 400; }
            else if (kind == 2) { x = cx; y = cy; }
            else if (kind == 3) { x = cx + (int64_t)(rnd() % 3); y = cy + (int64_t)(j * 1000); }
            else { x = (int64_t)(rnd() % 2147483647ull) - 1073741823; y = -x + (int64_t)(rnd() % 1000); }
            if (x > 65535 * 16384) x = 65535 * 16384; if (x < -65535 * 16384) x = -65535 * 16384;
            if (y > 65535 * 16384) y = 65535 * 16384; if (y < -65535 * 16384) y = -65535 * 16384;
            p[j].x_mm_q14 = (int32_t)x; p[j].y_mm_q14 = (int32_t)y;
        }
        if (rnd() % 50 == 0 && n > 0) p[0].x_mm_q14 = INT32_MAX;
        lloc_fx_segment_t s; memset(&s, 0, sizeof s);
        lloc_fx_stats_t fx; lloc_fx_stats_reset(&fx);
        lloc_status_t rc = lloc_lines_fx_fit(&cfgs[rnd() % 12], p, n, &s, &fx);
        HV(rc); HV(fx.n_overflow); HV(fx.n_div_zero); if (rc == LLOC_OK) hseg(&s);
    }
    hs[2] = H;
    /* validation: mutate one field */
    for (int it = 0; it < 200000; ++it) {
        lloc_lines_fx_cfg_t c; lloc_lines_fx_cfg_default(&c);
        unsigned char *b = (unsigned char *)&c;
        int nm = 1 + (int)(rnd() % 3);
        for (int q = 0; q < nm; ++q) {
            size_t off = (size_t)(rnd() % sizeof c);
            uint32_t v = (uint32_t)rnd();
            int kind = (int)(rnd() % 3);
            if (kind == 0) b[off] = (unsigned char)v; else if (kind == 1) b[off] ^= (unsigned char)(1u << (v % 8)); else b[off] = (unsigned char)(b[off] + (v % 3) - 1);
        }
        const char *bad = "unset";
        lloc_status_t rc = lloc_lines_fx_cfg_validate(&c, &bad);
        HV(rc); if (bad) hb(bad, strlen(bad)); else HV(0);
    }
    { const char *bad = "x"; HV(lloc_lines_fx_cfg_validate(NULL, &bad)); }
    hs[3] = H;
    printf("csail %016llx synth %016llx fit %016llx validate %016llx segs %lu scans %zu\n", (unsigned long long)hs[0],
           (unsigned long long)hs[1], (unsigned long long)hs[2], (unsigned long long)hs[3], nsegs, ns);
    free(sc);
    return 0;
}
