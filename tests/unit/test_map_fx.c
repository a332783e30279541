/* The fixed-point map and expected observation (map_fx.h): lloc_map_fx_line_robot against a double
 * reference of the same equations on the same (fixed) inputs, and against the float build's
 * lloc_ekf_line_expected, over many random poses and lines; the edge cases (rho ~ 0, lines through
 * the robot, the flip, world coordinates near the +-131 m limit with the overflow counted, never
 * wrapped); the map's storage rules and the conversions of map_fx_real.h. */
#include "test_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lineloc/ekf.h"
#include "lineloc/fixed_real.h"
#include "lineloc/map.h"
#include "lineloc/map_fx.h"
#include "lineloc/map_fx_real.h"

#define PI 3.14159265358979323846
#define TWO32 4294967296.0

/* fixed vs the double reference of the same equations on the same fixed inputs: the fixed
 * arithmetic's own error (sin/cos 7.5e-10, one rounding of rho to 2^-14 mm, J to 2^-40) */
#define TOL_PSI_RAD 1.0e-9           /* psi is alpha - theta in BAM32: exact */
#define TOL_RHO_FIX_MM 2.0e-4        /* sin/cos error x 185 m + 2^-15 mm */
#define TOL_H 2.0e-9
#define TOL_J_MM_PER_MRAD 3.0e-7     /* sin/cos error x 185 m / 1000 + 2^-41 */
#define TOL_COV_REL 1.0e-6           /* of sqrt(aa bb) of the carried covariance */
/* fixed vs the float build (float's error dominates: 24 bits of 20 m is 2.4 um) */
#define TOL_RHO_FLOAT_MM 0.02
#define TOL_PSI_FLOAT_RAD 2.0e-6
#define TOL_COV_FLOAT_REL 1.0e-4
#define N_RANDOM 20000

static double bam_rad(lloc_bam32_t a) { return (double)a * (2.0 * PI / TWO32); }
static double q14_mm(int32_t v) { return (double)v / 16384.0; }
static double q24(int64_t v) { return (double)v / 16777216.0; }
static double q30(int32_t v) { return (double)v / 1073741824.0; }
static double q40(int64_t v) { return (double)v / 1099511627776.0; }

static double wrap(double a)
{
    while (a > PI) {
        a -= 2.0 * PI;
    }
    while (a <= -PI) {
        a += 2.0 * PI;
    }
    return a;
}

typedef struct {
    double psi, rho;  /* rad, mm */
    int flipped;
    double H[2][3];
    double J[2][2];   /* mm/mrad */
    double cov[3];    /* mrad^2, mrad mm, mm^2 */
} ref_t;

/* ekf.c prv_line_expected in double, in the fixed build's units, from the fixed inputs */
static void ref_expected(const lloc_fx_pose_t *p, const lloc_fx_mapline_t *ml, ref_t *o)
{
    const double x = q14_mm(p->x_mm_q14), y = q14_mm(p->y_mm_q14);
    const double a = bam_rad(ml->alpha_bam32);
    const double ca = cos(a), sa = sin(a);
    double psi = a - bam_rad(p->theta_bam32);
    double rho = q14_mm(ml->r_mm_q14) - x * ca - y * sa;
    double jra = (x * sa - y * ca) / 1000.0;
    double sgn = 1.0;
    if (rho < 0.0) {
        sgn = -1.0;
        rho = -rho;
        psi += PI;
        jra = -jra;
    }
    o->psi = wrap(psi);
    o->rho = rho;
    o->flipped = sgn < 0.0;
    const double aa = q24(ml->cov.aa), ab = q24(ml->cov.ab), bb = q24(ml->cov.bb);
    o->cov[0] = aa;
    o->cov[1] = jra * aa + sgn * ab;
    o->cov[2] = jra * jra * aa + 2.0 * jra * sgn * ab + bb;
    const double H[2][3] = {{0.0, 0.0, -1.0}, {-sgn * ca, -sgn * sa, 0.0}};
    memcpy(o->H, H, sizeof H);
    o->J[0][0] = 1.0;
    o->J[0][1] = 0.0;
    o->J[1][0] = jra;
    o->J[1][1] = sgn;
}

static lloc_bam32_t rad_bam(double a)
{
    int64_t v = llround(wrap(a) / (2.0 * PI) * TWO32);
    if (v >= 2147483648LL) {
        v -= 4294967296LL;
    }
    return (lloc_bam32_t)v;
}

static lloc_fx_mapline_t make_line(double alpha_rad, double r_mm, double sa_mrad, double sr_mm, double corr)
{
    lloc_fx_mapline_t ml;
    memset(&ml, 0, sizeof ml);
    ml.alpha_bam32 = rad_bam(alpha_rad);
    ml.r_mm_q14 = (int32_t)llround(r_mm * 16384.0);
    /* end points: +-1 m along the line from its foot point (clamped inside the format) */
    const double fx = r_mm * cos(alpha_rad), fy = r_mm * sin(alpha_rad);
    const double tx = -sin(alpha_rad) * 1000.0, ty = cos(alpha_rad) * 1000.0;
    ml.p1.x_mm_q14 = (int32_t)llround(fmax(fmin(fx - tx, 131000.0), -131000.0) * 16384.0);
    ml.p1.y_mm_q14 = (int32_t)llround(fmax(fmin(fy - ty, 131000.0), -131000.0) * 16384.0);
    ml.p2.x_mm_q14 = (int32_t)llround(fmax(fmin(fx + tx, 131000.0), -131000.0) * 16384.0);
    ml.p2.y_mm_q14 = (int32_t)llround(fmax(fmin(fy + ty, 131000.0), -131000.0) * 16384.0);
    ml.cov.aa = llround(sa_mrad * sa_mrad * 16777216.0);
    ml.cov.ab = llround(corr * sa_mrad * sr_mm * 16777216.0);
    ml.cov.bb = llround(sr_mm * sr_mm * 16777216.0);
    return ml;
}

