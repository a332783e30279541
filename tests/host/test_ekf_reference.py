"""The C EKF against the independent NumPy model (ekf_reference.py) on the same random inputs.

Inputs are drawn on the fly from the model's own state (measurements consistent with its
innovation covariance, plus deliberate outliers), then fed to both filters. Inputs whose model
gate test ratio falls within GATE_MARGIN of 1 are redrawn: there a rounding difference could
legitimately flip the decision.

A sequence mixes predictions (both odometry models: the paper's delta d^2 and the distance model
with its systematic consider parameters), heading updates, noise-form line updates
(lloc_ekf_update_line) and consider-form map-line updates (lloc_ekf_update_map_line) against a
given map with random SPD line covariances and against an anchored first-scan map; now and then a
new map (consider_reset, consider_anchor) or a pose set from outside. After every step the pose,
P, and every consider cross-covariance (odo_C, anchor_C, the slot of every map line) are compared,
and so are every accept/reject decision and, at the end, the stats counters.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from ekf_reference import (
    EPS32,
    EPS64,
    ERR_GATE,
    MAP_NOISE,
    ODO_DISTANCE,
    ODO_PAPER,
    OK,
    STATS_KEYS,
    RefEkf,
    RefMap,
    anchor_jacobian,
    chi2_quantile,
    line_expected,
    motion,
    motion_jacobians,
    motion_s_dth,
    place_line,
    wrap,
)

from lineloc.core import Core, Ekf

TRACK_M = 0.6
GATE_MARGIN = 0.03  # redraw inputs with |test_ratio - 1| < this
N_MAP_LINES = 10

# Double build: the C and the model do the same double arithmetic in (possibly) different order;
# differences are a few ulp per step and the filter does not amplify them.
TOL64_POS_M = 1e-9
TOL64_TH_RAD = 1e-9
TOL64_P_REL = 1e-9  # of the largest |P| entry, (m or rad)^2
TOL64_C_REL = 1e-9  # of sqrt(max P_ii * max Sigma_jj), the Cauchy-Schwarz bound of a cross-cov
TOL64_NIS_REL = 1e-9
TOL64_JAC = 1e-12  # motion / line Jacobians (m, rad, dimensionless), same formula in double
# Float build (the robot's): float has 24-bit mantissa (eps 6e-8); positions of a few metres carry
# ~2e-7 m rounding each step and S^-1 amplifies relative errors by cond(S). Short sequences keep
# the accumulated difference far below the 1e-4 bound; long ones are not bit-comparable at all.
TOL32_POS_M = 1e-4
TOL32_TH_RAD = 1e-4
TOL32_P_REL = 1e-4
TOL32_C_REL = 1e-4
TOL32_NIS_REL = 1e-3
TOL32_NIS_ABS = 1e-3
TOL32_JAC = 1e-5
# The float core's 1-dof quantile loses accuracy towards p -> 1 (3e-4 relative at p = 0.99999,
# 5e-6 at 0.999). A threshold that far off moves the gate's tail probability by < 1e-7: harmless.
TOL32_GATE_REL = 1e-3


@dataclass(frozen=True)
class Tol:
    pos_m: float
    th_rad: float
    p_rel: float
    c_rel: float
    nis_rel: float
    nis_abs: float


TOL64 = Tol(TOL64_POS_M, TOL64_TH_RAD, TOL64_P_REL, TOL64_C_REL, TOL64_NIS_REL, 1e-12)
TOL32 = Tol(TOL32_POS_M, TOL32_TH_RAD, TOL32_P_REL, TOL32_C_REL, TOL32_NIS_REL, TOL32_NIS_ABS)


@dataclass
class Coverage:
    predicts: int = 0
    lines: int = 0
    line_gated: int = 0
    near_lines: int = 0
    reexpressed: int = 0
    map_lines: int = 0
    map_gated: int = 0
    map_anchored: int = 0  # fused against an anchored map
    map_again: int = 0  # fused while the line's slot already held a cross-covariance
    headings: int = 0
    heading_gated: int = 0
    heading_across_pi: int = 0
    maps: int = 0
    set_states: int = 0
    errors: list[str] = field(default_factory=list)


@dataclass
class Snap:
    """Everything compared after one step."""

    x: np.ndarray
    P: np.ndarray
    odo_C: np.ndarray
    anchor_C: np.ndarray
    slots: list[np.ndarray]  # per map line index (zeros without a slot)
    sig_slot: list[float]  # max diag of each line's consider Sigma (the tolerance's scale)
    sig_anchor: float
    sig_odo: float  # max diag of the odometry's Sigma_c (0 for the paper's model)


@dataclass
class Step:
    kind: str
    rr: object  # model Record or None
    rc: object  # C UpdateRecord or None
    m: Snap
    c: Snap


def _spd2(rng: np.random.Generator, s_lo: float, s_hi: float) -> np.ndarray:
    s = rng.uniform(s_lo, s_hi, size=2)
    c = rng.uniform(-0.6, 0.6)
    return np.array([[s[0] ** 2, c * s[0] * s[1]], [c * s[0] * s[1], s[1] ** 2]])


def _spd3(rng: np.random.Generator, s_xy: float, s_th: float) -> np.ndarray:
    s = np.array([s_xy, s_xy, s_th]) * rng.uniform(0.5, 1.5, size=3)
    Lc = np.tril(rng.uniform(-0.5, 0.5, size=(3, 3)), -1) + np.eye(3)
    C = Lc @ Lc.T
    d = np.sqrt(np.diag(C))
    return C / np.outer(d, d) * np.outer(s, s)


def _cov5(angle: float, dist: float, C: np.ndarray) -> tuple[float, float, float, float, float]:
    return (angle, dist, float(C[0, 0]), float(C[0, 1]), float(C[1, 1]))


def _random_world_line(
    rng: np.random.Generator, x: np.ndarray, near_prob: float
) -> tuple[float, float, bool]:
    """(alpha, r) canonical, passing near x (|rho| < 5 cm) with near_prob, else 0.3..5 m away."""
    alpha = rng.uniform(-math.pi, math.pi)
    near = bool(rng.random() < near_prob)
    off = rng.uniform(-0.05, 0.05) if near else rng.uniform(0.3, 5.0)
    r = x[0] * math.cos(alpha) + x[1] * math.sin(alpha) + off
    if r < 0.0:
        r, alpha = -r, wrap(alpha + math.pi)
    return alpha, r, near


def _map_row(alpha: float, r: float, C: np.ndarray) -> list[float]:
    """A map row x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb: 2 m of the line around its foot."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    fx, fy = r * ca, r * sa
    return [fx + sa, fy - ca, fx - sa, fy + ca, alpha, r, C[0, 0], C[0, 1], C[1, 1]]


