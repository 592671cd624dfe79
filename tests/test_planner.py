"""The motion planner (direct collocation + IPOPT, re-simulated with IDAS): closed forms, the
independent slip audit, the tilt-limit case on the DEM, convergence in N, warm starts and failures.

References are known before the code runs:

* conventions of :mod:`wmr_casadi.vehicle` (x along the rear axle towards wheel 1, y forward;
  positive rates drive forward; rho = r1 + r2 = 0.3 m; la = 1, ls = 1.5; P is ls/3 = 0.5 m ahead
  of the axle midpoint, in the plane of the wheel centres, so at height rho on flat ground);
* physics-notes section 3 (flat ground, zero tilt: tan phi3 = ls (a - b) / (la (a + b)), paper
  eq. 10, with a, b the rear rates theta1', theta2');
* the planner's documented transcription: the NLP tightens the goal tolerance and the tilt limit
  by ``backoff`` (10 %): tol_eff = 0.9 tol;
* elementary optimal control: the fastest way to move P by a distance D is straight at the top
  speed rho * wheel_rate, and the least quadratic effort for a fixed time is a constant speed.

Slip is measured by ``Trajectory.audit`` (finite differences of the exported poses), never read
from the model.  IPOPT runs with tol = 1e-8: at a converged point the constraints hold to about
1e-8 in their own units; the goal constraint is in m^2 (|P - goal|^2 <= tol_eff^2), so the final
distance may exceed tol_eff by up to ~1e-8 / (2 tol_eff) = 2.8e-7 m.  That is the origin of the
1e-6 relative tolerances on closed forms below.
"""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
from wmr_casadi.planning.planner import Planner
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.simulation.vehicle import VehicleSimulator
from helpers import dump_toml

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
FLAT_SIDE = PROBLEMS / "plan_flat_side.toml"
BUMPS_TILT = PROBLEMS / "plan_bumps_tilt.toml"

RHO, LA, LS = 0.3, 1.0, 1.5
BACKOFF = 0.1                       # PlannerSettings default
START = (0.0, 0.5, math.pi / 2)     # P at (0, 0.5), heading +y (the problem files' start)
SIDE_GOAL = (1.5, 3.5)              # problems/plan_flat_side.toml
PHYSICS_GROUPS = ("dynamics", "no-slip", "continuity", "closure")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def start(flat_vehicle):
    return flat_vehicle.place(*START, 0.0)


def node_indices(traj, t_nodes):
    """Indices of the re-simulation samples at the plan's node times (the grid goes through them)."""
    idx = np.searchsorted(traj.t, np.asarray(t_nodes) - 1e-9)
    idx = np.minimum(idx, len(traj.t) - 1)
    np.testing.assert_allclose(traj.t[idx], t_nodes, rtol=0, atol=1e-9)
    return idx


def one_sided_rate(t, y, i, lo, hi):
    """dy/dt at sample i from 5 samples inside [lo, hi] (one side of an input kink).

    Degree-4 interpolation (error O(dt^4)); a stencil never straddles a node, where the inputs
    have kinks and the motion is only once differentiable.
    """
    if i + 4 <= hi:
        sl = slice(i, i + 5)
    else:
        assert i - 4 >= lo, "fewer than 5 samples between two nodes"
        sl = slice(i - 4, i + 1)
    x = t[sl] - t[i]
    s = float(np.max(np.abs(x)))
    coef = np.polyfit(x / s, y[sl], 4)
    return coef[-2] / s


def assert_slip_free(traj, bound=1e-6):
    """Independent audit: relative slip of every wheel <= bound, contact on both surfaces."""
    audit = traj.audit()
    per = audit.per_wheel()
    for wheel, row in per.items():
        assert row["relative_slip"] <= bound, (wheel, row)
    # the contact point lies on the torus and on the terrain (closed forms, round-off level)
    assert audit.max_contact_residual <= 1e-9, audit.summary()


def assert_limits_hold(traj, limits, tilt_slack=1e-9):
    """Re-simulated joints and rates inside the limits.

    Rates: the table inputs interpolate node values that IPOPT keeps inside its bounds up to its
    bound relaxation (1e-8 relative), so 1e-7 relative.  Tilt/steering: the caller's slack.
    """
    assert np.max(np.abs(traj.inputs[:, :2])) <= limits.wheel_rate * (1 + 1e-7)
    assert np.max(np.abs(traj.inputs[:, 2])) <= limits.steering_rate * (1 + 1e-7)
    assert np.max(np.abs(traj.joints[:, 3:5])) <= limits.tilt + tilt_slack
    assert np.max(np.abs(traj.joints[:, 5])) <= limits.steering + 1e-9


