"""The simulator's world as it is in a real building (docs/sim.md): the surveyed map, people, the
hall, and that none of it disturbs the older error sources' draws. Checked against independent
geometry: line offsets and angles of the map walls, an analytic ray-circle distance, segment
intersections, point-segment distances."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lineloc.sim import (
    SOURCES,
    WORLDS,
    SimConfig,
    SimResult,
    get_world,
    raycast,
    simulate,
    simulate_detailed,
)
from lineloc.sim.plant import scan_source, step_times
from lineloc.sim.scenario import ERROR_COUNTS, ERROR_TOGGLES

BEAM_OK, BEAM_NO_RETURN = 0, 1
ANGLES = -np.pi / 2 + np.pi / 360 * np.arange(361)
MAX_RANGE_M = 8.183
OLD_SOURCES = ("lrf_device", "lrf_noise", "lrf_dropout", "lrf_timing", "wheel_slip",
               "camera_noise", "camera_dropout", "camera_timing")
QUANT_TOL_M = 0.0005 + 1e-6  # the millimetre rounding


def only(**on: object) -> SimConfig:
    """Every error source off (no people) except the ones named (with their figures)."""
    kw: dict[str, object] = {k: False for k in ERROR_TOGGLES}
    kw.update({k: 0 for k in ERROR_COUNTS})
    kw.update(on)
    return SimConfig(**kw)  # type: ignore[arg-type]


def wall_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance of points (K, 2) to the nearest segment."""
    a, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    t = np.clip(((p[:, None, :] - a[None]) * e[None]).sum(-1) / (e * e).sum(-1)[None], 0.0, 1.0)
    q = a[None] + t[..., None] * e[None]
    return np.linalg.norm(p[:, None, :] - q, axis=-1).min(axis=1)


