/* One localizer cycle in fixed point (localizer_fx.h): lloc_loc_step's control flow over the
 * fixed-point modules. The function names follow localizer.c's, so the two read side by side. */
#include "lineloc/localizer_fx.h"

#include <stddef.h>
#include <string.h>

#include "lineloc/map_fx_build.h"
#include "localizer_priv.h"

#define PRV_Q32_ONE 0xFFFFFFFFu  /* "not split" in scan_frac_q32 */

/* The exact 128-bit product, a call (fixed.h) */
static inline lloc_fx_i128_t prv_mul(int64_t a, int64_t b) { return lloc_fx_i128_mul(a, b); }

#if LLOC_CFG_FX_LINES_DESKEW /* the twist's only user */
/* round((a1 b1 + a2 b2) / 2^s) as int64 (lloc_fx_i128_rshr, saturated and counted): exact products */
static LLOC_FX_NOINLINE int64_t prv_dot_shr(int64_t a1, int64_t b1, int64_t a2, int64_t b2, unsigned s, lloc_fx_stats_t *st)
{
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(lloc_map_fx_dot2(a1, b1, a2, b2), s), st);
}
#endif

/* round(a b c / 2^s) as int64 (a b exact, times c saturated and counted) */
static LLOC_FX_NOINLINE int64_t prv_mul3_shr(int64_t a, int64_t b, int64_t c, unsigned s, lloc_fx_stats_t *st)
{
    return lloc_fx_i128_to_i64(lloc_fx_i128_rshr(lloc_fx_i128_mul_i128_i64(prv_mul(a, b), c, st), s), st);
}


static void prv_bind(lloc_localizer_fx_t *loc)
{
    loc->odom.cfg = &loc->cfg.odom;
    loc->ekf.cfg = &loc->cfg.ekf;
}

static void prv_fx_add(lloc_localizer_fx_t *loc, lloc_loc_fx_diag_t *diag, const lloc_fx_stats_t *st)
{
    diag->fx.n_overflow += st->n_overflow;
    diag->fx.n_div_zero += st->n_div_zero;
    loc->fx_overflow_total += st->n_overflow + st->n_div_zero;
}

/* The first of the localizer's own fields out of its range, in localizer_cfg.c's order, or NULL
 * (early returns: one tail in lloc_loc_fx_cfg_validate, the compiler would otherwise copy its
 * store of the name into every branch) */
static LLOC_FX_NOINLINE const char *prv_bad_own_field(const lloc_loc_fx_cfg_t *cfg)
{
    const lloc_loc_fx_own_cfg_t *lc = &cfg->loc;
    const int32_t mount_max = 81920000;  /* LLOC_LOC_MAX_MOUNT_M: 5000 mm in Q18.14 */
    if (lc->mode > LLOC_LOC_MODE_LRF_CAMERA) {
        return "loc.mode";
    }
    if (lc->map_source > LLOC_LOC_MAP_GIVEN) {
        return "loc.map_source";
    }
    if (lc->latency_comp > 1u) {
        return "loc.latency_comp";
    }
    if (lc->max_scan_age_us < 1000u || lc->max_scan_age_us > LLOC_LOC_MAX_AGE_US) {
        return "loc.max_scan_age_us";
    }
    if (lc->max_heading_age_us < 1000u || lc->max_heading_age_us > LLOC_LOC_MAX_AGE_US) {
        return "loc.max_heading_age_us";
    }
    if (lc->lrf_mount.x_mm_q14 < -mount_max || lc->lrf_mount.x_mm_q14 > mount_max) {
        return "loc.lrf_x_m";
    }
    if (lc->lrf_mount.y_mm_q14 < -mount_max || lc->lrf_mount.y_mm_q14 > mount_max) {
        return "loc.lrf_y_m";
    }
    if (cfg->track_mm_q14 <= 0) {
        return "odom.track_m";
    }
    if (lc->deskew > (LLOC_CFG_FX_LINES_DESKEW != 0 ? 1u : 0u)) {
        return "lines.deskew";  /* no de-skew in this build when LLOC_CFG_FX_LINES_DESKEW is 0 */
    }
    if (lc->n_sweeps < 1u || lc->n_sweeps > 4u) {
        return "lines.n_sweeps";
    }
    if (lc->sweep_s_q32 <= 0 || lc->sweep_s_q32 > (int64_t)4294967296) {
        return "lines.sweep_s";
    }
    if (lc->fov_share_q30 <= 0 || lc->fov_share_q30 > LLOC_Q30_ONE) {
        return "lines.fov_share";
    }
    return NULL;
}

