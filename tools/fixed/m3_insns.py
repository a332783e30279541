#!/usr/bin/env python3
"""Run the Cortex-M3 bench image (tools/fixed/bench_m3.c) under QEMU with the instruction-counting
plugin and write the executed instructions per scan of the float and the fixed-point extractor.

    python3 tools/fixed/m3_insns.py --elf E --plugin P --nm NM --out OUT.md [--cmd "make ..."]

Marker pair 2k is lloc_lines_extract (float, soft float on the M3), 2k + 1 lloc_lines_fx_extract,
on the same scan. Plain Python (no third-party package).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from m3_run import addr, pct, run_bench


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--plugin", type=Path, required=True)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cmd", default="make fixed-m3-bench")
    a = ap.parse_args()
    begin = addr(a.nm, a.elf, "lloc_qemu_mark_begin")
    end = addr(a.nm, a.elf, "lloc_qemu_mark_end")
    with tempfile.TemporaryDirectory() as tmp:
        counts = Path(tmp) / "counts.txt"
        res = run_bench(a.elf, f"{a.plugin},begin={begin},end={end},out={counts}", 600)
        if res.returncode != 0:
            sys.exit(
                f"error: the image exited with {res.returncode} (1: different segment counts, "
                f"2: an error status): {res.stderr.strip()}"
            )
        vals = [int(x) for x in counts.read_text().split() if x.isdigit()]
    # the last line is "total N": the digits before it are the pairs
    pairs = vals[:-1] if len(vals) % 2 == 1 else vals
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