def crosses_a_wall(p: np.ndarray, q: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(K,) does the step p[k] -> q[k] properly cross any wall (orientation test)?"""
    a, b = segs[None, :, :2], segs[None, :, 2:]
    pp, qq = p[:, None, :], q[:, None, :]

    def orient(o: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.sign((u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1])
                       - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0]))

    return ((orient(pp, qq, a) * orient(pp, qq, b) < 0)
            & (orient(a, b, pp) * orient(a, b, qq) < 0)).any(axis=1)


def person_xy(res: SimResult, t_us: np.ndarray) -> np.ndarray:
    """People at times t_us (any shape) -> (*t.shape, P, 2), interpolated here from the grid."""
    ppl = res.people
    t = np.asarray(t_us, float).ravel()
    out = np.stack([np.stack([np.interp(t, ppl.t_us.astype(float), ppl.xy_m[i, :, c])
                              for c in range(2)], axis=-1) for i in range(ppl.count)], axis=1)
    return out.reshape(np.shape(t_us) + (ppl.count, 2))


def ray_circle(o: np.ndarray, phi: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Analytic distance from o (M, 2) along phi (M,) to the circles c (M, P, 2), (M, P): the foot
    of the perpendicular from the centre minus the half chord; inf where the ray misses."""
    d = np.stack([np.cos(phi), np.sin(phi)], axis=-1)[:, None, :]
    v = c - o[:, None, :]
    along = (v * d).sum(-1)
    perp2 = (v * v).sum(-1) - along**2
    half = np.sqrt(np.maximum(r * r - perp2, 0.0))
    t = along - half
    return np.where((perp2 <= r * r) & (t > 0.0), t, np.inf)


# --------------------------------------------------------------------------------------------
# Surveyed map
# --------------------------------------------------------------------------------------------


def _line_errors(true: np.ndarray, given: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per wall: offset of the given midpoint along the true normal and along the true wall,
    the angle from the true to the given direction, and the change of length."""
    a, b = true[:, :2], true[:, 2:]
    u = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    dm = 0.5 * (given[:, :2] + given[:, 2:]) - 0.5 * (a + b)
    ug = given[:, 2:] - given[:, :2]
    ang = np.arctan2(u[:, 0] * ug[:, 1] - u[:, 1] * ug[:, 0], (u * ug).sum(1))
    dlen = np.linalg.norm(ug, axis=1) - np.linalg.norm(b - a, axis=1)
    return (dm * n).sum(1), (dm * u).sum(1), ang, dlen


def test_survey_map_within_its_bounds_with_the_stated_spread() -> None:
    shift_max_m, rot_max_rad = 0.02, np.deg2rad(0.3)
    shifts, angles = [], []
    for seed in range(40):  # 40 runs x 39 walls of the hall
        log = simulate("hall", SimConfig(seed=seed, duration_s=1.0, people=0))
        true = np.asarray(log.meta["world"]["true_segments"])
        assert np.array_equal(true, get_world("hall").segments)
        assert log.map_segments is not None and log.map_segments.shape == true.shape
        perp, along, ang, dlen = _line_errors(true, log.map_segments)
        assert np.max(np.abs(along)) < 1e-9 and np.max(np.abs(dlen)) < 1e-9
        assert np.max(np.abs(perp)) <= shift_max_m + 1e-12
        assert np.max(np.abs(ang)) <= rot_max_rad + 1e-12
        ms = log.meta["map_survey"]
        assert ms["enabled"] and ms["shift_max_m"] == shift_max_m and ms["rot_max_deg"] == 0.3
        assert np.allclose(ms["shift_m"], perp, atol=1e-9)  # meta records what was applied
        assert np.allclose(ms["rot_rad"], ang, atol=1e-9)
        shifts.append(perp)
        angles.append(ang)
    s, a = np.concatenate(shifts), np.concatenate(angles)
    n = s.shape[0]
    sigma_s, sigma_a = shift_max_m / np.sqrt(3), rot_max_rad / np.sqrt(3)  # uniform: bound/sqrt 3
    assert ms["sigma_perp_m"] == pytest.approx(sigma_s, rel=1e-12)
    assert ms["sigma_angle_rad"] == pytest.approx(sigma_a, rel=1e-12)
    spread_rel_tol = 0.05  # the std's relative standard error is ~1.1 % at n = 1560
    assert np.std(s) == pytest.approx(sigma_s, rel=spread_rel_tol)
    assert np.std(a) == pytest.approx(sigma_a, rel=spread_rel_tol)
    assert abs(np.mean(s)) < 4 * sigma_s / np.sqrt(n)
    assert abs(np.mean(a)) < 4 * sigma_a / np.sqrt(n)
    assert abs(np.corrcoef(s, a)[0, 1]) < 4 / np.sqrt(n)  # shift and rotation independent
    assert np.max(np.abs(s)) > 0.97 * shift_max_m  # uniform up to the bound, not narrower
    assert np.max(np.abs(a)) > 0.97 * rot_max_rad


def test_the_lrf_sees_the_true_walls_not_the_survey() -> None:
    base = only(map_survey=True, lrf_motion=True, seed=3, duration_s=10.0)
    surveyed = simulate_detailed("paper_room", base)
    exact = simulate_detailed("paper_room", dataclasses.replace(base, map_survey=False))
    assert not np.array_equal(surveyed.log.map_segments, exact.log.map_segments)
    assert np.array_equal(exact.log.map_segments, get_world("paper_room").segments)
    assert np.array_equal(surveyed.map_true, exact.log.map_segments)
    assert np.array_equal(surveyed.log.scans.range_mm, exact.log.scans.range_mm)
    for j in range(0, 100, 9):  # and they are the true walls' ranges
        pose = surveyed.truth.pose_at(surveyed.scan_beam_t_us[j])
        r = raycast(surveyed.map_true, pose, ANGLES, MAX_RANGE_M)
        ok = surveyed.log.scans.status[j] == BEAM_OK
        assert np.max(np.abs(surveyed.log.scans.range_mm[j][ok] / 1000.0 - r[ok])) <= QUANT_TOL_M


def test_custom_survey_bounds_and_validation() -> None:
    log = simulate("pillar_room", SimConfig(seed=2, duration_s=1.0, people=0,
                                            map_shift_max_m=0.1, map_rot_max_deg=2.0))
    true = np.asarray(log.meta["world"]["true_segments"])
    assert log.map_segments is not None
    perp, _, ang, _ = _line_errors(true, log.map_segments)
    assert 0.05 < np.max(np.abs(perp)) <= 0.1 and np.max(np.abs(ang)) <= np.deg2rad(2.0)
    for bad in ({"map_shift_max_m": -0.01}, {"map_rot_max_deg": float("nan")},
                {"map_rot_max_deg": 50.0}, {"people": -1}, {"people": 21}, {"people": 1.5},
                {"people_radius_m": 0.0}, {"people_speed_m_s": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            simulate("paper_room", SimConfig(duration_s=1.0, **bad))  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Ideal, streams, determinism
# --------------------------------------------------------------------------------------------


def test_ideal_has_the_exact_map_and_no_people() -> None:
    eff = SimConfig(ideal=True).effective()
    assert not eff.map_survey and eff.people == 0
    assert "map_survey" in ERROR_TOGGLES and "people" in ERROR_COUNTS
    res = simulate_detailed("hall", SimConfig(seed=1, ideal=True, duration_s=5.0))
    assert np.array_equal(res.log.map_segments, get_world("hall").segments)
    assert res.people.count == 0 and not res.scan_person.any()
    assert res.log.meta["people"]["count"] == 0
    assert res.log.meta["map_survey"]["sigma_perp_m"] == 0.0
    assert res.log.meta["map_survey"]["sigma_angle_rad"] == 0.0
    real = simulate_detailed("hall", SimConfig(seed=1, duration_s=5.0))
    assert real.people.count == 2 and real.log.meta["people"]["count"] == 2
    assert not np.array_equal(real.log.map_segments, get_world("hall").segments)


def _footprint_touches_a_person(res: SimResult) -> np.ndarray:
    """(N, 361): some person's circle overlaps the beam's footprint (+ a margin), at the beam's
    time: computed here from the geometry, independently of the simulator's flags."""
    bt = res.scan_beam_t_us
    pose = res.truth.pose_at(bt)  # LRF at the robot origin
    c = person_xy(res, bt)  # (N, 361, P, 2)
    v = c - pose[..., None, :2]
    dist = np.linalg.norm(v, axis=-1)
    bearing = np.arctan2(v[..., 1], v[..., 0]) - (pose[..., 2] + ANGLES)[..., None]
    off = np.abs(np.angle(np.exp(1j * bearing)))
    half = np.arcsin(np.minimum(1.0, res.people.radius_m / dist))
    margin_rad = 0.5 * np.deg2rad(res.cfg.lrf_footprint_deg) + 1e-3
    return np.asarray((off <= half + margin_rad).any(axis=-1))


def test_new_sources_leave_every_older_stream_as_it_was() -> None:
    assert SOURCES[:len(OLD_SOURCES)] == OLD_SOURCES  # appended: old spawn keys unchanged
    assert SOURCES[len(OLD_SOURCES):] == ("map_survey", "people", "scenario")
    base = SimConfig(seed=13, duration_s=10.0)
    on = simulate_detailed("paper_room", base)
    off = simulate_detailed("paper_room", dataclasses.replace(base, map_survey=False, people=0))
    assert on.people.count == 2 and off.people.count == 0
    for a, b in ((on.log.ticks.left, off.log.ticks.left), (on.log.ticks.right, off.log.ticks.right),
                 (on.log.headings.t_us, off.log.headings.t_us),  # the camera does not see people
                 (on.log.headings.rad, off.log.headings.rad),
                 (on.log.headings.arrive_us, off.log.headings.arrive_us),
                 (on.log.scans.t_us, off.log.scans.t_us),
                 (on.log.scans.arrive_us, off.log.scans.arrive_us),
                 (on.scan_beam_t_us, off.scan_beam_t_us),
                 (on.log.truth.x_m, off.log.truth.x_m)):  # type: ignore[union-attr]
        assert np.array_equal(a, b)
    touched = _footprint_touches_a_person(on)
    same = ~touched
    assert same.mean() > 0.7
    # where no person is near the beam, bit for bit the same range and status (same noise,
    # bias, dropout draws); where one is, people really are in the scans
    assert np.array_equal(on.log.scans.range_mm[same], off.log.scans.range_mm[same])
    assert np.array_equal(on.log.scans.status[same], off.log.scans.status[same])
    assert not np.any(on.scan_person & same)  # the simulator's flag agrees with the geometry
    differ = on.log.scans.range_mm != off.log.scans.range_mm
    assert differ[touched].mean() > 0.5 and differ.sum() > 1000


def _arrays(res: SimResult) -> list[np.ndarray]:
    log = res.log
    assert log.truth is not None and log.map_segments is not None
    return [log.ticks.left, log.ticks.right, log.scans.range_mm, log.scans.status, log.scans.t_us,
            log.headings.t_us, log.headings.rad, log.truth.x_m, log.map_segments,
            res.people.xy_m, res.scan_person]


def test_same_seed_same_bytes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from lineloc.logs.mcap_io import write_mcap

    cfg = SimConfig(seed=21, duration_s=8.0)
    a, b = simulate_detailed("hall", cfg), simulate_detailed("hall", cfg)
    for x, y in zip(_arrays(a), _arrays(b), strict=True):
        assert np.array_equal(x, y)
    assert json.dumps(a.log.meta) == json.dumps(b.log.meta)
    write_mcap(tmp_path / "a.mcap", a.log)
    write_mcap(tmp_path / "b.mcap", b.log)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    c = simulate_detailed("hall", dataclasses.replace(cfg, seed=22))
    assert not np.array_equal(a.log.map_segments, c.log.map_segments)
    assert not np.array_equal(a.people.xy_m, c.people.xy_m)


def test_a_person_walks_the_same_whatever_the_number_of_people() -> None:
    one = simulate_detailed("pillar_room", SimConfig(seed=5, duration_s=20.0, people=1))
    three = simulate_detailed("pillar_room", SimConfig(seed=5, duration_s=20.0, people=3))
    assert one.people.count == 1 and three.people.count == 3
    assert np.array_equal(one.people.xy_m[0], three.people.xy_m[0])
    assert not np.array_equal(three.people.xy_m[1], three.people.xy_m[2])


# --------------------------------------------------------------------------------------------
# People
# --------------------------------------------------------------------------------------------


def test_a_person_occludes_at_the_analytic_ray_circle_distance() -> None:
    res = simulate_detailed("paper_room", only(people=2, lrf_motion=True, seed=4,
                                               duration_s=30.0))
    log = res.log
    bt = res.scan_beam_t_us
    pose = res.truth.pose_at(bt)
    n = bt.shape[0]
    c = person_xy(res, bt).reshape(n * 361, -1, 2)
    phi = (pose[..., 2] + ANGLES).ravel()
    o = pose[..., :2].reshape(-1, 2)
    t_person = ray_circle(o, phi, c, res.people.radius_m).min(axis=1).reshape(n, 361)
    t_wall = np.stack([raycast(res.world, pose[j], ANGLES) for j in range(n)])
    want = np.minimum(t_wall, t_person)
    ok = log.scans.status == BEAM_OK
    assert np.array_equal(ok, want * 1000 < 8182.5)
    assert np.max(np.abs(log.scans.range_mm[ok] / 1000.0 - want[ok])) <= QUANT_TOL_M
    occluded = t_person < t_wall - 0.05  # a person well in front of the wall
    assert occluded.sum() > 1000
    assert np.all(log.scans.range_mm[occluded] / 1000.0 < t_wall[occluded] - 0.049)
    assert np.array_equal(res.scan_person, t_person < t_wall)  # the simulator's own flag


def test_people_with_mixed_pixels_blend_at_their_edges() -> None:
    res = simulate_detailed("pillar_room", only(people=2, lrf_mixed_pixels=True, seed=6,
                                                duration_s=20.0))
    edge = res.scan_mixed & _footprint_touches_a_person(res)
    assert edge.sum() > 50  # a person's outline is a depth edge for the beam footprint
    fine = np.deg2rad(np.linspace(-0.2, 0.2, 41))  # across the 0.4 deg footprint
    r_m = res.log.scans.range_mm / 1000.0
    for j, i in np.argwhere(edge)[::5]:
        pose = res.truth.pose_at(res.scan_beam_t_us[j, i])
        c = np.repeat(person_xy(res, res.scan_beam_t_us[j, i])[None], fine.shape[0], axis=0)
        phi = pose[2] + ANGLES[i] + fine
        t_p = ray_circle(np.repeat(pose[None, :2], fine.shape[0], axis=0), phi, c,
                         res.people.radius_m).min(axis=1)
        r = np.minimum(raycast(res.world, pose, ANGLES[i] + fine), t_p)
        assert np.any(t_p < np.inf) and np.ptp(r) > 0.05  # a person in part of the footprint
        assert r.min() - 0.001 <= r_m[j, i] <= r.max() + 0.001  # a blend of the two surfaces


@pytest.mark.parametrize("name", WORLDS)
def test_people_walk_in_free_space_and_out_of_the_robots_way(name: str) -> None:
    res = simulate_detailed(name, SimConfig(seed=2))
    ppl, cfg = res.people, res.cfg
    assert ppl.count == 2
    assert np.all(np.diff(ppl.t_us) == 10_000)
    dt_s = 0.01
    rob = res.truth.pose_at(ppl.t_us)[:, :2]
    walls = res.map_true
    v_robot_max_m_s = 0.5
    for i in range(ppl.count):
        xy = ppl.xy_m[i]
        d_wall = wall_distance(xy, walls)
        assert d_wall.min() >= cfg.people_radius_m + 0.1 - 1e-9  # the circle never meets a wall
        assert not crosses_a_wall(xy[:-1], xy[1:], walls).any()
        step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        assert step.max() <= cfg.people_speed_m_s * dt_s + 1e-9
        assert step.sum() > 10.0  # they really walk about
        d_rob = np.linalg.norm(xy - rob, axis=1)
        # never on the robot: at most one robot step inside the keep-off distance
        assert d_rob.min() >= cfg.people_keep_off_m - v_robot_max_m_s * dt_s
    if name == "paper_room":  # inside the arena with the robot, never behind its plates
        assert np.all((ppl.xy_m > 0.0) & (ppl.xy_m < np.array([4.8, 3.6]))), name
    meta = res.log.meta["people"]
    assert meta["count"] == 2 and meta["radius_m"] == 0.2 and meta["speed_m_s"] == 0.8
    assert meta["min_robot_distance_m"] == pytest.approx(
        np.linalg.norm(ppl.xy_m - rob[None], axis=-1).min())
    assert meta["beams_on_people"] == int(res.scan_person.sum()) > 0


# --------------------------------------------------------------------------------------------
# The hall
# --------------------------------------------------------------------------------------------


def test_hall_is_large_open_and_driven_clear_of_everything() -> None:
    world = get_world("hall")
    assert "hall" in WORLDS and not world.closed and world.trajectory == "hall_loop"
    pts = world.segments.reshape(-1, 2)
    assert np.allclose(pts.min(axis=0), [0.0, 0.0]) and np.allclose(pts.max(axis=0), [16.0, 10.0])
    res = simulate_detailed("hall", SimConfig(seed=1))
    tr = res.truth
    xy = np.stack([tr.x_m, tr.y_m], axis=1)  # every 1 ms node of the fine-grid truth
    clearance_m = 0.3
    assert wall_distance(xy, res.map_true).min() > clearance_m
    assert np.abs(tr.v_m_s).max() <= 0.5 + 1e-9
    log = res.log
    assert log.truth is not None
    path_m = np.sum(np.hypot(np.diff(log.truth.x_m), np.diff(log.truth.y_m)))
    assert path_m > 25.0
    # the loop spans most of the hall
    assert np.ptp(log.truth.x_m) > 11.0 and np.ptp(log.truth.y_m) > 4.5
    # beyond the LMS 221's reach: no return, and plenty of such beams in a hall
    far = (res.scan_true_m > MAX_RANGE_M + 0.1) & ~res.scan_mixed
    assert far.mean() > 0.05
    assert np.all(log.scans.status[far] != BEAM_OK)


# --------------------------------------------------------------------------------------------
# The firmware-in-the-loop plant streams the same people
# --------------------------------------------------------------------------------------------


def test_plant_scans_see_the_same_people() -> None:
    sim = simulate_detailed("paper_room", only(people=2, lrf_motion=True, seed=7,
                                               duration_s=4.0))
    t = step_times(sim)
    src = scan_source(sim, int(t[-1]))
    for n, j in src.kept.items():  # the kept scans are the simulator's own
        assert np.array_equal(src.words[n], np.where(sim.log.scans.status[j] == BEAM_OK,
                                                     sim.log.scans.range_mm[j], 0x1FF7))
    extra = sorted(n for n in src.words if n not in src.kept and n >= 0)
    assert len(extra) > 2 * len(src.kept)
    off_us = np.asarray(sim.scan_beam_t_us[0] - sim.scan_beam_t_us[0, 0], dtype=float)
    n0 = int(sim.scan_index[0])
    t0 = float(sim.scan_beam_t_us[0, 0])
    n_on_person = 0
    for n in extra:  # superseded scans: the true walls and the people at each beam's time
        bt = np.round(t0 + (n - n0) * src.period_us + off_us).astype(np.int64)
        bt = np.clip(bt, sim.truth.t0_us, None)
        pose = sim.truth.pose_at(bt)
        o, phi = pose[:, :2], pose[:, 2] + ANGLES
        tp = ray_circle(o, phi, person_xy(sim, bt), sim.people.radius_m).min(axis=1)
        want = np.minimum(raycast(sim.world, pose, ANGLES), tp)
        w = src.words[n]
        ok = w < 0x1FF7
        assert np.array_equal(ok, want * 1000 < 8182.5), n
        assert np.max(np.abs(w[ok] / 1000.0 - want[ok])) <= QUANT_TOL_M + 1e-6, n
        n_on_person += int((tp < want + 1e-12).sum())
    assert n_on_person > 100
