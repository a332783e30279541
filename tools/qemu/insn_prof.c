/*
 * QEMU TCG plugin: executed guest instructions per translation block, inside every second
 * begin/end marker pair (glib-free; the sibling of insn_count.c).
 *
 *   qemu-system-arm ... -plugin libinsn_prof.so,begin=0xADDR,end=0xADDR,out=FILE[,odd=0|1]
 *
 * Counting is on from `begin` to `end` of the pairs whose index (0, 1, 2, ... in execution order)
 * is odd (odd=1, the default) or even (odd=0). Each translated block has a record; when the
 * block runs with counting on, its instruction count and one execution are added (a callback per
 * block: slower than insn_count's inline counter, exact all the same). A block ends at a branch
 * (or where QEMU cut it): when the next block that runs does not start at the first byte after
 * it, its last instruction was a taken branch (a call, a return, a jump taken) and it counts one
 * "taken". At exit FILE gets one line per block that ran: "vaddr instructions executions taken
 * bytes" (hex, then decimal). tools/fixed/m3_profile.py maps the blocks to functions (`make
 * fixed-m3-profile`, docs/fixed-point.md): a block's start that is a function's entry counts one
 * call of it; tools/fixed/m3_cpi.py prices every instruction with the Cortex-M3's timings (the
 * taken branches pay the pipeline refill).
 * Single vCPU (the Cortex-M boards).
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <qemu-plugin.h>

#include "plugin_args.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

typedef struct prv_tb {
    uint64_t va;
    uint64_t n_insns;
    uint64_t insns;  /* executed with counting on */
    uint64_t execs;
    uint64_t taken;  /* executions after which the next block did not start right after this one */
    uint64_t bytes;  /* from va to the end of its last instruction */
    struct prv_tb *next;
} prv_tb_t;

static prv_tb_t *g_tbs;      /* every translated block (a block retranslated gets a second record) */
static int g_on;             /* counting */
static uint64_t g_n_begin;   /* begin markers seen */
static uint64_t g_want_odd = 1u;
static qp_args_t g_args;
static prv_tb_t *g_prev;     /* the block that ran last while counting (NULL: none yet) */

static void prv_on_begin(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    (void)udata;
    g_on = (g_n_begin & 1u) == g_want_odd;
    g_n_begin++;
}

static void prv_on_end(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    (void)udata;
    g_on = 0;
    g_prev = NULL;  /* what runs between the pairs is not counted: neither is its first branch */
}

static void prv_on_tb(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    if (g_on) {
        prv_tb_t *t = udata;
        t->insns += t->n_insns;
        t->execs++;
        if (g_prev != NULL && t->va != g_prev->va + g_prev->bytes) {
            g_prev->taken++;
        }
        g_prev = t;
    }
}

static void prv_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    prv_tb_t *t = calloc(1, sizeof *t);
    if (t == NULL) {
        return;  /* out of memory: this block goes uncounted */
    }
    const size_t n = qemu_plugin_tb_n_insns(tb);
    t->va = qemu_plugin_tb_vaddr(tb);
    t->n_insns = n;
    if (n > 0u) {
        const struct qemu_plugin_insn *last = qemu_plugin_tb_get_insn(tb, n - 1u);
        t->bytes = qemu_plugin_insn_vaddr(last) + qemu_plugin_insn_size(last) - t->va;
    }
    t->next = g_tbs;
    g_tbs = t;
    for (size_t i = 0; i < n; ++i) {
        qp_register_markers(qemu_plugin_tb_get_insn(tb, i), &g_args, prv_on_begin, prv_on_end);
    }
    /* a block is counted by the state when it starts: the markers are one-instruction functions
     * (bx lr), so the end marker's instruction is counted instead of the begin marker's: the same
     * total per pair as insn_count.c */
    qemu_plugin_register_vcpu_tb_exec_cb(tb, prv_on_tb, QEMU_PLUGIN_CB_NO_REGS, t);
}

static void prv_exit(qemu_plugin_id_t id, void *udata)
{
    (void)id;
    (void)udata;
    FILE *f = fopen(g_args.out, "w");
    if (f == NULL) {
        qemu_plugin_outs("insn_prof: cannot write the output file\n");
        return;
    }
    for (const prv_tb_t *t = g_tbs; t != NULL; t = t->next) {
        if (t->execs != 0u) {
            fprintf(f, "%" PRIx64 " %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64 "\n", t->va, t->insns,
                    t->execs, t->taken, t->bytes);
        }
    }
    fclose(f);
}

/* odd=0|1 (the plugin's one option of its own) */
static int prv_option(const char *arg, void *ctx)
{
    (void)ctx;
    if (strcmp(arg, "odd=0") != 0 && strcmp(arg, "odd=1") != 0) {
        return QP_OPT_UNKNOWN;
    }
    g_want_odd = arg[4] == '1' ? 1u : 0u;
    return QP_OPT_TAKEN;
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                           char **argv)
{
    (void)info;
    if (qp_parse_args("insn_prof", argc, argv, &g_args, prv_option, NULL) != 0) {
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, prv_tb_trans);
    qemu_plugin_register_atexit_cb(id, prv_exit, NULL);
    return 0;
}