def goal_distance(p, goal):
    return float(math.hypot(p[0] - goal[0], p[1] - goal[1]))


# --------------------------------------------------------------------------------------------
# 1. straight ahead: minimum time = straight at the rate limit (closed form)
# --------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("wheel_rate, distance, intervals", [(2.0, 4.0, 20), (1.3, 2.5, 16)])
def test_straight_goal_minimum_time_is_full_speed(flat_vehicle, start, wheel_rate, distance, intervals):
    # P's speed on flat ground is rho sqrt(((a + b)/2)^2 + (p (a - b)/(2 la))^2) (p = 0.5 m ahead of
    # the axle) <= rho * wheel_rate, with equality only for a = b = +-wheel_rate; a tilt only
    # shortens the rolling radius (r2 + r1 cos delta).  So the fastest plan drives straight at the
    # limit and stops where the (backed-off) goal disc begins:
    #     T* = (D - tol_eff) / (rho * wheel_rate),  tol_eff = tol (1 - backoff).
    tol = 0.02
    tol_eff = tol * (1 - BACKOFF)
    goal = (0.0, START[1] + distance)
    lim = Limits(wheel_rate=wheel_rate)
    plan = Planner(flat_vehicle, Goal(*goal, tol), lim, PlannerSettings(intervals=intervals, t_max=30.0)).solve(start)
    assert plan.success and plan.solver_converged, plan.message
    T_star = (distance - tol_eff) / (RHO * wheel_rate)
    # straight line: contact coordinates and joints are linear in t, which Radau collocation
    # represents exactly; what is left is IPOPT's goal tolerance (2.8e-7 m, i.e. < 1e-6 relative
    # of T*) and its bound relaxation on the rates (1e-8 relative)
    assert plan.final_time == pytest.approx(T_star, rel=1e-6)
    np.testing.assert_allclose(plan.inputs[:, :2], wheel_rate, rtol=1e-6, atol=0)
    # mirror symmetry about x = 0 (goal on the axis, symmetric start and initial guess): the
    # steering stays zero up to round-off carried through the iterations
    assert np.max(np.abs(plan.inputs[:, 2])) <= 1e-8
    assert np.max(np.abs(plan.states[:, 20])) <= 1e-8          # phi3
    assert np.max(np.abs(plan.states[:, 18:20])) <= 1e-8       # delta1, delta2
    # nodes equally spaced over [0, T]; constant inputs make the smoothing term vanish: f = T
    np.testing.assert_allclose(plan.t, np.linspace(0, plan.final_time, intervals + 1), rtol=0, atol=1e-12)
    assert plan.objective == pytest.approx(plan.final_time, rel=1e-9)
    # P ends on the axis at the edge of the backed-off goal disc, at height rho (flat ground)
    np.testing.assert_allclose(plan.platform_p[-1], [0.0, goal[1] - tol_eff, RHO], rtol=0, atol=1e-6)
    # the re-simulation (IDAS, rtol 1e-11) reproduces it: nodes agree to ~1e-9 m
    traj = plan.simulation
    assert plan.deviation <= 1e-7
    assert goal_distance(traj.platform_p[-1], goal) == pytest.approx(tol_eff, abs=1e-6)
    assert_slip_free(traj)
    assert np.max(np.abs(traj.joints[:, 3:6])) <= 1e-8


