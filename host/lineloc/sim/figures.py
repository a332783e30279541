"""Figure of the simulator's worlds for docs/sim.md (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_worlds(path: str | Path, seed: int = 1) -> Path:
    """Each world's walls, its default trajectory (ground truth), the people's paths and one
    scan's points (with the people where that scan saw them)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from lineloc.sim.scenario import SimConfig, simulate_detailed
    from lineloc.sim.worlds import WORLDS

    ncol = 2
    nrow = (len(WORLDS) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(14, 5.2 * nrow), squeeze=False)
    for ax, name in zip(axes.ravel(), WORLDS, strict=False):
        res = simulate_detailed(name, SimConfig(seed=seed))
        log = res.log
        assert log.map_segments is not None and log.truth is not None
        for x1, y1, x2, y2 in res.map_true:
            ax.plot([x1, x2], [y1, y2], "k-", lw=1.6)
        tr = log.truth
        ax.plot(tr.x_m, tr.y_m, "-", color="tab:blue", lw=1.0, label="trajectory (truth)")
        ax.plot(tr.x_m[0], tr.y_m[0], "o", color="tab:blue")
        for i in range(res.people.count):
            ax.plot(res.people.xy_m[i, :, 0], res.people.xy_m[i, :, 1], "-", color="0.6",
                    lw=0.6, label="people's paths" if i == 0 else None)
        j = 150  # one scan, drawn from the pose of the cycle it is used in
        k = j + 1
        ok = log.scans.status[j] == 0
        a = log.scans.start_angle_rad + log.scans.increment_rad * np.arange(log.scans.n_beams)
        r = log.scans.range_mm[j] / 1000.0
        th = tr.theta_rad[k] + a
        ax.plot(tr.x_m[k] + r[ok] * np.cos(th[ok]), tr.y_m[k] + r[ok] * np.sin(th[ok]), ".",
                ms=2, color="tab:red", label=f"scan {j} (LMS 221 points)")
        for x, y in res.people.positions_at(int(log.scans.t_us[j])):
            ax.add_patch(Circle((x, y), res.people.radius_m, fill=False, color="tab:green",
                                lw=1.2))
        ax.set_title(f"{name}: {log.meta['trajectory']}, {res.people.count} people")
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    for ax in axes.ravel()[len(WORLDS):]:
        ax.set_visible(False)
    axes[0, 0].legend(loc="center", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
