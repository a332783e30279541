/* Parameters at run time: set / reset / save through the parameter table and config_store,
 * applied to the running localizer where that is safe (docs/app.md, "Parameters"). */
#include "app_core.h"
#include "app_priv.h"
#include "lineloc/hal.h"

/* ---- the HAL flash as config_store's interface ------------------------------------------ */

static lloc_status_t prv_flash_erase(void *ctx, uint8_t bank)
{
    (void)ctx;
    return lloc_hal_flash_erase(bank);
}

static lloc_status_t prv_flash_write(void *ctx, uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    (void)ctx;
    return lloc_hal_flash_write(bank, offset, src, n);
}

static lloc_status_t prv_flash_read(void *ctx, uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n)
{
    (void)ctx;
    return lloc_hal_flash_read(bank, offset, dst, n);
}

void lloc_app_flash_bind(lloc_app_t *app)
{
    app->flash.erase = prv_flash_erase;
    app->flash.write = prv_flash_write;
    app->flash.read = prv_flash_read;
    app->flash.bank_size = lloc_hal_flash_bank_size();
    app->flash.ctx = NULL;
}

/* ---- what changes live ------------------------------------------------------------------- */

/* The restart-only parameters (lloc_params_needs_restart: the one list, in params.c) keep in *run
 * the values the localizer started with (*old); true when one of them differs in *run. */
static bool prv_keep_restart_fields(lloc_config_t *run, const lloc_config_t *old)
{
    bool differs = false;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        if (lloc_params_needs_restart(d)) {
            differs = differs || !lloc_params_same(run, old, d);
            lloc_params_copy(run, old, d);
        }
    }
    return differs;
}

/* After a change of app->cfg: push the live fields into the running localizer's copy. */
static void prv_apply_live(lloc_app_t *app)
{
    if (!app->started) {
        return;  /* lloc_app_start takes app->cfg as a whole */
    }
    const lloc_config_t *cur = lloc_app_core_cfg(app);
    lloc_config_t run = app->cfg;
    if (prv_keep_restart_fields(&run, cur)) {
        app->flags |= LLOC_APP_F_RESTART_PENDING;
    } else {
        app->flags &= ~LLOC_APP_F_RESTART_PENDING;
    }
    const uint32_t old_cycle = cur->app.cycle_us;
    const uint8_t old_period = cur->app.can_pose_period;
    if (lloc_config_validate(&run, NULL) != LLOC_OK || lloc_app_core_set_cfg(app, &run) != LLOC_OK) {
        /* cannot happen (the groups have no rule in common, and lloc_app_param_set checked the
         * core takes the new values); keep the running config */
        app->flags |= LLOC_APP_F_RESTART_PENDING;
        return;
    }
    if (run.app.cycle_us != old_cycle) {
        /* the new grid from the next grid point after now (no cycle is run twice or early) */
        lloc_app_grid_restart(app, lloc_hal_time_us());
    }
    if (run.app.can_pose_period != old_period) {
        app->can_pose_countdown = 0u;
    }
}

/* A successful change made over CAN (or text) is recorded on the hostlink too, so a capture holds
 * every configuration change at the cycle it took effect; a hostlink request is answered there. */
static void prv_record(lloc_app_t *app, uint8_t source, uint8_t op, uint16_t id)
{
    if (!app->started || source == LLOC_APP_SRC_HOSTLINK) {
        return;
    }
    lloc_app_hl_param_resp(app, 0u, op, id, LLOC_OK);
}

#if LLOC_CFG_FIXED
/* The parameter's old value back into cfg as it was (no check: it was part of a valid cfg). */
static void prv_restore(lloc_config_t *cfg, uint16_t id, const lloc_param_value_t *old)
{
    const lloc_param_desc_t *d = lloc_params_by_id(id);
    if (d != NULL) {
        lloc_params_poke(cfg, d, old);
    }
}
#endif

lloc_status_t lloc_app_param_set(lloc_app_t *app, uint16_t id, const lloc_param_value_t *v, uint8_t source)
{
#if LLOC_CFG_FIXED
    /* the one value, not a copy of the configuration: this chain is the image's deepest stack
     * (CAN or hostlink SET -> the core's conversion; docs/app.md, "The F103 image on the fixed core") */
    lloc_param_value_t old;
    if (lloc_params_get(&app->cfg, id, &old) != LLOC_OK) {
        return lloc_params_set(&app->cfg, id, v, NULL);  /* an unknown id: the table's refusal */
    }
#endif
    lloc_status_t st = lloc_params_set(&app->cfg, id, v, NULL);  /* refused: cfg untouched */
    if (st != LLOC_OK) {
        return st;
    }
#if LLOC_CFG_FIXED
    /* a value the fixed core cannot take (beyond its formats) is refused as the table's range */
    st = lloc_app_core_cfg_check(&app->cfg, NULL);
    if (st != LLOC_OK) {
        prv_restore(&app->cfg, id, &old);
        return LLOC_ERR_RANGE;
    }
#endif
    app->stats.params_changed++;
    prv_apply_live(app);
    prv_record(app, source, LLOC_HL_PARAM_SET, id);
    return LLOC_OK;
}

void lloc_app_param_reset(lloc_app_t *app)
{
    lloc_params_reset(&app->cfg);
    app->stats.params_changed++;
    prv_apply_live(app);
    if (app->started) {
        lloc_app_hl_param_list(app, 0u, 0u);  /* the capture learns every new value */
    }
}

lloc_status_t lloc_app_param_save(lloc_app_t *app)
{
    lloc_status_t st = lloc_cfg_store_save(&app->store, &app->cfg, NULL);
    if (st == LLOC_ERR_STATE || st == LLOC_ERR_ARG) {
        st = LLOC_ERR_IO;  /* the store never loaded: the flash is unusable */
    }
    if (st == LLOC_OK) {
        app->stats.config_saves++;
        app->flags &= ~(LLOC_APP_F_FLASH_ERROR | LLOC_APP_F_CONFIG_DEFAULTS);
    } else {
        app->stats.config_save_errors++;
        app->flags |= LLOC_APP_F_FLASH_ERROR;
    }
    return st;
}
