"""Slip-free motion planning under tilt-joint limits: direct collocation on the vehicle DAE.

The transcription collocates the *same* CasADi expressions that IDAS
integrates (:meth:`wmr_casadi.vehicle.Vehicle.kinematics`, the graph behind
``vehicle_ode`` and ``vehicle_alg``; on a spline terrain with the height jets
as inputs, as in :func:`wmr_casadi.integrate.spline_dae`).  On ``N`` intervals
of Radau collocation of degree ``d``:

* states at the nodes and at the collocation points, algebraic variables
  (platform twist, passive rates) at the collocation points, where the
  no-slip equations hold;
* inputs ``theta1', theta2', phi3'`` **piecewise linear**: one value per node,
  linear in between (continuous, so IDAS re-simulates them without restarts,
  as a table signal with the same knots);
* position-level closure at every node, by a projection: the state at node
  ``k+1`` is the end of the collocation polynomial plus ``G^T mu_k``, with
  ``G`` the Jacobian of the 12 closure residuals, and the residuals vanish
  there (a discrete form of the Gear-Gupta-Leimkuhler stabilisation; adding
  the residuals alone would over-constrain the NLP, see casadi-notes);
* limits: tilts and the steering angle at nodes, collocation points and
  extra points in between (the collocation polynomial), with a small
  back-off so that the re-simulation stays inside; rates at the nodes (hence
  everywhere); every contact inside the terrain's domain;
* goal: P's horizontal position within the tolerance (and the heading, if given);
* obstacles (:mod:`wmr_casadi.planning.obstacles`): per interval and obstacle a separating line
  that keeps every contact point (hence the footprint, their triangle) ``obstacle_margin`` away.

Any vehicle description plans (the inputs are its actuated joint rates); the limits apply by class
(``tilt``, ``steering``, ``wheel_rate``, ``steering_rate``) or by joint name (``joint_limits``).
:meth:`Planner.replan` re-solves from the full state of a running vehicle, warm-started from the
plan being executed (:mod:`wmr_casadi.planning.receding` runs the closed loop).

The NLP's Jacobian and the exact Hessian of its Lagrangian are assembled
from the derivative blocks of one interval, built once, so that an IPOPT
iteration costs time linear in ``N``
(the blocks and the variable layout: :mod:`wmr_casadi.planning.collocation`).

Every plan is re-simulated with IDAS and audited; a plan whose
re-simulation misses the goal or breaks a limit is reported as a failure.
"""
from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping, Optional, Sequence

import casadi as ca
import numpy as np

from ..errors import InputError, SimulationError
from ..simulation.integrators import IntegratorOptions
from ..interrupts import interruptible
from ..progress import as_progress
from ..results.trajectory import Trajectory
from ..models.signals import Signal
from ..models.vehicle import Placement, Vehicle
from ..simulation.vehicle import VehicleSimulator
from .collocation import JET_SIZE, IntervalBlock, VariableLayout, compiled_interval, lagrange_weights
from .keepouts import keepouts_from_terrain
from .obstacles import Obstacle, check_clear, clearance, point_text
from .settings import Goal, Limits, PlannerSettings

#: The NLP's parameters: the goal's x, y and the cosine and sine of its heading.
GOAL_PARAMETERS = 4

__all__ = ["Plan", "Planner", "plan_motion", "check_start"]



