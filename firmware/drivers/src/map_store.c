/* The map kept in flash and its upload (see map_store.h and docs/maps.md). */
#include "lineloc/map_store.h"

#include <string.h>

#include "lineloc/le_bytes.h"

_Static_assert(LLOC_MAP_STORE_HDR_LEN % LLOC_MAP_STORE_WRITE_ALIGN == 0u, "header keeps the payload aligned");
_Static_assert(sizeof(((lloc_map_store_t *)0)->stage) % LLOC_MAP_STORE_WRITE_ALIGN == 0u, "staging keeps writes aligned");
_Static_assert(sizeof(lloc_segment_t) % 4u == 0u, "start[] after the lines stays 4-byte aligned");
_Static_assert(LLOC_CFG_MAX_MAP_LINES <= 0xFFFFu, "n_lines is a u16");

/* header field offsets */
#define PRV_H_MAGIC    0u
#define PRV_H_VERSION  4u
#define PRV_H_HDRLEN   6u
#define PRV_H_SEQ      8u
#define PRV_H_NLINES   12u
#define PRV_H_SEGSIZE  14u
#define PRV_H_NX       16u
#define PRV_H_NY       18u
#define PRV_H_NIDS     20u
#define PRV_H_X0       24u
#define PRV_H_Y0       28u
#define PRV_H_CELL     32u
#define PRV_H_PAYLEN   36u
#define PRV_H_PAYCRC   40u
#define PRV_H_STRCRC   44u
#define PRV_H_STRLEN   48u
#define PRV_H_HDRCRC   52u
#define PRV_H_COMMIT   56u  /* the commit word and its 4 padding bytes are the last write */

/* stream parts */
#define PRV_PART_LINES 0u
#define PRV_PART_START 1u
#define PRV_PART_IDS   2u
#define PRV_PART_END   3u

static uint32_t prv_cells(uint32_t nx, uint32_t ny) { return nx * ny; }

uint32_t lloc_map_store_payload_len(uint32_t n_lines, uint32_t nx, uint32_t ny, uint32_t n_ids)
{
    const uint32_t cells = prv_cells(nx, ny);
    return n_lines * (uint32_t)sizeof(lloc_segment_t) + (cells > 0u ? 4u * (cells + 1u) + 2u * n_ids : 0u);
}

uint32_t lloc_map_store_stream_len(uint32_t n_lines, uint32_t nx, uint32_t ny, uint32_t n_ids)
{
    const uint32_t cells = prv_cells(nx, ny);
    return n_lines * LLOC_MAP_STORE_ROW_BYTES + (cells > 0u ? 4u * (cells + 1u) + 2u * n_ids : 0u);
}

static uint32_t prv_padded(uint32_t n)
{
    return (n + LLOC_MAP_STORE_WRITE_ALIGN - 1u) / LLOC_MAP_STORE_WRITE_ALIGN * LLOC_MAP_STORE_WRITE_ALIGN;
}

