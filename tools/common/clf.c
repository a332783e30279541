/* CARMEN FLASER scans -> lloc_scan_t (clf.h). */
#include "clf.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_LINE 65536
#define NO_RETURN_M 81.9

lloc_scan_t *lloc_tool_clf_load(const char *path, size_t *n_scans)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        perror(path);
        return NULL;
    }
    char *line = malloc(MAX_LINE);
    size_t cap = 256, n = 0;
    lloc_scan_t *scans = malloc(cap * sizeof *scans);
    while (line != NULL && scans != NULL && fgets(line, MAX_LINE, f) != NULL) {
        if (strncmp(line, "FLASER ", 7) != 0) {
            continue;
        }
        char *p = line + 7, *end;
        const long nb = strtol(p, &end, 10);
        if (end == p || nb < 2 || nb > (long)LLOC_CFG_MAX_BEAMS) {
            fprintf(stderr, "bad FLASER line (beams %ld)\n", nb);
            continue;
        }
        if (n == cap) {
            cap *= 2;
            lloc_scan_t *g = realloc(scans, cap * sizeof *scans);
            if (g == NULL) {
                break;
            }
            scans = g;
        }
        lloc_scan_t *s = &scans[n];
        memset(s, 0, sizeof *s);
        s->n_beams = (uint16_t)nb;
        s->start_angle_rad = (lloc_real_t)(-3.14159265358979323846 / 2);
        s->increment_rad = (lloc_real_t)(3.14159265358979323846 / (double)(nb - 1));
        p = end;
        bool ok = true;
        for (long i = 0; i < nb; ++i) {
            const double r = strtod(p, &end);
            if (end == p) {
                ok = false;
                break;
            }
            p = end;
            if (!(r >= 0.0) || r * 1000.0 >= 65535.0 || r >= NO_RETURN_M) {
                s->status[i] = LLOC_BEAM_NO_RETURN;
            } else {
                s->range_mm[i] = (uint16_t)(r * 1000.0 + 0.5);
                s->status[i] = LLOC_BEAM_OK;
            }
        }
        if (ok) {
            n++;
        }
    }
    free(line);
    fclose(f);
    if (scans == NULL || n == 0) {
        free(scans);
        fprintf(stderr, "%s: no FLASER scans\n", path);
        return NULL;
    }
    *n_scans = n;
    return scans;
}
