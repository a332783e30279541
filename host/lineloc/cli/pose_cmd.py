"""`lineloc pose set|show` and `lineloc relocalize`: tell the robot where it is, look at what it
believes, or make it search its map (issue 13, "Lost and found"), over the hostlink (`--port`) or
CAN (`--interface/--channel/--bitrate`).

- `pose set X Y THETA`: the robot's pose in the world frame (m, m, rad) with its uncertainty
  (`--sigma-xy`, `--sigma-theta` / `--sigma-theta-deg`). Checked here first (nothing is sent when
  a value is outside what the robot takes), then answered by the robot (OK, or refused with the
  argument named); it takes effect at the robot's next cycle, which the telemetry confirms
  (hostlink INTEG flag POSE_SET, CAN LocalizerIntegrity.PoseSet).
- `relocalize`: a global localization against the robot's map; the state becomes LOST (reason
  COMMAND) and the search runs. `--wait S` follows it until it finds a pose (or S seconds pass).
- `pose show`: the robot's pose and integrity state from its telemetry.

Exit status: 0 done; 1 the robot refused, did not answer, or (relocalize --wait) found no pose;
2 a bad argument (nothing sent). docs/app.md "Commands", docs/protocol/hostlink.md, can.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from lineloc.cli.errors import UsageError, UserError
from lineloc.cli.transport import add_transport, chosen

SIGMA_XY_DEFAULT_M = 0.10
SIGMA_THETA_DEFAULT_DEG = 5.0
MAX_POSE_M = 500.0  # |x|, |y| the robot takes (LLOC_APP_MAX_POSE0_M)
MAX_SIGMA_XY_M = 1000.0  # lloc_loc_set_pose's limits
MAX_SIGMA_THETA_RAD = math.pi
EFFECT_WAIT_S = 1.5  # a command acts at the next cycle (100 ms); a second for a slow link
SHOW_WAIT_S = 1.5

# lloc_status_t (firmware/core/include/lineloc/types.h)
STATUS_NAMES = {0: "OK", -1: "ERR_ARG", -2: "ERR_RANGE", -3: "ERR_NONFINITE", -9: "ERR_FORMAT",
                -11: "ERR_STATE", -12: "ERR_NOT_FOUND", -13: "ERR_DEGENERATE"}


def _status(code: int) -> str:
    return STATUS_NAMES.get(code, f"status {code}")


@dataclass(frozen=True)
class Ack:
    """The robot's answer to a command."""

    result: int
    detail: int
    state: int
    reloc_status: int


@dataclass(frozen=True)
class Seen:
    """One cycle's integrity view (from the hostlink INTEG or CAN LocalizerIntegrity) and the
    pose of that cycle, if it came with it."""

    state: int
    reasons: int
    reloc_status: int
    reloc_reason: int
    pose_set: bool
    reloc_found: bool
    n_hyp: int
    best_score: float
    second_score: float
    explained_share: float
    pose: tuple[float, float, float] | None
    sigma: tuple[float, float] | None  # sigma_xy (larger of x, y), sigma_theta


class CommandLink(Protocol):
    name: str

    def set_pose(self, pose: tuple[float, float, float], sigma_xy_m: float,
                 sigma_theta_rad: float) -> Ack: ...

    def relocalize(self) -> Ack: ...

    def watch(self, timeout_s: float, until: Callable[[Seen], bool],
              each: Callable[[Seen], None] | None = None) -> Seen | None: ...

    def close(self) -> None: ...


# --- the hostlink ------------------------------------------------------------------------------


