/* The firmware application: start-up, the Ts cycle on its grid, the main-loop pass
 * (docs/app.md). */
#include <string.h>

#include "app_core.h"
#include "app_priv.h"
#include "lineloc/fixed.h"
#include "lineloc/hal.h"
#include "lineloc/parse.h"

lloc_status_t lloc_app_init(lloc_app_t *app)
{
    if (app == NULL) {
        return LLOC_ERR_ARG;
    }
    memset(app, 0, sizeof *app);
    lloc_params_reset(&app->cfg);  /* the table's defaults (= lloc_config_default) */
    app->load_info.source = LLOC_CFG_SRC_DEFAULTS;
    app->load_info.bank = LLOC_CFG_BANK_NONE;
    lloc_app_flash_bind(app);
    if (lloc_cfg_store_init(&app->store, &app->flash) != LLOC_OK) {
        app->flags |= LLOC_APP_F_CONFIG_DEFAULTS | LLOC_APP_F_FLASH_ERROR;  /* banks too small */
    } else {
        lloc_config_t loaded;
        bool usable = true;
        if (lloc_cfg_store_load(&app->store, &loaded, &app->load_info) == LLOC_OK) {
            /* a valid bank, or the defaults; the fixed core may refuse a stored value beyond its
             * formats (the float one takes every valid config): then the defaults */
            usable = lloc_app_core_cfg_check(&loaded, NULL) == LLOC_OK;
            if (usable) {
                app->cfg = loaded;
            }
        }
        if (app->load_info.source != LLOC_CFG_SRC_FLASH || !usable) {
            app->flags |= LLOC_APP_F_CONFIG_DEFAULTS;
        }
    }
    lloc_app_map_init(app);
    lloc_app_hl_start(app);
    app->inited = true;
    return LLOC_OK;
}

/* Text -> value of row d (lineloc/parse.h: decimal, correctly rounded reals; integers in the
 * union's range, the table's own range is checked with the whole config by the set). */
static lloc_status_t prv_parse(const lloc_param_desc_t *d, const char *text, lloc_param_value_t *out)
{
    if (d->type == LLOC_PARAM_REAL) {
        lloc_real_t x = 0;
        const lloc_status_t st = lloc_parse_real(text, &x);
        if (st == LLOC_OK) {
            *out = lloc_param_real(x);
        }
        return st;
    }
    const bool is_signed = d->type == LLOC_PARAM_I8;
    int64_t x = 0;
    const lloc_status_t st =
        lloc_parse_int(text, is_signed ? (int64_t)INT32_MIN : 0, is_signed ? (int64_t)INT32_MAX : (int64_t)UINT32_MAX, &x);
    if (st != LLOC_OK) {
        return st;
    }
    out->type = d->type;
    if (is_signed) {
        out->v.i32 = (int32_t)x;
    } else {
        out->v.u32 = (uint32_t)x;
    }
    return LLOC_OK;
}

lloc_status_t lloc_app_set_param(lloc_app_t *app, const char *name, const char *text)
{
    if (app == NULL || name == NULL || text == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!app->inited || app->started) {
        return LLOC_ERR_STATE;
    }
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    lloc_param_value_t v;
    const lloc_status_t st = prv_parse(d, text, &v);
    if (st != LLOC_OK) {
        return st;
    }
    return lloc_app_param_set(app, d->id, &v, LLOC_APP_SRC_TEXT);
}

lloc_status_t lloc_app_start(lloc_app_t *app)
{
    if (app == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!app->inited || app->started) {
        return LLOC_ERR_STATE;
    }
    lloc_status_t st = lloc_app_core_init(app, &app->cfg);
    if (st != LLOC_OK) {
        return st;
    }
    st = lloc_app_lrf_start(app);
    if (st != LLOC_OK) {
        return st;  /* unreachable: lrf.baud is validated with the config */
    }
    lloc_app_can_start(app);
    if (lloc_hal_encoder_bits() != app->cfg.odom.counter_bits) {
        app->flags |= LLOC_APP_F_ENCODER_BITS;
    }
    lloc_app_grid_restart(app, lloc_hal_time_us());  /* k >= 1, strictly after now */
    app->started = true;
    app->flags |= LLOC_APP_F_STARTED;
    lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "lineloc-fw " LLOC_APP_VERSION " started",
                    (app->flags & LLOC_APP_F_CONFIG_DEFAULTS) != 0u ? ", config: defaults" : ", config: flash",
                    false, 0u);
    lloc_app_map_start(app);  /* the stored map, when loc.map_source is GIVEN */
    lloc_app_hl_param_list(app, 0u, 0u);  /* a capture records the configuration of the run */
    lloc_app_hl_flush(app);
    return LLOC_OK;
}

lloc_status_t lloc_app_set_map(lloc_app_t *app, const lloc_map_t *map)
{
    if (app == NULL || map == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!app->started) {
        return LLOC_ERR_STATE;
    }
    const lloc_status_t st = lloc_app_core_set_map(app, map);
    if (st == LLOC_OK) {
        app->map_src = LLOC_HL_MAP_SRC_PORT;  /* the port's map wins over the stored one */
    }
    return st;
}