lloc_status_t lloc_loc_fx_cfg_validate(const lloc_loc_fx_cfg_t *cfg, const char **bad_field)
{
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_bad_own_field(cfg);
    lloc_status_t st = bad != NULL ? LLOC_ERR_RANGE : LLOC_OK;
    if (st == LLOC_OK) {
        st = lloc_odom_fx_cfg_validate(&cfg->odom, &bad);
    }
    if (st == LLOC_OK) {
        st = lloc_lines_fx_cfg_validate(&cfg->lines, &bad);
    }
    if (st == LLOC_OK) {
        st = lloc_match_fx_cfg_validate(&cfg->match, &bad);
    }
    if (st == LLOC_OK) {
        st = lloc_ekf_fx_cfg_validate(&cfg->ekf, &bad);
    }
    if (st == LLOC_OK) {
        st = lloc_integ_fx_cfg_validate(&cfg->integ, &bad);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return st;
}

lloc_status_t lloc_loc_fx_init(lloc_localizer_fx_t *loc, const lloc_loc_fx_cfg_t *cfg, const lloc_fx_pose_t *pose0)
{
    if (loc == NULL || cfg == NULL || pose0 == NULL) {
        return LLOC_ERR_ARG;
    }
    if (lloc_loc_fx_cfg_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    (void)memset(loc, 0, sizeof *loc);
    loc->cfg = *cfg;
    lloc_odom_fx_init(&loc->odom, &loc->cfg.odom);
    lloc_map_fx_init(&loc->map);
    lloc_integ_fx_init(&loc->integ);
    return lloc_ekf_fx_init(&loc->ekf, &loc->cfg.ekf, loc->cfg.track_mm_q14, pose0);
}

lloc_status_t lloc_loc_fx_set_map(lloc_localizer_fx_t *loc, const lloc_fx_map_t *map)
{
    if (loc == NULL || map == NULL || map->n > LLOC_CFG_MAX_MAP_LINES) {
        return LLOC_ERR_ARG;
    }
    for (uint16_t i = 0; i < map->n; ++i) {
        if (!lloc_map_fx_line_valid(&lloc_map_fx_lines(map)[i])) {
            return LLOC_ERR_RANGE;
        }
    }
    if (map != &loc->map) {
        (void)memcpy(&loc->map, map, sizeof loc->map);
    }
    lloc_ekf_fx_consider_reset(&loc->ekf, &loc->map);
    loc->cnt.map_lines = loc->map.n;
    return LLOC_OK;
}

lloc_status_t lloc_loc_fx_set_pose(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *pose, lloc_q40_24_t var_xy_mm2,
                                   lloc_q40_24_t var_theta_mrad2)
{
    if (loc == NULL || pose == NULL) {
        return LLOC_ERR_ARG;
    }
    if (var_xy_mm2 <= 0 || var_theta_mrad2 <= 0) {
        return LLOC_ERR_RANGE;
    }
    loc->pending_pose = *pose;
    loc->pending_var_xy_mm2 = var_xy_mm2;
    loc->pending_var_theta_mrad2 = var_theta_mrad2;
    loc->pose_pending = 1u;
    return LLOC_OK;
}

/* ---- lost (integrity_fx.h; localizer.c's prv_become_lost without the search) ------------------ */

/* (3.14159265 rad)^2 in mrad^2 Q40.24: the float build's lost heading variance */
#define PRV_LOST_VAR_THETA_Q24 ((int64_t)165584484493211)

/* The EKF at pose with P = diag(var_xy, var_xy, var_theta) (a lost estimate, a pose from the host) */
static LLOC_FX_NOINLINE lloc_status_t prv_set_diag(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *pose,
                                               lloc_q40_24_t var_xy_mm2, lloc_q40_24_t var_theta_mrad2)
{
    lloc_q40_24_t P[LLOC_NX][LLOC_NX];
    (void)memset(P, 0, sizeof P);
    P[LLOC_IX][LLOC_IX] = var_xy_mm2;
    P[LLOC_IY][LLOC_IY] = var_xy_mm2;
    P[LLOC_ITH][LLOC_ITH] = var_theta_mrad2;
    return lloc_ekf_fx_set_state(&loc->ekf, pose, &P[0][0]);
}

/* The estimate is lost: P says so (the position anywhere within lost_sigma_xy, the heading unknown),
 * no line is fused any more. The F103's fixed build has no search: a pose from the host ends it. */
static LLOC_FX_NOINLINE void prv_become_lost(lloc_localizer_fx_t *loc, uint8_t reason, bool was_lost)
{
    if (reason != 0u) {
        lloc_integ_fx_force_lost(&loc->integ, reason);
    }
    if (!was_lost) {
        loc->cnt.lost++;
        lloc_fx_pose_t pose;
        lloc_ekf_fx_get_pose(&loc->ekf, &pose);
        const int64_t s = loc->cfg.integ.lost_sigma_xy_mm_q14;
        /* Q28 -> Q24 mm^2 (s <= 1000 m in Q14 < 2^34); the pose the EKF keeps and a diagonal P:
         * cannot fail */
        (void)prv_set_diag(loc, &pose, lloc_fx_rshr64(s * s, 4u), PRV_LOST_VAR_THETA_Q24);
    }
}

/* ---- the cycle ------------------------------------------------------------------------------ */

static LLOC_FX_NOINLINE void prv_diag_begin(const lloc_localizer_fx_t *loc, lloc_loc_fx_diag_t *diag, uint64_t t_us)
{
    diag->pairs = loc->work.rec.pairs;
    diag->upd = loc->work.rec.upd;
    (void)memset(&diag->match_pose, 0, sizeof diag->match_pose);
    diag->t_us = t_us;
    diag->status = LLOC_OK;
    diag->flags = 0u;
    diag->scan_frac_q32 = PRV_Q32_ONE;
    diag->n_segments = 0u;
    diag->segments_dropped = 0u;
    diag->n_pairs = 0u;
    diag->n_updates = 0u;
    /* lines, match and fx (the stats' reset: all zero), one after the other in the diag */
    (void)memset(&diag->lines, 0, offsetof(lloc_loc_fx_diag_t, fx) + sizeof diag->fx - offsetof(lloc_loc_fx_diag_t, lines));
}

static LLOC_FX_NOINLINE void prv_diag_end(lloc_localizer_fx_t *loc, lloc_loc_fx_diag_t *diag, lloc_status_t st)
{
    diag->status = st;
    lloc_ekf_fx_get_pose(&loc->ekf, &diag->pose);
    if (lloc_ekf_fx_world_cov(&loc->ekf, diag->P) != LLOC_OK) {
        diag->fx.n_overflow++;  /* saturated entries: reported, the filter's own P is unchanged */
        loc->fx_overflow_total++;
    }
    diag->integ_state = loc->integ.state;
    diag->integ_reasons = loc->integ.reasons;
    diag->integ_bad_ms = loc->integ.bad_ms;
    diag->explained_share_q30 = loc->integ.explained_share_q30;
    diag->nis_mean_q24 = loc->integ.nis_mean_q24;
    if (loc->integ.state == LLOC_INTEG_LOST) {
        diag->flags |= LLOC_LOC_F_LOST;
    }
    diag->counters = loc->cnt;
}

static bool prv_scan_sane(const lloc_fx_scan_t *sc)
{
    return sc->n_beams >= 1u && sc->n_beams <= LLOC_CFG_MAX_BEAMS && sc->increment_turn_q48 != 0;
}

/* v * num / den rounded to nearest (|v| < 2^40, 0 <= num <= den < 2^32: the product fits 2^72 -> i128). */
static int64_t prv_part(int64_t v, uint64_t num, uint64_t den)
{
    if (den == 0u || num >= den) {
        return v;
    }
    const lloc_fx_i128_t p = prv_mul(v, (int64_t)num);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const lloc_fx_i128_t q = lloc_fx_i128_div_round(p, lloc_fx_i128_from_u64(den), &st);
    return lloc_fx_i128_to_i64(q, &st);
}

/* d split at num/den: first = d * num/den (rounded), rest = d - first, field by field (exact sum). */
static LLOC_FX_NOINLINE void prv_split(const lloc_odom_fx_delta_t *d, uint64_t num, uint64_t den,
                                   lloc_odom_fx_delta_t *first,
                                   lloc_odom_fx_delta_t *rest)
{
    first->d_left_mm_q14 = (lloc_q18_14_t)prv_part(d->d_left_mm_q14, num, den);
    first->d_right_mm_q14 = (lloc_q18_14_t)prv_part(d->d_right_mm_q14, num, den);
    first->ds_mm_q14 = (lloc_q18_14_t)prv_part(d->ds_mm_q14, num, den);
    first->dtheta_bam = prv_part(d->dtheta_bam, num, den);
    first->dt_us = (uint32_t)prv_part((int64_t)d->dt_us, num, den);
    rest->d_left_mm_q14 = d->d_left_mm_q14 - first->d_left_mm_q14;
    rest->d_right_mm_q14 = d->d_right_mm_q14 - first->d_right_mm_q14;
    rest->ds_mm_q14 = d->ds_mm_q14 - first->ds_mm_q14;
    rest->dtheta_bam = d->dtheta_bam - first->dtheta_bam;
    rest->dt_us = d->dt_us - first->dt_us;
}

static uint32_t prv_add_sat_u32(uint32_t a, uint32_t b)
{
    return a > UINT32_MAX - b ? UINT32_MAX : a + b;
}

/* The most a wheel can travel in t_us at odom.max_wheel_speed: mm/s Q32.32 x us / 10^6 as Q18.14 mm
 * (the product < 2^79, shifted by 18 < 2^61: one 64-by-32-bit division), saturated at +-131 m. */
static LLOC_FX_NOINLINE lloc_q18_14_t prv_unseen_travel(const lloc_odom_fx_cfg_t *od, uint32_t t_us)
{
    const lloc_fx_i128_t p = lloc_fx_u128_shr(lloc_fx_u128_mul_u64(od->max_speed_mm_s_q32, t_us), 18u);
    const uint64_t b = p.hi != 0u ? UINT64_MAX : lloc_fx_udiv64_u32(p.lo, 1000000u);
    return b > (uint64_t)INT32_MAX ? INT32_MAX : (lloc_q18_14_t)b;
}

static LLOC_FX_NOINLINE void prv_predict(lloc_localizer_fx_t *loc, const lloc_odom_fx_delta_t *d)
{
    if (lloc_ekf_fx_predict(&loc->ekf, d->d_left_mm_q14, d->d_right_mm_q14, d->dt_us) != LLOC_OK) {
        loc->cnt.predict_failed++;  /* state unchanged: the next cycle predicts from here */
    }
}

/* Where the sensor was at the scan's time, in the robot frame of the fusion time (localizer.c's
 * prv_sensor_pose): the mount composed with the inverse of the motion after a late scan's time,
 * g = gnum/gden of the previous cycle's odometry (0: none), as the midpoint arc. */
static LLOC_FX_NOINLINE lloc_fx_pose_t prv_sensor_pose(const lloc_localizer_fx_t *loc, uint64_t gnum, uint64_t gden)
{
    const lloc_fx_pose_t *mnt = &loc->cfg.loc.lrf_mount;
    if (gnum == 0u) {
        return *mnt;
    }
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const int64_t ds = prv_part(loc->prev_delta.ds_mm_q14, gnum, gden);        /* Q14 mm */
    const int64_t dth = prv_part(loc->prev_delta.dtheta_bam, gnum, gden);      /* BAM, a step's turn */
    lloc_q2_30_t sh = 0;
    lloc_q2_30_t chh = 0;
    lloc_fx_sincos((lloc_bam32_t)lloc_fx_asr64(dth, 1u), &sh, &chh);
    int64_t f[2];  /* forward motion in the scan-time frame */
    lloc_map_fx_rot(chh, sh, ds, 0, 30u, f);
    lloc_q2_30_t s = 0;
    lloc_q2_30_t c = 0;
    lloc_fx_sincos(lloc_fx_bam32_from_i64(dth), &s, &c);
    /* the scan-time frame seen from t_prev: rotation by -dth, origin at -(R^T f) */
    int64_t r[2];
    lloc_map_fx_rot(c, -s, f[0], f[1], 30u, r);
    /* then the mount, in that frame: R(-dth) m + r */
    int64_t m[2];
    lloc_map_fx_rot(c, -s, mnt->x_mm_q14, mnt->y_mm_q14, 30u, m);
    lloc_fx_pose_t p;
    p.x_mm_q14 = lloc_fx_sat32(m[0] - r[0], &st);
    p.y_mm_q14 = lloc_fx_sat32(m[1] - r[1], &st);
    p.theta_bam32 = lloc_fx_angle_add(lloc_fx_bam32_from_i64(-dth), mnt->theta_bam32);
    return p;
}

/* cov - sigma_b^2 J_b J_b^T (localizer.c's prv_drop_offset_part) in the segment's formats, kept when
 * it stays positive semi-definite (exactly: aa, bb >= 0 and aa bb >= ab^2). */
static void prv_drop_offset_part(const lloc_lines_fx_cfg_t *lc, lloc_fx_segment_t *seg, size_t n)
{
    const int64_t v_q28 = (int64_t)lc->sigma_bias_mm_q14 * lc->sigma_bias_mm_q14;  /* mm^2 */
    lloc_fx_stats_t st;
    for (size_t i = 0; i < n; ++i) {
        lloc_fx_stats_reset(&st);
        const int64_t jb[2] = {seg[i].dpsi_db_q40, seg[i].drho_db_q30};  /* rad/mm, mm/mm */
        int64_t c[3] = {seg[i].cov_psi2_q50, seg[i].cov_psi_rho_q40, seg[i].cov_rho2_q28};
        /* v dp^2: Q28 Q40 Q40 = Q108 -> Q50; v dp dr: Q98 -> Q40; v dr^2: Q88 -> Q28 */
        for (unsigned k = 0; k < 3u; ++k) {
            const int64_t part = prv_mul3_shr(jb[k == 2u ? 1 : 0], jb[k == 0u ? 0 : 1], v_q28, k == 2u ? 60u : 58u, &st);
            c[k] = lloc_fx_sub64(c[k], part, &st);
        }
        /* aa bb (Q78) >= ab^2 (Q80) / 4 */
        const lloc_fx_i128_t det_l = prv_mul(c[0], c[2]);
        const lloc_fx_i128_t det_r = lloc_fx_i128_asr(prv_mul(c[1], c[1]), 2u);
        if (st.n_overflow == 0u && c[0] >= 0 && c[2] >= 0 && lloc_fx_i128_cmp(det_l, det_r) >= 0) {
            seg[i].cov_psi2_q50 = c[0];
            seg[i].cov_psi_rho_q40 = c[1];
            seg[i].cov_rho2_q28 = c[2];
        }
    }
}

/* The first scan becomes the map, anchored on the pose estimate (paper §III.A.2; localizer.c). */
static LLOC_FX_NOINLINE void prv_build_map(lloc_localizer_fx_t *loc, lloc_fx_segment_t *seg, size_t m,
                                       lloc_loc_fx_diag_t *diag)
{
    prv_drop_offset_part(&loc->cfg.lines, seg, m);
    lloc_fx_pose_t pose;
    lloc_ekf_fx_get_pose(&loc->ekf, &pose);
    size_t added = 0u;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const lloc_status_t bst = lloc_map_fx_build_anchored(&loc->map, seg, m, &pose, &loc->ekf.P[0][0], &added, &st);
    prv_fx_add(loc, diag, &st);
    lloc_ekf_fx_consider_anchor(&loc->ekf, &loc->map);  /* the state is now in the map's frame */
    if (bst == LLOC_ERR_FULL) {
        diag->flags |= LLOC_LOC_F_MAP_FULL;
    }
    if (added > 0u) {
        diag->flags |= LLOC_LOC_F_MAP_BUILT_NOW;
    }
    loc->cnt.map_lines = loc->map.n;
    loc->cnt.scans_used++;
}

/* Match against every map line and fuse each pair (eqs. 13-16, the map's error as configured). */
static LLOC_FX_NOINLINE void prv_match_fuse(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *at,
                                        const lloc_fx_segment_t *seg, size_t m,
                                        lloc_loc_fx_diag_t *diag)
{
    const lloc_fx_pose_t pose = *at;
    diag->match_pose = pose;
    size_t np = 0u;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    const lloc_status_t st = lloc_match_fx_run(&loc->cfg.match, &loc->map, NULL, &pose, &loc->ekf.P[0][0], seg, m,
                                               loc->work.rec.pairs, LLOC_LOC_MAX_PAIRS, &np, &diag->match, &fx);
    prv_fx_add(loc, diag, &fx);
    if (st != LLOC_OK && st != LLOC_ERR_FULL) {
        np = 0u;  /* FULL pairs are valid; nothing else reaches here with a pose the EKF kept */
    }
    for (size_t k = 0; k < np; ++k) {
        const lloc_match_fx_pair_t *pr = &loc->work.rec.pairs[k];
        lloc_loc_fx_update_t *u = &loc->work.rec.upd[diag->n_updates++];
        u->local_idx = pr->local_idx;
        u->map_idx = pr->map_idx;
        lloc_ekf_fx_line_t meas;
        lloc_status_t ust = lloc_ekf_fx_line_from_segment(&seg[pr->local_idx], &meas);
        if (ust == LLOC_OK) {
            ust = lloc_ekf_fx_update_map_line_w(&loc->ekf, &meas, &loc->map, pr->map_idx, &u->rec,
                                                 &loc->work.rec.ekf_line);
        } else {
            (void)memset(&u->rec, 0, sizeof u->rec);
            u->rec.kind = LLOC_MEAS_LINE;
            u->rec.dim = 2u;
            u->rec.result = (int16_t)ust;
        }
        if (ust == LLOC_OK) {
            loc->cnt.lines_fused++;
        } else {
            loc->cnt.lines_rejected++;
        }
    }
    diag->n_pairs = (uint16_t)np;
    lloc_loc_event(&diag->flags, LLOC_LOC_F_SCAN_USED, &loc->cnt.scans_used);
}

/* The robot frame of a pose, for points carried to the world */
typedef struct {
    const lloc_fx_pose_t *pose;
    lloc_q2_30_t c;  /* cos, sin of its heading */
    lloc_q2_30_t s;
} prv_frame_t;

/* Is a segment that was not fused explained by the map (at a wall running the same way), or does it
 * contradict it (a wall in front of it; free space of a given map)? 1 agrees, 0 contradicts, -1 no
 * evidence (localizer.c's prv_scan_evidence, the ray part). */
static int prv_ray_verdict(const lloc_localizer_fx_t *loc, const prv_frame_t *w, const lloc_fx_point_t *o,
                           const lloc_fx_segment_t *sg)
{
    const lloc_integ_fx_cfg_t *ic = &loc->cfg.integ;
    const lloc_fx_pose_t *pose = w->pose;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    /* the segment's middle (Q14, exact halving of the Q14 sum in Q15 first) in the world */
    lloc_fx_point_t mw;
    lloc_map_fx_to_world(w->pose, w->c, w->s, (int64_t)sg->p1.x_mm_q14 + sg->p2.x_mm_q14,
                         (int64_t)sg->p1.y_mm_q14 + sg->p2.y_mm_q14, 31u, &mw, &st);
    const int64_t ox = (int64_t)mw.x_mm_q14 - o->x_mm_q14;
    const int64_t oy = (int64_t)mw.y_mm_q14 - o->y_mm_q14;
    const int64_t lim = 2147483648;  /* 2^31: a ray beyond 131 m is no evidence (and no overflow below) */
    if (ox >= lim || ox <= -lim || oy >= lim || oy <= -lim) {
        return -1;
    }
    const uint64_t d2 = (uint64_t)(ox * ox) + (uint64_t)(oy * oy);  /* Q28, < 2^63 */
    const int64_t d_q14 = (int64_t)lloc_fx_isqrt64(d2);
    if (st.n_overflow != 0u || d_q14 <= 16384) {  /* 1 mm in Q14 */
        return -1;  /* 1 mm or less from the sensor (or beyond the world): no evidence */
    }
    size_t j = 0u;
    const int64_t hit = lloc_integ_fx_ray_hit(o, &mw, lloc_map_fx_lines(&loc->map), NULL, loc->map.n,
                                              4294967296000000, &j);  /* 1e6 in Q32.32, as the float build */
    if (hit < 0) {
        return -1;  /* outside the map */
    }
    /* hit vs 1 +- margin/d, as hit d vs (d +- margin) 2^32 (Q32 x Q14, exact in 128 bits): with
     * hit d = q 2^32 + rem (0 <= hit d < 2^95: q < 2^63), hit d > X 2^32 exactly when
     * ceil(hit d / 2^32) = q + (rem > 0) > X, and hit d >= X 2^32 when q >= X */
    const lloc_fx_i128_t hd = prv_mul(hit, d_q14);
    const int64_t q = (int64_t)((hd.hi << 32) | (hd.lo >> 32));
    const int64_t q_up = q + ((hd.lo & 0xFFFFFFFFu) != 0u ? 1 : 0);
    if (q_up > d_q14 + ic->through_margin_mm_q14) {  /* in the map's free space */
        return (ic->free_space == 0u || loc->cfg.loc.map_source != LLOC_LOC_MAP_GIVEN) ? -1 : 0;
    }
    if (q >= d_q14 - ic->through_margin_mm_q14) {  /* at a map wall: agrees when it runs the same way (mod pi) */
        const lloc_bam32_t d = lloc_fx_angle_sub(lloc_fx_angle_add(sg->psi_bam32, pose->theta_bam32),
                                                 lloc_map_fx_lines(&loc->map)[j].alpha_bam32);
        const lloc_bam32_t d2x = lloc_fx_angle_add(d, d);
        const int64_t a = d2x < 0 ? -(int64_t)d2x : (int64_t)d2x;
        return a <= 2 * (int64_t)ic->agree_angle_bam32 ? 1 : 0;
    }
    return 0;  /* a map wall in front of it */
}

/* The integrity evidence of one fused scan (localizer.c's prv_scan_evidence): its m segments
 * (diag->seg), taken at loc->clk.last_scan_t_us. */
static LLOC_FX_NOINLINE void prv_scan_evidence(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *pose_in,
                                           const lloc_fx_pose_t *sensor, size_t m, const lloc_loc_fx_diag_t *diag)
{
    const lloc_fx_segment_t *seg = diag->seg;
    const lloc_integ_fx_cfg_t *ic = &loc->cfg.integ;
    uint32_t fused_bits[(LLOC_LOC_MAX_SEGMENTS + 31u) / 32u] = {0u};
    for (uint16_t k = 0; k < diag->n_updates; ++k) {
        const lloc_loc_fx_update_t *u = &diag->upd[k];
        if (u->rec.kind == LLOC_MEAS_LINE) {
            lloc_integ_fx_line_nis(&loc->integ, ic, u->rec.nis);
        }
        if (u->local_idx < LLOC_LOC_MAX_SEGMENTS && u->rec.result == LLOC_OK) {
            fused_bits[u->local_idx / 32u] |= 1u << (u->local_idx % 32u);
        }
    }
    const lloc_fx_pose_t pose = *pose_in;  /* the pose the scan was matched at */
    prv_frame_t w = {&pose, 0, 0};
    lloc_fx_sincos(pose.theta_bam32, &w.s, &w.c);
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_fx_point_t o;
    lloc_map_fx_to_world(&pose, w.c, w.s, sensor->x_mm_q14, sensor->y_mm_q14, 30u, &o, &st);
    lloc_integ_fx_scan_t ev;
    (void)memset(&ev, 0, sizeof ev);
    for (size_t i = 0; i < m && i < LLOC_LOC_MAX_SEGMENTS; ++i) {
        if (lloc_integ_fx_seg_length(&seg[i].p1, &seg[i].p2) < ic->min_wall_length_mm_q14) {
            continue;
        }
        bool agrees = ((fused_bits[i / 32u] >> (i % 32u)) & 1u) != 0u;
        if (!agrees) {
            const int v = prv_ray_verdict(loc, &w, &o, &seg[i]);
            if (v < 0) {
                continue;
            }
            agrees = v > 0;
        }
        lloc_integ_fx_scan_add(&ev, &seg[i].p1, &seg[i].p2, agrees);
    }
    lloc_integ_fx_scan(&loc->integ, ic, loc->clk.last_scan_t_us, &ev);
}

#if LLOC_CFG_FX_LINES_DESKEW
/* pi/2 in Q30: a BAM32 angle times this is the angle in rad Q30 after a shift of 30 */
#define PRV_HALF_PI_Q30 ((int64_t)1686629713)

/* The LRF's velocity in its own frame while the scan was taken (localizer.c's prv_sensor_twist):
 * the robot's (ds/dt, 0, dtheta/dt) moved to the mount (lever arm) and turned into the sensor's
 * axes; zero for a step without time. Units of lloc_lines_fx_motion_t; 128-bit products. */
static LLOC_FX_NOINLINE void prv_sensor_twist(const lloc_loc_fx_own_cfg_t *lc, const lloc_odom_fx_delta_t *d,
                                          lloc_lines_fx_motion_t *m, lloc_fx_stats_t *st)
{
    m->vx_mm_s_q16 = 0;
    m->vy_mm_s_q16 = 0;
    m->w_rad_s_q30 = 0;
    m->n_sweeps = lc->n_sweeps;
    m->sweep_s_q32 = lc->sweep_s_q32;
    m->fov_share_q30 = lc->fov_share_q30;
    if (d->dt_us == 0u) {
        return;
    }
    const lloc_fx_i128_t dt = lloc_fx_i128_from_u64(d->dt_us);
    /* v = ds / dt: Q14 mm x 4 x 1e6 / us = mm/s in Q16 (|ds 4e6| < 2^53: a 64-bit product) */
    const lloc_fx_i128_t v = lloc_fx_i128_div_round(lloc_fx_i128_from_i64((int64_t)d->ds_mm_q14 * 4000000), dt, st);
    /* w = dtheta / dt: BAM32 units x (pi/2 in Q30) = rad in Q60 -> / 2^30, x 1e6 / us: rad/s in Q30 */
    const lloc_fx_i128_t th_q30 = lloc_fx_i128_rshr(prv_mul(d->dtheta_bam, PRV_HALF_PI_Q30), 30u);
    const lloc_fx_i128_t w = lloc_fx_i128_div_round(lloc_fx_i128_mul_i128_i64(th_q30, 1000000, st), dt, st);
    const int64_t v_q16 = lloc_fx_i128_to_i64(v, st);
    const int64_t w_q30 = lloc_fx_i128_to_i64(w, st);
    /* v + w x r_mount in the robot's axes: w (Q30 rad/s) x mount (Q14 mm) = Q44 -> Q16 */
    const int64_t vx = lloc_fx_sub64(v_q16, prv_dot_shr(w_q30, lc->lrf_mount.y_mm_q14, 0, 0, 28u, st), st);
    const int64_t vy = prv_dot_shr(w_q30, lc->lrf_mount.x_mm_q14, 0, 0, 28u, st);
    lloc_q2_30_t sn = 0;
    lloc_q2_30_t cs = 0;
    lloc_fx_sincos(lc->lrf_mount.theta_bam32, &sn, &cs);
    m->vx_mm_s_q16 = prv_dot_shr(cs, vx, sn, vy, 30u, st);
    m->vy_mm_s_q16 = prv_dot_shr(cs, vy, -(int64_t)sn, vx, 30u, st);
    m->w_rad_s_q30 = w_q30;
}
#endif

/* The n extracted segments (diag->seg) carried from the sensor's frame to the robot's, in place;
 * the ones that do not fit dropped (counted). Returns how many are kept. */
static LLOC_FX_NOINLINE size_t prv_to_robot(lloc_localizer_fx_t *loc, const lloc_fx_pose_t *sensor, size_t n,
                                        lloc_loc_fx_diag_t *diag)
{
    lloc_fx_segment_t *seg = diag->seg;
    uint32_t dropped = diag->lines.n_full;
    size_t m = 0u;
    for (size_t i = 0; i < n; ++i) {
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        /* m <= i: seg[m] may be seg[i] (rigid works in place); a dropped one leaves seg[m] to the next */
        if (lloc_fx_segment_rigid(&seg[i], sensor, &seg[m], &st) == LLOC_OK) {
            ++m;
        } else {
            ++dropped;
            prv_fx_add(loc, diag, &st);
        }
    }
    diag->n_segments = (uint16_t)m;
    diag->segments_dropped = (uint16_t)(dropped > UINT16_MAX ? UINT16_MAX : dropped);
    return m;
}

/* Extract, carry into the robot frame, then build the map or match and fuse. */
static LLOC_FX_NOINLINE void prv_fuse_scan(lloc_localizer_fx_t *loc, const lloc_fx_scan_t *scan,
                                       const lloc_fx_pose_t *sensor,
                                       const lloc_odom_fx_delta_t *motion, lloc_loc_fx_diag_t *diag)
{
    lloc_fx_segment_t *seg = diag->seg;
    size_t n = 0u;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    /* each beam moved to where the sensor was at the scan's time (lines.deskew) */
#if LLOC_CFG_FX_LINES_DESKEW
    lloc_lines_fx_motion_t tw;
    prv_sensor_twist(&loc->cfg.loc, motion, &tw, &st);
    const lloc_lines_fx_motion_t *twp = loc->cfg.loc.deskew != 0u ? &tw : NULL;
#else
    (void)motion;  /* lines.deskew 0: refused otherwise by lloc_loc_fx_cfg_validate */
    const lloc_lines_fx_motion_t *twp = NULL;
#endif
    const lloc_status_t est = lloc_lines_fx_extract_moving(&loc->cfg.lines, scan, twp,
                                                           &loc->work.lines, seg, LLOC_LOC_MAX_SEGMENTS, &n, &diag->lines,
                                                           &st);
    prv_fx_add(loc, diag, &st);
    if (est != LLOC_OK && est != LLOC_ERR_FULL && est != LLOC_ERR_DEGENERATE && est != LLOC_ERR_OVERFLOW) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_SCAN_BAD, &loc->cnt.scans_bad);
        return;
    }
    const size_t m = prv_to_robot(loc, sensor, n, diag);
    if (loc->map.n == 0u) {
        if (loc->cfg.loc.map_source != LLOC_LOC_MAP_FIRST_SCAN) {
            lloc_loc_event(&diag->flags, LLOC_LOC_F_NO_MAP, &loc->cnt.scans_no_map);
            return;
        }
        prv_build_map(loc, seg, m, diag);
        return;
    }
    if (loc->integ.state == LLOC_INTEG_LOST) {
        loc->cnt.scans_used++;  /* no line is fused into a lost estimate (no search in this build) */
        return;
    }
    lloc_fx_pose_t pose;
    lloc_ekf_fx_get_pose(&loc->ekf, &pose);  /* the evidence is judged at the pose matched at */
    prv_match_fuse(loc, &pose, seg, m, diag);
    prv_scan_evidence(loc, &pose, sensor, m, diag);
}

