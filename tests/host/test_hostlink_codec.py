"""The Python hostlink codec: the shared vectors (the same files the C test reads), independent
CRC/COBS checks, damaged streams, and hypothesis properties (round trip of every message type,
arbitrary chunking, garbage between frames)."""

from __future__ import annotations

import binascii
import ctypes
import math
import random
import struct
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lineloc.links import hostlink as hl

ROOT = Path(__file__).resolve().parents[2]
VEC = ROOT / "tests" / "vectors" / "hostlink"
MIN_FRAME_VECTORS = 30
MIN_STREAM_VECTORS = 16


@dataclass
class Vector:
    kind: str
    name: str
    type_: int = 0
    seq: int = 0
    payload: bytes = b""
    wire: bytes = b""
    fields: list[tuple[str, str]] = field(default_factory=list)
    expect: dict[str, int] = field(default_factory=dict)
    frames: str = ""


def load(path: Path) -> list[Vector]:
    out: list[Vector] = []
    cur: Vector | None = None
    for line in path.read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        if key in ("frame", "stream"):
            cur = Vector(key, rest)
            out.append(cur)
            continue
        assert cur is not None, line
        if key == "type":
            cur.type_ = int(rest.split()[0], 0)
        elif key == "seq":
            cur.seq = int(rest)
        elif key == "payload":
            cur.payload = bytes.fromhex(rest)
        elif key == "wire":
            cur.wire = bytes.fromhex(rest)
        elif key == "field":
            name, _, value = rest.partition(" ")
            cur.fields.append((name, value))
        elif key == "expect":
            name, _, value = rest.partition(" ")
            cur.expect[name] = int(value)
        elif key == "frames":
            cur.frames = rest
        elif key == "end":
            cur = None
        else:
            raise AssertionError(f"unknown key {key}")
    return out


FRAMES = load(VEC / "frames.txt")
STREAMS = load(VEC / "streams.txt")
TICK_WIRE = bytes.fromhex("03021101020101010202010102030101031add00")  # README: worked by hand


def _same(text: str, value: int | float | str) -> bool:
    if isinstance(value, str):
        return value == ("" if text == "-" else text)
    want = float(text)
    if math.isnan(want):
        return isinstance(value, float) and math.isnan(value)
    return want == value


# --------------------------------------------------------------------------------------------
# Independent checks
# --------------------------------------------------------------------------------------------


def test_crc_check_value_and_independent_crc() -> None:
    # 0x29B1: the published check value of CRC-16/CCITT-FALSE ("123456789")
    assert hl.crc16(b"123456789") == hl.crc16_bitwise(b"123456789") == 0x29B1
    rng = random.Random(5)
    bodies = [hl.cobs_decode(v.wire[:-1])[:-2] for v in FRAMES]
    bodies += [bytes(rng.randrange(256) for _ in range(rng.randrange(300))) for _ in range(200)]
    for body in bodies:
        assert hl.crc16(body) == hl.crc16_bitwise(body)
    assert hl.crc16(b"89", hl.crc16(b"1234567")) == 0x29B1  # chaining, as the C side does


@pytest.mark.parametrize(
    ("raw", "enc"),
    [
        (b"", "01"),
        (b"\0", "0101"),
        (b"\0\0", "010101"),
        (bytes.fromhex("11220033"), "0311220233"),
        (bytes.fromhex("11223344"), "0511223344"),
        (bytes.fromhex("11000000"), "0211010101"),
        (bytes(range(1, 255)), "ff" + bytes(range(1, 255)).hex()),
        (bytes(range(1, 256)), "ff" + bytes(range(1, 255)).hex() + "02ff"),
        (bytes(range(2, 256)) + b"\0", "ff" + bytes(range(2, 256)).hex() + "0101"),
        (bytes(range(3, 256)) + b"\0\x01", "fe" + bytes(range(3, 256)).hex() + "0201"),
    ],
)
def test_cobs_known_examples(raw: bytes, enc: str) -> None:
    assert hl.cobs_encode(raw).hex() == enc
    assert hl.cobs_decode(bytes.fromhex(enc)) == raw


