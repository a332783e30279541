"""The map file the firmware reads (`lineloc-fw --map FILE`, docs/sil.md "Map file"): text,
versioned, one wall per line with its end points, normal form and (alpha, r) covariance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

MAGIC = "lineloc-map 1"
COLUMNS = ("x1_m", "y1_m", "x2_m", "y2_m", "alpha_rad", "r_m", "cov_aa", "cov_ab", "cov_bb")


class MapFileError(ValueError):
    """A map file that cannot be used; the message names the file and the line."""


def write_map(path: Path, rows: np.ndarray, comment: str = "") -> Path:
    """Write map rows (N, 9), lineloc.match's segment layout, with 17 significant digits (the
    firmware's strtod gives back the same doubles)."""
    m = np.asarray(rows, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != len(COLUMNS):
        raise ValueError(f"map rows must be (N, {len(COLUMNS)}), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("map rows must be finite")
    lines = [MAGIC]
    if comment:
        lines += [f"# {c}" for c in comment.splitlines()]
    lines.append("# " + " ".join(COLUMNS))
    lines += ["line " + " ".join(f"{v:.17g}" for v in r) for r in m]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_map(path: Path) -> np.ndarray:
    """The rows of a map file; MapFileError with the line number for anything malformed."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise MapFileError(f"{path}: {exc.strerror or exc}") from exc
    rows: list[list[float]] = []
    header = False
    for k, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        if not header:
            if s != MAGIC:
                raise MapFileError(f"{path}: line {k}: expected the header {MAGIC!r}")
            header = True
            continue
        parts = s.split()
        if parts[0] != "line" or len(parts) != 1 + len(COLUMNS):
            raise MapFileError(f"{path}: line {k}: expected 'line' and {len(COLUMNS)} numbers")
        try:
            vals = [float(v) for v in parts[1:]]
        except ValueError:
            raise MapFileError(f"{path}: line {k}: not a number") from None
        if not all(np.isfinite(vals)):
            raise MapFileError(f"{path}: line {k}: not finite")
        rows.append(vals)
    if not header:
        raise MapFileError(f"{path}: empty (no {MAGIC!r} header)")
    return np.asarray(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
