/* Commands from a host, over the hostlink or CAN: set the pose, relocalize (docs/app.md,
 * "Commands"). One place applies them to the localizer and says why one was refused. */
#include "app_core.h"
#include "app_priv.h"

lloc_status_t lloc_app_cmd_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *detail)
{
    return lloc_app_core_set_pose(app, a, detail);
}

lloc_status_t lloc_app_cmd_relocalize(lloc_app_t *app, uint8_t *detail)
{
    const lloc_status_t st = lloc_app_core_relocalize(app);
    *detail = LLOC_HL_CMD_WHY_NONE;
    if (st == LLOC_ERR_DEGENERATE) {
        *detail = LLOC_HL_CMD_WHY_MAP_PARALLEL;
    } else if (st == LLOC_ERR_STATE) {
        /* the fixed core has no search whatever LLOC_CFG_RELOC says (it requires 0) */
        *detail = LLOC_CFG_RELOC && !LLOC_CFG_FIXED ? LLOC_HL_CMD_WHY_NO_MAP : LLOC_HL_CMD_WHY_NO_SEARCH;
    }
    return st;
}

void lloc_app_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status)
{
    lloc_app_core_integ_now(app, state, reloc_status);
}
