/* The hostlink: COBS framing, CRC-16/CCITT-FALSE, message (de)serialization, streaming receiver.
 * Layouts follow docs/protocol/hostlink.md field by field; every field is written byte by byte
 * (little-endian), so the code is independent of the target's endianness and struct padding. */
#include "lineloc/hostlink.h"

#include <string.h>

#include "lineloc/le_bytes.h"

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

typedef struct {
    const uint8_t *p;
    size_t n;
} prv_rd_t;



/* ------------------------------------------------------------------------------------------ */
/* Layouts as tables                                                                           */
/* ------------------------------------------------------------------------------------------ */

/* One wire field: where it sits in its message's struct and its width on the wire (1, 2 or 4
 * bytes, little-endian; the struct member has that size: a float travels as its binary32 bits, a
 * signed integer as its two's complement), or PRV_VALUE: a lloc_hl_value_t whose 4 wire bytes are
 * its f32 or its i32 by its vtype (0 for another vtype; the vtype is a field of its own before it).
 * A message's table lists its fields in wire order (docs/protocol/hostlink.md); pack and unpack
 * walk the same tables (prv_parts below), so they cannot disagree. */
typedef struct {
    uint8_t off;
    uint8_t width;
} prv_field_t;

#define PRV_VALUE 0u
#define PRV_F(T, m) {(uint8_t)offsetof(T, m), (uint8_t)sizeof(((T *)0)->m)}
#define PRV_V(T, m) {(uint8_t)offsetof(T, m), PRV_VALUE}
#define PRV_N(tab) (sizeof(tab) / sizeof((tab)[0]))

/* Every table's offsets fit its uint8_t (the fields are in the first 256 bytes of their struct). */
_Static_assert(offsetof(lloc_hl_log_t, text) <= 0xFFu && offsetof(lloc_hl_scan_t, range_mm) <= 0xFFu &&
                   offsetof(lloc_hl_map_req_t, data) <= 0xFFu && sizeof(lloc_hl_integ_t) <= 0xFFu &&
                   sizeof(lloc_hl_map_resp_t) <= 0xFFu && sizeof(lloc_hl_segment_t) <= 0xFFu,
               "hostlink field offsets fit 8 bits");
/* STATUS, SEGMENTS and PAIRS share their header: t_us u32, n u16 */
_Static_assert(offsetof(lloc_hl_status_t, n) == 4u && offsetof(lloc_hl_segments_t, n) == 4u &&
                   offsetof(lloc_hl_pairs_t, n) == 4u && sizeof(((lloc_hl_status_t *)0)->n) == 2u &&
                   sizeof(((lloc_hl_segments_t *)0)->n) == 2u && sizeof(((lloc_hl_pairs_t *)0)->n) == 2u,
               "list headers: t_us at 0, a u16 n at 4");

static const prv_field_t prv_list_hdr[] = {{0u, 4u}, {4u, 2u}};
static const prv_field_t prv_log[] = {PRV_F(lloc_hl_log_t, t_us), PRV_F(lloc_hl_log_t, level),
                                      PRV_F(lloc_hl_log_t, n)};
static const prv_field_t prv_counter[] = {PRV_F(lloc_hl_counter_t, id), PRV_F(lloc_hl_counter_t, value)};
static const prv_field_t prv_scan[] = {
    PRV_F(lloc_hl_scan_t, t_us),       PRV_F(lloc_hl_scan_t, scan_id),         PRV_F(lloc_hl_scan_t, n_beams),
    PRV_F(lloc_hl_scan_t, first_beam), PRV_F(lloc_hl_scan_t, count),           PRV_F(lloc_hl_scan_t, start_angle_rad),
    PRV_F(lloc_hl_scan_t, increment_rad)};
static const prv_field_t prv_ticks[] = {PRV_F(lloc_hl_ticks_t, t_us), PRV_F(lloc_hl_ticks_t, left_raw),
                                        PRV_F(lloc_hl_ticks_t, right_raw)};
