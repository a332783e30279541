"""The omni-directional camera's geometry: a central catadioptric camera looking up into an
equiangular mirror (Chahl & Srinivasan), optical axis vertical, so that

- a pixel's angle about the image centre is the azimuth alpha of its ray in the camera frame
  (CCW from the camera's x axis, which is the robot's forward axis after `azimuth_offset_rad`),
  image right = forward, image up = left (the mirror's flip is undone by the calibration);
- its distance from the centre r is linear in the ray's elevation e between the annulus'
  inner radius (e_min) and outer radius (e_max).

A vertical line in the world (the paper's landmark, parallel to the optical axis) therefore
projects to a radial line in the omni image and to a vertical line in the unwrapped panorama.
docs/camera.md has the figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class OmniModel:
    width_px: int = 640
    height_px: int = 480
    cx_px: float = 319.5
    cy_px: float = 239.5
    r_in_px: float = 40.0  # inner edge of the annulus (the mirror's hole / the camera itself)
    r_out_px: float = 232.0  # outer edge
    elev_min_rad: float = math.radians(-35.0)  # elevation seen at r_in
    elev_max_rad: float = math.radians(35.0)  # elevation seen at r_out
    height_m: float = 0.70  # optical centre above the floor
    azimuth_offset_rad: float = 0.0  # camera x axis relative to the robot's x axis (calibration)

    def elevation_of_radius(self, r_px: npt.ArrayLike) -> F64:
        k = (np.asarray(r_px, float) - self.r_in_px) / (self.r_out_px - self.r_in_px)
        return np.asarray(self.elev_min_rad + k * (self.elev_max_rad - self.elev_min_rad))

    def radius_of_elevation(self, e_rad: npt.ArrayLike) -> F64:
        k = (np.asarray(e_rad, float) - self.elev_min_rad) / (self.elev_max_rad - self.elev_min_rad)
        return np.asarray(self.r_in_px + k * (self.r_out_px - self.r_in_px))

    def project(self, azimuth_rad: npt.ArrayLike, elev_rad: npt.ArrayLike) -> tuple[F64, F64]:
        """Ray (camera frame) -> pixel (u right, v down)."""
        r = self.radius_of_elevation(elev_rad)
        a = np.asarray(azimuth_rad, float)
        return self.cx_px + r * np.cos(a), self.cy_px - r * np.sin(a)


@dataclass(frozen=True)
class Panorama:
    """The unwrapped image: column j is azimuth 2*pi*j/cols (camera frame), row i runs from
    the outer radius (top, e_max) to the inner one (bottom, e_min)."""

    cols: int = 1440
    rows: int = 96

    @property
    def rad_per_col(self) -> float:
        return 2.0 * math.pi / self.cols

    def azimuth_of_col(self, col: npt.ArrayLike) -> F64:
        return np.asarray(np.asarray(col, float) * self.rad_per_col)


@cache
def unwrap_maps(model: OmniModel, pano: Panorama) -> tuple[F32, F32]:
    """cv2.remap maps from the omni image to the panorama (map_x, map_y), rows x cols."""
    j = np.arange(pano.cols, dtype=np.float64)
    i = np.arange(pano.rows, dtype=np.float64)
    a = pano.azimuth_of_col(j)
    r = model.r_out_px - (i + 0.5) / pano.rows * (model.r_out_px - model.r_in_px)
    mx = model.cx_px + r[:, None] * np.cos(a)[None, :]
    my = model.cy_px - r[:, None] * np.sin(a)[None, :]
    return mx.astype(np.float32), my.astype(np.float32)


@cache
def wrap_maps(model: OmniModel, cols: int, rows: int) -> tuple[F32, F32, npt.NDArray[np.bool_]]:
    """cv2.remap maps from a panorama of cols x rows (column j = azimuth 2*pi*j/cols, row 0 =
    e_max at the top) to the omni image, and the annulus mask. The panorama is expected padded
    with its first column repeated at the end (wrap-around)."""
    v, u = np.mgrid[0:model.height_px, 0:model.width_px].astype(np.float64)
    du, dv = u - model.cx_px, -(v - model.cy_px)
    r = np.hypot(du, dv)
    a = np.mod(np.arctan2(dv, du), 2.0 * math.pi)
    mx = a / (2.0 * math.pi) * cols
    my = (model.r_out_px - r) / (model.r_out_px - model.r_in_px) * rows - 0.5
    inside = (r >= model.r_in_px) & (r <= model.r_out_px)
    return mx.astype(np.float32), my.astype(np.float32), inside
