/* posix port: the HAL's two flashes as bank files (bank_file.c). The config flash (--flash FILE):
 * two banks of an STM32F4 16 KiB sector each, erased whole. The map flash (--map-store FILE): laid
 * out as the STM32F407's map region (docs/targets.md), two banks of three 128 KiB sectors, an erase
 * clears whole sectors; its image is what the map store reads in place (and the localizer uses)
 * through lloc_hal_map_flash_base(), as on a target with memory-mapped flash. Without a file the
 * banks are erased RAM that does not persist. */
#include "posix_port.h"

#define PRV_BANKS 2u

static _Alignas(8) uint8_t prv_cfg_ram[PRV_BANKS * LLOC_POSIX_FLASH_BANK_SIZE];
static _Alignas(8) uint8_t prv_map_ram[PRV_BANKS * LLOC_POSIX_MAP_BANK_SIZE];

static lloc_posix_bankfile_t prv_cfg = {
    .option = "--flash", .name = "flash", .noun = "flash image", .ram = prv_cfg_ram,
    .bank_size = LLOC_POSIX_FLASH_BANK_SIZE, .sector_size = LLOC_POSIX_FLASH_BANK_SIZE, .banks = PRV_BANKS,
    .log_erase = false,  /* every config save erases a bank: routine */
    .fd = -1, .ready = false,
};
static lloc_posix_bankfile_t prv_map = {
    .option = "--map-store", .name = "map flash", .noun = "map store", .ram = prv_map_ram,
    .bank_size = LLOC_POSIX_MAP_BANK_SIZE, .sector_size = LLOC_POSIX_MAP_SECTOR, .banks = PRV_BANKS,
    .log_erase = true,  /* on a target an upload's erase stalls the robot for seconds: say when */
    .fd = -1, .ready = false,
};

/* ---- the config flash ------------------------------------------------------------------------- */

bool lloc_posix_flash_open(const char *path, char *err, size_t errlen)
{
    return lloc_posix_bankfile_open(&prv_cfg, path, err, errlen);
}

void lloc_posix_flash_close(void) { lloc_posix_bankfile_close(&prv_cfg); }

uint32_t lloc_hal_flash_bank_size(void) { return LLOC_POSIX_FLASH_BANK_SIZE; }

lloc_status_t lloc_hal_flash_erase(uint8_t bank)
{
    return lloc_posix_bankfile_erase(&prv_cfg, bank, LLOC_POSIX_FLASH_BANK_SIZE);
}

lloc_status_t lloc_hal_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    return lloc_posix_bankfile_write(&prv_cfg, bank, offset, src, n);
}

lloc_status_t lloc_hal_flash_read(uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n)
{
    return lloc_posix_bankfile_read(&prv_cfg, bank, offset, dst, n);
}

/* ---- the map flash ---------------------------------------------------------------------------- */

bool lloc_posix_map_flash_open(const char *path, char *err, size_t errlen)
{
    return lloc_posix_bankfile_open(&prv_map, path, err, errlen);
}

void lloc_posix_map_flash_close(void) { lloc_posix_bankfile_close(&prv_map); }

uint32_t lloc_hal_map_flash_bank_size(void) { return LLOC_POSIX_MAP_BANK_SIZE; }

const uint8_t *lloc_hal_map_flash_base(uint8_t bank) { return lloc_posix_bankfile_base(&prv_map, bank); }

lloc_status_t lloc_hal_map_flash_erase(uint8_t bank, uint32_t n) { return lloc_posix_bankfile_erase(&prv_map, bank, n); }

lloc_status_t lloc_hal_map_flash_write(uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    return lloc_posix_bankfile_write(&prv_map, bank, offset, src, n);
}
