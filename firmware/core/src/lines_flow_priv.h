/* The line extractor's control flow, one text for both numeric builds: lines.c (float/double,
 * lloc_real_t metres) and lines_fx.c (fixed point, Q18.14 mm); not a public interface. The parts
 * of the extractor that contain no arithmetic of their own: the paper's extractor (prv_lsq: the
 * groups, the seed prv_lsq_seed with the quickselect prv_select of the dynamic threshold, the
 * growth prv_lsq_grow, the end refinement) prv_emit's end trimming (with the set walk prv_step) and
 * output; split-and-merge (prv_split_merge: the split stack; the merge prv_merge_offer,
 * prv_merge_emit with its end refinement, prv_fits_within). The numbers stay in each build, behind the small
 * interface below (docs/fixed-point.md, "One set of algorithms").
 *
 * The including file names its types first:
 *   LLOC_LINES_FLOW_CFG      the settings (lloc_lines_cfg_t / lloc_lines_fx_cfg_t)
 *   LLOC_LINES_FLOW_WORK     the work area (lloc_lines_work_t / lloc_lines_fx_work_t)
 *   LLOC_LINES_FLOW_POINT    a point (lloc_point_t / lloc_fx_point_t)
 *   LLOC_LINES_FLOW_SUMS     the running sums of a line's points
 *   LLOC_LINES_FLOW_LINE     a line n . p = c
 *   LLOC_LINES_FLOW_SET      the points a final fit runs over (pt, range_mm, beam, mark, k0, k1)
 *   LLOC_LINES_FLOW_FIT      the fit of a set (prv_fit_line's)
 *   LLOC_LINES_FLOW_SEG      a segment (lloc_segment_t / lloc_fx_segment_t)
 *   LLOC_LINES_FLOW_OUT      the output of one extraction (seg, cap, n, st)
 *   LLOC_LINES_FLOW_DIST     a point-to-line distance, a threshold
 *   LLOC_LINES_FLOW_GAP2     a squared distance of two points
 *   LLOC_LINES_FLOW_DYNAMIC  1 when the dynamic threshold is in the build
 *   LLOC_LINES_FLOW_NOINLINE the attribute of the functions kept out of line (the fixed build's
 *                            LLOC_FX_NOINLINE: its speed and the F103 stack; empty for float)
 *   LLOC_LINES_FLOW_LAZY     1 when the build puts off the growth's refits: it then defines
 *                            LLOC_LINES_FLOW_LAZY_T, their state, and prv_lazy_start(fit, lz, s,
 *                            l, last), prv_lazy_in(lz, w, s, l, last, thr, p), prv_lazy_add(fit,
 *                            lz, s, l, p), prv_lazy_end(lz, w, s, l, last) on the seed's sums s,
 *                            line l and last inlier, with prv_lsq_grow's decisions and line as if
 *                            every inlier were refitted; 0: this header's own, a refit every inlier
 * and defines these static functions, the numeric interface:
 *   prv_sums_reset(s, o), prv_sums_add(s, p)  the sums emptied (o: an origin near the points,
 *                            where the build needs one), one point added
 *   prv_sums_line(fit, s, l)  the line of the sums; false when there is none
 *   prv_dist(l, p)           |n . p - c|
 *   prv_gap2(p, q), prv_gap2_max(cfg)  |p - q|^2 and max_gap^2
 *   prv_n2(cfg), prv_cfg_thr(cfg)  the paper's N2, the fixed threshold
 *   prv_cfg_thr_min(cfg), prv_cfg_thr_max(cfg), prv_thr_scaled(cfg, d)  the dynamic threshold's
 *                            floor and cap (disTmax), dyn_scale d (with LLOC_LINES_FLOW_DYNAMIC)
 *   prv_seed_start(in, group, p), prv_seed_in(in, p, first), prv_seed_out(in, p),
 *   prv_seed_refit(fit, in, n_in, n1, l)  the seed's inliers' sums and their line, the way the
 *                            build keeps them (float: summed again from the first inlier as
 *                            origin; fixed: the group's less its outliers, exact)
 *   prv_members_claim(s, p)  a point claimed by the end refinement (the fixed build keeps the
 *                            members' sums up to date for prv_emit; float refits from the points)
 *   prv_set_has(set, k)      is point k a member of the set
 *   prv_fit_line(fit, set, sums, f)  the fit of a set's members (sums: theirs, or NULL)
 *   prv_fit_count(f)         its number of points
 *   prv_fit_thin(f)          could its outputs be out of range (h below 1e-6 m^2)
 *   prv_fit_emit(cfg, set, f, seg, o)  the rest of the fit (covariance, psi, end points) into
 *                            *seg; false when an output is not finite / does not fit its format
 *   prv_end_off(cfg, set, f, k, thr)  is the end point k an outlier of the fit (the trimming)
 *   prv_members_drop(sums, p)  a trimmed end leaves the members' sums (NULL: none kept)
 *   prv_seg_short(cfg, seg)  is the segment shorter than min_length
 *   prv_seg_thr(seg, thr)    the threshold stored in the segment
 *   prv_chord_split(w, s, e, thr, kmax)  the farthest point kmax of (s, e) from the chord
 *                            p_s -> p_e, and whether it is farther than thr (split-and-merge)
 * and gets these file-local functions (static: each build compiles its own copy of the one text;
 * an image links one build). */
