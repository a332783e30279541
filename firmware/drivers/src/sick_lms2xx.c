/* SICK LMS 2xx telegrams: CRC, builders, streaming parser, decoders, start-up session.
 * Wire facts: docs/protocol/sick_lms2xx.md (paraphrased from open drivers, see there). */
#include "lineloc/sick_lms2xx.h"

#include <string.h>

#include "lineloc/le_bytes.h"

/* Kept out of line where GCC's -Os inlining copies a helper into several callers (F103 flash). */
#define PRV_NOINLINE __attribute__((noinline))

_Static_assert(LLOC_SICK_MAX_TELEGRAM == 818u, "4 header + 812 payload + 2 CRC");
_Static_assert(LLOC_SICK_MAX_TELEGRAM <= UINT16_MAX, "parser indices are 16 bit");

/* ------------------------------------------------------------------------------------------ */
/* CRC                                                                                         */
/* ------------------------------------------------------------------------------------------ */

uint16_t lloc_sick_crc16(const uint8_t *p, size_t n)
{
    uint16_t crc = 0u;
    uint8_t prev = 0u;
    for (size_t i = 0; i < n; ++i) {
        const uint8_t cur = p[i];
        if ((crc & 0x8000u) != 0u) {
            crc = (uint16_t)(((uint16_t)(crc & 0x7FFFu) << 1) ^ 0x8005u);
        } else {
            crc = (uint16_t)(crc << 1);
        }
        crc ^= (uint16_t)(((uint16_t)prev << 8) | cur);
        prev = cur;
    }
    return crc;
}

/* ------------------------------------------------------------------------------------------ */
/* Builders                                                                                    */
/* ------------------------------------------------------------------------------------------ */

lloc_status_t lloc_sick_build(uint8_t adr, uint8_t cmd, const uint8_t *data, size_t n, uint8_t *out,
                              size_t cap, size_t *out_len)
{
    if (out == NULL || out_len == NULL || (data == NULL && n > 0u) || n + 1u > LLOC_SICK_MAX_PAYLOAD) {
        return LLOC_ERR_ARG;
    }
    const size_t total = LLOC_SICK_HEADER_LEN + 1u + n + LLOC_SICK_TRAILER_LEN;
    if (cap < total) {
        return LLOC_ERR_FULL;
    }
    const uint16_t len = (uint16_t)(n + 1u);
    out[0] = LLOC_SICK_STX;
    out[1] = adr;
    out[2] = (uint8_t)(len & 0xFFu);
    out[3] = (uint8_t)(len >> 8);
    out[4] = cmd;
    if (n > 0u) {
        (void)memcpy(&out[5], data, n);
    }
    const uint16_t crc = lloc_sick_crc16(out, total - 2u);
    out[total - 2u] = (uint8_t)(crc & 0xFFu);
    out[total - 1u] = (uint8_t)(crc >> 8);
    *out_len = total;
    return LLOC_OK;
}

lloc_status_t lloc_sick_build_status(uint8_t adr, uint8_t *out, size_t cap, size_t *out_len)
{
    return lloc_sick_build(adr, LLOC_SICK_CMD_STATUS, NULL, 0u, out, cap, out_len);
}

uint16_t lloc_sick_variant_beams(uint16_t angle_deg, uint16_t res_cdeg)
{
    if (angle_deg == 180u && (res_cdeg == 100u || res_cdeg == 50u)) {
        return (uint16_t)(18000u / res_cdeg + 1u);
    }
    if (angle_deg == 100u && (res_cdeg == 100u || res_cdeg == 50u || res_cdeg == 25u)) {
        return (uint16_t)(10000u / res_cdeg + 1u);
    }
    return 0u;  /* 0.25 deg only with 100 deg */
}

lloc_status_t lloc_sick_build_variant(uint8_t adr, uint16_t angle_deg, uint16_t res_cdeg, uint8_t *out,
                                      size_t cap, size_t *out_len)
{
    if (lloc_sick_variant_beams(angle_deg, res_cdeg) == 0u) {
        return LLOC_ERR_RANGE;
    }
    const uint8_t d[4] = {(uint8_t)(angle_deg & 0xFFu), (uint8_t)(angle_deg >> 8), (uint8_t)(res_cdeg & 0xFFu),
                          (uint8_t)(res_cdeg >> 8)};
    return lloc_sick_build(adr, LLOC_SICK_CMD_VARIANT, d, sizeof d, out, cap, out_len);
}

lloc_status_t lloc_sick_build_mode(uint8_t adr, uint8_t mode, uint8_t *out, size_t cap, size_t *out_len)
{
    return lloc_sick_build(adr, LLOC_SICK_CMD_MODE, &mode, 1u, out, cap, out_len);
}

uint8_t lloc_sick_baud_code(uint32_t baud)
{
    switch (baud) {
    case 9600u: return LLOC_SICK_MODE_BAUD_9600;
    case 19200u: return LLOC_SICK_MODE_BAUD_19200;
    case 38400u: return LLOC_SICK_MODE_BAUD_38400;
    case 500000u: return LLOC_SICK_MODE_BAUD_500K;
    default: return 0u;
    }
}

