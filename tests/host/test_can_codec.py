"""The CAN database and its Python codec: DBC sanity, generated C up to date, vectors, the scaling
rule (cantools' rounding, which the firmware's integer scaling reproduces: every tie, every raw
value), frames packed by hand from the bit layout, round trips (hypothesis), python-can virtual
bus."""

from __future__ import annotations

import argparse
import itertools
import math
import re
import struct
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lineloc.links import can as lcan

ROOT = Path(__file__).resolve().parents[2]
VEC_DIR = ROOT / "tests" / "vectors" / "can"
SCALE_H = ROOT / "firmware" / "drivers" / "include" / "lineloc" / "lineloc_can_scale.h"
MESSAGES = ("CameraHeading", "LocalizerPose", "LocalizerPoseCov", "LocalizerStatus",
            "LocalizerIntegrity", "ParamRequest", "ParamResponse", "LocalizerSetPose",
            "LocalizerSetPoseSigma", "LocalizerRelocalize", "LocalizerCommandAck")
_channel_ids = itertools.count()


def _msg(name: str):  # type: ignore[no-untyped-def]
    return lcan.load_db().get_message_by_name(name)


# --- the database itself ---------------------------------------------------------------------


def test_dbc_loads_with_documented_frames() -> None:
    db = lcan.load_db()
    assert sorted(m.name for m in db.messages) == sorted(MESSAGES)
    assert {n.name for n in db.nodes} == {"LOCALIZER", "CAMERA", "HOST"}
    ids = {m.name: m.frame_id for m in db.messages}
    assert ids == {"CameraHeading": lcan.ID_CAMERA_HEADING, "LocalizerPose": lcan.ID_POSE,
                   "LocalizerPoseCov": lcan.ID_POSE_COV, "LocalizerStatus": lcan.ID_STATUS,
                   "LocalizerIntegrity": lcan.ID_INTEGRITY,
                   "ParamRequest": lcan.ID_PARAM_REQUEST, "ParamResponse": lcan.ID_PARAM_RESPONSE,
                   "LocalizerSetPose": lcan.ID_SET_POSE,
                   "LocalizerSetPoseSigma": lcan.ID_SET_POSE_SIGMA,
                   "LocalizerRelocalize": lcan.ID_RELOCALIZE,
                   "LocalizerCommandAck": lcan.ID_CMD_ACK}
    for m in db.messages:
        assert not m.is_extended_frame and m.frame_id <= 0x7FF
        assert m.length == 8
        # every frame fits: the last bit of every little-endian signal is inside 8 bytes
        assert all(s.start + s.length <= 64 and s.byte_order == "little_endian"
                   for s in m.signals)
        assert m.comment, m.name
        assert all(s.comment for s in m.signals), m.name
        assert m.senders
    # the heading input outranks everything the localizer sends (lower id wins arbitration)
    assert lcan.ID_CAMERA_HEADING < min(lcan.ID_POSE, lcan.ID_STATUS, lcan.ID_PARAM_RESPONSE)
    assert _msg("CameraHeading").senders == ["CAMERA"]
    assert _msg("LocalizerPose").cycle_time == 100
    assert _msg("LocalizerIntegrity").cycle_time == 100
    # the host's commands: after the outputs, beside the parameter traffic; answered by the robot
    for name in ("LocalizerSetPose", "LocalizerSetPoseSigma", "LocalizerRelocalize"):
        assert _msg(name).senders == ["HOST"] and _msg(name).send_type == "Event"
    assert _msg("LocalizerCommandAck").senders == ["LOCALIZER"]
    assert lcan.ID_INTEGRITY < lcan.ID_PARAM_REQUEST < lcan.ID_SET_POSE


