"""The integrity monitor's record of a run, read back, and the figures of "lost and found".

Per cycle: the state (TRACKING / DEGRADED / LOST), its reasons, the global localization's status
and hypotheses, from the C core's diagnostics (`Step.integ` and `flags`, what `lineloc replay` and
`pipeline.run_localizer` produce) or from the firmware's captured telemetry (a hostlink capture
with the `Integ` record: the same `integ` dict and `flags`; flat `integ_state`, `integ_reasons`,
`reloc_status`, `n_hyp` fields are read too). A log without any of them has no series.

From that and, where there is one, the ground truth and the simulator's scenario
(`log.meta["scenario"]`: a kidnap's time, an unknown start) come the figures that `lineloc replay`
prints, `lineloc plot` draws and `make reloc-eval` judges (lineloc.reloc_eval):

- detection: how long after the kidnap the state left TRACKING (DEGRADED) and became LOST;
- recovery: how long after the detection the estimate was back within RECOVER_POS_M and
  RECOVER_HEADING_DEG and not LOST, and stayed so for RECOVER_HOLD_S (a passing coincidence of a
  lost estimate with the truth does not count);
- confident wrong pose: the longest stretch with the state TRACKING and the position error above
  WRONG_POS_M;
- an unknown start: how long from the first cycle until the estimate was recovered as above.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lineloc.localizer import (
    FLAG_POSE_SET,
    FLAG_RELOC_FOUND,
    INTEG_DEGRADED,
    INTEG_LOST,
    INTEG_STATES,
    INTEG_TRACKING,
    RELOC_AMBIGUOUS,
    RELOC_FOUND,
)
from lineloc.logs.model import Poses, RunLog

I64 = npt.NDArray[np.int64]

RECOVER_POS_M = 0.05  # recovered: within 5 cm ...
RECOVER_HEADING_DEG = 1.0  # ... and 1 deg of the truth
RECOVER_HOLD_S = 1.0  # ... and not LOST, for this long (or to the end of the run)
WRONG_POS_M = 0.3  # a "confident wrong pose": TRACKING with the position off by more than this

# The captured telemetry's field names (the firmware's hostlink, lineloc.logs.hostlink_capture)
HOSTLINK_FIELDS = {"state": "integ_state", "reasons": "integ_reasons",
                   "reloc_status": "reloc_status", "n_hyp": "n_hyp"}


@dataclass(frozen=True)
class IntegSeries:
    """The integrity record, one entry per cycle."""

    t_us: I64
    state: I64  # LLOC_INTEG_*
    reasons: I64  # LLOC_INTEG_R_* bits
    reloc_status: I64  # LLOC_RELOC_*
    n_hyp: I64
    flags: I64 | None = None  # LLOC_LOC_F_* (None: not recorded)

    def __len__(self) -> int:
        return int(self.t_us.shape[0])


def series_from_result(t_us: npt.ArrayLike, integ: Mapping[str, np.ndarray],
                       flags: npt.ArrayLike | None = None) -> IntegSeries:
    """From pipeline.RunResult's per-cycle arrays (estimate.t_us, integ, flags)."""
    def col(name: str) -> I64:
        return np.asarray(integ[name], dtype=np.float64).astype(np.int64)

    return IntegSeries(np.asarray(t_us, dtype=np.int64), col("state"), col("reasons"),
                       col("reloc_status"), col("n_hyp"),
                       None if flags is None else np.asarray(flags, dtype=np.int64))


def series_from_diagnostics(diags: Sequence[Any]) -> IntegSeries | None:
    """From a log's per-cycle diagnostics: "integ": {...} and "flags" (the core's, and a hostlink
    capture's with the Integ record), or HOSTLINK_FIELDS at the top level. Cycles without a state
    are left out; None when no cycle carries one."""
    rows: list[list[int]] = []  # t_us, state, reasons, reloc_status, n_hyp, flags
    have_flags = True
    for d in diags:
        if not isinstance(d, dict) or "t_us" not in d:
            continue
        ig = d.get("integ")
        if isinstance(ig, dict) and "state" in ig:
            vals = [ig.get(k, 0) for k in ("state", "reasons", "reloc_status", "n_hyp")]
        elif HOSTLINK_FIELDS["state"] in d:
            vals = [d.get(v, 0) for v in HOSTLINK_FIELDS.values()]
        else:
            continue
        fl = d.get("flags")
        have_flags = have_flags and isinstance(fl, (int, float))
        rows.append([int(d["t_us"]), *(int(v or 0) for v in vals),
                     int(fl) if isinstance(fl, (int, float)) else 0])
    if not rows:
        return None
    a = np.asarray(rows, dtype=np.int64)
    return IntegSeries(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5] if have_flags else None)


