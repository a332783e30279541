/* The fixed-point EKF (ekf_fx.h) against the real EKF (ekf.h) on the same inputs: the motion model
 * and its Jacobians, predictions with both odometry models, random sequences of predictions, line
 * and heading updates from many random states, a simulated drive around a room with lines (map error
 * as noise and as consider states, the odometry's consider states, a first-scan map's anchor), P
 * near its limits and overflow on purpose, bad inputs, and P symmetric and PD over a long run.
 *
 * Built twice: against the float build (make unit: build/.../asan/tests/test_ekf_fx) and against
 * the double build (test_ekf_fx_f64, the same source with lloc_real_t = double): the figures the
 * doc quotes (docs/fixed-point-ekf.md) are the double build's, where the reference's own error is
 * negligible. The tolerances hold for both (the float build's own error dominates there). */
#include "test_util.h"

#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/ekf_fx.h"
#include "lineloc/ekf_fx_real.h"
#include "lineloc/map.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)
#define Q14 16384.0
#define Q24 16777216.0
#define Q40 1099511627776.0
#define TRACK_M 0.6

/* Tolerances against the reference. Against double they bound the fixed build's own rounding (61 nm,
 * 1.5e-9 rad per operation; measured: docs/fixed-point-ekf.md), against float the float build's
 * (~1e-7 relative). Both far inside issue 16's 2 mm / 0.05 deg RMS over a run. */
#if defined(LLOC_CFG_REAL_DOUBLE)
#define TOL_RUN_RMS_MM 1.0e-3      /* measured <= 3.0e-4 */
#define TOL_RUN_RMS_DEG 1.0e-5     /* measured <= 1.4e-6 */
#define TOL_STEP_MM 5.0e-3         /* any single step's pose difference; measured <= 1.7e-3 */
#define TOL_STEP_DEG 5.0e-5        /* measured <= 5.3e-6 */
#define TOL_P_REL 1.0e-5           /* |dP_ij| / sqrt(P_ii P_jj); measured <= 6.8e-7 */
#define TOL_NIS_REL 5.0e-4         /* |dNIS| / max(NIS, 1); measured <= 6.7e-5 */
#else
#define TOL_RUN_RMS_MM 0.02        /* measured <= 3e-3 */
#define TOL_RUN_RMS_DEG 2.0e-4     /* measured <= 2.5e-5 */
#define TOL_STEP_MM 0.1
#define TOL_STEP_DEG 1.0e-3
#define TOL_P_REL 1.0e-3           /* measured <= 6.7e-5 */
#define TOL_NIS_REL 1.0e-2         /* measured <= 7.6e-4 */
#endif
/* The random states' largest position sigma: float's guard (R floored at 64 eps of H P H^T,
 * docs/ekf.md §5) acts when a 2 m prior meets a 1 mm line (3 % on P: the float build's choice, not
 * an error of either); double's and the fixed build's do not, so only the float run keeps below it */
#if defined(LLOC_CFG_REAL_DOUBLE)
#define RAND_SIGMA_XY_MAX_M 2.0
#else
#define RAND_SIGMA_XY_MAX_M 0.2
#endif
#define TOL_JAC_ABS 1.0e-6         /* motion Jacobians (milli-units), absolute */
#define SAME_DECISIONS_MIN 0.999   /* issue 16: the same decisions in >= 99.9 % */

typedef struct {
    double a, r, x1, y1, x2, y2, caa, cab, cbb;
} wline_t;

/* big state: static, not on a cmocka test's stack */
static lloc_ekf_cfg_t g_rc;
static lloc_ekf_fx_cfg_t g_fc;
static lloc_ekf_t g_r;
static lloc_ekf_fx_t g_f;
static lloc_map_t g_rmap;
static lloc_fx_map_t g_fmap;

/* ---- conversions (the test's own, in double) ---------------------------------------------- */

static int32_t prv_q14(double m)
{
    return (int32_t)llround(m * 1e3 * Q14);
}
static double prv_m(int64_t q)
{
    return (double)q / Q14 / 1e3;
}
static double prv_wrap(double a)
{
    return a - 2.0 * PI * floor((a + PI) / (2.0 * PI));
}
static lloc_bam32_t prv_bam(double rad)
{
    double t = rad / (2.0 * PI);
    t -= floor(t + 0.5);
    int64_t u = llround(t * 4294967296.0);
    if (u >= 2147483648LL) {
        u -= 4294967296LL;
    }
    return (lloc_bam32_t)u;
}
static double prv_rad(int64_t b)
{
    return (double)b * (2.0 * PI / 4294967296.0);
}
static int64_t prv_cq(double v)  /* m^2, m rad, rad^2 -> Q40.24 milli-units */
{
    return llround(v * 1e6 * Q24);
}
static double prv_cr(int64_t q)
{
    return (double)q / Q24 / 1e6;
}

static lloc_nline_t prv_nline(double a, double d, double aa, double ab, double bb)
{
    lloc_nline_t l;
    l.angle_rad = (lloc_real_t)a;
    l.dist_m = (lloc_real_t)d;
    l.cov.aa = (lloc_real_t)aa;
    l.cov.ab = (lloc_real_t)ab;
    l.cov.bb = (lloc_real_t)bb;
    return l;
}

/* the fixed line of a real one, through the test's conversion from its lloc_real_t values */
static lloc_ekf_fx_line_t prv_fline(const lloc_nline_t *l)
{
    lloc_ekf_fx_line_t f;
    f.psi_bam32 = prv_bam((double)l->angle_rad);
    f.rho_mm_q14 = prv_q14((double)l->dist_m);
    f.cov.aa = prv_cq((double)l->cov.aa);
    f.cov.ab = prv_cq((double)l->cov.ab);
    f.cov.bb = prv_cq((double)l->cov.bb);
    return f;
}

static lloc_fx_mapline_t prv_fmapline(const lloc_segment_t *s)
{
    lloc_fx_mapline_t m;
    memset(&m, 0, sizeof m);
    m.p1.x_mm_q14 = prv_q14((double)s->p1.x_m);
    m.p1.y_mm_q14 = prv_q14((double)s->p1.y_m);
    m.p2.x_mm_q14 = prv_q14((double)s->p2.x_m);
    m.p2.y_mm_q14 = prv_q14((double)s->p2.y_m);
    m.alpha_bam32 = prv_bam((double)s->line.angle_rad);
    m.r_mm_q14 = prv_q14((double)s->line.dist_m);
    m.cov.aa = prv_cq((double)s->line.cov.aa);
    m.cov.ab = prv_cq((double)s->line.cov.ab);
    m.cov.bb = prv_cq((double)s->line.cov.bb);
    return m;
}

/* ---- the pair of filters ---------------------------------------------------------------- */

static void prv_setup(uint8_t odo, uint8_t mapm, uint8_t mode)
{
    lloc_ekf_cfg_default(&g_rc);
    g_rc.odo_model = odo;
    g_rc.map_model = mapm;
    g_rc.predict_mode = mode;
    assert_int_equal(lloc_ekf_fx_cfg_from_real(&g_rc, &g_fc), LLOC_OK);
}

static void prv_start(double x, double y, double th, const double P[9])
{
    const lloc_pose_t p = {(lloc_real_t)x, (lloc_real_t)y, (lloc_real_t)th};
    assert_int_equal(lloc_ekf_init(&g_r, &g_rc, (lloc_real_t)TRACK_M, &p), LLOC_OK);
    const lloc_fx_pose_t fp = {prv_q14((double)p.x_m), prv_q14((double)p.y_m), prv_bam((double)p.theta_rad)};
    assert_int_equal(lloc_ekf_fx_init(&g_f, &g_fc, prv_q14(TRACK_M), &fp), LLOC_OK);
    if (P != NULL) {
        lloc_real_t Pr[9];
        lloc_q40_24_t Pf[9];
        for (int i = 0; i < 9; ++i) {
            Pr[i] = (lloc_real_t)P[i];
            Pf[i] = prv_cq((double)Pr[i]);
        }
        assert_int_equal(lloc_ekf_set_state(&g_r, &p, Pr), LLOC_OK);
        assert_int_equal(lloc_ekf_fx_set_state(&g_f, &fp, Pf), LLOC_OK);
    }
}

