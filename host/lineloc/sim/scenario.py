"""The simulator's front door: SimConfig and simulate().

One run: the robot drives a scripted trajectory through a world; the simulator produces exactly
what the firmware would see (encoder counters at each cycle, the LMS scans the firmware would use,
camera headings as decoded from CAN) plus the ground truth, as a lineloc.logs.model.RunLog.

Randomness: one numpy SeedSequence per run, one child stream per error source (SOURCES, in a
fixed order; new sources are appended, so the older streams keep their spawn keys and draws).
Every stream draws the same amount whatever the toggles say, so switching one error source on or
off leaves the draws of all the others unchanged. (The people stream draws as many waypoints as
the walk needs; it feeds nothing else.)

The world is less than ideal the way a building is: the map given to the robot (log.map_segments)
is a survey of the walls, each wall off by a small shift and rotation (map_survey), while the LRF
sees the true walls; and people walk about (people), seen by the LRF only.

Scenarios for the integrity monitor and the global localization (lineloc.sim.kidnap): a kidnap
(the robot carried elsewhere, standing or driving), a power-on at an unknown pose (the robot is not
told where it starts, or starts at a drawn pose), a door that the map has shut but is open.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lineloc.logs.model import Headings, Poses, RunLog, Scans, Ticks
from lineloc.sim import camera as cam
from lineloc.sim import lrf
from lineloc.sim.kidnap import MAX_TRIES as SCENARIO_TRIES
from lineloc.sim.kidnap import Carry, compose, plan_kidnap, random_start, relative
from lineloc.sim.people import PEOPLE_DT_US, People, simulate_people
from lineloc.sim.robot import (
    TRAJECTORIES,
    Truth,
    cut_legs,
    encoder_counts,
    integrate,
    script_legs,
)
from lineloc.sim.worlds import World, door_open_world, get_world

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

SIM_VERSION = 3  # 2: surveyed map, people, the hall; 3: kidnaps, unknown starts, doors, sym_room
SOURCES: tuple[str, ...] = ("lrf_device", "lrf_noise", "lrf_dropout", "lrf_timing", "wheel_slip",
                            "camera_noise", "camera_dropout", "camera_timing", "map_survey",
                            "people", "scenario")
# The toggles `ideal` switches off (everything random or not-as-nominal). Quantization stays.
ERROR_TOGGLES: tuple[str, ...] = ("wheel_errors", "wheel_slip", "lrf_bias", "lrf_noise",
                                  "lrf_dropouts", "lrf_mixed_pixels", "lrf_motion",
                                  "lrf_arrive_jitter", "camera_noise", "camera_dropouts",
                                  "camera_jitter", "map_survey")
# Counts `ideal` sets to 0.
ERROR_COUNTS: tuple[str, ...] = ("people",)
MAX_PEOPLE = 20


@dataclass(frozen=True)
class SimConfig:
    """Everything a run depends on (with the world's name). All fields JSON-serialisable."""

    # --- run ---
    seed: int = 0  # root of the SeedSequence
    duration_s: float = 70.0  # simulated time from cycle 0 to the last cycle, s
    ts_s: float = 0.1  # localizer cycle period Ts, s (the paper's 100 ms)
    trajectory: str = "auto"  # one of robot.TRAJECTORIES; "auto" = the world's own
    ideal: bool = False  # True: every error source below off (quantization stays)
    t0_s: float = 1.0  # robot clock at cycle 0, s (keeps every time stamp positive)
    substep_s: float = 0.001  # ground-truth integration step, s (must divide ts_s)
    blend_s: float = 1.0  # raised-cosine ramp between trajectory legs, s
    lead_in_s: float = 1.0  # robot at rest after cycle 0 before the script starts, s
    # --- robot, nominal geometry (what the firmware is configured with; docs/config.md) ---
    wheel_diameter_m: float = 0.10
    track_m: float = 0.60
    ticks_per_rev: int = 2048  # 512-line quadrature encoder counted x4
    counter_bits: int = 32
    left_sign: int = 1  # counter direction for forward travel
    right_sign: int = 1
    enc_offset_left: int = 2**32 - 40_000  # counter at power-on: wraps after ~6 m forward
    enc_offset_right: int = 0x7FFF_0000  # crosses the signed 2^31 boundary after ~10 m
    # --- robot errors ---
    wheel_errors: bool = True  # true radii and track differ from nominal
    wheel_radius_err_left: float = 0.003  # R_true / R_nominal - 1 (left wheel +0.3 %)
    wheel_radius_err_right: float = -0.002  # (right wheel -0.2 %)
    track_err: float = 0.005  # effective track / nominal - 1 (+0.5 %: contact patches)
    wheel_slip: bool = True  # random slip: a random walk in travel, per wheel
    slip_sigma_m_per_sqrt_m: float = 0.002  # 1 sigma of the slip after 1 m of wheel travel
    # --- LRF (SICK LMS 221, mm mode, 180 deg / 0.5 deg) ---
    lrf_mount_x_m: float = 0.0  # LRF origin in the robot frame
    lrf_mount_y_m: float = 0.0
    lrf_mount_yaw_rad: float = 0.0
    lrf_max_range_m: float = 8.183  # mm mode: 8183 mm and beyond come as the "> max" code
    lrf_bias: bool = True  # per-device systematic error, fixed for a run
    lrf_sys_max_m: float = 0.035  # its bound: LMS 211/221/291 mm mode +-35 mm (LMS 200: 15)
    lrf_noise: bool = True  # statistical error per beam
    lrf_sigma_m: float = 0.010  # 1 sigma: LMS 211/221/291 mm mode 10 mm (LMS 200: 5 mm)
    lrf_dropouts: bool = True  # random missing returns
    lrf_p_no_return: float = 0.002  # per beam -> LLOC_BEAM_NO_RETURN
    lrf_p_dazzle: float = 0.0002  # per beam -> LLOC_BEAM_DAZZLE
    lrf_mixed_pixels: bool = True  # footprint straddling a depth edge returns a blend
    lrf_footprint_deg: float = 0.4  # full beam footprint angle, deg (our assumption)
    lrf_mixed_sub_rays: int = 5  # rays cast across the footprint
    lrf_mixed_edge_m: float = 0.05  # sub-ray spread that counts as a depth edge, m
    lrf_motion: bool = True  # each beam from the pose at its own time (interlaced sweeps)
    lrf_baud: int = 500_000  # RS-422 link
    lrf_phase_s: float = 0.0123  # start of the first sweep after cycle 0 (mod one scan), s
    lrf_latency_nominal_s: float = 0.030  # firmware's configured arrival-to-scan-time latency, s
    lrf_arrive_jitter: bool = True  # reception time jitter (UART idle interrupt, scheduling)
    lrf_arrive_jitter_s: float = 0.0005  # uniform in [0, this], s
    # --- camera (omni-directional heading over CAN) ---
    camera_rate_hz: float = 5.0  # frame rate, its own clock (not synchronised to the cycle)
    camera_phase_s: float = 0.037  # first capture after cycle 0, s
    camera_latency_s: float = 0.040  # capture to CAN reception, s
    camera_noise: bool = True
    camera_var_rad2: float = 0.0265  # the paper's heading variance
    camera_dropouts: bool = True
    camera_p_drop: float = 0.03  # independent frame loss per frame
    camera_p_burst: float = 0.01  # per frame: a burst of losses starts
    camera_burst_mean_frames: float = 8.0  # mean burst length, frames
    camera_jitter: bool = True
    camera_jitter_s: float = 0.004  # extra latency uniform in [0, this], s
    # --- the map given to the robot: a survey of the walls, never exact ---
    map_survey: bool = True  # log.map_segments = the walls, each off by a survey error
    map_shift_max_m: float = 0.02  # each wall shifted along its normal by U(-this, +this), m
    map_rot_max_deg: float = 0.3  # each wall turned about its midpoint by U(-this, +this), deg
    # --- people walking about (seen by the LRF, not by the camera) ---
    people: int = 2  # number of pedestrians (ideal: 0)
    people_speed_m_s: float = 0.8  # walking speed
    people_radius_m: float = 0.2  # a person is a circle of this radius to the LRF
    people_keep_off_m: float = 0.45  # a person waits / steps aside within this of the robot
    # --- scenarios (lineloc.sim.kidnap; not error sources: `ideal` leaves them as they are) ---
    kidnap_t_s: float = -1.0  # < 0: none; else the robot is carried off at this time after cycle 0
    kidnap_dist_m: float = 1.0  # how far it is carried
    kidnap_turn_deg: float = 90.0  # and turned, CCW (signed)
    kidnap_dir_deg: float | None = None  # direction of the carry (world); None: the first valid
    kidnap_random: bool = False  # distance, turn and direction drawn (stream "scenario")
    kidnap_driving: bool = False  # False: it stops before, stands after; True: drives on
    kidnap_rest_s: float = 1.0  # standing: its script is cut this long before the carry
    kidnap_drive_s: float = 15.0  # driving: it drives on this long after the carry, then stops
    start_unknown: bool = False  # the robot is not told its start: meta["pose0"] = pose0_told
    pose0_told_x_m: float = 0.0  # what it is told instead (arbitrary, or deliberately wrong)
    pose0_told_y_m: float = 0.0
    pose0_told_theta_rad: float = 0.0
    start_random: bool = False  # the start is drawn (a valid pose, stream "scenario"); it stands
    door_open: bool = False  # the world's door variant: shut in the map, open in the world

    @property
    def pose0_told(self) -> tuple[float, float, float]:
        """The start pose the robot is told with start_unknown."""
        return (self.pose0_told_x_m, self.pose0_told_y_m, self.pose0_told_theta_rad)

    @property
    def kidnap(self) -> bool:
        """A kidnap is configured."""
        return self.kidnap_t_s >= 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first field that is out of its domain."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not np.isfinite(v):
                raise ValueError(f"SimConfig.{f.name} is not finite")
        positive = ("duration_s", "ts_s", "substep_s", "blend_s", "wheel_diameter_m", "track_m",
                    "lrf_max_range_m", "camera_rate_hz", "camera_burst_mean_frames",
                    "people_speed_m_s", "people_radius_m", "people_keep_off_m")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"SimConfig.{name} must be > 0")
        non_negative = ("t0_s", "lead_in_s", "slip_sigma_m_per_sqrt_m", "lrf_sys_max_m",
                        "lrf_sigma_m", "lrf_footprint_deg", "lrf_mixed_edge_m", "lrf_phase_s",
                        "lrf_latency_nominal_s", "lrf_arrive_jitter_s", "camera_phase_s",
                        "camera_latency_s", "camera_var_rad2", "camera_jitter_s",
                        "map_shift_max_m", "map_rot_max_deg")
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise ValueError(f"SimConfig.{name} must be >= 0")
        for name in ("lrf_p_no_return", "lrf_p_dazzle", "camera_p_drop", "camera_p_burst"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"SimConfig.{name} must be in [0, 1]")
        if self.counter_bits not in (16, 32):
            raise ValueError("SimConfig.counter_bits must be 16 or 32")
        if self.left_sign not in (-1, 1) or self.right_sign not in (-1, 1):
            raise ValueError("SimConfig.left_sign / right_sign must be +1 or -1")
        if self.ticks_per_rev < 1 or self.lrf_mixed_sub_rays < 1 or self.lrf_baud < 1:
            raise ValueError("SimConfig.ticks_per_rev, lrf_mixed_sub_rays, lrf_baud must be >= 1")
        if abs(self.wheel_radius_err_left) >= 0.5 or abs(self.wheel_radius_err_right) >= 0.5 \
                or abs(self.track_err) >= 0.5:
            raise ValueError("SimConfig wheel/track errors must be within +-50 %")
        if self.lrf_arrive_jitter_s >= lrf.SCAN_PERIOD_S:
            raise ValueError("SimConfig.lrf_arrive_jitter_s must be below one scan period")
        if self.ts_s <= lrf.SCAN_PERIOD_S:
            raise ValueError("SimConfig.ts_s must exceed the LMS scan period (26.7 ms)")
        if isinstance(self.people, bool) or not isinstance(self.people, int) \
                or not 0 <= self.people <= MAX_PEOPLE:
            raise ValueError(f"SimConfig.people must be an integer in 0..{MAX_PEOPLE}")
        if self.people_radius_m >= 1.0:
            raise ValueError("SimConfig.people_radius_m must be below 1 m")
        if self.map_rot_max_deg >= 45.0:
            raise ValueError("SimConfig.map_rot_max_deg must be below 45 deg")
        self._validate_scenario()

    def _validate_scenario(self) -> None:
        if self.kidnap_dir_deg is not None and not np.isfinite(self.kidnap_dir_deg):
            raise ValueError("SimConfig.kidnap_dir_deg is not finite")
        if self.start_random and self.trajectory not in ("auto", "stand"):
            raise ValueError("SimConfig.start_random: the robot stands (trajectory auto/stand)")
        if not self.kidnap:
            return
        if not self.kidnap_t_s < self.duration_s:
            raise ValueError("SimConfig.kidnap_t_s must lie within the run (below duration_s)")
        if not self.kidnap_driving and self.kidnap_t_s < self.kidnap_rest_s:
            raise ValueError("SimConfig.kidnap_t_s must be >= kidnap_rest_s (standing)")
        if not 0.0 < self.kidnap_dist_m <= 50.0:
            raise ValueError("SimConfig.kidnap_dist_m must be within (0, 50] m")
        if not -180.0 <= self.kidnap_turn_deg <= 180.0:
            raise ValueError("SimConfig.kidnap_turn_deg must be within [-180, 180]")
        if not (self.kidnap_rest_s >= 0.0 and self.kidnap_drive_s >= 0.0):
            raise ValueError("SimConfig.kidnap_rest_s / kidnap_drive_s must be >= 0")

    def effective(self) -> SimConfig:
        """The configuration actually simulated: with ideal=True every error toggle is off and
        there are no people."""
        if not self.ideal:
            return self
        off: dict[str, Any] = {k: False for k in ERROR_TOGGLES}
        off.update({k: 0 for k in ERROR_COUNTS})
        return dataclasses.replace(self, **off)


