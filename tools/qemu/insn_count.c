/*
 * QEMU TCG plugin: executed guest instructions between two marker addresses (glib-free).
 *
 *   qemu-system-arm ... -plugin libinsn_count.so,begin=0xADDR,end=0xADDR,out=FILE
 *
 * Every executed instruction adds 1 to a counter (an inline op, no callback). When the
 * instruction at `begin` executes, the counter is latched; when the one at `end` executes, the
 * difference is recorded. At exit, FILE gets one line per begin/end pair: the number of
 * instructions executed from `begin` (inclusive) to `end` (exclusive), then a last line
 * "total N" with every instruction the guest executed. Single vCPU (the Cortex-M boards).
 *
 * Optional ranges=FILE: lines "START END BUCKET" (hex or decimal addresses, END exclusive, bucket
 * 0..63): every instruction whose address falls in a range also counts for its bucket, but only
 * while a begin/end pair is open; FILE's name is reused for the output's "bucket B N" lines (after
 * the pairs). A per-function or per-module breakdown of what the pairs executed (self time: an
 * instruction counts where it is, not for its caller). tools/fixed/m3_cycle_insns.py writes it.
 *
 * Used by tools/qemu/count_insns.py with begin/end = lloc_qemu_mark_begin/_end of the test image
 * (tests/target/qemu_core_main.c), so a pair is one lloc_loc_step call plus the few instructions
 * of the call sequence. Built by tools/qemu/build_plugin.sh against the qemu-plugin.h of
 * Debian's QEMU source package (the header is not shipped in a binary package).
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <qemu-plugin.h>

#include "plugin_args.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

static uint64_t g_total;     /* instructions executed so far */
static uint64_t g_begin_at;  /* g_total when `begin` last executed */
static int g_open;           /* a begin without its end yet */
static qp_args_t g_args;
static uint64_t *g_counts;
static size_t g_n;
static size_t g_cap;
#define PRV_MAX_BUCKETS 64
#define PRV_MAX_RANGES 4096
typedef struct {
    uint64_t start;
    uint64_t end;
    unsigned bucket;
} prv_range_t;
static prv_range_t g_ranges[PRV_MAX_RANGES];
static size_t g_n_ranges;
static uint64_t g_bucket[PRV_MAX_BUCKETS];      /* every execution in a bucket's ranges */
static uint64_t g_bucket_at[PRV_MAX_BUCKETS];   /* ... when `begin` last executed */
static uint64_t g_bucket_sum[PRV_MAX_BUCKETS];  /* ... summed over the closed pairs */
static int g_have_ranges;

static void prv_on_begin(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    (void)udata;
    g_begin_at = g_total;
    g_open = 1;
    memcpy(g_bucket_at, g_bucket, sizeof g_bucket);
}

static void prv_on_end(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    (void)udata;
    if (!g_open) {
        return;
    }
    g_open = 0;
    for (size_t b = 0; b < PRV_MAX_BUCKETS; ++b) {
        g_bucket_sum[b] += g_bucket[b] - g_bucket_at[b];
    }
    if (g_n == g_cap) {
        const size_t cap = g_cap ? 2 * g_cap : 1024;
        uint64_t *p = realloc(g_counts, cap * sizeof *p);
        if (p == NULL) {
            return;  /* out of memory: the pair is lost, the count file will be short */
        }
        g_counts = p;
        g_cap = cap;
    }
    g_counts[g_n++] = g_total - g_begin_at;
}

/* The bucket of an address (ranges sorted by start, disjoint), or -1. */
static int prv_bucket_of(uint64_t va)
{
    size_t lo = 0;
    size_t hi = g_n_ranges;
    while (lo < hi) {
        const size_t mid = lo + (hi - lo) / 2;
        if (va < g_ranges[mid].start) {
            hi = mid;
        } else if (va >= g_ranges[mid].end) {
            lo = mid + 1;
        } else {
            return (int)g_ranges[mid].bucket;
        }
    }
    return -1;
}

static int prv_cmp_range(const void *a, const void *b)
{
    const prv_range_t *x = a;
    const prv_range_t *y = b;
    return x->start < y->start ? -1 : (x->start > y->start ? 1 : 0);
}

static int prv_read_ranges(const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return -1;
    }
    unsigned long long s = 0;
    unsigned long long e = 0;
    unsigned b = 0;
    while (fscanf(f, "%llx %llx %u", &s, &e, &b) == 3) {
        if (g_n_ranges == PRV_MAX_RANGES || b >= PRV_MAX_BUCKETS || e <= s) {
            fclose(f);
            return -1;
        }
        g_ranges[g_n_ranges++] = (prv_range_t){s, e, b};
    }
    fclose(f);
    qsort(g_ranges, g_n_ranges, sizeof g_ranges[0], prv_cmp_range);
    return 0;
}

static void prv_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    const size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        const uint64_t va = qemu_plugin_insn_vaddr(insn);
        /* the marker callbacks first, then the count: `begin` itself is counted in the pair,
         * `end` is not (callbacks and inline ops run in registration order) */
        qp_register_markers(insn, &g_args, prv_on_begin, prv_on_end);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &g_total, 1);
        const int b = g_have_ranges ? prv_bucket_of(va) : -1;
        if (b >= 0) {
            qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &g_bucket[b], 1);
        }
    }
}

static void prv_exit(qemu_plugin_id_t id, void *udata)
{
    (void)id;
    (void)udata;
    FILE *f = fopen(g_args.out, "w");
    if (f == NULL) {
        qemu_plugin_outs("insn_count: cannot write the output file\n");
        return;
    }
    for (size_t i = 0; i < g_n; ++i) {
        fprintf(f, "%" PRIu64 "\n", g_counts[i]);
    }
    for (size_t b = 0; g_have_ranges && b < PRV_MAX_BUCKETS; ++b) {
        if (g_bucket_sum[b] != 0u) {
            fprintf(f, "bucket %zu %" PRIu64 "\n", b, g_bucket_sum[b]);
        }
    }
    fprintf(f, "total %" PRIu64 "\n", g_total);
    fclose(f);
}

/* ranges=FILE (the plugin's one option of its own) */
static int prv_option(const char *arg, void *ctx)
{
    (void)ctx;
    if (strncmp(arg, "ranges=", 7) != 0) {
        return QP_OPT_UNKNOWN;
    }
    if (prv_read_ranges(arg + 7) != 0) {
        fprintf(stderr, "insn_count: cannot read the ranges '%s'\n", arg + 7);
        return QP_OPT_FAILED;
    }
    g_have_ranges = 1;
    return QP_OPT_TAKEN;
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                           char **argv)
{
    (void)info;
    if (qp_parse_args("insn_count", argc, argv, &g_args, prv_option, NULL) != 0) {
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, prv_tb_trans);
    qemu_plugin_register_atexit_cb(id, prv_exit, NULL);
    return 0;
}
