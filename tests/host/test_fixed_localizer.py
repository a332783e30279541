"""The fixed-point localizer (localizer_fx.h, issue 16) through the host library, against the double
build on the same inputs: Localizer(fixed=True) runs every step through lloc_loc_fx_step.

The full proof over the demo runs (seeds 1-5, 70 s, three configurations) is
tools/fixed/compare_loc.py (docs/results/fixed-loc.md); this keeps one short run of each kind in
`make test`, with the bounds of the issue divided by 100 (the measured differences are about 1e-3 of
the bounds) so that a regression far inside the issue's bounds still fails.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lineloc.core import CoreError, load_core
from lineloc.demo import DEMO_PARAMS, survey_map
from lineloc.localizer import (
    FLAG_ODOM_LOST,
    FLAG_ODOM_REJECTED,
    UPDATE_FIELDS,
    HeadingIn,
    Localizer,
    ScanIn,
)
from lineloc.pipeline import cycle_inputs, run_localizer, start_pose
from lineloc.sim import SimConfig, simulate

POS_RMS_MM = 0.02      # the 2 mm / 100
HEADING_RMS_DEG = 5e-4  # the 0.05 deg / 100
PARAMS = dict(DEMO_PARAMS)  # the demo's configuration: de-skew on
LLOC_ERR_OVERFLOW = -15  # types.h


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


def _chi2_1dof(p: float) -> float:
    """The 1-dof chi-square quantile by bisection on math.erf in double (an independent reference:
    neither lloc_chi2_quantile's float bisection nor lloc_fx_chi2_quantile_q24's series)."""
    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.erf(math.sqrt(0.5 * mid)) < p else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("double", [False, True])
def test_fixed_heading_gate_is_the_firmwares(double: bool) -> None:
    """The fixed path's configuration comes through the firmware's lloc_loc_fx_cfg_from_f32, so its
    1-dof gate is the accurate quantile (lloc_fx_chi2_quantile_q24: 10.82759 at p = 0.999f), not the
    float library's host conversion (lloc_loc_fx_cfg_from_real: a float bisection, 10.82725; the
    double library's equals the quantile either way): a heading whose NIS lies between them is
    fused, one just above the quantile is gated (docs/fixed-point-misc.md, "The app's
    conversions")."""
    core = load_core(double=double)
    params = {"loc.mode": 2.0, "lines.deskew": 0.0}
    gate = _chi2_1dof(float(np.float32(0.999)))  # ekf.gate_prob's default as binary32
    assert 10.8275 < gate < 10.8276

    def heading_update(rad: float) -> np.ndarray:
        loc = Localizer(core, params=params, fixed=True)
        loc.step(100_000, 0, 0, heading=HeadingIn(100_000, 0.0, 0.0))  # fused: P_tt shrinks
        st = loc.step(200_000, 0, 0, heading=HeadingIn(200_000, rad, 0.0))
        assert st.updates.shape[0] == 1 and int(st.updates[0][0]) == 2  # one heading update
        return st.updates[0]

    k_s, k_nis, k_res = (UPDATE_FIELDS.index(k) for k in ("S_aa", "nis", "result"))
    s_aa = float(heading_update(0.1)[k_s])  # S of the second update (no motion: not rad's)
    below = heading_update(math.sqrt((gate - 1e-4) * s_aa))
    above = heading_update(math.sqrt((gate + 1e-4) * s_aa))
    assert 10.82725 + 5e-5 < float(below[k_nis]) < gate < float(above[k_nis])  # the NIS as aimed
    assert int(below[k_res]) == 0  # fused: the host bisection's 10.82725 would gate it
    assert int(above[k_res]) != 0  # gated


def test_fixed_scan_geometry_of_the_lms_variant(log) -> None:  # type: ignore[no-untyped-def]
    """An LMS variant's geometry, given exactly (the simulator) or as the SCAN message's binary32
    (a fixed capture), becomes the variant's exact fixed geometry (lloc_sick_geometry_fx): the same
    run either way. A step off the variant by 10^-6 (beyond binary32's rounding) is converted as
    given (lloc_fx_scan_from_real) and gives another run (docs/app.md, "Replaying a fixed
    capture"). The double library: the float one narrows both to the same binary32 anyway (the
    replay in tests/host/test_sil_fixed.py pins the variant's geometry there)."""
    core = load_core(double=True)
    given = dataclasses.replace(log)
    sc = log.scans
    assert sc.n_beams == 361 and sc.start_angle_rad == -math.pi / 2  # 180 deg, 0.5 deg

    def run(start: float, inc: float) -> np.ndarray:
        given.scans = dataclasses.replace(sc, start_angle_rad=start, increment_rad=inc)
        r = run_localizer(given, "lrf", PARAMS, core=core, fixed=True)
        return np.column_stack([r.estimate.x_m, r.estimate.y_m, r.estimate.theta_rad])

    exact = run(sc.start_angle_rad, sc.increment_rad)
    f32 = run(float(np.float32(sc.start_angle_rad)), float(np.float32(sc.increment_rad)))
    assert float(np.float32(sc.increment_rad)) != sc.increment_rad  # the inputs do differ
    assert np.array_equal(exact, f32)
    off = run(sc.start_angle_rad, sc.increment_rad * (1.0 + 1e-6))
    assert not np.array_equal(exact, off)


def test_fixed_bad_heading_and_scan_are_refused_and_counted() -> None:
    """A heading variance the fixed format cannot hold is dropped with LLOC_ERR_OVERFLOW as the
    cycle's status (as the fixed firmware reports it); a NaN heading or scan geometry is refused
    and counted as the float core counts it; the next cycle goes on."""
    loc = Localizer(load_core(), params={"loc.mode": 2.0, "lines.deskew": 0.0}, fixed=True)
    st = loc.step(100_000, 0, 0, heading=HeadingIn(100_000, 0.1, 1e6))  # > 5.5e5 rad^2
    assert st.status == LLOC_ERR_OVERFLOW and st.updates.shape[0] == 0
    st = loc.step(200_000, 0, 0, heading=HeadingIn(200_000, math.nan, 0.0))
    scan = ScanIn(300_000, np.full(361, 2000, np.uint16), np.zeros(361, np.uint8), math.nan,
                  math.radians(0.5))
    loc.step(300_000, 0, 0, scan=scan)
    c = loc.counters()
    assert c["heading_nonfinite"] == 1 and c["scans_bad"] == 1
    st = loc.step(400_000, 0, 0, heading=HeadingIn(400_000, 0.0, 0.0))
    assert st.status == 0 and st.updates.shape[0] == 1 and int(st.updates[0][1]) == 0  # fused