class HostlinkCommands:
    """CMD / CMD_RESP, and INTEG + POSE telemetry (docs/protocol/hostlink.md)."""

    def __init__(self, port: str, baud: int, timeout_s: float) -> None:
        from lineloc.links import hostlink as hl
        from lineloc.links import serial_link as sl

        self.name = f"hostlink {port}"
        self.timeout_s = timeout_s
        self.port = sl.open_serial(port, baud)
        self.client = sl.HostlinkClient(self.port)
        self._pending: list[hl.Message] = []  # read while waiting for an answer
        self._pose: Any = None
        try:
            self.port.reset_input_buffer()  # old telemetry
            self.port.write(b"\x00")  # flush the robot's receiver (a lone delimiter is ignored)
            self.port.flush()
        except OSError as exc:
            raise sl.SerialLinkError(f"hostlink port {port}: {exc}") from exc

    def _command(self, cmd: int, args: list[float]) -> Ack:
        from lineloc.links import hostlink as hl

        r = self.client.command(hl.Cmd(cmd, args), self.timeout_s, self._pending.append)
        return Ack(r.result, r.detail, r.state, r.reloc_status)

    def set_pose(self, pose: tuple[float, float, float], sigma_xy_m: float,
                 sigma_theta_rad: float) -> Ack:
        from lineloc.links import hostlink as hl

        return self._command(hl.CMD_SET_POSE, [*pose, sigma_xy_m, sigma_theta_rad])

    def relocalize(self) -> Ack:
        from lineloc.links import hostlink as hl

        return self._command(hl.CMD_RELOCALIZE, [0.0] * hl.CMD_NARGS)

    def _seen(self, msg: Any) -> Seen | None:
        from lineloc.links import hostlink as hl

        if isinstance(msg, hl.Pose):
            self._pose = msg
            return None
        if not isinstance(msg, hl.Integ):
            return None
        p = self._pose if self._pose is not None and self._pose.t_us == msg.t_us else None
        return Seen(msg.state, msg.reasons, msg.reloc_status, msg.reloc_reason,
                    bool(msg.flags & hl.LOC_F_POSE_SET), bool(msg.flags & hl.LOC_F_RELOC_FOUND),
                    msg.n_hyp, msg.best_score, msg.second_score, msg.explained_share,
                    None if p is None else (p.x_m, p.y_m, p.theta_rad),
                    None if p is None else (math.sqrt(max(p.p_xx_m2, p.p_yy_m2, 0.0)),
                                            math.sqrt(max(p.p_tt_rad2, 0.0))))

    def watch(self, timeout_s: float, until: Callable[[Seen], bool],
              each: Callable[[Seen], None] | None = None) -> Seen | None:
        end = time.monotonic() + timeout_s
        while True:
            msgs, self._pending = self._pending, []
            for msg in msgs:
                s = self._seen(msg)
                if s is not None:
                    if each is not None:
                        each(s)
                    if until(s):
                        return s
            if time.monotonic() >= end:
                return None
            self._pending = self.client.read_messages(0.05)

    def close(self) -> None:
        self.port.close()


# --- CAN ---------------------------------------------------------------------------------------


