/**
 * @file app_state.h
 * The members of lloc_app_t (included by app.h). Internal to firmware/app and its tests: a port
 * allocates the struct (static storage: 24 kB in the float build at 362 beams with a 2 kB ring,
 * 36 kB at the host defaults; docs/app.md, "Memory") and passes its address;
 * it does not read or write members. Read-only views for a port: lloc_app_flags(),
 * lloc_app_stats() in app.h.
 */
#ifndef LINELOC_APP_STATE_H
#define LINELOC_APP_STATE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/can_msgs.h"
#include "lineloc/config.h"
#include "lineloc/config_store.h"
#include "lineloc/hostlink.h"
#include "lineloc/localizer.h"
#include "lineloc/map_store.h"
#include "lineloc/sick_lms2xx.h"

/** The core the app runs (docs/app.md, "The core: float or fixed point"): 0 the float (or double)
 * localizer lloc_localizer_t, 1 the fixed-point one lloc_localizer_fx_t (localizer_fx.h; no
 * relocalization). The app holds one of the two, never both; app_core.h is the one interface. */
#ifndef LLOC_CFG_FIXED
#define LLOC_CFG_FIXED 0
#endif
#if LLOC_CFG_FIXED
#include "lineloc/localizer_fx.h"
#endif

/** The one scan buffer's type: the core's (lloc_fx_scan_t in the fixed build, lloc_scan_t in the
 * float one), which the SICK session decodes into directly (LLOC_CFG_SICK_SCAN_FX follows
 * LLOC_CFG_FIXED: sick_lms2xx.h). */
_Static_assert(LLOC_CFG_SICK_SCAN_FX == LLOC_CFG_FIXED,
               "the SICK session must decode into the core's scan type (define LLOC_CFG_FIXED for every file)");
typedef lloc_sick_scan_buf_t lloc_app_scan_t;

