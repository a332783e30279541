/**
 * @file config.h
 * @brief The one configuration of the localizer: every module's settings with the paper's
 *        defaults, validated as a whole. A candidate that fails validation is refused with a
 *        status and the name of the offending field; the active configuration stays in force.
 */
#ifndef LINELOC_CONFIG_H
#define LINELOC_CONFIG_H

#include "lineloc/ekf.h"
#include "lineloc/integrity.h"
#include "lineloc/lines.h"
#include "lineloc/match.h"
#include "lineloc/odom.h"
#include "lineloc/reloc.h"
#include "lineloc/types.h"

/* only lloc_loc_cfg_t: the rest of localizer.h needs the complete lloc_config_t */
#define LLOC_LOC_CFG_ONLY
#include "lineloc/localizer.h"
#undef LLOC_LOC_CFG_ONLY

#ifdef __cplusplus
extern "C" {
#endif

/** Allowed values of lloc_app_cfg_t.lrf_baud (the SICK LMS 2xx rates). */
#define LLOC_APP_LRF_BAUD_9600   9600u
#define LLOC_APP_LRF_BAUD_19200  19200u
#define LLOC_APP_LRF_BAUD_38400  38400u
#define LLOC_APP_LRF_BAUD_500K   500000u
/** Range of lloc_app_cfg_t.cycle_us, microseconds. */
#define LLOC_APP_MIN_CYCLE_US 10000u
#define LLOC_APP_MAX_CYCLE_US 1000000u
/** Largest |x0_m|, |y0_m| (the CAN pose frame carries +-524.287 m). */
#define LLOC_APP_MAX_POSE0_M LLOC_R(500.0)
/** Largest lrf_latency_us. */
#define LLOC_APP_MAX_LRF_LATENCY_US 1000000u
/** Largest can_pose_period (cycles). */
#define LLOC_APP_MAX_CAN_POSE_PERIOD 100u

/**
 * The firmware application's settings (parameters 0x07xx, "app.<field>" and "lrf.<field>").
 * Used by firmware/app only: the core algorithms never read them. See docs/app.md for which
 * take effect at once and which at the next start.
 */
typedef struct {
    uint32_t cycle_us;         /**< app.cycle_us: the scheduler period Ts, [1e4, 1e6] us; default 100000 */
    lloc_real_t x0_m;          /**< app.x0_m: start pose (the localizer's pose0), world, [-500, 500]; default 0 */
    lloc_real_t y0_m;          /**< app.y0_m: [-500, 500]; default 0 */
    lloc_real_t theta0_rad;    /**< app.theta0_rad: [-pi, pi]; default 0 */
    uint8_t telemetry;         /**< app.telemetry: 1 = per-cycle telemetry on the hostlink, 0 = off; default 1 */
    uint8_t can_pose_period;   /**< app.can_pose_period: cycles between LocalizerPose(+Cov) frames, 0 = none, [0, 100]; default 1 */
    uint32_t lrf_baud;         /**< lrf.baud: streaming rate 9600, 19200, 38400 or 500000; default 500000 (LMS 221, RS-422) */
    uint32_t lrf_latency_us;   /**< lrf.latency_us: scan stamp = arrival of its last byte - this, [0, 1e6]; default 30000 */
} lloc_app_cfg_t;

/** Defaults as documented in lloc_app_cfg_t. */
void lloc_app_cfg_default(lloc_app_cfg_t *cfg);

/** LLOC_OK, LLOC_ERR_ARG (NULL) or LLOC_ERR_RANGE with *bad_field = "app.<field>" / "lrf.<field>". */
LLOC_MUST_CHECK lloc_status_t lloc_app_cfg_validate(const lloc_app_cfg_t *cfg, const char **bad_field);

typedef struct {
    lloc_real_t ts_s;       /**< nominal cycle period, [0.01, 1]; paper: 0.1 s (the firmware's scheduler uses app.cycle_us) */
    lloc_odom_cfg_t odom;   /**< robot geometry and encoders */
    lloc_ekf_cfg_t ekf;     /**< filter noise, gates, initial uncertainty */
    lloc_lines_cfg_t lines; /**< line extraction (paper §III.A.1) */
    lloc_match_cfg_t match; /**< map matching (paper §III.A.2) */
    lloc_loc_cfg_t loc;     /**< the localizer cycle: mode, map source, latency, LRF mount */
    lloc_integ_cfg_t integ; /**< the integrity monitor (TRACKING / DEGRADED / LOST) */
#if LLOC_CFG_RELOC
    lloc_reloc_cfg_t reloc; /**< the global localization against the map (not in a build without it) */
#endif
    lloc_app_cfg_t app;     /**< the firmware application: cycle, start pose, telemetry, LRF link */
} lloc_config_t;

/** The paper's defaults everywhere (Ts 100 ms, wheel 10 cm, L 60 cm, delta 0.01, 0.0265 rad^2). */
void lloc_config_default(lloc_config_t *cfg);

/**
 * Check every field. @return LLOC_OK or LLOC_ERR_RANGE with *bad_field (if non-NULL) set to a
 * constant "module.field" name, e.g. "odom.track_m".
 */
LLOC_MUST_CHECK lloc_status_t lloc_config_validate(const lloc_config_t *cfg, const char **bad_field);

/**
 * Replace *active by *candidate only if the candidate validates; otherwise *active is untouched.
 * @return as lloc_config_validate.
 */
LLOC_MUST_CHECK lloc_status_t lloc_config_apply(lloc_config_t *active, const lloc_config_t *candidate,
                                                const char **bad_field);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_CONFIG_H */
