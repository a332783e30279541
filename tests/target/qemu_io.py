"""Input and output files of the QEMU core images (tests/target/qemu_core_main.c), and running them.

The input file is one recorded run cut into localizer cycles exactly as
`lineloc.pipeline.run_localizer` feeds the host core: `lineloc.pipeline.cycle_schedule` picks, per
cycle, the newest scan and the newest camera heading that arrived in it. Little endian, no padding:

    header (24 B)   "LLQI", u16 version = 1, u8 mode (0 odom, 1 lrf, 2 lrf_camera), u8 options,
                    u32 n_cycles, f32 pose0 x_m y_m theta_rad
    options         bit 0: a given map follows, u32 n, n x 9 f32 world rows (x1 y1 x2 y2 angle
                    dist cov_aa cov_ab cov_bb); bit 1: loc.start_unknown = 1; bit 2: a u32
                    reloc.budget_ops follows (after the map)
    per cycle       u64 t_us, u32 left_raw, u32 right_raw, u8 has_scan, u8 has_heading,
                    u16 n_beams (0 without a scan)
      has_scan      u64 scan_t_us, f32 start_angle_rad, f32 increment_rad,
                    u16 range_mm[n_beams], u8 status[n_beams]
      has_heading   u64 heading_t_us, f32 heading_rad, f32 heading_var_rad2

Reals are float32: the host shim (host/csrc/lloc_host_loc.c) receives doubles and casts them to
lloc_real_t = float, and NumPy's float64 -> float32 cast rounds the same way (to nearest), so the
image sees the same bits the host build sees. The output file (what the image writes):

    header (12 B)   "LLQO", u16 version = 1, u16 sizeof(lloc_real_t) = 4, u32 n_cycles
    per cycle (72 B) i32 status, u32 flags, f32 x y theta, f32 P[3][3] row major, f32 scan_frac,
                    u16 n_segments segments_dropped n_pairs n_updates, u32 lines_fused (cumulative)
    trailer         u32 counters[N] (lloc_loc_counters_t order, N = len(COUNTER_FIELDS)), u32 n_map,
                    n_map x 9 f32 (x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb, world)

Usage as a tool:
    python tests/target/qemu_io.py make-input OUT.bin [--seed 1] [--duration 30] [--mode lrf_camera]
"""

from __future__ import annotations

import argparse
import os
import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lineloc.localizer import COUNTER_FIELDS, Localizer
from lineloc.logs.model import RunLog
from lineloc.pipeline import MODES, cycle_inputs, cycle_schedule, start_pose

IN_MAGIC = b"LLQI"
OUT_MAGIC = b"LLQO"
VERSION = 1
OPT_MAP, OPT_START_UNKNOWN, OPT_BUDGET, OPT_BUILTIN_MAP = 0x01, 0x02, 0x04, 0x08
OPT_NO_DESKEW = 0x10


def header_size(data: bytes) -> int:
    """Bytes of an input file before its first cycle record: the header and its options."""
    opts = data[7]
    off = 24
    if opts & OPT_MAP:
        off += 4 + 36 * int.from_bytes(data[24:28], "little")
    if opts & OPT_BUDGET:
        off += 4
    return off
OUT_REC = np.dtype(
    [
        ("status", "<i4"),
        ("flags", "<u4"),
        ("pose", "<f4", (3,)),
        ("P", "<f4", (3, 3)),
        ("scan_frac", "<f4"),
        ("n_segments", "<u2"),
        ("segments_dropped", "<u2"),
        ("n_pairs", "<u2"),
        ("n_updates", "<u2"),
        ("lines_fused", "<u4"),
    ]
)
assert OUT_REC.itemsize == 72

# machine per image; both images print nothing on success and exit with the firmware's code
MACHINES = {"m4f": "netduinoplus2", "m3": "lm3s6965evb"}
QEMU = "qemu-system-arm"
EXIT_CODES = {
    0: "ok",
    2: "no IN OUT on the semihosting command line",
    3: "cannot open the input file",
    4: "cannot open the output file",
    5: "bad input header",
    6: "input truncated inside a record",
    7: "output write failed",
    8: "lloc_loc_init refused the configuration or pose0",
    9: "a record field out of its domain",
    99: "a Cortex-M fault handler ran",
}


def _f32(x: float) -> bytes:
    return struct.pack("<f", float(np.float32(x)))


