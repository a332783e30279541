"""Tracking cycles of two Cortex-M4F core images side by side: is a change more expensive?

    python tools/qemu/compare_tracking.py --before OLD.elf --now NEW.elf --plugin P --work DIR

Each world's 30 s run (seed 1, EKF + LRF + camera) is localized on both images twice, with the
first-scan map and with the stated survey as the given map, and the instructions of cycles 2..
(after priming and map building) are counted with the plugin of tools/qemu (count_insns.py).
Both images must read this tree's input format (tests/target/qemu_io.py). To measure against an
older commit, build its core with this tree's test image:

    git worktree add /tmp/before <commit>
    cp tests/target/qemu_core_main.c tests/target/qemu_io.py /tmp/before/tests/target/
    make -C /tmp/before target-images BUILD=/tmp/before/build

(before issue 13 the image has no loc.start_unknown: the option bit is refused there, which the
tracking runs never set). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "target"))
sys.path.insert(0, str(ROOT / "tools" / "qemu"))

import count_insns  # noqa: E402
import qemu_io  # noqa: E402

from lineloc.sim import SimConfig, simulate  # noqa: E402
from lineloc.sim.sil import stated_map_rows  # noqa: E402
from lineloc.sim.worlds import WORLDS  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--before", type=Path, required=True)
    ap.add_argument("--now", type=Path, required=True)
    ap.add_argument("--plugin", type=Path, required=True)
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    inp, out, cnt = a.work / "in.bin", a.work / "out.bin", a.work / "counts.txt"
    print("| world | map | median before | median now | max before | max now | median change |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for world in WORLDS:
        log = simulate(world, SimConfig(seed=a.seed, duration_s=30.0))
        for given in (False, True):
            qemu_io.write_input(inp, log, "lrf_camera",
                                map_rows=stated_map_rows(log) if given else None)
            fig = []
            for elf in (a.before, a.now):
                c = np.asarray(count_insns.plugin_counts(elf, a.plugin.resolve(), inp, out, cnt))
                c = c[2:]
                fig.append((int(np.median(c)), int(c.max())))
            (mb, xb), (mn, xn) = fig
            print(f"| {world} | {'given' if given else 'first scan'} | {mb:,} | {mn:,} | {xb:,} | "
                  f"{xn:,} | {100.0 * (mn - mb) / mb:+.1f} % |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
