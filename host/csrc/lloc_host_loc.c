/*
 * Flat C API over the localizer cycle for the host tool (ctypes), in doubles whatever lloc_real_t
 * is. Python allocates lloc_host_loc_size() bytes; the struct begins with lloc_config_t, so the
 * generic parameter accessors of lloc_host.c (lloc_host_param_set/get, the firmware's table) work
 * on it. One step writes one flat row of doubles (layout below, widths from lloc_host_loc_layout):
 *
 *   header (20):  status t_us flags n_segments segments_dropped n_pairs n_updates scan_frac
 *                 x y theta P00 P01 P02 P10 P11 P12 P20 P21 P22
 *   lines stats (9, lloc_lines_stats_t order), match stats (12, lloc_match_stats_t order),
 *   counters (23, lloc_loc_counters_t order),
 *   integ (14): state reasons reloc_status reloc_reason n_hyp bad_ms explained_share nis_mean
 *               best_score second_score best_x best_y best_theta reloc_ops  (lloc_loc_integ_t)
 *   segments  LLOC_LOC_MAX_SEGMENTS x 13: x1 y1 x2 y2 psi rho cov_pp cov_pr cov_rr n_points
 *                                          first_beam last_beam threshold  (robot frame; as lineloc.lines)
 *   pairs     LLOC_LOC_MAX_PAIRS x 17: local map o_ab o_cd d_psi d_rho mahal2 cost exp_psi exp_rho
 *                                       exp_aa exp_ab exp_bb g1x g1y g2x g2y  (as lloc_host_match.c)
 *   updates   LLOC_LOC_MAX_UPDATES x 11: kind result innov0 innov1 S_aa S_ab S_bb nis test_ratio
 *                                         local_idx map_idx
 * Only the rows in use are written. Map rows: x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb (world).
 *
 * The fixed-point core (issue 16, localizer_fx.h): lloc_host_loc_use_fixed(h, 1) before init runs
 * every step through lloc_loc_fx_step instead, and writes the same row, its fixed values converted
 * back (so every host tool -- replay, the demo's metrics, the comparison with the double build --
 * reads both alike). Its inputs are converted as the fixed firmware converts them (app_core_fx.c,
 * docs/fixed-point-misc.md "The app's conversions"): the configuration by lloc_loc_fx_cfg_from_f32,
 * the map by lloc_map_fx_from_map_as, the start pose, set-pose and heading by wire_fx.h, all in the
 * mode of this library's build (PRV_FX_MODE), and a scan whose geometry is an LMS variant's (within
 * binary32 rounding, with its beam count) gets that variant's exact fixed geometry
 * (lloc_sick_geometry_fx, as lloc_sick_decode_b0_fx gives the firmware); any other geometry, which
 * no firmware receives, goes through the host conversion (lloc_fx_scan_from_real). The float
 * library's pose, covariance and segments come back as the firmware's telemetry rounds them
 * (wire_fx.h: once, correctly); the double library's through fixed_real.h, in double. So the float
 * library replays a capture of the fixed posix firmware bit for bit (tests/host/test_sil_fixed.py).
 * The fixed build has no map index (a grid is refused) and no global localization (LOST until a
 * pose is set, as on the F103).
 */
#include <stdbool.h>
#include <string.h>

#include "lineloc/localizer.h"
#include "lineloc/localizer_fx_real.h"
#include "lineloc/map_fx_real.h"
#include "lineloc/sick_lms2xx.h"
#include "lineloc/wire_fx.h"

/* the firmware's conversion mode for this build (app_core_fx.c's PRV_MODE) */
#if defined(LLOC_CFG_REAL_DOUBLE)
#define PRV_FX_MODE LLOC_CFG_FX_EXACT
#else
#define PRV_FX_MODE LLOC_CFG_FX_AS_F32
#endif

