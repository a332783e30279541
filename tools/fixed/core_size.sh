#!/bin/sh
# make fixed-core-size (docs/fixed-point-localizer.md, "Size on the F103"): the fixed and the float
# localizer core linked alone for the Cortex-M3 from their entry points (--gc-sections, libgcc,
# newlib-nano), from the objects of the F103-like QEMU images (f1_caps.h, -Os), with the code per
# source file; and the RAM of each core's state and cycle record (sizeof, via nm -S of an object
# that defines one of each). Usage: core_size.sh OBJ_DIR (…/target/m3fx/obj/firmware/core/src)
set -eu
obj=$1
gcc=${FX_GCC:-arm-none-eabi-gcc}
nm=${FX_NM:-arm-none-eabi-nm}
size=${FX_SIZE:-arm-none-eabi-size}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cpu="-mcpu=cortex-m3 -mthumb -mfloat-abi=soft"
for core in fixed float; do
    if [ $core = fixed ]; then p=lloc_loc_fx; else p=lloc_loc; fi
    # shellcheck disable=SC2086
    $gcc $cpu -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,-e,${p}_step -Wl,-u,${p}_init \
        -Wl,-u,${p}_set_map -Wl,-u,${p}_set_pose -o "$tmp/$core.elf" "$obj"/*.o -lm
    echo "$core core, linked from ${p}_step/_init/_set_map/_set_pose: $($size "$tmp/$core.elf" | awk 'NR==2 {print "text " $1 " B, data " $2 " B"}')"
    $nm -l -S --defined-only "$tmp/$core.elf" | python3 -c '
import collections, sys
per = collections.Counter()
for line in sys.stdin:
    f = line.split()
    if len(f) >= 5 and len(f[1]) == 8:
        per[f[4].rsplit(":", 1)[0].rsplit("/", 1)[-1]] += int(f[1], 16)
for name, n in per.most_common(8):
    print(f"  {n:7d} B  {name}")'
done
cat > "$tmp/sz.c" <<'C'
#include "lineloc/localizer.h"
#include "lineloc/localizer_fx.h"
lloc_localizer_t g_float_state;
lloc_loc_diag_t g_float_diag;
lloc_localizer_fx_t g_fixed_state;
lloc_loc_fx_diag_t g_fixed_diag;
C
# shellcheck disable=SC2086
$gcc $cpu -include firmware/ports/stm32f1/f1_caps.h -Ifirmware/core/include -fno-common -c "$tmp/sz.c" -o "$tmp/sz.o"
echo "RAM (F103 capacities):"
$nm -S "$tmp/sz.o" | while read -r _ s _ n; do printf '  %-16s %6d B\n' "$n" "$((0x$s))"; done
