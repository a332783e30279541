"""`lineloc import --format lego` (issue 14, readers) on the shared LEGO arena log
(../shared/data/lego_arena_brenner, see its SOURCE.txt): every record read, the scanner geometry
right (the first scan at the course's start pose lies on the arena's walls), bad lines reported
with their line numbers and no traceback."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.logs.lego import START_POSE, read_lego
from lineloc.logs.mcap_io import read_mcap

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "lego_arena_brenner"
MOTORS = DATA / "robot4_motors.txt"

pytestmark = pytest.mark.skipif(not MOTORS.is_file(),
                                reason=f"the shared LEGO arena log is not at {DATA}")


def test_every_record_is_read() -> None:
    log, problems = read_lego(MOTORS)
    assert problems == []
    assert len(log.ticks.t_us) == len(log.scans.t_us) == len(log.truth or []) == 278
    assert log.scans.n_beams == 660
    assert np.all(np.diff(log.ticks.t_us) > 0)
    assert log.map_segments is not None and log.map_segments.shape == (4, 4)
    t = log.truth
    assert t is not None and 0.0 < t.x_m.min() and t.x_m.max() < 2.0 and 0.0 < t.y_m.min()
    assert (t.x_m[0], t.y_m[0]) == pytest.approx((1.850, 1.897))  # the course's start
    # the tracked robot drove about 9.35 m (SOURCE.txt): the reference path's length
    assert float(np.sum(np.hypot(np.diff(t.x_m), np.diff(t.y_m)))) == pytest.approx(9.35, abs=0.3)


def test_the_first_scan_lies_on_the_walls() -> None:
    """Beam angles, the 4 deg mount and 30 mm offset, and the start pose, checked together: the
    points of the first scan (robot standing at the start) lie along the walls. Within 10 cm: the
    scans put the walls several cm from where the start pose and the 2 m arena say (the
    reference's origin or the walls' inner faces are not where the course's figures put them;
    docs/logs.md)."""
    log, _ = read_lego(MOTORS)
    sc = log.scans
    ok = sc.range_mm[0] > 0
    r = 0.001 * sc.range_mm[0][ok]
    a = sc.start_angle_rad + sc.increment_rad * np.flatnonzero(ok) - 0.0698
    px, py = 0.030 + r * np.cos(a), r * np.sin(a)
    x0, y0, th = START_POSE
    wx = x0 + math.cos(th) * px - math.sin(th) * py
    wy = y0 + math.sin(th) * px + math.cos(th) * py
    d = np.minimum.reduce([np.abs(wx), np.abs(wx - 2.0), np.abs(wy), np.abs(wy - 2.0)])
    assert np.median(d) < 0.10
    assert np.mean(d < 0.15) > 0.6  # the rest: the arena's cylinders


def test_cli_import_writes_a_log_the_replay_takes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "lego.mcap"
    assert main(["import", str(MOTORS), "--format", "lego", "--out", str(out)]) == 0
    assert "278 cycles" in capsys.readouterr().out
    log = read_mcap(out)
    assert log.meta["localizer"]["params"]["odom.track_m"] == pytest.approx(0.150)
    assert main(["replay", str(out), "--mode", "odom"]) == 0
    assert "vs truth: position RMSE" in capsys.readouterr().out


def test_bad_lines_are_reported_and_skipped(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("robot4_motors.txt", "robot4_scan.txt", "robot4_reference.txt"):
        text = (DATA / name).read_text().splitlines()
        if name == "robot4_scan.txt":
            text[5] = "S 1167 660 12 x 13"  # garbled
            text = text[:-3]  # truncated
        (tmp_path / name).write_text("\n".join(text) + "\n")
    log, problems = read_lego(tmp_path / "robot4_scan.txt")
    assert len(log.ticks.t_us) == 274  # record 6 and the last 3 dropped, the rest aligned
    assert any("robot4_scan.txt: line 6" in p for p in problems)
    assert sum("missing in another file" in p for p in problems) == 2 * 4  # motors, reference
    full, _ = read_lego(MOTORS)
    assert full.scans.t_us[6] == log.scans.t_us[5]  # record 7 is still record 7
    assert full.ticks.left[6] == log.ticks.left[5]
    out = tmp_path / "x.mcap"
    assert main(["import", str(tmp_path / "robot4"), "--format", "lego", "--out", str(out)]) == 0
    assert "line 6" in capsys.readouterr().err
    (tmp_path / "robot4_scan.txt").write_text("garbage\n")
    assert main(["import", str(tmp_path / "robot4"), "--format", "lego", "--out", str(out)]) == 1
    assert "no usable record" in capsys.readouterr().err
    assert main(["import", str(tmp_path / "none_motors.txt"), "--format", "lego",
                 "--out", str(out)]) == 1
    assert "none_motors.txt" in capsys.readouterr().err
