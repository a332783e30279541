"""SICK LMS 2xx codec (lineloc.links.sick): the shared vector files, property tests, and
agreement with the C driver (the same functions called through the shared library)."""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lineloc.links import sick

ROOT = Path(__file__).resolve().parents[2]
VEC = ROOT / "tests" / "vectors" / "sick"


def _rows(name: str) -> list[list[str]]:
    out = []
    for line in (VEC / name).read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            out.append([c.strip() for c in line.split("|")])
    return out


def _hex(text: str) -> bytes:
    return bytes.fromhex(text.replace("-", ""))


# --------------------------------------------------------------------------------------------
# Vector files
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("row", _rows("crc.txt"), ids=lambda r: r[0])
def test_crc_vectors(row: list[str]) -> None:
    assert sick.crc16(_hex(row[1])) == int(row[2], 16)


def _build(spec: str) -> bytes:
    kind, *args = spec.split()
    if kind == "status":
        return sick.build_status()
    if kind == "scan_once":
        return sick.build_request_scan()
    if kind == "variant":
        return sick.build_variant(int(args[0]), int(args[1]))
    if kind == "mode":
        return sick.build_mode(int(args[0], 16))
    if kind == "baud":
        return sick.build_baud(int(args[0]))
    assert kind == "raw"
    return sick.build_telegram(int(args[0], 16), int(args[1], 16), bytes.fromhex("".join(args[2:])))


@pytest.mark.parametrize("row", _rows("requests.txt"), ids=lambda r: r[0])
def test_request_vectors_byte_exact(row: list[str]) -> None:
    if row[2].startswith("ERR_"):
        with pytest.raises(ValueError):
            _build(row[1])
    else:
        assert _build(row[1]) == _hex(row[2])


STREAMS = _rows("streams.txt")


@pytest.mark.parametrize("row", STREAMS, ids=lambda r: r[0])
def test_stream_vectors(row: list[str]) -> None:
    name, cfg, data, want = row[0], row[1], _hex(row[2]), row[3]
    assert sick.describe_stream(data, cfg) == want, name
    # byte at a time gives the same
    a, r, m = sick.parse_scan_cfg(cfg)
    p = sick.Parser()
    evs = [e for b in data for e in p.feed(bytes([b]))]
    got = [sick.describe(e, a, r, m) for e in evs] + [sick.describe_stats(p.stats)]
    assert " ; ".join(got) == want


def test_reference_replies_present() -> None:
    names = {r[0] for r in STREAMS}
    assert {"ack_a0_ok_ref", "b0_181x250cm_ref", "b0_361x1234mm_ref"} <= names
    b0 = next(r for r in STREAMS if r[0] == "b0_361x1234mm_ref")
    data = _hex(b0[2])
    assert len(data) == 732 and data[:7] == bytes.fromhex("02 80 D6 02 B0 69 41")
    assert data[-3:] == bytes.fromhex("10 F8 CC")


# --------------------------------------------------------------------------------------------
# Device side and decoders
# --------------------------------------------------------------------------------------------


def test_b0_geometry_and_range_words() -> None:
    words = [sick.range_word(mm) for mm in [500.0, 8182.0, 8183.0, float("inf"), -1.0]]
    words += [sick.range_word(1000.0, flags=0x20)] + [1234] * 355
    ev = sick.parse_all(sick.encode_b0(words))[0][0]
    s = sick.decode_b0(ev)
    assert s.n == 361 and s.start_angle_rad == pytest.approx(-1.5707963267948966)
    assert s.increment_rad == pytest.approx(0.008726646259971648)
    assert s.range_mm[:2] == [500, 8182]
    assert s.beam_status[2:5] == [sick.BEAM_NO_RETURN] * 3
    assert s.codes[2] == sick.CODE_OVER_MAX
    assert s.range_mm[5] == 1000 and s.flags_any == 0x20


def test_decoders_refuse_malformed() -> None:
    with pytest.raises(sick.SickFormatError):
        sick.decode_a0(sick.Event("telegram", 0x80, 0xA0, b"\x00\x00\x10"))
    with pytest.raises(sick.SickFormatError):
        sick.decode_b0(sick.Event("ack"))
    with pytest.raises(sick.SickFormatError):  # n > MAX_BEAMS, LEN consistent
        n = sick.MAX_BEAMS + 1
        sick.decode_b0(sick.Event("telegram", 0x80, 0xB0, sick.count_word(n).to_bytes(2, "little")
                                  + bytes(2 * n) + b"\x10"))
    assert sick.Status(0xC3).severity == 3 and sick.Status(0xC3).pollution


# --------------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------------

telegrams = st.tuples(st.integers(0, 255), st.integers(0, 255), st.binary(max_size=300))


@given(telegrams)
def test_build_parse_round_trip(t: tuple[int, int, bytes]) -> None:
    adr, cmd, data = t
    evs, stats = sick.parse_all(sick.build_telegram(adr, cmd, data))
    assert evs == [sick.Event("telegram", adr, cmd, data)]
    assert stats.telegrams_ok == 1 and stats.skipped_bytes == 0


@given(st.lists(telegrams, min_size=1, max_size=5), st.data())
def test_arbitrary_chunking(ts: list[tuple[int, int, bytes]], data: st.DataObject) -> None:
    stream = b"".join(sick.build_telegram(*t) for t in ts)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    p = sick.Parser()
    evs: list[sick.Event] = []
    prev = 0
    for c in [*cuts, len(stream)]:
        evs += p.feed(stream[prev:c])
        prev = c
    assert evs == [sick.Event("telegram", *t) for t in ts]


