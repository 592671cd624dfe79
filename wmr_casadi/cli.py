"""Command line: ``wmr simulate FILE --out DIR``, ``wmr plan FILE --out DIR``, ``wmr animate NPZ --out GIF``.

Errors are printed as one line on stderr (``wmr: error: ...``) with a non-zero
exit status and no traceback; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import SimulationError, WmrError

__all__ = ["main"]


def _say_error(msg: str) -> None:
    print(f"wmr: error: {' '.join(str(msg).split())}", file=sys.stderr)


def _progress(args):
    """The progress reporter of a command: on stderr if it is a terminal, off with ``--quiet``."""
    from .progress import Progress
    return Progress(label=f"wmr {args.command}", quiet=getattr(args, "quiet", False))


def cmd_simulate(args) -> int:
    from .scenario import load_scenario
    out = Path(args.out)
    scen = load_scenario(args.file)
    if getattr(scen, "kind", "") == "plan":
        _say_error(f"{args.file} is a planning problem ([goal] section): run `wmr plan {args.file} --out DIR`")
        return 2
    tic = time.perf_counter()
    try:
        traj = scen.run(progress=_progress(args))
    except SimulationError as exc:
        out.mkdir(parents=True, exist_ok=True)
        if exc.result is not None and len(exc.result.t):
            exc.result.to_npz(out / "trajectory.npz")
            if len(exc.result.t) >= 5:
                exc.result.plot(out)
            print(exc.result.summary())
            print(f"partial trajectory up to t = {exc.t:.4g} s written to {out / 'trajectory.npz'}")
        _say_error(str(exc))
        return 1
    wall = time.perf_counter() - tic
    out.mkdir(parents=True, exist_ok=True)
    traj.to_npz(out / "trajectory.npz")
    traj.plot(out)
    print(f"scenario {args.file}")
    print(traj.summary())
    print(f"total wall time including model build {wall:.3f} s")
    print(f"wrote {out / 'trajectory.npz'} and figures in {out}/")
    return 0


def cmd_plan(args) -> int:
    from .scenario import load_scenario
    scen = load_scenario(args.file)
    if getattr(scen, "kind", "") != "plan":
        _say_error(f"{args.file}: not a planning problem (it needs [goal], [limits] and [planner] sections)")
        return 2
    from .planner import run_plan_scenario
    return run_plan_scenario(scen, Path(args.out), progress=_progress(args))


def cmd_animate(args) -> int:
    from .animation import animate
    from .results import Trajectory
    from .errors import InputError
    if args.frames is not None and args.frames < 2:
        raise InputError(f"--frames must be at least 2, got {args.frames}")
    out = Path(args.out) if args.out is not None else Path(args.file).with_suffix(".gif")
    traj = Trajectory.from_npz(args.file)
    animate(traj, out, frames=args.frames, fps=args.fps, speed=args.speed, dpi=args.dpi,
            progress=_progress(args))
    ground = "" if traj.terrain_z is not None else " (the file holds no terrain heights: no ground drawn)"
    print(f"wrote {out}{ground}")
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
