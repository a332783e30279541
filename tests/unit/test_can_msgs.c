/* CAN: the generated pack/unpack and the scaling layer against the cantools vectors (bit for bit),
 * the scaling exhaustively against cantools' own double arithmetic (every half-LSB tie, every raw
 * value), frames packed by hand from the bit layout, and the hand-written layer: every heading
 * rejection counted, the encoders' scaling, saturation and refusals, and random frames that must
 * never crash. Vector files: $LLOC_VECTOR_DIR/can/ (default tests/vectors/can/, run from the
 * repository root). */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/can_msgs.h"
#include "lineloc/lineloc_can.h"
#include "lineloc/lineloc_can_scale.h"

#define HALF_MM_M 0.0005       /* half an LSB of PoseX/PoseY */
#define HALF_LSB_THETA_RAD 0.00005
#define FLOAT_REL_TOL 1e-6     /* float build: relative */

/* the scales as cantools holds them (the doubles nearest 10^-k), per decimals k */
static const double prv_scale_d[LINELOC_CAN_MAX_DECIMALS + 1u] = {1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5};

/* ---------------------------------------------------------------------------------------- */
/* Generic access to the generated code, one table row per signal                            */
/* ---------------------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    int64_t (*get_raw)(const void *m);   /* float signals: the IEEE bits */
    void (*set_raw)(void *m, int64_t raw);
    bool (*in_range)(int64_t raw);       /* the generated _is_in_range (false if the member cannot hold raw) */
    uint8_t decimals;                    /* lineloc_can_scale.h */
    int32_t raw_min, raw_max;
    bool is_float;
} prv_sig_t;

typedef struct {
    const char *name;
    const char *file;
    uint32_t id;
    size_t size;
    int (*unpack)(void *m, const uint8_t *src, size_t n);
    int (*pack)(uint8_t *dst, const void *m, size_t n);
    const prv_sig_t *sigs;
    size_t n_sigs;
} prv_msg_t;

#define MSG_FNS(msg)                                                                               \
    static int prv_unpack_##msg(void *m, const uint8_t *s, size_t n)                               \
    {                                                                                              \
        return lineloc_can_##msg##_unpack((struct lineloc_can_##msg##_t *)m, s, n);                \
    }                                                                                              \
    static int prv_pack_##msg(uint8_t *d, const void *m, size_t n)                                 \
    {                                                                                              \
        return lineloc_can_##msg##_pack(d, (const struct lineloc_can_##msg##_t *)m, n);            \
    }