/* Does a description fit this build and a bank? (st->bad_what set when not) */
static lloc_status_t prv_check_desc(lloc_map_store_t *st, const lloc_map_store_info_t *m)
{
    const uint32_t cells = prv_cells(m->nx, m->ny);
    if (m->n_lines == 0u || m->n_lines > LLOC_CFG_MAX_MAP_LINES) {
        st->bad_what = LLOC_MAP_WHAT_LINES;
        return LLOC_ERR_RANGE;
    }
    if ((m->nx == 0u) != (m->ny == 0u) || (cells == 0u && m->n_ids != 0u) ||
        (cells > 0u && (LLOC_CFG_MAP_INDEX == 0 || !lloc_isfinite((lloc_real_t)m->x0_m) ||
                        !lloc_isfinite((lloc_real_t)m->y0_m) || !lloc_isfinite((lloc_real_t)m->cell_m) ||
                        !(m->cell_m > 0.0f)))) {
        st->bad_what = LLOC_MAP_WHAT_GRID;
        return LLOC_ERR_RANGE;
    }
    /* 64-bit: a hostile n_ids must not wrap the size into something that fits */
    const uint64_t pay = (uint64_t)m->n_lines * sizeof(lloc_segment_t) +
                         (cells > 0u ? 4u * ((uint64_t)cells + 1u) + 2u * (uint64_t)m->n_ids : 0u);
    if (pay + LLOC_MAP_STORE_HDR_LEN + LLOC_MAP_STORE_WRITE_ALIGN > st->flash->bank_size) {
        st->bad_what = LLOC_MAP_WHAT_BYTES;
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

/* ---- checking one bank --------------------------------------------------------------------- */

/* The bank's header into *out; LLOC_OK when it is complete and intact (then out->seq is real).
 * *header_ok: the header is intact (even when the map it describes does not fit this build). */
static lloc_status_t prv_check_bank(lloc_map_store_t *st, uint8_t bank, lloc_map_store_info_t *out,
                                    lloc_map_grid_t *grid, bool *header_ok)
{
    const uint8_t *b = st->flash->mapped[bank];
    *header_ok = false;
    if (lloc_le_get_u32(b + PRV_H_MAGIC) != LLOC_MAP_STORE_MAGIC || lloc_le_get_u16(b + PRV_H_VERSION) != LLOC_MAP_STORE_VERSION ||
        lloc_le_get_u16(b + PRV_H_HDRLEN) != LLOC_MAP_STORE_HDR_LEN || lloc_le_get_u32(b + PRV_H_COMMIT) != LLOC_MAP_STORE_COMMIT) {
        return LLOC_ERR_FORMAT;  /* blank, foreign, or an upload that never reached its commit */
    }
    if (lloc_cfg_store_crc32(0u, b, PRV_H_HDRCRC) != lloc_le_get_u32(b + PRV_H_HDRCRC)) {
        return LLOC_ERR_CRC;
    }
    *header_ok = true;
    (void)memset(out, 0, sizeof *out);
    out->seq = lloc_le_get_u32(b + PRV_H_SEQ);
    out->n_lines = lloc_le_get_u16(b + PRV_H_NLINES);
    out->nx = lloc_le_get_u16(b + PRV_H_NX);
    out->ny = lloc_le_get_u16(b + PRV_H_NY);
    out->n_ids = lloc_le_get_u32(b + PRV_H_NIDS);
    out->x0_m = lloc_le_get_f32(b + PRV_H_X0);
    out->y0_m = lloc_le_get_f32(b + PRV_H_Y0);
    out->cell_m = lloc_le_get_f32(b + PRV_H_CELL);
    out->stream_crc = lloc_le_get_u32(b + PRV_H_STRCRC);
    out->stream_len = lloc_le_get_u32(b + PRV_H_STRLEN);
    if (lloc_le_get_u16(b + PRV_H_SEGSIZE) != sizeof(lloc_segment_t)) {
        return LLOC_ERR_FORMAT;  /* written by a build with another segment layout */
    }
    const uint8_t what = st->bad_what;
    const lloc_status_t d = prv_check_desc(st, out);
    st->bad_what = what;
    const uint32_t pay = lloc_map_store_payload_len(out->n_lines, out->nx, out->ny, out->n_ids);
    if (d != LLOC_OK || lloc_le_get_u32(b + PRV_H_PAYLEN) != pay ||
        out->stream_len != lloc_map_store_stream_len(out->n_lines, out->nx, out->ny, out->n_ids)) {
        return LLOC_ERR_RANGE;  /* more than this build holds, or sizes that do not agree */
    }
    if (lloc_cfg_store_crc32(0u, b + LLOC_MAP_STORE_HDR_LEN, pay) != lloc_le_get_u32(b + PRV_H_PAYCRC)) {
        return LLOC_ERR_CRC;
    }
    (void)memset(grid, 0, sizeof *grid);
    if (out->nx > 0u) {
        const uint8_t *p = b + LLOC_MAP_STORE_HDR_LEN + (uint32_t)out->n_lines * sizeof(lloc_segment_t);
        grid->x0_m = (lloc_real_t)out->x0_m;
        grid->y0_m = (lloc_real_t)out->y0_m;
        grid->cell_m = (lloc_real_t)out->cell_m;
        grid->nx = out->nx;
        grid->ny = out->ny;
        grid->start = (const uint32_t *)(const void *)p;  /* 4-aligned: bank base + 64 + 56 n */
        grid->ids = (const uint16_t *)(const void *)(p + (size_t)(4u * (prv_cells(out->nx, out->ny) + 1u)));
        if (lloc_map_grid_check(grid, out->n_lines) != LLOC_OK ||
            grid->start[prv_cells(out->nx, out->ny)] != out->n_ids) {
            return LLOC_ERR_RANGE;
        }
    }
    return LLOC_OK;
}

/* ---- public -------------------------------------------------------------------------------- */

lloc_status_t lloc_map_store_init(lloc_map_store_t *st, const lloc_map_flash_t *flash)
{
    if (st == NULL || flash == NULL || flash->erase == NULL || flash->write == NULL || flash->mapped[0] == NULL ||
        flash->mapped[1] == NULL || flash->bank_size < 2u * LLOC_MAP_STORE_HDR_LEN ||
        flash->bank_size % LLOC_MAP_STORE_WRITE_ALIGN != 0u) {
        return LLOC_ERR_ARG;
    }
    (void)memset(st, 0, sizeof *st);
    st->flash = flash;
    st->active = LLOC_MAP_BANK_NONE;
    st->bank = LLOC_MAP_BANK_NONE;
    return LLOC_OK;
}

lloc_status_t lloc_map_store_load(lloc_map_store_t *st)
{
    if (st == NULL || st->flash == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_map_store_info_t info[2];
    lloc_map_grid_t grid[2];
    bool any_header = false;
    uint32_t newest = 0u;
    for (uint8_t i = 0; i < 2u; ++i) {
        bool hdr = false;
        st->bank_status[i] = prv_check_bank(st, i, &info[i], &grid[i], &hdr);
        if (hdr && (!any_header || lloc_cfg_store_seq_newer(info[i].seq, newest))) {
            newest = info[i].seq;
            any_header = true;
        }
    }
    uint8_t pick = LLOC_MAP_BANK_NONE;
    if (st->bank_status[0] == LLOC_OK && st->bank_status[1] == LLOC_OK) {
        pick = lloc_cfg_store_seq_newer(info[1].seq, info[0].seq) ? 1u : 0u;  /* equal: bank 0 */
    } else if (st->bank_status[0] == LLOC_OK) {
        pick = 0u;
    } else if (st->bank_status[1] == LLOC_OK) {
        pick = 1u;
    }
    st->state = LLOC_MAP_UP_IDLE;
    st->active = pick;
    /* the next commit outranks every intact header, even one refused for its contents */
    st->seq = any_header ? newest : 0u;
    st->loaded = true;
    if (pick == LLOC_MAP_BANK_NONE) {
        (void)memset(&st->cur, 0, sizeof st->cur);
        (void)memset(&st->grid, 0, sizeof st->grid);
        return LLOC_ERR_NOT_FOUND;
    }
    st->cur = info[pick];
    st->grid = grid[pick];
    return LLOC_OK;
}

lloc_status_t lloc_map_store_attach(const lloc_map_store_t *st, lloc_map_t *map)
{
    if (st == NULL || map == NULL) {
        return LLOC_ERR_ARG;
    }
    if (st->active == LLOC_MAP_BANK_NONE) {
        return LLOC_ERR_NOT_FOUND;
    }
    const lloc_segment_t *segs =
        (const lloc_segment_t *)(const void *)(st->flash->mapped[st->active] + LLOC_MAP_STORE_HDR_LEN);
    return lloc_map_attach(map, segs, st->cur.n_lines, st->cur.nx > 0u ? &st->grid : NULL);
}

/* ---- upload -------------------------------------------------------------------------------- */

static lloc_status_t prv_fail(lloc_map_store_t *st, lloc_status_t s, uint8_t what, uint32_t item)
{
    st->bad_what = what;
    st->bad_item = item;
    st->state = LLOC_MAP_UP_IDLE;  /* aborted: the inactive bank is left as it is (not valid) */
    return s;
}

static lloc_status_t prv_flush(lloc_map_store_t *st, uint32_t n)
{
    const lloc_map_flash_t *f = st->flash;
    if (n > 0u && f->write(f->ctx, st->bank, LLOC_MAP_STORE_HDR_LEN + st->written, st->stage, n) != LLOC_OK) {
        return LLOC_ERR_IO;
    }
    st->written += n;
    st->fill = 0u;
    return LLOC_OK;
}

static lloc_status_t prv_stage(lloc_map_store_t *st, const uint8_t *p, uint32_t n)
{
    st->pcrc = lloc_cfg_store_crc32(st->pcrc, p, n);  /* what we meant to write: the read-back must agree */
    for (uint32_t i = 0; i < n; ++i) {
        st->stage[st->fill++] = p[i];
        if (st->fill == sizeof st->stage && prv_flush(st, sizeof st->stage) != LLOC_OK) {
            return LLOC_ERR_IO;
        }
    }
    return LLOC_OK;
}

lloc_status_t lloc_map_store_begin(lloc_map_store_t *st, const lloc_map_store_info_t *m)
{
    if (st == NULL || st->flash == NULL || m == NULL) {
        return LLOC_ERR_ARG;
    }
    st->state = LLOC_MAP_UP_IDLE;  /* an upload in progress is dropped */
    st->bad_what = LLOC_MAP_WHAT_NONE;
    st->bad_item = 0u;
    const lloc_status_t d = prv_check_desc(st, m);
    if (d != LLOC_OK) {
        return d;  /* refused before the flash is touched */
    }
    if (!st->loaded) {
        return LLOC_ERR_STATE;  /* without a load we do not know which bank must be kept */
    }
    st->up = *m;
    st->up.seq = st->seq + 1u;  /* wraps 0xFFFFFFFF -> 0 */
    st->up.stream_len = lloc_map_store_stream_len(m->n_lines, m->nx, m->ny, m->n_ids);
    st->bank = st->active == 0u ? 1u : 0u;  /* never the active bank */
    const uint32_t pay = lloc_map_store_payload_len(m->n_lines, m->nx, m->ny, m->n_ids);
    if (st->flash->erase(st->flash->ctx, st->bank, LLOC_MAP_STORE_HDR_LEN + prv_padded(pay)) != LLOC_OK) {
        return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, 0u);
    }
    st->received = 0u;
    st->crc = 0u;
    st->pcrc = 0u;
    st->written = 0u;
    st->item = 0u;
    st->prev_start = 0u;
    st->acc_n = 0u;
    st->fill = 0u;
    st->state = LLOC_MAP_UP_DATA;
    return LLOC_OK;
}

/* Which part the next stream byte belongs to, and the bytes of one item of it. */
static uint8_t prv_part(const lloc_map_store_t *st, uint32_t at, uint32_t *item_bytes)
{
    const uint32_t lines = (uint32_t)st->up.n_lines * LLOC_MAP_STORE_ROW_BYTES;
    const uint32_t starts = st->up.nx > 0u ? 4u * (prv_cells(st->up.nx, st->up.ny) + 1u) : 0u;
    if (at < lines) {
        *item_bytes = LLOC_MAP_STORE_ROW_BYTES;
        return PRV_PART_LINES;
    }
    if (at < lines + starts) {
        *item_bytes = 4u;
        return PRV_PART_START;
    }
    *item_bytes = 2u;
    return at < st->up.stream_len ? PRV_PART_IDS : PRV_PART_END;
}

/* One complete item of part: checked, converted, staged. */
static lloc_status_t prv_item(lloc_map_store_t *st, uint8_t part)
{
    const uint32_t k = st->item;
    if (part == PRV_PART_LINES) {
        lloc_real_t row[LLOC_MAP_ROW_N];
        for (unsigned i = 0; i < LLOC_MAP_ROW_N; ++i) {
            row[i] = (lloc_real_t)lloc_le_get_f32(st->acc + (size_t)(4u * i));
        }
        lloc_segment_t seg;
        const lloc_status_t s = lloc_map_segment_from_row(row, &seg);
        if (s != LLOC_OK) {
            return prv_fail(st, s, LLOC_MAP_WHAT_LINE, k);
        }
        if (prv_stage(st, (const uint8_t *)&seg, (uint32_t)sizeof seg) != LLOC_OK) {
            return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, k);
        }
        st->item = k + 1u == st->up.n_lines ? 0u : k + 1u;
        return LLOC_OK;
    }
    if (part == PRV_PART_START) {
        const uint32_t v = lloc_le_get_u32(st->acc);
        const bool last = k == prv_cells(st->up.nx, st->up.ny);
        if ((k == 0u && v != 0u) || v < st->prev_start || v > st->up.n_ids || (last && v != st->up.n_ids)) {
            return prv_fail(st, LLOC_ERR_RANGE, LLOC_MAP_WHAT_START, k);
        }
        st->prev_start = v;
        if (prv_stage(st, (const uint8_t *)&v, 4u) != LLOC_OK) {  /* native u32, as the core reads it */
            return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, k);
        }
        st->item = last ? 0u : k + 1u;
        return LLOC_OK;
    }
    const uint16_t id = lloc_le_get_u16(st->acc);
    if (id >= st->up.n_lines) {
        return prv_fail(st, LLOC_ERR_RANGE, LLOC_MAP_WHAT_ID, k);
    }
    if (prv_stage(st, (const uint8_t *)&id, 2u) != LLOC_OK) {
        return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, k);
    }
    st->item = k + 1u;
    return LLOC_OK;
}