#define PRV_HDR_N 20
#define PRV_LSTATS_N 9
#define PRV_MSTATS_N 12
#define PRV_CNT_N 25
#define PRV_INTEG_N 14
#define PRV_SEG_N 13
#define PRV_PAIR_N 17
#define PRV_UPD_N 11
#define PRV_MAPSEG_N ((int)LLOC_MAP_ROW_N)
#define PRV_OFF_INTEG (PRV_HDR_N + PRV_LSTATS_N + PRV_MSTATS_N + PRV_CNT_N)
#define PRV_OFF_SEG (PRV_OFF_INTEG + PRV_INTEG_N)
#define PRV_OFF_PAIR (PRV_OFF_SEG + (int)LLOC_LOC_MAX_SEGMENTS * PRV_SEG_N)
#define PRV_OFF_UPD (PRV_OFF_PAIR + (int)LLOC_LOC_MAX_PAIRS * PRV_PAIR_N)
#define PRV_TOTAL (PRV_OFF_UPD + (int)LLOC_LOC_MAX_UPDATES * PRV_UPD_N)

_Static_assert(sizeof(lloc_loc_counters_t) == PRV_CNT_N * sizeof(uint32_t), "counters layout changed");

size_t lloc_host_loc_size(void);
int lloc_host_loc_layout(int what);
void lloc_host_loc_defaults(void *h);
int32_t lloc_host_loc_init(void *h, const double pose[3], const char **bad_field);
int32_t lloc_host_loc_set_map(void *h, const double *rows, int n, void *seg_buf, size_t seg_buf_bytes,
                              const double *grid5, const uint32_t *start, const uint16_t *ids, size_t n_ids,
                              int *bad_row);
int lloc_host_loc_map(const void *h, double *rows, int cap);
void lloc_host_loc_counters(const void *h, uint32_t out[PRV_CNT_N]);

int32_t lloc_host_loc_set_pose(void *h, double x_m, double y_m, double theta_rad, double sigma_xy_m,
                               double sigma_theta_rad);
int32_t lloc_host_loc_relocalize(void *h);
int32_t lloc_host_loc_use_fixed(void *h, int on);
uint32_t lloc_host_loc_fx_saturations(const void *h);
int32_t lloc_host_loc_step(void *h, uint64_t t_us, uint32_t left_raw, uint32_t right_raw, int n_beams,
                           uint64_t scan_t_us, double start_rad, double inc_rad, const uint16_t *range_mm,
                           const uint8_t *status, int heading_valid, uint64_t heading_t_us, double heading_rad,
                           double heading_var_rad2, double *out);

typedef struct {
    lloc_config_t cfg;  /* first member: the generic parameter accessors address it */
    lloc_localizer_t loc;
    lloc_scan_t scan;
    lloc_loc_diag_t diag;
    lloc_map_t map;     /* staging for lloc_host_loc_set_map */
    lloc_map_grid_t grid; /* the attached map's index (its arrays are the caller's) */
    uint8_t fixed;        /* 1: the fixed-point core (lloc_host_loc_use_fixed) */
    lloc_loc_fx_cfg_t fcfg;
    lloc_localizer_fx_t floc;
    lloc_loc_fx_diag_t fdiag;
    lloc_fx_scan_t fscan;
    lloc_fx_map_t fmap;
} prv_loc_host_t;
_Static_assert(offsetof(prv_loc_host_t, cfg) == 0, "cfg must be the first member");

size_t lloc_host_loc_size(void) { return sizeof(prv_loc_host_t); }

int lloc_host_loc_layout(int what)
{
    switch (what) {
    case 0: return PRV_SEG_N;
    case 1: return PRV_PAIR_N;
    case 2: return PRV_UPD_N;
    case 3: return PRV_LSTATS_N;
    case 4: return PRV_MSTATS_N;
    case 5: return PRV_CNT_N;
    case 6: return (int)LLOC_LOC_MAX_SEGMENTS;
    case 7: return (int)LLOC_LOC_MAX_PAIRS;
    case 8: return (int)LLOC_LOC_MAX_UPDATES;
    case 9: return PRV_MAPSEG_N;
    case 10: return (int)LLOC_CFG_MAX_MAP_LINES;
    case 11: return PRV_HDR_N;
    case 12: return PRV_TOTAL;
    case 13: return (int)LLOC_CFG_MAX_BEAMS;
    case 14: return (int)sizeof(lloc_localizer_t);
    case 15: return (int)sizeof(lloc_loc_diag_t);
    case 16: return PRV_INTEG_N;
    case 17: return (int)sizeof(lloc_segment_t);
    case 18: return (int)LLOC_CFG_MAP_VIEW_LINES;
    case 19: return (int)LLOC_CFG_MAP_STORE_LINES;
    default: return -1;
    }
}