#define PRV_MEMBER_T(msg, sig) __typeof__(((struct lineloc_can_##msg##_t *)NULL)->sig)
#define SIG_FNS(msg, sig)                                                                          \
    static int64_t prv_get_##msg##_##sig(const void *m)                                            \
    {                                                                                              \
        return (int64_t)((const struct lineloc_can_##msg##_t *)m)->sig;                            \
    }                                                                                              \
    static void prv_set_##msg##_##sig(void *m, int64_t v)                                          \
    {                                                                                              \
        ((struct lineloc_can_##msg##_t *)m)->sig = (PRV_MEMBER_T(msg, sig))v;                      \
    }                                                                                              \
    static bool prv_inr_##msg##_##sig(int64_t v)                                                   \
    {                                                                                              \
        return v == (int64_t)(PRV_MEMBER_T(msg, sig))v &&                                          \
               lineloc_can_##msg##_##sig##_is_in_range((PRV_MEMBER_T(msg, sig))v);                 \
    }
/* IEEE float signals: the raw value is the bit pattern */
#define SIG_FNS_F(msg, sig)                                                                        \
    static int64_t prv_get_##msg##_##sig(const void *m)                                            \
    {                                                                                              \
        uint32_t b;                                                                                \
        memcpy(&b, &((const struct lineloc_can_##msg##_t *)m)->sig, sizeof(b));                    \
        return (int64_t)b;                                                                         \
    }                                                                                              \
    static void prv_set_##msg##_##sig(void *m, int64_t v)                                          \
    {                                                                                              \
        const uint32_t b = (uint32_t)v;                                                            \
        memcpy(&((struct lineloc_can_##msg##_t *)m)->sig, &b, sizeof(b));                          \
    }                                                                                              \
    static bool prv_inr_##msg##_##sig(int64_t v)                                                   \
    {                                                                                              \
        const uint32_t b = (uint32_t)v;                                                            \
        float f;                                                                                   \
        memcpy(&f, &b, sizeof(f));                                                                 \
        return lineloc_can_##msg##_##sig##_is_in_range(f);                                         \
    }
#define SIG(msg, sig, nm, up) \
    { nm, prv_get_##msg##_##sig, prv_set_##msg##_##sig, prv_inr_##msg##_##sig, up##_DECIMALS, up##_RAW_MIN, \
      up##_RAW_MAX, false }
#define SIG_F(msg, sig, nm) { nm, prv_get_##msg##_##sig, prv_set_##msg##_##sig, prv_inr_##msg##_##sig, 0u, 0, 0, true }
#define MSG(msg, nm, file, id, tbl) \
    { nm, file, id, sizeof(struct lineloc_can_##msg##_t), prv_unpack_##msg, prv_pack_##msg, tbl, \
      sizeof(tbl) / sizeof(tbl[0]) }

MSG_FNS(camera_heading)
SIG_FNS(camera_heading, heading)
SIG_FNS(camera_heading, heading_var)
SIG_FNS(camera_heading, counter)
SIG_FNS(camera_heading, sample_age)
SIG_FNS(camera_heading, quality)
static const prv_sig_t prv_sigs_heading[] = {
    SIG(camera_heading, heading, "Heading", LINELOC_CAN_CAMERA_HEADING_HEADING),
    SIG(camera_heading, heading_var, "HeadingVar", LINELOC_CAN_CAMERA_HEADING_HEADING_VAR),
    SIG(camera_heading, counter, "Counter", LINELOC_CAN_CAMERA_HEADING_COUNTER),
    SIG(camera_heading, sample_age, "SampleAge", LINELOC_CAN_CAMERA_HEADING_SAMPLE_AGE),
    SIG(camera_heading, quality, "Quality", LINELOC_CAN_CAMERA_HEADING_QUALITY),
};

MSG_FNS(localizer_pose)
SIG_FNS(localizer_pose, pose_x)
SIG_FNS(localizer_pose, pose_y)
SIG_FNS(localizer_pose, pose_theta)
SIG_FNS(localizer_pose, counter)
static const prv_sig_t prv_sigs_pose[] = {
    SIG(localizer_pose, pose_x, "PoseX", LINELOC_CAN_LOCALIZER_POSE_POSE_X),
    SIG(localizer_pose, pose_y, "PoseY", LINELOC_CAN_LOCALIZER_POSE_POSE_Y),
    SIG(localizer_pose, pose_theta, "PoseTheta", LINELOC_CAN_LOCALIZER_POSE_POSE_THETA),
    SIG(localizer_pose, counter, "Counter", LINELOC_CAN_LOCALIZER_POSE_COUNTER),
};

MSG_FNS(localizer_pose_cov)
SIG_FNS(localizer_pose_cov, sigma_x)
SIG_FNS(localizer_pose_cov, sigma_y)
SIG_FNS(localizer_pose_cov, sigma_theta)
SIG_FNS(localizer_pose_cov, corr_xy)
SIG_FNS(localizer_pose_cov, corr_x_theta)
SIG_FNS(localizer_pose_cov, corr_y_theta)
SIG_FNS(localizer_pose_cov, counter)
static const prv_sig_t prv_sigs_cov[] = {
    SIG(localizer_pose_cov, sigma_x, "SigmaX", LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_X),
    SIG(localizer_pose_cov, sigma_y, "SigmaY", LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_Y),
    SIG(localizer_pose_cov, sigma_theta, "SigmaTheta", LINELOC_CAN_LOCALIZER_POSE_COV_SIGMA_THETA),
    SIG(localizer_pose_cov, corr_xy, "CorrXY", LINELOC_CAN_LOCALIZER_POSE_COV_CORR_XY),
    SIG(localizer_pose_cov, corr_x_theta, "CorrXTheta", LINELOC_CAN_LOCALIZER_POSE_COV_CORR_X_THETA),
    SIG(localizer_pose_cov, corr_y_theta, "CorrYTheta", LINELOC_CAN_LOCALIZER_POSE_COV_CORR_Y_THETA),
    SIG(localizer_pose_cov, counter, "Counter", LINELOC_CAN_LOCALIZER_POSE_COV_COUNTER),
};

MSG_FNS(localizer_status)
SIG_FNS(localizer_status, health_ekf_init)
SIG_FNS(localizer_status, health_lrf_ok)
SIG_FNS(localizer_status, health_heading_ok)
SIG_FNS(localizer_status, health_odom_ok)
SIG_FNS(localizer_status, health_config_defaults)
SIG_FNS(localizer_status, health_lost)
SIG_FNS(localizer_status, health_restart_pending)
SIG_FNS(localizer_status, health_degraded)
SIG_FNS(localizer_status, counter)
SIG_FNS(localizer_status, heading_fused)
SIG_FNS(localizer_status, heading_rejected)
SIG_FNS(localizer_status, lines_fused)
SIG_FNS(localizer_status, lrf_errors)
static const prv_sig_t prv_sigs_status[] = {
    SIG(localizer_status, health_ekf_init, "HealthEkfInit", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_EKF_INIT),
    SIG(localizer_status, health_lrf_ok, "HealthLrfOk", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_LRF_OK),
    SIG(localizer_status, health_heading_ok, "HealthHeadingOk", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_HEADING_OK),
    SIG(localizer_status, health_odom_ok, "HealthOdomOk", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_ODOM_OK),
    SIG(localizer_status, health_config_defaults, "HealthConfigDefaults",
        LINELOC_CAN_LOCALIZER_STATUS_HEALTH_CONFIG_DEFAULTS),
    SIG(localizer_status, health_lost, "HealthLost", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_LOST),
    SIG(localizer_status, health_restart_pending, "HealthRestartPending",
        LINELOC_CAN_LOCALIZER_STATUS_HEALTH_RESTART_PENDING),
    SIG(localizer_status, health_degraded, "HealthDegraded", LINELOC_CAN_LOCALIZER_STATUS_HEALTH_DEGRADED),
    SIG(localizer_status, counter, "Counter", LINELOC_CAN_LOCALIZER_STATUS_COUNTER),
    SIG(localizer_status, heading_fused, "HeadingFused", LINELOC_CAN_LOCALIZER_STATUS_HEADING_FUSED),
    SIG(localizer_status, heading_rejected, "HeadingRejected", LINELOC_CAN_LOCALIZER_STATUS_HEADING_REJECTED),
    SIG(localizer_status, lines_fused, "LinesFused", LINELOC_CAN_LOCALIZER_STATUS_LINES_FUSED),
    SIG(localizer_status, lrf_errors, "LrfErrors", LINELOC_CAN_LOCALIZER_STATUS_LRF_ERRORS),
};

MSG_FNS(param_request)
SIG_FNS(param_request, param_op)
SIG_FNS(param_request, param_seq)
SIG_FNS(param_request, param_id)
SIG_FNS_F(param_request, param_value)
static const prv_sig_t prv_sigs_req[] = {
    SIG(param_request, param_op, "ParamOp", LINELOC_CAN_PARAM_REQUEST_PARAM_OP),
    SIG(param_request, param_seq, "ParamSeq", LINELOC_CAN_PARAM_REQUEST_PARAM_SEQ),
    SIG(param_request, param_id, "ParamId", LINELOC_CAN_PARAM_REQUEST_PARAM_ID),
    SIG_F(param_request, param_value, "ParamValue"),
};

MSG_FNS(param_response)
SIG_FNS(param_response, param_op)
SIG_FNS(param_response, param_seq)
SIG_FNS(param_response, param_id)
SIG_FNS(param_response, param_result)
SIG_FNS_F(param_response, param_value)
static const prv_sig_t prv_sigs_resp[] = {
    SIG(param_response, param_op, "ParamOp", LINELOC_CAN_PARAM_RESPONSE_PARAM_OP),
    SIG(param_response, param_seq, "ParamSeq", LINELOC_CAN_PARAM_RESPONSE_PARAM_SEQ),
    SIG(param_response, param_id, "ParamId", LINELOC_CAN_PARAM_RESPONSE_PARAM_ID),
    SIG(param_response, param_result, "ParamResult", LINELOC_CAN_PARAM_RESPONSE_PARAM_RESULT),
    SIG_F(param_response, param_value, "ParamValue"),
};

MSG_FNS(localizer_integrity)
SIG_FNS(localizer_integrity, integ_state)
SIG_FNS(localizer_integrity, reloc_status)
SIG_FNS(localizer_integrity, reloc_reason)
SIG_FNS(localizer_integrity, pose_set)
SIG_FNS(localizer_integrity, reason_unexplained)
SIG_FNS(localizer_integrity, reason_nis)
SIG_FNS(localizer_integrity, reason_heading)
SIG_FNS(localizer_integrity, reason_cov)
SIG_FNS(localizer_integrity, reason_command)
SIG_FNS(localizer_integrity, reason_start)
SIG_FNS(localizer_integrity, reason_recovered)
SIG_FNS(localizer_integrity, reloc_found)
SIG_FNS(localizer_integrity, n_hyp)
SIG_FNS(localizer_integrity, reason_blind)
SIG_FNS(localizer_integrity, best_score)
SIG_FNS(localizer_integrity, second_score)
SIG_FNS(localizer_integrity, explained_share)
SIG_FNS(localizer_integrity, bad_time)
SIG_FNS(localizer_integrity, counter)
static const prv_sig_t prv_sigs_integ[] = {
    SIG(localizer_integrity, integ_state, "IntegState", LINELOC_CAN_LOCALIZER_INTEGRITY_INTEG_STATE),
    SIG(localizer_integrity, reloc_status, "RelocStatus", LINELOC_CAN_LOCALIZER_INTEGRITY_RELOC_STATUS),
    SIG(localizer_integrity, reloc_reason, "RelocReason", LINELOC_CAN_LOCALIZER_INTEGRITY_RELOC_REASON),
    SIG(localizer_integrity, pose_set, "PoseSet", LINELOC_CAN_LOCALIZER_INTEGRITY_POSE_SET),
    SIG(localizer_integrity, reason_unexplained, "ReasonUnexplained",
        LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_UNEXPLAINED),
    SIG(localizer_integrity, reason_nis, "ReasonNis", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_NIS),
    SIG(localizer_integrity, reason_heading, "ReasonHeading", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_HEADING),
    SIG(localizer_integrity, reason_cov, "ReasonCov", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_COV),
    SIG(localizer_integrity, reason_command, "ReasonCommand", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_COMMAND),
    SIG(localizer_integrity, reason_start, "ReasonStart", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_START),
    SIG(localizer_integrity, reason_recovered, "ReasonRecovered", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_RECOVERED),
    SIG(localizer_integrity, reloc_found, "RelocFound", LINELOC_CAN_LOCALIZER_INTEGRITY_RELOC_FOUND),
    SIG(localizer_integrity, n_hyp, "NHyp", LINELOC_CAN_LOCALIZER_INTEGRITY_N_HYP),
    SIG(localizer_integrity, reason_blind, "ReasonBlind", LINELOC_CAN_LOCALIZER_INTEGRITY_REASON_BLIND),
    SIG(localizer_integrity, best_score, "BestScore", LINELOC_CAN_LOCALIZER_INTEGRITY_BEST_SCORE),
    SIG(localizer_integrity, second_score, "SecondScore", LINELOC_CAN_LOCALIZER_INTEGRITY_SECOND_SCORE),
    SIG(localizer_integrity, explained_share, "ExplainedShare", LINELOC_CAN_LOCALIZER_INTEGRITY_EXPLAINED_SHARE),
    SIG(localizer_integrity, bad_time, "BadTime", LINELOC_CAN_LOCALIZER_INTEGRITY_BAD_TIME),
    SIG(localizer_integrity, counter, "Counter", LINELOC_CAN_LOCALIZER_INTEGRITY_COUNTER),
};

MSG_FNS(localizer_set_pose)
SIG_FNS(localizer_set_pose, pose_x)
SIG_FNS(localizer_set_pose, pose_y)
SIG_FNS(localizer_set_pose, pose_theta)
SIG_FNS(localizer_set_pose, cmd_seq)
static const prv_sig_t prv_sigs_set_pose[] = {
    SIG(localizer_set_pose, pose_x, "PoseX", LINELOC_CAN_LOCALIZER_SET_POSE_POSE_X),
    SIG(localizer_set_pose, pose_y, "PoseY", LINELOC_CAN_LOCALIZER_SET_POSE_POSE_Y),
    SIG(localizer_set_pose, pose_theta, "PoseTheta", LINELOC_CAN_LOCALIZER_SET_POSE_POSE_THETA),
    SIG(localizer_set_pose, cmd_seq, "CmdSeq", LINELOC_CAN_LOCALIZER_SET_POSE_CMD_SEQ),
};

MSG_FNS(localizer_set_pose_sigma)
SIG_FNS(localizer_set_pose_sigma, sigma_xy)
SIG_FNS(localizer_set_pose_sigma, sigma_theta)
SIG_FNS(localizer_set_pose_sigma, cmd_seq)
static const prv_sig_t prv_sigs_sigma[] = {
    SIG(localizer_set_pose_sigma, sigma_xy, "SigmaXY", LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_SIGMA_XY),
    SIG(localizer_set_pose_sigma, sigma_theta, "SigmaTheta", LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_SIGMA_THETA),
    SIG(localizer_set_pose_sigma, cmd_seq, "CmdSeq", LINELOC_CAN_LOCALIZER_SET_POSE_SIGMA_CMD_SEQ),
};

MSG_FNS(localizer_relocalize)
SIG_FNS(localizer_relocalize, cmd_seq)
static const prv_sig_t prv_sigs_reloc[] = {
    SIG(localizer_relocalize, cmd_seq, "CmdSeq", LINELOC_CAN_LOCALIZER_RELOCALIZE_CMD_SEQ),
};

MSG_FNS(localizer_command_ack)
SIG_FNS(localizer_command_ack, cmd_kind)
SIG_FNS(localizer_command_ack, cmd_seq)
SIG_FNS(localizer_command_ack, cmd_result)
SIG_FNS(localizer_command_ack, cmd_detail)
SIG_FNS(localizer_command_ack, integ_state)
SIG_FNS(localizer_command_ack, reloc_status)
static const prv_sig_t prv_sigs_ack[] = {
    SIG(localizer_command_ack, cmd_kind, "CmdKind", LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_KIND),
    SIG(localizer_command_ack, cmd_seq, "CmdSeq", LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_SEQ),
    SIG(localizer_command_ack, cmd_result, "CmdResult", LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_RESULT),
    SIG(localizer_command_ack, cmd_detail, "CmdDetail", LINELOC_CAN_LOCALIZER_COMMAND_ACK_CMD_DETAIL),
    SIG(localizer_command_ack, integ_state, "IntegState", LINELOC_CAN_LOCALIZER_COMMAND_ACK_INTEG_STATE),
    SIG(localizer_command_ack, reloc_status, "RelocStatus", LINELOC_CAN_LOCALIZER_COMMAND_ACK_RELOC_STATUS),
};

static const prv_msg_t prv_msgs[] = {
    MSG(camera_heading, "CameraHeading", "camera_heading.txt", 0x100u, prv_sigs_heading),
    MSG(localizer_pose, "LocalizerPose", "localizer_pose.txt", 0x180u, prv_sigs_pose),
    MSG(localizer_pose_cov, "LocalizerPoseCov", "localizer_pose_cov.txt", 0x181u, prv_sigs_cov),
    MSG(localizer_status, "LocalizerStatus", "localizer_status.txt", 0x182u, prv_sigs_status),
    MSG(param_request, "ParamRequest", "param_request.txt", 0x610u, prv_sigs_req),
    MSG(param_response, "ParamResponse", "param_response.txt", 0x611u, prv_sigs_resp),
    MSG(localizer_integrity, "LocalizerIntegrity", "localizer_integrity.txt", 0x183u, prv_sigs_integ),
    MSG(localizer_set_pose, "LocalizerSetPose", "localizer_set_pose.txt", 0x612u, prv_sigs_set_pose),
    MSG(localizer_set_pose_sigma, "LocalizerSetPoseSigma", "localizer_set_pose_sigma.txt", 0x613u, prv_sigs_sigma),
    MSG(localizer_relocalize, "LocalizerRelocalize", "localizer_relocalize.txt", 0x614u, prv_sigs_reloc),
    MSG(localizer_command_ack, "LocalizerCommandAck", "localizer_command_ack.txt", 0x615u, prv_sigs_ack),
};

/* ---------------------------------------------------------------------------------------- */
/* Vector files                                                                              */
/* ---------------------------------------------------------------------------------------- */

#define PRV_MAX_SIGS 24

typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint8_t data[8];
    bool from_raw;  /* a `rawframe`: packed from raw values (any in the bit width), no inputs */
    size_t n;
    char names[PRV_MAX_SIGS][32];
    double input[PRV_MAX_SIGS];
    int64_t raw[PRV_MAX_SIGS];
    double phys[PRV_MAX_SIGS];
} prv_vec_t;

static FILE *prv_open(const char *file)
{
    const char *dir = getenv("LLOC_VECTOR_DIR");
    char path[512];
    snprintf(path, sizeof(path), "%s/can/%s", dir != NULL ? dir : "tests/vectors", file);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        print_error("cannot open vector file %s (run from the repository root)\n", path);
    }
    return f;
}

static void prv_hex(const char *hex, uint8_t *out, uint8_t n)
{
    assert_int_equal(strlen(hex), 2u * n);
    for (uint8_t i = 0; i < n; ++i) {
        unsigned b = 0;
        assert_int_equal(sscanf(hex + 2 * i, "%2x", &b), 1);
        out[i] = (uint8_t)b;
    }
}

/* Read the next vector from f (a `frame` or `rawframe` line, then its `sig` lines). 0 at EOF. */
static int prv_next(FILE *f, prv_vec_t *v, char *pending, size_t pending_sz, const char *msg_name)
{
    char line[256];
    /* find the frame line (maybe already read as the end of the previous vector) */
    if (pending[0] == '\0') {
        do {
            if (fgets(line, sizeof(line), f) == NULL) {
                return 0;
            }
        } while (line[0] == '#' || line[0] == '\n');
    } else {
        snprintf(line, sizeof(line), "%s", pending);
        pending[0] = '\0';
    }
    char kind[16], name[64], hex[64];
    unsigned id = 0, dlc = 0;
    assert_int_equal(sscanf(line, "%15s %63s %x %u %63s", kind, name, &id, &dlc, hex), 5);
    assert_true(strcmp(kind, "frame") == 0 || strcmp(kind, "rawframe") == 0);
    assert_string_equal(name, msg_name);
    assert_true(dlc <= 8u);
    memset(v, 0, sizeof(*v));
    v->id = id;
    v->dlc = (uint8_t)dlc;
    v->from_raw = strcmp(kind, "rawframe") == 0;
    prv_hex(hex, v->data, v->dlc);
    while (fgets(line, sizeof(line), f) != NULL) {
        if (strncmp(line, "frame ", 6) == 0 || strncmp(line, "rawframe ", 9) == 0) {
            snprintf(pending, pending_sz, "%s", line);
            break;
        }
        char in[64], ph[64];
        long long raw = 0;
        assert_true(v->n < PRV_MAX_SIGS);
        assert_int_equal(sscanf(line, "sig %31s %63s %lld %63s", v->names[v->n], in, &raw, ph), 4);
        assert_true(v->from_raw == (strcmp(in, "-") == 0));
        v->input[v->n] = v->from_raw ? 0.0 : strtod(in, NULL);
        v->raw[v->n] = (int64_t)raw;
        v->phys[v->n] = strtod(ph, NULL);
        v->n++;
    }
    return 1;
}

/* got must be the lloc_real_t nearest cantools' double want, bit for bit (NaN: any NaN) */
static void prv_same_real(lloc_real_t got, double want, const char *what)
{
    const lloc_real_t w = (lloc_real_t)want;
    if (isnan(want)) {
        if (!isnan(got)) {
            print_error("%s: got %.9g, want nan\n", what, (double)got);
            fail();
        }
        return;
    }
    if (memcmp(&got, &w, sizeof(got)) != 0) {
        print_error("%s: got %.9g, want %.9g (cantools %.17g; not bit-identical)\n", what, (double)got,
                    (double)w, want);
        fail();
    }
}

/* Decode: the generated unpack gives cantools' raw values, lloc_can_real_from_raw the nearest
 * lloc_real_t to cantools' physical values. Encode (frames from inputs): lloc_can_raw_from_real
 * gives cantools' raw values, and the generated pack the same bytes. */
static void prv_check_vector(const prv_msg_t *m, const prv_vec_t *v, unsigned n_frame)
{
    uint8_t st[64];
    assert_true(m->size <= sizeof(st));
    assert_int_equal(v->id, m->id);
    assert_int_equal(v->n, m->n_sigs);
    memset(st, 0xA5, sizeof(st));
    assert_int_equal(m->unpack(st, v->data, v->dlc), 0);
    for (size_t i = 0; i < m->n_sigs; ++i) {
        const prv_sig_t *g = &m->sigs[i];
        assert_string_equal(v->names[i], g->name);
        const int64_t raw = g->get_raw(st);
        if (raw != v->raw[i]) {
            print_error("%s frame %u %s: raw %lld, cantools %lld\n", m->name, n_frame, g->name, (long long)raw,
                        (long long)v->raw[i]);
            fail();
        }
        if (g->is_float) {
            float f;
            const uint32_t b = (uint32_t)raw;
            memcpy(&f, &b, sizeof f);
            prv_same_real((lloc_real_t)f, v->phys[i], g->name);
        } else {
            prv_same_real(lloc_can_real_from_raw((int32_t)raw, g->decimals), v->phys[i], g->name);
        }
    }
    if (v->from_raw) {
        return;
    }
    memset(st, 0, sizeof(st));
    for (size_t i = 0; i < m->n_sigs; ++i) {
        const prv_sig_t *g = &m->sigs[i];
        if (g->is_float) {
            const float f = (float)v->input[i];
            uint32_t b;
            memcpy(&b, &f, sizeof b);
            g->set_raw(st, (int64_t)b);
            continue;
        }
        int32_t raw = 0;
        assert_int_equal(lloc_can_raw_from_real((lloc_real_t)v->input[i], g->decimals, g->raw_min, g->raw_max, &raw),
                         LLOC_OK);
        if (raw != v->raw[i]) {
            print_error("%s frame %u %s: encode %.17g -> raw %d, cantools %lld\n", m->name, n_frame, g->name,
                        v->input[i], raw, (long long)v->raw[i]);
            fail();
        }
        g->set_raw(st, raw);
    }
    uint8_t out[8];
    memset(out, 0xEE, sizeof(out));
    assert_int_equal(m->pack(out, st, sizeof(out)), (int)v->dlc);
    assert_memory_equal(out, v->data, v->dlc);
}

static void test_vectors_decode_and_encode_bit_for_bit(void **state)
{
    (void)state;
    unsigned total = 0, total_raw = 0;
    for (size_t k = 0; k < sizeof(prv_msgs) / sizeof(prv_msgs[0]); ++k) {
        const prv_msg_t *m = &prv_msgs[k];
        FILE *f = prv_open(m->file);
        assert_non_null(f);
        char pending[256] = "";
        prv_vec_t v;
        unsigned n_frames = 0, n_raw = 0;
        while (prv_next(f, &v, pending, sizeof(pending), m->name)) {
            prv_check_vector(m, &v, n_frames + n_raw);
            if (v.from_raw) {
                n_raw++;
            } else {
                n_frames++;
            }
        }
        fclose(f);
        assert_true(n_frames >= 20u);  /* a truncated file must not pass quietly */
        assert_true(n_raw >= 4u);
        total += n_frames;
        total_raw += n_raw;
    }
    assert_true(total >= 11u * 27u);  /* every message: min, max, zero and 24 random frames */
    assert_true(total_raw >= 11u * 6u);
}

/* tests/vectors/can/scaling.txt: one physical value -> status and raw, for every distinct scaling
 * (range ends, -0, ties, next to ties, half an LSB outside, far outside, NaN, infinities). */
static void test_scaling_vectors(void **state)
{
    (void)state;
    FILE *f = prv_open("scaling.txt");
    assert_non_null(f);
    char line[256];
    unsigned n = 0, n_ok = 0, n_range = 0, n_nonfinite = 0;
    while (fgets(line, sizeof(line), f) != NULL) {
        if (line[0] == '#' || line[0] == '\n') {
            continue;
        }
        char msg[64], sig[64], in[64], status[16];
        unsigned dec = 0;
        long lo = 0, hi = 0, want = 0;
        assert_int_equal(sscanf(line, "scale %63s %63s %u %ld %ld %63s %15s %ld", msg, sig, &dec, &lo, &hi, in, status,
                                &want),
                         8);
        const lloc_real_t v = (lloc_real_t)strtod(in, NULL);
        int32_t raw = 12345;
        const lloc_status_t st = lloc_can_raw_from_real(v, (uint8_t)dec, (int32_t)lo, (int32_t)hi, &raw);
        const lloc_status_t want_st = strcmp(status, "ok") == 0      ? LLOC_OK
                                      : strcmp(status, "range") == 0 ? LLOC_ERR_RANGE
                                                                     : LLOC_ERR_NONFINITE;
        if (st != want_st || raw != (int32_t)want) {
            print_error("%s.%s %s: status %d raw %d, want %s %ld\n", msg, sig, in, (int)st, raw, status, want);
            fail();
        }
        n++;
        n_ok += st == LLOC_OK ? 1u : 0u;
        n_range += st == LLOC_ERR_RANGE ? 1u : 0u;
        n_nonfinite += st == LLOC_ERR_NONFINITE ? 1u : 0u;
    }
    fclose(f);
    printf("    %u scaling vectors: %u ok, %u range, %u nonfinite\n", n, n_ok, n_range, n_nonfinite);
    assert_true(n >= 300u && n_ok >= 100u && n_range >= 100u && n_nonfinite >= 30u);
}

/* The scaling header's ranges are the generated _is_in_range's: both ends in, one past each out. */
static void test_scale_header_matches_generated_ranges(void **state)
{
    (void)state;
    for (size_t k = 0; k < sizeof(prv_msgs) / sizeof(prv_msgs[0]); ++k) {
        for (size_t i = 0; i < prv_msgs[k].n_sigs; ++i) {
            const prv_sig_t *g = &prv_msgs[k].sigs[i];
            if (g->is_float) {
                continue;
            }
            if (!g->in_range(g->raw_min) || !g->in_range(g->raw_max) || g->in_range((int64_t)g->raw_min - 1) ||
                g->in_range((int64_t)g->raw_max + 1)) {
                print_error("%s.%s: [%d, %d] is not the generated range\n", prv_msgs[k].name, g->name, g->raw_min,
                            g->raw_max);
                fail();
            }
            assert_true(g->decimals <= LINELOC_CAN_MAX_DECIMALS);
        }
    }
}

/* The generated unpack refuses short buffers instead of reading past them. */
static void test_generated_unpack_refuses_short_buffers(void **state)
{
    (void)state;
    uint8_t d[8] = {0};
    for (size_t k = 0; k < sizeof(prv_msgs) / sizeof(prv_msgs[0]); ++k) {
        uint8_t st[64];
        memset(st, 0, sizeof(st));
        for (size_t n = 0; n < 8u; ++n) {
            assert_true(prv_msgs[k].unpack(st, d, n) < 0);
            assert_true(prv_msgs[k].pack(d, st, n) < 0);
        }
    }
}

/* ---------------------------------------------------------------------------------------- */
/* The scaling against cantools' own double arithmetic, exhaustively                         */
/* ---------------------------------------------------------------------------------------- */

/* cantools' encode of v: round(v / scale) in double, half to even (rint, default rounding mode) */
static double prv_cantools_raw(float v, uint8_t k) { return rint((double)v / prv_scale_d[k]); }

static void prv_check_encode(float v, uint8_t k, int32_t lo, int32_t hi)
{
    int32_t raw = 0;
    const lloc_status_t st = lloc_can_raw_from_real((lloc_real_t)v, k, lo, hi, &raw);
    const double want = prv_cantools_raw(v, k);
    const lloc_status_t want_st = want < (double)lo || want > (double)hi ? LLOC_ERR_RANGE : LLOC_OK;
    const int32_t want_raw = want < (double)lo ? lo : (want > (double)hi ? hi : (int32_t)want);
    if (st != want_st || raw != want_raw) {
        print_error("10^-%u: %.9g (%a) -> %d (status %d), cantools %.0f\n", (unsigned)k, (double)v, (double)v, raw,
                    (int)st, want);
        fail();
    }
}

/* Every half-LSB tie n + 1/2 with |n| < 2^20 (2^17 for 10^-5), as the single nearest to it and
 * the two singles on either side: the exact ties (where the rounding rule shows: half to even,
 * and toward zero where cantools' quotient falls below the tie) and the values closest to them. */
static void test_scaling_every_tie_as_cantools(void **state)
{
    (void)state;
    const int32_t lim = 1 << 20;
    uint32_t checked = 0;
    for (uint8_t k = 1u; k <= LINELOC_CAN_MAX_DECIMALS; ++k) {
        const int32_t n_max = k == 5u ? (1 << 17) : lim;
        for (int32_t n = -n_max; n < n_max; ++n) {
            const float v0 = (float)(((double)n + 0.5) * prv_scale_d[k]);
            float v = nextafterf(nextafterf(v0, -INFINITY), -INFINITY);
            for (int d = 0; d < 5; ++d) {
                prv_check_encode(v, k, -lim, lim);
                v = nextafterf(v, INFINITY);
                checked++;
            }
        }
    }
    /* every exact single tie up to 2^31 for 10^-5, the scale whose ties cantools bends: v = j / 64 */
    for (int32_t j = 1; j < 1374389; j += 2) {
        prv_check_encode((float)j / 64.0f, 5u, INT32_MIN, INT32_MAX);
        prv_check_encode(-(float)j / 64.0f, 5u, INT32_MIN, INT32_MAX);
        checked += 2u;
    }
    printf("    %u values next to ties: as cantools\n", (unsigned)checked);
}

/* Random bit patterns (all exponents, subnormals, +-0, NaN, Inf) against cantools' arithmetic. */
static void test_scaling_random_floats_as_cantools(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 16u);
    for (uint32_t i = 0; i < 400000u; ++i) {
        const uint32_t b = (uint32_t)(lloc_rng_uniform(&rng) * 4294967296.0);
        float v;
        memcpy(&v, &b, sizeof v);
        const uint8_t k = (uint8_t)(i % (LINELOC_CAN_MAX_DECIMALS + 1u));
        const int32_t lo = i % 3u == 0u ? INT32_MIN : -524288, hi = i % 3u == 0u ? INT32_MAX : 524287;
        if (isnan(v) || isinf(v)) {
            int32_t raw = 0;
            assert_int_equal(lloc_can_raw_from_real((lloc_real_t)v, k, lo, hi, &raw), LLOC_ERR_NONFINITE);
            assert_int_equal(raw, isnan(v) ? 0 : (v > 0.0f ? hi : lo));
            continue;
        }
        prv_check_encode(v, k, lo, hi);
        /* and a value of the signal ranges' size: ~1e-4 .. 1e6 */
        const float w = (float)lloc_rng_range(&rng, -600.0, 600.0) * (i % 2u == 0u ? 1.0f : 1e-3f);
        prv_check_encode(w, k, lo, hi);
    }
    int32_t raw = 7;
    assert_int_equal(lloc_can_raw_from_real(LLOC_R(1.0), 6u, 0, 10, &raw), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_raw_from_real(LLOC_R(1.0), 0u, 10, 0, &raw), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_raw_from_real(LLOC_R(1.0), 0u, 0, 10, NULL), LLOC_ERR_ARG);
    assert_int_equal(raw, 7);
    /* NaN is 0 clamped into the range */
    assert_int_equal(lloc_can_raw_from_real(LLOC_R(NAN), 5u, 1, 65535, &raw), LLOC_ERR_NONFINITE);
    assert_int_equal(raw, 1);
}

/* Decode: every raw value |raw| <= 2^20 at every scale is the float nearest cantools' double
 * raw * scale (raw / 10^k in single precision is correctly rounded). */
static void test_scaling_decode_every_raw_as_cantools(void **state)
{
    (void)state;
    for (uint8_t k = 0u; k <= LINELOC_CAN_MAX_DECIMALS; ++k) {
        for (int32_t raw = -(1 << 20); raw <= (1 << 20); ++raw) {
            const lloc_real_t got = lloc_can_real_from_raw(raw, k);
            const lloc_real_t want = (lloc_real_t)((double)raw * prv_scale_d[k]);
            if (memcmp(&got, &want, sizeof got) != 0) {
                print_error("10^-%u: raw %d -> %.9g, cantools %.17g\n", (unsigned)k, raw, (double)got,
                            (double)raw * prv_scale_d[k]);
                fail();
            }
        }
    }
    assert_true(lloc_can_real_from_raw(5, 6u) == LLOC_R(0.0));
}

/* Ties: half to even (C's round() would go away from zero), and cantools' bend at 1e-5. */
static void test_scaling_ties(void **state)
{
    (void)state;
    int32_t r = 0;
    const struct {
        lloc_real_t v;
        uint8_t k;
        int32_t want;
    } rows[] = {
        {LLOC_R(0.125), 2u, 12},  {LLOC_R(-0.125), 2u, -12}, {LLOC_R(0.375), 2u, 38},  {LLOC_R(0.625), 2u, 62},
        {LLOC_R(0.0625), 3u, 62}, {LLOC_R(1.5625), 3u, 1562}, {LLOC_R(0.03125), 4u, 312}, {LLOC_R(0.5), 0u, 0},
        {LLOC_R(1.5), 0u, 2},     {LLOC_R(-2.5), 0u, -2},
        /* 0.484375 = 48437.5 LSB: cantools' quotient 48437.49999999999 -> 48437 (to even: 48438) */
        {LLOC_R(0.484375), 5u, 48437}, {LLOC_R(0.046875), 5u, 4688},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; ++i) {
        assert_int_equal(lloc_can_raw_from_real(rows[i].v, rows[i].k, -100000, 100000, &r), LLOC_OK);
        assert_int_equal(r, rows[i].want);
    }
    /* the integrity frame's BadTime from whole ms: half to even too */
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    const uint32_t ms[] = {150u, 250u, 350u, 1249u, 1250u, 1251u, 25449u, 25450u, 25451u, 25500u, 99999u};
    const uint8_t tenths[] = {2u, 2u, 4u, 12u, 12u, 13u, 254u, 254u, 255u, 255u, 255u};
    for (size_t i = 0; i < sizeof ms / sizeof ms[0]; ++i) {
        lloc_can_integ_t g;
        memset(&g, 0, sizeof g);
        g.bad_ms = ms[i];
        lloc_can_frame_t f;
        assert_int_equal(lloc_can_integ_encode(&tx, &g, &f), LLOC_OK);
        assert_int_equal(f.data[6], tenths[i]);
    }
}

/* ---------------------------------------------------------------------------------------- */
/* Frames packed by hand from the bit layout (independent of cantools)                       */
/* ---------------------------------------------------------------------------------------- */

static void prv_le64(uint64_t v, uint8_t out[8])
{
    for (int i = 0; i < 8; ++i) {
        out[i] = (uint8_t)(v >> (8 * i));
    }
}

static void test_hand_packed_heading_decodes(void **state)
{
    (void)state;
    /* Heading 0.1234 rad = raw 1234, HeadingVar 0.0265 = 2650, Counter 7, SampleAge 30 ms, Quality 90 */
    const uint64_t v = (uint64_t)1234u | ((uint64_t)2650u << 16) | ((uint64_t)7u << 32) |
                       ((uint64_t)30u << 40) | ((uint64_t)90u << 56);
    uint8_t d[8];
    prv_le64(v, d);
    const uint8_t literal[8] = {0xD2, 0x04, 0x5A, 0x0A, 0x07, 0x1E, 0x00, 0x5A};
    assert_memory_equal(d, literal, 8);

    lloc_can_heading_cfg_t cfg;
    lloc_can_heading_cfg_default(&cfg);
    lloc_can_heading_rx_t rx;
    lloc_can_heading_rx_init(&rx, &cfg);
    lloc_can_heading_t h;
    assert_int_equal(lloc_can_heading_decode(&rx, 0x100u, 8u, d, 1000000u, &h), LLOC_OK);
    assert_near(h.heading_rad, 0.1234, 0.1234 * FLOAT_REL_TOL);
    assert_near(h.var_rad2, 0.0265, 0.0265 * FLOAT_REL_TOL);
    assert_int_equal(h.counter, 7);
    assert_int_equal(h.age_ms, 30);
    assert_int_equal(h.quality_pct, 90);
    assert_int_equal(h.t_sample_us, 1000000u - 30000u);
    assert_int_equal(h.lost_before, 0);
    assert_int_equal(rx.stats.accepted, 1);

    /* negative heading: -1.5 rad = raw -15000 (two's complement 0xC568) */
    d[0] = 0x68;
    d[1] = 0xC5;
    d[4] = 8;
    assert_int_equal(lloc_can_heading_decode(&rx, 0x100u, 8u, d, 0u, &h), LLOC_OK);
    assert_near(h.heading_rad, -1.5, 1.5 * FLOAT_REL_TOL);
    assert_int_equal(h.t_sample_us, (uint32_t)(0u - 30000u));  /* wraps like the clock */
}

static void test_hand_packed_pose_and_cov(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    tx.pose_counter = 19;  /* cov frame carries 19 mod 16 = 3 */
    const lloc_pose_t pose = {LLOC_R(-1.5), LLOC_R(2.25), LLOC_R(-0.5)};
    /* sigmas 0.1 m, 0.2 m, 0.05 rad; correlations 0.5, -0.25, 0 */
    const lloc_real_t P[9] = {LLOC_R(0.01),   LLOC_R(0.01),  LLOC_R(-0.00125),
                              LLOC_R(0.01),   LLOC_R(0.04),  LLOC_R(0.0),
                              LLOC_R(-0.00125), LLOC_R(0.0), LLOC_R(0.0025)};
    lloc_can_frame_t fp, fc;
    assert_int_equal(lloc_can_pose_encode(&tx, &pose, P, &fp, &fc), LLOC_OK);
    assert_int_equal(fp.id, 0x180u);
    assert_int_equal(fp.dlc, 8u);
    assert_int_equal(fc.id, 0x181u);
    assert_int_equal(tx.pose_counter, 20);

    /* PoseX -1500 (20 bits), PoseY 2250 (20 bits), PoseTheta -5000 (16 bits), Counter 19 */
    const uint64_t vp = ((uint64_t)(uint32_t)-1500 & 0xFFFFFu) | (((uint64_t)2250u & 0xFFFFFu) << 20) |
                        (((uint64_t)(uint16_t)-5000) << 40) | ((uint64_t)19u << 56);
    uint8_t want[8];
    prv_le64(vp, want);
    assert_memory_equal(fp.data, want, 8);

    /* SigmaX 100, SigmaY 200, SigmaTheta 50 (12 bits each); Corr 50, -25, 0 (8 bits); Counter 3 */
    const uint64_t vc = (uint64_t)100u | ((uint64_t)200u << 12) | ((uint64_t)50u << 24) |
                        ((uint64_t)50u << 36) | ((uint64_t)(uint8_t)-25 << 44) | ((uint64_t)0u << 52) |
                        ((uint64_t)3u << 60);
    prv_le64(vc, want);
    assert_memory_equal(fc.data, want, 8);
}

static void test_hand_packed_status_and_param(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    tx.status_counter = 255;
    const lloc_can_status_t st = {LLOC_CAN_HEALTH_EKF_INIT | LLOC_CAN_HEALTH_HEADING_OK |
                                      LLOC_CAN_HEALTH_LOST | LLOC_CAN_HEALTH_DEGRADED /* bit 7 */,
                                  70000u, 3u, 300u, 257u};
    lloc_can_frame_t f;
    assert_int_equal(lloc_can_status_encode(&tx, &st, &f), LLOC_OK);
    assert_int_equal(f.id, 0x182u);
    assert_int_equal(tx.status_counter, 0);  /* wraps */
    const uint64_t vs = (uint64_t)0xA5u | ((uint64_t)255u << 8) | ((uint64_t)(70000u - 65536u) << 16) |
                        ((uint64_t)3u << 32) | ((uint64_t)255u << 48) | ((uint64_t)1u << 56);
    uint8_t want[8];
    prv_le64(vs, want);
    assert_memory_equal(f.data, want, 8);

    /* ParamRequest SET seq 5 id 0x1234 value 0.25f (0x3E800000), byte 3 reserved */
    const uint8_t req[8] = {0x51, 0x34, 0x12, 0x00, 0x00, 0x00, 0x80, 0x3E};
    lloc_can_param_req_t r;
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, req, &r), LLOC_OK);
    assert_int_equal(r.op, LLOC_CAN_PARAM_SET);
    assert_int_equal(r.seq, 5);
    assert_int_equal(r.param_id, 0x1234);
    assert_true(r.value == LLOC_R(0.25));

    /* response: echo + result -2 (0xFE) + value 1.5f (0x3FC00000) */
    assert_int_equal(lloc_can_param_response_encode(&r, LLOC_ERR_RANGE, LLOC_R(1.5), &f), LLOC_OK);
    const uint8_t resp[8] = {0x51, 0x34, 0x12, 0xFE, 0x00, 0x00, 0xC0, 0x3F};
    assert_int_equal(f.id, 0x611u);
    assert_int_equal(f.dlc, 8u);
    assert_memory_equal(f.data, resp, 8);
}

/* ---------------------------------------------------------------------------------------- */
/* Heading receiver: every rejection counted                                                 */
/* ---------------------------------------------------------------------------------------- */

static void prv_heading_frame(uint8_t d[8], int16_t heading_raw, uint16_t var_raw, uint8_t counter,
                              uint16_t age_ms, uint8_t quality)
{
    const uint64_t v = (uint64_t)(uint16_t)heading_raw | ((uint64_t)var_raw << 16) |
                       ((uint64_t)counter << 32) | ((uint64_t)age_ms << 40) | ((uint64_t)quality << 56);
    prv_le64(v, d);
}

typedef struct {
    lloc_can_heading_cfg_t cfg;
    lloc_can_heading_rx_t rx;
    lloc_can_heading_t out;
    uint8_t counter;
} prv_rx_fixture_t;

static void prv_fixture(prv_rx_fixture_t *fx)
{
    lloc_can_heading_cfg_default(&fx->cfg);
    lloc_can_heading_rx_init(&fx->rx, &fx->cfg);
    fx->counter = 0;
    memset(&fx->out, 0, sizeof(fx->out));
}

/* send a good frame with counter c */
static lloc_status_t prv_send(prv_rx_fixture_t *fx, int16_t h, uint16_t var, uint8_t c, uint16_t age, uint8_t q)
{
    uint8_t d[8];
    prv_heading_frame(d, h, var, c, age, q);
    return lloc_can_heading_decode(&fx->rx, LLOC_CAN_ID_CAMERA_HEADING, 8u, d, 5000000u, &fx->out);
}

static void test_heading_cfg(void **state)
{
    (void)state;
    lloc_can_heading_cfg_t c;
    lloc_can_heading_cfg_default(&c);
    const char *bad = "x";
    assert_int_equal(lloc_can_heading_cfg_validate(&c, &bad), LLOC_OK);
    assert_null(bad);
    c.max_var_rad2 = LLOC_R(NAN);
    assert_int_equal(lloc_can_heading_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "can_heading.max_var_rad2");
    lloc_can_heading_cfg_default(&c);
    c.max_counter_jump = 0;
    assert_int_equal(lloc_can_heading_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "can_heading.max_counter_jump");
    lloc_can_heading_cfg_default(&c);
    c.max_age_ms = 0;
    assert_int_equal(lloc_can_heading_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_int_equal(lloc_can_heading_cfg_validate(NULL, &bad), LLOC_ERR_ARG);
}

static void test_heading_wrong_id_and_dlc(void **state)
{
    (void)state;
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    uint8_t d[8];
    prv_heading_frame(d, 100, 2650, 1, 10, 50);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x101u, 8u, d, 0u, &fx.out), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x180u, 8u, d, 0u, &fx.out), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x80000100u, 8u, d, 0u, &fx.out), LLOC_ERR_NOT_FOUND);
    assert_int_equal(fx.rx.stats.wrong_id, 3);
    for (uint8_t dlc = 0; dlc <= 15u; ++dlc) {
        if (dlc == 8u) {
            continue;
        }
        assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x100u, dlc, d, 0u, &fx.out), LLOC_ERR_FORMAT);
    }
    assert_int_equal(fx.rx.stats.wrong_dlc, 15);
    assert_int_equal(fx.rx.stats.accepted, 0);
    assert_false(fx.rx.have_counter);  /* malformed frames do not set the counter reference */
    /* NULLs: refused, not counted */
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x100u, 8u, NULL, 0u, &fx.out), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x100u, 8u, d, 0u, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_heading_decode(NULL, 0x100u, 8u, d, 0u, &fx.out), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_heading_rejected(&fx.rx.stats), 18);
}

