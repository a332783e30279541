"""`lineloc sim`: simulate a run (inputs + ground truth) into an MCAP log."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lineloc.logs.model import RunLog
    from lineloc.sim import SimConfig


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "sim",
        help="simulate the robot and its sensors into MCAP (--firmware: lineloc-fw in the loop)",
        description="Write the encoder ticks, LRF scans, camera headings and ground truth of a "
        "simulated run to an MCAP file that `lineloc replay` reads. With --firmware, the plant "
        "drives the SIL firmware over its real byte streams (docs/sil.md) and the file is the "
        "firmware's hostlink capture with the simulator's truth.",
    )
    p.add_argument("out", type=Path, help="output .mcap file")
    p.add_argument(
        "--world",
        default="paper_room",
        help="world: paper_room, l_corridor, pillar_room or hall (default paper_room)",
    )
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=70.0, metavar="S")
    p.add_argument(
        "--ideal",
        action="store_true",
        help="every error source off: ideal sensors and wheels, the exact map, no people",
    )
    p.add_argument(
        "--people",
        type=int,
        metavar="N",
        help="pedestrians walking about, seen by the LRF (default 2; 0..20)",
    )
    p.add_argument(
        "--no-map-survey",
        action="store_true",
        help="give the robot the true walls as its map (no survey error)",
    )
    p.add_argument(
        "--map-shift",
        type=float,
        metavar="M",
        help="survey error: each map wall shifted along its normal by up to M (default 0.02)",
    )
    p.add_argument(
        "--map-rot",
        type=float,
        metavar="DEG",
        help="survey error: each map wall turned about its midpoint by up to DEG (default 0.3)",
    )
    p.add_argument("--csv", type=Path, metavar="DIR", help="also write the CSV files here")
    p.add_argument(
        "--firmware",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="run the real firmware (lineloc-fw, posix port) in the loop against the simulated "
        "plant and log what it reports (default PATH: $LINELOC_FW, else build/fw/posix/lineloc-fw)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="with --firmware: a firmware parameter at start-up (repeatable)",
    )
    p.set_defaults(func=run)


def sim_config(args: argparse.Namespace) -> SimConfig:
    """The SimConfig of the options (--seed, --duration, --ideal and the world's errors)."""
    from lineloc.cli.main import UsageError
    from lineloc.sim import SimConfig
    from lineloc.sim.scenario import MAX_PEOPLE

    kw: dict[str, Any] = {"seed": args.seed, "duration_s": args.duration, "ideal": args.ideal}
    if args.people is not None:
        if not 0 <= args.people <= MAX_PEOPLE:
            raise UsageError(f"--people must be within 0..{MAX_PEOPLE}")
        kw["people"] = args.people
    for opt, value, field, hi in (("--map-shift", args.map_shift, "map_shift_max_m", 0.5),
                                  ("--map-rot", args.map_rot, "map_rot_max_deg", 10.0)):
        if value is not None:
            if not 0.0 <= value <= hi:  # also refuses nan
                raise UsageError(f"{opt} must be within 0..{hi}")
            kw[field] = value
    tuned_map = args.map_shift is not None or args.map_rot is not None
    if args.no_map_survey:
        if tuned_map:
            raise UsageError("--map-shift / --map-rot and --no-map-survey exclude each other")
        kw["map_survey"] = False
    if args.ideal and ((args.people or 0) > 0 or tuned_map):
        raise UsageError("--ideal has no people and an exact map: drop --people, --map-shift "
                         "and --map-rot, or --ideal")
    cfg = SimConfig(**kw)
    try:
        cfg.validate()
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    return cfg


def run(args: argparse.Namespace) -> int:
    from lineloc.cli.main import UserError
    from lineloc.sim import WORLDS, simulate

    if args.world not in WORLDS:
        raise UserError(f"unknown world {args.world!r} (one of {', '.join(WORLDS)})")
    if not 1.0 <= args.duration <= 3600.0:
        raise UserError("--duration must be within 1..3600 s")
    cfg = sim_config(args)
    if args.firmware is not None:
        return _run_firmware(args, cfg)
    log = simulate(args.world, cfg)
    return _write(args, log, lambda: (
        f"{len(log.ticks.t_us)} cycles, {len(log.scans.t_us)} scans, "
        f"{len(log.headings.t_us)} headings; {_world_errors(log)}"
    ))


def _world_errors(log: RunLog) -> str:
    ms = log.meta.get("map_survey") or {}
    n = (log.meta.get("people") or {}).get("count", 0)
    survey = (f"map surveyed to +-{100 * ms['shift_max_m']:g} cm / +-{ms['rot_max_deg']:g} deg"
              if ms.get("enabled") else "exact map")
    return f"{survey}, {n} people"


def _write(args: argparse.Namespace, log: RunLog, summary: Callable[[], str]) -> int:
    """Write OUT (and --csv DIR); `wrote OUT: <summary()>` (evaluated after the write)."""
    from lineloc.logs.csv_io import write_csv
    from lineloc.logs.mcap_io import write_mcap

    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_mcap(args.out, log)
    print(f"wrote {args.out}: {summary()}")
    if args.csv:
        for f in write_csv(args.csv, log):
            print(f"wrote {f}")
    return 0


def _run_firmware(args: argparse.Namespace, cfg: SimConfig) -> int:
    import sys
    import time

    from lineloc.cli.common import split_sets
    from lineloc.cli.main import UserError
    from lineloc.sim.plant import PlantError, firmware_path
    from lineloc.sim.sil import run_sil_detailed

    fw = Path(args.firmware) if args.firmware else firmware_path()
    if not fw.is_file():
        raise UserError(f"firmware not found: {fw} (build it with `make fw-posix`)")
    overrides = split_sets(args.set)
    t0 = time.perf_counter()

    def progress(i: int, n: int) -> None:
        print(f"\rlineloc sim: step {i}/{n} ({100 * i // n} %)", end="", file=sys.stderr,
              flush=True)

    try:
        run = run_sil_detailed(args.world, cfg, overrides, fw=fw, progress=progress)
    except PlantError as exc:
        print(file=sys.stderr)
        raise UserError(str(exc)) from exc
    print(file=sys.stderr)
    log = run.log
    hl = log.meta["firmware"]["hostlink"]
    return _write(args, log, lambda: (
        f"firmware {run.plant.version}, {len(log.ticks.t_us)} cycles, "
        f"{len(log.scans.t_us)} scans, {len(log.headings.t_us)} headings used; "
        f"{_world_errors(log)}; hostlink "
        f"{hl['frames_ok']} frames, {hl['lost_frames']} lost, {hl['crc_errors']} CRC errors; "
        f"{run.plant.sim_s:.1f} s simulated in {run.plant.wall_s:.2f} s "
        f"({run.plant.realtime_factor:.1f}x real time, {time.perf_counter() - t0:.2f} s in all)"
    ))
