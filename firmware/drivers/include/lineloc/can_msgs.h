/**
 * @file can_msgs.h
 * @brief The CAN frames of firmware/can/lineloc.dbc in our own types: the checked camera-heading
 *        receiver, encoders for pose, pose covariance, status, integrity and parameter responses,
 *        and the host's commands (set pose, relocalize) with their acknowledgement.
 *
 * A thin hand-written layer over the code cantools generates from the DBC
 * (lineloc/lineloc_can.h, symbols prefixed lineloc_can_), which packs and unpacks wire integers
 * only (generated with --no-floating-point-numbers, issue 16). The scaling between wire integers
 * and physical values is lloc_can_raw_from_real / lloc_can_real_from_raw below: integer and
 * single-precision arithmetic, no double in the float build, and bit for bit what cantools
 * (Python) computes. Everything handed out is lloc_real_t.
 *
 * Classic CAN, 11-bit identifiers, 500 kbit/s, every frame 8 bytes. Frame table, resolutions and
 * ranges: docs/protocol/can.md.
 */
#ifndef LINELOC_CAN_MSGS_H
#define LINELOC_CAN_MSGS_H

#include "lineloc/lineloc_can_scale.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Identifiers (equal to the generated LINELOC_CAN_*_FRAME_ID; checked by a static assert). */
#define LLOC_CAN_ID_CAMERA_HEADING 0x100u  /**< CAMERA -> LOCALIZER */
#define LLOC_CAN_ID_POSE           0x180u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_ID_POSE_COV       0x181u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_ID_STATUS         0x182u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_ID_INTEGRITY      0x183u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_ID_PARAM_REQUEST  0x610u  /**< HOST -> LOCALIZER */
#define LLOC_CAN_ID_PARAM_RESPONSE 0x611u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_ID_SET_POSE       0x612u  /**< HOST -> LOCALIZER */
#define LLOC_CAN_ID_SET_POSE_SIGMA 0x613u  /**< HOST -> LOCALIZER */
#define LLOC_CAN_ID_RELOCALIZE     0x614u  /**< HOST -> LOCALIZER */
#define LLOC_CAN_ID_CMD_ACK        0x615u  /**< LOCALIZER -> HOST */
#define LLOC_CAN_DLC               8u      /**< every lineloc frame carries 8 data bytes */

/** One classic CAN data frame (standard 11-bit id). */
typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint8_t data[8];
} lloc_can_frame_t;

/** Issue 15: a malformed request (a hostlink frame whose CRC holds but whose layout fails, a CAN
 * ParamRequest with DLC 1..7) can be answered with its error; 0 leaves that code out: such
 * requests are only counted, as before (the F103: no flash left, docs/reliability.md). */
#ifndef LLOC_CFG_ANSWER_MALFORMED
#define LLOC_CFG_ANSWER_MALFORMED 1
#endif

/* ------------------------------------------------------------------------------------------ */
/* Scaling between wire integers and physical values (issue 16)                                */
/* ------------------------------------------------------------------------------------------ */

/**
 * Physical value -> wire integer of a signal with scale 10^-decimals and offset 0 (its decimals
 * and DBC range in raw units: lineloc/lineloc_can_scale.h), rounded exactly as cantools' Python
 * encode rounds, round(value / scale) in double, half to even, for every lloc_real_t value. The
 * float build needs no double for it: the value's bits times 10^decimals are rounded in
 * integers, ties to even, except the exact ties that cantools' double quotient puts just below
 * the tie (LINELOC_CAN_TIE_TOWARD_ZERO_Q31: only scale 1e-5, significand above 1.357), which go
 * toward zero there too. The double build computes cantools' own expression. Then saturated into
 * [raw_min, raw_max]. docs/protocol/can.md, "Scaling".
 * @return LLOC_OK; LLOC_ERR_RANGE (the rounded value is outside [raw_min, raw_max]: *raw is the
 *         nearer end); LLOC_ERR_NONFINITE (NaN: *raw = 0 clamped into the range; +-Inf: the
 *         nearer end); LLOC_ERR_ARG (raw NULL, decimals > LINELOC_CAN_MAX_DECIMALS or
 *         raw_min > raw_max; *raw untouched).
 */
