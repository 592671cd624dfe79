"""Obstacles: discs and convex polygons that the platform footprint (the triangle of the wheel
contacts) keeps ``[limits] obstacle_margin`` from, in the plan and in its re-simulation.

References known before the code runs: the geometry written in the files below (the straight line
x = 0 from the start P = (0, 0.5) to the goal (0, 6) passes through each obstacle, so the straight
drive hits it), the margin 0.1 m, and elementary geometry: the distance between a point and a
triangle is the least distance to its edges when the point lies outside it; the footprint contains
P (P lies between the rear axle and the front wheel), so an obstacle that comes nearer the goal
than ``margin - tolerance`` makes the goal unreachable.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.planning.obstacles import Obstacle
from wmr_casadi.scenarios.loader import load_scenario
from helpers import dump_toml

MARGIN = 0.1
ROOT = Path(__file__).resolve().parents[1]


def _file(tmp_path, obstacles, goal=(0.0, 6.0)):
    data = {"vehicle": {"kind": "3dof"}, "terrain": {"kind": "flat"},
            "initial": {"x": 0.0, "y": 0.5, "heading": math.pi / 2},
            "goal": {"x": goal[0], "y": goal[1], "tolerance": 0.02},
            "limits": {"tilt": 0.05, "obstacle_margin": MARGIN},
            "planner": {"intervals": 30, "max_iter": 300}}
    # [[obstacles]] tables (numbers, lists of numbers and strings are JSON and TOML alike)
    tables = "".join("[[obstacles]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in o.items()) + "\n"
                     for o in obstacles)
    path = tmp_path / "plan.toml"
    path.write_text(dump_toml(data) + "\n" + tables)
    return path


def _edge_points(tri, n=2000):
    """Points along the edges of the triangles tri (M, 3, 2), shape (M, 3 n, 2)."""
    s = np.linspace(0.0, 1.0, n)[None, :, None]
    return np.concatenate([tri[:, i, None, :] + s * (tri[:, (i + 1) % 3, None, :] - tri[:, i, None, :])
                           for i in range(3)], axis=1)


def _inside(tri, p):
    """Whether the points p (M, 2) lie inside the triangles tri (M, 3, 2)."""
    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    c = [cross(tri[:, (i + 1) % 3] - tri[:, i], p - tri[:, i]) for i in range(3)]
    return (np.all(np.stack(c) >= 0, axis=0)) | (np.all(np.stack(c) <= 0, axis=0))


def _plan(path):
    scen = load_scenario(path)
    veh = scen.vehicle()
    plan = scen.planner(veh).solve(veh.place(**scen.initial))
    assert plan.success, plan.message
    return plan, plan.simulation.contact_point[:, :, :2]


@pytest.mark.slow
@pytest.mark.compile
def test_disc_on_the_straight_line_is_avoided_by_the_margin(tmp_path):
    center, radius = np.array([0.2, 3.0]), 0.3
    assert abs(0.0 - center[0]) < radius                     # the line of P crosses the disc
    plan, tri = _plan(_file(tmp_path, [{"center": center.tolist(), "radius": radius}]))
    assert not np.any(_inside(tri, np.broadcast_to(center, (len(tri), 2))))
    gap = np.min(np.linalg.norm(_edge_points(tri) - center, axis=-1)) - radius
    assert gap >= MARGIN - 1e-6                               # sampled edges: within 1e-6 of the true distance
    assert plan.clearance_sim[1] >= MARGIN - 1e-9
    assert abs(plan.clearance_sim[1] - gap) <= 1e-6
    # the path figure draws the obstacle: one disc patch of its centre and radius
    import matplotlib.patches
    ax = plan.plot()["plan_path"].axes[0]
    discs = [a for a in ax.patches if isinstance(a, matplotlib.patches.Circle)]
    assert len(discs) == 1 and discs[0].center == pytest.approx(tuple(center)) and discs[0].radius == radius


@pytest.mark.slow
@pytest.mark.compile
def test_polygon_on_the_straight_line_is_avoided_by_the_margin(tmp_path):
    verts = np.array([[-0.1, 2.7], [0.5, 2.7], [0.2, 3.3]])
    plan, tri = _plan(_file(tmp_path, [{"vertices": verts.tolist()}]))
    # distance between two disjoint convex polygons: attained at a vertex of one of them, so the least
    # distance of each one's vertices from the other's (densely sampled) edges
    obst = _edge_points(verts[None])[0]                                               # (3n, 2)
    from_tri = np.min(np.linalg.norm(tri[:, :, None, :] - obst[None, None], axis=-1))
    from_obst = np.min(np.linalg.norm(_edge_points(tri, 6000)[:, :, None, :] - verts[None, None], axis=-1))
    gap = min(from_tri, from_obst)
    assert gap >= MARGIN - 1e-6                               # sampled edges: within 1e-6 of the true distance
    assert abs(plan.clearance_sim[1] - gap) <= 1e-6
    assert plan.clearance_sim[1] >= MARGIN - 1e-9


def test_obstacle_covering_the_goal_is_named(tmp_path):
    path = _file(tmp_path, [{"center": [2.0, 2.0], "radius": 0.2},
                            {"vertices": [[-0.5, 5.5], [0.5, 5.5], [0.0, 6.5]]}])
    scen = load_scenario(path)
    with pytest.raises(InputError, match=r"planning is infeasible: obstacle 2 \(polygon \(-0.5, 5.5\), \(0.5, 5.5\), "
                                         r"\(0, 6.5\)\) covers the goal \(0, 6\)"):
        scen.planner()


@pytest.mark.parametrize("table, pattern", [
    ({"vertices": [[0, 0], [1, 1], [1, 0], [0, 1]]}, r"must be a convex polygon"),
    ({"center": [0, 0]}, r"`radius` must be a finite number > 0 \(m, at most 1e\+08\), got None \(NoneType\)"),
    ({"center": [0, 0], "radius": 1, "vertices": [[0, 0], [1, 0], [0, 1]]}, r"give `center` and `radius`"),
    ({"center": [0, 0], "radius": 1, "colour": "red"}, r"\[obstacles\[0\]\] has unknown key\(s\) 'colour'"),
])
def test_bad_obstacle_tables_are_named(tmp_path, table, pattern):
    with pytest.raises(InputError, match=pattern):
        load_scenario(_file(tmp_path, [table]))


def test_obstacle_orientation_is_normalised():
    cw = Obstacle(vertices=((0.0, 0.0), (0.0, 1.0), (1.0, 0.0)))
    assert cw.vertices == ((1.0, 0.0), (0.0, 1.0), (0.0, 0.0))


def test_a_start_whose_footprint_holds_an_obstacle_is_refused_naming_it():
    # P at (0.2, 2.2) heading +y: the contacts (-0.8, 2.2), (1.2, 2.2) and (0.2, 3.7) make a triangle
    # that holds the disc's centre (0.2, 3.0) (closed form: la = 1, ls = 1.5), so its clearance is 0
    from wmr_casadi.errors import InputError
    scen = load_scenario(ROOT / "problems" / "plan_obstacles_flat.toml")
    veh = scen.vehicle()
    planner = scen.planner(veh)
    start = veh.place(x=0.2, y=2.2, heading=math.pi / 2)
    with pytest.raises(InputError, match=r"the start is infeasible: its footprint \(the contacts at .*\) is 0 m "
                                         r"from obstacle 1 \(.*\), within obstacle_margin = 0.1 m"):
        planner.solve(start)


def test_a_files_infeasible_start_is_named_before_the_nlp_is_built(monkeypatch):
    # the same start as above, through the file's planner: refused before any build (with many
    # obstacles a first build compiles for minutes)
    from wmr_casadi.errors import InputError
    from wmr_casadi.planning.planner import Planner
    scen = load_scenario(ROOT / "problems" / "plan_obstacles_flat.toml")
    veh = scen.vehicle()
    start = veh.place(x=0.2, y=2.2, heading=math.pi / 2)

    def no_build(self):
        raise AssertionError("the NLP was built")
    monkeypatch.setattr(Planner, "_build", no_build)
    with pytest.raises(InputError, match=r"the start is infeasible: its footprint \(the contacts at .*\) is 0 m "
                                         r"from obstacle 1 \(.*\), within obstacle_margin = 0.1 m"):
        scen.planner(veh, start)
