#!/bin/sh
# Instructions the global-localization search (firmware/core/src/reloc.c) executes on the
# Cortex-M4F: lloc_reloc_score / _start / _step on three scenes of tests/unit/test_reloc.c
# (gen_scenes.c), run on qemu-system-arm -M netduinoplus2 with the counting plugin
# tools/qemu/insn_count.c; then the building again, one part of the step at a time (verification,
# generation, pre-scores, full scores). docs/reloc.md "Work budget" cites the report.
#
#   tools/bench/reloc_m4f/run.sh [BUILD [OUT.md]]     (or the BUILD and OUT variables)
#   make bench-reloc                                  (BUILD=build, OUT=docs/results/bench_reloc_m4f.md)
#
# Everything it makes goes to BUILD/bench_reloc_m4f/ (default BUILD: build). The Markdown report is
# printed, and written to OUT when given. PLUGIN: the plugin (default BUILD/target/libinsn_count.so,
# which `make bench-reloc` builds). BENCH_CMD: the command the report names (default: this one).
set -eu

build=${1:-${BUILD:-build}}
out=${2:-${OUT:-}}
cmd=${BENCH_CMD:-"tools/bench/reloc_m4f/run.sh${*:+ $*}"}
plugin=${PLUGIN:-$build/target/libinsn_count.so}
arm=${ARM_PREFIX:-arm-none-eabi-}