lloc_status_t lloc_can_raw_from_real(lloc_real_t value, uint8_t decimals, int32_t raw_min, int32_t raw_max,
                                     int32_t *raw);

/**
 * Wire integer -> physical value, raw * 10^-decimals: the lloc_real_t nearest to cantools'
 * decode (raw * scale in double). Float build: raw / 10^decimals in single precision, which is
 * correctly rounded and therefore that nearest float for |raw| < 2^24 (docs/protocol/can.md);
 * double build: cantools' own product. decimals > LINELOC_CAN_MAX_DECIMALS: 0.
 */
lloc_real_t lloc_can_real_from_raw(int32_t raw, uint8_t decimals);

/* ------------------------------------------------------------------------------------------ */
/* Camera heading in                                                                           */
/* ------------------------------------------------------------------------------------------ */

/** Receiver limits (const; the caller owns it). */
typedef struct {
    uint16_t max_age_ms;        /**< SampleAge above this is stale; default 200 ms */
    lloc_real_t max_var_rad2;   /**< HeadingVar above this is out of range; default 0.5 rad^2 */
    uint8_t max_counter_jump;   /**< a counter step above this (mod 256) re-synchronises; [1, 255], default 10 */
} lloc_can_heading_cfg_t;

/**
 * Receiver counters; they only grow. Every frame passed in lands in exactly one of accepted or
 * the rejection counters, in the order the checks run (id, dlc, counter, value, age).
 */
typedef struct {
    uint32_t accepted;
    uint32_t wrong_id;        /**< not LLOC_CAN_ID_CAMERA_HEADING (or an extended-id value) */
    uint32_t wrong_dlc;       /**< DLC other than 8 */
    uint32_t repeated;        /**< the counter of the last accepted frame again */
    uint32_t resync;          /**< out of sequence: the counter follows neither reference within
                                   max_counter_jump (garbage, an old frame, or the first frame of a
                                   camera restart, which the next frame confirms) */
    uint32_t not_available;   /**< Heading raw -32768: the camera has no heading (its NaN) */
    uint32_t out_of_range;    /**< heading, variance or quality outside its range */
    uint32_t stale;           /**< SampleAge > max_age_ms */
    uint32_t lost;            /**< not a rejection: counter values skipped before an accepted frame */
} lloc_can_heading_stats_t;

/**
 * Receiver state (caller-owned). Two references, so that a frame of garbage never costs a genuine
 * one: last_counter moves only with accepted frames, last_seen also with in-sequence frames
 * refused for their values (a stale or "no heading" stretch of the real camera), and an
 * out-of-sequence frame with good values is only a candidate (cand_counter) until the next frame
 * follows it (a camera restart). 8 bytes with the config pointer on a 32-bit target.
 */
typedef struct {
    const lloc_can_heading_cfg_t *cfg;
    bool have_counter;        /**< false until the first accepted frame */
    uint8_t last_counter;     /**< counter of the last accepted frame */
    uint8_t last_seen;        /**< counter of the last in-sequence frame, accepted or not */
    uint8_t cand_counter;     /**< an out-of-sequence frame with good values; "none" is
                                   cand_counter == last_counter (then it can never be followed
                                   without last_counter being followed too) */
    lloc_can_heading_stats_t stats;
} lloc_can_heading_rx_t;

/** One accepted heading sample. */
typedef struct {
    lloc_real_t heading_rad;  /**< wrapped to (-pi, pi], CCW from world x */
    lloc_real_t var_rad2;     /**< > 0 */
    uint8_t quality_pct;      /**< 0..100, informational */
    uint8_t counter;
    uint16_t age_ms;
    uint32_t t_sample_us;     /**< now_us - age (wrapping): when the image was taken */
    uint8_t lost_before;      /**< frames missing between the previous well-formed frame and this one */
} lloc_can_heading_t;

