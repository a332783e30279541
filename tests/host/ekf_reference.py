"""Independent double-precision NumPy model of the pose EKF (paper §II, docs/ekf.md).

Written from the equations of docs/ekf.md, not from ekf.c, so that comparing the two is a real
check:

- motion (eqs. 1, 3-7; §2): s = (dl + dr)/2, dth = (dr - dl)/L, heading used for the step
  thm = th (Euler, the paper's) or th + dth/2 (midpoint); A = df/dx, W = df/d(dl, dr),
  g = df/d(dth) at fixed s, B = df/d(eps_l, eps_r, eps_t) = [W_l dl, W_r dr, -dth g].
  Input noise (§2.1): the paper's Q = diag(delta dl^2, delta dr^2) (odo_model 0), or the distance
  model (odo_model 1, default) Q = diag(k_w |dl|, k_w |dr|), q_turn = k_t |dth| through g, and the
  systematic wheel-scale / track errors as consider parameters c with Sigma_c = diag(s_s^2, s_s^2,
  s_t^2): P' = A P A^T + A C_c B^T + B C_c^T A^T + B Sigma_c B^T + W Q W^T + g q_turn g^T + floor,
  C_c' = A C_c + B Sigma_c. Every other consider block moves by A.
- line (eqs. 8-9, 11-15; §3): world line (alpha, r) -> robot frame psi = alpha - th,
  rho = r - x cos(alpha) - y sin(alpha), flipped to (psi + pi, -rho) when rho < 0; the measured line
  re-expressed as (psi + pi, -rho) when it points the other way. J = d(psi, rho)/d(alpha, r).
  Noise form (lloc_ekf_update_line): R = R_z + J Sigma_map J^T.
  Consider form (§3.1, lloc_ekf_update_map_line): one block per map line (D = J, Sigma = the map
  line's covariance + diag(0, lrf_bias^2)); S = H P H^T + H Z + Z^T H^T + sum D Sigma D^T + R_z,
  Z = sum C D^T,
  K = (P H^T + Z) S^-1, P' = M P M^T - M Z K^T - K Z^T M^T + K (sum D Sigma D^T + R_z) K^T,
  M = I - K H, C_b' = M C_b - K D_b Sigma_b for the blocks in the measurement, M C_j for the rest.
- heading (§4): nu = wrap(phi - th), H = [0 0 1]; with an anchored map (the state is the pose in
  its frame, §3.1) the camera sees the world's heading: the anchor is a block with D = [0 0 1],
  Sigma = the anchor's P.
- an anchored map (§3.1, "A first-scan map"): placed from the current estimate, the state moves
  into its frame: P = diag(1e-8, 1e-8, 1e-8), every cross-covariance zero; the world covariance is
  P + J P_a J^T + J C_a^T + C_a J^T, J = [[1, 0, -(y - y0)], [0, 1, x - x0], [0, 0, 1]].
- every update (§5): R's diagonal floored at 64 eps (the rest of S)_ii, S positive definite, NIS
  gated by the chi-square quantile, Joseph-form P, the updated P checked positive definite.
  "The rest of S" is S without R: H P H^T in the noise form, H P H^T + H Z + Z^T H^T + D Sigma D^T
  in the consider form.
- consider bookkeeping (ekf.h): a new map forgets the map-line slots and the anchor's
  cross-covariance (keeps the odometry's) and takes the new map's anchor, if any; a pose set from
  outside forgets every cross-covariance and keeps the anchor.

Angles are wrapped to (-pi, pi]. Nothing here calls the C core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EULER = 0
MIDPOINT = 1
ODO_PAPER = 0
ODO_DISTANCE = 1
MAP_NOISE = 0
MAP_CONSIDER = 1

OK = 0
ERR_NONFINITE = -3  # LLOC_ERR_* in types.h
ERR_NOT_PD = -5
ERR_GATE = -6

EPS64 = float(np.finfo(np.float64).eps)
EPS32 = float(np.finfo(np.float32).eps)
R_FLOOR_EPS = 64.0  # §5: R_ii >= 64 eps (the rest of S)_ii
# P right after an anchored map was placed (LLOC_EKF_ANCHOR_P_M2 / _RAD2 of ekf.h)
ANCHOR_P_M2 = 1e-8
ANCHOR_P_RAD2 = 1e-8
P_PD_MARGIN_EPS = 8.0  # §5: the updated P passes LDL^T with margin 8 eps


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


def _k(mode: int) -> float:
    if mode == EULER:
        return 0.0
    if mode == MIDPOINT:
        return 0.5
    raise ValueError("mode")


def motion_s_dth(mode: int, x: np.ndarray, s_m: float, dth_rad: float) -> np.ndarray:
    """x' = f(x, s, dth): the kinematics on axle travel and heading change (truth simulation and
    the finite-difference check of g)."""
    thm = x[2] + _k(mode) * dth_rad
    return np.array([x[0] + s_m * math.cos(thm), x[1] + s_m * math.sin(thm), wrap(x[2] + dth_rad)])


def motion(
    mode: int, track_m: float, x: np.ndarray, dl_m: float, dr_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x' = f(x, dl, dr), A = df/dx (3x3), W = df/d(dl, dr) (3x2)."""
    xo, A, W, _, _ = motion_jacobians(mode, track_m, x, dl_m, dr_m)
    return xo, A, W


