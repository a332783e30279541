/* Segments between frames and the first-scan map in fixed point (map_fx_build.h): the rigid transform
 * against a double reference of the same equations on the same fixed inputs (random segments and
 * poses, flips, both rotations), the format conversion to a map line, overflow near the +-131 m
 * world reported and never wrapped, and the anchored build (lines, anchor, symmetrised P, the empty
 * and the NULL cases). */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>

#include "lineloc/map_fx_build.h"

#define PI 3.14159265358979323846
#define TWO32 4294967296.0
#define N_RANDOM 20000
#define TOL_PSI_RAD 1.0e-9      /* psi + theta in BAM32: exact; the reference's double rounding */
#define TOL_MM 2.0e-4           /* sin/cos 7.5e-10 x 130 m + two roundings of 2^-14 mm */
#define TOL_COV_REL 2.0e-6      /* of sqrt(aa' bb') */

static double bam_rad(lloc_bam32_t a) { return (double)a * (2.0 * PI / TWO32); }
static double q14(int64_t v) { return (double)v / 16384.0; }
static double qf(int64_t v, int f) { return ldexp((double)v, -f); }
static double urand(double lo, double hi) { return lo + (hi - lo) * ((double)rand() / (double)RAND_MAX); }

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

static lloc_fx_segment_t random_segment(void)
{
    lloc_fx_segment_t s;
    memset(&s, 0, sizeof s);
    const double psi = urand(-PI, PI);
    const double rho = urand(0.0, 8000.0);
    const double t1 = urand(-4000.0, 4000.0);
    const double t2 = t1 + urand(50.0, 4000.0);
    const double c = cos(psi);
    const double sn = sin(psi);
    s.p1.x_mm_q14 = (int32_t)lround((rho * c - t1 * sn) * 16384.0);
    s.p1.y_mm_q14 = (int32_t)lround((rho * sn + t1 * c) * 16384.0);
    s.p2.x_mm_q14 = (int32_t)lround((rho * c - t2 * sn) * 16384.0);
    s.p2.y_mm_q14 = (int32_t)lround((rho * sn + t2 * c) * 16384.0);
    s.psi_bam32 = (lloc_bam32_t)llround(psi / (2.0 * PI) * TWO32 * 0.999999);
    s.rho_mm_q14 = (int32_t)lround(rho * 16384.0);
    const double sa = urand(1e-4, 1e-2);   /* rad */
    const double sr = urand(0.5, 20.0);    /* mm */
    const double corr = urand(-0.9, 0.9);
    s.cov_psi2_q50 = (int64_t)llround(ldexp(sa * sa, 50));
    s.cov_psi_rho_q40 = (int64_t)llround(ldexp(corr * sa * sr, 40));
    s.cov_rho2_q28 = (int64_t)llround(ldexp(sr * sr, 28));
    s.dpsi_db_q40 = (int64_t)llround(ldexp(urand(-1e-3, 1e-3), 40));
    s.drho_db_q30 = (int64_t)llround(ldexp(urand(0.5, 1.0), 30));
    s.n_points = 40u;
    return s;
}

