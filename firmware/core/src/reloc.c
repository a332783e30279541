/* Global localization against the line map (reloc.h, docs/reloc.md): an interpretation-tree
 * search over (segment pair, map-line pair) pairings (Grimson & Lozano-Pérez 1987; Arras,
 * Castellanos & Siegwart, ICRA 2002), every pose scored on the whole scan with negative
 * information, the best few verified over scans. Bounded work per step, static memory. */
#include "lineloc/reloc.h"

#include <string.h>

#include "bits_priv.h"

_Static_assert(LLOC_CFG_MAX_MAP_LINES < LLOC_RELOC_NONE, "map line indices and NONE fit uint16_t");
_Static_assert(LLOC_CFG_RELOC_BUCKETS >= 8u && LLOC_CFG_RELOC_BUCKETS <= 255u, "buckets fit uint8_t");
_Static_assert(LLOC_CFG_RELOC_MAX_LOCAL >= 2u && LLOC_CFG_RELOC_MAX_LOCAL <= 32u, "segment indices fit uint8_t");
_Static_assert(LLOC_CFG_RELOC_MAX_HYP >= 2u && LLOC_CFG_RELOC_MAX_HYP <= 32u, "hypotheses: indices, reserve");
_Static_assert(LLOC_CFG_RELOC_MAX_SCAN_SEG >= 2u && LLOC_CFG_RELOC_MAX_SCAN_SEG <= 1024u, "segments scored");
_Static_assert(LLOC_RELOC_OPS_RESERVE < 1000u, "the reserve fits the smallest budget_ops");

/* ---- work units (docs/reloc.md, "Work budget") ------------------------------------------- */

/* One unit = one segment-line or ray-wall test; heavier steps count as several (the constants
 * below, set from instruction counts on the Cortex-M4F under QEMU: 25-55 instructions per unit
 * in docs/reloc.md's scenes). A sinf/cosf call counts PRV_OPS_TRIG (newlib-nano: 96 each). */
#define PRV_OPS_TRIG 3u
/* a level-0 node (segment pair, sign of a): cos/sin of psi_a and of psi_a - psi_b */
#define PRV_OPS_OPEN (1u + 4u * PRV_OPS_TRIG)
/* a level-1 node: the line's length and normal, the extent range, the first level-2 window */
#define PRV_OPS_LEVEL1 (9u + 2u * PRV_OPS_TRIG)
/* a level-2 window opened (its distance range) */
#define PRV_OPS_WINDOW 3u
/* a level-2 node: the second line's length, its end points' check against segment b */
#define PRV_OPS_NODE2 4u
/* a candidate pose: the first line's geometry, the second's normal, theta, the 2x2 solve */
#define PRV_OPS_CANDIDATE (4u + 2u * PRV_OPS_TRIG)
/* the two segments' extent tests at a candidate pose (with their normal equations) */
#define PRV_OPS_EXTENT 5u
/* a near wall in the free-space check: its length and normal, two end-point bearings (prv_atan2),
 * its beam index ranges */
#define PRV_OPS_SECTOR 10u
/* one beam range of a sector: the first beam's direction (a small rotation) */
#define PRV_OPS_RANGE 1u
/* a segment-line test whose angle fits: the line's geometry, the distance and extent tests */
#define PRV_OPS_ANGLE_HIT 3u
/* a scan segment in a score: checks, length, reach (first pass); checks again, world end points
 * and angle (second pass) */
#define PRV_OPS_SEG_PREP 4u
/* a line of a caller's map in the public score's cull: all its checks (the search's own lines
 * were checked by lloc_reloc_start and cost 1) */
#define PRV_OPS_CULL_CHECKED 5u

#define PRV_B LLOC_CFG_RELOC_BUCKETS
#define PRV_NEAR_WORDS ((LLOC_CFG_MAX_MAP_LINES + 31u) / 32u)
#define PRV_BEAM_WORDS ((LLOC_CFG_MAX_BEAMS + 31u) / 32u)

/* angles beyond this (rad) are not angles of a working sensor (lloc_wrap_pi stays exact) */
#define PRV_MAX_ANGLE_RAD LLOC_R(100.0)
/* smallest usable angular increment of a scan, rad (the largest is pi) */
#define PRV_MIN_INC_RAD LLOC_R(1.0e-4)
/* a motion step beyond this (m) is not a motion of one cycle */
#define PRV_MAX_MOTION_M LLOC_R(1000.0)
/* shortest segment scored, m */
#define PRV_MIN_SEG_M LLOC_R(1.0e-3)
/* the sensor this close to a wall's line sees no beam cross it, m */
#define PRV_MIN_WALL_DIST_M LLOC_R(1.0e-3)
/* saturation of a hypothesis' age (its mean becomes a running mean) */
#define PRV_AGE_MAX 10000u

typedef struct {
    uint32_t used;
    uint32_t limit;
} prv_work_t;

/* Spend n units if the limit allows (never beyond it). */
static bool prv_spend(prv_work_t *w, uint32_t n)
{
    if (w->used > w->limit || n > w->limit - w->used) {
        return false;
    }
    w->used += n;
    return true;
}

typedef enum { PRV_OK = 0, PRV_REJECT, PRV_BUDGET } prv_res_t;

/* ---- configuration ----------------------------------------------------------------------- */

void lloc_reloc_cfg_default(lloc_reloc_cfg_t *cfg)
{
    cfg->min_pair_angle_rad = LLOC_R(0.35);
    cfg->angle_tol_rad = LLOC_R(0.05);
    cfg->length_slack_m = LLOC_R(0.3);
    cfg->min_seg_length_m = LLOC_R(0.4);
    cfg->heading_gate_sigmas = LLOC_R(3.0);
    cfg->match_psi_rad = LLOC_R(0.05);
    cfg->match_rho_m = LLOC_R(0.10);
    cfg->through_margin_m = LLOC_R(0.30);
    cfg->beam_stride = 6u;
    cfg->budget_ops = 25000u;
    cfg->verify_cycles = 5u;
    cfg->min_match_share = LLOC_R(0.6);
    cfg->max_through_share = LLOC_R(0.05);
    cfg->accept_margin = LLOC_R(0.15);
    /* the truth explains 0.95-1.0 of a scan in the simulator; on the LEGO arena's first-scan map a
     * lone survivor explaining 0.6-0.85 was taken 97 cm / 89 deg off */
    cfg->accept_min_score = LLOC_R(0.85);
    cfg->init_sigma_xy_m = LLOC_R(0.15);
    cfg->init_sigma_theta_rad = LLOC_R(0.05);
}

/* lo < x <= hi (open_lo) or lo <= x <= hi; NaN fails both */
static bool prv_in(lloc_real_t x, lloc_real_t lo, lloc_real_t hi, bool open_lo)
{
    return (open_lo ? x > lo : x >= lo) && x <= hi;
}

lloc_status_t lloc_reloc_cfg_validate(const lloc_reloc_cfg_t *cfg, const char **bad_field)
{
    const char *bad = NULL;
    if (cfg == NULL) {
        return LLOC_ERR_ARG;
    }
    if (!prv_in(cfg->min_pair_angle_rad, LLOC_R(0.05), LLOC_R(1.5), false)) {
        bad = "reloc.min_pair_angle_rad";
    } else if (!prv_in(cfg->angle_tol_rad, LLOC_R(0.0), LLOC_R(0.3), true)) {
        bad = "reloc.angle_tol_rad";
    } else if (!prv_in(cfg->length_slack_m, LLOC_R(0.0), LLOC_R(5.0), false)) {
        bad = "reloc.length_slack_m";
    } else if (!prv_in(cfg->min_seg_length_m, LLOC_R(0.05), LLOC_R(10.0), false)) {
        bad = "reloc.min_seg_length_m";
    } else if (!prv_in(cfg->heading_gate_sigmas, LLOC_R(0.0), LLOC_R(10.0), false)) {
        bad = "reloc.heading_gate_sigmas";
    } else if (!prv_in(cfg->match_psi_rad, LLOC_R(0.0), LLOC_R(0.3), true)) {
        bad = "reloc.match_psi_rad";
    } else if (!prv_in(cfg->match_rho_m, LLOC_R(0.0), LLOC_R(1.0), true)) {
        bad = "reloc.match_rho_m";
    } else if (!prv_in(cfg->through_margin_m, LLOC_R(0.0), LLOC_R(5.0), true)) {
        bad = "reloc.through_margin_m";
    } else if (cfg->beam_stride < 1u || cfg->beam_stride > 64u) {
        bad = "reloc.beam_stride";
    } else if (cfg->budget_ops < 1000u || cfg->budget_ops > 10000000u) {
        bad = "reloc.budget_ops";
    } else if (cfg->verify_cycles < 1u || cfg->verify_cycles > 100u) {
        bad = "reloc.verify_cycles";
    } else if (!prv_in(cfg->min_match_share, LLOC_R(0.0), LLOC_R(1.0), true)) {
        bad = "reloc.min_match_share";
    } else if (!prv_in(cfg->max_through_share, LLOC_R(0.0), LLOC_R(1.0), false)) {
        bad = "reloc.max_through_share";
    } else if (!prv_in(cfg->accept_margin, LLOC_R(0.0), LLOC_R(1.0), false)) {
        bad = "reloc.accept_margin";
    } else if (!prv_in(cfg->accept_min_score, LLOC_R(0.0), LLOC_R(1.0), false)) {
        bad = "reloc.accept_min_score";
    } else if (!prv_in(cfg->init_sigma_xy_m, LLOC_R(0.0), LLOC_R(10.0), true)) {
        bad = "reloc.init_sigma_xy_m";
    } else if (!prv_in(cfg->init_sigma_theta_rad, LLOC_R(0.0), LLOC_R(3.2), true)) {
        bad = "reloc.init_sigma_theta_rad";
    }
    if (bad_field != NULL) {
        *bad_field = bad;
    }
    return bad == NULL ? LLOC_OK : LLOC_ERR_RANGE;
}

void lloc_reloc_init(lloc_reloc_t *r)
{
    if (r == NULL) {
        return;
    }
    (void)memset(r, 0, sizeof *r);
    r->status = LLOC_RELOC_IDLE;
}

/* ---- small geometry ---------------------------------------------------------------------- */

static lloc_real_t prv_minr(lloc_real_t a, lloc_real_t b) { return a < b ? a : b; }
static lloc_real_t prv_maxr(lloc_real_t a, lloc_real_t b) { return a > b ? a : b; }

/* wrap_pi without floorf for angles within (-3 pi, 3 pi] (the sum of two wrapped angles) */
static lloc_real_t prv_wrap_near(lloc_real_t a)
{
    if (a > LLOC_PI) {
        a -= LLOC_TWO_PI;
    } else if (a <= -LLOC_PI) {
        a += LLOC_TWO_PI;
    }
    return (a > LLOC_PI || a <= -LLOC_PI) ? lloc_wrap_pi(a) : a;
}

/* |wrap(a - b)| in [0, pi] without floorf on the common path (a, b within (-3 pi, 3 pi]) */
static lloc_real_t prv_angle_dist(lloc_real_t a, lloc_real_t b)
{
    lloc_real_t d = LLOC_FABS(a - b);
    if (d > LLOC_PI) {
        d = d < LLOC_R(3.0) * LLOC_PI ? LLOC_FABS(d - LLOC_TWO_PI) : LLOC_FABS(lloc_wrap_pi(a - b));
    }
    return d;
}

/* |a - b| folded to [0, pi/2]: how far two lines' directions are from parallel */
static lloc_real_t prv_fold(lloc_real_t d)
{
    d = LLOC_FABS(lloc_wrap_pi(d));
    return d > LLOC_R(0.5) * LLOC_PI ? LLOC_PI - d : d;
}

static bool prv_coord_ok(lloc_real_t v)
{
    return lloc_isfinite(v) && LLOC_FABS(v) <= LLOC_RELOC_MAX_COORD_M;
}

static bool prv_angle_ok(lloc_real_t a)
{
    return lloc_isfinite(a) && LLOC_FABS(a) <= PRV_MAX_ANGLE_RAD;
}

static bool prv_pose_ok(const lloc_pose_t *p)
{
    return prv_coord_ok(p->x_m) && prv_coord_ok(p->y_m) && prv_angle_ok(p->theta_rad);
}

/* a (+) b: pose b given in the frame of pose a */
static lloc_pose_t prv_compose(const lloc_pose_t *a, const lloc_pose_t *b)
{
    const lloc_real_t c = LLOC_COS(a->theta_rad);
    const lloc_real_t s = LLOC_SIN(a->theta_rad);
    lloc_pose_t o;
    o.x_m = a->x_m + c * b->x_m - s * b->y_m;
    o.y_m = a->y_m + s * b->x_m + c * b->y_m;
    o.theta_rad = lloc_wrap_pi(a->theta_rad + b->theta_rad);
    return o;
}

/* robot -> world at (c, s, t) */
static lloc_point_t prv_to_world(lloc_real_t c, lloc_real_t s, const lloc_pose_t *t, const lloc_point_t *q)
{
    lloc_point_t w;
    w.x_m = c * q->x_m - s * q->y_m + t->x_m;
    w.y_m = s * q->x_m + c * q->y_m + t->y_m;
    return w;
}

/* cos, sin of a small angle d (|d| <= 0.6 rad: Taylor to d^8; worst error 4.4e-7, measured by
 * test_fast_trig_accuracy) */
static void prv_sincos_small(lloc_real_t d, lloc_real_t *c, lloc_real_t *s)
{
    const lloc_real_t d2 = d * d;
    *c = LLOC_R(1.0) - d2 * (LLOC_R(0.5) - d2 * (LLOC_R(1.0 / 24.0) - d2 * LLOC_R(1.0 / 720.0)));
    *s = d * (LLOC_R(1.0) - d2 * (LLOC_R(1.0 / 6.0) - d2 * (LLOC_R(1.0 / 120.0) - d2 * LLOC_R(1.0 / 5040.0))));
}

