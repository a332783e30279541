/**
 * @file sick_lms2xx.h
 * @brief SICK LMS 2xx (LMS 200/211/221/291) serial telegrams: CRC, streaming parser, decoders,
 *        request builders and the start-up session (status -> variant -> baud -> continuous).
 *
 * Hardware-free: bytes in, events and scans out. No I/O, no malloc, no globals; the caller owns
 * every struct and passes the time in (now_us, a free-running uint32 microsecond clock; all
 * comparisons are wrap-safe). Wire facts and their sources: docs/protocol/sick_lms2xx.md.
 *
 * Telegram: STX(0x02) ADR LEN_lo LEN_hi CMD DATA... [STATUS] CRC_lo CRC_hi
 *   LEN counts CMD + DATA (+ the STATUS byte that ends every LMS reply), 1..812.
 *   CRC covers STX .. the byte before the CRC. Replies: ADR = LMS address | 0x80,
 *   CMD = request CMD + 0x80. Outside telegrams the LMS sends single bytes 0x06 ACK / 0x15 NAK.
 *
 * A second LRF family (e.g. Hokuyo SCIP 2.0) is added as another driver beside this one: the
 * interface to the rest of the system is lloc_scan_t (types.h) and nothing in firmware/core
 * knows about SICK. The session's action/scan pattern is meant to be copied, not shared.
 *
 * Typical use from a non-blocking 100 ms loop:
 * @code
 *   size_t off = 0, used; lloc_sick_action_t act;
 *   for (;;) {
 *       lloc_status_t st = lloc_sick_feed(&parser, rx + off, rx_len - off, &used);
 *       off += used;
 *       if (st != LLOC_FRAME_READY) break;            // NEED_MORE: everything consumed
 *       (void)lloc_sick_session_step(&sess, now_us, lloc_sick_parser_event(&parser), &act);
 *       do_action(&act);                              // SEND / SET_BAUD / SCAN
 *   }
 *   do { (void)lloc_sick_session_step(&sess, now_us, NULL, &act); do_action(&act); }
 *   while (act.kind != LLOC_SICK_ACT_NONE);          // timeouts, pending sends
 * @endcode
 */
#ifndef LINELOC_SICK_LMS2XX_H
#define LINELOC_SICK_LMS2XX_H

#include "lineloc/lines_fx.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------ */
/* Wire constants                                                                              */
/* ------------------------------------------------------------------------------------------ */

#define LLOC_SICK_STX 0x02u
#define LLOC_SICK_ACK 0x06u
#define LLOC_SICK_NAK 0x15u
#define LLOC_SICK_ADDR_LMS      0x00u  /**< default LMS address, used in host -> LMS telegrams */
#define LLOC_SICK_ADDR_REPLY    0x80u  /**< added to the LMS address in LMS -> host telegrams */
#define LLOC_SICK_MAX_PAYLOAD   812u   /**< largest LEN accepted (sicktoolbox) */
#define LLOC_SICK_HEADER_LEN    4u     /**< STX ADR LEN_lo LEN_hi */
#define LLOC_SICK_TRAILER_LEN   2u     /**< CRC_lo CRC_hi */
#define LLOC_SICK_MAX_TELEGRAM  (LLOC_SICK_HEADER_LEN + LLOC_SICK_MAX_PAYLOAD + LLOC_SICK_TRAILER_LEN)

/* Commands (host -> LMS) and their replies (+0x80) */
#define LLOC_SICK_CMD_RESET       0x10u
#define LLOC_SICK_CMD_MODE        0x20u  /**< change operating mode / baud; reply 0xA0 */
#define LLOC_SICK_CMD_GET_VALUES  0x30u  /**< 0x30 0x01: one scan on request; reply 0xB0 */
#define LLOC_SICK_CMD_STATUS      0x31u  /**< reply 0xB1 */
#define LLOC_SICK_CMD_TYPE        0x3Au  /**< reply 0xBA */
#define LLOC_SICK_CMD_VARIANT     0x3Bu  /**< angle u16, resolution u16 (1/100 deg); reply 0xBB */
#define LLOC_SICK_CMD_GET_CONFIG  0x74u
#define LLOC_SICK_REPLY_MODE      0xA0u
#define LLOC_SICK_REPLY_NOT_ACK   0x92u  /**< "not acknowledged / incorrect command" telegram */
#define LLOC_SICK_REPLY_VALUES    0xB0u
#define LLOC_SICK_REPLY_STATUS    0xB1u
#define LLOC_SICK_REPLY_VARIANT   0xBBu

