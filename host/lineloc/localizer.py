"""The localizer cycle (predict, extract, match, update) through the C core, via
host/csrc/lloc_host_loc.c: the same code the robot runs (firmware/core/src/localizer.c).

Nothing is computed here. `Localizer.step` hands one cycle's inputs (encoder counters, the newest
scan, the newest camera heading) to `lloc_loc_step` and returns its diagnostics record as a
`Step`. Arrays cross the boundary as NumPy buffers (no Python lists), so a step costs a few tens
of microseconds of Python on top of the C cycle. See docs/localizer.md.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lineloc.core import Core, CoreError, CoreLibraryError, load_core
from lineloc.lines import SEG_FIELDS
from lineloc.lines import STATS_FIELDS as LINES_STATS_FIELDS
from lineloc.match import SEG_N as MAP_SEG_N

if TYPE_CHECKING:
    from lineloc.mapfile import MapIndex
from lineloc.match import STATS_FIELDS as MATCH_STATS_FIELDS

MODE_ODOM, MODE_LRF, MODE_LRF_CAMERA = 0, 1, 2
MAP_FIRST_SCAN, MAP_GIVEN = 0, 1

# lloc_loc_diag_t.flags (localizer.h, LLOC_LOC_F_*)
FLAG_PRIMED = 1 << 0
FLAG_SCAN_USED = 1 << 1
FLAG_SCAN_STALE = 1 << 2
FLAG_SCAN_LATE = 1 << 3
FLAG_MAP_BUILT_NOW = 1 << 4
FLAG_HEADING_USED = 1 << 5
FLAG_HEADING_STALE = 1 << 6
FLAG_ODOM_REJECTED = 1 << 7
FLAG_SCAN_BAD = 1 << 8
FLAG_SCAN_REPEATED = 1 << 9
FLAG_HEADING_BAD = 1 << 10
FLAG_HEADING_REJECTED = 1 << 11
FLAG_HEADING_REPEATED = 1 << 12
FLAG_NO_MAP = 1 << 13
FLAG_SPLIT = 1 << 14
FLAG_TIME_BACKWARDS = 1 << 15
FLAG_MAP_FULL = 1 << 16
FLAG_LOST = 1 << 17
FLAG_RELOC_FOUND = 1 << 18
FLAG_POSE_SET = 1 << 19
FLAG_ODOM_LOST = 1 << 20
FLAG_NAMES = {
    v: k[5:].lower()
    for k, v in dict(globals()).items()
    if k.startswith("FLAG_") and k != "FLAG_NAMES"
}

# The pair row of the host match shim (lloc_host_match.c), without its two spare columns.
PAIR_FIELDS = (
    "local_idx",
    "map_idx",
    "o_ab_m",
    "o_cd_m",
    "d_psi_rad",
    "d_rho_m",
    "mahal2",
    "cost",
    "exp_psi",
    "exp_rho",
    "exp_cov_aa",
    "exp_cov_ab",
    "exp_cov_bb",
    "g1x",
    "g1y",
    "g2x",
    "g2y",
)
UPDATE_FIELDS = (
    "kind",  # 1 line, 2 heading (lloc_ekf_rec_t.kind)
    "result",  # 0 fused, else the LLOC_ERR_* status
    "innov0",
    "innov1",
    "S_aa",
    "S_ab",
    "S_bb",
    "nis",
    "test_ratio",
    "local_idx",  # into Step.segments; 0xFFFF for the heading
    "map_idx",  # into map_segments(); 0xFFFF for the heading
)
COUNTER_FIELDS = (
    "cycles",
    "time_backwards",
    "odom_rejected",
    "predict_failed",
    "scans_used",
    "scans_stale",
    "scans_late",
    "scans_bad",
    "scans_repeated",
    "scans_no_map",
    "lines_fused",
    "lines_rejected",
    "headings_used",
    "headings_stale",
    "heading_nonfinite",
    "headings_rejected",
    "headings_repeated",
    "map_lines",
    "lost",
    "degraded",
    "reloc_found",
    "reloc_refused",
    "poses_set",
    "view_clipped",
    "scans_off_grid",
)
IDX_NONE = 0xFFFF

# lloc_loc_diag_t.integ (lloc_loc_integ_t), one row of the host shim: the integrity monitor's
# state and the global localization's (integrity.h, reloc.h)
INTEG_FIELDS = (
    "state",  # INTEG_STATES
    "reasons",  # INTEG_REASONS bits
    "reloc_status",  # RELOC_STATUS
    "reloc_reason",  # RELOC_REASONS, when REFUSED
    "n_hyp",  # hypotheses alive
    "bad_ms",  # the run of bad scans so far
    "explained_share",  # of the last scan with walls in view (-1: none yet)
    "nis_mean",  # windowed mean line NIS
    "best_score",
    "second_score",
    "best_x",  # best_pose (valid when n_hyp > 0)
    "best_y",
    "best_theta",
    "reloc_ops",  # work units the search spent this cycle
)
INTEG_INT_FIELDS = frozenset(
    ("state", "reasons", "reloc_status", "reloc_reason", "n_hyp", "bad_ms", "reloc_ops")
)
# LLOC_INTEG_* (state), LLOC_INTEG_R_* (reason bits), LLOC_RELOC_* (status), LLOC_RELOC_WHY_*
INTEG_TRACKING, INTEG_DEGRADED, INTEG_LOST = 0, 1, 2
INTEG_STATES = ("TRACKING", "DEGRADED", "LOST")
INTEG_REASONS = {
    1 << 0: "unexplained",
    1 << 1: "nis",
    1 << 2: "heading",
    1 << 3: "cov",
    1 << 4: "command",
    1 << 5: "start",
    1 << 6: "recovered",
    1 << 7: "blind",
}
RELOC_IDLE, RELOC_SEARCHING, RELOC_VERIFYING, RELOC_FOUND, RELOC_AMBIGUOUS, RELOC_REFUSED = range(6)
RELOC_STATUS = ("IDLE", "SEARCHING", "VERIFYING", "FOUND", "AMBIGUOUS", "REFUSED")
RELOC_REASONS = ("none", "map_parallel", "no_map")


def integ_state_name(state: int) -> str:
    """"TRACKING", "DEGRADED", "LOST" or "?"."""
    return INTEG_STATES[state] if 0 <= state < len(INTEG_STATES) else "?"


def integ_reason_names(reasons: int) -> list[str]:
    return [name for bit, name in INTEG_REASONS.items() if reasons & bit]


def reloc_status_name(status: int) -> str:
    return RELOC_STATUS[status] if 0 <= status < len(RELOC_STATUS) else "?"


def integ_row(integ: Mapping[str, Any]) -> list[float]:
    """A Step.integ dict as one row of numbers in INTEG_FIELDS order (0 for what it lacks)."""
    bp = integ.get("best_pose") or (0.0, 0.0, 0.0)
    vals = {**integ, "best_x": bp[0], "best_y": bp[1], "best_theta": bp[2]}
    return [float(vals.get(f, 0.0)) for f in INTEG_FIELDS]

_D = ctypes.c_double
_PD = ctypes.POINTER(ctypes.c_double)
_I32 = ctypes.c_int32
_U32 = ctypes.c_uint32
_U64 = ctypes.c_uint64
_VP = ctypes.c_void_p
_INT = ctypes.c_int
_HDR_N = 20


@dataclass(frozen=True)
class ScanIn:
    """One scan: its time, ranges (uint16 mm) and per-beam status (uint8 LLOC_BEAM_*)."""

    t_us: int
    range_mm: np.ndarray
    status: np.ndarray
    start_angle_rad: float
    increment_rad: float


@dataclass(frozen=True)
class HeadingIn:
    """One camera heading: its time, value (world frame, CCW) and variance (0: the configured)."""

    t_us: int
    rad: float
    var_rad2: float


@dataclass
class Step:
    """The diagnostics record of one cycle (lloc_loc_diag_t)."""

    status: int
    t_us: int
    pose: np.ndarray  # (3,) x y theta
    P: np.ndarray  # (3, 3)
    flags: int
    segments: np.ndarray  # (n, len(SEG_FIELDS)) robot frame
    pairs: np.ndarray  # (n, len(PAIR_FIELDS))
    updates: np.ndarray  # (n, len(UPDATE_FIELDS))
    lines_stats: dict[str, int]
    match_stats: dict[str, int]
    scan_frac: float = 1.0  # f of the latency split (1: not split)
    segments_dropped: int = 0
    # the integrity monitor and the search (INTEG_FIELDS; best_pose as [x, y, theta])
    integ: dict[str, Any] = field(default_factory=dict)

    def flag_names(self) -> list[str]:
        return [name for bit, name in FLAG_NAMES.items() if self.flags & bit]

    @property
    def state(self) -> int:
        """The integrity state (INTEG_TRACKING / _DEGRADED / _LOST)."""
        return int(self.integ.get("state", INTEG_TRACKING))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable (lists and plain numbers), for logs."""
        return {
            "status": self.status,
            "t_us": self.t_us,
            "pose": self.pose.tolist(),
            "P": self.P.tolist(),
            "flags": self.flags,
            "segments": self.segments.tolist(),
            "pairs": self.pairs.tolist(),
            "updates": self.updates.tolist(),
            "lines_stats": dict(self.lines_stats),
            "match_stats": dict(self.match_stats),
            "scan_frac": self.scan_frac,
            "segments_dropped": self.segments_dropped,
            "integ": dict(self.integ),
        }


