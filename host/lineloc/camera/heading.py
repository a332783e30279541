"""Bearing of the landmark -> the robot's heading (docs/camera.md, "Geometry").

The camera measures the landmark's bearing beta in its own frame (CCW from the robot's forward
axis, after the mounting offset). With the landmark at (x_m, y_m) and the robot at (x, y):

    theta = atan2(y_m - y, x_m - x) - beta                    (exact, camera on the robot's axis)

The paper takes the landmark's angle phi as the orientation directly, i.e. theta = phi0 - beta
with a constant phi0 (the landmark's world bearing where the camera was calibrated). That holds
only where the landmark's world bearing is phi0: on the ray from the landmark through the
calibration point, or everywhere for a landmark far away compared with the robot's travel. The
error elsewhere is atan2(y_m - y, x_m - x) - phi0 (`paper_error_rad`).

With the robot's position known to a covariance P_xy, the heading's variance gains J P J^T with
J = d atan2 / d(x, y) = [(y_m - y) / d^2, -(x_m - x) / d^2].

A pole of radius R at distance d is 2 asin(R / d) wide in the image. A red band narrower than
that by h is a pole partly hidden (a person's edge across it): the visible part's centroid lies
h / 2 off the pole's axis, to the hidden side, which the band alone does not tell; the variance
gains (h / 2)^2 (`occlusion`), and with more than `refuse_frac` of the pole hidden the image is
refused. (Unoccluded, the band is the expected width to 0.13 deg rms, docs/camera.md.)
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def wrap_pi(a: float) -> float:
    return math.remainder(a, 2.0 * math.pi)


def landmark_world_bearing(landmark_xy: tuple[float, float], robot_xy: tuple[float, float]
                           ) -> float:
    return math.atan2(landmark_xy[1] - robot_xy[1], landmark_xy[0] - robot_xy[0])


def heading_from_bearing(bearing_rad: float, landmark_xy: tuple[float, float],
                         robot_xy: tuple[float, float],
                         pos_cov_m2: npt.ArrayLike | None = None) -> tuple[float, float]:
    """(heading in (-pi, pi], the variance the position's uncertainty adds)."""
    dx, dy = landmark_xy[0] - robot_xy[0], landmark_xy[1] - robot_xy[1]
    d2 = dx * dx + dy * dy
    if d2 < 1e-6:
        raise ValueError("robot at the landmark: no bearing")
    theta = wrap_pi(math.atan2(dy, dx) - bearing_rad)
    if pos_cov_m2 is None:
        return theta, 0.0
    j = np.array([dy / d2, -dx / d2])
    p = np.asarray(pos_cov_m2, float).reshape(2, 2)
    return theta, float(j @ p @ j)


def heading_paper(bearing_rad: float, phi0_rad: float) -> float:
    """The paper's relation: the landmark's angle is the orientation (up to the constant phi0)."""
    return wrap_pi(phi0_rad - bearing_rad)


def paper_error_rad(landmark_xy: tuple[float, float], robot_xy: tuple[float, float],
                    calib_xy: tuple[float, float]) -> float:
    """What the paper's relation gets wrong at robot_xy when calibrated at calib_xy."""
    return wrap_pi(landmark_world_bearing(landmark_xy, robot_xy)
                   - landmark_world_bearing(landmark_xy, calib_xy))


def expected_width_rad(landmark_xy: tuple[float, float], robot_xy: tuple[float, float],
                       radius_m: float) -> float:
    """The angular width of a pole of radius_m seen from robot_xy."""
    d = math.hypot(landmark_xy[0] - robot_xy[0], landmark_xy[1] - robot_xy[1])
    return 2.0 * math.asin(min(1.0, radius_m / max(d, 1e-9)))


def occlusion(width_rad: float, landmark_xy: tuple[float, float], robot_xy: tuple[float, float],
              radius_m: float) -> tuple[float, float, float]:
    """(hidden width, the variance it adds (hidden / 2)^2, the expected width), rad."""
    w_exp = expected_width_rad(landmark_xy, robot_xy, radius_m)
    hidden = max(0.0, w_exp - width_rad) if math.isfinite(width_rad) else 0.0
    return hidden, 0.25 * hidden * hidden, w_exp
