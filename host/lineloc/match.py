"""Map matching (paper §III.A.2) through the C core: the same code the robot runs.

Segments are rows of 9 floats: ``x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb`` (end points,
the line in normal form and its covariance). Map rows are world frame (alpha, r), local rows
robot frame (psi, rho). See firmware/core/include/lineloc/match.h and docs/match.md.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from lineloc.core import CoreError, load_core

_D = ctypes.c_double
_PD = ctypes.POINTER(ctypes.c_double)
_I32 = ctypes.c_int32
_INT = ctypes.c_int

SEG_N = 9
CFG_FIELDS = (
    "overlap_t_m",
    "t_rho_m2",
    "t_psi_rad2",
    "use_mahalanobis",
    "mahal_prob",
    "ambiguity_ratio",
)
STATS_FIELDS = (
    "n_local",
    "n_map",
    "n_pairs",
    "local_invalid",
    "no_candidate",
    "ambiguous",
    "lost_one_to_one",
    "dropped_full",
    "fail_psi",
    "fail_rho",
    "fail_overlap",
    "fail_mahal",
)
_PAIR_N = 19
_STATUS_FULL = -4


@dataclass(frozen=True)
class Pair:
    """One accepted (local, map) pair, as lloc_match_pair_t."""

    local_idx: int
    map_idx: int
    o_ab_m: float
    o_cd_m: float
    d_psi_rad: float
    d_rho_m: float
    mahal2: float
    cost: float
    expected: tuple[float, float, float, float, float]  # psi, rho, cov aa, ab, bb
    g_robot: tuple[float, float, float, float]  # transformed map end points x1 y1 x2 y2


class Matcher:
    """Typed access to the lloc_host_match_* functions of a loaded core library."""

    def __init__(self, double: bool = False) -> None:
        self.core = load_core(double)
        lib = self.core.lib
        sig: dict[str, tuple[object, list[object]]] = {
            "lloc_host_match_layout": (_INT, [_INT]),
            "lloc_host_match_cfg_default": (None, [_PD]),
            "lloc_host_match_cfg_validate": (_I32, [_PD, ctypes.POINTER(ctypes.c_char_p)]),
            "lloc_host_match_line_from_points": (_I32, [_PD, _D, _PD]),
            "lloc_host_match_line_from_survey": (_I32, [_PD, _D, _D, _PD]),
            "lloc_host_match_to_world": (_I32, [_PD, _PD, _PD, _PD]),
            "lloc_host_match_transform_points": (None, [_PD, _PD, _PD]),
            "lloc_host_match_run": (
                _I32,
                [_PD, _PD, _INT, _PD, _PD, _PD, _INT, _PD, _INT, ctypes.POINTER(_INT), _PD],
            ),
        }
        for name, (res, args) in sig.items():
            fn = getattr(lib, name)
            fn.restype = res
            fn.argtypes = args
        self._lib = lib
        if lib.lloc_host_match_layout(0) != SEG_N or lib.lloc_host_match_layout(2) != _PAIR_N:
            raise CoreError(-1, "match row layout of the library differs from this wrapper")
        self.max_map_lines = int(lib.lloc_host_match_layout(4))

    @staticmethod
    def _buf(values: object, n: int) -> ctypes.Array[ctypes.c_double]:
        a = np.asarray(values, dtype=float).reshape(-1)
        if a.size != n:
            raise ValueError(f"expected {n} values, got {a.size}")
        return (_D * n)(*a.tolist())

    def default_config(self) -> dict[str, float]:
        c = (_D * len(CFG_FIELDS))()
        self._lib.lloc_host_match_cfg_default(c)
        return dict(zip(CFG_FIELDS, list(c), strict=True))

    def _cfg(self, cfg: dict[str, float] | None) -> ctypes.Array[ctypes.c_double]:
        full = self.default_config()
        for k, v in (cfg or {}).items():
            if k not in full:
                raise KeyError(f"unknown match parameter {k!r}")
            full[k] = float(v)
        buf = self._buf([full[k] for k in CFG_FIELDS], len(CFG_FIELDS))
        bad = ctypes.c_char_p()
        st = self._lib.lloc_host_match_cfg_validate(buf, ctypes.byref(bad))
        if st != 0:
            field = bad.value.decode() if bad.value else "?"
            raise CoreError(st, f"invalid match configuration: {field}")
        return buf

    def line_from_points(self, p1: object, p2: object, sigma_m: float) -> np.ndarray:
        """(angle, dist, cov_aa, cov_ab, cov_bb) of the line through p1, p2 (survey sigma)."""
        out = (_D * 5)()
        both = [np.asarray(p1, float).ravel(), np.asarray(p2, float).ravel()]
        pts = self._buf(np.concatenate(both), 4)
        st = self._lib.lloc_host_match_line_from_points(pts, sigma_m, out)
        if st != 0:
            raise CoreError(st, f"line_from_points: {self.core.status_str(st)}")
        return np.array(out)

    def line_from_survey(
        self, p1: object, p2: object, sigma_perp_m: float, sigma_angle_rad: float
    ) -> np.ndarray:
        """(angle, dist, cov_aa, cov_ab, cov_bb) of a surveyed wall through p1, p2: its offset
        along the normal off by sigma_perp_m at its middle, its direction by sigma_angle_rad."""
        out = (_D * 5)()
        both = [np.asarray(p1, float).ravel(), np.asarray(p2, float).ravel()]
        pts = self._buf(np.concatenate(both), 4)
        st = self._lib.lloc_host_match_line_from_survey(pts, sigma_perp_m, sigma_angle_rad, out)
        if st != 0:
            raise CoreError(st, f"line_from_survey: {self.core.status_str(st)}")
        return np.array(out)

    def segment(self, p1: object, p2: object, sigma_m: float) -> np.ndarray:
        """A segment row from two end points, its covariance from the end-point sigma."""
        p = np.concatenate([np.asarray(p1, float).ravel(), np.asarray(p2, float).ravel()])
        return np.concatenate([p, self.line_from_points(p[:2], p[2:], sigma_m)])

    def survey_segment(
        self, p1: object, p2: object, sigma_perp_m: float, sigma_angle_rad: float
    ) -> np.ndarray:
        """A segment row from two end points with a survey accuracy (line_from_survey)."""
        p = np.concatenate([np.asarray(p1, float).ravel(), np.asarray(p2, float).ravel()])
        return np.concatenate(
            [p, self.line_from_survey(p[:2], p[2:], sigma_perp_m, sigma_angle_rad)]
        )

    def to_world(self, seg_robot: object, pose: object, P: object | None = None) -> np.ndarray:
        out = (_D * SEG_N)()
        Pp = self._buf(P, 9) if P is not None else None
        st = self._lib.lloc_host_match_to_world(
            self._buf(seg_robot, SEG_N), self._buf(pose, 3), Pp, out
        )
        if st != 0:
            raise CoreError(st, f"to_world: {self.core.status_str(st)}")
        return np.array(out)

    def transform_points(self, pose: object, seg_world: object) -> np.ndarray:
        """Eq. 21 (corrected): the map segment's end points in the robot frame, x1 y1 x2 y2."""
        out = (_D * 4)()
        self._lib.lloc_host_match_transform_points(
            self._buf(pose, 3), self._buf(seg_world, SEG_N), out
        )
        return np.array(out)

    def run(
        self,
        map_rows: object,
        pose: object,
        local_rows: object,
        P: object | None = None,
        cfg: dict[str, float] | None = None,
    ) -> tuple[list[Pair], dict[str, int]]:
        m = np.asarray(map_rows, dtype=float).reshape(-1, SEG_N)
        lo = np.asarray(local_rows, dtype=float).reshape(-1, SEG_N)
        cap = max(len(lo), 1)
        out = (_D * (cap * _PAIR_N))()
        stats = (_D * len(STATS_FIELDS))()
        n_pairs = _INT(0)
        st = self._lib.lloc_host_match_run(
            self._cfg(cfg),
            self._buf(m, m.size) if m.size else None,
            len(m),
            self._buf(pose, 3),
            self._buf(P, 9) if P is not None else None,
            self._buf(lo, lo.size) if lo.size else None,
            len(lo),
            out,
            cap,
            ctypes.byref(n_pairs),
            stats,
        )
        if st not in (0, _STATUS_FULL):
            raise CoreError(st, f"match: {self.core.status_str(st)}")
        pairs = []
        for k in range(n_pairs.value):
            r = out[k * _PAIR_N : (k + 1) * _PAIR_N]
            pairs.append(
                Pair(
                    int(r[0]),
                    int(r[1]),
                    r[2],
                    r[3],
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    (r[8], r[9], r[10], r[11], r[12]),
                    (r[13], r[14], r[15], r[16]),
                )
            )
        return pairs, {k: int(v) for k, v in zip(STATS_FIELDS, list(stats), strict=True)}
