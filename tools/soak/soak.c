/* make soak: the localizer core for many cycles against its own plant, with faults mixed in
 * (docs/reliability.md, "Soak").
 *
 * The plant: the paper's 5 m x 4 m rectangular room (a given map, surveyed to 5 mm), a
 * differential-drive robot driving to random waypoints inside it (turning in place, pausing),
 * encoder counters from the true wheel travel (a 0.1 % larger right wheel, whole ticks, 16- or
 * 32-bit counters started near their wrap), 361-beam LMS scans ray-cast from the true pose at the
 * scan's time (10 mm noise, whole mm) and sent as real B0 telegrams through the SICK driver's
 * parser and decoder, and a camera heading with the paper's variance. The cycle time starts 5 s
 * before 2^32 us, so the scans' 32-bit stamps wrap in the first minute and every 71.6 min after.
 *
 * Faults (rates per cycle, per byte or per beam; table k_fault): encoder spikes (one reading
 * replaced by a random value), encoder jumps (a counter offset for good), missed ticks, LRF
 * dropouts (no telegram for 1..100 cycles), corrupted and dropped bytes in the LRF stream,
 * garbage beam values behind a valid CRC, late / stale / repeated scans, late / stale / repeated /
 * non-finite / outlier / missing headings, a repeated cycle time, and kidnaps (the robot moved
 * without its wheels counting).
 *
 * Checked at every cycle (a violation prints the cycle and exits 1):
 *   - the step returns LLOC_OK (LLOC_ERR_STATE only for an injected repeated time);
 *   - pose and P finite; P symmetric (|Pij - Pji| <= 1e-6 sqrt(Pii Pjj)); P positive definite
 *     (Cholesky in double);
 *   - every counter of lloc_loc_counters_t (but map_lines) never decreases, and cycles grows by
 *     exactly one per accepted step;
 *   - while the integrity monitor says TRACKING, the error against the truth is below
 *     SOAK_MAX_ERR_M and SOAK_MAX_ERR_RAD, or has been above for at most SOAK_SAY_WITHIN cycles
 *     in a row (a kidnap, or an encoder jump the odometry cannot see, moves the estimate off at
 *     once; the monitor needs a few scans to see it): a robot that is worse off must say so.
 *
 * Usage: soak [--cycles N] [--seed S] [--counter-bits 16|32] [--no-kidnap] [--report FILE]
 * (--no-kidnap: the same run without kidnaps; the random draws stay the same)
 * Exit: 0 clean, 1 a violation, 2 usage or a plant error.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lineloc/localizer.h"
#include "lineloc/sick_lms2xx.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)

/* ---- the bounds ------------------------------------------------------------------------------ */
#define SOAK_MAX_ERR_M 0.5           /* position error while TRACKING */
#define SOAK_MAX_ERR_RAD (10.0 * DEG)/* heading error while TRACKING */
#define SOAK_SAY_WITHIN 20u          /* cycles (2 s) an error above the bound may last in TRACKING before
                                        the monitor must say DEGRADED or LOST (it needs degraded_after_ms of
                                        bad scans, and half the telegrams die of the byte faults) */
#define SOAK_SYM_REL 1e-6            /* P symmetry, relative to sqrt(Pii Pjj) */

/* ---- the plant ------------------------------------------------------------------------------- */
#define ROOM_W 5.0
#define ROOM_H 4.0
#define WP_MARGIN 0.8      /* waypoints this far from the walls */
#define SAFE_MARGIN 0.15   /* the true robot must stay this far from the walls (plant check) */
#define TS_US 100000u
#define TRACK_M 0.60
#define N_BEAMS 361u
#define RANGE_SIGMA_M 0.010
#define KR_TRUE 1.001      /* right wheel 0.1 % larger than configured */
#define T0_US (0x100000000ull - 5000000ull)
#define HIST 32u           /* cycles of true motion kept (pose at a past time) */

static const double k_walls[4][4] = {
    {0.0, 0.0, ROOM_W, 0.0}, {ROOM_W, 0.0, ROOM_W, ROOM_H}, {ROOM_W, ROOM_H, 0.0, ROOM_H}, {0.0, ROOM_H, 0.0, 0.0}};

/* ---- faults ---------------------------------------------------------------------------------- */
enum {
    F_ENC_SPIKE, F_ENC_JUMP, F_ENC_MISSED, F_LRF_DROPOUT, F_BYTE_CORRUPT, F_BYTE_DROP, F_BEAM_GARBAGE,
    F_SCAN_LATE, F_SCAN_STALE, F_SCAN_REPEAT, F_HEAD_MISSING, F_HEAD_LATE, F_HEAD_STALE, F_HEAD_REPEAT,
    F_HEAD_NONFINITE, F_HEAD_OUTLIER, F_TIME_REPEAT, F_KIDNAP, F_COUNT
};
typedef struct {
    const char *name;
    const char *per;
    double rate;
    const char *what;
} fault_t;
static const fault_t k_fault[F_COUNT] = {
    {"enc_spike", "cycle", 1e-4, "one counter reading replaced by a random value"},
    {"enc_jump", "cycle", 2e-5, "a counter offset by 500..30000 ticks for good"},
    {"enc_missed", "cycle", 1e-3, "a counter loses or gains 1..20 ticks for good"},
    {"lrf_dropout", "cycle", 1e-3, "no telegram for 1..100 cycles"},
    {"byte_corrupt", "byte", 1e-3, "an LRF stream byte XOR a random non-zero value"},
    {"byte_drop", "byte", 1e-5, "an LRF stream byte lost"},
    {"beam_garbage", "beam", 1e-3, "a value word replaced by a random one, CRC valid"},
    {"scan_late", "cycle", 1e-3, "a scan taken 110..190 ms before the cycle (before the previous one)"},
    {"scan_stale", "cycle", 5e-4, "a scan taken 0.25..1.5 s before the cycle"},
    {"scan_repeat", "cycle", 5e-4, "the previous telegram sent again"},
    {"head_missing", "cycle", 5e-2, "no camera heading this cycle"},
    {"head_late", "cycle", 2e-2, "a heading sampled 100..250 ms ago (mostly older than the last one)"},
    {"head_stale", "cycle", 1e-3, "a heading sampled 0.35..1.5 s ago"},
    {"head_repeat", "cycle", 5e-4, "the previous heading's time again"},
    {"head_nonfinite", "cycle", 5e-4, "NaN / Inf heading or variance"},
    {"head_outlier", "cycle", 5e-4, "a uniformly random heading"},
    {"time_repeat", "cycle", 1e-4, "an extra step with the previous cycle time"},
    {"kidnap", "cycle", 2e-5, "the robot moved 0.3..1 m and turned +-45 deg without wheel counts"},
};

