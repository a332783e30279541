/*
 * QEMU image (Cortex-M4F, qemu-system-arm -M netduinoplus2): instructions executed by the global-
 * localization search (reloc.h) on the scenes of scenes.h (gen_scenes.c), at the default
 * configuration. run.sh builds and runs it; docs/reloc.md "Work budget" cites the figures.
 *
 * Each measured call is bracketed by lloc_qemu_mark_begin/_end; the counting plugin
 * (tools/qemu/insn_count.c) writes one count per bracket, in the order of the lines printed here
 * over semihosting (report.py joins the two):
 *   libm NAME                   1000 calls of NAME; NAME "loop" is the loop alone
 *   score SCENE UNITS           one lloc_reloc_score at the true pose
 *   start SCENE                 lloc_reloc_start
 *   step SCENE K UNITS STATUS GEN  step K (from 1) of a static robot at the true pose, until
 *                               FOUND; GEN 1 while the generation is still under way
 * Lines starting with '#' have no count ("# budget_ops N").
 *
 * Built with -DLLOC_BENCH_PART=P (run.sh's parts, one build per part): the markers are inside
 * reloc.c around part P instead (run.sh patches a copy), only the building runs, and the units
 * every part spent are printed at the end: "# part P UNITS".
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "lineloc/reloc.h"
#include "qemu_semihost.h"

#if !defined(__arm__)
#error "a Cortex-M test image (arm-none-eabi-gcc)"
#endif

typedef struct {
    const char *name;
    const lloc_segment_t *walls;  /* the map, world frame */
    int n_walls;
    const lloc_segment_t *seg;    /* what the robot sees, robot frame */
    size_t n_seg;
    const uint16_t *range_mm;
    const uint8_t *status;
    uint16_t n_beams;
    lloc_real_t start_angle_rad;
    lloc_real_t increment_rad;
    lloc_pose_t truth;
    lloc_pose_t mount;            /* the LRF in the robot frame */
    bool has_heading;
    lloc_reloc_heading_t heading; /* the camera, when has_heading */
} bench_scene_t;

#include "scenes.h"

#define BENCH_MAX_STEPS 2000  /* a scene not FOUND by then fails the run */
#define BENCH_LIBM_CALLS 1000

/* ---- semihosting: tests/target/qemu_semihost.h (the marks and the fault hook too) ---------- */
int main(void);

static void prv_fail(const char *why)
{
    lloc_semi_say(why);
    lloc_semi_exit(1u);
}

/* the vector table of tests/target/qemu_startup.s points here */
void lloc_qemu_fault(void)
{
    prv_fail("bench_reloc: fault\n");
}

/* The plugin counts from the entry of _begin to the entry of _end. noipa: keep the calls. */
__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }

/* ---- output lines (no printf: it would bring newlib's stdio and its heap into the image) ---- */
typedef struct {
    char buf[96];
    size_t n;
} prv_line_t;

static void prv_add_s(prv_line_t *l, const char *s)
{
    while (*s != '\0' && l->n + 2u < sizeof l->buf) {
        l->buf[l->n++] = *s++;
    }
}

