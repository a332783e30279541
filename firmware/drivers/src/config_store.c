/* Two-bank, power-loss-safe configuration storage (see config_store.h and docs/config.md). */
#include "lineloc/config_store.h"

#include <string.h>

#include "lineloc/f32i.h"
#include "lineloc/le_bytes.h"
#include "lineloc/params.h"

#define PRV_CHUNK 32u  /* staging buffer for writes and CRC reads; a multiple of the write alignment */
_Static_assert(PRV_CHUNK % LLOC_CFG_STORE_WRITE_ALIGN == 0u, "chunk must keep writes aligned");
_Static_assert(LLOC_CFG_STORE_HDR_LEN % LLOC_CFG_STORE_WRITE_ALIGN == 0u, "header must keep the body aligned");

/* header field offsets */
#define PRV_H_MAGIC   0u
#define PRV_H_VERSION 4u
#define PRV_H_HDRLEN  6u
#define PRV_H_SEQ     8u
#define PRV_H_BODYLEN 12u
#define PRV_H_BODYCRC 16u
#define PRV_H_HDRCRC  20u
#define PRV_H_COMMIT  24u  /* the commit word and its 4 padding bytes are the last write */

/* ---- little helpers ---------------------------------------------------------------------- */

uint32_t lloc_cfg_store_crc32(uint32_t crc, const uint8_t *data, size_t n)
{
    /* bitwise: a few hundred bytes per save/load does not justify a 1 KiB table in flash */
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) {
        crc ^= data[i];
        for (unsigned b = 0; b < 8u; ++b) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return ~crc;
}

bool lloc_cfg_store_seq_newer(uint32_t a, uint32_t b)
{
    /* serial-number arithmetic (RFC 1982): 0 is newer than 0xFFFFFFFF */
    const uint32_t d = a - b;
    return d != 0u && d < 0x80000000u;
}

/* Bytes of a value of this type on flash (REAL: the build's native width). */
static uint8_t prv_value_len(uint8_t type)
{
    switch (type) {
    case LLOC_PARAM_REAL: return (uint8_t)sizeof(lloc_real_t);
    case LLOC_PARAM_U8:
    case LLOC_PARAM_I8: return 1u;
    default: return 4u;
    }
}

/* The row's field as an unsigned integer of its size (1, 2, 4 or 8 bytes): its bits. A record's
 * value is these bits, little-endian, in prv_value_len(type) bytes (a U32 row over a uint16_t
 * field zero-extended; an I8 field its byte; a REAL its binary32 or binary64 bits). */
static uint64_t prv_field_bits(const lloc_config_t *c, const lloc_param_desc_t *d)
{
    const unsigned char *p = (const unsigned char *)c + d->offset;
    switch (d->size_log2) {
    case 0u: return *p;
    case 1u: { uint16_t x; (void)memcpy(&x, p, sizeof x); return x; }
    case 2u: { uint32_t x; (void)memcpy(&x, p, sizeof x); return x; }
    default: { uint64_t x; (void)memcpy(&x, p, sizeof x); return x; }
    }
}

/* Decode a value of a known type; LLOC_ERR_FORMAT when the length does not fit the type. */
static lloc_status_t prv_decode_value(uint8_t type, const uint8_t *in, uint8_t len, lloc_param_value_t *v)
{
    v->type = type;
    if (type == LLOC_PARAM_REAL) {
        /* either width is accepted, so images move between the float and double builds */
        if (len == 4u) {
            v->v.r = (lloc_real_t)lloc_le_get_f32(in);
        } else if (len == 8u) {
            const uint64_t bits = (uint64_t)lloc_le_get_u32(in) | ((uint64_t)lloc_le_get_u32(in + 4) << 32);
            v->v.r = lloc_rop_from_f64_bits(bits);
        } else {
            return LLOC_ERR_FORMAT;
        }
        return LLOC_OK;
    }
    if ((type != LLOC_PARAM_U8 && type != LLOC_PARAM_I8 && type != LLOC_PARAM_U32) || len != prv_value_len(type)) {
        return LLOC_ERR_FORMAT;
    }
    if (type == LLOC_PARAM_U32) {
        v->v.u32 = lloc_le_get_u32(in);
    } else if (type == LLOC_PARAM_U8) {
        v->v.u32 = in[0];
    } else {
        v->v.i32 = (int8_t)in[0];  /* NOLINT(bugprone-signed-char-misuse,cert-str34-c): sign extension is the point */
    }
    return LLOC_OK;
}

