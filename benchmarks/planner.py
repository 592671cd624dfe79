"""Planner benchmark: build, solve time, IPOPT iterations and time per iteration on the tilt-limit case.

Run with ``make bench`` (or ``python benchmarks/planner.py``).  The case is
``problems/plan_bumps_tilt.toml`` with N = 25, 50, 100, 200 intervals (degree 3), on one core
(the benchmark pins itself to one CPU, ``threads = 1``).  "build" is the construction of the NLP
(the compiled interval blocks come from the disk cache: the first row after a change to the model
code compiles them, about a minute, and says so); "solve" is IPOPT's wall time, split into the
derivative evaluations (Hessian of the Lagrangian and constraint Jacobian) and the rest (IPOPT and
MUMPS).  The last row is N = 50 with the blocks in CasADi's virtual machine (``jit = false``);
then re-plans (:meth:`Planner.replan`) at N = 20: from a state of the plan, to a moved goal and on a
changed map (the goal and the DEM's spline coefficients are the NLP's parameters).
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from wmr_casadi.geometry.dem import DEMTerrain  # noqa: E402
from wmr_casadi.planning.planner import Planner  # noqa: E402
from wmr_casadi.scenarios.loader import load_scenario  # noqa: E402
from wmr_casadi.simulation import jit  # noqa: E402


def run(scen, veh, placement, n: int, compiled: bool = True) -> str:
    built = jit.STATS["built"]
    tic = time.perf_counter()
    planner = Planner(veh, scen.goal, scen.limits, replace(scen.settings, intervals=n, threads=1, jit=compiled),
                      scen.options, scen.dt_out)
    build = time.perf_counter() - tic
    plan = planner.solve(placement)
    st = planner._solver.stats()
    derivs = st.get("t_wall_nlp_hess_l", 0.0) + st.get("t_wall_nlp_jac_g", 0.0)
    per = plan.solve_time / max(plan.iterations, 1)
    note = " (compiled now)" if jit.STATS["built"] > built else ""
    return (f"{n:4d} {'C' if compiled else 'VM':>3s} {build:7.2f}s {plan.solve_time:7.3f}s {plan.iterations:5d} "
            f"{1e3 * per:7.1f}ms {1e3 * derivs / max(plan.iterations, 1):9.1f}ms "
            f"{1e3 * (plan.solve_time - derivs) / max(plan.iterations, 1):8.1f}ms {plan.final_time:9.4f}s "
            f"{plan.max_tilt_sim:9.5f}  {plan.status}{'' if plan.success else ' (rejected)'}{note}")


def kkt_floor(scen, veh, placement, n: int = 50) -> str:
    """What factorising IPOPT's KKT matrix alone costs at N = ``n``: its size, the fill of an LDL^T
    factorisation under AMD ordering (CasADi's symbolic ``Sparsity.ldl``), its flops (the sum of the
    squared column counts of L), and the best of five numeric factorisations by CasADi's sparse
    ``ldl`` linear solver; times the plan's iterations, a floor for the solve under any tuning."""
    planner = Planner(veh, scen.goal, scen.limits, replace(scen.settings, intervals=n, threads=1), scen.options,
                      scen.dt_out)
    plan = planner.solve(placement)
    x, lam, p = plan.warm_start["x"], plan.warm_start["lam_g"], planner._parameters()
    _, J = planner._nlp_opts["jac_g"](x, p)
    U = planner._nlp_opts["hess_lag"](x, p, 1.0, lam)
    nV, nG = J.size2(), J.size1()
    # IPOPT's augmented system: the Hessian plus the barrier's diagonal, and a small regularisation
    K = ca.blockcat([[U + U.T - ca.diag(ca.diag(U)) + ca.DM.eye(nV), J.T], [J, -1e-8 * ca.DM.eye(nG)]])
    L, _ = K.sparsity().ldl(True)
    mflop = float(np.sum(np.diff(np.array(L.colind(), float)) ** 2)) / 1e6
    solver = ca.Linsol("kkt", "ldl", K.sparsity())
    solver.sfact(K)
    best = min(_timed(lambda: solver.nfact(K)) for _ in range(5))
    return (f"KKT matrix at N = {n}: {K.size1()} rows, {K.nnz()} nonzeros, L {L.nnz()} nonzeros (AMD), "
            f"{mflop:.0f} Mflop a factorisation, {1e3 * best:.1f} ms by CasADi's ldl "
            f"({mflop / 1e3 / best:.1f} Gflop/s); x {plan.iterations} iterations = {plan.iterations * best:.2f} s")


def _timed(f) -> float:
    tic = time.perf_counter()
    f()
    return time.perf_counter() - tic


def main(sizes=(25, 50, 100, 200)):
    scen = load_scenario(ROOT / "problems" / "plan_bumps_tilt.toml")
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    print(f"planner, {scen.path.name}, on CPU {sorted(os.sched_getaffinity(0))}")
    print(f"{'N':>4s} {'NLP':>3s} {'build':>8s} {'solve':>8s} {'iter':>5s} {'per iter':>9s} {'derivs/it':>10s} "
          f"{'rest/it':>9s} {'final t':>10s} {'max tilt':>9s}  status")
    for n in sizes:
        print(run(scen, veh, placement, n), flush=True)
    print(run(scen, veh, placement, 50, compiled=False), flush=True)
    print(kkt_floor(scen, veh, placement), flush=True)
    # a re-plan at N = 20 from the state of node 4 of a plan, warm-started from it (no re-simulation)
    planner = Planner(veh, scen.goal, scen.limits, replace(scen.settings, intervals=20, threads=1), scen.options,
                      scen.dt_out)
    plan = planner.solve(placement)
    print(f"plan, N = 20: {1e3 * plan.solve_time:.0f} ms, {plan.iterations} iterations")
    # re-plans: from node 4 of the plan; to a goal moved by 0.1 m (a parameter); on a map with a
    # 2 cm mound near the path (the spline coefficients are parameters); none rebuilds the NLP
    moved = replace(scen.goal, x=scen.goal.x + 0.1)
    terrain = veh.terrain
    X, Y = np.meshgrid(terrain.x, terrain.y, indexing="ij")
    mound = DEMTerrain(terrain.x + terrain.origin[0], terrain.y + terrain.origin[1],
                       terrain.z + 0.02 * np.exp(-((X - 0.1) ** 2 + (Y - 2.0) ** 2) / 0.3 ** 2),
                       degree=terrain.degree, origin=terrain.origin)
    for label, kwargs in (("from node 4", {}), ("to a goal 0.1 m aside", {"goal": moved}),
                          ("on a map with a 2 cm mound", {"terrain": mound})):
        tic = time.perf_counter()
        new = planner.replan(plan.states[4], plan.t[4], plan, validate=False, **kwargs)
        wall = time.perf_counter() - tic
        print(f"re-plan, N = 20, {label:27s}: solve {1e3 * new.solve_time:4.0f} ms, {new.iterations:2d} iterations, "
              f"call {1e3 * wall:4.0f} ms  ({new.status})")


if __name__ == "__main__":
    main()