void lloc_host_loc_defaults(void *h)
{
    prv_loc_host_t *p = h;
    memset(p, 0, sizeof *p);
    lloc_config_default(&p->cfg);
}

int32_t lloc_host_loc_init(void *h, const double pose[3], const char **bad_field)
{
    prv_loc_host_t *p = h;
    const lloc_status_t st = lloc_config_validate(&p->cfg, bad_field);
    if (st != LLOC_OK) {
        return st;
    }
    const lloc_pose_t p0 = {(lloc_real_t)pose[0], (lloc_real_t)pose[1], (lloc_real_t)pose[2]};
    const lloc_status_t ist = lloc_loc_init(&p->loc, &p->cfg, &p0);
    if (ist != LLOC_OK || p->fixed == 0u) {
        return ist;
    }
    const lloc_status_t fst = lloc_loc_fx_cfg_from_f32(&p->cfg, PRV_FX_MODE, &p->fcfg, bad_field);
    if (fst != LLOC_OK) {
        return fst;
    }
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    lloc_fx_pose_t fp0;
    if (lloc_fx_pose_from_f32(lloc_fx_f32_bits_of_real(&p0.x_m), lloc_fx_f32_bits_of_real(&p0.y_m),
                              lloc_fx_f32_bits_of_real(&p0.theta_rad), PRV_FX_MODE, &fp0, &fx) != LLOC_OK) {
        if (bad_field != NULL) {
            *bad_field = "pose0";
        }
        return LLOC_ERR_RANGE;  /* beyond the fixed build's +-131 m */
    }
    return lloc_loc_fx_init(&p->floc, &p->fcfg, &fp0);
}

/* The fixed core's saturations since init, all modules (0 in normal operation; the float core: 0). */
uint32_t lloc_host_loc_fx_saturations(const void *h)
{
    const prv_loc_host_t *p = h;
    return p->fixed != 0u ? p->floc.fx_overflow_total : 0u;
}

int32_t lloc_host_loc_use_fixed(void *h, int on)
{
    prv_loc_host_t *p = h;
    p->fixed = on != 0 ? 1u : 0u;
    return LLOC_OK;
}

/*
 * Replace the map: n world rows (x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb), carried into
 * seg_buf (the caller's, n * layout(16) bytes, kept alive with the localizer) as the core stores
 * lines, and attached with its index when grid5 (x0 y0 cell nx ny) is not NULL: start
 * (nx ny + 1 offsets) and ids (n_ids) are the caller's too. *bad_row: the row refused, or -1.
 */
int32_t lloc_host_loc_set_map(void *h, const double *rows, int n, void *seg_buf, size_t seg_buf_bytes,
                              const double *grid5, const uint32_t *start, const uint16_t *ids, size_t n_ids,
                              int *bad_row)
{
    prv_loc_host_t *p = h;
    *bad_row = -1;
    if (n < 0 || (rows == NULL && n > 0) || seg_buf_bytes < (size_t)n * sizeof(lloc_segment_t) ||
        (seg_buf == NULL && n > 0)) {
        return LLOC_ERR_ARG;
    }
    if ((uint32_t)n > LLOC_CFG_MAX_MAP_LINES) {
        return LLOC_ERR_RANGE;  /* this build holds fewer lines */
    }
    lloc_segment_t *segs = seg_buf;
    for (int i = 0; i < n; ++i) {
        lloc_real_t row[LLOC_MAP_ROW_N];
        for (unsigned k = 0; k < LLOC_MAP_ROW_N; ++k) {
            row[k] = (lloc_real_t)rows[i * PRV_MAPSEG_N + (int)k];
        }
        const lloc_status_t st = lloc_map_segment_from_row(row, &segs[i]);
        if (st != LLOC_OK) {
            *bad_row = i;
            return st;
        }
    }
    const lloc_map_grid_t *grid = NULL;
    if (grid5 != NULL) {
        if (start == NULL || ids == NULL || !(grid5[3] >= 1.0 && grid5[3] <= 65535.0) ||
            !(grid5[4] >= 1.0 && grid5[4] <= 65535.0)) {
            return LLOC_ERR_RANGE;
        }
        p->grid.x0_m = (lloc_real_t)grid5[0];
        p->grid.y0_m = (lloc_real_t)grid5[1];
        p->grid.cell_m = (lloc_real_t)grid5[2];
        p->grid.nx = (uint16_t)grid5[3];
        p->grid.ny = (uint16_t)grid5[4];
        p->grid.start = start;
        p->grid.ids = ids;
        if (start[(size_t)p->grid.nx * p->grid.ny] != n_ids) {
            return LLOC_ERR_RANGE;  /* the offsets and the ids disagree */
        }
        grid = &p->grid;
    }
    lloc_map_init(&p->map);
    const lloc_status_t st = lloc_map_attach(&p->map, segs, (uint32_t)n, grid);
    if (st != LLOC_OK) {
        return st;
    }
    if (p->fixed != 0u) {
        if (grid != NULL) {
            return LLOC_ERR_RANGE;  /* the fixed build has no map index */
        }
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        const lloc_status_t cst = lloc_map_fx_from_map_as(&p->map, PRV_FX_MODE, &p->fmap, &fx);
        if (cst != LLOC_OK) {
            return cst;
        }
        const lloc_status_t fst = lloc_loc_fx_set_map(&p->floc, &p->fmap);
        if (fst != LLOC_OK) {
            return fst;
        }
    }
    return lloc_loc_set_map(&p->loc, &p->map);
}

