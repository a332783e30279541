#!/usr/bin/env python3
"""Write the seed corpora of the libFuzzer harnesses (tools/fuzz/corpus/<harness>/) from the
project's test vectors (tests/vectors/) and a few inputs built here in each harness's input
layout (the comment at the top of tools/fuzz/fuzz_<harness>.c). Deterministic; run it again after
the vectors change and commit the result:

    PYTHONPATH=host .venv/bin/python tools/fuzz/seed_corpus.py
"""

from __future__ import annotations

import hashlib
import math
import shutil
import struct
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tools" / "fuzz" / "corpus"
VEC = ROOT / "tests" / "vectors"

# fuzz_sick.c prv_cfgs: the scan layout index of each "angle/res/mode" column value
SICK_CFGS = {"-": 0, "180/50/8m": 0, "180/100/8m": 1, "100/25/32m": 2, "100/50/16m": 3,
             "100/100/16bit": 4, "180/50/16m": 5, "180/100/32m": 6, "100/25/8m": 7}
# fuzz_can.c prv_ids: the selector of each frame id
CAN_IDS = {0x100: 0, 0x180: 1, 0x181: 2, 0x182: 3, 0x183: 4, 0x610: 5, 0x611: 6, 0x612: 7,
           0x613: 8, 0x614: 9, 0x615: 10}


def put(corpus: dict[str, dict[str, bytes]], harness: str, name: str, data: bytes) -> None:
    corpus.setdefault(harness, {})
    if data not in corpus[harness].values():
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:60]
        corpus[harness][safe] = data


def hexbytes(s: str) -> bytes:
    s = s.strip()
    return b"" if s == "-" else bytes.fromhex(s.replace(" ", ""))


def sick(c: dict[str, dict[str, bytes]]) -> None:
    for f in ("streams.txt", "crc.txt"):
        for line in (VEC / "sick" / f).read_text().splitlines():
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            cols = [x.strip() for x in line.split("|")]
            if f == "streams.txt":
                sel = SICK_CFGS.get(cols[1], 0)
                put(c, "sick", cols[0], bytes([sel, 1]) + hexbytes(cols[2]))
                put(c, "sick", cols[0] + "_adr80", bytes([sel | 0x80, 7]) + hexbytes(cols[2]))
            else:
                put(c, "sick", "crc_" + cols[0], bytes([0, 3]) + hexbytes(cols[1]))


def hostlink(c: dict[str, dict[str, bytes]]) -> None:
    stream = b""
    for f in ("frames.txt", "streams.txt"):
        name, typ, payload = "", 0, b""
        for line in (VEC / "hostlink" / f).read_text().splitlines():
            w = line.split()
            if not w or w[0].startswith("#"):
                continue
            if w[0] in ("frame", "stream"):
                name = w[1]
            elif w[0] == "type":
                typ = int(w[1], 16)
            elif w[0] == "payload":
                payload = bytes.fromhex(w[1]) if len(w) > 1 else b""
            elif w[0] == "wire" and len(w) > 1:
                wire = bytes.fromhex(w[1])
                put(c, "hostlink", f"{f[:-4]}_{name}", bytes([0, 5]) + wire)
                if f == "frames.txt":
                    put(c, "hostlink", f"payload_{name}", bytes([1, typ]) + payload)
                    stream += wire
    put(c, "hostlink", "all_frames_stream", bytes([2, 9]) + stream)


def slcan(c: dict[str, dict[str, bytes]]) -> None:
    seeds = {
        "setup_open_frames": (b"C\rS6\rZ1\rO\rt1238010203040506070\rT1234567F2AABB\r"
                              b"r1230\rR000001238\rF\rC\r"),
        "info": b"V\rv\rN\r\rM00000000\rm00000000\rs031C\rL\rt7FF0\rC\r",
        "frames_ts": b"O\rt100844856AFF00000000EA60\rt6108020000000000000012AB\r",
        "crlf_garbage": b"t123\r\n\x00\x80t12380102030405060708090A0B0C\rX\rZ2\r",
    }
    for k, v in seeds.items():
        put(c, "slcan", k, v)


def can(c: dict[str, dict[str, bytes]]) -> None:
    enc = bytes([10])  # max_counter_jump
    enc += struct.pack("<3f", 1.5, -2.0, 0.25)
    enc += struct.pack("<9f", 1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 4e-4)
    enc += bytes([0x0F]) + struct.pack("<4I", 100, 3, 4, 1)
    enc += bytes([0, 1, 1, 0, 0, 0]) + struct.pack("<I", 3) + struct.pack("<3f", 0.8, 0.3, 0.9)
    enc += struct.pack("<I", 700)
    for f in sorted((VEC / "can").glob("*.txt")):
        recs = b""
        for line in f.read_text().splitlines():
            w = line.split()
            if len(w) >= 5 and w[0] == "frame":
                fid, dlc, data = int(w[2], 16), int(w[3]), bytes.fromhex(w[4])
                recs += bytes([CAN_IDS.get(fid, 15), dlc]) + data.ljust(8, b"\0")
                recs += struct.pack("<H", 1000)
        if recs:
            put(c, "can", f.stem, enc + recs[: 12 * 40])


def config_store(c: dict[str, dict[str, bytes]]) -> None:
    put(c, "config_store", "saved_banks", b"\x01")
    put(c, "config_store", "saved_banks_fixed", b"\x07" + bytes(64))
    put(c, "config_store", "blank_banks", b"\x00" + b"\xff" * 64)
    put(c, "config_store", "fixed_headers_over_blank", b"\x06" + b"\xff" * 64)


