"""Fixtures and skip conditions shared by the test modules.

Helper functions live in tests/helpers.py, which the tests import; pytest hands out what is
defined here by name, so no test module imports this one (tests/test_layers.py checks that).

The tiers (markers registered in pyproject.toml): ``make test-fast`` runs the tests with none of
``slow``, ``notebook``, ``subprocess`` and ``compile``; ``make test`` runs them all.
"""
from __future__ import annotations

import pytest

from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.simulation import jit

NO_COMPILER = "needs a C compiler (CC, cc or gcc on the PATH) and WMR_JIT not 0"


def pytest_collection_modifyitems(config, items):
    """Skip the tests marked ``needs_compiler`` when :func:`jit.compiler` finds none.

    ``jit.compiler()`` is None without a compiler and with ``WMR_JIT=0``; it only looks the
    compiler up, so that collecting the tests compiles nothing.
    """
    if jit.compiler() is not None:
        return
    skip = pytest.mark.skip(reason=NO_COMPILER)
    for item in items:
        if item.get_closest_marker("needs_compiler") is not None:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def flat_vehicle():
    """The default vehicle (VehicleParams()) on unbounded flat ground, one per test module."""
    return Vehicle(FlatTerrain())
