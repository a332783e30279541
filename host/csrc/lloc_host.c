/*
 * Flat C API over the core for the host tool (ctypes). Layout-independent: Python allocates an
 * opaque buffer of lloc_host_ekf_size() bytes and talks in doubles, whatever the core's
 * lloc_real_t is. Only this file knows both worlds; the core stays free of host concerns.
 */
#include <stddef.h>
#include <string.h>

#include "lineloc/config.h"
#include <math.h>

#include "lineloc/ekf.h"
#include "lineloc/params.h"

/* Exported symbols: declared here to satisfy -Wmissing-prototypes. */
size_t lloc_host_ekf_size(void);
int lloc_host_real_size(void);
const char *lloc_host_status_str(int32_t st);
int lloc_host_param_count(void);
const char *lloc_host_param_name(int i);
const char *lloc_host_param_unit(int i);
int32_t lloc_host_param_info(int i, double out[6]);
const char *lloc_host_param_desc(int i);
const char *lloc_host_param_type_name(int i);
int32_t lloc_host_param_check(int i, double value);
int lloc_host_param_restart(int i);
void lloc_host_defaults(void *h);
int32_t lloc_host_param_set(void *h, const char *name, double value);
int32_t lloc_host_param_get(const void *h, const char *name, double *value);
int32_t lloc_host_validate(const void *h, const char **bad_field);
int32_t lloc_host_ekf_init(void *h, const double pose[3]);
int32_t lloc_host_ekf_set_state(void *h, const double x[3], const double *P9);
void lloc_host_ekf_state(const void *h, double x[3], double P9[9]);
void lloc_host_ekf_stats(const void *h, uint32_t out[7]);
void lloc_host_ekf_gates(const void *h, double out[2]);
int32_t lloc_host_ekf_predict(void *h, double dl, double dr, double dt);
int32_t lloc_host_ekf_update_line(void *h, const double meas[5], const double map[5], double rec[9]);
int32_t lloc_host_ekf_update_heading(void *h, double heading, double var, double rec[9]);
void lloc_host_motion(int mode, double track, const double x[3], double dl, double dr, double xo[3],
                      double A9[9], double W6[6]);
void lloc_host_line_expected(const double x[3], const double map[5], double out[5], double H6[6]);
double lloc_host_chi2_quantile(unsigned dof, double p);
int32_t lloc_host_ekf_set_map(void *h, const double *rows, int n, const double *anchor12, int *bad_row);
int lloc_host_ekf_map(const void *h, double *rows, int cap, double anchor13[13]);
int32_t lloc_host_ekf_update_map_line(void *h, const double meas[5], int map_idx, double rec[9]);
int lloc_host_ekf_consider(const void *h, int which, int map_idx, double out9[9]);
void lloc_host_ekf_consider_reset(void *h, int anchor_on);
void lloc_host_ekf_consider_anchor(void *h);
void lloc_host_ekf_world_cov(const void *h, double P9[9]);
void lloc_host_ekf_consider_info(const void *h, uint32_t out[5]);

/* Every host struct starts with the configuration, so the parameter accessors serve them all. */
typedef struct {
    lloc_config_t cfg;
    lloc_ekf_t ekf;
    lloc_map_t map;  /* the map lloc_host_ekf_update_map_line fuses against (lloc_host_ekf_set_map) */
} prv_host_t;
_Static_assert(offsetof(prv_host_t, cfg) == 0, "cfg must be the first member");

size_t lloc_host_ekf_size(void) { return sizeof(prv_host_t); }
int lloc_host_real_size(void) { return (int)sizeof(lloc_real_t); }
const char *lloc_host_status_str(int32_t st) { return lloc_status_str(st); }

/* ---- parameters by name: the firmware's own table (params.h) ------------------------------- */
int lloc_host_param_count(void) { return (int)lloc_params_count(); }

static const lloc_param_desc_t *prv_at(int i) { return i >= 0 ? lloc_params_at((size_t)i) : NULL; }

