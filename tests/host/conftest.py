"""Shared fixtures for the host tests: the two numeric builds of the C core."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# The NumPy reference model (ekf_reference.py) lives next to the tests that use it.
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lineloc.core import Core, load_core  # noqa: E402


@pytest.fixture(scope="session")
def core64() -> Core:
    """The double-precision reference build (liblineloc_f64.so)."""
    return load_core(double=True)


@pytest.fixture(scope="session")
def core32() -> Core:
    """The float build the robot runs (liblineloc_f32.so)."""
    return load_core(double=False)
