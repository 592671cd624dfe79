"""Planning on rough ground against smooth ground, at the same N: `make bench` prints the figures.

    .venv/bin/python benchmarks/rough_planning.py [--intervals 40]

The smooth reference is ``problems/plan_bumps_tilt.toml``; the rough ones are
``problems/plan_rough_field.toml`` (a Gaussian random field) and ``problems/plan_rocky.toml``
(stones), each planned on the terrain as the wheel sees it and re-simulated on the truth.  Each line:
the surface planned on, the build time (a warm compile cache), IPOPT's iterations and solve time
(every re-solve of the refinements included), and the verdict.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from wmr_casadi.scenarios.loader import load_scenario

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
FILES = ("plan_bumps_tilt.toml", "plan_rough_field.toml", "plan_rocky.toml")


def one(name: str, intervals: int) -> str:
    scen = load_scenario(PROBLEMS / name)
    scen.settings = dataclasses.replace(scen.settings, intervals=intervals)
    veh = scen.vehicle()
    placement = scen.placement(veh)
    tic = time.perf_counter()
    planner = scen.planner(veh, placement)
    build = time.perf_counter() - tic
    plan = planner.solve(placement)
    return (f"{name:24s} N {intervals:3d}  build {build:6.1f} s  solve {plan.solve_time:6.1f} s  "
            f"{plan.iterations:4d} iterations  {'ok' if plan.success else 'rejected'}: {plan.message[:70]}\n"
            f"{'':24s} planned on {planner.surface.describe()[:110]}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=40)
    args = ap.parse_args(argv)
    print(f"rough against smooth ground, N = {args.intervals}")
    for name in FILES:
        print(one(name, args.intervals), flush=True)


if __name__ == "__main__":
    main()
