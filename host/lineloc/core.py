"""The C core, loaded as a shared library (the same sources as the firmware).

`load_core()` finds `liblineloc_f32.so` (the float build the robot runs) or, with `double=True`,
`liblineloc_f64.so` (the double-precision reference build). Search order: `$LINELOC_LIB_DIR`,
then `build/lib` of the source tree this package lives in. Nothing here re-implements an
algorithm: every number comes from the C code.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

_D = ctypes.c_double
_PD = ctypes.POINTER(ctypes.c_double)
_I32 = ctypes.c_int32

STATUS_OK = 0
MAP_SEG_N = 9  # map rows: x1 y1 x2 y2 angle dist cov_aa cov_ab cov_bb (world frame)
STATS_FIELDS = (
    "predicts",
    "line_fused",
    "line_gated",
    "heading_fused",
    "heading_gated",
    "rejected_nonfinite",
    "rejected_not_pd",
)


class CoreLibraryError(RuntimeError):
    """The shared library could not be found or loaded."""


class CoreError(ValueError):
    """A core call returned an error status."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def _candidates(name: str) -> list[Path]:
    out = []
    env = os.environ.get("LINELOC_LIB_DIR")
    if env:
        out.append(Path(env) / name)
    out.append(Path(__file__).resolve().parents[2] / "build" / "lib" / name)
    return out


def _arr(values: object, n: int) -> ctypes.Array[ctypes.c_double]:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size != n:
        raise ValueError(f"expected {n} values, got {a.size}")
    return (ctypes.c_double * n)(*a.tolist())


@dataclass(frozen=True)
class UpdateRecord:
    """One EKF update as the C core reports it (see lloc_ekf_rec_t)."""

    result: int
    innov: tuple[float, float]
    S: tuple[float, float, float]
    nis: float
    test_ratio: float
    kind: int

    @classmethod
    def from_array(cls, r: ctypes.Array[ctypes.c_double]) -> UpdateRecord:
        return cls(int(r[0]), (r[1], r[2]), (r[3], r[4], r[5]), r[6], r[7], int(r[8]))


