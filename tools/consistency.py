#!/usr/bin/env python3
"""`make consistency`: NEES, NIS and errors of the filter on the simulator's worlds with a surveyed
map, seeds 1..N, beside the goals of docs/ekf.md §9 (host/lineloc/consistency_eval.py)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lineloc.consistency_eval import evaluate, write
from lineloc.sim.worlds import WORLDS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10, help="seeds 1..N (default 10)")
    ap.add_argument("--worlds", default=",".join(WORLDS), help="comma-separated (default: all)")
    ap.add_argument("--duration", type=float, default=70.0, help="seconds per run (default 70)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter of the filter (not of the 'before' variant); repeatable")
    a = ap.parse_args()
    sets: dict[str, float] = {}
    for item in a.set:
        name, sep, value = item.partition("=")
        try:
            sets[name] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name:
            ap.error(f"--set expects NAME=NUMBER, got {item!r}")
    worlds = [w for w in a.worlds.split(",") if w]
    seeds = list(range(1, a.seeds + 1))
    figs = evaluate(worlds, seeds, a.duration, a.jobs, sets=sets)
    default = a.seeds == 10 and len(worlds) == len(WORLDS) and not sets
    cmd = "make consistency" if default else " ".join(sys.argv)
    for p in write(a.out, figs, worlds, seeds, cmd):
        print(f"wrote {p}")
    print((a.out / "consistency.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
