/* The RAM the firmware application needs, checked on the host (docs/app.md, "Memory"): the
 * compile-time capacities of the stm32f4 port (here) and of the stm32f1 port (support/
 * ram_budget_f1.c) against the budgets below, so a member that grows fails `make test` before any
 * cross build does. The program prints the parts, largest first: the RAM report. The cross-built
 * images are measured by `make firmware` (their port fragments fail over budget). */
#include "../../firmware/ports/stm32f4/f4_caps.h" /* the stm32f4 port's capacities (port.mk F4_CAPS) */

#include <stdio.h>

#include "ram_budget_f1.h"
#include "test_util.h"

#include "lineloc/app.h"
#include "lineloc/app_state.h"

/* Budgets of sizeof(lloc_app_t), docs/app.md "Memory". F4: 64 KiB RAM of the chip's 128 KiB
 * (issue 13 let it grow from 32 to 40 KiB for the global localization, issue 14 to 64 KiB for
 * building maps of 2048 lines: the search's index over them, 20 KiB; docs/targets.md) = this +
 * stack (4 KiB) + the port's DMA/UART rings (2.2 KiB) + a margin. F1: 20 KiB = this + stack (2 KiB) + the port's buffers (2.3 KiB): the
 * image check (port.mk) has 8 B left at this budget (issue 14's map-request counters took 12 B, host
 * sizeof 16,208 B; the F1 has no map store, LLOC_CFG_MAP_STORE 0). */
#define RAM_BUDGET_APP_F4_B 57344u
#define RAM_BUDGET_APP_F1_B 16208u

#define PRV_A(m) {"app." #m, sizeof(((lloc_app_t *)0)->m)}
#define PRV_L(m) {"loc." #m, sizeof(((lloc_localizer_t *)0)->m)}
#define PRV_D(m) {"diag." #m, sizeof(((lloc_loc_diag_t *)0)->m)}
#define PRV_W(m) {"work." #m, sizeof(((lloc_lines_work_t *)0)->m)}

static const ram_part_t prv_f4[] = {
    {"lloc_app_t", sizeof(lloc_app_t)},
    PRV_A(loc), PRV_L(work), PRV_W(cos_b), PRV_W(sin_b), PRV_W(pt), PRV_W(beam), PRV_W(gap), PRV_W(bits),
    PRV_W(dist), PRV_L(map), PRV_L(cfg), PRV_L(ekf), {"ekf.cs", sizeof(lloc_ekf_consider_t)}, PRV_L(hist_dtheta_rad),
    PRV_L(clk), PRV_L(odom), PRV_L(cnt), PRV_L(integ), PRV_L(reloc), PRV_L(view),
    PRV_A(diag), PRV_D(seg), PRV_D(pairs), PRV_D(upd),
    PRV_A(scan_next), PRV_A(sick_parser), PRV_A(sick),
    PRV_A(hl_ring), PRV_A(hl_rx), PRV_A(hl_msg), PRV_A(hl_tx), PRV_A(rx_chunk),
    PRV_A(cfg), PRV_A(stats),
};

static void prv_print(const char *title, const ram_part_t *p, size_t n)
{
    printf("# RAM report, %s (host sizeof)\n", title);
    for (size_t i = 0; i < n; ++i) {
        printf("#   %-18s %6zu B\n", p[i].name, p[i].bytes);
    }
}

static void test_f4_app_fits_its_budget(void **state)
{
    (void)state;
    printf("# stm32f4 capacities: %zu beams, %zu B ring, %zu map lines, %zu segments, %zu pairs\n",
           (size_t)LLOC_CFG_MAX_BEAMS, (size_t)LLOC_CFG_APP_HOST_TX_RING, (size_t)LLOC_CFG_MAX_MAP_LINES,
           (size_t)LLOC_CFG_LOC_MAX_SEGMENTS, (size_t)LLOC_CFG_LOC_MAX_PAIRS);
    prv_print("stm32f4", prv_f4, sizeof prv_f4 / sizeof prv_f4[0]);
    assert_true(sizeof(lloc_app_t) <= RAM_BUDGET_APP_F4_B);
    /* the parts this file names are inside the whole (guards the report itself) */
    assert_true(sizeof(lloc_localizer_t) + sizeof(lloc_loc_diag_t) + sizeof(lloc_scan_t) < sizeof(lloc_app_t));
}

static void test_f1_app_fits_its_budget(void **state)
{
    (void)state;
    size_t n = 0;
    const ram_part_t *p = ram_f1_parts(&n);
    printf("# stm32f1 capacities: %s\n", ram_f1_caps());
    prv_print("stm32f1", p, n);
    assert_true(n > 0u);
    assert_string_equal(p[0].name, "lloc_app_t");
    assert_true(p[0].bytes <= RAM_BUDGET_APP_F1_B);
}

/* The structural facts the budgets rest on (docs/lines.md, docs/localizer.md, "Memory"). */
static void test_per_beam_scratch_and_single_copies(void **state)
{
    (void)state;
    /* line extraction: 18 B per beam with the direction table (8 + 8 + 2 + 2 bits) + 0.3 kB */
    const size_t per_beam_bits = 18u * LLOC_CFG_MAX_BEAMS;
    assert_true(sizeof(lloc_lines_work_t) <= per_beam_bits + 2u * 4u * LLOC_LINES_BIT_WORDS +
                                                 sizeof(lloc_real_t) * LLOC_LINES_MAX_N1 + 32u);
    /* one scan buffer in the app, one copy of the cycle's segments and pairs (in the diag); the
     * localizer is its scratch, its map, the EKF's consider states, the heading history, the
     * integrity monitor and the search */
    const size_t search = LLOC_CFG_RELOC ? sizeof(((lloc_localizer_t *)0)->reloc) : 0u;
    assert_true(sizeof(lloc_localizer_t) < sizeof(lloc_lines_work_t) + sizeof(lloc_map_t) +
                                               sizeof(lloc_ekf_consider_t) +
                                               sizeof(((lloc_localizer_t *)0)->hist_dtheta_rad) +
                                               sizeof(((lloc_loc_clock_t *)0)->hist_t_us) + sizeof(lloc_integ_t) +
                                               sizeof(lloc_map_view_t) + search + 1024u);
    /* the hostlink sender packs and encodes in the caller's frame buffer: no payload copy */
    assert_true(sizeof(lloc_hostlink_tx_t) < 64u);
    /* the default ring holds one cycle's largest telemetry */
    assert_true(LLOC_APP_HL_CYCLE_MAX_BYTES >= LLOC_HOSTLINK_MAX_ENCODED);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_f4_app_fits_its_budget),
        cmocka_unit_test(test_f1_app_fits_its_budget),
        cmocka_unit_test(test_per_beam_scratch_and_single_copies),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
