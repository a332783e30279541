/* The firmware application against a fake HAL (tests/unit/support/fake_hal.h), a small LMS 2xx
 * emulator (answers the handshake, streams B0 telegrams), a camera node on CAN and a host on the
 * hostlink. Checks the cycle grid, the per-cycle hostlink contract (docs/sil.md: a replay of the
 * capture through lloc_loc_step reproduces every Pose bit for bit), the LRF session (handshake
 * bytes as published, unplug/replug, corrupted bytes), headings (lost, stale, superseded),
 * parameters over the hostlink and CAN (refusals keep the old value, live vs restart), and
 * config save/load/reset through the flash. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fake_hal.h"
#include "../../firmware/app/src/app_priv.h" /* lloc_app_hl_send: the output queue on its own */
#include "lineloc/app.h"
#include "lineloc/config_store.h"
#include "lineloc/hostlink.h"
#include "lineloc/can_msgs.h"
#include "lineloc/lineloc_can.h"
#include "lineloc/localizer.h"
#include "lineloc/params.h"
#include "lineloc/sick_lms2xx.h"

static lloc_app_t g_app;

/* ---- the world: a 5 m x 4 m room, the robot drives along x ------------------------------- */

#define ROOM_HX 2.5
#define ROOM_HY 2.0
#define PI_D 3.14159265358979323846
#define TICKS_PER_M (2048.0 / (PI_D * 0.10))

typedef struct {
    double v_m_s;
    double x0_m;
} world_t;

static double world_x(const world_t *w, uint64_t t_us) { return w->x0_m + w->v_m_s * (double)t_us * 1e-6; }

/* Range from (x, 0) along bearing a (robot heading 0) to the room's walls, mm. */
static uint16_t world_range_mm(double x, double a)
{
    const double c = cos(a), s = sin(a);
    double best = 1e9;
    if (c > 1e-12) best = fmin(best, (ROOM_HX - x) / c);
    if (c < -1e-12) best = fmin(best, (-ROOM_HX - x) / c);
    if (s > 1e-12) best = fmin(best, ROOM_HY / s);
    if (s < -1e-12) best = fmin(best, -ROOM_HY / s);
    return (uint16_t)lround(best * 1000.0);
}

/* ---- the LMS 2xx emulator ---------------------------------------------------------------- */

#define MAX_SENT 4096

typedef struct {
    bool plugged;
    uint32_t baud;            /* the LMS's own rate */
    bool streaming;
    uint64_t next_scan_us;
    lloc_sick_parser_t rxp;   /* host requests */
    uint32_t n_status, n_variant, n_baud, n_mode;
    uint8_t req_log[8192];    /* request bytes it heard */
    size_t req_len;
    /* faults for the next telegrams */
    size_t garbage_before;    /* random bytes before each telegram */
    uint32_t corrupt_every;   /* flip a byte in every n-th telegram (0 = never) */
    lloc_rng_t rng;
    /* what it sent: arrival time and CRC of the value words of every good B0 */
    uint64_t sent_t[MAX_SENT];
    uint32_t sent_crc[MAX_SENT];
    size_t n_sent_good;
    size_t n_sent_bad;
    uint32_t seq;
} lms_t;

static void lms_init(lms_t *l)
{
    memset(l, 0, sizeof *l);
    l->plugged = true;
    l->baud = 9600u;
    lloc_sick_parser_init(&l->rxp);
    lloc_sick_parser_set_adr_filter(&l->rxp, 0x00u);
    lloc_rng_seed(&l->rng, 42u);
}

static void lms_reply(uint8_t cmd, const uint8_t *data, size_t n)
{
    uint8_t out[LLOC_SICK_MAX_TELEGRAM];
    size_t len = 0;
    const uint8_t ack = LLOC_SICK_ACK;
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_LRF, &ack, 1));
    assert_int_equal(lloc_sick_build(0x80u, cmd, data, n, out, sizeof out, &len), LLOC_OK);
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_LRF, out, len));
}

static void lms_request(lms_t *l, const lloc_sick_event_t *ev)
{
    if (ev->kind != LLOC_SICK_EV_TELEGRAM) {
        return;
    }
    switch (ev->cmd) {
    case LLOC_SICK_CMD_STATUS: {
        l->n_status++;
        const uint8_t d[] = {0x01u, 0x10u};
        lms_reply(LLOC_SICK_REPLY_STATUS, d, sizeof d);
        break;
    }
    case LLOC_SICK_CMD_VARIANT: {
        l->n_variant++;
        const uint8_t d[] = {0x01u, ev->data[0], ev->data[1], ev->data[2], ev->data[3], 0x10u};
        lms_reply(LLOC_SICK_REPLY_VARIANT, d, sizeof d);
        break;
    }
    case LLOC_SICK_CMD_MODE: {
        const uint8_t mode = ev->data[0];
        const uint8_t d[] = {0x00u, 0x10u};
        lms_reply(LLOC_SICK_REPLY_MODE, d, sizeof d);  /* at the old rate */
        if (mode == LLOC_SICK_MODE_CONTINUOUS) {
            l->n_mode++;
            l->streaming = true;
        } else {
            l->n_baud++;
            l->baud = mode == LLOC_SICK_MODE_BAUD_500K ? 500000u : mode == LLOC_SICK_MODE_BAUD_38400 ? 38400u
                      : mode == LLOC_SICK_MODE_BAUD_19200 ? 19200u : 9600u;
        }
        break;
    }
    default:
        break;
    }
}

/* One B0 telegram of 361 beams (180 deg / 0.5 deg, mm) rendered at x. */
static void lms_scan(lms_t *l, uint64_t now, double x)
{
    uint8_t data[2 + 2 * 361 + 1];
    uint16_t words[361];
    const uint16_t count = (uint16_t)(361u | (LLOC_SICK_UNITS_MM << 14));
    data[0] = (uint8_t)(count & 0xFFu);
    data[1] = (uint8_t)(count >> 8);
    for (unsigned i = 0; i < 361u; ++i) {
        const double a = -PI_D / 2.0 + (double)i * PI_D / 360.0;
        uint16_t r = world_range_mm(x, a);
        if (i == 100u && l->seq % 7u == 3u) {
            r = 0x1FFFu;  /* an error code now and then (not valid) */
        }
        words[i] = r;
        data[2 + 2 * i] = (uint8_t)(r & 0xFFu);
        data[3 + 2 * i] = (uint8_t)(r >> 8);
    }
    data[sizeof data - 1] = 0x10u;
    uint8_t tg[LLOC_SICK_MAX_TELEGRAM];
    size_t len = 0;
    assert_int_equal(lloc_sick_build(0x80u, LLOC_SICK_REPLY_VALUES, data, sizeof data, tg, sizeof tg, &len), LLOC_OK);
    for (size_t g = 0; g < l->garbage_before; ++g) {
        const uint8_t b = (uint8_t)(lloc_rng_uniform(&l->rng) * 256.0);
        assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_LRF, &b, 1));
    }
    l->seq++;
    const bool bad = l->corrupt_every != 0u && l->seq % l->corrupt_every == 0u;
    if (bad) {
        tg[10 + (size_t)(lloc_rng_uniform(&l->rng) * 600.0)] ^= 0x5Au;
        l->n_sent_bad++;
    } else if (l->n_sent_good < MAX_SENT) {
        l->sent_t[l->n_sent_good] = now;
        l->sent_crc[l->n_sent_good] = lloc_cfg_store_crc32(0u, (const uint8_t *)words, sizeof words);
        l->n_sent_good++;
    }
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_LRF, tg, len));
}

static void lms_service(lms_t *l, uint64_t now, double x)
{
    uint8_t buf[256];
    size_t n;
    while ((n = lloc_fake_hal_take(LLOC_HAL_UART_LRF, buf, sizeof buf)) > 0) {
        if (!l->plugged || lloc_fake_hal.baud[LLOC_HAL_UART_LRF] != l->baud) {
            continue;  /* unplugged, or garbled at the wrong rate */
        }
        if (l->req_len + n <= sizeof l->req_log) {
            memcpy(l->req_log + l->req_len, buf, n);
            l->req_len += n;
        }
        size_t off = 0;
        for (int guard = 0; guard < 1000; ++guard) {
            size_t used = 0;
            const lloc_status_t st = lloc_sick_feed(&l->rxp, buf + off, n - off, &used);
            off += used;
            if (st != LLOC_FRAME_READY) {
                break;
            }
            lms_request(l, lloc_sick_parser_event(&l->rxp));
        }
    }
    if (l->plugged && l->streaming && lloc_fake_hal.baud[LLOC_HAL_UART_LRF] == l->baud && now >= l->next_scan_us) {
        if (l->next_scan_us == 0u) {
            l->next_scan_us = now;
        }
        lms_scan(l, now, x);
        l->next_scan_us += 26667u;
    }
}

/* ---- the camera node ----------------------------------------------------------------------- */

typedef struct {
    bool on;
    uint64_t next_us;
    uint32_t period_us;
    uint8_t counter;
    uint16_t age_ms;
    uint32_t drop_every;     /* skip the counter of every n-th frame (lost on the bus) */
    uint32_t n;
    uint32_t sent;
} camera_t;

static lloc_hal_can_frame_t camera_frame(int16_t heading_raw, uint16_t var_raw, uint8_t counter, uint16_t age_ms)
{
    lloc_hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = 0x100u;
    f.dlc = 8u;
    f.data[0] = (uint8_t)((uint16_t)heading_raw & 0xFFu);
    f.data[1] = (uint8_t)((uint16_t)heading_raw >> 8);
    f.data[2] = (uint8_t)(var_raw & 0xFFu);
    f.data[3] = (uint8_t)(var_raw >> 8);
    f.data[4] = counter;
    f.data[5] = (uint8_t)(age_ms & 0xFFu);
    f.data[6] = (uint8_t)(age_ms >> 8);
    f.data[7] = 90u;
    return f;
}

static void camera_service(camera_t *c, uint64_t now)
{
    if (!c->on || now < c->next_us) {
        return;
    }
    c->next_us += c->period_us;
    c->n++;
    c->counter++;
    if (c->drop_every != 0u && c->n % c->drop_every == 0u) {
        return;  /* this frame is lost: the next one arrives with a counter gap */
    }
    const lloc_hal_can_frame_t f = camera_frame((int16_t)(c->n % 5u) - 2, 2650u, c->counter, c->age_ms);
    assert_true(lloc_fake_hal_can_inject(&f));
    c->sent++;
}

/* ---- the run ------------------------------------------------------------------------------- */

#define CAP_MAX (16u << 20)
static uint8_t g_cap[CAP_MAX];  /* every hostlink byte the firmware wrote */
static size_t g_cap_len;

typedef struct {
    world_t world;
    lms_t lms;
    camera_t cam;
    uint64_t t_us;
    uint32_t step_us;
} sim_t;

static sim_t g_sim;

static void capture_drain(void)
{
    for (;;) {
        const size_t n = lloc_fake_hal_take(LLOC_HAL_UART_HOST, g_cap + g_cap_len, CAP_MAX - g_cap_len);
        g_cap_len += n;
        if (n == 0) {
            break;
        }
    }
}

static void sim_encoders(sim_t *s)
{
    const double x = world_x(&s->world, s->t_us) - s->world.x0_m;
    const uint32_t ticks = (uint32_t)(int64_t)llround(x * TICKS_PER_M);
    lloc_fake_hal.enc_left = ticks;
    lloc_fake_hal.enc_right = ticks;
}

static void sim_step(sim_t *s)
{
    s->t_us += s->step_us;
    lloc_fake_hal.time_us = s->t_us;
    sim_encoders(s);
    lms_service(&s->lms, s->t_us, world_x(&s->world, s->t_us));
    camera_service(&s->cam, s->t_us);
    lloc_app_poll(&g_app);
    lloc_hal_watchdog_kick();
    capture_drain();
}

static void sim_run_until(sim_t *s, uint64_t t_end_us)
{
    while (s->t_us < t_end_us) {
        sim_step(s);
    }
}

/* Fresh HAL, LMS, camera; app initialised (from whatever the flash holds), the parameters of
 * sets ("name=value" strings, NULL-terminated; NULL for none) set, and started. */
static void sim_start_with(sim_t *s, bool keep_flash, const char *const *sets)
{
    uint8_t flash[2][LLOC_FAKE_HAL_BANK];
    if (keep_flash) {
        memcpy(flash, lloc_fake_hal.flash, sizeof flash);
    }
    lloc_fake_hal_reset();
    if (keep_flash) {
        memcpy(lloc_fake_hal.flash, flash, sizeof flash);
    }
    memset(s, 0, sizeof *s);
    s->world.v_m_s = 0.2;
    s->world.x0_m = 0.0;
    s->step_us = 1000u;
    lms_init(&s->lms);
    s->cam.on = true;
    s->cam.period_us = 200000u;
    s->cam.next_us = 37000u;
    s->cam.age_ms = 40u;
    g_cap_len = 0;
    assert_int_equal(lloc_app_init(&g_app), LLOC_OK);
    for (size_t i = 0; sets != NULL && sets[i] != NULL; ++i) {
        char name[64];
        const char *eq = strchr(sets[i], '=');
        assert_non_null(eq);
        snprintf(name, sizeof name, "%.*s", (int)(eq - sets[i]), sets[i]);
        assert_int_equal(lloc_app_set_param(&g_app, name, eq + 1), LLOC_OK);
    }
    assert_int_equal(lloc_app_start(&g_app), LLOC_OK);
    capture_drain();
}