/** Defaults: max age 200 ms, max variance 0.5 rad^2, max counter jump 10. */
void lloc_can_heading_cfg_default(lloc_can_heading_cfg_t *cfg);

/** LLOC_OK, or LLOC_ERR_RANGE with *bad_field (if non-NULL) naming the first bad field. */
LLOC_MUST_CHECK lloc_status_t lloc_can_heading_cfg_validate(const lloc_can_heading_cfg_t *cfg,
                                                            const char **bad_field);

/** Zero the counters; the first well-formed frame is then accepted with any counter value. */
void lloc_can_heading_rx_init(lloc_can_heading_rx_t *rx, const lloc_can_heading_cfg_t *cfg);

/** Sum of the rejection counters (everything but accepted and lost). */
uint32_t lloc_can_heading_rejected(const lloc_can_heading_stats_t *s);

/**
 * Check and decode one received frame (any id may be passed: the receive path can hand every
 * frame here). A counter is in sequence when it is 1..max_jump (mod 256) after last_counter or
 * after last_seen (docs/protocol/can.md, "Heading reception"). Checks, in order; the first
 * failure counts and returns:
 *   id != LLOC_CAN_ID_CAMERA_HEADING -> LLOC_ERR_NOT_FOUND  (wrong_id)
 *   dlc != 8                         -> LLOC_ERR_FORMAT     (wrong_dlc)
 *   counter == last_counter          -> LLOC_ERR_STATE      (repeated)
 *   counter out of sequence          -> LLOC_ERR_STATE      (resync; the references stay; with
 *                                      good values it becomes the candidate, and a next frame in
 *                                      sequence after the candidate (and not after the
 *                                      references) is a camera restart: the references jump)
 *   heading raw -32768               -> LLOC_ERR_NONFINITE  (not_available)
 *   heading/variance/quality range   -> LLOC_ERR_RANGE      (out_of_range)
 *   SampleAge > max_age_ms           -> LLOC_ERR_TIMEOUT    (stale)
 * An in-sequence frame refused for its values moves last_seen only; an accepted one moves both.
 * Before the first accepted frame any counter is in sequence. lost_before = the smaller step
 * from a reference - 1 (added to stats.lost). So no frame that fails a check, whatever its
 * counter, costs a later genuine frame; what cannot be told from garbage without a CRC is a
 * random frame that passes every check (p ~ 1e-6: in sequence, age <= 200 ms, quality <= 100).
 * now_us: the local time the frame was received. out is written only on LLOC_OK.
 * @return LLOC_OK, one of the above, or LLOC_ERR_ARG for NULL pointers (not counted).
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_heading_decode(lloc_can_heading_rx_t *rx, uint32_t id,
                                                      uint8_t dlc, const uint8_t *data,
                                                      uint32_t now_us, lloc_can_heading_t *out);

/* ------------------------------------------------------------------------------------------ */
/* Localizer out                                                                               */
/* ------------------------------------------------------------------------------------------ */

/** Transmit state: the rolling counters (caller-owned). */
typedef struct {
    uint8_t pose_counter;    /**< of the next LocalizerPose */
    uint8_t status_counter;  /**< of the next LocalizerStatus */
    uint8_t integ_counter;   /**< of the next LocalizerIntegrity */
} lloc_can_tx_t;

void lloc_can_tx_init(lloc_can_tx_t *tx);

/** |x|, |y| limit of the pose frame: 20-bit signed millimetres. */
#define LLOC_CAN_POSE_XY_MAX_M LLOC_R(524.287)
/** Saturation of the sigmas in the covariance frame (12 bits of 1 mm / 1 mrad). */
#define LLOC_CAN_SIGMA_MAX LLOC_R(4.095)

