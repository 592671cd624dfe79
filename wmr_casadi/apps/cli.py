"""Command line: ``wmr simulate FILE --out DIR``, ``wmr plan FILE --out DIR``, ``wmr sweep FILE --set ...``,
``wmr animate NPZ --out GIF``, ``wmr view NPZ --out HTML``, ``wmr compare FILE --out DIR``, ``wmr terrain generate ...``.

Errors are printed as one line on stderr (``wmr: error: ...``) with a non-zero
exit status and no traceback; ``--debug`` shows the traceback.
"""
from __future__ import annotations

if __name__ == "__main__":  # run as the program: a signal while the modules below load ends it at once
    import os as _os
    import signal as _signal

    def _early_interrupt(signum, frame):
        _os.write(2, b"wmr: error: interrupted (no output written)\n")
        _os._exit(130)

    _signal.signal(_signal.SIGINT, _early_interrupt)
    _signal.signal(_signal.SIGTERM, _early_interrupt)

import argparse
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError, SimulationError, WmrError
from ..interrupts import Interrupted, stop_on_signals
from ..progress import Progress
from ..results.trajectory import Trajectory
from ..scenarios.loader import load_scenario
from ..scenarios.vehicle import VehicleScenario
from ..scenarios.wheel import WheelScenario
from .console import exit_stuck, say_error, terminal
from .outputs import OWNS, OutputFolder, os_reason, out_path, replace_file, write_json
from .terrain import add_terrain_commands, write_path_outputs
# Each command imports what only it needs (the planner, sweeps, the designs, the terrain generator)
# in its function: `wmr simulate` loads neither the planner nor matplotlib.
if TYPE_CHECKING:
    from ..scenarios.plan import PlanScenario

__all__ = ["main", "DEFAULT_OUT"]

#: The output folder of a command without --out.
DEFAULT_OUT = "out"


def _progress(args):
    """The progress reporter of a command: on stderr if it is a terminal, off with ``--quiet``."""
    return Progress(label=f"wmr {args.command}", quiet=getattr(args, "quiet", False))


def _out(args) -> Path:
    """The --out folder (an empty one refused); the default said in the 'wrote' line (see :func:`_where`)."""
    return out_path(args.out, folder=True) if args.out is not None else Path(DEFAULT_OUT)


def _where(args, folder: Path) -> str:
    """``folder`` as the 'wrote' line names it, saying when it is the default."""
    return f"{folder}/" + ("" if args.out is not None else " (the default --out; choose with --out DIR)")


def _interrupted(partial, folder: OutputFolder, out: Path) -> int:
    """Write what an interrupted command computed, say so, exit 130: a simulation's trajectory up to there,
    or the planner's last iterate (plan.npz); no figures, so that it ends at once."""
    if isinstance(partial, Trajectory) and len(partial.t):
        name, what = "trajectory.npz", f"{partial.message}: partial trajectory"
    elif partial is not None and not isinstance(partial, Trajectory):
        name, what = "plan.npz", "interrupted: the last iterate of the planner"
    else:
        say_error("interrupted before anything was computed to keep: nothing written")
        return 130
    partial.to_npz(folder / name)
    folder.commit()
    say_error(f"{what} written to {out / name}")
    return 130