uint32_t lloc_sick_baud_from_divisor(uint8_t div)
{
    /* the LMS reports its UART divisor: about 1 MHz / (div + 1) */
    switch (div) {
    case 0x67u: return 9600u;
    case 0x33u: return 19200u;
    case 0x19u: return 38400u;
    case 0x01u: return 500000u;
    default: return 0u;
    }
}

lloc_status_t lloc_sick_build_baud(uint8_t adr, uint32_t baud, uint8_t *out, size_t cap, size_t *out_len)
{
    const uint8_t code = lloc_sick_baud_code(baud);
    if (code == 0u) {
        return LLOC_ERR_RANGE;
    }
    return lloc_sick_build_mode(adr, code, out, cap, out_len);
}

lloc_status_t lloc_sick_build_request_scan(uint8_t adr, uint8_t *out, size_t cap, size_t *out_len)
{
    const uint8_t all_values = 0x01u;
    return lloc_sick_build(adr, LLOC_SICK_CMD_GET_VALUES, &all_values, 1u, out, cap, out_len);
}

/* ------------------------------------------------------------------------------------------ */
/* Streaming parser                                                                            */
/* ------------------------------------------------------------------------------------------ */

void lloc_sick_parser_init(lloc_sick_parser_t *p)
{
    if (p != NULL) {
        (void)memset(p, 0, sizeof *p);
        p->adr_filter = LLOC_SICK_ADR_ANY;
    }
}

void lloc_sick_parser_set_adr_filter(lloc_sick_parser_t *p, uint16_t adr)
{
    if (p != NULL) {
        p->adr_filter = adr > 0xFFu ? LLOC_SICK_ADR_ANY : adr;
    }
}

const lloc_sick_event_t *lloc_sick_parser_event(const lloc_sick_parser_t *p)
{
    return &p->ev;
}

void lloc_sick_parser_flush(lloc_sick_parser_t *p)
{
    if (p == NULL) {
        return;
    }
    if (!p->holding) {
        p->stats.flushed_bytes += p->fill;
    }
    p->stats.flushed_bytes += (uint32_t)(p->replay_end - p->replay_pos);
    p->fill = 0u;
    p->need = 0u;
    p->replay_pos = 0u;
    p->replay_end = 0u;
    p->holding = false;
}

/* The candidate in buf[0..fill) is not a telegram: drop its STX and re-scan the rest, followed by
 * whatever was still waiting to be re-scanned. Writes during a re-scan land at or before the read
 * position, so buf can be reused in place. */
static void prv_reject(lloc_sick_parser_t *p)
{
    const uint16_t rest = (uint16_t)(p->replay_end - p->replay_pos);
    p->stats.skipped_bytes++;  /* the false STX */
    if (rest > 0u) {
        (void)memmove(&p->buf[p->fill], &p->buf[p->replay_pos], rest);
    }
    const uint16_t end = (uint16_t)(p->fill + rest);
    if (end > 1u) {
        p->replay_pos = 1u;
        p->replay_end = end;
    } else {
        p->replay_pos = 0u;
        p->replay_end = 0u;
    }
    p->fill = 0u;
    p->need = 0u;
}

/* One byte; true when it completes an event. */
static bool prv_byte(lloc_sick_parser_t *p, uint8_t b)
{
    if (p->fill == 0u) {
        if (b == LLOC_SICK_STX) {
            p->buf[0] = b;
            p->fill = 1u;
        } else if (b == LLOC_SICK_ACK || b == LLOC_SICK_NAK) {
            (void)memset(&p->ev, 0, sizeof p->ev);
            p->ev.kind = (b == LLOC_SICK_ACK) ? LLOC_SICK_EV_ACK : LLOC_SICK_EV_NAK;
            if (b == LLOC_SICK_ACK) {
                p->stats.acks++;
            } else {
                p->stats.naks++;
            }
            return true;
        } else {
            p->stats.skipped_bytes++;
        }
        return false;
    }
    p->buf[p->fill++] = b;
    if (p->fill == 2u && p->adr_filter != LLOC_SICK_ADR_ANY && b != p->adr_filter) {
        prv_reject(p);
        return false;
    }
    if (p->fill == LLOC_SICK_HEADER_LEN) {
        const uint16_t len = lloc_le_get_u16(&p->buf[2]);
        if (len == 0u || len > LLOC_SICK_MAX_PAYLOAD) {
            p->stats.bad_len++;
            prv_reject(p);
            return false;
        }
        p->need = (uint16_t)(len + LLOC_SICK_HEADER_LEN + LLOC_SICK_TRAILER_LEN);
        return false;
    }
    if (p->need == 0u || p->fill < p->need) {
        return false;
    }
    const uint16_t crc_rx = lloc_le_get_u16(&p->buf[p->need - 2u]);
    if (lloc_sick_crc16(p->buf, (size_t)p->need - 2u) != crc_rx) {
        p->stats.crc_errors++;
        prv_reject(p);
        return false;
    }
    p->stats.telegrams_ok++;
    p->ev.kind = LLOC_SICK_EV_TELEGRAM;
    p->ev.adr = p->buf[1];
    p->ev.len = (uint16_t)(p->need - LLOC_SICK_HEADER_LEN - LLOC_SICK_TRAILER_LEN);
    p->ev.cmd = p->buf[4];
    p->ev.data_len = (uint16_t)(p->ev.len - 1u);
    p->ev.data = &p->buf[5];
    p->holding = true;
    return true;
}

