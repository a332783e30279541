/**
 * @file ekf_slots.h
 * @brief The EKF's map-line consider slots as integers: which map line holds which slot and when
 *        each was last fused (LRU with 16-bit stamps). One table serves both numeric builds: ekf.c
 *        (lloc_ekf_consider_t) and ekf_fx_update.c (lloc_ekf_fx_consider_t) each embed it and keep
 *        only the slots' cross-covariances C in their own type, indexed by the same slot.
 *
 * A slot is taken for a line on its first fused update: a free one, else the least recently fused
 * one (counted as an eviction). The stamp grows with every fused map-line update (wrapping at 2^16);
 * ages are differences modulo 2^16, clamped so that none aliases to a small one (ekf_slots.c).
 */
#ifndef LINELOC_EKF_SLOTS_H
#define LINELOC_EKF_SLOTS_H

#include <stdint.h>

#include "lineloc/map.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Consider slots for map lines: a bounded set of the lines in view (default: one per line a map
 * can hold in its own store, 64, so a room's map has one per line; a building's map keeps the 64
 * most recently fused). A smaller target may lower it; a line without a slot takes the least
 * recently fused one's (lloc_ekf_stats_t.consider_evicted). */
#ifndef LLOC_CFG_EKF_CONSIDER_SLOTS
#define LLOC_CFG_EKF_CONSIDER_SLOTS LLOC_CFG_MAP_STORE_LINES
#endif
#define LLOC_EKF_SLOT_FREE 0xFFFFu

/** The slot table (caller-owned, inside the EKF's consider state). */
typedef struct {
    uint16_t map_idx[LLOC_CFG_EKF_CONSIDER_SLOTS]; /**< each slot's map line, LLOC_EKF_SLOT_FREE when free */
    uint16_t used[LLOC_CFG_EKF_CONSIDER_SLOTS];    /**< stamp of its last update (LRU, wrap-safe differences) */
    uint16_t stamp;                                /**< grows with every fused map-line update */
} lloc_ekf_slots_t;

/** Every slot free, the stamp 0 (the caller zeroes its cross-covariances). */
void lloc_ekf_slots_reset(lloc_ekf_slots_t *slots);

/** The slot of map line map_idx, or -1 when it has none. */
int lloc_ekf_slots_find(const lloc_ekf_slots_t *slots, uint16_t map_idx);

/**
 * After a fused update of map line map_idx whose slot was `slot` (lloc_ekf_slots_find; -1: none):
 * without one the line takes a free slot, else the least recently fused one (*evicted counts it);
 * then the slot is stamped. @return the line's slot; when `slot` was -1 the caller sets that
 * slot's cross-covariance (it still holds the evicted line's).
 */
int lloc_ekf_slots_commit(lloc_ekf_slots_t *slots, uint16_t map_idx, int slot, uint32_t *evicted);

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_EKF_SLOTS_H */