def map_rows(n: int) -> list[list[float]]:
    rows = []
    for i in range(n):
        y = 1.0 + i
        rows.append([0.0, y, 2.0, y, math.pi / 2, y, 1e-4, 0.0, 1e-4])
    return rows


def map_store(c: dict[str, dict[str, bytes]]) -> None:
    for n, grid in ((2, True), (5, False), (12, True)):
        rows = map_rows(n)
        stream = b"".join(struct.pack("<9f", *r) for r in rows)
        nx = ny = 1 if grid else 0
        n_ids = n if grid else 0
        if grid:
            stream += struct.pack("<2I", 0, n) + struct.pack(f"<{n}H", *range(n))
        desc = bytes([n, nx, ny, n_ids]) + struct.pack("<3f", -10.0, -10.0, 40.0)
        desc += struct.pack("<I", zlib.crc32(stream))
        name = f"upload_{n}_lines{'_grid' if grid else ''}"
        put(c, "map_store", name, b"\x03" + desc + stream + bytes(12))
        put(c, "map_store", f"upload_{n}_abort", b"\x07" + desc + stream)
    put(c, "map_store", "load_blank", b"\x00")
    put(c, "map_store", "load_fixed_headers", b"\x06" + bytes(256))


def room_scan(n: int, start: float, inc: float, w: float, h: float, cx: float, cy: float) -> bytes:
    out = b""
    for i in range(n):
        a = start + i * inc
        ca, sa = math.cos(a), math.sin(a)
        t = min(((w - cx) / ca) if ca > 1e-9 else ((-cx) / ca) if ca < -1e-9 else 1e9,
                ((h - cy) / sa) if sa > 1e-9 else ((-cy) / sa) if sa < -1e-9 else 1e9)
        mm = max(0, min(65535, round(t * 1000.0 + 3.0 * math.sin(17.0 * i))))
        out += struct.pack("<HB", mm, 0)
    return out


def lines(c: dict[str, dict[str, bytes]]) -> None:
    half, deg, hdeg = math.pi / 2, math.pi / 180, math.pi / 360
    for name, flags, n, start, inc in (("room_361_lsq", 0x08, 361, -half, hdeg),
                                       ("room_361_split_merge", 0x09, 361, -half, hdeg),
                                       ("room_181_dynamic_moving", 0x1C, 181, -half, deg),
                                       ("room_720_slope", 0x0A, 720, -math.pi, hdeg)):
        hdr = bytes([flags, 7, 6, 2]) + struct.pack("<H", n) + struct.pack("<2f", start, inc)
        hdr += struct.pack("<3f", 0.5, 0.0, 0.3) + bytes([63])
        put(c, "lines", name, hdr + room_scan(n, start, inc, 6.0, 4.0, 2.0, 1.5))


def map_file(c: dict[str, dict[str, bytes]], tmp: Path) -> None:
    import numpy as np

    from lineloc.mapfile import MapIndex, write_map

    rows = np.array(map_rows(4) + [[0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 1e-4, 0.0, 1e-4]])
    p = write_map(tmp / "plain.map", rows, comment="seed: 5 lines")
    put(c, "map_file", "plain_5_lines", p.read_bytes())
    idx = MapIndex(-1.0, -1.0, 3.0, 2, 2, np.array([0, 3, 5, 5, 7], dtype=np.uint32),
                   np.array([0, 1, 4, 2, 3, 0, 4], dtype=np.uint16))
    p = write_map(tmp / "grid.map", rows, comment="seed: with an index", index=idx)
    put(c, "map_file", "grid_2x2", p.read_bytes())
    put(c, "map_file", "v1_one_line",
        b"lineloc-map 1\n# a comment\nline 0 0 1 0 1.5707963 0 1e-4 0 1e-4\n")


def parse(c: dict[str, dict[str, bytes]]) -> None:
    """fuzz_parse.c: the text itself. What users type, what the host prints (Python's repr of
    a float32 / a double), the boundaries of both formats, the nonfinite words, junk."""
    texts = ["0", "-0", "1", "+7", "-1", "0.5", ".5", "5.", "1e-06", "1E+5", "3.4028235e+38",
             "1.4e-45", "7.006492321624086e-46", "1.17549435e-38", "1.7976931348623157e+308",
             "5e-324", "2.2250738585072014e-308", "16777217", "0.30000000000000004",
             "1.000000059604644775390625", "4294967295", "-2147483648", "99999999999999999999",
             "1e999999", "0e-999999", "inf", "-Infinity", "nan", "nan(0x1)", "0x10", " 1", "1 ",
             "1e", "1.2.3", "", "0." + "0" * 300 + "15e301"]
    for i, t in enumerate(texts):
        put(c, "parse", f"t{i:02d}_{t[:20]}", t.encode())


def main() -> int:
    c: dict[str, dict[str, bytes]] = {}
    sick(c)
    hostlink(c)
    slcan(c)
    can(c)
    config_store(c)
    map_store(c)
    lines(c)
    parse(c)
    tmp = ROOT / "build" / "fuzz-seed-tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    map_file(c, tmp)
    shutil.rmtree(tmp)
    total = 0
    for harness, files in sorted(c.items()):
        d = OUT / harness
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        for name, data in sorted(files.items()):
            (d / name).write_bytes(data)
            total += len(data)
        digest = hashlib.sha256(b"".join(files[k] for k in sorted(files))).hexdigest()[:12]
        size = sum(map(len, files.values()))
        print(f"{harness:14s} {len(files):4d} seeds {size:8d} bytes  {digest}")
    print(f"total {total} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
