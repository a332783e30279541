#!/usr/bin/env python3
"""Where the bytes of an ARM ELF's .text come from: per source file and the largest functions.

    tools/fixed/elf_by_file.py ELF [--top N] [--funcs N] [--readelf R] [--nm NM]

Code is counted from the DWARF line table: each row's bytes up to the next row of its sequence,
in the file its source line is written in (so code a header inlines counts in the header, and
code LTO inlines from one file into another's function counts in the file it was written in).
Constant tables carry no line information and are counted by their symbol (nm -l names the
file). What neither covers (library code without line information, padding) is printed as the
rest. Used by make fixed-core-size (tools/fixed/core_size.sh) and make target-bench
(tools/fixed/f103_image.py). Standard library only.
"""
from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys


def text_range(readelf: str, elf: str) -> tuple[int, int]:
    out = subprocess.run([readelf, "-S", "-W", elf], check=True, capture_output=True,
                         text=True).stdout
    for line in out.splitlines():
        m = re.search(r"\s\.text\s+PROGBITS\s+([0-9a-f]+)\s+[0-9a-f]+\s+([0-9a-f]+)", line)
        if m:
            lo = int(m.group(1), 16)
            return lo, lo + int(m.group(2), 16)
    raise SystemExit(f"elf_by_file: {elf}: no .text section")


def by_file(elf: str, readelf: str = "arm-none-eabi-readelf",
            nm: str = "arm-none-eabi-nm") -> tuple[int, collections.Counter[str],
                                                   list[tuple[int, str, str]]]:
    """(.text size, bytes per source file, [(size, function, file)] of the functions)."""
    lo, hi = text_range(readelf, elf)
    lines = subprocess.run([readelf, "--debug-dump=decodedline", elf], check=True,
                           capture_output=True, text=True).stdout
    rows = []
    for line in lines.splitlines():
        f = line.split()
        if len(f) >= 3 and f[2].startswith("0x"):
            rows.append((f[0], f[1] == "-", int(f[2], 16)))
    per: collections.Counter[str] = collections.Counter()
    for (name, end, a), (_, _, b) in zip(rows, rows[1:], strict=False):
        if end or not lo <= a < hi or b < a:
            continue
        per[name] += min(b, hi) - a
    syms = subprocess.run([nm, "-l", "-S", "--defined-only", elf], check=True,
                          capture_output=True, text=True).stdout
    funcs = []
    for line in syms.splitlines():
        f = line.split()
        if len(f) < 4 or len(f[1]) != 8:
            continue
        src = f[4].rsplit(":", 1)[0].rsplit("/", 1)[-1] if len(f) >= 5 else "?"
        if f[2] in "rR":
            # constant tables carry no line information: named by their symbol's file
            per[(src if src != "?" else f[3].split(".")[0]) + " (constant)"] += int(f[1], 16)
        elif f[2] in "tT":
            funcs.append((int(f[1], 16), f[3], src))
    rest = (hi - lo) - sum(per.values())
    if rest > 0:
        per["(no line information: library code, padding)"] += rest
    return hi - lo, per, sorted(funcs, reverse=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("elf")
    ap.add_argument("--top", type=int, default=0, help="files to print (0: all)")
    ap.add_argument("--funcs", type=int, default=20, help="largest functions to print")
    ap.add_argument("--readelf", default="arm-none-eabi-readelf")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--indent", default="  ")
    a = ap.parse_args(argv)
    size, per, funcs = by_file(a.elf, a.readelf, a.nm)
    p = a.indent
    print(f"{p}by source file ({size} B of .text): code from the DWARF line table, a header's"
          " inlined code counted in the header; constants from the symbols")
    for name, n in per.most_common(a.top or None):
        print(f"{p}{n:7d} B  {name}")
    if a.funcs:
        print(f"{p}largest functions (nm -S):")
        for n, name, src in funcs[:a.funcs]:
            print(f"{p}{n:7d} B  {name} ({src})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
