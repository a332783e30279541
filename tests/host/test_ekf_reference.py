"""The C EKF against the independent NumPy model (ekf_reference.py) on the same random inputs.

Inputs are drawn on the fly from the model's own state (measurements consistent with its
innovation covariance, plus deliberate outliers), then fed to both filters. Inputs whose model
gate test ratio falls within GATE_MARGIN of 1 are redrawn: there a rounding difference could
legitimately flip the decision.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from ekf_reference import ERR_GATE, OK, RefEkf, chi2_quantile, line_expected, motion, wrap

from lineloc.core import Core, Ekf

TRACK_M = 0.6
GATE_MARGIN = 0.03  # redraw inputs with |test_ratio - 1| < this

# Double build: the C and the model do the same double arithmetic in (possibly) different order;
# differences are a few ulp per step and the filter does not amplify them.
TOL64_POS_M = 1e-9
TOL64_TH_RAD = 1e-9
TOL64_P_REL = 1e-9  # of the largest |P| entry, (m or rad)^2
TOL64_NIS_REL = 1e-9
TOL64_JAC = 1e-12  # motion / line Jacobians (m, rad, dimensionless), same formula in double
# Float build (the robot's): float has 24-bit mantissa (eps 6e-8); positions of a few metres carry
# ~2e-7 m rounding each step and S^-1 amplifies relative errors by cond(S). Short sequences keep
# the accumulated difference far below the 1e-4 bound; long ones are not bit-comparable at all.
TOL32_POS_M = 1e-4
TOL32_TH_RAD = 1e-4
TOL32_P_REL = 1e-4
TOL32_NIS_REL = 1e-3
TOL32_NIS_ABS = 1e-3
TOL32_JAC = 1e-5
# The float core's 1-dof quantile loses accuracy towards p -> 1 (3e-4 relative at p = 0.99999,
# 5e-6 at 0.999). A threshold that far off moves the gate's tail probability by < 1e-7: harmless.
TOL32_GATE_REL = 1e-3


@dataclass
class Coverage:
    predicts: int = 0
    lines: int = 0
    line_gated: int = 0
    near_lines: int = 0
    reexpressed: int = 0
    headings: int = 0
    heading_gated: int = 0
    heading_across_pi: int = 0
    errors: list[str] = field(default_factory=list)


def _spd2(rng: np.random.Generator, s_lo: float, s_hi: float) -> np.ndarray:
    s = rng.uniform(s_lo, s_hi, size=2)
    c = rng.uniform(-0.6, 0.6)
    return np.array([[s[0] ** 2, c * s[0] * s[1]], [c * s[0] * s[1], s[1] ** 2]])


def _cov5(angle: float, dist: float, C: np.ndarray) -> tuple[float, float, float, float, float]:
    return (angle, dist, float(C[0, 0]), float(C[0, 1]), float(C[1, 1]))


def _draw_line(
    rng: np.random.Generator, ref: RefEkf, cov: Coverage
) -> tuple[tuple[float, ...], tuple[float, ...], bool]:
    """A map line and a canonical robot-frame measurement of it (maybe an outlier)."""
    x = ref.x
    alpha = rng.uniform(-math.pi, math.pi)
    near = rng.random() < 0.3
    # r so that the line passes near the robot (|rho| < 5 cm) or at 0.3..5 m
    off = rng.uniform(-0.05, 0.05) if near else rng.uniform(0.3, 5.0)
    r = x[0] * math.cos(alpha) + x[1] * math.sin(alpha) + off
    if r < 0.0:
        r, alpha = -r, wrap(alpha + math.pi)
    Cm = np.zeros((2, 2)) if rng.random() < 0.3 else _spd2(rng, 1e-3, 2e-2)
    map_line = _cov5(alpha, r, Cm)
    Rz = _spd2(rng, 2e-3, 3e-2)
    psi_h, rho_h, Cmr, H = ref.expected_line(map_line)  # type: ignore[arg-type]
    S = H @ ref.P @ H.T + Rz + Cmr
    n = rng.standard_normal(2)
    if rng.random() < 0.15:  # probe the gate: NIS set to 0.7..1.4 times the threshold
        n *= math.sqrt(rng.uniform(0.7, 1.4) * ref.gate2 / float(n @ n))
    z = np.array([psi_h, rho_h]) + np.linalg.cholesky(S) @ n
    if rng.random() < 0.06:  # gross outlier (a wrong match)
        z[1] += rng.choice([-1.0, 1.0]) * 0.8
    psi_z, rho_z = z[0], z[1]
    if rho_z < 0.0:  # canonical, as the extractor reports it; cov(psi, rho) changes sign
        psi_z, rho_z = psi_z + math.pi, -rho_z
        Rz = Rz * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return _cov5(wrap(psi_z), rho_z, Rz), map_line, near


def _run(core: Core, mode: int, seed: int, n_steps: int) -> tuple[list[tuple], Coverage]:
    """Drive both filters; return per-step (kind, model snapshot, C snapshot) and coverage."""
    rng = np.random.default_rng(seed)
    pose0 = (rng.uniform(-2, 2), rng.uniform(-2, 2), math.pi - 0.05)
    ekf = Ekf(core, pose0, ekf__predict_mode=mode, odom__track_m=TRACK_M)
    cfg = ekf.config()
    x0, P0 = ekf.state()
    ref = RefEkf(
        np.array(pose0),
        P0,
        track_m=TRACK_M,
        predict_mode=mode,
        input_noise_delta=cfg["ekf.input_noise_delta"],
        q_floor_xy_m2_s=cfg["ekf.q_floor_xy_m2_s"],
        q_floor_theta_rad2_s=cfg["ekf.q_floor_theta_rad2_s"],
        gate_prob=cfg["ekf.gate_prob"],
    )
    cov = Coverage()
    steps: list[tuple] = []
    while len(steps) < n_steps:
        u = rng.random()
        if u < 0.4:
            kind = "predict"
            style = rng.integers(4)
            d = rng.uniform(-0.08, 0.08, size=2)
            if style == 1:
                d[1] = d[0]  # straight
            elif style == 2:
                d[1] = -d[0]  # spin in place
            elif style == 3 and rng.random() < 0.2:
                d[:] = 0.0  # standing still: only the floor grows P
            dt = rng.uniform(0.05, 0.2)
            ref.predict(d[0], d[1], dt)
            st = ekf.predict(d[0], d[1], dt)
            assert st == OK, f"predict status {st}"
            cov.predicts += 1
            steps.append((kind, None, None, ref.x.copy(), ref.P.copy(), *ekf.state()))
            continue
        trial = copy.deepcopy(ref)
        if u < 0.75:
            kind = "line"
            meas, map_line, near = _draw_line(rng, ref, cov)
            rr = trial.update_line(meas, map_line)  # type: ignore[arg-type]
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
            continue  # too close to the gate to demand the same decision
        ref = trial
        if kind == "line":
            rc = ekf.update_line(meas, map_line)
            cov.lines += 1
            cov.near_lines += near
            cov.line_gated += rr.result == ERR_GATE
            psi_h = ref.expected_line(map_line)[0]  # type: ignore[arg-type]
            cov.reexpressed += abs(wrap(meas[0] - psi_h)) > 0.5 * math.pi
        else:
            rc = ekf.update_heading(phi, var)
            cov.headings += 1
            cov.heading_gated += rr.result == ERR_GATE
            cov.heading_across_pi += int(abs(phi) > 2.5 and phi * ref.x[2] < 0.0)
        steps.append((kind, rr, rc, ref.x.copy(), ref.P.copy(), *ekf.state()))
    stats = ekf.stats()
    want = {
        "predicts": cov.predicts,
        "line_fused": cov.lines - cov.line_gated,
        "line_gated": cov.line_gated,
        "heading_fused": cov.headings - cov.heading_gated,
        "heading_gated": cov.heading_gated,
    }
    for k, v in want.items():
        if stats[k] != v:
            cov.errors.append(f"stats[{k}] = {stats[k]}, model {v}")
    return steps, cov


def _compare(
    steps: list,
    tol_pos: float,
    tol_th: float,
    tol_p_rel: float,
    tol_nis_rel: float,
    tol_nis_abs: float,
) -> list[str]:
    errs: list[str] = []
    for i, (kind, rr, rc, xm, Pm, xc, Pc) in enumerate(steps):
        where = f"step {i} ({kind})"
        if rr is not None:
            if rr.result != rc.result:
                errs.append(f"{where}: result C {rc.result} model {rr.result} (nis {rr.nis})")
                break  # the states part ways from here
            if abs(rc.nis - rr.nis) > tol_nis_abs + tol_nis_rel * abs(rr.nis):
                errs.append(f"{where}: NIS C {rc.nis!r} model {rr.nis!r}")
            n = len(rr.innov)
            ci = np.array(rc.innov[:n])
            if np.max(np.abs(ci - rr.innov)) > tol_th + tol_pos:
                errs.append(f"{where}: innov C {ci} model {rr.innov}")
        dpos = np.max(np.abs(xc[:2] - xm[:2]))
        dth = abs(wrap(xc[2] - xm[2]))
        dP = np.max(np.abs(Pc - Pm)) / np.max(np.abs(Pm))
        if dpos > tol_pos or dth > tol_th or dP > tol_p_rel:
            errs.append(
                f"{where}: |dx,dy| {dpos:.3g} m, |dth| {dth:.3g} rad, |dP|/|P| {dP:.3g};"
                f" C x {xc}, model x {xm}"
            )
        if len(errs) > 5:
            break
    return errs


@pytest.mark.parametrize("mode", [0, 1], ids=["euler", "midpoint"])
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_double_build_matches_model(core64: Core, mode: int, seed: int) -> None:
    steps, cov = _run(core64, mode, seed, 600)
    errs = cov.errors + _compare(
        steps, TOL64_POS_M, TOL64_TH_RAD, TOL64_P_REL, TOL64_NIS_REL, 1e-12
    )
    assert not errs, "\n".join(errs)
    # the sequence really exercised what it claims to
    assert cov.line_gated >= 10 and cov.heading_gated >= 5, cov
    assert cov.near_lines >= 20 and cov.reexpressed >= 3, cov
    assert cov.heading_across_pi >= 3, cov
    assert cov.lines - cov.line_gated >= 100 and cov.headings - cov.heading_gated >= 50, cov


@pytest.mark.parametrize("mode", [0, 1], ids=["euler", "midpoint"])
@pytest.mark.parametrize("seed", [11, 12, 13, 14, 15, 16])
def test_float_build_matches_model_short(core32: Core, mode: int, seed: int) -> None:
    steps, cov = _run(core32, mode, seed, 80)
    errs = cov.errors + _compare(
        steps, TOL32_POS_M, TOL32_TH_RAD, TOL32_P_REL, TOL32_NIS_REL, TOL32_NIS_ABS
    )
    assert not errs, "\n".join(errs)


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


def test_model_jacobians_are_derivatives() -> None:
    """The model's own A, W, H, J against central differences (so the model is checked too)."""
    rng = np.random.default_rng(6)
    h = 1e-6
    tol_fd = 1e-7  # central-difference truncation ~h^2 plus rounding ~eps/h
    for _ in range(100):
        mode = int(rng.integers(2))
        x = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3.0, 3.0)])
        u = rng.uniform(-0.2, 0.2, size=2)
        _, A, W = motion(mode, TRACK_M, x, *u)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            fd = (motion(mode, TRACK_M, x + e, *u)[0] - motion(mode, TRACK_M, x - e, *u)[0]) / 2 / h
            assert np.allclose(fd, A[:, j], atol=tol_fd)
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            fp = motion(mode, TRACK_M, x, *(u + e))[0]
            fm = motion(mode, TRACK_M, x, *(u - e))[0]
            assert np.allclose((fp - fm) / 2 / h, W[:, j], atol=tol_fd)
        alpha, r = rng.uniform(-3.0, 3.0), rng.uniform(0.0, 6.0)
        psi, rho, _, H, J = line_expected(x, alpha, r, np.zeros((2, 2)))
        if rho < 1e-3:
            continue  # the flip is not differentiable at rho = 0
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            a = line_expected(x + e, alpha, r, np.zeros((2, 2)))
            b = line_expected(x - e, alpha, r, np.zeros((2, 2)))
            fd = np.array([wrap(a[0] - b[0]), a[1] - b[1]]) / 2 / h
            assert np.allclose(fd, H[:, j], atol=tol_fd)
        for j, (da, dr_) in enumerate([(h, 0.0), (0.0, h)]):
            a = line_expected(x, alpha + da, r + dr_, np.zeros((2, 2)))
            b = line_expected(x, alpha - da, r - dr_, np.zeros((2, 2)))
            fd = np.array([wrap(a[0] - b[0]), a[1] - b[1]]) / 2 / h
            assert np.allclose(fd, J[:, j], atol=tol_fd)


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