static lloc_fx_pose_t make_pose(double x_mm, double y_mm, double th_rad)
{
    lloc_fx_pose_t p;
    p.x_mm_q14 = (int32_t)llround(x_mm * 16384.0);
    p.y_mm_q14 = (int32_t)llround(y_mm * 16384.0);
    p.theta_bam32 = rad_bam(th_rad);
    return p;
}

/* |fixed - reference| of every output, asserted within the named tolerances; returns |d rho| */
static double check_against_ref(const lloc_fx_pose_t *p, const lloc_fx_mapline_t *ml, const lloc_fx_expected_t *e)
{
    ref_t r;
    ref_expected(p, ml, &r);
    const double rho = q14_mm(e->rho_mm_q14);
    if (r.flipped != e->flipped) {
        /* only where rho is within the fixed error of zero: the same line either way */
        assert_true(r.rho < TOL_RHO_FIX_MM && rho < TOL_RHO_FIX_MM);
        return fabs(rho - r.rho);
    }
    assert_true(fabs(wrap(bam_rad(e->psi_bam32) - r.psi)) <= TOL_PSI_RAD);
    assert_near(rho, r.rho, TOL_RHO_FIX_MM);
    for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 3; ++j) {
            assert_near(q30(e->H_q30[i][j]), r.H[i][j], TOL_H);
        }
        for (int j = 0; j < 2; ++j) {
            assert_near(q40(e->J_q40[i][j]), r.J[i][j], TOL_J_MM_PER_MRAD);
        }
    }
    const double scale = sqrt(r.cov[0] * r.cov[2]) + 1e-6;
    assert_near(q24(e->cov.aa), r.cov[0], TOL_COV_REL * scale);
    assert_near(q24(e->cov.ab), r.cov[1], TOL_COV_REL * scale);
    assert_near(q24(e->cov.bb), r.cov[2], TOL_COV_REL * scale + 1e-7);
    return fabs(rho - r.rho);
}

/* against the float build's lloc_ekf_line_expected on the same inputs (converted to m, rad) */
static void check_against_float(const lloc_fx_pose_t *p, const lloc_fx_mapline_t *ml, const lloc_fx_expected_t *e)
{
    lloc_pose_t rp;
    lloc_fx_pose_to_real(p, &rp);
    lloc_segment_t seg;
    lloc_fx_mapline_to_segment(ml, &seg);
    const lloc_real_t x[LLOC_NX] = {rp.x_m, rp.y_m, rp.theta_rad};
    lloc_nline_t fl;
    lloc_real_t H[2][LLOC_NX];
    lloc_ekf_line_expected(x, &seg.line, &fl, H);
    lloc_nline_t got;
    lloc_real_t gH[2][3];
    lloc_fx_expected_to_real(e, &got, gH);
    if ((double)fl.dist_m * 1000.0 < TOL_RHO_FLOAT_MM) {
        return;  /* a line through the robot: the normal's side is float rounding */
    }
    assert_true(fabs(wrap((double)got.angle_rad - (double)fl.angle_rad)) <= TOL_PSI_FLOAT_RAD);
    assert_near((double)got.dist_m * 1000.0, (double)fl.dist_m * 1000.0, TOL_RHO_FLOAT_MM);
    for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 3; ++j) {
            assert_near(gH[i][j], H[i][j], 1e-6);
        }
    }
    const double scale = sqrt((double)fl.cov.aa * (double)fl.cov.bb);
    assert_near(got.cov.aa, fl.cov.aa, TOL_COV_FLOAT_REL * scale);
    assert_near(got.cov.ab, fl.cov.ab, TOL_COV_FLOAT_REL * scale);
    assert_near(got.cov.bb, fl.cov.bb, TOL_COV_FLOAT_REL * scale);
}

static void test_random_poses_and_lines(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 16u);
    double worst = 0.0;
    unsigned n_flip = 0;
    for (int k = 0; k < N_RANDOM; ++k) {
        /* rooms to buildings: the pose and r within 20 m (every 10th: 45 m and 60 m, rho up to
         * 124 m, near the format's 131 m), any heading */
        const bool wide = (k % 10 == 0);
        const double span = wide ? 45000.0 : 20000.0;
        const lloc_fx_pose_t p = make_pose(lloc_rng_range(&rng, -span, span), lloc_rng_range(&rng, -span, span),
                                           lloc_rng_range(&rng, -PI, PI));
        const lloc_fx_mapline_t ml = make_line(lloc_rng_range(&rng, -PI, PI), lloc_rng_range(&rng, 0.0, wide ? 60000.0 : span),
                                               lloc_rng_range(&rng, 0.1, 50.0), lloc_rng_range(&rng, 1.0, 100.0),
                                               lloc_rng_range(&rng, -0.95, 0.95));
        lloc_fx_expected_t e;
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        assert_int_equal(lloc_map_fx_line_robot_st(&p, &ml, &e, &fx), LLOC_OK);
        assert_int_equal(fx.n_overflow, 0);
        const double d = check_against_ref(&p, &ml, &e);
        worst = d > worst ? d : worst;
        n_flip += e.flipped;
        if (!wide) {
            check_against_float(&p, &ml, &e);
        }
    }
    printf("map_fx: %d random pose/line pairs (%u flipped): worst |rho - double| %.3g mm\n", N_RANDOM, n_flip, worst);
    assert_true(n_flip > N_RANDOM / 5);  /* both sides exercised */
}