class CanCommands:
    """LocalizerSetPoseSigma + LocalizerSetPose, LocalizerRelocalize, LocalizerCommandAck, and
    LocalizerPose(+Cov) / LocalizerIntegrity for the effect (docs/protocol/can.md)."""

    def __init__(self, args: argparse.Namespace, timeout_s: float) -> None:
        from lineloc.links import can as lcan

        kwargs: dict[str, Any] = {}
        if args.interface == "slcan":
            kwargs["sleep_after_open"] = args.slcan_sleep
        self.name = f"CAN {args.interface}:{args.channel}"
        self.timeout_s = timeout_s
        self.bus = lcan.open_bus_from_args(args, **kwargs)
        self.seq = int(time.monotonic() * 1000) % 16  # another tool's last seq is unlikely
        self._frames: list[Any] = []
        self._pose: tuple[float, float, float] | None = None
        self._sigma: tuple[float, float] | None = None

    def _recv(self, timeout_s: float) -> Any:
        import can

        from lineloc.links import can as lcan

        if self._frames:
            return self._frames.pop(0)
        try:
            return self.bus.recv(timeout=timeout_s)
        except can.CanError as exc:
            raise lcan.CanBusError(f"{self.name}: {exc}") from exc

    def _send_wait(self, msgs: list[Any], kinds: list[int]) -> list[Ack]:
        import can

        from lineloc.links import can as lcan

        acks: dict[int, Ack] = {}
        for m in msgs:
            try:
                self.bus.send(m)
            except can.CanError as exc:
                raise lcan.CanBusError(f"{self.name}: cannot send: {exc}") from exc
        end = time.monotonic() + self.timeout_s
        kept: list[Any] = []
        while len(acks) < len(kinds) and (left := end - time.monotonic()) > 0:
            try:
                m = self.bus.recv(timeout=min(left, 0.1))
            except can.CanError as exc:
                raise lcan.CanBusError(f"{self.name}: {exc}") from exc
            if m is None or m.is_extended_id:
                continue
            if m.arbitration_id != lcan.ID_CMD_ACK:
                kept.append(m)  # telemetry for watch()
                continue
            try:
                _, s = lcan.from_message(m)
            except lcan.CanCodecError:
                continue
            kind, seq = int(s["CmdKind"]), int(s["CmdSeq"])
            if seq == self.seq and kind in kinds:
                acks[kind] = Ack(int(s["CmdResult"]), int(s["CmdDetail"]), int(s["IntegState"]),
                                 int(s["RelocStatus"]))
        self._frames += kept
        if len(acks) < len(kinds):
            raise TimeoutError(f"no LocalizerCommandAck (CmdSeq {self.seq}) in "
                               f"{self.timeout_s:g} s")
        return [acks[k] for k in kinds]

    def set_pose(self, pose: tuple[float, float, float], sigma_xy_m: float,
                 sigma_theta_rad: float) -> Ack:
        from lineloc.links import can as lcan

        self.seq = (self.seq + 1) % 16
        msgs = lcan.set_pose_messages(*pose, sigma_xy_m, sigma_theta_rad, self.seq)
        sig, pos = self._send_wait(msgs, [lcan.CMD_SET_POSE_SIGMA, lcan.CMD_SET_POSE])
        return sig if sig.result != 0 else pos

    def relocalize(self) -> Ack:
        from lineloc.links import can as lcan

        self.seq = (self.seq + 1) % 16
        return self._send_wait([lcan.relocalize_message(self.seq)], [lcan.CMD_RELOCALIZE])[0]

    def watch(self, timeout_s: float, until: Callable[[Seen], bool],
              each: Callable[[Seen], None] | None = None) -> Seen | None:
        from lineloc.links import can as lcan

        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            m = self._recv(min(left, 0.1))
            if m is None or m.is_extended_id or m.is_error_frame or m.is_remote_frame:
                continue
            try:
                name, s = lcan.from_message(m)
            except lcan.CanCodecError:
                continue
            if name == "LocalizerPose":
                self._pose = (float(s["PoseX"]), float(s["PoseY"]), float(s["PoseTheta"]))
            elif name == "LocalizerPoseCov":
                self._sigma = (max(float(s["SigmaX"]), float(s["SigmaY"])),
                               float(s["SigmaTheta"]))
            elif name == "LocalizerIntegrity":
                seen = Seen(int(s["IntegState"]), lcan.integ_reasons(s), int(s["RelocStatus"]),
                            int(s["RelocReason"]), bool(s["PoseSet"]), bool(s["RelocFound"]),
                            int(s["NHyp"]), float(s["BestScore"]), float(s["SecondScore"]),
                            float(s["ExplainedShare"]), self._pose, self._sigma)
                if each is not None:
                    each(seen)
                if until(seen):
                    return seen
        return None

    def close(self) -> None:
        self.bus.shutdown()