def cmd_simulate(args) -> int:
    out = _out(args)
    scen = load_scenario(args.file, progress=_progress(args))
    if not isinstance(scen, (WheelScenario, VehicleScenario)):  # the third kind: a planning problem
        say_error(f"{args.file} is a planning problem ([goal] section): run `wmr plan {args.file} --out DIR`")
        return 1
    with OutputFolder(out, OWNS["simulate"]) as folder:
        tic = time.perf_counter()
        try:
            traj = scen.run(progress=_progress(args))
        except SimulationError as exc:  # the run could not start: no trajectory to write
            say_error(str(exc))
            return 1
        except Interrupted as exc:
            return _interrupted(exc.partial, folder, out)
        wall = time.perf_counter() - tic
        traj.to_npz(folder / "trajectory.npz")
        # path.geojson, and the path over the DEM's hillshade unless the figures are off
        write_path_outputs(traj, folder.dir, "path_map.png" if args.figures else None)
        if args.figures and (traj.success or len(traj.t) >= 5):
            from .view import write_run_view
            traj.plot(folder.dir)
            write_run_view(traj, folder / "view.html", f"wmr simulate: {Path(args.file).name}")
        folder.commit()
    if not traj.success:
        print(traj.summary())
        print(f"partial trajectory up to t = {traj.t[-1]:.4g} s written to {out / 'trajectory.npz'}")
        say_error(traj.message)
        return 1
    print(f"scenario {args.file}")
    print(traj.summary())
    print(f"total wall time including model build {wall:.3f} s")
    what = "figures and view.html" if args.figures else "path.geojson (no figures: --no-figures)"
    print(f"wrote {out / 'trajectory.npz'} and {what} in {_where(args, out)}")
    return 0


def cmd_plan(args) -> int:
    from ..scenarios.plan import PlanScenario
    scen = load_scenario(args.file, progress=_progress(args))
    if not isinstance(scen, PlanScenario):
        say_error(f"{args.file}: not a planning problem (it needs [goal], [limits] and [planner] sections)")
        return 1
    return run_plan_scenario(scen, _out(args), progress=_progress(args), where=_where(args, _out(args)))


def run_plan_scenario(scen: PlanScenario, out: Path, progress: Progress | None = None,
                      where: str | None = None) -> int:
    """The work of ``wmr plan``: plan, re-simulate, write plan.npz, trajectory.npz, summary.json, figures.

    The files go into ``out`` atomically (see :class:`~wmr_casadi.apps.outputs.OutputFolder`): a plan
    without a re-simulation leaves no older ``trajectory.npz``.  ``where`` names ``out`` in the
    'wrote' line.
    """
    from ..planning.collocation import compile_needed
    from .compare import comparison_drive
    where = where or f"{out}/"
    with OutputFolder(out, OWNS["plan"]) as folder:
        veh = scen.vehicle()
        placement = scen.placement(veh)
        s = scen.settings
        seconds = compile_needed(veh, s.degree, s.check_points, tuple(o.structure for o in scen.obstacles)) \
            if s.jit else None
        if seconds is not None:
            print(f"first plan for this vehicle and these obstacles: compiling its model to C, about "
                  f"{seconds:.0f} s (later plans load it from the cache)", flush=True)
        planner = scen.planner(veh, placement)   # an infeasible start is named before the build
        try:
            plan = planner.solve(placement, progress=progress)
        except Interrupted as exc:
            return _interrupted(exc.partial, folder, out)
        compare = comparison_drive(veh, placement, scen, plan.final_time, progress)
        plan.to_npz(folder / "plan.npz")
        if plan.simulation is not None:
            plan.simulation.to_npz(folder / "trajectory.npz")
            write_path_outputs(plan.simulation, folder.dir, "plan_map.png")
        summary = plan.metrics()
        if compare is not None:
            summary["compare_max_tilt"] = compare.max_tilt()
        write_json(folder / "summary.json", summary)
        plan.plot(folder.dir, compare)
        from .view import write_plan_view
        write_plan_view(plan, folder / "view.html", f"wmr plan: {Path(scen.path).name}")
        folder.commit()
    print(f"scenario {scen.path}")
    m = summary
    print(f"{m['message']}")
    print(f"solver: {m['solver_status']}, {m['iterations']} iterations, {m['solve_time']:.2f} s; final time "
          f"{m['final_time']:.4g} s; objective {m['objective']:.6g}")
    print(f"planned on {m['plan_surface']}")
    if plan.simulation is not None:
        print(f"goal error: plan {m['goal_error_plan']:.2e} m, re-simulation {m['goal_error_simulation']:.2e} m "
              f"(tolerance {m['goal_tolerance']:g}); largest tilt {m['max_tilt_simulation']:.4g} rad "
              f"(limit {m['tilt_limit']:g}); plan/simulation deviation {m['plan_simulation_deviation']:.2e} m")
    if compare is not None:
        print(f"straight drive for comparison: largest tilt {summary['compare_max_tilt']:.4g} rad")
    written = ["plan.npz"] + (["trajectory.npz"] if plan.simulation is not None else []) + ["summary.json"]
    print(f"wrote {', '.join(written)}, figures and view.html in {where}")
    if not plan.success:
        say_error(plan.message + f" (best iterate written to {out / 'plan.npz'})")
        return 1
    return 0


