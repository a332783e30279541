/*
 * The test images' file I/O (tests/target): the input and output file of one run, buffered, with
 * little-endian field helpers. Two implementations with one interface, so that an image and its
 * host twin are the same source: tio_semi.c (ARM semihosting, the QEMU images; the file names
 * come from the semihosting command line "NAME IN OUT") and tio_stdio.c (the host build of an
 * image; the names from argv). docs/targets.md, "Running the core under QEMU".
 */
#ifndef LLOC_TIO_H
#define LLOC_TIO_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

/* Exit codes of every image (its process / QEMU exit status). */
#define LLOC_TIO_EXIT_OK        0u
#define LLOC_TIO_EXIT_CMDLINE   2u   /* no "IN OUT" file names */
#define LLOC_TIO_EXIT_OPEN_IN   3u
#define LLOC_TIO_EXIT_OPEN_OUT  4u
#define LLOC_TIO_EXIT_HEADER    5u   /* bad magic, version or mode */
#define LLOC_TIO_EXIT_TRUNCATED 6u   /* the input ended inside a record */
#define LLOC_TIO_EXIT_WRITE     7u
#define LLOC_TIO_EXIT_INIT      8u   /* the configuration or the initial state was refused */
#define LLOC_TIO_EXIT_BAD_REC   9u   /* a record field out of its domain (has_scan > 1, ...) */
#define LLOC_TIO_EXIT_FAULT     99u  /* a Cortex-M fault handler ran */

/* The run's file names (semihosting: the command line; stdio: what lloc_tio_set_args stored).
 * False when there are not exactly two. */
bool lloc_tio_names(const char **in_name, const char **out_name);
/* Open both files: LLOC_TIO_EXIT_OK, _OPEN_IN or _OPEN_OUT. */
uint32_t lloc_tio_open(const char *in_name, const char *out_name);
/* Exactly n bytes into dst (NULL: skip them); false when the input ends first. */
bool lloc_tio_read(void *dst, uint32_t n);
/* Append n bytes to the output (a write error is reported by lloc_tio_finish). */
void lloc_tio_put(const void *src, uint32_t n);
/* A line to stderr. */
void lloc_tio_say(const char *s);
/* Flush, close, and exit with code (LLOC_TIO_EXIT_WRITE if the output failed and code was OK). */
void lloc_tio_finish(uint32_t code) __attribute__((noreturn));

/* Little-endian fields (both hosts and the Cortex-M cores are little endian; memcpy keeps the
 * accesses alignment-safe). */
static inline void lloc_tio_put_u16(uint16_t v) { lloc_tio_put(&v, 2u); }
static inline void lloc_tio_put_u32(uint32_t v) { lloc_tio_put(&v, 4u); }
static inline void lloc_tio_put_u64(uint64_t v) { lloc_tio_put(&v, 8u); }
static inline void lloc_tio_put_i32(int32_t v) { lloc_tio_put(&v, 4u); }
static inline void lloc_tio_put_i64(int64_t v) { lloc_tio_put(&v, 8u); }
static inline uint16_t lloc_tio_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t lloc_tio_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline uint64_t lloc_tio_u64(const uint8_t *p)
{
    return (uint64_t)lloc_tio_u32(p) | ((uint64_t)lloc_tio_u32(p + 4) << 32);
}
static inline float lloc_tio_f32(const uint8_t *p)
{
    const uint32_t u = lloc_tio_u32(p);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}
_Static_assert(sizeof(float) == 4, "f32 fields");

#endif /* LLOC_TIO_H */
