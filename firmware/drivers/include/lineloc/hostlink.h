/**
 * @file hostlink.h
 * @brief The hostlink: framed, checksummed, versioned, sequence-numbered messages over a serial
 *        line between the robot and a PC. The schema is docs/protocol/hostlink.md; the Python
 *        twin is host/lineloc/links/hostlink.py; both follow the same table.
 *
 * Wire format of one frame (all multi-byte fields little-endian):
 *
 *     COBS( version u8 | type u8 | seq u16 | payload[0..LLOC_HOSTLINK_MAX_PAYLOAD] | crc u16 ) 0x00
 *
 * - crc = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor; check value
 *   0x29B1 for "123456789") over version..payload, appended low byte first.
 * - COBS removes every 0x00 from the frame, so 0x00 only ever marks the end of a frame and a
 *   receiver resynchronises at the next 0x00 after garbage. Empty frames (0x00 0x00) are ignored.
 * - seq counts frames per direction and wraps 65535 -> 0; the receiver counts gaps as lost frames.
 *
 * Everything here is caller-owned state: no malloc, no globals, no I/O.
 */
#ifndef LINELOC_HOSTLINK_H
#define LINELOC_HOSTLINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------ */
/* Protocol constants (part of the protocol: both ends must agree, so they are not knobs)       */
/* ------------------------------------------------------------------------------------------ */

/** 2: INTEG telemetry and the CMD / CMD_RESP commands (issue 13); version 1 frames are refused
 * (counted bad_version), docs/protocol/hostlink.md "Versions". */
#define LLOC_HOSTLINK_VERSION      2u
#define LLOC_HOSTLINK_HEADER_SIZE  4u     /**< version, type, seq */
#define LLOC_HOSTLINK_CRC_SIZE     2u
#define LLOC_HOSTLINK_MAX_PAYLOAD  1024u  /**< largest payload of any frame, bytes */
/** Largest unencoded frame: header + payload + CRC. */
#define LLOC_HOSTLINK_MAX_FRAME (LLOC_HOSTLINK_HEADER_SIZE + LLOC_HOSTLINK_MAX_PAYLOAD + LLOC_HOSTLINK_CRC_SIZE)
/** COBS adds one byte per 254 (rounded up, at least one); then the 0x00 delimiter. */
#define LLOC_COBS_MAX_ENCODED(n) ((n) + ((n) / 254u) + 1u)
#define LLOC_HOSTLINK_MAX_ENCODED (LLOC_COBS_MAX_ENCODED(LLOC_HOSTLINK_MAX_FRAME) + 1u)

/* Message types (docs/protocol/hostlink.md, "Message types"). Robot -> host unless noted. */
#define LLOC_HL_LOG        0x01u  /**< text log line */
#define LLOC_HL_STATUS     0x02u  /**< list of (counter id, u32 value) */
#define LLOC_HL_SCAN       0x10u  /**< raw scan, one chunk of up to LLOC_HL_SCAN_MAX_BEAMS beams */
#define LLOC_HL_TICKS      0x11u  /**< raw encoder counters */
#define LLOC_HL_HEADING    0x12u  /**< camera heading as received */
#define LLOC_HL_POSE       0x20u  /**< pose estimate + covariance */
#define LLOC_HL_SEGMENTS   0x21u  /**< extracted segments (robot frame) */
#define LLOC_HL_PAIRS      0x22u  /**< segment <-> map line pairs with the matching criteria */
#define LLOC_HL_UPDATE     0x23u  /**< one EKF update record */
#define LLOC_HL_INTEG      0x24u  /**< integrity state, the search, the cycle's flags (version 2) */
/** Issue 15: a malformed request (a hostlink frame whose CRC holds but whose layout fails, a CAN
 * ParamRequest with DLC 1..7) can be answered with its error; 0 leaves that code out: such
 * requests are only counted, as before (the F103: no flash left, docs/reliability.md). */
#ifndef LLOC_CFG_ANSWER_MALFORMED
#define LLOC_CFG_ANSWER_MALFORMED 1
#endif

#define LLOC_HL_PARAM_REQ  0x30u  /**< host -> robot: parameter list/get/set/save/reset */
#define LLOC_HL_PARAM_RESP 0x31u  /**< robot -> host: the answer to a PARAM_REQ */
#define LLOC_HL_CMD        0x40u  /**< host -> robot: a command (set pose, relocalize; version 2) */
#define LLOC_HL_CMD_RESP   0x41u  /**< robot -> host: the answer to a CMD (version 2) */
#define LLOC_HL_MAP_REQ    0x50u  /**< host -> robot: map upload / info (added in issue 14, version 2) */
#define LLOC_HL_MAP_RESP   0x51u  /**< robot -> host: the answer to a MAP_REQ (issue 14) */