#ifndef LINELOC_LINES_FLOW_PRIV_H
#define LINELOC_LINES_FLOW_PRIV_H

#include <stdbool.h>
#include <stddef.h>

#include "bits_priv.h"

#if !defined(LLOC_LINES_FLOW_CFG) || !defined(LLOC_LINES_FLOW_WORK) || !defined(LLOC_LINES_FLOW_POINT) || \
    !defined(LLOC_LINES_FLOW_SUMS) || !defined(LLOC_LINES_FLOW_LINE) || !defined(LLOC_LINES_FLOW_SET) || \
    !defined(LLOC_LINES_FLOW_OUT) || !defined(LLOC_LINES_FLOW_FIT) || !defined(LLOC_LINES_FLOW_SEG) || \
    !defined(LLOC_LINES_FLOW_DIST) || !defined(LLOC_LINES_FLOW_GAP2) || \
    !defined(LLOC_LINES_FLOW_DYNAMIC) || !defined(LLOC_LINES_FLOW_NOINLINE) || !defined(LLOC_LINES_FLOW_LAZY)
#error "define the LLOC_LINES_FLOW_* types (lines_flow_priv.h) first"
#endif

#if LLOC_LINES_FLOW_DYNAMIC
/* k-th smallest (0-based) of v[0..n-1], reordering v: quickselect, O(n) expected, n <= N1. */
static LLOC_LINES_FLOW_DIST prv_select(LLOC_LINES_FLOW_DIST *v, size_t n, size_t k)
{
    size_t lo = 0;
    size_t hi = n - 1u;
    while (lo < hi) {
        const size_t mid = lo + (hi - lo) / 2u;
        LLOC_LINES_FLOW_DIST t = v[mid];
        v[mid] = v[hi];
        v[hi] = t;
        const LLOC_LINES_FLOW_DIST piv = v[hi];
        size_t store = lo;
        for (size_t i = lo; i < hi; ++i) {
            if (v[i] < piv) {
                t = v[i];
                v[i] = v[store];
                v[store] = t;
                store++;
            }
        }
        t = v[store];
        v[store] = v[hi];
        v[hi] = t;
        if (k == store) {
            break;
        }
        if (k < store) {
            hi = store - 1u;
        } else {
            lo = store + 1u;
        }
    }
    return v[k];
}
#endif

/* The set's member after k (up) or before it, or its end k1 / k0 (the set has at least two
 * members). */
