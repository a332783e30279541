"""Is the filter honest on runs it has not been tuned on? (`make consistency`, docs/results/)

Every world of the simulator, seeds 1..N, realistic sensors (LMS systematic range error, two
interlaced sweeps, mixed pixels, people walking about) and the map the robot is given: a survey of
the walls, each off by up to 2 cm / 0.3 deg, with that accuracy stated (the simulator's
meta["map_survey"], the same figure `lineloc replay --given-map` takes by default). Each run goes
through the C core (the float build the robot runs) in the full configuration (EKF + LRF +
camera), once with the defaults and once with the map error as fresh noise and the paper's
odometry noise (what the filter did before the consider states), and the figures are printed
beside the goals of docs/ekf.md §9.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# The goals (docs/ekf.md §9): position RMSE per world, heading RMSE, NEES mean and the line NIS.
GOAL_POS_RMSE_M = {"paper_room": 0.012}
GOAL_POS_RMSE_OTHER_M = 0.015
GOAL_HEADING_RMSE_DEG = 0.2
GOAL_NEES = (1.5, 4.5)

# The filter as it was before (map error as fresh noise, the paper's odometry noise).
BEFORE = {"ekf.map_model": 0.0, "ekf.odo_model": 0.0}


@dataclass(frozen=True)
class RunFigures:
    world: str
    seed: int
    variant: str  # "now" or "before"
    pos_rmse_m: float
    heading_rmse_deg: float
    nees_mean: float
    line_nis_mean: float
    lines_fused: int
    line_reject_rate: float
    heading_nis_mean: float
    scans_without_pair_rate: float
    map_lines: int
    sigma_perp_m: float
    sigma_angle_deg: float


@dataclass
class WorldFigures:
    world: str
    variant: str
    runs: list[RunFigures] = field(default_factory=list)

    def mean(self, name: str) -> float:
        return float(np.mean([getattr(r, name) for r in self.runs]))

    def line_nis_pooled(self) -> tuple[float, int]:
        """The mean NIS over every fused line update of every seed, and their number."""
        n = sum(r.lines_fused for r in self.runs)
        s = sum(r.line_nis_mean * r.lines_fused for r in self.runs)
        return (s / n if n else float("nan"), n)


def _one(job: tuple[str, int, str, float, tuple[tuple[str, float], ...]]) -> RunFigures:
    """One run (in a worker process); `sets` apply to the "now" variant."""
    from lineloc.cli.common import MapAccuracy
    from lineloc.core import load_core
    from lineloc.match import Matcher
    from lineloc.metrics import consistency, errors
    from lineloc.pipeline import run_localizer
    from lineloc.sim import SimConfig, simulate

    world, seed, variant, duration_s, sets = job
    log = simulate(world, SimConfig(seed=seed, duration_s=duration_s))
    ms = log.meta["map_survey"]
    acc = MapAccuracy("survey", float(ms["sigma_perp_m"]), float(ms["sigma_angle_rad"]))
    mt = Matcher()
    assert log.map_segments is not None and log.truth is not None
    given = np.array(
        [mt.survey_segment(w[:2], w[2:], acc.perp_m, acc.angle_rad) for w in log.map_segments]
    )
    params = dict(BEFORE) if variant == "before" else dict(sets)
    res = run_localizer(log, "lrf_camera", params, core=load_core(), given_map=given)
    e = errors(res.estimate, log.truth).summary()
    c = consistency(res.diagnostics, res.estimate, log.truth)
    s = c.summary()
    return RunFigures(
        world=world,
        seed=seed,
        variant=variant,
        pos_rmse_m=e["pos_rmse_m"],
        heading_rmse_deg=float(np.rad2deg(e["heading_rmse_rad"])),
        nees_mean=c.nees_mean,
        line_nis_mean=c.line_nis_mean,
        lines_fused=c.lines_fused,
        line_reject_rate=s["line_reject_rate"],
        heading_nis_mean=c.heading_nis_mean,
        scans_without_pair_rate=s["scans_without_pair_rate"],
        map_lines=len(given),
        sigma_perp_m=acc.perp_m,
        sigma_angle_deg=float(np.rad2deg(acc.angle_rad)),
    )


def evaluate(
    worlds: Sequence[str],
    seeds: Sequence[int],
    duration_s: float = 70.0,
    jobs: int = 2,
    say: Callable[[str], None] = print,
    sets: dict[str, float] | None = None,
) -> dict[tuple[str, str], WorldFigures]:
    """Every (world, seed) in both variants; figures per (world, variant). `sets`: parameter
    overrides of the "now" variant (what a choice of default is measured with)."""
    st = tuple(sorted((sets or {}).items()))
    work = [(w, s, v, duration_s, st) for w in worlds for v in ("now", "before") for s in seeds]
    out: dict[tuple[str, str], WorldFigures] = {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for k, r in enumerate(pool.map(_one, work)):
            out.setdefault((r.world, r.variant), WorldFigures(r.world, r.variant)).runs.append(r)
            if (k + 1) % len(seeds) == 0:
                wf = out[(r.world, r.variant)]
                say(
                    f"[{time.perf_counter() - t0:5.1f} s] {r.world:12s} {r.variant:6s} "
                    f"position {1000 * wf.mean('pos_rmse_m'):5.1f} mm, heading "
                    f"{wf.mean('heading_rmse_deg'):.3f} deg, NEES {wf.mean('nees_mean'):6.2f}"
                )
    return out


def _mark(ok: bool) -> str:
    return "met" if ok else "**NOT met**"


def report_markdown(
    figs: dict[tuple[str, str], WorldFigures], worlds: Sequence[str], seeds: Sequence[int],
    command: str,
) -> str:
    """The results page: one table per variant, the goals beside the figures."""
    from lineloc.metrics import chi2_mean_band

    lines = [
        "# Honest uncertainty: the simulator with a surveyed map",
        "",
        f"Regenerated by `{command}` ({len(seeds)} seeds, {seeds[0]}..{seeds[-1]}, per world; "
        "float core; EKF + LRF + camera; the map each wall off by up to 2 cm / 0.3 deg with that "
        "accuracy stated as 1 sigma = bound / sqrt(3)). Goals: docs/ekf.md §9. NEES: mean over the "
        "cycles after the first ten, then over seeds (3 = consistent). Line NIS: mean over every "
        "fused line update of every seed, with the 95 % band of a mean of that many independent "
        "chi-square(2) samples.",
        "",
    ]
    for variant, title in (
        ("now", "The filter (defaults: map error and odometry systematics as consider states)"),
        ("before", "Before: map error as fresh noise, the paper's odometry noise "
         "(`--set ekf.map_model=0 --set ekf.odo_model=0`)"),
    ):
        lines += [
            f"## {title}",
            "",
            "| world | position RMSE [mm] (goal) | heading RMSE [deg] (goal <= 0.2) | NEES mean "
            "(goal 1.5..4.5) | NEES per seed min..max | line NIS mean (band) | lines rejected "
            "| scans without a pair |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for w in worlds:
            wf = figs[(w, variant)]
            goal_pos = GOAL_POS_RMSE_M.get(w, GOAL_POS_RMSE_OTHER_M)
            pos = wf.mean("pos_rmse_m")
            head = wf.mean("heading_rmse_deg")
            ne = wf.mean("nees_mean")
            per = [r.nees_mean for r in wf.runs]
            nis, n = wf.line_nis_pooled()
            lo, hi = chi2_mean_band(2, n)
            lines.append(
                f"| {w} | {1000 * pos:.1f} (<= {1000 * goal_pos:.0f}: {_mark(pos <= goal_pos)}) "
                f"| {head:.3f} ({_mark(head <= GOAL_HEADING_RMSE_DEG)}) "
                f"| {ne:.2f} ({_mark(GOAL_NEES[0] <= ne <= GOAL_NEES[1])}) "
                f"| {min(per):.2f}..{max(per):.2f} "
                f"| {nis:.2f} ([{lo:.2f}, {hi:.2f}]: {_mark(lo <= nis <= hi)}) "
                f"| {100 * wf.mean('line_reject_rate'):.1f} % "
                f"| {100 * wf.mean('scans_without_pair_rate'):.1f} % |"
            )
        lines.append("")
    return "\n".join(lines) + "\n"


def write(
    out_dir: Path, figs: dict[tuple[str, str], WorldFigures], worlds: Sequence[str],
    seeds: Sequence[int], command: str,
) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "consistency.md"
    md.write_text(report_markdown(figs, worlds, seeds, command))
    js = out_dir / "consistency.json"
    payload: dict[str, Any] = {
        "worlds": list(worlds),
        "seeds": list(seeds),
        "runs": [asdict(r) for wf in figs.values() for r in wf.runs],
    }
    js.write_text(json.dumps(payload, indent=1))
    return [md, js]
