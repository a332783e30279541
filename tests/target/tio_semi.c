/* tio.h over ARM semihosting (qemu_semihost.h): the QEMU test images. Semihosting calls are
 * slow, so both files are buffered. File-scope state: this is an image's I/O port. */
#include "tio.h"

#include "qemu_semihost.h"

#define PRV_OPEN_RB 1u  /* fopen mode "rb" */
#define PRV_OPEN_WB 5u  /* "wb" */

typedef struct {
    int32_t fh;
    uint32_t pos;
    uint32_t len;
    bool eof;
    uint8_t buf[4096];
} prv_in_t;

typedef struct {
    int32_t fh;
    uint32_t len;
    bool failed;
    uint8_t buf[2048];
} prv_out_t;

static prv_in_t g_in = {-1, 0u, 0u, false, {0u}};
static prv_out_t g_out = {-1, 0u, false, {0u}};
static char g_cmd[512];

static int32_t prv_open(const char *name, uint32_t mode)
{
    const uint32_t blk[3] = {(uint32_t)(uintptr_t)name, mode, (uint32_t)strlen(name)};
    return lloc_semi(LLOC_SEMI_OPEN, blk);
}

static void prv_close(int32_t fh)
{
    const uint32_t blk[1] = {(uint32_t)fh};
    (void)lloc_semi(LLOC_SEMI_CLOSE, blk);
}

/* The command line "NAME IN OUT": split in place (no spaces inside the names). */
bool lloc_tio_names(const char **in_name, const char **out_name)
{
    const uint32_t cblk[2] = {(uint32_t)(uintptr_t)g_cmd, (uint32_t)sizeof g_cmd - 1u};
    if (lloc_semi(LLOC_SEMI_GET_CMDLINE, cblk) != 0) {
        return false;
    }
    const char *tok[3] = {NULL, NULL, NULL};
    int n = 0;
    char *p = g_cmd;
    while (*p != '\0' && n < 3) {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p == '\0') {
            break;
        }
        tok[n++] = p;
        while (*p != '\0' && *p != ' ') {
            ++p;
        }
    }
    while (*p == ' ') {
        *p++ = '\0';
    }
    if (n != 3 || *p != '\0') {
        return false;
    }
    *in_name = tok[1];
    *out_name = tok[2];
    return true;
}

uint32_t lloc_tio_open(const char *in_name, const char *out_name)
{
    g_in.fh = prv_open(in_name, PRV_OPEN_RB);
    if (g_in.fh < 0) {
        return LLOC_TIO_EXIT_OPEN_IN;
    }
    g_out.fh = prv_open(out_name, PRV_OPEN_WB);
    return g_out.fh < 0 ? LLOC_TIO_EXIT_OPEN_OUT : LLOC_TIO_EXIT_OK;
}

static void prv_fill(void)
{
    const uint32_t blk[3] = {(uint32_t)g_in.fh, (uint32_t)(uintptr_t)g_in.buf, (uint32_t)sizeof g_in.buf};
    const int32_t not_read = lloc_semi(LLOC_SEMI_READ, blk);
    g_in.pos = 0;
    if (not_read < 0 || (uint32_t)not_read > sizeof g_in.buf) {
        g_in.len = 0;
    } else {
        g_in.len = (uint32_t)sizeof g_in.buf - (uint32_t)not_read;
    }
    g_in.eof = g_in.len == 0u;
}

bool lloc_tio_read(void *dst, uint32_t n)
{
    uint8_t *d = dst;
    while (n > 0u) {
        if (g_in.pos == g_in.len) {
            prv_fill();
            if (g_in.eof) {
                return false;
            }
        }
        uint32_t k = g_in.len - g_in.pos;
        if (k > n) {
            k = n;
        }
        if (d != NULL) {
            memcpy(d, &g_in.buf[g_in.pos], k);
            d += k;
        }
        g_in.pos += k;
        n -= k;
    }
    return true;
}

static void prv_flush(void)
{
    if (g_out.len > 0u && !g_out.failed) {
        const uint32_t blk[3] = {(uint32_t)g_out.fh, (uint32_t)(uintptr_t)g_out.buf, g_out.len};
        g_out.failed = lloc_semi(LLOC_SEMI_WRITE, blk) != 0;  /* returns the bytes NOT written */
    }
    g_out.len = 0;
}

void lloc_tio_put(const void *src, uint32_t n)
{
    const uint8_t *s = src;
    while (n > 0u) {
        if (g_out.len == sizeof g_out.buf) {
            prv_flush();
        }
        uint32_t k = (uint32_t)sizeof g_out.buf - g_out.len;
        if (k > n) {
            k = n;
        }
        memcpy(&g_out.buf[g_out.len], s, k);
        g_out.len += k;
        s += k;
        n -= k;
    }
}

void lloc_tio_say(const char *s) { lloc_semi_say(s); }

void lloc_tio_finish(uint32_t code)
{
    if (g_out.fh > 0) {
        prv_flush();
        prv_close(g_out.fh);
    }
    if (g_in.fh > 0) {
        prv_close(g_in.fh);
    }
    lloc_semi_exit(g_out.failed && code == LLOC_TIO_EXIT_OK ? LLOC_TIO_EXIT_WRITE : code);
    for (;;) {
        /* lloc_semi_exit does not return */
    }
}
