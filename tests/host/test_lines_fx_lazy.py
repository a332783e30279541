"""The fixed extractor's put-off growth refits give the results of a refit after every inlier:
tools/fixed/lazy_check.sh builds the fingerprint program (tools/fixed/lines_fx_fingerprint.c)
both ways and compares every output on all 1988 CSAIL scans under 12 configurations and 4 motions,
3,000 random scans and 20,000 point sets (docs/fixed-point.md, "The growth's put-off refits").
tests/unit/test_lines_fx_lazy.c checks the decisions at the threshold and the replay."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from lineloc.datasets import default_data_dir

ROOT = Path(__file__).resolve().parents[2]
CLF = default_data_dir() / "mit_csail" / "mit-csail.clf"

pytestmark = [
    pytest.mark.skipif(
        not CLF.is_file(),
        reason=f"real-scan data not present: {CLF} (see ../shared/data/README.md)",
    ),
    pytest.mark.skipif(
        shutil.which(os.environ.get("CC", "gcc")) is None, reason="no C compiler (CC, default gcc)"
    ),
]


def test_put_off_refits_change_no_result(tmp_path: Path) -> None:
    r = subprocess.run(
        ["sh", "tools/fixed/lazy_check.sh", str(tmp_path), str(CLF)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    lazy = (tmp_path / "lazy.txt").read_text().split()
    every = (tmp_path / "every.txt").read_text().split()
    # the fingerprint covered the whole log: 1988 scans, some 210,000 segments
    assert lazy[lazy.index("scans") + 1] == "1988"
    assert int(lazy[lazy.index("segs") + 1]) > 100_000
    assert lazy == every