@dataclass
class SimResult:
    """simulate_detailed(): the log plus what only a simulator knows (for tests and plots)."""

    log: RunLog
    world: World
    cfg: SimConfig  # effective configuration
    truth: Truth  # fine-grid ground truth (pose_at() for any time)
    lrf_sys: lrf.Systematic  # the device's systematic error (zero when lrf_bias is off)
    scan_index: I64  # (N,) stream index n of each kept scan
    scan_beam_t_us: I64  # (N, 361) the time each beam was measured
    scan_true_m: F64  # (N, 361) exact centre-ray range at each beam's own pose
    scan_mixed: npt.NDArray[np.bool_]  # (N, 361)
    wheel_travel_m: F64  # (N+1, 2) true ground travel (left, right) at the cycle times
    wheel_slip_m: F64  # (N+1, 2) the slip added to it in the counters (zeros when off)
    lrf_stream_n: I64  # (M,) every stream index n the simulator timed (kept or superseded)
    lrf_timing_u: F64  # (M,) its uniform draw for scan n's arrival jitter (used if enabled)
    camera_capture_us: I64  # all frames, lost ones included
    camera_lost: npt.NDArray[np.bool_]
    map_true: F64  # (L, 4) the true walls (what the LRF sees); log.map_segments is the survey
    map_shift_m: F64  # (L,) survey error applied to each wall: shift along its normal (n = +90
    #                   deg from x1y1->x2y2), m (zeros when map_survey is off)
    map_rot_rad: F64  # (L,) and rotation about its midpoint, CCW, rad
    people: People  # every person's path (count 0: none)
    scan_person: npt.NDArray[np.bool_]  # (N, 361) the centre ray ended on a person
    map_plan: F64 | None = None  # (L, 4) the floor plan the survey was taken of (map_shift's
    #                              rows); the true walls but for a door variant's shut door
    carry: Carry | None = None  # the kidnap, if any


