/* Hostlink: CRC and COBS against independent known values, every shared vector in
 * tests/vectors/hostlink/ (decode, fields, re-pack, re-encode), truncation at every byte, a bad
 * byte at every position, garbage between frames, every split point of a stream, oversize
 * frames, zero bytes in payloads, seq wrap and lost-frame counting, pack argument checks.
 * Runs from the repository root (vector files are opened by relative path). */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/hostlink.h"

#define FRAMES_FILE "tests/vectors/hostlink/frames.txt"
#define STREAMS_FILE "tests/vectors/hostlink/streams.txt"
#define MIN_FRAME_VECTORS 30u   /* the file holds 33; fewer means it was truncated */
#define MIN_STREAM_VECTORS 16u
#define LINE_MAX_CHARS 8192

/* ------------------------------------------------------------------------------------------ */
/* Vector files                                                                                */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    char name[64];
    char value[2 * LLOC_HL_MAP_DATA_MAX + 8]; /* the longest: a full MAP_REQ DATA as data_hex */
} vfield_t;

typedef struct {
    char name[64];
    uint8_t type;
    uint16_t seq;
    uint8_t payload[LLOC_HOSTLINK_MAX_PAYLOAD];
    size_t payload_len;
    uint8_t wire[LLOC_HOSTLINK_MAX_ENCODED + 1600];
    size_t wire_len;
    vfield_t *fields;
    size_t n_fields;
    /* streams.txt only */
    char expect_names[16][32];
    uint32_t expect_values[16];
    size_t n_expect;
    char frames_line[256];
} vec_t;

typedef struct {
    vec_t *v;
    size_t n;
} vecs_t;

static size_t prv_hex(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (s[0] != '\0' && s[1] != '\0' && s[0] != '\n') {
        unsigned int b = 0;
        assert_int_equal(sscanf(s, "%2x", &b), 1);
        assert_true(n < cap);
        out[n++] = (uint8_t)b;
        s += 2;
    }
    return n;
}

static void prv_copy(char *dst, size_t cap, const char *src)
{
    const size_t n = strlen(src);
    assert_true(n < cap);
    memcpy(dst, src, n + 1);
}

static void prv_load(const char *path, vecs_t *vs)
{
    FILE *fp = fopen(path, "r");
    if (fp == NULL) {
        fail_msg("cannot open %s (run the test from the repository root)", path);
    }
    static char line[LINE_MAX_CHARS];
    vs->v = NULL;
    vs->n = 0;
    vec_t *cur = NULL;
    while (fgets(line, sizeof line, fp) != NULL) {
        assert_non_null(strchr(line, '\n')); /* no line longer than the buffer */
        line[strcspn(line, "\n")] = '\0';
        if (line[0] == '#' || line[0] == '\0') {
            continue;
        }
        char key[32] = {0};
        char rest[LINE_MAX_CHARS] = {0};
        const int k = sscanf(line, "%31s %8191[^\n]", key, rest);
        assert_true(k >= 1);
        if (strcmp(key, "frame") == 0 || strcmp(key, "stream") == 0) {
            vs->v = realloc(vs->v, (vs->n + 1) * sizeof *vs->v);
            assert_non_null(vs->v);
            cur = &vs->v[vs->n++];
            memset(cur, 0, sizeof *cur);
            prv_copy(cur->name, sizeof cur->name, rest);
        } else if (cur == NULL) {
            fail_msg("%s: '%s' outside a block", path, key);
        } else if (strcmp(key, "type") == 0) {
            cur->type = (uint8_t)strtoul(rest, NULL, 0);
        } else if (strcmp(key, "seq") == 0) {
            cur->seq = (uint16_t)strtoul(rest, NULL, 10);
        } else if (strcmp(key, "payload") == 0) {
            cur->payload_len = prv_hex(rest, cur->payload, sizeof cur->payload);
        } else if (strcmp(key, "wire") == 0) {
            cur->wire_len = prv_hex(rest, cur->wire, sizeof cur->wire);
        } else if (strcmp(key, "field") == 0) {
            cur->fields = realloc(cur->fields, (cur->n_fields + 1) * sizeof *cur->fields);
            assert_non_null(cur->fields);
            vfield_t *f = &cur->fields[cur->n_fields++];
            memset(f, 0, sizeof *f);
            assert_int_equal(sscanf(rest, "%63s %1927s", f->name, f->value), 2);
        } else if (strcmp(key, "expect") == 0) {
            assert_true(cur->n_expect < 16);
            assert_int_equal(sscanf(rest, "%31s %u", cur->expect_names[cur->n_expect],
                                    &cur->expect_values[cur->n_expect]), 2);
            ++cur->n_expect;
        } else if (strcmp(key, "frames") == 0) {
            prv_copy(cur->frames_line, sizeof cur->frames_line, rest);
        } else if (strcmp(key, "end") == 0) {
            cur = NULL;
        } else {
            fail_msg("%s: unknown key '%s'", path, key);
        }
    }
    fclose(fp);
}

static void prv_free(vecs_t *vs)
{
    for (size_t i = 0; i < vs->n; ++i) {
        free(vs->v[i].fields);
    }
    free(vs->v);
}

/* ------------------------------------------------------------------------------------------ */
/* Flattening a decoded message into (name, value) pairs, named as in the vector README         */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    char name[64];
    double v;
    char s[2 * LLOC_HL_MAP_DATA_MAX + 1];  /* hex of a log text or of MAP_REQ data */
    bool is_str;
} flat_t;

typedef struct {
    flat_t f[700];
    size_t n;
} flats_t;

static void prv_add(flats_t *l, double v, const char *fmt, ...)
{
    assert_true(l->n < sizeof l->f / sizeof l->f[0]);
    flat_t *f = &l->f[l->n++];
    memset(f, 0, sizeof *f);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(f->name, sizeof f->name, fmt, ap);
    va_end(ap);
    f->v = v;
}

static void prv_value(flats_t *l, const lloc_hl_value_t *v)
{
    prv_add(l, v->vtype, "vtype");
}

static void prv_value_val(flats_t *l, const lloc_hl_value_t *v)
{
    prv_add(l, v->vtype == LLOC_HL_VT_F32 ? (double)v->f32 : (double)v->i32, "value");
}