const char *lloc_host_param_name(int i)
{
    const lloc_param_desc_t *d = prv_at(i);
    return d != NULL ? d->name : NULL;
}

const char *lloc_host_param_unit(int i)
{
    const lloc_param_desc_t *d = prv_at(i);
    return d != NULL ? d->unit : NULL;
}

/* The row's one-line meaning ("" never: every row has one), NULL past the end. */
const char *lloc_host_param_desc(int i)
{
    const lloc_param_desc_t *d = prv_at(i);
    return d != NULL ? d->desc : NULL;
}

/* "real", "u8", "i8", "u32"; NULL past the end. */
const char *lloc_host_param_type_name(int i)
{
    const lloc_param_desc_t *d = prv_at(i);
    return d != NULL ? lloc_params_type_str(d->type) : NULL;
}

/* 1 when row i takes effect at the next start (lloc_params_needs_restart), 0 when live, -1 past
 * the end. */
int lloc_host_param_restart(int i)
{
    const lloc_param_desc_t *d = prv_at(i);
    return d == NULL ? -1 : (lloc_params_needs_restart(d) ? 1 : 0);
}

static double prv_num(uint8_t type, lloc_param_num_t n)
{
    switch (type) {
    case LLOC_PARAM_REAL: return (double)n.r;
    case LLOC_PARAM_I8: return (double)n.i32;
    default: return (double)n.u32;
    }
}

/* id, type, min, max, default and whether the lower bound is exclusive, for host tools. */
int32_t lloc_host_param_info(int i, double out[6])
{
    const lloc_param_desc_t *d = prv_at(i);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    out[0] = d->id;
    out[1] = d->type;
    out[2] = prv_num(d->type, d->min);
    out[3] = prv_num(d->type, d->max);
    out[4] = prv_num(d->type, d->def);
    out[5] = d->min_excl ? 1.0 : 0.0;
    return LLOC_OK;
}

void lloc_host_defaults(void *h)
{
    prv_host_t *p = h;
    memset(p, 0, sizeof *p);
    lloc_config_default(&p->cfg);
}

/*
 * A double as a value of row d, before any check of the row: NaN/Inf is LLOC_ERR_NONFINITE; for an
 * integer row a fraction is LLOC_ERR_FORMAT (as the firmware answers a CAN SET) and a value outside
 * the row's C type LLOC_ERR_RANGE, both before the cast (which would be undefined).
 */
static lloc_status_t prv_value(const lloc_param_desc_t *d, double value, lloc_param_value_t *v)
{
    if (!isfinite(value)) {
        return LLOC_ERR_NONFINITE;
    }
    if (d->type == LLOC_PARAM_REAL) {
        *v = lloc_param_real((lloc_real_t)value);
        return LLOC_OK;
    }
    const double lo = d->type == LLOC_PARAM_I8 ? -128.0 : 0.0;
    const double hi = d->type == LLOC_PARAM_U32 ? 4294967295.0 : (d->type == LLOC_PARAM_U8 ? 255.0 : 127.0);
    if (floor(value) != value) {
        return LLOC_ERR_FORMAT;
    }
    if (value < lo || value > hi) {
        return LLOC_ERR_RANGE;
    }
    if (d->type == LLOC_PARAM_I8) {
        *v = lloc_param_i8((int8_t)value);
    } else if (d->type == LLOC_PARAM_U8) {
        *v = lloc_param_u8((uint8_t)value);
    } else {
        *v = lloc_param_u32((uint32_t)value);
    }
    return LLOC_OK;
}

/* Check one value against row i alone, exactly as the firmware does (prv_value, then
 * lloc_params_check). LLOC_ERR_NOT_FOUND past the end. */
int32_t lloc_host_param_check(int i, double value)
{
    const lloc_param_desc_t *d = prv_at(i);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    lloc_param_value_t v;
    const lloc_status_t st = prv_value(d, value, &v);
    return st != LLOC_OK ? st : lloc_params_check(d, &v);
}