/* Capacities of the variable-length messages (each keeps its payload <= MAX_PAYLOAD). */
#define LLOC_HL_LOG_MAX_TEXT       200u
#define LLOC_HL_STATUS_MAX         64u
#define LLOC_HL_SCAN_MAX_BEAMS     256u  /**< a 361-beam scan travels as 2 chunks */
#define LLOC_HL_SEGMENTS_MAX       24u
#define LLOC_HL_PAIRS_MAX          32u

/* Wire sizes (bytes). Fixed messages: the whole payload; variable ones: header + n * element. */
#define LLOC_HL_LOG_HDR_SIZE       6u   /* t_us u32, level u8, n u8 */
#define LLOC_HL_STATUS_HDR_SIZE    6u   /* t_us u32, n u16 */
#define LLOC_HL_STATUS_ELEM_SIZE   6u   /* id u16, value u32 */
#define LLOC_HL_SCAN_HDR_SIZE      20u  /* t_us, scan_id, n_beams, first, count, start, incr */
#define LLOC_HL_SCAN_ELEM_SIZE     3u   /* range_mm u16 + status u8 */
#define LLOC_HL_TICKS_SIZE         12u
#define LLOC_HL_HEADING_SIZE       13u
#define LLOC_HL_POSE_SIZE          40u
#define LLOC_HL_SEGMENTS_HDR_SIZE  6u   /* t_us u32, n u16 */
#define LLOC_HL_SEGMENT_SIZE       42u  /* 9 x f32 + 3 x u16 */
#define LLOC_HL_PAIRS_HDR_SIZE     6u
#define LLOC_HL_PAIR_SIZE          21u  /* 2 x u16, u8, 4 x f32 */
#define LLOC_HL_UPDATE_SIZE        36u
#define LLOC_HL_PARAM_REQ_SIZE     8u
#define LLOC_HL_PARAM_RESP_SIZE    12u
#define LLOC_HL_INTEG_SIZE         69u
#define LLOC_HL_CMD_SIZE           21u  /* cmd u8, 5 x f32 */
#define LLOC_HL_CMD_RESP_SIZE      8u
#define LLOC_HL_CMD_NARGS          5u
#define LLOC_HL_MAP_DATA_MAX       960u /* stream bytes in one MAP_REQ DATA */
#define LLOC_HL_MAP_REQ_SHORT_SIZE 1u   /* INFO, COMMIT, ABORT: op only */
#define LLOC_HL_MAP_REQ_BEGIN_SIZE 27u  /* op, n_lines, nx, ny u16, n_ids u32, x0 y0 cell f32, crc u32 */
#define LLOC_HL_MAP_REQ_DATA_HDR   7u   /* op, offset u32, n u16; then n bytes */
#define LLOC_HL_MAP_RESP_SIZE      32u

_Static_assert(LLOC_HL_TICKS_SIZE == 4u + 4u + 4u, "ticks layout");
_Static_assert(LLOC_HL_HEADING_SIZE == 4u + 4u + 4u + 1u, "heading layout");
_Static_assert(LLOC_HL_POSE_SIZE == 4u + 3u * 4u + 6u * 4u, "pose layout");
_Static_assert(LLOC_HL_SCAN_HDR_SIZE == 4u + 4u * 2u + 2u * 4u, "scan header layout");
_Static_assert(LLOC_HL_SEGMENT_SIZE == 9u * 4u + 3u * 2u, "segment layout");
_Static_assert(LLOC_HL_PAIR_SIZE == 2u * 2u + 1u + 4u * 4u, "pair layout");
_Static_assert(LLOC_HL_UPDATE_SIZE == 4u + 1u + 1u + 2u + 7u * 4u, "update layout");
_Static_assert(LLOC_HL_PARAM_REQ_SIZE == 1u + 1u + 2u + 4u, "param request layout");
_Static_assert(LLOC_HL_PARAM_RESP_SIZE == 2u + 1u + 1u + 2u + 4u + 2u, "param response layout");
_Static_assert(LLOC_HL_INTEG_SIZE == 4u + 4u + 5u * 1u + 4u + 7u * 4u + 4u + 5u * 4u, "integ layout");
_Static_assert(LLOC_HL_CMD_SIZE == 1u + LLOC_HL_CMD_NARGS * 4u, "command layout");
_Static_assert(LLOC_HL_CMD_RESP_SIZE == 2u + 1u + 1u + 2u + 1u + 1u, "command response layout");
_Static_assert(LLOC_HL_MAP_REQ_BEGIN_SIZE == 1u + 3u * 2u + 4u + 3u * 4u + 4u, "map begin layout");
_Static_assert(LLOC_HL_MAP_REQ_DATA_HDR == 1u + 4u + 2u, "map data layout");
_Static_assert(LLOC_HL_MAP_RESP_SIZE == 2u + 1u + 1u + 2u + 1u + 1u + 2u + 2u + 5u * 4u, "map response layout");
_Static_assert(LLOC_HL_MAP_REQ_DATA_HDR + LLOC_HL_MAP_DATA_MAX <= LLOC_HOSTLINK_MAX_PAYLOAD, "map data fits");
_Static_assert(LLOC_HL_LOG_HDR_SIZE + LLOC_HL_LOG_MAX_TEXT <= LLOC_HOSTLINK_MAX_PAYLOAD, "log fits");
_Static_assert(LLOC_HL_LOG_MAX_TEXT <= 255u, "log n is a u8");
_Static_assert(LLOC_HL_STATUS_HDR_SIZE + LLOC_HL_STATUS_MAX * LLOC_HL_STATUS_ELEM_SIZE
                   <= LLOC_HOSTLINK_MAX_PAYLOAD, "status fits");
