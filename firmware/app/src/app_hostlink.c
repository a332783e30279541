/* The hostlink: per-cycle telemetry in the capture's order (docs/sil.md), STATUS once per second,
 * parameter requests, commands and map requests with their answers (docs/app.md, "Hostlink").
 * Frames go out through app_hl_tx.c (the ring, log lines, parameter answers). */
#include <string.h>

#include "app_core.h"
#include "app_priv.h"
#include "lineloc/hal.h"
#include "lineloc/le_bytes.h"

void lloc_app_hl_start(lloc_app_t *app)
{
    lloc_hostlink_tx_init(&app->hl_tx, 0u);
    lloc_hostlink_rx_init(&app->hl_rx);
    app->hl_rx.keep_refused = LLOC_CFG_ANSWER_MALFORMED != 0;  /* answered by prv_refused */
    app->hl_ring.head = 0u;
    app->hl_ring.len = 0u;
}

/* ---- requests ----------------------------------------------------------------------------- */

/* Answer one PARAM_REQ (op and id as they came) with its PARAM_RESP, counted: st is LLOC_OK for a
 * request that fits its layout (its value then in hl_msg, read before the first answer reuses
 * it), else the refusal of a malformed one (prv_request). */
static void prv_param_req(lloc_app_t *app, uint16_t req_seq, uint8_t op, uint16_t id, lloc_status_t st)
{
    app->stats.hl_param_requests++;
    if (st == LLOC_OK) {
        const lloc_param_desc_t *d = lloc_params_by_id(id);
        switch (op) {
        case LLOC_HL_PARAM_LIST:
            lloc_app_hl_param_list(app, req_seq, id);
            return;
        case LLOC_HL_PARAM_GET:
            st = d != NULL ? LLOC_OK : LLOC_ERR_NOT_FOUND;
            break;
        case LLOC_HL_PARAM_SET: {
            lloc_param_value_t v;
            st = d == NULL ? LLOC_ERR_NOT_FOUND : lloc_app_param_from_hl(d, &app->hl_msg.u.param_req.value, &v);
            if (st == LLOC_OK) {
                st = lloc_app_param_set(app, id, &v, LLOC_APP_SRC_HOSTLINK);
            }
            break;
        }
        case LLOC_HL_PARAM_SAVE:
            st = lloc_app_param_save(app);
            break;
        case LLOC_HL_PARAM_RESET:
            lloc_app_hl_param_resp(app, req_seq, op, id, LLOC_OK);
            lloc_app_param_reset(app);  /* then the new list, req_seq 0 */
            return;
        default:
            st = LLOC_ERR_RANGE;  /* unreachable: unpack checks op */
            break;
        }
    }
    if (st != LLOC_OK) {
        app->stats.hl_param_refused++;
    }
    lloc_app_hl_param_resp(app, req_seq, op, id, st);  /* with the value in force when the id is known */
}

/* The wire's enums are the core's. */
_Static_assert(LLOC_HL_INTEG_STATE_MAX == LLOC_INTEG_LOST && LLOC_HL_RELOC_STATUS_MAX == LLOC_RELOC_REFUSED,
               "INTEG enums");

/* Answer one CMD (its cmd byte as it came) with one CMD_RESP, counted: st is LLOC_OK for a command
 * that fits its layout (its arguments then in hl_msg), else the refusal of a malformed one; an
 * unknown command: LLOC_ERR_NOT_FOUND. */
static void prv_cmd(lloc_app_t *app, uint16_t req_seq, uint8_t cmd, lloc_status_t st)
{
    uint8_t detail = 0u;
    if (st == LLOC_OK) {
        st = LLOC_ERR_NOT_FOUND;
        if (cmd == LLOC_HL_CMD_SET_POSE) {
            lloc_real_t a[LLOC_HL_CMD_NARGS];
            for (size_t i = 0; i < LLOC_HL_CMD_NARGS; ++i) {
                a[i] = (lloc_real_t)app->hl_msg.u.cmd.arg[i];
            }
            st = lloc_app_cmd_set_pose(app, a, &detail);
        } else if (cmd == LLOC_HL_CMD_RELOCALIZE) {
            st = lloc_app_cmd_relocalize(app, &detail);
        } else {
            /* unknown: LLOC_ERR_NOT_FOUND */
        }
    }
    app->stats.hl_cmd_requests++;
    if (st != LLOC_OK) {
        app->stats.hl_cmd_refused++;
    }
    lloc_hl_cmd_resp_t *r = &app->hl_msg.u.cmd_resp;
    app->hl_msg.type = LLOC_HL_CMD_RESP;
    r->req_seq = req_seq;
    r->cmd = cmd;
    r->detail = detail;
    r->result = (int16_t)st;
    lloc_app_integ_now(app, &r->state, &r->reloc_status);
    lloc_app_hl_send(app);
}

