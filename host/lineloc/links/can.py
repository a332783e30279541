"""The lineloc CAN database through cantools, and a python-can bus factory.

The database is the one the firmware's pack/unpack is generated from
(`firmware/can/lineloc.dbc`, found relative to this source tree or via `$LINELOC_DBC`), so host
and robot decode the same bits. Encoding is strict: every signal must be given and lie in its
DBC range, else `CanCodecError`. Frame table and semantics: docs/protocol/can.md.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np
from cantools.database.can import Database

BITRATE = 500_000

ID_CAMERA_HEADING = 0x100
ID_POSE = 0x180
ID_POSE_COV = 0x181
ID_STATUS = 0x182
ID_INTEGRITY = 0x183
ID_PARAM_REQUEST = 0x610
ID_PARAM_RESPONSE = 0x611
ID_SET_POSE = 0x612
ID_SET_POSE_SIGMA = 0x613
ID_RELOCALIZE = 0x614
ID_CMD_ACK = 0x615

# LocalizerCommandAck.CmdKind
CMD_SET_POSE, CMD_SET_POSE_SIGMA, CMD_RELOCALIZE = 1, 2, 3
# the DBC ranges of the command signals (the robot refuses the rest; docs/protocol/can.md)
CAN_POSE_XY_MAX_M = 524.287
CAN_SIGMA_XY_RANGE_M = (0.001, 65.535)
CAN_SIGMA_THETA_RANGE_RAD = (0.0001, 3.1415)

PARAM_GET, PARAM_SET, PARAM_SAVE, PARAM_RESET_DEFAULTS = 0, 1, 2, 3
HEADING_NOT_AVAILABLE_RAW = -32768  # Heading raw value meaning "camera has no heading"

Signals = Mapping[str, float]


class CanCodecError(ValueError):
    """A frame or signal set that does not fit the database."""


class CanBusError(RuntimeError):
    """The python-can bus could not be opened."""


def dbc_path() -> Path:
    """`$LINELOC_DBC`, else firmware/can/lineloc.dbc of the source tree this package is in."""
    env = os.environ.get("LINELOC_DBC")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "firmware" / "can" / "lineloc.dbc"


@cache
def load_db(path: str | None = None) -> Database:
    """Load (once) the CAN database; strict cantools checks (overlaps, lengths) apply."""
    p = Path(path) if path is not None else dbc_path()
    if not p.is_file():
        raise CanCodecError(f"CAN database not found: {p} (set LINELOC_DBC)")
    db = cantools.database.load_file(str(p), database_format="dbc", strict=True)
    assert isinstance(db, Database)
    return db


def encode(name: str, signals: Signals) -> bytes:
    """Physical values -> frame data, rounding like the firmware (half-LSB ties aside)."""
    msg = load_db().get_message_by_name(name)
    try:
        return bytes(msg.encode(dict(signals), scaling=True, strict=True))
    except (cantools.database.EncodeError, KeyError, ValueError, TypeError) as exc:
        raise CanCodecError(f"{name}: {exc}") from exc


def decode(
    frame_id: int, data: bytes, *, is_extended_id: bool = False
) -> tuple[str, dict[str, Any]]:
    """Frame -> (message name, physical signal values). Numeric values (no choice names)."""
    if is_extended_id:
        raise CanCodecError(f"extended id 0x{frame_id:X}: lineloc uses 11-bit ids only")
    db = load_db()
    try:
        msg = db.get_message_by_frame_id(frame_id)
    except KeyError as exc:
        raise CanCodecError(f"unknown frame id 0x{frame_id:X}") from exc
    if len(data) != msg.length:
        raise CanCodecError(f"{msg.name}: {len(data)} data bytes, expected {msg.length}")
    out = msg.decode(bytes(data), decode_choices=False, scaling=True)
    assert isinstance(out, dict)
    return msg.name, dict(out)


def decode_raw(frame_id: int, data: bytes) -> dict[str, Any]:
    """Frame -> raw wire integers (float signals stay float)."""
    msg = load_db().get_message_by_frame_id(frame_id)
    out = msg.decode(bytes(data), decode_choices=False, scaling=False)
    assert isinstance(out, dict)
    return dict(out)


def to_message(name: str, signals: Signals) -> can.Message:
    """A python-can message ready to send."""
    msg = load_db().get_message_by_name(name)
    data = encode(name, signals)
    return can.Message(arbitration_id=msg.frame_id, is_extended_id=False, data=data)


def from_message(m: can.Message) -> tuple[str, dict[str, Any]]:
    """Decode a received python-can message (errors and remote frames are refused)."""
    if m.is_error_frame or m.is_remote_frame:
        raise CanCodecError("error or remote frame")
    return decode(m.arbitration_id, bytes(m.data), is_extended_id=m.is_extended_id)


# --- typed views of the frames -------------------------------------------------------------------


def encode_heading(heading_rad: float, var_rad2: float, counter: int, age_ms: int,
                   quality_pct: int = 100) -> bytes:
    """CameraHeading data (the camera's side). The heading is wrapped to [-pi, pi]; NaN is sent
    as the 'no heading' raw value -32768, which lies outside the DBC range on purpose."""
    nan = math.isnan(heading_rad)
    sig = {"Heading": 0.0 if nan else math.remainder(heading_rad, 2.0 * math.pi),
           "HeadingVar": var_rad2, "Counter": counter % 256, "SampleAge": age_ms,
           "Quality": quality_pct}
    data = encode("CameraHeading", sig)
    if not nan:
        return data
    msg = load_db().get_message_by_name("CameraHeading")
    raw = dict(decode_raw(ID_CAMERA_HEADING, data), Heading=HEADING_NOT_AVAILABLE_RAW)
    return bytes(msg.encode(raw, scaling=False, strict=False))


@dataclass(frozen=True)
class Pose:
    x_m: float
    y_m: float
    theta_rad: float
    counter: int


def pose_from_signals(s: Mapping[str, Any]) -> Pose:
    return Pose(float(s["PoseX"]), float(s["PoseY"]), float(s["PoseTheta"]), int(s["Counter"]))


def cov_from_signals(s: Mapping[str, Any]) -> np.ndarray:
    """LocalizerPoseCov signals -> 3x3 covariance of (x, y, theta): P_ij = Corr_ij s_i s_j."""
    sig = np.array([s["SigmaX"], s["SigmaY"], s["SigmaTheta"]], dtype=float)
    corr = np.eye(3)
    corr[0, 1] = corr[1, 0] = s["CorrXY"]
    corr[0, 2] = corr[2, 0] = s["CorrXTheta"]
    corr[1, 2] = corr[2, 1] = s["CorrYTheta"]
    out: np.ndarray = corr * np.outer(sig, sig)
    return out


def cov_to_signals(P: np.ndarray, counter: int) -> dict[str, float]:
    """3x3 covariance -> LocalizerPoseCov signals, saturating and clamping like the firmware."""
    P = np.asarray(P, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(P)) or np.any(np.diag(P) < 0.0):
        raise CanCodecError("covariance must be finite with a non-negative diagonal")
    sd = np.sqrt(np.diag(P))

    def corr(i: int, j: int) -> float:
        den = sd[i] * sd[j]
        return 0.0 if den <= 0.0 else float(np.clip(P[i, j] / den, -1.0, 1.0))

    sat = np.minimum(sd, 4.095)
    return {"SigmaX": float(sat[0]), "SigmaY": float(sat[1]), "SigmaTheta": float(sat[2]),
            "CorrXY": corr(0, 1), "CorrXTheta": corr(0, 2), "CorrYTheta": corr(1, 2),
            "Counter": counter % 16}


def set_pose_messages(x_m: float, y_m: float, theta_rad: float, sigma_xy_m: float,
                      sigma_theta_rad: float, seq: int) -> list[can.Message]:
    """LocalizerSetPoseSigma then LocalizerSetPose with the same CmdSeq (the robot takes the
    sigmas for that pose). theta is wrapped to [-pi, pi]; values outside the DBC ranges raise
    CanCodecError (strict encoding)."""
    seq %= 16
    th = math.remainder(theta_rad, 2.0 * math.pi)
    return [to_message("LocalizerSetPoseSigma", {"SigmaXY": sigma_xy_m,
                                                 "SigmaTheta": sigma_theta_rad, "CmdSeq": seq}),
            to_message("LocalizerSetPose", {"PoseX": x_m, "PoseY": y_m,
                                            "PoseTheta": max(-3.1416, min(3.1416, th)),
                                            "CmdSeq": seq})]


def relocalize_message(seq: int) -> can.Message:
    return to_message("LocalizerRelocalize", {"CmdSeq": seq % 16})


INTEG_REASON_SIGNALS = ("ReasonUnexplained", "ReasonNis", "ReasonHeading", "ReasonCov",
                        "ReasonCommand", "ReasonStart", "ReasonRecovered")


def integ_reasons(s: Mapping[str, Any]) -> int:
    """LocalizerIntegrity's reason bits as the hostlink's `reasons` byte (LLOC_INTEG_R_*)."""
    return sum(1 << i for i, n in enumerate(INTEG_REASON_SIGNALS) if int(s[n]))


def param_request(op: int, seq: int, param_id: int, value: float = 0.0) -> can.Message:
    return to_message("ParamRequest", {"ParamOp": op, "ParamSeq": seq % 16, "ParamId": param_id,
                                       "ParamValue": value})


# --- python-can transport --------------------------------------------------------------------


def add_bus_arguments(p: argparse.ArgumentParser) -> None:
    """The shared transport options (python-can's names)."""
    p.add_argument("-i", "--interface", default="virtual",
                   help="python-can interface: socketcan, slcan, virtual, ... (default virtual)")
    p.add_argument("-c", "--channel", default="lineloc",
                   help="channel: can0, /dev/ttyACM0 for slcan, any name for virtual")
    p.add_argument("-b", "--bitrate", type=int, default=BITRATE,
                   help=f"bit rate in bit/s (default {BITRATE})")


def open_bus(interface: str, channel: str, bitrate: int = BITRATE, **kwargs: Any) -> can.BusABC:
    """Open a python-can bus; failures become CanBusError with the reason."""
    try:
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        where = f"{interface}:{channel} at {bitrate} bit/s"
        raise CanBusError(f"cannot open CAN bus {where}: {exc}") from exc


def open_bus_from_args(args: argparse.Namespace, **kwargs: Any) -> can.BusABC:
    return open_bus(args.interface, args.channel, args.bitrate, **kwargs)