def test_signals_have_units_and_ranges() -> None:
    units = {("CameraHeading", "Heading"): "rad", ("CameraHeading", "HeadingVar"): "rad2",
             ("CameraHeading", "SampleAge"): "ms", ("LocalizerPose", "PoseX"): "m",
             ("LocalizerPose", "PoseTheta"): "rad", ("LocalizerPoseCov", "SigmaTheta"): "rad",
             ("LocalizerSetPose", "PoseX"): "m", ("LocalizerSetPose", "PoseTheta"): "rad",
             ("LocalizerSetPoseSigma", "SigmaXY"): "m",
             ("LocalizerSetPoseSigma", "SigmaTheta"): "rad",
             ("LocalizerIntegrity", "BadTime"): "s"}
    for (mname, sname), unit in units.items():
        assert _msg(mname).get_signal_by_name(sname).unit == unit
    for m in lcan.load_db().messages:
        for s in m.signals:
            assert s.minimum is not None and s.maximum is not None, (m.name, s.name)


def test_generated_c_and_vectors_are_current() -> None:
    """The committed lineloc_can.{h,c}, lineloc_can_scale.h and tests/vectors/can/ equal a fresh
    generation."""
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_can.py"), "--check"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_generated_c_has_no_double() -> None:
    """Issue 16: the generated codec packs wire integers only (--no-floating-point-numbers, and
    gen_can.py removes the physical range checks cantools still writes in double)."""
    for p in (ROOT / "firmware" / "drivers" / "src" / "lineloc_can.c",
              ROOT / "firmware" / "drivers" / "include" / "lineloc" / "lineloc_can.h"):
        text = p.read_text()
        assert "double" not in text and "math.h" not in text and "_encode(" not in text, p


# --- vectors (also read by tests/unit/test_can_msgs.c) ---------------------------------------


Sig = tuple[str, float | None, int, float]


def _read_vectors(path: Path) -> list[tuple[bool, int, bytes, list[Sig]]]:
    """(from raw values?, id, data, [(signal, input or None, raw, phys)]) per frame."""
    frames: list[tuple[bool, int, bytes, list[Sig]]] = []
    for line in path.read_text().splitlines():
        if line.startswith(("frame ", "rawframe ")):
            kind, _, fid, dlc, hexdata = line.split()
            data = bytes.fromhex(hexdata)
            assert len(data) == int(dlc)
            frames.append((kind == "rawframe", int(fid, 16), data, []))
        elif line.startswith("sig "):
            _, name, inp, raw, phys = line.split()
            assert (inp == "-") == frames[-1][0]
            frames[-1][3].append((name, None if inp == "-" else float(inp), int(raw), float(phys)))
    return frames


MESSAGE_FILES = sorted(p for p in VEC_DIR.glob("*.txt") if p.stem != "scaling")


@pytest.mark.parametrize("path", MESSAGE_FILES, ids=lambda p: p.stem)
def test_vectors_decode_as_recorded(path: Path) -> None:
    frames = _read_vectors(path)
    assert sum(not f[0] for f in frames) >= 20 and sum(f[0] for f in frames) >= 4
    for from_raw, fid, data, sigs in frames:
        name, phys = lcan.decode(fid, data)
        raw = lcan.decode_raw(fid, data)
        m = _msg(name)
        assert [s[0] for s in sigs] == [s.name for s in m.signals]
        for sname, _inp, r, p in sigs:
            sig = m.get_signal_by_name(sname)
            if sig.is_float:
                assert struct.unpack("<I", struct.pack("<f", raw[sname]))[0] == r
                assert (math.isnan(p) and math.isnan(phys[sname])) or phys[sname] == p
                continue
            assert raw[sname] == r and phys[sname] == p
            # the firmware's decode (raw / 10^k in single precision) is this double's nearest float
            k = lcan.signal_scaling(name, sname)[0]
            assert np.float32(r) / np.float32(10**k) == np.float32(p), (name, sname, r)
        if from_raw:
            assert bytes(m.encode(raw, scaling=False, strict=False)) == data
            continue
        inputs = {s[0]: s[1] for s in sigs}
        assert lcan.encode(name, inputs) == data
        for sname, inp, r, _p in sigs:
            if not m.get_signal_by_name(sname).is_float:
                assert inp is not None and lcan.raw_from_phys(name, sname, inp) == (r, lcan.RAW_OK)


