/* The integrity monitor: TRACKING / DEGRADED / LOST from the evidence of each cycle (integrity.h,
 * docs/integrity.md). */
#include "lineloc/integrity.h"

#include "lineloc/fixed.h"

#include <string.h>

/* the state machine and the integer settings' checks, shared with integrity_fx.c */
#define LLOC_INTEG_SM_MON lloc_integ_t
#define LLOC_INTEG_SM_CFG lloc_integ_cfg_t
#include "integ_sm_priv.h"

void lloc_integ_cfg_default(lloc_integ_cfg_t *cfg)
{
    cfg->lost_after_ms = 1000u;        /* 1 s of scans the map does not explain: a kidnap, not a person */
    cfg->degraded_after_ms = 300u;
    cfg->good_after_scans = 3u;
    cfg->min_wall_segments = 1u;
    cfg->min_wall_length_m = LLOC_R(0.5);   /* people and chair legs are shorter */
    cfg->min_explained_share = LLOC_R(0.3);
    cfg->good_share = LLOC_R(0.6);
    cfg->free_space = 1u;
    cfg->through_margin_m = LLOC_R(0.2);    /* 10 sigma of the LMS's range noise, a map a little wrong */
    cfg->agree_angle_rad = LLOC_R(0.17);
    cfg->nis_mean_max = LLOC_R(8.0);        /* 4x the 2 dof mean */
    cfg->nis_cap = LLOC_R(50.0);
    cfg->heading_reject_count = 5u;
    cfg->max_sigma_xy_m = LLOC_R(0.5);
    cfg->max_sigma_theta_rad = LLOC_R(0.35);  /* 20 deg */
    cfg->lost_sigma_xy_m = LLOC_R(10.0);
    cfg->blind_after_ms = 1000u;  /* lost_after_ms: how long bad scans would take to find a kidnap */
}

/* lo < x <= hi (open_lo) or lo <= x <= hi; NaN fails both */
static bool prv_in(lloc_real_t x, lloc_real_t lo, lloc_real_t hi, bool open_lo)
{
    return (open_lo ? x > lo : x >= lo) && x <= hi;
}

