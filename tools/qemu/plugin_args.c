/* The marker plugins' arguments and markers (plugin_args.h). */
#include "plugin_args.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* key=ADDR: 1 with *va when the whole value is a number, 0 otherwise */
static int prv_addr(const char *value, uint64_t *va)
{
    char *end = NULL;
    *va = strtoull(value, &end, 0);
    return end != value && *end == '\0';
}

int qp_parse_args(const char *name, int argc, char **argv, qp_args_t *a, qp_opt_fn opt, void *ctx)
{
    int have = 0;
    memset(a, 0, sizeof *a);
    for (int i = 0; i < argc; ++i) {
        const char *s = argv[i];
        int ok = 1;
        if (strncmp(s, "begin=", 6) == 0) {
            ok = prv_addr(s + 6, &a->begin_va);
            have |= ok ? 1 : 0;
        } else if (strncmp(s, "end=", 4) == 0) {
            ok = prv_addr(s + 4, &a->end_va);
            have |= ok ? 2 : 0;
        } else if (strncmp(s, "out=", 4) == 0) {
            ok = s[4] != '\0' && strlen(s + 4) < sizeof a->out;
            if (ok) {
                strcpy(a->out, s + 4);
                have |= 4;
            }
        } else {
            const int r = opt != NULL ? opt(s, ctx) : QP_OPT_UNKNOWN;
            if (r == QP_OPT_FAILED) {
                return -1;
            }
            ok = r == QP_OPT_TAKEN;
        }
        if (!ok) {
            fprintf(stderr, "%s: unknown or bad argument '%s'\n", name, s);
            return -1;
        }
    }
    if (have != 7) {
        fprintf(stderr, "%s: need begin=ADDR,end=ADDR,out=FILE\n", name);
        return -1;
    }
    return 0;
}

void qp_register_markers(struct qemu_plugin_insn *insn, const qp_args_t *a, qemu_plugin_vcpu_udata_cb_t on_begin,
                         qemu_plugin_vcpu_udata_cb_t on_end)
{
    const uint64_t va = qemu_plugin_insn_vaddr(insn);
    if (va == a->begin_va) {
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, QEMU_PLUGIN_CB_NO_REGS, NULL);
    }
    if (va == a->end_va) {
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS, NULL);
    }
}
