/* SICK LMS 2xx driver: the shared vector files (CRC, requests byte-exact, streams decoded to the
 * same canonical text as host/lineloc/links/sick.py), truncation at every byte, a corrupted byte
 * at every position, garbage between frames, every split point, the session against a scripted
 * fake LMS (handshake, NAK + retry, timeouts, baud-switch order, probe, lost LRF). */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/sick_lms2xx.h"

#ifndef LLOC_SICK_VECTOR_DIR
#define LLOC_SICK_VECTOR_DIR "tests/vectors/sick" /* the tests run from the repository root */
#endif

#define LINE_MAX_CHARS 16384
#define DESC_MAX_CHARS 32768
#define STREAM_MAX 4096
#define ANGLE_TOL_RAD 1e-6
#define PI_D 3.14159265358979323846 /* PI_D is not C11 */

/* ------------------------------------------------------------------------------------------ */
/* Vector-file helpers                                                                          */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    char *col[4];
    int n;
} row_t;

static char *prv_trim(char *s)
{
    while (*s == ' ' || *s == '\t') {
        ++s;
    }
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == '\t')) {
        s[--n] = '\0';
    }
    return s;
}

/* Split a line at '|' into at most 4 trimmed columns; false for comments and blank lines. */
static bool prv_split(char *line, row_t *r)
{
    char *t = prv_trim(line);
    if (*t == '\0' || *t == '#') {
        return false;
    }
    r->n = 0;
    while (r->n < 4) {
        char *bar = strchr(t, '|');
        if (bar != NULL) {
            *bar = '\0';
        }
        r->col[r->n++] = prv_trim(t);
        if (bar == NULL) {
            break;
        }
        t = bar + 1;
    }
    return true;
}

static size_t prv_hex(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (*s != '\0') {
        if (*s == ' ' || *s == '-') {
            ++s;
            continue;
        }
        unsigned v;
        assert_int_equal(sscanf(s, "%2x", &v), 1);
        assert_true(n < cap);
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static FILE *prv_open(const char *name)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", LLOC_SICK_VECTOR_DIR, name);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fail_msg("cannot open %s (run from the repository root)", path);
    }
    return f;
}

/* ------------------------------------------------------------------------------------------ */
/* Canonical text, as sick.py describe()/describe_stream()                                      */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    char *p;
    size_t cap;
    size_t n;
} sbuf_t;

static void prv_put(sbuf_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void prv_put(sbuf_t *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const int k = vsnprintf(b->p + b->n, b->cap - b->n, fmt, ap);
    va_end(ap);
    assert_true(k >= 0 && (size_t)k < b->cap - b->n);
    b->n += (size_t)k;
}

static const char *const BEAM_NAMES[] = {"ok", "no_return", "dazzle", "too_near", "out_of_range", "error"};
static const char *const UNIT_NAMES[] = {"cm", "mm", "10cm"};

static void prv_rle_u16(sbuf_t *b, const uint16_t *v, size_t n)
{
    for (size_t i = 0; i < n;) {
        size_t j = i;
        while (j + 1 < n && v[j + 1] == v[i]) {
            ++j;
        }
        prv_put(b, "%s%u", i ? "," : "", (unsigned)v[i]);
        if (j > i) {
            prv_put(b, "*%u", (unsigned)(j - i + 1));
        }
        i = j + 1;
    }
}

static void prv_rle_beam(sbuf_t *b, const uint8_t *v, size_t n)
{
    for (size_t i = 0; i < n;) {
        size_t j = i;
        while (j + 1 < n && v[j + 1] == v[i]) {
            ++j;
        }
        assert_true(v[i] < 6);
        prv_put(b, "%s%s", i ? "," : "", BEAM_NAMES[v[i]]);
        if (j > i) {
            prv_put(b, "*%u", (unsigned)(j - i + 1));
        }
        i = j + 1;
    }
}

static lloc_scan_t g_scan; /* test-only scratch (2 KB); firmware code has no globals */

/* Every B0 the vectors decode, decoded again into the fixed-point scan type: the same status, info,
 * ranges and beam statuses (the fixed decoder shares the values step; this pins that it stays so). */
static lloc_fx_scan_t g_fx_scan;
static void prv_check_fx_twin(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg, lloc_status_t st,
                              const lloc_sick_b0_info_t *info)
{
    lloc_sick_b0_info_t fi;
    assert_int_equal(lloc_sick_decode_b0_fx(ev, cfg, 0u, &g_fx_scan, &fi), st);
    assert_memory_equal(&fi, info, sizeof fi);
    if (st == LLOC_OK) {
        assert_int_equal(g_fx_scan.n_beams, g_scan.n_beams);
        assert_memory_equal(g_fx_scan.range_mm, g_scan.range_mm, g_scan.n_beams * sizeof g_scan.range_mm[0]);
        assert_memory_equal(g_fx_scan.status, g_scan.status, g_scan.n_beams);
    }
}

static void prv_describe(sbuf_t *b, const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg)
{
    if (ev->kind == LLOC_SICK_EV_ACK) {
        prv_put(b, "ack");
        return;
    }
    if (ev->kind == LLOC_SICK_EV_NAK) {
        prv_put(b, "nak");
        return;
    }
    assert_int_equal(ev->kind, LLOC_SICK_EV_TELEGRAM);
    prv_put(b, "tg adr=0x%02X cmd=0x%02X len=%u", ev->adr, ev->cmd, ev->len);
    lloc_status_t st;
    if (ev->cmd == LLOC_SICK_REPLY_VALUES) {
        lloc_sick_b0_info_t info;
        st = lloc_sick_decode_b0(ev, cfg, 0u, &g_scan, &info);
        prv_check_fx_twin(ev, cfg, st, &info);
        if (st == LLOC_OK) {
            const long start = lround((double)g_scan.start_angle_rad * 180.0 / PI_D * 1000.0);
            const long inc = lround((double)g_scan.increment_rad * 180.0 / PI_D * 1000.0);
            prv_put(b, " n=%u units=%s status=0x%02X flags=0x%02X start_mdeg=%ld inc_mdeg=%ld mm=", info.n,
                    UNIT_NAMES[info.units], info.status.raw, info.flags_any, start, inc);
            prv_rle_u16(b, g_scan.range_mm, g_scan.n_beams);
            prv_put(b, " st=");
            prv_rle_beam(b, g_scan.status, g_scan.n_beams);
        }
    } else if (ev->cmd == LLOC_SICK_REPLY_MODE) {
        uint8_t r;
        lloc_sick_status_t ss;
        st = lloc_sick_decode_a0(ev, &r, &ss);
        if (st == LLOC_OK) {
            prv_put(b, " result=%u status=0x%02X", r, ss.raw);
        }
    } else if (ev->cmd == LLOC_SICK_REPLY_STATUS) {
        uint16_t n;
        lloc_sick_status_t ss;
        st = lloc_sick_decode_b1(ev, &n, &ss);
        if (st == LLOC_OK) {
            prv_put(b, " info_len=%u status=0x%02X", n, ss.raw);
        }
    } else if (ev->cmd == LLOC_SICK_REPLY_VARIANT) {
        lloc_sick_bb_t bb;
        st = lloc_sick_decode_bb(ev, &bb);
        if (st == LLOC_OK) {
            prv_put(b, " accepted=%d", bb.accepted ? 1 : 0);
            if (bb.has_variant) {
                prv_put(b, " angle=%u res=%u", bb.angle_deg, bb.res_cdeg);
            }
            prv_put(b, " status=0x%02X", bb.status.raw);
        }
    } else {
        prv_put(b, " data=");
        for (uint16_t i = 0; i < ev->data_len; ++i) {
            prv_put(b, "%02x", ev->data[i]);
        }
        return;
    }
    if (st != LLOC_OK) {
        assert_int_equal(st, LLOC_ERR_FORMAT);
        prv_put(b, " err=FORMAT");
    }
}

static void prv_describe_stats(sbuf_t *b, const lloc_sick_parser_stats_t *s)
{
    prv_put(b, "stats ok=%u crc=%u len=%u skip=%u ack=%u nak=%u", s->telegrams_ok, s->crc_errors, s->bad_len,
            s->skipped_bytes, s->acks, s->naks);
}

/* Feed data in chunks (chunk boundaries at cuts[0..ncuts)) and describe every event + counters. */
static void prv_describe_stream(sbuf_t *b, const uint8_t *data, size_t n, const size_t *cuts, size_t ncuts,
                                const lloc_sick_scan_cfg_t *cfg)
{
    lloc_sick_parser_t p;
    lloc_sick_parser_init(&p);
    size_t pos = 0;
    for (size_t c = 0; c <= ncuts; ++c) {
        const size_t end = c < ncuts ? cuts[c] : n;
        size_t off = pos;
        for (;;) {
            size_t used = 99999;
            const lloc_status_t st = lloc_sick_feed(&p, data + off, end - off, &used);
            assert_true(used <= end - off);
            off += used;
            if (st == LLOC_NEED_MORE) {
                assert_int_equal(off, end);
                break;
            }
            assert_int_equal(st, LLOC_FRAME_READY);
            prv_describe(b, lloc_sick_parser_event(&p), cfg);
            prv_put(b, " ; ");
        }
        pos = end;
    }
    prv_describe_stats(b, &p.stats);
}

static lloc_sick_scan_cfg_t prv_scan_cfg(const char *text)
{
    lloc_sick_scan_cfg_t c = {180u, 50u, LLOC_SICK_RANGE_8M};
    if (strcmp(text, "-") == 0) {
        return c;
    }
    unsigned a, r;
    char m[16];
    assert_int_equal(sscanf(text, "%u/%u/%15s", &a, &r, m), 3);
    c.angle_deg = (uint16_t)a;
    c.res_cdeg = (uint16_t)r;
    c.range_mode = strcmp(m, "8m") == 0 ? LLOC_SICK_RANGE_8M
                   : strcmp(m, "16m") == 0 ? LLOC_SICK_RANGE_16M
                   : strcmp(m, "32m") == 0 ? LLOC_SICK_RANGE_32M
                   : strcmp(m, "16bit") == 0 ? LLOC_SICK_RANGE_16BIT
                                            : 0xFFu;
    assert_true(c.range_mode != 0xFFu);
    return c;
}

/* ------------------------------------------------------------------------------------------ */
/* Vector files                                                                                 */
/* ------------------------------------------------------------------------------------------ */

static void test_crc_vectors(void **state)
{
    (void)state;
    FILE *f = prv_open("crc.txt");
    static char line[LINE_MAX_CHARS];
    uint8_t buf[STREAM_MAX];
    int rows = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        row_t r;
        if (!prv_split(line, &r)) {
            continue;
        }
        assert_int_equal(r.n, 3);
        const size_t n = prv_hex(r.col[1], buf, sizeof buf);
        const unsigned long want = strtoul(r.col[2], NULL, 16);
        if (lloc_sick_crc16(n ? buf : NULL, n) != want) {
            fail_msg("crc %s: got 0x%04X want 0x%04lX", r.col[0], lloc_sick_crc16(buf, n), want);
        }
        ++rows;
    }
    fclose(f);
    assert_true(rows >= 20);
}