/* ---- PRNG (xorshift64*) ---------------------------------------------------------------------- */
typedef struct {
    uint64_t s;
} rng_t;
static uint64_t prv_u64(rng_t *r)
{
    r->s ^= r->s >> 12;
    r->s ^= r->s << 25;
    r->s ^= r->s >> 27;
    return r->s * 2685821657736338717ull;
}
static double prv_uni(rng_t *r) { return (double)(prv_u64(r) >> 11) * (1.0 / 9007199254740992.0); }
static double prv_range(rng_t *r, double lo, double hi) { return lo + (hi - lo) * prv_uni(r); }
static double prv_normal(rng_t *r)
{
    double u = prv_uni(r);
    if (u < 1e-300) {
        u = 1e-300;
    }
    return sqrt(-2.0 * log(u)) * cos(2.0 * PI * prv_uni(r));
}
static int prv_hit(rng_t *r, double p) { return prv_uni(r) < p; }

static double prv_wrap(double a)
{
    a = fmod(a, 2.0 * PI);
    if (a > PI) {
        a -= 2.0 * PI;
    } else if (a <= -PI) {
        a += 2.0 * PI;
    }
    return a;
}

/* ---- the truth ------------------------------------------------------------------------------- */
typedef struct {
    double x, y, th;
} pose_t;
typedef struct {
    uint64_t t0_us;   /* start of the cycle's motion */
    pose_t p0;        /* pose at t0 */
    double v, w;      /* constant over (t0, t0 + Ts] */
} seg_t;

typedef struct {
    rng_t rng;
    pose_t p;                 /* true pose now */
    double cum_l, cum_r;      /* true wheel travel, m */
    double wpx, wpy;          /* waypoint */
    uint32_t pause;           /* cycles to stand still */
    seg_t hist[HIST];
    uint64_t n_seg;
    double mpt;               /* m per tick (configured) */
    int64_t off_l, off_r;     /* permanent counter offsets (jumps, missed ticks) */
    uint64_t enc0;            /* counter start */
} plant_t;

static void prv_arc(pose_t *p, double v, double w, double dt)
{
    if (fabs(w) < 1e-12) {
        p->x += v * dt * cos(p->th);
        p->y += v * dt * sin(p->th);
    } else {
        const double r = v / w;
        p->x += r * (sin(p->th + w * dt) - sin(p->th));
        p->y += -r * (cos(p->th + w * dt) - cos(p->th));
    }
    p->th = prv_wrap(p->th + w * dt);
}

/* The true pose at t (within the last HIST cycles). */
static pose_t prv_pose_at(const plant_t *pl, uint64_t t_us)
{
    for (uint64_t k = 0; k < HIST && k < pl->n_seg; ++k) {
        const seg_t *s = &pl->hist[(pl->n_seg - 1u - k) % HIST];
        if (t_us >= s->t0_us || k + 1u == HIST || k + 1u == pl->n_seg) {
            pose_t p = s->p0;
            const double dt = t_us > s->t0_us ? (double)(t_us - s->t0_us) * 1e-6 : 0.0;
            prv_arc(&p, s->v, s->w, dt);
            return p;
        }
    }
    return pl->p;
}

static void prv_new_waypoint(plant_t *pl)
{
    pl->wpx = prv_range(&pl->rng, WP_MARGIN, ROOM_W - WP_MARGIN);
    pl->wpy = prv_range(&pl->rng, WP_MARGIN, ROOM_H - WP_MARGIN);
}

/* One cycle of motion ending at t_us: waypoints, turns in place, pauses. */
static void prv_plant_move(plant_t *pl, uint64_t t_us)
{
    double v = 0.0, w = 0.0;
    if (pl->pause > 0u) {
        pl->pause--;
    } else {
        const double dx = pl->wpx - pl->p.x, dy = pl->wpy - pl->p.y;
        if (hypot(dx, dy) < 0.3) {
            prv_new_waypoint(pl);
            if (prv_hit(&pl->rng, 0.1)) {
                pl->pause = (uint32_t)prv_range(&pl->rng, 5.0, 50.0);
            }
        }
        const double err = prv_wrap(atan2(pl->wpy - pl->p.y, pl->wpx - pl->p.x) - pl->p.th);
        w = fmax(-1.0, fmin(1.0, 1.5 * err));
        v = fabs(err) < PI / 2 ? 0.4 * cos(err) : 0.0;
    }
    seg_t *s = &pl->hist[pl->n_seg % HIST];
    s->t0_us = t_us - TS_US;
    s->p0 = pl->p;
    s->v = v;
    s->w = w;
    pl->n_seg++;
    prv_arc(&pl->p, v, w, TS_US * 1e-6);
    pl->cum_l += (v - 0.5 * TRACK_M * w) * (TS_US * 1e-6);
    pl->cum_r += (v + 0.5 * TRACK_M * w) * (TS_US * 1e-6);
}

