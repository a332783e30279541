/* The hostlink's sending side: whole frames through a byte ring to the HAL UART, log lines and
 * the parameter answers (docs/app.md, "Hostlink"). The layer below the parts that report on the
 * hostlink (app_params.c, app_map.c, app_lrf.c, app_hostlink.c, app.c): it calls none of them. */
#include <string.h>

#include "app_priv.h"
#include "lineloc/hal.h"

/* ---- the output queue -------------------------------------------------------------------- */

void lloc_app_hl_flush(lloc_app_t *app)
{
    lloc_app_ring_t *r = &app->hl_ring;
    if (r->len > 0u) {
        const size_t w = lloc_hal_uart_write(LLOC_HAL_UART_HOST, &r->buf[r->head], r->len);
        const size_t taken = w < r->len ? w : r->len;  /* the rest goes in a later poll */
        r->head = (uint16_t)(r->head + taken);
        r->len = (uint16_t)(r->len - taken);
    }
    if (r->len == 0u) {
        r->head = 0u;
    }
}

/* Free bytes after the held ones. */
static size_t prv_tail_room(const lloc_app_ring_t *r) { return sizeof r->buf - (size_t)r->head - r->len; }

void lloc_app_hl_send(lloc_app_t *app)
{
    lloc_app_ring_t *r = &app->hl_ring;
    const size_t need = lloc_hostlink_tx_need(&app->hl_msg);  /* 0: refused below, counted there */
    if (need != 0u && prv_tail_room(r) < need) {
        lloc_app_hl_flush(app);  /* make room if the HAL takes some now */
        if (r->head > 0u) {
            memmove(r->buf, &r->buf[r->head], r->len);  /* the free bytes in one piece */
            r->head = 0u;
        }
        if (prv_tail_room(r) < need) {
            app->stats.hl_tx_dropped++;
            lloc_hostlink_tx_skip(&app->hl_tx);  /* its seq is used: the host counts the gap as lost */
            return;
        }
    }
    size_t n = 0u;
    if (lloc_hostlink_tx_msg(&app->hl_tx, &app->hl_msg, &r->buf[(size_t)r->head + r->len], prv_tail_room(r), &n) !=
        LLOC_OK) {
        return;  /* counted in hl_tx.errors (a message outside its layout: a bug, not traffic) */
    }
    r->len = (uint16_t)(r->len + n);
    app->stats.hl_tx_frames++;
}

/* ---- log lines --------------------------------------------------------------------------- */

static size_t prv_append(char *dst, size_t at, size_t cap, const char *s)
{
    for (; s != NULL && *s != '\0' && at < cap; ++s) {
        dst[at++] = *s;
    }
    return at;
}

void lloc_app_hl_log(lloc_app_t *app, uint8_t level, const char *text, const char *arg, bool with_num, uint32_t num)
{
    lloc_hl_log_t *lg = &app->hl_msg.u.log;
    memset(lg, 0, sizeof *lg);
    app->hl_msg.type = LLOC_HL_LOG;
    lg->t_us = (uint32_t)lloc_hal_time_us();
    lg->level = level;
    size_t at = prv_append(lg->text, 0u, LLOC_HL_LOG_MAX_TEXT, text);
    at = prv_append(lg->text, at, LLOC_HL_LOG_MAX_TEXT, arg);
    if (with_num) {
        char digits[11];
        size_t nd = 0u;
        do {
            digits[nd++] = (char)('0' + num % 10u);
            num /= 10u;
        } while (num != 0u && nd < sizeof digits);
        at = prv_append(lg->text, at, LLOC_HL_LOG_MAX_TEXT, " ");
        while (nd > 0u && at < LLOC_HL_LOG_MAX_TEXT) {
            lg->text[at++] = digits[--nd];
        }
    }
    lg->n = (uint8_t)at;
    lloc_app_hl_send(app);
}

/* ---- parameter answers -------------------------------------------------------------------- */

void lloc_app_hl_param_resp(lloc_app_t *app, uint16_t req_seq, uint8_t op, uint16_t id, lloc_status_t result)
{
    lloc_hl_param_resp_t *r = &app->hl_msg.u.param_resp;
    memset(r, 0, sizeof *r);
    app->hl_msg.type = LLOC_HL_PARAM_RESP;
    r->req_seq = req_seq;
    r->op = op;
    r->param_id = id;
    r->result = (int16_t)result;
    lloc_param_value_t v;
    if (id != 0u && id != LLOC_HL_PARAM_END && lloc_params_get(&app->cfg, id, &v) == LLOC_OK) {
        lloc_app_param_to_hl(&v, &r->value);
    }
    lloc_app_hl_send(app);
}

void lloc_app_hl_param_list(lloc_app_t *app, uint16_t req_seq, uint16_t first_id)
{
    const size_t n = lloc_params_count();
    for (size_t i = 0; i < n; ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        if (d != NULL && d->id >= first_id) {
            lloc_app_hl_param_resp(app, req_seq, LLOC_HL_PARAM_LIST, d->id, LLOC_OK);
        }
    }
    lloc_app_hl_param_resp(app, req_seq, LLOC_HL_PARAM_LIST, LLOC_HL_PARAM_END, LLOC_OK);
}

_Static_assert(LLOC_APP_LOG_INFO == LLOC_HL_LEVEL_INFO && LLOC_APP_LOG_WARN == LLOC_HL_LEVEL_WARN &&
                   LLOC_APP_LOG_ERROR == LLOC_HL_LEVEL_ERROR, "app.h spells the hostlink levels");
_Static_assert(LLOC_APP_LOG_MAX_TEXT == LLOC_HL_LOG_MAX_TEXT, "app.h spells the hostlink text limit");

lloc_status_t lloc_app_log_frame(uint8_t level, uint16_t seq, uint32_t t_us, const char *text, uint8_t *dst,
                                 size_t cap, size_t *len)
{
    if (text == NULL || dst == NULL || len == NULL || level > LLOC_APP_LOG_ERROR) {
        return LLOC_ERR_ARG;
    }
    uint8_t payload[LLOC_HL_LOG_HDR_SIZE + LLOC_HL_LOG_MAX_TEXT];
    size_t n = 0u;
    while (n < LLOC_HL_LOG_MAX_TEXT && text[n] != '\0') {
        n++;
    }
    for (unsigned i = 0u; i < 4u; i++) {
        payload[i] = (uint8_t)(t_us >> (8u * i));
    }
    payload[4] = level;
    payload[5] = (uint8_t)n;
    (void)memcpy(&payload[LLOC_HL_LOG_HDR_SIZE], text, n);
    const size_t plen = LLOC_HL_LOG_HDR_SIZE + n;
    const lloc_status_t st = lloc_hostlink_payload_check(LLOC_HL_LOG, payload, plen);
    if (st != LLOC_OK) {
        return st;  /* unreachable: the layout is the one checked */
    }
    return lloc_hostlink_frame_encode(LLOC_HL_LOG, seq, payload, plen, dst, cap, len);
}
