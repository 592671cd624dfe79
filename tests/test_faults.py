"""Faults and bad input (issue 14): interrupts, outputs written atomically, strict JSON, messages,
a goal at the start, the audit's limits in summaries and sweeps, warnings as one line.

Each test reproduces a fault of the code before the issue (said in its comment) and checks the
behaviour that replaced it.
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_one_error_line, run_cli
from wmr_casadi import FlatTerrain, Plan, Torus, Vehicle, VehicleSimulator, WheelSimulator, load_scenario
from wmr_casadi.apps import cli
from wmr_casadi.apps.compare import comparison_drive
from wmr_casadi.apps.outputs import MANIFEST, OWNS, OutputFolder, strict
from wmr_casadi.apps.sweep import run_sweep
from wmr_casadi.errors import InputError, InputTypeError, describe, echo, finite_number
from wmr_casadi.interrupts import Interrupted, received, watch
from wmr_casadi.progress import Progress
from wmr_casadi.results.trajectory import Trajectory
from wmr_casadi.simulation import integrators, jit

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def scenario_copy(tmp_path: Path, name: str, *edits: tuple, out: str | None = None) -> Path:
    """``problems/NAME`` with text replacements, written to tmp_path (terrain files made absolute)."""
    text = (PROBLEMS / name).read_text().replace('"bumps.npz"', f'"{PROBLEMS / "bumps.npz"}"')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / (out or name)
    path.write_text(text)
    return path


def no_nan(text: str):
    """json.loads that refuses NaN and infinities (a strict reader)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def long_run(tmp_path: Path) -> Path:
    # case 1 on flat ground over 1e6 s: minutes of integration at 50000 samples, and the model is cached
    return scenario_copy(tmp_path, "vehicle_case1_flat.toml", ("t_end = 20.0", "t_end = 1000000.0"),
                         ("dt_out = 0.01", "dt_out = 20.0"), out="long.toml")


# ----------------------------------------------------------------------------------------------
# 1. interrupts
# ----------------------------------------------------------------------------------------------