static const prv_field_t prv_heading[] = {PRV_F(lloc_hl_heading_t, t_us), PRV_F(lloc_hl_heading_t, heading_rad),
                                          PRV_F(lloc_hl_heading_t, var_rad2), PRV_F(lloc_hl_heading_t, counter)};
static const prv_field_t prv_pose[] = {
    PRV_F(lloc_hl_pose_t, t_us),       PRV_F(lloc_hl_pose_t, x_m),     PRV_F(lloc_hl_pose_t, y_m),
    PRV_F(lloc_hl_pose_t, theta_rad),  PRV_F(lloc_hl_pose_t, p_xx_m2), PRV_F(lloc_hl_pose_t, p_xy_m2),
    PRV_F(lloc_hl_pose_t, p_xt_m_rad), PRV_F(lloc_hl_pose_t, p_yy_m2), PRV_F(lloc_hl_pose_t, p_yt_m_rad),
    PRV_F(lloc_hl_pose_t, p_tt_rad2)};
static const prv_field_t prv_segment[] = {
    PRV_F(lloc_hl_segment_t, x1_m),         PRV_F(lloc_hl_segment_t, y1_m),        PRV_F(lloc_hl_segment_t, x2_m),
    PRV_F(lloc_hl_segment_t, y2_m),         PRV_F(lloc_hl_segment_t, psi_rad),     PRV_F(lloc_hl_segment_t, rho_m),
    PRV_F(lloc_hl_segment_t, cov_pp_rad2),  PRV_F(lloc_hl_segment_t, cov_pr_rad_m), PRV_F(lloc_hl_segment_t, cov_rr_m2),
    PRV_F(lloc_hl_segment_t, n_points),     PRV_F(lloc_hl_segment_t, first_beam),  PRV_F(lloc_hl_segment_t, last_beam)};
static const prv_field_t prv_pair[] = {
    PRV_F(lloc_hl_pair_t, local_idx), PRV_F(lloc_hl_pair_t, map_idx),   PRV_F(lloc_hl_pair_t, flags),
    PRV_F(lloc_hl_pair_t, d_psi_rad), PRV_F(lloc_hl_pair_t, d_rho_m),   PRV_F(lloc_hl_pair_t, overlap_m),
    PRV_F(lloc_hl_pair_t, mahal2)};
static const prv_field_t prv_update[] = {
    PRV_F(lloc_hl_update_t, t_us),     PRV_F(lloc_hl_update_t, kind),     PRV_F(lloc_hl_update_t, dim),
    PRV_F(lloc_hl_update_t, result),   PRV_F(lloc_hl_update_t, innov[0]), PRV_F(lloc_hl_update_t, innov[1]),
    PRV_F(lloc_hl_update_t, s_aa),     PRV_F(lloc_hl_update_t, s_ab),     PRV_F(lloc_hl_update_t, s_bb),
    PRV_F(lloc_hl_update_t, nis),      PRV_F(lloc_hl_update_t, test_ratio)};
/* PARAM_REQ / PARAM_RESP: the value's type before the id, its 4 bytes after it */
static const prv_field_t prv_param_req[] = {PRV_F(lloc_hl_param_req_t, op), PRV_F(lloc_hl_param_req_t, value.vtype),
                                            PRV_F(lloc_hl_param_req_t, param_id), PRV_V(lloc_hl_param_req_t, value)};
static const prv_field_t prv_param_resp[] = {PRV_F(lloc_hl_param_resp_t, req_seq), PRV_F(lloc_hl_param_resp_t, op),
                                             PRV_F(lloc_hl_param_resp_t, value.vtype),
                                             PRV_F(lloc_hl_param_resp_t, param_id), PRV_V(lloc_hl_param_resp_t, value),
                                             PRV_F(lloc_hl_param_resp_t, result)};