lloc_status_t lloc_map_store_data(lloc_map_store_t *st, uint32_t offset, const uint8_t *p, uint32_t n)
{
    if (st == NULL || (p == NULL && n > 0u)) {
        return LLOC_ERR_ARG;
    }
    st->bad_what = LLOC_MAP_WHAT_NONE;
    st->bad_item = 0u;
    if (st->state != LLOC_MAP_UP_DATA) {
        return LLOC_ERR_STATE;
    }
    if (offset > st->received) {
        st->bad_what = LLOC_MAP_WHAT_LENGTH;
        return LLOC_ERR_RANGE;  /* a gap: a chunk was lost; send again from st->received */
    }
    const uint32_t skip = st->received - offset;  /* a repeated chunk: what we have is skipped */
    if (skip >= n) {
        return LLOC_OK;
    }
    if (n - skip > st->up.stream_len - st->received) {
        return prv_fail(st, LLOC_ERR_RANGE, LLOC_MAP_WHAT_LENGTH, 0u);
    }
    for (uint32_t i = skip; i < n; ++i) {
        uint32_t item_bytes = 0u;
        const uint8_t part = prv_part(st, st->received, &item_bytes);
        st->acc[st->acc_n++] = p[i];
        st->crc = lloc_cfg_store_crc32(st->crc, &p[i], 1u);
        st->received++;
        if (st->acc_n == item_bytes) {
            st->acc_n = 0u;
            const lloc_status_t s = prv_item(st, part);
            if (s != LLOC_OK) {
                return s;
            }
        }
    }
    return LLOC_OK;
}

