"""Line-extractor settings compared by what they do (docs/lines.md, "Choosing the defaults").

    LINELOC_LIB_DIR=build/lib .venv/bin/python tools/eval_lines.py sim [--worlds ...] [--seeds 1-5]
        [--sensors realistic ideal] [--modes odom lrf lrf_camera] [--sets NAME ...]
    LINELOC_LIB_DIR=build/lib .venv/bin/python tools/eval_lines.py csail [--sets NAME ...]
    LINELOC_LIB_DIR=build/lib .venv/bin/python tools/eval_lines.py truth [--worlds ...] [--sets ...]

`sim`: the simulator's runs (lineloc.sim.simulate) through the C localizer (pipeline.run_localizer)
with each named parameter set (SETS, overrides of the lines.* parameters on top of the library's
defaults); position / heading RMSE against the truth (lineloc.metrics.errors) and the accepted
line updates per cycle, one row per set, world and sensor kind (mean over the seeds; the worst
seed's position RMSE in brackets).

`csail`: the 1988 MIT CSAIL scans (../shared/data/mit_csail, read_clf) through the C extractor
with each set: segments per scan, points per segment, and line stability between consecutive
scans: each segment of scan k+1 is looked for among the segments of scan k carried into its frame
by the logged wheel odometry (|dpsi| < 0.05 rad, |drho| < 0.10 m, overlapping along the line);
"found" is the share of segments found, and the RMS dpsi / drho of the pairs say how steady a
wall's line is from one scan to the next (odometry error included, the same for every set).

`truth`: every scan of an ideal run (seed 1: no noise, no bias, no motion during a scan; ranges in
whole mm) through the C extractor; each segment against the nearest true wall in the sensor frame
at the scan's time (|dpsi| < 0.2 rad, |drho| < 0.2 m): per segment length, the count, the worst
and RMS |dpsi|, the median claimed sigma_psi and the worst |dpsi| / sigma_psi. Works with a
library older than lloc_host_lines_extract_moving too (then only the defaults: --sets default).
Prints markdown tables.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable

import numpy as np

from lineloc.core import load_core
from lineloc.datasets import default_data_dir, read_clf
from lineloc.lines import SEG_FIELDS, LineExtractor

# The library defaults stand for "default"; every other set says what it changes.
SETS: dict[str, dict[str, float]] = {
    "default": {},
    # one change from the defaults each
    "fixed": {"lines.dynamic_threshold": 0.0, "lines.algorithm": 0.0},
    "dynamic": {"lines.dynamic_threshold": 1.0, "lines.algorithm": 0.0},
    "dynamic-paper": {  # the paper's rule as written: the threshold is d_N2 itself
        "lines.dynamic_threshold": 1.0,
        "lines.algorithm": 0.0,
        "lines.dyn_scale": 1.0,
        "lines.dist_thresh_min_m": 0.0,
    },
    "split-merge": {"lines.algorithm": 1.0},
    "len0": {"lines.min_length_m": 0.0},
    "len0.2": {"lines.min_length_m": 0.2},
    "len0.5": {"lines.min_length_m": 0.5},
    "bias0": {"lines.sigma_bias_m": 0.0},
    "bias0.01": {"lines.sigma_bias_m": 0.01},
    "bias0.035": {"lines.sigma_bias_m": 0.035},
    "refine0": {"lines.refine_ends": 0.0},
    # what the extractor's own additions of this change were, all off (end trimming is not a
    # parameter: compare with a library built before it, see docs/lines.md)
    "no-len-no-bias": {"lines.min_length_m": 0.0, "lines.sigma_bias_m": 0.0},
}


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(v) for v in text.split(",")]


def _fused_lines_per_cycle(res: object) -> float:
    from lineloc.localizer import UPDATE_FIELDS

    ki, ri = UPDATE_FIELDS.index("kind"), UPDATE_FIELDS.index("result")
    n = 0
    diags = res.diagnostics  # type: ignore[attr-defined]
    for d in diags:
        for u in d["updates"]:
            n += int(u[ri]) == 0 and int(u[ki]) == 1  # LLOC_MEAS_LINE (ekf.h), fused
    return n / max(len(diags), 1)


def run_sim(worlds: Iterable[str], seeds: list[int], sensors: Iterable[str], modes: Iterable[str],
            sets: Iterable[str]) -> None:
    from lineloc.metrics import errors
    from lineloc.pipeline import run_localizer
    from lineloc.sim import SimConfig, simulate

    core = load_core()
    print(f"core: {core.path}\n")
    print("| set | world | sensors | mode | pos RMSE cm (worst seed) | heading RMSE deg "
          "| lines/cycle |")
    print("|---|---|---|---|---|---|---|")
    for world in worlds:
        for sensor in sensors:
            logs = [simulate(world, SimConfig(seed=s, ideal=sensor == "ideal")) for s in seeds]
            for mode in modes:
                for name in sets:
                    pos, head, lpc = [], [], []
                    for lg in logs:
                        res = run_localizer(lg, mode, SETS[name], core=core)
                        assert lg.truth is not None
                        s = errors(res.estimate, lg.truth).summary()
                        pos.append(100 * s["pos_rmse_m"])
                        head.append(float(np.rad2deg(s["heading_rmse_rad"])))
                        lpc.append(_fused_lines_per_cycle(res))
                    print(f"| {name} | {world} | {sensor} | {mode} | "
                          f"{np.mean(pos):.2f} ({np.max(pos):.2f}) | "
                          f"{np.mean(head):.3f} | {np.mean(lpc):.2f} |")
                    sys.stdout.flush()


def _to_frame(seg: np.ndarray, d: tuple[float, float, float]) -> np.ndarray:
    """(psi, rho, x1, y1, x2, y2) of segments of frame k expressed in frame k+1, which is frame k
    moved by d = (dx, dy, dth) (given in frame k)."""
    ip, ir = SEG_FIELDS.index("psi"), SEG_FIELDS.index("rho")
    dx, dy, dth = d
    psi = seg[:, ip] - dth
    rho = seg[:, ir] - (dx * np.cos(seg[:, ip]) + dy * np.sin(seg[:, ip]))
    flip = rho < 0
    psi = np.where(flip, psi + np.pi, psi)
    rho = np.abs(rho)
    c, s = np.cos(dth), np.sin(dth)
    pts = []
    for a, b in ((0, 1), (2, 3)):
        x, y = seg[:, a] - dx, seg[:, b] - dy
        pts += [c * x + s * y, -s * x + c * y]
    return np.column_stack([(psi + np.pi) % (2 * np.pi) - np.pi, rho, *pts])


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Do two segments (x1 y1 x2 y2) overlap when projected on b's direction?"""
    d = b[2:4] - b[0:2]
    n = np.hypot(*d)
    if n == 0:
        return False
    u = d / n
    pa = sorted([float(u @ (a[0:2] - b[0:2])), float(u @ (a[2:4] - b[0:2]))])
    return pa[1] > 0.0 and pa[0] < n