static uint32_t prv_counter(const plant_t *pl, double cum_m, double k, int64_t off)
{
    const int64_t ticks = (int64_t)floor(cum_m / (pl->mpt * k));
    return (uint32_t)((pl->enc0 + (uint64_t)ticks + (uint64_t)off) & 0xFFFFFFFFull);
}

/* ---- the LMS: ray cast, B0 telegram -------------------------------------------------------- */
static double prv_cast(double sx, double sy, double a)
{
    const double dx = cos(a), dy = sin(a);
    double best = 1e30;
    for (int j = 0; j < 4; ++j) {
        const double x1 = k_walls[j][0] - sx, y1 = k_walls[j][1] - sy;
        const double ex = k_walls[j][2] - k_walls[j][0], ey = k_walls[j][3] - k_walls[j][1];
        const double den = dx * ey - dy * ex;
        if (fabs(den) < 1e-12) {
            continue;
        }
        const double t = (x1 * ey - y1 * ex) / den;
        const double s = (x1 * dy - y1 * dx) / den;
        if (t > 1e-9 && s >= 0.0 && s <= 1.0 && t < best) {
            best = t;
        }
    }
    return best;
}

/* A B0 telegram (180 deg / 0.5 deg, mm, 8 m mode) of the scan from p; n_garbage counts beams
 * replaced by random words. */
static size_t prv_telegram(rng_t *rng, const pose_t *p, uint8_t *out, size_t cap, uint64_t *n_garbage)
{
    uint8_t data[2u + 2u * N_BEAMS + 1u];
    const uint16_t count = (uint16_t)(N_BEAMS | 0x4000u);  /* bits 14-15 = 01: mm */
    data[0] = (uint8_t)(count & 0xFFu);
    data[1] = (uint8_t)(count >> 8);
    for (unsigned i = 0; i < N_BEAMS; ++i) {
        const double a = p->th - PI / 2 + i * 0.5 * DEG;
        const double r = prv_cast(p->x, p->y, a);
        uint16_t word;
        if (r > 8.0) {
            word = 0x1FF7u;  /* measured value > maximum */
        } else {
            const double mm = floor((r + RANGE_SIGMA_M * prv_normal(rng)) * 1000.0 + 0.5);
            word = (uint16_t)(mm < 1.0 ? 1.0 : (mm > 8000.0 ? 8000.0 : mm));
        }
        if (prv_hit(rng, k_fault[F_BEAM_GARBAGE].rate)) {
            word = (uint16_t)prv_u64(rng);
            (*n_garbage)++;
        }
        data[2u + 2u * i] = (uint8_t)(word & 0xFFu);
        data[3u + 2u * i] = (uint8_t)(word >> 8);
    }
    data[sizeof data - 1u] = 0x00u;  /* status: no error */
    size_t n = 0;
    if (lloc_sick_build(LLOC_SICK_ADDR_REPLY, LLOC_SICK_REPLY_VALUES, data, sizeof data, out, cap, &n) != LLOC_OK) {
        return 0;
    }
    return n;
}

static uint32_t prv_fnv(const uint8_t *p, size_t n)
{
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < n; ++i) {
        h = (h ^ p[i]) * 16777619u;
    }
    return h;
}

/* ---- checks ---------------------------------------------------------------------------------- */
static int prv_chol_pd(const lloc_real_t P[LLOC_NX][LLOC_NX])
{
    double L[3][3] = {{0}};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j <= i; ++j) {
            double s = (double)P[i][j];
            for (int k = 0; k < j; ++k) {
                s -= L[i][k] * L[j][k];
            }
            if (i == j) {
                if (!(s > 0.0)) {
                    return 0;
                }
                L[i][i] = sqrt(s);
            } else {
                L[i][j] = s / L[j][j];
            }
        }
    }
    return 1;
}

static const char *prv_p_problem(const lloc_loc_diag_t *d)
{
    if (!isfinite((double)d->pose.x_m) || !isfinite((double)d->pose.y_m) || !isfinite((double)d->pose.theta_rad)) {
        return "pose not finite";
    }
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            if (!isfinite((double)d->P[i][j])) {
                return "P not finite";
            }
        }
    }
    for (int i = 0; i < 3; ++i) {
        for (int j = i + 1; j < 3; ++j) {
            const double tol = SOAK_SYM_REL * sqrt(fabs((double)d->P[i][i] * (double)d->P[j][j]));
            if (fabs((double)d->P[i][j] - (double)d->P[j][i]) > tol) {
                return "P not symmetric";
            }
        }
    }
    return prv_chol_pd(d->P) ? NULL : "P not positive definite";
}

#define N_CNT (sizeof(lloc_loc_counters_t) / sizeof(uint32_t))
_Static_assert(sizeof(lloc_loc_counters_t) % sizeof(uint32_t) == 0, "counters are uint32_t");
static const char *k_cnt_name[] = {
    "cycles", "time_backwards", "odom_rejected", "predict_failed", "scans_used", "scans_stale", "scans_late",
    "scans_bad", "scans_repeated", "scans_no_map", "lines_fused", "lines_rejected", "headings_used",
    "headings_stale", "heading_nonfinite", "headings_rejected", "headings_repeated", "map_lines", "lost",
    "degraded", "reloc_found", "reloc_refused", "poses_set", "view_clipped", "scans_off_grid"};
_Static_assert(sizeof k_cnt_name / sizeof k_cnt_name[0] == N_CNT, "one name per counter");
#define CNT_MAP_LINES 17u

static void prv_cnt_arr(const lloc_loc_counters_t *c, uint32_t out[N_CNT]) { memcpy(out, c, sizeof *c); }

/* ---- the run --------------------------------------------------------------------------------- */
static lloc_localizer_t g_loc;
static lloc_loc_diag_t g_diag;
static lloc_sick_parser_t g_parser;
static lloc_scan_t g_scan;       /* decoded this cycle */
static lloc_scan_t g_scan_tmp;