/* One request the receiver delivered: a PARAM_REQ, CMD or MAP_REQ whose CRC holds, answered once.
 * A malformed one (its payload does not fit its layout; delivered with keep_refused) is answered
 * with its seq, its first byte (the op or cmd, as far as it came) and why: PARAM_REQ ERR_FORMAT
 * for a wrong length, ERR_NOT_FOUND for an unknown op, ERR_ARG for an unknown value type
 * (docs/protocol/hostlink.md); CMD and MAP_REQ ERR_FORMAT (a wrong length). */
static void prv_request(lloc_app_t *app, const lloc_hostlink_frame_t *fr)
{
    const uint8_t *p = fr->payload;
    /* the type spelled as one of the three, so the unpacker's other cases can go (F1 flash) */
    const uint8_t type = fr->type == LLOC_HL_MAP_REQ ? LLOC_HL_MAP_REQ : (fr->type == LLOC_HL_CMD ? LLOC_HL_CMD : LLOC_HL_PARAM_REQ);
    const uint8_t op = fr->len > 0u ? p[0] : 0xFFu;  /* each of the three starts with its op byte */
    lloc_status_t st = LLOC_OK;
    if (LLOC_CFG_ANSWER_MALFORMED != 0 && fr->check != LLOC_OK) {
        st = LLOC_ERR_FORMAT;
        if (type == LLOC_HL_MAP_REQ) {
            app->hl_msg.u.map_req.op = op;
        } else if (type == LLOC_HL_PARAM_REQ && fr->len == LLOC_HL_PARAM_REQ_SIZE) {
            st = op > LLOC_HL_PARAM_OP_MAX ? LLOC_ERR_NOT_FOUND : LLOC_ERR_ARG;
        } else {
            /* a wrong length */
        }
    } else if (lloc_hostlink_msg_unpack(type, p, fr->len, &app->hl_msg) != LLOC_OK) {
        app->stats.hl_rx_ignored++;  /* the receiver checked the layout already */
        return;
    } else {
        /* unpacked into hl_msg */
    }
    if (type == LLOC_HL_MAP_REQ) {
        lloc_app_hl_map_req(app, fr->seq, st);  /* read in place (large): the answer reuses hl_msg */
    } else if (type == LLOC_HL_CMD) {
        prv_cmd(app, fr->seq, op, st);
    } else {
        /* the id as far as it came (bytes 2..3, after op and value type) */
        prv_param_req(app, fr->seq, op, fr->len >= 4u ? lloc_le_get_u16(&p[2]) : 0u, st);
    }
}

static void prv_feed(lloc_app_t *app, const uint8_t *p, size_t n)
{
    size_t off = 0u;
    for (size_t i = 0; i <= n; ++i) {  /* every frame consumes at least its delimiter */
        size_t used = 0u;
        const lloc_status_t st = lloc_hostlink_rx_feed(&app->hl_rx, p + off, n - off, &used);
        off += used;
        if (st != LLOC_FRAME_READY) {
            break;
        }
        const uint8_t type = app->hl_rx.frame.type;
        if (type == LLOC_HL_PARAM_REQ || type == LLOC_HL_CMD || type == LLOC_HL_MAP_REQ) {
            prv_request(app, &app->hl_rx.frame);
        } else {
            app->stats.hl_rx_ignored++;
        }
    }
}

void lloc_app_hl_poll(lloc_app_t *app)
{
#if LLOC_CFG_APP_UART_LINK
    const bool down = lloc_hal_uart_state(LLOC_HAL_UART_HOST) != LLOC_OK;
    if (down != ((app->flags & LLOC_APP_F_HOST_DOWN) != 0u)) {
        app->flags ^= LLOC_APP_F_HOST_DOWN;
        if (!down) {
            /* back: a frame cut by the failure is dropped (the seq count goes on, so the host
             * counts what the outage cost), and the host is told */
            lloc_hostlink_rx_init(&app->hl_rx);
            app->hl_rx.keep_refused = LLOC_CFG_ANSWER_MALFORMED != 0;
            lloc_app_hl_log(app, LLOC_HL_LEVEL_WARN, "hostlink: device failed and back", NULL, true,
                            lloc_hal_uart_errors(LLOC_HAL_UART_HOST));
        }
    }
    if (down) {
        return;
    }
#endif
    if (lloc_app_uart_drain(app, LLOC_HAL_UART_HOST, prv_feed)) {
        app->stats.hl_drain_limited++;
    }
}