def _measure(
    rng: np.random.Generator,
    psi_h: float,
    rho_h: float,
    S: np.ndarray,
    gate2: float,
    Rz: np.ndarray,
) -> tuple[float, float, float, float, float]:
    """A canonical robot-frame measurement ~ N((psi_h, rho_h), S), sometimes near the gate or
    a gross outlier; (psi, rho, R_z) as the extractor reports it."""
    n = rng.standard_normal(2)
    if rng.random() < 0.15:  # probe the gate: NIS set to 0.7..1.4 times the threshold
        n *= math.sqrt(rng.uniform(0.7, 1.4) * gate2 / float(n @ n))
    z = np.array([psi_h, rho_h]) + np.linalg.cholesky(S) @ n
    if rng.random() < 0.06:  # gross outlier (a wrong match)
        z[1] += rng.choice([-1.0, 1.0]) * 0.8
    psi_z, rho_z = z[0], z[1]
    Rz = Rz.copy()
    if rho_z < 0.0:  # canonical, as the extractor reports it; cov(psi, rho) changes sign
        psi_z, rho_z = psi_z + math.pi, -rho_z
        Rz = Rz * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return _cov5(wrap(psi_z), rho_z, Rz)


class Runner:
    """Drives the C filter and the model with the same inputs and records both after each step."""

    def __init__(self, core: Core, mode: int, odo_model: int, seed: int, eps: float) -> None:
        self.rng = np.random.default_rng(seed)
        pose0 = (self.rng.uniform(-2, 2), self.rng.uniform(-2, 2), math.pi - 0.05)
        self.ekf = Ekf(
            core, pose0, ekf__predict_mode=mode, ekf__odo_model=odo_model, odom__track_m=TRACK_M
        )
        _, P0 = self.ekf.state()
        self.ref = RefEkf.from_config(self.ekf.config(), np.array(pose0), P0, eps=eps)
        assert self.ref.odo_model == odo_model and self.ref.predict_mode == mode
        self.rmap = RefMap([])
        self.cov = Coverage()
        self.steps: list[Step] = []

    # ---- snapshots ---------------------------------------------------------------------------
    def _sigmas(self) -> tuple[list[float], float, float]:
        sb2 = self.ref.lrf_bias_sigma_m**2
        sig = [float(max(C[0, 0], C[1, 1] + sb2)) for _, _, C in self.rmap.lines]
        sa = float(np.max(np.diag(self.rmap.anchor_P))) if self.rmap.anchor_P is not None else 0.0
        so = float(np.max(np.diag(self.ref.odo_noise(0.0, 0.0)[2])))
        return sig, sa, so

    def _snap_model(self) -> Snap:
        r = self.ref
        sig, sa, so = self._sigmas()
        anchor = r.anchor_C if r.anchor_on else np.zeros((3, 3))
        slots = [r.slot_C(i).copy() for i in range(len(self.rmap.lines))]
        return Snap(r.x.copy(), r.P.copy(), r.odo_C.copy(), anchor.copy(), slots, sig, sa, so)

    def _snap_c(self) -> Snap:
        e = self.ekf
        x, P = e.state()
        sig, sa, so = self._sigmas()
        a = e.anchor_C()
        slots = []
        for i in range(len(self.rmap.lines)):
            C = e.slot_C(i)
            slots.append(np.zeros((3, 2)) if C is None else C)
        anchor = np.zeros((3, 3)) if a is None else a
        return Snap(x, P, e.odo_C(), anchor, slots, sig, sa, so)

    def _record(self, kind: str, rr: object = None, rc: object = None) -> None:
        self.steps.append(Step(kind, rr, rc, self._snap_model(), self._snap_c()))

    # ---- events ------------------------------------------------------------------------------
    def new_map(self, anchored: bool) -> None:
        """A given map (random SPD covariances) or one placed from the current estimate (its
        lines carry only their fit covariance, the map the anchor). Both filters forget their
        cross-covariances; with the anchored map they move into its frame (P tiny)."""
        rng, x = self.rng, self.ref.x
        rows = []
        for _ in range(N_MAP_LINES):
            alpha, r, _ = _random_world_line(rng, x, 0.2)
            if anchored:
                C = _spd2(rng, 1e-3, 1e-2)  # the fit part
            else:
                C = np.zeros((2, 2)) if rng.random() < 0.15 else _spd2(rng, 1e-3, 2e-2)
            rows.append(_map_row(alpha, r, C))
        if anchored:
            self.ekf.set_map(rows, anchor_pose=self.ref.x, anchor_P=self.ref.P)
        else:
            self.ekf.set_map(rows)
        stored, anchor = self.ekf.map_rows()  # canonical and in the core's precision
        assert stored.shape == (N_MAP_LINES, 9) and (anchor is not None) == anchored
        lines = [(float(s[4]), float(s[5]), np.array([[s[6], s[7]], [s[7], s[8]]])) for s in stored]
        self.rmap = RefMap(lines, *(anchor if anchor is not None else (None, None)))
        self.ekf.consider_reset()
        self.ref.consider_reset()
        if anchored:
            self.ekf.consider_anchor()
            self.ref.consider_anchor(self.rmap)
        self.cov.maps += 1
        self._record("map")

    def set_state(self) -> None:
        x = self.ref.x + self.rng.normal(0.0, 0.05, size=3)
        x[2] = wrap(math.pi + self.rng.normal(0.0, 0.05))  # near +-pi: headings across it
        P = _spd3(self.rng, 0.05, 0.05)
        self.ekf.set_state(x, P)
        self.ref.set_state(x, P)
        self.cov.set_states += 1
        self._record("set_state")

    def predict(self) -> None:
        rng = self.rng
        style = rng.integers(4)
        d = rng.uniform(-0.08, 0.08, size=2)
        if style == 1:
            d[1] = d[0]  # straight
        elif style == 2:
            d[1] = -d[0]  # spin in place
        elif style == 3 and rng.random() < 0.2:
            d[:] = 0.0  # standing still: only the floor grows P
        dt = rng.uniform(0.05, 0.2)
        assert self.ref.predict(d[0], d[1], dt) == OK
        st = self.ekf.predict(d[0], d[1], dt)
        assert st == OK, f"predict status {st}"
        self.cov.predicts += 1
        self._record("predict")

    def _trial_S(self, idx: int, Rz: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(psi_h, rho_h, S) of map line idx: a model update of the noise-free measurement."""
        alpha, r, _ = self.rmap.lines[idx]
        psi_h, rho_h, _, _, _ = line_expected(self.ref.x, alpha, r, np.zeros((2, 2)))
        meas = (psi_h, rho_h, Rz[0, 0], Rz[0, 1], Rz[1, 1])
        rec = copy.deepcopy(self.ref).update_map_line(meas, self.rmap, idx)
        return psi_h, rho_h, rec.S

    def update(self, u: float) -> None:
        """One measurement: a noise-form line, a map line (consider form) or a heading; redrawn
        (not fed) when the model's decision is too close to the gate."""
        rng, ref, cov = self.rng, self.ref, self.cov
        trial = copy.deepcopy(ref)
        near = False
        if u < 0.3:
            kind = "line"
            alpha, r, near = _random_world_line(rng, ref.x, 0.3)
            Cm = np.zeros((2, 2)) if rng.random() < 0.3 else _spd2(rng, 1e-3, 2e-2)
            map_line = _cov5(alpha, r, Cm)
            Rz = _spd2(rng, 2e-3, 3e-2)
            psi_h, rho_h, Cmr, H = ref.expected_line(map_line)
            meas = _measure(rng, psi_h, rho_h, H @ ref.P @ H.T + Rz + Cmr, ref.gate2, Rz)
            rr = trial.update_line(meas, map_line)
        elif u < 0.65 and self.rmap.lines:
            kind = "map_line"
            idx = int(rng.integers(len(self.rmap.lines)))
            Rz = _spd2(rng, 2e-3, 3e-2)
            psi_h, rho_h, S = self._trial_S(idx, Rz)
            meas = _measure(rng, psi_h, rho_h, S, ref.gate2, Rz)
            again = bool(np.any(ref.slot_C(idx) != 0.0))
            rr = trial.update_map_line(meas, self.rmap, idx)
        else:
            kind = "heading"
            var = rng.uniform(1e-4, 0.05)
            n = rng.standard_normal()
            if rng.random() < 0.15:  # probe the gate, as for lines
                n = math.copysign(math.sqrt(rng.uniform(0.7, 1.4) * ref.gate1), n)
            phi = wrap(ref.x[2] + math.sqrt(ref.P[2, 2] + var) * n)
            if rng.random() < 0.06:
                phi = wrap(phi + rng.choice([-1.0, 1.0]) * 2.0)
            rr = trial.update_heading(phi, var)
        if abs(rr.test_ratio - 1.0) < GATE_MARGIN:
            return  # too close to the gate to demand the same decision
        self.ref = trial
        gated = rr.result == ERR_GATE
        if kind == "line":
            rc = self.ekf.update_line(meas, map_line)
            cov.lines += 1
            cov.near_lines += near
            cov.line_gated += gated
            cov.reexpressed += abs(wrap(meas[0] - psi_h)) > 0.5 * math.pi
        elif kind == "map_line":
            rc = self.ekf.update_map_line(meas, idx)
            cov.map_lines += 1
            cov.map_gated += gated
            cov.map_anchored += self.rmap.anchored and not gated
            cov.map_again += again and not gated
            cov.reexpressed += abs(wrap(meas[0] - psi_h)) > 0.5 * math.pi
        else:
            rc = self.ekf.update_heading(phi, var)
            cov.headings += 1
            cov.heading_gated += gated
            cov.heading_across_pi += int(abs(phi) > 2.5 and phi * ref.x[2] < 0.0)
        self._record(kind, rr, rc)

    def run(self, n_steps: int, map_every: int, set_state_prob: float) -> None:
        anchored = bool(self.rng.random() < 0.5)
        self.new_map(anchored)
        while len(self.steps) < n_steps:
            if len(self.steps) % map_every == map_every - 1:
                anchored = not anchored
                self.new_map(anchored)
                continue
            if self.rng.random() < set_state_prob:
                self.set_state()
                continue
            u = self.rng.random()
            if u < 0.4:
                self.predict()
            else:
                self.update((u - 0.4) / 0.6)
        stats, want = self.ekf.stats(), self.ref.stats
        for k in STATS_KEYS:
            if stats[k] != want[k]:
                self.cov.errors.append(f"stats[{k}] = {stats[k]}, model {want[k]}")
        info = self.ekf.consider_info()
        if info["consider_evicted"] != 0:
            self.cov.errors.append(f"consider_evicted {info['consider_evicted']}, model 0")


def _compare(steps: list[Step], tol: Tol) -> list[str]:
    errs: list[str] = []
    for i, st in enumerate(steps):
        where = f"step {i} ({st.kind})"
        rr, rc = st.rr, st.rc
        if rr is not None:
            assert rc is not None
            if rr.result != rc.result:  # type: ignore[attr-defined]
                errs.append(f"{where}: result C {rc.result} model {rr.result} (nis {rr.nis})")  # type: ignore[attr-defined]
                break  # the states part ways from here
            nis_m, nis_c = rr.nis, rc.nis  # type: ignore[attr-defined]
            if abs(nis_c - nis_m) > tol.nis_abs + tol.nis_rel * abs(nis_m):
                errs.append(f"{where}: NIS C {nis_c!r} model {nis_m!r}")
            n = len(rr.innov)  # type: ignore[attr-defined]
            ci = np.array(rc.innov[:n])  # type: ignore[attr-defined]
            if np.max(np.abs(ci - rr.innov)) > tol.th_rad + tol.pos_m:  # type: ignore[attr-defined]
                errs.append(f"{where}: innov C {ci} model {rr.innov}")  # type: ignore[attr-defined]
        m, c = st.m, st.c
        dpos = np.max(np.abs(c.x[:2] - m.x[:2]))
        dth = abs(wrap(c.x[2] - m.x[2]))
        dP = np.max(np.abs(c.P - m.P)) / np.max(np.abs(m.P))
        if dpos > tol.pos_m or dth > tol.th_rad or dP > tol.p_rel:
            errs.append(
                f"{where}: |dx,dy| {dpos:.3g} m, |dth| {dth:.3g} rad, |dP|/|P| {dP:.3g};"
                f" C x {c.x}, model x {m.x}"
            )
        sp = math.sqrt(float(np.max(np.diag(m.P))))
        blocks = [
            ("odo_C", c.odo_C, m.odo_C, math.sqrt(m.sig_odo)),
            ("anchor_C", c.anchor_C, m.anchor_C, math.sqrt(m.sig_anchor)),
        ]
        for j, (cc, cm) in enumerate(zip(c.slots, m.slots, strict=True)):
            blocks.append((f"slot {j}", cc, cm, math.sqrt(m.sig_slot[j])))
        for name, cc, cm, sig in blocks:
            scale = sp * max(sig, 1e-12)
            d = float(np.max(np.abs(cc - cm)))
            if d > tol.c_rel * scale:
                errs.append(f"{where}: {name} |dC| {d:.3g} (scale {scale:.3g}); C {cc} model {cm}")
        if len(errs) > 5:
            break
    return errs


def _check_coverage(cov: Coverage) -> None:
    """The sequence really exercised what it claims to."""
    assert cov.line_gated >= 5 and cov.map_gated >= 5 and cov.heading_gated >= 5, cov
    assert cov.near_lines >= 10 and cov.reexpressed >= 3, cov
    assert cov.heading_across_pi >= 3, cov
    assert cov.lines - cov.line_gated >= 50 and cov.headings - cov.heading_gated >= 50, cov
    assert cov.map_lines - cov.map_gated >= 60 and cov.map_anchored >= 20, cov
    assert cov.map_again >= 30 and cov.maps >= 4 and cov.set_states >= 2, cov


@pytest.mark.parametrize("odo", [ODO_PAPER, ODO_DISTANCE], ids=["paper", "distance"])
@pytest.mark.parametrize("mode", [0, 1], ids=["euler", "midpoint"])
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_double_build_matches_model(core64: Core, mode: int, odo: int, seed: int) -> None:
    run = Runner(core64, mode, odo, seed, EPS64)
    run.run(700, map_every=150, set_state_prob=0.005)
    errs = run.cov.errors + _compare(run.steps, TOL64)
    assert not errs, "\n".join(errs)
    _check_coverage(run.cov)


@pytest.mark.parametrize("odo", [ODO_PAPER, ODO_DISTANCE], ids=["paper", "distance"])
@pytest.mark.parametrize("mode", [0, 1], ids=["euler", "midpoint"])
@pytest.mark.parametrize("seed", [11, 12, 13, 14, 15, 16])
def test_float_build_matches_model_short(core32: Core, mode: int, odo: int, seed: int) -> None:
    run = Runner(core32, mode, odo, seed, EPS32)
    run.run(90, map_every=45, set_state_prob=0.0)
    errs = run.cov.errors + _compare(run.steps, TOL32)
    assert not errs, "\n".join(errs)
    assert run.cov.map_lines >= 10 and run.cov.maps >= 2, run.cov


@pytest.mark.parametrize("double", [True, False], ids=["f64", "f32"])
def test_motion_jacobians(core64: Core, core32: Core, double: bool) -> None:
    core = core64 if double else core32
    tol = TOL64_JAC if double else TOL32_JAC
    rng = np.random.default_rng(5)
    for _ in range(300):
        mode = int(rng.integers(2))
        x = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)])
        dl, dr = rng.uniform(-0.2, 0.2, size=2)
        xc, Ac, Wc = core.motion(mode, TRACK_M, x, dl, dr)
        xm, Am, Wm = motion(mode, TRACK_M, x, dl, dr)
        assert np.max(np.abs(xc[:2] - xm[:2])) <= tol * 10, (mode, x, dl, dr)
        assert abs(wrap(xc[2] - xm[2])) <= tol, (mode, x, dl, dr)
        assert np.max(np.abs(Ac - Am)) <= tol, (mode, x, dl, dr, Ac, Am)
        assert np.max(np.abs(Wc - Wm)) <= tol, (mode, x, dl, dr, Wc, Wm)


