/* Lawicel SLCAN text codec and adapter state machine (see slcan.h; part of the posix port). */
#include "slcan.h"

#include <string.h>

static const char prv_hex[] = "0123456789ABCDEF";

/* Value of one hex digit, or -1. */
static int prv_hexval(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return -1;
}

/* n (<= 8) hex digits to *v; false on a non-hex character. */
static bool prv_hex_u32(const char *s, size_t n, uint32_t *v)
{
    uint32_t acc = 0u;
    for (size_t i = 0u; i < n; i++) {
        const int d = prv_hexval(s[i]);
        if (d < 0) {
            return false;
        }
        acc = (acc << 4) | (uint32_t)d;
    }
    *v = acc;
    return true;
}

static void prv_put_hex(char *dst, uint32_t v, size_t digits)
{
    for (size_t i = 0u; i < digits; i++) {
        dst[digits - 1u - i] = prv_hex[v & 0xFu];
        v >>= 4;
    }
}

lloc_status_t lloc_slcan_encode(const lloc_slcan_frame_t *f, bool with_ts, uint16_t ts_ms, char *dst, size_t cap,
                                size_t *len)
{
    if (f == NULL || dst == NULL || len == NULL || f->dlc > 8u) {
        return LLOC_ERR_ARG;
    }
    if (f->id > (f->ext ? LLOC_SLCAN_EXT_MAX : LLOC_SLCAN_STD_MAX)) {
        return LLOC_ERR_ARG;
    }
    const size_t id_digits = f->ext ? 8u : 3u;
    const size_t data_chars = f->rtr ? 0u : 2u * (size_t)f->dlc;
    const size_t need = 1u + id_digits + 1u + data_chars + (with_ts ? 4u : 0u) + 1u;
    if (cap < need) {
        return LLOC_ERR_FULL;
    }
    size_t k = 0u;
    dst[k++] = (char)(f->rtr ? (f->ext ? 'R' : 'r') : (f->ext ? 'T' : 't'));
    prv_put_hex(&dst[k], f->id, id_digits);
    k += id_digits;
    dst[k++] = (char)('0' + f->dlc);
    if (!f->rtr) {
        for (size_t i = 0u; i < f->dlc; i++) {
            prv_put_hex(&dst[k], f->data[i], 2u);
            k += 2u;
        }
    }
    if (with_ts) {
        prv_put_hex(&dst[k], (uint32_t)ts_ms % LLOC_SLCAN_TS_MOD_MS, 4u);
        k += 4u;
    }
    dst[k++] = (char)LLOC_SLCAN_CR;
    *len = k;
    return LLOC_OK;
}

/* ---- parser ---------------------------------------------------------------------------------- */

void lloc_slcan_rx_init(lloc_slcan_rx_t *rx)
{
    if (rx != NULL) {
        (void)memset(rx, 0, sizeof(*rx));
    }
}

