/* The integrity monitor's discrete part, one text for both numeric builds: integrity.c
 * (lloc_integ_t, lloc_integ_cfg_t) and integrity_fx.c (lloc_integ_fx_t, lloc_integ_fx_cfg_t);
 * not a public interface. The state machine of integrity.h (TRACKING / DEGRADED / LOST, the
 * reasons, the bad and the partial runs timed on the scans' clock, the good scans, the camera
 * count, the blind clock, LOST after lost_after_ms, the sticky reasons, force_lost, a new pose) and
 * the validation of the integer settings. Integers only: the numeric tests (the scan's shares, the
 * NIS window, P) stay in each build, which passes their verdicts in.
 *
 * The two monitors are different types with the same integer fields (state, reasons, good_scans,
 * heading_rejects, bad_run, last_bad_us, bad_ms, walls_us, walls_known, lost_count,
 * degraded_count; settings lost_after_ms, degraded_after_ms, good_after_scans, min_wall_segments,
 * heading_reject_count, blind_after_ms), so the including file names its types first:
 *   #define LLOC_INTEG_SM_MON lloc_integ_fx_t
 *   #define LLOC_INTEG_SM_CFG lloc_integ_fx_cfg_t
 *   #include "integ_sm_priv.h"
 * and gets these file-local functions (static: each build compiles its own copy of the one text;
 * an image links one build). */
#ifndef LINELOC_INTEG_SM_PRIV_H
#define LINELOC_INTEG_SM_PRIV_H

#include "lineloc/fixed.h"
#include "lineloc/integrity.h"

#if !defined(LLOC_INTEG_SM_MON) || !defined(LLOC_INTEG_SM_CFG)
#error "define LLOC_INTEG_SM_MON and LLOC_INTEG_SM_CFG (the monitor's and the settings' types) first"
#endif

/* The first of the run and count settings out of its range (integrity.h's order: the validation's
 * first four fields), or NULL */
static const char *prv_sm_bad_run_field(const LLOC_INTEG_SM_CFG *cfg)
{
    if (cfg->lost_after_ms < 100u || cfg->lost_after_ms > 60000u) {
        return "integ.lost_after_ms";
    }
    if (cfg->degraded_after_ms > cfg->lost_after_ms) {
        return "integ.degraded_after_ms";
    }
    if (cfg->good_after_scans < 1u || cfg->good_after_scans > 100u) {
        return "integ.good_after_scans";
    }
    if (cfg->min_wall_segments < 1u || cfg->min_wall_segments > 16u) {
        return "integ.min_wall_segments";
    }
    return NULL;
}

/* The discrete memory forgotten (init, a new pose), then this state and these reasons */
static void prv_sm_reset(LLOC_INTEG_SM_MON *m, uint8_t state, uint8_t reasons)
{
    m->good_scans = 0u;
    m->heading_rejects = 0u;
    m->bad_run = LLOC_INTEG_RUN_NONE;
    m->last_bad_us = 0u;
    m->bad_ms = 0u;
    m->walls_us = 0u;
    m->walls_known = 0u;  /* the blind clock starts again at the next cycle */
    m->state = state;
    m->reasons = reasons;
}

static void prv_sm_heading(LLOC_INTEG_SM_MON *m, uint8_t accepted)
{
    if (accepted != 0u) {
        m->heading_rejects = 0u;
    } else if (m->heading_rejects < UINT16_MAX) {
        m->heading_rejects++;
    } else {
        /* saturated */
    }
}

/* A scan without walls in view: no evidence either way; a run of bad scans pauses (the time
 * without walls is not counted) */
static void prv_sm_scan_no_walls(LLOC_INTEG_SM_MON *m, uint64_t t_us)
{
    if (m->bad_run != LLOC_INTEG_RUN_NONE && t_us > m->last_bad_us) {
        m->last_bad_us = t_us;
    }
}

/* A scan with walls in view at t_us: the blind clock starts again; then the build's shares make it
 * good (prv_sm_scan_good) or not (prv_sm_scan_bad) */
static void prv_sm_scan_walls(LLOC_INTEG_SM_MON *m, uint64_t t_us)
{
    if (m->walls_known == 0u || t_us > m->walls_us) {
        m->walls_us = t_us;  /* (a stamp going back: not) */
        m->walls_known = 1u;
    }
}

/* ... explained at good_share, no direction left unexplained: ends a run */
static void prv_sm_scan_good(LLOC_INTEG_SM_MON *m)
{
    m->bad_run = LLOC_INTEG_RUN_NONE;
    m->bad_ms = 0u;
    if (m->good_scans < UINT16_MAX) {
        m->good_scans++;
    }
}

/* ... not good: bad (below min_explained_share) or in between */
static void prv_sm_scan_bad(LLOC_INTEG_SM_MON *m, uint64_t t_us, bool bad)
{
    const uint8_t kind = bad ? LLOC_INTEG_RUN_BAD : LLOC_INTEG_RUN_PARTIAL;
    m->good_scans = 0u;
    /* a bad scan starts a bad run (a partial run before it does not count towards LOST); an
     * in-between one after good scans starts a partial run (a wrong estimate that fuses one wall
     * of a few, found by make soak: docs/reliability.md); otherwise the run's time counts on (an
     * in-between scan neither ends a run nor restarts it: a lost estimate that happens to explain
     * part of a scan) */
    if (m->bad_run == LLOC_INTEG_RUN_NONE || (kind == LLOC_INTEG_RUN_BAD && m->bad_run != kind)) {
        m->bad_run = kind;
        m->bad_ms = 0u;
    } else if (t_us > m->last_bad_us) {
        /* exact 64/32 division (fixed.h): no libgcc 64-bit division in the images */
        const uint64_t sum = (uint64_t)m->bad_ms + lloc_fx_udiv64_u32(t_us - m->last_bad_us, 1000u);
        m->bad_ms = sum > UINT32_MAX ? UINT32_MAX : (uint32_t)sum;
    } else {
        /* a stamp going backwards adds nothing */
    }
    if (t_us > m->last_bad_us) {
        m->last_bad_us = t_us;
    }
}

