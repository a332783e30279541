#!/usr/bin/env bash
# Static analysis of the C firmware (docs/misra.md, "How to run"):
#   tools/lint_c.sh cppcheck     cppcheck on every build configuration (posix float, double, stm32f4, stm32f1)
#   tools/lint_c.sh clang-tidy   clang-tidy (.clang-tidy) on core, drivers, app and the posix port
#   tools/lint_c.sh misra        the MISRA C:2012 check of core + drivers + the posix slcan codec (tools/misra_report.py --check)
#   tools/lint_c.sh call-cycles  calls run one way: no cycle in the file-level call graph of any program
#                                (tools/lint/call_cycles.py via `make call-cycles`, which makes the objects)
#   tools/lint_c.sh all          the four
# Each fails (exit 1) on any finding that is not suppressed with its reason. BUILD (default build)
# holds the logs and caches under $BUILD/lint. Needs cppcheck and clang-tidy (make apt installs them).
set -uo pipefail
cd "$(dirname "$0")/.."
build=${BUILD:-build}
out="$build/lint"
mkdir -p "$out"
CPPCHECK=${CPPCHECK:-cppcheck}
CLANG_TIDY=${CLANG_TIDY:-clang-tidy}
JOBS=${LINT_JOBS:-2}

INC=(-Ifirmware/core/include -Ifirmware/drivers/include -Ifirmware/hal/include -Ifirmware/app/include)
POSIX_DEF=(-D_DEFAULT_SOURCE -D_XOPEN_SOURCE=700)
# the app on the fixed-point core (Makefile FW_FX_DEF)
FIXED_DEF=(-DLLOC_CFG_FIXED=1 -DLLOC_CFG_RELOC=0)
# the generated CAN code (cantools, firmware/can/lineloc.dbc) is checked by cppcheck but not held
# to clang-tidy's or MISRA's style: a fix there would be lost at the next generation
GEN_C=firmware/drivers/src/lineloc_can.c
GEN_H=firmware/drivers/include/lineloc/lineloc_can.h

