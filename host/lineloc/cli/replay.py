"""`lineloc replay LOG`: run a recorded log through the C core, with parameter overrides."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lineloc.cli.common import (
    add_core_options,
    check_set_names,
    given_map,
    map_sigma_given,
    parse_sets,
    read_log,
    recorded_run,
)
from lineloc.cli.errors import UsageError, UserError
from lineloc.cli.paths import out_dir, out_file
from lineloc.metrics import Consistency
from lineloc.pipeline import with_run


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "replay",
        help="run a recorded MCAP log through the C localizer and write the estimates",
        description="Feed the log's encoder ticks, scans and camera headings, cycle by cycle, to "
        "the same C core the robot runs. The mode and parameters default to those the log was "
        "recorded with (if it says); --set overrides single parameters by their table name.",
    )
    p.add_argument("log", type=Path, help="input .mcap log")
    p.add_argument("--mode", choices=("odom", "lrf", "lrf_camera"), help="EKF configuration")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="parameter override, e.g. --set ekf.heading_var_rad2=0.03 (repeatable)",
    )
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="a configuration file (TOML, docs/tuning.md section 6: what `lineloc tune --out` "
        "writes and `lineloc config load` takes) applied over the log's parameters; --set wins",
    )
    add_core_options(p)
    p.add_argument(
        "--map",
        type=Path,
        metavar="FILE",
        help="the map to localize against: a map file (docs/sil.md, 'Map file'; each line with its "
        "covariance), in place of the log's own",
    )
    p.add_argument(
        "--pose0",
        metavar="X,Y,THETA[,SXY,STH]",
        help="the start pose (m, m, rad) in place of the log's, and optionally its standard "
        "deviations (m, rad: ekf.init_sigma_xy_m / ekf.init_sigma_theta_rad)",
    )
    p.add_argument(
        "--fixed",
        action="store_true",
        help="run the fixed-point core (issue 16, docs/fixed-point-localizer.md) on the inputs "
        "converted as the fixed firmware converts them (a fixed capture replays bit for bit with "
        "the float library: docs/app.md); it has no map index and no global localization",
    )
    p.add_argument("--out", type=Path, help="write the log with the new estimates (.mcap)")
    p.add_argument("--csv", type=Path, metavar="DIR", help="write the CSV trajectories here")
    p.set_defaults(func=run)


def consistency_lines(c: Consistency) -> list[str]:
    """The replay's honesty summary in plain words: NEES against the reference (when there is
    one), mean NIS against its 95 % band, rejection rates."""

    def band(b: tuple[float, float]) -> str:
        return f"[{b[0]:.2f}, {b[1]:.2f}]"

    s = c.summary()
    out = []
    if np.isfinite(c.nees_mean):
        out.append(f"NEES mean {c.nees_mean:.2f} (3 = consistent; above: overconfident)")
    out.append(
        f"line NIS mean {c.line_nis_mean:.2f} over {c.lines_fused} fused (band "
        f"{band(c.line_nis_band)}), {c.lines_rejected} rejected "
        f"({100 * s['line_reject_rate']:.1f} %); heading NIS mean {c.heading_nis_mean:.2f} "
        f"(band {band(c.heading_nis_band)}), {c.headings_rejected} rejected; "
        f"scans without a pair {c.scans_without_pair} of {c.scans}"
    )
    return out


# the firmware application's own settings: the core the replay runs never reads them
_APP_ONLY = "app."
# warnings: scans that matched nothing (share); a rejected odometry step is never right (a step
# beyond odom.max_wheel_speed_m_s: a counter that wrapped where the settings say it cannot)
WARN_UNMATCHED = 0.5


def parse_pose0(text: str) -> tuple[tuple[float, float, float], dict[str, float]]:
    """--pose0 X,Y,THETA[,SXY,STH]: the pose and the parameters its sigmas set."""
    try:
        v = [float(t) for t in text.split(",")]
    except ValueError:
        v = []
    if len(v) not in (3, 5) or not all(np.isfinite(v)):
        raise UsageError(f"--pose0 {text!r}: want X,Y,THETA or X,Y,THETA,SIGMA_XY,SIGMA_THETA "
                         "(finite numbers: m, m, rad, m, rad)")
    params: dict[str, float] = {}
    if len(v) == 5:
        if not (v[3] > 0.0 and v[4] > 0.0):
            raise UsageError(f"--pose0 {text!r}: the sigmas must be > 0")
        params = {"ekf.init_sigma_xy_m": v[3], "ekf.init_sigma_theta_rad": v[4]}
    return (v[0], v[1], v[2]), params


def check_sets(sets: dict[str, float], where: str = "--set", usage: bool = True) -> None:
    """A --set the replay would ignore is an error, not silence (a usage error; in a
    configuration file `where`, a runtime one)."""
    err = UsageError if usage else UserError
    for name in sets:
        if name.startswith(_APP_ONLY):
            hint = " (the start pose: --pose0 X,Y,THETA)" if name in (
                "app.x0_m", "app.y0_m", "app.theta0_rad") else ""
            raise err(f"{where} {name}: a setting of the firmware application, which the "
                      f"replay does not run; nothing would read it{hint}")


def config_params(path: Path) -> tuple[dict[str, float], str | None]:
    """The parameters of a configuration file (checked by the core's own table) and the mode its
    `loc.mode` names (None when it has none)."""
    from lineloc.config_file import ConfigFileError, read_config
    from lineloc.pipeline import MODES

    try:
        cfg = read_config(path)
    except ConfigFileError as exc:
        raise UserError(str(exc)) from exc
    check_sets({k: float(v) for k, v in cfg.items()}, f"{path}:", usage=False)
    mode = None
    if "loc.mode" in cfg:
        mode = {v: k for k, v in MODES.items()}.get(int(cfg["loc.mode"]))
    return {k: float(v) for k, v in cfg.items() if k != "loc.mode"}, mode


def data_warnings(counters: dict[str, int], scans: int, unmatched: int) -> list[str]:
    """Plain words when the data contradicts the settings."""
    out = []
    cycles = max(1, int(counters.get("cycles", 0)))
    jumps = int(counters.get("odom_rejected", 0))
    if jumps > 0:
        out.append(f"warning: {jumps} odometry steps of {cycles} cycles were rejected as jumps: "
                   "check odom.counter_bits (16 or 32) and odom.ticks_per_rev against the robot")
    if scans > 0 and unmatched > WARN_UNMATCHED * scans:
        out.append(f"warning: {unmatched} of {scans} scans matched no map line: check the map "
                   "(--map, --given-map), the start pose (--pose0) and the LRF mount (lrf.*)")
    off = int(counters.get("scans_off_grid", 0))
    if off > 0:
        out.append(f"warning: at {off} scans the estimate was off the map's spatial index (no "
                   "line in view): the robot left the mapped area, or the start pose is wrong")
    clipped = int(counters.get("view_clipped", 0))
    if clipped > 0:
        out.append(f"warning: {clipped} map lines in view were left out for nearer ones (more "
                   "than the core visits per cycle): rebuild the index with smaller cells "
                   "(lineloc map index --cell) or a shorter --range")
    return out


def run(args: argparse.Namespace) -> int:
    from lineloc import integrity
    from lineloc.core import CoreError, CoreLibraryError, load_core
    from lineloc.logs.mcap_io import write_mcap
    from lineloc.metrics import at_reference, consistency, errors, reference_view
    from lineloc.pipeline import run_localizer

    # the command line first: nothing is read before it is known to make sense
    out_file(args.out, "--out")
    out_dir(args.csv, "--csv")
    sets = parse_sets(args.set)
    check_sets(sets)
    try:
        check_set_names(sets)
    except CoreLibraryError as exc:
        raise UserError(f"{exc} (run `make lib` first)") from exc
    if "loc.mode" in sets:
        raise UsageError("give the configuration with --mode, not --set loc.mode")
    pose0 = None
    sig: dict[str, float] = {}
    if args.pose0 is not None:
        pose0, sig = parse_pose0(args.pose0)
    if args.map is not None:
        if args.given_map:
            raise UsageError("give either --map FILE or --given-map (the log's own map), not both")
        if map_sigma_given(args):
            raise UsageError("--map-sigma* with --map FILE: nothing would read them (each line "
                             "of a map file carries its own covariance)")
    log = read_log(args.log)
    mode, params, use_given, acc = recorded_run(log, args)
    if integrity.start_unknown(log) and "loc.start_unknown" not in params:
        # a simulated power-on at an unknown pose: the robot starts lost against the given map
        params["loc.start_unknown"] = 1.0
        use_given = True
    if args.config is not None:
        cfg, cfg_mode = config_params(args.config)
        params.update(cfg)
        if cfg_mode is not None and args.mode is None:
            mode = cfg_mode  # the file's loc.mode; --mode wins
    params.update(sets)
    params.update(sig)
    given = None
    map_file = None
    map_index = None
    if args.map is None and not use_given and map_sigma_given(args):
        raise UsageError("--map-sigma* without a given map: nothing would read them (the replay "
                         "localizes against the map from the first scan; add --given-map)")
    if args.map is not None:
        from lineloc.mapfile import MapFileError, read_map_file

        try:
            map_file, map_index = read_map_file(args.map)
        except MapFileError as exc:
            raise UserError(str(exc)) from exc
        if len(map_file) == 0:
            raise UserError(f"{args.map}: the map file holds no line")
        use_given = True
    try:
        core = load_core(double=args.double)
        if map_file is not None:
            given = map_file
        elif use_given:
            given = given_map(log, args.log, acc, args.double)
        if args.fixed and map_index is not None:
            raise UserError(f"{args.map}: the fixed-point core has no map index (--fixed takes a "
                            "map file without one)")
        res = run_localizer(log, mode, params, core=core, given_map=given, map_index=map_index,
                            pose0=pose0, fixed=args.fixed)
    except CoreLibraryError as exc:
        raise UserError(f"{exc} (run `make lib` first)") from exc
    except (CoreError, ValueError) as exc:
        raise UserError(str(exc)) from exc
    n = len(res.estimate)
    name = f"fixed point (through the {core.real_name} library)" if args.fixed else core.real_name
    print(f"replayed {args.log}: {n} cycles, mode {mode}, core {name}")
    if params:
        print("parameters: " + ", ".join(f"{k}={v:g}" for k, v in sorted(params.items())))
    print("counters: " + ", ".join(f"{k}={v}" for k, v in res.counters.items()))
    if log.estimate is not None and len(log.estimate) == n:
        dpos = np.hypot(res.estimate.x_m - log.estimate.x_m, res.estimate.y_m - log.estimate.y_m)
        same = bool(
            np.array_equal(res.estimate.x_m, log.estimate.x_m)
            and np.array_equal(res.estimate.y_m, log.estimate.y_m)
            and np.array_equal(res.estimate.theta_rad, log.estimate.theta_rad)
        )
        print(
            "vs the recorded estimate: "
            + ("identical" if same else f"max position difference {1000 * dpos.max():.3f} mm")
        )
    if pose0 is not None:
        print(f"start pose: {pose0[0]:g} m, {pose0[1]:g} m, {pose0[2]:g} rad (--pose0)")
    if map_file is not None:
        idx = (f", spatial index {map_index.nx} x {map_index.ny} cells of {map_index.cell_m:g} m"
               if map_index is not None else "")
        print(f"given map: {len(map_file)} lines from {args.map} (their own covariance{idx})")
    elif use_given:
        n_map = len(given) if given is not None else 0
        print(f"given map: {n_map} lines, accuracy {acc.describe()}")
    truth = log.truth if log.truth is not None and len(log.truth) else None
    # the estimate at the point the reference follows, the NEES's dof, the reference's error
    est_cmp, dof, tcov = reference_view(log.meta, res.estimate)
    est_ref = est_cmp
    if truth is not None:
        try:
            s = errors(est_cmp, truth).summary()
        except ValueError as exc:  # a sparse reference (some cycles), or one that does not fit
            sub = at_reference(est_cmp, truth)
            if sub is None:
                print(f"vs truth: not compared ({exc})")
                truth = None
            else:
                est_ref = sub
                s = errors(sub, truth).summary()
                print(f"vs truth at its {len(truth)} reference poses (a sparse reference):")
    if truth is not None:
        print(
            f"vs truth: position RMSE {100 * s['pos_rmse_m']:.2f} cm "
            f"(max {100 * s['pos_max_m']:.2f}), heading RMSE "
            f"{np.rad2deg(s['heading_rmse_rad']):.3f} deg"
        )
    cons = consistency(res.diagnostics, est_ref, truth, skip=10 if est_ref is est_cmp else 1,
                       truth_cov=tcov, dof=dof)
    for line in consistency_lines(cons):
        print(line)
    for line in data_warnings(dict(res.counters), cons.scans, cons.scans_without_pair):
        print(line)
    series = integrity.series_from_result(res.estimate.t_us, res.integ, res.flags)
    figs = integrity.figures(series, res.estimate, truth, integrity.kidnap_of(log),
                             integrity.start_unknown(log))
    for line in integrity.summary_lines(figs):
        print(line)
    if args.out or args.csv:
        meta: dict[str, float | str] | None = None
        if map_file is not None:
            meta = {"kind": "file", "source": str(args.map)}  # each line carries its covariance
        elif given is not None:
            meta = acc.to_meta()
        out_log = with_run(log, res, core, given, meta)
        if args.out:
            write_mcap(args.out, out_log)
            print(f"wrote {args.out}")
        if args.csv:
            from lineloc.logs.csv_io import write_csv

            for f in write_csv(args.csv, out_log):
                print(f"wrote {f}")
    return 0
