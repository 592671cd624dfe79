"""Keep-out zones made from the terrain (``[limits] avoid_slope_above``, ``avoid_curvature_above``).

References known before the code runs:

* a Gaussian mound ``h = A exp(-r^2 / (2 s^2))`` has the slope ``|grad h| = (A r / s^2) exp(-r^2 / (2 s^2))``,
  largest ``A / s e^(-1/2)`` at ``r = s``; above a threshold below that it is an annulus
  ``r_in < r < r_out``, whose radii are the two roots of a scalar equation (found here by bisection);
* a cosine ridge ``h = a cos(w x)`` bends in x alone: its concave principal curvature is the curve's
  ``h'' / (1 + h'^2)^(3/2)`` where that is positive (the troughs), zero elsewhere;
* the keep-outs must contain every grid cell above the threshold (conservative) and, by their
  construction, reach no farther than ``keepout_overreach`` plus one cell diagonal past the region.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.planning.keepouts import KeepOut, keepouts_from_terrain
from wmr_casadi.planning.obstacles import signed_distance
from wmr_casadi.scenarios.loader import load_scenario
from helpers import dump_toml

ROOT = Path(__file__).resolve().parents[1]

A, S, C = 0.2, 0.3, (0.6, 3.0)          # the mound of problems/plan_keepout_slope.toml
SLOPE = 0.3
STEP = 0.05
MOUND = f"{A}*exp(-((x - {C[0]})**2 + (y - {C[1]})**2)/(2*{S}**2))"
DOMAIN = ((-3.0, 3.0), (-1.0, 8.0))


def _mound_slope(r, a=A, s=S):
    return a * r / s ** 2 * np.exp(-r ** 2 / (2 * s ** 2))


def _root(f, lo, hi):
    """The root of f between lo and hi (f(lo), f(hi) of opposite signs), by bisection."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (f(mid) > 0) == (f(lo) > 0) else (lo, mid)
    return 0.5 * (lo + hi)


R_IN = _root(lambda r: _mound_slope(r) - SLOPE, 0.0, S)
R_OUT = _root(lambda r: _mound_slope(r) - SLOPE, S, 10 * S)


def _grid(step=STEP, domain=DOMAIN):
    (x0, x1), (y0, y1) = domain
    x = np.linspace(x0, x1, int(round((x1 - x0) / step)) + 1)
    y = np.linspace(y0, y1, int(round((y1 - y0) / step)) + 1)
    return x, y


def _covered(keepouts, points, tol=1e-9):
    """Whether each point (..., 2) lies in (or on) some keep-out."""
    d = np.min([signed_distance(o, points) for o in keepouts], axis=0)
    return d <= tol


def _cell_corners(px, py, hx, hy):
    return [np.stack([px + sx * hx, py + sy * hy], -1) for sx in (-1, 1) for sy in (-1, 1)]


def _points_inside(keepouts, n=60):
    """Points filling each keep-out: its vertices and a dense grid of its bounding box clipped to it."""
    out = []
    for o in keepouts:
        v = np.asarray(o.vertices)
        gx, gy = np.meshgrid(np.linspace(v[:, 0].min(), v[:, 0].max(), n),
                             np.linspace(v[:, 1].min(), v[:, 1].max(), n))
        g = np.stack([gx.ravel(), gy.ravel()], -1)
        out += [v, g[signed_distance(o, g) <= 0]]
    return np.concatenate(out)


