"""Command line: ``wmr simulate FILE --out DIR``, ``wmr plan FILE --out DIR``, ``wmr sweep FILE --set ...``,
``wmr animate NPZ --out GIF``, ``wmr compare FILE --out DIR``, ``wmr terrain generate ...``.

Errors are printed as one line on stderr (``wmr: error: ...``) with a non-zero
exit status and no traceback; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import json


from ..errors import InputError, SimulationError, WmrError
from ..grids.files import write_grid
from ..grids.generate import generate_terrain
from ..progress import Progress
from ..results.trajectory import Trajectory
from ..scenarios.loader import load_scenario
from ..scenarios.plan import PlanScenario
from ..scenarios.vehicle import VehicleScenario
from ..simulation.vehicle import VehicleSimulator
from .compare import compare_designs
from .sweep import Sweep

__all__ = ["main"]


def _say_error(msg: str) -> None:
    print(f"wmr: error: {' '.join(str(msg).split())}", file=sys.stderr)


def _progress(args):
    """The progress reporter of a command: on stderr if it is a terminal, off with ``--quiet``."""
    return Progress(label=f"wmr {args.command}", quiet=getattr(args, "quiet", False))


def cmd_simulate(args) -> int:
    out = Path(args.out)
    scen = load_scenario(args.file)
    if isinstance(scen, PlanScenario):
        _say_error(f"{args.file} is a planning problem ([goal] section): run `wmr plan {args.file} --out DIR`")
        return 2
    tic = time.perf_counter()
    try:
        traj = scen.run(progress=_progress(args))
    except SimulationError as exc:  # the run could not start: no trajectory to write
        out.mkdir(parents=True, exist_ok=True)
        _say_error(str(exc))
        return 1
    wall = time.perf_counter() - tic
    out.mkdir(parents=True, exist_ok=True)
    if not traj.success:
        traj.to_npz(out / "trajectory.npz")
        if len(traj.t) >= 5:
            traj.plot(out)
        print(traj.summary())
        print(f"partial trajectory up to t = {traj.t[-1]:.4g} s written to {out / 'trajectory.npz'}")
        _say_error(traj.message)
        return 1
    traj.to_npz(out / "trajectory.npz")
    traj.plot(out)
    print(f"scenario {args.file}")
    print(traj.summary())
    print(f"total wall time including model build {wall:.3f} s")
    print(f"wrote {out / 'trajectory.npz'} and figures in {out}/")
    return 0


def cmd_plan(args) -> int:
    scen = load_scenario(args.file)
    if not isinstance(scen, PlanScenario):
        _say_error(f"{args.file}: not a planning problem (it needs [goal], [limits] and [planner] sections)")
        return 2
    return run_plan_scenario(scen, Path(args.out), progress=_progress(args))


def run_plan_scenario(scen: PlanScenario, out: Path, progress: Progress | None = None) -> int:
    """The work of ``wmr plan``: plan, re-simulate, write plan.npz, trajectory.npz, summary.json, figures."""
    out.mkdir(parents=True, exist_ok=True)
    veh = scen.vehicle()
    try:
        placement = veh.place(**scen.initial)
    except WmrError as exc:
        raise type(exc)(f"{scen.path}: [initial] {exc}") from None
    planner = scen.planner(veh)
    plan = planner.solve(placement, progress=progress)
    compare = None
    if scen.compare_inputs is not None:
        try:  # a drive that stops early is compared up to its stop
            compare = VehicleSimulator(veh, scen.compare_inputs, scen.options).simulate(
                placement, max(plan.final_time, 1e-3), scen.dt_out, progress=progress)
        except SimulationError:  # it cannot start: no comparison
            compare = None
    plan.to_npz(out / "plan.npz")
    if plan.simulation is not None:
        plan.simulation.to_npz(out / "trajectory.npz")
    summary = plan.summary_dict()
    if compare is not None:
        summary["compare_max_tilt"] = compare.max_tilt()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plan.plot(out, compare)
    print(f"scenario {scen.path}")
    print(f"{plan.message}")
    print(f"solver: {plan.status}, {plan.iterations} iterations, {plan.solve_time:.2f} s; final time "
          f"{plan.final_time:.4g} s; objective {plan.objective:.6g}")
    if plan.simulation is not None:
        print(f"goal error: plan {plan.goal_error_plan:.2e} m, re-simulation {plan.goal_error_sim:.2e} m "
              f"(tolerance {plan.goal.tolerance:g}); largest tilt {plan.max_tilt_sim:.4g} rad "
              f"(limit {plan.limits.tilt:g}); plan/simulation deviation {plan.deviation:.2e} m")
    if compare is not None:
        print(f"straight drive for comparison: largest tilt {summary['compare_max_tilt']:.4g} rad")
    written = ["plan.npz"] + (["trajectory.npz"] if plan.simulation is not None else []) + ["summary.json"]
    print(f"wrote {', '.join(written)} and figures in {out}/")
    if not plan.success:
        _say_error(plan.message + f" (best iterate written to {out / 'plan.npz'})")
        return 1
    return 0


def cmd_compare(args) -> int:
    scen = load_scenario(args.file)
    if not isinstance(scen, VehicleScenario) or scen.vehicle_kind != "3dof":
        _say_error(f"{args.file}: `wmr compare` needs a 3dof vehicle simulation file ([vehicle], [inputs])")
        return 2
    out = Path(args.out)
    tic = time.perf_counter()
    comp = compare_designs(scen.terrain, scen.inputs, scen.initial, scen.t_end, scen.dt_out, params=scen.params,
                           options=scen.options)
    comp.save(out)
    comp.plot(out)
    print(f"scenario {args.file}: {scen.t_end:g} s, the same terrain, inputs and placement for every design")
    print(comp.table())
    print(f"total wall time {time.perf_counter() - tic:.2f} s; wrote {out / 'compare.json'}, "
          f"{out / 'compare_slip.png'} and each design's run as NAME.npz (slip_speed: each wheel over time)")
    return 0


def cmd_animate(args) -> int:
    from ..viz.animation import animate
    if args.frames is not None and args.frames < 2:
        raise InputError(f"--frames must be at least 2, got {args.frames}")
    out = Path(args.out) if args.out is not None else Path(args.file).with_suffix(".gif")
    traj = Trajectory.from_npz(args.file)
    animate(traj, out, frames=args.frames, fps=args.fps, speed=args.speed, dpi=args.dpi,
            progress=_progress(args))
    ground = "" if traj.terrain_z is not None else " (the file holds no terrain heights: no ground drawn)"
    print(f"wrote {out}{ground}")
    return 0


def cmd_terrain_generate(args) -> int:
    x, y, z = generate_terrain(args.extent, args.spacing, args.roughness, args.correlation, seed=args.seed)
    out = write_grid(args.out, x, y, z)
    print(f"wrote {out}: {len(x)} x {len(y)} grid, x in [{x[0]:g}, {x[-1]:g}], y in [{y[0]:g}, {y[-1]:g}] m, "
          f"sample RMS {float((z ** 2).mean()) ** 0.5:.4g} m (requested {args.roughness:g}), seed {args.seed}")
    return 0


def _add_terrain_parser(sub) -> None:
    p = sub.add_parser("terrain", help="terrain (DEM) files")
    tsub = p.add_subparsers(dest="terrain_command", required=True)
    g = tsub.add_parser("generate", help="write a seeded Gaussian random terrain (.npz, .asc or .csv)")
    g.add_argument("--extent", nargs=4, type=float, required=True, metavar=("X0", "X1", "Y0", "Y1"),
                   help="rectangle (m)")
    g.add_argument("--spacing", type=float, required=True, help="grid spacing (m)")
    g.add_argument("--roughness", type=float, required=True, help="RMS height (m)")
    g.add_argument("--correlation", type=float, required=True,
                   help="correlation length (m): covariance roughness^2 exp(-r^2/correlation^2)")
    g.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    g.add_argument("--out", required=True, help="output file: .npz, .asc (ESRI ASCII grid) or .csv (x,y,z)")
    g.set_defaults(func=cmd_terrain_generate)


def cmd_sweep(args) -> int:
    if args.workers is not None and args.workers < 1:
        _say_error(f"--workers must be >= 1, got {args.workers}")
        return 2
    sweep = Sweep(args.file, args.set or [], args.terrain or [])
    out = Path(args.out)

    def progress(row, result):
        swept = " ".join(f"{k}={row[k]}" for k in (a.key for a in result.axes))
        if row["success"]:
            tilt = f"{row['max_tilt']:.4f} rad" if row["max_tilt"] is not None else "-"
            slip = f"{row['max_slip']:.2e}" if row["max_slip"] is not None else "-"
            what = f"ok, max slip {slip}, max tilt {tilt}, {row['wall_time']:.2f} s"
        else:
            what = f"FAILED: {row['error']}"
        print(f"[{len(result.rows)}/{result.n_runs}] run {row['run']} {swept}: {what}", flush=True)

    res = sweep.run(out, workers=args.workers, scheduler=args.scheduler, on_row=progress)
    if res.interrupted:
        _say_error(f"interrupted: kept the {len(res.rows)} of {res.n_runs} runs that finished in {out / 'sweep.csv'}")
        return 130
    print(f"wrote {out / 'sweep.csv'} and {out / 'sweep.png'} ({res.n_runs} run{'s' if res.n_runs != 1 else ''}, {len(res.failed)} failed)")
    if res.failed:
        _say_error(f"{len(res.failed)} of {res.n_runs} runs failed (see the error column of {out / 'sweep.csv'})")
        return 1
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="wmr", description="Kinematics of wheeled mobile robots with "
                                     "toroidal wheels on uneven terrain.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="simulate a scenario file (single wheel or vehicle)")
    p.add_argument("file", help="scenario file (.toml)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("plan", help="plan slip-free inputs to a goal, then re-simulate them")
    p.add_argument("file", help="planning scenario file (.toml)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_plan)
    _add_terrain_parser(sub)
    p = sub.add_parser("sweep", help="run every combination of overridden scenario keys, in parallel")
    p.add_argument("file", help="scenario file (.toml; wheel or vehicle simulation)")
    p.add_argument("--set", action="append", metavar="KEY=V1,V2,...",
                   help="a key path of the file and the values to sweep, as TOML literals "
                        "(e.g. vehicle.r1=0.03,0.05 or inputs.theta1_dot={poly=[0,1]},0.5); repeatable")
    p.add_argument("--terrain", nargs="+", metavar="DEM", help="DEM files to sweep (terrain.kind = \"dem\")")
    p.add_argument("--out", default="out", help="output folder for sweep.csv and sweep.png (default: out)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: number of CPUs)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:8786) instead of local processes")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("compare", help="run the paper's design comparison (torus tilt, locked, disk, VLA) "
                       "on a vehicle scenario")
    p.add_argument("file", help="3dof vehicle scenario file (.toml)")
    p.add_argument("--out", default="out", help="output folder for compare.json and the figure (default: out)")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("animate", help="animate a trajectory.npz (wheels, platform, contacts over the terrain)")
    p.add_argument("file", help="trajectory file (.npz, from `wmr simulate` or `wmr plan`)")
    p.add_argument("--out", default=None, help="animation file, .gif or .mp4 (MP4 needs ffmpeg; "
                   "default: FILE with the extension .gif)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default: 20)")
    p.add_argument("--frames", type=int, default=None, help="number of frames, evenly spaced in time "
                   "(default: real-time playback, 1 + fps * duration / speed, at most the samples)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed for the default --frames (default: 1)")
    p.add_argument("--dpi", type=int, default=80, help="resolution of the frames (default: 80)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_animate)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (WmrError, ValueError, TypeError, OSError) as exc:
        if args.debug:
            raise
        _say_error(str(exc))
        return 1
    except KeyboardInterrupt:
        _say_error("interrupted")
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI promises one line, never a traceback
        if args.debug:
            raise
        _say_error(f"internal error ({type(exc).__name__}): {exc} (run with --debug for the traceback)")
        return 3


if __name__ == "__main__":
    sys.exit(main())