def write_input(
    path: Path,
    log: RunLog,
    mode: str = "lrf_camera",
    pose0: tuple[float, float, float] | None = None,
    map_rows: np.ndarray | None = None,
    start_unknown: bool = False,
    budget_ops: int | None = None,
    builtin_map: bool = False,
    no_deskew: bool = False,
) -> int:
    """Write `log` as an input file, cycle by cycle as run_localizer feeds it. Returns n_cycles.
    `map_rows` (n x 9, world) is given to the localizer (map_source GIVEN); `start_unknown` and
    `budget_ops` set loc.start_unknown and reloc.budget_ops; `builtin_map` attaches the image's
    own (an image built with LLOC_QEMU_BUILTIN_MAP); `no_deskew` sets lines.deskew = 0."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}")
    p0 = pose0 if pose0 is not None else start_pose(log)
    sched = cycle_schedule(log)
    ticks, scans, heads = log.ticks, log.scans, log.headings
    n = int(ticks.t_us.shape[0])
    start = _f32(scans.start_angle_rad)
    inc = _f32(scans.increment_rad)
    opts = (OPT_MAP if map_rows is not None else 0) | (OPT_START_UNKNOWN if start_unknown else 0)
    opts |= OPT_BUDGET if budget_ops is not None else 0
    opts |= OPT_BUILTIN_MAP if builtin_map else 0
    opts |= OPT_NO_DESKEW if no_deskew else 0
    if builtin_map and map_rows is not None:
        raise ValueError("either map_rows or the built-in map")
    parts = [IN_MAGIC, struct.pack("<HBBI", VERSION, MODES[mode], opts, n)]
    parts += [_f32(v) for v in p0]
    if map_rows is not None:
        m = np.asarray(map_rows, dtype=np.float64).reshape(-1, 9)
        parts += [struct.pack("<I", len(m)), np.ascontiguousarray(m, dtype="<f4").tobytes()]
    if budget_ops is not None:
        parts.append(struct.pack("<I", int(budget_ops)))
    for k in range(n):
        si = int(sched.scan_idx[k])
        hi = int(sched.heading_idx[k])
        nb = int(scans.range_mm.shape[1]) if si >= 0 else 0
        parts.append(
            struct.pack(
                "<QIIBBH",
                int(ticks.t_us[k]),
                int(ticks.left[k]) & 0xFFFFFFFF,
                int(ticks.right[k]) & 0xFFFFFFFF,
                int(si >= 0),
                int(hi >= 0),
                nb,
            )
        )
        if si >= 0:
            parts += [struct.pack("<Q", int(scans.t_us[si])), start, inc]
            parts.append(np.ascontiguousarray(scans.range_mm[si], dtype="<u2").tobytes())
            parts.append(np.ascontiguousarray(scans.status[si], dtype=np.uint8).tobytes())
        if hi >= 0:
            parts.append(struct.pack("<Q", int(heads.t_us[hi])))
            parts += [_f32(heads.rad[hi]), _f32(heads.var_rad2[hi])]
    Path(path).write_bytes(b"".join(parts))
    return n


@dataclass
class Output:
    """What one run computed: per-cycle records (OUT_REC), the final counters and map."""

    rec: np.ndarray
    counters: dict[str, int]
    map_segments: np.ndarray  # (n, 9) float32


def read_output(path: Path) -> Output:
    data = Path(path).read_bytes()
    if len(data) < 12 or data[:4] != OUT_MAGIC:
        raise ValueError(f"{path}: not an LLQO file")
    version, real_size, n = struct.unpack_from("<HHI", data, 4)
    if version != VERSION or real_size != 4:
        raise ValueError(f"{path}: version {version}, real size {real_size}")
    end = 12 + n * OUT_REC.itemsize
    nc = len(COUNTER_FIELDS)
    if len(data) < end + 4 * nc + 4:
        raise ValueError(f"{path}: truncated ({len(data)} bytes for {n} cycles)")
    rec = np.frombuffer(data, OUT_REC, n, 12).copy()
    cnt = struct.unpack_from(f"<{nc}I", data, end)
    (n_map,) = struct.unpack_from("<I", data, end + 4 * nc)
    off = end + 4 * nc + 4
    if len(data) != off + 36 * n_map:
        raise ValueError(f"{path}: {len(data)} bytes, expected {off + 36 * n_map}")
    m = np.frombuffer(data, "<f4", 9 * n_map, off).reshape(n_map, 9).copy()
    return Output(rec, dict(zip(COUNTER_FIELDS, cnt, strict=True)), m)


def host_output(
    log: RunLog, mode: str = "lrf_camera", pose0: tuple[float, float, float] | None = None
) -> Output:
    """The same run through the host float build (lineloc.localizer.Localizer, liblineloc_f32)."""
    p0 = pose0 if pose0 is not None else start_pose(log)
    loc = Localizer(pose0=p0, params={"loc.mode": float(MODES[mode])})
    if loc.core.real_size != 4:  # pragma: no cover - load_core() loads the float build
        raise RuntimeError("host_output needs liblineloc_f32")
    ticks = log.ticks
    n = int(ticks.t_us.shape[0])
    rec = np.zeros(n, OUT_REC)
    for k, (_si, scan_in, _hi, head_in) in enumerate(cycle_inputs(log)):
        st = loc.step(int(ticks.t_us[k]), int(ticks.left[k]), int(ticks.right[k]), scan_in, head_in)
        r = rec[k]
        r["status"] = st.status
        r["flags"] = st.flags
        r["pose"] = st.pose  # float values carried in doubles: exact in float32
        r["P"] = st.P
        r["scan_frac"] = st.scan_frac
        r["n_segments"] = st.segments.shape[0]
        r["segments_dropped"] = st.segments_dropped
        r["n_pairs"] = st.pairs.shape[0]
        r["n_updates"] = st.updates.shape[0]
        r["lines_fused"] = loc.counters()["lines_fused"]
    return Output(rec, loc.counters(), loc.map_segments().astype(np.float32))


PROBE_FUNCS = ("sinf", "cosf", "atan2f", "sqrtf", "logf", "erff", "floorf")


def write_probe(path: Path, a: np.ndarray, b: np.ndarray) -> None:
    """A libm probe input: pairs (a, b); the image writes PROBE_FUNCS of them."""
    ab = np.stack([np.asarray(a, "<f4"), np.asarray(b, "<f4")], axis=1)
    Path(path).write_bytes(b"LLQM" + struct.pack("<HHI", VERSION, 0, len(ab)) + ab.tobytes())


def read_probe(path: Path) -> np.ndarray:
    """(n, 7) float32: the image's PROBE_FUNCS results."""
    data = Path(path).read_bytes()
    if data[:4] != b"LLQN":
        raise ValueError(f"{path}: not an LLQN file")
    version, k, n = struct.unpack_from("<HHI", data, 4)
    if version != VERSION or k != len(PROBE_FUNCS) or len(data) != 12 + 4 * k * n:
        raise ValueError(f"{path}: bad probe output")
    return np.frombuffer(data, "<f4", k * n, 12).reshape(n, k).copy()


