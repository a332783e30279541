/* lineloc-fw: the firmware application on Linux (the posix SIL port). Options, wiring of the
 * devices to the HAL, the lockstep loop (--plant stdio) and the free-running loop. docs/sil.md. */
#include "posix_port.h"

#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lineloc/app.h"

#define PRV_MAX_SETS 128u
#define PRV_LINE_MAX 256u

static lloc_app_t prv_app;
static volatile sig_atomic_t prv_signal;
static char prv_err[LLOC_POSIX_ERRLEN];

static const char prv_usage[] =
    "usage: lineloc-fw [options]\n"
    "The lineloc firmware on Linux (software in the loop). See docs/sil.md.\n"
    "\n"
    "  --lrf PATH               the laser range finder UART: a tty or pty (raw 8N1)\n"
    "  --can slcan:PATH         CAN as an slcan adapter on a tty/pty whose other end is an slcan host\n"
    "  --can slcan-pty:LINK     ... on a new pty whose slave is symlinked to LINK\n"
    "                           (python-can: can.Bus(interface=\"slcan\", channel=LINK))\n"
    "  --can socketcan:IFACE    CAN on a SocketCAN interface (can0, vcan0)\n"
    "  --hostlink PATH          the hostlink UART on a tty/pty\n"
    "  --hostlink-pty LINK      ... on a new pty whose slave is symlinked to LINK\n"
    "  --flash FILE             config flash: two banks in FILE (created erased when missing);\n"
    "                           without it an erased flash in RAM (nothing persists)\n"
    "  --map-store FILE         map flash: two banks in FILE (created erased when missing), where\n"
    "                           `lineloc map upload` stores a map; without it the banks are in RAM\n"
    "  --set NAME=VALUE         set a parameter after the flash load (repeatable; one refused by a\n"
    "                           rule over several parameters is retried after the others)\n"
    "  --map FILE               the localizer's map: a 'lineloc-map 2' text file (docs/maps.md);\n"
    "                           give it with --set loc.map_source=1 (it wins over a stored map)\n"
    "  --encoder-bits 16|32     width of the wheel encoder counters (default 32)\n"
    "  --plant stdio            lockstep with a plant on stdin/stdout: ready / step / done / quit\n"
    "                           (without it: free running on CLOCK_MONOTONIC, encoders 0)\n"
    "  --version                print the version and exit\n"
    "  -h, --help               this text\n"
    "\n"
    "Exit codes: 0 ok (quit), 2 bad option or a device/file that cannot be opened,\n"
    "3 lockstep protocol error, I/O error or timeout, 128+N terminated by signal N.\n"
    "A --lrf or --hostlink device that fails while running (EIO, hang-up, unplugged) is not an\n"
    "exit: the line goes down and is reopened with backoff (docs/reliability.md).\n";

static void prv_on_signal(int sig) { prv_signal = sig; }

static void prv_cleanup(void)
{
    lloc_posix_can_log_stats();
    lloc_posix_uart_log_stats();
    for (unsigned u = 0u; u < (unsigned)LLOC_HAL_UART_COUNT; u++) {
        const uint32_t d = lloc_hal_uart_rx_dropped((lloc_hal_uart_t)u);
        if (d != 0u) {
            lloc_posix_log("%s: %u received bytes dropped (rx ring full)", lloc_posix_uart_chan((lloc_hal_uart_t)u)->what,
                           d);
        }
    }
    lloc_posix_chan_close(lloc_posix_uart_chan(LLOC_HAL_UART_LRF));
    lloc_posix_chan_close(lloc_posix_uart_chan(LLOC_HAL_UART_HOST));
    lloc_posix_can_close();
    lloc_posix_flash_close();
    lloc_posix_map_flash_close();
}

static void prv_die(int code, const char *fmt, ...) __attribute__((format(printf, 2, 3), noreturn));
static void prv_die(int code, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    (void)fprintf(stderr, "lineloc-fw: error: %s\n", buf);
    prv_cleanup();
    exit(code);
}

static void prv_check_signal(void)
{
    if (prv_signal != 0) {
        const int sig = (int)prv_signal;
        lloc_posix_log("terminated by signal %d (%s)", sig, sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "?");
        prv_cleanup();
        exit(128 + sig);
    }
}