static const prv_field_t prv_integ[] = {
    PRV_F(lloc_hl_integ_t, t_us),          PRV_F(lloc_hl_integ_t, flags),          PRV_F(lloc_hl_integ_t, state),
    PRV_F(lloc_hl_integ_t, reasons),       PRV_F(lloc_hl_integ_t, reloc_status),   PRV_F(lloc_hl_integ_t, reloc_reason),
    PRV_F(lloc_hl_integ_t, n_hyp),         PRV_F(lloc_hl_integ_t, bad_ms),         PRV_F(lloc_hl_integ_t, explained_share),
    PRV_F(lloc_hl_integ_t, nis_mean),      PRV_F(lloc_hl_integ_t, best_score),     PRV_F(lloc_hl_integ_t, second_score),
    PRV_F(lloc_hl_integ_t, best_x_m),      PRV_F(lloc_hl_integ_t, best_y_m),       PRV_F(lloc_hl_integ_t, best_theta_rad),
    PRV_F(lloc_hl_integ_t, reloc_ops),     PRV_F(lloc_hl_integ_t, lost),           PRV_F(lloc_hl_integ_t, degraded),
    PRV_F(lloc_hl_integ_t, reloc_found),   PRV_F(lloc_hl_integ_t, reloc_refused),  PRV_F(lloc_hl_integ_t, poses_set)};
static const prv_field_t prv_cmd[] = {PRV_F(lloc_hl_cmd_t, cmd),    PRV_F(lloc_hl_cmd_t, arg[0]),
                                      PRV_F(lloc_hl_cmd_t, arg[1]), PRV_F(lloc_hl_cmd_t, arg[2]),
                                      PRV_F(lloc_hl_cmd_t, arg[3]), PRV_F(lloc_hl_cmd_t, arg[4])};
_Static_assert(LLOC_HL_CMD_NARGS == 5u, "prv_cmd lists five arguments");
static const prv_field_t prv_cmd_resp[] = {
    PRV_F(lloc_hl_cmd_resp_t, req_seq), PRV_F(lloc_hl_cmd_resp_t, cmd),   PRV_F(lloc_hl_cmd_resp_t, detail),
    PRV_F(lloc_hl_cmd_resp_t, result),  PRV_F(lloc_hl_cmd_resp_t, state), PRV_F(lloc_hl_cmd_resp_t, reloc_status)};
/* MAP_REQ: its op byte, then BEGIN's fields or DATA's header (its n bytes follow) */
static const prv_field_t prv_map_op[] = {PRV_F(lloc_hl_map_req_t, op)};
static const prv_field_t prv_map_begin[] = {
    PRV_F(lloc_hl_map_req_t, n_lines), PRV_F(lloc_hl_map_req_t, nx),   PRV_F(lloc_hl_map_req_t, ny),
    PRV_F(lloc_hl_map_req_t, n_ids),   PRV_F(lloc_hl_map_req_t, x0_m), PRV_F(lloc_hl_map_req_t, y0_m),
    PRV_F(lloc_hl_map_req_t, cell_m),  PRV_F(lloc_hl_map_req_t, stream_crc)};
static const prv_field_t prv_map_data[] = {PRV_F(lloc_hl_map_req_t, offset), PRV_F(lloc_hl_map_req_t, n)};
static const prv_field_t prv_map_resp[] = {
    PRV_F(lloc_hl_map_resp_t, req_seq),  PRV_F(lloc_hl_map_resp_t, op),       PRV_F(lloc_hl_map_resp_t, source),
    PRV_F(lloc_hl_map_resp_t, result),   PRV_F(lloc_hl_map_resp_t, what),     PRV_F(lloc_hl_map_resp_t, bank),
    PRV_F(lloc_hl_map_resp_t, n_lines),  PRV_F(lloc_hl_map_resp_t, capacity), PRV_F(lloc_hl_map_resp_t, item),
    PRV_F(lloc_hl_map_resp_t, seq),      PRV_F(lloc_hl_map_resp_t, received), PRV_F(lloc_hl_map_resp_t, crc),
    PRV_F(lloc_hl_map_resp_t, bank_bytes)};
/* an element of a byte array (LOG text, SCAN status, MAP_REQ data) or of a u16 array (SCAN ranges) */
static const prv_field_t prv_byte[] = {{0u, 1u}};
static const prv_field_t prv_half[] = {{0u, 2u}};

