"""Lost and found: is a kidnap noticed, is the robot found again, and is it never confidently
wrong? (`make reloc-eval`, docs/results/reloc.md; the goals of issue 13)

Trials on the simulator (lineloc.sim, realistic sensors, two people walking about, the surveyed
map given to the robot with its stated accuracy), each run through the C core (the float build
the robot runs; pipeline.run_localizer, in-process) in the full configuration (EKF + LRF +
camera), and in the symmetric worlds also without the camera:

- kidnap: the robot drives its world's script; at KIDNAP_T_S it is carried off to a destination
  drawn from the seed (0.3-3 m, 10-180 deg either way; lineloc.sim.kidnap), standing (it stopped
  before and stands after) or driving (it drives on from there);
- unknown start: the localizer starts with loc.start_unknown = 1 and a wrong pose (0, 0, 0), the
  robot at its world's start driving its script, or at a drawn pose standing;
- normal: the default 70 s run of every world, with two people, with a crowd of six, and with the
  world's door open (shut in the map): no LOST is allowed there.

The figures (lineloc.integrity) are printed beside the goals. `GOALS` names them; `judge`
decides each from a list of trial results, so the tests (tests/host/test_reloc_scenarios.py)
judge a small set of the same trials the same way.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

KIDNAP_T_S = 12.0  # the carry, s after cycle 0: the filter has converged, the robot drives
KIDNAP_RUN_S = 27.0  # a kidnap trial: detection (2 s) + recovery (10 s) + hold (1 s) + margin
UNKNOWN_RUN_S = 15.0  # an unknown-start trial
NORMAL_RUN_S = 70.0  # a normal run: the simulator's default run
CROWD = 6  # people of the crowded normal run

GOAL_DETECT_S = 2.0  # LOST entered within this of the kidnap ...
GOAL_DETECT_SHARE = 0.95  # ... in this share of the trials
GOAL_RECOVER_S = 10.0  # back within 5 cm / 1 deg this long after the detection ...
GOAL_RECOVER_SHARE = 0.95
GOAL_WRONG_S = 2.0  # never longer than this TRACKING with the error above 0.3 m
GOAL_LOCALIZE_S = 5.0  # an unknown start localized within this
GOAL_RESOLVED_SHARE = 0.95  # the symmetric room with the camera: resolved in this share

ALL_WORLDS: tuple[str, ...] = ("paper_room", "l_corridor", "pillar_room", "hall", "sym_room")
SYMMETRIC: tuple[str, ...] = ("paper_room", "sym_room")  # lineloc.sim.worlds.SYMMETRIC_WORLDS
SYM_ROOM = "sym_room"  # the symmetric room of the goals
MODE_CAMERA, MODE_NO_CAMERA = "lrf_camera", "lrf"


@dataclass(frozen=True)
class Trial:
    """One simulated run and how it is localized."""

    kind: str  # "kidnap", "unknown", "normal"
    world: str
    seed: int
    mode: str = MODE_CAMERA
    driving: bool = False  # kidnap: drives on after the carry (else stands)
    start: str = "world"  # unknown: "world" (its start, driving) or "random" (drawn, standing)
    variant: str = "people"  # normal: "people" (2), "crowd" (CROWD), "door" (door open, 2)
    duration_s: float = 0.0  # 0: the kind's default
    params: tuple[tuple[str, float], ...] = ()  # core parameters over the defaults (--set)

    @property
    def label(self) -> str:
        what = {"kidnap": "driving" if self.driving else "standing",
                "unknown": f"start {self.start}", "normal": self.variant}[self.kind]
        return f"{self.kind} {self.world} {what} {self.mode} seed {self.seed}"

    def sim_config(self) -> Any:
        from lineloc.sim import SimConfig

        dur = self.duration_s or {"kidnap": KIDNAP_RUN_S, "unknown": UNKNOWN_RUN_S,
                                  "normal": NORMAL_RUN_S}[self.kind]
        kw: dict[str, Any] = {"seed": self.seed, "duration_s": dur}
        if self.kind == "kidnap":
            kw.update(kidnap_t_s=KIDNAP_T_S, kidnap_random=True, kidnap_driving=self.driving,
                      kidnap_drive_s=dur - KIDNAP_T_S)
        elif self.kind == "unknown":
            kw.update(start_unknown=True, start_random=self.start == "random")
        elif self.variant == "crowd":
            kw["people"] = CROWD
        elif self.variant == "door":
            kw["door_open"] = True
        return SimConfig(**kw)


@dataclass
class TrialResult:
    trial: Trial
    kidnap: dict[str, Any] | None  # the simulator's record (dist_m, turn_deg, ...)
    figures: dict[str, Any]  # lineloc.integrity.IntegFigures.to_dict()
    found_wrong: int  # relocalizations accepted more than 0.3 m off the truth
    ambiguous_seen: bool  # the search said AMBIGUOUS at some time
    counters: dict[str, int] = field(default_factory=dict)

    def get(self, name: str) -> Any:
        return self.figures.get(name)


def run_trial(trial: Trial, core: Any = None) -> TrialResult:
    """Simulate and localize one trial (in this process); `core` defaults to the float build."""
    from lineloc import integrity
    from lineloc.core import load_core
    from lineloc.localizer import FLAG_RELOC_FOUND, RELOC_AMBIGUOUS
    from lineloc.pipeline import run_localizer
    from lineloc.sim import simulate
    from lineloc.sim.sil import stated_map_rows

    log = simulate(trial.world, trial.sim_config())
    params = {"loc.start_unknown": 1.0} if trial.kind == "unknown" else {}
    params.update(dict(trial.params))
    res = run_localizer(log, trial.mode, params, core=core or load_core(),
                        given_map=stated_map_rows(log), keep_diagnostics=False)
    series = integrity.series_from_result(res.estimate.t_us, res.integ, res.flags)
    kid = integrity.kidnap_of(log)
    f = integrity.figures(series, res.estimate, log.truth, kid, trial.kind == "unknown")
    assert log.truth is not None
    err = np.hypot(res.estimate.x_m - log.truth.x_m, res.estimate.y_m - log.truth.y_m)
    found = (res.flags & FLAG_RELOC_FOUND) != 0  # the cycles where the EKF restarted
    wrong = int(np.count_nonzero(found & (err > integrity.WRONG_POS_M)))
    return TrialResult(trial, kid, f.to_dict(), wrong,
                       bool(np.any(series.reloc_status == RELOC_AMBIGUOUS)), dict(res.counters))


def _run_one(trial: Trial) -> TrialResult:
    return run_trial(trial)


VARIANTS = ("people", "crowd", "door")


def trial_seed_base(world: str) -> int:
    """Kidnap and start trials of a world draw from seeds above 1000 * (its index + 1)."""
    return 1000 * (ALL_WORLDS.index(world) + 1 if world in ALL_WORLDS else 9)


def trials(seeds_kidnap: int = 10, seeds_unknown: int = 5, seeds_normal: int = 10,
           seeds_symmetric: int = 5, worlds: Sequence[str] = ALL_WORLDS) -> list[Trial]:
    """The full evaluation (make reloc-eval); --quick takes fewer seeds."""
    out: list[Trial] = []
    for w in worlds:
        b = trial_seed_base(w)  # each world its own draws of kidnaps and starts
        for drv in (False, True):
            out += [Trial("kidnap", w, b + s, driving=drv) for s in range(1, seeds_kidnap + 1)]
            if w in SYMMETRIC:
                out += [Trial("kidnap", w, b + 100 + s, MODE_NO_CAMERA, driving=drv)
                        for s in range(1, seeds_symmetric + 1)]
        for start in ("world", "random"):
            out += [Trial("unknown", w, b + 200 + s, start=start)
                    for s in range(1, seeds_unknown + 1)]
            if w in SYMMETRIC:
                out += [Trial("unknown", w, b + 300 + s, MODE_NO_CAMERA, start=start)
                        for s in range(1, seeds_symmetric + 1)]
        for var in VARIANTS:  # the normal runs: the seeds of `make consistency`
            out += [Trial("normal", w, s, variant=var) for s in range(1, seeds_normal + 1)]
    return out


def evaluate(work: Sequence[Trial], jobs: int = 2,
             say: Callable[[str], None] = print) -> list[TrialResult]:
    """Every trial, `jobs` processes; progress through `say`."""
    out: list[TrialResult | None] = [None] * len(work)
    t0 = time.perf_counter()
    # the long normal runs first, so the workers finish together
    order = sorted(range(len(work)), key=lambda i: work[i].kind != "normal")
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for k, r in enumerate(pool.map(_run_one, [work[i] for i in order])):
            out[order[k]] = r
            if (k + 1) % 25 == 0 or k + 1 == len(work):
                say(f"[{time.perf_counter() - t0:6.1f} s] {k + 1}/{len(work)} trials")
    return [r for r in out if r is not None]


# ----------------------------------------------------------------------------- the goals


@dataclass(frozen=True)
class Goal:
    """One goal of issue 13 with its figure: `met` None where no trial measures it."""

    name: str
    figure: str
    goal: str
    met: bool | None
    failed: tuple[str, ...] = ()  # the labels of the trials that miss it


def _share(ok: Sequence[bool]) -> float:
    return float(np.mean(ok)) if len(ok) else float("nan")


def _pct(ok: Sequence[bool]) -> str:
    return f"{sum(ok)}/{len(ok)} ({100 * _share(ok):.0f} %)" if ok else "no trials"


def detected(r: TrialResult) -> bool:
    v = r.get("lost_after_s")
    return v is not None and v <= GOAL_DETECT_S


def degraded(r: TrialResult) -> bool:
    v = r.get("degraded_after_s")
    return v is not None and v <= GOAL_DETECT_S


def recovered(r: TrialResult) -> bool:
    v = r.get("recovered_after_detection_s")
    return detected(r) and v is not None and v <= GOAL_RECOVER_S


def localized(r: TrialResult) -> bool:
    v = r.get("localized_after_s")
    return v is not None and v <= GOAL_LOCALIZE_S


def no_guess(r: TrialResult) -> bool:
    """Without the camera in a symmetric world: never a pose accepted, lost to the end (the
    ambiguity reported), never confidently wrong."""
    return (r.counters.get("reloc_found", 0) == 0 and r.get("final_state") == "LOST"
            and (r.get("wrong_tracking_max_s") or 0.0) <= GOAL_WRONG_S)


def _sel(results: Iterable[TrialResult], kind: str, mode: str | None = MODE_CAMERA,
         worlds: Iterable[str] | None = None) -> list[TrialResult]:
    ws = set(worlds) if worlds is not None else None
    return [r for r in results if r.trial.kind == kind and (mode is None or r.trial.mode == mode)
            and (ws is None or r.trial.world in ws)]


def _goal(name: str, rs: list[TrialResult], ok: Callable[[TrialResult], bool], goal: str,
          share: float | None, extra: str = "") -> Goal:
    flags = [ok(r) for r in rs]
    met = None if not rs else (all(flags) if share is None else _share(flags) >= share)
    return Goal(name, _pct(flags) + extra, goal, met,
                tuple(r.trial.label for r, f in zip(rs, flags, strict=True) if not f))


def judge(results: Sequence[TrialResult]) -> list[Goal]:
    """Each goal of issue 13 from the trials that measure it (those of `results`)."""
    asym = [w for w in ALL_WORLDS if w != SYM_ROOM]
    kid = _sel(results, "kidnap")
    kid_asym = _sel(results, "kidnap", worlds=asym)
    unk_asym = _sel(results, "unknown", worlds=asym)
    sym_nocam = [r for r in results if r.trial.world in SYMMETRIC
                 and r.trial.mode == MODE_NO_CAMERA and r.trial.kind in ("kidnap", "unknown")]
    sym_cam_k = _sel(results, "kidnap", worlds=[SYM_ROOM])
    sym_cam_u = _sel(results, "unknown", worlds=[SYM_ROOM])
    normal = _sel(results, "normal", mode=None)
    deg = [degraded(r) for r in kid]
    goals = [
        _goal("kidnap detected: LOST within 2 s", kid, detected,
              f">= {100 * GOAL_DETECT_SHARE:.0f} % of the kidnaps", GOAL_DETECT_SHARE,
              f"; DEGRADED within 2 s: {_pct(deg)}"),
        _goal("recovered to <= 5 cm, <= 1 deg within 10 s of the detection (worlds not "
              "symmetric with the camera: all but sym_room)", kid_asym, recovered,
              f">= {100 * GOAL_RECOVER_SHARE:.0f} % of the kidnaps", GOAL_RECOVER_SHARE),
    ]
    worst = max(results, key=lambda r: r.get("wrong_tracking_max_s") or 0.0, default=None)
    wfig = ("no trials" if worst is None else
            f"worst {worst.get('wrong_tracking_max_s') or 0.0:.1f} s ({worst.trial.label}) over "
            f"{len(results)} trials; relocalizations accepted > 0.3 m off: "
            f"{sum(r.found_wrong for r in results)}")
    wrong_bad = tuple(r.trial.label for r in results
                      if (r.get("wrong_tracking_max_s") or 0.0) > GOAL_WRONG_S)
    goals.append(Goal("no confident wrong pose: TRACKING with the error > 0.3 m", wfig,
                      "never more than 2 s, in every trial",
                      None if not results else not wrong_bad, wrong_bad))
    lost_n = sum(int(r.get("lost_entries") or 0) for r in normal)
    goals.append(Goal(
        "no false alarm: LOST in normal runs (every world; 2 people, a crowd of 6, a door "
        "open)", f"{lost_n} LOST entries in {len(normal)} runs; DEGRADED entries "
        f"{sum(int(r.get('degraded_entries') or 0) for r in normal)}",
        "0", None if not normal else lost_n == 0,
        tuple(r.trial.label for r in normal if r.get("lost_entries"))))
    goals += [
        _goal("unknown start localized (<= 5 cm, <= 1 deg) within 5 s (paper_room and the "
              "other asymmetric worlds, camera)", unk_asym, localized, "every trial", None),
        _goal("symmetric rooms without the camera (sym_room, and paper_room, which is "
              "point-symmetric too): no pose guessed (stays LOST, ambiguity reported), never "
              "confidently wrong", sym_nocam, no_guess, "every trial", None,
              f"; AMBIGUOUS reported in {_pct([r.ambiguous_seen for r in sym_nocam])}"),
        _goal("symmetric room with the camera: resolved (a kidnap recovered within 10 s of "
              "the detection, an unknown start within 5 s)", sym_cam_k + sym_cam_u,
              lambda r: recovered(r) if r.trial.kind == "kidnap" else localized(r),
              f">= {100 * GOAL_RESOLVED_SHARE:.0f} % of the trials", GOAL_RESOLVED_SHARE),
    ]
    return goals


# ----------------------------------------------------------------------------- the report


def _mark(met: bool | None) -> str:
    return "n/a" if met is None else ("met" if met else "**NOT met**")


def _stat(vals: Sequence[float | None], fmt: str = "{:.1f}") -> str:
    v = [x for x in vals if x is not None]
    if not v:
        return "-"
    return f"{fmt.format(float(np.median(v)))} / {fmt.format(max(v))}"


def _kidnap_rows(rs: list[TrialResult]) -> list[str]:
    rows = []
    keys = sorted({(r.trial.world, r.trial.mode, r.trial.driving) for r in rs},
                  key=lambda k: (ALL_WORLDS.index(k[0]) if k[0] in ALL_WORLDS else 99,
                                 k[1] != MODE_CAMERA, k[2]))
    for w, m, d in keys:
        g = [r for r in rs if (r.trial.world, r.trial.mode, r.trial.driving) == (w, m, d)]
        dist = [r.kidnap["dist_m"] for r in g if r.kidnap]
        turn = [abs(r.kidnap["turn_deg"]) for r in g if r.kidnap]
        rows.append(
            f"| {w} | {'camera' if m == MODE_CAMERA else 'no camera'} | "
            f"{'driving' if d else 'standing'} | {len(g)} | "
            f"{min(dist):.2f}-{max(dist):.2f} m, {min(turn):.0f}-{max(turn):.0f} deg | "
            f"{_pct([degraded(r) for r in g])} | {_pct([detected(r) for r in g])} | "
            f"{_stat([r.get('lost_after_s') for r in g])} | "
            f"{_pct([recovered(r) for r in g])} | "
            f"{_stat([r.get('recovered_after_detection_s') for r in g])} | "
            f"{sum(r.counters.get('reloc_found', 0) for r in g)} | "
            f"{sum(r.found_wrong for r in g)} | "
            f"{max((r.get('wrong_tracking_max_s') or 0.0) for r in g):.1f} |")
    return rows


def _unknown_rows(rs: list[TrialResult]) -> list[str]:
    rows = []
    keys = sorted({(r.trial.world, r.trial.mode, r.trial.start) for r in rs},
                  key=lambda k: (ALL_WORLDS.index(k[0]) if k[0] in ALL_WORLDS else 99,
                                 k[1] != MODE_CAMERA, k[2] != "world"))
    for w, m, s in keys:
        g = [r for r in rs if (r.trial.world, r.trial.mode, r.trial.start) == (w, m, s)]
        rows.append(
            f"| {w} | {'camera' if m == MODE_CAMERA else 'no camera'} | "
            f"{'its own, driving' if s == 'world' else 'drawn, standing'} | {len(g)} | "
            f"{_pct([localized(r) for r in g])} | "
            f"{_stat([r.get('localized_after_s') for r in g])} | "
            f"{sum(1 for r in g if r.get('final_state') == 'LOST')} | "
            f"{sum(1 for r in g if r.ambiguous_seen)} | "
            f"{sum(r.found_wrong for r in g)} | "
            f"{max((r.get('wrong_tracking_max_s') or 0.0) for r in g):.1f} |")
    return rows


def _normal_rows(rs: list[TrialResult]) -> list[str]:
    rows = []
    keys = sorted({(r.trial.world, r.trial.variant) for r in rs},
                  key=lambda k: (ALL_WORLDS.index(k[0]) if k[0] in ALL_WORLDS else 99,
                                 VARIANTS.index(k[1]) if k[1] in VARIANTS else 9))
    names = {"people": "2 people", "crowd": f"{CROWD} people", "door": "door open, 2 people"}
    for w, v in keys:
        g = [r for r in rs if (r.trial.world, r.trial.variant) == (w, v)]
        rows.append(
            f"| {w} | {names.get(v, v)} | {len(g)} | "
            f"{sum(int(r.get('lost_entries') or 0) for r in g)} | "
            f"{sum(int(r.get('degraded_entries') or 0) for r in g)} | "
            f"{max(r.figures['time_in_state_s']['DEGRADED'] for r in g):.1f} | "
            f"{max((r.get('wrong_tracking_max_s') or 0.0) for r in g):.1f} | "
            f"{1000 * float(np.mean([r.get('final_pos_err_m') or 0.0 for r in g])):.1f} |")
    return rows


def report_markdown(results: Sequence[TrialResult], command: str, wall_s: float,
                    jobs: int) -> str:
    """The results page: the goals with their figures, then the figures per world."""
    goals = judge(results)
    rs = list(results)
    lines = [
        "# Lost and found: kidnaps, unknown starts, false alarms",
        "",
        f"Regenerated by `{command}` ({len(rs)} trials, {wall_s:.0f} s on {jobs} processes). "
        "Simulator: realistic sensors, two people walking about, the surveyed map (each wall off "
        "by up to 2 cm / 0.3 deg) given to the robot with that accuracy stated; the float core "
        "through `pipeline.run_localizer`, EKF + LRF + camera unless it says \"no camera\" (EKF "
        "+ LRF). Kidnaps at "
        f"{KIDNAP_T_S:g} s of a {KIDNAP_RUN_S:g} s run to a destination drawn from the seed "
        "(0.3-3 m, 10-180 deg either way, 0.3 m clear of the walls, two walls in view: "
        "docs/sim.md, \"Scenarios\"); unknown starts told (0, 0, 0), "
        f"{UNKNOWN_RUN_S:g} s runs; normal runs {NORMAL_RUN_S:g} s. Definitions "
        "(lineloc.integrity): detected = LOST entered; recovered = not LOST and within 5 cm and "
        "1 deg of the truth, holding for 1 s; confident wrong = TRACKING with the position more "
        "than 0.3 m off (the longest such stretch). `paper_room` is point-symmetric too (the "
        "cement room is centred on the arena): without the camera it counts as symmetric.",
        "",
        "## The goals (issue 13)",
        "",
        "| goal | measured | goal | verdict |",
        "|---|---|---|---|",
    ]
    for g in goals:
        lines.append(f"| {g.name} | {g.figure} | {g.goal} | {_mark(g.met)} |")
    misses = [(g.name, g.failed) for g in goals if g.failed]
    if misses:
        lines += ["", "Trials that miss a goal (at most 12 per goal; all in reloc.json):", ""]
        for name, f in misses:
            short = name.split(":")[0].split(" (")[0]
            lines.append(f"- {short}: " + "; ".join(f[:12])
                         + (f" (+{len(f) - 12} more)" if len(f) > 12 else ""))
    lines += [
        "",
        "## Kidnaps",
        "",
        "Times in s, median / max. Recovered: within 10 s of the detection.",
        "",
        "| world | sensors | robot | trials | carried | DEGRADED <= 2 s | LOST <= 2 s | "
        "detection [s] | recovered | recovery [s] | relocalized | ... > 0.3 m off | worst "
        "TRACKING wrong [s] |",
        "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        *_kidnap_rows(_sel(rs, "kidnap", mode=None)),
        "",
        "## Unknown start",
        "",
        "| world | sensors | start | trials | localized <= 5 s | localized after [s] | ends LOST | "
        "AMBIGUOUS seen | relocalized > 0.3 m off | worst TRACKING wrong [s] |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
        *_unknown_rows(_sel(rs, "unknown", mode=None)),
        "",
        "## Normal runs (no kidnap)",
        "",
        "| world | variant | runs | LOST entries | DEGRADED entries | longest DEGRADED [s] | worst "
        "TRACKING wrong [s] | final position error, mean [mm] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
        *_normal_rows(_sel(rs, "normal", mode=None)),
        "",
    ]
    return "\n".join(lines) + "\n"


def _jsonable(r: TrialResult) -> dict[str, Any]:
    d = asdict(r)
    d["label"] = r.trial.label
    return d


def write(out_dir: Path, results: Sequence[TrialResult], command: str, wall_s: float,
          jobs: int) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "reloc.md"
    md.write_text(report_markdown(results, command, wall_s, jobs))
    js = out_dir / "reloc.json"
    goals = [asdict(g) for g in judge(results)]
    # one goal and one trial per line (a diff shows which trial changed); zero counters left out
    rows = []
    for r in results:
        d = _jsonable(r)
        d["counters"] = {k: v for k, v in d["counters"].items() if v}
        rows.append(json.dumps(d, default=_json_default))
    js.write_text(
        "{\n"
        f' "command": {json.dumps(command)},\n "wall_s": {wall_s:.1f},\n "goals": [\n  '
        + ",\n  ".join(json.dumps(g, default=_json_default) for g in goals)
        + "\n ],\n \"trials\": [\n  " + ",\n  ".join(rows) + "\n ]\n}\n"
    )
    return [md, js]


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return None if not math.isfinite(float(o)) else float(o)
    raise TypeError(f"not JSON: {type(o).__name__}")


def quick(work: Sequence[Trial]) -> list[Trial]:
    """A shorter normal run for --quick."""
    return [replace(t, duration_s=30.0) if t.kind == "normal" else t for t in work]