/* the map: attached lines on both sides (the real ones as given: canonical), the fixed converted */
#define MAP_MAX 128
static lloc_segment_t g_segs[MAP_MAX];
static lloc_fx_mapline_t g_flines[MAP_MAX];
static void prv_map_set(const wline_t *w, int n)
{
    assert_true(n <= MAP_MAX);
    lloc_map_init(&g_rmap);
    memset(&g_fmap, 0, sizeof g_fmap);
    for (int i = 0; i < n; ++i) {
        lloc_segment_t *s = &g_segs[i];
        memset(s, 0, sizeof *s);
        s->p1.x_m = (lloc_real_t)w[i].x1;
        s->p1.y_m = (lloc_real_t)w[i].y1;
        s->p2.x_m = (lloc_real_t)w[i].x2;
        s->p2.y_m = (lloc_real_t)w[i].y2;
        s->line = prv_nline(w[i].a, w[i].r, w[i].caa, w[i].cab, w[i].cbb);
        g_flines[i] = prv_fmapline(s);
    }
    assert_int_equal(lloc_map_attach(&g_rmap, g_segs, (uint32_t)n, NULL), LLOC_OK);
    g_fmap.ext = g_flines;
    g_fmap.n = (uint16_t)n;
}

/* ---- comparison ------------------------------------------------------------------------ */

typedef struct {
    double se_xy2, se_th2;   /* sums of squared differences (mm^2, deg^2) */
    long n_pose;
    double max_mm, max_deg, max_prel, max_nis_rel;
    long n_upd, n_same, n_gated, n_notpd;
} prv_cmp_t;

static void prv_cmp_pose_p(prv_cmp_t *c)
{
    const double dx = (prv_m(g_f.x.x_mm_q14) - (double)g_r.x[LLOC_IX]) * 1e3;
    const double dy = (prv_m(g_f.x.y_mm_q14) - (double)g_r.x[LLOC_IY]) * 1e3;
    const double dth = fabs(prv_wrap(prv_rad(g_f.x.theta_bam32) - (double)g_r.x[LLOC_ITH])) / DEG;
    const double dxy = sqrt(dx * dx + dy * dy);
    c->se_xy2 += dxy * dxy;
    c->se_th2 += dth * dth;
    c->n_pose++;
    c->max_mm = fmax(c->max_mm, dxy);
    c->max_deg = fmax(c->max_deg, dth);
    assert_true(dxy <= TOL_STEP_MM);
    assert_true(dth <= TOL_STEP_DEG);
    for (int i = 0; i < LLOC_NX; ++i) {
        for (int j = 0; j < LLOC_NX; ++j) {
            const double pr = (double)g_r.P[i][j];
            const double s = sqrt((double)g_r.P[i][i] * (double)g_r.P[j][j]);
            const double rel = fabs(prv_cr(g_f.P[i][j]) - pr) / s;
            c->max_prel = fmax(c->max_prel, rel);
            if (rel > TOL_P_REL) {
                printf("P[%d][%d]: fixed %.9e real %.9e (rel %.2e)\n", i, j, prv_cr(g_f.P[i][j]), pr, rel);
            }
            assert_true(rel <= TOL_P_REL);
            assert_true(g_f.P[i][j] == g_f.P[j][i]);  /* symmetric by construction */
        }
    }
}

/* one update's outcome on both sides: the same decision (counted), NIS compared when fused/gated */
static void prv_cmp_upd(prv_cmp_t *c, lloc_status_t sr, lloc_status_t sf, const lloc_ekf_rec_t *rr,
                        const lloc_ekf_fx_rec_t *rf)
{
    c->n_upd++;
    if (sr == sf) {
        c->n_same++;
    } else {
        printf("decision differs: real %d fixed %d, NIS real %.9g fixed %.9g, test ratio %.9g\n", (int)sr, (int)sf,
               (double)rr->nis, (double)rf->nis / Q24, (double)rr->test_ratio);
    }
    c->n_gated += sf == LLOC_ERR_GATE ? 1 : 0;
    c->n_notpd += sf == LLOC_ERR_NOT_PD ? 1 : 0;
    assert_true(sf != LLOC_ERR_OVERFLOW);  /* never on normal input */
    if ((sr == LLOC_OK || sr == LLOC_ERR_GATE) && sr == sf && (double)rr->nis < 1e9) {
        const double rel = fabs((double)rf->nis / Q24 - (double)rr->nis) / fmax((double)rr->nis, 1.0);
        c->max_nis_rel = fmax(c->max_nis_rel, rel);
        assert_true(rel <= TOL_NIS_REL);
    }
}

static void prv_cmp_report(const char *what, const prv_cmp_t *c)
{
    const double rms_mm = sqrt(c->se_xy2 / (double)(c->n_pose > 0 ? c->n_pose : 1));
    const double rms_deg = sqrt(c->se_th2 / (double)(c->n_pose > 0 ? c->n_pose : 1));
    printf("%-34s pose rms %.3g mm / %.3g deg (max %.3g mm / %.3g deg), P rel %.2g, NIS rel %.2g, "
           "decisions %ld/%ld same (gated %ld, not PD %ld)\n",
           what, rms_mm, rms_deg, c->max_mm, c->max_deg, c->max_prel, c->max_nis_rel, c->n_same, c->n_upd,
           c->n_gated, c->n_notpd);
    assert_true(rms_mm <= TOL_RUN_RMS_MM);
    assert_true(rms_deg <= TOL_RUN_RMS_DEG);
    assert_true((double)c->n_same >= SAME_DECISIONS_MIN * (double)c->n_upd);
}

/* ---- the operations, on both filters --------------------------------------------------- */

static void prv_predict(prv_cmp_t *c, int32_t dl_q14, int32_t dr_q14, double dt_s)
{
    lloc_odom_delta_t d;
    memset(&d, 0, sizeof d);
    d.d_left_m = (lloc_real_t)prv_m(dl_q14);
    d.d_right_m = (lloc_real_t)prv_m(dr_q14);
    d.ds_m = LLOC_R(0.5) * (d.d_left_m + d.d_right_m);
    d.dtheta_rad = (d.d_right_m - d.d_left_m) / (lloc_real_t)TRACK_M;
    d.dt_s = (lloc_real_t)dt_s;
    assert_int_equal(lloc_ekf_predict(&g_r, &d), LLOC_OK);
    assert_int_equal(lloc_ekf_fx_predict(&g_f, dl_q14, dr_q14, (uint32_t)llround(dt_s * 1e6)), LLOC_OK);
    prv_cmp_pose_p(c);
}

static void prv_heading(prv_cmp_t *c, double phi, double var)
{
    lloc_ekf_rec_t rr;
    lloc_ekf_fx_rec_t rf;
    const lloc_real_t phr = (lloc_real_t)phi;
    const lloc_real_t vr = (lloc_real_t)var;
    const lloc_status_t sr = lloc_ekf_update_heading(&g_r, phr, vr, &rr);
    const lloc_status_t sf = lloc_ekf_fx_update_heading(&g_f, prv_bam((double)phr), prv_cq((double)vr), &rf);
    prv_cmp_upd(c, sr, sf, &rr, &rf);
    prv_cmp_pose_p(c);
}

/* a line of map line idx, fused as the configuration says (update_map_line), or with the map error
 * as noise (update_line) when as_noise */
static void prv_line(prv_cmp_t *c, const lloc_nline_t *z, uint16_t idx, bool as_noise)
{
    lloc_ekf_rec_t rr;
    lloc_ekf_fx_rec_t rf;
    const lloc_ekf_fx_line_t fz = prv_fline(z);
    lloc_status_t sr;
    lloc_status_t sf;
    if (as_noise) {
        sr = lloc_ekf_update_line(&g_r, z, &lloc_map_lines(&g_rmap)[idx].line, &rr);
        sf = lloc_ekf_fx_update_line(&g_f, &fz, &g_flines[idx], &rf);
    } else {
        /* the localizer's variant (its inputs in the caller's scratch) on a twin of the state: the
         * same status, state and record byte for byte */
        static lloc_ekf_fx_t twin;
        static lloc_ekf_fx_line_work_t work;
        lloc_ekf_fx_rec_t rw;
        twin = g_f;
        (void)memset(&rf, 0, sizeof rf);
        (void)memset(&rw, 0, sizeof rw);
        sr = lloc_ekf_update_map_line(&g_r, z, &g_rmap, idx, &rr);
        sf = lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, idx, &rf);
        assert_int_equal(lloc_ekf_fx_update_map_line_w(&twin, &fz, &g_fmap, idx, &rw, &work), sf);
        assert_memory_equal(&twin, &g_f, sizeof twin);
        assert_memory_equal(&rw, &rf, sizeof rw);
    }
    prv_cmp_upd(c, sr, sf, &rr, &rf);
    prv_cmp_pose_p(c);
}

