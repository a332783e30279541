/* RAM flash fake (see fake_flash.h). */
#include "fake_flash.h"

#include <string.h>

static uint8_t prv_rand(lloc_fake_flash_t *ff)
{
    uint64_t x = ff->rng ? ff->rng : 0x9E3779B97F4A7C15ull;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    ff->rng = x;
    return (uint8_t)((x * 0x2545F4914F6CDD1Dull) >> 56);
}

/* One byte event; false when power is gone (the caller stops, the byte may have been torn). */
static bool prv_event(lloc_fake_flash_t *ff, uint8_t *byte, uint8_t final)
{
    if (ff->dead) {
        return false;
    }
    if (ff->cut_armed && ff->events == ff->cut_at) {
        if (final == 0xFFu) {
            *byte = prv_rand(ff);  /* torn erase: any value */
        } else {
            const uint8_t old = *byte;
            *byte = (uint8_t)((old & final) | (old & (uint8_t)~final & prv_rand(ff)));  /* torn program */
        }
        ff->dead = true;
        ++ff->events;
        return false;
    }
    *byte = final;
    ++ff->events;
    return true;
}

static lloc_status_t prv_erase(void *ctx, uint8_t bank)
{
    lloc_fake_flash_t *ff = ctx;
    if (ff->dead || ff->fail_erase || bank > 1u) {
        return LLOC_ERR_IO;
    }
    ++ff->n_erase;
    for (uint32_t i = 0; i < ff->bank_size; ++i) {
        const uint32_t at = ff->erase_descending ? ff->bank_size - 1u - i : i;
        if (!prv_event(ff, &ff->mem[bank][at], 0xFFu)) {
            return LLOC_ERR_IO;
        }
    }
    return LLOC_OK;
}

static lloc_status_t prv_write(void *ctx, uint8_t bank, uint32_t offset, const uint8_t *src, uint32_t n)
{
    lloc_fake_flash_t *ff = ctx;
    if (ff->dead || ff->fail_write || bank > 1u) {
        return LLOC_ERR_IO;
    }
    if (offset > ff->bank_size || n > ff->bank_size - offset) {
        ++ff->out_of_bounds;
        return LLOC_ERR_ARG;
    }
    if (offset % LLOC_CFG_STORE_WRITE_ALIGN != 0u || n % LLOC_CFG_STORE_WRITE_ALIGN != 0u) {
        ++ff->misaligned;
    }
    ++ff->n_write;
    ff->last_write_bank = bank;
    ff->last_write_offset = offset;
    ff->last_write_len = n;
    for (uint32_t i = 0; i < n; ++i) {
        uint8_t *b = &ff->mem[bank][offset + i];
        if ((uint8_t)(*b & src[i]) != src[i]) {
            ++ff->overwrites;
        }
        if (!prv_event(ff, b, (uint8_t)(*b & src[i]))) {  /* NOR: programming only clears bits */
            return LLOC_ERR_IO;
        }
    }
    return LLOC_OK;
}

static lloc_status_t prv_read(void *ctx, uint8_t bank, uint32_t offset, uint8_t *dst, uint32_t n)
{
    lloc_fake_flash_t *ff = ctx;
    if (ff->dead || ff->fail_read || bank > 1u) {
        return LLOC_ERR_IO;
    }
    if (offset > ff->bank_size || n > ff->bank_size - offset) {
        ++ff->out_of_bounds;
        return LLOC_ERR_ARG;
    }
    memcpy(dst, &ff->mem[bank][offset], n);
    return LLOC_OK;
}

void lloc_fake_flash_init(lloc_fake_flash_t *ff, uint32_t bank_size)
{
    memset(ff, 0, sizeof *ff);
    memset(ff->mem, 0xFF, sizeof ff->mem);
    ff->bank_size = bank_size <= LLOC_FAKE_FLASH_MAX ? bank_size : LLOC_FAKE_FLASH_MAX;
    ff->iface.erase = prv_erase;
    ff->iface.write = prv_write;
    ff->iface.read = prv_read;
    ff->iface.bank_size = ff->bank_size;
    ff->iface.ctx = ff;
}

void lloc_fake_flash_cut_after(lloc_fake_flash_t *ff, uint64_t k, uint64_t seed)
{
    ff->cut_armed = true;
    ff->cut_at = ff->events + k;
    ff->rng = seed;
}

void lloc_fake_flash_power_on(lloc_fake_flash_t *ff)
{
    ff->cut_armed = false;
    ff->dead = false;
}