def host_probe(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The same with the host C library's libm (what liblineloc_f32.so calls)."""
    import ctypes
    import ctypes.util

    libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    f = ctypes.c_float
    one = {name: getattr(libm, name) for name in PROBE_FUNCS if name != "atan2f"}
    for fn in one.values():
        fn.restype, fn.argtypes = f, [f]
    at2 = libm.atan2f
    at2.restype, at2.argtypes = f, [f, f]
    out = np.zeros((len(a), len(PROBE_FUNCS)), np.float32)
    xs: list[float] = np.asarray(a, np.float32).tolist()
    ys: list[float] = np.asarray(b, np.float32).tolist()
    for i, (x, y) in enumerate(zip(xs, ys, strict=True)):
        out[i] = (one["sinf"](x), one["cosf"](x), at2(y, x), one["sqrtf"](abs(x)),
                  one["logf"](abs(x)), one["erff"](x), one["floorf"](x))
    return out


def ulp_diff(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance in float32 units in the last place (0 when bit-identical; same sign assumed)."""
    xi = np.asarray(x, np.float32).view(np.int32).astype(np.int64)
    yi = np.asarray(y, np.float32).view(np.int32).astype(np.int64)
    # map the sign-magnitude bit patterns onto a monotonic integer line
    xi = np.where(xi < 0, -(xi & 0x7FFFFFFF), xi)
    yi = np.where(yi < 0, -(yi & 0x7FFFFFFF), yi)
    return np.abs(xi - yi)


def qemu_available() -> str | None:
    """None when qemu-system-arm is on PATH, else the reason to skip."""
    return None if shutil.which(QEMU) else f"{QEMU} not installed (tools/bootstrap.sh --cross)"


def qemu_cmd(elf: Path, machine: str, inp: Path, out: Path, plugin: str | None = None) -> list[str]:
    # the semihosting command line carries the file names: "qemu_core IN OUT" (no spaces in them)
    for p in (inp, out):
        if " " in str(p) or "," in str(p):
            raise ValueError(f"{p}: the semihosting command line cannot carry spaces or commas")
    cmd = [QEMU, "-M", machine, "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config",
           f"enable=on,target=native,arg=qemu_core,arg={inp},arg={out}",
           "-kernel", str(elf)]
    if plugin is not None:
        cmd += ["-plugin", plugin]
    return cmd


def run_image(
    elf: Path,
    machine: str,
    inp: Path,
    out: Path,
    timeout_s: float = 60.0,
    plugin: str | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run one image under QEMU (killed after timeout_s: a locked-up core never hangs a test)."""
    return subprocess.run(
        qemu_cmd(elf, machine, inp, out, plugin),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        stdin=subprocess.DEVNULL,
        env={**os.environ, "QEMU_AUDIO_DRV": "none"},
        check=False,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    mk = sub.add_parser("make-input", help="simulate a run and write it as an input file")
    mk.add_argument("out", type=Path)
    mk.add_argument("--seed", type=int, default=1)
    mk.add_argument("--duration", type=float, default=30.0, help="simulated seconds")
    mk.add_argument("--world", default="paper_room")
    mk.add_argument("--mode", default="lrf_camera", choices=sorted(MODES))
    args = ap.parse_args()
    from lineloc.sim import SimConfig, simulate

    log = simulate(args.world, SimConfig(seed=args.seed, duration_s=args.duration))
    n = write_input(args.out, log, args.mode)
    print(f"wrote {args.out}: {n} cycles, {args.out.stat().st_size} bytes")


if __name__ == "__main__":
    main()
