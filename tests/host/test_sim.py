"""The simulator (lineloc.sim) against independent ground truth: ray casts, true wheel travel,
sweep timing, camera statistics, determinism, world geometry."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest

from lineloc.logs.model import RunLog
from lineloc.sim import WORLDS, SimConfig, World, get_world, raycast, simulate, simulate_detailed
from lineloc.sim import lrf as lrf_mod
from lineloc.sim.camera import wrap_pi
from lineloc.sim.scenario import ERROR_COUNTS, ERROR_TOGGLES

BEAM_OK, BEAM_NO_RETURN = 0, 1
ANGLES = -np.pi / 2 + np.pi / 360 * np.arange(361)
M_PER_TICK = np.pi * 0.10 / 2048
MAX_RANGE_M = 8.183


def only(**on: object) -> SimConfig:
    """Every error source off (no people either) except the ones named (with their figures)."""
    kw: dict[str, object] = {k: False for k in ERROR_TOGGLES}
    kw.update({k: 0 for k in ERROR_COUNTS})
    kw.update(on)
    return SimConfig(**kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def ideal() -> object:
    return simulate_detailed("paper_room", SimConfig(seed=3, ideal=True))


@pytest.fixture(scope="module")
def real() -> object:
    return simulate_detailed("paper_room", SimConfig(seed=3))


def _signed_diff(raw: np.ndarray) -> np.ndarray:
    d = (raw[1:].astype(np.int64) - raw[:-1].astype(np.int64)) % (1 << 32)
    return np.where(d >= 1 << 31, d - (1 << 32), d)


def _wall_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    a, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    t = np.clip(((p[:, None, :] - a[None]) * e[None]).sum(-1) / (e * e).sum(-1)[None], 0.0, 1.0)
    q = a[None] + t[..., None] * e[None]
    return np.linalg.norm(p[:, None, :] - q, axis=-1).min(axis=1)


# --------------------------------------------------------------------------------------------
# API, log shape, meta
# --------------------------------------------------------------------------------------------


def test_log_shape_and_meta_json(real: object) -> None:
    log = real.log  # type: ignore[attr-defined]
    assert isinstance(log, RunLog)
    n = 700
    assert log.ticks.t_us.shape == (n + 1,) and log.ticks.left.dtype == np.uint32
    assert np.all(np.diff(log.ticks.t_us) == 100_000)
    assert log.scans.range_mm.shape == (n, 361) and log.scans.range_mm.dtype == np.uint16
    assert log.scans.status.dtype == np.uint8 and log.scans.n_beams == 361
    assert log.scans.start_angle_rad == pytest.approx(-np.pi / 2)
    assert log.scans.increment_rad == pytest.approx(np.pi / 360)
    assert log.truth is not None and len(log.truth) == n + 1
    assert log.map_segments is not None and log.map_segments.shape[1] == 4
    text = json.dumps(log.meta)  # JSON-serialisable as it is
    meta = json.loads(text)
    assert meta["sim_config"] == dataclasses.asdict(SimConfig(seed=3))
    assert meta["world"]["name"] == "paper_room"
    assert meta["lrf"]["scans_superseded"] == meta["lrf"]["scans_streamed"] - n


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown world"):
        simulate("nowhere")
    with pytest.raises(ValueError, match="unknown trajectory"):
        simulate("paper_room", SimConfig(trajectory="spiral", duration_s=1.0))
    with pytest.raises(ValueError, match="duration_s"):
        simulate("paper_room", SimConfig(duration_s=float("nan")))
    with pytest.raises(ValueError, match="lrf_p_no_return"):
        simulate("paper_room", SimConfig(lrf_p_no_return=1.5))
    with pytest.raises(ValueError, match="substep_s"):
        simulate("paper_room", SimConfig(substep_s=0.0007))
    with pytest.raises(ValueError):
        raycast(get_world("paper_room"), np.zeros((2, 3)), ANGLES)


def test_raycast_known_geometry() -> None:
    box = np.array([[-1.0, -2.0, 3.0, -2.0], [3.0, -2.0, 3.0, 1.0], [3.0, 1.0, -1.0, 1.0],
                    [-1.0, 1.0, -1.0, -2.0]])
    r = raycast(box, (0.0, 0.0, 0.0), np.array([0.0, np.pi / 2, np.pi, -np.pi / 2, np.pi / 4]))
    assert r == pytest.approx([3.0, 1.0, 1.0, 2.0, np.sqrt(2.0)], abs=1e-12)
    assert np.isinf(raycast(box, (0.0, 0.0, 0.0), np.array([0.0]), max_range_m=2.5))[0]
    assert np.isinf(raycast(box[:1], (0.0, 0.0, 0.0), np.array([np.pi / 2])))[0]


# --------------------------------------------------------------------------------------------
# LRF
# --------------------------------------------------------------------------------------------


def test_ideal_scans_match_raycast_at_stamped_pose(ideal: object) -> None:
    res = ideal
    log = res.log  # type: ignore[attr-defined]
    quant_tol_mm = 0.5 + 1e-6
    n_ok = 0
    for j in range(0, log.scans.t_us.shape[0], 7):
        pose = res.truth.pose_at(log.scans.t_us[j])  # type: ignore[attr-defined]
        r = raycast(res.world, pose, ANGLES, MAX_RANGE_M)  # type: ignore[attr-defined]
        ok = log.scans.status[j] == BEAM_OK
        assert np.array_equal(ok, np.isfinite(r) & (r * 1000 < 8182.5))
        err_mm = log.scans.range_mm[j][ok] - r[ok] * 1000.0
        assert np.max(np.abs(err_mm)) <= quant_tol_mm
        n_ok += int(ok.sum())
    assert n_ok > 30_000


def test_realistic_range_error_statistics(real: object) -> None:
    res = real
    log = res.log  # type: ignore[attr-defined]
    ok = (log.scans.status == BEAM_OK) & ~res.scan_mixed  # type: ignore[attr-defined]
    true_m = res.scan_true_m[ok]  # type: ignore[attr-defined]
    ang = np.broadcast_to(ANGLES, ok.shape)[ok]
    err_m = log.scans.range_mm[ok] / 1000.0 - true_m
    sys_m = res.lrf_sys.error_m(true_m, ang)  # type: ignore[attr-defined]
    resid_m = err_m - sys_m
    mean_tol_m = 0.0003
    std_tol_m = 0.0002
    assert abs(np.mean(err_m) - np.mean(sys_m)) < mean_tol_m  # mean error = the device bias
    assert abs(np.mean(resid_m)) < mean_tol_m
    assert abs(np.std(resid_m) - 0.010) < std_tol_m  # the configured 1 sigma (10 mm)
    assert np.max(np.abs(sys_m)) <= 0.035  # the data-sheet bound
    assert abs(np.mean(sys_m)) > 0.001  # a real device has a noticeable bias


def test_systematic_error_alone_is_the_device_function() -> None:
    res = simulate_detailed("paper_room", only(lrf_bias=True, duration_s=10.0, seed=5))
    log = res.log
    ok = log.scans.status == BEAM_OK
    true_m = res.scan_true_m[ok]
    sys_m = res.lrf_sys.error_m(true_m, np.broadcast_to(ANGLES, ok.shape)[ok])
    quant_tol_m = 0.0005 + 1e-9
    assert np.max(np.abs(log.scans.range_mm[ok] / 1000.0 - true_m - sys_m)) <= quant_tol_m
    bound_m = 0.035
    r = np.linspace(0.0, 8.2, 200)[:, None]
    for seed in range(20):  # the bound holds for any device the seed draws
        sys_err = lrf_mod.Systematic.draw(np.random.default_rng(seed), bound_m)
        assert np.max(np.abs(sys_err.error_m(r, ANGLES[None, :]))) <= bound_m + 1e-12


def test_mixed_pixels_only_at_depth_edges() -> None:
    res = simulate_detailed("paper_room", only(lrf_mixed_pixels=True, seed=2, duration_s=30.0))
    log = res.log
    fine = np.deg2rad(np.linspace(-0.25, 0.25, 51))  # finer than the 0.4 deg footprint
    edge_jump_m = 0.05
    off_tol_m = 0.02
    n_mixed = 0
    for j in range(log.scans.t_us.shape[0]):
        meas_m = log.scans.range_mm[j] / 1000.0
        dev = np.abs(meas_m - res.scan_true_m[j])
        for i in np.flatnonzero(dev > off_tol_m):
            pose = res.truth.pose_at(res.scan_beam_t_us[j, i])
            r = raycast(res.world, pose, ANGLES[i] + fine)
            assert np.nanmax(np.abs(np.diff(r))) > edge_jump_m or not np.isfinite(r).all(), (j, i)
            fr = r[np.isfinite(r)]
            assert fr.min() - 0.001 <= meas_m[i] <= fr.max() + 0.001  # between the surfaces
            n_mixed += 1
    assert n_mixed > 100  # the plate joints make depth edges in most scans


def test_beyond_max_range_is_no_return() -> None:
    segs = np.array([[-2.0, -2.0, 12.0, -2.0], [12.0, -2.0, 12.0, 5.0], [12.0, 5.0, -2.0, 5.0],
                     [-2.0, 5.0, -2.0, -2.0]])
    hall = World("empty_hall", segs, (1.2, 0.7, 0.0), "paper_loop", "14 m x 7 m hall", False, {})
    for cfg in (SimConfig(seed=1, ideal=True, duration_s=20.0),
                SimConfig(seed=1, duration_s=20.0)):
        res = simulate_detailed(hall, cfg)
        st = res.log.scans.status
        true_m = res.scan_true_m
        # beyond the reach even with bias and noise (and no person at the footprint's edge)
        far = (true_m > MAX_RANGE_M + 0.1) & ~res.scan_mixed
        assert far.sum() > 1000
        assert np.all(st[far] != BEAM_OK)
        assert np.mean(st[far] == BEAM_NO_RETURN) > 0.99  # the rest: the rare dazzle codes
        assert np.all(res.log.scans.range_mm[st != BEAM_OK] == 0)
        assert np.all(res.log.scans.range_mm[st == BEAM_OK] <= 8182)


def test_interlaced_sweeps_while_turning() -> None:
    # The corridor script turns on the spot at 0.6 rad/s: one sweep later the robot has turned
    # 8 mrad. Fit one time to the even beams and one to the odd beams.
    res = simulate_detailed("l_corridor", only(lrf_motion=True, seed=1, duration_s=50.0))
    log = res.log
    w_scan = np.abs(res.truth.omega_rad_s[res.truth._index(log.scans.t_us)[0]])
    j = int(np.argmax(w_scan))
    assert w_scan[j] > 0.5
    meas_m = log.scans.range_mm[j] / 1000.0
    ok = log.scans.status[j] == BEAM_OK
    t_grid = log.scans.t_us[j] + np.arange(-40_000, 10_001, 250)
    best_t = []
    best_rms = []
    for sel in (ok & (np.arange(361) % 2 == 0), ok & (np.arange(361) % 2 == 1), ok):
        rms = [np.sqrt(np.mean((raycast(res.world, res.truth.pose_at(t), ANGLES[sel])
                                - meas_m[sel]) ** 2)) for t in t_grid]
        best_t.append(int(t_grid[int(np.argmin(rms))]))
        best_rms.append(float(np.min(rms)))
    best = best_t[:2]
    assert best_rms[2] > 3 * max(best_rms[:2])  # no single pose explains both sweeps
    sweep_tol_us = 1000
    assert abs((best[1] - best[0]) - 1e6 / 75) < sweep_tol_us
    # and each beam matches the pose at its own time
    r_own = raycast(res.world, res.truth.pose_at(res.scan_beam_t_us[j]), ANGLES)
    assert np.max(np.abs(r_own[ok] - meas_m[ok])) <= 0.0005 + 2e-6


def test_scan_selection_and_timing(real: object) -> None:
    log = real.log  # type: ignore[attr-defined]
    meta = log.meta["lrf"]
    t_cyc = log.ticks.t_us
    arr = log.scans.arrive_us
    assert np.all(arr > t_cyc[:-1]) and np.all(arr <= t_cyc[1:])  # newest in (t_{k-1}, t_k]
    assert np.all(arr - log.scans.t_us == 30_000)  # stamped with the nominal latency
    assert meta["telegram_s"] == pytest.approx(732 * 10 / 500_000)
    assert meta["scans_superseded"] > 2 * len(arr)  # 3.75 scans arrive per 100 ms cycle
    # the stamp is later than the true mid-scan time by ~1.3 ms + mean jitter (0.25 ms)
    mismatch_tol_s = 0.0003
    assert meta["stamp_minus_true_mid_mean_s"] == pytest.approx(
        meta["true_latency_mid_to_arrival_s"] - 0.030 + 0.00025, abs=mismatch_tol_s)
    first_last = real.scan_beam_t_us.max(axis=1) - real.scan_beam_t_us.min(axis=1)  # type: ignore
    # beam 0 (first sweep) to beam 359 (second sweep, 179.5 deg): 13.33 ms + 179.5/360 of 13.33
    assert np.all(np.abs(first_last - (1e6 / 75) * (1 + 179.5 / 360)) <= 1)


# --------------------------------------------------------------------------------------------
# Encoders
# --------------------------------------------------------------------------------------------


def test_ideal_ticks_follow_true_wheel_travel(ideal: object) -> None:
    log = ideal.log  # type: ignore[attr-defined]
    travel = ideal.wheel_travel_m  # type: ignore[attr-defined]
    for col, raw in enumerate((log.ticks.left, log.ticks.right)):
        counted_m = np.concatenate([[0], np.cumsum(_signed_diff(raw))]) * M_PER_TICK
        true_m = travel[:, col] - travel[0, col]
        assert np.max(np.abs(counted_m - true_m)) < M_PER_TICK  # less than one tick
        assert true_m[-1] > 15.0  # the run covers ~20 m
        # against the power-on offset: the counter is the floor of the true angle in ticks
        offset = (SimConfig().enc_offset_left, SimConfig().enc_offset_right)[col]
        absolute = (raw.astype(np.int64) - offset) % (1 << 32)
        absolute = np.where(absolute >= 1 << 31, absolute - (1 << 32), absolute)
        frac_ticks = absolute - travel[:, col] / M_PER_TICK
        assert np.all(frac_ticks <= 1e-9) and np.all(frac_ticks > -1.0)
    left64 = log.ticks.left.astype(np.int64)
    assert np.any(np.diff(left64) < -(1 << 31))  # the left counter wrapped past 2^32


def test_radius_error_shows_with_sign_and_size() -> None:
    res = simulate_detailed("paper_room", only(wheel_errors=True, seed=4))
    log = res.log
    for col, raw, err in ((0, log.ticks.left, 0.003), (1, log.ticks.right, -0.002)):
        counted_m = np.sum(_signed_diff(raw)) * M_PER_TICK
        true_m = res.wheel_travel_m[-1, col] - res.wheel_travel_m[0, col]
        scale_tol = 2e-5
        # a larger wheel turns less for the same ground travel: the firmware under-counts
        assert counted_m / true_m - 1.0 == pytest.approx(1.0 / (1.0 + err) - 1.0, abs=scale_tol)
    assert log.meta["robot"]["track_true_m"] == pytest.approx(0.603)


def test_slip_is_a_random_walk_of_the_configured_size() -> None:
    res = simulate_detailed("paper_room", only(wheel_slip=True, seed=6, duration_s=70.0))
    log = res.log
    sigma = 0.002
    num = 0.0
    den = 0.0
    for col, raw in enumerate((log.ticks.left, log.ticks.right)):
        inc_m = _signed_diff(raw) * M_PER_TICK - np.diff(res.wheel_travel_m[:, col])
        ds = np.abs(np.diff(res.wheel_travel_m[:, col]))
        num += float(np.sum(inc_m**2))
        den += float(np.sum(sigma**2 * ds + M_PER_TICK**2 / 6.0))  # slip + floor quantization
    ratio_tol = 0.15
    assert abs(num / den - 1.0) < ratio_tol


# --------------------------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------------------------


def test_camera_noise_latency_quantization() -> None:
    res = simulate_detailed("paper_room", only(camera_noise=True, camera_jitter=True, seed=7,
                                               duration_s=200.0))
    h = res.log.headings
    truth = res.truth.pose_at(h.t_us)[:, 2]
    err = wrap_pi(h.rad - truth)
    var_tol_rad2 = 0.005  # about 4 standard errors at 1000 frames
    assert np.var(err) == pytest.approx(0.0265, abs=var_tol_rad2)
    assert abs(np.mean(err)) < 0.02
    lat_us = h.arrive_us - h.t_us
    assert lat_us.min() >= 40_000 and lat_us.max() <= 44_000
    assert np.mean(lat_us) == pytest.approx(42_000, abs=300)
    assert np.all(np.diff(h.t_us) == 200_000)  # 5 Hz, no frame lost
    assert np.any((h.t_us - res.log.ticks.t_us[0]) % 100_000 != 0)  # not on the cycle grid
    assert np.allclose(h.rad * 1e4, np.round(h.rad * 1e4), atol=1e-6)  # CAN scale 0.0001 rad
    assert np.all(h.var_rad2 == pytest.approx(0.0265))
    assert np.all(np.abs(h.rad) <= 3.1416 + 1e-9)


def test_camera_ideal_is_exact_up_to_quantization(ideal: object) -> None:
    h = ideal.log.headings  # type: ignore[attr-defined]
    truth = ideal.truth.pose_at(h.t_us)[:, 2]  # type: ignore[attr-defined]
    assert np.max(np.abs(wrap_pi(h.rad - truth))) <= 0.5e-4 + 1e-9
    assert np.all(h.arrive_us - h.t_us == 40_000)
    cap = ideal.camera_capture_us  # type: ignore[attr-defined]
    t_end = ideal.log.ticks.t_us[-1]  # type: ignore[attr-defined]
    assert np.array_equal(h.t_us, cap[cap + 40_000 <= t_end])  # no frame lost


def test_camera_dropouts() -> None:
    n_frames_min = 900
    single = simulate_detailed("paper_room", only(camera_dropouts=True, camera_p_burst=0.0,
                                                  seed=8, duration_s=200.0))
    lost = single.camera_lost
    assert lost.shape[0] >= n_frames_min
    rate_tol = 3 * np.sqrt(0.03 * 0.97 / lost.shape[0])
    assert np.mean(lost) == pytest.approx(0.03, abs=rate_tol)
    bursty = simulate_detailed("paper_room", only(camera_dropouts=True, camera_p_drop=0.0,
                                                  camera_p_burst=0.02, seed=8, duration_s=200.0))
    lb = bursty.camera_lost.astype(int)
    starts = np.flatnonzero(np.diff(np.concatenate([[0], lb])) == 1)
    assert len(starts) >= 5
    mean_len = lb.sum() / len(starts)
    assert 4.0 < mean_len < 16.0  # geometric, mean 8 frames
    default = simulate("paper_room", SimConfig(seed=8, duration_s=200.0))
    frac = 1.0 - len(default.headings.t_us) / lost.shape[0]
    assert 0.03 < frac < 0.3


# --------------------------------------------------------------------------------------------
# Determinism and independent streams
# --------------------------------------------------------------------------------------------


def _arrays(log: RunLog) -> list[np.ndarray]:
    assert log.truth is not None
    return [log.ticks.left, log.ticks.right, log.scans.range_mm, log.scans.status,
            log.scans.t_us, log.scans.arrive_us, log.headings.t_us, log.headings.rad,
            log.truth.x_m]


def test_same_seed_same_run_other_seed_other_run() -> None:
    cfg = SimConfig(seed=11, duration_s=10.0)
    a, b = simulate("paper_room", cfg), simulate("paper_room", cfg)
    for x, y in zip(_arrays(a), _arrays(b), strict=True):
        assert np.array_equal(x, y)
    c = simulate("paper_room", dataclasses.replace(cfg, seed=12))
    assert not np.array_equal(a.scans.range_mm, c.scans.range_mm)
    assert not np.array_equal(a.ticks.left, c.ticks.left)
    assert not np.array_equal(a.headings.rad, c.headings.rad)


def test_toggling_one_source_leaves_the_others() -> None:
    base = SimConfig(seed=13, duration_s=10.0)
    ref = simulate_detailed("paper_room", base)
    no_cam = simulate("paper_room", dataclasses.replace(base, camera_noise=False))
    assert np.array_equal(no_cam.scans.range_mm, ref.log.scans.range_mm)
    assert np.array_equal(no_cam.ticks.left, ref.log.ticks.left)
    assert np.array_equal(no_cam.headings.t_us, ref.log.headings.t_us)  # same dropouts
    no_noise = simulate("paper_room", dataclasses.replace(base, lrf_noise=False))
    assert np.array_equal(no_noise.scans.status, ref.log.scans.status)  # same dropouts
    assert np.array_equal(no_noise.headings.rad, ref.log.headings.rad)
    assert np.array_equal(no_noise.ticks.right, ref.log.ticks.right)
    assert not np.array_equal(no_noise.scans.range_mm, ref.log.scans.range_mm)
    no_slip = simulate("paper_room", dataclasses.replace(base, wheel_slip=False))
    assert np.array_equal(no_slip.scans.range_mm, ref.log.scans.range_mm)
    no_bias = simulate_detailed("paper_room", dataclasses.replace(base, lrf_bias=False))
    ok = (ref.log.scans.status == BEAM_OK) & ~ref.scan_mixed
    diff_m = (ref.log.scans.range_mm[ok].astype(float) - no_bias.log.scans.range_mm[ok]) / 1000
    sys_m = ref.lrf_sys.error_m(ref.scan_true_m[ok], np.broadcast_to(ANGLES, ok.shape)[ok])
    sys_tol_m = 0.001 + 1e-9  # two roundings to the millimetre
    assert np.max(np.abs(diff_m - sys_m)) < sys_tol_m  # same noise, only the bias added


# --------------------------------------------------------------------------------------------
# Worlds
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", WORLDS)
def test_world_closed_and_trajectory_in_free_space(name: str) -> None:
    world = get_world(name)
    res = simulate_detailed(name, SimConfig(seed=1))
    tr = res.log.truth
    assert tr is not None
    ang = np.linspace(-np.pi, np.pi, 3600, endpoint=False)
    n_open = 0
    for k in range(0, len(tr), 25):  # from the start pose and along the run
        r = raycast(world, (tr.x_m[k], tr.y_m[k], 0.0), ang, MAX_RANGE_M)
        assert np.all(np.isfinite(r)) or not world.closed, (name, k)
        n_open += int(np.count_nonzero(~np.isfinite(r)))
    assert (n_open == 0) == world.closed  # `closed` is honest both ways
    clearance_m = 0.35
    d = _wall_distance(np.stack([tr.x_m, tr.y_m], axis=1), world.segments)
    assert d.min() > clearance_m
    assert (tr.x_m[0], tr.y_m[0], tr.theta_rad[0]) == pytest.approx(world.start_pose)
    path_m = np.sum(np.hypot(np.diff(tr.x_m), np.diff(tr.y_m)))
    assert path_m > 12.0  # the robot really drives


def test_runtime_70_s(capsys: pytest.CaptureFixture[str]) -> None:
    t = time.perf_counter()
    log = simulate("paper_room", SimConfig(seed=1))
    dt = time.perf_counter() - t
    assert log.scans.range_mm.shape[0] == 700
    times = {}
    for name in WORLDS:  # the other worlds' times, quoted in docs/sim.md "Runtime"
        if name != "paper_room":
            t = time.perf_counter()
            simulate(name, SimConfig(seed=1))
            times[name] = time.perf_counter() - t
    with capsys.disabled():
        print(f"\nsimulate('paper_room', 70 s): {dt:.2f} s; "
              + ", ".join(f"{k}: {v:.2f} s" for k, v in times.items()))