# --------------------------------------------------------------------------------------------
# 2. a goal to the side; 4. convergence in N; 5. warm start   (one set of plans, N = 10, 20, 40)
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def side_plans(flat_vehicle, start):
    """The flat side-goal problem (plan_flat_side.toml values) with N = 10, 20, 40."""
    scen = load_scenario(FLAT_SIDE)
    assert (scen.goal.x, scen.goal.y, scen.goal.tolerance) == (*SIDE_GOAL, 0.02)
    out = {}
    for N in (10, 20, 40):
        settings = PlannerSettings(intervals=N, degree=3, objective="time", t_max=scen.settings.t_max)
        planner = Planner(flat_vehicle, scen.goal, scen.limits, settings)
        out[N] = (planner, planner.solve(start))
    return out


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("N", [10, 20, 40])
def test_side_goal_plan_is_slip_free_and_reaches_the_goal(side_plans, N):
    planner, plan = side_plans[N]
    assert plan.success and plan.solver_converged, plan.message
    traj = plan.simulation
    assert traj is not None and traj.t[-1] == pytest.approx(plan.final_time, rel=1e-12)
    # the re-simulation (not the plan) reaches the goal and is slip-free by the independent audit
    assert goal_distance(traj.platform_p[-1], SIDE_GOAL) <= planner.goal.tolerance
    assert plan.goal_error_sim == pytest.approx(goal_distance(traj.platform_p[-1], SIDE_GOAL), abs=1e-12)
    assert_slip_free(traj)
    # limits in re-simulation (the plan keeps the tilts within 0.9 * 0.05, so there is margin)
    assert_limits_hold(traj, planner.limits)
    assert plan.max_tilt_sim == pytest.approx(np.max(np.abs(traj.joints[:, 3:5])), abs=1e-15)
    # the re-simulation starts at the placement: P = (0, 0.5, rho), all joints zero
    np.testing.assert_allclose(traj.platform_p[0], [0.0, 0.5, RHO], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.joints[0], 0.0, rtol=0, atol=1e-12)
    # the goal is 1.5 m to the right: the plan turns right (heading decreases from pi/2)
    fwd = traj.platform_R[-1][:, 1]
    assert math.atan2(fwd[1], fwd[0]) < math.pi / 2 - 0.1


@pytest.mark.slow
@pytest.mark.compile
def test_plan_and_resimulation_converge_as_N_grows(side_plans):
    # deviation = largest distance between planned and re-simulated P at the nodes.  Radau with
    # d = 3 has stage order 3 and node order 2d - 1 = 5 for smooth problems; the inputs are only
    # piecewise linear and minimum time saturates the steering rate inside intervals, which can
    # cut the order.  Measured: 3.3e-5, 2.3e-6, 2.0e-7 m (factors 15 and 11, order ~3.5).  We
    # assert at least second order (factor > 4 per doubling) and that N = 40 is sub-micrometre.
    dev = {N: side_plans[N][1].deviation for N in (10, 20, 40)}
    assert all(np.isfinite(v) and v > 0 for v in dev.values()), dev
    assert dev[10] / dev[20] > 4, dev
    assert dev[20] / dev[40] > 4, dev
    assert dev[40] <= 1e-6, dev
    # the optimum moves with N by no more than the discretisation error allows: final times of
    # N = 20 and 40 agree to 1e-3 relative (measured 4e-4), N = 10 is the worst
    T = {N: side_plans[N][1].final_time for N in (10, 20, 40)}
    assert abs(T[20] - T[40]) <= abs(T[10] - T[40]) + 1e-9
    assert T[20] == pytest.approx(T[40], rel=1e-3)


@pytest.mark.slow
@pytest.mark.compile
def test_warm_start_converges_faster_to_the_same_plan(side_plans, start):
    planner, cold = side_plans[20]
    warm = planner.solve(start, warm=cold)
    assert warm.success and warm.solver_converged, warm.message
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)
    # same local optimum: both stop at IPOPT tol 1e-8 on the same NLP, so the final times agree
    # far inside 1e-6 relative (measured 2.5e-8), the node positions to ~1e-6 m
    assert warm.final_time == pytest.approx(cold.final_time, rel=1e-6)
    np.testing.assert_allclose(warm.platform_p, cold.platform_p, rtol=0, atol=1e-5)


# --------------------------------------------------------------------------------------------
# 2b. coordinated steering: with the tilts held at zero only eq. 10 is slip-free
# --------------------------------------------------------------------------------------------

COORD_GOAL = (0.3, 4.5)
COORD_TILT = 1e-6


@pytest.fixture(scope="module")
def coordinated_plan(flat_vehicle, start):
    # A minimum-time plan legitimately uses the passive tilts up to the limit (the side plans
    # above reach 0.045 rad).  With Limits(tilt=1e-6) only coordinated steering is feasible.
    # The goal is a mild side goal: for the plan_flat_side.toml goal (1.5, 3.5) with tilt 1e-6
    # IPOPT does not converge (Maximum_Iterations_Exceeded after 500 iterations, ~2 min; see the
    # report), whereas this one converges in ~50 iterations with N = 20.
    lim = Limits(tilt=COORD_TILT)
    planner = Planner(flat_vehicle, Goal(*COORD_GOAL, 0.02), lim, PlannerSettings(intervals=20, t_max=30.0))
    return planner, planner.solve(start)


