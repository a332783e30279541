/* The localizer cycle's discrete bookkeeping, one implementation for both numeric builds:
 * localizer.c (float/double) and localizer_fx.c (fixed point) include it. Integers only: the
 * cycle's clock (lloc_loc_clock_t, localizer.h), the scan's 64-bit time and its checks, where a
 * scan lies in the cycle (as integer fractions, each build takes them in its own numbers), the
 * heading history's ring and the time search of its carry, the events (a flag and its counter).
 * What the builds do in numbers (the carried heading change, the split of the odometry, the
 * segments and the EKF) stays in their files. Private to those two files. */
#ifndef LINELOC_LOCALIZER_PRIV_H
#define LINELOC_LOCALIZER_PRIV_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/localizer.h"

#if defined(__GNUC__)
#define LLOC_LOC_NOINLINE __attribute__((noinline))
#else
#define LLOC_LOC_NOINLINE
#endif

/* A cycle's event: its flag in the diag and its counter (localizer_common.c; out of line: some 20
 * call sites in each build). */
LLOC_LOC_NOINLINE void lloc_loc_event(uint32_t *flags, uint32_t flag, uint32_t *counter);

/* A step whose time is not later than the last accepted one's (refused). */
static inline bool lloc_loc_time_backwards(const lloc_loc_clock_t *c, uint64_t t_us)
{
    return c->primed && t_us <= c->t_prev_us;
}

/* The step at t_us is done: it is the last accepted one (the first one is its own predecessor). */
static inline void lloc_loc_clock_step_done(lloc_loc_clock_t *c, uint64_t t_us)
{
    c->t_prev2_us = c->primed ? c->t_prev_us : t_us;
    c->t_prev_us = t_us;
    c->primed = true;
}

/* The 64-bit time of a 32-bit scan stamp: the one within +-2^31 us of the cycle time. */
static inline uint64_t lloc_loc_scan_time(uint64_t t_now_us, uint32_t t32_us)
{
    const uint32_t back = (uint32_t)t_now_us - t32_us;  /* modulo 2^32 */
    if (back < 0x80000000u) {
        return back <= t_now_us ? t_now_us - back : 0u;
    }
    return t_now_us + (uint64_t)(0u - back);  /* a stamp ahead of the cycle time */
}

/* Where a fused scan lies in the cycle: fnum / fden of this cycle's odometry lies before its time
 * (fnum = fden: the step is not split), gnum / gden of the previous cycle's after it (a late scan;
 * gnum = 0: none). Each build turns these into its own numbers. */
typedef struct {
    uint64_t fnum;
    uint64_t fden;
    uint64_t gnum;
    uint64_t gden;
} lloc_loc_when_t;

/* Is the scan stamped t32_us (sane: its geometry passed the build's check) the cycle's scan? The
 * checks in order, each one flagged and counted: bad, stale (older than max_age_us), repeated (not
 * after the last scan fused). A scan taken becomes the clock's last scan, is flagged late when it
 * lies before the last step, and *w says where it lies (latency_comp 0: not split, no carry; *w is
 * set in every case). */
static inline bool lloc_loc_pick_scan(lloc_loc_clock_t *c, lloc_loc_counters_t *cnt, uint32_t *flags, uint64_t t_us,
                                      uint32_t t32_us, bool sane, uint32_t max_age_us, uint8_t latency_comp,
                                      lloc_loc_when_t *w)
{
    w->fnum = 1u;  /* not split, nothing carried */
    w->fden = 1u;
    w->gnum = 0u;
    w->gden = 1u;
    uint64_t ts = lloc_loc_scan_time(t_us, t32_us);
    if (ts > t_us) {
        ts = t_us;  /* a stamp slightly ahead (clock jitter): taken as now */
    }
    if (!sane) {
        lloc_loc_event(flags, LLOC_LOC_F_SCAN_BAD, &cnt->scans_bad);
        return false;
    }
    if (t_us - ts > max_age_us) {
        lloc_loc_event(flags, LLOC_LOC_F_SCAN_STALE, &cnt->scans_stale);
        return false;
    }
    if (c->have_scan && ts <= c->last_scan_t_us) {
        lloc_loc_event(flags, LLOC_LOC_F_SCAN_REPEATED, &cnt->scans_repeated);
        return false;
    }
    c->have_scan = true;
    c->last_scan_t_us = ts;
    if (c->primed && ts <= c->t_prev_us) {
        /* fused at the state on entry: the nearest we have */
        lloc_loc_event(flags, LLOC_LOC_F_SCAN_LATE, &cnt->scans_late);
        if (latency_comp != 0u) {
            w->fnum = 0u;
            if (c->t_prev_us > c->t_prev2_us) {
                const uint64_t back = c->t_prev_us - ts;
                const uint64_t span = c->t_prev_us - c->t_prev2_us;
                w->gnum = back >= span ? span : back;
                w->gden = span;
            }
        }
    } else if (c->primed && latency_comp != 0u) {
        w->fnum = ts - c->t_prev_us;
        w->fden = t_us - c->t_prev_us;
    }
    return true;
}

