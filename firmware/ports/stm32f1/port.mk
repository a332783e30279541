# stm32f1 port (STM32F103, Cortex-M3, 72 MHz, 20 KiB RAM; 64 KiB flash on the C8, 128 KiB on the
# CB): the image, its budget check and `make flash TARGET=stm32f1` (docs/targets.md, "STM32F103C8
# (Cortex-M3)").
# -Os (flash is the scarcer of the two budgets on this part besides RAM, and -Os is what the 62 KiB
# of code pages call for).
# F1_PART=c8 (default): the STM32F103C8, 64 KiB of flash; F1_PART=cb: the STM32F103CB, the same
# die package, pins and 20 KiB of RAM with 128 KiB of flash (RM0008: both medium-density, 1 KiB
# pages). The last two pages are the configuration banks on either (flash_f1.c).
# F1_CORE=float (the C8's default): the float core as soft float; F1_CORE=fixed (the CB's default):
# the fixed-point core (LLOC_CFG_FIXED 1, docs/app.md "The core: float or fixed point"). Each
# part/core pair is built in its own directory (stm32f1, stm32f1-fixed, stm32f1cb-fixed, ...) with
# its budget check: the fixed core does not fit the C8 (the check prints the figures and fails),
# so `make firmware` ships the C8 with the float core and the CB with the fixed one
# (docs/fixed-point-localizer.md, "The F103 image").
F1_PART  ?= c8
ifeq ($(F1_PART),c8)
F1_FLASH_KIB := 64
F1_PART_DIR  :=
F1_CORE      ?= float
else ifeq ($(F1_PART),cb)
F1_FLASH_KIB := 128
F1_PART_DIR  := cb
F1_CORE      ?= fixed
else
$(error F1_PART must be c8 or cb, not '$(F1_PART)')
endif
F1_PART_NAME := STM32F103$(shell echo $(F1_PART) | tr a-z A-Z)
ifeq ($(F1_CORE),fixed)
F1_DIR   := $(BUILD)/fw/stm32f1$(F1_PART_DIR)-fixed
F1_CORE_DEF := -DLLOC_CFG_FIXED=1
else ifeq ($(F1_CORE),float)
F1_DIR   := $(BUILD)/fw/stm32f1$(F1_PART_DIR)
F1_CORE_DEF :=
else
$(error F1_CORE must be float or fixed, not '$(F1_CORE)')
endif
F1_PORT  := firmware/ports/stm32f1
F1_ARCH  := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
# Compile-time capacities for this part: f1_caps.h (also read by the host RAM check,
# tests/unit/support/ram_budget_f1.c), force-included into every object.
F1_CAPS  ?= -include $(F1_PORT)/f1_caps.h
F1_STACK ?= 2048
F1_RAM_BUDGET   := 20480
# flash budget: the part's flash less the two configuration pages (63,488 B on the C8)
F1_CODE_KIB     := $(shell echo $$(($(F1_FLASH_KIB) - 2)))
F1_FLASH_BUDGET := $(shell echo $$(($(F1_CODE_KIB) * 1024)))
# the optimisation level, compile and link (docs/fixed-point-localizer.md "What is left" measures others)
F1_OPT ?= -Os
F1_CFLAGS := $(WARN) $(F1_ARCH) $(F1_CAPS) $(F1_CORE_DEF) -DLLOC_F1_FLASH_KIB=$(F1_FLASH_KIB) $(F1_OPT) -g -ffunction-sections -fdata-sections -fno-common \
             -fstack-usage $(FW_INC) -I$(F1_PORT) -Ifirmware/ports/cortexm
