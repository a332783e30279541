"""`lineloc can monitor` on the real SIL firmware's CAN (python-can slcan on its pty).

The firmware is started at a known pose (--set app.x0_m/y0_m/theta0_rad; the encoders of a free
run read 0, so the pose stays there): the decoded signals are checked against that pose, and
every line's signals against a decode of its own data bytes done here by hand from the bit
layout in docs/protocol/can.md (not with cantools).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from lineloc.cli.can_cmd import format_frame
from lineloc.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
FW = Path(os.environ.get("LINELOC_FW", str(ROOT / "build" / "fw" / "posix" / "lineloc-fw")))
X0_M, Y0_M, THETA0_RAD = 1.5, -2.25, 0.5

LINE = re.compile(r"^\s*(\d+\.\d{6})  ([0-9A-F]{3})  \[(\d)\] ((?:[0-9A-F]{2} ?)*)  (\S+)  (.*)$")
SIGNAL = re.compile(r"(\w+)=(-?[0-9.e+-]+)(?: (\S+))?")

needs_fw = pytest.mark.skipif(not os.access(FW, os.X_OK),
                              reason=f"lineloc-fw not built at {FW} (make fw-posix; LINELOC_FW)")


@pytest.fixture
def can_pty(tmp_path: Path) -> Iterator[Path]:
    link = tmp_path / "can.pty"
    p = subprocess.Popen(
        [str(FW), "--can", f"slcan-pty:{link}", "--set", f"app.x0_m={X0_M}",
         "--set", f"app.y0_m={Y0_M}", "--set", f"app.theta0_rad={THETA0_RAD}"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 10.0
        while not link.exists():
            assert p.poll() is None and time.monotonic() < end, p.communicate()[1]
            time.sleep(0.01)
        yield link
    finally:
        p.terminate()
        err = p.communicate(timeout=10)[1].decode(errors="replace")
        assert p.returncode == 128 + 15, err
        assert "AddressSanitizer" not in err and "runtime error" not in err, err


def cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except SystemExit as exc:
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


def _bits(v: int, lo: int, n: int, signed: bool = False) -> int:
    x = (v >> lo) & ((1 << n) - 1)
    return x - (1 << n) if signed and x >> (n - 1) else x


def by_hand(frame_id: int, data: bytes) -> dict[str, float]:
    """docs/protocol/can.md bit tables (Intel order: bit k of the little-endian integer)."""
    v = int.from_bytes(data, "little")
    if frame_id == 0x180:
        return {"PoseX": _bits(v, 0, 20, True) * 0.001, "PoseY": _bits(v, 20, 20, True) * 0.001,
                "PoseTheta": _bits(v, 40, 16, True) * 0.0001, "Counter": _bits(v, 56, 8)}
    if frame_id == 0x181:
        return {"SigmaX": _bits(v, 0, 12) * 0.001, "SigmaY": _bits(v, 12, 12) * 0.001,
                "SigmaTheta": _bits(v, 24, 12) * 0.001, "CorrXY": _bits(v, 36, 8, True) * 0.01,
                "CorrXTheta": _bits(v, 44, 8, True) * 0.01,
                "CorrYTheta": _bits(v, 52, 8, True) * 0.01, "Counter": _bits(v, 60, 4)}
    if frame_id == 0x182:
        names = ["HealthEkfInit", "HealthLrfOk", "HealthHeadingOk", "HealthOdomOk",
                 "HealthConfigDefaults", "HealthLost", "HealthRestartPending", "HealthDegraded"]
        out: dict[str, float] = {n: _bits(v, i, 1) for i, n in enumerate(names)}
        out.update(Counter=_bits(v, 8, 8), HeadingFused=_bits(v, 16, 16),
                   HeadingRejected=_bits(v, 32, 16), LinesFused=_bits(v, 48, 8),
                   LrfErrors=_bits(v, 56, 8))
        return out
    if frame_id == 0x183:
        bits = ["PoseSet", "ReasonUnexplained", "ReasonNis", "ReasonHeading", "ReasonCov",
                "ReasonCommand", "ReasonStart", "ReasonRecovered", "RelocFound"]
        out = {"IntegState": _bits(v, 0, 2), "RelocStatus": _bits(v, 2, 3),
               "RelocReason": _bits(v, 5, 2)}
        out.update({n: _bits(v, 7 + i, 1) for i, n in enumerate(bits)})
        out.update(NHyp=_bits(v, 16, 7), ReasonBlind=_bits(v, 23, 1),
                   BestScore=_bits(v, 24, 8, True) * 0.01,
                   SecondScore=_bits(v, 32, 8, True) * 0.01,
                   ExplainedShare=_bits(v, 40, 8, True) * 0.01, BadTime=_bits(v, 48, 8) * 0.1,
                   Counter=_bits(v, 56, 8))
        return out
    raise AssertionError(f"no hand decode for 0x{frame_id:X}")


def parse(out: str) -> tuple[list[tuple[float, int, bytes, str, dict[str, tuple[float, str]]]],
                             list[str]]:
    frames, rest = [], []
    for line in out.splitlines():
        m = LINE.match(line)
        if not m:
            rest.append(line)
            continue
        t, fid, dlc, hexdata, name, sigs = m.groups()
        data = bytes.fromhex(hexdata)
        assert len(data) == int(dlc)
        signals = {s: (float(v), u or "") for s, v, u in SIGNAL.findall(sigs)}
        frames.append((float(t), int(fid, 16), data, name, signals))
    return frames, rest


@needs_fw
def test_monitor_decodes_the_firmwares_pose_and_status_for_one_second(can_pty: Path) -> None:
    rc, out, err = cli("can", "monitor", "-i", "slcan", "-c", str(can_pty), "--duration", "1")
    assert rc == 0, err
    frames, rest = parse(out)
    names = {0x180: "LocalizerPose", 0x181: "LocalizerPoseCov", 0x182: "LocalizerStatus",
             0x183: "LocalizerIntegrity"}
    per_id = {i: [f for f in frames if f[1] == i] for i in names}
    assert {f[1] for f in frames} == set(names)  # nothing else on this bus
    for fid, fs in per_id.items():
        assert 8 <= len(fs) <= 11, (fid, len(fs))  # 10 Hz (docs/protocol/can.md)
        for _, _, data, name, signals in fs:
            assert name == names[fid]
            hand = by_hand(fid, data)
            assert set(signals) == set(hand)
            for sname, (v, _) in signals.items():
                assert v == pytest.approx(hand[sname], abs=1e-9), (name, sname)
    pose = per_id[0x180]
    for _, _, _, _, s in pose:
        assert s["PoseX"] == (pytest.approx(X0_M), "m") and s["PoseY"] == (pytest.approx(Y0_M), "m")
        assert s["PoseTheta"] == (pytest.approx(THETA0_RAD), "rad")
    counters = [int(f[4]["Counter"][0]) for f in pose]
    assert all((b - a) % 256 == 1 for a, b in zip(counters, counters[1:], strict=False))
    for f in per_id[0x181]:
        s = f[4]
        assert s["SigmaX"][1] == "m" and 0.04 < s["SigmaX"][0] < 0.2  # ekf.init_sigma_xy_m 0.05
    for f in per_id[0x182]:
        s = f[4]
        assert s["HealthEkfInit"][0] == 1 and s["HealthLost"][0] == 0
    for f in per_id[0x183]:  # a known start pose, no LRF: TRACKING, no search, no scan yet
        s = f[4]
        assert s["IntegState"] == (0, "(TRACKING)") and s["RelocStatus"] == (0, "(IDLE)")
        assert s["ExplainedShare"][0] == -1.0
    times = [f[0] for f in frames]
    assert times[0] == 0.0 and times == sorted(times) and times[-1] < 1.0
    # the summary: total, then one row per id with its rate
    # the summary: the frames counted and the time the monitor ran (at least the 1 s asked for;
    # how much longer depends on the machine's load, not on the monitor)
    m = re.fullmatch(rf"--- {len(frames)} frames in (\d+\.\d+) s", rest[0])
    assert m and float(m.group(1)) >= 1.0, rest[0]
    elapsed = float(m.group(1))
    assert rest[1].split() == ["id", "name", "frames", "rate/s"]
    rows = {r.split()[0]: r.split() for r in rest[2:]}
    assert set(rows) == {"180", "181", "182", "183"}
    for fid in names:
        r = rows[f"{fid:03X}"]
        assert r[1] == names[fid] and int(r[2]) == len(per_id[fid])
        # the rate is (n - 1) over the id's own first-to-last span (can_cmd._summary), from the
        # frames' printed times; the firmware's free-running rate is the machine's business: no
        # verdict on it (issue 15)
        ts = [f[0] for f in per_id[fid]]
        assert float(r[3]) == pytest.approx((len(ts) - 1) / (ts[-1] - ts[0]), abs=0.06)
    assert elapsed >= times[-1]


@needs_fw
def test_monitor_count_and_raw(can_pty: Path) -> None:
    rc, out, err = cli("can", "monitor", "-i", "slcan", "-c", str(can_pty), "--count", "4",
                       "--raw")
    assert rc == 0, err
    frames, rest = parse(out)
    assert len(frames) == 4 and rest[0].startswith("--- 4 frames in ")
    for _, fid, data, _, signals in frames:
        v = int.from_bytes(data, "little")
        if fid == 0x180:  # raw wire integers: 1 mm and 0.1 mrad steps, no unit
            assert signals["PoseX"] == (X0_M * 1000, "")
            assert signals["PoseY"] == (Y0_M * 1000, "")
            assert signals["PoseTheta"] == (THETA0_RAD * 10000, "")
            assert signals["Counter"][0] == _bits(v, 56, 8)


def test_unknown_short_and_extended_frames_are_shown_raw() -> None:
    line, name = format_frame(1.25, 0x123, bytes([1, 2, 0xAB]))
    assert name == "?" and line == "  1.250000  123  [3] 01 02 AB  ?  (unknown id)"
    line, name = format_frame(0.0, 0x180, bytes(4))
    assert name == "?" and "LocalizerPose?  (4 bytes, the DBC says 8)" in line
    line, name = format_frame(0.0, 0x180, bytes(8), extended=True)
    assert name == "?" and "00000180  [8]" in line and "extended id" in line
    line, name = format_frame(0.0, 0x100, bytes.fromhex("8813920A07640064"))
    # CameraHeading by hand: Heading s16 0.0001 rad = 0x1388 = 5000 -> 0.5 rad; HeadingVar u16
    # 1e-5 = 0x0A92 = 2706 -> 0.02706; Counter 7; SampleAge 0x0064 = 100 ms; Quality 0x64 = 100
    assert name == "CameraHeading"
    assert line == ("  0.000000  100  [8] 88 13 92 0A 07 64 00 64  CameraHeading  "
                    "Heading=0.5000 rad  HeadingVar=0.02706 rad2  Counter=7  SampleAge=100 ms  "
                    "Quality=100 %")
    # a float32 signal: ParamValue bytes 4..7 = 0x411F0000 = 9.9375
    line, _ = format_frame(0.0, 0x610, bytes.fromhex("1101010000001F41"))
    assert line.endswith("ParamRequest  ParamOp=1 (SET)  ParamSeq=1  ParamId=257  "
                         "ParamValue=9.9375")  # a named value shows its DBC name


def test_empty_bus_summary_and_usage_errors() -> None:
    rc, out, err = cli("can", "monitor", "-i", "virtual", "-c", "lloc-test-empty",
                       "--duration", "0.2")
    assert rc == 0, err
    m = re.fullmatch(r"--- 0 frames in (\d+\.\d+) s\n", out)
    assert m and float(m.group(1)) >= 0.2, out
    rc, _, err = cli("can", "monitor", "--count", "0")
    assert rc == 2 and "--count must be positive" in err
    rc, _, err = cli("can", "monitor", "-i", "slcan", "-c", "/nonexistent/pty", "--count", "1")
    assert rc == 1 and err.startswith("error: cannot open CAN bus slcan:/nonexistent/pty")
    rc, out, _ = cli("can", "monitor", "--help")
    assert rc == 0
    for opt in ("--interface", "--channel", "--bitrate", "--count", "--duration", "--raw"):
        assert opt in out


def test_documented_cantools_monitor_flags_exist() -> None:
    """docs/protocol/can.md shows `python -m cantools monitor ...` as the alternative: every flag
    it uses must be one cantools' own --help lists."""
    doc = (ROOT / "docs" / "protocol" / "can.md").read_text()
    cmds = re.findall(r"^(?:\$ )?((?:python -m )?cantools monitor .*)$", doc, flags=re.M)
    assert cmds, "no cantools monitor example in docs/protocol/can.md"
    r = subprocess.run([sys.executable, "-m", "cantools", "monitor", "--help"],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    for cmd in cmds:
        for tok in shlex.split(cmd):
            if tok.startswith("-"):
                flag = tok.split("=")[0]
                assert re.search(rf"(^|[\s,\[]){re.escape(flag)}([\s,=\]]|$)", r.stdout,
                                 flags=re.M), (flag, cmd)
        assert "firmware/can/lineloc.dbc" in cmd