static LLOC_FX_NOINLINE void prv_hist_push(lloc_localizer_fx_t *loc, uint64_t t_us, int64_t dtheta_bam)
{
    /* a cycle turns < pi */
    loc->hist_dtheta_bam[lloc_loc_hist_push(&loc->clk, t_us)] = (int32_t)lloc_fx_bam32_from_i64(dtheta_bam);
}

/* The odometry's heading change from t_h to the cycle time (localizer.c's prv_hist_carry; the time
 * search: lloc_loc_hist_find), the cycle that holds t_h taken pro rata (prv_part). */
static bool prv_hist_carry(const lloc_localizer_fx_t *loc, uint64_t t_h64, int64_t *dth)
{
    size_t n_after = 0u;
    int32_t num = 0;
    int32_t den = 0;
    if (!lloc_loc_hist_find(&loc->clk, t_h64, &n_after, &num, &den)) {
        return false;
    }
    int64_t sum = 0;
    size_t k = loc->clk.hist_head;
    for (size_t n = 0; n < n_after; ++n) {
        sum += loc->hist_dtheta_bam[k];
        k = lloc_loc_hist_older(k);
    }
    *dth = den == 0 ? sum : sum + prv_part(loc->hist_dtheta_bam[k], (uint32_t)num, (uint32_t)den);
    return true;
}