static lloc_status_t prv_build_spec(const char *spec, uint8_t *out, size_t cap, size_t *len)
{
    char kind[16];
    unsigned a = 0, b = 0;
    assert_int_equal(sscanf(spec, "%15s", kind), 1);
    if (strcmp(kind, "status") == 0) {
        return lloc_sick_build_status(0u, out, cap, len);
    }
    if (strcmp(kind, "scan_once") == 0) {
        return lloc_sick_build_request_scan(0u, out, cap, len);
    }
    if (strcmp(kind, "variant") == 0) {
        assert_int_equal(sscanf(spec, "%*s %u %u", &a, &b), 2);
        return lloc_sick_build_variant(0u, (uint16_t)a, (uint16_t)b, out, cap, len);
    }
    if (strcmp(kind, "mode") == 0) {
        assert_int_equal(sscanf(spec, "%*s %x", &a), 1);
        return lloc_sick_build_mode(0u, (uint8_t)a, out, cap, len);
    }
    if (strcmp(kind, "baud") == 0) {
        assert_int_equal(sscanf(spec, "%*s %u", &a), 1);
        return lloc_sick_build_baud(0u, a, out, cap, len);
    }
    assert_string_equal(kind, "raw");
    int used = 0;
    assert_int_equal(sscanf(spec, "%*s %x %x%n", &a, &b, &used), 2);
    uint8_t data[64];
    const size_t n = prv_hex(spec + used, data, sizeof data);
    return lloc_sick_build((uint8_t)a, (uint8_t)b, data, n, out, cap, len);
}

static void test_request_vectors_byte_exact(void **state)
{
    (void)state;
    FILE *f = prv_open("requests.txt");
    static char line[LINE_MAX_CHARS];
    int rows = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        row_t r;
        if (!prv_split(line, &r)) {
            continue;
        }
        assert_int_equal(r.n, 3);
        uint8_t out[64], want[64];
        size_t len = 0;
        const lloc_status_t st = prv_build_spec(r.col[1], out, sizeof out, &len);
        if (strncmp(r.col[2], "ERR_", 4) == 0) {
            assert_string_equal(lloc_status_str(st) + 0, r.col[2]);
        } else {
            assert_int_equal(st, LLOC_OK);
            const size_t n = prv_hex(r.col[2], want, sizeof want);
            assert_int_equal(len, n);
            assert_memory_equal(out, want, n);
            /* too small a buffer: refused, nothing written beyond */
            uint8_t small[64];
            memset(small, 0xAA, sizeof small);
            size_t l2 = 1234;
            assert_int_equal(prv_build_spec(r.col[1], small, n - 1u, &l2), LLOC_ERR_FULL);
            assert_int_equal(l2, 1234);
        }
        ++rows;
    }
    fclose(f);
    assert_true(rows >= 18);
}

