/* posix port: CAN on a Linux SocketCAN interface (AF_CAN raw socket), --can socketcan:IFACE.
 * Compiled everywhere; on a kernel without CAN the socket call fails and we say so. */
#include "posix_port.h"

#include <errno.h>
#include <fcntl.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

static int prv_fd = -1;
static char prv_iface[IF_NAMESIZE + 1];

int lloc_posix_socketcan_fd(void) { return prv_fd; }

bool lloc_posix_socketcan_open(const char *iface, char *err, size_t errlen)
{
    if (strlen(iface) >= sizeof(prv_iface)) {
        (void)snprintf(err, errlen, "--can socketcan:%s: interface name too long", iface);
        return false;
    }
    const int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        const int e = errno;
        (void)snprintf(err, errlen,
                       "--can socketcan:%s: this kernel has no SocketCAN (socket(AF_CAN): %s); "
                       "use --can slcan-pty:LINK instead",
                       iface, strerror(e));
        return false;
    }
    const unsigned idx = if_nametoindex(iface);
    if (idx == 0u) {
        (void)snprintf(err, errlen, "--can socketcan:%s: no such interface (%s)", iface, strerror(errno));
        (void)close(fd);
        return false;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)idx;
    if (bind(fd, (const struct sockaddr *)(const void *)&addr, sizeof(addr)) != 0) {
        (void)snprintf(err, errlen, "--can socketcan:%s: bind: %s", iface, strerror(errno));
        (void)close(fd);
        return false;
    }
    (void)snprintf(prv_iface, sizeof(prv_iface), "%s", iface);
    prv_fd = fd;
    return true;
}

void lloc_posix_socketcan_close(void)
{
    if (prv_fd >= 0) {
        (void)close(prv_fd);
        prv_fd = -1;
    }
}

/* One frame: 1 pushed, 0 none waiting, -1 error. */
static int prv_read_one(char *err, size_t errlen)
{
    struct can_frame cf;
    const ssize_t r = read(prv_fd, &cf, sizeof(cf));
    if (r < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
            return 0;
        }
        (void)snprintf(err, errlen, "--can socketcan:%s: read: %s", prv_iface, strerror(errno));
        return -1;
    }
    if ((size_t)r != sizeof(cf)) {
        (void)snprintf(err, errlen, "--can socketcan:%s: short frame (%zd bytes)", prv_iface, r);
        return -1;
    }
    if ((cf.can_id & (CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u || cf.len > 8u) {
        return 1; /* remote and error frames: not data for the firmware (counted as read) */
    }
    lloc_hal_can_frame_t f;
    memset(&f, 0, sizeof(f));
    if ((cf.can_id & CAN_EFF_FLAG) != 0u) {
        f.id = (cf.can_id & CAN_EFF_MASK) | LLOC_HAL_CAN_EFF;
    } else {
        f.id = cf.can_id & CAN_SFF_MASK;
    }
    f.dlc = cf.len;
    memcpy(f.data, cf.data, 8u);
    (void)lloc_posix_can_rx_push(&f);  /* a full queue counts the frame as dropped */
    return 1;
}

long lloc_posix_socketcan_read_avail(size_t max, char *err, size_t errlen)
{
    long n = 0;
    for (size_t i = 0u; i < max && prv_fd >= 0; i++) {
        const int r = prv_read_one(err, errlen);
        if (r < 0) {
            return -1;
        }
        if (r == 0) {
            break;
        }
        n++;
    }
    return n;
}

bool lloc_posix_socketcan_read_exact(size_t n, int timeout_ms, char *err, size_t errlen)
{
    size_t got = 0u;
    struct timespec t0;
    (void)clock_gettime(CLOCK_MONOTONIC, &t0);
    while (got < n) {
        const int r = prv_read_one(err, errlen);
        if (r < 0) {
            return false;
        }
        if (r > 0) {
            got++;
            continue;
        }
        struct timespec now;
        (void)clock_gettime(CLOCK_MONOTONIC, &now);
        const long elapsed_ms = (long)(now.tv_sec - t0.tv_sec) * 1000L + (now.tv_nsec - t0.tv_nsec) / 1000000L;
        if (elapsed_ms >= timeout_ms) {
            (void)snprintf(err, errlen, "--can socketcan:%s: timeout: %zu of %zu announced frames arrived", prv_iface,
                           got, n);
            return false;
        }
        struct pollfd p = {.fd = prv_fd, .events = POLLIN, .revents = 0};
        (void)poll(&p, 1, (int)(timeout_ms - elapsed_ms));
    }
    return true;
}

lloc_status_t lloc_posix_socketcan_send(const lloc_hal_can_frame_t *f)
{
    if (prv_fd < 0) {
        return LLOC_ERR_IO;
    }
    struct can_frame cf;
    memset(&cf, 0, sizeof(cf));
    if ((f->id & LLOC_HAL_CAN_EFF) != 0u) {
        cf.can_id = (f->id & CAN_EFF_MASK) | CAN_EFF_FLAG;
    } else {
        cf.can_id = f->id & CAN_SFF_MASK;
    }
    cf.len = f->dlc;
    memcpy(cf.data, f->data, 8u);
    const ssize_t w = write(prv_fd, &cf, sizeof(cf));
    if (w == (ssize_t)sizeof(cf)) {
        return LLOC_OK;
    }
    if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
        return LLOC_ERR_FULL;
    }
    return LLOC_ERR_IO;
}
