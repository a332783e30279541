/* The map kept in flash (map_store.h) and its upload over the hostlink (MAP_REQ / MAP_RESP,
 * docs/protocol/hostlink.md "Map upload"; docs/maps.md "Kept in flash and uploaded").
 *
 * At start the stored map goes to the localizer when loc.map_source is GIVEN (a port's own map,
 * the posix --map FILE, set after the start, wins). An upload writes the inactive bank; the map
 * in use is not touched until a commit succeeds, then the new one is set on the localizer. A build
 * without a map store (LLOC_CFG_MAP_STORE 0: the F1) answers every request, refusing uploads:
 * LLOC_ERR_RANGE with its capacity for a map bigger than it holds, else LLOC_ERR_STATE. */
#include <string.h>

#include "app_core.h"
#include "app_priv.h"
#include "lineloc/hal.h"

#if LLOC_CFG_MAP_STORE
static lloc_status_t prv_erase(void *ctx, uint8_t bank, uint32_t n)
{
    (void)ctx;
    return lloc_hal_map_flash_erase(bank, n);
}

static lloc_status_t prv_write(void *ctx, uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    (void)ctx;
    return lloc_hal_map_flash_write(bank, offset, src, n);
}
#endif

void lloc_app_map_init(lloc_app_t *app)
{
    app->map_src = LLOC_HL_MAP_SRC_NONE;
#if LLOC_CFG_MAP_STORE
    app->map_flash.erase = prv_erase;
    app->map_flash.write = prv_write;
    app->map_flash.mapped[0] = lloc_hal_map_flash_base(0u);
    app->map_flash.mapped[1] = lloc_hal_map_flash_base(1u);
    app->map_flash.bank_size = lloc_hal_map_flash_bank_size();
    app->map_flash.ctx = NULL;
    app->map_store_ok = lloc_map_store_init(&app->map_store, &app->map_flash) == LLOC_OK;
    if (app->map_store_ok) {
        if (lloc_map_store_load(&app->map_store) != LLOC_OK) {
            /* none stored (or none valid): no map active, uploads still work; bank_status says why */
        }
    }
#endif
}

#if LLOC_CFG_MAP_STORE
/* The active stored map onto the localizer (app_core.h). */
static lloc_status_t prv_use_stored(lloc_app_t *app)
{
    const lloc_status_t st = lloc_app_core_use_stored(app, &app->map_store);
    if (st == LLOC_OK) {
        app->map_src = LLOC_HL_MAP_SRC_STORE;
    }
    return st;
}
#endif

void lloc_app_map_start(lloc_app_t *app)
{
#if LLOC_CFG_MAP_STORE
    if (!app->map_store_ok || app->map_store.active == LLOC_MAP_BANK_NONE) {
        return;
    }
    if (lloc_app_core_cfg(app)->loc.map_source != LLOC_LOC_MAP_GIVEN) {
        lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "map: stored, not used (loc.map_source is not GIVEN); lines", NULL,
                        true, app->map_store.cur.n_lines);
        return;
    }
    if (prv_use_stored(app) == LLOC_OK) {
        lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "map: from flash, lines", NULL, true, app->map_store.cur.n_lines);
    } else {
        lloc_app_hl_log(app, LLOC_HL_LEVEL_ERROR, "map: the stored map was refused by the localizer", NULL, false, 0u);
    }
#else
    (void)app;
#endif
}

/* Where the map in use came from (a first-scan map shows once it is built). */
static uint8_t prv_source(const lloc_app_t *app)
{
    if (app->map_src != LLOC_HL_MAP_SRC_NONE) {
        return app->map_src;
    }
    return lloc_app_core_map_lines(app) > 0u ? LLOC_HL_MAP_SRC_SCAN : LLOC_HL_MAP_SRC_NONE;
}

#if LLOC_CFG_MAP_STORE
/* After a commit: the new map into use when the map in use is the store's or a given one is
 * wanted (a localizer left on the old bank would lose it at the next upload's erase). */
static void prv_committed(lloc_app_t *app)
{
    app->stats.map_commits++;
    const lloc_map_store_t *ms = &app->map_store;
    if (app->map_src != LLOC_HL_MAP_SRC_STORE && lloc_app_core_cfg(app)->loc.map_source != LLOC_LOC_MAP_GIVEN) {
        lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "map: uploaded and stored (used from the next start with "
                        "loc.map_source GIVEN); lines", NULL, true, ms->cur.n_lines);
        return;
    }
    if (prv_use_stored(app) == LLOC_OK) {
        lloc_app_hl_log(app, LLOC_HL_LEVEL_INFO, "map: uploaded, stored and in use; lines", NULL, true,
                        ms->cur.n_lines);
        return;
    }
    /* the float build: unreachable (the store checked every line); the fixed one: a map beyond its
     * formats or its store. No dangling bank either way. */
    lloc_app_core_clear_map(app);
    app->map_src = LLOC_HL_MAP_SRC_NONE;
    lloc_app_hl_log(app, LLOC_HL_LEVEL_ERROR, "map: the uploaded map was refused by the localizer", NULL, false, 0u);
}