static void check_rigid(const lloc_fx_segment_t *s, const lloc_fx_pose_t *p)
{
    lloc_fx_segment_t w;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_fx_segment_rigid(s, p, &w, &fx), LLOC_OK);
    assert_int_equal(fx.n_overflow, 0);
    const double th = bam_rad(p->theta_bam32);
    const double x = q14(p->x_mm_q14);
    const double y = q14(p->y_mm_q14);
    const double c = cos(th);
    const double sn = sin(th);
    /* end points */
    assert_true(fabs(q14(w.p1.x_mm_q14) - (c * q14(s->p1.x_mm_q14) - sn * q14(s->p1.y_mm_q14) + x)) < TOL_MM);
    assert_true(fabs(q14(w.p1.y_mm_q14) - (sn * q14(s->p1.x_mm_q14) + c * q14(s->p1.y_mm_q14) + y)) < TOL_MM);
    assert_true(fabs(q14(w.p2.x_mm_q14) - (c * q14(s->p2.x_mm_q14) - sn * q14(s->p2.y_mm_q14) + x)) < TOL_MM);
    /* the line (map.c's lloc_map_segment_to_world) */
    const double alpha = bam_rad(s->psi_bam32) + th;
    const double r = q14(s->rho_mm_q14) + x * cos(alpha) + y * sin(alpha);
    const double k = -x * sin(alpha) + y * cos(alpha);
    const double sg = r < 0.0 ? -1.0 : 1.0;
    assert_true(fabs(wrap(bam_rad(w.psi_bam32) - (r < 0.0 ? alpha + PI : alpha))) < TOL_PSI_RAD);
    assert_true(fabs(q14(w.rho_mm_q14) - fabs(r)) < TOL_MM);
    const double aa = qf(s->cov_psi2_q50, 50);
    const double ab = qf(s->cov_psi_rho_q40, 40);
    const double bb = qf(s->cov_rho2_q28, 28);
    const double raa = aa;
    const double rab = sg * (k * aa + ab);
    const double rbb = k * k * aa + 2.0 * k * ab + bb;
    const double scale = sqrt(raa * rbb);
    assert_true(fabs(qf(w.cov_psi2_q50, 50) - raa) <= TOL_COV_REL * scale);
    assert_true(fabs(qf(w.cov_psi_rho_q40, 40) - rab) <= TOL_COV_REL * scale);
    /* var rho' ~ k^2 aa far from the origin: the sin/cos error (7.5e-10) of k is relative to it */
    /* the sin/cos error (7.5e-10 each) makes k off by dk <= 1.5e-9 (|x| + |y|), which moves
     * var rho' by dk (2 |k| aa + 2 |ab|) */
    const double dk = 1.5e-9 * (fabs(x) + fabs(y)) + 1e-9;
    const double tol_bb = dk * (2.0 * fabs(k) * aa + 2.0 * fabs(ab)) + 1e-9 * rbb + 1e-7;
    assert_true(fabs(qf(w.cov_rho2_q28, 28) - rbb) <= tol_bb);
    const double db = sg * (k * qf(s->dpsi_db_q40, 40) + qf(s->drho_db_q30, 30));
    assert_true(fabs(qf(w.drho_db_q30, 30) - db) < 1e-6);
    assert_int_equal(w.dpsi_db_q40, s->dpsi_db_q40);
}

static void test_rigid_random(void **state)
{
    (void)state;
    srand(16);
    int flips = 0;
    for (int i = 0; i < N_RANDOM; ++i) {
        const lloc_fx_segment_t s = random_segment();
        const lloc_fx_pose_t p = {(int32_t)lround(urand(-60000.0, 60000.0) * 16384.0),
                                  (int32_t)lround(urand(-60000.0, 60000.0) * 16384.0),
                                  (lloc_bam32_t)(int32_t)(uint32_t)rand()};
        check_rigid(&s, &p);
        lloc_fx_segment_t w;
        assert_int_equal(lloc_fx_segment_rigid(&s, &p, &w, NULL), LLOC_OK);
        flips += (lloc_fx_angle_sub(w.psi_bam32, lloc_fx_angle_add(s.psi_bam32, p.theta_bam32)) != 0);
    }
    assert_true(flips > N_RANDOM / 10);  /* the flip is exercised */
}

static void test_rigid_identity_and_alias(void **state)
{
    (void)state;
    srand(3);
    const lloc_fx_segment_t s = random_segment();
    const lloc_fx_pose_t zero = {0, 0, 0};
    lloc_fx_segment_t w = s;
    assert_int_equal(lloc_fx_segment_rigid(&w, &zero, &w, NULL), LLOC_OK);  /* out aliases seg */
    assert_memory_equal(&w, &s, sizeof w);  /* the identity is exact */
    /* in place (out = seg) the same as into another record, for poses that change every field */
    for (int k = 0; k < 200; ++k) {
        const lloc_fx_segment_t r = random_segment();
        const lloc_fx_pose_t p = {(int32_t)lround(urand(-60000.0, 60000.0) * 16384.0),
                                  (int32_t)lround(urand(-60000.0, 60000.0) * 16384.0),
                                  (lloc_bam32_t)(int32_t)(uint32_t)rand()};
        lloc_fx_segment_t apart;
        lloc_fx_segment_t inplace = r;
        const lloc_status_t sa = lloc_fx_segment_rigid(&r, &p, &apart, NULL);
        assert_int_equal(lloc_fx_segment_rigid(&inplace, &p, &inplace, NULL), sa);
        assert_memory_equal(&inplace, &apart, sizeof apart);
        assert_true(memcmp(&apart, &r, sizeof r) != 0);  /* the pose moved it */
    }
    assert_int_equal(lloc_fx_segment_rigid(NULL, &zero, &w, NULL), LLOC_ERR_ARG);
    assert_int_equal(lloc_fx_segment_rigid(&s, NULL, &w, NULL), LLOC_ERR_ARG);
}

