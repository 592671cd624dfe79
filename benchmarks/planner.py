"""Planner benchmark: solve time, IPOPT iterations and time per iteration on the tilt-limit case.

Run with ``make bench`` (or ``python benchmarks/planner.py``).  The case is
``problems/plan_bumps_tilt.toml`` with N = 25, 50, 100 intervals (degree 3).
"Build" is the one-off construction of the NLP and its derivative blocks.
"""
from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmr_casadi.planning.planner import Planner  # noqa: E402
from wmr_casadi.scenarios.loader import load_scenario  # noqa: E402


def main(sizes=(25, 50, 100)):
    scen = load_scenario(ROOT / "problems" / "plan_bumps_tilt.toml")
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    print(f"{'N':>4s} {'build':>8s} {'solve':>8s} {'iter':>5s} {'per iter':>9s} {'final time':>10s} "
          f"{'max tilt (sim)':>14s}  status")
    for n in sizes:
        tic = time.perf_counter()
        planner = Planner(veh, scen.goal, scen.limits, replace(scen.settings, intervals=n), scen.options,
                          scen.dt_out)
        build = time.perf_counter() - tic
        plan = planner.solve(placement)
        per = plan.solve_time / max(plan.iterations, 1)
        print(f"{n:4d} {build:7.2f}s {plan.solve_time:7.2f}s {plan.iterations:5d} {1e3 * per:7.1f}ms "
              f"{plan.final_time:9.4f}s {plan.max_tilt_sim:14.5f}  {plan.status}{'' if plan.success else ' (rejected)'}")


if __name__ == "__main__":
    main()
