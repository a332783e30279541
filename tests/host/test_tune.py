"""lineloc.tune on a short simulated run: the baseline comes first, the search picks the best,
a bad range scores worse, parallel equals serial; bad --param specs exit 2 with `error:`."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.config_file import ParamInfo, param_table
from lineloc.core import Core
from lineloc.logs.mcap_io import write_mcap
from lineloc.logs.model import RunLog
from lineloc.metrics import errors
from lineloc.pipeline import run_localizer
from lineloc.sim import SimConfig, simulate
from lineloc.tune import (
    ParamRange,
    Setup,
    SpecError,
    grid_points,
    parse_range,
    random_points,
    tune,
)


@pytest.fixture(scope="module")
def log15() -> RunLog:
    # no people: a person in front of a wall for a few of the 150 cycles doubles this short run's
    # error, and the tests below compare configurations, not crowds
    return simulate("paper_room", SimConfig(seed=3, duration_s=15.0, people=0))


@pytest.fixture(scope="module")
def table(core32: Core) -> dict[str, ParamInfo]:
    return param_table(core32)


def _rmse(log: RunLog, params: dict[str, float], core: Core) -> float:
    """Independent of lineloc.tune: one replay and the error against the simulator's truth."""
    assert log.truth is not None
    res = run_localizer(log, "lrf_camera", params, core=core)
    return errors(res.estimate, log.truth).summary()["pos_rmse_m"]


def test_baseline_first_best_not_worse(
    log15: RunLog, core32: Core, table: dict[str, ParamInfo]
) -> None:
    r = parse_range("lines.dist_thresh_m=0.02:0.08", table, core32)
    pts = grid_points([r], 4)
    assert [p["lines.dist_thresh_m"] for p in pts] == [0.02, 0.04, 0.06, 0.08]
    res = tune(Setup(log15, "lrf_camera", {}), [r], pts, jobs=1, table=table)
    assert len(res.outcomes) == 5
    b = res.baseline
    assert b.baseline and b.index == 0 and b.values == {}
    assert b.metrics is not None
    assert b.metrics["pos_rmse_m"] == _rmse(log15, {}, core32)
    assert res.base_values["lines.dist_thresh_m"] == pytest.approx(0.05)
    best = res.best
    assert best.score <= b.score
    assert best.metrics is not None
    assert best.metrics["pos_rmse_m"] == _rmse(log15, best.values, core32)
    # the best is the minimum over every evaluated point, checked by replaying each one
    for o in res.outcomes[1:]:
        assert _rmse(log15, o.values, core32) >= best.metrics["pos_rmse_m"]
    assert res.best_params()["loc.mode"] == 2.0


def test_bad_range_scores_worse(log15: RunLog, core32: Core, table: dict[str, ParamInfo]) -> None:
    # every beam nearer than 5-8 m dropped: in the 4.8 m x 3.6 m arena almost no wall is left, the
    # estimate rides on the odometry (4.3x the baseline; a 1-2 m distance threshold or 100-200
    # points per segment no longer do it since the end trimming and the correlated range error
    # made the lines robust to them: 1.6x)
    r = parse_range("lines.min_range_m=5:8", table, core32)
    res = tune(Setup(log15, "lrf_camera", {}), [r], grid_points([r], 2), jobs=1, table=table)
    base = res.baseline.score
    for o in res.outcomes[1:]:
        assert o.metrics is not None and o.score > 2 * base
    assert res.best.baseline


def test_parallel_equals_serial(log15: RunLog, core32: Core, table: dict[str, ParamInfo]) -> None:
    ranges = [
        parse_range("lines.dist_thresh_m=0.03:0.07", table, core32),
        parse_range("lines.n1=8:12", table, core32),
    ]
    pts = random_points(ranges, 5, seed=4)
    setup = Setup(log15, "lrf_camera", {}, metric="combined")
    a = tune(setup, ranges, pts, jobs=1, table=table)
    b = tune(setup, ranges, pts, jobs=2, table=table)
    assert b.jobs == 2
    assert [o.values for o in a.outcomes] == [o.values for o in b.outcomes]
    assert [o.metrics for o in a.outcomes] == [o.metrics for o in b.outcomes]
    assert a.best.index == b.best.index


