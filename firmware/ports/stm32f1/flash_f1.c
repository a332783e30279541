/* stm32f1 port: the two config banks in the last two flash pages (RM0008 3.3.3: the medium-density
 * F103C8 has 1 KiB pages; PM0075 "STM32F10xxx Flash memory microcontrollers" for the sequences).
 *   bank 0 = page 62 at 0x0800F800, bank 1 = page 63 at 0x0800FC00, 1 KiB each, on the 64 KiB C8;
 *   pages 126 and 127 (0x0801F800, 0x0801FC00) on the 128 KiB CB (the same medium-density pages;
 *   port.mk gives LLOC_F1_FLASH_KIB); the linker script keeps code out of them (region CFG).
 * Erase: unlock (KEYR 0x45670123, 0xCDEF89AB), PER, AR, STRT, wait BSY (bounded), lock, then check
 * every byte reads 0xFF. Program: half-words (PG); a half-word can only be programmed when it is
 * erased (0xFFFF) -- the hardware refuses anything else with PGERR -- so a write that would change
 * a programmed half-word is refused (LLOC_ERR_IO) before it starts, unless it writes the same value
 * (skipped). That is config_store's NOR contract restricted to what this flash can do; config_store
 * writes every location once per erase (8-byte aligned writes, docs/config.md). Odd offsets or
 * lengths are LLOC_ERR_ARG. The CPU stalls during an erase (~20 ms); the watchdog allows it. */
#include "f1_port.h"

#include "lineloc/hal.h"

#ifndef LLOC_F1_FLASH_KIB
#define LLOC_F1_FLASH_KIB 64  /* the C8 */
#endif
_Static_assert(LLOC_F1_FLASH_KIB == 64 || LLOC_F1_FLASH_KIB == 128, "a medium-density F103: C8 or CB");
#define PRV_BANK_SIZE 1024u
#define PRV_BANK0 (0x08000000u + ((uint32_t)LLOC_F1_FLASH_KIB - 2u) * PRV_BANK_SIZE)
#define PRV_KEY1 0x45670123u
#define PRV_KEY2 0xCDEF89ABu
/* BSY bound: page erase max 40 ms, half-word program max 70 us (datasheet); at 72 MHz a pass of
 * the loop is > 4 cycles, so 2e6 passes are > 100 ms */
#define PRV_BUSY_LOOPS 2000000u

uint32_t lloc_hal_flash_bank_size(void) { return PRV_BANK_SIZE; }

static uint32_t prv_addr(uint8_t bank, uint32_t offset) { return PRV_BANK0 + (uint32_t)bank * PRV_BANK_SIZE + offset; }

static bool prv_range_ok(uint8_t bank, uint32_t offset, uint32_t n)
{
    return bank < 2u && offset <= PRV_BANK_SIZE && n <= PRV_BANK_SIZE - offset;
}

static bool prv_wait_idle(void)
{
    for (uint32_t i = 0u; i < PRV_BUSY_LOOPS; i++) {
        if ((FLASH_SR & FLASH_SR_BSY_Msk) == 0u) {
            return true;
        }
    }
    return false;
}

static bool prv_unlock(void)
{
    if (!prv_wait_idle()) {
        return false;
    }
    if ((FLASH_CR & FLASH_CR_LOCK_Msk) != 0u) {
        FLASH_KEYR = PRV_KEY1;
        FLASH_KEYR = PRV_KEY2;
    }
    FLASH_SR = FLASH_SR_EOP_Msk | FLASH_SR_PGERR_Msk | FLASH_SR_WRPRTERR_Msk;  /* write 1 to clear */
    return (FLASH_CR & FLASH_CR_LOCK_Msk) == 0u;
}

static void prv_lock(void) { FLASH_CR = FLASH_CR_LOCK_Msk; }

lloc_status_t lloc_hal_flash_erase(uint8_t bank)
{
    if (!prv_range_ok(bank, 0u, 0u)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_unlock()) {
        prv_lock();
        return LLOC_ERR_IO;
    }
    FLASH_CR = FLASH_CR_PER_Msk;
    FLASH_AR = prv_addr(bank, 0u);
    FLASH_CR = FLASH_CR_PER_Msk | FLASH_CR_STRT_Msk;
    const bool idle = prv_wait_idle();
    const uint32_t sr = FLASH_SR;
    prv_lock();
    if (!idle || (sr & (FLASH_SR_PGERR_Msk | FLASH_SR_WRPRTERR_Msk)) != 0u) {
        return LLOC_ERR_IO;
    }
    const volatile uint32_t *p = (const volatile uint32_t *)prv_addr(bank, 0u);
    for (uint32_t i = 0u; i < PRV_BANK_SIZE / 4u; i++) {
        if (p[i] != 0xFFFFFFFFu) {
            return LLOC_ERR_IO;
        }
    }
    return LLOC_OK;
}

lloc_status_t lloc_hal_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    if (src == NULL || !prv_range_ok(bank, offset, n) || (offset & 1u) != 0u || (n & 1u) != 0u) {
        return LLOC_ERR_ARG;
    }
    volatile uint16_t *dst = (volatile uint16_t *)prv_addr(bank, offset);
    for (uint32_t i = 0u; i < n / 2u; i++) {  /* check first: nothing is written if any would fail */
        const uint16_t v = (uint16_t)(src[2u * i] | ((uint32_t)src[2u * i + 1u] << 8));
        if (dst[i] != 0xFFFFu && dst[i] != v) {
            return LLOC_ERR_IO;
        }
    }
    if (!prv_unlock()) {
        prv_lock();
        return LLOC_ERR_IO;
    }
    lloc_status_t st = LLOC_OK;
    FLASH_CR = FLASH_CR_PG_Msk;
    for (uint32_t i = 0u; i < n / 2u && st == LLOC_OK; i++) {
        const uint16_t v = (uint16_t)(src[2u * i] | ((uint32_t)src[2u * i + 1u] << 8));
        if (dst[i] == v) {
            continue;
        }
        dst[i] = v;
        /* cppcheck-suppress knownConditionTrueFalse ; dst is volatile: the read-back is the flash, not v */
        if (!prv_wait_idle() || (FLASH_SR & (FLASH_SR_PGERR_Msk | FLASH_SR_WRPRTERR_Msk)) != 0u || dst[i] != v) {
            st = LLOC_ERR_IO;
        }
    }
    prv_lock();
    return st;
}

lloc_status_t lloc_hal_flash_read(uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n)
{
    if (dst == NULL || !prv_range_ok(bank, offset, n)) {
        return LLOC_ERR_ARG;
    }
    const volatile uint8_t *p = (const volatile uint8_t *)prv_addr(bank, offset);
    for (uint32_t i = 0u; i < n; i++) {
        dst[i] = p[i];
    }
    return LLOC_OK;
}