static lloc_status_t prv_parse_frame(const char *line, size_t n, lloc_slcan_cmd_t *cmd)
{
    const char c = line[0];
    const bool ext = (c == 'T' || c == 'R');
    const bool rtr = (c == 'r' || c == 'R');
    const size_t id_digits = ext ? 8u : 3u;
    if (n < 1u + id_digits + 1u) {
        return LLOC_ERR_FORMAT;
    }
    uint32_t id = 0u;
    if (!prv_hex_u32(&line[1], id_digits, &id) || id > (ext ? LLOC_SLCAN_EXT_MAX : LLOC_SLCAN_STD_MAX)) {
        return LLOC_ERR_FORMAT;
    }
    const char d = line[1u + id_digits];
    if (d < '0' || d > '8') {
        return LLOC_ERR_FORMAT;
    }
    const uint8_t dlc = (uint8_t)(d - '0');
    const size_t head = 2u + id_digits;
    const size_t data_chars = rtr ? 0u : 2u * (size_t)dlc;
    if (n != head + data_chars && n != head + data_chars + 4u) {
        return LLOC_ERR_FORMAT;
    }
    lloc_slcan_frame_t f;
    (void)memset(&f, 0, sizeof(f));
    f.id = id;
    f.ext = ext;
    f.rtr = rtr;
    f.dlc = dlc;
    for (size_t i = 0u; i < data_chars / 2u; i++) {
        uint32_t byte = 0u;
        if (!prv_hex_u32(&line[head + 2u * i], 2u, &byte)) {
            return LLOC_ERR_FORMAT;
        }
        f.data[i] = (uint8_t)byte;
    }
    cmd->has_ts = false;
    cmd->arg = 0u;
    if (n == head + data_chars + 4u) {
        uint32_t ts = 0u;
        if (!prv_hex_u32(&line[head + data_chars], 4u, &ts)) {
            return LLOC_ERR_FORMAT;
        }
        cmd->has_ts = true;
        cmd->arg = ts;
    }
    cmd->kind = LLOC_SLCAN_CMD_FRAME;
    cmd->frame = f;
    return LLOC_OK;
}

lloc_status_t lloc_slcan_parse_line(const char *line, size_t n, lloc_slcan_cmd_t *cmd)
{
    if (cmd == NULL || (line == NULL && n > 0u)) {
        return LLOC_ERR_ARG;
    }
    (void)memset(cmd, 0, sizeof(*cmd));
    if (n == 0u) {
        cmd->kind = LLOC_SLCAN_CMD_EMPTY;
        return LLOC_OK;
    }
    if (n > LLOC_SLCAN_MAX_LINE) {
        return LLOC_ERR_FORMAT;
    }
    for (size_t i = 0u; i < n; i++) {
        const unsigned char u = (unsigned char)line[i];
        if (u < 0x20u || u > 0x7Eu) {
            return LLOC_ERR_FORMAT;
        }
    }
    uint32_t v = 0u;
    switch (line[0]) {
    case 't':
    case 'T':
    case 'r':
    case 'R':
        return prv_parse_frame(line, n, cmd);
    case 'S':
        if (n != 2u || line[1] < '0' || line[1] > '8') {
            return LLOC_ERR_FORMAT;
        }
        cmd->kind = LLOC_SLCAN_CMD_BITRATE;
        cmd->arg = (uint32_t)(line[1] - '0');
        return LLOC_OK;
    case 's':
        if (n != 5u || !prv_hex_u32(&line[1], 4u, &v)) {
            return LLOC_ERR_FORMAT;
        }
        cmd->kind = LLOC_SLCAN_CMD_BTR;
        cmd->arg = v;
        return LLOC_OK;
    case 'Z':
        if (n != 2u || (line[1] != '0' && line[1] != '1')) {
            return LLOC_ERR_FORMAT;
        }
        cmd->kind = LLOC_SLCAN_CMD_TIMESTAMP;
        cmd->arg = (uint32_t)(line[1] - '0');
        return LLOC_OK;
    case 'M':
    case 'm':
        if (n != 9u || !prv_hex_u32(&line[1], 8u, &v)) {
            return LLOC_ERR_FORMAT;
        }
        cmd->kind = line[0] == 'M' ? LLOC_SLCAN_CMD_ACC_CODE : LLOC_SLCAN_CMD_ACC_MASK;
        cmd->arg = v;
        return LLOC_OK;
    case 'O':
    case 'L':
    case 'C':
    case 'F':
    case 'V':
    case 'v':
    case 'N':
        if (n != 1u) {
            return LLOC_ERR_FORMAT;
        }
        cmd->kind = line[0] == 'O'   ? LLOC_SLCAN_CMD_OPEN
                    : line[0] == 'L' ? LLOC_SLCAN_CMD_LISTEN
                    : line[0] == 'C' ? LLOC_SLCAN_CMD_CLOSE
                    : line[0] == 'F' ? LLOC_SLCAN_CMD_STATUS
                    : line[0] == 'V' ? LLOC_SLCAN_CMD_VERSION
                    : line[0] == 'v' ? LLOC_SLCAN_CMD_FW_VERSION
                                     : LLOC_SLCAN_CMD_SERIAL;
        return LLOC_OK;
    default:
        if ((line[0] >= 'A' && line[0] <= 'Z') || (line[0] >= 'a' && line[0] <= 'z')) {
            cmd->kind = LLOC_SLCAN_CMD_UNSUPPORTED;
            cmd->arg = (uint32_t)(unsigned char)line[0];
            return LLOC_OK;
        }
        return LLOC_ERR_FORMAT;
    }
}

