"""What the Cortex-M3 bench scripts of tools/fixed share: their command line, a symbol's address in
an image, running a bench image (its inputs compiled in: no semihosting arguments) on
qemu-system-arm -M lm3s6965evb with a QEMU plugin between the image's markers, and percentiles.
Plain Python (no third-party package)."""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import TypeVar

N = TypeVar("N", int, float)
MARK_BEGIN, MARK_END = "lloc_qemu_mark_begin", "lloc_qemu_mark_end"


def bench_parser(doc: str | None, cmd: str) -> argparse.ArgumentParser:
    """The options every bench script takes: --elf (the image), --plugin (the QEMU plugin), --nm,
    --out (the Markdown written) and --cmd (the command named in it, by default `cmd`). A script
    adds its own before parse_args()."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0] if doc else None)
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--plugin", type=Path, required=True)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cmd", default=cmd)
    return ap


def addr(nm: str, elf: Path, sym: str) -> str:
    """The symbol's address as "0x..." (exits with a message when the image lacks it)."""
    out = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        f = line.split()
        if len(f) == 3 and f[2] == sym:
            return "0x" + f[0]
    sys.exit(f"error: {sym} not in {elf}")


def run_bench(
    elf: Path, plugin_arg: str, timeout_s: float = 600.0
) -> subprocess.CompletedProcess[str]:
    """Run a bench image with `-plugin plugin_arg` (the plugin's path and its options)."""
    cmd = ["qemu-system-arm", "-M", "lm3s6965evb", "-nographic", "-monitor", "none", "-serial",
           "none", "-semihosting-config", "enable=on,target=native", "-kernel", str(elf),
           "-plugin", plugin_arg]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)


def pct(v: list[N], p: float) -> N:
    """The p-quantile of v by rank (nearest rank of p (n - 1))."""
    s = sorted(v)
    return s[min(len(s) - 1, int(round(p * (len(s) - 1))))]


def run_marked(a: argparse.Namespace, options: str, timeout_s: float, exits: str) -> str:
    """Run the image a.elf with the plugin a.plugin between its markers (begin=, end=, out= and the
    plugin's own `options`, "" for none) and return what the plugin wrote. Exits with a message
    when the image does not exit 0; `exits` says what its exit codes mean."""
    begin = addr(a.nm, a.elf, MARK_BEGIN)
    end = addr(a.nm, a.elf, MARK_END)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "plugin.txt"
        arg = f"{a.plugin},begin={begin},end={end},out={out}" + (f",{options}" if options else "")
        res = run_bench(a.elf, arg, timeout_s)
        if res.returncode != 0:
            why = f" ({exits})" if exits else ""
            sys.exit(f"error: the image exited with {res.returncode}{why}: {res.stderr.strip()}")
        return out.read_text()


def marker_counts(a: argparse.Namespace, exits: str, timeout_s: float = 600.0) -> list[int]:
    """The instructions of every marker pair in execution order (tools/qemu/insn_count.c writes a
    line per pair, then "total N", which is left out)."""
    text = run_marked(a, "", timeout_s, exits)
    return [int(line) for line in text.splitlines() if line.strip().isdigit()]