static void prv_sm_enter(LLOC_INTEG_SM_MON *m, uint8_t state)
{
    if (state == LLOC_INTEG_LOST && m->state != LLOC_INTEG_LOST) {
        m->lost_count++;
    } else if (state == LLOC_INTEG_DEGRADED && m->state == LLOC_INTEG_TRACKING) {
        m->degraded_count++;
    } else {
        /* no count */
    }
    m->state = state;
}

/* The first thing of a cycle at t_us: the blind clock runs from the first cycle since init or a
 * new pose */
static void prv_sm_cycle_clock(LLOC_INTEG_SM_MON *m, uint64_t t_us)
{
    if (m->walls_known == 0u || t_us < m->walls_us) {
        m->walls_us = t_us;  /* (or time went back) */
        m->walls_known = 1u;
    }
}

/* The state decision at the end of a cycle at t_us that is not LOST (only a new pose leaves LOST:
 * the build returns before its numeric tests). numeric: the reasons of the build's numeric tests
 * this cycle (LLOC_INTEG_R_NIS: the windowed NIS above nis_mean_max, LLOC_INTEG_R_COV: P above its
 * limits) */
static void prv_sm_cycle_decide(LLOC_INTEG_SM_MON *m, const LLOC_INTEG_SM_CFG *cfg, uint64_t t_us, uint8_t numeric)
{
    uint8_t why = numeric;
    /* a bad run: DEGRADED after degraded_after_ms; only partly explained scans: after
     * lost_after_ms (a person in front of a wall gives a few such scans, a wrong pose that fuses
     * one wall of a few gives them for good) */
    const bool unexplained = (m->bad_run == LLOC_INTEG_RUN_BAD && m->bad_ms >= cfg->degraded_after_ms) ||
                             (m->bad_run == LLOC_INTEG_RUN_PARTIAL && m->bad_ms >= cfg->lost_after_ms);
    const bool heading_bad = m->heading_rejects >= cfg->heading_reject_count;
    if (unexplained) {
        why |= LLOC_INTEG_R_UNEXPLAINED;
    }
    if (heading_bad) {
        why |= LLOC_INTEG_R_HEADING;
    }
    if (cfg->blind_after_ms != 0u && t_us - m->walls_us >= (uint64_t)cfg->blind_after_ms * 1000u) {
        why |= LLOC_INTEG_R_BLIND;
    }
    /* LOST: the scans have disagreed for lost_after_ms, or for half as long while the camera
     * disagrees too (two sensors against the estimate) */
    const uint32_t lost_ms = heading_bad ? cfg->lost_after_ms / 2u : cfg->lost_after_ms;
    if (m->bad_run == LLOC_INTEG_RUN_BAD && m->bad_ms >= lost_ms) {
        m->reasons = (uint8_t)(why | LLOC_INTEG_R_UNEXPLAINED);
        prv_sm_enter(m, LLOC_INTEG_LOST);
        return;
    }
    /* a new pose, a run of bad scans that ended, a NIS window that calmed down and walls seen again
     * after a blind spell wait for good_after_scans good scans (a wrong estimate that fuses one
     * wall of a few has a calm NIS while its scans stay between the two shares: found by make
     * soak, docs/reliability.md) */
    const uint8_t sticky = (uint8_t)(m->reasons & (LLOC_INTEG_R_RECOVERED | LLOC_INTEG_R_UNEXPLAINED |
                                                   LLOC_INTEG_R_NIS | LLOC_INTEG_R_BLIND));
    if (m->state == LLOC_INTEG_DEGRADED && m->good_scans < cfg->good_after_scans) {
        why |= sticky;
        if (m->bad_run != LLOC_INTEG_RUN_NONE) {
            /* the last scans with walls disagreed and no good one came since: whatever made it
             * DEGRADED (the camera, P), it stays until good scans (make soak seed 4: a kidnap, four
             * bad scans, then the LRF silent; the camera accepted again and it went TRACKING
             * 0.6 m off) */
            why |= LLOC_INTEG_R_UNEXPLAINED;
        }
    } else {
        why = (uint8_t)(why & ~LLOC_INTEG_R_RECOVERED);
    }
    m->reasons = why;
    prv_sm_enter(m, why == 0u ? LLOC_INTEG_TRACKING : LLOC_INTEG_DEGRADED);
}

static void prv_sm_force_lost(LLOC_INTEG_SM_MON *m, uint8_t reason)
{
    m->reasons = (uint8_t)(m->state == LLOC_INTEG_LOST ? (m->reasons | reason) : reason);
    prv_sm_enter(m, LLOC_INTEG_LOST);
}

#endif /* LINELOC_INTEG_SM_PRIV_H */
