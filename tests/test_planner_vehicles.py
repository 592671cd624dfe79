"""Planning for every vehicle the library describes: planning files of kind '3dof', '6dof' and
'custom', limits by joint name and by class, the straight-drive inputs of any description, and the
6-DOF vehicle's singular start refused with the mechanism named.

References known before the code runs:

* the limits written in the problem files (``problems/plan_vla_caster.toml``: the caster's swing
  ``phi3 = 0.3`` by name; ``problems/plan_6dof_bumps.toml``: ``tilt = 0.05`` for every tilt, ``delta3 =
  0.04`` by name) and their goals and tolerances;
* the planner's documented back-off: the plan bounds a steering angle at ``(1 - 0.1 backoff)`` = 0.99 of
  its limit, so a plan that leans on it reaches at least 0.99 of the limit minus round-off;
* flat-ground rolling (physics-notes section 3, paper eq. 10): with the rear axle's ICR at distance
  ``R = ls / tan(phi3)`` from its midpoint, the wheel speeds are proportional to their distances from
  the ICR: rear ``R + la`` and ``R - la``, front ``sqrt(R^2 + ls^2)`` (the 6-DOF file's
  ``theta3_dot = 0.45620718977236646`` for rear rates 0.5 and 0.4);
* the 6-DOF vehicle with parallel axles at zero tilt (all steering angles 0): every wheel can tilt at
  the same rate while the platform moves sideways by ``rho = r1 + r2 = 0.3`` m per radian, with no
  wheel slipping (the vehicle rolls sideways on its tubes) - a free motion, so the velocity
  equations are singular.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.designs import design
from wmr_casadi.models.vehicle import Vehicle, VehicleParams
from wmr_casadi.planning.planner import Planner
from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.simulation.vehicle import VehicleSimulator

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
LA, LS, RHO = 1.0, 1.5, 0.3
PHI3_EQ10 = 0.16514867741462685      # paper eq. 10 for rear rates 0.5 and 0.4 (problems/vehicle_6dof_bumps.toml)


def _plan_file(path: Path):
    scen = load_scenario(path)
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    planner = scen.planner(veh)
    return scen, veh, placement, planner.solve(placement)


def _audited_slip(veh, placement, plan) -> float:
    """Largest relative slip of the plan's inputs re-simulated at 2.5 ms samples (the audit's finite
    differences resolve the caster's swing there), from the exported poses alone."""
    traj = VehicleSimulator(veh, plan.input_signals()).simulate(placement, plan.final_time, 0.0025)
    assert traj.success, traj.message
    return traj.audit().max_relative_slip


def _resimulated_peak(plan, name: str) -> float:
    traj = plan.simulation
    return float(np.max(np.abs(traj.joints[:, list(traj.joint_names).index(name)])))


@pytest.mark.compile
def test_vla_caster_plans_from_a_custom_file_and_its_resimulation_keeps_the_caster_limit():
    scen, veh, placement, plan = _plan_file(PROBLEMS / "plan_vla_caster.toml")
    assert veh.input_names == ("theta1_dot", "theta2_dot")        # the actuated joints of the description
    assert scen.joint_limits == {"phi3": 0.3}
    assert plan.success, plan.message
    traj = plan.simulation
    goal_err = math.hypot(traj.platform_p[-1, 0] - 0.5, traj.platform_p[-1, 1] - 2.5)
    assert goal_err <= 0.02 + 1e-9
    peak = _resimulated_peak(plan, "phi3")
    assert peak <= 0.3 + 1e-9                                      # the limit by name, not steering = 0.7
    assert peak >= 0.99 * 0.3 - 1e-6                               # and the plan leans on it
    # the planned rates keep the class limit wheel_rate = 2 at the nodes (so everywhere: linear between),
    # up to IPOPT's bound relaxation (1e-8 relative)
    assert np.max(np.abs(plan.inputs)) <= 2.0 * (1 + 1e-7)
    assert _audited_slip(veh, placement, plan) <= 1e-6


@pytest.mark.slow
@pytest.mark.compile
def test_6dof_vehicle_plans_from_a_file_and_its_resimulation_keeps_every_tilt_limit():
    scen, veh, placement, plan = _plan_file(PROBLEMS / "plan_6dof_bumps.toml")
    assert veh.input_names == ("theta1_dot", "theta2_dot", "theta3_dot", "phi1_dot", "phi2_dot", "phi3_dot")
    assert plan.success, plan.message
    traj = plan.simulation
    assert math.hypot(traj.platform_p[-1, 0] + 0.3, traj.platform_p[-1, 1] - 2.5) <= 0.02 + 1e-9
    for name, limit in (("delta1", 0.05), ("delta2", 0.05), ("delta3", 0.04)):
        assert _resimulated_peak(plan, name) <= limit + 1e-9, name
        assert plan.joint_limits[name] == limit
    assert _audited_slip(veh, placement, plan) <= 1e-6


