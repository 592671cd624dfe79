"""Slip-free motion planning under tilt-joint limits: the planning problem and its solution.

:class:`Planner` holds one problem (a vehicle, a goal, limits, obstacles), checks it, and ties
together the parts that solve it:

* :mod:`wmr_casadi.planning.transcription` -- the NLP: direct collocation on the vehicle DAE, its
  exact derivatives, its bounds;
* :mod:`wmr_casadi.planning.solve` -- IPOPT and its variants, the iteration report, the raw plan;
* :mod:`wmr_casadi.planning.guess` -- start points: a simulated drive, a plan shifted in time;
* :mod:`wmr_casadi.planning.validation` -- every plan is re-simulated with IDAS and audited; a plan
  whose re-simulation misses the goal or breaks a limit is reported as a failure;
* :mod:`wmr_casadi.planning.plan` -- the result, :class:`~wmr_casadi.planning.plan.Plan`.

Any vehicle description plans (the inputs are its actuated joint rates); the limits apply by class
(``tilt``, ``steering``, ``wheel_rate``, ``steering_rate``) or by joint name (``joint_limits``).
:meth:`Planner.replan` re-solves from the full state of a running vehicle, warm-started from the
plan being executed (:mod:`wmr_casadi.planning.receding` runs the closed loop).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping, Optional, Sequence

import numpy as np

from ..errors import InputError, describe, is_number
from ..geometry.terrain import JetTerrain
from ..interrupts import interruptible
from ..models.vehicle import Placement, Vehicle
from ..progress import as_progress
from ..simulation.integrators import IntegratorOptions
from . import validation
from .arguments import check_closure, check_construction, check_replan
from .guess import forward_inputs, initial_guess, placement_of, shifted_guess, shifted_multipliers
from .keepouts import keepouts_from_terrain
from .obstacles import Obstacle, check_clear, check_on_terrain, point_text
from .plan import Plan
from .settings import Goal, Limits, PlannerSettings
from .surface import aim_past, plan_surface, resolve_intervals, start_on, surface_tilt
from .start import check_start
from .solve import check_linear_solver, plan_of_solution, run_solver
from .transcription import Transcription, joint_bounds

__all__ = ["Planner", "plan_motion"]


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
    start : Placement, optional
        Where plans will start, on the true terrain: with ``settings.intervals`` None the number of
        intervals is chosen from the path's length and the surface planned on, and a given number
        too coarse for them is warned about (:func:`~wmr_casadi.planning.surface.resolve_intervals`).

    Attributes
    ----------
    vehicle, goal, limits, settings, sim_options, dt_out, joint_limits
        As given (the goal validated, in the terrain's local coordinates).
    obstacles : tuple of Obstacle
        The obstacles, then the terrain keep-outs.
    surface : PlanSurface
        The surface the plans are made on (:mod:`wmr_casadi.planning.surface`); ``model`` is the
        vehicle on it, ``vehicle`` the one on the true terrain that every plan is judged on.
    """

    def __init__(self, vehicle: Vehicle, goal: Goal, limits: Limits, settings: PlannerSettings | None = None,
                 sim_options: IntegratorOptions | None = None, dt_out: float = 0.01,
                 joint_limits: Mapping[str, float] | None = None, obstacles: Sequence[Obstacle] = (),
                 keepouts: Sequence[Obstacle] | None = None, start: Placement | None = None):
        check_construction(vehicle, goal, limits, settings, sim_options, dt_out)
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
        self._aim: Optional[Goal] = None
        self._set_surface(vehicle.terrain)
        self.settings = resolve_intervals(self.settings, self.surface, vehicle, self.goal, start)
        self._build()

    def _set_surface(self, terrain) -> None:
        """The surface planned on for ``terrain`` (:func:`~wmr_casadi.planning.surface.plan_surface`) and
        the vehicle on it, :attr:`model`; the re-simulation keeps :attr:`vehicle`, on the true terrain."""
        s = self.settings
        self.surface = plan_surface(terrain, self.vehicle.description, s.plan_surface, s.closing_margin)
        self.model = (self.vehicle if self.surface.terrain is self.vehicle.terrain
                      else Vehicle(self.surface.terrain, self.vehicle.description))

    def _check_inputs(self) -> None:
        if self.vehicle.description.slip != "none":
            raise InputError(f"the planner plans slip-free motion; vehicle '{self.vehicle.description.name}' "
                             f"has slip = {self.vehicle.description.slip!r}")
        self.limits.validate()
        for j, o in enumerate(self.obstacles):
            if not isinstance(o, Obstacle):
                raise InputError(f"obstacles[{j}] must be an Obstacle, got {type(o).__name__}")
        check_on_terrain(self.obstacles, self.vehicle.terrain)
        goal = self._local_goal(self.goal)   # validated, in the terrain's coordinates, clear of the obstacles
        if self._make_keepouts:   # each keep-out checks the goal itself, naming why it keeps out
            self.obstacles += keepouts_from_terrain(
                self.vehicle.terrain, **self.limits.keepout_settings(), goal=(goal.x, goal.y),
                margin=self.limits.obstacle_margin, goal_tolerance=goal.tolerance)
        self.goal = goal
        self._check_joint_limits()
        check_linear_solver(self.settings)

    def _local_goal(self, goal: Goal) -> Goal:
        """``goal`` validated and moved to the terrain's local coordinates; an error if an obstacle
        covers it or it is off the terrain."""
        if not isinstance(goal, Goal):
            raise InputError(f"`goal` must be a Goal, got {type(goal).__name__}")
        goal.validate()
        terr = self.vehicle.terrain   # the goal is in the file's coordinates, the model in the terrain's
        if np.any(terr.file_origin):
            x, y = terr.to_local(goal.x, goal.y)
            goal = replace(goal, x=x, y=y)
        file_goal = point_text(terr)(goal.x, goal.y)  # the goal as given
        check_clear(self.obstacles, (goal.x, goal.y), "the goal", self.limits.obstacle_margin, goal.tolerance, terr)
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
            if not is_number(value) or not math.isfinite(value) or value <= 0:
                raise InputError(f"limits `{name}` must be a finite number > 0, got {describe(value)}")

    def joint_bounds(self, kind: str) -> np.ndarray:
        """The limit of each free joint of ``kind`` ('tilt' or 'steer'), shape (n_kind,), in state order:
        its own from ``joint_limits`` (by name, ``delta1``), else the class limit (``tilt``, ``steering``)."""
        return joint_bounds(self.vehicle, self.limits, self.joint_limits, kind)

    def _joint_bounds(self) -> dict:
        """:meth:`joint_bounds` of 'tilt' and 'steer', by kind."""
        return {kind: self.joint_bounds(kind) for kind in ("tilt", "steer")}

    # the NLP -----------------------------------------------------------------
    def _build(self) -> None:
        """The NLP, its exact derivatives and the IPOPT solver."""
        self._transcription = Transcription(self.model, self.goal, self.limits, self.settings, self.obstacles,
                                            self.joint_limits, surface_tilt(self.surface, self.vehicle))

    def _parameters(self) -> np.ndarray:
        """The NLP's parameters: the goal's (or the aim that corrects a surrogate's drift), then the
        terrain's spline coefficients."""
        return self._transcription.parameters(self._aim or self.goal)

    # the built NLP's parts, as the tests and benchmarks read them
    @property
    def _solver(self):
        return self._transcription.solvers.default

    @_solver.setter
    def _solver(self, solver) -> None:
        self._transcription.solvers.default = solver

    @property
    def _nlp(self) -> dict:
        return self._transcription.nlp

    @property
    def _nlp_opts(self) -> dict:
        return self._transcription.nlp_opts

    @property
    def _interval(self):
        return self._transcription.interval

    @property
    def _terrain_parametric(self) -> bool:
        return self._transcription.terrain_parametric

    def _unpack(self, v: np.ndarray) -> dict:
        return self._transcription.unpack(v)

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
        self._transcription.set_goal(goal)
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
        if not isinstance(old, JetTerrain):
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
        self._set_surface(terrain)
        if self._terrain_parametric:
            self._transcription.set_terrain(self.model)
        else:
            self._build()

    # start points --------------------------------------------------------------
    def forward_inputs(self, placement: Placement) -> np.ndarray:
        """The inputs (nu,) that drive P forward at 1 m/s with every joint but the wheel spins held, on flat
        ground, from the joint values of ``placement`` (:func:`~wmr_casadi.planning.guess.forward_inputs`)."""
        return forward_inputs(self.vehicle, placement)

    def check_start(self, placement: Placement) -> None:
        """Refuse a start where no plan can begin (:func:`check_start` with this planner's obstacles,
        terrain keep-outs included, and ``limits.obstacle_margin``)."""
        check_start(self.vehicle, placement, self.obstacles, self.limits.obstacle_margin)

    def initial_guess(self, placement: Placement) -> np.ndarray:
        """A simulated drive with every joint but the wheel spins held (:meth:`forward_inputs`; on the
        3-DOF vehicle with phi3 = 0, equal rear rates), at the top speed the rate limits allow (for
        'effort', the speed that covers the goal's distance in t_max), for the goal's distance: the NLP's
        variables ``V`` (:func:`~wmr_casadi.planning.guess.initial_guess`)."""
        return initial_guess(self._transcription, self.goal, self.sim_options,
                             start_on(self.model, placement, self.vehicle))

    # receding horizon ---------------------------------------------------------
    def placement_of(self, state) -> Placement:
        """The :class:`Placement` of a full state ``x`` (nx,) of a running vehicle (contact coordinates,
        then the joints: ``np.r_[traj.contact_coords[k].ravel(), traj.joints[k]]``), its platform pose
        from the vehicle's outputs and ``residual`` its largest closure residual
        (:func:`~wmr_casadi.planning.guess.placement_of`)."""
        return placement_of(self.vehicle, state)

    def shifted_guess(self, previous: Plan, t: float, state=None) -> np.ndarray:
        """``V`` from ``previous`` shifted by ``t`` (s): the remaining ``T - t`` of it on this planner's N
        intervals, its states from its collocation polynomials, its inputs linear between its nodes;
        the first node at ``state`` (nx,) when given (:func:`~wmr_casadi.planning.guess.shifted_guess`;
        ``previous`` is a plan of this planner, same N and d)."""
        return shifted_guess(self._transcription, previous, t, state)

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

        Raises
        ------
        InputTypeError, InputError
            A bad argument, a state off the closure (:mod:`~wmr_casadi.planning.arguments`); a call that
            raises leaves the planner as it was.
        """
        t, kept = check_replan(previous, t, self._transcription.N, self._transcription.d), (self.goal, self.vehicle)
        try:
            return self._replan(state, t, previous, validate, progress, goal, terrain)
        except BaseException:  # the goal and the map as they were
            if self.vehicle is not kept[1]:
                self.set_terrain(kept[1].terrain)
            self.goal, self.vehicle = kept
            self._transcription.set_goal(kept[0])
            raise

    def _replan(self, state, t: float, previous: Plan, validate, progress, goal, terrain) -> Plan:
        if goal is not None:
            self.set_goal(goal)
        if terrain is not None:
            self.set_terrain(terrain)
        placement = self.placement_of(state)
        check_closure(placement, self.vehicle)
        guess = shifted_guess(self._transcription, previous, float(t), start_on(self.model, placement, self.vehicle).x0,
                              align=self.model is not self.vehicle)
        tr = self._transcription
        tr.set_limits(*tr.backed_off_limits())
        if goal is not None or terrain is not None:
            plan = self._solve_once(placement, guess=guess, validate=validate, progress=as_progress(progress))
        else:
            lam_g, lam_x = shifted_multipliers(tr, previous, float(t), float(guess[tr.variables.offsets["T"]]))
            start = Plan(success=False, status="", message="", t=previous.t, inputs=previous.inputs,
                         states=previous.states, platform_p=previous.platform_p, final_time=0.0, objective=0.0,
                         iterations=0, solve_time=0.0, goal=self.goal, limits=self.limits,
                         warm_start={"x": guess, "lam_g": lam_g, "lam_x": lam_x})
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
        ``settings.refinements`` times); iterations and solve time add up.  A plan made on a
        surrogate surface whose re-simulation misses the goal is solved again aiming past the miss
        (:func:`~wmr_casadi.planning.surface.aim_past`), as often.
        """
        tr = self._transcription
        tr.set_limits(*tr.backed_off_limits())
        progress = as_progress(progress)
        plan = self._solve_once(placement, warm, progress=progress)
        for _ in range(self.settings.refinements):
            if plan.success or not plan.solver_converged or plan.simulation is None:
                break
            tilt_ratio, steer_ratio = validation.limit_ratios(plan, self.vehicle, self._joint_bounds())
            missed = plan.goal_error_sim > self.goal.tolerance * (1 + 1e-9)
            aiming = missed and self.model is not self.vehicle and len(plan.simulation.t) >= 2
            if aiming:
                # planned on a surrogate, the truth drifts from it smoothly: aim past the miss
                self._aim = aim_past(self._aim or self.goal, self.goal, plan.simulation.platform_p[-1])
            elif min(tilt_ratio, steer_ratio) >= 1 or len(plan.simulation.t) < 2 or missed:
                break  # the failure is not an overshoot between check points
            if min(tilt_ratio, steer_ratio) > 0.5:
                # slightly over between check points: tighten by the overshoot; on a surrogate the
                # overshoot is the surface's error too, which a bound no tighter does not move
                keep = 0.98 if self.model is self.vehicle else 0.9
                tr.set_limits(tr.tilt_eff * min(1.0, keep * tilt_ratio), tr.steer_eff * min(1.0, keep * steer_ratio))
            # else the plan is far off in re-simulation (an ill-conditioned local optimum):
            # solve again, same limits, from IPOPT's default barrier start.
            # Cold starts: warm starts with a tighter bound stalled on near-degenerate problems.
            if aiming:   # a moved goal: from the plan's primal, as a re-plan to a new goal
                again = self._solve_once(placement, guess=plan.warm_start["x"], progress=progress)
            else:
                again = self._solve_once(placement, warm, robust=True, progress=progress)
            again.iterations += plan.iterations
            again.solve_time += plan.solve_time
            if not again.solver_converged:
                why = "aiming past the re-simulation's miss" if aiming else "with tightened limits"
                plan.message += f"; re-solving {why} did not converge ({again.status})"
                plan.iterations, plan.solve_time = again.iterations, again.solve_time
                break
            plan = again
        self._aim = None
        return plan

    def _solve_once(self, placement: Placement, warm: Optional[Plan] = None, robust: bool = False,
                    progress=None, guess: Optional[np.ndarray] = None, validate: bool = True) -> Plan:
        """One solve from ``warm`` (its primal and multipliers), ``guess`` or the initial guess, then
        the re-simulation (if ``validate`` and IPOPT converged)."""
        self.check_start(placement)
        tr = self._transcription
        start = start_on(self.model, placement, self.vehicle)   # the same pose on the surface planned on
        lbx, ubx = tr.bounds(start)
        solver, kind = tr.solvers.default, "default"
        if robust:
            solver, kind = tr.solvers.robust(), "robust"
        args = {"lbx": lbx, "ubx": ubx, "lbg": tr.lbg, "ubg": tr.ubg, "p": self._parameters()}
        if warm is not None and warm.warm_start.get("x") is not None and len(warm.warm_start["x"]) == len(lbx):
            solver, kind = tr.solvers.warm(), "warm"
            args.update(x0=warm.warm_start["x"], lam_g0=warm.warm_start["lam_g"], lam_x0=warm.warm_start["lam_x"])
        else:
            guess = initial_guess(tr, self.goal, self.sim_options, start) if guess is None else guess
            args["x0"] = np.clip(guess, lbx, ubx)
        if progress is not None and progress.enabled:
            # only a reported run pays for the callback (a copy of the iterate per iteration)
            solver = tr.solvers.reporting(kind, progress)
            progress.start("planning")
        sol, st, solve_time = run_solver(solver, args, progress)
        plan = plan_of_solution(tr, sol, st, lbx, ubx, solve_time, self.goal)
        plan.surface, plan.surface_bound = self.surface.describe(), self.surface.bound
        if plan.solver_converged and validate:
            self.validate(plan, placement, progress=progress)
        return plan

    def validate(self, plan: Plan, placement: Placement, progress=None) -> Plan:
        """Re-simulate the plan's inputs with IDAS; set deviation, goal error, largest tilt and success
        (:func:`~wmr_casadi.planning.validation.validate` with this planner's vehicle, goal, limits
        and obstacles).

        The re-simulation transfers contacts where a wheel meets the ground at a second point
        (:mod:`wmr_casadi.simulation.events`); the plan is accepted only if its limits hold on that
        motion, and the message says how many transfers there were.

        ``progress`` is passed to :meth:`VehicleSimulator.simulate`.  A re-simulation that stops early
        is kept in ``plan.simulation`` (``success`` False) and rejects the plan with its message; one
        that cannot start (a singular velocity system at the placement) raises :class:`SimulationError`.
        """
        return validation.validate(plan, placement, vehicle=self.vehicle, goal=self.goal, bounds=self._joint_bounds(),
                        obstacles=self.obstacles, margin=self.limits.obstacle_margin, intervals=self._transcription.N,
                        sim_options=self.sim_options, dt_out=self.dt_out, progress=progress)


def plan_motion(vehicle: Vehicle, placement: Placement, goal: Goal, limits: Limits,
                settings: PlannerSettings | None = None, **kw) -> Plan:
    """One-shot planning (see :class:`Planner`).

    Parameters
    ----------
    vehicle : Vehicle
    placement : Placement
        The start.
    goal : Goal
    limits : Limits
    settings : PlannerSettings, optional
    **kw
        The other arguments of :class:`Planner`.

    Returns
    -------
    Plan
    """
    return Planner(vehicle, goal, limits, settings, **kw).solve(placement)