static void test_flip_convention(void **state)
{
    (void)state;
    /* the wall x = 2 m (alpha 0, r 2000 mm) seen from x = 5 m: the robot is beyond it */
    const lloc_fx_pose_t p = make_pose(5000.0, 0.0, 0.3);
    const lloc_fx_mapline_t ml = make_line(0.0, 2000.0, 5.0, 20.0, 0.5);
    lloc_fx_expected_t e;
    assert_int_equal(lloc_map_fx_line_robot(&p, &ml, &e), LLOC_OK);
    assert_int_equal(e.flipped, 1);
    assert_near(q14_mm(e.rho_mm_q14), 3000.0, 1e-9);
    assert_true(fabs(wrap(bam_rad(e.psi_bam32) - (PI - 0.3))) < 1e-8);
    assert_int_equal(e.H_q30[1][0], LLOC_Q30_ONE);   /* -sgn cos(0) with sgn = -1 */
    assert_int_equal(e.H_q30[0][2], -LLOC_Q30_ONE);
    assert_int_equal(e.J_q40[1][1], -((int64_t)1 << 40));
    /* cov.ab = jr aa - ab with jr = -(x sin 0 - y cos 0)/1000 = 0 here */
    assert_true(e.cov.ab == -ml.cov.ab);
    (void)check_against_ref(&p, &ml, &e);
    /* the same wall from x = 1 m: not flipped, the signs the other way */
    const lloc_fx_pose_t p2 = make_pose(1000.0, 500.0, 0.3);
    assert_int_equal(lloc_map_fx_line_robot(&p2, &ml, &e), LLOC_OK);
    assert_int_equal(e.flipped, 0);
    assert_int_equal(e.H_q30[1][0], -LLOC_Q30_ONE);
    assert_int_equal(e.J_q40[1][1], (int64_t)1 << 40);
    (void)check_against_ref(&p2, &ml, &e);
}

static void test_lines_through_the_robot(void **state)
{
    (void)state;
    /* alpha 0 (cos exactly 1, sin 0): r = x gives rho exactly 0, not flipped (rho < 0 flips) */
    const lloc_fx_pose_t p = make_pose(1234.5, -777.0, 1.0);
    lloc_fx_mapline_t ml = make_line(0.0, 1234.5, 5.0, 20.0, 0.0);
    lloc_fx_expected_t e;
    assert_int_equal(lloc_map_fx_line_robot(&p, &ml, &e), LLOC_OK);
    assert_int_equal(e.rho_mm_q14, 0);
    assert_int_equal(e.flipped, 0);
    assert_int_equal(e.psi_bam32, lloc_fx_angle_sub(0, p.theta_bam32));
    /* one unit less of r: rho = -2^-14 mm exactly, flipped to +1 unit, psi + pi */
    ml.r_mm_q14 -= 1;
    assert_int_equal(lloc_map_fx_line_robot(&p, &ml, &e), LLOC_OK);
    assert_int_equal(e.rho_mm_q14, 1);
    assert_int_equal(e.flipped, 1);
    assert_int_equal(e.psi_bam32, lloc_fx_angle_add(lloc_fx_angle_sub(0, p.theta_bam32), LLOC_BAM32_MIN));
    /* random lines through random poses: rho within the fixed error of 0, either side, and the
     * rest (H, J, cov) as the reference of the side taken */
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 7u);
    for (int k = 0; k < 2000; ++k) {
        const lloc_fx_pose_t q = make_pose(lloc_rng_range(&rng, -30000.0, 30000.0),
                                           lloc_rng_range(&rng, -30000.0, 30000.0), lloc_rng_range(&rng, -PI, PI));
        const double a = lloc_rng_range(&rng, -PI, PI);
        const double r = q14_mm(q.x_mm_q14) * cos(a) + q14_mm(q.y_mm_q14) * sin(a);
        const lloc_fx_mapline_t l = make_line(r >= 0.0 ? a : a + PI, fabs(r), 1.0, 10.0, 0.2);
        assert_int_equal(lloc_map_fx_line_robot(&q, &l, &e), LLOC_OK);
        assert_true(q14_mm(e.rho_mm_q14) < 1e-3);
        (void)check_against_ref(&q, &l, &e);
    }
}

