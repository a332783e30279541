/* The aggregate configuration (see config.h). */
#include "lineloc/config.h"

/* The fixed-point image on a target without an FPU (LLOC_CFG_FIXED, binary32 lloc_real_t) validates
 * with the integer table of cfg_fx.c, the same decisions and names as the float comparisons below
 * without soft float (docs/fixed-point-misc.md, "One set of checks"). */
#if defined(LLOC_CFG_FIXED) && !defined(LLOC_CFG_REAL_DOUBLE)
#if LLOC_CFG_FIXED && !LLOC_CFG_RELOC
#define PRV_INT_VALIDATE 1
#endif
#endif
#ifndef PRV_INT_VALIDATE
#define PRV_INT_VALIDATE 0
#endif

#if PRV_INT_VALIDATE
#include "lineloc/cfg_fx.h"
#endif

void lloc_config_default(lloc_config_t *cfg)
{
    cfg->ts_s = LLOC_R(0.1);  /* paper §IV.A */
    lloc_odom_cfg_default(&cfg->odom);
    lloc_ekf_cfg_default(&cfg->ekf);
    lloc_lines_cfg_default(&cfg->lines);
    lloc_match_cfg_default(&cfg->match);
    lloc_loc_cfg_default(&cfg->loc);
    lloc_integ_cfg_default(&cfg->integ);
#if LLOC_CFG_RELOC
    lloc_reloc_cfg_default(&cfg->reloc);
#endif
    lloc_app_cfg_default(&cfg->app);
}

void lloc_app_cfg_default(lloc_app_cfg_t *cfg)
{
    cfg->cycle_us = 100000u;  /* paper §IV.A: Ts = 100 ms */
    cfg->x0_m = LLOC_R(0.0);
    cfg->y0_m = LLOC_R(0.0);
    cfg->theta0_rad = LLOC_R(0.0);
    cfg->telemetry = 1u;
    cfg->can_pose_period = 1u;
    cfg->lrf_baud = LLOC_APP_LRF_BAUD_500K;  /* LMS 221 on RS-422 */
    cfg->lrf_latency_us = 30000u;            /* sweep-to-output delay, docs/sim.md "Timing" */
}

lloc_status_t lloc_app_cfg_validate(const lloc_app_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    const uint32_t b = cfg->lrf_baud;
    if (cfg->cycle_us < LLOC_APP_MIN_CYCLE_US || cfg->cycle_us > LLOC_APP_MAX_CYCLE_US) {
        bad = "app.cycle_us";
    } else if (!lloc_in_abs(cfg->x0_m, LLOC_APP_MAX_POSE0_M)) {
        bad = "app.x0_m";
    } else if (!lloc_in_abs(cfg->y0_m, LLOC_APP_MAX_POSE0_M)) {
        bad = "app.y0_m";
    } else if (!lloc_in_abs(cfg->theta0_rad, LLOC_R(3.14159265))) {
        bad = "app.theta0_rad";
    } else if (cfg->telemetry > 1u) {
        bad = "app.telemetry";
    } else if (cfg->can_pose_period > LLOC_APP_MAX_CAN_POSE_PERIOD) {
        bad = "app.can_pose_period";
    } else if (b != LLOC_APP_LRF_BAUD_9600 && b != LLOC_APP_LRF_BAUD_19200 && b != LLOC_APP_LRF_BAUD_38400 &&
               b != LLOC_APP_LRF_BAUD_500K) {
        bad = "lrf.baud";
    } else if (cfg->lrf_latency_us > LLOC_APP_MAX_LRF_LATENCY_US) {
        bad = "lrf.latency_us";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

#if PRV_INT_VALIDATE
lloc_status_t lloc_config_validate(const lloc_config_t *cfg, const char **bad_field)
{
    return lloc_config_fx_validate(cfg, LLOC_CFG_FX_AS_F32, bad_field);
}
#else
lloc_status_t lloc_config_validate(const lloc_config_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!(cfg->ts_s >= LLOC_R(0.01) && cfg->ts_s <= LLOC_R(1.0))) {
        bad = "ts_s";
    } else if (lloc_odom_cfg_validate(&cfg->odom, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "odom";
        }
    } else if (lloc_ekf_cfg_validate(&cfg->ekf, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "ekf";
        }
    } else if (lloc_lines_cfg_validate(&cfg->lines, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "lines";
        }
    } else if (lloc_match_cfg_validate(&cfg->match, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "match";
        }
    } else if (lloc_loc_cfg_validate(&cfg->loc, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "loc";
        }
    } else if (lloc_integ_cfg_validate(&cfg->integ, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "integ";
        }
#if LLOC_CFG_RELOC
    } else if (lloc_reloc_cfg_validate(&cfg->reloc, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "reloc";
        }
#endif
    } else if (cfg->loc.start_unknown != 0u && cfg->loc.map_source != LLOC_LOC_MAP_GIVEN) {
        bad = "loc.start_unknown";  /* a first-scan map is placed at the start pose: it must be known */
    } else if (lloc_app_cfg_validate(&cfg->app, &bad) != LLOC_OK) {
        if (bad == NULL) {
            bad = "app";
        }
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}
#endif

lloc_status_t lloc_config_apply(lloc_config_t *active, const lloc_config_t *candidate,
                                const char **bad_field)
{
    if (active == NULL || candidate == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_status_t st = lloc_config_validate(candidate, bad_field);
    if (st == LLOC_OK) {
        *active = *candidate;
    }
    return st;
}
