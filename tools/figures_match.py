#!/usr/bin/env python3
"""Figures for docs/match.md, computed by the C core through host/lineloc/match.py.

match_pairs.png  like the paper's Fig. 8: transformed global segments (blue) and local segments
                 (red) in the robot frame, with the pairs, in a simulated 6 m x 4 m room.
match_sweep.png  share of visible walls paired correctly (and wrongly) against the heading
                 error, for several overlap thresholds T: why the default T is what it is.

Usage: LINELOC_LIB_DIR=build/match/lib .venv/bin/python tools/figures_match.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
from lineloc.match import Matcher  # noqa: E402

ROOM = [(0, 0, 6, 0), (6, 0, 6, 4), (6, 4, 0, 4), (0, 4, 0, 0)]


def to_robot(pose: np.ndarray, p: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = p - pose[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def scan_room(
    mt: Matcher, rng: np.random.Generator, truth: np.ndarray, sigma: float
) -> tuple[list[np.ndarray], list[int]]:
    """Visible walls (180 deg in front), clipped, cut up to 30 % at each end, noisy end points."""
    segs, truth_idx = [], []
    for w, (x1, y1, x2, y2) in enumerate(ROOM):
        a = to_robot(truth, np.array([x1, y1], float))
        b = to_robot(truth, np.array([x2, y2], float))
        xmin = 0.05
        if a[0] < xmin and b[0] < xmin:
            continue
        if a[0] < xmin or b[0] < xmin:
            t = (xmin - a[0]) / (b[0] - a[0])
            c = a + t * (b - a)
            if a[0] < xmin:
                a = c
            else:
                b = c
        length = float(np.hypot(*(b - a)))
        c1, c2 = rng.uniform(0, 0.3, 2)
        if (1 - c1 - c2) * length < 0.5:
            continue
        u = (b - a) / length
        n = np.array([-u[1], u[0]])
        p1 = a + c1 * length * u + sigma * rng.normal() * n
        p2 = b - c2 * length * u + sigma * rng.normal() * n
        segs.append(mt.segment(p1, p2, sigma))
        truth_idx.append(w)
    return segs, truth_idx


def map_rows(mt: Matcher, sigma_m: float = 0.01) -> np.ndarray:
    return np.array([mt.segment(r[:2], r[2:], sigma_m) for r in np.array(ROOM, float)])


def fig_pairs(mt: Matcher, out: Path) -> None:
    rng = np.random.default_rng(8)
    truth = np.array([2.2, 1.4, 0.45])
    est = truth + np.array([0.12, -0.08, np.deg2rad(6.0)])
    gm = map_rows(mt)
    local, _ = scan_room(mt, rng, truth, 0.005)
    # clutter: a box edge in the room, not in the map
    local.append(mt.segment(np.array([1.6, 0.9]), np.array([1.9, 1.5]), 0.005))
    pairs, stats = mt.run(gm, est, local)
    fig, ax = plt.subplots(figsize=(7, 5.5))
    for j, g in enumerate(gm):
        t = mt.transform_points(est, g)
        ax.plot(t[[0, 2]], t[[1, 3]], "b-", lw=2.0, label="transformed global" if j == 0 else None)
        ax.annotate(f"G{j + 1}", (0.5 * (t[0] + t[2]), 0.5 * (t[1] + t[3])), color="b",
                    xytext=(6, 6), textcoords="offset points")
    for i, s in enumerate(local):
        ax.plot([s[0], s[2]], [s[1], s[3]], "r-", lw=3.0, alpha=0.8,
                label="local" if i == 0 else None)
        ax.annotate(f"L{i + 1}", (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3])), color="r",
                    xytext=(-18, -14), textcoords="offset points")
    for p in pairs:
        s = local[p.local_idx]
        g = p.g_robot
        ms = np.array([0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3])])
        mg = np.array([0.5 * (g[0] + g[2]), 0.5 * (g[1] + g[3])])
        ax.plot([ms[0], mg[0]], [ms[1], mg[1]], "-", color="limegreen", lw=2.5,
                label="pair" if p is pairs[0] else None)
    ax.plot(0, 0, "k^", ms=10, label="robot (estimate)")
    text = ", ".join(f"(L{p.local_idx + 1}, G{p.map_idx + 1})" for p in pairs)
    ax.set_title(f"pairs: {text}\npose error 12/8 cm, 6 deg; unmatched local: "
                 f"{stats['no_candidate']}", fontsize=10)
    ax.set_xlabel("x robot [m]")
    ax.set_ylabel("y robot [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "match_pairs.png", dpi=110)
    plt.close(fig)
    print(f"match_pairs.png: {text}; stats {stats}")


def fig_sweep(mt: Matcher, out: Path, trials: int = 400) -> None:
    gm = map_rows(mt)
    head_deg = np.arange(0.0, 16.0, 2.0)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for T in (0.5, 1.0, 1.5, 2.5):
        ok_rate, bad_rate = [], []
        for hd in head_deg:
            rng = np.random.default_rng(1)
            n_vis = n_ok = n_bad = 0
            for _ in range(trials):
                truth = np.array([rng.uniform(0.8, 5.2), rng.uniform(0.8, 3.2),
                                  rng.uniform(-np.pi, np.pi)])
                local, widx = scan_room(mt, rng, truth, 0.005)
                d = rng.uniform(-np.pi, np.pi)
                er = 0.2 * np.sqrt(rng.uniform())
                est = truth + np.array([er * np.cos(d), er * np.sin(d),
                                        np.deg2rad(hd) * rng.choice([-1.0, 1.0])])
                pairs, _ = mt.run(gm, est, local, cfg={"overlap_t_m": T,
                                                       "t_psi_rad2": np.deg2rad(18.0) ** 2})
                n_vis += len(local)
                for p in pairs:
                    if p.map_idx == widx[p.local_idx]:
                        n_ok += 1
                    else:
                        n_bad += 1
            ok_rate.append(n_ok / max(n_vis, 1))
            bad_rate.append(n_bad / max(n_vis, 1))
        line, = ax.plot(head_deg, ok_rate, "o-", label=f"T = {T} m: correct")
        if max(bad_rate) > 0:
            ax.plot(head_deg, bad_rate, "x--", color=line.get_color(), label=f"T = {T} m: wrong")
        ok_s, bad_s = np.round(ok_rate, 3).tolist(), np.round(bad_rate, 4).tolist()
        print(f"T={T}: correct {ok_s} wrong {bad_s}")
    ax.set_xlabel("heading error [deg] (position error up to 20 cm)")
    ax.set_ylabel("share of visible walls")
    ax.set_title("6 m x 4 m room, T_psi = (18 deg)^2 for the sweep, T_rho = (0.3 m)^2")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "match_sweep.png", dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    ap.add_argument("--trials", type=int, default=400)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    mt = Matcher()
    fig_pairs(mt, args.out)
    fig_sweep(mt, args.out, args.trials)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