_Static_assert(LLOC_HL_SCAN_HDR_SIZE + LLOC_HL_SCAN_MAX_BEAMS * LLOC_HL_SCAN_ELEM_SIZE
                   <= LLOC_HOSTLINK_MAX_PAYLOAD, "scan chunk fits");
_Static_assert(LLOC_HL_SEGMENTS_HDR_SIZE + LLOC_HL_SEGMENTS_MAX * LLOC_HL_SEGMENT_SIZE
                   <= LLOC_HOSTLINK_MAX_PAYLOAD, "segments fit");
_Static_assert(LLOC_HL_PAIRS_HDR_SIZE + LLOC_HL_PAIRS_MAX * LLOC_HL_PAIR_SIZE
                   <= LLOC_HOSTLINK_MAX_PAYLOAD, "pairs fit");
_Static_assert(sizeof(float) == 4u, "wire floats are IEEE-754 binary32");

/* Log levels */
#define LLOC_HL_LEVEL_DEBUG 0u
#define LLOC_HL_LEVEL_INFO  1u
#define LLOC_HL_LEVEL_WARN  2u
#define LLOC_HL_LEVEL_ERROR 3u

/* Pair criteria flags (bit set = that test passed) */
#define LLOC_HL_PAIR_OVERLAP  0x01u  /**< overlap test O < T */
#define LLOC_HL_PAIR_PSI      0x02u  /**< |d_psi| < T_psi */
#define LLOC_HL_PAIR_RHO      0x04u  /**< |d_rho| < T_rho */
#define LLOC_HL_PAIR_MAHAL    0x08u  /**< Mahalanobis test (when enabled) */
#define LLOC_HL_PAIR_ACCEPTED 0x10u  /**< the pair was used for an update */

/* Parameter operations and value types */
#define LLOC_HL_PARAM_LIST  0u  /**< param_id = first id to list; answered by one RESP per parameter
                                     then a RESP with param_id LLOC_HL_PARAM_END */
#define LLOC_HL_PARAM_GET   1u
#define LLOC_HL_PARAM_SET   2u
#define LLOC_HL_PARAM_SAVE  3u  /**< write the active configuration to flash */
#define LLOC_HL_PARAM_RESET 4u  /**< restore defaults (not saved until SAVE) */
#define LLOC_HL_PARAM_OP_MAX LLOC_HL_PARAM_RESET
#define LLOC_HL_PARAM_END   0xFFFFu
#define LLOC_HL_VT_NONE 0u
#define LLOC_HL_VT_F32  1u
#define LLOC_HL_VT_I32  2u

/* INTEG enums (the core's LLOC_INTEG_* and LLOC_RELOC_*; app_hostlink.c asserts they agree) */
#define LLOC_HL_INTEG_STATE_MAX  2u  /**< 0 TRACKING, 1 DEGRADED, 2 LOST */
#define LLOC_HL_RELOC_STATUS_MAX 5u  /**< 0 IDLE, 1 SEARCHING, 2 VERIFYING, 3 FOUND, 4 AMBIGUOUS, 5 REFUSED */

