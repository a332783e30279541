/* stm32f4 port: the compile-time capacities of this part (docs/config.md, "Compile-time
 * capacities"; the others keep their defaults). The one place they are written: port.mk
 * force-includes this file into every object of the image (F4_CAPS) and the host RAM check
 * tests/unit/test_ram_budget.c includes it.
 *   362 beams: the app's LMS variant is 180 deg at 0.5 deg, 361 beams (the default 722 is for
 *   other scanners); the app's hostlink ring 2048 (two largest frames; default 8192); no parameter
 *   descriptions in flash (the host tools have their own). */
#ifndef LINELOC_F4_CAPS_H
#define LINELOC_F4_CAPS_H

#define LLOC_CFG_MAX_BEAMS 362u
#define LLOC_CFG_APP_HOST_TX_RING 2048u

#define LLOC_CFG_PARAMS_DESC 0

#endif /* LINELOC_F4_CAPS_H */
