#!/usr/bin/env python3
"""Run the Cortex-M3 EKF bench image (tools/fixed/bench_ekf_m3.c) under QEMU with the
instruction-counting plugin and write the executed instructions per call of the float and the
fixed-point EKF.

    python3 tools/fixed/m3_ekf_insns.py --elf E --plugin P --nm NM --out OUT.md [--cmd "make ..."]

The image's schedule (its BENCH_* constants): per step one prediction, BENCH_LINES map-line
updates, a heading every BENCH_HEADING_EVERY steps; each call float first, then fixed, each between
its own markers. Plain Python (no third-party package).
"""

from __future__ import annotations

import sys

from m3_run import bench_parser, marker_counts, pct

STEPS, LINES, HEADING_EVERY = 100, 10, 5


def main() -> None:
    a = bench_parser(__doc__, "make fixed-m3-ekf-bench").parse_args()
    calls = marker_counts(a, "1: the estimates or a decision differ, 2: an error status")
    kinds: dict[str, tuple[list[int], list[int]]] = {
        k: ([], []) for k in ("predict", "map line", "heading", "expected line (in each map line)")
    }
    cycle_f: list[int] = []
    cycle_x: list[int] = []
    i = 0
    for k in range(STEPS):
        sched = (
            ["predict"]
            + ["map line", "expected line (in each map line)"] * LINES
            + (["heading"] if k % HEADING_EVERY == 0 else [])
        )
        cf = cx = 0
        for kind in sched:
            f, x = calls[i], calls[i + 1]
            i += 2
            kinds[kind][0].append(f)
            kinds[kind][1].append(x)
            if not kind.startswith("expected"):
                cf += f
                cx += x
        cycle_f.append(cf)
        cycle_x.append(cx)
    if i != len(calls):
        sys.exit(f"error: {len(calls)} counts, the schedule has {i}")
    lines = [
        "# The EKF on the Cortex-M3: executed instructions per call",
        "",
        f"Written by `{a.cmd}` (tools/fixed/bench_ekf_m3.c, tools/fixed/m3_ekf_insns.py;",
        "docs/fixed-point-ekf.md): a drive around a 6 m x 4 m room with a pillar, 100 steps of one",
        "prediction, 10 map-line updates (map error as consider states, 10 slots in use) and a "
        "camera",
        "heading every 5th step, through the float EKF (soft float) and the fixed-point EKF on "
        "the same",
        "inputs, in one image for `qemu-system-arm -M lm3s6965evb` (a Cortex-M3 without FPU) "
        "built like",
        "the STM32F103 image (`-Os`, `f1_caps.h`). Counted by tools/qemu/insn_count.c between "
        "markers",
        "around each call: instructions, not cycles. The image checks that both took the same "
        "decisions",
        "and end within 1 mm / 0.01 deg of each other.",
        "",
        "| call | float median | float max | fixed median | fixed max | fixed / float (median) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for kind, (f, x) in kinds.items():
        lines.append(
            f"| {kind} | {pct(f, 0.5):,} | {max(f):,} | {pct(x, 0.5):,} | {max(x):,} | "
            f"{pct(x, 0.5) / pct(f, 0.5):.2f} |"
        )
    lines.append(
        f"| one step (predict + 10 lines + heading/5) | {pct(cycle_f, 0.5):,} | {max(cycle_f):,} | "
        f"{pct(cycle_x, 0.5):,} | {max(cycle_x):,} | {pct(cycle_x, 0.5) / pct(cycle_f, 0.5):.2f} |"
    )
    lines.append("")
    a.out.write_text("\n".join(lines))
    print("\n".join(lines[11:]))


if __name__ == "__main__":
    main()
