"""tools/fixed/m3_cpi.py: the Cortex-M3 timing model's pricing (ARM DDI 0337's instruction
timings) and its sum over a per-block profile, on hand-made blocks whose cycles are worked out
here by hand."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "fixed"))

from m3_cpi import FLASH_WAIT, Insn, _base, block_cycles, parse_profile, price  # noqa: E402


@pytest.mark.parametrize(
    ("written", "base"),
    [
        ("movs", "mov"),     # the flag-setting s, not the condition vs
        ("bls", "b"),        # a branch if lower or same, not bl + s
        ("blt.n", "b"),
        ("bl", "bl"),
        ("ldrbeq", "ldrb"),
        ("ldrd", "ldrd"),
        ("umull", "umull"),
        ("addeq.w", "addeq"),  # an unpriced one stays as written (less its width): 1 cycle
        ("orrs.w", "orrs"),
        ("cbnz", "cbnz"),
    ],
)
def test_base_mnemonics(written: str, base: str) -> None:
    assert _base(written) == base


def test_prices() -> None:
    def p(op: str, args: str = "", prev_mem: bool = False) -> tuple[int, int, int]:
        lo, hi, fl, _, _ = price(Insn(4, op, args), prev_mem)
        return lo, hi, fl

    assert p("add", "r0, r1") == (1, 1, 0)
    assert p("ldr", "r0, [r1, #4]") == (2, 2, 0)
    assert p("ldr", "r0, [r1, #4]", prev_mem=True) == (1, 2, 0)      # pipelined with the last
    assert p("ldr", "r3, [pc, #12]") == (2, 2, FLASH_WAIT)           # a literal: from flash
    assert p("ldrd", "r0, r1, [r2]") == (3, 3, 0)
    assert p("push", "{r4, r5, r6, lr}") == (5, 5, 0)
    assert p("pop", "{r4-r7, pc}") == (6, 6, 0)
    assert p("umull", "r0, r1, r2, r3") == (3, 5, 0)
    assert p("umlal", "r0, r1, r2, r3") == (4, 7, 0)
    assert p("udiv", "r0, r1, r2") == (2, 12, 0)
    assert p("mla", "r0, r1, r2, r3") == (2, 2, 0)
    assert p("itt", "eq") == (0, 1, 0)


def test_block_sum() -> None:
    # one block: push (3 regs), ldr, ldr (pipelined), umull, bl — run 10 times, 10 taken exits
    code = {
        0x100: Insn(2, "push", "{r4, r5, lr}"),
        0x102: Insn(2, "ldr", "r0, [r1]"),
        0x104: Insn(2, "ldr", "r2, [r1, #4]"),
        0x106: Insn(4, "umull", "r0, r1, r0, r2"),
        0x10A: Insn(4, "bl", "0x200"),
    }
    rows = parse_profile("100 50 10 10 14\n")
    c = block_cycles(code, rows)
    assert c.insns == 50 and c.taken == 10 and c.unknown == 0
    low = 4 + 2 + 1 + 3 + 1            # per execution, best cases
    high = 4 + 2 + 2 + 5 + 1           # worst cases
    assert c.low == 10 * (low + 1)     # + the refill P = 1 per taken exit
    assert c.high == 10 * (high + 3)   # P = 3
    assert c.flash == 10 * (high + 3 + FLASH_WAIT)
    # an address the disassembly lacks is counted, priced 1
    c2 = block_cycles({}, parse_profile("300 3 1 0 6\n"))
    assert c2.unknown == 3 and c2.low == 3
