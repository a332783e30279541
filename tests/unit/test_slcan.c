/* slcan: the frame encoder against hand-written Lawicel lines, the byte-at-a-time parser (every
 * command, 11/29-bit ids, remote frames, dlc 0..8, bad hex, too-long lines, garbage, any
 * chunking), and the adapter state machine (replies and state rules of a Lawicel adapter). */
#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "slcan.h"

/* Feed a whole string; return the status of the last byte and count FRAME_READY results. */
static lloc_status_t prv_feed(lloc_slcan_rx_t *rx, const char *s, size_t n, int *ready)
{
    lloc_status_t last = LLOC_NEED_MORE;
    for (size_t i = 0; i < n; i++) {
        last = lloc_slcan_rx_byte(rx, (uint8_t)s[i]);
        if (last == LLOC_FRAME_READY && ready != NULL) {
            (*ready)++;
        }
    }
    return last;
}

static lloc_status_t prv_line(lloc_slcan_rx_t *rx, const char *s)
{
    return prv_feed(rx, s, strlen(s), NULL);
}

static void prv_encode_str(const lloc_slcan_frame_t *f, bool ts, uint16_t ts_ms, char *out, size_t cap)
{
    size_t len = 0;
    assert_int_equal(lloc_slcan_encode(f, ts, ts_ms, out, cap - 1, &len), LLOC_OK);
    out[len] = '\0';
}

static void test_encode_hand_vectors(void **state)
{
    (void)state;
    char s[64];
    lloc_slcan_frame_t f = {.id = 0x123, .ext = false, .rtr = false, .dlc = 8, .data = {1, 2, 3, 4, 5, 6, 7, 8}};
    prv_encode_str(&f, false, 0, s, sizeof(s));
    assert_string_equal(s, "t12380102030405060708\r");

    lloc_slcan_frame_t e = {.id = 0x1ABCDEF, .ext = true, .dlc = 2, .data = {0xDE, 0xAD}};
    prv_encode_str(&e, false, 0, s, sizeof(s));
    assert_string_equal(s, "T01ABCDEF2DEAD\r");

    lloc_slcan_frame_t r = {.id = 0x7FF, .rtr = true, .dlc = 4, .data = {9, 9, 9, 9}};
    prv_encode_str(&r, false, 0, s, sizeof(s));
    assert_string_equal(s, "r7FF4\r"); /* remote: dlc, no data */

    lloc_slcan_frame_t R = {.id = 0x1FFFFFFF, .ext = true, .rtr = true, .dlc = 0};
    prv_encode_str(&R, false, 0, s, sizeof(s));
    assert_string_equal(s, "R1FFFFFFF0\r");

    lloc_slcan_frame_t z = {.id = 0x000, .dlc = 0};
    prv_encode_str(&z, true, 0xEA5F, s, sizeof(s)); /* 59999 = 0xEA5F: the largest timestamp */
    assert_string_equal(s, "t0000EA5F\r");
    prv_encode_str(&z, true, 60000, s, sizeof(s)); /* wraps at one minute */
    assert_string_equal(s, "t00000000\r");
    lloc_slcan_frame_t one = {.id = 0x010, .dlc = 1, .data = {0xab}};
    prv_encode_str(&one, true, 1000, s, sizeof(s)); /* 1000 ms = 0x03E8 */
    assert_string_equal(s, "t0101AB03E8\r");
}