static void sim_start(sim_t *s, bool keep_flash) { sim_start_with(s, keep_flash, NULL); }

/* ---- reading the capture -------------------------------------------------------------------- */

typedef struct {
    lloc_hostlink_rx_t rx;
    size_t off;
    lloc_hl_msg_t msg;
    uint16_t seq;
} cap_reader_t;

static void cap_open(cap_reader_t *r, size_t from)
{
    memset(r, 0, sizeof *r);
    lloc_hostlink_rx_init(&r->rx);
    r->off = from;
}

/* Next message of the capture; false at its end. */
static bool cap_next(cap_reader_t *r)
{
    while (r->off < g_cap_len) {
        size_t used = 0;
        const lloc_status_t st = lloc_hostlink_rx_feed(&r->rx, g_cap + r->off, g_cap_len - r->off, &used);
        r->off += used;
        if (st == LLOC_FRAME_READY) {
            assert_int_equal(lloc_hostlink_msg_unpack(r->rx.frame.type, r->rx.frame.payload, r->rx.frame.len, &r->msg),
                             LLOC_OK);
            r->seq = r->rx.frame.seq;
            return true;
        }
        assert_int_equal(st, LLOC_NEED_MORE);
    }
    return false;
}

/* ---- host requests -------------------------------------------------------------------------- */

static lloc_hostlink_tx_t g_host_tx;

static uint16_t host_param_req(uint8_t op, uint16_t id, uint8_t vtype, float f, int32_t i)
{
    lloc_hl_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_PARAM_REQ;
    m.u.param_req.op = op;
    m.u.param_req.param_id = id;
    m.u.param_req.value.vtype = vtype;
    m.u.param_req.value.f32 = f;
    m.u.param_req.value.i32 = i;
    uint8_t out[LLOC_HOSTLINK_MAX_ENCODED];
    size_t n = 0;
    const uint16_t seq = g_host_tx.seq;
    assert_int_equal(lloc_hostlink_tx_msg(&g_host_tx, &m, out, sizeof out, &n), LLOC_OK);
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, out, n));
    return seq;
}

/* Run until the PARAM_RESP to req_seq (op) shows up after capture offset from; returns it. */
static lloc_hl_param_resp_t host_wait_resp(size_t from, uint16_t req_seq, uint8_t op)
{
    for (int k = 0; k < 50; ++k) {
        sim_step(&g_sim);
        cap_reader_t r;
        cap_open(&r, from);
        while (cap_next(&r)) {
            if (r.msg.type == LLOC_HL_PARAM_RESP && r.msg.u.param_resp.req_seq == req_seq &&
                r.msg.u.param_resp.op == op) {
                return r.msg.u.param_resp;
            }
        }
    }
    fail_msg("no PARAM_RESP to seq %u", req_seq);
    lloc_hl_param_resp_t none;
    memset(&none, 0, sizeof none);
    return none;
}

static uint16_t pid(const char *name)
{
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    assert_non_null(d);
    return d->id;
}

/* A CMD from the host; returns its seq. */
static uint16_t host_cmd(uint8_t cmd, float a0, float a1, float a2, float a3, float a4)
{
    lloc_hl_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = LLOC_HL_CMD;
    m.u.cmd.cmd = cmd;
    const float a[LLOC_HL_CMD_NARGS] = {a0, a1, a2, a3, a4};
    memcpy(m.u.cmd.arg, a, sizeof a);
    uint8_t out[LLOC_HOSTLINK_MAX_ENCODED];
    size_t n = 0;
    const uint16_t seq = g_host_tx.seq;
    assert_int_equal(lloc_hostlink_tx_msg(&g_host_tx, &m, out, sizeof out, &n), LLOC_OK);
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, out, n));
    return seq;
}

/* Run until the CMD_RESP to req_seq shows up after capture offset from; returns it. */
static lloc_hl_cmd_resp_t host_wait_cmd(size_t from, uint16_t req_seq)
{
    for (int k = 0; k < 50; ++k) {
        sim_step(&g_sim);
        cap_reader_t r;
        cap_open(&r, from);
        while (cap_next(&r)) {
            if (r.msg.type == LLOC_HL_CMD_RESP && r.msg.u.cmd_resp.req_seq == req_seq) {
                return r.msg.u.cmd_resp;
            }
        }
    }
    fail_msg("no CMD_RESP to seq %u", req_seq);
    lloc_hl_cmd_resp_t none;
    memset(&none, 0, sizeof none);
    return none;
}

/* The first INTEG after capture offset from (running cycles until one comes), and the POSE of
 * the same cycle. */
static lloc_hl_integ_t host_next_integ(size_t from, lloc_hl_pose_t *pose)
{
    for (int k = 0; k < 300; ++k) {
        sim_step(&g_sim);
        cap_reader_t r;
        cap_open(&r, from);
        lloc_hl_pose_t last;
        memset(&last, 0, sizeof last);
        while (cap_next(&r)) {
            if (r.msg.type == LLOC_HL_POSE) {
                last = r.msg.u.pose;
            } else if (r.msg.type == LLOC_HL_INTEG) {
                assert_int_equal(r.msg.u.integ.t_us, last.t_us);  /* right after its cycle's POSE */
                if (pose != NULL) {
                    *pose = last;
                }
                return r.msg.u.integ;
            }
        }
    }
    fail_msg("no INTEG");
    lloc_hl_integ_t none;
    memset(&none, 0, sizeof none);
    return none;
}

/* ---- tests ---------------------------------------------------------------------------------- */

static void test_null_and_state(void **state)
{
    (void)state;
    assert_int_equal(lloc_app_init(NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_app_start(NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_app_set_param(NULL, "ts_s", "0.1"), LLOC_ERR_ARG);
    lloc_app_poll(NULL);
    assert_int_equal(lloc_app_flags(NULL), 0u);
    assert_null(lloc_app_stats(NULL));
    lloc_fake_hal_reset();
    memset(&g_app, 0, sizeof g_app);
    assert_int_equal(lloc_app_start(&g_app), LLOC_ERR_STATE);  /* before init */
    assert_int_equal(lloc_app_set_param(&g_app, "ts_s", "0.1"), LLOC_ERR_STATE);
    lloc_app_poll(&g_app);  /* not started: nothing happens */
    assert_int_equal(lloc_fake_hal.tx[LLOC_HAL_UART_HOST].len, 0u);
}

/* Empty flash: defaults + flag; the start sends the whole parameter list (req_seq 0). */
static void test_start_defaults_and_param_list(void **state)
{
    (void)state;
    lloc_fake_hal_reset();
    sim_start(&g_sim, false);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_CONFIG_DEFAULTS) != 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_STARTED) != 0u);
    assert_int_equal(lloc_app_config(&g_app)->app.cycle_us, 100000u);
    cap_reader_t r;
    cap_open(&r, 0);
    size_t n_list = 0;
    bool end = false, saw_cycle = false, saw_baud = false, saw_latency = false;
    uint16_t prev_id = 0;
    while (cap_next(&r)) {
        if (r.msg.type != LLOC_HL_PARAM_RESP) {
            continue;
        }
        const lloc_hl_param_resp_t *p = &r.msg.u.param_resp;
        assert_int_equal(p->req_seq, 0);
        assert_int_equal(p->op, LLOC_HL_PARAM_LIST);
        assert_int_equal(p->result, LLOC_OK);
        if (p->param_id == LLOC_HL_PARAM_END) {
            end = true;
            continue;
        }
        assert_false(end);
        assert_true(p->param_id > prev_id);
        prev_id = p->param_id;
        n_list++;
        /* documented defaults (docs/config.md), independent of the C table */
        if (p->param_id == 0x0700u) {
            saw_cycle = p->value.vtype == LLOC_HL_VT_I32 && p->value.i32 == 100000;
        }
        if (p->param_id == 0x0710u) {
            saw_baud = p->value.vtype == LLOC_HL_VT_I32 && p->value.i32 == 500000;
        }
        if (p->param_id == 0x0711u) {
            saw_latency = p->value.vtype == LLOC_HL_VT_I32 && p->value.i32 == 30000;
        }
        if (p->param_id == 0x0204u) {
            assert_int_equal(p->value.vtype, LLOC_HL_VT_F32);
            assert_true(p->value.f32 == 0.0265f);
        }
    }
    assert_true(end);
    assert_int_equal(n_list, lloc_params_count());
    assert_true(saw_cycle && saw_baud && saw_latency);
}

/* The handshake sends the published request bytes (reference/sick_lms2xx.md via
 * tests/vectors/sick/requests.txt), switches to 500 kbaud, and then the cycle takes one scan. */
static void test_handshake_bytes_and_streaming(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 2000000u);
    const lms_t *l = &g_sim.lms;
    static const uint8_t status_req[] = {0x02, 0x00, 0x01, 0x00, 0x31, 0x15, 0x12};
    static const uint8_t variant_req[] = {0x02, 0x00, 0x05, 0x00, 0x3B, 0xB4, 0x00, 0x32, 0x00, 0x3B, 0x1F};
    static const uint8_t baud_req[] = {0x02, 0x00, 0x02, 0x00, 0x20, 0x48, 0x58, 0x08};
    static const uint8_t mode_req[] = {0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08};
    size_t at = 0;
    assert_true(l->req_len >= sizeof status_req + sizeof variant_req + sizeof baud_req + sizeof mode_req);
    assert_memory_equal(l->req_log + at, status_req, sizeof status_req);
    at += sizeof status_req;
    assert_memory_equal(l->req_log + at, variant_req, sizeof variant_req);
    at += sizeof variant_req;
    assert_memory_equal(l->req_log + at, baud_req, sizeof baud_req);
    at += sizeof baud_req;
    assert_memory_equal(l->req_log + at, mode_req, sizeof mode_req);
    assert_int_equal(lloc_fake_hal.baud[LLOC_HAL_UART_LRF], 500000u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) != 0u);
    const lloc_app_stats_t *st = lloc_app_stats(&g_app);
    assert_int_equal(st->cycles, 20u);
    /* ~3.75 scans per 100 ms cycle: one used, the rest superseded; none lost */
    assert_true(st->scans_used >= 15u);
    assert_int_equal(st->scans_received, l->n_sent_good);
    assert_int_equal(st->scans_received, st->scans_used + st->scans_superseded + (g_app.scan_next_valid ? 1u : 0u));
    assert_true(g_app.diag.counters.scans_used >= 14u);
    assert_true(g_app.diag.counters.lines_fused > 0u);
    assert_true(g_app.diag.counters.headings_used > 0u);
    /* the robot drove 0.4 m along x; the localizer agrees to a few cm */
    assert_near(g_app.diag.pose.x_m, world_x(&g_sim.world, g_app.diag.t_us), 0.05);
    assert_near(g_app.diag.pose.y_m, 0.0, 0.05);
    assert_true(lloc_fake_hal.led_changes > 5u);
}

/* Cycles on the grid t = k * cycle_us; more than a cycle late: one cycle, an overrun, no burst. */
static void test_cycle_grid_and_overrun(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    g_sim.step_us = 7000u;  /* polls off the grid: the cycle is the first poll at/after k * 100 ms */
    sim_run_until(&g_sim, 1000000u);
    assert_int_equal(lloc_app_stats(&g_app)->cycles, 10u);  /* 0.1 .. 1.0 s (the last polled at 1.001) */
    cap_reader_t r;
    cap_open(&r, 0);
    uint32_t k = 0;
    while (cap_next(&r)) {
        if (r.msg.type == LLOC_HL_TICKS) {
            ++k;
            const uint64_t due = (uint64_t)k * 100000u;
            assert_true(r.msg.u.ticks.t_us >= due && r.msg.u.ticks.t_us < due + 7000u);
        }
    }
    assert_int_equal(k, 10u);
    /* the loop stalls for 350 ms */
    g_sim.step_us = 1000u;
    sim_run_until(&g_sim, 1001000u);  /* cycle at 1.001 */
    const uint32_t before = lloc_app_stats(&g_app)->cycles;
    g_sim.step_us = 350000u;
    sim_step(&g_sim);  /* now 1.351: due was 1.1, so 1.1, 1.2, 1.3 were missed */
    assert_int_equal(lloc_app_stats(&g_app)->cycles, before + 1u);
    assert_int_equal(lloc_app_stats(&g_app)->overruns, 1u);
    assert_int_equal(lloc_app_stats(&g_app)->cycles_skipped, 2u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_OVERRUN) != 0u);
    g_sim.step_us = 1000u;
    sim_run_until(&g_sim, 1399000u);
    assert_int_equal(lloc_app_stats(&g_app)->cycles, before + 1u);  /* no catch-up */
    sim_run_until(&g_sim, 1400000u);
    assert_int_equal(lloc_app_stats(&g_app)->cycles, before + 2u);  /* back on the grid at 1.4 */
    assert_int_equal(g_app.diag.t_us, 1400000u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_OVERRUN) == 0u);
}

