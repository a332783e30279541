#!/bin/sh
# sizeof lloc_reloc_t and its parts (docs/reloc.md "Memory"): sizes.c compiled for the host (float
# and double) and the Cortex-M4F (default capacities, and 512 / 24 map lines), one line a build.
#   tools/bench/reloc_m4f/sizes.sh [BUILD]      (objects in BUILD/bench_reloc_m4f/sizes/)
set -eu
build=${1:-${BUILD:-build}}
arm=${ARM_PREFIX:-arm-none-eabi-}
case "$build" in /*) ;; *) build=$PWD/$build ;; esac
work=$build/bench_reloc_m4f/sizes
cd "$(dirname "$0")/../../.."
mkdir -p "$work"

# size TAG COMPILER NM FLAGS...: one line "TAG: name=bytes ..."
size() {
    tag=$1 compiler=$2 nm=$3
    shift 3
    # shellcheck disable=SC2086  # the compiler may carry its CPU flags
    $compiler -std=c11 -Ifirmware/core/include "$@" -c tools/bench/reloc_m4f/sizes.c -o "$work/$tag.o"
    printf '%s:' "$tag"
    "$nm" -S -t d "$work/$tag.o" | awk '$4 ~ /^size_/ { printf " %s=%d", substr($4, 6), $2 }'
    echo
}
m4f="${arm}gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
size host-float "${CC:-gcc}" nm
size host-double "${CC:-gcc}" nm -DLLOC_CFG_REAL_DOUBLE
size m4f "$m4f" "${arm}nm"
size m4f-512-lines "$m4f" "${arm}nm" -DLLOC_CFG_MAX_MAP_LINES=512u
size m4f-24-lines "$m4f" "${arm}nm" -DLLOC_CFG_MAX_MAP_LINES=24u