/* One request on the store; *n_lines: the lines the answer reports. Reads app->hl_msg. */
static lloc_status_t prv_store_op(lloc_app_t *app, uint8_t op, uint16_t *n_lines)
{
    lloc_map_store_t *ms = &app->map_store;
    const lloc_hl_map_req_t *rq = &app->hl_msg.u.map_req;
    if (!app->map_store_ok) {
        return LLOC_ERR_IO;
    }
    switch (op) {
    case LLOC_HL_MAP_BEGIN: {
        lloc_map_store_info_t d;
        memset(&d, 0, sizeof d);
        d.n_lines = rq->n_lines;
        d.nx = rq->nx;
        d.ny = rq->ny;
        d.n_ids = rq->n_ids;
        d.x0_m = rq->x0_m;
        d.y0_m = rq->y0_m;
        d.cell_m = rq->cell_m;
        d.stream_crc = rq->stream_crc;
        *n_lines = rq->n_lines;
        /* the erase stalls a target for seconds: say so, and get it out first */
        lloc_app_hl_log(app, LLOC_HL_LEVEL_WARN,
                        "map upload: erasing flash, the robot stalls (STM32F4: 1-2 s per 128 KiB; stand still); "
                        "payload bytes", NULL, true, lloc_map_store_payload_len(d.n_lines, d.nx, d.ny, d.n_ids));
        lloc_app_hl_flush(app);  /* (the log reused hl_msg: the request's fields are in d) */
        return lloc_map_store_begin(ms, &d);
    }
    case LLOC_HL_MAP_DATA:
        *n_lines = ms->up.n_lines;
        return lloc_map_store_data(ms, rq->offset, rq->data, rq->n);
    case LLOC_HL_MAP_COMMIT: {
        *n_lines = ms->up.n_lines;
        const lloc_status_t st = lloc_map_store_commit(ms);
        if (st == LLOC_OK) {
            prv_committed(app);
        }
        return st;
    }
    case LLOC_HL_MAP_ABORT:
        lloc_map_store_abort(ms);
        return LLOC_OK;
    default:
        return LLOC_ERR_NOT_FOUND;
    }
}
#endif

#if LLOC_CFG_MAP_STORE && LLOC_CFG_FIXED
/* A BEGIN the store would take but the fixed core could not use (more lines than its map holds,
 * an index): refused before the erase, LLOC_MAP_WHAT_* (NONE: taken). */
static uint8_t prv_core_refuses(const lloc_hl_map_req_t *rq)
{
    if (rq->n_lines > LLOC_APP_CORE_MAP_LINES) {
        return LLOC_MAP_WHAT_LINES;
    }
    return rq->nx > 0u || rq->ny > 0u || rq->n_ids > 0u ? LLOC_MAP_WHAT_GRID : LLOC_MAP_WHAT_NONE;
}
#endif

void lloc_app_hl_map_req(lloc_app_t *app, uint16_t req_seq, lloc_status_t refused)
{
    const uint8_t op = app->hl_msg.u.map_req.op;
    uint16_t n_lines = lloc_app_core_map_lines(app);
    lloc_status_t st = refused;
    lloc_hl_map_resp_t r;
    memset(&r, 0, sizeof r);
    r.bank = LLOC_MAP_BANK_NONE;
#if LLOC_CFG_MAP_STORE
    uint8_t core_what = LLOC_MAP_WHAT_NONE;
#if LLOC_CFG_FIXED
    if (op == LLOC_HL_MAP_BEGIN && refused == LLOC_OK) {
        core_what = prv_core_refuses(&app->hl_msg.u.map_req);
    }
#endif
    if (core_what != LLOC_MAP_WHAT_NONE) {
        st = LLOC_ERR_RANGE;  /* the store and the map in use are not touched */
        n_lines = app->hl_msg.u.map_req.n_lines;
    } else if (op != LLOC_HL_MAP_INFO && refused == LLOC_OK) {
        st = prv_store_op(app, op, &n_lines);
    }
    const lloc_map_store_t *ms = &app->map_store;
    if (app->map_store_ok) {
        r.what = core_what != LLOC_MAP_WHAT_NONE ? core_what : (st != LLOC_OK ? ms->bad_what : LLOC_MAP_WHAT_NONE);
        r.item = core_what != LLOC_MAP_WHAT_NONE ? 0u : ms->bad_item;
        r.bank = ms->active;
        r.seq = ms->active != LLOC_MAP_BANK_NONE ? ms->cur.seq : 0u;
        r.crc = ms->active != LLOC_MAP_BANK_NONE ? ms->cur.stream_crc : 0u;
        r.received = ms->state == LLOC_MAP_UP_DATA ? ms->received : 0u;
        r.bank_bytes = app->map_flash.bank_size;
    }
    if (op == LLOC_HL_MAP_INFO || refused != LLOC_OK) {
        n_lines = lloc_app_core_map_lines(app);
    }
#else
    /* no map store in this build: a bigger map than it holds is RANGE (with the capacity) */
    if (refused != LLOC_OK) {
        /* the receiver's refusal stands */
    } else if (op == LLOC_HL_MAP_BEGIN) {
        n_lines = app->hl_msg.u.map_req.n_lines;
        const bool too_big = n_lines > LLOC_APP_CORE_MAP_LINES;
        st = too_big ? LLOC_ERR_RANGE : LLOC_ERR_STATE;
        r.what = too_big ? LLOC_MAP_WHAT_LINES : LLOC_MAP_WHAT_NONE;
    } else if (op != LLOC_HL_MAP_INFO) {
        st = op <= LLOC_HL_MAP_OP_MAX ? LLOC_ERR_STATE : LLOC_ERR_NOT_FOUND;
    }
#endif
    app->stats.map_requests++;
    if (st != LLOC_OK) {
        app->stats.map_refused++;
    }
    r.req_seq = req_seq;
    r.op = op;
    r.source = prv_source(app);
    r.result = (int16_t)st;
    r.n_lines = n_lines;
    r.capacity = (uint16_t)LLOC_APP_CORE_MAP_LINES;
    app->hl_msg.type = LLOC_HL_MAP_RESP;
    app->hl_msg.u.map_resp = r;
    lloc_app_hl_send(app);
}