def test_vector_files_cover_every_message() -> None:
    stems = {p.stem for p in MESSAGE_FILES}
    assert stems == {"camera_heading", "localizer_pose", "localizer_pose_cov", "localizer_status",
                     "localizer_integrity", "param_request", "param_response",
                     "localizer_set_pose", "localizer_set_pose_sigma", "localizer_relocalize",
                     "localizer_command_ack"}


# --- the scaling rule (also read by tests/unit/test_can_msgs.c) ------------------------------


def test_scaling_vectors() -> None:
    """tests/vectors/can/scaling.txt: raw_from_phys gives what lloc_can_raw_from_real gives."""
    counts = {lcan.RAW_OK: 0, lcan.RAW_RANGE: 0, lcan.RAW_NONFINITE: 0}
    for line in (VEC_DIR / "scaling.txt").read_text().splitlines():
        if not line.startswith("scale "):
            continue
        _, msg, sig, dec, lo, hi, inp, status, raw = line.split()
        assert lcan.signal_scaling(msg, sig) == (int(dec), int(lo), int(hi))
        assert float(inp) == np.float32(inp) or math.isnan(float(inp))  # singles: the firmware's
        assert lcan.raw_from_phys(msg, sig, float(inp)) == (int(raw), status), line
        counts[status] += 1
    assert counts[lcan.RAW_OK] >= 100 and counts[lcan.RAW_RANGE] >= 100
    assert counts[lcan.RAW_NONFINITE] >= 30


# one DBC signal per scale 10^-k, to ask cantools itself
SCALE_SIGNALS = {0: ("LocalizerPose", "Counter"), 1: ("LocalizerIntegrity", "BadTime"),
                 2: ("LocalizerPoseCov", "CorrXY"), 3: ("LocalizerPose", "PoseX"),
                 4: ("LocalizerPose", "PoseTheta"), 5: ("CameraHeading", "HeadingVar")}


def _tie_q31() -> list[int]:
    m = re.search(r"#define LINELOC_CAN_TIE_TOWARD_ZERO_Q31 \{([^}]*)\}", SCALE_H.read_text())
    assert m
    return [int(x.strip().rstrip("u"), 16) for x in m.group(1).split(",")]


def _c_model(v: np.ndarray, k: int) -> np.ndarray:
    """lloc_can_raw_from_real of can_msgs.c (float build) in NumPy: the single's bits times 10^k
    rounded in integers, ties to even unless LINELOC_CAN_TIE_TOWARD_ZERO_Q31 says toward zero;
    unsaturated (capped at 2^40)."""
    u64 = np.uint64
    bits = v.astype(np.float32).view(np.uint32).astype(u64)
    bexp = (bits >> u64(23)) & u64(0xFF)
    m = np.where(bexp != 0, (bits & u64(0x7FFFFF)) | u64(0x800000), bits & u64(0x7FFFFF))
    e = np.where(bexp != 0, bexp.astype(np.int64) - 150, -149)
    t = m * u64(10**k)
    cap = u64(1 << 40)
    big = np.minimum(np.where(e > 20, cap, t << np.clip(e, 0, 20).astype(u64)), cap)
    sh = np.clip(-e, 1, 41).astype(u64)
    n = t >> sh
    rem = t & ((u64(1) << sh) - u64(1))
    half = u64(1) << (sh - u64(1))
    x = (u64(2) * n + u64(1)) & u64(0xFFFFFFFF)
    for _ in range(32):
        x = np.where(x < u64(1 << 31), x << u64(1), x)
    toward = (n < u64(1 << 31)) & (x > u64(_tie_q31()[k]))
    tie = np.where(((n & u64(1)) == 0) | toward, n, n + u64(1))
    small = np.where(rem > half, n + u64(1), np.where(rem < half, n, tie))
    mag = np.where(e >= 0, big, np.where(-e > 41, u64(0), small)).astype(np.int64)
    out: np.ndarray = np.where((bits >> u64(31)) != 0, -mag, mag)
    return out


