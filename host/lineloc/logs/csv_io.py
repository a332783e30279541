"""Run logs as CSV files for spreadsheets and quick plots (one file per table, units in headers).

Times are seconds (`t_us / 1e6`, printed exactly for any microsecond count below 2^53);
floats are printed with 10 significant digits (`%.10g`), which keeps 0.1 nm on a 10 m room and
1e-10 rad on headings. Counters are printed as integers. Non-finite values print as nan / inf.
CSV is for looking at; the lossless format is MCAP (`lineloc.logs.mcap_io`).
"""

from __future__ import annotations

import csv
from collections.abc import Collection, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lineloc.logs.model import Poses, RunLog

FLOAT_FMT = "%.10g"
POSE_HEADER = ["t_s", "x_m", "y_m", "theta_rad"]
COV_HEADER = [
    "cov_xx_m2",
    "cov_xy_m2",
    "cov_xtheta_m_rad",
    "cov_yy_m2",
    "cov_ytheta_m_rad",
    "cov_thetatheta_rad2",
]
_COV_IJ = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]  # the 6 unique terms, row-major
ERROR_HEADER = ["t_s", "dx_m", "dy_m", "dpos_m", "dtheta_rad"]
HEADINGS_HEADER = ["t_s", "arrive_s", "heading_rad", "var_rad2"]
TICKS_HEADER = ["t_s", "left_ticks", "right_ticks"]
# one row per cycle whose diagnostics carry "integ" (a hostlink capture, version 2); the names of
# diagnostics["integ"], ["flags"] and ["counters"] (lineloc.logs.hostlink_capture)
INTEGRITY_HEADER = ["t_s", "state", "reasons", "reloc_status", "reloc_reason", "n_hyp", "bad_ms",
                    "explained_share", "nis_mean", "best_score", "second_score", "best_x_m",
                    "best_y_m", "best_theta_rad", "reloc_ops", "flags", "lost", "degraded",
                    "reloc_found", "reloc_refused", "poses_set"]
_INTEG_INTS = ("state", "reasons", "reloc_status", "reloc_reason", "n_hyp", "bad_ms")
_INTEG_FLOATS = ("explained_share", "nis_mean", "best_score", "second_score")
_INTEG_COUNTERS = ("lost", "degraded", "reloc_found", "reloc_refused", "poses_set")


def _t_s(t_us: int) -> str:
    # exact decimal seconds: an int division keeps every microsecond
    t = int(t_us)
    sign = "-" if t < 0 else ""
    q, r = divmod(abs(t), 1_000_000)
    return f"{sign}{q}.{r:06d}"


def _g(v: float) -> str:
    return FLOAT_FMT % float(v)


def _write(path: Path, header: Sequence[str], rows: Iterable[Sequence[str]]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    return path


def _pose_rows(p: Poses) -> Iterable[list[str]]:
    cov = None if p.cov is None else np.asarray(p.cov, dtype=np.float64).reshape(-1, 3, 3)
    for i in range(len(p)):
        row = [_t_s(p.t_us[i]), _g(p.x_m[i]), _g(p.y_m[i]), _g(p.theta_rad[i])]
        if cov is not None:
            row += [_g(cov[i, a, b]) for a, b in _COV_IJ]
        yield row


def pose_error(estimate: Poses, truth: Poses) -> tuple[np.ndarray, ...]:
    """dx, dy, dpos, dtheta (wrapped to [-pi, pi]) of estimate - truth, row by row.

    Raises ValueError when the two are not sampled at the same times."""
    if len(estimate) != len(truth) or not np.array_equal(estimate.t_us, truth.t_us):
        raise ValueError("estimate and truth are not sampled at the same times")
    dx = estimate.x_m - truth.x_m
    dy = estimate.y_m - truth.y_m
    dth = np.remainder(estimate.theta_rad - truth.theta_rad + np.pi, 2.0 * np.pi) - np.pi
    return dx, dy, np.hypot(dx, dy), dth


def _integrity_rows(log: RunLog) -> list[list[str]]:
    """A value the diagnostics do not carry (a simulator run has no counters) is left empty."""

    def i(v: Any) -> str:
        return "" if v is None else str(int(v))

    def f(v: Any) -> str:
        return "" if v is None else _g(v)

    rows = []
    for d in log.diagnostics:
        g = d.get("integ")
        if not isinstance(g, dict):
            continue
        bp = list(g.get("best_pose") or [None] * 3)
        cnt = d.get("counters") or {}
        rows.append([_t_s(d["t_us"])] + [i(g.get(k)) for k in _INTEG_INTS]
                    + [f(g.get(k)) for k in _INTEG_FLOATS] + [f(v) for v in bp]
                    + [i(g.get("reloc_ops")), i(d.get("flags"))]
                    + [i(cnt.get(k)) for k in _INTEG_COUNTERS])
    return rows


CSV_PARTS = ("truth", "estimate", "error", "headings", "ticks", "integrity")


def write_csv(
    out_dir: str | Path, log: RunLog, prefix: str = "", parts: Collection[str] = CSV_PARTS
) -> list[Path]:
    """Write truth.csv, estimate.csv, error.csv, headings.csv, ticks.csv, integrity.csv (those
    of `parts` that have data: no truth -> no truth.csv or error.csv; integrity.csv only when the
    diagnostics carry the integrity record) into `out_dir` (created). Returns the paths.

    error.csv needs truth and estimate at the same times (as the simulator logs them); when the
    times differ it is left out rather than interpolated."""
    unknown = set(parts) - set(CSV_PARTS)
    if unknown:
        raise ValueError(f"unknown CSV parts {sorted(unknown)} (known: {', '.join(CSV_PARTS)})")
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    out: list[Path] = []
    if log.truth is not None and "truth" in parts:
        hdr = POSE_HEADER + (COV_HEADER if log.truth.cov is not None else [])
        out.append(_write(d / f"{prefix}truth.csv", hdr, _pose_rows(log.truth)))
    if log.estimate is not None and "estimate" in parts:
        hdr = POSE_HEADER + (COV_HEADER if log.estimate.cov is not None else [])
        out.append(_write(d / f"{prefix}estimate.csv", hdr, _pose_rows(log.estimate)))
    if log.truth is not None and log.estimate is not None and "error" in parts:
        try:
            dx, dy, dp, dth = pose_error(log.estimate, log.truth)
        except ValueError:
            pass
        else:
            rows = (
                [_t_s(t), _g(a), _g(b), _g(c), _g(e)]
                for t, a, b, c, e in zip(log.estimate.t_us, dx, dy, dp, dth, strict=True)
            )
            out.append(_write(d / f"{prefix}error.csv", ERROR_HEADER, rows))
    if "headings" in parts:
        h = log.headings
        rows = (
            [_t_s(t), _t_s(a), _g(r), _g(v)]
            for t, a, r, v in zip(h.t_us, h.arrive_us, h.rad, h.var_rad2, strict=True)
        )
        out.append(_write(d / f"{prefix}headings.csv", HEADINGS_HEADER, rows))
    if "ticks" in parts:
        tk = log.ticks
        rows = (
            [_t_s(t), str(int(a)), str(int(b))]
            for t, a, b in zip(tk.t_us, tk.left, tk.right, strict=True)
        )
        out.append(_write(d / f"{prefix}ticks.csv", TICKS_HEADER, rows))
    if "integrity" in parts:
        irows = _integrity_rows(log)
        if irows:
            out.append(_write(d / f"{prefix}integrity.csv", INTEGRITY_HEADER, irows))
    return out
