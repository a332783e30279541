/* The FLASER scans of a CARMEN log (.clf) as lloc_scan_t, for the host tools in C (bench_lines,
 * compare_lines): the conversion of host/lineloc/datasets.py read_clf + host/csrc/lloc_host_lines.c
 * (n beams from -90 degrees over 180, increment pi / (n - 1); 81.9 m or more, or a range that does
 * not fit 16-bit millimetres, is LLOC_BEAM_NO_RETURN; ranges rounded to whole mm). Host code:
 * stdio and malloc are fine here. */
#ifndef LLOC_TOOLS_CLF_H
#define LLOC_TOOLS_CLF_H

#include <stddef.h>

#include "lineloc/types.h"

/* Every FLASER scan of path, in file order (malloc'ed; NULL and a message on stderr on failure). */
lloc_scan_t *lloc_tool_clf_load(const char *path, size_t *n_scans);

#endif
