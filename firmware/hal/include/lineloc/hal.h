/**
 * @file hal.h
 * The hardware interface the firmware application talks to: time, two UARTs, CAN, the wheel
 * encoder counters, the config flash, the map flash, a status LED and the watchdog.
 *
 * Flat functions, implemented once per target under firmware/ports/<port>/ and selected at link
 * time (the posix SIL port, stm32f4, stm32f1). No function blocks: reads return what is already
 * buffered, writes queue what fits and say how much. Every function is called from the main loop
 * only (never from an interrupt); a port's ISRs/DMA fill the buffers behind these calls.
 *
 * Argument checks live here in the contract, not in each caller: a port returns LLOC_ERR_ARG for
 * an unknown port id or a NULL pointer and never dereferences it.
 */
#ifndef LINELOC_HAL_H
#define LINELOC_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- time --------------------------------------------------------------------------------- */

/**
 * Microseconds since start, monotonic, 64 bit (never wraps in practice). On targets from a
 * hardware timer; in the SIL port the plant's clock (lockstep) or CLOCK_MONOTONIC.
 */
uint64_t lloc_hal_time_us(void);

/* ---- UARTs -------------------------------------------------------------------------------- */

typedef enum {
    LLOC_HAL_UART_LRF = 0,  /**< the laser range finder (RS-232/RS-422, 9600..500000 baud) */
    LLOC_HAL_UART_HOST = 1, /**< the hostlink to a PC */
    LLOC_HAL_UART_COUNT
} lloc_hal_uart_t;

/** Reconfigure the line rate (8N1). LLOC_ERR_ARG for a rate the port cannot make. */
LLOC_MUST_CHECK lloc_status_t lloc_hal_uart_set_baud(lloc_hal_uart_t u, uint32_t baud);

/** Copy up to cap received bytes into dst; returns how many (0 when none). Never blocks. */
size_t lloc_hal_uart_read(lloc_hal_uart_t u, uint8_t *dst, size_t cap);

/**
 * Queue up to n bytes for sending; returns how many were taken (the rest did not fit and is the
 * caller's to count as dropped). Never blocks.
 */
size_t lloc_hal_uart_write(lloc_hal_uart_t u, const uint8_t *src, size_t n);

/** Bytes lost in reception since start (receive overrun / ring full), for the status counters. */
uint32_t lloc_hal_uart_rx_dropped(lloc_hal_uart_t u);

/**
 * The state of the line: LLOC_OK, or LLOC_ERR_IO while the device behind it has failed or is
 * gone (posix: EIO, EPIPE, hang-up, a USB adapter unplugged) and the port reopens it by itself
 * with backoff (docs/reliability.md). While down, reads return 0 and writes take nothing; the
 * app marks the link down and starts the link's protocol over when it is back. An on-chip
 * UART is never down. LLOC_ERR_ARG for an unknown port.
 */
lloc_status_t lloc_hal_uart_state(lloc_hal_uart_t u);

/** Line errors since start: device failures (posix; each one takes the line down), framing and
 * noise errors (on-chip UARTs that count them; overruns are in rx_dropped). */
uint32_t lloc_hal_uart_errors(lloc_hal_uart_t u);

/* ---- CAN (classic, 11- or 29-bit ids) ------------------------------------------------------ */

#define LLOC_HAL_CAN_EFF 0x80000000u /**< set in id for a 29-bit (extended) identifier */

typedef struct {
    uint32_t id;     /**< 11-bit id, or 29-bit id | LLOC_HAL_CAN_EFF */
    uint8_t dlc;     /**< 0..8 */
    uint8_t data[8];
} lloc_hal_can_frame_t;

#define LLOC_HAL_CAN_STD_MAX 0x7FFu      /**< largest 11-bit identifier */
#define LLOC_HAL_CAN_EXT_MAX 0x1FFFFFFFu  /**< largest 29-bit identifier */

/** The contract's check of a frame to send (the one wrapper every port calls first):
 *  non-NULL, dlc <= 8, the id within its 11 or 29 bits. */
static inline bool lloc_hal_can_frame_ok(const lloc_hal_can_frame_t *f)
{
    if (f == NULL || f->dlc > 8u) {
        return false;
    }
    const bool ext = (f->id & LLOC_HAL_CAN_EFF) != 0u;
    const uint32_t id = f->id & ~LLOC_HAL_CAN_EFF;
    return id <= (ext ? LLOC_HAL_CAN_EXT_MAX : LLOC_HAL_CAN_STD_MAX);
}