def _streams(seed: int) -> tuple[dict[str, np.random.Generator],
                                 dict[str, np.random.SeedSequence]]:
    children = np.random.SeedSequence(seed).spawn(len(SOURCES))
    ss = dict(zip(SOURCES, children, strict=True))
    return {name: np.random.default_rng(ch) for name, ch in ss.items()}, ss


def survey_map(segments: F64, shift_m: F64, rot_rad: F64) -> F64:
    """Each wall shifted along its normal (+90 deg from x1y1->x2y2) by shift_m and turned about
    its midpoint by rot_rad (CCW); lengths kept."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    a, b = seg[:, :2], seg[:, 2:]
    mid = 0.5 * (a + b)
    half = 0.5 * (b - a)
    length = np.maximum(np.hypot(half[:, 0], half[:, 1]), 1e-300)
    normal = np.stack([-half[:, 1], half[:, 0]], axis=1) / length[:, None]
    mid = mid + np.asarray(shift_m, float)[:, None] * normal
    c, s = np.cos(rot_rad), np.sin(rot_rad)
    h = np.stack([c * half[:, 0] - s * half[:, 1], s * half[:, 0] + c * half[:, 1]], axis=1)
    return np.asarray(np.concatenate([mid - h, mid + h], axis=1), dtype=np.float64)


def _us(t_s: float) -> int:
    return int(round(t_s * 1e6))


def simulate(world: str | World, cfg: SimConfig | None = None) -> RunLog:
    """Simulate one run; deterministic for (world, cfg)."""
    return simulate_detailed(world, cfg).log


def simulate_detailed(world: str | World, cfg: SimConfig | None = None) -> SimResult:
    cfg_in = cfg if cfg is not None else SimConfig()
    cfg_in.validate()
    c = cfg_in.effective()
    w = get_world(world) if isinstance(world, str) else world
    if c.door_open and not w.variant:
        w = door_open_world(w)
    traj = w.trajectory if c.trajectory == "auto" else c.trajectory
    if c.start_random:
        traj = "stand"
    if traj not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory {traj!r}; known: {', '.join(TRAJECTORIES)}")
    ts_us, dt_us, t0_us = _us(c.ts_s), _us(c.substep_s), _us(c.t0_s)
    if ts_us <= 0 or dt_us <= 0 or ts_us % dt_us or t0_us % dt_us or c.duration_s <= 0:
        raise ValueError("ts_s, substep_s, t0_s must be positive with substep_s dividing both")
    n_cyc = int(round(c.duration_s / c.ts_s))
    t_cyc = t0_us + ts_us * np.arange(n_cyc + 1, dtype=np.int64)
    rng, seeds = _streams(c.seed)

    # --- ground truth (and the scenario: where it starts, a kidnap) ---
    track_true = c.track_m * (1.0 + (c.track_err if c.wheel_errors else 0.0))
    mount = (c.lrf_mount_x_m, c.lrf_mount_y_m, c.lrf_mount_yaw_rad)
    reach_m = c.lrf_max_range_m - 0.0005  # what comes back as a valid range
    u_start = rng["scenario"].uniform(size=(SCENARIO_TRIES, 3))  # fixed amounts, always drawn
    u_kid = rng["scenario"].uniform(size=(SCENARIO_TRIES, 4))
    start = w.start_pose
    if c.start_random:
        start = random_start(w.segments, w.start_pose[:2], u_start, mount, reach_m)
    legs = script_legs(traj, c.duration_s, c.lead_in_s)
    if c.kidnap:
        legs = cut_legs(legs, c.kidnap_t_s + c.kidnap_drive_s if c.kidnap_driving
                        else c.kidnap_t_s - c.kidnap_rest_s)
    pre_us = dt_us * int(np.ceil(0.2e6 / dt_us))
    truth = integrate(legs, t0_us, t0_us - pre_us, int(t_cyc[-1]) + pre_us, dt_us, c.blend_s,
                      start, track_true)
    carry = _kidnap(c, w, truth, t0_us, u_kid, mount, reach_m) if c.kidnap else None
    k_nodes = truth.node(t_cyc)

    # --- the map given to the robot: the survey of the floor plan (the true walls) ---
    plan = w.plan
    sv_u = rng["map_survey"].uniform(-1.0, 1.0, size=(plan.shape[0], 2))
    if c.map_survey:
        map_shift = c.map_shift_max_m * sv_u[:, 0]
        map_rot = np.deg2rad(c.map_rot_max_deg) * sv_u[:, 1]
        map_given = survey_map(plan, map_shift, map_rot)
    else:
        map_shift = np.zeros(plan.shape[0])
        map_rot = np.zeros(plan.shape[0])
        map_given = plan.copy()

    # --- people: among the true walls, out of the robot's way ---
    t_hi_us = truth.t0_us + truth.dt_us * (truth.s_left_m.shape[0] - 1)
    g0_us = -(-truth.t0_us // PEOPLE_DT_US) * PEOPLE_DT_US
    grid_us = np.arange(g0_us, t_hi_us + 1, PEOPLE_DT_US, dtype=np.int64)
    people = simulate_people(w.segments, grid_us, truth.pose_at(grid_us)[:, :2], seeds["people"],
                             c.people, c.people_speed_m_s, c.people_radius_m,
                             c.people_keep_off_m)

    # --- encoders ---
    travel = np.stack([truth.s_left_m[k_nodes], truth.s_right_m[k_nodes]], axis=1)
    slip_n = rng["wheel_slip"].standard_normal((n_cyc, 2))
    slip = np.zeros_like(travel)
    if c.wheel_slip:
        d = np.abs(np.diff(travel, axis=0))
        slip[1:] = np.cumsum(c.slip_sigma_m_per_sqrt_m * np.sqrt(d) * slip_n, axis=0)
    r_nom = 0.5 * c.wheel_diameter_m
    r_true = r_nom * (1.0 + np.array([c.wheel_radius_err_left, c.wheel_radius_err_right])
                      if c.wheel_errors else np.ones(2))
    angle = (travel + slip) / r_true
    left = encoder_counts(angle[:, 0], c.ticks_per_rev, c.enc_offset_left, c.left_sign,
                          c.counter_bits)
    right = encoder_counts(angle[:, 1], c.ticks_per_rev, c.enc_offset_right, c.right_sign,
                           c.counter_bits)

    # --- LRF: which scans the firmware uses ---
    period = lrf.SCAN_PERIOD_S
    tx_s = lrf.telegram_s(c.lrf_baud)
    span_s = n_cyc * c.ts_s
    n_lo = int(np.floor((-period - tx_s - c.lrf_phase_s) / period)) - 1
    n_hi = int(np.ceil((span_s - period - tx_s - c.lrf_phase_s) / period)) + 1
    n_all = np.arange(n_lo, n_hi + 1)
    jit_u = rng["lrf_timing"].uniform(size=n_all.shape[0])
    jit_s = c.lrf_arrive_jitter_s * jit_u if c.lrf_arrive_jitter else np.zeros_like(jit_u)
    start_rel_s = c.lrf_phase_s + n_all * period  # first sweep start, relative to cycle 0
    arrive_us = t0_us + np.round((start_rel_s + period + tx_s + jit_s) * 1e6).astype(np.int64)
    k_win = (arrive_us - t0_us + ts_us - 1) // ts_us  # window (t_{k-1}, t_k] -> k
    in_run = (k_win >= 1) & (k_win <= n_cyc)
    newest = np.append(k_win[1:] != k_win[:-1], True)
    keep = np.flatnonzero(in_run & newest)
    if not np.array_equal(k_win[keep], np.arange(1, n_cyc + 1)):
        raise RuntimeError("scan selection: not exactly one scan per cycle window")
    n_streamed = int(in_run.sum())
    lat_us = _us(c.lrf_latency_nominal_s)
    scan_t_us = arrive_us[keep] - lat_us
    scan_arr_us = arrive_us[keep]

    sys_draw = lrf.Systematic.draw(rng["lrf_device"], c.lrf_sys_max_m)
    sys_err = sys_draw if c.lrf_bias else lrf.Systematic.zero()
    noise_n = rng["lrf_noise"].standard_normal((n_cyc, lrf.N_BEAMS))
    drop_u = rng["lrf_dropout"].uniform(size=(n_cyc, lrf.N_BEAMS))
    sigma = c.lrf_sigma_m if c.lrf_noise else 0.0
    p_nr = c.lrf_p_no_return if c.lrf_dropouts else 0.0
    p_dz = c.lrf_p_dazzle if c.lrf_dropouts else 0.0
    off_s = lrf.beam_offsets_s()
    if c.lrf_motion:
        beam_t_us = t0_us + np.round((start_rel_s[keep, None] + off_s[None, :]) * 1e6).astype(
            np.int64)
    else:
        beam_t_us = np.repeat(scan_t_us[:, None], lrf.N_BEAMS, axis=1)
    sensor = lrf.sensor_poses(truth.pose_at(beam_t_us), c.lrf_mount_x_m, c.lrf_mount_y_m,
                              c.lrf_mount_yaw_rad)
    rng_mm = np.zeros((n_cyc, lrf.N_BEAMS), np.uint16)
    status = np.zeros((n_cyc, lrf.N_BEAMS), np.uint8)
    true_m = np.zeros((n_cyc, lrf.N_BEAMS))
    mixed = np.zeros((n_cyc, lrf.N_BEAMS), bool)
    on_person = np.zeros((n_cyc, lrf.N_BEAMS), bool)
    max_mm = _us(c.lrf_max_range_m * 1e-3)  # metres -> mm, rounded
    circ_all = people.circles_at(beam_t_us) if people.count else None  # at each beam's time
    for j in range(n_cyc):
        circ = None if circ_all is None else circ_all[j]
        res = lrf.measure(w, sensor[j], sys_err, noise_n[j], drop_u[j], sigma, p_nr, p_dz,
                          c.lrf_mixed_pixels, np.deg2rad(c.lrf_footprint_deg),
                          c.lrf_mixed_sub_rays, c.lrf_mixed_edge_m, max_mm, circ)
        rng_mm[j], status[j], true_m[j], mixed[j] = res.range_mm, res.status, res.true_m, res.mixed
        on_person[j] = res.person

    # --- camera ---
    n_frames = int(np.floor((span_s - c.camera_phase_s) * c.camera_rate_hz)) + 1
    cap_us = t0_us + np.round((c.camera_phase_s + np.arange(n_frames) / c.camera_rate_hz)
                              * 1e6).astype(np.int64)
    cam_n = rng["camera_noise"].standard_normal(n_frames)
    cu = rng["camera_dropout"].uniform(size=(2, n_frames))
    cj = rng["camera_timing"].uniform(size=n_frames)
    lat_cam_s = c.camera_latency_s + (c.camera_jitter_s * cj if c.camera_jitter else 0.0 * cj)
    cam_arr_us = cap_us + np.round(lat_cam_s * 1e6).astype(np.int64)
    single, burst = cam.dropout_mask(cu[0], cu[1], c.camera_p_drop, c.camera_p_burst,
                                     c.camera_burst_mean_frames)
    lost = (single | burst) if c.camera_dropouts else np.zeros(n_frames, bool)
    theta_cap = truth.pose_at(cap_us)[:, 2]
    sd = np.sqrt(c.camera_var_rad2) if c.camera_noise else 0.0
    rad = cam.quantize_heading(cam.wrap_pi(theta_cap + sd * cam_n))
    deliver = ~lost & (cam_arr_us <= t_cyc[-1])
    var_q = cam.quantize_var(c.camera_var_rad2)

    # --- the log ---
    pose_c = truth.pose_at(t_cyc)
    log = RunLog(
        meta=_meta(cfg_in, c, w, traj, track_true, r_true, sys_draw, sys_err, tx_s,
                   n_streamed, keep.shape[0], scan_t_us,
                   np.asarray(start_rel_s[keep] + t0_us * 1e-6, dtype=np.float64),
                   n_frames, int(lost.sum()), int((burst & ~single).sum()) if c.camera_dropouts
                   else 0, int(deliver.sum()), var_q, status)
        | _meta_world_errors(c, w, map_shift, map_rot, people, on_person, truth),
        ticks=Ticks(t_us=t_cyc.copy(), left=left, right=right),
        scans=Scans(t_us=scan_t_us, arrive_us=scan_arr_us, start_angle_rad=lrf.START_ANGLE_RAD,
                    increment_rad=lrf.INCREMENT_RAD, range_mm=rng_mm, status=status),
        headings=Headings(t_us=cap_us[deliver], arrive_us=cam_arr_us[deliver], rad=rad[deliver],
                          var_rad2=np.full(int(deliver.sum()), var_q)),
        truth=Poses(t_us=t_cyc.copy(), x_m=pose_c[:, 0], y_m=pose_c[:, 1],
                    theta_rad=cam.wrap_pi(pose_c[:, 2])),
        map_segments=map_given,
    )
    log.meta["world"]["true_segments"] = w.segments.tolist()
    log.meta["world"]["variant"] = w.variant
    if w.map_plan is not None:
        log.meta["world"]["plan_segments"] = w.map_plan.tolist()
        log.meta["world"]["door"] = None if w.door is None else w.door.tolist()
    log.meta["scenario"] = _meta_scenario(c, w, start, carry)
    if c.start_unknown:
        log.meta["pose0"] = [float(v) for v in c.pose0_told]
    return SimResult(log, w, c, truth, sys_err, n_all[keep], beam_t_us, true_m, mixed, travel,
                     slip, n_all, jit_u, cap_us, lost, w.segments.copy(), map_shift, map_rot,
                     people, on_person, plan.copy(), carry)


def _kidnap(c: SimConfig, w: World, truth: Truth, t0_us: int, u: F64,
            mount: tuple[float, float, float], reach_m: float) -> Carry:
    """Resolve the configured kidnap and move the truth's nodes from its time on (in place)."""
    t_us = t0_us + truth.dt_us * int(round(c.kidnap_t_s * 1e6 / truth.dt_us))
    k = int(truth.node(np.int64(t_us)))
    pose_from = (float(truth.x_m[k]), float(truth.y_m[k]), float(truth.theta_rad[k]))
    after = np.stack([truth.x_m[k:], truth.y_m[k:], truth.theta_rad[k:]], axis=1)
    rel = relative(pose_from, after)
    rel_path = rel[::10] if c.kidnap_driving else None  # the path it drives, every 10 ms
    carry = plan_kidnap(w.segments, pose_from, rel_path, u, t_us=t_us, t_s=c.kidnap_t_s,
                        dist_m=c.kidnap_dist_m, turn_deg=c.kidnap_turn_deg,
                        dir_deg=c.kidnap_dir_deg, random=c.kidnap_random,
                        driving=c.kidnap_driving, mount=mount, max_range_m=reach_m)
    moved = compose(carry.pose_to, rel)
    truth.x_m[k:], truth.y_m[k:], truth.theta_rad[k:] = moved[:, 0], moved[:, 1], moved[:, 2]
    return carry


