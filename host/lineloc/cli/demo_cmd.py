"""`lineloc demo`: the paper's experiment on the simulated robot, through the C core."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_OUT = Path("build/demo")
DEFAULT_JOBS = 2


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "demo",
        help="the paper's experiment: the firmware in the loop, three EKF configurations",
        description="Simulate the paper's room with realistic and with ideal sensors, run the "
        "firmware (lineloc-fw, the posix SIL port) against the simulated plant in the three "
        "configurations of the paper's Fig. 9, and write the summary table, Figs. 6-10 (PNG), "
        "the MCAP log of its hostlink capture and CSV trajectories into one folder.",
    )
    p.add_argument("--seed", type=int, default=1, help="simulator seed (default 1)")
    p.add_argument("--world", default="paper_room", help="simulated world (default paper_room)")
    p.add_argument(
        "--duration", type=float, default=70.0, metavar="S", help="run length in s (default 70)"
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help=f"output folder (created; its parent must exist; default {DEFAULT_OUT}, created "
        "with its parents)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-mcap", action="store_true", help="skip the MCAP log")
    p.add_argument("--no-csv", action="store_true", help="skip the CSV trajectories")
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the shared library in-process instead of the firmware in the loop",
    )
    p.add_argument(
        "--firmware",
        type=Path,
        metavar="PATH",
        help="the lineloc-fw binary (default $LINELOC_FW, else build/fw/posix/lineloc-fw)",
    )
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel firmware runs (default 2)")
    p.add_argument(
        "--double", action="store_true", help="use the double-precision core (with --in-process)"
    )
    p.add_argument(
        "--camera", choices=("model", "images"), default="model",
        help="the camera heading the firmware fuses: the simulator's noise model (default) or "
        "the camera node on omni images rendered at each capture (firmware in the loop only)",
    )
    p.add_argument(
        "--camera-position", choices=("bus", "true"), default=None,
        help="with --camera images: the robot's position for the bearing->heading relation, "
        "from the firmware's LocalizerPose frames (bus, default) or the simulator's (true)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lineloc.cli.errors import UsageError, UserError
    from lineloc.cli.paths import out_dir
    from lineloc.core import CoreLibraryError
    from lineloc.demo import DemoConfig, run_demo
    from lineloc.sim import WORLDS

    if args.world not in WORLDS:
        raise UsageError(f"unknown world {args.world!r} (one of {', '.join(WORLDS)})")
    if not 5.0 <= args.duration <= 3600.0:
        raise UsageError("--duration must be within 5..3600 s")
    if args.double and not args.in_process:
        raise UsageError("--double needs --in-process (the firmware is the float build)")
    if args.in_process:
        unused = [o for o, v in (("--firmware", args.firmware), ("--jobs", args.jobs))
                  if v is not None]
        if unused:
            raise UsageError(f"{' and '.join(unused)} with --in-process: nothing would read "
                             f"{'them' if len(unused) > 1 else 'it'} (no firmware runs)")
    if args.camera == "images" and args.in_process:
        raise UsageError("--camera images needs the firmware in the loop (not --in-process): "
                         "the node reads the firmware's pose from the bus")
    if args.camera_position is not None and args.camera != "images":
        raise UsageError("--camera-position is read only with --camera images")
    jobs = DEFAULT_JOBS if args.jobs is None else args.jobs
    if not 1 <= jobs <= 64:
        raise UsageError("--jobs must be within 1..64")
    if args.out is None:
        args.out = DEFAULT_OUT  # the documented default: the demo creates it with its parents
    else:
        out_dir(args.out, "--out")
    if not args.in_process:
        from lineloc.sim.plant import firmware_path

        fw = args.firmware if args.firmware is not None else firmware_path()
        if not fw.is_file():
            raise UserError(f"lineloc-fw not found at {fw} (run `make fw-posix`, or --in-process)")
    cfg = DemoConfig(
        seed=args.seed,
        world=args.world,
        duration_s=args.duration,
        out_dir=args.out,
        plots=not args.no_plots,
        mcap=not args.no_mcap,
        csv=not args.no_csv,
        double=args.double,
        engine="library" if args.in_process else "firmware",
        firmware=args.firmware,
        jobs=jobs,
        camera=args.camera,
        camera_position=args.camera_position or "bus",
    )
    try:
        result = run_demo(cfg, say=lambda m: print(m, flush=True))
    except CoreLibraryError as exc:
        raise UserError(f"{exc} (run `make lib` first)") from exc
    from lineloc.demo import summary_markdown

    print()
    sys.stdout.write(summary_markdown(result))
    print(f"\n{len(result.files)} files in {cfg.out_dir}/ ({result.seconds:.1f} s):")
    for f in result.files:
        print(f"  {f}")
    return 0