/* One part of a message's wire layout: the fields f, once (count_w 0: at offset 0 of the
 * message's struct), or for each element of the array at arr_off (stride bytes apart) as many
 * times as the u8 or u16 count member at count_off says; an earlier part carries that count, so
 * unpack has it when it reaches the array. prv_parts lists every type's parts in wire order; a
 * MAP_REQ part after the op applies to its op only (the op is the struct's first member). */
typedef struct {
    const prv_field_t *f;
    uint16_t arr_off;
    uint8_t type;
    uint8_t op;       /* PRV_ANY_OP, or the LLOC_HL_MAP_* the part belongs to */
    uint8_t nf;
    uint8_t count_off;
    uint8_t count_w;  /* 0: once, 1 or 2: the count member's size */
    uint8_t stride;
} prv_part_t;

#define PRV_ANY_OP 0xFFu
#define PRV_ONCE_OP(type, op, tab) {(tab), 0u, (type), (op), (uint8_t)PRV_N(tab), 0u, 0u, 0u}
#define PRV_ONCE(type, tab) PRV_ONCE_OP(type, PRV_ANY_OP, tab)
#define PRV_EACH_OP(type, op, T, cnt, arr, tab)                                                                     \
    {(tab),        (uint16_t)offsetof(T, arr),       (type),                                   (op),              \
     (uint8_t)PRV_N(tab), (uint8_t)offsetof(T, cnt), (uint8_t)sizeof(((T *)0)->cnt), (uint8_t)sizeof(((T *)0)->arr[0])}
#define PRV_EACH(type, T, cnt, arr, tab) PRV_EACH_OP(type, PRV_ANY_OP, T, cnt, arr, tab)

_Static_assert(offsetof(lloc_hl_map_req_t, op) == 0u, "a MAP_REQ part's op is the struct's first byte");
_Static_assert(offsetof(lloc_hl_scan_t, status) <= 0xFFFFu && offsetof(lloc_hl_map_req_t, data) <= 0xFFFFu &&
                   sizeof(lloc_hl_pair_t) <= 0xFFu && sizeof(lloc_hl_counter_t) <= 0xFFu,
               "array offsets fit 16 bits, strides 8 bits");

static const prv_part_t prv_parts[] = {
    PRV_ONCE(LLOC_HL_LOG, prv_log),
    PRV_EACH(LLOC_HL_LOG, lloc_hl_log_t, n, text, prv_byte),
    PRV_ONCE(LLOC_HL_STATUS, prv_list_hdr),
    PRV_EACH(LLOC_HL_STATUS, lloc_hl_status_t, n, c, prv_counter),
    PRV_ONCE(LLOC_HL_SCAN, prv_scan),
    PRV_EACH(LLOC_HL_SCAN, lloc_hl_scan_t, count, range_mm, prv_half),
    PRV_EACH(LLOC_HL_SCAN, lloc_hl_scan_t, count, status, prv_byte),
    PRV_ONCE(LLOC_HL_TICKS, prv_ticks),
    PRV_ONCE(LLOC_HL_HEADING, prv_heading),
    PRV_ONCE(LLOC_HL_POSE, prv_pose),
    PRV_ONCE(LLOC_HL_SEGMENTS, prv_list_hdr),
    PRV_EACH(LLOC_HL_SEGMENTS, lloc_hl_segments_t, n, s, prv_segment),
    PRV_ONCE(LLOC_HL_PAIRS, prv_list_hdr),
    PRV_EACH(LLOC_HL_PAIRS, lloc_hl_pairs_t, n, p, prv_pair),
    PRV_ONCE(LLOC_HL_UPDATE, prv_update),
    PRV_ONCE(LLOC_HL_PARAM_REQ, prv_param_req),
    PRV_ONCE(LLOC_HL_PARAM_RESP, prv_param_resp),
    PRV_ONCE(LLOC_HL_INTEG, prv_integ),
    PRV_ONCE(LLOC_HL_CMD, prv_cmd),
    PRV_ONCE(LLOC_HL_CMD_RESP, prv_cmd_resp),
    PRV_ONCE(LLOC_HL_MAP_REQ, prv_map_op),
    PRV_ONCE_OP(LLOC_HL_MAP_REQ, LLOC_HL_MAP_BEGIN, prv_map_begin),
    PRV_ONCE_OP(LLOC_HL_MAP_REQ, LLOC_HL_MAP_DATA, prv_map_data),
    PRV_EACH_OP(LLOC_HL_MAP_REQ, LLOC_HL_MAP_DATA, lloc_hl_map_req_t, n, data, prv_byte),
    PRV_ONCE(LLOC_HL_MAP_RESP, prv_map_resp),
};