static void prv_flatten(const lloc_hl_msg_t *m, flats_t *l)
{
    l->n = 0;
    switch (m->type) {
    case LLOC_HL_LOG: {
        prv_add(l, m->u.log.t_us, "t_us");
        prv_add(l, m->u.log.level, "level");
        prv_add(l, m->u.log.n, "n");
        prv_add(l, 0, "text_hex");
        flat_t *f = &l->f[l->n - 1];
        f->is_str = true;
        for (size_t i = 0; i < m->u.log.n; ++i) {
            snprintf(f->s + 2 * i, 3, "%02x", (unsigned)(uint8_t)m->u.log.text[i]);
        }
        break;
    }
    case LLOC_HL_STATUS:
        prv_add(l, m->u.status.t_us, "t_us");
        prv_add(l, m->u.status.n, "n");
        for (size_t i = 0; i < m->u.status.n; ++i) {
            prv_add(l, m->u.status.c[i].id, "id[%zu]", i);
            prv_add(l, m->u.status.c[i].value, "value[%zu]", i);
        }
        break;
    case LLOC_HL_SCAN: {
        const lloc_hl_scan_t *s = &m->u.scan;
        prv_add(l, s->t_us, "t_us");
        prv_add(l, s->scan_id, "scan_id");
        prv_add(l, s->n_beams, "n_beams");
        prv_add(l, s->first_beam, "first_beam");
        prv_add(l, s->count, "count");
        prv_add(l, s->start_angle_rad, "start_angle_rad");
        prv_add(l, s->increment_rad, "increment_rad");
        for (size_t i = 0; i < s->count; ++i) {
            prv_add(l, s->range_mm[i], "range_mm[%zu]", i);
        }
        for (size_t i = 0; i < s->count; ++i) {
            prv_add(l, s->status[i], "status[%zu]", i);
        }
        break;
    }
    case LLOC_HL_TICKS:
        prv_add(l, m->u.ticks.t_us, "t_us");
        prv_add(l, m->u.ticks.left_raw, "left_raw");
        prv_add(l, m->u.ticks.right_raw, "right_raw");
        break;
    case LLOC_HL_HEADING:
        prv_add(l, m->u.heading.t_us, "t_us");
        prv_add(l, m->u.heading.heading_rad, "heading_rad");
        prv_add(l, m->u.heading.var_rad2, "var_rad2");
        prv_add(l, m->u.heading.counter, "counter");
        break;
    case LLOC_HL_POSE: {
        const lloc_hl_pose_t *p = &m->u.pose;
        prv_add(l, p->t_us, "t_us");
        prv_add(l, p->x_m, "x_m");
        prv_add(l, p->y_m, "y_m");
        prv_add(l, p->theta_rad, "theta_rad");
        prv_add(l, p->p_xx_m2, "p_xx_m2");
        prv_add(l, p->p_xy_m2, "p_xy_m2");
        prv_add(l, p->p_xt_m_rad, "p_xt_m_rad");
        prv_add(l, p->p_yy_m2, "p_yy_m2");
        prv_add(l, p->p_yt_m_rad, "p_yt_m_rad");
        prv_add(l, p->p_tt_rad2, "p_tt_rad2");
        break;
    }
    case LLOC_HL_SEGMENTS:
        prv_add(l, m->u.segments.t_us, "t_us");
        prv_add(l, m->u.segments.n, "n");
        for (size_t i = 0; i < m->u.segments.n; ++i) {
            const lloc_hl_segment_t *s = &m->u.segments.s[i];
            prv_add(l, s->x1_m, "s[%zu].x1_m", i);
            prv_add(l, s->y1_m, "s[%zu].y1_m", i);
            prv_add(l, s->x2_m, "s[%zu].x2_m", i);
            prv_add(l, s->y2_m, "s[%zu].y2_m", i);
            prv_add(l, s->psi_rad, "s[%zu].psi_rad", i);
            prv_add(l, s->rho_m, "s[%zu].rho_m", i);
            prv_add(l, s->cov_pp_rad2, "s[%zu].cov_pp_rad2", i);
            prv_add(l, s->cov_pr_rad_m, "s[%zu].cov_pr_rad_m", i);
            prv_add(l, s->cov_rr_m2, "s[%zu].cov_rr_m2", i);
            prv_add(l, s->n_points, "s[%zu].n_points", i);
            prv_add(l, s->first_beam, "s[%zu].first_beam", i);
            prv_add(l, s->last_beam, "s[%zu].last_beam", i);
        }
        break;
    case LLOC_HL_PAIRS:
        prv_add(l, m->u.pairs.t_us, "t_us");
        prv_add(l, m->u.pairs.n, "n");
        for (size_t i = 0; i < m->u.pairs.n; ++i) {
            const lloc_hl_pair_t *q = &m->u.pairs.p[i];
            prv_add(l, q->local_idx, "p[%zu].local_idx", i);
            prv_add(l, q->map_idx, "p[%zu].map_idx", i);
            prv_add(l, q->flags, "p[%zu].flags", i);
            prv_add(l, q->d_psi_rad, "p[%zu].d_psi_rad", i);
            prv_add(l, q->d_rho_m, "p[%zu].d_rho_m", i);
            prv_add(l, q->overlap_m, "p[%zu].overlap_m", i);
            prv_add(l, q->mahal2, "p[%zu].mahal2", i);
        }
        break;
    case LLOC_HL_UPDATE: {
        const lloc_hl_update_t *u = &m->u.update;
        prv_add(l, u->t_us, "t_us");
        prv_add(l, u->kind, "kind");
        prv_add(l, u->dim, "dim");
        prv_add(l, u->result, "result");
        prv_add(l, u->innov[0], "innov[0]");
        prv_add(l, u->innov[1], "innov[1]");
        prv_add(l, u->s_aa, "s_aa");
        prv_add(l, u->s_ab, "s_ab");
        prv_add(l, u->s_bb, "s_bb");
        prv_add(l, u->nis, "nis");
        prv_add(l, u->test_ratio, "test_ratio");
        break;
    }
    case LLOC_HL_PARAM_REQ:
        prv_add(l, m->u.param_req.op, "op");
        prv_value(l, &m->u.param_req.value);
        prv_add(l, m->u.param_req.param_id, "param_id");
        prv_value_val(l, &m->u.param_req.value);
        break;
    case LLOC_HL_PARAM_RESP:
        prv_add(l, m->u.param_resp.req_seq, "req_seq");
        prv_add(l, m->u.param_resp.op, "op");
        prv_value(l, &m->u.param_resp.value);
        prv_add(l, m->u.param_resp.param_id, "param_id");
        prv_value_val(l, &m->u.param_resp.value);
        prv_add(l, m->u.param_resp.result, "result");
        break;
    case LLOC_HL_INTEG: {
        const lloc_hl_integ_t *g = &m->u.integ;
        prv_add(l, g->t_us, "t_us");
        prv_add(l, g->flags, "flags");
        prv_add(l, g->state, "state");
        prv_add(l, g->reasons, "reasons");
        prv_add(l, g->reloc_status, "reloc_status");
        prv_add(l, g->reloc_reason, "reloc_reason");
        prv_add(l, g->n_hyp, "n_hyp");
        prv_add(l, g->bad_ms, "bad_ms");
        prv_add(l, g->explained_share, "explained_share");
        prv_add(l, g->nis_mean, "nis_mean");
        prv_add(l, g->best_score, "best_score");
        prv_add(l, g->second_score, "second_score");
        prv_add(l, g->best_x_m, "best_x_m");
        prv_add(l, g->best_y_m, "best_y_m");
        prv_add(l, g->best_theta_rad, "best_theta_rad");
        prv_add(l, g->reloc_ops, "reloc_ops");
        prv_add(l, g->lost, "lost");
        prv_add(l, g->degraded, "degraded");
        prv_add(l, g->reloc_found, "reloc_found");
        prv_add(l, g->reloc_refused, "reloc_refused");
        prv_add(l, g->poses_set, "poses_set");
        break;
    }
    case LLOC_HL_CMD:
        prv_add(l, m->u.cmd.cmd, "cmd");
        for (size_t i = 0; i < LLOC_HL_CMD_NARGS; ++i) {
            prv_add(l, m->u.cmd.arg[i], "arg[%zu]", i);
        }
        break;
    case LLOC_HL_CMD_RESP:
        prv_add(l, m->u.cmd_resp.req_seq, "req_seq");
        prv_add(l, m->u.cmd_resp.cmd, "cmd");
        prv_add(l, m->u.cmd_resp.detail, "detail");
        prv_add(l, m->u.cmd_resp.result, "result");
        prv_add(l, m->u.cmd_resp.state, "state");
        prv_add(l, m->u.cmd_resp.reloc_status, "reloc_status");
        break;
    case LLOC_HL_MAP_REQ: {
        const lloc_hl_map_req_t *q = &m->u.map_req;
        prv_add(l, q->op, "op");
        if (q->op == LLOC_HL_MAP_BEGIN) {
            prv_add(l, q->n_lines, "n_lines");
            prv_add(l, q->nx, "nx");
            prv_add(l, q->ny, "ny");
            prv_add(l, q->n_ids, "n_ids");
            prv_add(l, q->x0_m, "x0_m");
            prv_add(l, q->y0_m, "y0_m");
            prv_add(l, q->cell_m, "cell_m");
            prv_add(l, q->stream_crc, "stream_crc");
        } else if (q->op == LLOC_HL_MAP_DATA) {
            prv_add(l, q->offset, "offset");
            prv_add(l, q->n, "n");
            prv_add(l, 0, "data_hex");
            flat_t *f = &l->f[l->n - 1];
            f->is_str = true;
            for (size_t i = 0; i < q->n; ++i) {
                snprintf(f->s + 2 * i, 3, "%02x", (unsigned)q->data[i]);
            }
        }
        break;
    }
    case LLOC_HL_MAP_RESP: {
        const lloc_hl_map_resp_t *q = &m->u.map_resp;
        prv_add(l, q->req_seq, "req_seq");
        prv_add(l, q->op, "op");
        prv_add(l, q->source, "source");
        prv_add(l, q->result, "result");
        prv_add(l, q->what, "what");
        prv_add(l, q->bank, "bank");
        prv_add(l, q->n_lines, "n_lines");
        prv_add(l, q->capacity, "capacity");
        prv_add(l, q->item, "item");
        prv_add(l, q->seq, "seq");
        prv_add(l, q->received, "received");
        prv_add(l, q->crc, "crc");
        prv_add(l, q->bank_bytes, "bank_bytes");
        break;
    }
    default:
        fail_msg("unexpected type 0x%02x", m->type);
    }
}