/* Range-checks the one value against its table row and stores it. The whole configuration is
 * validated by lloc_host_validate / lloc_host_ekf_init, so several fields can change together.
 * Any refusal of a value for an integer row (NaN, a fraction, outside the type) is LLOC_ERR_RANGE
 * here; a real row's NaN/Inf is LLOC_ERR_NONFINITE. */
int32_t lloc_host_param_set(void *h, const char *name, double value)
{
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    lloc_param_value_t v;
    lloc_status_t st = prv_value(d, value, &v);
    if (st != LLOC_OK) {
        return d->type == LLOC_PARAM_REAL ? st : LLOC_ERR_RANGE;
    }
    st = lloc_params_check(d, &v);
    if (st != LLOC_OK) {
        return st;
    }
    lloc_params_poke((lloc_config_t *)h, d, &v);  /* cfg is the first member */
    return LLOC_OK;
}

int32_t lloc_host_param_get(const void *h, const char *name, double *value)
{
    const lloc_param_desc_t *d = lloc_params_by_name(name);
    lloc_param_value_t v;
    if (d == NULL) {
        return LLOC_ERR_NOT_FOUND;
    }
    const lloc_status_t st = lloc_params_get((const lloc_config_t *)h, d->id, &v);
    if (st == LLOC_OK) {
        *value = prv_num(v.type, v.v);
    }
    return st;
}

int32_t lloc_host_validate(const void *h, const char **bad_field)
{
    return lloc_config_validate(&((const prv_host_t *)h)->cfg, bad_field);
}

/* ---- filter -------------------------------------------------------------------------------- */
static lloc_real_t prv_r(double v) { return (lloc_real_t)v; }

static void prv_line_in(const double v[5], lloc_nline_t *l)
{
    l->angle_rad = prv_r(v[0]);
    l->dist_m = prv_r(v[1]);
    l->cov.aa = prv_r(v[2]);
    l->cov.ab = prv_r(v[3]);
    l->cov.bb = prv_r(v[4]);
}

static void prv_rec_out(const lloc_ekf_rec_t *r, double out[9])
{
    if (out == NULL) {
        return;
    }
    out[0] = r->result;
    out[1] = (double)r->innov[0];
    out[2] = (double)r->innov[1];
    out[3] = (double)r->S.aa;
    out[4] = (double)r->S.ab;
    out[5] = (double)r->S.bb;
    out[6] = (double)r->nis;
    out[7] = (double)r->test_ratio;
    out[8] = r->kind;
}

int32_t lloc_host_ekf_init(void *h, const double pose[3])
{
    prv_host_t *p = h;
    const lloc_pose_t p0 = {prv_r(pose[0]), prv_r(pose[1]), prv_r(pose[2])};
    return lloc_ekf_init(&p->ekf, &p->cfg.ekf, p->cfg.odom.track_m, &p0);
}

int32_t lloc_host_ekf_set_state(void *h, const double x[3], const double *P9)
{
    prv_host_t *p = h;
    const lloc_pose_t ps = {prv_r(x[0]), prv_r(x[1]), prv_r(x[2])};
    if (P9 == NULL) {
        return lloc_ekf_set_state(&p->ekf, &ps, NULL);
    }
    lloc_real_t P[9];
    for (int i = 0; i < 9; ++i) {
        P[i] = prv_r(P9[i]);
    }
    return lloc_ekf_set_state(&p->ekf, &ps, P);
}

void lloc_host_ekf_state(const void *h, double x[3], double P9[9])
{
    const prv_host_t *p = h;
    for (int i = 0; i < 3; ++i) {
        x[i] = (double)p->ekf.x[i];
        for (int j = 0; j < 3; ++j) {
            P9[i * 3 + j] = (double)p->ekf.P[i][j];
        }
    }
}

