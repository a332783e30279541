/* lines_fx.c's beam directions, the rotation recurrence of prv_points (prv_dir_init, prv_dir_at;
 * branch fx5a), against lloc_fx_sincos of each beam's own angle over whole scans, in one program
 * that includes lines_fx.c to reach its file-local helpers (the library's copy is then not
 * linked: nothing else this program uses refers to it):
 *   - the LMS scans (361 beams of 0.5 deg, 181 of 1 deg, 721 of 0.25 deg) from several starts,
 *     every beam kept, beams skipped at random, and runs of skipped beams longer than PRV_DIR_GAP
 *     and than PRV_DIR_K (the recurrence follows the beam index, not the count of points);
 *   - random starts, increments (either sign, up to PRV_DIR_INC_MAX) and beam counts;
 *   - increments above PRV_DIR_INC_MAX: every beam seeded, lloc_fx_sincos's values exactly;
 *   - the seeds of a whole scan: one every PRV_DIR_K beams (the recurrence is in use).
 * The tolerance is lines_fx.c's stated bound, 27.0 LSB of Q2.30 a component (K = 32), and 24.5
 * LSB for the length |(c, s)| against 2^30 (the seed's 1.13 and the steps' 23.3).
 */
#include "test_util.h"

#include "../../firmware/core/src/lines_fx.c"

_Static_assert(PRV_DIR_K == 32, "T_TOL_LSB is lines_fx.c's bound for K = 32");
#define T_TOL_LSB 27
#define T_MAG_LSB 24.5
#define T_LMS_Q48(per_deg) ((LLOC_Q48_TURN + 180 * (per_deg)) / (360 * (per_deg)))  /* 1 / per_deg deg, rounded */

enum { T_KEEP_ALL, T_SKIP_RANDOM, T_SKIP_RUNS };

typedef struct {
    int32_t err;     /* the largest |component - lloc_fx_sincos's|, LSB */
    double mag;      /* the largest ||(c, s)| - 2^30|, LSB */
    unsigned seeds;  /* seeds taken */
} t_res_t;

static lloc_fx_scan_t g_scan;  /* static: 722 beams */

/* Is beam i skipped? T_SKIP_RUNS: runs of 1 to 2 PRV_DIR_K + 4 skipped beams, one run in eight */
static bool t_skip(unsigned mode, lloc_rng_t *rng, unsigned *run)
{
    if (mode == T_KEEP_ALL) {
        return false;
    }
    if (mode == T_SKIP_RANDOM) {
        return lloc_rng_u64(rng) % 10u < 3u;
    }
    if (*run == 0u && lloc_rng_u64(rng) % 8u == 0u) {
        *run = 1u + (unsigned)(lloc_rng_u64(rng) % (2u * PRV_DIR_K + 4u));
    }
    if (*run > 0u) {
        (*run)--;
        return true;
    }
    return false;
}

static int32_t t_abs32(int32_t v) { return v < 0 ? -v : v; }

/* One scan: each kept beam's direction against lloc_fx_sincos of start + i inc (rounded as
 * prv_points rounds it) */
/* the worst of *w and r */
static void t_worst(t_res_t *w, t_res_t r)
{
    w->err = r.err > w->err ? r.err : w->err;
    w->mag = r.mag > w->mag ? r.mag : w->mag;
}

static void t_report(const char *what, const t_res_t *w)
{
    print_message("%s: worst component %d LSB (bound %d), worst |(c, s)| - 2^30 %.2f LSB\n", what, w->err, T_TOL_LSB, w->mag);
}

static t_res_t t_scan(lloc_bam32_t start, int64_t inc, uint16_t nb, unsigned mode, lloc_rng_t *rng)
{
    g_scan.n_beams = nb;
    g_scan.start_bam32 = start;
    g_scan.increment_turn_q48 = inc;
    prv_fx_dir_t d;
    prv_dir_init(&g_scan, &d);
    t_res_t res = {0, 0.0, 0u};
    unsigned run = 0u;
    for (uint16_t i = 0; i < nb; ++i) {
        if (t_skip(mode, rng, &run)) {
            continue;
        }
        const int32_t seed_before = d.seed;
        lloc_q2_30_t dir[2];
        prv_dir_at(&g_scan, &d, i, dir);
        res.seeds += d.seed != seed_before ? 1u : 0u;
        const int64_t off = lloc_fx_rshr64((int64_t)i * inc, 16u);
        lloc_q2_30_t s;
        lloc_q2_30_t c;
        lloc_fx_sincos(lloc_fx_angle_add(start, lloc_fx_bam32_from_i64(off)), &s, &c);
        const int32_t e = t_abs32(dir[0] - c) > t_abs32(dir[1] - s) ? t_abs32(dir[0] - c) : t_abs32(dir[1] - s);
        const double m = fabs(hypot((double)dir[0], (double)dir[1]) - 1073741824.0);
        if (e > T_TOL_LSB || m > T_MAG_LSB) {
            print_error("start %d inc %lld n %u mode %u beam %u: (%d, %d) want (%d, %d), |.| off by %.2f\n", start,
                        (long long)inc, nb, mode, i, dir[0], dir[1], c, s, m);
        }
        res.err = e > res.err ? e : res.err;
        res.mag = m > res.mag ? m : res.mag;
    }
    assert_true(res.err <= T_TOL_LSB);
    assert_true(res.mag <= T_MAG_LSB);
    return res;
}