lloc_status_t lloc_integ_cfg_validate(const lloc_integ_cfg_t *cfg, const char **bad_field)
{
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    const char *bad = prv_sm_bad_run_field(cfg);
    if (bad == NULL) {  /* the run and count settings (lost_after_ms .. min_wall_segments) were in range */
        if (!prv_in(cfg->min_wall_length_m, LLOC_R(0.1), LLOC_R(10.0), false)) {
            bad = "integ.min_wall_length_m";
        } else if (!prv_in(cfg->min_explained_share, LLOC_R(0.0), LLOC_R(1.0), false)) {
            bad = "integ.min_explained_share";
        } else if (!prv_in(cfg->good_share, cfg->min_explained_share, LLOC_R(1.0), false)) {
            bad = "integ.good_share";
        } else if (cfg->free_space > 1u) {
            bad = "integ.free_space";
        } else if (!prv_in(cfg->through_margin_m, LLOC_R(0.01), LLOC_R(5.0), false)) {
            bad = "integ.through_margin_m";
        } else if (!prv_in(cfg->agree_angle_rad, LLOC_R(0.0), LLOC_R(1.0), true)) {
            bad = "integ.agree_angle_rad";
        } else if (!prv_in(cfg->nis_mean_max, LLOC_R(1.0), LLOC_R(1000.0), false)) {
            bad = "integ.nis_mean_max";
        } else if (!prv_in(cfg->nis_cap, LLOC_R(1.0), LLOC_R(1e6), false)) {
            bad = "integ.nis_cap";
        } else if (cfg->heading_reject_count < 1u || cfg->heading_reject_count > 1000u) {
            bad = "integ.heading_reject_count";
        } else if (!prv_in(cfg->max_sigma_xy_m, LLOC_R(0.0), LLOC_R(1000.0), true)) {
            bad = "integ.max_sigma_xy_m";
        } else if (!prv_in(cfg->max_sigma_theta_rad, LLOC_R(0.0), LLOC_R(3.2), true)) {
            bad = "integ.max_sigma_theta_rad";
        } else if (!prv_in(cfg->lost_sigma_xy_m, LLOC_R(0.0), LLOC_R(1000.0), true)) {
            bad = "integ.lost_sigma_xy_m";
        } else if (cfg->blind_after_ms > 600000u) {
            bad = "integ.blind_after_ms";
        } else {
            /* all in range */
        }
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

/* ---- does a segment contradict the map? ------------------------------------------------------ */

lloc_real_t lloc_integ_ray_hit(const lloc_point_t *o, const lloc_point_t *m, const lloc_segment_t *map_seg,
                               const uint16_t *ids, size_t n, lloc_real_t max_factor, size_t *idx)
{
    const lloc_real_t ux = m->x_m - o->x_m;  /* the ray o + t u, t = 1 at the segment's middle */
    const lloc_real_t uy = m->y_m - o->y_m;
    lloc_real_t best = max_factor;
    bool hit = false;
    for (size_t k = 0; k < n; ++k) {
        const size_t i = ids != NULL ? ids[k] : k;
        const lloc_segment_t *g = &map_seg[i];
        const lloc_real_t ex = g->p2.x_m - g->p1.x_m;
        const lloc_real_t ey = g->p2.y_m - g->p1.y_m;
        const lloc_real_t den = ux * ey - uy * ex;
        if (!(LLOC_FABS(den) > LLOC_R(1e-9))) {
            continue;  /* parallel (or NaN) */
        }
        const lloc_real_t wx = g->p1.x_m - o->x_m;
        const lloc_real_t wy = g->p1.y_m - o->y_m;
        const lloc_real_t t = (wx * ey - wy * ex) / den;  /* along the ray */
        const lloc_real_t s = (wx * uy - wy * ux) / den;  /* along the map segment, 0..1 */
        if (t > LLOC_R(0.0) && t < best && s >= LLOC_R(0.0) && s <= LLOC_R(1.0)) {
            best = t;
            hit = true;
            *idx = i;
        }
    }
    return hit ? best : LLOC_R(-1.0);
}

/* cos 2phi, sin 2phi for phi = k * 22.5 deg, k = 0..7 (half a turn: u and -u are one direction) */
static const lloc_real_t k_dir_c2s2[8][2] = {
    {LLOC_R(1.0), LLOC_R(0.0)},                          {LLOC_R(0.70710678), LLOC_R(0.70710678)},
    {LLOC_R(0.0), LLOC_R(1.0)},                          {LLOC_R(-0.70710678), LLOC_R(0.70710678)},
    {LLOC_R(-1.0), LLOC_R(0.0)},                         {LLOC_R(-0.70710678), LLOC_R(-0.70710678)},
    {LLOC_R(0.0), LLOC_R(-1.0)},                         {LLOC_R(0.70710678), LLOC_R(-0.70710678)},
};

/* u^T A u for u = (cos phi, sin phi) and A = (xx, xy, yy) */
static lloc_real_t prv_quad(const lloc_real_t *a, const lloc_real_t *c2s2)
{
    return LLOC_R(0.5) * (a[0] + a[2]) + LLOC_R(0.5) * (a[0] - a[2]) * c2s2[0] + a[1] * c2s2[1];
}

lloc_real_t lloc_integ_dir_share(const lloc_integ_scan_t *ev, lloc_real_t min_wall_length_m)
{
    lloc_real_t floor_m = LLOC_INTEG_DIR_MIN_SHARE * ev->wall_length_m;
    if (!(floor_m >= min_wall_length_m)) {
        floor_m = min_wall_length_m;  /* (also for a NaN length) */
    }
    lloc_real_t worst = LLOC_R(-1.0);
    for (size_t k = 0; k < 8u; ++k) {
        const lloc_real_t all = prv_quad(ev->wall_nn, k_dir_c2s2[k]);
        if (!(all >= floor_m)) {
            continue;  /* too little wall faces this way to say anything (or NaN) */
        }
        lloc_real_t share = prv_quad(ev->fused_nn, k_dir_c2s2[k]) / all;
        if (!lloc_isfinite(share) || share < LLOC_R(0.0)) {
            share = LLOC_R(0.0);
        } else if (share > LLOC_R(1.0)) {
            share = LLOC_R(1.0);
        }
        if (worst < LLOC_R(0.0) || share < worst) {
            worst = share;
        }
    }
    return worst;
}

/* the discrete memory (integ_sm_priv.h) and the numeric evidence forgotten; then this state */
static void prv_forget(lloc_integ_t *m, uint8_t state, uint8_t reasons)
{
    prv_sm_reset(m, state, reasons);
    m->explained_share = LLOC_R(-1.0);
    (void)memset(m->nis_win, 0, sizeof m->nis_win);
    m->nis_n = 0u;
    m->nis_head = 0u;
    m->nis_sum = LLOC_R(0.0);  /* with the window: a new pose's first NIS must not inherit the old sum */
    m->nis_mean = LLOC_R(0.0);
}

void lloc_integ_init(lloc_integ_t *m)
{
    (void)memset(m, 0, sizeof *m);
    prv_forget(m, LLOC_INTEG_TRACKING, 0u);
}

void lloc_integ_line_nis(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, lloc_real_t nis)
{
    lloc_real_t v = nis;
    if (!lloc_isfinite(v) || v > cfg->nis_cap) {
        v = cfg->nis_cap;
    } else if (v < LLOC_R(0.0)) {
        v = LLOC_R(0.0);
    }
    const lloc_real_t leaving = m->nis_n == LLOC_CFG_INTEG_WINDOW ? m->nis_win[m->nis_head] : LLOC_R(0.0);
    m->nis_win[m->nis_head] = v;
    m->nis_head = (uint16_t)(m->nis_head + 1u == LLOC_CFG_INTEG_WINDOW ? 0u : m->nis_head + 1u);
    if (m->nis_n < LLOC_CFG_INTEG_WINDOW) {
        m->nis_n++;
    }
    if (m->nis_head == 0u) {
        /* once per lap: the sum afresh, so the running sum's rounding never builds up */
        lloc_real_t sum = LLOC_R(0.0);
        for (uint16_t i = 0; i < m->nis_n; ++i) {
            sum += m->nis_win[i];
        }
        m->nis_sum = sum;
    } else {
        m->nis_sum += v - leaving;
    }
    m->nis_mean = m->nis_sum / (lloc_real_t)m->nis_n;
}

void lloc_integ_heading(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, uint8_t accepted)
{
    (void)cfg;
    prv_sm_heading(m, accepted);
}

void lloc_integ_scan(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, uint64_t t_us, const lloc_integ_scan_t *ev)
{
    if (ev->n_wall_segments < cfg->min_wall_segments || !(ev->wall_length_m > LLOC_R(0.0))) {
        prv_sm_scan_no_walls(m, t_us);  /* no walls in view: no evidence either way */
        return;
    }
    prv_sm_scan_walls(m, t_us);
    lloc_real_t share = ev->fused_length_m / ev->wall_length_m;
    if (!lloc_isfinite(share) || share < LLOC_R(0.0)) {
        share = LLOC_R(0.0);
    } else if (share > LLOC_R(1.0)) {
        share = LLOC_R(1.0);
    }
    m->explained_share = share;
    /* a scan that leaves one direction unexplained is not good, however much of its length is (a
     * pose off along two walls: make soak, docs/integrity.md); it is not bad either (an open door
     * the map holds shut leaves one direction unexplained too, and a search there would be a false
     * alarm): in between */
    const lloc_real_t across = lloc_integ_dir_share(ev, cfg->min_wall_length_m);
    const bool one_way_unexplained = across >= LLOC_R(0.0) && across < cfg->good_share;
    if (share >= cfg->good_share && !one_way_unexplained) {
        prv_sm_scan_good(m);
    } else {
        prv_sm_scan_bad(m, t_us, share < cfg->min_explained_share);
    }
}

/* sqrt of a variance; a non-finite one is as large as can be (never "small") */
static lloc_real_t prv_sigma(lloc_real_t var)
{
    if (!lloc_isfinite(var)) {
        return LLOC_R(1e30);
    }
    return var > LLOC_R(0.0) ? LLOC_SQRT(var) : LLOC_R(0.0);
}

void lloc_integ_cycle(lloc_integ_t *m, const lloc_integ_cfg_t *cfg, const lloc_real_t *P, uint64_t t_us)
{
    prv_sm_cycle_clock(m, t_us);
    /* the position block's largest eigenvalue (closed form for a symmetric 2x2) */
    const lloc_real_t a = P[0];
    const lloc_real_t b = LLOC_R(0.5) * (P[1] + P[3]);
    const lloc_real_t c = P[4];
    const lloc_real_t h = LLOC_R(0.5) * (a - c);
    const lloc_real_t lmax = LLOC_R(0.5) * (a + c) + LLOC_SQRT(h * h + b * b);
    m->sigma_xy_m = prv_sigma(lmax);
    m->sigma_theta_rad = prv_sigma(P[8]);
    if (m->state == LLOC_INTEG_LOST) {
        return;  /* only a new pose leaves LOST (lloc_integ_new_pose) */
    }
    uint8_t numeric = 0u;
    if (m->nis_n > 0u && m->nis_mean > cfg->nis_mean_max) {
        numeric |= LLOC_INTEG_R_NIS;
    }
    if (!(m->sigma_xy_m <= cfg->max_sigma_xy_m) || !(m->sigma_theta_rad <= cfg->max_sigma_theta_rad)) {
        numeric |= LLOC_INTEG_R_COV;  /* NaN counts as too large */
    }
    prv_sm_cycle_decide(m, cfg, t_us, numeric);
}

void lloc_integ_force_lost(lloc_integ_t *m, uint8_t reason)
{
    prv_sm_force_lost(m, reason);
}

void lloc_integ_new_pose(lloc_integ_t *m)
{
    prv_forget(m, LLOC_INTEG_DEGRADED, LLOC_INTEG_R_RECOVERED);
}

const char *lloc_integ_state_str(uint8_t state)
{
    switch (state) {
    case LLOC_INTEG_TRACKING:
        return "TRACKING";
    case LLOC_INTEG_DEGRADED:
        return "DEGRADED";
    case LLOC_INTEG_LOST:
        return "LOST";
    default:
        return "?";
    }
}
