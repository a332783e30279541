#!/usr/bin/env python3
"""Where the fixed-point extractor's instructions go on the Cortex-M3: run the bench image
(tools/fixed/bench_m3.c) under QEMU with the per-block plugin (tools/qemu/insn_prof.c), counting
only inside the marker pairs of lloc_lines_fx_extract, and write the instructions per function
(exclusive: a function's own instructions, not its callees') and its calls, per scan.

    python3 tools/fixed/m3_profile.py --elf E --plugin P --nm NM --out OUT.md [--top N]

Plain Python (no third-party package).
"""

from __future__ import annotations

import bisect
import collections
import subprocess
from pathlib import Path

from m3_run import bench_parser, run_marked


def symbols(nm: str, elf: Path) -> list[tuple[int, int, str]]:
    """(start, size, name) of the code symbols; a symbol without a size (libgcc's assembly
    routines) extends to the next one."""
    out = subprocess.run(
        [nm, "-S", "--defined-only", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    raw = []
    for line in out.splitlines():
        f = line.split()
        if len(f) == 4 and f[2] in "tTwW":
            raw.append((int(f[0], 16) & ~1, int(f[1], 16), f[3]))
        elif len(f) == 3 and f[1] in "tTwW" and not f[2].startswith("$"):
            raw.append((int(f[0], 16) & ~1, -1, f[2]))
    raw.sort()
    syms = []
    for k, (start, size, name) in enumerate(raw):
        if size < 0:
            size = (raw[k + 1][0] - start) if k + 1 < len(raw) else 1
        syms.append((start, size, name))
    return syms


def by_function(
    syms: list[tuple[int, int, str]], blocks: list[tuple[int, int, int]]
) -> tuple[collections.Counter[str], collections.Counter[str]]:
    """Each function's own instructions and calls from insn_prof.c's blocks (vaddr, instructions,
    executions): a block counts in the symbol it lies in (a function inlined into another counts
    there), a call is an execution of a symbol's first block."""
    starts = [s[0] for s in syms]
    insns: collections.Counter[str] = collections.Counter()
    calls: collections.Counter[str] = collections.Counter()
    for va, n_ins, execs in blocks:
        i = bisect.bisect_right(starts, va) - 1
        inside = i >= 0 and va < syms[i][0] + max(syms[i][1], 1)
        name = syms[i][2] if inside else "(outside any symbol)"
        insns[name] += n_ins
        if inside and va == syms[i][0]:
            calls[name] += execs
    return insns, calls


def main() -> None:
    ap = bench_parser(__doc__, "make fixed-m3-profile")
    ap.add_argument("--top", type=int, default=30)
    a = ap.parse_args()
    syms = symbols(a.nm, a.elf)
    text = run_marked(a, "odd=1", 1200, "")
    rows = [line.split() for line in text.splitlines() if line.strip()]
    insns, calls = by_function(syms, [(int(r[0], 16), int(r[1]), int(r[2])) for r in rows])
    total = sum(insns.values())
    n_scans = calls.get("lloc_lines_fx_extract", 0) or 1
    lines = [
        "# The fixed-point extractor on the Cortex-M3: instructions per function",
        "",
        f"Written by `{a.cmd}` (tools/fixed/m3_profile.py, tools/qemu/insn_prof.c;",
        "docs/fixed-point.md): the image of `make fixed-m3-bench`, counting only inside",
        f"`lloc_lines_fx_extract` (every function it calls), over its {n_scans} scans. *Own*",
        "instructions are a function's own, not its callees'; a function inlined into another is",
        "counted in that one.",
        "",
        f"Total: {total / n_scans:,.0f} instructions per scan (mean).",
        "",
        "| function | own instructions per scan | share | calls per scan | per call |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, c in insns.most_common(a.top):
        k = calls.get(name, 0)
        per = f"{c / k:,.0f}" if k else "—"
        share = f"{100 * c / total:.1f} %"
        lines.append(f"| `{name}` | {c / n_scans:,.0f} | {share} | {k / n_scans:,.1f} | {per} |")
    rest = total - sum(c for _, c in insns.most_common(a.top))
    others = max(len(insns) - a.top, 0)
    share = f"{100 * rest / total:.1f} %"
    lines += [f"| (the other {others} functions) | {rest / n_scans:,.0f} | {share} | | |", ""]
    a.out.write_text("\n".join(lines))
    print("\n".join(lines[7:]))


if __name__ == "__main__":
    main()
