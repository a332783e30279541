/* stm32f1 port: the compile-time capacities of this part (docs/config.md, "Compile-time
 * capacities"; docs/targets.md has the RAM they add up to). The one place they are written:
 * port.mk force-includes this file into every object of the image (F1_CAPS) and the host RAM
 * check tests/unit/support/ram_budget_f1.c includes it.
 *   361 beams = the LMS 2xx 180 deg / 0.5 deg variant the app's session asks for;
 *   the app's hostlink output ring down to about one largest frame (LLOC_HOSTLINK_MAX_ENCODED 1036);
 *   12 segments and 11 pairs per cycle;
 *   no beam direction table in the line extractor (cosf/sinf per beam and scan instead: the same
 *   points bit for bit, 2.9 kB less RAM);
 *   map 24 lines (a room: a bigger map is refused, LLOC_ERR_RANGE; no spatial index,
 *   LLOC_CFG_MAP_INDEX 0), consider slots for the 12 most recently fused of them (the others are
 *   treated as uncorrelated again when next seen: docs/ekf.md, "Slots"), 6 cycles of odometry to
 *   carry a camera heading (0.6 s at 100 ms, twice the default loc.max_heading_age_us);
 *   no parameter descriptions in flash (the host tools have their own);
 *   the integrity monitor's NIS window over the last 8 line updates (24 by default);
 *   the core's own sinf/cosf (LLOC_CFG_OWN_TRIG 1, types.h: newlib's carry a large-argument
 *   reduction the core never needs, about 4 kB);
 *   only the paper's line extractor (LLOC_CFG_LINES_SPLIT_MERGE 0: split-and-merge is for comparing
 *   the two on the host);
 *   no global localization (LLOC_CFG_RELOC 0; docs/reloc.md, "Targets"): the integrity monitor
 *   says LOST, the pose comes back from the host (lineloc pose set);
 *   no map store (LLOC_CFG_MAP_STORE 0; docs/targets.md): 64 KiB of flash leave no room for two
 *   map banks, so `lineloc map upload` is refused (LLOC_ERR_RANGE with the capacity, 24 lines,
 *   for a bigger map; LLOC_ERR_STATE for one that would fit). */
#ifndef LINELOC_F1_CAPS_H
#define LINELOC_F1_CAPS_H

#define LLOC_CFG_MAX_BEAMS 361u
#define LLOC_CFG_APP_HOST_TX_RING 1040u
#define LLOC_CFG_MAX_MAP_LINES 24u
#define LLOC_CFG_MAP_INDEX 0
#define LLOC_CFG_EKF_CONSIDER_SLOTS 12u
#define LLOC_CFG_LOC_HEADING_HISTORY 6u
#define LLOC_CFG_LOC_MAX_SEGMENTS 12u
#define LLOC_CFG_LOC_MAX_PAIRS 11u
#define LLOC_CFG_LINES_TRIG_TABLE 0

#define LLOC_CFG_PARAMS_DESC 0
#define LLOC_CFG_RELOC 0
#define LLOC_CFG_LINES_SPLIT_MERGE 0
#define LLOC_CFG_OWN_TRIG 1
#define LLOC_CFG_INTEG_WINDOW 8u
#define LLOC_CFG_MAP_STORE 0
/* Issue 15 on the F103 (docs/reliability.md): its UARTs are on-chip and never lose their device,
 * so the link-down handling is left out (288 B). Malformed hostlink requests and short CAN
 * ParamRequests are answered with their error, as on the other ports (440 B): the CAN codec
 * without soft double (issue 16) made the room. */
#define LLOC_CFG_APP_UART_LINK 0
#define LLOC_CFG_ANSWER_MALFORMED 1
/* The UART drain's copy buffer (app_state.h, 256 B by default) at 64 B: the same bytes per poll
 * (LLOC_APP_MAX_UART_BYTES_PER_POLL) in more, smaller reads from the port's rings; the parsers
 * stream, so nothing else changes. 192 B of RAM, which the fixed-core image needs (docs/app.md). */
#define LLOC_CFG_APP_RX_CHUNK 64u
/* Issue 16 (docs/fixed-point-localizer.md, "Size on the F103"): on the 64 KiB C8, fixed.h's small
 * 64/128-bit operations left to the compiler (plain inline) rather than forced inline everywhere:
 * the fixed core's code must fit beside the app; the same integers, fewer instructions saved. The
 * 128 KiB CB (port.mk: LLOC_F1_FLASH_KIB 128) has the flash for the speed build (about 7 kB more,
 * "The F103 image"). No other capacity differs between the two parts: they have the same RAM. */
#ifndef LLOC_CFG_FX_SPEED_INLINE /* -DLLOC_CFG_FX_SPEED_INLINE=1 measures the speed build */
#if defined(LLOC_F1_FLASH_KIB) && LLOC_F1_FLASH_KIB >= 128
#define LLOC_CFG_FX_SPEED_INLINE 1
#else
#define LLOC_CFG_FX_SPEED_INLINE 0
#endif
#endif
/* Issue 16 (docs/fixed-point.md, "The growth's put-off refits"): the LSQ growth's refits put off
 * while a bound proves the decisions, the same results in fewer instructions, with the speed build
 * (the CB) and not on the C8, where its 2.3 kB of flash would go the wrong way. */
#ifndef LLOC_CFG_FX_LINES_LAZY_REFIT
#define LLOC_CFG_FX_LINES_LAZY_REFIT LLOC_CFG_FX_SPEED_INLINE
#endif

/* Issue 16: fixed-core features the F103 leaves out (docs/fixed-point-localizer.md, "Features left
 * out on the F103"; both off by default, so lloc_config_default is accepted): the paper's dynamic
 * threshold (256 B) and its slope/intercept fit (220 B; the TLS fit is kept). A configuration that
 * asks for either is refused by lloc_lines_fx_cfg_validate: LLOC_ERR_RANGE, "lines.dynamic_threshold"
 * / "lines.fit". */
#define LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD 0
#define LLOC_CFG_FX_LINES_SLOPE_FIT 0

#endif /* LINELOC_F1_CAPS_H */