static LLOC_FX_NOINLINE void prv_heading(lloc_localizer_fx_t *loc, const lloc_loc_fx_input_t *in, lloc_loc_fx_diag_t *diag)
{
    uint64_t age_us = 0u;
    if (!lloc_loc_heading_fresh(&loc->clk, &loc->cnt, &diag->flags, in->t_us, in->heading_t_us,
                                loc->cfg.loc.max_heading_age_us, &age_us)) {
        return;  /* stale or repeated */
    }
    int64_t carry = 0;
    if (loc->cfg.loc.latency_comp != 0u && age_us > 0u && !prv_hist_carry(loc, in->heading_t_us, &carry)) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_STALE, &loc->cnt.headings_stale);
        return;
    }
    lloc_loc_heading_taken(&loc->clk, in->heading_t_us);
    const lloc_q40_24_t var = in->heading_var_mrad2 == 0 ? loc->cfg.ekf.heading_var_mrad2 : in->heading_var_mrad2;
    lloc_loc_fx_update_t *u = &loc->work.rec.upd[diag->n_updates++];
    u->local_idx = LLOC_LOC_IDX_NONE;
    u->map_idx = LLOC_LOC_IDX_NONE;
    const lloc_bam32_t h = lloc_fx_angle_add(in->heading_bam32, lloc_fx_bam32_from_i64(carry));
    const bool ok = lloc_ekf_fx_update_heading(&loc->ekf, h, var, &u->rec) == LLOC_OK;
    if (ok) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_USED, &loc->cnt.headings_used);
    } else {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_HEADING_REJECTED, &loc->cnt.headings_rejected);
    }
    if (loc->integ.state != LLOC_INTEG_LOST) {
        lloc_integ_fx_heading(&loc->integ, &loc->cfg.integ, ok ? 1u : 0u);
    }
}