@pytest.mark.slow
@pytest.mark.compile
def test_coordinated_steering_keeps_tilts_zero_and_obeys_eq10(coordinated_plan):
    planner, plan = coordinated_plan
    assert plan.success and plan.solver_converged, plan.message
    traj = plan.simulation
    assert_slip_free(traj)
    assert goal_distance(traj.platform_p[-1], COORD_GOAL) <= planner.goal.tolerance
    # tilts stay at zero within 1e-6 rad: the plan bounds them at the nodes, the collocation points
    # and 4 check points per interval, and re-solves with a tighter bound when the re-simulation
    # overshoots between them; IDAS's own error on a tilt is < 1e-9 rad.  An uncoordinated plan
    # tilts by ~0.045 rad.
    assert np.max(np.abs(traj.joints[:, 3:5])) <= COORD_TILT + 1e-9
    assert_limits_hold(traj, planner.limits, tilt_slack=1e-9)

    # Eq. 10 at the nodes.  It is an instantaneous velocity relation: the front wheel's centre
    # moves with the platform, v3 = (-Omega ls + v_lat, v) in platform axes, with v = rho (a + b)/2,
    # Omega = rho (a - b)/(2 la), and it can roll only along (-sin phi3, cos phi3).  Steering
    # (phi3') turns wheel 3 about the vertical through its own contact, which moves no material
    # point of the contact: phi3' does not enter, so eq. 10 holds while phi3 changes.  What does
    # enter is the rear tilt rate: leaning a torus wheel by d(delta) rolls it on its tube and
    # moves its centre by rho d(delta) towards -x (a positive tilt leans the top to the left), so
    # v_lat = -rho delta' and
    #     tan phi3 = ls (a - b) / (la (a + b)) + 2 delta' / (a + b)        (+ O(delta^2))
    # (both rear centres sit on the platform's x axis, so delta1' = delta2').  The tilts here are
    # ~1e-6 but oscillate on the interval scale, so delta' ~ 5e-5 rad/s is not negligible against
    # 1e-6: eq. 10 alone holds only to 2 |delta'| / (a + b) ~ 2.5e-5; with the tilt-rate term the
    # residual is O(delta^2) + IDAS error + the O(dt^4) error of the one-sided stencils (~2e-9).
    idx = node_indices(traj, plan.t)
    t, J, U = traj.t, traj.joints, traj.inputs
    a, b = U[idx, 0], U[idx, 1]
    assert np.all(a + b > 1.0)                                    # driving forward throughout
    assert np.max(np.abs(U[idx, 2])) > 1e-3                      # ... and the steering moves
    rates = []
    for k, i in enumerate(idx):
        lo, hi = (idx[k], idx[k + 1]) if k + 1 < len(idx) else (idx[k - 1], idx[k])
        rates.append(one_sided_rate(t, J[:, 3:5], i, lo, hi))
    rates = np.array(rates)                                       # (N+1, 2): delta1', delta2'
    np.testing.assert_allclose(rates[:, 0], rates[:, 1], rtol=0, atol=1e-8)
    eq10 = LS * (a - b) / (LA * (a + b))
    tan_phi = np.tan(J[idx, 5])
    generalised = eq10 + 2 * rates.mean(axis=1) / (a + b)
    np.testing.assert_allclose(tan_phi, generalised, rtol=0, atol=1e-7)
    bound = np.max(2 * np.abs(rates.mean(axis=1)) / (a + b))
    assert bound <= 1e-4                                          # tilt rates are small ...
    np.testing.assert_allclose(tan_phi, eq10, rtol=0, atol=bound + 1e-7)   # ... so eq. 10 holds


@pytest.mark.slow
@pytest.mark.compile
def test_success_means_resimulated_tilt_within_the_limit(coordinated_plan):
    planner, plan = coordinated_plan
    assert plan.success
    # IDAS runs at rtol 1e-11, atol 1e-12: its own error on a tilt is < 1e-9 rad
    assert plan.max_tilt_sim <= planner.limits.tilt + 1e-9


