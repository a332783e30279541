"""`lineloc map import|show` (issue 14, map files): a floor plan CSV into a map file the replay
and the firmware read, every bad row reported with its line number, and the map drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.logs.mcap_io import write_mcap
from lineloc.mapfile import read_map
from lineloc.sim import SimConfig, simulate
from lineloc.sim.worlds import get_world


def _plan_csv(path: Path, walls: np.ndarray, extra: str = "") -> Path:
    rows = ["x1_m,y1_m,x2_m,y2_m", "# the walls as the plan has them"]
    rows += [",".join(f"{v:.6f}" for v in w) for w in walls]
    path.write_text("\n".join(rows) + "\n" + extra)
    return path


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("map") / "run.mcap"
    write_mcap(path, simulate("paper_room", SimConfig(seed=2, duration_s=20.0)))
    return path


def test_import_writes_every_wall_and_reports_bad_rows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    walls = get_world("paper_room").plan
    plan = _plan_csv(tmp_path / "plan.csv", walls,
                     "1,1,1,1\n1,2,x,3\n1,2,3\n0,0,1,0,-0.01,0.2\n0,0,1,0,0.05,0.5\n")
    n = len(walls)
    out = tmp_path / "room.map"
    assert main(["map", "import", str(plan), "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert f"{n + 1} walls (4 rows skipped)" in cap.out
    for k, why in ((n + 3, "not a wall"), (n + 4, "not a number"), (n + 5, "want 4 or 6"),
                   (n + 6, "a negative sigma")):
        assert f"line {k}: {why}" in cap.err
    rows = read_map(out)
    assert rows.shape == (n + 1, 9)
    assert np.allclose(rows[:n, :4], walls, atol=1e-6)
    # the default survey accuracy (1 cm, 0.2 deg) and the row's own (5 cm, 0.5 deg): var(alpha)
    assert rows[0, 6] == pytest.approx(np.deg2rad(0.2) ** 2, rel=1e-3)
    assert rows[n, 6] == pytest.approx(np.deg2rad(0.5) ** 2, rel=1e-3)


def test_import_refuses_a_plan_without_walls(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("# nothing\n1,2,x,3\n")
    assert main(["map", "import", str(bad), "--out", str(tmp_path / "x.map")]) == 1
    assert "no usable wall" in capsys.readouterr().err
    assert not (tmp_path / "x.map").exists()
    missing = tmp_path / "none.csv"
    assert main(["map", "import", str(missing), "--out", str(tmp_path / "y.map")]) == 1
    assert "none.csv" in capsys.readouterr().err
    good = _plan_csv(tmp_path / "p.csv", get_world("paper_room").plan)
    assert main(["map", "import", str(good), "--out", str(tmp_path / "no" / "dir.map")]) == 1
    assert "no such directory" in capsys.readouterr().err


def test_an_imported_plan_localizes_the_robot(
    run_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The plan of the simulated room (the walls as built, 1 cm / 0.2 deg stated) through the
    replay: the estimate follows the simulator's truth."""
    plan = _plan_csv(tmp_path / "plan.csv", get_world("paper_room").plan)
    out = tmp_path / "room.map"
    assert main(["map", "import", str(plan), "--out", str(out)]) == 0
    assert main(["replay", str(run_log), "--map", str(out)]) == 0
    text = capsys.readouterr().out
    rmse_cm = float(text.split("position RMSE ")[1].split(" cm")[0])
    assert rmse_cm < 3.0


def test_show_draws_the_map_and_the_scans(
    run_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _plan_csv(tmp_path / "plan.csv", get_world("paper_room").plan)
    m = tmp_path / "room.map"
    assert main(["map", "import", str(plan), "--out", str(m)]) == 0
    png = tmp_path / "room.png"
    assert main(["map", "show", str(m), "--log", str(run_log), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    bad = tmp_path / "bad.map"
    bad.write_text("lineloc-map 1\nline 1 2 3\n")
    assert main(["map", "show", str(bad), "--out", str(tmp_path / "b.png")]) == 1
    assert "bad.map: line 2" in capsys.readouterr().err


def test_build_from_a_log_with_reference_poses(
    run_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The map built from the simulated run's scans at its true poses lies on the true walls
    (independent: the world's plan), and the robot localizes against it."""
    out = tmp_path / "built.map"
    assert main(["map", "build", str(run_log), "--out", str(out)]) == 0
    assert "lines from" in capsys.readouterr().out
    rows = read_map(out)
    assert len(rows) >= 4
    walls = get_world("paper_room").segments
    for r in rows:
        mid = 0.5 * (r[:2] + r[2:4])
        best = None
        for w in walls:
            a, b = w[:2], w[2:]
            u = (b - a) / np.hypot(*(b - a))
            n = np.array([-u[1], u[0]])
            d = abs(float((mid - a) @ n))
            ang = abs(np.angle(np.exp(2j * (np.arctan2(r[3] - r[1], r[2] - r[0])
                                          - np.arctan2(u[1], u[0]))))) / 2
            t = float((mid - a) @ u)
            if -0.05 <= t <= np.hypot(*(b - a)) + 0.05:
                cand = (d, ang)
                best = cand if best is None or cand < best else best
        assert best is not None and best[0] < 0.02 and best[1] < np.deg2rad(0.5), r
        assert r[6] > 0 and r[8] > 0  # each line carries its covariance
    assert main(["replay", str(run_log), "--map", str(out)]) == 0
    rmse_cm = float(capsys.readouterr().out.split("position RMSE ")[1].split(" cm")[0])
    assert rmse_cm < 2.0


def test_build_needs_reference_poses(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from dataclasses import replace

    log = simulate("paper_room", SimConfig(seed=2, duration_s=3.0))
    path = tmp_path / "notruth.mcap"
    write_mcap(path, replace(log, truth=None))
    assert main(["map", "build", str(path), "--out", str(tmp_path / "m.map")]) == 1
    assert "no reference poses" in capsys.readouterr().err