/* Which scan is fused this cycle (NULL: none), and where in the cycle it lies (lloc_loc_when_t). */
typedef struct {
    const lloc_fx_scan_t *scan;
    lloc_loc_when_t w;
} prv_pick_t;

static LLOC_FX_NOINLINE void prv_pick_scan(lloc_localizer_fx_t *loc, const lloc_loc_fx_input_t *in,
                                           lloc_loc_fx_diag_t *diag, prv_pick_t *p)
{
    /* written in place (not returned: a copy of 40 B) */
    p->scan = NULL;  /* p->w: set by lloc_loc_pick_scan, read only with a scan */
    const lloc_loc_fx_own_cfg_t *lc = &loc->cfg.loc;
    if (in->scan != NULL && lc->mode >= LLOC_LOC_MODE_LRF &&
        lloc_loc_pick_scan(&loc->clk, &loc->cnt, &diag->flags, in->t_us, in->scan->t_us, prv_scan_sane(in->scan),
                           lc->max_scan_age_us, lc->latency_comp, &p->w)) {
        p->scan = in->scan;
    }
}

/* num / den (num < den) in Q0.32, truncated; a span beyond 2^32 us first loses its low bits. */
static LLOC_FX_NOINLINE uint32_t prv_frac_q32(uint64_t num, uint64_t den)
{
    while (den > UINT32_MAX) {
        num >>= 1;
        den >>= 1;
    }
    return (uint32_t)lloc_fx_udiv64_u32(num << 32, (uint32_t)den);
}

