"""The camera node: images in, CameraHeading frames (firmware/can/lineloc.dbc) out on python-can.

One frame per image, Counter +1 mod 256 per image (so the robot counts what it missed). A
refused image (no landmark, two candidates) is sent as the DBC's "no heading" frame (Heading raw
-32768, Quality 0) rather than not at all, so the robot tells a blind camera from a dead one.
SampleAge is the time from the image's capture to the frame's transmission on the node's clock
(docs/protocol/can.md). The clock is injected: `SimClock` (the simulator's time, no sleeping;
what the tests use) or `WallClock` (time.monotonic, sleeping until a frame is due).

The robot's position for the bearing -> heading relation comes from the image (the simulator
knows it), a fixed `Geometry.robot_xy`, or the bus (`bus_pose`: the localizer's own
LocalizerPose/LocalizerPoseCov frames, lineloc.camera.buspose) at the image's capture time, with
its covariance; an image without a position is sent as "no heading" (counted in `no_position`),
and so is one whose red band is less than a quarter of the pole's expected width (`occluded`:
a person's edge across it; a narrower band adds (hidden / 2)^2 to the variance,
lineloc.camera.heading.occlusion), or far wider than it (`too_wide`: something red beside it).
`process` = `detect` (the image alone: what can be cached) + `publish`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np
import numpy.typing as npt

from lineloc.camera.buspose import BusPose
from lineloc.camera.detect import Detection, DetectorConfig, DetectorStats, Status, detect
from lineloc.camera.heading import heading_from_bearing, heading_paper, occlusion
from lineloc.links import can as lcan

VAR_MAX_RAD2 = 0.65535  # the DBC's largest HeadingVar


class Clock(Protocol):
    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


@dataclass
class SimClock:
    t_s: float = 0.0

    def now_s(self) -> float:
        return self.t_s

    def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, t_s)


@dataclass
class WallClock:
    t0: float = field(default_factory=time.monotonic)

    def now_s(self) -> float:
        return time.monotonic() - self.t0

    def sleep_until(self, t_s: float) -> None:
        dt = t_s - self.now_s()
        if dt > 0:
            time.sleep(dt)


@dataclass(frozen=True)
class Image:
    capture_s: float  # on the node's clock
    bgr: npt.NDArray[np.uint8]
    robot_xy: tuple[float, float] | None = None  # where the robot is (the simulator knows)
    name: str = ""


@dataclass(frozen=True)
class Geometry:
    """How a bearing becomes a heading: the landmark and the robot's position (exact relation),
    or the paper's constant phi0 (docs/camera.md)."""

    landmark_xy: tuple[float, float] | None = None
    robot_xy: tuple[float, float] | None = None  # fixed position, when the image has none
    pos_cov_m2: tuple[float, float, float] | None = None  # (xx, xy, yy) of that position
    phi0_rad: float | None = None  # the paper's relation (heading = phi0 - bearing)
    # the landmark's radius: a red band narrower than the pole's expected width is a partial
    # occlusion (variance + (hidden/2)^2; more than occluded_refuse_frac hidden: refused);
    # 0: not checked
    landmark_radius_m: float = 0.05
    occluded_refuse_frac: float = 0.75
    # a band wider than too_wide_factor x the expected width + too_wide_slack_rad is something
    # red beside the pole (a person in red next to it): refused, never averaged into the bearing
    too_wide_factor: float = 1.5
    too_wide_slack_rad: float = math.radians(0.5)


@dataclass(frozen=True)
class Published:
    message: can.Message
    capture_s: float
    sent_s: float
    status: Status
    heading_rad: float
    var_rad2: float
    name: str