def run_csail(sets: Iterable[str]) -> None:
    clf = default_data_dir() / "mit_csail" / "mit-csail.clf"
    scans = list(read_clf(clf))
    core = load_core()
    print(f"core: {core.path}; {len(scans)} scans of {clf.name}\n")
    print("| set | segments/scan | points/segment | found in previous scan | RMS dpsi mrad "
          "| RMS drho mm |")
    print("|---|---|---|---|---|---|")
    ip, ir = SEG_FIELDS.index("psi"), SEG_FIELDS.index("rho")
    for name in sets:
        ex = LineExtractor(core)
        for k, v in SETS[name].items():
            ex.set_param(k, v)
        prev = None
        prev_odom = None
        n_seg = n_pts = n_look = n_found = 0
        dpsi: list[float] = []
        drho: list[float] = []
        for sc in scans:
            seg = ex.extract(sc.ranges_m, sc.start_angle_rad, sc.increment_rad, sc.status).segments
            n_seg += len(seg)
            n_pts += int(seg[:, SEG_FIELDS.index("n_points")].sum()) if len(seg) else 0
            if prev is not None and prev_odom is not None and len(seg):
                ox, oy, ot = prev_odom
                gx, gy = sc.odom[0] - ox, sc.odom[1] - oy
                d = (np.cos(ot) * gx + np.sin(ot) * gy, -np.sin(ot) * gx + np.cos(ot) * gy,
                     float((sc.odom[2] - ot + np.pi) % (2 * np.pi) - np.pi))
                old = _to_frame(prev, d) if len(prev) else np.zeros((0, 6))
                for sg in seg:
                    n_look += 1
                    if not len(old):
                        continue
                    dp = np.abs((sg[ip] - old[:, 0] + np.pi) % (2 * np.pi) - np.pi)
                    dr = np.abs(sg[ir] - old[:, 1])
                    near = np.flatnonzero((dp < 0.05) & (dr < 0.10))
                    cand = [int(k) for k in near if _overlap(old[k, 2:6], sg[0:4])]
                    if cand:
                        best = min(cand, key=lambda j: dp[j] / 0.05 + dr[j] / 0.10)
                        n_found += 1
                        dpsi.append(float(dp[best]))
                        drho.append(float(dr[best]))
            prev, prev_odom = seg, sc.odom
        rms_psi = 1e3 * np.sqrt(np.mean(np.square(dpsi)))
        rms_rho = 1e3 * np.sqrt(np.mean(np.square(drho)))
        print(f"| {name} | {n_seg / len(scans):.2f} | {n_pts / max(n_seg, 1):.1f} | "
              f"{100 * n_found / max(n_look, 1):.1f} % | {rms_psi:.1f} | {rms_rho:.1f} |")
        sys.stdout.flush()


