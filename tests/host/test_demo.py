"""The demo (the paper's experiment in the simulator): golden summary + independent checks.

The golden file only detects change. Correctness comes from the simulator's ground truth: the
goals of issue 4 are checked against the errors, and the orderings the physics imply (odometry
drifts, ideal sensors reach millimetres) are asserted independently of the recorded numbers.

To update the golden file on purpose (same commit as the change that moves the numbers):
    make golden
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np
import pytest

from lineloc.demo import DemoConfig, DemoResult, run_demo, summary_markdown

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "demo_summary.md"
GOLDEN_SEED = 1


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> DemoResult:
    out = tmp_path_factory.mktemp("demo")
    cfg = DemoConfig(seed=GOLDEN_SEED, out_dir=out, plots=False, mcap=False, csv=False)
    return run_demo(cfg, say=lambda _m: None)


def test_summary_matches_golden(demo: DemoResult) -> None:
    got = summary_markdown(demo)
    want = GOLDEN.read_text()
    if got != want:
        diff = "".join(
            difflib.unified_diff(want.splitlines(True), got.splitlines(True), "golden", "now")
        )
        pytest.fail(f"demo summary differs from {GOLDEN} (run `make golden` if intended):\n{diff}")


def test_fused_estimate_meets_the_goal(demo: DemoResult) -> None:
    s = demo.row("realistic", "lrf_camera").summary
    assert s["pos_rmse_m"] <= 0.02
    assert np.rad2deg(s["heading_rmse_rad"]) <= 0.5


def test_odometry_alone_is_far_worse(demo: DemoResult) -> None:
    odom = demo.row("realistic", "odom").summary
    for mode in ("lrf", "lrf_camera"):
        fused = demo.row("realistic", mode).summary
        assert odom["pos_rmse_m"] > 5.0 * fused["pos_rmse_m"]
        assert odom["pos_final_m"] > 5.0 * fused["pos_final_m"]


def test_ideal_sensors_reach_millimetres(demo: DemoResult) -> None:
    tol_pos_m = 0.005
    tol_heading_rad = np.deg2rad(0.1)
    odom = demo.row("ideal", "odom").summary
    for mode in ("lrf", "lrf_camera"):
        s = demo.row("ideal", mode).summary
        assert s["pos_rmse_m"] < tol_pos_m, mode
        assert s["heading_rmse_rad"] < tol_heading_rad, mode
        assert s["pos_rmse_m"] < demo.row("realistic", mode).summary["pos_rmse_m"]
        # exact wheels: fusing exact lines must not make the estimate worse than odometry alone
        assert s["pos_rmse_m"] <= odom["pos_rmse_m"], mode


def test_surveyed_map_rows(demo: DemoResult) -> None:
    """The fused configurations against the surveyed floor plan: the goal holds there too, the
    covariance is neither overconfident nor useless on this seed (the 95 % goal band over ten
    seeds is `make consistency`'s), and the camera is fused only with the camera."""
    for mode in ("lrf", "lrf_camera"):
        r = demo.row("realistic", mode, "survey")
        assert r.summary["pos_rmse_m"] <= 0.02, mode
        assert 0.3 < r.nees < 10.0, (mode, r.nees)
        assert r.lines_per_cycle >= 2.0
    assert demo.row("realistic", "lrf", "survey").headings_fused == 0
    assert demo.row("realistic", "lrf_camera", "survey").headings_fused > 100


def test_camera_headings_are_fused_only_with_the_camera(demo: DemoResult) -> None:
    assert demo.row("realistic", "lrf_camera").headings_fused > 100
    assert demo.row("realistic", "lrf").headings_fused == 0
    assert demo.row("realistic", "odom").lines_per_cycle == 0.0
    assert demo.row("realistic", "lrf").lines_per_cycle >= 2.0


def test_run_is_deterministic(tmp_path: Path, demo: DemoResult) -> None:
    from lineloc.pipeline import run_localizer
    from lineloc.sim import SimConfig, simulate

    log = simulate("paper_room", SimConfig(seed=GOLDEN_SEED, duration_s=10.0))
    a = run_localizer(log, "lrf_camera", keep_diagnostics=False).estimate
    b = run_localizer(log, "lrf_camera", keep_diagnostics=False).estimate
    assert np.array_equal(a.x_m, b.x_m) and np.array_equal(a.theta_rad, b.theta_rad)


def test_camera_bounds_heading_without_the_lrf() -> None:
    """Where the lines cannot help (no scans at all), the camera heading is what keeps the
    heading from drifting: the full filter on a log without scans beats odometry by far."""
    import dataclasses

    from lineloc.metrics import errors
    from lineloc.pipeline import run_localizer
    from lineloc.sim import SimConfig, simulate

    log = simulate("paper_room", SimConfig(seed=GOLDEN_SEED))
    s = log.scans
    none = dataclasses.replace(
        s, t_us=s.t_us[:0], arrive_us=s.arrive_us[:0], range_mm=s.range_mm[:0], status=s.status[:0]
    )
    blind = dataclasses.replace(log, scans=none)
    odom = errors(run_localizer(blind, "odom").estimate, log.truth).summary()
    cam = run_localizer(blind, "lrf_camera")
    cam_err = errors(cam.estimate, log.truth).summary()
    print(  # the figures docs/demo.md quotes (pytest -s -k camera_bounds)
        f"no scans: camera {np.rad2deg(cam_err['heading_rmse_rad']):.2f} deg "
        f"{100 * cam_err['pos_rmse_m']:.1f} cm, odometry {np.rad2deg(odom['heading_rmse_rad']):.2f}"
        f" deg {100 * odom['pos_rmse_m']:.1f} cm"
    )
    assert cam.counters["headings_used"] > 200
    # odometry's heading drifts to ~15 deg; the camera (sigma 9.3 deg, 5 Hz) holds it near 2 deg
    assert cam_err["heading_rmse_rad"] < 0.5 * odom["heading_rmse_rad"]
    assert cam_err["heading_max_rad"] < np.deg2rad(8.0)
    assert cam_err["pos_rmse_m"] < 0.5 * odom["pos_rmse_m"]