/* One protocol line to stdout, written whole (stdout carries nothing else). */
static void prv_say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void prv_say(const char *fmt, ...)
{
    char buf[256];
    va_list ap;
    va_start(ap, fmt);
    const int n = vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    size_t off = 0u;
    while (n > 0 && off < (size_t)n) {
        const ssize_t w = write(STDOUT_FILENO, buf + off, (size_t)n - off);
        if (w < 0 && errno == EINTR) {
            prv_check_signal();
            continue;
        }
        if (w <= 0) {
            prv_die(LLOC_POSIX_EXIT_RUN, "stdout: %s (the plant went away?)", w < 0 ? strerror(errno) : "closed");
        }
        off += (size_t)w;
    }
}

/* ---- stdin lines -------------------------------------------------------------------------------- */

static char prv_in[4096];
static size_t prv_in_n;

/* The next line from stdin without its '\n' into line (NUL-terminated). false on EOF.
 * A line longer than PRV_LINE_MAX is a protocol error. */
static bool prv_read_line(char *line, size_t cap)
{
    for (;;) {
        char *nl = memchr(prv_in, '\n', prv_in_n);
        if (nl != NULL) {
            const size_t len = (size_t)(nl - prv_in);
            if (len >= cap) {
                prv_die(LLOC_POSIX_EXIT_RUN, "stdin: line longer than %zu characters", cap - 1u);
            }
            memcpy(line, prv_in, len);
            line[len] = '\0';
            memmove(prv_in, nl + 1, prv_in_n - len - 1u);
            prv_in_n -= len + 1u;
            return true;
        }
        if (prv_in_n >= cap) {
            prv_die(LLOC_POSIX_EXIT_RUN, "stdin: line longer than %zu characters", cap - 1u);
        }
        const ssize_t r = read(STDIN_FILENO, prv_in + prv_in_n, sizeof(prv_in) - prv_in_n);
        if (r < 0 && errno == EINTR) {
            prv_check_signal();
            continue;
        }
        if (r < 0) {
            prv_die(LLOC_POSIX_EXIT_RUN, "stdin: %s", strerror(errno));
        }
        if (r == 0) {
            if (prv_in_n > 0u) {
                prv_die(LLOC_POSIX_EXIT_RUN, "stdin: end of file inside a line (no '\\n')");
            }
            return false;
        }
        prv_in_n += (size_t)r;
    }
}

/* Strict decimal: digits only, no sign, no overflow past max. */
static bool prv_parse_u64(const char *s, uint64_t max, uint64_t *out)
{
    if (s == NULL || *s == '\0') {
        return false;
    }
    uint64_t v = 0u;
    for (size_t i = 0u; s[i] != '\0'; i++) {
        if (s[i] < '0' || s[i] > '9' || i >= 20u) {
            return false;
        }
        const uint64_t d = (uint64_t)(s[i] - '0');
        if (v > (max - d) / 10u) {
            return false;
        }
        v = v * 10u + d;
    }
    *out = v;
    return true;
}

/* ---- --set ---------------------------------------------------------------------------------------- */

/* NAME=VALUE into name (NUL-terminated); the value's text. Dies on a malformed item. */
static const char *prv_split_set(const char *item, char *name, size_t cap)
{
    const char *eq = strchr(item, '=');
    const size_t nl = eq != NULL ? (size_t)(eq - item) : 0u;
    if (eq == NULL || nl == 0u || nl >= cap) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "--set %s: expected NAME=VALUE", item);
    }
    memcpy(name, item, nl);
    name[nl] = '\0';
    return eq + 1;
}

/* Every --set, in order; one refused only by a rule over several parameters (LLOC_ERR_RANGE, e.g.
 * loc.start_unknown=1 before loc.map_source=1) is tried again after the others, as long as a pass
 * makes progress. The first one that stays refused ends the program. */
