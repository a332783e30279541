"""Differential-drive robot: scripted (v, omega) trajectories, exact ground truth, wheel encoders.

Ground truth is the commanded body motion integrated on a fine grid (sub-step dt_us, 1 ms by
default): within a sub-step v and omega are held at their mid-step values and the unicycle is
moved along the exact arc, so poses between grid nodes are exact too (pose_at()).

The wheels turn with the body motion: s_L = v - omega*L_true/2, s_R = v + omega*L_true/2, where
L_true is the effective track (the contact points, not the nominal 0.60 m). The encoders count
wheel angle, phi = (s + slip) / R_true; the firmware converts back with the nominal radius, so a
radius error shows up as a scale error of that wheel's travel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

TRAJECTORIES: tuple[str, ...] = ("paper_loop", "corridor", "figure8", "hall_loop", "sym_loop",
                                  "stand")


@dataclass(frozen=True)
class Leg:
    duration_s: float
    v_m_s: float
    omega_rad_s: float


def _straight(length_m: float, v: float) -> Leg:
    return Leg(length_m / v, v, 0.0)


def _arc(radius_m: float, angle_rad: float, v: float) -> Leg:
    """A circular arc; angle > 0 turns left (CCW)."""
    return Leg(abs(angle_rad) * radius_m / v, v, np.sign(angle_rad) * v / radius_m)


def _spin(angle_rad: float, omega: float) -> Leg:
    return Leg(abs(angle_rad) / omega, 0.0, np.sign(angle_rad) * omega)


def _stop(t_s: float) -> Leg:
    return Leg(t_s, 0.0, 0.0)


def _period(name: str) -> list[Leg]:
    """One period of a cyclic script (the script repeats until the run ends)."""
    q = np.pi / 2
    if name == "paper_loop":
        # The paper's Fig. 9 kind of run: a loop through the arena, rounded-rectangle path
        # 3.4 m x 2.2 m (straights 2.4 m and 1.2 m, corner radius 0.5 m), one lap at
        # 0.3 m/s (0.2 m/s in the corners), one at 0.4 m/s (0.25 m/s in the corners).
        legs = []
        for vs, va in ((0.3, 0.2), (0.4, 0.25)):
            for length in (2.4, 1.2, 2.4, 1.2):
                legs += [_straight(length, vs), _arc(0.5, q, va)]
        return legs
    if name == "corridor":
        # Along the 8 m leg, round the corner (r = 0.8 m about the inner corner), up the other
        # leg, stop, turn on the spot, back the same way.
        vs, va, w = 0.35, 0.25, 0.6
        return [_straight(5.6, vs), _arc(0.8, q, va), _straight(5.6, vs), _stop(1.0),
                _spin(np.pi, w), _stop(1.0), _straight(5.6, vs), _arc(0.8, -q, va),
                _straight(5.6, vs), _stop(1.0), _spin(np.pi, w), _stop(1.0)]
    if name == "figure8":
        # Two circles of r = 1.5 m about the two pillars, CCW then CW, through the crossing point.
        return [_arc(1.5, 2 * np.pi, 0.3), _arc(1.5, -2 * np.pi, 0.3)]
    if name == "hall_loop":
        # A large CCW loop round the hall's row of columns: straights of 9.5 m and 2.5 m at
        # 0.5 m/s, corners of r = 1.25 m at 0.4 m/s; one lap (24 m + 7.9 m) takes 67.6 s.
        vs, va = 0.5, 0.4
        legs = []
        for length in (9.5, 2.5, 9.5, 2.5):
            legs += [_straight(length, vs), _arc(1.25, q, va)]
        return legs
    if name == "sym_loop":
        # The symmetric room's loop: a rounded rectangle of 4.6 m x 2.6 m (straights 3.6 m and
        # 1.6 m, corner radius 0.5 m) round the two pillars, one lap at 0.3 m/s (0.2 m/s in the
        # corners), one at 0.4 m/s (0.25 m/s).
        legs = []
        for vs, va in ((0.3, 0.2), (0.4, 0.25)):
            for length in (3.6, 1.6, 3.6, 1.6):
                legs += [_straight(length, vs), _arc(0.5, q, va)]
        return legs
    if name == "stand":
        return [_stop(10.0)]  # the robot stands where it is (a power-on at an unknown pose)
    raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(TRAJECTORIES)}")


def script_legs(name: str, duration_s: float, lead_in_s: float = 1.0) -> list[Leg]:
    """The legs covering duration_s: a rest of lead_in_s, then the period repeated."""
    legs = [_stop(lead_in_s)]
    per = _period(name)
    total = lead_in_s
    while total < duration_s + 5.0:
        for leg in per:
            legs.append(leg)
            total += leg.duration_s
    return legs


def cut_legs(legs: list[Leg], t_cut_s: float) -> list[Leg]:
    """The script up to t_cut_s (script time), then standing: the leg under way at t_cut_s is cut
    there and a stop follows (the raised-cosine ramp of `commanded` is centred on the cut)."""
    out: list[Leg] = []
    t = 0.0
    for leg in legs:
        if t + leg.duration_s >= t_cut_s:
            if t_cut_s > t:
                out.append(Leg(t_cut_s - t, leg.v_m_s, leg.omega_rad_s))
            break
        out.append(leg)
        t += leg.duration_s
    total = sum(leg.duration_s for leg in legs)
    out.append(_stop(max(total - t_cut_s, 0.0) + 10.0))
    return out


def commanded(legs: list[Leg], tau_s: F64, blend_s: float) -> tuple[F64, F64]:
    """Commanded (v, omega) at script times tau_s (tau < 0: at rest).

    Each step between legs is replaced by a raised-cosine ramp of blend_s centred on the leg
    boundary: the ramp is antisymmetric about the boundary, so every leg keeps its distance and
    turn angle and the acceleration stays bounded (peak pi/2 * dv / blend_s)."""
    tau = np.asarray(tau_s, float)
    v = np.zeros_like(tau)
    w = np.zeros_like(tau)
    t_b = 0.0
    v_prev = 0.0
    w_prev = 0.0
    h = 0.5 * blend_s
    for leg in legs:
        dv = leg.v_m_s - v_prev
        dw = leg.omega_rad_s - w_prev
        if dv != 0.0 or dw != 0.0:
            x = np.clip((tau - t_b + h) / blend_s, 0.0, 1.0)
            ramp = 0.5 - 0.5 * np.cos(np.pi * x)
            v += dv * ramp
            w += dw * ramp
        v_prev, w_prev = leg.v_m_s, leg.omega_rad_s
        t_b += leg.duration_s
    return v, w


def _arc_step(x: F64, y: F64, th: F64, v: F64, w: F64, dt: F64) -> tuple[F64, F64, F64]:
    """Exact unicycle motion for constant (v, w) over dt."""
    half = 0.5 * w * dt
    sinc = np.sinc(half / np.pi)  # sin(half) / half, 1 at 0
    ds = v * dt * sinc
    return x + ds * np.cos(th + half), y + ds * np.sin(th + half), th + 2.0 * half


@dataclass
class Truth:
    """Ground truth on the integration grid (node i at t0_us + i*dt_us)."""

    t0_us: int
    dt_us: int
    x_m: F64  # (G+1,) poses at the nodes
    y_m: F64
    theta_rad: F64  # unwrapped
    v_m_s: F64  # (G,) held over each sub-step
    omega_rad_s: F64
    s_left_m: F64  # (G+1,) true cumulative ground travel of each wheel
    s_right_m: F64

    def _index(self, t_us: npt.ArrayLike) -> tuple[I64, F64]:
        t = np.asarray(t_us, dtype=np.int64)
        i = (t - self.t0_us) // self.dt_us
        if np.any(i < 0) or np.any(i > self.v_m_s.shape[0]):
            raise ValueError("time outside the simulated span")
        i = np.minimum(i, self.v_m_s.shape[0] - 1)
        frac_s = (t - self.t0_us - i * self.dt_us) * 1e-6
        return i, frac_s

    def pose_at(self, t_us: npt.ArrayLike) -> F64:
        """Exact (x, y, theta unwrapped) at integer times, shape (..., 3)."""
        i, frac_s = self._index(t_us)
        x, y, th = _arc_step(self.x_m[i], self.y_m[i], self.theta_rad[i], self.v_m_s[i],
                             self.omega_rad_s[i], frac_s)
        return np.stack([x, y, th], axis=-1)

    def node(self, t_us: npt.ArrayLike) -> I64:
        """Grid index of times that are grid nodes (cycle times are)."""
        t = np.asarray(t_us, dtype=np.int64)
        if np.any((t - self.t0_us) % self.dt_us):
            raise ValueError("not a grid node")
        return (t - self.t0_us) // self.dt_us


def integrate(legs: list[Leg], script_t0_us: int, t_begin_us: int, t_end_us: int, dt_us: int,
              blend_s: float, start_pose: tuple[float, float, float], track_true_m: float) -> Truth:
    """Ground truth from t_begin_us to t_end_us; the script's time 0 is at script_t0_us, the robot
    rests at start_pose before it."""
    n = int(np.ceil((t_end_us - t_begin_us) / dt_us))
    t_nodes = t_begin_us + dt_us * np.arange(n + 1, dtype=np.int64)
    tau_mid = np.asarray((t_nodes[:-1] + 0.5 * dt_us - script_t0_us) * 1e-6, dtype=np.float64)
    v, w = commanded(legs, tau_mid, blend_s)
    dt = dt_us * 1e-6
    dth = w * dt
    th = start_pose[2] + np.concatenate([[0.0], np.cumsum(dth)])
    half = 0.5 * dth
    ds = v * dt * np.sinc(half / np.pi)
    x = start_pose[0] + np.concatenate([[0.0], np.cumsum(ds * np.cos(th[:-1] + half))])
    y = start_pose[1] + np.concatenate([[0.0], np.cumsum(ds * np.sin(th[:-1] + half))])
    s_l = np.concatenate([[0.0], np.cumsum((v - 0.5 * w * track_true_m) * dt)])
    s_r = np.concatenate([[0.0], np.cumsum((v + 0.5 * w * track_true_m) * dt)])
    return Truth(int(t_begin_us), int(dt_us), x, y, th, v, w, s_l, s_r)


def encoder_counts(angle_rad: F64, ticks_per_rev: int, offset: int, sign: int,
                   bits: int = 32) -> npt.NDArray[np.uint32]:
    """Raw counter readings: floor of the true wheel angle in ticks, plus the power-on offset,
    modulo 2^bits (a free-running hardware counter)."""
    ticks = np.floor(np.asarray(angle_rad) / (2.0 * np.pi) * ticks_per_rev).astype(np.int64)
    raw = (np.int64(offset) + sign * ticks) % (np.int64(1) << bits)
    return raw.astype(np.uint32)
