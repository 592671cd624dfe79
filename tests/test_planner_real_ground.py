"""Planning on rough, real-looking ground: a GeoTIFF in UTM coordinates with a void.

The ground is a seeded Gaussian random field (RMS 3 cm, correlation 0.5 m, grid 5 cm, biquintic
spline), written by rasterio as a GeoTIFF in UTM zone 33N with its origin at (500000, 4500000) m
and a block of void cells away from the path (`fill_holes = true`).  The planning file gives the
start and the goal in the file's coordinates.

Numbers known before the code runs:

* the limits of the file: the re-simulation reaches the goal within its tolerance, keeps every
  tilt under the limit, and the independent audit (finite differences of the exported poses)
  finds no slip above 1e-6 and the contact on both surfaces;
* an independent computation: the same heights (as the reader returns them, holes filled) in a
  ``.npz`` in local coordinates, with the start and the goal shifted by the origin, is the same
  problem moved by a translation.  The planner works in the terrain's local coordinates either
  way, so the two plans take the same IPOPT iterations and agree to round-off of the UTM
  coordinates (5e5 m, ulp 6e-11 m) carried through the iterations, far inside 1e-6 m, and the
  exported path of the UTM file is the local one plus the origin.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from rasterio.transform import from_origin  # noqa: E402

from helpers import write_toml  # noqa: E402
from wmr_casadi.errors import InputError  # noqa: E402
from wmr_casadi.grids.files import read_dem  # noqa: E402
from wmr_casadi.grids.generate import generate_terrain  # noqa: E402
from wmr_casadi.scenarios.loader import load_scenario  # noqa: E402

X0, Y0 = 500000.0, 4500000.0          # UTM 33N, m
SPACING = 0.05
EXTENT = (0.0, 4.0, 0.0, 7.0)      # local, m: the front wheel, 1.5 m ahead of P, stays inside
TILT = 0.08                           # rad
START = (2.0, 1.0)                    # local, m
GOAL = (2.5, 4.5)
TOLERANCE = 0.02


def _geotiff(path, z):
    """``z[i, j]`` at local ``(i, j) * SPACING`` written north-up (rows from the north), with a void."""
    data = np.flipud(z.T).astype(np.float32)          # rows: y decreasing; columns: x increasing
    data[5:9, 70:76] = -9999.0                        # a void near the east edge, far from the path
    rows = data.shape[0]
    # the cell centres are the grid points: the west edge half a cell west of x0, north edge above
    transform = from_origin(X0 - SPACING / 2, Y0 + (rows - 0.5) * SPACING, SPACING, SPACING)
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=rows, count=1, dtype="float32",
                       crs="EPSG:32633", transform=transform, nodata=-9999.0) as ds:
        ds.write(data, 1)
    return path


def _plan_file(tmp_path, name, terrain, start, goal):
    return write_toml(tmp_path / f"{name}.toml", {
        "vehicle": {"kind": "3dof"},
        "terrain": terrain,
        "initial": {"x": start[0], "y": start[1], "heading": math.pi / 2},
        "goal": {"x": goal[0], "y": goal[1], "tolerance": TOLERANCE},
        "limits": {"tilt": TILT},
        "planner": {"intervals": 20, "max_iter": 300, "threads": 1},
    })


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("real_ground")
    x, y, z = generate_terrain(EXTENT, SPACING, 0.03, 0.5, seed=1)
    tif = _geotiff(tmp / "rough_utm.tif", z)
    utm = _plan_file(tmp, "utm", {"kind": "dem", "file": str(tif), "degree": 5, "fill_holes": True},
                     (X0 + START[0], Y0 + START[1]), (X0 + GOAL[0], Y0 + GOAL[1]))
    # the same heights as the reader gives them (holes filled), in local coordinates
    g = read_dem(tif, fill_holes=True)
    gx, gy, gz = g.x, g.y, g.z
    np.savez(tmp / "rough_local.npz", x=np.asarray(gx) - X0, y=np.asarray(gy) - Y0, z=gz)
    local = _plan_file(tmp, "local", {"kind": "dem", "file": str(tmp / "rough_local.npz"), "degree": 5},
                       START, GOAL)
    out = {}
    for name, path in (("utm", utm), ("local", local)):
        scen = load_scenario(path)
        veh = scen.vehicle()
        placement = scen.placement(veh)
        out[name] = scen.planner(veh, placement).solve(placement)
    return out


def test_the_read_grid_is_the_written_one_with_its_void_filled(tmp_path):
    x, y, z = generate_terrain(EXTENT, SPACING, 0.03, 0.5, seed=1)
    g = read_dem(_geotiff(tmp_path / "g.tif", z), fill_holes=True)
    gx, gy, gz = g.x, g.y, g.z
    np.testing.assert_allclose(np.asarray(gx) - X0, x, atol=1e-9)
    np.testing.assert_allclose(np.asarray(gy) - Y0, y, atol=1e-9)
    void = np.zeros(z.shape, bool)
    void[70:76, z.shape[1] - 9:z.shape[1] - 5] = True   # rows 5:9 from the north, columns 70:76
    assert np.all(np.isfinite(gz))
    np.testing.assert_allclose(gz[~void], z[~void].astype(np.float32), rtol=0, atol=1e-7)


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("name", ["utm", "local"])
def test_a_plan_on_rough_utm_ground_keeps_its_limits_and_is_slip_free(plans, name):
    plan = plans[name]
    assert plan.success, plan.message
    traj = plan.simulation
    assert plan.goal_error_sim <= TOLERANCE
    assert traj.max_tilt() <= TILT
    # the ground's curvature (about roughness / correlation^2, 0.1-0.3 1/m) is far below the wheel's
    # 1 / (r1 + r2), 3.3 1/m: no second contact forms
    assert plan.contact_transfers() == 0
    audit = traj.audit()
    for wheel, row in audit.per_wheel().items():
        assert row["relative_slip"] <= 1e-6, (wheel, row)
    assert audit.max_contact_residual <= 1e-9, audit.summary()


@pytest.mark.slow
@pytest.mark.compile
def test_the_utm_plan_is_the_local_plan_moved_by_the_origin(plans):
    utm, local = plans["utm"], plans["local"]
    assert utm.iterations == local.iterations
    assert abs(utm.final_time - local.final_time) <= 1e-9 * local.final_time
    a, b = utm.simulation.file_coordinates(), local.simulation.file_coordinates()
    np.testing.assert_allclose(a["platform_p"][:, :2] - (X0, Y0), b["platform_p"][:, :2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a["platform_p"][:, 2], b["platform_p"][:, 2], rtol=0, atol=1e-6)


def test_obstacles_of_a_utm_file_are_in_its_coordinates_and_named_in_them(tmp_path):
    x, y, z = generate_terrain(EXTENT, SPACING, 0.03, 0.5, seed=1)
    tif = _geotiff(tmp_path / "rough_utm.tif", z)
    path = _plan_file(tmp_path, "utm", {"kind": "dem", "file": str(tif), "degree": 5, "fill_holes": True},
                      (X0 + START[0], Y0 + START[1]), (X0 + GOAL[0], Y0 + GOAL[1]))
    with open(path, "a") as f:   # a disc over the goal, in the file's (UTM) coordinates
        f.write(f"\n[[obstacles]]\ncenter = [{X0 + GOAL[0]}, {Y0 + GOAL[1] + 0.1}]\nradius = 0.3\n")
    scen = load_scenario(path)
    (disc,) = scen.obstacles                      # moved to the terrain's local coordinates
    assert disc.center == pytest.approx((GOAL[0], GOAL[1] + 0.1), abs=1e-9)
    with pytest.raises(InputError) as info:
        scen.planner(scen.vehicle())
    msg = str(info.value)
    assert "obstacle 1 (disc at (500002.5, 4500004.6), radius 0.3 m) covers the goal (500002.5, 4500004.5)" in msg, msg
