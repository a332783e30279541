/*
 * Executed Cortex-M3 instructions of the matchers, float (soft float) and fixed point, on the same
 * inputs (`make fixed-m3-bench-match`, docs/fixed-point-match.md): a QEMU image for -M lm3s6965evb
 * built with the F103's capacities and flags. A room of 8 m x 6 m with a doubled partition (7 map
 * lines) and N_CYCLES robot poses: the local segments each pose sees (ends cut, 5 mm noise, 0-2
 * clutter segments), an estimate off by up to 20 cm / 10 deg and its P. Per cycle four calls between
 * markers: 4k lloc_match_run and 4k + 1 lloc_match_fx_run with the default configuration and P (the
 * localizer's call), 4k + 2 and 4k + 3 the same with the Mahalanobis gate. The inputs are made and
 * converted outside the markers (soft float, not counted). Exit status: 0; 1 when the two matchers
 * did not return the same pairs in a call; 2 on an error status.
 */
#include <math.h>
#include <string.h>

#include "lineloc/map.h"
#include "lineloc/map_fx.h"
#include "lineloc/map_fx_real.h"
#include "lineloc/match.h"
#include "lineloc/match_fx.h"
#include "qemu_semihost.h"

#define N_CYCLES 100u
#define N_WALLS 7
#define MAX_LOCAL 10u

int main(void);

void lloc_qemu_fault(void)
{
    lloc_semi_say("bench_match_m3: fault\n");
    lloc_semi_exit(99u);
}

__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }

static const float g_walls[N_WALLS][4] = {{0.0f, 0.0f, 8.0f, 0.0f},   {8.0f, 0.0f, 8.0f, 6.0f},
                                          {8.0f, 6.0f, 0.0f, 6.0f},   {0.0f, 6.0f, 0.0f, 0.0f},
                                          {3.95f, 0.0f, 3.95f, 3.0f}, {4.05f, 3.0f, 4.05f, 0.0f},
                                          {4.0f, 4.0f, 4.0f, 6.0f}};
static lloc_map_t g_map;
static lloc_fx_map_t g_fmap;
static lloc_segment_t g_loc[MAX_LOCAL];
static lloc_fx_segment_t g_floc[MAX_LOCAL];
static lloc_match_pair_t g_pr[MAX_LOCAL];
static lloc_match_fx_pair_t g_fpr[MAX_LOCAL];
static uint32_t g_seed = 12345u;

static float prv_u(void)
{
    g_seed = g_seed * 1664525u + 1013904223u;
    return (float)(g_seed >> 8) / 16777216.0f;
}
static float prv_range(float lo, float hi) { return lo + (hi - lo) * prv_u(); }

static lloc_segment_t prv_local(float x1, float y1, float x2, float y2)
{
    const float sigma = 0.005f;
    lloc_segment_t s;
    (void)memset(&s, 0, sizeof s);
    s.p1.x_m = x1;
    s.p1.y_m = y1;
    s.p2.x_m = x2;
    s.p2.y_m = y2;
    const float len = sqrtf((x2 - x1) * (x2 - x1) + (y2 - y1) * (y2 - y1));
    float nx = -(y2 - y1) / len, ny = (x2 - x1) / len, d = nx * x1 + ny * y1;
    if (d < 0.0f) {
        nx = -nx;
        ny = -ny;
        d = -d;
    }
    s.line.angle_rad = atan2f(ny, nx);
    s.line.dist_m = d;
    const float k = -ny * 0.5f * (x1 + x2) + nx * 0.5f * (y1 + y2);
    const float va = 2.0f * sigma * sigma / (len * len);
    s.line.cov.aa = va;
    s.line.cov.ab = k * va;
    s.line.cov.bb = 0.5f * sigma * sigma + k * k * va;
    s.n_points = 40u;
    return s;
}

/* the walls seen from pose (180 deg, ends cut by up to 30 %, pieces under 0.5 m dropped), clutter */
static size_t prv_scan(const float pose[3])
{
    size_t n = 0u;
    const float c = cosf(pose[2]), s = sinf(pose[2]);
    for (int w = 0; w < N_WALLS && n < MAX_LOCAL; ++w) {
        float x1 = c * (g_walls[w][0] - pose[0]) + s * (g_walls[w][1] - pose[1]);
        float y1 = -s * (g_walls[w][0] - pose[0]) + c * (g_walls[w][1] - pose[1]);
        float x2 = c * (g_walls[w][2] - pose[0]) + s * (g_walls[w][3] - pose[1]);
        float y2 = -s * (g_walls[w][2] - pose[0]) + c * (g_walls[w][3] - pose[1]);
        if (x1 < 0.05f && x2 < 0.05f) {
            continue;
        }
        if (x1 < 0.05f || x2 < 0.05f) {
            const float t = (0.05f - x1) / (x2 - x1), yc = y1 + t * (y2 - y1);
            if (x1 < 0.05f) {
                x1 = 0.05f;
                y1 = yc;
            } else {
                x2 = 0.05f;
                y2 = yc;
            }
        }
        const float len = sqrtf((x2 - x1) * (x2 - x1) + (y2 - y1) * (y2 - y1));
        const float c1 = prv_range(0.0f, 0.3f), c2 = prv_range(0.0f, 0.3f);
        if ((1.0f - c1 - c2) * len < 0.5f) {
            continue;
        }
        const float ux = (x2 - x1) / len, uy = (y2 - y1) / len;
        const float e1 = prv_range(-0.008f, 0.008f), e2 = prv_range(-0.008f, 0.008f);
        g_loc[n++] = prv_local(x1 + c1 * len * ux - uy * e1, y1 + c1 * len * uy + ux * e1,
                               x2 - c2 * len * ux - uy * e2, y2 - c2 * len * uy + ux * e2);
    }
    const int clutter = (int)(prv_u() * 3.0f);
    for (int k = 0; k < clutter && n < MAX_LOCAL; ++k) {
        const float cx = prv_range(0.5f, 6.0f), cy = prv_range(-4.0f, 4.0f), a = prv_range(-3.14f, 3.14f);
        g_loc[n++] = prv_local(cx, cy, cx + 0.6f * cosf(a), cy + 0.6f * sinf(a));
    }
    return n;
}