static void test_heading_counter_repeat_jump_resync_wrap(void **state)
{
    (void)state;
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    assert_int_equal(prv_send(&fx, 100, 2650, 250, 10, 50), LLOC_OK);     /* first: any counter */
    assert_int_equal(prv_send(&fx, 100, 2650, 250, 10, 50), LLOC_ERR_STATE); /* repeat */
    assert_int_equal(fx.rx.stats.repeated, 1);
    assert_int_equal(prv_send(&fx, 100, 2650, 251, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 0);
    /* 251 -> 254: two lost, the frame itself accepted */
    assert_int_equal(prv_send(&fx, 100, 2650, 254, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 2);
    assert_int_equal(fx.rx.stats.lost, 2);
    /* wrap 254 -> 255 -> 0 -> 3 (two lost across the wrap) */
    assert_int_equal(prv_send(&fx, 100, 2650, 255, 10, 50), LLOC_OK);
    assert_int_equal(prv_send(&fx, 100, 2650, 0, 10, 50), LLOC_OK);
    assert_int_equal(prv_send(&fx, 100, 2650, 3, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 2);
    assert_int_equal(fx.rx.stats.lost, 4);
    /* exactly max_counter_jump (10) still counts as loss; 11 is a restart */
    assert_int_equal(prv_send(&fx, 100, 2650, 13, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 9);
    assert_int_equal(prv_send(&fx, 100, 2650, 24, 10, 50), LLOC_ERR_STATE);
    assert_int_equal(fx.rx.stats.resync, 1);
    assert_int_equal(fx.rx.stats.lost, 13);                                  /* not counted as loss */
    assert_int_equal(prv_send(&fx, 100, 2650, 25, 10, 50), LLOC_OK);      /* re-synchronised */
    assert_int_equal(fx.out.lost_before, 0);
    /* a counter going backwards (an old frame) is a resync too */
    assert_int_equal(prv_send(&fx, 100, 2650, 20, 10, 50), LLOC_ERR_STATE);
    assert_int_equal(fx.rx.stats.resync, 2);
    assert_int_equal(fx.rx.stats.accepted, 8);
    assert_int_equal(lloc_can_heading_rejected(&fx.rx.stats), 3);
}

static void test_heading_values_rejected_and_counted(void **state)
{
    (void)state;
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    uint8_t c = 0;
    assert_int_equal(prv_send(&fx, 0, 2650, c++, 10, 50), LLOC_OK);
    /* camera's NaN */
    assert_int_equal(prv_send(&fx, INT16_MIN, 2650, c++, 10, 50), LLOC_ERR_NONFINITE);
    assert_int_equal(fx.rx.stats.not_available, 1);
    /* heading just past +-3.1416 */
    assert_int_equal(prv_send(&fx, 31417, 2650, c++, 10, 50), LLOC_ERR_RANGE);
    assert_int_equal(prv_send(&fx, -31417, 2650, c++, 10, 50), LLOC_ERR_RANGE);
    assert_int_equal(prv_send(&fx, INT16_MAX, 2650, c++, 10, 50), LLOC_ERR_RANGE);
    /* variance 0, variance above the configured 0.5 rad^2 */
    assert_int_equal(prv_send(&fx, 0, 0, c++, 10, 50), LLOC_ERR_RANGE);
    assert_int_equal(prv_send(&fx, 0, 50001, c++, 10, 50), LLOC_ERR_RANGE);
    /* quality above 100 % */
    assert_int_equal(prv_send(&fx, 0, 2650, c++, 10, 101), LLOC_ERR_RANGE);
    assert_int_equal(fx.rx.stats.out_of_range, 6);
    /* stale: 201 ms > 200 ms; 200 ms passes */
    assert_int_equal(prv_send(&fx, 0, 2650, c++, 201, 50), LLOC_ERR_TIMEOUT);
    assert_int_equal(prv_send(&fx, 0, 2650, c++, 65535, 50), LLOC_ERR_TIMEOUT);
    assert_int_equal(fx.rx.stats.stale, 2);
    assert_int_equal(prv_send(&fx, 0, 2650, c++, 200, 50), LLOC_OK);
    /* the rejected frames were well formed: no loss reported across them */
    assert_int_equal(fx.out.lost_before, 0);
    assert_int_equal(fx.rx.stats.lost, 0);
    /* edges that pass: +-31416 (wrapped into (-pi, pi]), variance just under 0.5 (raw 50000 is
     * 0.5000000000000001 in double: which side of 0.5 it lands is not worth pinning), quality 100 */
    assert_int_equal(prv_send(&fx, 31416, 49999, c++, 0, 100), LLOC_OK);
    assert_true(fx.out.heading_rad <= LLOC_PI && fx.out.heading_rad > -LLOC_PI);
    assert_near(fabs(fx.out.heading_rad), 3.14159265, 1e-4);
    assert_near(fx.out.var_rad2, 0.49999, 0.5 * FLOAT_REL_TOL);
    assert_int_equal(prv_send(&fx, -31416, 1, c++, 0, 0), LLOC_OK);
    assert_true(fx.out.heading_rad <= LLOC_PI && fx.out.heading_rad > -LLOC_PI);
    assert_int_equal(fx.rx.stats.accepted, 4);
    assert_int_equal(lloc_can_heading_rejected(&fx.rx.stats), 9);
    /* a repeat of a rejected frame's counter is a repeat (reference moved) */
    assert_int_equal(prv_send(&fx, 0, 2650, (uint8_t)(c - 1u), 0, 0), LLOC_ERR_STATE);
    assert_int_equal(fx.rx.stats.repeated, 1);
}

/* Random frames (any id, dlc, bytes): never a crash, every frame lands in exactly one counter,
 * and accepted samples always satisfy the documented ranges. */
static void test_heading_random_frames(void **state)
{
    (void)state;
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 42u);
    const uint32_t n = 20000u;
    for (uint32_t i = 0; i < n; ++i) {
        uint8_t d[8];
        for (int k = 0; k < 8; ++k) {
            d[k] = (uint8_t)(lloc_rng_uniform(&rng) * 256.0);
        }
        const uint32_t id = lloc_rng_uniform(&rng) < 0.8 ? 0x100u : (uint32_t)(lloc_rng_uniform(&rng) * 2048.0);
        const uint8_t dlc = lloc_rng_uniform(&rng) < 0.8 ? 8u : (uint8_t)(lloc_rng_uniform(&rng) * 16.0);
        if (lloc_rng_uniform(&rng) < 0.5) {
            d[4] = (uint8_t)(fx.rx.last_counter + 1u);  /* often in sequence, so values get checked */
        }
        const lloc_status_t st = lloc_can_heading_decode(&fx.rx, id, dlc, d, i * 1000u, &fx.out);
        if (st == LLOC_OK) {
            assert_true(fx.out.heading_rad > -LLOC_PI && fx.out.heading_rad <= LLOC_PI);
            assert_true(fx.out.var_rad2 > LLOC_R(0.0) && fx.out.var_rad2 <= fx.cfg.max_var_rad2);
            assert_true(fx.out.age_ms <= fx.cfg.max_age_ms);
            assert_true(fx.out.quality_pct <= 100u);
        }
    }
    assert_int_equal(fx.rx.stats.accepted + lloc_can_heading_rejected(&fx.rx.stats), n);
    assert_true(fx.rx.stats.accepted > 0u);
    assert_true(fx.rx.stats.out_of_range > 0u && fx.rx.stats.stale > 0u && fx.rx.stats.wrong_id > 0u);
}

/* The genuine camera stream mixed with garbage on the bus (issue 15): 216 items at random places
 * among 600 genuine frames -- random frames on the heading id (any counter, any values), heading
 * frames with a wrong DLC, junk on other ids. Every garbage item is dropped and counted, and no
 * genuine frame is lost: an out-of-sequence counter never moves the reference by itself. */
typedef struct {
    uint32_t genuine_sent;
    uint32_t genuine_accepted;
    uint32_t garbage_sent;
    uint32_t garbage_accepted;
} prv_mix_result_t;

static void prv_random_bytes(lloc_rng_t *rng, uint8_t d[8])
{
    for (int k = 0; k < 8; ++k) {
        d[k] = (uint8_t)(lloc_rng_uniform(rng) * 256.0);
    }
}

/* One genuine frame: a heading that turns slowly, sigma 9.3 deg, 10..69 ms old, quality 40..99. */
static void prv_genuine(lloc_rng_t *rng, uint32_t k, uint8_t counter, uint8_t d[8])
{
    const int16_t h = (int16_t)((int32_t)(k * 97u % 62832u) - 31416);
    prv_heading_frame(d, h, 2650u, counter, (uint16_t)(10u + (uint32_t)(lloc_rng_uniform(rng) * 60.0)),
                      (uint8_t)(40u + (uint32_t)(lloc_rng_uniform(rng) * 60.0)));
}

static prv_mix_result_t prv_mix(uint32_t seed, uint32_t n_genuine, uint32_t n_garbage)
{
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    prv_mix_result_t r = {0u, 0u, 0u, 0u};
    /* each garbage item goes before a genuine frame drawn at random (several may share one) */
    static uint8_t before[1024];
    assert_true(n_genuine <= sizeof before);
    memset(before, 0, sizeof before);
    for (uint32_t g = 0; g < n_garbage; ++g) {
        before[(uint32_t)(lloc_rng_uniform(&rng) * (double)n_genuine)]++;
    }
    for (uint32_t k = 0; k < n_genuine; ++k) {
        for (uint8_t q = 0; q < before[k]; ++q) {
            uint8_t d[8];
            prv_random_bytes(&rng, d);
            const double kind = lloc_rng_uniform(&rng);
            uint32_t id = LLOC_CAN_ID_CAMERA_HEADING;
            uint8_t dlc = 8u;
            if (kind < 0.25) {
                dlc = (uint8_t)(lloc_rng_uniform(&rng) * 8.0);  /* 0..7 */
            } else if (kind < 0.5) {
                id = (uint32_t)(lloc_rng_uniform(&rng) * 2048.0);
                dlc = (uint8_t)(lloc_rng_uniform(&rng) * 9.0);
            }
            const uint32_t now_us = k * 100000u + 50000u;
            if (lloc_can_heading_decode(&fx.rx, id, dlc, d, now_us, &fx.out) == LLOC_OK) {
                r.garbage_accepted++;
            }
            r.garbage_sent++;
        }
        uint8_t d[8];
        prv_genuine(&rng, k, (uint8_t)(k + 17u), d);
        if (lloc_can_heading_decode(&fx.rx, LLOC_CAN_ID_CAMERA_HEADING, 8u, d, k * 100000u, &fx.out) == LLOC_OK) {
            r.genuine_accepted++;
        }
        r.genuine_sent++;
    }
    assert_int_equal(fx.rx.stats.accepted + lloc_can_heading_rejected(&fx.rx.stats),
                     r.genuine_sent + r.garbage_sent);
    return r;
}

static void prv_check_mix(uint32_t seed, uint32_t n_genuine, uint32_t n_garbage)
{
    const prv_mix_result_t r = prv_mix(seed, n_genuine, n_garbage);
    printf("    garbage: %u items, %u accepted; genuine: %u sent, %u accepted (%.1f %% lost)\n",
           (unsigned)r.garbage_sent, (unsigned)r.garbage_accepted, (unsigned)r.genuine_sent,
           (unsigned)r.genuine_accepted, 100.0 * (double)(r.genuine_sent - r.genuine_accepted) / r.genuine_sent);
    assert_int_equal(r.garbage_sent, n_garbage);
    assert_int_equal(r.garbage_accepted, 0u);
    assert_int_equal(r.genuine_accepted, r.genuine_sent);
}

/* The real camera's own irregularities: a stale stretch and a "no heading" stretch longer than
 * max_counter_jump cost no frame after them; a restart (counter jumps) costs exactly its first
 * frame, which cannot be told from one frame of garbage until the next one follows it. */
static void test_heading_stretches_and_restart(void **state)
{
    (void)state;
    prv_rx_fixture_t fx;
    prv_fixture(&fx);
    uint8_t c = 200u;
    assert_int_equal(prv_send(&fx, 100, 2650, c++, 10, 50), LLOC_OK);
    for (int i = 0; i < 25; ++i) {  /* 2.5 s of stale frames, counters going on (and wrapping) */
        assert_int_equal(prv_send(&fx, 100, 2650, c++, 900, 50), LLOC_ERR_TIMEOUT);
    }
    assert_int_equal(prv_send(&fx, 100, 2650, c++, 10, 50), LLOC_OK);  /* the first fresh one */
    assert_int_equal(fx.out.lost_before, 0);
    for (int i = 0; i < 30; ++i) {
        assert_int_equal(prv_send(&fx, INT16_MIN, 2650, c++, 10, 50), LLOC_ERR_NONFINITE);
    }
    c = (uint8_t)(c + 2u);  /* two frames lost on the bus */
    assert_int_equal(prv_send(&fx, 100, 2650, c++, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 2);
    assert_int_equal(fx.rx.stats.resync, 0);
    /* garbage inside a stale stretch: the stretch's chain holds */
    assert_int_equal(prv_send(&fx, 100, 2650, c++, 900, 50), LLOC_ERR_TIMEOUT);
    uint8_t g[8];
    prv_heading_frame(g, 5, 7, (uint8_t)(c + 100u), 4000, 200);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x100u, 8u, g, 0u, &fx.out), LLOC_ERR_STATE);
    for (int i = 0; i < 12; ++i) {
        assert_int_equal(prv_send(&fx, 100, 2650, c++, 900, 50), LLOC_ERR_TIMEOUT);
    }
    assert_int_equal(prv_send(&fx, 100, 2650, c++, 10, 50), LLOC_OK);
    assert_int_equal(fx.rx.stats.resync, 1);
    /* the camera restarts at counter 0: its first frame is dropped, the second accepted */
    const uint32_t acc = fx.rx.stats.accepted;
    assert_int_equal(prv_send(&fx, 100, 2650, 0u, 10, 50), LLOC_ERR_STATE);
    assert_int_equal(fx.rx.stats.resync, 2);
    assert_int_equal(prv_send(&fx, 100, 2650, 1u, 10, 50), LLOC_OK);
    assert_int_equal(fx.out.lost_before, 0);
    assert_int_equal(prv_send(&fx, 100, 2650, 2u, 10, 50), LLOC_OK);
    assert_int_equal(fx.rx.stats.accepted, acc + 2u);
    /* one frame of garbage with good values and a far counter is only a candidate */
    prv_heading_frame(g, 5, 2650, 77u, 10, 50);
    assert_int_equal(lloc_can_heading_decode(&fx.rx, 0x100u, 8u, g, 0u, &fx.out), LLOC_ERR_STATE);
    assert_int_equal(prv_send(&fx, 100, 2650, 3u, 10, 50), LLOC_OK);
    assert_int_equal(prv_send(&fx, 100, 2650, 4u, 10, 50), LLOC_OK);
    assert_int_equal(fx.rx.stats.accepted + lloc_can_heading_rejected(&fx.rx.stats), 1u + 25u + 1u + 30u + 1u + 1u +
                                                                                      1u + 12u + 1u + 3u + 3u);
}

static void test_heading_garbage_on_the_bus_costs_no_genuine_frame(void **state)
{
    (void)state;
    prv_check_mix(15u, 216u, 216u);  /* as dense as the run: about one item per genuine frame */
    prv_check_mix(15u, 600u, 216u);
    for (uint32_t seed = 1u; seed <= 20u; ++seed) {
        prv_check_mix(seed, 300u, 216u);
    }
}

/* ---------------------------------------------------------------------------------------- */
/* Encoders                                                                                  */
/* ---------------------------------------------------------------------------------------- */

static void prv_P_diag(lloc_real_t P[9], lloc_real_t a, lloc_real_t b, lloc_real_t c)
{
    memset(P, 0, 9 * sizeof(P[0]));
    P[0] = a;
    P[4] = b;
    P[8] = c;
}

static void test_pose_encode_round_trip_and_wrap(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    lloc_real_t P[9];
    prv_P_diag(P, LLOC_R(1e-4), LLOC_R(1e-4), LLOC_R(1e-4));
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 7u);
    for (int i = 0; i < 2000; ++i) {
        const lloc_pose_t p = {(lloc_real_t)lloc_rng_range(&rng, -500.0, 500.0),
                               (lloc_real_t)lloc_rng_range(&rng, -500.0, 500.0),
                               (lloc_real_t)lloc_rng_range(&rng, -10.0, 10.0)};
        lloc_can_frame_t fp, fc;
        assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_OK);
        struct lineloc_can_localizer_pose_t m;
        assert_int_equal(lineloc_can_localizer_pose_unpack(&m, fp.data, fp.dlc), 0);
        assert_near((double)m.pose_x * 1e-3, p.x_m, HALF_MM_M);
        assert_near((double)m.pose_y * 1e-3, p.y_m, HALF_MM_M);
        const double dth = (double)m.pose_theta * 1e-4 -
                           (double)lloc_wrap_pi(p.theta_rad);
        assert_near(dth, 0.0, HALF_LSB_THETA_RAD + 1e-6);  /* + float wrap error */
        assert_int_equal(m.counter, (uint8_t)i);
        struct lineloc_can_localizer_pose_cov_t c;
        assert_int_equal(lineloc_can_localizer_pose_cov_unpack(&c, fc.data, fc.dlc), 0);
        assert_int_equal(c.counter, (uint8_t)i & 0x0Fu);
        assert_int_equal(c.sigma_x, 10);  /* 0.01 m */
    }
}