uint32_t lloc_cfg_store_body_len(void)
{
    uint32_t n = 0;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        n += LLOC_CFG_STORE_REC_HDR + prv_value_len(lloc_params_at(i)->type);
    }
    return n;
}

/* ---- checking one bank --------------------------------------------------------------------- */

typedef struct {
    uint32_t seq;
    bool header_ok;      /* the header is complete and intact (its seq is meaningful) */
    uint16_t n_records;
    uint16_t n_unknown;
    uint16_t n_missing;
} prv_bank_t;

static lloc_status_t prv_read(const lloc_cfg_flash_t *f, uint8_t bank, uint32_t off, uint8_t *dst, uint32_t n)
{
    return f->read(f->ctx, bank, off, dst, n) == LLOC_OK ? LLOC_OK : LLOC_ERR_IO;
}

/* committed: the commit word must read LLOC_CFG_STORE_COMMIT (a load; a save after its commit);
 * false: it is not looked at (a save's check of the bank before it writes the commit word). */
static lloc_status_t prv_check_header(const lloc_cfg_flash_t *f, uint8_t bank, bool committed, uint32_t *body_len,
                                      uint32_t *body_crc, prv_bank_t *out)
{
    uint8_t h[LLOC_CFG_STORE_HDR_LEN];
    if (prv_read(f, bank, 0u, h, sizeof h) != LLOC_OK) {
        return LLOC_ERR_IO;
    }
    if (lloc_le_get_u32(h + PRV_H_MAGIC) != LLOC_CFG_STORE_MAGIC || lloc_le_get_u16(h + PRV_H_VERSION) != LLOC_CFG_STORE_VERSION ||
        lloc_le_get_u16(h + PRV_H_HDRLEN) != LLOC_CFG_STORE_HDR_LEN ||
        (committed && lloc_le_get_u32(h + PRV_H_COMMIT) != LLOC_CFG_STORE_COMMIT)) {
        return LLOC_ERR_FORMAT;  /* blank, foreign, or a save that never reached its commit */
    }
    if (lloc_cfg_store_crc32(0u, h, PRV_H_HDRCRC) != lloc_le_get_u32(h + PRV_H_HDRCRC)) {
        return LLOC_ERR_CRC;
    }
    *body_len = lloc_le_get_u32(h + PRV_H_BODYLEN);
    *body_crc = lloc_le_get_u32(h + PRV_H_BODYCRC);
    if (*body_len > f->bank_size - LLOC_CFG_STORE_HDR_LEN) {
        return LLOC_ERR_FORMAT;
    }
    out->seq = lloc_le_get_u32(h + PRV_H_SEQ);
    out->header_ok = true;
    return LLOC_OK;
}

/* Validate a bank completely and decode it into *cfg (which is garbage unless LLOC_OK); committed
 * as prv_check_header's. */