/* the line of map line idx seen from (x, y, th) (double), with the measurement noise added */
static lloc_nline_t prv_observe(lloc_rng_t *rng, const wline_t *w, double x, double y, double th, double s_psi,
                                double s_rho, double scale)
{
    double psi = w->a - th;
    double rho = w->r - x * cos(w->a) - y * sin(w->a);
    if (rho < 0.0) {
        rho = -rho;
        psi += PI;
    }
    const double rc = 0.3;  /* correlation of the psi and rho errors */
    const double n1 = lloc_rng_normal(rng);
    const double n2 = rc * n1 + sqrt(1.0 - rc * rc) * lloc_rng_normal(rng);
    return prv_nline(prv_wrap(psi + scale * s_psi * n1), rho + scale * s_rho * n2, s_psi * s_psi, rc * s_psi * s_rho,
                     s_rho * s_rho);
}

/* ---- tests ------------------------------------------------------------------------------ */

static void test_cfg_from_real(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    assert_int_equal(lloc_ekf_fx_cfg_validate(&g_fc, NULL), LLOC_OK);
    assert_near((double)g_fc.gate_chi2_2 / Q24, 13.8155, 1e-3);  /* -2 ln(0.001) */
    assert_near((double)g_fc.gate_chi2_1 / Q24, 10.828, 1e-3);
    assert_near((double)g_fc.init_var_xy_mm2 / Q24, 2500.0, 1e-3);         /* (50 mm)^2 */
    assert_near((double)g_fc.heading_var_mrad2 / Q24, 26500.0, 1e-2);      /* 0.0265 rad^2 */
    assert_near((double)g_fc.wheel_scale_var_pm2 / Q24, 25.0, 1e-5);       /* (5 per mille)^2 */
    assert_near((double)g_fc.wheel_var_mm2_per_mm / Q40, 0.1, 1e-7);       /* 1e-4 m^2/m */
    const char *bad = NULL;
    lloc_ekf_fx_cfg_t c = g_fc;
    c.heading_var_mrad2 = 0;
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "ekf.heading_var_rad2");
    c = g_fc;
    c.predict_mode = 7u;
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_int_equal(lloc_ekf_fx_cfg_validate(NULL, NULL), LLOC_ERR_ARG);
    lloc_ekf_cfg_t rc = g_rc;
    rc.gate_prob = LLOC_R(2.0);
    assert_int_equal(lloc_ekf_fx_cfg_from_real(&rc, &c), LLOC_ERR_RANGE);
    /* the largest initial sigma (100 m) fits Q40.24 */
    rc = g_rc;
    rc.init_sigma_xy_m = LLOC_R(100.0);
    assert_int_equal(lloc_ekf_fx_cfg_from_real(&rc, &c), LLOC_OK);
    assert_near((double)c.init_var_xy_mm2 / Q24, 1e10, 1e3);
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, NULL), LLOC_OK);
}

/* Every int64 range of lloc_ekf_fx_cfg_validate at both ends: the ends accepted, one LSB beyond
 * refused with the field's name (the ranges of lloc_ekf_cfg_validate, written out here in fixed
 * units independently of ekf_fx.c's table). */
static void test_cfg_ranges(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    const int64_t q24 = (int64_t)1 << 24;
    const int64_t q40 = (int64_t)1 << 40;
    const struct {
        size_t off;
        int64_t lo;
        int64_t hi;
        const char *name;
    } r[] = {
        {offsetof(lloc_ekf_fx_cfg_t, q_floor_xy_mm2_per_s), 0, 1000000 * q40, "ekf.q_floor_xy_m2_s"},
        {offsetof(lloc_ekf_fx_cfg_t, q_floor_theta_mrad2_per_s), 0, 1000000 * q40, "ekf.q_floor_theta_rad2_s"},
        {offsetof(lloc_ekf_fx_cfg_t, heading_var_mrad2), 1, 10000000 * q24, "ekf.heading_var_rad2"},
        {offsetof(lloc_ekf_fx_cfg_t, gate_chi2_1), 1, 100 * q24, "ekf.gate_prob"},
        {offsetof(lloc_ekf_fx_cfg_t, gate_chi2_2), 1, 100 * q24, "ekf.gate_prob"},
        {offsetof(lloc_ekf_fx_cfg_t, init_var_xy_mm2), 1, (int64_t)10000000000 * q24, "ekf.init_sigma_xy_m"},
        {offsetof(lloc_ekf_fx_cfg_t, init_var_theta_mrad2), 1, 16000000 * q24, "ekf.init_sigma_theta_rad"},
        {offsetof(lloc_ekf_fx_cfg_t, wheel_var_mm2_per_mm), 0, 100 * q40, "ekf.wheel_var_m2_per_m"},
        {offsetof(lloc_ekf_fx_cfg_t, turn_var_mrad2_per_mrad), 0, 100 * q40, "ekf.turn_var_rad2_per_rad"},
        {offsetof(lloc_ekf_fx_cfg_t, wheel_scale_var_pm2), 0, 40000 * q24, "ekf.wheel_scale_sigma"},
        {offsetof(lloc_ekf_fx_cfg_t, track_var_pm2), 0, 40000 * q24, "ekf.track_sigma"},
        {offsetof(lloc_ekf_fx_cfg_t, lrf_bias_var_mm2), 0, 1000000 * q24, "ekf.lrf_bias_sigma_m"},
    };
    for (size_t i = 0; i < sizeof r / sizeof r[0]; ++i) {
        const int64_t v[4] = {r[i].lo, r[i].hi, r[i].lo - 1, r[i].hi + 1};
        for (size_t k = 0; k < 4u; ++k) {
            lloc_ekf_fx_cfg_t c = g_fc;
            (void)memcpy((unsigned char *)&c + r[i].off, &v[k], sizeof v[k]);
            const char *bad = "unset";
            const lloc_status_t st = lloc_ekf_fx_cfg_validate(&c, &bad);
            if (k < 2u) {
                assert_int_equal(st, LLOC_OK);
                assert_null(bad);
            } else {
                assert_int_equal(st, LLOC_ERR_RANGE);
                assert_string_equal(bad, r[i].name);
            }
        }
    }
    lloc_ekf_fx_cfg_t c = g_fc;
    const char *bad = NULL;
    c.input_noise_delta_q30 = LLOC_Q30_ONE + 1;
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, &bad), LLOC_ERR_RANGE);
    assert_string_equal(bad, "ekf.input_noise_delta");
    c.input_noise_delta_q30 = LLOC_Q30_ONE;
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, NULL), LLOC_OK);
}

static void test_set_state_pd(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    prv_start(1.0, 2.0, 0.3, NULL);
    const lloc_fx_pose_t p = g_f.x;
    lloc_q40_24_t P[9] = {prv_cq(1e-4), prv_cq(2e-5), 0, prv_cq(2e-5), prv_cq(1e-4), 0, 0, 0, prv_cq(1e-4)};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, P), LLOC_OK);
    P[1] += 1;  /* not symmetric by one LSB */
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, P), LLOC_ERR_NOT_PD);
    P[1] = P[3] = prv_cq(1e-4);  /* rank 2 in x, y: pivot 0 */
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, P), LLOC_ERR_NOT_PD);
    const lloc_q40_24_t Pneg[9] = {-1, 0, 0, 0, 1000, 0, 0, 0, 1000};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, Pneg), LLOC_ERR_NOT_PD);
    /* pivots at the margin: 4 LSB refused, 5 accepted */
    const lloc_q40_24_t Pm4[9] = {1000, 0, 0, 0, 1000, 0, 0, 0, 4};
    const lloc_q40_24_t Pm5[9] = {1000, 0, 0, 0, 1000, 0, 0, 0, 5};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, Pm4), LLOC_ERR_NOT_PD);
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, Pm5), LLOC_OK);
    assert_int_equal(g_f.stats.rejected_not_pd, 4u);
    assert_int_equal(lloc_ekf_fx_set_state(NULL, &p, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_init(&g_f, &g_fc, 0, &p), LLOC_ERR_RANGE);
}

