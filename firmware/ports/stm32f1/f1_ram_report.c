/* stm32f1 port: what lloc_app_t is made of in this build (compiled by port.mk's budget check with
 * the F1 capacities, never linked: each array is as big as the member it names; in the fixed build
 * hl_msg lies inside loc.work (app_state.h), so it is not in addition to loc). */
#include "lineloc/app.h"
#include "lineloc/app_state.h"

#define PRV_M(name) char app_##name[sizeof(((lloc_app_t *)0)->name)];
char app_total[sizeof(lloc_app_t)];
PRV_M(loc) PRV_M(diag) PRV_M(sick_parser) PRV_M(scan_next) PRV_M(hl_tx) PRV_M(hl_rx) PRV_M(hl_msg)
PRV_M(hl_ring) PRV_M(rx_chunk) PRV_M(cfg)
#if LLOC_CFG_FIXED
#define PRV_L(name) char loc_##name[sizeof(((lloc_localizer_fx_t *)0)->name)];
PRV_M(run_cfg)
#else
#define PRV_L(name) char loc_##name[sizeof(((lloc_localizer_t *)0)->name)];
#endif
PRV_L(work) PRV_L(map) PRV_L(ekf)
