/* The line extractor's control flow, one text for both numeric builds: lines.c (float/double,
 * lloc_real_t) and lines_fx.c (fixed point, Q18.14 mm); not a public interface. The parts of the
 * extractor that contain no arithmetic of their own: the quickselect of the dynamic threshold.
 * The numbers stay in each build (docs/fixed-point.md, "One set of algorithms").
 *
 * The including file names its types first:
 *   #define LLOC_LINES_FLOW_DIST    lloc_q18_14_t   (a point-to-line distance, a threshold)
 *   #define LLOC_LINES_FLOW_DYNAMIC 1               (the dynamic threshold is in the build)
 *   #include "lines_flow_priv.h"
 * and gets these file-local functions (static: each build compiles its own copy of the one text;
 * an image links one build). */
#ifndef LINELOC_LINES_FLOW_PRIV_H
#define LINELOC_LINES_FLOW_PRIV_H

#include <stddef.h>

#if !defined(LLOC_LINES_FLOW_DIST) || !defined(LLOC_LINES_FLOW_DYNAMIC)
#error "define LLOC_LINES_FLOW_DIST and LLOC_LINES_FLOW_DYNAMIC (lines_flow_priv.h) first"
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

#endif /* LINELOC_LINES_FLOW_PRIV_H */
