"""No floating-point routine in the F103 image on the fixed-point core (issue 16).

The STM32F103 has no FPU: every float operation is a libgcc soft-float call (ieee754-sf.S, about
1.6 kB, with the conversions) and sqrtf/floorf come from newlib. The fixed core computes in
integers and the app's and drivers' few real operations (the CAN codec's scaling, covariance and
angle wrap, the parameter checks and values, the config store's 8-byte records) go through
lineloc/f32i.h, integer code on the binary32 bit patterns (bit for bit the float results:
tests/unit/test_f32i.c, test_f32i_paths.c). This pins it: the image `make firmware` ships on the
fixed core, the STM32F103CB's (`make fw-stm32f1 F1_PART=cb`, the C8's code but for the
configuration pages' address), defines no soft-float or soft-double routine and no libm function,
and no function calls one.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import f4_build
import pytest
from test_no_soft_double import _callers as _callees
from test_no_soft_double import _defined as _symbols

# libgcc's soft-float and soft-double entry points (AEABI names and their GCC aliases: add, sub,
# mul, div, compare, conversions) and newlib's float and double math (sqrtf, floorf, their
# __ieee754_/ef_ kernels and the like)
SOFT_RE = re.compile(
    r"^(__aeabi_(f\w+|d\w+|[iu]?l?2[fd]|cf\w+|cd\w+)"
    r"|__\w*(sf3|df3|sf2|df2|sfsi|dfsi|sfdi|dfdi|sisf|sidf|disf|didf|tisf|tidf|sfti|dfti)"
    r"|__(un)?ordsf2|__(un)?orddf2"
    r"|(__ieee754_)?(sqrt|floor|ceil|trunc|round|rint|fmod|exp|log|pow|sin|cos|tan|atan2?|asin|acos"
    r"|hypot|ldexp|frexp|modf|fabs|copysign|scalbn)f?"
    r"|__kernel_\w+|__ieee754_\w+|matherr|__math_\w+)$")


def _elf() -> Path:
    build = os.environ.get("BUILD", "build")
    elf = f4_build.build_dir() / "fw" / "stm32f1cb-fixed" / "lineloc-f1.elf"
    res = subprocess.run(
        ["make", "--no-print-directory", f"BUILD={build}", "F1_PART=cb", "F1_CORE=fixed",
         str(elf.relative_to(f4_build.ROOT))],
        cwd=f4_build.ROOT, capture_output=True, text=True, timeout=f4_build.BUILD_TIMEOUT_S,
        check=False)
    if res.returncode != 0:
        raise AssertionError(f"building the fixed F103 image failed:\n{res.stdout}\n{res.stderr}")
    return elf


@pytest.fixture(scope="module")
def elf() -> Path:
    why = f4_build.missing_toolchain()
    for tool in ("arm-none-eabi-objdump", "arm-none-eabi-nm"):
        if why is None and shutil.which(tool) is None:
            why = f"{tool} is not installed"
    if why is not None:
        pytest.skip(why)
    return _elf()


def test_the_pattern_names_the_soft_float_routines() -> None:
    """the check can fail: what the image linked before lineloc/f32i.h, and what it must keep"""
    linked_before = ["__aeabi_fadd", "__addsf3", "__aeabi_fdiv", "__aeabi_fcmpun",
                     "__aeabi_i2f", "__aeabi_ul2f", "__floatundisf", "__aeabi_f2iz",
                     "__aeabi_f2uiz", "__aeabi_d2f", "__truncdfsf2", "__unordsf2", "__gtsf2",
                     "sqrtf", "__ieee754_sqrtf", "floorf", "__aeabi_cfcmpeq", "__aeabi_dmul",
                     "__aeabi_l2d"]
    assert all(SOFT_RE.match(s) for s in linked_before)
    kept = ["lloc_f32i_sqrt", "lloc_fx_isqrt64", "prv_floor_half", "lloc_fx_f32_bits_from_q",
            "__aeabi_uldivmod", "__aeabi_idiv", "__aeabi_memcpy", "memset", "__udivmoddi4"]
    assert not any(SOFT_RE.match(s) for s in kept)


def test_fixed_f103_image_links_no_soft_float(elf: Path) -> None:
    soft = sorted(s for s in _symbols(elf) if SOFT_RE.match(s))
    assert not soft, f"{elf.name}: soft-float / libm routines linked in: {soft}"


def test_fixed_f103_image_calls_no_soft_float(elf: Path) -> None:
    bad = {callee: sorted(callers) for callee, callers in _callees(elf).items()
           if SOFT_RE.match(callee)}
    assert not bad, f"{elf.name}: calls of soft-float routines: {bad}"
