/*
 * The fixed-point core (issue 16, docs/fixed-point.md) on a recorded localizer input file, as a
 * QEMU image for the Cortex-M3 (-M lm3s6965evb, no FPU; built with the F103's capacities and
 * flags) and, from the same source, as a host program (tio_stdio.c): `make fixed-bitexact`
 * (tests/target/test_qemu_fixed.py) runs both on the same input and requires the two outputs to be
 * byte for byte equal. Integer arithmetic has no libm excuse: any difference is a bug (undefined
 * behaviour, an implementation-defined shift, an uninitialised field, a 32/64-bit mix-up).
 *
 * Input: the LLQI file of the float image (llqi.h, the format in qemu_core_main.c; option 0x01, a
 * given map, is taken, and 0x10, no de-skew). The configuration is lloc_config_default with the
 * file's mode (and lines.deskew = 0 with option 0x10), converted by lloc_loc_fx_cfg_from_real
 * once at the start, as the host tool does before it writes a target's parameters; every cycle then
 * runs lloc_loc_fx_step (localizer_fx.h) on its inputs converted by lloc_loc_fx_input_from_real
 * (IEEE-754 basic operations only: correctly rounded on every core).
 *
 * Output "LLFO": u32 magic, u16 version=2, u16 0, u32 n_cycles, then the fixed configuration's two
 * chi-square thresholds (i64 Q40.24: they come from the C library's erf and log, the one place a
 * libm could differ); per cycle: i32 status, u32 flags, i32 x y theta (Q18.14 mm, BAM32), i64 P[9]
 * (Q40.24), u16 n_segments n_pairs n_updates, the lloc_lines_stats_t (9 x u16), u32 saturations of
 * the cycle; per segment i32 p1.x p1.y p2.x p2.y psi rho, i64 cov_psi2 cov_psi_rho cov_rho2 dpsi_db
 * drho_db, u16 n_points first_beam last_beam, i32 threshold; per pair u16 local map; per update
 * u8 kind, i16 result, i64 innov0 innov1 nis. Trailer: the counters (lloc_loc_counters_t, u32 each)
 * and u32 map lines. Little endian. Exit: LLOC_TIO_EXIT_* (tio.h).
 */
#include <stdint.h>
#include <string.h>

#include "lineloc/localizer_fx_real.h"
#include "lineloc/map_fx_real.h"
#include "llqi.h"
#include "tio.h"

#if defined(__arm__)
#include "qemu_semihost.h"
#endif

static lloc_config_t g_cfg;
static lloc_loc_fx_cfg_t g_fcfg;
static lloc_localizer_fx_t g_loc;
static lloc_loc_fx_diag_t g_diag;
static lloc_scan_t g_scan;
static lloc_fx_scan_t g_fscan;
static lloc_map_t g_map;
static lloc_fx_map_t g_fmap;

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

static void prv_put_cycle(const lloc_loc_fx_diag_t *d)
{
    lloc_tio_put_i32(d->status);
    lloc_tio_put_u32(d->flags);
    lloc_tio_put_i32(d->pose.x_mm_q14);
    lloc_tio_put_i32(d->pose.y_mm_q14);
    lloc_tio_put_i32(d->pose.theta_bam32);
    for (unsigned i = 0; i < 3u; ++i) {
        for (unsigned j = 0; j < 3u; ++j) {
            lloc_tio_put_i64(d->P[i][j]);
        }
    }
    lloc_tio_put_u16(d->n_segments);
    lloc_tio_put_u16(d->n_pairs);
    lloc_tio_put_u16(d->n_updates);
    const lloc_lines_stats_t *ls = &d->lines;
    const uint16_t c[9] = {ls->n_points, ls->n_invalid, ls->n_too_near, ls->n_too_far, ls->n_groups,
                           ls->n_groups_rejected, ls->n_short, ls->n_merged, ls->n_full};
    for (unsigned i = 0; i < 9u; ++i) {
        lloc_tio_put_u16(c[i]);
    }
    lloc_tio_put_u32(d->fx.n_overflow + d->fx.n_div_zero);
    for (uint16_t i = 0; i < d->n_segments; ++i) {
        prv_put_segment(&d->seg[i]);
    }
    for (uint16_t i = 0; i < d->n_pairs; ++i) {
        lloc_tio_put_u16(d->pairs[i].local_idx);
        lloc_tio_put_u16(d->pairs[i].map_idx);
    }
    for (uint16_t i = 0; i < d->n_updates; ++i) {
        const lloc_ekf_fx_rec_t *r = &d->upd[i].rec;
        lloc_tio_put(&r->kind, 1u);
        lloc_tio_put_u16((uint16_t)r->result);
        lloc_tio_put_i64(r->innov[0]);
        lloc_tio_put_i64(r->innov[1]);
        lloc_tio_put_i64(r->nis);
    }
}