/** Most identifiers lloc_hal_can_set_filter takes (the bxCAN ports: two filter banks of four
 * 16-bit identifiers in list mode). */
#define LLOC_HAL_CAN_FILTER_MAX 8u

/** The arguments lloc_hal_can_set_filter takes (each port checks them with this): ids non-NULL
 *  when n > 0, n <= LLOC_HAL_CAN_FILTER_MAX, each id within 11 bits. */
static inline bool lloc_hal_can_filter_ok(const uint16_t *ids, size_t n)
{
    if ((ids == NULL && n > 0u) || n > LLOC_HAL_CAN_FILTER_MAX) {
        return false;
    }
    for (size_t i = 0u; i < n; i++) {
        if (ids[i] > LLOC_HAL_CAN_STD_MAX) {
            return false;
        }
    }
    return true;
}

/**
 * Receive only data frames with these 11-bit identifiers from now on (the bxCAN ports filter in
 * hardware, the posix port in software); every other frame, remote and 29-bit ones included, is
 * dropped before lloc_hal_can_recv. Until the first call nothing is received. The ids are the
 * caller's (the app's: the frames it consumes, firmware/app/src/app_can.c), so a port knows no
 * frame of the CAN database. n = 0 receives nothing. Replaces the previous list.
 * @return LLOC_OK; LLOC_ERR_ARG for ids NULL with n > 0, n > LLOC_HAL_CAN_FILTER_MAX or an id
 *         above LLOC_HAL_CAN_STD_MAX (the filter is unchanged); LLOC_ERR_IO when the port has no
 *         working controller (the bus stays closed; lloc_hal_can_send says so too).
 */
lloc_status_t lloc_hal_can_set_filter(const uint16_t *ids, size_t n);

/** Take the oldest received frame into *f; false when none is waiting. Never blocks. */
bool lloc_hal_can_recv(lloc_hal_can_frame_t *f);

/**
 * Queue a frame for sending. LLOC_ERR_FULL when no mailbox/queue slot is free (the frame is not
 * sent; the caller counts it), LLOC_ERR_ARG for dlc > 8 or an id out of range, LLOC_ERR_IO when
 * the controller is bus-off or the bus is not open.
 */
LLOC_MUST_CHECK lloc_status_t lloc_hal_can_send(const lloc_hal_can_frame_t *f);

/* ---- wheel encoders ----------------------------------------------------------------------- */

/**
 * The raw counter values of the left and right wheel (free-running, wrapping at 2^bits).
 * The odometry takes the wrap-safe difference with lloc_hal_encoder_bits().
 */
void lloc_hal_encoders_read(uint32_t *left, uint32_t *right);

/** Counter width in bits: 16 or 32. */
uint8_t lloc_hal_encoder_bits(void);

/* ---- config flash: two banks for config_store ---------------------------------------------- */

/** Size of one bank in bytes (>= lloc_cfg_store_body_len() + its header). */
uint32_t lloc_hal_flash_bank_size(void);

/** Same contracts as config_store's lloc_flash_*_fn (ctx-free). */
LLOC_MUST_CHECK lloc_status_t lloc_hal_flash_erase(uint8_t bank);
LLOC_MUST_CHECK lloc_status_t lloc_hal_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n);
LLOC_MUST_CHECK lloc_status_t lloc_hal_flash_read(uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n);

/* ---- map flash: two banks for map_store (ports with LLOC_CFG_MAP_STORE 1) ------------------- */

/** Size of one map bank in bytes (a multiple of 8; docs/targets.md gives each port's). */
uint32_t lloc_hal_map_flash_bank_size(void);

/** Where bank 0 or 1 is mapped for reading (the lines are used in place), NULL for another bank. */
const uint8_t *lloc_hal_map_flash_base(uint8_t bank);

/** Erase at least bytes [0, n) of the bank (whole sectors) to 0xFF. May take seconds on a
 * target (STM32F4: 1-2 s per 128 KiB sector, the CPU stalls); the port keeps the watchdog fed. */
LLOC_MUST_CHECK lloc_status_t lloc_hal_map_flash_erase(uint8_t bank, uint32_t n);

/** Program n bytes at offset of an erased region (NOR: bits only go 1 -> 0; a write that would
 * set one is refused with nothing changed), verified by reading back (LLOC_ERR_IO). */
LLOC_MUST_CHECK lloc_status_t lloc_hal_map_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n);

/* ---- status LED and watchdog -------------------------------------------------------------- */

void lloc_hal_led_set(bool on);

/** Restart the watchdog's countdown; the main loop calls it once per pass. */
void lloc_hal_watchdog_kick(void);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_HAL_H */