/* Commands (CMD.cmd; an unknown one is answered LLOC_ERR_NOT_FOUND) */
#define LLOC_HL_CMD_SET_POSE   1u  /**< args: x_m, y_m, theta_rad, sigma_xy_m, sigma_theta_rad (world) */
#define LLOC_HL_CMD_RELOCALIZE 2u  /**< no args (send 0): search the map now */
/* CMD_RESP.detail: SET_POSE refused: the first bad argument (1-based, 0 = none) */
#define LLOC_HL_CMD_ARG_NONE        0u
#define LLOC_HL_CMD_ARG_X           1u
#define LLOC_HL_CMD_ARG_Y           2u
#define LLOC_HL_CMD_ARG_THETA       3u
#define LLOC_HL_CMD_ARG_SIGMA_XY    4u
#define LLOC_HL_CMD_ARG_SIGMA_THETA 5u
/* CMD_RESP.detail: RELOCALIZE refused: why */
#define LLOC_HL_CMD_WHY_NONE         0u
#define LLOC_HL_CMD_WHY_NO_SEARCH    1u  /**< this build has no global localization (LLOC_CFG_RELOC 0) */
#define LLOC_HL_CMD_WHY_NO_MAP       2u  /**< the map is empty */
#define LLOC_HL_CMD_WHY_MAP_PARALLEL 3u  /**< fewer than two non-parallel map lines: no pose can be fixed */

/* Map requests (MAP_REQ.op; an unknown op is answered LLOC_ERR_NOT_FOUND) */
#define LLOC_HL_MAP_INFO   0u  /**< what map the robot has */
#define LLOC_HL_MAP_BEGIN  1u  /**< start an upload: the map's size, its index's grid, the stream's CRC-32 */
#define LLOC_HL_MAP_DATA   2u  /**< stream bytes [offset, offset + n) */
#define LLOC_HL_MAP_COMMIT 3u  /**< all sent: check, store, use */
#define LLOC_HL_MAP_ABORT  4u  /**< drop the upload (the old map stays) */
#define LLOC_HL_MAP_OP_MAX LLOC_HL_MAP_ABORT
/* MAP_RESP.source: where the map in use came from */
#define LLOC_HL_MAP_SRC_NONE  0u  /**< no map (yet) */
#define LLOC_HL_MAP_SRC_STORE 1u  /**< the map store (flash): uploaded, loaded at start */
#define LLOC_HL_MAP_SRC_PORT  2u  /**< given by the port at start (posix --map FILE) */
#define LLOC_HL_MAP_SRC_SCAN  3u  /**< built from the first scan (loc.map_source FIRST_SCAN) */
#define LLOC_HL_MAP_SRC_MAX   LLOC_HL_MAP_SRC_SCAN
#define LLOC_HL_MAP_WHAT_MAX  9u  /**< MAP_RESP.what: LLOC_MAP_WHAT_* (map_store.h) */

/* Status counter ids: high byte = module. docs/protocol/hostlink.md lists them. */
#define LLOC_HL_CNT_HL_FRAMES_OK    0x0001u
#define LLOC_HL_CNT_HL_CRC_ERRORS   0x0002u
#define LLOC_HL_CNT_HL_COBS_ERRORS  0x0003u
#define LLOC_HL_CNT_HL_OVERSIZE     0x0004u
#define LLOC_HL_CNT_HL_FORMAT       0x0005u
#define LLOC_HL_CNT_HL_BAD_VERSION  0x0006u
#define LLOC_HL_CNT_HL_UNKNOWN_TYPE 0x0007u
#define LLOC_HL_CNT_HL_LOST         0x0008u
#define LLOC_HL_CNT_HL_TX_FRAMES    0x0009u
#define LLOC_HL_CNT_EKF_BASE        0x0100u  /**< + index of the field in lloc_ekf_stats_t */
#define LLOC_HL_CNT_SICK_BASE       0x0200u
#define LLOC_HL_CNT_CAN_BASE        0x0300u
#define LLOC_HL_CNT_APP_BASE        0x0400u

/* ------------------------------------------------------------------------------------------ */
/* Messages: wire values (float = binary32 on the wire, whatever the build's lloc_real_t)       */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    uint32_t t_us;
    uint8_t level;                       /**< LLOC_HL_LEVEL_* */
    uint8_t n;                           /**< text bytes, <= LLOC_HL_LOG_MAX_TEXT */
    char text[LLOC_HL_LOG_MAX_TEXT + 1]; /**< UTF-8, not validated; unpack adds a NUL */
} lloc_hl_log_t;

typedef struct {
    uint16_t id;      /**< LLOC_HL_CNT_* */
    uint32_t value;
} lloc_hl_counter_t;