# --- options -----------------------------------------------------------------------------------


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "pose",
        help="set the robot's pose, or show what it believes (with its integrity state)",
        description="The robot's pose over the hostlink (--port) or CAN (--interface/"
        "--channel/--bitrate): `set` tells it where it is (docs/app.md, \"Commands\"), `show` "
        "prints its pose and integrity state (TRACKING / DEGRADED / LOST) from its telemetry.",
    )
    acts = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    a = acts.add_parser(
        "set", help="tell the robot where it is (x, y, theta in the world frame)",
        description="Set the robot's pose (world frame, REP 103: theta counter-clockwise from "
        "the world x axis) with its uncertainty. The values are checked here first (nothing is "
        "sent when one is outside what the robot takes); the robot answers OK or refuses with "
        "the argument named. The pose takes effect at the robot's next cycle: the EKF restarts "
        "there and the integrity monitor reports DEGRADED (RECOVERED) until good scans confirm "
        "it. The telemetry's confirmation is waited for (--no-wait: not).")
    a.add_argument("x", type=float, metavar="X", help="world x in m")
    a.add_argument("y", type=float, metavar="Y", help="world y in m")
    a.add_argument("theta", type=float, metavar="THETA",
                   help="heading in rad (CCW from world x; --deg: in degrees)")
    a.add_argument("--deg", action="store_true", help="THETA is in degrees")
    a.add_argument("--sigma-xy", type=float, default=SIGMA_XY_DEFAULT_M, metavar="M",
                   help=f"standard deviation of x and y in m (default {SIGMA_XY_DEFAULT_M:g})")
    g = a.add_mutually_exclusive_group()
    g.add_argument("--sigma-theta", type=float, metavar="RAD",
                   help="standard deviation of theta in rad")
    g.add_argument("--sigma-theta-deg", type=float, metavar="DEG",
                   help=f"... in degrees (default {SIGMA_THETA_DEFAULT_DEG:g})")
    a.add_argument("--no-check", action="store_true",
                   help="send without checking the values here (the robot still checks them)")
    a.add_argument("--no-wait", action="store_true",
                   help="do not wait for the telemetry to show the pose taking effect")
    add_transport(a, 0)
    a.set_defaults(func=run_set)

    a = acts.add_parser("show", help="the robot's pose and integrity state from its telemetry",
                        description="Print the robot's pose, its uncertainty and the integrity "
                        "state of its next cycle (hostlink POSE + INTEG, or CAN LocalizerPose, "
                        "LocalizerPoseCov and LocalizerIntegrity).")
    a.add_argument("--count", type=int, default=1, metavar="N",
                   help="show N cycles (default 1)")
    add_transport(a, 0)
    a.set_defaults(func=run_show)

    r = sub.add_parser(
        "relocalize",
        help="make the robot search its map for its pose (global localization)",
        description="Ask the robot for a global localization against its map: its state "
        "becomes LOST (reason COMMAND) and the search runs, spread over its cycles. Refused "
        "(exit 1) when the robot has no map, its map cannot fix a pose, or its firmware has no "
        "search. --wait S follows the search until it accepts a pose (exit 0) or S seconds pass "
        "(exit 1); an ambiguous map (a symmetric room) is reported, never guessed.")
    r.add_argument("--wait", type=float, default=0.0, metavar="S",
                   help="follow the search for up to S seconds (default 0: only start it)")
    add_transport(r, 0)
    r.set_defaults(func=run_relocalize)


def _open(args: argparse.Namespace) -> CommandLink:
    from lineloc.links.can import CanBusError
    from lineloc.links.serial_link import SerialLinkError

    try:
        if chosen(args) == "hostlink":
            return HostlinkCommands(args.port, args.baud, args.timeout)
        return CanCommands(args, args.timeout)
    except (SerialLinkError, CanBusError) as exc:
        raise UserError(str(exc)) from exc


def _with_link(args: argparse.Namespace, body: Callable[[CommandLink], int]) -> int:
    from lineloc.links.can import CanBusError, CanCodecError
    from lineloc.links.hostlink import HostlinkError
    from lineloc.links.serial_link import SerialLinkError

    link = _open(args)
    try:
        return body(link)
    except TimeoutError as exc:
        raise UserError(f"no answer from the robot over {link.name}: {exc} (is the firmware "
                        "running, and is this its port?)") from exc
    except (SerialLinkError, CanBusError, CanCodecError, HostlinkError) as exc:
        raise UserError(str(exc)) from exc
    finally:
        link.close()


# --- text --------------------------------------------------------------------------------------


