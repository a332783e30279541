"""The C core through its shared library: loading, defaults, validation."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lineloc.core import CoreError, Ekf, load_core


@pytest.mark.parametrize("double", [False, True])
def test_loads_both_builds(double: bool) -> None:
    core = load_core(double=double)
    assert core.real_name == ("double" if double else "float")
    cfg = core.default_config()
    assert cfg["odom.wheel_diameter_m"] == pytest.approx(0.10)
    assert cfg["odom.track_m"] == pytest.approx(0.60)
    assert cfg["ts_s"] == pytest.approx(0.1)
    assert cfg["ekf.input_noise_delta"] == pytest.approx(0.01)
    assert cfg["ekf.heading_var_rad2"] == pytest.approx(0.0265)


def test_invalid_config_is_refused_with_field_name() -> None:
    core = load_core(double=True)
    with pytest.raises(CoreError, match="odom.track_m"):
        Ekf(core, odom__track_m=-1.0)
    with pytest.raises(CoreError, match="ekf.gate_prob"):
        Ekf(core, ekf__gate_prob=float("nan"))
    with pytest.raises(CoreError, match="unknown|NOT_FOUND"):
        Ekf(core, ekf__no_such_thing=1.0)


def test_cli_version_and_core_info() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "lineloc.cli.main", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.startswith("lineloc ")
    out = subprocess.run(
        [sys.executable, "-m", "lineloc.cli.main", "core-info"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "odom.track_m" in out.stdout and "float" in out.stdout