def _meta_scenario(c: SimConfig, w: World, start: tuple[float, float, float],
                   carry: Carry | None) -> dict[str, Any]:
    """meta["scenario"]: where the robot started and whether it was told, the kidnap (time,
    from, to), the door."""
    return {
        "start_pose": [float(v) for v in start],
        "start_random": c.start_random,
        "start_unknown": c.start_unknown,
        "pose0_told": [float(v) for v in c.pose0_told] if c.start_unknown else None,
        "kidnap": carry.to_meta() if carry is not None else None,
        "door_open": w.variant == "door_open",
        "door": None if w.door is None else w.door.tolist(),
    }


def _meta_world_errors(c: SimConfig, w: World, shift_m: F64, rot_rad: F64, people: People,
                       on_person: npt.NDArray[np.bool_], truth: Truth) -> dict[str, Any]:
    """meta["map_survey"] (the survey error: its stated accuracy and what was applied) and
    meta["people"]."""
    on = c.map_survey
    shift_max = c.map_shift_max_m if on else 0.0
    rot_max = c.map_rot_max_deg if on else 0.0
    min_d: float | None = None
    if people.count:
        rob = truth.pose_at(people.t_us)[:, :2]
        min_d = float(np.hypot(*(people.xy_m - rob[None]).transpose(2, 0, 1)).min())
    return {
        "map_survey": {
            "enabled": on, "shift_max_m": shift_max, "rot_max_deg": rot_max,
            # the 1-sigma of the uniform draws: bound / sqrt(3)
            "sigma_perp_m": shift_max / np.sqrt(3.0),
            "sigma_angle_rad": float(np.deg2rad(rot_max) / np.sqrt(3.0)),
            "model": "each wall of the given map shifted along its normal by U(-shift_max, "
                     "+shift_max) and turned about its midpoint by U(-rot_max, +rot_max), "
                     "independently; the LRF sees the true walls (meta.world.true_segments)",
            "shift_m": [float(v) for v in shift_m], "rot_rad": [float(v) for v in rot_rad],
        },
        "people": {
            "count": people.count, "speed_m_s": c.people_speed_m_s,
            "radius_m": c.people_radius_m, "keep_off_robot_m": c.people_keep_off_m,
            "grid_s": PEOPLE_DT_US * 1e-6,
            "seen": "by the LRF as circles at each beam's own time; not by the camera",
            "waypoints": [int(len(wp)) for wp in people.waypoints],
            "evade_steps": people.evade_steps, "detour_steps": people.detour_steps,
            "wait_steps": people.wait_steps, "replans": people.replans,
            "min_robot_distance_m": min_d,
            "beams_on_people": int(on_person.sum()),
        },
    }


