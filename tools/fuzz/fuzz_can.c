/* CAN frames (firmware/drivers/src/can_msgs.c and the cantools code lineloc_can.c).
 *
 * Input: a sequence of records [id selector u8][dlc u8][8 data bytes][dt u16]. Each frame goes
 * to the camera-heading receiver (one receiver across the sequence, so the rolling counter and
 * its resync rules are exercised), the command and parameter decoders, and every generated
 * unpack function. Checks: an accepted heading is finite, wrapped to (-pi, pi], with a positive
 * variance and quality <= 100; every call is counted exactly once (accepted or one rejection);
 * decoded commands and parameter requests encode their answers; unpack -> pack is a fixed point
 * (bits outside the signals come back 0, then stay). The encoders get the fuzz bytes as floats
 * (NaN, Inf, huge) and must refuse or saturate without undefined behaviour. The scaling layer
 * (issue 16) gets each frame's first four bytes as a float and must give cantools' rounding,
 * round(v / scale) in double, saturated, and decode its result to the float nearest cantools'. */
#include "fuzz_util.h"

#include "lineloc/can_msgs.h"
#include "lineloc/lineloc_can.h"

#define PRV_PI 3.14159265358979323846

/* unpack -> pack -> unpack -> pack: the second pack equals the first. */
#define PRV_CANON(name)                                                                         \
    do {                                                                                        \
        struct lineloc_can_##name##_t m1, m2;                                                   \
        uint8_t b1[8], b2[8];                                                                   \
        if (lineloc_can_##name##_unpack(&m1, d, dlc) == 0) {                                    \
            FUZZ_CHECK(lineloc_can_##name##_pack(b1, &m1, sizeof b1) == 8);                     \
            FUZZ_CHECK(lineloc_can_##name##_unpack(&m2, b1, sizeof b1) == 0);                   \
            FUZZ_CHECK(lineloc_can_##name##_pack(b2, &m2, sizeof b2) == 8);                     \
            FUZZ_CHECK(memcmp(b1, b2, 8) == 0);                                                 \
        }                                                                                       \
    } while (0)

static const uint32_t prv_ids[16] = {
    LLOC_CAN_ID_CAMERA_HEADING, LLOC_CAN_ID_POSE, LLOC_CAN_ID_POSE_COV, LLOC_CAN_ID_STATUS,
    LLOC_CAN_ID_INTEGRITY, LLOC_CAN_ID_PARAM_REQUEST, LLOC_CAN_ID_PARAM_RESPONSE, LLOC_CAN_ID_SET_POSE,
    LLOC_CAN_ID_SET_POSE_SIGMA, LLOC_CAN_ID_RELOCALIZE, LLOC_CAN_ID_CMD_ACK, LLOC_CAN_ID_CAMERA_HEADING,
    LLOC_CAN_ID_CAMERA_HEADING, LLOC_CAN_ID_CAMERA_HEADING, 0x7FFu, 0x1FFFFFFFu,
};

static void prv_generated(const uint8_t *d, uint8_t dlc)
{
    PRV_CANON(camera_heading);
    PRV_CANON(localizer_pose);
    PRV_CANON(localizer_pose_cov);
    PRV_CANON(localizer_status);
    PRV_CANON(localizer_integrity);
    PRV_CANON(param_request);
    PRV_CANON(param_response);
    PRV_CANON(localizer_set_pose);
    PRV_CANON(localizer_set_pose_sigma);
    PRV_CANON(localizer_relocalize);
    PRV_CANON(localizer_command_ack);
}

/* lloc_can_raw_from_real / lloc_can_real_from_raw against cantools' double arithmetic */
static void prv_scaling(const uint8_t d[8])
{
    static const double scale[6] = {1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5};
    float v;
    memcpy(&v, d, sizeof v);
    const uint8_t k = (uint8_t)(d[4] % 6u);
    const int32_t lo = (d[5] & 1u) != 0u ? INT32_MIN : -524288, hi = (d[5] & 1u) != 0u ? INT32_MAX : 524287;
    int32_t raw = 0;
    const lloc_status_t st = lloc_can_raw_from_real(v, k, lo, hi, &raw);
    if (isnan(v) || isinf(v)) {
        FUZZ_CHECK(st == LLOC_ERR_NONFINITE && raw == (isnan(v) ? 0 : (v > 0.0f ? hi : lo)));
        return;
    }
    const double q = rint((double)v / scale[k]);
    const double want = q < (double)lo ? (double)lo : (q > (double)hi ? (double)hi : q);
    FUZZ_CHECK((double)raw == want && (st == LLOC_OK) == (q == want) && (st == LLOC_OK || st == LLOC_ERR_RANGE));
    FUZZ_CHECK(fabs((double)raw) >= 16777216.0 || lloc_can_real_from_raw(raw, k) == (float)((double)raw * scale[k]));
}

static void prv_encoders(fuzz_in_t *in, lloc_can_tx_t *tx)
{
    lloc_pose_t pose = {fuzz_f32(in), fuzz_f32(in), fuzz_f32(in)};
    lloc_real_t P9[9];
    for (unsigned k = 0; k < 9u; ++k) {
        P9[k] = fuzz_f32(in);
    }
    lloc_can_frame_t a, b;
    const lloc_status_t st = lloc_can_pose_encode(tx, &pose, P9, &a, &b);
    FUZZ_CHECK(st == LLOC_OK || st == LLOC_ERR_NONFINITE || st == LLOC_ERR_RANGE);
    if (st == LLOC_OK) {
        FUZZ_CHECK(a.id == LLOC_CAN_ID_POSE && a.dlc == 8u && b.id == LLOC_CAN_ID_POSE_COV && b.dlc == 8u);
    }
    lloc_can_status_t s = {fuzz_u8(in), fuzz_u32(in), fuzz_u32(in), fuzz_u32(in), fuzz_u32(in)};
    FUZZ_CHECK(lloc_can_status_encode(tx, &s, &a) == LLOC_OK && a.dlc == 8u);
    lloc_can_integ_t g;
    g.state = fuzz_u8(in);
    g.reasons = fuzz_u8(in);
    g.reloc_status = fuzz_u8(in);
    g.reloc_reason = fuzz_u8(in);
    g.pose_set = fuzz_u8(in);
    g.reloc_found = fuzz_u8(in);
    g.n_hyp = fuzz_u32(in);
    g.best_score = fuzz_f32(in);
    g.second_score = fuzz_f32(in);
    g.explained_share = fuzz_f32(in);
    g.bad_ms = fuzz_u32(in);
    FUZZ_CHECK(lloc_can_integ_encode(tx, &g, &a) == LLOC_OK && a.dlc == 8u);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = {data, size};
    lloc_can_heading_cfg_t cfg;
    lloc_can_heading_cfg_default(&cfg);
    cfg.max_counter_jump = (uint8_t)(1u + fuzz_u8(&in) % 255u);
    lloc_can_heading_rx_t rx;
    lloc_can_heading_rx_init(&rx, &cfg);
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    prv_encoders(&in, &tx);

    uint32_t now_us = 0u;
    uint32_t calls = 0u;
    while (in.n >= 12u) {
        const uint8_t sel = fuzz_u8(&in);
        const uint32_t id = prv_ids[sel & 15u] ^ ((sel & 0x10u) != 0u ? 1u : 0u);
        uint8_t dlc = fuzz_u8(&in);
        dlc = (dlc & 0x80u) != 0u ? (uint8_t)(dlc & 15u) : 8u;
        uint8_t d[16] = {0};
        for (unsigned k = 0; k < 8u; ++k) {
            d[k] = fuzz_u8(&in);
        }
        now_us += (uint32_t)fuzz_u16(&in) * 100u;

        lloc_can_heading_t h;
        const lloc_status_t hs = lloc_can_heading_decode(&rx, id, dlc, d, now_us, &h);
        calls++;
        FUZZ_CHECK(rx.stats.accepted + lloc_can_heading_rejected(&rx.stats) == calls);
        if (hs == LLOC_OK) {
            FUZZ_CHECK(isfinite(h.heading_rad) && h.heading_rad > (lloc_real_t)-PRV_PI - 1e-6f &&
                       h.heading_rad <= (lloc_real_t)PRV_PI + 1e-6f);
            FUZZ_CHECK(isfinite(h.var_rad2) && h.var_rad2 > 0 && h.var_rad2 <= cfg.max_var_rad2);
            FUZZ_CHECK(h.quality_pct <= 100u && h.age_ms <= cfg.max_age_ms);
        }

        lloc_can_cmd_t cmd;
        const lloc_status_t cs = lloc_can_cmd_decode(id, dlc, d, &cmd);
        if (cs == LLOC_OK || cs == LLOC_ERR_RANGE) {
            FUZZ_CHECK(cmd.kind >= LLOC_CAN_CMD_SET_POSE && cmd.kind <= LLOC_CAN_CMD_RELOCALIZE);
            FUZZ_CHECK(cmd.seq <= 15u);
            if (cs == LLOC_OK) {
                FUZZ_CHECK(isfinite(cmd.x_m) && isfinite(cmd.y_m) && isfinite(cmd.theta_rad));
                FUZZ_CHECK(isfinite(cmd.sigma_xy_m) && isfinite(cmd.sigma_theta_rad));
            }
            lloc_can_frame_t ack;
            FUZZ_CHECK(lloc_can_cmd_ack_encode(&cmd, cs, cmd.bad_arg, 0u, 0u, &ack) == LLOC_OK);
            FUZZ_CHECK(ack.id == LLOC_CAN_ID_CMD_ACK && ack.dlc == 8u);
        } else {
            FUZZ_CHECK(cs == LLOC_ERR_NOT_FOUND || cs == LLOC_ERR_FORMAT);
        }

        lloc_can_param_req_t pr;
        const lloc_status_t ps = lloc_can_param_request_decode(id, dlc, d, &pr);
        if (ps == LLOC_OK || ps == LLOC_ERR_RANGE || ps == LLOC_ERR_NONFINITE) {
            FUZZ_CHECK(pr.seq <= 15u);
            lloc_can_frame_t resp;
            FUZZ_CHECK(lloc_can_param_response_encode(&pr, ps, pr.value, &resp) == LLOC_OK);
            FUZZ_CHECK(resp.id == LLOC_CAN_ID_PARAM_RESPONSE && resp.dlc == 8u);
        } else {
            FUZZ_CHECK(ps == LLOC_ERR_NOT_FOUND || ps == LLOC_ERR_FORMAT);
        }
        prv_generated(d, dlc);
        prv_scaling(d);
    }
    return 0;
}
