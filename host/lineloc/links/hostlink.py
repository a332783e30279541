"""The hostlink codec: the Python twin of firmware/drivers/src/hostlink.c.

Wire format (docs/protocol/hostlink.md is the one schema both sides follow)::

    COBS(version u8 | type u8 | seq u16 | payload | crc16 u16) 0x00

CRC-16/CCITT-FALSE over version..payload, appended little-endian; every field little-endian.

- `encode_frame(type, seq, payload)` / `Encoder.encode(msg)` build wire bytes;
- `Decoder.feed(data)` takes any chunking, returns the complete valid `Frame`s and keeps the same
  counters as the C receiver (`Counters`);
- the message classes (`Log`, `Status`, `Scan`, ...) `pack()` to and `unpack()` from payloads;
  `decode_message(frame)` picks the class by type;
- `ScanAssembler` joins the chunks of a scan.

Version 2 (this codec) added INTEG (0x24) and the commands CMD (0x40) / CMD_RESP (0x41), and in
issue 14 (still version 2: a robot without them ignores them, counted) the map upload MAP_REQ
(0x50) / MAP_RESP (0x51); frames
of any other version are counted `bad_version` and dropped, and `Decoder.peer_version` keeps the
version such a frame carried, so a tool can say "the robot speaks version 1" instead of timing out.
"""

from __future__ import annotations

import binascii
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

VERSION = 2
HEADER_SIZE = 4
CRC_SIZE = 2
MAX_PAYLOAD = 1024
MAX_FRAME = HEADER_SIZE + MAX_PAYLOAD + CRC_SIZE

LOG_MAX_TEXT = 200
STATUS_MAX = 64
SCAN_MAX_BEAMS = 256
SEGMENTS_MAX = 24
PAIRS_MAX = 32

LEVEL_DEBUG, LEVEL_INFO, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2, 3

PAIR_OVERLAP, PAIR_PSI, PAIR_RHO, PAIR_MAHAL, PAIR_ACCEPTED = 0x01, 0x02, 0x04, 0x08, 0x10

PARAM_LIST, PARAM_GET, PARAM_SET, PARAM_SAVE, PARAM_RESET = 0, 1, 2, 3, 4
PARAM_END = 0xFFFF
VT_NONE, VT_F32, VT_I32 = 0, 1, 2

# integrity state (LLOC_INTEG_*), its reasons (LLOC_INTEG_R_*), the search (LLOC_RELOC_*)
INTEG_TRACKING, INTEG_DEGRADED, INTEG_LOST = 0, 1, 2
INTEG_STATE_NAMES = {INTEG_TRACKING: "TRACKING", INTEG_DEGRADED: "DEGRADED", INTEG_LOST: "LOST"}
INTEG_REASON_NAMES = {1 << 0: "UNEXPLAINED", 1 << 1: "NIS", 1 << 2: "HEADING", 1 << 3: "COV",
                      1 << 4: "COMMAND", 1 << 5: "START", 1 << 6: "RECOVERED", 1 << 7: "BLIND"}
RELOC_STATUS_NAMES = {0: "IDLE", 1: "SEARCHING", 2: "VERIFYING", 3: "FOUND", 4: "AMBIGUOUS",
                      5: "REFUSED"}
RELOC_REASON_NAMES = {0: "NONE", 1: "MAP_PARALLEL", 2: "NO_MAP", 3: "NOT_BUILT"}
INTEG_STATE_MAX = 2
RELOC_STATUS_MAX = 5
# lloc_loc_diag_t.flags bits the integrity telemetry is read for (localizer.h, LLOC_LOC_F_*)
LOC_F_LOST = 1 << 17
LOC_F_RELOC_FOUND = 1 << 18
LOC_F_POSE_SET = 1 << 19

# commands (CMD.cmd) and the detail of a refusal (CMD_RESP.detail)
CMD_SET_POSE, CMD_RELOCALIZE = 1, 2
CMD_NARGS = 5
CMD_ARG_NAMES = {1: "x", 2: "y", 3: "theta", 4: "sigma_xy", 5: "sigma_theta"}
CMD_WHY_NAMES = {1: "this firmware has no global localization (LLOC_CFG_RELOC 0)",
                 2: "the robot has no map (none was given, or no scan yet to build one from)",
                 3: "the map cannot fix a pose (fewer than two non-parallel lines)"}

# map upload (MAP_REQ.op), where the map in use came from (MAP_RESP.source), what a refusal is about
MAP_INFO, MAP_BEGIN, MAP_DATA, MAP_COMMIT, MAP_ABORT = 0, 1, 2, 3, 4
MAP_OP_MAX = MAP_ABORT
MAP_OP_NAMES = {0: "INFO", 1: "BEGIN", 2: "DATA", 3: "COMMIT", 4: "ABORT"}
MAP_DATA_MAX = 960
MAP_SRC_NONE, MAP_SRC_STORE, MAP_SRC_PORT, MAP_SRC_SCAN = 0, 1, 2, 3
MAP_SRC_MAX = MAP_SRC_SCAN
MAP_SRC_NAMES = {0: "none", 1: "the map store (flash)", 2: "the port at start (--map file)",
                 3: "the first scan"}
