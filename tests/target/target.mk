# tests/target/target.mk — the QEMU test images of the core (included by the main Makefile).
# docs/targets.md "Running the core under QEMU".
#
#   $(BUILD)/target/qemu_core_m4f.elf  Cortex-M4F, hard float, for qemu-system-arm -M netduinoplus2
#   $(BUILD)/target/qemu_core_m3.elf   Cortex-M3, soft float,  for qemu-system-arm -M lm3s6965evb
#   make target-images   both images (+ sizes)
#   make target-py       the QEMU comparison tests alone (pytest tests/target)
#   make target-bench    instruction count of one localizer cycle on the M4F (QEMU plugin)
#                        -> docs/results/qemu_insn_count.md; and issue 16's goals (fixed-target-bench)
#                        -> docs/results/fixed-m3-cycle.md, docs/results/fixed-f103-image.md
#
# The images run the real core (CORE_SRC) on an input file read over semihosting; the pytest
# test tests/target/test_qemu_core.py compares their output with the host float build.
# -O2: the image measures the cycle cost, so it is built for speed like a production hot path.
# -ffp-contract=off: no a*b+c -> vfma contraction, so the M4F computes what the host x86-64
# build (no FMA) and the soft-float M3 build compute, bit for bit. (-std=c11 from WARN already
# implies it for GCC; it is spelled out so a change of -std cannot silently switch it on.)

TGT_DIR  := $(BUILD)/target
TGT_CC   := $(ARM_PREFIX)gcc
TGT_SIZE := $(ARM_PREFIX)size
TGT_FP_CONTRACT ?= off
TGT_CFLAGS := $(WARN) -Ifirmware/core/include -O2 -g -ffunction-sections -fdata-sections \
              -ffp-contract=$(TGT_FP_CONTRACT) -fno-common
TGT_M4F_CPU := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
TGT_M3_CPU  := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
# the lm3s6965's 64 KiB of RAM: maps of up to 256 lines (the default 2048 would give the search an
# index of 20 KiB); every run the comparison tests feed it has a room-sized map, where the capacity
# changes nothing (map.h: the store and the consider slots stay 64)
TGT_M3_CAPS := -DLLOC_CFG_MAX_MAP_LINES=256u
TGT_SRC := $(CORE_SRC) tests/target/qemu_core_main.c tests/target/tio_semi.c tests/target/llqi.c
TGT_LDFLAGS := -nostartfiles --specs=nano.specs -Wl,--gc-sections -Ltests/target
TGT_LDS := tests/target/qemu_sections.ld

TGT_M4F_OBJ := $(patsubst %.c,$(TGT_DIR)/m4f/obj/%.o,$(TGT_SRC)) $(TGT_DIR)/m4f/obj/qemu_startup.o
TGT_M3_OBJ  := $(patsubst %.c,$(TGT_DIR)/m3/obj/%.o,$(TGT_SRC)) $(TGT_DIR)/m3/obj/qemu_startup.o
TGT_M4F_ELF := $(TGT_DIR)/qemu_core_m4f.elf
TGT_M3_ELF  := $(TGT_DIR)/qemu_core_m3.elf

$(TGT_DIR)/m4f/obj/%.o: %.c tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M4F_CPU) $(TGT_CFLAGS) -MMD -MP -c $< -o $@
$(TGT_DIR)/m3/obj/%.o: %.c tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_M3_CAPS) $(TGT_CFLAGS) -MMD -MP -c $< -o $@
$(TGT_DIR)/m4f/obj/qemu_startup.o: tests/target/qemu_startup.s
	@mkdir -p $(dir $@)
	$(Q)$(TGT_CC) $(TGT_M4F_CPU) -Wa,--defsym,LLOC_FPU=1 -c $< -o $@
$(TGT_DIR)/m3/obj/qemu_startup.o: tests/target/qemu_startup.s
	@mkdir -p $(dir $@)
	$(Q)$(TGT_CC) $(TGT_M3_CPU) -c $< -o $@