/* Re-scan queued bytes; true when one of them completes an event (the rest stay queued). */
static bool prv_drain(lloc_sick_parser_t *p)
{
    while (p->replay_pos < p->replay_end) {
        const uint8_t b = p->buf[p->replay_pos++];
        if (p->replay_pos == p->replay_end) {
            p->replay_pos = 0u;
            p->replay_end = 0u;
        }
        if (prv_byte(p, b)) {
            return true;
        }
    }
    return false;
}

lloc_status_t lloc_sick_feed(lloc_sick_parser_t *p, const uint8_t *bytes, size_t n, size_t *consumed)
{
    if (consumed != NULL) {
        *consumed = 0u;
    }
    if (p == NULL || consumed == NULL || (bytes == NULL && n > 0u)) {
        return LLOC_ERR_ARG;
    }
    if (p->holding) {  /* the last event's telegram is done with */
        p->holding = false;
        p->fill = 0u;
        p->need = 0u;
    }
    /* re-scanned bytes (queued by a rejection) always go before the next input byte */
    if (prv_drain(p)) {
        return LLOC_FRAME_READY;
    }
    for (size_t i = 0; i < n; ++i) {
        *consumed = i + 1u;
        if (prv_byte(p, bytes[i]) || prv_drain(p)) {
            return LLOC_FRAME_READY;
        }
    }
    return LLOC_NEED_MORE;
}

/* ------------------------------------------------------------------------------------------ */
/* Decoders                                                                                    */
/* ------------------------------------------------------------------------------------------ */

void lloc_sick_status_decode(uint8_t raw, lloc_sick_status_t *st)
{
    if (st == NULL) {
        return;
    }
    st->raw = raw;
    st->severity = (uint8_t)(raw & 0x07u);
    st->implausible = (raw & 0x40u) != 0u;
    st->pollution = (raw & 0x80u) != 0u;
}

_Static_assert(LLOC_SICK_RANGE_8M == 0u && LLOC_SICK_RANGE_16M == 1u && LLOC_SICK_RANGE_32M == 2u &&
                   LLOC_SICK_RANGE_16BIT == 3u, "range mode m: a mask of 13 + m bits (16 for 16BIT)");

uint8_t lloc_sick_value_decode(uint16_t word, uint8_t range_mode, uint16_t *range_raw, uint8_t *flags)
{
    /* 8M 0x1FFF, 16M 0x3FFF, 32M 0x7FFF, 16BIT 0xFFFF: 16 bits less 3 - mode; an unknown mode none */
    const uint32_t drop = (uint32_t)LLOC_SICK_RANGE_16BIT - (uint32_t)range_mode;
    const uint16_t mask = range_mode <= LLOC_SICK_RANGE_16BIT ? (uint16_t)((uint32_t)0xFFFFu >> drop) : 0u;
    const uint16_t r = (uint16_t)(word & mask);
    if (range_raw != NULL) {
        *range_raw = r;
    }
    if (flags != NULL) {
        *flags = (uint8_t)((uint16_t)(word & (uint16_t)~mask) >> 8);
    }
    if (mask == 0u) {
        return LLOC_SICK_CODE_RESERVED;
    }
    if (range_mode == LLOC_SICK_RANGE_16BIT || r < (uint16_t)(mask - 8u)) {
        return LLOC_SICK_CODE_VALID;
    }
    /* the top 9 values of the range field are codes, by mask - r */
    static const uint8_t codes[9] = {LLOC_SICK_CODE_NOT_VALID, LLOC_SICK_CODE_DAZZLE,    LLOC_SICK_CODE_OVERFLOW,
                                     LLOC_SICK_CODE_RESERVED,  LLOC_SICK_CODE_SN_LOW,    LLOC_SICK_CODE_CH1_ERROR,
                                     LLOC_SICK_CODE_RESERVED,  LLOC_SICK_CODE_RESERVED,  LLOC_SICK_CODE_OVER_MAX};
    return codes[(uint16_t)(mask - r)];
}

uint8_t lloc_sick_code_beam_status(uint8_t code)
{
    static const uint8_t status[8] = {LLOC_BEAM_OK,        LLOC_BEAM_ERROR,     LLOC_BEAM_DAZZLE,
                                      LLOC_BEAM_ERROR,     LLOC_BEAM_NO_RETURN, LLOC_BEAM_ERROR,
                                      LLOC_BEAM_NO_RETURN, LLOC_BEAM_ERROR};  /* by LLOC_SICK_CODE_* */
    return code < sizeof status ? status[code] : LLOC_BEAM_ERROR;
}

static bool prv_is_reply(const lloc_sick_event_t *ev, uint8_t cmd)
{
    return ev != NULL && ev->kind == LLOC_SICK_EV_TELEGRAM && ev->cmd == cmd && ev->data != NULL &&
           ev->data_len >= 1u && ev->len == (uint16_t)(ev->data_len + 1u);
}

/* The B0 telegram's checks and its values into range_mm/status (the part both scan types share);
 * *in filled as far as the header allowed. */