static void test_dir_lms_scans(void **state)
{
    (void)state;
    static const struct {
        uint16_t nb;
        int64_t inc;
    } lms[] = {{361u, T_LMS_Q48(2)}, {181u, T_LMS_Q48(1)}, {721u, T_LMS_Q48(4)}};
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x5a5a0001u);
    t_res_t worst = {0, 0.0, 0u};
    for (size_t k = 0; k < sizeof lms / sizeof lms[0]; ++k) {
        for (int j = 0; j < 40; ++j) {
            /* -90 deg, its mirror, then random starts; each with both signs of the increment */
            const lloc_bam32_t start = j == 0 ? -(1 << 30) : j == 1 ? (1 << 30) : lloc_fx_bam32_from_i64((int64_t)(lloc_rng_u64(&rng) >> 32));
            const int64_t inc = (j % 2 == 0) ? lms[k].inc : -lms[k].inc;
            for (unsigned mode = T_KEEP_ALL; mode <= T_SKIP_RUNS; ++mode) {
                t_worst(&worst, t_scan(start, inc, lms[k].nb, mode, &rng));
            }
        }
    }
    t_report("LMS scans", &worst);
}

static void test_dir_random(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x5a5a0002u);
    t_res_t worst = {0, 0.0, 0u};
    for (int j = 0; j < 3000; ++j) {
        /* |inc| in [1, 2^40], spread over its magnitudes; the beams that fit one turn */
        const uint64_t mag = 1u + (lloc_rng_u64(&rng) >> (24u + (unsigned)(lloc_rng_u64(&rng) % 30u)));
        const int64_t inc = (lloc_rng_u64(&rng) & 1u) != 0u ? -(int64_t)mag : (int64_t)mag;
        const uint64_t most = (uint64_t)PRV_FOV_MAX / mag + 1u;
        const uint64_t cap = most < (uint64_t)LLOC_CFG_MAX_BEAMS ? most : (uint64_t)LLOC_CFG_MAX_BEAMS;
        const uint16_t nb = (uint16_t)(1u + lloc_rng_u64(&rng) % cap);
        const lloc_bam32_t start = lloc_fx_bam32_from_i64((int64_t)(lloc_rng_u64(&rng) >> 32));
        t_worst(&worst, t_scan(start, inc, nb, (unsigned)(j % 3), &rng));
    }
    t_report("random scans", &worst);
}

/* Beyond PRV_DIR_INC_MAX every beam is seeded: lloc_fx_sincos's values, no rounding of its own */
static void test_dir_large_increments(void **state)
{
    (void)state;
    static const int64_t incs[] = {(int64_t)PRV_DIR_INC_MAX + 1, (int64_t)1 << 43, LLOC_Q48_TURN / 7, LLOC_Q48_TURN / 2};
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x5a5a0003u);
    for (size_t k = 0; k < sizeof incs / sizeof incs[0]; ++k) {
        for (int sg = -1; sg <= 1; sg += 2) {
            const uint16_t nb = (uint16_t)((uint64_t)PRV_FOV_MAX / (uint64_t)incs[k] + 1u);
            const t_res_t r = t_scan(12345, sg * incs[k], nb, T_SKIP_RANDOM, &rng);
            assert_int_equal(r.err, 0);
        }
    }
}

/* The recurrence is in use: a whole scan takes one seed every PRV_DIR_K beams, and a run of
 * skipped beams at most one more */
static void test_dir_seeds(void **state)
{
    (void)state;
    lloc_rng_t rng;
    lloc_rng_seed(&rng, 0x5a5a0004u);
    const t_res_t r = t_scan(-(1 << 30), T_LMS_Q48(2), 361u, T_KEEP_ALL, &rng);
    assert_int_equal(r.seeds, (361u + PRV_DIR_K - 1u) / PRV_DIR_K);
    const t_res_t q = t_scan(-(1 << 30), T_LMS_Q48(4), 721u, T_KEEP_ALL, &rng);
    assert_int_equal(q.seeds, (721u + PRV_DIR_K - 1u) / PRV_DIR_K);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_dir_lms_scans),
        cmocka_unit_test(test_dir_random),
        cmocka_unit_test(test_dir_large_increments),
        cmocka_unit_test(test_dir_seeds),
    };
    return cmocka_run_group_tests_name("lines_fx_dir", tests, NULL, NULL);
}
