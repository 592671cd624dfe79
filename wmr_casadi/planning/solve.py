"""Solving the planner's NLP: the IPOPT solver and its variants, the iteration report, the raw plan.

:class:`Solvers` holds the solvers of one :class:`~wmr_casadi.planning.transcription.Transcription`:
the default one (built with it), the robust and warm variants and those that report their
iterations to a :class:`~wmr_casadi.progress.Progress` (built on first use).  :func:`run_solver`
runs one; :func:`plan_of_solution` makes the :class:`~wmr_casadi.planning.plan.Plan` of its result,
before any re-simulation.  :func:`check_linear_solver` refuses a linear solver IPOPT cannot load.
"""
from __future__ import annotations

import ctypes
import math
import time

import casadi as ca
import numpy as np

from ..errors import InputError
from .plan import Plan
from .settings import Goal, PlannerSettings

__all__ = ["IterationReport", "Solvers", "check_linear_solver", "plan_of_solution", "run_solver", "HSL_SYMBOLS"]


#: What an HSL library defines for each solver (the Fortran routine or the C interface that IPOPT calls).
HSL_SYMBOLS = {"ma27": ("ma27ad_", "ma27ad"), "ma57": ("ma57ad_", "ma57ad"),
               "ma77": ("ma77_analyse_d", "ma77_default_control_d"), "ma86": ("ma86_analyse_d", "ma86_default_control_d"),
               "ma97": ("ma97_analyse_d", "ma97_default_control_d")}


def check_linear_solver(settings: PlannerSettings) -> None:
    """Refuse an HSL solver whose library cannot be loaded (IPOPT would only say "Invalid_Option"
    after the build).

    Parameters
    ----------
    settings : PlannerSettings
        Its ``linear_solver`` and ``hsllib``.

    Raises
    ------
    InputError
        If ``linear_solver`` is an HSL solver (``ma27``, ...) and ``hsllib`` cannot be loaded.
    """
    s = settings
    if not s.linear_solver.startswith("ma"):
        return
    lib = s.hsllib or "libhsl.so"  # IPOPT's default name
    try:
        handle = ctypes.CDLL(lib)
    except OSError as err:
        raise InputError(f"[planner] `linear_solver` = {s.linear_solver!r} needs the HSL library, and "
                         f"`hsllib` = {lib!r} could not be loaded ({err}); give the path of libhsl.so "
                         f"(or libcoinhsl.so) as `hsllib`, or use 'mumps', which comes with CasADi") from None
    # a library that loads but is not HSL (IPOPT then reports Invalid_Option after its iterations)
    symbols = HSL_SYMBOLS[s.linear_solver]
    if not any(hasattr(handle, name) for name in symbols):
        raise InputError(f"[planner] `hsllib` = {lib!r} is not an HSL library with {s.linear_solver}: it does not "
                         f"define {' or '.join(symbols)}; give the path of libhsl.so (or libcoinhsl.so), or use "
                         f"`linear_solver` = 'mumps', which comes with CasADi")


class IterationReport(ca.Callback):
    """IPOPT iteration callback: the iteration, objective and largest constraint violation, to a Progress.

    Parameters
    ----------
    transcription : Transcription
        Its ``nlp``, bounds ``lbg``, ``ubg`` (read at each iteration: they change between solves) and
        ``settings.max_iter``.
    """

    def __init__(self, transcription):
        ca.Callback.__init__(self)
        self.transcription, self.progress, self.count = transcription, None, 0
        self._nx = transcription.nlp["x"].numel()
        self._ng = transcription.nlp["g"].numel()
        self._np = transcription.nlp["p"].numel()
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
            return ca.Sparsity.dense(self._np)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        # IPOPT calls this once per iteration, iteration 0 (the start point) included
        g = np.array(arg[ca.nlpsol_out().index("g")]).ravel()
        tr = self.transcription
        viol = float(np.max(np.maximum(np.maximum(tr.lbg - g, g - tr.ubg), 0.0), initial=0.0))
        f = float(arg[ca.nlpsol_out().index("f")])
        if self.progress is not None:
            self.progress.update(f"IPOPT iteration {self.count} (limit {tr.settings.max_iter}), "
                                 f"objective {f:.6g}, constraint violation {viol:.2e}")
        self.count += 1
        return [0]


