"""Receding-horizon planning in closed loop: plan on a model terrain, execute on the true one, re-plan.

:func:`closed_loop` plans with a :class:`~wmr_casadi.planning.planner.Planner` whose vehicle stands
on the *model* terrain (a coarse DEM, or one with a wrong patch), executes each plan for ``period``
seconds with the simulator on the *true* terrain (the plant), and re-plans from the simulated state
(:meth:`Planner.replan`, warm-started from the plan being executed, shifted in time), until P is
within the goal's tolerance.  The executed motion is what counts: its tilts and its final position.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SimulationError
from ..models.vehicle import Placement, Vehicle
from ..results.trajectory import Trajectory
from ..simulation.vehicle import VehicleSimulator
from .planner import Planner

__all__ = ["ClosedLoop", "closed_loop"]


@dataclass
class ClosedLoop:
    """The result of :func:`closed_loop`.

    Attributes
    ----------
    success : bool
        P ended within the goal's tolerance and every executed tilt and steering angle kept its limit.
    message : str
    plans : list of Plan
        The first plan and every re-plan, in order (each's times start at its own start).
    starts : ndarray, shape (n_plans,)
        When each plan started (s, execution time).
    pieces : list of Trajectory
        The executed motion on the true terrain, one piece per plan (times from the piece's start).
    t, platform_p, joints : ndarray, shapes (M,), (M, 3), (M, nj)
        The executed motion joined (execution time).
    joint_names : tuple
    goal_error : float
        Distance of the executed P from the goal at the end (m).
    max_joint : dict
        Largest |value| of each tilt and steering joint along the execution (rad), by name.
    solve_times : list of float
        IPOPT's wall time of each plan (s).
    """

    success: bool
    message: str
    plans: list
    starts: np.ndarray
    pieces: list
    t: np.ndarray
    platform_p: np.ndarray
    joints: np.ndarray
    joint_names: tuple
    goal_error: float
    max_joint: dict = field(default_factory=dict)
    solve_times: list = field(default_factory=list)


def _state(traj: Trajectory, k: int = -1) -> np.ndarray:
    """The full state x (nx,) of sample ``k`` of a vehicle run: contact coordinates, then the joints."""
    return np.r_[traj.contact_coords[k].ravel(), traj.joints[k]]


def closed_loop(planner: Planner, plant: Vehicle, placement: Placement, period: float = 0.5,
                max_plans: int = 40, dt_out: float = 0.01) -> ClosedLoop:
    """Plan on the planner's terrain, execute on the plant's, re-plan every ``period`` seconds.

    Parameters
    ----------
    planner : Planner
        Its vehicle stands on the model terrain; its goal, limits and N are those of every re-plan.
    plant : Vehicle
        The same description on the true terrain.
    placement : Placement
        The start on the true terrain (``plant.place(...)``).
    period : float
        Time between re-plans (s).
    max_plans : int
        At most this many plans (the first one included).
    dt_out : float
        Output spacing of the executed motion (s).

    Returns
    -------
    ClosedLoop
    """
    goal, tol = planner.goal, planner.goal.tolerance
    model_start = planner.placement_of(placement.x0)
    plan = planner.solve(model_start)
    plans, starts, pieces, solve_times = [plan], [0.0], [], [plan.solve_time]
    state, now, message = placement, 0.0, ""
    while True:
        if not plan.solver_converged:
            message = f"plan {len(plans)} failed: {plan.message}"
            break
        last = plan.final_time <= period * (1 + 1e-9) or len(plans) >= max_plans
        run_for = plan.final_time if last else period
        steps = max(1, int(math.ceil(run_for / dt_out)))
        try:
            piece = VehicleSimulator(plant, plan.input_signals(), planner.sim_options).simulate(
                state, times=np.linspace(0.0, run_for, steps + 1))
        except SimulationError as exc:
            message = f"execution of plan {len(plans)} cannot start: {exc}"
            break
        pieces.append(piece)
        if not piece.success:
            message = f"execution of plan {len(plans)} stopped: {piece.message}"
            break
        now += run_for
        x = _state(piece)
        P = piece.platform_p[-1]
        if last or math.hypot(P[0] - goal.x, P[1] - goal.y) <= tol:
            break
        state = planner.placement_of(x)
        plan = planner.replan(x, run_for, plan, validate=False)
        plans.append(plan)
        starts.append(now)
        solve_times.append(plan.solve_time)
    t = np.concatenate([p.t[(1 if i else 0):] + s for i, (p, s) in enumerate(zip(pieces, starts))]) if pieces \
        else np.zeros(1)
    Pp = np.concatenate([p.platform_p[(1 if i else 0):] for i, p in enumerate(pieces)]) if pieces \
        else placement.platform_p[None, :]
    J = np.concatenate([p.joints[(1 if i else 0):] for i, p in enumerate(pieces)]) if pieces \
        else placement.x0[None, plant.layout.joint_slice]
    names = plant.layout.joint_names
    lay = plant.layout
    max_joint, over = {}, []
    for kind, bounds in (("tilt", planner.joint_bounds("tilt")), ("steer", planner.joint_bounds("steer"))):
        for k, limit in zip(lay.joint_columns(kind), bounds):
            max_joint[names[k]] = peak = float(np.max(np.abs(J[:, k])))
            if peak > limit + 1e-9 * max(1.0, limit):
                over.append(f"{names[k]} reached {peak:.4g} rad (limit {limit:g})")
    err = float(math.hypot(Pp[-1, 0] - goal.x, Pp[-1, 1] - goal.y))
    if not message:
        if err > tol * (1 + 1e-9):
            message = f"the execution ends {err:.4g} m from the goal (tolerance {tol:g} m)"
        elif over:
            message = "the execution broke a limit: " + "; ".join(over)
    success = not message
    if success:
        message = f"the goal was reached within {tol:g} m in {t[-1]:.3g} s with {len(plans)} plans, every limit kept"
    return ClosedLoop(success, message, plans, np.array(starts), pieces, t, Pp, J, names, err, max_joint,
                      solve_times)
