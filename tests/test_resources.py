"""Resource guards: the memory of a DEM fit, a resample and a span table is estimated before allocating,
and work beyond the limit is refused with the estimate and the ways out."""
import os
import tracemalloc

import numpy as np
import pytest

from wmr_casadi import DEMTerrain, InputError
from wmr_casadi.grids.files import read_grid, resample_grid
from wmr_casadi.grids.splines import fit_memory, fit_spline, span_table_memory
from wmr_casadi.resources import format_bytes, memory_limit, physical_memory

BUMPS = os.path.join(os.path.dirname(__file__), "..", "problems", "bumps.npz")


def grid(n, m):
    x, y = np.linspace(0.0, 1.0, n), np.linspace(0.0, 2.0, m)
    return x, y, np.sin(3 * x)[:, None] * np.cos(2 * y)[None, :]


@pytest.mark.parametrize("text, expected", [("500M", 500 * 2 ** 20), ("8G", 8 * 2 ** 30), ("123456", 123456),
                                            ("1.5k", 1536), ("2GB", 2 * 2 ** 30)])
def test_limit_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv("WMR_MEMORY_LIMIT", text)
    assert memory_limit() == expected


def test_limit_as_a_share_and_the_default(monkeypatch):
    total = physical_memory()
    if total is None:
        pytest.skip("the OS does not report its memory")
    monkeypatch.setenv("WMR_MEMORY_LIMIT", "40%")
    assert memory_limit() == int(0.4 * total)
    monkeypatch.delenv("WMR_MEMORY_LIMIT")
    assert memory_limit() == int(0.5 * total)


def test_a_bad_limit_is_refused(monkeypatch):
    monkeypatch.setenv("WMR_MEMORY_LIMIT", "lots")
    with pytest.raises(InputError, match=r"WMR_MEMORY_LIMIT = 'lots' is not a size"):
        memory_limit()


def test_fit_beyond_the_limit_is_refused_with_the_estimate(monkeypatch):
    x, y, z = grid(300, 300)
    need = max(fit_memory(300, 300), span_table_memory(300, 300, 5))
    monkeypatch.setenv("WMR_MEMORY_LIMIT", str(int(need / 2)))
    with pytest.raises(InputError) as err:
        DEMTerrain(x, y, z, degree=5, source="site.npz")
    msg = str(err.value)
    assert msg.startswith("site.npz: ") and "300 x 300 points" in msg and "degree 3" in msg
    assert "crop_x" in msg and "resample" in msg and "WMR_MEMORY_LIMIT" in msg
    assert format_bytes(need) in msg or format_bytes(fit_memory(300, 300)) in msg
    monkeypatch.setenv("WMR_MEMORY_LIMIT", str(int(min(fit_memory(300, 300), span_table_memory(300, 300, 3)) / 2)))
    with pytest.raises(InputError) as err3:  # a bicubic fit is not told to become bicubic
        DEMTerrain(x, y, z, degree=3, source="site.npz")
    assert "crop_x" in str(err3.value) and "degree 3" not in str(err3.value)
    monkeypatch.setenv("WMR_MEMORY_LIMIT", str(int(2 * need)))
    DEMTerrain(x, y, z, degree=5)  # within the limit it fits


def test_a_tiny_resample_is_refused_before_allocating(monkeypatch):
    """The report's case: `resample = 0.0005` ran for minutes at several GB; now it is refused at once."""
    monkeypatch.setenv("WMR_MEMORY_LIMIT", "1G")
    x, y, z = read_grid(BUMPS)
    d = max(x[-1] - x[0], y[-1] - y[0]) / 10000  # under the 20000-points-an-axis cap: only the guard stops it
    mx, my = int((x[-1] - x[0]) / d) + 1, int((y[-1] - y[0]) / d) + 1
    assert 8.0 * mx * my > 2 ** 30 / 2  # the new heights alone take half the limit
    tracemalloc.start()
    with pytest.raises(InputError, match="resampling .* needs about .* more than the limit"):
        resample_grid(x, y, z, d, source="bumps.npz")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50 * 2 ** 20  # refused before the big arrays were made


@pytest.mark.parametrize("n, m", [(150, 150), (400, 120)])
def test_the_fit_estimate_bounds_the_measured_peak(n, m):
    """The estimate, known from the grid size alone, is above the peak numpy really takes, and not
    wildly above (within 4x): the guard neither lets a fit through that is larger than it says, nor
    refuses fits that would fit."""
    x, y, z = grid(n, m)
    tracemalloc.start()
    fit_spline(x, y, z, 3)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = fit_memory(n, m)
    assert peak <= est <= 4 * peak, (peak, est)


def test_the_span_table_estimate_bounds_the_measured_peak():
    x, y, z = grid(200, 150)
    terrain = DEMTerrain(x, y, z, degree=3)
    tracemalloc.start()
    terrain.span_arrays()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = span_table_memory(200, 150, 3)
    assert peak <= est <= 4 * peak, (peak, est)
