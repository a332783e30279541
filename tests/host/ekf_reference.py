"""Independent double-precision NumPy model of the pose EKF (paper §II, docs/ekf.md).

Written from the equations, not from ekf.c, so that comparing the two is a real check:

- motion (eqs. 1, 3-7): s = (dl + dr)/2, dth = (dr - dl)/L, heading used for the step
  thm = th (Euler, the paper's) or th + dth/2 (midpoint); A = df/dx, W = df/d(dl, dr),
  Q = diag(delta dl^2, delta dr^2), P' = A P A^T + W Q W^T + diag(qxy, qxy, qth) dt.
- line (eqs. 8-9, 11-15): world line (alpha, r) -> robot frame psi = alpha - th,
  rho = r - x cos(alpha) - y sin(alpha), flipped to (psi + pi, -rho) when rho < 0.
  The map covariance is carried into (psi, rho) by J = d(psi, rho)/d(alpha, r).
- heading: nu = wrap(phi - th), H = [0 0 1].
- every update: NIS = nu^T S^-1 nu gated by the chi-square quantile, Joseph-form P.

Angles are wrapped to (-pi, pi]. Nothing here calls the C core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EULER = 0
MIDPOINT = 1

OK = 0
ERR_GATE = -6  # LLOC_ERR_GATE in types.h


def wrap(a: float) -> float:
    """Angle to (-pi, pi]."""
    r = math.remainder(a, 2.0 * math.pi)  # in [-pi, pi]
    return r + 2.0 * math.pi if r <= -math.pi else r


def _norm_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def chi2_quantile(dof: int, p: float) -> float:
    """Chi-square quantile for 1 or 2 degrees of freedom (exact to ~1e-15 relative).

    dof 2: the exponential distribution, -2 ln(1 - p). dof 1: the square of the normal
    quantile at (1 + p)/2, found by bisection on erfc (slow but independent of any polynomial
    approximation the C core may use).
    """
    if not 0.0 < p < 1.0:
        raise ValueError("p must be in (0, 1)")
    if dof == 2:
        return -2.0 * math.log1p(-p)
    if dof != 1:
        raise ValueError("dof must be 1 or 2")
    # P(|Z| <= z) = p  <=>  erfc(z / sqrt 2) = 1 - p; bisection on a monotone function.
    lo, hi = 0.0, 40.0
    target = 1.0 - p
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if math.erfc(mid / math.sqrt(2.0)) > target:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 4e-16 * hi:
            break
    z = 0.5 * (lo + hi)
    return z * z


def motion(
    mode: int, track_m: float, x: np.ndarray, dl_m: float, dr_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x' = f(x, dl, dr), A = df/dx (3x3), W = df/d(dl, dr) (3x2)."""
    s = 0.5 * (dl_m + dr_m)
    dth = (dr_m - dl_m) / track_m
    if mode == EULER:
        thm = x[2]
        dthm_ddl, dthm_ddr = 0.0, 0.0
    elif mode == MIDPOINT:
        thm = x[2] + 0.5 * dth
        dthm_ddl, dthm_ddr = -0.5 / track_m, 0.5 / track_m
    else:
        raise ValueError("mode")
    c, sn = math.cos(thm), math.sin(thm)
    xo = np.array([x[0] + s * c, x[1] + s * sn, wrap(x[2] + dth)])
    A = np.array([[1.0, 0.0, -s * sn], [0.0, 1.0, s * c], [0.0, 0.0, 1.0]])
    # d/d(dl): ds/ddl = 1/2, d(thm)/ddl as above; likewise for dr.
    W = np.array(
        [
            [0.5 * c - s * sn * dthm_ddl, 0.5 * c - s * sn * dthm_ddr],
            [0.5 * sn + s * c * dthm_ddl, 0.5 * sn + s * c * dthm_ddr],
            [-1.0 / track_m, 1.0 / track_m],
        ]
    )
    return xo, A, W


