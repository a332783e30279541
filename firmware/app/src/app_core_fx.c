/* app_core.h for the fixed-point localizer, lloc_localizer_fx_t (LLOC_CFG_FIXED 1; docs/app.md,
 * "The core: float or fixed point"). The app keeps lloc_config_t as the parameter store's master
 * copy and the float build's units on its links; this file converts between them and the core's
 * fixed units, and is the only app file that does.
 *
 * The conversions are the integer-only ones of wire_fx.h and cfg_fx.h (docs/fixed-point-misc.md,
 * "The app's conversions"): a float is handled as its bit pattern, no floating-point operation and
 * no soft-float helper. They give what the host conversions (localizer_fx_real.h, map_fx_real.h)
 * give in this build (mode PRV_MODE) but for the chi-square gates and the deliberate differences
 * docs/app.md lists. The scan arrives in the fixed type (lloc_sick_decode_b0_fx): no conversion. */
#include "app_core.h"

#if LLOC_CFG_FIXED

#include <stddef.h>
#include <string.h>

#include "lineloc/wire_fx.h"

#if LLOC_CFG_RELOC
#error "the fixed core has no global localization: build it with LLOC_CFG_RELOC 0"
#endif

/* the host conversion this build's integer ones reproduce: the float build's, or the double
 * build's on the same binary32 values */
#if defined(LLOC_CFG_REAL_DOUBLE)
#define PRV_MODE LLOC_CFG_FX_EXACT
#else
#define PRV_MODE LLOC_CFG_FX_AS_F32
#endif

/* ---- binary32 as bit patterns ---------------------------------------------------------------- */

static uint32_t prv_bits(lloc_real_t v) { return lloc_fx_f32_bits_of_real(&v); }

/* the float with these bits (a copy, no arithmetic) */
static float prv_f32(uint32_t bits)
{
    float f;
    (void)memcpy(&f, &bits, sizeof f);
    return f;
}

/* |v| <= the positive finite binary32 limit, compared as bit patterns (NaN is not) */
static bool prv_abs_le(lloc_real_t v, lloc_real_t limit)
{
    return (prv_bits(v) & 0x7FFFFFFFu) <= prv_bits(limit);
}

/* v 2^e of the binary32 v (exact: the exponent only), 0 for a zero or a result beyond the normal
 * range (never reached: the callers' values are far inside it) */
static uint32_t prv_f32_scale2(uint32_t bits, int e)
{
    const int32_t ex = (int32_t)((bits >> 23) & 0xFFu);
    const int32_t nx = ex + e;
    if (ex == 0 || ex == 255 || nx <= 0 || nx >= 255) {
        return ex == 255 ? bits : 0u;
    }
    return (bits & 0x807FFFFFu) | ((uint32_t)nx << 23);
}

/* an angle step in turns Q16.48 as binary32 rad: q 2 pi / 2^48 = (q / 2^16) pi / 2^31, the BAM32
 * conversion of q / 2^k (rounded, below 2^31) scaled by 2^(k - 16) in the exponent: correctly
 * rounded but within 2^-31 relative of a rounding tie. q >= 0 (the SICK steps: 0.25 to 1 deg). */
static uint32_t prv_f32_rad_from_turn_q48(lloc_q16_48_t q)
{
    if (q <= 0) {
        return 0u;
    }
    int k = 0;
    uint64_t u = (uint64_t)q;
    while ((u >> k) >= 0x40000000u) {
        k++;
    }
    const uint64_t half = k > 0 ? (uint64_t)1u << (k - 1) : 0u;
    const lloc_bam32_t a = (lloc_bam32_t)((u + half) >> k);
    return prv_f32_scale2(lloc_fx_f32_bits_rad_from_bam32(a), k - 16);
}

/* Q40.24 milli-units (mrad, mm) as binary32 units (rad, m): v / (1000 2^14) / 2^10 */
static float prv_milli(lloc_q40_24_t v) { return prv_f32(prv_f32_scale2(lloc_fx_f32_bits_m_from_mm_q14(v), -10)); }

/* Q40.24 squared milli-units (mrad^2, mrad mm, mm^2) as units */
static float prv_micro(lloc_q40_24_t v) { return prv_f32(lloc_fx_f32_bits_from_q40_24_milli(v)); }

/* Q40.24 plain numbers (NIS, ratios), Q2.30 shares, Q32.32 */
static float prv_q(int64_t v, int frac) { return prv_f32(lloc_fx_f32_bits_from_q(v, frac)); }

/* ---- the conversions ----------------------------------------------------------------------- */

