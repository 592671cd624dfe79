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
* goal: P's horizontal position within the tolerance (and the heading, if given).

The NLP's Jacobian and the exact Hessian of its Lagrangian are assembled
from the derivative blocks of one interval, built once, so that an IPOPT
iteration costs time linear in ``N``
(the blocks and the variable layout: :mod:`wmr_casadi.planning.collocation`).

Every plan is re-simulated with IDAS and audited; a plan whose
re-simulation misses the goal or breaks a limit is reported as a failure.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import casadi as ca
import numpy as np

from ..errors import InputError, SimulationError
from ..simulation.integrators import IntegratorOptions
from ..progress import as_progress
from ..results.trajectory import Trajectory
from ..models.signals import Signal
from ..models.vehicle import Placement, Vehicle
from ..simulation.vehicle import VehicleSimulator
from .collocation import JET_SIZE, IntervalBlock, VariableLayout
from .settings import Goal, Limits, PlannerSettings

__all__ = ["Plan", "Planner", "plan_motion"]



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
    deviation : float
        Largest distance between planned and re-simulated P at the nodes (m).
    simulation : Trajectory or None
    violations : dict
        Largest violation of each constraint group at the returned iterate.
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
                "constraint_violations": {k: float(v) for k, v in self.violations.items()}}

    def to_npz(self, path) -> Path:
        """Write ``t``, ``inputs`` (M, nu), ``input_names``, ``states`` (M, nx), ``state_names``, ``platform_p``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, t=self.t, inputs=self.inputs, input_names=np.array(self.input_names),
                 states=self.states, state_names=np.array(self.state_names), platform_p=self.platform_p,
                 final_time=self.final_time)
        return path

    def plot(self, out_dir=None, compare: Optional[Trajectory] = None) -> dict:
        """Inputs over time, tilts with the limit lines, the path over the terrain."""
        from ..viz import plots
        figs = plots.plot_plan(self, compare)
        if out_dir is not None:
            plots.save_figures(figs, out_dir)
        return figs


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
    """

    def __init__(self, vehicle: Vehicle, goal: Goal, limits: Limits, settings: PlannerSettings | None = None,
                 sim_options: IntegratorOptions | None = None, dt_out: float = 0.01):
        self.vehicle, self.goal, self.limits = vehicle, goal, limits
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
        self.goal.validate()
        terr = self.vehicle.terrain
        if not terr.contains(self.goal.x, self.goal.y):
            raise InputError(f"goal ({self.goal.x:g}, {self.goal.y:g}) is outside the terrain "
                             f"({terr.describe_domain()})")

    # transcription ---------------------------------------------------------
    def _rate_limits(self) -> list:
        """Bound on each input: ``wheel_rate`` for wheel spins, ``steering_rate`` for steering joints."""
        lim = self.limits
        return [lim.wheel_rate if n.startswith("theta") else lim.steering_rate for n in self.vehicle.input_names]

    def _backed_off_limits(self) -> tuple:
        """Tilt and steering bounds of the plan: the limits less the back-off."""
        s = self.settings
        # phi3 is quadratic between nodes (phi3' is linear): a smaller back-off suffices
        return self.limits.tilt * (1 - s.backoff), self.limits.steering * (1 - 0.1 * s.backoff)

    def _build(self) -> None:
        """The NLP on ``V``, its exact derivatives and the IPOPT solver."""
        veh, s = self.vehicle, self.settings
        self._N, self._d = s.intervals, s.degree
        self._interval = IntervalBlock(veh, s.intervals, s.degree, s.check_points)
        self._variables = VariableLayout(veh, s.intervals, s.degree)
        self._tau = self._interval.tau
        self._shapes = self._variables.shapes  # (name, (rows, cols)) of each block of V, for older callers
        self._tilt_eff, self._steer_eff = self._backed_off_limits()
        goal, objective = self._goal_block(), self._objective_block()
        self._lbg, self._ubg, self._g_groups = self._constraint_bounds(goal)
        V = ca.MX.sym("V", self._variables.size)
        g, jac_g, hess_lag = self._assemble(V, goal, objective)
        self._nlp_opts = self._ipopt_options(jac_g, hess_lag)
        self._nlp = {"x": V, "f": objective.value(V), "g": g}
        self._solver = ca.nlpsol("planner", "ipopt", self._nlp, self._nlp_opts)
        self._warm_solver = None
        self._reporting: dict = {}  # solver variants with an iteration callback, built when progress is shown
        self._P_nodes = veh.outputs.map(s.intervals + 1)

    def _goal_block(self) -> "_Block":
        """P's squared horizontal distance from the goal (and the heading) on the last node's state."""
        veh, s, goal = self.vehicle, self.settings, self.goal
        xN = ca.SX.sym("xN", veh.nx)
        outN = veh.outputs(xN)
        P_end, Rp_end = outN[5], outN[4]
        terms = [(P_end[0] - goal.x) ** 2 + (P_end[1] - goal.y) ** 2]
        tol_eff = goal.tolerance * (1 - s.backoff)
        lower, upper = [-np.inf], [tol_eff ** 2]
        if goal.heading is not None:
            fwd = Rp_end[:, 1]
            cg, sg = math.cos(goal.heading), math.sin(goal.heading)
            st = math.sin(goal.heading_tolerance)
            terms += [cg * fwd[1] - sg * fwd[0], cg * fwd[0] + sg * fwd[1]]
            lower += [-st, 0.0]
            upper += [st, np.inf]
        gg = ca.vertcat(*terms)
        lam = ca.SX.sym("lam_goal", gg.numel())
        Jg = ca.jacobian(gg, xN)
        Hg = ca.triu(ca.hessian(ca.dot(lam, gg), xN)[0])
        return _Block(value=ca.Function("goal", [xN], [gg, ca.vertcat(*Jg.nonzeros())]),
                      hessian=ca.Function("goal_hessian", [xN, lam], [ca.vertcat(*Hg.nonzeros())]),
                      hess=_triplet(Hg), jac=_triplet(Jg), lower=np.array(lower), upper=np.array(upper))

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
        lower, upper = interval.bounds(self._tilt_eff, self._steer_eff)
        lbg = np.concatenate([np.tile(lower, N), goal.lower])
        ubg = np.concatenate([np.tile(upper, N), goal.upper])
        groups = [(name, [(k * nc + a, k * nc + b) for k in range(N)]) for name, a, b in interval.groups]
        groups.append(("goal", [(N * nc, N * nc + 1)]))
        if ng > 1:
            groups.append(("heading", [(N * nc + 1, N * nc + ng)]))
        return lbg, ubg, groups

    def _site_jets(self, V) -> tuple:
        """The height jets (6, N n_sites) at the contact sites of every interval, and their first (12, .)
        and second (18, .) derivatives in the site's (ug, vg); empty off a spline terrain."""
        interval, terrain = self._interval, self.vehicle.terrain
        if not interval.uses_jets:
            return ca.MX(JET_SIZE, 0), ca.MX(2 * JET_SIZE, 0), ca.MX(3 * JET_SIZE, 0)
        n = self._N * interval.n_sites
        q = ca.reshape(V[self._variables.site_index(interval.sites).ravel(order="F").tolist()], 2, n)
        _, D, E = terrain.jet_derivatives().map(n)(q)
        # the residual takes the jets from the jet Function itself, whose custom Jacobians
        # keep g differentiable by CasADi too (the derivative blocks use D and E)
        return terrain.jet.map(n)(q), D, E

    def _map_intervals(self, f: ca.Function) -> ca.Function:
        """``f`` evaluated on the N intervals (columns), in threads if the settings ask for them."""
        s = self.settings
        return f.map(s.intervals, "thread", s.threads) if s.threads > 1 else f.map(s.intervals, "serial")

    def _assemble(self, V, goal: "_Block", objective: "_Block") -> tuple:
        """g (nG,) of ``V`` and the Functions of its Jacobian and of the upper Hessian of the Lagrangian,
        assembled from the interval, goal and objective blocks."""
        interval, variables, N = self._interval, self._variables, self._N
        nc, nV = interval.n_residuals, variables.size
        idx, idxN = variables.interval_index, variables.columns("X", N)
        w = variables.interval_variables(V)
        jets, D, E = self._site_jets(V)
        xN = V[idxN.tolist()]
        g = ca.vertcat(ca.vec(self._map_intervals(interval.residual)(w, jets)), goal.value(xN)[0])
        nG = int(g.numel())
        # Jacobian: every nonzero belongs to exactly one block
        rows = np.concatenate([k * nc + interval.jac_rows for k in range(N)] + [N * nc + goal.jac[0]])
        cols = np.concatenate([idx[interval.jac_cols, k] for k in range(N)] + [idxN[goal.jac[1]]])
        values = ca.vertcat(ca.vec(self._map_intervals(interval.jacobian)(w, jets, D)), goal.value(xN)[1])
        order = np.lexsort((rows, cols))
        spJ = ca.Sparsity.triplet(nG, nV, rows[order].tolist(), cols[order].tolist())
        Jmat = ca.MX(spJ, values[order.tolist()])
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nG)
        # Hessian: blocks overlap (T, shared nodes and inputs), so nonzeros are summed
        lam_k = ca.reshape(lam_g[:N * nc], nc, N)
        hv = ca.vertcat(ca.vec(self._map_intervals(interval.hessian)(w, lam_k, jets, D, E)),
                        goal.hessian(xN, lam_g[N * nc:]), lam_f * objective.hessian(V))
        hrow = np.concatenate([idx[interval.hess_rows, k] for k in range(N)] + [idxN[goal.hess[0]], objective.hess[0]])
        hcol = np.concatenate([idx[interval.hess_cols, k] for k in range(N)] + [idxN[goal.hess[1]], objective.hess[1]])
        p = ca.MX.sym("p", 0)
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
                # QAMD ordering copes with the dense column of the final time (2x faster factorisations)
                "ipopt.mumps_pivot_order": 6}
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
              "MU": -np.inf * np.ones((lay.n_rigid_closure, N))}
        ub = {"T": [s.t_max], "X": np.tile(ubx_state[:, None], (1, N + 1)),
              "XC": np.tile(ubx_state[:, None], (1, N * d)), "ZC": np.inf * np.ones((veh.nz, N * d)),
              "U": -lb["U"], "MU": np.inf * np.ones((lay.n_rigid_closure, N))}
        lb["X"][:, 0] = placement.x0
        ub["X"][:, 0] = placement.x0
        return self._pack(lb), self._pack(ub)

    def _unpack(self, v: np.ndarray) -> dict:
        return self._variables.unpack(v)

    def _pack(self, parts: dict) -> np.ndarray:
        return self._variables.pack(parts)

    # initial guess -------------------------------------------------------------
    def initial_guess(self, placement: Placement) -> np.ndarray:
        """A simulated straight drive (equal rear rates, steering held) toward the goal's distance."""
        veh, lim, s = self.vehicle, self.limits, self.settings
        N, d = self._N, self._d
        rho = min(wh.outer_radius for wh in veh.description.wheels)
        dist = math.hypot(self.goal.x - placement.platform_p[0], self.goal.y - placement.platform_p[1])
        w = lim.wheel_rate
        T = s.t_max if s.objective == "effort" else min(max(dist / (rho * w), 0.1), s.t_max)
        if s.objective == "effort":
            w = min(lim.wheel_rate, dist / (rho * T))
        times = np.unique(np.concatenate([np.linspace(0, T, N + 1)[:, None] + T / N * self._tau[None, :]]).ravel())
        times = times[times <= T + 1e-12]
        u_straight = [w if n.startswith("theta") else 0.0 for n in veh.input_names]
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
        A, b = veh.velocity_system.map(N * d)(XC, np.tile(np.array(u_straight)[:, None], (1, N * d)))
        A = np.array(A).reshape(veh.nz, N * d, veh.nz).transpose(1, 0, 2)
        ZC = np.linalg.solve(A, np.array(b).T[..., None])[..., 0].T
        U = np.tile(np.array(u_straight)[:, None], (1, N + 1))
        return self._pack({"T": [T], "X": X, "XC": XC, "ZC": ZC, "U": U, "MU": np.zeros((veh.layout.n_rigid_closure, N))})

    # solve ------------------------------------------------------------------
    def solve(self, placement: Placement, warm: Optional[Plan] = None, progress=None) -> Plan:
        """Plan from a consistent placement; ``warm`` re-uses an earlier plan (same N and d).

        ``progress`` (a :class:`~wmr_casadi.progress.Progress` or bool) reports
        IPOPT's iterations and the re-simulation (see :mod:`wmr_casadi.progress`).

        If the re-simulation overshoots the tilt or steering limit between the
        points where the plan checks it, the plan's bound is tightened by the
        overshoot and the problem solved again from the plan (at most
        ``settings.refinements`` times); iterations and solve time add up.
        """
        self._set_limits(self.limits.tilt * (1 - self.settings.backoff),
                         self.limits.steering * (1 - 0.1 * self.settings.backoff))
        progress = as_progress(progress)
        plan = self._solve_once(placement, warm, progress=progress)
        for _ in range(self.settings.refinements):
            if plan.success or not plan.solver_converged or plan.simulation is None:
                break
            tilt_ratio = self.limits.tilt / max(plan.max_tilt_sim, 1e-300)
            steer_ratio = self.limits.steering / max(plan.max_steering_sim, 1e-300)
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

    def _set_limits(self, tilt: float, steering: float) -> None:
        """Bounds the plan imposes on the tilts and the steering (in g and on the states)."""
        self._tilt_eff, self._steer_eff = tilt, steering
        for name, value in (("tilt", tilt), ("steering", steering)):
            for a, b in dict(self._g_groups)[name]:
                self._lbg[a:b], self._ubg[a:b] = -value, value

    def _variant_options(self, kind: str) -> dict:
        """IPOPT options of the solver variants: 'default', 'robust' (default barrier start), 'warm'."""
        o = dict(self._nlp_opts)
        if kind == "robust":
            o["ipopt.mu_init"] = 0.1
        elif kind == "warm":
            o.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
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
                    progress=None) -> Plan:
        lbx, ubx = self._bounds(placement)
        solver, kind = self._solver, "default"
        if robust:
            if getattr(self, "_robust_solver", None) is None:
                self._robust_solver = ca.nlpsol("planner_robust", "ipopt", self._nlp, self._variant_options("robust"))
            solver, kind = self._robust_solver, "robust"
        args = {"lbx": lbx, "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg}
        if warm is not None and warm.warm_start.get("x") is not None and len(warm.warm_start["x"]) == len(lbx):
            if self._warm_solver is None:
                self._warm_solver = ca.nlpsol("planner_warm", "ipopt", self._nlp, self._variant_options("warm"))
            solver, kind = self._warm_solver, "warm"
            args.update(x0=warm.warm_start["x"], lam_g0=warm.warm_start["lam_g"], lam_x0=warm.warm_start["lam_x"])
        else:
            args["x0"] = np.clip(self.initial_guess(placement), lbx, ubx)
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
                    warm_start={"x": v, "lam_g": np.array(sol["lam_g"]).ravel(), "lam_x": np.array(sol["lam_x"]).ravel()})
        if not converged:
            worst = max(viol, key=viol.get)
            kind = "not converged" if "Maximum" in status or "Time" in status else "infeasible"
            plan.message = (f"planner {kind}: IPOPT status {status} after {plan.iterations} iterations; most "
                            f"violated constraint group: {worst} ({viol[worst]:.2e})")
            return plan
        self.validate(plan, placement, progress=progress)
        return plan

    def validate(self, plan: Plan, placement: Placement, progress=None) -> Plan:
        """Re-simulate the plan's inputs with IDAS; set deviation, goal error, largest tilt and success.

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
        if plan.max_tilt_sim > self.limits.tilt + slack(self.limits.tilt):
            problems.append(f"the re-simulated tilt reaches {plan.max_tilt_sim:.4g} rad "
                            f"(limit {self.limits.tilt:g} rad)")
        plan.max_steering_sim = phi = float(np.max(np.abs(traj.joints[:, steer_cols]), initial=0.0))
        if phi > self.limits.steering + slack(self.limits.steering):
            problems.append(f"the re-simulated steering reaches {phi:.4g} rad (limit {self.limits.steering:g})")
        plan.success = not problems
        plan.message = ("plan reaches the goal within every limit in re-simulation" if plan.success
                        else "plan rejected: " + "; ".join(problems))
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


def plan_motion(vehicle: Vehicle, placement: Placement, goal: Goal, limits: Limits,
                settings: PlannerSettings | None = None, **kw) -> Plan:
    """One-shot planning (see :class:`Planner`)."""
    return Planner(vehicle, goal, limits, settings, **kw).solve(placement)


