/* Commands from a host, over the hostlink or CAN: set the pose, relocalize (docs/app.md,
 * "Commands"). One place applies them to the localizer and says why one was refused. */
#include "app_priv.h"

/* The first argument lloc_loc_set_pose refuses, in its order: non-finite, then the ranges. */
static uint8_t prv_bad_arg(const lloc_real_t a[5])
{
    for (uint8_t i = 0; i < 5u; ++i) {
        if (!lloc_isfinite(a[i])) {
            return (uint8_t)(LLOC_HL_CMD_ARG_X + i);
        }
    }
    if (!(a[0] >= -LLOC_APP_MAX_POSE0_M && a[0] <= LLOC_APP_MAX_POSE0_M)) {
        return LLOC_HL_CMD_ARG_X;
    }
    if (!(a[1] >= -LLOC_APP_MAX_POSE0_M && a[1] <= LLOC_APP_MAX_POSE0_M)) {
        return LLOC_HL_CMD_ARG_Y;
    }
    if (!(a[3] > LLOC_R(0.0) && a[3] <= LLOC_R(1000.0))) {
        return LLOC_HL_CMD_ARG_SIGMA_XY;
    }
    return LLOC_HL_CMD_ARG_SIGMA_THETA;  /* the only one left */
}

lloc_status_t lloc_app_cmd_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *detail)
{
    const lloc_pose_t pose = {a[0], a[1], a[2]};
    const lloc_status_t st = lloc_loc_set_pose(&app->loc, &pose, a[3], a[4]);
    *detail = st == LLOC_ERR_NONFINITE || st == LLOC_ERR_RANGE ? prv_bad_arg(a) : LLOC_HL_CMD_ARG_NONE;
    return st;
}

lloc_status_t lloc_app_cmd_relocalize(lloc_app_t *app, uint8_t *detail)
{
    const lloc_status_t st = lloc_loc_relocalize(&app->loc);
    *detail = LLOC_HL_CMD_WHY_NONE;
    if (st == LLOC_ERR_DEGENERATE) {
        *detail = LLOC_HL_CMD_WHY_MAP_PARALLEL;
    } else if (st == LLOC_ERR_STATE) {
        *detail = LLOC_CFG_RELOC ? LLOC_HL_CMD_WHY_NO_MAP : LLOC_HL_CMD_WHY_NO_SEARCH;
    }
    return st;
}

void lloc_app_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status)
{
    *state = app->loc.integ.state;
#if LLOC_CFG_RELOC
    *reloc_status = app->loc.reloc.status;
#else
    *reloc_status = LLOC_RELOC_IDLE;
#endif
}