typedef struct {
    uint32_t t_us;
    uint16_t n;
    lloc_hl_counter_t c[LLOC_HL_STATUS_MAX];
} lloc_hl_status_t;

/** One chunk of a scan: beams first_beam .. first_beam + count - 1 of a scan of n_beams. */
typedef struct {
    uint32_t t_us;
    uint16_t scan_id;            /**< the same for every chunk of one scan, +1 per scan */
    uint16_t n_beams;            /**< beams in the whole scan, >= 1 */
    uint16_t first_beam;
    uint16_t count;              /**< 1 .. LLOC_HL_SCAN_MAX_BEAMS, first_beam + count <= n_beams */
    float start_angle_rad;       /**< angle of beam 0 of the scan (not of this chunk) */
    float increment_rad;         /**< beam i is at start_angle_rad + i * increment_rad */
    uint16_t range_mm[LLOC_HL_SCAN_MAX_BEAMS];
    uint8_t status[LLOC_HL_SCAN_MAX_BEAMS]; /**< LLOC_BEAM_* */
} lloc_hl_scan_t;

typedef struct {
    uint32_t t_us;
    uint32_t left_raw;   /**< free-running counter as read (16-bit counters zero-extended) */
    uint32_t right_raw;
} lloc_hl_ticks_t;

typedef struct {
    uint32_t t_us;
    float heading_rad;
    float var_rad2;
    uint8_t counter;     /**< the sender's rolling counter */
} lloc_hl_heading_t;

typedef struct {
    uint32_t t_us;
    float x_m;
    float y_m;
    float theta_rad;
    float p_xx_m2, p_xy_m2, p_xt_m_rad, p_yy_m2, p_yt_m_rad, p_tt_rad2;  /**< upper triangle of P */
} lloc_hl_pose_t;

typedef struct {
    float x1_m, y1_m, x2_m, y2_m;  /**< end points, robot frame */
    float psi_rad, rho_m;          /**< normal form, robot frame */
    float cov_pp_rad2, cov_pr_rad_m, cov_rr_m2;
    uint16_t n_points, first_beam, last_beam;
} lloc_hl_segment_t;

typedef struct {
    uint32_t t_us;
    uint16_t n;
    lloc_hl_segment_t s[LLOC_HL_SEGMENTS_MAX];
} lloc_hl_segments_t;

typedef struct {
    uint16_t local_idx;  /**< index in the SEGMENTS message of the same cycle */
    uint16_t map_idx;    /**< index of the map line */
    uint8_t flags;       /**< LLOC_HL_PAIR_* */
    float d_psi_rad, d_rho_m, overlap_m, mahal2;  /**< the tested quantities; NaN = not computed */
} lloc_hl_pair_t;

typedef struct {
    uint32_t t_us;
    uint16_t n;
    lloc_hl_pair_t p[LLOC_HL_PAIRS_MAX];
} lloc_hl_pairs_t;

typedef struct {
    uint32_t t_us;
    uint8_t kind;        /**< LLOC_MEAS_LINE / LLOC_MEAS_HEADING */
    uint8_t dim;         /**< 2 or 1 */
    int16_t result;      /**< lloc_status_t: LLOC_OK fused, else why rejected */
    float innov[2];      /**< (psi rad, rho m) or (heading rad, 0) */
    float s_aa, s_ab, s_bb;
    float nis;
    float test_ratio;
} lloc_hl_update_t;

/** The 4 value bytes carry a float or an int32 according to vtype. */
typedef struct {
    uint8_t vtype;       /**< LLOC_HL_VT_* */
    float f32;           /**< valid when vtype == LLOC_HL_VT_F32 */
    int32_t i32;         /**< valid when vtype == LLOC_HL_VT_I32 */
} lloc_hl_value_t;

typedef struct {
    uint8_t op;          /**< LLOC_HL_PARAM_* */
    uint16_t param_id;
    lloc_hl_value_t value;
} lloc_hl_param_req_t;

typedef struct {
    uint16_t req_seq;    /**< seq of the request frame this answers */
    uint8_t op;
    uint16_t param_id;
    lloc_hl_value_t value;
    int16_t result;      /**< lloc_status_t */
} lloc_hl_param_resp_t;