static size_t prv_step(const LLOC_LINES_FLOW_SET *set, size_t k, bool up)
{
    do {
        k = up ? k + 1u : k - 1u;
    } while ((up ? k < set->k1 : k > set->k0) && !prv_set_has(set, k));
    return k;
}

/* Fit a set, trim off-line end points (refine_ends), store it as a segment or count it. The
 * set's k0/k1 are updated to the points finally used. A refit after a trim needs only the line;
 * the covariance pass runs once, for the set finally used. A fit that is trimmed is still checked
 * as a whole fit would be (an output out of range rejects the set), but only when its outputs
 * could be out of range at all (prv_fit_thin). sums: the members' sums where the build keeps them
 * (the fixed build, for the LSQ's sets: k0 and k1 members, kept up to date as the ends are
 * trimmed), or NULL. */
static LLOC_LINES_FLOW_NOINLINE void prv_emit(const LLOC_LINES_FLOW_CFG *cfg, LLOC_LINES_FLOW_SET *set,
                                              LLOC_LINES_FLOW_SUMS *sums, LLOC_LINES_FLOW_DIST thr,
                                              LLOC_LINES_FLOW_OUT *o)
{
    LLOC_LINES_FLOW_SEG s;
    LLOC_LINES_FLOW_FIT f;
    lloc_lines_stats_t *st = o->st;
    for (unsigned it = 0;; ++it) {
        if (!prv_fit_line(cfg->fit, set, sums, &f)) {
            st->n_groups_rejected++;
            return;
        }
        if (!cfg->refine_ends || it >= LLOC_LINES_TRIM_MAX || prv_fit_count(&f) < cfg->min_points) {
            break;  /* a fit trimmed below min_points is dropped: it was not one wall */
        }
        LLOC_LINES_FLOW_SET t = *set;
        bool trimmed = false;
        /* the last member, then the first while another remains; a trimmed end leaves *sums at
         * once: from here the set is either t or rejected */
        for (unsigned end = 0; end < 2u; ++end) {
            size_t *k = end == 0u ? &t.k1 : &t.k0;
            if ((end == 0u || t.k1 > t.k0) && prv_end_off(cfg, &t, &f, *k, thr)) {
                prv_members_drop(sums, t.pt[*k]);
                *k = prv_step(&t, *k, end != 0u);
                trimmed = true;
            }
        }
        if (!trimmed) {
            break;
        }
        if (prv_fit_thin(&f) && !prv_fit_emit(cfg, set, &f, &s, o)) {
            st->n_groups_rejected++;
            return;
        }
        *set = t;
    }
    if (!prv_fit_emit(cfg, set, &f, &s, o)) {
        st->n_groups_rejected++;
        return;
    }
    if (s.n_points < cfg->min_points || prv_seg_short(cfg, &s)) {
        st->n_short++;  /* too few points, or too short: corners bias short segments (docs/lines.md) */
        return;
    }
    if (*o->n >= o->cap) {
        st->n_full++;
        return;
    }
    s.first_beam = set->beam[s.first_beam];
    s.last_beam = set->beam[s.last_beam];
    prv_seg_thr(&s, thr);
    o->seg[(*o->n)++] = s;
}

/* The sums of the points [a, b] (from a's point as the origin, where the build takes one) and
 * their line; false when there is none. */
static bool prv_run_line(uint8_t fit, const LLOC_LINES_FLOW_POINT *pt, size_t a, size_t b, LLOC_LINES_FLOW_SUMS *sums,
                         LLOC_LINES_FLOW_LINE *l)
{
    prv_sums_reset(sums, pt[a]);
    for (size_t j = a; j <= b; ++j) {
        prv_sums_add(sums, pt[j]);
    }
    return prv_sums_line(fit, sums, l);
}

/* A seed of the paper's extractor: the inliers' running sums and line, the threshold, the first
 * and last inlier. */