# --------------------------------------------------------------------------------------------
# 3. the tilt-limit case on the DEM (problems/plan_bumps_tilt.toml)
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bumps_case():
    scen = load_scenario(BUMPS_TILT)
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    plan = scen.planner(veh).solve(placement)
    straight = VehicleSimulator(veh, scen.compare_inputs, scen.options).simulate(
        placement, plan.final_time, scen.dt_out)
    return scen, plan, straight


@pytest.mark.slow
@pytest.mark.compile
def test_straight_drive_breaks_the_tilt_limit_on_the_bumps(bumps_case):
    scen, plan, straight = bumps_case
    # the obvious inputs: equal rear rates at the limit, no steering (compare_inputs)
    assert [s.value[0] for s in scen.compare_inputs] == [2.0, 2.0, 0.0]
    assert straight.t[-1] == pytest.approx(plan.final_time, abs=scen.dt_out)
    assert np.max(np.abs(straight.joints[:, 3:5])) > scen.limits.tilt * 1.5   # 0.011 vs 0.006
    # it is a slip-free motion all the same (the tilts come from the terrain)
    assert_slip_free(straight)


@pytest.mark.slow
@pytest.mark.compile
def test_plan_keeps_the_tilts_within_the_limit_on_the_bumps(bumps_case):
    scen, plan, straight = bumps_case
    assert plan.success and plan.solver_converged, plan.message
    traj = plan.simulation
    goal = (scen.goal.x, scen.goal.y)
    assert goal_distance(traj.platform_p[-1], goal) <= scen.goal.tolerance
    assert_slip_free(traj)
    # the NLP bounds the tilts by 0.9 * 0.006 = 0.0054; IDAS's error is < 1e-9 rad
    tilt = np.max(np.abs(traj.joints[:, 3:5]))
    assert tilt <= scen.limits.tilt + 1e-9
    assert_limits_hold(traj, scen.limits)
    # the plan is not the straight drive in disguise: it tilts strictly less than it
    assert tilt < np.max(np.abs(straight.joints[:, 3:5])) - 0.004
    # and it still drives at (nearly) the rate limit: P cannot be faster than rho * wheel_rate
    # on a horizontal path, and the bumps add little: within 5% of the flat-ground time
    dist = goal_distance(traj.platform_p[0], goal) - scen.goal.tolerance * (1 - BACKOFF)
    T_flat = dist / (RHO * scen.limits.wheel_rate)
    assert T_flat * 0.95 <= plan.final_time <= T_flat * 1.05


# --------------------------------------------------------------------------------------------
# 8. effort objective: constant speed (closed form)
# --------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("distance, T, intervals", [(3.0, 8.0, 20), (2.0, 4.0, 12)])
def test_minimum_effort_straight_drive_is_constant_speed(flat_vehicle, start, distance, T, intervals):
    # Effort = T * mean over [0, T] of (a/W)^2 + (b/W)^2 + (phi3'/Ws)^2 (trapezoid over the nodes).
    # On flat ground |v_P|^2 = rho^2 ((a+b)^2/4 + (a-b)^2/16) <= rho^2 (a^2 + b^2)/2 (equality iff
    # a = b), and by Cauchy-Schwarz  D_eff <= int |v_P| <= rho sqrt(T int (a^2+b^2)/2):  the least
    # effort is a = b = const = D_eff / (rho T), phi3' = 0, with D_eff = D - tol_eff.  With
    # piecewise-linear inputs and trapezoid weights, the discrete optimum is the same constant.
    # Both rates: relative error of D_eff from IPOPT's goal tolerance (2.8e-7 m / 2 m) < 1e-6.
    W = 2.0
    tol = 0.02
    D_eff = distance - tol * (1 - BACKOFF)
    rate = D_eff / (RHO * T)
    assert rate < W
    lim = Limits(wheel_rate=W)
    settings = PlannerSettings(intervals=intervals, objective="effort", t_max=T)
    plan = Planner(flat_vehicle, Goal(0.0, START[1] + distance, tol), lim, settings).solve(start)
    assert plan.success and plan.solver_converged, plan.message
    assert plan.final_time == pytest.approx(T, rel=1e-7)      # fixed final time (IPOPT bound push)
    np.testing.assert_allclose(plan.inputs[:, :2], rate, rtol=1e-6, atol=0)
    assert np.max(np.abs(plan.inputs[:, 2])) <= 1e-8
    assert np.max(np.abs(plan.states[:, 20])) <= 1e-8
    # the effort itself: T * 2 (rate / W)^2 (the smoothing term vanishes for constant inputs)
    assert plan.objective == pytest.approx(T * 2 * (rate / W) ** 2, rel=2e-6)
    assert_slip_free(plan.simulation)


