#!/bin/bash
# tools/fixed/verify_unchanged.sh BUILD_DIR -- from the repository's root: the checks that a size or
# speed change of the fixed core left every result as it was (docs/fixed-point-localizer.md, "Size on
# the F103"): the C unit tests, make fixed-bitexact (the Cortex-M3 in QEMU against the host, bit for
# bit), tools/fixed/compare_loc.py leaving docs/results/fixed-loc.md byte-identical, and the flash of
# both F103 images. One line per check; exits non-zero at the first failure, "VERIFY OK" at the end.
# LINELOC_DATA_DIR (default ../shared/data) is where the CSAIL log is; VENV as the Makefile's.
set -u
B=${1:?usage: tools/fixed/verify_unchanged.sh BUILD_DIR}
V=${VENV:-$PWD/.venv}
export LINELOC_DATA_DIR=${LINELOC_DATA_DIR:-$PWD/../shared/data}
M="make VENV=$V BUILD=$B --no-print-directory"
log=$(mktemp -d)
fail() { echo "VERIFY FAIL: $*"; exit 1; }
$M -j2 unit lib fw-posix-fixed >"$log/build.log" 2>&1 || { tail -30 "$log/build.log"; fail build; }
$M test-c >"$log/c.log" 2>&1 || { grep -E "FAIL|failed|Error" "$log/c.log" | head -20; fail "C unit tests"; }
tail -1 "$log/c.log"
$M fixed-bitexact 2>&1 | tail -2 | grep -q " passed" || fail fixed-bitexact
echo "fixed-bitexact: ok"
LINELOC_LIB_DIR=$PWD/$B/lib PYTHONPATH=$PWD/host "$V/bin/python" tools/fixed/compare_loc.py \
    --out docs/results/fixed-loc.md >"$log/cl.log" 2>&1 || { tail -5 "$log/cl.log"; fail compare_loc; }
git diff --quiet -- docs/results/fixed-loc.md || fail "docs/results/fixed-loc.md changed (results moved)"
echo "compare_loc: docs/results/fixed-loc.md unchanged"
$M fw-stm32f1 F1_CORE=fixed 2>&1 | grep "flash "
$M fw-stm32f1 F1_CORE=float 2>&1 | grep "flash "
echo "VERIFY OK"