def signal_and_wait(proc: subprocess.Popen, sig) -> tuple:
    """Send ``sig`` to a running command and wait for it: ``(seconds from the signal to the exit, the
    CompletedProcess)``; a command that had already ended, or does not end, fails the test."""
    try:
        assert proc.poll() is None, proc.communicate()
        tic = time.perf_counter()
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
        return time.perf_counter() - tic, subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_simulate_at_once_and_keeps_the_partial_trajectory(tmp_path, sig):
    # before: SIGINT was taken for an integrator failure and the run redone sample by sample from
    # t = 0 (exit 0 after 54 s); SIGTERM killed the process with nothing written
    scen = long_run(tmp_path)
    warm = load_scenario(scen)
    warm.t_end, warm.dt_out = 1.0, 0.5
    assert warm.run().success  # builds and caches the compiled model before the timed process
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "simulate", str(scen), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    for _ in range(1200):  # the output folder's temporary sibling appears just before the run starts
        if list(tmp_path.glob(".o.*.tmp")) or proc.poll() is not None:
            break
        time.sleep(0.05)
    time.sleep(1.5)  # well inside the integration (which takes minutes)
    elapsed, done = signal_and_wait(proc, sig)
    assert elapsed < 2.0, elapsed  # the issue asks 0.5 s; a margin for a loaded machine
    line = assert_one_error_line(done, 130)
    assert line.startswith("wmr: error: interrupted at t = ") and "partial trajectory written" in line
    run = Trajectory.from_npz(out / "trajectory.npz")
    assert not run.success and run.status == "interrupted"
    assert 2 <= len(run.t) < 50001 and 0 < run.t[-1] < 1e6
    assert np.all(np.diff(run.t) > 0) and np.all(np.isfinite(run.platform_p))
    assert not list(tmp_path.glob(".o.*.tmp"))  # nothing left behind


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_signal_during_a_long_c_call_ends_the_command_at_once(tmp_path):
    """A signal that arrives while the main thread is inside one long call into C (here LAPACK fitting a
    4000 x 4000 DEM, tens of seconds in which Python runs no handler) still ends the command within the
    grace period: exit 130, one error line, the earlier output files intact, no temporary folder left.
    Before, the signal waited for the call to return (1.35 s measured in a planner build, minutes here)."""
    n = 4000
    x, y = np.linspace(0.0, 40.0, n), np.linspace(0.0, 40.0, n)
    np.savez(tmp_path / "big.npz", x=x, y=y, z=np.zeros((n, n)))
    scen = tmp_path / "big.toml"
    scen.write_text('[wheel]\nr1 = 0.05\nr2 = 0.25\n[terrain]\nkind = "dem"\nfile = "big.npz"\n'
                    '[motion]\nomega = [1.0, 0.0, 0.5]\n[initial]\nug = 20.0\nvg = 20.0\n')
    out = tmp_path / "o"
    out.mkdir()
    (out / "trajectory.npz").write_bytes(b"earlier run")
    env = dict(os.environ, MPLBACKEND="Agg", WMR_MEMORY_LIMIT="64G", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "simulate", str(scen), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(6.0)  # imports and reading take a few seconds; the fit of 4000 x 4000 takes much longer
    elapsed, done = signal_and_wait(proc, signal.SIGINT)
    assert elapsed < 1.5, elapsed  # the grace is 0.35 s; a margin for a loaded machine
    line = assert_one_error_line(done, 130)
    assert "interrupted" in line and "no output written" in line
    assert (out / "trajectory.npz").read_bytes() == b"earlier run"
    assert not list(tmp_path.glob(".o.*.tmp"))


@pytest.mark.compile
def test_keyboard_interrupt_propagates_from_simulate_with_the_run_so_far(tmp_path, monkeypatch):
    # before: the KeyboardInterrupt was swallowed by IDAS (IDA_RES_FAIL) and the run retried step by step
    scen = load_scenario(long_run(tmp_path))
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    sim = VehicleSimulator(veh, scen.inputs, scen.options)

    def never(*args):
        raise AssertionError("an interrupt was retried sample by sample")

    monkeypatch.setattr(integrators, "_step_by_step", never)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    tic = time.perf_counter()
    with pytest.raises(KeyboardInterrupt) as caught:
        sim.simulate(placement, scen.t_end, scen.dt_out)
    timer.join()
    assert time.perf_counter() - tic < 3.0
    assert isinstance(caught.value, Interrupted)
    part = caught.value.partial
    assert isinstance(part, Trajectory) and part.status == "interrupted" and not part.success
    assert len(part.t) >= 2 and part.t[-1] < scen.t_end and "interrupted at t = " in part.message


def test_a_callers_own_sigint_handler_is_counted_only_when_it_raises():
    """A handler of the caller's own is wrapped while a watch is active: the ``KeyboardInterrupt`` it
    raises is counted (once, however many watches are nested), a signal it only takes note of is not,
    and the handler is put back after the block."""
    noted = []

    def note(signum, frame):
        noted.append(signum)

    def stop(signum, frame):
        raise KeyboardInterrupt

    def deliver():
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100):  # Python runs the handler between bytecodes
            time.sleep(0.01)

    old = signal.signal(signal.SIGINT, note)
    try:
        with watch() as w:
            deliver()
        assert noted and not w.fired and signal.getsignal(signal.SIGINT) is note
        signal.signal(signal.SIGINT, stop)
        before = received()
        with watch() as outer:
            with watch() as inner:
                with pytest.raises(KeyboardInterrupt):
                    deliver()
        assert inner.fired and outer.fired and received() == before + 1
        assert signal.getsignal(signal.SIGINT) is stop
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.compile
def test_an_interrupt_by_the_callers_own_handler_ends_simulate_with_the_run_so_far(tmp_path, monkeypatch):
    """IDAS reports the interrupt as a failure whose text alone names it; the count tells it instead."""
    scen = load_scenario(long_run(tmp_path))
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    sim = VehicleSimulator(veh, scen.inputs, scen.options)

    def never(*args):
        raise AssertionError("an interrupt was retried sample by sample")

    def own(signum, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(integrators, "_step_by_step", never)
    old = signal.signal(signal.SIGINT, own)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt) as caught:
            sim.simulate(placement, scen.t_end, scen.dt_out)
    finally:
        timer.join()
        signal.signal(signal.SIGINT, old)
    assert isinstance(caught.value, Interrupted)
    part = caught.value.partial
    assert isinstance(part, Trajectory) and part.status == "interrupted" and len(part.t) >= 2