/* Operating-mode bytes of command 0x20 (baud codes are mode bytes too) */
#define LLOC_SICK_MODE_INSTALL     0x00u
#define LLOC_SICK_MODE_CONTINUOUS  0x24u  /**< stream all values (B0 without ACK) */
#define LLOC_SICK_MODE_ON_REQUEST  0x25u  /**< values only on request = stop streaming */
#define LLOC_SICK_MODE_BAUD_500K   0x48u
#define LLOC_SICK_MODE_BAUD_38400  0x40u
#define LLOC_SICK_MODE_BAUD_19200  0x41u
#define LLOC_SICK_MODE_BAUD_9600   0x42u

/** A0 reply result byte (data[0]). */
#define LLOC_SICK_A0_OK             0x00u
#define LLOC_SICK_A0_WRONG_PASSWORD 0x01u
#define LLOC_SICK_A0_LMS_FAULT      0x02u

/** Measuring mode of the LMS (its stored config byte 5): decides the value-word layout. */
#define LLOC_SICK_RANGE_8M   0u  /**< 8/80 m: bits 0-12 range, 0x1FFx codes, hi-byte flags 0x20 A, 0x40 B, 0x80 C/dazzle */
#define LLOC_SICK_RANGE_16M  1u  /**< 16 m: bits 0-13 range, 0x3FFx codes, hi-byte flags 0x40 A / 0x80 B (or reflector) */
#define LLOC_SICK_RANGE_32M  2u  /**< 32 m: bits 0-14 range, 0x7FFx codes, hi-byte flag 0x80 A (or reflector) */
#define LLOC_SICK_RANGE_16BIT 3u /**< 0x0F/0x3F modes: all 16 bits range, no flags, no codes */

/** Units of the count word, bits 14-15. */
#define LLOC_SICK_UNITS_CM   0u
#define LLOC_SICK_UNITS_MM   1u
#define LLOC_SICK_UNITS_10CM 2u

/** Detailed reason of a value word (the device's error codes; the per-beam LLOC_BEAM_* follows from it). */
#define LLOC_SICK_CODE_VALID      0u  /**< a range -> LLOC_BEAM_OK (or OUT_OF_RANGE above 65535 mm) */
#define LLOC_SICK_CODE_NOT_VALID  1u  /**< 0x.FFF -> LLOC_BEAM_ERROR */
#define LLOC_SICK_CODE_DAZZLE     2u  /**< 0x.FFE -> LLOC_BEAM_DAZZLE */
#define LLOC_SICK_CODE_OVERFLOW   3u  /**< 0x.FFD operation overflow -> LLOC_BEAM_ERROR */
#define LLOC_SICK_CODE_SN_LOW     4u  /**< 0x.FFB S/N too small (no usable echo) -> LLOC_BEAM_NO_RETURN */
#define LLOC_SICK_CODE_CH1_ERROR  5u  /**< 0x.FFA error reading channel 1 -> LLOC_BEAM_ERROR */
#define LLOC_SICK_CODE_OVER_MAX   6u  /**< 0x.FF7 measured value > maximum -> LLOC_BEAM_NO_RETURN */
#define LLOC_SICK_CODE_RESERVED   7u  /**< 0x.FF8, 0x.FF9, 0x.FFC: undocumented -> LLOC_BEAM_ERROR */

/* ------------------------------------------------------------------------------------------ */
/* CRC                                                                                         */
/* ------------------------------------------------------------------------------------------ */

/**
 * The SICK CRC-16 (generator 0x8005, init 0; each step shifts once and XORs in the 16-bit word
 * (previous byte << 8) | byte, previous = 0 for the first byte). Over STX .. last byte before
 * the CRC; sent low byte first. p may be NULL only when n == 0.
 */
uint16_t lloc_sick_crc16(const uint8_t *p, size_t n);

/* ------------------------------------------------------------------------------------------ */
/* Building telegrams (host requests; also LMS replies for emulators and tests)                */
/* ------------------------------------------------------------------------------------------ */