@given(st.binary(max_size=200), st.lists(st.binary(max_size=100), min_size=1, max_size=4),
       st.booleans())
def test_garbage_prefixes(garbage: bytes, payloads: list[bytes], filtered: bool) -> None:
    """Garbage before and between replies never loses a reply; idle bytes after the last one
    complete any false candidate (a telegram is out at most 818 bytes after its end)."""
    tgs = [sick.encode_reply(0xB1, d) for d in payloads]
    stream = garbage + b"".join(tgs[i] + garbage[: i * 7] for i in range(len(tgs)))
    stream += bytes(sick.HEADER_LEN + sick.MAX_PAYLOAD + sick.TRAILER_LEN)
    evs, _ = sick.parse_all(stream, 0x80 if filtered else None)
    got = [e for e in evs if e.kind == "telegram"]
    want = [sick.parse_all(t)[0][0] for t in tgs]
    # garbage may hold real-looking telegrams of its own: ours must come out, in order
    it = iter(got)
    assert all(any(g == w for g in it) for w in want)


# --------------------------------------------------------------------------------------------
# C agreement (the driver in the shared library)
# --------------------------------------------------------------------------------------------


class _CEvent(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint8), ("adr", ctypes.c_uint8), ("cmd", ctypes.c_uint8),
                ("len", ctypes.c_uint16), ("data_len", ctypes.c_uint16),
                ("data", ctypes.POINTER(ctypes.c_uint8))]


def _lib() -> ctypes.CDLL:
    cands = []
    if os.environ.get("LINELOC_LIB_DIR"):
        cands.append(Path(os.environ["LINELOC_LIB_DIR"]) / "liblineloc_f32.so")
    cands.append(ROOT / "build" / "lib" / "liblineloc_f32.so")
    for c in cands:
        if c.exists():
            lib = ctypes.CDLL(str(c))
            if hasattr(lib, "lloc_sick_feed"):
                break
    else:
        pytest.skip("liblineloc_f32.so with the SICK driver not built (make lib)")
    lib.lloc_sick_crc16.restype = ctypes.c_uint16
    lib.lloc_sick_crc16.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
    lib.lloc_sick_feed.restype = ctypes.c_int32
    lib.lloc_sick_feed.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t,
                                   ctypes.POINTER(ctypes.c_size_t)]
    lib.lloc_sick_parser_event.restype = ctypes.POINTER(_CEvent)
    lib.lloc_sick_parser_event.argtypes = [ctypes.c_void_p]
    lib.lloc_sick_parser_init.argtypes = [ctypes.c_void_p]
    lib.lloc_sick_build.restype = ctypes.c_int32
    lib.lloc_sick_build.argtypes = [ctypes.c_uint8, ctypes.c_uint8, ctypes.c_char_p,
                                    ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t,
                                    ctypes.POINTER(ctypes.c_size_t)]
    return lib


def _c_parse(lib: ctypes.CDLL, data: bytes) -> list[sick.Event]:
    state = ctypes.create_string_buffer(4096)  # > sizeof(lloc_sick_parser_t) (~850 bytes)
    lib.lloc_sick_parser_init(state)
    out: list[sick.Event] = []
    off = 0
    used = ctypes.c_size_t()
    while True:
        rc = lib.lloc_sick_feed(state, data[off:], len(data) - off, ctypes.byref(used))
        off += used.value
        if rc != 2:  # LLOC_FRAME_READY
            assert rc == 1 and off == len(data)
            return out
        e = lib.lloc_sick_parser_event(state).contents
        kind = {1: "telegram", 2: "ack", 3: "nak"}[e.kind]
        payload = ctypes.string_at(e.data, e.data_len) if kind == "telegram" else b""
        out.append(sick.Event(kind, e.adr, e.cmd, payload))


@pytest.fixture(scope="module")
def clib() -> ctypes.CDLL:
    return _lib()


def test_c_agrees_on_every_stream_vector(clib: ctypes.CDLL) -> None:
    for row in STREAMS:
        data = _hex(row[2])
        assert _c_parse(clib, data) == sick.parse_all(data)[0], row[0]


@settings(max_examples=200)
@given(st.binary(max_size=400), st.lists(telegrams, max_size=4))
def test_c_agrees_on_random_streams(clib: ctypes.CDLL, garbage: bytes,
                                    ts: list[tuple[int, int, bytes]]) -> None:
    parts = (garbage[: 37 * i] + sick.build_telegram(*t) for i, t in enumerate(ts))
    stream = b"".join(parts) + garbage
    assert _c_parse(clib, stream) == sick.parse_all(stream)[0]
    assert clib.lloc_sick_crc16(stream, len(stream)) == sick.crc16(stream)


@given(telegrams)
def test_c_build_agrees(clib: ctypes.CDLL, t: tuple[int, int, bytes]) -> None:
    adr, cmd, data = t
    out = ctypes.create_string_buffer(1024)
    n = ctypes.c_size_t()
    assert clib.lloc_sick_build(adr, cmd, data, len(data), out, 1024, ctypes.byref(n)) == 0
    assert out.raw[: n.value] == sick.build_telegram(adr, cmd, data)
