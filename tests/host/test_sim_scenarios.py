"""The simulator's lost-and-found scenarios (docs/sim.md, "Scenarios"): kidnaps standing and
driving, a power-on at an unknown pose, the symmetric room, a door that the map has shut and the
world has open; and the `lineloc sim` options for them. Checked against independent geometry
(point-segment distances, ray casts, rotations) rather than the simulator's own helpers."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.main import main
from lineloc.logs.mcap_io import read_mcap
from lineloc.sim import WORLDS, SimConfig, get_world, raycast, simulate_detailed
from lineloc.sim.worlds import SYMMETRIC_WORLDS

ANGLES = -np.pi / 2 + np.pi / 360 * np.arange(361)
REACH_M = 8.1825  # ranges below this come back valid
CLEAR_M = 0.3
KIDNAP = SimConfig(seed=5, duration_s=20.0, kidnap_t_s=8.0, kidnap_dist_m=1.5,
                   kidnap_turn_deg=120.0)


def wall_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    a, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    t = np.clip(((p[:, None, :] - a[None]) * e[None]).sum(-1) / (e * e).sum(-1)[None], 0.0, 1.0)
    q = a[None] + t[..., None] * e[None]
    return np.linalg.norm(p[:, None, :] - q, axis=-1).min(axis=1)


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def walls_seen(segs: np.ndarray, pose: np.ndarray) -> list[int]:
    """Walls the LRF sees along at least 0.5 m from `pose` by beams of 0.4 m and more (each beam
    cast against each wall alone, the nearest taken)."""
    r_all = np.stack([raycast(segs[i:i + 1], pose, ANGLES, REACH_M) for i in range(len(segs))])
    near = np.argmin(r_all, axis=0)
    r = r_all[near, np.arange(len(ANGLES))]
    seen = []
    for i in range(len(segs)):
        m = (near == i) & np.isfinite(r) & (r >= 0.4)
        if m.sum() < 2:
            continue
        phi = pose[2] + ANGLES[m]
        hits = np.stack([pose[0] + r[m] * np.cos(phi), pose[1] + r[m] * np.sin(phi)], axis=1)
        if np.linalg.norm(hits.max(axis=0) - hits.min(axis=0)) >= 0.5:
            seen.append(i)
    return seen


# ------------------------------------------------------------------------------ kidnaps


def test_kidnap_moves_the_truth_and_is_recorded() -> None:
    res = simulate_detailed("paper_room", KIDNAP)
    k = res.log.meta["scenario"]["kidnap"]
    assert k["mode"] == "standing" and not k["random"]
    t_us = k["t_us"]
    assert t_us == int(res.log.ticks.t_us[0]) + 8_000_000
    before = res.truth.pose_at(t_us - 1)
    after = res.truth.pose_at(t_us)
    assert before == pytest.approx(k["from"], abs=1e-6)
    assert after == pytest.approx(k["to"], abs=1e-9)
    assert math.hypot(after[0] - before[0], after[1] - before[1]) == pytest.approx(1.5)
    assert math.degrees(wrap(after[2] - before[2])) == pytest.approx(120.0)
    assert k["dist_m"] == pytest.approx(1.5) and k["turn_deg"] == pytest.approx(120.0)
    tr = res.log.truth
    assert tr is not None
    late = tr.t_us >= t_us
    # standing: it stays where it was set down, and the camera sees the new heading
    assert np.allclose(tr.x_m[late], k["to"][0]) and np.allclose(tr.y_m[late], k["to"][1])
    h = res.log.headings
    hl = h.t_us > t_us
    d = np.abs((h.rad[hl] - k["to"][2] + np.pi) % (2 * np.pi) - np.pi)
    assert np.median(d) < 0.3  # the camera's 0.16 rad noise about the new heading
    # the LRF sees the world from the new place: a scan after the carry is the ray cast there
    j = int(np.flatnonzero(res.scan_beam_t_us[:, 0] > t_us)[2])
    ideal = raycast(res.world, np.asarray(k["to"]), ANGLES, REACH_M)
    ok = np.isfinite(ideal) & (res.log.scans.status[j] == 0) & ~res.scan_mixed[j] \
        & ~res.scan_person[j]
    assert np.median(np.abs(res.log.scans.range_mm[j][ok] / 1000.0 - ideal[ok])) < 0.05


def test_standing_kidnap_turns_no_wheel() -> None:
    res = simulate_detailed("paper_room", KIDNAP)
    t = res.log.ticks
    rest = t.t_us >= t.t_us[0] + int((8.0 - 0.5) * 1e6)  # at rest half a second before
    assert rest.sum() > 100
    assert np.all(t.left[rest] == t.left[rest][0]) and np.all(t.right[rest] == t.right[rest][0])
    assert np.ptp(t.left.astype(np.int64)) > 0  # it drove before


def test_driving_kidnap_the_carry_adds_no_tick() -> None:
    a = dataclasses.replace(KIDNAP, kidnap_driving=True, kidnap_dist_m=0.5, kidnap_turn_deg=15.0,
                            kidnap_drive_s=6.0)
    b = dataclasses.replace(a, kidnap_dist_m=0.4, kidnap_turn_deg=-20.0)
    ra, rb = simulate_detailed("paper_room", a), simulate_detailed("paper_room", b)
    assert ra.log.meta["scenario"]["kidnap"]["mode"] == "driving"
    # the wheels turn with the script only: two carries to different places, the same ticks
    assert np.array_equal(ra.log.ticks.left, rb.log.ticks.left)
    assert np.array_equal(ra.log.ticks.right, rb.log.ticks.right)
    ta, tb = ra.log.truth, rb.log.truth
    assert ta is not None and tb is not None
    assert not np.allclose(ta.x_m[-1], tb.x_m[-1])
    # it drives on from the new place: the path after the carry is the script's, moved
    t_us = ra.log.meta["scenario"]["kidnap"]["t_us"]
    late = ta.t_us > t_us
    moved = np.hypot(np.diff(ta.x_m[late]), np.diff(ta.y_m[late])).sum()
    assert moved > 1.0
    assert np.allclose(np.hypot(np.diff(ta.x_m[late]), np.diff(ta.y_m[late])),
                       np.hypot(np.diff(tb.x_m[late]), np.diff(tb.y_m[late])), atol=1e-9)


@pytest.mark.parametrize("name", WORLDS)
def test_random_kidnap_destination_is_valid(name: str) -> None:
    for seed, driving in ((1, False), (2, True), (3, True)):
        cfg = SimConfig(seed=seed, duration_s=25.0, kidnap_t_s=10.0, kidnap_random=True,
                        kidnap_driving=driving, people=0)
        res = simulate_detailed(name, cfg)
        k = res.log.meta["scenario"]["kidnap"]
        assert 0.3 <= k["dist_m"] <= 3.0 and 10.0 <= abs(k["turn_deg"]) <= 180.0, k
        to = np.asarray(k["to"])
        segs = res.world.segments
        assert wall_distance(to[None, :2], segs)[0] >= CLEAR_M
        seen = walls_seen(segs, to)
        assert len(seen) >= 2, (name, seed, seen)
        ang = np.arctan2(segs[seen, 3] - segs[seen, 1], segs[seen, 2] - segs[seen, 0])
        par = np.abs((ang[:, None] - ang[None] + np.pi / 2) % np.pi - np.pi / 2)
        assert par.max() >= 0.35  # two of them not parallel
        tr = res.truth
        late = np.arange(tr.x_m.shape[0]) >= tr.node(np.int64(k["t_us"]))
        xy = np.stack([tr.x_m[late], tr.y_m[late]], axis=1)[::10]
        assert wall_distance(xy, segs).min() >= CLEAR_M - 1e-9  # and it drives clear of walls
        if name == "paper_room":  # inside the arena with the robot, never behind its plates
            assert np.all((xy > 0.0) & (xy < np.array([4.8, 3.6])))
    # the seed decides: the same seed, the same destination
    again = simulate_detailed(name, cfg)
    assert again.log.meta["scenario"]["kidnap"] == res.log.meta["scenario"]["kidnap"]


def test_impossible_kidnap_is_refused() -> None:
    with pytest.raises(ValueError, match="no valid destination"):
        simulate_detailed("paper_room", dataclasses.replace(KIDNAP, kidnap_dist_m=10.0))
    with pytest.raises(ValueError, match="kidnap_t_s"):
        SimConfig(kidnap_t_s=80.0).validate()


# ------------------------------------------------------------------------------ unknown start


def test_unknown_start_tells_the_robot_a_wrong_pose() -> None:
    cfg = SimConfig(seed=3, duration_s=6.0, start_unknown=True, pose0_told_x_m=1.0,
                    pose0_told_y_m=2.0, pose0_told_theta_rad=0.5)
    res = simulate_detailed("paper_room", cfg)
    meta = res.log.meta
    assert meta["pose0"] == [1.0, 2.0, 0.5]
    assert meta["scenario"]["start_unknown"] and meta["scenario"]["pose0_told"] == [1.0, 2.0, 0.5]
    tr = res.log.truth
    assert tr is not None and (tr.x_m[0], tr.y_m[0]) == pytest.approx((1.2, 0.7))


def test_random_start_is_valid_and_standing() -> None:
    for name in ("pillar_room", "l_corridor"):
        res = simulate_detailed(name, SimConfig(seed=4, duration_s=5.0, start_random=True))
        tr = res.log.truth
        assert tr is not None
        start = np.asarray(res.log.meta["scenario"]["start_pose"])
        assert (tr.x_m[0], tr.y_m[0], tr.theta_rad[0]) == pytest.approx(tuple(start))
        assert np.ptp(tr.x_m) == 0.0 and np.ptp(tr.y_m) == 0.0  # it stands
        assert start[:2] != pytest.approx(get_world(name).start_pose[:2], abs=0.1)
        assert wall_distance(start[None, :2], res.world.segments)[0] >= CLEAR_M
        assert len(walls_seen(res.world.segments, start)) >= 2


# ------------------------------------------------------------------------------ worlds


def _turned(segs: np.ndarray, centre: tuple[float, float]) -> np.ndarray:
    """The walls turned by 180 deg about centre."""
    cx, cy = centre
    return np.stack([2 * cx - segs[:, 0], 2 * cy - segs[:, 1], 2 * cx - segs[:, 2],
                     2 * cy - segs[:, 3]], axis=1)


def _same_walls(a: np.ndarray, b: np.ndarray) -> bool:
    """The same set of walls, either end first."""
    def key(s: np.ndarray) -> list[tuple[float, ...]]:
        rows = [tuple(np.round(r, 9)) if tuple(r[:2]) <= tuple(r[2:])
                else tuple(np.round(np.r_[r[2:], r[:2]], 9)) for r in s]
        return sorted(rows)

    return len(a) == len(b) and key(a) == key(b)


def test_symmetric_room_is_symmetric() -> None:
    w = get_world("sym_room")
    assert w.closed and w.trajectory == "sym_loop"
    assert _same_walls(_turned(w.segments, (3.0, 2.0)), w.segments)
    # a pose and its twin see the same scan
    for pose in ((1.2, 0.7, 0.0), (4.1, 2.9, 2.0), (0.8, 3.1, -1.0)):
        twin = (6.0 - pose[0], 4.0 - pose[1], pose[2] + math.pi)
        assert np.array_equal(np.isfinite(raycast(w, pose, ANGLES, REACH_M)),
                              np.isfinite(raycast(w, twin, ANGLES, REACH_M)))
        assert raycast(w, pose, ANGLES) == pytest.approx(raycast(w, twin, ANGLES), abs=1e-9)
    # the paper's room is point-symmetric too (so the docs say), the others are not
    pr = get_world("paper_room")
    assert _same_walls(_turned(pr.segments, (2.4, 1.8)), pr.segments)
    assert set(SYMMETRIC_WORLDS) == {"paper_room", "sym_room"}
    for name in ("l_corridor", "pillar_room", "hall"):
        s = get_world(name).segments
        pts = s.reshape(-1, 2)
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        assert not _same_walls(_turned(s, (float(c[0]), float(c[1]))), s), name


@pytest.mark.parametrize("name", WORLDS)
def test_door_open_world_lacks_the_door_of_its_map(name: str) -> None:
    base, w = get_world(name), get_world(name, door_open=True)
    assert w.variant == "door_open" and w.door is not None and w.map_plan is not None
    plan, true = w.map_plan, w.segments
    # the plan is the world plus exactly the door
    assert len(plan) == len(true) + 1
    assert _same_walls(np.vstack([true, w.door[None]]), plan)
    assert not any(np.allclose(r, w.door) for r in true)
    # nothing of the base world is lost but the door (the plan covers the base walls)
    pts = np.concatenate([np.linspace(s[:2], s[2:], 25) for s in base.segments])
    assert wall_distance(pts, plan).max() < 1e-9
    # through the door the LRF sees beyond the plan's wall: the room behind, within reach
    mid = 0.5 * (w.door[:2] + w.door[2:])
    n = np.array([-(w.door[3] - w.door[1]), w.door[2] - w.door[0]])
    n /= np.linalg.norm(n)
    for side in (1.0, -1.0):  # from whichever side the robot's part of the world is
        p = mid + side * 0.6 * n
        if wall_distance(p[None], base.segments)[0] < 0.3:
            continue
        heading = math.atan2(-side * n[1], -side * n[0])  # looking at the door
        r_world = raycast(true, (p[0], p[1], heading), np.array([0.0]))[0]
        r_plan = raycast(plan, (p[0], p[1], heading), np.array([0.0]))[0]
        if r_plan == pytest.approx(0.6, abs=1e-6):
            assert r_world > 0.6 + 0.2 and np.isfinite(r_world)
            break
    else:
        pytest.fail("no side of the door faces the robot's part of the world")


def test_door_open_run_gives_the_shut_door_in_the_map() -> None:
    cfg = SimConfig(seed=2, duration_s=5.0, door_open=True, map_survey=False)
    res = simulate_detailed("l_corridor", cfg)
    w = res.world
    assert w.map_plan is not None
    assert res.log.map_segments is not None
    assert np.array_equal(res.log.map_segments, w.map_plan)  # the map: the plan, door shut
    assert np.array_equal(res.map_true, w.segments)  # the LRF: the world, door open
    sc = res.log.meta["scenario"]
    assert sc["door_open"] and sc["door"] == w.door.tolist()  # type: ignore[union-attr]
    assert res.log.meta["world"]["variant"] == "door_open"


# ------------------------------------------------------------------------------ CLI


def test_sim_options_reach_the_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "k.mcap"
    assert main(["sim", str(out), "--world", "sym_room", "--duration", "15", "--seed", "2",
                 "--kidnap", "6,1.0,90", "--door-open", "--people", "3"]) == 0
    text = capsys.readouterr().out
    assert "kidnap at 6 s: 1.00 m, +90 deg, standing" in text and "door open" in text
    log = read_mcap(out)
    assert log.meta["scenario"]["kidnap"]["dist_m"] == pytest.approx(1.0)
    assert log.meta["scenario"]["door_open"] and log.meta["people"]["count"] == 3
    assert main(["sim", str(out), "--world", "hall", "--duration", "15", "--kidnap-random", "5",
                 "--kidnap-driving", "8"]) == 0
    k = read_mcap(out).meta["scenario"]["kidnap"]
    assert k["random"] and k["mode"] == "driving"
    assert main(["sim", str(out), "--duration", "3", "--start-unknown", "--start-random"]) == 0
    meta = read_mcap(out).meta
    assert meta["pose0"] == [0.0, 0.0, 0.0] and meta["scenario"]["start_random"]


@pytest.mark.parametrize("argv", [
    ["--kidnap", "5,1"],  # too few numbers
    ["--kidnap", "5,1,90", "--kidnap-random", "5"],
    ["--kidnap-driving"],  # without a kidnap
    ["--kidnap-random", "50"],  # after the run
    ["--start-unknown", "1,2"],
])
def test_bad_scenario_options_are_usage_errors(argv: list[str], tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(tmp_path / "x.mcap"), "--duration", "10", *argv]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_unreachable_kidnap_is_a_user_error(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(tmp_path / "x.mcap"), "--duration", "10", "--kidnap",
                 "5,10,90"]) == 1
    assert "no valid destination" in capsys.readouterr().err
