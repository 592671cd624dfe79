"""The planner's result: a :class:`Plan` holds the solution of the NLP and its re-simulation.

It is built by :class:`~wmr_casadi.planning.planner.Planner` from the solver's iterate
(:mod:`wmr_casadi.planning.solve`) and completed by the re-simulation
(:mod:`wmr_casadi.planning.validation`); it knows how to write and draw itself.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..models.signals import Signal
from ..results.trajectory import Trajectory, npz_path
from .settings import Goal, Limits

__all__ = ["Plan"]


@dataclass(kw_only=True)
class Plan:
    """A planned input profile, its states, and its validation by re-simulation.

    Every field is keyword-only; those after ``limits`` have defaults (a plan straight from the
    solver, before :func:`~wmr_casadi.planning.validation.validate` fills the re-simulation's).

    Attributes
    ----------
    success : bool
        Solver converged *and* the re-simulation reaches the goal within every limit.
    status : str
        IPOPT's return status.
    message : str
        What happened, in a sentence (why a plan failed).
    t : ndarray, shape (N+1,)
        Node times (s).
    inputs : ndarray, shape (N+1, nu)
        Input values at the nodes, linear in between (``input_names``).
    states : ndarray, shape (N+1, nx)
        Planned states at the nodes (``state_names``).
    platform_p : ndarray, shape (N+1, 3)
        Planned P at the nodes.
    final_time, objective : float
        The plan's duration (s) and the NLP's objective at the solution.
    iterations : int
        IPOPT's iterations (summed over refinements).
    solve_time : float
        Wall-clock time of the solves (s).
    goal : Goal
        The goal, in the terrain's local coordinates.
    limits : Limits
        The limits planned under.
    goal_error_plan, goal_error_sim : float
        Distance of P from the goal at the end (m), plan and re-simulation.
    max_tilt_sim, max_steering_sim : float
        Largest |delta_i| and |phi_i| along the re-simulation (rad), between nodes too.
    deviation : float
        Largest distance between planned and re-simulated P at the nodes (m).
    simulation : Trajectory or None
        The re-simulation.
    violations : dict
        Largest violation of each constraint group at the returned iterate.
    solver_converged : bool
        IPOPT's verdict alone.
    input_names, state_names : tuple of str
        Names of the columns of ``inputs`` and ``states``.
    warm_start : dict
        The NLP's primal ``x`` and multipliers ``lam_g``, ``lam_x`` (for a warm start or a re-plan).
    origin : ndarray, shape (2,)
        The terrain's local origin in its file's coordinates: the arrays here are relative
        to it; :meth:`to_npz` and :meth:`plot` give the file's coordinates.
    crs : str or None
        The CRS of the terrain file's coordinates.
    obstacles : tuple of Obstacle
        The keep-out zones the plan avoided (drawn by :meth:`plot`).
    max_joint_sim, joint_limits : dict
        The largest |value| in re-simulation and the limit (before the back-off) of each tilt and
        steering joint, by name (rad).
    clearance_sim : dict
        The least distance between the re-simulated footprint (the contacts' triangle) and each
        obstacle (m), by its number (1, 2, ...).
    surface : str
        The surface the plan was made on, in words (:meth:`PlanSurface.describe`).
    surface_bound : float
        How much higher a wheel centre may ride on that surface than on the true ground (m).
    """

    success: bool
    status: str
    message: str
    t: np.ndarray
    inputs: np.ndarray
    states: np.ndarray
    platform_p: np.ndarray
    final_time: float
    objective: float
    iterations: int
    solve_time: float
    goal: Goal
    limits: Limits
    goal_error_plan: float = float("nan")
    goal_error_sim: float = float("nan")
    max_tilt_sim: float = float("nan")
    max_steering_sim: float = float("nan")
    deviation: float = float("nan")
    simulation: Optional[Trajectory] = None
    violations: dict = field(default_factory=dict)
    solver_converged: bool = False
    input_names: tuple = ()
    state_names: tuple = ()
    warm_start: dict = field(default_factory=dict, repr=False)
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    crs: Optional[str] = None
    obstacles: tuple = ()
    max_joint_sim: dict = field(default_factory=dict)
    joint_limits: dict = field(default_factory=dict)
    clearance_sim: dict = field(default_factory=dict)
    surface: str = "the terrain itself"
    surface_bound: float = 0.0

    def input_signals(self) -> list[Signal]:
        """The inputs as table Signals (piecewise linear with the plan's knots).

        Returns
        -------
        list of Signal
            One a column of ``inputs``.
        """
        return [Signal("table", tuple(self.inputs[:, k]), tuple(self.t)) for k in range(self.inputs.shape[1])]

    def summary_dict(self) -> dict:
        """The plan's numbers and verdict as plain Python values: :meth:`metrics`.

        Returns
        -------
        dict
        """
        return self.metrics()

    def metrics(self) -> dict:
        """The numbers this plan is judged by, computed once for ``summary.json`` and the lines that
        ``wmr plan`` prints: plain Python values, distances in m, angles in rad.

        Returns
        -------
        dict
            ``success``, ``message``, ``solver_status``, ``solver_converged``, ``iterations``,
            ``solve_time``, ``final_time``, ``objective``, ``goal_error_plan``,
            ``goal_error_simulation``, ``goal_tolerance``, ``max_tilt_simulation``, ``tilt_limit``,
            ``plan_simulation_deviation``, ``max_joint_simulation`` and ``joint_limits`` (by joint
            name), ``obstacle_clearance_simulation`` (by obstacle number), ``constraint_violations``
            (by constraint group), ``contact_transfers_simulation``, ``plan_surface`` (in words) and
            ``plan_surface_bound`` (m).
        """
        return {"success": bool(self.success), "message": self.message, "solver_status": self.status,
                "solver_converged": bool(self.solver_converged), "iterations": int(self.iterations),
                "solve_time": float(self.solve_time), "final_time": float(self.final_time),
                "objective": float(self.objective), "goal_error_plan": float(self.goal_error_plan),
                "goal_error_simulation": float(self.goal_error_sim), "goal_tolerance": self.goal.tolerance,
                "max_tilt_simulation": float(self.max_tilt_sim), "tilt_limit": self.limits.tilt,
                "plan_simulation_deviation": float(self.deviation),
                "max_joint_simulation": {k: float(v) for k, v in self.max_joint_sim.items()},
                "joint_limits": {k: float(v) for k, v in self.joint_limits.items()},
                "obstacle_clearance_simulation": {str(k): float(v) for k, v in self.clearance_sim.items()},
                "constraint_violations": {k: float(v) for k, v in self.violations.items()},
                # the re-simulation moves a wheel's contact where it meets the ground at a second point,
                # which the plan's one-contact model does not foresee; it is accepted only if the limits hold
                "contact_transfers_simulation": self.contact_transfers(),
                "plan_surface": self.surface, "plan_surface_bound": float(self.surface_bound)}

    def contact_transfers(self) -> int:
        """How many times the re-simulation moved a wheel's contact to a second point of the ground.

        Returns
        -------
        int
            0 without a re-simulation.
        """
        ev = None if self.simulation is None else self.simulation.contact_events
        return 0 if ev is None else int(len(ev))

    def to_npz(self, path: str | Path) -> Path:
        """Write ``t``, ``inputs`` (M, nu), ``input_names``, ``states`` (M, nx), ``state_names``, ``platform_p``,
        in the terrain file's coordinates (``ug``, ``vg`` and P's x, y plus ``origin``), with ``origin`` and
        ``crs``.

        Parameters
        ----------
        path : str or Path
            The ``.npz`` file; its folder is made if missing.

        Returns
        -------
        Path
            The file written: ``path``, with ``.npz`` appended if it does not end so.
        """
        path = npz_path(path, "plan")
        states = np.array(self.states, dtype=float, copy=True)
        for k, name in enumerate(self.state_names):
            if name.startswith(("ug", "vg")):
                states[:, k] += self.origin[0 if name.startswith("ug") else 1]
        platform_p = np.array(self.platform_p, dtype=float, copy=True)
        platform_p[:, :2] += self.origin
        np.savez(path, t=self.t, inputs=self.inputs, input_names=np.array(self.input_names),
                 states=states, state_names=np.array(self.state_names), platform_p=platform_p,
                 final_time=self.final_time, origin=self.origin, crs=np.array(self.crs or ""))
        return path

    def plot(self, out_dir: str | Path | None = None, compare: Optional[Trajectory] = None) -> dict:
        """Inputs over time, tilts with the limit lines, the path over the terrain.

        Parameters
        ----------
        out_dir : str or Path, optional
            Where to write the figures as PNG; None: only return them.
        compare : Trajectory, optional
            A run drawn with the plan (e.g. its execution on another terrain).

        Returns
        -------
        dict
            The figures by name.
        """
        from ..viz import plots
        return plots.finish_figures(plots.plot_plan(self, compare), out_dir, self.origin)

    def show(self, color: Optional[str] = "tilt", *, exaggeration: float = 1.0, frames: Optional[int] = None,
             time: Optional[float] = None):
        """The plan as an interactive 3-D scene (plotly): its re-simulation moving over the ground (as
        :meth:`Trajectory.show`), the planned P at the nodes, the goal and its tolerance, the obstacles
        and keep-outs on the ground.

        Parameters
        ----------
        color : str, optional
            The re-simulation's contact paths coloured by this signal; ``"tilt"`` (the default) on a
            scale from 0 to the tilt limit.
        exaggeration, frames, time
            As :meth:`Trajectory.show`.

        Returns
        -------
        plotly.graph_objects.Figure

        Raises
        ------
        InputError
            Without plotly (``pip install 'wmr-casadi[explore]'``), or for a bad value.
        """
        from ..viz.scene import plotly_objects
        plotly_objects("Plan.show()")
        from ..results.views import plan_figure
        return plan_figure(self, color=color, exaggeration=exaggeration, frames=frames, time=time)
