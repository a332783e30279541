"""The Markdown report of tools/bench/reloc_m4f/run.sh, from what its QEMU runs left in WORK.

    python3 report.py WORK --cmd CMD --qemu VERSION --gcc VERSION  > report.md

WORK/NAME.out holds the lines the image printed (bench.c says what they are) and WORK/NAME.counts
the plugin's instruction counts, one per marker pair, in the same order; NAME is bench (scores,
starts, steps, library calls) and part0..part3 (the building, one part of the step at a time).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

SCENES = {
    "lroom": "L room (10 walls), no camera",
    "rand": "the L room among 490 random walls (500 lines)",
    "bldg": "building, 504 walls at 0/90°, camera",
}
PARTS = ["verification", "generation", "pre-scores", "candidates' full scores"]
LIBM_CALLS = 1000


@dataclass
class Scene:
    score_units: int = 0
    score_insns: int = 0
    start_insns: int = 0
    # (units, instructions, status, generation still under way) of each step
    steps: list[tuple[int, int, int, int]] = field(default_factory=list)


def load(work: Path, name: str) -> tuple[list[list[str]], list[int]]:
    """The printed lines, split into words, and the counts."""
    lines = [ln.split() for ln in (work / f"{name}.out").read_text().splitlines() if ln.strip()]
    words = [ln.split() for ln in (work / f"{name}.counts").read_text().splitlines() if ln.strip()]
    return lines, [int(w[0]) for w in words if w[0] != "total"]


def paired(work: Path, name: str) -> tuple[list[tuple[list[str], int]], list[list[str]]]:
    """(each measured line with its count; the '#' lines, which have none)."""
    lines, counts = load(work, name)
    measured = [ln for ln in lines if ln[0] != "#"]
    if len(measured) != len(counts):
        sys.exit(f"error: {name}: {len(measured)} measured lines but {len(counts)} counts")
    return list(zip(measured, counts, strict=True)), [ln for ln in lines if ln[0] == "#"]


def per_unit(insns: int, units: int) -> str:
    return f"{insns / units:.1f}" if units else "-"


def header(a: argparse.Namespace, budget: int) -> list[str]:
    return [
        "# Global localization on the Cortex-M4F: instruction counts",
        "",
        f"Written by `{a.cmd}` (tools/bench/reloc_m4f/run.sh), {a.source}.",
        f"{a.qemu}, `-M netduinoplus2`, counting plugin tools/qemu/insn_count.c.",
        f"{a.gcc}, `-O2 -ffp-contract=off`, hard float, newlib-nano.",
        "The scenes are tests/unit/test_reloc.c's (its simulator, through gen_scenes.c); the maps",
        f"hold up to 512 lines; the configuration is the default, `reloc.budget_ops` = {budget}.",
        "",
        "**These are instruction counts, not clock cycles**: every executed instruction counts",
        "one. On the chip, flash wait states, load and FPU latencies and divisions add cycles.",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("work", type=Path)
    ap.add_argument("--cmd", required=True)
    ap.add_argument("--qemu", required=True)
    ap.add_argument("--gcc", required=True)
    ap.add_argument("--source", required=True, help="which reloc.c was measured")
    a = ap.parse_args()

    rows, info = paired(a.work, "bench")
    budget = next(int(ln[2]) for ln in info if ln[1] == "budget_ops")
    libm: dict[str, int] = {}
    scenes: dict[str, Scene] = {}
    for ln, count in rows:
        kind = ln[0]
        if kind == "libm":
            libm[ln[1]] = count
            continue
        s = scenes.setdefault(ln[1], Scene())
        if kind == "score":
            s.score_units, s.score_insns = int(ln[2]), count
        elif kind == "start":
            s.start_insns = count
        elif kind == "step":
            s.steps.append((int(ln[3]), count, int(ln[4]), int(ln[5])))

    out = header(a, budget)
    out += ["", "## A static robot at the true pose, from lloc_reloc_start until FOUND", "",
            "| scene | steps | units | instructions | per unit | largest step "
            "| generation steps | lloc_reloc_start |",
            "|---|---:|---:|---:|---:|---:|---:|---:|"]
    ratios = []
    for key, s in scenes.items():
        units = sum(st[0] for st in s.steps)
        insns = sum(st[1] for st in s.steps)
        big = max(s.steps, key=lambda st: st[1])
        gen = next(k + 1 for k, st in enumerate(s.steps) if not st[3])  # as test_reloc.c counts
        ratios.append(insns / units)
        out.append(f"| {SCENES.get(key, key)} | {len(s.steps)} | {units:,} | {insns:,} "
                   f"| {per_unit(insns, units)} | {big[1]:,} ({big[0]:,} units) | {gen} "
                   f"| {s.start_insns:,} |")

    out += ["", "One `lloc_reloc_score` at the true pose:", "",
            "| scene | units | instructions | per unit |", "|---|---:|---:|---:|"]
    for key, s in scenes.items():
        ratios.append(s.score_insns / s.score_units)
        out.append(f"| {SCENES.get(key, key)} | {s.score_units:,} | {s.score_insns:,} "
                   f"| {per_unit(s.score_insns, s.score_units)} |")

    # the building by part: a count per call of the part (the steps themselves unmarked); the
    # generation's count includes its pre-scores and full scores
    parts = []
    for p in range(len(PARTS)):
        lines, counts = load(a.work, f"part{p}")
        units = {int(ln[2]): int(ln[3]) for ln in lines if ln[:2] == ["#", "part"]}
        parts.append((units[p], sum(counts)))
    walk = (parts[1][0] - parts[2][0] - parts[3][0], parts[1][1] - parts[2][1] - parts[3][1])
    out += ["", f"The building's {len(scenes['bldg'].steps)} steps by part:", "",
            "| part | units | instructions | per unit |", "|---|---:|---:|---:|"]
    by_part = [(PARTS[0], parts[0]), ("generation: the tree walk", walk),
               (f"generation: {PARTS[2]}", parts[2]), (f"generation: {PARTS[3]}", parts[3]),
               ("generation, all", parts[1])]
    for name, (u, c) in by_part:
        ratios.append(c / u)
        out.append(f"| {name} | {u:,} | {c:,} | {per_unit(c, u)} |")

    loop = libm.pop("loop")
    out += ["", f"Library calls: {LIBM_CALLS} calls each, minus the loop "
            f"({loop / LIBM_CALLS:.0f} instructions a call):", "",
            "| call | instructions |", "|---|---:|"]
    out += [f"| `{name}` | {(count - loop) / LIBM_CALLS:.0f} |" for name, count in libm.items()]
    out += ["", f"A unit costs {min(ratios):.1f} to {max(ratios):.1f} instructions "
            "in the rows above."]
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
