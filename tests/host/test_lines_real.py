"""Every scan of the MIT CSAIL log (1988 SICK scans, 361 beams) through both C extractors (float
build, the robot's numbers): no error, all outputs finite, lines on at least 95% of the scans."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lineloc.datasets import default_data_dir, read_clf
from lineloc.lines import ALGO_LSQ, ALGO_SPLIT_MERGE, STATUS_OK, LineExtractor

CLF = default_data_dir() / "mit_csail" / "mit-csail.clf"
N_SCANS = 1988
MIN_FRACTION_WITH_LINES = 0.95

pytestmark = pytest.mark.skipif(
    not CLF.is_file(), reason=f"real-scan data not present: {CLF} (see ../shared/data/README.md)"
)


@pytest.fixture(scope="module")
def scans() -> list:
    return list(read_clf(Path(CLF)))


def test_log_is_complete(scans: list) -> None:
    assert len(scans) == N_SCANS
    assert all(s.ranges_m.size == 361 for s in scans)
    # the no-return value is a status, not a range
    assert any((s.status != 0).any() for s in scans)


@pytest.mark.parametrize(
    ("algo", "dynamic"),
    [(ALGO_LSQ, False), (ALGO_LSQ, True), (ALGO_SPLIT_MERGE, False)],
    ids=["lsq-fixed", "lsq-dynamic", "split-merge"],
)
def test_every_scan_extracts(scans: list, algo: int, dynamic: bool) -> None:
    ex = LineExtractor(algorithm=algo, dynamic_threshold=float(dynamic))
    assert ex.core.real_name == "float"
    with_lines = 0
    n_segments = 0
    for s in scans:
        res = ex.extract(s.ranges_m, s.start_angle_rad, s.increment_rad, s.status)
        assert res.status == STATUS_OK, f"scan {s.index}: status {res.status}"
        seg = res.segments
        assert np.isfinite(seg).all(), f"scan {s.index}: non-finite output"
        assert res.dbias.shape == (len(seg), 2) and np.isfinite(res.dbias).all()
        if len(seg):
            assert (seg[:, 5] >= 0).all()  # rho >= 0
            assert (np.abs(seg[:, 4]) <= np.pi + 1e-6).all()
            assert (seg[:, 6] > 0).all() and (seg[:, 8] > 0).all()  # variances
            assert (seg[:, 7] ** 2 <= seg[:, 6] * seg[:, 8] * (1 + 1e-4)).all()
            assert (seg[:, 10] <= seg[:, 11]).all()
        with_lines += len(seg) > 0
        n_segments += len(seg)
    frac = with_lines / len(scans)
    print(
        f"\n{ex.config()['lines.algorithm']:.0f}/{'dyn' if dynamic else 'fixed'}: "
        f"{with_lines}/{len(scans)} scans with lines ({100 * frac:.1f}%), "
        f"{n_segments} segments, {n_segments / len(scans):.1f} per scan"
    )
    assert frac >= MIN_FRACTION_WITH_LINES


def test_bad_scan_input_is_refused_not_crashing() -> None:
    ex = LineExtractor()
    with pytest.raises(ValueError):
        ex.extract(np.ones(ex.max_beams + 1))
    res = ex.extract(np.full(361, np.nan))
    assert res.status == -13 and len(res.segments) == 0  # LLOC_ERR_DEGENERATE: no usable beam
    assert res.stats["n_invalid"] == 361
    res = ex.extract(np.ones(361), increment_rad=0.0)
    assert res.status == -1  # LLOC_ERR_ARG