def state_text(state: int, reasons: int) -> str:
    """`LOST (COMMAND)`, `TRACKING`."""
    from lineloc.links import hostlink as hl

    why = [n for b, n in hl.INTEG_REASON_NAMES.items() if reasons & b]
    name = hl.INTEG_STATE_NAMES.get(state, f"state {state}")
    return f"{name} ({', '.join(why)})" if why else name


def search_text(s: Seen) -> str:
    from lineloc.links import hostlink as hl

    text = f"search {hl.RELOC_STATUS_NAMES.get(s.reloc_status, str(s.reloc_status))}"
    if s.reloc_status == 5:  # REFUSED
        text += f" ({hl.RELOC_REASON_NAMES.get(s.reloc_reason, str(s.reloc_reason))})"
    if s.n_hyp:
        text += f", {s.n_hyp} hypotheses (best {s.best_score:.2f}, second {s.second_score:.2f})"
    return text


def pose_text(p: tuple[float, float, float]) -> str:
    return (f"x={p[0]:.3f} m  y={p[1]:.3f} m  theta={p[2]:.4f} rad "
            f"({math.degrees(p[2]):.2f} deg)")


def seen_text(s: Seen) -> str:
    parts = [state_text(s.state, s.reasons), search_text(s)]
    if s.explained_share >= 0.0:
        parts.append(f"explained {s.explained_share:.2f}")
    if s.pose is not None:
        parts.append(f"pose {pose_text(s.pose)}")
    if s.sigma is not None:
        parts.append(f"sigma_xy {s.sigma[0]:.3f} m  sigma_theta {s.sigma[1]:.4f} rad")
    return "; ".join(parts)


def _refused(what: str, ack: Ack, set_pose: bool) -> UserError:
    from lineloc.links import hostlink as hl

    why = ""
    if set_pose and ack.detail:
        why = f": {hl.CMD_ARG_NAMES.get(ack.detail, f'argument {ack.detail}')} not accepted"
        why += " (not a finite number)" if ack.result == -3 else " (out of range)"
    elif not set_pose and ack.detail:
        why = f": {hl.CMD_WHY_NAMES.get(ack.detail, f'reason {ack.detail}')}"
    elif ack.result == -12:
        why = ": the robot does not know this command (an older firmware?)"
    return UserError(f"{what} refused by the robot: {_status(ack.result)}{why}")


# --- actions -----------------------------------------------------------------------------------


def _sigma_theta(args: argparse.Namespace) -> float:
    if args.sigma_theta is not None:
        return float(args.sigma_theta)
    deg = SIGMA_THETA_DEFAULT_DEG if args.sigma_theta_deg is None else args.sigma_theta_deg
    return math.radians(float(deg))


def check_pose(pose: tuple[float, float, float], sigma_xy_m: float, sigma_theta_rad: float,
               can: bool) -> None:
    """UsageError (nothing sent) for a value the robot would refuse, or that CAN cannot carry."""
    from lineloc.links import can as lcan

    names = ("X", "Y", "THETA", "--sigma-xy", "--sigma-theta")
    for name, v in zip(names, (*pose, sigma_xy_m, sigma_theta_rad), strict=True):
        if not math.isfinite(v):
            raise UsageError(f"{name} {v}: not a finite number; nothing sent")
    for name, v in zip(("X", "Y"), pose[:2], strict=True):
        if abs(v) > MAX_POSE_M:
            raise UsageError(f"{name} {v:g} m: the robot takes |{name}| <= {MAX_POSE_M:g} m; "
                             "nothing sent")
    lo_xy, hi_xy = lcan.CAN_SIGMA_XY_RANGE_M if can else (0.0, MAX_SIGMA_XY_M)
    lo_th, hi_th = lcan.CAN_SIGMA_THETA_RANGE_RAD if can else (0.0, MAX_SIGMA_THETA_RAD)
    over = " over CAN" if can else ""
    if not (sigma_xy_m > 0.0 and lo_xy <= sigma_xy_m <= hi_xy):
        raise UsageError(f"--sigma-xy {sigma_xy_m:g} m: must be > 0 and in [{lo_xy:g}, "
                         f"{hi_xy:g}] m{over}; nothing sent")
    if not (sigma_theta_rad > 0.0 and lo_th <= sigma_theta_rad <= hi_th):
        raise UsageError(f"--sigma-theta {sigma_theta_rad:g} rad: must be > 0 and in "
                         f"[{lo_th:g}, {hi_th:.6g}] rad{over}; nothing sent")