/**
 * Encode the pose (1 mm, 0.1 mrad) and its covariance (sigmas 1 mm / 1 mrad saturating at
 * 4.095, correlations 0.01 clamped to [-1, 1]) into the LocalizerPose and LocalizerPoseCov
 * frames; the covariance frame carries the pose counter mod 16. P9: 3x3 row-major [x y theta]
 * (e.g. &ekf.P[0][0]); the upper triangle is used.
 * @return LLOC_OK (both frames written, counter advanced), LLOC_ERR_NONFINITE (NaN/Inf anywhere),
 *         LLOC_ERR_RANGE (x or y that does not round into the signal's [-524.288, 524.287] m, a
 *         negative variance, or a theta too large to wrap: float beyond about 2e9 rad),
 *         LLOC_ERR_ARG (NULL).
 *         On error nothing is written and the counter does not move.
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_pose_encode(lloc_can_tx_t *tx, const lloc_pose_t *pose,
                                                   const lloc_real_t *P9, lloc_can_frame_t *pose_frame,
                                                   lloc_can_frame_t *cov_frame);

/* Health bits of LocalizerStatus (bit positions as in the DBC). */
#define LLOC_CAN_HEALTH_EKF_INIT        (1u << 0)
#define LLOC_CAN_HEALTH_LRF_OK          (1u << 1)
#define LLOC_CAN_HEALTH_HEADING_OK      (1u << 2)
#define LLOC_CAN_HEALTH_ODOM_OK         (1u << 3)
#define LLOC_CAN_HEALTH_CONFIG_DEFAULTS (1u << 4)
#define LLOC_CAN_HEALTH_LOST            (1u << 5)
#define LLOC_CAN_HEALTH_RESTART_PENDING (1u << 6)
#define LLOC_CAN_HEALTH_DEGRADED        (1u << 7)  /**< the integrity monitor says DEGRADED (LOST: bit 5) */

/** What the status frame reports. Totals are sent modulo the field width. */
typedef struct {
    uint8_t health;             /**< LLOC_CAN_HEALTH_* */
    uint32_t heading_fused;     /**< total, sent mod 65536 */
    uint32_t heading_rejected;  /**< total, sent mod 65536 */
    uint32_t lines_fused;       /**< in the last cycle, saturates at 255 */
    uint32_t lrf_errors;        /**< total, sent mod 256 */
} lloc_can_status_t;

/** Encode LocalizerStatus and advance the status counter. @return LLOC_OK or LLOC_ERR_ARG. */
LLOC_MUST_CHECK lloc_status_t lloc_can_status_encode(lloc_can_tx_t *tx, const lloc_can_status_t *st,
                                                     lloc_can_frame_t *out);

/** What LocalizerIntegrity reports (the core's lloc_loc_integ_t and the cycle's flags). */
typedef struct {
    uint8_t state;               /**< LLOC_INTEG_* (0..2) */
    uint8_t reasons;             /**< LLOC_INTEG_R_* bits 0..6 */
    uint8_t reloc_status;        /**< LLOC_RELOC_* (0..5) */
    uint8_t reloc_reason;        /**< LLOC_RELOC_WHY_* (0..3) */
    uint8_t pose_set;            /**< 1: a host pose took effect this cycle */
    uint8_t reloc_found;         /**< 1: the search was accepted this cycle */
    uint32_t n_hyp;              /**< saturates at 255 */
    lloc_real_t best_score;      /**< clamped to [-1, 1] (NaN: 0) */
    lloc_real_t second_score;
    lloc_real_t explained_share; /**< [-1, 1]; -1: no scan with walls yet */
    uint32_t bad_ms;             /**< sent in 0.1 s, saturating at 25.5 s */
} lloc_can_integ_t;

/**
 * Encode LocalizerIntegrity and advance its counter. Enums beyond their DBC range are sent as
 * their maximum. @return LLOC_OK or LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_integ_encode(lloc_can_tx_t *tx, const lloc_can_integ_t *in,
                                                    lloc_can_frame_t *out);

/* ------------------------------------------------------------------------------------------ */
/* Commands from a host: set pose, its sigmas, relocalize; each answered by one CommandAck      */
/* ------------------------------------------------------------------------------------------ */

#define LLOC_CAN_CMD_SET_POSE       1u  /**< LocalizerSetPose */
#define LLOC_CAN_CMD_SET_POSE_SIGMA 2u  /**< LocalizerSetPoseSigma */
#define LLOC_CAN_CMD_RELOCALIZE     3u  /**< LocalizerRelocalize */

