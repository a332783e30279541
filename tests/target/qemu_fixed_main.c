/*
 * The fixed-point core (issue 16, docs/fixed-point.md) on a recorded localizer input file, as a
 * QEMU image for the Cortex-M3 (-M lm3s6965evb, no FPU; built with the F103's capacities and
 * flags) and, from the same source, as a host program (tio_stdio.c): `make fixed-bitexact`
 * (tests/target/test_qemu_fixed.py) runs both on the same input and requires the two outputs to be
 * byte for byte equal. Integer arithmetic has no libm excuse: any difference is a bug (undefined
 * behaviour, an implementation-defined shift, an uninitialised field, a 32/64-bit mix-up).
 *
 * Input: the LLQI file of the float image (llqi.h, the format in qemu_core_main.c). Each scan goes
 * through lloc_fx_scan_from_real (the f32 geometry to BAM32 and Q16.48 turns: IEEE-754 basic
 * operations only, correctly rounded on every core) and lloc_lines_fx_extract with the defaults.
 *
 * Output "LLFO": u32 magic, u16 version=1, u16 0, u32 n_cycles; per cycle u8 has_scan, and for a
 * scan: i32 status, u16 n_segments, the lloc_lines_stats_t (9 x u16), lloc_fx_stats_t (2 x u32), then
 * per segment: i32 p1.x p1.y p2.x p2.y psi rho (Q18.14 mm, BAM32), i64 cov_psi2 cov_psi_rho cov_rho2
 * dpsi_db drho_db, u16 n_points first_beam last_beam, i32 threshold. Little endian.
 * Exit: LLOC_TIO_EXIT_* (tio.h).
 */
#include <stdint.h>
#include <string.h>

#include "lineloc/fixed_real.h"
#include "lineloc/lines_fx.h"
#include "llqi.h"
#include "tio.h"

#if defined(__arm__)
#include "qemu_semihost.h"
#endif

#define PRV_MAX_SEG 32u

static lloc_scan_t g_scan;
static lloc_fx_scan_t g_fscan;
static lloc_lines_fx_work_t g_work;
static lloc_fx_segment_t g_seg[PRV_MAX_SEG];

#if defined(__arm__)
int main(void);
void lloc_qemu_fault(void)
{
    lloc_tio_say("qemu_fixed: fault\n");
    lloc_tio_finish(LLOC_TIO_EXIT_FAULT);
}
/* instruction-count markers around each cycle (tools/qemu/insn_count.c) */
__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }
#else
static void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
static void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }
#endif

static void prv_fail(const char *msg, uint32_t code)
{
    lloc_tio_say(msg);
    lloc_tio_finish(code);
}

static void prv_put_segment(const lloc_fx_segment_t *s)
{
    const int32_t w[6] = {s->p1.x_mm_q14, s->p1.y_mm_q14, s->p2.x_mm_q14, s->p2.y_mm_q14, s->psi_bam32, s->rho_mm_q14};
    for (unsigned i = 0; i < 6u; ++i) {
        lloc_tio_put_i32(w[i]);
    }
    const int64_t c[5] = {s->cov_psi2_q50, s->cov_psi_rho_q40, s->cov_rho2_q28, s->dpsi_db_q40, s->drho_db_q30};
    for (unsigned i = 0; i < 5u; ++i) {
        lloc_tio_put_i64(c[i]);
    }
    lloc_tio_put_u16(s->n_points);
    lloc_tio_put_u16(s->first_beam);
    lloc_tio_put_u16(s->last_beam);
    lloc_tio_put_i32(s->threshold_mm_q14);
}

static void prv_scan(const lloc_lines_fx_cfg_t *cfg, const lloc_scan_t *scan, uint32_t k)
{
    lloc_lines_stats_t ls;
    lloc_fx_stats_t fx;
    size_t n = 0u;
    (void)memset(&ls, 0, sizeof ls);
    lloc_fx_stats_reset(&fx);
    lloc_status_t st = lloc_fx_scan_from_real(scan, &g_fscan);
    if (st == LLOC_OK) {
        lloc_qemu_mark_begin(k);
        st = lloc_lines_fx_extract(cfg, &g_fscan, &g_work, g_seg, PRV_MAX_SEG, &n, &ls, &fx);
        lloc_qemu_mark_end(k);
    }
    lloc_tio_put_i32(st);
    lloc_tio_put_u16((uint16_t)n);
    const uint16_t c[9] = {ls.n_points, ls.n_invalid, ls.n_too_near, ls.n_too_far, ls.n_groups,
                           ls.n_groups_rejected, ls.n_short, ls.n_merged, ls.n_full};
    for (unsigned i = 0; i < 9u; ++i) {
        lloc_tio_put_u16(c[i]);
    }
    lloc_tio_put_u32(fx.n_overflow);
    lloc_tio_put_u32(fx.n_div_zero);
    for (size_t i = 0; i < n; ++i) {
        prv_put_segment(&g_seg[i]);
    }
}

static void prv_run(void)
{
    const char *in_name = NULL;
    const char *out_name = NULL;
    if (!lloc_tio_names(&in_name, &out_name)) {
        prv_fail("qemu_fixed: usage: IN OUT\n", LLOC_TIO_EXIT_CMDLINE);
    }
    const uint32_t orc = lloc_tio_open(in_name, out_name);
    if (orc != LLOC_TIO_EXIT_OK) {
        prv_fail("qemu_fixed: cannot open a file\n", orc);
    }
    uint8_t first[12];
    lloc_llqi_hdr_t h;
    if (!lloc_tio_read(first, sizeof first)) {
        lloc_tio_finish(LLOC_TIO_EXIT_TRUNCATED);
    }
    const uint32_t hrc = lloc_llqi_header(first, &h);
    if (hrc != LLOC_TIO_EXIT_OK || h.options != 0u) {
        prv_fail("qemu_fixed: bad input header (no options are taken)\n", hrc != 0u ? hrc : LLOC_TIO_EXIT_HEADER);
    }
    lloc_lines_fx_cfg_t cfg;
    lloc_lines_fx_cfg_default(&cfg);
    lloc_tio_put("LLFO", 4u);
    lloc_tio_put_u16(1u);
    lloc_tio_put_u16(0u);
    lloc_tio_put_u32(h.n_cycles);
    for (uint32_t k = 0; k < h.n_cycles; ++k) {
        lloc_loc_input_t in;
        const uint32_t rc = lloc_llqi_cycle(&in, &g_scan);
        if (rc != LLOC_TIO_EXIT_OK) {
            prv_fail("qemu_fixed: bad or truncated cycle record\n", rc);
        }
        const uint8_t has_scan = in.scan != NULL ? 1u : 0u;
        lloc_tio_put(&has_scan, 1u);
        if (in.scan != NULL) {
            prv_scan(&cfg, in.scan, k);
        }
    }
    lloc_tio_finish(LLOC_TIO_EXIT_OK);
}

#if defined(__arm__)
int main(void)
{
    prv_run();
    return 0;
}
#else
void lloc_tio_set_args(int argc, char **argv);
int main(int argc, char **argv)
{
    lloc_tio_set_args(argc, argv);
    prv_run();
    return 0;
}
#endif
