"""Run a log through the C localizer, cycle by cycle, exactly as the firmware would see it.

The firmware runs one cycle per encoder sample (every Ts). In the cycle ending at t_k it uses the
newest scan whose telegram arrived in (t_{k-1}, t_k] and the newest camera heading received in
that window; older ones that arrived in the same window were superseded (the driver keeps only
the newest). `cycle_schedule` computes that assignment once; `run_localizer` feeds it to
`lineloc.localizer.Localizer`. The demo and `lineloc replay` both call this one function, so a
replay of a recorded log computes what the recording run computed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from lineloc.core import Core, CoreError
from lineloc.localizer import INTEG_FIELDS, HeadingIn, Localizer, ScanIn, integ_row
from lineloc.logs.model import Poses, RunLog

MODES: dict[str, int] = {"odom": 0, "lrf": 1, "lrf_camera": 2}
MODE_LABELS: dict[str, str] = {
    "odom": "odometry only",
    "lrf": "EKF + LRF",
    "lrf_camera": "EKF + LRF + camera",
}


@dataclass(frozen=True)
class Schedule:
    """Per cycle k: the index of the scan / heading used in it, or -1."""

    scan_idx: np.ndarray  # (N,) int64
    heading_idx: np.ndarray  # (N,) int64
    scans_superseded: int
    headings_superseded: int


def _newest_in_windows(cycle_t: np.ndarray, arrive: np.ndarray) -> tuple[np.ndarray, int]:
    """For each window (t_{k-1}, t_k] the index of the last arrival in it (arrivals sorted)."""
    n = cycle_t.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    if arrive.size == 0 or n == 0:
        return out, 0
    if np.any(np.diff(arrive) < 0):
        raise ValueError("arrival times are not sorted")
    # last arrival <= t_k is at searchsorted(right) - 1; it is in window k if it is > t_{k-1}.
    last = np.searchsorted(arrive, cycle_t, side="right") - 1
    prev_t = np.concatenate([[np.iinfo(np.int64).min], cycle_t[:-1]])
    ok = (last >= 0) & (arrive[np.clip(last, 0, None)] > prev_t)
    out[ok] = last[ok]
    # every arrival up to the last cycle falls in some window; all but the newest per window
    # were superseded (arrivals after the last cycle are never used and not counted here)
    arrived = int(np.searchsorted(arrive, cycle_t[-1], side="right"))
    return out, arrived - int(np.count_nonzero(ok))


def cycle_schedule(log: RunLog) -> Schedule:
    t = np.asarray(log.ticks.t_us, dtype=np.int64)
    if t.size and np.any(np.diff(t) <= 0):
        raise ValueError("cycle times (ticks.t_us) must increase")
    s_idx, s_sup = _newest_in_windows(t, np.asarray(log.scans.arrive_us, dtype=np.int64))
    h_idx, h_sup = _newest_in_windows(t, np.asarray(log.headings.arrive_us, dtype=np.int64))
    return Schedule(s_idx, h_idx, s_sup, h_sup)


def cycle_inputs(
    log: RunLog, sched: Schedule | None = None
) -> Iterator[tuple[int, ScanIn | None, int, HeadingIn | None]]:
    """Per cycle of `log`: (scan index, the ScanIn or None, heading index, the HeadingIn or None)
    as the schedule assigns them (indices -1 when none) — what every replay feeds to the core."""
    sc = sched if sched is not None else cycle_schedule(log)
    scans, heads = log.scans, log.headings
    for k in range(int(log.ticks.t_us.shape[0])):
        si = int(sc.scan_idx[k])
        hi = int(sc.heading_idx[k])
        scan_in = None
        if si >= 0:
            scan_in = ScanIn(
                int(scans.t_us[si]),
                scans.range_mm[si],
                scans.status[si],
                float(scans.start_angle_rad),
                float(scans.increment_rad),
            )
        head_in = None
        if hi >= 0:
            head_in = HeadingIn(
                int(heads.t_us[hi]), float(heads.rad[hi]), float(heads.var_rad2[hi])
            )
        yield si, scan_in, hi, head_in


def start_pose(log: RunLog) -> tuple[float, float, float]:
    """The known initial pose: meta['pose0'] (what the robot is told), else the first truth."""
    p0 = log.meta.get("pose0")
    if p0 is not None:
        return (float(p0[0]), float(p0[1]), float(p0[2]))
    if log.truth is not None and len(log.truth):
        tr = log.truth
        return (float(tr.x_m[0]), float(tr.y_m[0]), float(tr.theta_rad[0]))
    return (0.0, 0.0, 0.0)


@dataclass
class RunResult:
    mode: str
    params: dict[str, float]
    estimate: Poses
    diagnostics: list[dict[str, Any]]
    counters: dict[str, int]
    map_segments: np.ndarray
    statuses: np.ndarray  # (N,) step status per cycle
    flags: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (N,) LLOC_LOC_F_*
    # the integrity monitor and the search per cycle: one (N,) array per INTEG_FIELDS name
    # (best_x/best_y/best_theta: the search's best pose); kept with or without diagnostics
    integ: dict[str, np.ndarray] = field(default_factory=dict)


def run_localizer(
    log: RunLog,
    mode: str = "lrf_camera",
    params: Mapping[str, float] | None = None,
    *,
    core: Core | None = None,
    given_map: np.ndarray | None = None,
    map_index: Any = None,
    pose0: tuple[float, float, float] | None = None,
    keep_diagnostics: bool = True,
    progress: Callable[[int, int], None] | None = None,
    fixed: bool = False,
) -> RunResult:
    """Feed every cycle of `log` to a fresh localizer in `mode` with parameter overrides
    (`fixed`: the fixed-point core, Localizer's argument)."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r} (one of {', '.join(MODES)})")
    full = {"loc.mode": float(MODES[mode])}
    full.update({k: float(v) for k, v in (params or {}).items()})
    if full["loc.mode"] != MODES[mode]:
        raise ValueError("give the mode with `mode`, not as a loc.mode parameter")
    p0 = pose0 if pose0 is not None else start_pose(log)
    loc = Localizer(core, pose0=p0, params=full, map_segments=given_map, map_index=map_index,
                    fixed=fixed)
    sched = cycle_schedule(log)
    ticks = log.ticks
    n = int(ticks.t_us.shape[0])
    est_t = np.asarray(ticks.t_us, dtype=np.int64).copy()
    x = np.zeros(n)
    y = np.zeros(n)
    th = np.zeros(n)
    cov = np.zeros((n, 3, 3))
    statuses = np.zeros(n, dtype=np.int32)
    flags = np.zeros(n, dtype=np.int64)
    integ = np.zeros((n, len(INTEG_FIELDS)))
    diags: list[dict[str, Any]] = []
    # cycles whose odometry step the log does not have (meta odometry_gaps, e.g. a CARMEN ODOM
    # chain with no record between two scans): the step reads as no motion, so the pose after it
    # is unknown, not merely uncertain; the host asks for a global localization there, as an
    # operator would (`lineloc relocalize`). Odometry-only runs and an empty map cannot.
    gaps = {int(g) for g in (log.meta.get("odometry_gaps") or []) if int(g) > 0}
    gaps_relocalized = 0
    for k, (si, scan_in, hi, head_in) in enumerate(cycle_inputs(log, sched)):
        if k in gaps and full["loc.mode"] != MODES["odom"]:
            try:
                loc.relocalize()
                gaps_relocalized += 1
            except CoreError:
                pass  # no map to search yet, or one that cannot fix a pose: the EKF goes on
        st = loc.step(int(ticks.t_us[k]), int(ticks.left[k]), int(ticks.right[k]), scan_in, head_in)
        statuses[k] = st.status
        x[k], y[k], th[k] = st.pose
        cov[k] = st.P
        flags[k] = st.flags
        integ[k] = integ_row(st.integ)
        if keep_diagnostics:
            d = st.to_dict()
            d["scan_idx"] = si
            d["heading_idx"] = hi
            diags.append(d)
        if progress is not None and (k % 50 == 0 or k == n - 1):
            progress(k + 1, n)
    return RunResult(
        mode=mode,
        params=full,
        estimate=Poses(est_t, x, y, th, cov),
        diagnostics=diags,
        counters=loc.counters() | {"odometry_gaps": len(gaps),
                                   "odometry_gaps_relocalized": gaps_relocalized}
        | ({"fx_saturations": loc.fx_saturations()} if fixed else {}),
        map_segments=loc.map_segments(),
        statuses=statuses,
        flags=flags,
        integ={f: integ[:, i].copy() for i, f in enumerate(INTEG_FIELDS)},
    )


def with_run(
    log: RunLog,
    res: RunResult,
    core: Core,
    given: np.ndarray | None = None,
    map_accuracy: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> RunLog:
    """`log` with the estimate and diagnostics of `res`, and meta['localizer'] saying how they were
    computed (mode, parameters, start pose, core build, map source and the given map's accuracy as
    lineloc.cli.common.MapAccuracy.to_meta(); what `lineloc replay` and `lineloc tune` read back).
    `extra` adds top-level meta entries."""
    meta = dict(log.meta)
    meta["localizer"] = {
        "mode": res.mode,
        "params": res.params,
        "pose0": list(start_pose(log)),
        "core": core.real_name,
        "given_map": given is not None,
        "map_accuracy": dict(map_accuracy) if map_accuracy is not None else None,
    }
    meta.update(extra or {})
    return replace(log, meta=meta, estimate=res.estimate, diagnostics=res.diagnostics)
