/* The one interface between the application and the localizer core it is built with
 * (LLOC_CFG_FIXED, app_state.h; docs/app.md, "The core: float or fixed point"): app_core_float.c
 * for lloc_localizer_t, app_core_fx.c for lloc_localizer_fx_t, and app_core_tel.c for the
 * telemetry packing both share (it calls the core file's functions only). Every other app file reaches the
 * localizer, its configuration copy and its diagnostics through these functions only.
 *
 * Layer 0 (docs/app.md, "Sources and layers"): calls no other app file. Units at this interface
 * are the float build's (m, rad, lloc_real_t; the wire's binary32 for telemetry), so the links do
 * not know which core runs. The fixed build converts at this interface and nowhere else. */
#ifndef LINELOC_APP_CORE_H
#define LINELOC_APP_CORE_H

#include "lineloc/app.h"
#include "lineloc/hostlink.h"
#include "lineloc/map.h"

/* ---- configuration ------------------------------------------------------------------------ */

/* The configuration the core runs with (read only; the float build: loc.cfg). */
const lloc_config_t *lloc_app_core_cfg(const lloc_app_t *app);

/* Whether the core can run cfg (already valid by lloc_config_validate). The float core runs every
 * valid configuration (LLOC_OK); the fixed one refuses what its formats cannot take:
 * LLOC_ERR_RANGE with *bad_field the parameter's name (may be NULL). */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_cfg_check(const lloc_config_t *cfg, const char **bad_field);

/* Start the core with cfg at its app.x0_m, y0_m, theta0_rad with an empty map. @return the core's
 * init status (the fixed build: also its configuration conversion's). */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_init(lloc_app_t *app, const lloc_config_t *cfg);

/* The live parameters of run into the running core (run: valid, the restart-only fields those of
 * the start). @return LLOC_OK, or the conversion's refusal (the fixed build: the core keeps its
 * configuration). */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_set_cfg(lloc_app_t *app, const lloc_config_t *run);

/* ---- map, pose, commands ------------------------------------------------------------------ */

/* Give the core map (world lines; lloc_loc_set_map). The fixed build converts it line by line into
 * the core's own map (no second map in RAM): a refused map leaves the core with none; a map with
 * an index is LLOC_ERR_RANGE there, one of more lines than LLOC_CFG_MAP_STORE_LINES LLOC_ERR_FULL. */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_set_map(lloc_app_t *app, const lloc_map_t *map);

#if LLOC_CFG_MAP_STORE
/* The active stored map of ms into the core (lloc_map_store_attach + set_map). */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_use_stored(lloc_app_t *app, const lloc_map_store_t *ms);
/* No map (after a refused one: nothing dangles on a bank about to be erased). */
void lloc_app_core_clear_map(lloc_app_t *app);
#endif

/* The most map lines the core takes (MAP_RESP.capacity): the fixed core has no attached (external)
 * map and no index, its map is its own store. */
#if LLOC_CFG_FIXED
#define LLOC_APP_CORE_MAP_LINES LLOC_CFG_MAP_STORE_LINES
#else
#define LLOC_APP_CORE_MAP_LINES LLOC_CFG_MAX_MAP_LINES
#endif

/* Lines of the map in use. */
uint16_t lloc_app_core_map_lines(const lloc_app_t *app);

/* The largest |x|, |y| and sigma_xy a pose from the host may have: the float core's, or what the
 * fixed formats hold (Q18.14 mm positions: 131.072 m; a Q40.24 mm^2 variance: 741.4 m). The fixed
 * build checks a SET_POSE with lloc_fx_set_pose_from_f32 (wire_fx.h: 131.07 m, 741.455 m exactly)
 * and the start pose app.x0_m, app.y0_m against LLOC_APP_CORE_MAX_XY_M. */
#if LLOC_CFG_FIXED
#define LLOC_APP_CORE_MAX_XY_M       LLOC_R(131.0)
#define LLOC_APP_CORE_MAX_SIGMA_XY_M LLOC_R(741.0)
#else
#define LLOC_APP_CORE_MAX_XY_M       LLOC_APP_MAX_POSE0_M
#define LLOC_APP_CORE_MAX_SIGMA_XY_M LLOC_R(1000.0)
#endif

/* The pose from the host, a = {x m, y m, theta rad, sigma_xy m, sigma_theta rad} (lloc_loc_set_pose's
 * checks and statuses, with the bounds above). *bad_arg: the LLOC_HL_CMD_ARG_* refused (the first
 * non-finite one, else x, y, sigma_xy, sigma_theta), LLOC_HL_CMD_ARG_NONE if none. */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *bad_arg);

/* A global localization now (lloc_loc_relocalize). The fixed core has none: LLOC_ERR_STATE. */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_relocalize(lloc_app_t *app);

