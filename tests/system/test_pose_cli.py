"""`lineloc pose set|show` and `lineloc relocalize` against the real SIL firmware (lineloc-fw,
free running: encoders 0, no LRF) over the hostlink pty and over CAN through python-can's slcan
interface on the firmware's slcan pty.

Truth is the firmware's own telemetry, read here independently of the CLI: after `pose set`
the next hostlink INTEG carries the POSE_SET flag and POSE the pose that was set (a free run
does not move); after `relocalize` (with a map given) INTEG says LOST with the reason COMMAND.
Bad input is refused twice over: by the CLI before anything is sent (exit 2), and, sent anyway
(--no-check, or raw CAN frames), by the firmware with the argument named (exit 1).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from lineloc.cli.main import main
from lineloc.links import hostlink as hl

ROOT = Path(__file__).resolve().parents[2]
FW = Path(os.environ.get("LINELOC_FW", str(ROOT / "build" / "fw" / "posix" / "lineloc-fw")))
needs_fw = pytest.mark.skipif(not os.access(FW, os.X_OK),
                              reason=f"lineloc-fw not built at {FW} (make fw-posix; LINELOC_FW)")
POSE_TOL_M = 1e-6  # float32 of the set pose: a free run does not move
THETA_TOL_RAD = 1e-6
CAN_TOL_M = 0.0005  # half a millimetre: the CAN pose signals' LSB
CAN_TOL_RAD = 0.00005
# Waits are counted in the firmware's own cycles (its telemetry), never in seconds; the wall
# clock only stops a test whose firmware died or hangs, so a busy machine changes no verdict.
CYCLES = 30  # a command takes effect at the next cycle: 30 are plenty
STUCK_S = 120.0  # liveness backstop only
CMD_TIMEOUT = "30"  # the CLI's own --timeout: it returns as soon as the robot answers


def wait_for_paths(proc: subprocess.Popen[bytes], *paths: Path) -> None:
    """Until the firmware has made its ptys (it dies: the test fails with its stderr)."""
    end = time.monotonic() + STUCK_S
    while not all(p.exists() for p in paths):
        if proc.poll() is not None or time.monotonic() > end:
            raise AssertionError(f"lineloc-fw did not come up: {proc.communicate()[1]!r}")
        time.sleep(0.01)


def room_map(path: Path) -> Path:
    """A 5 m x 4 m rectangular room as a firmware map file (its walls surveyed to 1 cm)."""
    from lineloc.mapfile import write_map
    from lineloc.match import Matcher

    mt = Matcher(double=False)
    c = [(-2.5, -2.0), (2.5, -2.0), (2.5, 2.0), (-2.5, 2.0)]
    rows = [mt.survey_segment(c[i], c[(i + 1) % 4], 0.01, math.radians(0.2)) for i in range(4)]
    return write_map(path, rows, "test room 5 m x 4 m")


class Firmware:
    """lineloc-fw running free with a hostlink pty and an slcan pty in one directory."""

    def __init__(self, d: Path, *extra: str) -> None:
        self.hl = d / "hl.pty"
        self.can = d / "can.pty"
        self.p = subprocess.Popen(
            [str(FW), "--hostlink-pty", str(self.hl), "--can", f"slcan-pty:{self.can}", *extra],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        wait_for_paths(self.p, self.hl, self.can)

    def stop(self) -> None:
        self.p.terminate()
        err = self.p.communicate(timeout=10)[1].decode(errors="replace")
        assert self.p.returncode == 128 + 15, err
        assert "AddressSanitizer" not in err and "runtime error" not in err, err

    @property
    def hostlink(self) -> list[str]:
        return ["-p", str(self.hl)]

    @property
    def bus(self) -> list[str]:
        return ["-i", "slcan", "-c", str(self.can)]

    def integ(self, until: object = None) -> tuple[hl.Integ, hl.Pose]:
        """The next INTEG (and its cycle's POSE) from the hostlink for which until(integ) holds
        (any one when until is None), within CYCLES of the firmware's cycles."""
        from lineloc.links.serial_link import HostlinkClient, open_serial

        port = open_serial(str(self.hl))
        try:
            client = HostlinkClient(port)
            pose: hl.Pose | None = None
            cycles = 0
            end = time.monotonic() + STUCK_S
            while cycles < CYCLES and time.monotonic() < end:
                for m in client.read_messages(0.05):
                    if isinstance(m, hl.Pose):
                        pose = m
                    elif isinstance(m, hl.Integ) and pose is not None and pose.t_us == m.t_us:
                        cycles += 1
                        if until is None or until(m):  # type: ignore[operator]
                            return m, pose
            raise AssertionError(f"no matching INTEG in {cycles} cycles of the firmware")
        finally:
            port.close()


@pytest.fixture
def fw(tmp_path: Path) -> Iterator[Firmware]:
    f = Firmware(tmp_path)
    try:
        yield f
    finally:
        f.stop()


@pytest.fixture
def fw_map(tmp_path: Path) -> Iterator[Firmware]:
    f = Firmware(tmp_path, "--set", "loc.map_source=1", "--map", str(room_map(tmp_path / "m.txt")))
    try:
        yield f
    finally:
        f.stop()


def cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except SystemExit as exc:
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


# --- hostlink ------------------------------------------------------------------------------------


@needs_fw
def test_pose_set_over_hostlink_takes_effect(fw: Firmware) -> None:
    rc, out, err = cli("pose", "set", "1.5", "-2.25", "30", "--deg", "--sigma-xy", "0.2",
                       "--sigma-theta", "0.1", *fw.hostlink)
    assert rc == 0, err
    assert out.startswith("pose accepted by the robot: x=1.500 m  y=-2.250 m  theta=0.5236 rad")
    assert "took effect: DEGRADED (RECOVERED)" in out
    g, p = fw.integ()
    assert g.poses_set == 1 and g.state == hl.INTEG_DEGRADED
    assert g.reasons & (1 << 6)  # RECOVERED: a new pose not yet confirmed by scans
    assert p.x_m == pytest.approx(1.5, abs=POSE_TOL_M)
    assert p.y_m == pytest.approx(-2.25, abs=POSE_TOL_M)
    assert p.theta_rad == pytest.approx(math.radians(30), abs=THETA_TOL_RAD)
    assert p.p_xx_m2 == pytest.approx(0.04, rel=0.05)  # --sigma-xy 0.2
    assert p.p_tt_rad2 == pytest.approx(0.01, rel=0.05)  # --sigma-theta 0.1
    # the flag is for the cycle that took the pose only; show reports the state
    assert not g.flags & hl.LOC_F_POSE_SET
    rc, out, err = cli("pose", "show", *fw.hostlink)
    assert rc == 0, err
    assert out.startswith("DEGRADED (RECOVERED); search IDLE;") and "x=1.500 m" in out


@needs_fw
def test_pose_set_bad_input_refused_here_and_by_the_robot(fw: Firmware) -> None:
    cases = [
        (["1", "2", "0.5", "--sigma-xy", "0"], "--sigma-xy 0 m: must be > 0"),
        (["1", "2", "0.5", "--sigma-xy", "-0.1"], "--sigma-xy -0.1 m: must be > 0"),
        (["1", "2", "0.5", "--sigma-theta", "3.5"], "--sigma-theta 3.5 rad: must be > 0"),
        (["1", "2", "0.5", "--sigma-theta-deg", "-1"], "--sigma-theta -0.0174533 rad"),
        (["nan", "2", "0.5"], "X nan: not a finite number"),
        (["1", "inf", "0.5"], "Y inf: not a finite number"),
        (["600", "2", "0.5"], "X 600 m: the robot takes |X| <= 500 m"),
    ]
    for argv, msg in cases:
        rc, out, err = cli("pose", "set", *argv, *fw.hostlink)
        assert rc == 2, (argv, out, err)
        assert err.startswith("error: ") and msg in err and "nothing sent" in err, (argv, err)
    # sent anyway: the firmware refuses, naming the argument
    robot = [
        (["nan", "0", "0"], "ERR_NONFINITE: x not accepted (not a finite number)"),
        (["0", "0", "nan"], "ERR_NONFINITE: theta not accepted"),
        (["0", "0", "0", "--sigma-xy", "0"], "ERR_RANGE: sigma_xy not accepted (out of range)"),
        (["0", "0", "0", "--sigma-theta", "-1"], "ERR_RANGE: sigma_theta not accepted"),
        (["0", "501", "0"], "ERR_RANGE: y not accepted (out of range)"),
    ]
    for argv, msg in robot:
        rc, out, err = cli("pose", "set", *argv, "--no-check", *fw.hostlink)
        assert rc == 1, (argv, out, err)
        assert err.startswith("error: pose refused by the robot: ") and msg in err, (argv, err)
    g, _ = fw.integ()
    assert g.poses_set == 0  # nothing was taken
    # negative numbers are values, not options
    rc, out, err = cli("pose", "set", "-1.25", "-0.5", "-3", *fw.hostlink)
    assert rc == 0, err
    _, p = fw.integ()
    assert (p.x_m, p.y_m) == (pytest.approx(-1.25), pytest.approx(-0.5))
    assert p.theta_rad == pytest.approx(-3.0, abs=THETA_TOL_RAD)


@needs_fw
def test_relocalize_without_a_map_is_refused(fw: Firmware) -> None:
    rc, out, err = cli("relocalize", *fw.hostlink)
    assert rc == 1, out
    assert err.startswith("error: relocalize refused by the robot: ERR_STATE: the robot has no map")
    g, _ = fw.integ()
    assert g.state == hl.INTEG_TRACKING and g.lost == 0


@needs_fw
def test_relocalize_over_hostlink_goes_lost_with_reason_command(fw_map: Firmware) -> None:
    g, _ = fw_map.integ()
    assert g.state == hl.INTEG_TRACKING
    rc, out, err = cli("relocalize", *fw_map.hostlink)
    assert rc == 0, err
    assert out.startswith("relocalization started: LOST")
    assert "now: LOST (COMMAND)" in out
    g, p = fw_map.integ()
    assert g.state == hl.INTEG_LOST and g.reasons & (1 << 4)  # COMMAND
    assert g.flags & hl.LOC_F_LOST and g.lost == 1
    assert math.sqrt(p.p_xx_m2) == pytest.approx(10.0, rel=1e-3)  # integ.lost_sigma_xy_m
    # no scans in a free run: the search cannot find a pose, --wait says so
    rc, out, err = cli("relocalize", "--wait", "0.5", *fw_map.hostlink)
    assert rc == 1 and "no pose found within 0.5 s" in err, (out, err)
    # a pose from the host ends it
    rc, out, err = cli("pose", "set", "0", "0", "0", *fw_map.hostlink)
    assert rc == 0, err
    g, _ = fw_map.integ()
    assert g.state == hl.INTEG_DEGRADED and g.poses_set == 1


@needs_fw
def test_unknown_start_is_lost_until_a_pose_comes(tmp_path: Path) -> None:
    """--set loc.start_unknown=1 before loc.map_source=1 (the posix port retries a --set refused
    by a rule over several parameters): the localizer starts LOST, reason START."""
    f = Firmware(tmp_path, "--set", "loc.start_unknown=1", "--set", "loc.map_source=1",
                 "--map", str(room_map(tmp_path / "m.txt")))
    try:
        g, _ = f.integ()
        assert g.state == hl.INTEG_LOST and g.reasons & (1 << 5)  # START
        rc, out, err = cli("pose", "show", *f.hostlink)
        assert rc == 0 and out.startswith("LOST (START); search SEARCHING"), (out, err)
        rc, out, err = cli("pose", "set", "1", "0.5", "0", *f.hostlink)
        assert rc == 0 and "took effect: DEGRADED (RECOVERED)" in out, err
    finally:
        f.stop()


@needs_fw
def test_a_set_that_stays_refused_still_stops_the_firmware(tmp_path: Path) -> None:
    r = subprocess.run([str(FW), "--set", "loc.start_unknown=1", "--plant", "stdio"],
                       stdin=subprocess.DEVNULL, capture_output=True, timeout=30, check=False)
    assert r.returncode == 2
    assert "--set loc.start_unknown=1: parameter 'loc.start_unknown': out of range, refused" in (
        r.stderr.decode())


# --- CAN (slcan over the firmware's pty) --------------------------------------------------------


@needs_fw
def test_pose_set_over_can_takes_effect(fw: Firmware) -> None:
    rc, out, err = cli("pose", "set", "0.5", "0.25", "-0.1", "--sigma-xy", "0.3", *fw.bus)
    assert rc == 0, err
    assert "took effect: DEGRADED (RECOVERED)" in out
    assert "x=0.500 m  y=0.250 m  theta=-0.1000 rad" in out  # from LocalizerPose
    # the hostlink telemetry agrees (the CAN pose signals are 1 mm / 0.1 mrad)
    g, p = fw.integ()
    assert g.poses_set == 1
    assert p.x_m == pytest.approx(0.5, abs=CAN_TOL_M)
    assert p.y_m == pytest.approx(0.25, abs=CAN_TOL_M)
    assert p.theta_rad == pytest.approx(-0.1, abs=CAN_TOL_RAD)
    assert math.sqrt(p.p_xx_m2) == pytest.approx(0.3, abs=0.001)  # SetPoseSigma 1 mm steps
    rc, out, err = cli("pose", "show", *fw.bus)
    assert rc == 0 and out.startswith("DEGRADED (RECOVERED)"), err


@needs_fw
def test_relocalize_over_can(fw_map: Firmware) -> None:
    rc, out, err = cli("relocalize", *fw_map.bus)
    assert rc == 0, err
    assert out.startswith("relocalization started: LOST") and "now: LOST (COMMAND)" in out
    g, _ = fw_map.integ()
    assert g.state == hl.INTEG_LOST and g.reasons & (1 << 4)


@needs_fw
def test_raw_can_commands_refused_with_the_argument(fw: Firmware) -> None:
    """Frames the CLI would never send: the firmware's own checks answer them."""
    can = pytest.importorskip("can")
    with can.Bus(interface="slcan", channel=str(fw.can), bitrate=500000,
                 sleep_after_open=0) as bus:
        def ack(data: bytes, fid: int) -> dict[str, int]:
            """The LocalizerCommandAck within CYCLES of the firmware's cycles (its 0x183
            LocalizerIntegrity comes once a cycle)."""
            bus.send(can.Message(arbitration_id=fid, is_extended_id=False, data=data))
            cycles = 0
            end = time.monotonic() + STUCK_S
            while cycles < CYCLES and time.monotonic() < end:
                m = bus.recv(timeout=0.1)
                if m is not None and m.arbitration_id == 0x183:
                    cycles += 1
                if m is not None and m.arbitration_id == 0x615:
                    v = int.from_bytes(m.data, "little")  # docs/protocol/can.md, by hand
                    return {"kind": v & 0xF, "seq": (v >> 4) & 0xF,
                            "result": ((v >> 8) & 0xFF) - (256 if (v >> 15) & 1 else 0),
                            "detail": (v >> 16) & 0xFF, "state": (v >> 24) & 0x3}
            raise AssertionError("no LocalizerCommandAck")

        # SetPoseSigma with SigmaXY raw 0, CmdSeq 3
        a = ack(((500 << 16) | (3 << 32)).to_bytes(8, "little"), 0x613)
        assert a == {"kind": 2, "seq": 3, "result": -2, "detail": 4, "state": 0}
        # SetPose with PoseTheta raw 31417 (beyond pi), CmdSeq 4
        a = ack(((31417 << 40) | (4 << 56)).to_bytes(8, "little"), 0x612)
        assert a == {"kind": 1, "seq": 4, "result": -2, "detail": 3, "state": 0}
        # SetPose x = 510 m (raw 510000, in the signal's range, beyond what the robot takes)
        a = ack((510000 | (5 << 56)).to_bytes(8, "little"), 0x612)
        assert a == {"kind": 1, "seq": 5, "result": -2, "detail": 1, "state": 0}
    g, _ = fw.integ()
    assert g.poses_set == 0


def _af_can_error() -> str | None:
    if not hasattr(socket, "AF_CAN"):
        return "python has no AF_CAN"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as e:
        return f"this kernel has no AF_CAN (errno {e.errno}: {e.strerror})"
    s.close()
    return None


@needs_fw
@pytest.mark.skipif(_af_can_error() is not None or not Path("/sys/class/net/vcan0").exists(),
                    reason="needs SocketCAN and a vcan0 interface: "
                    f"{_af_can_error() or 'no vcan0'}")
def test_pose_set_over_socketcan(tmp_path: Path) -> None:
    hlp = tmp_path / "hl.pty"
    p = subprocess.Popen([str(FW), "--hostlink-pty", str(hlp), "--can", "socketcan:vcan0"],
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    try:
        wait_for_paths(p, hlp)
        rc, out, err = cli("pose", "set", "1", "1", "0", "-i", "socketcan", "-c", "vcan0")
        assert rc == 0 and "took effect" in out, err
    finally:
        p.terminate()
        p.communicate(timeout=10)


# --- a robot of another hostlink version ------------------------------------------------------


def test_a_version_1_robot_is_named_not_timed_out() -> None:
    """A robot whose frames carry hostlink version 1: the commands say so instead of timing out."""
    master, slave = os.openpty()
    stop = threading.Event()
    tick = hl.Ticks(1, 2, 3).pack()

    def robot() -> None:
        seq = 0
        while not stop.is_set():
            os.write(master, hl.encode_frame(hl.Ticks.TYPE, seq, tick, version=1))
            seq += 1
            time.sleep(0.02)

    t = threading.Thread(target=robot, daemon=True)
    t.start()
    try:
        # a generous --timeout: the CLI says "version 1" as soon as such frames come
        rc, out, err = cli("pose", "set", "1", "2", "0", "--no-wait", "--timeout", CMD_TIMEOUT,
                           "-p", os.ttyname(slave))
        assert rc == 1, out
        assert "the robot speaks hostlink version 1, this lineloc speaks version 2" in err, err
        assert "update the firmware" in err
        rc, out, err = cli("config", "get", "ts_s", "--timeout", CMD_TIMEOUT, "-p",
                           os.ttyname(slave))
        assert rc == 1 and "hostlink version 1" in err, err
    finally:
        stop.set()
        t.join(timeout=2)
        os.close(master)
        os.close(slave)


def test_usage_errors() -> None:
    rc, _, err = cli("pose", "set", "1", "2", "0")
    assert rc == 2 and "no transport: give --port PORT" in err
    rc, _, err = cli("pose", "set", "1", "2", "0", "-p", "x", "-i", "slcan")
    assert rc == 2 and "two transports" in err
    rc, _, err = cli("relocalize", "-p", "/nonexistent/pty")
    assert rc == 1 and err.startswith("error: cannot open hostlink port /nonexistent/pty")
    rc, _, err = cli("relocalize", "--wait", "-1", "-p", "x")
    assert rc == 2 and "--wait must be >= 0" in err
    rc, _, err = cli("pose", "set", "nan", "0", "0", "--no-check", "-i", "virtual")
    assert rc == 2 and "CAN carries no NaN" in err
    rc, _, err = cli("pose", "set", "0", "0", "0", "--sigma-xy", "70", "-i", "virtual",
                     "-c", "lloc-test-nothing")
    assert rc == 2 and "in [0.001, 65.535] m over CAN" in err
