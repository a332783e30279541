/**
 * @file le_bytes.h
 * @brief Little-endian byte order of the project's binary formats (the configuration store, the
 *        map store, the host link's and the SICK telegrams' 16-bit fields): one reader and one
 *        writer per width and for binary32, for every driver that packs or unpacks them.
 *
 * Bytes, not casts: the buffers are unaligned byte arrays and the code is the same on a
 * little- or big-endian core (the posix SIL, the Cortex-M parts).
 */
#ifndef LINELOC_LE_BYTES_H
#define LINELOC_LE_BYTES_H

#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

/** p[0..1] = v, low byte first. */
static inline void lloc_le_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

/** p[0..3] = v, low byte first. */
static inline void lloc_le_put_u32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; ++i) {
        p[i] = (uint8_t)(v >> (8u * i));
    }
}

/** The 16-bit value of p[0..1], low byte first. */
static inline uint16_t lloc_le_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)((uint16_t)p[1] << 8)); }

/** The 32-bit value of p[0..3], low byte first. */
static inline uint32_t lloc_le_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/** The binary32 of p[0..3], low byte first (its bits copied: no floating-point operation). */
static inline float lloc_le_get_f32(const uint8_t *p)
{
    const uint32_t bits = lloc_le_get_u32(p);
    float f;
    (void)memcpy(&f, &bits, sizeof f);
    return f;
}

/** p[0..3] = the bits of the binary32 f, low byte first. */
static inline void lloc_le_put_f32(uint8_t *p, float f)
{
    uint32_t bits;
    (void)memcpy(&bits, &f, sizeof bits);
    lloc_le_put_u32(p, bits);
}

#ifdef __cplusplus
}
#endif

#endif /* LINELOC_LE_BYTES_H */
