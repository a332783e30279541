#!/bin/sh
# Worst static stack depth of the search's entry points on the Cortex-M4F (docs/reloc.md "Memory"):
# reloc.c, map.c and types.c built as run.sh builds them (-O2, the firmware's capacities) with
# GCC's call graphs (-fcallgraph-info=su), read by tools/stack_depth.py (a libm function counts
# 64 B; indirect calls are not seen).
#   tools/bench/reloc_m4f/stack.sh [BUILD]      (objects in BUILD/bench_reloc_m4f/stack/)
set -eu
build=${1:-${BUILD:-build}}
arm=${ARM_PREFIX:-arm-none-eabi-}
case "$build" in /*) ;; *) build=$PWD/$build ;; esac
work=$build/bench_reloc_m4f/stack
cd "$(dirname "$0")/../../.."
mkdir -p "$work"
for f in reloc map types; do
    "${arm}gcc" -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -std=c11 -O2 \
        -ffunction-sections -fdata-sections -ffp-contract=off -fno-common -fcallgraph-info=su \
        -Ifirmware/core/include -c "firmware/core/src/$f.c" -o "$work/$f.o"
done
for root in lloc_reloc_step lloc_reloc_score lloc_reloc_start; do
    python3 tools/stack_depth.py "$work" --root "$root"
done