typedef struct {
    uint64_t cycles;
    uint64_t n_fault[F_COUNT];
    uint64_t state_cycles[3];
    double max_err_track_m, max_err_track_rad;   /* TRACKING, within the bound */
    double max_err_any_m;
    uint64_t track_over;                          /* TRACKING cycles above the bound (transient) */
    uint64_t max_over_run;                        /* the longest run of them */
    uint64_t n_track_in;                          /* TRACKING cycles within the bound */
    uint64_t nees_in;                             /* ... of them with NEES <= chi2_3(0.99) */
    uint64_t telegrams_sent, telegrams_decoded, scans_given, decode_fail, stamp_unknown;
    double sum_err2_track;
    uint64_t kidnaps_found;                       /* kidnaps after which LOST was entered */
    uint64_t max_lost_run;
    double wall_s;
} report_t;

/* The last cycles, printed with a violation. */
#define TRACE_N 60u
typedef struct {
    uint64_t k;
    uint32_t flags;
    uint8_t state, reasons;
    uint16_t n_seg, n_pairs;
    float err_m, err_deg, share, sxy, sth_deg;
    uint32_t faults;  /* bit i: fault i injected in this cycle */
} trace_t;
static trace_t g_trace[TRACE_N];
static uint64_t g_trace_n;
static uint32_t g_cycle_faults;

static void prv_trace_dump(void)
{
    fprintf(stderr, "soak: the last cycles (k state reasons flags segs pairs err_m err_deg share sxy_m sth_deg faults):\n");
    const uint64_t n = g_trace_n < TRACE_N ? g_trace_n : TRACE_N;
    for (uint64_t i = g_trace_n - n; i < g_trace_n; ++i) {
        const trace_t *t = &g_trace[i % TRACE_N];
        fprintf(stderr, "  %8llu %u %02x %06x %2u %2u %7.3f %6.2f %5.2f %6.3f %5.2f", (unsigned long long)t->k, t->state,
                t->reasons, t->flags, t->n_seg, t->n_pairs, (double)t->err_m, (double)t->err_deg, (double)t->share,
                (double)t->sxy, (double)t->sth_deg);
        for (unsigned f = 0; f < F_COUNT; ++f) {
            if ((t->faults >> f) & 1u) {
                fprintf(stderr, " %s", k_fault[f].name);
            }
        }
        fprintf(stderr, "\n");
    }
}

static int prv_fail(uint64_t k, const char *what)
{
    prv_trace_dump();
    fprintf(stderr, "soak: violation at cycle %llu: %s\n", (unsigned long long)k, what);
    return 1;
}

typedef struct {
    uint64_t cycles;
    uint64_t seed;
    unsigned bits;
    const char *report;
    int no_kidnap;
} args_t;