/* Does part pt belong to a message of this type whose struct is at base? */
static bool prv_part_of(const prv_part_t *pt, uint8_t type, const uint8_t *base)
{
    return pt->type == type && (pt->op == PRV_ANY_OP || pt->op == base[0]);
}

/* How many times part pt applies to the struct at base: its count member, 1 without one. */
static size_t prv_part_count(const prv_part_t *pt, const uint8_t *base)
{
    if (pt->count_w == 0u) {
        return 1u;
    }
    if (pt->count_w == 1u) {
        return base[pt->count_off];
    }
    uint16_t n;
    memcpy(&n, &base[pt->count_off], sizeof n);
    return n;
}

/* A PRV_VALUE field: its vtype first (an earlier field), then the f32 or the i32 member. */
_Static_assert(offsetof(lloc_hl_value_t, vtype) == 0u && sizeof(float) == 4u && sizeof(int32_t) == 4u,
               "a value: vtype at 0, 4-byte f32 and i32");
#define PRV_VAL_F32 offsetof(lloc_hl_value_t, f32)
#define PRV_VAL_I32 offsetof(lloc_hl_value_t, i32)

/* Write the n fields of f from the struct at base. */
static void prv_put(prv_wr_t *w, const uint8_t *base, const prv_field_t *f, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        const uint8_t *src = &base[f[i].off];
        unsigned width = f[i].width;
        uint32_t v = 0u;
        if (width == PRV_VALUE) {  /* the f32's bits or the i32's two's complement by vtype, else 0 */
            width = 4u;
            if (src[0] == LLOC_HL_VT_F32) {
                memcpy(&v, &src[PRV_VAL_F32], sizeof v);
            } else if (src[0] == LLOC_HL_VT_I32) {
                memcpy(&v, &src[PRV_VAL_I32], sizeof v);
            } else {
                /* another vtype carries 0 */
            }
        } else if (width == 1u) {
            v = src[0];
        } else if (width == 2u) {
            uint16_t h;
            memcpy(&h, src, sizeof h);
            v = h;
        } else {
            memcpy(&v, src, sizeof v);
        }
        for (unsigned k = 0u; k < width; ++k) {
            w->p[w->n++] = (uint8_t)(v >> (8u * k));
        }
    }
}