def _fd(f: object, x0: np.ndarray, h: float, angle_rows: tuple[int, ...]) -> np.ndarray:
    """Central differences of f (R^n -> R^m) at x0, columns per input; angle outputs wrapped."""
    cols = []
    for j in range(x0.size):
        e = np.zeros(x0.size)
        e[j] = h
        d = np.asarray(f(x0 + e), dtype=float) - np.asarray(f(x0 - e), dtype=float)  # type: ignore[operator]
        for r in angle_rows:
            d[r] = wrap(d[r])
        cols.append(d / (2.0 * h))
    return np.column_stack(cols)


FD_STEP = 1e-6
TOL_FD = 1e-7  # central-difference truncation ~h^2 plus rounding ~eps/h


def _jacobians_once(rng: np.random.Generator) -> bool:
    """One random point of test_model_jacobians_are_derivatives; False when no line was checked."""
    h, L = FD_STEP, TRACK_M
    mode = int(rng.integers(2))
    x = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3.0, 3.0)])
    u = rng.uniform(-0.2, 0.2, size=2)
    _, A, W, g, B = motion_jacobians(mode, L, x, *u)
    assert np.allclose(_fd(lambda v: motion(mode, L, v, *u)[0], x, h, (2,)), A, atol=TOL_FD)
    assert np.allclose(_fd(lambda v: motion(mode, L, x, *v)[0], u, h, (2,)), W, atol=TOL_FD)
    s, dth = 0.5 * (u[0] + u[1]), (u[1] - u[0]) / L
    fd_g = _fd(lambda v: motion_s_dth(mode, x, s, float(v[0])), np.array([dth]), h, (2,))
    assert np.allclose(fd_g[:, 0], g, atol=TOL_FD)

    def f_eps(e: np.ndarray) -> np.ndarray:  # true travel d_i (1 + e_i), true track L (1 + e_t)
        return motion(mode, L * (1.0 + e[2]), x, u[0] * (1 + e[0]), u[1] * (1 + e[1]))[0]

    assert np.allclose(_fd(f_eps, np.zeros(3), h, (2,)), B, atol=TOL_FD)
    alpha, r = rng.uniform(-3.0, 3.0), rng.uniform(0.0, 6.0)
    z2 = np.zeros((2, 2))
    psi, rho, _, H, J = line_expected(x, alpha, r, z2)
    if rho < 1e-3:
        return False  # the flip is not differentiable at rho = 0
    fd_H = _fd(lambda v: line_expected(v, alpha, r, z2)[:2], x, h, (0,))
    assert np.allclose(fd_H, H, atol=TOL_FD)
    fd_J = _fd(lambda v: line_expected(x, v[0], v[1], z2)[:2], np.array([alpha, r]), h, (0,))
    assert np.allclose(fd_J, J, atol=TOL_FD)
    # G: the line (psi, rho) seen from anchor pose p, placed into the world from p
    p = x + rng.normal(0.0, 0.5, size=3)
    a0, r0 = place_line(p, psi, rho)
    if r0 < 1e-3:
        return False
    fd_G = _fd(lambda v: place_line(v, psi, rho), p, h, (0,))
    assert np.allclose(fd_G, anchor_jacobian(a0, p), atol=TOL_FD)
    return True