void lloc_host_ekf_stats(const void *h, uint32_t out[7])
{
    const lloc_ekf_stats_t *s = &((const prv_host_t *)h)->ekf.stats;
    out[0] = s->predicts;
    out[1] = s->line_fused;
    out[2] = s->line_gated;
    out[3] = s->heading_fused;
    out[4] = s->heading_gated;
    out[5] = s->rejected_nonfinite;
    out[6] = s->rejected_not_pd;
}

void lloc_host_ekf_gates(const void *h, double out[2])
{
    const prv_host_t *p = h;
    out[0] = (double)p->ekf.gate_chi2_1;
    out[1] = (double)p->ekf.gate_chi2_2;
}

int32_t lloc_host_ekf_predict(void *h, double dl, double dr, double dt)
{
    prv_host_t *p = h;
    const lloc_odom_delta_t d = {prv_r(dl), prv_r(dr), prv_r(0.5 * (dl + dr)),
                                 prv_r((dr - dl) / (double)p->cfg.odom.track_m), prv_r(dt)};
    return lloc_ekf_predict(&p->ekf, &d);
}

int32_t lloc_host_ekf_update_line(void *h, const double meas[5], const double map[5], double rec[9])
{
    lloc_nline_t m;
    lloc_nline_t g;
    lloc_ekf_rec_t r;
    memset(&r, 0, sizeof r);
    prv_line_in(meas, &m);
    prv_line_in(map, &g);
    const lloc_status_t st = lloc_ekf_update_line(&((prv_host_t *)h)->ekf, &m, &g, &r);
    prv_rec_out(&r, rec);
    return st;
}

int32_t lloc_host_ekf_update_heading(void *h, double heading, double var, double rec[9])
{
    lloc_ekf_rec_t r;
    memset(&r, 0, sizeof r);
    const lloc_status_t st = lloc_ekf_update_heading(&((prv_host_t *)h)->ekf, prv_r(heading), prv_r(var), &r);
    prv_rec_out(&r, rec);
    return st;
}

void lloc_host_motion(int mode, double track, const double x[3], double dl, double dr, double xo[3],
                      double A9[9], double W6[6])
{
    const lloc_real_t xi[3] = {prv_r(x[0]), prv_r(x[1]), prv_r(x[2])};
    lloc_real_t xr[3];
    lloc_real_t A[3][3];
    lloc_real_t W[3][2];
    lloc_ekf_motion((uint8_t)mode, prv_r(track), xi, prv_r(dl), prv_r(dr), xr, A, W);
    for (int i = 0; i < 3; ++i) {
        xo[i] = (double)xr[i];
        for (int j = 0; j < 3; ++j) {
            A9[i * 3 + j] = (double)A[i][j];
        }
        W6[i * 2] = (double)W[i][0];
        W6[i * 2 + 1] = (double)W[i][1];
    }
}

void lloc_host_line_expected(const double x[3], const double map[5], double out[5], double H6[6])
{
    const lloc_real_t xi[3] = {prv_r(x[0]), prv_r(x[1]), prv_r(x[2])};
    lloc_nline_t g;
    lloc_nline_t e;
    lloc_real_t H[2][3];
    prv_line_in(map, &g);
    lloc_ekf_line_expected(xi, &g, &e, H);
    out[0] = (double)e.angle_rad;
    out[1] = (double)e.dist_m;
    out[2] = (double)e.cov.aa;
    out[3] = (double)e.cov.ab;
    out[4] = (double)e.cov.bb;
    for (int i = 0; i < 6; ++i) {
        H6[i] = (double)H[i / 3][i % 3];
    }
}

double lloc_host_chi2_quantile(unsigned dof, double p) { return (double)lloc_chi2_quantile(dof, prv_r(p)); }

/* ---- the map and the consider states (docs/ekf.md §3.1) ------------------------------------ */
#define PRV_MAPSEG_N ((int)LLOC_MAP_ROW_N)

