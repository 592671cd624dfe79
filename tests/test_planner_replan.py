"""Receding-horizon planning: re-plans from a full state, warm-started from the previous plan
shifted in time, and the closed loop of ``examples/closed_loop.py`` (a short version).

References known before the code runs:

* a collocation polynomial evaluated at its own nodes returns its values (Lagrange interpolation), so
  the previous plan shifted by 0 s holds its states and inputs at the nodes exactly (round-off);
* Bellman's principle: the tail of a minimum-time plan is a minimum-time plan from its first state,
  so a re-plan from the state of node k at time t_k ends at T - t_k; the objective adds the input
  smoothing (weight 1e-3, ``PlannerSettings.smoothing``), which can move the optimum by that order,
  hence T - t_k to 1e-3 T, and P along the tail to a tenth of the goal tolerance (2 mm);
* the closed loop's goal tolerance (0.05 m) and tilt limit (0.01 rad), set in the example.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.scenarios.loader import load_scenario

pytestmark = pytest.mark.compile

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bumps_plan():
    scen = load_scenario(ROOT / "problems" / "plan_bumps_tilt.toml")
    scen.settings.intervals, scen.settings.threads = 20, 1
    veh = scen.vehicle()
    planner = scen.planner(veh)
    plan = planner.solve(veh.place(**scen.initial))
    assert plan.success, plan.message
    return planner, plan


def test_shift_by_zero_holds_the_plan_at_its_nodes(bumps_plan):
    planner, plan = bumps_plan
    parts = planner._unpack(planner.shifted_guess(plan, 0.0))
    np.testing.assert_allclose(parts["X"], plan.states.T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(parts["U"], plan.inputs.T, rtol=0, atol=1e-12)
    assert parts["T"][0, 0] == plan.final_time


def test_replan_from_a_state_on_the_plan_reproduces_its_tail(bumps_plan):
    planner, plan = bumps_plan
    k = 6
    new = planner.replan(plan.states[k], plan.t[k], plan)
    assert new.success, new.message                     # re-simulated from that state, within every limit
    assert abs(new.final_time - (plan.final_time - plan.t[k])) <= 1e-3 * plan.final_time
    t_prev = plan.t[k] + new.t
    tail = np.stack([np.interp(t_prev, plan.t, plan.platform_p[:, j]) for j in range(3)], 1)
    assert np.max(np.linalg.norm(new.platform_p - tail, axis=1)) <= 0.1 * planner.goal.tolerance
    np.testing.assert_array_equal(new.states[0], plan.states[k])   # it starts from the given state


def test_replan_refuses_a_state_of_the_wrong_size(bumps_plan):
    planner, plan = bumps_plan
    with pytest.raises(InputError, match=r"replan: `state` must be 21 finite numbers .* got shape \(20,\)"):
        planner.replan(plan.states[3][:-1], plan.t[3], plan)


@pytest.mark.slow
def test_closed_loop_example_reaches_its_goal_keeping_its_limits():
    spec = importlib.util.spec_from_file_location("closed_loop_example", ROOT / "examples" / "closed_loop.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    loop, planner, plant = example.run(goal_y=1.5)      # the short version: 2 m instead of 4 m
    assert loop.success, loop.message
    assert len(loop.plans) >= 2                          # it did re-plan
    P = loop.platform_p[-1]
    assert np.hypot(P[0] - 0.0, P[1] - 1.5) <= 0.05 * (1 + 1e-9)
    tilts = [k for k, n in enumerate(loop.joint_names) if n.startswith("delta")]
    assert np.max(np.abs(loop.joints[:, tilts])) <= 0.01 + 1e-9
    # the executed motion is continuous across re-plans (each piece starts where the last ended)
    for a, b in zip(loop.pieces[:-1], loop.pieces[1:]):
        np.testing.assert_allclose(b.platform_p[0], a.platform_p[-1], rtol=0, atol=1e-12)


# ---- the goal as the NLP's parameters ----------------------------------------------------------
# Reference: a planner whose goal was changed by set_goal solves the same NLP as one built for that
# goal (the goal's numbers enter the same expressions, as parameters instead of constants), so IPOPT
# takes the same iterates: equal iteration counts and states to round-off (1e-9 of their size).

@pytest.fixture(scope="module")
def goal_planners():
    from wmr_casadi.planning.planner import Planner
    from wmr_casadi.planning.settings import Goal
    scen = load_scenario(ROOT / "problems" / "plan_bumps_tilt.toml")
    scen.settings.intervals, scen.settings.threads = 12, 1
    veh = scen.vehicle()
    other = Goal(0.3, 3.0, scen.goal.tolerance)
    moved = Planner(veh, scen.goal, scen.limits, scen.settings, scen.options, scen.dt_out)
    built = Planner(veh, other, scen.limits, scen.settings, scen.options, scen.dt_out)
    return scen, veh, moved, built, other


def test_set_goal_solves_the_nlp_of_a_planner_built_for_that_goal(goal_planners):
    scen, veh, moved, built, other = goal_planners
    placement = veh.place(**scen.initial)
    moved.set_goal(other)
    a, b = moved.solve(placement), built.solve(placement)
    assert b.success, b.message
    assert a.iterations == b.iterations
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9 * np.max(np.abs(b.states)))
    assert a.goal_error_sim <= other.tolerance


def test_replan_to_a_new_goal_reaches_it(goal_planners):
    from wmr_casadi.planning.settings import Goal
    scen, veh, moved, built, other = goal_planners
    plan = built.solve(veh.place(**scen.initial))
    k = 4
    new_goal = Goal(other.x - 0.2, other.y + 0.2, other.tolerance)
    new = built.replan(plan.states[k], plan.t[k], plan, goal=new_goal)
    assert new.success, new.message                     # re-simulated: P ends within the tolerance
    assert new.goal_error_sim <= new_goal.tolerance
    assert np.hypot(new.platform_p[-1, 0] - new_goal.x, new.platform_p[-1, 1] - new_goal.y) <= new_goal.tolerance
    built.set_goal(other)


def test_set_goal_refuses_a_change_of_structure_or_a_goal_off_the_map(goal_planners):
    from wmr_casadi.planning.settings import Goal
    _, _, moved, _, _ = goal_planners
    with pytest.raises(InputError, match="built for a goal without a heading, got heading = 1.0"):
        moved.set_goal(Goal(0.3, 3.0, 0.02, heading=1.0))
    with pytest.raises(InputError, match=r"goal \(50, 3\) is outside the terrain"):
        moved.set_goal(Goal(50.0, 3.0, 0.02))
    with pytest.raises(InputError, match="`goal` must be a Goal, got tuple"):
        moved.set_goal((0.3, 3.0))


# ---- the DEM's heights as the NLP's parameters -------------------------------------------------
# Reference: the same NLP built on the new DEM from scratch (the spline coefficients enter the same
# spline evaluations, as parameters instead of constants): equal iterates to round-off.

def _mound_dem(terrain, height=0.03):
    from wmr_casadi.geometry.dem import DEMTerrain
    X, Y = np.meshgrid(terrain.x, terrain.y, indexing="ij")
    z = terrain.z + height * np.exp(-((X - 0.15) ** 2 + (Y - 1.5) ** 2) / 0.3 ** 2)
    return DEMTerrain(terrain.x + terrain.origin[0], terrain.y + terrain.origin[1], z, degree=terrain.degree,
                      origin=terrain.origin)


@pytest.mark.slow
@pytest.mark.parametrize("parameters", [False, True], ids=["rebuilt", "coefficients-as-parameters"])
def test_set_terrain_solves_the_nlp_of_a_planner_built_on_that_terrain(parameters):
    from wmr_casadi.models.vehicle import Vehicle
    from wmr_casadi.planning.planner import Planner
    scen = load_scenario(ROOT / "problems" / "plan_bumps_tilt.toml")
    scen.settings.intervals, scen.settings.threads = 12, 1
    scen.settings.terrain_parameters = parameters
    veh = scen.vehicle()
    new = _mound_dem(veh.terrain)
    moved = Planner(veh, scen.goal, scen.limits, scen.settings, scen.options, scen.dt_out)
    moved.set_terrain(new)
    assert moved._terrain_parametric == parameters
    veh_new = Vehicle(new, veh.description)
    built = Planner(veh_new, scen.goal, scen.limits, scen.settings, scen.options, scen.dt_out)
    placement = veh_new.place(**scen.initial)
    a, b = moved.solve(placement), built.solve(placement)
    assert b.success, b.message
    assert a.iterations == b.iterations
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9 * np.max(np.abs(b.states)))
    # and the mound changed the plan (the parameters reach the NLP)
    old = Planner(veh, scen.goal, scen.limits, scen.settings, scen.options, scen.dt_out).solve(veh.place(**scen.initial))
    assert np.max(np.abs(old.states - b.states)) > 1e-4
    with pytest.raises(InputError, match="must be a DEMTerrain on the planner's grid"):
        moved.set_terrain(_mound_dem(veh.terrain).__class__(veh.terrain.x[::2], veh.terrain.y[::2],
                                                              veh.terrain.z[::2, ::2]))
    from wmr_casadi.geometry.terrain import FlatTerrain
    with pytest.raises(InputError, match="got FlatTerrain"):
        moved.set_terrain(FlatTerrain())


def test_replan_on_a_changed_map_keeps_its_limits_there(goal_planners):
    scen, veh, _, built, _ = goal_planners
    plan = built.solve(veh.place(**scen.initial))
    k = 4
    mound = _mound_dem(veh.terrain, 0.02)
    new = built.replan(plan.states[k], plan.t[k], plan, terrain=mound)
    assert new.solver_converged, new.message
    assert new.goal_error_plan <= scen.goal.tolerance
    # the re-simulation ran on the new map (the planner's vehicle stands on it now): every contact
    # point lies on the mound's DEM, and the mound is under the path (the old map is mm away there)
    cp = new.simulation.contact_point            # (M, nw, 3)
    x, y, z = cp[..., 0], cp[..., 1], cp[..., 2]
    assert np.max(np.abs(z - mound.height(x, y))) <= 1e-9
    assert np.max(np.abs(z - veh.terrain.height(x, y))) >= 1e-3
    built.set_terrain(veh.terrain)
