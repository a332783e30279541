"""The extractor's per-beam timing model and de-skew (firmware/core/include/lineloc/lines.h) against
the simulator's truth (host/lineloc/sim/lrf.py): the beam times agree to < 1 us, and a scan taken
by a moving LMS 221 (every beam from the pose at its own time, the simulator's own ray cast)
comes out with the walls where they are at the reference time once the twist is given."""

from __future__ import annotations

import numpy as np
import pytest

from lineloc.lines import DBIAS_FIELDS, SEG_FIELDS, STATUS_OK, LineExtractor
from lineloc.sim import lrf
from lineloc.sim.worlds import get_world

BEAM_TIME_TOL_S = 1e-6  # the brief's bound; the float build agrees to ~1e-9 s
WALL_TOL_PSI_RAD = 2e-3  # noise-free, 1 mm range quantisation
WALL_TOL_RHO_M = 3e-3


@pytest.fixture(scope="module", params=[False, True], ids=["float", "double"])
def ex(request: pytest.FixtureRequest) -> LineExtractor:
    return LineExtractor(double=request.param, min_length_m=0.3)


def test_beam_offsets_match_the_simulator(ex: LineExtractor) -> None:
    off, ref = ex.beam_offsets_s(lrf.N_BEAMS)
    truth = lrf.beam_offsets_s()
    assert np.max(np.abs(off - truth)) < BEAM_TIME_TOL_S
    assert abs(ref - lrf.mid_offset_s()) < BEAM_TIME_TOL_S


def _twist_pose(v: tuple[float, float, float], tau: np.ndarray) -> np.ndarray:
    """Pose (x, y, theta) at tau of a body moving with the constant twist v, relative to tau = 0."""
    vx, vy, w = v
    th = w * tau
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(np.abs(th) > 1e-12, np.sin(th) / th, 1.0)
        b = np.where(np.abs(th) > 1e-12, (1.0 - np.cos(th)) / th, 0.0)
    return np.stack([tau * (a * vx - b * vy), tau * (b * vx + a * vy), th], axis=-1)


def _walls_in(pose: tuple[float, float, float], segs: np.ndarray) -> np.ndarray:
    """World walls -> (psi, rho) in the frame of `pose` (rho >= 0)."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    out = []
    for x1, y1, x2, y2 in segs:
        p1 = np.array([c * (x1 - x) + s * (y1 - y), -s * (x1 - x) + c * (y1 - y)])
        p2 = np.array([c * (x2 - x) + s * (y2 - y), -s * (x2 - x) + c * (y2 - y)])
        d = p2 - p1
        n = np.array([-d[1], d[0]]) / np.hypot(*d)
        r = float(n @ p1)
        if r < 0:
            n, r = -n, -r
        out.append((float(np.arctan2(n[1], n[0])), r))
    return np.array(out)


def _worst_error(segments: np.ndarray, walls: np.ndarray) -> tuple[float, float, int]:
    """Worst |dpsi|, |drho| of the segments against their nearest wall; segments matched."""
    ip, ir = SEG_FIELDS.index("psi"), SEG_FIELDS.index("rho")
    e_psi = e_rho = 0.0
    n = 0
    for sg in segments:
        dp = np.abs((sg[ip] - walls[:, 0] + np.pi) % (2 * np.pi) - np.pi)
        dr = np.abs(sg[ir] - walls[:, 1])
        k = int(np.argmin(dp + dr))
        if dp[k] < 0.2 and dr[k] < 0.2:
            e_psi, e_rho, n = max(e_psi, float(dp[k])), max(e_rho, float(dr[k])), n + 1
    return e_psi, e_rho, n


@pytest.mark.parametrize("twist", [(1.5, 0.0, 0.4), (0.0, 0.0, 1.5), (0.8, 0.1, -1.0)])
def test_moving_scan_is_deskewed(ex: LineExtractor, twist: tuple[float, float, float]) -> None:
    world = get_world("paper_room")
    ref_pose = (1.8, 1.1, 0.3)  # sensor pose at the scan's reference time
    off = lrf.beam_offsets_s()
    rel = _twist_pose(twist, off - lrf.mid_offset_s())
    c, s = np.cos(ref_pose[2]), np.sin(ref_pose[2])
    poses = np.stack(
        [
            ref_pose[0] + c * rel[:, 0] - s * rel[:, 1],
            ref_pose[1] + s * rel[:, 0] + c * rel[:, 1],
            ref_pose[2] + rel[:, 2],
        ],
        axis=-1,
    )
    zeros = np.zeros(lrf.N_BEAMS)
    never = np.ones(lrf.N_BEAMS)  # dropout draws: no beam lost
    scan = lrf.measure(
        world,
        poses,
        lrf.Systematic.zero(),
        zeros,
        never,
        0.0,
        0.0,
        0.0,
        False,
        0.0,
        1,
        0.05,
        lrf.MAX_VALID_MM,
    )
    r = scan.range_mm / 1000.0
    walls = _walls_in(ref_pose, world.segments)
    moving = ex.extract(r, lrf.START_ANGLE_RAD, lrf.INCREMENT_RAD, scan.status, twist=twist)
    still = ex.extract(r, lrf.START_ANGLE_RAD, lrf.INCREMENT_RAD, scan.status)
    assert moving.status == STATUS_OK and still.status == STATUS_OK
    ep, er, n = _worst_error(moving.segments, walls)
    ep0, er0, _ = _worst_error(still.segments, walls)
    assert n == len(moving.segments) >= 3
    assert ep < WALL_TOL_PSI_RAD and er < WALL_TOL_RHO_M
    assert ep0 > 2 * ep or er0 > 2 * er  # the motion mattered, and the de-skew removed it
    assert moving.dbias.shape == (len(moving.segments), len(DBIAS_FIELDS))


def test_no_twist_is_the_plain_extractor(ex: LineExtractor) -> None:
    world = get_world("paper_room")
    ang = lrf.beam_angles()
    from lineloc.sim.worlds import raycast

    r = np.round(raycast(world, np.array([2.0, 1.5, 0.2]), ang) * 1000.0) / 1000.0
    a = ex.extract(r)
    b = ex.extract(r, twist=(0.0, 0.0, 0.0))
    assert np.array_equal(a.segments, b.segments) and np.array_equal(a.dbias, b.dbias)
    ex.set_param("deskew", 0)
    try:
        c = ex.extract(r, twist=(1.0, 0.0, 2.0))
    finally:
        ex.set_param("deskew", 1)
    assert np.array_equal(a.segments, c.segments)
    # dbias: about the mean cosine of incidence for rho, within [0.5, 1.1] for walls in a room
    assert ((a.dbias[:, 1] > 0.5) & (a.dbias[:, 1] < 1.1)).all()