typedef void (*stream_row_fn)(const char *name, const lloc_sick_scan_cfg_t *cfg, const uint8_t *data, size_t n,
                              const char *want);

static int prv_each_stream(stream_row_fn fn)
{
    FILE *f = prv_open("streams.txt");
    static char line[LINE_MAX_CHARS];
    static uint8_t data[STREAM_MAX];
    int rows = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        row_t r;
        if (!prv_split(line, &r)) {
            continue;
        }
        assert_int_equal(r.n, 4);
        const lloc_sick_scan_cfg_t cfg = prv_scan_cfg(r.col[1]);
        const size_t n = prv_hex(r.col[2], data, sizeof data);
        fn(r.col[0], &cfg, data, n, r.col[3]);
        ++rows;
    }
    fclose(f);
    return rows;
}

static char g_desc[DESC_MAX_CHARS];

static void prv_check_text(const char *name, const char *what, const char *got, const char *want)
{
    if (strcmp(got, want) != 0) {
        fail_msg("%s (%s):\n got  %.600s\n want %.600s", name, what, got, want);
    }
}

static void prv_row_whole_and_bytewise(const char *name, const lloc_sick_scan_cfg_t *cfg, const uint8_t *data,
                                       size_t n, const char *want)
{
    sbuf_t b = {g_desc, sizeof g_desc, 0};
    prv_describe_stream(&b, data, n, NULL, 0, cfg);
    prv_check_text(name, "whole", g_desc, want);
    /* byte at a time */
    static size_t cuts[STREAM_MAX];
    for (size_t i = 0; i + 1 < n; ++i) {
        cuts[i] = i + 1;
    }
    b.n = 0;
    prv_describe_stream(&b, data, n, cuts, n ? n - 1 : 0, cfg);
    prv_check_text(name, "byte at a time", g_desc, want);
}

static void prv_row_every_split(const char *name, const lloc_sick_scan_cfg_t *cfg, const uint8_t *data, size_t n,
                                const char *want)
{
    for (size_t k = 0; k <= n; ++k) {
        sbuf_t b = {g_desc, sizeof g_desc, 0};
        prv_describe_stream(&b, data, n, &k, 1, cfg);
        if (strcmp(g_desc, want) != 0) {
            fail_msg("%s split at %zu:\n got  %.400s\n want %.400s", name, k, g_desc, want);
        }
    }
}

static void test_stream_vectors_decode(void **state)
{
    (void)state;
    assert_true(prv_each_stream(prv_row_whole_and_bytewise) >= 35);
}

static void test_stream_vectors_every_split_point(void **state)
{
    (void)state;
    assert_true(prv_each_stream(prv_row_every_split) >= 35);
}

/* ------------------------------------------------------------------------------------------ */
/* Parser robustness                                                                            */
/* ------------------------------------------------------------------------------------------ */

/* Reference telegrams and one B0 built here */
static const uint8_t A0_OK_TG[] = {0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A};

static size_t prv_b0(uint8_t *out, size_t cap, uint16_t n, uint16_t value, uint8_t units)
{
    uint8_t d[2 + 2 * 404 + 1];
    const uint16_t cw = (uint16_t)(n | ((uint16_t)units << 14));
    d[0] = (uint8_t)cw;
    d[1] = (uint8_t)(cw >> 8);
    for (uint16_t i = 0; i < n; ++i) {
        d[2 + 2 * i] = (uint8_t)(value + i);
        d[3 + 2 * i] = (uint8_t)((uint16_t)(value + i) >> 8);
    }
    d[2 + 2 * n] = 0x10;
    size_t len = 0;
    assert_int_equal(lloc_sick_build(0x80, 0xB0, d, 3u + 2u * n, out, cap, &len), LLOC_OK);
    return len;
}

typedef struct {
    int telegrams;
    int acks;
    int naks;
    uint8_t cmd[64];
    uint16_t len[64];
    uint8_t last_data[LLOC_SICK_MAX_PAYLOAD];
} collect_t;

static void prv_collect(lloc_sick_parser_t *p, const uint8_t *data, size_t n, collect_t *c)
{
    size_t off = 0;
    for (;;) {
        size_t used;
        const lloc_status_t st = lloc_sick_feed(p, data + off, n - off, &used);
        off += used;
        if (st != LLOC_FRAME_READY) {
            assert_int_equal(st, LLOC_NEED_MORE);
            assert_int_equal(off, n);
            return;
        }
        const lloc_sick_event_t *ev = lloc_sick_parser_event(p);
        if (ev->kind == LLOC_SICK_EV_ACK) {
            c->acks++;
        } else if (ev->kind == LLOC_SICK_EV_NAK) {
            c->naks++;
        } else {
            assert_true(c->telegrams < 64);
            c->cmd[c->telegrams] = ev->cmd;
            c->len[c->telegrams] = ev->len;
            memcpy(c->last_data, ev->data, ev->data_len);
            c->telegrams++;
        }
    }
}

static void test_truncation_at_every_byte(void **state)
{
    (void)state;
    static uint8_t b0[STREAM_MAX];
    const size_t nb0 = prv_b0(b0, sizeof b0, 361, 1234, LLOC_SICK_UNITS_MM);
    const struct {
        const uint8_t *p;
        size_t n;
    } tgs[] = {{A0_OK_TG, sizeof A0_OK_TG}, {b0, nb0}};
    for (size_t t = 0; t < 2; ++t) {
        for (size_t k = 0; k < tgs[t].n; ++k) {
            lloc_sick_parser_t p;
            lloc_sick_parser_init(&p);
            collect_t c = {0};
            prv_collect(&p, tgs[t].p, k, &c);
            assert_int_equal(c.telegrams, 0);
            assert_int_equal(p.stats.crc_errors + p.stats.bad_len + p.stats.skipped_bytes, 0);
            /* the rest completes it */
            prv_collect(&p, tgs[t].p + k, tgs[t].n - k, &c);
            assert_int_equal(c.telegrams, 1);
        }
    }
}

/* Corrupt one byte at every position of a telegram followed by an intact copy: the corrupt one
 * is rejected and counted, the intact one is found. */
static void test_bad_byte_at_every_position(void **state)
{
    (void)state;
    static uint8_t good[STREAM_MAX];
    static uint8_t stream[2 * STREAM_MAX];
    const size_t n = prv_b0(good, sizeof good, 181, 700, LLOC_SICK_UNITS_MM);
    const uint8_t masks[] = {0x01, 0x80, 0xFF, 0x10};
    for (size_t m = 0; m < sizeof masks; ++m) {
        for (size_t i = 0; i < n; ++i) {
            memcpy(stream, good, n);
            memcpy(stream + n, good, n);
            stream[i] ^= masks[m];
            lloc_sick_parser_t p;
            lloc_sick_parser_init(&p);
            lloc_sick_parser_set_adr_filter(&p, LLOC_SICK_ADDR_REPLY);
            collect_t c = {0};
            prv_collect(&p, stream, 2 * n, &c);
            if (c.telegrams != 1 || c.cmd[0] != 0xB0 || memcmp(c.last_data, good + 5, n - 7) != 0) {
                fail_msg("mask 0x%02X at %zu: %d telegrams", masks[m], i, c.telegrams);
            }
            /* counted as rejected: a CRC failure, a bad LEN, or (STX/ADR hit) skipped bytes */
            assert_true(p.stats.crc_errors + p.stats.bad_len >= 1u || (i <= 1 && p.stats.skipped_bytes >= 1u));
            assert_int_equal(p.stats.telegrams_ok, 1);
        }
    }
}