/* Is a heading stamped t_h_us fresh: not older than max_age_us at t_us (else stale) and later than
 * the last one tried (else repeated: fusing the same frame twice would lie)? Flagged and counted
 * when not. *age_us: its age at t_us (0 for a stamp ahead). */
static inline bool lloc_loc_heading_fresh(const lloc_loc_clock_t *c, lloc_loc_counters_t *cnt, uint32_t *flags,
                                          uint64_t t_us, uint64_t t_h_us, uint32_t max_age_us, uint64_t *age_us)
{
    *age_us = t_us > t_h_us ? t_us - t_h_us : 0u;
    if (*age_us > max_age_us) {
        lloc_loc_event(flags, LLOC_LOC_F_HEADING_STALE, &cnt->headings_stale);
        return false;
    }
    if (c->have_heading && t_h_us <= c->last_heading_t_us) {
        lloc_loc_event(flags, LLOC_LOC_F_HEADING_REPEATED, &cnt->headings_repeated);
        return false;
    }
    return true;
}

/* The heading stamped t_h_us is tried: the next one must be later. */
static inline void lloc_loc_heading_taken(lloc_loc_clock_t *c, uint64_t t_h_us)
{
    c->have_heading = true;
    c->last_heading_t_us = t_h_us;
}

/* How far t lies after the stamp s, both the low 32 bits of a time (negative: before). */
static inline int32_t lloc_loc_after_us(uint32_t t, uint32_t s) { return (int32_t)(t - s); }

/* The ring index before k (the next older entry). */
static inline size_t lloc_loc_hist_older(size_t k)
{
    return (k + LLOC_CFG_LOC_HEADING_HISTORY - 1u) % LLOC_CFG_LOC_HEADING_HISTORY;
}

/* A new history entry for the cycle ending at t_us: @return the index its heading change goes to. */
static inline size_t lloc_loc_hist_push(lloc_loc_clock_t *c, uint64_t t_us)
{
    c->hist_head = (uint16_t)((c->hist_head + 1u) % LLOC_CFG_LOC_HEADING_HISTORY);
    c->hist_t_us[c->hist_head] = (uint32_t)t_us;
    if (c->hist_n < LLOC_CFG_LOC_HEADING_HISTORY) {
        c->hist_n++;
    }
    return c->hist_head;
}

/* Where t_h lies in the history, for the heading change from t_h to the newest entry: the
 * *n_after newest entries lie wholly after t_h; the next older one (n_after steps from the head)
 * either ends at or before t_h (*den = 0: nothing of it counts) or holds t_h, and then *num / *den
 * of it lies after t_h (den != 0). false: t_h lies before what the history covers. */
static inline bool lloc_loc_hist_find(const lloc_loc_clock_t *c, uint64_t t_h64, size_t *n_after, int32_t *num,
                                      int32_t *den)
{
    const uint32_t t_h = (uint32_t)t_h64;
    size_t k = c->hist_head;
    for (size_t n = 0; n < c->hist_n; ++n) {
        const uint32_t t_e = c->hist_t_us[k];
        if (lloc_loc_after_us(t_h, t_e) >= 0) {
            *n_after = n;  /* t_h at or after this entry's end: nothing of it is later */
            *num = 0;
            *den = 0;
            return true;
        }
        if (n + 1u >= c->hist_n) {
            break;  /* the oldest entry's start is unknown */
        }
        const size_t kp = lloc_loc_hist_older(k);
        const uint32_t t0 = c->hist_t_us[kp];
        if (lloc_loc_after_us(t_h, t0) >= 0) {  /* inside (t0, t_e]: the part after t_h */
            *n_after = n;
            *num = lloc_loc_after_us(t_e, t_h);
            *den = lloc_loc_after_us(t_e, t0);
            return true;
        }
        k = kp;
    }
    return false;
}

#endif /* LINELOC_LOCALIZER_PRIV_H */