def test_hand_computed_frame() -> None:
    assert hl.Encoder().encode(hl.Ticks(1, 2, 3)) == TICK_WIRE
    body = bytes.fromhex("01110000" "01000000" "02000000" "03000000")
    assert binascii.crc_hqx(body, 0xFFFF) == 0x3557


# --------------------------------------------------------------------------------------------
# Shared vectors
# --------------------------------------------------------------------------------------------


def test_vector_files_are_complete() -> None:
    assert len(FRAMES) >= MIN_FRAME_VECTORS
    assert len(STREAMS) >= MIN_STREAM_VECTORS
    assert {v.type_ for v in FRAMES} == set(hl.MESSAGES)


@pytest.mark.parametrize("v", FRAMES, ids=[v.name for v in FRAMES])
def test_frame_vector(v: Vector) -> None:
    d = hl.Decoder()
    assert d.feed(v.wire) == [hl.Frame(v.type_, v.seq, v.payload)]
    msg = hl.unpack_payload(v.type_, v.payload)
    flat = msg.flat()
    assert [k for k, _ in flat] == [k for k, _ in v.fields]
    for (k, got), (_, text) in zip(flat, v.fields, strict=True):
        assert _same(text, got), (v.name, k, got, text)
    assert msg.pack() == v.payload
    assert hl.encode_frame(v.type_, v.seq, v.payload) == v.wire


@pytest.mark.parametrize("v", STREAMS, ids=[v.name for v in STREAMS])
@pytest.mark.parametrize("chunk", [0, 1, 5])
def test_stream_vector(v: Vector, chunk: int) -> None:
    d = hl.Decoder()
    frames: list[hl.Frame] = []
    step = chunk or max(1, len(v.wire))
    for i in range(0, len(v.wire), step):
        frames += d.feed(v.wire[i : i + step])
    assert vars(d.counters) == v.expect
    assert (" ".join(str(f.seq) for f in frames) or "-") == v.frames


def test_vectors_are_current() -> None:
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_hostlink_vectors.py"),
                        "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


# --------------------------------------------------------------------------------------------
# Damaged streams
# --------------------------------------------------------------------------------------------


def _errors(c: hl.Counters) -> int:
    return (c.crc_errors + c.cobs_errors + c.oversize + c.format_errors + c.bad_version
            + c.unknown_type)


@pytest.mark.parametrize("v", FRAMES[::4], ids=[v.name for v in FRAMES[::4]])
def test_truncation_at_every_byte(v: Vector) -> None:
    for k in range(len(v.wire) - 1):
        d = hl.Decoder()
        assert d.feed(v.wire[:k]) == []
        assert d.feed(b"\0") == []
        assert _errors(d.counters) == (1 if k else 0)
        assert d.feed(v.wire) == [hl.Frame(v.type_, v.seq, v.payload)]


@pytest.mark.parametrize("v", FRAMES[::4], ids=[v.name for v in FRAMES[::4]])
def test_bad_crc_at_every_position(v: Vector) -> None:
    raw = bytearray(hl.cobs_decode(v.wire[:-1]))
    for pos in range(len(raw)):
        raw[pos] ^= 0x20
        d = hl.Decoder()
        assert d.feed(hl.cobs_encode(bytes(raw)) + b"\0") == []
        assert d.counters.crc_errors == 1
        raw[pos] ^= 0x20


def test_every_split_point() -> None:
    stream = b"".join(v.wire for v in FRAMES[:8])
    want = [hl.Frame(v.type_, v.seq, v.payload) for v in FRAMES[:8]]
    for k in range(len(stream) + 1):
        d = hl.Decoder()
        assert d.feed(stream[:k]) + d.feed(stream[k:]) == want


def test_oversize_then_resync() -> None:
    d = hl.Decoder()
    assert d.feed(b"\x01" * 5000) == []
    assert d.feed(b"\x01" * 5000 + b"\0" + TICK_WIRE) == [hl.Frame(0x11, 0, struct.pack("<III",
                                                                                         1, 2, 3))]
    assert d.counters.oversize == 1
    big = hl.encode_frame(0x7F, 0, bytes(hl.MAX_PAYLOAD))
    assert d.feed(big) == [] and d.counters.unknown_type == 1
    with pytest.raises(hl.HostlinkError):
        hl.encode_frame(0x7F, 0, bytes(hl.MAX_PAYLOAD + 1))