def motion_jacobians(
    mode: int, track_m: float, x: np.ndarray, dl_m: float, dr_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x', A, W, g, B): g = df/d(dth) at fixed s (3), B = df/d(eps_l, eps_r, eps_t) (3x3) for the
    true travel d_i (1 + eps_i) and the true track L (1 + eps_t), at eps = 0."""
    k = _k(mode)
    s = 0.5 * (dl_m + dr_m)
    dth = (dr_m - dl_m) / track_m
    thm = x[2] + k * dth
    c, sn = math.cos(thm), math.sin(thm)
    xo = motion_s_dth(mode, x, s, dth)
    A = np.array([[1.0, 0.0, -s * sn], [0.0, 1.0, s * c], [0.0, 0.0, 1.0]])
    g = np.array([-k * s * sn, k * s * c, 1.0])
    # chain rule through (s, dth): ds/d(dl, dr) = (1/2, 1/2), d(dth)/d(dl, dr) = (-1/L, 1/L);
    # df/ds = (cos thm, sin thm, 0), df/d(dth) = g.
    dfds = np.array([c, sn, 0.0])
    W = np.column_stack([0.5 * dfds - g / track_m, 0.5 * dfds + g / track_m])
    B = np.column_stack([W[:, 0] * dl_m, W[:, 1] * dr_m, -dth * g])
    return xo, A, W, g, B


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


def anchor_jacobian(alpha_rad: float, anchor_pose: np.ndarray) -> np.ndarray:
    """G = d(alpha, r)/d(x0, y0, th0) of a line placed from the anchor pose (§3.1), 2x3."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    x0, y0 = anchor_pose[0], anchor_pose[1]
    return np.array([[0.0, 0.0, 1.0], [ca, sa, -x0 * sa + y0 * ca]])


def place_line(pose: np.ndarray, psi_rad: float, rho_m: float) -> tuple[float, float]:
    """A robot-frame line (psi, rho) seen from pose, in the world frame (alpha, r), canonical
    (r >= 0): the inverse of line_expected. Only for checking G by finite differences."""
    alpha = psi_rad + pose[2]
    r = rho_m + pose[0] * math.cos(alpha) + pose[1] * math.sin(alpha)
    if r < 0.0:
        alpha, r = alpha + math.pi, -r
    return wrap(alpha), r


@dataclass
class RefMap:
    """A map as the EKF sees it: lines (alpha, r, 2x2 covariance), optionally anchored (§3.1)."""

    lines: list[tuple[float, float, np.ndarray]]
    anchor_pose: np.ndarray | None = None
    anchor_P: np.ndarray | None = None

    @property
    def anchored(self) -> bool:
        return self.anchor_pose is not None

    def cov_total(self, i: int) -> np.ndarray:
        """The line's own covariance plus G P_a G^T of the anchor (lloc_map_line_cov_total)."""
        alpha, _, C = self.lines[i]
        if self.anchor_pose is None or self.anchor_P is None:
            return C.copy()
        G = anchor_jacobian(alpha, self.anchor_pose)
        return C + G @ self.anchor_P @ G.T


@dataclass
class Record:
    """What one update did (mirrors lloc_ekf_rec_t)."""

    result: int
    innov: np.ndarray
    S: np.ndarray
    nis: float
    test_ratio: float


STATS_KEYS = (
    "predicts",
    "line_fused",
    "line_gated",
    "heading_fused",
    "heading_gated",
    "rejected_nonfinite",
    "rejected_not_pd",
)

# A consider block of one measurement: (key, D = d(meas)/d(consider), Sigma of the consider).
# key: ("slot", map_idx) or ("anchor", 0).
_Block = tuple[tuple[str, int], np.ndarray, np.ndarray]


def _pd_ldl(P: np.ndarray, margin: float) -> bool:
    """LDL^T of a symmetric matrix: every pivot > margin * its diagonal entry."""
    n = P.shape[0]
    L = np.eye(n)
    d = np.zeros(n)
    for j in range(n):
        d[j] = P[j, j] - sum(L[j, k] ** 2 * d[k] for k in range(j))
        if not d[j] > margin * P[j, j]:
            return False
        for i in range(j + 1, n):
            L[i, j] = (P[i, j] - sum(L[i, k] * L[j, k] * d[k] for k in range(j))) / d[j]
    return True


@dataclass
class RefEkf:
    """The filter. Parameters are the core's config values (names as in the parameter table).

    eps is the machine epsilon of the build being modelled (the float guards of §5 scale with
    it): EPS64 for the double build, EPS32 for the float build. R's floor is relative to the
    whole rest of S (H P H^T + H Z + Z^T H^T + D Sigma D^T).
    """

    x: np.ndarray
    P: np.ndarray
    track_m: float = 0.6
    predict_mode: int = MIDPOINT
    input_noise_delta: float = 0.01
    q_floor_xy_m2_s: float = 1e-6
    q_floor_theta_rad2_s: float = 1e-6
    gate_prob: float = 0.999
    odo_model: int = ODO_DISTANCE
    wheel_var_m2_per_m: float = 1e-4
    turn_var_rad2_per_rad: float = 1e-4
    wheel_scale_sigma: float = 0.005
    track_sigma: float = 0.01
    map_model: int = MAP_CONSIDER
    lrf_bias_sigma_m: float = 0.01
    eps: float = EPS64
    gate1: float = field(init=False)
    gate2: float = field(init=False)
    odo_C: np.ndarray = field(init=False)  # cov(pose error, (eps_l, eps_r, eps_t)), 3x3
    anchor_C: np.ndarray = field(init=False)  # cov(pose error in the map frame, anchor error)
    anchor_on: bool = field(init=False)
    anchor_pose: np.ndarray = field(init=False)
    anchor_P: np.ndarray = field(init=False)
    slots: dict[int, np.ndarray] = field(init=False)  # map_idx -> cov(pose error, line error) 3x2
    stats: dict[str, int] = field(init=False)

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=float).copy()
        self.P = np.asarray(self.P, dtype=float).copy()
        self.gate1 = chi2_quantile(1, self.gate_prob)
        self.gate2 = chi2_quantile(2, self.gate_prob)
        self.stats = dict.fromkeys(STATS_KEYS, 0)
        self.consider_reset()

    @classmethod
    def from_config(
        cls, cfg: dict[str, float], x: np.ndarray, P: np.ndarray, eps: float = EPS64
    ) -> RefEkf:
        """A model with the C core's configuration (a dict of parameter name -> value)."""
        e = {k[4:]: v for k, v in cfg.items() if k.startswith("ekf.")}
        return cls(
            x,
            P,
            track_m=cfg["odom.track_m"],
            predict_mode=int(e["predict_mode"]),
            input_noise_delta=e["input_noise_delta"],
            q_floor_xy_m2_s=e["q_floor_xy_m2_s"],
            q_floor_theta_rad2_s=e["q_floor_theta_rad2_s"],
            gate_prob=e["gate_prob"],
            odo_model=int(e["odo_model"]),
            wheel_var_m2_per_m=e["wheel_var_m2_per_m"],
            turn_var_rad2_per_rad=e["turn_var_rad2_per_rad"],
            wheel_scale_sigma=e["wheel_scale_sigma"],
            track_sigma=e["track_sigma"],
            map_model=int(e["map_model"]),
            lrf_bias_sigma_m=e["lrf_bias_sigma_m"],
            eps=eps,
        )

    # ---- consider state bookkeeping ----------------------------------------------------------
    def _take_anchor(self, rmap: RefMap | None) -> None:
        on = rmap is not None and rmap.anchor_pose is not None and rmap.anchor_P is not None
        self.anchor_on = on
        self.anchor_pose = np.array(rmap.anchor_pose, dtype=float) if on else np.zeros(3)
        self.anchor_P = np.array(rmap.anchor_P, dtype=float) if on else np.zeros((3, 3))
        self.anchor_C = np.zeros((3, 3))

    def consider_reset(self, rmap: RefMap | None = None) -> None:
        """A new map (lloc_ekf_consider_reset, docs/ekf.md §3.1 "Slots"): every map-line slot
        forgotten, the anchor's cross-covariance zero, the anchor that of rmap (an anchored map
        placed elsewhere) or none; the odometry's cross-covariance is kept."""
        if not hasattr(self, "odo_C"):
            self.odo_C = np.zeros((3, 3))
        self._take_anchor(rmap)
        self.slots = {}

    def consider_anchor(self, rmap: RefMap) -> None:
        """rmap was just placed from the current estimate: the state moves into its frame, where
        the robot is at the frame's defining pose (P tiny, every cross-covariance zero)."""
        self._take_anchor(rmap)
        self.slots = {}
        if self.anchor_on:
            self.P = np.diag([ANCHOR_P_M2, ANCHOR_P_M2, ANCHOR_P_RAD2])
            self.odo_C = np.zeros((3, 3))

    def set_state(self, x: np.ndarray, P: np.ndarray) -> None:
        """A pose from outside: its error is its own, every cross-covariance is forgotten, the
        odometry's too; the anchor stays (the pose is taken as in the map's frame)."""
        self.x = np.asarray(x, dtype=float).copy()
        self.x[2] = wrap(self.x[2])
        self.P = np.asarray(P, dtype=float).copy()
        self.slots = {}
        self.anchor_C = np.zeros((3, 3))
        self.odo_C = np.zeros((3, 3))

    def world_cov(self) -> np.ndarray:
        """The pose's covariance in the world: P, or with an anchored map the anchor's share on
        top (the map frame turned about the anchor point)."""
        if not self.anchor_on:
            return self.P.copy()
        J = np.eye(3)
        J[0, 2] = -(self.x[1] - self.anchor_pose[1])
        J[1, 2] = self.x[0] - self.anchor_pose[0]
        W = self.P + J @ self.anchor_P @ J.T + J @ self.anchor_C.T + self.anchor_C @ J.T
        return np.asarray(0.5 * (W + W.T), dtype=np.float64)

    def slot_C(self, map_idx: int) -> np.ndarray:
        return self.slots.get(map_idx, np.zeros((3, 2)))

    def _C(self, key: tuple[str, int]) -> np.ndarray:
        return self.anchor_C if key[0] == "anchor" else self.slot_C(key[1])

    # ---- prediction --------------------------------------------------------------------------
    def odo_noise(self, dl_m: float, dr_m: float) -> tuple[np.ndarray, float, np.ndarray]:
        """(Q 2x2, q_turn, Sigma_c 3x3) of one step for the configured odometry model."""
        if self.odo_model == ODO_PAPER:
            d = self.input_noise_delta
            return np.diag([d * dl_m * dl_m, d * dr_m * dr_m]), 0.0, np.zeros((3, 3))
        kw, kt = self.wheel_var_m2_per_m, self.turn_var_rad2_per_rad
        dth = (dr_m - dl_m) / self.track_m
        ss, st = self.wheel_scale_sigma**2, self.track_sigma**2
        return np.diag([kw * abs(dl_m), kw * abs(dr_m)]), kt * abs(dth), np.diag([ss, ss, st])

    def predict(self, dl_m: float, dr_m: float, dt_s: float) -> int:
        if not all(math.isfinite(v) for v in (dl_m, dr_m, dt_s)):
            self.stats["rejected_nonfinite"] += 1
            return ERR_NONFINITE
        xo, A, W, g, B = motion_jacobians(self.predict_mode, self.track_m, self.x, dl_m, dr_m)
        Q, q_turn, Sc = self.odo_noise(dl_m, dr_m)
        qf = np.diag([self.q_floor_xy_m2_s, self.q_floor_xy_m2_s, self.q_floor_theta_rad2_s])
        Cc = self.odo_C
        P = (
            A @ self.P @ A.T
            + A @ Cc @ B.T
            + B @ Cc.T @ A.T
            + B @ Sc @ B.T
            + W @ Q @ W.T
            + q_turn * np.outer(g, g)
            + qf * dt_s
        )
        self.x = xo
        self.P = 0.5 * (P + P.T)
        self.odo_C = A @ Cc + B @ Sc
        self.anchor_C = A @ self.anchor_C
        self.slots = {k: A @ C for k, C in self.slots.items()}
        self.stats["predicts"] += 1
        return OK

    # ---- updates -----------------------------------------------------------------------------
    def _fuse(
        self, nu: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float, blocks: list[_Block]
    ) -> Record:
        """Generalised update (§3.1, §5). R is the noise part (R_z, plus J Sigma J^T in the
        noise form); blocks the consider blocks this measurement depends on (may be empty)."""
        m = len(nu)
        Z = np.zeros((3, m))
        DSD = np.zeros((m, m))
        for key, D, Sg in blocks:
            Z += self._C(key) @ D.T
            DSD += D @ Sg @ D.T
        rest = H @ self.P @ H.T + H @ Z + Z.T @ H.T + DSD
        R = R.copy()
        for i in range(m):
            R[i, i] = max(R[i, i], R_FLOOR_EPS * self.eps * rest[i, i])
        S = rest + R
        S = 0.5 * (S + S.T)
        pd = all(S[i, i] > 0.0 for i in range(m)) and (
            m == 1 or np.linalg.det(S) > self.eps * S[0, 0] * S[1, 1]
        )
        if not pd:
            self.stats["rejected_not_pd"] += 1
            return Record(ERR_NOT_PD, nu, S, math.nan, math.nan)
        Sinv = np.linalg.inv(S)
        nis = float(nu @ Sinv @ nu)
        rec = Record(OK, nu, S, nis, nis / gate)
        kind = "line" if m == 2 else "heading"
        if nis > gate:
            rec.result = ERR_GATE
            self.stats[f"{kind}_gated"] += 1
            return rec
        K = (self.P @ H.T + Z) @ Sinv
        M = np.eye(3) - K @ H
        P = M @ self.P @ M.T - M @ Z @ K.T - K @ Z.T @ M.T + K @ (DSD + R) @ K.T
        P = 0.5 * (P + P.T)
        if not _pd_ldl(P, P_PD_MARGIN_EPS * self.eps):
            rec.result = ERR_NOT_PD
            self.stats["rejected_not_pd"] += 1
            return rec
        x = self.x + K @ nu
        x[2] = wrap(x[2])
        self.x = x
        self.P = P
        # every consider block moves by M; those in the measurement lose K D Sigma
        involved = {key: (D, Sg) for key, D, Sg in blocks}
        self.odo_C = M @ self.odo_C
        newC = {key: M @ self._C(key) for key in involved}
        for key, (D, Sg) in involved.items():
            newC[key] -= K @ D @ Sg
        self.anchor_C = newC.get(("anchor", 0), M @ self.anchor_C)
        slots = {k: M @ C for k, C in self.slots.items()}
        for key, C in newC.items():
            if key[0] == "slot":
                slots[key[1]] = C
        self.slots = slots
        self.stats[f"{kind}_fused"] += 1
        return rec

    def expected_line(
        self, map_line: tuple[float, float, float, float, float]
    ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(psi_hat, rho_hat, carried map cov, H) of map_line = (alpha, r, caa, cab, cbb)."""
        psi, rho, Cm, H, _ = line_expected(self.x, map_line[0], map_line[1], _cov2(map_line[2:]))
        return psi, rho, Cm, H

    def _line_innov(
        self, meas: tuple[float, float, float, float, float], alpha: float, r: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(nu, R_z, H, J) of a measured line against world line (alpha, r)."""
        psi_h, rho_h, _, H, J = line_expected(self.x, alpha, r, np.zeros((2, 2)))
        psi_z, rho_z = meas[0], meas[1]
        Rz = _cov2(meas[2:])
        if abs(wrap(psi_z - psi_h)) > 0.5 * math.pi:
            # The same line written the other way round: (psi + pi, -rho); cov(psi, rho) flips sign.
            psi_z, rho_z = psi_z + math.pi, -rho_z
            Rz[0, 1] = Rz[1, 0] = -Rz[0, 1]
        return np.array([wrap(psi_z - psi_h), rho_z - rho_h]), Rz, H, J

    def update_line(
        self,
        meas: tuple[float, float, float, float, float],
        map_line: tuple[float, float, float, float, float],
    ) -> Record:
        """The noise form (lloc_ekf_update_line): meas = (psi, rho, var_psi, cov, var_rho) in the
        robot frame; map_line = (alpha, r, caa, cab, cbb) in the world frame."""
        nu, Rz, H, J = self._line_innov(meas, map_line[0], map_line[1])
        return self._fuse(nu, H, Rz + J @ _cov2(map_line[2:]) @ J.T, self.gate2, [])

    def update_map_line(
        self, meas: tuple[float, float, float, float, float], rmap: RefMap, map_idx: int
    ) -> Record:
        """Line matched to map line map_idx (lloc_ekf_update_map_line), as ekf.map_model says.
        The anchor block takes part when the map is anchored and the anchor is on."""
        alpha, r, Cm = rmap.lines[map_idx]
        if self.map_model == MAP_NOISE:
            return self.update_line(meas, (alpha, r, Cm[0, 0], Cm[0, 1], Cm[1, 1]))
        nu, Rz, H, J = self._line_innov(meas, alpha, r)
        sb2 = self.lrf_bias_sigma_m**2
        blocks: list[_Block] = [(("slot", map_idx), J, Cm + np.diag([0.0, sb2]))]
        return self._fuse(nu, H, Rz, self.gate2, blocks)

    def update_heading(self, phi_rad: float, var_rad2: float) -> Record:
        nu = np.array([wrap(phi_rad - self.x[2])])
        H = np.array([[0.0, 0.0, 1.0]])
        blocks: list[_Block] = []
        if self.anchor_on:  # the camera sees the world's heading: theta + the anchor's
            blocks.append((("anchor", 0), np.array([[0.0, 0.0, 1.0]]), self.anchor_P))
        return self._fuse(nu, H, np.array([[var_rad2]]), self.gate1, blocks)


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
