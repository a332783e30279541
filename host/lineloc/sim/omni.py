"""Synthetic omni-directional images of the simulator's worlds (docs/camera.md).

The scene: the world's walls as vertical planes (the paper room's wooden plates 0.5 m high, so
the camera at 0.7 m sees the cement walls over them; every other wall 2.8 m), a grey floor, a
pale ceiling, the red landmark (a vertical cylinder, radius 5 cm, floor to 2.2 m) and people
(cylinders of their radius, 1.75 m, dark clothes; optionally one in red). A panorama is rendered
by a per-column depth buffer (exact ray casts, lineloc.sim.worlds), blurred along the azimuth
for the robot's rotation during the exposure, and wrapped into the omni image through the
camera model (lineloc.camera.model). Then lighting (gain, gradient) and sensor noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import cv2
import numpy as np
import numpy.typing as npt

from lineloc.camera.model import OmniModel, wrap_maps
from lineloc.sim.worlds import World, get_world, raycast_index

F64 = npt.NDArray[np.float64]
U8 = npt.NDArray[np.uint8]

PLATE_HEIGHT_M = 0.5
WALL_HEIGHT_M = 2.8
PERSON_HEIGHT_M = 1.75
LANDMARK_RADIUS_M = 0.05
LANDMARK_HEIGHT_M = 2.2
RED_BGR = (40.0, 35.0, 200.0)
FLOOR_BGR = (110.0, 115.0, 120.0)
CEILING_BGR = (215.0, 215.0, 205.0)


def default_landmark(world: World) -> tuple[float, float]:
    """A corner of the world's bounding box, 0.15 m in: by a wall, where a pole would stand."""
    s = world.segments
    x1 = float(max(s[:, 0].max(), s[:, 2].max()))
    y0, y1 = float(min(s[:, 1].min(), s[:, 3].min())), float(max(s[:, 1].max(), s[:, 3].max()))
    if world.name == "l_corridor":
        return (x1 - 0.15, y0 + 0.15)
    return (x1 - 0.15, y1 - 0.15)


@dataclass(frozen=True)
class Conditions:
    """What makes one image differ from the ideal."""

    noise_sigma: float = 3.0  # additive Gaussian, DN (8 bit)
    gain: float = 1.0  # global illumination
    gradient: float = 0.0  # +- this fraction of brightness across the image (a window)
    gradient_dir_rad: float = 0.0
    omega_rad_s: float = 0.0  # the robot's turn rate (motion blur along the azimuth)
    exposure_s: float = 0.01
    people_xyr: F64 = field(default_factory=lambda: np.zeros((0, 3)))  # (P, 3) x y radius
    red_person: int = -1  # index of a person wearing red (a second red candidate), -1: none
    extra_red_xy: tuple[tuple[float, float], ...] = ()  # further red poles (distractors)
    # the image's centre off the calibrated one, px: the robot's tilt on an uneven floor (a
    # fresh draw per frame) plus the mirror's mounting error (the same in every frame)
    centre_shift_px: tuple[float, float] = (0.0, 0.0)