static void test_world_limit_overflow_counted(void **state)
{
    (void)state;
    lloc_fx_expected_t e;
    lloc_fx_stats_t fx;
    /* near the corner of the fixed world, the wall x = 128.5 m 1.5 m away: fits, as the reference */
    const lloc_fx_pose_t p = make_pose(130000.0, -130000.0, -2.0);
    const lloc_fx_mapline_t near = make_line(0.0, 128500.0, 2.0, 10.0, 0.3);
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_line_robot_st(&p, &near, &e, &fx), LLOC_OK);
    assert_int_equal(fx.n_overflow, 0);
    (void)check_against_ref(&p, &near, &e);
    assert_int_equal(e.flipped, 1);
    assert_near(q14_mm(e.rho_mm_q14), 1500.0, 1e-9);
    assert_near(q40(e.J_q40[1][0]), -130.0, 1e-9);  /* -(x sin 0 - y cos 0) / 1000 mm/mrad */
    /* a wall 100 m from the origin on the far side: rho = 100 + 184 m, beyond Q18.14's 131 m:
     * saturated at the top (not wrapped to a small or negative value), counted, LLOC_ERR_OVERFLOW */
    const lloc_fx_mapline_t far = make_line(3.0 * PI / 4.0, 100000.0, 2.0, 10.0, 0.3);
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_line_robot_st(&p, &far, &e, &fx), LLOC_ERR_OVERFLOW);
    assert_int_equal(fx.n_overflow, 1);
    assert_int_equal(e.rho_mm_q14, INT32_MAX);
    assert_int_equal(e.flipped, 0);
    /* the plain call reports it too */
    assert_int_equal(lloc_map_fx_line_robot(&p, &far, &e), LLOC_ERR_OVERFLOW);
    /* the extreme values the types hold: products exact, no wrap anywhere */
    const lloc_fx_pose_t pmax = {INT32_MIN, INT32_MIN, 0};
    lloc_fx_mapline_t lmax = near;
    lmax.alpha_bam32 = LLOC_BAM32_MIN;  /* normal -x: rho = r + x = (2^31 - 1) - 2^31 units */
    lmax.r_mm_q14 = INT32_MAX;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_line_robot_st(&pmax, &lmax, &e, &fx), LLOC_OK);
    assert_int_equal(e.rho_mm_q14, 1);
    assert_int_equal(e.flipped, 1);
    /* a map covariance so large that the carried one leaves Q40.24 (jr = 100 mm/mrad,
     * jr^2 aa = 1e4 aa): saturated and counted, not wrapped */
    const lloc_fx_pose_t p100 = make_pose(100000.0, 0.0, 0.0);
    lloc_fx_mapline_t huge = make_line(PI / 2.0, 1000.0, 2.0, 10.0, 0.0);
    huge.cov.aa = LLOC_FX_I64_MAX / 2;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_line_robot_st(&p100, &huge, &e, &fx), LLOC_ERR_OVERFLOW);
    assert_true(fx.n_overflow >= 1u);
    assert_true(e.cov.bb == LLOC_FX_I64_MAX);
    assert_true(e.cov.ab == LLOC_FX_I64_MAX);
    /* NULL */
    assert_int_equal(lloc_map_fx_line_robot(NULL, &near, &e), LLOC_ERR_ARG);
    assert_int_equal(lloc_map_fx_line_robot(&p, NULL, &e), LLOC_ERR_ARG);
    assert_int_equal(lloc_map_fx_line_robot(&p, &near, NULL), LLOC_ERR_ARG);
}

static void test_map_storage_rules(void **state)
{
    (void)state;
    static lloc_fx_map_t m;
    lloc_map_fx_init(&m);
    lloc_fx_mapline_t ok = make_line(0.5, 3000.0, 2.0, 10.0, 0.3);
    assert_int_equal(lloc_map_fx_add(&m, &ok), LLOC_OK);
    lloc_fx_mapline_t bad = ok;
    bad.r_mm_q14 = -1;
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_ERR_DEGENERATE);
    bad = ok;
    bad.p2 = bad.p1;
    bad.p2.x_mm_q14 += 9 * LLOC_Q14_ONE;  /* 9 mm: too short */
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_ERR_DEGENERATE);
    bad.p2.x_mm_q14 += LLOC_Q14_ONE;      /* 10 mm: long enough */
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_OK);
    bad = ok;
    bad.cov.ab = bad.cov.aa + bad.cov.bb;  /* |corr| > 1 */
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_ERR_DEGENERATE);
    bad = ok;
    bad.cov.aa = -1;
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_ERR_DEGENERATE);
    /* rank 1 (corr 1), rounded: kept as the real build keeps it */
    bad = make_line(0.5, 3000.0, 2.0, 10.0, 1.0);
    assert_int_equal(lloc_map_fx_add(&m, &bad), LLOC_OK);
    assert_int_equal(m.rejected_invalid, 4);
    while (m.n < LLOC_CFG_MAP_STORE_LINES) {
        assert_int_equal(lloc_map_fx_add(&m, &ok), LLOC_OK);
    }
    assert_int_equal(lloc_map_fx_add(&m, &ok), LLOC_ERR_FULL);
    assert_int_equal(m.rejected_full, 1);
    static lloc_fx_mapline_t ext[3];
    ext[0] = ok;
    ext[1] = ok;
    ext[2] = ok;
    assert_int_equal(lloc_map_fx_attach(&m, ext, 3u), LLOC_OK);
    assert_int_equal(m.n, 3);
    assert_ptr_equal(lloc_map_fx_lines(&m), ext);
    assert_int_equal(lloc_map_fx_add(&m, &ok), LLOC_ERR_STATE);
    ext[1].r_mm_q14 = -5;
    assert_int_equal(lloc_map_fx_attach(&m, ext, 3u), LLOC_ERR_DEGENERATE);
    assert_int_equal(lloc_map_fx_attach(&m, ext, LLOC_CFG_MAX_MAP_LINES + 1u), LLOC_ERR_RANGE);
    assert_int_equal(lloc_map_fx_attach(NULL, ext, 1u), LLOC_ERR_ARG);
    assert_false(lloc_map_fx_line_valid(NULL));
}