F1_SRC   := $(CORE_SRC) $(DRV_SRC) $(APP_SRC) $(filter-out $(F1_PORT)/f1_ram_report.c,$(sort $(wildcard $(F1_PORT)/*.c))) \
            $(sort $(wildcard firmware/ports/cortexm/*.c))
F1_OBJ   := $(patsubst %.c,$(F1_DIR)/obj/%.o,$(F1_SRC))
# Link-time optimisation: cross-module inlining and dead-code removal; IEEE semantics unchanged
# (no -ffast-math; -std=c11 keeps contraction off), so the numbers are those of the plain build.
F1_LTO ?= -flto
F1_LDFLAGS := $(F1_ARCH) $(F1_LTO) $(F1_OPT) -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,--no-warn-rwx-segments

$(F1_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(ARM_PREFIX)gcc $(F1_CFLAGS) $(F1_LTO) -MMD -MP -c $< -o $@

$(F1_DIR)/f1.ld: $(F1_PORT)/stm32f103c8.ld.in
	@mkdir -p $(dir $@)
	$(Q)$(ARM_PREFIX)cpp -P -undef -DF1_FLASH_LEN=$(F1_CODE_KIB)K -DF1_RAM_LEN=20K -DF1_STACK=$(F1_STACK) $< -o $@
$(F1_DIR)/f1-measure.ld: $(F1_PORT)/stm32f103c8.ld.in
	@mkdir -p $(dir $@)
	$(Q)$(ARM_PREFIX)cpp -P -undef -DF1_FLASH_LEN=512K -DF1_RAM_LEN=256K -DF1_STACK=$(F1_STACK) $< -o $@

# The measurement link: the same objects with room to spare, only to say how much RAM the image
# needs (never flashed; the budget check below decides).
$(F1_DIR)/lineloc-f1-measure.elf: $(F1_OBJ) $(F1_DIR)/f1-measure.ld
	$(SAY) "  LD  $@"
	$(Q)$(ARM_PREFIX)gcc $(F1_LDFLAGS) -T $(F1_DIR)/f1-measure.ld -Wl,-Map=$(F1_DIR)/lineloc-f1-measure.map $(F1_OBJ) -lm -o $@

# Member sizes of lloc_app_t in this build (an object of sizeof arrays, never linked).
$(F1_DIR)/f1_ram_report.o: $(F1_PORT)/f1_ram_report.c
	@mkdir -p $(dir $@)
	$(Q)$(ARM_PREFIX)gcc $(F1_CFLAGS) -c $< -o $@

# Budget: flash = text + data <= 62 KiB (the last two pages are the config banks), RAM = stack +
# .noinit + .data + .bss <= 20 KiB. Prints text/data/bss (bss includes the stack) and what uses
# the RAM; fails the build when over.
$(F1_DIR)/budget.ok: $(F1_DIR)/lineloc-f1-measure.elf $(F1_DIR)/f1_ram_report.o
	@rm -f $@
	@echo "stm32f1 ($(F1_PART_NAME), $(F1_CORE) core, soft-float, -Os, stack $(F1_STACK) B):"
	@$(ARM_PREFIX)size $< | sed 's/^/  /'
	@echo "  RAM users (bytes):"; $(ARM_PREFIX)nm -S --size-sort $< | awk '$$3 ~ /[bBdD]/' | tail -8 | \
	  while read a s t n; do printf "    %-28s %6d\n" $$n $$((0x$$s)); done
	@echo "  lloc_app_t members (bytes):"; $(ARM_PREFIX)nm -S --size-sort $(F1_DIR)/f1_ram_report.o | tail -16 | \
	  while read a s t n; do printf "    %-28s %6d\n" $$n $$((0x$$s)); done
	@ram=$$((0x$$($(ARM_PREFIX)nm $< | awk '$$3=="__ram_used"{print $$1}'))); \
	 fl=$$((0x$$($(ARM_PREFIX)nm $< | awk '$$3=="__flash_used"{print $$1}'))); \
	 echo "  flash $$fl / $(F1_FLASH_BUDGET) B, RAM $$ram / $(F1_RAM_BUDGET) B (incl. stack)"; \
	 if [ $$fl -gt $(F1_FLASH_BUDGET) ] || [ $$ram -gt $(F1_RAM_BUDGET) ]; then \
	   echo "stm32f1: OVER BUDGET: flash $$fl > $(F1_FLASH_BUDGET) or RAM $$ram > $(F1_RAM_BUDGET) (docs/targets.md)" >&2; exit 1; fi
	@touch $@

# The image (only after the budget passed; the linker script asserts the same limits again).
$(F1_DIR)/lineloc-f1.elf: $(F1_OBJ) $(F1_DIR)/f1.ld $(F1_DIR)/budget.ok
	$(SAY) "  LD  $@"
	$(Q)$(ARM_PREFIX)gcc $(F1_LDFLAGS) -T $(F1_DIR)/f1.ld -Wl,-Map=$(F1_DIR)/lineloc-f1.map $(F1_OBJ) -lm -o $@
$(F1_DIR)/lineloc-f1.bin: $(F1_DIR)/lineloc-f1.elf
	$(Q)$(ARM_PREFIX)objcopy -O binary $< $@
$(F1_DIR)/lineloc-f1.hex: $(F1_DIR)/lineloc-f1.elf
	$(Q)$(ARM_PREFIX)objcopy -O ihex $< $@

.PHONY: fw-stm32f1 fw-stm32f1-image
fw-stm32f1: $(F1_DIR)/lineloc-f1-measure.elf $(F1_DIR)/budget.ok fw-stm32f1-image
fw-stm32f1-image: $(F1_DIR)/lineloc-f1.elf $(F1_DIR)/lineloc-f1.bin $(F1_DIR)/lineloc-f1.hex
FIRMWARE_TARGETS += $(F1_DIR)/lineloc-f1-measure.elf
FIRMWARE_CHECKS  += $(F1_DIR)/budget.ok fw-stm32f1-image
# `make firmware` also builds the CB with the fixed core (its own make: one part per invocation),
# unless the part was chosen on the command line
ifeq ($(F1_PART)/$(origin F1_PART),c8/file)
.PHONY: fw-stm32f1cb
fw-stm32f1cb:
	@$(MAKE) --no-print-directory F1_PART=cb F1_CORE=fixed BUILD=$(BUILD) fw-stm32f1
FIRMWARE_CHECKS  += fw-stm32f1cb
endif

# make flash TARGET=stm32f1 [F1_PART=cb] (ST-LINK; not runnable on the build machines). openocd by
# default, F1_FLASHER=st-flash for stlink-tools.
ifeq ($(TARGET),stm32f1)
F1_FLASHER ?= openocd
flash: $(F1_DIR)/lineloc-f1.elf $(F1_DIR)/lineloc-f1.bin
ifeq ($(F1_FLASHER),st-flash)
	st-flash --reset write $(F1_DIR)/lineloc-f1.bin 0x08000000
else
	openocd -f interface/stlink.cfg -f target/stm32f1x.cfg -c "program $(F1_DIR)/lineloc-f1.elf verify reset exit"
endif
endif

-include $(shell find $(F1_DIR) -name '*.d' 2>/dev/null)