static void test_random_garbage_between_frames(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 42);
    static uint8_t stream[64 * STREAM_MAX];
    static uint8_t tg[STREAM_MAX];
    for (int trial = 0; trial < 50; ++trial) {
        size_t n = 0;
        int frames = 0;
        uint8_t cmds[16];
        for (int f = 0; f < 8; ++f) {
            const size_t g = (size_t)lloc_rng_range(&rng, 0, 40);
            for (size_t i = 0; i < g; ++i) {
                uint8_t b = (uint8_t)lloc_rng_range(&rng, 0, 256);
                if (b == LLOC_SICK_ACK || b == LLOC_SICK_NAK) {
                    b = 0x55;  /* they would be (correct) ACK/NAK events; counted separately below */
                }
                stream[n++] = b;
            }
            size_t k;
            if (lloc_rng_uniform(&rng) < 0.5) {
                k = prv_b0(tg, sizeof tg, 181, (uint16_t)(100 * f), LLOC_SICK_UNITS_CM);
            } else {
                memcpy(tg, A0_OK_TG, sizeof A0_OK_TG);
                k = sizeof A0_OK_TG;
            }
            memcpy(stream + n, tg, k);
            n += k;
            cmds[frames++] = tg[4];
        }
        /* the line goes on after the last frame: idle bytes complete any false candidate */
        memset(stream + n, 0, LLOC_SICK_MAX_TELEGRAM);
        n += LLOC_SICK_MAX_TELEGRAM;
        lloc_sick_parser_t p;
        lloc_sick_parser_init(&p);
        if (trial % 2 == 0) {
            lloc_sick_parser_set_adr_filter(&p, LLOC_SICK_ADDR_REPLY);
        }
        collect_t c = {0};
        /* random chunking too */
        size_t off = 0;
        while (off < n) {
            size_t ch = (size_t)lloc_rng_range(&rng, 1, 300);
            if (ch > n - off) {
                ch = n - off;
            }
            prv_collect(&p, stream + off, ch, &c);
            off += ch;
        }
        assert_int_equal(c.telegrams, frames);
        assert_memory_equal(c.cmd, cmds, (size_t)frames);
        assert_int_equal(c.acks + c.naks, 0);
    }
}