static void test_motion_matches_real(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 11u);
    double max_x = 0.0, max_j = 0.0;
    for (int n = 0; n < 20000; ++n) {
        const uint8_t mode = (n & 1) ? LLOC_PREDICT_MIDPOINT : LLOC_PREDICT_EULER;
        const lloc_real_t x[3] = {(lloc_real_t)lloc_rng_range(&rng, -50, 50), (lloc_real_t)lloc_rng_range(&rng, -50, 50),
                                  (lloc_real_t)lloc_rng_range(&rng, -PI, PI)};
        const int32_t dl = (int32_t)lloc_rng_range(&rng, -3000.0 * Q14, 3000.0 * Q14);
        const int32_t dr = (n % 5 == 0) ? -dl : (int32_t)lloc_rng_range(&rng, -3000.0 * Q14, 3000.0 * Q14);
        lloc_real_t xo[3], A[3][3], W[3][2];
        lloc_ekf_motion(mode, (lloc_real_t)TRACK_M, x, (lloc_real_t)prv_m(dl), (lloc_real_t)prv_m(dr), xo, A, W);
        const lloc_fx_pose_t fx = {prv_q14((double)x[0]), prv_q14((double)x[1]), prv_bam((double)x[2])};
        lloc_fx_pose_t fo;
        int64_t fA[3][3], fW[3][2];
        lloc_fx_stats_t st = {0u, 0u};
        assert_int_equal(lloc_ekf_fx_motion(mode, prv_q14(TRACK_M), &fx, dl, dr, &fo, fA, fW, &st), LLOC_OK);
        max_x = fmax(max_x, fabs(prv_m(fo.x_mm_q14) - (double)xo[0]) * 1e3);
        max_x = fmax(max_x, fabs(prv_m(fo.y_mm_q14) - (double)xo[1]) * 1e3);
        assert_true(fabs(prv_wrap(prv_rad(fo.theta_bam32) - (double)xo[2])) < 1e-5);
        /* Jacobians in milli-units have the float build's numbers: mm/mrad = 1e-3 m / 1e-3 rad = m/rad */
        const double jA[2] = {(double)A[0][2], (double)A[1][2]};
        for (int i = 0; i < 2; ++i) {
            max_j = fmax(max_j, fabs((double)fA[i][2] / Q40 - jA[i]));
        }
        for (int i = 0; i < 3; ++i) {
            for (int k = 0; k < 2; ++k) {
                max_j = fmax(max_j, fabs((double)fW[i][k] / Q40 - (double)W[i][k]));
            }
        }
    }
    printf("motion: x, y max %.3g mm; Jacobians max %.3g (milli-units)\n", max_x, max_j);
    assert_true(max_x < 0.05);  /* float's own rounding at 50 m: 4 um per op */
    assert_true(max_j < TOL_JAC_ABS * 100.0);
}

/* a random PD covariance: sigmas log-uniform, correlations below 0.4 (Gershgorin: PD) */
static void prv_random_P(lloc_rng_t *rng, double P[9], double sxy_lo, double sxy_hi, double sth_lo, double sth_hi)
{
    const double s[3] = {exp(lloc_rng_range(rng, log(sxy_lo), log(sxy_hi))), exp(lloc_rng_range(rng, log(sxy_lo), log(sxy_hi))),
                         exp(lloc_rng_range(rng, log(sth_lo), log(sth_hi)))};
    const double r01 = lloc_rng_range(rng, -0.4, 0.4), r02 = lloc_rng_range(rng, -0.4, 0.4), r12 = lloc_rng_range(rng, -0.4, 0.4);
    const double R[9] = {1, r01, r02, r01, 1, r12, r02, r12, 1};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            P[i * 3 + j] = R[i * 3 + j] * s[i] * s[j];
        }
    }
}

static void test_predict_matches_real(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 12u);
    for (int model = 0; model < 4; ++model) {
        prv_cmp_t c;
        memset(&c, 0, sizeof c);
        prv_setup(model < 2 ? LLOC_ODO_DISTANCE : LLOC_ODO_PAPER, LLOC_MAP_ERR_CONSIDER,
                  (model & 1) ? LLOC_PREDICT_EULER : LLOC_PREDICT_MIDPOINT);
        for (int s = 0; s < 50; ++s) {
            double P[9];
            prv_random_P(&rng, P, 1e-3, 1.0, 1e-3, 0.5);
            prv_start(lloc_rng_range(&rng, -5, 5), lloc_rng_range(&rng, -5, 5), lloc_rng_range(&rng, -PI, PI), P);
            for (int k = 0; k < 100; ++k) {
                const int32_t dl = (int32_t)lloc_rng_range(&rng, -200.0 * Q14, 200.0 * Q14);
                const int32_t dr = (k % 7 == 0) ? -dl : (int32_t)lloc_rng_range(&rng, -200.0 * Q14, 200.0 * Q14);
                prv_predict(&c, dl, dr, 0.1);
            }
            for (int i = 0; i < 3; ++i) {  /* the odometry's consider cross-covariance too */
                for (int j = 0; j < 3; ++j) {
                    const double ref = (double)g_r.cs.odo_C[i][j];
                    const double sc = sqrt((double)g_r.P[i][i]) * 0.01;  /* sigma x the track's 1 % */
                    assert_true(fabs((double)g_f.cs.odo_C[i][j] / Q24 / 1e6 - ref) <= TOL_P_REL * sc + 1e-12);
                }
            }
        }
        prv_cmp_report(model == 0 ? "predict distance/midpoint" : model == 1 ? "predict distance/Euler"
                       : model == 2 ? "predict paper/midpoint" : "predict paper/Euler", &c);
    }
}

/* Unseen motion (an encoder re-anchor, lloc_ekf_unseen_motion) from random states, both motion
 * modes: P against the real EKF's (the usual tolerance), the pose and the consider cross-covariances
 * unchanged; then the refusals: a negative bound (ARG) and one whose theta variance leaves Q40.24
 * (OVERFLOW, counted, P unchanged). */
static void test_unseen_motion_matches_real(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 20u);
    for (int mode = 0; mode < 2; ++mode) {
        prv_cmp_t c;
        memset(&c, 0, sizeof c);
        prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, mode == 0 ? LLOC_PREDICT_MIDPOINT : LLOC_PREDICT_EULER);
        for (int s = 0; s < 200; ++s) {
            double P[9];
            prv_random_P(&rng, P, 1e-3, 1.0, 1e-3, 0.5);
            prv_start(lloc_rng_range(&rng, -5, 5), lloc_rng_range(&rng, -5, 5), lloc_rng_range(&rng, -PI, PI), P);
            prv_predict(&c, prv_q14(0.05), prv_q14(0.08), 0.1);  /* non-zero odometry consider terms */
            const double b_m = exp(lloc_rng_range(&rng, log(1e-3), log(5.0)));
            const int32_t b_q14 = prv_q14(b_m);
            const lloc_fx_pose_t x0 = g_f.x;
            lloc_ekf_fx_consider_t cs0;
            memcpy(&cs0, &g_f.cs, sizeof cs0);
            assert_int_equal(lloc_ekf_unseen_motion(&g_r, (lloc_real_t)prv_m(b_q14)), LLOC_OK);
            assert_int_equal(lloc_ekf_fx_unseen_motion(&g_f, b_q14), LLOC_OK);
            prv_cmp_pose_p(&c);
            assert_memory_equal(&g_f.x, &x0, sizeof x0);
            assert_memory_equal(&g_f.cs, &cs0, sizeof cs0);
        }
        prv_cmp_report(mode == 0 ? "unseen motion/midpoint" : "unseen motion/Euler", &c);
    }
    lloc_q40_24_t P0[LLOC_NX][LLOC_NX];
    memcpy(P0, g_f.P, sizeof P0);
    assert_int_equal(lloc_ekf_fx_unseen_motion(&g_f, -1), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_unseen_motion(NULL, 0), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_unseen_motion(&g_f, 0), LLOC_OK);  /* no bound, no growth */
    assert_memory_equal(g_f.P, P0, sizeof P0);
    /* b = 131 m on a 5 cm track: 2 q 10^6 / L^2 = 4.6e12 mrad^2, beyond Q40.24 (2^39 = 5.5e11) */
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    const lloc_fx_pose_t fp = {0, 0, 0};
    assert_int_equal(lloc_ekf_fx_init(&g_f, &g_fc, prv_q14(0.05), &fp), LLOC_OK);
    memcpy(P0, g_f.P, sizeof P0);
    const uint32_t ovf = g_f.stats.rejected_overflow;
    assert_int_equal(lloc_ekf_fx_unseen_motion(&g_f, INT32_MAX), LLOC_ERR_OVERFLOW);
    assert_int_equal(g_f.stats.rejected_overflow, ovf + 1u);
    assert_memory_equal(g_f.P, P0, sizeof P0);
}