/* A finite theta too large for lloc_wrap_pi (float: beyond about 2e9 rad) is refused with
 * LLOC_ERR_RANGE and nothing written; it reached the int16 conversion before (undefined; found
 * by tools/fuzz/fuzz_can, regression input tools/fuzz/regress/can/). Large angles that do wrap
 * still encode within (-pi, pi]. */
static void test_pose_encode_huge_theta(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    lloc_real_t P[9];
    prv_P_diag(P, LLOC_R(1e-4), LLOC_R(1e-4), LLOC_R(1e-4));
    const lloc_real_t thetas[] = {LLOC_R(1e30), LLOC_R(-3.0e38), LLOC_R(2.0e35), LLOC_R(1e6), LLOC_R(-12345.6)};
    unsigned refused = 0u;
    for (size_t i = 0; i < sizeof thetas / sizeof thetas[0]; ++i) {
        const lloc_real_t w = lloc_wrap_pi(thetas[i]);
        const bool wraps = w >= -LLOC_PI && w <= LLOC_PI;
        const lloc_pose_t p = {LLOC_R(1.0), LLOC_R(2.0), thetas[i]};
        lloc_can_frame_t fp, fc;
        memset(&fp, 0x5A, sizeof fp);
        const uint8_t before = tx.pose_counter;
        const lloc_status_t st = lloc_can_pose_encode(&tx, &p, P, &fp, &fc);
        if (!wraps) {
            refused++;
            assert_int_equal(st, LLOC_ERR_RANGE);
            assert_int_equal(tx.pose_counter, before);
            assert_int_equal(fp.dlc, 0x5A);  /* nothing written */
            continue;
        }
        assert_int_equal(st, LLOC_OK);
        struct lineloc_can_localizer_pose_t m;
        assert_int_equal(lineloc_can_localizer_pose_unpack(&m, fp.data, fp.dlc), 0);
        assert_near((double)m.pose_theta * 1e-4, (double)w, HALF_LSB_THETA_RAD + 1e-6);
    }
#if !defined(LLOC_CFG_REAL_DOUBLE)
    assert_true(refused >= 1u);  /* 1e30 does not wrap in float: the refusal is exercised */
#endif
}