def _meta(cfg_in: SimConfig, c: SimConfig, w: World, traj: str, track_true: float,
          r_true: F64, sys_draw: lrf.Systematic, sys_err: lrf.Systematic, tx_s: float,
          n_streamed: int, n_kept: int, scan_t_us: I64, scan_start_s: F64, n_frames: int,
          n_lost: int, n_burst: int, n_delivered: int, var_q: float,
          status: npt.NDArray[np.uint8]) -> dict[str, Any]:
    mid_s = scan_start_s + lrf.mid_offset_s()
    stamp_minus_mid_s = scan_t_us * 1e-6 - mid_s
    return {
        "generator": "lineloc.sim",
        "sim_version": SIM_VERSION,
        "world": {"name": w.name, "description": w.description, "n_segments": int(len(w.segments)),
                  "start_pose": [float(v) for v in w.start_pose], "closed": w.closed,
                  "dims": {k: float(v) for k, v in w.dims.items()}},
        "trajectory": traj,
        "sim_config": dataclasses.asdict(cfg_in),
        "sim_config_effective": dataclasses.asdict(c),
        "seed_streams": list(SOURCES),
        "robot": {
            "wheel_diameter_nominal_m": c.wheel_diameter_m, "track_nominal_m": c.track_m,
            "wheel_radius_true_m": [float(r_true[0]), float(r_true[1])],
            "track_true_m": float(track_true), "ticks_per_rev": c.ticks_per_rev,
            "m_per_tick_nominal": float(np.pi * c.wheel_diameter_m / c.ticks_per_rev),
            "counter_bits": c.counter_bits, "slip_sigma_m_per_sqrt_m":
                c.slip_sigma_m_per_sqrt_m if c.wheel_slip else 0.0,
        },
        "lrf": {
            "model": "SICK LMS 221, 180 deg / 0.5 deg, mm mode",
            "n_beams": lrf.N_BEAMS, "start_angle_rad": lrf.START_ANGLE_RAD,
            "increment_rad": lrf.INCREMENT_RAD, "max_valid_mm": lrf.MAX_VALID_MM,
            "sweep_s": lrf.SWEEP_S, "scan_period_s": lrf.SCAN_PERIOD_S,
            "telegram_bytes": lrf.TELEGRAM_BYTES, "bits_per_byte": lrf.BITS_PER_BYTE,
            "baud": c.lrf_baud, "telegram_s": tx_s,
            "first_to_last_beam_s": float(np.ptp(lrf.beam_offsets_s())),
            "true_latency_mid_to_arrival_s": float(2 * lrf.SWEEP_S + tx_s - lrf.mid_offset_s()),
            "latency_nominal_s": c.lrf_latency_nominal_s,
            "stamp_minus_true_mid_mean_s": float(stamp_minus_mid_s.mean()),
            "stamp_minus_true_mid_max_abs_s": float(np.abs(stamp_minus_mid_s).max()),
            "systematic_drawn": dataclasses.asdict(sys_draw),
            "systematic_used": dataclasses.asdict(sys_err),
            "sigma_m": c.lrf_sigma_m if c.lrf_noise else 0.0,
            "datasheet": "SICK LMS 200/211/221/291 Technical Description 8 008 970: LMS 211/221/"
                         "291 mm mode systematic +-35 mm, statistical 10 mm (1 sigma); not "
                         "re-checked against a copy in this workspace",
            "scans_streamed": n_streamed, "scans_kept": n_kept,
            "scans_superseded": n_streamed - n_kept,
            "beams_no_return": int((status == lrf.BEAM_NO_RETURN).sum()),
            "beams_dazzle": int((status == lrf.BEAM_DAZZLE).sum()),
        },
        "camera": {
            "rate_hz": c.camera_rate_hz, "latency_s": c.camera_latency_s,
            "jitter_s": c.camera_jitter_s if c.camera_jitter else 0.0,
            "var_rad2_reported": var_q,
            "var_rad2_true": c.camera_var_rad2 if c.camera_noise else 0.0,
            "heading_scale_rad": cam.HEADING_SCALE_RAD, "var_scale_rad2": cam.VAR_SCALE_RAD2,
            "frames": n_frames, "lost": n_lost, "lost_in_bursts_only": n_burst,
            "delivered": n_delivered,
        },
    }
