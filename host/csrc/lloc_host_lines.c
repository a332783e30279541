/*
 * Flat C API over the line extractor for the host tool (ctypes), in doubles whatever the core's
 * lloc_real_t is. Python allocates lloc_host_lines_size() bytes (configuration, scan, scratch) and
 * sets the configuration by parameter name ("lines.n1", ...).
 * A segment comes out as LLOC_HOST_LINES_SEG_W doubles:
 *   x1 y1 x2 y2 psi rho cov_psi_psi cov_psi_rho cov_rho_rho n_points first_beam last_beam threshold
 */
#include <stddef.h>
#include <string.h>

#include "lineloc/lines.h"

#define LLOC_HOST_LINES_SEG_W 13
#define LLOC_HOST_LINES_NSTATS 9
#define LLOC_HOST_LINES_MAX_SEG 256

size_t lloc_host_lines_size(void);
int lloc_host_lines_seg_width(void);
int lloc_host_lines_stats_count(void);
int lloc_host_lines_max_beams(void);
void lloc_host_lines_defaults(void *h);
int lloc_host_lines_param_count(void);
const char *lloc_host_lines_param_name(int i);
int32_t lloc_host_lines_param_set(void *h, const char *name, double value);
int32_t lloc_host_lines_param_get(const void *h, const char *name, double *value);
int32_t lloc_host_lines_validate(const void *h, const char **bad_field);
int32_t lloc_host_lines_extract(void *h, int n_beams, double start_rad, double inc_rad, const double *range_m,
                                const uint8_t *status, double *out, int cap, int *n_out, uint32_t *stats);

typedef struct {
    lloc_lines_cfg_t cfg;
    lloc_scan_t scan;
    lloc_lines_work_t work;
    lloc_segment_t seg[LLOC_HOST_LINES_MAX_SEG];
} prv_lines_host_t;

size_t lloc_host_lines_size(void) { return sizeof(prv_lines_host_t); }
int lloc_host_lines_seg_width(void) { return LLOC_HOST_LINES_SEG_W; }
int lloc_host_lines_stats_count(void) { return LLOC_HOST_LINES_NSTATS; }
int lloc_host_lines_max_beams(void) { return (int)LLOC_CFG_MAX_BEAMS; }

enum { PRV_REAL, PRV_U8, PRV_U16, PRV_BOOL };
typedef struct {
    const char *name;
    size_t offset;
    int type;
} prv_lparam_t;

#define PRV_L(name, field, type) {"lines." name, offsetof(lloc_lines_cfg_t, field), type}
static const prv_lparam_t prv_lparams[] = {
    PRV_L("algorithm", algorithm, PRV_U8),
    PRV_L("fit", fit, PRV_U8),
    PRV_L("dynamic_threshold", dynamic_threshold, PRV_BOOL),
    PRV_L("refine_ends", refine_ends, PRV_BOOL),
    PRV_L("n1", n1, PRV_U16),
    PRV_L("min_points", min_points, PRV_U16),
    PRV_L("max_skip", max_skip, PRV_U16),
    PRV_L("n2_frac", n2_frac, PRV_REAL),
    PRV_L("min_range_m", min_range_m, PRV_REAL),
    PRV_L("max_range_m", max_range_m, PRV_REAL),
    PRV_L("dist_thresh_m", dist_thresh_m, PRV_REAL),
    PRV_L("dist_thresh_max_m", dist_thresh_max_m, PRV_REAL),
    PRV_L("dyn_scale", dyn_scale, PRV_REAL),
    PRV_L("dist_thresh_min_m", dist_thresh_min_m, PRV_REAL),
    PRV_L("max_gap_m", max_gap_m, PRV_REAL),
    PRV_L("sigma_r0_m", sigma_r0_m, PRV_REAL),
    PRV_L("sigma_r1", sigma_r1, PRV_REAL),
    PRV_L("sigma_phi_rad", sigma_phi_rad, PRV_REAL),
};
#define PRV_NLPARAMS ((int)(sizeof prv_lparams / sizeof prv_lparams[0]))

int lloc_host_lines_param_count(void) { return PRV_NLPARAMS; }
const char *lloc_host_lines_param_name(int i) { return (i >= 0 && i < PRV_NLPARAMS) ? prv_lparams[i].name : NULL; }

static const prv_lparam_t *prv_lfind(const char *name)
{
    for (int i = 0; i < PRV_NLPARAMS; ++i) {
        if (strcmp(prv_lparams[i].name, name) == 0) {
            return &prv_lparams[i];
        }
    }
    return NULL;
}

void lloc_host_lines_defaults(void *h)
{
    prv_lines_host_t *p = h;
    memset(p, 0, sizeof *p);
    lloc_lines_cfg_default(&p->cfg);
}