typedef struct {
    LLOC_LINES_FLOW_SUMS s;
    LLOC_LINES_FLOW_LINE l;
    LLOC_LINES_FLOW_DIST thr;
    size_t first, last;
} prv_seed_t;

/* The group [k, k + n1 - 1]: fit, threshold (fixed, or the paper's dynamic one), inliers marked in
 * w->bits and refitted on (paper: "a new best fit line ... on these points"). False (bits clear,
 * counted) when the group makes no line. */
static LLOC_LINES_FLOW_NOINLINE bool prv_lsq_seed(const LLOC_LINES_FLOW_CFG *cfg, LLOC_LINES_FLOW_WORK *w, size_t k,
                                                  prv_seed_t *sd, lloc_lines_stats_t *st)
{
    const size_t n1 = cfg->n1;
    const size_t n2 = prv_n2(cfg);
    const size_t ge = k + n1 - 1u;  /* group end */
    LLOC_LINES_FLOW_SUMS s;
    LLOC_LINES_FLOW_LINE l;
    if (!prv_run_line(cfg->fit, w->pt, k, ge, &s, &l)) {
        st->n_groups_rejected++;
        return false;
    }
    LLOC_LINES_FLOW_DIST thr = prv_cfg_thr(cfg);
#if LLOC_LINES_FLOW_DYNAMIC
    if (cfg->dynamic_threshold != 0u) {
        /* paper: the N2-th smallest distance becomes the threshold if below disTmax */
        for (size_t j = 0; j < n1; ++j) {
            w->dist[j] = prv_dist(&l, w->pt[k + j]);
        }
        const LLOC_LINES_FLOW_DIST dn2 = prv_select(w->dist, n1, n2 - 1u);
        if (!(dn2 < prv_cfg_thr_max(cfg))) {
            st->n_groups_rejected++;
            return false;
        }
        /* our additions (paper: scale 1, floor 0): a margin for the growth, see docs/lines.md */
        thr = prv_thr_scaled(cfg, dn2);
        thr = thr < prv_cfg_thr_min(cfg) ? prv_cfg_thr_min(cfg) : thr;
        thr = thr > prv_cfg_thr_max(cfg) ? prv_cfg_thr_max(cfg) : thr;
    }
#endif
    prv_seed_start(&sd->s, &s, w->pt[k]);
    sd->first = ge + 1u;
    sd->last = k;
    size_t n_in = 0;
    for (size_t j = k; j <= ge; ++j) {
        if (prv_dist(&l, w->pt[j]) <= thr) {
            if (n_in == 0u) {
                sd->first = j;
            }
            prv_seed_in(&sd->s, w->pt[j], n_in == 0u);
            lloc_bits_set(w->bits, j);
            sd->last = j;
            n_in++;
        } else {
            prv_seed_out(&sd->s, w->pt[j]);
        }
    }
    if (n_in < n2 || !prv_seed_refit(cfg->fit, &sd->s, n_in, n1, &l)) {  /* paper: at least N2 inliers */
        lloc_bits_clr_range(w->bits, k, ge);
        st->n_groups_rejected++;
        return false;
    }
    sd->l = l;
    sd->thr = thr;
    return true;
}

#if !LLOC_LINES_FLOW_LAZY
/* The growth's refit interface of a build that puts none off (the float build; the fixed one with
 * LLOC_CFG_FX_LINES_LAZY_REFIT 0): the paper's loop, a refit after every inlier. */
typedef struct {
    uint8_t unused;
} prv_lazy_none_t;
#define LLOC_LINES_FLOW_LAZY_T prv_lazy_none_t
/* forced inline: -Os keeps a static inline function out of line, and these are the loop's own code */
#if defined(__GNUC__)
#define PRV_LAZY_NONE_INLINE static inline __attribute__((always_inline))
#else
#define PRV_LAZY_NONE_INLINE static inline
#endif