# --------------------------------------------------------------------------------------------
# 6. bad input and failures
# --------------------------------------------------------------------------------------------

def test_goal_outside_a_bounded_terrain_is_a_value_error():
    veh = Vehicle(FlatTerrain(domain=((-5.0, 5.0), (-5.0, 5.0))))
    with pytest.raises(ValueError, match=r"goal \(0, 20\) is outside the terrain"):
        Planner(veh, Goal(0.0, 20.0, 0.02), Limits(), PlannerSettings(intervals=4))


@pytest.mark.parametrize("kwargs, key", [
    ({"tilt": -0.05}, "tilt"), ({"steering": 0.0}, "steering"), ({"wheel_rate": float("nan")}, "wheel_rate"),
    ({"steering_rate": float("inf")}, "steering_rate")])
def test_bad_limits_name_the_key(flat_vehicle, kwargs, key):
    with pytest.raises(ValueError, match=rf"`{key}`"):
        Planner(flat_vehicle, Goal(0.0, 3.0, 0.02), Limits(**kwargs), PlannerSettings(intervals=4))


@pytest.mark.parametrize("kwargs, key", [
    ({"objective": "fast"}, "objective"), ({"intervals": 1}, "intervals"), ({"degree": 0}, "degree"),
    ({"t_max": -1.0}, "t_max"), ({"backoff": 1.0}, "backoff"), ({"hessian": "bfgs"}, "hessian")])
def test_bad_planner_settings_name_the_key(flat_vehicle, kwargs, key):
    with pytest.raises(ValueError, match=rf"`{key}`"):
        Planner(flat_vehicle, Goal(0.0, 3.0, 0.02), Limits(), PlannerSettings(**kwargs))


@pytest.mark.slow
@pytest.mark.compile
def test_unreachable_goal_is_reported_infeasible(flat_vehicle, start):
    # goal 30 m ahead, at most t_max = 5 s at rho * wheel_rate = 0.6 m/s: 3 m < 30 m
    t_max, w = 5.0, 2.0
    goal = (0.0, START[1] + 30.0)
    planner = Planner(flat_vehicle, Goal(*goal, 0.02), Limits(wheel_rate=w),
                      PlannerSettings(intervals=10, t_max=t_max))
    plan = planner.solve(start)
    assert not plan.success and not plan.solver_converged
    assert plan.status in ("Infeasible_Problem_Detected", "Restoration_Failed"), plan.status
    assert "infeasible" in plan.message and plan.status in plan.message
    # the message names the most violated constraint group, and that group is violated
    worst = max(plan.violations, key=plan.violations.get)
    assert re.search(rf"most violated constraint group: {re.escape(worst)}\b", plan.message), plan.message
    assert plan.violations[worst] > 1e-3
    # the best iterate is not a motion: its P either misses the goal, or covers more than the
    # 3 m that any real motion can in t_max -- then the kinematics must be violated
    assert plan.final_time <= t_max * (1 + 1e-6)
    travelled = goal_distance(plan.platform_p[-1], START[:2])
    if travelled > RHO * w * t_max + 0.02:
        assert max(plan.violations[g] for g in PHYSICS_GROUPS) > 1e-3, plan.violations
    else:
        assert plan.goal_error_plan > 20.0
    assert plan.simulation is None     # a failed solve is not re-simulated


def _max_iter_plan_api(vehicle, placement):
    return Planner(vehicle, Goal(*SIDE_GOAL, 0.02), Limits(),
                   PlannerSettings(intervals=10, t_max=30.0, max_iter=3)).solve(placement)


def _max_iter_plan_toml(vehicle, placement, tmp_path):
    data = _flat_side_data()
    data["planner"]["max_iter"] = 3
    data["planner"]["intervals"] = 10
    f = tmp_path / "max_iter.toml"
    f.write_text(dump_toml(data))
    scen = load_scenario(f)
    assert scen.settings.max_iter == 3
    return scen.planner(vehicle).solve(placement)