static void prv_apply_sets(const char *const *sets, size_t n_sets)
{
    static bool done[PRV_MAX_SETS];
    size_t left = n_sets;
    for (bool progress = true; left > 0u && progress;) {
        progress = false;
        for (size_t i = 0u; i < n_sets; i++) {
            char name[128];
            if (done[i]) {
                continue;
            }
            const char *value = prv_split_set(sets[i], name, sizeof name);
            const lloc_status_t st = lloc_app_set_param(&prv_app, name, value);
            if (st == LLOC_OK) {
                done[i] = true;
                progress = true;
                left--;
            } else if (st != LLOC_ERR_RANGE) {
                break;  /* not a value a later set could make acceptable: reported below */
            }
        }
    }
    for (size_t i = 0u; i < n_sets; i++) {
        char name[128];
        if (done[i]) {
            continue;
        }
        const lloc_status_t st = lloc_app_set_param(&prv_app, name, prv_split_set(sets[i], name, sizeof name));
        const char *why = st == LLOC_ERR_NOT_FOUND ? "no such parameter"
                          : st == LLOC_ERR_FORMAT  ? "not a valid value"
                          : st == LLOC_ERR_RANGE   ? "out of range, refused"
                                                   : "refused";
        prv_die(LLOC_POSIX_EXIT_USAGE, "--set %s: parameter '%s': %s (%s)", sets[i], name, why, lloc_status_str(st));
    }
}

/* ---- one pass ------------------------------------------------------------------------------------- */

static void prv_io_fail(void)
{
    prv_check_signal();
    prv_die(LLOC_POSIX_EXIT_RUN, "%s", prv_err);
}

/* An I/O error on a UART: its device failed. A line opened by path goes down and is reopened
 * with backoff (the app carries on without it); anything else ends the run as before. */
static void prv_uart_fail(lloc_hal_uart_t u)
{
    prv_check_signal();
    if (!lloc_posix_uart_fail(u, prv_err)) {
        prv_io_fail();
    }
}

/* Hostlink input: whatever has arrived (never counted, never waited for). */
static void prv_read_hostlink(void)
{
    lloc_posix_chan_t *h = lloc_posix_uart_chan(LLOC_HAL_UART_HOST);
    if (lloc_posix_chan_read_avail(h, LLOC_POSIX_RING_SIZE, lloc_posix_uart_sink, (void *)(uintptr_t)LLOC_HAL_UART_HOST,
                                   prv_err, sizeof(prv_err)) < 0) {
        prv_uart_fail(LLOC_HAL_UART_HOST);
    }
}

static void prv_flush_all(bool blocking, size_t *lrf_tx, size_t *can_tx, size_t *host_tx)
{
    if (!lloc_posix_chan_flush(lloc_posix_uart_chan(LLOC_HAL_UART_LRF), blocking, LLOC_POSIX_IO_TIMEOUT_MS, lrf_tx,
                               prv_err, sizeof(prv_err))) {
        prv_uart_fail(LLOC_HAL_UART_LRF);
    }
    *can_tx = 0u;
    lloc_posix_chan_t *c = lloc_posix_can_chan();
    if (c != NULL) {
        if (!lloc_posix_chan_flush(c, blocking, LLOC_POSIX_IO_TIMEOUT_MS, can_tx, prv_err, sizeof(prv_err))) {
            prv_io_fail();
        }
    } else if (lloc_posix_can_mode() == LLOC_POSIX_CAN_SOCKETCAN) {
        *can_tx = lloc_posix_can_take_tx_frames();
    }
    if (!lloc_posix_chan_flush(lloc_posix_uart_chan(LLOC_HAL_UART_HOST), blocking, LLOC_POSIX_IO_TIMEOUT_MS, host_tx,
                               prv_err, sizeof(prv_err))) {
        prv_uart_fail(LLOC_HAL_UART_HOST);
    }
}

