/* slcan (Lawicel ASCII CAN) lines (firmware/ports/posix/slcan.c), host and adapter ends.
 *
 * Input: a byte stream fed one byte at a time to the line parser, every parsed line handed to
 * an adapter. Checks: each byte gives one of the documented results; a parsed frame is within
 * its id and DLC ranges, encodes back to a line (with and without timestamp) that parses to the
 * same frame; the adapter's replies fit their buffer and end in CR or BEL; lines_ok + bad +
 * too_long = the lines that ended; each line given to lloc_slcan_parse_line directly agrees
 * with the streaming parser. */
#include "fuzz_util.h"

#include "slcan.h"

static void prv_same_frame(const lloc_slcan_frame_t *a, const lloc_slcan_frame_t *b)
{
    FUZZ_CHECK(a->id == b->id && a->ext == b->ext && a->rtr == b->rtr && a->dlc == b->dlc);
    if (!a->rtr) {
        FUZZ_CHECK(memcmp(a->data, b->data, a->dlc) == 0);
    }
}

static void prv_frame(const lloc_slcan_cmd_t *cmd, const lloc_slcan_adapter_t *ad)
{
    const lloc_slcan_frame_t *f = &cmd->frame;
    FUZZ_CHECK(f->dlc <= 8u);
    FUZZ_CHECK(f->id <= (f->ext ? LLOC_SLCAN_EXT_MAX : LLOC_SLCAN_STD_MAX));
    if (cmd->has_ts) {
        FUZZ_CHECK(cmd->arg < 0x10000u);
    }
    char enc[LLOC_SLCAN_MAX_ENCODED];
    for (int ts = 0; ts < 2; ++ts) {
        size_t len = 0u;
        FUZZ_CHECK(lloc_slcan_encode(f, ts != 0, 12345u, enc, sizeof enc, &len) == LLOC_OK);
        FUZZ_CHECK(len >= 2u && len <= sizeof enc && enc[len - 1u] == '\r');
        lloc_slcan_cmd_t back;
        FUZZ_CHECK(lloc_slcan_parse_line(enc, len - 1u, &back) == LLOC_OK);
        FUZZ_CHECK(back.kind == LLOC_SLCAN_CMD_FRAME && back.has_ts == (ts != 0));
        prv_same_frame(f, &back.frame);
        if (ts != 0) {
            FUZZ_CHECK(back.arg == 12345u % LLOC_SLCAN_TS_MOD_MS);
        }
    }
    size_t len = 0u;
    const lloc_status_t st = lloc_slcan_adapter_from_bus(ad, f, 99999u, enc, sizeof enc, &len);
    FUZZ_CHECK(st == (ad->open ? LLOC_OK : LLOC_ERR_STATE));
    if (st == LLOC_OK) {
        FUZZ_CHECK(len >= 2u && len <= sizeof enc && enc[len - 1u] == '\r');
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const lloc_slcan_adapter_cfg_t acfg = {"1006", "0600", "LL01"};
    lloc_slcan_rx_t rx;
    lloc_slcan_adapter_t ad;
    lloc_slcan_rx_init(&rx);
    FUZZ_CHECK(lloc_slcan_adapter_init(&ad, &acfg) == LLOC_OK);
    uint32_t ended = 0u;
    char line[64];     /* the line as the parser keeps it: LF dropped (a CR LF line end) */
    size_t n = 0u;
    for (size_t i = 0; i < size; ++i) {
        const lloc_status_t st = lloc_slcan_rx_byte(&rx, data[i]);
        if (data[i] != (uint8_t)'\n' && data[i] != LLOC_SLCAN_CR && n < sizeof line) {
            line[n++] = (char)data[i];
        }
        char reply[LLOC_SLCAN_MAX_ENCODED];
        size_t rlen = 0u;
        if (st == LLOC_NEED_MORE) {
            continue;
        }
        ended++;
        if (st == LLOC_FRAME_READY) {
            /* the same line (without its CR) through the one-shot parser */
            FUZZ_CHECK(n <= LLOC_SLCAN_MAX_LINE);
            {
                lloc_slcan_cmd_t direct;
                FUZZ_CHECK(lloc_slcan_parse_line(line, n, &direct) == LLOC_OK);
                FUZZ_CHECK(direct.kind == rx.cmd.kind);
                if (direct.kind == LLOC_SLCAN_CMD_FRAME) {
                    prv_same_frame(&direct.frame, &rx.cmd.frame);
                } else {
                    FUZZ_CHECK(direct.arg == rx.cmd.arg);
                }
            }
            if (rx.cmd.kind == LLOC_SLCAN_CMD_FRAME) {
                prv_frame(&rx.cmd, &ad);
            }
            bool to_bus = false;
            FUZZ_CHECK(lloc_slcan_adapter_handle(&ad, &rx.cmd, reply, sizeof reply, &rlen, &to_bus) == LLOC_OK);
            FUZZ_CHECK(!to_bus || (rx.cmd.kind == LLOC_SLCAN_CMD_FRAME && ad.open && !ad.listen_only));
        } else {
            FUZZ_CHECK(st == LLOC_ERR_FORMAT || st == LLOC_ERR_FULL);
            FUZZ_CHECK(lloc_slcan_adapter_reject(&ad, reply, sizeof reply, &rlen) == LLOC_OK);
        }
        FUZZ_CHECK(rlen >= 1u && rlen <= sizeof reply);
        FUZZ_CHECK(reply[rlen - 1u] == '\r' || reply[rlen - 1u] == '\a');
        n = 0u;
    }
    FUZZ_CHECK(rx.cnt.bytes == (uint32_t)size);
    FUZZ_CHECK(rx.cnt.lines_ok + rx.cnt.bad + rx.cnt.too_long == ended);
    return 0;
}