/* Replay the capture through a second localizer, as the host does (docs/sil.md). */
typedef struct {
    size_t poses;
    size_t mismatches;
    size_t scans;
    size_t headings;
    size_t lines_fused;
    size_t status_msgs;
    size_t scans_checked;
} replay_t;

static replay_t replay_capture(const lms_t *lms)
{
    static lloc_localizer_t loc;
    static lloc_loc_diag_t diag;
    static lloc_scan_t scan;
    replay_t out;
    memset(&out, 0, sizeof out);
    lloc_config_t cfg;
    lloc_config_default(&cfg);
    bool inited = false, have_scan = false, have_heading = false, have_step = false;
    uint32_t scan_beams = 0;
    int scan_id = -1;
    uint32_t h_t32 = 0;
    float h_rad = 0.0f, h_var = 0.0f;
    uint64_t t64 = 0;
    uint32_t t32 = 0;
    bool have_t = false;
    cap_reader_t r;
    cap_open(&r, 0);
    while (cap_next(&r)) {
        const lloc_hl_msg_t *m = &r.msg;
        switch (m->type) {
        case LLOC_HL_PARAM_RESP: {
            const lloc_hl_param_resp_t *p = &m->u.param_resp;
            const lloc_param_desc_t *d = lloc_params_by_id(p->param_id);
            if (!inited && p->op == LLOC_HL_PARAM_LIST && d != NULL) {
                lloc_param_value_t v;
                v.type = d->type;
                if (d->type == LLOC_PARAM_REAL) {
                    v.v.r = p->value.f32;
                } else if (d->type == LLOC_PARAM_I8) {
                    v.v.i32 = p->value.i32;
                } else {
                    v.v.u32 = (uint32_t)p->value.i32;
                }
                lloc_params_poke(&cfg, d, &v);
            }
            break;
        }
        case LLOC_HL_SCAN: {
            const lloc_hl_scan_t *c = &m->u.scan;
            if (c->scan_id != scan_id) {
                scan_id = c->scan_id;
                scan_beams = 0;
                memset(&scan, 0, sizeof scan);
                scan.t_us = c->t_us;
                scan.n_beams = c->n_beams;
                scan.start_angle_rad = c->start_angle_rad;
                scan.increment_rad = c->increment_rad;
            }
            for (uint16_t i = 0; i < c->count; ++i) {
                scan.range_mm[c->first_beam + i] = c->range_mm[i];
                scan.status[c->first_beam + i] = c->status[i];
            }
            scan_beams += c->count;
            have_scan = scan_beams == scan.n_beams;
            break;
        }
        case LLOC_HL_HEADING:
            have_heading = true;
            h_t32 = m->u.heading.t_us;
            h_rad = m->u.heading.heading_rad;
            h_var = m->u.heading.var_rad2;
            break;
        case LLOC_HL_TICKS: {
            if (!inited) {
                const lloc_pose_t p0 = {cfg.app.x0_m, cfg.app.y0_m, cfg.app.theta0_rad};
                assert_int_equal(lloc_loc_init(&loc, &cfg, &p0), LLOC_OK);
                inited = true;
            }
            /* unwrap the 32-bit stamps: times grow by less than 2^31 between cycles */
            t64 = have_t ? t64 + (uint32_t)(m->u.ticks.t_us - t32) : m->u.ticks.t_us;
            t32 = m->u.ticks.t_us;
            have_t = true;
            lloc_loc_input_t in;
            memset(&in, 0, sizeof in);
            in.t_us = t64;
            in.left_raw = m->u.ticks.left_raw;
            in.right_raw = m->u.ticks.right_raw;
            if (have_scan) {
                in.scan = &scan;
                out.scans++;
                /* the stamp is the arrival of the newest good telegram before this cycle minus 30 ms,
                 * and its ranges are that telegram's */
                if (lms != NULL) {
                    size_t k = lms->n_sent_good;
                    while (k > 0 && lms->sent_t[k - 1] > t64) {
                        --k;
                    }
                    assert_true(k > 0);
                    assert_int_equal(scan.t_us, (uint32_t)(lms->sent_t[k - 1] - 30000u));
                    uint16_t words[361];
                    for (unsigned i = 0; i < 361u; ++i) {
                        words[i] = scan.status[i] == LLOC_BEAM_OK ? scan.range_mm[i] : 0x1FFFu;
                    }
                    assert_int_equal(lloc_cfg_store_crc32(0u, (const uint8_t *)words, sizeof words),
                                     lms->sent_crc[k - 1]);
                    out.scans_checked++;
                }
            }
            if (have_heading) {
                in.heading_valid = 1u;
                in.heading_t_us = t64 - (uint32_t)(t32 - h_t32);
                in.heading_rad = h_rad;
                in.heading_var_rad2 = h_var;
                out.headings++;
            }
            const lloc_status_t st = lloc_loc_step(&loc, &in, &diag);
            assert_int_equal(st, LLOC_OK);
            have_step = true;
            have_scan = false;
            have_heading = false;
            scan_id = -1;
            break;
        }
        case LLOC_HL_POSE: {
            assert_true(have_step);
            const lloc_hl_pose_t *p = &m->u.pose;
            assert_int_equal(p->t_us, t32);
            const float mine[9] = {(float)diag.pose.x_m, (float)diag.pose.y_m, (float)diag.pose.theta_rad,
                                   (float)diag.P[0][0],  (float)diag.P[0][1],  (float)diag.P[0][2],
                                   (float)diag.P[1][1],  (float)diag.P[1][2],  (float)diag.P[2][2]};
            const float theirs[9] = {p->x_m,    p->y_m,       p->theta_rad,  p->p_xx_m2, p->p_xy_m2,
                                     p->p_xt_m_rad, p->p_yy_m2, p->p_yt_m_rad, p->p_tt_rad2};
            out.poses++;
            if (memcmp(mine, theirs, sizeof mine) != 0) {
                out.mismatches++;
            }
            break;
        }
        case LLOC_HL_UPDATE:
            if (m->u.update.kind == LLOC_MEAS_LINE && m->u.update.result == LLOC_OK) {
                out.lines_fused++;
            }
            break;
        case LLOC_HL_STATUS:
            out.status_msgs++;
            break;
        default:
            break;
        }
    }
    return out;
}

static void test_replay_bit_for_bit(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 8000000u);
    const replay_t rp = replay_capture(&g_sim.lms);
    assert_int_equal(rp.poses, 80u);
    assert_int_equal(rp.mismatches, 0u);
    assert_true(rp.scans >= 75u);
    assert_int_equal(rp.scans_checked, rp.scans);
    assert_true(rp.headings >= 35u);
    assert_true(rp.lines_fused > 100u);
    assert_true(rp.status_msgs >= 8u * 2u);  /* two STATUS messages (> 64 counters) per second */
    assert_int_equal(lloc_app_stats(&g_app)->hl_tx_dropped, 0u);
}

/* The LRF goes away mid-run: the app keeps predicting, flags the timeout; when the LMS comes back
 * (power-cycled: 9600 baud, not streaming) the session does the whole handshake again. */
static void test_lrf_unplugged_and_back(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 2000000u);
    assert_int_equal(g_app.sick.stats.handshakes, 1u);
    const uint32_t scans0 = lloc_app_stats(&g_app)->scans_received;
    g_sim.lms.plugged = false;
    sim_run_until(&g_sim, 3500000u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_TIMEOUT) != 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) == 0u);
    assert_true(lloc_app_stats(&g_app)->lrf_failures >= 1u);
    assert_int_equal(lloc_app_stats(&g_app)->scans_received, scans0);
    /* still predicting: cycles go on, the pose follows the odometry */
    assert_int_equal(lloc_app_stats(&g_app)->cycles, 35u);
    assert_near(g_app.diag.pose.x_m, world_x(&g_sim.world, g_app.diag.t_us), 0.05);
    assert_true((g_app.diag.flags & LLOC_LOC_F_SCAN_USED) == 0u);
    /* the CAN status frame of the last cycle says LRF not ok */
    bool saw_status = false;
    for (size_t i = lloc_fake_hal.can_tx_len; i-- > 0;) {
        if (lloc_fake_hal.can_tx[i].id == 0x182u) {
            assert_true((lloc_fake_hal.can_tx[i].data[0] & 0x02u) == 0u);
            saw_status = true;
            break;
        }
    }
    assert_true(saw_status);
    /* power-cycled LMS plugged back in */
    lms_t *l = &g_sim.lms;
    l->plugged = true;
    l->baud = 9600u;
    l->streaming = false;
    l->next_scan_us = 0u;
    sim_run_until(&g_sim, 12000000u);
    assert_int_equal(g_app.sick.stats.handshakes, 2u);
    assert_true(l->n_status >= 2u && l->n_baud == 2u && l->n_mode == 2u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) != 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_TIMEOUT) == 0u);
    assert_true(lloc_app_stats(&g_app)->scans_received > scans0 + 20u);
    assert_true((g_app.diag.flags & LLOC_LOC_F_SCAN_USED) != 0u);
    /* and the capture still replays bit for bit across the outage */
    const replay_t rp = replay_capture(NULL);
    assert_int_equal(rp.mismatches, 0u);
    assert_int_equal(rp.poses, 120u);
}

/* Issue 15: the LRF's UART device fails (lloc_hal_uart_state ERR_IO: a USB-RS422 adapter pulled)
 * while the LMS goes on streaming at 500 kbaud: the link is flagged down, the cycles go on with
 * odometry, nothing is written to the device; when it is back the session starts over (probing
 * 9600, then the configured rate the LMS kept) and streams again; no counter goes backwards. */
static void test_lrf_device_gone_and_back(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 2000000u);
    assert_int_equal(g_app.sick.stats.handshakes, 1u);
    const uint32_t scans0 = lloc_app_stats(&g_app)->scans_received;
    const uint32_t crc0 = g_app.sick_parser.stats.crc_errors;
    lms_t *l = &g_sim.lms;
    l->plugged = false;  /* what it sends now is lost with the adapter */
    lloc_fake_hal.uart_down[LLOC_HAL_UART_LRF] = true;
    lloc_fake_hal.uart_errors[LLOC_HAL_UART_LRF] = 1u;
    const uint32_t c_down = lloc_app_stats(&g_app)->cycles;
    sim_run_until(&g_sim, 4000000u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_DOWN) != 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) == 0u);
    assert_int_equal(lloc_app_stats(&g_app)->scans_received, scans0);
    assert_int_equal(lloc_app_stats(&g_app)->cycles, c_down + 20u);  /* predicting on */
    assert_near(g_app.diag.pose.x_m, world_x(&g_sim.world, g_app.diag.t_us), 0.05);
    /* CAN: LRF not ok, and the device failure is in LrfErrors */
    for (size_t i = lloc_fake_hal.can_tx_len; i-- > 0;) {
        if (lloc_fake_hal.can_tx[i].id == 0x182u) {
            assert_true((lloc_fake_hal.can_tx[i].data[0] & 0x02u) == 0u);
            assert_true(lloc_fake_hal.can_tx[i].data[7] >= 1u);
            break;
        }
    }
    /* back: the LMS kept its rate and its stream */
    lloc_fake_hal.uart_down[LLOC_HAL_UART_LRF] = false;
    l->plugged = true;
    const uint32_t c_up = lloc_app_stats(&g_app)->cycles;
    uint32_t resumed_after = 0u;
    while (g_sim.t_us < 20000000u && resumed_after == 0u) {
        sim_step(&g_sim);
        if ((g_app.diag.flags & LLOC_LOC_F_SCAN_USED) != 0u && lloc_app_stats(&g_app)->cycles > c_up) {
            resumed_after = lloc_app_stats(&g_app)->cycles - c_up;
        }
    }
    print_message("    LRF device back: scans fused again after %u cycles\n", (unsigned)resumed_after);
    assert_true(resumed_after > 0u);
    assert_int_equal(g_app.sick.stats.handshakes, 2u);
    assert_true((lloc_app_flags(&g_app) & (LLOC_APP_F_LRF_DOWN | LLOC_APP_F_LRF_TIMEOUT)) == 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) != 0u);
    assert_true(g_app.sick_parser.stats.crc_errors >= crc0);  /* the counters went on */
    assert_true(lloc_app_stats(&g_app)->scans_received > scans0);
}

/* The hostlink's UART fails and comes back: flagged, the host's request after it answered. */
static void test_hostlink_device_gone_and_back(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 1000000u);
    lloc_fake_hal.uart_down[LLOC_HAL_UART_HOST] = true;
    lloc_fake_hal.uart_errors[LLOC_HAL_UART_HOST] = 1u;
    const uint32_t c0 = lloc_app_stats(&g_app)->cycles;
    sim_run_until(&g_sim, 2000000u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_HOST_DOWN) != 0u);
    assert_int_equal(lloc_app_stats(&g_app)->cycles, c0 + 10u);
    lloc_fake_hal.uart_down[LLOC_HAL_UART_HOST] = false;
    size_t from = g_cap_len;
    const uint16_t s = host_param_req(LLOC_HL_PARAM_GET, pid("odom.track_m"), LLOC_HL_VT_NONE, 0.0f, 0);
    const lloc_hl_param_resp_t r = host_wait_resp(from, s, LLOC_HL_PARAM_GET);
    assert_int_equal(r.result, LLOC_OK);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_HOST_DOWN) == 0u);
    /* the log line says so, with the HAL's error count */
    cap_reader_t rd;
    cap_open(&rd, from);
    bool logged = false;
    while (cap_next(&rd)) {
        logged = logged || (rd.msg.type == LLOC_HL_LOG && strstr(rd.msg.u.log.text, "hostlink: device failed") != NULL);
    }
    assert_true(logged);
}