static lloc_status_t prv_check_bank(const lloc_cfg_flash_t *f, uint8_t bank, bool committed, lloc_config_t *cfg,
                                    prv_bank_t *out)
{
    (void)memset(out, 0, sizeof *out);
    uint32_t body_len = 0;
    uint32_t body_crc = 0;
    lloc_status_t st = prv_check_header(f, bank, committed, &body_len, &body_crc, out);
    if (st != LLOC_OK) {
        return st;
    }

    /* pass 1: the body CRC, before trusting a single record */
    uint8_t buf[PRV_CHUNK];
    uint32_t crc = 0;
    for (uint32_t off = 0; off < body_len; off += PRV_CHUNK) {
        const uint32_t n = (body_len - off < PRV_CHUNK) ? body_len - off : PRV_CHUNK;
        if (prv_read(f, bank, LLOC_CFG_STORE_HDR_LEN + off, buf, n) != LLOC_OK) {
            return LLOC_ERR_IO;
        }
        crc = lloc_cfg_store_crc32(crc, buf, n);
    }
    if (crc != body_crc) {
        return LLOC_ERR_CRC;
    }

    /* pass 2: records onto the defaults, so parameters the image lacks keep their defaults */
    uint8_t seen[LLOC_PARAMS_CAPACITY / 8u];
    (void)memset(seen, 0, sizeof seen);
    const lloc_param_desc_t *first = lloc_params_at(0);
    lloc_params_reset(cfg);
    uint32_t off = 0;
    while (off < body_len) {
        /* the record's header and at most 8 value bytes in one read (all inside the body) */
        uint8_t rh[LLOC_CFG_STORE_REC_HDR + 8u];
        if (body_len - off < LLOC_CFG_STORE_REC_HDR) {
            return LLOC_ERR_FORMAT;
        }
        const uint32_t avail = body_len - off;
        if (prv_read(f, bank, LLOC_CFG_STORE_HDR_LEN + off, rh, avail < sizeof rh ? avail : (uint32_t)sizeof rh) !=
            LLOC_OK) {
            return LLOC_ERR_IO;
        }
        const uint16_t id = lloc_le_get_u16(rh);
        const uint8_t type = rh[2];
        const uint8_t len = rh[3];
        off += LLOC_CFG_STORE_REC_HDR;
        if (body_len - off < len) {
            return LLOC_ERR_FORMAT;
        }
        const lloc_param_desc_t *d = lloc_params_by_id(id);
        if (d == NULL) {
            /* written by newer firmware (or a retired id): skip, count */
            off += len;
            if (out->n_unknown < UINT16_MAX) {
                ++out->n_unknown;
            }
            continue;
        }
        const size_t ix = (size_t)(d - first);
        if (type != d->type || len > 8u || (seen[ix / 8u] & (1u << (ix % 8u))) != 0u) {
            return LLOC_ERR_FORMAT;  /* ids never change type; a duplicate means a broken writer */
        }
        off += len;
        lloc_param_value_t v;
        st = prv_decode_value(type, rh + LLOC_CFG_STORE_REC_HDR, len, &v);  /* len <= 8: read above */
        if (st != LLOC_OK) {
            return st;
        }
        if (lloc_params_check(d, &v) != LLOC_OK) {
            return LLOC_ERR_RANGE;
        }
        lloc_params_poke(cfg, d, &v);
        seen[ix / 8u] = (uint8_t)(seen[ix / 8u] | (1u << (ix % 8u)));
        ++out->n_records;
    }
    out->n_missing = (uint16_t)(lloc_params_count() - out->n_records);
    return lloc_config_validate(cfg, NULL) == LLOC_OK ? LLOC_OK : LLOC_ERR_RANGE;
}

/* ---- public -------------------------------------------------------------------------------- */

lloc_status_t lloc_cfg_store_init(lloc_cfg_store_t *st, const lloc_cfg_flash_t *flash)
{
    if (st == NULL || flash == NULL || flash->erase == NULL || flash->write == NULL || flash->read == NULL ||
        flash->bank_size < 64u || flash->bank_size % LLOC_CFG_STORE_WRITE_ALIGN != 0u) {
        return LLOC_ERR_ARG;
    }
    st->flash = flash;
    st->active_bank = LLOC_CFG_BANK_NONE;
    st->seq = 0u;
    st->loaded = false;
    return LLOC_OK;
}