def test_model_jacobians_are_derivatives() -> None:
    """The model's own A, W, g, B, H, J and G against central differences (so the model is
    checked too): a mistake shared by the C and the model would still be caught here."""
    rng = np.random.default_rng(6)
    n_lines = sum(_jacobians_once(rng) for _ in range(200))
    assert n_lines >= 100


@pytest.mark.parametrize("double", [True, False], ids=["f64", "f32"])
def test_line_expected_and_H(core64: Core, core32: Core, double: bool) -> None:
    core = core64 if double else core32
    tol = TOL64_JAC if double else TOL32_JAC
    rng = np.random.default_rng(7)
    flipped = 0
    for _ in range(400):
        x = np.array([rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-math.pi, math.pi)])
        alpha, r = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 5.0)
        Cm = _spd2(rng, 1e-3, 3e-2)
        out, Hc = core.line_expected(x, _cov5(alpha, r, Cm))
        psi, rho, Cmr, Hm, _ = line_expected(x, alpha, r, Cm)
        if abs(rho) < 1e-3:
            continue  # which side of the line: float rounding may decide either way
        flipped += r - x[0] * math.cos(alpha) - x[1] * math.sin(alpha) < 0.0
        ctx = (x, alpha, r)
        assert abs(wrap(out[0] - psi)) <= tol, ctx
        assert abs(out[1] - rho) <= tol * 10, ctx
        assert np.max(np.abs(out[2:] - [Cmr[0, 0], Cmr[0, 1], Cmr[1, 1]])) <= tol, ctx
        assert np.max(np.abs(Hc - Hm)) <= tol, (ctx, Hc, Hm)
    assert flipped >= 50  # both sides of the line were exercised


