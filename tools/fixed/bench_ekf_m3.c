/*
 * Executed Cortex-M3 instructions of the EKF, float (soft float) and fixed point, on the same inputs
 * (`make fixed-m3-ekf-bench`, docs/fixed-point-ekf.md "Instructions on the M3"): a QEMU image for
 * -M lm3s6965evb (a Cortex-M3) built with the F103's capacities and flags. A drive around a 6 m x
 * 4 m room with a pillar (10 map lines surveyed to 0.3 deg / 1 cm, the map error as consider
 * states, the odometry's distance model): per step one prediction, the ten lines, every fifth step
 * the camera's heading. Each call runs between markers, the float one first, the fixed one next
 * (tools/fixed/m3_ekf_insns.py knows the schedule); after each line update, the expected line alone. The inputs are made here, outside the markers.
 * Exit status: 0, 1 when the two estimates differ by more than 1 mm / 0.01 deg at the end or a
 * decision differed, 2 on a status that is not OK/GATE.
 */
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/ekf_fx.h"
#include "lineloc/ekf_fx_real.h"
#include "lineloc/map.h"
#include "lineloc/map_fx_real.h"
#include "qemu_semihost.h"

#define BENCH_STEPS 100u
#define BENCH_LINES 10u
#define BENCH_HEADING_EVERY 5u
#define PI_F 3.14159265358979f

int main(void);

void lloc_qemu_fault(void)
{
    lloc_semi_say("bench_ekf_m3: fault\n");
    lloc_semi_exit(99u);
}

__attribute__((noipa)) void lloc_qemu_mark_begin(uint32_t mark) { (void)mark; }
__attribute__((noipa)) void lloc_qemu_mark_end(uint32_t mark) { (void)mark; }

static lloc_ekf_cfg_t g_rc;
static lloc_ekf_fx_cfg_t g_fc;
static lloc_ekf_t g_r;
static lloc_ekf_fx_t g_f;
static lloc_map_t g_map;
static lloc_fx_map_t g_fmap;
static lloc_segment_t g_seg[BENCH_LINES];
static lloc_fx_mapline_t g_fl[BENCH_LINES];
static uint32_t g_mark;
static uint32_t g_rng = 12345u;
static uint32_t g_rc_bad;

/* (alpha, r, x1, y1, x2, y2): the room of tests/unit/test_ekf_fx.c */
static const float k_room[BENCH_LINES][6] = {
    {0.0f, 0.5f, 0.5f, 4.5f, 0.5f, 0.5f},     {0.0f, 6.5f, 6.5f, 0.5f, 6.5f, 4.5f},
    {1.5707963f, 0.5f, 0.5f, 0.5f, 6.5f, 0.5f}, {1.5707963f, 4.5f, 6.5f, 4.5f, 0.5f, 4.5f},
    {0.0f, 3.0f, 3.0f, 2.2f, 3.0f, 2.8f},     {0.0f, 3.6f, 3.6f, 2.8f, 3.6f, 2.2f},
    {1.5707963f, 2.2f, 3.6f, 2.2f, 3.0f, 2.2f}, {1.5707963f, 2.8f, 3.0f, 2.8f, 3.6f, 2.8f},
    {0.7853982f, 6.3639610f, 6.0f, 3.0f, 5.0f, 4.0f}, {-0.7853982f, 0.5f, 1.2f, 0.5f, 2.0f, 1.3f},
};

static float prv_normal(void)  /* sum of four uniforms: mean 0, variance 1 */
{
    float s = 0.0f;
    for (int i = 0; i < 4; ++i) {
        g_rng = g_rng * 1664525u + 1013904223u;
        s += (float)(g_rng >> 8) * (1.0f / 16777216.0f);
    }
    return (s - 2.0f) * 1.7320508f;
}

static float prv_wrap(float a)
{
    while (a > PI_F) {
        a -= 2.0f * PI_F;
    }
    while (a <= -PI_F) {
        a += 2.0f * PI_F;
    }
    return a;
}

static void prv_begin(void)
{
    lloc_qemu_mark_begin(g_mark);
}
static void prv_end(void)
{
    lloc_qemu_mark_end(g_mark);
    g_mark++;
}

static void prv_check(lloc_status_t a, lloc_status_t b)
{
    if ((a != LLOC_OK && a != LLOC_ERR_GATE) || (b != LLOC_OK && b != LLOC_ERR_GATE)) {
        g_rc_bad = 2u;
    } else if (a != b && g_rc_bad == 0u) {
        g_rc_bad = 1u;
    }
}

static void prv_setup(void)
{
    lloc_ekf_cfg_default(&g_rc);
    if (lloc_ekf_fx_cfg_from_real(&g_rc, &g_fc) != LLOC_OK) {
        lloc_semi_exit(2u);
    }
    lloc_map_init(&g_map);
    lloc_fx_stats_t st = {0u, 0u};
    for (uint32_t i = 0u; i < BENCH_LINES; ++i) {
        (void)memset(&g_seg[i], 0, sizeof g_seg[i]);
        g_seg[i].line.angle_rad = k_room[i][0];
        g_seg[i].line.dist_m = k_room[i][1];
        g_seg[i].p1.x_m = k_room[i][2];
        g_seg[i].p1.y_m = k_room[i][3];
        g_seg[i].p2.x_m = k_room[i][4];
        g_seg[i].p2.y_m = k_room[i][5];
        g_seg[i].line.cov.aa = 2.74e-5f;  /* (0.3 deg)^2 */
        g_seg[i].line.cov.bb = 1e-4f;     /* (1 cm)^2 */
        if (lloc_fx_mapline_from_segment(&g_seg[i], &g_fl[i], &st) != LLOC_OK) {
            lloc_semi_exit(2u);
        }
    }
    if (lloc_map_attach(&g_map, g_seg, BENCH_LINES, NULL) != LLOC_OK) {
        lloc_semi_exit(2u);
    }
    lloc_map_fx_init(&g_fmap);
    if (lloc_map_fx_attach(&g_fmap, g_fl, BENCH_LINES) != LLOC_OK) {
        lloc_semi_exit(2u);
    }
}

