/*
 * The localizer input file of the test images ("LLQI", written by tests/target/qemu_io.py; the
 * format is in qemu_core_main.c's file comment): its header and its cycle records, read through
 * tio.h. Shared by the float core image (qemu_core_main.c) and the fixed-point one
 * (qemu_fixed_main.c) and their host twins.
 */
#ifndef LLOC_LLQI_H
#define LLOC_LLQI_H

#include <stdint.h>

#include "lineloc/localizer.h"

#define LLOC_LLQI_OPT_MAP           0x01u  /* a given map follows: u32 n, n rows of 9 f32 */
#define LLOC_LLQI_OPT_START_UNKNOWN 0x02u
#define LLOC_LLQI_OPT_BUDGET        0x04u  /* a u32 reloc.budget_ops follows (after the map) */
#define LLOC_LLQI_OPT_BUILTIN_MAP   0x08u  /* the image's built-in map */
#define LLOC_LLQI_OPT_NO_DESKEW     0x10u  /* lines.deskew = 0 */
#define LLOC_LLQI_OPT_ALL           0x1Fu

typedef struct {
    uint8_t mode;       /**< LLOC_LOC_MODE_* */
    uint8_t options;    /**< LLOC_LLQI_OPT_* */
    uint32_t n_cycles;
    float pose0[3];     /**< x_m, y_m, theta_rad */
} lloc_llqi_hdr_t;

/* The rest of the header after its first 12 bytes (which the caller read: a file may be another
 * kind, the libm probe's). LLOC_TIO_EXIT_OK, _TRUNCATED or _HEADER. */
uint32_t lloc_llqi_header(const uint8_t first12[12], lloc_llqi_hdr_t *h);
/* The given map (option 0x01: u32 n, n rows of 9 f32) added to *map (lloc_map_add_row; the map is
 * not emptied first). LLOC_TIO_EXIT_OK, _TRUNCATED, or _BAD_REC (a row refused, or the map full). */
uint32_t lloc_llqi_map(lloc_map_t *map);
/* One cycle record into *in, its scan into *scan (in->scan = scan when it has one); as the host
 * shim fills them: only LLOC_CFG_MAX_BEAMS beams are kept, n_beams as given (the localizer
 * refuses and counts an oversized scan). LLOC_TIO_EXIT_OK, _TRUNCATED or _BAD_REC. */
uint32_t lloc_llqi_cycle(lloc_loc_input_t *in, lloc_scan_t *scan);

#endif /* LLOC_LLQI_H */