int lloc_host_loc_map(const void *h, double *rows, int cap)
{
    const prv_loc_host_t *p = h;
    const lloc_map_t *m = lloc_loc_map(&p->loc);
    const int n_map = p->fixed != 0u ? (int)p->floc.map.n : (int)m->n;
    int n = 0;
    for (; n < n_map && n < cap; ++n) {
        lloc_segment_t fs;
        if (p->fixed != 0u) {
            lloc_fx_mapline_to_segment(&lloc_map_fx_lines(&p->floc.map)[n], &fs);
        }
        const lloc_segment_t *s = p->fixed != 0u ? &fs : &lloc_map_lines(m)[n];
        double *r = &rows[n * PRV_MAPSEG_N];
        r[0] = (double)s->p1.x_m;
        r[1] = (double)s->p1.y_m;
        r[2] = (double)s->p2.x_m;
        r[3] = (double)s->p2.y_m;
        r[4] = (double)s->line.angle_rad;
        r[5] = (double)s->line.dist_m;
        r[6] = (double)s->line.cov.aa;
        r[7] = (double)s->line.cov.ab;
        r[8] = (double)s->line.cov.bb;
    }
    return n;
}

static void prv_counters(const lloc_loc_counters_t *c, uint32_t *out)
{
    memcpy(out, c, sizeof *c);  /* all uint32_t, in declaration order (asserted above) */
}

void lloc_host_loc_counters(const void *h, uint32_t out[PRV_CNT_N])
{
    const prv_loc_host_t *p = h;
    prv_counters(p->fixed != 0u ? &p->floc.cnt : &p->loc.cnt, out);
}

int32_t lloc_host_loc_set_pose(void *h, double x_m, double y_m, double theta_rad, double sigma_xy_m,
                               double sigma_theta_rad)
{
    prv_loc_host_t *p = h;
    const lloc_pose_t pose = {(lloc_real_t)x_m, (lloc_real_t)y_m, (lloc_real_t)theta_rad};
    const lloc_status_t st = lloc_loc_set_pose(&p->loc, &pose, (lloc_real_t)sigma_xy_m, (lloc_real_t)sigma_theta_rad);
    if (st != LLOC_OK || p->fixed == 0u) {
        return st;
    }
    /* the firmware's set-pose command (app_core_fx.c): the binary32 arguments through wire_fx.h */
    const lloc_real_t a[LLOC_FX_SETPOSE_N] = {pose.x_m, pose.y_m, pose.theta_rad, (lloc_real_t)sigma_xy_m,
                                              (lloc_real_t)sigma_theta_rad};
    uint32_t arg[LLOC_FX_SETPOSE_N];
    for (unsigned i = 0; i < LLOC_FX_SETPOSE_N; ++i) {
        arg[i] = lloc_fx_f32_bits_of_real(&a[i]);
    }
    lloc_fx_pose_t fp;
    lloc_q40_24_t var_xy = 0;
    lloc_q40_24_t var_th = 0;
    uint8_t bad = LLOC_FX_SETPOSE_N;
    const lloc_status_t fst = lloc_fx_set_pose_from_f32(arg, PRV_FX_MODE, &fp, &var_xy, &var_th, &bad);
    return fst != LLOC_OK ? fst : lloc_loc_fx_set_pose(&p->floc, &fp, var_xy, var_th);
}

