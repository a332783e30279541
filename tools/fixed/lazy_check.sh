#!/bin/sh
# tools/fixed/lazy_check.sh OUT_DIR CLF -- from the repository's root: the fixed extractor with the
# growth's refits put off (LLOC_CFG_FX_LINES_LAZY_REFIT 1, the default) against a refit after every
# inlier (0), by the fingerprint of tools/fixed/lines_fx_fingerprint.c (every output of every CSAIL
# scan under 12 configurations and 4 motions, 3,000 random scans, 20,000 point sets): the two lines
# must be equal (docs/fixed-point.md, "The growth's put-off refits"). Prints both; exit 1 when
# they differ. CC (default gcc), -O1 with UBSan.
set -eu
out=${1:?usage: tools/fixed/lazy_check.sh OUT_DIR CLF}
clf=${2:?usage: tools/fixed/lazy_check.sh OUT_DIR CLF}
cc=${CC:-gcc}
mkdir -p "$out"
src="tools/fixed/lines_fx_fingerprint.c tools/common/clf.c firmware/core/src/lines_fx.c firmware/core/src/lines.c
     firmware/core/src/fixed.c firmware/core/src/fixed_real.c firmware/core/src/types.c"
flags="-std=c11 -O1 -fsanitize=undefined -fno-sanitize-recover=all -Ifirmware/core/include -Ifirmware/drivers/include"
# shellcheck disable=SC2086  # the word lists above
$cc $flags -DLLOC_CFG_FX_LINES_LAZY_REFIT=1 $src -lm -o "$out/fp_lazy" &
# shellcheck disable=SC2086
$cc $flags -DLLOC_CFG_FX_LINES_LAZY_REFIT=0 $src -lm -o "$out/fp_every"
wait $!
"$out/fp_lazy" "$clf" >"$out/lazy.txt"
"$out/fp_every" "$clf" >"$out/every.txt"
echo "put off:     $(cat "$out/lazy.txt")"
echo "every refit: $(cat "$out/every.txt")"
if cmp -s "$out/lazy.txt" "$out/every.txt"; then
    echo "lazy-check: the same results"
else
    echo "lazy-check: the results differ" >&2
    exit 1
fi