MAP_WHAT_MAX = 9
MAP_WHAT_NAMES = {0: "", 1: "the number of lines", 2: "the map's size in bytes (a flash bank)",
                  3: "the index's grid", 4: "line", 5: "index cell start", 6: "index id",
                  7: "the stream's CRC-32", 8: "the stream's length", 9: "the flash"}

CNT_HL_FRAMES_OK = 0x0001
CNT_HL_CRC_ERRORS = 0x0002
CNT_HL_COBS_ERRORS = 0x0003
CNT_HL_OVERSIZE = 0x0004
CNT_HL_FORMAT = 0x0005
CNT_HL_BAD_VERSION = 0x0006
CNT_HL_UNKNOWN_TYPE = 0x0007
CNT_HL_LOST = 0x0008
CNT_HL_TX_FRAMES = 0x0009
CNT_EKF_BASE = 0x0100
CNT_SICK_BASE = 0x0200
CNT_CAN_BASE = 0x0300
CNT_APP_BASE = 0x0400


class HostlinkError(ValueError):
    """Base class of the codec's errors."""


class CobsError(HostlinkError):
    """Bytes that are not a valid COBS encoding."""


class FormatError(HostlinkError):
    """A payload that does not match its type's layout."""


class VersionError(HostlinkError):
    """The peer speaks another hostlink version (its frames are refused)."""

    def __init__(self, peer: int) -> None:
        self.peer = peer
        newer = "newer" if peer > VERSION else "older"
        super().__init__(
            f"the robot speaks hostlink version {peer}, this lineloc speaks version {VERSION} "
            f"(the robot's firmware is {newer}): update "
            f"{'this tool' if peer > VERSION else 'the firmware'} so both speak the same version")


# ---------------------------------------------------------------------------------------------
# CRC and COBS
# ---------------------------------------------------------------------------------------------


def crc16_bitwise(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor), bit by bit:
    the definition, kept as the reference the fast one is tested against."""
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: binascii's crc_hqx is this CRC (same polynomial, MSB first, no final
    xor) with the initial value as its argument; ~100x faster than the bit loop."""
    return binascii.crc_hqx(data, crc)


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode (no delimiter)."""
    out = bytearray([0])
    code_at = 0
    code = 1
    for i, b in enumerate(data):
        if b == 0:
            out[code_at] = code
            code_at = len(out)
            out.append(0)
            code = 1
            continue
        out.append(b)
        code += 1
        if code == 0xFF:
            out[code_at] = code
            if i + 1 < len(data):
                code_at = len(out)
                out.append(0)
                code = 1
            else:
                code_at = -1
    if code_at >= 0:
        out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode one COBS frame (delimiter excluded). Raises CobsError."""
    out = bytearray()
    r = 0
    n = len(data)
    while r < n:
        code = data[r]
        r += 1
        if code == 0:
            raise CobsError("zero byte inside a COBS frame")
        run = code - 1
        if run > n - r:
            raise CobsError("COBS code runs past the end of the frame")
        block = data[r : r + run]
        if 0 in block:
            raise CobsError("zero byte inside a COBS frame")
        out += block
        r += run
        if code != 0xFF and r < n:
            out.append(0)
    return bytes(out)


# ---------------------------------------------------------------------------------------------
# Messages
# ---------------------------------------------------------------------------------------------

Field = tuple[str, int | float | str]