static int prv_args(int argc, char **argv, args_t *a)
{
    a->cycles = 1000000u;
    a->seed = 1u;
    a->bits = 16u;
    a->report = NULL;
    a->no_kidnap = 0;
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--no-kidnap") == 0) {
            a->no_kidnap = 1;
            continue;
        }
        if (i + 1 >= argc) {
            return 0;
        }
        if (strcmp(argv[i], "--cycles") == 0) {
            a->cycles = strtoull(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--seed") == 0) {
            a->seed = strtoull(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--counter-bits") == 0) {
            a->bits = (unsigned)strtoul(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--report") == 0) {
            a->report = argv[++i];
        } else {
            return 0;
        }
    }
    return a->cycles > 0u && (a->bits == 16u || a->bits == 32u);
}

static lloc_config_t prv_config(unsigned bits)
{
    lloc_config_t c;
    lloc_config_default(&c);
    c.loc.mode = LLOC_LOC_MODE_LRF_CAMERA;
    c.loc.map_source = LLOC_LOC_MAP_GIVEN;
    c.lines.deskew = 0u;  /* every beam is cast from the scan's one pose */
    c.odom.counter_bits = (uint8_t)bits;
    return c;
}

static int prv_set_map(void)
{
    static lloc_map_t map;
    lloc_map_init(&map);
    for (int j = 0; j < 4; ++j) {
        lloc_segment_t s;
        memset(&s, 0, sizeof s);
        s.p1.x_m = (lloc_real_t)k_walls[j][0];
        s.p1.y_m = (lloc_real_t)k_walls[j][1];
        s.p2.x_m = (lloc_real_t)k_walls[j][2];
        s.p2.y_m = (lloc_real_t)k_walls[j][3];
        if (lloc_map_line_from_points(&s.p1, &s.p2, LLOC_R(0.005), &s.line) != LLOC_OK ||
            lloc_map_add(&map, &s) != LLOC_OK) {
            return 0;
        }
    }
    return lloc_loc_set_map(&g_loc, &map) == LLOC_OK;
}

/* The LRF side of one cycle: telegrams out (with faults), bytes through the parser, the newest
 * decoded scan in g_scan. Returns 1 when a scan was decoded. */
typedef struct {
    uint32_t dropout;             /* cycles left without telegrams */
    uint8_t last[LLOC_SICK_MAX_TELEGRAM];
    size_t last_n;
    uint32_t ring_hash[16];
    uint32_t ring_t[16];
    unsigned ring_head;
} lrf_t;

static int prv_lrf_cycle(plant_t *pl, lrf_t *lr, uint64_t t_us, report_t *rep)
{
    static uint8_t tg[LLOC_SICK_MAX_TELEGRAM];
    static uint8_t stream[2u * LLOC_SICK_MAX_TELEGRAM];
    size_t n_tg = 0;
    rng_t *rng = &pl->rng;
    if (lr->dropout > 0u) {
        lr->dropout--;
    } else if (prv_hit(rng, k_fault[F_LRF_DROPOUT].rate)) {
        rep->n_fault[F_LRF_DROPOUT]++;
        g_cycle_faults |= 1u << F_LRF_DROPOUT;
        lr->dropout = (uint32_t)prv_range(rng, 0.0, 100.0);
    } else if (lr->last_n > 0u && prv_hit(rng, k_fault[F_SCAN_REPEAT].rate)) {
        rep->n_fault[F_SCAN_REPEAT]++;
        g_cycle_faults |= 1u << F_SCAN_REPEAT;
        memcpy(tg, lr->last, lr->last_n);
        n_tg = lr->last_n;
    } else {
        double lat_us = prv_range(rng, 10000.0, 60000.0);
        if (prv_hit(rng, k_fault[F_SCAN_LATE].rate)) {
            rep->n_fault[F_SCAN_LATE]++;
        g_cycle_faults |= 1u << F_SCAN_LATE;
            lat_us = prv_range(rng, 110000.0, 190000.0);
        } else if (prv_hit(rng, k_fault[F_SCAN_STALE].rate)) {
            rep->n_fault[F_SCAN_STALE]++;
        g_cycle_faults |= 1u << F_SCAN_STALE;
            lat_us = prv_range(rng, 250000.0, 1500000.0);
        }
        const uint64_t ts = t_us - (uint64_t)lat_us;
        const pose_t p = prv_pose_at(pl, ts);
        n_tg = prv_telegram(rng, &p, tg, sizeof tg, &rep->n_fault[F_BEAM_GARBAGE]);
        if (n_tg == 0u) {
            return -1;
        }
        memcpy(lr->last, tg, n_tg);
        lr->last_n = n_tg;
        /* the firmware stamps a scan at its arrival minus the latency: here the stamp is exact,
         * found again by its data's hash (a telegram the bytes' faults made up gets "now") */
        lr->ring_hash[lr->ring_head % 16u] = prv_fnv(tg + 5, n_tg - 7u);
        lr->ring_t[lr->ring_head % 16u] = (uint32_t)ts;
        lr->ring_head++;
        rep->telegrams_sent++;
    }
    size_t n = 0;
    for (size_t i = 0; i < n_tg; ++i) {
        if (prv_hit(rng, k_fault[F_BYTE_DROP].rate)) {
            rep->n_fault[F_BYTE_DROP]++;
        g_cycle_faults |= 1u << F_BYTE_DROP;
            continue;
        }
        uint8_t b = tg[i];
        if (prv_hit(rng, k_fault[F_BYTE_CORRUPT].rate)) {
            rep->n_fault[F_BYTE_CORRUPT]++;
        g_cycle_faults |= 1u << F_BYTE_CORRUPT;
            b ^= (uint8_t)(1u + prv_u64(rng) % 255u);
        }
        stream[n++] = b;
    }
    int got = 0;
    size_t off = 0;
    const lloc_sick_scan_cfg_t scfg = {180u, 50u, LLOC_SICK_RANGE_8M};
    for (;;) {
        size_t used = 0;
        const lloc_status_t st = lloc_sick_feed(&g_parser, stream + off, n - off, &used);
        off += used;
        if (st != LLOC_FRAME_READY) {
            break;
        }
        const lloc_sick_event_t *ev = lloc_sick_parser_event(&g_parser);
        if (ev->kind != LLOC_SICK_EV_TELEGRAM || ev->cmd != LLOC_SICK_REPLY_VALUES) {
            continue;
        }
        const uint32_t h = prv_fnv(ev->data, ev->data_len);
        uint32_t ts = (uint32_t)t_us;
        int known = 0;
        for (unsigned k = 0; k < 16u; ++k) {
            if (lr->ring_hash[k] == h) {
                ts = lr->ring_t[k];
                known = 1;
            }
        }
        rep->stamp_unknown += known ? 0u : 1u;
        if (lloc_sick_decode_b0(ev, &scfg, ts, &g_scan_tmp, NULL) == LLOC_OK) {
            rep->telegrams_decoded++;
            g_scan = g_scan_tmp;
            got = 1;
        } else {
            rep->decode_fail++;
        }
    }
    return got;
}

/* The camera heading of one cycle, with its faults. */
typedef struct {
    uint64_t last_t_us;
    int have;
} cam_t;

static void prv_heading(plant_t *pl, cam_t *cam, uint64_t t_us, lloc_loc_input_t *in, report_t *rep)
{
    rng_t *rng = &pl->rng;
    const double sigma = sqrt(0.0265);
    if (prv_hit(rng, k_fault[F_HEAD_MISSING].rate)) {
        rep->n_fault[F_HEAD_MISSING]++;
        g_cycle_faults |= 1u << F_HEAD_MISSING;
        return;
    }
    double age_us = prv_range(rng, 0.0, 50000.0);
    if (prv_hit(rng, k_fault[F_HEAD_LATE].rate)) {
        rep->n_fault[F_HEAD_LATE]++;
        g_cycle_faults |= 1u << F_HEAD_LATE;
        age_us = prv_range(rng, 100000.0, 250000.0);
    } else if (prv_hit(rng, k_fault[F_HEAD_STALE].rate)) {
        rep->n_fault[F_HEAD_STALE]++;
        g_cycle_faults |= 1u << F_HEAD_STALE;
        age_us = prv_range(rng, 350000.0, 1500000.0);
    }
    uint64_t th_t = t_us - (uint64_t)age_us;
    if (cam->have && prv_hit(rng, k_fault[F_HEAD_REPEAT].rate)) {
        rep->n_fault[F_HEAD_REPEAT]++;
        g_cycle_faults |= 1u << F_HEAD_REPEAT;
        th_t = cam->last_t_us;
    }
    const pose_t p = prv_pose_at(pl, th_t);
    double h = prv_wrap(p.th + sigma * prv_normal(rng));
    double var = 0.0;
    if (prv_hit(rng, k_fault[F_HEAD_OUTLIER].rate)) {
        rep->n_fault[F_HEAD_OUTLIER]++;
        g_cycle_faults |= 1u << F_HEAD_OUTLIER;
        h = prv_range(rng, -PI, PI);
    }
    if (prv_hit(rng, k_fault[F_HEAD_NONFINITE].rate)) {
        rep->n_fault[F_HEAD_NONFINITE]++;
        g_cycle_faults |= 1u << F_HEAD_NONFINITE;
        const unsigned kind = (unsigned)(prv_u64(rng) % 3u);
        if (kind == 0u) {
            h = NAN;
        } else if (kind == 1u) {
            h = INFINITY;
        } else {
            var = INFINITY;
        }
    }
    in->heading_valid = 1u;
    in->heading_t_us = th_t;
    in->heading_rad = (lloc_real_t)h;
    in->heading_var_rad2 = (lloc_real_t)var;
    cam->last_t_us = th_t;
    cam->have = 1;
}

/* Encoder readings of one cycle, with their faults. */
static void prv_encoders(plant_t *pl, lloc_loc_input_t *in, report_t *rep)
{
    rng_t *rng = &pl->rng;
    if (prv_hit(rng, k_fault[F_ENC_JUMP].rate)) {
        rep->n_fault[F_ENC_JUMP]++;
        g_cycle_faults |= 1u << F_ENC_JUMP;
        const int64_t j = (int64_t)prv_range(rng, 500.0, 30000.0) * (prv_hit(rng, 0.5) ? 1 : -1);
        *(prv_hit(rng, 0.5) ? &pl->off_l : &pl->off_r) += j;
    }
    if (prv_hit(rng, k_fault[F_ENC_MISSED].rate)) {
        rep->n_fault[F_ENC_MISSED]++;
        g_cycle_faults |= 1u << F_ENC_MISSED;
        const int64_t j = (int64_t)prv_range(rng, 1.0, 21.0) * (prv_hit(rng, 0.5) ? 1 : -1);
        *(prv_hit(rng, 0.5) ? &pl->off_l : &pl->off_r) += j;
    }
    in->left_raw = prv_counter(pl, pl->cum_l, 1.0, pl->off_l);
    in->right_raw = prv_counter(pl, pl->cum_r, KR_TRUE, pl->off_r);
    if (prv_hit(rng, k_fault[F_ENC_SPIKE].rate)) {
        rep->n_fault[F_ENC_SPIKE]++;
        g_cycle_faults |= 1u << F_ENC_SPIKE;
        *(prv_hit(rng, 0.5) ? &in->left_raw : &in->right_raw) = (uint32_t)prv_u64(rng);
    }
}

static void prv_kidnap(plant_t *pl, report_t *rep)
{
    rng_t *rng = &pl->rng;
    rep->n_fault[F_KIDNAP]++;
        g_cycle_faults |= 1u << F_KIDNAP;
    const double d = prv_range(rng, 0.3, 1.0), a = prv_range(rng, -PI, PI);
    pl->p.x = fmax(WP_MARGIN, fmin(ROOM_W - WP_MARGIN, pl->p.x + d * cos(a)));
    pl->p.y = fmax(WP_MARGIN, fmin(ROOM_H - WP_MARGIN, pl->p.y + d * sin(a)));
    pl->p.th = prv_wrap(pl->p.th + prv_range(rng, -PI / 4, PI / 4));
}

/* NEES of the pose error (3 dof). */
static double prv_nees(const lloc_loc_diag_t *d, const double e[3])
{
    double A[3][3];
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            A[i][j] = (double)d->P[i][j];
        }
    }
    const double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                       A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    if (!(det > 0.0)) {
        return INFINITY;
    }
    double I[3][3];
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            const int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
            I[i][j] = (A[i1][j1] * A[i2][j2] - A[i1][j2] * A[i2][j1]) / det;
        }
    }
    double s = 0.0;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            s += e[i] * I[i][j] * e[j];
        }
    }
    return s;
}

