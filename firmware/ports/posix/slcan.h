/**
 * @file slcan.h
 * @brief Lawicel SLCAN (CAN over a serial line) as text: a frame encoder, a byte-at-a-time line
 *        parser, and the state machine of the ADAPTER end (the end a host such as python-can's
 *        `slcan` interface or `slcand` talks to). Hardware-free: no I/O, no globals.
 *
 * Lines end with CR (0x0D); LF bytes are ignored (so CR LF hosts work). An adapter answers each
 * command with CR for OK or BEL (0x07) for an error, some with a text first (`V1006\r`).
 *
 *   frames      tiiil<dd..>   Tiiiiiiiil<dd..>   riiil   Riiiiiiiil   (+ 4 hex ms with timestamps)
 *               i: hex id (3 digits, <= 0x7FF; 8 digits, <= 0x1FFFFFFF), l: DLC 0..8, d: hex bytes
 *   commands    Sn (n 0..8: 10k 20k 50k 100k 125k 250k 500k 800k 1M)   sxxyy (BTR0 BTR1)
 *               O open   L open listen-only   C close   F status flags   V version   v firmware
 *               version   N serial number   Zn timestamps off/on   Mxxxxxxxx / mxxxxxxxx acceptance
 *               code / mask   and an empty line (python-can sends one after `S<n>`)
 *
 * Hex digits are accepted in upper and lower case; the encoder writes upper case.
 *
 * Part of the posix SIL port (the transport its HAL CAN runs over, can_slcan.c), not of the
 * drivers: no firmware image but the SIL one uses it, and a port includes no drivers header
 * (DESIGN.md: ports -> hal). Still portable C with no I/O; unit-tested (tests/unit/test_slcan.c),
 * fuzzed (tools/fuzz/fuzz_slcan.c) and in the MISRA check's scope like the drivers.
 */
#ifndef LINELOC_SLCAN_H
#define LINELOC_SLCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LLOC_SLCAN_CR  0x0Du
#define LLOC_SLCAN_BEL 0x07u

/** Longest line accepted, without its CR: `T` + 8 id + 1 dlc + 16 data + 4 timestamp = 30. */
#define LLOC_SLCAN_MAX_LINE 30u
/** Longest line the encoder writes, CR included. */
#define LLOC_SLCAN_MAX_ENCODED (LLOC_SLCAN_MAX_LINE + 1u)

#define LLOC_SLCAN_STD_MAX 0x7FFu      /**< largest 11-bit id */
#define LLOC_SLCAN_EXT_MAX 0x1FFFFFFFu /**< largest 29-bit id */
#define LLOC_SLCAN_TS_MOD_MS 60000u    /**< timestamps count milliseconds modulo one minute */

/** One classic CAN frame as slcan carries it. */
typedef struct {
    uint32_t id;      /**< <= LLOC_SLCAN_STD_MAX, or <= LLOC_SLCAN_EXT_MAX when ext */
    bool ext;         /**< 29-bit identifier (T / R) */
    bool rtr;         /**< remote frame (r / R): dlc given, no data */
    uint8_t dlc;      /**< 0..8 */
    uint8_t data[8];  /**< dlc bytes (none for a remote frame) */
} lloc_slcan_frame_t;

/**
 * Encode f as one line with its CR, e.g. {0x123, dlc 8, 01..08} -> "t12380102030405060708\r".
 * With with_ts, the 4 hex digits of ts_ms % 60000 follow the data.
 * @return LLOC_OK (*len = characters written, no NUL); LLOC_ERR_ARG (NULL, dlc > 8, id out of
 *         range for its kind); LLOC_ERR_FULL (cap too small; nothing meaningful written).
 */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_encode(const lloc_slcan_frame_t *f, bool with_ts, uint16_t ts_ms,
                                                char *dst, size_t cap, size_t *len);

/* ---- parser --------------------------------------------------------------------------------- */