/* ---- telemetry --------------------------------------------------------------------------- */

static void prv_pose(lloc_app_t *app)
{
    lloc_hl_pose_t *p = &app->hl_msg.u.pose;
    app->hl_msg.type = LLOC_HL_POSE;
    p->t_us = (uint32_t)app->in.t_us;
    lloc_app_core_pose_msg(app, p);
    lloc_app_hl_send(app);
}

static void prv_integ(lloc_app_t *app)
{
    lloc_hl_integ_t *g = &app->hl_msg.u.integ;
    app->hl_msg.type = LLOC_HL_INTEG;
    g->t_us = (uint32_t)app->in.t_us;
    lloc_app_core_integ_msg(app, g);
    lloc_app_hl_send(app);  /* an enum out of range is refused (counted): a bug, not traffic */
}

static void prv_segments(lloc_app_t *app, uint32_t t_us)
{
    lloc_hl_segments_t *s = &app->hl_msg.u.segments;
    app->hl_msg.type = LLOC_HL_SEGMENTS;
    s->t_us = t_us;
    uint16_t n = lloc_app_core_n_segments(app);
    if (n > LLOC_HL_SEGMENTS_MAX) {
        app->stats.segments_truncated += (uint32_t)(n - LLOC_HL_SEGMENTS_MAX);
        n = LLOC_HL_SEGMENTS_MAX;
    }
    s->n = n;
    for (uint16_t i = 0; i < n; ++i) {
        lloc_app_core_segment(app, i, &s->s[i]);
    }
    lloc_app_hl_send(app);
}

/* Unlike the segments (prv_segments counts what does not fit), every pair of a cycle is sent. */
_Static_assert(LLOC_LOC_MAX_PAIRS <= LLOC_HL_PAIRS_MAX, "a cycle's pairs fit one PAIRS message");

static void prv_pairs(lloc_app_t *app, uint32_t t_us)
{
    lloc_hl_pairs_t *s = &app->hl_msg.u.pairs;
    app->hl_msg.type = LLOC_HL_PAIRS;
    s->t_us = t_us;
    const uint16_t n = lloc_app_core_n_pairs(app);
    s->n = n;
    for (uint16_t i = 0; i < n; ++i) {
        lloc_app_core_pair(app, i, &s->p[i]);
    }
    lloc_app_hl_send(app);
}

static void prv_updates(lloc_app_t *app)
{
    const uint16_t n = lloc_app_core_n_updates(app);
    for (uint16_t u = 0; u < n; ++u) {
        lloc_hl_update_t *o = &app->hl_msg.u.update;
        app->hl_msg.type = LLOC_HL_UPDATE;
        o->t_us = (uint32_t)app->in.t_us;
        lloc_app_core_update(app, u, o);
        lloc_app_hl_send(app);
    }
}

/* Counters as (id, value): a block of u32 fields starting at id base (the message's t_us is the
 * report's: a full message goes and the next one continues under the same stamp). */
static void prv_status_block(lloc_app_t *app, uint16_t base, const void *fields, size_t size)
{
    lloc_hl_status_t *s = &app->hl_msg.u.status;
    const size_t n = size / sizeof(uint32_t);
    for (size_t i = 0; i < n; ++i) {
        if (s->n == LLOC_HL_STATUS_MAX) {
            lloc_app_hl_send(app);  /* full: this message goes (t_us stays: the send only reads it) */
            app->hl_msg.type = LLOC_HL_STATUS;
            s->n = 0u;
        }
        uint32_t v;
        memcpy(&v, (const uint8_t *)fields + i * sizeof v, sizeof v);
        s->c[s->n].id = (uint16_t)(base + i);
        s->c[s->n].value = v;
        s->n++;
    }
}

/* A block of lloc_app_t's own counters: its first id, where it sits in lloc_app_t, its bytes. */
typedef struct {
    uint16_t base;
    uint16_t off;
    uint16_t size;
} prv_cnt_row_t;

#define PRV_ROW(base, member, size) {(uint16_t)(base), (uint16_t)offsetof(lloc_app_t, member), (uint16_t)(size)}

static void prv_status_rows(lloc_app_t *app, const prv_cnt_row_t *rows, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        prv_status_block(app, rows[i].base, &((const uint8_t *)app)[rows[i].off], rows[i].size);
    }
}