def test_seq_wrap_and_loss() -> None:
    e = hl.Encoder(65534)
    d = hl.Decoder()
    frames = [e.encode(hl.Ticks(i, 0, 0)) for i in range(6)]  # 65534, 65535, 0, 1, 2, 3
    got = d.feed(frames[0] + frames[1] + frames[2] + frames[5])
    assert [f.seq for f in got] == [65534, 65535, 0, 3]
    assert d.counters.lost_frames == 2 and d.counters.seq_resets == 0


def test_message_validation() -> None:
    with pytest.raises(hl.FormatError):
        hl.Ticks.unpack(bytes(11))
    with pytest.raises(hl.FormatError):
        hl.Scan.unpack(struct.pack("<IHHHHff", 0, 0, 10, 5, 6, 0.0, 0.0) + bytes(18))
    with pytest.raises(hl.HostlinkError):
        hl.Segments(0, [hl.Segment()] * (hl.SEGMENTS_MAX + 1)).pack()
    with pytest.raises(hl.HostlinkError):
        hl.Log(0, 0, b"x" * (hl.LOG_MAX_TEXT + 1)).pack()
    with pytest.raises(KeyError):
        hl.unpack_payload(0x7F, b"")
    # version 2: the integrity record's enums, the command layouts
    with pytest.raises(hl.HostlinkError):
        hl.Integ(state=hl.INTEG_STATE_MAX + 1).pack()
    with pytest.raises(hl.HostlinkError):
        hl.Integ(reloc_status=hl.RELOC_STATUS_MAX + 1).pack()
    bad = bytearray(hl.Integ().pack())
    bad[8] = 3
    with pytest.raises(hl.FormatError):
        hl.Integ.unpack(bytes(bad))
    with pytest.raises(hl.FormatError):
        hl.Integ.unpack(hl.Integ().pack()[:-1])
    with pytest.raises(hl.HostlinkError):
        hl.Cmd(hl.CMD_SET_POSE, [0.0] * 4).pack()
    with pytest.raises(hl.FormatError):
        hl.Cmd.unpack(hl.Cmd().pack() + b"\0")
    with pytest.raises(hl.HostlinkError):
        hl.CmdResp(state=3).pack()
    assert len(hl.Integ().pack()) == 69 and len(hl.Cmd().pack()) == 21
    assert len(hl.CmdResp().pack()) == 8
    g = hl.Integ(state=hl.INTEG_LOST, reasons=0x11, reloc_status=1)
    assert (g.state_name, g.reason_names, g.reloc_status_name) == (
        "LOST", ["UNEXPLAINED", "COMMAND"], "SEARCHING")


def test_param_resp_error_answer_echoes_any_op() -> None:
    """Issue 15: the answer to a malformed request carries its op byte whatever it was, with a
    negative result; with result 0 the op must be a known one."""
    r = hl.ParamResp(req_seq=41, op=9, vtype=hl.VT_NONE, param_id=0x1234, result=-12)
    back = hl.ParamResp.unpack(r.pack())
    assert (back.req_seq, back.op, back.param_id, back.result) == (41, 9, 0x1234, -12)
    assert hl.ParamResp.unpack(hl.ParamResp(op=0xFF, result=-9).pack()).op == 0xFF
    with pytest.raises(hl.HostlinkError):
        hl.ParamResp(op=9, result=0).pack()
    with_value = hl.ParamResp(op=9, vtype=hl.VT_F32, param_id=0x0101, value=0.5, result=-12)
    assert hl.ParamResp.unpack(with_value.pack()).value == 0.5  # the value in force of a known id
    bad = bytearray(hl.ParamResp(op=9, result=-12).pack())
    bad[10:12] = b"\0\0"  # result 0 with op 9
    with pytest.raises(hl.FormatError):
        hl.ParamResp.unpack(bytes(bad))