def kidnap_of(log: RunLog) -> dict[str, Any] | None:
    """The simulator's record of a kidnap (time, from, to), if the log has one."""
    k = (log.meta.get("scenario") or {}).get("kidnap")
    return k if isinstance(k, dict) else None


def start_unknown(log: RunLog) -> bool:
    """The simulated robot was not told where it started."""
    return bool((log.meta.get("scenario") or {}).get("start_unknown"))


@dataclass(frozen=True)
class IntegFigures:
    """One run's integrity figures (times in s; None: did not happen / not applicable)."""

    cycles: int
    time_in_state_s: dict[str, float]
    lost_entries: int  # times LOST was entered (a start in LOST counts once)
    degraded_entries: int  # times DEGRADED was entered from TRACKING
    reloc_found: int  # global localizations accepted (flag RELOC_FOUND)
    poses_set: int
    ambiguous_s: float  # time with the search saying AMBIGUOUS
    final_state: str
    # with a kidnap (times from the carry)
    kidnap_t_s: float | None = None  # the carry, on the run's clock (s from its first cycle)
    degraded_after_s: float | None = None  # state left TRACKING
    lost_after_s: float | None = None  # LOST entered: the detection
    recovered_after_detection_s: float | None = None
    tracking_after_detection_s: float | None = None  # TRACKING again
    # with an unknown start (times from the first cycle)
    unknown_start: bool = False
    localized_after_s: float | None = None
    # against the truth
    wrong_tracking_max_s: float | None = None  # longest TRACKING stretch with error > WRONG_POS_M
    wrong_tracking_total_s: float | None = None
    final_pos_err_m: float | None = None
    final_heading_err_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _dt_s(t_us: I64) -> np.ndarray:
    """Each cycle's share of the run's time (its step to the next; the last: the median step)."""
    if t_us.shape[0] < 2:
        return np.full(t_us.shape[0], 0.1)
    d = np.diff(t_us) * 1e-6
    return np.append(d, np.median(d))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of every run of True."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True))


def _truth_at(truth: Poses, t_us: I64) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    idx = np.clip(np.searchsorted(truth.t_us, t_us), 0, len(truth) - 1)
    if not np.array_equal(truth.t_us[idx], t_us):
        return None
    return truth.x_m[idx], truth.y_m[idx], truth.theta_rad[idx]


def _recovered_at(good: np.ndarray, t_s: np.ndarray, k0: int) -> int | None:
    """The first cycle k >= k0 from which `good` holds for RECOVER_HOLD_S (or to the end)."""
    bad_after = np.flatnonzero(~good)
    for k in np.flatnonzero(good[k0:]) + k0:
        nxt = bad_after[bad_after > k]
        end_s = t_s[nxt[0]] if nxt.size else np.inf
        if end_s - t_s[k] >= RECOVER_HOLD_S or (not nxt.size):
            return int(k)
    return None


