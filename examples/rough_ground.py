"""Planning across rough ground in closed loop: plan on the terrain as the wheel sees it, drive on
the true terrain, re-plan from where the vehicle is.

    .venv/bin/python examples/rough_ground.py [--period 1.0]

The ground is ``problems/rough_field.npz`` (RMS 3.7 cm, correlation 0.3 m, 2 cm grid).  Each plan is
made on the closing of the DEM by a ball of twice the wheel's radius (troughs narrower than that are
bridged, so the planned contact never jumps), executed for ``period`` seconds by the simulator on the
true DEM (where contacts do jump), and the next plan starts from the simulated state.  The executed
motion is what counts: it must end within the goal's tolerance with every tilt within its limit.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wmr_casadi import DEMTerrain, Vehicle  # noqa: E402
from wmr_casadi.planning.planner import Planner  # noqa: E402
from wmr_casadi.planning.receding import closed_loop  # noqa: E402
from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings  # noqa: E402

FIELD = ROOT / "problems" / "rough_field.npz"


def run(goal=(0.8, 5.5), period: float = 1.0, tilt: float = 0.2):
    """The closed loop of this example; returns ``(ClosedLoop, planner)``."""
    terrain = DEMTerrain.from_file(FIELD)
    vehicle = Vehicle(terrain)
    start = vehicle.place(x=0.0, y=0.5, heading=math.pi / 2)
    planner = Planner(vehicle, Goal(*goal, tolerance=0.05), Limits(tilt=tilt),
                      PlannerSettings(t_max=30.0, threads=1), start=start)
    return closed_loop(planner, vehicle, start, period=period), planner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--period", type=float, default=1.0)
    args = ap.parse_args()
    loop, planner = run(period=args.period)
    print(f"planned on {planner.surface.describe()}")
    print(loop.message)
    print(f"{len(loop.plans)} plans, IPOPT time {sum(loop.solve_times):.1f} s; goal error {loop.goal_error:.3f} m; "
          + ", ".join(f"{k} up to {v:.3f} rad" for k, v in loop.max_joint.items()))


if __name__ == "__main__":
    main()
