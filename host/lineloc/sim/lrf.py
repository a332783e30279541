"""SICK LMS 221 model: geometry, timing of the interlaced sweeps and telegram, range errors.

Figures and their sources are in docs/sim.md. Range errors for the LMS 211/221/291 in mm mode:
systematic +-35 mm, statistical 10 mm (1 sigma), from SICK "LMS 200/211/221/291 Laser Measurement
Systems - Technical Description" (8 008 970); not re-checked against a copy in this workspace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lineloc.sim.worlds import World, raycast_parts

F64 = npt.NDArray[np.float64]

# LLOC_BEAM_* of firmware/core/include/lineloc/types.h
BEAM_OK, BEAM_NO_RETURN, BEAM_DAZZLE = 0, 1, 2

N_BEAMS = 361
START_ANGLE_RAD = -np.pi / 2
INCREMENT_RAD = np.pi / 360
MAX_VALID_MM = 8182  # 13-bit field; 8183 (0x1FF7) and above are codes ("> maximum" etc.)
SWEEP_S = 1.0 / 75.0  # one mirror revolution
SCAN_PERIOD_S = 2.0 * SWEEP_S  # 0.5 deg = two interlaced 1 deg sweeps
TELEGRAM_BYTES = 732  # B0 with 361 values: STX ADR LEN(2) CMD CNT(2) 722 STATUS CRC(2)
BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop


def telegram_s(baud: int) -> float:
    return TELEGRAM_BYTES * BITS_PER_BYTE / float(baud)


def beam_angles() -> F64:
    return np.asarray(START_ANGLE_RAD + INCREMENT_RAD * np.arange(N_BEAMS), dtype=np.float64)


def beam_offsets_s() -> F64:
    """Time of each beam after the start of the scan's first sweep. Even beams (0, 1, ... 180 deg
    of the field) come from the first sweep, odd beams (0.5, 1.5, ...) from the second; inside a
    sweep the mirror passes the field from the right (beam 0) at 360 deg per SWEEP_S."""
    i = np.arange(N_BEAMS)
    field_deg = 0.5 * i
    return (i % 2) * SWEEP_S + field_deg / 360.0 * SWEEP_S


def mid_offset_s() -> float:
    """The scan's true middle: halfway between its first and its last beam."""
    off = beam_offsets_s()
    return 0.5 * float(off.min() + off.max())