lloc_status_t lloc_slcan_rx_byte(lloc_slcan_rx_t *rx, uint8_t b)
{
    if (rx == NULL) {
        return LLOC_ERR_ARG;
    }
    rx->cnt.bytes++;
    if (b == (uint8_t)'\n') {
        return LLOC_NEED_MORE;
    }
    if (b != LLOC_SLCAN_CR) {
        if (b < 0x20u || b > 0x7Eu) {
            rx->garbage = true;
        }
        if (rx->n < LLOC_SLCAN_MAX_LINE) {
            rx->buf[rx->n++] = (char)b;
        } else {
            rx->overflow = true;
        }
        return LLOC_NEED_MORE;
    }
    /* end of a line */
    const bool overflow = rx->overflow;
    const bool garbage = rx->garbage;
    const size_t n = rx->n;
    rx->n = 0u;
    rx->overflow = false;
    rx->garbage = false;
    if (overflow) {
        rx->cnt.too_long++;
        return LLOC_ERR_FULL;
    }
    if (garbage || lloc_slcan_parse_line(rx->buf, n, &rx->cmd) != LLOC_OK) {
        rx->cnt.bad++;
        return LLOC_ERR_FORMAT;
    }
    rx->cnt.lines_ok++;
    return LLOC_FRAME_READY;
}

/* ---- adapter ----------------------------------------------------------------------------------- */

lloc_status_t lloc_slcan_adapter_init(lloc_slcan_adapter_t *ad, const lloc_slcan_adapter_cfg_t *cfg)
{
    if (ad == NULL || cfg == NULL || cfg->version == NULL || cfg->fw_version == NULL || cfg->serial == NULL) {
        return LLOC_ERR_ARG;
    }
    (void)memset(ad, 0, sizeof(*ad));
    ad->cfg = cfg;
    ad->bitrate = LLOC_SLCAN_BITRATE_NONE;
    return LLOC_OK;
}

/* letter + text + CR, truncated to fit the reply buffer (cap >= LLOC_SLCAN_MAX_ENCODED). */
static size_t prv_text_reply(char *reply, size_t cap, char letter, const char *text)
{
    size_t k = 0u;
    reply[k++] = letter;
    for (size_t i = 0u; text[i] != '\0' && k + 1u < cap && i < LLOC_SLCAN_MAX_LINE - 1u; i++) {
        reply[k++] = text[i];
    }
    reply[k++] = (char)LLOC_SLCAN_CR;
    return k;
}

