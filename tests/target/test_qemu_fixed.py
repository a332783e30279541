"""The fixed-point core on the Cortex-M3 under QEMU against the same source built for the host,
byte for byte (issue 16: "compared with the host's fixed build bit for bit").

Given a localizer input file (tests/target/llqi.h) -- one simulated run (paper_room, seed 5, 40 s:
401 scans of 361 beams) and, when ../shared/data is there, all 1988 scans of the MIT CSAIL log --
when the M3 image (qemu_fixed_main.c, -M lm3s6965evb, no FPU, the F103's capacities and -Os) and
the host program built from the same source (UBSan on) run it, then their outputs are equal byte
for byte: every segment's integer fields, status and counters. Integer arithmetic has no libm
excuse; a difference would be undefined or implementation-defined behaviour, or a type-width bug.
A second check makes the comparison meaningful: the runs find segments on most scans and
report no saturation (an all-zero output would also be "equal").
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
from pathlib import Path

import pytest
import qemu_io as q

from lineloc.sim import SimConfig, simulate

ROOT = Path(__file__).resolve().parents[2]
CSAIL = ROOT.parent / "shared" / "data" / "mit_csail" / "mit-csail.clf"
QEMU_TIMEOUT_S = 300.0
SEG_BYTES = 6 * 4 + 5 * 8 + 3 * 2 + 4
SCAN_HDR_BYTES = 4 + 2 + 9 * 2 + 2 * 4


def _target_dir() -> Path:
    env = os.environ.get("LINELOC_TARGET_DIR")
    if env:
        return Path(env)
    return ROOT / os.environ.get("BUILD", "build") / "target"


@pytest.fixture(scope="module")
def programs() -> tuple[Path, Path]:
    why = q.qemu_available()
    if why is not None:
        pytest.skip(why)
    tdir = _target_dir()
    elf, host = tdir / "qemu_fixed_m3.elf", tdir / "fixed_host"
    if shutil.which("arm-none-eabi-gcc") is None:
        if not (elf.is_file() and host.is_file()):
            pytest.skip("arm-none-eabi-gcc not installed (tools/bootstrap.sh --cross)")
    else:
        build = tdir.parent.relative_to(ROOT) if tdir.parent.is_relative_to(ROOT) else tdir.parent
        goals = [str(build / "target" / p.name) for p in (elf, host)]
        r = subprocess.run(["make", "--no-print-directory", "-s", f"BUILD={build}", *goals],
                           cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
        assert r.returncode == 0, f"building the programs failed:\n{r.stdout}\n{r.stderr}"
    return elf, host


def _summary(data: bytes) -> tuple[int, int, int]:
    """(scans, scans with segments, saturations) of an LLFO output, parsing every record."""
    assert data[:4] == b"LLFO" and struct.unpack_from("<HH", data, 4) == (1, 0)
    n_cycles = struct.unpack_from("<I", data, 8)[0]
    pos, scans, with_seg, sat = 12, 0, 0, 0
    for _ in range(n_cycles):
        has_scan = data[pos]
        pos += 1
        if not has_scan:
            continue
        status, n = struct.unpack_from("<iH", data, pos)
        n_overflow, n_div0 = struct.unpack_from("<II", data, pos + 6 + 18)
        assert status in (0, -4, -12), f"extractor status {status}"  # OK, FULL, DEGENERATE
        scans += 1
        with_seg += int(n > 0)
        sat += n_overflow + n_div0
        pos += SCAN_HDR_BYTES + n * SEG_BYTES
    assert pos == len(data), "trailing bytes"
    return scans, with_seg, sat


def _compare(programs: tuple[Path, Path], inp: Path, tmp: Path) -> tuple[int, int, int]:
    elf, host = programs
    out_m3, out_host = tmp / "m3.bin", tmp / "host.bin"
    r = q.run_image(elf, "lm3s6965evb", inp, out_m3, QEMU_TIMEOUT_S)
    assert r.returncode == 0, f"M3 image: exit {r.returncode} {r.stderr}"
    h = subprocess.run([str(host), str(inp), str(out_host)], capture_output=True, text=True,
                       timeout=QEMU_TIMEOUT_S, check=False)
    assert h.returncode == 0, f"host program: exit {h.returncode} {h.stderr}"
    a, b = out_m3.read_bytes(), out_host.read_bytes()
    assert len(a) == len(b), f"outputs of {len(a)} and {len(b)} bytes"
    if a != b:
        first = next(i for i in range(len(a)) if a[i] != b[i])
        pytest.fail(f"the M3 and the host differ first at byte {first} of {len(a)}")
    return _summary(a)


def test_simulated_run_is_bit_exact(programs: tuple[Path, Path], tmp_path: Path) -> None:
    log = simulate("paper_room", SimConfig(seed=5, duration_s=40.0))
    inp = tmp_path / "in.bin"
    q.write_input(inp, log, "lrf_camera")
    scans, with_seg, sat = _compare(programs, inp, tmp_path)
    assert scans >= 390 and with_seg >= 0.95 * scans and sat == 0, (scans, with_seg, sat)


def test_csail_scans_are_bit_exact(programs: tuple[Path, Path], tmp_path: Path) -> None:
    if not CSAIL.is_file():
        pytest.skip(f"{CSAIL} not found (../shared/data beside the checkout)")
    from lineloc.logs.carmen import read_carmen

    log, _ = read_carmen(CSAIL)
    inp = tmp_path / "in.bin"
    q.write_input(inp, log, "lrf")
    scans, with_seg, sat = _compare(programs, inp, tmp_path)
    assert scans >= 1900 and with_seg >= 0.95 * scans and sat == 0, (scans, with_seg, sat)


def test_bad_input_is_a_clear_exit_code(programs: tuple[Path, Path], tmp_path: Path) -> None:
    """Both builds refuse a truncated file with the same exit code (tio.h), never a crash."""
    elf, host = programs
    log = simulate("paper_room", SimConfig(seed=5, duration_s=2.0))
    good = tmp_path / "good.bin"
    q.write_input(good, log, "lrf_camera")
    cut = tmp_path / "cut.bin"
    cut.write_bytes(good.read_bytes()[:-7])
    r = q.run_image(elf, "lm3s6965evb", cut, tmp_path / "o1.bin", QEMU_TIMEOUT_S)
    h = subprocess.run([str(host), str(cut), str(tmp_path / "o2.bin")], capture_output=True,
                       text=True, timeout=QEMU_TIMEOUT_S, check=False)
    assert r.returncode == h.returncode == 6, (r.returncode, h.returncode)  # TRUNCATED
