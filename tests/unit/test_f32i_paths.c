/* The two paths of the files whose real operations are lloc_rop_* (lineloc/f32i.h), run on the
 * same inputs and compared bit for bit: the CAN codec (can_msgs.c) and the parameter values
 * (app_param_value.c) as the float build compiles them (the library: the C operators) and once
 * more with LLOC_CFG_F32I 1 (the fixed image's integer code, included below under other names).
 * Millions of poses and covariances (finite, huge, subnormal, negative, NaN, Inf; angles at
 * +-pi and at multiples of 2 pi), every heading and variance raw value, random command and
 * parameter frames, every parameter row with random and edge values: the frames, statuses,
 * decoded values' bits and counters must be the same. */
#define LLOC_CFG_F32I 1

#include "test_util.h"

#include <stdio.h>
#include <string.h>

#include "../../firmware/app/src/app_priv.h"
#include "lineloc/can_msgs.h"
#include "lineloc/lineloc_can.h"

/* ---- the integer path: the same sources under other names ---------------------------------- */

#define lloc_can_cmd_ack_encode i_can_cmd_ack_encode
#define lloc_can_cmd_decode i_can_cmd_decode
#define lloc_can_heading_cfg_default i_can_heading_cfg_default
#define lloc_can_heading_cfg_validate i_can_heading_cfg_validate
#define lloc_can_heading_decode i_can_heading_decode
#define lloc_can_heading_rejected i_can_heading_rejected
#define lloc_can_heading_rx_init i_can_heading_rx_init
#define lloc_can_integ_encode i_can_integ_encode
#define lloc_can_param_request_decode i_can_param_request_decode
#define lloc_can_param_response_encode i_can_param_response_encode
#define lloc_can_pose_encode i_can_pose_encode
#define lloc_can_raw_from_real i_can_raw_from_real
#define lloc_can_real_from_raw i_can_real_from_raw
#define lloc_can_status_encode i_can_status_encode
#define lloc_can_tx_init i_can_tx_init
#define lloc_app_param_to_hl i_app_param_to_hl
#define lloc_app_param_to_real i_app_param_to_real
#define lloc_app_param_from_hl i_app_param_from_hl
#define lloc_app_param_from_real i_app_param_from_real
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-prototypes"
#include "../../firmware/app/src/app_param_value.c"
#include "../../firmware/drivers/src/can_msgs.c"
#pragma GCC diagnostic pop
#undef lloc_can_cmd_ack_encode
#undef lloc_can_cmd_decode
#undef lloc_can_heading_cfg_default
#undef lloc_can_heading_cfg_validate
#undef lloc_can_heading_decode
#undef lloc_can_heading_rejected
#undef lloc_can_heading_rx_init
#undef lloc_can_integ_encode
#undef lloc_can_param_request_decode
#undef lloc_can_param_response_encode
#undef lloc_can_pose_encode
#undef lloc_can_raw_from_real
#undef lloc_can_real_from_raw
#undef lloc_can_status_encode
#undef lloc_can_tx_init
#undef lloc_app_param_to_hl
#undef lloc_app_param_to_real
#undef lloc_app_param_from_hl
#undef lloc_app_param_from_real

/* ---- inputs --------------------------------------------------------------------------------- */

static uint64_t g_rng = 0x243F6A8885A308D3u;

