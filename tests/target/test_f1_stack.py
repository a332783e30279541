"""The F103 images' static stack: the deepest chain plus the interrupts fits the stack.

docs/app.md "Static stack": the F103's objects compiled with `-fcallgraph-info=su` and without
link-time optimisation (`F1_LTO=-fcallgraph-info=su`), tools/stack_depth.py sums the frames of the
deepest chain from `main`. Interrupts stack on top of it: the port runs three preemption levels
(SysTick 0x40, the UART and its DMA 0x50, CAN 0x60: clock_f1.c, uart_f1.c, can_f1.c), each level
the Cortex-M3's 32 B exception frame plus its handler's own deepest chain. The thread's deepest
chain plus one handler of each level must fit the image's .stack. Both images `make firmware`
ships: the C8 with the float core and the CB with the fixed one (issue 16; the same objects as the
C8's fixed build but flash_f1.c's bank address). A round of size work that moved 128-bit
helpers out of line took the fixed image's configuration check from 1,956 to 2,100 B unnoticed:
this is the check that would have said so.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import f4_build
import pytest

# preemption levels of the F103 port and their handlers (the vector names of startup_f1.c)
LEVELS = (("SysTick_Handler",),
          ("USART1_IRQHandler", "USART2_IRQHandler", "DMA1_CHANNEL5_IRQHandler",
           "DMA1_CHANNEL6_IRQHandler"),
          ("CAN1_RX0_IRQHandler",))
EXC_FRAME_B = 32  # R0-R3, R12, LR, PC, xPSR (no FPU on the M3)


def _build(core: str) -> Path:
    build = Path(os.environ.get("BUILD", "build")) / "stack"
    part = "cb" if core == "fixed" else "c8"
    sub = "stm32f1cb-fixed" if core == "fixed" else "stm32f1"
    elf = f4_build.ROOT / build / "fw" / sub / "lineloc-f1-measure.elf"
    res = subprocess.run(
        ["make", "--no-print-directory", f"BUILD={build}", f"F1_PART={part}", f"F1_CORE={core}",
         "F1_LTO=-fcallgraph-info=su", str(elf.relative_to(f4_build.ROOT))],
        cwd=f4_build.ROOT, capture_output=True, text=True, timeout=f4_build.BUILD_TIMEOUT_S,
        check=False)
    if res.returncode != 0:
        raise AssertionError(
            f"building the {core} F103 objects failed:\n{res.stdout}\n{res.stderr}")
    return elf


def _depth(obj: Path, root: str) -> int:
    res = subprocess.run(
        [sys.executable, str(f4_build.ROOT / "tools" / "stack_depth.py"), str(obj), "--root", root],
        capture_output=True, text=True, check=False)
    m = re.search(r"deepest chain from \S+: (\d+) bytes", res.stdout)
    if res.returncode != 0 or m is None:
        raise AssertionError(
            f"stack_depth.py --root {root}: {res.returncode}\n{res.stdout}{res.stderr}")
    return int(m.group(1))


def _stack_size(elf: Path) -> int:
    out = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    m = re.search(r"^\.stack\s+(\d+)", out, re.M)
    assert m is not None, out
    return int(m.group(1))


@pytest.mark.parametrize("core", ["float", "fixed"])
def test_deepest_chain_and_interrupts_fit_the_stack(core: str) -> None:
    why = f4_build.missing_toolchain()
    if why is None and shutil.which("arm-none-eabi-size") is None:
        why = "arm-none-eabi-size is not installed"
    if why is not None:
        pytest.skip(why)
    elf = _build(core)
    obj = elf.parent / "obj"
    thread = _depth(obj, "main")
    irq = sum(EXC_FRAME_B + max(_depth(obj, h) for h in level) for level in LEVELS)
    stack = _stack_size(elf)
    assert thread > 1000, f"{core}: {thread} B from main: the call graphs are not being read"
    assert thread + irq <= stack, (
        f"{core}: the deepest chain from main is {thread} B, the three interrupt levels {irq} B: "
        f"{thread + irq} B > the {stack} B stack (docs/app.md 'Static stack')")