static void test_conversions_from_real(void **state)
{
    (void)state;
    static lloc_map_t rm;
    static lloc_fx_map_t fm;
    lloc_map_init(&rm);
    const lloc_point_t a = {LLOC_R(-1.0), LLOC_R(2.0)}, b = {LLOC_R(4.0), LLOC_R(2.5)};
    lloc_segment_t s;
    memset(&s, 0, sizeof s);
    s.p1 = a;
    s.p2 = b;
    assert_int_equal(lloc_map_line_from_survey(&a, &b, LLOC_R(0.02), LLOC_R(0.005), &s.line), LLOC_OK);
    assert_int_equal(lloc_map_add(&rm, &s), LLOC_OK);
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_from_real(&rm, &fm, &fx), LLOC_OK);
    assert_int_equal(fm.n, 1);
    lloc_segment_t back;
    lloc_fx_mapline_to_segment(&fm.store[0], &back);
    const lloc_segment_t *o = &lloc_map_lines(&rm)[0];
    assert_near(back.p2.x_m, o->p2.x_m, 1e-6);
    assert_near(back.line.angle_rad, o->line.angle_rad, 1e-6);
    assert_near(back.line.dist_m, o->line.dist_m, 1e-6);
    assert_near(back.line.cov.aa, o->line.cov.aa, 1e-6 * o->line.cov.aa);
    assert_near(back.line.cov.bb, o->line.cov.bb, 1e-6 * o->line.cov.bb);
    /* a pose and P */
    const lloc_pose_t rp = {LLOC_R(12.5), LLOC_R(-3.25), LLOC_R(2.0)};
    lloc_fx_pose_t fp;
    assert_int_equal(lloc_fx_pose_from_real(&rp, &fp, &fx), LLOC_OK);
    assert_int_equal(fp.x_mm_q14, 12500 * LLOC_Q14_ONE);
    const lloc_pose_t far = {LLOC_R(132.0), LLOC_R(0.0), LLOC_R(0.0)};
    assert_int_equal(lloc_fx_pose_from_real(&far, &fp, &fx), LLOC_ERR_OVERFLOW);
    assert_int_equal(fp.x_mm_q14, INT32_MAX);
    const lloc_pose_t nan = {LLOC_R(NAN), LLOC_R(0.0), LLOC_R(0.0)};
    assert_int_equal(lloc_fx_pose_from_real(&nan, &fp, NULL), LLOC_ERR_NONFINITE);
    const lloc_real_t P[9] = {LLOC_R(1e-4), LLOC_R(2e-5), LLOC_R(1e-6), LLOC_R(2e-5), LLOC_R(4e-4), LLOC_R(0.0),
                              LLOC_R(1e-6), LLOC_R(0.0), LLOC_R(3e-4)};
    lloc_q40_24_t Pq[3][3];
    assert_int_equal(lloc_fx_cov3_from_real(P, Pq, NULL), LLOC_OK);
    assert_near(q24(Pq[0][0]), 100.0, 1e-4);  /* 1e-4 m^2 = 100 mm^2 */
    assert_near(q24(Pq[2][2]), 300.0, 1e-4);  /* 3e-4 rad^2 = 300 mrad^2 */
    lloc_real_t Pb[9];
    lloc_fx_cov3_to_real((const lloc_q40_24_t(*)[3])Pq, Pb);  /* C11: no implicit const on an array of arrays */
    assert_near(Pb[1], P[1], 1e-9);
    /* anchored maps carry their anchor */
    rm.anchor.on = 1u;
    rm.anchor.pose = rp;
    memcpy(rm.anchor.P, P, sizeof P);
    assert_int_equal(lloc_map_fx_from_real(&rm, &fm, NULL), LLOC_OK);
    assert_int_equal(fm.anchor_on, 1);
    assert_int_equal(fm.anchor_P[1][1], Pq[1][1]);
    /* a map beyond the fixed world is refused, the fixed map left empty */
    rm.anchor.on = 0u;
    rm.store[0].p2.x_m = LLOC_R(140.0);
    assert_int_equal(lloc_map_fx_from_real(&rm, &fm, NULL), LLOC_ERR_OVERFLOW);
    assert_int_equal(fm.n, 0);
}

/* ---- a map row as float32 bit patterns (map_store.h's upload stream) ----------------------- */

static uint32_t f32_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

