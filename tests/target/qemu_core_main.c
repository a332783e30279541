/*
 * QEMU test image: the real localizer core (every firmware/core/src file, built for the target) on a
 * recorded input file read over semihosting, its estimates written back to an output file.
 * Runs on qemu-system-arm -M netduinoplus2 (Cortex-M4F build) and -M lm3s6965evb (Cortex-M3
 * build); see docs/targets.md "Running the core under QEMU".
 *
 * It calls lloc_loc_init / lloc_loc_step exactly as the host shim host/csrc/lloc_host_loc.c
 * does (defaults from lloc_config_default, the mode from the file, lloc_config_validate, pose0
 * from the file; per cycle the same lloc_loc_input_t), so the output can be compared with
 * lineloc.localizer.Localizer on the same input.
 *
 * Semihosting command line (-semihosting-config ...,arg=NAME,arg=IN,arg=OUT): the input and the
 * output file names. Exit code (SYS_EXIT_EXTENDED): 0 done, else LLOC_TIO_EXIT_* (tio.h).
 *
 * File formats: all little endian, no padding; tests/target/qemu_io.py writes and reads them.
 *   input  header (24 B): "LLQI" u16 version=1, u8 mode (LLOC_LOC_MODE_*), u8 options, u32 n_cycles,
 *                         f32 pose0 x_m y_m theta_rad
 *          options bits:  1 a given map follows: u32 n, n x 9 f32 world rows (lloc_map_add_row:
 *                           x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb), map_source GIVEN
 *                         2 loc.start_unknown = 1 (start LOST and search the given map)
 *                         4 a u32 reloc.budget_ops follows (after the map, if any)
 *                        16 lines.deskew = 0 (as the fixed-point image runs: the cycle-cost comparison)
 *                         8 the image's built-in map (flash, with its spatial index) is attached
 *                           (lloc_map_attach), map_source GIVEN; an image without one exits
 *                           LLOC_TIO_EXIT_HEADER
 *          per cycle:     u64 t_us, u32 left_raw, u32 right_raw, u8 has_scan, u8 has_heading,
 *                         u16 n_beams,
 *                         [has_scan]    u64 scan_t_us, f32 start_rad, f32 inc_rad,
 *                                       u16 range_mm[n_beams], u8 status[n_beams]
 *                         [has_heading] u64 heading_t_us, f32 heading_rad, f32 heading_var_rad2
 *   output header (12 B): "LLQO" u16 version=1, u16 sizeof(lloc_real_t), u32 n_cycles
 *          per cycle (72 B): i32 status, u32 flags, f32 x y theta, f32 P[3][3] (row major),
 *                         f32 scan_frac, u16 n_segments segments_dropped n_pairs n_updates,
 *                         u32 lines_fused_total
 *          trailer:       u32 counters[N] (lloc_loc_counters_t order, N of its uint32_t), u32 n_map,
 *                         n_map x f32 (x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb)
 *   libm probe input:     "LLQM" u16 version=1, u16 0, u32 n, then n x (f32 a, f32 b)
 *   libm probe output:    "LLQN" u16 version=1, u16 7, u32 n, then n x f32 (sinf(a) cosf(a)
 *                         atan2f(b, a) sqrtf(|a|) logf(|a|) erff(a) floorf(a)): the math
 *                         functions the core calls, to show where target and host libm differ.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "lineloc/localizer.h"
#include "llqi.h"
#include "qemu_semihost.h"
#include "tio.h"

#if !defined(__arm__)
#error "a Cortex-M test image (arm-none-eabi-gcc)"
#endif

/* exit codes: tio.h (LLOC_TIO_EXIT_*) */

int main(void);

/* Fault handlers (the vector table in qemu_startup.s points here): say so and exit, never hang. */
void lloc_qemu_fault(void)
{
    lloc_tio_say("qemu_core: fault\n");
    lloc_tio_finish(LLOC_TIO_EXIT_FAULT);
}

/* Markers around lloc_loc_step for the instruction counter (tools/qemu/insn_count.c counts the
 * instructions from the entry of _begin to the entry of _end). noipa: keep the calls. */
__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t cycle) { (void)cycle; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t cycle) { (void)cycle; }

static void prv_put_f32(lloc_real_t v) { lloc_tio_put(&v, 4u); }

_Static_assert(sizeof(lloc_real_t) == sizeof(float), "the target image is the float build");
#define PRV_N_COUNTERS (sizeof(lloc_loc_counters_t) / sizeof(uint32_t))
_Static_assert(sizeof(lloc_loc_counters_t) == PRV_N_COUNTERS * sizeof(uint32_t), "counters layout");

