#!/bin/sh
# make fixed-core-size (docs/fixed-point-localizer.md, "Size on the F103"): the fixed and the float
# localizer core linked alone for the Cortex-M3 as the F103 image links them: objects compiled with
# the image's flags (f1_caps.h, -Os, -flto; tests/target/target.mk), linked with -flto -Os
# --gc-sections, libgcc and newlib-nano, from the entry points the app calls (the cycle and, for
# the fixed core, the configuration conversions from binary32). Prints the code per source file
# (the out-of-line functions after LTO, each counted in the file that defines it; code inlined
# into another file's function counts there) and the largest functions; and the RAM of each core's
# state and cycle record (sizeof, via nm -S of an object that defines one of each).
# Usage: core_size.sh OBJ_DIR (…/target/m3lto/obj/firmware/core/src)
set -eu
obj=$1
gcc=${FX_GCC:-arm-none-eabi-gcc}
nm=${FX_NM:-arm-none-eabi-nm}
size=${FX_SIZE:-arm-none-eabi-size}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cpu="-mcpu=cortex-m3 -mthumb -mfloat-abi=soft"
for core in fixed float; do
    if [ $core = fixed ]; then
        p=lloc_loc_fx
        extra="lloc_lines_fx_cfg_from_f32 lloc_odom_fx_cfg_from_f32 lloc_integ_fx_cfg_from_f32"
        # the localizer's own conversion, once it exists
        if $nm --defined-only "$obj"/cfg_fx.o 2>/dev/null | grep -q ' lloc_loc_fx_cfg_from_f32$'; then
            extra="$extra lloc_loc_fx_cfg_from_f32"
        fi
    else
        p=lloc_loc
        extra=""
    fi
    ent="${p}_step ${p}_init ${p}_set_map ${p}_set_pose $extra"
    uflags=""
    for e in $ent; do uflags="$uflags -Wl,-u,$e"; done
    # shellcheck disable=SC2086
    $gcc $cpu -flto -Os -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,-e,${p}_step $uflags \
        -o "$tmp/$core.elf" "$obj"/*.o -lm
    for e in $ent; do
        $nm "$tmp/$core.elf" | grep -q " T $e\$" || { echo "core_size.sh: $e not linked" >&2; exit 1; }
    done
    echo "$core core (-flto -Os), linked from $ent:"
    echo "  $($size "$tmp/$core.elf" | awk 'NR==2 {print "text " $1 " B, data " $2 " B"}')"
    python3 tools/fixed/elf_by_file.py "$tmp/$core.elf" --nm "$nm" --readelf "${FX_READELF:-arm-none-eabi-readelf}"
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