class Core:
    """A loaded core library."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as exc:
            raise CoreLibraryError(f"cannot load {path}: {exc}") from exc
        self.lib = lib
        sig = {
            "lloc_host_ekf_size": (ctypes.c_size_t, []),
            "lloc_host_real_size": (ctypes.c_int, []),
            "lloc_host_status_str": (ctypes.c_char_p, [_I32]),
            "lloc_host_param_count": (ctypes.c_int, []),
            "lloc_host_param_name": (ctypes.c_char_p, [ctypes.c_int]),
            "lloc_host_defaults": (None, [ctypes.c_void_p]),
            "lloc_host_param_set": (_I32, [ctypes.c_void_p, ctypes.c_char_p, _D]),
            "lloc_host_param_get": (_I32, [ctypes.c_void_p, ctypes.c_char_p, _PD]),
            "lloc_host_validate": (
                _I32,
                [ctypes.c_void_p, ctypes.POINTER(ctypes.c_char_p)],
            ),
            "lloc_host_ekf_init": (_I32, [ctypes.c_void_p, _PD]),
            "lloc_host_ekf_set_state": (_I32, [ctypes.c_void_p, _PD, _PD]),
            "lloc_host_ekf_state": (None, [ctypes.c_void_p, _PD, _PD]),
            "lloc_host_ekf_stats": (None, [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32)]),
            "lloc_host_ekf_gates": (None, [ctypes.c_void_p, _PD]),
            "lloc_host_ekf_predict": (_I32, [ctypes.c_void_p, _D, _D, _D]),
            "lloc_host_ekf_update_line": (_I32, [ctypes.c_void_p, _PD, _PD, _PD]),
            "lloc_host_ekf_update_heading": (_I32, [ctypes.c_void_p, _D, _D, _PD]),
            "lloc_host_motion": (None, [ctypes.c_int, _D, _PD, _D, _D, _PD, _PD, _PD]),
            "lloc_host_line_expected": (None, [_PD, _PD, _PD, _PD]),
            "lloc_host_chi2_quantile": (_D, [ctypes.c_uint, _D]),
            "lloc_host_ekf_set_map": (
                _I32,
                [ctypes.c_void_p, _PD, ctypes.c_int, _PD, ctypes.POINTER(ctypes.c_int)],
            ),
            "lloc_host_ekf_map": (ctypes.c_int, [ctypes.c_void_p, _PD, ctypes.c_int, _PD]),
            "lloc_host_ekf_update_map_line": (_I32, [ctypes.c_void_p, _PD, ctypes.c_int, _PD]),
            "lloc_host_ekf_consider": (
                ctypes.c_int,
                [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, _PD],
            ),
            "lloc_host_ekf_consider_reset": (None, [ctypes.c_void_p, ctypes.c_int]),
            "lloc_host_ekf_world_cov": (None, [ctypes.c_void_p, _PD]),
            "lloc_host_ekf_consider_anchor": (None, [ctypes.c_void_p]),
            "lloc_host_ekf_consider_info": (
                None,
                [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32)],
            ),
        }
        for name, (res, args) in sig.items():
            try:
                fn = getattr(lib, name)
            except AttributeError as exc:
                raise CoreLibraryError(f"{path} lacks {name}: rebuild with `make lib`") from exc
            fn.restype = res
            fn.argtypes = args
        self.real_size = int(lib.lloc_host_real_size())
        self.real_name = "double" if self.real_size == 8 else "float"

    def status_str(self, st: int) -> str:
        return self.lib.lloc_host_status_str(st).decode()

    def param_names(self) -> list[str]:
        n = self.lib.lloc_host_param_count()
        return [self.lib.lloc_host_param_name(i).decode() for i in range(n)]

    def default_config(self) -> dict[str, float]:
        return Ekf(self).config()

    def motion(
        self, mode: int, track_m: float, x: object, dl: float, dr: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xo = (_D * 3)()
        A = (_D * 9)()
        W = (_D * 6)()
        self.lib.lloc_host_motion(mode, track_m, _arr(x, 3), dl, dr, xo, A, W)
        return np.array(xo), np.array(A).reshape(3, 3), np.array(W).reshape(3, 2)

    def line_expected(self, x: object, map_line: object) -> tuple[np.ndarray, np.ndarray]:
        """(psi, rho, cov_aa, cov_ab, cov_bb) of a world line seen from x, and H (2x3)."""
        out = (_D * 5)()
        H = (_D * 6)()
        self.lib.lloc_host_line_expected(_arr(x, 3), _arr(map_line, 5), out, H)
        return np.array(out), np.array(H).reshape(2, 3)

    def chi2_quantile(self, dof: int, p: float) -> float:
        return float(self.lib.lloc_host_chi2_quantile(dof, p))


class Ekf:
    """One filter instance inside the C core, configured by parameter names."""

    def __init__(self, core: Core, pose: object = (0.0, 0.0, 0.0), **params: float) -> None:
        self.core = core
        self._buf = ctypes.create_string_buffer(int(core.lib.lloc_host_ekf_size()))
        core.lib.lloc_host_defaults(self._buf)
        for name, value in params.items():
            self.set_param(name.replace("__", "."), value)
        bad = ctypes.c_char_p()
        st = core.lib.lloc_host_validate(self._buf, ctypes.byref(bad))
        if st != STATUS_OK:
            field = bad.value.decode() if bad.value else "?"
            raise CoreError(st, f"invalid configuration: {field} ({core.status_str(st)})")
        self._check(core.lib.lloc_host_ekf_init(self._buf, _arr(pose, 3)), "init")

    def _check(self, st: int, what: str) -> int:
        if st < 0 and what in ("init", "set_state", "param"):
            raise CoreError(st, f"{what}: {self.core.status_str(st)}")
        return st

    def set_param(self, name: str, value: float) -> None:
        st = self.core.lib.lloc_host_param_set(self._buf, name.encode(), float(value))
        if st != STATUS_OK:
            raise CoreError(st, f"parameter {name}: {self.core.status_str(st)}")

    def config(self) -> dict[str, float]:
        out = {}
        v = ctypes.c_double()
        for name in self.core.param_names():
            self.core.lib.lloc_host_param_get(self._buf, name.encode(), ctypes.byref(v))
            out[name] = v.value
        return out

    def set_state(self, x: object, P: object | None = None) -> None:
        Pp = _arr(P, 9) if P is not None else None
        self._check(self.core.lib.lloc_host_ekf_set_state(self._buf, _arr(x, 3), Pp), "set_state")

    @property
    def x(self) -> np.ndarray:
        return self.state()[0]

    @property
    def P(self) -> np.ndarray:
        return self.state()[1]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        x = (_D * 3)()
        P = (_D * 9)()
        self.core.lib.lloc_host_ekf_state(self._buf, x, P)
        return np.array(x), np.array(P).reshape(3, 3)

    def stats(self) -> dict[str, int]:
        out = (ctypes.c_uint32 * 7)()
        self.core.lib.lloc_host_ekf_stats(self._buf, out)
        return dict(zip(STATS_FIELDS, list(out), strict=True))

    def gates(self) -> tuple[float, float]:
        g = (_D * 2)()
        self.core.lib.lloc_host_ekf_gates(self._buf, g)
        return g[0], g[1]

    def predict(self, d_left_m: float, d_right_m: float, dt_s: float) -> int:
        return int(self.core.lib.lloc_host_ekf_predict(self._buf, d_left_m, d_right_m, dt_s))

    def update_line(self, meas: object, map_line: object) -> UpdateRecord:
        """meas = (psi, rho, var_psi, cov, var_rho) robot frame; map_line = (alpha, r, cov...)."""
        rec = (_D * 9)()
        self.core.lib.lloc_host_ekf_update_line(self._buf, _arr(meas, 5), _arr(map_line, 5), rec)
        return UpdateRecord.from_array(rec)

    def update_heading(self, heading_rad: float, var_rad2: float) -> UpdateRecord:
        rec = (_D * 9)()
        self.core.lib.lloc_host_ekf_update_heading(self._buf, heading_rad, var_rad2, rec)
        return UpdateRecord.from_array(rec)

    # ---- the map and the consider states (docs/ekf.md §3.1) -----------------------------------
    def set_map(
        self,
        rows: object,
        anchor_pose: object | None = None,
        anchor_P: object | None = None,
    ) -> None:
        """Give the filter a map for update_map_line: world rows x1 y1 x2 y2 angle dist cov_aa
        cov_ab cov_bb (stored canonical by lloc_map_add), optionally anchored at anchor_pose with
        covariance anchor_P (a first-scan map: the rows' covariances are then the fit parts).
        The consider states are left alone: call consider_reset() (and consider_anchor() for an
        anchored map placed from the current estimate) as the localizer does."""
        m = np.ascontiguousarray(np.asarray(rows, dtype=np.float64))
        if m.size == 0:
            m = m.reshape(0, MAP_SEG_N)
        if m.ndim != 2 or m.shape[1] != MAP_SEG_N:
            raise ValueError(f"map rows must have {MAP_SEG_N} columns, got shape {m.shape}")
        if (anchor_pose is None) != (anchor_P is None):
            raise ValueError("an anchor needs both its pose and its P")
        anchor = None
        if anchor_pose is not None:
            a = np.concatenate(
                [np.asarray(anchor_pose, float).reshape(3), np.asarray(anchor_P, float).reshape(9)]
            )
            anchor = _arr(a, 12)
        bad = ctypes.c_int(-1)
        st = self.core.lib.lloc_host_ekf_set_map(
            self._buf, m.ctypes.data_as(_PD), m.shape[0], anchor, ctypes.byref(bad)
        )
        if st != STATUS_OK:
            where = f"row {bad.value}" if bad.value >= 0 else "map"
            raise CoreError(st, f"map: {where}: {self.core.status_str(st)}")

    def map_rows(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """The stored map rows (canonical, in the core's precision) and its anchor (pose, P) or
        None."""
        n = self.core.lib.lloc_host_ekf_map(self._buf, None, 0, None)
        out = np.zeros((max(n, 1), MAP_SEG_N), dtype=np.float64)
        anc = (_D * 13)()
        n = self.core.lib.lloc_host_ekf_map(self._buf, out.ctypes.data_as(_PD), n, anc)
        a = np.array(anc)
        anchor = (a[1:4], a[4:].reshape(3, 3)) if a[0] != 0.0 else None
        return out[:n].copy(), anchor

    def update_map_line(self, meas: object, map_idx: int) -> UpdateRecord:
        """Fuse meas = (psi, rho, var_psi, cov, var_rho) (robot frame) matched to map line
        map_idx, the map's error as ekf.map_model says (lloc_ekf_update_map_line)."""
        rec = (_D * 9)()
        self.core.lib.lloc_host_ekf_update_map_line(self._buf, _arr(meas, 5), int(map_idx), rec)
        return UpdateRecord.from_array(rec)

    def _consider(self, which: int, map_idx: int = 0) -> np.ndarray | None:
        out = (_D * 9)()
        n = self.core.lib.lloc_host_ekf_consider(self._buf, which, map_idx, out)
        if n <= 0:
            return None
        return np.array(out[:n]).reshape(3, n // 3)

    def odo_C(self) -> np.ndarray:
        """cov(pose error, (left scale, right scale, track) errors), 3x3."""
        C = self._consider(0)
        assert C is not None
        return C

    def anchor_C(self) -> np.ndarray | None:
        """cov(pose error, map anchor error), 3x3; None while the anchor is off."""
        return self._consider(1)

    def slot_C(self, map_idx: int) -> np.ndarray | None:
        """cov(pose error, (alpha, r) error of map line map_idx), 3x2; None without a slot."""
        return self._consider(2, map_idx)

    def consider_reset(self, anchor_on: bool = False) -> None:
        """A new map (lloc_ekf_consider_reset): map-line slots freed; with anchor_on the set
        map's anchor is taken (a map placed elsewhere: the state is now in its frame, C_a = 0);
        odo_C kept."""
        self.core.lib.lloc_host_ekf_consider_reset(self._buf, int(bool(anchor_on)))

    def world_cov(self) -> np.ndarray:
        """lloc_ekf_world_cov: P, plus the anchor's share with an anchored map (3x3)."""
        out = np.zeros(9)
        self.core.lib.lloc_host_ekf_world_cov(self._buf, out.ctypes.data_as(_PD))
        return out.reshape(3, 3)

    def consider_anchor(self) -> None:
        self.core.lib.lloc_host_ekf_consider_anchor(self._buf)

    def consider_info(self) -> dict[str, int]:
        """anchor_on, stamp, consider_evicted, slots_used, slots (capacity)."""
        out = (ctypes.c_uint32 * 5)()
        self.core.lib.lloc_host_ekf_consider_info(self._buf, out)
        keys = ("anchor_on", "stamp", "consider_evicted", "slots_used", "slots")
        return dict(zip(keys, list(out), strict=True))


@cache
def load_core(double: bool = False) -> Core:
    name = "liblineloc_f64.so" if double else "liblineloc_f32.so"
    for cand in _candidates(name):
        if cand.is_file():
            return Core(cand)
    where = ", ".join(str(c) for c in _candidates(name))
    raise CoreLibraryError(f"{name} not found (looked in {where}); build it with `make lib`")