int32_t lloc_host_loc_relocalize(void *h)
{
    prv_loc_host_t *p = h;
    return p->fixed != 0u ? LLOC_ERR_STATE : lloc_loc_relocalize(&p->loc);  /* no search in the fixed build */
}

static void prv_integ_out(const lloc_loc_integ_t *g, double *o)
{
    const double v[PRV_INTEG_N] = {g->state,
                                   g->reasons,
                                   g->reloc_status,
                                   g->reloc_reason,
                                   g->n_hyp,
                                   g->bad_ms,
                                   (double)g->explained_share,
                                   (double)g->nis_mean,
                                   (double)g->best_score,
                                   (double)g->second_score,
                                   (double)g->best_pose.x_m,
                                   (double)g->best_pose.y_m,
                                   (double)g->best_pose.theta_rad,
                                   g->reloc_ops};
    memcpy(o, v, sizeof v);
}

static void prv_diag_out(const lloc_loc_diag_t *d, double *o)
{
    const double hdr[PRV_HDR_N] = {(double)d->status,     (double)d->t_us,      (double)d->flags,
                                   d->n_segments,         d->segments_dropped,  d->n_pairs,
                                   d->n_updates,          (double)d->scan_frac, (double)d->pose.x_m,
                                   (double)d->pose.y_m,   (double)d->pose.theta_rad,
                                   (double)d->P[0][0],    (double)d->P[0][1],   (double)d->P[0][2],
                                   (double)d->P[1][0],    (double)d->P[1][1],   (double)d->P[1][2],
                                   (double)d->P[2][0],    (double)d->P[2][1],   (double)d->P[2][2]};
    memcpy(o, hdr, sizeof hdr);
    const lloc_lines_stats_t *ls = &d->lines;
    const double lsv[PRV_LSTATS_N] = {ls->n_points, ls->n_invalid, ls->n_too_near, ls->n_too_far, ls->n_groups,
                                      ls->n_groups_rejected, ls->n_short, ls->n_merged, ls->n_full};
    memcpy(o + PRV_HDR_N, lsv, sizeof lsv);
    const lloc_match_stats_t *ms = &d->match;
    const double msv[PRV_MSTATS_N] = {ms->n_local,  ms->n_map,        ms->n_pairs,      ms->local_invalid,
                                      ms->no_candidate, ms->ambiguous, ms->lost_one_to_one, ms->dropped_full,
                                      ms->fail_psi, ms->fail_rho,     ms->fail_overlap, ms->fail_mahal};
    memcpy(o + PRV_HDR_N + PRV_LSTATS_N, msv, sizeof msv);
    uint32_t cnt[PRV_CNT_N];
    prv_counters(&d->counters, cnt);
    for (int i = 0; i < PRV_CNT_N; ++i) {
        o[PRV_HDR_N + PRV_LSTATS_N + PRV_MSTATS_N + i] = cnt[i];
    }
    prv_integ_out(&d->integ, o + PRV_OFF_INTEG);
    for (int k = 0; k < d->n_segments; ++k) {
        const lloc_segment_t *g = &d->seg[k];
        double *r = o + PRV_OFF_SEG + k * PRV_SEG_N;
        r[0] = (double)g->p1.x_m;
        r[1] = (double)g->p1.y_m;
        r[2] = (double)g->p2.x_m;
        r[3] = (double)g->p2.y_m;
        r[4] = (double)g->line.angle_rad;
        r[5] = (double)g->line.dist_m;
        r[6] = (double)g->line.cov.aa;
        r[7] = (double)g->line.cov.ab;
        r[8] = (double)g->line.cov.bb;
        r[9] = g->n_points;
        r[10] = g->first_beam;
        r[11] = g->last_beam;
        r[12] = (double)g->threshold_m;
    }
    for (int k = 0; k < d->n_pairs; ++k) {
        const lloc_match_pair_t *q = &d->pairs[k];
        double *r = o + PRV_OFF_PAIR + k * PRV_PAIR_N;
        r[0] = q->local_idx;
        r[1] = q->map_idx;
        r[2] = (double)q->o_ab_m;
        r[3] = (double)q->o_cd_m;
        r[4] = (double)q->d_psi_rad;
        r[5] = (double)q->d_rho_m;
        r[6] = (double)q->mahal2;
        r[7] = (double)q->cost;
        r[8] = (double)q->expected.angle_rad;
        r[9] = (double)q->expected.dist_m;
        r[10] = (double)q->expected.cov.aa;
        r[11] = (double)q->expected.cov.ab;
        r[12] = (double)q->expected.cov.bb;
        r[13] = (double)q->g1_robot.x_m;
        r[14] = (double)q->g1_robot.y_m;
        r[15] = (double)q->g2_robot.x_m;
        r[16] = (double)q->g2_robot.y_m;
    }
    for (int k = 0; k < d->n_updates; ++k) {
        const lloc_loc_update_t *u = &d->upd[k];
        double *r = o + PRV_OFF_UPD + k * PRV_UPD_N;
        r[0] = u->rec.kind;
        r[1] = u->rec.result;
        r[2] = (double)u->rec.innov[0];
        r[3] = (double)u->rec.innov[1];
        r[4] = (double)u->rec.S.aa;
        r[5] = (double)u->rec.S.ab;
        r[6] = (double)u->rec.S.bb;
        r[7] = (double)u->rec.nis;
        r[8] = (double)u->rec.test_ratio;
        r[9] = u->local_idx;
        r[10] = u->map_idx;
    }
}

