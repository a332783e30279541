#!/usr/bin/env python3
"""Calls run one way (STYLE.md: "a module never calls back into the file that uses it"): the
file-level reference graph of each program has no cycle.

    tools/lint/call_cycles.py [--nm NM] --group NAME OBJ... [--group NAME OBJ...]

One group is the object files of one link (the posix firmware, an STM32 image, the host library).
File A uses file B when a symbol A leaves undefined is defined by B (`nm -P`: a call, or the
address or contents of a global). Files are named by their source: the part of an object's path
after its last "/obj/", with ".o" -> ".c" (build/fw/posix/obj/firmware/app/src/app.o ->
firmware/app/src/app.c). A strong definition wins over a weak one (a port's interrupt handler over
the startup file's default). What nm cannot see is not checked: calls through function pointers
(the callbacks a lower layer is handed, by design) and static inline functions of headers.

Every strongly connected component of more than one file is a cycle: printed as one closed path
with the symbols of each step, then every reference inside the component, and the exit status is 1.
LTO objects (the STM32 builds) are read through the toolchain's nm and its LTO plugin.
Standard library only (runs with the system python3).
"""
from __future__ import annotations

import collections
import subprocess
import sys
from collections.abc import Iterable, Mapping

Graph = Mapping[str, Mapping[str, Iterable[str]]]  # file -> file it uses -> the symbols


def source_name(obj: str) -> str:
    """The source file an object was built from (its path after the last "/obj/")."""
    cut = obj.rfind("/obj/")
    name = obj[cut + len("/obj/"):] if cut >= 0 else obj
    return name[:-2] + ".c" if name.endswith(".o") else name


def read_symbols(nm: str, obj: str) -> tuple[set[str], set[str], set[str]]:
    """(strong definitions, weak definitions, undefined references) of one object file."""
    out = subprocess.run([nm, "-P", obj], check=True, capture_output=True, text=True).stdout
    strong: set[str] = set()
    weak: set[str] = set()
    undef: set[str] = set()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 2 or len(parts[1]) != 1:
            continue
        name, kind = parts[0], parts[1]
        if kind == "U":
            undef.add(name)
        elif kind in "VWvw":
            weak.add(name)
        elif kind.isupper():
            strong.add(name)  # lower case: a local symbol, invisible to other files
    return strong, weak, undef


Symbols = Mapping[str, tuple[set[str], set[str], set[str]]]  # file -> (strong, weak, undefined)


def build_graph(symbols: Symbols) -> dict[str, dict[str, set[str]]]:
    """file -> {file it uses: symbols}, from each file's (strong, weak, undefined) symbols."""
    owner: dict[str, set[str]] = collections.defaultdict(set)
    for f, (strong, _weak, _undef) in symbols.items():
        for s in strong:
            owner[s].add(f)
    for f, (_strong, weak, _undef) in symbols.items():
        for s in weak:
            if s not in owner or all(s in symbols[o][1] for o in owner[s]):
                owner[s].add(f)  # weak only where no file defines it strong
    graph: dict[str, dict[str, set[str]]] = {f: {} for f in symbols}
    for f, (_strong, _weak, undef) in symbols.items():
        for s in undef:
            for g in owner.get(s, ()):
                if g != f:
                    graph[f].setdefault(g, set()).add(s)
    return graph


def components(graph: Graph) -> list[list[str]]:
    """The strongly connected components of more than one file (Tarjan, iterative), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    nodes = sorted(set(graph) | {g for f in graph for g in graph[f]})
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, {}))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, {})))))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    comp.append(m)
                    if m == node:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def closed_path(graph: Graph, comp: list[str]) -> list[str]:
    """A shortest cycle through the component's first file: [a, b, ..., a]."""
    start = comp[0]
    inside = set(comp)
    prev: dict[str, str] = {}
    queue = collections.deque([start])
    while queue:
        f = queue.popleft()
        for g in sorted(graph.get(f, {})):
            if g not in inside:
                continue
            if g == start:
                path = [f]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [start, *reversed(path[:-1]), start]
            if g not in prev:
                prev[g] = f
                queue.append(g)
    return [start]  # unreachable for a component of more than one file


def _syms(names: Iterable[str], most: int = 4) -> str:
    s = sorted(names)
    return ", ".join(s[:most]) + (f", ... ({len(s)})" if len(s) > most else "")


def report(name: str, graph: Graph) -> list[str]:
    """The lines that describe every cycle of one group (empty: none)."""
    lines: list[str] = []
    for comp in components(graph):
        path = closed_path(graph, comp)
        lines.append(f"call-cycles: {name}: cycle: " + " -> ".join(path))
        for a, b in zip(path, path[1:], strict=False):
            lines.append(f"    {a} -> {b}: {_syms(graph[a][b])}")
        lines.append(f"  every reference between these {len(comp)} files:")
        for a in comp:
            for b in sorted(graph.get(a, {})):
                if b in comp:
                    lines.append(f"    {a} -> {b}: {_syms(graph[a][b], 8)}")
    return lines


USAGE = "usage: call_cycles.py [--nm NM] --group NAME OBJ... [[--nm NM] --group NAME OBJ...]"


def parse_groups(argv: list[str]) -> list[tuple[str, str, list[str]]]:
    """(nm, name, objects) per --group; an --nm applies to the groups after it."""
    groups: list[tuple[str, str, list[str]]] = []
    nm = "nm"
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--nm" and i + 1 < len(argv):
            nm = argv[i + 1]
            i += 2
        elif a == "--group" and i + 1 < len(argv):
            j = i + 2
            while j < len(argv) and argv[j] not in ("--group", "--nm"):
                j += 1
            groups.append((nm, argv[i + 1], argv[i + 2:j]))
            i = j
        else:
            raise SystemExit(f"{USAGE}\ncall_cycles.py: unexpected argument {a!r}")
    if not groups:
        raise SystemExit(f"{USAGE}\ncall_cycles.py: no --group given")
    return groups


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] in (["-h"], ["--help"]):
        print(__doc__)
        return 0
    bad = 0
    for nm, name, objs in parse_groups(argv):
        if not objs:
            print(f"call-cycles: {name}: no object files", file=sys.stderr)
            return 2
        symbols = {source_name(obj): read_symbols(nm, obj) for obj in objs}
        graph = build_graph(symbols)
        lines = report(name, graph)
        if lines:
            bad += 1
            print("\n".join(lines))
        else:
            edges = sum(len(v) for v in graph.values())
            print(f"call-cycles: {name}: {len(graph)} files, {edges} file-to-file references, "
                  "no cycle")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