static void test_rigid_overflow_reported(void **state)
{
    (void)state;
    srand(5);
    lloc_fx_segment_t s = random_segment();
    s.p2.x_mm_q14 = (int32_t)(8000 * 16384);
    const lloc_fx_pose_t far = {(int32_t)(130000 * 16384), 0, 0};  /* 130 m + 8 m: beyond +-131 m */
    lloc_fx_segment_t w;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_fx_segment_rigid(&s, &far, &w, &fx), LLOC_ERR_OVERFLOW);
    assert_true(fx.n_overflow >= 1u);
    assert_int_equal(w.p2.x_mm_q14, INT32_MAX);  /* saturated, not wrapped */
}

static void test_line_from_segment_units(void **state)
{
    (void)state;
    srand(7);
    const lloc_fx_segment_t s = random_segment();
    lloc_fx_mapline_t ml;
    assert_int_equal(lloc_map_fx_line_from_segment(&s, &ml, NULL), LLOC_OK);
    assert_int_equal(ml.alpha_bam32, s.psi_bam32);
    assert_int_equal(ml.r_mm_q14, s.rho_mm_q14);
    assert_true(fabs(qf(ml.cov.aa, 24) - qf(s.cov_psi2_q50, 50) * 1e6) <= 1e-6 * qf(ml.cov.aa, 24) + 6e-8);
    assert_true(fabs(qf(ml.cov.ab, 24) - qf(s.cov_psi_rho_q40, 40) * 1e3) <= 1e-6 * fabs(qf(ml.cov.ab, 24)) + 6e-8);
    assert_true(fabs(qf(ml.cov.bb, 24) - qf(s.cov_rho2_q28, 28)) <= 6e-8);
    assert_int_equal(lloc_map_fx_line_from_segment(NULL, &ml, NULL), LLOC_ERR_ARG);
}

static void test_build_anchored(void **state)
{
    (void)state;
    srand(9);
    lloc_fx_segment_t segs[6];
    for (int i = 0; i < 6; ++i) {
        segs[i] = random_segment();
    }
    const lloc_fx_pose_t pose = {(int32_t)(1500 * 16384), (int32_t)(-700 * 16384), (lloc_bam32_t)0x12345678};
    lloc_q40_24_t P[9] = {100, 3, 5, 2, 100, 7, 4, 8, 50};  /* not symmetric: the map symmetrises */
    static lloc_fx_map_t map;
    size_t added = 99u;
    lloc_fx_stats_t fx;
    lloc_fx_stats_reset(&fx);
    assert_int_equal(lloc_map_fx_build_anchored(&map, segs, 6u, &pose, P, &added, &fx), LLOC_OK);
    assert_int_equal(added, 6u);
    assert_int_equal(map.n, 6u);
    assert_int_equal(map.anchor_on, 1u);
    assert_memory_equal(&map.anchor_pose, &pose, sizeof pose);
    assert_int_equal(map.anchor_P[0][1], 2);   /* (3 + 2) / 2 rounded down */
    assert_int_equal(map.anchor_P[1][0], 2);
    assert_int_equal(map.anchor_P[0][2], 4);   /* (5 + 4) / 2 */
    assert_int_equal(map.anchor_P[1][2], 7);   /* (7 + 8) / 2 */
    for (int i = 0; i < 6; ++i) {
        lloc_fx_segment_t w;
        lloc_fx_mapline_t ml;
        assert_int_equal(lloc_fx_segment_rigid(&segs[i], &pose, &w, NULL), LLOC_OK);
        assert_int_equal(lloc_map_fx_line_from_segment(&w, &ml, NULL), LLOC_OK);
        assert_memory_equal(&lloc_map_fx_lines(&map)[i], &ml, sizeof ml);
    }
    /* no segment: an empty map, not anchored; NULL P: lines, no anchor */
    assert_int_equal(lloc_map_fx_build_anchored(&map, segs, 0u, &pose, P, &added, NULL), LLOC_OK);
    assert_int_equal(map.n, 0u);
    assert_int_equal(map.anchor_on, 0u);
    assert_int_equal(lloc_map_fx_build_anchored(&map, segs, 2u, &pose, NULL, &added, NULL), LLOC_OK);
    assert_int_equal(map.n, 2u);
    assert_int_equal(map.anchor_on, 0u);
    assert_int_equal(lloc_map_fx_build_anchored(NULL, segs, 2u, &pose, NULL, &added, NULL), LLOC_ERR_ARG);
    assert_int_equal(added, 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rigid_random),
        cmocka_unit_test(test_rigid_identity_and_alias),
        cmocka_unit_test(test_rigid_overflow_reported),
        cmocka_unit_test(test_line_from_segment_units),
        cmocka_unit_test(test_build_anchored),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
