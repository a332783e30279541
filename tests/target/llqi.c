/* The LLQI reader (llqi.h). */
#include "llqi.h"

#include "tio.h"

uint32_t lloc_llqi_header(const uint8_t first12[12], lloc_llqi_hdr_t *h)
{
    uint8_t rest[12];
    if (!lloc_tio_read(rest, sizeof rest)) {
        return LLOC_TIO_EXIT_TRUNCATED;
    }
    if (memcmp(first12, "LLQI", 4) != 0 || lloc_tio_u16(first12 + 4) != 1u || first12[6] > LLOC_LOC_MODE_LRF_CAMERA ||
        (first12[7] & ~LLOC_LLQI_OPT_ALL) != 0u) {
        return LLOC_TIO_EXIT_HEADER;
    }
    h->mode = first12[6];
    h->options = first12[7];
    h->n_cycles = lloc_tio_u32(first12 + 8);
    for (unsigned i = 0; i < 3u; ++i) {
        h->pose0[i] = lloc_tio_f32(rest + 4u * i);
    }
    return LLOC_TIO_EXIT_OK;
}

uint32_t lloc_llqi_map(lloc_map_t *map)
{
    uint8_t b[4u * LLOC_MAP_ROW_N];
    if (!lloc_tio_read(b, 4u)) {
        return LLOC_TIO_EXIT_TRUNCATED;
    }
    const uint32_t n_map = lloc_tio_u32(b);
    for (uint32_t i = 0; i < n_map; ++i) {
        if (!lloc_tio_read(b, sizeof b)) {
            return LLOC_TIO_EXIT_TRUNCATED;
        }
        lloc_real_t row[LLOC_MAP_ROW_N];
        for (unsigned k = 0; k < LLOC_MAP_ROW_N; ++k) {
            row[k] = (lloc_real_t)lloc_tio_f32(b + 4u * k);
        }
        if (lloc_map_add_row(map, row) != LLOC_OK) {
            return LLOC_TIO_EXIT_BAD_REC;
        }
    }
    return LLOC_TIO_EXIT_OK;
}

static uint32_t prv_scan(lloc_scan_t *sc, uint16_t n_beams)
{
    uint8_t s[16];
    if (!lloc_tio_read(s, sizeof s)) {
        return LLOC_TIO_EXIT_TRUNCATED;
    }
    const uint32_t nc = n_beams < LLOC_CFG_MAX_BEAMS ? n_beams : LLOC_CFG_MAX_BEAMS;
    sc->t_us = (uint32_t)lloc_tio_u64(s);  /* the localizer restores the 64-bit time */
    sc->n_beams = n_beams;
    sc->start_angle_rad = (lloc_real_t)lloc_tio_f32(s + 8);
    sc->increment_rad = (lloc_real_t)lloc_tio_f32(s + 12);
    for (uint32_t i = 0; i < n_beams; ++i) {
        uint8_t r[2];
        if (!lloc_tio_read(r, 2u)) {
            return LLOC_TIO_EXIT_TRUNCATED;
        }
        if (i < nc) {
            sc->range_mm[i] = lloc_tio_u16(r);
        }
    }
    if (!lloc_tio_read(sc->status, nc) || !lloc_tio_read(NULL, (uint32_t)n_beams - nc)) {
        return LLOC_TIO_EXIT_TRUNCATED;
    }
    return LLOC_TIO_EXIT_OK;
}

uint32_t lloc_llqi_cycle(lloc_loc_input_t *in, lloc_scan_t *scan)
{
    uint8_t h[20];
    memset(in, 0, sizeof *in);
    if (!lloc_tio_read(h, sizeof h)) {
        return LLOC_TIO_EXIT_TRUNCATED;
    }
    in->t_us = lloc_tio_u64(h);
    in->left_raw = lloc_tio_u32(h + 8);
    in->right_raw = lloc_tio_u32(h + 12);
    const uint8_t has_scan = h[16];
    const uint8_t has_heading = h[17];
    const uint16_t n_beams = lloc_tio_u16(h + 18);
    if (has_scan > 1u || has_heading > 1u || (has_scan == 0u && n_beams != 0u)) {
        return LLOC_TIO_EXIT_BAD_REC;
    }
    if (has_scan != 0u) {
        const uint32_t rc = prv_scan(scan, n_beams);
        if (rc != LLOC_TIO_EXIT_OK) {
            return rc;
        }
        in->scan = scan;
    }
    if (has_heading != 0u) {
        uint8_t g[16];
        if (!lloc_tio_read(g, sizeof g)) {
            return LLOC_TIO_EXIT_TRUNCATED;
        }
        in->heading_valid = 1u;
        in->heading_t_us = lloc_tio_u64(g);
        in->heading_rad = (lloc_real_t)lloc_tio_f32(g + 8);
        in->heading_var_rad2 = (lloc_real_t)lloc_tio_f32(g + 12);
    }
    return LLOC_TIO_EXIT_OK;
}
