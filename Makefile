# lineloc — one front door.
#   make test     everything (C unit tests under ASan+UBSan, SIL, STM32 images, QEMU, Python, lint); ends "N passed, N failed"
#   make demo     the firmware in the loop with the simulated robot (see README)
#   make bench    benchmarks (line extraction; instructions per cycle and per search step on the M4F in QEMU) -> docs/results/
#   make consistency  NEES/NIS/errors on every simulated world with a surveyed map -> docs/results/
#   make evaluate the C core on the public real logs (DATA=../shared/data) -> docs/results/real-data.md
#   make lib      the C core as shared libraries for the host tool (float and double builds)
#   make fw-posix the firmware's posix SIL port, build/fw/posix/lineloc-fw (fw-posix-fixed: on the fixed-point core)
#   make lint-c   static analysis of the C firmware: cppcheck, clang-tidy, MISRA C:2012, call cycles (docs/misra.md)
#   make firmware the STM32F407, STM32F103C8 (float) and STM32F103CB (fixed point) images (arm-none-eabi-gcc), sizes and budgets
#   make fuzz     every parser and loader under libFuzzer, FUZZ_SECONDS each (docs/fuzzing.md)
#   make fixed-compare / fixed-m3 / fixed-m3-bench / fixed-m3-profile   the fixed-point extractor vs the
#                 double build on the CSAIL scans; its Cortex-M3 build (no float symbol, size, stack;
#                 instructions per scan, per function) (docs/fixed-point.md); fixed-lazy-check: its
#                 put-off growth refits against a refit every inlier, bit for bit
# BUILD and VENV may be overridden (parallel work in one tree: `make test-c BUILD=build/mine`).

BUILD ?= build
VENV  ?= .venv
CC    ?= gcc
PY    := $(VENV)/bin/python

WARN := -std=c11 -Wall -Wextra -Wpedantic -Werror -Wdouble-promotion -Wfloat-conversion \
        -Wshadow -Wcast-qual -Wstrict-prototypes -Wmissing-prototypes -Wundef -Wvla
# Tests compute references in double on purpose: the float-promotion warnings are for firmware code.
TWARN := $(filter-out -Wdouble-promotion -Wfloat-conversion,$(WARN))
INC  := -Ifirmware/core/include -Ifirmware/drivers/include
FW_INC := $(INC) -Ifirmware/hal/include -Ifirmware/app/include
SAN  := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
OPT  ?= -O2
# V=1 shows the compiler command lines
Q := $(if $(V),,@)
SAY = $(if $(V),@true,@echo)

