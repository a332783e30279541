"""Clock cycles of a Cortex-M3 run by a timing model: every executed instruction priced with the
Cortex-M3's instruction timings (ARM DDI 0337, "Instruction timings"), from a per-block profile
(tools/qemu/insn_prof.c: each block's executions and how often a taken branch left it) and the
image's disassembly (objdump -d). QEMU counts instructions, not cycles; this turns its counts
into a range of cycles with every assumption written here, not a measurement on a board.

Per instruction (the TRM's figures; P is the pipeline refill after a taken branch, 1 to 3
cycles, depending on the target's alignment and width):

- data processing, MOV, compare, shift, extend, bit field, MUL, IT (when not folded): 1
- MLA, MLS: 2; UMULL, SMULL: 3 to 5 (early termination); UMLAL, SMLAL: 4 to 7
- SDIV, UDIV: 2 to 12 (early termination)
- LDR, STR (one register): 2, or 1 when it follows another load/store it can pipeline with;
  LDRD, STRD: 3; LDM, STM, PUSH, POP: 1 + registers; the PC among the registers: + P
- B, BL, BX, BLX, CBZ, CBNZ: 1 when not taken, 1 + P when taken; TBB, TBH: 2 + P

The bounds: *low* takes the best case of every range (P = 1, pipelined loads, the fast end of
the multiplies and divides, IT folded); *high* the worst (P = 3, every load 2, the slow ends).
The STM32F103 at 72 MHz runs from flash with 2 wait states behind a 2 x 64-bit prefetch buffer:
straight code streams from it, but a taken branch's target and a literal-pool load (LDR from
the PC) wait for flash; *flash* adds 2 cycles to each of those on top of *high*. Interrupts and
the data bus's contention are outside the model (the bench image has none during the step).
Plain Python (no third-party package).
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

FLASH_WAIT = 2  # STM32F103 at 72 MHz (RM0008, FLASH_ACR LATENCY = 2 above 48 MHz)

_LOADS = ("ldr", "ldrb", "ldrh", "ldrsb", "ldrsh", "ldrex", "ldrexb", "ldrexh", "ldrt", "ldrbt",
          "ldrht", "ldrsbt", "ldrsht")
_STORES = ("str", "strb", "strh", "strex", "strexb", "strexh", "strt", "strbt", "strht")
_CONDS = ("eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
          "gt", "le", "al")


@dataclass
class Insn:
    size: int
    op: str        # the mnemonic without width (.w/.n), condition or flag-setting suffix
    args: str


@dataclass
class Cycles:
    insns: int = 0
    low: int = 0
    high: int = 0
    flash: int = 0   # high + the flash wait states
    taken: int = 0   # taken branches
    unknown: int = 0  # instructions not found in the disassembly (counted at 1 cycle)


_PRICED = set(_LOADS) | set(_STORES) | {
    "ldrd", "strd", "ldm", "ldmia", "ldmfd", "ldmdb", "stm", "stmia", "stmea", "stmdb", "stmfd",
    "push", "pop", "umull", "smull", "umlal", "smlal", "mla", "mls", "udiv", "sdiv", "tbb", "tbh",
    "b", "bl", "bx", "blx", "cbz", "cbnz", "mov", "mul"}


def _base(mn: str) -> str:
    """The mnemonic without its width, condition (in an IT block, or a branch's) and flag-setting
    "s", when that leaves one the model prices apart; otherwise as written (priced 1)."""
    m = mn.split(".")[0]
    if m in _PRICED:
        return m
    for c in _CONDS:
        if m.endswith(c):
            stem = m[: -len(c)]
            if stem in _PRICED:
                return stem
            if stem.endswith("s") and stem[:-1] in _PRICED:
                return stem[:-1]
    if m.endswith("s") and m[:-1] in _PRICED:
        return m[:-1]
    return m


def disassemble(objdump: str, elf: Path) -> dict[int, Insn]:
    """Address -> instruction for the image's code (objdump -d)."""
    # the raw bytes say each instruction's size (one or two halfwords)
    out = subprocess.run([objdump, "-d", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    insns: dict[int, Insn] = {}
    pat = re.compile(r"^\s*([0-9a-f]+):\s+((?:[0-9a-f]{4}\s){1,2})\s*([a-z][a-z0-9.]*)\s*(.*)$")
    for line in out.splitlines():
        m = pat.match(line)
        if not m:
            continue
        raw = m.group(2).split()
        insns[int(m.group(1), 16)] = Insn(2 * len(raw), _base(m.group(3)), m.group(4))
    return insns


def _regs(args: str) -> list[str]:
    m = re.search(r"\{([^}]*)\}", args)
    if not m:
        return []
    regs: list[str] = []
    for part in m.group(1).split(","):
        part = part.strip()
        if "-" in part:
            a, b = (int(x.strip()[1:]) for x in part.split("-"))
            regs += [f"r{k}" for k in range(a, b + 1)]
        elif part:
            regs.append(part)
    return regs


def price(insn: Insn, prev_mem: bool) -> tuple[int, int, int, bool, bool]:
    """(low, high, flash extra, is a branch, is a single load/store) of one execution, taken
    branches' refill not included (added per taken branch by block_cycles)."""
    op, args = insn.op, insn.args
    if op in _LOADS or op in _STORES:
        lit = op.startswith("ldr") and "[pc" in args.replace(" ", "")
        return (1 if prev_mem else 2), 2, (FLASH_WAIT if lit else 0), False, True
    if op in ("ldrd", "strd"):
        return 3, 3, 0, False, False
    if op in ("ldm", "ldmia", "ldmfd", "ldmdb", "stm", "stmia", "stmea", "stmdb", "stmfd",
              "push", "pop"):
        n = len(_regs(args)) or 1
        return 1 + n, 1 + n, 0, ("pc" in _regs(args)), False
    if op in ("umull", "smull"):
        return 3, 5, 0, False, False
    if op in ("umlal", "smlal"):
        return 4, 7, 0, False, False
    if op in ("mla", "mls"):
        return 2, 2, 0, False, False
    if op in ("udiv", "sdiv"):
        return 2, 12, 0, False, False
    if op in ("tbb", "tbh"):
        return 2, 2, 0, True, False
    if op in ("b", "bl", "bx", "blx", "cbz", "cbnz"):
        return 1, 1, 0, True, False
    if op.startswith("it"):
        return 0, 1, 0, False, False
    if op in ("mov", "ldr") and args.replace(" ", "").startswith("pc,"):
        return 1, 1, 0, True, False
    return 1, 1, 0, False, False


def block_cycles(insns: dict[int, Insn], rows: list[tuple[int, int, int, int, int]]) -> Cycles:
    """The model's cycles over the profile rows (vaddr, instructions, executions, taken, bytes)."""
    c = Cycles()
    for va, n_insns, execs, taken, _ in rows:
        if execs == 0:
            continue
        per = n_insns // execs  # instructions per execution of the block
        a, prev_mem = va, False
        lo = hi = fl = 0
        for _ in range(per):
            ins = insns.get(a)
            if ins is None:
                c.unknown += execs
                lo, hi = lo + 1, hi + 1
                a += 2
                prev_mem = False
                continue
            l_, h_, f_, _, mem = price(ins, prev_mem)
            lo, hi, fl = lo + l_, hi + h_, fl + f_
            prev_mem = mem
            a += ins.size
        c.insns += n_insns
        c.low += lo * execs
        c.high += hi * execs
        c.flash += (hi + fl) * execs
        # a taken exit pays the refill (1 to 3) and, from flash, the wait for the target's line
        c.low += 1 * taken
        c.high += 3 * taken
        c.flash += (3 + FLASH_WAIT) * taken
        c.taken += taken
    return c


def parse_profile(text: str) -> list[tuple[int, int, int, int, int]]:
    """insn_prof.c's lines "vaddr instructions executions taken bytes"."""
    rows = []
    for line in text.splitlines():
        f = line.split()
        if len(f) >= 5:
            rows.append((int(f[0], 16), int(f[1]), int(f[2]), int(f[3]), int(f[4])))
    return rows