/* random map lines around (x, y): at 0.3 to 5 m, any direction, survey error up to 0.5 deg / 2 cm */
static int prv_random_map(lloc_rng_t *rng, double x, double y, wline_t *w, int n)
{
    for (int i = 0; i < n; ++i) {
        double a = lloc_rng_range(rng, -PI, PI);
        double r = x * cos(a) + y * sin(a) + (lloc_rng_uniform(rng) < 0.5 ? -1.0 : 1.0) * lloc_rng_range(rng, 0.3, 5.0);
        if (r < 0.0) {
            r = -r;
            a = prv_wrap(a + PI);
        }
        const double px = r * cos(a), py = r * sin(a);  /* the foot of the normal, +-2 m along */
        const double sa = lloc_rng_range(rng, 0.0, 0.5) * DEG, sr = lloc_rng_range(rng, 0.0, 0.02);
        const wline_t l = {a, r, px + 2.0 * sin(a), py - 2.0 * cos(a), px - 2.0 * sin(a), py + 2.0 * cos(a),
                           sa * sa, 0.0, sr * sr};
        w[i] = l;
    }
    return n;
}

/* random sequences of predictions, line and heading updates from many random states */
static void prv_random_sequences(uint8_t mapm, const char *what, uint64_t seed)
{
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    prv_cmp_t c;
    memset(&c, 0, sizeof c);
    prv_setup(LLOC_ODO_DISTANCE, mapm, LLOC_PREDICT_MIDPOINT);
    static const double k_scale[6] = {1.0, 1.0, 1.0, 2.5, 4.0, 10.0};  /* outliers too */
    for (int s = 0; s < 300; ++s) {
        double P[9];
        prv_random_P(&rng, P, 1e-3, RAND_SIGMA_XY_MAX_M, 1e-3, 0.5);
        const double x0 = lloc_rng_range(&rng, -5, 5), y0 = lloc_rng_range(&rng, -5, 5);
        prv_start(x0, y0, lloc_rng_range(&rng, -PI, PI), P);
        wline_t w[8];
        prv_map_set(w, prv_random_map(&rng, x0, y0, w, 8));
        for (int k = 0; k < 60; ++k) {
            const double u = lloc_rng_uniform(&rng);
            const double sc = k_scale[(int)(lloc_rng_uniform(&rng) * 6.0) % 6];
            const double x = (double)g_r.x[0], y = (double)g_r.x[1], th = (double)g_r.x[2];
            if (u < 0.35) {
                const int32_t dl = (int32_t)lloc_rng_range(&rng, -150.0 * Q14, 150.0 * Q14);
                const int32_t dr = (int32_t)lloc_rng_range(&rng, -150.0 * Q14, 150.0 * Q14);
                prv_predict(&c, dl, dr, 0.1);
            } else if (u < 0.85) {
                const uint16_t idx = (uint16_t)(lloc_rng_uniform(&rng) * 8.0) % 8u;
                const double s_psi = exp(lloc_rng_range(&rng, log(0.05), log(1.0))) * DEG;
                const double s_rho = exp(lloc_rng_range(&rng, log(1e-3), log(2e-2)));
                const lloc_nline_t z = prv_observe(&rng, &w[idx], x, y, th, s_psi, s_rho, sc);
                prv_line(&c, &z, idx, lloc_rng_uniform(&rng) < 0.3);
            } else {
                const double var = exp(lloc_rng_range(&rng, log(1e-6), log(0.03)));
                prv_heading(&c, prv_wrap(th + sc * sqrt(var) * lloc_rng_normal(&rng)), var);
            }
        }
    }
    prv_cmp_report(what, &c);
}

static void test_random_sequences_noise(void **state)
{
    (void)state;
    prv_random_sequences(LLOC_MAP_ERR_NOISE, "random sequences, map as noise", 21u);
}

static void test_random_sequences_consider(void **state)
{
    (void)state;
    prv_random_sequences(LLOC_MAP_ERR_CONSIDER, "random sequences, map consider", 22u);
}

/* A 6 m x 4 m room with a pillar and a slanted wall, surveyed to 0.3 deg / 1 cm */
#define ROOM_N 10
static void prv_room(wline_t w[ROOM_N])
{
    const double sa = 0.3 * DEG, sr = 0.01;
    const double c45 = cos(PI / 4);
    const wline_t k[ROOM_N] = {
        {0.0, 0.5, 0.5, 4.5, 0.5, 0.5, 0, 0, 0},             /* x = 0.5 */
        {0.0, 6.5, 6.5, 0.5, 6.5, 4.5, 0, 0, 0},             /* x = 6.5 */
        {PI / 2, 0.5, 0.5, 0.5, 6.5, 0.5, 0, 0, 0},          /* y = 0.5 */
        {PI / 2, 4.5, 6.5, 4.5, 0.5, 4.5, 0, 0, 0},          /* y = 4.5 */
        {0.0, 3.0, 3.0, 2.2, 3.0, 2.8, 0, 0, 0},             /* the pillar */
        {0.0, 3.6, 3.6, 2.8, 3.6, 2.2, 0, 0, 0},
        {PI / 2, 2.2, 3.6, 2.2, 3.0, 2.2, 0, 0, 0},
        {PI / 2, 2.8, 3.0, 2.8, 3.6, 2.8, 0, 0, 0},
        {PI / 4, 6.0 * c45 + 3.0 * c45, 6.0, 3.0, 5.0, 4.0, 0, 0, 0},  /* a slanted wall in a corner */
        {-PI / 4, 0.5, 1.2, 0.5, 2.0, 1.3, 0, 0, 0},
    };
    for (int i = 0; i < ROOM_N; ++i) {
        w[i] = k[i];
        w[i].caa = sa * sa;
        w[i].cbb = sr * sr;
    }
}

/* A drive around the room's pillar (a loop of radius 1.6 m with stops and turns on the spot),
 * odometry with a systematic and a random error, every line at each step, the camera every 5th. */
static void prv_room_drive(uint8_t odo, uint8_t mapm, uint8_t mode, bool anchored, const char *what, uint64_t seed)
{
    lloc_rng_t rng;
    lloc_rng_seed(&rng, seed);
    prv_cmp_t c;
    memset(&c, 0, sizeof c);
    prv_setup(odo, mapm, mode);
    wline_t w[ROOM_N];
    prv_room(w);
    prv_map_set(w, ROOM_N);
    double tx = 3.3 + 1.6, ty = 2.5, tth = PI / 2;  /* truth */
    prv_start(tx + 0.03, ty - 0.02, tth + 0.02, NULL);
    if (anchored) {  /* a first-scan map placed from the start estimate */
        g_rmap.anchor.on = 1u;
        g_rmap.anchor.pose.x_m = g_r.x[0];
        g_rmap.anchor.pose.y_m = g_r.x[1];
        g_rmap.anchor.pose.theta_rad = g_r.x[2];
        memcpy(g_rmap.anchor.P, g_r.P, sizeof g_r.P);
        g_fmap.anchor_on = 1u;
        g_fmap.anchor_pose = g_f.x;
        memcpy(g_fmap.anchor_P, g_f.P, sizeof g_f.P);
        lloc_ekf_consider_anchor(&g_r, &g_rmap.anchor);
        lloc_ekf_fx_consider_anchor(&g_f, &g_fmap);
    }
    for (int k = 0; k < 600; ++k) {
        const bool spin = (k % 150) >= 140;  /* a turn on the spot now and then */
        const double v = spin ? 0.0 : 0.3, om = spin ? 0.8 : 0.3 / 1.6, dt = 0.1;
        const double dl = (v - om * TRACK_M / 2) * dt, dr = (v + om * TRACK_M / 2) * dt;
        const double thm = tth + 0.5 * (dr - dl) / TRACK_M;
        tx += 0.5 * (dl + dr) * cos(thm);
        ty += 0.5 * (dl + dr) * sin(thm);
        tth = prv_wrap(tth + (dr - dl) / TRACK_M);
        const double ml = dl * 1.003 + 2e-4 * lloc_rng_normal(&rng), mr = dr * 0.998 + 2e-4 * lloc_rng_normal(&rng);
        prv_predict(&c, prv_q14(ml), prv_q14(mr), dt);
        for (uint16_t i = 0; i < ROOM_N; ++i) {
            const lloc_nline_t z = prv_observe(&rng, &w[i], tx, ty, tth, 0.4 * DEG, 0.008, 1.0);
            prv_line(&c, &z, i, false);
        }
        if (k % 5 == 0) {
            prv_heading(&c, prv_wrap(tth + sqrt(0.0265) * lloc_rng_normal(&rng)), 0.0265);
        }
        if (anchored && k % 50 == 0) {  /* the world covariance of an anchored map */
            lloc_real_t Pw[3][3];
            lloc_q40_24_t Pwf[3][3];
            lloc_ekf_world_cov(&g_r, Pw);
            assert_int_equal(lloc_ekf_fx_world_cov(&g_f, Pwf), LLOC_OK);
            for (int i = 0; i < 3; ++i) {
                for (int j = 0; j < 3; ++j) {
                    const double s = sqrt((double)Pw[i][i] * (double)Pw[j][j]);
                    assert_true(fabs(prv_cr(Pwf[i][j]) - (double)Pw[i][j]) <= TOL_P_REL * s);
                }
            }
        }
    }
    /* the consider slots agree too */
    for (int s = 0; s < ROOM_N && mapm == LLOC_MAP_ERR_CONSIDER; ++s) {
        assert_int_equal(g_f.cs.slots.map_idx[s], g_r.cs.slots.map_idx[s]);
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 2; ++j) {
                const double ref = (double)g_r.cs.slot_C[s][i][j];
                const double sc = sqrt((double)g_r.P[i][i] * (j == 0 ? (double)w[s].caa : (double)w[s].cbb + 1e-4));
                assert_true(fabs(prv_cr(g_f.cs.slot_C[s][i][j]) - ref) <= TOL_P_REL * sc);
            }
        }
    }
    assert_int_equal(g_f.stats.line_fused, g_r.stats.line_fused);
    assert_int_equal(g_f.stats.heading_fused, g_r.stats.heading_fused);
    assert_int_equal(g_f.stats.rejected_overflow, 0u);
    prv_cmp_report(what, &c);
}