def test_firmware_rounding_is_cantools_at_every_tie() -> None:
    """The rule the firmware implements (modelled here from its bits) against cantools' double
    arithmetic, round(v / scale) half to even: every half-LSB tie n + 1/2, |n| < 2^20 (2^17 at
    1e-5), as its nearest single and two singles on either side; plus cantools itself on a
    sample. Where cantools' quotient of an exact tie falls below the tie (1e-5 only: its double
    is 8.2e-17 too large) the rounding goes toward zero, and the model with it."""
    rng = np.random.default_rng(16)
    for k, (mname, sname) in SCALE_SIGNALS.items():
        if k == 0:
            continue
        scale = 10.0**-k
        n = np.arange(-(1 << (17 if k == 5 else 20)), 1 << (17 if k == 5 else 20), dtype=np.int64)
        v0 = ((n + 0.5) * scale).astype(np.float32)
        for d in (-2, -1, 0, 1, 2):
            v = v0
            for _ in range(abs(d)):
                v = np.nextafter(v, np.float32(np.inf if d > 0 else -np.inf))
            want = np.rint(v.astype(np.float64) / float(f"1e-{k}"))
            got = _c_model(v, k)
            bad = np.nonzero(got != want.astype(np.int64))[0]
            assert bad.size == 0, (k, d, v[bad[:3]], got[bad[:3]], want[bad[:3]])
        # exact single ties j / 2^(k+1), j odd, to 2^31 LSB at 1e-5
        if k == 5:
            j = np.arange(1, 1374389, 2, dtype=np.int64)
            v = np.concatenate([j, -j]).astype(np.float32) / np.float32(64)
            assert np.array_equal(_c_model(v, k), np.rint(v.astype(np.float64) / 1e-5))
        sig = _msg(mname).get_signal_by_name(sname)
        sample = rng.choice(v0, 3000)
        assert [sig.conversion.numeric_scaled_to_raw(float(x)) for x in sample] == \
            list(np.rint(sample.astype(np.float64) / float(f"1e-{k}")).astype(np.int64))


def test_firmware_decode_is_the_float_nearest_cantools() -> None:
    """raw / 10^k in single precision (what lloc_can_real_from_raw computes) is the float
    nearest cantools' raw * scale in double, for every |raw| <= 2^20 and every scale."""
    raw = np.arange(-(1 << 20), (1 << 20) + 1, dtype=np.int64)
    for k in range(6):
        f = raw.astype(np.float32) / np.float32(10**k)
        d = (raw.astype(np.float64) * float(f"1e-{k}")).astype(np.float32)
        assert np.array_equal(f.view(np.uint32), d.view(np.uint32)), k


# --- frames packed by hand from the bit layout (independent of cantools) ---------------------


def _pack(fields: list[tuple[int, int, int]]) -> bytes:
    """(start bit, length, raw) little-endian fields -> 8 bytes; negative raws two's complement."""
    v = 0
    for start, length, raw in fields:
        v |= (raw & ((1 << length) - 1)) << start
    return v.to_bytes(8, "little")