def _f32(x: float) -> float:
    """The float32 value nearest to x (what the wire carries)."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def _need(cond: bool, what: str) -> None:
    if not cond:
        raise FormatError(what)


class Message:
    """Base of every message class: TYPE, pack(), unpack(), flat fields for the vectors."""

    TYPE: ClassVar[int]
    NAME: ClassVar[str]

    def pack(self) -> bytes:
        raise NotImplementedError

    @classmethod
    def unpack(cls, payload: bytes) -> Message:
        raise NotImplementedError

    def flat(self) -> list[Field]:
        """(name, value) pairs in the order of tests/vectors/hostlink/README.md."""
        out: list[Field] = []
        for f in fields(self):  # type: ignore[arg-type]
            out.append((f.name, getattr(self, f.name)))
        return out


def _fixed(fmt: str, payload: bytes, name: str) -> tuple[int | float, ...]:
    _need(len(payload) == struct.calcsize(fmt), f"{name}: length {len(payload)}")
    return struct.unpack(fmt, payload)


def _list_n(payload: bytes, hdr: int, elem: int, max_n: int, name: str) -> int:
    _need(len(payload) >= hdr, f"{name}: short header")
    n = int(struct.unpack_from("<H", payload, 4)[0])
    _need(n <= max_n and len(payload) == hdr + n * elem, f"{name}: length/count mismatch")
    return n


# SEGMENTS and PAIRS share one layout: t_us u32 | n u16 | n fixed-size elements.
def _pack_elems(t_us: int, elems: Sequence[Any], elem_cls: Any, max_n: int, name: str) -> bytes:
    if len(elems) > max_n:
        raise HostlinkError(f"too many {name}")
    out = struct.pack("<IH", t_us, len(elems))
    return out + b"".join(
        struct.pack(elem_cls.FMT, *(getattr(e, f.name) for f in fields(elem_cls))) for e in elems)


def _unpack_elems(payload: bytes, elem_cls: Any, max_n: int, name: str) -> tuple[int, list[Any]]:
    size = struct.calcsize(elem_cls.FMT)
    n = _list_n(payload, 6, size, max_n, name)
    t = int(struct.unpack_from("<I", payload)[0])
    # struct gives floats for f, ints for H/B
    return t, [elem_cls(*struct.unpack_from(elem_cls.FMT, payload, 6 + size * k)) for k in range(n)]


def _flat_elems(t_us: int, elems: Sequence[Any], elem_cls: Any, prefix: str) -> list[Field]:
    out: list[Field] = [("t_us", t_us), ("n", len(elems))]
    for k, e in enumerate(elems):
        out += [(f"{prefix}[{k}].{f.name}", getattr(e, f.name)) for f in fields(elem_cls)]
    return out


@dataclass
class Log(Message):
    TYPE: ClassVar[int] = 0x01
    NAME: ClassVar[str] = "log"
    t_us: int = 0
    level: int = LEVEL_INFO
    text: bytes = b""  # UTF-8, not validated

    def pack(self) -> bytes:
        if len(self.text) > LOG_MAX_TEXT:
            raise HostlinkError("log text too long")
        return struct.pack("<IBB", self.t_us, self.level, len(self.text)) + self.text

    @classmethod
    def unpack(cls, payload: bytes) -> Log:
        _need(len(payload) >= 6, "log: short")
        t, lvl, n = struct.unpack_from("<IBB", payload)
        _need(n <= LOG_MAX_TEXT and len(payload) == 6 + n, "log: length")
        return cls(t, lvl, bytes(payload[6:]))

    @property
    def string(self) -> str:
        return self.text.decode("utf-8", errors="replace")

    def flat(self) -> list[Field]:
        return [("t_us", self.t_us), ("level", self.level), ("n", len(self.text)),
                ("text_hex", self.text.hex())]


@dataclass
class Status(Message):
    TYPE: ClassVar[int] = 0x02
    NAME: ClassVar[str] = "status"
    t_us: int = 0
    counters: list[tuple[int, int]] = field(default_factory=list)  # (id, value)

    def pack(self) -> bytes:
        if len(self.counters) > STATUS_MAX:
            raise HostlinkError("too many counters")
        out = struct.pack("<IH", self.t_us, len(self.counters))
        return out + b"".join(struct.pack("<HI", i, v) for i, v in self.counters)

    @classmethod
    def unpack(cls, payload: bytes) -> Status:
        n = _list_n(payload, 6, 6, STATUS_MAX, "status")
        t = int(struct.unpack_from("<I", payload)[0])
        cs = [tuple(struct.unpack_from("<HI", payload, 6 + 6 * k)) for k in range(n)]
        return cls(t, [(int(a), int(b)) for a, b in cs])

    def flat(self) -> list[Field]:
        out: list[Field] = [("t_us", self.t_us), ("n", len(self.counters))]
        for k, (i, v) in enumerate(self.counters):
            out += [(f"id[{k}]", i), (f"value[{k}]", v)]
        return out


@dataclass
class Scan(Message):
    """One chunk of a scan: beams first_beam .. first_beam + len(range_mm) - 1 of n_beams."""

    TYPE: ClassVar[int] = 0x10
    NAME: ClassVar[str] = "scan"
    t_us: int = 0
    scan_id: int = 0
    n_beams: int = 1
    first_beam: int = 0
    start_angle_rad: float = 0.0
    increment_rad: float = 0.0
    range_mm: list[int] = field(default_factory=lambda: [0])
    status: list[int] = field(default_factory=lambda: [0])

    def pack(self) -> bytes:
        c = len(self.range_mm)
        if not (1 <= c <= SCAN_MAX_BEAMS and len(self.status) == c
                and self.first_beam + c <= self.n_beams):
            raise HostlinkError("scan chunk: bad count")
        out = struct.pack("<IHHHHff", self.t_us, self.scan_id, self.n_beams, self.first_beam, c,
                          self.start_angle_rad, self.increment_rad)
        return out + struct.pack(f"<{c}H", *self.range_mm) + bytes(self.status)

    @classmethod
    def unpack(cls, payload: bytes) -> Scan:
        _need(len(payload) >= 20, "scan: short")
        t, sid, nb, first, c, a0, da = struct.unpack_from("<IHHHHff", payload)
        _need(1 <= c <= SCAN_MAX_BEAMS and first + c <= nb and len(payload) == 20 + 3 * c,
              "scan: count/length")
        r = list(struct.unpack_from(f"<{c}H", payload, 20))
        s = list(payload[20 + 2 * c :])
        return cls(t, sid, nb, first, a0, da, r, s)

    def flat(self) -> list[Field]:
        out: list[Field] = [("t_us", self.t_us), ("scan_id", self.scan_id),
                            ("n_beams", self.n_beams), ("first_beam", self.first_beam),
                            ("count", len(self.range_mm)),
                            ("start_angle_rad", self.start_angle_rad),
                            ("increment_rad", self.increment_rad)]
        out += [(f"range_mm[{i}]", v) for i, v in enumerate(self.range_mm)]
        out += [(f"status[{i}]", v) for i, v in enumerate(self.status)]
        return out


@dataclass
class Ticks(Message):
    TYPE: ClassVar[int] = 0x11
    NAME: ClassVar[str] = "ticks"
    t_us: int = 0
    left_raw: int = 0
    right_raw: int = 0

    def pack(self) -> bytes:
        return struct.pack("<III", self.t_us, self.left_raw, self.right_raw)

    @classmethod
    def unpack(cls, payload: bytes) -> Ticks:
        t, a, b = _fixed("<III", payload, "ticks")
        return cls(int(t), int(a), int(b))


@dataclass
class Heading(Message):
    TYPE: ClassVar[int] = 0x12
    NAME: ClassVar[str] = "heading"
    t_us: int = 0
    heading_rad: float = 0.0
    var_rad2: float = 0.0
    counter: int = 0

    def pack(self) -> bytes:
        return struct.pack("<IffB", self.t_us, self.heading_rad, self.var_rad2, self.counter)

    @classmethod
    def unpack(cls, payload: bytes) -> Heading:
        t, h, v, c = _fixed("<IffB", payload, "heading")
        return cls(int(t), float(h), float(v), int(c))


@dataclass
class Pose(Message):
    TYPE: ClassVar[int] = 0x20
    NAME: ClassVar[str] = "pose"
    t_us: int = 0
    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    p_xx_m2: float = 0.0
    p_xy_m2: float = 0.0
    p_xt_m_rad: float = 0.0
    p_yy_m2: float = 0.0
    p_yt_m_rad: float = 0.0
    p_tt_rad2: float = 0.0

    def pack(self) -> bytes:
        return struct.pack("<I9f", self.t_us, self.x_m, self.y_m, self.theta_rad, self.p_xx_m2,
                           self.p_xy_m2, self.p_xt_m_rad, self.p_yy_m2, self.p_yt_m_rad,
                           self.p_tt_rad2)

    @classmethod
    def unpack(cls, payload: bytes) -> Pose:
        v = _fixed("<I9f", payload, "pose")
        return cls(int(v[0]), *(float(x) for x in v[1:]))

    def covariance(self) -> list[list[float]]:
        """The full symmetric 3x3 P over (x, y, theta)."""
        return [[self.p_xx_m2, self.p_xy_m2, self.p_xt_m_rad],
                [self.p_xy_m2, self.p_yy_m2, self.p_yt_m_rad],
                [self.p_xt_m_rad, self.p_yt_m_rad, self.p_tt_rad2]]


@dataclass
class Segment:
    x1_m: float = 0.0
    y1_m: float = 0.0
    x2_m: float = 0.0
    y2_m: float = 0.0
    psi_rad: float = 0.0
    rho_m: float = 0.0
    cov_pp_rad2: float = 0.0
    cov_pr_rad_m: float = 0.0
    cov_rr_m2: float = 0.0
    n_points: int = 0
    first_beam: int = 0
    last_beam: int = 0

    FMT: ClassVar[str] = "<9fHHH"


@dataclass
class Segments(Message):
    TYPE: ClassVar[int] = 0x21
    NAME: ClassVar[str] = "segments"
    t_us: int = 0
    segments: list[Segment] = field(default_factory=list)

    def pack(self) -> bytes:
        return _pack_elems(self.t_us, self.segments, Segment, SEGMENTS_MAX, "segments")

    @classmethod
    def unpack(cls, payload: bytes) -> Segments:
        return cls(*_unpack_elems(payload, Segment, SEGMENTS_MAX, "segments"))

    def flat(self) -> list[Field]:
        return _flat_elems(self.t_us, self.segments, Segment, "s")


@dataclass
class Pair:
    local_idx: int = 0
    map_idx: int = 0
    flags: int = 0
    d_psi_rad: float = 0.0
    d_rho_m: float = 0.0
    overlap_m: float = 0.0
    mahal2: float = 0.0

    FMT: ClassVar[str] = "<HHBffff"


@dataclass
class Pairs(Message):
    TYPE: ClassVar[int] = 0x22
    NAME: ClassVar[str] = "pairs"
    t_us: int = 0
    pairs: list[Pair] = field(default_factory=list)

    def pack(self) -> bytes:
        return _pack_elems(self.t_us, self.pairs, Pair, PAIRS_MAX, "pairs")

    @classmethod
    def unpack(cls, payload: bytes) -> Pairs:
        return cls(*_unpack_elems(payload, Pair, PAIRS_MAX, "pairs"))

    def flat(self) -> list[Field]:
        return _flat_elems(self.t_us, self.pairs, Pair, "p")

@dataclass
class Update(Message):
    TYPE: ClassVar[int] = 0x23
    NAME: ClassVar[str] = "update"
    t_us: int = 0
    kind: int = 1
    dim: int = 2
    result: int = 0
    innov0: float = 0.0
    innov1: float = 0.0
    s_aa: float = 0.0
    s_ab: float = 0.0
    s_bb: float = 0.0
    nis: float = 0.0
    test_ratio: float = 0.0

    def pack(self) -> bytes:
        return struct.pack("<IBBh7f", self.t_us, self.kind, self.dim, self.result, self.innov0,
                           self.innov1, self.s_aa, self.s_ab, self.s_bb, self.nis,
                           self.test_ratio)

    @classmethod
    def unpack(cls, payload: bytes) -> Update:
        v = _fixed("<IBBh7f", payload, "update")
        return cls(*(int(x) for x in v[:4]), *(float(x) for x in v[4:]))

    def flat(self) -> list[Field]:
        out = super().flat()
        return [("innov[0]", v) if k == "innov0" else ("innov[1]", v) if k == "innov1" else (k, v)
                for k, v in out]


@dataclass
class Integ(Message):
    """The integrity monitor and the search, once per cycle (version 2)."""

    TYPE: ClassVar[int] = 0x24
    NAME: ClassVar[str] = "integ"
    t_us: int = 0
    flags: int = 0
    state: int = INTEG_TRACKING
    reasons: int = 0
    reloc_status: int = 0
    reloc_reason: int = 0
    n_hyp: int = 0
    bad_ms: int = 0
    explained_share: float = -1.0
    nis_mean: float = 0.0
    best_score: float = 0.0
    second_score: float = 0.0
    best_x_m: float = 0.0
    best_y_m: float = 0.0
    best_theta_rad: float = 0.0
    reloc_ops: int = 0
    lost: int = 0
    degraded: int = 0
    reloc_found: int = 0
    reloc_refused: int = 0
    poses_set: int = 0

    FMT: ClassVar[str] = "<IIBBBBBI7f6I"

    def pack(self) -> bytes:
        if not (0 <= self.state <= INTEG_STATE_MAX and 0 <= self.reloc_status <= RELOC_STATUS_MAX):
            raise HostlinkError("integ: state or reloc_status out of range")
        return struct.pack(self.FMT, *(getattr(self, f.name) for f in fields(self)))

    @classmethod
    def unpack(cls, payload: bytes) -> Integ:
        v = _fixed(cls.FMT, payload, "integ")
        _need(int(v[2]) <= INTEG_STATE_MAX and int(v[4]) <= RELOC_STATUS_MAX,
              "integ: state/reloc_status")
        return cls(*(int(x) for x in v[:8]), *(float(x) for x in v[8:15]),
                   *(int(x) for x in v[15:]))

    @property
    def state_name(self) -> str:
        return INTEG_STATE_NAMES.get(self.state, "?")

    @property
    def reason_names(self) -> list[str]:
        return [n for b, n in INTEG_REASON_NAMES.items() if self.reasons & b]

    @property
    def reloc_status_name(self) -> str:
        return RELOC_STATUS_NAMES.get(self.reloc_status, "?")


@dataclass
class Cmd(Message):
    """Host -> robot: a command (version 2). SET_POSE: args x_m, y_m, theta_rad, sigma_xy_m,
    sigma_theta_rad; RELOCALIZE: no args (zeros). Answered by one CmdResp."""

    TYPE: ClassVar[int] = 0x40
    NAME: ClassVar[str] = "cmd"
    cmd: int = CMD_SET_POSE
    args: list[float] = field(default_factory=lambda: [0.0] * CMD_NARGS)

    def pack(self) -> bytes:
        if len(self.args) != CMD_NARGS or not 0 <= self.cmd <= 255:
            raise HostlinkError(f"cmd: {CMD_NARGS} args and a u8 command")
        return struct.pack(f"<B{CMD_NARGS}f", self.cmd, *self.args)

    @classmethod
    def unpack(cls, payload: bytes) -> Cmd:
        v = _fixed(f"<B{CMD_NARGS}f", payload, "cmd")
        return cls(int(v[0]), [float(x) for x in v[1:]])

    def flat(self) -> list[Field]:
        return [("cmd", self.cmd)] + [(f"arg[{i}]", a) for i, a in enumerate(self.args)]


@dataclass
class CmdResp(Message):
    """Robot -> host: the answer to one Cmd (version 2)."""

    TYPE: ClassVar[int] = 0x41
    NAME: ClassVar[str] = "cmd_resp"
    req_seq: int = 0
    cmd: int = CMD_SET_POSE
    detail: int = 0
    result: int = 0
    state: int = INTEG_TRACKING
    reloc_status: int = 0

    FMT: ClassVar[str] = "<HBBhBB"

    def pack(self) -> bytes:
        if not (0 <= self.state <= INTEG_STATE_MAX and 0 <= self.reloc_status <= RELOC_STATUS_MAX):
            raise HostlinkError("cmd_resp: state or reloc_status out of range")
        return struct.pack(self.FMT, self.req_seq, self.cmd, self.detail, self.result, self.state,
                           self.reloc_status)

    @classmethod
    def unpack(cls, payload: bytes) -> CmdResp:
        v = _fixed(cls.FMT, payload, "cmd_resp")
        _need(int(v[4]) <= INTEG_STATE_MAX and int(v[5]) <= RELOC_STATUS_MAX,
              "cmd_resp: state/reloc_status")
        return cls(*(int(x) for x in v))


@dataclass
class MapReq(Message):
    """Host -> robot: the map upload (issue 14). INFO, COMMIT, ABORT: op only; BEGIN: the map's
    size, its index's grid (nx = ny = 0: none) and the stream's CRC-32; DATA: stream bytes at
    offset. An op this version does not know carries any bytes (`extra`) and is answered
    NOT_FOUND."""

    TYPE: ClassVar[int] = 0x50
    NAME: ClassVar[str] = "map_req"
    op: int = MAP_INFO
    n_lines: int = 0
    nx: int = 0
    ny: int = 0
    n_ids: int = 0
    x0_m: float = 0.0
    y0_m: float = 0.0
    cell_m: float = 0.0
    stream_crc: int = 0
    offset: int = 0
    data: bytes = b""
    extra: bytes = b""

    BEGIN_FMT: ClassVar[str] = "<BHHHIfffI"

    def pack(self) -> bytes:
        if self.op == MAP_BEGIN:
            return struct.pack(self.BEGIN_FMT, self.op, self.n_lines, self.nx, self.ny, self.n_ids,
                               self.x0_m, self.y0_m, self.cell_m, self.stream_crc)
        if self.op == MAP_DATA:
            if not 1 <= len(self.data) <= MAP_DATA_MAX:
                raise HostlinkError(f"map_req: DATA carries 1 .. {MAP_DATA_MAX} bytes")
            return struct.pack("<BIH", self.op, self.offset, len(self.data)) + bytes(self.data)
        if self.op <= MAP_OP_MAX:
            return bytes([self.op])
        if not 0 <= self.op <= 255:
            raise HostlinkError("map_req: op is a u8")
        return bytes([self.op]) + bytes(self.extra)

    @classmethod
    def unpack(cls, payload: bytes) -> MapReq:
        _need(len(payload) >= 1, "map_req: empty")
        op = payload[0]
        if op == MAP_BEGIN:
            v = _fixed(cls.BEGIN_FMT, payload, "map_req begin")
            return cls(int(v[0]), int(v[1]), int(v[2]), int(v[3]), int(v[4]), float(v[5]),
                       float(v[6]), float(v[7]), int(v[8]))
        if op == MAP_DATA:
            _need(len(payload) >= 7, "map_req data: short")
            off, n = struct.unpack_from("<IH", payload, 1)
            _need(1 <= n <= MAP_DATA_MAX and len(payload) == 7 + n, "map_req data: length")
            return cls(op, offset=int(off), data=bytes(payload[7:]))
        if op <= MAP_OP_MAX:
            _need(len(payload) == 1, "map_req: length")
            return cls(op)
        return cls(op, extra=bytes(payload[1:]))

    def flat(self) -> list[Field]:
        out: list[Field] = [("op", self.op)]
        if self.op == MAP_BEGIN:
            out += [("n_lines", self.n_lines), ("nx", self.nx), ("ny", self.ny),
                    ("n_ids", self.n_ids), ("x0_m", self.x0_m), ("y0_m", self.y0_m),
                    ("cell_m", self.cell_m), ("stream_crc", self.stream_crc)]
        elif self.op == MAP_DATA:
            out += [("offset", self.offset), ("n", len(self.data)), ("data_hex", self.data.hex())]
        return out


@dataclass
class MapResp(Message):
    """Robot -> host: the answer to one MapReq (issue 14)."""

    TYPE: ClassVar[int] = 0x51
    NAME: ClassVar[str] = "map_resp"
    req_seq: int = 0
    op: int = MAP_INFO
    source: int = MAP_SRC_NONE
    result: int = 0
    what: int = 0
    bank: int = 0xFF
    n_lines: int = 0
    capacity: int = 0
    item: int = 0
    seq: int = 0
    received: int = 0
    crc: int = 0
    bank_bytes: int = 0

    FMT: ClassVar[str] = "<HBBhBBHHIIIII"

    def pack(self) -> bytes:
        if not (0 <= self.source <= MAP_SRC_MAX and 0 <= self.what <= MAP_WHAT_MAX):
            raise HostlinkError("map_resp: source or what out of range")
        return struct.pack(self.FMT, self.req_seq, self.op, self.source, self.result, self.what,
                           self.bank, self.n_lines, self.capacity, self.item, self.seq,
                           self.received, self.crc, self.bank_bytes)

    @classmethod
    def unpack(cls, payload: bytes) -> MapResp:
        v = _fixed(cls.FMT, payload, "map_resp")
        _need(int(v[2]) <= MAP_SRC_MAX and int(v[4]) <= MAP_WHAT_MAX, "map_resp: source/what")
        return cls(*(int(x) for x in v))


def _value_bytes(vtype: int, value: int | float) -> bytes:
    if vtype == VT_F32:
        return struct.pack("<f", float(value))
    if vtype == VT_I32:
        return struct.pack("<i", int(value))
    return b"\0\0\0\0"


def _value_get(vtype: int, raw: bytes) -> int | float:
    if vtype == VT_F32:
        return float(struct.unpack("<f", raw)[0])
    if vtype == VT_I32:
        return int(struct.unpack("<i", raw)[0])
    return 0


@dataclass
class ParamReq(Message):
    """Host -> robot. LIST: param_id = first id; answered by one ParamResp per parameter and a
    ParamResp with param_id PARAM_END."""

    TYPE: ClassVar[int] = 0x30
    NAME: ClassVar[str] = "param_req"
    op: int = PARAM_GET
    vtype: int = VT_NONE
    param_id: int = 0
    value: int | float = 0

    def pack(self) -> bytes:
        if self.op > PARAM_RESET or self.vtype > VT_I32:
            raise HostlinkError("param request: op or vtype out of range")
        return (struct.pack("<BBH", self.op, self.vtype, self.param_id)
                + _value_bytes(self.vtype, self.value))

    @classmethod
    def unpack(cls, payload: bytes) -> ParamReq:
        _need(len(payload) == 8, "param_req: length")
        op, vt, pid = struct.unpack_from("<BBH", payload)
        _need(op <= PARAM_RESET and vt <= VT_I32, "param_req: op/vtype")
        return cls(op, vt, pid, _value_get(vt, payload[4:8]))


@dataclass
class ParamResp(Message):
    TYPE: ClassVar[int] = 0x31
    NAME: ClassVar[str] = "param_resp"
    req_seq: int = 0
    op: int = PARAM_GET
    vtype: int = VT_NONE
    param_id: int = 0
    value: int | float = 0
    result: int = 0

    @staticmethod
    def op_ok(op: int, result: int) -> bool:
        """A known op; or, in the error answer to a malformed request (result < 0), the request's
        op byte whatever it was (0xFF when the request had none)."""
        return 0 <= op <= PARAM_RESET or (0 <= op <= 0xFF and result < 0)

    def pack(self) -> bytes:
        if not self.op_ok(self.op, self.result) or self.vtype > VT_I32:
            raise HostlinkError("param response: op or vtype out of range")
        return (struct.pack("<HBBH", self.req_seq, self.op, self.vtype, self.param_id)
                + _value_bytes(self.vtype, self.value) + struct.pack("<h", self.result))

    @classmethod
    def unpack(cls, payload: bytes) -> ParamResp:
        _need(len(payload) == 12, "param_resp: length")
        rs, op, vt, pid = struct.unpack_from("<HBBH", payload)
        res = int(struct.unpack_from("<h", payload, 10)[0])
        _need(vt <= VT_I32 and cls.op_ok(op, res), "param_resp: op/vtype")
        return cls(rs, op, vt, pid, _value_get(vt, payload[6:10]), res)


@dataclass
class FullScan:
    """A scan joined from its chunks."""

    t_us: int
    scan_id: int
    start_angle_rad: float
    increment_rad: float
    range_mm: list[int]
    status: list[int]


class ScanAssembler:
    """Joins SCAN chunks by scan_id. A scan whose chunks stop arriving (a lost frame) is
    dropped when the next scan_id starts and counted in `incomplete`."""

    def __init__(self) -> None:
        self.incomplete = 0
        self.complete = 0
        self._cur: Scan | None = None
        self._ranges: list[int | None] = []
        self._status: list[int] = []

    def add(self, chunk: Scan) -> FullScan | None:
        cur = self._cur
        if cur is None or (chunk.scan_id, chunk.n_beams, chunk.t_us) != (
                cur.scan_id, cur.n_beams, cur.t_us):
            if cur is not None:
                self.incomplete += 1
            self._cur = cur = chunk
            self._ranges = [None] * chunk.n_beams
            self._status = [0] * chunk.n_beams
        for i, (r, st) in enumerate(zip(chunk.range_mm, chunk.status, strict=True)):
            self._ranges[chunk.first_beam + i] = r
            self._status[chunk.first_beam + i] = st
        if any(r is None for r in self._ranges):
            return None
        self._cur = None
        self.complete += 1
        return FullScan(cur.t_us, cur.scan_id, cur.start_angle_rad, cur.increment_rad,
                        [int(r or 0) for r in self._ranges], self._status)


MESSAGES: dict[int, type[Message]] = {
    c.TYPE: c
    for c in (Log, Status, Scan, Ticks, Heading, Pose, Segments, Pairs, Update, Integ, ParamReq,
              ParamResp, Cmd, CmdResp, MapReq, MapResp)
}
BY_NAME: dict[str, type[Message]] = {c.NAME: c for c in MESSAGES.values()}


def unpack_payload(type_: int, payload: bytes) -> Message:
    """Parse a payload; raises KeyError for an unknown type, FormatError for a bad layout."""
    return MESSAGES[type_].unpack(payload)


# ---------------------------------------------------------------------------------------------
# Frames
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes


def encode_frame(type_: int, seq: int, payload: bytes, version: int = VERSION) -> bytes:
    """One wire frame (COBS + 0x00). `version` other than VERSION only for tests."""
    if len(payload) > MAX_PAYLOAD:
        raise HostlinkError("payload too long")
    body = struct.pack("<BBH", version, type_, seq & 0xFFFF) + payload
    return cobs_encode(body + struct.pack("<H", crc16(body))) + b"\0"


def decode_message(frame: Frame) -> Message:
    return unpack_payload(frame.type, frame.payload)


class Encoder:
    """Numbers frames; seq wraps 65535 -> 0."""

    def __init__(self, first_seq: int = 0) -> None:
        self.seq = first_seq & 0xFFFF
        self.frames = 0

    def encode(self, msg: Message) -> bytes:
        out = encode_frame(msg.TYPE, self.seq, msg.pack())
        self.seq = (self.seq + 1) & 0xFFFF
        self.frames += 1
        return out


@dataclass
class Counters:
    """The same counters, with the same meaning, as lloc_hostlink_counters_t."""

    frames_ok: int = 0
    crc_errors: int = 0
    cobs_errors: int = 0
    oversize: int = 0
    format_errors: int = 0
    bad_version: int = 0
    unknown_type: int = 0
    lost_frames: int = 0
    seq_resets: int = 0
    bytes: int = 0


_MAX_COBS = MAX_FRAME + MAX_FRAME // 254 + 1  # the C receiver's buffer size


def _payload_ok(type_: int, payload: bytes) -> bool:
    try:
        MESSAGES[type_].unpack(payload)
    except FormatError:
        return False
    return True


class Decoder:
    """Streaming receiver: feed any chunking, get the valid frames; resyncs at each 0x00."""

    def __init__(self) -> None:
        self.counters = Counters()
        self._buf = bytearray()
        self._discarding = False
        self._next_seq: int | None = None
        # the version of the last frame refused for its version (its CRC was good), else None
        self.peer_version: int | None = None

    def feed(self, data: bytes) -> list[Frame]:
        out: list[Frame] = []
        c = self.counters
        c.bytes += len(data)
        start = 0
        while start < len(data):
            z = data.find(b"\0", start)
            chunk = data[start:] if z < 0 else data[start:z]
            if not self._discarding:
                room = _MAX_COBS - len(self._buf)
                if len(chunk) > room:
                    c.oversize += 1
                    self._discarding = True
                    self._buf.clear()
                else:
                    self._buf += chunk
            if z < 0:
                break
            if self._buf and not self._discarding:
                f = self._frame(bytes(self._buf))
                if f is not None:
                    out.append(f)
            self._buf.clear()
            self._discarding = False
            start = z + 1
        return out

    def _frame(self, enc: bytes) -> Frame | None:
        c = self.counters
        try:
            raw = cobs_decode(enc)
        except CobsError:
            c.cobs_errors += 1
            return None
        if len(raw) < HEADER_SIZE + CRC_SIZE:
            c.cobs_errors += 1
            return None
        if len(raw) > MAX_FRAME:
            c.oversize += 1
            return None
        body, crc = raw[:-2], int(struct.unpack("<H", raw[-2:])[0])
        if crc16(body) != crc:
            c.crc_errors += 1
            return None
        if body[0] != VERSION:
            c.bad_version += 1
            self.peer_version = int(body[0])
            return None
        seq = int(struct.unpack_from("<H", body, 2)[0])
        if self._next_seq is not None:
            gap = (seq - self._next_seq) & 0xFFFF
            if gap >= 0x8000:
                c.seq_resets += 1
            else:
                c.lost_frames += gap
        self._next_seq = (seq + 1) & 0xFFFF
        type_ = body[1]
        payload = body[HEADER_SIZE:]
        if type_ not in MESSAGES:
            c.unknown_type += 1
            return None
        if not _payload_ok(type_, payload):
            c.format_errors += 1
            return None
        c.frames_ok += 1
        return Frame(type_, seq, payload)


def same_value(a: int | float | str, b: int | float | str) -> bool:
    """Equality for vector fields: NaN equals NaN; floats compared exactly."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def cycle_budget_bytes(
    n_beams: int = 361,
    n_segments: int = 6,
    n_pairs: int = 6,
    n_updates: int = 7,
    n_counters: int = 16,
    status_every_cycles: int = 10,
) -> float:
    """Wire bytes of one cycle at full telemetry (docs/protocol/hostlink.md, Bandwidth).

    A scan of typical indoor ranges (1-8 m) in SCAN_MAX_BEAMS chunks, ticks, heading, pose,
    segments, pairs, the integrity record, one update record per fused measurement, and a status
    message every
    `status_every_cycles` cycles (amortized).
    """
    enc = Encoder()
    ranges = [1000 + (37 * k) % 7000 for k in range(n_beams)]
    total = 0.0
    for first in range(0, n_beams, SCAN_MAX_BEAMS):
        n = min(SCAN_MAX_BEAMS, n_beams - first)
        total += len(enc.encode(Scan(123456, 1, n_beams, first, -1.5707964, 0.008726646,
                                     ranges[first:first + n], [0] * n)))
    total += len(enc.encode(Ticks(123456, 100000, 100500)))
    total += len(enc.encode(Heading(123456, 0.5, 0.0265, 7)))
    total += len(enc.encode(Pose(123456, 1.0, 2.0, 0.5, 1e-4, 1e-6, 1e-6, 1e-4, 1e-6, 1e-5)))
    seg = Segment(1.0, -1.0, 1.0, 1.0, 0.1, 1.0, 1e-5, 1e-7, 1e-6, 40, 10, 50)
    total += len(enc.encode(Segments(123456, [seg] * n_segments)))
    pair = Pair(1, 2, PAIR_ACCEPTED, 0.01, 0.02, 0.1, 1.5)
    total += len(enc.encode(Pairs(123456, [pair] * n_pairs)))
    total += len(enc.encode(Integ(123456, 0x22, INTEG_TRACKING, 0, 0, 0, 0, 0, 0.95, 1.8)))
    for _ in range(n_updates):
        total += len(enc.encode(Update(123456, 1, 2, 0, 0.01, 0.02, 1e-4, 1e-6, 1e-4, 1.2, 0.1)))
    status = Status(123456, [(k, 1000 + k) for k in range(n_counters)])
    total += len(enc.encode(status)) / status_every_cycles
    return total
