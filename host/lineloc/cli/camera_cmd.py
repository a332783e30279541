"""`lineloc camera`: the omni-directional camera node (paper Sec. III.B, docs/camera.md).

Images from a folder, a video device (OpenCV) or the simulator -> the paper's detector -> one
CameraHeading frame per image on python-can (--interface/--channel/--bitrate), stamped with the
image's capture time (SampleAge). Frames are paced at the camera's rate on the wall clock;
--no-pace runs on a simulated clock (no sleeping; SampleAge = --latency-ms). The robot's
position for the bearing -> heading relation: --position, the simulator's (--sim), or the
localizer's own frames on the bus (--position-from-bus). One line per frame, then a summary
(images, headings, no landmark, two candidates refused, no position).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from lineloc.cli.errors import UsageError, UserError


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from lineloc.links import can as lcan

    p = sub.add_parser(
        "camera", help="the camera heading node: images -> CameraHeading frames on CAN",
        description="Run the omni-directional camera node: detect the red vertical landmark in "
        "each image (median filter, red area, grey, Hough on the unwrapped panorama), turn its "
        "bearing into the robot's heading and send one CameraHeading frame per image. An image "
        "without the landmark, or with two red candidates, is sent as 'no heading'.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--folder", type=Path, metavar="DIR", help="image files, sorted by name")
    src.add_argument("--video", metavar="DEV", help="OpenCV video device (0, /dev/video0) or "
                     "file (its frames at their own times in the file)")
    src.add_argument("--sim", metavar="WORLD", help="render a simulated run of this world")
    p.add_argument("--rate", type=float, default=5.0, metavar="HZ",
                   help="camera frame rate (folder: one image per 1/HZ; sim: its camera rate; "
                   "default 5)")
    p.add_argument("--count", type=int, metavar="N", help="stop after N images")
    p.add_argument("--duration", type=float, default=10.0, metavar="S",
                   help="--sim: simulated seconds (default 10)")
    p.add_argument("--seed", type=int, default=0, help="--sim: seed (default 0)")
    p.add_argument("--people", type=int, default=0, help="--sim: pedestrians (default 0)")
    p.add_argument("--landmark", type=float, nargs=2, metavar=("X", "Y"),
                   help="the landmark's position in the world, m (--sim: the world's default)")
    p.add_argument("--position", type=float, nargs=2, metavar=("X", "Y"),
                   help="the robot's position, m, for the bearing->heading relation (--sim: the "
                   "simulated robot's)")
    p.add_argument("--position-sigma", type=float, default=0.0, metavar="M",
                   help="the position's standard deviation per axis, m: adds to the variance")
    p.add_argument("--position-from-bus", action="store_true",
                   help="the robot's position from the localizer's LocalizerPose / "
                   "LocalizerPoseCov frames on the same bus (the newest before each capture, "
                   "extrapolated to it; its covariance adds to the variance); an image before "
                   "the first pose is sent as 'no heading'")
    p.add_argument("--paper-phi0", type=float, metavar="RAD",
                   help="the paper's relation: heading = PHI0 - bearing (no position needed; "
                   "wrong away from the calibration point, docs/camera.md)")
    p.add_argument("--landmark-radius", type=float, default=0.05, metavar="M",
                   help="the landmark pole's radius, m (default 0.05): a red band narrower than "
                   "the pole's expected width is a partial occlusion (more variance; under a "
                   "quarter visible: 'no heading'); 0: not checked")
    p.add_argument("--var-mode", choices=("estimated", "paper"), default="estimated",
                   help="variance: from the detection (default) or the paper's 0.0265 rad^2")
    p.add_argument("--no-pace", action="store_true",
                   help="simulated clock: no sleeping, frames sent --latency-ms after capture")
    p.add_argument("--latency-ms", type=float, default=40.0,
                   help="with --no-pace: capture to transmission, ms (default 40)")
    p.add_argument("--quiet", action="store_true", help="only the summary")
    lcan.add_bus_arguments(p)
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise UsageError("--rate must be a positive number of frames per second")
    if args.count is not None and args.count < 1:
        raise UsageError("--count must be at least 1")
    if args.sim is None and args.paper_phi0 is None:
        if args.landmark is None or (args.position is None and not args.position_from_bus):
            raise UsageError("need --landmark X Y and --position X Y (or --position-from-bus), "
                             "or --paper-phi0 RAD")
    if args.paper_phi0 is not None and (args.landmark is not None or args.position is not None):
        raise UsageError("--paper-phi0 excludes --landmark and --position")
    if args.sim is not None and args.position is not None:
        raise UsageError("--sim knows the robot's position: --position is not read")
    if args.position_from_bus and (args.position is not None or args.paper_phi0 is not None
                                   or args.position_sigma):
        raise UsageError("--position-from-bus excludes --position, --position-sigma and "
                         "--paper-phi0")
    if args.sim is None and (args.people or args.seed or args.duration != 10.0):
        raise UsageError("--duration, --seed and --people are read only with --sim")
    if not (args.landmark_radius >= 0 and math.isfinite(args.landmark_radius)):
        raise UsageError("--landmark-radius must be a non-negative number of metres")
    if args.position_sigma < 0 or args.latency_ms < 0:
        raise UsageError("--position-sigma and --latency-ms must not be negative")


def run(args: argparse.Namespace) -> int:
    _check(args)
    from lineloc.camera import sources
    from lineloc.camera.detect import DetectorConfig
    from lineloc.camera.node import Geometry, HeadingNode, SimClock, WallClock
    from lineloc.links import can as lcan

    clock = SimClock() if args.no_pace else WallClock()
    landmark = tuple(args.landmark) if args.landmark is not None else None
    try:
        if args.folder is not None:
            images = sources.folder_images(args.folder, args.rate)
            sources.folder_files(args.folder)  # an empty folder is reported before the bus opens
        elif args.video is not None:
            images = sources.video_images(args.video, clock, args.count)
        else:
            from lineloc.sim.omni import default_landmark
            from lineloc.sim.worlds import get_world

            try:
                w = get_world(args.sim)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
            landmark = landmark or default_landmark(w)
            images = sources.sim_images(args.sim, args.duration, args.seed, args.people,
                                        args.rate)
    except sources.SourceError as exc:
        raise UserError(str(exc)) from None
    s2 = args.position_sigma ** 2
    geo = Geometry(landmark_xy=landmark,  # type: ignore[arg-type]
                   robot_xy=tuple(args.position) if args.position else None,  # type: ignore
                   pos_cov_m2=(s2, 0.0, s2) if s2 > 0 else None, phi0_rad=args.paper_phi0,
                   landmark_radius_m=args.landmark_radius)
    bus = lcan.open_bus_from_args(args)
    bus_pose = None
    if args.position_from_bus:
        from lineloc.camera.buspose import BusPose

        bus_pose = BusPose()
    node = HeadingNode(bus, geo, DetectorConfig(var_mode=args.var_mode), clock,
                       latency_s=args.latency_ms * 1e-3, bus_pose=bus_pose)
    n = 0
    try:
        for im in images:
            if args.count is not None and n >= args.count:
                break
            if not args.no_pace and (args.video is None or sources.is_video_file(args.video)):
                clock.sleep_until(im.capture_s)  # a device paces itself
            node.read_bus()  # the localizer's pose frames waiting (with --position-from-bus)
            try:
                out = node.process(im)
            except ValueError as exc:
                raise UserError(f"{im.name}: {exc}") from None
            n += 1
            if not args.quiet:
                age = (out.sent_s - out.capture_s) * 1e3
                head = ("-" if math.isnan(out.heading_rad)
                        else f"{math.degrees(out.heading_rad):8.3f} deg")
                print(f"{out.name}  {out.status.name:11s}  heading {head}  sigma "
                      f"{math.degrees(math.sqrt(out.var_rad2)):.3f} deg  age {age:.0f} ms")
    except sources.SourceError as exc:
        raise UserError(str(exc)) from None
    finally:
        bus.shutdown()
    st = node.stats
    extra = ""
    if bus_pose is not None:
        extra = f"  no_position {node.no_position}  bus_poses {bus_pose.poses}"
    heads = st.ok - node.no_position - node.occluded - node.too_wide
    print(f"images {st.images}  headings {heads}  no_landmark {st.no_landmark}  "
          f"refused_two_candidates {st.ambiguous}  refused_occluded {node.occluded}  "
          f"refused_too_wide {node.too_wide}{extra}",
          file=sys.stderr if args.quiet else sys.stdout)
    return 0