/** The integrity monitor and the search, once per cycle (lloc_loc_diag_t.integ, flags, counters). */
typedef struct {
    uint32_t t_us;           /**< the cycle time */
    uint32_t flags;          /**< the cycle's LLOC_LOC_F_* */
    uint8_t state;           /**< LLOC_INTEG_*: 0 TRACKING, 1 DEGRADED, 2 LOST */
    uint8_t reasons;         /**< LLOC_INTEG_R_* bits */
    uint8_t reloc_status;    /**< LLOC_RELOC_* */
    uint8_t reloc_reason;    /**< LLOC_RELOC_WHY_* */
    uint8_t n_hyp;           /**< hypotheses alive */
    uint32_t bad_ms;         /**< the run of bad scans so far */
    float explained_share;   /**< of the last scan with walls in view (-1: none yet) */
    float nis_mean;          /**< windowed mean line NIS (0: none) */
    float best_score;        /**< the search's best hypothesis, mean score (0: none) */
    float second_score;      /**< its runner-up */
    float best_x_m, best_y_m, best_theta_rad; /**< the best hypothesis's pose (world; n_hyp > 0) */
    uint32_t reloc_ops;      /**< work units the search spent this cycle */
    uint32_t lost, degraded, reloc_found, reloc_refused, poses_set; /**< lloc_loc_counters_t totals */
} lloc_hl_integ_t;

/** A command from the host. */
typedef struct {
    uint8_t cmd;                        /**< LLOC_HL_CMD_* */
    float arg[LLOC_HL_CMD_NARGS];       /**< as the command defines; unused ones 0 */
} lloc_hl_cmd_t;

/** The answer to one CMD. */
typedef struct {
    uint16_t req_seq;    /**< seq of the CMD frame this answers */
    uint8_t cmd;         /**< the request's cmd */
    uint8_t detail;      /**< LLOC_HL_CMD_ARG_* (SET_POSE) or LLOC_HL_CMD_WHY_* (RELOCALIZE) */
    int16_t result;      /**< lloc_status_t */
    uint8_t state;       /**< the integrity state when answered (a new pose shows from the next cycle) */
    uint8_t reloc_status;/**< LLOC_RELOC_* when answered */
} lloc_hl_cmd_resp_t;

/** A map request (op selects the fields; docs/protocol/hostlink.md "Map upload"). */
typedef struct {
    uint8_t op;                 /**< LLOC_HL_MAP_* (unknown ops are kept: answered NOT_FOUND) */
    /* BEGIN */
    uint16_t n_lines;
    uint16_t nx, ny;            /**< the index's cells, 0 0: none */
    uint32_t n_ids;
    float x0_m, y0_m, cell_m;
    uint32_t stream_crc;        /**< CRC-32 (IEEE) of the whole stream */
    /* DATA */
    uint32_t offset;            /**< of data[0] in the stream */
    uint16_t n;                 /**< 1 .. LLOC_HL_MAP_DATA_MAX */
    uint8_t data[LLOC_HL_MAP_DATA_MAX];
} lloc_hl_map_req_t;

/** The answer to one MAP_REQ. */
typedef struct {
    uint16_t req_seq;
    uint8_t op;                 /**< the request's op */
    uint8_t source;             /**< LLOC_HL_MAP_SRC_* of the map in use */
    int16_t result;             /**< lloc_status_t */
    uint8_t what;               /**< a refusal: LLOC_MAP_WHAT_* (0: none) */
    uint8_t bank;               /**< the store's active bank, 0xFF none */
    uint16_t n_lines;           /**< INFO: lines of the map in use; else of the upload */
    uint16_t capacity;          /**< LLOC_CFG_MAX_MAP_LINES of the build */
    uint32_t item;              /**< a refusal: the bad line / start / id index */
    uint32_t seq;               /**< the stored map's sequence number (INFO, COMMIT) */
    uint32_t received;          /**< stream bytes taken so far (send again from here) */
    uint32_t crc;               /**< CRC-32 of the stored map's stream (INFO, COMMIT) */
    uint32_t bank_bytes;        /**< bytes of one map bank (0: no map store in this build) */
} lloc_hl_map_resp_t;

/** Any message; type selects the member. */
typedef struct {
    uint8_t type;        /**< LLOC_HL_* */
    union {
        lloc_hl_log_t log;
        lloc_hl_status_t status;
        lloc_hl_scan_t scan;
        lloc_hl_ticks_t ticks;
        lloc_hl_heading_t heading;
        lloc_hl_pose_t pose;
        lloc_hl_segments_t segments;
        lloc_hl_pairs_t pairs;
        lloc_hl_update_t update;
        lloc_hl_param_req_t param_req;
        lloc_hl_param_resp_t param_resp;
        lloc_hl_integ_t integ;
        lloc_hl_cmd_t cmd;
        lloc_hl_cmd_resp_t cmd_resp;
        lloc_hl_map_req_t map_req;
        lloc_hl_map_resp_t map_resp;
    } u;
} lloc_hl_msg_t;

