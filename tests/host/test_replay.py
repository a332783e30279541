"""Replay of a recorded log through the shared library reproduces the recording run."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.logs.mcap_io import read_mcap, write_mcap
from lineloc.pipeline import cycle_schedule, run_localizer, start_pose
from lineloc.sim import SimConfig, simulate

DURATION_S = 20.0


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    log = simulate("paper_room", SimConfig(seed=7, duration_s=DURATION_S))
    res = run_localizer(log, "lrf_camera", {"ekf.gate_prob": 0.995})
    meta = dict(log.meta)
    meta["localizer"] = {"mode": res.mode, "params": res.params, "pose0": list(start_pose(log))}
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    write_mcap(path, replace(log, meta=meta, estimate=res.estimate, diagnostics=res.diagnostics))
    return path, res


def _same(a: object, b: object) -> None:
    for f in ("t_us", "x_m", "y_m", "theta_rad", "cov"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_replay_gives_the_recorded_estimates(recorded: tuple[Path, object]) -> None:
    path, res = recorded
    log = read_mcap(path)
    assert log.estimate is not None
    _same(log.estimate, res.estimate)  # type: ignore[attr-defined]
    lr = log.meta["localizer"]
    again = run_localizer(
        log, lr["mode"], {k: v for k, v in lr["params"].items() if k != "loc.mode"}
    )
    _same(again.estimate, log.estimate)
    assert again.diagnostics == log.diagnostics


def test_cli_replay_writes_identical_estimates(
    recorded: tuple[Path, object], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = recorded
    out = tmp_path / "again.mcap"
    assert main(["replay", str(path), "--out", str(out), "--csv", str(tmp_path / "csv")]) == 0
    text = capsys.readouterr().out
    assert "vs the recorded estimate: identical" in text
    a, b = read_mcap(path), read_mcap(out)
    assert a.estimate is not None and b.estimate is not None
    _same(a.estimate, b.estimate)
    assert (tmp_path / "csv" / "estimate.csv").is_file()


def test_cli_replay_override_changes_the_result(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = recorded
    assert main(["replay", str(path), "--mode", "odom"]) == 0
    text = capsys.readouterr().out
    assert "identical" not in text and "max position difference" in text


def test_cli_replay_through_the_fixed_point_core(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str]
) -> None:
    """--fixed replays through lloc_loc_fx_step: another computation (not identical), within a
    micrometre-scale difference of the float core that recorded the log (docs/results/fixed-loc.md
    has the double build's 0.0019 mm worst)."""
    path, _ = recorded
    assert main(["replay", str(path), "--fixed"]) == 0
    text = capsys.readouterr().out
    assert "core fixed point" in text and "identical" not in text
    diff_mm = float(text.split("max position difference ")[1].split(" mm")[0])
    assert 0.0 < diff_mm < 0.05


@pytest.mark.parametrize(
    "argv, msg, status",
    [
        (["--set", "ekf.no_such=1"], "no_such", 2),  # a bad command line (docs/cli.md)
        (["--set", "ekf.heading_var_rad2=-1"], "heading_var", 1),  # a value the core refuses
        (["--set", "garbage"], "NAME=VALUE", 2),
        (["--set", "loc.mode=1"], "--mode", 2),
    ],
)
def test_cli_replay_rejects_bad_overrides(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str], argv: list[str], msg: str,
    status: int,
) -> None:
    path, _ = recorded
    assert main(["replay", str(path), *argv]) == status
    assert msg in capsys.readouterr().err


def test_cli_replay_app_settings_are_refused(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str]
) -> None:
    """--set app.x0_m was accepted and had no effect (issue 14): it is an error now."""
    path, _ = recorded
    assert main(["replay", str(path), "--set", "app.x0_m=5"]) == 2  # nothing reads it: usage
    err = capsys.readouterr().err
    assert "app.x0_m" in err and "--pose0" in err