def test_hand_packed_frames_match_cantools() -> None:
    assert lcan.encode_heading(0.1234, 0.0265, 7, 30, 90) == bytes.fromhex("d2045a0a071e005a")
    assert lcan.encode_heading(-1.5, 0.0265, 263, 30, 90) == _pack(
        [(0, 16, -15000), (16, 16, 2650), (32, 8, 7), (40, 16, 30), (56, 8, 90)])
    pose = {"PoseX": -1.5, "PoseY": 2.25, "PoseTheta": -0.5, "Counter": 19}
    assert lcan.encode("LocalizerPose", pose) == _pack(
        [(0, 20, -1500), (20, 20, 2250), (40, 16, -5000), (56, 8, 19)])
    cov = {"SigmaX": 0.1, "SigmaY": 0.2, "SigmaTheta": 0.05, "CorrXY": 0.5, "CorrXTheta": -0.25,
           "CorrYTheta": 0.0, "Counter": 3}
    assert lcan.encode("LocalizerPoseCov", cov) == _pack(
        [(0, 12, 100), (12, 12, 200), (24, 12, 50), (36, 8, 50), (44, 8, -25), (52, 8, 0),
         (60, 4, 3)])
    status = {"HealthEkfInit": 1, "HealthLrfOk": 0, "HealthHeadingOk": 1, "HealthOdomOk": 0,
              "HealthConfigDefaults": 0, "HealthLost": 1, "HealthRestartPending": 1,
              "HealthDegraded": 1, "Counter": 255, "HeadingFused": 4464,
              "HeadingRejected": 3, "LinesFused": 255, "LrfErrors": 1}
    assert lcan.encode("LocalizerStatus", status) == _pack(
        [(0, 8, 0xE5), (8, 8, 255), (16, 16, 4464), (32, 16, 3), (48, 8, 255), (56, 8, 1)])
    integ = {"IntegState": 2, "RelocStatus": 3, "RelocReason": 0, "PoseSet": 0,
             "ReasonUnexplained": 1, "ReasonNis": 0, "ReasonHeading": 0, "ReasonCov": 0,
             "ReasonCommand": 1, "ReasonStart": 0, "ReasonRecovered": 0, "RelocFound": 1,
             "NHyp": 4, "ReasonBlind": 1, "BestScore": 0.81, "SecondScore": -0.25,
             "ExplainedShare": -1.0, "BadTime": 1.3, "Counter": 7}
    assert lcan.encode("LocalizerIntegrity", integ) == _pack(
        [(0, 2, 2), (2, 3, 3), (5, 2, 0), (7, 1, 0), (8, 1, 1), (12, 1, 1), (15, 1, 1),
         (16, 7, 4), (23, 1, 1), (24, 8, 81), (32, 8, -25), (40, 8, -100), (48, 8, 13), (56, 8, 7)])
    assert lcan.integ_reasons(lcan.decode(lcan.ID_INTEGRITY, lcan.encode(
        "LocalizerIntegrity", integ))[1]) == 0x91  # UNEXPLAINED | COMMAND | BLIND: the hostlink's
    ack = {"CmdKind": 1, "CmdSeq": 9, "CmdResult": -3, "CmdDetail": 1, "IntegState": 2,
           "RelocStatus": 1}
    assert lcan.encode("LocalizerCommandAck", ack) == _pack(
        [(0, 4, 1), (4, 4, 9), (8, 8, -3), (16, 8, 1), (24, 2, 2), (26, 3, 1)])
    req = lcan.param_request(lcan.PARAM_SET, 5, 0x1234, 0.25)
    assert req.arbitration_id == 0x610 and not req.is_extended_id
    assert bytes(req.data) == bytes([0x51, 0x34, 0x12, 0x00]) + struct.pack("<f", 0.25)
    resp = {"ParamOp": 1, "ParamSeq": 5, "ParamId": 0x1234, "ParamResult": -2, "ParamValue": 1.5}
    assert lcan.encode("ParamResponse", resp) == bytes.fromhex("513412fe0000c03f")