core=(firmware/core/src/*.c)
drv=(firmware/drivers/src/*.c)
app=(firmware/app/src/*.c)
posix=(firmware/ports/posix/*.c)
shim=(host/csrc/*.c)
f4=(firmware/ports/stm32f4/*.c firmware/ports/cortexm/*.c)
f1=(firmware/ports/stm32f1/*.c firmware/ports/cortexm/*.c)

need() {
    command -v "$1" >/dev/null 2>&1 && return 0
    echo "lint_c: $1 not found (make apt installs it; Debian 12: apt-get install $2)" >&2
    exit 1
}

# --- cppcheck ----------------------------------------------------------------------------------
# One run per build configuration: the defines of the float/double builds and each part's caps
# (force-included as the port.mk files do) decide which code exists. -D__GNUC__: every compiler
# of the project is gcc or clang (LLOC_MUST_CHECK, __builtin_ctz). A run of cppcheck over all
# sources at once mixes the float and double configurations and reports false array overruns.
run_cppcheck() {
    need "$CPPCHECK" cppcheck
    local rc=0 name log
    local common=(-q --std=c11 --enable=warning,style,performance,portability --inline-suppr
                  --error-exitcode=1 --suppressions-list=tools/lint/cppcheck-suppressions.txt
                  -D__GNUC__ "${INC[@]}"
                  "--template={file}:{line}:{column}: {severity}: {message} [{id}]")
    cfg() {
        name=$1; shift
        log="$out/cppcheck-$name.log"
        echo "cppcheck: $name"
        if ! "$CPPCHECK" "${common[@]}" "$@" >"$log" 2>&1; then
            rc=1
            sed 's/^/  /' "$log"
        fi
    }
    cfg posix-float -Ifirmware/ports/posix "${POSIX_DEF[@]}" "${core[@]}" "${drv[@]}" "${app[@]}" "${posix[@]}" "${shim[@]}"
    cfg double -DLLOC_CFG_REAL_DOUBLE "${core[@]}" "${drv[@]}" "${shim[@]}"
    cfg stm32f4 --include=firmware/ports/stm32f4/f4_caps.h -Ifirmware/ports/stm32f4 -Ifirmware/ports/cortexm \
        "${core[@]}" "${drv[@]}" "${app[@]}" "${f4[@]}"
    cfg stm32f1 --include=firmware/ports/stm32f1/f1_caps.h -Ifirmware/ports/stm32f1 -Ifirmware/ports/cortexm \
        "${core[@]}" "${drv[@]}" "${app[@]}" "${f1[@]}"
    # the app on the fixed-point core (make fw-posix-fixed, F1_CORE=fixed): the app and ports only,
    # the core and drivers are the same code as above
    cfg posix-fixed -Ifirmware/ports/posix "${POSIX_DEF[@]}" "${FIXED_DEF[@]}" "${app[@]}" "${posix[@]}"
    cfg stm32f1-fixed --include=firmware/ports/stm32f1/f1_caps.h -Ifirmware/ports/stm32f1 -Ifirmware/ports/cortexm \
        -DLLOC_CFG_FIXED=1 "${app[@]}" "${f1[@]}"
    [ "$rc" = 0 ] && echo "cppcheck: clean"
    return "$rc"
}

# --- clang-tidy --------------------------------------------------------------------------------
# The flags after `--` are the Makefile's (WARN without -Werror, the includes, the port's defines
# or caps); files run $JOBS at a time. Findings are collected, made relative, de-duplicated (a
# header's finding comes once per file that includes it) and filtered by
# tools/lint/clang-tidy-suppressions.txt (entries "path check", each with its reason).
WARN=(-std=c11 -Wall -Wextra -Wpedantic -Wdouble-promotion -Wfloat-conversion -Wshadow -Wcast-qual
      -Wstrict-prototypes -Wmissing-prototypes -Wundef -Wvla)
tidy_group() {
    local name=$1; shift
    local files=() flags=() seen=0
    for a in "$@"; do
        if [ "$seen" = 0 ]; then
            if [ "$a" = -- ]; then seen=1; else files+=("$a"); fi
        else
            flags+=("$a")
        fi
    done
    printf '%s\n' "${files[@]}" | grep -vxF "$GEN_C" |
        xargs -P "$JOBS" -I{} "$CLANG_TIDY" --quiet {} -- "${WARN[@]}" "${flags[@]}" \
        >"$out/clang-tidy-$name.log" 2>"$out/clang-tidy-$name.err"
    echo "clang-tidy: $name (${#files[@]} files)"
}
run_clang_tidy() {
    need "$CLANG_TIDY" clang-tidy
    rm -f "$out"/clang-tidy-*.log "$out"/clang-tidy-*.err
    # the stm32 ports are cppcheck's (their register and vector-table layouts assume a 32-bit
    # target; clang-tidy on the host's 64-bit one reports them wrong); host/csrc is the host
    # tool's shim, not firmware
    tidy_group core-drivers-app "${core[@]}" "${drv[@]}" "${app[@]}" -- "${INC[@]}"
    tidy_group app-fixed "${app[@]}" -- "${INC[@]}" "${FIXED_DEF[@]}"
    tidy_group posix "${posix[@]}" -- "${INC[@]}" -Ifirmware/ports/posix "${POSIX_DEF[@]}"
    local here found
    here="$(pwd)/"
    found=$(cat "$out"/clang-tidy-*.log |
        grep -E '^[^ ]+:[0-9]+:[0-9]+: (warning|error): .*\[[^]]+\]$' |
        sed "s#^$here##" | sort -u | grep -v "^$GEN_H:" |
        awk 'NR == FNR { if ($0 !~ /^#/ && NF >= 2) sup[$1 " " $2] = 1; next }
             { split($0, p, ":"); file = p[1]
               m = $0; sub(/.*\[/, "", m); sub(/\]$/, "", m); n = split(m, ids, ",")
               for (i = 1; i <= n; i++) if ((file " " ids[i]) in sup) next
               print }' tools/lint/clang-tidy-suppressions.txt -)
    if [ -n "$found" ]; then
        printf '%s\n' "$found"
        echo "clang-tidy: $(printf '%s\n' "$found" | wc -l) finding(s) (logs: $out/clang-tidy-*.log)"
        return 1
    fi
    echo "clang-tidy: clean"
}

run_misra() {
    need "$CPPCHECK" cppcheck
    python3 tools/misra_report.py --check --build "$build"
}

# --- call cycles -------------------------------------------------------------------------------
# The graph comes from the objects of the real builds, so make brings them up to date first (after
# make test or make fw-posix there is nothing to do); only the checker's own lines are printed.
run_call_cycles() {
    "${MAKE:-make}" --no-print-directory -s -j"$JOBS" BUILD="$build" SAY=@true call-cycles
}

mode=${1:-all}
case "$mode" in
cppcheck) run_cppcheck ;;
clang-tidy) run_clang_tidy ;;
misra) run_misra ;;
call-cycles) run_call_cycles ;;
all)
    rc=0
    run_cppcheck || rc=1
    run_clang_tidy || rc=1
    run_misra || rc=1
    run_call_cycles || rc=1
    exit "$rc"
    ;;
*) echo "usage: tools/lint_c.sh cppcheck|clang-tidy|misra|call-cycles|all" >&2; exit 2 ;;
esac