static void prv_write_report(const args_t *a, const report_t *r, FILE *f)
{
    const lloc_loc_counters_t *c = &g_diag.counters;
    uint32_t arr[N_CNT];
    prv_cnt_arr(c, arr);
    fprintf(f, "soak: %llu cycles, seed %llu, %u-bit counters%s: %.1f s, %.0f cycles/s\n",
            (unsigned long long)r->cycles, (unsigned long long)a->seed, a->bits, a->no_kidnap ? ", no kidnaps" : "", r->wall_s,
            r->wall_s > 0.0 ? (double)r->cycles / r->wall_s : 0.0);
    fprintf(f, "state: TRACKING %llu, DEGRADED %llu, LOST %llu cycles; longest LOST run %llu cycles\n",
            (unsigned long long)r->state_cycles[0], (unsigned long long)r->state_cycles[1],
            (unsigned long long)r->state_cycles[2], (unsigned long long)r->max_lost_run);
    const double nt = (double)(r->n_track_in > 0u ? r->n_track_in : 1u);
    fprintf(f, "error while TRACKING within the bound: max %.4f m, %.3f deg; rms %.4f m\n",
            r->max_err_track_m, r->max_err_track_rad / DEG, sqrt(r->sum_err2_track / nt));
    fprintf(f, "TRACKING above the bound (%.2f m, %.1f deg): %llu cycles, longest run %llu (allowed %u)\n",
            SOAK_MAX_ERR_M, SOAK_MAX_ERR_RAD / DEG, (unsigned long long)r->track_over,
            (unsigned long long)r->max_over_run, SOAK_SAY_WITHIN);
    fprintf(f, "error in any state: max %.3f m\n", r->max_err_any_m);
    fprintf(f, "NEES <= 11.34 (chi2 3 dof, 99 %%) while TRACKING: %.4f of cycles\n", (double)r->nees_in / nt);
    fprintf(f, "kidnaps followed by LOST: %llu of %llu\n", (unsigned long long)r->kidnaps_found,
            (unsigned long long)r->n_fault[F_KIDNAP]);
    fprintf(f, "telegrams: %llu sent, %llu decoded, %llu decode refused, %llu unknown stamp\n",
            (unsigned long long)r->telegrams_sent, (unsigned long long)r->telegrams_decoded,
            (unsigned long long)r->decode_fail, (unsigned long long)r->stamp_unknown);
    const lloc_sick_parser_stats_t *ps = &g_parser.stats;
    fprintf(f, "parser: telegrams_ok %u crc_errors %u bad_len %u skipped_bytes %u\n", ps->telegrams_ok,
            ps->crc_errors, ps->bad_len, ps->skipped_bytes);
    fprintf(f, "odom: n_steps %u n_jumps %u n_reanchors %u\n", g_loc.odom.n_steps, g_loc.odom.n_jumps,
            g_loc.odom.n_reanchors);
    const lloc_ekf_stats_t *es = &g_loc.ekf.stats;
    fprintf(f, "ekf: predicts %u line_fused %u line_gated %u heading_fused %u heading_gated %u "
               "rejected_nonfinite %u rejected_not_pd %u consider_evicted %u stamp %u\n",
            es->predicts, es->line_fused, es->line_gated, es->heading_fused, es->heading_gated,
            es->rejected_nonfinite, es->rejected_not_pd, es->consider_evicted, g_loc.ekf.cs.slots.stamp);
    fprintf(f, "faults injected:\n");
    for (unsigned i = 0; i < F_COUNT; ++i) {
        fprintf(f, "  %-15s %10llu  (%g per %s: %s)\n", k_fault[i].name, (unsigned long long)r->n_fault[i],
                k_fault[i].rate, k_fault[i].per, k_fault[i].what);
    }
    fprintf(f, "localizer counters:\n");
    for (unsigned i = 0; i < N_CNT; ++i) {
        fprintf(f, "  %-18s %10u\n", k_cnt_name[i], arr[i]);
    }
}