static uint32_t prv_pair_call(uint32_t mark, const lloc_match_cfg_t *cfg, const lloc_match_fx_cfg_t *fcfg,
                              const lloc_pose_t *pose, const lloc_fx_pose_t *fpose, const lloc_real_t *P,
                              const lloc_q40_24_t *fP, size_t n)
{
    size_t np = 0u, nfp = 0u;
    lloc_match_stats_t st, fst;
    lloc_qemu_mark_begin(mark);
    const lloc_status_t s1 = lloc_match_run(cfg, &g_map, NULL, pose, P, g_loc, n, g_pr, MAX_LOCAL, &np, &st);
    lloc_qemu_mark_end(mark);
    lloc_qemu_mark_begin(mark + 1u);
    const lloc_status_t s2 =
        lloc_match_fx_run(fcfg, &g_fmap, NULL, fpose, fP, g_floc, n, g_fpr, MAX_LOCAL, &nfp, &fst, NULL);
    lloc_qemu_mark_end(mark + 1u);
    if (s1 != LLOC_OK || s2 != LLOC_OK) {
        return 2u;
    }
    bool same = np == nfp;
    for (size_t k = 0u; same && k < np; ++k) {
        same = g_pr[k].local_idx == g_fpr[k].local_idx && g_pr[k].map_idx == g_fpr[k].map_idx;
    }
    return same ? 0u : 1u;
}

int main(void)
{
    lloc_map_init(&g_map);
    for (int w = 0; w < N_WALLS; ++w) {
        lloc_segment_t s;
        (void)memset(&s, 0, sizeof s);
        s.p1.x_m = g_walls[w][0];
        s.p1.y_m = g_walls[w][1];
        s.p2.x_m = g_walls[w][2];
        s.p2.y_m = g_walls[w][3];
        size_t added = 0u;
        if (lloc_map_load(&g_map, &s, 1u, 0.01f, &added) != LLOC_OK) {
            lloc_semi_exit(2u);
        }
    }
    lloc_match_cfg_t cfg[2];
    lloc_match_fx_cfg_t fcfg[2];
    lloc_match_cfg_default(&cfg[0]);
    cfg[1] = cfg[0];
    cfg[1].use_mahalanobis = 1u;
    if (lloc_map_fx_from_real(&g_map, &g_fmap, NULL) != LLOC_OK ||
        lloc_match_fx_cfg_from_real(&cfg[0], &fcfg[0]) != LLOC_OK ||
        lloc_match_fx_cfg_from_real(&cfg[1], &fcfg[1]) != LLOC_OK) {
        lloc_semi_exit(2u);
    }
    uint32_t rc = 0u;
    for (uint32_t k = 0u; k < N_CYCLES; ++k) {
        const float truth[3] = {prv_range(0.6f, 7.4f), prv_range(0.6f, 5.4f), prv_range(-3.14f, 3.14f)};
        const size_t n = prv_scan(truth);
        const lloc_pose_t est = {truth[0] + prv_range(-0.14f, 0.14f), truth[1] + prv_range(-0.14f, 0.14f),
                                 truth[2] + prv_range(-0.17f, 0.17f)};
        const lloc_real_t P[9] = {0.0133f, 0.0027f, 0.0f, 0.0027f, 0.0133f, 0.0f, 0.0f, 0.0f, 0.0102f};
        lloc_fx_pose_t fpose;
        lloc_q40_24_t fP[3][3];
        if (lloc_fx_pose_from_real(&est, &fpose, NULL) != LLOC_OK || lloc_fx_cov3_from_real(P, fP, NULL) != LLOC_OK) {
            lloc_semi_exit(2u);
        }
        for (size_t i = 0u; i < n; ++i) {
            if (lloc_fx_segment_from_real(&g_loc[i], &g_floc[i], NULL) != LLOC_OK) {
                lloc_semi_exit(2u);
            }
        }
        for (uint32_t c = 0u; c < 2u; ++c) {
            const uint32_t r = prv_pair_call(4u * k + 2u * c, &cfg[c], &fcfg[c], &est, &fpose, P, &fP[0][0], n);
            rc = rc > r ? rc : r;
        }
    }
    lloc_semi_exit(rc);
    return 0;
}