/* Everything big is static (the localizer is ~36 kB: not on the stack). File-scope state is
 * allowed here: this is the image's main.c wiring. */
static lloc_config_t g_cfg;
static lloc_localizer_t g_loc;
static lloc_loc_diag_t g_diag;
static lloc_scan_t g_scan;
static lloc_map_t g_map;

#ifdef LLOC_QEMU_BUILTIN_MAP
/* prv_builtin_lines[], prv_builtin_n and prv_builtin_grid: a building's map and its spatial index
 * as const data (flash), written by tools/qemu/count_insns.py --write-builtin-map */
#include LLOC_QEMU_BUILTIN_MAP
#endif

static void prv_put_diag(const lloc_loc_diag_t *d, lloc_status_t st)
{
    lloc_tio_put_u32((uint32_t)st);
    lloc_tio_put_u32(d->flags);
    prv_put_f32(d->pose.x_m);
    prv_put_f32(d->pose.y_m);
    prv_put_f32(d->pose.theta_rad);
    for (unsigned i = 0; i < LLOC_NX; ++i) {
        for (unsigned j = 0; j < LLOC_NX; ++j) {
            prv_put_f32(d->P[i][j]);
        }
    }
    prv_put_f32(d->scan_frac);
    lloc_tio_put_u16(d->n_segments);
    lloc_tio_put_u16(d->segments_dropped);
    lloc_tio_put_u16(d->n_pairs);
    lloc_tio_put_u16(d->n_updates);
    lloc_tio_put_u32(d->counters.lines_fused);
}

static uint32_t prv_libm_probe(uint32_t n)
{
    lloc_tio_put("LLQN", 4u);
    lloc_tio_put_u16(1u);
    lloc_tio_put_u16(7u);
    lloc_tio_put_u32(n);
    for (uint32_t i = 0; i < n; ++i) {
        uint8_t ab[8];
        if (!lloc_tio_read(ab, sizeof ab)) {
            return LLOC_TIO_EXIT_TRUNCATED;
        }
        const float a = lloc_tio_f32(ab);
        const float b = lloc_tio_f32(ab + 4);
        const float r[7] = {sinf(a), cosf(a), atan2f(b, a), sqrtf(fabsf(a)), logf(fabsf(a)), erff(a),
                            floorf(a)};
        lloc_tio_put(r, sizeof r);
    }
    return LLOC_TIO_EXIT_OK;
}

static void prv_fail(const char *msg, uint32_t code)
{
    lloc_tio_say(msg);
    lloc_tio_finish(code);
}

/* The given map's rows into g_map (after the header). */
static void prv_read_map(void)
{
    const uint32_t rc = lloc_llqi_map(&g_map);
    if (rc == LLOC_TIO_EXIT_BAD_REC) {
        prv_fail("qemu_core: a map row was refused (or the map is full)\n", rc);
    } else if (rc != LLOC_TIO_EXIT_OK) {
        lloc_tio_finish(rc);
    }
    g_cfg.loc.map_source = LLOC_LOC_MAP_GIVEN;
}

/* The options after the header: the maps, the search's start and budget. */
static void prv_options(uint32_t opts)
{
    lloc_map_init(&g_map);
    if ((opts & LLOC_LLQI_OPT_MAP) != 0u) {
        prv_read_map();
    }
    if ((opts & LLOC_LLQI_OPT_BUILTIN_MAP) != 0u) {
#ifdef LLOC_QEMU_BUILTIN_MAP
        if ((opts & LLOC_LLQI_OPT_MAP) != 0u || lloc_map_attach(&g_map, prv_builtin_lines, prv_builtin_n,
                                                                &prv_builtin_grid) != LLOC_OK) {
            prv_fail("qemu_core: the built-in map was refused\n", LLOC_TIO_EXIT_BAD_REC);
        }
        g_cfg.loc.map_source = LLOC_LOC_MAP_GIVEN;
#else
        prv_fail("qemu_core: this image has no built-in map\n", LLOC_TIO_EXIT_HEADER);
#endif
    }
    if ((opts & LLOC_LLQI_OPT_NO_DESKEW) != 0u) {
        g_cfg.lines.deskew = 0u;
    }
    if ((opts & LLOC_LLQI_OPT_START_UNKNOWN) != 0u) {
#if defined(LLOC_CFG_RELOC)  /* loc.start_unknown came with the search (a core before it: refused) */
        g_cfg.loc.start_unknown = 1u;
#else
        lloc_tio_finish(LLOC_TIO_EXIT_HEADER);
#endif
    }
    if ((opts & LLOC_LLQI_OPT_BUDGET) != 0u) {
        uint8_t b[4];
        if (!lloc_tio_read(b, sizeof b)) {
            lloc_tio_finish(LLOC_TIO_EXIT_TRUNCATED);
        }
#if defined(LLOC_CFG_RELOC) && LLOC_CFG_RELOC
        g_cfg.reloc.budget_ops = lloc_tio_u32(b);
#endif
    }
}

