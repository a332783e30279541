"""The demo's figures, like the paper's Figs. 6-10 (matplotlib, Agg, PNG).

Every number drawn comes from the C core (the localizer run, the extractor through
lineloc.lines, the chi-square quantiles of the NIS bounds) or from the simulator's ground truth;
nothing here computes an estimate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lineloc.logs.model import Poses  # noqa: E402
from lineloc.metrics import Errors  # noqa: E402

if TYPE_CHECKING:
    from lineloc.integrity import IntegSeries

COLORS = {"truth": "k", "odom": "tab:red", "lrf": "tab:blue", "lrf_camera": "tab:green"}


def _segments(
    ax: plt.Axes, segs: np.ndarray, color: str | None, label: str, lw: float = 2.2
) -> None:
    """Rows x1 y1 x2 y2 ... as lines; `color` None: one tab10 colour per segment. The label
    goes on the first only."""
    cmap = plt.get_cmap("tab10")
    for i, s in enumerate(np.asarray(segs)):
        ax.plot(
            [s[0], s[2]],
            [s[1], s[3]],
            "-",
            lw=lw,
            color=color if color is not None else cmap(i % 10),
            label=label if i == 0 else None,
        )


def _pair_links(ax: plt.Axes, pairs: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
    """A dotted line from the middle of each local segment to the middle of its map segment."""
    for i, (a, b) in enumerate(pairs):
        ax.plot(
            [(a[0] + a[2]) / 2, (b[0] + b[2]) / 2],
            [(a[1] + a[3]) / 2, (b[1] + b[3]) / 2],
            ":",
            color="k",
            lw=1.0,
            label="pair" if i == 0 else None,
        )


def _walls(ax: plt.Axes, walls: np.ndarray | None) -> None:
    if walls is not None:
        _segments(ax, walls, "0.55", "walls", lw=1.4)


def trajectories(
    path: Path,
    truth: Poses,
    runs: Mapping[str, Poses],
    labels: Mapping[str, str],
    walls: np.ndarray | None,
    title: str,
) -> Path:
    """Fig. 9: the true path and the estimated ones."""
    fig, ax = plt.subplots(figsize=(8, 6.5))
    _walls(ax, walls)
    ax.plot(truth.x_m, truth.y_m, "-", color=COLORS["truth"], lw=2.2, label="true path")
    for mode, est in runs.items():
        ax.plot(est.x_m, est.y_m, "-", color=COLORS.get(mode), lw=1.2, label=labels[mode])
    ax.plot(truth.x_m[:1], truth.y_m[:1], "ko", ms=6)
    return _finish_world_frame(fig, ax, path, title)


def deviation(
    path: Path, errs: Mapping[str, Errors], labels: Mapping[str, str], title: str
) -> Path:
    """Fig. 10: position and heading error against time, per configuration."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for mode, e in errs.items():
        a1.plot(e.t_s, 100.0 * e.pos_m, color=COLORS.get(mode), lw=1.1, label=labels[mode])
        a2.plot(e.t_s, np.rad2deg(e.heading_rad), color=COLORS.get(mode), lw=1.1)
    a1.set_yscale("log")
    a1.set_ylabel("position error [cm] (log)")
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    a1.set_title(title, fontsize=10)
    a2.set_ylabel("heading error [deg]")
    a2.set_xlabel("time [s]")
    a2.grid(alpha=0.3)
    return _save(fig, path)


def _scan_points(r_m: np.ndarray, start: float, inc: float) -> np.ndarray:
    ang = start + inc * np.arange(r_m.size)
    ok = r_m > 0
    return np.stack([r_m[ok] * np.cos(ang[ok]), r_m[ok] * np.sin(ang[ok])], axis=1)


def thresholds(
    path: Path,
    r_m: np.ndarray,
    start: float,
    inc: float,
    fixed: np.ndarray,
    dynamic: np.ndarray,
    titles: Sequence[str],
) -> Path:
    """Figs. 6-7: the same scan with the fixed and with the dynamic threshold (robot frame)."""
    pts = _scan_points(r_m, start, inc)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))
    for ax, segs, title in zip(axes, (fixed, dynamic), titles, strict=True):
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="0.6", label="beams")
        _segments(ax, segs, None, "segments")
        for s in np.asarray(segs):
            if len(segs) <= 16:
                ax.annotate(
                    f"{100 * s[12]:.1f}", ((s[0] + s[2]) / 2, (s[1] + s[3]) / 2), fontsize=7
                )
        ax.plot([0], [0], "k^", ms=8)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x robot [m]")
        ax.set_ylabel("y robot [m]")
        ax.grid(alpha=0.3)
    return _save(fig, path)


