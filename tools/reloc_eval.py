#!/usr/bin/env python3
"""`make reloc-eval`: kidnaps, unknown starts and false alarms on the simulator's worlds, each
figure beside its goal of issue 13 (host/lineloc/reloc_eval.py) -> docs/results/reloc.md, .json."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from lineloc.reloc_eval import ALL_WORLDS, evaluate, quick, trials, write


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true",
                    help="a few seeds and 30 s normal runs (about a tenth of the full run)")
    ap.add_argument("--seeds", type=int, default=10,
                    help="seeds of the kidnaps and of the normal runs (default 10)")
    ap.add_argument("--seeds-unknown", type=int, default=5, help="seeds per unknown start (5)")
    ap.add_argument("--seeds-symmetric", type=int, default=5,
                    help="seeds of the no-camera trials in the symmetric worlds (5)")
    ap.add_argument("--worlds", default=",".join(ALL_WORLDS), help="comma-separated (all)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a core parameter for every trial (an ablation: --set integ.free_space=0)")
    a = ap.parse_args()
    params: list[tuple[str, float]] = []
    for kv in a.set:
        key, sep, val = kv.partition("=")
        try:
            params.append((key.strip(), float(val)))
        except ValueError:
            sep = ""
        if not sep or not key.strip():
            ap.error(f"--set {kv!r}: want KEY=NUMBER (a parameter of `lineloc config list`)")
    worlds = [w for w in a.worlds.split(",") if w]
    bad = [w for w in worlds if w not in ALL_WORLDS]
    if bad:
        ap.error(f"--worlds: unknown {bad[0]!r} (of {', '.join(ALL_WORLDS)})")
    if a.quick:
        work = quick(trials(3, 2, 2, 2, worlds))
    else:
        work = trials(a.seeds, a.seeds_unknown, a.seeds, a.seeds_symmetric, worlds)
    if params:
        work = [dataclasses.replace(t, params=tuple(params)) for t in work]
    t0 = time.perf_counter()
    results = evaluate(work, a.jobs)
    wall = time.perf_counter() - t0
    default = (not a.quick and not params and a.seeds == 10 and a.seeds_unknown == 5
               and a.seeds_symmetric == 5 and worlds == list(ALL_WORLDS))
    cmd = "make reloc-eval" if default else "make reloc-eval RELOC_ARGS='" + " ".join(
        sys.argv[1:]) + "'" if sys.argv[1:] else "make reloc-eval"
    for p in write(a.out, results, cmd, wall, a.jobs):
        print(f"wrote {p}")
    print((a.out / "reloc.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