static void test_encode_refusals(void **state)
{
    (void)state;
    char s[64];
    size_t len = 99;
    lloc_slcan_frame_t f = {.id = 0x800, .dlc = 0};
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, sizeof(s), &len), LLOC_ERR_ARG); /* > 11 bit */
    f.id = 0x20000000u;
    f.ext = true;
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, sizeof(s), &len), LLOC_ERR_ARG); /* > 29 bit */
    f.id = 1;
    f.dlc = 9;
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, sizeof(s), &len), LLOC_ERR_ARG);
    f.dlc = 8;
    f.ext = false;
    /* "t001" + 1 + 16 + CR = 22 characters */
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, 21, &len), LLOC_ERR_FULL);
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, 22, &len), LLOC_OK);
    assert_int_equal(len, 22);
    assert_int_equal(lloc_slcan_encode(&f, true, 0, s, 25, &len), LLOC_ERR_FULL);
    assert_int_equal(lloc_slcan_encode(NULL, false, 0, s, sizeof(s), &len), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_encode(&f, false, 0, NULL, sizeof(s), &len), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_encode(&f, false, 0, s, sizeof(s), NULL), LLOC_ERR_ARG);
    /* the longest line fits LLOC_SLCAN_MAX_ENCODED */
    lloc_slcan_frame_t big = {.id = 0x1FFFFFFF, .ext = true, .dlc = 8};
    assert_int_equal(lloc_slcan_encode(&big, true, 1, s, LLOC_SLCAN_MAX_ENCODED, &len), LLOC_OK);
    assert_int_equal(len, LLOC_SLCAN_MAX_ENCODED);
}

static void test_parse_every_dlc_std_and_ext(void **state)
{
    (void)state;
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    for (uint8_t dlc = 0; dlc <= 8; dlc++) {
        for (int ext = 0; ext <= 1; ext++) {
            char line[64];
            int k = snprintf(line, sizeof(line), ext ? "T%08X%u" : "t%03X%u", ext ? 0x1234567u + dlc : 0x100u + dlc,
                             dlc);
            for (uint8_t i = 0; i < dlc; i++) {
                k += snprintf(line + k, sizeof(line) - (size_t)k, "%02x", (unsigned)(0xA0u + i)); /* lower case */
            }
            (void)snprintf(line + k, sizeof(line) - (size_t)k, "\r");
            assert_int_equal(prv_line(&rx, line), LLOC_FRAME_READY);
            assert_int_equal(rx.cmd.kind, LLOC_SLCAN_CMD_FRAME);
            assert_int_equal(rx.cmd.frame.ext, ext);
            assert_false(rx.cmd.frame.rtr);
            assert_false(rx.cmd.has_ts);
            assert_int_equal(rx.cmd.frame.id, ext ? 0x1234567u + dlc : 0x100u + dlc);
            assert_int_equal(rx.cmd.frame.dlc, dlc);
            for (uint8_t i = 0; i < dlc; i++) {
                assert_int_equal(rx.cmd.frame.data[i], 0xA0u + i);
            }
            /* the encoder writes the same frame back, upper case */
            char out[64];
            prv_encode_str(&rx.cmd.frame, false, 0, out, sizeof(out));
            for (char *p = line; *p; p++) {
                if (*p >= 'a' && *p <= 'f') {
                    *p = (char)(*p - 'a' + 'A');
                }
            }
            assert_string_equal(out, line);
        }
    }
    assert_int_equal(rx.cnt.lines_ok, 18);
    assert_int_equal(rx.cnt.bad, 0);
}

static void test_parse_remote_and_timestamp(void **state)
{
    (void)state;
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    assert_int_equal(prv_line(&rx, "r7FF8\r"), LLOC_FRAME_READY);
    assert_true(rx.cmd.frame.rtr);
    assert_false(rx.cmd.frame.ext);
    assert_int_equal(rx.cmd.frame.id, 0x7FF);
    assert_int_equal(rx.cmd.frame.dlc, 8);
    assert_int_equal(prv_line(&rx, "R000000010\r"), LLOC_FRAME_READY);
    assert_true(rx.cmd.frame.rtr);
    assert_true(rx.cmd.frame.ext);
    assert_int_equal(rx.cmd.frame.id, 1);
    assert_int_equal(rx.cmd.frame.dlc, 0);
    /* timestamps: 4 hex digits after the data */
    assert_int_equal(prv_line(&rx, "t1232BEEF1234\r"), LLOC_FRAME_READY);
    assert_true(rx.cmd.has_ts);
    assert_int_equal(rx.cmd.arg, 0x1234);
    assert_int_equal(rx.cmd.frame.data[0], 0xBE);
    assert_int_equal(rx.cmd.frame.data[1], 0xEF);
    assert_int_equal(prv_line(&rx, "r1230ABCD\r"), LLOC_FRAME_READY);
    assert_true(rx.cmd.has_ts);
    assert_int_equal(rx.cmd.arg, 0xABCD);
}

