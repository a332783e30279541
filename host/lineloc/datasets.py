"""Readers for public laser + odometry logs (see ../shared/data/README.md).

`read_clf` reads a CARMEN log (.clf) with old-style FLASER lines:
    FLASER n r1..rn x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp
Ranges are metres; the maximum-range value (81.91 m on the MIT CSAIL SICK) means no return.
Beams: n beams over 180 degrees from -90 degrees (the CARMEN front laser), i.e. increment
pi / (n - 1).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BEAM_OK = 0
BEAM_NO_RETURN = 1
BEAM_ERROR = 5

#: CARMEN/SICK "no return" value; anything at or above it has no echo.
CLF_MAX_RANGE_M = 81.9


class DatasetError(ValueError):
    """A malformed log line (the line number is in the message)."""


@dataclass(frozen=True)
class ClfScan:
    index: int  # scan number in the file, from 0
    t_s: float  # ipc timestamp
    ranges_m: np.ndarray
    status: np.ndarray  # BEAM_* per beam
    odom: tuple[float, float, float]  # x_m, y_m, theta_rad (raw wheel odometry)
    start_angle_rad: float
    increment_rad: float


def _parse_flaser(fields: list[str], lineno: int, index: int) -> ClfScan:
    try:
        n = int(fields[1])
        if n < 2 or len(fields) < 2 + n + 6:
            raise DatasetError(f"line {lineno}: FLASER with {n} beams but {len(fields)} fields")
        r = np.array([float(v) for v in fields[2 : 2 + n]], dtype=np.float64)
        rest = fields[2 + n :]
        odom = (float(rest[3]), float(rest[4]), float(rest[5]))
        t = float(rest[6]) if len(rest) > 6 else math.nan
    except (ValueError, IndexError) as exc:
        raise DatasetError(f"line {lineno}: bad FLASER line ({exc})") from exc
    status = np.full(n, BEAM_OK, dtype=np.uint8)
    status[r >= CLF_MAX_RANGE_M] = BEAM_NO_RETURN
    status[~np.isfinite(r) | (r < 0.0)] = BEAM_ERROR
    return ClfScan(index, t, r, status, odom, -math.pi / 2, math.pi / (n - 1))


def read_clf(path: str | Path) -> Iterator[ClfScan]:
    """Yield the FLASER scans of a CARMEN log in file order (other messages are skipped)."""
    index = 0
    with open(path, encoding="ascii", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.startswith("FLASER"):
                continue
            yield _parse_flaser(line.split(), lineno, index)
            index += 1


def default_data_dir() -> Path:
    """../shared/data as seen from the source tree (override with $LINELOC_DATA_DIR)."""
    import os

    env = os.environ.get("LINELOC_DATA_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "data"