/**
 * Build STX adr LEN cmd data[0..n) CRC into out (capacity cap). For a reply, data ends with the
 * status byte. @return LLOC_OK with *out_len set; LLOC_ERR_ARG (NULL, 1 + n > 812) or
 * LLOC_ERR_FULL (cap too small; out untouched).
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build(uint8_t adr, uint8_t cmd, const uint8_t *data, size_t n,
                                              uint8_t *out, size_t cap, size_t *out_len);

/** 0x31 status request (7 bytes). */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build_status(uint8_t adr, uint8_t *out, size_t cap, size_t *out_len);

/**
 * 0x3B variant: angle_deg 100 or 180, res_cdeg 25, 50 or 100 (0.25 deg only with 100 deg).
 * @return as lloc_sick_build, LLOC_ERR_RANGE for another combination.
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build_variant(uint8_t adr, uint16_t angle_deg, uint16_t res_cdeg,
                                                      uint8_t *out, size_t cap, size_t *out_len);

/** 0x20 <mode>: any operating-mode byte without extra data (0x24 continuous, 0x25 on request, ...). */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build_mode(uint8_t adr, uint8_t mode, uint8_t *out, size_t cap,
                                                   size_t *out_len);

/** 0x20 <baud code> for 9600, 19200, 38400 or 500000 baud; LLOC_ERR_RANGE for another rate. */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build_baud(uint8_t adr, uint32_t baud, uint8_t *out, size_t cap,
                                                   size_t *out_len);

/** 0x30 0x01: all values of one scan (in 0x25 on-request mode). */
LLOC_MUST_CHECK lloc_status_t lloc_sick_build_request_scan(uint8_t adr, uint8_t *out, size_t cap, size_t *out_len);

/** Mode byte for a baud rate (0x42/0x41/0x40/0x48), or 0 for an unsupported rate. */
uint8_t lloc_sick_baud_code(uint32_t baud);

/** Baud rate from the status-reply UART divisor byte (0x67 9600, 0x33 19200, 0x19 38400, 0x01 500k), else 0. */
uint32_t lloc_sick_baud_from_divisor(uint8_t div);

/** Number of beams of a variant (181, 361, 101, 201, 401), or 0 for an unsupported one. */
uint16_t lloc_sick_variant_beams(uint16_t angle_deg, uint16_t res_cdeg);

/* ------------------------------------------------------------------------------------------ */
/* Streaming parser                                                                            */
/* ------------------------------------------------------------------------------------------ */

#define LLOC_SICK_EV_NONE     0u
#define LLOC_SICK_EV_TELEGRAM 1u  /**< a complete telegram with a good CRC */
#define LLOC_SICK_EV_ACK      2u  /**< a 0x06 byte outside a telegram */
#define LLOC_SICK_EV_NAK      3u  /**< a 0x15 byte outside a telegram */

/** What the parser found. For a telegram, data points into the parser; valid until the next feed. */
typedef struct {
    uint8_t kind;            /**< LLOC_SICK_EV_* */
    uint8_t adr;
    uint8_t cmd;
    uint16_t len;            /**< the LEN field: 1 (CMD) + data_len */
    uint16_t data_len;       /**< bytes after CMD up to the CRC (a reply's status byte is the last) */
    const uint8_t *data;
} lloc_sick_event_t;

/** Parser counters (monotonic, wrap at 2^32). */
typedef struct {
    uint32_t telegrams_ok;   /**< telegrams with a good CRC */
    uint32_t crc_errors;     /**< complete candidates whose CRC failed */
    uint32_t bad_len;        /**< candidates rejected at the header: LEN 0 or LEN > 812 */
    uint32_t skipped_bytes;  /**< bytes discarded while hunting for STX (resync), false STX included */
    uint32_t acks;           /**< 0x06 bytes seen outside telegrams */
    uint32_t naks;           /**< 0x15 bytes seen outside telegrams */
    uint32_t flushed_bytes;  /**< bytes dropped by lloc_sick_parser_flush */
} lloc_sick_parser_stats_t;

/**
 * Parser state (caller-owned, ~830 bytes). A rejected candidate (bad CRC or LEN) is re-scanned
 * from the byte after its STX, so a real telegram that starts inside it is still found, and no
 * valid byte after a frame is ever lost.
 */