def test_6dof_start_with_parallel_axles_is_refused_naming_the_sideways_roll():
    veh = Vehicle(FlatTerrain(), VehicleParams().description("6dof"))
    planner = Planner(veh, Goal(0.0, 2.0, 0.02), Limits(), PlannerSettings(intervals=4))
    with pytest.raises(InputError) as err:
        planner.solve(veh.place(0.0, 0.5, math.pi / 2))
    msg = str(err.value)
    assert "singular configuration of vehicle '6dof'" in msg
    assert "delta1' = 1, delta2' = 1, delta3' = 1" in msg           # the three tilts turning together
    assert "V_x = -0.3" in msg                                       # P moving sideways by rho per radian
    assert "axles are parallel" in msg and "roll sideways" in msg


def test_forward_inputs_follow_the_icr_of_the_held_steering():
    # the 3-DOF vehicle straight: equal rear rates 1/rho, no steering rate
    veh3 = Vehicle(FlatTerrain())
    p3 = Planner.__new__(Planner)
    p3.vehicle = veh3
    np.testing.assert_allclose(p3.forward_inputs(veh3.place(0.0, 0.5, math.pi / 2)), [1 / RHO, 1 / RHO, 0.0],
                               rtol=1e-14, atol=1e-14)
    # the 6-DOF vehicle with the front wheel at paper eq. 10: speeds in proportion R + la, R - la, sqrt(R^2 + ls^2)
    veh6 = Vehicle(FlatTerrain(), VehicleParams().description("6dof"))
    p6 = Planner.__new__(Planner)
    p6.vehicle = veh6
    u = p6.forward_inputs(veh6.place(0.0, 0.5, math.pi / 2, phi3=PHI3_EQ10))
    R = LS / math.tan(PHI3_EQ10)
    np.testing.assert_allclose(u[:3] / u[1], [(R + LA) / (R - LA), 1.0, math.hypot(R, LS) / (R - LA)], rtol=1e-12)
    np.testing.assert_allclose(u[1] / u[0], 0.4 / 0.5, rtol=1e-12)
    np.testing.assert_allclose(u[2] / u[0], 0.45620718977236646 / 0.5, rtol=1e-12)
    np.testing.assert_array_equal(u[3:], 0.0)


def test_limits_by_name_and_by_class_reach_the_planner(tmp_path):
    text = (PROBLEMS / "plan_6dof_bumps.toml").read_text()
    scen = load_scenario(PROBLEMS / "plan_6dof_bumps.toml")
    assert scen.limits.tilt == 0.05 and scen.joint_limits == {"delta3": 0.04}
    planner = Planner.__new__(Planner)
    planner.vehicle, planner.limits, planner.joint_limits = scen.vehicle(), scen.limits, scen.joint_limits
    np.testing.assert_array_equal(planner.joint_bounds("tilt"), [0.05, 0.05, 0.04])
    np.testing.assert_array_equal(planner.joint_bounds("steer"), [0.7, 0.7, 0.7])
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("delta3 = 0.04", "delta4 = 0.04").replace('file = "bumps.npz"',
                                                                          f'file = "{PROBLEMS / "bumps.npz"}"'))
    with pytest.raises(InputError, match=r"\[limits\] has unknown key\(s\) 'delta4'"):
        load_scenario(bad)
    bad.write_text(text.replace("delta3 = 0.04", "delta3 = -0.04").replace('file = "bumps.npz"',
                                                                           f'file = "{PROBLEMS / "bumps.npz"}"'))
    with pytest.raises(InputError, match=r"\[limits\] `delta3` must be > 0, got -0.04"):
        load_scenario(bad)


def test_limit_by_name_of_a_joint_the_vehicle_lacks_is_named(tmp_path):
    veh = Vehicle(FlatTerrain(), design("disk_vla_caster"))
    with pytest.raises(InputError, match=r"`delta1` is not a tilt or steering joint or an input of vehicle "
                                         r"'disk_vla_caster'; limits by name: \['phi3', 'theta1_dot', 'theta2_dot'\]"):
        Planner(veh, Goal(0.0, 2.0, 0.02), Limits(), PlannerSettings(intervals=4), joint_limits={"delta1": 0.02})