static void test_room_drive(void **state)
{
    (void)state;
    prv_room_drive(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT, false, "room: consider, distance", 31u);
    prv_room_drive(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_NOISE, LLOC_PREDICT_MIDPOINT, false, "room: map as noise", 32u);
    prv_room_drive(LLOC_ODO_PAPER, LLOC_MAP_ERR_NOISE, LLOC_PREDICT_EULER, false, "room: the paper's filter", 33u);
    prv_room_drive(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT, true, "room: first-scan map (anchor)", 34u);
}

/* more map lines than slots: the least recently fused line loses its slot on both sides alike */
static void test_slots_evicted_alike(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 41u);
    prv_cmp_t c;
    memset(&c, 0, sizeof c);
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    enum { N = LLOC_CFG_EKF_CONSIDER_SLOTS + 6 };
    static wline_t w[N];
    prv_random_map(&rng, 0.0, 0.0, w, N);
    prv_map_set(w, N);
    prv_start(0.0, 0.0, 0.0, NULL);
    for (int k = 0; k < 3 * N; ++k) {
        const uint16_t idx = (uint16_t)(k % N);
        const lloc_nline_t z = prv_observe(&rng, &w[idx], (double)g_r.x[0], (double)g_r.x[1], (double)g_r.x[2],
                                           0.3 * DEG, 0.005, 1.0);
        prv_line(&c, &z, idx, false);
    }
    assert_int_equal(g_f.stats.consider_evicted, g_r.stats.consider_evicted);
    assert_true(g_f.stats.consider_evicted > 0u);
    prv_cmp_report("slots evicted (LRU)", &c);
}

/* a new map frees every slot and keeps the odometry's cross-covariance; an anchored one is copied */
static void test_consider_reset(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 61u);
    prv_cmp_t c;
    memset(&c, 0, sizeof c);
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    wline_t w[ROOM_N];
    prv_room(w);
    prv_map_set(w, ROOM_N);
    prv_start(2.0, 1.5, 0.2, NULL);
    for (int k = 0; k < 20; ++k) {
        prv_predict(&c, prv_q14(0.05), prv_q14(0.06), 0.1);
        const uint16_t idx = (uint16_t)(k % ROOM_N);
        const lloc_nline_t z = prv_observe(&rng, &w[idx], (double)g_r.x[0], (double)g_r.x[1], (double)g_r.x[2],
                                           0.3 * DEG, 0.005, 1.0);
        prv_line(&c, &z, idx, false);
    }
    static lloc_ekf_fx_consider_t before;
    before = g_f.cs;
    lloc_ekf_fx_consider_reset(&g_f, NULL);
    lloc_ekf_consider_reset(&g_r, NULL);
    for (size_t i = 0; i < LLOC_CFG_EKF_CONSIDER_SLOTS; ++i) {
        assert_int_equal(g_f.cs.slots.map_idx[i], LLOC_EKF_SLOT_FREE);
    }
    assert_memory_equal(g_f.cs.odo_C, before.odo_C, sizeof before.odo_C);
    assert_int_equal(g_f.cs.anchor_on, 0u);
    g_fmap.anchor_on = 1u;
    g_fmap.anchor_pose = g_f.x;
    memcpy(g_fmap.anchor_P, g_f.P, sizeof g_f.P);
    lloc_ekf_fx_consider_reset(&g_f, &g_fmap);
    assert_int_equal(g_f.cs.anchor_on, 1u);
    assert_memory_equal(g_f.cs.anchor_P, g_f.P, sizeof g_f.P);
    /* the same fusion goes on alike after the reset */
    for (int k = 0; k < 20; ++k) {
        const uint16_t idx = (uint16_t)(k % ROOM_N);
        const lloc_nline_t z = prv_observe(&rng, &w[idx], (double)g_r.x[0], (double)g_r.x[1], (double)g_r.x[2],
                                           0.3 * DEG, 0.005, 1.0);
        g_fmap.anchor_on = 0u;
        lloc_ekf_fx_consider_reset(&g_f, NULL);
        lloc_ekf_consider_reset(&g_r, NULL);
        prv_line(&c, &z, idx, false);
    }
    prv_cmp_report("consider reset", &c);
}

/* A gain whose two columns are 2^33 apart (a heading known to 0.1 mrad, a line whose angle is
 * good to 10 rad: a 1 mm wall, and a position known to 0.1 m): the consider update's two-exponent
 * path (LLOC_EKF_FX_GAIN_SPREAD), against the reference */
static void test_gain_columns_far_apart(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 71u);
    prv_cmp_t c;
    memset(&c, 0, sizeof c);
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    wline_t w[ROOM_N];
    prv_room(w);
    for (int i = 0; i < ROOM_N; ++i) {  /* an exact map: no cross term couples the columns */
        w[i].caa = 0.0;
        w[i].cbb = 0.0;
    }
    prv_map_set(w, ROOM_N);
    const double P[9] = {1e-2, 0, 0, 0, 1e-2, 0, 0, 0, 1e-8};
    prv_start(2.0, 1.5, 0.1, P);
    for (int k = 0; k < 40; ++k) {
        const uint16_t idx = (uint16_t)(k % 4);
        const lloc_nline_t z = prv_observe(&rng, &w[idx], (double)g_r.x[0], (double)g_r.x[1], (double)g_r.x[2],
                                           0.1 * DEG, 0.001, 1.0);
        const lloc_nline_t wide = prv_nline((double)z.angle_rad, (double)z.dist_m, 100.0, 0.0, 1e-6);
        prv_line(&c, &wide, idx, false);
    }
    prv_cmp_report("gain columns 2^33 apart", &c);
}

/* P near its limits: a 100 m initial sigma meeting sub-millimetre lines; variances far below one
 * LSB (measurement variance 0: floored); thousands of updates with tiny variances */
