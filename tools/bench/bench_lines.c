/*
 * Host benchmark of the line extractors over a CARMEN log (FLASER lines): microseconds per scan,
 * median and p90 over repeated passes of every scan, per extractor. Build: `make bench`.
 *   bench_lines LOG.clf [OUT.md] [PASSES]
 * Host tool: stdio and malloc are fine here (the core stays free of them).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lineloc/lines.h"
#include "../common/clf.h"

typedef struct {
    const char *name;
    uint8_t algo;
    bool dyn;
} bench_cfg_t;

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e6 + (double)ts.tv_nsec * 1e-3;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s LOG.clf [OUT.md] [PASSES]\n", argv[0]);
        return 2;
    }
    const int passes = argc > 3 ? atoi(argv[3]) : 20;
    size_t n = 0;
    lloc_scan_t *scans = lloc_tool_clf_load(argv[1], &n);
    if (scans == NULL || n == 0 || passes < 1) {
        fprintf(stderr, "no scans\n");
        return 1;
    }
    static lloc_lines_work_t work;
    static lloc_segment_t seg[128];
    const bench_cfg_t cfgs[3] = {{"paper LSQ, fixed threshold", LLOC_LINES_ALGO_LSQ, false},
                                 {"paper LSQ, dynamic threshold", LLOC_LINES_ALGO_LSQ, true},
                                 {"split-and-merge", LLOC_LINES_ALGO_SPLIT_MERGE, false}};
    double *t = malloc((size_t)passes * n * sizeof *t);
    FILE *md = argc > 2 ? fopen(argv[2], "w") : NULL;
    char hdr[512];
    snprintf(hdr, sizeof hdr,
             "| extractor | median us/scan | p90 us/scan | max us | segments/scan |\n|---|---:|---:|---:|---:|\n");
    printf("%zu scans x %d passes, lloc_real_t = %s\n%s", n, passes, sizeof(lloc_real_t) == 4 ? "float" : "double",
           hdr);
    if (md != NULL) {
        fprintf(md, "# Line extractor benchmark\n\n"
                    "Produced by `make bench` (tools/bench/bench_lines.c, -O2, float core):\n"
                    "`%s %s %s %d`\n\n"
                    "%zu scans of the MIT CSAIL log (SICK, 361 beams) x %d passes; the time of each\n"
                    "lloc_lines_extract() call (CLOCK_MONOTONIC), default configuration otherwise.\n\n%s",
                argv[0], argv[1], argv[2], passes, n, passes, hdr);
    }
    int rc = 0;
    for (int c = 0; c < 3; ++c) {
        lloc_lines_cfg_t cfg;
        lloc_lines_cfg_default(&cfg);
        cfg.algorithm = cfgs[c].algo;
        cfg.dynamic_threshold = cfgs[c].dyn;
        size_t k = 0, nseg = 0;
        for (int p = 0; p < passes; ++p) {
            for (size_t i = 0; i < n; ++i) {
                size_t ns = 0;
                const double t0 = now_us();
                const lloc_status_t st = lloc_lines_extract(&cfg, &scans[i], &work, seg, 128, &ns, NULL);
                t[k++] = now_us() - t0;
                if (st != LLOC_OK) {
                    fprintf(stderr, "scan %zu: %s\n", i, lloc_status_str(st));
                    rc = 1;
                }
                if (p == 0) {
                    nseg += ns;
                }
            }
        }
        qsort(t, k, sizeof *t, cmp_double);
        char row[256];
        snprintf(row, sizeof row, "| %s | %.1f | %.1f | %.1f | %.1f |\n", cfgs[c].name, t[k / 2], t[(k * 9) / 10],
                 t[k - 1], (double)nseg / (double)n);
        fputs(row, stdout);
        if (md != NULL) {
            fputs(row, md);
        }
    }
    if (md != NULL) {
        fprintf(md, "\nGoal (issue 3): <= 30 us median per 361-beam scan for each extractor.\n");
        fclose(md);
    }
    free(t);
    free(scans);
    return rc;
}
