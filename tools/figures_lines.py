"""Figures for docs/lines.md (like the paper's Figs. 6-7): segments from the C extractor with a
fixed and with the dynamic threshold, on a real MIT CSAIL scan and on a simulated room.

    make figures        (or: LINELOC_LIB_DIR=build/lib .venv/bin/python tools/figures_lines.py)
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lineloc.datasets import default_data_dir, read_clf  # noqa: E402
from lineloc.lines import ALGO_LSQ, ALGO_SPLIT_MERGE, Extraction, LineExtractor  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "figures"
CSAIL_SCAN = 1200  # a corridor junction with doors and clutter


def room_scan(seed: int = 1, sigma_m: float = 0.01) -> tuple[np.ndarray, float, float]:
    """Ray-cast the paper's kind of room (6 m x 4 m, a cabinet) from a turned robot, 361 beams."""
    walls = np.array(
        [
            [-2.0, -1.5, 4.0, -1.5],
            [4.0, -1.5, 4.0, 2.5],
            [4.0, 2.5, -2.0, 2.5],
            [1.5, 2.5, 1.5, 2.0],
            [1.5, 2.0, 2.5, 2.0],
            [2.5, 2.0, 2.5, 2.5],
        ]
    )
    a = np.deg2rad(25.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    p1 = walls[:, :2] @ rot.T
    p2 = walls[:, 2:] @ rot.T
    start, inc = -np.pi / 2, np.pi / 360
    ang = start + inc * np.arange(361)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    e = p2 - p1
    rng = np.random.default_rng(seed)
    r = np.full(361, np.inf)
    for j in range(len(walls)):
        den = d[:, 0] * e[j, 1] - d[:, 1] * e[j, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p1[j, 0] * e[j, 1] - p1[j, 1] * e[j, 0]) / den
            s = (p1[j, 0] * d[:, 1] - p1[j, 1] * d[:, 0]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        r = np.where(ok & (t < r), t, r)
    r = r + sigma_m * rng.standard_normal(361)
    r[~np.isfinite(r)] = 0.0
    return r, start, inc


def draw(
    ax: plt.Axes, r: np.ndarray, start: float, inc: float, res: Extraction, title: str
) -> None:
    ang = start + inc * np.arange(r.size)
    ok = (r > 0) & (r < 30)
    ax.plot(r[ok] * np.cos(ang[ok]), r[ok] * np.sin(ang[ok]), ".", ms=2, color="0.6", label="beams")
    cmap = plt.get_cmap("tab10")
    for i, s in enumerate(res.segments):
        ax.plot([s[0], s[2]], [s[1], s[3]], "-", lw=2.2, color=cmap(i % 10))
        if res.segments.shape[0] <= 14:
            ax.annotate(
                f"{100 * s[12]:.1f}",
                ((s[0] + s[2]) / 2, (s[1] + s[3]) / 2),
                fontsize=7,
                color=cmap(i % 10),
            )
    ax.plot([0], [0], "k^", ms=8)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x robot [m]")
    ax.set_ylabel("y robot [m]")
    ax.grid(alpha=0.3)


def panel(
    name: str, r: np.ndarray, status: np.ndarray | None, start: float, inc: float, what: str
) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    variants = [
        ("paper LSQ, fixed disT = 5 cm", dict(algorithm=ALGO_LSQ, dynamic_threshold=0.0)),
        (
            "paper LSQ, dynamic threshold (disTmax 10 cm)",
            dict(algorithm=ALGO_LSQ, dynamic_threshold=1.0),
        ),
        ("split-and-merge, 5 cm", dict(algorithm=ALGO_SPLIT_MERGE)),
    ]
    for ax, (label, params) in zip(axes, variants, strict=True):
        res = LineExtractor(**params).extract(r, start, inc, status)
        draw(
            ax,
            r,
            start,
            inc,
            res,
            f"{what}: {label}\n{len(res.segments)} segments (labels: threshold in cm)",
        )
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / name, dpi=110)
    plt.close(fig)
    print(f"wrote {OUT / name}")


def main() -> int:
    r, start, inc = room_scan()
    panel("lines_room.png", r, None, start, inc, "simulated room, sigma 10 mm")
    clf = default_data_dir() / "mit_csail" / "mit-csail.clf"
    if not clf.is_file():
        print(f"skipping the CSAIL figure: {clf} not found", file=sys.stderr)
        return 0
    for s in read_clf(clf):
        if s.index == CSAIL_SCAN:
            panel(
                "lines_csail.png",
                s.ranges_m,
                s.status,
                s.start_angle_rad,
                s.increment_rad,
                f"MIT CSAIL scan {s.index}",
            )
            break
    return 0


if __name__ == "__main__":
    sys.exit(main())