def test_gate_thresholds(core64: Core, core32: Core) -> None:
    for p in (0.5, 0.9, 0.95, 0.99, 0.999, 0.99999):
        for dof in (1, 2):
            want = chi2_quantile(dof, p)
            assert core64.chi2_quantile(dof, p) == pytest.approx(want, rel=1e-9), (dof, p)
            want32 = chi2_quantile(dof, float(np.float32(p)))  # the float core sees p rounded
            got32 = core32.chi2_quantile(dof, p)
            assert got32 == pytest.approx(want32, rel=TOL32_GATE_REL), (dof, p)
    # sanity of the model's quantile against textbook values
    assert chi2_quantile(1, 0.95) == pytest.approx(3.841458820694124, rel=1e-12)
    assert chi2_quantile(2, 0.99) == pytest.approx(9.210340371976184, rel=1e-12)
    ekf = Ekf(core64, ekf__gate_prob=0.99)
    g1, g2 = ekf.gates()
    assert g1 == pytest.approx(chi2_quantile(1, 0.99), rel=1e-9)
    assert g2 == pytest.approx(chi2_quantile(2, 0.99), rel=1e-9)


def _ekf_and_model(
    core: Core, pose: tuple[float, float, float], **params: float
) -> tuple[Ekf, RefEkf]:
    ekf = Ekf(core, pose, **params)
    eps = EPS64 if core.real_size == 8 else EPS32
    return ekf, RefEkf.from_config(ekf.config(), np.array(pose), ekf.P, eps=eps)


