"""Executed Cortex-M3 instructions per localizer cycle: the fixed-point core against the float core
compiled soft-float, on the same run (issue 16's goal: at least 3x fewer, median and max).

    make fixed-m3-cycle-bench BUILD=build      (builds both images and the plugin, then runs this)

Both QEMU images (-M lm3s6965evb, a Cortex-M3 without FPU) are built like the STM32F103 image:
the F103's capacities (firmware/ports/stm32f1/f1_caps.h) and -Os. The float one runs lloc_loc_step
(tests/target/qemu_core_main.c), the fixed one lloc_loc_fx_step (qemu_fixed_main.c), on one
simulated demo run (paper_room, seed 1, 70 s, LRF + camera, the map from the first scan,
the default configuration, de-skew on, on both). The counting plugin
(tools/qemu/insn_count.c) counts the instructions between the markers around each step and, with
its ranges file, which source file they were executed in (self time, from the ELF's symbols and
their DWARF file names; the soft-float and libm routines have none of the project's files).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "target"))
sys.path.insert(0, str(ROOT / "tools" / "fixed"))

import qemu_io  # noqa: E402
from m3_cpi import block_cycles, disassemble, parse_profile  # noqa: E402
from m3_profile import by_function, symbols  # noqa: E402

from lineloc.sim import SimConfig, simulate  # noqa: E402

GOAL_RATIO = 3.0
TOP_FUNCTIONS = 30
F_CPU_HZ = 72e6
CYCLE_S = 0.1
GOAL_CPU = 0.10
SEED, DURATION_S = 1, 70.0
# source file -> part of the cycle
GROUPS = (
    ("extraction", ("lines.c", "lines_fx.c", "lines_flow_priv.h", "bits_priv.h")),
    ("matching", ("match.c", "match_fx.c", "map.c", "map_fx.c", "map_fx_build.c")),
    ("EKF", ("ekf.c", "ekf_slots.c", "ekf_fx.c", "ekf_fx_mat.c", "ekf_fx_update.c",
             "ekf_fx_priv.h")),
    ("integrity", ("integrity.c", "integrity_fx.c", "integ_sm_priv.h")),
    ("odometry", ("odom.c", "odom_fx.c")),
    ("localizer", ("localizer.c", "localizer_fx.c", "localizer_common.c", "localizer_priv.h")),
    ("arithmetic (fixed.c/.h, types.c: own sin/cos)", ("fixed.c", "fixed.h", "types.c", "types.h")),
    ("the image's markers around the step", ("qemu_core_main.c", "qemu_fixed_main.c")),
    ("C library (memset, memcpy)", ()),
    ("64-bit integer division (libgcc)", ()),
    ("soft float and libm", ()),
    ("other", ()),
)
SOFT_FLOAT_SRC = ("ieee754-sf.S", "ieee754-df.S", "math.h", "libm")
CLIB = ("memset", "memcpy", "memmove", "__aeabi_mem")
IDIV = (
    "__aeabi_ldivmod",
    "__aeabi_uldivmod",
    "__udivmoddi4",
    "__divdi3",
    "__udivdi3",
    "__moddi3",
    "__umoddi3",
    "__aeabi_idiv",
    "__aeabi_uidiv",
    "__divsi3",
    "__udivsi3",
    "__aeabi_llsl",
    "__aeabi_llsr",
    "__aeabi_lasr",
    "__aeabi_lmul",
    "__muldi3",
    "__ashldi3",
    "__lshrdi3",
    "__ashrdi3",
    "__clzdi2",
    "__clzsi2",
    "__ctzdi2",
)


def _group_of(sym: str, src: str | None) -> int:
    """The part of a function: its source file's group; the C library, libgcc's integer helpers
    and the soft-float/libm routines by name or file; anything else (a project file not listed)
    is "other", never counted as floating point."""
    base = Path(src).name if src else ""
    names = [g for g, _ in GROUPS]
    for i, (_, files) in enumerate(GROUPS):
        if base in files:
            return i
    if sym.startswith(CLIB) or base in ("string.h", "memcpy-armv7m.S", "memset.c"):
        return names.index("C library (memset, memcpy)")
    if sym in IDIV:
        return names.index("64-bit integer division (libgcc)")
    if (
        base in SOFT_FLOAT_SRC
        or base.startswith(("ef_", "e_", "sf_", "s_", "wf_", "w_"))
        or sym.startswith(
            ("__aeabi_f", "__aeabi_d", "__aeabi_i2", "__aeabi_ui2", "__aeabi_l2", "__aeabi_ul2")
        )
        or "sf" in sym
        or "df" in sym
    ):
        return names.index("soft float and libm")
    return names.index("other")


def ranges(nm: str, elf: Path, out: Path) -> None:
    """The ranges file of every function in the image (nm -l -S: address, size, DWARF file)."""
    res = subprocess.run(
        [nm, "-l", "-S", "--defined-only", str(elf)], capture_output=True, text=True, check=True
    )
    rows = []
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) < 4 or parts[2] not in ("T", "t", "W", "w"):
            continue
        addr, size, name = int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]
        src = parts[4].rsplit(":", 1)[0] if len(parts) > 4 else None
        if size > 0:
            rows.append((addr, addr + size, _group_of(name, src)))
    rows.sort()
    merged: list[tuple[int, int, int]] = []
    for s, e, g in rows:  # aliases share an address: keep the first
        if merged and s < merged[-1][1]:
            continue
        merged.append((s, e, g))
    out.write_text("".join(f"{s:x} {e:x} {g}\n" for s, e, g in merged))


def _markers(nm: str, elf: Path) -> dict[str, int]:
    """The addresses of the image's begin/end markers around each step."""
    sym = {}
    res = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True)
    for line in res.stdout.splitlines():
        p = line.split()
        if len(p) == 3 and p[2] in ("lloc_qemu_mark_begin", "lloc_qemu_mark_end"):
            sym[p[2]] = int(p[0], 16) & ~1
    return sym