# absolute paths before moving to the repository root (the sources' paths are relative to it)
abs() { case "$1" in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
work=$(abs "$build")/bench_reloc_m4f
plugin=$(abs "$plugin")
[ -z "$out" ] || out=$(abs "$out")
here=tools/bench/reloc_m4f
cd "$(dirname "$0")/../../.."
mkdir -p "$work"

for tool in "${arm}gcc" qemu-system-arm python3; do
    command -v "$tool" >/dev/null || { echo "error: $tool not found (make apt)" >&2; exit 1; }
done
[ -f "$plugin" ] || { echo "error: no plugin $plugin (make bench-reloc builds it)" >&2; exit 1; }

# 1. the scenes, from the unit test's simulator (host gcc; the test includes reloc.c and map.c)
"${CC:-gcc}" -std=c11 -Wall -Wextra -Wpedantic -Werror -O1 -Itests/unit -Itests/unit/support \
    -Ifirmware/core/include "$here/gen_scenes.c" tests/unit/support/test_util.c firmware/core/src/types.c \
    -lcmocka -lm -o "$work/gen_scenes"
"$work/gen_scenes" "$work/scenes.h"

# 2. the image: tests/target/target.mk's M4F flags (-O2, hard float, newlib-nano), and the unit
# test's map capacity (512 lines) so that the 500-line maps fit
cpu="-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
cflags="$cpu -std=c11 -Wall -Wextra -Wpedantic -Werror -Wdouble-promotion -Wfloat-conversion -O2 -g
    -ffunction-sections -fdata-sections -ffp-contract=off -fno-common -Ifirmware/core/include -Itests/target
    -DLLOC_CFG_MAX_MAP_LINES=512u"
ldflags="$cpu -nostartfiles --specs=nano.specs -Wl,--gc-sections -Ltests/target -Tqemu_f405.ld"
# shellcheck disable=SC2086  # the flag lists are split on purpose
arm_cc() { "${arm}gcc" $cflags "$@"; }
# shellcheck disable=SC2086
arm_link() { "${arm}gcc" $ldflags "$@" -lm; }

# one copy of reloc.c for the image and the parts below, so that both measure the same code
cp firmware/core/src/reloc.c "$work/reloc.c"
for f in map types; do
    arm_cc -c "firmware/core/src/$f.c" -o "$work/$f.o"
done
arm_cc -c "$work/reloc.c" -o "$work/reloc.o"
arm_cc -I"$work" -c "$here/bench.c" -o "$work/bench.o"
# shellcheck disable=SC2086
"${arm}gcc" $cpu -Wa,--defsym,LLOC_FPU=1 -c tests/target/qemu_startup.s -o "$work/startup.o"
arm_link -o "$work/bench.elf" "$work/bench.o" "$work/reloc.o" "$work/map.o" "$work/types.o" "$work/startup.o"

# sym NAME SYMBOL: its address in NAME.elf
sym() { "${arm}nm" "$work/$1.elf" | awk -v s="$2" '$3 == s { print "0x" $1 }'; }
# run NAME: NAME.elf under QEMU; NAME.out what it printed, NAME.counts one count per marker pair
run() {
    begin=$(sym "$1" lloc_qemu_mark_begin)
    end=$(sym "$1" lloc_qemu_mark_end)
    timeout 1800 qemu-system-arm -M netduinoplus2 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -kernel "$work/$1.elf" \
        -plugin "$plugin,begin=$begin,end=$end,out=$work/$1.counts" >"$work/$1.out" 2>&1 ||
        { cat "$work/$1.out" >&2; echo "error: $1.elf failed under QEMU" >&2; exit 1; }
}
run bench

# 3. the building by part: a copy of reloc.c with markers around one part at a time (the
# others only add up their units); the generation's count includes its pre- and full scores
{
    cat <<'EOF'
#include <stdint.h>
void lloc_qemu_mark_begin(uint32_t mark);
void lloc_qemu_mark_end(uint32_t mark);
extern uint32_t lloc_bench_part_units[4];
#define PART_BEGIN(k) do { if ((k) == LLOC_BENCH_PART) { lloc_qemu_mark_begin(k); } } while (0)
#define PART_END(k, units) do { if ((k) == LLOC_BENCH_PART) { lloc_qemu_mark_end(k); } \
                                lloc_bench_part_units[k] += (units); } while (0)
#line 1 "firmware/core/src/reloc.c"
EOF
    # each part's call between its markers, its units from the work counter before and after
    # (on the same line: the #line above stays true)
    sed -e 's/^        prv_verify(r, &st, &vw);$/{ const uint32_t u0 = vw.used; PART_BEGIN(0);& PART_END(0, vw.used - u0); }/' \
        -e 's/^        prv_gen_run(r, &st, &st.wk);$/{ const uint32_t u1 = st.wk.used; PART_BEGIN(1);& PART_END(1, st.wk.used - u1); }/' \
        -e 's/^    const prv_res_t pre = prv_prescore(.*$/const uint32_t u2 = wk->used; PART_BEGIN(2);& PART_END(2, wk->used - u2);/' \
        -e 's/^    const prv_res_t full = prv_score(.*$/const uint32_t u3 = wk->used; PART_BEGIN(3);& PART_END(3, wk->used - u3);/' \
        "$work/reloc.c"
} >"$work/reloc_parts.c"
if [ "$(grep -c 'PART_END([0-3],' "$work/reloc_parts.c")" != 4 ]; then
    echo "error: reloc.c changed, the part markers of $here/run.sh no longer apply" >&2
    exit 1
fi
arm_cc -DLLOC_BENCH_PART -I"$work" -c "$here/bench.c" -o "$work/bench_parts.o"
for p in 0 1 2 3; do
    arm_cc -DLLOC_BENCH_PART="$p" -c "$work/reloc_parts.c" -o "$work/reloc_part$p.o"
    arm_link -o "$work/part$p.elf" "$work/bench_parts.o" "$work/reloc_part$p.o" "$work/map.o" "$work/types.o" \
        "$work/startup.o"
    run "part$p"
done

# 4. the report
python3 "$here/report.py" "$work" --cmd "$cmd" --qemu "$(qemu-system-arm --version | head -n 1)" \
    --gcc "$("${arm}gcc" --version | head -n 1)" \
    --source "reloc.c sha256 $(sha256sum "$work/reloc.c" | cut -c 1-16)" >"$work/report.md"
cat "$work/report.md"
if [ -n "$out" ]; then
    mkdir -p "$(dirname "$out")"
    cp "$work/report.md" "$out"
    echo "wrote $out" >&2
fi