typedef struct {
    /* the per-byte state first, the buffer last: small offsets, short instructions on Thumb-2 */
    uint16_t fill;           /**< bytes of the current candidate in buf */
    uint16_t need;           /**< total size of the candidate once LEN is known, else 0 */
    uint16_t replay_pos;     /**< bytes still to re-scan after a rejection: buf[replay_pos..replay_end) */
    uint16_t replay_end;
    bool holding;            /**< buf holds the telegram of the last event */
    uint16_t adr_filter;     /**< LLOC_SICK_ADR_ANY, or the only ADR byte that starts a telegram */
    lloc_sick_event_t ev;
    lloc_sick_parser_stats_t stats;
    uint8_t buf[LLOC_SICK_MAX_TELEGRAM];
} lloc_sick_parser_t;

/** adr_filter value: accept telegrams from any address (the default after init). */
#define LLOC_SICK_ADR_ANY 0x100u

/** Empty parser, counters zero, accepting any ADR. */
void lloc_sick_parser_init(lloc_sick_parser_t *p);

/**
 * Accept only telegrams whose ADR byte is adr (e.g. 0x80: replies of the LMS at address 0), or
 * LLOC_SICK_ADR_ANY. A host should filter: a false STX in scan data then needs "02 80" to start a
 * candidate, so a real telegram is seldom delayed behind one. (Without the filter, a false STX
 * with a plausible LEN holds back what follows until that many bytes have arrived: a telegram
 * is reported at the latest LLOC_SICK_MAX_TELEGRAM bytes after its end.) A mismatching ADR
 * rejects the candidate like a bad LEN, counted in skipped_bytes only.
 */
void lloc_sick_parser_set_adr_filter(lloc_sick_parser_t *p, uint16_t adr);

/**
 * Feed n bytes (any chunking). Stops at the first event.
 * @return LLOC_FRAME_READY: an event is ready (lloc_sick_parser_event); *consumed bytes of the
 *           input were used, call again with the rest (even with n == 0: re-scanned bytes may
 *           hold more events);
 *         LLOC_NEED_MORE: all n bytes consumed, nothing pending;
 *         LLOC_ERR_ARG: NULL parser/consumed, or bytes NULL with n > 0.
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_feed(lloc_sick_parser_t *p, const uint8_t *bytes, size_t n,
                                             size_t *consumed);

/** The event of the last LLOC_FRAME_READY (kind NONE before the first). Never NULL for non-NULL p. */
const lloc_sick_event_t *lloc_sick_parser_event(const lloc_sick_parser_t *p);

/** Drop a partial telegram and pending re-scan bytes (after a baud switch: they were at the old rate). */
void lloc_sick_parser_flush(lloc_sick_parser_t *p);

/* ------------------------------------------------------------------------------------------ */
/* Decoders (pure functions of one telegram event)                                             */
/* ------------------------------------------------------------------------------------------ */

/** The status byte that ends every reply. */
typedef struct {
    uint8_t raw;
    uint8_t severity;        /**< bits 0-2: 0 none, 1 info, 2 warning, 3 error, 4 fatal */
    bool implausible;        /**< bit 6: implausible measured values */
    bool pollution;          /**< bit 7: front screen pollution */
} lloc_sick_status_t;

void lloc_sick_status_decode(uint8_t raw, lloc_sick_status_t *st);

/** How the scan is laid out: must match the LMS's variant and stored measuring mode. */
typedef struct {
    uint16_t angle_deg;      /**< 180 or 100 */
    uint16_t res_cdeg;       /**< 100, 50 or 25 (1/100 deg) */
    uint8_t range_mode;      /**< LLOC_SICK_RANGE_*; the telegram does not say, the LMS config does */
} lloc_sick_scan_cfg_t;

/** What a B0 telegram said beyond the ranges. */
typedef struct {
    uint16_t count_raw;      /**< the count word as sent */
    uint16_t n;              /**< bits 0-9 */
    uint8_t units;           /**< bits 14-15: LLOC_SICK_UNITS_* */
    uint8_t partial_index;   /**< bits 11-12 */
    bool partial;            /**< bit 13 */
    uint8_t flags_any;       /**< OR of the value words' flag bits (in hi-byte position, e.g. 0x20 field A) */
    uint16_t n_valid;        /**< beams with LLOC_BEAM_OK */
    uint16_t code_counts[8]; /**< beams per LLOC_SICK_CODE_* */
    lloc_sick_status_t status;
} lloc_sick_b0_info_t;

