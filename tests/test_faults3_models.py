"""Faults and bad input, round 3 (issue 24): obstacles and keep-outs, the planner's arguments and
re-plans, numbers and paths given in Python, stones, grids written with holes, events switched off.

Each test reproduces a case of the issue (said in its comment) and checks the message a user reads or
the right result, with numbers known before the code ran.  The planners here are small (N = 6, degree
2) on flat ground or a small DEM without compiled blocks, so that they build in a second.
"""
from __future__ import annotations

import ctypes.util
import math

import casadi as ca
import numpy as np
import pytest

from wmr_casadi import (DEMTerrain, FlatTerrain, Goal, Limits, Planner, PlannerSettings, Torus, Trajectory,
                        Vehicle, VehicleParams, WheelSimulator, load_scenario)
from wmr_casadi.errors import InputError, InputTypeError, PlacementError
from wmr_casadi.geometry.contact import ContactModel
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.grids.files import read_dem, write_grid
from wmr_casadi.grids.generate import add_rocks
from wmr_casadi.planning.keepouts import keepouts_from_terrain
from wmr_casadi.planning.obstacles import MAX_COORDINATE, Obstacle, signed_distance
from wmr_casadi.simulation.events import EventSettings
from wmr_casadi.simulation.stops import curvature_note

from helpers import assert_one_error_line, run_cli, write_toml

SMALL = PlannerSettings(intervals=6, degree=2, max_iter=100, threads=1, jit=False)


def star(n=5, turns=2):
    """The corners of a regular star polygon {n/turns}, every one a turn the same way."""
    return [(math.cos(math.pi / 2 + 2 * math.pi * turns * k / n), math.sin(math.pi / 2 + 2 * math.pi * turns * k / n))
            for k in range(n)]


# ----------------------------------------------------------------------------------------------
# 5, 14. obstacles: self-intersecting polygons, booleans, NaN, far away, numpy numbers
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("vertices, winds", [(star(), 2), ([(0, 0), (1, 0), (1, 1), (0, 1)] * 2, 2), (star(7, 3), 3)])
def test_a_self_intersecting_polygon_is_no_convex_obstacle(vertices, winds):
    # before: a pentagram and a square traced twice passed the convexity check (every corner turns the same
    # way), and signed_distance then called a point inside the star's arm outside
    with pytest.raises(InputError, match=rf"^obstacle `vertices` must be a convex polygon: its edges cross \(they "
                                         rf"wind {winds} times round\), got \[\["):
        Obstacle(vertices=vertices)


def test_a_convex_polygon_still_is_one_either_way_round():
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    for vertices in (square, square[::-1], np.array(square)):
        o = Obstacle(vertices=vertices)
        assert o.vertices == tuple(square) or set(o.vertices) == set(square)
        assert signed_distance(o, (0.5, 0.5)) == pytest.approx(-0.5) and signed_distance(o, (2.0, 0.5)) == 1.0