/* (c, s) turned by the small angle d */
static void prv_turn_small(lloc_real_t *c, lloc_real_t *s, lloc_real_t d)
{
    lloc_real_t cd, sd;
    prv_sincos_small(d, &cd, &sd);
    const lloc_real_t c2 = *c * cd - *s * sd;
    *s = *s * cd + *c * sd;
    *c = c2;
}

/* atan2 for the beam sectors (two per wall and score): Cephes atanf's reduction to
 * |z| <= tan(pi/8) and its polynomial; worst error 2.4e-7 rad in float, 8e-9 in double
 * (test_fast_trig_accuracy), a fraction of atan2f's 117 M4F instructions. */
static lloc_real_t prv_atan2(lloc_real_t y, lloc_real_t x)
{
    const lloc_real_t ax = LLOC_FABS(x), ay = LLOC_FABS(y);
    if (!(ax > LLOC_R(0.0) || ay > LLOC_R(0.0))) {
        return LLOC_R(0.0);
    }
    const bool steep = ay > ax;
    lloc_real_t z = steep ? ax / ay : ay / ax;  /* [0, 1] */
    lloc_real_t a = LLOC_R(0.0);
    if (z > LLOC_R(0.41421356237309503)) {
        a = LLOC_R(0.25) * LLOC_PI;
        z = (z - LLOC_R(1.0)) / (z + LLOC_R(1.0));
    }
    const lloc_real_t z2 = z * z;
    a += (((LLOC_R(8.05374449538e-2) * z2 - LLOC_R(1.38776856032e-1)) * z2 + LLOC_R(1.99777106478e-1)) * z2 -
          LLOC_R(3.33329491539e-1)) * z2 * z + z;
    a = steep ? LLOC_R(0.5) * LLOC_PI - a : a;
    a = x < LLOC_R(0.0) ? LLOC_PI - a : a;
    return y < LLOC_R(0.0) ? -a : a;
}

/* A map line as the scoring uses it: its end points and their difference (no square root, no
 * division), its stored angle and distance (the EKF's line). */
typedef struct {
    lloc_point_t m1;
    lloc_point_t m2;
    lloc_real_t dx;     /* m2 - m1 */
    lloc_real_t dy;
    lloc_real_t dd;     /* |m2 - m1|^2 */
    lloc_real_t alpha;  /* wrapped */
    lloc_real_t r;
} prv_mraw_t;

/* ... and as the generation uses it: with its length and unit direction. */
typedef struct {
    prv_mraw_t raw;
    lloc_real_t len;
    lloc_real_t ux;     /* (m2 - m1) / len */
    lloc_real_t uy;
    lloc_real_t var_alpha;
} prv_mline_t;

/* false when the line is unusable: NaN/Inf, beyond LLOC_RELOC_MAX_COORD_M, shorter than
 * LLOC_MAP_MIN_LENGTH_M */
static bool prv_mraw(const lloc_segment_t *s, prv_mraw_t *g)
{
    if (!prv_coord_ok(s->p1.x_m) || !prv_coord_ok(s->p1.y_m) || !prv_coord_ok(s->p2.x_m) ||
        !prv_coord_ok(s->p2.y_m) || !prv_angle_ok(s->line.angle_rad) || !lloc_isfinite(s->line.dist_m) ||
        LLOC_FABS(s->line.dist_m) > LLOC_R(2.0) * LLOC_RELOC_MAX_COORD_M) {
        return false;
    }
    g->dx = s->p2.x_m - s->p1.x_m;
    g->dy = s->p2.y_m - s->p1.y_m;
    g->dd = g->dx * g->dx + g->dy * g->dy;
    if (!(g->dd >= LLOC_MAP_MIN_LENGTH_M * LLOC_MAP_MIN_LENGTH_M)) {
        return false;
    }
    g->m1 = s->p1;
    g->m2 = s->p2;
    g->alpha = lloc_wrap_pi(s->line.angle_rad);
    g->r = s->line.dist_m;
    return true;
}

static bool prv_mline(const lloc_segment_t *s, prv_mline_t *g)
{
    if (!prv_mraw(s, &g->raw)) {
        return false;
    }
    g->len = LLOC_SQRT(g->raw.dd);
    g->ux = g->raw.dx / g->len;
    g->uy = g->raw.dy / g->len;
    const lloc_real_t va = s->line.cov.aa;
    g->var_alpha = (lloc_isfinite(va) && va > LLOC_R(0.0) && va < LLOC_R(10.0)) ? va : LLOC_R(0.0);
    return true;
}

/* A scan segment as the search uses it; false when unusable (NaN/Inf, huge, shorter than 1 mm). */
static bool prv_seg(const lloc_segment_t *s, lloc_reloc_seg_t *o)
{
    if (!prv_coord_ok(s->p1.x_m) || !prv_coord_ok(s->p1.y_m) || !prv_coord_ok(s->p2.x_m) ||
        !prv_coord_ok(s->p2.y_m) || !prv_angle_ok(s->line.angle_rad) || !prv_coord_ok(s->line.dist_m)) {
        return false;
    }
    const lloc_real_t dx = s->p2.x_m - s->p1.x_m;
    const lloc_real_t dy = s->p2.y_m - s->p1.y_m;
    const lloc_real_t len = LLOC_SQRT(dx * dx + dy * dy);
    if (!(len >= PRV_MIN_SEG_M)) {
        return false;
    }
    o->p1 = s->p1;
    o->p2 = s->p2;
    o->psi_rad = lloc_wrap_pi(s->line.angle_rad);
    o->rho_m = s->line.dist_m;
    o->len_m = len;
    const lloc_real_t va = s->line.cov.aa;
    /* no usable variance: 1 cm end-point noise, var = 2 sigma^2 / L^2 */
    o->var_psi_rad2 = (lloc_isfinite(va) && va > LLOC_R(0.0) && va < LLOC_R(10.0)) ? va
                                                                                  : LLOC_R(2.0e-4) / (len * len);
    return true;
}

/* How much of the world segment w1-w2 (normal angle alpha_s) map line g explains: the angle within
 * psi_tol (either normal sign), the segment's midpoint within rho_tol of the map segment's line
 * (measured there, so the test does not depend on where the world origin is), and only the part
 * that overlaps the map segment's extent. 0 when a test fails; on a hit (*nx, *ny) = the map
 * segment's unit normal. One square root, only on a hit. */
static bool prv_angle_fits(lloc_real_t alpha_s, lloc_real_t alpha_map, lloc_real_t psi_tol)
{
    const lloc_real_t d = prv_angle_dist(alpha_s, alpha_map);
    return d <= psi_tol || d >= LLOC_PI - psi_tol;
}

static lloc_real_t prv_explain(const prv_mraw_t *g, lloc_real_t alpha_s, const lloc_point_t *w1,
                               const lloc_point_t *w2, lloc_real_t psi_tol, lloc_real_t rho_tol, lloc_real_t *nx,
                               lloc_real_t *ny)
{
    if (!prv_angle_fits(alpha_s, g->alpha, psi_tol)) {
        return LLOC_R(0.0);
    }
    const lloc_real_t mx = LLOC_R(0.5) * (w1->x_m + w2->x_m) - g->m1.x_m;
    const lloc_real_t my = LLOC_R(0.5) * (w1->y_m + w2->y_m) - g->m1.y_m;
    const lloc_real_t cr = g->dx * my - g->dy * mx;  /* distance * |m2 - m1| */
    if (!(cr * cr <= rho_tol * rho_tol * g->dd)) {
        return LLOC_R(0.0);
    }
    /* positions along the map segment, in units of |m2 - m1|^2 */
    const lloc_real_t t1 = g->dx * (w1->x_m - g->m1.x_m) + g->dy * (w1->y_m - g->m1.y_m);
    const lloc_real_t t2 = g->dx * (w2->x_m - g->m1.x_m) + g->dy * (w2->y_m - g->m1.y_m);
    const lloc_real_t lo = prv_maxr(prv_minr(t1, t2), LLOC_R(0.0));
    const lloc_real_t hi = prv_minr(prv_maxr(t1, t2), g->dd);
    if (!(hi > lo)) {
        return LLOC_R(0.0);
    }
    const lloc_real_t len = LLOC_SQRT(g->dd);
    *nx = -g->dy / len;
    *ny = g->dx / len;
    return (hi - lo) / len;
}

/* ---- Gauss-Newton nudge onto the matched lines ------------------------------------------- */

/* Normal equations of the end points' distances to their matched map lines in (dx, dy, dtheta):
 * a[] = upper triangle of J^T W J (00 01 02 11 12 22), b = J^T W e. */
typedef struct {
    lloc_real_t a[6];
    lloc_real_t b[3];
    lloc_real_t w;
} prv_neq_t;

/* One matched segment w1-w2 on the map segment through m1 with unit normal (nx, ny) (its sign
 * cancels in J^T e), weighted by the overlap. */
static void prv_neq_add(prv_neq_t *q, lloc_real_t nx, lloc_real_t ny, const lloc_point_t *m1, const lloc_pose_t *p,
                        const lloc_point_t *w1, const lloc_point_t *w2, lloc_real_t weight)
{
    const lloc_point_t *w[2] = {w1, w2};
    for (int k = 0; k < 2; ++k) {
        const lloc_real_t e = nx * (w[k]->x_m - m1->x_m) + ny * (w[k]->y_m - m1->y_m);
        const lloc_real_t jt = -nx * (w[k]->y_m - p->y_m) + ny * (w[k]->x_m - p->x_m);
        const lloc_real_t h = LLOC_R(0.5) * weight;
        q->a[0] += h * nx * nx;
        q->a[1] += h * nx * ny;
        q->a[2] += h * nx * jt;
        q->a[3] += h * ny * ny;
        q->a[4] += h * ny * jt;
        q->a[5] += h * jt * jt;
        q->b[0] += h * nx * e;
        q->b[1] += h * ny * e;
        q->b[2] += h * jt * e;
    }
    q->w += weight;
}

/* One damped step: (A + lambda) d = -b; directions the matched lines do not constrain (a corridor's
 * length) stay put. The step is clipped to the matching tolerances. */
static void prv_neq_apply(const prv_neq_t *q, lloc_pose_t *p, lloc_real_t max_xy, lloc_real_t max_th)
{
    if (!(q->w > LLOC_R(0.0))) {
        return;
    }
    /* damping 5 % of the trace: a direction no matched line fixes stays put (with 0.1 %, walls a few
     * tenths of a degree off parallel turned a cm of cross-wall residual into cm along them) */
    const lloc_real_t lxy = LLOC_R(0.05) * (q->a[0] + q->a[3]) + LLOC_R(1e-9);
    const lloc_real_t lth = LLOC_R(0.05) * q->a[5] + LLOC_R(1e-9);
    /* Cholesky of the damped 3x3 */
    const lloc_real_t a00 = q->a[0] + lxy, a01 = q->a[1], a02 = q->a[2];
    const lloc_real_t a11 = q->a[3] + lxy, a12 = q->a[4], a22 = q->a[5] + lth;
    if (!(a00 > LLOC_R(0.0))) {
        return;
    }
    const lloc_real_t l00 = LLOC_SQRT(a00);
    const lloc_real_t l10 = a01 / l00, l20 = a02 / l00;
    const lloc_real_t d11 = a11 - l10 * l10;
    if (!(d11 > LLOC_R(0.0))) {
        return;
    }
    const lloc_real_t l11 = LLOC_SQRT(d11);
    const lloc_real_t l21 = (a12 - l20 * l10) / l11;
    const lloc_real_t d22 = a22 - l20 * l20 - l21 * l21;
    if (!(d22 > LLOC_R(0.0))) {
        return;
    }
    const lloc_real_t l22 = LLOC_SQRT(d22);
    const lloc_real_t y0 = -q->b[0] / l00;
    const lloc_real_t y1 = (-q->b[1] - l10 * y0) / l11;
    const lloc_real_t y2 = (-q->b[2] - l20 * y0 - l21 * y1) / l22;
    lloc_real_t dth = y2 / l22;
    lloc_real_t dy = (y1 - l21 * dth) / l11;
    lloc_real_t dx = (y0 - l10 * dy - l20 * dth) / l00;
    if (!lloc_isfinite(dx) || !lloc_isfinite(dy) || !lloc_isfinite(dth)) {
        return;
    }
    const lloc_real_t dn = LLOC_SQRT(dx * dx + dy * dy);
    if (dn > max_xy) {
        dx *= max_xy / dn;
        dy *= max_xy / dn;
    }
    dth = prv_maxr(-max_th, prv_minr(max_th, dth));
    p->x_m += dx;
    p->y_m += dy;
    p->theta_rad = lloc_wrap_pi(p->theta_rad + dth);
}

/* ---- the score of one pose (reloc.h step 2) ---------------------------------------------- */

typedef struct {
    const lloc_reloc_cfg_t *cfg;
    const lloc_map_t *map;
    const lloc_segment_t *seg;  /* this scan's segments (robot frame), n_seg of them (capped) */
    size_t n_seg;
    const lloc_scan_t *scan;    /* NULL: no free-space check */
    uint16_t n_beams;           /* usable prefix of scan (capacity) */
    lloc_pose_t sensor;         /* in the robot frame */
    const uint16_t *order;      /* the search's index of usable lines (n_order), or NULL: check all */
    uint32_t n_order;
} prv_input_t;

