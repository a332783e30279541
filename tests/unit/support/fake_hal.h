/* A fake HAL (lineloc/hal.h) for the application tests: settable time and encoders, RAM UART
 * rings (inject what the firmware reads, take what it wrote), CAN queues, RAM flash banks with NOR
 * semantics, fault switches. One instance, lloc_fake_hal (test support may hold globals; only
 * test_app links these symbols in). */
#ifndef LLOC_FAKE_HAL_H
#define LLOC_FAKE_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/hal.h"

#define LLOC_FAKE_HAL_RING   (1u << 17)  /* bytes per UART direction */
#define LLOC_FAKE_HAL_CAN    512u        /* frames per CAN direction */
#define LLOC_FAKE_HAL_BANK   4096u       /* bytes per flash bank */
#define LLOC_FAKE_HAL_MAP_BANK 32768u    /* bytes per map bank */

typedef struct {
    uint8_t buf[LLOC_FAKE_HAL_RING];
    size_t head;
    size_t len;
} lloc_fake_ring_t;

typedef struct {
    uint64_t time_us;
    uint32_t enc_left, enc_right;
    uint8_t enc_bits;                         /* 32 by default */
    lloc_fake_ring_t rx[LLOC_HAL_UART_COUNT]; /* towards the firmware */
    lloc_fake_ring_t tx[LLOC_HAL_UART_COUNT]; /* written by the firmware */
    size_t tx_accept[LLOC_HAL_UART_COUNT];    /* bytes a write call takes at most (default: all) */
    uint32_t baud[LLOC_HAL_UART_COUNT];       /* last rate set (0: never) */
    uint32_t baud_sets[LLOC_HAL_UART_COUNT];
    bool refuse_baud;
    uint64_t uart_reads[LLOC_HAL_UART_COUNT]; /* read calls */
    size_t max_read[LLOC_HAL_UART_COUNT];     /* largest byte count one poll's reads returned... per call */
    uint32_t rx_dropped[LLOC_HAL_UART_COUNT]; /* what lloc_hal_uart_rx_dropped reports */
    bool uart_down[LLOC_HAL_UART_COUNT];      /* lloc_hal_uart_state LLOC_ERR_IO: reads 0, writes 0 */
    uint32_t uart_errors[LLOC_HAL_UART_COUNT];/* what lloc_hal_uart_errors reports */
    lloc_hal_can_frame_t can_rx[LLOC_FAKE_HAL_CAN];
    size_t can_rx_head, can_rx_len;
    lloc_hal_can_frame_t can_tx[LLOC_FAKE_HAL_CAN];
    size_t can_tx_len;                        /* frames sent (the log stops at capacity) */
    bool can_refuse;                          /* send returns LLOC_ERR_FULL */
    uint16_t can_filter[LLOC_HAL_CAN_FILTER_MAX]; /* the last lloc_hal_can_set_filter list (recorded, */
    size_t can_filter_n;                      /* not applied: the app's handling of any id stays testable) */
    uint32_t can_filter_sets;
    uint8_t flash[2][LLOC_FAKE_HAL_BANK];
    uint32_t bank_size;
    bool flash_fail;                          /* erase/write/read return LLOC_ERR_IO */
    _Alignas(8) uint8_t map_flash[2][LLOC_FAKE_HAL_MAP_BANK]; /* the map banks (erased at reset) */
    bool map_fail;                            /* map erase/write return LLOC_ERR_IO */
    uint32_t map_erases;
    bool led;
    uint32_t led_changes;
    uint32_t kicks;
} lloc_fake_hal_t;

extern lloc_fake_hal_t lloc_fake_hal;

/* Everything empty, time 0, encoders 0, 32-bit counters, flash erased (0xFF), bank 4096 bytes. */
void lloc_fake_hal_reset(void);
/* Bytes the firmware will read on u (false when the ring is full: nothing queued). */
bool lloc_fake_hal_inject(lloc_hal_uart_t u, const uint8_t *p, size_t n);
/* Take up to cap bytes the firmware wrote on u. */
size_t lloc_fake_hal_take(lloc_hal_uart_t u, uint8_t *dst, size_t cap);
/* Bytes waiting for the firmware on u. */
size_t lloc_fake_hal_pending(lloc_hal_uart_t u);
/* A frame the firmware will receive (false when full). */
bool lloc_fake_hal_can_inject(const lloc_hal_can_frame_t *f);
/* Frames waiting for the firmware. */
size_t lloc_fake_hal_can_pending(void);

#endif