/* ------------------------------------------------------------------------------------------ */
/* Building blocks                                                                             */
/* ------------------------------------------------------------------------------------------ */

/** CRC-16/CCITT-FALSE, continuing from crc (start with 0xFFFF). */
uint16_t lloc_crc16_ccitt(uint16_t crc, const uint8_t *data, size_t len);

/**
 * COBS-encode src[0..len) into dst (no delimiter appended).
 * @return LLOC_OK, LLOC_ERR_ARG (NULL), LLOC_ERR_FULL when cap < LLOC_COBS_MAX_ENCODED(len).
 */
LLOC_MUST_CHECK lloc_status_t lloc_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                                               size_t *out_len);

/**
 * COBS-decode src[0..len) (one frame, delimiter excluded) into dst; dst may equal src.
 * @return LLOC_OK, LLOC_ERR_FORMAT (a 0x00 inside, or a code running past the end),
 *         LLOC_ERR_FULL (decoded data longer than cap), LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                                               size_t *out_len);

/** True for the message types of this protocol version. */
bool lloc_hostlink_type_known(uint8_t type);

/**
 * Check a payload against its type's layout (lengths, counts within capacity, enum ranges).
 * @return LLOC_OK, LLOC_ERR_NOT_FOUND (unknown type), LLOC_ERR_FORMAT.
 */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_payload_check(uint8_t type, const uint8_t *payload, size_t len);

/**
 * Serialize a message into payload[0..cap). @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_NOT_FOUND
 * (unknown type), LLOC_ERR_RANGE (a count above its capacity, enum out of range: the packed
 * payload fails lloc_hostlink_payload_check, the receiver's own check; payload then holds bytes
 * that are not a message), LLOC_ERR_FULL (cap too small, checked before an enum).
 */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_msg_pack(const lloc_hl_msg_t *msg, uint8_t *payload, size_t cap,
                                                     size_t *out_len);

/** Parse a payload of the given type. @return LLOC_OK or as lloc_hostlink_payload_check. */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_msg_unpack(uint8_t type, const uint8_t *payload, size_t len,
                                                       lloc_hl_msg_t *msg);

/**
 * Build one complete wire frame (COBS + trailing 0x00) from a payload.
 * @return LLOC_OK, LLOC_ERR_ARG, LLOC_ERR_RANGE (payload > MAX_PAYLOAD), LLOC_ERR_FULL (out too small;
 *         LLOC_HOSTLINK_MAX_ENCODED always suffices).
 */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_frame_encode(uint8_t type, uint16_t seq, const uint8_t *payload,
                                                         size_t len, uint8_t *out, size_t cap, size_t *out_len);

/**
 * Fill msg with the SCAN chunk of scan that starts at first_beam (up to LLOC_HL_SCAN_MAX_BEAMS
 * beams). Send a scan as: for (first = 0; first < n_beams; first += LLOC_HL_SCAN_MAX_BEAMS).
 * @return LLOC_OK, LLOC_ERR_ARG (NULL), LLOC_ERR_RANGE (n_beams 0 or above LLOC_CFG_MAX_BEAMS,
 *         first_beam >= n_beams).
 */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_scan_chunk(const lloc_scan_t *scan, uint16_t scan_id,
                                                       uint16_t first_beam, lloc_hl_msg_t *msg);

/** A scan as the SCAN message carries it: the beams (the caller's arrays, n_beams long) and the
 * geometry already in the wire's binary32 (a fixed-point scan converts its integer angles itself). */
typedef struct {
    uint32_t t_us;
    uint16_t n_beams;
    float start_angle_rad;
    float increment_rad;
    const uint16_t *range_mm;
    const uint8_t *status;
} lloc_hl_scan_src_t;

/** lloc_hostlink_scan_chunk of a scan given as lloc_hl_scan_src_t (the same statuses; NULL arrays:
 * LLOC_ERR_ARG). */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_scan_chunk_src(const lloc_hl_scan_src_t *scan, uint16_t scan_id,
                                                           uint16_t first_beam, lloc_hl_msg_t *msg);

/* ------------------------------------------------------------------------------------------ */
/* Sender                                                                                      */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    uint16_t seq;          /**< seq of the next frame */
    uint32_t frames;       /**< seqs used: frames built, and those lloc_hostlink_tx_skip gave up */
    uint32_t errors;       /**< messages refused (pack or encode failed) */
} lloc_hostlink_tx_t;

