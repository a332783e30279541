#!/usr/bin/env bash
# Run the test programs and print one closing line "N passed, N failed[, N skipped]".
#   tools/run_tests.sh all|c|py|lint|fuzz [cmocka binaries...]
# cmocka binaries run with TAP output; each "ok"/"not ok" line counts. A binary that exits
# non-zero without reporting a failure (a sanitizer abort, a crash) counts as one more failure.
# pytest results come from its JUnit XML; ruff, mypy and the C static analysis (cppcheck,
# clang-tidy, misra, call-cycles: tools/lint_c.sh) count as one check each; each libFuzzer harness
# ($BUILD/fuzz/bin, tools/fuzz/run.sh test: its regression inputs, then FUZZ_TEST_SECONDS of
# fuzzing) counts as one check.
set -uo pipefail

mode=${1:-all}; shift || true
build=${BUILD:-build}
venv=${VENV:-.venv}
py="$venv/bin/python"
logdir="$build/test-logs"
mkdir -p "$logdir"

passed=0; failed=0; skipped=0
failures=()

run_cmocka() {
    local bin=$1 name log rc ok notok skip
    name=$(basename "$bin")
    log="$logdir/$name.log"
    CMOCKA_MESSAGE_OUTPUT=TAP ASAN_OPTIONS=halt_on_error=1:detect_leaks=1 \
        UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 "$bin" >"$log" 2>&1
    rc=$?
    ok=$(grep -cE '^ok [0-9]+' "$log")
    skip=$(grep -cE '^ok [0-9]+ .*# SKIP' "$log")
    notok=$(grep -cE '^not ok [0-9]+' "$log")
    ok=$((ok - skip))
    if [ "$rc" != 0 ] && [ "$notok" = 0 ]; then
        notok=1
        failures+=("$name (exit $rc, crashed; see $log)")
    elif [ "$notok" != 0 ]; then
        failures+=("$name ($notok failed; see $log)")
    fi
    printf '  %-32s %3d passed %3d failed %3d skipped\n' "$name" "$ok" "$notok" "$skip"
    passed=$((passed + ok)); failed=$((failed + notok)); skipped=$((skipped + skip))
}

run_pytest() {
    local xml="$logdir/pytest.xml" rc counts dirs=()
    for d in tests/host tests/system tests/target; do [ -d "$d" ] && dirs+=("$d"); done
    rm -f "$xml"
    LINELOC_LIB_DIR="$(cd "$build/lib" 2>/dev/null && pwd)" \
        LINELOC_FW="${LINELOC_FW:-$(pwd)/$build/fw/posix-asan/lineloc-fw}" \
        LINELOC_FW_FIXED="${LINELOC_FW_FIXED:-$(pwd)/$build/fw/posix-fixed/lineloc-fw}" "$py" -m pytest -q -rs \
        --junitxml="$xml" "${dirs[@]}" 2>&1 | tee "$logdir/pytest.log" | tail -n 25
    rc=${PIPESTATUS[0]}
    if [ -f "$xml" ]; then
        counts=$("$py" - "$xml" <<'PYEOF'
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
suites = [root] if root.tag == "testsuite" else list(root.iter("testsuite"))
t = sum(int(s.get("tests", 0)) for s in suites)
f = sum(int(s.get("failures", 0)) + int(s.get("errors", 0)) for s in suites)
s = sum(int(s.get("skipped", 0)) for s in suites)
print(t - f - s, f, s)
PYEOF
)
        read -r p f s <<<"$counts"
    else
        p=0; f=0; s=0
    fi
    # exit 5 = no tests collected; anything else non-zero without a counted failure is a failure
    if [ "$rc" != 0 ] && [ "$rc" != 5 ] && [ "$f" = 0 ]; then f=1; fi
    [ "$f" != 0 ] && failures+=("pytest ($f failed; see $logdir/pytest.log)")
    passed=$((passed + p)); failed=$((failed + f)); skipped=$((skipped + s))
}

run_check() {
    local name=$1; shift
    if "$@" >"$logdir/$name.log" 2>&1; then
        passed=$((passed + 1)); printf '  %-32s ok\n' "$name"
    else
        failed=$((failed + 1)); failures+=("$name (see $logdir/$name.log)")
        printf '  %-32s FAILED\n' "$name"; tail -n 20 "$logdir/$name.log"
    fi
}

if [ "$mode" = all ] || [ "$mode" = c ]; then
    echo "== C unit tests (cmocka, ASan+UBSan)"
    for b in "$@"; do run_cmocka "$b"; done
fi
if [ "$mode" = all ] || [ "$mode" = py ]; then
    echo "== Python tests (pytest)"
    run_pytest
fi
if [ "$mode" = all ] || [ "$mode" = fuzz ]; then
    echo "== fuzz harnesses (libFuzzer + ASan/UBSan, ${FUZZ_TEST_SECONDS:-5} s each; docs/fuzzing.md)"
    fuzz_bins=("$build"/fuzz/bin/fuzz_*)
    if [ ! -x "${fuzz_bins[0]}" ]; then
        failed=$((failed + 1)); failures+=("fuzz (no harness built in $build/fuzz/bin: make fuzz-build)")
    else
        for b in "${fuzz_bins[@]}"; do
            run_check "${b##*/}" tools/fuzz/run.sh test "${b##*/fuzz_}"
        done
    fi
fi
if [ "$mode" = all ]; then
    # docs/reliability.md "Soak": a short soak (make soak runs 1e6 cycles) and one SIL run under valgrind
    echo "== soak (short) and valgrind"
    [ -x "$build/soak/soak" ] || { failed=$((failed + 1)); failures+=("soak (not built: $build/soak/soak)"); }
    run_check soak-100k "$build/soak/soak" --cycles 100000 --seed 1
    run_check valgrind-sil env PYTHONPATH="$(pwd)/host" "$py" tools/soak/valgrind_sil.py \
        --fw "$build/fw/posix/lineloc-fw" --out "$build/soak/valgrind"
fi
if [ "$mode" = all ] || [ "$mode" = lint ]; then
    echo "== lint"
    run_check ruff "$venv/bin/ruff" check host tests
    run_check mypy "$venv/bin/mypy" host/lineloc
    run_check cppcheck env BUILD="$build" tools/lint_c.sh cppcheck
    run_check clang-tidy env BUILD="$build" tools/lint_c.sh clang-tidy
    run_check misra env BUILD="$build" tools/lint_c.sh misra
    run_check call-cycles env BUILD="$build" tools/lint_c.sh call-cycles
fi

if [ ${#failures[@]} -gt 0 ]; then
    echo "== failures"
    for f in "${failures[@]}"; do echo "  $f"; done
fi
if [ "$skipped" != 0 ]; then
    echo "$passed passed, $failed failed, $skipped skipped"
else
    echo "$passed passed, $failed failed"
fi
[ "$failed" = 0 ]
