"""Benchmarks: wall time, integrator steps and real-time factor of the shipped cases.

Run with ``make bench`` (or ``python benchmarks/run.py``); it runs on one core.  Times are the best of
``REPEAT`` runs on one process (10 for case 3 over 20 s, the target); "integrate" is the
fastest integrator call, "total" the fastest whole run, which includes building the IDAS/CVODES
integrator for the output grid (a few ms) but not the model graphs.
"""
from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

# The target is for one core: run on one, with no BLAS worker threads to compete for it (they
# must be turned off before numpy and CasADi load their BLAS libraries).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "problems"))

from make_bumps import bumps  # noqa: E402
from wmr_casadi.scenarios.loader import load_scenario  # noqa: E402
from wmr_casadi.geometry.dem import DEMTerrain  # noqa: E402
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.simulation.vehicle import VehicleSimulator  # noqa: E402

REPEAT = 3


def _integrate(res) -> float:
    return getattr(res, "stats", {}).get("wall_time", 0.0)


def best(fn, repeat=REPEAT):
    """The run whose integrator call was fastest, and the best total wall time."""
    out, times = None, []
    for _ in range(repeat):
        tic = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - tic)
        if out is None or _integrate(res) < _integrate(out):
            out = res
    return out, min(times)


def row(name, traj, wall, extra=""):
    span = traj.t[-1] - traj.t[0]
    integ = traj.stats.get("wall_time", float("nan"))
    print(f"{name:32s} {span:6.1f} s {1e3 * integ:9.1f} ms {1e3 * wall:9.1f} ms {traj.stats.get('steps', -1):7d} "
          f"{span / integ:9.0f}  {extra}")


def main():
    if hasattr(os, "sched_getaffinity"):
        print(f"on CPU {sorted(os.sched_getaffinity(0))}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"{'case':32s} {'motion':>8s} {'integrate':>12s} {'total':>12s} {'steps':>7s} {'RT factor':>9s}")
    print("(integrate: the integrator call; total: with the checks and outputs; RT factor from integrate)")
    for name in ("wheel_flat", "wheel_bumps"):
        scen = load_scenario(ROOT / "problems" / f"{name}.toml")
        sim = scen.simulator()
        traj, wall = best(lambda: sim.simulate(scen.q0, scen.t_end, scen.dt_out))
        row(name, traj, wall, f"slip {traj.audit().max_relative_slip:.1e}")
    for name in ("vehicle_case1_flat", "vehicle_case2_incline", "vehicle_case3_bumps"):
        scen = load_scenario(ROOT / "problems" / f"{name}.toml")
        veh = scen.vehicle()
        pl, t_place = best(lambda: veh.place(**scen.initial))
        sim = VehicleSimulator(veh, scen.inputs, scen.options)
        traj, wall = best(lambda: sim.simulate(pl, scen.t_end, scen.dt_out))
        row(name, traj, wall, f"placement {1e3 * t_place:.1f} ms")
        if name == "vehicle_case3_bumps":
            traj, wall = best(lambda: sim.simulate(pl, 20.0, scen.dt_out), 10)
            row(name + " (20 s)", traj, wall, f"best of 10; simulate / integrate {wall / _integrate(traj):.2f}")
            # the same run as an ODE in the 21 differential states (velocities solved in the RHS)
            ode = VehicleSimulator(veh, scen.inputs, dataclasses.replace(scen.options, form="ode"))
            traj, wall = best(lambda: ode.simulate(pl, 20.0, scen.dt_out))
            row(name + " (20 s, ode)", traj, wall, f"closure {traj.max_closure_residual():.1e}")
    # rough ground: 20 s over 120 stones, contacts moving to stones and back (one run: it takes tens of seconds)
    scen = load_scenario(ROOT / "problems" / "vehicle_rocky.toml")
    veh = scen.vehicle()
    pl = veh.place(**scen.initial)
    sim = VehicleSimulator(veh, scen.inputs, scen.options)
    traj, wall = best(lambda: sim.simulate(pl, scen.t_end, scen.dt_out), 1)
    row("vehicle_rocky (120 stones)", traj, wall, f"transfers {len(traj.contact_events)}, {traj.status}")
    print("\ncase 3 inputs on DEMs of the bumps terrain with n x n points (same domain), 20 s of motion, best of 3;")
    print("the bicubic spline (the paper's) and the biquintic ([terrain] degree = 5) through the same points:")
    scen = load_scenario(ROOT / "problems" / "vehicle_case3_bumps.toml")
    for degree in (3, 5):
        for n in (100, 400, 1000):
            x, y = np.linspace(-3, 3, n), np.linspace(-2, 6, n)
            X, Y = np.meshgrid(x, y, indexing="ij")
            tic = time.perf_counter()
            dem = DEMTerrain(x, y, bumps(X, Y), degree=degree)
            dem.span_arrays()  # the span table is part of the fit
            t_fit = time.perf_counter() - tic
            veh = Vehicle(dem, scen.params)
            pl, t_place = best(lambda: veh.place(**scen.initial), 1)
            sim = VehicleSimulator(veh, scen.inputs, scen.options)
            traj, wall = best(lambda: sim.simulate(pl, 20.0, scen.dt_out))
            row(f"case 3, DEM {n}x{n}, degree {degree}", traj, wall,
                f"fit {t_fit:.2f} s, placement {1e3 * t_place:.1f} ms")
            del dem, veh, sim, traj  # the 1000x1000 tables are large

    process()


def process():
    """``wmr simulate`` of case 3 as a whole process (warm model cache), and its stages and figures:
    ``benchmarks/command.py``, in a process of its own (pinned to this one CPU, as the rows above)."""
    import subprocess
    print()
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "command.py")], check=True, cwd=ROOT)


if __name__ == "__main__":
    main()