@pytest.mark.compile
@pytest.mark.parametrize("route", ["settings", "toml"])
def test_iteration_limit_is_reported_not_converged(flat_vehicle, start, tmp_path, route):
    plan = (_max_iter_plan_api(flat_vehicle, start) if route == "settings"
            else _max_iter_plan_toml(flat_vehicle, start, tmp_path))
    assert not plan.success and not plan.solver_converged
    assert plan.iterations == 3
    assert plan.status == "Maximum_Iterations_Exceeded"
    assert "not converged" in plan.message and plan.status in plan.message
    worst = max(plan.violations, key=plan.violations.get)
    assert f"most violated constraint group: {worst}" in plan.message


# --- scenario files ---------------------------------------------------------------------------

def _flat_side_data() -> dict:
    with open(FLAT_SIDE, "rb") as fh:
        return tomllib.load(fh)


def test_flat_side_file_round_trips(tmp_path):
    # guard for the error cases below: the re-written file is valid and reads back the values
    f = tmp_path / "ok.toml"
    f.write_text(dump_toml(_flat_side_data()))
    scen = load_scenario(f)
    assert (scen.goal.x, scen.goal.y, scen.goal.tolerance) == (1.5, 3.5, 0.02)
    assert (scen.limits.tilt, scen.limits.steering, scen.limits.wheel_rate, scen.limits.steering_rate) == \
        (0.05, 0.7, 2.0, 0.5)
    assert (scen.settings.intervals, scen.settings.degree, scen.settings.objective, scen.settings.t_max) == \
        (30, 3, "time", 30.0)
    assert scen.initial["x"] == 0.0 and scen.initial["y"] == 0.5 and scen.initial["phi3"] == 0.0


BAD_FILES = [
    ("limits", {"bogus": 1.0}, ValueError, r"\[limits\].*'bogus'"),
    ("limits", {"tilt": -0.05}, ValueError, r"\[limits\] `tilt`"),
    ("limits", {"tilt": "0.05"}, TypeError, r"\[limits\] `tilt`"),
    ("limits", {"wheel_rate": 0.0}, ValueError, r"\[limits\] `wheel_rate`"),
    ("planner", {"objective": "fast"}, ValueError, r"\[planner\] `objective`.*'fast'"),
    ("planner", {"intervals": 1}, ValueError, r"\[planner\].*`intervals`"),
    ("planner", {"intervals": 2.5}, TypeError, r"\[planner\] `intervals`"),
    ("planner", {"speed": 3}, ValueError, r"\[planner\].*'speed'"),
    ("planner", {"degree": 0}, ValueError, r"\[planner\].*`degree`"),
    ("planner", {"backoff": 1.0}, ValueError, r"\[planner\].*`backoff`"),
    ("planner", {"t_max": 0.0}, ValueError, r"\[planner\] `t_max`"),
    ("planner", {"hessian": "bfgs"}, ValueError, r"\[planner\] `hessian`"),
    ("goal", {"tolerance": -0.02}, ValueError, r"\[goal\] `tolerance`"),
]


@pytest.mark.parametrize("section, change, exc, pattern", BAD_FILES,
                         ids=[f"{s}-{next(iter(c))}={c[next(iter(c))]!r}" for s, c, _, _ in BAD_FILES])
def test_bad_plan_file_names_the_key(tmp_path, section, change, exc, pattern):
    data = _flat_side_data()
    data[section].update(change)
    f = tmp_path / "bad.toml"
    f.write_text(dump_toml(data))
    with pytest.raises(exc, match=pattern) as info:
        load_scenario(f)
    assert str(f) in str(info.value)


def test_goal_outside_the_file_terrain_is_named(tmp_path):
    data = _flat_side_data()
    data["terrain"]["domain"] = [[-5.0, 5.0], [-5.0, 5.0]]
    data["goal"]["y"] = 20.0
    f = tmp_path / "far.toml"
    f.write_text(dump_toml(data))
    with pytest.raises(ValueError, match=r"\[goal\] \(1\.5, 20\) is outside the terrain"):
        load_scenario(f)


def test_negative_max_iter_in_a_file_names_the_key(tmp_path):
    data = _flat_side_data()
    data["planner"]["max_iter"] = -1
    f = tmp_path / "bad.toml"
    f.write_text(dump_toml(data))
    with pytest.raises(ValueError, match=r"\[planner\].*`max_iter`"):
        load_scenario(f)