/* The core's blocks: the fixed build's saturations (fx) or every other one. */
static void prv_status_core(lloc_app_t *app, const lloc_app_cnt_block_t *core, size_t nb, bool fx)
{
    for (size_t b = 0; b < nb && b < LLOC_APP_CORE_CNT_BLOCKS; ++b) {
        if ((core[b].base == LLOC_APP_CNT_FX_BASE) == fx) {
            prv_status_block(app, core[b].base, core[b].fields, core[b].size);
        }
    }
}

_Static_assert(sizeof(lloc_app_stats_t) % sizeof(uint32_t) == 0u, "app stats are u32 fields");
_Static_assert(sizeof(lloc_sick_parser_stats_t) % sizeof(uint32_t) == 0u, "sick parser stats are u32 fields");
_Static_assert(sizeof(lloc_sick_session_stats_t) % sizeof(uint32_t) == 0u, "sick session stats are u32 fields");
_Static_assert(sizeof(lloc_can_heading_stats_t) % sizeof(uint32_t) == 0u, "can stats are u32 fields");

/** Ids of the STATUS counters beyond hostlink.h's bases (docs/app.md, "Counters"). */
/* (the core's: app_core.h, LLOC_APP_CNT_LOC_BASE, LLOC_APP_CNT_FX_BASE) */
#define PRV_CNT_SICK_SESSION 0x0210u  /* + index in lloc_sick_session_stats_t (parser: SICK_BASE + i) */
#define PRV_CNT_HAL_RX_DROP  0x0500u  /* + lloc_hal_uart_t: bytes the HAL lost in reception */
#define PRV_CNT_HAL_ERRORS   0x0510u  /* + lloc_hal_uart_t: lloc_hal_uart_errors (device failures, framing) */

/* The counters of one STATUS report (prv_status below) fit the messages the ring sizing counts. */
_Static_assert((size_t)9u + LLOC_APP_CORE_CNT_MAX +
                   (sizeof(lloc_sick_parser_stats_t) + sizeof(lloc_sick_session_stats_t) + sizeof(lloc_can_heading_stats_t) +
                    sizeof(uint32_t) + sizeof(lloc_app_stats_t)) / sizeof(uint32_t) + (size_t)2u * LLOC_HAL_UART_COUNT
                   <= (size_t)LLOC_APP_HL_STATUS_FRAMES * LLOC_HL_STATUS_MAX,
               "STATUS counters exceed LLOC_APP_HL_STATUS_FRAMES messages: update the ring sizing");

/* where STATUS id `id` of the receiver's block sits in lloc_hostlink_counters_t */
#define PRV_HL_CNT_AT(id) (((size_t)(id) - (size_t)1u) * sizeof(uint32_t))
_Static_assert(offsetof(lloc_hostlink_counters_t, frames_ok) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_FRAMES_OK) &&
                   offsetof(lloc_hostlink_counters_t, crc_errors) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_CRC_ERRORS) &&
                   offsetof(lloc_hostlink_counters_t, cobs_errors) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_COBS_ERRORS) &&
                   offsetof(lloc_hostlink_counters_t, oversize) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_OVERSIZE) &&
                   offsetof(lloc_hostlink_counters_t, format_errors) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_FORMAT) &&
                   offsetof(lloc_hostlink_counters_t, bad_version) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_BAD_VERSION) &&
                   offsetof(lloc_hostlink_counters_t, unknown_type) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_UNKNOWN_TYPE) &&
                   offsetof(lloc_hostlink_counters_t, lost_frames) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_LOST) &&
                   offsetof(lloc_hostlink_counters_t, seq_resets) == PRV_HL_CNT_AT(LLOC_HL_CNT_HL_TX_FRAMES) &&
                   LLOC_HL_CNT_HL_FRAMES_OK == 1u,
               "STATUS ids 0x0001..0x0008: the receiver's counters in their struct order, 4 bytes each");

_Static_assert(sizeof(lloc_app_t) <= 0xFFFFu && sizeof(((lloc_app_t *)0)->hl_tx.frames) == sizeof(uint32_t) &&
                   offsetof(lloc_app_t, stats) == offsetof(lloc_app_t, flags) + sizeof(uint32_t) &&
                   sizeof(((lloc_app_t *)0)->flags) == sizeof(uint32_t),
               "counter rows: 16-bit offsets, TX_FRAMES a u32, the app's stats right after its u32 flags");

/* In the report's order: the receiver's first eight counters (ids 0x0001..0x0008 in their struct
 * order), then TX_FRAMES; after the core's blocks the SICK parser's and session's, CAN's, and the
 * app's flags (APP_BASE) followed by its stats (APP_BASE + 1...). */