def figures(series: IntegSeries, estimate: Poses | None = None, truth: Poses | None = None,
            kidnap: Mapping[str, Any] | None = None, unknown_start: bool = False) -> IntegFigures:
    """The figures of one run: the states alone, and with the estimate and the truth (at the same
    cycle times) the detection, recovery and confident-wrong figures."""
    st = series.state
    n = len(series)
    dt = _dt_s(series.t_us)
    t_s = (series.t_us - series.t_us[0]) * 1e-6 if n else np.zeros(0)
    in_state = {name: float(dt[st == i].sum()) for i, name in enumerate(INTEG_STATES)}
    prev = np.concatenate([[INTEG_TRACKING], st[:-1]]) if n else st
    lost_in = int(np.count_nonzero((st == INTEG_LOST) & (prev != INTEG_LOST)))
    deg_in = int(np.count_nonzero((st == INTEG_DEGRADED) & (prev == INTEG_TRACKING)))
    if series.flags is not None:
        found = int(np.count_nonzero(series.flags & FLAG_RELOC_FOUND))
        poses = int(np.count_nonzero(series.flags & FLAG_POSE_SET))
    else:
        rs = series.reloc_status
        prev_rs = np.concatenate([[0], rs[:-1]]) if n else rs
        found = int(np.count_nonzero((rs == RELOC_FOUND) & (prev_rs != RELOC_FOUND)))
        poses = 0
    base: dict[str, Any] = {
        "cycles": n, "time_in_state_s": in_state, "lost_entries": lost_in,
        "degraded_entries": deg_in, "reloc_found": found, "poses_set": poses,
        "ambiguous_s": float(dt[series.reloc_status == RELOC_AMBIGUOUS].sum()),
        "final_state": INTEG_STATES[int(st[-1])] if n and 0 <= st[-1] < 3 else "?",
        "unknown_start": unknown_start,
    }
    tr = _truth_at(truth, series.t_us) if truth is not None and estimate is not None and n else None
    if tr is not None and estimate is not None and len(estimate) == n:
        pos = np.hypot(estimate.x_m - tr[0], estimate.y_m - tr[1])
        head = np.rad2deg(np.abs((estimate.theta_rad - tr[2] + np.pi) % (2 * np.pi) - np.pi))
        good = (pos <= RECOVER_POS_M) & (head <= RECOVER_HEADING_DEG) & (st != INTEG_LOST)
        wrong = (st == INTEG_TRACKING) & (pos > WRONG_POS_M)
        spans = [float(dt[a:b].sum()) for a, b in _runs(wrong)]
        base.update(wrong_tracking_max_s=max(spans, default=0.0),
                    wrong_tracking_total_s=float(sum(spans)),
                    final_pos_err_m=float(pos[-1]), final_heading_err_deg=float(head[-1]))
        if unknown_start:
            k = _recovered_at(good, t_s, 0)
            base["localized_after_s"] = None if k is None else float(t_s[k])
    else:
        good = None
    if kidnap is not None and n:
        t_k = (int(kidnap["t_us"]) - int(series.t_us[0])) * 1e-6
        base["kidnap_t_s"] = t_k
        after = t_s >= t_k - 1e-9
        k_deg = np.flatnonzero(after & (st != INTEG_TRACKING))
        k_lost = np.flatnonzero(after & (st == INTEG_LOST))
        if k_deg.size:
            base["degraded_after_s"] = float(t_s[k_deg[0]] - t_k)
        if k_lost.size:
            kd = int(k_lost[0])
            base["lost_after_s"] = float(t_s[kd] - t_k)
            k_tr = np.flatnonzero((np.arange(n) > kd) & (st == INTEG_TRACKING))
            if k_tr.size:
                base["tracking_after_detection_s"] = float(t_s[k_tr[0]] - t_s[kd])
            if good is not None:
                kr = _recovered_at(good, t_s, kd)
                if kr is not None:
                    base["recovered_after_detection_s"] = float(t_s[kr] - t_s[kd])
    return IntegFigures(**base)


def summary_lines(f: IntegFigures) -> list[str]:
    """`lineloc replay`'s integrity lines, in plain words."""
    ts = f.time_in_state_s
    out = [
        "integrity: " + ", ".join(f"{k} {v:.1f} s" for k, v in ts.items())
        + f"; LOST entered {f.lost_entries}x, DEGRADED {f.degraded_entries}x; "
        f"relocalizations found {f.reloc_found}"
        + (f", poses set {f.poses_set}" if f.poses_set else "")
        + (f", AMBIGUOUS for {f.ambiguous_s:.1f} s" if f.ambiguous_s > 0 else "")
        + f"; ends {f.final_state}"
    ]

    def s(v: float | None, what: str = "never") -> str:
        return what if v is None else f"{v:.1f} s"

    if f.kidnap_t_s is not None:
        out.append(
            f"kidnap at {f.kidnap_t_s:.1f} s: DEGRADED after {s(f.degraded_after_s)}, LOST "
            f"(detected) after {s(f.lost_after_s)}; recovered (<= {100 * RECOVER_POS_M:g} cm, "
            f"<= {RECOVER_HEADING_DEG:g} deg) "
            + ("-" if f.lost_after_s is None else s(f.recovered_after_detection_s))
            + " after the detection, TRACKING "
            + ("-" if f.lost_after_s is None else s(f.tracking_after_detection_s))
            + " after it"
        )
    if f.unknown_start and f.wrong_tracking_max_s is not None:
        out.append(f"unknown start: localized after {s(f.localized_after_s)}")
    if f.wrong_tracking_max_s is not None:
        out.append(
            f"confident wrong pose (TRACKING, error > {WRONG_POS_M:g} m): longest "
            f"{f.wrong_tracking_max_s:.1f} s, {f.wrong_tracking_total_s:.1f} s in all; final "
            f"error {100 * (f.final_pos_err_m or 0.0):.1f} cm, "
            f"{f.final_heading_err_deg or 0.0:.2f} deg"
        )
    return out
