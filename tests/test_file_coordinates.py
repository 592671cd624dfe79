"""One mechanism for coordinates: a planning file on a UTM DEM gives its start, goal, obstacles and
keep-out settings in UTM metres; every message and every output is in those same numbers.

The ground is a GeoTIFF in UTM zone 33N with its lower-left grid point at (500000, 4500000) m: a
gentle wave and one steep hill east of the path, which ``avoid_slope_above`` makes a keep-out.  The
terrain works in local coordinates (the file's minus the origin, :meth:`Terrain.to_local`).

Numbers known before the code runs:

* the obstacles of the file are the terrain's plus the origin (a translation: exact to round-off);
* the re-simulated final P in ``trajectory.npz``, ``plan.npz`` and ``path.geojson`` is within the
  goal's tolerance of the goal *as written in the file*, and ``summary.json``'s goal error is the
  distance of that exported P from it (computed here from the files);
* each message that names a point (goal off the terrain, an obstacle or a keep-out over the start or
  the goal, a placement that fails by the edge) prints the file's numbers, never the local ones.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from rasterio.transform import from_origin  # noqa: E402

from helpers import write_toml  # noqa: E402
from wmr_casadi.apps.cli import main  # noqa: E402
from wmr_casadi.errors import InputError, PlacementError  # noqa: E402
from wmr_casadi.scenarios.loader import load_scenario  # noqa: E402

X0, Y0 = 500000.0, 4500000.0
SPACING = 0.05
NX, NY = 101, 141                       # local x in [0, 5], y in [0, 7] m
START, GOAL = (2.0, 1.0), (2.0, 4.0)    # local, m
HILL = (4.3, 3.0)                       # a steep hill east of the path (local, m)
DISC = ((0.45, 2.5), 0.2)               # west of the path
SQUARE = ((0.2, 4.6), (0.6, 4.6), (0.6, 5.0), (0.2, 5.0))


def _heights():
    x, y = np.arange(NX) * SPACING, np.arange(NY) * SPACING
    X, Y = np.meshgrid(x, y, indexing="ij")
    wave = 0.01 * np.sin(1.3 * X) * np.cos(0.9 * Y)
    hill = 0.25 * np.exp(-((X - HILL[0]) ** 2 + (Y - HILL[1]) ** 2) / (2 * 0.15 ** 2))
    return wave + hill


def _geotiff(path):
    data = np.flipud(_heights().T).astype(np.float64)   # rows from the north
    rows = data.shape[0]
    transform = from_origin(X0 - SPACING / 2, Y0 + (rows - 0.5) * SPACING, SPACING, SPACING)
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=rows, count=1, dtype="float64",
                       crs="EPSG:32633", transform=transform) as ds:
        ds.write(data, 1)
    return path


def _utm(p):
    return [X0 + p[0], Y0 + p[1]]


def _plan_file(tmp_path, start=START, goal=GOAL, obstacles=True, **limits):
    data = {
        "vehicle": {"kind": "3dof"},
        "terrain": {"kind": "dem", "file": str(_geotiff(tmp_path / "utm.tif"))},
        "initial": {"x": X0 + start[0], "y": Y0 + start[1], "heading": math.pi / 2},
        "goal": {"x": X0 + goal[0], "y": Y0 + goal[1], "tolerance": 0.03},
        "limits": {"tilt": 0.2, "avoid_slope_above": 0.5, **limits},
        "planner": {"intervals": 16, "max_iter": 300, "threads": 1},
    }
    if obstacles:
        data["obstacles"] = [{"center": _utm(DISC[0]), "radius": DISC[1]},
                             {"vertices": [_utm(v) for v in SQUARE]}]
    return write_toml(tmp_path / "plan.toml", data)


def test_the_file_obstacles_and_keepouts_are_moved_into_the_terrain(tmp_path):
    scen = load_scenario(_plan_file(tmp_path))
    t = scen.terrain
    assert tuple(t.file_origin) == (X0, Y0)
    disc, square, *keepouts = scen.obstacles
    assert disc.center == pytest.approx(DISC[0], abs=1e-9) and disc.radius == DISC[1]
    assert np.allclose(square.vertices, SQUARE, atol=1e-9)
    assert len(keepouts) == 1 and keepouts[0].reason == "slope"
    # the keep-out surrounds the hill (local), and it names the hill's place in the file's numbers
    assert np.hypot(*(np.subtract(keepouts[0].peak_at, HILL))) < 0.3
    px, py = t.to_file(*keepouts[0].peak_at)
    text = keepouts[0].describe(t)
    assert f"at ({np.format_float_positional(round(px, 4), trim='-')}, " in text and "45000" in text, text
    # to_local and to_file are inverse translations
    assert t.to_file(*t.to_local(X0 + 1.25, Y0 + 2.5)) == (X0 + 1.25, Y0 + 2.5)
    lx, ly = t.to_local(np.array([X0, X0 + 1.0]), np.array([Y0, Y0 + 2.0]))
    assert lx.tolist() == [0.0, 1.0] and ly.tolist() == [0.0, 2.0]


def test_messages_name_the_files_numbers(tmp_path):
    # a goal off the terrain
    path = _plan_file(tmp_path, goal=(2.0, 40.0))
    with pytest.raises(InputError, match=r"\[goal\] \(500002, 4500040\) is outside the terrain"):
        load_scenario(path)
    # an obstacle over the goal
    path = _plan_file(tmp_path, goal=(0.45, 2.6))
    with pytest.raises(InputError) as info:
        load_scenario(path).planner(load_scenario(path).vehicle())
    assert "obstacle 1 (disc at (500000.45, 4500002.5), radius 0.2 m) covers the goal (500000.45, 4500002.6)" \
        in str(info.value), str(info.value)
    # the slope keep-out over the start
    path = _plan_file(tmp_path, start=HILL, obstacles=False)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "keep-out 1 (slope keep-out" in msg and "covers the start (500004.3, 4500003)" in msg, msg
    # a placement with a rear wheel (1 m west of P) off the grid, and one with P off it
    scen = load_scenario(_plan_file(tmp_path, start=(0.5, 3.0), obstacles=False))
    with pytest.raises(PlacementError, match=r"wheel 2 at \(499999\.5, 4500002\.5\) would be off the terrain "
                       r"\(x in \[500000, 500005\], y in \[4500000, 4500007\] \(the file's coordinates\)\)"):
        scen.placement(scen.vehicle())
    veh = scen.vehicle()
    with pytest.raises(PlacementError, match=r"P = \(500007, 4500003\) is outside the terrain"):
        veh.place(X0 + 7.0, Y0 + 3.0, math.pi / 2)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """``wmr plan`` on the UTM file, with its obstacles and the slope keep-out."""
    tmp = tmp_path_factory.mktemp("utm_plan")
    out = tmp / "out"
    code = main(["plan", str(_plan_file(tmp)), "--out", str(out), "--quiet"])
    return code, out


@pytest.mark.slow
@pytest.mark.compile
def test_a_utm_plan_writes_every_output_in_the_files_coordinates(planned, capsys):
    code, out = planned
    assert code == 0
    goal = np.array(_utm(GOAL))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and summary["contact_transfers_simulation"] == 0
    # the re-simulation's last P, as written in the files, is within the tolerance of the file's goal
    traj = np.load(out / "trajectory.npz")
    P = traj["platform_p"][-1]
    # the files' numbers carry the round-off of UTM coordinates: a few ulps of 4.5e6 m (9e-10 m each)
    ulps = 4 * np.spacing(Y0)
    assert np.hypot(*(P[:2] - goal)) == pytest.approx(summary["goal_error_simulation"], rel=0, abs=ulps)
    assert summary["goal_error_simulation"] <= 0.03
    np.testing.assert_array_equal(traj["origin"], (X0, Y0))
    assert np.all(traj["contact_point"][..., 0] > X0) and np.all(traj["contact_point"][..., 1] > Y0)
    plan = np.load(out / "plan.npz")
    assert np.hypot(*(plan["platform_p"][-1, :2] - goal)) == pytest.approx(summary["goal_error_plan"], rel=0, abs=ulps)
    # the footprint kept the file's obstacles: every contact is clear of the disc (in UTM numbers)
    d = np.hypot(traj["contact_point"][..., 0] - _utm(DISC[0])[0], traj["contact_point"][..., 1] - _utm(DISC[0])[1])
    assert d.min() >= DISC[1]
    # path.geojson: the file's CRS and numbers
    geo = json.loads((out / "path.geojson").read_text())
    assert "32633" in json.dumps(geo.get("crs", {}))
    coords = np.array(geo["features"][0]["geometry"]["coordinates"])
    np.testing.assert_allclose(coords[-1][:2], P[:2], rtol=0, atol=1e-6)