CORE_SRC := $(sort $(wildcard firmware/core/src/*.c))
DRV_SRC  := $(sort $(wildcard firmware/drivers/src/*.c))
APP_SRC  := $(sort $(wildcard firmware/app/src/*.c))
POSIX_SRC := $(sort $(wildcard firmware/ports/posix/*.c))
SHIM_SRC := $(sort $(wildcard host/csrc/*.c))
LIB_SRC  := $(CORE_SRC) $(DRV_SRC)
# the posix port's own portable code that unit tests exercise (the slcan codec its HAL CAN runs over)
PORT_TEST_SRC := firmware/ports/posix/slcan.c
UNIT_SRC := $(sort $(wildcard tests/unit/test_*.c))
SUPPORT_SRC := $(sort $(wildcard tests/unit/support/*.c))

ASAN_DIR := $(BUILD)/asan
LIB_DIR  := $(BUILD)/lib
UNIT_BIN := $(patsubst tests/unit/%.c,$(ASAN_DIR)/tests/%,$(UNIT_SRC))
# the fixed-point EKF's test once more against the double build (docs/fixed-point-ekf.md)
UNIT_BIN += $(ASAN_DIR)/tests/test_ekf_fx_f64
# the fixed arithmetic's and extractor's tests once more on the size build of fixed.h's helpers
# (LLOC_CFG_FX_SPEED_INLINE 0, the F103's: docs/fixed-point-localizer.md, "Size on the F103"), without
# the features the F103 leaves out (LLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD, _SLOPE_FIT 0: refused there) and
# without the de-skew (LLOC_CFG_FX_LINES_DESKEW 0: its refusal, a build the F103 may choose)
UNIT_BIN += $(ASAN_DIR)/tests/test_fixed_sz $(ASAN_DIR)/tests/test_lines_fx_sz
# the app's binary32 conversions against the double build's host conversions (docs/fixed-point-misc.md)
UNIT_BIN += $(ASAN_DIR)/tests/test_wire_fx_f64
# the configuration's conversions and the check table (mode EXACT) against the double build
UNIT_BIN += $(ASAN_DIR)/tests/test_cfg_fx_f64
# the CAN codec, the parameter table and values and the config store once more with their real
# operations as the fixed image's integer code (LLOC_CFG_F32I 1, lineloc/f32i.h)
F32I_SRC := firmware/drivers/src/can_msgs.c firmware/drivers/src/params.c firmware/drivers/src/config_store.c \
            firmware/app/src/app_param_value.c firmware/drivers/src/f32i.c
UNIT_BIN += $(ASAN_DIR)/tests/test_can_msgs_f32i $(ASAN_DIR)/tests/test_params_f32i \
            $(ASAN_DIR)/tests/test_config_store_f32i $(ASAN_DIR)/tests/test_app_f32i

.PHONY: all setup apt apt-host venv lib unit fw-posix fw-posix-fixed test test-c test-py test-fuzz lint lint-c misra-report bench figures demo golden consistency clean help
.DELETE_ON_ERROR:

all: lib unit fw-posix firmware

help:
	@sed -n '2,16p' Makefile

# --- dependencies (apt packages when missing, the venv) --------------------------------------
setup: apt venv
apt:
	@tools/bootstrap.sh --apt-only --test --cross --lint
# what the host tool and the firmware's posix port need, no more (make demo, evaluate,
# consistency, reloc-eval: issue 15, "make demo installs only what it uses")
apt-host:
	@tools/bootstrap.sh --apt-only
# bootstrap.sh decides (the stamp names the checkout installed, and is older than pyproject.toml
# when the dependencies changed): a venv another checkout installed into is pointed back here
venv:
	@VENV=$(abspath $(VENV)) tools/bootstrap.sh --venv-only

# --- C: unit tests under ASan+UBSan (float build) ----------------------------------------------
ASAN_OBJ := $(patsubst %.c,$(ASAN_DIR)/obj/%.o,$(LIB_SRC) $(APP_SRC) $(SUPPORT_SRC) $(PORT_TEST_SRC))
$(ASAN_DIR)/obj/tests/%.o: tests/%.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(FW_INC) -Itests/unit -Itests/unit/support $(SAN) -g -O1 -MMD -MP -c $< -o $@
$(ASAN_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(FW_INC) -Itests/unit -Itests/unit/support $(SAN) -g -O1 -MMD -MP -c $< -o $@
$(ASAN_DIR)/libtest.a: $(ASAN_OBJ)
	@rm -f $@; ar rcs $@ $^
$(ASAN_DIR)/tests/%: tests/unit/%.c $(ASAN_DIR)/libtest.a
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(FW_INC) -Itests/unit -Itests/unit/support -Ifirmware/ports/posix $(SAN) -g -O1 -MMD -MP $< $(ASAN_DIR)/libtest.a -lcmocka -lm -o $@
unit: $(UNIT_BIN)
# the same source with lloc_real_t = double and the core compiled in double (as compare_lines_f64)
$(ASAN_DIR)/tests/test_ekf_fx_f64: tests/unit/test_ekf_fx.c tests/unit/support/test_util.c $(CORE_SRC) \
    $(wildcard firmware/core/include/lineloc/*.h firmware/core/src/*.h)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -Itests/unit -Itests/unit/support $(SAN) -g -O1 -DLLOC_CFG_REAL_DOUBLE $(filter %.c,$^) -lcmocka -lm -o $@
$(ASAN_DIR)/tests/test_wire_fx_f64 $(ASAN_DIR)/tests/test_cfg_fx_f64: $(ASAN_DIR)/tests/%_f64: tests/unit/%.c tests/unit/support/test_util.c $(CORE_SRC) \
    $(wildcard firmware/core/include/lineloc/*.h firmware/core/src/*.h)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -Itests/unit -Itests/unit/support $(SAN) -g -O1 -DLLOC_CFG_REAL_DOUBLE $(filter %.c,$^) -lcmocka -lm -o $@

$(ASAN_DIR)/tests/%_f32i: tests/unit/%.c $(F32I_SRC) $(ASAN_DIR)/libtest.a
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(FW_INC) -Itests/unit -Itests/unit/support -Ifirmware/ports/posix $(SAN) -g -O1 -DLLOC_CFG_F32I=1 \
	    $< $(F32I_SRC) $(ASAN_DIR)/libtest.a -lcmocka -lm -o $@

$(ASAN_DIR)/tests/%_sz: tests/unit/%.c tests/unit/support/test_util.c $(CORE_SRC) \
    $(wildcard firmware/core/include/lineloc/*.h firmware/core/src/*.h)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -Itests/unit -Itests/unit/support $(SAN) -g -O1 -DLLOC_CFG_FX_SPEED_INLINE=0 \
	    -DLLOC_CFG_FX_LINES_DYNAMIC_THRESHOLD=0 -DLLOC_CFG_FX_LINES_SLOPE_FIT=0 -DLLOC_CFG_FX_LINES_DESKEW=0 \
	    $(filter %.c,$^) -lcmocka -lm -o $@

# --- the firmware, posix software-in-the-loop port: lineloc-fw (see docs/sil.md) ---------------
# Release build (-O2, float core) for the demo, and an ASan+UBSan build for the system tests.
FW_DIR := $(BUILD)/fw
FW_POSIX_SRC := $(CORE_SRC) $(DRV_SRC) $(APP_SRC) $(POSIX_SRC)
FW_POSIX_OBJ := $(patsubst %.c,$(FW_DIR)/posix/obj/%.o,$(FW_POSIX_SRC))
FW_ASAN_OBJ  := $(patsubst %.c,$(FW_DIR)/posix-asan/obj/%.o,$(FW_POSIX_SRC))
FW_POSIX_DEF := -D_DEFAULT_SOURCE -D_XOPEN_SOURCE=700
$(FW_DIR)/posix/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(FW_INC) -Ifirmware/ports/posix $(if $(filter firmware/ports/%,$<),$(FW_POSIX_DEF)) $(OPT) -g -MMD -MP -c $< -o $@
$(FW_DIR)/posix-asan/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(FW_INC) -Ifirmware/ports/posix $(if $(filter firmware/ports/%,$<),$(FW_POSIX_DEF)) $(SAN) -g -O1 -MMD -MP -c $< -o $@
$(FW_DIR)/posix/lineloc-fw: $(FW_POSIX_OBJ)
	$(SAY) "  LD  $@"
	$(Q)$(CC) -o $@ $^ -lm
$(FW_DIR)/posix-asan/lineloc-fw: $(FW_ASAN_OBJ)
	$(SAY) "  LD  $@"
	$(Q)$(CC) $(SAN) -o $@ $^ -lm
fw-posix: $(FW_DIR)/posix/lineloc-fw $(FW_DIR)/posix-asan/lineloc-fw

# The same firmware on the fixed-point core (LLOC_CFG_FIXED 1, docs/app.md "The core: float or
# fixed point"; no relocalization, as on the F103), ASan+UBSan: tests/host/test_sil_fixed.py.
FW_FX_DEF := -DLLOC_CFG_FIXED=1 -DLLOC_CFG_RELOC=0
FW_FX_OBJ := $(patsubst %.c,$(FW_DIR)/posix-fixed/obj/%.o,$(FW_POSIX_SRC))
$(FW_DIR)/posix-fixed/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(FW_INC) $(FW_FX_DEF) -Ifirmware/ports/posix $(if $(filter firmware/ports/%,$<),$(FW_POSIX_DEF)) $(SAN) -g -O1 -MMD -MP -c $< -o $@
$(FW_DIR)/posix-fixed/lineloc-fw: $(FW_FX_OBJ)
	$(SAY) "  LD  $@"
	$(Q)$(CC) $(SAN) -o $@ $^ -lm
fw-posix-fixed: $(FW_DIR)/posix-fixed/lineloc-fw

# --- C: the core as shared libraries for the host (same sources, float and double) -----------
F32_OBJ := $(patsubst %.c,$(LIB_DIR)/f32/%.o,$(LIB_SRC) $(SHIM_SRC))
F64_OBJ := $(patsubst %.c,$(LIB_DIR)/f64/%.o,$(LIB_SRC) $(SHIM_SRC))
$(LIB_DIR)/f32/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(INC) $(OPT) -fPIC -MMD -MP -c $< -o $@
$(LIB_DIR)/f64/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(WARN) $(INC) $(OPT) -DLLOC_CFG_REAL_DOUBLE -fPIC -MMD -MP -c $< -o $@
$(LIB_DIR)/liblineloc_f32.so: $(F32_OBJ)
	$(SAY) "  CC  $@"
	$(Q)$(CC) -shared -o $@ $^ -lm
$(LIB_DIR)/liblineloc_f64.so: $(F64_OBJ)
	$(SAY) "  CC  $@"
	$(Q)$(CC) -shared -o $@ $^ -lm
lib: $(LIB_DIR)/liblineloc_f32.so $(LIB_DIR)/liblineloc_f64.so

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)

# --- tests -----------------------------------------------------------------------------------
# Build failures are reported by make itself (non-zero exit) before any test runs.
test: apt venv
	@$(MAKE) --no-print-directory -j2 unit lib fw-posix fw-posix-fixed firmware fuzz-build $(SOAK_DIR)/soak
	@BUILD=$(BUILD) VENV=$(VENV) FUZZ_TEST_SECONDS=$(FUZZ_TEST_SECONDS) tools/run_tests.sh all $(UNIT_BIN)

test-c: apt
	@$(MAKE) --no-print-directory -j2 unit
	@BUILD=$(BUILD) VENV=$(VENV) tools/run_tests.sh c $(UNIT_BIN)

test-py: apt venv
	@$(MAKE) --no-print-directory -j2 lib fw-posix fw-posix-fixed
	@BUILD=$(BUILD) VENV=$(VENV) tools/run_tests.sh py

# the fuzz harnesses alone, as make test runs them (FUZZ_TEST_SECONDS each)
test-fuzz: apt
	@$(MAKE) --no-print-directory -j2 fuzz-build
	@BUILD=$(BUILD) FUZZ_TEST_SECONDS=$(FUZZ_TEST_SECONDS) tools/run_tests.sh fuzz

lint: venv
	@tools/bootstrap.sh --apt-only --lint
	@BUILD=$(BUILD) VENV=$(VENV) tools/run_tests.sh lint

# --- static analysis of the C firmware (docs/misra.md, "How to run") -------------------------
# cppcheck on every build configuration, clang-tidy (.clang-tidy), the MISRA C:2012 check of core
# and drivers; each fails on a finding that is neither fixed nor suppressed with its reason.
# `make test` and `make lint` run the same three as pass/fail lines. misra-report rewrites
# docs/misra.md (commit it with the change that moved the counts).
lint-c:
	@tools/bootstrap.sh --apt-only --lint
	@BUILD=$(BUILD) tools/lint_c.sh all
misra-report:
	@tools/bootstrap.sh --apt-only --lint
	@python3 tools/misra_report.py --write docs/misra.md --build $(BUILD)

# --- benchmarks (host, -O2, float core) --------------------------------------------------------
CSAIL_CLF ?= ../shared/data/mit_csail/mit-csail.clf
BENCH_DIR := $(BUILD)/bench
$(BENCH_DIR)/bench_lines: tools/bench/bench_lines.c tools/common/clf.c $(CORE_SRC)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -O2 $^ -lm -o $@
bench: $(BENCH_DIR)/bench_lines lib fw-posix venv
	@mkdir -p docs/results
	$(BENCH_DIR)/bench_lines $(CSAIL_CLF) docs/results/bench_lines.md 20
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/bench/host_speed.py \
	    --fw $(abspath $(FW_DIR)/posix/lineloc-fw) --out docs/results/bench_host.md
	@$(PY) tools/bench/camera_speed.py --out docs/results/bench_camera.md
	@$(MAKE) --no-print-directory target-bench BUILD=$(BUILD)
	@$(MAKE) --no-print-directory bench-reloc BUILD=$(BUILD)

# the global-localization search on the M4F in QEMU, instructions per step (docs/reloc.md
# "Work budget"); the plugin's rule is in tests/target/target.mk, included below, so it is made
# from the recipe (a prerequisite here would be expanded before TGT_PLUGIN is defined)
.PHONY: bench-reloc
bench-reloc: apt
	@$(MAKE) --no-print-directory $(TGT_PLUGIN) BUILD=$(BUILD)
	@BENCH_CMD="make bench-reloc" PLUGIN=$(TGT_PLUGIN) ARM_PREFIX=$(ARM_PREFIX) \
	    sh tools/bench/reloc_m4f/run.sh $(BUILD) docs/results/bench_reloc_m4f.md

# --- fixed point (issue 16, docs/fixed-point.md): the fixed-point extractor against the double --
# build on every CSAIL scan (docs/results/fixed-lines.md), and fixed.c + lines_fx.c for the
# Cortex-M3 (no float or double helper may be referenced; code size)
FIXED_DIR := $(BUILD)/fixed
FX_M3_SRC := firmware/core/src/fixed.c firmware/core/src/lines_fx.c
# the fixed map and matcher (fxmatch; docs/fixed-point-match.md)
FX_M3_SRC += firmware/core/src/map_fx.c firmware/core/src/match_fx.c
# the fixed-point EKF (docs/fixed-point-ekf.md): no float symbol either
FX_M3_SRC += firmware/core/src/ekf_fx.c firmware/core/src/ekf_fx_mat.c firmware/core/src/ekf_fx_update.c \
             firmware/core/src/ekf_slots.c
# the fixed odometry, configuration conversion and integrity monitor (fxmisc, docs/fixed-point-misc.md)
FX_M3_SRC += firmware/core/src/odom_fx.c firmware/core/src/cfg_fx.c firmware/core/src/integrity_fx.c
# the fixed-point localizer and its segment transforms (docs/fixed-point.md, "The localizer")
FX_M3_SRC += firmware/core/src/map_fx_build.c firmware/core/src/localizer_fx.c
# the app's binary32 conversions around the fixed core (fxconv; docs/fixed-point-misc.md)
FX_M3_SRC += firmware/core/src/wire_fx.c
CORE_H := $(wildcard firmware/core/include/lineloc/*.h) tools/common/clf.h
$(FIXED_DIR)/compare_lines_f64: tools/fixed/compare_lines.c tools/common/clf.c $(CORE_SRC) $(CORE_H)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -O2 -DLLOC_CFG_REAL_DOUBLE $(filter %.c,$^) -lm -o $@
$(FIXED_DIR)/compare_lines_f32: tools/fixed/compare_lines.c tools/common/clf.c $(CORE_SRC) $(CORE_H)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -O2 $(filter %.c,$^) -lm -o $@
# the fixed map and matcher against the double build (fxmatch; docs/results/fixed-match.md)
$(FIXED_DIR)/compare_match_f64: tools/fixed/compare_match.c tools/common/clf.c $(CORE_SRC) $(CORE_H)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -O2 -DLLOC_CFG_REAL_DOUBLE $(filter %.c,$^) -lm -o $@
.PHONY: fixed-compare-match
fixed-compare-match: $(FIXED_DIR)/compare_match_f64
	@mkdir -p docs/results
	@$(FIXED_DIR)/compare_match_f64 $(CSAIL_CLF) docs/results/fixed-match.md
# the growth's put-off refits against a refit every inlier, bit for bit (docs/fixed-point.md)
.PHONY: fixed-lazy-check
fixed-lazy-check:
	@sh tools/fixed/lazy_check.sh $(FIXED_DIR)/lazy $(CSAIL_CLF)
.PHONY: fixed-compare fixed-m3
fixed-compare: $(FIXED_DIR)/compare_lines_f64 $(FIXED_DIR)/compare_lines_f32
	@mkdir -p docs/results
	@rc=0; $(FIXED_DIR)/compare_lines_f64 $(CSAIL_CLF) docs/results/fixed-lines.md $(FIXED_DIR)/double.dump || rc=1; \
	 $(FIXED_DIR)/compare_lines_f32 $(CSAIL_CLF) docs/results/fixed-lines.md $(FIXED_DIR)/double.dump || rc=1; \
	 echo "wrote docs/results/fixed-lines.md"; exit $$rc
FX_M3_FLAGS := $(WARN) -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -ffunction-sections -fdata-sections $(INC)
$(FIXED_DIR)/m3-O2/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(ARM_PREFIX)gcc $(FX_M3_FLAGS) -O2 -MMD -MP -c $< -o $@
# the F103's flags (-Os, its capacities) with call graphs for tools/stack_depth.py; the float
# extractor (lines.c, soft float) built the same way for comparison
$(FIXED_DIR)/m3-f1/%.o $(FIXED_DIR)/m3-f1-float/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(ARM_PREFIX)gcc $(FX_M3_FLAGS) -include firmware/ports/stm32f1/f1_caps.h -Os -fcallgraph-info=su -MMD -MP -c $< -o $@
FX_M3_FLOAT_SRC := firmware/core/src/lines.c firmware/core/src/types.c
fixed-m3: $(patsubst %.c,$(FIXED_DIR)/m3-O2/%.o,$(FX_M3_SRC)) $(patsubst %.c,$(FIXED_DIR)/m3-f1/%.o,$(FX_M3_SRC)) \
          $(patsubst %.c,$(FIXED_DIR)/m3-f1-float/%.o,$(FX_M3_FLOAT_SRC))
	@FX_NM=$(ARM_PREFIX)nm FX_SIZE=$(ARM_PREFIX)size FX_GCC=$(ARM_PREFIX)gcc \
	    sh tools/fixed/check_m3.sh $(FIXED_DIR) "$(FX_M3_FLOAT_SRC)" $(FX_M3_SRC)

# instructions per scan of both extractors on a Cortex-M3 under QEMU (docs/fixed-point.md); the
# scans come from $(CSAIL_CLF) through the host package's reader ($(PY), PYTHONPATH=host); the
# plugin's rule is in tests/target/target.mk (made from the recipe, as bench-reloc does)
FX_BENCH_DIR := $(FIXED_DIR)/m3-bench
FX_BENCH_SRC := $(CORE_SRC) tools/fixed/bench_m3.c
FX_BENCH_OBJ := $(patsubst %.c,$(FX_BENCH_DIR)/obj/%.o,$(FX_BENCH_SRC)) $(FX_BENCH_DIR)/obj/qemu_startup.o
$(FX_BENCH_DIR)/scans.h: tools/fixed/gen_m3_scans.py
	@mkdir -p $(dir $@)
	$(SAY) "  GEN $@"
	$(Q)PYTHONPATH=host $(PY) tools/fixed/gen_m3_scans.py $(CSAIL_CLF) $@ --stride 20
$(FX_BENCH_DIR)/obj/tools/fixed/bench_m3.o: $(FX_BENCH_DIR)/scans.h
# FX_BENCH_DEFS: more -D options for these images (a build directory of its own: the objects do
# not depend on them), e.g. -DLLOC_CFG_FX_LINES_LAZY_REFIT=1 for the put-off refits in the C8's build
FX_BENCH_DEFS ?=
$(FX_BENCH_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(ARM_PREFIX)gcc $(WARN) -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -include firmware/ports/stm32f1/f1_caps.h \
	    $(FX_BENCH_DEFS) -Os -g -ffunction-sections -fdata-sections -fno-common $(INC) -Itests/target \
	    -DBENCH_SCANS_H='"$(abspath $(FX_BENCH_DIR)/scans.h)"' -MMD -MP -c $< -o $@
$(FX_BENCH_DIR)/obj/qemu_startup.o: tests/target/qemu_startup.s
	@mkdir -p $(dir $@)
	$(Q)$(ARM_PREFIX)gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -c $< -o $@
$(FX_BENCH_DIR)/bench_m3.elf: $(FX_BENCH_OBJ) tests/target/qemu_lm3s6965.ld
	$(SAY) "  LD  $@"
	$(Q)$(ARM_PREFIX)gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -nostartfiles --specs=nano.specs -Wl,--gc-sections \
	    -Ltests/target -Tqemu_lm3s6965.ld -o $@ $(FX_BENCH_OBJ) -lm
# the matchers on the M3 (fxmatch; docs/fixed-point-match.md): the bench image's objects as above
FX_MBENCH_OBJ := $(patsubst %.c,$(FX_BENCH_DIR)/obj/%.o,$(CORE_SRC) tools/fixed/bench_match_m3.c) $(FX_BENCH_DIR)/obj/qemu_startup.o
$(FX_BENCH_DIR)/bench_match_m3.elf: $(FX_MBENCH_OBJ) tests/target/qemu_lm3s6965.ld
	$(SAY) "  LD  $@"
	$(Q)$(ARM_PREFIX)gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -nostartfiles --specs=nano.specs -Wl,--gc-sections \
	    -Ltests/target -Tqemu_lm3s6965.ld -o $@ $(FX_MBENCH_OBJ) -lm
.PHONY: fixed-m3-bench-match
fixed-m3-bench-match: $(FX_BENCH_DIR)/bench_match_m3.elf
	@$(MAKE) --no-print-directory $(TGT_PLUGIN) BUILD=$(BUILD)
	@python3 tools/fixed/m3_match_insns.py --elf $(FX_BENCH_DIR)/bench_match_m3.elf --plugin $(TGT_PLUGIN) \
	    --nm $(ARM_PREFIX)nm --out docs/results/fixed-m3-match-insns.md
.PHONY: fixed-m3-bench
fixed-m3-bench: $(FX_BENCH_DIR)/bench_m3.elf
	@$(MAKE) --no-print-directory $(TGT_PLUGIN) BUILD=$(BUILD)
	@python3 tools/fixed/m3_insns.py --elf $(FX_BENCH_DIR)/bench_m3.elf --plugin $(TGT_PLUGIN) \
	    --nm $(ARM_PREFIX)nm --out docs/results/fixed-m3-insns.md
# where the fixed extractor's instructions go, per function (the same image, a per-block plugin
# built against the header that build_plugin.sh fetched for the counting plugin)
.PHONY: fixed-m3-profile
fixed-m3-profile: $(FX_BENCH_DIR)/bench_m3.elf
	@$(MAKE) --no-print-directory $(TGT_PROF_PLUGIN) BUILD=$(BUILD)
	@python3 tools/fixed/m3_profile.py --elf $(FX_BENCH_DIR)/bench_m3.elf --plugin $(TGT_PROF_PLUGIN) \
	    --nm $(ARM_PREFIX)nm --out docs/results/fixed-m3-profile.md

# instructions per call of both EKFs on a Cortex-M3 under QEMU (docs/fixed-point-ekf.md): a drive
# around a room, each predict / line / heading call of the float (soft float) and the fixed EKF
# between markers; the core objects are the extractor bench's (same flags)
FX_EKF_BENCH_OBJ := $(patsubst %.c,$(FX_BENCH_DIR)/obj/%.o,$(CORE_SRC) tools/fixed/bench_ekf_m3.c) $(FX_BENCH_DIR)/obj/qemu_startup.o
$(FX_BENCH_DIR)/bench_ekf_m3.elf: $(FX_EKF_BENCH_OBJ) tests/target/qemu_lm3s6965.ld
	$(SAY) "  LD  $@"
	$(Q)$(ARM_PREFIX)gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -nostartfiles --specs=nano.specs -Wl,--gc-sections \
	    -Ltests/target -Tqemu_lm3s6965.ld -o $@ $(FX_EKF_BENCH_OBJ) -lm
.PHONY: fixed-m3-ekf-bench
fixed-m3-ekf-bench: $(FX_BENCH_DIR)/bench_ekf_m3.elf
	@$(MAKE) --no-print-directory $(TGT_PLUGIN) BUILD=$(BUILD)
	@python3 tools/fixed/m3_ekf_insns.py --elf $(FX_BENCH_DIR)/bench_ekf_m3.elf --plugin $(TGT_PLUGIN) \
	    --nm $(ARM_PREFIX)nm --out docs/results/fixed-m3-ekf-insns.md

# --- soak (issue 15 item 6, docs/reliability.md "Soak"): the core for SOAK_CYCLES cycles against
# its own plant with faults mixed in (tools/soak/soak.c), then one SIL run under valgrind memcheck
SOAK_CYCLES ?= 1000000
SOAK_SEED   ?= 1
SOAK_BITS   ?= 16
SOAK_ARGS   ?=
SOAK_DIR    := $(BUILD)/soak
$(SOAK_DIR)/soak: tools/soak/soak.c $(CORE_SRC) $(DRV_SRC)
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TWARN) $(INC) -O2 -g $^ -lm -o $@
.PHONY: soak soak-run soak-valgrind
soak-run: $(SOAK_DIR)/soak
	$(SOAK_DIR)/soak --cycles $(SOAK_CYCLES) --seed $(SOAK_SEED) --counter-bits $(SOAK_BITS) $(SOAK_ARGS) \
	    --report $(SOAK_DIR)/soak-$(SOAK_CYCLES)-$(SOAK_SEED)-$(SOAK_BITS).txt
soak-valgrind: $(FW_DIR)/posix/lineloc-fw venv
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/soak/valgrind_sil.py \
	    --fw $(abspath $(FW_DIR)/posix/lineloc-fw) --out $(SOAK_DIR)/valgrind $(SOAK_VALGRIND_ARGS)
# valgrind first (30 s), then 16- and 32-bit counters (~90 s each); SOAK_ARGS=--no-kidnap leaves the
# kidnaps out (docs/reliability.md: one is still reported TRACKING 0.97 m off at cycle 975682)
soak:
	@$(MAKE) --no-print-directory soak-valgrind BUILD=$(BUILD)
	@$(MAKE) --no-print-directory soak-run BUILD=$(BUILD)
	@$(MAKE) --no-print-directory soak-run BUILD=$(BUILD) SOAK_BITS=32

# --- honest uncertainty on the simulator (docs/ekf.md §9): every world, seeds 1..10, surveyed map
consistency: apt-host venv
	@$(MAKE) --no-print-directory -j2 lib
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/consistency.py --out docs/results $(CONSISTENCY_ARGS)

# --- lost and found on the simulator (issue 13): kidnaps, unknown starts, false alarms ----------
# RELOC_ARGS=--quick for a short run (docs/results/reloc.md says which command wrote it)
.PHONY: reloc-eval
reloc-eval: apt-host venv
	@$(MAKE) --no-print-directory -j2 lib
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/reloc_eval.py --out docs/results $(RELOC_ARGS)

# --- the public real logs (issue 14 item 6): CSAIL, LEGO arena, ... -> docs/results/real-data.md
# DATA=path for the data directory (default ../shared/data); settings in tools/eval/
DATA ?= ../shared/data
.PHONY: evaluate
evaluate: apt-host venv
	@$(MAKE) --no-print-directory -j2 lib
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/evaluate.py --data $(DATA)

# --- figures for docs/ (matplotlib, Agg) --------------------------------------------------------
figures: lib
	LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/figures_lines.py

# --- the paper's experiment on the simulated robot, through the C core (see docs/demo.md) ------
DEMO_OUT  ?= $(BUILD)/demo
DEMO_ARGS ?=
demo: apt-host venv
	@$(MAKE) --no-print-directory -j2 lib fw-posix
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(VENV)/bin/lineloc demo --out $(DEMO_OUT) $(DEMO_ARGS)

# Re-record the demo's golden summary (only when the numbers change on purpose; same commit).
golden: apt-host venv
	@$(MAKE) --no-print-directory -j2 lib
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(VENV)/bin/lineloc demo --out $(BUILD)/golden --no-plots --no-mcap --no-csv >/dev/null
	@mkdir -p tests/golden && cp $(BUILD)/golden/summary.md tests/golden/demo_summary.md && echo "updated tests/golden/demo_summary.md"

# --- the microcontroller targets (docs/targets.md): each port and tests/target bring a fragment --
# A fragment appends its image targets to FIRMWARE_TARGETS, its size/budget checks to
# FIRMWARE_CHECKS and its QEMU test programs to TARGET_TESTS; `make firmware` builds them all
# with arm-none-eabi-gcc (installed by tools/bootstrap.sh) and prints text/data/bss per target.
FIRMWARE_TARGETS :=
FIRMWARE_CHECKS  :=
TARGET_TESTS     :=
ARM_PREFIX ?= arm-none-eabi-
-include $(sort $(wildcard firmware/ports/*/port.mk)) $(wildcard tests/target/target.mk)

