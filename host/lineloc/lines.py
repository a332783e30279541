"""Line extraction through the C core (firmware/core/src/lines.c), via host/csrc/lloc_host_lines.c.

Nothing is computed here: `LineExtractor.extract` hands one scan to the C extractor and returns
its segments as a NumPy array with the columns of `SEG_FIELDS` (robot frame, metres, radians),
and each segment's range-offset Jacobian (`DBIAS_FIELDS`, kept apart: `SEG_FIELDS` is also the
localizer's segment row). With a `twist` (sensor velocity in the sensor frame) the C extractor
de-skews the scan per beam timing (lines.h); `beam_offsets_s` exposes that timing model.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from lineloc.core import Core, CoreError, CoreLibraryError, load_core

SEG_FIELDS = (
    "x1",
    "y1",
    "x2",
    "y2",
    "psi",
    "rho",
    "cov_psi_psi",
    "cov_psi_rho",
    "cov_rho_rho",
    "n_points",
    "first_beam",
    "last_beam",
    "threshold",
)
DBIAS_FIELDS = ("dpsi_db", "drho_db")  # rad/m, m/m: d(psi, rho) / d(common range offset)
STATS_FIELDS = (
    "n_points",
    "n_invalid",
    "n_too_near",
    "n_too_far",
    "n_groups",
    "n_groups_rejected",
    "n_short",
    "n_merged",
    "n_full",
)
ALGO_LSQ = 0
ALGO_SPLIT_MERGE = 1
FIT_TLS = 0
FIT_SLOPE = 1

STATUS_OK = 0
STATUS_FULL = -4
STATUS_DEGENERATE = -13

_D = ctypes.c_double
_PD = ctypes.POINTER(ctypes.c_double)
_I32 = ctypes.c_int32


_BOUND: set[int] = set()  # libraries whose lloc_host_lines_* signatures are set


def _bind(core: Core) -> ctypes.CDLL:
    lib = core.lib
    if id(lib) in _BOUND:
        return lib
    sig = {
        "lloc_host_lines_size": (ctypes.c_size_t, []),
        "lloc_host_lines_seg_width": (ctypes.c_int, []),
        "lloc_host_lines_stats_count": (ctypes.c_int, []),
        "lloc_host_lines_max_beams": (ctypes.c_int, []),
        "lloc_host_lines_defaults": (None, [ctypes.c_void_p]),
        "lloc_host_lines_param_count": (ctypes.c_int, []),
        "lloc_host_lines_param_name": (ctypes.c_char_p, [ctypes.c_int]),
        "lloc_host_lines_param_set": (_I32, [ctypes.c_void_p, ctypes.c_char_p, _D]),
        "lloc_host_lines_param_get": (_I32, [ctypes.c_void_p, ctypes.c_char_p, _PD]),
        "lloc_host_lines_validate": (_I32, [ctypes.c_void_p, ctypes.POINTER(ctypes.c_char_p)]),
        "lloc_host_lines_beam_offsets": (_D, [ctypes.c_void_p, ctypes.c_int, _PD]),
        "lloc_host_lines_extract_moving": (
            _I32,
            [
                ctypes.c_void_p,
                ctypes.c_int,
                _D,
                _D,
                _PD,
                ctypes.POINTER(ctypes.c_uint8),
                _PD,
                _PD,
                _PD,
                ctypes.c_int,
                ctypes.POINTER(ctypes.c_int),
                ctypes.POINTER(ctypes.c_uint32),
            ],
        ),
        "lloc_host_lines_extract": (
            _I32,
            [
                ctypes.c_void_p,
                ctypes.c_int,
                _D,
                _D,
                _PD,
                ctypes.POINTER(ctypes.c_uint8),
                _PD,
                ctypes.c_int,
                ctypes.POINTER(ctypes.c_int),
                ctypes.POINTER(ctypes.c_uint32),
            ],
        ),
    }
    for name, (res, args) in sig.items():
        try:
            fn = getattr(lib, name)
        except AttributeError as exc:
            raise CoreLibraryError(f"{core.path} lacks {name}: rebuild with `make lib`") from exc
        fn.restype = res
        fn.argtypes = args
    _BOUND.add(id(lib))
    return lib


@dataclass(frozen=True)
class Extraction:
    """The result of one scan: status, segments (n x len(SEG_FIELDS)), counters, and the
    range-offset Jacobian of each segment (n x len(DBIAS_FIELDS))."""

    status: int
    segments: np.ndarray
    stats: dict[str, int]
    dbias: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.segments[:, SEG_FIELDS.index(name)]


class LineExtractor:
    """One C extractor instance, configured by parameter names ("lines.n1" or n1=...)."""

    def __init__(self, core: Core | None = None, double: bool = False, **params: float) -> None:
        self.core = core if core is not None else load_core(double=double)
        self.lib = _bind(self.core)
        self._buf = ctypes.create_string_buffer(int(self.lib.lloc_host_lines_size()))
        self.lib.lloc_host_lines_defaults(self._buf)
        self.width = int(self.lib.lloc_host_lines_seg_width())
        self.max_beams = int(self.lib.lloc_host_lines_max_beams())
        for name, value in params.items():
            self.set_param(name, value)
        self.validate()

    def param_names(self) -> list[str]:
        n = self.lib.lloc_host_lines_param_count()
        return [self.lib.lloc_host_lines_param_name(i).decode() for i in range(n)]

    def set_param(self, name: str, value: float) -> None:
        full = name if name.startswith("lines.") else f"lines.{name}"
        st = self.lib.lloc_host_lines_param_set(self._buf, full.encode(), float(value))
        if st != STATUS_OK:
            raise CoreError(st, f"parameter {full}: {self.core.status_str(st)}")

    def config(self) -> dict[str, float]:
        v = ctypes.c_double()
        out = {}
        for name in self.param_names():
            self.lib.lloc_host_lines_param_get(self._buf, name.encode(), ctypes.byref(v))
            out[name] = v.value
        return out

    def validate(self) -> None:
        bad = ctypes.c_char_p()
        st = self.lib.lloc_host_lines_validate(self._buf, ctypes.byref(bad))
        if st != STATUS_OK:
            field = bad.value.decode() if bad.value else "?"
            raise CoreError(st, f"invalid line configuration: {field} ({self.core.status_str(st)})")

    def beam_offsets_s(self, n_beams: int) -> tuple[np.ndarray, float]:
        """The C timing model (lines.h): each beam's time after beam 0, and the reference time
        (the scan's middle) after beam 0, in seconds, for the configured sweeps."""
        if n_beams < 1 or n_beams > self.max_beams:
            raise ValueError(f"scan of {n_beams} beams (1..{self.max_beams} supported)")
        off = np.zeros(n_beams, dtype=np.float64)
        ptr = off.ctypes.data_as(_PD)
        ref = float(self.lib.lloc_host_lines_beam_offsets(self._buf, n_beams, ptr))
        return off, ref

    def extract(
        self,
        ranges_m: object,
        start_angle_rad: float = -np.pi / 2,
        increment_rad: float = np.pi / 360,
        status: object | None = None,
        cap: int = 256,
        twist: tuple[float, float, float] | None = None,
    ) -> Extraction:
        """Segments of one scan. status: per-beam LLOC_BEAM_* codes (None: all valid). twist:
        the sensor's (vx_m_s, vy_m_s, w_rad_s) in its own frame at the scan time (None: none)."""
        r = np.ascontiguousarray(np.asarray(ranges_m, dtype=np.float64).reshape(-1))
        n = r.size
        if n < 1 or n > self.max_beams:
            raise ValueError(f"scan of {n} beams (1..{self.max_beams} supported)")
        st_ptr = None
        if status is not None:
            s = np.ascontiguousarray(np.asarray(status, dtype=np.uint8).reshape(-1))
            if s.size != n:
                raise ValueError("status must have one entry per beam")
            st_ptr = s.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8))
        tw = None
        if twist is not None:
            tw = np.ascontiguousarray(np.asarray(twist, dtype=np.float64).reshape(-1))
            if tw.size != 3:
                raise ValueError("twist is (vx_m_s, vy_m_s, w_rad_s)")
        out = np.zeros((cap, self.width), dtype=np.float64)
        db = np.zeros((cap, len(DBIAS_FIELDS)), dtype=np.float64)
        n_out = ctypes.c_int()
        stats = (ctypes.c_uint32 * len(STATS_FIELDS))()
        rc = self.lib.lloc_host_lines_extract_moving(
            self._buf,
            n,
            float(start_angle_rad),
            float(increment_rad),
            r.ctypes.data_as(_PD),
            st_ptr,
            tw.ctypes.data_as(_PD) if tw is not None else None,
            out.ctypes.data_as(_PD),
            db.ctypes.data_as(_PD),
            cap,
            ctypes.byref(n_out),
            stats,
        )
        return Extraction(
            int(rc),
            out[: n_out.value].copy(),
            dict(zip(STATS_FIELDS, (int(v) for v in stats), strict=True)),
            db[: n_out.value].copy(),
        )