/* The integrity state and the search's status right now. */
void lloc_app_core_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status);

/* ---- the cycle ---------------------------------------------------------------------------- */

/* One step with app->in (encoders and heading as the float build has them; its scan field is the
 * core file's) and scan (the core's own type, app_state.h; NULL: none this cycle). @return its
 * status. */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_step(lloc_app_t *app, const lloc_app_scan_t *scan);

/* The SCAN message's chunk of beams from first_beam (lloc_hostlink_scan_chunk's statuses; the
 * fixed build: the geometry as binary32 from the scan's BAM32 start and Q16.48 step). */
LLOC_MUST_CHECK lloc_status_t lloc_app_core_scan_chunk(const lloc_app_scan_t *scan, uint16_t scan_id,
                                                       uint16_t first_beam, lloc_hl_msg_t *msg);

/* What the last step said (for the app's flags). */
typedef struct {
    uint64_t t_us;
    lloc_status_t status;
    uint32_t flags;        /* LLOC_LOC_F_* */
    uint8_t integ_state;   /* LLOC_INTEG_* */
    bool primed;           /* the core has run its first step */
} lloc_app_core_sum_t;
void lloc_app_core_summary(const lloc_app_t *app, lloc_app_core_sum_t *out);

/* The last step's cumulative counters (both cores keep lloc_loc_counters_t). */
const lloc_loc_counters_t *lloc_app_core_counters(const lloc_app_t *app);

/* ---- telemetry of the last step, in the wire's units ------------------------------------------ */

/* POSE (all but t_us). */
void lloc_app_core_pose_msg(const lloc_app_t *app, lloc_hl_pose_t *p);
/* The pose and its covariance (row-major, m^2, m rad, rad^2) for the CAN pose frames. */
void lloc_app_core_pose_real(const lloc_app_t *app, lloc_pose_t *pose, lloc_real_t P[9]);
/* INTEG (all but t_us). */
void lloc_app_core_integ_msg(const lloc_app_t *app, lloc_hl_integ_t *g);
/* Segments, pairs, updates of the last step: how many, and entry i of each (i below the count). */
uint16_t lloc_app_core_n_segments(const lloc_app_t *app);
void lloc_app_core_segment(const lloc_app_t *app, uint16_t i, lloc_hl_segment_t *o);
uint16_t lloc_app_core_n_pairs(const lloc_app_t *app);
void lloc_app_core_pair(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o);
uint16_t lloc_app_core_n_updates(const lloc_app_t *app);
void lloc_app_core_update(const lloc_app_t *app, uint16_t i, lloc_hl_update_t *o);
/* Line updates fused in the last step. */
uint32_t lloc_app_core_lines_fused(const lloc_app_t *app);

/* What app_core_tel.c packs the telemetry above from (the core file's, the float build's types;
 * the fixed build: each fixed value rounded once to binary32, wire_fx.h): segment i, update record
 * i, and pair i's d_psi_rad, d_rho_m, overlap_m and mahal2 (the rest of *o is app_core_tel.c's). */
void lloc_app_core_segment_real(const lloc_app_t *app, uint16_t i, lloc_segment_t *s);
void lloc_app_core_update_real(const lloc_app_t *app, uint16_t i, lloc_ekf_rec_t *r);
void lloc_app_core_pair_real(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o);

/* A block of u32 counters for STATUS: ids base, base + 1, ... */
typedef struct {
    uint16_t base;
    const void *fields;
    size_t size;           /* bytes, a multiple of 4 */
} lloc_app_cnt_block_t;
/* The core's counter blocks (EKF, localizer, the fixed build's saturations). */
#define LLOC_APP_CORE_CNT_BLOCKS 3u
/* @return the number of blocks written to out[LLOC_APP_CORE_CNT_BLOCKS]. */
size_t lloc_app_core_cnt_blocks(const lloc_app_t *app, lloc_app_cnt_block_t out[LLOC_APP_CORE_CNT_BLOCKS]);

/* Ids of the core's STATUS counters beyond hostlink.h's bases (docs/app.md, "Counters"). */
#define LLOC_APP_CNT_LOC_BASE 0x0180u  /* + index in lloc_loc_counters_t */
#define LLOC_APP_CNT_FX_BASE  0x0520u  /* the fixed build: saturations since start (0x0520) */

/* The u32 counters the core adds to a STATUS report at most (the app's ring sizing). */
#define LLOC_APP_CORE_CNT_MAX \
    ((sizeof(lloc_loc_counters_t) + sizeof(lloc_ekf_stats_t)) / sizeof(uint32_t) + 2u)

#endif /* LINELOC_APP_CORE_H */