/* Bursts of garbage between telegrams and corrupted telegrams: no bad scan accepted, every good
 * telegram (the first after each burst included) received. */
static void test_corrupted_lrf_bytes(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 1000000u);
    lms_t *l = &g_sim.lms;
    l->garbage_before = 150u;
    l->corrupt_every = 3u;
    sim_run_until(&g_sim, 6000000u);
    assert_true(l->n_sent_bad >= 50u);
    const lloc_app_stats_t *st = lloc_app_stats(&g_app);
    assert_int_equal(st->scans_received, l->n_sent_good);  /* good ones all in, bad ones none */
    assert_true(g_app.sick_parser.stats.crc_errors >= l->n_sent_bad);
    assert_true(g_app.sick_parser.stats.skipped_bytes > 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LRF_STREAMING) != 0u);
    const replay_t rp = replay_capture(&g_sim.lms);  /* checks each used scan is a good telegram */
    assert_int_equal(rp.mismatches, 0u);
    assert_int_equal(rp.scans_checked, rp.scans);
    assert_true(rp.scans >= 50u);
}

/* Heading frames lost (counter gaps) and stale (SampleAge over the limit): counted, not fused;
 * two in one cycle: the newest is used, the other counted as superseded. Stamp = arrival - age. */
static void test_headings_lost_stale_superseded(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    g_sim.cam.drop_every = 4u;
    sim_run_until(&g_sim, 3000000u);
    assert_true(g_app.heading_rx.stats.lost >= 3u);
    const uint32_t used0 = lloc_app_stats(&g_app)->headings_used;
    assert_true(used0 >= 10u);
    /* stale frames only */
    g_sim.cam.age_ms = 500u;
    g_sim.cam.drop_every = 0u;
    const uint32_t stale0 = g_app.heading_rx.stats.stale;
    sim_run_until(&g_sim, 5000000u);
    assert_true(g_app.heading_rx.stats.stale >= stale0 + 9u);
    assert_int_equal(lloc_app_stats(&g_app)->headings_used, used0);
    /* two frames inside one cycle */
    g_sim.cam.on = false;
    sim_run_until(&g_sim, 5010000u);
    const size_t from = g_cap_len;
    const uint32_t sup0 = lloc_app_stats(&g_app)->headings_superseded;
    lloc_hal_can_frame_t f = camera_frame(100, 2650u, (uint8_t)(g_sim.cam.counter + 1u), 40u);
    assert_true(lloc_fake_hal_can_inject(&f));
    sim_step(&g_sim);
    f = camera_frame(200, 2650u, (uint8_t)(g_sim.cam.counter + 2u), 30u);
    assert_true(lloc_fake_hal_can_inject(&f));
    sim_step(&g_sim);
    const uint64_t arrival = g_sim.t_us;
    sim_run_until(&g_sim, 5100000u);
    assert_int_equal(lloc_app_stats(&g_app)->headings_superseded, sup0 + 1u);
    cap_reader_t r;
    cap_open(&r, from);
    size_t n_heading = 0;
    while (cap_next(&r)) {
        if (r.msg.type == LLOC_HL_HEADING) {
            n_heading++;
            assert_true(r.msg.u.heading.heading_rad == (float)(200 * 0.0001));
            assert_int_equal(r.msg.u.heading.t_us, (uint32_t)(arrival - 30000u));
            assert_true(r.msg.u.heading.var_rad2 == (float)(2650 * 1e-5));
        }
    }
    assert_int_equal(n_heading, 1u);
}

/* Parameters over the hostlink: refusals carry their code and keep the old value; a live
 * parameter reaches the running localizer; a restart parameter raises RESTART_PENDING. */
static void test_params_hostlink(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 500000u);
    size_t from = g_cap_len;
    uint16_t s = host_param_req(LLOC_HL_PARAM_SET, pid("lrf.baud"), LLOC_HL_VT_I32, 0.0f, 57600);
    lloc_hl_param_resp_t p = host_wait_resp(from, s, LLOC_HL_PARAM_SET);
    assert_int_equal(p.result, LLOC_ERR_RANGE);
    assert_int_equal(p.value.i32, 500000);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("odom.track_m"), LLOC_HL_VT_F32, -1.0f, 0);
    p = host_wait_resp(from, s, LLOC_HL_PARAM_SET);
    assert_int_equal(p.result, LLOC_ERR_RANGE);
    assert_true(p.value.f32 == 0.6f);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("odom.track_m"), LLOC_HL_VT_I32, 0.0f, 1);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_ERR_ARG);  /* wrong type */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, 0x7777u, LLOC_HL_VT_F32, 1.0f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_ERR_NOT_FOUND);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("ekf.heading_var_rad2"), LLOC_HL_VT_F32, NAN, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_ERR_NONFINITE);
    assert_true(g_app.cfg.ekf.heading_var_rad2 == 0.0265f);
    assert_int_equal(lloc_app_stats(&g_app)->hl_param_refused, 5u);
    /* a live one */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("ekf.heading_var_rad2"), LLOC_HL_VT_F32, 0.05f, 0);
    p = host_wait_resp(from, s, LLOC_HL_PARAM_SET);
    assert_int_equal(p.result, LLOC_OK);
    assert_true(p.value.f32 == 0.05f);
    assert_true(g_app.loc.cfg.ekf.heading_var_rad2 == 0.05f);
    /* a restart one */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("odom.track_m"), LLOC_HL_VT_F32, 0.55f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    assert_true(g_app.cfg.odom.track_m == 0.55f);
    assert_true(g_app.loc.cfg.odom.track_m == 0.6f);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_RESTART_PENDING) != 0u);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("odom.track_m"), LLOC_HL_VT_F32, 0.6f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_RESTART_PENDING) == 0u);
    /* the cycle period changes live: the grid moves to multiples of 50 ms */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("app.cycle_us"), LLOC_HL_VT_I32, 0.0f, 50000);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    const uint32_t c0 = lloc_app_stats(&g_app)->cycles;
    const uint64_t t0 = g_sim.t_us;
    sim_run_until(&g_sim, (t0 / 50000u + 1u) * 50000u + 1000000u);
    assert_true(lloc_app_stats(&g_app)->cycles >= c0 + 20u);
    assert_int_equal(g_app.diag.t_us % 50000u, 0u);
    /* GET and LIST from an id */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_GET, pid("lrf.latency_us"), LLOC_HL_VT_NONE, 0.0f, 0);
    p = host_wait_resp(from, s, LLOC_HL_PARAM_GET);
    assert_int_equal(p.result, LLOC_OK);
    assert_int_equal(p.value.i32, 30000);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_LIST, 0x0700u, LLOC_HL_VT_NONE, 0.0f, 0);
    (void)host_wait_resp(from, s, LLOC_HL_PARAM_LIST);
    cap_reader_t r;
    cap_open(&r, from);
    size_t n = 0;
    bool end = false;
    while (cap_next(&r)) {
        if (r.msg.type == LLOC_HL_PARAM_RESP && r.msg.u.param_resp.req_seq == s) {
            if (r.msg.u.param_resp.param_id == LLOC_HL_PARAM_END) {
                end = true;
            } else {
                assert_true(r.msg.u.param_resp.param_id >= 0x0700u);
                n++;
            }
        }
    }
    assert_true(end);
    size_t want = 0;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        want += lloc_params_at(i)->id >= 0x0700u ? 1u : 0u;
    }
    assert_int_equal(n, want);
    assert_true(want >= 8u);
}

static lloc_hal_can_frame_t can_param_req(uint8_t op, uint8_t seq, uint16_t id, float value)
{
    lloc_hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = 0x610u;
    f.dlc = 8u;
    f.data[0] = (uint8_t)((op & 0x0Fu) | (uint8_t)(seq << 4));
    f.data[1] = (uint8_t)(id & 0xFFu);
    f.data[2] = (uint8_t)(id >> 8);
    uint32_t bits;
    memcpy(&bits, &value, sizeof bits);
    for (unsigned i = 0; i < 4u; ++i) {
        f.data[4 + i] = (uint8_t)(bits >> (8u * i));
    }
    return f;
}

/* The response to a CAN request: (op, seq, id, result, value). */
static bool can_find_resp(size_t from, uint8_t seq, int8_t *result, float *value)
{
    for (size_t i = from; i < lloc_fake_hal.can_tx_len; ++i) {
        const lloc_hal_can_frame_t *f = &lloc_fake_hal.can_tx[i];
        if (f->id == 0x611u && (f->data[0] >> 4) == seq) {
            *result = (int8_t)f->data[3];
            uint32_t bits = 0;
            for (unsigned k = 0; k < 4u; ++k) {
                bits |= (uint32_t)f->data[4 + k] << (8u * k);
            }
            memcpy(value, &bits, sizeof *value);
            return true;
        }
    }
    return false;
}

static void test_params_can(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 300000u);
    struct {
        uint8_t op;
        uint16_t id;
        float value;
        int8_t want;
        float after;
    } cases[] = {
        {1u, 0x0600u, 5.0f, LLOC_ERR_RANGE, 2.0f},          /* loc.mode 5 */
        {1u, 0x0600u, 1.5f, LLOC_ERR_FORMAT, 2.0f},         /* not an integer */
        {1u, 0x0204u, NAN, LLOC_ERR_NONFINITE, 0.0265f},    /* NaN */
        {1u, 0x0710u, 57600.0f, LLOC_ERR_RANGE, 500000.0f}, /* lrf.baud not in the set */
        {1u, 0x7777u, 1.0f, LLOC_ERR_NOT_FOUND, 0.0f},
        {0u, 0x0101u, 0.0f, LLOC_OK, 0.6f},                 /* GET odom.track_m */
        /* integers travel through int32 / uint32 (no float -> int64: soft double; issue 16) */
        {1u, 0x0600u, -1.0f, LLOC_ERR_RANGE, 2.0f},         /* a u8 below 0 */
        {1u, 0x0104u, -2.0f, LLOC_ERR_RANGE, 1.0f},         /* odom.left_sign (i8) -2 */
        {1u, 0x0102u, 4294967040.0f, LLOC_ERR_RANGE, 2048.0f}, /* ticks_per_rev 2^32 - 256 */
        {1u, 0x0600u, 1.0f, LLOC_OK, 1.0f},                 /* loc.mode 1: live */
    };
    const size_t ncase = sizeof cases / sizeof cases[0];
    for (size_t i = 0; i < ncase; ++i) {
        const size_t from = lloc_fake_hal.can_tx_len;
        const size_t cap_from = g_cap_len;
        const lloc_hal_can_frame_t f = can_param_req(cases[i].op, (uint8_t)i, cases[i].id, cases[i].value);
        assert_true(lloc_fake_hal_can_inject(&f));
        sim_step(&g_sim);
        int8_t res = 99;
        float val = -1.0f;
        assert_true(can_find_resp(from, (uint8_t)i, &res, &val));
        assert_int_equal(res, cases[i].want);
        assert_true(val == cases[i].after);
        /* a successful SET is recorded on the hostlink (req_seq 0, op SET) */
        if (cases[i].op == 1u && cases[i].want == LLOC_OK) {
            cap_reader_t r;
            cap_open(&r, cap_from);
            bool rec = false;
            while (cap_next(&r)) {
                rec = rec || (r.msg.type == LLOC_HL_PARAM_RESP && r.msg.u.param_resp.req_seq == 0 &&
                              r.msg.u.param_resp.op == LLOC_HL_PARAM_SET && r.msg.u.param_resp.param_id == cases[i].id &&
                              r.msg.u.param_resp.value.i32 == 1);
            }
            assert_true(rec);
        }
    }
    assert_int_equal(g_app.loc.cfg.loc.mode, 1u);
    assert_int_equal(g_app.cfg.app.lrf_baud, 500000u);
    assert_int_equal(lloc_app_stats(&g_app)->can_param_requests, ncase);
    assert_int_equal(lloc_app_stats(&g_app)->can_param_refused, 8u);
    /* a request with a wrong DLC is answered ERR_FORMAT with its op, seq and id (issue 15) */
    size_t from = lloc_fake_hal.can_tx_len;
    lloc_hal_can_frame_t bad = can_param_req(0u, 9u, 0x0101u, 0.0f);
    bad.dlc = 4u;
    assert_true(lloc_fake_hal_can_inject(&bad));
    sim_step(&g_sim);
    int8_t res;
    float val;
    assert_true(can_find_resp(from, 9u, &res, &val));
    assert_int_equal(res, LLOC_ERR_FORMAT);
    assert_true(val == 0.0f);
    assert_int_equal(lloc_app_stats(&g_app)->can_param_refused, 9u);
    /* ... but one with DLC 0 carries no seq: an answer could only match the wrong request */
    from = lloc_fake_hal.can_tx_len;
    bad.dlc = 0u;
    assert_true(lloc_fake_hal_can_inject(&bad));
    sim_step(&g_sim);
    assert_false(can_find_resp(from, 9u, &res, &val));
    assert_int_equal(lloc_app_stats(&g_app)->can_param_refused, 10u);
}

