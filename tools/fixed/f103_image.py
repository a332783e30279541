#!/usr/bin/env python3
"""The STM32F103 image on each core against its budget and issue 16's goals (make target-bench).

    tools/fixed/f103_image.py --float FLOAT.elf --fixed FIXED.elf [--nm arm-none-eabi-nm] --out FILE

Each ELF is port.mk's measurement link (lineloc-f1-measure.elf: the image's objects with room to
spare, so an image over the budget is still measured); flash and RAM are the linker script's
__flash_used and __ram_used (RAM includes the stack). Standard library only.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from elf_by_file import by_file  # noqa: E402

BUDGET_FLASH = 63488  # 62 KiB: the last two 1 KiB pages are the configuration banks
BUDGET_RAM = 20480
GOAL_FLASH = 56 * 1024  # issue 16: the F103 image with the fixed core
GOAL_RAM = 18 * 1024


def symbols(nm: str, elf: str) -> dict[str, int]:
    out = subprocess.run([nm, elf], check=True, capture_output=True, text=True).stdout
    syms: dict[str, int] = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) == 3:
            syms[f[2]] = int(f[0], 16)
    return syms


def verdict(value: int, limit: int) -> str:
    return "met" if value <= limit else f"**not met** (+{value - limit:,} B)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--float", dest="float_elf", required=True)
    ap.add_argument("--fixed", dest="fixed_elf", required=True)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    rows = []
    for core, elf in (("float (soft float)", a.float_elf), ("fixed point", a.fixed_elf)):
        s = symbols(a.nm, elf)
        if "__flash_used" not in s or "__ram_used" not in s:
            print(f"f103_image: {elf}: no __flash_used/__ram_used (not port.mk's link?)",
                  file=sys.stderr)
            return 2
        rows.append((core, s["__flash_used"], s["__ram_used"]))
    lines = [
        "# The STM32F103 image on each core",
        "",
        "Written by `make target-bench` (tools/fixed/f103_image.py) from port.mk's measurement",
        "links (`make fw-stm32f1 F1_CORE=float|fixed`: the same objects with room to spare).",
        "Flash is",
        "text + data, RAM is .data + .bss + .noinit + the 2 KiB stack (the linker script's",
        "`__flash_used`, `__ram_used`).",
        "",
        f"| core | flash | RAM | budget (`make firmware`: {BUDGET_FLASH:,} / {BUDGET_RAM:,} B) |",
        "|---|---:|---:|---|",
    ]
    for core, fl, ram in rows:
        ok = fl <= BUDGET_FLASH and ram <= BUDGET_RAM
        lines.append(f"| {core} | {fl:,} B | {ram:,} B | {'fits' if ok else '**over**'} |")
    _, fl, ram = rows[1]
    lines += [
        "",
        "Issue 16's goals for the image with the fixed core:",
        "",
        "| goal | measured | |",
        "|---|---:|---|",
        f"| flash <= 56 KiB ({GOAL_FLASH:,} B) | {fl:,} B | {verdict(fl, GOAL_FLASH)} |",
        f"| RAM <= 18 KiB ({GOAL_RAM:,} B) | {ram:,} B | {verdict(ram, GOAL_RAM)} |",
        "",
    ]
    readelf = a.nm[:-2] + "readelf" if a.nm.endswith("nm") else "readelf"
    for core, elf in (("float", a.float_elf), ("fixed", a.fixed_elf)):
        size, per, _ = by_file(elf, readelf, a.nm)
        lines += [
            f"Where the {core} image's {size:,} B of .text come from (tools/fixed/elf_by_file.py:"
            " the DWARF line table, LTO's inlining counted in the file the code is written in;"
            " files over 500 B):",
            "",
            "| file | bytes |",
            "|---|---:|",
        ]
        lines += [f"| {name} | {n:,} |" for name, n in per.most_common() if n > 500]
        lines.append("")
    with open(a.out, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
