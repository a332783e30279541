/* The fake HAL (see fake_hal.h). */
#include "fake_hal.h"

#include <string.h>

lloc_fake_hal_t lloc_fake_hal;

void lloc_fake_hal_reset(void)
{
    memset(&lloc_fake_hal, 0, sizeof lloc_fake_hal);
    lloc_fake_hal.enc_bits = 32u;
    for (unsigned u = 0; u < LLOC_HAL_UART_COUNT; ++u) {
        lloc_fake_hal.tx_accept[u] = (size_t)-1;
    }
    memset(lloc_fake_hal.flash, 0xFF, sizeof lloc_fake_hal.flash);
    lloc_fake_hal.bank_size = LLOC_FAKE_HAL_BANK;
    memset(lloc_fake_hal.map_flash, 0xFF, sizeof lloc_fake_hal.map_flash);
}

static void prv_put(lloc_fake_ring_t *r, const uint8_t *p, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        r->buf[(r->head + r->len) % LLOC_FAKE_HAL_RING] = p[i];
        r->len++;
    }
}

static size_t prv_get(lloc_fake_ring_t *r, uint8_t *dst, size_t cap)
{
    size_t n = 0;
    while (n < cap && r->len > 0) {
        dst[n++] = r->buf[r->head];
        r->head = (r->head + 1u) % LLOC_FAKE_HAL_RING;
        r->len--;
    }
    return n;
}

bool lloc_fake_hal_inject(lloc_hal_uart_t u, const uint8_t *p, size_t n)
{
    if ((unsigned)u >= LLOC_HAL_UART_COUNT || LLOC_FAKE_HAL_RING - lloc_fake_hal.rx[u].len < n) {
        return false;
    }
    prv_put(&lloc_fake_hal.rx[u], p, n);
    return true;
}

size_t lloc_fake_hal_take(lloc_hal_uart_t u, uint8_t *dst, size_t cap)
{
    return (unsigned)u < LLOC_HAL_UART_COUNT ? prv_get(&lloc_fake_hal.tx[u], dst, cap) : 0u;
}

size_t lloc_fake_hal_pending(lloc_hal_uart_t u)
{
    return (unsigned)u < LLOC_HAL_UART_COUNT ? lloc_fake_hal.rx[u].len : 0u;
}

bool lloc_fake_hal_can_inject(const lloc_hal_can_frame_t *f)
{
    if (lloc_fake_hal.can_rx_len == LLOC_FAKE_HAL_CAN) {
        return false;
    }
    lloc_fake_hal.can_rx[(lloc_fake_hal.can_rx_head + lloc_fake_hal.can_rx_len) % LLOC_FAKE_HAL_CAN] = *f;
    lloc_fake_hal.can_rx_len++;
    return true;
}

size_t lloc_fake_hal_can_pending(void) { return lloc_fake_hal.can_rx_len; }

/* ---- the HAL ---------------------------------------------------------------------------- */

uint64_t lloc_hal_time_us(void) { return lloc_fake_hal.time_us; }

lloc_status_t lloc_hal_uart_set_baud(lloc_hal_uart_t u, uint32_t baud)
{
    if ((unsigned)u >= LLOC_HAL_UART_COUNT || lloc_fake_hal.refuse_baud || baud == 0u) {
        return LLOC_ERR_ARG;
    }
    lloc_fake_hal.baud[u] = baud;
    lloc_fake_hal.baud_sets[u]++;
    return LLOC_OK;
}

size_t lloc_hal_uart_read(lloc_hal_uart_t u, uint8_t *dst, size_t cap)
{
    if ((unsigned)u >= LLOC_HAL_UART_COUNT || dst == NULL) {
        return 0u;
    }
    lloc_fake_hal.uart_reads[u]++;
    if (lloc_fake_hal.uart_down[u]) {
        return 0u;
    }
    const size_t n = prv_get(&lloc_fake_hal.rx[u], dst, cap);
    if (n > lloc_fake_hal.max_read[u]) {
        lloc_fake_hal.max_read[u] = n;
    }
    return n;
}

size_t lloc_hal_uart_write(lloc_hal_uart_t u, const uint8_t *src, size_t n)
{
    if ((unsigned)u >= LLOC_HAL_UART_COUNT || src == NULL) {
        return 0u;
    }
    if (lloc_fake_hal.uart_down[u]) {
        return 0u;
    }
    lloc_fake_ring_t *r = &lloc_fake_hal.tx[u];
    size_t take = n < lloc_fake_hal.tx_accept[u] ? n : lloc_fake_hal.tx_accept[u];
    if (take > LLOC_FAKE_HAL_RING - r->len) {
        take = LLOC_FAKE_HAL_RING - r->len;
    }
    prv_put(r, src, take);
    return take;
}

uint32_t lloc_hal_uart_rx_dropped(lloc_hal_uart_t u)
{
    return (unsigned)u < LLOC_HAL_UART_COUNT ? lloc_fake_hal.rx_dropped[u] : 0u;
}

lloc_status_t lloc_hal_uart_state(lloc_hal_uart_t u)
{
    if ((unsigned)u >= LLOC_HAL_UART_COUNT) {
        return LLOC_ERR_ARG;
    }
    return lloc_fake_hal.uart_down[u] ? LLOC_ERR_IO : LLOC_OK;
}

