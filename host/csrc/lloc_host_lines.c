/*
 * Flat C API over the line extractor for the host tool (ctypes), in doubles whatever the core's
 * lloc_real_t is. Python allocates lloc_host_lines_size() bytes (configuration, scan, scratch) and
 * sets the configuration by parameter name ("lines.n1", ...).
 * A segment comes out as LLOC_HOST_LINES_SEG_W doubles:
 *   x1 y1 x2 y2 psi rho cov_psi_psi cov_psi_rho cov_rho_rho n_points first_beam last_beam threshold
 * and, from lloc_host_lines_extract_moving, its range-offset Jacobian dbias (2 doubles per segment,
 * in a separate array: the 13 columns are also the localizer's segment rows).
 */
#include <stddef.h>
#include <string.h>

#include "lineloc/config.h"
#include "lineloc/lines.h"
#include "lineloc/params.h"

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
int32_t lloc_host_lines_extract_moving(void *h, int n_beams, double start_rad, double inc_rad, const double *range_m,
                                       const uint8_t *status, const double *twist, double *out, double *dbias,
                                       int cap, int *n_out, uint32_t *stats);
double lloc_host_lines_beam_offsets(const void *h, int n_beams, double *offset_s);

typedef struct {
    lloc_config_t cfg;  /* first member: the generic parameter accessors address it */
    lloc_scan_t scan;
    lloc_lines_work_t work;
    lloc_segment_t seg[LLOC_HOST_LINES_MAX_SEG];
} prv_lines_host_t;

size_t lloc_host_lines_size(void) { return sizeof(prv_lines_host_t); }
int lloc_host_lines_seg_width(void) { return LLOC_HOST_LINES_SEG_W; }
int lloc_host_lines_stats_count(void) { return LLOC_HOST_LINES_NSTATS; }
int lloc_host_lines_max_beams(void) { return (int)LLOC_CFG_MAX_BEAMS; }

/* Parameters by name go through the firmware's one parameter table (params.h), via the generic
 * accessors of lloc_host.c: the configuration is the first member of the host struct. */
int32_t lloc_host_param_set(void *h, const char *name, double value);
int32_t lloc_host_param_get(const void *h, const char *name, double *value);

static bool prv_is_lines(const lloc_param_desc_t *d) { return strncmp(d->name, "lines.", 6) == 0; }

int lloc_host_lines_param_count(void)
{
    int n = 0;
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        n += prv_is_lines(lloc_params_at(i)) ? 1 : 0;
    }
    return n;
}

const char *lloc_host_lines_param_name(int k)
{
    for (size_t i = 0; i < lloc_params_count(); ++i) {
        const lloc_param_desc_t *d = lloc_params_at(i);
        if (prv_is_lines(d) && k-- == 0) {
            return d->name;
        }
    }
    return NULL;
}

void lloc_host_lines_defaults(void *h)
{
    prv_lines_host_t *p = h;
    memset(p, 0, sizeof *p);
    lloc_config_default(&p->cfg);
    lloc_lines_work_init(&p->work);
}

int32_t lloc_host_lines_param_set(void *h, const char *name, double value)
{
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    return (d == NULL || !prv_is_lines(d)) ? LLOC_ERR_NOT_FOUND : lloc_host_param_set(h, name, value);
}

int32_t lloc_host_lines_param_get(const void *h, const char *name, double *value)
{
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    return (d == NULL || !prv_is_lines(d)) ? LLOC_ERR_NOT_FOUND : lloc_host_param_get(h, name, value);
}

int32_t lloc_host_lines_validate(const void *h, const char **bad_field)
{
    return lloc_lines_cfg_validate(&((const prv_lines_host_t *)h)->cfg.lines, bad_field);
}

/* The timing model of lines.h: offset_s[i] (may be NULL) = time of beam i after beam 0; returns the
 * reference time after beam 0 (the scan's middle). */
double lloc_host_lines_beam_offsets(const void *h, int n_beams, double *offset_s)
{
    const lloc_lines_cfg_t *c = &((const prv_lines_host_t *)h)->cfg.lines;
    if (n_beams < 1 || n_beams > (int)LLOC_CFG_MAX_BEAMS) {
        return 0.0;
    }
    for (int i = 0; offset_s != NULL && i < n_beams; ++i) {
        offset_s[i] = (double)lloc_lines_beam_offset_s(c, (uint16_t)n_beams, (uint16_t)i);
    }
    return (double)lloc_lines_ref_offset_s(c, (uint16_t)n_beams);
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
    return lloc_host_lines_extract_moving(h, n_beams, start_rad, inc_rad, range_m, status, NULL, out, NULL, cap,
                                          n_out, stats);
}

/* As lloc_host_lines_extract, with the sensor twist (vx_m_s, vy_m_s, w_rad_s; NULL: none) for the
 * de-skew and dbias (may be NULL) receiving 2 doubles per segment (d psi/d b, d rho/d b). */
int32_t lloc_host_lines_extract_moving(void *h, int n_beams, double start_rad, double inc_rad, const double *range_m,
                                       const uint8_t *status, const double *twist, double *out, double *dbias,
                                       int cap, int *n_out, uint32_t *stats)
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
    lloc_lines_twist_t tw;
    if (twist != NULL) {
        tw.vx_m_s = (lloc_real_t)twist[0];
        tw.vy_m_s = (lloc_real_t)twist[1];
        tw.w_rad_s = (lloc_real_t)twist[2];
    }
    const lloc_status_t rc = lloc_lines_extract_moving(&p->cfg.lines, sc, twist != NULL ? &tw : NULL, &p->work,
                                                       p->seg, capn, &n, &st);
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
        if (dbias != NULL) {
            dbias[2u * k] = (double)g->dbias[0];
            dbias[2u * k + 1u] = (double)g->dbias[1];
        }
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