PRV_LAZY_NONE_INLINE void prv_lazy_start(uint8_t fit, prv_lazy_none_t *lz, const LLOC_LINES_FLOW_SUMS *s, LLOC_LINES_FLOW_LINE *l,
                                  size_t last)
{
    (void)fit;
    (void)lz;
    (void)s;
    (void)l;
    (void)last;
}

PRV_LAZY_NONE_INLINE bool prv_lazy_in(prv_lazy_none_t *lz, const LLOC_LINES_FLOW_WORK *w, const LLOC_LINES_FLOW_SUMS *s,
                               LLOC_LINES_FLOW_LINE *l, size_t last, LLOC_LINES_FLOW_DIST thr, LLOC_LINES_FLOW_POINT p)
{
    (void)lz;
    (void)w;
    (void)s;
    (void)last;
    return prv_dist(l, p) <= thr;
}

PRV_LAZY_NONE_INLINE void prv_lazy_add(uint8_t fit, prv_lazy_none_t *lz, const LLOC_LINES_FLOW_SUMS *s, LLOC_LINES_FLOW_LINE *l,
                                LLOC_LINES_FLOW_POINT p)
{
    (void)lz;
    (void)p;
    LLOC_LINES_FLOW_LINE ln;
    if (prv_sums_line(fit, s, &ln)) {
        *l = ln;  /* no line (coincident points): the last one stays */
    }
}

PRV_LAZY_NONE_INLINE void prv_lazy_end(prv_lazy_none_t *lz, const LLOC_LINES_FLOW_WORK *w, const LLOC_LINES_FLOW_SUMS *s,
                                LLOC_LINES_FLOW_LINE *l, size_t last)
{
    (void)lz;
    (void)w;
    (void)s;
    (void)l;
    (void)last;
}
#endif /* !LLOC_LINES_FLOW_LAZY */

/* Grow a seed over the points after from: each inlier refits the line from the running sums; a
 * jump of more than max_gap from the last inlier, or more than max_skip outliers in a row, end it.
 * The refit is prv_lazy_add's: with LLOC_LINES_FLOW_LAZY (the fixed build) the build may put it off
 * while it proves that the refitted line would take the same decision on the next point; its
 * prv_lazy_* give the decisions, sums and final line of refitting after every inlier (lines_fx.c). */
static LLOC_LINES_FLOW_NOINLINE void prv_lsq_grow(const LLOC_LINES_FLOW_CFG *cfg, LLOC_LINES_FLOW_WORK *w, size_t from,
                                                  size_t n_pts, prv_seed_t *sd)
{
    const LLOC_LINES_FLOW_GAP2 g2 = prv_gap2_max(cfg);
    size_t skip = 0;
    LLOC_LINES_FLOW_LAZY_T lz;
    prv_lazy_start(cfg->fit, &lz, &sd->s, &sd->l, sd->last);
    for (size_t j = from; j < n_pts; ++j) {
        const LLOC_LINES_FLOW_POINT p = w->pt[j];
        if (prv_lazy_in(&lz, w, &sd->s, &sd->l, sd->last, sd->thr, p)) {  /* within thr of the line */
            if (prv_gap2(p, w->pt[sd->last]) > g2) {
                break;  /* too far from its neighbour: the segment ends */
            }
            prv_sums_add(&sd->s, p);
            prv_lazy_add(cfg->fit, &lz, &sd->s, &sd->l, p);  /* the refit (or its proof) */
            lloc_bits_set(w->bits, j);
            sd->last = j;
            skip = 0;
        } else if (++skip > cfg->max_skip) {
            break;
        }
    }
    prv_lazy_end(&lz, w, &sd->s, &sd->l, sd->last);  /* sd->l: the line of refitting after every inlier */
}

/*
 * The inliers of the segment being built are the set bits of w->bits (the paper's "points of
 * this line"). Invariant: at the start of every group no bit at or after lo is set (bits before
 * lo are never read again), so a set bit always means "an inlier of the current segment".
 */