/* SAVE writes the flash; a restart loads it (no defaults flag); RESET restores the defaults (the
 * list is sent again); a flash that fails answers ERR_IO and raises FLASH_ERROR. */
static void test_config_save_load_reset(void **state)
{
    (void)state;
    lloc_fake_hal_reset();
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    size_t from = g_cap_len;
    uint16_t s = host_param_req(LLOC_HL_PARAM_SET, pid("lines.n1"), LLOC_HL_VT_I32, 0.0f, 12);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SET, pid("app.x0_m"), LLOC_HL_VT_F32, 1.25f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_RESTART_PENDING) != 0u);
    /* CAN SAVE */
    const size_t cfrom = lloc_fake_hal.can_tx_len;
    lloc_hal_can_frame_t f = can_param_req(2u, 3u, 0u, 0.0f);
    assert_true(lloc_fake_hal_can_inject(&f));
    sim_step(&g_sim);
    int8_t res = 99;
    float val;
    assert_true(can_find_resp(cfrom, 3u, &res, &val));
    assert_int_equal(res, LLOC_OK);
    assert_int_equal(lloc_app_stats(&g_app)->config_saves, 1u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_CONFIG_DEFAULTS) == 0u);
    /* restart from the same flash */
    sim_start(&g_sim, true);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_CONFIG_DEFAULTS) == 0u);
    assert_int_equal(g_app.load_info.source, LLOC_CFG_SRC_FLASH);
    assert_int_equal(g_app.cfg.lines.n1, 12u);
    assert_true(g_app.loc.cfg.app.x0_m == 1.25f);
    assert_true(g_app.loc.ekf.x[0] == 1.25f);  /* the start pose from the stored config */
    /* RESET over the hostlink: defaults, and the new list (req_seq 0) follows */
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_RESET, 0u, LLOC_HL_VT_NONE, 0.0f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_RESET).result, LLOC_OK);
    assert_int_equal(g_app.cfg.lines.n1, 10u);
    assert_int_equal(g_app.loc.cfg.lines.n1, 10u);  /* live */
    assert_true(g_app.loc.cfg.app.x0_m == 1.25f);   /* start pose: at the next start */
    cap_reader_t r;
    cap_open(&r, from);
    size_t listed = 0;
    while (cap_next(&r)) {
        listed += r.msg.type == LLOC_HL_PARAM_RESP && r.msg.u.param_resp.req_seq == 0 &&
                  r.msg.u.param_resp.op == LLOC_HL_PARAM_LIST;
    }
    assert_int_equal(listed, lloc_params_count() + 1u);
    /* the flash fails */
    lloc_fake_hal.flash_fail = true;
    from = g_cap_len;
    s = host_param_req(LLOC_HL_PARAM_SAVE, 0u, LLOC_HL_VT_NONE, 0.0f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SAVE).result, LLOC_ERR_IO);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_FLASH_ERROR) != 0u);
    assert_int_equal(lloc_app_stats(&g_app)->config_save_errors, 1u);
    /* the old stored config is intact: a restart still loads it */
    lloc_fake_hal.flash_fail = false;
    sim_start(&g_sim, true);
    assert_int_equal(g_app.cfg.lines.n1, 12u);
}

static void test_set_param_text(void **state)
{
    (void)state;
    lloc_fake_hal_reset();
    assert_int_equal(lloc_app_init(&g_app), LLOC_OK);
    assert_int_equal(lloc_app_set_param(&g_app, "odom.track_m", "0.5"), LLOC_OK);
    assert_true(g_app.cfg.odom.track_m == 0.5f);
    /* in order: each refusal keeps the value the row before left */
    static const struct {
        const char *name, *text;
        lloc_status_t want;
    } rows[] = {
        {"odom.track", "0.5", LLOC_ERR_NOT_FOUND},   {"odom.track_m", "abc", LLOC_ERR_FORMAT},
        {"odom.track_m", "0.5x", LLOC_ERR_FORMAT},   {"odom.track_m", "", LLOC_ERR_FORMAT},
        {"odom.track_m", "nan", LLOC_ERR_NONFINITE}, {"odom.track_m", "7", LLOC_ERR_RANGE},
        {"lrf.baud", "38400", LLOC_OK},              {"lrf.baud", "57600", LLOC_ERR_RANGE},
        {"lrf.baud", "-1", LLOC_ERR_RANGE},          {"lrf.baud", "1.5", LLOC_ERR_FORMAT},
        {"odom.left_sign", "-1", LLOC_OK},           {"odom.left_sign", "2", LLOC_ERR_RANGE},
        {"app.x0_m", "2.5", LLOC_OK},
        /* lineloc/parse.h: the whole text, decimal; overflow is a range error, not infinity */
        {"odom.track_m", " 0.5", LLOC_ERR_FORMAT},   {"odom.track_m", "0.5 ", LLOC_ERR_FORMAT},
        {"odom.track_m", "0x1p-1", LLOC_ERR_FORMAT}, {"odom.track_m", "1e39", LLOC_ERR_RANGE},
        {"odom.track_m", "1e-50", LLOC_ERR_RANGE},   {"odom.track_m", "-Inf", LLOC_ERR_NONFINITE},
        {"lrf.baud", "4294967296", LLOC_ERR_RANGE},  {"lrf.baud", "99999999999999999999999", LLOC_ERR_RANGE},
        {"lrf.baud", "3.8e4", LLOC_ERR_FORMAT},      {"odom.left_sign", "2147483648", LLOC_ERR_RANGE},
        {"odom.left_sign", "-2147483649", LLOC_ERR_RANGE}, {"odom.left_sign", "+1", LLOC_OK},
        {"odom.left_sign", "-1", LLOC_OK},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        const lloc_status_t got = lloc_app_set_param(&g_app, rows[i].name, rows[i].text);
        if (got != rows[i].want) {
            print_message("# row %zu: %s=\"%s\"\n", i, rows[i].name, rows[i].text);
        }
        assert_int_equal(got, rows[i].want);
    }
    assert_true(g_app.cfg.odom.track_m == 0.5f);
    assert_int_equal(g_app.cfg.odom.left_sign, -1);
    assert_int_equal(g_app.cfg.app.lrf_baud, 38400u);
    assert_int_equal(lloc_app_start(&g_app), LLOC_OK);
    assert_true(g_app.loc.ekf.x[0] == 2.5f);
    assert_int_equal(g_app.sick.cfg.baud, 38400u);
    assert_int_equal(lloc_app_set_param(&g_app, "odom.track_m", "0.6"), LLOC_ERR_STATE);
    assert_int_equal(lloc_app_start(&g_app), LLOC_ERR_STATE);
}

/* Every parameter's default, minimum and maximum, printed as %.9g (reals) or %d/%u (integers),
 * sets the value it was printed from, bit for bit. */
static void test_set_param_text_round_trip(void **state)
{
    (void)state;
    size_t reals = 0u;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        const lloc_param_num_t vals[3] = {d->def, d->min, d->max};
        for (size_t k = 0; k < 3u; ++k) {
            char text[40];
            if (d->type == LLOC_PARAM_REAL) {
                (void)snprintf(text, sizeof text, "%.9g", (double)vals[k].r);
            } else if (d->type == LLOC_PARAM_I8) {
                (void)snprintf(text, sizeof text, "%d", (int)vals[k].i32);
            } else {
                (void)snprintf(text, sizeof text, "%u", (unsigned)vals[k].u32);
            }
            lloc_fake_hal_reset();
            assert_int_equal(lloc_app_init(&g_app), LLOC_OK);
            const lloc_status_t st = lloc_app_set_param(&g_app, d->name, text);
            if (st == LLOC_ERR_RANGE) {
                continue;  /* an excluded minimum, or a value another parameter's rule refuses */
            }
            if (st != LLOC_OK) {
                print_message("# %s = \"%s\": %s\n", d->name, text, lloc_status_str(st));
            }
            assert_int_equal(st, LLOC_OK);
            lloc_param_value_t got;
            assert_int_equal(lloc_params_get(&g_app.cfg, d->id, &got), LLOC_OK);
            if (d->type == LLOC_PARAM_REAL) {
                assert_memory_equal(&got.v.r, &vals[k].r, sizeof got.v.r);
                reals++;
            } else if (d->type == LLOC_PARAM_I8) {
                assert_int_equal(got.v.i32, vals[k].i32);
            } else {
                assert_int_equal(got.v.u32, vals[k].u32);
            }
        }
    }
    assert_true(reals > 100u);
}

/* Bounded work per poll: at most 4096 bytes per UART and 64 CAN frames. */
static void test_drain_bounds(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    static uint8_t junk[10000];
    for (size_t i = 0; i < sizeof junk; ++i) {
        junk[i] = (uint8_t)(i * 37u + 11u);
    }
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_LRF, junk, sizeof junk));
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, junk, sizeof junk));
    for (int i = 0; i < 100; ++i) {
        const lloc_hal_can_frame_t f = camera_frame(0, 2650u, (uint8_t)i, 10u);
        assert_true(lloc_fake_hal_can_inject(&f));
    }
    lloc_fake_hal.time_us = 1000u;
    lloc_app_poll(&g_app);
    assert_int_equal(lloc_fake_hal_pending(LLOC_HAL_UART_LRF), sizeof junk - 4096u);
    assert_int_equal(lloc_fake_hal_pending(LLOC_HAL_UART_HOST), sizeof junk - 4096u);
    assert_int_equal(lloc_fake_hal_can_pending(), 36u);
    assert_int_equal(lloc_app_stats(&g_app)->lrf_drain_limited, 1u);
    assert_int_equal(lloc_app_stats(&g_app)->hl_drain_limited, 1u);
    assert_int_equal(lloc_app_stats(&g_app)->can_drain_limited, 1u);
    lloc_app_poll(&g_app);
    lloc_app_poll(&g_app);
    assert_int_equal(lloc_fake_hal_pending(LLOC_HAL_UART_LRF), 0u);
    assert_int_equal(lloc_fake_hal_can_pending(), 0u);
    assert_int_equal(lloc_app_stats(&g_app)->can_rx_frames, 100u);
}

/* The port's receive filter is the app's (lloc_hal_can_set_filter, set once at start): every
 * 11-bit id the app consumes is in it, and every id in it is one the app consumes (a frame of any
 * other id is counted in can_rx_ignored). Nothing is filtered before the start. */
static void test_can_filter_is_what_the_app_consumes(void **state)
{
    (void)state;
    lloc_fake_hal_reset();
    assert_int_equal(lloc_app_init(&g_app), LLOC_OK);
    assert_int_equal(lloc_fake_hal.can_filter_sets, 0u);
    sim_start(&g_sim, false);
    assert_int_equal(lloc_fake_hal.can_filter_sets, 1u);
    const size_t n = lloc_fake_hal.can_filter_n;
    assert_true(n > 0u && n <= LLOC_HAL_CAN_FILTER_MAX);
    size_t consumed = 0u;
    for (uint32_t id = 0u; id <= LLOC_HAL_CAN_STD_MAX; ++id) {
        lloc_hal_can_frame_t f;
        memset(&f, 0, sizeof f);
        f.id = id;
        f.dlc = 8u;
        const uint32_t ignored = lloc_app_stats(&g_app)->can_rx_ignored;
        assert_true(lloc_fake_hal_can_inject(&f));
        lloc_app_poll(&g_app);
        assert_int_equal(lloc_fake_hal_can_pending(), 0u);
        const bool used = lloc_app_stats(&g_app)->can_rx_ignored == ignored;
        bool listed = false;
        for (size_t i = 0; i < n; ++i) {
            listed = listed || lloc_fake_hal.can_filter[i] == id;
        }
        if (used != listed) {
            print_message("# id 0x%03X: consumed %d, in the filter %d\n", (unsigned)id, used, listed);
        }
        assert_true(used == listed);
        consumed += used ? 1u : 0u;
    }
    assert_int_equal(consumed, n);
    assert_int_equal(lloc_fake_hal.can_filter_sets, 1u);
}

/* The hostlink UART refuses bytes: frames wait in the ring, then are dropped whole; when the UART
 * takes bytes again the stream decodes with no CRC/COBS error and the host sees the gap. */
static void test_hostlink_backpressure(void **state)
{
    (void)state;
    /* the host-default figures of docs/app.md (the ring holds one cycle's telemetry at its largest) */
    print_message("# host defaults: sizeof(lloc_app_t) = %zu B, LLOC_APP_HL_CYCLE_MAX_BYTES = %u B, ring %u B\n",
                  sizeof(lloc_app_t), (unsigned)LLOC_APP_HL_CYCLE_MAX_BYTES, (unsigned)LLOC_CFG_APP_HOST_TX_RING);
    assert_int_equal(LLOC_CFG_APP_HOST_TX_RING, LLOC_APP_HL_CYCLE_MAX_BYTES);
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 1000000u);
    lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = 0u;
    sim_run_until(&g_sim, 3000000u);
    assert_true(lloc_app_stats(&g_app)->hl_tx_dropped > 0u);
    lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = 100u;  /* a slow UART: partial writes */
    sim_run_until(&g_sim, 5000000u);
    lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = (size_t)-1;
    sim_run_until(&g_sim, 6000000u);
    cap_reader_t r;
    cap_open(&r, 0);
    while (cap_next(&r)) {
    }
    assert_int_equal(r.rx.cnt.crc_errors, 0u);
    assert_int_equal(r.rx.cnt.cobs_errors, 0u);
    assert_true(r.rx.cnt.lost_frames >= lloc_app_stats(&g_app)->hl_tx_dropped);
    assert_true(r.rx.cnt.frames_ok > 100u);
}