def test_grid_shapes() -> None:
    assert ParamRange("n", 8, 12, integer=True).grid(10) == [8.0, 9.0, 10.0, 11.0, 12.0]
    assert ParamRange("n", 3, 64, integer=True).grid(3) == [3.0, 34.0, 64.0]
    g = ParamRange("q", 1e-6, 1e-4, log=True).grid(3)
    assert g == [1e-06, 1e-05, 0.0001]
    assert ParamRange("q", 0.5, 0.5).grid(4) == [0.5]
    rng = np.random.default_rng(0)
    vals = [ParamRange("q", 1e-6, 1e-2, log=True).sample(rng) for _ in range(200)]
    assert min(vals) >= 1e-6 and max(vals) <= 1e-2
    # log-uniform: about half of the samples below the geometric middle 1e-4
    assert 70 < sum(v < 1e-4 for v in vals) < 130
    ints = {ParamRange("n", 3, 5, integer=True).sample(rng) for _ in range(50)}
    assert ints == {3.0, 4.0, 5.0}
    two = grid_points([ParamRange("a", 0, 1), ParamRange("b", 1, 2)], 2)
    assert two == [{"a": 0, "b": 1}, {"a": 0, "b": 2}, {"a": 1, "b": 1}, {"a": 1, "b": 2}]
    with pytest.raises(SpecError, match="grid has"):
        grid_points([ParamRange(c, 0, 1) for c in "abcde"], 10)


def test_failed_points_rank_last(log15: RunLog, core32: Core, table: dict[str, ParamInfo]) -> None:
    # lines.min_range_m above lines.max_range_m = 5: every row check passes, the config check not
    r = parse_range("lines.min_range_m=0.4:9", table, core32)
    setup = Setup(log15, "lrf_camera", {"lines.max_range_m": 5.0})
    res = tune(setup, [r], grid_points([r], 2), jobs=1, table=table)
    bad = res.outcomes[2]
    assert bad.error is not None and "lines" in bad.error and math.isinf(bad.score)
    assert res.ranked()[-1] is bad


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("lines.no_such=1:2", "unknown parameter"),
        ("lines.dist_thresh_m=0.08:0.02", "lo 0.08 > hi 0.02"),
        ("lines.dist_thresh_m=0:0.05", "outside the parameter's range (0, 5] m"),
        ("lines.dist_thresh_m=0.02:9", "outside the parameter's range (0, 5] m"),
        ("lines.dist_thresh_m=a:b", "not LO:HI"),
        ("lines.dist_thresh_m=0.02", "expected LO:HI"),
        ("lines.dist_thresh_m=0.02:0.05:lin", "only be 'log'"),
        ("ekf.q_floor_xy_m2_s=0:1e-4:log", "lo > 0"),
        ("lines.n1=5.5:9", "bounds must be integers"),
        ("loc.mode=0:2", "--mode"),
        ("nonsense", "NAME=LO:HI"),
    ],
)
def test_bad_specs_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spec: str, needle: str
) -> None:
    assert main(["tune", str(tmp_path / "none.mcap"), "--param", spec]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and needle in err


def test_no_reference_is_an_error(
    tmp_path: Path, log15: RunLog, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "noref.mcap"
    write_mcap(f, replace(log15, truth=None))
    rc = main(["tune", str(f), "--param", "lines.dist_thresh_m=0.03:0.06", "--grid", "2"])
    assert rc == 1
    err = capsys.readouterr().err
    assert f"error: {f} has no reference trajectory (truth); tune needs one" in err


def test_several_logs_score_the_mean(
    log15: RunLog, core32: Core, table: dict[str, ParamInfo]
) -> None:
    other = simulate("paper_room", SimConfig(seed=4, duration_s=10.0))
    r = parse_range("lines.dist_thresh_m=0.03:0.06", table, core32)
    res = tune(Setup((log15, other), "lrf_camera", {}), [r], grid_points([r], 2), table=table)
    for o in res.outcomes:
        assert o.metrics is not None
        want = 0.5 * (_rmse(log15, o.values, core32) + _rmse(other, o.values, core32))
        assert o.metrics["pos_rmse_m"] == pytest.approx(want, rel=1e-12)