def test_command_frames_by_hand() -> None:
    """lineloc pose set over CAN: the sigma frame, then the pose frame, one CmdSeq (1 mm, 0.1 mrad);
    relocalize: its CmdSeq. The bit layout of docs/protocol/can.md, packed here by hand."""
    sig, pose = lcan.set_pose_messages(1.5, -2.25, 0.5 + 2 * math.pi, 0.1, 0.05, 9 + 16)
    assert (sig.arbitration_id, pose.arbitration_id) == (lcan.ID_SET_POSE_SIGMA, lcan.ID_SET_POSE)
    assert bytes(sig.data) == _pack([(0, 16, 100), (16, 16, 500), (32, 4, 9)])
    assert bytes(pose.data) == _pack([(0, 20, 1500), (20, 20, -2250), (40, 16, 5000), (56, 4, 9)])
    assert bytes(lcan.relocalize_message(12).data) == _pack([(0, 4, 12)])
    # theta wraps into [-pi, pi]; pi itself is sent at the signal's edge
    _, p = lcan.set_pose_messages(0.0, 0.0, math.pi, 0.1, 0.05, 0)
    assert lcan.decode_raw(lcan.ID_SET_POSE, bytes(p.data))["PoseTheta"] == 31416
    # outside the DBC ranges: refused here (the CLI checks before; the robot checks again)
    for bad in ((0.0, 0.0, 0.0, 0.0, 0.05), (0.0, 0.0, 0.0, 70.0, 0.05),
                (0.0, 0.0, 0.0, 0.1, 3.2), (600.0, 0.0, 0.0, 0.1, 0.05)):
        with pytest.raises(lcan.CanCodecError):
            lcan.set_pose_messages(*bad, 0)


def test_heading_nan_is_the_not_available_marker_and_angles_wrap() -> None:
    data = lcan.encode_heading(math.nan, 0.0265, 1, 10)
    assert lcan.decode_raw(lcan.ID_CAMERA_HEADING, data)["Heading"] == -32768
    data = lcan.encode_heading(4.0, 0.0265, 1, 10)
    assert lcan.decode(lcan.ID_CAMERA_HEADING, data)[1]["Heading"] == pytest.approx(
        4.0 - 2 * math.pi, abs=5e-5)


def test_half_lsb_ties_round_as_cantools() -> None:
    """Ties go to even, as Python's round (and now the firmware: before issue 16 its C round()
    went away from zero, 0.125 -> 13); 1e-5 ties with a significand above 1.357 toward zero."""
    base = {"SigmaX": 0, "SigmaY": 0, "SigmaTheta": 0, "CorrXY": 0.0, "CorrXTheta": 0,
            "CorrYTheta": 0, "Counter": 0}

    def corr_raw(v: float) -> int:
        data = lcan.encode("LocalizerPoseCov", dict(base, CorrXY=v))
        return int(lcan.decode_raw(lcan.ID_POSE_COV, data)["CorrXY"])

    assert corr_raw(0.005) == 0  # the double 0.005 / 0.01 is exactly 0.5
    assert corr_raw(-0.005) == 0
    assert corr_raw(0.025) == 2
    assert corr_raw(0.125) == 12 and corr_raw(-0.125) == -12 and corr_raw(0.375) == 38
    assert lcan.raw_from_phys("CameraHeading", "HeadingVar", 0.484375) == (48437, lcan.RAW_OK)
    assert lcan.raw_from_phys("CameraHeading", "HeadingVar", 0.046875) == (4688, lcan.RAW_OK)


def test_range_is_the_rounded_raw_range() -> None:
    """A value encodes when it rounds into the DBC range (the firmware's rule), not only when it
    lies inside it: half an LSB outside is the range's end; beyond, CanCodecError."""
    pose = {"PoseX": 0.0, "PoseY": 0.0, "PoseTheta": 0.0, "Counter": 0}
    data = lcan.encode("LocalizerPose", dict(pose, PoseX=524.2874))  # cantools' strict: refused
    assert lcan.decode_raw(lcan.ID_POSE, data)["PoseX"] == 524287
    with pytest.raises(lcan.CanCodecError, match="does not round into"):
        lcan.encode("LocalizerPose", dict(pose, PoseX=524.2876))
    with pytest.raises(lcan.CanCodecError):
        lcan.encode("LocalizerPose", dict(pose, PoseX=math.nan))
    assert lcan.raw_from_phys("LocalizerPoseCov", "SigmaX", 9.0) == (4095, lcan.RAW_RANGE)
    assert lcan.raw_from_phys("LocalizerPoseCov", "CorrXY", -math.inf) == (-100, lcan.RAW_NONFINITE)
    assert lcan.raw_from_phys("CameraHeading", "HeadingVar", math.nan) == (1, lcan.RAW_NONFINITE)
    with pytest.raises(lcan.CanCodecError):
        lcan.signal_scaling("ParamRequest", "ParamValue")