static void prv_add_u(prv_line_t *l, uint32_t v)
{
    char digits[10];
    size_t n = 0;
    do {
        digits[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    prv_add_s(l, " ");
    while (n > 0u && l->n + 2u < sizeof l->buf) {
        l->buf[l->n++] = digits[--n];
    }
}

static void prv_say(prv_line_t *l)
{
    l->buf[l->n++] = '\n';
    l->buf[l->n] = '\0';
    lloc_semi_say(l->buf);
    l->n = 0;
}

/* ---- the search on one scene ----------------------------------------------------------------- */
static lloc_map_t g_map;
static lloc_reloc_t g_reloc;
static lloc_scan_t g_scan;
static uint32_t g_mark;

/* Parts mode (-DLLOC_BENCH_PART=P): the markers are in reloc_parts.c, none around the calls. */
#ifdef LLOC_BENCH_PART
#define PRV_PARTS true
#else
#define PRV_PARTS false
#endif

static void prv_begin(void)
{
    if (!PRV_PARTS) {
        lloc_qemu_mark_begin(g_mark);
    }
}

static void prv_end(void)
{
    if (!PRV_PARTS) {
        lloc_qemu_mark_end(g_mark++);
    }
}

static void prv_load(const bench_scene_t *s)
{
    lloc_map_init(&g_map);
    size_t added = 0;
    if (lloc_map_load(&g_map, s->walls, (size_t)s->n_walls, LLOC_R(0.01), &added) != LLOC_OK ||
        added != (size_t)s->n_walls) {
        prv_fail("bench_reloc: map not loaded (LLOC_CFG_MAX_MAP_LINES?)\n");
    }
    memset(&g_scan, 0, sizeof g_scan);
    g_scan.n_beams = s->n_beams;
    g_scan.start_angle_rad = s->start_angle_rad;
    g_scan.increment_rad = s->increment_rad;
    memcpy(g_scan.range_mm, s->range_mm, s->n_beams * sizeof s->range_mm[0]);
    memcpy(g_scan.status, s->status, s->n_beams * sizeof s->status[0]);
}

static void prv_run(const lloc_reloc_cfg_t *cfg, const bench_scene_t *s)
{
    prv_line_t line = {.n = 0};
    prv_load(s);

    lloc_real_t match = LLOC_R(0.0), through = LLOC_R(0.0);
    uint32_t units = 0;
    prv_begin();
    lloc_reloc_score(cfg, &g_map, &s->truth, s->seg, s->n_seg, &g_scan, &s->mount, &match, &through, &units);
    prv_end();
    prv_add_s(&line, "score ");
    prv_add_s(&line, s->name);
    prv_add_u(&line, units);
    prv_say(&line);

    prv_begin();
    const lloc_status_t started = lloc_reloc_start(&g_reloc, cfg, &g_map);
    prv_end();
    if (started != LLOC_OK) {
        prv_fail("bench_reloc: lloc_reloc_start refused the map\n");
    }
    prv_add_s(&line, "start ");
    prv_add_s(&line, s->name);
    prv_say(&line);

    const lloc_reloc_heading_t *heading = s->has_heading ? &s->heading : NULL;
    lloc_reloc_result_t out = {.status = LLOC_RELOC_SEARCHING};
    for (uint32_t k = 1u; out.status != LLOC_RELOC_FOUND; ++k) {
        if (k > BENCH_MAX_STEPS) {
            prv_fail("bench_reloc: not FOUND\n");
        }
        prv_begin();
        const lloc_status_t st = lloc_reloc_step(&g_reloc, cfg, &g_map, s->seg, s->n_seg, &g_scan, &s->mount,
                                                 NULL, heading, &out);
        prv_end();
        if (st != LLOC_OK) {
            prv_fail("bench_reloc: lloc_reloc_step failed\n");
        }
        prv_add_s(&line, "step ");
        prv_add_s(&line, s->name);
        prv_add_u(&line, k);
        prv_add_u(&line, out.ops);
        prv_add_u(&line, out.status);
        prv_add_u(&line, g_reloc.gen_active);
        prv_say(&line);
    }
}

/* ---- library calls: 1000 of each, x through [0.1, 12.4]; the sum keeps the calls ------------ */
static volatile float g_sink;

#define PRV_LIBM(label, expr)                                  \
    do {                                                       \
        float acc = 0.0f, x = 0.1f;                            \
        lloc_qemu_mark_begin(g_mark);                          \
        for (int k = 0; k < BENCH_LIBM_CALLS; ++k) {           \
            acc += (expr);                                     \
            x += 0.0123f;                                      \
        }                                                      \
        lloc_qemu_mark_end(g_mark++);                          \
        g_sink = acc;                                          \
        prv_add_s(&line, "libm " label);                       \
        prv_say(&line);                                        \
    } while (0)

static void prv_libm(void)
{
    prv_line_t line = {.n = 0};
    PRV_LIBM("loop", x);
    PRV_LIBM("sinf", sinf(x));
    PRV_LIBM("cosf", cosf(x));
    PRV_LIBM("atan2f", atan2f(x, 1.0f - x));
    PRV_LIBM("sqrtf", sqrtf(x));
}

/* reloc_parts.c adds each part's units here (parts mode) */
extern uint32_t lloc_bench_part_units[4];
uint32_t lloc_bench_part_units[4];

static void prv_parts(const lloc_reloc_cfg_t *cfg)
{
    prv_run(cfg, &bldg_scene);
    prv_line_t line = {.n = 0};
    for (uint32_t p = 0u; p < 4u; ++p) {
        prv_add_s(&line, "# part");
        prv_add_u(&line, p);
        prv_add_u(&line, lloc_bench_part_units[p]);
        prv_say(&line);
    }
}

int main(void)
{
    lloc_reloc_cfg_t cfg;
    lloc_reloc_cfg_default(&cfg);
    prv_line_t line = {.n = 0};
    prv_add_s(&line, "# budget_ops");
    prv_add_u(&line, cfg.budget_ops);
    prv_say(&line);
    if (PRV_PARTS) {
        prv_parts(&cfg);
    } else {
        prv_libm();
        for (size_t k = 0; k < sizeof bench_scenes / sizeof bench_scenes[0]; ++k) {
            prv_run(&cfg, bench_scenes[k]);
        }
    }
    lloc_semi_exit(0u);
    return 0;
}