static void test_p_near_limits(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_NOISE, LLOC_PREDICT_MIDPOINT);
    const double P[9] = {1e4, 0, 0, 0, 1e4, 0, 0, 0, 1.0};  /* (100 m)^2, (1 rad)^2 */
    prv_start(2.0, 1.0, 0.1, P);
    wline_t w[ROOM_N];
    prv_room(w);
    for (int i = 0; i < ROOM_N; ++i) {
        w[i].caa = 0.0;  /* an exact map */
        w[i].cbb = 0.0;
    }
    prv_map_set(w, ROOM_N);
    /* a line known to 0.1 mm / 0.001 deg, then one with zero variance (below one LSB: floored) */
    for (int k = 0; k < 2000; ++k) {
        const uint16_t idx = (uint16_t)(k % 4);
        const double s = k < 1000 ? 1e-4 : 0.0;
        double psi = w[idx].a - 0.1, rho = w[idx].r - 2.0 * cos(w[idx].a) - 1.0 * sin(w[idx].a);
        if (rho < 0) {
            rho = -rho;
            psi += PI;
        }
        const lloc_nline_t z = prv_nline(prv_wrap(psi), rho, (s * 1e-2) * (s * 1e-2), 0.0, s * s);
        const lloc_ekf_fx_line_t fz = prv_fline(&z);
        lloc_ekf_fx_rec_t rf;
        const lloc_status_t sf = lloc_ekf_fx_update_line(&g_f, &fz, &g_flines[idx], &rf);
        assert_int_equal(sf, LLOC_OK);  /* a zero variance is floored (256 LSB), never refused */
        assert_true(lloc_ekf_fx_set_state(&g_f, &g_f.x, &g_f.P[0][0]) == LLOC_OK);  /* still PD */
        if (k == 0) {  /* the first update: 100 m to 0.1 mm in one step, exact in fixed point */
            lloc_ekf_rec_t rr;
            const lloc_status_t sr = lloc_ekf_update_line(&g_r, &z, &lloc_map_lines(&g_rmap)[idx].line, &rr);
            printf("P near limits: after the first update var x %.3e mm^2 (measurement 1e-2 mm^2); the real "
                   "build %.3e mm^2 (status %d: its R floor, 64 eps of H P H^T)\n",
                   (double)g_f.P[0][0] / Q24, (double)g_r.P[0][0] * 1e6, (int)sr);
            assert_true(fabs((double)g_f.P[0][0] / Q24 - 1e-2) < 1e-4);
        }
    }
    printf("P near limits: var x %.3e, y %.3e mm^2, theta %.3e mrad^2 after 2000 tiny updates (%u refused not PD)\n",
           (double)g_f.P[0][0] / Q24, (double)g_f.P[1][1] / Q24, (double)g_f.P[2][2] / Q24,
           (unsigned)g_f.stats.rejected_not_pd);
    assert_true(g_f.P[0][0] > 4 && g_f.P[1][1] > 4 && g_f.P[2][2] > 4);
    assert_int_equal(g_f.stats.rejected_not_pd, 0u);
    assert_int_equal(g_f.stats.rejected_overflow, 0u);
    assert_true(fabs(prv_m(g_f.x.x_mm_q14) - 2.0) < 1e-6);  /* the exact pose, to the micrometre */
    assert_true(fabs(prv_m(g_f.x.y_mm_q14) - 1.0) < 1e-6);
}

/* overflow on purpose: status + counter, never a wrap, the state unchanged */
static void prv_expect_overflow_unchanged(lloc_status_t st, const lloc_ekf_fx_t *before, uint32_t ovf_before)
{
    assert_int_equal(st, LLOC_ERR_OVERFLOW);
    assert_int_equal(g_f.stats.rejected_overflow, ovf_before + 1u);
    assert_memory_equal(&g_f.x, &before->x, sizeof g_f.x);
    assert_memory_equal(g_f.P, before->P, sizeof g_f.P);
    assert_memory_equal(&g_f.cs, &before->cs, sizeof g_f.cs);
}

static void test_overflow_on_purpose(void **state)
{
    (void)state;
    static lloc_ekf_fx_t before;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    prv_start(0.0, 0.0, 0.0, NULL);
    const lloc_fx_pose_t p0 = g_f.x;
    /* 1. P at the top of Q40.24: a 2 m step carries var(theta) into var(x) beyond the format */
    const lloc_q40_24_t Pbig[9] = {(int64_t)4e18, 0, 0, 0, (int64_t)4e18, 0, 0, 0, (int64_t)4e18};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p0, Pbig), LLOC_OK);
    before = g_f;
    prv_expect_overflow_unchanged(lloc_ekf_fx_predict(&g_f, prv_q14(2.0), prv_q14(2.0), 100000u), &before, 0u);
    /* 2. ... and a heading whose variance is as large: S beyond the format */
    lloc_ekf_fx_rec_t rf;
    prv_expect_overflow_unchanged(lloc_ekf_fx_update_heading(&g_f, 1000, (int64_t)8e18, &rf), &before, 1u);
    assert_int_equal(rf.result, LLOC_ERR_OVERFLOW);
    /* 3. the pose at the edge of the fixed world (+131 m): a step beyond it */
    const lloc_fx_pose_t edge = {INT32_MAX - 100, 0, 0};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &edge, NULL), LLOC_OK);
    before = g_f;
    prv_expect_overflow_unchanged(lloc_ekf_fx_predict(&g_f, prv_q14(0.01), prv_q14(0.01), 100000u), &before, 2u);
    /* 4. a map line 130 m on the other side of the origin: rho beyond +-131 m */
    wline_t w[1] = {{0.0, 130.0, 130.0, -1.0, 130.0, 1.0, 1e-6, 0, 1e-4}};
    prv_map_set(w, 1);
    const lloc_fx_pose_t far = {prv_q14(-100.0), 0, 0};
    assert_int_equal(lloc_ekf_fx_set_state(&g_f, &far, NULL), LLOC_OK);
    before = g_f;
    const lloc_nline_t z = prv_nline(0.0, 100.0, 1e-6, 0, 1e-4);
    const lloc_ekf_fx_line_t fz = prv_fline(&z);
    prv_expect_overflow_unchanged(lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, 0u, &rf), &before, 3u);
    prv_expect_overflow_unchanged(lloc_ekf_fx_update_line(&g_f, &fz, &g_flines[0], &rf), &before, 4u);
    /* 5. a world covariance beyond the format: saturated and reported */
    g_f.cs.anchor_on = 1u;
    g_f.cs.anchor_pose.x_mm_q14 = prv_q14(100.0);
    g_f.cs.anchor_P[2][2] = (int64_t)4e18;
    lloc_q40_24_t Pw[3][3];
    assert_int_equal(lloc_ekf_fx_world_cov(&g_f, Pw), LLOC_ERR_OVERFLOW);
    assert_true(Pw[1][1] == LLOC_FX_I64_MAX);  /* saturated, not wrapped */
}

static void test_bad_inputs(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    prv_start(1.0, 1.0, 0.0, NULL);
    wline_t w[ROOM_N];
    prv_room(w);
    prv_map_set(w, ROOM_N);
    static lloc_ekf_fx_t before;
    before = g_f;
    lloc_ekf_fx_rec_t rf;
    lloc_nline_t z = prv_nline(PI, 0.5, 1e-6, 0, 1e-4);
    lloc_ekf_fx_line_t fz = prv_fline(&z);
    assert_int_equal(lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, ROOM_N, &rf), LLOC_ERR_ARG);
    assert_int_equal(rf.result, LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_update_map_line(NULL, &fz, &g_fmap, 0, &rf), LLOC_ERR_ARG);
    static lloc_ekf_fx_line_work_t work;
    assert_int_equal(lloc_ekf_fx_update_map_line_w(&g_f, &fz, &g_fmap, 0, NULL, &work), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_update_map_line_w(&g_f, &fz, &g_fmap, 0, &rf, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_update_map_line_w(&g_f, &fz, &g_fmap, ROOM_N, &rf, &work), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_update_line(&g_f, NULL, &g_flines[0], NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_predict(NULL, 0, 0, 0), LLOC_ERR_ARG);
    assert_int_equal(lloc_ekf_fx_update_heading(NULL, 0, 1, NULL), LLOC_ERR_ARG);
    /* covariances that are not PSD, a heading variance <= 0 */
    fz.cov.aa = -1;
    assert_int_equal(lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, 0, &rf), LLOC_ERR_NOT_PD);
    fz = prv_fline(&z);
    fz.cov.ab = fz.cov.aa + fz.cov.bb;  /* |corr| > 1 */
    assert_int_equal(lloc_ekf_fx_update_line(&g_f, &fz, &g_flines[0], &rf), LLOC_ERR_NOT_PD);
    assert_int_equal(lloc_ekf_fx_update_heading(&g_f, 0, 0, &rf), LLOC_ERR_NOT_PD);
    assert_int_equal(lloc_ekf_fx_update_heading(&g_f, 0, -5, &rf), LLOC_ERR_NOT_PD);
    assert_int_equal(g_f.stats.rejected_not_pd, 4u);
    /* a 10-sigma outlier (S = 2.6e-3 m^2): gated, recorded */
    fz = prv_fline(&z);
    fz.rho_mm_q14 += prv_q14(0.5);
    assert_int_equal(lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, 0, &rf), LLOC_ERR_GATE);
    assert_true(rf.test_ratio > LLOC_Q24_ONE);
    assert_int_equal(g_f.stats.line_gated, 1u);
    assert_memory_equal(&g_f.x, &before.x, sizeof g_f.x);
    assert_memory_equal(g_f.P, before.P, sizeof g_f.P);
    /* the real conversions refuse non-finite input */
    const lloc_nline_t nan_line = prv_nline(NAN, 1.0, 0, 0, 0);
    assert_int_equal(lloc_ekf_fx_line_from_real(&nan_line, &fz), LLOC_ERR_NONFINITE);
    const lloc_nline_t far_line = prv_nline(0.0, 200.0, 0, 0, 0);
    assert_int_equal(lloc_ekf_fx_line_from_real(&far_line, &fz), LLOC_ERR_OVERFLOW);
    assert_int_equal(fz.rho_mm_q14, INT32_MAX);
}