# --- refusals --------------------------------------------------------------------------------


def test_bad_inputs_raise_codec_errors() -> None:
    good = {"PoseX": 0.0, "PoseY": 0.0, "PoseTheta": 0.0, "Counter": 0}
    with pytest.raises(lcan.CanCodecError):
        lcan.encode("LocalizerPose", dict(good, PoseX=600.0))  # out of range
    with pytest.raises(lcan.CanCodecError):
        lcan.encode("LocalizerPose", {"PoseX": 0.0})  # missing signals
    with pytest.raises(lcan.CanCodecError):
        lcan.encode_heading(0.0, 0.0, 0, 0)  # variance 0 is below the range
    data = lcan.encode("LocalizerPose", good)
    with pytest.raises(lcan.CanCodecError, match="7 data bytes"):
        lcan.decode(lcan.ID_POSE, data[:7])
    with pytest.raises(lcan.CanCodecError, match="unknown"):
        lcan.decode(0x7FF, data)
    with pytest.raises(lcan.CanCodecError, match="extended"):
        lcan.decode(lcan.ID_POSE, data, is_extended_id=True)
    with pytest.raises(lcan.CanCodecError):
        lcan.from_message(can.Message(arbitration_id=lcan.ID_POSE, is_remote_frame=True,
                                      is_extended_id=False))
    with pytest.raises(lcan.CanCodecError):
        lcan.cov_to_signals(np.diag([1.0, -1.0, 1.0]), 0)
    with pytest.raises(lcan.CanCodecError, match="not found"):
        lcan.load_db(str(ROOT / "no_such.dbc"))


# --- properties ------------------------------------------------------------------------------


def _raw_strategy(sig) -> st.SearchStrategy[float | int]:  # type: ignore[no-untyped-def]
    if sig.is_float:
        return st.floats(width=32, allow_nan=False, min_value=-(2.0**127), max_value=2.0**127)
    lo = round((sig.minimum - sig.offset) / sig.scale)
    hi = round((sig.maximum - sig.offset) / sig.scale)
    return st.integers(lo, hi)


@pytest.mark.parametrize("name", MESSAGES)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_raw_round_trip(name: str, data: st.DataObject) -> None:
    """Any in-range raw values: encode(decode(frame)) == frame, and the raws come back."""
    m = _msg(name)
    raw = {s.name: data.draw(_raw_strategy(s), label=s.name) for s in m.signals}
    frame = bytes(m.encode(raw, scaling=False, strict=False))
    assert len(frame) == 8
    back = lcan.decode_raw(m.frame_id, frame)
    for k, v in raw.items():
        assert back[k] == v
    _, phys = lcan.decode(m.frame_id, frame)
    assert lcan.encode(name, phys) == frame


@pytest.mark.parametrize("name", MESSAGES)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_physical_round_trip_within_half_lsb(name: str, data: st.DataObject) -> None:
    m = _msg(name)
    phys = {}
    for s in m.signals:
        if s.is_float:
            phys[s.name] = data.draw(st.floats(-1e6, 1e6, width=32), label=s.name)
        elif s.scale == 1:
            phys[s.name] = data.draw(st.integers(int(s.minimum), int(s.maximum)), label=s.name)
        else:
            phys[s.name] = data.draw(st.floats(s.minimum, s.maximum), label=s.name)
    _, back = lcan.decode(m.frame_id, lcan.encode(name, phys))
    for s in m.signals:
        half_lsb = 0.0 if s.is_float else s.scale / 2 * (1 + 1e-9)
        assert abs(back[s.name] - phys[s.name]) <= half_lsb, s.name