/* Stored as given (validation happens in lloc_host_lines_validate / extract). */
int32_t lloc_host_lines_param_set(void *h, const char *name, double value)
{
    const prv_lparam_t *d = prv_lfind(name);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    unsigned char *base = (unsigned char *)&((prv_lines_host_t *)h)->cfg + d->offset;
    switch (d->type) {
    case PRV_REAL: {
        const lloc_real_t v = (lloc_real_t)value;
        memcpy(base, &v, sizeof v);
        break;
    }
    case PRV_U8: {
        if (!(value >= 0.0 && value <= 255.0)) {
            return LLOC_ERR_RANGE;
        }
        const uint8_t v = (uint8_t)value;
        memcpy(base, &v, sizeof v);
        break;
    }
    case PRV_U16: {
        if (!(value >= 0.0 && value <= 65535.0)) {
            return LLOC_ERR_RANGE;
        }
        const uint16_t v = (uint16_t)value;
        memcpy(base, &v, sizeof v);
        break;
    }
    default: {
        if (!(value == 0.0 || value == 1.0)) {
            return LLOC_ERR_RANGE;
        }
        const bool v = value != 0.0;
        memcpy(base, &v, sizeof v);
        break;
    }
    }
    return LLOC_OK;
}

int32_t lloc_host_lines_param_get(const void *h, const char *name, double *value)
{
    const prv_lparam_t *d = prv_lfind(name);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    const unsigned char *base = (const unsigned char *)&((const prv_lines_host_t *)h)->cfg + d->offset;
    switch (d->type) {
    case PRV_REAL: {
        lloc_real_t v;
        memcpy(&v, base, sizeof v);
        *value = (double)v;
        break;
    }
    case PRV_U8: {
        uint8_t v;
        memcpy(&v, base, sizeof v);
        *value = v;
        break;
    }
    case PRV_U16: {
        uint16_t v;
        memcpy(&v, base, sizeof v);
        *value = v;
        break;
    }
    default: {
        bool v;
        memcpy(&v, base, sizeof v);
        *value = v ? 1.0 : 0.0;
        break;
    }
    }
    return LLOC_OK;
}

int32_t lloc_host_lines_validate(const void *h, const char **bad_field)
{
    return lloc_lines_cfg_validate(&((const prv_lines_host_t *)h)->cfg, bad_field);
}

/*
 * One scan in metres (status NULL: every beam valid; a non-finite or negative range becomes
 * LLOC_BEAM_ERROR, one beyond 65.535 m LLOC_BEAM_OUT_OF_RANGE), segments out as rows of
 * LLOC_HOST_LINES_SEG_W doubles (at most cap rows and LLOC_HOST_LINES_MAX_SEG), stats (may be NULL)
 * as LLOC_HOST_LINES_NSTATS counters in the order of lloc_lines_stats_t.
 */
int32_t lloc_host_lines_extract(void *h, int n_beams, double start_rad, double inc_rad, const double *range_m,
                                const uint8_t *status, double *out, int cap, int *n_out, uint32_t *stats)
{
    prv_lines_host_t *p = h;
    if (n_out != NULL) {
        *n_out = 0;
    }
    if (p == NULL || range_m == NULL || n_out == NULL || cap < 0 || (out == NULL && cap > 0) || n_beams < 1 ||
        n_beams > (int)LLOC_CFG_MAX_BEAMS) {
        return LLOC_ERR_ARG;
    }
    lloc_scan_t *sc = &p->scan;
    sc->t_us = 0u;
    sc->n_beams = (uint16_t)n_beams;
    sc->start_angle_rad = (lloc_real_t)start_rad;
    sc->increment_rad = (lloc_real_t)inc_rad;
    for (int i = 0; i < n_beams; ++i) {
        const double r = range_m[i];
        uint8_t s = status != NULL ? status[i] : LLOC_BEAM_OK;
        uint16_t mm = 0u;
        if (s == LLOC_BEAM_OK) {
            if (!(r >= 0.0)) {  /* NaN too */
                s = LLOC_BEAM_ERROR;
            } else if (r * 1000.0 + 0.5 >= 65536.0) {
                s = LLOC_BEAM_OUT_OF_RANGE;
            } else {
                mm = (uint16_t)(r * 1000.0 + 0.5);
            }
        }
        sc->range_mm[i] = mm;
        sc->status[i] = s;
    }
    const size_t capn = (size_t)cap < LLOC_HOST_LINES_MAX_SEG ? (size_t)cap : LLOC_HOST_LINES_MAX_SEG;
    size_t n = 0;
    lloc_lines_stats_t st;
    const lloc_status_t rc = lloc_lines_extract(&p->cfg, sc, &p->work, p->seg, capn, &n, &st);
    for (size_t k = 0; k < n; ++k) {
        const lloc_segment_t *g = &p->seg[k];
        double *o = out + k * LLOC_HOST_LINES_SEG_W;
        o[0] = (double)g->p1.x_m;
        o[1] = (double)g->p1.y_m;
        o[2] = (double)g->p2.x_m;
        o[3] = (double)g->p2.y_m;
        o[4] = (double)g->line.angle_rad;
        o[5] = (double)g->line.dist_m;
        o[6] = (double)g->line.cov.aa;
        o[7] = (double)g->line.cov.ab;
        o[8] = (double)g->line.cov.bb;
        o[9] = g->n_points;
        o[10] = g->first_beam;
        o[11] = g->last_beam;
        o[12] = (double)g->threshold_m;
    }
    *n_out = (int)n;
    if (stats != NULL) {
        const uint16_t v[LLOC_HOST_LINES_NSTATS] = {st.n_points, st.n_invalid,         st.n_too_near,
                                                    st.n_too_far,  st.n_groups,        st.n_groups_rejected,
                                                    st.n_short,    st.n_merged,        st.n_full};
        for (int i = 0; i < LLOC_HOST_LINES_NSTATS; ++i) {
            stats[i] = v[i];
        }
    }
    return rc;
}