def cmd_compare(args) -> int:
    from ..models.designs import DESIGNS
    from .compare import compare_designs
    scen = load_scenario(args.file)
    if not isinstance(scen, VehicleScenario) or scen.vehicle_kind != "3dof":
        say_error(f"{args.file}: `wmr compare` needs a 3dof vehicle simulation file ([vehicle], [inputs])")
        return 1
    out = _out(args)
    tic = time.perf_counter()
    with OutputFolder(out, OWNS["compare"] + tuple(f"{name}.npz" for name in DESIGNS)) as folder:
        comp = compare_designs(scen.terrain, scen.inputs, scen.initial, scen.t_end, scen.dt_out,
                               params=scen.params, options=scen.options)
        comp.save(folder.dir)
        comp.plot(folder.dir)
        folder.commit()
    print(f"scenario {args.file}: {scen.t_end:g} s, the same terrain, inputs and placement for every design")
    print(comp.table())
    print(f"total wall time {time.perf_counter() - tic:.2f} s; wrote {out / 'compare.json'}, "
          f"{out / 'compare_slip.png'} and each design's run as NAME.npz (slip_speed: each wheel over time) "
          f"in {_where(args, out)}")
    return 0


def cmd_animate(args) -> int:
    from ..viz.animation import FORMATS, animate
    if args.frames is not None and args.frames < 2:
        raise InputError(f"--frames must be at least 2, got {args.frames}")
    out = out_path(args.out) if args.out is not None else Path(args.file).with_suffix(".gif")
    traj = Trajectory.from_npz(args.file)
    replace_file(out, lambda tmp: animate(traj, tmp, frames=args.frames, fps=args.fps, speed=args.speed,
                                          dpi=args.dpi, progress=_progress(args)), extensions=FORMATS)
    ground = "" if traj.terrain_z is not None else " (the file holds no terrain heights: no ground drawn)"
    print(f"wrote {out}{ground}")
    return 0


def cmd_view(args) -> int:
    from .view import run_view
    color = None if args.color.lower() == "none" else args.color
    out = run_view(args.file, args.out, terrain=args.terrain, color=color, exaggeration=args.exaggeration,
                   frames=args.frames)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, plotly.js inside: opens offline)")
    return 0


def cmd_terrain_generate(args) -> int:
    from ..grids.files import WRITE_EXTENSIONS, write_grid
    from ..grids.generate import add_rocks, generate_terrain
    out_path(args.out)  # before the work: an empty --out
    x, y, z = generate_terrain(args.extent, args.spacing, args.roughness, args.correlation, seed=args.seed)
    rms = float((z ** 2).mean()) ** 0.5
    if args.rocks:
        z = add_rocks(x, y, z, args.rocks, args.rock_height, args.rock_width, seed=args.seed)
    out = replace_file(args.out, lambda tmp: write_grid(tmp, x, y, z), extensions=WRITE_EXTENSIONS)
    stones = f", {args.rocks} stones" if args.rocks else ""
    print(f"wrote {out}: {len(x)} x {len(y)} grid, x in [{x[0]:g}, {x[-1]:g}], y in [{y[0]:g}, {y[-1]:g}] m, "
          f"sample RMS {rms:.4g} m (requested {args.roughness:g}){stones}, seed {args.seed}")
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
    g.add_argument("--rocks", type=int, default=0, help="number of smooth stones added (default 0)")
    g.add_argument("--rock-height", nargs=2, type=float, default=(0.03, 0.09), metavar=("MIN", "MAX"),
                   help="range of the stones' heights (m, default 0.03 0.09)")
    g.add_argument("--rock-width", nargs=2, type=float, default=(0.05, 0.10), metavar=("MIN", "MAX"),
                   help="range of the stones' base widths (m, default 0.05 0.10); the spacing should be a fifth "
                        "of the smallest or finer")
    g.add_argument("--out", required=True, help="output file: .npz, .asc (ESRI ASCII grid) or .csv (x,y,z)")
    g.set_defaults(func=cmd_terrain_generate)
    add_terrain_commands(tsub)