#ifdef __cplusplus
extern "C" {
#endif

/** The largest encoded hostlink frame (COBS + delimiter) of a payload of p bytes. */
#define LLOC_APP_HL_FRAME_MAX(p) \
    (LLOC_COBS_MAX_ENCODED(LLOC_HOSTLINK_HEADER_SIZE + (p) + LLOC_HOSTLINK_CRC_SIZE) + 1u)
#define LLOC_APP_MIN(a, b) ((a) < (b) ? (a) : (b))
/** STATUS messages of one report (app_hostlink.c asserts that its counters fit in this many). */
#define LLOC_APP_HL_STATUS_FRAMES 2u

/**
 * The most one cycle's telemetry can be (docs/app.md, "Hostlink", sizing): every SCAN chunk full,
 * HEADING, TICKS, POSE, INTEG, SEGMENTS and PAIRS at the localizer's capacities, an UPDATE per
 * pair and the heading, and a STATUS report (once per second). 6,527 B at the default capacities,
 * 5,728 B with the stm32f4 port's, 3,963 B with the stm32f1 port's (docs/app.md, "Ring sizing").
 */
#define LLOC_APP_HL_CYCLE_MAX_BYTES                                                                        \
    ((LLOC_CFG_MAX_BEAMS + LLOC_HL_SCAN_MAX_BEAMS - 1u) / LLOC_HL_SCAN_MAX_BEAMS *                          \
         LLOC_APP_HL_FRAME_MAX(LLOC_HL_SCAN_HDR_SIZE + LLOC_HL_SCAN_MAX_BEAMS * LLOC_HL_SCAN_ELEM_SIZE) +    \
     LLOC_APP_HL_FRAME_MAX(LLOC_HL_HEADING_SIZE) + LLOC_APP_HL_FRAME_MAX(LLOC_HL_TICKS_SIZE) +               \
     LLOC_APP_HL_FRAME_MAX(LLOC_HL_POSE_SIZE) + LLOC_APP_HL_FRAME_MAX(LLOC_HL_INTEG_SIZE) +                   \
     LLOC_APP_HL_FRAME_MAX(LLOC_HL_SEGMENTS_HDR_SIZE +                                                       \
                           LLOC_APP_MIN(LLOC_LOC_MAX_SEGMENTS, LLOC_HL_SEGMENTS_MAX) * LLOC_HL_SEGMENT_SIZE) + \
     LLOC_APP_HL_FRAME_MAX(LLOC_HL_PAIRS_HDR_SIZE +                                                          \
                           LLOC_APP_MIN(LLOC_LOC_MAX_PAIRS, LLOC_HL_PAIRS_MAX) * LLOC_HL_PAIR_SIZE) +       \
     LLOC_LOC_MAX_UPDATES * LLOC_APP_HL_FRAME_MAX(LLOC_HL_UPDATE_SIZE) +                                     \
     LLOC_APP_HL_STATUS_FRAMES *                                                                             \
         LLOC_APP_HL_FRAME_MAX(LLOC_HL_STATUS_HDR_SIZE + LLOC_HL_STATUS_MAX * LLOC_HL_STATUS_ELEM_SIZE))

/** Bytes of hostlink output the app can hold when the HAL's UART queue is full (whole frames
 * only: a frame that does not fit is dropped and counted, never sent in part). Default: one
 * cycle's telemetry at its largest, so a cycle's burst is never cut while the link keeps up on
 * average (docs/app.md, "Hostlink"). A port may set less (at least one largest frame) and
 * accept counted drops in the heaviest cycles. */
#ifndef LLOC_CFG_APP_HOST_TX_RING
#define LLOC_CFG_APP_HOST_TX_RING LLOC_APP_HL_CYCLE_MAX_BYTES
#endif
/** Bytes of one UART read of the app (LRF and hostlink share the buffer). */
#ifndef LLOC_CFG_APP_RX_CHUNK
#define LLOC_CFG_APP_RX_CHUNK 256u
#endif
_Static_assert(LLOC_CFG_APP_HOST_TX_RING >= LLOC_HOSTLINK_MAX_ENCODED, "host tx ring holds one frame");
_Static_assert(LLOC_CFG_APP_HOST_TX_RING + LLOC_HOSTLINK_MAX_FRAME / 254u <= 0xFFFFu, "ring indices are 16 bit");

/** Counters of the application (they only grow, wrap at 2^32). Sent in STATUS as
 * LLOC_HL_CNT_APP_BASE + 1 + (index of the field); docs/app.md lists them. */
typedef struct {
    uint32_t cycles;              /**< localizer cycles run */
    uint32_t overruns;            /**< cycles that ran more than one cycle late */
    uint32_t cycles_skipped;      /**< grid points dropped by those overruns (no catch-up) */
    uint32_t loc_errors;          /**< lloc_loc_step returned an error */
    uint32_t scans_received;      /**< complete scans from the LRF session */
    uint32_t scans_used;          /**< scans handed to the localizer */
    uint32_t scans_superseded;    /**< scans replaced by a newer one before a cycle took them */
    uint32_t lrf_failures;        /**< session step failures / stream losses (LLOC_ERR_TIMEOUT, _IO) */
    uint32_t lrf_tx_dropped;      /**< request bytes the LRF UART did not take */
    uint32_t lrf_baud_errors;     /**< lloc_hal_uart_set_baud refused a rate */
    uint32_t lrf_drain_limited;   /**< polls that stopped at the LRF read bound */
    uint32_t headings_received;   /**< headings the CAN receiver accepted */
    uint32_t headings_used;       /**< headings handed to the localizer */
    uint32_t headings_superseded; /**< headings replaced by a newer one before a cycle took them */
    uint32_t can_rx_frames;       /**< CAN frames taken from the HAL */
    uint32_t can_rx_ignored;      /**< frames with an id this node does not consume */
    uint32_t can_tx_frames;       /**< frames the HAL queued */
    uint32_t can_tx_failed;       /**< frames the HAL refused (full, bus-off) */
    uint32_t can_pose_refused;    /**< poses the CAN encoder refused (non-finite, out of range) */
    uint32_t can_drain_limited;   /**< polls that stopped at the CAN frame bound */
    uint32_t can_param_requests;  /**< ParamRequest frames answered */
    uint32_t can_param_refused;   /**< ... of which with a result other than LLOC_OK */
    uint32_t hl_param_requests;   /**< hostlink PARAM_REQ answered */
    uint32_t hl_param_refused;    /**< ... of which with a result other than LLOC_OK */
    uint32_t hl_rx_ignored;       /**< valid hostlink frames of a type the robot does not take */
    uint32_t hl_drain_limited;    /**< polls that stopped at the hostlink read bound */
    uint32_t hl_tx_frames;        /**< frames queued for the hostlink */
    uint32_t hl_tx_dropped;       /**< frames dropped whole: no room (their seq is skipped, the host sees a gap) */
    uint32_t segments_truncated;  /**< segments not sent (over LLOC_HL_SEGMENTS_MAX in a cycle) */
    uint32_t config_saves;        /**< successful saves */
    uint32_t config_save_errors;  /**< failed saves */
    uint32_t params_changed;      /**< successful SET / RESET from any source */
    uint32_t hl_cmd_requests;     /**< hostlink CMD answered */
    uint32_t hl_cmd_refused;      /**< ... of which with a result other than LLOC_OK */
    uint32_t can_cmd_requests;    /**< SetPose / SetPoseSigma / Relocalize frames answered */
    uint32_t can_cmd_refused;     /**< ... of which with a result other than LLOC_OK (or not answered: DLC) */
    uint32_t map_requests;        /**< hostlink MAP_REQ answered (issue 14) */
    uint32_t map_refused;         /**< ... of which with a result other than LLOC_OK */
    uint32_t map_commits;         /**< uploads stored (committed) */
} lloc_app_stats_t;

/** The room lloc_hostlink_tx_msg asks for a frame is its worst-case COBS length, up to
 * LLOC_HOSTLINK_MAX_FRAME / 254 bytes more than its real one: the queue has that much more than
 * LLOC_CFG_APP_HOST_TX_RING, so every frame that fits the ring's free bytes is taken. */
#define LLOC_APP_HL_QUEUE_SLACK (LLOC_HOSTLINK_MAX_FRAME / 254u)

/** The hostlink's output queue: whole frames are packed and COBS-encoded straight into its free
 * tail (no separate frame buffer), the HAL takes bytes from head. It is linear, not a ring: when
 * a frame does not fit the tail, the held bytes move to the front (app_hl_tx.c). */
typedef struct {
    uint8_t buf[LLOC_CFG_APP_HOST_TX_RING + LLOC_APP_HL_QUEUE_SLACK];
    uint16_t head;  /**< index of the oldest byte */
    uint16_t len;   /**< bytes held: buf[head .. head + len) */
} lloc_app_ring_t;

#if LLOC_CFG_FIXED
/** Where the fixed build's hl_msg starts in lloc_localizer_fx_t: past the cycle's pairs and update
 * records (lloc_loc_fx_records_t, which the telemetry reads through the diag while it builds
 * messages), aligned for the message. lloc_loc_fx_step overwrites it (the extraction), so a message
 * is built or unpacked and then sent or answered within one call (app_hl_tx.c, app_hostlink.c,
 * app_map.c), never kept across a cycle: docs/app.md, "Memory". */
#define LLOC_APP_HL_MSG_AT                                                                                \
    ((offsetof(lloc_localizer_fx_t, work) + sizeof(lloc_loc_fx_records_t) + _Alignof(lloc_hl_msg_t) - 1u) / \
     _Alignof(lloc_hl_msg_t) * _Alignof(lloc_hl_msg_t))
#endif

typedef struct {
    /* ---- state ---- */
    bool inited;
    bool started;
    uint8_t map_src;                   /**< LLOC_HL_MAP_SRC_* of the map given to the localizer (app_map.c) */
    uint32_t flags;                    /**< LLOC_APP_F_* */
    lloc_app_stats_t stats;            /**< near the start: its many increments take short offsets (Thumb-2) */

    /* ---- configuration ---- */
    lloc_config_t cfg;                 /**< the active configuration (what GET/SET/SAVE see) */
    lloc_cfg_flash_t flash;            /**< the HAL flash as config_store's interface */
    lloc_cfg_store_t store;
    lloc_cfg_load_info_t load_info;    /**< what lloc_app_init found */

    /* ---- the map kept in flash (map_store.h; app_map.c) ---- */
#if LLOC_CFG_MAP_STORE
    lloc_map_flash_t map_flash;        /**< the HAL's map banks as map_store's interface */
    lloc_map_store_t map_store;
    bool map_store_ok;                 /**< init succeeded (the port has map banks) */
#endif

    /* ---- scheduling ---- */
    uint64_t next_cycle_us;            /**< grid time of the next cycle (the grid's period: loc.cfg.app.cycle_us) */
    uint64_t last_status_us;           /**< cycle time of the last STATUS */
    bool status_sent;
    uint64_t last_heading_fused_us;    /**< cycle time of the last fused heading */
    bool heading_fused_ever;

    lloc_loc_input_t in;               /**< the last cycle's input (the fixed build: its scan is NULL,
                                            the core file converts the rest) */

    /* ---- LRF ---- */
    lloc_sick_session_t sick;
    bool scan_next_valid;
    uint16_t scan_id;                  /**< of the next SCAN message */

    /* ---- CAN ---- */
    lloc_can_heading_cfg_t heading_cfg;
    lloc_can_heading_rx_t heading_rx;
    bool heading_next_valid;           /**< newest accepted heading since the last cycle */
    uint64_t heading_next_t_us;        /**< its stamp: arrival - SampleAge */
    lloc_real_t heading_next_rad;
    lloc_real_t heading_next_var_rad2;
    uint8_t heading_next_counter;
    uint8_t heading_used_counter;
    lloc_can_tx_t can_tx;
    uint32_t can_pose_countdown;       /**< cycles until the next pose frame */
    uint8_t can_sigma_seq;             /**< CmdSeq of the staged LocalizerSetPoseSigma, 0xFF: none */
    lloc_real_t can_sigma_xy_m;        /**< the staged sigmas, for the SetPose with that CmdSeq */
    lloc_real_t can_sigma_theta_rad;

    /* ---- hostlink ---- */
    lloc_hostlink_tx_t hl_tx;

    /* ---- the buffers: the LRF's and the hostlink receiver's (layout only: after the small
     * state of every module, so that most of it stays within Thumb-2's 4,095 B load/store reach
     * from the struct's address; the localizer follows, it is the largest) ---- */
    lloc_sick_parser_t sick_parser;
    lloc_app_scan_t scan_next;         /**< the one scan buffer: the session decodes into it (a telegram
                                            is checked whole before a byte is written), it is the newest
                                            complete scan since the last cycle and that cycle's input */
    uint8_t rx_chunk[LLOC_CFG_APP_RX_CHUNK]; /**< UART reads go through this */
    lloc_hostlink_rx_t hl_rx;
#if !LLOC_CFG_FIXED
    lloc_hl_msg_t hl_msg;              /**< message being built (the union is large: not on the stack);
                                            the fixed build keeps it in the localizer's scratch (below) */
#endif

    /* ---- localizer (app_core_float.c / app_core_fx.c read and write these) ----
     * Last but the ring (layout only): 7 kB, and before the LRF, CAN and hostlink state it put
     * all of theirs beyond the 4,095 B that a Thumb-2 load or store reaches. */
#if LLOC_CFG_FIXED
    /* hl_msg ("hostlink" above) lies in the fixed localizer's scratch, past the cycle's records:
     * the extractor's scratch is meaningless between two steps, and a message lives only from its
     * build (or its unpack) to its send within one call, never across a step (LLOC_APP_HL_MSG_AT) */
    union {
        lloc_localizer_fx_t loc;
        struct {
            uint8_t hl_msg_at[LLOC_APP_HL_MSG_AT];
            lloc_hl_msg_t hl_msg;              /**< message being built or read (see "hostlink") */
        };
    };
    lloc_loc_fx_diag_t diag;
    lloc_config_t run_cfg;             /**< the configuration the core runs (cfg with the restart-only
                                            fields of the start), in the float build loc.cfg */
#else
    lloc_localizer_t loc;
    lloc_loc_diag_t diag;
#endif
    lloc_app_ring_t hl_ring;           /**< frames are encoded straight into it */
} lloc_app_t;

#if LLOC_CFG_FIXED
/* hl_msg inside the extractor's scratch and after the records, so it overlaps neither the diag's
 * pairs and updates nor any other member of the localizer */
_Static_assert(offsetof(lloc_app_t, hl_msg) - offsetof(lloc_app_t, loc) >=
                   offsetof(lloc_localizer_fx_t, work) + sizeof(lloc_loc_fx_records_t),
               "hl_msg after the cycle's records");
_Static_assert(offsetof(lloc_app_t, hl_msg) - offsetof(lloc_app_t, loc) + sizeof(lloc_hl_msg_t) <=
                   offsetof(lloc_localizer_fx_t, work) + sizeof(((lloc_localizer_fx_t *)0)->work),
               "hl_msg inside the extractor's scratch (LLOC_CFG_MAX_BEAMS too small for the overlay)");
#endif

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_APP_STATE_H */