/* One STATUS message of lcg-chosen size and bytes through lloc_app_hl_send, checked against its
 * real encoded length n (encoded apart with a twin of the sender): dropped only when the bytes
 * held (after what the HAL took during the send) plus n exceed LLOC_CFG_APP_HOST_TX_RING, else
 * exactly those n bytes appended. @return true when kept. */
static bool queue_send_checked(uint32_t lcg, size_t *drops)
{
    lloc_hl_msg_t *m = &g_app.hl_msg;
    memset(m, 0, sizeof *m);
    m->type = LLOC_HL_STATUS;
    m->u.status.t_us = (lcg & 1u) != 0u ? 0xFFFFFFFFu : 0u;
    m->u.status.n = (uint16_t)((lcg >> 8) % (LLOC_HL_STATUS_MAX + 1u));
    for (uint16_t i = 0; i < m->u.status.n; ++i) {
        m->u.status.c[i].id = (uint16_t)(0x0101u + i);
        m->u.status.c[i].value = (lcg & 2u) != 0u ? 0xA5A5A5A5u : i;  /* no zero byte, or many */
    }
    uint8_t twin_out[LLOC_HOSTLINK_MAX_ENCODED];
    lloc_hostlink_tx_t twin = g_app.hl_tx;
    size_t n = 0u;
    assert_int_equal(lloc_hostlink_tx_msg(&twin, m, twin_out, sizeof twin_out, &n), LLOC_OK);
    const size_t held = g_app.hl_ring.len;
    const size_t hal0 = lloc_fake_hal.tx[LLOC_HAL_UART_HOST].len;
    const uint16_t seq = g_app.hl_tx.seq;
    const uint32_t dropped = lloc_app_stats(&g_app)->hl_tx_dropped;
    lloc_app_hl_send(&g_app);
    const size_t left = held - (lloc_fake_hal.tx[LLOC_HAL_UART_HOST].len - hal0);  /* after the HAL's take */
    assert_int_equal(g_app.hl_tx.seq, (uint16_t)(seq + 1u));  /* kept or dropped, its seq is used */
    if (lloc_app_stats(&g_app)->hl_tx_dropped != dropped) {
        assert_int_equal(g_app.hl_ring.len, left);
        assert_true(left + n > LLOC_CFG_APP_HOST_TX_RING);
        (*drops)++;
        return false;
    }
    assert_int_equal(g_app.hl_ring.len, left + n);
    assert_memory_equal(&g_app.hl_ring.buf[g_app.hl_ring.head + left], twin_out, n);
    return true;
}

/* The output queue keeps every frame that fits (queue_send_checked, frame by frame), and the stream
 * the HAL takes in pieces of every size, with sends between the pieces (the queue moves its held
 * bytes to the front), decodes to exactly the kept frames, each once, in order, with one seq gap
 * for each drop and no other loss. */
static void test_hostlink_queue_drops_only_when_full(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    uint32_t lcg = 12345u;
    uint16_t kept_seq[1024];
    size_t n_kept = 0u;
    size_t drops = 0u;
    static const size_t takes[] = {1u, 7u, 64u, 333u, 1000u, (size_t)-1};
    for (size_t round = 0; round < sizeof takes / sizeof takes[0]; ++round) {
        lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = 0u;  /* the HAL takes nothing: the queue fills */
        const size_t drops0 = drops;
        for (int k = 0; k < 60; ++k) {
            lcg = lcg * 1103515245u + 12345u;
            const uint16_t seq = g_app.hl_tx.seq;
            if (queue_send_checked(lcg, &drops)) {
                kept_seq[n_kept++] = seq;
            }
        }
        assert_true(drops > drops0);  /* the queue did fill */
        lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = takes[round];  /* partial writes */
        for (int k = 0; k < 20000 && g_app.hl_ring.len > 0u; ++k) {
            lloc_app_hl_flush(&g_app);
            capture_drain();
            if (k % 5 == 0 && k < 600) {
                lcg = lcg * 1103515245u + 12345u;
                const uint16_t seq = g_app.hl_tx.seq;
                if (queue_send_checked(lcg, &drops)) {
                    kept_seq[n_kept++] = seq;
                }
                capture_drain();
            }
            assert_true(n_kept < sizeof kept_seq / sizeof kept_seq[0] - 1u);
        }
        assert_int_equal(g_app.hl_ring.len, 0u);
        assert_int_equal(g_app.hl_ring.head, 0u);
    }
    cap_reader_t r;
    cap_open(&r, 0);
    size_t found = 0u;
    size_t after_first = 0u;  /* frames decoded from the first kept one on */
    while (cap_next(&r)) {
        if (found < n_kept && r.seq == kept_seq[found]) {
            found++;
        }
        after_first += found > 0u ? 1u : 0u;
    }
    assert_int_equal(found, n_kept);        /* every kept frame, in order */
    assert_int_equal(after_first, n_kept);  /* and nothing else after the first */
    assert_int_equal(r.rx.cnt.crc_errors, 0u);
    assert_int_equal(r.rx.cnt.cobs_errors, 0u);
    assert_int_equal(r.rx.cnt.lost_frames, drops);  /* one gap per drop, no other loss */
    print_message("# queue: %zu frames kept, %zu dropped (each with held + n > %u B)\n", n_kept, drops,
                  (unsigned)LLOC_CFG_APP_HOST_TX_RING);
}

/* A LOG of L bytes of text (no zero byte) in g_app.hl_msg; @return its real encoded length. */
static size_t queue_log_msg(size_t L)
{
    lloc_hl_msg_t *m = &g_app.hl_msg;
    memset(m, 0, sizeof *m);
    m->type = LLOC_HL_LOG;
    m->u.log.t_us = 0x01010101u;
    m->u.log.level = LLOC_HL_LEVEL_INFO;
    m->u.log.n = (uint8_t)L;
    memset(m->u.log.text, 'x', L);
    uint8_t out[LLOC_HOSTLINK_MAX_ENCODED];
    lloc_hostlink_tx_t twin = g_app.hl_tx;
    size_t n = 0u;
    assert_int_equal(lloc_hostlink_tx_msg(&twin, m, out, sizeof out, &n), LLOC_OK);
    return n;
}

/* The edge the queue's slack is for: a frame whose worst-case COBS length (the room tx_msg asks)
 * is above its real one, with exactly its real length free in the nominal ring, is kept (this
 * fails with LLOC_APP_HL_QUEUE_SLACK 0); one byte less than tx_msg asks and it is dropped. */
static void test_hostlink_queue_takes_a_frame_that_fits_exactly(void **state)
{
    (void)state;
    for (size_t short_by = 0u; short_by < 2u; ++short_by) {
        sim_start(&g_sim, false);
        lloc_fake_hal.tx_accept[LLOC_HAL_UART_HOST] = 0u;
        /* the big one: a full STATUS (390 payload bytes) with zero bytes everywhere, so COBS adds no
         * code byte beyond the first, while the room asked for counts one per 254 bytes */
        lloc_hl_msg_t big;
        memset(&big, 0, sizeof big);
        big.type = LLOC_HL_STATUS;
        big.u.status.n = LLOC_HL_STATUS_MAX;
        for (uint16_t i = 0; i < big.u.status.n; ++i) {
            big.u.status.c[i].id = (uint16_t)(0x0101u + i);
            big.u.status.c[i].value = i;
        }
        uint8_t out[LLOC_HOSTLINK_MAX_ENCODED];
        size_t n_big = 0u;
        lloc_hostlink_tx_t twin = g_app.hl_tx;
        assert_int_equal(lloc_hostlink_tx_msg(&twin, &big, out, sizeof out, &n_big), LLOC_OK);
        assert_true(lloc_hostlink_tx_need(&big) > n_big);  /* the case this test is about */
        /* fill with LOGs until exactly n_big (+ short_by) bytes are free */
        const size_t min_log = queue_log_msg(0u);
        const size_t max_log = queue_log_msg(LLOC_HL_LOG_MAX_TEXT);
        /* 0: exactly n_big free in the nominal ring; 1: one byte short of what tx_msg asks, slack
         * included (the queue holds up to LLOC_APP_HL_QUEUE_SLACK bytes beyond the nominal ring) */
        const size_t want_held = short_by == 0u ? LLOC_CFG_APP_HOST_TX_RING - n_big
                                                : LLOC_CFG_APP_HOST_TX_RING + LLOC_APP_HL_QUEUE_SLACK -
                                                      lloc_hostlink_tx_need(&big) + 1u;
        while (g_app.hl_ring.len < want_held) {
            const size_t gap = want_held - g_app.hl_ring.len;
            const size_t target = gap > max_log ? (gap - max_log < min_log ? gap - min_log : max_log) : gap;
            assert_true(target >= min_log);
            size_t L = 0u;
            while (L < LLOC_HL_LOG_MAX_TEXT && queue_log_msg(L) < target) {
                L++;
            }
            assert_int_equal(queue_log_msg(L), target);
            lloc_app_hl_send(&g_app);
        }
        assert_int_equal(g_app.hl_ring.len, want_held);
        const uint32_t dropped = lloc_app_stats(&g_app)->hl_tx_dropped;
        assert_int_equal(dropped, 0u);
        twin = g_app.hl_tx;  /* the seq now */
        size_t n_now = 0u;
        assert_int_equal(lloc_hostlink_tx_msg(&twin, &big, out, sizeof out, &n_now), LLOC_OK);
        assert_int_equal(n_now, n_big);
        g_app.hl_msg = big;
        lloc_app_hl_send(&g_app);
        if (short_by == 0u) {
            assert_int_equal(lloc_app_stats(&g_app)->hl_tx_dropped, 0u);
            assert_int_equal(g_app.hl_ring.len, LLOC_CFG_APP_HOST_TX_RING);
            assert_memory_equal(&g_app.hl_ring.buf[want_held], out, n_big);
        } else {
            assert_int_equal(lloc_app_stats(&g_app)->hl_tx_dropped, 1u);
            assert_int_equal(g_app.hl_ring.len, want_held);
        }
    }
}

/* The CAN side: pose + covariance every can_pose_period cycles, status every cycle; a full bus
 * is counted. */
static void test_can_outputs(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 1000000u);
    size_t pose = 0, cov = 0, status = 0;
    for (size_t i = 0; i < lloc_fake_hal.can_tx_len; ++i) {
        pose += lloc_fake_hal.can_tx[i].id == 0x180u;
        cov += lloc_fake_hal.can_tx[i].id == 0x181u;
        status += lloc_fake_hal.can_tx[i].id == 0x182u;
    }
    size_t integ = 0;
    for (size_t i = 0; i < lloc_fake_hal.can_tx_len; ++i) {
        integ += lloc_fake_hal.can_tx[i].id == 0x183u;
    }
    assert_int_equal(pose, 10u);
    assert_int_equal(cov, 10u);
    assert_int_equal(status, 10u);
    assert_int_equal(integ, 10u);
    const lloc_hal_can_frame_t f = can_param_req(1u, 1u, pid("app.can_pose_period"), 5.0f);
    assert_true(lloc_fake_hal_can_inject(&f));
    const size_t from = lloc_fake_hal.can_tx_len;
    sim_run_until(&g_sim, 2000000u);
    pose = 0;
    for (size_t i = from; i < lloc_fake_hal.can_tx_len; ++i) {
        pose += lloc_fake_hal.can_tx[i].id == 0x180u;
    }
    assert_int_equal(pose, 2u);
    lloc_fake_hal.can_refuse = true;
    const uint32_t failed0 = lloc_app_stats(&g_app)->can_tx_failed;
    sim_run_until(&g_sim, 2500000u);
    assert_true(lloc_app_stats(&g_app)->can_tx_failed >= failed0 + 5u);
}

/* The HAL's reception losses reach the STATUS counters (0x0500 + uart). */
static void test_status_reports_hal_rx_drops(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_fake_hal.rx_dropped[LLOC_HAL_UART_LRF] = 7u;
    lloc_fake_hal.rx_dropped[LLOC_HAL_UART_HOST] = 3u;
    sim_run_until(&g_sim, 2500000u);
    uint32_t lrf = 0xFFFFFFFFu, host = 0xFFFFFFFFu;
    cap_reader_t r;
    cap_open(&r, 0);
    while (cap_next(&r)) {
        if (r.msg.type != LLOC_HL_STATUS) {
            continue;
        }
        const lloc_hl_status_t *st = &r.msg.u.status;
        for (uint16_t i = 0; i < st->n; ++i) {
            if (st->c[i].id == 0x0500u) {
                lrf = st->c[i].value;
            } else if (st->c[i].id == 0x0501u) {
                host = st->c[i].value;
            }
        }
    }
    assert_int_equal(lrf, 7u);
    assert_int_equal(host, 3u);
}