class _OldExtractor:
    """lloc_host_lines_extract of a library that predates LineExtractor's bindings."""

    def __init__(self, core: object) -> None:
        import ctypes

        lib = core.lib  # type: ignore[attr-defined]
        lib.lloc_host_lines_size.restype = ctypes.c_size_t
        lib.lloc_host_lines_seg_width.restype = ctypes.c_int
        self.lib = lib
        self.ct = ctypes
        self.buf = ctypes.create_string_buffer(int(lib.lloc_host_lines_size()))
        lib.lloc_host_lines_defaults(self.buf)
        self.width = int(lib.lloc_host_lines_seg_width())

    def segments(self, r: np.ndarray, start: float, inc: float, status: np.ndarray) -> np.ndarray:
        ct = self.ct
        pd = ct.POINTER(ct.c_double)
        r = np.ascontiguousarray(r, dtype=np.float64)
        st = np.ascontiguousarray(status, dtype=np.uint8)
        out = np.zeros((256, self.width))
        n = ct.c_int()
        self.lib.lloc_host_lines_extract(
            self.buf, ct.c_int(r.size), ct.c_double(start), ct.c_double(inc), r.ctypes.data_as(pd),
            st.ctypes.data_as(ct.POINTER(ct.c_uint8)), out.ctypes.data_as(pd), ct.c_int(256),
            ct.byref(n), None)
        return out[: n.value]