/* Same fields, same order, same values (floats bit-exact through double; NaN == NaN). */
static void prv_fields_match(const vec_t *v, const flats_t *l)
{
    if (l->n != v->n_fields) {
        fail_msg("%s: %zu fields decoded, %zu in the vector", v->name, l->n, v->n_fields);
    }
    for (size_t i = 0; i < l->n; ++i) {
        const flat_t *f = &l->f[i];
        const vfield_t *e = &v->fields[i];
        if (strcmp(f->name, e->name) != 0) {
            fail_msg("%s: field %zu is %s, vector says %s", v->name, i, f->name, e->name);
        }
        if (f->is_str) {
            const char *want = strcmp(e->value, "-") == 0 ? "" : e->value;
            if (strcmp(f->s, want) != 0) {
                fail_msg("%s: %s = %s, vector says %s", v->name, f->name, f->s, want);
            }
            continue;
        }
        const double want = strtod(e->value, NULL);
        const bool same = (isnan(want) && isnan(f->v)) || want == f->v;
        if (!same) {
            fail_msg("%s: %s = %.17g, vector says %s", v->name, f->name, f->v, e->value);
        }
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Helpers                                                                                     */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    uint8_t type;
    uint16_t seq;
    size_t len;
    uint8_t payload[LLOC_HOSTLINK_MAX_PAYLOAD];
} got_t;

/* Feed data in chunks of `chunk` bytes (0 = all at once); collect the frames. */
static size_t prv_feed_all(lloc_hostlink_rx_t *rx, const uint8_t *data, size_t len, size_t chunk,
                           got_t *got, size_t max_got)
{
    size_t n_got = 0;
    size_t pos = 0;
    if (chunk == 0) {
        chunk = len > 0 ? len : 1;
    }
    while (pos < len) {
        size_t piece = len - pos < chunk ? len - pos : chunk;
        const uint8_t *p = data + pos;
        pos += piece;
        while (piece > 0) {
            size_t used = 0;
            const lloc_status_t st = lloc_hostlink_rx_feed(rx, p, piece, &used);
            assert_true(used <= piece);
            if (st == LLOC_FRAME_READY) {
                assert_true(n_got < max_got);
                got[n_got].type = rx->frame.type;
                got[n_got].seq = rx->frame.seq;
                got[n_got].len = rx->frame.len;
                memcpy(got[n_got].payload, rx->frame.payload, rx->frame.len);
                ++n_got;
            } else {
                assert_int_equal(st, LLOC_NEED_MORE);
                assert_int_equal(used, piece);
            }
            p += used;
            piece -= used;
        }
    }
    return n_got;
}

static uint32_t prv_errors(const lloc_hostlink_counters_t *c)
{
    return c->crc_errors + c->cobs_errors + c->oversize + c->format_errors + c->bad_version +
           c->unknown_type;
}

static uint32_t prv_counter(const lloc_hostlink_counters_t *c, const char *name)
{
    if (strcmp(name, "frames_ok") == 0) return c->frames_ok;
    if (strcmp(name, "crc_errors") == 0) return c->crc_errors;
    if (strcmp(name, "cobs_errors") == 0) return c->cobs_errors;
    if (strcmp(name, "oversize") == 0) return c->oversize;
    if (strcmp(name, "format_errors") == 0) return c->format_errors;
    if (strcmp(name, "bad_version") == 0) return c->bad_version;
    if (strcmp(name, "unknown_type") == 0) return c->unknown_type;
    if (strcmp(name, "lost_frames") == 0) return c->lost_frames;
    if (strcmp(name, "seq_resets") == 0) return c->seq_resets;
    if (strcmp(name, "bytes") == 0) return c->bytes;
    fail_msg("unknown counter %s", name);
    return 0;
}

static got_t g_got[64]; /* test scratch: too big for the stack under ASan */

/* ------------------------------------------------------------------------------------------ */
/* Tests: building blocks against independent values                                          */
/* ------------------------------------------------------------------------------------------ */

static void test_crc_check_value(void **state)
{
    (void)state;
    const uint8_t s[] = "123456789";
    assert_int_equal(lloc_crc16_ccitt(0xFFFFu, s, 9), 0x29B1); /* the catalogue check value */
    assert_int_equal(lloc_crc16_ccitt(0xFFFFu, s, 0), 0xFFFF);
    /* continuing a CRC over pieces equals one pass */
    assert_int_equal(lloc_crc16_ccitt(lloc_crc16_ccitt(0xFFFFu, s, 4), s + 4, 5), 0x29B1);
}

/* The classic COBS examples (Cheshire & Baker; also on the Wikipedia COBS page). */
static void test_cobs_known_examples(void **state)
{
    (void)state;
    static uint8_t in[300], exp[310], out[310], back[310];
    struct {
        size_t n_in;
        int kind; /* 0 literal, 1 = 01..FE, 2 = 01..FF, 3 = 02..FF 00, 4 = 03..FF 00 01 */
        uint8_t lit_in[4];
        uint8_t lit_out[6];
        size_t n_out;
    } cases[] = {
        {0, 0, {0}, {0x01}, 1},
        {1, 0, {0x00}, {0x01, 0x01}, 2},
        {2, 0, {0x00, 0x00}, {0x01, 0x01, 0x01}, 3},
        {4, 0, {0x11, 0x22, 0x00, 0x33}, {0x03, 0x11, 0x22, 0x02, 0x33}, 5},
        {4, 0, {0x11, 0x22, 0x33, 0x44}, {0x05, 0x11, 0x22, 0x33, 0x44}, 5},
        {4, 0, {0x11, 0x00, 0x00, 0x00}, {0x02, 0x11, 0x01, 0x01, 0x01}, 5},
        {254, 1, {0}, {0}, 255},
        {255, 2, {0}, {0}, 257},
        {255, 3, {0}, {0}, 257},
        {255, 4, {0}, {0}, 257},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        const size_t n = cases[c].n_in;
        switch (cases[c].kind) {
        case 0:
            memcpy(in, cases[c].lit_in, n);
            memcpy(exp, cases[c].lit_out, cases[c].n_out);
            break;
        case 1: /* 01..FE -> FF 01..FE */
            for (size_t i = 0; i < 254; ++i) in[i] = (uint8_t)(i + 1);
            exp[0] = 0xFF;
            memcpy(exp + 1, in, 254);
            break;
        case 2: /* 01..FF -> FF 01..FE 02 FF */
            for (size_t i = 0; i < 255; ++i) in[i] = (uint8_t)(i + 1);
            exp[0] = 0xFF;
            memcpy(exp + 1, in, 254);
            exp[255] = 0x02;
            exp[256] = 0xFF;
            break;
        case 3: /* 02..FF 00 -> FF 02..FF 01 01 */
            for (size_t i = 0; i < 254; ++i) in[i] = (uint8_t)(i + 2);
            in[254] = 0;
            exp[0] = 0xFF;
            memcpy(exp + 1, in, 254);
            exp[255] = 0x01;
            exp[256] = 0x01;
            break;
        default: /* 03..FF 00 01 -> FE 03..FF 02 01 */
            for (size_t i = 0; i < 253; ++i) in[i] = (uint8_t)(i + 3);
            in[253] = 0;
            in[254] = 1;
            exp[0] = 0xFE;
            memcpy(exp + 1, in, 253);
            exp[254] = 0x02;
            exp[255] = 0x01;
            cases[c].n_out = 256;
            break;
        }
        size_t n_out = 0;
        assert_int_equal(lloc_cobs_encode(in, n, out, sizeof out, &n_out), LLOC_OK);
        assert_int_equal(n_out, cases[c].n_out);
        assert_memory_equal(out, exp, n_out);
        size_t n_back = 0;
        assert_int_equal(lloc_cobs_decode(out, n_out, back, sizeof back, &n_back), LLOC_OK);
        assert_int_equal(n_back, n);
        if (n > 0) {
            assert_memory_equal(back, in, n);
        }
        /* in place */
        assert_int_equal(lloc_cobs_decode(out, n_out, out, n_out, &n_back), LLOC_OK);
        assert_int_equal(n_back, n);
        if (n > 0) {
            assert_memory_equal(out, in, n);
        }
    }
}

static void test_cobs_bad_input(void **state)
{
    (void)state;
    uint8_t out[16];
    size_t n = 0;
    const uint8_t past_end[] = {0x05, 0x01, 0x02};
    assert_int_equal(lloc_cobs_decode(past_end, sizeof past_end, out, sizeof out, &n), LLOC_ERR_FORMAT);
    const uint8_t has_zero[] = {0x03, 0x00, 0x02};
    assert_int_equal(lloc_cobs_decode(has_zero, sizeof has_zero, out, sizeof out, &n), LLOC_ERR_FORMAT);
    const uint8_t ok[] = {0x05, 0x11, 0x22, 0x33, 0x44};
    assert_int_equal(lloc_cobs_decode(ok, sizeof ok, out, 3, &n), LLOC_ERR_FULL);
    assert_int_equal(lloc_cobs_encode(ok, sizeof ok, out, 5, &n), LLOC_ERR_FULL); /* needs 6 */
    assert_int_equal(lloc_cobs_encode(NULL, 1, out, sizeof out, &n), LLOC_ERR_ARG);
    assert_int_equal(lloc_cobs_decode(ok, sizeof ok, NULL, 0, &n), LLOC_ERR_ARG);
}

/* Random buffers, every length 0..1100 with varying zero density: round trip, no 0x00 inside,
 * and the size never exceeds LLOC_COBS_MAX_ENCODED. */
static void test_cobs_round_trip_random(void **state)
{
    (void)state;
    static uint8_t in[1100], enc[1200], dec[1100];
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 7);
    for (size_t n = 0; n <= sizeof in; ++n) {
        const double p_zero = (double)(n % 5) / 4.0; /* 0, 25, 50, 75, 100 % zeros */
        for (size_t i = 0; i < n; ++i) {
            in[i] = lloc_rng_uniform(&rng) < p_zero ? 0u : (uint8_t)(1 + (int)(lloc_rng_uniform(&rng) * 255.0));
        }
        size_t ne = 0, nd = 0;
        assert_int_equal(lloc_cobs_encode(in, n, enc, sizeof enc, &ne), LLOC_OK);
        assert_true(ne <= LLOC_COBS_MAX_ENCODED(n));
        assert_null(memchr(enc, 0, ne));
        assert_int_equal(lloc_cobs_decode(enc, ne, dec, sizeof dec, &nd), LLOC_OK);
        assert_int_equal(nd, n);
        if (n > 0) {
            assert_memory_equal(dec, in, n);
        }
    }
}