/* The pose, the covariance and a segment as the row carries them: the float library rounds each
 * fixed value once to binary32 as the firmware's telemetry does (wire_fx.h), the double library
 * keeps fixed_real.h's double values (finer than binary32: the comparison with the double build). */
static void prv_fx_pose_out(const lloc_fx_pose_t *pose, const lloc_q40_24_t P[3][3], lloc_loc_diag_t *d)
{
#if defined(LLOC_CFG_REAL_DOUBLE)
    lloc_fx_pose_to_real(pose, &d->pose);
    lloc_fx_cov3_to_real(P, &d->P[0][0]);
#else
    lloc_fx_pose_cov_to_real_f32(pose, P, &d->pose, d->P);
#endif
}

static void prv_fx_segment_out(const lloc_fx_segment_t *in, lloc_segment_t *out)
{
    lloc_fx_segment_to_real(in, out);  /* and the fields the telemetry does not carry */
#if !defined(LLOC_CFG_REAL_DOUBLE)
    lloc_fx_segment_to_real_f32(in, out);
#endif
}

/* The fixed cycle's record in the real one's units (then written by prv_diag_out). */
static void prv_fx_rec_to_real(const lloc_ekf_fx_rec_t *f, lloc_ekf_rec_t *r)
{
    const double q24 = 1.0 / 16777216.0;
    memset(r, 0, sizeof *r);
    r->kind = f->kind;
    r->dim = f->dim;
    r->result = f->result;
    r->innov[0] = (lloc_real_t)((double)f->innov[0] * q24 * 1e-3);  /* psi, heading: mrad -> rad */
    r->innov[1] = (lloc_real_t)((double)f->innov[1] * q24 * 1e-3);  /* rho: mm -> m */
    r->S.aa = (lloc_real_t)((double)f->S.aa * q24 * 1e-6);
    r->S.ab = (lloc_real_t)((double)f->S.ab * q24 * 1e-6);
    r->S.bb = (lloc_real_t)((double)f->S.bb * q24 * 1e-6);
    r->nis = (lloc_real_t)((double)f->nis * q24);
    r->test_ratio = (lloc_real_t)((double)f->test_ratio * q24);
}