/**
 * Decode one value word: range (bits per cfg range mode) and flags, or the device error code.
 * @return LLOC_SICK_CODE_*; *range_raw (in telegram units) is the range bits, *flags the flag bits
 * in hi-byte position (either may be NULL).
 */
uint8_t lloc_sick_value_decode(uint16_t word, uint8_t range_mode, uint16_t *range_raw, uint8_t *flags);

/** LLOC_BEAM_* for a LLOC_SICK_CODE_*. */
uint8_t lloc_sick_code_beam_status(uint8_t code);

/**
 * B0 measured values -> scan. Geometry from cfg: beam 0 at -angle/2 (the LMS's right-hand side),
 * CCW steps of res (180/0.5 -> 361 beams from -pi/2). Ranges in mm; beams whose value is an
 * error code or does not fit 16 bits of mm get their LLOC_BEAM_* status and range 0.
 * @return LLOC_OK; LLOC_ERR_FORMAT if ev is not a B0 telegram, LEN != 4 + 2n (no real-time
 *   index), n == 0, n > LLOC_CFG_MAX_BEAMS, n differs from the variant's beam count, units 11b,
 *   or the partial-scan bit is set (interlaced partial modes are not supported); LLOC_ERR_ARG
 *   for NULL or a bad cfg. On error *scan is unspecified, *info (if non-NULL) is filled as far as
 *   the header allowed.
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_decode_b0(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg,
                                                  uint32_t t_us, lloc_scan_t *scan, lloc_sick_b0_info_t *info);

/**
 * The scan geometry in the fixed-point units (lines_fx.h) from the variant, in integers only: the
 * first beam at -angle/2 in BAM32 and the step in turns Q16.48, each rounded once to nearest
 * (180 deg: -2^30 exactly; 0.5 deg: 2^48/720 within 0.24 unit). For the fixed-point build (issue 16).
 */
void lloc_sick_geometry_fx(uint16_t angle_deg, uint16_t res_cdeg, lloc_bam32_t *start_bam32,
                           lloc_q16_48_t *increment_turn_q48);

/** lloc_sick_decode_b0 into the fixed-point scan type (lloc_sick_geometry_fx; the same ranges,
 * statuses, checks and errors). No float is involved. */
LLOC_MUST_CHECK lloc_status_t lloc_sick_decode_b0_fx(const lloc_sick_event_t *ev, const lloc_sick_scan_cfg_t *cfg,
                                                     uint32_t t_us, lloc_fx_scan_t *scan, lloc_sick_b0_info_t *info);

/** A0 mode-change reply: *result = data[0] (LLOC_SICK_A0_*). LLOC_ERR_FORMAT unless cmd A0 and LEN 3. */
LLOC_MUST_CHECK lloc_status_t lloc_sick_decode_a0(const lloc_sick_event_t *ev, uint8_t *result,
                                                  lloc_sick_status_t *status);

/** B1 status reply: only its framing and status byte are interpreted. LLOC_ERR_FORMAT unless cmd B1, LEN >= 2. */
LLOC_MUST_CHECK lloc_status_t lloc_sick_decode_b1(const lloc_sick_event_t *ev, uint16_t *info_len,
                                                  lloc_sick_status_t *status);

/** BB variant reply. */
typedef struct {
    bool accepted;           /**< data[0] != 0 */
    bool has_variant;        /**< the reply echoes angle and resolution (LEN 7) */
    uint16_t angle_deg;
    uint16_t res_cdeg;
    lloc_sick_status_t status;
} lloc_sick_bb_t;

/** LLOC_ERR_FORMAT unless cmd BB and LEN 3 or 7. */
LLOC_MUST_CHECK lloc_status_t lloc_sick_decode_bb(const lloc_sick_event_t *ev, lloc_sick_bb_t *out);

/* ------------------------------------------------------------------------------------------ */
/* Session: power-up 9600 -> status -> variant -> baud -> continuous -> streaming               */
/* ------------------------------------------------------------------------------------------ */