/* Ticks(t=1, left=2, right=3), seq 0, worked out by hand in tests/vectors/hostlink/README.md. */
static void test_hand_computed_frame(void **state)
{
    (void)state;
    static const uint8_t want[] = {0x03, 0x02, 0x11, 0x01, 0x02, 0x01, 0x01, 0x01, 0x02, 0x02,
                                   0x01, 0x01, 0x02, 0x03, 0x01, 0x01, 0x03, 0x1A, 0xDD, 0x00};
    lloc_hl_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_TICKS;
    m.u.ticks.t_us = 1;
    m.u.ticks.left_raw = 2;
    m.u.ticks.right_raw = 3;
    static lloc_hostlink_tx_t tx;
    lloc_hostlink_tx_init(&tx, 0);
    uint8_t out[LLOC_HOSTLINK_MAX_ENCODED];
    size_t n = 0;
    assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, out, sizeof out, &n), LLOC_OK);
    assert_int_equal(n, sizeof want);
    assert_memory_equal(out, want, n);
    assert_int_equal(tx.seq, 1);
    /* frame body CRC = 0xDD1A (binascii.crc_hqx), appended low byte first */
    const uint8_t body[] = {2, 0x11, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0};
    assert_int_equal(lloc_crc16_ccitt(0xFFFFu, body, sizeof body), 0xDD1A);
}

/* ------------------------------------------------------------------------------------------ */
/* Tests: the shared vectors                                                                   */
/* ------------------------------------------------------------------------------------------ */

static void test_frame_vectors(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(FRAMES_FILE, &vs);
    assert_true(vs.n >= MIN_FRAME_VECTORS);
    static lloc_hostlink_rx_t rx;
    static lloc_hl_msg_t m;
    static flats_t fl;
    static uint8_t buf[LLOC_HOSTLINK_MAX_ENCODED];
    bool seen[256] = {false};
    for (size_t i = 0; i < vs.n; ++i) {
        const vec_t *v = &vs.v[i];
        /* decode the wire bytes */
        lloc_hostlink_rx_init(&rx);
        size_t used = 0;
        assert_int_equal(lloc_hostlink_rx_feed(&rx, v->wire, v->wire_len, &used), LLOC_FRAME_READY);
        assert_int_equal(used, v->wire_len);
        assert_int_equal(rx.frame.type, v->type);
        assert_int_equal(rx.frame.seq, v->seq);
        assert_int_equal(rx.frame.len, v->payload_len);
        if (v->payload_len > 0) {
            assert_memory_equal(rx.frame.payload, v->payload, v->payload_len);
        }
        /* the fields */
        assert_int_equal(lloc_hostlink_msg_unpack(v->type, v->payload, v->payload_len, &m), LLOC_OK);
        prv_flatten(&m, &fl);
        prv_fields_match(v, &fl);
        /* pack the decoded message again: the same payload */
        size_t n = 0;
        assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
        assert_int_equal(n, v->payload_len);
        if (n > 0) {
            assert_memory_equal(buf, v->payload, n);
        }
        /* encode: the same wire bytes */
        assert_int_equal(lloc_hostlink_frame_encode(v->type, v->seq, v->payload, v->payload_len, buf, sizeof buf, &n),
                         LLOC_OK);
        assert_int_equal(n, v->wire_len);
        assert_memory_equal(buf, v->wire, n);
        /* the room tx_msg asks: its worst-case COBS length, never below the real one, at most
         * LLOC_HOSTLINK_MAX_FRAME / 254 above it; that cap suffices, one byte less does not */
        const size_t need = lloc_hostlink_tx_need(&m);
        assert_true(need >= v->wire_len && need <= v->wire_len + LLOC_HOSTLINK_MAX_FRAME / 254u);
        static lloc_hostlink_tx_t tx;
        lloc_hostlink_tx_init(&tx, v->seq);
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, buf, need - 1u, &n), LLOC_ERR_FULL);
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, buf, need, &n), LLOC_OK);
        assert_int_equal(n, v->wire_len);
        assert_memory_equal(buf, v->wire, n);
        seen[v->type] = true;
    }
    const uint8_t types[] = {LLOC_HL_LOG, LLOC_HL_STATUS, LLOC_HL_SCAN, LLOC_HL_TICKS, LLOC_HL_HEADING,
                             LLOC_HL_POSE, LLOC_HL_SEGMENTS, LLOC_HL_PAIRS, LLOC_HL_UPDATE,
                             LLOC_HL_PARAM_REQ, LLOC_HL_PARAM_RESP};
    for (size_t t = 0; t < sizeof types; ++t) {
        assert_true(seen[types[t]]); /* every message type has a vector */
    }
    prv_free(&vs);
}

static void test_stream_vectors(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(STREAMS_FILE, &vs);
    assert_true(vs.n >= MIN_STREAM_VECTORS);
    static lloc_hostlink_rx_t rx;
    for (size_t i = 0; i < vs.n; ++i) {
        const vec_t *v = &vs.v[i];
        for (size_t chunk = 0; chunk <= 1; ++chunk) { /* all at once and byte at a time */
            lloc_hostlink_rx_init(&rx);
            const size_t n = prv_feed_all(&rx, v->wire, v->wire_len, chunk, g_got, 64);
            assert_true(v->n_expect == 10);
            for (size_t k = 0; k < v->n_expect; ++k) {
                const uint32_t got = prv_counter(&rx.cnt, v->expect_names[k]);
                if (got != v->expect_values[k]) {
                    fail_msg("%s: %s = %u, vector says %u", v->name, v->expect_names[k], got,
                             v->expect_values[k]);
                }
            }
            char seqs[256] = {0};
            size_t w = 0;
            for (size_t k = 0; k < n; ++k) {
                w += (size_t)snprintf(seqs + w, sizeof seqs - w, k ? " %u" : "%u", (unsigned)g_got[k].seq);
            }
            assert_string_equal(n ? seqs : "-", v->frames_line);
        }
    }
    prv_free(&vs);
}