/* map: the fixed localizer's (the pairs' expected lines are recomputed from it and the pose matched at) */
static void prv_fx_diag_to_real(const lloc_loc_fx_diag_t *f, const lloc_fx_map_t *map, lloc_loc_diag_t *d)
{
    d->t_us = f->t_us;
    d->status = f->status;
    d->flags = f->flags;
    prv_fx_pose_out(&f->pose, f->P, d);
    d->scan_frac = f->scan_frac_q32 == 0xFFFFFFFFu ? LLOC_R(1.0) : (lloc_real_t)((double)f->scan_frac_q32 / 4294967296.0);
    d->n_segments = f->n_segments;
    d->segments_dropped = f->segments_dropped;
    d->n_pairs = f->n_pairs;
    d->n_updates = f->n_updates;
    for (uint16_t k = 0; k < f->n_segments; ++k) {
        prv_fx_segment_out(&f->seg[k], &d->seg[k]);
    }
    for (uint16_t k = 0; k < f->n_pairs; ++k) {
        lloc_match_fx_pair_to_real(&f->pairs[k], &f->match_pose, map, &d->pairs[k]);
    }
    for (uint16_t k = 0; k < f->n_updates; ++k) {
        prv_fx_rec_to_real(&f->upd[k].rec, &d->upd[k].rec);
        d->upd[k].local_idx = f->upd[k].local_idx;
        d->upd[k].map_idx = f->upd[k].map_idx;
    }
    d->lines = f->lines;
    d->match = f->match;
    memset(&d->integ, 0, sizeof d->integ);
    d->integ.state = f->integ_state;
    d->integ.reasons = f->integ_reasons;
    d->integ.bad_ms = f->integ_bad_ms;
    d->integ.explained_share = f->explained_share_q30 < 0 ? LLOC_R(-1.0)
                                                          : (lloc_real_t)((double)f->explained_share_q30 / 1073741824.0);
    d->integ.nis_mean = (lloc_real_t)((double)f->nis_mean_q24 / 16777216.0);
    d->integ.reloc_status = LLOC_RELOC_IDLE;
    d->integ.reloc_reason = f->integ_state == LLOC_INTEG_LOST ? LLOC_RELOC_WHY_NOT_BUILT : LLOC_RELOC_WHY_NONE;
    d->counters = f->counters;
}

/* |v - ref| within 2^-23 |ref|: twice binary32's rounding of ref (a geometry the firmware sent
 * through its SCAN message, or a simulator's exact one) */
static bool prv_near(double v, double ref)
{
    const double d = v - ref;
    const double tol = (ref < 0.0 ? -ref : ref) * (1.0 / 8388608.0);
    return d <= tol && d >= -tol;
}

/* The LMS variant (angle_deg, res_cdeg) whose geometry the scan has, its beam count too: true and
 * the variant's exact fixed geometry (lloc_sick_geometry_fx, what lloc_sick_decode_b0_fx gives the
 * firmware), else false. The variants are those lloc_sick_variant_beams knows. */
static bool prv_sick_geometry(uint16_t n_beams, double start_rad, double inc_rad, lloc_fx_scan_t *out)
{
    static const uint16_t variants[][2] = {{180u, 100u}, {180u, 50u}, {100u, 100u}, {100u, 50u}, {100u, 25u}};
    const double deg = 3.14159265358979323846 / 180.0;
    for (size_t i = 0; i < sizeof variants / sizeof variants[0]; ++i) {
        const uint16_t angle_deg = variants[i][0];
        const uint16_t res_cdeg = variants[i][1];
        if (lloc_sick_variant_beams(angle_deg, res_cdeg) == n_beams &&
            prv_near(start_rad, -0.5 * (double)angle_deg * deg) && prv_near(inc_rad, (double)res_cdeg * 0.01 * deg)) {
            lloc_sick_geometry_fx(angle_deg, res_cdeg, &out->start_bam32, &out->increment_turn_q48);
            return true;
        }
    }
    return false;
}

/* The real scan into the fixed one: ranges and statuses as they are (more than LLOC_CFG_MAX_BEAMS:
 * that many, the count kept for the core to refuse and count), the geometry an LMS variant's or the
 * host conversion's (fixed_real.h). start_rad, inc_rad: the caller's doubles, finite. */
static void prv_scan_to_fx(const lloc_scan_t *in, double start_rad, double inc_rad, lloc_fx_scan_t *out)
{
    const size_t nc = in->n_beams < LLOC_CFG_MAX_BEAMS ? in->n_beams : LLOC_CFG_MAX_BEAMS;
    out->t_us = in->t_us;
    out->n_beams = in->n_beams;
    (void)memcpy(out->range_mm, in->range_mm, nc * sizeof out->range_mm[0]);
    (void)memcpy(out->status, in->status, nc * sizeof out->status[0]);
    if (!prv_sick_geometry(in->n_beams, start_rad, inc_rad, out)) {
        out->start_bam32 = lloc_fx_bam32_from_rad(in->start_angle_rad);
        out->increment_turn_q48 = lloc_fx_turn_q48_from_rad(in->increment_rad);
    }
}

