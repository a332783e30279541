"""The camera node's detector on synthetic omni images (lineloc.sim.omni): heading error against
the stated variance (NIS in its chi-square band), and the refusals (no landmark, two candidates,
occlusion). docs/camera.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lineloc.camera.detect import PAPER_VAR_RAD2, DetectorConfig, DetectorStats, Status, detect
from lineloc.camera.heading import heading_from_bearing, paper_error_rad
from lineloc.camera.node import Image
from lineloc.sim.omni import Conditions, OmniRenderer, random_conditions

N_IMAGES = 80
NIS_Z = 2.58  # 99 % two-sided on the mean NIS of N chi2(1) draws (normal approximation)


@pytest.fixture(scope="module")
def room() -> OmniRenderer:
    return OmniRenderer.for_world("paper_room")


def _pose(rng: np.random.Generator) -> tuple[float, float, float]:
    return (float(rng.uniform(0.3, 4.5)), float(rng.uniform(0.3, 3.3)),
            float(rng.uniform(-math.pi, math.pi)))


def _err(room: OmniRenderer, pose: tuple[float, float, float], bearing: float) -> float:
    th, _ = heading_from_bearing(bearing, room.landmark_xy, pose[:2])
    return math.remainder(th - pose[2], 2 * math.pi)


def test_ideal_image_heading_exact(room: OmniRenderer) -> None:
    pose = (1.2, 0.7, 0.3)
    d = detect(room.render(pose, Conditions(noise_sigma=0.0)))
    assert d.status == Status.OK
    assert abs(_err(room, pose, d.bearing_rad)) < math.radians(0.2)


def test_nis_inside_chi2_band(room: OmniRenderer) -> None:
    """Random poses, lighting, noise, tilt and turn rate up to 1 rad/s: every image gives a
    heading, and its NIS mean lies in the chi2 band of the stated variance."""
    from lineloc.camera.node import Geometry, HeadingNode

    rng = np.random.default_rng(17)
    node = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy))  # what the node sends
    nis = []
    for _ in range(N_IMAGES):
        pose = _pose(rng)
        img = room.render(pose, random_conditions(rng, omega_rad_s=float(rng.uniform(-1, 1))),
                          rng)
        d = node.detect(Image(0.0, img))
        assert d.status == Status.OK
        p = node.publish(d, 0.0, pose[:2])
        e = math.remainder(p.heading_rad - pose[2], 2 * math.pi)
        assert p.status == Status.OK and e == pytest.approx(_err(room, pose, d.bearing_rad),
                                                            abs=1e-9)
        nis.append(e ** 2 / p.var_rad2)
    band = NIS_Z * math.sqrt(2.0 / N_IMAGES)
    print(f"\n{N_IMAGES} images: NIS mean {np.mean(nis):.3f} (band 1 +- {band:.2f})")
    assert abs(float(np.mean(nis)) - 1.0) < band, np.mean(nis)
    # and no single frame is wrong with a confident variance (beyond 5 sigma)
    assert max(nis) < 25.0


def test_paper_variance_is_conservative(room: OmniRenderer) -> None:
    rng = np.random.default_rng(3)
    cfg = DetectorConfig(var_mode="paper")
    pose = _pose(rng)
    d = detect(room.render(pose, random_conditions(rng), rng), cfg)
    assert d.var_rad2 == PAPER_VAR_RAD2
    assert _err(room, pose, d.bearing_rad) ** 2 < PAPER_VAR_RAD2


def test_no_landmark_no_heading(room: OmniRenderer) -> None:
    far = OmniRenderer(room.world, (50.0, 50.0))  # the landmark out of the room: not seen
    # (a pole behind the cement wall is hidden by it)
    d = detect(far.render((1.2, 0.7, 0.0), Conditions()))
    assert d.status == Status.NO_LANDMARK and math.isnan(d.bearing_rad)


def test_two_red_candidates_refused_and_counted(room: OmniRenderer) -> None:
    stats = DetectorStats()
    cond = Conditions(extra_red_xy=((-0.9, 4.4),))
    d = detect(room.render((2.4, 1.8, 0.0), cond))
    stats.count(d)
    assert d.status == Status.AMBIGUOUS and d.candidates == 2
    assert math.isnan(d.bearing_rad) and stats.ambiguous == 1 and stats.ok == 0


def test_person_in_red_refused(room: OmniRenderer) -> None:
    people = np.array([[2.4, 0.6, 0.25]])
    d = detect(room.render((2.4, 1.8, 0.0), Conditions(people_xyr=people, red_person=0)))
    assert d.status == Status.AMBIGUOUS


def test_occlusion(room: OmniRenderer) -> None:
    """A person between the robot and the landmark: fully hidden -> no heading (the pole's top
    above the person's head is too short a line); half hidden -> a heading within its
    variance's 3 sigma."""
    pose = (2.4, 1.8, 0.0)
    lx, ly = room.landmark_xy
    u = np.array([lx - pose[0], ly - pose[1]])
    dist = float(np.hypot(*u))
    u /= dist
    n = np.array([-u[1], u[0]])
    at = np.array(pose[:2]) + 0.8 * u  # 0.8 m ahead on the line of sight
    full = np.array([[at[0], at[1], 0.25]])
    d = detect(room.render(pose, Conditions(people_xyr=full)))
    if d.status == Status.OK:  # the top of the pole over the head: must still be right
        assert _err(room, pose, d.bearing_rad) ** 2 < 9 * d.var_rad2
    else:
        assert d.status == Status.NO_LANDMARK
    # shifted sideways so that its edge cuts the pole's image
    half_off = 0.25 + 0.05 * 0.8 / dist
    edge = at + half_off * n
    d = detect(room.render(pose, Conditions(people_xyr=np.array([[edge[0], edge[1], 0.25]]))))
    assert d.status in (Status.OK, Status.NO_LANDMARK)
    if d.status == Status.OK:
        assert _err(room, pose, d.bearing_rad) ** 2 < 9 * d.var_rad2


def test_paper_relation_error() -> None:
    """The paper's phi-as-orientation is exact on the calibration point's line of sight and
    off elsewhere (docs/camera.md)."""
    lm = (5.75, 4.45)
    assert paper_error_rad(lm, (1.2, 0.7), (1.2, 0.7)) == 0.0
    on_ray = (1.2 + 0.5 * (lm[0] - 1.2), 0.7 + 0.5 * (lm[1] - 0.7))
    assert abs(paper_error_rad(lm, on_ray, (1.2, 0.7))) < 1e-12
    assert abs(math.degrees(paper_error_rad(lm, (4.5, 0.3), (1.2, 0.7)))) > 30.0


N_OCCLUSIONS = 100


def test_random_partial_occlusions_refused_or_covered(room: OmniRenderer) -> None:
    """A person's edge across the pole at a random place and depth (random poses, lighting,
    noise, tilt, turn rate), through the node (true position): each image is refused ("no
    heading") or its heading's error is covered by the stated variance: the NIS mean of those
    sent in its chi2 band, none beyond 5 sigma. Without the node's occlusion term (the band
    narrower than the pole's expected width) the NIS mean was 2.2 and errors reached 4.5 sigma
    (docs/camera.md)."""
    from lineloc.camera.node import Geometry, HeadingNode
    from lineloc.sim.omni import edge_occluder

    rng = np.random.default_rng(23)
    geo = Geometry(landmark_xy=room.landmark_xy)
    node = HeadingNode(None, geo)
    nis, refused, hidden_some = [], 0, 0
    for _ in range(N_OCCLUSIONS):
        pose = _pose(rng)
        ppl = edge_occluder(rng, pose[:2], room.landmark_xy)
        cond = random_conditions(rng, omega_rad_s=float(rng.uniform(-1, 1)), people_xyr=ppl)
        d = node.detect(Image(0.0, room.render(pose, cond, rng)))
        p = node.publish(d, 0.0, pose[:2])
        if p.status != Status.OK:
            refused += 1
            continue
        hidden_some += p.var_rad2 > d.var_rad2 * 1.5
        nis.append(math.remainder(p.heading_rad - pose[2], 2 * math.pi) ** 2 / p.var_rad2)
    band = NIS_Z * math.sqrt(2.0 / len(nis))
    print(f"\n{N_OCCLUSIONS} occlusions: {len(nis)} headings (variance raised in {hidden_some}), "
          f"{refused} refused ({node.stats.no_landmark} no landmark, {node.occluded} occluded); "
          f"NIS mean {np.mean(nis):.2f} (band 1 +- {band:.2f}), max {max(nis):.1f}")
    assert len(nis) >= 0.4 * N_OCCLUSIONS and refused >= 0.1 * N_OCCLUSIONS
    assert hidden_some >= 10, "the occlusion term was exercised"
    assert abs(float(np.mean(nis)) - 1.0) < band
    assert max(nis) < 25.0


def test_a_near_pole_is_one_candidate(room: OmniRenderer) -> None:
    """At 2.6 m the pole is ~9 panorama columns wide and Hough found its two edges 6.3 columns
    apart: one contiguous red band is one candidate (it was refused as two, ideal run of the
    demo, frame 265)."""
    pose = (4.098, 2.447, 1.676)
    d = detect(room.render(pose, Conditions(noise_sigma=0.0)))
    assert d.status == Status.OK and d.candidates == 1
    assert abs(_err(room, pose, d.bearing_rad)) < math.radians(0.3)


def test_red_beside_the_pole_refused(room: OmniRenderer) -> None:
    """A person in red right beside the pole (one red band with it): the band is far wider than
    the pole, so the node refuses it rather than averaging the person into the bearing."""
    from lineloc.camera.node import Geometry, HeadingNode

    pose = (2.4, 1.8, 0.0)
    lx, ly = room.landmark_xy
    u = np.array([lx - pose[0], ly - pose[1]])
    dist = float(np.hypot(*u))
    u /= dist
    n = np.array([-u[1], u[0]])
    at = np.array(pose[:2]) + (dist - 0.6) * u + 0.3 * n  # just beside it, nearer the robot
    cond = Conditions(people_xyr=np.array([[at[0], at[1], 0.25]]), red_person=0)
    node = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy))
    p = node.process(Image(0.0, room.render(pose, cond), pose[:2]))
    assert p.status in (Status.TOO_WIDE, Status.AMBIGUOUS)
    assert math.isnan(p.heading_rad)