$(TGT_M4F_ELF): $(TGT_M4F_OBJ) tests/target/qemu_f405.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M4F_CPU) $(TGT_LDFLAGS) -Tqemu_f405.ld -Wl,-Map=$(@:.elf=.map) \
	    -o $@ $(TGT_M4F_OBJ) -lm
	$(Q)$(TGT_SIZE) $@
$(TGT_M3_ELF): $(TGT_M3_OBJ) tests/target/qemu_lm3s6965.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_LDFLAGS) -Tqemu_lm3s6965.ld -Wl,-Map=$(@:.elf=.map) \
	    -o $@ $(TGT_M3_OBJ) -lm
	$(Q)$(TGT_SIZE) $@

# the M4F image with a 2,016-line building map and its index built into flash (target-bench's
# map-size rows, issue 14): the generated header from tools/qemu/count_insns.py
TGT_BLDG_H   := $(TGT_DIR)/bench_building_map.h
TGT_BLDG_OBJ := $(TGT_DIR)/m4f-bldg/qemu_core_main.o
TGT_BLDG_ELF := $(TGT_DIR)/qemu_core_m4f_building.elf
$(TGT_BLDG_H): tools/qemu/count_insns.py host/lineloc/mapfile.py host/lineloc/sim/worlds.py | venv lib
	@mkdir -p $(dir $@)
	$(SAY) "  GEN $@"
	$(Q)LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/qemu/count_insns.py --write-builtin-map $@ >/dev/null
$(TGT_BLDG_OBJ): tests/target/qemu_core_main.c $(TGT_BLDG_H) tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M4F_CPU) $(TGT_CFLAGS) -DLLOC_QEMU_BUILTIN_MAP='"$(abspath $(TGT_BLDG_H))"' \
	    -MMD -MP -c $< -o $@
$(TGT_BLDG_ELF): $(filter-out $(TGT_DIR)/m4f/obj/tests/target/qemu_core_main.o,$(TGT_M4F_OBJ)) $(TGT_BLDG_OBJ) \
                 tests/target/qemu_f405.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M4F_CPU) $(TGT_LDFLAGS) -Tqemu_f405.ld -Wl,-Map=$(@:.elf=.map) -o $@ \
	    $(filter-out $(TGT_DIR)/m4f/obj/tests/target/qemu_core_main.o,$(TGT_M4F_OBJ)) $(TGT_BLDG_OBJ) -lm
	$(Q)$(TGT_SIZE) $@

# the fixed-point core (issue 16) on the Cortex-M3 with the F103's capacities and flags, and the same
# source as a host program (UBSan on: undefined behaviour would be the one way the two could
# differ); tests/target/test_qemu_fixed.py requires their outputs to be byte for byte equal
TGT_FX_SRC := $(CORE_SRC) tests/target/qemu_fixed_main.c tests/target/llqi.c
TGT_FX_CAPS := -include firmware/ports/stm32f1/f1_caps.h
TGT_FX_OBJ := $(patsubst %.c,$(TGT_DIR)/m3fx/obj/%.o,$(TGT_FX_SRC) tests/target/tio_semi.c) $(TGT_DIR)/m3/obj/qemu_startup.o
TGT_FX_ELF := $(TGT_DIR)/qemu_fixed_m3.elf
TGT_FX_HOST := $(TGT_DIR)/fixed_host
$(TGT_DIR)/m3fx/obj/%.o: %.c tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_FX_CAPS) $(WARN) -Ifirmware/core/include -Os -g -ffunction-sections \
	    -fdata-sections -fno-common -MMD -MP -c $< -o $@
$(TGT_FX_ELF): $(TGT_FX_OBJ) tests/target/qemu_lm3s6965.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_LDFLAGS) -Tqemu_lm3s6965.ld -o $@ $(TGT_FX_OBJ) -lm
	$(Q)$(TGT_SIZE) $@