static LLOC_LINES_FLOW_NOINLINE void prv_lsq(const LLOC_LINES_FLOW_CFG *cfg, LLOC_LINES_FLOW_WORK *w,
                                             const uint16_t *range_mm, size_t n_pts, LLOC_LINES_FLOW_OUT *o)
{
    const size_t n1 = cfg->n1;
    size_t k = 0;
    size_t lo = 0;  /* first point not claimed by an earlier segment */
    while (k + n1 <= n_pts) {
        const size_t ge = k + n1 - 1u;  /* group end */
        const size_t re = lloc_bits_next(w->gap, k, ge);  /* a run end before the group's last point? */
        if (re < ge) {                  /* the group would straddle a gap */
            k = re + 1u;
            continue;
        }
        o->st->n_groups++;
        prv_seed_t sd;
        if (!prv_lsq_seed(cfg, w, k, &sd, o->st)) {
            k++;  /* paper: a failed group moves on by one point */
            continue;
        }
        prv_lsq_grow(cfg, w, ge + 1u, n_pts, &sd);
        size_t first = sd.first;
        if (cfg->refine_ends != 0u) {
            /* our addition: the paper's end is the first inlier of the seed group; points before
             * it that no segment claimed and that lie on the grown line belong to it too (this
             * recovers the points a corner's failed groups skipped) */
            while (first > lo && !lloc_bits_get(w->gap, first - 1u) && prv_dist(&sd.l, w->pt[first - 1u]) <= sd.thr) {
                first--;
                lloc_bits_set(w->bits, first);
                prv_members_claim(&sd.s, w->pt[first]);
            }
        }
        LLOC_LINES_FLOW_SET set = {w->pt, range_mm, w->beam, w->bits, first, sd.last};
        prv_emit(cfg, &set, &sd.s, sd.thr, o);  /* sd.s: the sums of the members first..sd.last */
        k = set.k1 + 1u;
        lo = k;
        lloc_bits_clr_range(w->bits, k, sd.last);  /* end points the emit trimmed off: not members any more */
    }
}

/* ---- split and merge ----------------------------------------------------------------------- */

#if LLOC_CFG_LINES_SPLIT_MERGE
/* Does the fit of [s, e] keep every point of [s, e] within thr? False when there is no line. */
static bool prv_fits_within(const LLOC_LINES_FLOW_CFG *cfg, const LLOC_LINES_FLOW_WORK *w, size_t s, size_t e,
                            LLOC_LINES_FLOW_DIST thr)
{
    LLOC_LINES_FLOW_SUMS sm;
    LLOC_LINES_FLOW_LINE l;
    if (!prv_run_line(cfg->fit, w->pt, s, e, &sm, &l)) {
        return false;
    }
    for (size_t k = s; k <= e; ++k) {
        if (prv_dist(&l, w->pt[k]) > thr) {
            return false;  /* the largest distance is above thr (a NaN one is never the largest) */
        }
    }
    return true;
}

/* The merge of split-and-merge, fed the split's pieces in scan order as they come: a piece joins
 * the pending segment when it is adjacent, in the same gap-free run and the joint fit keeps every
 * point within thr; otherwise the pending segment is emitted (the new piece bounds its end
 * refinement) and the piece becomes the pending one. */
typedef struct {
    bool have;
    size_t s, e;  /* the pending segment */
    size_t lo;    /* first point not claimed by an earlier segment */
} prv_merge_t;