static void test_pose_encode_refuses_and_saturates(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    lloc_real_t P[9];
    prv_P_diag(P, LLOC_R(1e-4), LLOC_R(1e-4), LLOC_R(1e-4));
    lloc_can_frame_t fp, fc;
    memset(&fp, 0x77, sizeof(fp));
    lloc_pose_t p = {LLOC_R(NAN), LLOC_R(0.0), LLOC_R(0.0)};
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_NONFINITE);
    p.x_m = LLOC_R(0.0);
    p.theta_rad = LLOC_R(INFINITY);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_NONFINITE);
    p.theta_rad = LLOC_R(0.0);
    p.y_m = LLOC_R(524.3);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_RANGE);
    p.y_m = LLOC_R(-524.3);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_RANGE);
    p.y_m = LLOC_R(0.0);
    P[4] = LLOC_R(-1e-6);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_RANGE);
    P[4] = LLOC_R(1e-4);
    P[5] = LLOC_R(NAN);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_ERR_NONFINITE);
    assert_int_equal(lloc_can_pose_encode(&tx, NULL, P, &fp, &fc), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, NULL, &fp, &fc), LLOC_ERR_ARG);
    /* nothing written, counter unmoved */
    assert_int_equal(tx.pose_counter, 0);
    assert_int_equal(fp.id, 0x77777777u);

    /* saturation and clamping: var 100 m^2 -> sigma 4.095; |corr| > 1 (not PSD) -> +-1; zero var -> corr 0 */
    prv_P_diag(P, LLOC_R(100.0), LLOC_R(1.0), LLOC_R(0.0));
    P[1] = LLOC_R(20.0);   /* corr 2 */
    P[2] = LLOC_R(0.5);    /* theta var 0: corr 0 */
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_OK);
    struct lineloc_can_localizer_pose_cov_t c;
    assert_int_equal(lineloc_can_localizer_pose_cov_unpack(&c, fc.data, fc.dlc), 0);
    assert_int_equal(c.sigma_x, 4095);
    assert_int_equal(c.sigma_y, 1000);
    assert_int_equal(c.sigma_theta, 0);
    assert_int_equal(c.corr_xy, 100);
    assert_int_equal(c.corr_x_theta, 0);
    P[1] = LLOC_R(-20.0);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_OK);
    assert_int_equal(lineloc_can_localizer_pose_cov_unpack(&c, fc.data, fc.dlc), 0);
    assert_int_equal(c.corr_xy, -100);
    /* extremes of x that still fit */
    p.x_m = LLOC_R(524.287);
    p.y_m = LLOC_R(-524.287);
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &fp, &fc), LLOC_OK);
    struct lineloc_can_localizer_pose_t m;
    assert_int_equal(lineloc_can_localizer_pose_unpack(&m, fp.data, fp.dlc), 0);
    assert_int_equal(m.pose_x, 524287);
    assert_int_equal(m.pose_y, -524287);
}