static const prv_cnt_row_t prv_rows_head[] = {
    PRV_ROW(LLOC_HL_CNT_HL_FRAMES_OK, hl_rx.cnt, offsetof(lloc_hostlink_counters_t, seq_resets)),
    PRV_ROW(LLOC_HL_CNT_HL_TX_FRAMES, hl_tx.frames, sizeof(uint32_t)),
};
static const prv_cnt_row_t prv_rows_tail[] = {
    PRV_ROW(LLOC_HL_CNT_SICK_BASE, sick_parser.stats, sizeof(lloc_sick_parser_stats_t)),
    PRV_ROW(PRV_CNT_SICK_SESSION, sick.stats, sizeof(lloc_sick_session_stats_t)),
    PRV_ROW(LLOC_HL_CNT_CAN_BASE, heading_rx.stats, sizeof(lloc_can_heading_stats_t)),
    PRV_ROW(LLOC_HL_CNT_APP_BASE, flags, sizeof(uint32_t) + sizeof(lloc_app_stats_t)),
};

static void prv_status(lloc_app_t *app, uint32_t t_us)
{
    lloc_hl_status_t *s = &app->hl_msg.u.status;
    app->hl_msg.type = LLOC_HL_STATUS;
    s->t_us = t_us;
    s->n = 0u;
    prv_status_rows(app, prv_rows_head, sizeof prv_rows_head / sizeof prv_rows_head[0]);
    lloc_app_cnt_block_t core[LLOC_APP_CORE_CNT_BLOCKS];
    const size_t nb = lloc_app_core_cnt_blocks(app, core);
    prv_status_core(app, core, nb, false);  /* in the order of the float build's report */
    prv_status_rows(app, prv_rows_tail, sizeof prv_rows_tail / sizeof prv_rows_tail[0]);
    const uint32_t hal[2u * LLOC_HAL_UART_COUNT] = {
        lloc_hal_uart_rx_dropped(LLOC_HAL_UART_LRF), lloc_hal_uart_rx_dropped(LLOC_HAL_UART_HOST),
        lloc_hal_uart_errors(LLOC_HAL_UART_LRF), lloc_hal_uart_errors(LLOC_HAL_UART_HOST)};
    prv_status_block(app, PRV_CNT_HAL_RX_DROP, hal, LLOC_HAL_UART_COUNT * sizeof(uint32_t));
    prv_status_block(app, PRV_CNT_HAL_ERRORS, &hal[LLOC_HAL_UART_COUNT], LLOC_HAL_UART_COUNT * sizeof(uint32_t));
    prv_status_core(app, core, nb, true);  /* the fixed build's, after every other */
    if (s->n > 0u) {
        lloc_app_hl_send(app);
    }
}

void lloc_app_hl_cycle(lloc_app_t *app, const lloc_app_scan_t *scan)
{
    const lloc_loc_input_t *in = &app->in;
    if (lloc_app_core_cfg(app)->app.telemetry != 0u) {
        if (scan != NULL) {
            for (uint32_t first = 0; first < scan->n_beams; first += LLOC_HL_SCAN_MAX_BEAMS) {
                if (lloc_app_core_scan_chunk(scan, app->scan_id, (uint16_t)first, &app->hl_msg) == LLOC_OK) {
                    lloc_app_hl_send(app);
                }
            }
            app->scan_id++;
        }
        if (in->heading_valid != 0u) {
            lloc_hl_heading_t *hd = &app->hl_msg.u.heading;
            app->hl_msg.type = LLOC_HL_HEADING;
            hd->t_us = (uint32_t)in->heading_t_us;  /* the stamp the localizer got: arrival - SampleAge */
            hd->heading_rad = (float)in->heading_rad;
            hd->var_rad2 = (float)in->heading_var_rad2;
            hd->counter = app->heading_used_counter;
            lloc_app_hl_send(app);
        }
        lloc_hl_ticks_t *tk = &app->hl_msg.u.ticks;
        app->hl_msg.type = LLOC_HL_TICKS;
        tk->t_us = (uint32_t)in->t_us;
        tk->left_raw = in->left_raw;
        tk->right_raw = in->right_raw;
        lloc_app_hl_send(app);
        prv_pose(app);
        prv_integ(app);
        if (scan != NULL) {
            prv_segments(app, scan->t_us);
            prv_pairs(app, scan->t_us);
        }
        prv_updates(app);
    }
    if (!app->status_sent || in->t_us - app->last_status_us >= LLOC_APP_STATUS_PERIOD_US) {
        app->status_sent = true;
        app->last_status_us = in->t_us;
        prv_status(app, (uint32_t)in->t_us);
    }
}