def to_robot(pose: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """World segments (x1 y1 x2 y2 rows) into the robot frame of `pose` (display only)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    w = np.asarray(walls, dtype=float).reshape(-1, 4)
    out = np.empty_like(w)
    for j in (0, 2):
        dx, dy = w[:, j] - pose[0], w[:, j + 1] - pose[1]
        out[:, j] = c * dx + s * dy
        out[:, j + 1] = -s * dx + c * dy
    return out


def matching(
    path: Path,
    pose: np.ndarray,
    map_world: np.ndarray,
    local: np.ndarray,
    pairs: np.ndarray,
    title: str,
) -> Path:
    """Fig. 8: map segments in the robot frame (blue), local segments (red), pairs joined."""
    g = to_robot(pose, map_world[:, :4])
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    _segments(ax, g, "tab:blue", "map (global) segments, robot frame", lw=3.0)
    _segments(ax, local, "tab:red", "local (extracted) segments", lw=1.8)
    links = []
    for p in np.asarray(pairs):
        li, mi = int(p[0]), int(p[1])
        if li < len(local) and mi < len(g):
            links.append((local[li], g[mi]))
    _pair_links(ax, links)
    return _finish_robot_frame(fig, ax, path, title)


# ---- lineloc plot: one log's figures ------------------------------------------------------


def chi2_bounds(dof: int, p: float = 0.95) -> tuple[float, float]:
    """The two-sided `p` interval of a chi-square variable with dof 1 or 2: the C core's own
    quantile (`lloc_chi2_quantile`, the one its gates use; double build) at (1 -+ p) / 2."""
    from lineloc.core import load_core

    if dof not in (1, 2):
        raise ValueError(f"chi2_bounds: dof {dof} (the core has 1 and 2)")
    core = load_core(double=True)
    return core.chi2_quantile(dof, (1.0 - p) / 2.0), core.chi2_quantile(dof, (1.0 + p) / 2.0)


def _cov_ellipse(
    ax: plt.Axes,
    xy: tuple[float, float],
    cov2: np.ndarray,
    n_sigma: float,
    scale: float,
    label: str | None,
) -> None:
    from matplotlib.patches import Ellipse

    c = 0.5 * (np.asarray(cov2, dtype=float) + np.asarray(cov2, dtype=float).T)
    w, v = np.linalg.eigh(c)
    w = np.clip(w, 0.0, None)
    ang = float(np.degrees(np.arctan2(v[1, 1], v[0, 1])))
    ax.add_patch(
        Ellipse(
            xy,
            width=2.0 * n_sigma * scale * float(np.sqrt(w[1])),
            height=2.0 * n_sigma * scale * float(np.sqrt(w[0])),
            angle=ang,
            fill=False,
            color="tab:orange",
            lw=0.9,
            label=label,
        )
    )


def trajectory_cov(
    path: Path,
    estimate: Poses,
    reference: Poses | None,
    walls: np.ndarray | None,
    title: str,
    *,
    every: int = 10,
    n_sigma: float = 3.0,
    scale: float = 1.0,
) -> Path:
    """The estimated path with its position covariance (an n_sigma ellipse every `every`-th
    pose, drawn `scale` times its size), the reference path and the walls."""
    fig, ax = plt.subplots(figsize=(8, 6.5))
    _walls(ax, walls)
    if reference is not None:
        ax.plot(reference.x_m, reference.y_m, "-", color="k", lw=2.0, label="reference")
    ax.plot(estimate.x_m, estimate.y_m, "-", color="tab:green", lw=1.2, label="estimate")
    if estimate.cov is not None:
        lab = f"{n_sigma:g}σ position ellipse" + (f" (×{scale:g})" if scale != 1 else "")
        first = True
        for k in range(0, len(estimate), max(1, every)):
            cov = estimate.cov[k, :2, :2]
            if not np.all(np.isfinite(cov)):
                continue
            _cov_ellipse(
                ax,
                (float(estimate.x_m[k]), float(estimate.y_m[k])),
                cov,
                n_sigma,
                scale,
                lab if first else None,
            )
            first = False
    ax.plot(estimate.x_m[:1], estimate.y_m[:1], "o", color="tab:green", ms=6)
    return _finish_world_frame(fig, ax, path, title)


STATE_COLORS = ("tab:green", "tab:orange", "tab:red")  # TRACKING, DEGRADED, LOST


def integ_strip(
    ax: plt.Axes, t_s: np.ndarray, series: IntegSeries, kidnap_t_s: float | None = None
) -> None:
    """The integrity state over time as a coloured strip (TRACKING / DEGRADED / LOST), the
    search's AMBIGUOUS hatched over it, a relocalization found as a black tick."""
    from lineloc.localizer import FLAG_RELOC_FOUND, INTEG_STATES, RELOC_AMBIGUOUS

    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    edges = np.append(t, t[-1] + step)  # cycle k covers [t_k, t_k+1)

    def spans(m: np.ndarray) -> list[tuple[float, float]]:
        b = np.concatenate([[False], m, [False]]).astype(np.int8)
        e = np.flatnonzero(np.diff(b))
        pairs = zip(e[::2], e[1::2], strict=True)
        return [(float(edges[a]), float(edges[z] - edges[a])) for a, z in pairs]

    for i, name in enumerate(INTEG_STATES):
        sp = spans(series.state == i)
        if sp:
            ax.broken_barh(sp, (0, 1), color=STATE_COLORS[i], lw=0, label=name)
    sp = spans(series.reloc_status == RELOC_AMBIGUOUS)
    if sp:
        ax.broken_barh(sp, (0, 1), facecolor="none", edgecolor="k", hatch="///", lw=0,
                       label="AMBIGUOUS")
    if series.flags is not None:
        for j, k in enumerate(np.flatnonzero(series.flags & FLAG_RELOC_FOUND)):
            ax.axvline(t[k], color="k", lw=1.5, label="relocalized" if j == 0 else None)
    if kidnap_t_s is not None:
        ax.axvline(kidnap_t_s, color="tab:purple", lw=1.5, ls="--", label="kidnap")
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.set_ylabel("integrity", fontsize=8)
    ax.legend(fontsize=7, loc="lower right", ncol=6, bbox_to_anchor=(1.0, 1.0), frameon=False)


def error_time(
    path: Path,
    t_s: np.ndarray,
    err: Errors,
    estimate: Poses,
    title: str,
    n_sigma: float = 3.0,
    integ: IntegSeries | None = None,
    kidnap_t_s: float | None = None,
) -> Path:
    """Error in x, y, heading against time with the filter's own ±n_sigma band; with `integ` a
    strip of the integrity state under it (and the band left out where the state is LOST: the
    covariance then only says "not to be used")."""
    n_ax = 3 if integ is None else 4
    ratios = [1.0, 1.0, 1.0] + ([0.3] if integ is not None else [])
    fig, axes = plt.subplots(
        n_ax, 1, figsize=(9, 7.5 + (1.0 if integ is not None else 0.0)), sharex=True,
        gridspec_kw={"height_ratios": ratios},
    )
    cov = estimate.cov
    lost = None
    if integ is not None and len(integ) == len(t_s):
        from lineloc.localizer import INTEG_LOST

        lost = integ.state == INTEG_LOST
    series = (
        (100.0 * err.dx_m, 0, 100.0, "x error [cm]"),
        (100.0 * err.dy_m, 1, 100.0, "y error [cm]"),
        (np.rad2deg(err.heading_rad), 2, float(np.rad2deg(1.0)), "heading error [deg]"),
    )
    for ax, (e, i, k, lab) in zip(axes[:3], series, strict=True):
        ax.plot(t_s, e, color="tab:green", lw=1.0, label="estimate − reference")
        if cov is not None:
            sd = k * np.sqrt(np.clip(cov[:, i, i], 0.0, None))
            if lost is not None:
                sd = np.where(lost, np.nan, sd)
            ax.fill_between(
                t_s,
                -n_sigma * sd,
                n_sigma * sd,
                color="tab:orange",
                alpha=0.25,
                lw=0,
                label=f"±{n_sigma:g}σ (filter)",
            )
        ax.axhline(0.0, color="0.4", lw=0.6)
        if kidnap_t_s is not None:
            ax.axvline(kidnap_t_s, color="tab:purple", lw=1.0, ls="--")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    if integ is not None:
        integ_strip(axes[3], t_s, integ, kidnap_t_s)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title(title, fontsize=10)
    axes[-1].set_xlabel("time [s] (log clock)")
    return _save(fig, path)


def integrity_time(
    path: Path, t_s: np.ndarray, series: IntegSeries, title: str,
    kidnap_t_s: float | None = None,
) -> Path:
    """The integrity record alone (also for a firmware capture without a reference): the state
    strip, the hypotheses of the search alive, and the search's status."""
    from lineloc.localizer import RELOC_STATUS

    fig, (a0, a1, a2) = plt.subplots(
        3, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [0.5, 1.0, 1.0]}
    )
    integ_strip(a0, t_s, series, kidnap_t_s)
    a1.step(t_s, series.n_hyp, where="post", color="tab:blue", lw=1.0)
    a1.set_ylabel("hypotheses alive")
    a1.grid(alpha=0.3)
    a2.step(t_s, series.reloc_status, where="post", color="k", lw=1.0)
    a2.set_yticks(range(len(RELOC_STATUS)))
    a2.set_yticklabels(RELOC_STATUS, fontsize=7)
    a2.set_ylabel("search")
    a2.grid(alpha=0.3)
    a2.set_xlabel("time [s] (log clock)")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def scan_diagnostics(
    path: Path,
    beams_robot: np.ndarray,
    segments: np.ndarray,
    pairs: np.ndarray,
    walls_robot: np.ndarray | None,
    title: str,
) -> Path:
    """One cycle in the robot frame: the beams, the extracted segments (numbered), the map
    segments they were paired with (pair rows' g1/g2) and the links between them."""
    fig, ax = plt.subplots(figsize=(8, 7))
    if walls_robot is not None and len(walls_robot):
        _segments(ax, walls_robot, "0.8", "walls (reference, at the estimated pose)", lw=4.0)
    if len(beams_robot):
        ax.plot(beams_robot[:, 0], beams_robot[:, 1], ".", ms=2, color="0.45", label="beams")
    segs = np.asarray(segments, dtype=float)
    if segs.size == 0:
        segs = segs.reshape(0, 4)
    _segments(ax, segs, "tab:red", "extracted segments", lw=2.0)
    for i, s in enumerate(segs):
        ax.annotate(str(i), ((s[0] + s[2]) / 2, (s[1] + s[3]) / 2), fontsize=8, color="tab:red")
    from lineloc.localizer import PAIR_FIELDS

    gi = PAIR_FIELDS.index("g1x")
    li = PAIR_FIELDS.index("local_idx")
    rows = np.asarray(pairs).reshape(-1, len(PAIR_FIELDS))
    _segments(ax, rows[:, gi : gi + 4], "tab:blue", "paired map segments", lw=1.4)
    links = []
    for p in rows:
        j = int(p[li])
        if 0 <= j < len(segs):
            links.append((segs[j], p[gi : gi + 4]))
    _pair_links(ax, links)
    return _finish_robot_frame(fig, ax, path, title)


