"""lineloc.params: the firmware's parameter table as the host reads it from the C library.

Independent truths: the table in docs/config.md (generated from the C table by the C test
`test_params --doc-table`, which fails when it drifts), the rows of firmware/drivers/src/params.c
and the restart fields of firmware/app/src/app_params.c as text, and docs/app.md's list of what
takes effect at the next start.
"""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import pytest

from lineloc import params as P

ROOT = Path(__file__).resolve().parents[2]
DOC_ROW = re.compile(
    r"^\| (0x[0-9A-F]{4}) \| `([a-z0-9_.]+)` \| (\w+) \| ([^|]+) \| ([\[(])([^,]+), ([^\]]+)\] \|"
    r" ([^|]+) \| (.+) \|$"
)
REL_TOL = 1e-5  # docs print 6 significant digits (%g); the library gives float32 values


def _doc_rows() -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for line in (ROOT / "docs" / "config.md").read_text().splitlines():
        m = DOC_ROW.match(line)
        if m:
            pid, name, typ, unit, lo_br, lo, hi, default, desc = m.groups()
            out[name] = {"id": int(pid, 16), "type": typ, "unit": unit.strip(),
                         "min_excl": lo_br == "(", "min": float(lo), "max": float(hi),
                         "default": float(default), "desc": desc.strip()}
    return out


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=1e-12)


def test_every_row_matches_docs_config_md() -> None:
    doc = _doc_rows()
    rows = P.table()
    assert len(doc) >= 50  # the regex really read the table
    assert [r.name for r in rows] == list(doc)  # same parameters, same (id) order
    for r in rows:
        d = doc[r.name]
        assert (r.id, r.type, r.unit, r.min_excl, r.description) == (
            d["id"], d["type"], d["unit"], d["min_excl"], d["desc"]), r.name
        for col in ("min", "max", "default"):
            assert _close(float(getattr(r, col)), float(d[col])), (r.name, col)  # type: ignore[arg-type]
        assert isinstance(r.default, int) == (r.type != "real"), r.name


def test_ids_unique_and_ascending_and_lookups_agree() -> None:
    rows = P.table()
    ids = [r.id for r in rows]
    assert ids == sorted(ids) and len(set(ids)) == len(ids) and 0 not in ids
    for r in rows:
        assert P.by_id(r.id) == r and P.by_name(r.name) == r
        assert P.lookup(r.name) == r and P.lookup(f"0x{r.id:04X}") == r and P.lookup(str(r.id)) == r
    assert P.by_id(0x0000) is None and P.by_name("odom") is None


def test_restart_parameters_are_the_ones_docs_app_md_lists() -> None:
    """The C table's restart flags (lloc_params_needs_restart, which the app itself uses to keep
    those fields at their start values) against the table in docs/app.md, written by hand."""
    doc = (ROOT / "docs" / "app.md").read_text()
    table = doc[doc.index("| takes effect at the next start |"):]
    table = table[: table.index("\n\n")]
    listed = set(re.findall(r"`([a-z0-9_.]+)`", table))
    assert {r.name for r in P.table() if r.restart} == listed
    assert len(listed) == 11


def _f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def test_check_is_the_firmwares_row_check() -> None:
    track = P.lookup("odom.track_m")  # (0.05, 5] m
    assert P.check(track, 0.05) == P.ERR_RANGE  # open below
    assert P.check(track, 0.0500001) == P.STATUS_OK
    assert P.check(track, 5.0) == P.STATUS_OK
    assert P.check(track, 5.001) == P.ERR_RANGE
    assert P.check(track, 5.0 + 1e-7) == P.STATUS_OK  # the robot's float32 of it is 5.0
    assert _f32(5.0 + 1e-7) == 5.0
    assert P.check(track, math.nan) == P.ERR_NONFINITE
    assert P.check(track, math.inf) == P.ERR_NONFINITE
    n1 = P.lookup("lines.n1")  # u32 [3, 64]
    assert [P.check(n1, v) for v in (2, 3, 64, 65)] == [P.ERR_RANGE, 0, 0, P.ERR_RANGE]
    assert P.check(n1, 10.5) == P.ERR_FORMAT
    assert P.check(n1, -1) == P.ERR_RANGE and P.check(n1, 1e12) == P.ERR_RANGE
    sign = P.lookup("odom.left_sign")  # i8 [-1, 1]
    assert [P.check(sign, v) for v in (-2, -1, 1, 2, 200)] == [P.ERR_RANGE, 0, 0, P.ERR_RANGE,
                                                               P.ERR_RANGE]


def test_parse_value() -> None:
    n1 = P.lookup("lines.n1")
    assert P.parse_value(n1, "12") == 12 and isinstance(P.parse_value(n1, "12"), int)
    assert P.parse_value(n1, "0x10") == 16
    assert P.parse_value(P.lookup("lines.min_points"), "1e3") == 1000
    assert P.parse_value(P.lookup("odom.track_m"), " 0.55 ") == 0.55
    for bad, why in (("abc", "not an integer"), ("3.5", "needs an integer"), ("99", "out of range"),
                     ("nan", "not a finite")):
        with pytest.raises(P.ParamError, match=why):
            P.parse_value(n1, bad)
    with pytest.raises(P.ParamError, match=r"out of range \(0.05, 5\] m \(ERR_RANGE\)"):
        P.parse_value(P.lookup("odom.track_m"), "99")


def test_unknown_names_get_close_matches() -> None:
    with pytest.raises(P.ParamError, match="did you mean odom.track_m"):
        P.lookup("odom.trak_m")
    with pytest.raises(P.ParamError, match="did you mean .*lines.n1"):
        P.lookup("n1")
    with pytest.raises(P.ParamError, match="no parameter with id 0x9999"):
        P.lookup("0x9999")


def test_values_shown_as_the_robot_holds_them() -> None:
    track = P.lookup("odom.track_m")
    assert P.format_value(track, _f32(0.6)) == "0.6"  # what the wire carries
    assert P.format_value(track, 2.0) == "2"
    assert P.format_value(P.lookup("ekf.q_floor_xy_m2_s"), 1e-6) == "1e-06"
    assert P.same_value(track, _f32(0.6), 0.6) and not P.same_value(track, 0.6, 0.6001)
    assert P.typed(track, _f32(0.55)) == 0.55
    assert P.typed(P.lookup("lines.n1"), 12.0) == 12
    assert track.range_text() == "(0.05, 5] m" and P.lookup("lines.n1").range_text() == "[3, 64]"


def test_status_names_and_whole_config_rules() -> None:
    assert P.status_name(0) == "OK" and P.status_name(-2) == "ERR_RANGE"
    assert P.status_name(-12) == "ERR_NOT_FOUND" and P.status_name(-99) == "status -99"
    assert P.validate_config({}) == (0, None)
    # counter_bits is in its row's envelope [16, 32] but must be 16 or 32 (lloc_config_validate)
    assert P.check(P.lookup("odom.counter_bits"), 20) == 0
    assert P.validate_config({"odom.counter_bits": 20}) == (P.ERR_RANGE, "odom.counter_bits")
    st, bad = P.validate_config({"lines.min_range_m": 8.0, "lines.max_range_m": 6.0})
    assert st == P.ERR_RANGE and bad in ("lines.min_range_m", "lines.max_range_m")