/* Exactly P's upper triangle and diagonal (entries 0, 1, 2, 4, 5, 8) must be finite: a NaN or an
 * infinity in any of them refuses the pose (nothing written, the counter unmoved); the lower
 * entries 3, 6, 7 are not read, so a non-finite one there changes nothing in the frames. */
static void test_pose_encode_checks_each_upper_entry(void **state)
{
    (void)state;
    const lloc_real_t bad[3] = {LLOC_R(NAN), LLOC_R(INFINITY), LLOC_R(-INFINITY)};
    const lloc_pose_t p = {LLOC_R(1.0), LLOC_R(-2.0), LLOC_R(0.5)};
    lloc_real_t P[9];
    prv_P_diag(P, LLOC_R(1e-4), LLOC_R(4e-4), LLOC_R(9e-4));
    P[1] = P[3] = LLOC_R(1e-5);
    P[2] = P[6] = LLOC_R(-2e-5);
    P[5] = P[7] = LLOC_R(3e-5);
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    lloc_can_frame_t ref_p, ref_c;
    assert_int_equal(lloc_can_pose_encode(&tx, &p, P, &ref_p, &ref_c), LLOC_OK);
    for (unsigned i = 0u; i < 9u; ++i) {
        const bool upper = i == 0u || i == 1u || i == 2u || i == 4u || i == 5u || i == 8u;
        for (unsigned k = 0u; k < 3u; ++k) {
            lloc_real_t Q[9];
            memcpy(Q, P, sizeof Q);
            Q[i] = bad[k];
            lloc_can_tx_init(&tx);
            lloc_can_frame_t fp, fc;
            memset(&fp, 0x77, sizeof(fp));
            memset(&fc, 0x77, sizeof(fc));
            const lloc_status_t st = lloc_can_pose_encode(&tx, &p, Q, &fp, &fc);
            if (upper) {
                assert_int_equal(st, LLOC_ERR_NONFINITE);
                assert_int_equal(tx.pose_counter, 0);
                for (size_t b = 0; b < sizeof fp.data; ++b) {
                    assert_int_equal(fp.data[b], 0x77);
                    assert_int_equal(fc.data[b], 0x77);
                }
            } else {
                assert_int_equal(st, LLOC_OK);
                assert_memory_equal(fp.data, ref_p.data, sizeof fp.data);
                assert_memory_equal(fc.data, ref_c.data, sizeof fc.data);
            }
        }
    }
}