static void prv_run_lockstep(void)
{
    char line[PRV_LINE_MAX + 1u];
    bool have_t = false;
    uint64_t last_t = 0u;
    const uint64_t enc_max = lloc_hal_encoder_bits() == 16u ? 0xFFFFu : 0xFFFFFFFFu;
    prv_say("ready lineloc-fw %s\n", LLOC_APP_VERSION);
    for (;;) { /* one step per line; ends on quit, EOF, an error or a signal */
        prv_check_signal();
        if (!prv_read_line(line, sizeof(line))) {
            prv_die(LLOC_POSIX_EXIT_RUN, "stdin: end of file before 'quit' (the plant went away?)");
        }
        prv_check_signal();
        if (strcmp(line, "quit") == 0) {
            size_t a = 0u, b = 0u, c = 0u;
            prv_flush_all(true, &a, &b, &c);
            prv_say("bye\n");
            return;
        }
        char copy[PRV_LINE_MAX + 1u];
        (void)snprintf(copy, sizeof(copy), "%s", line);
        char *tok[7] = {NULL};
        size_t nt = 0u;
        char *save = NULL;
        for (char *t = strtok_r(line, " ", &save); t != NULL && nt < 7u; t = strtok_r(NULL, " ", &save)) {
            tok[nt++] = t;
        }
        uint64_t t_us = 0u, el = 0u, er = 0u, lrf_n = 0u, can_n = 0u;
        if (nt != 6u || strcmp(tok[0], "step") != 0 || !prv_parse_u64(tok[1], UINT64_MAX, &t_us) ||
            !prv_parse_u64(tok[2], enc_max, &el) || !prv_parse_u64(tok[3], enc_max, &er) ||
            !prv_parse_u64(tok[4], 1000000u, &lrf_n) || !prv_parse_u64(tok[5], 1000000u, &can_n)) {
            prv_die(LLOC_POSIX_EXIT_RUN,
                    "stdin: malformed line '%s' (expected 'step <t_us> <enc_left> <enc_right> <lrf_n> <can_n>' "
                    "or 'quit')",
                    copy);
        }
        if (have_t && t_us <= last_t) {
            prv_die(LLOC_POSIX_EXIT_RUN, "stdin: time does not increase: step %" PRIu64 " after %" PRIu64, t_us,
                    last_t);
        }
        have_t = true;
        last_t = t_us;
        lloc_posix_set_time_us(t_us);
        lloc_posix_set_encoders((uint32_t)el, (uint32_t)er);
        lloc_posix_uart_service();  /* a hang-up noticed, a due reopen tried: on the plant's clock */

        if (!lloc_posix_chan_read_exact(lloc_posix_uart_chan(LLOC_HAL_UART_LRF), (size_t)lrf_n,
                                        LLOC_POSIX_IO_TIMEOUT_MS, lloc_posix_uart_sink,
                                        (void *)(uintptr_t)LLOC_HAL_UART_LRF, prv_err, sizeof(prv_err))) {
            prv_io_fail();
        }
        if (lloc_posix_can_mode() == LLOC_POSIX_CAN_SOCKETCAN) {
            if (!lloc_posix_socketcan_read_exact((size_t)can_n, LLOC_POSIX_IO_TIMEOUT_MS, prv_err, sizeof(prv_err))) {
                prv_io_fail();
            }
        } else if (can_n > 0u) {
            lloc_posix_chan_t *c = lloc_posix_can_chan();
            if (c == NULL) {
                prv_die(LLOC_POSIX_EXIT_RUN, "step: can_n %" PRIu64 " but no --can slcan channel", can_n);
            }
            if (!lloc_posix_chan_read_exact(c, (size_t)can_n, LLOC_POSIX_IO_TIMEOUT_MS, lloc_posix_slcan_sink, NULL,
                                            prv_err, sizeof(prv_err))) {
                prv_io_fail();
            }
        }
        prv_read_hostlink();
        lloc_app_poll(&prv_app);
        lloc_hal_watchdog_kick();
        size_t lrf_tx = 0u, can_tx = 0u, host_tx = 0u;
        prv_flush_all(true, &lrf_tx, &can_tx, &host_tx);
        prv_say("done %" PRIu64 " %zu %zu %zu\n", t_us, lrf_tx, can_tx, host_tx);
    }
}