def count(
    elf: Path, inp: Path, plugin: Path, nm: str, tmp: Path
) -> tuple[np.ndarray, dict[int, int]]:
    sym = _markers(nm, elf)
    rng = tmp / f"{elf.stem}.ranges"
    ranges(nm, elf, rng)
    counts = tmp / f"{elf.stem}.counts"
    out = tmp / f"{elf.stem}.out"
    plug = (
        f"{plugin},begin={sym['lloc_qemu_mark_begin']:#x},end={sym['lloc_qemu_mark_end']:#x},"
        f"ranges={rng},out={counts}"
    )
    r = qemu_io.run_image(elf, "lm3s6965evb", inp, out, 1200.0, plugin=plug)
    if r.returncode != 0:
        sys.exit(f"error: {elf.name} exited with {r.returncode}: {r.stderr.strip()}")
    per, buckets = [], defaultdict(int)
    for line in counts.read_text().splitlines():
        p = line.split()
        if len(p) == 1:
            per.append(int(p[0]))
        elif p[0] == "bucket":
            buckets[int(p[1])] += int(p[2])
    return np.asarray(per, dtype=np.int64), dict(buckets)


def profile(elf: Path, inp: Path, plugin: Path, nm: str, objdump: str, tmp: Path) -> tuple[
        int, int, int, int, dict[str, tuple[int, int]]]:
    """The timing model (tools/fixed/m3_cpi.py) over every second step (the odd marker pairs,
    so the priming step 0 is left out): (instructions, low, high, flash) cycles, and each
    function's own instructions and calls over those steps."""
    sym = _markers(nm, elf)
    prof = tmp / f"{elf.stem}.prof"
    plug = (
        f"{plugin},begin={sym['lloc_qemu_mark_begin']:#x},end={sym['lloc_qemu_mark_end']:#x},"
        f"out={prof},odd=1"
    )
    r = qemu_io.run_image(elf, "lm3s6965evb", inp, tmp / f"{elf.stem}.pout", 1200.0, plugin=plug)
    if r.returncode != 0:
        sys.exit(f"error: {elf.name} exited with {r.returncode}: {r.stderr.strip()}")
    rows = parse_profile(prof.read_text())
    c = block_cycles(disassemble(objdump, elf), rows)
    if c.unknown:
        sys.exit(f"error: {elf.name}: {c.unknown} executed instructions not in the disassembly")
    own, calls = by_function(symbols(nm, elf), [(va, n_ins, ex) for va, n_ins, ex, _t, _b in rows])
    return c.insns, c.low, c.high, c.flash, {k: (v, calls.get(k, 0)) for k, v in own.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fixed", type=Path, required=True, help="the fixed core as the C8 builds it")
    ap.add_argument("--fixed-cb", type=Path,
                    help="the fixed core as the STM32F103CB builds it (f1_caps.h's speed build)")
    ap.add_argument("--float", dest="flt", type=Path, required=True)
    ap.add_argument("--plugin", type=Path, required=True)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cmd", default="make fixed-m3-cycle-bench")
    ap.add_argument("--prof-plugin", type=Path, help="tools/qemu/insn_prof.c: the CPI model")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    a = ap.parse_args()
    log = simulate("paper_room", SimConfig(seed=SEED, duration_s=DURATION_S))
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        inp = tmp / "in.bin"
        n = qemu_io.write_input(inp, log, "lrf_camera")
        c_flt, b_flt = count(a.flt, inp, a.plugin, a.nm, tmp)
        c_fx, b_fx = count(a.fixed, inp, a.plugin, a.nm, tmp)
        c_cb = count(a.fixed_cb, inp, a.plugin, a.nm, tmp)[0] if a.fixed_cb else None
        cpi = {}
        if a.prof_plugin is not None:
            for core, elf in (("float", a.flt), ("fixed", a.fixed), ("cb", a.fixed_cb)):
                if elf is not None:
                    cpi[core] = profile(elf, inp, a.prof_plugin, a.nm, a.objdump, tmp)
    if len(c_flt) != n or len(c_fx) != n or (c_cb is not None and len(c_cb) != n):
        sys.exit(f"error: {len(c_flt)} / {len(c_fx)} counted cycles of {n}")
    busy = np.asarray([k for k in range(n) if k > 0])  # the first step only primes the encoders

    def stats(v: np.ndarray) -> tuple[int, int, int]:
        w = v[busy]
        return int(np.median(w)), int(np.percentile(w, 90)), int(w.max())

    sf, sx = stats(c_flt), stats(c_fx)
    sc = stats(c_cb) if c_cb is not None else None
    ratio_med, ratio_max = sf[0] / sx[0], sf[2] / sx[2]
    ok = ratio_med >= GOAL_RATIO and ratio_max >= GOAL_RATIO
    cb_name = "fixed point, the CB's speed build"
    budget = GOAL_CPU * F_CPU_HZ * CYCLE_S  # cycles of the 72 MHz core in 10 % of 100 ms
    lines = [
        "# The localizer cycle on the Cortex-M3: fixed point against soft float",
        "",
        f"Written by `{a.cmd}` (tools/fixed/m3_cycle_insns.py; docs/fixed-point.md). paper_room,",
        f"seed {SEED}, {DURATION_S:g} s ({n} cycles of 100 ms), LRF + camera, the map from the "
        "first",
        "scan, the default configuration (de-skew on) on both; both images for `-M lm3s6965evb`",
        "(Cortex-M3, no FPU) with",
        "the F103's capacities and `-Os`. Executed instructions per `lloc_loc_step` /",
        "`lloc_loc_fx_step` (QEMU plugin tools/qemu/insn_count.c; the first, priming step left "
        "out).",
        "",
        "| core | median | p90 | max |",
        "|---|---:|---:|---:|",
        f"| float, soft float (`lloc_loc_step`) | {sf[0]:,} | {sf[1]:,} | {sf[2]:,} |",
        f"| fixed point (`lloc_loc_fx_step`), the C8's size build | {sx[0]:,} | {sx[1]:,} |"
        f" {sx[2]:,} |",
    ]
    if sc is not None:
        lines.append(f"| {cb_name} (`LLOC_F1_FLASH_KIB 128`) | {sc[0]:,} | {sc[1]:,} | {sc[2]:,} |")
    lines += [
        "",
        f"Float / fixed: median {ratio_med:.2f}x, max {ratio_max:.2f}x (goal: at least "
        f"{GOAL_RATIO:g}x on both): **{'met' if ok else 'not met'}**"
        + (f"; the CB's build {sf[0] / sc[0]:.2f}x / {sf[2] / sc[2]:.2f}x." if sc else "."),
        "",
        "The size build is what the fixed core needs on the 64 KiB C8",
        "(`LLOC_CFG_FX_SPEED_INLINE 0`); the 128 KiB CB, the part `make firmware` builds the fixed",
        "core for, takes the speed build (f1_caps.h): the same integers, about 7 kB more flash.",
        "",
        "## CPU share at 72 MHz, 10 Hz",
        "",
        "QEMU counts instructions, not clock cycles: the M3 takes more than one cycle for loads,",
        "taken branches, multiplies (the 64-bit ones: 3 to 5) and divides (2 to 12), and the "
        "F103's",
        "flash adds wait states (2 at 72 MHz, hidden by its prefetch buffer in straight code). The",
        "CPU share is therefore stated for a range of cycles per instruction (CPI), not measured:",
        "",
        "| core | CPI 1.0 | CPI 1.5 | CPI 2.0 | goal |",
        "|---|---:|---:|---:|---|",
    ]
    share_rows = [("float, soft float (max cycle)", sf), ("fixed point, C8 (max cycle)", sx),
                  ("fixed point, C8 (median cycle)", (sx[0], 0, sx[0]))]
    if sc is not None:
        share_rows += [(f"{cb_name} (max cycle)", sc),
                       (f"{cb_name} (median cycle)", (sc[0], 0, sc[0]))]
    for name, s in share_rows:
        shares = [s[2] * cpi / (F_CPU_HZ * CYCLE_S) for cpi in (1.0, 1.5, 2.0)]
        lines.append(
            f"| {name} | " + " | ".join(f"{v:.1%}" for v in shares) + f" | < {GOAL_CPU:.0%} |"
        )
    lines += [
        "",
        f"10 % of a 100 ms cycle at 72 MHz is {budget:,.0f} clock cycles; the fixed core's worst "
        f"cycle fits it up to a CPI of {budget / sx[2]:.2f}, its median up to "
        f"{budget / sx[0]:.2f}"
        + (f" (the CB's build: {budget / sc[2]:.2f}, {budget / sc[0]:.2f})." if sc else "."),
        "",
    ]
    if cpi:
        lines += [
            "### The CPI by a timing model",
            "",
            "tools/fixed/m3_cpi.py prices every instruction the steps executed (the per-block",
            "profile of tools/qemu/insn_prof.c over every second step, with how often each block",
            "was left by a taken branch) with the Cortex-M3's instruction timings (ARM DDI 0337):",
            "*low* the best case of every range, *high* the worst, *F103 flash* high plus the 2",
            "wait states of the F103's flash at 72 MHz at each taken branch and literal load. A",
            "model, not a measurement on a board (the assumptions are in m3_cpi.py).",
            "",
            "| core | CPI low | CPI high | CPI F103 flash | CPU, max cycle (low / high / flash) "
            "| goal |",
            "|---|---:|---:|---:|---|---|",
        ]
        names = {"float": "float, soft float", "fixed": "fixed point, C8", "cb": cb_name}
        for core, s_ in (("float", sf), ("fixed", sx), ("cb", sc)):
            if core not in cpi or s_ is None:
                continue
            ins, lo, hi, fl, _ = cpi[core]
            r = [x / ins for x in (lo, hi, fl)]
            sh = " / ".join(f"{s_[2] * x / (F_CPU_HZ * CYCLE_S):.1%}" for x in r)
            name = names[core]
            lines.append(f"| {name} | {r[0]:.2f} | {r[1]:.2f} | {r[2]:.2f} | {sh} "
                         f"| < {GOAL_CPU:.0%} |")
        lines.append("")
    lines += [
        "## Where the instructions go (all cycles, self time by source file)",
        "",
        "| part | float, soft float | share | fixed point | share |",
        "|---|---:|---:|---:|---:|",
    ]
    tf, tx = sum(b_flt.values()), sum(b_fx.values())
    for i, (name, _) in enumerate(GROUPS):
        vf, vx = b_flt.get(i, 0), b_fx.get(i, 0)
        if vf == 0 and vx == 0:
            continue
        lines.append(f"| {name} | {vf / n:,.0f} | {vf / tf:.1%} | {vx / n:,.0f} | {vx / tx:.1%} |")
    lines += [f"| all (per cycle) | {tf / n:,.0f} | | {tx / n:,.0f} | |", ""]
    if "fixed" in cpi:
        # the fixed builds by function: the CB's (when profiled) beside the C8's, sorted by the
        # first column's
        cols = [c for c in ("cb", "fixed") if c in cpi]
        names_c = {"cb": "CB speed build", "fixed": "C8 size build"}
        funcs = {c: cpi[c][4] for c in cols}
        steps = max(n // 2, 1)  # the odd steps 1, 3, ... of the n
        totals = {c: sum(v for v, _ in funcs[c].values()) for c in cols}
        top = sorted(funcs[cols[0]].items(), key=lambda kv: -kv[1][0])[:TOP_FUNCTIONS]
        head = " | ".join(f"{names_c[c]}: own | share | calls" for c in cols)
        lines += [
            "## Where the instructions go, by function (the fixed builds)",
            "",
            "Own instructions per cycle (not a callee's; a function inlined into another counts",
            f"there), their share and the calls per cycle, over the {steps} odd cycles the timing",
            "model profiled (tools/qemu/insn_prof.c):",
            "",
            f"| function | {head} |",
            "|---|" + "---:|---:|---:|" * len(cols),
        ]
        for name, _ in top:
            cells = []
            for c in cols:
                v, k = funcs[c].get(name, (0, 0))
                cells.append(f"{v / steps:,.0f} | {v / totals[c]:.1%} | {k / steps:,.1f}")
            lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
        cells = []
        for c in cols:
            rest = totals[c] - sum(funcs[c].get(name, (0, 0))[0] for name, _ in top)
            cells.append(f"{rest / steps:,.0f} | {rest / totals[c]:.1%} | ")
        lines += ["| (the other functions) | " + " | ".join(cells) + " |"]
        lines += ["| all (per profiled cycle) | "
                  + " | ".join(f"{totals[c] / steps:,.0f} | | " for c in cols) + " |", ""]
    a.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
