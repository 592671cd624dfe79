"""A terrain in projected coordinates is integrated about a local origin (physics-notes section 7).

The same grid is given once in UTM-sized coordinates and once near (0, 0): the
vehicle drives the same way (steps within 5 %, closure at the round-off of its local numbers), and
its end point, reported in the file's coordinates, is the local one shifted, to
1e-6 m.  Files and summaries hold the file's coordinates; the trajectory's arrays
are relative to its ``origin``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.terrain import local_origin
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.results.trajectory import Trajectory
from wmr_casadi.simulation.vehicle import VehicleSimulator

BUMPS = Path(__file__).resolve().parents[1] / "problems" / "bumps.npz"
SHIFT = np.array([560012.0, 5400034.0])      # UTM 32N sized


def bumps():
    d = np.load(BUMPS)
    return d["x"], d["y"], d["z"]


def drive(terrain, start):
    veh = Vehicle(terrain)
    placement = veh.place(x=start[0], y=start[1], heading=math.pi / 2)
    return VehicleSimulator(veh, [0.5, 0.4, 0.0]).simulate(placement, t_end=6.0, dt_out=0.05)


def test_local_origin_rule():
    x, y = np.linspace(-3, 3, 7), np.linspace(-2, 6, 9)
    np.testing.assert_array_equal(local_origin(x, y), [0.0, 0.0])
    np.testing.assert_array_equal(local_origin(x + SHIFT[0], y + SHIFT[1]), [560000.0, 5400000.0])
    np.testing.assert_array_equal(local_origin(x - SHIFT[0], y), [-560100.0, -2.0 // 100 * 100])


@pytest.mark.compile
def test_drive_in_utm_equals_the_local_drive(tmp_path):
    x, y, z = bumps()
    local = DEMTerrain(x, y, z)
    utm = DEMTerrain(x + SHIFT[0], y + SHIFT[1], z)
    np.testing.assert_array_equal(local.origin, [0.0, 0.0])
    np.testing.assert_array_equal(utm.origin, [560000.0, 5400000.0])
    a = drive(local, (0.0, 0.5))
    b = drive(utm, (SHIFT[0] + 0.0, SHIFT[1] + 0.5))
    assert a.success and b.success
    assert abs(b.stats["steps"] - a.stats["steps"]) <= 0.05 * a.stats["steps"]
    # closure is at round-off level in both (rtol 1e-11), so it depends on the numbers' size: the UTM
    # grid's local coordinates run to 37 m against the local grid's 3 m, an ulp 16 times larger; and
    # the same drive computed in the file's numbers (origin (0, 0), coordinates ~5e6 m) closes at
    # least 10 times worse (measured: 1.7e-8 against 2-6e-10)
    c = drive(DEMTerrain(x + SHIFT[0], y + SHIFT[1], z, origin=(0.0, 0.0)), (SHIFT[0] + 0.0, SHIFT[1] + 0.5))
    assert b.max_closure_residual() <= 16 * a.max_closure_residual()
    assert b.max_closure_residual() <= 0.1 * c.max_closure_residual()
    files = b.file_coordinates()
    np.testing.assert_allclose(files["platform_p"][-1, :2], a.platform_p[-1, :2] + SHIFT, rtol=0, atol=1e-6)
    np.testing.assert_allclose(files["contact_point"][-1], a.contact_point[-1] + np.r_[SHIFT, 0.0], rtol=0, atol=1e-6)
    assert "final pose: P = (560012." in b.summary()
    # the file holds the file's coordinates and the origin; reading it gives the local arrays back
    p = b.to_npz(tmp_path / "utm.npz")
    with np.load(p) as f:
        np.testing.assert_array_equal(f["origin"], [560000.0, 5400000.0])
        np.testing.assert_allclose(f["platform_p"][-1, :2], a.platform_p[-1, :2] + SHIFT, atol=1e-6)
        assert f["terrain_x"][0] > 5.5e5 and f["terrain_y"][0] > 5.3e6
    back = Trajectory.from_npz(p)
    np.testing.assert_allclose(back.platform_p, b.platform_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.contact_coords, b.contact_coords, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(back.origin, b.origin)
    # figures and animations are drawn in the local numbers and labelled in the file's
    anim = back.animate(None, frames=2)
    ax = anim._fig.axes[0]   # matplotlib keeps the animation's figure there
    assert ax.xaxis.get_major_formatter()(12.0, 0) == "560012"
    assert ax.yaxis.get_major_formatter()(34.5, 0) == "5400034.5"


def test_placement_outside_is_still_refused_in_file_coordinates():
    x, y, z = bumps()
    utm = DEMTerrain(x + SHIFT[0], y + SHIFT[1], z)
    with pytest.raises(Exception, match="outside the terrain"):
        Vehicle(utm).place(x=0.0, y=0.5, heading=math.pi / 2)    # local numbers are not file coordinates


def test_a_plan_file_holds_the_file_coordinates(tmp_path):
    """plan.npz, like trajectory.npz, holds the file's coordinates: the contact points' ug, vg and P's x, y
    are the plan's local values plus the origin; the other states are unchanged."""
    from wmr_casadi.planning.plan import Plan
    from wmr_casadi.planning.settings import Goal, Limits
    rng = np.random.default_rng(0)
    names = ("u1", "v1", "ug1", "vg1", "psi1", "theta1")
    states, P = rng.normal(size=(4, len(names))), rng.normal(size=(4, 3))
    origin = np.array([560000.0, 5400000.0])
    plan = Plan(success=True, status="ok", message="", t=np.arange(4.0), inputs=np.zeros((4, 1)), states=states,
                platform_p=P, final_time=3.0, objective=0.0, iterations=1, solve_time=0.0, goal=Goal(0, 0),
                limits=Limits(), state_names=names, input_names=("theta1_dot",), origin=origin, crs="EPSG:32632")
    data = np.load(plan.to_npz(tmp_path / "plan.npz"))
    np.testing.assert_array_equal(data["states"][:, [0, 1, 4, 5]], states[:, [0, 1, 4, 5]])
    np.testing.assert_allclose(data["states"][:, 2] - origin[0], states[:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["states"][:, 3] - origin[1], states[:, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["platform_p"][:, :2] - origin, P[:, :2], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(data["platform_p"][:, 2], P[:, 2])
    np.testing.assert_array_equal(data["origin"], origin)
    assert str(data["crs"]) == "EPSG:32632"
    np.testing.assert_array_equal(plan.states, states)  # the plan itself stays local