typedef struct {
    uint32_t prev_cnt[N_CNT];
    uint32_t accepted;
    uint64_t over_run;
    uint64_t lost_run;
    int kidnap_pending;
} chk_t;

/* Every check of one step's diag; 0 ok. */
static int prv_check(uint64_t k, const plant_t *pl, chk_t *ck, report_t *rep, int time_repeat)
{
    static char msg[256];
    if (g_diag.status != LLOC_OK && !(time_repeat && g_diag.status == LLOC_ERR_STATE)) {
        snprintf(msg, sizeof msg, "step returned %s", lloc_status_str(g_diag.status));
        return prv_fail(k, msg);
    }
    const char *pp = prv_p_problem(&g_diag);
    if (pp != NULL) {
        snprintf(msg, sizeof msg, "%s (P = [%g %g %g; %g %g %g; %g %g %g])", pp, (double)g_diag.P[0][0],
                 (double)g_diag.P[0][1], (double)g_diag.P[0][2], (double)g_diag.P[1][0], (double)g_diag.P[1][1],
                 (double)g_diag.P[1][2], (double)g_diag.P[2][0], (double)g_diag.P[2][1], (double)g_diag.P[2][2]);
        return prv_fail(k, msg);
    }
    uint32_t cur[N_CNT];
    prv_cnt_arr(&g_diag.counters, cur);
    if (g_diag.status == LLOC_OK) {
        ck->accepted++;
    }
    if (cur[0] != ck->accepted) {
        snprintf(msg, sizeof msg, "counters.cycles %u, %u steps accepted", cur[0], ck->accepted);
        return prv_fail(k, msg);
    }
    for (unsigned i = 1; i < N_CNT; ++i) {
        if (i != CNT_MAP_LINES && cur[i] < ck->prev_cnt[i]) {
            snprintf(msg, sizeof msg, "counter %s went back from %u to %u", k_cnt_name[i], ck->prev_cnt[i], cur[i]);
            return prv_fail(k, msg);
        }
    }
    memcpy(ck->prev_cnt, cur, sizeof cur);
    if (time_repeat) {
        return 0;  /* the refused step: its state is the previous one's */
    }
    const double ex = (double)g_diag.pose.x_m - pl->p.x, ey = (double)g_diag.pose.y_m - pl->p.y;
    const double eth = prv_wrap((double)g_diag.pose.theta_rad - pl->p.th);
    const double em = hypot(ex, ey);
    const uint8_t state = g_diag.integ.state;
    trace_t *tr = &g_trace[g_trace_n++ % TRACE_N];
    *tr = (trace_t){k, g_diag.flags, state, g_diag.integ.reasons, g_diag.n_segments, g_diag.n_pairs, (float)em,
                    (float)(eth / DEG), (float)g_diag.integ.explained_share, (float)sqrt((double)g_diag.P[0][0] + (double)g_diag.P[1][1]),
                    (float)(sqrt((double)g_diag.P[2][2]) / DEG), g_cycle_faults};
    g_cycle_faults = 0u;
    rep->state_cycles[state < 3u ? state : 2u]++;
    rep->max_err_any_m = fmax(rep->max_err_any_m, em);
    if (state == LLOC_INTEG_LOST) {
        ck->lost_run++;
        if (ck->lost_run > rep->max_lost_run) {
            rep->max_lost_run = ck->lost_run;
        }
        if (ck->kidnap_pending) {
            rep->kidnaps_found++;
            ck->kidnap_pending = 0;
        }
    } else {
        ck->lost_run = 0;
    }
    if (state == LLOC_INTEG_TRACKING) {
        const int over = em > SOAK_MAX_ERR_M || fabs(eth) > SOAK_MAX_ERR_RAD;
        if (over) {
            ck->over_run++;
            rep->track_over++;
            if (ck->over_run > rep->max_over_run) {
                rep->max_over_run = ck->over_run;
            }
            if (ck->over_run > SOAK_SAY_WITHIN) {
                snprintf(msg, sizeof msg,
                         "TRACKING with error %.3f m, %.2f deg (bound %.2f m, %.1f deg) for %llu cycles", em,
                         fabs(eth) / DEG, SOAK_MAX_ERR_M, SOAK_MAX_ERR_RAD / DEG, (unsigned long long)ck->over_run);
                return prv_fail(k, msg);
            }
        } else {
            ck->over_run = 0;
            rep->max_err_track_m = fmax(rep->max_err_track_m, em);
            rep->max_err_track_rad = fmax(rep->max_err_track_rad, fabs(eth));
            rep->sum_err2_track += em * em;
            rep->n_track_in++;
            const double e[3] = {ex, ey, eth};
            rep->nees_in += prv_nees(&g_diag, e) <= 11.34 ? 1u : 0u;
        }
    } else {
        ck->over_run = 0;
    }
    return 0;
}

