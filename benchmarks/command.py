"""``wmr simulate`` of paper case 3 as a whole process, and what its figures cost.

Run with ``python benchmarks/command.py`` (``make bench`` runs it through ``benchmarks/run.py``).
Prints, on a warm model cache and a warm bytecode cache (one run first, not counted; the bytecode in a
temporary ``PYTHONPYCACHEPREFIX``, whether or not the shell sets ``PYTHONDONTWRITEBYTECODE``):

* the process's wall time and CPU time (user + system, from ``getrusage``), best of ``REPEAT``,
  with the figures and with ``--no-figures`` (and once more without any bytecode cache, every module
  compiled from its source as with ``PYTHONDONTWRITEBYTECODE=1``), ``python -c "import wmr_casadi.apps.cli"``
  alone and the bare interpreter with numpy and CasADi (``python -c "import numpy, casadi"``);
* in a fresh process: the stages of the command (import, scenario, run, files) and each figure,
  drawn and written as ``wmr simulate`` does, the first time (what one command pays, font loading
  included) and the best of ``REPEAT`` further times, in CPU time (``time.process_time``);
* ``wmr animate`` of the run over 20 s (401 frames) as a process (``--animate`` runs this part alone).

The machine may be shared: the load average is printed with the figures.
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "problems" / "vehicle_case3_bumps.toml"
#: Runs of each measurement (the best is printed).
REPEAT = 5


def _child_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def environment(pycache: str | None) -> dict:
    """The children's environment: bytecode written to and read from ``pycache``, or none at all (None)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    env["MPLBACKEND"] = "Agg"
    if pycache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    else:
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def run_process(args: list, repeat: int = REPEAT, env: dict | None = None) -> tuple[float, float]:
    """Best wall time and best CPU time (s) of ``python args`` over ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        cpu0, tic = _child_cpu(), time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True, cwd=ROOT,
                       env=env or environment(None))
        walls.append(time.perf_counter() - tic)
        cpus.append(_child_cpu() - cpu0)
    return min(walls), min(cpus)


def processes(pycache: str, repeat: int = REPEAT) -> None:
    """The whole command as a process, with and without figures, the imports alone."""
    env = environment(pycache)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["-m", "wmr_casadi.apps.cli", "simulate", str(CASE), "--out", tmp, "--quiet"]
        run_process(cmd, 1, env)  # warms the compiled-model cache and the bytecode cache
        rows = [("wmr simulate (figures)", run_process(cmd, repeat, env)),
                ("wmr simulate --no-figures", run_process(cmd + ["--no-figures"], repeat, env)),
                ("  the same without bytecode cache", run_process(cmd + ["--no-figures"], repeat, environment(None))),
                ("python -c 'import wmr_casadi.apps.cli'",
                 run_process(["-c", "import wmr_casadi.apps.cli"], repeat, env)),
                ("python -c 'import numpy, casadi'", run_process(["-c", "import numpy, casadi"], repeat, env))]
    print(f"{CASE.name} as a process, warm caches, best of {repeat}:")
    for name, (wall, cpu) in rows:
        print(f"  {name:40s} wall {wall:5.2f} s   cpu {cpu:5.2f} s")


def stages(repeat: int = REPEAT) -> None:
    """The stages of the command in this (fresh) process, CPU time: the first time, then the best of ``repeat``."""
    clock = time.process_time
    t0 = clock()
    from wmr_casadi.apps.terrain import write_path_outputs
    from wmr_casadi.results.geojson import path_geojson
    from wmr_casadi.scenarios.loader import load_scenario
    t_import = clock() - t0
    t0 = clock()
    scen = load_scenario(CASE)
    t_load = clock() - t0
    t0 = clock()
    traj = scen.run()
    t_run = clock() - t0
    t0 = clock()
    traj.summary()
    t_summary = clock() - t0
    rows = [("import of the command's modules", t_import, None), ("read the scenario (DEM, spline)", t_load, None),
            ("model load from the cache, run, outputs", t_run, None), ("summary (with the audit)", t_summary, None)]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)

        def timed(fn) -> tuple[float, float]:
            times = []
            for _ in range(repeat + 1):
                tic = clock()
                fn()
                times.append(clock() - tic)
            return times[0], min(times[1:])

        rows.append(("trajectory.npz", *timed(lambda: traj.to_npz(out / "trajectory.npz"))))
        from wmr_casadi.apps.outputs import write_json
        rows.append(("path.geojson", *timed(lambda: write_json(out / "p.geojson", path_geojson(traj, "path"),
                                                               indent=None))))
        tic = clock()
        import matplotlib.figure  # noqa: F401  (what the first figure imports)
        from wmr_casadi.viz import plots
        from wmr_casadi.viz.canvas import close_figure, save_png
        rows.append(("import matplotlib", clock() - tic, None))

        def draw(make, name):
            def fn():
                fig = make(traj)
                save_png(fig, out / f"{name}.png")
                close_figure(fig)
            return fn

        first = {}
        first["path_map"] = timed(lambda: write_path_outputs(traj, out))
        rows.append(("path.geojson + path_map.png", *first["path_map"]))
        for name, make in plots.VEHICLE_FIGURES.items():
            first[name] = timed(draw(make, name))
            rows.append((f"{name}.png", *first[name]))
        figures = sum(a for a, _ in first.values())
        best = sum(b for _, b in first.values())
    print(f"\nstages of `wmr simulate {CASE.name}` in one process, CPU time (first; best of {repeat} more):")
    for name, a, b in rows:
        print(f"  {name:42s} {1e3 * a:7.0f} ms" + (f"  {1e3 * b:7.0f} ms" if b is not None else ""))
    print(f"  {'all figures (path map included)':42s} {1e3 * figures:7.0f} ms  {1e3 * best:7.0f} ms")


def animation(pycache: str, repeat: int = 2) -> None:
    """``wmr animate`` of case 3 over 20 s (401 frames at 20 fps, the default real-time playback) as a process."""
    env = environment(pycache)
    text = CASE.read_text().replace('file = "bumps.npz"', f'file = "{(ROOT / "problems" / "bumps.npz").as_posix()}"')
    assert "t_end = 10.0" in text
    with tempfile.TemporaryDirectory() as tmp:
        scen = Path(tmp) / "case3_20s.toml"
        scen.write_text(text.replace("t_end = 10.0", "t_end = 20.0"))
        subprocess.run([sys.executable, "-m", "wmr_casadi.apps.cli", "simulate", str(scen), "--out", tmp,
                        "--no-figures", "--quiet"], check=True, capture_output=True, cwd=ROOT, env=env)
        wall, cpu = run_process(["-m", "wmr_casadi.apps.cli", "animate", str(Path(tmp) / "trajectory.npz"), "--out",
                                 str(Path(tmp) / "run.gif"), "--quiet"], repeat, env)
        size = (Path(tmp) / "run.gif").stat().st_size
    print(f"\nwmr animate of {CASE.name} over 20 s (401 frames, GIF of {size / 2 ** 20:.1f} MB), best of {repeat}: "
          f"wall {wall:5.2f} s   cpu {cpu:5.2f} s")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--stages":
        stages()
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--animate":
        with tempfile.TemporaryDirectory() as pycache:
            animation(pycache)
        return
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as pycache:
        processes(pycache)
        # the stages in a fresh process, so that the first figure pays what a command pays
        subprocess.run([sys.executable, __file__, "--stages"], check=True, cwd=ROOT, env=environment(pycache))
        animation(pycache)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} at the end")


if __name__ == "__main__":
    main()
