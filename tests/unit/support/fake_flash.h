/* A RAM flash with NOR semantics and injectable power cuts, for the config store tests. */
#ifndef LLOC_FAKE_FLASH_H
#define LLOC_FAKE_FLASH_H

#include <stdbool.h>
#include <stdint.h>

#include "lineloc/config_store.h"

#define LLOC_FAKE_FLASH_MAX 4096u

typedef struct {
    uint8_t mem[2][LLOC_FAKE_FLASH_MAX];
    uint32_t bank_size;
    lloc_cfg_flash_t iface;    /* points back at this fake */
    /* Power cut: every erased or programmed byte is one event. With a cut armed, event number
     * cut_at (0-based) is the byte in progress when power fails: it is left torn (an erase leaves
     * a random value, a program clears a random subset of the bits it should clear), and no later
     * operation changes anything (dead) until lloc_fake_flash_power_on. */
    bool cut_armed;
    uint64_t cut_at;
    bool dead;
    uint64_t events;
    uint64_t rng;              /* xorshift state for torn bytes */
    bool erase_descending;     /* erase from the last byte down (header survives longest) */
    bool fail_erase;           /* error injection (no power cut) */
    bool fail_write;
    bool fail_read;
    /* what the store did */
    uint32_t n_erase;
    uint32_t n_write;
    uint32_t misaligned;       /* writes whose offset or length is not LLOC_CFG_STORE_WRITE_ALIGN-aligned */
    uint32_t overwrites;       /* programs that tried to turn a 0 bit back into 1 (not erased first) */
    uint32_t out_of_bounds;
    uint8_t last_write_bank;   /* the most recent write call */
    uint32_t last_write_offset;
    uint32_t last_write_len;
} lloc_fake_flash_t;

/* Both banks erased (0xFF), no cut armed. bank_size <= LLOC_FAKE_FLASH_MAX. */
void lloc_fake_flash_init(lloc_fake_flash_t *ff, uint32_t bank_size);
/* Power fails during byte event number k from now (k = 0: the very next erased/programmed byte). */
void lloc_fake_flash_cut_after(lloc_fake_flash_t *ff, uint64_t k, uint64_t seed);
/* Power back on: cut disarmed, alive again; the memory keeps whatever was left. */
void lloc_fake_flash_power_on(lloc_fake_flash_t *ff);

#endif
