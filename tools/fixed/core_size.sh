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
    $nm -l -S --defined-only "$tmp/$core.elf" > "$tmp/$core.nm"
    ${FX_READELF:-arm-none-eabi-readelf} --debug-dump=decodedline "$tmp/$core.elf" > "$tmp/$core.lines" 2>/dev/null
    ${FX_READELF:-arm-none-eabi-readelf} -S -W "$tmp/$core.elf" > "$tmp/$core.sec"
    python3 - "$tmp/$core.nm" "$tmp/$core.lines" "$tmp/$core.sec" <<'PY'
import collections, re, sys
nm, lines, sec = sys.argv[1:4]
text = [(int(m.group(1), 16), int(m.group(2), 16)) for m in
        (re.search(r"\s\.text\s+PROGBITS\s+([0-9a-f]+)\s+[0-9a-f]+\s+([0-9a-f]+)", l)
         for l in open(sec)) if m][0]
lo, hi = text[0], text[0] + text[1]
# the DWARF line table: each row's bytes up to the next row of its sequence, counted in the file
# the row's source line is written in (so an inlined fixed.h helper counts as fixed.h)
per = collections.Counter()
rows = []
for l in open(lines):
    f = l.split()
    if len(f) >= 3 and f[2].startswith("0x"):
        rows.append((f[0], f[1] == "-", int(f[2], 16)))
covered = 0
for (name, end, a), (_, _, b) in zip(rows, rows[1:]):
    if end or not (lo <= a < hi) or b < a:
        continue
    per[name] += min(b, hi) - a
    covered += min(b, hi) - a
# what the line table does not cover: constant tables and library code without line info
for l in open(nm):
    f = l.split()
    if len(f) >= 4 and len(f[1]) == 8 and f[2] in "rR":
        # constant tables carry no line information: named by their symbol
        src = f[4].rsplit(":", 1)[0].rsplit("/", 1)[-1] if len(f) >= 5 else f[3].split(".")[0]
        per[src + " (constant)"] += int(f[1], 16)
        covered += int(f[1], 16)
print(f"  by source file: code ({hi - lo} B of .text) from the DWARF line table, a header's inlined"
      " code counted in the header; constants from the symbols")
for name, n in per.most_common():
    print(f"  {n:7d} B  {name}")
print("  largest functions (nm -S):")
fun = []
for l in open(nm):
    f = l.split()
    if len(f) >= 4 and len(f[1]) == 8 and f[2] in "tT":
        src = f[4].rsplit(":", 1)[0].rsplit("/", 1)[-1] if len(f) >= 5 else "?"
        fun.append((int(f[1], 16), f[3], src))
for n, name, src in sorted(fun, reverse=True)[:20]:
    print(f"  {n:7d} B  {name} ({src})")
PY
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
