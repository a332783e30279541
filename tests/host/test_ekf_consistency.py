"""Monte-Carlo consistency of the C EKF (float build, the robot's) in a simulated room.

A robot drives a rectangular loop inside a 6 m x 4 m room for 30 s at Ts = 0.1 s. The noise is
drawn exactly from the filter's own model, so a correct filter is consistent by construction:

- the encoders report the commanded wheel travel u. With the default odometry model
  (ekf.odo_model = 1, "distance", docs/ekf.md §2.1) every run draws its systematic errors once,
  wheel scales e_l, e_r ~ N(0, wheel_scale_sigma^2) and track e_t ~ N(0, track_sigma^2); every
  step the true wheel travel is d_i = u_i (1 + e_i) + N(0, k_w |u_i|), the true heading change
  (d_r - d_l) / (L (1 + e_t)) + N(0, k_t |du|) with du = (u_r - u_l)/L, the axle travel
  (d_l + d_r)/2. With the paper's model (ekf.odo_model = 0, one run configuration) the truth moves
  by f(x, u + w), w ~ N(0, diag(delta u_l^2, delta u_r^2)) (eqs. 6-7). Both add the process-noise
  floor q dt;
- every visible wall gives a line (psi, rho) from the true pose with N(0, 0.01^2) noise on each,
  fused against a perfect map (lloc_ekf_update_line, map covariance 0), except during a 5 s
  outage of the LRF (BLIND_STEPS), where the odometry model alone carries the pose;
- the camera gives the true heading with variance 0.0265 rad^2 every step.

Checks (chi-square bounds at 95 %, two-sided, by Wilson-Hilferty, no scipy):
- the run-averaged NEES at each step lies inside the bounds for N_RUNS x 3 dof on at least
  MIN_STEPS_INSIDE of the steps (95 % expected), and its time average inside the same bounds;
- the average NIS of all line updates inside the bounds for 2 dof x their number (innovations of a
  consistent filter are white, so these are independent); likewise the heading NIS with 1 dof;
- the filter's final and RMS position errors are far below dead reckoning on the same ticks.
- sensitivity: a truth whose odometry departs from what the filter assumes (random wheel noise
  1.5x or 0.6x, systematic wheel scale errors 2x, the paper's model with 1.5x delta) fails at
  least one of the checks.

Run `pytest -s tests/host/test_ekf_consistency.py` to see the figures, and
`python tests/host/test_ekf_consistency.py --help` for one configuration with a mis-modelled
truth (docs/ekf_consistency.md).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from ekf_reference import (
    MIDPOINT,
    ODO_DISTANCE,
    ODO_PAPER,
    chi2_interval,
    motion,
    motion_s_dth,
    nees,
    wrap,
)

from lineloc.core import Core, Ekf, load_core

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
SEED = 20240601
# The LRF sees nothing for these steps (a person in front of it, an open hall): 5 s of odometry
# and camera only, so that the growth of P under the odometry model, systematic part included,
# shows in the NEES during the outage and in the line NIS right after it.
BLIND_STEPS = range(150, 200)


@dataclass(frozen=True)
class Truth:
    """How the simulated world departs from what the filter is told (1.0: it does not)."""

    odo_model: int = ODO_DISTANCE
    wheel_var: float = 1.0  # x the random wheel variance (k_w, or delta for the paper's model)
    turn_var: float = 1.0  # x k_t
    scale_sigma: float = 1.0  # x wheel_scale_sigma (the systematic wheel errors)
    track_sigma: float = 1.0  # x track_sigma
    line_sigma: float = 1.0  # x the line noise the filter is told
    heading_sigma: float = 1.0  # x the heading noise
    init_sigma: float = 1.0  # x the initial error the filter assumes (P0)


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

    @property
    def steps_inside(self) -> float:
        lo, hi = self.nees_bounds
        return float(np.mean((self.anees >= lo) & (self.anees <= hi)))

    def failures(self) -> list[str]:
        """The consistency checks this run fails (empty: consistent)."""
        out = []
        lo, hi = self.nees_bounds
        if self.steps_inside < MIN_STEPS_INSIDE:
            out.append(f"NEES: {self.steps_inside:.1%} of steps inside [{lo:.3f}, {hi:.3f}]")
        if not lo <= self.anees.mean() <= hi:
            out.append(f"ANEES time average {self.anees.mean():.3f} outside [{lo:.3f}, {hi:.3f}]")
        llo, lhi = self.line_nis_bounds
        if not llo <= self.line_nis_mean <= lhi:
            out.append(f"line NIS {self.line_nis_mean:.4f} outside [{llo:.4f}, {lhi:.4f}]")
        hlo, hhi = self.heading_nis_bounds
        if not hlo <= self.heading_nis_mean <= hhi:
            out.append(f"heading NIS {self.heading_nis_mean:.4f} outside [{hlo:.4f}, {hhi:.4f}]")
        return out

    def summary(self, title: str) -> str:
        lo, hi = self.nees_bounds
        return (
            f"\n[{title}]"
            f"\n  ANEES time-avg {self.anees.mean():.3f} (3 dof), per-step 95% bounds"
            f" [{lo:.3f}, {hi:.3f}], steps inside {self.steps_inside:.1%},"
            f" min {self.anees.min():.3f} max {self.anees.max():.3f}"
            f"\n  line NIS mean {self.line_nis_mean:.4f} over {self.line_nis_n} (2 dof), bounds"
            f" [{self.line_nis_bounds[0]:.4f}, {self.line_nis_bounds[1]:.4f}],"
            f" gated {self.line_gated}"
            f"\n  heading NIS mean {self.heading_nis_mean:.4f} over {self.heading_nis_n} (1 dof),"
            f" bounds [{self.heading_nis_bounds[0]:.4f}, {self.heading_nis_bounds[1]:.4f}]"
            f"\n  position error RMS: EKF {self.rms_pos_ekf_m * 1000:.2f} mm,"
            f" dead reckoning {self.rms_pos_dr_m * 1000:.1f} mm; final (mean):"
            f" EKF {self.final_pos_ekf_m * 1000:.2f} mm, DR {self.final_pos_dr_m * 1000:.1f} mm"
        )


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


class _Odometry:
    """The truth's wheel travel for the commanded (and reported) travel u, one run."""

    def __init__(self, cfg: dict[str, float], truth: Truth, rng: np.random.Generator) -> None:
        self.truth, self.rng = truth, rng
        self.delta = cfg["ekf.input_noise_delta"] * truth.wheel_var
        self.kw = cfg["ekf.wheel_var_m2_per_m"] * truth.wheel_var
        self.kt = cfg["ekf.turn_var_rad2_per_rad"] * truth.turn_var
        s_s = cfg["ekf.wheel_scale_sigma"] * truth.scale_sigma
        s_t = cfg["ekf.track_sigma"] * truth.track_sigma
        # the systematic errors: drawn once per run (a robot's wheels and track as they are)
        self.e_l, self.e_r = s_s * rng.standard_normal(2)
        self.e_t = s_t * rng.standard_normal()

    def move(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        rng = self.rng
        if self.truth.odo_model == ODO_PAPER:
            noise = np.sqrt(self.delta) * np.abs(u) * rng.standard_normal(2)
            return motion(MIDPOINT, TRACK_M, x, *(u + noise))[0]
        dl = u[0] * (1.0 + self.e_l) + math.sqrt(self.kw * abs(u[0])) * rng.standard_normal()
        dr = u[1] * (1.0 + self.e_r) + math.sqrt(self.kw * abs(u[1])) * rng.standard_normal()
        du = (u[1] - u[0]) / TRACK_M
        dth = (dr - dl) / (TRACK_M * (1.0 + self.e_t))
        dth += math.sqrt(self.kt * abs(du)) * rng.standard_normal()
        return motion_s_dth(MIDPOINT, x, 0.5 * (dl + dr), dth)


def _one_run(core: Core, rng: np.random.Generator, truth: Truth) -> dict[str, list[float]]:
    ekf = Ekf(
        core,
        START,
        ekf__predict_mode=MIDPOINT,
        ekf__odo_model=truth.odo_model,
        odom__track_m=TRACK_M,
        ts_s=TS_S,
        ekf__heading_var_rad2=HEADING_VAR_RAD2,
    )
    cfg = ekf.config()
    q_floor = np.array([cfg["ekf.q_floor_xy_m2_s"]] * 2 + [cfg["ekf.q_floor_theta_rad2_s"]])
    P0 = ekf.P
    odo = _Odometry(cfg, truth, rng)
    truth_x = np.array(START, dtype=float)
    x0 = truth_x + truth.init_sigma * np.linalg.cholesky(P0) @ rng.standard_normal(3)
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
    s_psi, s_rho = SIGMA_PSI_RAD * truth.line_sigma, SIGMA_RHO_M * truth.line_sigma
    s_head = math.sqrt(HEADING_VAR_RAD2) * truth.heading_sigma
    wp = 0
    for step in range(N_STEPS):
        v, w, wp = _command(truth_x, wp)
        u = np.array([(v - 0.5 * w * TRACK_M) * TS_S, (v + 0.5 * w * TRACK_M) * TS_S])
        truth_x = odo.move(truth_x, u)
        truth_x += np.sqrt(q_floor * TS_S) * rng.standard_normal(3)
        truth_x[2] = wrap(truth_x[2])
        dr = motion(MIDPOINT, TRACK_M, dr, *u)[0]
        assert ekf.predict(u[0], u[1], TS_S) == 0
        for alpha, r in WALLS if step not in BLIND_STEPS else ():
            psi = wrap(alpha - truth_x[2])
            rho = r - truth_x[0] * math.cos(alpha) - truth_x[1] * math.sin(alpha)
            assert rho > 0.5, "the robot left the room"
            if abs(psi) > FOV_HALF_RAD:
                continue
            meas = (
                wrap(psi + s_psi * rng.standard_normal()),
                rho + s_rho * rng.standard_normal(),
                *Rz,
            )
            rec = ekf.update_line(meas, (alpha, r, 0.0, 0.0, 0.0))
            out["line_nis"].append(rec.nis)
            out["gated"].append(float(rec.result != 0))
        phi = wrap(truth_x[2] + s_head * rng.standard_normal())
        out["head_nis"].append(ekf.update_heading(phi, HEADING_VAR_RAD2).nis)
        x, P = ekf.state()
        out["nees"].append(nees(x, P, truth_x))
        out["e_ekf"].append(math.hypot(*(x[:2] - truth_x[:2])))
        out["e_dr"].append(math.hypot(*(dr[:2] - truth_x[:2])))
    return out


def figures(core: Core, truth: Truth = Truth(), seed: int = SEED, n_runs: int = N_RUNS) -> Figures:
    rng = np.random.default_rng(seed)
    runs = [_one_run(core, rng, truth) for _ in range(n_runs)]
    nees_runs = np.array([r["nees"] for r in runs])
    line_nis = np.concatenate([r["line_nis"] for r in runs])
    head_nis = np.concatenate([r["head_nis"] for r in runs])
    e_ekf = np.array([r["e_ekf"] for r in runs])
    e_dr = np.array([r["e_dr"] for r in runs])
    lo3, hi3 = chi2_interval(3 * n_runs)
    lo2, hi2 = chi2_interval(2 * line_nis.size)
    lo1, hi1 = chi2_interval(head_nis.size)
    return Figures(
        anees=nees_runs.mean(axis=0),
        nees_bounds=(lo3 / n_runs, hi3 / n_runs),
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


ODO_IDS = {ODO_DISTANCE: "distance", ODO_PAPER: "paper"}


@pytest.fixture(scope="module", params=[ODO_DISTANCE, ODO_PAPER], ids=ODO_IDS.get)
def figs(core32: Core, request: pytest.FixtureRequest) -> Figures:
    f = figures(core32, Truth(odo_model=request.param))
    print(
        f.summary(
            f"ekf consistency, {core32.real_name} core, odo_model {ODO_IDS[request.param]},"
            f" {N_RUNS} runs x {N_STEPS} steps"
        )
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


# A truth the filter does not assume must fail the checks above, or they prove nothing: the
# odometry departures the new model is about (random wheel variance too large or too small,
# systematic scale errors larger than the filter's sigma) and the paper's model too. Departures
# of the measurements (line, heading noise, initial error) are measured the same way with the
# command line below; docs/ekf_consistency.md has the figures, and the departures too small to be
# seen in this setup.
MISMODELLED = {
    "wheel_var_x1.5": Truth(wheel_var=1.5),
    "wheel_var_x0.6": Truth(wheel_var=0.6),
    "scale_sigma_x2": Truth(scale_sigma=2.0),
    "paper_wheel_var_x1.5": Truth(odo_model=ODO_PAPER, wheel_var=1.5),
}


@pytest.mark.parametrize("name", list(MISMODELLED))
def test_checks_catch_a_mismodelled_truth(core32: Core, name: str) -> None:
    f = figures(core32, MISMODELLED[name])
    fails = f.failures()
    print(f.summary(f"mis-modelled truth {name}: fails {fails}"))
    assert fails, f"a truth with {MISMODELLED[name]} passed every check"


def main() -> None:
    """One configuration from the command line (figures for docs/ekf_consistency.md)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--double", action="store_true", help="the double core (default: float)")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--runs", type=int, default=N_RUNS)
    ap.add_argument("--paper", action="store_true", help="ekf.odo_model = 0 (delta d^2)")
    for f in ("wheel_var", "turn_var", "scale_sigma", "track_sigma"):
        ap.add_argument(f"--{f.replace('_', '-')}", type=float, default=1.0, dest=f)
    for f in ("line_sigma", "heading_sigma", "init_sigma"):
        ap.add_argument(f"--{f.replace('_', '-')}", type=float, default=1.0, dest=f)
    a = ap.parse_args()
    truth = Truth(odo_model=ODO_PAPER if a.paper else ODO_DISTANCE)
    truth = replace(
        truth,
        **{
            k: getattr(a, k)
            for k in (
                "wheel_var",
                "turn_var",
                "scale_sigma",
                "track_sigma",
                "line_sigma",
                "heading_sigma",
                "init_sigma",
            )
        },
    )
    core = load_core(double=a.double)
    f = figures(core, truth, seed=a.seed, n_runs=a.runs)
    print(f.summary(f"{core.real_name} core, seed {a.seed}, {a.runs} runs, {truth}"))
    print("  fails:", f.failures() or "none")


if __name__ == "__main__":
    main()