typedef enum {
    LLOC_SLCAN_CMD_FRAME = 0,  /**< a frame line: cmd.frame (cmd.has_ts, cmd.arg = timestamp) */
    LLOC_SLCAN_CMD_EMPTY,      /**< a lone CR */
    LLOC_SLCAN_CMD_BITRATE,    /**< S<n>: arg = n (0..8) */
    LLOC_SLCAN_CMD_BTR,        /**< s<xxyy>: arg = BTR0 << 8 | BTR1 */
    LLOC_SLCAN_CMD_OPEN,       /**< O */
    LLOC_SLCAN_CMD_LISTEN,     /**< L */
    LLOC_SLCAN_CMD_CLOSE,      /**< C */
    LLOC_SLCAN_CMD_STATUS,     /**< F */
    LLOC_SLCAN_CMD_VERSION,    /**< V */
    LLOC_SLCAN_CMD_FW_VERSION, /**< v */
    LLOC_SLCAN_CMD_SERIAL,     /**< N */
    LLOC_SLCAN_CMD_TIMESTAMP,  /**< Z<0|1>: arg = 0 or 1 */
    LLOC_SLCAN_CMD_ACC_CODE,   /**< M<8 hex>: arg */
    LLOC_SLCAN_CMD_ACC_MASK,   /**< m<8 hex>: arg */
    LLOC_SLCAN_CMD_UNSUPPORTED /**< a well-formed line whose command letter this code does not
                                    implement (X, P, A, U, Q, W, FD frames, ...): arg = the letter */
} lloc_slcan_cmd_kind_t;

typedef struct {
    lloc_slcan_cmd_kind_t kind;
    uint32_t arg;
    bool has_ts;               /**< FRAME: a timestamp followed the data (arg) */
    lloc_slcan_frame_t frame;  /**< FRAME only */
} lloc_slcan_cmd_t;

/** Parser counters; they only grow. Every line ends in exactly one of ok, bad or too_long. */
typedef struct {
    uint32_t lines_ok;   /**< lines delivered (LLOC_FRAME_READY), UNSUPPORTED included */
    uint32_t bad;        /**< malformed: bad hex, wrong length, id/dlc out of range, bad argument,
                              a control byte or non-ASCII inside the line */
    uint32_t too_long;   /**< more than LLOC_SLCAN_MAX_LINE characters before the CR */
    uint32_t bytes;      /**< bytes fed */
} lloc_slcan_counters_t;

typedef struct {
    char buf[LLOC_SLCAN_MAX_LINE];
    size_t n;
    bool overflow;   /**< the current line passed LLOC_SLCAN_MAX_LINE: dropped at its CR */
    bool garbage;    /**< the current line holds a byte that no slcan line may contain */
    lloc_slcan_cmd_t cmd;
    lloc_slcan_counters_t cnt;
} lloc_slcan_rx_t;

void lloc_slcan_rx_init(lloc_slcan_rx_t *rx);

/**
 * Feed one byte.
 * @return LLOC_NEED_MORE (no line ended); LLOC_FRAME_READY (a line ended and parsed: rx->cmd,
 *         valid until the next call); LLOC_ERR_FORMAT (a malformed line ended); LLOC_ERR_FULL (a
 *         line longer than LLOC_SLCAN_MAX_LINE ended); LLOC_ERR_ARG (rx NULL). After an error the
 *         parser is ready for the next line; an adapter answers the error with BEL.
 */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_rx_byte(lloc_slcan_rx_t *rx, uint8_t b);

/** Parse one complete line (no CR) of n characters into *cmd. LLOC_OK, LLOC_ERR_FORMAT, LLOC_ERR_ARG. */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_parse_line(const char *line, size_t n, lloc_slcan_cmd_t *cmd);

/* ---- the adapter end ---------------------------------------------------------------------- */