/* a fixed extractor's segment as a measured line: the formats' conversion */
static void test_line_from_segment(void **state)
{
    (void)state;
    lloc_fx_segment_t s;
    memset(&s, 0, sizeof s);
    s.psi_bam32 = 12345;
    s.rho_mm_q14 = prv_q14(2.5);
    s.cov_psi2_q50 = llround(1e-5 * 1125899906842624.0);        /* 1e-5 rad^2 */
    s.cov_psi_rho_q40 = llround(-0.02 * Q40);                   /* -0.02 rad mm */
    s.cov_rho2_q28 = llround(25.0 * 268435456.0);               /* 25 mm^2 */
    lloc_ekf_fx_line_t l;
    assert_int_equal(lloc_ekf_fx_line_from_segment(&s, &l), LLOC_OK);
    assert_int_equal(l.psi_bam32, 12345);
    assert_near((double)l.cov.aa / Q24, 10.0, 1e-6);   /* mrad^2 */
    assert_near((double)l.cov.ab / Q24, -20.0, 1e-6);  /* mrad mm */
    assert_near((double)l.cov.bb / Q24, 25.0, 1e-6);
    s.cov_psi2_q50 = LLOC_FX_I64_MAX;  /* 8192 rad^2 = 8.2e9 mrad^2: fits */
    assert_int_equal(lloc_ekf_fx_line_from_segment(&s, &l), LLOC_OK);
}

/* 10^5 random steps: P stays exactly symmetric and PD (LDL^T pivots above the margin), no overflow */
static void test_long_run_symmetric_pd(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 51u);
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    wline_t w[ROOM_N];
    prv_room(w);
    prv_map_set(w, ROOM_N);
    const lloc_fx_pose_t p = {prv_q14(3.0), prv_q14(1.5), 0};
    assert_int_equal(lloc_ekf_fx_init(&g_f, &g_fc, prv_q14(TRACK_M), &p), LLOC_OK);
    uint32_t fused = 0u;
    for (int k = 0; k < 100000; ++k) {
        const double u = lloc_rng_uniform(&rng);
        if (u < 0.4) {
            const int32_t dl = (int32_t)lloc_rng_range(&rng, -50.0 * Q14, 80.0 * Q14);
            const int32_t dr = (int32_t)lloc_rng_range(&rng, -50.0 * Q14, 80.0 * Q14);
            assert_int_equal(lloc_ekf_fx_predict(&g_f, dl, dr, 100000u), LLOC_OK);
            if (g_f.x.x_mm_q14 < prv_q14(1.0) || g_f.x.x_mm_q14 > prv_q14(6.0) || g_f.x.y_mm_q14 < prv_q14(1.0) ||
                g_f.x.y_mm_q14 > prv_q14(4.0)) {
                g_f.x = p;  /* back into the room (a pose from outside keeps P, drops the cross-covariances) */
                assert_int_equal(lloc_ekf_fx_set_state(&g_f, &p, &g_f.P[0][0]), LLOC_OK);
            }
        } else if (u < 0.9) {
            const uint16_t idx = (uint16_t)(lloc_rng_uniform(&rng) * ROOM_N) % ROOM_N;
            const double x = prv_m(g_f.x.x_mm_q14), y = prv_m(g_f.x.y_mm_q14), th = prv_rad(g_f.x.theta_bam32);
            const lloc_nline_t z = prv_observe(&rng, &w[idx], x, y, th, 0.3 * DEG, 0.005, 1.0);
            const lloc_ekf_fx_line_t fz = prv_fline(&z);
            const lloc_status_t st = lloc_ekf_fx_update_map_line(&g_f, &fz, &g_fmap, idx, NULL);
            assert_true(st == LLOC_OK || st == LLOC_ERR_GATE);
            fused += st == LLOC_OK ? 1u : 0u;
        } else {
            const lloc_status_t st = lloc_ekf_fx_update_heading(&g_f, lloc_fx_angle_add(g_f.x.theta_bam32, (int32_t)lloc_rng_range(&rng, -1e7, 1e7)),
                                                                g_fc.heading_var_mrad2, NULL);
            assert_true(st == LLOC_OK || st == LLOC_ERR_GATE);
        }
        if (k % 97 == 0) {  /* exactly symmetric, PD: set_state's check */
            assert_int_equal(lloc_ekf_fx_set_state(&g_f, &g_f.x, &g_f.P[0][0]), LLOC_OK);
        }
    }
    printf("long run: 1e5 steps, %u lines fused, var x %.3g mm^2, overflow %u, not PD %u\n", (unsigned)fused,
           (double)g_f.P[0][0] / Q24, (unsigned)g_f.stats.rejected_overflow, (unsigned)g_f.stats.rejected_not_pd);
    assert_int_equal(g_f.stats.rejected_overflow, 0u);
    assert_int_equal(g_f.stats.rejected_not_pd, 0u);
}

/* the checks of lloc_ekf_fx_cfg_validate before its range table (test_cfg_ranges), in its order:
 * each field at its bounds accepted, one beyond refused with the field's name; the first of two
 * bad fields is named */
static void test_cfg_enums_named(void **state)
{
    (void)state;
    prv_setup(LLOC_ODO_DISTANCE, LLOC_MAP_ERR_CONSIDER, LLOC_PREDICT_MIDPOINT);
    const lloc_ekf_fx_cfg_t good = g_fc;
    const char *bf = "unset";
    assert_int_equal(lloc_ekf_fx_cfg_validate(&good, &bf), LLOC_OK);
    assert_null(bf);
    int n = 0;
#define PRV_CASE(f, ok, bad, name) \
    do { \
        LLOC_TEST_FIELD_BOUND(lloc_ekf_fx_cfg_t, lloc_ekf_fx_cfg_validate, good, f, ok, bad, name); \
        ++n; \
    } while (0)
    PRV_CASE(predict_mode, LLOC_PREDICT_EULER, 2u, "ekf.predict_mode");
    PRV_CASE(odo_model, LLOC_ODO_PAPER, 2u, "ekf.odo_model");
    PRV_CASE(map_model, LLOC_MAP_ERR_NOISE, 2u, "ekf.map_model");
    PRV_CASE(input_noise_delta_q30, 0, -1, "ekf.input_noise_delta");
    PRV_CASE(input_noise_delta_q30, LLOC_Q30_ONE, LLOC_Q30_ONE + 1, "ekf.input_noise_delta");
    PRV_CASE(heading_var_mrad2, 1, 0, "ekf.heading_var_rad2");
#undef PRV_CASE
    assert_int_equal(n, 6);
    lloc_ekf_fx_cfg_t c = good;
    c.map_model = 2u;
    c.heading_var_mrad2 = 0;
    assert_int_equal(lloc_ekf_fx_cfg_validate(&c, &bf), LLOC_ERR_RANGE);
    assert_string_equal(bf, "ekf.map_model");
    assert_int_equal(lloc_ekf_fx_cfg_validate(NULL, &bf), LLOC_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cfg_from_real),
        cmocka_unit_test(test_cfg_enums_named),
        cmocka_unit_test(test_cfg_ranges),
        cmocka_unit_test(test_set_state_pd),
        cmocka_unit_test(test_motion_matches_real),
        cmocka_unit_test(test_predict_matches_real),
        cmocka_unit_test(test_unseen_motion_matches_real),
        cmocka_unit_test(test_random_sequences_noise),
        cmocka_unit_test(test_random_sequences_consider),
        cmocka_unit_test(test_room_drive),
        cmocka_unit_test(test_slots_evicted_alike),
        cmocka_unit_test(test_consider_reset),
        cmocka_unit_test(test_gain_columns_far_apart),
        cmocka_unit_test(test_p_near_limits),
        cmocka_unit_test(test_overflow_on_purpose),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_line_from_segment),
        cmocka_unit_test(test_long_run_symmetric_pd),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
