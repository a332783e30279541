/* cortexm ports: the receive filter words of the STM32 bxCAN, shared by the F1 and F4 ports
 * (the same peripheral in both parts). */
#ifndef LINELOC_BXCAN_FILTER_H
#define LINELOC_BXCAN_FILTER_H

#include <stddef.h>
#include <stdint.h>

/** The four filter words of two bxCAN banks in 16-bit list mode holding ids[0..n), 1 <= n <= 8
 *  (checked by lloc_hal_can_filter_ok): F0R1, F0R2, F1R1, F1R2, a slot STID[10:0] << 5 with RTR = IDE = 0
 *  (data frames, standard ids; RM0008 24.7.4, RM0090 32.7.4). The empty slots repeat ids[0]. */
static inline void lloc_bxcan_filter_words(const uint16_t *ids, size_t n, uint32_t words[4])
{
    for (size_t k = 0u; k < 4u; k++) {
        const uint32_t lo = ids[2u * k < n ? 2u * k : 0u];
        const uint32_t hi = ids[2u * k + 1u < n ? 2u * k + 1u : 0u];
        words[k] = (lo << 5) | (hi << 21);
    }
}

#endif /* LINELOC_BXCAN_FILTER_H */
