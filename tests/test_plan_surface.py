"""The surface a plan is made on (`wmr_casadi.planning.surface`): the DEM as the wheel sees it.

Numbers known before the code runs:

* the wheel-centre height of a ball wheel (radius R = r1 + r2) on a profile is the upper envelope
  ``c(y) = max_s h(s) + sqrt(R^2 - (y - s)^2)`` (physics notes, section 6), computed here by brute
  force over a fine set of s, on the true profile and on the surrogate's spline heights; the two
  differ by at most the surrogate's reported ``drop`` and ``rise`` (plus the spline's
  interpolation error on the grid, derived below);
* on the surrogate the largest concave principal curvature, read from the spline's own exact
  derivatives at four points a cell, is below the wheel's ``1 / R``: one contact per wheel;
* the choice 'auto' plans on the terrain where the ground is less concave than the wheel (the
  paper's bumps) and on the closing where it is more (a trough, the rocky field);
* a number of intervals too coarse for the surface is warned about before anything is solved.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi import DEMTerrain, Vehicle
from wmr_casadi.errors import InputError
from wmr_casadi.grids.survey import principal_curvatures
from wmr_casadi.planning.settings import Goal, PlannerSettings
from wmr_casadi.planning.surface import interval_count, plan_surface, resolve_intervals, wheel_radius
from wmr_casadi.scenarios.loader import load_scenario

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
H = 0.02                      # grid step (m)
R = 0.30                      # the 3-DOF vehicle's wheel: r1 + r2


def _profile_dem(h_of_y, y0=-1.5, y1=1.5):
    """A DEM whose heights vary along y only, ``h_of_y(y)``, 1 m wide in x."""
    x = np.arange(-0.5, 0.5 + H / 2, H)
    y = np.arange(y0, y1 + H / 2, H)
    z = np.tile(h_of_y(y), (len(x), 1))
    return DEMTerrain(x, y, z, degree=5, origin=np.zeros(2))


def trough(y):
    """A V-shaped trough 0.2 m wide and 0.1 m deep (narrower than the wheel), rounded at its edges."""
    return -np.clip(0.1 - np.abs(y), 0.0, None)


def stone(y):
    """A stone 5 cm high and 8 cm wide at its base on flat ground (the rocks' bump shape)."""
    r = np.abs(y) / 0.04
    return np.where(r < 1, 0.05 * (1 - r ** 2) ** 3, 0.0)


def envelope(h, y, s):
    """``max_s h(s) + sqrt(R^2 - (y - s)^2)`` for each y, by brute force over the samples ``s``."""
    d = y[:, None] - s[None, :]
    inside = np.abs(d) <= R
    return np.max(np.where(inside, h[None, :] + np.sqrt(np.maximum(R ** 2 - d ** 2, 0.0)), -np.inf), axis=1)


def _vehicle(terrain):
    return Vehicle(terrain)


@pytest.mark.parametrize("shape", [trough, stone])
def test_the_centre_height_on_the_surface_is_the_envelope_within_the_reported_bound(shape):
    dem = _profile_dem(shape)
    surf = plan_surface(dem, _vehicle(dem).description, "closing")
    assert surf.kind == "closing" and surf.terrain is not dem
    # a fine set of s for the truth (the profile itself) and for the surface (its spline at x = 0)
    s = np.linspace(-1.2, 1.2, 4801)
    y = np.linspace(-0.6, 0.6, 241)
    true_c = envelope(shape(s), y, s)
    surf_c = envelope(surf.terrain.height(np.zeros_like(s), s), y, s)
    # the bound is measured on the grid's nodes with balls at nodes; between nodes a ball centre
    # moves by at most the wheel's slope times half a step, and the fine s here by 1/8 of a step:
    # at the slopes of these profiles (at most 1) that is H / 2 + the arc's sagitta H^2 / (8 R)
    between = H / 2 * 1.0 + H ** 2 / (8 * R)
    assert np.min(surf_c - true_c) >= -surf.drop - between
    assert np.max(surf_c - true_c) <= surf.rise + between
    assert surf.rise > 0  # the trough is bridged / the stone's skirt filled: the wheel rides higher


@pytest.mark.parametrize("shape", [trough, stone])
def test_the_surface_is_less_concave_than_the_wheel(shape):
    dem = _profile_dem(shape)
    surf = plan_surface(dem, _vehicle(dem).description, "closing")
    t = surf.terrain
    # the spline's exact derivatives at four points a cell
    xs = np.linspace(-0.3, 0.3, 61)
    ys = np.arange(-1.0, 1.0, H / 4)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    J = np.array(t.jet.map(X.size)(np.vstack([X.ravel(), Y.ravel()]))).reshape(6, *X.shape)
    k1, _ = principal_curvatures(J[1], J[2], J[3], J[4], J[5])
    assert k1.max() < 1.0 / R, k1.max()
    # and the true profile is more concave than the wheel: the surface is needed there
    Jd = np.array(dem.jet.map(X.size)(np.vstack([X.ravel(), Y.ravel()]))).reshape(6, *X.shape)
    assert principal_curvatures(Jd[1], Jd[2], Jd[3], Jd[4], Jd[5])[0].max() > 1.0 / R


def test_auto_plans_on_the_terrain_where_it_is_smooth_and_on_the_closing_where_it_is_not():
    bumps = DEMTerrain.from_file(PROBLEMS / "bumps.npz")
    desc = _vehicle(bumps).description
    smooth = plan_surface(bumps, desc)
    assert smooth.kind == "terrain" and smooth.terrain is bumps and smooth.bound == 0.0
    assert "concave curvature" in smooth.describe()
    rocky = DEMTerrain.from_file(PROBLEMS / "rocky_field.npz", degree=5)
    closed = plan_surface(rocky, desc)
    assert closed.kind == "closing" and closed.radius == pytest.approx(2 * wheel_radius(desc))
    assert 0 < closed.bound < 0.1 and closed.filled > 0
    assert "mm higher than on the true ground" in closed.describe()
    # the file's origin and CRS travel with the surface
    assert np.array_equal(closed.terrain.file_origin, rocky.file_origin)
    assert plan_surface(bumps, desc, "terrain").terrain is bumps


def test_bad_surface_settings_are_refused():
    bumps = DEMTerrain.from_file(PROBLEMS / "bumps.npz")
    desc = _vehicle(bumps).description
    with pytest.raises(InputError, match=r"`plan_surface` must be one of auto, closing, terrain, got 'smooth'"):
        plan_surface(bumps, desc, "smooth")
    with pytest.raises(InputError, match=r"`closing_margin` must be a number > 0"):
        plan_surface(bumps, desc, "closing", margin=0.0)
    from wmr_casadi import FlatTerrain
    with pytest.raises(InputError, match=r"'closing' needs a DEM terrain, got a FlatTerrain"):
        plan_surface(FlatTerrain(), desc, "closing")


@pytest.mark.slow
def test_the_intervals_resolve_the_surface_and_a_coarse_choice_is_warned_about():
    rocky = DEMTerrain.from_file(PROBLEMS / "rocky_field.npz", degree=5)
    veh = _vehicle(rocky)
    surf = plan_surface(rocky, veh.description)
    start = veh.place(0.0, 0.5, math.pi / 2)
    goal = Goal(0.0, 5.5)
    chosen = resolve_intervals(PlannerSettings(), surf, veh, goal, start).intervals
    assert chosen == interval_count(surf, veh.description, 5.0)
    # a longer path needs more intervals, up to the cap
    assert interval_count(surf, veh.description, 10.0) >= chosen
    with pytest.warns(UserWarning, match=r"planner `intervals` = 10: intervals of about 0.6 m of path do not "
                                         r"resolve the terrain as the wheel sees it"):
        resolve_intervals(PlannerSettings(intervals=10), surf, veh, goal, start)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve_intervals(PlannerSettings(intervals=chosen), surf, veh, goal, start).intervals == chosen


def test_a_planning_file_chooses_its_surface_in_terrain(tmp_path):
    text = (PROBLEMS / "plan_bumps_tilt.toml").read_text()
    (tmp_path / "bumps.npz").write_bytes((PROBLEMS / "bumps.npz").read_bytes())
    path = tmp_path / "p.toml"
    path.write_text(text.replace('file = "bumps.npz"', 'file = "bumps.npz"\nplan_surface = "closing"\nclosing_margin = 0.5'))
    scen = load_scenario(path)
    assert scen.settings.plan_surface == "closing" and scen.settings.closing_margin == 0.5
    path.write_text(text.replace('file = "bumps.npz"', 'file = "bumps.npz"\nplan_surface = "smooth"'))
    with pytest.raises(InputError, match=r"\[terrain\] `plan_surface` must be one of"):
        load_scenario(path)
    path.write_text(text.replace('file = "bumps.npz"', 'file = "bumps.npz"\nplan_surface = "closing"')
                    .replace("\n[planner]\n", '\n[planner]\nplan_surface = "terrain"\n'))
    with pytest.raises(InputError, match=r"`plan_surface` is given in \[terrain\] and in \[planner\]; give it once"):
        load_scenario(path)


def test_a_grid_coarser_than_the_ball_is_planned_on_as_it_is():
    """Waves 4 m long and 2 m high on a 1 m grid: their troughs (curvature 2 (2 pi / 4)^2 = 4.9 1/m) are
    more concave than the wheel, but no ball of 0.6 m fits between two nodes: there is nothing to
    bridge that the grid holds."""
    x, y = np.arange(0.0, 30.0, 1.0), np.arange(0.0, 40.0, 1.0)
    z = 2.0 * np.cos(2 * np.pi * x / 4)[:, None] * np.cos(2 * np.pi * y / 4)[None, :]
    dem = DEMTerrain(x, y, z, origin=np.zeros(2))
    surf = plan_surface(dem, _vehicle(dem).description)
    assert surf.kind == "terrain" and surf.terrain is dem
    assert "the grid's step 1 m is not below the ball's radius 0.6 m" in surf.describe()