/* The given map (option 0x01) into g_fmap; false when a row is refused. */
static bool prv_read_map(void)
{
    lloc_map_init(&g_map);
    const uint32_t rc = lloc_llqi_map(&g_map);
    if (rc == LLOC_TIO_EXIT_TRUNCATED) {
        lloc_tio_finish(rc);
    }
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    g_cfg.loc.map_source = LLOC_LOC_MAP_GIVEN;
    return rc == LLOC_TIO_EXIT_OK && lloc_map_fx_from_real(&g_map, &g_fmap, &fx) == LLOC_OK;
}

static void prv_init(const lloc_llqi_hdr_t *h)
{
    lloc_config_default(&g_cfg);
    g_cfg.loc.mode = h->mode;
    g_cfg.lines.deskew = (h->options & LLOC_LLQI_OPT_NO_DESKEW) != 0u ? 0u : 1u;  /* the default: on */
    if ((h->options & LLOC_LLQI_OPT_MAP) != 0u && !prv_read_map()) {
        prv_fail("qemu_fixed: a map row was refused\n", LLOC_TIO_EXIT_BAD_REC);
    }
    const lloc_pose_t p0 = {(lloc_real_t)h->pose0[0], (lloc_real_t)h->pose0[1], (lloc_real_t)h->pose0[2]};
    lloc_fx_pose_t fp0;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    if (lloc_loc_fx_cfg_from_real(&g_cfg, &g_fcfg, NULL) != LLOC_OK || lloc_fx_pose_from_real(&p0, &fp0, &fx) != LLOC_OK ||
        lloc_loc_fx_init(&g_loc, &g_fcfg, &fp0) != LLOC_OK ||
        ((h->options & LLOC_LLQI_OPT_MAP) != 0u && lloc_loc_fx_set_map(&g_loc, &g_fmap) != LLOC_OK)) {
        prv_fail("qemu_fixed: the configuration, pose0 or map was refused\n", LLOC_TIO_EXIT_INIT);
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
    if (hrc != LLOC_TIO_EXIT_OK || (h.options & ~(LLOC_LLQI_OPT_MAP | LLOC_LLQI_OPT_NO_DESKEW)) != 0u) {
        prv_fail("qemu_fixed: bad input header (options 0x01, a map, and 0x10 are taken)\n",
                 hrc != 0u ? hrc : LLOC_TIO_EXIT_HEADER);
    }
    prv_init(&h);
    lloc_tio_put("LLFO", 4u);
    lloc_tio_put_u16(2u);
    lloc_tio_put_u16(0u);
    lloc_tio_put_u32(h.n_cycles);
    lloc_tio_put_i64(g_fcfg.ekf.gate_chi2_1);
    lloc_tio_put_i64(g_fcfg.ekf.gate_chi2_2);
    for (uint32_t k = 0; k < h.n_cycles; ++k) {
        lloc_loc_input_t in;
        const uint32_t rc = lloc_llqi_cycle(&in, &g_scan);
        if (rc != LLOC_TIO_EXIT_OK) {
            prv_fail("qemu_fixed: bad or truncated cycle record\n", rc);
        }
        lloc_loc_fx_input_t fin;
        if (lloc_loc_fx_input_from_real(&in, &g_fscan, &fin) != LLOC_OK) {
            prv_fail("qemu_fixed: a non-finite scan geometry or heading\n", LLOC_TIO_EXIT_BAD_REC);
        }
        lloc_qemu_mark_begin(k);
        const lloc_status_t st = lloc_loc_fx_step(&g_loc, &fin, &g_diag);
        lloc_qemu_mark_end(k);
        (void)st;  /* in the record (diag.status) */
        prv_put_cycle(&g_diag);
    }
    uint32_t cnt[sizeof(lloc_loc_counters_t) / sizeof(uint32_t)];
    memcpy(cnt, &g_loc.cnt, sizeof cnt);
    for (size_t i = 0; i < sizeof cnt / sizeof cnt[0]; ++i) {
        lloc_tio_put_u32(cnt[i]);
    }
    lloc_tio_put_u32(g_loc.map.n);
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