_BOUND: set[int] = set()


def _bind(core: Core) -> ctypes.CDLL:
    lib = core.lib
    if id(lib) in _BOUND:
        return lib
    sig: dict[str, tuple[Any, list[Any]]] = {
        "lloc_host_loc_size": (ctypes.c_size_t, []),
        "lloc_host_loc_layout": (_INT, [_INT]),
        "lloc_host_loc_defaults": (None, [_VP]),
        "lloc_host_loc_init": (_I32, [_VP, _PD, ctypes.POINTER(ctypes.c_char_p)]),
        "lloc_host_loc_set_map": (
            _I32,
            [_VP, _PD, _INT, _VP, ctypes.c_size_t, _PD, _VP, _VP, ctypes.c_size_t,
             ctypes.POINTER(_INT)],
        ),
        "lloc_host_loc_map": (_INT, [_VP, _PD, _INT]),
        "lloc_host_loc_counters": (None, [_VP, ctypes.POINTER(_U32)]),
        "lloc_host_loc_set_pose": (_I32, [_VP, _D, _D, _D, _D, _D]),
        "lloc_host_loc_relocalize": (_I32, [_VP]),
        "lloc_host_loc_use_fixed": (_I32, [_VP, _INT]),
        "lloc_host_loc_fx_saturations": (_U32, [_VP]),
        "lloc_host_loc_step": (
            _I32,
            [_VP, _U64, _U32, _U32, _INT, _U64, _D, _D, _VP, _VP, _INT, _U64, _D, _D, _VP],
        ),
    }
    for name, (res, args) in sig.items():
        try:
            fn = getattr(lib, name)
        except AttributeError as exc:
            raise CoreLibraryError(f"{core.path} lacks {name}: rebuild with `make lib`") from exc
        fn.restype = res
        fn.argtypes = args
    layout = [lib.lloc_host_loc_layout(i) for i in range(6)]
    want = [
        len(SEG_FIELDS),
        len(PAIR_FIELDS),
        len(UPDATE_FIELDS),
        len(LINES_STATS_FIELDS),
        len(MATCH_STATS_FIELDS),
        len(COUNTER_FIELDS),
    ]
    layout.append(lib.lloc_host_loc_layout(16))
    want.append(len(INTEG_FIELDS))
    if layout != want or lib.lloc_host_loc_layout(9) != MAP_SEG_N:
        raise CoreLibraryError(f"{core.path}: localizer row layout {layout} differs from {want}")
    _BOUND.add(id(lib))
    return lib


