"""The binding's lost-and-found side (lineloc.localizer, host/csrc/lloc_host_loc.c): every step's
integrity record (Step.integ), the new flags, Localizer.set_pose and Localizer.relocalize
against what localizer.h documents, run_localizer carrying the record, and lineloc.integrity
reading it back from both the core's and the firmware's diagnostics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lineloc.core import CoreError, load_core
from lineloc.integrity import figures, series_from_diagnostics, series_from_result
from lineloc.localizer import (
    FLAG_LOST,
    FLAG_NAMES,
    FLAG_POSE_SET,
    INTEG_DEGRADED,
    INTEG_FIELDS,
    INTEG_LOST,
    INTEG_REASONS,
    INTEG_TRACKING,
    MODE_ODOM,
    Localizer,
)
from lineloc.pipeline import run_localizer
from lineloc.sim import SimConfig, simulate
from lineloc.sim.sil import stated_map_rows

R_START, R_COMMAND, R_RECOVERED = 1 << 5, 1 << 4, 1 << 6
STEP_US = 100_000
ROOM_MAP = np.array([[-3.0, -2.0, 3.0, -2.0], [3.0, -2.0, 3.0, 2.0], [3.0, 2.0, -3.0, 2.0],
                     [-3.0, 2.0, -3.0, -2.0]])


def rows(walls: np.ndarray) -> np.ndarray:
    from lineloc.match import Matcher

    mt = Matcher()
    return np.array([mt.survey_segment(w[:2], w[2:], 0.01, 0.003) for w in walls])


def test_flags_and_fields_named() -> None:
    assert FLAG_NAMES[1 << 17] == "lost" and FLAG_NAMES[1 << 18] == "reloc_found"
    assert FLAG_NAMES[1 << 19] == "pose_set"
    assert set(INTEG_REASONS.values()) >= {"unexplained", "nis", "command", "start", "recovered"}
    loc = Localizer(load_core(), params={"loc.mode": MODE_ODOM})
    st = loc.step(0, 0, 0)
    pose_parts = ("best_x", "best_y", "best_theta")
    assert set(st.integ) == {f for f in INTEG_FIELDS if f not in pose_parts} | {"best_pose"}
    assert "best_score" in st.integ and "second_score" in st.integ
    assert st.integ["state"] == INTEG_TRACKING and st.state == INTEG_TRACKING
    assert len(st.integ["best_pose"]) == 3
    assert st.to_dict()["integ"] == st.integ


@pytest.mark.parametrize("double", [False, True])
def test_set_pose_takes_effect_at_the_next_step(double: bool) -> None:
    loc = Localizer(load_core(double=double), pose0=(0.0, 0.0, 0.0),
                    params={"loc.mode": MODE_ODOM})
    for k in range(3):
        loc.step(k * STEP_US, 1000, 2000)
    loc.set_pose(1.5, -0.5, 0.3, sigma_xy_m=0.05, sigma_theta_rad=0.02)
    st = loc.step(3 * STEP_US, 1000, 2000)  # no motion: the pose is the one set
    assert st.flags & FLAG_POSE_SET
    tol = 1e-9 if double else 1e-5
    assert st.pose == pytest.approx([1.5, -0.5, 0.3], abs=tol)
    assert math.sqrt(st.P[0, 0]) == pytest.approx(0.05, rel=0.05)
    assert math.sqrt(st.P[2, 2]) == pytest.approx(0.02, rel=0.05)
    assert loc.counters()["poses_set"] == 1
    assert st.integ["state"] == INTEG_DEGRADED and st.integ["reasons"] & R_RECOVERED
    nxt = loc.step(4 * STEP_US, 1000, 2000)
    assert not nxt.flags & FLAG_POSE_SET  # once


@pytest.mark.parametrize("args", [
    (float("nan"), 0.0, 0.0, 0.1, 0.1), (0.0, 0.0, float("inf"), 0.1, 0.1),
    (0.0, 0.0, 0.0, 0.0, 0.1), (0.0, 0.0, 0.0, 0.1, -1.0), (0.0, 0.0, 0.0, 2000.0, 0.1),
    (0.0, 0.0, 0.0, 0.1, 4.0),
])
def test_set_pose_refused(args: tuple[float, ...]) -> None:
    loc = Localizer(load_core(), params={"loc.mode": MODE_ODOM})
    loc.step(0, 0, 0)
    with pytest.raises(CoreError, match="set_pose"):
        loc.set_pose(*args)
    assert not loc.step(STEP_US, 0, 0).flags & FLAG_POSE_SET


def test_relocalize_needs_a_map() -> None:
    loc = Localizer(load_core())  # first-scan map, none built yet
    with pytest.raises(CoreError, match="map is empty"):
        loc.relocalize()


def test_relocalize_on_a_map_that_cannot_fix_a_pose() -> None:
    corridor = np.array([[-5.0, -1.0, 5.0, -1.0], [5.0, 1.0, -5.0, 1.0]])  # two parallel walls
    loc = Localizer(load_core(), map_segments=rows(corridor))
    loc.step(0, 0, 0)
    with pytest.raises(CoreError, match="cannot fix a pose"):
        loc.relocalize()
    assert loc.step(STEP_US, 0, 0).integ["state"] != INTEG_LOST  # the state stays as it was


def test_relocalize_makes_the_estimate_lost() -> None:
    loc = Localizer(load_core(), map_segments=rows(ROOM_MAP))
    loc.step(0, 0, 0)
    loc.relocalize()
    st = loc.step(STEP_US, 0, 0)
    assert st.integ["state"] == INTEG_LOST and st.integ["reasons"] & R_COMMAND
    assert st.flags & FLAG_LOST
    assert loc.counters()["lost"] == 1


def test_unknown_start_begins_lost() -> None:
    loc = Localizer(load_core(), params={"loc.start_unknown": 1}, map_segments=rows(ROOM_MAP))
    st = loc.step(0, 0, 0)
    assert st.integ["state"] == INTEG_LOST and st.integ["reasons"] & R_START
    with pytest.raises(CoreError, match="start_unknown"):  # needs a given map
        Localizer(load_core(), params={"loc.start_unknown": 1})


def test_run_localizer_carries_the_record() -> None:
    log = simulate("paper_room", SimConfig(seed=1, duration_s=8.0, kidnap_t_s=4.0,
                                           kidnap_dist_m=1.2, kidnap_turn_deg=60.0))
    res = run_localizer(log, "lrf_camera", core=load_core(), given_map=stated_map_rows(log))
    n = len(res.estimate)
    assert set(res.integ) == set(INTEG_FIELDS)
    assert all(v.shape == (n,) for v in res.integ.values()) and res.flags.shape == (n,)
    assert [d["integ"]["state"] for d in res.diagnostics] == res.integ["state"].astype(
        int).tolist()
    a = series_from_result(res.estimate.t_us, res.integ, res.flags)
    b = series_from_diagnostics(res.diagnostics)
    assert b is not None
    for f in ("t_us", "state", "reasons", "reloc_status", "n_hyp", "flags"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    # without the diagnostics the record is still there
    lean = run_localizer(log, "lrf_camera", core=load_core(), given_map=stated_map_rows(log),
                         keep_diagnostics=False)
    assert np.array_equal(lean.integ["state"], res.integ["state"])
    assert lean.diagnostics == []


def test_series_from_a_firmware_capture_and_figures() -> None:
    t = [1_000_000 + k * STEP_US for k in range(40)]
    states = [0] * 10 + [1] * 5 + [2] * 15 + [1] * 5 + [0] * 5
    diags = [{"t_us": tk, "source": "hostlink", "integ_state": s, "integ_reasons": 1,
              "reloc_status": 3 if k == 30 else 1, "n_hyp": 2} for k, (tk, s) in
             enumerate(zip(t, states, strict=True))]
    s = series_from_diagnostics(diags)
    assert s is not None and s.flags is None and s.state.tolist() == states
    f = figures(s)
    assert f.lost_entries == 1 and f.degraded_entries == 1 and f.reloc_found == 1
    assert f.time_in_state_s == pytest.approx({"TRACKING": 1.5, "DEGRADED": 1.0, "LOST": 1.5})
    assert series_from_diagnostics([{"t_us": 1, "source": "hostlink"}]) is None  # not captured
