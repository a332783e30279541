"""Entry point of the `lineloc` command."""

from __future__ import annotations

import argparse
import os
import sys
import traceback

from lineloc import __version__
from lineloc.cli.errors import EXIT_INTERRUPTED, EXIT_RUNTIME, classify

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lineloc",
        description="Host tools for the lineloc EKF localizer (LRF lines + odometry + camera).",
    )
    parser.add_argument("--version", action="version", version=f"lineloc {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    from lineloc.cli import (
        calibrate_cmd,
        camera_cmd,
        can_cmd,
        capture_cmd,
        config_cmd,
        core_info,
        demo_cmd,
        import_cmd,
        map_cmd,
        plot,
        pose_cmd,
        replay,
        sim_cmd,
        tune,
    )

    core_info.add_parser(sub)
    demo_cmd.add_parser(sub)
    sim_cmd.add_parser(sub)
    replay.add_parser(sub)
    tune.add_parser(sub)
    plot.add_parser(sub)
    config_cmd.add_parser(sub)
    can_cmd.add_parser(sub)
    capture_cmd.add_parser(sub)
    pose_cmd.add_parser(sub)
    map_cmd.add_parser(sub)
    import_cmd.add_parser(sub)
    calibrate_cmd.add_parser(sub)
    camera_cmd.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`| head`): nothing more to say, and nothing to flush at exit
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_RUNTIME
    except Exception as exc:  # every error ends as one `error:` line (docs/cli.md)
        status, text = classify(exc)
        if args.debug:
            traceback.print_exc()
        print(f"error: {text}", file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
