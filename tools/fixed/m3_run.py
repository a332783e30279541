"""What the Cortex-M3 bench scripts of tools/fixed share: a symbol's address in an image, running a
bench image (its inputs compiled in: no semihosting arguments) on qemu-system-arm -M lm3s6965evb
with a QEMU plugin, and percentiles. Plain Python (no third-party package)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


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


def pct(v: list[int], p: float) -> int:
    """The p-quantile of v by rank (nearest rank of p (n - 1))."""
    s = sorted(v)
    return s[min(len(s) - 1, int(round(p * (len(s) - 1))))]