/* ------------------------------------------------------------------------------------------ */
/* Tests: damaged streams                                                                      */
/* ------------------------------------------------------------------------------------------ */

static void test_truncation_at_every_byte(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(FRAMES_FILE, &vs);
    static lloc_hostlink_rx_t rx;
    for (size_t i = 0; i < vs.n; ++i) {
        const vec_t *v = &vs.v[i];
        for (size_t k = 0; k + 1 < v->wire_len; ++k) { /* without its delimiter: truncated */
            lloc_hostlink_rx_init(&rx);
            size_t used = 0;
            assert_int_equal(lloc_hostlink_rx_feed(&rx, v->wire, k, &used), LLOC_NEED_MORE);
            const uint8_t zero = 0;
            assert_int_equal(lloc_hostlink_rx_feed(&rx, &zero, 1, &used), LLOC_NEED_MORE);
            assert_int_equal(rx.cnt.frames_ok, 0);
            assert_int_equal(prv_errors(&rx.cnt), k > 0 ? 1u : 0u); /* one rejection, counted */
            /* the receiver is in sync again: the full frame decodes */
            assert_int_equal(lloc_hostlink_rx_feed(&rx, v->wire, v->wire_len, &used), LLOC_FRAME_READY);
            assert_int_equal(rx.frame.seq, v->seq);
        }
    }
    prv_free(&vs);
}

/* A bit flipped anywhere in header, payload or CRC (re-encoded so COBS is valid) fails the CRC;
 * a byte changed anywhere in the wire encoding is never delivered. */
static void test_bad_byte_at_every_position(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(FRAMES_FILE, &vs);
    static lloc_hostlink_rx_t rx;
    static uint8_t raw[LLOC_HOSTLINK_MAX_FRAME], wire[LLOC_HOSTLINK_MAX_ENCODED];
    for (size_t i = 0; i < vs.n; ++i) {
        const vec_t *v = &vs.v[i];
        size_t n_raw = 0;
        assert_int_equal(lloc_cobs_decode(v->wire, v->wire_len - 1, raw, sizeof raw, &n_raw), LLOC_OK);
        assert_int_equal(n_raw, v->payload_len + 6);
        for (size_t pos = 0; pos < n_raw; ++pos) {
            for (int bit = 0; bit < 8; bit += 3) {
                raw[pos] ^= (uint8_t)(1u << bit);
                size_t n = 0;
                assert_int_equal(lloc_cobs_encode(raw, n_raw, wire, sizeof wire, &n), LLOC_OK);
                wire[n++] = 0;
                raw[pos] ^= (uint8_t)(1u << bit);
                lloc_hostlink_rx_init(&rx);
                size_t used = 0;
                assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_NEED_MORE);
                assert_int_equal(rx.cnt.crc_errors, 1);
                assert_int_equal(rx.cnt.frames_ok, 0);
            }
        }
        memcpy(wire, v->wire, v->wire_len);
        for (size_t pos = 0; pos + 1 < v->wire_len; ++pos) {
            const uint8_t old = wire[pos];
            wire[pos] = (uint8_t)(old == 0x5Au ? 0xA5u : 0x5Au); /* never 0x00 */
            lloc_hostlink_rx_init(&rx);
            size_t used = 0;
            assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, v->wire_len, &used), LLOC_NEED_MORE);
            assert_int_equal(rx.cnt.frames_ok, 0);
            assert_int_equal(prv_errors(&rx.cnt), 1);
            wire[pos] = old;
        }
    }
    prv_free(&vs);
}

/* Build a stream of all frame vectors (in file order) into buf. */
static size_t prv_concat(const vecs_t *vs, uint8_t *buf, size_t cap, size_t max_vectors)
{
    size_t n = 0;
    for (size_t i = 0; i < vs->n && i < max_vectors; ++i) {
        assert_true(n + vs->v[i].wire_len <= cap);
        memcpy(buf + n, vs->v[i].wire, vs->v[i].wire_len);
        n += vs->v[i].wire_len;
    }
    return n;
}

static void test_every_split_point(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(FRAMES_FILE, &vs);
    static uint8_t stream[8000];
    const size_t n_vec = 8; /* logs, status (several sizes) and a full scan chunk: ~3 kB */
    const size_t n = prv_concat(&vs, stream, sizeof stream, n_vec);
    static lloc_hostlink_rx_t rx;
    for (size_t k = 0; k <= n; ++k) {
        lloc_hostlink_rx_init(&rx);
        size_t got = prv_feed_all(&rx, stream, k, 0, g_got, 64);
        got += prv_feed_all(&rx, stream + k, n - k, 0, g_got + got, 64 - got);
        assert_int_equal(got, n_vec);
        for (size_t i = 0; i < n_vec; ++i) {
            assert_int_equal(g_got[i].seq, vs.v[i].seq);
            assert_int_equal(g_got[i].len, vs.v[i].payload_len);
        }
        assert_int_equal(prv_errors(&rx.cnt), 0);
    }
    /* and all of them, byte at a time and in chunks of 7 */
    static uint8_t all[80000];
    const size_t n_all = prv_concat(&vs, all, sizeof all, vs.n);
    for (size_t chunk = 1; chunk <= 7; chunk += 6) {
        lloc_hostlink_rx_init(&rx);
        assert_int_equal(prv_feed_all(&rx, all, n_all, chunk, g_got, 64), vs.n);
        for (size_t i = 0; i < vs.n; ++i) {
            assert_int_equal(g_got[i].type, vs.v[i].type);
            assert_memory_equal(g_got[i].payload, vs.v[i].payload, vs.v[i].payload_len);
        }
        assert_int_equal(rx.cnt.frames_ok, vs.n);
    }
    prv_free(&vs);
}

static void test_random_garbage_between_frames(void **state)
{
    (void)state;
    vecs_t vs;
    prv_load(FRAMES_FILE, &vs);
    static uint8_t stream[120000];
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 2024);
    static lloc_hostlink_rx_t rx;
    for (int round = 0; round < 20; ++round) {
        /* garbage ended by 0x00 before every frame: every frame survives */
        size_t n = 0;
        size_t garbage_bytes = 0;
        for (size_t i = 0; i < vs.n; ++i) {
            const size_t g = (size_t)(lloc_rng_uniform(&rng) * 60.0);
            for (size_t k = 0; k < g; ++k) {
                stream[n++] = (uint8_t)(lloc_rng_uniform(&rng) * 256.0);
            }
            stream[n++] = 0;
            garbage_bytes += g;
            memcpy(stream + n, vs.v[i].wire, vs.v[i].wire_len);
            n += vs.v[i].wire_len;
        }
        lloc_hostlink_rx_init(&rx);
        const size_t chunk = 1 + (size_t)(lloc_rng_uniform(&rng) * 100.0);
        assert_int_equal(prv_feed_all(&rx, stream, n, chunk, g_got, 64), vs.n);
        for (size_t i = 0; i < vs.n; ++i) {
            assert_int_equal(g_got[i].seq, vs.v[i].seq);
            assert_memory_equal(g_got[i].payload, vs.v[i].payload, vs.v[i].payload_len);
        }
        assert_true(garbage_bytes > 0);
    }
    /* garbage without a delimiter glues onto the next frame: exactly that one frame is lost */
    size_t n = 0;
    for (size_t i = 0; i < 3; ++i) {
        if (i == 1) {
            stream[n++] = 0x42;
            stream[n++] = 0x17;
        }
        memcpy(stream + n, vs.v[i].wire, vs.v[i].wire_len);
        n += vs.v[i].wire_len;
    }
    lloc_hostlink_rx_init(&rx);
    assert_int_equal(prv_feed_all(&rx, stream, n, 0, g_got, 64), 2);
    assert_int_equal(g_got[0].seq, vs.v[0].seq);
    assert_int_equal(g_got[1].seq, vs.v[2].seq);
    assert_int_equal(prv_errors(&rx.cnt), 1);
    prv_free(&vs);
}