static void test_parse_bad_frames(void **state)
{
    (void)state;
    static const char *const bad[] = {
        "t12\r",              /* short id */
        "t123\r",             /* no dlc */
        "t1239\r",            /* dlc 9 */
        "t123A\r",            /* dlc not a digit */
        "t1232AB\r",          /* one byte missing */
        "t1232ABCDE\r",       /* one digit too many (neither data nor data + timestamp) */
        "t1231G0\r",          /* bad hex in data */
        "t12G0\r",            /* bad hex in id */
        "t8000\r",            /* 11-bit id > 0x7FF */
        "T200000000\r",       /* 29-bit id > 0x1FFFFFFF */
        "T1234567\r",         /* short ext id */
        "T123456781\r",       /* data missing */
        "r1231AB\r",          /* remote with data */
        "t1230 \r",           /* trailing space */
        "t1231ABXYZW\r",      /* bad timestamp hex */
        "S9\r", "S\r", "S10\r", "sGG00\r", "s123\r", "Z2\r", "Z\r", "M1234\r", "m1234567G\r",
        "O1\r", "C \r", "V1\r", "N0\r", "F?\r",
        "1\r", "?\r", " O\r", "#\r",
    };
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
        const lloc_status_t st = prv_line(&rx, bad[i]);
        if (st != LLOC_ERR_FORMAT) {
            fail_msg("line %zu '%s': status %d, expected ERR_FORMAT", i, bad[i], (int)st);
        }
    }
    assert_int_equal(rx.cnt.bad, sizeof(bad) / sizeof(bad[0]));
    assert_int_equal(rx.cnt.lines_ok, 0);
    /* the parser is fine afterwards */
    assert_int_equal(prv_line(&rx, "O\r"), LLOC_FRAME_READY);
    assert_int_equal(rx.cmd.kind, LLOC_SLCAN_CMD_OPEN);
}