/* F status flags (SJA1000 style, as Lawicel reports them). */
#define LLOC_SLCAN_F_RX_FULL  0x01u  /**< receive queue full */
#define LLOC_SLCAN_F_TX_FULL  0x02u  /**< transmit queue full */
#define LLOC_SLCAN_F_OVERRUN  0x08u  /**< data overrun: a frame was lost */

#define LLOC_SLCAN_BITRATE_NONE 0xFFu

/** Adapter identity (const; the caller owns it). Strings are sent as given (keep them short). */
typedef struct {
    const char *version;     /**< after `V`, 4 digits hhss, e.g. "1006" */
    const char *fw_version;  /**< after `v`, e.g. "0600" */
    const char *serial;      /**< after `N`, 4 characters, e.g. "LL01" */
} lloc_slcan_adapter_cfg_t;

typedef struct {
    uint32_t frames_to_bus;    /**< host frames accepted (t/T/r/R while open, not listen-only) */
    uint32_t frames_refused;   /**< host frames refused (closed or listen-only) */
    uint32_t cmd_errors;       /**< commands answered with BEL (state, argument, unsupported,
                                    malformed or too-long lines reported through the adapter) */
} lloc_slcan_adapter_counters_t;

/** Adapter state (caller-owned). Starts closed, bitrate unset, timestamps off. */
typedef struct {
    const lloc_slcan_adapter_cfg_t *cfg;
    bool open;
    bool listen_only;
    bool timestamps;
    uint8_t bitrate;        /**< S code 0..8, or LLOC_SLCAN_BITRATE_NONE (also after s<btr>) */
    uint16_t btr;           /**< last s<xxyy>, 0 if none */
    uint32_t acc_code;      /**< stored, not applied: the adapter passes every frame */
    uint32_t acc_mask;
    uint8_t status_flags;   /**< LLOC_SLCAN_F_*, reported and cleared by `F` */
    lloc_slcan_adapter_counters_t cnt;
} lloc_slcan_adapter_t;

/** Reset to closed. LLOC_ERR_ARG for NULL (cfg and its strings must be non-NULL). */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_adapter_init(lloc_slcan_adapter_t *ad,
                                                      const lloc_slcan_adapter_cfg_t *cfg);

/**
 * Answer one parsed command as a Lawicel adapter does and write the reply (with its CR or BEL)
 * into reply. Rules: S, s, Z, M, m only while closed; O and L only while closed; C only while
 * open; F only while open (replies "Fxx\r" and clears the flags); V, v, N, empty line always;
 * a frame only while open and not listen-only (reply "z\r" for t/r, "Z\r" for T/R; *to_bus set:
 * the caller delivers cmd->frame to its bus side); everything else BEL.
 * @return LLOC_OK (*reply_len > 0); LLOC_ERR_ARG (NULL, cap < LLOC_SLCAN_MAX_ENCODED).
 */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_adapter_handle(lloc_slcan_adapter_t *ad, const lloc_slcan_cmd_t *cmd,
                                                        char *reply, size_t cap, size_t *reply_len,
                                                        bool *to_bus);

/**
 * The reply to a line the parser refused (LLOC_ERR_FORMAT / LLOC_ERR_FULL): BEL, counted in
 * cmd_errors. @return LLOC_OK; LLOC_ERR_ARG (NULL, cap < 1).
 */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_adapter_reject(lloc_slcan_adapter_t *ad, char *reply, size_t cap,
                                                        size_t *reply_len);

/**
 * A frame received from the bus, as the line the adapter sends the host (timestamp appended when
 * enabled by Z1, from now_ms). Nothing is sent while closed: LLOC_ERR_STATE.
 * @return LLOC_OK; LLOC_ERR_STATE (closed); LLOC_ERR_ARG / LLOC_ERR_FULL as lloc_slcan_encode.
 */
LLOC_MUST_CHECK lloc_status_t lloc_slcan_adapter_from_bus(const lloc_slcan_adapter_t *ad, const lloc_slcan_frame_t *f,
                                                          uint32_t now_ms, char *dst, size_t cap, size_t *len);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_SLCAN_H */