static void test_row_f32_decoded_with_integers(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 32u);
    const double bam_per_rad = 4294967296.0 / (2.0 * PI);
    int n_ok = 0;
    for (int k = 0; k < 20000; ++k) {
        /* walls within +-120 m, any alpha within +-3 turns, r of either sign, covariances of any scale */
        const double cx = lloc_rng_range(&rng, -120.0, 120.0), cy = lloc_rng_range(&rng, -120.0, 120.0);
        const double d = lloc_rng_range(&rng, -PI, PI), half = lloc_rng_range(&rng, 0.01, 5.0);
        const double sa = pow(10.0, lloc_rng_range(&rng, -5.0, 0.0)), sr = pow(10.0, lloc_rng_range(&rng, -4.0, 0.5));
        const float row[9] = {(float)(cx - half * cos(d)), (float)(cy - half * sin(d)), (float)(cx + half * cos(d)),
                              (float)(cy + half * sin(d)), (float)lloc_rng_range(&rng, -19.0, 19.0),
                              (float)lloc_rng_range(&rng, -120.0, 120.0), (float)(sa * sa),
                              (float)(lloc_rng_range(&rng, -0.9, 0.9) * sa * sr), (float)(sr * sr)};
        uint32_t bits[9];
        for (int i = 0; i < 9; ++i) {
            bits[i] = f32_bits(row[i]);
        }
        lloc_fx_mapline_t ml;
        lloc_fx_stats_t fx;
        lloc_fx_stats_reset(&fx);
        const lloc_status_t rc = lloc_map_fx_line_from_row_f32(bits, &ml, &fx);
        assert_int_equal(rc, LLOC_OK);
        assert_int_equal(fx.n_overflow, 0);
        /* the exact scalings, in double (exact: 24-bit values times 14-bit constants) */
        const bool flip = row[5] < 0.0f;
        assert_int_equal(ml.p1.x_mm_q14, llround((double)row[0] * 16384000.0));
        assert_int_equal(ml.p2.y_mm_q14, llround((double)row[3] * 16384000.0));
        assert_int_equal(ml.r_mm_q14, llround(fabs((double)row[5]) * 16384000.0));
        assert_true(ml.cov.aa == llround((double)row[6] * 16777216.0e6));
        assert_true(ml.cov.ab == (flip ? -1 : 1) * llround((double)row[7] * 16777216.0e6));
        assert_true(ml.cov.bb == llround((double)row[8] * 16777216.0e6));
        /* alpha: within one BAM32 unit of the exact value, modulo the turn, pi added for the flip */
        const double want = fmod((double)row[4] * bam_per_rad + (flip ? 2147483648.0 : 0.0), 4294967296.0);
        double got = fmod((double)(uint32_t)ml.alpha_bam32 - want, 4294967296.0);
        got = got > 2147483648.0 ? got - 4294967296.0 : (got < -2147483648.0 ? got + 4294967296.0 : got);
        assert_true(fabs(got) <= 1.0);
        n_ok++;
    }
    printf("map rows: %d float32 rows decoded with integers, exact (alpha within 1 BAM32 unit)\n", n_ok);
    /* the statuses of lloc_map_segment_from_row */
    float row[9] = {1.0f, 2.0f, 4.0f, 2.0f, 1.5707964f, 2.0f, 1e-4f, 0.0f, 1e-4f};
    uint32_t bits[9];
    for (int i = 0; i < 9; ++i) {
        bits[i] = f32_bits(row[i]);
    }
    lloc_fx_mapline_t ml;
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_OK);
    assert_true(llabs((long long)ml.alpha_bam32 - LLOC_BAM32_QUARTER) <= 41);  /* float's pi/2: half an ulp, 41 units */
    bits[7] = f32_bits(NAN);
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_ERR_NONFINITE);
    bits[7] = f32_bits(INFINITY);
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_ERR_NONFINITE);
    bits[7] = f32_bits(2e-4f);  /* |corr| = 2: not PSD */
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_ERR_DEGENERATE);
    bits[7] = f32_bits(0.0f);
    bits[2] = f32_bits(1.005f);  /* 5 mm long */
    bits[3] = f32_bits(2.0f);
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_ERR_DEGENERATE);
    bits[2] = f32_bits(140.0f);  /* beyond the fixed world */
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, &fx), LLOC_ERR_OVERFLOW);
    assert_int_equal(fx.n_overflow, 1);
    bits[2] = f32_bits(4.0f);
    bits[4] = f32_bits(70.0f);  /* |alpha| >= 64 rad */
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_ERR_OVERFLOW);
    bits[4] = f32_bits(1e-40f);  /* a subnormal alpha: 0 */
    assert_int_equal(lloc_map_fx_line_from_row_f32(bits, &ml, NULL), LLOC_OK);
    assert_int_equal(ml.alpha_bam32, 0);
    assert_int_equal(lloc_map_fx_line_from_row_f32(NULL, &ml, NULL), LLOC_ERR_ARG);
}

/* ---- the helpers the EKF and the matcher share (lloc_map_fx_cov2_psd, _cov2_add, _seg_cov) ---- */

__extension__ typedef __int128 prv_i128_t;
__extension__ typedef unsigned __int128 prv_u128_t;

/* the shared deterministic generator (support/test_util.h), one stream for these tests */
static lloc_rng_t g_cov_rng = {0x9E3779B97F4A7C15u};
static uint64_t cov_rand(void) { return lloc_rng_u64(&g_cov_rng); }