def nis_time(
    path: Path,
    series: Sequence[tuple[str, int, np.ndarray, np.ndarray, np.ndarray]],
    title: str,
    p: float = 0.95,
) -> Path:
    """NIS of each update kind against time: (label, dof, t_s, nis, fused) per panel, with the
    two-sided `p` chi-square interval, the dof line (the mean of a consistent filter) and a
    running mean over 25 updates."""
    fig, axes = plt.subplots(
        len(series), 1, figsize=(9, 3.2 * len(series) + 0.6), sharex=True, squeeze=False
    )
    for ax, (label, dof, t, nis, fused) in zip(axes[:, 0], series, strict=True):
        lo, hi = chi2_bounds(dof, p)
        t = np.asarray(t, dtype=float)
        nis = np.asarray(nis, dtype=float)
        ok = np.asarray(fused, dtype=bool)
        pos = np.clip(nis, 1e-6, None)
        ax.semilogy(t[ok], pos[ok], ".", ms=2.5, color="tab:blue", label="fused")
        if np.any(~ok):
            ax.semilogy(t[~ok], pos[~ok], "x", ms=4, color="tab:red", label="rejected (gate)")
        for j, v in enumerate((lo, hi)):
            ax.axhline(
                v,
                color="tab:orange",
                lw=1.0,
                ls="--",
                label=f"{100 * p:g} % interval" if j == 0 else None,
            )
        ax.axhline(dof, color="k", lw=0.8, ls=":", label=f"E[χ²({dof})] = {dof}")
        n_ok = int(np.count_nonzero(ok))
        inside = np.mean((nis[ok] >= lo) & (nis[ok] <= hi)) if n_ok else float("nan")
        mean = float(np.mean(nis[ok])) if n_ok else float("nan")
        if n_ok >= 25:
            w = np.ones(25) / 25.0
            rm = np.convolve(nis[ok], w, mode="valid")
            ax.semilogy(
                t[ok][24:],
                np.clip(rm, 1e-6, None),
                "-",
                color="tab:green",
                lw=1.2,
                label="running mean (25)",
            )
        ax.set_ylabel(f"NIS, {label}")
        ax.set_title(
            f"{label}: {n_ok} fused, mean NIS {mean:.2f} (dof {dof}); "
            f"{100 * inside:.1f} % inside the {100 * p:g} % interval [{lo:.3g}, {hi:.3g}]",
            fontsize=9,
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="lower right")
    axes[0, 0].text(0.0, 1.18, title, transform=axes[0, 0].transAxes, fontsize=10)
    axes[-1, 0].set_xlabel("time [s] (log clock)")
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    """Lay out, write the PNG, close."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _finish_robot_frame(fig: Any, ax: Any, path: Path, title: str) -> Path:
    """The robot at the origin, equal axes in the robot frame, title, legend; save and close."""
    ax.plot([0], [0], "k^", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x robot [m]")
    ax.set_ylabel("y robot [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def _finish_world_frame(fig: Any, ax: Any, path: Path, title: str) -> Path:
    """Equal axes in the world frame, title, legend; save and close."""
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)
