#!/usr/bin/env python3
"""Run the Cortex-M3 matcher bench image (tools/fixed/bench_match_m3.c) under QEMU with the
instruction-counting plugin and write the executed instructions per call of the float and the
fixed-point matcher.

    python3 tools/fixed/m3_match_insns.py --elf E --plugin P --nm NM --out OUT.md [--cmd "make ..."]

Markers per cycle k: 4k lloc_match_run, 4k + 1 lloc_match_fx_run (default configuration, with P),
4k + 2 and 4k + 3 the same with the Mahalanobis gate. Plain Python (no third-party package).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from m3_run import bench_parser, marker_counts, pct  # noqa: E402


def main() -> None:
    a = bench_parser(__doc__, "make fixed-m3-bench-match").parse_args()
    vals = marker_counts(a, "1: different pairs, 2: an error status")
    groups = vals[: len(vals) - len(vals) % 4]
    cols = [groups[i::4] for i in range(4)]
    n = len(cols[0])
    names = [
        "float, default configuration with P (`lloc_match_run`, soft float)",
        "fixed point, default configuration with P (`lloc_match_fx_run`)",
        "float, Mahalanobis gate with P",
        "fixed point, Mahalanobis gate with P",
    ]
    lines = [
        "# Matching on the Cortex-M3: executed instructions per call",
        "",
        f"Written by `{a.cmd}` (tools/fixed/bench_match_m3.c, tools/fixed/m3_match_insns.py;",
        f"docs/fixed-point-match.md): {n} cycles in a room of 8 m x 6 m with a doubled partition",
        "(7 map lines), 2-7 local segments a cycle (walls seen, 0-2 clutter), pose errors up to",
        "20 cm / 10 deg, in one image for `qemu-system-arm -M lm3s6965evb` (a Cortex-M3 without",
        "FPU) built like the STM32F103 image (`-Os`, `f1_caps.h`). Counted by",
        "tools/qemu/insn_count.c between markers around each call: executed instructions, not",
        "cycles. The image checks that both matchers returned the same pairs in every call.",
        "",
        "| matcher | median | p90 | max | min |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, v in zip(names, cols, strict=True):
        lines.append(f"| {name} | {pct(v, 0.5):,} | {pct(v, 0.9):,} | {max(v):,} | {min(v):,} |")
    for label, f, x in (("default", cols[0], cols[1]), ("Mahalanobis", cols[2], cols[3])):
        r = [b / c for b, c in zip(x, f, strict=True)]
        lines.append("")
        lines.append(f"Fixed / float per call, {label}: median {pct(r, 0.5):.2f}, "
                     f"p90 {pct(r, 0.9):.2f}, range {min(r):.2f} to {max(r):.2f}.")
    lines.append("")
    a.out.write_text("\n".join(lines))
    print("\n".join(lines[10:]))


if __name__ == "__main__":
    main()
