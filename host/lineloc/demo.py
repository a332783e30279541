"""The paper's experiment (Sec. IV, Figs. 6-10) on the simulated robot, through the firmware.

One simulated run of the paper's room with realistic sensors (systematic range error, interlaced
sweeps, mixed pixels, two people walking about) and one with ideal sensors (same seed, same
path); each goes through the localizer in the three configurations of Fig. 9 (odometry only,
EKF + LRF, EKF + LRF + camera) with the map built from the first scan, as in the paper, and the
realistic run also in the two fused ones against the surveyed floor plan (walls off by up to
2 cm / 0.3 deg, that accuracy stated), with the NEES of each. Written to one folder: the summary
table (Markdown + JSON), Figs. 9/10/6-7/8 as PNG, the MCAP log of the main run and CSV
trajectories.
`summary_markdown()` holds only deterministic figures, so a fixed seed gives a fixed summary
(tests/golden/demo_summary.md).

Engines: "firmware" (default) runs the posix SIL firmware `lineloc-fw` against the plant
(lineloc.sim.sil: LMS telegrams, slcan, hostlink over ptys, lockstep clock) once per
configuration, with the estimates taken from its hostlink capture; the captured inputs are then
replayed through the shared library (for the diagnostics the figures use) and must give the
firmware's poses bit for bit, else the demo fails. "library" runs the simulated logs through the
shared library in-process (faster, and the only way to use the double build).

Camera: "model" (default) sends the simulator's headings (the true heading plus the paper's
noise, 0.0265 rad^2); "images" (firmware engine only) renders an omni image at every capture and
sends what the camera node (lineloc.camera) makes of it (lineloc.sim.camera_images), its position
for the bearing -> heading relation from the firmware's LocalizerPose frames ("bus", default) or
the simulator's ("true"). The images are rendered and detected once per simulation and shared by
its runs.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from lineloc.core import Core, load_core
from lineloc.logs.model import RunLog
from lineloc.metrics import Errors, consistency, errors
from lineloc.pipeline import MODE_LABELS, MODES, RunResult, run_localizer, with_run

SENSORS = ("realistic", "ideal")
MAPS = ("first_scan", "survey")
MAP_LABELS = {"first_scan": "first scan", "survey": "surveyed"}
MAIN_RUN = ("realistic", "lrf_camera")
# (sensors, mode, map) of every run: the paper's three configurations with the map from the first
# scan, realistic and ideal, and the two fused ones against the surveyed floor plan (each wall off
# by up to 2 cm / 0.3 deg, that accuracy stated), where the filter's honesty (NEES) is judged
RUNS: tuple[tuple[str, str, str], ...] = (
    *((se, mo, "first_scan") for se in SENSORS for mo in ("odom", "lrf", "lrf_camera")),
    ("realistic", "lrf", "survey"),
    ("realistic", "lrf_camera", "survey"),
)
GOAL_POS_RMSE_M = 0.02
STRETCH_POS_RMSE_M = 0.01
GOAL_HEADING_RMSE_DEG = 0.5
GOAL_NEES = (1.5, 4.5)  # docs/ekf.md §9: not overconfident, not grossly conservative
MEAS_LINE, MEAS_HEADING = 1, 2  # LLOC_MEAS_* of firmware/core/include/lineloc/ekf.h
# The simulated robot starts exactly at the pose it is told (the paper measures the path from
# there): its start pose is stated to 1 mm / 1 mrad instead of the default 5 cm / 0.05 rad of a
# robot placed by hand. With a map from the first scan that start pose is the map's anchor, so
# the default would make the filter (rightly) claim 5 cm it never errs by (docs/demo.md).
DEMO_PARAMS: dict[str, float] = {"ekf.init_sigma_xy_m": 0.001, "ekf.init_sigma_theta_rad": 0.001}
# The ideal LRF measures every beam at once (the simulator's ideal mode has no sweep timing), so
# the firmware is told so: no de-skew (with it, EKF + LRF would move exact beams: 0.95 mm RMSE
# instead of 0.10 mm on seed 1).
IDEAL_PARAMS: dict[str, float] = {"lines.deskew": 0.0}


def run_params(sensors: str) -> dict[str, float]:
    """The parameters the demo's robot runs with (DEMO_PARAMS, plus IDEAL_PARAMS when ideal)."""
    return {**DEMO_PARAMS, **(IDEAL_PARAMS if sensors == "ideal" else {})}


