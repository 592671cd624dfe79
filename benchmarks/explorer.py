"""Explorer benchmark: the time from a slider's new value to the redrawn scene, for paper case 3 (10 s).

Run with ``make bench`` (or ``python benchmarks/explorer.py``); it runs on one core.  Each row is the best and
the median of ``REPEAT`` changes of one slider (the wall time of :meth:`Explorer.update`: the simulator for
the new inputs, whose compiled model comes from the cache; the run; the scene and the tilt plot as figure
dicts; their JSON for the widget's Output), then the same redraw split into its stages (the tilt plot, a few
lines, left out).  The target is 0.3 s.

The browser's own drawing of the new figure (WebGL) is not counted: it depends on the screen's machine.
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmr_casadi.apps.explorer import Explorer  # noqa: E402
from wmr_casadi.results.views import trajectory_figure  # noqa: E402
from wmr_casadi.scenarios.vehicle import place_initial  # noqa: E402
from wmr_casadi.simulation.vehicle import VehicleSimulator  # noqa: E402
from wmr_casadi.viz.scene import figure_json  # noqa: E402

REPEAT = 9
TARGET = 0.3


def changes(ex: Explorer, name: str, values) -> list:
    times = []
    for v in values:
        ex.sliders[name].value = v
        times.append(ex.redraw_time)
    return times


def main():
    if hasattr(os, "getloadavg"):
        print(f"load average {os.getloadavg()[0]:.2f} (the machine may be shared)")
    ex = Explorer(ROOT / "problems" / "vehicle_case3_bumps.toml", tilt_limit=0.05)
    changes(ex, "theta2_dot", [0.41, 0.42])          # the first changes load the compiled model
    print(f"{'slider change':32s} {'best':>8s} {'median':>8s}   (Explorer.update: simulate, figures, JSON)")
    rows = {"theta2_dot (an input)": ("theta2_dot", [0.40 + 0.005 * k for k in range(REPEAT)]),
            "x (the pose: placed again)": ("x", [0.01 * k for k in range(1, REPEAT + 1)]),
            "t_end (the duration)": ("t_end", [10.0 - 0.1 * k for k in range(REPEAT)])}
    for label, (name, values) in rows.items():
        t = changes(ex, name, values)
        print(f"{label:32s} {1e3 * min(t):6.0f} ms {1e3 * statistics.median(t):6.0f} ms")
    # the stages of one redraw
    scen = ex.scenario()
    placement = place_initial(ex.vehicle, ex.initial(), scen.path)
    stages = {"simulator (build, cached model)": [], "simulate 10 s": [], "scene figure dict": [],
              "JSON for the widget": []}
    for _ in range(REPEAT):
        tic = time.perf_counter()
        sim = VehicleSimulator(ex.vehicle, ex.inputs(), scen.options)
        stages["simulator (build, cached model)"].append(time.perf_counter() - tic)
        tic = time.perf_counter()
        traj = sim.simulate(placement, scen.t_end, scen.dt_out)
        stages["simulate 10 s"].append(time.perf_counter() - tic)
        tic = time.perf_counter()
        fig = trajectory_figure(traj, color="tilt", frames=ex.frames, time=float(traj.t[-1]), as_dict=True)
        stages["scene figure dict"].append(time.perf_counter() - tic)
        tic = time.perf_counter()
        figure_json(fig)
        stages["JSON for the widget"].append(time.perf_counter() - tic)
    print("stages of a redraw (best):")
    for label, t in stages.items():
        print(f"  {label:30s} {1e3 * min(t):6.1f} ms")
    total = sum(min(t) for t in stages.values())
    print(f"  {'sum':30s} {1e3 * total:6.1f} ms (target {1e3 * TARGET:.0f} ms: "
          f"{'met' if total <= TARGET else 'not met'})")


if __name__ == "__main__":
    main()
