/*
 * Executed Cortex-M3 instructions of the line extractors, float (soft float) and fixed point, on
 * the same scans (`make fixed-m3-bench`, docs/fixed-point.md "Instructions on the M3"): a QEMU
 * image for -M lm3s6965evb (a true Cortex-M3) built with the F103's capacities and flags. For each
 * scan of the generated header (tools/fixed/gen_m3_scans.py) it calls lloc_lines_extract between
 * the markers 2k and lloc_lines_fx_extract between the markers 2k + 1; the counting plugin
 * (tools/qemu/insn_count.c) writes one count per marker pair. Exit status: 0, or 1 when the two
 * extractors did not find the same number of segments on a scan, 2 on an error status.
 */
#include <string.h>

#include "lineloc/lines.h"
#include "lineloc/lines_fx.h"
#include "qemu_semihost.h"
#include BENCH_SCANS_H

int main(void);

void lloc_qemu_fault(void)
{
    lloc_semi_say("bench_m3: fault\n");
    lloc_semi_exit(99u);
}

__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }

static lloc_scan_t g_scan;
static lloc_fx_scan_t g_fscan;
static lloc_lines_work_t g_work;
static lloc_lines_fx_work_t g_fwork;
static lloc_segment_t g_seg[32];
static lloc_fx_segment_t g_fseg[32];

int main(void)
{
    lloc_lines_cfg_t cfg;
    lloc_lines_fx_cfg_t fcfg;
    lloc_lines_cfg_default(&cfg);
    lloc_lines_fx_cfg_default(&fcfg);
    lloc_lines_work_init(&g_work);
    uint32_t rc = 0u;
    g_scan.n_beams = (uint16_t)BENCH_N_BEAMS;
    g_scan.start_angle_rad = -1.57079632679489662f;
    g_scan.increment_rad = 3.14159265358979324f / (float)(BENCH_N_BEAMS - 1u);
    g_fscan.n_beams = (uint16_t)BENCH_N_BEAMS;
    g_fscan.start_bam32 = -LLOC_BAM32_QUARTER;
    g_fscan.increment_turn_q48 = (LLOC_Q48_TURN / 2 + (int64_t)(BENCH_N_BEAMS - 1u) / 2) / (int64_t)(BENCH_N_BEAMS - 1u);
    for (uint32_t k = 0u; k < BENCH_N_SCANS; ++k) {
        (void)memcpy(g_scan.range_mm, bench_mm[k], sizeof bench_mm[k]);
        (void)memcpy(g_scan.status, bench_status[k], sizeof bench_status[k]);
        (void)memcpy(g_fscan.range_mm, bench_mm[k], sizeof bench_mm[k]);
        (void)memcpy(g_fscan.status, bench_status[k], sizeof bench_status[k]);
        size_t n = 0u;
        size_t nf = 0u;
        lloc_qemu_mark_begin(2u * k);
        const lloc_status_t s1 = lloc_lines_extract(&cfg, &g_scan, &g_work, g_seg, 32u, &n, NULL);
        lloc_qemu_mark_end(2u * k);
        lloc_qemu_mark_begin(2u * k + 1u);
        const lloc_status_t s2 = lloc_lines_fx_extract(&fcfg, &g_fscan, &g_fwork, g_fseg, 32u, &nf, NULL, NULL);
        lloc_qemu_mark_end(2u * k + 1u);
        if ((s1 != LLOC_OK && s1 != LLOC_ERR_FULL) || (s2 != LLOC_OK && s2 != LLOC_ERR_FULL)) {
            rc = 2u;
        } else if (n != nf && rc == 0u) {
            rc = 1u;
        }
    }
    lloc_semi_exit(rc);
    return 0;
}
