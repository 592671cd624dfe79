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
iteration costs time linear in ``N``.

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
        for name in ("tilt", "steering", "wheel_rate", "steering_rate"):
            val = getattr(self.limits, name)
            if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val > 0 and math.isfinite(val)):
                raise InputError(f"limits `{name}` must be a positive number, got {val!r}")
        if not (self.goal.tolerance > 0):
            raise InputError(f"goal `tolerance` must be > 0, got {self.goal.tolerance!r}")
        terr = self.vehicle.terrain
        if not terr.contains(self.goal.x, self.goal.y):
            raise InputError(f"goal ({self.goal.x:g}, {self.goal.y:g}) is outside the terrain "
                             f"({terr.describe_domain()})")

    # transcription ---------------------------------------------------------
    def _rate_limits(self) -> list:
        """Bound on each input: ``wheel_rate`` for wheel spins, ``steering_rate`` for steering joints."""
        lim = self.limits
        return [lim.wheel_rate if n.startswith("theta") else lim.steering_rate for n in self.vehicle.input_names]

    def _build(self) -> None:
        veh, s, lim = self.vehicle, self.settings, self.limits
        N, d = s.intervals, s.degree
        nx, nz, nu = veh.nx, veh.nz, veh.nu
        roots = ca.collocation_points(d, "radau")
        tau = np.r_[0.0, roots]
        C, D, _ = ca.collocation_coeff(roots)  # (d+1, d) derivative and (d+1,) end-point weights
        C, D = np.array(C), np.array(D).ravel()
        extra = (np.arange(s.check_points) + 0.5) / s.check_points
        L = np.array([[np.prod([(te - tau[m]) / (tau[r] - tau[m]) for m in range(d + 1) if m != r])
                       for te in extra] for r in range(d + 1)])  # Lagrange weights (d+1, ne)
        self._tau, self._N, self._d = tau, N, d

        # --- one interval, on its local variables w = (T, Xk, Xc, Zc, Uk, Uk1, Xk1, mu) -------------
        T_s = ca.SX.sym("T")
        Xk, Xk1 = ca.SX.sym("Xk", nx), ca.SX.sym("Xk1", nx)
        Xc, Zc = ca.SX.sym("Xc", nx, d), ca.SX.sym("Zc", nz, d)
        Uk, Uk1 = ca.SX.sym("Uk", nu), ca.SX.sym("Uk1", nu)
        lay = veh.layout
        W, nmu = veh.nw, lay.n_rigid_closure
        mu = ca.SX.sym("mu", nmu)
        h = T_s / N
        Zall = ca.horzcat(Xk, Xc)
        # Spline terrains: the height jets at the 3 (d + 1) contact sites of an interval (the
        # collocation points and the next node) enter as inputs, with their derivatives from one
        # B-spline call per site; the chain rule through them is written out below.  Letting
        # CasADi differentiate through the spline's call nodes cost 50x more per interval.
        use_jets = hasattr(veh.terrain, "jet_derivatives")
        w = ca.vertcat(T_s, Xk, ca.vec(Xc), ca.vec(Zc), Uk, Uk1, Xk1, mu)
        nw = int(w.numel())
        off_xc, off_xk1 = 1 + nx, 1 + nx + nx * d + nz * d + 2 * nu
        sites = [off_xc + j * nx + k for j in range(d) for k in lay.contact_sites] + \
                [off_xk1 + k for k in lay.contact_sites]  # local index of ug; vg follows
        ns = len(sites) if use_jets else 0
        Js = ca.SX.sym("jets", 6, ns)
        jet_at = (lambda k: [Js[:, k * W + i] for i in range(W)]) if use_jets else (lambda k: None)
        coll, alg = [], []
        zero_z, zero_u = ca.SX.zeros(nz), ca.SX.zeros(nu)
        for j in range(d):
            uj = Uk + (Uk1 - Uk) * tau[j + 1]
            kin = veh.kinematics(Xc[:, j], Zc[:, j], uj, jet_at(j))
            coll.append(ca.mtimes(Zall, ca.DM(C[:, j])) - h * kin["xdot"])
            alg.append(kin["alg"])
        clos = veh.kinematics(Xk1, zero_z, zero_u, jet_at(d))["closure"][lay.n_distance_closure:]
        G = ca.jacobian(clos, Xk1)
        cont = Xk1 - ca.mtimes(Zall, ca.DM(D)) - ca.mtimes(G.T, mu)
        tilt_extra = ca.vec(ca.mtimes(Zall[lay.joint_states("tilt"), :], ca.DM(L)))
        steer_extra = ca.vec(ca.mtimes(Zall[lay.joint_states("steer"), :], ca.DM(L)))
        blocks = [("dynamics", ca.vertcat(*coll)), ("no-slip", ca.vertcat(*alg)), ("continuity", cont),
                  ("closure", clos), ("tilt", tilt_extra), ("steering", steer_extra)]
        c = ca.vertcat(*[e for _, e in blocks])
        nc = int(c.numel())
        t_eff = lim.tilt * (1 - s.backoff)
        # phi3 is quadratic between nodes (phi3' is linear): a smaller back-off suffices
        s_eff = lim.steering * (1 - 0.1 * s.backoff)
        bound = {"tilt": t_eff, "steering": s_eff}
        lo_k, hi_k, groups_k, off = [], [], [], 0
        for name, e in blocks:
            n = int(e.numel())
            lo_k.append(np.full(n, -bound.get(name, 0.0)))
            hi_k.append(np.full(n, bound.get(name, 0.0)))
            groups_k.append((name, off, off + n))
            off += n
        # derivatives of one interval, built once (the NLP's are block copies of these)
        lam = ca.SX.sym("lam", nc)
        Ds, Es = ca.SX.sym("D", 12, ns), ca.SX.sym("E", 18, ns)
        if use_jets:
            jv = ca.vec(Js)
            # B = d jets / d w: jet entry i of site s depends on (ug, vg) of that site
            B = ca.SX(6 * ns, nw)
            for si, li in enumerate(sites):
                for i in range(6):
                    B[6 * si + i, li] = Ds[2 * i, si]
                    B[6 * si + i, li + 1] = Ds[2 * i + 1, si]
            Jc = ca.jacobian(c, w) + ca.mtimes(ca.jacobian(c, jv), B)
            Lg = ca.dot(lam, c)
            y = ca.vertcat(w, jv)
            # L is linear in each of T (through h), the algebraic states, the inputs and mu, and
            # has no products among the last three: the columns of T, of the states at the
            # collocation points and the next node, and of the jets give the whole Hessian
            nonlin = [0] + list(range(off_xc, off_xc + nx * d)) + list(range(off_xk1, off_xk1 + nx)) + \
                list(range(nw, nw + 6 * ns))
            Hy = _hessian_from_columns(Lg, y, nonlin)
            gJ = ca.gradient(Lg, jv)
            HwJB = ca.mtimes(Hy[:nw, nw:], B)
            Hfull = Hy[:nw, :nw] + HwJB + HwJB.T + ca.mtimes([B.T, Hy[nw:, nw:], B])
            Msite = ca.SX(nw, nw)
            for si, li in enumerate(sites):
                for i in range(6):
                    g_i = gJ[6 * si + i]
                    exx, exy, eyy = Es[3 * i, si], Es[3 * i + 1, si], Es[3 * i + 2, si]
                    Msite[li, li] += g_i * exx
                    Msite[li, li + 1] += g_i * exy
                    Msite[li + 1, li] += g_i * exy
                    Msite[li + 1, li + 1] += g_i * eyy
            Hc = ca.triu(Hfull + Msite)
        else:
            Jc = ca.jacobian(c, w)
            nonlin = [0] + list(range(off_xc, off_xc + nx * d)) + list(range(off_xk1, off_xk1 + nx))
            Hc = ca.triu(_hessian_from_columns(ca.dot(lam, c), w, nonlin))
        jr, jc = Jc.sparsity().get_triplet()
        hr, hc = Hc.sparsity().get_triplet()
        f_c = ca.Function("interval_residual", [w, Js], [c])
        # common-subexpression elimination makes the big derivative blocks ~25% cheaper
        f_J = ca.Function("interval_jacobian", [w, Js, Ds], [ca.vertcat(*Jc.nonzeros())], {"cse": True})
        f_H = ca.Function("interval_hessian", [w, lam, Js, Ds, Es], [ca.vertcat(*Hc.nonzeros())], {"cse": True})
        par = ("thread", s.threads) if s.threads > 1 else ("serial",)
        mapN = lambda f: f.map(N, *par)

        # --- the global variable vector V = (T, X, XC, ZC, U, MU), column-major blocks ----------------
        shapes = [("T", (1, 1)), ("X", (nx, N + 1)), ("XC", (nx, N * d)), ("ZC", (nz, N * d)),
                  ("U", (nu, N + 1)), ("MU", (nmu, N))]
        offs, o = {}, 0
        for name, shp in shapes:
            offs[name] = o
            o += shp[0] * shp[1]
        nV = o
        col = lambda name, rows, k: offs[name] + k * rows + np.arange(rows)
        idx = np.stack([np.concatenate([[0], col("X", nx, k),
                                        np.concatenate([col("XC", nx, k * d + j) for j in range(d)]),
                                        np.concatenate([col("ZC", nz, k * d + j) for j in range(d)]),
                                        col("U", nu, k), col("U", nu, k + 1), col("X", nx, k + 1),
                                        col("MU", nmu, k)]) for k in range(N)], 1)  # (nw, N)
        V = ca.MX.sym("V", nV)
        W = ca.reshape(V[idx.ravel(order="F").tolist()], nw, N)
        if use_jets:
            site_idx = np.stack([np.stack([idx[li, k], idx[li + 1, k]]) for k in range(N) for li in sites], 1)
            Qs = ca.reshape(V[site_idx.ravel(order="F").tolist()], 2, N * ns)
            _, DJ, EJ = veh.terrain.jet_derivatives().map(N * ns)(Qs)
            # the residual takes the jets from the jet Function itself, whose custom Jacobians
            # keep g differentiable by CasADi too (the derivative blocks use DJ and EJ)
            JETS = veh.terrain.jet.map(N * ns)(Qs)
        else:
            JETS, DJ, EJ = ca.MX(6, 0), ca.MX(12, 0), ca.MX(18, 0)

        # goal (and heading) on the last node
        xN = ca.SX.sym("xN", nx)
        outN = veh.outputs(xN)
        P_end, Rp_end = outN[5], outN[4]
        goal_terms = [(P_end[0] - self.goal.x) ** 2 + (P_end[1] - self.goal.y) ** 2]
        tol_eff = self.goal.tolerance * (1 - s.backoff)
        glo, ghi, gnames = [-np.inf], [tol_eff ** 2], ["goal"]
        if self.goal.heading is not None:
            fwd = Rp_end[:, 1]
            cg, sg = math.cos(self.goal.heading), math.sin(self.goal.heading)
            st = math.sin(self.goal.heading_tolerance)
            goal_terms += [cg * fwd[1] - sg * fwd[0], cg * fwd[0] + sg * fwd[1]]
            glo += [-st, 0.0]
            ghi += [st, np.inf]
            gnames += ["heading", "heading"]
        gg = ca.vertcat(*goal_terms)
        ng = int(gg.numel())
        lam_goal = ca.SX.sym("lam_goal", ng)
        Jg = ca.jacobian(gg, xN)
        Hg = ca.triu(ca.hessian(ca.dot(lam_goal, gg), xN)[0])
        gjr, gjc = Jg.sparsity().get_triplet()
        ghr, ghc = Hg.sparsity().get_triplet()
        f_goal = ca.Function("goal", [xN], [gg, ca.vertcat(*Jg.nonzeros())])
        f_goal_H = ca.Function("goal_hessian", [xN, lam_goal], [ca.vertcat(*Hg.nonzeros())])
        idxN = col("X", nx, N)

        # objective: T (or effort) plus input smoothing, on V directly (it is quadratic)
        Vs = ca.SX.sym("V", nV)
        Ts = Vs[0]
        Us = ca.reshape(Vs[offs["U"]:offs["U"] + nu * (N + 1)], nu, N + 1)
        scale = ca.DM(self._rate_limits())
        reg = s.smoothing * ca.sumsqr((Us[:, 1:] - Us[:, :-1]) / ca.repmat(scale, 1, N))
        if s.objective == "time":
            fs = Ts + reg
        else:
            wq = np.r_[0.5, np.ones(N - 1), 0.5] / N
            fs = s.t_max * ca.dot(ca.sum1((Us / ca.repmat(scale, 1, N + 1)) ** 2).T, ca.DM(wq)) + reg
        Hf = ca.triu(ca.hessian(fs, Vs)[0])
        fhr, fhc = Hf.sparsity().get_triplet()
        f_obj = ca.Function("objective", [Vs], [fs])
        f_obj_H = ca.Function("objective_hessian", [Vs], [ca.vertcat(*Hf.nonzeros())])

        # --- assemble the NLP and its exact derivatives from the blocks ----------------------------------
        Cm = mapN(f_c)(W, JETS)
        gvec = ca.vertcat(ca.vec(Cm), f_goal(V[idxN.tolist()])[0])
        self._lbg = np.concatenate([np.tile(np.concatenate(lo_k), N), glo])
        self._ubg = np.concatenate([np.tile(np.concatenate(hi_k), N), ghi])
        self._g_groups = [(name, [(k * nc + a, k * nc + b) for k in range(N)]) for name, a, b in groups_k]
        self._g_groups.append(("goal", [(N * nc, N * nc + 1)]))
        if ng > 1:
            self._g_groups.append(("heading", [(N * nc + 1, N * nc + ng)]))
        nG = N * nc + ng
        # Jacobian: every nonzero belongs to exactly one block
        rows = np.concatenate([k * nc + np.asarray(jr) for k in range(N)] + [N * nc + np.asarray(gjr, int)])
        cols = np.concatenate([idx[np.asarray(jc), k] for k in range(N)] + [idxN[np.asarray(gjc, int)]])
        Jvals = ca.vertcat(ca.vec(mapN(f_J)(W, JETS, DJ)), f_goal(V[idxN.tolist()])[1])
        order = np.lexsort((rows, cols))
        spJ = ca.Sparsity.triplet(nG, nV, rows[order].tolist(), cols[order].tolist())
        Jmat = ca.MX(spJ, Jvals[order.tolist()])
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nG)
        # Hessian: blocks overlap (T, shared nodes and inputs), so nonzeros are summed
        Lk = ca.reshape(lam_g[:N * nc], nc, N)
        hv = ca.vertcat(ca.vec(mapN(f_H)(W, Lk, JETS, DJ, EJ)), f_goal_H(V[idxN.tolist()], lam_g[N * nc:]),
                        lam_f * f_obj_H(V))
        hrow = np.concatenate([idx[np.asarray(hr), k] for k in range(N)] + [idxN[np.asarray(ghr, int)],
                                                                           np.asarray(fhr, int)])
        hcol = np.concatenate([idx[np.asarray(hc), k] for k in range(N)] + [idxN[np.asarray(ghc, int)],
                                                                           np.asarray(fhc, int)])
        r_, c_ = np.minimum(hrow, hcol), np.maximum(hrow, hcol)  # upper triangle
        key = c_ * nV + r_
        uniq, where = np.unique(key, return_inverse=True)         # sorted by column, then row: CCS order
        spH = ca.Sparsity.triplet(nV, nV, (uniq % nV).tolist(), (uniq // nV).tolist())
        S = ca.DM(ca.Sparsity.triplet(len(uniq), len(key), where.tolist(), list(range(len(key)))), 1.0)
        Hmat = ca.MX(spH, ca.mtimes(S, hv))
        p = ca.MX.sym("p", 0)
        jac_g = ca.Function("nlp_jac_g", [V, p], [gvec, Jmat], ["x", "p"], ["g", "jac_g_x"])
        hess_lag = ca.Function("nlp_hess_l", [V, p, lam_f, lam_g], [Hmat],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        opts = {"ipopt.print_level": s.print_level, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": s.max_iter, "ipopt.tol": s.tol, "ipopt.hessian_approximation": s.hessian,
                "error_on_fail": False, "jac_g": jac_g, "ipopt.mu_init": s.mu_init,
                # QAMD ordering copes with the dense column of the final time (2x faster factorisations)
                "ipopt.mumps_pivot_order": 6}
        if s.hessian == "exact":
            opts["hess_lag"] = hess_lag
        self._nlp_opts = opts
        self._nlp = {"x": V, "f": f_obj(V), "g": gvec}
        self._solver = ca.nlpsol("planner", "ipopt", self._nlp, opts)
        self._warm_solver = None
        self._reporting: dict = {}  # solver variants with an iteration callback, built when progress is shown
        self._shapes = shapes  # layout of the variable vector: (name, (rows, cols)), column-major blocks
        self._P_nodes = veh.outputs.map(N + 1)
        self._tilt_eff, self._steer_eff = t_eff, s_eff

    def _bounds(self, placement: Placement):
        veh, lim, s = self.vehicle, self.limits, self.settings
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
        out, off = {}, 0
        for name, shape in self._shapes:
            n = shape[0] * shape[1]
            out[name] = np.asarray(v[off:off + n]).reshape(shape, order="F")
            off += n
        return out

    def _pack(self, parts: dict) -> np.ndarray:
        return np.concatenate([np.ravel(np.asarray(parts[k], float), order="F") for k, _ in self._shapes])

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
        try:
            traj = sim.simulate(placement, times=times)
            xs = np.c_[traj.contact_coords.reshape(len(traj.t), veh.layout.n_contact), traj.joints]
        except SimulationError as exc:
            part = exc.result
            xs = np.c_[part.contact_coords.reshape(len(part.t), veh.layout.n_contact), part.joints] if part is not None and len(part.t) \
                else placement.x0[None, :]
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

        ``progress`` is passed to :meth:`VehicleSimulator.simulate`."""
        # a uniform grid through every node: the audit's finite differences need even spacing
        per = max(1, int(math.ceil(plan.final_time / self._N / self.dt_out)))
        times = np.linspace(0.0, plan.final_time, self._N * per + 1)
        sim = VehicleSimulator(self.vehicle, plan.input_signals(), self.sim_options)
        try:
            traj = sim.simulate(placement, times=times, progress=progress)
            stopped = None
        except SimulationError as exc:
            traj, stopped = exc.result, str(exc)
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


def _hessian_from_columns(L, y, cols: list):
    """Hessian of the scalar ``L`` in ``y`` when every second derivative involves ``y[cols]``.

    The other variables enter ``L`` linearly, so their block of the Hessian is zero and the
    full Hessian follows by symmetry from its columns ``cols`` (fewer AD directions).
    """
    n = y.numel()
    g = ca.gradient(L, y)
    Hc = ca.jacobian(g, y[cols])            # (n, len(cols))
    E = ca.DM(ca.Sparsity.triplet(n, len(cols), cols, list(range(len(cols)))), 1.0)  # embeds columns
    A = ca.mtimes(Hc, E.T)                  # columns cols of H, zero elsewhere
    S = ca.mtimes([E, Hc[cols, :], E.T])    # the (cols, cols) block, counted twice below
    return A + A.T - S


def plan_motion(vehicle: Vehicle, placement: Placement, goal: Goal, limits: Limits,
                settings: PlannerSettings | None = None, **kw) -> Plan:
    """One-shot planning (see :class:`Planner`)."""
    return Planner(vehicle, goal, limits, settings, **kw).solve(placement)