static lloc_status_t prv_b0_values(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg,
                                   uint16_t *range_mm, uint8_t *status, lloc_sick_b0_info_t *in)
{
    const uint16_t expected = lloc_sick_variant_beams(cfg->angle_deg, cfg->res_cdeg);
    if (expected == 0u || cfg->range_mode > LLOC_SICK_RANGE_16BIT) {
        return LLOC_ERR_ARG;
    }
    if (!prv_is_reply(ev, LLOC_SICK_REPLY_VALUES) || ev->data_len < 3u) {
        return LLOC_ERR_FORMAT;
    }
    const uint8_t *d = ev->data;
    in->count_raw = lloc_le_get_u16(&d[0]);
    in->n = (uint16_t)(in->count_raw & 0x03FFu);
    in->partial_index = (uint8_t)((in->count_raw >> 11) & 0x03u);
    in->partial = (in->count_raw & 0x2000u) != 0u;
    in->units = (uint8_t)(in->count_raw >> 14);
    lloc_sick_status_decode(d[ev->data_len - 1u], &in->status);
    if (ev->data_len != (uint32_t)in->n * 2u + 3u || in->n == 0u || in->n > LLOC_CFG_MAX_BEAMS ||
        in->n != expected || in->units > LLOC_SICK_UNITS_10CM || in->partial) {
        return LLOC_ERR_FORMAT;
    }
    static const uint32_t mm_per_unit[3] = {10u, 1u, 100u};  /* cm, mm, 10 cm */
    const uint32_t mult = mm_per_unit[in->units];
    for (uint16_t i = 0; i < in->n; ++i) {
        const uint16_t w = lloc_le_get_u16(&d[2u + 2u * i]);
        uint16_t r = 0u;
        uint8_t fl = 0u;
        const uint8_t code = lloc_sick_value_decode(w, cfg->range_mode, &r, &fl);
        in->flags_any |= fl;
        in->code_counts[code]++;
        uint8_t bs = lloc_sick_code_beam_status(code);
        uint32_t mm = 0u;
        if (bs == LLOC_BEAM_OK) {
            mm = (uint32_t)r * mult;
            if (mm > UINT16_MAX) {  /* 8 m mode in cm reaches 81.82 m: beyond 16-bit millimetres */
                bs = LLOC_BEAM_OUT_OF_RANGE;
                mm = 0u;
            } else {
                in->n_valid++;
            }
        }
        range_mm[i] = (uint16_t)mm;
        status[i] = bs;
    }
    return LLOC_OK;
}

/* The part of both B0 decoders that does not depend on the scan type: the info record zeroed
 * (the caller's, or a local one), the arguments checked, the ranges and statuses written to the
 * scan's arrays (range_mm and status are NULL when the scan is); *n the beams decoded. */
