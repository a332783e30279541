"""The fixed-point localizer against the double build on the demo runs (issue 16), through the
same host library (lineloc.localizer.Localizer(fixed=True) and liblineloc_f64).

For each seed, the demo's simulated room (paper_room, realistic sensors, the demo's parameters) is
run through both cores in the fused mode (LRF + camera) with the map from the first scan and with
the surveyed map, and in LRF-only mode with the first-scan map, the demo's configuration (de-skew
on) on both.
Per run it reports the pose difference (RMS and max over the run, mm and degrees), the share of
cycles whose discrete decisions are equal (flags, the number of segments, the (local, map) pairs,
every update's result), the first differing cycles, and the fixed core's saturations.

  python tools/fixed/compare_loc.py --seeds 1 2 3 4 5 --out docs/results/fixed-loc.md

Exit status 1 when a run is outside the issue's bounds (2 mm RMS, 0.05 deg RMS, 99.9 % of cycles
with the same decisions) or the fixed core saturated.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lineloc.core import load_core
from lineloc.demo import DEMO_PARAMS, survey_map
from lineloc.pipeline import RunResult, run_localizer
from lineloc.sim import SimConfig, simulate

BOUND_POS_RMS_MM = 2.0
BOUND_HEADING_RMS_DEG = 0.05
BOUND_SAME_SHARE = 0.999
RUNS = (("lrf_camera", "first_scan"), ("lrf_camera", "survey"), ("lrf", "first_scan"))


@dataclass
class Row:
    seed: int
    mode: str
    map_: str
    cycles: int
    pos_rms_mm: float
    pos_max_mm: float
    th_rms_deg: float
    th_max_deg: float
    same: int
    first_diff: list[int]
    lines_fused: tuple[int, int]
    saturations: int

    @property
    def ok(self) -> bool:
        return (self.pos_rms_mm <= BOUND_POS_RMS_MM and self.th_rms_deg <= BOUND_HEADING_RMS_DEG
                and self.same >= BOUND_SAME_SHARE * self.cycles and self.saturations == 0)


def _decisions(d: dict) -> tuple:
    pairs = tuple((int(p[0]), int(p[1])) for p in d["pairs"])
    upd = tuple((int(u[0]), int(u[1])) for u in d["updates"])
    return (int(d["flags"]), len(d["segments"]), pairs, upd, int(d["status"]))


def compare(a: RunResult, b: RunResult, seed: int, mode: str, map_: str) -> Row:
    ea, eb = a.estimate, b.estimate
    dxy = np.hypot(ea.x_m - eb.x_m, ea.y_m - eb.y_m) * 1e3
    dth = np.degrees(np.abs(np.angle(np.exp(1j * (ea.theta_rad - eb.theta_rad)))))
    da = [_decisions(d) for d in a.diagnostics]
    db = [_decisions(d) for d in b.diagnostics]
    diff = [k for k, (x, y) in enumerate(zip(da, db, strict=True)) if x != y]
    sat = int(b.counters.get("fx_saturations", 0))
    return Row(seed, mode, map_, len(da), float(np.sqrt(np.mean(dxy**2))), float(dxy.max()),
               float(np.sqrt(np.mean(dth**2))), float(dth.max()), len(da) - len(diff), diff[:5],
               (int(a.counters["lines_fused"]), int(b.counters["lines_fused"])), sat)


def run(seeds: list[int], duration_s: float) -> list[Row]:
    core = load_core(double=True)
    params = dict(DEMO_PARAMS)  # the demo's configuration, de-skew on
    rows = []
    for seed in seeds:
        log = simulate("paper_room", SimConfig(seed=seed, duration_s=duration_s))
        for mode, map_ in RUNS:
            given = survey_map(log, double=True) if map_ == "survey" else None
            ref = run_localizer(log, mode, params, core=core, given_map=given)
            fx = run_localizer(log, mode, params, core=core, given_map=given, fixed=True)
            rows.append(compare(ref, fx, seed, mode, map_))
            r = rows[-1]
            print(f"seed {seed} {mode:10s} {map_:10s}: pos {r.pos_rms_mm:.4f} mm RMS "
                  f"(max {r.pos_max_mm:.4f}), heading {r.th_rms_deg:.2e} deg RMS, same decisions "
                  f"{r.same}/{r.cycles}, first differences {r.first_diff}", flush=True)
    return rows


def markdown(rows: list[Row], cmd: str) -> str:
    out = ["# The fixed-point localizer against the double build (issue 16)", "",
           f"`{cmd}` (tools/fixed/compare_loc.py; docs/fixed-point.md). paper_room, realistic "
           "sensors, the demo's parameters (de-skew on) on both cores. Bounds: pose "
           f"<= {BOUND_POS_RMS_MM} mm and <= {BOUND_HEADING_RMS_DEG} deg RMS, the same decisions "
           f"in >= {BOUND_SAME_SHARE:.1%} of cycles, no saturation.", "",
           "| seed | mode | map | cycles | pos RMS / max (mm) | heading RMS / max (deg) | same "
           "decisions | lines fused (double / fixed) | first differing cycles | ok |",
           "|---:|---|---|---:|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.seed} | {r.mode} | {r.map_} | {r.cycles} | {r.pos_rms_mm:.4f} / "
                   f"{r.pos_max_mm:.4f} | {r.th_rms_deg:.2e} / {r.th_max_deg:.2e} | "
                   f"{r.same}/{r.cycles} ({r.same / r.cycles:.2%}) | {r.lines_fused[0]} / "
                   f"{r.lines_fused[1]} | {r.first_diff or '-'} | {'yes' if r.ok else 'NO'} |")
    return "\n".join(out) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--duration", type=float, default=70.0, help="seconds per run (the demo's 70)")
    ap.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    a = ap.parse_args()
    if not all(s >= 0 for s in a.seeds) or not (math.isfinite(a.duration) and a.duration > 0):
        ap.error("seeds must be >= 0 and the duration > 0")
    rows = run(a.seeds, a.duration)
    if a.out is not None:
        cmd = "python tools/fixed/compare_loc.py --seeds " + " ".join(map(str, a.seeds))
        a.out.write_text(markdown(rows, cmd))
        print(f"wrote {a.out}")
    bad = [r for r in rows if not r.ok]
    print(f"{len(rows) - len(bad)} of {len(rows)} runs inside the bounds")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