static void test_feed_api_contract(void **state)
{
    (void)state;
    lloc_sick_parser_t p;
    lloc_sick_parser_init(&p);
    size_t used = 7;
    assert_int_equal(lloc_sick_feed(NULL, A0_OK_TG, 1, &used), LLOC_ERR_ARG);
    assert_int_equal(lloc_sick_feed(&p, NULL, 1, &used), LLOC_ERR_ARG);
    assert_int_equal(lloc_sick_feed(&p, A0_OK_TG, 1, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_sick_feed(&p, NULL, 0, &used), LLOC_NEED_MORE);
    /* two telegrams in one buffer: stops right after the first */
    uint8_t two[2 * sizeof A0_OK_TG];
    memcpy(two, A0_OK_TG, sizeof A0_OK_TG);
    memcpy(two + sizeof A0_OK_TG, A0_OK_TG, sizeof A0_OK_TG);
    assert_int_equal(lloc_sick_feed(&p, two, sizeof two, &used), LLOC_FRAME_READY);
    assert_int_equal(used, sizeof A0_OK_TG);
    const lloc_sick_event_t *ev = lloc_sick_parser_event(&p);
    assert_int_equal(ev->kind, LLOC_SICK_EV_TELEGRAM);
    assert_int_equal(ev->adr, 0x80);
    assert_int_equal(ev->cmd, 0xA0);
    assert_int_equal(ev->len, 3);
    assert_int_equal(ev->data_len, 2);
    assert_int_equal(lloc_sick_feed(&p, two + used, sizeof two - used, &used), LLOC_FRAME_READY);
    assert_int_equal(used, sizeof A0_OK_TG);
    /* a telegram hidden after a false STX is found with n == 0 calls after the frame */
    lloc_sick_parser_init(&p);
    uint8_t hid[4 + 2 * sizeof A0_OK_TG];
    const uint8_t fake[] = {0x02, 0x80, 0x0C, 0x00};  /* LEN 12: swallows both copies' start */
    memcpy(hid, fake, 4);
    memcpy(hid + 4, A0_OK_TG, sizeof A0_OK_TG);
    memcpy(hid + 4 + sizeof A0_OK_TG, A0_OK_TG, sizeof A0_OK_TG);
    collect_t c = {0};
    prv_collect(&p, hid, sizeof hid, &c);
    assert_int_equal(c.telegrams, 2);
    assert_int_equal(p.stats.crc_errors, 1);
    /* flush drops a partial telegram */
    lloc_sick_parser_init(&p);
    assert_int_equal(lloc_sick_feed(&p, A0_OK_TG, 5, &used), LLOC_NEED_MORE);
    lloc_sick_parser_flush(&p);
    assert_int_equal(p.stats.flushed_bytes, 5);
    assert_int_equal(lloc_sick_feed(&p, A0_OK_TG + 5, sizeof A0_OK_TG - 5, &used), LLOC_NEED_MORE);
    assert_int_equal(p.stats.telegrams_ok, 0);
    /* oversize LEN: rejected at the header, before waiting for 32 KB */
    lloc_sick_parser_init(&p);
    const uint8_t big[] = {0x02, 0x80, 0x2D, 0x03};  /* 813 */
    assert_int_equal(lloc_sick_feed(&p, big, sizeof big, &used), LLOC_NEED_MORE);
    assert_int_equal(p.stats.bad_len, 1);
    assert_int_equal(p.fill, 0);
    const uint8_t max_ok[] = {0x02, 0x80, 0x2C, 0x03};  /* 812: accepted, waits */
    assert_int_equal(lloc_sick_feed(&p, max_ok, sizeof max_ok, &used), LLOC_NEED_MORE);
    assert_int_equal(p.stats.bad_len, 1);
    assert_int_equal(p.fill, 4);
}

/* ------------------------------------------------------------------------------------------ */
/* Decoders                                                                                     */
/* ------------------------------------------------------------------------------------------ */

/* The fixed-point geometry of every variant against the exact values (long double): within half a
 * unit of BAM32 and of Q16.48 turns, and the last beam of 180 deg / 0.5 deg lands on +pi/2 within
 * 2e-9 rad (361 steps of the rounded increment). */
static void test_b0_geometry_fx(void **state)
{
    (void)state;
    static const uint16_t variants[][2] = {{180u, 100u}, {180u, 50u}, {100u, 100u}, {100u, 50u}, {100u, 25u}};
    for (size_t v = 0; v < sizeof variants / sizeof variants[0]; ++v) {
        lloc_bam32_t start = 0;
        lloc_q16_48_t inc = 0;
        lloc_sick_geometry_fx(variants[v][0], variants[v][1], &start, &inc);
        const long double start_exact = -(long double)variants[v][0] / 720.0L * 4294967296.0L;
        const long double inc_exact = (long double)variants[v][1] / 36000.0L * 281474976710656.0L;
        assert_true(fabsl((long double)start - start_exact) <= 0.5L);
        assert_true(fabsl((long double)inc - inc_exact) <= 0.5L);
    }
    lloc_bam32_t start = 0;
    lloc_q16_48_t inc = 0;
    lloc_sick_geometry_fx(180u, 50u, &start, &inc);
    assert_int_equal(start, -(int32_t)0x40000000);  /* -pi/2 exactly */
    const long double last_turn = (long double)start / 4294967296.0L + 360.0L * (long double)inc / 281474976710656.0L;
    assert_true(fabsl(last_turn * 2.0L * 3.14159265358979323846L - 3.14159265358979323846L / 2.0L) < 2e-9L);
    assert_int_equal(lloc_sick_decode_b0_fx(NULL, &(lloc_sick_scan_cfg_t){180u, 50u, LLOC_SICK_RANGE_8M}, 0u,
                                            &g_fx_scan, NULL), LLOC_ERR_ARG);
}

static void test_b0_geometry_and_limits(void **state)
{
    (void)state;
    static uint8_t tg[STREAM_MAX];
    const size_t n = prv_b0(tg, sizeof tg, 361, 1000, LLOC_SICK_UNITS_MM);
    lloc_sick_parser_t p;
    lloc_sick_parser_init(&p);
    size_t used;
    assert_int_equal(lloc_sick_feed(&p, tg, n, &used), LLOC_FRAME_READY);
    const lloc_sick_scan_cfg_t cfg = {180u, 50u, LLOC_SICK_RANGE_8M};
    lloc_sick_b0_info_t info;
    assert_int_equal(lloc_sick_decode_b0(lloc_sick_parser_event(&p), &cfg, 777u, &g_scan, &info), LLOC_OK);
    assert_int_equal(g_scan.n_beams, 361);
    assert_int_equal(g_scan.t_us, 777u);
    assert_near(g_scan.start_angle_rad, -PI_D / 2.0, ANGLE_TOL_RAD);
    assert_near(g_scan.increment_rad, 0.5 * PI_D / 180.0, ANGLE_TOL_RAD);
    assert_near(g_scan.start_angle_rad + 360.0 * g_scan.increment_rad, PI_D / 2.0, 1e-5);
    assert_int_equal(g_scan.range_mm[0], 1000);
    assert_int_equal(g_scan.range_mm[360], 1360);
    assert_int_equal(info.n_valid, 361);
    assert_int_equal(info.code_counts[LLOC_SICK_CODE_VALID], 361);
    /* 100 deg / 0.25 deg: 401 beams from -50 deg */
    const lloc_sick_scan_cfg_t c100 = {100u, 25u, LLOC_SICK_RANGE_8M};
    assert_int_equal(lloc_sick_decode_b0(lloc_sick_parser_event(&p), &c100, 0u, &g_scan, &info), LLOC_ERR_FORMAT);
    const size_t n2 = prv_b0(tg, sizeof tg, 401, 10, LLOC_SICK_UNITS_MM);
    lloc_sick_parser_init(&p);
    assert_int_equal(lloc_sick_feed(&p, tg, n2, &used), LLOC_FRAME_READY);
    assert_int_equal(lloc_sick_decode_b0(lloc_sick_parser_event(&p), &c100, 0u, &g_scan, &info), LLOC_OK);
    assert_near(g_scan.start_angle_rad, -50.0 * PI_D / 180.0, ANGLE_TOL_RAD);
    assert_near(g_scan.increment_rad, 0.25 * PI_D / 180.0, ANGLE_TOL_RAD);
    /* n beyond LLOC_CFG_MAX_BEAMS (cannot pass the parser's LEN limit: hand-made event) */
    static uint8_t d[2 + 2 * 1023 + 1];
    memset(d, 0, sizeof d);
    const uint16_t nn = (uint16_t)(LLOC_CFG_MAX_BEAMS + 1u);
    d[0] = (uint8_t)nn;
    d[1] = (uint8_t)((nn >> 8) | 0x40u);
    lloc_sick_event_t ev = {LLOC_SICK_EV_TELEGRAM, 0x80, 0xB0, (uint16_t)(4u + 2u * nn), (uint16_t)(3u + 2u * nn), d};
    assert_int_equal(lloc_sick_decode_b0(&ev, &cfg, 0u, &g_scan, &info), LLOC_ERR_FORMAT);
    assert_int_equal(info.n, nn);
    /* bad arguments */
    assert_int_equal(lloc_sick_decode_b0(NULL, &cfg, 0u, &g_scan, &info), LLOC_ERR_ARG);
    /* no scan (both decoders share this check, prv_b0_decode): refused, the info zeroed */
    info.n = 7u;
    assert_int_equal(lloc_sick_decode_b0(&ev, &cfg, 0u, NULL, &info), LLOC_ERR_ARG);
    assert_int_equal(info.n, 0u);
    info.n = 7u;
    assert_int_equal(lloc_sick_decode_b0_fx(&ev, &cfg, 0u, NULL, &info), LLOC_ERR_ARG);
    assert_int_equal(info.n, 0u);
    const lloc_sick_scan_cfg_t bad = {180u, 25u, LLOC_SICK_RANGE_8M};
    assert_int_equal(lloc_sick_decode_b0(&ev, &bad, 0u, &g_scan, &info), LLOC_ERR_ARG);
}

static void test_value_codes_and_status(void **state)
{
    (void)state;
    const struct {
        uint16_t w;
        uint8_t mode;
        uint8_t code;
        uint16_t range;
        uint8_t flags;
    } t[] = {
        {0x1FFF, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_NOT_VALID, 0x1FFF, 0},
        {0x1FFE, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_DAZZLE, 0x1FFE, 0},
        {0x1FFD, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_OVERFLOW, 0x1FFD, 0},
        {0x1FFB, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_SN_LOW, 0x1FFB, 0},
        {0x1FFA, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_CH1_ERROR, 0x1FFA, 0},
        {0x1FF7, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_OVER_MAX, 0x1FF7, 0},
        {0x1FF6, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_VALID, 8182, 0},
        {0x3FFE, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_DAZZLE, 0x1FFE, 0x20},
        {0xE123, LLOC_SICK_RANGE_8M, LLOC_SICK_CODE_VALID, 0x0123, 0xE0},
        {0x3FFE, LLOC_SICK_RANGE_16M, LLOC_SICK_CODE_DAZZLE, 0x3FFE, 0},
        {0x1FFF, LLOC_SICK_RANGE_16M, LLOC_SICK_CODE_VALID, 0x1FFF, 0},
        {0xC010, LLOC_SICK_RANGE_16M, LLOC_SICK_CODE_VALID, 0x0010, 0xC0},
        {0x7FF7, LLOC_SICK_RANGE_32M, LLOC_SICK_CODE_OVER_MAX, 0x7FF7, 0},
        {0x8010, LLOC_SICK_RANGE_32M, LLOC_SICK_CODE_VALID, 0x0010, 0x80},
        {0xFFFF, LLOC_SICK_RANGE_16BIT, LLOC_SICK_CODE_VALID, 0xFFFF, 0},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; ++i) {
        uint16_t r = 0;
        uint8_t fl = 0xAA;
        assert_int_equal(lloc_sick_value_decode(t[i].w, t[i].mode, &r, &fl), t[i].code);
        assert_int_equal(r, t[i].range);
        assert_int_equal(fl, t[i].flags);
    }
    assert_int_equal(lloc_sick_code_beam_status(LLOC_SICK_CODE_DAZZLE), LLOC_BEAM_DAZZLE);
    assert_int_equal(lloc_sick_code_beam_status(LLOC_SICK_CODE_OVER_MAX), LLOC_BEAM_NO_RETURN);
    assert_int_equal(lloc_sick_code_beam_status(LLOC_SICK_CODE_OVERFLOW), LLOC_BEAM_ERROR);
    assert_string_equal(lloc_sick_code_str(LLOC_SICK_CODE_SN_LOW), "sn_low");
    assert_string_equal(lloc_sick_code_str(200), "?");
    lloc_sick_status_t s;
    lloc_sick_status_decode(0xC3, &s);
    assert_int_equal(s.severity, 3);
    assert_true(s.implausible);
    assert_true(s.pollution);
    lloc_sick_status_decode(0x10, &s);
    assert_int_equal(s.severity, 0);
    assert_false(s.implausible || s.pollution);
    assert_int_equal(lloc_sick_baud_from_divisor(0x19), 38400u);
    assert_int_equal(lloc_sick_baud_from_divisor(0x67), 9600u);
    assert_int_equal(lloc_sick_baud_from_divisor(0x02), 0u);
    assert_int_equal(lloc_sick_variant_beams(180, 50), 361);
    assert_int_equal(lloc_sick_variant_beams(180, 25), 0);
}

/* ------------------------------------------------------------------------------------------ */
/* Session against a scripted fake LMS                                                          */
/* ------------------------------------------------------------------------------------------ */

#define TICK_US 10000u

typedef struct {
    uint32_t baud;           /* the LMS's UART */
    bool powered;
    bool streaming;
    uint16_t beams;          /* B0 size while streaming */
    uint32_t next_scan_us;
    int nak_first[256];      /* answer the next k requests of a command with NAK */
    bool reject_variant;
    uint8_t variant_xor[4];  /* accept, but echo another angle (bytes 0..1) or resolution (2..3) */
    bool drop_mode_a0;       /* lose the A0 of the 0x24 mode change (streams anyway) */
    int requests[256];
    uint8_t out[STREAM_MAX * 2];
    size_t out_len;
    uint32_t out_baud;
    lloc_sick_parser_t rx;
} fake_lms_t;

typedef struct {
    lloc_sick_session_t s;
    lloc_sick_parser_t p;
    fake_lms_t dev;
    uint32_t host_baud;
    uint32_t now_us;
    int scans;
    int set_baud_count;
    uint32_t baud_log[16];
    uint8_t sent_log[64];    /* mode byte or cmd of every request, in order */
    int sent_count;
    bool a0_seen_before_baud_switch; /* the SET_BAUD(cfg.baud) came in the call that got the A0 */
    int errors_timeout;
    int errors_io;
    int errors_format;
} rig_t;

static void prv_dev_emit(fake_lms_t *d, const uint8_t *b, size_t n)
{
    assert_true(d->out_len + n <= sizeof d->out);
    memcpy(d->out + d->out_len, b, n);
    d->out_len += n;
    d->out_baud = d->baud;
}

static void prv_dev_reply(fake_lms_t *d, uint8_t cmd, const uint8_t *data, size_t n)
{
    uint8_t buf[STREAM_MAX];
    uint8_t dd[STREAM_MAX];
    memcpy(dd, data, n);
    dd[n] = 0x10;  /* status byte */
    size_t len;
    assert_int_equal(lloc_sick_build(0x80, cmd, dd, n + 1u, buf, sizeof buf, &len), LLOC_OK);
    prv_dev_emit(d, buf, len);
}

static void prv_dev_receive(fake_lms_t *d, const uint8_t *b, size_t n)
{
    size_t off = 0;
    for (;;) {
        size_t used;
        const lloc_status_t st = lloc_sick_feed(&d->rx, b + off, n - off, &used);
        off += used;
        if (st != LLOC_FRAME_READY) {
            break;
        }
        const lloc_sick_event_t *ev = lloc_sick_parser_event(&d->rx);
        if (ev->kind != LLOC_SICK_EV_TELEGRAM) {
            continue;
        }
        d->requests[ev->cmd]++;
        if (d->nak_first[ev->cmd] > 0) {
            d->nak_first[ev->cmd]--;
            const uint8_t nak = LLOC_SICK_NAK;
            prv_dev_emit(d, &nak, 1);
            continue;
        }
        const uint8_t ack = LLOC_SICK_ACK;
        prv_dev_emit(d, &ack, 1);
        if (ev->cmd == LLOC_SICK_CMD_STATUS) {
            const uint8_t info[20] = {'V', '0', '2', '.', '1', '0'};
            prv_dev_reply(d, 0xB1, info, sizeof info);
        } else if (ev->cmd == LLOC_SICK_CMD_VARIANT) {
            uint8_t v[5] = {d->reject_variant ? 0u : 1u, (uint8_t)(ev->data[0] ^ d->variant_xor[0]),
                            (uint8_t)(ev->data[1] ^ d->variant_xor[1]), (uint8_t)(ev->data[2] ^ d->variant_xor[2]),
                            (uint8_t)(ev->data[3] ^ d->variant_xor[3])};
            prv_dev_reply(d, 0xBB, v, 5);
        } else if (ev->cmd == LLOC_SICK_CMD_MODE) {
            const uint8_t mode = ev->data[0];
            const uint8_t ok = 0;
            const bool is_baud = mode == 0x40 || mode == 0x41 || mode == 0x42 || mode == 0x48;
            if (!(mode == LLOC_SICK_MODE_CONTINUOUS && d->drop_mode_a0)) {
                prv_dev_reply(d, 0xA0, &ok, 1);  /* at the old rate */
            }
            if (is_baud) {
                d->baud = mode == 0x40 ? 38400u : mode == 0x41 ? 19200u : mode == 0x42 ? 9600u : 500000u;
            } else if (mode == LLOC_SICK_MODE_CONTINUOUS) {
                d->streaming = true;
            }
        }
    }
}

static void prv_rig_init(rig_t *r, const lloc_sick_session_cfg_t *cfg)
{
    memset(r, 0, sizeof *r);
    assert_int_equal(lloc_sick_session_init(&r->s, cfg, &g_scan), LLOC_OK);
    lloc_sick_parser_init(&r->p);
    lloc_sick_parser_set_adr_filter(&r->p, LLOC_SICK_ADDR_REPLY);
    lloc_sick_parser_init(&r->dev.rx);
    lloc_sick_parser_set_adr_filter(&r->dev.rx, LLOC_SICK_ADDR_LMS);
    r->dev.baud = 9600u;
    r->dev.powered = true;
    r->dev.beams = 361;
    r->now_us = 5000000u;
}

static void prv_note_status(rig_t *r, lloc_status_t st)
{
    if (st == LLOC_ERR_TIMEOUT) {
        r->errors_timeout++;
    } else if (st == LLOC_ERR_IO) {
        r->errors_io++;
    } else if (st == LLOC_ERR_FORMAT) {
        r->errors_format++;
    } else {
        assert_int_equal(st, LLOC_OK);
    }
}

static void prv_do(rig_t *r, const lloc_sick_action_t *a, bool from_a0)
{
    switch (a->kind) {
    case LLOC_SICK_ACT_SEND:
        assert_true(r->sent_count < 64);
        r->sent_log[r->sent_count++] = a->tx[4] == LLOC_SICK_CMD_MODE ? a->tx[5] : a->tx[4];
        if (r->dev.powered && r->host_baud == r->dev.baud) {
            prv_dev_receive(&r->dev, a->tx, a->tx_len);
        }
        break;
    case LLOC_SICK_ACT_SET_BAUD:
        assert_true(r->set_baud_count < 16);
        r->baud_log[r->set_baud_count++] = a->baud;
        if (a->baud == r->s.cfg.baud && from_a0) {
            r->a0_seen_before_baud_switch = true;
        }
        r->host_baud = a->baud;
        lloc_sick_parser_flush(&r->p);
        break;
    case LLOC_SICK_ACT_SCAN:
        assert_non_null(a->scan);
        assert_int_equal(a->scan->n_beams, r->dev.beams);
        r->scans++;
        break;
    default:
        assert_int_equal(a->kind, LLOC_SICK_ACT_NONE);
        break;
    }
}

/* One 10 ms tick: the device's bytes reach the host (if the rates match), events go to the
 * session, then plain ticks until no action is left. */
static void prv_tick(rig_t *r)
{
    r->now_us += TICK_US;
    fake_lms_t *d = &r->dev;
    if (d->powered && d->streaming && (int32_t)(r->now_us - d->next_scan_us) >= 0) {
        static uint8_t tg[STREAM_MAX];
        const size_t n = prv_b0(tg, sizeof tg, d->beams, 2000, LLOC_SICK_UNITS_MM);
        prv_dev_emit(d, tg, n);
        d->next_scan_us = r->now_us + 200000u;
    }
    if (d->out_len > 0) {
        const size_t n = d->out_len;
        d->out_len = 0;
        if (d->out_baud == r->host_baud) {  /* else: lost at the wrong rate */
            static uint8_t copy[STREAM_MAX * 2];
            memcpy(copy, d->out, n);
            size_t off = 0;
            for (;;) {
                size_t used;
                const lloc_status_t st = lloc_sick_feed(&r->p, copy + off, n - off, &used);
                off += used;
                if (st != LLOC_FRAME_READY) {
                    break;
                }
                const lloc_sick_event_t *ev = lloc_sick_parser_event(&r->p);
                const bool is_a0 = ev->kind == LLOC_SICK_EV_TELEGRAM && ev->cmd == 0xA0;
                lloc_sick_action_t act;
                prv_note_status(r, lloc_sick_session_step(&r->s, r->now_us, ev, &act));
                prv_do(r, &act, is_a0);
                if (act.kind == LLOC_SICK_ACT_SET_BAUD) {
                    break;  /* the rest was at the old rate */
                }
            }
        }
    }
    lloc_sick_action_t act;
    int guard = 0;
    do {
        prv_note_status(r, lloc_sick_session_step(&r->s, r->now_us, NULL, &act));
        prv_do(r, &act, false);
        assert_true(++guard < 10);
    } while (act.kind != LLOC_SICK_ACT_NONE);
}

static void prv_run(rig_t *r, uint32_t dur_us)
{
    for (uint32_t t = 0; t < dur_us; t += TICK_US) {
        prv_tick(r);
    }
}

static void test_session_full_handshake(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    prv_run(&r, 3000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    /* status, variant, baud 38400, continuous: in that order, each once */
    const uint8_t want[] = {LLOC_SICK_CMD_STATUS, LLOC_SICK_CMD_VARIANT, LLOC_SICK_MODE_BAUD_38400,
                            LLOC_SICK_MODE_CONTINUOUS};
    assert_int_equal(r.sent_count, 4);
    assert_memory_equal(r.sent_log, want, 4);
    assert_int_equal(r.set_baud_count, 2);
    assert_int_equal(r.baud_log[0], 9600u);
    assert_int_equal(r.baud_log[1], 38400u);
    assert_true(r.a0_seen_before_baud_switch);
    assert_true(r.scans >= 5);
    assert_int_equal(r.s.stats.handshakes, 1);
    assert_int_equal(r.s.stats.retries + r.s.stats.timeouts + r.s.stats.failures, 0);
    assert_int_equal(r.errors_timeout + r.errors_io + r.errors_format, 0);
    assert_int_equal(r.p.stats.crc_errors, 0);
}

static void test_session_nak_then_retry(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    r.dev.nak_first[LLOC_SICK_CMD_VARIANT] = 1;
    r.dev.nak_first[LLOC_SICK_CMD_MODE] = 2;  /* the baud request twice */
    prv_run(&r, 3000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(r.s.stats.naks, 3);
    assert_int_equal(r.s.stats.retries, 3);
    assert_int_equal(r.dev.requests[LLOC_SICK_CMD_VARIANT], 2);
    assert_int_equal(r.dev.requests[LLOC_SICK_CMD_MODE], 4);  /* 3 baud + 1 continuous */
    assert_int_equal(r.s.stats.failures, 0);
    assert_true(r.scans >= 5);
}

static void test_session_nak_x3_fails(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    r.dev.nak_first[LLOC_SICK_CMD_VARIANT] = 3;
    prv_run(&r, 500000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_FAILED);
    const lloc_sick_failure_t *f = lloc_sick_session_failure(&r.s);
    assert_int_equal(f->step, LLOC_SICK_STEP_VARIANT);
    assert_int_equal(f->cause, LLOC_SICK_CAUSE_NAK);
    assert_int_equal(f->tries, 3);
    assert_int_equal(r.errors_io, 1);
    /* after restart_delay_us it starts over and gets through */
    prv_run(&r, 3000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
}

static void test_session_timeout_x3_reports_failure(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    cfg.baud = 9600u;  /* no second rate to probe */
    static rig_t r;
    prv_rig_init(&r, &cfg);
    r.dev.powered = false;
    const uint32_t t0 = r.now_us;
    while (r.errors_timeout == 0 && r.now_us - t0 < 10000000u) {
        prv_tick(&r);
    }
    assert_int_equal(r.errors_timeout, 1);
    /* three 1 s reply timeouts */
    assert_true(r.now_us - t0 >= 3000000u && r.now_us - t0 <= 3000000u + 3u * TICK_US);
    const lloc_sick_failure_t *f = lloc_sick_session_failure(&r.s);
    assert_int_equal(f->step, LLOC_SICK_STEP_STATUS);
    assert_int_equal(f->cause, LLOC_SICK_CAUSE_TIMEOUT);
    assert_int_equal(f->tries, 3);
    assert_int_equal(f->baud, 9600u);
    assert_int_equal(r.s.stats.timeouts, 3);
    assert_int_equal(r.s.stats.retries, 2);
    assert_int_equal(r.s.stats.failures, 1);
    assert_int_equal(r.sent_count, 3);
    assert_string_equal(lloc_sick_step_str(f->step), "status");
    assert_string_equal(lloc_sick_cause_str(f->cause), "timeout");
}

static void test_session_probes_configured_baud(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    /* the host restarted; the LMS kept 38400 and streams */
    r.dev.baud = 38400u;
    r.dev.streaming = true;
    prv_run(&r, 8000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(r.s.stats.failures, 0);
    assert_int_equal(r.baud_log[0], 9600u);
    assert_int_equal(r.baud_log[1], 38400u);
    assert_int_equal(r.set_baud_count, 2);
    assert_int_equal(r.dev.requests[LLOC_SICK_CMD_STATUS], 1);  /* the 3 at 9600 never arrived */
    assert_int_equal(r.s.stats.timeouts, 3);
}

static void test_session_lost_lrf_restarts(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    prv_run(&r, 3000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    /* power cut: silence, and it comes back at 9600 not streaming */
    r.dev.powered = false;
    r.dev.streaming = false;
    r.dev.baud = 9600u;
    const int scans_before = r.scans;
    prv_run(&r, 1500000u);
    assert_int_equal(r.errors_timeout, 1);
    const lloc_sick_failure_t *f = lloc_sick_session_failure(&r.s);
    assert_int_equal(f->step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(f->cause, LLOC_SICK_CAUSE_TIMEOUT);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STATUS);
    assert_int_equal(r.host_baud, 9600u);
    r.dev.powered = true;
    prv_run(&r, 4000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(r.s.stats.handshakes, 2);
    assert_true(r.scans > scans_before + 3);
}

static void test_session_bad_reply_and_format_errors(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    r.dev.reject_variant = true;
    prv_run(&r, 500000u);
    const lloc_sick_failure_t *f = lloc_sick_session_failure(&r.s);
    assert_int_equal(f->step, LLOC_SICK_STEP_VARIANT);
    assert_int_equal(f->cause, LLOC_SICK_CAUSE_BAD_REPLY);
    assert_int_equal(r.s.stats.bad_replies, 3);
    assert_int_equal(r.errors_io, 1);
    assert_int_equal(f->detail, 0);  /* the refused BB's accepted byte */
    /* accepted, but another variant echoed: each byte of angle and resolution is compared */
    for (size_t k = 0; k < 4u; ++k) {
        prv_rig_init(&r, &cfg);
        r.dev.variant_xor[k] = k % 2u == 0u ? 0x01u : 0x80u;
        prv_run(&r, 500000u);
        f = lloc_sick_session_failure(&r.s);
        assert_int_equal(f->step, LLOC_SICK_STEP_VARIANT);
        assert_int_equal(f->cause, LLOC_SICK_CAUSE_BAD_REPLY);
        assert_int_equal(f->detail, 1);  /* accepted */
        assert_int_equal(r.s.stats.bad_replies, 3);
    }
    /* the LMS sends 181-beam scans while we expect 361: refused and counted, not passed on */
    prv_rig_init(&r, &cfg);
    r.dev.beams = 181;
    prv_run(&r, 2000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(r.scans, 0);
    assert_true(r.s.stats.format_errors >= 3);
    assert_int_equal((uint32_t)r.errors_format, r.s.stats.format_errors);
}

static void test_session_lost_mode_a0_but_streaming(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    static rig_t r;
    prv_rig_init(&r, &cfg);
    r.dev.drop_mode_a0 = true;
    prv_run(&r, 3000000u);
    assert_int_equal(r.s.step, LLOC_SICK_STEP_STREAMING);
    assert_int_equal(r.s.stats.timeouts, 0);
    assert_true(r.scans >= 5);
}

static void test_session_cfg_validation(void **state)
{
    (void)state;
    lloc_sick_session_cfg_t cfg;
    lloc_sick_session_cfg_default(&cfg);
    const char *bad = "x";
    assert_int_equal(lloc_sick_session_cfg_validate(&cfg, &bad), LLOC_OK);
    assert_null(bad);
    cfg.baud = 57600u;
    assert_int_equal(lloc_sick_session_cfg_validate(&cfg, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "sick.baud");
    lloc_sick_session_cfg_default(&cfg);
    cfg.scan.res_cdeg = 25u;
    assert_int_equal(lloc_sick_session_cfg_validate(&cfg, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "sick.scan.variant");
    lloc_sick_session_cfg_default(&cfg);
    cfg.max_tries = 0u;
    assert_int_equal(lloc_sick_session_cfg_validate(&cfg, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "sick.max_tries");
    lloc_sick_session_t s;
    assert_int_equal(lloc_sick_session_init(&s, &cfg, &g_scan), LLOC_ERR_RANGE);
    lloc_sick_action_t act;
    assert_int_equal(lloc_sick_session_step(&s, 0u, NULL, &act), LLOC_ERR_STATE);
    assert_int_equal(act.kind, LLOC_SICK_ACT_NONE);
    assert_int_equal(lloc_sick_session_step(NULL, 0u, NULL, &act), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_vectors),
        cmocka_unit_test(test_request_vectors_byte_exact),
        cmocka_unit_test(test_stream_vectors_decode),
        cmocka_unit_test(test_stream_vectors_every_split_point),
        cmocka_unit_test(test_truncation_at_every_byte),
        cmocka_unit_test(test_bad_byte_at_every_position),
        cmocka_unit_test(test_random_garbage_between_frames),
        cmocka_unit_test(test_feed_api_contract),
        cmocka_unit_test(test_b0_geometry_and_limits),
        cmocka_unit_test(test_b0_geometry_fx),
        cmocka_unit_test(test_value_codes_and_status),
        cmocka_unit_test(test_session_full_handshake),
        cmocka_unit_test(test_session_nak_then_retry),
        cmocka_unit_test(test_session_nak_x3_fails),
        cmocka_unit_test(test_session_timeout_x3_reports_failure),
        cmocka_unit_test(test_session_probes_configured_baud),
        cmocka_unit_test(test_session_lost_lrf_restarts),
        cmocka_unit_test(test_session_bad_reply_and_format_errors),
        cmocka_unit_test(test_session_lost_mode_a0_but_streaming),
        cmocka_unit_test(test_session_cfg_validation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