/** The first bad argument of a refused command (CommandAck.CmdDetail; the hostlink's numbering). */
#define LLOC_CAN_ARG_NONE        0u
#define LLOC_CAN_ARG_X           1u
#define LLOC_CAN_ARG_Y           2u
#define LLOC_CAN_ARG_THETA       3u
#define LLOC_CAN_ARG_SIGMA_XY    4u
#define LLOC_CAN_ARG_SIGMA_THETA 5u

/** A decoded command. */
typedef struct {
    uint8_t kind;                /**< LLOC_CAN_CMD_* */
    uint8_t seq;                 /**< CmdSeq, 0..15, echoed */
    uint8_t bad_arg;             /**< LLOC_CAN_ARG_*: what the decoder refused (LLOC_ERR_RANGE) */
    lloc_real_t x_m, y_m, theta_rad;           /**< SET_POSE (1 mm, 0.1 mrad) */
    lloc_real_t sigma_xy_m, sigma_theta_rad;   /**< SET_POSE_SIGMA (1 mm, 0.1 mrad) */
} lloc_can_cmd_t;

/**
 * Decode one of the three command frames.
 * @return LLOC_OK; LLOC_ERR_NOT_FOUND (another id); LLOC_ERR_FORMAT (dlc != 8: nothing to echo);
 *         LLOC_ERR_RANGE (PoseTheta raw beyond +-31416, a sigma of raw 0: out->bad_arg says which;
 *         *out is filled so the caller can acknowledge with that result); LLOC_ERR_ARG (NULL).
 * |x|, |y| and sigma upper limits are the localizer's to judge (lloc_loc_set_pose).
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_cmd_decode(uint32_t id, uint8_t dlc, const uint8_t *data,
                                                  lloc_can_cmd_t *out);

/**
 * Encode the LocalizerCommandAck to cmd: kind and seq echoed, result (clamped to int8), detail
 * (LLOC_CAN_ARG_* or the hostlink's LLOC_HL_CMD_WHY_*), the integrity state and search status now.
 * @return LLOC_OK or LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_cmd_ack_encode(const lloc_can_cmd_t *cmd, lloc_status_t result,
                                                      uint8_t detail, uint8_t state, uint8_t reloc_status,
                                                      lloc_can_frame_t *out);

/* ------------------------------------------------------------------------------------------ */
/* Parameters                                                                                  */
/* ------------------------------------------------------------------------------------------ */

#define LLOC_CAN_PARAM_GET            0u
#define LLOC_CAN_PARAM_SET            1u
#define LLOC_CAN_PARAM_SAVE           2u
#define LLOC_CAN_PARAM_RESET_DEFAULTS 3u

/** A parameter request (the ids are the configuration store's). */
typedef struct {
    uint8_t op;          /**< LLOC_CAN_PARAM_* */
    uint8_t seq;         /**< 0..15, echoed */
    uint16_t param_id;
    lloc_real_t value;   /**< for SET; IEEE single on the wire */
} lloc_can_param_req_t;

/**
 * Decode a ParamRequest.
 * @return LLOC_OK, LLOC_ERR_NOT_FOUND (other id), LLOC_ERR_FORMAT (dlc != 8), LLOC_ERR_RANGE
 *         (unknown op), LLOC_ERR_NONFINITE (SET with NaN/Inf), LLOC_ERR_ARG (NULL).
 *         On LLOC_ERR_RANGE / LLOC_ERR_NONFINITE *out is still filled so the caller can answer
 *         with that result.
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_param_request_decode(uint32_t id, uint8_t dlc,
                                                            const uint8_t *data,
                                                            lloc_can_param_req_t *out);

/**
 * Encode the ParamResponse to req: op, seq, id echoed, result (clamped to int8), value (the
 * parameter's value after the operation).
 * @return LLOC_OK or LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_can_param_response_encode(const lloc_can_param_req_t *req,
                                                             lloc_status_t result, lloc_real_t value,
                                                             lloc_can_frame_t *out);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_CAN_MSGS_H */