lloc_status_t lloc_slcan_adapter_handle(lloc_slcan_adapter_t *ad, const lloc_slcan_cmd_t *cmd, char *reply,
                                        size_t cap, size_t *reply_len, bool *to_bus)
{
    if (ad == NULL || ad->cfg == NULL || cmd == NULL || reply == NULL || reply_len == NULL || to_bus == NULL ||
        cap < LLOC_SLCAN_MAX_ENCODED) {
        return LLOC_ERR_ARG;
    }
    *to_bus = false;
    bool ok = false;
    switch (cmd->kind) {
    case LLOC_SLCAN_CMD_FRAME:
        if (ad->open && !ad->listen_only) {
            ad->cnt.frames_to_bus++;
            *to_bus = true;
            reply[0] = cmd->frame.ext ? 'Z' : 'z';
            reply[1] = (char)LLOC_SLCAN_CR;
            *reply_len = 2u;
            return LLOC_OK;
        }
        ad->cnt.frames_refused++;
        break;
    case LLOC_SLCAN_CMD_EMPTY:
        ok = true;
        break;
    case LLOC_SLCAN_CMD_BITRATE:
        if (!ad->open && cmd->arg <= 8u) {
            ad->bitrate = (uint8_t)cmd->arg;
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_BTR:
        if (!ad->open) {
            ad->btr = (uint16_t)cmd->arg;
            ad->bitrate = LLOC_SLCAN_BITRATE_NONE;
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_OPEN:
    case LLOC_SLCAN_CMD_LISTEN:
        if (!ad->open) {
            ad->open = true;
            ad->listen_only = (cmd->kind == LLOC_SLCAN_CMD_LISTEN);
            ad->status_flags = 0u;
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_CLOSE:
        if (ad->open) {
            ad->open = false;
            ad->listen_only = false;
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_STATUS:
        if (ad->open) {
            reply[0] = 'F';
            reply[1] = prv_hex[(ad->status_flags >> 4) & 0xFu];
            reply[2] = prv_hex[ad->status_flags & 0xFu];
            reply[3] = (char)LLOC_SLCAN_CR;
            ad->status_flags = 0u;
            *reply_len = 4u;
            return LLOC_OK;
        }
        break;
    case LLOC_SLCAN_CMD_VERSION:
        *reply_len = prv_text_reply(reply, cap, 'V', ad->cfg->version);
        return LLOC_OK;
    case LLOC_SLCAN_CMD_FW_VERSION:
        *reply_len = prv_text_reply(reply, cap, 'v', ad->cfg->fw_version);
        return LLOC_OK;
    case LLOC_SLCAN_CMD_SERIAL:
        *reply_len = prv_text_reply(reply, cap, 'N', ad->cfg->serial);
        return LLOC_OK;
    case LLOC_SLCAN_CMD_TIMESTAMP:
        if (!ad->open) {
            ad->timestamps = (cmd->arg != 0u);
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_ACC_CODE:
    case LLOC_SLCAN_CMD_ACC_MASK:
        if (!ad->open) {
            if (cmd->kind == LLOC_SLCAN_CMD_ACC_CODE) {
                ad->acc_code = cmd->arg;
            } else {
                ad->acc_mask = cmd->arg;
            }
            ok = true;
        }
        break;
    case LLOC_SLCAN_CMD_UNSUPPORTED:
    default:
        break;
    }
    if (ok) {
        reply[0] = (char)LLOC_SLCAN_CR;
    } else {
        ad->cnt.cmd_errors++;
        reply[0] = (char)LLOC_SLCAN_BEL;
    }
    *reply_len = 1u;
    return LLOC_OK;
}

lloc_status_t lloc_slcan_adapter_reject(lloc_slcan_adapter_t *ad, char *reply, size_t cap, size_t *reply_len)
{
    if (ad == NULL || reply == NULL || reply_len == NULL || cap < 1u) {
        return LLOC_ERR_ARG;
    }
    ad->cnt.cmd_errors++;
    reply[0] = (char)LLOC_SLCAN_BEL;
    *reply_len = 1u;
    return LLOC_OK;
}

lloc_status_t lloc_slcan_adapter_from_bus(const lloc_slcan_adapter_t *ad, const lloc_slcan_frame_t *f,
                                          uint32_t now_ms, char *dst, size_t cap, size_t *len)
{
    if (ad == NULL || f == NULL || dst == NULL || len == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!ad->open) {
        return LLOC_ERR_STATE;
    }
    return lloc_slcan_encode(f, ad->timestamps, (uint16_t)(now_ms % LLOC_SLCAN_TS_MOD_MS), dst, cap, len);
}