def _stored_map(ekf: Ekf) -> RefMap:
    stored, anchor = ekf.map_rows()
    lines = [(float(s[4]), float(s[5]), np.array([[s[6], s[7]], [s[7], s[8]]])) for s in stored]
    return RefMap(lines, *(anchor if anchor is not None else (None, None)))


def test_map_noise_model_is_the_noise_form(core64: Core) -> None:
    """ekf.map_model = 0: update_map_line adds the line's own covariance to R, as update_line
    does, and carries no slot (with an anchored map the state is in its frame either way)."""
    pose = (0.3, -0.4, 0.7)
    ekf, ref = _ekf_and_model(core64, pose, ekf__map_model=MAP_NOISE)
    rng = np.random.default_rng(8)
    Pa = _spd3(rng, 0.03, 0.02)
    rows = [
        _map_row(*_random_world_line(rng, np.array(pose), 0.0)[:2], _spd2(rng, 1e-3, 1e-2))
        for _ in range(4)
    ]
    ekf.set_map(rows, anchor_pose=pose, anchor_P=Pa)
    rmap = _stored_map(ekf)
    ekf.consider_anchor()
    ref.consider_anchor(rmap)
    for k in range(12):
        idx = k % 4
        alpha, r, _ = rmap.lines[idx]
        psi_h, rho_h, _, _, _ = line_expected(ref.x, alpha, r, np.zeros((2, 2)))
        meas = (wrap(psi_h + 0.01), rho_h - 0.01, 4e-4, 1e-5, 4e-4)
        rr = ref.update_map_line(meas, rmap, idx)
        rc = ekf.update_map_line(meas, idx)
        assert rr.result == rc.result == OK
        assert rc.nis == pytest.approx(rr.nis, rel=TOL64_NIS_REL)
        x, P = ekf.state()
        assert np.allclose(x, ref.x, atol=TOL64_POS_M, rtol=0)
        assert np.allclose(P, ref.P, atol=TOL64_P_REL * np.max(np.abs(ref.P)), rtol=0)
        assert ekf.slot_C(idx) is None or not np.any(ekf.slot_C(idx))
        assert np.allclose(ekf.anchor_C(), ref.anchor_C, atol=1e-12, rtol=0)


