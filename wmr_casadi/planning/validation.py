"""Validation of a plan by re-simulation: IDAS drives the vehicle with the plan's inputs, and the
motion is audited against the goal, the joint limits and the obstacles.

:func:`validate` fills the re-simulation's fields of a :class:`~wmr_casadi.planning.plan.Plan`
(``simulation``, ``deviation``, ``goal_error_sim``, the largest joint values, the clearances) and
its verdict (``success``, ``message``); :func:`limit_ratios` says by how much the re-simulation
overshoots the joint limits, for the planner's refinements.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..models.vehicle import Placement, Vehicle
from ..simulation.integrators import IntegratorOptions
from ..simulation.vehicle import VehicleSimulator
from .obstacles import Obstacle, clearance
from .plan import Plan
from .settings import Goal

__all__ = ["limit_ratios", "validate"]


def validate(plan: Plan, placement: Placement, *, vehicle: Vehicle, goal: Goal, bounds: Mapping[str, np.ndarray],
             obstacles: Sequence[Obstacle], margin: float, intervals: int, sim_options: IntegratorOptions,
             dt_out: float, progress=None) -> Plan:
    """Re-simulate the plan's inputs with IDAS; set deviation, goal error, largest tilt and success.

    The re-simulation transfers contacts where a wheel meets the ground at a second point
    (:mod:`wmr_casadi.simulation.events`); the plan is accepted only if its limits hold on that
    motion, and the message says how many transfers there were.

    Parameters
    ----------
    plan : Plan
        Filled in place.
    placement : Placement
        The plan's start.
    vehicle : Vehicle
        On the planner's terrain.
    goal : Goal
        Local coordinates.
    bounds : mapping of str to ndarray
        The limit of each joint of the kinds 'tilt' and 'steer', in state order (rad), before the back-off.
    obstacles : sequence of Obstacle
        Obstacles and terrain keep-outs.
    margin : float
        ``limits.obstacle_margin`` (m).
    intervals : int
        The plan's N.
    sim_options : IntegratorOptions
    dt_out : float
        Largest output spacing of the re-simulation (s).
    progress : Progress, optional
        Passed to :meth:`VehicleSimulator.simulate`.

    Returns
    -------
    Plan
        ``plan``.  A re-simulation that stops early is kept in ``plan.simulation`` (``success`` False)
        and rejects the plan with its message.

    Raises
    ------
    SimulationError
        If the re-simulation cannot start (a singular velocity system at the placement).
    """
    # a uniform grid through every node: the audit's finite differences need even spacing
    per = max(1, int(math.ceil(plan.final_time / intervals / dt_out)))
    times = np.linspace(0.0, plan.final_time, intervals * per + 1)
    sim = VehicleSimulator(vehicle, plan.input_signals(), sim_options)
    traj = sim.simulate(placement, times=times, progress=progress)
    stopped = None if traj.success else traj.message
    plan.simulation = traj
    idx = np.searchsorted(traj.t, plan.t[plan.t <= traj.t[-1] + 1e-12] - 1e-12)
    idx = np.minimum(idx, len(traj.t) - 1)
    plan.deviation = float(np.max(np.linalg.norm(traj.platform_p[idx] - plan.platform_p[:len(idx)], axis=1)))
    Pf = traj.platform_p[-1]
    plan.goal_error_sim = float(math.hypot(Pf[0] - goal.x, Pf[1] - goal.y))
    tilt_cols = vehicle.layout.joint_columns("tilt")
    steer_cols = vehicle.layout.joint_columns("steer")
    plan.max_tilt_sim = float(np.max(np.abs(traj.joints[:, tilt_cols]), initial=0.0))
    # the re-simulation may exceed a limit only by round-off, never by a fraction of it
    slack = lambda limit: 1e-9 * max(1.0, limit)
    problems = []
    if stopped:
        problems.append(f"the re-simulation stopped: {stopped}")
    if plan.goal_error_sim > goal.tolerance + slack(goal.tolerance):
        problems.append(f"the re-simulation misses the goal by {plan.goal_error_sim:.4g} m "
                        f"(tolerance {goal.tolerance:g} m)")
    plan.max_steering_sim = float(np.max(np.abs(traj.joints[:, steer_cols]), initial=0.0))
    names = vehicle.layout.joint_names
    for kind, what, cols in (("tilt", "tilt", tilt_cols), ("steer", "steering", steer_cols)):
        for k, limit in zip(cols, bounds[kind]):
            plan.joint_limits[names[k]] = float(limit)
            plan.max_joint_sim[names[k]] = peak = float(np.max(np.abs(traj.joints[:, k]), initial=0.0))
            if peak > limit + slack(limit):
                problems.append(f"the re-simulated {what} {names[k]} reaches {peak:.4g} rad (limit {limit:g} rad)")
    for j, o in enumerate(obstacles):
        plan.clearance_sim[j + 1] = gap = float(np.min(clearance(o, traj.contact_point[:, :, :2])))
        if gap < margin - 1e-9 * max(1.0, margin):
            problems.append(f"the re-simulated footprint comes within {gap:.4g} m of obstacle {j + 1} "
                            f"({o.describe(vehicle.terrain)}; obstacle_margin {margin:g} m)")
    plan.success = not problems
    plan.message = ("plan reaches the goal within every limit in re-simulation" if plan.success
                    else "plan rejected: " + "; ".join(problems))
    moved = plan.contact_transfers()
    if moved:   # the plan's one-contact model does not foresee them: say so, whatever the verdict
        plan.message += (f" (the re-simulation moved a wheel's contact to a second point of the ground "
                         f"{moved} time{'s' if moved > 1 else ''})")
    return plan


def limit_ratios(plan: Plan, vehicle: Vehicle, bounds: Mapping[str, np.ndarray]) -> tuple[float, float]:
    """The smallest ratio of limit to re-simulated extreme over the tilt joints, and over the
    steering joints (inf for a kind without joints): below 1, a joint overshoots its limit.

    Parameters
    ----------
    plan : Plan
        Validated (its ``max_joint_sim``).
    vehicle : Vehicle
    bounds : mapping of str to ndarray
        The limit of each joint of the kinds 'tilt' and 'steer', in state order (rad).

    Returns
    -------
    (float, float)
        Tilt, steering.
    """
    out = []
    for kind in ("tilt", "steer"):
        names = [vehicle.layout.joint_names[k] for k in vehicle.layout.joint_columns(kind)]
        ratios = [lim / max(plan.max_joint_sim.get(n, 0.0), 1e-300) for n, lim in zip(names, bounds[kind])]
        out.append(min(ratios, default=math.inf))
    return tuple(out)