/*
 * Replace the filter's map: n world rows x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb (as
 * lloc_host_loc_set_map), each through lloc_map_add (stored canonical). anchor12 (NULL: not
 * anchored) = anchor pose x y theta, then its P row-major: the map is marked anchored with it, as
 * lloc_map_build_anchored leaves it. The consider states are not touched: call
 * lloc_host_ekf_consider_reset / _anchor as the localizer would. *bad_row: the refused row or -1;
 * on any error the map is left empty.
 */
int32_t lloc_host_ekf_set_map(void *h, const double *rows, int n, const double *anchor12, int *bad_row)
{
    prv_host_t *p = h;
    *bad_row = -1;
    if (n < 0 || (rows == NULL && n > 0)) {
        return LLOC_ERR_ARG;
    }
    lloc_map_init(&p->map);
    for (int i = 0; i < n; ++i) {
        lloc_real_t row[LLOC_MAP_ROW_N];
        for (unsigned k = 0; k < LLOC_MAP_ROW_N; ++k) {
            row[k] = prv_r(rows[i * PRV_MAPSEG_N + (int)k]);
        }
        const lloc_status_t st = lloc_map_add_row(&p->map, row);
        if (st != LLOC_OK) {
            *bad_row = i;
            lloc_map_init(&p->map);  /* no half map */
            return st;
        }
    }
    if (anchor12 != NULL) {
        for (int i = 0; i < 12; ++i) {
            if (!isfinite(anchor12[i])) {
                lloc_map_init(&p->map);
                return LLOC_ERR_NONFINITE;
            }
        }
        p->map.anchor.on = 1u;
        p->map.anchor.pose.x_m = prv_r(anchor12[0]);
        p->map.anchor.pose.y_m = prv_r(anchor12[1]);
        p->map.anchor.pose.theta_rad = prv_r(anchor12[2]);
        for (int i = 0; i < 9; ++i) {
            p->map.anchor.P[i / 3][i % 3] = prv_r(anchor12[3 + i]);
        }
    }
    return LLOC_OK;
}

/* The stored map (rows as lloc_host_ekf_set_map, up to cap) and its anchor (anchor13, may be
 * NULL: on (0/1), pose x y theta, P row-major; zero when not anchored). Returns the rows written;
 * with rows NULL only the number of lines in the map. */
int lloc_host_ekf_map(const void *h, double *rows, int cap, double anchor13[13])
{
    const lloc_map_t *m = &((const prv_host_t *)h)->map;
    if (rows == NULL) {
        return (int)m->n;
    }
    int n = 0;
    for (; n < (int)m->n && n < cap; ++n) {
        const lloc_segment_t *sg = &lloc_map_lines(m)[n];
        const double v[PRV_MAPSEG_N] = {(double)sg->p1.x_m, (double)sg->p1.y_m, (double)sg->p2.x_m,
                                        (double)sg->p2.y_m, (double)sg->line.angle_rad,
                                        (double)sg->line.dist_m, (double)sg->line.cov.aa,
                                        (double)sg->line.cov.ab, (double)sg->line.cov.bb};
        memcpy(&rows[n * PRV_MAPSEG_N], v, sizeof v);
    }
    if (anchor13 != NULL) {
        const lloc_map_anchor_t *a = &m->anchor;
        const int on = a->on != 0u;
        anchor13[0] = on ? 1.0 : 0.0;
        anchor13[1] = on ? (double)a->pose.x_m : 0.0;
        anchor13[2] = on ? (double)a->pose.y_m : 0.0;
        anchor13[3] = on ? (double)a->pose.theta_rad : 0.0;
        for (int i = 0; i < 9; ++i) {
            anchor13[4 + i] = on ? (double)a->P[i / 3][i % 3] : 0.0;
        }
    }
    return n;
}