/* round(x k / 2^s) half away from zero, saturated to int64 (the reference, in __int128) */
static int64_t ref_mul_shr(int64_t x, int64_t k, unsigned s, unsigned *sat)
{
    const prv_i128_t p = (prv_i128_t)x * k;
    const prv_i128_t m = p < 0 ? -p : p;
    prv_i128_t q = (m + ((prv_i128_t)1 << (s - 1u))) >> s;
    q = p < 0 ? -q : q;
    if (q > INT64_MAX || q < INT64_MIN) {
        ++*sat;
        return q > 0 ? INT64_MAX : INT64_MIN;
    }
    return (int64_t)q;
}

static void test_shared_cov_helpers(void **state)
{
    (void)state;
    /* the PSD rule ab^2 <= aa bb (1 + 2^-16), at its edge: aa bb = 2^32 2^32, the bound 2^64 + 2^48 */
    const int64_t e32 = (int64_t)1 << 32;
    lloc_fx_cov2_t c = {e32, 4295000063, e32};  /* floor(sqrt(2^64 + 2^48)): on the edge, inside */
    assert_true(lloc_map_fx_cov2_psd(&c));
    c.ab = 4295000064;  /* its square above 2^64 + 2^48 */
    assert_false(lloc_map_fx_cov2_psd(&c));
    c.ab = -4295000064;
    assert_false(lloc_map_fx_cov2_psd(&c));
    c.ab = -4295000063;
    assert_true(lloc_map_fx_cov2_psd(&c));
    c.ab = 0;
    c.aa = -1;
    assert_false(lloc_map_fx_cov2_psd(&c));
    c.aa = e32;
    c.bb = -1;
    assert_false(lloc_map_fx_cov2_psd(&c));
    c.aa = INT64_MAX;
    c.bb = INT64_MAX;
    c.ab = INT64_MIN;  /* 2^126 <= (2^63 - 1)^2 (1 + 2^-16): the magnitude 2^63 is exact */
    assert_true(lloc_map_fx_cov2_psd(&c));
    c.aa = (int64_t)1 << 62;
    c.bb = (int64_t)1 << 62;
    assert_false(lloc_map_fx_cov2_psd(&c));  /* 2^126 > 2^124 (1 + 2^-16) */
    /* random covariances against the rule in __int128 (aa bb + floor(aa bb / 2^16) >= ab^2) */
    for (int i = 0; i < 200000; ++i) {
        const unsigned sh = (unsigned)(cov_rand() % 63u);
        lloc_fx_cov2_t r = {(int64_t)(cov_rand() >> (1u + sh)), (int64_t)(cov_rand() >> (1u + sh)),
                            (int64_t)(cov_rand() >> (1u + sh))};
        r.ab = (cov_rand() & 1u) != 0u ? -r.ab : r.ab;
        const prv_u128_t p = (prv_u128_t)(uint64_t)r.aa * (uint64_t)r.bb;
        const prv_u128_t q = (prv_u128_t)((prv_i128_t)r.ab * r.ab);
        assert_int_equal(lloc_map_fx_cov2_psd(&r), p + (p >> 16) >= q);
    }
    /* the sum: entry by entry, each saturation counted once */
    lloc_fx_stats_t st;
    lloc_fx_stats_reset(&st);
    lloc_fx_cov2_t acc = {INT64_MAX - 1, -5, INT64_MIN + 2};
    const lloc_fx_cov2_t b = {2, 7, -3};
    lloc_map_fx_cov2_add(&acc, &b, &st);
    assert_true(acc.aa == INT64_MAX && acc.ab == 2 && acc.bb == INT64_MIN);
    assert_int_equal(st.n_overflow, 2);
    /* a segment's covariance in Q40.24 milli-units against the exact quotients */
    for (int i = 0; i < 200000; ++i) {
        lloc_fx_segment_t seg;
        (void)memset(&seg, 0, sizeof seg);
        const unsigned sh = (unsigned)(cov_rand() % 64u);
        seg.cov_psi2_q50 = (int64_t)(cov_rand() >> sh) * ((cov_rand() & 1u) != 0u ? -1 : 1);
        seg.cov_psi_rho_q40 = (int64_t)(cov_rand() >> sh) * ((cov_rand() & 1u) != 0u ? -1 : 1);
        seg.cov_rho2_q28 = (int64_t)(cov_rand() >> (1u + sh % 63u));
        unsigned sat = 0u;
        const int64_t aa = ref_mul_shr(seg.cov_psi2_q50, 1000000, 26u, &sat);
        const int64_t ab = ref_mul_shr(seg.cov_psi_rho_q40, 1000, 16u, &sat);
        const int64_t bb = ref_mul_shr(seg.cov_rho2_q28, 1, 4u, &sat);
        lloc_fx_cov2_t out;
        lloc_fx_stats_reset(&st);
        lloc_map_fx_seg_cov(&seg, &out, &st);
        assert_true(out.aa == aa && out.ab == ab && out.bb == bb);
        assert_int_equal(st.n_overflow, sat);
    }
}

/* a b + c d against __int128, modulo 2^128 (the limits included: INT64_MIN^2 + INT64_MIN^2 wraps
 * to -2^127 as the sum of the two 128-bit products does) */
static void check_dot2(int64_t a, int64_t b, int64_t c, int64_t d)
{
    const prv_u128_t ref = (prv_u128_t)((prv_i128_t)a * b) + (prv_u128_t)((prv_i128_t)c * d);
    const lloc_fx_i128_t r = lloc_map_fx_dot2(a, b, c, d);
    assert_true(r.hi == (uint64_t)(ref >> 64) && r.lo == (uint64_t)ref);
}

