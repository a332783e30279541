/* Per-point bit sets (one bit per point or beam, 32 to a word, bit k in word k >> 5): the helpers
 * both builds' extractors (lines.c, lines_fx.c: lloc_lines_work_t.gap / .bits and their fixed
 * twins) and the double build's relocalisation (reloc.c: sampled beams, near map lines) use;
 * purely integer, so one copy serves the float and the fixed build. Not a public interface. */
#ifndef LINELOC_BITS_PRIV_H
#define LINELOC_BITS_PRIV_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

static inline void lloc_bits_set(uint32_t *b, size_t k) { b[k >> 5] |= (uint32_t)1u << (k & 31u); }
static inline void lloc_bits_clr(uint32_t *b, size_t k) { b[k >> 5] &= ~((uint32_t)1u << (k & 31u)); }
static inline bool lloc_bits_get(const uint32_t *b, size_t k) { return ((b[k >> 5] >> (k & 31u)) & 1u) != 0u; }

/* Clear bits from..to (both included). */
static inline void lloc_bits_clr_range(uint32_t *b, size_t from, size_t to)
{
    for (size_t k = from; k <= to; ++k) {
        lloc_bits_clr(b, k);
    }
}

/* The number of trailing zero bits of w != 0. */
static inline unsigned lloc_bits_ctz(uint32_t w)
{
#if defined(__GNUC__)
    return (unsigned)__builtin_ctz(w);
#else
    unsigned n = 0u;
    while ((w & 1u) == 0u) {
        w >>= 1;
        n++;
    }
    return n;
#endif
}

/* The first set bit in [from, to), or to when there is none. */
static inline size_t lloc_bits_next(const uint32_t *b, size_t from, size_t to)
{
    while (from < to) {
        const uint32_t w = b[from >> 5] >> (from & 31u);
        if (w != 0u) {
            const size_t k = from + lloc_bits_ctz(w);
            return k < to ? k : to;
        }
        from = (from | 31u) + 1u;
    }
    return to;
}

/* The first clear bit in [from, to), or to when there is none. */
static inline size_t lloc_bits_next_clr(const uint32_t *b, size_t from, size_t to)
{
    while (from < to) {
        const uint32_t w = ~b[from >> 5] >> (from & 31u);  /* the bits above the word's end read as set */
        if (w != 0u) {
            const size_t k = from + lloc_bits_ctz(w);
            return k < to ? k : to;
        }
        from = (from | 31u) + 1u;
    }
    return to;
}

/* The next run of set bits of mark at or after k: [*s, *e] within [k, k1] (mark NULL: all bits
 * set); false when there is none. The extractors' set iteration (prv_set_run of lines.c and
 * lines_fx.c, the same for float and fixed points). */
static inline bool lloc_bits_run(const uint32_t *mark, size_t k1, size_t k, size_t *s, size_t *e)
{
    if (k > k1) {
        return false;
    }
    if (mark == NULL) {
        *s = k;
        *e = k1;
        return true;
    }
    const size_t a = lloc_bits_next(mark, k, k1 + 1u);
    if (a > k1) {
        return false;
    }
    *s = a;
    *e = lloc_bits_next_clr(mark, a, k1 + 1u) - 1u;
    return true;
}

#endif