def run_set(args: argparse.Namespace) -> int:
    theta = math.radians(args.theta) if args.deg else float(args.theta)
    pose = (float(args.x), float(args.y), theta)
    sxy, sth = float(args.sigma_xy), _sigma_theta(args)
    can = chosen(args) == "can"
    if not args.no_check:
        check_pose(pose, sxy, sth, can)
    elif can and not all(math.isfinite(v) for v in (*pose, sxy, sth)):
        raise UsageError("CAN carries no NaN or infinity (its pose signals are integers); "
                         "nothing sent")

    def body(link: CommandLink) -> int:
        ack = link.set_pose(pose, sxy, sth)
        if ack.result != 0:
            raise _refused("pose", ack, set_pose=True)
        print(f"pose accepted by the robot: {pose_text(pose)}, sigma_xy {sxy:g} m, "
              f"sigma_theta {sth:.4g} rad ({math.degrees(sth):.3g} deg)")
        if args.no_wait:
            return 0
        seen = link.watch(EFFECT_WAIT_S, lambda s: s.pose_set)
        if seen is None:
            print(f"warning: no telemetry showed the pose taking effect within {EFFECT_WAIT_S:g} s "
                  "(app.telemetry 0 on the hostlink, or no cycle ran)", file=sys.stderr)
            return 0
        print(f"took effect: {seen_text(seen)}")
        return 0

    return _with_link(args, body)


def run_relocalize(args: argparse.Namespace) -> int:
    if args.wait < 0 or not math.isfinite(args.wait):
        raise UsageError(f"--wait must be >= 0 seconds, not {args.wait:g}")
    chosen(args)

    def body(link: CommandLink) -> int:
        from lineloc.links import hostlink as hl

        ack = link.relocalize()
        if ack.result != 0:
            raise _refused("relocalize", ack, set_pose=False)
        print(f"relocalization started: {hl.INTEG_STATE_NAMES.get(ack.state, ack.state)}, "
              f"search {hl.RELOC_STATUS_NAMES.get(ack.reloc_status, ack.reloc_status)}")
        if args.wait <= 0:
            seen = link.watch(EFFECT_WAIT_S, lambda s: s.state == hl.INTEG_LOST)
            if seen is not None:
                print(f"now: {seen_text(seen)}")
            return 0
        last: list[tuple[int, int, int]] = []

        def each(s: Seen) -> None:
            key = (s.state, s.reloc_status, s.n_hyp)
            if not last or last[-1] != key:
                last.append(key)
                print(f"  {seen_text(s)}")

        found = link.watch(args.wait, lambda s: s.reloc_found or s.state != hl.INTEG_LOST, each)
        if found is None:
            raise UserError(f"no pose found within {args.wait:g} s (the search goes on on the "
                            "robot; drive it a little, or set the pose: lineloc pose set)")
        print(f"found: {seen_text(found)}")
        return 0

    return _with_link(args, body)


def run_show(args: argparse.Namespace) -> int:
    if args.count < 1:
        raise UsageError(f"--count must be >= 1, not {args.count}")
    chosen(args)

    def body(link: CommandLink) -> int:
        n = 0

        def each(s: Seen) -> None:
            nonlocal n
            n += 1
            print(seen_text(s))

        link.watch(SHOW_WAIT_S + 0.1 * args.count, lambda s: n >= args.count, each)
        if n == 0:
            raise UserError(f"no integrity telemetry from the robot over {link.name} within "
                            f"{SHOW_WAIT_S:g} s (app.telemetry 0 on the hostlink? an older "
                            "firmware?)")
        return 0

    return _with_link(args, body)