uint32_t lloc_hal_uart_errors(lloc_hal_uart_t u)
{
    return (unsigned)u < LLOC_HAL_UART_COUNT ? lloc_fake_hal.uart_errors[u] : 0u;
}

lloc_status_t lloc_hal_can_set_filter(const uint16_t *ids, size_t n)
{
    if ((ids == NULL && n > 0u) || n > LLOC_HAL_CAN_FILTER_MAX) {
        return LLOC_ERR_ARG;
    }
    for (size_t i = 0; i < n; ++i) {
        if (ids[i] > LLOC_HAL_CAN_STD_MAX) {
            return LLOC_ERR_ARG;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        lloc_fake_hal.can_filter[i] = ids[i];
    }
    lloc_fake_hal.can_filter_n = n;
    lloc_fake_hal.can_filter_sets++;
    return LLOC_OK;
}

bool lloc_hal_can_recv(lloc_hal_can_frame_t *f)
{
    if (f == NULL || lloc_fake_hal.can_rx_len == 0u) {
        return false;
    }
    *f = lloc_fake_hal.can_rx[lloc_fake_hal.can_rx_head];
    lloc_fake_hal.can_rx_head = (lloc_fake_hal.can_rx_head + 1u) % LLOC_FAKE_HAL_CAN;
    lloc_fake_hal.can_rx_len--;
    return true;
}

lloc_status_t lloc_hal_can_send(const lloc_hal_can_frame_t *f)
{
    if (f == NULL || f->dlc > 8u) {
        return LLOC_ERR_ARG;
    }
    if (lloc_fake_hal.can_refuse) {
        return LLOC_ERR_FULL;
    }
    if (lloc_fake_hal.can_tx_len < LLOC_FAKE_HAL_CAN) {
        lloc_fake_hal.can_tx[lloc_fake_hal.can_tx_len++] = *f;
    }
    return LLOC_OK;
}

void lloc_hal_encoders_read(uint32_t *left, uint32_t *right)
{
    *left = lloc_fake_hal.enc_left;
    *right = lloc_fake_hal.enc_right;
}

uint8_t lloc_hal_encoder_bits(void) { return lloc_fake_hal.enc_bits; }

uint32_t lloc_hal_flash_bank_size(void) { return lloc_fake_hal.bank_size; }

lloc_status_t lloc_hal_flash_erase(uint8_t bank)
{
    if (bank > 1u || lloc_fake_hal.flash_fail) {
        return bank > 1u ? LLOC_ERR_ARG : LLOC_ERR_IO;
    }
    memset(lloc_fake_hal.flash[bank], 0xFF, sizeof lloc_fake_hal.flash[bank]);
    return LLOC_OK;
}

lloc_status_t lloc_hal_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    if (bank > 1u || src == NULL || offset > lloc_fake_hal.bank_size || n > lloc_fake_hal.bank_size - offset) {
        return LLOC_ERR_ARG;
    }
    if (lloc_fake_hal.flash_fail) {
        return LLOC_ERR_IO;
    }
    for (uint32_t i = 0; i < n; ++i) {
        lloc_fake_hal.flash[bank][offset + i] &= src[i];  /* NOR: bits only go 1 -> 0 */
    }
    return LLOC_OK;
}

lloc_status_t lloc_hal_flash_read(uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n)
{
    if (bank > 1u || dst == NULL || offset > lloc_fake_hal.bank_size || n > lloc_fake_hal.bank_size - offset) {
        return LLOC_ERR_ARG;
    }
    if (lloc_fake_hal.flash_fail) {
        return LLOC_ERR_IO;
    }
    memcpy(dst, &lloc_fake_hal.flash[bank][offset], n);
    return LLOC_OK;
}

uint32_t lloc_hal_map_flash_bank_size(void) { return LLOC_FAKE_HAL_MAP_BANK; }

const uint8_t *lloc_hal_map_flash_base(uint8_t bank) { return bank < 2u ? lloc_fake_hal.map_flash[bank] : NULL; }

lloc_status_t lloc_hal_map_flash_erase(uint8_t bank, uint32_t n)
{
    if (bank > 1u || n > LLOC_FAKE_HAL_MAP_BANK) {
        return LLOC_ERR_ARG;
    }
    if (lloc_fake_hal.map_fail) {
        return LLOC_ERR_IO;
    }
    lloc_fake_hal.map_erases++;
    memset(lloc_fake_hal.map_flash[bank], 0xFF, sizeof lloc_fake_hal.map_flash[bank]);
    return LLOC_OK;
}

lloc_status_t lloc_hal_map_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    if (bank > 1u || src == NULL || offset > LLOC_FAKE_HAL_MAP_BANK || n > LLOC_FAKE_HAL_MAP_BANK - offset) {
        return LLOC_ERR_ARG;
    }
    if (lloc_fake_hal.map_fail) {
        return LLOC_ERR_IO;
    }
    for (uint32_t i = 0; i < n; ++i) {
        lloc_fake_hal.map_flash[bank][offset + i] &= src[i];
    }
    return LLOC_OK;
}

void lloc_hal_led_set(bool on)
{
    if (on != lloc_fake_hal.led) {
        lloc_fake_hal.led_changes++;
    }
    lloc_fake_hal.led = on;
}

void lloc_hal_watchdog_kick(void) { lloc_fake_hal.kicks++; }