@pytest.mark.compile
def test_keyboard_interrupt_propagates_from_the_planner(tmp_path):
    # before: IPOPT swallowed it and the plan came back "infeasible ... NonIpopt_Exception_Thrown"
    scen = load_scenario(PROBLEMS / "plan_bumps_tilt.toml")
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    planner = scen.planner(veh)
    ipopt = planner._solver
    timers = []

    class SignalledSolver:  # Ctrl-C 0.3 s into IPOPT's run (its solve takes about 2 s here)
        def __call__(self, **args):
            timers.append(threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)))
            timers[-1].start()
            return ipopt(**args)

        def __getattr__(self, name):
            return getattr(ipopt, name)

    planner._solver = SignalledSolver()
    tic = time.perf_counter()
    with pytest.raises(KeyboardInterrupt) as caught:
        planner.solve(placement)
    timers[0].join()
    assert len(timers) == 1 and time.perf_counter() - tic < 5.0  # the initial guess, then 0.3 s of IPOPT
    assert isinstance(caught.value, Interrupted)
    plan = caught.value.partial  # IPOPT's iterate at the interrupt
    assert isinstance(plan, Plan) and not plan.solver_converged and len(plan.t) == scen.settings.intervals + 1


# ----------------------------------------------------------------------------------------------
# 6. outputs
# ----------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
def test_a_failed_plan_leaves_no_older_trajectory_and_writes_strict_json(tmp_path):
    # before: the older trajectory.npz stayed beside the new plan.npz, and summary.json held NaN
    scen = scenario_copy(tmp_path, "plan_flat_side.toml", ("[planner]", "[planner]\nmax_iter = 1"))
    out = tmp_path / "o"
    with OutputFolder(out, OWNS["plan"]) as older:  # an older run's file, listed in the folder's manifest
        (older / "trajectory.npz").write_bytes(b"an older run")
        older.commit()
    (out / "notes.txt").write_text("the user's own file")
    proc = run_cli("plan", scen, "--out", out)
    assert_one_error_line(proc, 1)
    assert not (out / "trajectory.npz").exists()
    assert (out / "plan.npz").is_file() and (out / "notes.txt").read_text() == "the user's own file"
    summary = no_nan((out / "summary.json").read_text())
    assert summary["success"] is False and summary["goal_error_simulation"] is None


@pytest.mark.slow
@pytest.mark.compile
def test_a_wheel_run_in_a_vehicle_folder_removes_the_vehicle_figures(tmp_path):
    # before: the vehicle's tilts.png stayed beside the wheel's figures
    out = tmp_path / "o"
    vehicle = scenario_copy(tmp_path, "vehicle_case1_flat.toml", ("t_end = 20.0", "t_end = 1.0"))
    wheel = scenario_copy(tmp_path, "wheel_flat.toml", ("t_end = 10.0", "t_end = 1.0"))
    assert cli.main(["simulate", str(vehicle), "--out", str(out)]) == 0
    assert (out / "tilts.png").is_file()
    (out / "run.gif").write_bytes(b"an animation: not a file simulate writes")
    assert cli.main(["simulate", str(wheel), "--out", str(out)]) == 0
    assert not (out / "tilts.png").exists() and (out / "run.gif").is_file()
    assert Trajectory.from_npz(out / "trajectory.npz").n_wheels == 1
    assert list(out.glob("*.png"))