def test_another_version_is_refused_and_named() -> None:
    """A frame of another version is counted bad_version (as before) and its version kept, so a
    tool can say which side to update; a good frame does not clear it."""
    d = hl.Decoder()
    assert d.peer_version is None
    tick = hl.Ticks(1, 2, 3).pack()
    assert d.feed(hl.encode_frame(hl.Ticks.TYPE, 0, tick, version=1)) == []
    assert d.counters.bad_version == 1 and d.peer_version == 1
    assert len(d.feed(hl.encode_frame(hl.Ticks.TYPE, 1, tick))) == 1
    assert d.peer_version == 1
    err = str(hl.VersionError(1))
    assert "robot speaks hostlink version 1, this lineloc speaks version 2" in err
    assert "update the firmware" in err
    assert "update this tool" in str(hl.VersionError(3))
    # a damaged frame says nothing about the version (its CRC fails first)
    d = hl.Decoder()
    w = bytearray(hl.encode_frame(hl.Ticks.TYPE, 0, tick, version=1))
    w[3] ^= 0x40
    d.feed(bytes(w))
    assert d.peer_version is None


# --------------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------------

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
f32 = st.floats(width=32, allow_nan=False)
f32n = st.floats(width=32)  # NaN allowed where the schema says "NaN = not computed"


@st.composite
def scans(draw: st.DrawFn) -> hl.Scan:
    count = draw(st.integers(1, hl.SCAN_MAX_BEAMS))
    n_beams = draw(st.integers(count, 0xFFFF))
    first = draw(st.integers(0, n_beams - count))
    return hl.Scan(draw(u32), draw(u16), n_beams, first, draw(f32), draw(f32),
                   draw(st.lists(u16, min_size=count, max_size=count)),
                   draw(st.lists(u8, min_size=count, max_size=count)))


segments = st.builds(hl.Segment, *([f32] * 9), u16, u16, u16)
pairs = st.builds(hl.Pair, u16, u16, u8, f32, f32, f32, f32n)
messages = st.one_of(
    st.builds(hl.Log, u32, st.integers(0, 3), st.binary(max_size=hl.LOG_MAX_TEXT)),
    st.builds(hl.Status, u32, st.lists(st.tuples(u16, u32), max_size=hl.STATUS_MAX)),
    scans(),
    st.builds(hl.Ticks, u32, u32, u32),
    st.builds(hl.Heading, u32, f32, f32, u8),
    st.builds(hl.Pose, u32, *([f32] * 9)),
    st.builds(hl.Segments, u32, st.lists(segments, max_size=hl.SEGMENTS_MAX)),
    st.builds(hl.Pairs, u32, st.lists(pairs, max_size=hl.PAIRS_MAX)),
    st.builds(hl.Update, u32, st.integers(1, 2), st.integers(1, 2), st.integers(-32768, 32767),
              *([f32] * 7)),
    st.builds(hl.ParamReq, st.integers(0, 4), st.just(hl.VT_F32), u16, f32),
    st.builds(hl.ParamReq, st.integers(0, 4), st.just(hl.VT_I32), u16,
              st.integers(-(2**31), 2**31 - 1)),
    st.builds(hl.ParamResp, u16, st.integers(0, 4), st.just(hl.VT_I32), u16,
              st.integers(-(2**31), 2**31 - 1), st.integers(-32768, 32767)),
    st.builds(hl.ParamResp, u16, st.integers(0, 4), st.just(hl.VT_NONE), u16, st.just(0),
              st.integers(-32768, 32767)),
    st.builds(hl.Integ, u32, u32, st.integers(0, hl.INTEG_STATE_MAX), u8,
              st.integers(0, hl.RELOC_STATUS_MAX), u8, u8, u32, *([f32n] * 7), *([u32] * 6)),
    st.builds(hl.Cmd, u8, st.lists(f32n, min_size=hl.CMD_NARGS, max_size=hl.CMD_NARGS)),
    st.builds(hl.CmdResp, u16, u8, u8, st.integers(-32768, 32767),
              st.integers(0, hl.INTEG_STATE_MAX), st.integers(0, hl.RELOC_STATUS_MAX)),
)