static void prv_put_trailer(void)
{
    uint32_t cnt[PRV_N_COUNTERS];
    memcpy(cnt, &g_loc.cnt, sizeof cnt);  /* all uint32_t, in declaration order */
    for (unsigned i = 0; i < PRV_N_COUNTERS; ++i) {
        lloc_tio_put_u32(cnt[i]);
    }
    const lloc_map_t *m = lloc_loc_map(&g_loc);
    lloc_tio_put_u32((uint32_t)m->n);
    for (uint32_t i = 0; i < (uint32_t)m->n; ++i) {
        const lloc_segment_t *s = &lloc_map_lines(m)[i];
        const lloc_real_t row[9] = {s->p1.x_m, s->p1.y_m, s->p2.x_m, s->p2.y_m, s->line.angle_rad,
                                    s->line.dist_m, s->line.cov.aa, s->line.cov.ab, s->line.cov.bb};
        for (unsigned j = 0; j < 9u; ++j) {
            prv_put_f32(row[j]);
        }
    }
}

int main(void)
{
    const char *in_name = NULL;
    const char *out_name = NULL;
    if (!lloc_tio_names(&in_name, &out_name)) {
        prv_fail("qemu_core: usage: -semihosting-config ...,arg=qemu_core,arg=IN,arg=OUT\n", LLOC_TIO_EXIT_CMDLINE);
    }
    const uint32_t orc = lloc_tio_open(in_name, out_name);
    if (orc != LLOC_TIO_EXIT_OK) {
        prv_fail(orc == LLOC_TIO_EXIT_OPEN_IN ? "qemu_core: cannot open the input file\n"
                                              : "qemu_core: cannot open the output file\n", orc);
    }
    uint8_t hdr[12];
    if (!lloc_tio_read(hdr, sizeof hdr)) {
        lloc_tio_finish(LLOC_TIO_EXIT_TRUNCATED);
    }
    if (memcmp(hdr, "LLQM", 4) == 0 && lloc_tio_u16(hdr + 4) == 1u) {
        lloc_tio_finish(prv_libm_probe(lloc_tio_u32(hdr + 8)));
    }
    lloc_llqi_hdr_t h;
    const uint32_t hrc = lloc_llqi_header(hdr, &h);
    if (hrc != LLOC_TIO_EXIT_OK) {
        prv_fail("qemu_core: bad input header\n", hrc);
    }
    const lloc_pose_t pose0 = {(lloc_real_t)h.pose0[0], (lloc_real_t)h.pose0[1], (lloc_real_t)h.pose0[2]};

    /* as lloc_host_loc_defaults + param loc.mode + lloc_host_loc_init */
    lloc_config_default(&g_cfg);
    g_cfg.loc.mode = h.mode;
    prv_options(h.options);
    const char *bad = NULL;
    if (lloc_config_validate(&g_cfg, &bad) != LLOC_OK || lloc_loc_init(&g_loc, &g_cfg, &pose0) != LLOC_OK ||
        ((h.options & (LLOC_LLQI_OPT_MAP | LLOC_LLQI_OPT_BUILTIN_MAP)) != 0u &&
         lloc_loc_set_map(&g_loc, &g_map) != LLOC_OK)) {
        prv_fail("qemu_core: lloc_loc_init refused the configuration or pose0\n", LLOC_TIO_EXIT_INIT);
    }

    lloc_tio_put("LLQO", 4u);
    lloc_tio_put_u16(1u);
    lloc_tio_put_u16((uint16_t)sizeof(lloc_real_t));
    lloc_tio_put_u32(h.n_cycles);
    for (uint32_t k = 0; k < h.n_cycles; ++k) {
        lloc_loc_input_t in;
        const uint32_t rc = lloc_llqi_cycle(&in, &g_scan);
        if (rc != LLOC_TIO_EXIT_OK) {
            prv_fail("qemu_core: bad or truncated cycle record\n", rc);
        }
        lloc_qemu_mark_begin(k);
        const lloc_status_t st = lloc_loc_step(&g_loc, &in, &g_diag);
        lloc_qemu_mark_end(k);
        prv_put_diag(&g_diag, st);
    }
    prv_put_trailer();
    lloc_tio_finish(LLOC_TIO_EXIT_OK);
    return 0;
}