static void test_dot2(void **state)
{
    (void)state;
    const int64_t edge[] = {0, 1, -1, 2, -2, INT32_MAX, INT32_MIN, (int64_t)1 << 32, -((int64_t)1 << 32),
                            INT64_MAX, INT64_MIN, INT64_MAX - 1, INT64_MIN + 1};
    const size_t n = sizeof edge / sizeof edge[0];
    for (size_t i = 0; i < n; ++i) {
        for (size_t j = 0; j < n; ++j) {
            for (size_t k = 0; k < n; ++k) {
                for (size_t l = 0; l < n; ++l) {
                    check_dot2(edge[i], edge[j], edge[k], edge[l]);
                }
            }
        }
    }
    for (int i = 0; i < 400000; ++i) {
        int64_t v[4];
        for (size_t q = 0; q < 4u; ++q) {
            v[q] = (int64_t)(cov_rand() >> (cov_rand() % 64u));
            v[q] = (cov_rand() & 1u) != 0u ? -v[q] - 1 : v[q];
        }
        check_dot2(v[0], v[1], v[2], v[3]);
    }
}

/* round(v / 2^s), halves away from zero, in __int128 (lloc_fx_rshr64's rule, s in 0..63) */
static int64_t ref_round_shr(prv_i128_t v, unsigned s)
{
    if (s == 0u) {
        return (int64_t)v;
    }
    const prv_i128_t m = v < 0 ? -v : v;
    const prv_i128_t r = (m + ((prv_i128_t)1 << (s - 1u))) >> s;
    return (int64_t)(v < 0 ? -r : r);
}

static int32_t ref_sat32(prv_i128_t v, unsigned *sat)
{
    if (v > INT32_MAX || v < INT32_MIN) {
        ++*sat;
        return v > 0 ? INT32_MAX : INT32_MIN;
    }
    return (int32_t)v;
}

/* the rotation (c x - s y, s x + c y) / 2^sh and the point of a frame in the world against
 * __int128, at the callers' bounds (|c|, |s| <= 2^30, |x|, |y| < 2^32) and their edges */
static void test_rot_and_to_world(void **state)
{
    (void)state;
    const int64_t e32 = ((int64_t)1 << 32) - 1;
    for (int i = 0; i < 400000; ++i) {
        lloc_q2_30_t cs[2];
        for (size_t q = 0; q < 2u; ++q) {
            cs[q] = (int32_t)(cov_rand() % ((1u << 31) + 1u)) - (int32_t)(1 << 30);  /* [-2^30, 2^30] */
        }
        if (i < 4) {  /* the extremes */
            cs[0] = (i & 1) != 0 ? LLOC_Q30_ONE : -LLOC_Q30_ONE;
            cs[1] = (i & 2) != 0 ? LLOC_Q30_ONE : -LLOC_Q30_ONE;
        }
        const unsigned shs[4] = {0u, 29u, 30u, 31u};  /* the callers' 0 (unrounded), 30 and 31, and 29 */
        const unsigned sh = shs[cov_rand() % 4u];
        int64_t x = (int64_t)(cov_rand() % (2u * (uint64_t)e32 + 1u)) - e32;
        int64_t y = (int64_t)(cov_rand() % (2u * (uint64_t)e32 + 1u)) - e32;
        if (i < 8) {
            x = (i & 1) != 0 ? e32 : -e32;
            y = (i & 4) != 0 ? e32 : -e32;
        }
        int64_t r[2];
        lloc_map_fx_rot(cs[0], cs[1], x, y, sh, r);
        const int64_t rx = ref_round_shr((prv_i128_t)cs[0] * x - (prv_i128_t)cs[1] * y, sh);
        const int64_t ry = ref_round_shr((prv_i128_t)cs[1] * x + (prv_i128_t)cs[0] * y, sh);
        assert_true(r[0] == rx && r[1] == ry);
        lloc_fx_pose_t pose;
        (void)memset(&pose, 0, sizeof pose);
        pose.x_mm_q14 = (int32_t)(uint32_t)cov_rand();
        pose.y_mm_q14 = (int32_t)(uint32_t)cov_rand();
        lloc_fx_point_t p;
        lloc_fx_stats_t st;
        lloc_fx_stats_reset(&st);
        lloc_map_fx_to_world(&pose, cs[0], cs[1], x, y, sh, &p, &st);
        unsigned sat = 0u;
        const int32_t wx = ref_sat32((prv_i128_t)pose.x_mm_q14 + rx, &sat);
        const int32_t wy = ref_sat32((prv_i128_t)pose.y_mm_q14 + ry, &sat);
        assert_true(p.x_mm_q14 == wx && p.y_mm_q14 == wy);
        assert_int_equal(st.n_overflow, sat);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_random_poses_and_lines),
        cmocka_unit_test(test_flip_convention),
        cmocka_unit_test(test_lines_through_the_robot),
        cmocka_unit_test(test_world_limit_overflow_counted),
        cmocka_unit_test(test_map_storage_rules),
        cmocka_unit_test(test_conversions_from_real),
        cmocka_unit_test(test_row_f32_decoded_with_integers),
        cmocka_unit_test(test_shared_cov_helpers),
        cmocka_unit_test(test_dot2),
        cmocka_unit_test(test_rot_and_to_world),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