def _cov2(c: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    return np.array([[c[0], c[1]], [c[1], c[2]]], dtype=float)


def line_expected(
    x: np.ndarray, alpha_rad: float, r_m: float, cov_map: np.ndarray
) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
    """(psi, rho, J Cm J^T, H = d(psi, rho)/dx, J = d(psi, rho)/d(alpha, r))."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    psi = alpha_rad - x[2]
    rho = r_m - x[0] * ca - x[1] * sa
    sg = 1.0
    if rho < 0.0:
        rho, psi, sg = -rho, psi + math.pi, -1.0
    psi = wrap(psi)
    H = np.array([[0.0, 0.0, -1.0], [-sg * ca, -sg * sa, 0.0]])
    J = np.array([[1.0, 0.0], [sg * (x[0] * sa - x[1] * ca), sg]])
    return psi, rho, J @ cov_map @ J.T, H, J


@dataclass
class Record:
    """What one update did (mirrors lloc_ekf_rec_t)."""

    result: int
    innov: np.ndarray
    S: np.ndarray
    nis: float
    test_ratio: float


@dataclass
class RefEkf:
    """The filter. Parameters are the core's config values (names as in config.h)."""

    x: np.ndarray
    P: np.ndarray
    track_m: float = 0.6
    predict_mode: int = MIDPOINT
    input_noise_delta: float = 0.01
    q_floor_xy_m2_s: float = 1e-6
    q_floor_theta_rad2_s: float = 1e-6
    gate_prob: float = 0.999
    gate1: float = field(init=False)
    gate2: float = field(init=False)

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=float).copy()
        self.P = np.asarray(self.P, dtype=float).copy()
        self.gate1 = chi2_quantile(1, self.gate_prob)
        self.gate2 = chi2_quantile(2, self.gate_prob)

    def predict(self, dl_m: float, dr_m: float, dt_s: float) -> None:
        xo, A, W = motion(self.predict_mode, self.track_m, self.x, dl_m, dr_m)
        d = self.input_noise_delta
        Q = np.diag([d * dl_m * dl_m, d * dr_m * dr_m])
        qf = np.diag([self.q_floor_xy_m2_s, self.q_floor_xy_m2_s, self.q_floor_theta_rad2_s])
        self.x = xo
        self.P = A @ self.P @ A.T + W @ Q @ W.T + qf * dt_s

    def _update(self, nu: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float) -> Record:
        S = H @ self.P @ H.T + R
        Sinv = np.linalg.inv(S)
        nis = float(nu @ Sinv @ nu)
        rec = Record(OK, nu, S, nis, nis / gate)
        if nis > gate:
            rec.result = ERR_GATE
            return rec
        K = self.P @ H.T @ Sinv
        x = self.x + K @ nu
        x[2] = wrap(x[2])
        IKH = np.eye(3) - K @ H
        self.x = x
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T
        return rec

    def expected_line(
        self, map_line: tuple[float, float, float, float, float]
    ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(psi_hat, rho_hat, carried map cov, H) of map_line = (alpha, r, caa, cab, cbb)."""
        psi, rho, Cm, H, _ = line_expected(self.x, map_line[0], map_line[1], _cov2(map_line[2:]))
        return psi, rho, Cm, H

    def update_line(
        self,
        meas: tuple[float, float, float, float, float],
        map_line: tuple[float, float, float, float, float],
    ) -> Record:
        """meas = (psi, rho, var_psi, cov, var_rho) in the robot frame; map_line likewise."""
        psi_h, rho_h, Cm, H = self.expected_line(map_line)
        psi_z, rho_z = meas[0], meas[1]
        Rz = _cov2(meas[2:])
        if abs(wrap(psi_z - psi_h)) > 0.5 * math.pi:
            # The same line written the other way round: (psi + pi, -rho); cov(psi, rho) flips sign.
            psi_z, rho_z = psi_z + math.pi, -rho_z
            Rz[0, 1] = Rz[1, 0] = -Rz[0, 1]
        nu = np.array([wrap(psi_z - psi_h), rho_z - rho_h])
        return self._update(nu, H, Rz + Cm, self.gate2)

    def update_heading(self, phi_rad: float, var_rad2: float) -> Record:
        nu = np.array([wrap(phi_rad - self.x[2])])
        H = np.array([[0.0, 0.0, 1.0]])
        return self._update(nu, H, np.array([[var_rad2]]), self.gate1)


def nees(x_est: np.ndarray, P: np.ndarray, x_true: np.ndarray) -> float:
    """Normalised estimation error squared, theta error wrapped."""
    e = np.asarray(x_est, dtype=float) - np.asarray(x_true, dtype=float)
    e[2] = wrap(e[2])
    return float(e @ np.linalg.solve(P, e))


def chi2_interval(dof: int, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided chi-square interval for large dof by Wilson-Hilferty (cube of a normal)."""
    lo_p, hi_p = 0.5 * (1.0 - prob), 0.5 * (1.0 + prob)

    def zq(p: float) -> float:  # normal quantile by bisection
        lo, hi = -40.0, 40.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _norm_cdf(mid) < p:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def q(p: float) -> float:
        a = 2.0 / (9.0 * dof)
        return dof * (1.0 - a + zq(p) * math.sqrt(a)) ** 3

    return q(lo_p), q(hi_p)
