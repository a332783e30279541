"""The robot's position from the bus: the localizer's own LocalizerPose (0x180) and
LocalizerPoseCov (0x181) frames (firmware/can/lineloc.dbc, decoded by lineloc.links.can), for
the camera node's bearing -> heading relation (docs/camera.md, "Position from the bus").

The firmware sends both frames every `app.can_pose_period` cycles, the pose first; a frame is
stamped with its reception time on the node's clock (the pose is the filter's at its cycle, a
few ms of bus latency at most before that). `at(t)` answers with what the node knew at t: the
newest pose received at or before t, extrapolated linearly to t from the two newest (the robot
moves up to 3 cm between 100 ms cycles: 0.6 deg at 3 m from the landmark), with that pose's
covariance when its LocalizerPoseCov came (the Counter pairs them, mod 16). Only frames stamped
at or before t are used, so the answer does not depend on what arrives later.

Feeding the filter's own position back into its heading correlates the measurement with the
state: docs/camera.md has what that does to the filter's consistency.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import can
import numpy as np
import numpy.typing as npt

from lineloc.links import can as lcan

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BusFix:
    """One pose from the bus: reception time (node clock), position, heading, its covariance
    (3x3 of x, y, theta) when the matching LocalizerPoseCov came, else None."""

    t_s: float
    x_m: float
    y_m: float
    theta_rad: float
    counter: int
    cov: F64 | None = None


@dataclass(frozen=True)
class BusPosition:
    """What `BusPose.at` answers: the position at the asked time and its 2x2 covariance."""

    xy: tuple[float, float]
    cov_xy_m2: F64 | None
    age_s: float  # from the newest pose used to the asked time
    extrapolated: bool


class BusPose:
    def __init__(self, extrapolate: bool = True, max_age_s: float = 0.5,
                 max_gap_s: float = 0.35, keep: int = 64) -> None:
        """max_age_s: a pose older than this at the asked time is no position (the localizer
        stopped sending); max_gap_s: two poses further apart than this are not extrapolated
        from (a restart, lost frames)."""
        self.extrapolate = extrapolate
        self.max_age_s = max_age_s
        self.max_gap_s = max_gap_s
        self.fixes: deque[BusFix] = deque(maxlen=keep)
        self.poses = 0
        self.covs = 0
        self.covs_unpaired = 0
        self.bad_frames = 0

    def feed(self, msg: can.Message, t_s: float | None = None) -> bool:
        """One frame off the bus (any id; only 0x180 / 0x181 are read), stamped t_s (default
        msg.timestamp). True when it changed what the node knows."""
        fid = msg.arbitration_id
        if msg.is_extended_id or fid not in (lcan.ID_POSE, lcan.ID_POSE_COV):
            return False
        t = float(msg.timestamp if t_s is None else t_s)
        try:
            _, sig = lcan.from_message(msg)
        except lcan.CanCodecError:
            self.bad_frames += 1
            return False
        if fid == lcan.ID_POSE:
            p = lcan.pose_from_signals(sig)
            if not all(math.isfinite(v) for v in (p.x_m, p.y_m, p.theta_rad)):
                self.bad_frames += 1
                return False
            self.fixes.append(BusFix(t, p.x_m, p.y_m, p.theta_rad, p.counter))
            self.poses += 1
            return True
        last = self.fixes[-1] if self.fixes else None
        if last is None or last.cov is not None or (last.counter % 16) != int(sig["Counter"]):
            self.covs_unpaired += 1
            return False
        self.fixes[-1] = BusFix(last.t_s, last.x_m, last.y_m, last.theta_rad, last.counter,
                                lcan.cov_from_signals(sig))
        self.covs += 1
        return True

    def at(self, t_s: float) -> BusPosition | None:
        """The position at t_s from the frames stamped at or before t_s (None: none fresh)."""
        before = [f for f in self.fixes if f.t_s <= t_s]
        if not before:
            return None
        b = before[-1]
        age = t_s - b.t_s
        if age > self.max_age_s:
            return None
        cov = None if b.cov is None else np.asarray(b.cov[:2, :2], dtype=np.float64)
        x, y = b.x_m, b.y_m
        ext = False
        if self.extrapolate and len(before) >= 2 and age > 0:
            a = before[-2]
            dt = b.t_s - a.t_s
            if 0 < dt <= self.max_gap_s:
                x += (b.x_m - a.x_m) / dt * age
                y += (b.y_m - a.y_m) / dt * age
                ext = True
        return BusPosition((x, y), cov, age, ext)
