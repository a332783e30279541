"""The hostlink over a serial port (pyserial): the shared `--port/--baud` options, one factory,
and a small client that numbers what it sends and decodes what arrives.

Every subcommand that talks to a robot over the hostlink uses `add_serial_arguments` and
`open_serial_from_args`, so the options and the error messages are the same everywhere. The
client never blocks longer than the timeout it is given.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import serial  # type: ignore[import-untyped]

from lineloc.links import hostlink as hl

DEFAULT_BAUD = 460_800  # docs/protocol/hostlink.md: the rate that carries raw scans at 10 Hz


class SerialLinkError(RuntimeError):
    """The port cannot be opened, or it went away (unplugged)."""


def add_serial_arguments(p: argparse.ArgumentParser, required: bool = False) -> None:
    """The shared hostlink transport options."""
    p.add_argument(
        "-p",
        "--port",
        required=required,
        help="hostlink serial port: /dev/ttyUSB0, a pty (lineloc-fw --hostlink-pty), or a "
        "pyserial URL such as socket://host:port",
    )
    p.add_argument(
        "--baud",
        type=int,
        default=DEFAULT_BAUD,
        help=f"hostlink baud rate (default {DEFAULT_BAUD}; a pty ignores it)",
    )


def open_serial(port: str, baud: int = DEFAULT_BAUD, timeout_s: float = 0.05,
                keep_input: bool = False) -> serial.Serial:
    """Open the port raw (8N1, no flow control); failures become SerialLinkError.

    keep_input: keep what the device already sent. pyserial's posix open() flushes the input
    queue, which would drop a robot's start-up LOG and parameter list (the run's configuration)
    when it started first, as a SIL firmware does (lineloc capture)."""
    if baud <= 0:
        raise SerialLinkError(f"--baud must be positive, not {baud}")
    try:
        if not keep_input:
            return serial.serial_for_url(port, baudrate=baud, timeout=timeout_s,
                                         write_timeout=1.0)
        s = serial.serial_for_url(port, baudrate=baud, timeout=timeout_s, write_timeout=1.0,
                                  do_not_open=True)
        if hasattr(s, "_reset_input_buffer"):
            s._reset_input_buffer = lambda: None  # only for open(); removed right after
            try:
                s.open()
            finally:
                del s._reset_input_buffer
        else:
            s.open()
        return s
    except (serial.SerialException, OSError, ValueError) as exc:
        raise SerialLinkError(f"cannot open hostlink port {port} at {baud} baud: {exc}") from exc


def open_serial_from_args(args: argparse.Namespace, timeout_s: float = 0.05) -> serial.Serial:
    if not getattr(args, "port", None):
        raise SerialLinkError("no hostlink port: give --port")
    return open_serial(args.port, args.baud, timeout_s)


@dataclass
class HostlinkClient:
    """Frames out with our own sequence numbers; frames in through a Decoder (its counters count
    CRC errors and, from the robot's sequence numbers, lost frames)."""

    port: serial.Serial
    encoder: hl.Encoder = field(default_factory=lambda: hl.Encoder(first_seq=1))
    decoder: hl.Decoder = field(default_factory=hl.Decoder)

    def send(self, msg: hl.Message) -> int:
        """Send one message; returns the sequence number it went out with."""
        seq = self.encoder.seq
        data = self.encoder.encode(msg)
        try:
            self.port.write(data)
            self.port.flush()
        except (serial.SerialException, OSError) as exc:
            raise SerialLinkError(f"hostlink port {self.port.name}: {exc}") from exc
        return seq

    def read_frames(self, timeout_s: float) -> tuple[bytes, list[hl.Frame]]:
        """What arrives within timeout_s (at least one read): the raw bytes and the frames."""
        end = time.monotonic() + timeout_s
        raw = bytearray()
        frames: list[hl.Frame] = []
        while True:
            try:
                n = max(1, self.port.in_waiting)
                chunk = self.port.read(n)
            except (serial.SerialException, OSError) as exc:
                raise SerialLinkError(f"hostlink port {self.port.name}: {exc}") from exc
            if chunk:
                raw += chunk
                frames += self.decoder.feed(chunk)
            if time.monotonic() >= end or (frames and not self.port.in_waiting):
                return bytes(raw), frames

    def read_messages(self, timeout_s: float) -> list[hl.Message]:
        """read_frames, decoded; a frame whose payload does not decode is skipped."""
        out: list[hl.Message] = []
        for fr in self.read_frames(timeout_s)[1]:
            try:
                out.append(hl.decode_message(fr))
            except hl.HostlinkError:
                continue
        return out

    def request(
        self, req: hl.ParamReq, timeout_s: float = 1.0, retries: int = 2
    ) -> list[hl.ParamResp]:
        """Send a parameter request, collect the answers to it (req_seq = its seq, same op).
        A LIST is answered by one response per parameter and ends with PARAM_END; any other op
        by one response. Retries on silence; SerialLinkError-free TimeoutError when none comes."""
        for _ in range(retries + 1):
            seq = self.send(req)
            got: list[hl.ParamResp] = []
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                msgs = self.read_messages(0.05)
                if not msgs:
                    self.check_version()  # a robot of another version never answers: say so now
                for msg in msgs:
                    if isinstance(msg, hl.ParamResp) and msg.req_seq == seq and msg.op == req.op:
                        got.append(msg)
                        if req.op != hl.PARAM_LIST or msg.param_id == hl.PARAM_END:
                            return got
                        end = time.monotonic() + timeout_s  # a list keeps coming
            if got:
                raise TimeoutError(f"parameter list incomplete after {len(got)} entries")
        self.check_version()
        raise TimeoutError(
            f"no answer to the parameter request (op {req.op}, id 0x{req.param_id:04X}) "
            f"in {retries + 1} x {timeout_s:g} s"
        )

    def check_version(self) -> None:
        """hl.VersionError when the robot's frames were refused for their version (so silence
        has a reason the user can act on)."""
        if self.decoder.peer_version is not None:
            raise hl.VersionError(self.decoder.peer_version)

    def command(self, cmd: hl.Cmd, timeout_s: float = 1.0,
                on_message: Callable[[hl.Message], None] | None = None) -> hl.CmdResp:
        """Send a command and return the robot's CmdResp to it. Not repeated on silence: a
        command acts (a repeat would set the pose twice); TimeoutError (or hl.VersionError)
        when no answer comes. Every other message read meanwhile goes to on_message."""
        seq = self.send(cmd)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msgs = self.read_messages(0.05)
            if not msgs:
                self.check_version()  # a robot of another version never answers: say so now
            for msg in msgs:
                if isinstance(msg, hl.CmdResp) and msg.req_seq == seq:
                    return msg
                if on_message is not None:
                    on_message(msg)
        self.check_version()
        raise TimeoutError(f"no answer to the command (cmd {cmd.cmd}) in {timeout_s:g} s")

    def wait_status(self, timeout_s: float) -> dict[int, int] | None:
        """The robot's next STATUS (id -> value; the parts of a split STATUS, which share one
        t_us, merged), or None when none arrives within timeout_s. Other frames are skipped."""
        end = time.monotonic() + timeout_s
        counters: dict[int, int] = {}
        t_us: int | None = None
        while time.monotonic() < end:
            for msg in self.read_messages(0.05):
                if not isinstance(msg, hl.Status):
                    continue
                if t_us is not None and msg.t_us != t_us:
                    return counters  # the next second's STATUS: the first one is complete
                t_us = msg.t_us
                counters.update(msg.counters)
            if t_us is not None and not self.port.in_waiting:
                # a split STATUS goes out in one cycle: its parts are written back to back
                for msg in self.read_messages(0.02):
                    if isinstance(msg, hl.Status) and msg.t_us == t_us:
                        counters.update(msg.counters)
                return counters
        return counters if t_us is not None else None