/* Read the n fields of f into the struct at base. */
static void prv_get(prv_rd_t *r, uint8_t *base, const prv_field_t *f, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        uint8_t *dst = &base[f[i].off];
        const unsigned width = f[i].width == PRV_VALUE ? 4u : f[i].width;
        uint32_t v = 0u;
        for (unsigned k = 0u; k < width; ++k) {
            v |= (uint32_t)r->p[r->n++] << (8u * k);
        }
        if (f[i].width == PRV_VALUE) {
            /* by the vtype read before: the f32 (bits) or the i32 (two's complement), the other 0 (0.0f) */
            const uint32_t as_f32 = dst[0] == LLOC_HL_VT_F32 ? v : 0u;
            const uint32_t as_i32 = dst[0] == LLOC_HL_VT_I32 ? v : 0u;
            memcpy(&dst[PRV_VAL_F32], &as_f32, sizeof as_f32);
            memcpy(&dst[PRV_VAL_I32], &as_i32, sizeof as_i32);
        } else if (width == 1u) {
            dst[0] = (uint8_t)v;
        } else if (width == 2u) {
            const uint16_t h = (uint16_t)v;
            memcpy(dst, &h, sizeof h);
        } else {
            memcpy(dst, &v, sizeof v);
        }
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Layout checks                                                                               */
/* ------------------------------------------------------------------------------------------ */

/* The size and enum rules of each type's payload (docs/protocol/hostlink.md), one row per type:
 * a fixed size (elem 0), or a header of base bytes with a count at count_at (LOG: a u8, the
 * others a u16) and that many elements of elem bytes, at most max_n; and up to two payload bytes
 * that hold an enum with their largest value. SCAN (first + count within the scan), PARAM_RESP
 * (its op) and MAP_REQ (by its op) add their own rule in lloc_hostlink_payload_check. */
typedef struct {
    uint8_t type;
    uint8_t base;
    uint8_t elem;
    uint8_t count_at;
    uint16_t max_n;
    uint8_t enum_at[2];   /* PRV_NO_ENUM: none */
    uint8_t enum_max[2];
} prv_rule_t;

#define PRV_NO_ENUM 0xFFu
#define PRV_FIXED(type, size) {(type), (size), 0u, 0u, 0u, {PRV_NO_ENUM, PRV_NO_ENUM}, {0u, 0u}}
#define PRV_LIST(type, hdr, elem, at, max_n) {(type), (hdr), (elem), (at), (max_n), {PRV_NO_ENUM, PRV_NO_ENUM}, {0u, 0u}}
#define PRV_ENUMS(type, size, at0, max0, at1, max1) {(type), (size), 0u, 0u, 0u, {(at0), (at1)}, {(max0), (max1)}}

static const prv_rule_t prv_rules[] = {
    PRV_LIST(LLOC_HL_LOG, LLOC_HL_LOG_HDR_SIZE, 1u, 5u, LLOC_HL_LOG_MAX_TEXT),
    PRV_LIST(LLOC_HL_STATUS, LLOC_HL_STATUS_HDR_SIZE, LLOC_HL_STATUS_ELEM_SIZE, 4u, LLOC_HL_STATUS_MAX),
    PRV_LIST(LLOC_HL_SCAN, LLOC_HL_SCAN_HDR_SIZE, LLOC_HL_SCAN_ELEM_SIZE, 10u, LLOC_HL_SCAN_MAX_BEAMS),
    PRV_FIXED(LLOC_HL_TICKS, LLOC_HL_TICKS_SIZE),
    PRV_FIXED(LLOC_HL_HEADING, LLOC_HL_HEADING_SIZE),
    PRV_FIXED(LLOC_HL_POSE, LLOC_HL_POSE_SIZE),
    PRV_LIST(LLOC_HL_SEGMENTS, LLOC_HL_SEGMENTS_HDR_SIZE, LLOC_HL_SEGMENT_SIZE, 4u, LLOC_HL_SEGMENTS_MAX),
    PRV_LIST(LLOC_HL_PAIRS, LLOC_HL_PAIRS_HDR_SIZE, LLOC_HL_PAIR_SIZE, 4u, LLOC_HL_PAIRS_MAX),
    PRV_FIXED(LLOC_HL_UPDATE, LLOC_HL_UPDATE_SIZE),
    PRV_ENUMS(LLOC_HL_PARAM_REQ, LLOC_HL_PARAM_REQ_SIZE, 0u, LLOC_HL_PARAM_OP_MAX, 1u, LLOC_HL_VT_I32),
    PRV_ENUMS(LLOC_HL_PARAM_RESP, LLOC_HL_PARAM_RESP_SIZE, 3u, LLOC_HL_VT_I32, PRV_NO_ENUM, 0u),
    PRV_ENUMS(LLOC_HL_INTEG, LLOC_HL_INTEG_SIZE, 8u, LLOC_HL_INTEG_STATE_MAX, 10u, LLOC_HL_RELOC_STATUS_MAX),
    PRV_FIXED(LLOC_HL_CMD, LLOC_HL_CMD_SIZE),  /* an unknown cmd is answered, not dropped */
    PRV_ENUMS(LLOC_HL_CMD_RESP, LLOC_HL_CMD_RESP_SIZE, 6u, LLOC_HL_INTEG_STATE_MAX, 7u, LLOC_HL_RELOC_STATUS_MAX),
    PRV_FIXED(LLOC_HL_MAP_REQ, LLOC_HL_MAP_REQ_SHORT_SIZE),  /* by its op: prv_map_req_len */
    PRV_ENUMS(LLOC_HL_MAP_RESP, LLOC_HL_MAP_RESP_SIZE, 3u, LLOC_HL_MAP_SRC_MAX, 6u, LLOC_HL_MAP_WHAT_MAX),
};
_Static_assert(LLOC_HL_INTEG_SIZE <= 0xFFu && LLOC_HL_SCAN_HDR_SIZE <= 0xFFu && LLOC_HL_SEGMENT_SIZE <= 0xFFu,
               "rule sizes fit 8 bits");

static const prv_rule_t *prv_rule(uint8_t type)
{
    for (size_t i = 0; i < sizeof prv_rules / sizeof prv_rules[0]; ++i) {
        if (prv_rules[i].type == type) {
            return &prv_rules[i];
        }
    }
    return NULL;
}

bool lloc_hostlink_type_known(uint8_t type) { return prv_rule(type) != NULL; }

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
        const size_t n = lloc_le_get_u16(p + 5);
        return n >= 1u && n <= LLOC_HL_MAP_DATA_MAX ? LLOC_HL_MAP_REQ_DATA_HDR + n : 0u;
    }
    default:
        return len;
    }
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
    const prv_rule_t *r = prv_rule(type);
    if (r == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    if (type == LLOC_HL_MAP_REQ) {
        return len > 0u && prv_map_req_len(p, len) == len ? LLOC_OK : LLOC_ERR_FORMAT;
    }
    if (len < r->base) {
        return LLOC_ERR_FORMAT;
    }
    if (r->elem == 0u) {
        if (len != r->base) {
            return LLOC_ERR_FORMAT;
        }
    } else {
        const size_t n = type == LLOC_HL_LOG ? p[r->count_at] : lloc_le_get_u16(p + r->count_at);
        if (n > r->max_n || len != r->base + n * r->elem) {
            return LLOC_ERR_FORMAT;
        }
        /* a SCAN chunk: at least one beam, all of them within the scan (first u16 at 8, n_beams at 6) */
        if (type == LLOC_HL_SCAN && (n == 0u || (size_t)lloc_le_get_u16(p + 8) + n > lloc_le_get_u16(p + 6))) {
            return LLOC_ERR_FORMAT;
        }
    }
    for (size_t k = 0; k < 2u; ++k) {
        if (r->enum_at[k] != PRV_NO_ENUM && p[r->enum_at[k]] > r->enum_max[k]) {
            return LLOC_ERR_FORMAT;
        }
    }
    if (type == LLOC_HL_PARAM_RESP && !prv_resp_op_ok(p[2], (int16_t)lloc_le_get_u16(p + 10))) {
        return LLOC_ERR_FORMAT;
    }
    return LLOC_OK;
}


