/* The hostlink: COBS framing, CRC-16/CCITT-FALSE, message (de)serialization, streaming receiver.
 * Layouts follow docs/protocol/hostlink.md field by field; every field is written byte by byte
 * (little-endian), so the code is independent of the target's endianness and struct padding. */
#include "lineloc/hostlink.h"

#include <string.h>

/* ------------------------------------------------------------------------------------------ */
/* CRC and COBS                                                                                */
/* ------------------------------------------------------------------------------------------ */

uint16_t lloc_crc16_ccitt(uint16_t crc, const uint8_t *data, size_t len)
{
    if (data == NULL) {
        return crc;
    }
    for (size_t i = 0; i < len; ++i) {
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)data[i] << 8));
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 0x8000u) != 0u ? (uint16_t)((uint16_t)(crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

/* COBS over a virtual concatenation of up to three pieces, so a frame (header, payload, CRC) is
 * encoded straight into the caller's buffer without an intermediate copy. */
typedef struct {
    const uint8_t *p[3];
    size_t n[3];
} prv_pieces_t;

static uint8_t prv_piece_byte(const prv_pieces_t *pc, size_t i)
{
    for (int k = 0; k < 3; ++k) {
        if (i < pc->n[k]) {
            return pc->p[k][i];
        }
        i -= pc->n[k];
    }
    return 0u; /* not reached: callers stay below the total length */
}

static lloc_status_t prv_cobs_encode_pieces(const prv_pieces_t *pc, uint8_t *dst, size_t cap, size_t *out_len)
{
    const size_t len = pc->n[0] + pc->n[1] + pc->n[2];
    if (cap < LLOC_COBS_MAX_ENCODED(len)) {
        return LLOC_ERR_FULL;
    }
    size_t code_at = 0u;
    size_t w = 1u;
    uint8_t code = 1u;
    bool open = true; /* a code byte is waiting at code_at */
    for (size_t i = 0; i < len; ++i) {
        const uint8_t b = prv_piece_byte(pc, i);
        if (b == 0u) {
            dst[code_at] = code;
            code_at = w++;
            code = 1u;
        } else {
            dst[w++] = b;
            ++code;
            if (code == 0xFFu) {
                /* a full block of 254 carries no implied zero; only start a new one if data follows */
                dst[code_at] = code;
                if (i + 1u < len) {
                    code_at = w++;
                    code = 1u;
                } else {
                    open = false;
                }
            }
        }
    }
    if (open) {
        dst[code_at] = code;
    }
    *out_len = w;
    return LLOC_OK;
}

lloc_status_t lloc_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap, size_t *out_len)
{
    if ((src == NULL && len != 0u) || dst == NULL || out_len == NULL) {
        return LLOC_ERR_ARG;
    }
    const prv_pieces_t pc = {{src, NULL, NULL}, {len, 0u, 0u}};
    return prv_cobs_encode_pieces(&pc, dst, cap, out_len);
}

lloc_status_t lloc_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap, size_t *out_len)
{
    if ((src == NULL && len != 0u) || dst == NULL || out_len == NULL) {
        return LLOC_ERR_ARG;
    }
    size_t r = 0u;
    size_t w = 0u;
    while (r < len) {
        const uint8_t code = src[r++];
        if (code == 0u) {
            return LLOC_ERR_FORMAT;
        }
        const size_t run = (size_t)code - 1u;
        if (run > len - r) {
            return LLOC_ERR_FORMAT;
        }
        if (w + run > cap) {
            return LLOC_ERR_FULL;
        }
        for (size_t k = 0; k < run; ++k) {
            const uint8_t b = src[r++];
            if (b == 0u) {
                return LLOC_ERR_FORMAT;
            }
            dst[w++] = b; /* w <= r always holds, so dst == src is safe */
        }
        if (code != 0xFFu && r < len) {
            if (w >= cap) {
                return LLOC_ERR_FULL;
            }
            dst[w++] = 0u;
        }
    }
    *out_len = w;
    return LLOC_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Little-endian field access                                                                  */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    uint8_t *p;
    size_t n;
} prv_wr_t;

static void prv_u8(prv_wr_t *w, uint8_t v) { w->p[w->n++] = v; }
static void prv_u16(prv_wr_t *w, uint16_t v)
{
    prv_u8(w, (uint8_t)(v & 0xFFu));
    prv_u8(w, (uint8_t)(v >> 8));
}
static void prv_u32(prv_wr_t *w, uint32_t v)
{
    prv_u16(w, (uint16_t)(v & 0xFFFFu));
    prv_u16(w, (uint16_t)(v >> 16));
}
static void prv_f32(prv_wr_t *w, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    prv_u32(w, bits);
}

typedef struct {
    const uint8_t *p;
    size_t n;
} prv_rd_t;

static uint8_t prv_g8(prv_rd_t *r) { return r->p[r->n++]; }
static uint16_t prv_g16(prv_rd_t *r)
{
    const uint16_t lo = prv_g8(r);
    return (uint16_t)(lo | (uint16_t)((uint16_t)prv_g8(r) << 8));
}
static uint32_t prv_g32(prv_rd_t *r)
{
    const uint32_t lo = prv_g16(r);
    return lo | ((uint32_t)prv_g16(r) << 16);
}
static float prv_gf(prv_rd_t *r)
{
    const uint32_t bits = prv_g32(r);
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

static uint16_t prv_peek16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)((uint16_t)p[1] << 8)); }

static void prv_value_bytes(prv_wr_t *w, const lloc_hl_value_t *v)
{
    if (v->vtype == LLOC_HL_VT_F32) {
        prv_f32(w, v->f32);
    } else if (v->vtype == LLOC_HL_VT_I32) {
        prv_u32(w, (uint32_t)v->i32);
    } else {
        prv_u32(w, 0u);
    }
}

