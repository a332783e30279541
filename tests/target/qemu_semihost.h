/*
 * ARM semihosting for the QEMU test images (tests/target/qemu_core_main.c,
 * tools/bench/reloc_m4f/bench.c): ARM DUI 0471 "Semihosting operations", bkpt 0xAB on the M
 * profile, as QEMU implements it with -semihosting-config enable=on,target=native. Header only:
 * each image is one translation unit and calls what it needs.
 */
#ifndef LLOC_QEMU_SEMIHOST_H
#define LLOC_QEMU_SEMIHOST_H

#include <stdint.h>

#define LLOC_SEMI_OPEN          0x01u
#define LLOC_SEMI_CLOSE         0x02u
#define LLOC_SEMI_WRITE0        0x04u
#define LLOC_SEMI_WRITE         0x05u
#define LLOC_SEMI_READ          0x06u
#define LLOC_SEMI_GET_CMDLINE   0x15u
#define LLOC_SEMI_EXIT_EXTENDED 0x20u
#define LLOC_SEMI_ADP_STOPPED_APPLICATION_EXIT 0x20026u

/* The image's hooks: the fault handlers of qemu_startup.s call lloc_qemu_fault; the counting
 * plugin (tools/qemu/insn_count.c) counts from lloc_qemu_mark_begin to lloc_qemu_mark_end. */
void lloc_qemu_fault(void);
void lloc_qemu_mark_begin(uint32_t mark);
void lloc_qemu_mark_end(uint32_t mark);

static inline int32_t lloc_semi(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

/* Exit QEMU with code (SYS_EXIT_EXTENDED: the code reaches QEMU's exit status). */
static inline void lloc_semi_exit(uint32_t code)
{
    const uint32_t blk[2] = {LLOC_SEMI_ADP_STOPPED_APPLICATION_EXIT, code};
    (void)lloc_semi(LLOC_SEMI_EXIT_EXTENDED, blk);
    for (;;) {
        /* not reached under QEMU */
    }
}

/* A NUL-terminated string to QEMU's stderr. */
static inline void lloc_semi_say(const char *s) { (void)lloc_semi(LLOC_SEMI_WRITE0, s); }

#endif /* LLOC_QEMU_SEMIHOST_H */
