"""`lineloc replay LOG`: run a recorded log through the C core, with parameter overrides."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lineloc.cli.common import (
    UserError,
    add_core_options,
    given_map,
    parse_sets,
    read_log,
    recorded_run,
)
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
    add_core_options(p)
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


def run(args: argparse.Namespace) -> int:
    from lineloc import integrity
    from lineloc.core import CoreError, CoreLibraryError, load_core
    from lineloc.logs.mcap_io import write_mcap
    from lineloc.metrics import consistency, errors
    from lineloc.pipeline import run_localizer

    log = read_log(args.log)
    mode, params, use_given, acc = recorded_run(log, args)
    if integrity.start_unknown(log) and "loc.start_unknown" not in params:
        # a simulated power-on at an unknown pose: the robot starts lost against the given map
        params["loc.start_unknown"] = 1.0
        use_given = True
    params.update(parse_sets(args.set))
    if "loc.mode" in params:
        raise UserError("give the configuration with --mode, not --set loc.mode")
    given = None
    try:
        core = load_core(double=args.double)
        if use_given:
            given = given_map(log, args.log, acc, args.double)
        res = run_localizer(log, mode, params, core=core, given_map=given)
    except CoreLibraryError as exc:
        raise UserError(f"{exc} (run `make lib` first)") from exc
    except (CoreError, ValueError) as exc:
        raise UserError(str(exc)) from exc
    n = len(res.estimate)
    print(f"replayed {args.log}: {n} cycles, mode {mode}, core {core.real_name}")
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
    if use_given:
        n_map = len(given) if given is not None else 0
        print(f"given map: {n_map} lines, accuracy {acc.describe()}")
    truth = log.truth if log.truth is not None and len(log.truth) else None
    if truth is not None:
        s = errors(res.estimate, truth).summary()
        print(
            f"vs truth: position RMSE {100 * s['pos_rmse_m']:.2f} cm "
            f"(max {100 * s['pos_max_m']:.2f}), heading RMSE "
            f"{np.rad2deg(s['heading_rmse_rad']):.3f} deg"
        )
    for line in consistency_lines(consistency(res.diagnostics, res.estimate, truth)):
        print(line)
    series = integrity.series_from_result(res.estimate.t_us, res.integ, res.flags)
    figs = integrity.figures(series, res.estimate, truth, integrity.kidnap_of(log),
                             integrity.start_unknown(log))
    for line in integrity.summary_lines(figs):
        print(line)
    if args.out or args.csv:
        out_log = with_run(log, res, core, given, acc.to_meta() if given is not None else None)
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            write_mcap(args.out, out_log)
            print(f"wrote {args.out}")
        if args.csv:
            from lineloc.logs.csv_io import write_csv

            for f in write_csv(args.csv, out_log):
                print(f"wrote {f}")
    return 0