static void test_oversize_frames(void **state)
{
    (void)state;
    static uint8_t payload[LLOC_HOSTLINK_MAX_PAYLOAD + 1];
    static uint8_t wire[LLOC_HOSTLINK_MAX_ENCODED + 16];
    static lloc_hostlink_rx_t rx;
    for (size_t i = 0; i < sizeof payload; ++i) {
        payload[i] = (uint8_t)(i * 7u); /* includes zeros */
    }
    size_t n = 0;
    /* the largest payload frames and decodes (type unknown: reaches the type check) */
    assert_int_equal(lloc_hostlink_frame_encode(0x7F, 5, payload, LLOC_HOSTLINK_MAX_PAYLOAD, wire, sizeof wire, &n),
                     LLOC_OK);
    assert_true(n <= LLOC_HOSTLINK_MAX_ENCODED);
    lloc_hostlink_rx_init(&rx);
    size_t used = 0;
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_NEED_MORE);
    assert_int_equal(rx.cnt.unknown_type, 1);
    assert_int_equal(rx.cnt.oversize, 0);
    /* LLOC_HOSTLINK_MAX_ENCODED is enough, one byte less is not */
    assert_int_equal(lloc_hostlink_frame_encode(0x7F, 5, payload, LLOC_HOSTLINK_MAX_PAYLOAD, wire,
                                                LLOC_HOSTLINK_MAX_ENCODED, &n), LLOC_OK);
    assert_int_equal(lloc_hostlink_frame_encode(0x7F, 5, payload, LLOC_HOSTLINK_MAX_PAYLOAD, wire,
                                                n - 1, &n), LLOC_ERR_FULL);
    /* one byte more is refused by the encoder ... */
    assert_int_equal(lloc_hostlink_frame_encode(0x7F, 5, payload, LLOC_HOSTLINK_MAX_PAYLOAD + 1, wire, sizeof wire,
                                                &n), LLOC_ERR_RANGE);
    /* ... and by the receiver, counted once as oversize; it resyncs for the next frame */
    static uint8_t raw[LLOC_HOSTLINK_MAX_FRAME + 1];
    raw[0] = LLOC_HOSTLINK_VERSION;
    raw[1] = LLOC_HL_LOG;
    memcpy(raw + 4, payload, LLOC_HOSTLINK_MAX_PAYLOAD + 1 - 4 + 2);
    assert_int_equal(lloc_cobs_encode(raw, sizeof raw, wire, sizeof wire, &n), LLOC_OK);
    wire[n++] = 0;
    lloc_hostlink_rx_init(&rx);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_NEED_MORE);
    assert_int_equal(rx.cnt.oversize, 1);
    /* a long run without any delimiter */
    lloc_hostlink_rx_init(&rx);
    memset(wire, 0x01, sizeof wire);
    for (int rep = 0; rep < 3; ++rep) {
        assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, sizeof wire, &used), LLOC_NEED_MORE);
    }
    assert_int_equal(rx.cnt.oversize, 1);
    const uint8_t tick[] = {0x03, 0x02, 0x11, 0x01, 0x02, 0x01, 0x01, 0x01, 0x02, 0x02,
                            0x01, 0x01, 0x02, 0x03, 0x01, 0x01, 0x03, 0x1A, 0xDD, 0x00};
    const uint8_t zero = 0;
    assert_int_equal(lloc_hostlink_rx_feed(&rx, &zero, 1, &used), LLOC_NEED_MORE);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, tick, sizeof tick, &used), LLOC_FRAME_READY);
    assert_int_equal(rx.cnt.oversize, 1);
    assert_int_equal(rx.cnt.frames_ok, 1);
}

/* Payloads full of zeros (and of 0xFF runs longer than a COBS block) cross the link intact. */
static void test_zero_bytes_in_payloads(void **state)
{
    (void)state;
    static lloc_hl_msg_t m, back;
    static uint8_t wire[LLOC_HOSTLINK_MAX_ENCODED];
    static lloc_hostlink_tx_t tx;
    static lloc_hostlink_rx_t rx;
    lloc_hostlink_tx_init(&tx, 0);
    lloc_hostlink_rx_init(&rx);
    for (int variant = 0; variant < 2; ++variant) {
        memset(&m, 0, sizeof m);
        m.type = LLOC_HL_SCAN;
        m.u.scan.n_beams = 361;
        m.u.scan.count = LLOC_HL_SCAN_MAX_BEAMS;
        for (size_t i = 0; i < LLOC_HL_SCAN_MAX_BEAMS; ++i) {
            m.u.scan.range_mm[i] = variant == 0 ? 0u : 0xFFFFu;
            m.u.scan.status[i] = variant == 0 ? 0u : 0xFFu;
        }
        size_t n = 0, used = 0;
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, wire, sizeof wire, &n), LLOC_OK);
        assert_null(memchr(wire, 0, n - 1));
        assert_int_equal(wire[n - 1], 0);
        assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
        assert_int_equal(lloc_hostlink_msg_unpack(rx.frame.type, rx.frame.payload, rx.frame.len, &back), LLOC_OK);
        assert_memory_equal(back.u.scan.range_mm, m.u.scan.range_mm, sizeof m.u.scan.range_mm);
        assert_memory_equal(back.u.scan.status, m.u.scan.status, sizeof m.u.scan.status);
    }
}

static void test_seq_wrap_and_lost_frames(void **state)
{
    (void)state;
    static lloc_hostlink_tx_t tx;
    static lloc_hostlink_rx_t rx;
    lloc_hl_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_TICKS;
    uint8_t wire[64];
    size_t n = 0, used = 0;
    lloc_hostlink_tx_init(&tx, 65533);
    lloc_hostlink_rx_init(&rx);
    /* 65533 .. 65535, 0 .. 4: sent and received, no loss across the wrap */
    for (int i = 0; i < 8; ++i) {
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, wire, sizeof wire, &n), LLOC_OK);
        assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
        assert_int_equal(rx.frame.seq, (uint16_t)(65533u + (unsigned)i));
    }
    assert_int_equal(tx.seq, 5);
    assert_int_equal(rx.cnt.lost_frames, 0);
    /* drop 3 frames on the "wire" */
    for (int i = 0; i < 3; ++i) {
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, wire, sizeof wire, &n), LLOC_OK);
    }
    assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, wire, sizeof wire, &n), LLOC_OK);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
    assert_int_equal(rx.cnt.lost_frames, 3);
    /* loss across the wrap: 65530 then 3 -> 8 lost (65531..65535, 0, 1, 2) */
    lloc_hostlink_rx_init(&rx);
    static const uint8_t empty[LLOC_HL_TICKS_SIZE];
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_TICKS, 65530, empty, sizeof empty, wire, sizeof wire, &n),
                     LLOC_OK);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_TICKS, 3, empty, sizeof empty, wire, sizeof wire, &n),
                     LLOC_OK);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
    assert_int_equal(rx.cnt.lost_frames, 8);
    assert_int_equal(rx.cnt.seq_resets, 0);
    /* a CRC-damaged frame is counted as a CRC error and, by the gap it leaves, as lost */
    lloc_hostlink_rx_init(&rx);
    for (uint16_t s = 100; s < 103; ++s) {
        assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_TICKS, s, empty, sizeof empty, wire, sizeof wire, &n),
                         LLOC_OK);
        if (s == 101) {
            wire[5] ^= 0x10u; /* a payload byte (0x01 code stays nonzero) */
        }
        const lloc_status_t st = lloc_hostlink_rx_feed(&rx, wire, n, &used);
        assert_int_equal(st, s == 101 ? LLOC_NEED_MORE : LLOC_FRAME_READY);
    }
    assert_int_equal(rx.cnt.frames_ok, 2);
    assert_int_equal(rx.cnt.crc_errors + rx.cnt.cobs_errors, 1);
    assert_int_equal(rx.cnt.lost_frames, 1);
}