/** Handshake steps (also the "where" of a failure). */
#define LLOC_SICK_STEP_IDLE      0u  /**< before the first step call */
#define LLOC_SICK_STEP_STATUS    1u  /**< 0x31 -> B1 at the probe baud */
#define LLOC_SICK_STEP_VARIANT   2u  /**< 0x3B -> BB accepted */
#define LLOC_SICK_STEP_BAUD      3u  /**< 0x20 <code> -> A0 ok at the old rate, then SET_BAUD */
#define LLOC_SICK_STEP_MODE      4u  /**< 0x20 0x24 -> A0 ok */
#define LLOC_SICK_STEP_STREAMING 5u  /**< B0 telegrams -> scans */
#define LLOC_SICK_STEP_FAILED    6u  /**< waiting restart_delay_us before starting over */

/** Why a step failed. */
#define LLOC_SICK_CAUSE_NONE      0u
#define LLOC_SICK_CAUSE_TIMEOUT   1u  /**< no (valid) reply in time / no telegram while streaming */
#define LLOC_SICK_CAUSE_NAK       2u  /**< 0x15 byte or a 0x92 "not acknowledged" telegram */
#define LLOC_SICK_CAUSE_BAD_REPLY 3u  /**< A0 result != 0, BB rejected, malformed reply */

typedef struct {
    uint8_t lms_addr;            /**< 0x00 */
    uint32_t power_up_baud;      /**< the LMS's rate after power-up: 9600 */
    uint32_t baud;               /**< the rate to stream at: 9600, 19200, 38400 or 500000 */
    lloc_sick_scan_cfg_t scan;   /**< variant to set and the LMS's stored measuring mode */
    uint32_t reply_timeout_us;   /**< status and variant replies (1 s, sicktoolbox) */
    uint32_t mode_timeout_us;    /**< mode / baud change replies (3 s, sicktoolbox) */
    uint32_t baud_settle_us;     /**< wait after switching the UART before the next request (250 ms) */
    uint32_t stream_timeout_us;  /**< no telegram for this long while streaming = LRF lost (1 s) */
    uint32_t restart_delay_us;   /**< wait after a failure before starting over (1 s) */
    uint8_t max_tries;           /**< attempts per step, 1..10 (3) */
} lloc_sick_session_cfg_t;

/** Session counters. */
typedef struct {
    uint32_t timeouts;       /**< step timeouts, stream losses included */
    uint32_t naks;           /**< NAK bytes / 0x92 telegrams answering our requests */
    uint32_t bad_replies;    /**< rejected / malformed replies to our requests */
    uint32_t retries;        /**< requests sent again */
    uint32_t failures;       /**< steps that ran out of tries + stream losses */
    uint32_t handshakes;     /**< times streaming was reached */
    uint32_t scans;          /**< B0 telegrams decoded into scans */
    uint32_t format_errors;  /**< B0 telegrams refused by lloc_sick_decode_b0 while streaming */
} lloc_sick_session_stats_t;

/** The last failure (kept until the next one; failures counts them). */
typedef struct {
    uint8_t step;            /**< LLOC_SICK_STEP_* where it happened */
    uint8_t cause;           /**< LLOC_SICK_CAUSE_* of the last attempt */
    uint8_t detail;          /**< A0 result / BB data[0] for BAD_REPLY, else 0 */
    uint8_t tries;           /**< attempts made */
    uint32_t baud;           /**< UART rate at the time */
} lloc_sick_failure_t;

/** The session's scan type (compile time): LLOC_CFG_SICK_SCAN_FX 1 decodes streamed scans with
 * lloc_sick_decode_b0_fx into the fixed-point lloc_fx_scan_t (no floating point: the fixed-point
 * firmware), 0 (default) with lloc_sick_decode_b0 into lloc_scan_t. Follows LLOC_CFG_FIXED (the
 * app's core) when that is defined, so the app keeps one scan buffer of its core's type. */
#ifndef LLOC_CFG_SICK_SCAN_FX
#if defined(LLOC_CFG_FIXED)
#define LLOC_CFG_SICK_SCAN_FX LLOC_CFG_FIXED
#else
#define LLOC_CFG_SICK_SCAN_FX 0
#endif
#endif
#if LLOC_CFG_SICK_SCAN_FX
typedef lloc_fx_scan_t lloc_sick_scan_buf_t;
#else
typedef lloc_scan_t lloc_sick_scan_buf_t;
#endif