static void prv_merge_emit(const LLOC_LINES_FLOW_CFG *cfg, const LLOC_LINES_FLOW_WORK *w, const uint16_t *range_mm,
                           prv_merge_t *m, size_t hi, LLOC_LINES_FLOW_OUT *o)
{
    const LLOC_LINES_FLOW_DIST thr = prv_cfg_thr(cfg);
    size_t s = m->s;
    size_t e = m->e;
    if (cfg->refine_ends != 0u) {
        /* claim neighbouring points of dropped short pieces that lie on the line (a corner
         * split one point off leaves a stub that would otherwise shorten the segment) */
        LLOC_LINES_FLOW_SUMS sm;
        LLOC_LINES_FLOW_LINE l;
        if (prv_run_line(cfg->fit, w->pt, s, e, &sm, &l)) {
            while (s > m->lo && !lloc_bits_get(w->gap, s - 1u) && prv_dist(&l, w->pt[s - 1u]) <= thr) {
                s--;
            }
            while (e + 1u < hi && !lloc_bits_get(w->gap, e) && prv_dist(&l, w->pt[e + 1u]) <= thr) {
                e++;
            }
        }
    }
    LLOC_LINES_FLOW_SET set = {w->pt, range_mm, w->beam, NULL, s, e};
    prv_emit(cfg, &set, NULL, thr, o);
    m->lo = set.k1 + 1u;
    m->have = false;
}

static void prv_merge_offer(const LLOC_LINES_FLOW_CFG *cfg, const LLOC_LINES_FLOW_WORK *w, const uint16_t *range_mm,
                            prv_merge_t *m, size_t s, size_t e, LLOC_LINES_FLOW_OUT *o)
{
    if (m->have) {
        if (s == m->e + 1u && !lloc_bits_get(w->gap, m->e) && prv_fits_within(cfg, w, m->s, e, prv_cfg_thr(cfg))) {
            m->e = e;
            o->st->n_merged++;
            return;
        }
        prv_merge_emit(cfg, w, range_mm, m, s, o);
    }
    m->have = true;
    m->s = s;
    m->e = e;
}

/*
 * Split: iterative end-point fit on each gap-free run (prv_chord_split), with a stack of intervals
 * whose left piece comes off first (scan order). The stack always covers [top's start, run end]
 * with adjacent intervals, so it is kept as the set of its intervals' starts: bits of w->bits (an
 * interval ends where the next start, or the run, begins).
 */
static LLOC_LINES_FLOW_NOINLINE void prv_split_merge(const LLOC_LINES_FLOW_CFG *cfg, LLOC_LINES_FLOW_WORK *w,
                                                     const uint16_t *range_mm, size_t n_pts, LLOC_LINES_FLOW_OUT *o)
{
    const LLOC_LINES_FLOW_DIST thr = prv_cfg_thr(cfg);
    const size_t minp = cfg->min_points;
    prv_merge_t m = {false, 0u, 0u, 0u};
    size_t k = 0;
    while (k < n_pts) {
        const size_t re = lloc_bits_next(w->gap, k, n_pts);  /* the run's last point (bit n_pts - 1 is set) */
        lloc_bits_set(w->bits, k);
        size_t top = k;  /* start of the interval on top of the stack; the stack is empty past re */
        while (top <= re) {
            const size_t s = top;
            lloc_bits_clr(w->bits, s);
            const size_t e = lloc_bits_next(w->bits, s + 1u, re + 1u) - 1u;
            o->st->n_groups++;
            if (e - s + 1u < minp) {
                o->st->n_short++;
                top = e + 1u;
                continue;
            }
            size_t kmax;
            if (prv_chord_split(w, s, e, thr, &kmax) && kmax > s) {
                /* push the right piece [kmax + 1, e], then the left one [s, kmax] on top */
                lloc_bits_set(w->bits, kmax + 1u);
                lloc_bits_set(w->bits, s);
            } else {
                prv_merge_offer(cfg, w, range_mm, &m, s, e, o);
                top = e + 1u;
            }
        }
        k = re + 1u;
    }
    if (m.have) {
        prv_merge_emit(cfg, w, range_mm, &m, n_pts, o);
    }
}
#endif /* LLOC_CFG_LINES_SPLIT_MERGE */

#endif /* LINELOC_LINES_FLOW_PRIV_H */