lloc_status_t lloc_cfg_store_load(lloc_cfg_store_t *st, lloc_config_t *cfg, lloc_cfg_load_info_t *info)
{
    if (st == NULL || st->flash == NULL || cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_cfg_load_info_t inf;
    (void)memset(&inf, 0, sizeof inf);
    inf.bank = LLOC_CFG_BANK_NONE;

    prv_bank_t b[2];
    lloc_config_t cand[2];
    bool any_header = false;
    uint32_t newest_seen = 0u;
    for (uint8_t i = 0; i < 2u; ++i) {
        inf.bank_status[i] = prv_check_bank(st->flash, i, true, &cand[i], &b[i]);
        if (b[i].header_ok && (!any_header || lloc_cfg_store_seq_newer(b[i].seq, newest_seen))) {
            newest_seen = b[i].seq;
            any_header = true;
        }
    }
    uint8_t pick = LLOC_CFG_BANK_NONE;
    if (inf.bank_status[0] == LLOC_OK && inf.bank_status[1] == LLOC_OK) {
        pick = lloc_cfg_store_seq_newer(b[1].seq, b[0].seq) ? 1u : 0u;  /* equal: bank 0 */
    } else if (inf.bank_status[0] == LLOC_OK) {
        pick = 0u;
    } else if (inf.bank_status[1] == LLOC_OK) {
        pick = 1u;
    }

    if (pick == LLOC_CFG_BANK_NONE) {
        lloc_params_reset(cfg);
        inf.source = LLOC_CFG_SRC_DEFAULTS;
    } else {
        *cfg = cand[pick];
        inf.source = LLOC_CFG_SRC_FLASH;
        inf.bank = pick;
        inf.seq = b[pick].seq;
        inf.n_records = b[pick].n_records;
        inf.n_unknown = b[pick].n_unknown;
        inf.n_missing = b[pick].n_missing;
    }
    st->active_bank = pick;
    /* the next save must outrank every intact header, even one whose contents were refused, so
     * that a refused-but-newer image can never win over what we write next */
    st->seq = any_header ? newest_seen : 0u;
    st->loaded = true;
    if (info != NULL) {
        *info = inf;
    }
    return LLOC_OK;
}

/* Body writer: records are staged in PRV_CHUNK bytes so that every write is aligned. */
typedef struct {
    const lloc_cfg_flash_t *f;
    uint8_t bank;
    uint32_t off;        /* body bytes already handed to the flash */
    uint32_t crc;
    uint32_t fill;
    lloc_status_t st;
    uint8_t buf[PRV_CHUNK];
} prv_writer_t;

static void prv_flush(prv_writer_t *w, uint32_t n)
{
    if (w->st == LLOC_OK && n > 0u &&
        w->f->write(w->f->ctx, w->bank, LLOC_CFG_STORE_HDR_LEN + w->off, w->buf, n) != LLOC_OK) {
        w->st = LLOC_ERR_IO;
    }
    w->off += n;
    w->fill = 0;
}

static void prv_put(prv_writer_t *w, const uint8_t *p, uint32_t n)
{
    w->crc = lloc_cfg_store_crc32(w->crc, p, n);
    for (uint32_t i = 0; i < n; ++i) {
        w->buf[w->fill++] = p[i];
        if (w->fill == PRV_CHUNK) {
            prv_flush(w, PRV_CHUNK);
        }
    }
}

lloc_status_t lloc_cfg_store_save(lloc_cfg_store_t *st, const lloc_config_t *cfg, const char **bad_field)
{
    if (bad_field != NULL) {
        *bad_field = NULL;
    }
    if (st == NULL || st->flash == NULL || cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!st->loaded) {
        return LLOC_ERR_STATE;  /* without a load we do not know which bank must be kept */
    }
    if (lloc_config_validate(cfg, bad_field) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    const lloc_cfg_flash_t *f = st->flash;
    const uint32_t body_len = lloc_cfg_store_body_len();
    if (body_len > f->bank_size - LLOC_CFG_STORE_HDR_LEN) {
        return LLOC_ERR_FULL;
    }
    const uint8_t bank = (st->active_bank == 0u) ? 1u : 0u;  /* never the active bank */
    const uint32_t seq = st->seq + 1u;                        /* wraps 0xFFFFFFFF -> 0 */

    if (f->erase(f->ctx, bank) != LLOC_OK) {
        return LLOC_ERR_IO;
    }
    prv_writer_t w;
    (void)memset(&w, 0, sizeof w);
    w.f = f;
    w.bank = bank;
    w.st = LLOC_OK;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        uint8_t rec[LLOC_CFG_STORE_REC_HDR + 8u];
        const uint8_t len = prv_value_len(d->type);
        const uint64_t bits = prv_field_bits(cfg, d);
        lloc_le_put_u16(rec, (uint16_t)d->id);
        rec[2] = (uint8_t)d->type;
        rec[3] = len;
        lloc_le_put_u32(rec + LLOC_CFG_STORE_REC_HDR, (uint32_t)bits);
        lloc_le_put_u32(rec + LLOC_CFG_STORE_REC_HDR + 4u, (uint32_t)(bits >> 32));  /* beyond len: not sent */
        prv_put(&w, rec, LLOC_CFG_STORE_REC_HDR + (uint32_t)len);
    }
    if (w.fill > 0u) {
        const uint32_t padded = (w.fill + LLOC_CFG_STORE_WRITE_ALIGN - 1u) / LLOC_CFG_STORE_WRITE_ALIGN *
                                LLOC_CFG_STORE_WRITE_ALIGN;
        (void)memset(w.buf + w.fill, 0xFF, padded - w.fill);  /* 0xFF = erased: programs nothing */
        prv_flush(&w, padded);
    }
    if (w.st != LLOC_OK) {
        return w.st;
    }

    uint8_t h[LLOC_CFG_STORE_HDR_LEN];
    (void)memset(h, 0xFF, sizeof h);
    lloc_le_put_u32(h + PRV_H_MAGIC, LLOC_CFG_STORE_MAGIC);
    lloc_le_put_u16(h + PRV_H_VERSION, (uint16_t)LLOC_CFG_STORE_VERSION);
    lloc_le_put_u16(h + PRV_H_HDRLEN, (uint16_t)LLOC_CFG_STORE_HDR_LEN);
    lloc_le_put_u32(h + PRV_H_SEQ, seq);
    lloc_le_put_u32(h + PRV_H_BODYLEN, body_len);
    lloc_le_put_u32(h + PRV_H_BODYCRC, w.crc);
    lloc_le_put_u32(h + PRV_H_HDRCRC, lloc_cfg_store_crc32(0u, h, PRV_H_HDRCRC));
    lloc_le_put_u32(h + PRV_H_COMMIT, LLOC_CFG_STORE_COMMIT);
    /* the header without the commit word */
    if (f->write(f->ctx, bank, 0u, h, PRV_H_COMMIT) != LLOC_OK) {
        return LLOC_ERR_IO;
    }

    /* read back before committing: a bank that does not verify is never committed, so a start
     * after a refused save loads what was active before it (docs/config.md, "Save") */
    lloc_config_t back;
    prv_bank_t info;
    if (prv_check_bank(f, bank, false, &back, &info) != LLOC_OK || info.seq != seq) {
        return LLOC_ERR_IO;
    }
    /* every field bit-identical (a REAL by its bits: the store must not round anything); the
     * field's bits are its value for every type, so this is the value comparison */
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        if (prv_field_bits(cfg, d) != prv_field_bits(&back, d)) {
            return LLOC_ERR_IO;
        }
    }

    /* the commit word last makes the bank valid; then its header once more, commit word included
     * (a commit word that does not read back leaves the bank uncommitted: the error is true) */
    uint32_t len_back = 0;
    uint32_t crc_back = 0;
    if (f->write(f->ctx, bank, PRV_H_COMMIT, h + PRV_H_COMMIT, LLOC_CFG_STORE_HDR_LEN - PRV_H_COMMIT) != LLOC_OK ||
        prv_check_header(f, bank, true, &len_back, &crc_back, &info) != LLOC_OK || info.seq != seq ||
        len_back != body_len || crc_back != w.crc) {
        return LLOC_ERR_IO;
    }
    st->active_bank = bank;
    st->seq = seq;
    return LLOC_OK;
}
