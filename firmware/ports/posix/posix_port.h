/**
 * @file posix_port.h
 * Internal interface between the files of the posix SIL port. Not part of the HAL contract.
 *
 * Calls run one way (docs/sil.md, "Port files"): main.c (options, wiring, the loops) calls the
 * devices, and they never call main.c back. The devices: uart_posix.c (the byte channels and the
 * two UARTs), can_slcan.c (the HAL CAN, slcan or) -> can_socketcan.c, flash_file.c (the two
 * flashes) -> bank_file.c, hal_posix.c (time, encoders, LED), map_file.c (--map). Below them all:
 * posix_log.c (the log line) and can_rxq.c (the frames both CAN backends receive).
 * tools/lint/call_cycles.py (make lint-c) fails on a cycle between files.
 *
 * Errors at this level are reported as text: functions that can fail fill a caller buffer with a
 * message in the `--option ARG: reason` form that main() prints after "lineloc-fw: error: ".
 */
#ifndef LINELOC_POSIX_PORT_H
#define LINELOC_POSIX_PORT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "lineloc/hal.h"
#include "lineloc/map.h"

#define LLOC_POSIX_ERRLEN 512u
#define LLOC_POSIX_RING_SIZE 16384u   /**< bytes per direction per byte channel */
#define LLOC_POSIX_IO_TIMEOUT_MS 2000 /**< lockstep: longest wait for bytes to arrive or drain */
#define LLOC_POSIX_PATH_MAX 1024u

/* Exit codes (docs/sil.md). */
#define LLOC_POSIX_EXIT_OK 0
#define LLOC_POSIX_EXIT_USAGE 2   /**< bad option, a device or file that cannot be opened */
#define LLOC_POSIX_EXIT_RUN 3     /**< lockstep protocol error, an I/O error the firmware cannot survive (stdin/stdout, CAN), or a timeout */

/* ---- byte ring ------------------------------------------------------------------------------ */

typedef struct {
    uint8_t buf[LLOC_POSIX_RING_SIZE];
    size_t head;   /**< index of the oldest byte */
    size_t count;
} lloc_posix_ring_t;

/** Append up to n bytes; returns how many fit. */
size_t lloc_posix_ring_put(lloc_posix_ring_t *r, const uint8_t *src, size_t n);
/** Remove up to cap bytes into dst; returns how many. */
size_t lloc_posix_ring_get(lloc_posix_ring_t *r, uint8_t *dst, size_t cap);
/** The contiguous run of queued bytes starting at the oldest (for write()). */
const uint8_t *lloc_posix_ring_peek(const lloc_posix_ring_t *r, size_t *n);
void lloc_posix_ring_drop(lloc_posix_ring_t *r, size_t n);
size_t lloc_posix_ring_free(const lloc_posix_ring_t *r);

/* ---- a byte channel on a file descriptor (tty, pty, or any fd) -------------------------------- */

/** Where received bytes go (the UART rx ring, or the slcan parser). */
typedef void (*lloc_posix_sink_fn)(void *ctx, const uint8_t *p, size_t n);

typedef struct {
    const char *what;        /**< "--lrf PATH" etc. for messages */
    int fd;                  /**< -1: nothing attached */
    int slave_fd;            /**< a pty we created: our own handle on its slave, kept open so the
                                  master never sees a hang-up when the other side closes; else -1 */
    bool is_tty;
    char link[LLOC_POSIX_PATH_MAX]; /**< symlink we created (removed at exit), "" if none */
    lloc_posix_ring_t tx;    /**< bytes queued by the firmware, not yet written */
    uint64_t tx_total;       /**< bytes written to fd since start */
} lloc_posix_chan_t;

void lloc_posix_chan_init(lloc_posix_chan_t *ch, const char *what);
/** Open an existing tty/pty/file read-write, non-blocking, raw 8N1 when it is a tty. */
bool lloc_posix_chan_open_path(lloc_posix_chan_t *ch, const char *path, char *err, size_t errlen);
/** Create a pty, raw 8N1, and symlink its slave to link (an existing symlink is replaced, any
 *  other existing file is refused). */
bool lloc_posix_chan_open_pty(lloc_posix_chan_t *ch, const char *link, char *err, size_t errlen);
/** Close the fds and remove the symlink we made. */
void lloc_posix_chan_close(lloc_posix_chan_t *ch);
/** Set the line rate if the channel is a tty. false: the rate is not one termios can make. */
bool lloc_posix_chan_set_baud(lloc_posix_chan_t *ch, uint32_t baud);

/** Non-blocking: read what has arrived (at most max bytes) into sink. -1 on an I/O error
 *  (message in err), else the number of bytes read. */