static lloc_status_t prv_cfg_to_fx(const lloc_config_t *in, lloc_loc_fx_cfg_t *out, const char **bad_field)
{
    return lloc_loc_fx_cfg_from_f32(in, PRV_MODE, out, bad_field);
}

/* the start pose of cfg; LLOC_ERR_RANGE beyond what the fixed pose holds */
static lloc_status_t prv_pose0_to_fx(const lloc_config_t *cfg, lloc_fx_pose_t *out)
{
    lloc_fx_stats_t fx = {0u, 0u};
    const lloc_status_t st = lloc_fx_pose_from_f32(prv_bits(cfg->app.x0_m), prv_bits(cfg->app.y0_m),
                                                   prv_bits(cfg->app.theta0_rad), PRV_MODE, out, &fx);
    return st == LLOC_OK ? LLOC_OK : LLOC_ERR_RANGE;
}

/* ---- configuration ------------------------------------------------------------------------ */

const lloc_config_t *lloc_app_core_cfg(const lloc_app_t *app) { return &app->run_cfg; }

lloc_status_t lloc_app_core_cfg_check(const lloc_config_t *cfg, const char **bad_field)
{
    lloc_loc_fx_cfg_t fx;  /* a throwaway local: no second copy of the 440 B configuration on the stack chain */
    const lloc_status_t st = lloc_loc_fx_cfg_from_f32_into(cfg, PRV_MODE, &fx, bad_field);
    if (st != LLOC_OK) {
        return st;
    }
    /* the start pose too: the fixed world is +-131 m (the float build takes LLOC_APP_MAX_POSE0_M) */
    const bool x_ok = prv_abs_le(cfg->app.x0_m, LLOC_APP_CORE_MAX_XY_M);
    if (!x_ok || !prv_abs_le(cfg->app.y0_m, LLOC_APP_CORE_MAX_XY_M)) {
        if (bad_field != NULL) {
            *bad_field = x_ok ? "app.y0_m" : "app.x0_m";
        }
        return LLOC_ERR_RANGE;
    }
    return LLOC_OK;
}

lloc_status_t lloc_app_core_init(lloc_app_t *app, const lloc_config_t *cfg)
{
    lloc_loc_fx_cfg_t fx;  /* a throwaway local: no second copy of the 440 B configuration on the stack chain */
    lloc_status_t st = lloc_loc_fx_cfg_from_f32_into(cfg, PRV_MODE, &fx, NULL);
    lloc_fx_pose_t p0;
    if (st == LLOC_OK) {
        st = prv_pose0_to_fx(cfg, &p0);
    }
    if (st == LLOC_OK) {
        st = lloc_loc_fx_init(&app->loc, &fx, &p0);
    }
    if (st == LLOC_OK) {
        app->run_cfg = *cfg;
    }
    return st;
}

lloc_status_t lloc_app_core_set_cfg(lloc_app_t *app, const lloc_config_t *run)
{
    /* in place: the EKF and the monitor hold pointers into loc.cfg, which the conversion writes on
     * success only (no local copy: this is the image's deepest stack chain); the fields derived
     * from the restart-only parameters are those of the start (run keeps them) */
    const lloc_status_t st = prv_cfg_to_fx(run, &app->loc.cfg, NULL);
    if (st != LLOC_OK) {
        return st;  /* the core keeps the configuration it has */
    }
    app->run_cfg = *run;
    return LLOC_OK;
}

/* ---- map, pose, commands ------------------------------------------------------------------ */

lloc_status_t lloc_app_core_set_map(lloc_app_t *app, const lloc_map_t *map)
{
    lloc_status_t st = map->grid != NULL ? LLOC_ERR_RANGE : LLOC_OK;  /* no map index in the fixed core */
    if (st == LLOC_OK) {
        lloc_fx_stats_t fx = {0u, 0u};
        st = lloc_map_fx_from_map_as(map, PRV_MODE, &app->loc.map, &fx);  /* in place; emptied on error */
    }
    if (st != LLOC_OK) {
        lloc_map_fx_init(&app->loc.map);
    }
    const lloc_status_t set = lloc_loc_fx_set_map(&app->loc, &app->loc.map);  /* resets the consider states */
    return st != LLOC_OK ? st : set;
}

#if LLOC_CFG_MAP_STORE
lloc_status_t lloc_app_core_use_stored(lloc_app_t *app, const lloc_map_store_t *ms)
{
    /* a real map that only attaches the bank's lines (its own store stays unused; posix only:
     * no fixed-point target has a map store yet) */
    lloc_map_t view;
    lloc_map_init(&view);
    const lloc_status_t st = lloc_map_store_attach(ms, &view);
    return st != LLOC_OK ? st : lloc_app_core_set_map(app, &view);
}

