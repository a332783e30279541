"""The fixed-point core on the Cortex-M3 under QEMU against the same source built for the host,
byte for byte (issue 16: "compared with the host's fixed build bit for bit").

Given a localizer input file (tests/target/llqi.h) -- simulated runs (paper_room, seed 5, 40 s: 401
cycles with a 361-beam scan each, the map from the first scan and the surveyed one) and, when
../shared/data is there, all 1988 scans of the MIT CSAIL log (raw odometry, the map from its first
scan: the estimate goes LOST on the way, so those paths run too) -- when the M3 image
(qemu_fixed_main.c: lloc_loc_fx_step every cycle; -M lm3s6965evb, no FPU, the F103's capacities and
-Os) and the host program built from the same source (UBSan on) run it, then their outputs are
equal byte for byte: every cycle's pose, P, flags, segments, pairs and update records, the counters.
Integer arithmetic has no libm excuse; a difference would be undefined or implementation-defined
behaviour, or a type-width bug. A second check makes the comparison meaningful: lines are fused in
most cycles and nothing saturated (an all-zero output would also be "equal").

The CB's image (qemu_fixed_m3_cb.elf: the speed build of the STM32F103CB, the fixed core `make
firmware` ships, with the growth's refits put off, LLOC_CFG_FX_LINES_LAZY_REFIT) is compared with
the same host program (the C8's size build, a refit after every inlier): the two builds give the
same bytes on the M3 (docs/fixed-point.md, "The growth's put-off refits").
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
CYCLE_BYTES = 4 + 4 + 3 * 4 + 9 * 8 + 3 * 2 + 9 * 2 + 4
PAIR_BYTES = 4
UPD_BYTES = 1 + 2 + 3 * 8
N_COUNTERS = 25


def _target_dir() -> Path:
    env = os.environ.get("LINELOC_TARGET_DIR")
    if env:
        return Path(env)
    return ROOT / os.environ.get("BUILD", "build") / "target"


@pytest.fixture(
    scope="module", params=["qemu_fixed_m3.elf", "qemu_fixed_m3_cb.elf"], ids=["c8", "cb"]
)
def programs(request: pytest.FixtureRequest) -> tuple[Path, Path]:
    why = q.qemu_available()
    if why is not None:
        pytest.skip(why)
    tdir = _target_dir()
    elf, host = tdir / request.param, tdir / "fixed_host"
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
    """(cycles, cycles that fused a line, saturations) of an LLFO output, parsing every record."""
    assert data[:4] == b"LLFO" and struct.unpack_from("<HH", data, 4) == (2, 0)
    n_cycles = struct.unpack_from("<I", data, 8)[0]
    pos, fused, sat = 12 + 16, 0, 0
    for _ in range(n_cycles):
        n_seg, n_pairs, n_upd = struct.unpack_from("<HHH", data, pos + 92)
        sat += struct.unpack_from("<I", data, pos + CYCLE_BYTES - 4)[0]
        pos += CYCLE_BYTES + n_seg * SEG_BYTES + n_pairs * PAIR_BYTES
        results = [struct.unpack_from("<Bh", data, pos + k * UPD_BYTES) for k in range(n_upd)]
        fused += int(any(kind == 1 and res == 0 for kind, res in results))
        pos += n_upd * UPD_BYTES
    pos += N_COUNTERS * 4 + 4
    assert pos == len(data), "trailing bytes"
    return n_cycles, fused, sat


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


@pytest.mark.parametrize("map_", ["first_scan", "survey"])
def test_simulated_run_is_bit_exact(programs: tuple[Path, Path], tmp_path: Path, map_: str) -> None:
    from lineloc.demo import survey_map

    log = simulate("paper_room", SimConfig(seed=5, duration_s=40.0))
    inp = tmp_path / "in.bin"
    q.write_input(inp, log, "lrf_camera", map_rows=survey_map(log) if map_ == "survey" else None)
    cycles, fused, sat = _compare(programs, inp, tmp_path)
    assert cycles == 401 and fused >= 0.9 * cycles and sat == 0, (cycles, fused, sat)


def test_csail_scans_are_bit_exact(programs: tuple[Path, Path], tmp_path: Path) -> None:
    if not CSAIL.is_file():
        pytest.skip(f"{CSAIL} not found (../shared/data beside the checkout)")
    from lineloc.logs.carmen import read_carmen
    from lineloc.pipeline import start_pose

    log, _ = read_carmen(CSAIL)
    inp = tmp_path / "in.bin"
    # the log's frame starts 576 m out, beyond the fixed build's +-131 m world: with a map from the
    # first scan the frame is the robot's own choice, so the run starts at the origin
    q.write_input(inp, log, "lrf", pose0=(0.0, 0.0, start_pose(log)[2]))
    cycles, fused, sat = _compare(programs, inp, tmp_path)
    # the first-scan map covers the first room only: lines are fused until the robot leaves it, then
    # the estimate is LOST (no search in this build) and stays so -- both paths ran, byte for byte
    assert cycles >= 1900 and fused >= 40 and sat == 0, (cycles, fused, sat)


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