/* Is the scan's geometry usable? (finite start, increment in [1e-4, pi]) */
static bool prv_scan_ok(const lloc_scan_t *scan)
{
    return scan != NULL && scan->n_beams > 0u && lloc_isfinite(scan->start_angle_rad) &&
           LLOC_FABS(scan->start_angle_rad) <= LLOC_R(4.0) * LLOC_PI && lloc_isfinite(scan->increment_rad) &&
           scan->increment_rad >= PRV_MIN_INC_RAD && scan->increment_rad <= LLOC_PI;
}

typedef struct {
    lloc_point_t o;     /* sensor origin, world */
    lloc_real_t phi0;   /* sensor x axis, world */
    uint32_t bits[PRV_BEAM_WORDS]; /* sampled beams not (yet) found through a wall */
    uint32_t n_sampled;
    uint32_t n_through;
} prv_beams_t;

/* Clamp a real beam index into [-1, n] before it becomes an integer (no overflow, NaN -> -1). */
static int32_t prv_index(lloc_real_t k, int32_t n)
{
    if (!(k >= LLOC_R(-1.0))) {
        return -1;
    }
    if (k > (lloc_real_t)n) {
        return n;
    }
    return (int32_t)k;
}

/* The wall as the free-space check sees it from the sensor: its bearing range [lo, lo + width]
 * (sensor frame) with the unit vector (ulx, uly) (world) towards its end at lo, its distance h and
 * unit normal (nfx, nfy) (world) from the sensor towards it. */
typedef struct {
    lloc_real_t lo;
    lloc_real_t width;
    lloc_real_t ulx;
    lloc_real_t uly;
    lloc_real_t h;
    lloc_real_t nfx;
    lloc_real_t nfy;
} prv_wall_view_t;

/* The sampled beams whose directions fall in the wall's bearing range: a beam whose measured range
 * exceeds the wall's distance along it by through_margin went through it. */
static bool prv_sector(const prv_input_t *in, prv_beams_t *bm, const prv_wall_view_t *v, lloc_real_t cstep,
                       lloc_real_t sstep, prv_work_t *wk)
{
    const lloc_real_t lo = v->lo, width = v->width, h = v->h, nfx = v->nfx, nfy = v->nfy;
    const lloc_scan_t *sc = in->scan;
    const uint32_t stride = in->cfg->beam_stride;
    const lloc_real_t inc = sc->increment_rad;
    const int32_t n = (int32_t)in->n_beams;
    /* lo in (-pi, pi], the start within 4 pi (prv_scan_ok): a few turns bring x into [0, 2 pi) */
    lloc_real_t x = lo - sc->start_angle_rad;
    for (int turn = 0; turn < 4 && x < LLOC_R(0.0); ++turn) {
        x += LLOC_TWO_PI;
    }
    for (int turn = 0; turn < 4 && x >= LLOC_TWO_PI; ++turn) {
        x -= LLOC_TWO_PI;
    }
    for (int part = 0; part < 2; ++part) {
        const lloc_real_t base = part == 0 ? x : x - LLOC_TWO_PI;
        /* first beam at or after base, last at or before base + width (truncation is floor for
         * the non-negative values that matter; negatives clamp to "none") */
        const lloc_real_t kf = base / inc;
        int32_t k0 = prv_index(kf, n);
        k0 += (lloc_real_t)k0 < kf ? 1 : 0;  /* ceil */
        k0 = k0 < 0 ? 0 : k0;
        const lloc_real_t kl = (base + width) / inc;
        const int32_t k1 = kl < LLOC_R(0.0) ? -1 : prv_index(kl, n);
        const int32_t kmax = k1 >= n ? n - 1 : k1;
        const uint32_t rem = (uint32_t)k0 % stride;
        const int32_t ks = rem == 0u ? k0 : k0 + (int32_t)(stride - rem);
        if (ks > kmax) {
            continue;
        }
        /* beam ks is d past the wall's end at lo: turn that end's direction by d */
        const lloc_real_t d = (lloc_real_t)ks * inc - base;
        const bool small = d >= LLOC_R(-0.6) && d <= LLOC_R(0.6);
        if (!prv_spend(wk, PRV_OPS_RANGE + (small ? 0u : 2u * PRV_OPS_TRIG))) {
            return false;
        }
        lloc_real_t cb = v->ulx, sb = v->uly;
        if (small) {
            prv_turn_small(&cb, &sb, d);
        } else {
            const lloc_real_t beta = bm->phi0 + sc->start_angle_rad + (lloc_real_t)ks * inc;
            cb = LLOC_COS(beta);
            sb = LLOC_SIN(beta);
        }
        for (int32_t k = ks; k <= kmax; k += (int32_t)stride) {
            if (!prv_spend(wk, 1u)) {
                return false;
            }
            const uint32_t ku = (uint32_t)k;
            if (lloc_bits_get(bm->bits, ku)) {
                const lloc_real_t cosang = cb * nfx + sb * nfy;
                const lloc_real_t range_m = LLOC_R(0.001) * (lloc_real_t)sc->range_mm[ku];
                if (cosang > LLOC_R(0.0) && (range_m - in->cfg->through_margin_m) * cosang > h) {
                    lloc_bits_clr(bm->bits, ku);
                    bm->n_through++;
                }
            }
            const lloc_real_t c2 = cb * cstep - sb * sstep;
            sb = sb * cstep + cb * sstep;
            cb = c2;
        }
    }
    return true;
}

/* The free-space check of one near wall (reloc.h step 2, negative information). */
static bool prv_wall_beams(const prv_input_t *in, prv_beams_t *bm, const prv_mraw_t *g, lloc_real_t cstep,
                           lloc_real_t sstep, prv_work_t *wk)
{
    if (!prv_spend(wk, PRV_OPS_SECTOR)) {
        return false;
    }
    const lloc_real_t len = LLOC_SQRT(g->dd);
    const lloc_real_t ux = g->dx / len, uy = g->dy / len;
    /* The wall's ends are pulled in by match_rho_m (at most a quarter of it): where a wall ends
     * is as uncertain as a match (a survey error of a few cm, the hypothesis before its nudge),
     * and a beam through the 3 cm joint between two plates is no beam through a wall. */
    const lloc_real_t e = prv_minr(in->cfg->match_rho_m, LLOC_R(0.25) * len);
    const lloc_real_t v1x = g->m1.x_m + ux * e - bm->o.x_m, v1y = g->m1.y_m + uy * e - bm->o.y_m;
    const lloc_real_t v2x = g->m2.x_m - ux * e - bm->o.x_m, v2y = g->m2.y_m - uy * e - bm->o.y_m;
    const lloc_real_t cr = ux * v1y - uy * v1x;  /* signed distance of the wall's line */
    const lloc_real_t h = LLOC_FABS(cr);
    if (!(h >= PRV_MIN_WALL_DIST_M)) {
        return true;
    }
    prv_wall_view_t v;
    v.h = h;
    v.nfx = cr > LLOC_R(0.0) ? -uy : uy;  /* from the sensor towards the wall */
    v.nfy = cr > LLOC_R(0.0) ? ux : -ux;
    const lloc_real_t a1 = prv_wrap_near(prv_atan2(v1y, v1x) - bm->phi0);
    const lloc_real_t span = prv_wrap_near(prv_atan2(v2y, v2x) - bm->phi0 - a1);
    const bool from2 = span < LLOC_R(0.0);  /* the range starts at end 2 */
    v.lo = from2 ? a1 + span : a1;
    v.width = LLOC_FABS(span);
    const lloc_real_t ex = from2 ? v2x : v1x, ey = from2 ? v2y : v1y;
    const lloc_real_t el = LLOC_SQRT(ex * ex + ey * ey);
    if (!(el > LLOC_R(0.0))) {
        return true;
    }
    v.ulx = ex / el;
    v.uly = ey / el;
    return prv_sector(in, bm, &v, cstep, sstep, wk);
}

/* Sample the beams (0, stride, 2 stride, ...; usable ones) and find the farthest range. */
static bool prv_beams_init(const prv_input_t *in, prv_beams_t *bm, lloc_real_t *max_range_m, prv_work_t *wk)
{
    (void)memset(bm->bits, 0, sizeof bm->bits);
    bm->n_sampled = 0u;
    bm->n_through = 0u;
    *max_range_m = LLOC_R(0.0);
    if (in->scan == NULL) {
        return true;
    }
    for (uint32_t k = 0u; k < in->n_beams; k += in->cfg->beam_stride) {
        if (!prv_spend(wk, 1u)) {
            return false;
        }
        if (in->scan->status[k] == LLOC_BEAM_OK && in->scan->range_mm[k] > 0u) {
            lloc_bits_set(bm->bits, k);
            bm->n_sampled++;
            *max_range_m = prv_maxr(*max_range_m, LLOC_R(0.001) * (lloc_real_t)in->scan->range_mm[k]);
        }
    }
    return true;
}

/* The first set bit at or after *j among bits[0 .. n); false when there is none. */
static bool prv_next_bit(const uint32_t *bits, uint32_t n, uint32_t *j)
{
    const size_t k = lloc_bits_next(bits, *j, n);
    if (k >= n) {
        return false;
    }
    *j = (uint32_t)k;
    return true;
}

/* A line the cull found usable in this same call: its fields without the checks. */
static void prv_mraw_load(const lloc_segment_t *s, prv_mraw_t *g)
{
    g->m1 = s->p1;
    g->m2 = s->p2;
    g->dx = s->p2.x_m - s->p1.x_m;
    g->dy = s->p2.y_m - s->p1.y_m;
    g->dd = g->dx * g->dx + g->dy * g->dy;
    g->alpha = lloc_wrap_pi(s->line.angle_rad);
    g->r = s->line.dist_m;
}

/* The segments' part: the share of their length the near map lines explain (+ normal equations). */
static bool prv_score_segments(const prv_input_t *in, const lloc_pose_t *p, lloc_real_t c, lloc_real_t s,
                               const uint32_t *near, lloc_real_t *explained, prv_neq_t *neq, prv_work_t *wk)
{
    const lloc_map_t *map = in->map;
    *explained = LLOC_R(0.0);
    for (size_t k = 0; k < in->n_seg; ++k) {
        lloc_reloc_seg_t sg;
        if (!prv_spend(wk, PRV_OPS_SEG_PREP)) {
            return false;
        }
        if (!prv_seg(&in->seg[k], &sg)) {
            continue;
        }
        const lloc_point_t w1 = prv_to_world(c, s, p, &sg.p1);
        const lloc_point_t w2 = prv_to_world(c, s, p, &sg.p2);
        const lloc_real_t alpha_s = lloc_wrap_pi(sg.psi_rad + p->theta_rad);
        lloc_real_t acc = LLOC_R(0.0);
        const uint32_t n_map = map->n < LLOC_CFG_MAX_MAP_LINES ? map->n : LLOC_CFG_MAX_MAP_LINES;
        for (uint32_t j = 0u; prv_next_bit(near, n_map, &j); ++j) {
            if (!prv_spend(wk, 1u)) {
                return false;
            }
            if (!prv_angle_fits(alpha_s, lloc_map_lines(map)[j].line.angle_rad, in->cfg->match_psi_rad)) {
                continue;  /* most lines: one angle test */
            }
            if (!prv_spend(wk, PRV_OPS_ANGLE_HIT)) {
                return false;
            }
            prv_mraw_t g;
            prv_mraw_load(&lloc_map_lines(map)[j], &g);  /* near[] holds only usable lines */
            lloc_real_t nx = LLOC_R(0.0), ny = LLOC_R(0.0);
            const lloc_real_t ov =
                prv_explain(&g, alpha_s, &w1, &w2, in->cfg->match_psi_rad, in->cfg->match_rho_m, &nx, &ny);
            if (ov > LLOC_R(0.0)) {
                acc += ov;
                if (neq != NULL) {
                    prv_neq_add(neq, nx, ny, &g.m1, p, &w1, &w2, ov);
                }
            }
        }
        *explained += prv_minr(acc, sg.len_m);
    }
    return true;
}

/* The map lines that can take part (1 unit each): those within seg_reach of the sensor can
 * explain a segment, those within beam_reach can be crossed by a beam. */
static bool prv_cull(const prv_input_t *in, const lloc_point_t *o, lloc_real_t seg_reach, lloc_real_t beam_reach,
                     uint32_t *near_seg, uint32_t *near_beam, prv_work_t *wk)
{
    (void)memset(near_seg, 0, PRV_NEAR_WORDS * sizeof near_seg[0]);
    (void)memset(near_beam, 0, PRV_NEAR_WORDS * sizeof near_beam[0]);
    const uint32_t n_map = in->map->n < LLOC_CFG_MAX_MAP_LINES ? in->map->n : LLOC_CFG_MAX_MAP_LINES;
    const uint32_t n = in->order != NULL ? in->n_order : n_map;
    /* the search's own lines were checked by lloc_reloc_start: only their end points are read;
     * a caller's map (lloc_reloc_score) is checked line by line */
    const uint32_t cost = in->order != NULL ? 1u : PRV_OPS_CULL_CHECKED;
    for (uint32_t k = 0u; k < n; ++k) {
        const uint32_t j = in->order != NULL ? in->order[k] : k;
        if (!prv_spend(wk, cost)) {
            return false;
        }
        prv_mraw_t g;
        if (in->order == NULL && !prv_mraw(&lloc_map_lines(in->map)[j], &g)) {
            continue;
        }
        const lloc_segment_t *ms = &lloc_map_lines(in->map)[j];
        {
            const lloc_real_t ex = ms->p2.x_m - ms->p1.x_m, ey = ms->p2.y_m - ms->p1.y_m;
            const lloc_real_t vx = o->x_m - ms->p1.x_m, vy = o->y_m - ms->p1.y_m;
            const lloc_real_t ee = ex * ex + ey * ey;
            const lloc_real_t t = prv_maxr(LLOC_R(0.0), prv_minr(LLOC_R(1.0), (ex * vx + ey * vy) / ee));
            const lloc_real_t qx = vx - t * ex, qy = vy - t * ey;
            const lloc_real_t d2 = qx * qx + qy * qy;
            if (d2 <= seg_reach * seg_reach) {
                lloc_bits_set(near_seg, j);
            }
            if (d2 <= beam_reach * beam_reach) {
                lloc_bits_set(near_beam, j);
            }
        }
    }
    return true;
}

