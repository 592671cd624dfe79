"""Planning on rough ground: plans made on the terrain as the wheel sees it, judged on the truth.

Generated rough fields (Gaussian random fields, correlation 0.3 m, on a 2 cm grid, three seeds and
two roughness levels) and the shipped rocky field.  Numbers known before the code runs: the goal's
tolerance and the limits the plan was asked to keep, checked on the re-simulation over the *true*
terrain (with contact transfers), and the dense clearance check of the exported poses: no torus
point below the ground (physics notes, section 6).
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi import DEMTerrain, Vehicle, VehicleSimulator
from wmr_casadi.grids.generate import generate_terrain
from wmr_casadi.planning.planner import Planner
from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings

pytestmark = [pytest.mark.slow, pytest.mark.compile]

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
EXTENT = (-1.6, 2.2, -0.6, 5.4)        # m: the footprint (2 m wide, the front wheel 1.5 m ahead) stays inside
START, GOAL = (0.0, 0.5), (0.4, 3.5)
TOLERANCE, TILT, STEERING = 0.05, 0.2, 0.7
PENETRATION = 1e-6                      # m: the transfers' own tolerance on the ground


def _field(seed: int, roughness: float) -> DEMTerrain:
    x, y, z = generate_terrain(EXTENT, 0.02, roughness, 0.3, seed=seed)
    return DEMTerrain(x, y, z, degree=5)


def _plan(terrain: DEMTerrain, tilt: float = TILT, goal=GOAL):
    veh = Vehicle(terrain)
    start = veh.place(*START, math.pi / 2)
    planner = Planner(veh, Goal(*goal, tolerance=TOLERANCE), Limits(tilt=tilt, steering=STEERING),
                      PlannerSettings(t_max=30.0, threads=1), start=start)
    return planner, planner.solve(start)


def _check_the_judge(planner, plan, tilt=TILT):
    """The re-simulation on the true terrain: goal, limits, and no torus point in the ground."""
    traj = plan.simulation
    assert traj is not None and traj.terrain is planner.vehicle.terrain     # judged on the truth
    assert planner.model.terrain is planner.surface.terrain is not planner.vehicle.terrain
    P = traj.platform_p[-1]
    assert math.hypot(P[0] - planner.goal.x, P[1] - planner.goal.y) <= TOLERANCE
    assert traj.max_tilt() <= tilt
    steer = [k for k, n in enumerate(traj.joint_names) if n.startswith("phi")]
    assert np.max(np.abs(traj.joints[:, steer])) <= STEERING
    assert traj.audit().max_penetration <= PENETRATION


def _straight_tilt(terrain: DEMTerrain) -> float:
    """The largest tilt of the straight drive at the plan's top speed over the path, on the truth."""
    veh = Vehicle(terrain)
    drive = VehicleSimulator(veh, [2.0, 2.0, 0.0]).simulate(veh.place(*START, math.pi / 2), t_end=5.0, dt_out=0.02)
    return drive.max_tilt()


@pytest.mark.parametrize("roughness", [0.02, 0.035])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_plans_converge_on_rough_fields_and_keep_their_limits_on_the_truth(seed, roughness):
    terrain = _field(seed, roughness)
    # a limit the straight drive keeps with room (not binding): the plan must keep it on the truth
    tilt = max(TILT, 1.5 * _straight_tilt(terrain))
    planner, plan = _plan(terrain, tilt=tilt)
    assert planner.surface.kind == "closing", planner.surface.describe()
    assert plan.solver_converged, plan.message
    assert plan.success, plan.message
    _check_the_judge(planner, plan, tilt=tilt)
    assert plan.metrics()["plan_surface"].startswith("the terrain as the wheel sees it")


def test_a_plan_across_the_rocky_field_is_judged_on_the_stones():
    rocky = DEMTerrain.from_file(PROBLEMS / "rocky_field.npz", degree=5)
    planner, plan = _plan(rocky, tilt=0.35, goal=(0.0, 4.5))
    assert plan.solver_converged, plan.message
    assert plan.success, plan.message
    _check_the_judge(planner, plan, tilt=0.35)
    assert plan.contact_transfers() > 0      # the true stones move contacts; the surface had none


def test_a_binding_tilt_limit_is_kept_or_the_planner_says_why_not():
    """0.2 rad: the straight drive over the rocky field tilts the rear wheels by 0.31 rad."""
    rocky = DEMTerrain.from_file(PROBLEMS / "rocky_field.npz", degree=5)
    planner, plan = _plan(rocky, tilt=0.2, goal=(0.0, 4.5))
    if plan.success:
        _check_the_judge(planner, plan, tilt=0.2)
    else:
        assert "re-simulated tilt" in plan.message and "limit 0.2 rad" in plan.message, plan.message
        assert plan.simulation is not None and plan.simulation.max_tilt() > 0.2


def test_the_closed_loop_of_the_example_reaches_the_goal_on_rough_ground():
    """examples/rough_ground.py: plan on the surface, execute on the true field, re-plan."""
    spec = importlib.util.spec_from_file_location("rough_ground_example", ROOT / "examples" / "rough_ground.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    loop, planner = example.run()
    assert planner.surface.kind == "closing"
    assert loop.success, loop.message
    assert loop.goal_error <= planner.goal.tolerance
    tilts = [k for k, n in enumerate(loop.joint_names) if n.startswith("delta")]
    assert np.max(np.abs(loop.joints[:, tilts])) <= planner.limits.tilt
    for piece in loop.pieces:    # every executed piece on the true ground: no torus point in it
        assert piece.terrain is planner.vehicle.terrain
        assert piece.audit().max_penetration <= PENETRATION
