/* Line segments from a polar scan: the paper's sequential LSQ (§III.A.1) and split-and-merge,
 * with the first-order (psi, rho) covariance (§III.A.3). Derivations: docs/lines.md. The control
 * flow (the LSQ's groups, seed and growth, prv_emit's end trimming, split-and-merge) is one text
 * with the fixed-point build lines_fx.c, lines_flow_priv.h; this file holds the float arithmetic
 * under it (docs/fixed-point.md, "One set of algorithms"). */
#include "lineloc/lines.h"

#include <string.h>

#include "bits_priv.h"

/* ---- configuration ------------------------------------------------------------------------ */

void lloc_lines_cfg_default(lloc_lines_cfg_t *cfg)
{
    cfg->algorithm = LLOC_LINES_ALGO_LSQ;
    cfg->fit = LLOC_LINES_FIT_TLS;
    cfg->dynamic_threshold = 0u;
    cfg->refine_ends = 1u;
    cfg->deskew = 1u;
    cfg->n_sweeps = 2u;                   /* LMS 2xx at 0.5 deg: two interlaced 1 deg sweeps */
    cfg->n1 = 10u;
    cfg->min_points = 8u;
    cfg->max_skip = 2u;
    cfg->n2_frac = LLOC_R(0.75);          /* paper §III.A.1 */
    cfg->min_range_m = LLOC_R(0.40);      /* paper §III.A.1 */
    cfg->max_range_m = LLOC_R(30.0);
    cfg->dist_thresh_m = LLOC_R(0.05);
    cfg->dist_thresh_max_m = LLOC_R(0.10);
    cfg->dyn_scale = LLOC_R(3.0);
    cfg->dist_thresh_min_m = LLOC_R(0.02);
    cfg->max_gap_m = LLOC_R(0.25);
    cfg->sigma_r0_m = LLOC_R(0.01);       /* LMS 2xx: about 1 cm (1 sigma) indoors */
    cfg->sigma_r1 = LLOC_R(0.0);
    cfg->sigma_phi_rad = LLOC_R(0.0);
    cfg->sigma_bias_m = LLOC_R(0.02);     /* LMS 211/221/291 mm mode: systematic +-35 mm ~ 35/sqrt(3) */
    cfg->sigma_tilt_m = LLOC_R(0.01);     /* docs/lines.md, "Correlated range error": by measurement */
    cfg->min_length_m = LLOC_R(0.3);      /* docs/lines.md, "Short segments at corners" */
    cfg->sweep_s = LLOC_R(1.0 / 75.0);    /* LMS 2xx mirror: 75 revolutions per second */
    cfg->fov_share = LLOC_R(0.5);         /* 180 deg of a 360 deg revolution */
}

void lloc_lines_work_init(lloc_lines_work_t *work)
{
    work->trig_n = 0u;  /* no table: the first scan builds it */
    work->trig_check = 0u;
}

/* NaN-safe closed-interval test: a NaN fails every comparison. */
static bool prv_in(lloc_real_t v, lloc_real_t lo, lloc_real_t hi) { return v >= lo && v <= hi; }

/* The fields added with the timing model and the correlated range error. */
static const char *prv_validate_more(const lloc_lines_cfg_t *cfg)
{
    if (cfg->deskew > 1u) {
        return "lines.deskew";
    }
    if (cfg->n_sweeps < 1u || cfg->n_sweeps > 4u) {
        return "lines.n_sweeps";
    }
    if (!(cfg->sweep_s > LLOC_R(0.0) && cfg->sweep_s <= LLOC_R(1.0))) {
        return "lines.sweep_s";
    }
    if (!(cfg->fov_share > LLOC_R(0.0) && cfg->fov_share <= LLOC_R(1.0))) {
        return "lines.fov_share";
    }
    if (!prv_in(cfg->sigma_tilt_m, LLOC_R(0.0), LLOC_R(0.5))) {
        return "lines.sigma_tilt_m";
    }
    if (!prv_in(cfg->sigma_bias_m, LLOC_R(0.0), LLOC_R(0.5))) {
        return "lines.sigma_bias_m";
    }
    if (!prv_in(cfg->min_length_m, LLOC_R(0.0), LLOC_R(100.0))) {
        return "lines.min_length_m";
    }
    return NULL;
}