/* The beams' part: how many sampled beams cross a near wall by more than through_margin. With
 * early, PRV_REJECT once more than max_through_share of them did. */
static prv_res_t prv_score_beams(const prv_input_t *in, prv_beams_t *bm, const uint32_t *near, bool early,
                                 prv_work_t *wk)
{
    if (!prv_spend(wk, 2u * PRV_OPS_TRIG)) {
        return PRV_BUDGET;
    }
    const lloc_real_t step = (lloc_real_t)in->cfg->beam_stride * in->scan->increment_rad;
    const lloc_real_t cstep = LLOC_COS(step), sstep = LLOC_SIN(step);
    const lloc_real_t max_through = in->cfg->max_through_share * (lloc_real_t)bm->n_sampled;
    const uint32_t n_map = in->map->n < LLOC_CFG_MAX_MAP_LINES ? in->map->n : LLOC_CFG_MAX_MAP_LINES;
    for (uint32_t j = 0u; prv_next_bit(near, n_map, &j); ++j) {
        prv_mraw_t g;
        prv_mraw_load(&lloc_map_lines(in->map)[j], &g);  /* near[] holds only usable lines */
        if (!prv_wall_beams(in, bm, &g, cstep, sstep, wk)) {
            return PRV_BUDGET;
        }
        if (early && (lloc_real_t)bm->n_through > max_through) {
            return PRV_REJECT;
        }
    }
    return PRV_OK;
}

/* Full score of pose p (world) against the input. PRV_BUDGET when the work limit stops it; with
 * early, PRV_REJECT as soon as the pose cannot pass min_match_share / max_through_share (the shares
 * are then incomplete). */
static prv_res_t prv_score(const prv_input_t *in, const lloc_pose_t *p, bool early, lloc_real_t *match_share,
                           lloc_real_t *through_share, prv_neq_t *neq, prv_work_t *wk)
{
    *match_share = LLOC_R(0.0);
    *through_share = LLOC_R(0.0);
    if (!prv_spend(wk, 2u * PRV_OPS_TRIG)) {
        return PRV_BUDGET;
    }
    const lloc_real_t c = LLOC_COS(p->theta_rad), s = LLOC_SIN(p->theta_rad);
    prv_beams_t bm;
    bm.o = prv_to_world(c, s, p, &(lloc_point_t){in->sensor.x_m, in->sensor.y_m});
    bm.phi0 = p->theta_rad + in->sensor.theta_rad;
    lloc_real_t beam_reach = LLOC_R(0.0), seg_reach = LLOC_R(0.0), total = LLOC_R(0.0);
    if (!prv_beams_init(in, &bm, &beam_reach, wk)) {
        return PRV_BUDGET;
    }
    for (size_t k = 0; k < in->n_seg; ++k) {
        lloc_reloc_seg_t sg;
        if (!prv_spend(wk, PRV_OPS_SEG_PREP)) {
            return PRV_BUDGET;
        }
        if (prv_seg(&in->seg[k], &sg)) {
            total += sg.len_m;
            const lloc_point_t *q[2] = {&sg.p1, &sg.p2};
            for (int e = 0; e < 2; ++e) {
                const lloc_real_t dx = q[e]->x_m - in->sensor.x_m, dy = q[e]->y_m - in->sensor.y_m;
                seg_reach = prv_maxr(seg_reach, LLOC_SQRT(dx * dx + dy * dy));
            }
        }
    }
    if (bm.n_sampled == 0u && !(total > LLOC_R(0.0))) {
        return PRV_OK;
    }
    /* a line that explains a segment comes within match_rho of it; a wall a beam crosses by the
     * margin is nearer than the longest range minus the margin */
    seg_reach += in->cfg->match_rho_m;
    beam_reach -= in->cfg->through_margin_m;
    uint32_t near_seg[PRV_NEAR_WORDS], near_beam[PRV_NEAR_WORDS];
    if (!prv_cull(in, &bm.o, seg_reach, beam_reach, near_seg, near_beam, wk)) {
        return PRV_BUDGET;
    }
    lloc_real_t explained = LLOC_R(0.0);
    if (!prv_score_segments(in, p, c, s, near_seg, &explained, neq, wk)) {
        return PRV_BUDGET;
    }
    *match_share = total > LLOC_R(0.0) ? prv_minr(LLOC_R(1.0), explained / total) : LLOC_R(0.0);
    if (early && *match_share < in->cfg->min_match_share) {
        return PRV_REJECT;
    }
    if (bm.n_sampled > 0u) {
        const prv_res_t res = prv_score_beams(in, &bm, near_beam, early, wk);
        *through_share = (lloc_real_t)bm.n_through / (lloc_real_t)bm.n_sampled;
        if (res != PRV_OK) {
            return res;
        }
    }
    return PRV_OK;
}

/* The input as prv_score wants it (capacities applied, a bad sensor pose or scan dropped). */
static void prv_input(prv_input_t *in, const lloc_reloc_cfg_t *cfg, const lloc_map_t *map,
                      const lloc_segment_t *seg, size_t n_seg, const lloc_scan_t *scan, const lloc_pose_t *sensor,
                      uint32_t *rejected)
{
    in->cfg = cfg;
    in->map = map;
    in->seg = seg;
    in->n_seg = seg == NULL ? 0u : n_seg;
    if (in->n_seg > LLOC_CFG_RELOC_MAX_SCAN_SEG) {
        (*rejected)++;  /* once per scan: the segments beyond capacity are ignored */
        in->n_seg = LLOC_CFG_RELOC_MAX_SCAN_SEG;
    }
    in->sensor = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    in->order = NULL;
    in->n_order = 0u;
    in->scan = scan;
    if (sensor != NULL) {
        if (prv_pose_ok(sensor) && LLOC_FABS(sensor->x_m) <= LLOC_R(100.0) && LLOC_FABS(sensor->y_m) <= LLOC_R(100.0)) {
            in->sensor = *sensor;
        } else {
            (*rejected)++;
            in->scan = NULL;  /* beams from an unknown place say nothing */
        }
    }
    if (in->scan != NULL && !prv_scan_ok(in->scan)) {
        (*rejected)++;
        in->scan = NULL;
    }
    in->n_beams = 0u;
    if (in->scan != NULL) {
        in->n_beams = in->scan->n_beams;
        if (in->n_beams > LLOC_CFG_MAX_BEAMS) {
            (*rejected)++;
            in->n_beams = (uint16_t)LLOC_CFG_MAX_BEAMS;
        }
    }
}

void lloc_reloc_score(const lloc_reloc_cfg_t *cfg, const lloc_map_t *map, const lloc_pose_t *pose,
                      const lloc_segment_t *seg_robot, size_t n_seg, const lloc_scan_t *scan,
                      const lloc_pose_t *sensor, lloc_real_t *match_share, lloc_real_t *through_share,
                      uint32_t *ops)
{
    lloc_real_t m = LLOC_R(0.0), t = LLOC_R(0.0);
    prv_work_t wk = {0u, UINT32_MAX};
    if (cfg != NULL && map != NULL && pose != NULL && (n_seg == 0u || seg_robot != NULL) &&
        lloc_reloc_cfg_validate(cfg, NULL) == LLOC_OK && prv_pose_ok(pose)) {
        prv_input_t in;
        uint32_t rejected = 0u;
        prv_input(&in, cfg, map, seg_robot, n_seg, scan, sensor, &rejected);
        if (prv_score(&in, pose, false, &m, &t, NULL, &wk) != PRV_OK) {
            m = LLOC_R(0.0);
            t = LLOC_R(0.0);
        }
    }
    if (match_share != NULL) {
        *match_share = m;
    }
    if (through_share != NULL) {
        *through_share = t;
    }
    if (ops != NULL) {
        *ops = wk.used;
    }
}

/* ---- the angle index of the map lines ---------------------------------------------------- */

static uint32_t prv_bucket(lloc_real_t alpha_wrapped)
{
    const lloc_real_t x = (alpha_wrapped + LLOC_PI) * ((lloc_real_t)PRV_B / LLOC_TWO_PI);
    if (!(x >= LLOC_R(0.0))) {
        return 0u;
    }
    const uint32_t b = x >= (lloc_real_t)PRV_B ? PRV_B - 1u : (uint32_t)x;
    return b;
}

/* A walk over the lines with |wrap(alpha - center)| <= half (half >= pi: every line); with
 * ranged, only those with r_lo <= dist_m <= r_hi. */
static void prv_win_open(lloc_reloc_win_t *w, lloc_real_t center, lloc_real_t half, bool ranged, lloc_real_t r_lo,
                         lloc_real_t r_hi)
{
    w->center_rad = lloc_wrap_pi(center);
    w->half_rad = half;
    w->ranged = (ranged && lloc_isfinite(r_lo) && lloc_isfinite(r_hi)) ? 1u : 0u;
    w->r_lo_m = r_lo;
    w->r_hi_m = r_hi;
    w->pos = 0u;
    w->end = 0u;
    w->passed = 0u;
    w->k = 0u;
    w->loaded = 0u;
    if (!(half < LLOC_PI) || !lloc_isfinite(w->center_rad)) {
        w->half_rad = LLOC_PI;
        w->first = 0u;
        w->n_buckets = (uint8_t)PRV_B;
        return;
    }
    const lloc_real_t scale = (lloc_real_t)PRV_B / LLOC_TWO_PI;
    /* center in (-pi, pi], half in [0, pi): both ends inside (-B/2 - 1, 3B/2 + 1); shifted by B
     * they are positive, where truncation is floor */
    const int32_t blo = (int32_t)((w->center_rad - half + LLOC_PI) * scale + (lloc_real_t)PRV_B) - (int32_t)PRV_B;
    const int32_t bhi = (int32_t)((w->center_rad + half + LLOC_PI) * scale + (lloc_real_t)PRV_B) - (int32_t)PRV_B;
    int32_t nb = bhi - blo + 1;
    nb = nb > (int32_t)PRV_B ? (int32_t)PRV_B : (nb < 1 ? 1 : nb);
    int32_t first = blo % (int32_t)PRV_B;
    first = first < 0 ? first + (int32_t)PRV_B : first;
    w->first = (uint8_t)first;
    w->n_buckets = (uint8_t)nb;
}

/* Move past the current line. */
static void prv_win_pop(lloc_reloc_win_t *w)
{
    if (w->loaded && w->pos < w->end) {
        w->pos++;
    }
}

/* The current line was a hit and is done with. */
static void prv_win_take(lloc_reloc_win_t *w)
{
    w->passed++;
    prv_win_pop(w);
}

/* First position in order[s, e) whose line's dist_m is >= r (the run is sorted by dist_m). */
static uint32_t prv_lower_bound(const lloc_reloc_t *r, const lloc_map_t *map, uint32_t s, uint32_t e, lloc_real_t v)
{
    while (s < e) {
        const uint32_t mid = s + (e - s) / 2u;
        if (lloc_map_lines(map)[r->order[mid]].line.dist_m < v) {
            s = mid + 1u;
        } else {
            e = mid;
        }
    }
    return s;
}

/* ceil(log2(n_lines + 1)) + 1: the steps of one binary search over the map's lines (its size,
 * not the build's capacity: the budget counts the work done) */
static uint32_t prv_bsearch_ops(uint32_t n_lines)
{
    uint32_t n = 0u;
    for (uint32_t v = n_lines + 1u; v > 1u; v = (v + 1u) / 2u) {
        n++;
    }
    return n + 1u;
}

/* Stop at the next line inside the window (left current: take it when done with it). */
static prv_res_t prv_win_peek(lloc_reloc_win_t *w, const lloc_reloc_t *r, const lloc_map_t *map, prv_work_t *wk,
                              uint16_t *idx)
{
    for (;;) {
        if (!w->loaded) {
            if (w->k >= w->n_buckets) {
                return PRV_REJECT;  /* the walk is over */
            }
            const uint32_t b = (w->first + (uint32_t)w->k) % PRV_B;
            const uint32_t s = r->bucket_start[b], e = r->bucket_start[b + 1u];
            if (!prv_spend(wk, w->ranged ? prv_bsearch_ops(map->n) : 1u)) {
                return PRV_BUDGET;
            }
            w->pos = (uint16_t)(w->ranged && e > s ? prv_lower_bound(r, map, s, e, w->r_lo_m) : s);
            w->end = (uint16_t)e;
            w->loaded = 1u;
        }
        if (w->pos >= w->end) {
            w->k++;
            w->loaded = 0u;
            continue;
        }
        if (!prv_spend(wk, 1u)) {
            return PRV_BUDGET;
        }
        const uint16_t j = r->order[w->pos];
        const lloc_nline_t *ln = &lloc_map_lines(map)[j].line;
        if (w->ranged && !(ln->dist_m <= w->r_hi_m)) {
            w->k++;  /* past the range: the rest of this bucket is farther */
            w->loaded = 0u;
            continue;
        }
        if (prv_angle_ok(ln->angle_rad) && prv_angle_dist(ln->angle_rad, w->center_rad) <= w->half_rad) {
            *idx = j;
            return PRV_OK;
        }
        prv_win_pop(w);
    }
}

/* ---- start ------------------------------------------------------------------------------- */

