"""The fixed-point localizer (localizer_fx.h, issue 16) through the host library, against the double
build on the same inputs: Localizer(fixed=True) runs every step through lloc_loc_fx_step.

The full proof over the demo runs (seeds 1-5, 70 s, three configurations) is
tools/fixed/compare_loc.py (docs/results/fixed-loc.md); this keeps one short run of each kind in
`make test`, with the bounds of the issue divided by 100 (the measured differences are about 1e-3 of
the bounds) so that a regression far inside the issue's bounds still fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from lineloc.core import CoreError, load_core
from lineloc.demo import DEMO_PARAMS, survey_map
from lineloc.localizer import FLAG_ODOM_LOST, FLAG_ODOM_REJECTED, Localizer
from lineloc.pipeline import cycle_inputs, run_localizer, start_pose
from lineloc.sim import SimConfig, simulate

POS_RMS_MM = 0.02      # the 2 mm / 100
HEADING_RMS_DEG = 5e-4  # the 0.05 deg / 100
PARAMS = dict(DEMO_PARAMS)  # the demo's configuration: de-skew on


@pytest.fixture(scope="module")
def log():  # type: ignore[no-untyped-def]
    return simulate("paper_room", SimConfig(seed=3, duration_s=25.0))


def _decisions(d: dict) -> tuple:
    return (int(d["flags"]), len(d["segments"]), tuple((int(p[0]), int(p[1])) for p in d["pairs"]),
            tuple((int(u[0]), int(u[1])) for u in d["updates"]), int(d["status"]))


@pytest.mark.parametrize(("mode", "map_", "deskew"), [
    ("lrf_camera", "first_scan", 1), ("lrf_camera", "survey", 1), ("lrf", "first_scan", 1),
    ("odom", "first_scan", 1), ("lrf_camera", "first_scan", 0)])
def test_fixed_matches_double(log, mode: str, map_: str, deskew: int) -> None:  # type: ignore[no-untyped-def]
    core = load_core(double=True)
    given = survey_map(log, double=True) if map_ == "survey" else None
    params = {**PARAMS, "lines.deskew": float(deskew)}
    ref = run_localizer(log, mode, params, core=core, given_map=given)
    fx = run_localizer(log, mode, params, core=core, given_map=given, fixed=True)
    a, b = ref.estimate, fx.estimate
    d_mm = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m) * 1e3
    d_deg = np.degrees(np.abs(np.angle(np.exp(1j * (a.theta_rad - b.theta_rad)))))
    assert np.sqrt(np.mean(d_mm**2)) <= POS_RMS_MM
    assert np.sqrt(np.mean(d_deg**2)) <= HEADING_RMS_DEG
    da = [_decisions(d) for d in ref.diagnostics]
    db = [_decisions(d) for d in fx.diagnostics]
    assert da == db, f"first differing cycle {next(k for k in range(len(da)) if da[k] != db[k])}"
    assert fx.counters["fx_saturations"] == 0
    assert {k: v for k, v in ref.counters.items() if k != "fx_saturations"} == \
        {k: v for k, v in fx.counters.items() if k != "fx_saturations"}
    # the covariance too: relative to sqrt(P_ii P_jj)
    sd = np.sqrt(np.einsum("kii->ki", a.cov))
    rel = np.abs(a.cov - b.cov) / (sd[:, :, None] * sd[:, None, :])
    assert rel.max() < 1e-3
    if mode != "odom":
        assert ref.counters["lines_fused"] > len(da)  # the run is not trivial
        assert d_mm.max() > 0.0  # and it is another computation, not the double core twice


def test_fixed_core_refuses_what_it_lacks(log) -> None:  # type: ignore[no-untyped-def]
    core = load_core(double=True)
    with pytest.raises(CoreError, match="loc.start_unknown"):
        Localizer(core, params={"loc.start_unknown": 1.0, "loc.map_source": 1.0}, fixed=True)
    loc = Localizer(core, params=PARAMS, map_segments=survey_map(log, double=True), fixed=True)
    with pytest.raises(CoreError):
        loc.relocalize()  # no global localization in the fixed build
    with pytest.raises(CoreError):
        Localizer(core, pose0=(200.0, 0.0, 0.0), params=PARAMS, fixed=True)  # beyond +-131 m


def test_encoder_jump_in_lrf_dropout_as_double(log) -> None:  # type: ignore[no-untyped-def]
    """The fixed twin of test_encoder_jump_in_lrf_dropout (tests/unit/test_localizer.c): the LRF
    silent for 5 s, the left counter jumping for good inside it; the odometry rejects its steps and
    re-anchors, and both builds grow P by the lost travel (flag ODOM_LOST) on the same cycle, with
    the same decisions on every cycle, and the same pose and P within the bounds above."""
    core = load_core(double=True)
    k_drop, k_jump, k_back = 100, 110, 150
    jump_ticks = 20000
    runs = []
    for fixed in (False, True):
        loc = Localizer(core, pose0=start_pose(log), params={**PARAMS, "loc.mode": 2.0},
                        fixed=fixed)
        rows = []
        for k, (_si, scan_in, _hi, head_in) in enumerate(cycle_inputs(log)):
            left = int(log.ticks.left[k]) + (jump_ticks if k >= k_jump else 0)
            scan = None if k_drop <= k < k_back else scan_in
            st = loc.step(int(log.ticks.t_us[k]), left & 0xFFFFFFFF, int(log.ticks.right[k]), scan,
                          head_in)
            rows.append((st.pose, st.P, _decisions(st.to_dict())))
        runs.append(rows)
    ref, fx = runs
    lost = [k for k, r in enumerate(ref) if r[2][0] & FLAG_ODOM_LOST]
    assert len(lost) == 1 and lost[0] > k_jump  # the re-anchor after the held-back steps
    assert ref[k_jump][2][0] & FLAG_ODOM_REJECTED
    assert [r[2] for r in ref] == [r[2] for r in fx]
    # P grew at the re-anchor by the lost travel (at least the wheels' bound over the held steps)
    k = lost[0]
    assert ref[k][1][2][2] > 10.0 * ref[k - 1][1][2][2]
    for (pa, Pa, _), (pb, Pb, _) in zip(ref, fx, strict=True):
        assert np.hypot(pa[0] - pb[0], pa[1] - pb[1]) * 1e3 <= 10 * POS_RMS_MM
        sd = np.sqrt(np.diag(Pa))
        assert (np.abs(np.asarray(Pa) - np.asarray(Pb)) / np.outer(sd, sd)).max() < 1e-3