static void prv_value_get(prv_rd_t *r, uint8_t vtype, lloc_hl_value_t *v)
{
    const uint32_t bits = prv_g32(r);
    v->vtype = vtype;
    v->f32 = 0.0f;
    v->i32 = 0;
    if (vtype == LLOC_HL_VT_F32) {
        memcpy(&v->f32, &bits, sizeof v->f32);
    } else if (vtype == LLOC_HL_VT_I32) {
        memcpy(&v->i32, &bits, sizeof v->i32); /* two's complement reinterpretation */
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Layout checks                                                                               */
/* ------------------------------------------------------------------------------------------ */

bool lloc_hostlink_type_known(uint8_t type)
{
    switch (type) {
    case LLOC_HL_LOG:
    case LLOC_HL_STATUS:
    case LLOC_HL_SCAN:
    case LLOC_HL_TICKS:
    case LLOC_HL_HEADING:
    case LLOC_HL_POSE:
    case LLOC_HL_SEGMENTS:
    case LLOC_HL_PAIRS:
    case LLOC_HL_UPDATE:
    case LLOC_HL_PARAM_REQ:
    case LLOC_HL_PARAM_RESP:
    case LLOC_HL_INTEG:
    case LLOC_HL_CMD:
    case LLOC_HL_CMD_RESP:
    case LLOC_HL_MAP_REQ:
    case LLOC_HL_MAP_RESP:
        return true;
    default:
        return false;
    }
}

/* The length a MAP_REQ payload must have (0 when it cannot be one): by its op; an op this version
 * does not know takes any length (it is answered LLOC_ERR_NOT_FOUND, not dropped). */
static size_t prv_map_req_len(const uint8_t *p, size_t len)
{
    if (len < 1u) {
        return 0u;
    }
    switch (p[0]) {
    case LLOC_HL_MAP_INFO:
    case LLOC_HL_MAP_COMMIT:
    case LLOC_HL_MAP_ABORT:
        return LLOC_HL_MAP_REQ_SHORT_SIZE;
    case LLOC_HL_MAP_BEGIN:
        return LLOC_HL_MAP_REQ_BEGIN_SIZE;
    case LLOC_HL_MAP_DATA: {
        if (len < LLOC_HL_MAP_REQ_DATA_HDR) {
            return 0u;
        }
        const size_t n = prv_peek16(p + 5);
        return n >= 1u && n <= LLOC_HL_MAP_DATA_MAX ? LLOC_HL_MAP_REQ_DATA_HDR + n : 0u;
    }
    default:
        return len;
    }
}

/* A list message: header of hdr bytes with a u16 count at offset 4, then n elements. */
static lloc_status_t prv_check_list(const uint8_t *p, size_t len, size_t hdr, size_t elem, size_t max_n)
{
    if (len < hdr) {
        return LLOC_ERR_FORMAT;
    }
    const size_t n = prv_peek16(p + 4);
    if (n > max_n || len != hdr + n * elem) {
        return LLOC_ERR_FORMAT;
    }
    return LLOC_OK;
}

/* A PARAM_RESP's op is the request's: a known op, or any byte in the error answer to a malformed
 * request (result < 0). */
static bool prv_resp_op_ok(uint8_t op, int16_t result)
{
    return op <= LLOC_HL_PARAM_OP_MAX || (LLOC_CFG_ANSWER_MALFORMED != 0 && result < 0);
}

lloc_status_t lloc_hostlink_payload_check(uint8_t type, const uint8_t *p, size_t len)
{
    if (p == NULL && len != 0u) {
        return LLOC_ERR_ARG;
    }
    switch (type) {
    case LLOC_HL_LOG:
        if (len < LLOC_HL_LOG_HDR_SIZE || p[5] > LLOC_HL_LOG_MAX_TEXT || len != LLOC_HL_LOG_HDR_SIZE + p[5]) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    case LLOC_HL_STATUS:
        return prv_check_list(p, len, LLOC_HL_STATUS_HDR_SIZE, LLOC_HL_STATUS_ELEM_SIZE, LLOC_HL_STATUS_MAX);
    case LLOC_HL_SCAN: {
        if (len < LLOC_HL_SCAN_HDR_SIZE) {
            return LLOC_ERR_FORMAT;
        }
        const size_t n_beams = prv_peek16(p + 6);
        const size_t first = prv_peek16(p + 8);
        const size_t count = prv_peek16(p + 10);
        if (count == 0u || count > LLOC_HL_SCAN_MAX_BEAMS || first + count > n_beams ||
            len != LLOC_HL_SCAN_HDR_SIZE + count * LLOC_HL_SCAN_ELEM_SIZE) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    }
    case LLOC_HL_TICKS:
        return len == LLOC_HL_TICKS_SIZE ? LLOC_OK : LLOC_ERR_FORMAT;
    case LLOC_HL_HEADING:
        return len == LLOC_HL_HEADING_SIZE ? LLOC_OK : LLOC_ERR_FORMAT;
    case LLOC_HL_POSE:
        return len == LLOC_HL_POSE_SIZE ? LLOC_OK : LLOC_ERR_FORMAT;
    case LLOC_HL_SEGMENTS:
        return prv_check_list(p, len, LLOC_HL_SEGMENTS_HDR_SIZE, LLOC_HL_SEGMENT_SIZE, LLOC_HL_SEGMENTS_MAX);
    case LLOC_HL_PAIRS:
        return prv_check_list(p, len, LLOC_HL_PAIRS_HDR_SIZE, LLOC_HL_PAIR_SIZE, LLOC_HL_PAIRS_MAX);
    case LLOC_HL_UPDATE:
        return len == LLOC_HL_UPDATE_SIZE ? LLOC_OK : LLOC_ERR_FORMAT;
    case LLOC_HL_PARAM_REQ:
        if (len != LLOC_HL_PARAM_REQ_SIZE || p[0] > LLOC_HL_PARAM_OP_MAX || p[1] > LLOC_HL_VT_I32) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    case LLOC_HL_PARAM_RESP:
        if (len != LLOC_HL_PARAM_RESP_SIZE || p[3] > LLOC_HL_VT_I32 ||
            !prv_resp_op_ok(p[2], (int16_t)prv_peek16(p + 10))) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    case LLOC_HL_INTEG:
        if (len != LLOC_HL_INTEG_SIZE || p[8] > LLOC_HL_INTEG_STATE_MAX || p[10] > LLOC_HL_RELOC_STATUS_MAX) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    case LLOC_HL_CMD:
        return len == LLOC_HL_CMD_SIZE ? LLOC_OK : LLOC_ERR_FORMAT;  /* an unknown cmd is answered, not dropped */
    case LLOC_HL_CMD_RESP:
        if (len != LLOC_HL_CMD_RESP_SIZE || p[6] > LLOC_HL_INTEG_STATE_MAX || p[7] > LLOC_HL_RELOC_STATUS_MAX) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    case LLOC_HL_MAP_REQ:
        return len > 0u && prv_map_req_len(p, len) == len ? LLOC_OK : LLOC_ERR_FORMAT;
    case LLOC_HL_MAP_RESP:
        if (len != LLOC_HL_MAP_RESP_SIZE || p[3] > LLOC_HL_MAP_SRC_MAX || p[6] > LLOC_HL_MAP_WHAT_MAX) {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    default:
        return LLOC_ERR_NOT_FOUND;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Pack                                                                                        */
/* ------------------------------------------------------------------------------------------ */

/* Wire size of a message, or 0 when a count or enum is out of range. */
static size_t prv_wire_size(const lloc_hl_msg_t *m)
{
    switch (m->type) {
    case LLOC_HL_LOG:
        return m->u.log.n <= LLOC_HL_LOG_MAX_TEXT ? LLOC_HL_LOG_HDR_SIZE + m->u.log.n : 0u;
    case LLOC_HL_STATUS:
        return m->u.status.n <= LLOC_HL_STATUS_MAX
                   ? LLOC_HL_STATUS_HDR_SIZE + (size_t)m->u.status.n * LLOC_HL_STATUS_ELEM_SIZE
                   : 0u;
    case LLOC_HL_SCAN: {
        const lloc_hl_scan_t *s = &m->u.scan;
        if (s->count == 0u || s->count > LLOC_HL_SCAN_MAX_BEAMS ||
            (size_t)s->first_beam + s->count > s->n_beams) {
            return 0u;
        }
        return LLOC_HL_SCAN_HDR_SIZE + (size_t)s->count * LLOC_HL_SCAN_ELEM_SIZE;
    }
    case LLOC_HL_TICKS:
        return LLOC_HL_TICKS_SIZE;
    case LLOC_HL_HEADING:
        return LLOC_HL_HEADING_SIZE;
    case LLOC_HL_POSE:
        return LLOC_HL_POSE_SIZE;
    case LLOC_HL_SEGMENTS:
        return m->u.segments.n <= LLOC_HL_SEGMENTS_MAX
                   ? LLOC_HL_SEGMENTS_HDR_SIZE + (size_t)m->u.segments.n * LLOC_HL_SEGMENT_SIZE
                   : 0u;
    case LLOC_HL_PAIRS:
        return m->u.pairs.n <= LLOC_HL_PAIRS_MAX
                   ? LLOC_HL_PAIRS_HDR_SIZE + (size_t)m->u.pairs.n * LLOC_HL_PAIR_SIZE
                   : 0u;
    case LLOC_HL_UPDATE:
        return LLOC_HL_UPDATE_SIZE;
    case LLOC_HL_PARAM_REQ:
        return (m->u.param_req.op <= LLOC_HL_PARAM_OP_MAX && m->u.param_req.value.vtype <= LLOC_HL_VT_I32)
                   ? LLOC_HL_PARAM_REQ_SIZE
                   : 0u;
    case LLOC_HL_PARAM_RESP:
        return (prv_resp_op_ok(m->u.param_resp.op, m->u.param_resp.result) &&
                m->u.param_resp.value.vtype <= LLOC_HL_VT_I32)
                   ? LLOC_HL_PARAM_RESP_SIZE
                   : 0u;
    case LLOC_HL_INTEG:
        return (m->u.integ.state <= LLOC_HL_INTEG_STATE_MAX && m->u.integ.reloc_status <= LLOC_HL_RELOC_STATUS_MAX)
                   ? LLOC_HL_INTEG_SIZE
                   : 0u;
    case LLOC_HL_CMD:
        return LLOC_HL_CMD_SIZE;
    case LLOC_HL_CMD_RESP:
        return (m->u.cmd_resp.state <= LLOC_HL_INTEG_STATE_MAX &&
                m->u.cmd_resp.reloc_status <= LLOC_HL_RELOC_STATUS_MAX)
                   ? LLOC_HL_CMD_RESP_SIZE
                   : 0u;
    case LLOC_HL_MAP_REQ: {
        const lloc_hl_map_req_t *q = &m->u.map_req;
        if (q->op == LLOC_HL_MAP_BEGIN) {
            return LLOC_HL_MAP_REQ_BEGIN_SIZE;
        }
        if (q->op == LLOC_HL_MAP_DATA) {
            return q->n >= 1u && q->n <= LLOC_HL_MAP_DATA_MAX ? LLOC_HL_MAP_REQ_DATA_HDR + (size_t)q->n : 0u;
        }
        return q->op <= LLOC_HL_MAP_OP_MAX ? LLOC_HL_MAP_REQ_SHORT_SIZE : 0u;
    }
    case LLOC_HL_MAP_RESP:
        return (m->u.map_resp.source <= LLOC_HL_MAP_SRC_MAX && m->u.map_resp.what <= LLOC_HL_MAP_WHAT_MAX)
                   ? LLOC_HL_MAP_RESP_SIZE
                   : 0u;
    default:
        return 0u;
    }
}

lloc_status_t lloc_hostlink_msg_pack(const lloc_hl_msg_t *m, uint8_t *payload, size_t cap, size_t *out_len)
{
    if (m == NULL || payload == NULL || out_len == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!lloc_hostlink_type_known(m->type)) {
        return LLOC_ERR_NOT_FOUND;
    }
    const size_t need = prv_wire_size(m);
    if (need == 0u) {
        return LLOC_ERR_RANGE;
    }
    if (need > cap) {
        return LLOC_ERR_FULL;
    }
    prv_wr_t w = {payload, 0u};
    switch (m->type) {
    case LLOC_HL_LOG:
        prv_u32(&w, m->u.log.t_us);
        prv_u8(&w, m->u.log.level);
        prv_u8(&w, m->u.log.n);
        for (size_t i = 0; i < m->u.log.n; ++i) {
            prv_u8(&w, (uint8_t)m->u.log.text[i]);
        }
        break;
    case LLOC_HL_STATUS:
        prv_u32(&w, m->u.status.t_us);
        prv_u16(&w, m->u.status.n);
        for (size_t i = 0; i < m->u.status.n; ++i) {
            prv_u16(&w, m->u.status.c[i].id);
            prv_u32(&w, m->u.status.c[i].value);
        }
        break;
    case LLOC_HL_SCAN: {
        const lloc_hl_scan_t *s = &m->u.scan;
        prv_u32(&w, s->t_us);
        prv_u16(&w, s->scan_id);
        prv_u16(&w, s->n_beams);
        prv_u16(&w, s->first_beam);
        prv_u16(&w, s->count);
        prv_f32(&w, s->start_angle_rad);
        prv_f32(&w, s->increment_rad);
        for (size_t i = 0; i < s->count; ++i) {
            prv_u16(&w, s->range_mm[i]);
        }
        for (size_t i = 0; i < s->count; ++i) {
            prv_u8(&w, s->status[i]);
        }
        break;
    }
    case LLOC_HL_TICKS:
        prv_u32(&w, m->u.ticks.t_us);
        prv_u32(&w, m->u.ticks.left_raw);
        prv_u32(&w, m->u.ticks.right_raw);
        break;
    case LLOC_HL_HEADING:
        prv_u32(&w, m->u.heading.t_us);
        prv_f32(&w, m->u.heading.heading_rad);
        prv_f32(&w, m->u.heading.var_rad2);
        prv_u8(&w, m->u.heading.counter);
        break;
    case LLOC_HL_POSE: {
        const lloc_hl_pose_t *p = &m->u.pose;
        prv_u32(&w, p->t_us);
        prv_f32(&w, p->x_m);
        prv_f32(&w, p->y_m);
        prv_f32(&w, p->theta_rad);
        prv_f32(&w, p->p_xx_m2);
        prv_f32(&w, p->p_xy_m2);
        prv_f32(&w, p->p_xt_m_rad);
        prv_f32(&w, p->p_yy_m2);
        prv_f32(&w, p->p_yt_m_rad);
        prv_f32(&w, p->p_tt_rad2);
        break;
    }
    case LLOC_HL_SEGMENTS:
        prv_u32(&w, m->u.segments.t_us);
        prv_u16(&w, m->u.segments.n);
        for (size_t i = 0; i < m->u.segments.n; ++i) {
            const lloc_hl_segment_t *s = &m->u.segments.s[i];
            prv_f32(&w, s->x1_m);
            prv_f32(&w, s->y1_m);
            prv_f32(&w, s->x2_m);
            prv_f32(&w, s->y2_m);
            prv_f32(&w, s->psi_rad);
            prv_f32(&w, s->rho_m);
            prv_f32(&w, s->cov_pp_rad2);
            prv_f32(&w, s->cov_pr_rad_m);
            prv_f32(&w, s->cov_rr_m2);
            prv_u16(&w, s->n_points);
            prv_u16(&w, s->first_beam);
            prv_u16(&w, s->last_beam);
        }
        break;
    case LLOC_HL_PAIRS:
        prv_u32(&w, m->u.pairs.t_us);
        prv_u16(&w, m->u.pairs.n);
        for (size_t i = 0; i < m->u.pairs.n; ++i) {
            const lloc_hl_pair_t *q = &m->u.pairs.p[i];
            prv_u16(&w, q->local_idx);
            prv_u16(&w, q->map_idx);
            prv_u8(&w, q->flags);
            prv_f32(&w, q->d_psi_rad);
            prv_f32(&w, q->d_rho_m);
            prv_f32(&w, q->overlap_m);
            prv_f32(&w, q->mahal2);
        }
        break;
    case LLOC_HL_UPDATE: {
        const lloc_hl_update_t *u = &m->u.update;
        prv_u32(&w, u->t_us);
        prv_u8(&w, u->kind);
        prv_u8(&w, u->dim);
        prv_u16(&w, (uint16_t)u->result);
        prv_f32(&w, u->innov[0]);
        prv_f32(&w, u->innov[1]);
        prv_f32(&w, u->s_aa);
        prv_f32(&w, u->s_ab);
        prv_f32(&w, u->s_bb);
        prv_f32(&w, u->nis);
        prv_f32(&w, u->test_ratio);
        break;
    }
    case LLOC_HL_PARAM_REQ:
        prv_u8(&w, m->u.param_req.op);
        prv_u8(&w, m->u.param_req.value.vtype);
        prv_u16(&w, m->u.param_req.param_id);
        prv_value_bytes(&w, &m->u.param_req.value);
        break;
    case LLOC_HL_CMD:
        prv_u8(&w, m->u.cmd.cmd);
        for (size_t i = 0; i < LLOC_HL_CMD_NARGS; ++i) {
            prv_f32(&w, m->u.cmd.arg[i]);
        }
        break;
    case LLOC_HL_PARAM_RESP:
        prv_u16(&w, m->u.param_resp.req_seq);
        prv_u8(&w, m->u.param_resp.op);
        prv_u8(&w, m->u.param_resp.value.vtype);
        prv_u16(&w, m->u.param_resp.param_id);
        prv_value_bytes(&w, &m->u.param_resp.value);
        prv_u16(&w, (uint16_t)m->u.param_resp.result);
        break;
    case LLOC_HL_INTEG: {
        const lloc_hl_integ_t *g = &m->u.integ;
        prv_u32(&w, g->t_us);
        prv_u32(&w, g->flags);
        prv_u8(&w, g->state);
        prv_u8(&w, g->reasons);
        prv_u8(&w, g->reloc_status);
        prv_u8(&w, g->reloc_reason);
        prv_u8(&w, g->n_hyp);
        prv_u32(&w, g->bad_ms);
        const float f[7] = {g->explained_share, g->nis_mean, g->best_score, g->second_score,
                            g->best_x_m, g->best_y_m, g->best_theta_rad};
        for (size_t i = 0; i < 7u; ++i) {
            prv_f32(&w, f[i]);
        }
        const uint32_t u[6] = {g->reloc_ops, g->lost, g->degraded, g->reloc_found, g->reloc_refused, g->poses_set};
        for (size_t i = 0; i < 6u; ++i) {
            prv_u32(&w, u[i]);
        }
        break;
    }
    case LLOC_HL_CMD_RESP:
        prv_u16(&w, m->u.cmd_resp.req_seq);
        prv_u8(&w, m->u.cmd_resp.cmd);
        prv_u8(&w, m->u.cmd_resp.detail);
        prv_u16(&w, (uint16_t)m->u.cmd_resp.result);
        prv_u8(&w, m->u.cmd_resp.state);
        prv_u8(&w, m->u.cmd_resp.reloc_status);
        break;
    case LLOC_HL_MAP_REQ: {
        const lloc_hl_map_req_t *q = &m->u.map_req;
        prv_u8(&w, q->op);
        if (q->op == LLOC_HL_MAP_BEGIN) {
            prv_u16(&w, q->n_lines);
            prv_u16(&w, q->nx);
            prv_u16(&w, q->ny);
            prv_u32(&w, q->n_ids);
            prv_f32(&w, q->x0_m);
            prv_f32(&w, q->y0_m);
            prv_f32(&w, q->cell_m);
            prv_u32(&w, q->stream_crc);
        } else if (q->op == LLOC_HL_MAP_DATA) {
            prv_u32(&w, q->offset);
            prv_u16(&w, q->n);
            for (size_t i = 0; i < q->n; ++i) {
                prv_u8(&w, q->data[i]);
            }
        }
        break;
    }
    case LLOC_HL_MAP_RESP: {
        const lloc_hl_map_resp_t *q = &m->u.map_resp;
        prv_u16(&w, q->req_seq);
        prv_u8(&w, q->op);
        prv_u8(&w, q->source);
        prv_u16(&w, (uint16_t)q->result);
        prv_u8(&w, q->what);
        prv_u8(&w, q->bank);
        prv_u16(&w, q->n_lines);
        prv_u16(&w, q->capacity);
        const uint32_t u[5] = {q->item, q->seq, q->received, q->crc, q->bank_bytes};
        for (size_t i = 0; i < 5u; ++i) {
            prv_u32(&w, u[i]);
        }
        break;
    }
    default:
        return LLOC_ERR_NOT_FOUND;
    }
    *out_len = w.n;
    return LLOC_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Unpack                                                                                      */
/* ------------------------------------------------------------------------------------------ */

lloc_status_t lloc_hostlink_msg_unpack(uint8_t type, const uint8_t *payload, size_t len, lloc_hl_msg_t *m)
{
    if (m == NULL || (payload == NULL && len != 0u)) {
        return LLOC_ERR_ARG;
    }
    const lloc_status_t st = lloc_hostlink_payload_check(type, payload, len);
    if (st != LLOC_OK) {
        return st;
    }
    m->type = type;
    prv_rd_t r = {payload, 0u};
    switch (type) {
    case LLOC_HL_PARAM_REQ: {
        lloc_hl_param_req_t *q = &m->u.param_req;
        q->op = prv_g8(&r);
        const uint8_t vt = prv_g8(&r);
        q->param_id = prv_g16(&r);
        prv_value_get(&r, vt, &q->value);
        break;
    }
    case LLOC_HL_CMD:
        m->u.cmd.cmd = prv_g8(&r);
        for (size_t i = 0; i < LLOC_HL_CMD_NARGS; ++i) {
            m->u.cmd.arg[i] = prv_gf(&r);
        }
        break;
    case LLOC_HL_MAP_REQ: {
        lloc_hl_map_req_t *q = &m->u.map_req;
        memset(q, 0, offsetof(lloc_hl_map_req_t, data));
        q->op = prv_g8(&r);
        if (q->op == LLOC_HL_MAP_BEGIN) {
            q->n_lines = prv_g16(&r);
            q->nx = prv_g16(&r);
            q->ny = prv_g16(&r);
            q->n_ids = prv_g32(&r);
            q->x0_m = prv_gf(&r);
            q->y0_m = prv_gf(&r);
            q->cell_m = prv_gf(&r);
            q->stream_crc = prv_g32(&r);
        } else if (q->op == LLOC_HL_MAP_DATA) {
            q->offset = prv_g32(&r);
            q->n = prv_g16(&r);
            memcpy(q->data, payload + r.n, q->n);
        }
        break;
    }
    case LLOC_HL_MAP_RESP: {
        lloc_hl_map_resp_t *q = &m->u.map_resp;
        q->req_seq = prv_g16(&r);
        q->op = prv_g8(&r);
        q->source = prv_g8(&r);
        q->result = (int16_t)prv_g16(&r);
        q->what = prv_g8(&r);
        q->bank = prv_g8(&r);
        q->n_lines = prv_g16(&r);
        q->capacity = prv_g16(&r);
        q->item = prv_g32(&r);
        q->seq = prv_g32(&r);
        q->received = prv_g32(&r);
        q->crc = prv_g32(&r);
        q->bank_bytes = prv_g32(&r);
        break;
    }
    case LLOC_HL_LOG:
        m->u.log.t_us = prv_g32(&r);
        m->u.log.level = prv_g8(&r);
        m->u.log.n = prv_g8(&r);
        for (size_t i = 0; i < m->u.log.n; ++i) {
            m->u.log.text[i] = (char)prv_g8(&r);
        }
        m->u.log.text[m->u.log.n] = '\0';
        break;
    case LLOC_HL_STATUS:
        m->u.status.t_us = prv_g32(&r);
        m->u.status.n = prv_g16(&r);
        for (size_t i = 0; i < m->u.status.n; ++i) {
            m->u.status.c[i].id = prv_g16(&r);
            m->u.status.c[i].value = prv_g32(&r);
        }
        break;
    case LLOC_HL_SCAN: {
        lloc_hl_scan_t *s = &m->u.scan;
        s->t_us = prv_g32(&r);
        s->scan_id = prv_g16(&r);
        s->n_beams = prv_g16(&r);
        s->first_beam = prv_g16(&r);
        s->count = prv_g16(&r);
        s->start_angle_rad = prv_gf(&r);
        s->increment_rad = prv_gf(&r);
        for (size_t i = 0; i < s->count; ++i) {
            s->range_mm[i] = prv_g16(&r);
        }
        for (size_t i = 0; i < s->count; ++i) {
            s->status[i] = prv_g8(&r);
        }
        break;
    }
    case LLOC_HL_TICKS:
        m->u.ticks.t_us = prv_g32(&r);
        m->u.ticks.left_raw = prv_g32(&r);
        m->u.ticks.right_raw = prv_g32(&r);
        break;
    case LLOC_HL_HEADING:
        m->u.heading.t_us = prv_g32(&r);
        m->u.heading.heading_rad = prv_gf(&r);
        m->u.heading.var_rad2 = prv_gf(&r);
        m->u.heading.counter = prv_g8(&r);
        break;
    case LLOC_HL_POSE: {
        lloc_hl_pose_t *p = &m->u.pose;
        p->t_us = prv_g32(&r);
        p->x_m = prv_gf(&r);
        p->y_m = prv_gf(&r);
        p->theta_rad = prv_gf(&r);
        p->p_xx_m2 = prv_gf(&r);
        p->p_xy_m2 = prv_gf(&r);
        p->p_xt_m_rad = prv_gf(&r);
        p->p_yy_m2 = prv_gf(&r);
        p->p_yt_m_rad = prv_gf(&r);
        p->p_tt_rad2 = prv_gf(&r);
        break;
    }
    case LLOC_HL_SEGMENTS:
        m->u.segments.t_us = prv_g32(&r);
        m->u.segments.n = prv_g16(&r);
        for (size_t i = 0; i < m->u.segments.n; ++i) {
            lloc_hl_segment_t *s = &m->u.segments.s[i];
            s->x1_m = prv_gf(&r);
            s->y1_m = prv_gf(&r);
            s->x2_m = prv_gf(&r);
            s->y2_m = prv_gf(&r);
            s->psi_rad = prv_gf(&r);
            s->rho_m = prv_gf(&r);
            s->cov_pp_rad2 = prv_gf(&r);
            s->cov_pr_rad_m = prv_gf(&r);
            s->cov_rr_m2 = prv_gf(&r);
            s->n_points = prv_g16(&r);
            s->first_beam = prv_g16(&r);
            s->last_beam = prv_g16(&r);
        }
        break;
    case LLOC_HL_PAIRS:
        m->u.pairs.t_us = prv_g32(&r);
        m->u.pairs.n = prv_g16(&r);
        for (size_t i = 0; i < m->u.pairs.n; ++i) {
            lloc_hl_pair_t *q = &m->u.pairs.p[i];
            q->local_idx = prv_g16(&r);
            q->map_idx = prv_g16(&r);
            q->flags = prv_g8(&r);
            q->d_psi_rad = prv_gf(&r);
            q->d_rho_m = prv_gf(&r);
            q->overlap_m = prv_gf(&r);
            q->mahal2 = prv_gf(&r);
        }
        break;
    case LLOC_HL_UPDATE: {
        lloc_hl_update_t *u = &m->u.update;
        u->t_us = prv_g32(&r);
        u->kind = prv_g8(&r);
        u->dim = prv_g8(&r);
        u->result = (int16_t)prv_g16(&r);
        u->innov[0] = prv_gf(&r);
        u->innov[1] = prv_gf(&r);
        u->s_aa = prv_gf(&r);
        u->s_ab = prv_gf(&r);
        u->s_bb = prv_gf(&r);
        u->nis = prv_gf(&r);
        u->test_ratio = prv_gf(&r);
        break;
    }
    case LLOC_HL_PARAM_RESP: {
        lloc_hl_param_resp_t *q = &m->u.param_resp;
        q->req_seq = prv_g16(&r);
        q->op = prv_g8(&r);
        const uint8_t vt = prv_g8(&r);
        q->param_id = prv_g16(&r);
        prv_value_get(&r, vt, &q->value);
        q->result = (int16_t)prv_g16(&r);
        break;
    }
    case LLOC_HL_INTEG: {
        lloc_hl_integ_t *g = &m->u.integ;
        g->t_us = prv_g32(&r);
        g->flags = prv_g32(&r);
        g->state = prv_g8(&r);
        g->reasons = prv_g8(&r);
        g->reloc_status = prv_g8(&r);
        g->reloc_reason = prv_g8(&r);
        g->n_hyp = prv_g8(&r);
        g->bad_ms = prv_g32(&r);
        g->explained_share = prv_gf(&r);
        g->nis_mean = prv_gf(&r);
        g->best_score = prv_gf(&r);
        g->second_score = prv_gf(&r);
        g->best_x_m = prv_gf(&r);
        g->best_y_m = prv_gf(&r);
        g->best_theta_rad = prv_gf(&r);
        g->reloc_ops = prv_g32(&r);
        g->lost = prv_g32(&r);
        g->degraded = prv_g32(&r);
        g->reloc_found = prv_g32(&r);
        g->reloc_refused = prv_g32(&r);
        g->poses_set = prv_g32(&r);
        break;
    }
    case LLOC_HL_CMD_RESP: {
        lloc_hl_cmd_resp_t *q = &m->u.cmd_resp;
        q->req_seq = prv_g16(&r);
        q->cmd = prv_g8(&r);
        q->detail = prv_g8(&r);
        q->result = (int16_t)prv_g16(&r);
        q->state = prv_g8(&r);
        q->reloc_status = prv_g8(&r);
        break;
    }
    default:
        return LLOC_ERR_NOT_FOUND;
    }
    return LLOC_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Frames                                                                                      */
/* ------------------------------------------------------------------------------------------ */

lloc_status_t lloc_hostlink_frame_encode(uint8_t type, uint16_t seq, const uint8_t *payload, size_t len,
                                         uint8_t *out, size_t cap, size_t *out_len)
{
    if ((payload == NULL && len != 0u) || out == NULL || out_len == NULL) {
        return LLOC_ERR_ARG;
    }
    if (len > LLOC_HOSTLINK_MAX_PAYLOAD) {
        return LLOC_ERR_RANGE;
    }
    const uint8_t hdr[LLOC_HOSTLINK_HEADER_SIZE] = {(uint8_t)LLOC_HOSTLINK_VERSION, type,
                                                    (uint8_t)(seq & 0xFFu), (uint8_t)(seq >> 8)};
    uint16_t crc = lloc_crc16_ccitt(0xFFFFu, hdr, sizeof hdr);
    crc = lloc_crc16_ccitt(crc, payload, len);
    const uint8_t crc_le[LLOC_HOSTLINK_CRC_SIZE] = {(uint8_t)(crc & 0xFFu), (uint8_t)(crc >> 8)};
    const prv_pieces_t pc = {{hdr, payload, crc_le}, {sizeof hdr, len, sizeof crc_le}};
    if (cap < 1u) {
        return LLOC_ERR_FULL;
    }
    size_t n = 0u;
    const lloc_status_t st = prv_cobs_encode_pieces(&pc, out, cap - 1u, &n);
    if (st != LLOC_OK) {
        return st;
    }
    out[n++] = 0u; /* the delimiter */
    *out_len = n;
    return LLOC_OK;
}

lloc_status_t lloc_hostlink_scan_chunk_src(const lloc_hl_scan_src_t *scan, uint16_t scan_id, uint16_t first_beam,
                                           lloc_hl_msg_t *msg)
{
    if (scan == NULL || msg == NULL || scan->range_mm == NULL || scan->status == NULL) {
        return LLOC_ERR_ARG;
    }
    if (scan->n_beams == 0u || scan->n_beams > LLOC_CFG_MAX_BEAMS || first_beam >= scan->n_beams) {
        return LLOC_ERR_RANGE;
    }
    const size_t left = (size_t)scan->n_beams - first_beam;
    const size_t count = left < LLOC_HL_SCAN_MAX_BEAMS ? left : LLOC_HL_SCAN_MAX_BEAMS;
    lloc_hl_scan_t *s = &msg->u.scan;
    msg->type = LLOC_HL_SCAN;
    s->t_us = scan->t_us;
    s->scan_id = scan_id;
    s->n_beams = scan->n_beams;
    s->first_beam = first_beam;
    s->count = (uint16_t)count;
    s->start_angle_rad = scan->start_angle_rad;
    s->increment_rad = scan->increment_rad;
    memcpy(s->range_mm, &scan->range_mm[first_beam], count * sizeof s->range_mm[0]);
    memcpy(s->status, &scan->status[first_beam], count * sizeof s->status[0]);
    return LLOC_OK;
}

lloc_status_t lloc_hostlink_scan_chunk(const lloc_scan_t *scan, uint16_t scan_id, uint16_t first_beam,
                                       lloc_hl_msg_t *msg)
{
    if (scan == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_hl_scan_src_t src = {scan->t_us, scan->n_beams,
                                    (float)scan->start_angle_rad, /* the wire is f32 in both builds */
                                    (float)scan->increment_rad, scan->range_mm, scan->status};
    return lloc_hostlink_scan_chunk_src(&src, scan_id, first_beam, msg);
}

void lloc_hostlink_tx_init(lloc_hostlink_tx_t *tx, uint16_t first_seq)
{
    if (tx == NULL) {
        return;
    }
    memset(tx, 0, sizeof *tx);
    tx->seq = first_seq;
}

lloc_status_t lloc_hostlink_tx_msg(lloc_hostlink_tx_t *tx, const lloc_hl_msg_t *msg, uint8_t *out, size_t cap,
                                   size_t *out_len)
{
    if (tx == NULL || msg == NULL || out == NULL || out_len == NULL) {
        return LLOC_ERR_ARG;
    }
    /*
     * One buffer for both steps: the payload is packed into out at offset `at`, then the frame is
     * COBS-encoded from there into out[0..] in place. Encoding frame byte i writes at most at
     * index 1 + i + i / 254 (one code byte per 254-byte block), so with at >= 5 + (frame - 1) / 254
     * no write reaches a payload byte not yet read. A cap the encoder takes (>= the frame's
     * LLOC_COBS_MAX_ENCODED + 1) always holds at + payload, so a too-small cap fails as before.
     */
    const size_t need = lloc_hostlink_type_known(msg->type) ? prv_wire_size(msg) : 0u;
    const size_t frame = LLOC_HOSTLINK_HEADER_SIZE + need + LLOC_HOSTLINK_CRC_SIZE;
    const size_t at = LLOC_HOSTLINK_HEADER_SIZE + 1u + frame / 254u;
    size_t len = 0u;
    lloc_status_t st;
    if (need == 0u) {
        st = lloc_hostlink_msg_pack(msg, out, cap, &len);  /* the refusal (type, a count), nothing written */
        st = st == LLOC_OK ? LLOC_ERR_RANGE : st;          /* not reached: pack refuses what sizes to 0 */
    } else if (cap < at + need) {
        st = LLOC_ERR_FULL;
    } else {
        st = lloc_hostlink_msg_pack(msg, out + at, cap - at, &len);
        if (st == LLOC_OK) {
            st = lloc_hostlink_frame_encode(msg->type, tx->seq, out + at, len, out, cap, out_len);
        }
    }
    if (st != LLOC_OK) {
        ++tx->errors;
        return st;
    }
    ++tx->seq; /* uint16_t: wraps 65535 -> 0 */
    ++tx->frames;
    return LLOC_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Receiver                                                                                    */
/* ------------------------------------------------------------------------------------------ */

void lloc_hostlink_rx_init(lloc_hostlink_rx_t *rx)
{
    if (rx == NULL) {
        return;
    }
    memset(rx, 0, sizeof *rx);
}

/* A complete COBS frame sits in rx->buf[0..n): decode in place and check it. */
static bool prv_rx_frame(lloc_hostlink_rx_t *rx)
{
    size_t len = 0u;
    if (lloc_cobs_decode(rx->buf, rx->n, rx->buf, sizeof rx->buf, &len) != LLOC_OK ||
        len < LLOC_HOSTLINK_HEADER_SIZE + LLOC_HOSTLINK_CRC_SIZE) {
        ++rx->cnt.cobs_errors;
        return false;
    }
    if (len > LLOC_HOSTLINK_MAX_FRAME) {
        ++rx->cnt.oversize;
        return false;
    }
    const uint8_t *f = rx->buf;
    const size_t body = len - LLOC_HOSTLINK_CRC_SIZE;
    if (lloc_crc16_ccitt(0xFFFFu, f, body) != prv_peek16(f + body)) {
        ++rx->cnt.crc_errors;
        return false;
    }
    if (f[0] != LLOC_HOSTLINK_VERSION) {
        /* another version's header may differ: do not trust its seq */
        ++rx->cnt.bad_version;
        return false;
    }
    const uint16_t seq = prv_peek16(f + 2);
    if (rx->have_seq) {
        const uint16_t gap = (uint16_t)(seq - rx->next_seq); /* modulo 2^16: wrap-safe */
        if (gap >= 0x8000u) {
            ++rx->cnt.seq_resets; /* backwards: the sender restarted (a serial link never reorders) */
        } else {
            rx->cnt.lost_frames += gap;
        }
    }
    rx->have_seq = true;
    rx->next_seq = (uint16_t)(seq + 1u);
    const uint8_t type = f[1];
    const uint8_t *payload = f + LLOC_HOSTLINK_HEADER_SIZE;
    const size_t plen = body - LLOC_HOSTLINK_HEADER_SIZE;
    const lloc_status_t st = lloc_hostlink_payload_check(type, payload, plen);
    if (st == LLOC_ERR_NOT_FOUND) {
        ++rx->cnt.unknown_type;
        return false;
    }
    if (st != LLOC_OK) {
        ++rx->cnt.format_errors;
        if (LLOC_CFG_ANSWER_MALFORMED == 0 || !rx->keep_refused) {
            return false;
        }
    } else {
        ++rx->cnt.frames_ok;
    }
    rx->frame.type = type;
    rx->frame.check = (int8_t)st;
    rx->frame.seq = seq;
    rx->frame.payload = payload;
    rx->frame.len = plen;
    return true;
}

lloc_status_t lloc_hostlink_rx_feed(lloc_hostlink_rx_t *rx, const uint8_t *data, size_t len, size_t *consumed)
{
    if (rx == NULL || consumed == NULL || (data == NULL && len != 0u)) {
        return LLOC_ERR_ARG;
    }
    for (size_t i = 0; i < len; ++i) {
        const uint8_t b = data[i];
        ++rx->cnt.bytes;
        if (b != 0u) {
            if (rx->discarding) {
                continue;
            }
            if (rx->n >= sizeof rx->buf) {
                ++rx->cnt.oversize; /* counted once; the rest until 0x00 is dropped */
                rx->discarding = true;
                rx->n = 0u;
                continue;
            }
            rx->buf[rx->n++] = b;
            continue;
        }
        /* delimiter */
        const bool had = rx->n > 0u && !rx->discarding;
        rx->discarding = false;
        if (had) {
            const bool ok = prv_rx_frame(rx);
            rx->n = 0u;
            if (ok) {
                *consumed = i + 1u;
                return LLOC_FRAME_READY;
            }
        }
        rx->n = 0u;
    }
    *consumed = len;
    return LLOC_NEED_MORE;
}