class Localizer:
    """One C localizer (lloc_localizer_t) inside the core library, configured by parameter names."""

    def __init__(
        self,
        core: Core | None = None,
        *,
        pose0: object = (0.0, 0.0, 0.0),
        params: Mapping[str, float] | None = None,
        map_segments: np.ndarray | None = None,
        map_index: MapIndex | None = None,
        fixed: bool = False,
    ) -> None:
        """`fixed`: run every step through the fixed-point core (localizer_fx.h, issue 16) on the
        inputs converted as the fixed firmware converts them (docs/app.md, "Replaying a fixed
        capture"); its results come back in the same units and rows. It has no map index and
        no global localization."""
        self.core = core if core is not None else load_core()
        self.fixed = bool(fixed)
        lib = _bind(self.core)
        self._lib = lib
        self._buf = ctypes.create_string_buffer(int(lib.lloc_host_loc_size()))
        self._h = ctypes.cast(self._buf, _VP).value
        lib.lloc_host_loc_defaults(self._h)
        lib.lloc_host_loc_use_fixed(self._h, 1 if self.fixed else 0)
        names = set(self.core.param_names())
        for name, value in (params or {}).items():
            if name not in names:
                raise CoreError(-12, f"unknown parameter {name!r}")
            self._set(name, value)
        if map_segments is not None:
            self._set("loc.map_source", MAP_GIVEN)
        p0 = np.ascontiguousarray(np.asarray(pose0, dtype=np.float64).reshape(-1))
        if p0.size != 3:
            raise ValueError(f"pose0 must have 3 values, got {p0.size}")
        bad = ctypes.c_char_p()
        st = lib.lloc_host_loc_init(self._h, p0.ctypes.data_as(_PD), ctypes.byref(bad))
        if st != 0:
            field = bad.value.decode() if bad.value else "pose0"
            raise CoreError(st, f"invalid configuration: {field} ({self.core.status_str(st)})")
        self._seg_n = lib.lloc_host_loc_layout(0)
        self._pair_n = lib.lloc_host_loc_layout(1)
        self._upd_n = lib.lloc_host_loc_layout(2)
        self._max_seg = lib.lloc_host_loc_layout(6)
        self._max_pair = lib.lloc_host_loc_layout(7)
        self._max_map = lib.lloc_host_loc_layout(10)
        self.max_beams = int(lib.lloc_host_loc_layout(13))
        self._out = np.zeros(int(lib.lloc_host_loc_layout(12)), dtype=np.float64)
        self._out_p = self._out.ctypes.data
        n_ls, n_ms, n_c = len(LINES_STATS_FIELDS), len(MATCH_STATS_FIELDS), len(COUNTER_FIELDS)
        self._o_ls = _HDR_N
        self._o_ms = self._o_ls + n_ls
        self._o_cnt = self._o_ms + n_ms
        self._o_integ = self._o_cnt + n_c
        self._o_seg = self._o_integ + len(INTEG_FIELDS)
        self._o_pair = self._o_seg + self._max_seg * self._seg_n
        self._o_upd = self._o_pair + self._max_pair * self._pair_n
        if map_segments is not None:
            self.set_map(map_segments, map_index)

    def _set(self, name: str, value: float) -> None:
        st = self._lib.lloc_host_param_set(self._h, name.encode(), float(value))
        if st != 0:
            raise CoreError(st, f"parameter {name} = {value!r}: {self.core.status_str(st)}")

    def param(self, name: str) -> float:
        v = ctypes.c_double()
        st = self._lib.lloc_host_param_get(self._h, name.encode(), ctypes.byref(v))
        if st != 0:
            raise CoreError(st, f"unknown parameter {name!r}")
        return v.value

    def set_map(self, map_segments: np.ndarray, index: MapIndex | None = None) -> None:
        """Replace the map: world rows x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb, with its
        spatial index (lineloc.mapfile.MapIndex; None: every line is visited each cycle). The
        lines are attached as the firmware attaches a stored map (map.h, lloc_map_attach); the
        buffers stay with this object."""
        m = np.ascontiguousarray(np.asarray(map_segments, dtype=np.float64))
        if m.size == 0:
            m = m.reshape(0, MAP_SEG_N)
        if m.ndim != 2 or m.shape[1] != MAP_SEG_N:
            raise ValueError(f"map rows must have {MAP_SEG_N} columns, got shape {m.shape}")
        lib = self._lib
        if len(m) > self._max_map:
            raise CoreError(
                -5, f"map segments: {len(m)} lines, this core holds at most {self._max_map}")
        seg_bytes = max(1, len(m)) * int(lib.lloc_host_loc_layout(17))
        seg_buf = ctypes.create_string_buffer(seg_bytes)
        grid5 = start = ids = None
        if index is not None:
            grid5 = np.array([index.x0_m, index.y0_m, index.cell_m, index.nx, index.ny],
                             dtype=np.float64)
            start = np.ascontiguousarray(index.start, dtype=np.uint32)
            # one spare entry: an index with no ids still has an address to give
            ids = np.append(np.asarray(index.ids, dtype=np.uint16), np.uint16(0))
        bad = _INT(-1)
        st = lib.lloc_host_loc_set_map(
            self._h,
            m.ctypes.data_as(_PD),
            len(m),
            ctypes.cast(seg_buf, _VP),
            seg_bytes,
            grid5.ctypes.data_as(_PD) if grid5 is not None else None,
            start.ctypes.data if start is not None else None,
            ids.ctypes.data if ids is not None else None,
            int(index.ids.size) if index is not None else 0,
            ctypes.byref(bad),
        )
        if st != 0:
            where = (f"row {bad.value}" if bad.value >= 0
                     else ("index" if index is not None else "map"))
            raise CoreError(st, f"map segments: {where}: {self.core.status_str(st)}")
        self._map_keep = (seg_buf, grid5, start, ids)  # the core points into these

    def step(
        self,
        t_us: int,
        left: int,
        right: int,
        scan: ScanIn | None = None,
        heading: HeadingIn | None = None,
    ) -> Step:
        """One cycle at t_us (when the counters were sampled). A refused step (time going
        backwards) comes back with status < 0 and the unchanged estimate."""
        lib = self._lib
        if scan is not None:
            r = scan.range_mm
            s = scan.status
            if r.dtype != np.uint16 or not r.flags.c_contiguous:
                r = np.ascontiguousarray(r, dtype=np.uint16)
            if s.dtype != np.uint8 or not s.flags.c_contiguous:
                s = np.ascontiguousarray(s, dtype=np.uint8)
            if r.shape != s.shape or r.ndim != 1:
                raise ValueError(f"range_mm {r.shape} and status {s.shape} must be equal 1-D")
            n_beams = r.shape[0]
            st = lib.lloc_host_loc_step(
                self._h,
                t_us & 0xFFFFFFFFFFFFFFFF,
                left & 0xFFFFFFFF,
                right & 0xFFFFFFFF,
                n_beams,
                scan.t_us & 0xFFFFFFFFFFFFFFFF,
                scan.start_angle_rad,
                scan.increment_rad,
                r.ctypes.data,
                s.ctypes.data,
                heading is not None,
                heading.t_us if heading is not None else 0,
                heading.rad if heading is not None else 0.0,
                heading.var_rad2 if heading is not None else 0.0,
                self._out_p,
            )
        else:
            st = lib.lloc_host_loc_step(
                self._h,
                t_us & 0xFFFFFFFFFFFFFFFF,
                left & 0xFFFFFFFF,
                right & 0xFFFFFFFF,
                -1,
                0,
                0.0,
                0.0,
                None,
                None,
                heading is not None,
                heading.t_us if heading is not None else 0,
                heading.rad if heading is not None else 0.0,
                heading.var_rad2 if heading is not None else 0.0,
                self._out_p,
            )
        o = self._out
        hdr = o[:_HDR_N].tolist()
        n_seg, dropped, n_pair, n_upd = int(hdr[3]), int(hdr[4]), int(hdr[5]), int(hdr[6])
        ls = o[self._o_ls : self._o_ms].tolist()
        ms = o[self._o_ms : self._o_cnt].tolist()
        ig = o[self._o_integ : self._o_seg].tolist()
        integ: dict[str, Any] = {
            k: int(v) if k in INTEG_INT_FIELDS else v
            for k, v in zip(INTEG_FIELDS, ig, strict=True)
            if k not in ("best_x", "best_y", "best_theta")
        }
        integ["best_pose"] = ig[10:13]
        return Step(
            status=int(st),
            t_us=int(hdr[1]),
            pose=o[8:11].copy(),
            P=o[11:20].reshape(3, 3).copy(),
            flags=int(hdr[2]),
            # copies: the next step overwrites the shared output buffer
            segments=o[self._o_seg : self._o_seg + n_seg * self._seg_n]
            .reshape(n_seg, self._seg_n)
            .copy(),
            pairs=o[self._o_pair : self._o_pair + n_pair * self._pair_n]
            .reshape(n_pair, self._pair_n)
            .copy(),
            updates=o[self._o_upd : self._o_upd + n_upd * self._upd_n]
            .reshape(n_upd, self._upd_n)
            .copy(),
            lines_stats={k: int(v) for k, v in zip(LINES_STATS_FIELDS, ls, strict=True)},
            match_stats={k: int(v) for k, v in zip(MATCH_STATS_FIELDS, ms, strict=True)},
            scan_frac=float(hdr[7]),
            segments_dropped=dropped,
            integ=integ,
        )

    def set_pose(
        self,
        x_m: float,
        y_m: float,
        theta_rad: float,
        sigma_xy_m: float = 0.1,
        sigma_theta_rad: float = 0.05,
    ) -> None:
        """Set the pose from outside (an operator, the host): lloc_loc_set_pose. It takes effect
        at the next step (flag POSE_SET): the EKF restarts there with this sigma, a search stops,
        and the monitor waits for good scans to confirm it (DEGRADED, reason RECOVERED). Raises
        CoreError for a non-finite pose, a sigma <= 0 (or above 1000 m / pi) or a position out of
        the firmware's range."""
        st = self._lib.lloc_host_loc_set_pose(
            self._h, float(x_m), float(y_m), float(theta_rad), float(sigma_xy_m),
            float(sigma_theta_rad),
        )
        if st != 0:
            raise CoreError(
                st,
                f"set_pose({x_m!r}, {y_m!r}, {theta_rad!r}, sigma_xy_m={sigma_xy_m!r}, "
                f"sigma_theta_rad={sigma_theta_rad!r}) refused: {self.core.status_str(st)}",
            )

    def fx_saturations(self) -> int:
        """Saturations of the fixed-point core since init (0 in normal operation; 0 for float)."""
        return int(self._lib.lloc_host_loc_fx_saturations(self._h))

    def relocalize(self) -> None:
        """Ask for a global localization now (lloc_loc_relocalize): the state becomes LOST
        (reason COMMAND) and the search starts at the next step. Raises CoreError when the map is
        empty or this build has no search (LLOC_ERR_STATE), or the map cannot fix a pose (fewer
        than two non-parallel lines, LLOC_ERR_DEGENERATE; the state stays as it was)."""
        st = self._lib.lloc_host_loc_relocalize(self._h)
        if st != 0:
            why = {
                "ERR_STATE": "the map is empty (or this build has no global localization)",
                "ERR_DEGENERATE": "the map cannot fix a pose (fewer than two non-parallel "
                "lines)",
            }
            name = self.core.status_str(st)
            raise CoreError(st, f"relocalize refused: {why.get(name, name)}")

    def map_segments(self) -> np.ndarray:
        """The current map, world rows x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb."""
        out = np.zeros((self._max_map, MAP_SEG_N), dtype=np.float64)
        n = self._lib.lloc_host_loc_map(self._h, out.ctypes.data_as(_PD), self._max_map)
        return out[:n].copy()

    def counters(self) -> dict[str, int]:
        out = (_U32 * len(COUNTER_FIELDS))()
        self._lib.lloc_host_loc_counters(self._h, out)
        return dict(zip(COUNTER_FIELDS, (int(v) for v in out), strict=True))