static void test_parse_every_command(void **state)
{
    (void)state;
    static const struct {
        const char *line;
        lloc_slcan_cmd_kind_t kind;
        uint32_t arg;
    } cmds[] = {
        {"\r", LLOC_SLCAN_CMD_EMPTY, 0},
        {"S0\r", LLOC_SLCAN_CMD_BITRATE, 0},
        {"S4\r", LLOC_SLCAN_CMD_BITRATE, 4},
        {"S6\r", LLOC_SLCAN_CMD_BITRATE, 6},
        {"S8\r", LLOC_SLCAN_CMD_BITRATE, 8},
        {"s031C\r", LLOC_SLCAN_CMD_BTR, 0x031C},
        {"s4f1c\r", LLOC_SLCAN_CMD_BTR, 0x4F1C},
        {"O\r", LLOC_SLCAN_CMD_OPEN, 0},
        {"L\r", LLOC_SLCAN_CMD_LISTEN, 0},
        {"C\r", LLOC_SLCAN_CMD_CLOSE, 0},
        {"F\r", LLOC_SLCAN_CMD_STATUS, 0},
        {"V\r", LLOC_SLCAN_CMD_VERSION, 0},
        {"v\r", LLOC_SLCAN_CMD_FW_VERSION, 0},
        {"N\r", LLOC_SLCAN_CMD_SERIAL, 0},
        {"Z0\r", LLOC_SLCAN_CMD_TIMESTAMP, 0},
        {"Z1\r", LLOC_SLCAN_CMD_TIMESTAMP, 1},
        {"M00000000\r", LLOC_SLCAN_CMD_ACC_CODE, 0},
        {"mFFFFFFFF\r", LLOC_SLCAN_CMD_ACC_MASK, 0xFFFFFFFFu},
        {"X1\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'X'},
        {"P\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'P'},
        {"A\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'A'},
        {"U1\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'U'},
        {"Q1\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'Q'},
        {"d1231AA\r", LLOC_SLCAN_CMD_UNSUPPORTED, 'd'}, /* CAN FD: not ours */
        {"O\r\n", LLOC_SLCAN_CMD_OPEN, 0},              /* CR LF host: the LF is ignored */
    };
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    for (size_t i = 0; i < sizeof(cmds) / sizeof(cmds[0]); i++) {
        int ready = 0;
        (void)prv_feed(&rx, cmds[i].line, strlen(cmds[i].line), &ready);
        if (ready != 1 || rx.cmd.kind != cmds[i].kind || rx.cmd.arg != cmds[i].arg) {
            fail_msg("command %zu: ready %d kind %d arg %u", i, ready, (int)rx.cmd.kind, (unsigned)rx.cmd.arg);
        }
    }
    assert_int_equal(rx.cnt.lines_ok, sizeof(cmds) / sizeof(cmds[0]));
}

static void test_too_long_and_garbage(void **state)
{
    (void)state;
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    char lng[200];
    memset(lng, 'A', sizeof(lng));
    lng[0] = 't';
    lng[sizeof(lng) - 1] = '\r';
    assert_int_equal(prv_feed(&rx, lng, sizeof(lng), NULL), LLOC_ERR_FULL);
    assert_int_equal(rx.cnt.too_long, 1);
    /* exactly LLOC_SLCAN_MAX_LINE characters is allowed: T + 8 + 1 + 16 + 4 */
    assert_int_equal(prv_line(&rx, "T1FFFFFFF81122334455667788EA5F\r"), LLOC_FRAME_READY);
    assert_int_equal(rx.cmd.frame.data[7], 0x88);
    assert_int_equal(rx.cmd.arg, 0xEA5F);
    /* one more is too long */
    assert_int_equal(prv_line(&rx, "T1FFFFFFF81122334455667788EA5F0\r"), LLOC_ERR_FULL);
    assert_int_equal(rx.cnt.too_long, 2);
    /* control bytes and non-ASCII inside a line make it bad; the next line is fine */
    const char g1[] = {'t', '1', '2', '3', 0x00, '0', '\r'};
    assert_int_equal(prv_feed(&rx, g1, sizeof(g1), NULL), LLOC_ERR_FORMAT);
    const char g2[] = {(char)0xFF, 'O', '\r'};
    assert_int_equal(prv_feed(&rx, g2, sizeof(g2), NULL), LLOC_ERR_FORMAT);
    const char g3[] = {'C', 0x07, '\r'};
    assert_int_equal(prv_feed(&rx, g3, sizeof(g3), NULL), LLOC_ERR_FORMAT);
    assert_int_equal(rx.cnt.bad, 3);
    assert_int_equal(prv_line(&rx, "C\r"), LLOC_FRAME_READY);
    /* random garbage never crashes and every CR ends exactly one line */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 42);
    uint32_t crs = 0;
    const lloc_slcan_counters_t before = rx.cnt;
    for (int i = 0; i < 100000; i++) {
        const uint8_t b = (uint8_t)(lloc_rng_uniform(&rng) * 256.0);
        crs += (b == LLOC_SLCAN_CR) ? 1u : 0u;
        const lloc_status_t st = lloc_slcan_rx_byte(&rx, b);
        assert_true(st == LLOC_NEED_MORE || st == LLOC_FRAME_READY || st == LLOC_ERR_FORMAT || st == LLOC_ERR_FULL);
        assert_true(rx.n <= LLOC_SLCAN_MAX_LINE);
    }
    const uint32_t lines = (rx.cnt.lines_ok - before.lines_ok) + (rx.cnt.bad - before.bad) +
                           (rx.cnt.too_long - before.too_long);
    assert_int_equal(lines, crs);
    assert_int_equal(rx.cnt.bytes - before.bytes, 100000);
    assert_int_equal(lloc_slcan_rx_byte(NULL, 'x'), LLOC_ERR_ARG);
    lloc_slcan_cmd_t cmd;
    assert_int_equal(lloc_slcan_parse_line(NULL, 1, &cmd), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_parse_line("O", 1, NULL), LLOC_ERR_ARG);
}

static void test_byte_at_a_time_equals_whole(void **state)
{
    (void)state;
    /* a stream of python-can's opening sequence, frames and commands */
    static const char stream[] = "C\rS6\r\rO\rO\rt1233112233\rT1ABCDEF02DEAD\rr7FF4\rV\rN\rt12\rF\r";
    static const lloc_slcan_cmd_kind_t expect[] = {
        LLOC_SLCAN_CMD_CLOSE, LLOC_SLCAN_CMD_BITRATE, LLOC_SLCAN_CMD_EMPTY,   LLOC_SLCAN_CMD_OPEN,
        LLOC_SLCAN_CMD_OPEN,  LLOC_SLCAN_CMD_FRAME,   LLOC_SLCAN_CMD_FRAME,   LLOC_SLCAN_CMD_FRAME,
        LLOC_SLCAN_CMD_VERSION, LLOC_SLCAN_CMD_SERIAL, LLOC_SLCAN_CMD_STATUS,
    };
    lloc_slcan_rx_t rx;
    lloc_slcan_rx_init(&rx);
    size_t k = 0;
    int bad = 0;
    for (size_t i = 0; i < sizeof(stream) - 1; i++) {
        const lloc_status_t st = lloc_slcan_rx_byte(&rx, (uint8_t)stream[i]);
        if (st == LLOC_FRAME_READY) {
            assert_true(k < sizeof(expect) / sizeof(expect[0]));
            assert_int_equal(rx.cmd.kind, expect[k]);
            if (k == 6) {
                assert_int_equal(rx.cmd.frame.id, 0x1ABCDEF0); /* "1ABCDEF0", dlc 2 */
                assert_true(rx.cmd.frame.ext);
                assert_int_equal(rx.cmd.frame.dlc, 2);
            }
            k++;
        } else if (st == LLOC_ERR_FORMAT) {
            bad++;
        } else {
            assert_int_equal(st, LLOC_NEED_MORE);
            assert_true(stream[i] != '\r');
        }
    }
    assert_int_equal(k, sizeof(expect) / sizeof(expect[0]));
    assert_int_equal(bad, 1); /* "t12" */
}

static const lloc_slcan_adapter_cfg_t prv_cfg = {.version = "1006", .fw_version = "0600", .serial = "LL01"};

/* Run one line through parser + adapter, return the reply as a string. */
static const char *prv_ask(lloc_slcan_rx_t *rx, lloc_slcan_adapter_t *ad, const char *line, bool *to_bus)
{
    static char reply[LLOC_SLCAN_MAX_ENCODED + 1];
    size_t len = 0;
    bool tb = false;
    const lloc_status_t st = prv_line(rx, line);
    if (st == LLOC_FRAME_READY) {
        assert_int_equal(lloc_slcan_adapter_handle(ad, &rx->cmd, reply, LLOC_SLCAN_MAX_ENCODED, &len, &tb), LLOC_OK);
    } else {
        assert_true(st == LLOC_ERR_FORMAT || st == LLOC_ERR_FULL);
        assert_int_equal(lloc_slcan_adapter_reject(ad, reply, LLOC_SLCAN_MAX_ENCODED, &len), LLOC_OK);
    }
    reply[len] = '\0';
    if (to_bus != NULL) {
        *to_bus = tb;
    }
    return reply;
}

static void test_adapter_python_can_session(void **state)
{
    (void)state;
    lloc_slcan_rx_t rx;
    lloc_slcan_adapter_t ad;
    lloc_slcan_rx_init(&rx);
    assert_int_equal(lloc_slcan_adapter_init(&ad, &prv_cfg), LLOC_OK);
    bool tb = true;
    /* python-can with bitrate=500000: C, S6, an empty line, O, O */
    assert_string_equal(prv_ask(&rx, &ad, "C\r", NULL), "\a"); /* not open */
    assert_string_equal(prv_ask(&rx, &ad, "S6\r", NULL), "\r");
    assert_int_equal(ad.bitrate, 6);
    assert_string_equal(prv_ask(&rx, &ad, "\r", NULL), "\r");
    assert_false(ad.open);
    /* a frame before open is refused */
    assert_string_equal(prv_ask(&rx, &ad, "t1230\r", &tb), "\a");
    assert_false(tb);
    assert_int_equal(ad.cnt.frames_refused, 1);
    assert_string_equal(prv_ask(&rx, &ad, "O\r", NULL), "\r");
    assert_true(ad.open);
    assert_string_equal(prv_ask(&rx, &ad, "O\r", NULL), "\a"); /* already open */
    assert_string_equal(prv_ask(&rx, &ad, "S4\r", NULL), "\a"); /* bitrate only while closed */
    assert_int_equal(ad.bitrate, 6);
    assert_string_equal(prv_ask(&rx, &ad, "Z1\r", NULL), "\a");
    /* frames go to the bus: z for 11-bit, Z for 29-bit */
    assert_string_equal(prv_ask(&rx, &ad, "t1233112233\r", &tb), "z\r");
    assert_true(tb);
    assert_int_equal(rx.cmd.frame.id, 0x123);
    assert_string_equal(prv_ask(&rx, &ad, "T1ABCDEF02DEAD\r", &tb), "Z\r");
    assert_true(tb);
    assert_string_equal(prv_ask(&rx, &ad, "r7FF4\r", &tb), "z\r");
    assert_true(tb);
    assert_int_equal(ad.cnt.frames_to_bus, 3);
    /* identity and status */
    assert_string_equal(prv_ask(&rx, &ad, "V\r", NULL), "V1006\r");
    assert_string_equal(prv_ask(&rx, &ad, "v\r", NULL), "v0600\r");
    assert_string_equal(prv_ask(&rx, &ad, "N\r", NULL), "NLL01\r");
    ad.status_flags = LLOC_SLCAN_F_OVERRUN | LLOC_SLCAN_F_RX_FULL;
    assert_string_equal(prv_ask(&rx, &ad, "F\r", NULL), "F09\r");
    assert_string_equal(prv_ask(&rx, &ad, "F\r", NULL), "F00\r"); /* cleared by reading */
    /* malformed / unsupported / too long: BEL */
    const uint32_t errs = ad.cnt.cmd_errors;
    assert_string_equal(prv_ask(&rx, &ad, "t12\r", &tb), "\a");
    assert_false(tb);
    assert_string_equal(prv_ask(&rx, &ad, "X1\r", NULL), "\a");
    assert_string_equal(prv_ask(&rx, &ad, "t1238000000000000000000000000000000\r", NULL), "\a");
    assert_int_equal(ad.cnt.cmd_errors, errs + 3);
    /* close; then F is refused, C again refused, Z/S/M/m/s accepted */
    assert_string_equal(prv_ask(&rx, &ad, "C\r", NULL), "\r");
    assert_false(ad.open);
    assert_string_equal(prv_ask(&rx, &ad, "F\r", NULL), "\a");
    assert_string_equal(prv_ask(&rx, &ad, "Z1\r", NULL), "\r");
    assert_true(ad.timestamps);
    assert_string_equal(prv_ask(&rx, &ad, "s031C\r", NULL), "\r");
    assert_int_equal(ad.btr, 0x031C);
    assert_int_equal(ad.bitrate, LLOC_SLCAN_BITRATE_NONE);
    assert_string_equal(prv_ask(&rx, &ad, "M12345678\r", NULL), "\r");
    assert_string_equal(prv_ask(&rx, &ad, "m87654321\r", NULL), "\r");
    assert_int_equal(ad.acc_code, 0x12345678u);
    assert_int_equal(ad.acc_mask, 0x87654321u);
    assert_string_equal(prv_ask(&rx, &ad, "V\r", NULL), "V1006\r"); /* identity while closed too */
}

static void test_adapter_listen_only_and_from_bus(void **state)
{
    (void)state;
    lloc_slcan_rx_t rx;
    lloc_slcan_adapter_t ad;
    lloc_slcan_rx_init(&rx);
    assert_int_equal(lloc_slcan_adapter_init(&ad, &prv_cfg), LLOC_OK);
    char line[LLOC_SLCAN_MAX_ENCODED + 1];
    size_t len = 0;
    const lloc_slcan_frame_t f = {.id = 0x180, .dlc = 3, .data = {0x11, 0x22, 0x33}};
    /* closed: nothing goes to the host */
    assert_int_equal(lloc_slcan_adapter_from_bus(&ad, &f, 0, line, sizeof(line), &len), LLOC_ERR_STATE);
    bool tb = true;
    assert_string_equal(prv_ask(&rx, &ad, "L\r", NULL), "\r");
    assert_true(ad.open);
    assert_true(ad.listen_only);
    assert_string_equal(prv_ask(&rx, &ad, "t1230\r", &tb), "\a"); /* listen-only: no transmit */
    assert_false(tb);
    assert_int_equal(lloc_slcan_adapter_from_bus(&ad, &f, 5, line, LLOC_SLCAN_MAX_ENCODED, &len), LLOC_OK);
    line[len] = '\0';
    assert_string_equal(line, "t1803112233\r");
    assert_string_equal(prv_ask(&rx, &ad, "C\r", NULL), "\r");
    assert_false(ad.listen_only);
    assert_string_equal(prv_ask(&rx, &ad, "Z1\r", NULL), "\r");
    assert_string_equal(prv_ask(&rx, &ad, "O\r", NULL), "\r");
    assert_false(ad.listen_only);
    /* with timestamps: ms modulo 60000 appended (61234 ms -> 1234 = 0x04D2) */
    assert_int_equal(lloc_slcan_adapter_from_bus(&ad, &f, 61234, line, LLOC_SLCAN_MAX_ENCODED, &len), LLOC_OK);
    line[len] = '\0';
    assert_string_equal(line, "t180311223304D2\r");
    /* refusals */
    lloc_slcan_cmd_t cmd;
    memset(&cmd, 0, sizeof(cmd));
    assert_int_equal(lloc_slcan_adapter_handle(&ad, &cmd, line, LLOC_SLCAN_MAX_ENCODED - 1, &len, &tb), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_adapter_handle(NULL, &cmd, line, sizeof(line), &len, &tb), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_adapter_reject(&ad, line, 0, &len), LLOC_ERR_ARG);
    const lloc_slcan_adapter_cfg_t no_serial = {.version = "1", .fw_version = "2", .serial = NULL};
    assert_int_equal(lloc_slcan_adapter_init(&ad, &no_serial), LLOC_ERR_ARG);
    assert_int_equal(lloc_slcan_adapter_init(NULL, &prv_cfg), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_encode_hand_vectors),
        cmocka_unit_test(test_encode_refusals),
        cmocka_unit_test(test_parse_every_dlc_std_and_ext),
        cmocka_unit_test(test_parse_remote_and_timestamp),
        cmocka_unit_test(test_parse_bad_frames),
        cmocka_unit_test(test_parse_every_command),
        cmocka_unit_test(test_too_long_and_garbage),
        cmocka_unit_test(test_byte_at_a_time_equals_whole),
        cmocka_unit_test(test_adapter_python_can_session),
        cmocka_unit_test(test_adapter_listen_only_and_from_bus),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
