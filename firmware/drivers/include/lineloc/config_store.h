/**
 * @file config_store.h
 * @brief Power-loss-safe storage of lloc_config_t in two flash banks (A/B with sequence numbers).
 *
 * Save writes the INACTIVE bank: erase, body (parameter records), header, and the header's commit
 * word LAST; only then does that bank become the active one. Load takes the valid bank with the
 * newest sequence number (wrap-safe), else the defaults with LLOC_CFG_SRC_DEFAULTS. An interrupted
 * save therefore leaves either the old or the new configuration, never a mix (docs/config.md).
 *
 * The body is the parameter list (id, type, length, value records, see params.h), so an image
 * written by older or newer firmware still loads: unknown ids are skipped and counted, ids the
 * image lacks take their defaults and are counted.
 *
 * Bank layout (little-endian; all offsets and lengths of writes are multiples of
 * LLOC_CFG_STORE_WRITE_ALIGN, so flashes with double-word programming work):
 *
 *   0  u32 magic 'LLCF' (0x46434C4C)   4  u16 format version (1)   6  u16 header length (32)
 *   8  u32 sequence number            12  u32 body length (bytes)  16  u32 CRC-32 of the body
 *  20  u32 CRC-32 of bytes 0..19      24  u32 commit word 0x3CC3A55A   28  u32 0xFFFFFFFF
 *  32  body: records  { u16 id, u8 type, u8 len, len value bytes }  (REAL: 4 = float, 8 = double)
 */
#ifndef LINELOC_CONFIG_STORE_H
#define LINELOC_CONFIG_STORE_H

#include "lineloc/config.h"
#include "lineloc/types.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LLOC_CFG_STORE_MAGIC      0x46434C4Cu  /**< "LLCF" in memory order */
#define LLOC_CFG_STORE_VERSION    1u           /**< format version this code writes and reads */
#define LLOC_CFG_STORE_HDR_LEN    32u
#define LLOC_CFG_STORE_COMMIT     0x3CC3A55Au  /**< mixed bits: neither erased (1s) nor zeroed */
#define LLOC_CFG_STORE_WRITE_ALIGN 8u          /**< every write starts and ends on this */
#define LLOC_CFG_STORE_REC_HDR    4u           /**< id u16, type u8, len u8 */
#define LLOC_CFG_BANK_NONE        0xFFu

/* ---- the flash, as an interface (a port wraps its HAL; tests inject a RAM fake) ------------ */

/** Erase bank (0 or 1) to all 0xFF. */
typedef lloc_status_t (*lloc_flash_erase_fn)(void *ctx, uint8_t bank);
/** Program n bytes at offset of an erased region (NOR semantics: bits only go 1 -> 0). */
typedef lloc_status_t (*lloc_flash_write_fn)(void *ctx, uint8_t bank, uint32_t offset, const uint8_t *src,
                                             uint32_t n);
/** Read n bytes at offset. */
typedef lloc_status_t (*lloc_flash_read_fn)(void *ctx, uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n);

typedef struct {
    lloc_flash_erase_fn erase;
    lloc_flash_write_fn write;
    lloc_flash_read_fn read;
    uint32_t bank_size;   /**< bytes per bank, multiple of LLOC_CFG_STORE_WRITE_ALIGN, >= 64 */
    void *ctx;            /**< passed to every call */
} lloc_cfg_flash_t;

/* ---- the store ------------------------------------------------------------------------------ */

/** Where a loaded configuration came from. */
#define LLOC_CFG_SRC_DEFAULTS 0u  /**< no valid bank: lloc_config_default() */
#define LLOC_CFG_SRC_FLASH    1u  /**< a valid bank */

/** Store state (caller-owned). The active bank is the one load picked or save last committed. */
typedef struct {
    const lloc_cfg_flash_t *flash;
    uint8_t active_bank;   /**< 0, 1 or LLOC_CFG_BANK_NONE */
    uint32_t seq;          /**< newest intact sequence number seen (the next save writes seq + 1) */
    bool loaded;           /**< a load has run: save refuses before (it must know which bank to keep) */
} lloc_cfg_store_t;

/** What a load found. */
typedef struct {
    uint8_t source;              /**< LLOC_CFG_SRC_DEFAULTS or LLOC_CFG_SRC_FLASH */
    uint8_t bank;                /**< the bank loaded, or LLOC_CFG_BANK_NONE */
    uint32_t seq;                /**< its sequence number (0 for defaults) */
    lloc_status_t bank_status[2];/**< per bank: LLOC_OK, or why it was rejected (ERR_FORMAT: blank,
                                      torn or foreign; ERR_CRC; ERR_RANGE: a value or the whole
                                      config fails validation; ERR_IO: read failed) */
    uint16_t n_records;          /**< records applied from the bank */
    uint16_t n_unknown;          /**< records with an id this firmware does not know (skipped) */
    uint16_t n_missing;          /**< parameters the bank lacks (took their defaults) */
} lloc_cfg_load_info_t;

/** Check the flash description and reset the state (no bank active). LLOC_ERR_ARG if unusable. */
LLOC_MUST_CHECK lloc_status_t lloc_cfg_store_init(lloc_cfg_store_t *st, const lloc_cfg_flash_t *flash);

/**
 * Load the newest valid bank into *cfg, else the defaults. A bank is valid when its header is
 * complete (magic, version, header CRC, commit word), its body CRC matches, every known record
 * passes lloc_params_check and the decoded config passes lloc_config_validate.
 * @return LLOC_OK (also when falling back to the defaults: see info->source), LLOC_ERR_ARG.
 */
LLOC_MUST_CHECK lloc_status_t lloc_cfg_store_load(lloc_cfg_store_t *st, lloc_config_t *cfg,
                                                  lloc_cfg_load_info_t *info);

/**
 * Save *cfg into the inactive bank and make it the active one. The config must validate
 * (LLOC_ERR_RANGE otherwise, with *bad_field if non-NULL); LLOC_ERR_FULL if it does not fit in a
 * bank; LLOC_ERR_STATE before the first lloc_cfg_store_load; LLOC_ERR_IO if the flash failed or the written bank does not read back valid; in every
 * failure the previously active bank stays active and intact.
 */
LLOC_MUST_CHECK lloc_status_t lloc_cfg_store_save(lloc_cfg_store_t *st, const lloc_config_t *cfg,
                                                  const char **bad_field);

/** Bytes the body of *cfg takes (what must fit in bank_size - LLOC_CFG_STORE_HDR_LEN). */
uint32_t lloc_cfg_store_body_len(void);

/** CRC-32 (IEEE 802.3, reflected 0xEDB88320, init and final XOR 0xFFFFFFFF). Chain with crc = 0. */
uint32_t lloc_cfg_store_crc32(uint32_t crc, const uint8_t *data, size_t n);

/** Wrap-safe: true when sequence a is newer than b (within half the 32-bit range). */
bool lloc_cfg_store_seq_newer(uint32_t a, uint32_t b);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_CONFIG_STORE_H */