static void prv_sift(uint16_t *a, const lloc_map_t *map, uint32_t root, uint32_t n)
{
    for (;;) {
        uint32_t child = 2u * root + 1u;
        if (child >= n) {
            return;
        }
        if (child + 1u < n && lloc_map_lines(map)[a[child + 1u]].line.dist_m > lloc_map_lines(map)[a[child]].line.dist_m) {
            child++;
        }
        if (!(lloc_map_lines(map)[a[child]].line.dist_m > lloc_map_lines(map)[a[root]].line.dist_m)) {
            return;
        }
        const uint16_t t = a[root];
        a[root] = a[child];
        a[child] = t;
        root = child;
    }
}

/* Heap sort of a[0 .. n) by the lines' dist_m (in place, no recursion). */
static void prv_sort_by_dist(uint16_t *a, uint32_t n, const lloc_map_t *map)
{
    for (uint32_t k = n / 2u; k-- > 0u;) {
        prv_sift(a, map, k, n);
    }
    for (uint32_t e = n; e-- > 1u;) {
        const uint16_t t = a[0];
        a[0] = a[e];
        a[e] = t;
        prv_sift(a, map, 0u, e);
    }
}

/* The usable lines into order[], by angle bucket (a counting sort), each bucket by dist_m. */
static void prv_index_build(lloc_reloc_t *r, const lloc_map_t *map)
{
    uint16_t count[PRV_B];
    (void)memset(count, 0, sizeof count);
    for (uint32_t j = 0u; j < r->n_map; ++j) {
        prv_mraw_t g;
        if (prv_mraw(&lloc_map_lines(map)[j], &g)) {
            count[prv_bucket(g.alpha)]++;
            r->n_map_valid++;
        } else {
            r->map_skipped++;
        }
    }
    r->bucket_start[0] = 0u;
    for (uint32_t b = 0u; b < PRV_B; ++b) {
        r->bucket_start[b + 1u] = (uint16_t)(r->bucket_start[b] + count[b]);
        count[b] = 0u;
    }
    for (uint32_t j = 0u; j < r->n_map; ++j) {
        prv_mraw_t g;
        if (prv_mraw(&lloc_map_lines(map)[j], &g)) {
            const uint32_t b = prv_bucket(g.alpha);
            r->order[r->bucket_start[b] + count[b]] = (uint16_t)j;
            count[b]++;
        }
    }
    for (uint32_t b = 0u; b < PRV_B; ++b) {
        prv_sort_by_dist(&r->order[r->bucket_start[b]], (uint32_t)(r->bucket_start[b + 1u] - r->bucket_start[b]), map);
    }
}

#define PRV_RUN_MAX 32u /* collinear neighbours looked at per line (more: the run stays shorter) */

/* run_lo_m / run_hi_m of every usable line (lloc_reloc_t). The neighbours come from the angle
 * index: the line's bucket and the two beside it, the dist_m window by binary search, and the
 * three opposite buckets (a line through the origin, dist_m ~ 0, has its normal either way; the
 * plates of one such wall may come out on both sides), so the cost is O(n log n) plus the
 * neighbours, not O(n^2). */
static void prv_runs_build(lloc_reloc_t *r, const lloc_map_t *map, const lloc_reloc_cfg_t *cfg)
{
    const lloc_real_t gap = cfg->length_slack_m;
    const lloc_real_t rho = cfg->match_rho_m;
    for (uint32_t b = 0u; b < PRV_B; ++b) {
        for (uint32_t pos = r->bucket_start[b]; pos < r->bucket_start[b + 1u]; ++pos) {
            const uint16_t j = r->order[pos];
            prv_mline_t mj;
            if (!prv_mline(&lloc_map_lines(map)[j], &mj)) {
                continue;  /* not in order[] */
            }
            const lloc_real_t nx = LLOC_COS(mj.raw.alpha), ny = LLOC_SIN(mj.raw.alpha);
            lloc_real_t c_lo[PRV_RUN_MAX], c_hi[PRV_RUN_MAX];
            uint32_t n = 0u;
            /* the line's bucket and its neighbours at dist_m ~ r; and the opposite ones at
             * dist_m ~ -r: a line through (near) the origin has its normal either way */
            for (uint32_t db = 0u; db < 6u && n < PRV_RUN_MAX; ++db) {
                const bool flip = db >= 3u;
                const uint32_t bb = (b + PRV_B - 1u + db % 3u + (flip ? PRV_B / 2u : 0u)) % PRV_B;
                const lloc_real_t rc = flip ? -mj.raw.r : mj.raw.r;
                const uint32_t end = r->bucket_start[bb + 1u];
                for (uint32_t q = prv_lower_bound(r, map, r->bucket_start[bb], end, rc - rho);
                     q < end && n < PRV_RUN_MAX && lloc_map_lines(map)[r->order[q]].line.dist_m <= rc + rho; ++q) {
                    const uint16_t k = r->order[q];
                    prv_mraw_t gk;
                    const lloc_real_t da = prv_mraw(&lloc_map_lines(map)[k], &gk) ? prv_angle_dist(gk.alpha, mj.raw.alpha)
                                                                         : LLOC_R(-1.0);
                    if (k == j || !(da >= LLOC_R(0.0)) ||
                        !(flip ? da >= LLOC_PI - cfg->match_psi_rad : da <= cfg->match_psi_rad)) {
                        continue;
                    }
                    /* gk is set whenever prv_mraw is true; otherwise da = -1 and the test above
                     * continues (the analyzer does not follow the float) */
                    /* NOLINTNEXTLINE(clang-analyzer-core.UndefinedBinaryOperatorResult) */
                    const lloc_real_t e1 = nx * (gk.m1.x_m - mj.raw.m1.x_m) + ny * (gk.m1.y_m - mj.raw.m1.y_m);
                    const lloc_real_t e2 = nx * (gk.m2.x_m - mj.raw.m1.x_m) + ny * (gk.m2.y_m - mj.raw.m1.y_m);
                    if (!(LLOC_FABS(e1) <= rho && LLOC_FABS(e2) <= rho)) {
                        continue;
                    }
                    const lloc_real_t t1 = mj.ux * (gk.m1.x_m - mj.raw.m1.x_m) + mj.uy * (gk.m1.y_m - mj.raw.m1.y_m);
                    const lloc_real_t t2 = mj.ux * (gk.m2.x_m - mj.raw.m1.x_m) + mj.uy * (gk.m2.y_m - mj.raw.m1.y_m);
                    c_lo[n] = prv_minr(t1, t2);
                    c_hi[n] = prv_maxr(t1, t2);
                    n++;
                }
            }
            /* join the neighbours that touch the run, until none does (a chain of plates) */
            lloc_real_t lo = LLOC_R(0.0), hi = mj.len;
            bool grew = true;
            while (grew) {
                grew = false;
                for (uint32_t c = 0u; c < n; ++c) {
                    if (c_lo[c] <= hi + gap && c_hi[c] >= lo - gap && (c_lo[c] < lo || c_hi[c] > hi)) {
                        lo = prv_minr(lo, c_lo[c]);
                        hi = prv_maxr(hi, c_hi[c]);
                        grew = true;
                    }
                }
            }
            r->run_lo_m[j] = lo;
            r->run_hi_m[j] = hi;
            r->map_joined += (lo < LLOC_R(0.0) || hi > mj.len) ? 1u : 0u;
        }
    }
}

/* prv_mline of map line j as the generation sees it: its collinear run as one segment. */
static bool prv_mline_run(const lloc_reloc_t *r, const lloc_map_t *map, uint16_t j, prv_mline_t *g)
{
    if (!prv_mline(&lloc_map_lines(map)[j], g)) {
        return false;
    }
    const lloc_real_t lo = r->run_lo_m[j], hi = r->run_hi_m[j];
    if (!(lo < LLOC_R(0.0) || hi > g->len) || !(hi - lo >= g->len)) {
        return true;  /* on its own (or no run built) */
    }
    const lloc_point_t p1 = g->raw.m1;
    g->raw.m1.x_m = p1.x_m + g->ux * lo;
    g->raw.m1.y_m = p1.y_m + g->uy * lo;
    g->raw.m2.x_m = p1.x_m + g->ux * hi;
    g->raw.m2.y_m = p1.y_m + g->uy * hi;
    g->len = hi - lo;
    g->raw.dx = g->ux * g->len;
    g->raw.dy = g->uy * g->len;
    g->raw.dd = g->len * g->len;
    return true;
}

/* Are two usable map lines at least min_angle from parallel? O(n); O(n^2) only for
 * min_angle > pi/3 when every line is within min_angle of the first one. */
static bool prv_map_has_pair(const lloc_reloc_t *r, const lloc_map_t *map, lloc_real_t min_angle)
{
    int32_t first = -1;
    lloc_real_t a0 = LLOC_R(0.0), far = LLOC_R(0.0);
    for (uint32_t j = 0u; j < r->n_map; ++j) {
        prv_mraw_t g;
        if (!prv_mraw(&lloc_map_lines(map)[j], &g)) {
            continue;
        }
        if (first < 0) {
            first = (int32_t)j;
            a0 = g.alpha;
        }
        far = prv_maxr(far, prv_fold(g.alpha - a0));
    }
    if (far >= min_angle) {
        return true;
    }
    if (min_angle <= LLOC_PI / LLOC_R(3.0)) {
        return false;  /* all within min_angle of a0, and 2 min_angle <= pi - min_angle: no pair */
    }
    for (uint32_t j = 0u; j < r->n_map; ++j) {
        prv_mraw_t g;
        if (!prv_mraw(&lloc_map_lines(map)[j], &g)) {
            continue;
        }
        for (uint32_t k = j + 1u; k < r->n_map; ++k) {
            prv_mraw_t h;
            if (prv_mraw(&lloc_map_lines(map)[k], &h) && prv_fold(g.alpha - h.alpha) >= min_angle) {
                return true;
            }
        }
    }
    return false;
}

lloc_status_t lloc_reloc_start(lloc_reloc_t *r, const lloc_reloc_cfg_t *cfg, const lloc_map_t *map)
{
    if (r == NULL) {
        return LLOC_ERR_ARG;
    }
    lloc_reloc_init(r);
    if (cfg == NULL || map == NULL || map->n > LLOC_CFG_MAX_MAP_LINES ||
        lloc_reloc_cfg_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_ARG;
    }
    r->n_map = map->n;
    prv_index_build(r, map);
    prv_runs_build(r, map, cfg);
    if (r->n_map_valid == 0u) {
        r->status = LLOC_RELOC_REFUSED;
        r->reason = LLOC_RELOC_WHY_NO_MAP;
        return LLOC_ERR_DEGENERATE;
    }
    if (!prv_map_has_pair(r, map, cfg->min_pair_angle_rad)) {
        r->status = LLOC_RELOC_REFUSED;
        r->reason = LLOC_RELOC_WHY_MAP_PARALLEL;
        return LLOC_ERR_DEGENERATE;
    }
    r->status = LLOC_RELOC_SEARCHING;
    r->gen_motion = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    return LLOC_OK;
}

/* ---- the hypotheses ---------------------------------------------------------------------- */

typedef struct {
    prv_input_t in;
    bool have_heading;
    lloc_real_t heading_rad;
    lloc_real_t gate_rad;       /* heading gate, |theta - heading| <= gate */
    prv_work_t wk;
} prv_step_t;

static lloc_real_t prv_mean(const lloc_reloc_hyp_t *h)
{
    return h->age > 0u ? h->score_sum / (lloc_real_t)h->age : LLOC_R(0.0);
}

static bool prv_near_dup(const lloc_pose_t *a, const lloc_pose_t *b)
{
    const lloc_real_t dx = a->x_m - b->x_m, dy = a->y_m - b->y_m;
    const lloc_real_t m = LLOC_R(LLOC_CFG_RELOC_MERGE_XY_M);
    return dx * dx + dy * dy <= m * m &&
           LLOC_FABS(lloc_wrap_pi(a->theta_rad - b->theta_rad)) <= LLOC_R(LLOC_CFG_RELOC_MERGE_THETA_RAD);
}

static bool prv_heading_fails(const prv_step_t *st, lloc_real_t theta)
{
    return st->have_heading && LLOC_FABS(lloc_wrap_pi(theta - st->heading_rad)) > st->gate_rad;
}

/* Put a scored candidate into the pool: a free slot, else the weakest survivor's if it is better. */
static void prv_admit(lloc_reloc_t *r, const lloc_pose_t *p, lloc_real_t match, lloc_real_t through)
{
    const lloc_real_t score = match - through;
    int32_t slot = -1;
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP && slot < 0; ++k) {
        if (!r->hyp[k].alive) {
            slot = (int32_t)k;
        }
    }
    if (slot < 0) {
        int32_t worst = -1;
        for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
            if (worst < 0 || prv_mean(&r->hyp[k]) < prv_mean(&r->hyp[worst])) {
                worst = (int32_t)k;
            }
        }
        if (!(score > prv_mean(&r->hyp[worst]))) {
            r->rejected_score++;
            return;
        }
        r->killed++;
        slot = worst;
    }
    lloc_reloc_hyp_t *h = &r->hyp[slot];
    h->pose = *p;
    h->score_sum = score;
    h->last_score = score;
    h->match_share = match;
    h->through_share = through;
    h->scan_seen = r->scans;
    h->age = 1u;
    h->alive = 1u;
}