static double prv_now(void)
{
    struct timespec ts;
    (void)timespec_get(&ts, TIME_UTC);  /* C11; a wall-clock figure, never a verdict */
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    args_t a;
    if (!prv_args(argc, argv, &a)) {
        fprintf(stderr, "usage: soak [--cycles N] [--seed S] [--counter-bits 16|32] [--no-kidnap] [--report FILE]\n");
        return 2;
    }
    static plant_t pl;
    static report_t rep;
    static lrf_t lr;
    static chk_t ck;
    cam_t cam = {0, 0};
    memset(&pl, 0, sizeof pl);
    pl.rng.s = 0x9E3779B97F4A7C15ull ^ (a.seed * 0xD1B54A32D192ED03ull);
    if (pl.rng.s == 0u) {
        pl.rng.s = 1u;
    }
    pl.p = (pose_t){1.0, 1.0, 0.3};
    pl.enc0 = 0x100000000ull - 30000u;  /* both widths wrap within the first minute */
    prv_new_waypoint(&pl);

    const lloc_config_t cfg = prv_config(a.bits);
    pl.mpt = (double)lloc_odom_m_per_tick(&cfg.odom);
    const lloc_pose_t p0 = {(lloc_real_t)pl.p.x, (lloc_real_t)pl.p.y, (lloc_real_t)pl.p.th};
    if (lloc_loc_init(&g_loc, &cfg, &p0) != LLOC_OK || !prv_set_map()) {
        fprintf(stderr, "soak: localizer init failed\n");
        return 2;
    }
    lloc_sick_parser_init(&g_parser);
    lloc_sick_parser_set_adr_filter(&g_parser, LLOC_SICK_ADDR_REPLY);

    const double wall0 = prv_now();
    uint64_t t_prev = 0;
    for (uint64_t k = 0; k < a.cycles; ++k) {
        const uint64_t t = T0_US + k * TS_US;
        if (k > 0u) {
            prv_plant_move(&pl, t);
            if (prv_hit(&pl.rng, k_fault[F_KIDNAP].rate) && !a.no_kidnap) {
                prv_kidnap(&pl, &rep);
                ck.kidnap_pending = 1;
            }
        }
        if (pl.p.x < SAFE_MARGIN || pl.p.x > ROOM_W - SAFE_MARGIN || pl.p.y < SAFE_MARGIN ||
            pl.p.y > ROOM_H - SAFE_MARGIN) {
            fprintf(stderr, "soak: plant error at cycle %llu: the robot left the room\n", (unsigned long long)k);
            return 2;
        }
        lloc_loc_input_t in;
        memset(&in, 0, sizeof in);
        in.t_us = t;
        prv_encoders(&pl, &in, &rep);
        const int got = prv_lrf_cycle(&pl, &lr, t, &rep);
        if (got < 0) {
            fprintf(stderr, "soak: plant error at cycle %llu: telegram\n", (unsigned long long)k);
            return 2;
        }
        in.scan = got ? &g_scan : NULL;
        rep.scans_given += got ? 1u : 0u;
        prv_heading(&pl, &cam, t, &in, &rep);
        if (k > 0u && prv_hit(&pl.rng, k_fault[F_TIME_REPEAT].rate)) {
            rep.n_fault[F_TIME_REPEAT]++;
            g_cycle_faults |= 1u << F_TIME_REPEAT;
            lloc_loc_input_t dup = in;
            dup.t_us = t_prev;
            const lloc_status_t st_dup = lloc_loc_step(&g_loc, &dup, &g_diag);
            if (st_dup != LLOC_ERR_STATE || g_diag.status != st_dup) {
                return prv_fail(k, "a repeated cycle time was not refused");
            }
            if (prv_check(k, &pl, &ck, &rep, 1) != 0) {
                return 1;
            }
        }
        const lloc_status_t st = lloc_loc_step(&g_loc, &in, &g_diag);
        if (st != g_diag.status) {
            return prv_fail(k, "the step's status and its diag's differ");
        }
        if (prv_check(k, &pl, &ck, &rep, 0) != 0) {
            prv_write_report(&a, &rep, stderr);
            return 1;
        }
        t_prev = t;
        rep.cycles = k + 1u;
        if (a.cycles >= 100000u && (k + 1u) % (a.cycles / 10u) == 0u) {
            fprintf(stderr, "soak: %llu / %llu cycles\n", (unsigned long long)(k + 1u), (unsigned long long)a.cycles);
        }
    }
    rep.wall_s = prv_now() - wall0;
    prv_write_report(&a, &rep, stdout);
    if (a.report != NULL) {
        FILE *f = fopen(a.report, "w");
        if (f == NULL) {
            fprintf(stderr, "soak: cannot write %s\n", a.report);
            return 2;
        }
        prv_write_report(&a, &rep, f);
        fclose(f);
    }
    printf("soak: ok, no violation\n");
    return 0;
}
