/* The map-line consider slots of the EKF (see ekf_slots.h): the integer bookkeeping both numeric
 * builds share, ekf.c (float/double) and ekf_fx_update.c (fixed point). */
#include "lineloc/ekf_slots.h"

#include <stddef.h>

/* The stamps are 16 bit: an age (stamp - used, modulo 2^16) would alias to a small one after 2^16
 * updates without the slot. Every 2^14 updates, ages above 2^15 are clamped to 2^15, so no age
 * ever reaches 2^16 (at most 2^15 + 2^14 - 1); slots older than 2^15 updates tie as the oldest. */
#define PRV_AGE_CLAMP_EVERY 0x3FFFu
#define PRV_AGE_MAX 0x8000u

static void prv_age_clamp(lloc_ekf_slots_t *slots)
{
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (slots->map_idx[i] != LLOC_EKF_SLOT_FREE && (uint16_t)(slots->stamp - slots->used[i]) > PRV_AGE_MAX) {
            slots->used[i] = (uint16_t)(slots->stamp - PRV_AGE_MAX);
        }
    }
}

/* A slot for map line map_idx: a free one, else the least recently fused one (counted). */
static int prv_take(lloc_ekf_slots_t *slots, uint16_t map_idx, uint32_t *evicted)
{
    int best = 0;
    uint16_t best_age = 0u;
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (slots->map_idx[i] == LLOC_EKF_SLOT_FREE) {
            best = (int)i;
            best_age = UINT16_MAX;
            break;
        }
        const uint16_t age = (uint16_t)(slots->stamp - slots->used[i]);
        if (age >= best_age) {
            best = (int)i;
            best_age = age;
        }
    }
    if (best_age != UINT16_MAX) {
        (*evicted)++;
    }
    slots->map_idx[best] = map_idx;
    return best;
}

void lloc_ekf_slots_reset(lloc_ekf_slots_t *slots)
{
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        slots->map_idx[i] = LLOC_EKF_SLOT_FREE;
        slots->used[i] = 0u;
    }
    slots->stamp = 0u;
}

int lloc_ekf_slots_find(const lloc_ekf_slots_t *slots, uint16_t map_idx)
{
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        if (slots->map_idx[i] == map_idx) {
            return (int)i;
        }
    }
    return -1;
}

int lloc_ekf_slots_commit(lloc_ekf_slots_t *slots, uint16_t map_idx, int slot, uint32_t *evicted)
{
    const int s = slot >= 0 ? slot : prv_take(slots, map_idx, evicted);
    slots->stamp++;
    slots->used[s] = slots->stamp;
    if ((slots->stamp & PRV_AGE_CLAMP_EVERY) == 0u) {
        prv_age_clamp(slots);
    }
    return s;
}
