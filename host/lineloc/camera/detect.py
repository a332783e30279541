"""The landmark detector of the paper's Sec. III.B, on an omni-directional image.

Steps (the paper's order): a noise filter (median, 3x3), the red area (HSV: hue within
`hue_tol_deg` of red, saturation and value above their floors), grey conversion (the red area's
grey levels, binarised), the image unwrapped into a panorama (lineloc.camera.model) where the
landmark is vertical, and a Hough transform for near-vertical lines (cv2.HoughLines, theta
within `max_tilt_deg` of vertical, at least `min_rows` votes = the landmark's visible height).
Lines closer than `merge_cols` columns are one candidate, and so are candidates that form one
contiguous band of red columns (a near pole's two edges); its azimuth is the centroid of the red
pixels in its columns (sub-column).

Outcomes: OK with the landmark's bearing in the camera frame and a variance; NO_LANDMARK (no
vertical red line); AMBIGUOUS (two or more candidates: refused, never guessed). Counters in
`DetectorStats`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import cv2
import numpy as np
import numpy.typing as npt

from lineloc.camera.model import OmniModel, Panorama, unwrap_maps

U8 = npt.NDArray[np.uint8]

PAPER_VAR_RAD2 = 0.0265  # the paper's heading variance (compass comparison)


class Status(IntEnum):
    OK = 0
    NO_LANDMARK = 1
    AMBIGUOUS = 2
    NO_POSITION = 3  # the node's, not the detector's: a landmark but no robot position
    OCCLUDED = 4  # the node's: most of the pole hidden (its band far narrower than expected)
    TOO_WIDE = 5  # the node's: the band far wider than the pole (something red beside it)


@dataclass(frozen=True)
class DetectorConfig:
    model: OmniModel = OmniModel()
    pano: Panorama = Panorama()
    median_ksize: int = 3
    hue_tol_deg: float = 12.0  # red: hue within this of 0 deg (OpenCV hue is deg / 2)
    sat_min: int = 110
    val_min: int = 45
    min_rows: int = 12  # Hough votes: panorama rows of red a vertical line needs (of `pano.rows`)
    max_tilt_deg: float = 3.0
    merge_cols: int = 6  # lines closer than this (columns) belong to one candidate
    # variance: "paper" = PAPER_VAR_RAD2 always; "estimated" = from the detection (below)
    var_mode: str = "estimated"
    var_floor_rad2: float = 1e-5  # the CAN frame's smallest HeadingVar (raw 1)
    # the image centre's uncertainty, px per axis: the robot's tilt on the floor and the
    # mirror's calibration (a bearing error of centre_jitter_px / r at radius r)
    centre_jitter_px: float = 0.53  # fitted: NIS mean ~1 over 300 synthetic images (docs)
    var_safety: float = 1.0  # multiplies the estimated variance


@dataclass(frozen=True)
class Detection:
    status: Status
    bearing_rad: float = math.nan  # landmark azimuth in the camera frame, [0, 2 pi)
    var_rad2: float = math.nan
    width_rad: float = math.nan  # angular width of the red column band
    rows: int = 0  # panorama rows of red at the landmark (its visible height)
    candidates: int = 0
    candidate_bearings_rad: tuple[float, ...] = ()


@dataclass
class DetectorStats:
    images: int = 0
    ok: int = 0
    no_landmark: int = 0
    ambiguous: int = 0
    by_status: dict[str, int] = field(default_factory=dict)

    def count(self, d: Detection) -> None:
        self.images += 1
        if d.status == Status.OK:
            self.ok += 1
        elif d.status == Status.NO_LANDMARK:
            self.no_landmark += 1
        else:
            self.ambiguous += 1


def red_mask(img_bgr: U8, cfg: DetectorConfig) -> U8:
    """Noise filter, red area, grey conversion: 255 where the (filtered) pixel is red."""
    img = cv2.medianBlur(img_bgr, cfg.median_ksize) if cfg.median_ksize > 1 else img_bgr
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    h_tol = int(round(cfg.hue_tol_deg / 2.0))
    lo1 = cv2.inRange(hsv, (0, cfg.sat_min, cfg.val_min), (h_tol, 255, 255))
    lo2 = cv2.inRange(hsv, (180 - h_tol, cfg.sat_min, cfg.val_min), (180, 255, 255))
    red = cv2.bitwise_or(lo1, lo2)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)  # the red area in grey levels ...
    grey = cv2.bitwise_and(grey, grey, mask=red)
    return np.asarray(np.where(grey > 0, 255, 0), dtype=np.uint8)  # ... binarised for Hough


def unwrap(img: U8, cfg: DetectorConfig, interpolation: int = cv2.INTER_NEAREST) -> U8:
    mx, my = unwrap_maps(cfg.model, cfg.pano)
    return np.asarray(cv2.remap(img, mx, my, interpolation, borderMode=cv2.BORDER_CONSTANT))


def _hough_cols(pano_mask: U8, cfg: DetectorConfig) -> list[float]:
    """Columns (at the panorama's middle row) of the near-vertical Hough lines; the panorama is
    padded by merge_cols*2 columns at each side so a landmark across azimuth 0 is one line."""
    pad = 2 * cfg.merge_cols
    padded = np.concatenate([pano_mask[:, -pad:], pano_mask, pano_mask[:, :pad]], axis=1)
    tilt = math.radians(cfg.max_tilt_deg)
    y_mid = pano_mask.shape[0] / 2.0
    cols: list[float] = []
    for t0, t1 in ((0.0, tilt), (math.pi - tilt, math.pi)):
        lines = cv2.HoughLines(padded, 1, math.radians(0.5), cfg.min_rows, min_theta=t0,
                               max_theta=t1)
        if lines is None:
            continue
        for rho, theta in lines[:, 0, :]:
            c = math.cos(theta)
            if abs(c) < 1e-6:
                continue
            cols.append((rho - y_mid * math.sin(theta)) / c - pad)
    return cols


def _clusters(cols: list[float], n: int, merge: int) -> list[tuple[float, float]]:
    """Groups of Hough columns (mod n): (first, last) of each, last >= first (may exceed n)."""
    if not cols:
        return []
    xs = sorted(c % n for c in cols)
    groups: list[list[float]] = [[xs[0]]]
    for x in xs[1:]:
        if x - groups[-1][-1] <= merge:
            groups[-1].append(x)
        else:
            groups.append([x])
    if len(groups) > 1 and groups[0][0] + n - groups[-1][-1] <= merge:  # across azimuth 0
        groups[0] = groups[-1] + [x + n for x in groups[0]]
        groups.pop()
    return [(g[0], g[-1]) for g in groups]


def _merge_connected(groups: list[tuple[float, float]], pano_mask: U8
                     ) -> list[tuple[float, float]]:
    """Candidates that are one contiguous band of red columns are one candidate: a near pole is
    up to ~10 columns wide and Hough may find its two edges more than merge_cols apart (seen at
    2.6 m). Two red things with a column without red between them stay apart."""
    if len(groups) < 2:
        return groups
    n = pano_mask.shape[1]
    red = np.asarray(pano_mask.any(axis=0), dtype=bool)

    def joined(a_last: float, b_first: float) -> bool:
        idx = np.arange(int(math.floor(a_last)), int(math.ceil(b_first)) + 1) % n
        return bool(red[idx].all())

    gs = sorted(groups)
    out = [gs[0]]
    for g in gs[1:]:
        if joined(out[-1][1], g[0]):
            out[-1] = (out[-1][0], max(out[-1][1], g[1]))
        else:
            out.append(g)
    if len(out) > 1 and joined(out[-1][1], out[0][0] + n):  # across azimuth 0
        out[0] = (out[-1][0], out[0][1] + n)
        out.pop()
    return out


def _refine(pano_mask: U8, first: float, last: float, cfg: DetectorConfig
            ) -> tuple[float, float, int, float]:
    """(centroid column, width in columns, red rows, mean radius of the red pixels in px)."""
    n = pano_mask.shape[1]
    j0, j1 = int(math.floor(first)) - cfg.merge_cols, int(math.ceil(last)) + cfg.merge_cols
    idx = np.arange(j0, j1 + 1)
    band = pano_mask[:, idx % n] > 0
    counts = band.sum(axis=0).astype(np.float64)
    tot = float(counts.sum())
    centre = float((counts * idx).sum() / tot)
    width = float((counts >= 0.5 * counts.max()).sum())
    rows_hit = np.nonzero(band.any(axis=1))[0]
    m = cfg.model
    r = m.r_out_px - (rows_hit + 0.5) / cfg.pano.rows * (m.r_out_px - m.r_in_px)
    return centre, width, int(counts.max()), float(r.mean())


def estimate_var(width_rad: float, rows: int, r_mean_px: float, cfg: DetectorConfig) -> float:
    """The detection's own variance: the floor, the image centre's uncertainty seen at the
    landmark's radius r (centre_jitter_px / r rad), the quantisation of the omni image there
    (one pixel = 1/r rad, averaged over its rows) and a width term (a band wider than a
    landmark's image means blur or a partial occlusion that may move the centroid by a fraction
    of it: (width / 8)^2)."""
    r = max(r_mean_px, 1.0)
    q = (1.0 / r) ** 2 / 12.0 / max(rows, 1) * 4.0
    c = (cfg.centre_jitter_px / r) ** 2
    return cfg.var_safety * (cfg.var_floor_rad2 + c + q + (width_rad / 8.0) ** 2)


def detect(img_bgr: U8, cfg: DetectorConfig | None = None) -> Detection:
    """One image -> the landmark's bearing (camera frame) and its variance, or a refusal."""
    c = cfg or DetectorConfig()
    if img_bgr.ndim != 3 or img_bgr.shape[2] != 3:
        raise ValueError("expected a BGR image (H, W, 3)")
    pano_mask = unwrap(red_mask(img_bgr, c), c)
    groups = _merge_connected(_clusters(_hough_cols(pano_mask, c), c.pano.cols, c.merge_cols),
                              pano_mask)
    rpc = c.pano.rad_per_col
    if not groups:
        return Detection(Status.NO_LANDMARK)
    bearings = []
    refined = []
    for first, last in groups:
        ctr, w, rows, r_mean = _refine(pano_mask, first, last, c)
        refined.append((ctr, w, rows, r_mean))
        bearings.append(float(np.mod(ctr * rpc, 2 * math.pi)))
    if len(groups) > 1:
        return Detection(Status.AMBIGUOUS, candidates=len(groups),
                         candidate_bearings_rad=tuple(bearings))
    ctr, w, rows, r_mean = refined[0]
    width_rad = w * rpc
    if c.var_mode == "paper":
        var = PAPER_VAR_RAD2
    else:
        var = estimate_var(width_rad, rows, r_mean, c)
    return Detection(Status.OK, bearings[0], var, width_rad, rows, 1, (bearings[0],))
