"""The camera node: images in, CameraHeading frames (firmware/can/lineloc.dbc) out on python-can.

One frame per image, Counter +1 mod 256 per image (so the robot counts what it missed). A
refused image (no landmark, two candidates) is sent as the DBC's "no heading" frame (Heading raw
-32768, Quality 0) rather than not at all, so the robot tells a blind camera from a dead one.
SampleAge is the time from the image's capture to the frame's transmission on the node's clock
(docs/protocol/can.md). The clock is injected: `SimClock` (the simulator's time, no sleeping;
what the tests use) or `WallClock` (time.monotonic, sleeping until a frame is due).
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

from lineloc.camera.detect import DetectorConfig, DetectorStats, Status, detect
from lineloc.camera.heading import heading_from_bearing, heading_paper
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
                 latency_s: float = 0.0) -> None:
        """latency_s: with a SimClock, the processing time the frame is sent after its capture
        (a WallClock measures the real one)."""
        if geometry.phi0_rad is None and geometry.landmark_xy is None:
            raise ValueError("need the landmark's position or the paper's phi0")
        self.bus = bus
        self.geometry = geometry
        self.det_cfg = det_cfg or DetectorConfig()
        self.clock: Clock = clock or SimClock()
        self.latency_s = latency_s
        self.stats = DetectorStats()
        self.counter = 0

    def heading(self, bearing_rad: float, robot_xy: tuple[float, float] | None
                ) -> tuple[float, float]:
        g = self.geometry
        if g.phi0_rad is not None:
            return heading_paper(bearing_rad, g.phi0_rad), 0.0
        xy = robot_xy if robot_xy is not None else g.robot_xy
        if xy is None or g.landmark_xy is None:
            raise ValueError("no robot position for the bearing -> heading relation")
        cov = None
        if g.pos_cov_m2 is not None:
            xx, xy_, yy = g.pos_cov_m2
            cov = np.array([[xx, xy_], [xy_, yy]])
        return heading_from_bearing(bearing_rad, g.landmark_xy, xy, cov)

    def process(self, im: Image) -> Published:
        d = detect(im.bgr, self.det_cfg)
        self.stats.count(d)
        if d.status == Status.OK:
            th, extra = self.heading(d.bearing_rad, im.robot_xy)
            var = min(d.var_rad2 + extra, VAR_MAX_RAD2)
            quality = 100
        else:
            th, var, quality = math.nan, VAR_MAX_RAD2, 0
        if isinstance(self.clock, SimClock):
            self.clock.sleep_until(im.capture_s + self.latency_s)
        sent = self.clock.now_s()
        age_ms = max(0, min(65535, int(round((sent - im.capture_s) * 1000.0))))
        data = lcan.encode_heading(th, var, self.counter, age_ms, quality)
        msg = can.Message(arbitration_id=lcan.ID_CAMERA_HEADING, is_extended_id=False,
                          data=data, timestamp=sent)
        if self.bus is not None:
            self.bus.send(msg)
        self.counter = (self.counter + 1) % 256
        return Published(msg, im.capture_s, sent, d.status, th, var, im.name)

    def run(self, images: Iterable[Image]) -> Iterator[Published]:
        for im in images:
            yield self.process(im)