@pytest.mark.parametrize("a, s", [(A, S), (0.6, 1.0)])   # the planning file's mound; a wide one (a hole of 0.6 m)
def test_slope_keepouts_contain_the_annulus_and_little_else(a, s):
    peak = a / s * math.exp(-0.5)
    assert peak > SLOPE                                         # the mound is steeper than the limit
    r_in = _root(lambda r: _mound_slope(r, a, s) - SLOPE, 0.0, s)
    r_out = _root(lambda r: _mound_slope(r, a, s) - SLOPE, s, 10 * s)
    reach = 0.15
    mound = f"{a}*exp(-((x - {C[0]})**2 + (y - {C[1]})**2)/(2*{s}**2))"
    ko = keepouts_from_terrain(ExpressionTerrain(mound, DOMAIN), avoid_slope_above=SLOPE,
                               keepout_spacing=STEP, keepout_overreach=reach)
    assert ko and all(isinstance(o, KeepOut) and o.reason == "slope" for o in ko)
    x, y = _grid()
    X, Y = np.meshgrid(x, y, indexing="ij")
    r = np.hypot(X - C[0], Y - C[1])
    flagged = _mound_slope(r, a, s) > SLOPE
    assert flagged.sum() > 100
    # every flagged cell (the square of side STEP about the grid point), all four corners
    for corner in _cell_corners(X[flagged], Y[flagged], STEP / 2, STEP / 2):
        assert np.all(_covered(ko, corner))
    # nothing farther than the overreach plus one cell diagonal outside the closed-form annulus
    p = _points_inside(ko)
    rp = np.hypot(p[:, 0] - C[0], p[:, 1] - C[1])
    outside = np.maximum.reduce([r_in - rp, rp - r_out, np.zeros(len(rp))])
    assert outside.max() <= reach + math.sqrt(2) * STEP
    if r_in > reach + math.sqrt(2) * STEP:                       # the wide mound: its flat top stays open
        assert not _covered(ko, np.array(C))
    # each keep-out reports the largest sampled slope inside it: above the limit, at most the mound's
    assert all(SLOPE < o.peak <= peak + 1e-12 and o.threshold == SLOPE for o in ko)
    assert max(o.peak for o in ko) >= 0.99 * peak


def test_slope_keepouts_of_a_dem_of_the_mound():
    x, y = _grid(0.05, ((-1.0, 1.5), (1.5, 4.5)))
    X, Y = np.meshgrid(x, y, indexing="ij")
    r = np.hypot(X - C[0], Y - C[1])
    dem = DEMTerrain(x, y, A * np.exp(-r ** 2 / (2 * S ** 2)))
    ko = keepouts_from_terrain(dem, avoid_slope_above=SLOPE)    # sampled at the DEM's nodes
    reach = 3 * 0.05                                            # the default: three grid steps
    # the spline's slope at the nodes is the mound's to its interpolation error (well below 0.01 here)
    sure = _mound_slope(r) > SLOPE + 0.01
    assert sure.sum() > 100
    assert np.all(_covered(ko, np.stack([X[sure], Y[sure]], -1)))
    p = _points_inside(ko)
    rp = np.hypot(p[:, 0] - C[0], p[:, 1] - C[1])
    r_in = _root(lambda s: _mound_slope(s) - (SLOPE - 0.01), 0.0, S)
    r_out = _root(lambda s: _mound_slope(s) - (SLOPE - 0.01), S, 10 * S)
    outside = np.maximum.reduce([r_in - rp, rp - r_out, np.zeros(len(rp))])
    assert outside.max() <= reach + math.sqrt(2) * 0.05


def test_curvature_keepouts_cover_the_troughs_of_a_cosine_ridge():
    a, w, k = 0.05, 2 * math.pi / 0.6, 1 / 0.3                  # 1/(r1 + r2) of the default wheel
    dom = ((0.0, 1.2), (0.0, 1.0))                              # troughs at x = 0.3 and 0.9
    ko = keepouts_from_terrain(ExpressionTerrain(f"{a}*cos({w}*x)", dom), avoid_curvature_above=k,
                               keepout_spacing=0.02, keepout_overreach=0.05)
    assert all(o.reason == "curvature" for o in ko)

    def concave(x):
        hp, hpp = -a * w * np.sin(w * x), -a * w ** 2 * np.cos(w * x)
        return hpp / (1 + hp ** 2) ** 1.5
    assert a * w ** 2 > k                                      # the troughs are more concave than the wheel
    x, y = _grid(0.02, dom)
    X, Y = np.meshgrid(x, y, indexing="ij")
    flagged = concave(X) > k
    for corner in _cell_corners(X[flagged], Y[flagged], 0.01, 0.01):
        assert np.all(_covered(ko, corner))
    # the troughs are bands in x: every keep-out point within the overreach plus a cell diagonal of a
    # band, the band's edges found by bisection on the closed form
    half = _root(lambda d: concave(0.3 + d) - k, 0.0, 0.15)
    p = _points_inside(ko)
    gap = np.min([np.abs(p[:, 0] - c) for c in (0.3, 0.9)], axis=0) - half
    assert gap.max() <= 0.05 + math.sqrt(2) * 0.02
    assert len(ko) == 2                                        # one rectangle a trough
    assert all(o.describe().startswith("curvature keep-out: concave curvature up to") for o in ko)


