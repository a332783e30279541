"""Executed Cortex-M4F instructions per localizer cycle (lloc_loc_step) under QEMU.

    make target-bench BUILD=build       (builds the image and the plugin, then runs this)
    python tools/qemu/count_insns.py --elf E --plugin P --work DIR --out OUT.md

A simulated run (paper_room, seed 1, 30 s, EKF + LRF + camera) is written as an input file of the
QEMU test image (tests/target/qemu_io.py) and run on qemu-system-arm -M netduinoplus2 with the
counting plugin tools/qemu/insn_count.c, which counts the instructions executed from
lloc_qemu_mark_begin to lloc_qemu_mark_end around each lloc_loc_step call. The first cycles are
counted a second time from QEMU's own exec trace (-one-insn-per-tb, spelt -singlestep before
QEMU 8.1, with -d exec,nochain: one log line per executed instruction) and must agree exactly.
Prints the figures and writes a Markdown table.
"""

from __future__ import annotations

import argparse
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "target"))

import qemu_io  # noqa: E402

from lineloc.localizer import FLAG_LOST, FLAG_SCAN_USED  # noqa: E402
from lineloc.mapfile import IndexConfig, MapIndex, build_index  # noqa: E402
from lineloc.reloc_eval import MODE_NO_CAMERA, Trial  # noqa: E402
from lineloc.sim import SimConfig, simulate  # noqa: E402
from lineloc.sim.sil import stated_map_rows, stated_rows  # noqa: E402
from lineloc.sim.worlds import tile_walls  # noqa: E402

GOAL_INSNS = 150_000  # under 1 ms at 168 MHz with one instruction per clock
GOAL_SEARCH_INSNS = 1_500_000  # issue 13: any cycle while searching (under 9 % of 100 ms)
# searching runs: (trial, what): a given map (the stated survey), the search's own default budget
SEARCH_TRIALS: tuple[tuple[Trial, str], ...] = (
    (Trial("unknown", "paper_room", 1201), "paper room, unknown start, camera"),
    (Trial("unknown", "paper_room", 1201, MODE_NO_CAMERA), "paper room, unknown start, no camera"),
    (Trial("kidnap", "paper_room", 1001), "paper room, kidnap while standing, camera"),
    (Trial("kidnap", "l_corridor", 2001, driving=True), "L corridor, kidnap while driving, camera"),
    (Trial("unknown", "hall", 4201, MODE_NO_CAMERA), "hall, unknown start, no camera"),
    (Trial("unknown", "sym_room", 5201, MODE_NO_CAMERA), "symmetric room, unknown, no camera"),
)
GOAL_MAP_SIZE_REL = (
    0.10  # issue 14: per-cycle cost within 10 % from a room to a 2,000-line building
)
# the building: the run's room tiled 14 x 8 (112 copies, 2016 lines of the paper room's 18), the
# robot in copy (6, 4); its index for the LMS 221's 8.183 m range (docs/maps.md)
BUILDING_TILES = (14, 8)
BUILDING_HOME = (6, 4)
BUILDING_INDEX = IndexConfig(cell_m=2.0, range_m=8.183, margin_m=0.5)
F_CPU_HZ = 168e6
TIMEOUT_S = 120.0
M4F_MACHINE = qemu_io.MACHINES["m4f"]


def symbol(elf: Path, name: str, nm: str = "arm-none-eabi-nm") -> int:
    out = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1  # Thumb bit off: the address QEMU executes
    raise SystemExit(f"error: {name} not in {elf}")


def plugin_counts(elf: Path, plugin: Path, inp: Path, out: Path, counts: Path) -> list[int]:
    b = symbol(elf, "lloc_qemu_mark_begin")
    e = symbol(elf, "lloc_qemu_mark_end")
    arg = f"{plugin},begin={b:#x},end={e:#x},out={counts}"
    r = qemu_io.run_image(elf, M4F_MACHINE, inp, out, TIMEOUT_S, plugin=arg)
    if r.returncode != 0:
        raise SystemExit(f"error: QEMU exit {r.returncode}: {r.stderr.strip()}")
    lines = counts.read_text().splitlines()
    return [int(x) for x in lines if x.strip().isdigit()]  # the last line is "total N"


def qemu_version() -> str:
    r = subprocess.run([qemu_io.QEMU, "--version"], capture_output=True, text=True, check=False)
    return r.stdout.splitlines()[0] if r.stdout else qemu_io.QEMU


def singlestep_option() -> str:
    """One instruction per translation block: -one-insn-per-tb, or -singlestep before QEMU 8.1."""
    r = subprocess.run([qemu_io.QEMU, "-help"], capture_output=True, text=True, check=False)
    return "-one-insn-per-tb" if "-one-insn-per-tb" in r.stdout else "-singlestep"