long lloc_posix_chan_read_avail(lloc_posix_chan_t *ch, size_t max, lloc_posix_sink_fn sink, void *ctx, char *err,
                                size_t errlen);
/** Lockstep: read exactly n bytes into sink, waiting in poll() up to timeout_ms in total.
 *  false on timeout, EOF or an I/O error (message in err). */
bool lloc_posix_chan_read_exact(lloc_posix_chan_t *ch, size_t n, int timeout_ms, lloc_posix_sink_fn sink, void *ctx,
                                char *err, size_t errlen);
/** Write queued tx bytes. blocking: all of them, waiting in poll() up to timeout_ms; else what
 *  the fd takes now. *written = bytes written by this call. false on timeout or I/O error. */
bool lloc_posix_chan_flush(lloc_posix_chan_t *ch, bool blocking, int timeout_ms, size_t *written, char *err,
                           size_t errlen);

/** The received-byte sink of a UART ring (ctx: the lloc_hal_uart_t as uintptr_t). */
void lloc_posix_uart_sink(void *ctx, const uint8_t *p, size_t n);

/** The two UARTs of the HAL (uart_posix.c). */
lloc_posix_chan_t *lloc_posix_uart_chan(lloc_hal_uart_t u);

/** Reopen backoff after a device failure: the first attempt this long after it, doubling to the
 * maximum (on lloc_hal_time_us: the plant's clock in lockstep, never a sleep). */
#define LLOC_POSIX_REOPEN_FIRST_US 100000u
#define LLOC_POSIX_REOPEN_MAX_US   2000000u

/** Open a UART's tty/pty by path (kept, so that it can be reopened after a failure). */
bool lloc_posix_uart_open(lloc_hal_uart_t u, const char *path, char *err, size_t errlen);
/** The device of a UART failed (EIO, EPIPE, hang-up): close it, mark the line down
 * (lloc_hal_uart_state LLOC_ERR_IO), count it, and reopen it later with backoff. false when the
 * UART was not opened by path (a pty of our own): the caller treats the error as fatal. */
bool lloc_posix_uart_fail(lloc_hal_uart_t u, const char *why);
/** Once per pass: notice a hang-up of a line opened by path, and try a due reopen. */
void lloc_posix_uart_service(void);
/** Log the UARTs' failure counters that are not zero (at exit). */
void lloc_posix_uart_log_stats(void);

/* ---- CAN ------------------------------------------------------------------------------------ */

typedef enum {
    LLOC_POSIX_CAN_NONE = 0,
    LLOC_POSIX_CAN_SLCAN,      /**< slcan adapter end on a byte channel */
    LLOC_POSIX_CAN_SOCKETCAN   /**< AF_CAN raw socket */
} lloc_posix_can_mode_t;

/** Parse and open the --can SPEC (slcan:PATH, slcan-pty:LINK, socketcan:IFACE). */
bool lloc_posix_can_open(const char *spec, char *err, size_t errlen);
void lloc_posix_can_close(void);
lloc_posix_can_mode_t lloc_posix_can_mode(void);
/** The slcan byte channel (NULL unless the mode is SLCAN). */
lloc_posix_chan_t *lloc_posix_can_chan(void);
/** Sink for bytes from the slcan host: parses lines, answers commands, queues frames. */
void lloc_posix_slcan_sink(void *ctx, const uint8_t *p, size_t n);
/** Log the CAN counters that are not zero (at exit). */
void lloc_posix_can_log_stats(void);
/** Frames written to the bus this step (socketcan; reset by the call). */
uint32_t lloc_posix_can_take_tx_frames(void);

/* the received frames (can_rxq.c), filled by both backends */
/** Queue a frame received from the bus for lloc_hal_can_recv. false: the queue is full, the frame
 * is dropped and counted (lloc_posix_can_rx_dropped). A frame the filter refuses is counted
 * (lloc_posix_can_rx_filtered), and true: it is no overrun. */
bool lloc_posix_can_rx_push(const lloc_hal_can_frame_t *f);
/** The oldest queued frame into *f; false when none waits. */
bool lloc_posix_can_rx_pop(lloc_hal_can_frame_t *f);
uint32_t lloc_posix_can_rx_dropped(void);
/** The receive filter (lloc_hal_can_set_filter, checked there): only these 11-bit ids are queued,
 *  the others counted (lloc_posix_can_rx_filtered); none before the first call. */
void lloc_posix_can_rx_set_filter(const uint16_t *ids, size_t n);
uint32_t lloc_posix_can_rx_filtered(void);