void lloc_app_core_clear_map(lloc_app_t *app)
{
    lloc_map_fx_init(&app->loc.map);
    if (lloc_loc_fx_set_map(&app->loc, &app->loc.map) != LLOC_OK) {
        app->stats.loc_errors++;  /* an empty map is always taken */
    }
}
#endif

uint16_t lloc_app_core_map_lines(const lloc_app_t *app) { return app->loc.map.n; }

lloc_status_t lloc_app_core_set_pose(lloc_app_t *app, const lloc_real_t a[5], uint8_t *bad_arg)
{
    /* lloc_loc_set_pose's checks in its order, then what the fixed formats hold (wire_fx.h) */
    uint32_t arg[LLOC_FX_SETPOSE_N];
    for (unsigned i = 0; i < LLOC_FX_SETPOSE_N; ++i) {
        arg[i] = prv_bits(a[i]);
    }
    lloc_fx_pose_t p;
    lloc_q40_24_t var_xy = 0;
    lloc_q40_24_t var_th = 0;
    uint8_t bad = LLOC_FX_SETPOSE_N;
    const lloc_status_t st = lloc_fx_set_pose_from_f32(arg, PRV_MODE, &p, &var_xy, &var_th, &bad);
    *bad_arg = st != LLOC_OK && bad < LLOC_FX_SETPOSE_N ? (uint8_t)(LLOC_HL_CMD_ARG_X + bad) : LLOC_HL_CMD_ARG_NONE;
    return st != LLOC_OK ? st : lloc_loc_fx_set_pose(&app->loc, &p, var_xy, var_th);
}

lloc_status_t lloc_app_core_relocalize(lloc_app_t *app)
{
    (void)app;
    return LLOC_ERR_STATE;  /* no search in the fixed core: a pose must come from the host */
}

void lloc_app_core_integ_now(const lloc_app_t *app, uint8_t *state, uint8_t *reloc_status)
{
    *state = app->loc.integ.state;
    *reloc_status = LLOC_RELOC_IDLE;
}

/* ---- the cycle ---------------------------------------------------------------------------- */

lloc_status_t lloc_app_core_step(lloc_app_t *app, const lloc_app_scan_t *scan)
{
    app->in.scan = NULL;  /* the float build's scan type: the fixed one goes in below */
    /* the encoders, the scan as it is, the heading converted; a heading the fixed formats cannot
     * take (non-finite, or a variance beyond Q40.24: the CAN decoder gives neither) is dropped with
     * its status */
    lloc_loc_fx_input_t in;
    const lloc_status_t conv = lloc_loc_fx_input_from_f32(&app->in, scan, PRV_MODE, &in);
    const lloc_status_t st = lloc_loc_fx_step(&app->loc, &in, &app->diag);
    if (conv != LLOC_OK && st == LLOC_OK) {
        app->diag.status = conv;  /* LOC_ERROR in the app's flags, counted in loc_errors */
    }
    return conv != LLOC_OK ? conv : st;
}

lloc_status_t lloc_app_core_scan_chunk(const lloc_app_scan_t *scan, uint16_t scan_id, uint16_t first_beam,
                                       lloc_hl_msg_t *msg)
{
    if (scan == NULL) {
        return LLOC_ERR_ARG;
    }
    const lloc_hl_scan_src_t src = {scan->t_us,
                                    scan->n_beams,
                                    prv_f32(lloc_fx_f32_bits_rad_from_bam32(scan->start_bam32)),
                                    prv_f32(prv_f32_rad_from_turn_q48(scan->increment_turn_q48)),
                                    scan->range_mm,
                                    scan->status};
    return lloc_hostlink_scan_chunk_src(&src, scan_id, first_beam, msg);
}

void lloc_app_core_summary(const lloc_app_t *app, lloc_app_core_sum_t *out)
{
    out->t_us = app->diag.t_us;
    out->status = app->diag.status;
    out->flags = app->diag.flags;
    out->integ_state = app->diag.integ_state;
    out->primed = app->loc.clk.primed;
}

/* ---- telemetry ---------------------------------------------------------------------------- */

void lloc_app_core_pose_real(const lloc_app_t *app, lloc_pose_t *pose, lloc_real_t P[9])
{
    lloc_real_t q[3][3];
    lloc_fx_pose_cov_to_real_f32(&app->diag.pose, app->diag.P, pose, q);
    (void)memcpy(P, q, sizeof q);
}