/* Score the survivors on this scan (round robin; stops at the work limit). */
static void prv_verify(lloc_reloc_t *r, prv_step_t *st, prv_work_t *wk)
{
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    for (uint32_t n = 0u; n < LLOC_CFG_RELOC_MAX_HYP; ++n) {
        const uint32_t k = (r->verify_next + n) % LLOC_CFG_RELOC_MAX_HYP;
        lloc_reloc_hyp_t *h = &r->hyp[k];
        if (!h->alive || h->scan_seen == r->scans) {
            continue;
        }
        lloc_real_t m = LLOC_R(0.0), t = LLOC_R(0.0);
        prv_neq_t neq;
        (void)memset(&neq, 0, sizeof neq);
        const prv_res_t res = prv_score(&st->in, &h->pose, true, &m, &t, &neq, wk);
        if (res == PRV_BUDGET) {
            r->verify_next = (uint8_t)k;  /* resume here on the next scan */
            return;
        }
        r->scored++;
        h->scan_seen = r->scans;
        if (res == PRV_REJECT) {
            h->alive = 0u;
            r->killed++;
            continue;
        }
        if (prv_heading_fails(st, h->pose.theta_rad)) {
            h->alive = 0u;
            r->pruned_heading++;
            continue;
        }
        if (m < cfg->min_match_share || t > cfg->max_through_share) {
            h->alive = 0u;
            r->killed++;
            continue;
        }
        const lloc_real_t score = m - t;
        if (h->age >= PRV_AGE_MAX) {
            h->score_sum -= h->score_sum / (lloc_real_t)h->age;  /* a running mean from here on */
        } else {
            h->age++;
        }
        h->score_sum += score;
        h->last_score = score;
        h->match_share = m;
        h->through_share = t;
        prv_neq_apply(&neq, &h->pose, cfg->match_rho_m, cfg->match_psi_rad);
        if (!prv_pose_ok(&h->pose)) {
            h->alive = 0u;
            r->killed++;
        }
    }
    r->verify_next = (uint8_t)((r->verify_next + 1u) % LLOC_CFG_RELOC_MAX_HYP);
}

/* Survivors that have become near-duplicates: the older (then better) one stays. */
static uint32_t prv_merge(lloc_reloc_t *r)
{
    uint32_t ops = 0u;
    for (uint32_t a = 0u; a < LLOC_CFG_RELOC_MAX_HYP; ++a) {
        for (uint32_t b = a + 1u; b < LLOC_CFG_RELOC_MAX_HYP && r->hyp[a].alive; ++b) {
            if (!r->hyp[b].alive) {
                continue;
            }
            ops++;
            if (prv_near_dup(&r->hyp[a].pose, &r->hyp[b].pose)) {
                const lloc_reloc_hyp_t *ha = &r->hyp[a], *hb = &r->hyp[b];
                const bool keep_a = ha->age != hb->age ? ha->age > hb->age : prv_mean(ha) >= prv_mean(hb);
                r->hyp[keep_a ? b : a].alive = 0u;
                r->merged++;
            }
        }
    }
    return ops;
}

/* ---- the generation: the interpretation tree --------------------------------------------- */

/* Keep the longest usable segments of this scan; false when no non-parallel pair is among them. */
static bool prv_gen_begin(lloc_reloc_t *r, const prv_step_t *st, prv_work_t *wk)
{
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    uint32_t n = 0u;
    for (size_t k = 0; k < st->in.n_seg; ++k) {
        lloc_reloc_seg_t sg;
        if (!prv_spend(wk, 2u)) {  /* the check and the insertion into the top list */
            return false;
        }
        if (!prv_seg(&st->in.seg[k], &sg) || !(sg.len_m >= cfg->min_seg_length_m)) {
            continue;
        }
        uint32_t pos = n < LLOC_CFG_RELOC_MAX_LOCAL ? n : LLOC_CFG_RELOC_MAX_LOCAL;
        while (pos > 0u && r->gen_seg[pos - 1u].len_m < sg.len_m) {
            if (pos < LLOC_CFG_RELOC_MAX_LOCAL) {
                r->gen_seg[pos] = r->gen_seg[pos - 1u];
            }
            pos--;
        }
        if (pos < LLOC_CFG_RELOC_MAX_LOCAL) {
            r->gen_seg[pos] = sg;
            n = n < LLOC_CFG_RELOC_MAX_LOCAL ? n + 1u : n;
        }
    }
    bool pair = false;
    r->gen_seg_total_m = LLOC_R(0.0);
    for (uint32_t b = 0u; b < n; ++b) {
        r->gen_seg_total_m += r->gen_seg[b].len_m;
        for (uint32_t a = 0u; a < b && !pair; ++a) {
            pair = prv_fold(r->gen_seg[a].psi_rad - r->gen_seg[b].psi_rad) >= cfg->min_pair_angle_rad;
        }
    }
    r->n_gen_seg = (uint16_t)n;
    if (!pair) {
        return false;
    }
    (void)memset(&r->gen, 0, sizeof r->gen);
    r->gen.a = 0u;
    r->gen.b = 1u;
    r->gen_motion = (lloc_pose_t){LLOC_R(0.0), LLOC_R(0.0), LLOC_R(0.0)};
    r->gen_active = 1u;
    r->generations++;
    return true;
}

/* Depth 3 of the tree, cheap: how much of the other generation segments the map explains at pose
 * p (taken at the generation's scan), looking only at lines whose angle fits (the index). */
static prv_res_t prv_prescore(const lloc_reloc_t *r, const prv_step_t *st, const lloc_pose_t *p, lloc_real_t c,
                              lloc_real_t s, lloc_real_t explained, prv_neq_t *neq, lloc_real_t *share,
                              prv_work_t *wk)
{
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    const lloc_reloc_cursor_t *g = &r->gen;
    const lloc_real_t need = cfg->min_match_share * r->gen_seg_total_m;
    lloc_real_t rest = r->gen_seg_total_m - r->gen_seg[g->a].len_m - r->gen_seg[g->b].len_m;
    for (uint32_t k = 0u; k < r->n_gen_seg; ++k) {
        if (k == g->a || k == g->b) {
            continue;
        }
        if (explained + rest < need) {
            return PRV_REJECT;  /* cannot reach the share any more */
        }
        const lloc_reloc_seg_t *sg = &r->gen_seg[k];
        rest -= sg->len_m;
        const lloc_point_t w1 = prv_to_world(c, s, p, &sg->p1);
        const lloc_point_t w2 = prv_to_world(c, s, p, &sg->p2);
        const lloc_real_t alpha_s = lloc_wrap_pi(sg->psi_rad + p->theta_rad);
        if (!prv_spend(wk, 2u * PRV_OPS_TRIG)) {
            return PRV_BUDGET;
        }
        /* a line that explains the segment passes within match_rho of its midpoint m, and its
         * normal is within match_psi of the segment's: its distance is n_s . m within the sum */
        const lloc_real_t mx = LLOC_R(0.5) * (w1.x_m + w2.x_m), my = LLOC_R(0.5) * (w1.y_m + w2.y_m);
        const lloc_real_t r0 = LLOC_COS(alpha_s) * mx + LLOC_SIN(alpha_s) * my;
        const lloc_real_t wr = cfg->match_rho_m + cfg->match_psi_rad * LLOC_SQRT(mx * mx + my * my) + LLOC_R(1e-3);
        lloc_real_t acc = LLOC_R(0.0);
        for (int flip = 0; flip < 2; ++flip) {
            lloc_reloc_win_t w;
            const lloc_real_t rc = flip ? -r0 : r0;
            prv_win_open(&w, alpha_s + (flip ? LLOC_PI : LLOC_R(0.0)), cfg->match_psi_rad, true, rc - wr, rc + wr);
            uint16_t j = 0u;
            prv_res_t res;
            while ((res = prv_win_peek(&w, r, st->in.map, wk, &j)) == PRV_OK) {
                prv_mraw_t ml;
                lloc_real_t nx = LLOC_R(0.0), ny = LLOC_R(0.0);
                if (!prv_spend(wk, PRV_OPS_ANGLE_HIT)) {
                    return PRV_BUDGET;
                }
                if (prv_mraw(&lloc_map_lines(st->in.map)[j], &ml)) {
                    const lloc_real_t ov =
                        prv_explain(&ml, alpha_s, &w1, &w2, cfg->match_psi_rad, cfg->match_rho_m, &nx, &ny);
                    if (ov > LLOC_R(0.0)) {
                        acc += ov;
                        prv_neq_add(neq, nx, ny, &ml.m1, p, &w1, &w2, ov);
                    }
                }
                prv_win_take(&w);
            }
            if (res == PRV_BUDGET) {
                return PRV_BUDGET;
            }
        }
        explained += prv_minr(acc, sg->len_m);
    }
    *share = explained / r->gen_seg_total_m;
    return explained >= need ? PRV_OK : PRV_REJECT;
}

/* The weakest survivor's mean score when every slot is taken, else -1 (a candidate may enter). */
static lloc_real_t prv_pool_floor(const lloc_reloc_t *r)
{
    lloc_real_t floor_score = LLOC_R(2.0);
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
        if (!r->hyp[k].alive) {
            return LLOC_R(-1.0);
        }
        floor_score = prv_minr(floor_score, prv_mean(&r->hyp[k]));
    }
    return floor_score;
}

/* Segment sg at pose (c, s, p) lies on map segment ml's extent (length_slack_m at either end) and
 * its midpoint on ml's line (match_rho_m); *ov = the overlap, m. */
static bool prv_extent(const lloc_reloc_cfg_t *cfg, const lloc_reloc_seg_t *sg, lloc_real_t c, lloc_real_t s,
                       const lloc_pose_t *p, const prv_mline_t *ml, lloc_real_t *ov, prv_neq_t *neq)
{
    const lloc_point_t w1 = prv_to_world(c, s, p, &sg->p1);
    const lloc_point_t w2 = prv_to_world(c, s, p, &sg->p2);
    const lloc_real_t t1 = ml->ux * (w1.x_m - ml->raw.m1.x_m) + ml->uy * (w1.y_m - ml->raw.m1.y_m);
    const lloc_real_t t2 = ml->ux * (w2.x_m - ml->raw.m1.x_m) + ml->uy * (w2.y_m - ml->raw.m1.y_m);
    const lloc_real_t mx = LLOC_R(0.5) * (w1.x_m + w2.x_m) - ml->raw.m1.x_m;
    const lloc_real_t my = LLOC_R(0.5) * (w1.y_m + w2.y_m) - ml->raw.m1.y_m;
    const lloc_real_t slack = cfg->length_slack_m;
    if (!(prv_minr(t1, t2) >= -slack && prv_maxr(t1, t2) <= ml->len + slack &&
          LLOC_FABS(ml->ux * my - ml->uy * mx) <= cfg->match_rho_m)) {
        return false;
    }
    *ov = prv_maxr(LLOC_R(0.0), prv_minr(prv_maxr(t1, t2), ml->len) - prv_maxr(prv_minr(t1, t2), LLOC_R(0.0)));
    if (*ov > LLOC_R(0.0)) {
        prv_neq_add(neq, -ml->uy, ml->ux, &ml->raw.m1, p, &w1, &w2, *ov);
    }
    return true;
}

/* The pose of the pairing a <-> i (sign sa), b <-> j (sign sb): theta from the normals (weighted
 * by their angle variances), x, y from n_i . t = r_i -+ rho_a, n_j . t = r_j -+ rho_b. */
static bool prv_pair_pose(const lloc_reloc_t *r, const prv_mline_t *mi, const prv_mline_t *mj, lloc_pose_t *p,
                          lloc_real_t *c, lloc_real_t *s)
{
    const lloc_reloc_cursor_t *g = &r->gen;
    const lloc_reloc_seg_t *sa = &r->gen_seg[g->a], *sb = &r->gen_seg[g->b];
    const lloc_real_t th_b = lloc_wrap_pi(mj->raw.alpha - sb->psi_rad - (g->sb ? LLOC_PI : LLOC_R(0.0)));
    const lloc_real_t wa = LLOC_R(1.0) / (sa->var_psi_rad2 + mi->var_alpha + LLOC_R(1e-9));
    const lloc_real_t wb = LLOC_R(1.0) / (sb->var_psi_rad2 + mj->var_alpha + LLOC_R(1e-9));
    const lloc_real_t dth = wb / (wa + wb) * lloc_wrap_pi(th_b - g->theta_a_rad);  /* |dth| <= angle_tol */
    p->theta_rad = lloc_wrap_pi(g->theta_a_rad + dth);
    *c = g->cth_a;
    *s = g->sth_a;
    prv_turn_small(c, s, dth);
    const lloc_real_t njx = LLOC_COS(mj->raw.alpha), njy = LLOC_SIN(mj->raw.alpha);
    const lloc_real_t ci = mi->raw.r - (g->sa ? -sa->rho_m : sa->rho_m);
    const lloc_real_t cj = mj->raw.r - (g->sb ? -sb->rho_m : sb->rho_m);
    const lloc_real_t det = g->ni_x * njy - g->ni_y * njx;
    if (!(LLOC_FABS(det) >= LLOC_R(0.05))) {
        return false;
    }
    p->x_m = (ci * njy - cj * g->ni_y) / det;
    p->y_m = (g->ni_x * cj - njx * ci) / det;
    return prv_pose_ok(p);
}

/* Is the candidate (now) a pose the pool already holds? (every correct pairing proposes it again) */
static bool prv_is_dup(lloc_reloc_t *r, const lloc_pose_t *now)
{
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
        if (r->hyp[k].alive && prv_near_dup(&r->hyp[k].pose, now)) {
            r->merged++;
            return true;
        }
    }
    return false;
}

/* A candidate that passed the tree, first part: merge, pre-score, nudge; PRV_OK: it waits in the
 * cursor (pend) for its full score. */