/* socketcan backend (can_socketcan.c) */
bool lloc_posix_socketcan_open(const char *iface, char *err, size_t errlen);
void lloc_posix_socketcan_close(void);
int lloc_posix_socketcan_fd(void);
/** Non-blocking: read up to max frames into the rx queue; -1 on error. */
long lloc_posix_socketcan_read_avail(size_t max, char *err, size_t errlen);
/** Lockstep: exactly n frames within timeout_ms. */
bool lloc_posix_socketcan_read_exact(size_t n, int timeout_ms, char *err, size_t errlen);
lloc_status_t lloc_posix_socketcan_send(const lloc_hal_can_frame_t *f);

/* ---- time and encoders (hal_posix.c) ----------------------------------------------------------- */

void lloc_posix_time_init(bool lockstep);
void lloc_posix_set_time_us(uint64_t t_us);
void lloc_posix_set_encoders(uint32_t left, uint32_t right);
void lloc_posix_set_encoder_bits(uint8_t bits);
/** True when the app has set the LED (for a log line on change). */
bool lloc_posix_led(void);

/* ---- bank files: flash banks in RAM mirrored to a file (bank_file.c) --------------------------- */

/** One emulated flash: the caller provides the image and the constants, the module the rest. */
typedef struct {
    const char *option;    /**< "--flash": starts every message about the file */
    const char *name;      /**< "flash": starts the run-time log lines */
    const char *noun;      /**< "flash image": what a file of the wrong size is said not to be */
    uint8_t *ram;          /**< banks * bank_size bytes: the image (a copy of the file when there is one) */
    uint32_t bank_size;
    uint32_t sector_size;  /**< the erase unit; divides bank_size */
    uint8_t banks;
    bool log_erase;        /**< log every erase */
    int fd;                /**< -1: no file (initialise so) */
    bool ready;            /**< opened, with or without a file */
} lloc_posix_bankfile_t;

/** Erase the image; with a path, open (created erased when missing), lock and read the file.
 * path NULL: the image only, nothing persists. false with err "OPTION PATH: reason". */
bool lloc_posix_bankfile_open(lloc_posix_bankfile_t *bf, const char *path, char *err, size_t errlen);
/** Sync and close the file (drops the lock); the image stays. */
void lloc_posix_bankfile_close(lloc_posix_bankfile_t *bf);
/** The image of a bank (NULL for a bank that does not exist). */
const uint8_t *lloc_posix_bankfile_base(const lloc_posix_bankfile_t *bf, uint8_t bank);
/** Erase the sectors that hold the first n bytes of bank. LLOC_ERR_ARG, LLOC_ERR_IO (the file). */
lloc_status_t lloc_posix_bankfile_erase(lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t n);
/** Program n bytes; LLOC_ERR_IO (nothing changed) when one would set a bit, or the file failed. */
lloc_status_t lloc_posix_bankfile_write(lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t offset, const uint8_t *src,
                                        uint32_t n);
lloc_status_t lloc_posix_bankfile_read(const lloc_posix_bankfile_t *bf, uint8_t bank, uint32_t offset, uint8_t *dst,
                                       uint32_t n);

/* ---- the HAL's flashes as bank files (flash_file.c) -------------------------------------------- */

#define LLOC_POSIX_FLASH_BANK_SIZE 16384u  /**< config flash: an STM32F4 16 KiB sector per bank */
#define LLOC_POSIX_MAP_SECTOR    131072u  /**< map flash: an STM32F407 128 KiB sector */
#define LLOC_POSIX_MAP_BANK_SIZE (3u * LLOC_POSIX_MAP_SECTOR)  /**< as the F4's map banks */

/** --flash FILE; path NULL: an erased RAM flash that does not persist. */
bool lloc_posix_flash_open(const char *path, char *err, size_t errlen);
void lloc_posix_flash_close(void);
/** --map-store FILE; path NULL: erased RAM banks that do not persist. */
bool lloc_posix_map_flash_open(const char *path, char *err, size_t errlen);
void lloc_posix_map_flash_close(void);

/* ---- map file (--map FILE; map_file.c, format in docs/sil.md "Map file") ------------------ */

/** Read a "lineloc-map 1" text file into *map (emptied first). false with err set on a file that
 * cannot be read, a bad header, a malformed or refused line (its number given) or too many lines. */
bool lloc_posix_map_load(const char *path, lloc_map_t *map, char *err, size_t errlen);

/* ---- log (posix_log.c) ------------------------------------------------------------------------- */

/** printf-style line on stderr, prefixed "lineloc-fw: " (never on stdout). */
void lloc_posix_log(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

#endif /* LINELOC_POSIX_PORT_H */