void lloc_hostlink_tx_init(lloc_hostlink_tx_t *tx, uint16_t first_seq);

/** Pack msg and frame it with the next seq into out. seq advances only on success. The payload
 * is packed into out itself and encoded in place (no second buffer); out needs the room the
 * encoded frame needs (LLOC_HOSTLINK_MAX_ENCODED holds any). */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_tx_msg(lloc_hostlink_tx_t *tx, const lloc_hl_msg_t *msg,
                                                   uint8_t *out, size_t cap, size_t *out_len);

/** The cap lloc_hostlink_tx_msg needs for msg (its frame's worst-case COBS length and the
 * delimiter, at most LLOC_HOSTLINK_MAX_ENCODED; the frame written is up to
 * LLOC_HOSTLINK_MAX_FRAME / 254 bytes shorter); 0 for NULL, an unknown type or a count outside
 * its layout (an enum out of range is found by tx_msg: RANGE). With this cap tx_msg never fails FULL. */
size_t lloc_hostlink_tx_need(const lloc_hl_msg_t *msg);

/** A message the caller has no room for: its seq is used all the same (the receiver counts the gap
 * in lost_frames) and counted in frames, as if it had been sent and lost. */
void lloc_hostlink_tx_skip(lloc_hostlink_tx_t *tx);

/* ------------------------------------------------------------------------------------------ */
/* Streaming receiver                                                                          */
/* ------------------------------------------------------------------------------------------ */

typedef struct {
    uint32_t frames_ok;     /**< frames delivered */
    uint32_t crc_errors;
    uint32_t cobs_errors;   /**< undecodable COBS, or shorter than header + CRC */
    uint32_t oversize;      /**< a frame longer than LLOC_HOSTLINK_MAX_FRAME (decoded) */
    uint32_t format_errors; /**< payload does not match its type's layout */
    uint32_t bad_version;
    uint32_t unknown_type;
    uint32_t lost_frames;   /**< sum of forward seq gaps (includes frames that failed the CRC) */
    uint32_t seq_resets;    /**< seq jumped backwards (sender restarted); no loss counted */
    uint32_t bytes;         /**< bytes fed */
} lloc_hostlink_counters_t;

typedef struct {
    uint8_t type;
    int8_t check;           /**< the payload check (lloc_status_t): LLOC_OK, or with keep_refused
                                 LLOC_ERR_FORMAT for a frame whose CRC holds but whose layout not */
    uint16_t seq;
    const uint8_t *payload; /**< points into the receiver; valid until the next feed */
    size_t len;
} lloc_hostlink_frame_t;

typedef struct {
    /* the per-byte state first, the buffer last: small offsets, short instructions on Thumb-2 */
    uint16_t n;               /**< bytes collected of the current frame (< sizeof buf) */
    bool discarding;          /**< oversize: drop bytes until the next 0x00 */
    bool have_seq;
    bool keep_refused;        /**< the caller answers malformed requests: deliver them (set after init) */
    uint16_t next_seq;        /**< expected seq of the next frame */
    lloc_hostlink_frame_t frame;
    lloc_hostlink_counters_t cnt;
    uint8_t buf[LLOC_COBS_MAX_ENCODED(LLOC_HOSTLINK_MAX_FRAME)]; /**< one COBS frame, decoded in place */
} lloc_hostlink_rx_t;

_Static_assert(LLOC_COBS_MAX_ENCODED(LLOC_HOSTLINK_MAX_FRAME) <= 0xFFFFu, "rx.n counts the buffer in 16 bits");

void lloc_hostlink_rx_init(lloc_hostlink_rx_t *rx);

/**
 * Feed bytes in any chunking. Stops after the first complete, valid frame.
 * @param consumed bytes of data used (the rest must be fed again after handling the frame)
 * @return LLOC_FRAME_READY (rx->frame is valid, payload passed lloc_hostlink_payload_check;
 *         with rx->keep_refused also a frame of a known type whose CRC and version hold but whose
 *         payload failed the check: frame.check LLOC_ERR_FORMAT, still counted in format_errors,
 *         so the robot can answer a malformed request with its seq and an error),
 *         LLOC_NEED_MORE (all of data consumed, no frame), LLOC_ERR_ARG.
 * Rejected frames are only counted (rx->cnt); the receiver resynchronises at the next 0x00.
 */
LLOC_MUST_CHECK lloc_status_t lloc_hostlink_rx_feed(lloc_hostlink_rx_t *rx, const uint8_t *data, size_t len,
                                                    size_t *consumed);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_HOSTLINK_H */