void lloc_app_core_integ_msg(const lloc_app_t *app, lloc_hl_integ_t *g)
{
    const lloc_loc_fx_diag_t *dg = &app->diag;
    g->flags = dg->flags;
    g->state = dg->integ_state;
    g->reasons = dg->integ_reasons;
    g->reloc_status = LLOC_RELOC_IDLE;  /* no search: the float build's values without one */
    g->reloc_reason = 0u;
    g->n_hyp = 0u;
    g->bad_ms = dg->integ_bad_ms;
    g->explained_share = prv_q(dg->explained_share_q30, 30);  /* none: -1, as the float build */
    g->nis_mean = prv_q(dg->nis_mean_q24, 24);
    g->best_score = 0.0f;
    g->second_score = 0.0f;
    g->best_x_m = 0.0f;
    g->best_y_m = 0.0f;
    g->best_theta_rad = 0.0f;
    g->reloc_ops = 0u;
    g->lost = dg->counters.lost;
    g->degraded = dg->counters.degraded;
    g->reloc_found = dg->counters.reloc_found;
    g->reloc_refused = dg->counters.reloc_refused;
    g->poses_set = dg->counters.poses_set;
}

void lloc_app_core_segment_real(const lloc_app_t *app, uint16_t i, lloc_segment_t *s)
{
    lloc_fx_segment_to_real_f32(&app->diag.seg[i], s);
}

void lloc_app_core_pair_real(const lloc_app_t *app, uint16_t i, lloc_hl_pair_t *o)
{
    const lloc_match_fx_pair_t *m = &app->diag.pairs[i];
    o->d_psi_rad = prv_f32(lloc_fx_f32_bits_rad_from_bam32(m->d_psi_bam32));
    o->d_rho_m = prv_f32(lloc_fx_f32_bits_m_from_mm_q14(m->d_rho_mm_q14));
    /* mm Q20 = mm Q14 / 2^6 */
    const int64_t overlap = m->o_ab_mm_q20 > m->o_cd_mm_q20 ? m->o_ab_mm_q20 : m->o_cd_mm_q20;
    o->overlap_m = prv_f32(prv_f32_scale2(lloc_fx_f32_bits_m_from_mm_q14(overlap), -6));
    o->mahal2 = prv_q(m->mahal2_q32, 32);
}

void lloc_app_core_update_real(const lloc_app_t *app, uint16_t i, lloc_ekf_rec_t *r)
{
    const lloc_ekf_fx_rec_t *f = &app->diag.upd[i].rec;
    r->kind = f->kind;
    r->dim = f->dim;
    r->result = f->result;
    r->innov[0] = prv_milli(f->innov[0]);  /* psi mrad or heading mrad */
    r->innov[1] = prv_milli(f->innov[1]);  /* rho mm (0 for a heading: app_core_tel.c sends 0) */
    r->S.aa = prv_micro(f->S.aa);
    r->S.ab = prv_micro(f->S.ab);
    r->S.bb = prv_micro(f->S.bb);
    r->nis = prv_q(f->nis, 24);
    r->test_ratio = prv_q(f->test_ratio, 24);
}

/* the EKF's counters are lloc_ekf_stats_t's in its order, then rejected_overflow (0x0108) */
_Static_assert(sizeof(lloc_ekf_fx_stats_t) == sizeof(lloc_ekf_stats_t) + sizeof(uint32_t) &&
                   offsetof(lloc_ekf_fx_stats_t, rejected_overflow) == sizeof(lloc_ekf_stats_t),
               "fixed EKF stats extend the float ones");
_Static_assert(sizeof(((lloc_localizer_fx_t *)NULL)->fx_overflow_total) == sizeof(uint32_t), "one u32 counter");

size_t lloc_app_core_cnt_blocks(const lloc_app_t *app, lloc_app_cnt_block_t out[LLOC_APP_CORE_CNT_BLOCKS])
{
    out[0].base = LLOC_HL_CNT_EKF_BASE;
    out[0].fields = &app->loc.ekf.stats;
    out[0].size = sizeof app->loc.ekf.stats;
    out[1].base = LLOC_APP_CNT_LOC_BASE;
    out[1].fields = &app->diag.counters;
    out[1].size = sizeof app->diag.counters;
    out[2].base = LLOC_APP_CNT_FX_BASE;
    out[2].fields = &app->loc.fx_overflow_total;
    out[2].size = sizeof app->loc.fx_overflow_total;
    return 3u;
}

#else
/* the float build: app_core_float.c (ISO C wants a declaration in every translation unit) */
typedef int lloc_app_core_fx_unused_t;
#endif