@dataclass
class OmniRenderer:
    world: World
    landmark_xy: tuple[float, float]
    model: OmniModel = OmniModel()
    cols: int = 1536
    rows: int = 160
    _seg_h: F64 = field(init=False)

    def __post_init__(self) -> None:
        n = self.world.segments.shape[0]
        h = np.full(n, WALL_HEIGHT_M)
        if self.world.name == "paper_room":
            h[:14] = PLATE_HEIGHT_M  # the arena's 14 plates (worlds._paper_room)
        self._seg_h = h

    @classmethod
    def for_world(cls, name: str, **kw: object) -> OmniRenderer:
        w = get_world(name)
        return cls(w, default_landmark(w), **kw)  # type: ignore[arg-type]

    def _elev(self) -> F64:
        m = self.model
        i = np.arange(self.rows)
        return np.asarray(m.elev_max_rad - (i + 0.5) / self.rows * (m.elev_max_rad
                                                                    - m.elev_min_rad))

    def panorama(self, pose: tuple[float, float, float], cond: Conditions) -> F64:
        """rows x cols x 3 float BGR, column j = camera azimuth 2 pi j / cols."""
        m = self.model
        az: F64 = np.arange(self.cols, dtype=np.float64) * (2 * math.pi / self.cols)
        cam_pose = np.array([pose[0], pose[1], pose[2] + m.azimuth_offset_rad])
        e = self._elev()[:, None]
        tan_e = np.tan(e)
        floor = e < 0
        d_floor = np.where(floor, m.height_m / np.maximum(-tan_e, 1e-9), np.inf)  # (rows, 1)
        shade = np.clip(1.0 - d_floor / 25.0, 0.6, 1.0)
        row_bgr = np.where(floor, np.asarray(FLOOR_BGR)[None, :] * shade,
                           np.asarray(CEILING_BGR)[None, :])  # (rows, 3): a row's colour
        img = np.repeat(row_bgr[:, None, :], self.cols, axis=1)
        zbuf = np.repeat(d_floor, self.cols, axis=1)  # inf above the horizon
        # walls: two passes (low plates, then the walls behind them seen over the plates)
        segs = self.world.segments
        for low in (True, False):
            sel = (self._seg_h < WALL_HEIGHT_M) == low
            if not sel.any():
                continue
            idx_all = np.nonzero(sel)[0]
            d, k = raycast_index(segs[sel], cam_pose, az)
            hit = k >= 0
            height = np.where(hit, self._seg_h[idx_all[np.maximum(k, 0)]], 0.0)
            top = np.arctan2(height - m.height_m, d)
            bot = np.arctan2(-m.height_m, d)
            tone = 0.75 + 0.25 * np.cos(1.7 * idx_all[np.maximum(k, 0)])
            base = np.array([150.0, 170.0, 190.0]) if low else np.array([160.0, 160.0, 155.0])
            self._paint(img, zbuf, e, d, bot, top, hit, base[None, :] * tone[:, None])
        lm = [(self.landmark_xy, LANDMARK_RADIUS_M, LANDMARK_HEIGHT_M, np.array(RED_BGR))]
        lm += [(xy, LANDMARK_RADIUS_M, LANDMARK_HEIGHT_M, np.array(RED_BGR))
               for xy in cond.extra_red_xy]
        for i, (x, y, r) in enumerate(np.asarray(cond.people_xyr, float).reshape(-1, 3)):
            colour = np.array(RED_BGR) if i == cond.red_person else np.array([70.0, 55.0, 45.0])
            lm.append(((float(x), float(y)), float(r), PERSON_HEIGHT_M, colour))
        for xy, r, h, colour in lm:
            self._cylinder(img, zbuf, e, az, cam_pose, xy, r, h, colour)
        return self._blur(img, cond)

    def _paint(self, img: F64, zbuf: F64, e: F64, d: F64, lo: F64, hi: F64, hit: npt.ArrayLike,
               colour: F64) -> None:
        hit_b = np.asarray(hit, dtype=bool)
        cols = np.nonzero(hit_b)[0]  # only the columns the object covers
        if cols.size == 0:
            return
        if colour.shape[0] != d.shape[0]:
            colour = np.broadcast_to(colour, (d.shape[0], 3))
        if cols[-1] - cols[0] + 1 == cols.size:  # one run of columns (a wall, most cylinders):
            sl = slice(int(cols[0]), int(cols[-1]) + 1)  # paint through views, in place
            z, sub = zbuf[:, sl], img[:, sl]
            d, lo, hi, colour = d[sl], lo[sl], hi[sl], colour[sl]
            cover = (e >= lo[None, :]) & (e <= hi[None, :]) & (d[None, :] < z)
            np.copyto(z, np.broadcast_to(d[None, :], z.shape), where=cover)
            np.copyto(sub, np.broadcast_to(colour[None, :, :], sub.shape), where=cover[:, :, None])
            return
        d, lo, hi, colour = d[cols], lo[cols], hi[cols], colour[cols]
        z = zbuf[:, cols]
        cover = (e >= lo[None, :]) & (e <= hi[None, :]) & (d[None, :] < z)
        np.copyto(z, np.broadcast_to(d[None, :], z.shape), where=cover)
        zbuf[:, cols] = z
        sub = img[:, cols]
        np.copyto(sub, np.broadcast_to(colour[None, :, :], sub.shape), where=cover[:, :, None])
        img[:, cols] = sub

    def _cylinder(self, img: F64, zbuf: F64, e: F64, az: F64, cam_pose: npt.NDArray[np.floating],
                  xy: tuple[float, float], r: float, h: float, colour: F64) -> None:
        m = self.model
        dx, dy = xy[0] - cam_pose[0], xy[1] - cam_pose[1]
        dist = math.hypot(dx, dy)
        if dist <= r:
            return
        bearing = math.atan2(dy, dx) - cam_pose[2]
        half = math.asin(min(1.0, r / dist))
        off = np.remainder(az - bearing + math.pi, 2 * math.pi) - math.pi
        hit = np.abs(off) < half
        if not hit.any():
            return
        # distance to the near surface along each ray; Lambert-like shading across the cylinder
        s = np.clip(np.abs(off) / half, 0.0, 1.0)
        d = dist * np.cos(off) - np.sqrt(np.maximum(r * r - (dist * np.sin(off)) ** 2, 0.0))
        lo = np.arctan2(-m.height_m, d)
        hi = np.arctan2(h - m.height_m, d)
        shade = (0.55 + 0.45 * np.sqrt(1.0 - s ** 2))[:, None]
        self._paint(img, zbuf, e, d, lo, hi, hit, colour[None, :] * shade)

    def _blur(self, img: F64, cond: Conditions) -> F64:
        k = int(round(abs(cond.omega_rad_s) * cond.exposure_s / (2 * math.pi) * self.cols))
        if k < 2:
            return img
        pad = k
        ext = np.concatenate([img[:, -pad:], img, img[:, :pad]], axis=1).astype(np.float32)
        out = cv2.blur(ext, (k, 1))
        return np.asarray(out[:, pad:-pad], dtype=np.float64)

    def render(self, pose: tuple[float, float, float], cond: Conditions | None = None,
               rng: np.random.Generator | None = None) -> U8:
        """The omni image (height x width x 3, uint8 BGR) seen at the robot's pose."""
        c = cond or Conditions()
        pano = self.panorama(pose, c)
        pano = np.concatenate([pano, pano[:, :1]], axis=1).astype(np.float32)
        mx, my, inside = wrap_maps(self.model, self.cols, self.rows)
        omni = cv2.remap(pano, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        omni[~inside] = np.float32(8.0)
        m = self.model
        if c.gradient:
            du, dv = _centred_grid(m)
            t = (du * math.cos(c.gradient_dir_rad) - dv * math.sin(c.gradient_dir_rad)) / m.r_out_px
            omni = omni * (1.0 + c.gradient * t)[:, :, None]
        omni = omni * c.gain
        if c.noise_sigma > 0:
            g = rng if rng is not None else np.random.default_rng(0)
            omni = omni + c.noise_sigma * g.standard_normal(omni.shape, dtype=np.float32)
        if c.centre_shift_px != (0.0, 0.0):  # the mirror's centre off its calibrated place
            a = np.array([[1, 0, c.centre_shift_px[0]], [0, 1, c.centre_shift_px[1]]], np.float32)
            omni = cv2.warpAffine(np.asarray(omni, np.float32), a, (m.width_px, m.height_px),
                                  flags=cv2.INTER_LINEAR, borderValue=(8.0, 8.0, 8.0))
        return np.asarray(np.clip(np.rint(omni), 0, 255), dtype=np.uint8)


@cache
def _centred_grid(m: OmniModel) -> tuple[F64, F64]:
    """Pixel coordinates about the image centre (u - cx, v - cy), height x width."""
    v, u = np.mgrid[0:m.height_px, 0:m.width_px]
    return u - m.cx_px, v - m.cy_px


def edge_occluder(rng: np.random.Generator, robot_xy: tuple[float, float],
                  landmark_xy: tuple[float, float], across: float = 1.5) -> F64:
    """A person (x, y, radius) between the robot and the landmark whose edge, seen from the
    robot, falls across the pole: at a random place along the line of sight (0.6 m from either
    end), the edge at a random fraction in [-across, across] of the pole's half width from its
    axis (|fraction| < 1: the pole partly hidden; the sign: which part), from either side."""
    u = np.asarray(landmark_xy, float) - np.asarray(robot_xy, float)
    dist = float(np.hypot(*u))
    u /= dist
    n = np.array([-u[1], u[0]])
    s = float(rng.uniform(0.6, max(0.7, dist - 0.6)))
    rp = float(rng.uniform(0.18, 0.28))
    half = math.asin(min(1.0, LANDMARK_RADIUS_M / dist))
    a = float(rng.uniform(-across, across)) * half
    side = float(rng.choice([-1.0, 1.0]))
    c = np.asarray(robot_xy, float) + s * u + side * (rp / math.cos(a) + s * math.tan(a)) * n
    return np.array([[c[0], c[1], rp]])


TILT_SHIFT_SIGMA_PX = 0.8  # per axis: ~0.3 deg of tilt at 0.37 deg of elevation per radial px


def random_conditions(rng: np.random.Generator, omega_rad_s: float = 0.0,
                      people_xyr: F64 | None = None,
                      tilt_sigma_px: float = TILT_SHIFT_SIGMA_PX) -> Conditions:
    """Lighting and noise drawn as a day in a room would vary them, and the frame's tilt."""
    sh = rng.normal(0.0, tilt_sigma_px, 2)
    return Conditions(centre_shift_px=(float(sh[0]), float(sh[1])),
                      noise_sigma=float(rng.uniform(1.0, 6.0)), gain=float(rng.uniform(0.55, 1.25)),
                      gradient=float(rng.uniform(0.0, 0.3)),
                      gradient_dir_rad=float(rng.uniform(0, 2 * math.pi)),
                      omega_rad_s=omega_rad_s, exposure_s=float(rng.uniform(0.005, 0.02)),
                      people_xyr=np.zeros((0, 3)) if people_xyr is None else people_xyr)