def cmd_sweep(args) -> int:
    from .sweep import Sweep
    if args.workers is not None and args.workers < 1:
        say_error(f"--workers must be >= 1, got {args.workers}")
        return 1
    sweep = Sweep(args.file, args.set or [], args.terrain or [])
    out = _out(args)

    def progress(row, result):
        swept = " ".join(f"{k}={row[k]}" for k in (a.key for a in result.axes))
        if row["success"]:
            tilt = f"{row['max_tilt']:.4f} rad" if row["max_tilt"] is not None else "-"
            slip = (f"{row['max_slip']:.2e}" if row["max_slip"] is not None else
                    "unresolved (samples too coarse)" if row["audit_resolved"] is False else "-")
            what = f"ok, max slip {slip}, max tilt {tilt}, {row['wall_time']:.2f} s"
        else:
            what = f"FAILED: {row['error']}"
        print(f"[{len(result.rows)}/{result.n_runs}] run {row['run']} {swept}: {what}", flush=True)

    with OutputFolder(out, OWNS["sweep"]) as folder:
        res = sweep.run(folder.dir, workers=args.workers, scheduler=args.scheduler, on_row=progress,
                        figures=args.figures)
        folder.commit()
    if res.interrupted:
        say_error(f"interrupted: kept the {len(res.rows)} of {res.n_runs} runs that finished in {out / 'sweep.csv'}")
        return 130
    runs = ", each run's figures (runN_NAME.png)" if args.figures else ""
    print(f"wrote {out / 'sweep.csv'}{runs} and {out / 'sweep.png'} ({res.n_runs} run{'s' if res.n_runs != 1 else ''}, "
          f"{len(res.failed)} failed) in {_where(args, out)}")
    if res.failed:
        say_error(f"{len(res.failed)} of {res.n_runs} runs failed (see the error column of {out / 'sweep.csv'})")
        return 1
    return 0


class _UsageError(Exception):
    """A command line argparse refuses (printed as the one error line, exit 1)."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one ``wmr: error:`` line (no usage block) and exit status 1."""

    def error(self, message: str):
        # the error line starts `wmr: error:` already: a sub-command names itself without the prefix
        command = self.prog.partition(" ")[2]
        raise _UsageError(f"{command + ': ' if command else ''}{message} (see {self.prog} --help)")


