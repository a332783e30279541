"""The in-memory run log: what the robot (or the simulator) feeds the localizer, and its output.

One model serves the simulator (which fills it), the MCAP/CSV writers and readers
(`lineloc.logs.mcap_io`, `lineloc.logs.csv_io`), replay and the demo. All times are integer
microseconds on the robot's clock; all arrays are NumPy arrays with one row per sample.

Inputs (exactly what the firmware sees, so a replay computes what the robot computed):
- `ticks`: the encoder counters sampled at each cycle (the cycle times of the localizer).
- `scans`: LMS 2xx scans as the driver decodes them: raw range in mm and the per-beam status
  (`LLOC_BEAM_*` of firmware/core/include/lineloc/types.h). `t_us` is the time the firmware
  assigns to the scan (arrival minus the configured LRF latency); `arrive_us` is when the last
  byte of the telegram arrived, which decides in which cycle it is used.
- `headings`: camera headings as decoded from CAN: `t_us` the camera's capture time,
  `arrive_us` the reception time, value and variance.

Outputs: `truth` (simulator only) and `estimate` (pose + 3x3 covariance per cycle), and a list of
per-cycle diagnostics dicts (segments, pairs, update records; see lineloc.localizer).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

I64 = npt.NDArray[np.int64]
F64 = npt.NDArray[np.float64]


@dataclass
class Ticks:
    t_us: I64  # (N,) cycle times
    left: npt.NDArray[np.uint32]  # (N,) raw counter values (wrap at the configured bit width)
    right: npt.NDArray[np.uint32]


@dataclass
class Scans:
    t_us: I64  # (M,) scan reference time the firmware assigns
    arrive_us: I64  # (M,) when the telegram was complete
    start_angle_rad: float  # beam 0 direction in the sensor frame (LMS 221: -pi/2)
    increment_rad: float  # beam spacing (0.5 deg)
    range_mm: npt.NDArray[np.uint16]  # (M, n_beams)
    status: npt.NDArray[np.uint8]  # (M, n_beams) LLOC_BEAM_* codes

    @property
    def n_beams(self) -> int:
        return int(self.range_mm.shape[1]) if self.range_mm.ndim == 2 else 0


@dataclass
class Headings:
    t_us: I64  # (K,) capture time
    arrive_us: I64  # (K,) reception time
    rad: F64  # (K,) heading in the world frame, CCW positive
    var_rad2: F64  # (K,)


@dataclass
class Poses:
    t_us: I64  # (N,)
    x_m: F64
    y_m: F64
    theta_rad: F64
    cov: F64 | None = None  # (N, 3, 3) or None (truth has none)

    def __len__(self) -> int:
        return int(self.t_us.shape[0])


@dataclass
class RunLog:
    """Everything of one run. `meta` is JSON-serialisable (world, seed, sensor and robot models,
    localizer mode and parameter overrides, version)."""

    meta: dict[str, Any]
    ticks: Ticks
    scans: Scans
    headings: Headings
    truth: Poses | None = None
    estimate: Poses | None = None
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    # (L, 4) world x1 y1 x2 y2: the map the robot is given (the simulator's: a survey of the walls,
    # each off by its survey error, meta["map_survey"]; the true walls: meta["world"])
    map_segments: F64 | None = None
