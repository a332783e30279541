"""`lineloc import --format carmen` (issue 14, readers) on the shared MIT CSAIL log
(../shared/data/mit_csail, see its SOURCE.txt): every FLASER record read, the odometry poses turned
into wheel travel that the core turns back into the same poses, bad lines reported with their
line numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.core import load_core
from lineloc.logs.carmen import odometry_poses, read_carmen
from lineloc.pipeline import run_localizer

CLF = Path(__file__).resolve().parents[3] / "shared" / "data" / "mit_csail" / "mit-csail.clf"

pytestmark = pytest.mark.skipif(not CLF.is_file(), reason=f"the shared CSAIL log is not at {CLF}")


def test_every_scan_is_read_and_the_odometry_comes_back() -> None:
    log, problems = read_carmen(CLF)
    assert problems == []
    assert len(log.ticks.t_us) == 1988 and log.scans.n_beams == 361
    assert log.ticks.t_us[-1] * 1e-6 == pytest.approx(424.0, abs=0.5)  # SOURCE.txt: ~424 s
    assert np.all(log.scans.status[log.scans.range_mm >= 65535] != 0)
    od = odometry_poses(log)
    path_m = float(np.sum(np.hypot(np.diff(od.x_m), np.diff(od.y_m))))
    assert path_m == pytest.approx(374.0, abs=5.0)  # SOURCE.txt: odometry path ~374 m
    # the core's odometry-only estimate from the ticks follows the log's own odometry poses
    res = run_localizer(log, "odom", log.meta["localizer"]["params"], core=load_core(double=True),
                        keep_diagnostics=False)
    assert res.counters["odom_rejected"] == 0
    dth = np.angle(np.exp(1j * (res.estimate.theta_rad - od.theta_rad)))
    assert np.max(np.abs(dth)) < 5e-4  # 0.1 mm ticks on a 0.5 m track: 2e-4 rad per tick
    err = np.hypot(res.estimate.x_m - od.x_m, res.estimate.y_m - od.y_m)
    assert err.max() < 0.5 and err.max() < 2e-3 * path_m  # measured: 0.36 m over 374 m


def test_bad_lines_are_reported_and_skipped(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    lines = CLF.read_text().splitlines()
    first = next(k for k, s in enumerate(lines) if s.startswith("FLASER"))
    bad = list(lines[: first + 20])
    bad[first + 3] = "FLASER 361 1.0 2.0"  # truncated
    bad[first + 5] = bad[first + 5].replace("FLASER 361 ", "FLASER 361 x ", 1)  # not a number
    bad.insert(first + 7, "ODOM 1 2 3")
    path = tmp_path / "bad.clf"
    path.write_text("\n".join(bad) + "\n")
    log, problems = read_carmen(path)
    assert len(log.ticks.t_us) == 18
    assert any(f"line {first + 4}: not a FLASER record" in p for p in problems)
    assert any(f"line {first + 6}: not a FLASER record" in p for p in problems)
    assert any("1 ODOM line(s) not read" in p for p in problems)
    out = tmp_path / "x.mcap"
    assert main(["import", str(path), "--format", "carmen", "--out", str(out)]) == 0
    assert f"line {first + 4}" in capsys.readouterr().err
    (tmp_path / "empty.clf").write_text("# nothing\nODOM 1 2 3\n")
    assert main(["import", str(tmp_path / "empty.clf"), "--format", "carmen",
                 "--out", str(out)]) == 1
    assert "no usable FLASER record" in capsys.readouterr().err


def test_reference_poses_make_a_sparse_truth(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """The 406 GMapping poses (SOURCE.txt): the log starts at the first referenced scan (61), from
    its pose, and the replay compares at the reference poses only."""
    ref = CLF.with_name("mit-csail.gmapping_corrected_poses.txt")
    out = tmp_path / "csail.mcap"
    assert main(["import", str(CLF), "--format", "carmen", "--reference", str(ref),
                 "--out", str(out)]) == 0
    assert "1927 cycles" in capsys.readouterr().out  # 1988 - 61
    assert main(["replay", str(out), "--mode", "odom"]) == 0
    text = capsys.readouterr().out
    assert "at its 406 reference poses" in text
    # odometry alone, 411 s through the building: metres off (the filter's job to do better)
    rmse_cm = float(text.split("position RMSE ")[1].split(" cm")[0])
    assert 100.0 < rmse_cm < 5000.0
    bad = tmp_path / "ref.txt"
    bad.write_text("61 1 2 3 4 0.1 0.2 0.3\n62 x\n99999 1 2 3 4 5 6 7\n")
    assert main(["import", str(CLF), "--format", "carmen", "--reference", str(bad),
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "ref.txt: line 2" in err and "ref.txt: line 3" in err