def _flat_equal(a: hl.Message, b: hl.Message) -> bool:
    return all(ka == kb and hl.same_value(va, vb)
               for (ka, va), (kb, vb) in zip(a.flat(), b.flat(), strict=True))


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(msg=messages, seq=u16)
def test_round_trip_every_type(msg: hl.Message, seq: int) -> None:
    wire = hl.encode_frame(msg.TYPE, seq, msg.pack())
    assert 0 not in wire[:-1] and wire[-1] == 0
    d = hl.Decoder()
    (frame,) = d.feed(wire)
    assert frame.seq == seq and frame.type == msg.TYPE
    back = hl.decode_message(frame)
    assert type(back) is type(msg)
    assert _flat_equal(back, msg)


@settings(max_examples=100, suppress_health_check=[HealthCheck.too_slow])
@given(msgs=st.lists(messages, min_size=1, max_size=6), data=st.data())
def test_arbitrary_chunking(msgs: list[hl.Message], data: st.DataObject) -> None:
    e = hl.Encoder(data.draw(u16))
    stream = b"".join(e.encode(m) for m in msgs)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=20)))
    d = hl.Decoder()
    got: list[hl.Frame] = []
    prev = 0
    for c in [*cuts, len(stream)]:
        got += d.feed(stream[prev:c])
        prev = c
    assert [f.type for f in got] == [m.TYPE for m in msgs]
    assert d.counters.frames_ok == len(msgs) and _errors(d.counters) == 0
    assert d.counters.lost_frames == 0


@settings(max_examples=100, suppress_health_check=[HealthCheck.too_slow])
@given(msgs=st.lists(messages, min_size=1, max_size=5),
       garbage=st.lists(st.binary(max_size=40), min_size=5, max_size=5))
def test_garbage_between_frames(msgs: list[hl.Message], garbage: list[bytes]) -> None:
    """Garbage closed by a 0x00 never costs a frame and never yields one."""
    e = hl.Encoder()
    stream = b"".join(g + b"\0" + e.encode(m) for g, m in zip(garbage, msgs, strict=False))
    d = hl.Decoder()
    got = d.feed(stream)
    assert [hl.decode_message(f).pack() for f in got] == [m.pack() for m in msgs]


@settings(max_examples=200)
@given(data=st.binary(max_size=3000))
def test_random_bytes_never_crash(data: bytes) -> None:
    d = hl.Decoder()
    for f in d.feed(data):
        hl.decode_message(f)  # whatever is delivered also unpacks
    assert d.counters.bytes == len(data)


# --------------------------------------------------------------------------------------------
# C and Python side by side: the firmware receiver (through the shared library) and the
# Python Decoder see the same bytes and must agree on every counter and every frame.
# --------------------------------------------------------------------------------------------


class _CCounters(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint32) for n in vars(hl.Counters())]


class _CFrame(ctypes.Structure):
    _fields_ = [("type", ctypes.c_uint8), ("check", ctypes.c_int8), ("seq", ctypes.c_uint16),
                ("payload", ctypes.POINTER(ctypes.c_uint8)), ("len", ctypes.c_size_t)]


