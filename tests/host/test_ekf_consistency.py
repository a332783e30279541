"""Monte-Carlo consistency of the C EKF (float build, the robot's) in a simulated room.

A robot drives a rectangular loop inside a 6 m x 4 m room for 30 s at Ts = 0.1 s. The noise is
drawn exactly from the filter's own model, so a correct filter is consistent by construction:

- the encoders report the commanded wheel travel u; the truth moves by f(x, u + w) with
  w ~ N(0, diag(delta u_l^2, delta u_r^2)) (eqs. 6-7) plus the process-noise floor q dt;
- every visible wall gives a line (psi, rho) from the true pose with N(0, 0.01^2) noise on each;
- the camera gives the true heading with variance 0.0265 rad^2 every step.

Checks (chi-square bounds at 95 %, two-sided, by Wilson-Hilferty, no scipy):
- the run-averaged NEES at each step lies inside the bounds for N_RUNS x 3 dof on at least
  MIN_STEPS_INSIDE of the steps (95 % expected), and its time average inside the same bounds;
- the average NIS of all line updates inside the bounds for 2 dof x their number (innovations of a
  consistent filter are white, so these are independent); likewise the heading NIS with 1 dof;
- the filter's final and RMS position errors are far below dead reckoning on the same ticks.

Run `pytest -s tests/host/test_ekf_consistency.py` to see the figures (docs/ekf_consistency.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from ekf_reference import MIDPOINT, chi2_interval, motion, nees, wrap

from lineloc.core import Core, Ekf

N_RUNS = 50
N_STEPS = 300  # 30 s
TS_S = 0.1
TRACK_M = 0.6
SIGMA_PSI_RAD = 0.01
SIGMA_RHO_M = 0.01
HEADING_VAR_RAD2 = 0.0265
FOV_HALF_RAD = 0.6 * math.pi  # a wall counts as seen when its normal is within +-108 deg
# A wall (alpha, r): the points p with p . (cos alpha, sin alpha) = r; room [-3, 3] x [-2, 2].
WALLS = ((0.0, 3.0), (0.5 * math.pi, 2.0), (math.pi, 3.0), (-0.5 * math.pi, 2.0))
WAYPOINTS = ((1.8, -1.0), (1.8, 1.0), (-1.8, 1.0), (-1.8, -1.0))
START = (-1.8, -1.0, 0.0)
MIN_STEPS_INSIDE = 0.90  # steps are correlated in time; 95 % expected, allow for that
DR_FACTOR = 0.1  # the filter's position error must be below this fraction of dead reckoning's


@dataclass
class Figures:
    anees: np.ndarray  # per step, averaged over runs
    nees_bounds: tuple[float, float]
    line_nis_mean: float
    line_nis_n: int
    line_nis_bounds: tuple[float, float]
    line_gated: int
    heading_nis_mean: float
    heading_nis_n: int
    heading_nis_bounds: tuple[float, float]
    rms_pos_ekf_m: float
    rms_pos_dr_m: float
    final_pos_ekf_m: float  # mean over runs of the final position error
    final_pos_dr_m: float


def _command(x: np.ndarray, wp: int) -> tuple[float, float, int]:
    """A waypoint follower on the true pose: (v m/s, w rad/s, next waypoint index)."""
    tx, ty = WAYPOINTS[wp]
    if math.hypot(tx - x[0], ty - x[1]) < 0.15:
        wp = (wp + 1) % len(WAYPOINTS)
        tx, ty = WAYPOINTS[wp]
    e = wrap(math.atan2(ty - x[1], tx - x[0]) - x[2])
    if abs(e) > 0.15:
        return 0.0, max(-1.0, min(1.0, 2.5 * e)), wp  # turn on the spot
    return 0.5, max(-1.0, min(1.0, 2.0 * e)), wp


def _one_run(core: Core, rng: np.random.Generator) -> dict[str, list[float]]:
    ekf = Ekf(
        core,
        START,
        ekf__predict_mode=MIDPOINT,
        odom__track_m=TRACK_M,
        ts_s=TS_S,
        ekf__heading_var_rad2=HEADING_VAR_RAD2,
    )
    cfg = ekf.config()
    delta = cfg["ekf.input_noise_delta"]
    q_floor = np.array([cfg["ekf.q_floor_xy_m2_s"]] * 2 + [cfg["ekf.q_floor_theta_rad2_s"]])
    P0 = ekf.P
    truth = np.array(START, dtype=float)
    x0 = truth + np.linalg.cholesky(P0) @ rng.standard_normal(3)  # initial error ~ N(0, P0)
    x0[2] = wrap(x0[2])
    ekf.set_state(x0, P0)
    dr = x0.copy()
    out: dict[str, list[float]] = {
        "nees": [],
        "line_nis": [],
        "head_nis": [],
        "e_ekf": [],
        "e_dr": [],
        "gated": [],
    }
    Rz = (SIGMA_PSI_RAD**2, 0.0, SIGMA_RHO_M**2)
    wp = 0
    for _ in range(N_STEPS):
        v, w, wp = _command(truth, wp)
        u = np.array([(v - 0.5 * w * TRACK_M) * TS_S, (v + 0.5 * w * TRACK_M) * TS_S])
        noise = np.sqrt(delta) * np.abs(u) * rng.standard_normal(2)
        truth = motion(MIDPOINT, TRACK_M, truth, *(u + noise))[0]
        truth += np.sqrt(q_floor * TS_S) * rng.standard_normal(3)
        truth[2] = wrap(truth[2])
        dr = motion(MIDPOINT, TRACK_M, dr, *u)[0]
        assert ekf.predict(u[0], u[1], TS_S) == 0
        for alpha, r in WALLS:
            psi = wrap(alpha - truth[2])
            rho = r - truth[0] * math.cos(alpha) - truth[1] * math.sin(alpha)
            assert rho > 0.5, "the robot left the room"
            if abs(psi) > FOV_HALF_RAD:
                continue
            meas = (
                wrap(psi + SIGMA_PSI_RAD * rng.standard_normal()),
                rho + SIGMA_RHO_M * rng.standard_normal(),
                *Rz,
            )
            rec = ekf.update_line(meas, (alpha, r, 0.0, 0.0, 0.0))
            out["line_nis"].append(rec.nis)
            out["gated"].append(float(rec.result != 0))
        phi = wrap(truth[2] + math.sqrt(HEADING_VAR_RAD2) * rng.standard_normal())
        out["head_nis"].append(ekf.update_heading(phi, HEADING_VAR_RAD2).nis)
        x, P = ekf.state()
        out["nees"].append(nees(x, P, truth))
        out["e_ekf"].append(math.hypot(*(x[:2] - truth[:2])))
        out["e_dr"].append(math.hypot(*(dr[:2] - truth[:2])))
    return out


def _figures(core: Core) -> Figures:
    rng = np.random.default_rng(20240601)
    runs = [_one_run(core, rng) for _ in range(N_RUNS)]
    nees_runs = np.array([r["nees"] for r in runs])
    line_nis = np.concatenate([r["line_nis"] for r in runs])
    head_nis = np.concatenate([r["head_nis"] for r in runs])
    e_ekf = np.array([r["e_ekf"] for r in runs])
    e_dr = np.array([r["e_dr"] for r in runs])
    lo3, hi3 = chi2_interval(3 * N_RUNS)
    lo2, hi2 = chi2_interval(2 * line_nis.size)
    lo1, hi1 = chi2_interval(head_nis.size)
    return Figures(
        anees=nees_runs.mean(axis=0),
        nees_bounds=(lo3 / N_RUNS, hi3 / N_RUNS),
        line_nis_mean=float(line_nis.mean()),
        line_nis_n=int(line_nis.size),
        line_nis_bounds=(lo2 / line_nis.size, hi2 / line_nis.size),
        line_gated=int(sum(sum(r["gated"]) for r in runs)),
        heading_nis_mean=float(head_nis.mean()),
        heading_nis_n=int(head_nis.size),
        heading_nis_bounds=(lo1 / head_nis.size, hi1 / head_nis.size),
        rms_pos_ekf_m=float(np.sqrt(np.mean(e_ekf**2))),
        rms_pos_dr_m=float(np.sqrt(np.mean(e_dr**2))),
        final_pos_ekf_m=float(e_ekf[:, -1].mean()),
        final_pos_dr_m=float(e_dr[:, -1].mean()),
    )


@pytest.fixture(scope="module")
def figs(core32: Core) -> Figures:
    f = _figures(core32)
    lo, hi = f.nees_bounds
    inside = np.mean((f.anees >= lo) & (f.anees <= hi))
    print(
        f"\n[ekf consistency, {core32.real_name} core, {N_RUNS} runs x {N_STEPS} steps]"
        f"\n  ANEES time-avg {f.anees.mean():.3f} (3 dof), per-step 95% bounds"
        f" [{lo:.3f}, {hi:.3f}], steps inside {inside:.1%},"
        f" min {f.anees.min():.3f} max {f.anees.max():.3f}"
        f"\n  line NIS mean {f.line_nis_mean:.4f} over {f.line_nis_n} (2 dof), bounds"
        f" [{f.line_nis_bounds[0]:.4f}, {f.line_nis_bounds[1]:.4f}], gated {f.line_gated}"
        f"\n  heading NIS mean {f.heading_nis_mean:.4f} over {f.heading_nis_n} (1 dof), bounds"
        f" [{f.heading_nis_bounds[0]:.4f}, {f.heading_nis_bounds[1]:.4f}]"
        f"\n  position error RMS: EKF {f.rms_pos_ekf_m * 1000:.2f} mm,"
        f" dead reckoning {f.rms_pos_dr_m * 1000:.1f} mm;"
        f" final (mean): EKF {f.final_pos_ekf_m * 1000:.2f} mm, DR {f.final_pos_dr_m * 1000:.1f} mm"
    )
    return f


def test_nees_inside_chi2_bounds(figs: Figures) -> None:
    lo, hi = figs.nees_bounds
    inside = (figs.anees >= lo) & (figs.anees <= hi)
    assert inside.mean() >= MIN_STEPS_INSIDE, (
        f"only {inside.mean():.1%} of steps inside [{lo:.3f}, {hi:.3f}];"
        f" outside at steps {np.flatnonzero(~inside)[:20]} values {figs.anees[~inside][:20]}"
    )
    # the time average varies less than one step's average, so the same bounds are conservative
    assert lo <= figs.anees.mean() <= hi, figs.anees.mean()


def test_line_nis_inside_chi2_bounds(figs: Figures) -> None:
    lo, hi = figs.line_nis_bounds
    assert figs.line_nis_n >= N_RUNS * N_STEPS  # at least one wall per step on average
    assert lo <= figs.line_nis_mean <= hi, (figs.line_nis_mean, lo, hi)


def test_heading_nis_inside_chi2_bounds(figs: Figures) -> None:
    lo, hi = figs.heading_nis_bounds
    assert lo <= figs.heading_nis_mean <= hi, (figs.heading_nis_mean, lo, hi)


def test_filter_beats_dead_reckoning(figs: Figures) -> None:
    assert figs.rms_pos_ekf_m < DR_FACTOR * figs.rms_pos_dr_m, figs
    assert figs.final_pos_ekf_m < DR_FACTOR * figs.final_pos_dr_m, figs
    assert figs.rms_pos_dr_m > 0.05  # the odometry noise is really there