/* The cycle's inputs as app_core_fx.c's prv_input makes them. A scan geometry or a heading the
 * target could not receive (NaN, Inf: its decoders give integers) is refused and counted as the
 * float core counts it; a heading variance beyond Q40.24 is dropped with LLOC_ERR_OVERFLOW as the
 * status of the cycle, as the firmware reports it; the rest of the cycle goes on. */
static int32_t prv_step_fixed(prv_loc_host_t *p, const lloc_loc_input_t *in, double start_rad, double inc_rad,
                              double *out)
{
    const lloc_fx_scan_t *scan = NULL;
    if (in->scan != NULL) {
        if (!lloc_isfinite(in->scan->start_angle_rad) || !lloc_isfinite(in->scan->increment_rad)) {
            p->floc.cnt.scans_bad++;
        } else {
            prv_scan_to_fx(in->scan, start_rad, inc_rad, &p->fscan);
            scan = &p->fscan;
        }
    }
    lloc_loc_input_t hin = *in;
    if (hin.heading_valid != 0u && (!lloc_isfinite(in->heading_rad) || !lloc_isfinite(in->heading_var_rad2))) {
        p->floc.cnt.heading_nonfinite++;
        hin.heading_valid = 0u;
    }
    lloc_loc_fx_input_t fin;
    const lloc_status_t conv = lloc_loc_fx_input_from_f32(&hin, scan, PRV_FX_MODE, &fin);
    const lloc_status_t st = lloc_loc_fx_step(&p->floc, &fin, &p->fdiag);
    if (conv != LLOC_OK && st == LLOC_OK) {
        p->fdiag.status = conv;
    }
    if (out != NULL) {
        prv_fx_diag_to_real(&p->fdiag, &p->floc.map, &p->diag);
        prv_diag_out(&p->diag, out);
    }
    return conv != LLOC_OK ? conv : st;
}

/* n_beams < 0: no scan. More beams than LLOC_CFG_MAX_BEAMS: only that many are copied and the
 * scan keeps its beam count, so the localizer refuses and counts it like the firmware would. */
int32_t lloc_host_loc_step(void *h, uint64_t t_us, uint32_t left_raw, uint32_t right_raw, int n_beams,
                           uint64_t scan_t_us, double start_rad, double inc_rad, const uint16_t *range_mm,
                           const uint8_t *status, int heading_valid, uint64_t heading_t_us, double heading_rad,
                           double heading_var_rad2, double *out)
{
    prv_loc_host_t *p = h;
    lloc_loc_input_t in;
    memset(&in, 0, sizeof in);
    in.t_us = t_us;
    in.left_raw = left_raw;
    in.right_raw = right_raw;
    if (n_beams >= 0) {
        if (n_beams > 0 && (range_mm == NULL || status == NULL)) {
            return LLOC_ERR_ARG;
        }
        lloc_scan_t *sc = &p->scan;
        const int nc = n_beams < (int)LLOC_CFG_MAX_BEAMS ? n_beams : (int)LLOC_CFG_MAX_BEAMS;
        sc->t_us = (uint32_t)scan_t_us;  /* the localizer restores the 64-bit time */
        sc->n_beams = (uint16_t)(n_beams > 0xFFFF ? 0xFFFF : n_beams);
        sc->start_angle_rad = (lloc_real_t)start_rad;
        sc->increment_rad = (lloc_real_t)inc_rad;
        if (nc > 0) {
            memcpy(sc->range_mm, range_mm, (size_t)nc * sizeof sc->range_mm[0]);
            memcpy(sc->status, status, (size_t)nc * sizeof sc->status[0]);
        }
        in.scan = sc;
    }
    in.heading_valid = heading_valid != 0 ? 1u : 0u;
    in.heading_t_us = heading_t_us;
    in.heading_rad = (lloc_real_t)heading_rad;
    in.heading_var_rad2 = (lloc_real_t)heading_var_rad2;
    if (p->fixed != 0u) {
        return prv_step_fixed(p, &in, start_rad, inc_rad, out);
    }
    const lloc_status_t st = lloc_loc_step(&p->loc, &in, &p->diag);
    if (out != NULL) {
        prv_diag_out(&p->diag, out);
    }
    return st;
}
