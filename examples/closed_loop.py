"""Closed-loop re-planning: plan on a coarse DEM, execute on the true DEM, re-plan every 0.5 s.

The true terrain is the spline terrain of case 3 (``problems/bumps.npz``, 0.1 m grid); the planner
sees the same ground resampled on a 0.4 m grid, whose bumps are smoothed.  Each plan is executed for
0.5 s with the simulator on the true DEM, then the vehicle re-plans from the simulated state (the full
state: contact coordinates and joints), warm-started from the plan it was executing.

    .venv/bin/python examples/closed_loop.py [--out DIR] [--goal-y 3.5] [--intervals 20]

prints each plan's solve time and the executed tilts, and writes ``DIR/closed_loop.png`` (the plans
against the execution).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmr_casadi import DEMTerrain, Vehicle  # noqa: E402
from wmr_casadi.planning.planner import Planner  # noqa: E402
from wmr_casadi.planning.receding import closed_loop  # noqa: E402
from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings  # noqa: E402

BUMPS = ROOT / "problems" / "bumps.npz"


def run(goal_y: float = 3.5, intervals: int = 20, period: float = 0.5, coarse: float = 0.4, tilt: float = 0.01):
    """The closed loop of this example; returns ``(ClosedLoop, planner, plant)``."""
    true_terrain = DEMTerrain.from_file(BUMPS)
    model_terrain = DEMTerrain.from_file(BUMPS, resample=coarse)
    plant, model = Vehicle(true_terrain), Vehicle(model_terrain)
    placement = plant.place(x=0.0, y=-0.5, heading=math.pi / 2)
    planner = Planner(model, Goal(0.0, goal_y, 0.05), Limits(tilt=tilt),
                      PlannerSettings(intervals=intervals, t_max=30.0, threads=1, backoff=0.3))
    return closed_loop(planner, plant, placement, period=period), planner, plant


def plot(loop, out: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for k, (plan, start) in enumerate(zip(loop.plans, loop.starts)):
        ax1.plot(plan.platform_p[:, 0], plan.platform_p[:, 1], ".", ms=2, label="plans" if k == 0 else None,
                 color="0.6")
        tilt = [i for i, n in enumerate(plan.state_names) if n.startswith("delta")]
        ax2.plot(start + plan.t, plan.states[:, tilt[0]], ".", ms=2, color="0.6", label="plans" if k == 0 else None)
    ax1.plot(loop.platform_p[:, 0], loop.platform_p[:, 1], "k", label="executed (true DEM)")
    ax1.set_xlabel("x (m)"), ax1.set_ylabel("y (m)"), ax1.legend(fontsize=7), ax1.set_title("P")
    for k, name in enumerate(loop.joint_names):
        if name.startswith("delta"):
            ax2.plot(loop.t, loop.joints[:, k], label=f"{name} executed")
    ax2.set_xlabel("t (s)"), ax2.set_ylabel("tilt (rad)"), ax2.legend(fontsize=7), ax2.set_title("tilts")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "closed_loop.png", dpi=100)
    return out / "closed_loop.png"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/closed_loop")
    ap.add_argument("--goal-y", type=float, default=3.5)
    ap.add_argument("--intervals", type=int, default=20)
    args = ap.parse_args(argv)
    loop, planner, _ = run(args.goal_y, args.intervals)
    for k, (start, t) in enumerate(zip(loop.starts, loop.solve_times)):
        print(f"plan {k}: at t = {start:.2f} s, IPOPT {t * 1e3:.0f} ms, {loop.plans[k].iterations} iterations")
    print(loop.message)
    print("largest executed joints:", {k: round(v, 5) for k, v in loop.max_joint.items()})
    print("figure:", plot(loop, Path(args.out)))
    return 0 if loop.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