static void prv_run_free(void)
{
    for (;;) { /* until a signal or an I/O error */
        prv_check_signal();
        lloc_posix_chan_t *lrf = lloc_posix_uart_chan(LLOC_HAL_UART_LRF);
        if (lloc_posix_chan_read_avail(lrf, LLOC_POSIX_RING_SIZE, lloc_posix_uart_sink,
                                       (void *)(uintptr_t)LLOC_HAL_UART_LRF, prv_err, sizeof(prv_err)) < 0) {
            prv_uart_fail(LLOC_HAL_UART_LRF);
        }
        lloc_posix_uart_service();
        lloc_posix_chan_t *c = lloc_posix_can_chan();
        if (c != NULL && lloc_posix_chan_read_avail(c, LLOC_POSIX_RING_SIZE, lloc_posix_slcan_sink, NULL, prv_err,
                                                    sizeof(prv_err)) < 0) {
            prv_io_fail();
        }
        if (lloc_posix_can_mode() == LLOC_POSIX_CAN_SOCKETCAN &&
            lloc_posix_socketcan_read_avail(64u, prv_err, sizeof(prv_err)) < 0) {
            prv_io_fail();
        }
        prv_read_hostlink();
        lloc_app_poll(&prv_app);
        lloc_hal_watchdog_kick();
        size_t a = 0u, b = 0u, d = 0u;
        prv_flush_all(false, &a, &b, &d);

        struct pollfd pf[4];
        nfds_t n = 0u;
        lloc_posix_chan_t *chans[3] = {lrf, c, lloc_posix_uart_chan(LLOC_HAL_UART_HOST)};
        for (size_t i = 0u; i < 3u; i++) {
            if (chans[i] != NULL && chans[i]->fd >= 0) {
                pf[n].fd = chans[i]->fd;
                pf[n].events = (short)(POLLIN | (chans[i]->tx.count > 0u ? POLLOUT : 0));
                pf[n].revents = 0;
                n++;
            }
        }
        if (lloc_posix_can_mode() == LLOC_POSIX_CAN_SOCKETCAN) {
            pf[n].fd = lloc_posix_socketcan_fd();
            pf[n].events = POLLIN;
            pf[n].revents = 0;
            n++;
        }
        if (poll(pf, n, 1) < 0 && errno != EINTR) {
            prv_die(LLOC_POSIX_EXIT_RUN, "poll: %s", strerror(errno));
        }
        /* a peer-less pty reports POLLHUP at once: the 1 ms bound is kept by sleeping */
        bool hup = false;
        for (nfds_t i = 0u; i < n; i++) {
            hup = hup || ((pf[i].revents & (POLLHUP | POLLERR)) != 0 && (pf[i].revents & POLLIN) == 0);
        }
        if (hup) {
            (void)usleep(1000);
        }
    }
}

/* ---- options -------------------------------------------------------------------------------------- */