def _anchored_at_build_pose(
    core: Core, pose: tuple[float, float, float], P0: np.ndarray, **params: float
) -> tuple[Ekf, RefEkf, RefMap]:
    """A filter at pose with P0 and a one-line map placed from there (a perfect line: all its
    error is the anchor's): the state is now in the map's frame, the anchor carries P0."""
    ekf, ref = _ekf_and_model(core, pose, **params)
    ekf.set_state(pose, P0)
    ref.set_state(np.array(pose), P0)
    ekf.set_map([_map_row(0.3, 4.0, np.zeros((2, 2)))], anchor_pose=pose, anchor_P=P0)
    rmap = _stored_map(ekf)
    ekf.consider_anchor()
    ref.consider_anchor(rmap)
    return ekf, ref, rmap


def test_anchor_survives_set_state(core64: Core) -> None:
    """docs/ekf.md §3.1: a pose set from outside (a relocalisation) with an anchored map keeps the
    anchor: the world covariance still holds its share, and the camera's heading update still
    carries the anchor's heading error in S."""
    pose = (1.0, 2.0, 0.3)
    P0 = np.diag([0.05**2, 0.05**2, 0.03**2])
    ekf, ref, _ = _anchored_at_build_pose(core64, pose, P0)
    P1 = np.diag([1e-4, 1e-4, 1e-4])
    ekf.set_state(pose, P1)
    ref.set_state(np.array(pose), P1)
    assert np.allclose(ekf.world_cov(), ref.world_cov(), rtol=1e-12, atol=0)
    assert ekf.world_cov()[2, 2] == pytest.approx(1e-4 + 0.03**2, rel=1e-9)
    rm = ref.update_heading(0.31, 0.0265)
    rc = ekf.update_heading(0.31, 0.0265)
    assert rc.S[0] == pytest.approx(rm.S[0, 0], rel=1e-9)
    assert rc.S[0] == pytest.approx(1e-4 + 0.03**2 + 0.0265, rel=1e-9)
    assert np.allclose(ekf.anchor_C(), ref.anchor_C, atol=1e-15, rtol=0)
    assert np.allclose(ekf.world_cov(), ref.world_cov(), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("double", [True, False], ids=["f64", "f32"])
def test_bad_inputs_are_refused_and_leave_the_state(
    core64: Core, core32: Core, double: bool
) -> None:
    """What the model cannot judge: garbage gets a negative status and changes nothing."""
    core = core64 if double else core32
    ekf = Ekf(core, (0.5, -0.2, 1.0))
    ekf.set_map([_map_row(0.3, 2.0, np.diag([1e-4, 1e-4]))])
    ekf.consider_reset()
    assert ekf.predict(0.05, 0.06, 0.1) == OK  # odo_C is no longer zero
    x0, P0 = ekf.state()
    C0 = ekf.odo_C()
    st0 = ekf.stats()
    nan, inf = float("nan"), float("inf")
    good_map = (0.3, 2.0, 0.0, 0.0, 0.0)
    psi_h, rho_h, _, _ = RefEkf(x0, P0).expected_line(good_map)
    good_meas = (psi_h, rho_h, 1e-4, 0.0, 1e-4)
    bad_lines = [
        ((nan, *good_meas[1:]), good_map),
        (good_meas, (0.3, inf, 0.0, 0.0, 0.0)),
        ((*good_meas[:2], 1e-4, 2e-4, 1e-4), good_map),  # |cov| > sqrt(var var): not PD
        ((*good_meas[:2], -1e-4, 0.0, 1e-4), good_map),
        (good_meas, (0.3, 2.0, 0.0, 1e-5, 1e-4)),  # map cov not PSD
    ]
    for meas, map_line in bad_lines:
        rec = ekf.update_line(meas, map_line)
        assert rec.result < 0, (meas, map_line)
        if map_line == good_map:
            assert ekf.update_map_line(meas, 0).result < 0, meas
    for idx in (1, 7, -1, 70000):  # no such map line
        assert ekf.update_map_line(good_meas, idx).result < 0, idx
    for phi, var in [(nan, 0.01), (0.5, -0.01), (0.5, 0.0), (inf, 0.01), (0.5, nan)]:
        assert ekf.update_heading(phi, var).result < 0, (phi, var)
    for dl, dr, dt in [(nan, 0.0, 0.1), (0.0, inf, 0.1), (0.01, 0.01, nan)]:
        assert ekf.predict(dl, dr, dt) < 0, (dl, dr, dt)
    x1, P1 = ekf.state()
    assert np.array_equal(x0, x1) and np.array_equal(P0, P1)
    assert np.array_equal(C0, ekf.odo_C())
    assert ekf.slot_C(0) is None or not np.any(ekf.slot_C(0))
    st = ekf.stats()
    for k in ("line_fused", "heading_fused", "predicts"):
        assert st[k] == st0[k], (k, st)
    assert st["rejected_nonfinite"] + st["rejected_not_pd"] >= 10, st
    # and the filter still works afterwards
    assert ekf.update_line(good_meas, good_map).result == OK
    assert ekf.update_map_line(good_meas, 0).result == OK


def _max_diffs(steps: list[Step]) -> dict[str, float]:
    """The largest C - model differences of a run, in the units of the tolerances."""
    out = dict.fromkeys(("pos_m", "th_rad", "P_rel", "C_rel", "nis_rel"), 0.0)
    for st in steps:
        m, c = st.m, st.c
        out["pos_m"] = max(out["pos_m"], float(np.max(np.abs(c.x[:2] - m.x[:2]))))
        out["th_rad"] = max(out["th_rad"], abs(wrap(c.x[2] - m.x[2])))
        out["P_rel"] = max(out["P_rel"], float(np.max(np.abs(c.P - m.P)) / np.max(np.abs(m.P))))
        sp = math.sqrt(float(np.max(np.diag(m.P))))
        pairs = [(c.odo_C, m.odo_C, m.sig_odo), (c.anchor_C, m.anchor_C, m.sig_anchor)]
        pairs += [(cc, cm, sg) for cc, cm, sg in zip(c.slots, m.slots, m.sig_slot, strict=True)]
        for cc, cm, sg in pairs:
            if sg > 0.0:
                d = float(np.max(np.abs(cc - cm))) / (sp * math.sqrt(sg))
                out["C_rel"] = max(out["C_rel"], d)
        if st.rr is not None:
            nm, nc = st.rr.nis, st.rc.nis  # type: ignore[attr-defined]
            out["nis_rel"] = max(out["nis_rel"], abs(nc - nm) / max(abs(nm), 1.0))
    return out


def main() -> None:
    """The measured maxima of docs/ekf_consistency.md: every seed and configuration of the two
    comparison tests, the largest differences per build."""
    from lineloc.core import load_core

    for double, seeds, n, every in ((True, (1, 2, 3, 4), 700, 150), (False, range(11, 17), 90, 45)):
        core = load_core(double=double)
        worst = dict.fromkeys(("pos_m", "th_rad", "P_rel", "C_rel", "nis_rel"), 0.0)
        n_steps = 0
        for seed in seeds:
            for mode in (0, 1):
                for odo in (ODO_PAPER, ODO_DISTANCE):
                    run = Runner(core, mode, odo, seed, EPS64 if double else EPS32)
                    run.run(n, map_every=every, set_state_prob=0.005 if double else 0.0)
                    n_steps += len(run.steps)
                    for k, v in _max_diffs(run.steps).items():
                        worst[k] = max(worst[k], v)
        figs = ", ".join(f"{k} {v:.2g}" for k, v in worst.items())
        print(f"{core.real_name}: {n_steps} steps; max |C - model|: {figs}")


if __name__ == "__main__":
    main()