@settings(max_examples=200, deadline=None)
@given(
    sd=st.tuples(st.floats(1e-3, 4.0), st.floats(1e-3, 4.0), st.floats(1e-3, 3.0)),
    rho=st.tuples(st.floats(-0.9, 0.9), st.floats(-0.9, 0.9), st.floats(-0.9, 0.9)),
)
def test_covariance_round_trip(sd: tuple[float, float, float],
                               rho: tuple[float, float, float]) -> None:
    s = np.array(sd)
    C = np.array([[1, rho[0], rho[1]], [rho[0], 1, rho[2]], [rho[1], rho[2], 1]])
    P = C * np.outer(s, s)
    sig = lcan.cov_to_signals(P, 21)
    assert sig["Counter"] == 5
    _, dec = lcan.decode(lcan.ID_POSE_COV, lcan.encode("LocalizerPoseCov", sig))
    P2 = lcan.cov_from_signals(dec)
    sd_tol = 0.0005 * (1 + 1e-9)  # half an LSB of the sigmas (m, m, rad)
    assert np.all(np.abs(np.sqrt(np.diag(P2)) - s) <= sd_tol)
    corr_tol = 0.005 * (1 + 1e-9)  # half an LSB of the correlations
    C2 = P2 / np.outer(np.sqrt(np.diag(P2)), np.sqrt(np.diag(P2)))
    assert np.all(np.abs(C2 - C) <= corr_tol)


def test_covariance_saturates_and_clamps() -> None:
    sig = lcan.cov_to_signals(np.array([[100.0, 20.0, 0.5], [20.0, 1.0, 0.0], [0.5, 0.0, 0.0]]), 0)
    assert sig["SigmaX"] == pytest.approx(4.095) and sig["CorrXY"] == 1.0
    assert sig["CorrXTheta"] == 0.0  # theta variance 0: no correlation defined


# --- python-can ------------------------------------------------------------------------------


def test_virtual_bus_send_receive() -> None:
    ch = f"lineloc-test-{next(_channel_ids)}"
    with lcan.open_bus("virtual", ch) as tx, lcan.open_bus("virtual", ch) as rx:
        msg = lcan.to_message("LocalizerPose", {"PoseX": 1.234, "PoseY": -0.5, "PoseTheta": 0.75,
                                                "Counter": 9})
        tx.send(msg)
        got = rx.recv(timeout=1.0)
        assert got is not None
        name, sig = lcan.from_message(got)
        pose = lcan.pose_from_signals(sig)
        assert name == "LocalizerPose"
        assert pose == lcan.Pose(1.234, -0.5, 0.75, 9)
        tx.send(can.Message(arbitration_id=lcan.ID_CAMERA_HEADING, is_extended_id=False,
                            data=lcan.encode_heading(0.5, 0.0265, 3, 20)))
        got = rx.recv(timeout=1.0)
        assert got is not None
        assert lcan.from_message(got)[1]["Heading"] == pytest.approx(0.5, abs=5e-5)


def test_bus_arguments_and_open_failure() -> None:
    p = argparse.ArgumentParser()
    lcan.add_bus_arguments(p)
    args = p.parse_args(["-i", "virtual", "-c", "x", "-b", "250000"])
    assert (args.interface, args.channel, args.bitrate) == ("virtual", "x", 250000)
    assert p.parse_args([]).bitrate == 500_000
    with lcan.open_bus_from_args(args) as bus:
        assert bus is not None
    with pytest.raises(lcan.CanBusError, match="no_such_interface"):
        lcan.open_bus("no_such_interface", "x")