static void test_param_request_refusals(void **state)
{
    (void)state;
    uint8_t d[8] = {0x01, 0x07, 0x00, 0x00, 0x00, 0x00, 0xC0, 0x7F};  /* SET id 7 value NaN */
    lloc_can_param_req_t r;
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, d, &r), LLOC_ERR_NONFINITE);
    assert_int_equal(r.param_id, 7);  /* filled, so the caller can answer */
    d[0] = 0x00;  /* GET ignores the value */
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, d, &r), LLOC_OK);
    d[6] = 0x80;  /* +inf */
    d[0] = 0x01;
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, d, &r), LLOC_ERR_NONFINITE);
    d[0] = 0x04;  /* op 4: unknown */
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, d, &r), LLOC_ERR_RANGE);
    assert_int_equal(r.op, 4);
    assert_int_equal(lloc_can_param_request_decode(0x611u, 8u, d, &r), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_can_param_request_decode(0x610u, 7u, d, &r), LLOC_ERR_FORMAT);
    assert_int_equal(r.op, 4);  /* what came is filled so the answer names the request */
    d[0] = 0x51;
    assert_int_equal(lloc_can_param_request_decode(0x610u, 2u, d, &r), LLOC_ERR_FORMAT);
    assert_int_equal(r.op, 1);
    assert_int_equal(r.seq, 5);
    assert_int_equal(r.param_id, 0);  /* the id needs 3 bytes */
    assert_int_equal(lloc_can_param_request_decode(0x610u, 3u, d, &r), LLOC_ERR_FORMAT);
    assert_int_equal(r.param_id, 7);
    assert_int_equal(lloc_can_param_request_decode(0x610u, 8u, NULL, &r), LLOC_ERR_ARG);
    /* result codes outside int8 are clamped, not wrapped */
    lloc_can_frame_t f;
    r.op = 0;
    r.seq = 3;
    assert_int_equal(lloc_can_param_response_encode(&r, -200, LLOC_R(0.0), &f), LLOC_OK);
    assert_int_equal((int8_t)f.data[3], -128);
    assert_int_equal(lloc_can_param_response_encode(&r, 1000, LLOC_R(0.0), &f), LLOC_OK);
    assert_int_equal((int8_t)f.data[3], 127);
    assert_int_equal(lloc_can_param_response_encode(NULL, 0, LLOC_R(0.0), &f), LLOC_ERR_ARG);
}