int32_t lloc_host_ekf_update_map_line(void *h, const double meas[5], int map_idx, double rec[9])
{
    prv_host_t *p = h;
    lloc_nline_t m;
    lloc_ekf_rec_t r;
    memset(&r, 0, sizeof r);
    if (map_idx < 0 || map_idx > 0xFFFF) {
        r.kind = LLOC_MEAS_LINE;
        r.dim = 2u;
        r.result = (int16_t)LLOC_ERR_ARG;
        prv_rec_out(&r, rec);
        return LLOC_ERR_ARG;
    }
    prv_line_in(meas, &m);
    const lloc_status_t st = lloc_ekf_update_map_line(&p->ekf, &m, &p->map, (uint16_t)map_idx, &r);
    prv_rec_out(&r, rec);
    return st;
}

/*
 * One consider cross-covariance, row-major 3 x cols: which 0 = odo_C (cov(pose error, (scale_l,
 * scale_r, track)), 3x3), 1 = anchor_C (3x3), 2 = the slot of map line map_idx (3x2, 6 values).
 * Returns the number of values written, or 0 (out zeroed: no slot for map_idx, anchor off) and
 * -1 for a bad which.
 */
int lloc_host_ekf_consider(const void *h, int which, int map_idx, double out9[9])
{
    const lloc_ekf_consider_t *cs = &((const prv_host_t *)h)->ekf.cs;
    memset(out9, 0, 9 * sizeof out9[0]);
    if (which == 0 || (which == 1 && cs->anchor_on != 0u)) {
        for (int i = 0; i < 9; ++i) {
            out9[i] = (double)(which == 0 ? cs->odo_C : cs->anchor_C)[i / 3][i % 3];
        }
        return 9;
    }
    if (which == 1) {
        return 0;
    }
    if (which != 2) {
        return -1;
    }
    for (size_t k = 0; k < LLOC_CFG_EKF_CONSIDER_SLOTS; ++k) {
        if (cs->slots.map_idx[k] != LLOC_EKF_SLOT_FREE && (int)cs->slots.map_idx[k] == map_idx) {
            for (int i = 0; i < 6; ++i) {
                out9[i] = (double)cs->slot_C[k][i / 2][i % 2];
            }
            return 6;
        }
    }
    return 0;
}

/* A new map (lloc_ekf_consider_reset): with anchor_on, the stored map's anchor (a map placed
 * elsewhere); the state is then taken as in its frame. */
void lloc_host_ekf_consider_reset(void *h, int anchor_on)
{
    prv_host_t *p = h;
    lloc_ekf_consider_reset(&p->ekf, anchor_on != 0 ? &p->map.anchor : NULL);
}

/* The stored (anchored) map was just placed from the current estimate: the state moves into its
 * frame (lloc_ekf_consider_anchor). */
void lloc_host_ekf_consider_anchor(void *h)
{
    prv_host_t *p = h;
    lloc_ekf_consider_anchor(&p->ekf, &p->map.anchor);
}

/* lloc_ekf_world_cov, row-major. */
void lloc_host_ekf_world_cov(const void *h, double P9[9])
{
    lloc_real_t Pw[LLOC_NX][LLOC_NX];
    lloc_ekf_world_cov(&((const prv_host_t *)h)->ekf, Pw);
    for (int i = 0; i < 9; ++i) {
        P9[i] = (double)Pw[i / 3][i % 3];
    }
}

/* anchor_on, stamp, consider_evicted, slots in use, slot capacity. */
void lloc_host_ekf_consider_info(const void *h, uint32_t out[5])
{
    const lloc_ekf_t *e = &((const prv_host_t *)h)->ekf;
    uint32_t used = 0;
    for (size_t k = 0; k < LLOC_CFG_EKF_CONSIDER_SLOTS; ++k) {
        used += e->cs.slots.map_idx[k] != LLOC_EKF_SLOT_FREE ? 1u : 0u;
    }
    out[0] = e->cs.anchor_on;
    out[1] = e->cs.slots.stamp;
    out[2] = e->stats.consider_evicted;
    out[3] = used;
    out[4] = (uint32_t)LLOC_CFG_EKF_CONSIDER_SLOTS;
}