/* Every cycle carries an INTEG right after its POSE, with the diag's state, flags and counters. */
static void test_integ_telemetry_every_cycle(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 2000000u);
    cap_reader_t r;
    cap_open(&r, 0);
    size_t ticks = 0, integ = 0;
    uint8_t prev = 0;
    while (cap_next(&r)) {
        if (r.msg.type == LLOC_HL_TICKS) {
            ticks++;
        } else if (r.msg.type == LLOC_HL_INTEG) {
            assert_int_equal(prev, LLOC_HL_POSE);
            assert_true(r.msg.u.integ.state <= LLOC_INTEG_LOST);
            integ++;
        }
        prev = r.msg.type;
    }
    assert_int_equal(ticks, 20u);
    assert_int_equal(integ, ticks);
    /* the next one is that cycle's diag */
    const lloc_hl_integ_t g = host_next_integ(g_cap_len, NULL);
    assert_int_equal(g.flags, g_app.diag.flags);
    assert_int_equal(g.state, g_app.diag.integ.state);
    assert_int_equal(g.reasons, g_app.diag.integ.reasons);
    assert_int_equal(g.poses_set, g_app.diag.counters.poses_set);
    assert_int_equal(g.lost, g_app.diag.counters.lost);
    assert_true(g.explained_share == (float)g_app.diag.integ.explained_share);
    /* telemetry off: no INTEG either */
    const size_t from = g_cap_len;
    lloc_hostlink_tx_init(&g_host_tx, 100u);
    const uint16_t s = host_param_req(LLOC_HL_PARAM_SET, pid("app.telemetry"), LLOC_HL_VT_I32, 0.0f, 0);
    assert_int_equal(host_wait_resp(from, s, LLOC_HL_PARAM_SET).result, LLOC_OK);
    const size_t from2 = g_cap_len;
    sim_run_until(&g_sim, g_sim.t_us + 500000u);
    cap_open(&r, from2);
    while (cap_next(&r)) {
        assert_int_not_equal(r.msg.type, LLOC_HL_INTEG);
    }
}

/* SET_POSE over the hostlink: answered OK, takes effect at the next cycle (flag POSE_SET, the
 * counter, the pose), and the monitor waits for good scans (DEGRADED, RECOVERED). */
static void test_cmd_set_pose_hostlink(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 1000000u);
    const float x = (float)world_x(&g_sim.world, g_sim.t_us) + 0.03f;
    size_t from = g_cap_len;
    const uint16_t s = host_cmd(LLOC_HL_CMD_SET_POSE, x, 0.02f, 0.01f, 0.1f, 0.05f);
    const lloc_hl_cmd_resp_t a = host_wait_cmd(from, s);
    assert_int_equal(a.cmd, LLOC_HL_CMD_SET_POSE);
    assert_int_equal(a.result, LLOC_OK);
    assert_int_equal(a.detail, 0u);
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_requests, 1u);
    /* the answer comes in the poll that took the request, before the cycle applies it */
    lloc_hl_pose_t pose;
    const lloc_hl_integ_t g = host_next_integ(from, &pose);
    assert_true((g.flags & LLOC_LOC_F_POSE_SET) != 0u);
    assert_int_equal(g.poses_set, 1u);
    assert_near(pose.x_m, x, 0.05);  /* restarted there, then one cycle of odometry and lines */
    assert_near(pose.y_m, 0.02, 0.05);
    assert_near(pose.theta_rad, 0.01, 0.05);
    assert_int_equal(g.state, LLOC_INTEG_DEGRADED);
    assert_true((g.reasons & LLOC_INTEG_R_RECOVERED) != 0u);
    /* the flag is for that cycle only */
    const lloc_hl_integ_t g2 = host_next_integ(g_cap_len, NULL);
    assert_true((g2.flags & LLOC_LOC_F_POSE_SET) == 0u);
    assert_int_equal(g2.poses_set, 1u);
}

/* Bad input: refused with the status and the argument, nothing taken; an unknown command is
 * answered NOT_FOUND; a truncated CMD frame is dropped by the receiver (format error). */
static void test_cmd_refusals_hostlink(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 500000u);
    static const struct {
        uint8_t cmd;
        float a[5];
        int16_t result;
        uint8_t detail;
    } rows[] = {
        {LLOC_HL_CMD_SET_POSE, {NAN, 0.0f, 0.0f, 0.1f, 0.05f}, LLOC_ERR_NONFINITE, LLOC_HL_CMD_ARG_X},
        {LLOC_HL_CMD_SET_POSE, {0.0f, INFINITY, 0.0f, 0.1f, 0.05f}, LLOC_ERR_NONFINITE, LLOC_HL_CMD_ARG_Y},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, NAN, 0.1f, 0.05f}, LLOC_ERR_NONFINITE, LLOC_HL_CMD_ARG_THETA},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, NAN, 0.05f}, LLOC_ERR_NONFINITE, LLOC_HL_CMD_ARG_SIGMA_XY},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, 0.1f, -INFINITY}, LLOC_ERR_NONFINITE,
         LLOC_HL_CMD_ARG_SIGMA_THETA},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, 0.0f, 0.05f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_SIGMA_XY},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, -0.1f, 0.05f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_SIGMA_XY},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, 1001.0f, 0.05f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_SIGMA_XY},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, 0.1f, 0.0f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_SIGMA_THETA},
        {LLOC_HL_CMD_SET_POSE, {0.0f, 0.0f, 0.0f, 0.1f, 3.2f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_SIGMA_THETA},
        {LLOC_HL_CMD_SET_POSE, {600.0f, 0.0f, 0.0f, 0.1f, 0.05f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_X},
        {LLOC_HL_CMD_SET_POSE, {0.0f, -500.5f, 0.0f, 0.1f, 0.05f}, LLOC_ERR_RANGE, LLOC_HL_CMD_ARG_Y},
        {0xEEu, {0.0f, 0.0f, 0.0f, 0.0f, 0.0f}, LLOC_ERR_NOT_FOUND, 0u},
        {0u, {0.0f, 0.0f, 0.0f, 0.0f, 0.0f}, LLOC_ERR_NOT_FOUND, 0u},
    };
    const size_t nrow = sizeof rows / sizeof rows[0];
    for (size_t i = 0; i < nrow; ++i) {
        const size_t from = g_cap_len;
        const uint16_t s = host_cmd(rows[i].cmd, rows[i].a[0], rows[i].a[1], rows[i].a[2], rows[i].a[3], rows[i].a[4]);
        const lloc_hl_cmd_resp_t a = host_wait_cmd(from, s);
        if (a.result != rows[i].result || a.detail != rows[i].detail) {
            fail_msg("row %zu: result %d detail %u, want %d %u", i, a.result, a.detail, rows[i].result,
                     rows[i].detail);
        }
        assert_int_equal(a.cmd, rows[i].cmd);
        assert_int_equal(a.state, g_app.loc.integ.state);
    }
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_requests, nrow);
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_refused, nrow);
    const lloc_hl_integ_t g = host_next_integ(g_cap_len, NULL);
    assert_int_equal(g.poses_set, 0u);  /* nothing was taken */
    assert_true((g.flags & LLOC_LOC_F_POSE_SET) == 0u);
    /* a truncated CMD: the receiver's format error, answered ERR_FORMAT with its seq (issue 15) */
    uint8_t payload[LLOC_HL_CMD_SIZE] = {LLOC_HL_CMD_SET_POSE};
    uint8_t out[64];
    size_t n = 0;
    const uint32_t fmt0 = g_app.hl_rx.cnt.format_errors;
    const uint16_t seq = g_host_tx.seq;
    const size_t from = g_cap_len;
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_CMD, seq, payload, sizeof payload - 1u, out,
                                                sizeof out, &n), LLOC_OK);
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, out, n));
    const lloc_hl_cmd_resp_t a = host_wait_cmd(from, seq);
    assert_int_equal(a.result, LLOC_ERR_FORMAT);
    assert_int_equal(a.cmd, LLOC_HL_CMD_SET_POSE);
    assert_int_equal(g_app.hl_rx.cnt.format_errors, fmt0 + 1u);
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_requests, nrow + 1u);
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_refused, nrow + 1u);
}

/* Issue 15: every malformed PARAM_REQ (and MAP_REQ) gets its answer: the request's seq, its op
 * byte as far as it came, the error and (for a known id) the value in force; the configuration
 * is untouched. */
static void test_malformed_requests_answered(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 500000u);
    const uint16_t track = pid("odom.track_m");
    static const struct {
        uint8_t bytes[12];
        uint8_t len;
        uint8_t op;        /* echoed */
        uint16_t id;       /* echoed */
        int16_t result;
    } rows[] = {
        {{9u, 0u, 0x34, 0x12, 0, 0, 0, 0}, 8u, 9u, 0x1234u, LLOC_ERR_NOT_FOUND},           /* unknown op */
        {{0xFFu, 1u, 0, 0, 0, 0, 0x80, 0x3F}, 8u, 0xFFu, 0u, LLOC_ERR_NOT_FOUND},
        {{LLOC_HL_PARAM_SET, 3u, 0, 0, 0, 0, 0x80, 0x3F}, 8u, LLOC_HL_PARAM_SET, 0u, LLOC_ERR_ARG},  /* vtype */
        {{LLOC_HL_PARAM_GET, 0xEEu, 0, 0, 0, 0, 0, 0}, 8u, LLOC_HL_PARAM_GET, 0u, LLOC_ERR_ARG},
        {{LLOC_HL_PARAM_GET, 0u, 0x34, 0x12}, 4u, LLOC_HL_PARAM_GET, 0x1234u, LLOC_ERR_FORMAT},      /* short */
        {{LLOC_HL_PARAM_SET, 1u}, 2u, LLOC_HL_PARAM_SET, 0u, LLOC_ERR_FORMAT},
        {{0}, 0u, 0xFFu, 0u, LLOC_ERR_FORMAT},                                                       /* empty */
        {{LLOC_HL_PARAM_SET, 1u, 0, 0, 0, 0, 0x80, 0x3F, 0, 0, 0}, 11u, LLOC_HL_PARAM_SET, 0u, LLOC_ERR_FORMAT},
    };
    const size_t nrow = sizeof rows / sizeof rows[0];
    const lloc_app_stats_t st0 = *lloc_app_stats(&g_app);
    const uint32_t fmt0 = g_app.hl_rx.cnt.format_errors;
    const lloc_config_t cfg0 = g_app.cfg;
    for (size_t i = 0; i < nrow; ++i) {
        uint8_t b[12];
        memcpy(b, rows[i].bytes, sizeof b);
        if (rows[i].len == 8u && rows[i].id == 0u && b[0] == LLOC_HL_PARAM_SET) {
            b[2] = (uint8_t)(track & 0xFFu);  /* a real row: a SET that must not happen */
            b[3] = (uint8_t)(track >> 8);
        }
        const uint16_t want_id = (rows[i].len >= 4u) ? (uint16_t)(b[2] | (b[3] << 8)) : 0u;
        uint8_t out[64];
        size_t n = 0;
        const uint16_t seq = g_host_tx.seq;
        g_host_tx.seq++;
        assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_PARAM_REQ, seq, b, rows[i].len, out, sizeof out, &n),
                         LLOC_OK);
        const size_t from = g_cap_len;
        assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, out, n));
        const lloc_hl_param_resp_t r = host_wait_resp(from, seq, rows[i].op);
        const uint8_t want_vt = want_id == track ? LLOC_HL_VT_F32 : LLOC_HL_VT_NONE;  /* the value in force */
        if (r.result != rows[i].result || r.param_id != want_id || r.value.vtype != want_vt) {
            fail_msg("row %zu: result %d id 0x%04X vtype %u", i, r.result, r.param_id, r.value.vtype);
        }
    }
    assert_int_equal(g_app.hl_rx.cnt.format_errors, fmt0 + nrow);
    assert_int_equal(lloc_app_stats(&g_app)->hl_param_requests, st0.hl_param_requests + nrow);
    assert_int_equal(lloc_app_stats(&g_app)->hl_param_refused, st0.hl_param_refused + nrow);
    assert_memory_equal(&g_app.cfg, &cfg0, sizeof cfg0);
    /* a MAP_REQ of the wrong length (BEGIN with 3 bytes): ERR_FORMAT with its op */
    const uint8_t begin[3] = {LLOC_HL_MAP_BEGIN, 1u, 0u};
    uint8_t out[64];
    size_t n = 0;
    const uint16_t seq = g_host_tx.seq;
    g_host_tx.seq++;
    assert_int_equal(lloc_hostlink_frame_encode(LLOC_HL_MAP_REQ, seq, begin, sizeof begin, out, sizeof out, &n),
                     LLOC_OK);
    size_t from = g_cap_len;
    assert_true(lloc_fake_hal_inject(LLOC_HAL_UART_HOST, out, n));
    bool seen = false;
    for (int k = 0; k < 20 && !seen; ++k) {
        sim_step(&g_sim);
        cap_reader_t rd;
        cap_open(&rd, from);
        while (cap_next(&rd)) {
            if (rd.msg.type == LLOC_HL_MAP_RESP && rd.msg.u.map_resp.req_seq == seq) {
                assert_int_equal(rd.msg.u.map_resp.result, LLOC_ERR_FORMAT);
                assert_int_equal(rd.msg.u.map_resp.op, LLOC_HL_MAP_BEGIN);
                seen = true;
            }
        }
    }
    assert_true(seen);
    assert_int_equal(lloc_app_stats(&g_app)->map_refused, st0.map_refused + 1u);
    /* and a good request after all that is answered as ever */
    from = g_cap_len;
    const uint16_t s = host_param_req(LLOC_HL_PARAM_GET, track, LLOC_HL_VT_NONE, 0.0f, 0);
    const lloc_hl_param_resp_t r = host_wait_resp(from, s, LLOC_HL_PARAM_GET);
    assert_int_equal(r.result, LLOC_OK);
    assert_true(r.value.f32 == 0.6f);
}