static uint64_t t_next(void)
{
    uint64_t z = (g_rng += 0x9E3779B97F4A7C15u);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

static float t_f(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t t_u(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* a float of every kind, most of them in the ranges the codec scales: a random pattern, a value
 * of magnitude 2^-30 .. 2^12 (both signs), one near +-pi or a multiple of 2 pi, a special one */
static float t_value(void)
{
    static const uint32_t special[] = {0x00000000u, 0x80000000u, 0x00000001u, 0x7F7FFFFFu, 0xFF7FFFFFu,
                                       0x7F800000u, 0xFF800000u, 0x7FC00000u, 0x40490FDBu, 0xC0490FDBu,
                                       0x40830A3Du, 0x3F800000u, 0xBF800000u, 0x4F000000u, 0xCF000000u};
    const uint64_t r = t_next();
    switch (r % 8u) {
    case 0u: return t_f((uint32_t)(r >> 32));
    case 1u: return t_f(special[(r >> 8) % (sizeof special / sizeof special[0])]);
    case 2u: {
        const float k = (float)(int32_t)((r >> 8) % 2001u) - 1000.0f;
        return t_f(t_u(6.28318548f * k + ((r & 0x100u) != 0u ? 3.14159274f : 0.0f)) +
                   (uint32_t)((r >> 40) % 9u) - 4u);
    }
    default: {
        const float m = (float)(uint32_t)(r >> 40) / 16777216.0f;  /* [0, 1) */
        const float v = ldexpf(m, (int)((r >> 8) % 43u) - 30);
        return (r & 0x10000u) != 0u ? -v : v;
    }
    }
}

/* a variance: mostly small and non-negative, sometimes any value */
static float t_var(void)
{
    const uint64_t r = t_next();
    if (r % 5u == 0u) {
        return t_value();
    }
    return ldexpf((float)(uint32_t)(r >> 40) / 16777216.0f, (int)((r >> 8) % 40u) - 36);
}

static void t_same_frame(const lloc_can_frame_t *a, const lloc_can_frame_t *b)
{
    assert_int_equal(a->id, b->id);
    assert_int_equal(a->dlc, b->dlc);
    assert_memory_equal(a->data, b->data, sizeof a->data);
}

/* ---- the codec ------------------------------------------------------------------------------ */

static void test_pose_encode_both_paths(void **state)
{
    (void)state;
    lloc_can_tx_t ta;
    lloc_can_tx_t tb;
    lloc_can_tx_init(&ta);
    i_can_tx_init(&tb);
    uint32_t ok = 0u;
    for (uint32_t n = 0; n < 2000000u; ++n) {
        lloc_pose_t p = {t_value(), t_value(), t_value()};
        float P[9];
        for (unsigned i = 0u; i < 9u; ++i) {
            P[i] = (i == 0u || i == 4u || i == 8u) ? t_var() : t_value() * t_var();
        }
        if ((n & 1u) != 0u) {  /* a pose that fits: the covariance frame is sent */
            p.x_m = ldexpf(p.x_m, -3);
            p.y_m = ldexpf(p.y_m, -3);
        }
        lloc_can_frame_t a1;
        lloc_can_frame_t a2;
        lloc_can_frame_t b1;
        lloc_can_frame_t b2;
        memset(&a1, 0, sizeof a1);
        memset(&a2, 0, sizeof a2);
        memset(&b1, 0, sizeof b1);
        memset(&b2, 0, sizeof b2);
        const lloc_status_t sa = lloc_can_pose_encode(&ta, &p, P, &a1, &a2);
        const lloc_status_t sb = i_can_pose_encode(&tb, &p, P, &b1, &b2);
        assert_int_equal(sa, sb);
        t_same_frame(&a1, &b1);
        t_same_frame(&a2, &b2);
        assert_int_equal(ta.pose_counter, tb.pose_counter);
        ok += sa == LLOC_OK ? 1u : 0u;
    }
    printf("pose frames: %u of 2000000 encoded\n", ok);
    assert_true(ok > 500000u);  /* the comparison covered the frames, not only the refusals */
}

static void test_integ_encode_both_paths(void **state)
{
    (void)state;
    lloc_can_tx_t ta;
    lloc_can_tx_t tb;
    lloc_can_tx_init(&ta);
    i_can_tx_init(&tb);
    for (uint32_t n = 0; n < 500000u; ++n) {
        const uint64_t r = t_next();
        lloc_can_integ_t g;
        memset(&g, 0, sizeof g);
        g.state = (uint8_t)r;
        g.reasons = (uint8_t)(r >> 8);
        g.n_hyp = (uint32_t)(r >> 16) % 300u;
        g.bad_ms = (uint32_t)(r >> 32) % 30000u;
        g.best_score = t_value();
        g.second_score = t_value();
        g.explained_share = t_value();
        lloc_can_frame_t a;
        lloc_can_frame_t b;
        assert_int_equal(lloc_can_integ_encode(&ta, &g, &a), i_can_integ_encode(&tb, &g, &b));
        t_same_frame(&a, &b);
    }
}

/* every heading raw value with random variance, quality, age and counter; the receivers' state,
 * counters and outputs stay equal */
static void test_heading_decode_both_paths(void **state)
{
    (void)state;
    lloc_can_heading_cfg_t cfg;
    lloc_can_heading_cfg_default(&cfg);
    lloc_can_heading_rx_t ra;
    lloc_can_heading_rx_t rb;
    lloc_can_heading_rx_init(&ra, &cfg);
    i_can_heading_rx_init(&rb, &cfg);
    uint8_t counter = 0u;
    for (int32_t pass = 0; pass < 4; ++pass) {
        for (int32_t raw = -32768; raw <= 32767; ++raw) {
            const uint64_t r = t_next();
            struct lineloc_can_camera_heading_t m;
            memset(&m, 0, sizeof m);
            m.heading = (int16_t)raw;
            m.heading_var = (uint16_t)(pass == 0 ? (uint32_t)raw & 0xFFFFu : (uint32_t)(r % 60000u));
            m.quality = (uint8_t)(r >> 16) % 101u;
            m.sample_age = (uint16_t)((r >> 24) % 260u);
            counter = (uint8_t)(counter + ((r >> 40) % 16u == 0u ? 0u : 1u));
            m.counter = counter;
            uint8_t data[8];
            assert_int_equal(lineloc_can_camera_heading_pack(data, &m, sizeof data), 8);
            lloc_can_heading_t a;
            lloc_can_heading_t b;
            memset(&a, 0, sizeof a);
            memset(&b, 0, sizeof b);
            const uint32_t now = (uint32_t)(r >> 20);
            assert_int_equal(lloc_can_heading_decode(&ra, LLOC_CAN_ID_CAMERA_HEADING, 8u, data, now, &a),
                             i_can_heading_decode(&rb, LLOC_CAN_ID_CAMERA_HEADING, 8u, data, now, &b));
            assert_int_equal(t_u(a.heading_rad), t_u(b.heading_rad));
            assert_int_equal(t_u(a.var_rad2), t_u(b.var_rad2));
            assert_memory_equal(&a.quality_pct, &b.quality_pct, 1);
            assert_int_equal(a.t_sample_us, b.t_sample_us);
            assert_int_equal(a.lost_before, b.lost_before);
        }
    }
    assert_memory_equal(&ra.stats, &rb.stats, sizeof ra.stats);
    assert_true(ra.stats.accepted > 1000u);
    /* and the configuration check on its one real field */
    for (uint32_t n = 0; n < 200000u; ++n) {
        lloc_can_heading_cfg_t c = cfg;
        c.max_var_rad2 = t_value();
        const char *fa = NULL;
        const char *fb = NULL;
        assert_int_equal(lloc_can_heading_cfg_validate(&c, &fa), i_can_heading_cfg_validate(&c, &fb));
        assert_int_equal(fa == NULL, fb == NULL);
    }
}

/* every raw value of every scale, and random frames of the three commands and of ParamRequest */
static void test_decoders_both_paths(void **state)
{
    (void)state;
    for (uint8_t k = 0u; k <= LINELOC_CAN_MAX_DECIMALS + 1u; ++k) {
        for (int32_t raw = -600000; raw <= 600000; ++raw) {
            assert_int_equal(t_u(lloc_can_real_from_raw(raw, k)), t_u(i_can_real_from_raw(raw, k)));
        }
        const int32_t ends[] = {INT32_MIN, INT32_MAX, 16777217, -16777217, 33554433, 2147483520};
        for (size_t i = 0; i < sizeof ends / sizeof ends[0]; ++i) {
            assert_int_equal(t_u(lloc_can_real_from_raw(ends[i], k)), t_u(i_can_real_from_raw(ends[i], k)));
        }
    }
    for (uint32_t n = 0; n < 1000000u; ++n) {
        const uint64_t r = t_next();
        uint8_t data[8];
        memcpy(data, &r, sizeof data);
        const uint32_t id = LLOC_CAN_ID_PARAM_REQUEST + (uint32_t)(n % 5u);
        lloc_can_cmd_t ca;
        lloc_can_cmd_t cb;
        memset(&ca, 0, sizeof ca);
        memset(&cb, 0, sizeof cb);
        assert_int_equal(lloc_can_cmd_decode(id, 8u, data, &ca), i_can_cmd_decode(id, 8u, data, &cb));
        assert_memory_equal(&ca, &cb, sizeof ca);
        lloc_can_param_req_t pa;
        lloc_can_param_req_t pb;
        memset(&pa, 0, sizeof pa);
        memset(&pb, 0, sizeof pb);
        const uint8_t dlc = (uint8_t)(n % 9u == 0u ? r % 8u : 8u);
        assert_int_equal(lloc_can_param_request_decode(LLOC_CAN_ID_PARAM_REQUEST, dlc, data, &pa),
                         i_can_param_request_decode(LLOC_CAN_ID_PARAM_REQUEST, dlc, data, &pb));
        assert_memory_equal(&pa, &pb, sizeof pa);
    }
}

/* ---- the parameter values ------------------------------------------------------------------- */

static void test_param_values_both_paths(void **state)
{
    (void)state;
    static const uint32_t edges[] = {0x4F000000u, 0xCF000000u, 0x4F7FFFFFu, 0x4F800000u, 0xCF000001u,
                                     0x4EFFFFFFu, 0x3F000000u, 0xBF000000u, 0x4B000001u, 0x4B7FFFFFu,
                                     0x80000000u, 0x00000000u, 0x437F0000u, 0xC3000000u, 0x42FE0000u};
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        for (uint32_t n = 0; n < 100000u; ++n) {
            const uint64_t r = t_next();
            float x;
            switch (n % 4u) {
            case 0u: x = t_value(); break;
            case 1u: x = t_f(edges[(r >> 8) % (sizeof edges / sizeof edges[0])] + (uint32_t)(r % 5u) - 2u); break;
            case 2u: x = (float)(int32_t)(r >> 32) * ((r & 1u) != 0u ? 1.0f : 0.5f); break;
            default: x = (float)(int32_t)((r >> 32) % 600u) - 300.0f; break;
            }
            lloc_param_value_t va;
            lloc_param_value_t vb;
            memset(&va, 0, sizeof va);
            memset(&vb, 0, sizeof vb);
            assert_int_equal(lloc_app_param_from_real(d, x, &va), i_app_param_from_real(d, x, &vb));
            assert_memory_equal(&va, &vb, sizeof va);
            lloc_hl_value_t h = {LLOC_HL_VT_F32, x, (int32_t)(r >> 32)};
            assert_int_equal(lloc_app_param_from_hl(d, &h, &va), i_app_param_from_hl(d, &h, &vb));
            assert_memory_equal(&va, &vb, sizeof va);
            lloc_param_value_t v = {.type = d->type};
            if (d->type == LLOC_PARAM_REAL) {
                v.v.r = x;
            } else if (d->type == LLOC_PARAM_I8) {
                v.v.i32 = (int32_t)(r >> 32);
            } else {
                v.v.u32 = (uint32_t)(r >> 32) >> ((r >> 8) % 32u);
            }
            assert_int_equal(t_u(lloc_app_param_to_real(&v)), t_u(i_app_param_to_real(&v)));
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pose_encode_both_paths),
        cmocka_unit_test(test_integ_encode_both_paths),
        cmocka_unit_test(test_heading_decode_both_paths),
        cmocka_unit_test(test_decoders_both_paths),
        cmocka_unit_test(test_param_values_both_paths),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