def _walls_in(pose: tuple[float, float, float], segs: np.ndarray) -> np.ndarray:
    """World walls -> (psi, rho) in the frame of pose (rho >= 0)."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    p1 = np.column_stack([c * (segs[:, 0] - x) + s * (segs[:, 1] - y),
                          -s * (segs[:, 0] - x) + c * (segs[:, 1] - y)])
    p2 = np.column_stack([c * (segs[:, 2] - x) + s * (segs[:, 3] - y),
                          -s * (segs[:, 2] - x) + c * (segs[:, 3] - y)])
    d = p2 - p1
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    r = np.einsum("ij,ij->i", n, p1)
    n = np.where((r < 0)[:, None], -n, n)
    return np.column_stack([np.arctan2(n[:, 1], n[:, 0]), np.abs(r)])


def run_truth(worlds: Iterable[str], sets: Iterable[str]) -> None:
    from lineloc.sim import SimConfig, simulate
    from lineloc.sim.worlds import get_world

    core = load_core()
    new = hasattr(core.lib, "lloc_host_lines_extract_moving")
    print(f"core: {core.path}\n")
    print("| set | world | length m | segments | max dpsi mrad | RMS dpsi mrad "
          "| median sigma_psi mrad | max dpsi/sigma |")
    print("|---|---|---|---|---|---|---|---|")
    ip, ir = SEG_FIELDS.index("psi"), SEG_FIELDS.index("rho")
    bins = [(0.0, 0.3), (0.3, 0.5), (0.5, 1.0), (1.0, 100.0)]
    for world in worlds:
        log = simulate(world, SimConfig(seed=1, ideal=True))
        walls = get_world(world).segments
        tr = log.truth
        assert tr is not None
        th_u = np.unwrap(tr.theta_rad)
        for name in sets:
            if new:
                ex = LineExtractor(core)
                for k, v in SETS[name].items():
                    ex.set_param(k, v)
            elif name != "default":
                raise SystemExit("this library predates the parameter sets: --sets default only")
            rows = []
            sc = log.scans
            for i in range(len(sc.t_us)):
                t = sc.t_us[i]
                pose = (float(np.interp(t, tr.t_us, tr.x_m)), float(np.interp(t, tr.t_us, tr.y_m)),
                        float(np.interp(t, tr.t_us, th_u)))
                r = sc.range_mm[i] / 1000.0
                seg = (ex.extract(r, sc.start_angle_rad, sc.increment_rad, sc.status[i]).segments
                       if new else _OldExtractor(core).segments(r, sc.start_angle_rad,
                                                                sc.increment_rad, sc.status[i]))
                wl = _walls_in(pose, walls)
                for sg in seg:
                    dp = (sg[ip] - wl[:, 0] + np.pi) % (2 * np.pi) - np.pi
                    dr = sg[ir] - wl[:, 1]
                    j = int(np.argmin(np.abs(dp) + np.abs(dr)))
                    if abs(dp[j]) < 0.2 and abs(dr[j]) < 0.2:
                        length = float(np.hypot(sg[2] - sg[0], sg[3] - sg[1]))
                        rows.append((length, abs(float(dp[j])), float(np.sqrt(sg[6]))))
            a = np.array(rows)
            for lo, hi in bins:
                q = (a[:, 0] >= lo) & (a[:, 0] < hi)
                if not q.any():
                    continue
                e, sg_ = a[q, 1], a[q, 2]
                label = f"{lo:g}-{hi:g}" if hi < 100 else f">= {lo:g}"
                print(f"| {name} | {world} | {label} | {int(q.sum())} | {1e3 * e.max():.1f} | "
                      f"{1e3 * np.sqrt(np.mean(e**2)):.1f} | {1e3 * np.median(sg_):.1f} | "
                      f"{np.max(e / sg_):.1f} |")
            sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("sim")
    s.add_argument("--worlds", nargs="+", default=["paper_room", "l_corridor", "pillar_room"])
    s.add_argument("--seeds", default="1-5")
    s.add_argument("--sensors", nargs="+", default=["realistic"], choices=["realistic", "ideal"])
    s.add_argument("--modes", nargs="+", default=["lrf_camera"],
                   choices=["odom", "lrf", "lrf_camera"])
    s.add_argument("--sets", nargs="+", default=["default"], choices=sorted(SETS))
    c = sub.add_parser("csail")
    c.add_argument("--sets", nargs="+", default=["default"], choices=sorted(SETS))
    t = sub.add_parser("truth")
    t.add_argument("--worlds", nargs="+", default=["paper_room", "l_corridor", "pillar_room"])
    t.add_argument("--sets", nargs="+", default=["default"], choices=sorted(SETS))
    a = ap.parse_args(argv)
    if a.what == "sim":
        run_sim(a.worlds, _seeds(a.seeds), a.sensors, a.modes, a.sets)
    elif a.what == "csail":
        run_csail(a.sets)
    else:
        run_truth(a.worlds, a.sets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
