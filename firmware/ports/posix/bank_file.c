/* posix port: flash banks emulated in RAM and mirrored to a file (posix_port.h, "bank files").
 * One module for both flashes of the port: the config banks (--flash, flash_file.c) and the map
 * banks (--map-store), which differ only in their sizes, their erase unit and their messages.
 *
 * NOR semantics as on the real parts: an erase sets whole sectors to 0xFF; a write may only clear
 * bits (1 -> 0), and a write that would set one is refused (LLOC_ERR_IO) with nothing changed. The
 * file is created erased when missing and locked against a second lineloc-fw on the same file.
 * Every erase and write goes to the file before the call returns, so a killed firmware leaves the
 * file exactly as far as the last completed call (what the stores' power-loss designs expect). */
#include "posix_port.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static uint32_t prv_total(const lloc_posix_bankfile_t *bf) { return (uint32_t)bf->banks * bf->bank_size; }

static bool prv_pwrite_all(const lloc_posix_bankfile_t *bf, uint32_t off, const uint8_t *src, uint32_t n)
{
    uint32_t done = 0u;
    while (done < n) { /* bounded: each pass writes > 0 bytes or fails */
        const ssize_t w = pwrite(bf->fd, src + done, n - done, (off_t)(off + done));
        if (w < 0 && errno == EINTR) {
            continue;
        }
        if (w <= 0) {
            return false;
        }
        done += (uint32_t)w;
    }
    return true;
}

/* Read the whole file into the image; NULL, or what went wrong ("short file" at an early EOF). */
static const char *prv_pread_all(lloc_posix_bankfile_t *bf)
{
    const uint32_t size = prv_total(bf);
    uint32_t done = 0u;
    while (done < size) {
        const ssize_t r = pread(bf->fd, bf->ram + done, size - done, (off_t)done);
        if (r < 0 && errno == EINTR) {
            continue;
        }
        if (r <= 0) {
            return r < 0 ? strerror(errno) : "short file";
        }
        done += (uint32_t)r;
    }
    return NULL;
}

/* The message "OPTION PATH: what: reason", the file closed. */
static bool prv_fail(lloc_posix_bankfile_t *bf, const char *path, const char *what, const char *why, char *err,
                     size_t errlen)
{
    (void)snprintf(err, errlen, "%s %s: %s%s%s", bf->option, path, what, *what != '\0' ? ": " : "", why);
    lloc_posix_bankfile_close(bf);
    return false;
}

bool lloc_posix_bankfile_open(lloc_posix_bankfile_t *bf, const char *path, char *err, size_t errlen)
{
    const uint32_t size = prv_total(bf);
    memset(bf->ram, 0xFF, size);
    bf->ready = true;
    if (path == NULL) {
        return true;
    }
    bf->fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (bf->fd < 0) {
        return prv_fail(bf, path, "", strerror(errno), err, errlen);
    }
    struct flock lk;
    memset(&lk, 0, sizeof lk);
    lk.l_type = F_WRLCK;
    lk.l_whence = SEEK_SET;
    if (fcntl(bf->fd, F_SETLK, &lk) != 0) {
        char why[128];
        (void)snprintf(why, sizeof why, "in use by another process (%s)", strerror(errno));
        return prv_fail(bf, path, "", why, err, errlen);
    }
    struct stat st;
    if (fstat(bf->fd, &st) != 0) {
        return prv_fail(bf, path, "stat", strerror(errno), err, errlen);
    }
    if (st.st_size == 0) {
        if (!prv_pwrite_all(bf, 0u, bf->ram, size) || fsync(bf->fd) != 0) {
            return prv_fail(bf, path, "cannot create the erased image", strerror(errno), err, errlen);
        }
        lloc_posix_log("%s %s: created, %u banks of %u bytes, erased", bf->option, path, (unsigned)bf->banks,
                       bf->bank_size);
        return true;
    }
    if (st.st_size != (off_t)size) {
        char why[160];
        (void)snprintf(why, sizeof why, "size %lld bytes, expected %u (%u banks of %u); not a lineloc-fw %s?",
                       (long long)st.st_size, size, (unsigned)bf->banks, bf->bank_size, bf->noun);
        return prv_fail(bf, path, "", why, err, errlen);
    }
    const char *why = prv_pread_all(bf);
    if (why != NULL) {
        return prv_fail(bf, path, "read", why, err, errlen);
    }
    return true;
}

void lloc_posix_bankfile_close(lloc_posix_bankfile_t *bf)
{
    if (bf->fd >= 0) {
        (void)fsync(bf->fd);
        (void)close(bf->fd); /* also drops the lock */
        bf->fd = -1;
    }
}

static bool prv_range_ok(const lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t offset, uint32_t n)
{
    return bf->ready && bank < bf->banks && offset <= bf->bank_size && n <= bf->bank_size - offset;
}

const uint8_t *lloc_posix_bankfile_base(const lloc_posix_bankfile_t *bf, uint8_t bank)
{
    return bank < bf->banks ? &bf->ram[(size_t)bank * bf->bank_size] : NULL;
}

lloc_status_t lloc_posix_bankfile_erase(lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t n)
{
    if (!prv_range_ok(bf, bank, 0u, n)) {
        return LLOC_ERR_ARG;
    }
    const uint32_t len = (n + bf->sector_size - 1u) / bf->sector_size * bf->sector_size;
    const uint32_t base = (uint32_t)bank * bf->bank_size;
    memset(&bf->ram[base], 0xFF, len);
    if (bf->fd >= 0 && !prv_pwrite_all(bf, base, &bf->ram[base], len)) {
        lloc_posix_log("%s: erase bank %u: %s", bf->name, (unsigned)bank, strerror(errno));
        return LLOC_ERR_IO;
    }
    if (bf->log_erase) {
        lloc_posix_log("%s: bank %u: %u sectors of %u bytes erased", bf->name, (unsigned)bank, len / bf->sector_size,
                       bf->sector_size);
    }
    return LLOC_OK;
}

lloc_status_t lloc_posix_bankfile_write(lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t offset, const uint8_t *src,
                                        uint32_t n)
{
    if (src == NULL || !prv_range_ok(bf, bank, offset, n)) {
        return LLOC_ERR_ARG;
    }
    const uint32_t base = (uint32_t)bank * bf->bank_size + offset;
    for (uint32_t i = 0u; i < n; i++) {
        if ((bf->ram[base + i] & src[i]) != src[i]) {
            lloc_posix_log("%s: write bank %u offset %u: byte %u would set bits (0x%02X over 0x%02X): "
                           "refused, erase first",
                           bf->name, (unsigned)bank, offset, offset + i, src[i], bf->ram[base + i]);
            return LLOC_ERR_IO;
        }
    }
    memcpy(&bf->ram[base], src, n);
    if (bf->fd >= 0 && !prv_pwrite_all(bf, base, src, n)) {
        lloc_posix_log("%s: write bank %u: %s", bf->name, (unsigned)bank, strerror(errno));
        return LLOC_ERR_IO;
    }
    return LLOC_OK;
}

lloc_status_t lloc_posix_bankfile_read(const lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t offset, uint8_t *dst,
                                       uint32_t n)
{
    if (dst == NULL || !prv_range_ok(bf, bank, offset, n)) {
        return LLOC_ERR_ARG;
    }
    memcpy(dst, &bf->ram[(uint32_t)bank * bf->bank_size + offset], n);
    return LLOC_OK;
}