def test_cli_replay_pose0_moves_the_start(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path, res = recorded
    out = tmp_path / "moved.mcap"
    # 0.15 m off with an honest 0.15 m sigma, against the log's surveyed map: the estimate starts
    # there and the scans pull it back (a first-scan map would be placed at the wrong pose)
    assert main(["replay", str(path), "--given-map", "--pose0", "1.35,0.7,0,0.15,0.05",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "start pose: 1.35 m, 0.7 m, 0 rad (--pose0)" in text
    est = read_mcap(out).estimate
    assert est is not None
    truth = read_mcap(path).truth
    assert truth is not None
    assert abs(est.x_m[0] - truth.x_m[0]) > 0.05  # the first cycle is off, where it was told
    assert np.hypot(est.x_m[-1] - truth.x_m[-1], est.y_m[-1] - truth.y_m[-1]) < 0.05
    for bad in ("1,2", "1,2,x", "1,2,3,0,0.1", "1,2,nan"):
        assert main(["replay", str(path), "--pose0", bad]) == 2
        assert "--pose0" in capsys.readouterr().err


def test_cli_replay_map_file(
    recorded: tuple[Path, object], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--map FILE localizes against that file; a broken one is refused with its line number."""
    from lineloc.mapfile import write_map
    from lineloc.sim.sil import stated_map_rows

    path, _ = recorded
    log = read_mcap(path)
    rows = stated_map_rows(log)
    good = write_map(tmp_path / "room.map", rows, "the survey")
    assert main(["replay", str(path), "--map", str(good)]) == 0
    text = capsys.readouterr().out
    assert f"given map: {len(rows)} lines from {good}" in text
    rmse = float(text.split("position RMSE ")[1].split(" cm")[0])
    # the same walls through the log's own map: the same run
    assert main(["replay", str(path), "--given-map"]) == 0
    same = capsys.readouterr().out
    assert rmse == float(same.split("position RMSE ")[1].split(" cm")[0])
    assert rmse < 5.0  # and it tracked
    bad = tmp_path / "bad.map"
    bad.write_text(good.read_text().replace("line ", "line x ", 1))
    assert main(["replay", str(path), "--map", str(bad)]) == 1
    assert "bad.map: line" in capsys.readouterr().err
    assert main(["replay", str(path), "--map", str(good), "--given-map"]) == 2
    assert "not both" in capsys.readouterr().err


def test_replay_warns_in_plain_words() -> None:
    from lineloc.cli.replay import data_warnings as warnings

    assert warnings({"cycles": 700, "odom_rejected": 51}, 700, 10)[0].startswith(
        "warning: 51 odometry steps")
    assert "odom.counter_bits" in warnings({"cycles": 700, "odom_rejected": 51}, 700, 0)[0]
    w = warnings({"cycles": 700, "odom_rejected": 0}, 700, 600)
    assert len(w) == 1 and "--pose0" in w[0] and "LRF mount" in w[0]
    assert warnings({"cycles": 700, "odom_rejected": 0}, 700, 100) == []
    w = warnings({"cycles": 700, "scans_off_grid": 7, "view_clipped": 3}, 700, 0)
    assert "7 scans" in w[0] and "off the map's spatial index" in w[0]
    assert "3 map lines in view were left out" in w[1] and "--cell" in w[1]


def test_cli_replay_says_when_the_pose_is_off_the_maps_index(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A building map with its index, the start pose 100 m away from it: no line is in view, and
    the replay says why instead of only counting unmatched scans."""
    from lineloc.mapfile import IndexConfig, build_index, write_map
    from lineloc.sim.sil import stated_rows
    from lineloc.sim.worlds import tile_walls

    log = simulate("paper_room", SimConfig(seed=5, duration_s=5.0))
    path = tmp_path / "run.mcap"
    write_mcap(path, log)
    rows = stated_rows(log, tile_walls(log.map_segments, 3, 2, 0.3))
    m = write_map(tmp_path / "b.map", rows, "", build_index(rows, IndexConfig(cell_m=2.0, rays=90)))
    assert main(["replay", str(path), "--map", str(m), "--pose0", "100,100,0"]) == 0
    out = capsys.readouterr().out
    assert "spatial index" in out and "off the map's spatial index" in out


def test_cli_replay_warns_on_a_wrong_counter_width(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 16-bit counter replayed with the 32-bit default: the rejected jumps are named."""
    log = simulate("paper_room", SimConfig(seed=3, duration_s=30.0, counter_bits=16))
    path = tmp_path / "c16.mcap"
    write_mcap(path, log)
    assert main(["replay", str(path)]) == 0
    assert "check odom.counter_bits" in capsys.readouterr().out


def test_cli_replay_rejects_a_missing_or_broken_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(tmp_path / "none.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\ngarbage" * 10)
    assert main(["replay", str(bad)]) == 1
    assert "bad.mcap" in capsys.readouterr().err


def test_schedule_takes_the_newest_arrival_per_cycle() -> None:
    from lineloc.logs.model import Headings, RunLog, Scans, Ticks

    t = np.array([100, 200, 300, 400], dtype=np.int64)
    arrive = np.array([50, 150, 160, 390, 400, 401], dtype=np.int64)
    n = arrive.size
    log = RunLog(
        meta={},
        ticks=Ticks(t, np.zeros(4, np.uint32), np.zeros(4, np.uint32)),
        scans=Scans(
            arrive - 10,
            arrive,
            -np.pi / 2,
            np.pi / 360,
            np.zeros((n, 361), np.uint16),
            np.zeros((n, 361), np.uint8),
        ),
        headings=Headings(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0)),
    )
    s = cycle_schedule(log)
    assert s.scan_idx.tolist() == [0, 2, -1, 4]
    assert s.scans_superseded == 2  # 150 lost to 160, 390 to 400; 401 came after the last cycle
    assert s.heading_idx.tolist() == [-1, -1, -1, -1]