static void test_two_frames_in_one_chunk(void **state)
{
    (void)state;
    static const uint8_t tick[] = {0x03, 0x02, 0x11, 0x01, 0x02, 0x01, 0x01, 0x01, 0x02, 0x02,
                                   0x01, 0x01, 0x02, 0x03, 0x01, 0x01, 0x03, 0x1A, 0xDD, 0x00};
    uint8_t two[2 * sizeof tick];
    memcpy(two, tick, sizeof tick);
    memcpy(two + sizeof tick, tick, sizeof tick);
    static lloc_hostlink_rx_t rx;
    lloc_hostlink_rx_init(&rx);
    size_t used = 0;
    assert_int_equal(lloc_hostlink_rx_feed(&rx, two, sizeof two, &used), LLOC_FRAME_READY);
    assert_int_equal(used, sizeof tick); /* stops after the first frame */
    assert_int_equal(lloc_hostlink_rx_feed(&rx, two + used, sizeof two - used, &used), LLOC_FRAME_READY);
    assert_int_equal(used, sizeof tick);
    assert_int_equal(rx.cnt.frames_ok, 2);
    assert_int_equal(rx.cnt.seq_resets, 1); /* same seq twice = went backwards */
    assert_int_equal(rx.cnt.bytes, sizeof two);
    assert_int_equal(lloc_hostlink_rx_feed(NULL, two, 1, &used), LLOC_ERR_ARG);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, NULL, 1, &used), LLOC_ERR_ARG);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, two, 1, NULL), LLOC_ERR_ARG);
}

/* MAP_REQ / MAP_RESP (issue 14): the sizes per op, refusals of bad lengths and counts. */
static void test_map_messages(void **state)
{
    (void)state;
    static lloc_hl_msg_t m;
    static lloc_hl_msg_t back;
    static uint8_t buf[LLOC_HOSTLINK_MAX_PAYLOAD];
    size_t n = 0;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_MAP_REQ;
    const uint8_t short_ops[] = {LLOC_HL_MAP_INFO, LLOC_HL_MAP_COMMIT, LLOC_HL_MAP_ABORT};
    for (size_t i = 0; i < sizeof short_ops; ++i) {
        m.u.map_req.op = short_ops[i];
        assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
        assert_int_equal(n, 1u);
        assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, buf, 2u), LLOC_ERR_FORMAT);
    }
    m.u.map_req.op = LLOC_HL_MAP_BEGIN;
    m.u.map_req.n_lines = 2016u;
    m.u.map_req.nx = 30u;
    m.u.map_req.ny = 40u;
    m.u.map_req.n_ids = 123456u;
    m.u.map_req.cell_m = 2.5f;
    m.u.map_req.stream_crc = 0xCAFEF00Du;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_MAP_REQ_BEGIN_SIZE);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_MAP_REQ, buf, n, &back), LLOC_OK);
    assert_int_equal(back.u.map_req.n_ids, 123456u);
    assert_int_equal(back.u.map_req.stream_crc, 0xCAFEF00Du);
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, buf, n - 1u), LLOC_ERR_FORMAT);
    m.u.map_req.op = LLOC_HL_MAP_DATA;
    m.u.map_req.offset = 0x01020304u;
    m.u.map_req.n = LLOC_HL_MAP_DATA_MAX;
    for (size_t i = 0; i < LLOC_HL_MAP_DATA_MAX; ++i) {
        m.u.map_req.data[i] = (uint8_t)(i * 7u);
    }
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_MAP_REQ_DATA_HDR + LLOC_HL_MAP_DATA_MAX);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_MAP_REQ, buf, n, &back), LLOC_OK);
    assert_memory_equal(back.u.map_req.data, m.u.map_req.data, LLOC_HL_MAP_DATA_MAX);
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, buf, n - 1u), LLOC_ERR_FORMAT);
    buf[5] = 0u;  /* n = 0 */
    buf[6] = 0u;
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, buf, LLOC_HL_MAP_REQ_DATA_HDR), LLOC_ERR_FORMAT);
    m.u.map_req.n = LLOC_HL_MAP_DATA_MAX + 1u;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.u.map_req.n = 0u;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    /* an op this version does not know: any length passes (the robot answers NOT_FOUND) */
    const uint8_t unknown[3] = {0x77u, 1u, 2u};
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, unknown, sizeof unknown), LLOC_OK);
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_REQ, unknown, 0u), LLOC_ERR_FORMAT);
    /* the answer */
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_MAP_RESP;
    m.u.map_resp.result = (int16_t)LLOC_ERR_RANGE;
    m.u.map_resp.capacity = 24u;
    m.u.map_resp.what = LLOC_HL_MAP_WHAT_MAX;
    m.u.map_resp.source = LLOC_HL_MAP_SRC_MAX;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_MAP_RESP_SIZE);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_MAP_RESP, buf, n, &back), LLOC_OK);
    assert_int_equal(back.u.map_resp.result, LLOC_ERR_RANGE);
    assert_int_equal(back.u.map_resp.capacity, 24u);
    buf[6] = LLOC_HL_MAP_WHAT_MAX + 1u;
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_MAP_RESP, buf, n), LLOC_ERR_FORMAT);
    m.u.map_resp.source = LLOC_HL_MAP_SRC_MAX + 1u;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    /* the largest message is still the segments list: MAP_REQ does not grow the union */
    assert_true(sizeof(lloc_hl_map_req_t) <= sizeof(lloc_hl_segments_t));
}

/* Issue 15: a malformed request whose CRC holds is delivered when the receiver is asked to
 * (keep_refused; still counted in format_errors), and the error answer's op may be any byte. */
static void test_malformed_requests_delivered_and_error_answers(void **state)
{
    (void)state;
    static lloc_hostlink_rx_t rx;
    const uint8_t bad_op[8] = {9u, 0u, 0x34, 0x12, 0, 0, 0, 0};
    uint8_t wire[64];
    size_t n = 0, used = 0;
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_PARAM_REQ, 77u, bad_op, sizeof bad_op, wire, sizeof wire, &n),
                     LLOC_OK);
    lloc_hostlink_rx_init(&rx);  /* the default: counted, not delivered (the shared vectors) */
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_NEED_MORE);
    assert_int_equal(rx.cnt.format_errors, 1u);
    lloc_hostlink_rx_init(&rx);
    rx.keep_refused = true;
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
    assert_int_equal(rx.frame.type, LLOC_HL_PARAM_REQ);
    assert_int_equal(rx.frame.seq, 77u);
    assert_int_equal(rx.frame.check, LLOC_ERR_FORMAT);
    assert_int_equal(rx.frame.len, 8u);
    assert_int_equal(rx.cnt.format_errors, 1u);
    assert_int_equal(rx.cnt.frames_ok, 0u);
    /* a good frame after it: check OK */
    const uint8_t good[8] = {LLOC_HL_PARAM_GET, 0u, 0x34, 0x12, 0, 0, 0, 0};
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_PARAM_REQ, 78u, good, sizeof good, wire, sizeof wire, &n),
                     LLOC_OK);
    assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
    assert_int_equal(rx.frame.check, LLOC_OK);
    assert_int_equal(rx.cnt.frames_ok, 1u);
    /* the error answer: op 9 with result < 0 and no value packs and passes the check */
    static lloc_hl_msg_t m;
    uint8_t buf[LLOC_HL_PARAM_RESP_SIZE];
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_PARAM_RESP;
    m.u.param_resp.req_seq = 77u;
    m.u.param_resp.op = 9u;
    m.u.param_resp.result = LLOC_ERR_NOT_FOUND;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_PARAM_RESP, buf, n), LLOC_OK);
    static lloc_hl_msg_t back;
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_PARAM_RESP, buf, n, &back), LLOC_OK);
    assert_int_equal(back.u.param_resp.op, 9u);
    assert_int_equal(back.u.param_resp.result, LLOC_ERR_NOT_FOUND);
    /* with the value in force of a known id too, but not with result 0 */
    m.u.param_resp.value.vtype = LLOC_HL_VT_F32;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    m.u.param_resp.value.vtype = LLOC_HL_VT_NONE;
    m.u.param_resp.result = LLOC_OK;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    buf[2] = 9u;  /* hand-made: op 9, result 0 */
    buf[10] = 0u;
    buf[11] = 0u;
    assert_int_equal(lloc_hostlink_payload_check(LLOC_HL_PARAM_RESP, buf, sizeof buf), LLOC_ERR_FORMAT);
}