static void prv_update_flags(lloc_app_t *app)
{
    lloc_app_core_sum_t sum;
    lloc_app_core_summary(app, &sum);
    const lloc_app_core_sum_t *dg = &sum;
    uint32_t fl = app->flags;
    fl = dg->primed ? (fl | LLOC_APP_F_LOC_PRIMED) : (fl & ~LLOC_APP_F_LOC_PRIMED);
    fl = (dg->flags & LLOC_LOC_F_ODOM_REJECTED) != 0u ? (fl | LLOC_APP_F_ODOM_REJECTED)
                                                      : (fl & ~LLOC_APP_F_ODOM_REJECTED);
    fl = dg->status != LLOC_OK ? (fl | LLOC_APP_F_LOC_ERROR) : (fl & ~LLOC_APP_F_LOC_ERROR);
    if ((dg->flags & LLOC_LOC_F_HEADING_USED) != 0u) {
        app->heading_fused_ever = true;
        app->last_heading_fused_us = dg->t_us;
    }
    const bool heading_ok = app->heading_fused_ever && dg->t_us - app->last_heading_fused_us <= LLOC_APP_HEADING_OK_US;
    fl = heading_ok ? (fl | LLOC_APP_F_HEADING_OK) : (fl & ~LLOC_APP_F_HEADING_OK);
    fl &= ~(LLOC_APP_F_LOST | LLOC_APP_F_DEGRADED);
    if (dg->integ_state == LLOC_INTEG_LOST) {
        fl |= LLOC_APP_F_LOST;
    } else if (dg->integ_state == LLOC_INTEG_DEGRADED) {
        fl |= LLOC_APP_F_DEGRADED;
    }
    app->flags = fl;
}

/* One localizer cycle: sample the encoders, hand over the newest scan and heading, step, report. */
static void prv_cycle(lloc_app_t *app)
{
    lloc_loc_input_t *in = &app->in;
    memset(in, 0, sizeof *in);
    in->t_us = lloc_hal_time_us();  /* when the counters are sampled, right below */
    lloc_hal_encoders_read(&in->left_raw, &in->right_raw);
    const lloc_app_scan_t *scan = NULL;
    if (app->scan_next_valid) {
        scan = &app->scan_next;
        app->stats.scans_used++;
    }
    if (app->heading_next_valid) {
        in->heading_valid = 1u;
        in->heading_t_us = app->heading_next_t_us;
        in->heading_rad = app->heading_next_rad;
        in->heading_var_rad2 = app->heading_next_var_rad2;
        app->heading_used_counter = app->heading_next_counter;
        app->heading_next_valid = false;
        app->stats.headings_used++;
    }
    const lloc_status_t st = lloc_app_core_step(app, scan);
    app->stats.cycles++;
    if (st != LLOC_OK) {
        app->stats.loc_errors++;
    }
    prv_update_flags(app);
    lloc_app_hl_cycle(app, scan);
    lloc_app_can_cycle(app);
    app->scan_next_valid = false;  /* after the telemetry: it sent this buffer */
    const bool lrf_ok = (app->flags & LLOC_APP_F_LRF_STREAMING) != 0u;
    /* heartbeat: toggles every cycle while the LRF streams, one short blink per 10 cycles if not */
    lloc_hal_led_set(lrf_ok ? (app->stats.cycles & 1u) != 0u : app->stats.cycles % 10u == 0u);
}

void lloc_app_poll(lloc_app_t *app)
{
    if (app == NULL || !app->started) {
        return;
    }
    lloc_app_lrf_poll(app);
    lloc_app_can_poll(app);
    lloc_app_hl_poll(app);
    const uint64_t now = lloc_hal_time_us();
    if (now >= app->next_cycle_us) {
        const uint32_t cycle_us = lloc_app_core_cfg(app)->app.cycle_us;
        const uint64_t late = now - app->next_cycle_us;
        if (late >= cycle_us) {
            /* more than a cycle late: run one cycle now, skip the missed grid points */
            app->stats.overruns++;
            app->stats.cycles_skipped += (uint32_t)lloc_fx_udiv64_u32(late, cycle_us);  /* exact, no libgcc */
            app->flags |= LLOC_APP_F_OVERRUN;
        } else {
            app->flags &= ~LLOC_APP_F_OVERRUN;
        }
        prv_cycle(app);
        lloc_app_grid_restart(app, now);
    }
    lloc_app_hl_flush(app);
}

uint32_t lloc_app_flags(const lloc_app_t *app) { return app != NULL ? app->flags : 0u; }

const lloc_app_stats_t *lloc_app_stats(const lloc_app_t *app) { return app != NULL ? &app->stats : NULL; }

const lloc_config_t *lloc_app_config(const lloc_app_t *app) { return app != NULL ? &app->cfg : NULL; }