static prv_res_t prv_candidate_pre(lloc_reloc_t *r, prv_step_t *st, lloc_pose_t *p, lloc_real_t c, lloc_real_t s,
                                   lloc_real_t ov_ab, prv_neq_t *neq, prv_work_t *wk)
{
    const lloc_pose_t now = prv_compose(p, &r->gen_motion);
    if (!prv_spend(wk, 2u * LLOC_CFG_RELOC_MAX_HYP)) {  /* this pass and the pool floor's */
        return PRV_BUDGET;
    }
    if (prv_is_dup(r, &now)) {
        return PRV_REJECT;
    }
    lloc_real_t share = LLOC_R(0.0);
    const prv_res_t pre = prv_prescore(r, st, p, c, s, ov_ab, neq, &share, wk);
    if (pre != PRV_OK) {
        r->rejected_score += pre == PRV_REJECT ? 1u : 0u;
        return pre;
    }
    /* a full pool of survivors at least this good: the candidate could not enter (it would need a
     * better score than the weakest), so its full score is not worth its work */
    if (!(share > prv_pool_floor(r))) {
        r->rejected_score++;
        return PRV_REJECT;
    }
    prv_neq_apply(neq, p, st->in.cfg->match_rho_m, st->in.cfg->match_psi_rad);
    r->gen.pend_pose = *p;
    r->gen.pend = 1u;
    return PRV_OK;
}

/* Second part: the full score on this scan (carried to now), the admission. */
static prv_res_t prv_candidate_full(lloc_reloc_t *r, prv_step_t *st, prv_work_t *wk)
{
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    lloc_pose_t now = prv_compose(&r->gen.pend_pose, &r->gen_motion);
    if (!prv_spend(wk, LLOC_CFG_RELOC_MAX_HYP)) {
        return PRV_BUDGET;
    }
    if (prv_is_dup(r, &now)) {  /* (the pool may have changed since the pre-score) */
        return PRV_REJECT;
    }
    lloc_real_t m = LLOC_R(0.0), t = LLOC_R(0.0);
    prv_neq_t neq2;
    (void)memset(&neq2, 0, sizeof neq2);
    const prv_res_t full = prv_score(&st->in, &now, true, &m, &t, &neq2, wk);
    if (full == PRV_BUDGET) {
        return full;
    }
    r->scored++;
    if (full == PRV_REJECT || m < cfg->min_match_share || t > cfg->max_through_share ||
        prv_heading_fails(st, now.theta_rad)) {
        r->rejected_score++;
        return PRV_REJECT;
    }
    prv_neq_apply(&neq2, &now, cfg->match_rho_m, cfg->match_psi_rad);
    if (prv_pose_ok(&now)) {
        prv_admit(r, &now, m, t);
    }
    return PRV_OK;
}

/* A part of the candidate ran out of work: retry it once on the next step (which it then gets
 * to itself), a second time give it up. */
static prv_res_t prv_candidate_budget(lloc_reloc_t *r)
{
    lloc_reloc_cursor_t *g = &r->gen;
    if (g->retry != 0u) {
        r->score_skipped++;  /* did not fit twice: give up on it, the walk goes on */
        return PRV_REJECT;
    }
    g->retry = 1u;
    return PRV_BUDGET;
}

/* Without trigonometry, before the pose: with line j's normal taken from its end points (the sign
 * of the window's), the pose on n_i . t = c_i and n_j . t = c_j and theta_a, does segment b lie on
 * j's extent (slack, widened for theta's tolerance)? true also when the check cannot be made
 * (end points that disagree with the angle, a near-parallel pair): the full test decides. */
static bool prv_b_fits(const lloc_reloc_t *r, const prv_step_t *st, const prv_mline_t *mj)
{
    const lloc_reloc_cursor_t *g = &r->gen;
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    const lloc_reloc_seg_t *sb = &r->gen_seg[g->b];
    lloc_real_t njx = -mj->uy, njy = mj->ux;
    const lloc_real_t agree = njx * g->nt_x + njy * g->nt_y;
    if (!(LLOC_FABS(agree) >= LLOC_R(0.99))) {  /* within 8 deg of the window's angle */
        return true;
    }
    njx = agree > LLOC_R(0.0) ? njx : -njx;
    njy = agree > LLOC_R(0.0) ? njy : -njy;
    const lloc_real_t cj = njx * mj->raw.m1.x_m + njy * mj->raw.m1.y_m - (g->sb ? -sb->rho_m : sb->rho_m);
    const lloc_real_t det = g->ni_x * njy - g->ni_y * njx;
    if (!(LLOC_FABS(det) >= LLOC_R(0.05))) {
        return true;
    }
    const lloc_real_t tx = (g->ci_m * njy - cj * g->ni_y) / det;
    const lloc_real_t ty = (g->ni_x * cj - njx * g->ci_m) / det;
    const lloc_point_t *q[2] = {&sb->p1, &sb->p2};
    lloc_real_t lo = LLOC_R(1e30), hi = -LLOC_R(1e30), qmax = LLOC_R(0.0);
    for (int e = 0; e < 2; ++e) {
        const lloc_real_t wx = g->cth_a * q[e]->x_m - g->sth_a * q[e]->y_m + tx - mj->raw.m1.x_m;
        const lloc_real_t wy = g->sth_a * q[e]->x_m + g->cth_a * q[e]->y_m + ty - mj->raw.m1.y_m;
        const lloc_real_t tau = mj->ux * wx + mj->uy * wy;
        lo = prv_minr(lo, tau);
        hi = prv_maxr(hi, tau);
        qmax = prv_maxr(qmax, LLOC_SQRT(q[e]->x_m * q[e]->x_m + q[e]->y_m * q[e]->y_m));
    }
    const lloc_real_t widen = cfg->angle_tol_rad * qmax + LLOC_R(0.01);
    return lo >= -cfg->length_slack_m - widen && hi <= mj->len + cfg->length_slack_m + widen;
}

/* Level 2 node: map line j for segment b. PRV_BUDGET: stop, resume at this node. */
static prv_res_t prv_candidate(lloc_reloc_t *r, prv_step_t *st, uint16_t j, prv_work_t *wk)
{
    const lloc_reloc_cfg_t *cfg = st->in.cfg;
    lloc_reloc_cursor_t *g = &r->gen;
    if (g->pend != 0u) {  /* pre-scored on an earlier step: its full score */
        const prv_res_t res = prv_candidate_full(r, st, wk);
        return res == PRV_BUDGET ? prv_candidate_budget(r) : PRV_REJECT;
    }
    if (!prv_spend(wk, PRV_OPS_NODE2)) {
        return PRV_BUDGET;
    }
    prv_mline_t mi, mj;
    if (j == g->i || !prv_mline_run(r, st->in.map, j, &mj)) {
        return PRV_REJECT;
    }
    if (!(mj.len >= r->gen_seg[g->b].len_m - cfg->length_slack_m)) {
        r->rejected_length++;
        return PRV_REJECT;
    }
    if (!prv_b_fits(r, st, &mj)) {
        r->rejected_extent++;
        return PRV_REJECT;
    }
    if (!prv_spend(wk, PRV_OPS_CANDIDATE)) {
        return PRV_BUDGET;
    }
    if (!prv_mline_run(r, st->in.map, g->i, &mi)) {
        return PRV_REJECT;
    }
    lloc_pose_t p;
    lloc_real_t c = LLOC_R(1.0), s = LLOC_R(0.0);
    if (!prv_pair_pose(r, &mi, &mj, &p, &c, &s)) {
        return PRV_REJECT;
    }
    if (prv_heading_fails(st, p.theta_rad)) {
        r->pruned_heading++;
        return PRV_REJECT;
    }
    r->generated += g->retry ? 0u : 1u;  /* a retried candidate was counted the first time */
    lloc_real_t ov_a = LLOC_R(0.0), ov_b = LLOC_R(0.0);
    prv_neq_t neq;
    (void)memset(&neq, 0, sizeof neq);
    if (!prv_spend(wk, PRV_OPS_EXTENT)) {
        return PRV_BUDGET;
    }
    if (!prv_extent(cfg, &r->gen_seg[g->a], c, s, &p, &mi, &ov_a, &neq) ||
        !prv_extent(cfg, &r->gen_seg[g->b], c, s, &p, &mj, &ov_b, &neq)) {
        r->rejected_extent++;
        return PRV_REJECT;
    }
    const prv_res_t pre = prv_candidate_pre(r, st, &p, c, s, ov_a + ov_b, &neq, wk);
    if (pre == PRV_BUDGET) {
        return prv_candidate_budget(r);
    }
    if (pre != PRV_OK) {
        return PRV_REJECT;  /* done with this node */
    }
    g->retry = 0u;  /* the pre-score is done: the full score has its own try */
    const prv_res_t full = prv_candidate_full(r, st, wk);
    return full == PRV_BUDGET ? prv_candidate_budget(r) : PRV_REJECT;
}

/* Level 0: the next (pair, sign of a); opens the level-1 walk. false: the generation is complete. */
static bool prv_gen_open(lloc_reloc_t *r, const prv_step_t *st, prv_work_t *wk, bool *budget)
{
    lloc_reloc_cursor_t *g = &r->gen;
    *budget = false;
    while (g->b < r->n_gen_seg) {
        if (!prv_spend(wk, 1u)) {
            *budget = true;
            return true;
        }
        const lloc_reloc_seg_t *sa = &r->gen_seg[g->a], *sb = &r->gen_seg[g->b];
        if (prv_fold(sa->psi_rad - sb->psi_rad) >= st->in.cfg->min_pair_angle_rad) {
            if (!prv_spend(wk, PRV_OPS_OPEN)) {
                *budget = true;
                return true;
            }
            g->c_psi_a = LLOC_COS(sa->psi_rad);
            g->s_psi_a = LLOC_SIN(sa->psi_rad);
            g->c_dseg = LLOC_COS(sa->psi_rad - sb->psi_rad);
            g->s_dseg = LLOC_SIN(sa->psi_rad - sb->psi_rad);
            const lloc_real_t center = sa->psi_rad + (g->sa ? LLOC_PI : LLOC_R(0.0)) + st->heading_rad;
            prv_win_open(&g->w1, center, st->have_heading ? st->gate_rad : LLOC_PI, false, LLOC_R(0.0), LLOC_R(0.0));
            g->level = 1u;
            return true;
        }
        g->sa = 0u;  /* a parallel pair: both signs skipped */
        g->a++;
        if (g->a >= g->b) {
            g->b++;
            g->a = 0u;
        }
    }
    return false;
}

static void prv_gen_next_sign(lloc_reloc_t *r)
{
    lloc_reloc_cursor_t *g = &r->gen;
    if (g->sa == 0u) {
        g->sa = 1u;
    } else {
        g->sa = 0u;
        g->a++;
        if (g->a >= g->b) {
            g->b++;
            g->a = 0u;
        }
    }
    g->level = 0u;
}

/* Open the level-2 walk for line j of segment b with sign sb: its angle is
 * alpha_j = alpha_i - (psi_a - psi_b) + pi (sb - sa), and with the pose on n_i . t = c_i at a
 * position tau along line i (t = c_i n_i + tau p_i) that keeps a on i's extent, its distance is
 * r_j = n_j . t +- rho_b = c_i cos(d) + tau sin(d) +- rho_b, d = alpha_j - alpha_i (widened for
 * the angle tolerance). */
static void prv_gen_open_j(lloc_reloc_t *r, const prv_step_t *st)
{
    lloc_reloc_cursor_t *g = &r->gen;
    const lloc_reloc_seg_t *sb = &r->gen_seg[g->b];
    const lloc_real_t d_seg = r->gen_seg[g->a].psi_rad - sb->psi_rad;
    const lloc_real_t alpha_i = lloc_wrap_pi(lloc_map_lines(st->in.map)[g->i].line.angle_rad);
    const lloc_real_t target = lloc_wrap_pi(alpha_i - d_seg + (g->sb != g->sa ? LLOC_PI : LLOC_R(0.0)));
    const lloc_real_t tol = st->in.cfg->angle_tol_rad;
    lloc_real_t r_lo = LLOC_R(0.0), r_hi = LLOC_R(0.0);
    /* d = target - alpha_i = -(psi_a - psi_b) + pi (sb != sa) */
    const lloc_real_t flip = g->sb != g->sa ? LLOC_R(-1.0) : LLOC_R(1.0);
    const lloc_real_t cd = flip * g->c_dseg, sd = -flip * g->s_dseg;
    g->nt_x = g->ni_x * cd - g->ni_y * sd;  /* n_i turned by d */
    g->nt_y = g->ni_y * cd + g->ni_x * sd;
    if (g->tau_ok != 0u) {
        const lloc_real_t rho_b = g->sb ? -sb->rho_m : sb->rho_m;
        const lloc_real_t f0 = g->ci_m * cd + g->tau_lo_m * sd + rho_b;
        const lloc_real_t f1 = g->ci_m * cd + g->tau_hi_m * sd + rho_b;
        const lloc_real_t widen =
            tol * (LLOC_FABS(g->ci_m) + prv_maxr(LLOC_FABS(g->tau_lo_m), LLOC_FABS(g->tau_hi_m))) + LLOC_R(1e-3);
        r_lo = prv_minr(f0, f1) - widen;
        r_hi = prv_maxr(f0, f1) + widen;
    }
    prv_win_open(&g->w2, target, tol, g->tau_ok != 0u, r_lo, r_hi);
}

/* Where along line i (tau = p_i . t, p_i = n_i turned +90 deg) can the pose be so that segment a
 * lies on i's extent (length_slack_m at either end, widened for theta's tolerance)? false: nowhere. */