def test_no_keepout_where_the_ground_is_within_the_limits():
    assert keepouts_from_terrain(ExpressionTerrain(MOUND, DOMAIN), avoid_slope_above=0.5) == ()
    assert keepouts_from_terrain(FlatTerrain(domain=DOMAIN), avoid_slope_above=0.1, avoid_curvature_above=1.0) == ()


@pytest.mark.parametrize("kwargs, error, pattern", [
    ({"avoid_slope_above": -0.3}, InputError, r"`avoid_slope_above` must be > 0, got -0.3"),
    ({"avoid_curvature_above": 0}, InputError, r"`avoid_curvature_above` must be > 0, got 0"),
    ({"avoid_slope_above": "steep"}, TypeError, r"`avoid_slope_above` must be a number, got 'steep'"),
    ({"avoid_slope_above": 0.3, "keepout_spacing": -1.0}, InputError, r"`keepout_spacing` must be > 0"),
    ({"avoid_slope_above": 0.3, "keepout_max_polygons": 0}, InputError,
     r"`keepout_max_polygons` must be an integer >= 1, got 0"),
    ({"avoid_slope_above": 0.3, "keepout_max_polygons": 2.0}, TypeError,
     r"`keepout_max_polygons` must be an integer >= 1, got 2.0"),
])
def test_bad_values_are_named(kwargs, error, pattern):
    with pytest.raises(error, match=pattern):
        keepouts_from_terrain(ExpressionTerrain(MOUND, DOMAIN), **kwargs)


def test_an_unbounded_terrain_is_refused_naming_both_keys():
    with pytest.raises(InputError, match=r"`avoid_slope_above` and `avoid_curvature_above` need a bounded "
                                         r"terrain to sample .*\[terrain\] `domain`"):
        keepouts_from_terrain(FlatTerrain(), avoid_slope_above=0.3, avoid_curvature_above=3.0)


def test_too_many_polygons_is_an_error_that_says_what_to_change():
    egg = ExpressionTerrain("0.1*sin(4*x)*sin(4*y)", ((0.0, 6.0), (0.0, 6.0)))   # slope up to 0.4
    with pytest.raises(InputError, match=r"`keepout_max_polygons` = 5: covering the ground where \|grad h\| > "
                                         r"avoid_slope_above = 0.3 .* takes more convex polygons; raise "
                                         r"`avoid_slope_above`"):
        keepouts_from_terrain(egg, avoid_slope_above=0.3, keepout_max_polygons=5)


def _file(tmp_path, limits, initial=(0.0, 0.5), goal=(0.0, 6.0), terrain=None):
    data = {"vehicle": {"kind": "3dof"},
            "terrain": terrain or {"kind": "expression", "z": MOUND, "domain": [list(d) for d in DOMAIN]},
            "initial": {"x": initial[0], "y": initial[1], "heading": math.pi / 2},
            "goal": {"x": goal[0], "y": goal[1], "tolerance": 0.02},
            "limits": {"tilt": 0.05, "obstacle_margin": 0.1, **limits},
            "planner": {"intervals": 30}}
    path = tmp_path / "plan.toml"
    path.write_text(dump_toml(data))
    return path


@pytest.mark.parametrize("limits, error, pattern", [
    ({"avoid_slope_above": -0.3}, InputError, r"plan.toml: \[limits\] `avoid_slope_above` must be a finite number > 0, got -0.3"),
    ({"avoid_curvature_above": "flat"}, TypeError, r"plan.toml: \[limits\] `avoid_curvature_above` must be a finite number > 0, got 'flat' \(str\)"),
    ({"avoid_slope_above": 0.3, "keepout_max_polygons": 2.5}, TypeError,
     r"plan.toml: \[limits\] `keepout_max_polygons` must be an integer >= 1, got 2.5 \(float\)"),
])
def test_bad_file_values_are_named(tmp_path, limits, error, pattern):
    with pytest.raises(error, match=pattern):
        load_scenario(_file(tmp_path, limits))


def test_both_keys_on_an_unbounded_terrain_in_a_file(tmp_path):
    path = _file(tmp_path, {"avoid_slope_above": 0.3, "avoid_curvature_above": 3.0},
                 terrain={"kind": "expression", "z": MOUND})
    with pytest.raises(InputError, match=r"plan.toml: \[limits\] `avoid_slope_above` and `avoid_curvature_above` "
                                         r"need a bounded terrain"):
        load_scenario(path)