class _CRx(ctypes.Structure):  # mirrors lloc_hostlink_rx_t
    _fields_ = [("n", ctypes.c_uint16), ("discarding", ctypes.c_bool),
                ("have_seq", ctypes.c_bool), ("keep_refused", ctypes.c_bool),
                ("next_seq", ctypes.c_uint16), ("frame", _CFrame), ("cnt", _CCounters),
                ("buf", ctypes.c_uint8 * (hl.MAX_FRAME + hl.MAX_FRAME // 254 + 1))]


LLOC_FRAME_READY = 2


def _clib() -> ctypes.CDLL:
    try:
        from lineloc.core import load_core

        lib = load_core().lib
    except Exception as exc:  # any load failure means: no library built
        pytest.skip(f"C library not available: {exc}")
    if not hasattr(lib, "lloc_hostlink_rx_feed"):
        pytest.skip("C library built without the hostlink")
    lib.lloc_hostlink_rx_feed.restype = ctypes.c_int32
    lib.lloc_hostlink_rx_feed.argtypes = [ctypes.POINTER(_CRx), ctypes.c_char_p,
                                          ctypes.c_size_t, ctypes.POINTER(ctypes.c_size_t)]
    lib.lloc_hostlink_frame_encode.restype = ctypes.c_int32
    lib.lloc_hostlink_frame_encode.argtypes = [ctypes.c_uint8, ctypes.c_uint16, ctypes.c_char_p,
                                               ctypes.c_size_t, ctypes.c_char_p,
                                               ctypes.c_size_t, ctypes.POINTER(ctypes.c_size_t)]
    lib.lloc_hostlink_payload_check.restype = ctypes.c_int32
    lib.lloc_hostlink_payload_check.argtypes = [ctypes.c_uint8, ctypes.c_char_p, ctypes.c_size_t]
    return lib


def _c_decode(lib: ctypes.CDLL, data: bytes) -> tuple[list[hl.Frame], dict[str, int]]:
    rx = _CRx()  # zeroed = lloc_hostlink_rx_init
    frames: list[hl.Frame] = []
    pos = 0
    used = ctypes.c_size_t(0)
    while pos < len(data):
        st_ = lib.lloc_hostlink_rx_feed(ctypes.byref(rx), data[pos:], len(data) - pos,
                                        ctypes.byref(used))
        pos += used.value
        if st_ == LLOC_FRAME_READY:
            f = rx.frame
            frames.append(hl.Frame(f.type, f.seq, ctypes.string_at(f.payload, f.len)))
    cnt = {n: getattr(rx.cnt, n) for n in vars(hl.Counters())}
    return frames, cnt


def test_c_receiver_agrees_on_vectors() -> None:
    lib = _clib()
    for v in STREAMS:
        frames, cnt = _c_decode(lib, v.wire)
        assert cnt == v.expect, v.name
    stream = b"".join(v.wire for v in FRAMES)
    frames, cnt = _c_decode(lib, stream)
    assert frames == [hl.Frame(v.type_, v.seq, v.payload) for v in FRAMES]
    assert cnt["bytes"] == len(stream)  # also proves the ctypes mirror matches the C layout


@st.composite
def hostile_streams(draw: st.DrawFn) -> bytes:
    """Valid frames, frames with a random (CRC-correct) payload, bit errors, garbage."""
    parts: list[bytes] = []
    for _ in range(draw(st.integers(1, 8))):
        kind = draw(st.integers(0, 4))
        seq = draw(u16)
        if kind == 0:
            m = draw(messages)
            parts.append(hl.encode_frame(m.TYPE, seq, m.pack()))
        elif kind == 1:  # a known or unknown type with a payload of random length
            t = draw(st.sampled_from([*hl.MESSAGES, 0x00, 0x7F, 0xFF]))
            parts.append(hl.encode_frame(t, seq, draw(st.binary(max_size=64))))
        elif kind == 2:  # a valid frame with one byte changed
            m = draw(messages)
            w = bytearray(hl.encode_frame(m.TYPE, seq, m.pack()))
            i = draw(st.integers(0, len(w) - 1))
            w[i] = draw(u8)
            parts.append(bytes(w))
        elif kind == 3:
            parts.append(draw(st.binary(max_size=80)))
        else:  # another protocol version
            v = draw(st.integers(0, 255).filter(lambda v: v != hl.VERSION))
            parts.append(hl.encode_frame(0x11, seq, bytes(12), version=v))
    return b"".join(parts)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(data=hostile_streams())
def test_c_and_python_receivers_agree(data: bytes) -> None:
    lib = _clib()
    d = hl.Decoder()
    py_frames = d.feed(data)
    c_frames, c_cnt = _c_decode(lib, data)
    assert c_frames == py_frames
    assert c_cnt == vars(d.counters)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(msg=messages, seq=u16)
def test_c_encoder_and_layout_check_agree(msg: hl.Message, seq: int) -> None:
    lib = _clib()
    payload = msg.pack()
    assert lib.lloc_hostlink_payload_check(msg.TYPE, payload, len(payload)) == 0
    out = ctypes.create_string_buffer(2048)
    n = ctypes.c_size_t(0)
    assert lib.lloc_hostlink_frame_encode(msg.TYPE, seq, payload, len(payload), out, 2048,
                                          ctypes.byref(n)) == 0
    assert out.raw[: n.value] == hl.encode_frame(msg.TYPE, seq, payload)


def test_scan_assembler_joins_chunks_and_counts_incomplete() -> None:
    a = hl.ScanAssembler()
    chunks = [hl.unpack_payload(v.type_, v.payload) for v in FRAMES
              if v.name.startswith("scan_chunk")]
    assert len(chunks) == 2
    c0, c1 = chunks
    assert isinstance(c0, hl.Scan) and isinstance(c1, hl.Scan)
    assert a.add(c0) is None
    full = a.add(c1)
    assert full is not None and len(full.range_mm) == 361 and full.scan_id == 77
    assert full.range_mm[:256] == c0.range_mm and full.range_mm[256:] == c1.range_mm
    # chunk 1 of the next scan is lost: that scan is counted incomplete when the one after starts
    nxt = hl.Scan(c0.t_us + 1, 78, 361, 0, 0.0, 0.0, c0.range_mm, c0.status)
    assert a.add(nxt) is None
    after = hl.Scan(c0.t_us + 2, 79, 361, 0, 0.0, 0.0, c0.range_mm, c0.status)
    assert a.add(after) is None
    assert a.incomplete == 1 and a.complete == 1


def test_doc_bandwidth_figure() -> None:
    """The bandwidth figure in docs/protocol/hostlink.md is the one the encoder gives."""
    import re
    from pathlib import Path

    from lineloc.links.hostlink import cycle_budget_bytes

    doc = (Path(__file__).resolve().parents[2] / "docs/protocol/hostlink.md").read_text()
    m = re.search(r"\*\*(\d+) bytes on the wire\*\*", doc)
    assert m, "bandwidth figure missing from docs/protocol/hostlink.md"
    assert int(m.group(1)) == round(cycle_budget_bytes())


# --- the map upload (issue 14) -------------------------------------------------------------


def test_map_req_round_trips_every_op() -> None:
    msgs = [hl.MapReq(hl.MAP_INFO), hl.MapReq(hl.MAP_COMMIT), hl.MapReq(hl.MAP_ABORT),
            hl.MapReq(hl.MAP_BEGIN, 2016, 30, 40, 99999, -1.5, 2.25, 2.0, 0xFFFFFFFF),
            hl.MapReq(hl.MAP_DATA, offset=123, data=b"\x00\x01" * 480),
            hl.MapReq(0x90, extra=b"later")]
    for m in msgs:
        p = m.pack()
        assert len(p) <= hl.MAX_PAYLOAD
        assert hl.MapReq.unpack(p) == m
    assert len(hl.MapReq(hl.MAP_BEGIN).pack()) == 27
    assert len(hl.MapResp().pack()) == 32


def test_map_req_bad_payloads_refused() -> None:
    with pytest.raises(hl.HostlinkError):
        hl.MapReq(hl.MAP_DATA, data=b"").pack()
    with pytest.raises(hl.HostlinkError):
        hl.MapReq(hl.MAP_DATA, data=bytes(hl.MAP_DATA_MAX + 1)).pack()
    good = hl.MapReq(hl.MAP_DATA, offset=0, data=bytes(10)).pack()
    for bad in (b"", good[:-1], good + b"\x00", bytes([hl.MAP_COMMIT, 0]),
                hl.MapReq(hl.MAP_BEGIN).pack()[:-1]):
        with pytest.raises(hl.FormatError):
            hl.MapReq.unpack(bad)
    r = bytearray(hl.MapResp().pack())
    r[3] = hl.MAP_SRC_MAX + 1
    with pytest.raises(hl.FormatError):
        hl.MapResp.unpack(bytes(r))
    with pytest.raises(hl.HostlinkError):
        hl.MapResp(what=hl.MAP_WHAT_MAX + 1).pack()


def test_map_resp_through_a_frame() -> None:
    m = hl.MapResp(7, hl.MAP_BEGIN, hl.MAP_SRC_SCAN, -2, 1, 0xFF, 2016, 24, 0, 0, 0, 0, 0)
    frames = hl.Decoder().feed(hl.Encoder(5).encode(m))
    assert len(frames) == 1 and hl.decode_message(frames[0]) == m