class HeadingNode:
    def __init__(self, bus: can.BusABC | None, geometry: Geometry,
                 det_cfg: DetectorConfig | None = None, clock: Clock | None = None,
                 latency_s: float = 0.0, bus_pose: BusPose | None = None) -> None:
        """latency_s: with a SimClock, the processing time the frame is sent after its capture
        (a WallClock measures the real one). bus_pose: take the robot's position from the
        localizer's frames (fed by the caller, or read off `bus` by `read_bus`) instead of the
        image's or the geometry's fixed one."""
        if geometry.phi0_rad is None and geometry.landmark_xy is None:
            raise ValueError("need the landmark's position or the paper's phi0")
        self.bus = bus
        self.geometry = geometry
        self.det_cfg = det_cfg or DetectorConfig()
        self.clock: Clock = clock or SimClock()
        self.latency_s = latency_s
        self.bus_pose = bus_pose
        self.stats = DetectorStats()
        self.no_position = 0  # detections sent as "no heading" for want of a position
        self.occluded = 0  # ... because most of the pole was hidden (Geometry.landmark_radius_m)
        self.too_wide = 0  # ... because the band was far wider than the pole (red beside it)
        self.counter = 0

    def heading(self, bearing_rad: float, robot_xy: tuple[float, float] | None,
                pos_cov_m2: npt.ArrayLike | None = None) -> tuple[float, float]:
        """(heading, the variance the position adds). pos_cov_m2 (2x2) overrides the
        geometry's fixed one."""
        g = self.geometry
        if g.phi0_rad is not None:
            return heading_paper(bearing_rad, g.phi0_rad), 0.0
        xy = robot_xy if robot_xy is not None else g.robot_xy
        if xy is None or g.landmark_xy is None:
            raise ValueError("no robot position for the bearing -> heading relation")
        cov = None if pos_cov_m2 is None else np.asarray(pos_cov_m2, float).reshape(2, 2)
        if cov is None and g.pos_cov_m2 is not None:
            xx, xy_, yy = g.pos_cov_m2
            cov = np.array([[xx, xy_], [xy_, yy]])
        return heading_from_bearing(bearing_rad, g.landmark_xy, xy, cov)

    def read_bus(self) -> int:
        """Take every frame waiting on the bus into bus_pose (stamped on the node's clock);
        returns how many pose frames were read."""
        if self.bus is None or self.bus_pose is None:
            return 0
        n = 0
        while True:
            m = self.bus.recv(0.0)
            if m is None:
                return n
            n += self.bus_pose.feed(m, self.clock.now_s())

    def _position(self, capture_s: float, robot_xy: tuple[float, float] | None
                  ) -> tuple[tuple[float, float] | None, npt.ArrayLike | None]:
        if self.geometry.phi0_rad is not None:
            return None, None
        if self.bus_pose is not None:
            bp = self.bus_pose.at(capture_s)
            return (None, None) if bp is None else (bp.xy, bp.cov_xy_m2)
        return (robot_xy if robot_xy is not None else self.geometry.robot_xy), None

    def detect(self, im: Image) -> Detection:
        """The image alone -> the landmark's bearing (counted in `stats`)."""
        d = detect(im.bgr, self.det_cfg)
        self.stats.count(d)
        return d

    def publish(self, d: Detection, capture_s: float, robot_xy: tuple[float, float] | None = None,
                name: str = "", counter: int | None = None) -> Published:
        """One frame for an image's detection: the heading from the position at its capture
        time (robot_xy: the image's own, when the source knows it), SampleAge from its capture
        time; counter: the frame's Counter (default: the node's own, +1 per image)."""
        quality = 0
        th, var = math.nan, VAR_MAX_RAD2
        status = d.status
        if d.status == Status.OK:
            g = self.geometry
            xy, cov = self._position(capture_s, robot_xy)
            hidden, occ_var, w_exp = 0.0, 0.0, 0.0
            if xy is not None and g.landmark_xy is not None and g.landmark_radius_m > 0:
                hidden, occ_var, w_exp = occlusion(d.width_rad, g.landmark_xy, xy,
                                                   g.landmark_radius_m)
            if xy is None and g.phi0_rad is None:
                self.no_position += 1
                status = Status.NO_POSITION
            elif hidden > g.occluded_refuse_frac * w_exp:
                self.occluded += 1
                status = Status.OCCLUDED
            elif w_exp > 0 and d.width_rad > g.too_wide_factor * w_exp + g.too_wide_slack_rad:
                self.too_wide += 1
                status = Status.TOO_WIDE
            else:
                th, extra = self.heading(d.bearing_rad, xy, cov)
                var = min(d.var_rad2 + extra + occ_var, VAR_MAX_RAD2)
                quality = 100
        if isinstance(self.clock, SimClock):
            self.clock.sleep_until(capture_s + self.latency_s)
        sent = self.clock.now_s()
        age_ms = max(0, min(65535, int(round((sent - capture_s) * 1000.0))))
        k = self.counter if counter is None else counter % 256
        data = lcan.encode_heading(th, var, k, age_ms, quality)
        msg = can.Message(arbitration_id=lcan.ID_CAMERA_HEADING, is_extended_id=False,
                          data=data, timestamp=sent)
        if self.bus is not None:
            self.bus.send(msg)
        self.counter = (k + 1) % 256
        return Published(msg, capture_s, sent, status, th, var, name)

    def process(self, im: Image) -> Published:
        return self.publish(self.detect(im), im.capture_s, im.robot_xy, im.name)

    def run(self, images: Iterable[Image]) -> Iterator[Published]:
        for im in images:
            yield self.process(im)
