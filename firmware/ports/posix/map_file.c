/* posix port: the map file of --map (docs/sil.md, "Map file"). A text file:
 *
 *   lineloc-map 1
 *   # comments and blank lines anywhere
 *   line x1_m y1_m x2_m y2_m alpha_rad r_m cov_aa cov_ab cov_bb
 *
 * one "line" per wall, world frame: its end points, its normal form (x cos alpha + y sin alpha = r)
 * and the covariance of (alpha, r) in rad^2, rad m, m^2 (what `lineloc` writes from a survey
 * accuracy). Each line goes through lloc_map_add, so what the core refuses is refused here, with
 * the line number. */
#include "posix_port.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PRV_MAP_LINE_MAX 512u
#define PRV_MAP_FIELDS ((int)LLOC_MAP_ROW_N)

/* The n numbers after the keyword; false on anything else on the line. */
static bool prv_numbers(const char *s, double *v, int n)
{
    for (int i = 0; i < n; ++i) {
        char *end = NULL;
        errno = 0;
        v[i] = strtod(s, &end);
        if (end == s || errno == ERANGE) {
            return false;
        }
        s = end;
    }
    while (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n') {
        ++s;
    }
    return *s == '\0';
}

static bool prv_blank(const char *s)
{
    while (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n') {
        ++s;
    }
    return *s == '\0' || *s == '#';
}

bool lloc_posix_map_load(const char *path, lloc_map_t *map, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        (void)snprintf(err, errlen, "--map %s: %s", path, strerror(errno));
        return false;
    }
    lloc_map_init(map);
    char buf[PRV_MAP_LINE_MAX];
    unsigned lineno = 0u;
    bool header = false;
    bool ok = true;
    while (ok && fgets(buf, sizeof buf, f) != NULL) {
        lineno++;
        if (strchr(buf, '\n') == NULL && !feof(f)) {
            (void)snprintf(err, errlen, "--map %s: line %u: longer than %u characters", path, lineno,
                           PRV_MAP_LINE_MAX - 2u);
            ok = false;
        } else if (prv_blank(buf)) {
            continue;
        } else if (!header) {
            header = strncmp(buf, "lineloc-map 1", 13) == 0 && prv_blank(buf + 13);
            if (!header) {
                (void)snprintf(err, errlen, "--map %s: line %u: expected the header 'lineloc-map 1'", path, lineno);
                ok = false;
            }
        } else {
            double v[PRV_MAP_FIELDS];
            if (strncmp(buf, "line", 4) != 0 || !prv_numbers(buf + 4, v, PRV_MAP_FIELDS)) {
                (void)snprintf(err, errlen, "--map %s: line %u: expected 'line' and %d numbers", path, lineno,
                               PRV_MAP_FIELDS);
                ok = false;
                break;
            }
            lloc_real_t row[LLOC_MAP_ROW_N];
            for (unsigned k = 0; k < LLOC_MAP_ROW_N; ++k) {
                row[k] = (lloc_real_t)v[k];
            }
            const lloc_status_t st = lloc_map_add_row(map, row);
            if (st != LLOC_OK) {
                (void)snprintf(err, errlen, "--map %s: line %u: %s (at most %u lines; finite, >= 1 cm, PSD covariance)",
                               path, lineno, lloc_status_str(st), (unsigned)LLOC_CFG_MAX_MAP_LINES);
                ok = false;
            }
        }
    }
    if (ok && ferror(f)) {
        (void)snprintf(err, errlen, "--map %s: read error", path);
        ok = false;
    }
    if (ok && !header) {
        (void)snprintf(err, errlen, "--map %s: empty (no 'lineloc-map 1' header)", path);
        ok = false;
    }
    (void)fclose(f);
    return ok;
}
