#!/usr/bin/env python3
"""Run the Cortex-M3 bench image (tools/fixed/bench_m3.c) under QEMU with the instruction-counting
plugin and write the executed instructions per scan of the float and the fixed-point extractor.

    python3 tools/fixed/m3_insns.py --elf E --plugin P --nm NM --out OUT.md [--cmd "make ..."]

Marker pair 2k is lloc_lines_extract (float, soft float on the M3), 2k + 1 lloc_lines_fx_extract,
on the same scan. Plain Python (no third-party package).
"""

from __future__ import annotations

from m3_run import bench_parser, marker_counts, pct


def main() -> None:
    a = bench_parser(__doc__, "make fixed-m3-bench").parse_args()
    pairs = marker_counts(a, "1: different segment counts, 2: an error status")
    flt, fxd = pairs[0::2], pairs[1::2]
    n = len(flt)
    ratio = [f / g for f, g in zip(fxd, flt, strict=True)]
    rows = [
        ("float (`lloc_lines_extract`, soft float)", flt),
        ("fixed point (`lloc_lines_fx_extract`)", fxd),
    ]
    lines = [
        "# Line extraction on the Cortex-M3: executed instructions per scan",
        "",
        f"Written by `{a.cmd}` (tools/fixed/bench_m3.c, tools/fixed/m3_insns.py;",
        f"docs/fixed-point.md): {n} scans of the MIT CSAIL log (every 20th) through both",
        "extractors, in one image for `qemu-system-arm -M lm3s6965evb` (a Cortex-M3 without FPU)",
        "built like the STM32F103 image (`-Os`, `f1_caps.h`: 361 beams, no direction table, the",
        "core's own sinf/cosf); default configuration. Counted by the QEMU plugin",
        "tools/qemu/insn_count.c between markers around each call: executed instructions, not",
        "cycles (loads, multiplies, divides and taken branches take more than one cycle on the M3,",
        "and QEMU does not model its timing). The image checks that both extractors found the same",
        "number of segments on every scan.",
        "",
        "| extractor | median | p90 | max | min |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, v in rows:
        lines.append(f"| {name} | {pct(v, 0.5):,} | {pct(v, 0.9):,} | {max(v):,} | {min(v):,} |")
    lines += [
        "",
        f"Fixed / float per scan: median {pct(ratio, 0.5):.2f}, p90 {pct(ratio, 0.9):.2f}, "
        f"range {min(ratio):.2f} to {max(ratio):.2f}.",
        "",
    ]
    a.out.write_text("\n".join(lines))
    print("\n".join(lines[10:]))


if __name__ == "__main__":
    main()