enum { OPT_LRF = 256, OPT_CAN, OPT_HOSTLINK, OPT_HOSTLINK_PTY, OPT_FLASH, OPT_SET, OPT_MAP, OPT_PLANT, OPT_ENC_BITS, OPT_VERSION,
       OPT_MAP_STORE };

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"lrf", required_argument, NULL, OPT_LRF},
        {"can", required_argument, NULL, OPT_CAN},
        {"hostlink", required_argument, NULL, OPT_HOSTLINK},
        {"hostlink-pty", required_argument, NULL, OPT_HOSTLINK_PTY},
        {"flash", required_argument, NULL, OPT_FLASH},
        {"set", required_argument, NULL, OPT_SET},
        {"map", required_argument, NULL, OPT_MAP},
        {"map-store", required_argument, NULL, OPT_MAP_STORE},
        {"plant", required_argument, NULL, OPT_PLANT},
        {"encoder-bits", required_argument, NULL, OPT_ENC_BITS},
        {"version", no_argument, NULL, OPT_VERSION},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    const char *lrf = NULL, *can = NULL, *host = NULL, *host_pty = NULL, *flash = NULL, *map_path = NULL;
    const char *map_store = NULL;
    const char *sets[PRV_MAX_SETS];
    size_t n_sets = 0u;
    bool lockstep = false;
    uint8_t enc_bits = 32u;

    opterr = 0;
    for (;;) {
        const int prev_optind = optind;
        const int c = getopt_long(argc, argv, ":h", opts, NULL);
        if (c == -1) {
            break;
        }
        const char *arg_opt = argv[prev_optind];
        switch (c) {
        case 'h':
            (void)fputs(prv_usage, stdout);
            return 0;
        case OPT_VERSION:
            (void)printf("lineloc-fw %s\n", LLOC_APP_VERSION);
            return 0;
        case OPT_LRF: lrf = optarg; break;
        case OPT_CAN: can = optarg; break;
        case OPT_HOSTLINK: host = optarg; break;
        case OPT_HOSTLINK_PTY: host_pty = optarg; break;
        case OPT_FLASH: flash = optarg; break;
        case OPT_MAP: map_path = optarg; break;
        case OPT_MAP_STORE: map_store = optarg; break;
        case OPT_SET:
            if (n_sets >= PRV_MAX_SETS) {
                prv_die(LLOC_POSIX_EXIT_USAGE, "--set: more than %u given", PRV_MAX_SETS);
            }
            if (strchr(optarg, '=') == NULL || optarg[0] == '=' || strchr(optarg, '=') - optarg >= 128) {
                prv_die(LLOC_POSIX_EXIT_USAGE, "--set %s: expected NAME=VALUE", optarg);
            }
            sets[n_sets++] = optarg;
            break;
        case OPT_PLANT:
            if (strcmp(optarg, "stdio") != 0) {
                prv_die(LLOC_POSIX_EXIT_USAGE, "--plant %s: the only plant is 'stdio'", optarg);
            }
            lockstep = true;
            break;
        case OPT_ENC_BITS:
            if (strcmp(optarg, "16") != 0 && strcmp(optarg, "32") != 0) {
                prv_die(LLOC_POSIX_EXIT_USAGE, "--encoder-bits %s: 16 or 32", optarg);
            }
            enc_bits = optarg[0] == '1' ? 16u : 32u;  /* "16" or "32", checked above */
            break;
        case ':':
            prv_die(LLOC_POSIX_EXIT_USAGE, "option %s needs an argument (see --help)", arg_opt);
        case '?':
        default:
            prv_die(LLOC_POSIX_EXIT_USAGE, "unknown option '%s' (see --help)", arg_opt);
        }
    }
    if (optind < argc) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "unexpected argument '%s' (see --help)", argv[optind]);
    }
    if (host != NULL && host_pty != NULL) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "--hostlink and --hostlink-pty exclude each other");
    }

    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = prv_on_signal; /* no SA_RESTART: blocking reads return EINTR */
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGINT, &sa, NULL);
    (void)sigaction(SIGTERM, &sa, NULL);
    (void)sigaction(SIGHUP, &sa, NULL);
    sa.sa_handler = SIG_IGN;
    (void)sigaction(SIGPIPE, &sa, NULL); /* a closed peer shows as EPIPE on the write */

    static char what_lrf[LLOC_POSIX_PATH_MAX + 16u];
    static char what_host[LLOC_POSIX_PATH_MAX + 24u];
    lloc_posix_chan_t *lc = lloc_posix_uart_chan(LLOC_HAL_UART_LRF);
    lloc_posix_chan_t *hc = lloc_posix_uart_chan(LLOC_HAL_UART_HOST);
    if (lrf != NULL) {
        (void)snprintf(what_lrf, sizeof(what_lrf), "--lrf %s", lrf);
        lc->what = what_lrf;
        if (!lloc_posix_uart_open(LLOC_HAL_UART_LRF, lrf, prv_err, sizeof(prv_err))) {
            prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
        }
    }
    if (host != NULL || host_pty != NULL) {
        (void)snprintf(what_host, sizeof(what_host), "%s %s", host != NULL ? "--hostlink" : "--hostlink-pty",
                       host != NULL ? host : host_pty);
        hc->what = what_host;
        const bool ok = host != NULL ? lloc_posix_uart_open(LLOC_HAL_UART_HOST, host, prv_err, sizeof(prv_err))
                                     : lloc_posix_chan_open_pty(hc, host_pty, prv_err, sizeof(prv_err));
        if (!ok) {
            prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
        }
    }
    if (can != NULL && !lloc_posix_can_open(can, prv_err, sizeof(prv_err))) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
    }
    if (!lloc_posix_flash_open(flash, prv_err, sizeof(prv_err))) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
    }
    if (!lloc_posix_map_flash_open(map_store, prv_err, sizeof(prv_err))) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
    }
    lloc_posix_set_encoder_bits(enc_bits);
    lloc_posix_time_init(lockstep);

    lloc_status_t st = lloc_app_init(&prv_app);
    if (st != LLOC_OK) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "app init: %s", lloc_status_str(st));
    }
    prv_apply_sets(sets, n_sets);
    static lloc_map_t map;  /* read before the start, so a bad file fails before any traffic */
    if (map_path != NULL && !lloc_posix_map_load(map_path, &map, prv_err, sizeof(prv_err))) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "%s", prv_err);
    }
    st = lloc_app_start(&prv_app);
    if (st != LLOC_OK) {
        prv_die(LLOC_POSIX_EXIT_USAGE, "app start: %s", lloc_status_str(st));
    }
    if (map_path != NULL) {
        st = lloc_app_set_map(&prv_app, &map);
        if (st != LLOC_OK) {
            prv_die(LLOC_POSIX_EXIT_USAGE, "--map %s: %s", map_path, lloc_status_str(st));
        }
        lloc_posix_log("map %s: %u lines", map_path, (unsigned)map.n);
    }
    if (lockstep) {
        prv_run_lockstep();
    } else {
        lloc_posix_log("running free (no --plant): Ctrl-C to stop");
        prv_run_free();
    }
    prv_cleanup();
    return 0;
}