static lloc_status_t prv_b0_decode(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg, uint16_t *range_mm,
                                   uint8_t *status, lloc_sick_b0_info_t *info, uint16_t *n)
{
    lloc_sick_b0_info_t local;
    /* cppcheck-suppress uninitvar ; only its address is taken here, the memset below writes it */
    lloc_sick_b0_info_t *in = (info != NULL) ? info : &local;
    (void)memset(in, 0, sizeof *in);
    if (ev == NULL || cfg == NULL || range_mm == NULL || status == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_status_t st = prv_b0_values(ev, cfg, range_mm, status, in);
    *n = in->n;
    return st;
}

lloc_status_t lloc_sick_decode_b0(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg, uint32_t t_us,
                                  lloc_scan_t *scan, lloc_sick_b0_info_t *info)
{
    uint16_t n = 0u;
    const lloc_status_t st = prv_b0_decode(ev, cfg, scan != NULL ? scan->range_mm : NULL,
                                           scan != NULL ? scan->status : NULL, info, &n);
    if (st != LLOC_OK) {
        return st;
    }
    const lloc_real_t deg = LLOC_PI / LLOC_R(180.0);
    scan->t_us = t_us;
    scan->n_beams = n;
    /* beam 0 is the LMS's right-hand side: -angle/2 from straight ahead, CCW steps */
    scan->start_angle_rad = -LLOC_R(0.5) * (lloc_real_t)cfg->angle_deg * deg;
    scan->increment_rad = (lloc_real_t)cfg->res_cdeg * LLOC_R(0.01) * deg;
    return LLOC_OK;
}

void lloc_sick_geometry_fx(uint16_t angle_deg, uint16_t res_cdeg, lloc_bam32_t *start_bam32,
                           lloc_q16_48_t *increment_turn_q48)
{
    /* -angle/2 degrees = -angle * 2^32 / 720 BAM32 units, rounded to nearest (exact for 180 deg:
     * -2^30); res_cdeg / 36000 turn = res_cdeg * 2^48 / 36000, rounded (0.5 deg: 2^48 / 720, off by
     * 0.24 unit = 5e-12 rad a beam). Both fit: angle <= 360, res <= 36000. The divisions are the
     * exact 64/32 one of fixed.c (no libgcc __udivmoddi4 in either image). */
    const uint64_t start_units = lloc_fx_udiv64_u32(((uint64_t)angle_deg << 32) + 360u, 720u);
    *start_bam32 = (lloc_bam32_t)(-(int64_t)start_units);
    *increment_turn_q48 = (lloc_q16_48_t)lloc_fx_udiv64_u32(((uint64_t)res_cdeg << 48) + 18000u, 36000u);
}

lloc_status_t lloc_sick_decode_b0_fx(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg, uint32_t t_us,
                                     lloc_fx_scan_t *scan, lloc_sick_b0_info_t *info)
{
    uint16_t n = 0u;
    const lloc_status_t st = prv_b0_decode(ev, cfg, scan != NULL ? scan->range_mm : NULL,
                                           scan != NULL ? scan->status : NULL, info, &n);
    if (st != LLOC_OK) {
        return st;
    }
    scan->t_us = t_us;
    scan->n_beams = n;
    lloc_sick_geometry_fx(cfg->angle_deg, cfg->res_cdeg, &scan->start_bam32, &scan->increment_turn_q48);
    return LLOC_OK;
}

lloc_status_t lloc_sick_decode_a0(const lloc_sick_event_t *ev, uint8_t *result, lloc_sick_status_t *status)
{
    if (ev == NULL || result == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!prv_is_reply(ev, LLOC_SICK_REPLY_MODE) || ev->data_len != 2u) {
        return LLOC_ERR_FORMAT;
    }
    *result = ev->data[0];
    lloc_sick_status_decode(ev->data[1], status);
    return LLOC_OK;
}

lloc_status_t lloc_sick_decode_b1(const lloc_sick_event_t *ev, uint16_t *info_len, lloc_sick_status_t *status)
{
    if (ev == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!prv_is_reply(ev, LLOC_SICK_REPLY_STATUS)) {
        return LLOC_ERR_FORMAT;
    }
    if (info_len != NULL) {
        *info_len = (uint16_t)(ev->data_len - 1u);
    }
    lloc_sick_status_decode(ev->data[ev->data_len - 1u], status);
    return LLOC_OK;
}

lloc_status_t lloc_sick_decode_bb(const lloc_sick_event_t *ev, lloc_sick_bb_t *out)
{
    if (ev == NULL || out == NULL) {
        return LLOC_ERR_ARG;
    }
    (void)memset(out, 0, sizeof *out);
    if (!prv_is_reply(ev, LLOC_SICK_REPLY_VARIANT) || (ev->data_len != 2u && ev->data_len != 6u)) {
        return LLOC_ERR_FORMAT;
    }
    const uint8_t *d = ev->data;
    out->accepted = d[0] != 0u;
    if (ev->data_len == 6u) {
        out->has_variant = true;
        out->angle_deg = lloc_le_get_u16(&d[1]);
        out->res_cdeg = lloc_le_get_u16(&d[3]);
    }
    lloc_sick_status_decode(d[ev->data_len - 1u], &out->status);
    return LLOC_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Session                                                                                     */
/* ------------------------------------------------------------------------------------------ */

void lloc_sick_session_cfg_default(lloc_sick_session_cfg_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    (void)memset(cfg, 0, sizeof *cfg);
    cfg->lms_addr = LLOC_SICK_ADDR_LMS;
    cfg->power_up_baud = 9600u;
    cfg->baud = 38400u;
    cfg->scan.angle_deg = 180u;
    cfg->scan.res_cdeg = 50u;
    cfg->scan.range_mode = LLOC_SICK_RANGE_8M;
    cfg->reply_timeout_us = 1000000u;
    cfg->mode_timeout_us = 3000000u;
    cfg->baud_settle_us = 250000u;
    cfg->stream_timeout_us = 1000000u;
    cfg->restart_delay_us = 1000000u;
    cfg->max_tries = 3u;
}

lloc_status_t lloc_sick_session_cfg_validate(const lloc_sick_session_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    /* timeouts stay below 2^31 us so the wrap-safe comparisons hold */
    const uint32_t max_us = 600000000u;
    if (cfg->lms_addr >= LLOC_SICK_ADDR_REPLY) {
        bad = "sick.lms_addr";
    } else if (lloc_sick_baud_code(cfg->power_up_baud) == 0u) {
        bad = "sick.power_up_baud";
    } else if (lloc_sick_baud_code(cfg->baud) == 0u) {
        bad = "sick.baud";
    } else if (lloc_sick_variant_beams(cfg->scan.angle_deg, cfg->scan.res_cdeg) == 0u ||
               lloc_sick_variant_beams(cfg->scan.angle_deg, cfg->scan.res_cdeg) > LLOC_CFG_MAX_BEAMS) {
        bad = "sick.scan.variant";
    } else if (cfg->scan.range_mode > LLOC_SICK_RANGE_16BIT) {
        bad = "sick.scan.range_mode";
    } else if (cfg->reply_timeout_us == 0u || cfg->reply_timeout_us > max_us) {
        bad = "sick.reply_timeout_us";
    } else if (cfg->mode_timeout_us == 0u || cfg->mode_timeout_us > max_us) {
        bad = "sick.mode_timeout_us";
    } else if (cfg->baud_settle_us > max_us) {
        bad = "sick.baud_settle_us";
    } else if (cfg->stream_timeout_us == 0u || cfg->stream_timeout_us > max_us) {
        bad = "sick.stream_timeout_us";
    } else if (cfg->restart_delay_us > max_us) {
        bad = "sick.restart_delay_us";
    } else if (cfg->max_tries < 1u || cfg->max_tries > 10u) {
        bad = "sick.max_tries";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

lloc_status_t lloc_sick_session_init(lloc_sick_session_t *s, const lloc_sick_session_cfg_t *cfg,
                                     lloc_sick_scan_buf_t *scan_buf)
{
    if (s == NULL || cfg == NULL || scan_buf == NULL) {
        return LLOC_ERR_ARG;
    }
    (void)memset(s, 0, sizeof *s);  /* scan stays NULL on a bad config: step() refuses the session */
    const lloc_status_t st = lloc_sick_session_cfg_validate(cfg, NULL);
    if (st != LLOC_OK) {
        return st;
    }
    s->cfg = *cfg;
    s->scan = scan_buf;
    s->step = LLOC_SICK_STEP_IDLE;
    return LLOC_OK;
}

const lloc_sick_failure_t *lloc_sick_session_failure(const lloc_sick_session_t *s)
{
    return &s->failure;
}

static bool prv_reached(uint32_t now_us, uint32_t t_us)
{
    return (uint32_t)(now_us - t_us) < 0x80000000u;  /* wrap-safe now >= t */
}

static void prv_enter(lloc_sick_session_t *s, uint8_t step, uint32_t not_before_us)
{
    s->step = step;
    s->tries = 0u;
    s->send_pending = true;
    s->awaiting = false;
    s->not_before_us = not_before_us;
}

static void prv_set_baud(lloc_sick_session_t *s, uint32_t baud, lloc_sick_action_t *act)
{
    s->uart_baud = baud;
    act->kind = LLOC_SICK_ACT_SET_BAUD;
    act->baud = baud;
}

/* Start over at the power-up rate (telling the caller to switch if needed). */
static void prv_restart(lloc_sick_session_t *s, uint32_t now_us, lloc_sick_action_t *act)
{
    s->probe = 0u;
    if (s->uart_baud != s->cfg.power_up_baud) {
        const bool first = s->uart_baud == 0u;
        prv_set_baud(s, s->cfg.power_up_baud, act);
        prv_enter(s, LLOC_SICK_STEP_STATUS, first ? now_us : now_us + s->cfg.baud_settle_us);
    } else {
        prv_enter(s, LLOC_SICK_STEP_STATUS, now_us);
    }
}

PRV_NOINLINE static lloc_status_t prv_fail(lloc_sick_session_t *s, uint8_t cause, uint8_t detail)
{
    s->failure.step = s->step;
    s->failure.cause = cause;
    s->failure.detail = detail;
    s->failure.tries = s->tries;
    s->failure.baud = s->uart_baud;
    s->stats.failures++;
    return cause == LLOC_SICK_CAUSE_TIMEOUT ? LLOC_ERR_TIMEOUT : LLOC_ERR_IO;
}

/* The current attempt failed: try again, probe the other rate, or give up for restart_delay_us. */
static lloc_status_t prv_attempt_failed(lloc_sick_session_t *s, uint32_t now_us, uint8_t cause, uint8_t detail,
                                        lloc_sick_action_t *act)
{
    s->awaiting = false;
    if (s->tries < s->cfg.max_tries) {
        s->stats.retries++;
        s->send_pending = true;
        s->not_before_us = now_us;
        return LLOC_OK;
    }
    if (s->step == LLOC_SICK_STEP_STATUS && s->probe == 0u && s->cfg.baud != s->cfg.power_up_baud) {
        /* silent at the power-up rate: the LMS may still run at our rate from before a host restart */
        s->probe = 1u;
        prv_set_baud(s, s->cfg.baud, act);
        prv_enter(s, LLOC_SICK_STEP_STATUS, now_us + s->cfg.baud_settle_us);
        return LLOC_OK;
    }
    const lloc_status_t st = prv_fail(s, cause, detail);
    s->step = LLOC_SICK_STEP_FAILED;
    s->send_pending = false;
    s->not_before_us = now_us + s->cfg.restart_delay_us;
    return st;
}

static lloc_status_t prv_stream_telegram(lloc_sick_session_t *s, uint32_t now_us, const lloc_sick_event_t *ev,
                                         lloc_sick_action_t *act)
{
    s->last_rx_us = now_us;  /* any good telegram proves the LMS is there */
    if (ev->cmd != LLOC_SICK_REPLY_VALUES) {
        return LLOC_OK;
    }
#if LLOC_CFG_SICK_SCAN_FX
    const lloc_status_t st = lloc_sick_decode_b0_fx(ev, &s->cfg.scan, now_us, s->scan, &s->b0);
#else
    const lloc_status_t st = lloc_sick_decode_b0(ev, &s->cfg.scan, now_us, s->scan, &s->b0);
#endif
    if (st != LLOC_OK) {
        s->stats.format_errors++;
        return st;
    }
    s->stats.scans++;
    act->kind = LLOC_SICK_ACT_SCAN;
    act->scan = s->scan;
    act->b0 = &s->b0;
    return LLOC_OK;
}

/* The reply each handshake step waits for (by LLOC_SICK_STEP_STATUS..MODE; IDLE's 0 matches no
 * telegram the session looks at: it never awaits there). */
static const uint8_t prv_step_reply[] = {0u, LLOC_SICK_REPLY_STATUS, LLOC_SICK_REPLY_VARIANT, LLOC_SICK_REPLY_MODE,
                                         LLOC_SICK_REPLY_MODE};
_Static_assert(LLOC_SICK_STEP_STATUS == 1u && LLOC_SICK_STEP_VARIANT == 2u && LLOC_SICK_STEP_BAUD == 3u &&
                   LLOC_SICK_STEP_MODE == 4u && LLOC_SICK_STEP_STREAMING == 5u,
               "the handshake's steps in their order, streaming after the last");

/* Does a reply to the current step accept it? The checks of lloc_sick_decode_b1 / _bb / _a0 on the
 * same telegram (prv_is_reply, the data length), then the step's own: an accepted variant that is
 * ours (BB), a mode change done (A0). *result: the byte a refusal reports (BB's accepted byte, A0's
 * result, 0 for a malformed reply). */
static bool prv_reply_ok(const lloc_sick_session_t *s, const lloc_sick_event_t *ev, uint8_t *result)
{
    const uint8_t *d = ev->data;
    const uint16_t n = ev->data_len;
    if (!prv_is_reply(ev, ev->cmd)) {
        return false;
    }
    if (s->step == LLOC_SICK_STEP_STATUS) {
        return true;
    }
    if (s->step == LLOC_SICK_STEP_VARIANT) {
        if (n != 2u && n != 6u) {
            return false;
        }
        *result = d[0];
        /* a 6-byte reply also echoes angle u16 and resolution u16 (little-endian): ours? */
        const uint32_t want = (uint32_t)s->cfg.scan.angle_deg | ((uint32_t)s->cfg.scan.res_cdeg << 16);
        return d[0] != 0u && (n == 2u || lloc_le_get_u32(&d[1]) == want);
    }
    if (n != 2u) {
        return false;
    }
    *result = d[0];
    return d[0] == LLOC_SICK_A0_OK;
}

/* A reply to the current step's request. */
static lloc_status_t prv_handshake_event(lloc_sick_session_t *s, uint32_t now_us, const lloc_sick_event_t *ev,
                                         lloc_sick_action_t *act)
{
    if (ev->kind == LLOC_SICK_EV_NAK ||
        (ev->kind == LLOC_SICK_EV_TELEGRAM && ev->cmd == LLOC_SICK_REPLY_NOT_ACK)) {
        s->stats.naks++;
        return prv_attempt_failed(s, now_us, LLOC_SICK_CAUSE_NAK, 0u, act);
    }
    const uint8_t step = s->step;
    if (ev->kind != LLOC_SICK_EV_TELEGRAM || step < LLOC_SICK_STEP_STATUS || step > LLOC_SICK_STEP_MODE) {
        return LLOC_OK;  /* an ACK only says the request arrived; the reply decides */
    }
    const bool values = step == LLOC_SICK_STEP_MODE && ev->cmd == LLOC_SICK_REPLY_VALUES;
    if (!values && ev->cmd != prv_step_reply[step]) {
        return LLOC_OK;  /* not the reply we wait for */
    }
    uint8_t result = 0u;
    if (!values && !prv_reply_ok(s, ev, &result)) {
        s->stats.bad_replies++;
        return prv_attempt_failed(s, now_us, LLOC_SICK_CAUSE_BAD_REPLY, result, act);
    }
    if (step == LLOC_SICK_STEP_MODE) {
        /* A0 ok, or a B0: the A0 got lost but the LMS streams, which is what we asked for */
        s->step = LLOC_SICK_STEP_STREAMING;
        s->awaiting = false;
        s->send_pending = false;
        s->last_rx_us = now_us;
        s->stats.handshakes++;
        return values ? prv_stream_telegram(s, now_us, ev, act) : LLOC_OK;
    }
    if (step == LLOC_SICK_STEP_BAUD) {
        /* the reply came at the old rate; only now may the UART switch */
        prv_set_baud(s, s->cfg.baud, act);
        prv_enter(s, LLOC_SICK_STEP_MODE, now_us + s->cfg.baud_settle_us);
        return LLOC_OK;
    }
    /* STATUS -> VARIANT -> BAUD (MODE when the LMS runs at our rate already) */
    const bool skip_baud = step == LLOC_SICK_STEP_VARIANT && s->uart_baud == s->cfg.baud;
    prv_enter(s, (uint8_t)(step + (skip_baud ? 2u : 1u)), now_us);
    return LLOC_OK;
}

/* The current step's request: its command byte and data, then one lloc_sick_build (so the
 * builder and its CRC exist once in the image; the public lloc_sick_build_* say the same). */
static lloc_status_t prv_build_request(lloc_sick_session_t *s)
{
    const lloc_sick_scan_cfg_t *sc = &s->cfg.scan;
    uint8_t d[4] = {(uint8_t)(sc->angle_deg & 0xFFu), (uint8_t)(sc->angle_deg >> 8), (uint8_t)(sc->res_cdeg & 0xFFu),
                    (uint8_t)(sc->res_cdeg >> 8)};
    uint8_t cmd = LLOC_SICK_CMD_MODE;
    size_t n = 1u;
    switch (s->step) {
    case LLOC_SICK_STEP_STATUS:
        cmd = LLOC_SICK_CMD_STATUS;
        n = 0u;
        break;
    case LLOC_SICK_STEP_VARIANT:
        if (lloc_sick_variant_beams(sc->angle_deg, sc->res_cdeg) == 0u) {
            return LLOC_ERR_RANGE;  /* as lloc_sick_build_variant */
        }
        cmd = LLOC_SICK_CMD_VARIANT;
        n = sizeof d;
        break;
    case LLOC_SICK_STEP_BAUD:
        d[0] = lloc_sick_baud_code(s->cfg.baud);
        if (d[0] == 0u) {
            return LLOC_ERR_RANGE;  /* as lloc_sick_build_baud */
        }
        break;
    case LLOC_SICK_STEP_MODE:
        d[0] = LLOC_SICK_MODE_CONTINUOUS;
        break;
    default:
        return LLOC_ERR_STATE;
    }
    return lloc_sick_build(s->cfg.lms_addr, cmd, d, n, s->tx, sizeof s->tx, &s->tx_len);
}

/* Timeouts and due requests. */
static lloc_status_t prv_tick(lloc_sick_session_t *s, uint32_t now_us, lloc_sick_action_t *act)
{
    lloc_status_t st = LLOC_OK;
    if (s->step == LLOC_SICK_STEP_FAILED) {
        if (prv_reached(now_us, s->not_before_us)) {
            prv_restart(s, now_us, act);
        }
    } else if (s->step == LLOC_SICK_STEP_STREAMING) {
        if (!prv_reached(now_us, s->last_rx_us + s->cfg.stream_timeout_us)) {
            return LLOC_OK;
        }
        s->stats.timeouts++;
        st = prv_fail(s, LLOC_SICK_CAUSE_TIMEOUT, 0u);
        prv_restart(s, now_us, act);  /* LRF lost: maybe power-cycled, so from the power-up rate */
    } else if (s->awaiting && prv_reached(now_us, s->deadline_us)) {
        s->stats.timeouts++;
        st = prv_attempt_failed(s, now_us, LLOC_SICK_CAUSE_TIMEOUT, 0u, act);
    }
    if (act->kind == LLOC_SICK_ACT_NONE && s->send_pending && prv_reached(now_us, s->not_before_us)) {
        if (prv_build_request(s) != LLOC_OK) {
            return LLOC_ERR_STATE;  /* unreachable with a validated config */
        }
        s->send_pending = false;
        s->awaiting = true;
        s->tries++;
        const bool mode_change = s->step == LLOC_SICK_STEP_BAUD || s->step == LLOC_SICK_STEP_MODE;
        s->deadline_us = now_us + (mode_change ? s->cfg.mode_timeout_us : s->cfg.reply_timeout_us);
        act->kind = LLOC_SICK_ACT_SEND;
        act->tx = s->tx;
        act->tx_len = s->tx_len;
    }
    return st;
}

lloc_status_t lloc_sick_session_step(lloc_sick_session_t *s, uint32_t now_us, const lloc_sick_event_t *ev,
                                     lloc_sick_action_t *act)
{
    if (act != NULL) {
        (void)memset(act, 0, sizeof *act);
    }
    if (s == NULL || act == NULL) {
        return LLOC_ERR_ARG;
    }
    if (s->scan == NULL) {
        return LLOC_ERR_STATE;  /* init failed or never ran */
    }
    if (s->step == LLOC_SICK_STEP_IDLE) {
        prv_restart(s, now_us, act);
        return LLOC_OK;
    }
    lloc_status_t st = LLOC_OK;
    if (ev != NULL) {
        if (s->step == LLOC_SICK_STEP_STREAMING) {
            if (ev->kind == LLOC_SICK_EV_TELEGRAM) {
                st = prv_stream_telegram(s, now_us, ev, act);
            }
        } else if (s->awaiting) {
            st = prv_handshake_event(s, now_us, ev, act);
        }
    }
    if (act->kind == LLOC_SICK_ACT_NONE) {
        const lloc_status_t st2 = prv_tick(s, now_us, act);
        if (st == LLOC_OK) {
            st = st2;
        }
    }
    return st;
}

const char *lloc_sick_step_str(uint8_t step)
{
    static const char *const names[] = {"idle", "status", "variant", "baud", "mode", "streaming", "failed"};
    return step < sizeof names / sizeof names[0] ? names[step] : "?";
}

const char *lloc_sick_cause_str(uint8_t cause)
{
    static const char *const names[] = {"none", "timeout", "nak", "bad_reply"};
    return cause < sizeof names / sizeof names[0] ? names[cause] : "?";
}

const char *lloc_sick_code_str(uint8_t code)
{
    static const char *const names[] = {"valid",     "not_valid", "dazzle",   "overflow",
                                        "sn_low",    "ch1_error", "over_max", "reserved"};
    return code < sizeof names / sizeof names[0] ? names[code] : "?";
}