/* ---------------------------------------------------------------------------------------- */
/* Integrity out, commands in                                                                */
/* ---------------------------------------------------------------------------------------- */

static void test_hand_packed_integrity(void **state)
{
    (void)state;
    lloc_can_tx_t tx;
    lloc_can_tx_init(&tx);
    tx.integ_counter = 200;
    /* LOST (2), VERIFYING (2), reason NONE, PoseSet; reasons COMMAND | UNEXPLAINED (0x11); RelocFound;
     * 3 hypotheses; scores 0.81 / 0.25; explained -1 (none yet); bad 1.26 s -> 13 tenths; BLIND
     * (reasons bit 7) at bit 23 */
    const lloc_can_integ_t g = {2u, 0x91u, 2u, 0u, 1u, 1u, 3u, LLOC_R(0.81), LLOC_R(0.25), LLOC_R(-1.0), 1260u};
    lloc_can_frame_t f;
    assert_int_equal(lloc_can_integ_encode(&tx, &g, &f), LLOC_OK);
    assert_int_equal(f.id, 0x183u);
    assert_int_equal(f.dlc, 8u);
    assert_int_equal(tx.integ_counter, 201);
    const uint64_t v = (uint64_t)2u | ((uint64_t)2u << 2) | ((uint64_t)0u << 5) | ((uint64_t)1u << 7) |
                       ((uint64_t)0x11u << 8) | ((uint64_t)1u << 15) | ((uint64_t)3u << 16) | ((uint64_t)1u << 23) |
                       ((uint64_t)81u << 24) | ((uint64_t)25u << 32) | ((uint64_t)(uint8_t)-100 << 40) |
                       ((uint64_t)13u << 48) | ((uint64_t)200u << 56);
    uint8_t want[8];
    prv_le64(v, want);
    assert_memory_equal(f.data, want, 8);
    /* out of range: enums to their maximum, scores clamped, NaN -> 0, n_hyp and time saturate */
    const lloc_can_integ_t h = {9u, 0xFFu, 9u, 9u, 0u, 0u, 1000u, LLOC_R(3.0), LLOC_R(NAN), LLOC_R(-7.0), 100000u};
    assert_int_equal(lloc_can_integ_encode(&tx, &h, &f), LLOC_OK);
    struct lineloc_can_localizer_integrity_t m;
    assert_int_equal(lineloc_can_localizer_integrity_unpack(&m, f.data, f.dlc), 0);
    assert_int_equal(m.integ_state, 2);
    assert_int_equal(m.reloc_status, 5);
    assert_int_equal(m.reloc_reason, 3);
    assert_int_equal(m.reason_recovered, 1);
    assert_int_equal(m.reloc_found, 0);  /* bit 7 of reasons (BLIND) does not leak into RelocFound */
    assert_int_equal(m.reason_blind, 1);
    assert_int_equal(m.n_hyp, 127);
    assert_int_equal(m.best_score, 100);
    assert_int_equal(m.second_score, 0);
    assert_int_equal(m.explained_share, -100);
    assert_int_equal(m.bad_time, 255);
    assert_int_equal(m.counter, 201);
    assert_int_equal(lloc_can_integ_encode(NULL, &h, &f), LLOC_ERR_ARG);
}

static void test_command_frames_decode_and_refuse(void **state)
{
    (void)state;
    lloc_can_cmd_t c;
    /* SetPose: x 1.5 m, y -2.25 m, theta 0.5 rad, CmdSeq 9 */
    uint8_t d[8];
    prv_le64(((uint64_t)1500u & 0xFFFFFu) | (((uint64_t)(uint32_t)-2250 & 0xFFFFFu) << 20) |
                 ((uint64_t)5000u << 40) | ((uint64_t)9u << 56),
             d);
    assert_int_equal(lloc_can_cmd_decode(0x612u, 8u, d, &c), LLOC_OK);
    assert_int_equal(c.kind, LLOC_CAN_CMD_SET_POSE);
    assert_int_equal(c.seq, 9);
    assert_near(c.x_m, 1.5, 1e-6);
    assert_near(c.y_m, -2.25, 1e-6);
    assert_near(c.theta_rad, 0.5, 1e-6);
    /* theta raw 31417: beyond pi, refused with the argument named */
    prv_le64(((uint64_t)31417u << 40) | ((uint64_t)3u << 56), d);
    assert_int_equal(lloc_can_cmd_decode(0x612u, 8u, d, &c), LLOC_ERR_RANGE);
    assert_int_equal(c.bad_arg, LLOC_CAN_ARG_THETA);
    assert_int_equal(c.seq, 3);  /* filled, so the ack can echo it */
    /* SetPoseSigma: 0.1 m (raw 100), 0.05 rad (raw 500), CmdSeq 9 */
    prv_le64((uint64_t)100u | ((uint64_t)500u << 16) | ((uint64_t)9u << 32), d);
    assert_int_equal(lloc_can_cmd_decode(0x613u, 8u, d, &c), LLOC_OK);
    assert_int_equal(c.kind, LLOC_CAN_CMD_SET_POSE_SIGMA);
    assert_near(c.sigma_xy_m, 0.1, 1e-6);
    assert_near(c.sigma_theta_rad, 0.05, 1e-6);
    prv_le64((uint64_t)0u | ((uint64_t)500u << 16), d);  /* sigma_xy 0 */
    assert_int_equal(lloc_can_cmd_decode(0x613u, 8u, d, &c), LLOC_ERR_RANGE);
    assert_int_equal(c.bad_arg, LLOC_CAN_ARG_SIGMA_XY);
    prv_le64((uint64_t)100u, d);  /* sigma_theta 0 */
    assert_int_equal(lloc_can_cmd_decode(0x613u, 8u, d, &c), LLOC_ERR_RANGE);
    assert_int_equal(c.bad_arg, LLOC_CAN_ARG_SIGMA_THETA);
    prv_le64((uint64_t)100u | ((uint64_t)31416u << 16), d);  /* 3.1416 > pi (range ends at 3.1415) */
    assert_int_equal(lloc_can_cmd_decode(0x613u, 8u, d, &c), LLOC_ERR_RANGE);
    assert_int_equal(c.bad_arg, LLOC_CAN_ARG_SIGMA_THETA);
    /* Relocalize */
    memset(d, 0, sizeof d);
    d[0] = 0x0Cu;
    assert_int_equal(lloc_can_cmd_decode(0x614u, 8u, d, &c), LLOC_OK);
    assert_int_equal(c.kind, LLOC_CAN_CMD_RELOCALIZE);
    assert_int_equal(c.seq, 12);
    /* truncated, other ids, NULL */
    for (uint8_t dlc = 0; dlc < 8u; ++dlc) {
        assert_int_equal(lloc_can_cmd_decode(0x612u, dlc, d, &c), LLOC_ERR_FORMAT);
        assert_int_equal(lloc_can_cmd_decode(0x614u, dlc, d, &c), LLOC_ERR_FORMAT);
    }
    assert_int_equal(lloc_can_cmd_decode(0x615u, 8u, d, &c), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_can_cmd_decode(0x611u, 8u, d, &c), LLOC_ERR_NOT_FOUND);
    assert_int_equal(lloc_can_cmd_decode(0x612u, 8u, NULL, &c), LLOC_ERR_ARG);
    assert_int_equal(lloc_can_cmd_decode(0x612u, 8u, d, NULL), LLOC_ERR_ARG);
}

static void test_command_ack_hand_packed(void **state)
{
    (void)state;
    lloc_can_cmd_t c;
    memset(&c, 0, sizeof c);
    c.kind = LLOC_CAN_CMD_SET_POSE;
    c.seq = 9;
    lloc_can_frame_t f;
    /* refused: -3 (0xFD), detail 1 (x), LOST, SEARCHING */
    assert_int_equal(lloc_can_cmd_ack_encode(&c, LLOC_ERR_NONFINITE, 1u, 2u, 1u, &f), LLOC_OK);
    assert_int_equal(f.id, 0x615u);
    const uint8_t want[8] = {0x91, 0xFD, 0x01, 0x02 | (1u << 2), 0, 0, 0, 0};
    assert_memory_equal(f.data, want, 8);
    /* result clamped to int8 */
    c.kind = LLOC_CAN_CMD_RELOCALIZE;
    assert_int_equal(lloc_can_cmd_ack_encode(&c, -1000, 0u, 0u, 0u, &f), LLOC_OK);
    assert_int_equal((int8_t)f.data[1], -128);
    assert_int_equal(lloc_can_cmd_ack_encode(NULL, 0, 0u, 0u, 0u, &f), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vectors_decode_and_encode_bit_for_bit),
        cmocka_unit_test(test_generated_unpack_refuses_short_buffers),
        cmocka_unit_test(test_scaling_vectors),
        cmocka_unit_test(test_scale_header_matches_generated_ranges),
        cmocka_unit_test(test_scaling_every_tie_as_cantools),
        cmocka_unit_test(test_scaling_random_floats_as_cantools),
        cmocka_unit_test(test_scaling_decode_every_raw_as_cantools),
        cmocka_unit_test(test_scaling_ties),
        cmocka_unit_test(test_hand_packed_heading_decodes),
        cmocka_unit_test(test_hand_packed_pose_and_cov),
        cmocka_unit_test(test_hand_packed_status_and_param),
        cmocka_unit_test(test_heading_cfg),
        cmocka_unit_test(test_heading_wrong_id_and_dlc),
        cmocka_unit_test(test_heading_counter_repeat_jump_resync_wrap),
        cmocka_unit_test(test_heading_values_rejected_and_counted),
        cmocka_unit_test(test_heading_random_frames),
        cmocka_unit_test(test_heading_garbage_on_the_bus_costs_no_genuine_frame),
        cmocka_unit_test(test_heading_stretches_and_restart),
        cmocka_unit_test(test_pose_encode_round_trip_and_wrap),
        cmocka_unit_test(test_pose_encode_refuses_and_saturates),
        cmocka_unit_test(test_pose_encode_checks_each_upper_entry),
        cmocka_unit_test(test_pose_encode_huge_theta),
        cmocka_unit_test(test_param_request_refusals),
        cmocka_unit_test(test_hand_packed_integrity),
        cmocka_unit_test(test_command_frames_decode_and_refuse),
        cmocka_unit_test(test_command_ack_hand_packed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