lloc_status_t lloc_map_store_commit(lloc_map_store_t *st)
{
    if (st == NULL || st->flash == NULL) {
        return LLOC_ERR_ARG;
    }
    st->bad_what = LLOC_MAP_WHAT_NONE;
    st->bad_item = 0u;
    if (st->state != LLOC_MAP_UP_DATA) {
        return LLOC_ERR_STATE;
    }
    if (st->received != st->up.stream_len) {
        st->bad_what = LLOC_MAP_WHAT_LENGTH;
        return LLOC_ERR_RANGE;  /* not all there yet: the upload stays open */
    }
    if (st->crc != st->up.stream_crc) {
        return prv_fail(st, LLOC_ERR_CRC, LLOC_MAP_WHAT_CRC, 0u);
    }
    const uint32_t pay = lloc_map_store_payload_len(st->up.n_lines, st->up.nx, st->up.ny, st->up.n_ids);
    if (st->fill > 0u) {
        const uint32_t padded = prv_padded(st->fill);
        (void)memset(st->stage + st->fill, 0xFF, padded - st->fill);  /* 0xFF = erased: programs nothing */
        if (prv_flush(st, padded) != LLOC_OK) {
            return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, 0u);
        }
    }
    uint8_t h[LLOC_MAP_STORE_HDR_LEN];
    (void)memset(h, 0xFF, sizeof h);
    lloc_le_put_u32(h + PRV_H_MAGIC, LLOC_MAP_STORE_MAGIC);
    lloc_le_put_u16(h + PRV_H_VERSION, (uint16_t)LLOC_MAP_STORE_VERSION);
    lloc_le_put_u16(h + PRV_H_HDRLEN, (uint16_t)LLOC_MAP_STORE_HDR_LEN);
    lloc_le_put_u32(h + PRV_H_SEQ, st->up.seq);
    lloc_le_put_u16(h + PRV_H_NLINES, st->up.n_lines);
    lloc_le_put_u16(h + PRV_H_SEGSIZE, (uint16_t)sizeof(lloc_segment_t));
    lloc_le_put_u16(h + PRV_H_NX, st->up.nx);
    lloc_le_put_u16(h + PRV_H_NY, st->up.ny);
    lloc_le_put_u32(h + PRV_H_NIDS, st->up.n_ids);
    lloc_le_put_f32(h + PRV_H_X0, st->up.x0_m);
    lloc_le_put_f32(h + PRV_H_Y0, st->up.y0_m);
    lloc_le_put_f32(h + PRV_H_CELL, st->up.cell_m);
    lloc_le_put_u32(h + PRV_H_PAYLEN, pay);
    /* the CRC of the payload as staged: a write the flash did not keep fails the read-back check */
    lloc_le_put_u32(h + PRV_H_PAYCRC, st->pcrc);
    lloc_le_put_u32(h + PRV_H_STRCRC, st->up.stream_crc);
    lloc_le_put_u32(h + PRV_H_STRLEN, st->up.stream_len);
    lloc_le_put_u32(h + PRV_H_HDRCRC, lloc_cfg_store_crc32(0u, h, PRV_H_HDRCRC));
    lloc_le_put_u32(h + PRV_H_COMMIT, LLOC_MAP_STORE_COMMIT);
    const lloc_map_flash_t *f = st->flash;
    if (f->write(f->ctx, st->bank, 0u, h, PRV_H_COMMIT) != LLOC_OK ||
        f->write(f->ctx, st->bank, PRV_H_COMMIT, h + PRV_H_COMMIT, LLOC_MAP_STORE_HDR_LEN - PRV_H_COMMIT) != LLOC_OK) {
        return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, 0u);
    }
    /* read back before switching; and every line must be one the map takes */
    lloc_map_store_info_t back;
    lloc_map_grid_t grid;
    bool hdr = false;
    if (prv_check_bank(st, st->bank, &back, &grid, &hdr) != LLOC_OK || back.seq != st->up.seq ||
        back.stream_crc != st->up.stream_crc) {
        return prv_fail(st, LLOC_ERR_IO, LLOC_MAP_WHAT_FLASH, 0u);
    }
    st->active = st->bank;
    st->seq = back.seq;
    st->cur = back;
    st->grid = grid;
    st->bank_status[st->bank] = LLOC_OK;
    st->state = LLOC_MAP_UP_IDLE;
    return LLOC_OK;
}

void lloc_map_store_abort(lloc_map_store_t *st)
{
    if (st != NULL) {
        st->state = LLOC_MAP_UP_IDLE;
    }
}
