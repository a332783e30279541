/* The localizer's settings (the configuration part of localizer.h): defaults and range checks.
 * Apart from localizer.c because config.c aggregates them into lloc_config_t and localizer.c
 * validates that whole config: with them in localizer.c the two files would call each other
 * (calls run one way: localizer.c -> config.c -> localizer_cfg.c). */
#include "lineloc/localizer.h"

void lloc_loc_cfg_default(lloc_loc_cfg_t *cfg)
{
    cfg->mode = LLOC_LOC_MODE_LRF_CAMERA;  /* the paper's full system */
    cfg->map_source = LLOC_LOC_MAP_FIRST_SCAN;  /* paper §III.A.2 */
    cfg->latency_comp = 1u;
    cfg->max_scan_age_us = 200000u;     /* two LMS scans at 75 Hz plus transfer: anything older is history */
    cfg->max_heading_age_us = 300000u;  /* three cycles: the camera node may lag behind the LRF */
    cfg->lrf_x_m = LLOC_R(0.0);
    cfg->lrf_y_m = LLOC_R(0.0);
    cfg->lrf_yaw_rad = LLOC_R(0.0);
    cfg->start_unknown = 0u;
    cfg->reloc_auto = 1u;
}

lloc_status_t lloc_loc_cfg_validate(const lloc_loc_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (cfg->mode > LLOC_LOC_MODE_LRF_CAMERA) {
        bad = "loc.mode";
    } else if (cfg->map_source > LLOC_LOC_MAP_GIVEN) {
        bad = "loc.map_source";
    } else if (cfg->latency_comp > 1u) {
        bad = "loc.latency_comp";
    } else if (cfg->max_scan_age_us < LLOC_LOC_MIN_AGE_US || cfg->max_scan_age_us > LLOC_LOC_MAX_AGE_US) {
        bad = "loc.max_scan_age_us";
    } else if (cfg->max_heading_age_us < LLOC_LOC_MIN_AGE_US || cfg->max_heading_age_us > LLOC_LOC_MAX_AGE_US) {
        bad = "loc.max_heading_age_us";
    } else if (!lloc_in_abs(cfg->lrf_x_m, LLOC_LOC_MAX_MOUNT_M)) {
        bad = "loc.lrf_x_m";
    } else if (!lloc_in_abs(cfg->lrf_y_m, LLOC_LOC_MAX_MOUNT_M)) {
        bad = "loc.lrf_y_m";
    } else if (!lloc_in_abs(cfg->lrf_yaw_rad, LLOC_LOC_MAX_YAW_RAD)) {
        bad = "loc.lrf_yaw_rad";
    } else if (cfg->start_unknown > 1u) {
        bad = "loc.start_unknown";
    } else if (cfg->reloc_auto > 1u) {
        bad = "loc.reloc_auto";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}
