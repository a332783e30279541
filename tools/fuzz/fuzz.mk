# tools/fuzz/fuzz.mk — the libFuzzer harnesses (included by the main Makefile; docs/fuzzing.md).
#
#   make fuzz-build            every harness: $(BUILD)/fuzz/bin/fuzz_<name> (clang, libFuzzer, ASan+UBSan)
#   make fuzz                  each harness for FUZZ_SECONDS (default 60) on a corpus kept in
#                              $(BUILD)/fuzz/corpus, then the Python readers' mutation tests;
#                              FUZZ=sick,lines to run some only; figures -> $(BUILD)/fuzz/summary.md
#   make test                  replays tools/fuzz/regress/ and fuzzes each harness FUZZ_TEST_SECONDS (5)
#
# The project's sources are built again with clang, instrumented for coverage (fuzzer-no-link) and
# the sanitizers; a sanitizer report or a FUZZ_CHECK aborts and libFuzzer writes the input to
# $(BUILD)/fuzz/artifacts/. Every such input becomes a file of tools/fuzz/regress/<name>/.

FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 60
FUZZ_TEST_SECONDS ?= 5
FUZZ         ?=
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_CFLAGS  := $(WARN) $(FW_INC) -Ifirmware/ports/posix -Itests/unit/support -Itools/fuzz $(FUZZ_SAN) -g -O1
FUZZ_SRC     := $(sort $(wildcard tools/fuzz/fuzz_*.c))
FUZZ_NAMES   := $(patsubst tools/fuzz/fuzz_%.c,%,$(FUZZ_SRC))
FUZZ_BINS    := $(patsubst %,$(FUZZ_DIR)/bin/fuzz_%,$(FUZZ_NAMES))
# what the harnesses link: core, drivers, the RAM flash of the unit tests, the posix map file reader
# and slcan codec
FUZZ_LIB_SRC := $(LIB_SRC) tests/unit/support/fake_flash.c firmware/ports/posix/map_file.c $(PORT_TEST_SRC)
FUZZ_LIB_OBJ := $(patsubst %.c,$(FUZZ_DIR)/obj/%.o,$(FUZZ_LIB_SRC))

# glibc's NAN is a float: clang (not gcc) flags `double v = NAN` in the port's map reader
FUZZ_PORT_FLAGS := $(FW_POSIX_DEF) -Wno-double-promotion
$(FUZZ_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(SAY) "  CC  $@"
	$(Q)$(FUZZ_CC) $(FUZZ_CFLAGS) $(if $(filter firmware/ports/%,$<),$(FUZZ_PORT_FLAGS)) -fsanitize=fuzzer-no-link -MMD -MP -c $< -o $@
$(FUZZ_DIR)/libfuzz.a: $(FUZZ_LIB_OBJ)
	@rm -f $@; ar rcs $@ $^
$(FUZZ_DIR)/bin/fuzz_%: $(FUZZ_DIR)/obj/tools/fuzz/fuzz_%.o $(FUZZ_DIR)/libfuzz.a
	@mkdir -p $(dir $@)
	$(SAY) "  LD  $@"
	$(Q)$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer $^ -lm -o $@

.PHONY: fuzz fuzz-build
fuzz-build: $(FUZZ_BINS)

fuzz: apt venv
	@$(MAKE) --no-print-directory -j2 fuzz-build lib
	@BUILD=$(BUILD) VENV=$(VENV) FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ="$(FUZZ)" tools/fuzz/run.sh long $(FUZZ_NAMES)
