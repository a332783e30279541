#!/usr/bin/env python3
"""The deepest static call chain of a firmware image, from GCC's call graphs.

    make fw-stm32f4 BUILD=build/nolto F4_LTO=        (objects with -fcallgraph-info=su, no LTO)
    python3 tools/stack_depth.py build/nolto/fw/stm32f4/obj [--root main] [--top 3]

Reads every *.ci file (VCG graphs: one node per function with its frame, "N bytes (static)",
one edge per direct call) and prints the chains from the root with the largest sum of frames.
What it cannot see: indirect calls (function pointers), frames of library functions that were not
compiled with the flag (newlib's libm: counted as --leaf bytes each), interrupts stacked on top,
and what LTO changes (it inlines and merges frames; the figures are for the objects without it).
A recursive cycle is reported and cut.
"""

from __future__ import annotations

import argparse
import re
import sys
from functools import cache
from pathlib import Path

_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
_FRAME = re.compile(r"\\n(\d+) bytes \((static|dynamic[^)]*)\)")


def load(obj_dir: Path) -> tuple[dict[str, int], dict[str, set[str]], dict[str, str]]:
    """Frames, call edges, and the short name of every node (all .ci files under obj_dir)."""
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    name: dict[str, str] = {}
    for ci in sorted(obj_dir.rglob("*.ci")):
        for line in ci.read_text(errors="replace").splitlines():
            m = _NODE.match(line)
            if m:
                title, label = m.group(1), m.group(2)
                name[title] = label.split("\\n", 1)[0]
                f = _FRAME.search(label)
                if f:
                    frames[title] = int(f.group(1))
                continue
            m = _EDGE.match(line)
            if m:
                calls.setdefault(m.group(1), set()).add(m.group(2))
    return frames, calls, name


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("obj_dir", type=Path)
    ap.add_argument("--root", default="main")
    ap.add_argument("--leaf", type=int, default=64,
                    help="bytes for a function without a frame record (a library leaf)")
    ap.add_argument("--through", default="",
                    help="only chains through this function (e.g. lloc_reloc_step)")
    a = ap.parse_args()
    frames, calls, name = load(a.obj_dir)
    if not frames:
        print(f"error: no *.ci call graphs under {a.obj_dir} (build with -fcallgraph-info=su)",
              file=sys.stderr)
        return 1
    cycles: set[str] = set()
    on_path: set[str] = set()

    @cache
    def deepest(node: str, need: str) -> tuple[int, tuple[str, ...]]:
        """(bytes, chain) of the deepest chain from node; through `need` when it is given."""
        own = frames.get(node, a.leaf if node not in calls else 0)
        here = need == "" or name.get(node, node) == need
        best: tuple[int, tuple[str, ...]] | None = (own, (node,)) if here else None
        on_path.add(node)
        for callee in sorted(calls.get(node, ())):
            if callee in on_path:
                cycles.add(f"{name.get(node, node)} -> {name.get(callee, callee)}")
                continue
            d, chain = deepest(callee, "" if here else need)
            if chain and (best is None or own + d > best[0]):
                best = (own + d, (node, *chain))
        on_path.discard(node)
        return best if best is not None else (0, ())

    roots = [t for t in frames if name.get(t) == a.root]
    if not roots:
        print(f"error: no function {a.root!r} in the call graphs", file=sys.stderr)
        return 1
    total, chain = max(deepest(r, a.through) for r in roots)
    if not chain:
        print(f"no chain from {a.root} through {a.through}")
        return 1
    print(f"deepest chain from {a.root}" + (f" through {a.through}" if a.through else "")
          + f": {total} bytes")
    for t in chain:
        print(f"  {frames.get(t, a.leaf):6d}  {name.get(t, t)}")
    for c in sorted(cycles):
        print(f"  (recursion cut: {c})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