lloc_status_t lloc_lines_cfg_validate(const lloc_lines_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (cfg->algorithm > LLOC_LINES_ALGO_MAX) {
        bad = "lines.algorithm";
    } else if (cfg->fit > LLOC_LINES_FIT_SLOPE) {
        bad = "lines.fit";
    } else if (cfg->dynamic_threshold > 1u) {
        bad = "lines.dynamic_threshold";
    } else if (cfg->refine_ends > 1u) {
        bad = "lines.refine_ends";
    } else if (cfg->n1 < 3u || cfg->n1 > LLOC_LINES_MAX_N1) {
        bad = "lines.n1";
    } else if (cfg->min_points < 2u || cfg->min_points > 1000u) {
        bad = "lines.min_points";
    } else if (cfg->max_skip > 100u) {
        bad = "lines.max_skip";
    } else if (!(cfg->n2_frac > LLOC_R(0.0) && cfg->n2_frac <= LLOC_R(1.0))) {
        bad = "lines.n2_frac";
    } else if (!prv_in(cfg->min_range_m, LLOC_R(0.0), LLOC_R(10.0))) {
        bad = "lines.min_range_m";
    } else if (!(cfg->max_range_m > cfg->min_range_m && cfg->max_range_m <= LLOC_R(1000.0))) {
        bad = "lines.max_range_m";
    } else if (!(cfg->dist_thresh_m > LLOC_R(0.0) && cfg->dist_thresh_m <= LLOC_R(5.0))) {
        bad = "lines.dist_thresh_m";
    } else if (!prv_in(cfg->dist_thresh_min_m, LLOC_R(0.0), LLOC_R(5.0))) {
        bad = "lines.dist_thresh_min_m";
    } else if (!(cfg->dist_thresh_max_m > LLOC_R(0.0) && cfg->dist_thresh_max_m >= cfg->dist_thresh_min_m &&
                 cfg->dist_thresh_max_m <= LLOC_R(5.0))) {
        bad = "lines.dist_thresh_max_m";
    } else if (!prv_in(cfg->dyn_scale, LLOC_R(1.0), LLOC_R(10.0))) {
        bad = "lines.dyn_scale";
    } else if (!(cfg->max_gap_m > LLOC_R(0.0) && cfg->max_gap_m <= LLOC_R(100.0))) {
        bad = "lines.max_gap_m";
    } else if (!prv_in(cfg->sigma_r0_m, LLOC_R(0.0), LLOC_R(1.0))) {
        bad = "lines.sigma_r0_m";
    } else if (!prv_in(cfg->sigma_r1, LLOC_R(0.0), LLOC_R(0.1))) {
        bad = "lines.sigma_r1";
    } else if (!prv_in(cfg->sigma_phi_rad, LLOC_R(0.0), LLOC_R(0.1))) {
        bad = "lines.sigma_phi_rad";
    } else {
        bad = prv_validate_more(cfg);
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

uint16_t lloc_lines_n2(const lloc_lines_cfg_t *cfg)
{
    /* the small offset keeps 0.7f * 10 = 7.0000005f from rounding up to 8 */
    lloc_real_t f = cfg->n2_frac * (lloc_real_t)cfg->n1 - LLOC_R(1e-4);
    uint16_t n2 = (uint16_t)f;
    if ((lloc_real_t)n2 < f) {
        n2++;
    }
    if (n2 < 2u) {
        n2 = 2u;
    }
    return n2 > cfg->n1 ? cfg->n1 : n2;
}

/* ---- fitting -------------------------------------------------------------------------------- */

/* Running sums relative to an origin o near the points, so float sums of squares do not cancel. */
typedef struct {
    lloc_point_t o;
    lloc_real_t n, sx, sy, sxx, sxy, syy;
} prv_sums_t;

/* A line n . p = c in absolute coordinates (unit n; c of either sign until canonicalised). */
typedef struct {
    lloc_real_t nx, ny, c;
} prv_line_t;

static void prv_sums_reset(prv_sums_t *s, lloc_point_t o)
{
    s->o = o;
    s->n = s->sx = s->sy = s->sxx = s->sxy = s->syy = LLOC_R(0.0);
}

static void prv_sums_add(prv_sums_t *s, lloc_point_t p)
{
    const lloc_real_t x = p.x_m - s->o.x_m;
    const lloc_real_t y = p.y_m - s->o.y_m;
    s->n += LLOC_R(1.0);
    s->sx += x;
    s->sy += y;
    s->sxx += x * x;
    s->sxy += x * y;
    s->syy += y * y;
}

/*
 * The line through the centroid (mx, my) (relative to o) with central moments a = Sxx, b = Sxy,
 * c = Syy. TLS: the direction is the major eigenvector, angle phi with tan(2 phi) = 2b / (a - c);
 * half-angle formulas give cos/sin phi with sqrt only (no atan2). Slope variant: eq. 19 is
 * m = b / a, eq. 20 k = my - m mx; -m x + y = k is the line (eqs. 22-23 in normal form).
 * Returns false when no unique line exists.
 */
static inline bool prv_line_from_moments(uint8_t fit, lloc_point_t o, lloc_real_t mx, lloc_real_t my, lloc_real_t a,
                                  lloc_real_t b, lloc_real_t c, prv_line_t *l, lloc_real_t *h_out)
{
    const lloc_real_t amc = a - c;
    const lloc_real_t h = LLOC_SQRT(amc * amc + LLOC_R(4.0) * b * b);
    const lloc_real_t tr = a + c;
    if (!(tr > LLOC_R(0.0)) || !(h > LLOC_R(64.0) * LLOC_EPS * tr)) {
        return false;  /* coincident points or an isotropic cloud: no direction */
    }
    lloc_real_t nx;
    lloc_real_t ny;
    if (fit == LLOC_LINES_FIT_SLOPE) {
        if (!(a > LLOC_R(64.0) * LLOC_EPS * tr)) {
            return false;  /* eq. 19's denominator vanishes: a line parallel to the y axis */
        }
        const lloc_real_t m = b / a;                              /* eq. 19 */
        const lloc_real_t inv = LLOC_R(1.0) / LLOC_SQRT(LLOC_R(1.0) + m * m);
        nx = -m * inv;
        ny = inv;
    } else {
        const lloc_real_t c2 = amc / h;   /* cos 2phi */
        const lloc_real_t s2 = LLOC_R(2.0) * b / h;
        lloc_real_t cp;
        lloc_real_t sp;
        if (c2 >= LLOC_R(0.0)) {
            cp = LLOC_SQRT(LLOC_R(0.5) * (LLOC_R(1.0) + c2));
            sp = s2 / (LLOC_R(2.0) * cp);
        } else {
            sp = LLOC_SQRT(LLOC_R(0.5) * (LLOC_R(1.0) - c2));
            cp = s2 / (LLOC_R(2.0) * sp);
        }
        nx = -sp;  /* normal = direction turned by +90 degrees */
        ny = cp;
    }
    l->nx = nx;
    l->ny = ny;
    /* eq. 20 / the TLS line passes through the centroid */
    l->c = nx * (mx + o.x_m) + ny * (my + o.y_m);
    if (h_out != NULL) {
        *h_out = h;
    }
    return true;
}

static inline bool prv_sums_line(uint8_t fit, const prv_sums_t *s, prv_line_t *l)
{
    if (s->n < LLOC_R(2.0)) {
        return false;
    }
    const lloc_real_t inv = LLOC_R(1.0) / s->n;
    const lloc_real_t mx = s->sx * inv;
    const lloc_real_t my = s->sy * inv;
    const lloc_real_t a = s->sxx - s->sx * mx;
    const lloc_real_t b = s->sxy - s->sx * my;
    const lloc_real_t c = s->syy - s->sy * my;
    return prv_line_from_moments(fit, s->o, mx, my, a, b, c, l, NULL);
}

static lloc_real_t prv_dist(const prv_line_t *l, lloc_point_t p)
{
    return LLOC_FABS(l->nx * p.x_m + l->ny * p.y_m - l->c);
}

/* The range of point k as prv_points computed it (the same expression: the same float). */
static lloc_real_t prv_range(const uint16_t *range_mm, const uint16_t *beam, size_t k)
{
    return (lloc_real_t)range_mm[beam[k]] * LLOC_R(0.001);
}

/* The points a final fit runs over: [k0, k1] where mark is NULL or its bit k is set. Ranges:
 * range_mm[beam[k]] (the scan's, as prv_points read them), or |p| when range_mm is NULL. */
typedef struct {
    const lloc_point_t *pt;
    const uint16_t *range_mm;
    const uint16_t *beam;
    const uint32_t *mark;
    size_t k0, k1;
} prv_set_t;

static bool prv_set_has(const prv_set_t *s, size_t k) { return s->mark == NULL || lloc_bits_get(s->mark, k); }

/*
 * Final fit of a set, split in two so that the refits of prv_emit's end trimming need only the
 * line: prv_fit_line (two passes, mean then central moments, for float accuracy; the line in
 * canonical normal form) and prv_fit_out (the covariance pass, end points, psi; docs/lines.md,
 * "Covariance"):
 *   nu_k = n . dp_k (noise across the line), s_k^2 = var(nu_k), u_k = t . (p_k - mean),
 *   D = lambda_max - lambda_min = h, e0 = t . mean,
 *   dpsi = -sum(u_k nu_k) / D,  drho = e0 dpsi + mean(nu_k),
 * so var psi = sum(u^2 s^2) / D^2, cov(psi, nu_bar) = -sum(u s^2) / (N D), var nu_bar = sum(s^2) / N^2.
 * Every pass visits the members in index order (runs of consecutive members, no test per point),
 * so each sum is the same sequence of float operations whatever the set's shape.
 */
typedef struct {
    prv_line_t l;              /* canonical: c >= 0 */
    lloc_point_t o;            /* origin of the sums: the point k0 */
    lloc_real_t n, mx, my, h;  /* members, mean relative to o, lambda_max - lambda_min */
    lloc_real_t ssr;           /* lambda_min: the sum of squared distances to the TLS line */
    lloc_real_t suu;           /* lambda_max: the sum of squared positions along it */
    size_t first, last;        /* first / last member */
} prv_fit_t;

/* The next run of members at or after k: [*s, *e] within [k, k1]; false when there is none. */
static inline bool prv_set_run(const prv_set_t *set, size_t k, size_t *s, size_t *e)
{
    return lloc_bits_run(set->mark, set->k1, k, s, e);
}

static bool prv_fit_line(uint8_t fit, const prv_set_t *set, const prv_sums_t *known, prv_fit_t *f)
{
    (void)known;  /* summed here in two passes whatever the caller has (float accuracy) */
    const lloc_point_t *pt = set->pt;
    const lloc_point_t o = pt[set->k0];
    lloc_real_t n = LLOC_R(0.0);
    lloc_real_t sx = LLOC_R(0.0);
    lloc_real_t sy = LLOC_R(0.0);
    size_t first = set->k0;
    size_t last = first;
    bool any = false;
    size_t s;
    size_t e;
    for (size_t k = set->k0; prv_set_run(set, k, &s, &e); k = e + 1u) {
        if (!any) {
            first = s;
            any = true;
        }
        last = e;
        for (size_t j = s; j <= e; ++j) {
            n += LLOC_R(1.0);
            sx += pt[j].x_m - o.x_m;
            sy += pt[j].y_m - o.y_m;
        }
    }
    if (n < LLOC_R(2.0)) {
        return false;
    }
    const lloc_real_t mx = sx / n;
    const lloc_real_t my = sy / n;
    lloc_real_t a = LLOC_R(0.0);
    lloc_real_t b = LLOC_R(0.0);
    lloc_real_t c = LLOC_R(0.0);
    for (size_t k = first; prv_set_run(set, k, &s, &e); k = e + 1u) {
        for (size_t j = s; j <= e; ++j) {
            const lloc_real_t x = pt[j].x_m - o.x_m - mx;
            const lloc_real_t y = pt[j].y_m - o.y_m - my;
            a += x * x;
            b += x * y;
            c += y * y;
        }
    }
    prv_line_t l;
    lloc_real_t h;
    if (!prv_line_from_moments(fit, o, mx, my, a, b, c, &l, &h)) {
        return false;
    }
    if (l.c < LLOC_R(0.0)) {  /* canonical: rho >= 0 */
        l.nx = -l.nx;
        l.ny = -l.ny;
        l.c = -l.c;
    }
    f->l = l;
    f->o = o;
    f->n = n;
    f->mx = mx;
    f->my = my;
    f->h = h;
    f->ssr = LLOC_R(0.5) * (a + c - h);
    f->suu = LLOC_R(0.5) * (a + c + h);
    f->first = first;
    f->last = last;
    return true;
}

/* End points: the first and last member projected onto the line. */
static void prv_fit_ends(const prv_line_t *l, lloc_point_t p1, lloc_point_t p2, lloc_segment_t *seg)
{
    const lloc_real_t d1 = l->nx * p1.x_m + l->ny * p1.y_m - l->c;
    const lloc_real_t d2 = l->nx * p2.x_m + l->ny * p2.y_m - l->c;
    seg->p1.x_m = p1.x_m - d1 * l->nx;
    seg->p1.y_m = p1.y_m - d1 * l->ny;
    seg->p2.x_m = p2.x_m - d2 * l->nx;
    seg->p2.y_m = p2.y_m - d2 * l->ny;
}

/* The rest of the fit f of set: covariance, psi, end points, into *seg. False when not finite.
 * The range-offset Jacobian (lines.h, "Correlated range error"): a common offset b moves point k
 * by b e_k, so nu_k = b cos(phi_k - psi) = b c_k and, by the same propagation as the noise,
 * dpsi/db = -sum(u_k c_k) / D, drho/db = e0 dpsi/db + mean(c_k). */
static bool prv_fit_out(const lloc_lines_cfg_t *cfg, const prv_set_t *set, const prv_fit_t *f, lloc_segment_t *seg)
{
    const prv_line_t l = f->l;
    const lloc_real_t n = f->n;
    const lloc_real_t h = f->h;
    const size_t first = f->first;
    const size_t last = f->last;
    const lloc_real_t tx = -l.ny;
    const lloc_real_t ty = l.nx;
    const lloc_real_t cx = f->o.x_m + f->mx;  /* centroid, absolute */
    const lloc_real_t cy = f->o.y_m + f->my;

    /* covariance sums */
    lloc_real_t su2s2 = LLOC_R(0.0);
    lloc_real_t sus2 = LLOC_R(0.0);
    lloc_real_t ss2 = LLOC_R(0.0);
    lloc_real_t suc = LLOC_R(0.0);
    lloc_real_t su2c = LLOC_R(0.0);
    lloc_real_t sc = LLOC_R(0.0);
    const lloc_real_t sphi2 = cfg->sigma_phi_rad * cfg->sigma_phi_rad;
    const lloc_real_t sr0 = cfg->sigma_r0_m;
    const lloc_real_t sr1 = cfg->sigma_r1;
    const lloc_point_t *pt = set->pt;
    const uint16_t *range_mm = set->range_mm;
    const uint16_t *beam = set->beam;
    size_t s;
    size_t e;
    for (size_t k = first; prv_set_run(set, k, &s, &e); k = e + 1u) {
        for (size_t j = s; j <= e; ++j) {
            const lloc_point_t p = pt[j];
            const lloc_real_t r = range_mm != NULL ? prv_range(range_mm, beam, j)
                                                   : LLOC_SQRT(p.x_m * p.x_m + p.y_m * p.y_m);
            const lloc_real_t pn = l.nx * p.x_m + l.ny * p.y_m;  /* r cos(phi - psi) */
            const lloc_real_t pt_t = tx * p.x_m + ty * p.y_m;    /* r sin(phi - psi) */
            const lloc_real_t sr = sr0 + sr1 * r;
            const lloc_real_t cosr = r > LLOC_R(0.0) ? pn / r : LLOC_R(0.0);
            const lloc_real_t s2 = sr * sr * cosr * cosr + sphi2 * pt_t * pt_t;
            const lloc_real_t u = tx * (p.x_m - cx) + ty * (p.y_m - cy);
            su2s2 += u * u * s2;
            sus2 += u * s2;
            ss2 += s2;
            suc += u * cosr;
            su2c += u * u * cosr;
            sc += cosr;
        }
    }
    const lloc_real_t e0 = tx * cx + ty * cy;
    const lloc_real_t var_psi = su2s2 / (h * h);
    const lloc_real_t cov_pn = -sus2 / (n * h);
    const lloc_real_t var_nu = ss2 / (n * n);
    const lloc_real_t jpsi = -suc / h;         /* dpsi/db */
    const lloc_real_t jrho = e0 * jpsi + sc / n; /* drho/db */
    const lloc_real_t sb2 = cfg->sigma_bias_m * cfg->sigma_bias_m;
    /* a tilt: the error differs by D between the ends, point k moves by (u_k / len) D c_k */
    const lloc_real_t len = LLOC_SQRT(LLOC_R(12.0) * f->suu / n) + LLOC_R(1e-3);
    const lloc_real_t kpsi = -su2c / (h * len);
    const lloc_real_t krho = e0 * kpsi + suc / (n * len);
    const lloc_real_t st2 = cfg->sigma_tilt_m * cfg->sigma_tilt_m;
    seg->line.cov.aa = var_psi + sb2 * jpsi * jpsi + st2 * kpsi * kpsi;
    seg->line.cov.ab = e0 * var_psi + cov_pn + sb2 * jpsi * jrho + st2 * kpsi * krho;
    seg->line.cov.bb = e0 * e0 * var_psi + LLOC_R(2.0) * e0 * cov_pn + var_nu + sb2 * jrho * jrho + st2 * krho * krho;
    seg->dbias[0] = jpsi;
    seg->dbias[1] = jrho;

    seg->line.angle_rad = lloc_wrap_pi(LLOC_ATAN2(l.ny, l.nx));
    seg->line.dist_m = l.c;
    prv_fit_ends(&l, pt[first], pt[last], seg);
    seg->n_points = (uint16_t)n;
    seg->first_beam = (uint16_t)first;  /* point indices; the caller maps them to beams */
    seg->last_beam = (uint16_t)last;
    seg->threshold_m = LLOC_R(0.0);
    return lloc_isfinite(seg->line.angle_rad) && lloc_isfinite(seg->line.dist_m) &&
           lloc_isfinite(seg->line.cov.aa) && lloc_isfinite(seg->line.cov.ab) && lloc_isfinite(seg->line.cov.bb) &&
           lloc_isfinite(seg->dbias[0]) && lloc_isfinite(seg->dbias[1]);
}

lloc_status_t lloc_lines_fit(const lloc_lines_cfg_t *cfg, const lloc_point_t *pts, size_t n, lloc_segment_t *seg)
{
    if (cfg == NULL || pts == NULL || seg == NULL || n < 2u || n > LLOC_CFG_MAX_BEAMS) {
        return LLOC_ERR_ARG;
    }
    for (size_t k = 0; k < n; ++k) {
        if (!lloc_isfinite(pts[k].x_m) || !lloc_isfinite(pts[k].y_m)) {
            return LLOC_ERR_NONFINITE;
        }
    }
    const prv_set_t set = {pts, NULL, NULL, NULL, 0u, n - 1u};
    lloc_segment_t s;
    (void)memset(&s, 0, sizeof s);
    prv_fit_t f;
    if (!prv_fit_line(cfg->fit, &set, NULL, &f) || !prv_fit_out(cfg, &set, &f, &s)) {
        return LLOC_ERR_DEGENERATE;
    }
    s.first_beam = 0u;
    s.last_beam = 0u;
    *seg = s;
    return LLOC_OK;
}

/* ---- scan -> points --------------------------------------------------------------------- */

lloc_real_t lloc_lines_beam_offset_s(const lloc_lines_cfg_t *cfg, uint16_t n_beams, uint16_t i)
{
    if (n_beams < 2u || i >= n_beams) {
        return LLOC_R(0.0);
    }
    const lloc_real_t frac = (lloc_real_t)i / (lloc_real_t)(n_beams - 1u);
    return (lloc_real_t)(i % cfg->n_sweeps) * cfg->sweep_s + frac * cfg->fov_share * cfg->sweep_s;
}

lloc_real_t lloc_lines_ref_offset_s(const lloc_lines_cfg_t *cfg, uint16_t n_beams)
{
    /* beam 0 is the earliest (offset 0); the latest is among the last n_sweeps beams, since a
     * later sweep starts after the whole field of an earlier one (fov_share <= 1) */
    lloc_real_t hi = LLOC_R(0.0);
    for (uint16_t k = 0; k < cfg->n_sweeps && k < n_beams; ++k) {
        const lloc_real_t o = lloc_lines_beam_offset_s(cfg, n_beams, (uint16_t)(n_beams - 1u - k));
        hi = o > hi ? o : hi;
    }
    return LLOC_R(0.5) * hi;
}

/* De-skew of one scan (lines.h, lloc_lines_twist_t): the twist and the timing, prepared once, so
 * a beam's time is (i mod ns) T + i per_beam - t_ref without a division per beam. */
typedef struct {
    lloc_real_t vx, vy, w;  /* the twist */
    lloc_real_t t_ref;      /* reference time after beam 0 */
    lloc_real_t sweep_s;    /* T */
    lloc_real_t per_beam_s; /* fov_share T / (N - 1) */
    uint16_t n_sweeps;
} prv_deskew_t;

/* Point p of beam i (measured at tau_i = off_i - t_ref) as seen from the sensor at t_ref,
 * p_ref = R(w tau) p + t(tau), to second order in th = w tau: cos th = 1 - th^2/2, sin th = th,
 * t(tau) = tau (vx, vy). A scan lasts 20 ms, so |th| <= 0.02 rad below 2 rad/s: the terms left
 * out (th^3/6 |p|, tau th |v| / 2) stay below 0.1 mm at 8 m and 1 m/s (lines.h, "Per-beam
 * timing"); 10 flops a point, the cost the M4F cycle budget allows (docs/lines.md). */
static lloc_point_t prv_deskew(const prv_deskew_t *d, uint16_t i, lloc_point_t p)
{
    const lloc_real_t tau = (lloc_real_t)(i % d->n_sweeps) * d->sweep_s + (lloc_real_t)i * d->per_beam_s - d->t_ref;
    const lloc_real_t th = d->w * tau;
    const lloc_real_t cs = LLOC_R(1.0) - LLOC_R(0.5) * th * th;
    lloc_point_t q;
    q.x_m = cs * p.x_m - th * p.y_m + tau * d->vx;
    q.y_m = th * p.x_m + cs * p.y_m + tau * d->vy;
    return q;
}

static lloc_status_t prv_points(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan, const prv_deskew_t *dsk,
                                lloc_lines_work_t *w, size_t *n_pts, lloc_lines_stats_t *st)
{
    const uint16_t nb = scan->n_beams;
#if LLOC_CFG_LINES_TRIG_TABLE
    if (!(w->trig_n == nb && (uint16_t)(w->trig_check ^ 0xA5A5u) == nb && w->trig_start_rad == scan->start_angle_rad &&
          w->trig_inc_rad == scan->increment_rad)) {
        for (uint16_t i = 0; i < nb; ++i) {
            const lloc_real_t ang = scan->start_angle_rad + (lloc_real_t)i * scan->increment_rad;  /* eqs. 17-18 */
            w->cos_b[i] = LLOC_COS(ang);
            w->sin_b[i] = LLOC_SIN(ang);
        }
        w->trig_start_rad = scan->start_angle_rad;
        w->trig_inc_rad = scan->increment_rad;
        w->trig_n = nb;
        w->trig_check = (uint16_t)(nb ^ 0xA5A5u);
    }
#endif
    const lloc_real_t rmin = cfg->min_range_m;
    const lloc_real_t rmax = cfg->max_range_m;
    /* gap-free runs: bit k of w->gap is set where a run ends (a jump > max_gap to point k + 1,
     * or the last point); marked as the points are made, from the previous point kept at hand */
    const lloc_real_t g2 = cfg->max_gap_m * cfg->max_gap_m;
    (void)memset(w->gap, 0, ((nb + 31u) / 32u) * sizeof w->gap[0]);
    lloc_point_t prev = {LLOC_R(0.0), LLOC_R(0.0)};
    size_t n = 0;
    for (uint16_t i = 0; i < nb; ++i) {
        if (scan->status[i] != LLOC_BEAM_OK) {
            st->n_invalid++;
            continue;
        }
        const lloc_real_t r = (lloc_real_t)scan->range_mm[i] * LLOC_R(0.001);
        if (r < rmin) {
            st->n_too_near++;  /* paper: nearer than 40 cm is noise */
            continue;
        }
        if (r > rmax) {
            st->n_too_far++;
            continue;
        }
        lloc_point_t p;
#if LLOC_CFG_LINES_TRIG_TABLE
        p.x_m = r * w->cos_b[i];
        p.y_m = r * w->sin_b[i];
#else
        /* no table: the same angle and functions, so the same cos/sin as the table would hold */
        const lloc_real_t ang = scan->start_angle_rad + (lloc_real_t)i * scan->increment_rad;  /* eqs. 17-18 */
        p.x_m = r * LLOC_COS(ang);
        p.y_m = r * LLOC_SIN(ang);
#endif
        if (dsk != NULL) {
            p = prv_deskew(dsk, i, p);
        }
        if (n > 0u) {
            const lloc_real_t dx = p.x_m - prev.x_m;
            const lloc_real_t dy = p.y_m - prev.y_m;
            if (dx * dx + dy * dy > g2) {
                lloc_bits_set(w->gap, n - 1u);
            }
        }
        w->pt[n] = p;
        w->beam[n] = i;
        prev = p;
        n++;
    }
    (void)memset(w->bits, 0, ((n + 31u) / 32u) * sizeof w->bits[0]);
    st->n_points = (uint16_t)n;
    if (n == 0u) {
        return LLOC_ERR_DEGENERATE;
    }
    lloc_bits_set(w->gap, n - 1u);
    *n_pts = n;
    return LLOC_OK;
}

/* Is the end point k of a fit an outlier of it? Catches the points of the next wall that a corner
 * lets within thr of this one. Either test trims it:
 *  - farther than max(thr / 2, 3 sigma across the line), sigma from the noise model;
 *  - farther than LLOC_LINES_TRIM_FLOOR_M and more than 3 times the spread of the other points:
 *    the externally studentised residual d / (s_(k) sqrt(1 - h_k)) > 3, with the leverage
 *    h_k = 1/n + u_k^2 / Suu and s_(k)^2 = (SSR - d^2 / (1 - h_k)) / (n - 3) (SSR = lambda_min, the
 *    fit's sum of squared distances). This one adapts to the data: on clean walls it finds corner
 *    points a few mm off that the noise model (1 cm) would keep (docs/lines.md, "Short segments
 *    at corners"). */
static bool prv_end_off(const lloc_lines_cfg_t *cfg, const prv_set_t *set, const prv_fit_t *f, size_t k,
                        lloc_real_t thr)
{
    const prv_line_t *l = &f->l;
    const lloc_point_t p = set->pt[k];
    const lloc_real_t r = prv_range(set->range_mm, set->beam, k);
    const lloc_real_t d = prv_dist(l, p);
    const lloc_real_t sr = cfg->sigma_r0_m + cfg->sigma_r1 * r;
    const lloc_real_t pn = l->nx * p.x_m + l->ny * p.y_m;
    const lloc_real_t pt = -l->ny * p.x_m + l->nx * p.y_m;
    const lloc_real_t s2 = sr * sr * (pn * pn) / (r * r) + cfg->sigma_phi_rad * cfg->sigma_phi_rad * pt * pt;
    const lloc_real_t g = LLOC_R(0.5) * thr;
    if (d > g && d * d > LLOC_R(9.0) * s2) {
        return true;
    }
    if (!(d > LLOC_LINES_TRIM_FLOOR_M) || !(f->n > LLOC_R(3.0))) {
        return false;
    }
    const lloc_real_t u = -l->ny * (p.x_m - f->o.x_m - f->mx) + l->nx * (p.y_m - f->o.y_m - f->my);
    const lloc_real_t hk = LLOC_R(1.0) / f->n + u * u / f->suu;
    if (!(hk < LLOC_R(1.0))) {
        return false;
    }
    const lloc_real_t s2k = (f->ssr - d * d / (LLOC_R(1.0) - hk)) / (f->n - LLOC_R(3.0));
    return d * d > LLOC_R(9.0) * (LLOC_R(1.0) - hk) * (s2k > LLOC_R(0.0) ? s2k : LLOC_R(0.0));
}

/* Output of one extraction: the array, its fill and the counters. */
typedef struct {
    lloc_segment_t *seg;
    size_t cap;
    size_t *n;
    lloc_lines_stats_t *st;
} prv_out_t;

/* ---- the paper's extractor ---------------------------------------------------------------- */

/* The numeric interface of lines_flow_priv.h (its comment), in lloc_real_t metres. */
static size_t prv_n2(const lloc_lines_cfg_t *cfg) { return lloc_lines_n2(cfg); }
static lloc_real_t prv_cfg_thr(const lloc_lines_cfg_t *cfg) { return cfg->dist_thresh_m; }
static lloc_real_t prv_cfg_thr_min(const lloc_lines_cfg_t *cfg) { return cfg->dist_thresh_min_m; }
static lloc_real_t prv_cfg_thr_max(const lloc_lines_cfg_t *cfg) { return cfg->dist_thresh_max_m; }
static lloc_real_t prv_thr_scaled(const lloc_lines_cfg_t *cfg, lloc_real_t d) { return cfg->dyn_scale * d; }
static lloc_real_t prv_gap2_max(const lloc_lines_cfg_t *cfg) { return cfg->max_gap_m * cfg->max_gap_m; }

static lloc_real_t prv_gap2(lloc_point_t p, lloc_point_t q)
{
    const lloc_real_t dx = p.x_m - q.x_m;
    const lloc_real_t dy = p.y_m - q.y_m;
    return dx * dx + dy * dy;
}

/* The seed's inliers: summed again from the first inlier as the origin (float sums of squares
 * relative to a point near the others do not cancel), then refitted. */
static void prv_seed_start(prv_sums_t *in, const prv_sums_t *group, lloc_point_t p)
{
    (void)group;
    prv_sums_reset(in, p);
}

static void prv_seed_in(prv_sums_t *in, lloc_point_t p, bool first)
{
    if (first) {
        prv_sums_reset(in, p);
    }
    prv_sums_add(in, p);
}

static void prv_seed_out(prv_sums_t *in, lloc_point_t p)
{
    (void)in;
    (void)p;
}

static bool prv_seed_refit(uint8_t fit, const prv_sums_t *in, size_t n_in, size_t n1, prv_line_t *l)
{
    (void)n_in;
    (void)n1;
    return prv_sums_line(fit, in, l);
}

/* prv_emit's fits sum the members again, from the set's first point as the origin (float
 * accuracy): no members' sums are kept, a claimed or a trimmed point changes none. */
static void prv_members_claim(prv_sums_t *s, lloc_point_t p)
{
    (void)s;
    (void)p;
}

static void prv_members_drop(prv_sums_t *s, lloc_point_t p)
{
    (void)s;
    (void)p;
}

static uint16_t prv_fit_count(const prv_fit_t *f) { return (uint16_t)f->n; }

/* With h >= 1e-6 no output can be non-finite: points within max_range_m <= 1000 m and the noise
 * bounds of lloc_lines_cfg_validate keep every covariance term below 1e34. */
static bool prv_fit_thin(const prv_fit_t *f) { return !(f->h >= LLOC_R(1e-6)); }

static bool prv_fit_emit(const lloc_lines_cfg_t *cfg, const prv_set_t *set, const prv_fit_t *f, lloc_segment_t *seg,
                         prv_out_t *o)
{
    (void)o;
    return prv_fit_out(cfg, set, f, seg);
}

static bool prv_seg_short(const lloc_lines_cfg_t *cfg, const lloc_segment_t *seg)
{
    const lloc_real_t dx = seg->p2.x_m - seg->p1.x_m;
    const lloc_real_t dy = seg->p2.y_m - seg->p1.y_m;
    return dx * dx + dy * dy < cfg->min_length_m * cfg->min_length_m;
}

static void prv_seg_thr(lloc_segment_t *seg, lloc_real_t thr) { seg->threshold_m = thr; }

/* ---- split and merge ----------------------------------------------------------------------- */

#if LLOC_CFG_LINES_SPLIT_MERGE
/* The farthest point of (s, e) from the chord p_s -> p_e (iterative end-point fit), and whether it
 * is farther than thr. */
static bool prv_chord_split(const lloc_lines_work_t *w, size_t s, size_t e, lloc_real_t thr, size_t *kmax)
{
    const lloc_point_t a = w->pt[s];
    const lloc_real_t dx = w->pt[e].x_m - a.x_m;
    const lloc_real_t dy = w->pt[e].y_m - a.y_m;
    const lloc_real_t len = LLOC_SQRT(dx * dx + dy * dy);
    lloc_real_t dmax = LLOC_R(0.0);
    *kmax = s;
    for (size_t j = s + 1u; j < e; ++j) {
        const lloc_real_t px = w->pt[j].x_m - a.x_m;
        const lloc_real_t py = w->pt[j].y_m - a.y_m;
        /* |cross| = len * distance; a zero-length chord degrades to distance * 0: use |p - a| */
        const lloc_real_t d = len > LLOC_R(1e-6) ? LLOC_FABS(dx * py - dy * px) : LLOC_SQRT(px * px + py * py);
        if (d > dmax) {
            dmax = d;
            *kmax = j;
        }
    }
    if (len > LLOC_R(1e-6)) {
        dmax /= len;
    }
    return dmax > thr;
}
#endif /* LLOC_CFG_LINES_SPLIT_MERGE */


/* prv_emit, prv_select, prv_lsq_seed, prv_lsq_grow, prv_lsq; prv_split_merge */
#define LLOC_LINES_FLOW_CFG lloc_lines_cfg_t
#define LLOC_LINES_FLOW_WORK lloc_lines_work_t
#define LLOC_LINES_FLOW_POINT lloc_point_t
#define LLOC_LINES_FLOW_SUMS prv_sums_t
#define LLOC_LINES_FLOW_LINE prv_line_t
#define LLOC_LINES_FLOW_SET prv_set_t
#define LLOC_LINES_FLOW_FIT prv_fit_t
#define LLOC_LINES_FLOW_SEG lloc_segment_t
#define LLOC_LINES_FLOW_OUT prv_out_t
#define LLOC_LINES_FLOW_DIST lloc_real_t
#define LLOC_LINES_FLOW_GAP2 lloc_real_t
#define LLOC_LINES_FLOW_DYNAMIC 1
#define LLOC_LINES_FLOW_NOINLINE
#define LLOC_LINES_FLOW_LAZY 0 /* every inlier refits: no bound on the float fit's rounding is kept */
#include "lines_flow_priv.h"

/* ---- split and merge: lines_flow_priv.h (prv_chord_split above it) ------------------------ */

lloc_status_t lloc_lines_extract(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan, lloc_lines_work_t *work,
                                 lloc_segment_t *out, size_t cap, size_t *n_out, lloc_lines_stats_t *stats)
{
    return lloc_lines_extract_moving(cfg, scan, NULL, work, out, cap, n_out, stats);
}

lloc_status_t lloc_lines_extract_moving(const lloc_lines_cfg_t *cfg, const lloc_scan_t *scan,
                                        const lloc_lines_twist_t *twist, lloc_lines_work_t *work, lloc_segment_t *out,
                                        size_t cap, size_t *n_out, lloc_lines_stats_t *stats)
{
    lloc_lines_stats_t st;
    (void)memset(&st, 0, sizeof st);
    if (stats != NULL) {
        *stats = st;
    }
    if (n_out != NULL) {
        *n_out = 0;
    }
    if (cfg == NULL || scan == NULL || work == NULL || n_out == NULL || (out == NULL && cap > 0u)) {
        return LLOC_ERR_ARG;
    }
    if (lloc_lines_cfg_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_RANGE;
    }
    if (!lloc_isfinite(scan->start_angle_rad) || !lloc_isfinite(scan->increment_rad)) {
        return LLOC_ERR_NONFINITE;
    }
    if (scan->n_beams == 0u || scan->n_beams > LLOC_CFG_MAX_BEAMS || scan->increment_rad == LLOC_R(0.0) ||
        LLOC_FABS(scan->increment_rad) * (lloc_real_t)(scan->n_beams - 1u) > LLOC_TWO_PI + LLOC_R(1e-3)) {
        return LLOC_ERR_ARG;
    }
    prv_deskew_t dsk;
    bool moving = twist != NULL && cfg->deskew != 0u;
    if (moving) {
        if (!lloc_isfinite(twist->vx_m_s) || !lloc_isfinite(twist->vy_m_s) || !lloc_isfinite(twist->w_rad_s)) {
            return LLOC_ERR_NONFINITE;
        }
        /* a sensor at rest needs no de-skew: the same points, without the work */
        moving = twist->vx_m_s != LLOC_R(0.0) || twist->vy_m_s != LLOC_R(0.0) || twist->w_rad_s != LLOC_R(0.0);
        dsk.vx = twist->vx_m_s;
        dsk.vy = twist->vy_m_s;
        dsk.w = twist->w_rad_s;
        dsk.t_ref = lloc_lines_ref_offset_s(cfg, scan->n_beams);
        dsk.sweep_s = cfg->sweep_s;
        dsk.per_beam_s = scan->n_beams >= 2u ? cfg->fov_share * cfg->sweep_s / (lloc_real_t)(scan->n_beams - 1u)
                                             : LLOC_R(0.0);
        dsk.n_sweeps = cfg->n_sweeps;
    }
    size_t n_pts = 0;
    lloc_status_t rc = prv_points(cfg, scan, moving ? &dsk : NULL, work, &n_pts, &st);
    prv_out_t o = {out, cap, n_out, &st};
    if (rc == LLOC_OK) {
#if LLOC_CFG_LINES_SPLIT_MERGE
        if (cfg->algorithm == LLOC_LINES_ALGO_SPLIT_MERGE) {
            prv_split_merge(cfg, work, scan->range_mm, n_pts, &o);
        } else
#endif
        {
            prv_lsq(cfg, work, scan->range_mm, n_pts, &o);
        }
        rc = st.n_full > 0u ? LLOC_ERR_FULL : LLOC_OK;
    }
    if (stats != NULL) {
        *stats = st;
    }
    return rc;
}
