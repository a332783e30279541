#!/usr/bin/env python3
"""The STM32F103 image on each core against its budget and issue 16's goals (make target-bench).

    tools/fixed/f103_image.py --float C8_FLOAT.elf --fixed C8_FIXED.elf --fixed-cb CB_FIXED.elf \
        [--nm arm-none-eabi-nm] --out FILE

Each ELF is port.mk's measurement link (lineloc-f1-measure.elf: the image's objects with room to
spare, so an image over the budget is still measured); flash and RAM are the linker script's
__flash_used and __ram_used (RAM includes the stack). Standard library only.
"""
from __future__ import annotations

import argparse
import collections
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from elf_by_file import by_file  # noqa: E402

BUDGET_FLASH = 63488  # the C8: 62 KiB, the last two 1 KiB pages are the configuration banks
BUDGET_FLASH_CB = 129024  # the CB: 126 KiB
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


# the image's source files by part of the system, to set the two cores' images side by side (a
# file name belongs to one part on either core; the rest: the app, the drivers, the port, libc)
PARTS = (
    ("line extraction", re.compile(r"^(lines(_fx)?\.c|lines_flow_priv\.h|bits_priv\.h)$")),
    ("EKF", re.compile(r"^ekf(_fx\w*|_slots)?\.[ch]$")),
    ("localizer cycle", re.compile(r"^(localizer(_cfg|_fx|_common)?\.c|localizer_priv\.h)$")),
    ("matching", re.compile(r"^match(_fx)?\.c$")),
    ("integrity monitor", re.compile(r"^(integrity(_fx)?\.c|integ_sm_priv\.h)$")),
    ("map", re.compile(r"^map(_fx\w*)?\.[ch]$")),
    ("odometry", re.compile(r"^odom(_fx)?\.c$")),
    ("arithmetic: fixed.c/.h; soft float, libm, types.c/.h",
     re.compile(r"^(fixed\.[ch]|types\.[ch]|ieee754-\w+\.S|[esw]f_\w+\.c|s_\w+\.c|errno\.c)$")),
    ("the core's glue and the binary32 conversions (app_core_*.c, wire_fx.c, cfg_fx.c, f32i)",
     re.compile(r"^(app_core_(float|fx)\.c|wire_fx\.c|cfg_fx\.c|f32i\.[ch])$")),
)
REST = "app, drivers, port, C library"
NO_LINES = "(no line information: library code, padding)"


def part_of(name: str) -> str:
    if name == NO_LINES:
        return "no line information (constant tables, library code, padding)"
    for part, rx in PARTS:
        if rx.search(name):
            return part
    return REST


def measured(nm: str, elf: str) -> tuple[int, int] | None:
    s = symbols(nm, elf)
    if "__flash_used" not in s or "__ram_used" not in s:
        print(f"f103_image: {elf}: no __flash_used/__ram_used (not port.mk's link?)",
              file=sys.stderr)
        return None
    return s["__flash_used"], s["__ram_used"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--float", dest="float_elf", required=True, help="the C8 with the float core")
    ap.add_argument("--fixed", dest="fixed_elf", required=True, help="the C8 with the fixed core")
    ap.add_argument("--fixed-cb", dest="fixed_cb_elf", required=True,
                    help="the CB (128 KiB) with the fixed core")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    rows = []
    for what, elf, budget in (("STM32F103C8 | float (soft float)", a.float_elf, BUDGET_FLASH),
                              ("STM32F103C8 | fixed point", a.fixed_elf, BUDGET_FLASH),
                              ("STM32F103CB | fixed point", a.fixed_cb_elf, BUDGET_FLASH_CB)):
        m = measured(a.nm, elf)
        if m is None:
            return 2
        rows.append((what, m[0], m[1], budget))
    lines = [
        "# The STM32F103 image on each core",
        "",
        "Written by `make target-bench` (tools/fixed/f103_image.py) from port.mk's measurement",
        "links (`make fw-stm32f1 [F1_PART=c8|cb] F1_CORE=float|fixed`: the same objects with room",
        "to spare). Flash is text + data, RAM is .data + .bss + .noinit + the 2 KiB stack (the",
        "linker script's `__flash_used`, `__ram_used`); the budget is the part's flash less its",
        "two configuration pages, and its 20 KiB of RAM. `make firmware` ships the C8 with the",
        "float core and the CB with the fixed one.",
        "",
        "| part | core | flash | RAM | budget | |",
        "|---|---|---:|---:|---:|---|",
    ]
    for what, fl, ram, budget in rows:
        ok = fl <= budget and ram <= BUDGET_RAM
        lines.append(f"| {what} | {fl:,} B | {ram:,} B | {budget:,} / {BUDGET_RAM:,} B |"
                     f" {'fits' if ok else '**over**'} |")
    _, fl, ram, _ = rows[1]
    lines += [
        "",
        "Issue 16's goals for the image with the fixed core (the same code on both parts but for",
        "the configuration pages' address: the C8's figures):",
        "",
        "| goal | measured | |",
        "|---|---:|---|",
        f"| flash <= 56 KiB ({GOAL_FLASH:,} B) | {fl:,} B | {verdict(fl, GOAL_FLASH)} |",
        f"| RAM <= 18 KiB ({GOAL_RAM:,} B) | {ram:,} B | {verdict(ram, GOAL_RAM)} |",
        "",
    ]
    readelf = a.nm[:-2] + "readelf" if a.nm.endswith("nm") else "readelf"
    per_core = []
    for elf in (a.float_elf, a.fixed_elf):
        size, per, _ = by_file(elf, readelf, a.nm)
        parts: collections.Counter[str] = collections.Counter()
        for name, n in per.items():
            parts[part_of(name)] += n
        per_core.append((size, per, parts))
    (fsize, fper, fparts), (xsize, xper, xparts) = per_core
    order = [p for p, _ in PARTS] + ["no line information (constant tables, library code, padding)",
                                     REST]
    lines += [
        "Where the two C8 images' .text differ, by part of the system",
        "(tools/fixed/elf_by_file.py: the DWARF line table, LTO's inlining counted in the file the",
        "code is written in; the files of each part in the last column):",
        "",
        "| part | float core | fixed core | fixed - float | files |",
        "|---|---:|---:|---:|---|",
    ]
    for p in order:
        files = sorted({n for n in list(fper) + list(xper) if part_of(n) == p and n != NO_LINES},
                       key=lambda n: -(fper.get(n, 0) + xper.get(n, 0)))
        shown = ", ".join(files[:6]) + (", ..." if len(files) > 6 else "")
        lines.append(f"| {p} | {fparts[p]:,} | {xparts[p]:,} | {xparts[p] - fparts[p]:+,} |"
                     f" {shown} |")
    lines += [f"| all .text | {fsize:,} | {xsize:,} | {xsize - fsize:+,} | |", ""]
    for core, (size, per, _) in zip(("float", "fixed"), per_core, strict=True):
        lines += [
            f"The {core} C8 image's {size:,} B of .text by file (files over 500 B):",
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