# --- calls run one way (STYLE.md; docs/misra.md "Static analysis"): no two files of a program call
# each other, directly or round a circle. The file-level graph from the objects' symbols (nm) of
# every link: the posix firmware, the host library and, where the cross compiler is installed,
# both STM32 images (LTO objects, read by the toolchain's nm). tools/lint_c.sh call-cycles runs it.
ARM_CC_OK := $(shell command -v $(ARM_PREFIX)gcc 2>/dev/null)
.PHONY: call-cycles
call-cycles: $(FW_POSIX_OBJ) $(FW_FX_OBJ) $(F32_OBJ) $(if $(ARM_CC_OK),$(F1_OBJ) $(F4_OBJ))
	@python3 tools/lint/call_cycles.py --group posix $(FW_POSIX_OBJ) --group posix-fixed $(FW_FX_OBJ) \
	    --group host-lib $(F32_OBJ) \
	    $(if $(ARM_CC_OK),--nm $(ARM_PREFIX)nm --group stm32f1 $(F1_OBJ) --group stm32f4 $(F4_OBJ))

# --- fuzzing (docs/fuzzing.md): libFuzzer harnesses of every parser and loader ----------------
include tools/fuzz/fuzz.mk
.PHONY: firmware flash target-tests
firmware: apt $(FIRMWARE_TARGETS) $(FIRMWARE_CHECKS)
target-tests: firmware $(TARGET_TESTS)

clean:
	rm -rf $(BUILD)