/* ------------------------------------------------------------------------------------------ */
/* Pack                                                                                        */
/* ------------------------------------------------------------------------------------------ */

/* Wire size of a message, or 0 when its type is unknown or a count outside its layout (the
 * counts bound what pack reads from the message's arrays; the enums are checked on the packed
 * payload, by the receiver's own lloc_hostlink_payload_check). */
static size_t prv_wire_size(const lloc_hl_msg_t *m)
{
    const prv_rule_t *r = prv_rule(m->type);
    if (r == NULL) {
        return 0u;
    }
    if (m->type == LLOC_HL_MAP_REQ) {
        const lloc_hl_map_req_t *q = &m->u.map_req;
        if (q->op == LLOC_HL_MAP_BEGIN) {
            return LLOC_HL_MAP_REQ_BEGIN_SIZE;
        }
        if (q->op == LLOC_HL_MAP_DATA) {
            return q->n >= 1u && q->n <= LLOC_HL_MAP_DATA_MAX ? LLOC_HL_MAP_REQ_DATA_HDR + (size_t)q->n : 0u;
        }
        return q->op <= LLOC_HL_MAP_OP_MAX ? LLOC_HL_MAP_REQ_SHORT_SIZE : 0u;
    }
    /* a list's count (LOG's n, SCAN's count, ...): its type's first part with a count; else a fixed size */
    const uint8_t *base = (const uint8_t *)&m->u;
    size_t n = 0u;
    for (size_t k = 0; k < PRV_N(prv_parts); ++k) {
        if (prv_parts[k].type == m->type && prv_parts[k].count_w != 0u) {
            n = prv_part_count(&prv_parts[k], base);
            break;
        }
    }
    if (m->type == LLOC_HL_SCAN && (n == 0u || (size_t)m->u.scan.first_beam + n > m->u.scan.n_beams)) {
        return 0u;
    }
    return n <= r->max_n ? r->base + n * r->elem : 0u;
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
    const uint8_t *base = (const uint8_t *)&m->u;
    for (size_t k = 0; k < PRV_N(prv_parts); ++k) {
        const prv_part_t *pt = &prv_parts[k];
        if (prv_part_of(pt, m->type, base)) {
            const size_t n = prv_part_count(pt, base);
            for (size_t i = 0; i < n; ++i) {
                prv_put(&w, &base[pt->arr_off + i * pt->stride], pt->f, pt->nf);
            }
        }
    }
    /* the enums (and every rule the receiver applies): refused, the payload written is not used */
    if (lloc_hostlink_payload_check(m->type, payload, w.n) != LLOC_OK) {
        return LLOC_ERR_RANGE;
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
    if (type == LLOC_HL_MAP_REQ) {
        memset(&m->u.map_req, 0, offsetof(lloc_hl_map_req_t, data));  /* the other op's fields read 0 */
    }
    prv_rd_t r = {payload, 0u};
    uint8_t *base = (uint8_t *)&m->u;
    for (size_t k = 0; k < PRV_N(prv_parts); ++k) {
        const prv_part_t *pt = &prv_parts[k];
        if (prv_part_of(pt, type, base)) {  /* MAP_REQ: its op was read by the part before */
            const size_t n = prv_part_count(pt, base);
            for (size_t i = 0; i < n; ++i) {
                prv_get(&r, &base[pt->arr_off + i * pt->stride], pt->f, pt->nf);
            }
        }
    }
    if (type == LLOC_HL_LOG) {
        m->u.log.text[m->u.log.n] = '\0';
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

size_t lloc_hostlink_tx_need(const lloc_hl_msg_t *msg)
{
    const size_t need = msg != NULL ? prv_wire_size(msg) : 0u;  /* 0 for an unknown type too */
    /* frame_encode's bound (COBS of the frame, then the delimiter) is above tx_msg's at + need */
    return need == 0u ? 0u
                      : LLOC_COBS_MAX_ENCODED(LLOC_HOSTLINK_HEADER_SIZE + need + LLOC_HOSTLINK_CRC_SIZE) + 1u;
}

void lloc_hostlink_tx_skip(lloc_hostlink_tx_t *tx)
{
    if (tx != NULL) {
        ++tx->seq;
        ++tx->frames;
    }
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
    const size_t need = prv_wire_size(msg);  /* 0 for an unknown type too */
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
    if (lloc_crc16_ccitt(0xFFFFu, f, body) != lloc_le_get_u16(f + body)) {
        ++rx->cnt.crc_errors;
        return false;
    }
    if (f[0] != LLOC_HOSTLINK_VERSION) {
        /* another version's header may differ: do not trust its seq */
        ++rx->cnt.bad_version;
        return false;
    }
    const uint16_t seq = lloc_le_get_u16(f + 2);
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