@pytest.mark.parametrize("where, point", [("start", (0.8, 3.0)), ("goal", (0.8, 3.0))])
def test_a_keepout_covering_the_start_or_the_goal_is_named(tmp_path, where, point):
    # P at (0.8, 3) lies 0.2 m from the mound's centre, on its steep ring (R_IN < 0.2 < R_OUT)
    assert R_IN < 0.2 < R_OUT
    kw = {"initial": point, "goal": (0.0, 7.0)} if where == "start" else {"goal": point}
    with pytest.raises(InputError, match=rf"plan.toml: \[limits\] planning is infeasible: keep-out \d+ \(slope "
                                         rf"keep-out: \|grad h\| up to 0.40\d at .*above avoid_slope_above = 0.3; "
                                         rf"polygon .*\) covers the {where} \(0.8, 3\)"):
        load_scenario(_file(tmp_path, {"avoid_slope_above": SLOPE, "keepout_spacing": STEP}, **kw))


@pytest.mark.slow
@pytest.mark.compile
def test_a_plan_drives_around_the_steep_mound_and_its_footprint_keeps_out():
    path = ROOT / "problems" / "plan_keepout_slope.toml"
    scen = load_scenario(path)
    ko = [o for o in scen.obstacles if isinstance(o, KeepOut)]
    assert ko and len(ko) == len(scen.obstacles)
    # on the straight drive from the start to the goal the right rear wheel (la = 1 m right of P) runs
    # along x = 1, across the steep ring (R_IN < r < R_OUT about C)
    assert scen.params.la == 1.0 and R_IN < abs(1.0 - C[0]) < R_OUT
    veh = scen.vehicle()
    plan = scen.planner(veh).solve(veh.place(**scen.initial))
    assert plan.success, plan.message
    margin = scen.limits.obstacle_margin
    assert min(plan.clearance_sim.values()) >= margin - 1e-9          # the planner's own check
    # independently: the re-simulated footprint (the triangle of the contacts) keeps the margin from the
    # closed-form steep ring: it does not hold the mound's centre, and its edges (sampled 1.5 mm apart or
    # closer) stay at least R_OUT + margin from it, so the triangle misses that disc
    tri = plan.simulation.contact_point[:, :, :2]
    cross = [(tri[:, (i + 1) % 3, 0] - tri[:, i, 0]) * (C[1] - tri[:, i, 1])
             - (tri[:, (i + 1) % 3, 1] - tri[:, i, 1]) * (C[0] - tri[:, i, 0]) for i in range(3)]
    assert not np.any(np.all(np.array(cross) > 0, axis=0) | np.all(np.array(cross) < 0, axis=0))
    s = np.linspace(0.0, 1.0, 2000)[None, :, None]
    edges = np.concatenate([tri[:, i, None] + s * (tri[:, (i + 1) % 3, None] - tri[:, i, None]) for i in range(3)], 1)
    assert np.max(np.linalg.norm(np.diff(edges, axis=1), axis=-1)) < 1.5e-3
    r = np.hypot(edges[..., 0] - C[0], edges[..., 1] - C[1])
    assert r.min() >= R_OUT + margin - 1.5e-3
    # the path figure draws every keep-out as a polygon patch
    import matplotlib.patches
    ax = plan.plot()["plan_path"].axes[0]
    polys = [a for a in ax.patches if isinstance(a, matplotlib.patches.Polygon)]
    assert len(polys) == len(ko) and polys[0].get_label() == "keep-out (slope)"
    assert np.allclose(polys[0].get_xy()[:-1], ko[0].vertices)          # closed: the first corner again at the end


@pytest.mark.slow
def test_a_planner_given_the_limits_in_python_makes_the_same_keepouts_as_the_file():
    # the keys are Limits fields: Planner(limits=Limits(avoid_slope_above=...)) makes the keep-outs itself
    from wmr_casadi.planning.planner import Planner
    scen = load_scenario(ROOT / "problems" / "plan_keepout_slope.toml")
    assert scen.limits.avoid_slope_above == 0.3
    planner = Planner(scen.vehicle(), scen.goal, scen.limits, scen.settings, scen.options, scen.dt_out)
    made = [o for o in planner.obstacles if isinstance(o, KeepOut)]
    assert len(made) == len(scen.obstacles) >= 1
    for a, b in zip(made, scen.obstacles):
        np.testing.assert_array_equal(np.asarray(a.vertices), np.asarray(b.vertices))
        assert (a.reason, a.threshold, a.peak) == (b.reason, b.threshold, b.peak)
