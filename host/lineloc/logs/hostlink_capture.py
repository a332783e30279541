"""Hostlink byte stream -> RunLog: what the firmware reported, exactly as it reported it.

The firmware's per-cycle order (docs/sil.md, "What the firmware sends on the hostlink"):
the `Scan` chunks of the scan the localizer used this cycle (if any), the `Heading` it was given
(if any), then `Ticks` (the cycle's marker), then `Pose`, `Integ`, `Segments`, `Pairs`, `Update`
records of that cycle, and a `Status` once per second. So "scans and heading since the previous
`Ticks` belong to the next `Ticks`"; what follows a `Ticks` up to the next scan/heading/ticks
describes that cycle's output.

The RunLog gets:
- `ticks`: every `Ticks` (t_us, raw counters);
- `scans` / `headings`: the inputs of each cycle with their firmware stamps (`t_us`) and, as
  `arrive_us`, the time of the cycle that used them (the hostlink does not carry the arrival;
  the cycle time is what places an input in its cycle, which is all a replay needs);
- `estimate`: the `Pose` of each cycle (mean and covariance, float32 values as sent);
- `diagnostics`: one dict per cycle: t_us, pose, P, segments (rows in `Segment` field order, the
  first 12 of lineloc.lines.SEG_FIELDS), pairs, updates (hostlink field order), the flags that
  follow from them; `source: "hostlink"`; with an `Integ` (hostlink version 2): `flags` (the
  cycle's LLOC_LOC_F_*), `integ` (the integrity monitor and the search: INTEG_KEYS, names as in
  lloc_loc_integ_t, `best_pose` [x, y, theta]) and `counters` (lost, degraded, reloc_found,
  reloc_refused, poses_set: lloc_loc_counters_t totals);
- `meta["firmware"]`: the PARAM_LIST the firmware sent at start (`params` by name when the
  parameter table is known, else by id), the last `Status` counters, `Log` lines, and the
  receiver's counters (frames, lost frames from the sequence numbers, CRC/COBS errors).

`replay(log)` runs the captured inputs through lineloc.localizer.Localizer (the shared library,
float build) with the captured configuration; `tests/host/test_plant_sil.py` checks that it
reproduces the captured poses bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lineloc.links import hostlink as hl
from lineloc.logs.model import Headings, Poses, RunLog, Scans, Ticks


def param_names() -> dict[int, str]:
    """Parameter id -> name, from the firmware's table (lineloc.params, read from the C table
    through the shared library); {} when the library is not built (names become ids)."""
    from lineloc.core import CoreLibraryError
    from lineloc.params import table

    try:
        return {p.id: p.name for p in table()}
    except (CoreLibraryError, OSError):
        return {}


@dataclass
class _Cycle:
    ticks: hl.Ticks
    pose: hl.Pose | None = None
    segments: list[hl.Segment] = field(default_factory=list)
    pairs: list[hl.Pair] = field(default_factory=list)
    updates: list[hl.Update] = field(default_factory=list)
    scan: hl.FullScan | None = None
    heading: hl.Heading | None = None
    integ: hl.Integ | None = None


class HostlinkCapture:
    """Feed hostlink bytes (any chunking), then `runlog()`."""

    def __init__(self) -> None:
        self.decoder: hl.Decoder = hl.Decoder()
        self.assembler = hl.ScanAssembler()
        self.cycles: list[_Cycle] = []
        self.params: dict[int, int | float] = {}
        self.param_results: dict[int, int] = {}
        self.param_list_done = False
        self.status: list[hl.Status] = []
        self.logs: list[tuple[int, int, str]] = []
        self.unknown: int = 0
        self.orphans: int = 0  # cycle outputs before the first Ticks
        self.order_errors: int = 0  # a second scan/heading before one Ticks
        self._scan: hl.FullScan | None = None
        self._heading: hl.Heading | None = None
        self.raw = bytearray()

    def feed(self, data: bytes) -> None:
        self.raw += data
        for fr in self.decoder.feed(bytes(data)):
            try:
                msg = hl.decode_message(fr)
            except (KeyError, hl.HostlinkError):
                self.unknown += 1
                continue
            self._take(msg)

    def _take(self, msg: hl.Message) -> None:
        cur = self.cycles[-1] if self.cycles else None
        if isinstance(msg, hl.Scan):
            full = self.assembler.add(msg)
            if full is not None:
                if self._scan is not None:
                    self.order_errors += 1
                self._scan = full
        elif isinstance(msg, hl.Heading):
            if self._heading is not None:
                self.order_errors += 1
            self._heading = msg
        elif isinstance(msg, hl.Ticks):
            self.cycles.append(_Cycle(msg, scan=self._scan, heading=self._heading))
            self._scan = None
            self._heading = None
        elif isinstance(msg, hl.Pose):
            if cur is None:
                self.orphans += 1
            else:
                cur.pose = msg
        elif isinstance(msg, hl.Integ):
            if cur is None:
                self.orphans += 1
            else:
                cur.integ = msg
        elif isinstance(msg, hl.Segments):
            if cur is None:
                self.orphans += 1
            else:
                cur.segments += msg.segments
        elif isinstance(msg, hl.Pairs):
            if cur is None:
                self.orphans += 1
            else:
                cur.pairs += msg.pairs
        elif isinstance(msg, hl.Update):
            if cur is None:
                self.orphans += 1
            else:
                cur.updates.append(msg)
        elif isinstance(msg, hl.Status):
            self.status.append(msg)
        elif isinstance(msg, hl.Log):
            self.logs.append((msg.t_us, msg.level, msg.string))
        elif isinstance(msg, hl.ParamResp):
            if msg.op == hl.PARAM_LIST:
                if msg.param_id == hl.PARAM_END:
                    self.param_list_done = True
                else:
                    self.params[msg.param_id] = msg.value
                    self.param_results[msg.param_id] = msg.result
        else:
            self.unknown += 1

    # ------------------------------------------------------------------ results
    def named_params(self) -> dict[str, int | float]:
        tab = param_names()
        return {tab.get(i, f"0x{i:04X}"): v for i, v in sorted(self.params.items())}

    def last_status(self) -> dict[str, int]:
        """The counters of the last STATUS: the firmware splits one report over several messages
        of the same t_us (at most 64 counters each), so they are merged."""
        if not self.status:
            return {}
        t_last = self.status[-1].t_us
        out: dict[str, int] = {}
        for st in self.status:
            if st.t_us == t_last:
                out.update({f"0x{i:04X}": v for i, v in st.counters})
        return dict(sorted(out.items()))

    def counters(self) -> dict[str, int]:
        c = self.decoder.counters
        return {"frames_ok": c.frames_ok, "crc_errors": c.crc_errors,
                "cobs_errors": c.cobs_errors, "oversize": c.oversize,
                "format_errors": c.format_errors, "bad_version": c.bad_version,
                "unknown_type": c.unknown_type, "lost_frames": c.lost_frames,
                "seq_resets": c.seq_resets, "bytes": c.bytes,
                "scans_incomplete": self.assembler.incomplete, "orphans": self.orphans,
                "order_errors": self.order_errors, "undecodable": self.unknown}

    def cycle_times(self) -> list[int]:
        """The cycles' times on 64 bits. The hostlink carries the low 32 bits of the firmware's
        microsecond clock (it wraps every 71.6 min): a step back by more than 2^31 us is a wrap
        and adds 2^32; a smaller step back is a restart of the firmware and is kept as it is."""
        out: list[int] = []
        epoch = 0
        prev: int | None = None
        for c in self.cycles:
            t32 = int(c.ticks.t_us) & 0xFFFFFFFF
            if prev is not None and t32 < prev and prev - t32 > 1 << 31:
                epoch += 1
            prev = t32
            out.append((epoch << 32) + t32)
        return out

    def runlog(self, meta: dict[str, Any] | None = None) -> RunLog:
        cyc = [c for c in self.cycles]
        n = len(cyc)
        t64 = self.cycle_times()
        t = np.array(t64, dtype=np.int64)
        ticks = Ticks(t, np.array([c.ticks.left_raw for c in cyc], dtype=np.uint32),
                      np.array([c.ticks.right_raw for c in cyc], dtype=np.uint32))
        sc = [(tc, _Stamped(c.scan, _near(c.scan.t_us, tc)))
              for c, tc in zip(cyc, t64, strict=True) if c.scan is not None]
        nb = len(sc[0][1].range_mm) if sc else 0
        a0 = sc[0][1].start_angle_rad if sc else 0.0
        da = sc[0][1].increment_rad if sc else 0.0
        scans = Scans(
            t_us=np.array([s.t_us for _, s in sc], dtype=np.int64),
            arrive_us=np.array([tc for tc, _ in sc], dtype=np.int64),
            start_angle_rad=float(a0), increment_rad=float(da),
            range_mm=np.array([s.range_mm for _, s in sc], dtype=np.uint16).reshape(len(sc), nb),
            status=np.array([s.status for _, s in sc], dtype=np.uint8).reshape(len(sc), nb))
        if any((s.start_angle_rad, s.increment_rad) != (a0, da) or len(s.range_mm) != nb
               for _, s in sc):
            raise ValueError("captured scans differ in geometry; RunLog holds one geometry")
        hd = [(tc, _Stamped(c.heading, _near(c.heading.t_us, tc)))
              for c, tc in zip(cyc, t64, strict=True) if c.heading is not None]
        heads = Headings(np.array([h.t_us for _, h in hd], dtype=np.int64),
                         np.array([tc for tc, _ in hd], dtype=np.int64),
                         np.array([h.heading_rad for _, h in hd], dtype=np.float64),
                         np.array([h.var_rad2 for _, h in hd], dtype=np.float64))
        have = [c for c in cyc if c.pose is not None]
        t_of = {id(c): tc for c, tc in zip(cyc, t64, strict=True)}
        est = Poses(np.array([t_of[id(c)] for c in have], dtype=np.int64),
                    np.array([c.pose.x_m for c in have if c.pose]),
                    np.array([c.pose.y_m for c in have if c.pose]),
                    np.array([c.pose.theta_rad for c in have if c.pose]),
                    np.array([c.pose.covariance() for c in have if c.pose],
                             dtype=np.float64).reshape(-1, 3, 3))
        diags = [self._diag(c, tc) for c, tc in zip(cyc, t64, strict=True)]
        m: dict[str, Any] = dict(meta or {})
        m["firmware"] = {
            "params": self.named_params(),
            "param_results": {f"0x{i:04X}": r for i, r in sorted(self.param_results.items())
                              if r != 0},
            "param_list_complete": self.param_list_done,
            "status": self.last_status(),
            "status_t_us": self.status[-1].t_us if self.status else None,
            "status_messages": len(self.status),
            "log": [f"{tt} {lvl} {txt}" for tt, lvl, txt in self.logs],
            "hostlink": self.counters(),
            "cycles": n,
            "cycles_without_pose": n - len(have),
        }
        return RunLog(meta=m, ticks=ticks, scans=scans, headings=heads, estimate=est,
                      diagnostics=diags)

    def integ_state(self) -> int | None:
        """The integrity state of the last cycle that reported one (None: none did)."""
        for c in reversed(self.cycles):
            if c.integ is not None:
                return c.integ.state
        return None

    @staticmethod
    def _diag(c: _Cycle, t_us: int) -> dict[str, Any]:
        p = c.pose
        out: dict[str, Any] = {
            "t_us": int(t_us),
            "source": "hostlink",
            "pose": [p.x_m, p.y_m, p.theta_rad] if p else None,
            "P": p.covariance() if p else None,
            "segments": [[getattr(s, k) for k in _SEG_KEYS] for s in c.segments],
            "pairs": [[getattr(q, k) for k in _PAIR_KEYS] for q in c.pairs],
            "updates": [[getattr(u, k) for k in _UPD_KEYS] for u in c.updates],
            "scan_used": c.scan is not None,
            "heading_used": c.heading is not None,
        }
        g = c.integ
        if g is not None:
            out["flags"] = g.flags
            integ: dict[str, Any] = {k: getattr(g, k) for k in INTEG_KEYS}
            integ["best_pose"] = [g.best_x_m, g.best_y_m, g.best_theta_rad]
            out["integ"] = integ
            out["counters"] = {k: getattr(g, k) for k in INTEG_COUNTER_KEYS}
        return out


_SEG_KEYS = ("x1_m", "y1_m", "x2_m", "y2_m", "psi_rad", "rho_m", "cov_pp_rad2", "cov_pr_rad_m",
             "cov_rr_m2", "n_points", "first_beam", "last_beam")
_PAIR_KEYS = ("local_idx", "map_idx", "flags", "d_psi_rad", "d_rho_m", "overlap_m", "mahal2")
_UPD_KEYS = ("kind", "dim", "result", "innov0", "innov1", "s_aa", "s_ab", "s_bb", "nis",
             "test_ratio")
# The columns of a captured diagnostics["updates"] row: NOT those of a replay through the shared
# library (lineloc.localizer.UPDATE_FIELDS: kind, result, innov0, ...): index a row by name.
CAPTURE_UPDATE_KEYS = _UPD_KEYS
# diagnostics["integ"] (the names of lloc_loc_integ_t; best_pose is added as [x, y, theta])
INTEG_KEYS = ("state", "reasons", "reloc_status", "reloc_reason", "n_hyp", "bad_ms",
              "explained_share", "nis_mean", "best_score", "second_score", "reloc_ops")
# diagnostics["counters"] (lloc_loc_counters_t totals the INTEG carries)
INTEG_COUNTER_KEYS = ("lost", "degraded", "reloc_found", "reloc_refused", "poses_set")


def _near(t32: int, ref64: int) -> int:
    """The 64-bit time whose low 32 bits are t32, nearest to ref64 (within +-2^31 us): a stamp
    taken shortly before (or after) the cycle it belongs to, across a wrap of the 32-bit clock."""
    d = ((int(t32) - int(ref64) + (1 << 31)) % (1 << 32)) - (1 << 31)
    return int(ref64) + d


class _Stamped:
    """A captured message seen with its stamp on 64 bits (other fields unchanged)."""

    def __init__(self, msg: Any, t_us: int) -> None:
        self._msg = msg
        self.t_us = t_us

    def __getattr__(self, name: str) -> Any:
        return getattr(self._msg, name)


def capture_bytes(data: bytes, meta: dict[str, Any] | None = None) -> RunLog:
    cap = HostlinkCapture()
    cap.feed(data)
    return cap.runlog(meta)


# ---------------------------------------------------------------------- replay
def pose0_from_params(params: dict[str, int | float]) -> tuple[float, float, float] | None:
    """The start pose the firmware was configured with, from its parameter list
    (app.x0_m / app.y0_m / app.theta0_rad of firmware/drivers/src/params.c)."""
    found: dict[str, float] = {}
    for name, v in params.items():
        leaf = name.rsplit(".", 1)[-1].lower()
        for key, names in (("x", ("x0_m", "pose0_x_m")), ("y", ("y0_m", "pose0_y_m")),
                           ("theta", ("theta0_rad", "pose0_theta_rad"))):
            if leaf in names:
                found[key] = float(v)
    if all(k in found for k in ("x", "y", "theta")):
        return (found["x"], found["y"], found["theta"])
    return None


def replay(log: RunLog, core: Any = None, pose0: tuple[float, float, float] | None = None,
           params: dict[str, float] | None = None) -> Poses:
    """The captured inputs through the shared library with the captured configuration.

    Every cycle gets exactly the scan and heading the firmware reported for it: their
    `arrive_us` is that cycle's time, so lineloc.pipeline's schedule (the one every replay
    uses) assigns them to it. Parameters the host library does not know (driver/app ones) are
    left out; `loc.mode` selects the pipeline's mode. pose0: given, else from the captured
    parameters, else meta['pose0']."""
    from lineloc.core import load_core
    from lineloc.params import lookup
    from lineloc.pipeline import MODES, run_localizer

    core = core if core is not None else load_core()
    fw = log.meta.get("firmware", {})
    cfg = dict(fw.get("params", {})) if params is None else dict(params)
    names = set(core.param_names())
    use = {k: float(v) for k, v in cfg.items() if k in names}
    p0 = pose0 or pose0_from_params(cfg)
    if p0 is None:
        m0 = log.meta.get("pose0")
        if m0 is None:
            raise ValueError("no start pose: give pose0, or capture the firmware's pose0 params")
        p0 = (float(m0[0]), float(m0[1]), float(m0[2]))
    mode_of = {float(v): k for k, v in MODES.items()}
    mode = mode_of.get(use.pop("loc.mode", float(lookup("loc.mode", core).default)))
    if mode is None:
        raise ValueError("the captured loc.mode is not one of the localizer's modes")
    return run_localizer(log, mode, use, core=core, pose0=p0, keep_diagnostics=False).estimate