@pytest.mark.compile
def test_a_command_that_fails_while_writing_leaves_the_earlier_files_intact(tmp_path, monkeypatch, capsys):
    # before: the new trajectory.npz replaced the old one, then the figures failed: a mixed folder
    out = tmp_path / "o"
    good = scenario_copy(tmp_path, "vehicle_case1_flat.toml", ("t_end = 20.0", "t_end = 1.0"))
    assert cli.main(["simulate", str(good), "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    other = scenario_copy(tmp_path, "vehicle_case1_flat.toml", ("t_end = 20.0", "t_end = 0.5"), out="other.toml")

    def full_disk(self, out_dir):
        raise OSError(28, "No space left on device", str(out_dir))

    monkeypatch.setattr(Trajectory, "plot", full_disk)
    capsys.readouterr()
    assert cli.main(["simulate", str(other), "--out", str(out)]) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not list(tmp_path.glob(".o.*"))
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("wmr: error: no space left on device (") and "Errno" not in line


@pytest.mark.subprocess
def test_an_unwritable_out_says_what_and_where(tmp_path):
    # before: "[Errno 20] Not a directory: ..."
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = run_cli("simulate", PROBLEMS / "wheel_flat.toml", "--out", blocker / "sub")
    line = assert_one_error_line(proc, 1)
    assert "--out" in line and str(blocker / "sub") in line and "cannot create the output folder" in line
    assert "Errno" not in line and f"{blocker} is a file" in line
    proc = run_cli("simulate", PROBLEMS / "wheel_flat.toml", "--out", blocker)
    assert "exists and is not a folder" in assert_one_error_line(proc, 1)


@pytest.mark.subprocess
def test_the_default_out_is_said_in_the_wrote_line(tmp_path):
    # before: --out silently defaulted to ./out, only --help said so
    wheel = scenario_copy(tmp_path, "wheel_flat.toml", ("t_end = 10.0", "t_end = 0.5"))
    proc = run_cli("simulate", wheel, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    wrote = [ln for ln in proc.stdout.splitlines() if ln.startswith("wrote ")]
    assert len(wrote) == 1 and "out/ (the default --out" in wrote[0]
    assert (tmp_path / "out" / "trajectory.npz").is_file()


def test_output_folder_owns_only_its_kinds(tmp_path):
    out = tmp_path / "o"
    with OutputFolder(out, ("*",)) as older:  # an earlier run's files (in the manifest)
        for name in ("trajectory.npz", "tilts.png", "plan_path.png"):
            (older / name).write_text("old")
        older.commit()
    (out / "notes.txt").write_text("old")
    with OutputFolder(out, ("trajectory.npz", "*.png", "!plan_*.png")) as folder:
        (folder / "trajectory.npz").write_text("new")
        folder.commit()
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "notes.txt", "plan_path.png", "trajectory.npz"]
    assert (out / "trajectory.npz").read_text() == "new"
    with OutputFolder(out, ("trajectory.npz",)) as folder:  # not committed: nothing changes
        (folder / "trajectory.npz").write_text("newer")
    assert (out / "trajectory.npz").read_text() == "new" and not list(tmp_path.glob(".o.*"))
    assert strict({"a": [float("nan"), np.float64(1.5), float("inf")], "b": np.array([1.0, np.nan])}) == \
        {"a": [None, 1.5, None], "b": [1.0, None]}


# ----------------------------------------------------------------------------------------------
# 8. messages
# ----------------------------------------------------------------------------------------------

def test_numpy_values_are_echoed_as_plain_numbers():
    # before: "got np.float64(-2.4)"
    assert describe(np.float64(-2.4)) == "-2.4 (float)"
    assert echo(np.array([1.0, 2.0])) == "[1.0, 2.0]" and echo(np.int64(3)) == "3"
    with pytest.raises(InputError) as exc:
        Torus(np.float64(-2.4), 0.25)
    assert "-2.4" in str(exc.value) and "np." not in str(exc.value)
    with pytest.raises(InputError) as exc:
        finite_number(np.float64("nan"), "`x`")
    assert str(exc.value) == "`x` must be finite, got nan"


@pytest.mark.subprocess
def test_a_directory_is_not_reported_as_missing(tmp_path):
    # before: "scenario file '...' does not exist" for a folder
    line = assert_one_error_line(run_cli("simulate", tmp_path, "--out", tmp_path / "o"), 1)
    assert "is a folder, not a file" in line and str(tmp_path) in line
    (tmp_path / "dem").mkdir()
    scen = scenario_copy(tmp_path, "wheel_bumps.toml", (f'"{PROBLEMS / "bumps.npz"}"', '"dem"'))
    line = assert_one_error_line(run_cli("simulate", scen, "--out", tmp_path / "o"), 1)
    assert "[terrain]" in line and "is a folder, not a file" in line


def test_simulate_none_is_a_type_error_naming_the_argument():
    # before: AttributeError: 'NoneType' object has no attribute 'x0'
    veh = Vehicle(FlatTerrain())
    with pytest.raises(InputTypeError, match="`placement` must be a Placement"):
        VehicleSimulator(veh, [0.5, 0.4, 0.0]).simulate(None)
    with pytest.raises(InputTypeError, match="`q0` must be 5 numbers"):
        WheelSimulator(Torus(0.05, 0.25), FlatTerrain(), [1.0, 0.0, 0.5]).simulate(None)


@pytest.mark.subprocess
def test_the_planner_section_is_named_once(tmp_path):
    scen = scenario_copy(tmp_path, "plan_flat_side.toml", ("intervals = ", "intervals = 1 #"))
    line = assert_one_error_line(run_cli("plan", scen, "--out", tmp_path / "o"), 1)
    assert "[planner] `intervals` must be an integer >= 2, got 1" in line and "[planner] planner" not in line


def test_warnings_are_one_line_each_and_only_the_librarys(monkeypatch, capsys):
    # before: tifffile's and other packages' warnings printed their source lines after the error line
    def load(path, progress=None):
        warnings.warn_explicit("compiled model x.so is damaged\n(its bytes)", jit.CacheWarning, jit.__file__, 1)
        warnings.warn_explicit("a tifffile remark", UserWarning, "/site-packages/tifffile/tifffile.py", 1)
        raise InputError("bad scenario")

    monkeypatch.setattr(cli, "load_scenario", load)
    assert cli.main(["simulate", "x.toml", "--out", "o"]) == 1
    assert capsys.readouterr().err.splitlines() == [
        "wmr: warning: compiled model x.so is damaged (its bytes)", "wmr: error: bad scenario"]


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.needs_compiler
def test_a_damaged_cache_entry_is_one_warning_line_in_the_cli(tmp_path):
    env = dict(os.environ, WMR_JIT_CACHE=str(tmp_path / "cache"), WMR_JIT="1", MPLBACKEND="Agg")
    wheel = scenario_copy(tmp_path, "wheel_bumps.toml", ("t_end = 10.0", "t_end = 0.5"))
    argv = [sys.executable, "-m", "wmr_casadi.apps.cli", "simulate", str(wheel), "--out", str(tmp_path / "o")]
    first = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert first.returncode == 0 and first.stderr == "", first.stderr
    (lib,) = [p for p in (tmp_path / "cache").glob("wmr_dae_*.so")]
    lib.write_bytes(lib.read_bytes()[:1000])  # a truncated library: a bus error if it were loaded
    second = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert second.returncode == 0, second.stderr
    lines = second.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wmr: warning: compiled model") and "damaged" in lines[0]


# ----------------------------------------------------------------------------------------------
# 5. a goal at the start
# ----------------------------------------------------------------------------------------------

@pytest.mark.compile
def test_the_comparison_drive_of_a_plan_shorter_than_dt_out_runs(tmp_path):
    # before: "`dt_out` = 0.01 must not exceed `t_end` = 0.00999999090909091" from the straight drive
    # that `wmr plan` simulates beside a plan that stays at its start
    scen = load_scenario(scenario_copy(tmp_path, "plan_bumps_tilt.toml", ("y = 3.5", "y = -0.5")))
    veh = scen.vehicle()
    placement = veh.place(**scen.initial)
    drive = comparison_drive(veh, placement, scen, 0.00999999090909091)
    assert drive.success and len(drive.t) == 2 and drive.t[-1] == pytest.approx(0.00999999090909091, rel=1e-15)
    assert comparison_drive(veh, placement, scen, 0.0) is None


# ----------------------------------------------------------------------------------------------
# 3, 4, 7: the lead's fixes, wired
# ----------------------------------------------------------------------------------------------

def test_load_scenario_reports_a_dem_fit():
    # before: load_scenario had no progress argument, so the CLI could not show the fit
    buf = __import__("io").StringIO()
    load_scenario(PROBLEMS / "vehicle_case3_bumps.toml", progress=Progress(stream=buf, enabled=True, delay=0,
                                                                           interval=0))
    assert "fitting the" in buf.getvalue() and "DEM spline" in buf.getvalue()


@pytest.mark.compile
@pytest.mark.subprocess
def test_an_unresolved_audit_is_said_in_the_summary_and_the_sweep(tmp_path):
    # before: case 1 at 100x its rates, sampled at 0.01 s, reported a relative slip of 2.2e-2 as slip
    fast = scenario_copy(tmp_path, "vehicle_case1_flat.toml", ("theta1_dot = 0.7", "theta1_dot = 70.0"),
                         ("theta2_dot = 0.1", "theta2_dot = 10.0"), ("t_end = 20.0", "t_end = 0.5"))
    traj = load_scenario(fast).run()
    assert traj.success and not traj.audit().resolved
    assert "audit unresolved" in traj.summary() and "sample at least every" in traj.summary()
    res = run_sweep(fast, {"inputs.phi3_dot": [0.0]}, workers=1)
    (row,) = res.rows
    assert row["success"] and row["audit_resolved"] is False and row["max_slip"] is None


@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.parametrize("sets", [["inputs.theta1_dot={poly=[0.5,0.01]},0.5"], ["vehicle.r1=abc,0.05"]])
def test_a_sweep_of_mixed_values_writes_its_figure(tmp_path, sets):
    # before: "0.5 is not in list" after both runs, and no sweep.png
    out = tmp_path / "o"
    argv = ["sweep", str(PROBLEMS / "vehicle_case3_bumps.toml"), "--workers", "1", "--out", str(out),
            "--set", "simulation.t_end=0.5"]
    for s in sets:
        argv += ["--set", s]
    code = cli.main(argv)
    assert code == (1 if "abc" in sets[0] else 0)  # a radius 'abc' fails its run, not the sweep
    assert (out / "sweep.png").is_file() and len((out / "sweep.csv").read_text().splitlines()) == 3
