/*
 * What the marker plugins (insn_count.c, insn_prof.c) share: their arguments and their begin/end
 * markers. Both take begin=ADDR,end=ADDR,out=FILE (ADDR in C notation: 0x... or decimal; FILE
 * shorter than QP_OUT_MAX) and options of their own, handed to the plugin's callback.
 */
#ifndef LINELOC_TOOLS_QEMU_PLUGIN_ARGS_H
#define LINELOC_TOOLS_QEMU_PLUGIN_ARGS_H

#include <stdint.h>

#include <qemu-plugin.h>

#define QP_OUT_MAX 4096u

typedef struct {
    uint64_t begin_va;   /* the begin marker's address */
    uint64_t end_va;     /* the end marker's */
    char out[QP_OUT_MAX];/* the output file */
} qp_args_t;

/* A plugin's own option: QP_OPT_TAKEN (used), QP_OPT_UNKNOWN (not one of its options) or
 * QP_OPT_FAILED (its value is bad: the callback has said why on stderr). */
#define QP_OPT_TAKEN 0
#define QP_OPT_UNKNOWN 1
#define QP_OPT_FAILED 2
typedef int (*qp_opt_fn)(const char *arg, void *ctx);

/* Parse argv into *a; every argument that is not begin=, end= or out= goes to opt (may be NULL:
 * none). 0, or -1 with the error on stderr, prefixed "NAME: " (an unknown or bad argument, an
 * option's failure, or begin / end / out missing). */
int qp_parse_args(const char *name, int argc, char **argv, qp_args_t *a, qp_opt_fn opt, void *ctx);

/* Register on_begin / on_end as the callbacks of insn when it is at a marker's address (called
 * for every instruction of a translated block; registered before any count on that instruction,
 * so the callbacks run first). */
void qp_register_markers(struct qemu_plugin_insn *insn, const qp_args_t *a, qemu_plugin_vcpu_udata_cb_t on_begin,
                         qemu_plugin_vcpu_udata_cb_t on_end);

#endif /* LINELOC_TOOLS_QEMU_PLUGIN_ARGS_H */