@dataclass(frozen=True)
class DemoConfig:
    seed: int = 1
    world: str = "paper_room"
    duration_s: float = 70.0
    out_dir: Path = Path("build/demo")
    plots: bool = True
    mcap: bool = True
    csv: bool = True
    double: bool = False  # run the double-precision core instead of the float one
    engine: str = "firmware"  # "firmware" (lineloc-fw in the loop) or "library" (in-process)
    firmware: Path | None = None  # lineloc-fw; None: lineloc.sim.plant.firmware_path()
    jobs: int = 2  # parallel SIL runs
    camera: str = "model"  # "model" (the simulator's noisy headings) or "images" (the node)
    camera_position: str = "bus"  # images: the robot's position from the bus, or "true"


@dataclass
class Row:
    sensors: str
    mode: str
    summary: dict[str, float]
    lines_per_cycle: float
    headings_fused: int
    map: str = "first_scan"
    nees: float = float("nan")


@dataclass
class DemoResult:
    config: DemoConfig
    rows: list[Row]
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0

    def row(self, sensors: str, mode: str, map_: str = "first_scan") -> Row:
        for r in self.rows:
            if r.sensors == sensors and r.mode == mode and r.map == map_:
                return r
        raise KeyError((sensors, mode, map_))


def _fused_counts(res: RunResult) -> tuple[float, int]:
    """Mean accepted line updates per cycle, and accepted heading updates, from the records."""
    from lineloc.localizer import UPDATE_FIELDS

    ki, ri = UPDATE_FIELDS.index("kind"), UPDATE_FIELDS.index("result")
    lines = heads = 0
    for d in res.diagnostics:
        for u in d["updates"]:
            if int(u[ri]) == 0:
                lines += int(u[ki]) == MEAS_LINE
                heads += int(u[ki]) == MEAS_HEADING
    n = max(len(res.diagnostics), 1)
    return lines / n, heads


