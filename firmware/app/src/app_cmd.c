/* Commands from a host, over the hostlink or CAN: set the pose, relocalize (docs/app.md,
 * "Commands"). One place applies them to the localizer and says why one was refused. */
#include "app_core.h"
#include "app_priv.h"

/* The first argument lloc_loc_set_pose refuses, in its order: non-finite, then the ranges. */
static uint8_t prv_bad_arg(const lloc_real_t a[5])
{
    for (uint8_t i = 0; i < 5u; ++i) {
        if (!lloc_isfinite(a[i])) {
            return (uint8_t)(LLOC_HL_CMD_ARG_X + i);
        }
    }
    if (!(a[0] >= -LLOC_APP_CORE_MAX_XY_M && a[0] <= LLOC_APP_CORE_MAX_XY_M)) {
        return LLOC_HL_CMD_ARG_X;
    }
    if (!(a[1] >= -LLOC_APP_CORE_MAX_XY_M && a[1] <= LLOC_APP_CORE_MAX_XY_M)) {
        return LLOC_HL_CMD_ARG_Y;
    }
    if (!(a[3] > LLOC_R(0.0) && a[3] <= LLOC_APP_CORE_MAX_SIGMA_XY_M)) {
        return LLOC_HL_CMD_ARG_SIGMA_XY;
    }
    return LLOC_HL_CMD_ARG_SIGMA_THETA;  /* the only one left */
}

lloc_status_t lloc_app_cmd_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *detail)
{
    const lloc_pose_t pose = {a[0], a[1], a[2]};
    const lloc_status_t st = lloc_app_core_set_pose(app, &pose, a[3], a[4]);
    *detail = st == LLOC_ERR_NONFINITE || st == LLOC_ERR_RANGE ? prv_bad_arg(a) : LLOC_HL_CMD_ARG_NONE;
    return st;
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