_TRACE = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/[0-9a-f]+/[0-9a-f]+\] ?(\S*)")


def trace_counts(elf: Path, inp: Path, out: Path, log: Path) -> tuple[list[int], dict[str, int]]:
    """The same from QEMU's exec trace: one 'Trace' line per executed instruction. Also the
    instructions per function (the symbol QEMU names) over the last traced cycle."""
    b = symbol(elf, "lloc_qemu_mark_begin")
    e = symbol(elf, "lloc_qemu_mark_end")
    cmd = qemu_io.qemu_cmd(elf, M4F_MACHINE, inp, out)
    cmd += [singlestep_option(), "-d", "exec,nochain", "-D", str(log)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    if r.returncode != 0:
        raise SystemExit(f"error: QEMU (trace) exit {r.returncode}: {r.stderr.strip()}")
    res: list[int] = []
    n = -1
    per_fn: dict[str, int] = {}
    with log.open() as f:
        for line in f:
            m = _TRACE.match(line)
            if m is None:
                continue
            pc = int(m.group(1), 16)
            if pc == b:
                n = 0
                per_fn = {}
            elif pc == e and n >= 0:
                res.append(n)
                n = -1
            if n >= 0:
                n += 1
                fn = m.group(2) or "?"
                per_fn[fn] = per_fn.get(fn, 0) + 1
    log.unlink()
    return res, per_fn


def truncated_input(src: Path, dst: Path, n_cycles: int, log_n: int) -> None:
    """The first n_cycles of an input file (records are variable length: re-read them)."""
    if n_cycles > log_n:
        raise ValueError("more cycles than the input has")
    data = src.read_bytes()
    off = qemu_io.header_size(data)
    for _ in range(n_cycles):
        has_scan, has_head = data[off + 16], data[off + 17]
        nb = int.from_bytes(data[off + 18 : off + 20], "little")
        off += 20 + (16 + 3 * nb if has_scan else 0) + (16 if has_head else 0)
    dst.write_bytes(data[:8] + n_cycles.to_bytes(4, "little") + data[12:off])


def bench_log(seed: int, duration_s: float):  # type: ignore[no-untyped-def]
    return simulate("paper_room", SimConfig(seed=seed, duration_s=duration_s))


def building(log) -> tuple[np.ndarray, MapIndex]:  # type: ignore[no-untyped-def]
    """The building map of the map-size rows: rows (the log's stated survey accuracy) + index."""
    walls = tile_walls(
        np.asarray(log.map_segments, dtype=float), *BUILDING_TILES, 0.3, BUILDING_HOME
    )
    rows = stated_rows(log, walls)
    return rows, build_index(rows, BUILDING_INDEX)


def write_builtin_map(path: Path, rows: np.ndarray, index: MapIndex) -> None:
    """The building as const C data for the image (tests/target/qemu_core_main.c,
    LLOC_QEMU_BUILTIN_MAP): lines as lloc_map_attach takes them (canonical, from lloc.match's
    survey rows, which are), the index's offsets and ids."""

    def f(v: float) -> str:
        return f"{float(np.float32(v)):.9e}f"

    out = [
        f"/* generated by tools/qemu/count_insns.py --write-builtin-map: {len(rows)} lines, "
        f"{index.nx} x {index.ny} cells of {index.cell_m:g} m; do not edit */",
        f"static const uint32_t prv_builtin_n = {len(rows)}u;",
        f"static const lloc_segment_t prv_builtin_lines[{len(rows)}] = {{",
    ]
    for r in rows:
        out.append(
            f"    {{{{{f(r[0])}, {f(r[1])}}}, {{{f(r[2])}, {f(r[3])}}}, "
            f"{{{f(r[4])}, {f(r[5])}, {{{f(r[6])}, {f(r[7])}, {f(r[8])}}}}}, "
            f"0u, 0u, 0u, 0.0f, {{0.0f, 0.0f}}}},"
        )
    out.append("};")
    out.append(f"static const uint32_t prv_builtin_start[{len(index.start)}] = {{")
    out += [
        "    " + ", ".join(f"{int(v)}u" for v in index.start[k : k + 12]) + ","
        for k in range(0, len(index.start), 12)
    ]
    out.append("};")
    ids = index.ids if len(index.ids) else np.zeros(1, np.uint16)
    out.append(f"static const uint16_t prv_builtin_ids[{len(ids)}] = {{")
    out += [
        "    " + ", ".join(f"{int(v)}u" for v in ids[k : k + 16]) + ","
        for k in range(0, len(ids), 16)
    ]
    out.append("};")
    out.append(
        f"static const lloc_map_grid_t prv_builtin_grid = {{{f(index.x0_m)}, {f(index.y0_m)}, "
        f"{f(index.cell_m)}, {index.nx}u, {index.ny}u, prv_builtin_start, prv_builtin_ids}};"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out) + "\n")