@dataclass
class Plan:
    """A planned input profile, its states, and its validation by re-simulation.

    Attributes
    ----------
    success : bool
        Solver converged *and* the re-simulation reaches the goal within every limit.
    status : str
        IPOPT's return status.
    message : str
    t : ndarray, shape (N+1,)
        Node times (s).
    inputs : ndarray, shape (N+1, nu)
        Input values at the nodes, linear in between (``input_names``).
    states : ndarray, shape (N+1, nx)
        Planned states at the nodes (``state_names``).
    platform_p : ndarray, shape (N+1, 3)
        Planned P at the nodes.
    final_time, objective, iterations, solve_time
    goal_error_plan, goal_error_sim : float
        Distance of P from the goal at the end (m), plan and re-simulation.
    max_tilt_sim, max_steering_sim : float
        Largest |delta_i| and |phi_i| along the re-simulation (rad), between nodes too.
    max_joint_sim, joint_limits : dict
        The largest |value| in re-simulation and the limit (before the back-off) of each tilt and
        steering joint, by name (rad).
    clearance_sim : dict
        The least distance between the re-simulated footprint (the contacts' triangle) and each
        obstacle (m), by its number (1, 2, ...).
    deviation : float
        Largest distance between planned and re-simulated P at the nodes (m).
    simulation : Trajectory or None
    violations : dict
        Largest violation of each constraint group at the returned iterate.
    origin : ndarray, shape (2,)
        The terrain's local origin in its file's coordinates: the arrays here are relative
        to it; :meth:`to_npz` and :meth:`plot` give the file's coordinates.
    crs : str or None
        The CRS of the terrain file's coordinates.
    obstacles : tuple of Obstacle
        The keep-out zones the plan avoided (drawn by :meth:`plot`).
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

    def input_signals(self) -> list:
        """The inputs as table Signals (piecewise linear with the plan's knots)."""
        return [Signal("table", tuple(self.inputs[:, k]), tuple(self.t)) for k in range(self.inputs.shape[1])]

    def summary_dict(self) -> dict:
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
                "contact_transfers_simulation": self.contact_transfers()}

    def contact_transfers(self) -> int:
        """How many times the re-simulation moved a wheel's contact to a second point of the ground."""
        ev = None if self.simulation is None else self.simulation.contact_events
        return 0 if ev is None else int(len(ev))

    def to_npz(self, path) -> Path:
        """Write ``t``, ``inputs`` (M, nu), ``input_names``, ``states`` (M, nx), ``state_names``, ``platform_p``,
        in the terrain file's coordinates (``ug``, ``vg`` and P's x, y plus ``origin``), with ``origin`` and
        ``crs``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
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

    def plot(self, out_dir=None, compare: Optional[Trajectory] = None) -> dict:
        """Inputs over time, tilts with the limit lines, the path over the terrain."""
        from ..viz import plots
        return plots.finish_figures(plots.plot_plan(self, compare), out_dir, self.origin)


class Planner:
    """Direct-collocation planner for one vehicle, goal and set of limits (build once, solve often).

    Parameters
    ----------
    vehicle : Vehicle
    goal : Goal
    limits : Limits
    settings : PlannerSettings, optional
    sim_options : IntegratorOptions, optional
        Used for the initial guess and the re-simulation.
    dt_out : float
        Output spacing of the re-simulation (s).
    joint_limits : mapping, optional
        Limits of single tilt or steering joints (``delta1``) or inputs (``theta1_dot``) by name.
    obstacles : sequence of Obstacle, optional
        Discs and convex polygons that the footprint keeps ``limits.obstacle_margin`` from.
    keepouts : sequence of KeepOut, optional
        The terrain keep-outs of ``limits.avoid_slope_above`` / ``avoid_curvature_above``, kept out of
        as obstacles; None: made here from the terrain
        (:func:`~wmr_casadi.planning.keepouts.keepouts_from_terrain`).
    """

    def __init__(self, vehicle: Vehicle, goal: Goal, limits: Limits, settings: PlannerSettings | None = None,
                 sim_options: IntegratorOptions | None = None, dt_out: float = 0.01,
                 joint_limits: Mapping[str, float] | None = None, obstacles: Sequence[Obstacle] = (),
                 keepouts: Sequence[Obstacle] | None = None):
        self.vehicle, self.goal, self.limits = vehicle, goal, limits
        self.obstacles = tuple(obstacles) + tuple(keepouts or ())
        self._make_keepouts = keepouts is None
        #: Limits of single joints by name, over the class limits of ``limits`` (see :meth:`joint_bounds`)
        self.joint_limits = dict(joint_limits or {})
        self.settings = settings or PlannerSettings()
        self.settings.validate()
        self.sim_options = sim_options or IntegratorOptions()
        self.dt_out = dt_out
        self._check_inputs()
        self._build()

    def _check_inputs(self) -> None:
        if self.vehicle.description.slip != "none":
            raise InputError(f"the planner plans slip-free motion; vehicle '{self.vehicle.description.name}' "
                             f"has slip = {self.vehicle.description.slip!r}")
        self.limits.validate()
        for j, o in enumerate(self.obstacles):
            if not isinstance(o, Obstacle):
                raise InputError(f"obstacles[{j}] must be an Obstacle, got {type(o).__name__}")
        goal = self._local_goal(self.goal)   # validated, in the terrain's coordinates, clear of the obstacles
        if self._make_keepouts:   # each keep-out checks the goal itself, naming why it keeps out
            self.obstacles += keepouts_from_terrain(
                self.vehicle.terrain, **self.limits.keepout_settings(), goal=(goal.x, goal.y),
                margin=self.limits.obstacle_margin, goal_tolerance=goal.tolerance)
        self.goal = goal
        self._check_joint_limits()
        self._check_linear_solver()

    def _check_linear_solver(self) -> None:
        """Refuse an HSL solver whose library cannot be loaded (IPOPT would only say "Invalid_Option"
        after the build)."""
        s = self.settings
        if not s.linear_solver.startswith("ma"):
            return
        lib = s.hsllib or "libhsl.so"  # IPOPT's default name
        try:
            ctypes.CDLL(lib)
        except OSError as err:
            raise InputError(f"[planner] `linear_solver` = {s.linear_solver!r} needs the HSL library, and "
                             f"`hsllib` = {lib!r} could not be loaded ({err}); give the path of libhsl.so "
                             f"(or libcoinhsl.so) as `hsllib`, or use 'mumps', which comes with CasADi") from None

    def _local_goal(self, goal: Goal) -> Goal:
        """``goal`` validated and moved to the terrain's local coordinates; an error if an obstacle
        covers it or it is off the terrain."""
        if not isinstance(goal, Goal):
            raise InputError(f"`goal` must be a Goal, got {type(goal).__name__}")
        goal.validate()
        origin = self.vehicle.terrain.file_origin  # the goal is in the file's coordinates, the model in the terrain's
        file_goal = point_text(origin)(goal.x - origin[0], goal.y - origin[1])  # the goal as given
        if origin[0] or origin[1]:
            goal = replace(goal, x=goal.x - float(origin[0]), y=goal.y - float(origin[1]))
        check_clear(self.obstacles, (goal.x, goal.y), "the goal", self.limits.obstacle_margin, goal.tolerance, origin)
        terr = self.vehicle.terrain
        if not terr.contains(goal.x, goal.y):
            raise InputError(f"goal {file_goal} is outside the terrain ({terr.describe_domain()})")
        return goal

    def _check_joint_limits(self) -> None:
        lay = self.vehicle.layout
        named = [lay.joint_names[k] for kind in ("tilt", "steer") for k in lay.joint_columns(kind)]
        named += list(self.vehicle.input_names)
        for name, value in self.joint_limits.items():
            if name not in named:
                raise InputError(f"limits: `{name}` is not a tilt or steering joint or an input of vehicle "
                                 f"'{self.vehicle.description.name}'; limits by name: {named}")
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) \
                    or value <= 0:
                raise InputError(f"limits `{name}` must be a finite number > 0, got {value!r}")

    # transcription ---------------------------------------------------------
    def _rate_limits(self) -> list:
        """Bound on each input: by its name (``theta1_dot``) in ``joint_limits``, else ``wheel_rate`` for
        wheel spins and ``steering_rate`` for every other actuated joint."""
        lim, lay = self.limits, self.vehicle.layout
        kinds = {j[0]: j[1] for j in lay.joints}
        return [self.joint_limits.get(f"{n}_dot", lim.wheel_rate if kinds[n] == "spin" else lim.steering_rate)
                for n in lay.actuated]

    def joint_bounds(self, kind: str) -> np.ndarray:
        """The limit of each free joint of ``kind`` ('tilt' or 'steer'), shape (n_kind,), in state order:
        its own from ``joint_limits`` (by name, ``delta1``), else the class limit (``tilt``, ``steering``)."""
        lay = self.vehicle.layout
        default = self.limits.tilt if kind == "tilt" else self.limits.steering
        return np.array([self.joint_limits.get(lay.joint_names[k], default) for k in lay.joint_columns(kind)],
                        float)

    def _backed_off_limits(self) -> tuple:
        """Tilt and steering bounds of the plan, per joint (arrays in state order): the limits less the back-off."""
        s = self.settings
        # a steering angle is quadratic between nodes (its rate is linear): a smaller back-off suffices
        return self.joint_bounds("tilt") * (1 - s.backoff), self.joint_bounds("steer") * (1 - 0.1 * s.backoff)

    def _build(self) -> None:
        """The NLP on ``V``, its exact derivatives and the IPOPT solver."""
        veh, s = self.vehicle, self.settings
        self._N, self._d = s.intervals, s.degree
        block = compiled_interval if s.jit else IntervalBlock
        self._interval = block(veh, s.degree, s.check_points, tuple(o.structure for o in self.obstacles))
        self._variables = VariableLayout(veh, s.intervals, s.degree, len(self.obstacles))
        self._tau = self._interval.tau
        self._shapes = self._variables.shapes  # (name, (rows, cols)) of each block of V, for older callers
        self._tilt_eff, self._steer_eff = self._backed_off_limits()
        # on a DEM the spline coefficients can be parameters too (set_terrain): the goal's come first
        terrain = veh.terrain
        self._terrain_parametric = (s.terrain_parameters and self._interval.uses_jets
                                    and hasattr(terrain, "parametric_jet_derivatives"))
        self._terrain_c = terrain.spline_coefficients() if self._terrain_parametric else np.zeros(0)
        goal, objective = self._goal_block(), self._objective_block()
        self._lbg, self._ubg, self._g_groups = self._constraint_bounds(goal)
        V, p = ca.MX.sym("V", self._variables.size), ca.MX.sym("p", GOAL_PARAMETERS + len(self._terrain_c))
        g, jac_g, hess_lag = self._assemble(V, p, goal, objective)
        self._nlp_opts = self._ipopt_options(jac_g, hess_lag)
        self._nlp = {"x": V, "p": p, "f": objective.value(V), "g": g}
        self._solver = ca.nlpsol("planner", "ipopt", self._nlp, self._nlp_opts)
        self._warm_solver = None
        self._reporting: dict = {}  # solver variants with an iteration callback, built when progress is shown
        self._P_nodes = veh.outputs.map(s.intervals + 1)

    def _goal_block(self) -> "_Block":
        """P's squared horizontal distance from the goal (and the heading) on the last node's state.

        The goal enters as the NLP's parameters ``(x, y, cos heading, sin heading)`` and its tolerances
        as bounds of g, so :meth:`set_goal` changes it without building anything."""
        veh = self.vehicle
        xN, pg, c = ca.MX.sym("xN", veh.nx), ca.MX.sym("goal", GOAL_PARAMETERS), ca.MX.sym("c", len(self._terrain_c))
        if self._terrain_parametric:
            jet = veh.terrain.parametric_jet()
            outN = veh.outputs_jets(xN, ca.horzcat(*[jet(xN[k:k + 2], c) for k in veh.layout.contact_sites]))
        else:
            outN = veh.outputs(xN)
        P_end, Rp_end = outN[5], outN[4]
        terms = [(P_end[0] - pg[0]) ** 2 + (P_end[1] - pg[1]) ** 2]
        if self.goal.heading is not None:
            fwd = Rp_end[:, 1]
            terms += [pg[2] * fwd[1] - pg[3] * fwd[0], pg[2] * fwd[0] + pg[3] * fwd[1]]
        gg = ca.vertcat(*terms)
        lam = ca.MX.sym("lam_goal", gg.numel())
        Jg = ca.jacobian(gg, xN)
        Hg = ca.triu(ca.hessian(ca.dot(lam, gg), xN)[0])
        lower, upper = self._goal_bounds(self.goal)
        return _Block(value=ca.Function("goal", [xN, pg, c], [gg, ca.vec(Jg.nz[:])]),
                      hessian=ca.Function("goal_hessian", [xN, lam, pg, c], [ca.vec(Hg.nz[:])]),
                      hess=_triplet(Hg), jac=_triplet(Jg), lower=lower, upper=upper)

    def _goal_bounds(self, goal: Goal) -> tuple:
        """Bounds (ng,) of the goal's rows of g: P within the backed-off tolerance, the heading's sine
        within ``sin(heading_tolerance)`` and its cosine positive."""
        tol_eff = goal.tolerance * (1 - self.settings.backoff)
        lower, upper = [-np.inf], [tol_eff ** 2]
        if goal.heading is not None:
            st = math.sin(goal.heading_tolerance)
            lower += [-st, 0.0]
            upper += [st, np.inf]
        return np.array(lower), np.array(upper)

    def _parameters(self) -> np.ndarray:
        """The NLP's parameters: the goal's (GOAL_PARAMETERS,), then the terrain's spline coefficients."""
        h = self.goal.heading or 0.0
        return np.r_[self.goal.x, self.goal.y, math.cos(h), math.sin(h), self._terrain_c]

    def set_goal(self, goal: Goal) -> None:
        """Plan to ``goal`` from now on, without rebuilding the NLP (its position and tolerances are
        parameters and bounds).

        Parameters
        ----------
        goal : Goal
            In the terrain file's coordinates, as for the constructor.  It must have a heading if and
            only if the planner's goal had one (that changes the NLP's rows).
        """
        if not isinstance(goal, Goal):
            raise InputError(f"`goal` must be a Goal, got {type(goal).__name__}")
        if (goal.heading is None) != (self.goal.heading is None):
            have = "with" if self.goal.heading is not None else "without"
            raise InputError(f"`goal`: this planner was built for a goal {have} a heading, got heading = "
                             f"{goal.heading!r}; a goal heading adds rows to the NLP, so build a new Planner")
        goal = self._local_goal(goal)
        lower, upper = self._goal_bounds(goal)
        start = self._N * self._interval.n_residuals
        self._lbg[start:], self._ubg[start:] = lower, upper
        self.goal = goal

    def set_terrain(self, terrain) -> None:
        """Plan on ``terrain`` from now on (a new map of the same ground).

        With ``settings.terrain_parameters`` its spline coefficients are the NLP's parameters and
        nothing is rebuilt; otherwise the NLP's graph is assembled again from the interval blocks
        (compiled blocks come from the disk cache: no compilation, about the warm build time).  The
        vehicle for the initial guess and the re-simulation is made anew on ``terrain`` (same
        description).  Obstacles stay as they are, terrain keep-outs included (made from the first
        map: their number is part of the NLP's structure).

        Parameters
        ----------
        terrain : DEMTerrain
            On the grid of the planner's terrain: the same points, degree and origin
            (``DEMTerrain(x, y, new_heights)`` with the old ``x`` and ``y``).
        """
        old = self.vehicle.terrain
        if not hasattr(old, "same_grid"):
            raise InputError(f"`terrain`: this planner's terrain is a {type(old).__name__}, not a DEMTerrain; "
                             f"only a DEM's heights can change, other terrains need a new Planner")
        if not old.same_grid(terrain):
            if not isinstance(terrain, type(old)):
                got = type(terrain).__name__
            else:
                got = (f"{len(terrain.x)} x {len(terrain.y)} points of degree {terrain.degree} over "
                       f"{terrain.describe_domain()}")
            raise InputError(f"`terrain` must be a DEMTerrain on the planner's grid ({len(old.x)} x {len(old.y)} "
                             f"points of degree {old.degree} over {old.describe_domain()}), got {got}; "
                             f"another grid needs a new Planner")
        self.vehicle = Vehicle(terrain, self.vehicle.description)
        if self._terrain_parametric:
            self._terrain_c = terrain.spline_coefficients()
            self._P_nodes = self.vehicle.outputs.map(self._N + 1)
        else:
            self._build()

    def _objective_block(self) -> "_Block":
        """T (or the effort) plus input smoothing, on ``V`` directly (it is quadratic)."""
        s, N, nu = self.settings, self._N, self.vehicle.nu
        Vs = ca.SX.sym("V", self._variables.size)
        Ts = Vs[self._variables.offsets["T"]]
        u0 = self._variables.offsets["U"]
        Us = ca.reshape(Vs[u0:u0 + nu * (N + 1)], nu, N + 1)
        scale = ca.DM(self._rate_limits())
        reg = s.smoothing * ca.sumsqr((Us[:, 1:] - Us[:, :-1]) / ca.repmat(scale, 1, N))
        if s.objective == "time":
            fs = Ts + reg
        else:
            wq = np.r_[0.5, np.ones(N - 1), 0.5] / N
            fs = s.t_max * ca.dot(ca.sum1((Us / ca.repmat(scale, 1, N + 1)) ** 2).T, ca.DM(wq)) + reg
        Hf = ca.triu(ca.hessian(fs, Vs)[0])
        return _Block(value=ca.Function("objective", [Vs], [fs]),
                      hessian=ca.Function("objective_hessian", [Vs], [ca.vertcat(*Hf.nonzeros())]), hess=_triplet(Hf))

    def _constraint_bounds(self, goal: "_Block") -> tuple:
        """Bounds of g = (the residuals of each interval, the goal), shape (nG,) each, and its groups:
        ``[(name, [(start, stop), ...]), ...]``."""
        interval, N = self._interval, self._N
        nc, ng = interval.n_residuals, len(goal.lower)
        # the obstacle margin widened by the back-off, as the tilt limits are narrowed: the re-simulation
        # differs from the plan by the collocation error (a plan came 0.1 mm inside a 0.1 m margin)
        margin = self.limits.obstacle_margin * (1 + self.settings.backoff)
        lower, upper = interval.bounds(self._tilt_eff, self._steer_eff, margin)
        lbg = np.concatenate([np.tile(lower, N), goal.lower])
        ubg = np.concatenate([np.tile(upper, N), goal.upper])
        groups = [(name, [(k * nc + a, k * nc + b) for k in range(N)]) for name, a, b in interval.groups]
        groups.append(("goal", [(N * nc, N * nc + 1)]))
        if ng > 1:
            groups.append(("heading", [(N * nc + 1, N * nc + ng)]))
        return lbg, ubg, groups

    def _site_jets(self, V, c) -> tuple:
        """The height jets (6, N n_sites) at the contact sites of every interval, and their first (12, .)
        and second (18, .) derivatives in the site's (ug, vg); empty off a spline terrain."""
        interval, terrain = self._interval, self.vehicle.terrain
        if not interval.uses_jets:
            return ca.MX(JET_SIZE, 0), ca.MX(2 * JET_SIZE, 0), ca.MX(3 * JET_SIZE, 0)
        n = self._N * interval.n_sites
        q = ca.reshape(V[self._variables.site_index(interval.sites).ravel(order="F").tolist()], 2, n)
        if self._terrain_parametric:
            # one coefficient vector for every site (not repeated n times); the residual's jets come
            # from the differentiable jet Function, as below
            _, D, E = terrain.parametric_jet_derivatives().map(n, [False, True], [False] * 3)(q, c)
            return terrain.parametric_jet().map(n, [False, True], [False])(q, c), D, E
        _, D, E = terrain.jet_derivatives().map(n)(q)
        # the residual takes the jets from the jet Function itself, whose custom Jacobians
        # keep g differentiable by CasADi too (the derivative blocks use D and E)
        return terrain.jet.map(n)(q), D, E

    def _map_intervals(self, f: ca.Function) -> ca.Function:
        """``f`` evaluated on the N intervals (columns), in threads if the settings ask for them."""
        s = self.settings
        return f.map(s.intervals, "thread", s.threads) if s.threads > 1 else f.map(s.intervals, "serial")

    def _assemble(self, V, p, goal: "_Block", objective: "_Block") -> tuple:
        """g (nG,) of ``V`` and the parameters ``p`` (the goal's, then the terrain's), and the Functions of
        its Jacobian and of the upper Hessian of the Lagrangian, assembled from the interval, goal and
        objective blocks."""
        interval, variables, N = self._interval, self._variables, self._N
        nc, nV = interval.n_residuals, variables.size
        idx, idxN = variables.interval_index, variables.columns("X", N)
        w = variables.interval_variables(V)
        w = ca.vertcat(w[0, :] / N, w[1:, :])  # the blocks take the interval's length h = T / N
        # d/dT = d/dh / N: the nonzeros in the column (and the row) of h scale by 1 / N each
        j_scale = ca.DM(np.tile(np.where(interval.jac_cols == 0, 1.0 / N, 1.0)[:, None], (1, N)))
        h_scale = ca.DM(np.tile((1.0 / N) ** ((interval.hess_rows == 0).astype(int)
                                              + (interval.hess_cols == 0).astype(int))[:, None], (1, N)))
        pg, c = p[:GOAL_PARAMETERS], p[GOAL_PARAMETERS:]
        jets, D, E = self._site_jets(V, c)
        xN = V[idxN.tolist()]
        data = np.concatenate([o.data for o in self.obstacles]) if self.obstacles else np.zeros(0)
        O = ca.repmat(ca.DM(data), 1, N)  # the obstacles' numbers, the same in every interval
        g = ca.vertcat(ca.vec(self._map_intervals(interval.residual)(w, jets, O)), goal.value(xN, pg, c)[0])
        nG = int(g.numel())
        # Jacobian: every nonzero belongs to exactly one block
        rows = np.concatenate([k * nc + interval.jac_rows for k in range(N)] + [N * nc + goal.jac[0]])
        cols = np.concatenate([idx[interval.jac_cols, k] for k in range(N)] + [idxN[goal.jac[1]]])
        values = ca.vertcat(ca.vec(self._map_intervals(interval.jacobian)(w, jets, D, O) * j_scale), goal.value(xN, pg, c)[1])
        order = np.lexsort((rows, cols))
        spJ = ca.Sparsity.triplet(nG, nV, rows[order].tolist(), cols[order].tolist())
        Jmat = ca.MX(spJ, values[order.tolist()])
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nG)
        # Hessian: blocks overlap (T, shared nodes and inputs), so nonzeros are summed
        lam_k = ca.reshape(lam_g[:N * nc], nc, N)
        hv = ca.vertcat(ca.vec(self._map_intervals(interval.hessian)(w, lam_k, jets, D, E, O) * h_scale),
                        goal.hessian(xN, lam_g[N * nc:], pg, c), lam_f * objective.hessian(V))
        hrow = np.concatenate([idx[interval.hess_rows, k] for k in range(N)] + [idxN[goal.hess[0]], objective.hess[0]])
        hcol = np.concatenate([idx[interval.hess_cols, k] for k in range(N)] + [idxN[goal.hess[1]], objective.hess[1]])
        jac_g = ca.Function("nlp_jac_g", [V, p], [g, Jmat], ["x", "p"], ["g", "jac_g_x"])
        hess_lag = ca.Function("nlp_hess_l", [V, p, lam_f, lam_g], [_summed_upper_triangle(nV, hrow, hcol, hv)],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return g, jac_g, hess_lag

    def _ipopt_options(self, jac_g: ca.Function, hess_lag: ca.Function) -> dict:
        """IPOPT's options, with the assembled Jacobian (and the exact Hessian, if the settings ask for it)."""
        s = self.settings
        opts = {"ipopt.print_level": s.print_level, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": s.max_iter, "ipopt.tol": s.tol, "ipopt.hessian_approximation": s.hessian,
                "error_on_fail": False, "jac_g": jac_g, "ipopt.mu_init": s.mu_init,
                # QAMD ordering copes with the dense column of the final time (2x faster factorisations);
                # MUMPS's permuting scaling (a weighted matching, redone at every solve) took most of a
                # warm re-plan (45 of 90 ms at N = 20) and gained nothing on these KKT matrices
                "ipopt.mumps_pivot_order": 6, "ipopt.mumps_permuting_scaling": 0, "calc_lam_p": False}
        opts["ipopt.linear_solver"] = s.linear_solver
        if s.hsllib is not None:
            opts["ipopt.hsllib"] = s.hsllib
        if s.hessian == "exact":
            opts["hess_lag"] = hess_lag
        return opts

    def _bounds(self, placement: Placement):
        veh, s = self.vehicle, self.settings
        N, d = self._N, self._d
        nx = veh.nx
        lbx_state = -np.inf * np.ones(nx)
        ubx_state = np.inf * np.ones(nx)
        (x0, x1), (y0, y1) = veh.terrain.domain
        lay = veh.layout
        for i in range(veh.nw):
            ground = lay.ground_point(i)
            lbx_state[ground], ubx_state[ground] = (x0, y0), (x1, y1)
            lbx_state[lay.torus_u(i)], ubx_state[lay.torus_u(i)] = 0.05, math.pi - 0.05  # outer side of the torus
        tilts, steers = lay.joint_states("tilt"), lay.joint_states("steer")
        lbx_state[tilts], ubx_state[tilts] = -self._tilt_eff, self._tilt_eff
        lbx_state[steers], ubx_state[steers] = -self._steer_eff, self._steer_eff
        T_lo = 1e-2 if s.objective == "time" else s.t_max
        lb = {"T": [T_lo], "X": np.tile(lbx_state[:, None], (1, N + 1)),
              "XC": np.tile(lbx_state[:, None], (1, N * d)), "ZC": -np.inf * np.ones((veh.nz, N * d)),
              "U": np.tile(-np.array(self._rate_limits())[:, None], (1, N + 1)),
              "MU": -np.inf * np.ones((lay.n_rigid_closure, N)),
              "S": np.tile(np.tile([-1.0, -1.0, -np.inf], len(self.obstacles))[:, None], (1, N))}
        ub = {"T": [s.t_max], "X": np.tile(ubx_state[:, None], (1, N + 1)),
              "XC": np.tile(ubx_state[:, None], (1, N * d)), "ZC": np.inf * np.ones((veh.nz, N * d)),
              "U": -lb["U"], "MU": np.inf * np.ones((lay.n_rigid_closure, N)), "S": -lb["S"]}
        lb["X"][:, 0] = placement.x0
        ub["X"][:, 0] = placement.x0
        return self._pack(lb), self._pack(ub)

    def _unpack(self, v: np.ndarray) -> dict:
        return self._variables.unpack(v)

    def _pack(self, parts: dict) -> np.ndarray:
        return self._variables.pack(parts)

    # initial guess -------------------------------------------------------------
    def forward_inputs(self, placement: Placement) -> np.ndarray:
        """The inputs that drive P forward at 1 m/s with every joint but the wheel spins held, on flat ground.

        The platform moves in its plane (P's forward speed 1, its sideways speed and yaw rate by least
        squares, so that no wheel with a held steering joint moves along its axle; a caster follows),
        every actuated spin rolls its wheel at its centre's forward speed over its outer radius, and
        every other actuated rate is zero.  On the 3-DOF vehicle with phi3 = 0: ``(1/rho, 1/rho, 0)``.

        Parameters
        ----------
        placement : Placement
            The joint values (steering angles, axle offsets) are read from ``placement.x0``.

        Returns
        -------
        ndarray, shape (nu,)
            Input rates per unit speed of P (rad/s per m/s).
        """
        desc, lay = self.vehicle.description, self.vehicle.layout
        val = desc.per_wheel(np.asarray(placement.x0)[lay.joint_slice])
        rows, rhs, forward = [], [], []
        for i, wh in enumerate(desc.wheels):
            phi, s_ax = float(val["steer"][i]), float(val["axle"][i])
            c = np.asarray(wh.mount, float) + np.array([s_ax, 0.0, 0.0]) + wh.trail * np.array([math.sin(phi), -math.cos(phi), 0.0])
            # centre velocity (vx - w c_y, 1 + w c_x) in the platform plane; the axle along (cos phi, sin phi)
            forward.append((c, phi))
            if wh.steer != "passive":
                rows.append([math.cos(phi), c[0] * math.sin(phi) - c[1] * math.cos(phi)])
                rhs.append(-math.sin(phi))
        vx, w = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0] if rows else (0.0, 0.0)
        kinds = {j[0]: (j[1], j[2]) for j in lay.joints}
        out = np.zeros(lay.nu)
        for k, name in enumerate(lay.actuated):
            kind, i = kinds[name]
            if kind == "spin":
                c, phi = forward[i]
                out[k] = (-(vx - w * c[1]) * math.sin(phi) + (1.0 + w * c[0]) * math.cos(phi)) / \
                    desc.wheels[i].outer_radius
        return out

    def check_start(self, placement: Placement) -> None:
        """Refuse a start where no plan can begin (:func:`check_start` with this planner's obstacles,
        terrain keep-outs included, and ``limits.obstacle_margin``)."""
        check_start(self.vehicle, placement, self.obstacles, self.limits.obstacle_margin)

    def initial_guess(self, placement: Placement) -> np.ndarray:
        """A simulated drive with every joint but the wheel spins held (:meth:`forward_inputs`; on the
        3-DOF vehicle with phi3 = 0, equal rear rates), at the top speed the rate limits allow (for
        'effort', the speed that covers the goal's distance in t_max), for the goal's distance."""
        veh, s = self.vehicle, self.settings
        N, d = self._N, self._d
        dist = math.hypot(self.goal.x - placement.platform_p[0], self.goal.y - placement.platform_p[1])
        per_speed = self.forward_inputs(placement)
        rates = np.array(self._rate_limits())
        moving = np.abs(per_speed) > 1e-12
        speed = float(np.min(rates[moving] / np.abs(per_speed[moving]))) if moving.any() else 0.0
        T = s.t_max if s.objective == "effort" else min(max(dist / max(speed, 1e-300), 0.1), s.t_max)
        if s.objective == "effort":
            speed = min(speed, dist / T)
        times = np.unique(np.concatenate([np.linspace(0, T, N + 1)[:, None] + T / N * self._tau[None, :]]).ravel())
        times = times[times <= T + 1e-12]
        u_straight = list(speed * per_speed)
        sim = VehicleSimulator(veh, u_straight, self.sim_options)
        try:  # a drive that stops early gives its samples up to the stop; later nodes hold the last one
            traj = sim.simulate(placement, times=times)
            xs = np.c_[traj.contact_coords.reshape(len(traj.t), veh.layout.n_contact), traj.joints]
        except SimulationError:  # it cannot start: every node holds the placement
            xs = placement.x0[None, :]
        def at(tq):
            k = min(int(np.searchsorted(times, tq - 1e-12)), len(xs) - 1)
            return xs[k]
        X = np.stack([at(T * k / N) for k in range(N + 1)], 1)
        XC = np.stack([at(T * (k + self._tau[j]) / N) for k in range(N) for j in range(1, d + 1)], 1)
        return self._guess(T, X, XC, np.tile(np.array(u_straight)[:, None], (1, N + 1)))

    def _guess(self, T: float, X: np.ndarray, XC: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``V`` from the final time, the node states ``X`` (nx, N+1), the collocation states ``XC``
        (nx, N d) and the node inputs ``U`` (nu, N+1): the algebraic states solve the velocity
        equations at the collocation points (inputs linear between the nodes), the multipliers are zero."""
        veh, N, d = self.vehicle, self._N, self._d
        tau = np.tile(self._tau[1:], N)
        k = np.repeat(np.arange(N), d)
        UC = U[:, k] + (U[:, k + 1] - U[:, k]) * tau
        A, b = veh.velocity_system.map(N * d)(XC, UC)
        A = np.array(A).reshape(veh.nz, N * d, veh.nz).transpose(1, 0, 2)
        ZC = np.linalg.solve(A, np.array(b).T[..., None])[..., 0].T
        return self._pack({"T": [T], "X": X, "XC": XC, "ZC": ZC, "U": U,
                           "MU": np.zeros((veh.layout.n_rigid_closure, N)), "S": self._separating_lines(X)})

    def _separating_lines(self, X: np.ndarray) -> np.ndarray:
        """A separating line ``(a_x, a_y, b)`` (|a| = 1) of each obstacle in each interval, shape (3 n_obs, N):
        across the direction from the contacts' centroid at the interval's first node to the obstacle's
        centre, half-way between the two."""
        lay, N = self.vehicle.layout, self._N
        out = np.zeros((3 * len(self.obstacles), N))
        for k in range(N):
            q = np.stack([X[lay.ground_point(i), k] for i in range(lay.n_wheels)])     # (W, 2)
            for j, o in enumerate(self.obstacles):
                pts = np.array([o.center]) if o.vertices is None else np.asarray(o.vertices)
                a = pts.mean(0) - q.mean(0)
                a = a / max(np.linalg.norm(a), 1e-12)
                near = np.min(pts @ a) - (o.radius or 0.0)
                out[3 * j:3 * j + 3, k] = [a[0], a[1], 0.5 * (np.max(q @ a) + near)]
        return out

    # receding horizon ---------------------------------------------------------
    def placement_of(self, state) -> Placement:
        """The :class:`Placement` of a full state ``x`` (nx,) of a running vehicle (contact coordinates,
        then the joints: ``np.r_[traj.contact_coords[k].ravel(), traj.joints[k]]``), its platform pose
        from the vehicle's outputs and ``residual`` its largest closure residual."""
        veh = self.vehicle
        x = np.asarray(state, float).ravel()
        if x.shape != (veh.nx,) or not np.all(np.isfinite(x)):
            raise InputError(f"replan: `state` must be {veh.nx} finite numbers (the state {veh.layout.state_names[0]}, "
                             f"..., {veh.layout.state_names[-1]}), got shape {x.shape}")
        o = veh.outputs(x)
        return Placement(x, np.zeros(veh.nz), np.array(o[4]), np.array(o[5]).ravel(),
                         float(np.max(np.abs(np.array(o[6])))))

    def shifted_guess(self, previous: Plan, t: float, state=None) -> np.ndarray:
        """``V`` from ``previous`` shifted by ``t`` (s): the remaining ``T - t`` of it on this planner's N
        intervals, its states from its collocation polynomials, its inputs linear between its nodes;
        the first node at ``state`` (nx,) when given.

        Parameters
        ----------
        previous : Plan
            A plan of this planner (same N and d).
        t : float
            Time since the start of ``previous`` (s).
        state : array_like, shape (nx,), optional

        Returns
        -------
        ndarray, shape (size of V,)
        """
        N, d = self._N, self._d
        x = previous.warm_start.get("x")
        if x is None or len(x) != self._variables.size:
            raise InputError(f"replan: `previous` must be a plan of this planner (N = {N}, degree {d})")
        parts = self._unpack(np.asarray(x))
        Tp = float(parts["T"][0, 0])
        Tn = max(Tp - t, 0.05 * Tp, 1e-2)
        hp = Tp / N

        def states_at(times):
            # a node's state is the node variable (the polynomial's end differs from it by the closure
            # projection), so the interval of a time starts at or just before it
            out = []
            for s in np.clip(times, 0.0, Tp):
                i = int(s / hp + 1e-9)
                if i >= N:
                    out.append(parts["X"][:, N])
                    continue
                Y = np.c_[parts["X"][:, i], parts["XC"][:, i * d:(i + 1) * d]]
                out.append(Y @ lagrange_weights(self._tau, [max(s - i * hp, 0.0) / hp])[:, 0])
            return np.stack(out, 1)

        nodes = t + Tn * np.arange(N + 1) / N
        colloc = t + Tn * (np.arange(N)[:, None] + self._tau[None, 1:]).ravel() / N
        X = states_at(nodes)
        if state is not None:
            X[:, 0] = np.asarray(state, float).ravel()
        U = np.stack([np.interp(nodes, previous.t, previous.inputs[:, k]) for k in range(self.vehicle.nu)])
        return self._guess(Tn, X, states_at(colloc), U)

    def _shifted_multipliers(self, previous: Plan, t: float, T_new: float) -> tuple:
        """``lam_g`` and ``lam_x`` of ``previous`` moved with its time shift: each new interval (node)
        takes the multipliers of the previous interval (node) where it starts, in time."""
        N, nc = self._N, self._interval.n_residuals
        Tp = float(previous.final_time)
        node = np.minimum(np.rint((t + T_new * np.arange(N + 1) / N) / Tp * N).astype(int), N)
        interval = np.minimum(((t + T_new * np.arange(N) / N) / Tp * N + 1e-9).astype(int), N - 1)
        lam_g = np.asarray(previous.warm_start["lam_g"])
        lam_g = np.concatenate([lam_g[:N * nc].reshape(N, nc)[interval].ravel(), lam_g[N * nc:]])
        lx = self._unpack(np.asarray(previous.warm_start["lam_x"]))
        d = self._d
        cols = (interval[:, None] * d + np.arange(d)[None, :]).ravel()
        moved = {"T": lx["T"], "X": lx["X"][:, node], "XC": lx["XC"][:, cols], "ZC": lx["ZC"][:, cols],
                 "U": lx["U"][:, node], "MU": lx["MU"][:, interval], "S": lx["S"][:, interval]}
        return lam_g, self._pack(moved)

    def replan(self, state, t: float, previous: Plan, validate: bool = True, progress=None,
               goal: Optional[Goal] = None, terrain=None) -> Plan:
        """Re-plan from the full state of a running vehicle, warm-started from ``previous`` shifted by ``t``.

        The NLP is the one built (same limits, N): the initial state (a bound), the start point and,
        if given, the goal (parameters, see :meth:`set_goal`) change, so nothing is rebuilt; a new map
        changes parameters too with ``settings.terrain_parameters``, else the NLP is re-assembled (see
        :meth:`set_terrain`).  No refinement re-solves (see :meth:`solve`).

        Parameters
        ----------
        state : array_like, shape (nx,)
            The vehicle's state now (see :meth:`placement_of`), e.g. from a simulation on the true terrain.
        t : float
            Time since the start of ``previous`` (s).
        previous : Plan
            The plan being executed (of this planner).
        validate : bool
            Re-simulate the new plan from ``state`` on the planner's terrain (:meth:`validate`); without
            it the plan's ``success`` is the solver's convergence.
        progress
            As for :meth:`solve`.
        goal : Goal, optional
            A new goal (kept for later solves, as :meth:`set_goal`).
        terrain : DEMTerrain, optional
            A new map on the same grid (kept for later solves, as :meth:`set_terrain`).

        Notes
        -----
        With the same goal and map, IPOPT starts from the shifted primal and multipliers with a
        barrier parameter of 1e-9 (an unchanged problem then converges in one iteration).  A new
        goal or map moves the optimum: then only the shifted primal is the start, from the planner's
        ``mu_init`` (a goal 0.1 m aside took 121 iterations from the shifted multipliers, 27 without).

        Returns
        -------
        Plan
            Its times start at 0 (now).
        """
        if goal is not None:
            self.set_goal(goal)
        if terrain is not None:
            self.set_terrain(terrain)
        placement = self.placement_of(state)
        guess = self.shifted_guess(previous, float(t), placement.x0)
        self._set_limits(*self._backed_off_limits())
        if goal is not None or terrain is not None:
            plan = self._solve_once(placement, guess=guess, validate=validate, progress=as_progress(progress))
        else:
            lam_g, lam_x = self._shifted_multipliers(previous, float(t), float(guess[self._variables.offsets["T"]]))
            start = Plan(False, "", "", previous.t, previous.inputs, previous.states, previous.platform_p, 0.0, 0.0, 0,
                         0.0, self.goal, self.limits, warm_start={"x": guess, "lam_g": lam_g, "lam_x": lam_x})
            plan = self._solve_once(placement, warm=start, validate=validate, progress=as_progress(progress))
        if not validate and plan.solver_converged:
            plan.success, plan.message = True, "re-plan converged (not re-simulated)"
        return plan

    # solve ------------------------------------------------------------------
    @interruptible  # IPOPT reports Ctrl-C as NonIpopt_Exception_Thrown: raise Interrupted with the best iterate
    def solve(self, placement: Placement, warm: Optional[Plan] = None, progress=None) -> Plan:
        """Plan from a consistent placement; ``warm`` re-uses an earlier plan (same N and d).

        ``progress`` (a :class:`~wmr_casadi.progress.Progress` or bool) reports
        IPOPT's iterations and the re-simulation (see :mod:`wmr_casadi.progress`).

        If the re-simulation overshoots the tilt or steering limit between the
        points where the plan checks it, the plan's bound is tightened by the
        overshoot and the problem solved again from the plan (at most
        ``settings.refinements`` times); iterations and solve time add up.
        """
        self._set_limits(*self._backed_off_limits())
        progress = as_progress(progress)
        plan = self._solve_once(placement, warm, progress=progress)
        for _ in range(self.settings.refinements):
            if plan.success or not plan.solver_converged or plan.simulation is None:
                break
            tilt_ratio, steer_ratio = self._limit_ratios(plan)
            if min(tilt_ratio, steer_ratio) >= 1 or len(plan.simulation.t) < 2 or \
                    plan.goal_error_sim > self.goal.tolerance * (1 + 1e-9):
                break  # the failure is not an overshoot between check points
            if min(tilt_ratio, steer_ratio) > 0.5:
                # slightly over between check points: tighten by the overshoot
                self._set_limits(self._tilt_eff * min(1.0, 0.98 * tilt_ratio),
                                 self._steer_eff * min(1.0, 0.98 * steer_ratio))
            # else the plan is far off in re-simulation (an ill-conditioned local optimum):
            # solve again, same limits, from IPOPT's default barrier start.
            # Cold starts: warm starts with a tighter bound stalled on near-degenerate problems.
            again = self._solve_once(placement, warm, robust=True, progress=progress)
            again.iterations += plan.iterations
            again.solve_time += plan.solve_time
            if not again.solver_converged:
                plan.message += f"; re-solving with tightened limits did not converge ({again.status})"
                plan.iterations, plan.solve_time = again.iterations, again.solve_time
                break
            plan = again
        return plan

    def _limit_ratios(self, plan: Plan) -> tuple:
        """The smallest ratio of limit to re-simulated extreme over the tilt joints, and over the
        steering joints (inf for a kind without joints): below 1, a joint overshoots its limit."""
        out = []
        for kind in ("tilt", "steer"):
            names = [self.vehicle.layout.joint_names[k] for k in self.vehicle.layout.joint_columns(kind)]
            ratios = [lim / max(plan.max_joint_sim.get(n, 0.0), 1e-300) for n, lim in zip(names, self.joint_bounds(kind))]
            out.append(min(ratios, default=math.inf))
        return tuple(out)

    def _set_limits(self, tilt, steering) -> None:
        """Bounds the plan imposes on the tilts and the steering (in g and on the states): one a joint
        (arrays in state order; a float bounds every joint of its kind)."""
        lay = self.vehicle.layout
        self._tilt_eff = np.broadcast_to(np.asarray(tilt, float), (len(lay.joint_columns("tilt")),)).copy()
        self._steer_eff = np.broadcast_to(np.asarray(steering, float), (len(lay.joint_columns("steer")),)).copy()
        for name, value in (("tilt", self._tilt_eff), ("steering", self._steer_eff)):
            rows = self._interval.group_values(name, value)
            for a, b in dict(self._g_groups)[name]:
                self._lbg[a:b], self._ubg[a:b] = -rows, rows

    def _variant_options(self, kind: str) -> dict:
        """IPOPT options of the solver variants: 'default', 'robust' (default barrier start), 'warm'."""
        o = dict(self._nlp_opts)
        if kind == "robust":
            o["ipopt.mu_init"] = 0.1
        elif kind == "warm":
            # the barrier starts near where the previous solve ended (tol 1e-8): from 1e-6 IPOPT first
            # moved off the warm point to re-centre (36 iterations for an unchanged problem, against 1)
            o.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-9,
                      "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9})
        return o

    def _reporting_solver(self, kind: str, progress):
        """The solver variant ``kind`` with an iteration callback that reports to ``progress`` (built once)."""
        cache = self._reporting
        if kind not in cache:
            report = _IterationReport(self)
            o = self._variant_options(kind)
            o["iteration_callback"] = report
            cache[kind] = (ca.nlpsol(f"planner_{kind}_report", "ipopt", self._nlp, o), report)
        solver, report = cache[kind]
        report.progress, report.count = progress, 0
        return solver

    def _solve_once(self, placement: Placement, warm: Optional[Plan] = None, robust: bool = False,
                    progress=None, guess: Optional[np.ndarray] = None, validate: bool = True) -> Plan:
        self.check_start(placement)
        lbx, ubx = self._bounds(placement)
        solver, kind = self._solver, "default"
        if robust:
            if getattr(self, "_robust_solver", None) is None:
                self._robust_solver = ca.nlpsol("planner_robust", "ipopt", self._nlp, self._variant_options("robust"))
            solver, kind = self._robust_solver, "robust"
        args = {"lbx": lbx, "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg, "p": self._parameters()}
        if warm is not None and warm.warm_start.get("x") is not None and len(warm.warm_start["x"]) == len(lbx):
            if self._warm_solver is None:
                self._warm_solver = ca.nlpsol("planner_warm", "ipopt", self._nlp, self._variant_options("warm"))
            solver, kind = self._warm_solver, "warm"
            args.update(x0=warm.warm_start["x"], lam_g0=warm.warm_start["lam_g"], lam_x0=warm.warm_start["lam_x"])
        else:
            args["x0"] = np.clip(self.initial_guess(placement) if guess is None else guess, lbx, ubx)
        if progress is not None and progress.enabled:
            # only a reported run pays for the callback (a copy of the iterate per iteration)
            solver = self._reporting_solver(kind, progress)
            progress.start("planning")
        tic = time.perf_counter()
        try:
            sol = solver(**args)
        finally:
            if progress is not None:
                progress.finish()
        solve_time = time.perf_counter() - tic
        st = solver.stats()
        v = np.array(sol["x"]).ravel()
        parts = self._unpack(v)
        status = st.get("return_status", "unknown")
        converged = bool(st.get("success", False))
        gval = np.array(sol["g"]).ravel()
        viol = {}
        excess = np.maximum(np.maximum(self._lbg - gval, gval - self._ubg), 0.0)
        for name, spans in self._g_groups:
            viol[name] = float(max((np.max(excess[a:b], initial=0.0) for a, b in spans), default=0.0))
        bviol = np.maximum(np.maximum(lbx - v, v - ubx), 0.0)
        viol["bounds"] = float(np.max(bviol, initial=0.0))
        N = self._N
        T = float(np.ravel(parts["T"])[0])
        tk = np.linspace(0, T, N + 1)
        o = self._P_nodes(parts["X"])
        P = np.array(o[5]).T
        goal_err = float(math.hypot(P[-1, 0] - self.goal.x, P[-1, 1] - self.goal.y))
        plan = Plan(success=False, status=status, message="", t=tk, inputs=parts["U"].T, states=parts["X"].T,
                    platform_p=P, final_time=T, objective=float(sol["f"]), iterations=int(st.get("iter_count", -1)),
                    solve_time=solve_time, goal=self.goal, limits=self.limits, goal_error_plan=goal_err,
                    violations=viol, solver_converged=converged, input_names=self.vehicle.input_names,
                    state_names=self.vehicle.layout.state_names,
                    origin=np.array(getattr(self.vehicle.terrain, "file_origin", np.zeros(2)), dtype=float),
                    obstacles=self.obstacles,
                    crs=getattr(self.vehicle.terrain, "crs", None),
                    warm_start={"x": v, "lam_g": np.array(sol["lam_g"]).ravel(), "lam_x": np.array(sol["lam_x"]).ravel()})
        if not converged:
            worst = max(viol, key=viol.get)
            kind = "not converged" if "Maximum" in status or "Time" in status else "infeasible"
            plan.message = (f"planner {kind}: IPOPT status {status} after {plan.iterations} iterations; most "
                            f"violated constraint group: {worst} ({viol[worst]:.2e})")
            return plan
        if validate:
            self.validate(plan, placement, progress=progress)
        return plan

    def validate(self, plan: Plan, placement: Placement, progress=None) -> Plan:
        """Re-simulate the plan's inputs with IDAS; set deviation, goal error, largest tilt and success.

        The re-simulation transfers contacts where a wheel meets the ground at a second point
        (:mod:`wmr_casadi.simulation.events`); the plan is accepted only if its limits hold on that
        motion, and the message says how many transfers there were.

        ``progress`` is passed to :meth:`VehicleSimulator.simulate`.  A re-simulation that stops early
        is kept in ``plan.simulation`` (``success`` False) and rejects the plan with its message; one
        that cannot start (a singular velocity system at the placement) raises :class:`SimulationError`."""
        # a uniform grid through every node: the audit's finite differences need even spacing
        per = max(1, int(math.ceil(plan.final_time / self._N / self.dt_out)))
        times = np.linspace(0.0, plan.final_time, self._N * per + 1)
        sim = VehicleSimulator(self.vehicle, plan.input_signals(), self.sim_options)
        traj = sim.simulate(placement, times=times, progress=progress)
        stopped = None if traj.success else traj.message
        plan.simulation = traj
        idx = np.searchsorted(traj.t, plan.t[plan.t <= traj.t[-1] + 1e-12] - 1e-12)
        idx = np.minimum(idx, len(traj.t) - 1)
        plan.deviation = float(np.max(np.linalg.norm(traj.platform_p[idx] - plan.platform_p[:len(idx)], axis=1)))
        Pf = traj.platform_p[-1]
        plan.goal_error_sim = float(math.hypot(Pf[0] - self.goal.x, Pf[1] - self.goal.y))
        tilt_cols = self.vehicle.layout.joint_columns("tilt")
        steer_cols = self.vehicle.layout.joint_columns("steer")
        plan.max_tilt_sim = float(np.max(np.abs(traj.joints[:, tilt_cols]), initial=0.0))
        # the re-simulation may exceed a limit only by round-off, never by a fraction of it
        slack = lambda limit: 1e-9 * max(1.0, limit)
        problems = []
        if stopped:
            problems.append(f"the re-simulation stopped: {stopped}")
        if plan.goal_error_sim > self.goal.tolerance + slack(self.goal.tolerance):
            problems.append(f"the re-simulation misses the goal by {plan.goal_error_sim:.4g} m "
                            f"(tolerance {self.goal.tolerance:g} m)")
        plan.max_steering_sim = float(np.max(np.abs(traj.joints[:, steer_cols]), initial=0.0))
        names = self.vehicle.layout.joint_names
        for kind, what, cols in (("tilt", "tilt", tilt_cols), ("steer", "steering", steer_cols)):
            for k, limit in zip(cols, self.joint_bounds(kind)):
                plan.joint_limits[names[k]] = float(limit)
                plan.max_joint_sim[names[k]] = peak = float(np.max(np.abs(traj.joints[:, k]), initial=0.0))
                if peak > limit + slack(limit):
                    problems.append(f"the re-simulated {what} {names[k]} reaches {peak:.4g} rad (limit {limit:g} rad)")
        margin = self.limits.obstacle_margin
        for j, o in enumerate(self.obstacles):
            plan.clearance_sim[j + 1] = gap = float(np.min(clearance(o, traj.contact_point[:, :, :2])))
            if gap < margin - 1e-9 * max(1.0, margin):
                problems.append(f"the re-simulated footprint comes within {gap:.4g} m of obstacle {j + 1} "
                                f"({o.describe(self.vehicle.terrain.file_origin)}; obstacle_margin {margin:g} m)")
        plan.success = not problems
        plan.message = ("plan reaches the goal within every limit in re-simulation" if plan.success
                        else "plan rejected: " + "; ".join(problems))
        moved = plan.contact_transfers()
        if moved:   # the plan's one-contact model does not foresee them: say so, whatever the verdict
            plan.message += (f" (the re-simulation moved a wheel's contact to a second point of the ground "
                             f"{moved} time{'s' if moved > 1 else ''})")
        return plan


class _IterationReport(ca.Callback):
    """IPOPT iteration callback: the iteration, objective and largest constraint violation, to a Progress."""

    def __init__(self, planner: "Planner"):
        ca.Callback.__init__(self)
        self.planner, self.progress, self.count = planner, None, 0
        self._nx = planner._nlp["x"].numel()
        self._ng = planner._nlp["g"].numel()
        self.construct("planner_iteration_report", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        if name == "lam_p":
            return ca.Sparsity.dense(GOAL_PARAMETERS + len(self.planner._terrain_c))
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        # IPOPT calls this once per iteration, iteration 0 (the start point) included
        g = np.array(arg[ca.nlpsol_out().index("g")]).ravel()
        pl = self.planner
        viol = float(np.max(np.maximum(np.maximum(pl._lbg - g, g - pl._ubg), 0.0), initial=0.0))
        f = float(arg[ca.nlpsol_out().index("f")])
        if self.progress is not None:
            self.progress.update(f"IPOPT iteration {self.count} (limit {pl.settings.max_iter}), "
                                 f"objective {f:.6g}, constraint violation {viol:.2e}")
        self.count += 1
        return [0]


@dataclass(frozen=True)
class _Block:
    """One term of the NLP besides the intervals (the goal, the objective), with its derivative Functions.

    Attributes
    ----------
    value : Function
        Goal: ``xN (nx,) -> (g (ng,), nonzeros of dg/dxN at jac)``; objective: ``V -> f``.
    hessian : Function
        Goal: ``(xN, lam (ng,)) -> nonzeros``; objective: ``V -> nonzeros``; of the upper triangle
        of the Hessian of ``lam . g`` (of ``f``) at ``hess``.
    hess, jac : (ndarray of int, ndarray of int)
        Rows and columns of those nonzeros, in the block's own variables.
    lower, upper : ndarray, shape (ng,)
        Bounds of a constraint block's ``g``.
    """

    value: ca.Function
    hessian: ca.Function
    hess: tuple
    jac: tuple = (np.zeros(0, int), np.zeros(0, int))
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _triplet(M) -> tuple:
    """Rows and columns of the nonzeros of ``M``, as int arrays."""
    return tuple(np.asarray(a, int) for a in M.sparsity().get_triplet())


def _summed_upper_triangle(n: int, rows, cols, values):
    """The (n, n) upper-triangular MX matrix with ``values`` at ``(rows, cols)`` (folded above the
    diagonal), where entries at the same place add up."""
    r_, c_ = np.minimum(rows, cols), np.maximum(rows, cols)
    key = c_ * n + r_
    uniq, where = np.unique(key, return_inverse=True)         # sorted by column, then row: CCS order
    sp = ca.Sparsity.triplet(n, n, (uniq % n).tolist(), (uniq // n).tolist())
    S = ca.DM(ca.Sparsity.triplet(len(uniq), len(key), where.tolist(), list(range(len(key)))), 1.0)
    return ca.MX(sp, ca.mtimes(S, values))


def check_start(vehicle: Vehicle, placement: Placement, obstacles: Sequence[Obstacle] = (),
                margin: float = 0.0) -> None:
    """Refuse a start whose footprint is within the margin of an obstacle, or where the vehicle's
    velocity equations are singular, saying which free motion makes them so (a plan cannot start
    there, nor its re-simulation).

    It needs no NLP, so a file's start is checked before the planner is built (with many obstacles
    the first build compiles for minutes).

    Parameters
    ----------
    vehicle : Vehicle
    placement : Placement
        The start.
    obstacles : sequence of Obstacle
        Obstacles and terrain keep-outs.
    margin : float
        ``limits.obstacle_margin`` (m).

    Raises
    ------
    InputError
        If the footprint (the triangle of the contacts) at the start is nearer an obstacle (a
        terrain keep-out included) than ``limits.obstacle_margin``, or if the smallest singular value
        of the velocity system ``A(x0)`` (nz, nz) is below 1e-6 of its largest.
    """
    veh, lay = vehicle, vehicle.layout
    x0 = np.asarray(placement.x0, float)
    footprint = np.array([x0[lay.ground_point(i)] for i in range(veh.nw)])[None]
    for j, o in enumerate(obstacles):
        gap = float(clearance(o, footprint)[0])
        if gap < margin:
            o_ = veh.terrain.file_origin
            where = ", ".join(f"({px + o_[0]:.4g}, {py + o_[1]:.4g})" for px, py in footprint[0])
            raise InputError(f"planning: the start is infeasible: its footprint (the contacts at {where}) is "
                             f"{gap:.4g} m from obstacle {j + 1} ({o.describe(o_)}), within obstacle_margin = "
                             f"{margin:g} m")
    A, _ = veh.velocity_system(placement.x0, np.zeros(veh.nu))
    _, sv, Vt = np.linalg.svd(np.array(A))
    if sv[-1] > 1e-6 * sv[0]:
        return
    names = ([f"Omega_{a}" for a in "xyz"] + [f"V_{a}" for a in "xyz"] + [f"{n}'" for n in lay.passive])
    mode = Vt[-1] / np.max(np.abs(Vt[-1]))
    mode = mode * np.sign(mode[np.argmax(np.abs(mode))])
    motion = ", ".join(f"{n} = {m:.3g}" for n, m in zip(names, mode) if abs(m) > 1e-3)
    desc = veh.description
    val = desc.per_wheel(np.asarray(placement.x0)[lay.joint_slice])
    tilting = all(wh.tilt == "passive" for wh in desc.wheels)
    parallel = np.ptp(np.asarray(val["steer"], float)) < 1e-9
    why = ("every wheel tilts freely and all the axles are parallel (equal steering angles): the vehicle "
           "can roll sideways on its wheels' tubes (the tilts turning together, the platform moving along "
           "its axles) with no wheel slipping, so the passive tilts are not determined by the inputs, and "
           "the rolling rates of the wheels are no longer independent; steer the wheels apart at the start "
           "(for example phi3 = 0.165 rad, the steering of paper eq. 10 for rear rates 0.5 and 0.4)"
           if tilting and parallel else
           "the inputs do not determine the passive rates there")
    raise InputError(f"planning: the start is a singular configuration of vehicle '{desc.name}' (smallest "
                     f"singular value {sv[-1]:.2e} of {sv[0]:.3g} in its velocity equations): the motion "
                     f"{motion} keeps every wheel rolling without slip with the inputs at zero; {why}")


def plan_motion(vehicle: Vehicle, placement: Placement, goal: Goal, limits: Limits,
                settings: PlannerSettings | None = None, **kw) -> Plan:
    """One-shot planning (see :class:`Planner`)."""
    return Planner(vehicle, goal, limits, settings, **kw).solve(placement)


