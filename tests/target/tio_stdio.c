/* tio.h over stdio: the host twin of a QEMU test image (the same source, run as a process:
 * PROG IN OUT). File-scope state: this is the program's I/O port. */
#include "tio.h"

#include <stdio.h>
#include <stdlib.h>

static FILE *g_in;
static FILE *g_out;
static bool g_failed;
static const char *g_names[2];
static int g_n_names;

/* main() hands its arguments over first. */
void lloc_tio_set_args(int argc, char **argv);
void lloc_tio_set_args(int argc, char **argv)
{
    g_n_names = argc - 1;
    if (argc == 3) {
        g_names[0] = argv[1];
        g_names[1] = argv[2];
    }
}

bool lloc_tio_names(const char **in_name, const char **out_name)
{
    if (g_n_names != 2) {
        return false;
    }
    *in_name = g_names[0];
    *out_name = g_names[1];
    return true;
}

uint32_t lloc_tio_open(const char *in_name, const char *out_name)
{
    g_in = fopen(in_name, "rb");
    if (g_in == NULL) {
        return LLOC_TIO_EXIT_OPEN_IN;
    }
    g_out = fopen(out_name, "wb");
    return g_out == NULL ? LLOC_TIO_EXIT_OPEN_OUT : LLOC_TIO_EXIT_OK;
}

bool lloc_tio_read(void *dst, uint32_t n)
{
    if (dst != NULL) {
        return fread(dst, 1u, n, g_in) == n;
    }
    uint8_t skip[256];  /* read, not fseek: a skip past the end is a truncation, as on the target */
    while (n > 0u) {
        const uint32_t k = n < sizeof skip ? n : (uint32_t)sizeof skip;
        if (fread(skip, 1u, k, g_in) != k) {
            return false;
        }
        n -= k;
    }
    return true;
}

void lloc_tio_put(const void *src, uint32_t n)
{
    if (!g_failed && fwrite(src, 1u, n, g_out) != n) {
        g_failed = true;
    }
}

void lloc_tio_say(const char *s) { (void)fputs(s, stderr); }

void lloc_tio_finish(uint32_t code)
{
    if (g_out != NULL && fclose(g_out) != 0) {
        g_failed = true;
    }
    if (g_in != NULL) {
        (void)fclose(g_in);
    }
    exit((int)(g_failed && code == LLOC_TIO_EXIT_OK ? LLOC_TIO_EXIT_WRITE : code));
}