def map_size_rows(args: argparse.Namespace) -> list[str]:
    """The same run localized against its room (the stated survey, every line visited) and against
    the building made of 112 copies of it (built into the image's flash, with its index)."""
    log = bench_log(args.seed, args.duration)
    rows_room = stated_map_rows(log)
    rows_b, index = building(log)
    res = {}
    for name, elf, kw in (
        ("room", args.elf, {"map_rows": rows_room}),
        ("building", args.building_elf, {"builtin_map": True}),
    ):
        inp, out, cnt = (
            args.work / f"m_{name}_in.bin",
            args.work / f"m_{name}_out.bin",
            args.work / f"m_{name}.txt",
        )
        n = qemu_io.write_input(inp, log, "lrf_camera", **kw)
        counts = np.asarray(
            plugin_counts(elf, args.plugin.resolve(), inp, out, cnt), dtype=np.int64
        )
        if counts.size != n:
            raise SystemExit(f"error: {counts.size} counted cycles, {n} in the input")
        rec = qemu_io.read_output(out).rec
        sel = (
            ((rec["flags"] & FLAG_SCAN_USED) != 0)
            & ((rec["flags"] & FLAG_LOST) == 0)
            & (np.arange(n) >= 2)
        )
        res[name] = (counts, sel, rec)
    c_room, s_room, r_room = res["room"]
    c_b, s_b, r_b = res["building"]
    both = s_room & s_b
    d_pose = np.abs(r_room["pose"][both] - r_b["pose"][both]).max(axis=0)
    per_cell = np.diff(index.start.astype(np.int64))
    out = [
        "## Map size: a room and a 2,016-line building (issue 14)",
        "",
        f"The run above localized against its room's map ({len(rows_room)} lines, the stated "
        f"survey, every line visited) and against a building of "
        f"{BUILDING_TILES[0] * BUILDING_TILES[1]} copies "
        f"of that room ({len(rows_b)} lines, `lineloc.sim.worlds.tile_walls`, the robot in copy "
        f"{BUILDING_HOME}) held in the image's flash with its spatial index "
        f"({index.nx} x {index.ny} cells of {index.cell_m:g} m, {per_cell.mean():.1f} lines per "
        f"cell on average, {per_cell.max()} at most; image `{args.building_elf.name}`). "
        f"Cycles: a scan fused, "
        f"not LOST, from cycle 2. Goal: within {100 * GOAL_MAP_SIZE_REL:.0f} % (mean).",
        "",
        "| map | lines | n | mean | median | p95 | max |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    means = {}
    for name, (counts, sel, _), nl in (
        ("room", res["room"], len(rows_room)),
        ("building", res["building"], len(rows_b)),
    ):
        mn, med, p95, mx = stats(counts[sel])
        means[name] = float(counts[sel].mean())
        out.append(
            f"| {name} | {nl} | {int(sel.sum())} | {means[name]:,.0f} | {med:,} | {p95:,} "
            f"| {mx:,} |"
        )
        print(
            f"  map size: {name:8s} {nl:5d} lines n={int(sel.sum()):4d} "
            f"mean {means[name]:9.0f} max {mx:8d}"
        )
    rel = means["building"] / means["room"] - 1.0
    out += [
        "",
        f"Building vs room: {100 * rel:+.1f} % per cycle (mean): "
        f"{'within' if abs(rel) <= GOAL_MAP_SIZE_REL else 'NOT within'} the goal. The two "
        f"estimates differ by at most {1000 * d_pose[0]:.2f} mm, {1000 * d_pose[1]:.2f} mm, "
        f"{np.degrees(d_pose[2]):.3f} deg (x, y, theta) over the {int(both.sum())} cycles "
        f"both count.",
        "",
    ]
    print(f"  map size: building vs room {100 * rel:+.1f} %")
    return out


def stats(x: np.ndarray) -> tuple[int, int, int, int]:
    return int(x.min()), int(np.median(x)), int(np.percentile(x, 95)), int(x.max())


def searching_rows(args: argparse.Namespace) -> tuple[list[str], int]:
    """Count the searching runs; Markdown rows and the largest count of a searching cycle."""
    rows: list[str] = []
    worst = 0
    for trial, what in SEARCH_TRIALS:
        log = simulate(trial.world, trial.sim_config())
        inp, out, cnt = args.work / "s_in.bin", args.work / "s_out.bin", args.work / "s_counts.txt"
        unknown = trial.kind == "unknown"
        n = qemu_io.write_input(
            inp,
            log,
            trial.mode,
            pose0=(0.0, 0.0, 0.0) if unknown else None,
            map_rows=stated_map_rows(log),
            start_unknown=unknown,
            budget_ops=args.budget,
        )
        counts = np.asarray(
            plugin_counts(args.elf, args.plugin.resolve(), inp, out, cnt), dtype=np.int64
        )
        if counts.size != n:
            raise SystemExit(f"error: {counts.size} counted cycles, {n} in the input")
        rec = qemu_io.read_output(out).rec
        lost = (rec["flags"] & FLAG_LOST) != 0
        track = ~lost & (np.arange(n) >= 2)
        for name, sel in (("searching (LOST)", lost), ("tracking", track)):
            if not sel.any():
                rows.append(f"| {what} | {name} | 0 | | | | | | |")
                continue
            mn, med, p95, mx = stats(counts[sel])
            verdict = "-"  # tracking with a given map: compare_tracking.py holds it against before
            if name.startswith("searching"):
                worst = max(worst, mx)
                verdict = f"{'yes' if mx <= GOAL_SEARCH_INSNS else 'no'} (<= {GOAL_SEARCH_INSNS:,})"
            rows.append(
                f"| {what} | {name} | {int(sel.sum())} | {mn:,} | {med:,} | {p95:,} | "
                f"{mx:,} | {mx / F_CPU_HZ * 1e3:.3f} ms | {verdict} |"
            )
            print(f"  {what:44s} {name:17s} n={int(sel.sum()):4d} median {med:8d} max {mx:8d}")
    return rows, worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--elf", type=Path, help="qemu_core_m4f.elf")
    ap.add_argument(
        "--building-elf",
        type=Path,
        help="the image with the building map built in (the map-size rows)",
    )
    ap.add_argument(
        "--write-builtin-map",
        type=Path,
        metavar="HEADER",
        help="only write the building map as C (for the building image) and stop",
    )
    ap.add_argument("--plugin", type=Path, help="libinsn_count.so")
    ap.add_argument("--work", type=Path, help="scratch directory")
    ap.add_argument("--out", type=Path, help="Markdown report to write")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds")
    ap.add_argument(
        "--trace-cycles",
        type=int,
        default=4,
        help="cycles cross-checked against the exec trace (0: none)",
    )
    ap.add_argument(
        "--budget",
        type=int,
        default=None,
        help="reloc.budget_ops of the searching runs (default: the configuration's)",
    )
    ap.add_argument("--no-search", action="store_true", help="skip the searching runs")
    args = ap.parse_args()
    if args.write_builtin_map is not None:
        write_builtin_map(args.write_builtin_map, *building(bench_log(args.seed, args.duration)))
        print(f"wrote {args.write_builtin_map}")
        return
    if args.elf is None or args.plugin is None or args.work is None:
        ap.error("--elf, --plugin and --work are needed")
    args.work.mkdir(parents=True, exist_ok=True)
    inp, out, cnt = args.work / "in.bin", args.work / "out.bin", args.work / "counts.txt"
    log = bench_log(args.seed, args.duration)
    n = qemu_io.write_input(inp, log, "lrf_camera")
    t0 = time.monotonic()
    counts = np.asarray(
        plugin_counts(args.elf, args.plugin.resolve(), inp, out, cnt), dtype=np.int64
    )
    wall = time.monotonic() - t0
    if counts.size != n:
        raise SystemExit(f"error: {counts.size} counted cycles, {n} in the input")
    rec = qemu_io.read_output(out).rec
    scan = (rec["flags"] & FLAG_SCAN_USED) != 0
    fused = scan & (rec["n_updates"] > 0)
    steady = np.arange(n) >= 2  # cycle 0 primes the odometry, cycle 1 builds the map
    trace_ok = ""
    per_fn: dict[str, int] = {}
    if args.trace_cycles > 0:
        k = min(args.trace_cycles, n)
        truncated_input(inp, args.work / "in_short.bin", k, n)
        one = singlestep_option()
        tc, per_fn = trace_counts(
            args.elf,
            args.work / "in_short.bin",
            args.work / "out_short.bin",
            args.work / "exec.log",
        )
        if tc != counts[:k].tolist():
            raise SystemExit(f"error: exec trace {tc} != plugin {counts[:k].tolist()}")
        trace_ok = (
            f"the exec trace ({one} -d exec,nochain) gives the same counts for cycles 0-{k - 1}"
        )
    rows = [
        ("every cycle", np.ones(n, bool)),
        ("cycles 2.. (after priming and map building)", steady),
        ("scan matched and fused (n_updates > 0)", fused & steady),
        ("without a scan", ~scan & steady),
    ]
    lines = [
        "# Instructions per localizer cycle on the Cortex-M4F (QEMU)",
        "",
        "Written by `make target-bench` (tools/qemu/count_insns.py); do not edit by hand.",
        "",
        f"- run: paper_room, seed {args.seed}, {args.duration:g} s simulated, EKF + LRF + camera, "
        f"{n} cycles (361-beam scans); image `{args.elf.name}` (-O2, -mcpu=cortex-m4 "
        "-mfpu=fpv4-sp-d16 -mfloat-abi=hard, -ffp-contract=off)",
        "- counted: instructions executed from lloc_qemu_mark_begin to lloc_qemu_mark_end, i.e. "
        "one lloc_loc_step call plus ~6 instructions of call sequence "
        "(QEMU plugin tools/qemu/insn_count.c)",
        f"- {trace_ok}" if trace_ok else "- exec-trace cross-check: skipped",
        f"- goal: <= {GOAL_INSNS:,} instructions (1 ms at 168 MHz at one instruction per clock)",
        f"- {qemu_version()} on {platform.machine()}, plugin run {wall:.2f} s wall",
        "",
        "| cycles | n | min | median | p95 | max | max at 168 MHz, 1 IPC | within goal |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    print(f"{n} cycles, plugin run {wall:.2f} s; {trace_ok or 'no trace check'}")
    for name, sel in rows:
        if not sel.any():
            continue
        mn, med, p95, mx = stats(counts[sel])
        ok = "yes" if mx <= GOAL_INSNS else "no"
        lines.append(
            f"| {name} | {int(sel.sum())} | {mn:,} | {med:,} | {p95:,} | {mx:,} | "
            f"{mx / F_CPU_HZ * 1e3:.3f} ms | {ok} |"
        )
        print(
            f"  {name:48s} n={int(sel.sum()):4d} min {mn:7d} median {med:7d} "
            f"p95 {p95:7d} max {mx:7d}"
        )
    if per_fn:
        tot = sum(per_fn.values())
        k = args.trace_cycles - 1
        lines += [
            "",
            f"Where cycle {k} spends them (exec trace, functions over 1 %):",
            "",
            "| function | instructions | share |",
            "|---|---:|---:|",
        ]
        for fn, c in sorted(per_fn.items(), key=lambda kv: -kv[1]):
            if c >= 0.01 * tot:
                lines.append(f"| {fn} | {c:,} | {100.0 * c / tot:.1f} % |")
    lines += [
        "",
        f"Cycle 0 (primes the odometry): {counts[0]:,}; "
        "cycle 1 (builds the map from the first scan, "
        f"the paper's FIRST_SCAN source): {counts[1]:,}.",
        "",
        "An instruction count is not a clock count: on the STM32F407 flash wait states",
        "(5 at 168 MHz, hidden in part by the ART accelerator), multi-cycle loads, divides",
        "(2-12 clocks) and VDIV/VSQRT (14 clocks) make the real CPI above 1; the cycle time on",
        "the chip comes later (DWT CYCCNT, which QEMU reads as 0).",
        "",
    ]
    if args.building_elf is not None:
        lines += map_size_rows(args)
    if not args.no_search:
        print("searching runs (given map, lost on purpose):")
        srows, worst = searching_rows(args)
        budget = (
            "the default `reloc.budget_ops`"
            if args.budget is None
            else f"`reloc.budget_ops` {args.budget}"
        )
        lines += [
            "## While searching (issue 13)",
            "",
            "Runs from `make reloc-eval`'s trials, localized on the image with the stated survey "
            f"as the given map and {budget}: an unknown start (`loc.start_unknown`, the search "
            "from cycle 0) or a kidnap at 12 s. A cycle counts as searching when its diagnostics "
            "carry LOST; the rest after cycle 1 as tracking (after the search, with the given map: "
            "`tools/qemu/compare_tracking.py` compares such cycles with an older image). Goal: <= "
            f"{GOAL_SEARCH_INSNS:,} instructions in any cycle while searching (8.9 % of the "
            "100 ms cycle at 168 MHz, 1 IPC).",
            "",
            "| run | cycles | n | min | median | p95 | max | max at 168 MHz, 1 IPC | within goal |",
            "|---|---|---:|---:|---:|---:|---:|---:|---|",
            *srows,
            "",
            f"Largest searching cycle: {worst:,} instructions.",
            "",
        ]
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