def main(argv=None) -> int:
    parser = _Parser(prog="wmr", description="Kinematics of wheeled mobile robots with "
                                     "toroidal wheels on uneven terrain.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="simulate a scenario file (single wheel or vehicle)")
    p.add_argument("file", help="scenario file (.toml)")
    p.add_argument("--out", default=None, help="output folder (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.add_argument("--figures", action=argparse.BooleanOptionalAction, default=True,
                   help="write the PNG figures (default); --no-figures writes trajectory.npz and path.geojson "
                        "only, without loading matplotlib (and removes the figures of an earlier run in --out)")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("plan", help="plan slip-free inputs to a goal, then re-simulate them")
    p.add_argument("file", help="planning scenario file (.toml)")
    p.add_argument("--out", default=None, help="output folder (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_plan)
    _add_terrain_parser(sub)
    p = sub.add_parser("sweep", help="run every combination of overridden scenario keys, in parallel")
    p.add_argument("file", help="scenario file (.toml; wheel or vehicle simulation)")
    p.add_argument("--set", action="append", metavar="KEY=V1,V2,...",
                   help="a key path of the file and the values to sweep, as TOML literals "
                        "(e.g. vehicle.r1=0.03,0.05 or inputs.theta1_dot={poly=[0,1]},0.5); repeatable")
    p.add_argument("--terrain", nargs="+", metavar="DEM", help="DEM files to sweep (terrain.kind = \"dem\")")
    p.add_argument("--out", default=None, help="output folder for sweep.csv and sweep.png (default: out)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: number of CPUs)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:8786) instead of local processes")
    p.add_argument("--figures", action="store_true",
                   help="also write each run's figures, as `wmr simulate` draws them, as runN_NAME.png in --out "
                        "(off by default: about a second a run)")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("compare", help="run the paper's design comparison (torus tilt, locked, disk, VLA) "
                       "on a vehicle scenario")
    p.add_argument("file", help="3dof vehicle scenario file (.toml)")
    p.add_argument("--out", default=None, help="output folder for compare.json and the figure (default: out)")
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
    p = sub.add_parser("view", help="write an interactive 3-D page (one HTML file, opens offline) of a "
                       "trajectory.npz or plan.npz")
    p.add_argument("file", help="trajectory.npz (wmr simulate, wmr plan) or plan.npz (wmr plan)")
    p.add_argument("--out", default=None, help="the page (.html; default: view.html beside FILE)")
    p.add_argument("--terrain", default=None, metavar="DEM",
                   help="draw this DEM file's nodes around the motion as the ground (default: the coarse heights "
                        "the run stores)")
    p.add_argument("--color", default="tilt", metavar="SIGNAL",
                   help="colour the contact paths by tilt (default), slip_speed, kmin, time, a signal name or none")
    p.add_argument("--exaggeration", type=float, default=1.0, help="draw the heights this many times (default: 1)")
    p.add_argument("--frames", type=int, default=None, help="animation frames (default: up to 120)")
    p.set_defaults(func=cmd_view)
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        say_error(str(exc))
        return 1
    code = _run(args)
    if argv is None and code == 130:
        # an interrupted program exits at once: the interpreter's teardown of CasADi's objects takes
        # a few tenths of a second, and nothing is left to write
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code


def _run(args) -> int:
    """Run the command of ``args``: errors as one line and an exit status (see :func:`main`)."""
    # a signal during a long call into C ends the process (exit_stuck), see stop_on_signals
    with stop_on_signals(exit_stuck), terminal(args.debug):
        try:
            return args.func(args)
        except OSError as exc:  # the reason in words and the file, not errno's numbers
            if args.debug:
                raise
            where = f" ({exc.filename})" if exc.filename else ""
            say_error(f"{os_reason(exc)}{where}")
            return 1
        except (WmrError, ValueError, TypeError) as exc:
            if args.debug:
                raise
            say_error(str(exc))
            return 1
        except KeyboardInterrupt:  # before anything was computed to keep: the output folder is unchanged
            say_error("interrupted (no output written)")
            return 130
        except Exception as exc:  # noqa: BLE001 - the CLI promises one line, never a traceback
            if _interrupted_inside(exc):
                say_error("interrupted (no output written)")
                return 130
            if args.debug:
                raise
            say_error(f"internal error ({type(exc).__name__}): {exc} (run with --debug for the traceback)")
            return 3


def _interrupted_inside(exc: BaseException) -> bool:
    """Whether ``exc`` stands for a Ctrl-C raised inside a call into C (Python then reports a
    ``SystemError``, "returned a result with an exception set", with the interrupt as its cause)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())
