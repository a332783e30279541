/* lloc_app_t in the stm32f1 port's compile-time capacities (firmware/ports/stm32f1/f1_caps.h, the
 * file the port's build force-includes). Only sizeof: nothing here is linked against the library,
 * which is built with the default capacities. */
#include "../../../firmware/ports/stm32f1/f1_caps.h"

#include "ram_budget_f1.h"

#include "lineloc/app.h"
#include "lineloc/app_state.h"

#define PRV_A(m) {"app." #m, sizeof(((lloc_app_t *)0)->m)}
#define PRV_L(m) {"loc." #m, sizeof(((lloc_localizer_t *)0)->m)}

static const ram_part_t prv_parts[] = {
    {"lloc_app_t", sizeof(lloc_app_t)}, PRV_A(loc),     PRV_L(work),       PRV_L(map),       PRV_L(ekf),
    {"ekf.cs", sizeof(lloc_ekf_consider_t)}, PRV_L(hist_dtheta_rad), PRV_L(clk), PRV_L(integ), PRV_A(diag),
    PRV_A(scan_next),                   PRV_A(sick_parser), PRV_A(hl_rx),  PRV_A(hl_msg),
    PRV_A(hl_ring),                     PRV_A(rx_chunk),    PRV_A(hl_tx),
};

#define PRV_STR2(x) #x
#define PRV_STR(x) PRV_STR2(x)

const char *ram_f1_caps(void)
{
    return PRV_STR(LLOC_CFG_MAX_BEAMS) " beams, trig table " PRV_STR(LLOC_CFG_LINES_TRIG_TABLE) ", "
        PRV_STR(LLOC_CFG_APP_HOST_TX_RING) " B ring, " PRV_STR(LLOC_CFG_MAX_MAP_LINES) " map lines, "
        PRV_STR(LLOC_CFG_LOC_MAX_SEGMENTS) " segments, " PRV_STR(LLOC_CFG_LOC_MAX_PAIRS) " pairs, "
        PRV_STR(LLOC_CFG_EKF_CONSIDER_SLOTS) " consider slots, " PRV_STR(LLOC_CFG_LOC_HEADING_HISTORY) " history";
}

const ram_part_t *ram_f1_parts(size_t *n)
{
    *n = sizeof prv_parts / sizeof prv_parts[0];
    return prv_parts;
}