/* RELOCALIZE: with a map (built from the first scan) the state becomes LOST, reason COMMAND, and
 * the search runs; with an empty given map it is refused (ERR_STATE, NO_MAP). */
static void test_cmd_relocalize_hostlink(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 1000000u);
    assert_true(g_app.loc.map.n >= 2u);
    size_t from = g_cap_len;
    uint16_t s = host_cmd(LLOC_HL_CMD_RELOCALIZE, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    lloc_hl_cmd_resp_t a = host_wait_cmd(from, s);
    assert_int_equal(a.cmd, LLOC_HL_CMD_RELOCALIZE);
    assert_int_equal(a.result, LLOC_OK);
    assert_int_equal(a.state, LLOC_INTEG_LOST);  /* at once: the answer says so */
    const lloc_hl_integ_t g = host_next_integ(from, NULL);
    assert_int_equal(g.state, LLOC_INTEG_LOST);
    assert_true((g.reasons & LLOC_INTEG_R_COMMAND) != 0u);
    assert_true((g.flags & LLOC_LOC_F_LOST) != 0u);
    assert_int_equal(g.lost, 1u);
    assert_true((lloc_app_flags(&g_app) & LLOC_APP_F_LOST) != 0u);

    static const char *const given[] = {"loc.map_source=1", NULL};
    sim_start_with(&g_sim, false, given);
    lloc_hostlink_tx_init(&g_host_tx, 0u);
    sim_run_until(&g_sim, 300000u);
    from = g_cap_len;
    s = host_cmd(LLOC_HL_CMD_RELOCALIZE, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    a = host_wait_cmd(from, s);
    assert_int_equal(a.result, LLOC_ERR_STATE);
    assert_int_equal(a.detail, LLOC_HL_CMD_WHY_NO_MAP);
    assert_int_equal(lloc_app_stats(&g_app)->hl_cmd_refused, 1u);
}

/* CAN: a CommandAck for every well-formed command; SetPose takes the staged sigmas of a
 * SetPoseSigma with its CmdSeq, else ekf.init_sigma_*; refusals name the argument. */
static lloc_hal_can_frame_t can_set_pose(double x, double y, double th, uint8_t seq)
{
    struct lineloc_can_localizer_set_pose_t m;
    int32_t xr = 0, yr = 0, thr = 0;  /* the host's rounding (lineloc.links.can), in range here */
    assert_int_equal(lloc_can_raw_from_real((lloc_real_t)x, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_X_DECIMALS,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_X_RAW_MIN,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_X_RAW_MAX, &xr),
                     LLOC_OK);
    assert_int_equal(lloc_can_raw_from_real((lloc_real_t)y, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_Y_DECIMALS,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_Y_RAW_MIN,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_Y_RAW_MAX, &yr),
                     LLOC_OK);
    assert_int_equal(lloc_can_raw_from_real((lloc_real_t)th, LINELOC_CAN_LOCALIZER_SET_POSE_POSE_THETA_DECIMALS,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_THETA_RAW_MIN,
                                            LINELOC_CAN_LOCALIZER_SET_POSE_POSE_THETA_RAW_MAX, &thr),
                     LLOC_OK);
    m.pose_x = xr;
    m.pose_y = yr;
    m.pose_theta = (int16_t)thr;
    m.cmd_seq = seq;
    lloc_hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = 0x612u;
    f.dlc = 8u;
    assert_int_equal(lineloc_can_localizer_set_pose_pack(f.data, &m, 8u), 8);
    return f;
}

static lloc_hal_can_frame_t can_sigma(uint16_t sxy_raw, uint16_t sth_raw, uint8_t seq)
{
    struct lineloc_can_localizer_set_pose_sigma_t m = {sxy_raw, sth_raw, seq};
    lloc_hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = 0x613u;
    f.dlc = 8u;
    assert_int_equal(lineloc_can_localizer_set_pose_sigma_pack(f.data, &m, 8u), 8);
    return f;
}

static bool can_find_ack(size_t from, uint8_t kind, uint8_t seq, struct lineloc_can_localizer_command_ack_t *out)
{
    for (size_t i = from; i < lloc_fake_hal.can_tx_len; ++i) {
        const lloc_hal_can_frame_t *f = &lloc_fake_hal.can_tx[i];
        if (f->id == 0x615u && lineloc_can_localizer_command_ack_unpack(out, f->data, f->dlc) == 0 &&
            out->cmd_kind == kind && out->cmd_seq == seq) {
            return true;
        }
    }
    return false;
}

static void test_cmd_can(void **state)
{
    (void)state;
    sim_start(&g_sim, false);
    sim_run_until(&g_sim, 1000000u);
    struct lineloc_can_localizer_command_ack_t ack;
    /* sigma 0.2 m / 0.1 rad staged for seq 5, then the pose of seq 5 */
    size_t from = lloc_fake_hal.can_tx_len;
    lloc_hal_can_frame_t f = can_sigma(200u, 1000u, 5u);
    assert_true(lloc_fake_hal_can_inject(&f));
    f = can_set_pose(0.25, -0.125, 0.5, 5u);
    assert_true(lloc_fake_hal_can_inject(&f));
    lloc_fake_hal.time_us = g_sim.t_us;
    lloc_app_poll(&g_app);  /* the same poll: no cycle in between (not due) */
    assert_true(can_find_ack(from, LLOC_CAN_CMD_SET_POSE_SIGMA, 5u, &ack));
    assert_int_equal(ack.cmd_result, LLOC_OK);
    assert_true(can_find_ack(from, LLOC_CAN_CMD_SET_POSE, 5u, &ack));
    assert_int_equal(ack.cmd_result, LLOC_OK);
    assert_int_equal(g_app.loc.pose_pending, 1u);
    assert_near(g_app.loc.pending_pose.x_m, 0.25, 1e-6);
    assert_near(g_app.loc.pending_pose.y_m, -0.125, 1e-6);
    assert_near(g_app.loc.pending_sigma_xy_m, 0.2, 1e-6);
    assert_near(g_app.loc.pending_sigma_theta_rad, 0.1, 1e-6);
    /* the next cycle: PoseSet in LocalizerIntegrity (0x183, bit 7) and the pose near the set one */
    from = lloc_fake_hal.can_tx_len;
    sim_run_until(&g_sim, g_sim.t_us + 100000u);
    bool pose_set = false;
    for (size_t i = from; i < lloc_fake_hal.can_tx_len; ++i) {
        pose_set = pose_set || (lloc_fake_hal.can_tx[i].id == 0x183u && (lloc_fake_hal.can_tx[i].data[0] & 0x80u) != 0u);
    }
    assert_true(pose_set);
    assert_int_equal(g_app.diag.counters.poses_set, 1u);
    assert_near(g_app.diag.pose.x_m, 0.25, 0.1);
    /* without a matching SetPoseSigma: the configured initial sigmas */
    from = lloc_fake_hal.can_tx_len;
    f = can_sigma(300u, 1000u, 6u);
    assert_true(lloc_fake_hal_can_inject(&f));
    f = can_set_pose(0.5, 0.0, 0.0, 7u);
    assert_true(lloc_fake_hal_can_inject(&f));
    lloc_fake_hal.time_us = g_sim.t_us;
    lloc_app_poll(&g_app);
    assert_true(can_find_ack(from, LLOC_CAN_CMD_SET_POSE, 7u, &ack));
    assert_int_equal(ack.cmd_result, LLOC_OK);
    const double s0 = (double)g_app.loc.cfg.ekf.init_sigma_xy_m;
    assert_near(g_app.loc.pending_sigma_xy_m, s0, 1e-9);
    /* refusals */
    struct {
        lloc_hal_can_frame_t f;
        uint8_t kind, seq;
        int8_t result;
        uint8_t detail;
    } rows[4] = {
        {can_set_pose(510.0, 0.0, 0.0, 1u), LLOC_CAN_CMD_SET_POSE, 1u, LLOC_ERR_RANGE, LLOC_CAN_ARG_X},
        {can_set_pose(0.0, 0.0, 0.0, 2u), LLOC_CAN_CMD_SET_POSE, 2u, LLOC_ERR_RANGE, LLOC_CAN_ARG_THETA},
        {can_sigma(0u, 1000u, 3u), LLOC_CAN_CMD_SET_POSE_SIGMA, 3u, LLOC_ERR_RANGE, LLOC_CAN_ARG_SIGMA_XY},
        {can_sigma(100u, 40000u, 4u), LLOC_CAN_CMD_SET_POSE_SIGMA, 4u, LLOC_ERR_RANGE, LLOC_CAN_ARG_SIGMA_THETA},
    };
    rows[1].f.data[5] = 0xB9u;  /* PoseTheta (bits 40..55) raw 0x7AB9 = 31417: beyond pi */
    rows[1].f.data[6] = 0x7Au;
    const uint32_t refused0 = lloc_app_stats(&g_app)->can_cmd_refused;
    for (size_t i = 0; i < 4u; ++i) {
        from = lloc_fake_hal.can_tx_len;
        assert_true(lloc_fake_hal_can_inject(&rows[i].f));
        sim_step(&g_sim);
        assert_true(can_find_ack(from, rows[i].kind, rows[i].seq, &ack));
        assert_int_equal(ack.cmd_result, rows[i].result);
        assert_int_equal(ack.cmd_detail, rows[i].detail);
    }
    assert_int_equal(lloc_app_stats(&g_app)->can_cmd_refused, refused0 + 4u);
    /* a wrong DLC: counted, not answered */
    from = lloc_fake_hal.can_tx_len;
    f = can_set_pose(0.0, 0.0, 0.0, 8u);
    f.dlc = 7u;
    assert_true(lloc_fake_hal_can_inject(&f));
    sim_step(&g_sim);
    assert_false(can_find_ack(from, LLOC_CAN_CMD_SET_POSE, 8u, &ack));
    assert_int_equal(lloc_app_stats(&g_app)->can_cmd_refused, refused0 + 5u);
    /* Relocalize: acknowledged, LOST */
    from = lloc_fake_hal.can_tx_len;
    struct lineloc_can_localizer_relocalize_t rm = {9u};
    memset(&f, 0, sizeof f);
    f.id = 0x614u;
    f.dlc = 8u;
    assert_int_equal(lineloc_can_localizer_relocalize_pack(f.data, &rm, 8u), 8);
    assert_true(lloc_fake_hal_can_inject(&f));
    sim_step(&g_sim);
    assert_true(can_find_ack(from, LLOC_CAN_CMD_RELOCALIZE, 9u, &ack));
    assert_int_equal(ack.cmd_result, LLOC_OK);
    assert_int_equal(ack.integ_state, LLOC_INTEG_LOST);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_null_and_state),
        cmocka_unit_test(test_start_defaults_and_param_list),
        cmocka_unit_test(test_handshake_bytes_and_streaming),
        cmocka_unit_test(test_cycle_grid_and_overrun),
        cmocka_unit_test(test_replay_bit_for_bit),
        cmocka_unit_test(test_lrf_unplugged_and_back),
        cmocka_unit_test(test_lrf_device_gone_and_back),
        cmocka_unit_test(test_hostlink_device_gone_and_back),
        cmocka_unit_test(test_corrupted_lrf_bytes),
        cmocka_unit_test(test_headings_lost_stale_superseded),
        cmocka_unit_test(test_params_hostlink),
        cmocka_unit_test(test_params_can),
        cmocka_unit_test(test_config_save_load_reset),
        cmocka_unit_test(test_set_param_text),
        cmocka_unit_test(test_set_param_text_round_trip),
        cmocka_unit_test(test_drain_bounds),
        cmocka_unit_test(test_can_filter_is_what_the_app_consumes),
        cmocka_unit_test(test_hostlink_backpressure),
        cmocka_unit_test(test_hostlink_queue_drops_only_when_full),
        cmocka_unit_test(test_hostlink_queue_takes_a_frame_that_fits_exactly),
        cmocka_unit_test(test_can_outputs),
        cmocka_unit_test(test_status_reports_hal_rx_drops),
        cmocka_unit_test(test_integ_telemetry_every_cycle),
        cmocka_unit_test(test_cmd_set_pose_hostlink),
        cmocka_unit_test(test_cmd_refusals_hostlink),
        cmocka_unit_test(test_malformed_requests_answered),
        cmocka_unit_test(test_cmd_relocalize_hostlink),
        cmocka_unit_test(test_cmd_can),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
