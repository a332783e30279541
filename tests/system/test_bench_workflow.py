"""The bench workflow of docs/tuning.md end to end on firmware logs: `lineloc sim --firmware`
records a log through the real SIL firmware, `lineloc replay` reproduces its estimates exactly,
`lineloc plot` draws it, `lineloc tune` finds a configuration, and `lineloc config load` puts that
configuration onto a running firmware, which then reports the tuned value back.

The independent checks: the replay's "identical" is the firmware's own numbers against the
shared library's; the value read back comes from the firmware over the hostlink.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import time
from pathlib import Path

import pytest

from lineloc.cli.main import main
from lineloc.config_file import read_config
from lineloc.sim.plant import firmware_path

FW = firmware_path()
pytestmark = pytest.mark.skipif(
    not os.access(FW, os.X_OK), reason=f"lineloc-fw not built at {FW} (make fw-posix; LINELOC_FW)"
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_sim_replay_plot_tune_and_load_onto_the_firmware(tmp_path: Path) -> None:
    log = tmp_path / "sil.mcap"
    rc, out, _ = _run(["sim", str(log), "--firmware", str(FW), "--duration", "8", "--seed", "3"])
    assert rc == 0 and log.is_file(), out

    rc, out, err = _run(["replay", str(log), "--out", str(tmp_path / "rp.mcap")])
    assert rc == 0, err
    assert "vs the recorded estimate: identical" in out + err

    rc, out, err = _run(["plot", str(log), "--out", str(tmp_path / "plots")])
    assert rc == 0, err
    pngs = sorted((tmp_path / "plots").glob("*.png"))
    assert len(pngs) >= 3 and all(p.read_bytes()[:8] == PNG_MAGIC for p in pngs)

    best = tmp_path / "best.toml"
    rc, out, err = _run(
        [
            "tune",
            str(log),
            "--param",
            "lines.dist_thresh_m=0.03:0.07",
            "--grid",
            "3",
            "--jobs",
            "1",
            "--out",
            str(best),
        ]
    )
    assert rc == 0, err
    tuned = read_config(best)
    # the best candidate, or the baseline (the default 0.05, not written) when none beats it
    value = tuned.get("lines.dist_thresh_m", 0.05)
    assert value in (0.03, 0.05, 0.07)

    hl = tmp_path / "hl.pty"
    p = subprocess.Popen(
        [str(FW), "--hostlink-pty", str(hl), "--flash", str(tmp_path / "flash.bin")],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        end = time.monotonic() + 10.0
        while not hl.exists():
            assert p.poll() is None and time.monotonic() < end, "lineloc-fw did not come up"
            time.sleep(0.01)
        rc, out, err = _run(["config", "load", str(best), "--port", str(hl)])
        assert rc == 0, out + err
        rc, out, err = _run(["config", "get", "lines.dist_thresh_m", "--port", str(hl)])
        assert rc == 0, err
        assert f"{value:g}" in out, out
    finally:
        p.terminate()
        p.communicate(timeout=10)