@dataclass(frozen=True)
class Systematic:
    """The per-device systematic error, fixed for a run: offset + a smooth range-dependent and a
    smooth angle-dependent part; |offset| + |range_amp| + |angle_amp| <= the data sheet bound."""

    offset_m: float
    range_amp_m: float
    range_period_m: float
    range_phase_rad: float
    angle_amp_m: float
    angle_phase_rad: float

    def error_m(self, range_m: npt.ArrayLike, angle_rad: npt.ArrayLike) -> F64:
        r = np.asarray(range_m, float)
        a = np.asarray(angle_rad, float)
        return np.asarray(
            self.offset_m
            + self.range_amp_m * np.sin(2 * np.pi * r / self.range_period_m + self.range_phase_rad)
            + self.angle_amp_m * np.sin(2.0 * a + self.angle_phase_rad), dtype=np.float64)

    @staticmethod
    def draw(rng: np.random.Generator, bound_m: float) -> Systematic:
        share = rng.uniform(0.1, 1.0, size=3)
        share = share / share.sum() * rng.uniform(0.5, 1.0)  # total between 50 % and 100 %
        sign = rng.choice([-1.0, 1.0])
        return Systematic(
            offset_m=float(sign * share[0] * bound_m),
            range_amp_m=float(share[1] * bound_m),
            range_period_m=float(rng.uniform(3.0, 6.0)),
            range_phase_rad=float(rng.uniform(0, 2 * np.pi)),
            angle_amp_m=float(share[2] * bound_m),
            angle_phase_rad=float(rng.uniform(0, 2 * np.pi)),
        )

    @staticmethod
    def zero() -> Systematic:
        return Systematic(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def sensor_poses(robot_poses: F64, mount_x_m: float, mount_y_m: float,
                 mount_yaw_rad: float) -> F64:
    """Robot poses (..., 3) -> LRF poses in the world frame."""
    x, y, th = robot_poses[..., 0], robot_poses[..., 1], robot_poses[..., 2]
    c, s = np.cos(th), np.sin(th)
    return np.stack([x + c * mount_x_m - s * mount_y_m, y + s * mount_x_m + c * mount_y_m,
                     th + mount_yaw_rad], axis=-1)


@dataclass
class ScanResult:
    range_mm: npt.NDArray[np.uint16]
    status: npt.NDArray[np.uint8]
    true_m: F64  # exact centre-ray range at each beam's own pose (inf: no wall at all)
    mixed: npt.NDArray[np.bool_]  # the footprint straddled a depth edge
    person: npt.NDArray[np.bool_]  # the centre ray ends on a person, not on a wall


def _cast(world: World, poses: F64, ang: F64,
          circles: F64 | None) -> tuple[F64, npt.NDArray[np.bool_]]:
    """Range to the nearest wall or person along each ray, and whether it is a person."""
    r, rc = raycast_parts(world, poses, ang, circles)
    return np.minimum(r, rc), rc < r


def measure(world: World, poses: F64, sys_err: Systematic, noise_n: F64, drop_u: F64,
            sigma_m: float, p_no_return: float, p_dazzle: float, mixed_on: bool,
            footprint_rad: float, n_sub: int, edge_m: float, max_mm: int,
            circles: F64 | None = None) -> ScanResult:
    """One scan from the sensor poses of its beams (N_BEAMS, 3). noise_n: standard normals,
    drop_u: uniforms in [0, 1), one per beam, from their own streams. circles: the people as
    (x, y, radius) at each beam's time, (N_BEAMS, P, 3), or None."""
    ang = beam_angles()
    if mixed_on and n_sub > 1:
        offs = np.linspace(-0.5 * footprint_rad, 0.5 * footprint_rad, n_sub)
        a_sub = (ang[:, None] + offs[None, :]).ravel()
        p_sub = np.repeat(poses, n_sub, axis=0)
        c_sub = None if circles is None else np.repeat(circles, n_sub, axis=0)
        sub_f, person_f = _cast(world, p_sub, a_sub, c_sub)
        sub = sub_f.reshape(N_BEAMS, n_sub)
        if n_sub % 2:
            centre, person = sub[:, n_sub // 2], person_f.reshape(N_BEAMS, n_sub)[:, n_sub // 2]
        else:
            centre, person = _cast(world, poses, ang, circles)
        fin = np.isfinite(sub)
        # a depth edge is a jump between neighbouring sub-rays (a corner or a wall seen at a
        # grazing angle spreads the ranges too, but continuously, and is not a mixed pixel)
        with np.errstate(invalid="ignore"):
            jump = np.abs(np.diff(sub, axis=1))
        jump = np.where(np.isnan(jump), 0.0, jump)
        any_fin = fin.any(axis=1)
        mixed = any_fin & ((~fin.all(axis=1)) | (jump.max(axis=1) > edge_m))
        wgt = np.where(fin, 1.0 / np.where(fin, sub, 1.0) ** 2, 0.0)  # echo energy ~ 1/r^2
        with np.errstate(invalid="ignore", divide="ignore"):
            blend = (wgt * np.where(fin, sub, 0.0)).sum(axis=1) / wgt.sum(axis=1)
        r = np.where(mixed, blend, centre)
    else:
        centre, person = _cast(world, poses, ang, circles)
        mixed = np.zeros(N_BEAMS, bool)
        r = centre.copy()
    fin = np.isfinite(r)
    meas = np.where(fin, r + sys_err.error_m(np.where(fin, r, 0.0), ang) + sigma_m * noise_n,
                    np.inf)
    mm = np.round(np.where(np.isfinite(meas), np.maximum(meas, 0.0), 0.0) * 1000.0)
    status = np.where(np.isfinite(meas) & (mm < min(max_mm, MAX_VALID_MM + 1)), BEAM_OK,
                      BEAM_NO_RETURN)
    status = np.where(drop_u < p_no_return, BEAM_NO_RETURN, status)
    status = np.where((drop_u >= p_no_return) & (drop_u < p_no_return + p_dazzle), BEAM_DAZZLE,
                      status)
    range_mm = np.where(status == BEAM_OK, mm, 0).astype(np.uint16)  # as the B0 decoder does
    return ScanResult(range_mm, status.astype(np.uint8), centre, mixed, person)
