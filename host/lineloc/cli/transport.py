"""The robot transport options several subcommands share (`config`, `pose`, `relocalize`): the
hostlink (`-p/--port`, `--baud`) or CAN (python-can's `-i/--interface`, `-c/--channel`,
`-b/--bitrate`), chosen by which options are given, plus `--slcan-sleep` and `--timeout`."""

from __future__ import annotations

import argparse

from lineloc.cli.errors import UsageError

CAN_OPTS = ("interface", "channel", "bitrate")


def add_transport(p: argparse.ArgumentParser, retries: int) -> None:
    """Hostlink and CAN options; CAN is chosen by giving one of its options (their documented
    defaults apply then). `retries`: how many times a request is repeated on silence (help)."""
    from lineloc.links import can as lcan
    from lineloc.links import serial_link as sl

    sl.add_serial_arguments(p)
    lcan.add_bus_arguments(p)
    p.set_defaults(can_defaults={k: p.get_default(k) for k in CAN_OPTS})
    p.set_defaults(**{k: None for k in CAN_OPTS})
    p.add_argument("--slcan-sleep", type=float, default=0.0, metavar="S",
                   help="with -i slcan: wait S seconds after opening the adapter (python-can's "
                   "sleep_after_open; 2 for adapters that reset on open; default 0)")
    again = f"{retries} retries" if retries else "no retry"
    p.add_argument("--timeout", type=float, default=1.0, metavar="S",
                   help=f"seconds to wait for each answer of the robot (default 1; {again})")


def chosen(args: argparse.Namespace) -> str:
    """'hostlink' or 'can' from the options given (the CAN defaults filled in), or UsageError."""
    can_given = [k for k in CAN_OPTS if getattr(args, k, None) is not None]
    if args.port and can_given:
        raise UsageError(
            f"two transports: give --port (hostlink) or --{'/--'.join(can_given)} (CAN), "
            "not both")
    if not args.port and not can_given:
        raise UsageError(
            "no transport: give --port PORT (hostlink) or --interface/--channel (CAN), "
            "e.g. -p /dev/ttyUSB0 or -i slcan -c /dev/ttyACM0")
    if args.timeout <= 0:
        raise UsageError(f"--timeout must be positive, not {args.timeout:g}")
    if args.port:
        return "hostlink"
    for k in CAN_OPTS:
        if getattr(args, k) is None:
            setattr(args, k, args.can_defaults[k])
    return "can"