static bool prv_tau_range(lloc_reloc_t *r, const prv_step_t *st, const prv_mline_t *mi)
{
    lloc_reloc_cursor_t *g = &r->gen;
    const lloc_reloc_seg_t *sa = &r->gen_seg[g->a];
    const lloc_real_t px = -g->ni_y, py = g->ni_x;
    const lloc_real_t gdir = mi->ux * px + mi->uy * py;   /* u_i . p_i, +-1 for a consistent line */
    const lloc_real_t h0 = mi->ux * g->ni_x + mi->uy * g->ni_y;
    const lloc_real_t c = g->cth_a, s = g->sth_a;
    g->tau_ok = 0u;
    if (!(LLOC_FABS(gdir) >= LLOC_R(0.5))) {
        return true;  /* end points and angle disagree: no range, every j is tried */
    }
    const lloc_real_t slack = st->in.cfg->length_slack_m;
    lloc_real_t lo = -LLOC_R(1e30), hi = LLOC_R(1e30), qmax = LLOC_R(0.0);
    const lloc_point_t *q[2] = {&sa->p1, &sa->p2};
    for (int e = 0; e < 2; ++e) {
        const lloc_real_t wx = c * q[e]->x_m - s * q[e]->y_m - mi->raw.m1.x_m;
        const lloc_real_t wy = s * q[e]->x_m + c * q[e]->y_m - mi->raw.m1.y_m;
        const lloc_real_t ae = mi->ux * wx + mi->uy * wy + g->ci_m * h0;
        lo = prv_maxr(lo, -slack - ae);
        hi = prv_minr(hi, mi->len + slack - ae);
        qmax = prv_maxr(qmax, LLOC_SQRT(q[e]->x_m * q[e]->x_m + q[e]->y_m * q[e]->y_m));
    }
    const lloc_real_t widen = st->in.cfg->angle_tol_rad * qmax + LLOC_R(1e-3);
    lo -= widen;
    hi += widen;
    if (!(lo <= hi)) {
        return false;
    }
    g->tau_lo_m = gdir > LLOC_R(0.0) ? lo / gdir : hi / gdir;
    g->tau_hi_m = gdir > LLOC_R(0.0) ? hi / gdir : lo / gdir;
    g->tau_ok = 1u;
    return true;
}

/* Level 1: walk the map lines i for segment a. */
static prv_res_t prv_gen_level1(lloc_reloc_t *r, const prv_step_t *st, prv_work_t *wk)
{
    lloc_reloc_cursor_t *g = &r->gen;
    uint16_t i = 0u;
    const prv_res_t res = prv_win_peek(&g->w1, r, st->in.map, wk, &i);
    if (res == PRV_BUDGET) {
        return PRV_BUDGET;
    }
    if (res == PRV_REJECT) {  /* walk over: what the heading window left out was pruned */
        if (g->w1.half_rad < LLOC_PI && r->n_map_valid > g->w1.passed) {
            r->pruned_heading += (uint32_t)(r->n_map_valid - g->w1.passed);
        }
        prv_gen_next_sign(r);
        return PRV_OK;
    }
    if (!prv_spend(wk, PRV_OPS_LEVEL1)) {
        return PRV_BUDGET;
    }
    prv_mline_t mi;
    const lloc_reloc_seg_t *sa = &r->gen_seg[g->a];
    if (!prv_mline_run(r, st->in.map, i, &mi) || !(mi.len >= sa->len_m - st->in.cfg->length_slack_m)) {
        r->rejected_length++;
        prv_win_take(&g->w1);
        return PRV_OK;
    }
    g->i = i;
    g->theta_a_rad = lloc_wrap_pi(mi.raw.alpha - sa->psi_rad - (g->sa ? LLOC_PI : LLOC_R(0.0)));
    g->ni_x = LLOC_COS(mi.raw.alpha);
    g->ni_y = LLOC_SIN(mi.raw.alpha);
    /* theta_a = alpha_i - psi_a - pi sa: its cos, sin by angle addition */
    const lloc_real_t sgn = g->sa ? LLOC_R(-1.0) : LLOC_R(1.0);
    g->cth_a = sgn * (g->ni_x * g->c_psi_a + g->ni_y * g->s_psi_a);
    g->sth_a = sgn * (g->ni_y * g->c_psi_a - g->ni_x * g->s_psi_a);
    g->ci_m = mi.raw.r - (g->sa ? -sa->rho_m : sa->rho_m);
    if (!prv_tau_range(r, st, &mi)) {
        r->rejected_extent++;  /* a cannot lie on i's extent at this theta: the whole subtree */
        prv_win_take(&g->w1);
        return PRV_OK;
    }
    g->sb = 0u;
    prv_gen_open_j(r, st);
    g->level = 2u;
    return PRV_OK;
}

/* Level 2: walk the map lines j for segment b (both signs). */
static prv_res_t prv_gen_level2(lloc_reloc_t *r, prv_step_t *st, prv_work_t *wk)
{
    lloc_reloc_cursor_t *g = &r->gen;
    uint16_t j = 0u;
    const prv_res_t res = prv_win_peek(&g->w2, r, st->in.map, wk, &j);
    if (res == PRV_BUDGET) {
        return PRV_BUDGET;
    }
    if (res == PRV_REJECT) {
        if (g->sb == 0u) {
            if (!prv_spend(wk, PRV_OPS_WINDOW)) {
                return PRV_BUDGET;  /* the exhausted walk says so again next time */
            }
            g->sb = 1u;
            prv_gen_open_j(r, st);
        } else {
            prv_win_take(&g->w1);  /* line i is done */
            g->level = 1u;
        }
        return PRV_OK;
    }
    if (prv_candidate(r, st, j, wk) == PRV_BUDGET) {
        return PRV_BUDGET;
    }
    g->retry = 0u;
    g->pend = 0u;
    prv_win_take(&g->w2);
    return PRV_OK;
}

/* Run the generation until it is complete or the work limit stops it. */
static void prv_gen_run(lloc_reloc_t *r, prv_step_t *st, prv_work_t *wk)
{
    while (r->gen_active != 0u) {
        lloc_reloc_cursor_t *g = &r->gen;
        prv_res_t res = PRV_OK;
        if (g->level == 0u) {
            bool budget = false;
            if (!prv_gen_open(r, st, wk, &budget)) {
                r->gen_active = 0u;  /* complete */
                return;
            }
            res = budget ? PRV_BUDGET : PRV_OK;
        } else if (g->level == 1u) {
            res = prv_gen_level1(r, st, wk);
        } else {
            res = prv_gen_level2(r, st, wk);
        }
        if (res == PRV_BUDGET) {
            return;
        }
    }
}

/* ---- step -------------------------------------------------------------------------------- */

/* Status and result from the survivors. */
static void prv_decide(lloc_reloc_t *r, const lloc_reloc_cfg_t *cfg, lloc_reloc_result_t *out)
{
    int32_t best = -1;
    uint32_t n_alive = 0u;
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
        const lloc_reloc_hyp_t *h = &r->hyp[k];
        if (!h->alive) {
            continue;
        }
        n_alive++;
        if (best < 0 || prv_mean(h) > prv_mean(&r->hyp[best]) ||
            (prv_mean(h) == prv_mean(&r->hyp[best]) && h->age > r->hyp[best].age)) {
            best = (int32_t)k;
        }
    }
    lloc_real_t second = LLOC_R(0.0);
    bool have_second = false;
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
        if (r->hyp[k].alive && (int32_t)k != best && (!have_second || prv_mean(&r->hyp[k]) > second)) {
            second = prv_mean(&r->hyp[k]);
            have_second = true;
        }
    }
    out->n_alive = (uint8_t)n_alive;
    uint8_t status = LLOC_RELOC_SEARCHING;
    if (best >= 0) {
        const lloc_reloc_hyp_t *h = &r->hyp[best];
        const lloc_real_t diff = prv_mean(h) - second;
        out->pose = h->pose;
        out->best_score = prv_mean(h);
        out->second_score = second;
        out->best_age = h->age;
        if (!r->gen_active) {
            const bool verified = h->age >= cfg->verify_cycles && prv_mean(h) >= cfg->accept_min_score;
            const bool clear = !have_second || (diff > LLOC_R(0.0) && diff >= cfg->accept_margin);
            status = !verified ? LLOC_RELOC_VERIFYING : (clear ? LLOC_RELOC_FOUND : LLOC_RELOC_AMBIGUOUS);
        }
    }
    if (status == LLOC_RELOC_FOUND) {
        out->P[0][0] = cfg->init_sigma_xy_m * cfg->init_sigma_xy_m;
        out->P[1][1] = out->P[0][0];
        out->P[2][2] = cfg->init_sigma_theta_rad * cfg->init_sigma_theta_rad;
    }
    r->status = status;
    out->status = status;
}

/* The camera heading, if it is usable; counts a bad one. */
static void prv_heading(prv_step_t *st, lloc_reloc_t *r, const lloc_reloc_heading_t *heading)
{
    st->have_heading = false;
    st->heading_rad = LLOC_R(0.0);
    st->gate_rad = LLOC_PI;
    if (heading == NULL || !heading->valid) {
        return;
    }
    if (!prv_angle_ok(heading->heading_rad) || !lloc_isfinite(heading->var_rad2) ||
        !(heading->var_rad2 > LLOC_R(0.0)) || heading->var_rad2 > LLOC_R(100.0)) {
        r->rejected_input++;
        return;
    }
    if (!(st->in.cfg->heading_gate_sigmas > LLOC_R(0.0))) {
        return;  /* the gate is off */
    }
    st->have_heading = true;
    st->heading_rad = lloc_wrap_pi(heading->heading_rad);
    st->gate_rad = st->in.cfg->heading_gate_sigmas * LLOC_SQRT(heading->var_rad2);
}

/* Carry every survivor and the generation's frame by the motion. @return work units. */
static uint32_t prv_carry(lloc_reloc_t *r, const lloc_pose_t *motion)
{
    if (motion == NULL) {
        return 0u;
    }
    if (!lloc_isfinite(motion->x_m) || !lloc_isfinite(motion->y_m) || !prv_angle_ok(motion->theta_rad) ||
        LLOC_FABS(motion->x_m) > PRV_MAX_MOTION_M || LLOC_FABS(motion->y_m) > PRV_MAX_MOTION_M) {
        r->rejected_input++;
        return 0u;
    }
    uint32_t ops = 1u;
    for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
        if (r->hyp[k].alive != 0u) {
            r->hyp[k].pose = prv_compose(&r->hyp[k].pose, motion);
            ops++;
            if (!prv_pose_ok(&r->hyp[k].pose)) {
                r->hyp[k].alive = 0u;
                r->killed++;
            }
        }
    }
    if (r->gen_active != 0u) {
        r->gen_motion = prv_compose(&r->gen_motion, motion);
    }
    return ops;
}

/* Usable segments of this scan (counting the bad ones). */
static uint32_t prv_count_segments(lloc_reloc_t *r, const prv_input_t *in, uint32_t *ops)
{
    uint32_t n_ok = 0u;
    for (size_t k = 0; k < in->n_seg; ++k) {
        lloc_reloc_seg_t sg;
        (*ops)++;
        if (prv_seg(&in->seg[k], &sg)) {
            n_ok++;
        } else {
            r->rejected_input++;
        }
    }
    return n_ok;
}

lloc_status_t lloc_reloc_step(lloc_reloc_t *r, const lloc_reloc_cfg_t *cfg, const lloc_map_t *map,
                              const lloc_segment_t *seg_robot, size_t n_seg, const lloc_scan_t *scan,
                              const lloc_pose_t *sensor, const lloc_pose_t *motion,
                              const lloc_reloc_heading_t *heading, lloc_reloc_result_t *out)
{
    if (out != NULL) {
        (void)memset(out, 0, sizeof *out);
    }
    if (r == NULL || cfg == NULL || map == NULL || out == NULL || (n_seg > 0u && seg_robot == NULL) ||
        lloc_reloc_cfg_validate(cfg, NULL) != LLOC_OK) {
        return LLOC_ERR_ARG;
    }
    out->status = r->status;
    if (r->status == LLOC_RELOC_IDLE || r->status == LLOC_RELOC_REFUSED || r->status > LLOC_RELOC_REFUSED ||
        map->n != r->n_map) {
        return LLOC_ERR_STATE;
    }
    r->steps++;
    prv_step_t st;
    uint32_t book = 0u;  /* bookkeeping units, within LLOC_RELOC_OPS_RESERVE */
    prv_input(&st.in, cfg, map, seg_robot, n_seg, scan, sensor, &r->rejected_input);
    st.in.order = r->order;
    st.in.n_order = r->n_map_valid;
    prv_heading(&st, r, heading);
    st.wk.used = 0u;
    st.wk.limit = cfg->budget_ops - LLOC_RELOC_OPS_RESERVE;
    book += prv_carry(r, motion);
    if (prv_count_segments(r, &st.in, &book) > 0u) {
        r->scans++;
        /* while generating, the survivors get at most a quarter of the work (round robin), and
         * none when a candidate that did not fit last time is retried (it gets the whole step) */
        prv_work_t vw = st.wk;
        if (r->gen_active != 0u) {
            vw.limit = r->gen.retry ? st.wk.used : st.wk.used + (st.wk.limit - st.wk.used) / 4u;
        }
        prv_verify(r, &st, &vw);
        st.wk.used = vw.used;
        bool any = false;
        for (uint32_t k = 0u; k < LLOC_CFG_RELOC_MAX_HYP; ++k) {
            any = any || r->hyp[k].alive;
        }
        if (!r->gen_active && !any) {
            (void)prv_gen_begin(r, &st, &st.wk);
        }
        prv_gen_run(r, &st, &st.wk);
    }
    book += prv_merge(r);
    book += LLOC_CFG_RELOC_MAX_HYP;  /* ranking */
    prv_decide(r, cfg, out);
    r->ops_last = st.wk.used + book;
    r->ops_max = r->ops_last > r->ops_max ? r->ops_last : r->ops_max;
    out->ops = r->ops_last;
    return LLOC_OK;
}
