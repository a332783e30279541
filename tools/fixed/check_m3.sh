#!/bin/sh
# make fixed-m3 (docs/fixed-point.md, "On the Cortex-M3"): fixed.c + lines_fx.c built for the
# Cortex-M3 reference no floating-point helper (__aeabi_f*, __aeabi_d*, the __aeabi_*2f/*2d
# conversions, libm), and what the extractor costs in flash: a link with --gc-sections from
# lloc_lines_fx_extract (and lloc_lines_fx_fit), libgcc's integer helpers and newlib-nano's
# memset/memcpy included; for the F103's flags also the deepest static call chain
# (tools/stack_depth.py) and the same two figures for the float extractor (lines.c with its
# soft-float helpers). Usage: check_m3.sh BUILD_FIXED_DIR "FLOAT_SRC..." SRC...
set -eu
dir=$1; shift
float_src=$1; shift
gcc=${FX_GCC:-arm-none-eabi-gcc}
nm=${FX_NM:-arm-none-eabi-nm}
size=${FX_SIZE:-arm-none-eabi-size}
fpre='^__aeabi_([fd]|[a-z0-9]*2[fd]$)|^(sqrt|sin|cos|tan|atan2?|floor|ceil|fabs|exp|log|pow)f?$'
rc=0
for v in m3-O2 m3-f1; do
    objs=""
    for s in "$@"; do objs="$objs $dir/$v/${s%.c}.o"; done
    case $v in
    m3-O2) echo "Cortex-M3, -mthumb -O2, default capacities (722 beams, split-and-merge in):" ;;
    m3-f1) echo "Cortex-M3, -mthumb -Os, the STM32F103's capacities (f1_caps.h: 361 beams, no split-and-merge):" ;;
    esac
    # shellcheck disable=SC2086
    $gcc -mcpu=cortex-m3 -mthumb -r -nostdlib -o "$dir/$v/fixed-all.o" $objs
    und=$($nm -u "$dir/$v/fixed-all.o" | awk '{print $NF}' | sort -u | tr '\n' ' ')
    echo "  undefined in the objects: $und"
    # shellcheck disable=SC2086
    $gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -nostartfiles --specs=nano.specs -Wl,--gc-sections \
        -Wl,--entry=lloc_lines_fx_extract -Wl,--undefined=lloc_lines_fx_fit -Wl,--no-warn-rwx-segments \
        -Wl,-Map="$dir/$v/fixed.map" $objs -lgcc -lc -o "$dir/$v/fixed.elf"
    fp=$($nm "$dir/$v/fixed.elf" | awk '{print $NF}' | grep -E "$fpre" || true)
    fpu=$(printf '%s\n' $und | grep -E "$fpre" || true)
    if [ -n "$fp$fpu" ]; then
        echo "  FLOATING POINT referenced: $fp $fpu" >&2
        rc=1
    else
        echo "  no floating-point helper or libm function in the objects or the linked extractor"
    fi
    # shellcheck disable=SC2086
    $size $objs | sed 's/^/  /'
    $size "$dir/$v/fixed.elf" | awk 'NR == 2 {printf "  linked from lloc_lines_fx_extract/_fit (--gc-sections, with libgcc and memset/memcpy): text %d B, data %d B, bss %d B\n", $1, $2, $3}'
    if [ "$v" = m3-f1 ]; then
        python3 tools/stack_depth.py "$dir/m3-f1" --root lloc_lines_fx_extract | head -1 | sed 's/^/  stack, /'
        fobjs=""
        for s in $float_src; do fobjs="$fobjs $dir/m3-f1-float/${s%.c}.o"; done
        # shellcheck disable=SC2086
        $gcc -mcpu=cortex-m3 -mthumb -mfloat-abi=soft -nostartfiles --specs=nano.specs -Wl,--gc-sections \
            -Wl,--entry=lloc_lines_extract -Wl,--undefined=lloc_lines_fit -Wl,--no-warn-rwx-segments \
            $fobjs -lm -lgcc -lc -o "$dir/m3-f1-float/float.elf"
        $size "$dir/m3-f1-float/float.elf" | awk 'NR == 2 {printf "  for comparison, the float extractor (lines.c, soft float), linked the same way: text %d B, data %d B\n", $1, $2}'
        python3 tools/stack_depth.py "$dir/m3-f1-float" --root lloc_lines_extract | head -1 | sed 's/^/  float extractor stack, /'
    fi
done
exit $rc
