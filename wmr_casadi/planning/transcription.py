"""The planner's NLP: direct collocation on the vehicle DAE, with exact derivatives assembled from blocks.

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

The NLP's Jacobian and the exact Hessian of its Lagrangian are assembled
from the derivative blocks of one interval, built once, so that an IPOPT
iteration costs time linear in ``N``
(the blocks and the variable layout: :mod:`wmr_casadi.planning.collocation`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..geometry.terrain import JetTerrain
from ..models.vehicle import Placement, Vehicle
from .collocation import JET_SIZE, IntervalBlock, VariableLayout, compiled_interval
from .obstacles import Obstacle
from .settings import Goal, Limits, PlannerSettings
from .solve import Solvers

__all__ = ["GOAL_PARAMETERS", "Transcription", "joint_bounds", "rate_limits"]

#: The NLP's parameters: the goal's x, y and the cosine and sine of its heading.
GOAL_PARAMETERS = 4


def rate_limits(vehicle: Vehicle, limits: Limits, joint_limits: Mapping[str, float]) -> list[float]:
    """Bound on each input: by its name (``theta1_dot``) in ``joint_limits``, else ``wheel_rate`` for
    wheel spins and ``steering_rate`` for every other actuated joint.

    Parameters
    ----------
    vehicle : Vehicle
    limits : Limits
    joint_limits : mapping of str to float
        Limits of single joints or inputs by name.

    Returns
    -------
    list of float
        One an input, in the order of ``vehicle.input_names`` (rad/s).
    """
    lay = vehicle.layout
    kinds = {j[0]: j[1] for j in lay.joints}
    return [joint_limits.get(f"{n}_dot", limits.wheel_rate if kinds[n] == "spin" else limits.steering_rate)
            for n in lay.actuated]


def joint_bounds(vehicle: Vehicle, limits: Limits, joint_limits: Mapping[str, float], kind: str) -> np.ndarray:
    """The limit of each free joint of ``kind``: its own from ``joint_limits`` (by name, ``delta1``),
    else the class limit (``tilt``, ``steering``).

    Parameters
    ----------
    vehicle : Vehicle
    limits : Limits
    joint_limits : mapping of str to float
        Limits of single joints or inputs by name.
    kind : {'tilt', 'steer'}

    Returns
    -------
    ndarray, shape (n_kind,)
        In state order (rad).
    """
    lay = vehicle.layout
    default = limits.tilt if kind == "tilt" else limits.steering
    return np.array([joint_limits.get(lay.joint_names[k], default) for k in lay.joint_columns(kind)], float)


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


class Transcription:
    """The NLP on ``V`` of one vehicle, goal structure, limits and obstacles, its exact derivatives and
    its IPOPT solvers (built once; the goal, the joint bounds and a DEM's heights change without a build).

    Parameters
    ----------
    vehicle : Vehicle
    goal : Goal
        In the terrain's local coordinates; whether it has a heading fixes the goal's rows of g.
    limits : Limits
    settings : PlannerSettings
    obstacles : sequence of Obstacle
        Obstacles and terrain keep-outs; their number and shapes are part of the NLP's structure.
    joint_limits : mapping of str to float
        Limits of single joints or inputs by name.

    Attributes
    ----------
    N, d : int
        Intervals and collocation degree.
    interval : IntervalBlock
        The blocks of one interval.
    variables : VariableLayout
        Where each block of ``V`` sits.
    tau : ndarray, shape (d+1,)
        The collocation points on [0, 1], 0 first.
    tilt_eff, steer_eff : ndarray
        The bounds the NLP imposes on the tilts and the steering, one a joint (see :meth:`set_limits`).
    terrain_parametric : bool
        Whether the terrain's spline coefficients ``terrain_c`` are parameters of the NLP.
    lbg, ubg : ndarray, shape (nG,)
        Bounds of g.
    g_groups : list of (str, list of (int, int))
        The spans of g of each constraint group.
    nlp : dict
        ``x``, ``p``, ``f``, ``g`` for ``casadi.nlpsol``.
    nlp_opts : dict
        IPOPT's options, with the assembled Jacobian ``jac_g`` (and the Hessian ``hess_lag``).
    solvers : Solvers
        The solver and its variants.
    P_nodes : Function
        The vehicle's outputs on the N+1 nodes.
    """

    def __init__(self, vehicle: Vehicle, goal: Goal, limits: Limits, settings: PlannerSettings,
                 obstacles: Sequence[Obstacle], joint_limits: Mapping[str, float], surface_tilt: float = 0.0):
        self.vehicle, self.limits, self.settings = vehicle, limits, settings
        #: tilt (rad) the surface planned on may differ from the truth by (the back-off adds it)
        self.surface_tilt = float(surface_tilt)
        self.obstacles, self.joint_limits = tuple(obstacles), joint_limits
        veh, s = vehicle, settings
        self.N, self.d = s.intervals, s.degree
        block = compiled_interval if s.jit else IntervalBlock
        self.interval = block(veh, s.degree, s.check_points, tuple(o.structure for o in self.obstacles))
        self.variables = VariableLayout(veh, s.intervals, s.degree, len(self.obstacles))
        self.tau = self.interval.tau
        self.tilt_eff, self.steer_eff = self.backed_off_limits()
        # on a DEM the spline coefficients can be parameters too (set_terrain): the goal's come first
        terrain = veh.terrain
        self.terrain_parametric = (s.terrain_parameters and self.interval.uses_jets
                                   and isinstance(terrain, JetTerrain))
        self.terrain_c = terrain.spline_coefficients() if self.terrain_parametric else np.zeros(0)
        goal_block, objective = self._goal_block(goal), self._objective_block()
        self.lbg, self.ubg, self.g_groups = self._constraint_bounds(goal_block)
        V, p = ca.MX.sym("V", self.variables.size), ca.MX.sym("p", GOAL_PARAMETERS + len(self.terrain_c))
        g, jac_g, hess_lag = self._assemble(V, p, goal_block, objective)
        self.nlp_opts = self._ipopt_options(jac_g, hess_lag)
        self.nlp = {"x": V, "p": p, "f": objective.value(V), "g": g}
        self.solvers = Solvers(self)
        self.P_nodes = veh.outputs.map(s.intervals + 1)

    # limits ----------------------------------------------------------------
    def rate_limits(self) -> list[float]:
        """Bound on each input (:func:`rate_limits`)."""
        return rate_limits(self.vehicle, self.limits, self.joint_limits)

    def joint_bounds(self, kind: str) -> np.ndarray:
        """The limit of each free joint of ``kind`` (:func:`joint_bounds`)."""
        return joint_bounds(self.vehicle, self.limits, self.joint_limits, kind)

    def backed_off_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Tilt and steering bounds of the plan, per joint (arrays in state order): the limits less the back-off."""
        s = self.settings
        # a steering angle is quadratic between nodes (its rate is linear): a smaller back-off suffices
        tilt = self.joint_bounds("tilt") * (1 - s.backoff)
        if self.surface_tilt:   # never past half the limit: the re-simulation judges the rest
            tilt = np.maximum(tilt - self.surface_tilt, 0.5 * tilt)
        return tilt, self.joint_bounds("steer") * (1 - 0.1 * s.backoff)

    def set_limits(self, tilt, steering) -> None:
        """Bounds the plan imposes on the tilts and the steering (in g and on the states): one a joint
        (arrays in state order; a float bounds every joint of its kind)."""
        lay = self.vehicle.layout
        self.tilt_eff = np.broadcast_to(np.asarray(tilt, float), (len(lay.joint_columns("tilt")),)).copy()
        self.steer_eff = np.broadcast_to(np.asarray(steering, float), (len(lay.joint_columns("steer")),)).copy()
        for name, value in (("tilt", self.tilt_eff), ("steering", self.steer_eff)):
            rows = self.interval.group_values(name, value)
            for a, b in dict(self.g_groups)[name]:
                self.lbg[a:b], self.ubg[a:b] = -rows, rows

    # goal and terrain --------------------------------------------------------
    def _goal_block(self, goal: Goal) -> _Block:
        """P's squared horizontal distance from the goal (and the heading) on the last node's state.

        The goal enters as the NLP's parameters ``(x, y, cos heading, sin heading)`` and its tolerances
        as bounds of g, so :meth:`set_goal` changes it without building anything."""
        veh = self.vehicle
        xN, pg, c = ca.MX.sym("xN", veh.nx), ca.MX.sym("goal", GOAL_PARAMETERS), ca.MX.sym("c", len(self.terrain_c))
        if self.terrain_parametric:
            jet = veh.terrain.parametric_jet()
            outN = veh.outputs_jets(xN, ca.horzcat(*[jet(xN[k:k + 2], c) for k in veh.layout.contact_sites]))
        else:
            outN = veh.outputs(xN)
        P_end, Rp_end = outN[5], outN[4]
        terms = [(P_end[0] - pg[0]) ** 2 + (P_end[1] - pg[1]) ** 2]
        if goal.heading is not None:
            fwd = Rp_end[:, 1]
            terms += [pg[2] * fwd[1] - pg[3] * fwd[0], pg[2] * fwd[0] + pg[3] * fwd[1]]
        gg = ca.vertcat(*terms)
        lam = ca.MX.sym("lam_goal", gg.numel())
        Jg = ca.jacobian(gg, xN)
        Hg = ca.triu(ca.hessian(ca.dot(lam, gg), xN)[0])
        lower, upper = self._goal_bounds(goal)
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

    def set_goal(self, goal: Goal) -> None:
        """Bound the goal's rows of g for ``goal`` (local coordinates, a heading if the built goal had one)."""
        lower, upper = self._goal_bounds(goal)
        start = self.N * self.interval.n_residuals
        self.lbg[start:], self.ubg[start:] = lower, upper

    def parameters(self, goal: Goal) -> np.ndarray:
        """The NLP's parameters: the goal's (GOAL_PARAMETERS,), then the terrain's spline coefficients."""
        h = goal.heading or 0.0
        return np.r_[goal.x, goal.y, math.cos(h), math.sin(h), self.terrain_c]

    def set_terrain(self, vehicle: Vehicle) -> None:
        """Plan with ``vehicle`` on a DEM of the same grid: its spline coefficients become the parameters
        (only with ``terrain_parametric``; otherwise the graph holds the heights: build anew)."""
        self.vehicle = vehicle
        self.terrain_c = vehicle.terrain.spline_coefficients()
        self.P_nodes = vehicle.outputs.map(self.N + 1)

    # the NLP -----------------------------------------------------------------
    def _objective_block(self) -> _Block:
        """T (or the effort) plus input smoothing, on ``V`` directly (it is quadratic)."""
        s, N, nu = self.settings, self.N, self.vehicle.nu
        Vs = ca.SX.sym("V", self.variables.size)
        Ts = Vs[self.variables.offsets["T"]]
        u0 = self.variables.offsets["U"]
        Us = ca.reshape(Vs[u0:u0 + nu * (N + 1)], nu, N + 1)
        scale = ca.DM(self.rate_limits())
        reg = s.smoothing * ca.sumsqr((Us[:, 1:] - Us[:, :-1]) / ca.repmat(scale, 1, N))
        if s.objective == "time":
            fs = Ts + reg
        else:
            wq = np.r_[0.5, np.ones(N - 1), 0.5] / N
            fs = s.t_max * ca.dot(ca.sum1((Us / ca.repmat(scale, 1, N + 1)) ** 2).T, ca.DM(wq)) + reg
        Hf = ca.triu(ca.hessian(fs, Vs)[0])
        return _Block(value=ca.Function("objective", [Vs], [fs]),
                      hessian=ca.Function("objective_hessian", [Vs], [ca.vertcat(*Hf.nonzeros())]), hess=_triplet(Hf))

    def _constraint_bounds(self, goal: _Block) -> tuple:
        """Bounds of g = (the residuals of each interval, the goal), shape (nG,) each, and its groups:
        ``[(name, [(start, stop), ...]), ...]``."""
        interval, N = self.interval, self.N
        nc, ng = interval.n_residuals, len(goal.lower)
        # the obstacle margin widened by the back-off, as the tilt limits are narrowed: the re-simulation
        # differs from the plan by the collocation error (a plan came 0.1 mm inside a 0.1 m margin)
        margin = self.limits.obstacle_margin * (1 + self.settings.backoff)
        lower, upper = interval.bounds(self.tilt_eff, self.steer_eff, margin)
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
        interval, terrain = self.interval, self.vehicle.terrain
        if not interval.uses_jets:
            return ca.MX(JET_SIZE, 0), ca.MX(2 * JET_SIZE, 0), ca.MX(3 * JET_SIZE, 0)
        n = self.N * interval.n_sites
        q = ca.reshape(V[self.variables.site_index(interval.sites).ravel(order="F").tolist()], 2, n)
        if self.terrain_parametric:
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

    def _assemble(self, V, p, goal: _Block, objective: _Block) -> tuple:
        """g (nG,) of ``V`` and the parameters ``p`` (the goal's, then the terrain's), and the Functions of
        its Jacobian and of the upper Hessian of the Lagrangian, assembled from the interval, goal and
        objective blocks."""
        interval, variables, N = self.interval, self.variables, self.N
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

    # variables -----------------------------------------------------------------
    def bounds(self, placement: Placement) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``V`` from ``placement`` (the first node's state fixed there).

        Parameters
        ----------
        placement : Placement

        Returns
        -------
        lbx, ubx : ndarray, shape (size of V,)
        """
        veh, s = self.vehicle, self.settings
        N, d = self.N, self.d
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
        lbx_state[tilts], ubx_state[tilts] = -self.tilt_eff, self.tilt_eff
        lbx_state[steers], ubx_state[steers] = -self.steer_eff, self.steer_eff
        T_lo = 1e-2 if s.objective == "time" else s.t_max
        lb = {"T": [T_lo], "X": np.tile(lbx_state[:, None], (1, N + 1)),
              "XC": np.tile(lbx_state[:, None], (1, N * d)), "ZC": -np.inf * np.ones((veh.nz, N * d)),
              "U": np.tile(-np.array(self.rate_limits())[:, None], (1, N + 1)),
              "MU": -np.inf * np.ones((lay.n_rigid_closure, N)),
              "S": np.tile(np.tile([-1.0, -1.0, -np.inf], len(self.obstacles))[:, None], (1, N))}
        ub = {"T": [s.t_max], "X": np.tile(ubx_state[:, None], (1, N + 1)),
              "XC": np.tile(ubx_state[:, None], (1, N * d)), "ZC": np.inf * np.ones((veh.nz, N * d)),
              "U": -lb["U"], "MU": np.inf * np.ones((lay.n_rigid_closure, N)), "S": -lb["S"]}
        lb["X"][:, 0] = placement.x0
        ub["X"][:, 0] = placement.x0
        return self.pack(lb), self.pack(ub)

    def unpack(self, v: np.ndarray) -> dict:
        """The blocks of ``V`` by name (:meth:`VariableLayout.unpack`)."""
        return self.variables.unpack(v)

    def pack(self, parts: dict) -> np.ndarray:
        """``V`` from its blocks by name (:meth:`VariableLayout.pack`)."""
        return self.variables.pack(parts)