int main(void)
{
    prv_setup();
    float tx = 4.9f, ty = 2.5f, tth = 0.5f * PI_F;
    const lloc_pose_t p0 = {tx + 0.03f, ty - 0.02f, tth + 0.02f};
    lloc_fx_pose_t fp0;
    lloc_fx_stats_t st = {0u, 0u};
    if (lloc_ekf_init(&g_r, &g_rc, 0.6f, &p0) != LLOC_OK || lloc_fx_pose_from_real(&p0, &fp0, &st) != LLOC_OK ||
        lloc_ekf_fx_init(&g_f, &g_fc, (lloc_q18_14_t)(600 * 16384), &fp0) != LLOC_OK) {
        lloc_semi_exit(2u);
    }
    for (uint32_t k = 0u; k < BENCH_STEPS; ++k) {
        const float v = 0.3f, om = 0.3f / 1.6f, dt = 0.1f;
        const float dl = (v - om * 0.3f) * dt, dr = (v + om * 0.3f) * dt;
        const float thm = tth + 0.5f * (dr - dl) / 0.6f;
        tx += 0.5f * (dl + dr) * cosf(thm);
        ty += 0.5f * (dl + dr) * sinf(thm);
        tth = prv_wrap(tth + (dr - dl) / 0.6f);
        lloc_odom_delta_t d;
        (void)memset(&d, 0, sizeof d);
        const int32_t dl_q = (int32_t)((dl * 1.003f + 2e-4f * prv_normal()) * 16384000.0f);
        const int32_t dr_q = (int32_t)((dr * 0.998f + 2e-4f * prv_normal()) * 16384000.0f);
        d.d_left_m = (float)dl_q / 16384000.0f;
        d.d_right_m = (float)dr_q / 16384000.0f;
        d.dt_s = dt;
        prv_begin();
        const lloc_status_t s1 = lloc_ekf_predict(&g_r, &d);
        prv_end();
        prv_begin();
        const lloc_status_t s2 = lloc_ekf_fx_predict(&g_f, dl_q, dr_q, 100000u);
        prv_end();
        prv_check(s1, s2);
        for (uint16_t i = 0u; i < BENCH_LINES; ++i) {
            const float a = k_room[i][0];
            float psi = a - tth;
            float rho = k_room[i][1] - tx * cosf(a) - ty * sinf(a);
            if (rho < 0.0f) {
                rho = -rho;
                psi += PI_F;
            }
            lloc_nline_t z;
            z.angle_rad = prv_wrap(psi + 0.007f * prv_normal());
            z.dist_m = rho + 0.008f * prv_normal();
            z.cov.aa = 4.9e-5f;
            z.cov.ab = 0.0f;
            z.cov.bb = 6.4e-5f;
            lloc_ekf_fx_line_t fz;
            if (lloc_ekf_fx_line_from_real(&z, &fz) != LLOC_OK) {
                lloc_semi_exit(2u);
            }
            prv_begin();
            const lloc_status_t t1 = lloc_ekf_update_map_line(&g_r, &z, &g_map, i, NULL);
            prv_end();
            prv_begin();
            const lloc_status_t t2 = lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, i, NULL);
            prv_end();
            prv_check(t1, t2);
            /* the expected line alone (inside each update): lloc_ekf_line_expected, lloc_map_fx_line_robot */
            lloc_nline_t e;
            lloc_real_t H[2][3];
            lloc_fx_expected_t fe;
            prv_begin();
            lloc_ekf_line_expected(g_r.x, &g_seg[i].line, &e, H);
            prv_end();
            prv_begin();
            const lloc_status_t t3 = lloc_map_fx_line_robot(&g_f.x, &g_fl[i], &fe);
            prv_end();
            prv_check(LLOC_OK, t3);
        }
        if (k % BENCH_HEADING_EVERY == 0u) {
            const float phi = prv_wrap(tth + 0.16f * prv_normal());
            const lloc_bam32_t fphi = lloc_fx_bam32_from_rad(phi);
            prv_begin();
            const lloc_status_t h1 = lloc_ekf_update_heading(&g_r, phi, 0.0265f, NULL);
            prv_end();
            prv_begin();
            const lloc_status_t h2 = lloc_ekf_fx_update_heading(&g_f, fphi, g_fc.heading_var_mrad2, NULL);
            prv_end();
            prv_check(h1, h2);
        }
    }
    lloc_pose_t pf;
    lloc_fx_pose_to_real(&g_f.x, &pf);
    const float ex = pf.x_m - g_r.x[0], ey = pf.y_m - g_r.x[1], eth = prv_wrap(pf.theta_rad - g_r.x[2]);
    if (g_rc_bad == 0u && (ex * ex + ey * ey > 1e-6f || eth * eth > 3e-8f)) {
        g_rc_bad = 1u;
    }
    lloc_semi_exit(g_rc_bad);
    return 0;
}
