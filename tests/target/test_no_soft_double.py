"""No double-precision arithmetic in the Cortex-M images (issue 16).

Neither part has a double-precision FPU (the F103 has no FPU, the F407's is single precision),
so every double operation is a libgcc soft-double routine: about 2.6 KB of flash that the CAN
codec used to pull in (cantools' generated scaling computed in double). The codec is integer and
single precision now (docs/protocol/can.md, "Scaling"); this pins it: the only soft-double
routine left in either image is the double -> float conversion (__aeabi_d2f) with which the
configuration store reads a record written by the host's double build (docs/config.md, "Flash
layout": either width is read). A double anywhere else, or a call to a double routine from the
CAN code, fails here.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import f4_build
import pytest

# libgcc's soft-double entry points (AEABI names and their GCC aliases), and what converts a
# float to 64 bits (libgcc does that in double)
DOUBLE_RE = re.compile(r"^__(aeabi_(d[a-z0-9]+|[iu]?l?2d|f2d|[fd]2u?lz|cdcmp\w*|cdrcmp\w*)"
                       r"|\w*(df3|df2|dfsi|dfdi|sidf|didf|sfdf2|dfsf2|tidf|dfti))$")
ALLOWED = {"__aeabi_d2f", "__truncdfsf2"}  # config_store.c: an 8-byte record read into a float
CAN_CODE = re.compile(r"^(lineloc_can_|lloc_can_|prv_heading|prv_cmd|prv_param|lloc_app_can)")


def _elves() -> list[Path]:
    build = os.environ.get("BUILD", "build")
    d = f4_build.build_dir() / "fw"
    elves = [d / "stm32f4" / "lineloc-f4.elf", d / "stm32f1" / "lineloc-f1.elf"]
    res = subprocess.run(
        ["make", "--no-print-directory", f"BUILD={build}",
         *(str(e.relative_to(f4_build.ROOT)) for e in elves)],
        cwd=f4_build.ROOT, capture_output=True, text=True, timeout=f4_build.BUILD_TIMEOUT_S,
        check=False)
    if res.returncode != 0:
        raise AssertionError(f"building the images failed:\n{res.stdout}\n{res.stderr}")
    return elves


@pytest.fixture(scope="module")
def elves() -> list[Path]:
    why = f4_build.missing_toolchain()
    if why is None and shutil.which("arm-none-eabi-objdump") is None:
        why = "arm-none-eabi-objdump is not installed"
    if why is not None:
        pytest.skip(why)
    return _elves()


def _defined(elf: Path) -> set[str]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if len(line.split()) == 3}


def _callers(elf: Path) -> dict[str, set[str]]:
    """callee -> the functions whose code branches to it (bl/b.w), from the disassembly."""
    out = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    calls: dict[str, set[str]] = {}
    fn = ""
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <(.+)>:$", line)
        if m:
            fn = m.group(1)
            continue
        m = re.search(r"\s(?:bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>", line)
        if m and m.group(1) != fn:
            calls.setdefault(m.group(1), set()).add(fn)
    return calls


def test_no_soft_double_but_the_config_records(elves: list[Path]) -> None:
    for elf in elves:
        doubles = {s for s in _defined(elf) if DOUBLE_RE.match(s)}
        assert doubles <= ALLOWED, f"{elf.name}: soft double linked in: {sorted(doubles - ALLOWED)}"


def test_can_code_calls_no_double_routine(elves: list[Path]) -> None:
    """(LTO inlines most of the CAN code into the main loop; the symbol set above is the strong
    check, this one names a CAN function that still calls a double routine on its own.)"""
    for elf in elves:
        for callee, callers in _callers(elf).items():
            if DOUBLE_RE.match(callee):
                bad = sorted(c for c in callers if CAN_CODE.match(c))
                assert not bad, f"{elf.name}: {bad} call {callee}"