@pytest.mark.parametrize("double", [True, False], ids=["f64", "f32"])
def test_bad_inputs_are_refused_and_leave_the_state(
    core64: Core, core32: Core, double: bool
) -> None:
    """What the model cannot judge: garbage gets a negative status and changes nothing."""
    core = core64 if double else core32
    ekf = Ekf(core, (0.5, -0.2, 1.0))
    x0, P0 = ekf.state()
    nan, inf = float("nan"), float("inf")
    good_map = (0.3, 2.0, 0.0, 0.0, 0.0)
    good_meas = (0.3 - 1.0, 2.0 - 0.5 * math.cos(0.3) + 0.2 * math.sin(0.3), 1e-4, 0.0, 1e-4)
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
    for phi, var in [(nan, 0.01), (0.5, -0.01), (0.5, 0.0), (inf, 0.01), (0.5, nan)]:
        assert ekf.update_heading(phi, var).result < 0, (phi, var)
    for dl, dr, dt in [(nan, 0.0, 0.1), (0.0, inf, 0.1), (0.01, 0.01, nan)]:
        assert ekf.predict(dl, dr, dt) < 0, (dl, dr, dt)
    x1, P1 = ekf.state()
    assert np.array_equal(x0, x1) and np.array_equal(P0, P1)
    st = ekf.stats()
    assert st["line_fused"] == st["heading_fused"] == st["predicts"] == 0, st
    assert st["rejected_nonfinite"] + st["rejected_not_pd"] >= 8, st
    # and the filter still works afterwards
    assert ekf.update_line(good_meas, good_map).result == OK