def test_booleans_and_nan_are_no_coordinates(tmp_path):
    # before: vertices = [[true, false], ...] were read as (1, 0); NaN said "must be at least 3 points"
    with pytest.raises(InputError, match=r"^obstacle `vertices\[0\]` must be \[x, y\], two numbers \(m\), got "
                                         r"\[True, False\] \(list\)$"):
        Obstacle(vertices=[[True, False], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(InputError, match=r"^obstacle `center` must be \[x, y\], two numbers \(m\), got \[True, 0\]"):
        Obstacle(center=[True, 0], radius=1.0)
    with pytest.raises(InputError, match=r"^obstacle `vertices\[1\]` must be finite numbers of at most 1e\+08 m, got "
                                         r"\[nan, 0.0\]$"):
        Obstacle(vertices=[[0.0, 0.0], [float("nan"), 0.0], [0.0, 1.0]])
    # the same in a file: the error names the file and the table
    scen = tmp_path / "p.toml"
    write_toml(scen, {"vehicle": {"kind": "3dof"}, "terrain": {"kind": "flat"},
                      "initial": {"x": 0.0, "y": 0.0, "heading": math.pi / 2, "phi3": 0.0},
                      "goal": {"x": 0.0, "y": 3.0}, "limits": {"tilt": 0.1},
                      "obstacles": [{"vertices": [[True, False], [1.0, 0.0], [0.0, 1.0]]}]})
    line = assert_one_error_line(run_cli("plan", scen, "--out", tmp_path / "o"), 1)
    assert line == (f"wmr: error: {scen}: [[obstacles]] 1: obstacle `vertices[0]` must be [x, y], two numbers (m), "
                    f"got [True, False] (list)")


def test_numpy_numbers_are_numbers_and_messages_print_them_plainly():
    # before: np.float32(0.3) and np.int64(1) were refused as radii, and messages printed np.float64(1.5)
    assert Obstacle(center=(0, 0), radius=np.float32(0.25)).radius == 0.25
    assert Obstacle(center=np.array([1.0, 2.0]), radius=np.int64(1)) == Obstacle(center=(1.0, 2.0), radius=1.0)
    veh = Vehicle(FlatTerrain(), VehicleParams(r1=np.float32(0.0625), la=np.int64(1)))
    assert veh.description.wheels[0].r1 == 0.0625
    placed = veh.place(np.float32(0.5), np.float64(0.25), np.float32(math.pi / 2), phi3=np.float64(0.0))
    np.testing.assert_allclose(placed.platform_p[:2], [0.5, 0.25], atol=1e-12)
    with pytest.raises(InputError) as exc:
        Obstacle(center=(0, 0), radius=np.float64(-1.5))
    assert str(exc.value) == "obstacle `radius` must be a finite number > 0 (m, at most 1e+08), got -1.5 (float)"
    with pytest.raises(InputError) as exc:
        VehicleParams(r1=np.float64(-1.5)).validate()
    assert str(exc.value) == "vehicle `r1` must be a positive number, got -1.5"


def test_an_obstacle_far_away_is_refused_before_the_nlp():
    # before: an obstacle 1e308 m away gave IPOPT's "Invalid_Number_Detected"
    with pytest.raises(InputError, match=r"^obstacle `center` must be finite numbers of at most 1e\+08 m, got "
                                         r"\(1e\+308, 0.0\)$"):
        Obstacle(center=(1e308, 0.0), radius=1.0)
    assert MAX_COORDINATE > 4.1e7  # more than any point of the Earth from a CRS's origin


def test_an_obstacle_off_a_utm_terrain_is_named_in_the_files_numbers():
    # before: an obstacle 7e5 m off a UTM terrain (local numbers given where the file's were meant) was
    # accepted, and never met
    x, y = 500000.0 + np.linspace(0.0, 6.0, 13), 5000000.0 + np.linspace(0.0, 8.0, 17)
    terrain = DEMTerrain(x, y, np.zeros((13, 17)))
    veh = Vehicle(terrain)
    far = Obstacle(center=(1.0, 2.0), radius=0.3).mapped(terrain.to_local)  # (1, 2) taken as file numbers
    with pytest.raises(InputError) as exc:
        Planner(veh, Goal(500003.0, 5000006.0, 0.05), Limits(), SMALL, obstacles=[far])
    gap = math.hypot(500000.0 - 1.0, 5000000.0 - 2.0) - 0.3
    assert str(exc.value) == (f"obstacle 1 (disc at (1, 2), radius 0.3 m) lies {gap:.4g} m outside the terrain "
                              f"(x in [500000, 500006], y in [5000000, 5000008] (the file's coordinates)): the "
                              f"platform never meets it there; give its coordinates in the terrain file's numbers, "
                              f"as the start's and the goal's")


def test_a_coarse_keepout_spacing_is_refused_saying_what_is_allowed():
    # before: keepout_spacing of 5 to 100 m gave numpy broadcast errors
    terrain = ExpressionTerrain("0.3 * exp(-((x - 0.5)**2 + (y - 3)**2))", domain=((-3.0, 3.0), (-1.0, 8.0)))
    for spacing in (5.0, 100.0):
        with pytest.raises(InputError) as exc:
            keepouts_from_terrain(terrain, avoid_slope_above=0.3, keepout_spacing=spacing)
        assert str(exc.value) == (f"`keepout_spacing` = {spacing:g} m is too coarse for the 6 x 9 m it samples: it "
                                  f"must be at most 2 m (four points along each side), and finer than the slopes and "
                                  f"hollows to keep out of (the default is 0.1 m, or a DEM's own grid)")
    # at the largest spacing allowed the sampling runs (and finds no sample above the limit on these 4 x 5 points)
    assert keepouts_from_terrain(terrain, avoid_slope_above=0.3, keepout_spacing=2.0) == ()


# ----------------------------------------------------------------------------------------------
# the planner: construction, a start of another vehicle, HSL
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("args, kw, message", [
    ((Vehicle(FlatTerrain()), Goal(0, 3), None), {},
     "`limits` must be a Limits (Limits(tilt=...); Limits() for the defaults), got None (NoneType)"),
    ((Vehicle(FlatTerrain()), Goal(0, 3), Limits()), {"settings": {"intervals": 8}},
     "`settings` must be a PlannerSettings (PlannerSettings(**{'intervals': 8}) from a dict), got {'intervals': 8} "
     "(dict)"),
    ((FlatTerrain(), Goal(0, 3), Limits()), {},
     "`vehicle` must be a Vehicle (Vehicle(terrain) or Vehicle(terrain, description)), got a FlatTerrain"),
    ((Vehicle(FlatTerrain()), (0, 3), Limits()), {}, "`goal` must be a Goal (Goal(x, y, tolerance)), got (0, 3) (tuple)"),
    ((Vehicle(FlatTerrain()), Goal(0, 3), Limits()), {"dt_out": np.float64(-0.5)},
     "`dt_out` must be a positive number (s), got -0.5 (float)"),
])
def test_planner_construction_names_the_argument(args, kw, message):
    # before: AttributeErrors ('NoneType' object has no attribute 'validate', 'dict' object has no attribute
    # 'validate', 'FlatTerrain' object has no attribute 'terrain')
    with pytest.raises((InputError, InputTypeError)) as exc:
        Planner(*args, **kw)
    assert str(exc.value) == message


@pytest.fixture(scope="module")
def flat_planner():
    veh = Vehicle(FlatTerrain())
    planner = Planner(veh, Goal(0.0, 1.0, 0.05), Limits(tilt=0.1), SMALL)
    placement = veh.place(0.0, 0.0, math.pi / 2, phi3=0.0)
    plan = planner.solve(placement)
    assert plan.success, plan.message
    return planner, placement, plan


def test_a_placement_of_another_vehicle_is_named(flat_planner):
    # before: a 6-DOF placement given to a 3-DOF planner gave CasADi's "mismatching shape"
    planner, _, _ = flat_planner
    six = Vehicle(FlatTerrain(), VehicleParams().description("6dof"))
    with pytest.raises(InputError) as exc:
        planner.solve(six.place(0.0, 0.0, math.pi / 2, phi1=0.1))
    assert str(exc.value) == ("`placement` holds a state of 24 numbers, but vehicle '3dof' has 21 (u1, v1, ug1, vg1, "
                              "psi1, u2, v2, ug2, vg2, psi2, u3, v3, ug3, vg3, psi3, theta1, theta2, theta3, delta1, "
                              "delta2, phi3); place this planner's vehicle (planner.vehicle.place(...))")
    with pytest.raises(InputTypeError, match=r"^`placement` must be a Placement \(from Vehicle.place\), got None"):
        planner.solve(None)


def test_a_library_that_is_not_hsl_is_refused_before_the_build():
    # before: `hsllib` naming a library that is not HSL gave "Invalid_Option" after 1134 iterations
    libm = ctypes.util.find_library("m")
    assert libm is not None
    with pytest.raises(InputError) as exc:
        Planner(Vehicle(FlatTerrain()), Goal(0, 3), Limits(), PlannerSettings(linear_solver="ma27", hsllib=libm))
    assert str(exc.value) == (f"[planner] `hsllib` = {libm!r} is not an HSL library with ma27: it does not define "
                              f"ma27ad_ or ma27ad; give the path of libhsl.so (or libcoinhsl.so), or use "
                              f"`linear_solver` = 'mumps', which comes with CasADi")


# ----------------------------------------------------------------------------------------------
# 6. re-plans: arguments, a state off the closure, a call that raises changes nothing
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("t, kind, message", [
    (float("nan"), InputError, "replan: `t` must be a finite number >= 0 (s since the start of `previous`, whose "
                               "final time is {T:.4g} s), got nan"),
    (float("inf"), InputError, "replan: `t` must be a finite number >= 0 (s since the start of `previous`, whose "
                               "final time is {T:.4g} s), got inf"),
    (-5, InputError, "replan: `t` must be a finite number >= 0 (s since the start of `previous`, whose final time is "
                     "{T:.4g} s), got -5"),
    ("1", InputTypeError, "replan: `t` must be a number (s since the start of `previous`), got '1' (str)"),
])
def test_replan_refuses_a_bad_time(flat_planner, t, kind, message):
    # before: NaN gave "cannot convert float NaN to integer"; inf and -5 IndexErrors
    planner, _, plan = flat_planner
    with pytest.raises(kind) as exc:
        planner.replan(plan.states[2], t, plan)
    assert str(exc.value) == message.format(T=plan.final_time)


def test_replan_refuses_what_is_not_a_plan(flat_planner):
    # before: previous=None or a Trajectory gave an AttributeError
    planner, _, plan = flat_planner
    hint = ("(the plan being executed, from planner.solve or planner.replan; a Trajectory is its re-simulation, "
            "`plan.simulation`)")
    with pytest.raises(InputTypeError) as exc:
        planner.replan(plan.states[2], 0.5, None)
    assert str(exc.value) == f"`previous` must be a Plan {hint}, got None (NoneType)"
    with pytest.raises(InputTypeError) as exc:
        planner.replan(plan.states[2], 0.5, plan.simulation)
    assert str(exc.value) == f"`previous` must be a Plan {hint}, got a Trajectory"


def test_replan_refuses_a_state_off_the_closure_and_leaves_the_goal(flat_planner):
    # before: a state off the vehicle's closure ran to IPOPT's iteration limit unnamed, and a replan that
    # raised had already set its new goal: planner.goal was (0.3, 2) afterwards
    planner, placement, plan = flat_planner
    before = planner.goal
    bad = np.array(plan.states[2], float)
    bad[2] += 0.2   # ug1: the contact 0.2 m from where the wheel is
    residual = planner.placement_of(bad).residual
    assert residual == pytest.approx(0.2, rel=1e-3)
    with pytest.raises(InputError) as exc:
        planner.replan(bad, plan.t[2], plan, goal=Goal(0.3, 2.0))
    assert str(exc.value) == (f"replan: `state` is not a configuration of vehicle '3dof' on the planner's terrain: "
                              f"its closure residual (the platform's equations through the wheels' contacts) is "
                              f"{residual:.3g}, more than 0.1 m (a third of the smallest wheel's radius); give the "
                              f"state of a run of this vehicle (np.r_[traj.contact_coords[k].ravel(), traj.joints[k]])")
    assert planner.goal is before and (planner.goal.x, planner.goal.y) == (0.0, 1.0)
    again = planner.solve(placement)   # the NLP's goal is the old one too
    assert again.success and np.allclose(again.platform_p[-1, :2], plan.platform_p[-1, :2], atol=1e-6)
    # a goal the planner cannot take is refused by set_goal itself, before anything changes
    with pytest.raises(InputError, match="this planner was built for a goal without a heading"):
        planner.replan(plan.states[2], plan.t[2], plan, goal=Goal(0.0, 1.0, 0.05, heading=1.0))
    assert planner.goal is before


def test_a_failed_replan_on_a_new_map_keeps_the_old_map():
    x = y = np.linspace(-2.0, 5.0, 15)
    flat = DEMTerrain(x, y, np.zeros((15, 15)))
    veh = Vehicle(flat)
    planner = Planner(veh, Goal(0.0, 1.5, 0.05), Limits(tilt=0.1), SMALL)
    placement = veh.place(0.0, 0.0, math.pi / 2, phi3=0.0)
    plan = planner.solve(placement)
    assert plan.success, plan.message
    X, Y = np.meshgrid(x, y, indexing="ij")
    mound = DEMTerrain(x, y, 0.02 * np.exp(-(X ** 2 + (Y - 1.0) ** 2) / 0.3 ** 2))
    bad = np.array(plan.states[2], float)
    bad[2] += 0.2
    with pytest.raises(InputError, match="is not a configuration of vehicle"):
        planner.replan(bad, plan.t[2], plan, terrain=mound)
    assert planner.vehicle is veh and planner.vehicle.terrain is flat
    again = planner.solve(placement)   # the NLP plans on the flat map again: the same plan
    np.testing.assert_allclose(again.states, plan.states, atol=1e-8)


# ----------------------------------------------------------------------------------------------
# 9. events = False; 10. to_npz's path
# ----------------------------------------------------------------------------------------------

def test_events_false_switches_the_search_off_and_a_wrong_type_is_refused():
    # before: `sim.events = False` was ignored (`settings or EventSettings()`), the search stayed on
    bump = ExpressionTerrain(lambda x, y: 0.04 * ca.exp(-((y - 0.6) / 0.05) ** 2))
    q0 = (math.pi / 2, 3 * math.pi / 2, 0.0, 0.0, -math.pi)

    def run(events):
        sim = WheelSimulator(Torus(0.05, 0.25), bump, [1.0, 0.0, 0.0])
        if events is not None:
            sim.events = events
        return sim.simulate(q0, t_end=4.0, dt_out=0.01)

    on, off, settings = run(None), run(False), run(EventSettings(enabled=False))
    assert len(on.contact_events) >= 1
    assert off.status == settings.status == "singular_contact" and len(off.contact_events) == 0
    assert off.message == settings.message and np.array_equal(off.t, settings.t)
    sim = WheelSimulator(Torus(0.05, 0.25), bump, [1.0, 0.0, 0.0])
    with pytest.raises(InputTypeError, match=r"^`events` must be an EventSettings \(EventSettings\(enabled=False\) "
                                             r"turns the search for second contacts off\), or true or false, got "
                                             r"'off' \(str\)$"):
        sim.events = "off"


def test_to_npz_returns_the_file_it_wrote_and_refuses_a_folder(tmp_path, flat_planner):
    # before: to_npz("out") wrote out.npz and returned "out"; beside an existing folder `out` too
    _, _, plan = flat_planner
    traj = plan.simulation
    written = traj.to_npz(tmp_path / "run")
    assert written == tmp_path / "run.npz" and written.is_file() and not (tmp_path / "run").exists()
    assert Trajectory.from_npz(written).t.shape == traj.t.shape
    assert traj.to_npz(tmp_path / "b.npz") == tmp_path / "b.npz"
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError) as exc:
        traj.to_npz(tmp_path / "out")
    assert str(exc.value) == (f"trajectory file {str(tmp_path / 'out')!r} is a folder; give a file name "
                              f"({str(tmp_path / 'out' / 'trajectory.npz')!r})")
    assert plan.to_npz(tmp_path / "plan") == tmp_path / "plan.npz"
    with pytest.raises(InputError, match="plan file .* is a folder"):
        plan.to_npz(tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.npz", "out", "plan.npz", "run.npz"]


# ----------------------------------------------------------------------------------------------
# 7, 8. stones; 15. grids with holes written
# ----------------------------------------------------------------------------------------------

def test_rocks_beyond_the_memory_limit_are_refused_with_the_guards_message(tmp_path, monkeypatch):
    # before: `terrain generate --rocks 1000000000000` ran until killed
    monkeypatch.setenv("WMR_MEMORY_LIMIT", "1G")
    x = y = np.arange(0.0, 1.0001, 0.01)
    with pytest.raises(InputError) as exc:
        add_rocks(x, y, np.zeros((101, 101)), 10 ** 12)
    # a stone of the widest kind (0.1 m) covers up to 11 grid points along an axis, +1 for where it starts
    need = 8.0 * (6 * 10 ** 12 + 4 * 10 ** 12 * 12 * 12)
    assert str(exc.value) == (f"`rocks` = 1000000000000 stones of up to 12 x 12 grid points each needs about "
                              f"{need / 2 ** 40:.1f} TB of memory, more than the limit of 1.0 GB; give fewer stones, "
                              f"narrower ones or a coarser `spacing`, or raise the limit with WMR_MEMORY_LIMIT (now 1G)")
    line = assert_one_error_line(run_cli("terrain", "generate", "--extent", "0", "1", "0", "1", "--spacing", "0.01",
                                         "--roughness", "0", "--correlation", "0.3", "--rocks", "1000000000000",
                                         "--out", tmp_path / "t.npz", timeout=60), 1)
    assert "`rocks` = 1000000000000 stones" in line and "needs about" in line and not (tmp_path / "t.npz").exists()


def test_stones_narrower_than_the_grid_are_refused_and_wider_ones_never_vanish(tmp_path):
    # before: `--rocks 20 --rock-width 1e-6 1e-6` reported "20 stones" and every height was 0
    x = y = np.arange(0.0, 2.0001, 0.05)
    with pytest.raises(InputError) as exc:
        add_rocks(x, y, np.zeros((41, 41)), 20, width=(1e-6, 1e-6))
    assert str(exc.value) == ("`rock_width` min = 1e-06 m is narrower than two grid steps (2 x 0.05 m): such a stone "
                              "can fall between the grid points and vanish; give stones at least 0.1 m wide, or a "
                              "finer `spacing` (a fifth of the narrowest stone or finer)")
    # two grid steps wide: the grid point nearest a stone's centre is within half a diagonal step of it,
    # r <= w / (2 sqrt 2), so the stone lifts it by at least A (1 - 1/2)^3 = A / 8
    for seed in range(20):
        z = add_rocks(x, y, np.zeros((41, 41)), 1, height=(0.04, 0.04), width=(0.1, 0.1), seed=seed)
        assert z.max() >= 0.04 / 8 * (1 - 1e-12), seed
    line = assert_one_error_line(run_cli("terrain", "generate", "--extent", "0", "2", "0", "2", "--spacing", "0.05",
                                         "--roughness", "0", "--correlation", "0.3", "--rocks", "20", "--rock-width",
                                         "1e-6", "1e-6", "--out", tmp_path / "t.npz"), 1)
    assert "`rock_width` min = 1e-06 m is narrower than two grid steps" in line


def test_a_grid_with_holes_is_written_with_nodata_and_an_empty_one_refused(tmp_path):
    # before: write_grid wrote `nan` into the .asc without NODATA_value (GDAL read it back as zeros), and
    # wrote an all-NaN grid
    x, y = np.arange(4) * 0.5, np.arange(3) * 0.5
    z = np.arange(12.0).reshape(4, 3)
    z[1, 2] = np.nan
    path = write_grid(tmp_path / "holes.asc", x, y, z)
    assert "NODATA_value -9999\n" in path.read_text()
    back = read_dem(path, keep_holes=True)
    np.testing.assert_array_equal(np.isnan(back.z), np.isnan(z))
    np.testing.assert_array_equal(back.z[~np.isnan(z)], z[~np.isnan(z)])
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(path) as ds:                       # GDAL sees the hole as a hole
        band = ds.read(1, masked=True)
    assert band.mask.sum() == 1 and band.mask[0, 1]        # row 0 is the north (y = 1.0), column 1 is x = 0.5
    with pytest.raises(InputError, match=r"every height is NaN: there is nothing to write"):
        write_grid(tmp_path / "none.asc", x, y, np.full((4, 3), np.nan))
    with pytest.raises(InputError, match=r"`z` must be finite or NaN \(a hole\), got inf at \(x, y\) = \(0, 0\)"):
        write_grid(tmp_path / "inf.npz", x, y, np.where(z == 0.0, np.inf, z))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["holes.asc"]


# ----------------------------------------------------------------------------------------------
# paths: None, URLs; coordinates in messages
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("url", ["https://example.com/dem.tif", "s3://bucket/dem.tif", "/vsicurl/https://x/dem.tif"])
def test_remote_files_are_not_read_and_say_so(tmp_path, url):
    # before: URLs were mangled into local paths ("DEM file 'https:/example.com/dem.tif' does not exist")
    with pytest.raises(InputError) as exc:
        DEMTerrain.from_file(url)
    assert str(exc.value) == (f"DEM file {url!r} is a URL or a GDAL virtual file (/vsi...): only local files are "
                              f"read; download it first (curl -O, or gdal_translate for a raster)")
    scen = write_toml(tmp_path / "w.toml", {"wheel": {"r1": 0.05, "r2": 0.25}, "terrain": {"kind": "dem", "file": url},
                                           "motion": {"omega": [1.0, 0.0, 0.5]}})
    with pytest.raises(InputError, match=rf"\[terrain\] `file` '{url}' is a URL or a GDAL virtual file"):
        load_scenario(scen)


def test_none_as_a_file_is_a_type_error_naming_the_file():
    # before: from_file(None) gave pathlib's "expected str, bytes or os.PathLike object, not NoneType"
    for read, label in ((DEMTerrain.from_file, "DEM file"), (load_scenario, "scenario file"),
                        (Trajectory.from_npz, "trajectory file")):
        with pytest.raises(InputTypeError) as exc:
            read(None)
        assert str(exc.value) == f"{label} must be a file name (a str or a Path), got None (NoneType)"


def test_messages_give_points_in_the_files_coordinates():
    # before: "P = (3, 1.5) is outside the terrain" on a UTM DEM where the input was (500003, 5000001.5)
    x, y = 500000.0 + np.linspace(0.0, 2.0, 21), 5000000.0 + np.linspace(0.0, 1.0, 11)
    terrain = DEMTerrain(x, y, np.zeros((21, 11)))
    with pytest.raises(PlacementError) as exc:
        Vehicle(terrain).place(500003.0, 5000001.5, 0.0)
    assert str(exc.value) == ("placement: P = (500003, 5000001.5) is outside the terrain (x in [500000, 500002], "
                              "y in [5000000, 5000001] (the file's coordinates))")
    # the stop of a singular contact names the ground point in the file's numbers too
    contact = ContactModel(Torus(0.05, 0.25), terrain)
    note = curvature_note(contact, np.array([math.pi / 2, 3 * math.pi / 2, 1.25, 0.5, -math.pi]))
    assert note.startswith("the ground at (x, y) = (500001.25, 5000000.5) is ")