static LLOC_FX_NOINLINE void prv_pose_pending(lloc_localizer_fx_t *loc, lloc_loc_fx_diag_t *diag)
{
    loc->pose_pending = 0u;
    if (prv_set_diag(loc, &loc->pending_pose, loc->pending_var_xy_mm2, loc->pending_var_theta_mrad2) == LLOC_OK) {
        lloc_integ_fx_new_pose(&loc->integ);
        lloc_loc_event(&diag->flags, LLOC_LOC_F_POSE_SET, &loc->cnt.poses_set);
    }
}

lloc_status_t lloc_loc_fx_step(lloc_localizer_fx_t *loc, const lloc_loc_fx_input_t *in, lloc_loc_fx_diag_t *diag)
{
    if (loc == NULL || in == NULL || diag == NULL) {
        return LLOC_ERR_ARG;
    }
    prv_bind(loc);
    prv_diag_begin(loc, diag, in->t_us);
    if (lloc_loc_time_backwards(&loc->clk, in->t_us)) {
        lloc_loc_event(&diag->flags, LLOC_LOC_F_TIME_BACKWARDS, &loc->cnt.time_backwards);
        prv_diag_end(loc, diag, LLOC_ERR_STATE);
        return LLOC_ERR_STATE;
    }
    const bool first = !loc->clk.primed;
    loc->cnt.cycles++;

    /* odometry over (t_prev, t_now]; the first step only primes the counters */
    const uint64_t dt64 = first ? 0u : in->t_us - loc->clk.t_prev_us;
    const uint32_t dt_us = dt64 > UINT32_MAX ? UINT32_MAX : (uint32_t)dt64;
    lloc_odom_fx_delta_t d;
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    const uint32_t reanchors = loc->odom.n_reanchors;
    const uint32_t unseen_us = prv_add_sat_u32(loc->odom.since_anchor_us, dt_us);  /* since the last accepted reading */
    if (lloc_odom_fx_update(&loc->odom, in->left_raw, in->right_raw, dt_us, &d, &st) != LLOC_OK) {
        (void)memset(&d, 0, sizeof d);  /* a jump: the filter still predicts, with zero motion */
        d.dt_us = dt_us;
        lloc_loc_event(&diag->flags, LLOC_LOC_F_ODOM_REJECTED, &loc->cnt.odom_rejected);
        if (loc->odom.n_reanchors != reanchors) {
            /* the odometry gave up the last good reading: the wheels' travel since it is lost, and
             * zero motion was predicted for it (localizer.c, make soak seed 6) */
            diag->flags |= LLOC_LOC_F_ODOM_LOST;
            if (lloc_ekf_fx_unseen_motion(&loc->ekf, prv_unseen_travel(&loc->cfg.odom, unseen_us)) != LLOC_OK) {
                loc->cnt.predict_failed++;
            }
        }
    }
    prv_fx_add(loc, diag, &st);
    if (first) {
        diag->flags |= LLOC_LOC_F_PRIMED;
    }
    if (loc->pose_pending != 0u) {
        prv_pose_pending(loc, diag);
    }

    /* the scan's fusion between the two parts of a split step (a late scan: g of the previous
     * cycle's motion after its time; gnum is 0 unless the step is split) */
    prv_pick_t pk;
    prv_pick_scan(loc, in, diag, &pk);
    const bool split = pk.scan != NULL && pk.w.fnum < pk.w.fden;
    lloc_odom_fx_delta_t d1;
    lloc_odom_fx_delta_t d2;
    const lloc_odom_fx_delta_t *before = &d;
    if (split) {
        prv_split(&d, pk.w.fnum, pk.w.fden, &d1, &d2);
        before = &d1;
        diag->flags |= LLOC_LOC_F_SPLIT;
        diag->scan_frac_q32 = prv_frac_q32(pk.w.fnum, pk.w.fden);
    }
    if (!first) {
        prv_predict(loc, before);
    }
    if (pk.scan != NULL) {
        const lloc_fx_pose_t sensor = prv_sensor_pose(loc, pk.w.gnum, pk.w.gden);
        prv_fuse_scan(loc, pk.scan, &sensor, (diag->flags & LLOC_LOC_F_SCAN_LATE) != 0u ? &loc->prev_delta : &d,
                      diag);
    }
    if (split && !first) {
        prv_predict(loc, &d2);
    }

    prv_hist_push(loc, in->t_us, d.dtheta_bam);
    if (in->heading_valid != 0u && loc->cfg.loc.mode == LLOC_LOC_MODE_LRF_CAMERA) {
        prv_heading(loc, in, diag);
    }

    const uint8_t was = loc->integ.state;
    lloc_integ_fx_cycle(&loc->integ, &loc->cfg.integ, &loc->ekf.P[0][0], in->t_us);
    if (was != LLOC_INTEG_LOST && loc->integ.state == LLOC_INTEG_LOST) {
        prv_become_lost(loc, 0u, false);  /* the monitor's verdict: P says so */
    }
    loc->cnt.degraded = loc->integ.degraded_count;

    lloc_loc_clock_step_done(&loc->clk, in->t_us);
    loc->prev_delta = d;
    prv_diag_end(loc, diag, LLOC_OK);
    return LLOC_OK;
}