#define LLOC_SICK_ACT_NONE     0u
#define LLOC_SICK_ACT_SEND     1u  /**< write tx[0..tx_len) to the UART */
#define LLOC_SICK_ACT_SET_BAUD 2u  /**< switch the UART to baud (and lloc_sick_parser_flush) */
#define LLOC_SICK_ACT_SCAN     3u  /**< *scan holds a new scan (and *b0 its telegram details) */

/** One thing for the caller to do. Pointers refer to session-owned or caller-registered memory. */
typedef struct {
    uint8_t kind;                     /**< LLOC_SICK_ACT_* */
    const uint8_t *tx;
    size_t tx_len;
    uint32_t baud;
    const lloc_sick_scan_buf_t *scan;
    const lloc_sick_b0_info_t *b0;
} lloc_sick_action_t;

typedef struct {
    /* the state the step reads most comes first: small offsets, short instructions on Thumb-2 */
    uint8_t step;            /**< LLOC_SICK_STEP_* */
    uint8_t tries;           /**< attempts of the current step so far */
    uint8_t probe;           /**< status step: 0 probing power_up_baud, 1 probing cfg.baud */
    bool send_pending;       /**< the step's request is due (at/after not_before_us) */
    bool awaiting;           /**< a request is out, deadline_us runs */
    uint32_t uart_baud;      /**< the rate the caller was last told (0 = not yet) */
    uint32_t not_before_us;
    uint32_t deadline_us;
    uint32_t last_rx_us;     /**< last telegram while streaming */
    lloc_sick_scan_buf_t *scan; /**< caller-owned output buffer for streamed scans */
    lloc_sick_session_cfg_t cfg;
    uint8_t tx[16];
    size_t tx_len;
    lloc_sick_b0_info_t b0;
    lloc_sick_failure_t failure;
    lloc_sick_session_stats_t stats;
} lloc_sick_session_t;

/** 38400 baud, 180 deg / 0.5 deg, 8 m mode, sicktoolbox timeouts, 3 tries. */
void lloc_sick_session_cfg_default(lloc_sick_session_cfg_t *cfg);

/** LLOC_OK or LLOC_ERR_RANGE with *bad_field (if non-NULL) naming the field ("sick.baud"). */
LLOC_MUST_CHECK lloc_status_t lloc_sick_session_cfg_validate(const lloc_sick_session_cfg_t *cfg,
                                                             const char **bad_field);

/**
 * Start (not yet talking). scan_buf receives the streamed scans (lloc_scan_t, or lloc_fx_scan_t
 * with LLOC_CFG_SICK_SCAN_FX 1). The config is copied.
 * @return LLOC_OK, LLOC_ERR_ARG (NULL), or the validation error (session unusable).
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_session_init(lloc_sick_session_t *s, const lloc_sick_session_cfg_t *cfg,
                                                     lloc_sick_scan_buf_t *scan_buf);

/**
 * Advance the session: with ev = a parser event (or NULL for a plain tick at now_us). Never
 * blocks. At most one action per call; call again with NULL while an action comes back.
 * The first call asks to set the UART to power_up_baud. A baud change is requested only after
 * the A0 reply to the baud command (which comes at the old rate). When the status step fails
 * at power_up_baud, the configured baud is probed next (the LMS keeps its rate over a host
 * restart). After a failure the session waits restart_delay_us and starts over; while
 * streaming, no telegram for stream_timeout_us counts as a timeout and restarts the handshake.
 * @return LLOC_OK; on the call where a step ran out of tries or the stream was lost (see
 *   lloc_sick_session_failure): LLOC_ERR_TIMEOUT (cause TIMEOUT) or LLOC_ERR_IO (cause NAK or
 *   BAD_REPLY); LLOC_ERR_FORMAT when a streamed B0
 *   was refused (counted); LLOC_ERR_ARG for NULL s/act.
 */
LLOC_MUST_CHECK lloc_status_t lloc_sick_session_step(lloc_sick_session_t *s, uint32_t now_us,
                                                     const lloc_sick_event_t *ev, lloc_sick_action_t *act);

/** The last failure (step IDLE / cause NONE if none yet). */
const lloc_sick_failure_t *lloc_sick_session_failure(const lloc_sick_session_t *s);

/** Constant names for logs: "status", "timeout", ... Never NULL. */
const char *lloc_sick_step_str(uint8_t step);
const char *lloc_sick_cause_str(uint8_t cause);
const char *lloc_sick_code_str(uint8_t code);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_SICK_LMS2XX_H */
