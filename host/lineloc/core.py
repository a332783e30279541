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


@cache
def load_core(double: bool = False) -> Core:
    name = "liblineloc_f64.so" if double else "liblineloc_f32.so"
    for cand in _candidates(name):
        if cand.is_file():
            return Core(cand)
    where = ", ".join(str(c) for c in _candidates(name))
    raise CoreLibraryError(f"{name} not found (looked in {where}); build it with `make lib`")