def summary_markdown(result: DemoResult) -> str:
    """The table and the verdicts: deterministic for a seed (no times, no paths)."""
    c = result.config
    cam = ("" if c.camera == "model"
           else f", camera heading from images (position: {c.camera_position})")
    out = [
        f"# lineloc demo: {c.world}, seed {c.seed}, {c.duration_s:g} s{cam}",
        "",
        "| sensors | map | configuration | position RMSE [cm] | position max [cm] "
        "| position final [cm] | heading RMSE [deg] | heading max [deg] | heading final [deg] "
        "| NEES | lines fused / cycle | headings fused |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in result.rows:
        s = r.summary
        out.append(
            f"| {r.sensors} | {MAP_LABELS[r.map]} | {MODE_LABELS[r.mode]} "
            f"| {100 * s['pos_rmse_m']:.2f} "
            f"| {100 * s['pos_max_m']:.2f} | {100 * s['pos_final_m']:.2f} "
            f"| {np.rad2deg(s['heading_rmse_rad']):.3f} | {np.rad2deg(s['heading_max_rad']):.3f} "
            f"| {np.rad2deg(s['heading_final_rad']):.3f} | {r.nees:.2f} "
            f"| {r.lines_per_cycle:.2f} | {r.headings_fused} |"
        )
    out += ["", *verdicts(result)]
    return "\n".join(out) + "\n"


def verdicts(result: DemoResult) -> list[str]:
    """The issue's goals, checked against the table, and the camera's effect stated as it is."""
    main = result.row(*MAIN_RUN).summary
    lrf = result.row("realistic", "lrf").summary
    odom = result.row("realistic", "odom").summary
    ideal = result.row("ideal", "lrf_camera").summary
    pos_cm = 100 * main["pos_rmse_m"]
    head_deg = float(np.rad2deg(main["heading_rmse_rad"]))

    def mark(ok: bool) -> str:
        return "met" if ok else "NOT met"

    lines = [
        f"- Goal: EKF + LRF + camera position RMSE {pos_cm:.2f} cm <= 2 cm: "
        f"{mark(pos_cm <= 100 * GOAL_POS_RMSE_M)} (stretch 1 cm: "
        f"{mark(pos_cm <= 100 * STRETCH_POS_RMSE_M)}).",
        f"- Goal: heading RMSE {head_deg:.3f} deg <= 0.5 deg: "
        f"{mark(head_deg <= GOAL_HEADING_RMSE_DEG)}.",
        f"- Odometry alone: position RMSE {100 * odom['pos_rmse_m']:.2f} cm, "
        f"{odom['pos_rmse_m'] / max(main['pos_rmse_m'], 1e-12):.1f} x the fused estimate's.",
        f"- Ideal sensors: position RMSE {1000 * ideal['pos_rmse_m']:.2f} mm; the gap to "
        f"{10 * pos_cm:.2f} mm is the sensors' share.",
    ]
    d_pos = main["pos_rmse_m"] - lrf["pos_rmse_m"]
    d_head = float(np.rad2deg(main["heading_rmse_rad"] - lrf["heading_rmse_rad"]))
    verb = "lowers" if d_pos < 0 else "raises"
    lines.append(
        f"- The camera {verb} the position RMSE by {abs(1000 * d_pos):.2f} mm and changes the "
        f"heading RMSE by {d_head:+.3f} deg (EKF + LRF + camera vs EKF + LRF, realistic sensors)."
    )
    sv = result.row("realistic", "lrf_camera", "survey")
    lo, hi = GOAL_NEES
    lines.append(
        f"- Surveyed map (walls off by up to 2 cm / 0.3 deg, that accuracy stated): EKF + LRF + "
        f"camera position RMSE {100 * sv.summary['pos_rmse_m']:.2f} cm, heading RMSE "
        f"{np.rad2deg(sv.summary['heading_rmse_rad']):.3f} deg, NEES {sv.nees:.2f} (3 = "
        f"consistent). One run's NEES rests on a few walls' errors; the goal ({lo:g}..{hi:g}) is "
        "judged over ten seeds per world by `make consistency` (docs/results/consistency.md)."
    )
    return lines


def _config_json(cfg: DemoConfig) -> dict[str, Any]:
    """The configuration as JSON values (paths as text): summary.json and the log's meta."""
    return {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()}


def _attach(log: RunLog, res: RunResult, cfg: DemoConfig, core: Core) -> RunLog:
    return with_run(log, res, core, extra={"demo": _config_json(cfg)})


def run_demo(cfg: DemoConfig, say: Callable[[str], None] = print) -> DemoResult:
    """Run everything; `say` receives the progress lines."""
    t0 = time.perf_counter()

    def step(msg: str) -> None:
        say(f"[{time.perf_counter() - t0:5.1f} s] {msg}")

    core = load_core(double=cfg.double)
    if cfg.engine not in ("firmware", "library"):
        raise ValueError(f"unknown engine {cfg.engine!r} (firmware or library)")
    if cfg.engine == "firmware" and cfg.double:
        raise ValueError("the firmware is the float build: the double core needs engine 'library'")
    if cfg.camera not in ("model", "images"):
        raise ValueError(f"unknown camera {cfg.camera!r} (model or images)")
    if cfg.camera == "images" and cfg.engine != "firmware":
        raise ValueError("the camera from images needs the firmware engine (its pose on the bus)")
    logs: dict[str, RunLog] = {}
    runs: dict[tuple[str, str, str], RunResult] = {}
    main_log: RunLog | None = None
    if cfg.engine == "firmware":
        logs, runs, main_log = _firmware_runs(cfg, core, step)
    else:
        logs, runs = _library_runs(cfg, core, step)
    rows: list[Row] = []
    errs: dict[tuple[str, str, str], Errors] = {}
    for key in RUNS:
        sensors, mode, map_ = key
        res = runs[key]
        truth = logs[sensors].truth
        assert truth is not None
        e = errors(res.estimate, truth)
        errs[key] = e
        lpc, nh = _fused_counts(res)
        nees = consistency(res.diagnostics, res.estimate, truth).nees_mean
        rows.append(Row(sensors, mode, e.summary(), lpc, nh, map_, nees))
        s = e.summary()
        step(
            f"{sensors:9s} {MAP_LABELS[map_]:10s} {MODE_LABELS[mode]:20s} position RMSE "
            f"{100 * s['pos_rmse_m']:7.2f} cm, heading RMSE "
            f"{np.rad2deg(s['heading_rmse_rad']):6.3f} deg, NEES {nees:6.2f}"
        )
    return _write(cfg, core, logs, runs, errs, rows, main_log, step, t0)


def survey_map(log: RunLog, double: bool = False) -> np.ndarray:
    """The log's surveyed walls as map rows with the accuracy the log states (1 sigma = bound /
    sqrt(3)): what `lineloc replay --given-map` takes by default."""
    from lineloc.match import Matcher

    ms = log.meta["map_survey"]
    assert log.map_segments is not None
    mt = Matcher(double=double)
    sp, sa = float(ms["sigma_perp_m"]), float(ms["sigma_angle_rad"])
    return np.array([mt.survey_segment(w[:2], w[2:], sp, sa) for w in log.map_segments])


def _library_runs(
    cfg: DemoConfig, core: Core, step: Callable[[str], None]
) -> tuple[dict[str, RunLog], dict[tuple[str, str, str], RunResult]]:
    from lineloc.sim import SimConfig, simulate

    logs: dict[str, RunLog] = {}
    runs: dict[tuple[str, str, str], RunResult] = {}
    for sensors in SENSORS:
        sc = SimConfig(seed=cfg.seed, duration_s=cfg.duration_s, ideal=sensors == "ideal")
        logs[sensors] = simulate(cfg.world, sc)
        lg = logs[sensors]
        step(
            f"simulated {cfg.world} ({sensors} sensors, seed {cfg.seed}): "
            f"{len(lg.ticks.t_us)} cycles, {len(lg.scans.t_us)} scans, "
            f"{len(lg.headings.t_us)} camera headings"
        )
    for sensors, mode, map_ in RUNS:
        lg = logs[sensors]
        given = survey_map(lg, cfg.double) if map_ == "survey" else None
        runs[(sensors, mode, map_)] = run_localizer(
            lg, mode, run_params(sensors), core=core, given_map=given
        )
    return logs, runs


@dataclass(frozen=True)
class _SilJob:
    world: str
    seed: int
    duration_s: float
    sensors: str
    mode: str
    map_: str
    fw: str
    camera: Any = None  # lineloc.sim.camera_images.ImageCameraConfig, None: the noise model
    detections: Any = None  # its detections of the run's images (frame number -> Detection)


def _sil_job(job: _SilJob) -> tuple[str, str, str, RunLog, float, float]:
    """One SIL run (in a worker process): the firmware in `mode`, its capture as a RunLog."""
    from lineloc.sim import SimConfig, simulate
    from lineloc.sim.sil import run_sil_detailed

    sc = SimConfig(seed=job.seed, duration_s=job.duration_s, ideal=job.sensors == "ideal")
    given = survey_map(simulate(job.world, sc)) if job.map_ == "survey" else None
    ov = {"loc.mode": str(MODES[job.mode])}
    ov.update({k: f"{v:.17g}" for k, v in run_params(job.sensors).items()})
    cam = None
    if job.camera is not None:
        from lineloc.sim.camera_images import image_camera

        cam = image_camera(job.camera, job.detections)
    r = run_sil_detailed(job.world, sc, overrides=ov, fw=Path(job.fw), given_map=given,
                         camera=cam)
    return job.sensors, job.mode, job.map_, r.log, r.plant.realtime_factor, r.plant.wall_s


def _image_detections(cfg: DemoConfig, step: Callable[[str], None]) -> tuple[Any, dict[str, Any]]:
    """Render and detect the camera's images of both simulations once (cfg.jobs processes)."""
    from lineloc.camera.detect import Status
    from lineloc.sim import SimConfig
    from lineloc.sim.camera_images import ImageCameraConfig, detect_frames
    from lineloc.sim.scenario import simulate_detailed

    icfg = ImageCameraConfig(position=cfg.camera_position)
    dets: dict[str, Any] = {}
    for sensors in SENSORS:
        t0 = time.perf_counter()
        sim = simulate_detailed(cfg.world, SimConfig(seed=cfg.seed, duration_s=cfg.duration_s,
                                                     ideal=sensors == "ideal"))
        d = detect_frames(sim, icfg, jobs=cfg.jobs)
        dets[sensors] = d
        ok = sum(x.status == Status.OK for x in d.values())
        step(f"camera images ({sensors} sensors): {len(d)} rendered and detected in "
             f"{time.perf_counter() - t0:.1f} s, landmark found in {ok}")
    return icfg, dets


def _firmware_runs(
    cfg: DemoConfig, core: Core, step: Callable[[str], None]
) -> tuple[dict[str, RunLog], dict[tuple[str, str, str], RunResult], RunLog]:
    from concurrent.futures import ProcessPoolExecutor

    from lineloc.logs.hostlink_capture import pose0_from_params
    from lineloc.sim.plant import firmware_path

    fw = cfg.firmware if cfg.firmware is not None else firmware_path()
    if not fw.is_file():
        raise FileNotFoundError(f"lineloc-fw not found at {fw} (run `make fw-posix`)")
    icfg, dets = _image_detections(cfg, step) if cfg.camera == "images" else (None, {})
    jobs = [_SilJob(cfg.world, cfg.seed, cfg.duration_s, se, mo, ma, str(fw), icfg,
                    dets.get(se)) for se, mo, ma in RUNS]
    sil: dict[tuple[str, str, str], RunLog] = {}
    step(f"firmware in the loop: {fw}, {len(jobs)} runs, {cfg.jobs} at a time")
    with ProcessPoolExecutor(max_workers=max(1, cfg.jobs)) as pool:
        for sensors, mode, map_, log, rtf, wall in pool.map(_sil_job, jobs):
            sil[(sensors, mode, map_)] = log
            fwm = log.meta["firmware"]
            cam = ""
            if cfg.camera == "images":
                cs = log.meta["sil"]["stats"]["camera"]["sent_by_status"]
                cam = (f", camera frames: {cs['ok']} headings, "
                       f"{sum(cs.values()) - cs['ok']} 'no heading'")
            step(
                f"SIL {sensors:9s} {MAP_LABELS[map_]:10s} {MODE_LABELS[mode]:20s} "
                f"{len(log.ticks.t_us)} cycles in {wall:.1f} s ({rtf:.0f}x real time), hostlink "
                f"frames lost {fwm['hostlink']['lost_frames']}, CRC errors "
                f"{fwm['hostlink']['crc_errors']}{cam}"
            )
    names = set(core.param_names())
    runs: dict[tuple[str, str, str], RunResult] = {}
    for (sensors, mode, map_), log in sil.items():
        params = {
            k: float(v)
            for k, v in log.meta["firmware"]["params"].items()
            if k in names and k != "loc.mode"
        }
        pose0 = pose0_from_params(log.meta["firmware"]["params"])
        given = survey_map(log) if map_ == "survey" else None
        res = run_localizer(log, mode, params, core=core, pose0=pose0, given_map=given)
        est = log.estimate
        assert est is not None
        same = all(
            np.array_equal(getattr(res.estimate, f), getattr(est, f))
            for f in ("t_us", "x_m", "y_m", "theta_rad")
        )
        if not same:
            raise RuntimeError(
                f"the firmware's poses ({sensors}, {map_}, {mode}) differ from the replay of its "
                "captured inputs through the shared library"
            )
        res.estimate = est  # the firmware's own (identical) numbers, covariance included
        runs[(sensors, mode, map_)] = res
    step("replayed every capture through the shared library: bit-identical poses")
    logs = {se: sil[(se, "lrf_camera", "first_scan")] for se in SENSORS}
    return logs, runs, sil[(*MAIN_RUN, "first_scan")]


def _write(
    cfg: DemoConfig,
    core: Core,
    logs: dict[str, RunLog],
    runs: dict[tuple[str, str, str], RunResult],
    errs: dict[tuple[str, str, str], Errors],
    rows: list[Row],
    main_log: RunLog | None,
    step: Callable[[str], None],
    t0: float,
) -> DemoResult:
    result = DemoResult(cfg, rows)
    out = cfg.out_dir
    out.mkdir(parents=True, exist_ok=True)
    summary = summary_markdown(result)
    (out / "summary.md").write_text(summary)
    (out / "summary.json").write_text(
        json.dumps(
            {
                "config": _config_json(cfg),
                "rows": [asdict(r) for r in rows],
                "core": core.real_name,
            },
            indent=1,
        )
    )
    result.files += [out / "summary.md", out / "summary.json"]
    if main_log is None:
        main_log = _attach(logs[MAIN_RUN[0]], runs[(*MAIN_RUN, "first_scan")], cfg, core)
    else:
        meta = dict(main_log.meta)
        meta["demo"] = _config_json(cfg)
        main_log = replace(main_log, meta=meta)
    if cfg.mcap:
        from lineloc.logs.mcap_io import write_mcap

        p = out / "demo_realistic_lrf_camera.mcap"
        write_mcap(p, main_log)
        result.files.append(p)
        step(f"wrote {p}")
    if cfg.csv:
        from lineloc.logs.csv_io import write_csv

        for sensors in SENSORS:
            result.files += write_csv(
                out, logs[sensors], prefix=f"{sensors}_", parts=("truth", "headings", "ticks")
            )
        for (sensors, mode, map_), res in runs.items():
            lg = replace(logs[sensors], estimate=res.estimate, diagnostics=[])
            tag = "" if map_ == "first_scan" else f"{map_}_"
            result.files += write_csv(
                out, lg, prefix=f"{sensors}_{tag}{mode}_", parts=("estimate", "error")
            )
        step(f"wrote CSV trajectories to {out}")
    if cfg.plots:
        result.files += _figures(out, logs, runs, errs, cfg)
        step(f"wrote figures to {out}")
    result.seconds = time.perf_counter() - t0
    return result


def _pick_cycle(res: RunResult) -> int:
    """A cycle for Figs. 6-8: the first after 1/3 of the run that fused at least 3 lines."""
    diags = res.diagnostics
    for k in range(len(diags) // 3, len(diags)):
        if len(diags[k]["pairs"]) >= 3 and diags[k]["scan_idx"] >= 0:
            return k
    return len(diags) // 3


def _figures(
    out: Path,
    logs: dict[str, RunLog],
    runs: dict[tuple[str, str, str], RunResult],
    errs: dict[tuple[str, str, str], Errors],
    cfg: DemoConfig,
) -> list[Path]:
    from lineloc import plots
    from lineloc.lines import SEG_FIELDS, LineExtractor

    files: list[Path] = []
    for sensors in SENSORS:
        lg = logs[sensors]
        assert lg.truth is not None
        files.append(
            plots.trajectories(
                out / f"fig9_trajectories_{sensors}.png",
                lg.truth,
                {m: runs[(sensors, m, "first_scan")].estimate for m in MODES},
                MODE_LABELS,
                lg.map_segments,
                f"Fig. 9: {cfg.world}, {sensors} sensors, seed {cfg.seed}",
            )
        )
        files.append(
            plots.deviation(
                out / f"fig10_deviation_{sensors}.png",
                {m: errs[(sensors, m, "first_scan")] for m in MODES},
                MODE_LABELS,
                f"Fig. 10: deviation from the true path ({sensors} sensors)",
            )
        )
    main = runs[(*MAIN_RUN, "first_scan")]
    lg = logs[MAIN_RUN[0]]
    k = _pick_cycle(main)
    d: dict[str, Any] = main.diagnostics[k]
    si = int(d["scan_idx"])
    r_m = lg.scans.range_mm[si].astype(float) / 1000.0
    r_m[lg.scans.status[si] != 0] = 0.0
    ext: dict[bool, np.ndarray] = {}
    for dyn in (False, True):
        ex = LineExtractor(dynamic_threshold=float(dyn))
        ext[dyn] = ex.extract(
            r_m, lg.scans.start_angle_rad, lg.scans.increment_rad, lg.scans.status[si]
        ).segments
    t_s = (lg.scans.t_us[si] - lg.ticks.t_us[0]) * 1e-6
    files.append(
        plots.thresholds(
            out / "fig6_7_thresholds.png",
            r_m,
            lg.scans.start_angle_rad,
            lg.scans.increment_rad,
            ext[False],
            ext[True],
            (
                f"Fig. 6: fixed threshold, scan at t = {t_s:.1f} s: {len(ext[False])} segments",
                f"Fig. 7: dynamic threshold: {len(ext[True])} segments (labels: threshold [cm])",
            ),
        )
    )
    pose = np.asarray(main.diagnostics[k - 1]["pose"] if k > 0 else d["pose"], dtype=float)
    files.append(
        plots.matching(
            out / "fig8_matching.png",
            pose,
            main.map_segments,
            np.asarray(d["segments"], dtype=float).reshape(-1, len(SEG_FIELDS)),
            np.asarray(d["pairs"], dtype=float).reshape(len(d["pairs"]), -1),
            f"Fig. 8: matching at t = {t_s:.1f} s (prior pose), {len(d['pairs'])} pairs",
        )
    )
    return files