static void test_pack_refuses_bad_messages(void **state)
{
    (void)state;
    static lloc_hl_msg_t m;
    static uint8_t buf[LLOC_HOSTLINK_MAX_PAYLOAD];
    size_t n = 0;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_SEGMENTS;
    m.u.segments.n = LLOC_HL_SEGMENTS_MAX + 1;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.u.segments.n = LLOC_HL_SEGMENTS_MAX;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_SEGMENTS_HDR_SIZE + LLOC_HL_SEGMENTS_MAX * LLOC_HL_SEGMENT_SIZE);
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, n - 1, &n), LLOC_ERR_FULL);
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_SCAN;
    m.u.scan.n_beams = 10;
    m.u.scan.first_beam = 5;
    m.u.scan.count = 6; /* beyond the scan */
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.u.scan.count = 0;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.type = LLOC_HL_LOG;
    m.u.log.n = LLOC_HL_LOG_MAX_TEXT + 1;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.type = LLOC_HL_PARAM_REQ;
    m.u.param_req.op = LLOC_HL_PARAM_OP_MAX + 1;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_INTEG;
    m.u.integ.state = LLOC_HL_INTEG_STATE_MAX + 1u;  /* no such integrity state */
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.u.integ.state = LLOC_HL_INTEG_STATE_MAX;
    m.u.integ.reloc_status = LLOC_HL_RELOC_STATUS_MAX + 1u;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    m.u.integ.reloc_status = LLOC_HL_RELOC_STATUS_MAX;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_INTEG_SIZE);
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_CMD_RESP;
    m.u.cmd_resp.state = LLOC_HL_INTEG_STATE_MAX + 1u;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_RANGE);
    /* any cmd byte packs: the robot answers an unknown one */
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_CMD;
    m.u.cmd.cmd = 0xEEu;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_OK);
    assert_int_equal(n, LLOC_HL_CMD_SIZE);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_CMD, buf, LLOC_HL_CMD_SIZE - 1u, &m), LLOC_ERR_FORMAT);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_CMD, buf, LLOC_HL_CMD_SIZE + 1u, &m), LLOC_ERR_FORMAT);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_INTEG, buf, 0, &m), LLOC_ERR_FORMAT);
    m.type = 0x7F;
    assert_int_equal(lloc_hostlink_msg_pack(&m, buf, sizeof buf, &n), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_hostlink_msg_pack(NULL, buf, sizeof buf, &n), LLOC_ERR_ARG);
    assert_int_equal(lloc_hostlink_msg_unpack(LLOC_HL_TICKS, buf, 11, &m), LLOC_ERR_FORMAT);
    assert_int_equal(lloc_hostlink_msg_unpack(0x7F, buf, 0, &m), LLOC_ERR_NOT_FOUND);
    /* a failed tx does not consume a seq */
    static lloc_hostlink_tx_t tx;
    lloc_hostlink_tx_init(&tx, 9);
    uint8_t out[8];
    m.type = LLOC_HL_TICKS;
    assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, out, sizeof out, &n), LLOC_ERR_FULL);
    assert_int_equal(tx.seq, 9);
    assert_int_equal(tx.errors, 1);
    /* tx_need: 0 for what tx_msg refuses; a skipped message uses its seq and counts as a frame */
    assert_int_equal(lloc_hostlink_tx_need(NULL), 0u);
    m.type = 0x7F;
    assert_int_equal(lloc_hostlink_tx_need(&m), 0u);
    m.type = LLOC_HL_LOG;
    m.u.log.n = LLOC_HL_LOG_MAX_TEXT + 1;
    assert_int_equal(lloc_hostlink_tx_need(&m), 0u);
    m.type = LLOC_HL_TICKS;
    assert_int_equal(lloc_hostlink_tx_need(&m), LLOC_COBS_MAX_ENCODED(4u + LLOC_HL_TICKS_SIZE + 2u) + 1u);
    lloc_hostlink_tx_skip(&tx);
    assert_int_equal(tx.seq, 10);
    assert_int_equal(tx.frames, 1);
    assert_int_equal(tx.errors, 1);
    lloc_hostlink_tx_skip(NULL);  /* no crash */
}

/* A 361-beam LMS 2xx scan goes out as chunks of 256 + 105 beams that reassemble exactly. */
static void test_scan_chunks(void **state)
{
    (void)state;
    static lloc_scan_t scan;
    static lloc_hl_msg_t m, back;
    static uint8_t wire[LLOC_HOSTLINK_MAX_ENCODED];
    static lloc_hostlink_tx_t tx;
    static lloc_hostlink_rx_t rx;
    memset(&scan, 0, sizeof scan);
    scan.t_us = 123456u;
    scan.n_beams = 361;
    scan.start_angle_rad = -LLOC_PI / LLOC_R(2.0);
    scan.increment_rad = LLOC_PI / LLOC_R(360.0);
    for (size_t i = 0; i < scan.n_beams; ++i) {
        scan.range_mm[i] = (uint16_t)(1000u + 7u * i);
        scan.status[i] = (uint8_t)(i % 6u);
    }
    lloc_hostlink_tx_init(&tx, 0);
    lloc_hostlink_rx_init(&rx);
    size_t beams = 0, chunks = 0;
    for (uint16_t first = 0; first < scan.n_beams; first = (uint16_t)(first + LLOC_HL_SCAN_MAX_BEAMS)) {
        assert_int_equal(lloc_hostlink_scan_chunk(&scan, 9, first, &m), LLOC_OK);
        size_t n = 0, used = 0;
        assert_int_equal(lloc_hostlink_tx_msg(&tx, &m, wire, sizeof wire, &n), LLOC_OK);
        assert_int_equal(lloc_hostlink_rx_feed(&rx, wire, n, &used), LLOC_FRAME_READY);
        assert_int_equal(lloc_hostlink_msg_unpack(rx.frame.type, rx.frame.payload, rx.frame.len, &back), LLOC_OK);
        const lloc_hl_scan_t *s = &back.u.scan;
        assert_int_equal(s->scan_id, 9);
        assert_int_equal(s->first_beam, first);
        assert_int_equal(s->n_beams, 361);
        assert_int_equal(s->t_us, 123456u);
        assert_true(s->start_angle_rad == (float)scan.start_angle_rad);
        for (size_t i = 0; i < s->count; ++i) {
            assert_int_equal(s->range_mm[i], scan.range_mm[first + i]);
            assert_int_equal(s->status[i], scan.status[first + i]);
        }
        beams += s->count;
        ++chunks;
    }
    assert_int_equal(beams, 361);
    assert_int_equal(chunks, 2);
    assert_int_equal(lloc_hostlink_scan_chunk(&scan, 9, 361, &m), LLOC_ERR_RANGE);
    scan.n_beams = 0;
    assert_int_equal(lloc_hostlink_scan_chunk(&scan, 9, 0, &m), LLOC_ERR_RANGE);
    assert_int_equal(lloc_hostlink_scan_chunk(NULL, 9, 0, &m), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_cobs_known_examples),
        cmocka_unit_test(test_cobs_bad_input),
        cmocka_unit_test(test_cobs_round_trip_random),
        cmocka_unit_test(test_hand_computed_frame),
        cmocka_unit_test(test_frame_vectors),
        cmocka_unit_test(test_stream_vectors),
        cmocka_unit_test(test_truncation_at_every_byte),
        cmocka_unit_test(test_bad_byte_at_every_position),
        cmocka_unit_test(test_every_split_point),
        cmocka_unit_test(test_random_garbage_between_frames),
        cmocka_unit_test(test_oversize_frames),
        cmocka_unit_test(test_zero_bytes_in_payloads),
        cmocka_unit_test(test_seq_wrap_and_lost_frames),
        cmocka_unit_test(test_two_frames_in_one_chunk),
        cmocka_unit_test(test_pack_refuses_bad_messages),
        cmocka_unit_test(test_malformed_requests_delivered_and_error_answers),
        cmocka_unit_test(test_map_messages),
        cmocka_unit_test(test_scan_chunks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
