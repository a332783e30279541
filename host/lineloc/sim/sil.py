"""run_sil(): the firmware in the loop with the simulated plant, as one RunLog.

    from lineloc.sim.sil import run_sil
    log = run_sil("paper_room", SimConfig(seed=1, duration_s=5.0))

The log's inputs (ticks, scans, headings), estimate and diagnostics are what the firmware sent
on its hostlink (lineloc.logs.hostlink_capture); truth and the map come from the simulator, at
the firmware's cycle times (the firmware runs from power-on, t = 0, so its first cycles come
before the simulator's cycle 0: the robot rests at its start pose there). meta holds the
simulator's meta, `pose0`, and `sil` (firmware version, steps, wall time, real-time factor, the
emulator/camera/slcan/hostlink counters).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lineloc.logs.model import Poses, RunLog
from lineloc.sim import camera as cam
from lineloc.sim.plant import Faults, PlantCamera, PlantResult, run_plant
from lineloc.sim.scenario import SimConfig, SimResult, simulate_detailed
from lineloc.sim.worlds import World

# How the start pose is handed to the firmware (`--set name=value`): the app's parameters
# (firmware/drivers/src/params.c). None in run_sil leaves the firmware's own start pose.
POSE0_PARAMS: tuple[str, str, str] = ("app.x0_m", "app.y0_m", "app.theta0_rad")


@dataclass
class SilRun:
    log: RunLog
    sim: SimResult
    plant: PlantResult


def truth_at(sim: SimResult, t_us: np.ndarray) -> Poses:
    tr = sim.truth
    t_hi = tr.t0_us + tr.dt_us * (tr.s_left_m.shape[0] - 1)
    p = tr.pose_at(np.clip(np.asarray(t_us, dtype=np.int64), tr.t0_us, t_hi))
    return Poses(np.asarray(t_us, dtype=np.int64).copy(), p[:, 0].copy(), p[:, 1].copy(),
                 cam.wrap_pi(p[:, 2]))


def run_sil_detailed(world: str | World, cfg: SimConfig | None = None,
                     overrides: Mapping[str, Any] | None = None, faults: Faults | None = None,
                     *, fw: Path | None = None,
                     pose0_params: tuple[str, str, str] | None = POSE0_PARAMS,
                     given_map: np.ndarray | None = None, survey_map: bool = False,
                     map_index: Any = None, fw_args: list[str] | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     camera: Callable[[SimResult, Faults | None], PlantCamera] | None = None
                     ) -> SilRun:
    """given_map: map rows (lineloc.match's 9 columns) the firmware starts with (`--map`, written
    as a map file; loc.map_source = 1), e.g. the surveyed walls with their stated accuracy, with
    its spatial index map_index (lineloc.mapfile.MapIndex) when given;
    survey_map: give it exactly that, the simulator's surveyed map (log.map_segments) with the
    accuracy meta["map_survey"] states. fw_args: more lineloc-fw options (e.g. `--map-store
    FILE`, whose stored map the firmware uses with loc.map_source = 1). With cfg.start_unknown
    the firmware is told cfg.pose0_told and starts lost (loc.start_unknown = 1); it needs a map
    then. camera: makes the plant's camera from the simulation and the faults (default: the
    noise model; lineloc.sim.camera_images.image_camera: the camera node on rendered images)."""
    sim = simulate_detailed(world, cfg)
    tr0 = sim.log.truth
    assert tr0 is not None
    p0 = (float(tr0.x_m[0]), float(tr0.y_m[0]), float(tr0.theta_rad[0]))
    if survey_map and given_map is None:
        given_map = stated_map_rows(sim.log)
    ov: dict[str, Any] = {}
    if sim.cfg.start_unknown:
        if given_map is None:
            raise ValueError("an unknown start needs the map (given_map or survey_map)")
        p0 = sim.cfg.pose0_told
    if pose0_params is not None:
        ov.update({k: repr(v) for k, v in zip(pose0_params, p0, strict=True)})
    if given_map is not None:
        ov["loc.map_source"] = "1"
    if sim.cfg.start_unknown:
        ov["loc.start_unknown"] = "1"  # after map_source: the firmware checks each in turn
    ov.update(dict(overrides or {}))
    with tempfile.TemporaryDirectory(prefix="lineloc-sil-map-") as td:
        extra: list[str] = list(fw_args or [])
        if given_map is not None:
            from lineloc.mapfile import write_map

            extra += ["--map", str(write_map(Path(td) / "map.txt", given_map, index=map_index))]
        cam = camera(sim, faults) if camera is not None else None
        res = run_plant(sim, fw, ov, faults, extra_args=extra, progress=progress, camera=cam)
    cap = res.stats.pop("capture")
    meta = dict(sim.log.meta)
    meta["generator"] = "lineloc.sim.sil"
    meta["pose0"] = list(p0)
    meta["sil"] = {"firmware_version": res.version, "steps": res.steps, "sim_s": res.sim_s,
                   "wall_s": res.wall_s, "realtime_factor": res.realtime_factor,
                   "overrides": {k: str(v) for k, v in ov.items()},
                   "faults": vars(faults) if faults is not None else None,
                   "stats": res.stats}
    log = cap.runlog(meta)
    log.truth = truth_at(sim, log.ticks.t_us)
    log.map_segments = None if sim.log.map_segments is None else sim.log.map_segments.copy()
    return SilRun(log, sim, res)


def stated_map_rows(log: RunLog) -> np.ndarray:
    """The log's map (the simulator's survey) as map rows (lineloc.match's 9 columns), each wall
    with the accuracy the log states (meta["map_survey"]: 1 sigma along its normal and in
    direction; a floor of 1 mm / 0.01 deg for an exact map)."""
    if log.map_segments is None:
        raise ValueError("the log has no map")
    return stated_rows(log, log.map_segments)


def stated_rows(log: RunLog, walls: np.ndarray) -> np.ndarray:
    """Walls (N, 4) as map rows with the accuracy the log states for its map (stated_map_rows):
    e.g. a building of copies of the log's room (lineloc.sim.worlds.tile_walls)."""
    from lineloc.match import Matcher

    ms = log.meta.get("map_survey") or {}
    perp = max(float(ms.get("sigma_perp_m", 0.0)), 1e-3)
    ang = max(float(ms.get("sigma_angle_rad", 0.0)), float(np.deg2rad(0.01)))
    mt = Matcher()
    return np.array([mt.survey_segment(w[:2], w[2:], perp, ang) for w in np.asarray(walls)])


def run_sil(world: str | World, cfg: SimConfig | None = None,
            overrides: Mapping[str, Any] | None = None, faults: Faults | None = None,
            **kw: Any) -> RunLog:
    """The SIL run as a RunLog (truth from the simulator, estimates from the firmware)."""
    return run_sil_detailed(world, cfg, overrides, faults, **kw).log