class Solvers:
    """The IPOPT solvers of one transcription: 'default', 'robust' (IPOPT's default barrier start) and
    'warm' (from a previous solution), each also with an iteration report.

    Parameters
    ----------
    transcription : Transcription
        Its ``nlp`` and ``nlp_opts``.

    Attributes
    ----------
    default : Function
        The solver with the transcription's options, built here.
    robust_solver, warm_solver : Function or None
        The variants, built by :meth:`robust` and :meth:`warm` on first use.
    """

    def __init__(self, transcription):
        self.transcription = transcription
        self.default = ca.nlpsol("planner", "ipopt", transcription.nlp, transcription.nlp_opts)
        self.robust_solver = None
        self.warm_solver = None
        self._reporting: dict = {}  # variants with an iteration callback, built when progress is shown

    def variant_options(self, kind: str) -> dict:
        """IPOPT options of the solver variants: 'default', 'robust' (default barrier start), 'warm'."""
        o = dict(self.transcription.nlp_opts)
        if kind == "robust":
            o["ipopt.mu_init"] = 0.1
        elif kind == "warm":
            # the barrier starts near where the previous solve ended (tol 1e-8): from 1e-6 IPOPT first
            # moved off the warm point to re-centre (36 iterations for an unchanged problem, against 1)
            o.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-9,
                      "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9})
        return o

    def robust(self) -> ca.Function:
        """The 'robust' variant (built once)."""
        if self.robust_solver is None:
            self.robust_solver = ca.nlpsol("planner_robust", "ipopt", self.transcription.nlp,
                                           self.variant_options("robust"))
        return self.robust_solver

    def warm(self) -> ca.Function:
        """The 'warm' variant (built once)."""
        if self.warm_solver is None:
            self.warm_solver = ca.nlpsol("planner_warm", "ipopt", self.transcription.nlp, self.variant_options("warm"))
        return self.warm_solver

    def reporting(self, kind: str, progress) -> ca.Function:
        """The solver variant ``kind`` with an iteration callback that reports to ``progress`` (built once)."""
        cache = self._reporting
        if kind not in cache:
            report = IterationReport(self.transcription)
            o = self.variant_options(kind)
            o["iteration_callback"] = report
            cache[kind] = (ca.nlpsol(f"planner_{kind}_report", "ipopt", self.transcription.nlp, o), report)
        solver, report = cache[kind]
        report.progress, report.count = progress, 0
        return solver


def run_solver(solver: ca.Function, args: dict, progress=None) -> tuple[dict, dict, float]:
    """Run ``solver`` on ``args``, the progress (if any) finished whatever happens.

    Parameters
    ----------
    solver : Function
        An ``nlpsol`` (or anything called like one, with ``stats()``).
    args : dict
        ``x0``, ``lbx``, ``ubx``, ``lbg``, ``ubg``, ``p`` (and the multipliers of a warm start).
    progress : Progress, optional
        Already started.

    Returns
    -------
    sol : dict
        The solver's outputs.
    stats : dict
        ``solver.stats()``.
    solve_time : float
        Wall-clock time (s).
    """
    tic = time.perf_counter()
    try:
        sol = solver(**args)
    finally:
        if progress is not None:
            progress.finish()
    solve_time = time.perf_counter() - tic
    return sol, solver.stats(), solve_time


def plan_of_solution(transcription, sol: dict, st: dict, lbx: np.ndarray, ubx: np.ndarray, solve_time: float,
                     goal: Goal) -> Plan:
    """The plan of a solver's result, not yet validated (``success`` False); if IPOPT did not converge,
    its message names the status and the most violated constraint group.

    Parameters
    ----------
    transcription : Transcription
        The NLP solved.
    sol, st : dict
        The solver's outputs and stats.
    lbx, ubx : ndarray
        The bounds of ``V`` it was solved with.
    solve_time : float
        (s).
    goal : Goal
        The goal it was solved for (local coordinates).

    Returns
    -------
    Plan
    """
    tr = transcription
    veh = tr.vehicle
    v = np.array(sol["x"]).ravel()
    parts = tr.unpack(v)
    status = st.get("return_status", "unknown")
    converged = bool(st.get("success", False))
    gval = np.array(sol["g"]).ravel()
    viol = {}
    excess = np.maximum(np.maximum(tr.lbg - gval, gval - tr.ubg), 0.0)
    for name, spans in tr.g_groups:
        viol[name] = float(max((np.max(excess[a:b], initial=0.0) for a, b in spans), default=0.0))
    bviol = np.maximum(np.maximum(lbx - v, v - ubx), 0.0)
    viol["bounds"] = float(np.max(bviol, initial=0.0))
    N = tr.N
    T = float(np.ravel(parts["T"])[0])
    tk = np.linspace(0, T, N + 1)
    o = tr.P_nodes(parts["X"])
    P = np.array(o[5]).T
    goal_err = float(math.hypot(P[-1, 0] - goal.x, P[-1, 1] - goal.y))
    plan = Plan(success=False, status=status, message="", t=tk, inputs=parts["U"].T, states=parts["X"].T,
                platform_p=P, final_time=T, objective=float(sol["f"]), iterations=int(st.get("iter_count", -1)),
                solve_time=solve_time, goal=goal, limits=tr.limits, goal_error_plan=goal_err,
                violations=viol, solver_converged=converged, input_names=veh.input_names,
                state_names=veh.layout.state_names,
                origin=np.array(veh.terrain.file_origin, dtype=float),
                obstacles=tr.obstacles,
                crs=veh.terrain.crs,
                warm_start={"x": v, "lam_g": np.array(sol["lam_g"]).ravel(), "lam_x": np.array(sol["lam_x"]).ravel()})
    if not converged:
        worst = max(viol, key=viol.get)
        kind = "not converged" if "Maximum" in status or "Time" in status else "infeasible"
        plan.message = (f"planner {kind}: IPOPT status {status} after {plan.iterations} iterations; most "
                        f"violated constraint group: {worst} ({viol[worst]:.2e})")
    return plan