$(TGT_FX_HOST): $(TGT_FX_SRC) tests/target/tio_stdio.c $(wildcard tests/target/*.h) $(CORE_H) tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(CC) $(TGT_FX_CAPS) $(WARN) -Ifirmware/core/include -O2 -g -fsanitize=undefined -fno-sanitize-recover=undefined \
	    $(filter %.c,$^) -lm -o $@
# the same image as the STM32F103CB builds it (LLOC_F1_FLASH_KIB 128: f1_caps.h's speed build), for
# the cycle count of the fixed image `make firmware` ships (the same integers: the knob only inlines)
TGT_FXS_OBJ := $(patsubst %.c,$(TGT_DIR)/m3fxs/obj/%.o,$(TGT_FX_SRC) tests/target/tio_semi.c) $(TGT_DIR)/m3/obj/qemu_startup.o
TGT_FXS_ELF := $(TGT_DIR)/qemu_fixed_m3_cb.elf
$(TGT_DIR)/m3fxs/obj/%.o: %.c tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_FX_CAPS) -DLLOC_F1_FLASH_KIB=128 $(WARN) -Ifirmware/core/include -Os -g \
	    -ffunction-sections -fdata-sections -fno-common -MMD -MP -c $< -o $@
$(TGT_FXS_ELF): $(TGT_FXS_OBJ) tests/target/qemu_lm3s6965.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_LDFLAGS) -Tqemu_lm3s6965.ld -o $@ $(TGT_FXS_OBJ) -lm
	$(Q)$(TGT_SIZE) $@
# the float core built the same way (the F103's capacities, -Os, soft float): the cycle-cost
# comparison of tools/fixed/m3_cycle_insns.py (make fixed-m3-cycle-bench)
TGT_F1F_OBJ := $(patsubst %.c,$(TGT_DIR)/m3fx/obj/%.o,$(CORE_SRC) tests/target/qemu_core_main.c tests/target/llqi.c \
                 tests/target/tio_semi.c) $(TGT_DIR)/m3/obj/qemu_startup.o
TGT_F1F_ELF := $(TGT_DIR)/qemu_core_m3f1.elf
$(TGT_F1F_ELF): $(TGT_F1F_OBJ) tests/target/qemu_lm3s6965.ld $(TGT_LDS)
	$(SAY) "  LD  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_LDFLAGS) -Tqemu_lm3s6965.ld -o $@ $(TGT_F1F_OBJ) -lm
	$(Q)$(TGT_SIZE) $@
# the counting plugin (qemu-plugin.h from Debian's QEMU source package, see the script); defined
# before the first rule that names it (prerequisites are expanded when make reads the rule)
TGT_PLUGIN := $(TGT_DIR)/libinsn_count.so
QEMU_PLUGIN_ARGS := tools/qemu/plugin_args.c tools/qemu/plugin_args.h
$(TGT_PLUGIN): tools/qemu/insn_count.c $(QEMU_PLUGIN_ARGS) tools/qemu/build_plugin.sh
	$(Q)tools/qemu/build_plugin.sh $(TGT_DIR)
# the per-block plugin (after the counting one: that fetches the header)
TGT_PROF_PLUGIN := $(TGT_DIR)/libinsn_prof.so
$(TGT_PROF_PLUGIN): tools/qemu/insn_prof.c $(QEMU_PLUGIN_ARGS) tools/qemu/build_plugin.sh | $(TGT_PLUGIN)
	$(Q)tools/qemu/build_plugin.sh $(TGT_DIR) insn_prof
.PHONY: fixed-m3-cycle-bench
fixed-m3-cycle-bench: $(TGT_FX_ELF) $(TGT_FXS_ELF) $(TGT_F1F_ELF) $(TGT_PLUGIN) $(TGT_PROF_PLUGIN) lib venv
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/fixed/m3_cycle_insns.py --fixed $(TGT_FX_ELF) \
	    --fixed-cb $(TGT_FXS_ELF) \
	    --float $(TGT_F1F_ELF) --plugin $(abspath $(TGT_PLUGIN)) --prof-plugin $(abspath $(TGT_PROF_PLUGIN)) \
	    --nm $(ARM_PREFIX)nm --objdump $(ARM_PREFIX)objdump --out docs/results/fixed-m3-cycle.md
# the fixed and the float core linked alone for the M3 as the F103 image links them
# (docs/fixed-point-localizer.md, "Size on the F103"): the core's objects compiled with the image's
# own flags (port.mk's F1_CFLAGS less the port's include paths: f1_caps.h, -Os, -flto) and linked
# with -flto -Os from the entry points the app calls
TGT_LTO_OBJ := $(patsubst %.c,$(TGT_DIR)/m3lto/obj/%.o,$(CORE_SRC))
$(TGT_DIR)/m3lto/obj/%.o: %.c tests/target/target.mk
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(TGT_CC) $(TGT_M3_CPU) $(TGT_FX_CAPS) $(WARN) -Ifirmware/core/include -Os -g -flto -ffunction-sections \
	    -fdata-sections -fno-common -MMD -MP -c $< -o $@
.PHONY: fixed-core-size
fixed-core-size: $(TGT_LTO_OBJ)
	@FX_GCC=$(TGT_CC) FX_NM=$(ARM_PREFIX)nm FX_SIZE=$(TGT_SIZE) sh tools/fixed/core_size.sh $(TGT_DIR)/m3lto/obj/firmware/core/src
.PHONY: fixed-bitexact
fixed-bitexact: $(TGT_FX_ELF) $(TGT_FX_HOST) lib venv
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) LINELOC_TARGET_DIR=$(abspath $(TGT_DIR)) \
	    $(PY) -m pytest -q -rs tests/target/test_qemu_fixed.py

.PHONY: target-images target-bench target-py
target-images: $(TGT_M4F_ELF) $(TGT_M3_ELF)
# the QEMU test programs; tests/target/test_qemu_core.py runs them (from tools/run_tests.sh once
# tests/target is among its pytest dirs, or alone with `make target-py`)
TARGET_TESTS += $(TGT_M4F_ELF) $(TGT_M3_ELF) $(TGT_FX_ELF) $(TGT_FX_HOST)
# the QEMU comparison tests alone (they skip with the reason when qemu-system-arm is missing)
target-py: target-images lib venv
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) LINELOC_TARGET_DIR=$(abspath $(TGT_DIR)) \
	    $(PY) -m pytest -q -rs tests/target
target-bench: target-images $(TGT_BLDG_ELF) $(TGT_PLUGIN) venv
	@LINELOC_LIB_DIR=$(abspath $(LIB_DIR)) $(PY) tools/qemu/count_insns.py \
	    --elf $(TGT_M4F_ELF) --building-elf $(TGT_BLDG_ELF) --plugin $(TGT_PLUGIN) --work $(TGT_DIR)/bench \
	    --out docs/results/qemu_insn_count.md
	@$(MAKE) --no-print-directory fixed-target-bench BUILD=$(BUILD)
# issue 16's goals, figures beside them: the fixed core's instructions per cycle on the M3 against
# soft float (fixed-m3-cycle-bench) and the F103 image on each core against the budget and the goals
# (port.mk's measurement links; an image over the budget is still measured)
.PHONY: fixed-target-bench
fixed-target-bench:
	@$(MAKE) --no-print-directory fixed-m3-cycle-bench BUILD=$(BUILD)
	@$(MAKE) --no-print-directory F1_CORE=float $(BUILD)/fw/stm32f1/lineloc-f1-measure.elf BUILD=$(BUILD)
	@$(MAKE) --no-print-directory F1_CORE=fixed $(BUILD)/fw/stm32f1-fixed/lineloc-f1-measure.elf BUILD=$(BUILD)
	@$(MAKE) --no-print-directory F1_PART=cb F1_CORE=fixed $(BUILD)/fw/stm32f1cb-fixed/lineloc-f1-measure.elf BUILD=$(BUILD)
	@python3 tools/fixed/f103_image.py --nm $(ARM_PREFIX)nm --float $(BUILD)/fw/stm32f1/lineloc-f1-measure.elf \
	    --fixed $(BUILD)/fw/stm32f1-fixed/lineloc-f1-measure.elf \
	    --fixed-cb $(BUILD)/fw/stm32f1cb-fixed/lineloc-f1-measure.elf --out docs/results/fixed-f103-image.md
