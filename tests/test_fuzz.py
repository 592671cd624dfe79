"""Generated bad input (issue 14): scenario files, DEM files and command lines, each run through ``wmr``.

Every case must meet five properties (:func:`check_properties`):

1. it ends within a time limit (:data:`LIMIT`);
2. the exit status is 0, 1 or 130;
3. on failure, stderr holds exactly one line starting ``wmr: error:`` (the last; only ``wmr: warning:``
   lines before it) and there is no traceback;
4. the earlier files in ``--out`` are intact, or replaced by a complete set (nothing half-written,
   no temporary folder left, the user's own files untouched);
5. no NaN in any JSON file written.

Scenario files come from a grammar: a valid base document of each kind, then one to three
mutations (a key set to a valid or an invalid value, a key or a section removed, an unknown one
added).  DEM files are grids with NaN, non-monotone or repeated axes, tiny or huge grids, wrong
shapes, in ``.npz``, ``.csv`` and ``.asc``.  Command lines are drawn from the commands, their
options and good and bad values (an empty ``--out``, ``/dev/null``, a dangling link, a URL), and
nothing may appear beside ``--out``.

The surfaces of issue 24 have generators of their own:

* ``[[obstacles]]`` tables (discs and polygons with booleans, NaN, huge or far coordinates, stars,
  squares traced twice) and the keep-out settings of ``[limits]``, planned by ``wmr plan``;
* GeoTIFF headers (truncated files, a declared 100000 x 100000 grid in a megabyte, 1 x 1, all
  NODATA, a polar cap, the antimeridian with crops across it, no CRS, rotated) read by ``terrain
  info``, ``terrain show`` and ``simulate``; a single output file must be as it was or a whole new
  one, with no temporary file beside it (:func:`check_single_file`);
* ``wmr terrain generate`` options (stones, their sizes, spacings, outputs), with one more property:
  stones never vanish (on flat ground the highest point is at least an eighth of the lowest stone);
* ``Planner.replan`` arguments (states off the closure or of the wrong kind, times, plans, goals) in
  Python, with the properties of a library call (:func:`check_api_call`): it returns or raises one of
  the library's errors, in one line without numpy reprs, and a call that raises changes nothing;
* Ctrl-C at a random moment of a sweep that compiles, an animation, a simulation and a terrain
  generation (in a subprocess): exit status 0, 1 or 130 and no process left working in the model
  cache, no temporary folder in it or beside an output (:func:`check_interrupt`, which counts them).

Each new property is checked against deliberately broken variants (``test_the_*_catch_*``).

Budget: a small, derandomized one by default (``make test``, under a minute); ``make fuzz`` sets
``WMR_FUZZ_EXAMPLES`` (examples per generator) for a large random one.  The CLI runs in-process
(``wmr_casadi.apps.cli.main``, stdout and stderr captured) unless ``WMR_FUZZ_SUBPROCESS=1``, which
also sees what C code writes to the file descriptors.  Failures it found are regular tests in
``tests/test_faults.py`` and at the end of this file.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import dump_toml
from wmr_casadi.apps import cli
from wmr_casadi.errors import InputError, WmrError
from wmr_casadi.results.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
#: Examples per generator; 0: the small budget of ``make test``.
FUZZ = int(os.environ.get("WMR_FUZZ_EXAMPLES", "0") or 0)
SUBPROCESS = os.environ.get("WMR_FUZZ_SUBPROCESS", "") == "1"
#: Seconds a case may take (its model build included).
LIMIT = float(os.environ.get("WMR_FUZZ_LIMIT", "40"))
SMALL = {"scenario": 14, "dem": 10, "argv": 16, "obstacles": 6, "raster": 10, "generate": 10, "replan": 12,
         "interrupt": 3}


def budget(kind: str):
    return settings(max_examples=FUZZ or SMALL[kind], deadline=None, derandomize=not FUZZ, database=None,
                    suppress_health_check=list(HealthCheck))


# ----------------------------------------------------------------------------------------------
# running a case and its properties
# ----------------------------------------------------------------------------------------------

@dataclass
class Outcome:
    code: int | None        # None: the time limit stopped it
    stdout: str
    stderr: str
    elapsed: float


class CaseTimeout(BaseException):
    """The case ran past :data:`LIMIT` (a BaseException: the CLI's own handlers must not catch it)."""


def _alarm(signum, frame):
    raise CaseTimeout


def run_wmr(argv: list, cwd: Path) -> Outcome:
    """``wmr ARGV`` in ``cwd``: in-process with captured streams, or in a subprocess."""
    argv = [str(a) for a in argv]
    tic = time.perf_counter()
    if SUBPROCESS:
        try:
            p = subprocess.run([sys.executable, "-m", "wmr_casadi.apps.cli", *argv], cwd=cwd, capture_output=True,
                               text=True, timeout=LIMIT, env=dict(os.environ, MPLBACKEND="Agg"))
        except subprocess.TimeoutExpired as exc:
            return Outcome(None, str(exc.stdout or ""), str(exc.stderr or ""), time.perf_counter() - tic)
        return Outcome(p.returncode, p.stdout, p.stderr, time.perf_counter() - tic)
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, LIMIT)
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(argv)
            except SystemExit as exc:  # --help
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
            except CaseTimeout:
                code = None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        os.chdir(here)
    return Outcome(code, out.getvalue(), err.getvalue(), time.perf_counter() - tic)


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} if folder.is_dir() else {}


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


#: Files a command must have written when it replaced the files of its --out folder.
COMPLETE = {"simulate": ("trajectory.npz",), "plan": ("plan.npz", "summary.json"), "sweep": ("sweep.csv",),
            "compare": ("compare.json",)}
#: A file of the user's in every --out folder: no command may touch it.
USER_FILE = "notes.txt"


def check_properties(res: Outcome, out: Path | None = None, before: dict | None = None,
                     command: str | None = None) -> None:
    """Assert the five properties of one case (see the module docstring)."""
    assert res.code is not None and res.elapsed < LIMIT, f"did not end within {LIMIT:g} s ({res.elapsed:.1f} s)"
    assert res.code in (0, 1, 130), f"exit status {res.code}: {res.stderr!r}"
    assert "Traceback" not in res.stderr + res.stdout, res.stderr
    lines = res.stderr.splitlines()
    if res.code != 0:
        errors = [ln for ln in lines if ln.startswith("wmr: error:")]
        assert len(errors) == 1 and lines[-1] == errors[0], f"not one error line last: {res.stderr!r}"
    rest = lines[:-1] if res.code != 0 else lines
    assert all(ln.startswith("wmr: warning:") for ln in rest), f"stray lines on stderr: {res.stderr!r}"
    if out is None:
        return
    assert not list(out.parent.glob(f".{out.name}.*")), "a temporary output folder was left behind"
    now = snapshot(out)
    if before is not None and now != before:
        assert now.get(USER_FILE) == before.get(USER_FILE), "the user's own file was changed"
        for name in COMPLETE.get(command, ()):
            assert name in now and now[name] != before.get(name), f"{name} not replaced with the rest"
        if "trajectory.npz" in now and now["trajectory.npz"] != before.get("trajectory.npz"):
            Trajectory.from_npz(out / "trajectory.npz")  # complete: it reads back
    for name, data in now.items():
        if name.endswith(".json"):
            strict_json(data.decode())


def prepared_out(tmp: Path) -> tuple[Path, dict]:
    """An --out folder holding an older run's files and a file of the user's."""
    out = tmp / "out"
    out.mkdir()
    (out / "trajectory.npz").write_bytes(b"an older run")
    (out / "summary.json").write_text('{"older": 1}')
    (out / USER_FILE).write_text("the user's own notes")
    return out, snapshot(out)


# ----------------------------------------------------------------------------------------------
# scenario files from a grammar
# ----------------------------------------------------------------------------------------------

SIM = {"t_end": 0.1, "dt_out": 0.01, "jit": False}  # short runs, and no compiler for new geometries
BASES = {
    "wheel": {"wheel": {"r1": 0.05, "r2": 0.25}, "terrain": {"kind": "flat"}, "motion": {"omega": [1.0, 0.0, 0.5]},
              "initial": {"u": math.pi / 2, "v": 3 * math.pi / 2, "ug": 0.0, "vg": 0.0, "psi": -math.pi},
              "simulation": dict(SIM)},
    "vehicle": {"vehicle": {"kind": "3dof", "la": 1.0, "ls": 1.5, "r1": 0.05, "r2": 0.25},
                "terrain": {"kind": "flat"}, "inputs": {"theta1_dot": 0.7, "theta2_dot": 0.1, "phi3_dot": 0.0},
                "initial": {"x": 0.0, "y": 0.5, "heading": math.pi / 2, "phi3": "coordinated"},
                "simulation": dict(SIM)},
    "plan": {"vehicle": {"kind": "3dof", "la": 1.0, "ls": 1.5, "r1": 0.05, "r2": 0.25}, "terrain": {"kind": "flat"},
             "initial": {"x": 0.0, "y": 0.0, "heading": math.pi / 2, "phi3": 0.0},
             "goal": {"x": 0.3, "y": 0.5, "tolerance": 0.05}, "limits": {"tilt": 0.1, "steering": 0.7},
             "planner": {"intervals": 4, "degree": 2, "max_iter": 30}, "simulation": {"dt_out": 0.05}},
}
#: Keys the grammar may set, by section, with values that are valid there (the rest come from BAD).
KEYS = {
    "wheel": {"r1": [0.03, 0.05], "r2": [0.2, 0.3]},
    "vehicle": {"kind": ["3dof", "6dof"], "la": [0.8, 1.0], "ls": [1.5], "r1": [0.05], "r2": [0.25, 0.3]},
    "terrain": {"kind": ["flat", "incline", "ramp", "expression", "dem"], "height": [0.0, 0.5],
                "slope_deg": [5.0, 10.0], "z": ["0.1*sin(x)", "x*y"], "file": ["bumps.npz"], "degree": [3, 5],
                "resample": [0.1], "crop_x": [[-1.0, 1.0]], "blend": [0.2]},
    "motion": {"omega": [[1.0, 0.0, 0.5], [{"poly": [0.5, 0.1]}, 0.0, 0.2]]},
    "inputs": {"theta1_dot": [0.5, {"poly": [0.5, 0.01]}], "theta2_dot": [0.4], "phi3_dot": [0.0, 0.1]},
    "initial": {"u": [1.5707963267948966], "v": [4.71238898038469], "ug": [0.0, 0.5], "vg": [0.0], "psi": [0.0],
                "x": [0.0, 0.2], "y": [0.5], "heading": [1.57], "phi3": [0.0, "coordinated"]},
    "simulation": {"t_end": [0.05, 0.1, 0.2], "dt_out": [0.01, 0.02], "rtol": [1e-8], "atol": [1e-10],
                   "method": ["auto", "idas", "cvodes"], "form": ["dae", "ode"], "max_num_steps": [3, 20000],
                   "jit": [False]},
    "goal": {"x": [0.3], "y": [0.5, 0.0], "tolerance": [0.05], "heading": [1.57]},
    "limits": {"tilt": [0.1], "steering": [0.7], "wheel_rate": [2.0]},
    "planner": {"intervals": [3, 4], "degree": [2, 3], "objective": ["time", "effort"], "t_max": [5.0],
                "max_iter": [5, 30]},
}
BAD = st.one_of(
    st.sampled_from([0, -1, -0.05, 1e300, -1e300, 1e-300, float("nan"), float("inf"), float("-inf"), 2 ** 70,
                     True, "", "abc", "0.05", [], [1.0], [1.0, 2.0, 3.0, 4.0], {}, {"poly": []},
                     {"t": [0.0, 1.0], "value": [1.0]}, {"t": [1.0, 0.0], "value": [1.0, 2.0]}, ["a", "b"],
                     [float("nan"), 0.0]]),
    st.floats(-10, 10, allow_nan=False),
    st.integers(-5, 10 ** 6),
    st.text("abcxyz_ -.0123456789", max_size=8),
)


@st.composite
def scenario_documents(draw):
    kinds = ["wheel", "vehicle"] + (["plan"] if FUZZ else [])  # planner builds take seconds: large budget only
    kind = draw(st.sampled_from(kinds))
    doc = json.loads(json.dumps(BASES[kind]))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["set", "set", "set", "bad", "bad", "del_key", "del_section", "unknown"]))
        section = draw(st.sampled_from(sorted(set(doc) | {"simulation", "terrain"})))
        keys = KEYS.get(section, {})
        if op in ("set", "bad") and keys:
            key = draw(st.sampled_from(sorted(keys)))
            value = draw(st.sampled_from(keys[key])) if op == "set" else draw(BAD)
            doc.setdefault(section, {})[key] = value
        elif op == "del_key" and doc.get(section):
            doc[section].pop(draw(st.sampled_from(sorted(doc[section]))))
        elif op == "del_section":
            doc.pop(section, None)
        else:
            target = draw(st.sampled_from([section, "unknown_section"]))
            doc.setdefault(target, {})["unknown_key"] = draw(BAD)
    return kind, doc


def toml_text(doc: dict) -> str:
    # floats that TOML cannot hold exactly as Python writes them (nan, inf) are valid TOML words
    return dump_toml({s: t for s, t in doc.items() if isinstance(t, dict)})


@pytest.mark.slow
@budget("scenario")
@given(case=scenario_documents())
def test_generated_scenario_files(case):
    kind, doc = case
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "bumps.npz").symlink_to(PROBLEMS / "bumps.npz")
        scen = tmp / "scenario.toml"
        scen.write_text(toml_text(doc))
        out, before = prepared_out(tmp)
        command = "plan" if kind == "plan" else "simulate"
        res = run_wmr([command, scen, "--out", out, "--quiet"], tmp)
        check_properties(res, out, before, command)


# ----------------------------------------------------------------------------------------------
# DEM files
# ----------------------------------------------------------------------------------------------

@st.composite
def dem_grids(draw):
    nx, ny = draw(st.sampled_from([(1, 1), (2, 3), (3, 3), (4, 4), (6, 5), (12, 10)]))
    x, y = np.linspace(-1.5, 1.5, nx), np.linspace(-1.5, 1.5, ny)
    z = 0.02 * np.sin(2 * x)[:, None] * np.cos(2 * y)[None, :]
    fault = draw(st.sampled_from(["none", "nan", "inf", "x_reversed", "x_repeated", "y_shuffled", "z_transposed",
                                  "z_flat_list", "huge_values", "tiny_spacing", "huge_grid"]))
    if fault == "nan":
        z[draw(st.integers(0, nx - 1)), draw(st.integers(0, ny - 1))] = np.nan
    elif fault == "inf":
        z[0, 0] = np.inf
    elif fault == "x_reversed":
        x = x[::-1].copy()
    elif fault == "x_repeated" and nx > 1:
        x[1] = x[0]
    elif fault == "y_shuffled" and ny > 2:
        y = y[[1, 0, *range(2, ny)]]
    elif fault == "z_transposed":
        z = z.T.copy()
    elif fault == "z_flat_list":
        z = z.ravel()
    elif fault == "huge_values":
        z = z * 1e300
    elif fault == "tiny_spacing":
        x = x * 1e-12
    fmt = draw(st.sampled_from(["npz", "csv", "asc"]))
    options = draw(st.sampled_from([{}, {"degree": 5}, {"resample": 0.0005}, {"resample": 0.2},
                                    {"crop_x": [0.5, 0.6]}, {"crop_x": [-1.0, 1.0]}, {"xy_scale": 1e-9}]))
    return fault, fmt, x, y, z, options


def write_dem(path: Path, fmt: str, fault: str, x, y, z) -> Path:
    path = path.with_suffix("." + fmt)
    if fault == "huge_grid":  # a header that promises far more than the file holds, or a vast npz grid
        if fmt == "asc":
            path.write_text("ncols 100000\nnrows 100000\nxllcorner -1\nyllcorner -1\ncellsize 0.001\n1 2 3\n")
        elif fmt == "csv":
            path.write_text("x,y,z\n0,0,0\n1e9,1e9,0\n")
        else:
            # beyond the memory limit the DEM case sets: refused at once, with the estimate
            np.savez(path, x=np.linspace(-1.5, 1.5, 1500), y=np.linspace(-1.5, 1.5, 1500),
                     z=np.zeros((1500, 1500), dtype=np.float32))
        return path
    if fmt == "npz":
        np.savez(path, x=x, y=y, z=z)
    elif fmt == "csv":
        zz = np.atleast_2d(z)
        rows = ["x,y,z"] + [f"{x[i]!r},{y[j]!r},{zz[i, j]!r}" for i in range(min(len(x), zz.shape[0]))
                            for j in range(min(len(y), zz.shape[1]))]
        path.write_text("\n".join(rows) + "\n")
    else:
        zz = np.atleast_2d(z)
        step = float(x[1] - x[0]) if len(x) > 1 else 1.0
        head = (f"ncols {zz.shape[0]}\nnrows {zz.shape[1]}\nxllcorner {x[0]!r}\nyllcorner {y[0]!r}\n"
                f"cellsize {step!r}\nNODATA_value -9999\n")
        body = "\n".join(" ".join(repr(v) for v in zz[:, j]) for j in range(zz.shape[1] - 1, -1, -1))
        path.write_text(head + body.replace("nan", "-9999") + "\n")
    return path


@budget("dem")
@given(case=dem_grids())
def test_generated_dem_files(case):
    fault, fmt, x, y, z, options = case
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dem = write_dem(tmp / "terrain", fmt, fault, x, y, z)
        doc = json.loads(json.dumps(BASES["wheel"]))
        doc["terrain"] = {"kind": "dem", "file": dem.name, **options}
        doc["simulation"]["t_end"] = 0.05
        scen = tmp / "scenario.toml"
        scen.write_text(toml_text(doc))
        out, before = prepared_out(tmp)
        with memory_limit("300M"):  # a large fit is refused (the guard), not run for a minute on the test
            res = run_wmr(["simulate", scen, "--out", out, "--quiet"], tmp)
        check_properties(res, out, before, "simulate")


@contextlib.contextmanager
def memory_limit(size: str):
    old = os.environ.get("WMR_MEMORY_LIMIT")
    os.environ["WMR_MEMORY_LIMIT"] = size
    try:
        yield
    finally:
        if old is None:
            del os.environ["WMR_MEMORY_LIMIT"]
        else:
            os.environ["WMR_MEMORY_LIMIT"] = old


# ----------------------------------------------------------------------------------------------
# command lines
# ----------------------------------------------------------------------------------------------

FILES = ["{wheel}", "{missing}", "{folder}", "{text}", "{npz}", PROBLEMS / "plan_flat_side.toml", "",
         "https://example.com/a.toml"]
OPTIONS = {
    "simulate": [["--out", "{out}"], ["--quiet"], ["--out"], ["--bogus"], ["--out", "{text}"], ["--out", ""],
                 ["--out", " "], ["--out", "{dangling}"], ["--out", "/dev/null"], ["--no-figures"]],
    "plan": [["--out", "{out}"], ["--quiet"]],
    "compare": [["--out", "{out}"]],
    "sweep": [["--out", "{out}"], ["--workers", "1"], ["--workers", "0"], ["--workers", "x"],
              ["--set", "simulation.t_end=0.05,0.1"], ["--set", "nokey=1"], ["--set", "wheel.r1="],
              ["--set", "wheel.r1=[1,"], ["--set", "wheel.r1=abc,0.05"], ["--terrain", "{missing}"]],
    "animate": [["--out", "{out}/a.gif"], ["--frames", "1"], ["--frames", "3"], ["--fps", "-1"],
                ["--out", "{out}/a.xyz"], ["--speed", "0"], ["--out", ""], ["--out", "/dev/null"], ["--out", "{out}/a"],
                ["--out", "{dangling}"]],
    "terrain": [["generate"], ["--extent", "0", "1", "0", "1"], ["--extent", "1", "0", "0", "1"], ["--spacing", "0.1"],
                ["--spacing", "0"], ["--spacing", "nan"], ["--roughness", "0.01"], ["--roughness", "-1"],
                ["--correlation", "0.3"], ["--seed", "3"], ["--out", "{out}/t.npz"], ["--out", "{out}/t.xyz"],
                ["info"], ["bogus"], ["--rocks", "5"], ["--rocks", "1000000000000"], ["--rock-width", "1e-6", "1e-6"],
                ["--out", ""], ["--out", "/dev/null"], ["show", "{npz}", "--out", "{out}/m.png"]],
}


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from(sorted(OPTIONS) + ["bogus", "--debug", "--help", ""]))
    argv = [command] if command else []
    if command in ("simulate", "plan", "compare", "sweep", "animate") and draw(st.booleans()):
        argv.append(draw(st.sampled_from(FILES)))
    for _ in range(draw(st.integers(0, 4))):
        argv += draw(st.sampled_from(OPTIONS.get(command, [["--out", "{out}"]])))
    if command == "terrain" and draw(st.booleans()):  # a complete generate line now and then
        argv = ["terrain", "generate", "--extent", "0", "1", "0", "1", "--spacing", "0.1", "--roughness", "0.01",
                "--correlation", "0.3", "--out", draw(st.sampled_from(["{out}/t.npz", "{out}/t.asc", "{text}"]))]
    return argv


@budget("argv")
@given(argv=command_lines())
def test_generated_command_lines(argv):
    if "--debug" in argv:  # --debug shows tracebacks on purpose
        argv = [a for a in argv if a != "--debug"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wheel = tmp / "wheel.toml"
        wheel.write_text(toml_text({**BASES["wheel"], "simulation": {**SIM, "t_end": 0.05}}))
        (tmp / "folder").mkdir()
        (tmp / "text.txt").write_text("not a scenario")
        (tmp / "run.npz").write_bytes(b"not an npz")
        out, before = prepared_out(tmp)
        (tmp / "dangling").symlink_to(tmp / "nowhere")
        names = {"wheel": wheel, "missing": tmp / "missing.toml", "folder": tmp / "folder", "text": tmp / "text.txt",
                 "npz": tmp / "run.npz", "out": out, "dangling": tmp / "dangling"}
        argv = [str(a).format(**names) for a in argv]
        with memory_limit("300M"):  # a million million stones are refused by the guard, at once
            res = run_wmr(argv, tmp)
        command = argv[0] if argv and argv[0] in COMPLETE else None
        check_properties(res, out, before, command)
        assert sorted(p.name for p in tmp.iterdir()) == sorted(["dangling", "folder", "out", "run.npz", "text.txt",
                                                                "wheel.toml"]), "a file or folder beside --out"


# ----------------------------------------------------------------------------------------------
# the properties catch a broken reader
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("breakage", ["bare_exception", "two_lines", "traceback_print", "nan_json", "half_written",
                                      "exit_2"])
def test_the_properties_catch_a_broken_reader(tmp_path, monkeypatch, breakage):
    out, before = prepared_out(tmp_path)

    def broken(path, progress=None):
        if breakage == "bare_exception":
            raise RuntimeError("boom")
        if breakage == "two_lines":
            print("some library: a remark", file=sys.stderr)
            raise InputError("bad")
        if breakage == "traceback_print":
            print("Traceback (most recent call last):", file=sys.stdout)
            raise InputError("bad")
        if breakage == "nan_json":
            (out / "summary.json").write_text('{"x": NaN}')
            raise InputError("bad")
        if breakage == "half_written":
            (out / "trajectory.npz").write_bytes(b"half")
            raise InputError("bad")
        raise SystemExit(2)

    if SUBPROCESS:
        pytest.skip("the broken reader is patched in-process")
    monkeypatch.setattr(cli, "load_scenario", broken)
    res = run_wmr(["simulate", tmp_path / "x.toml", "--out", out], tmp_path)
    with pytest.raises((AssertionError, ValueError)):
        check_properties(res, out, before, "simulate")


def test_the_properties_accept_a_sound_failure(tmp_path):
    # the other side: the same checks pass a case that fails as it should
    out, before = prepared_out(tmp_path)
    res = run_wmr(["simulate", tmp_path / "missing.toml", "--out", out], tmp_path)
    check_properties(res, out, before, "simulate")
    assert res.code == 1 and "does not exist" in res.stderr


def test_the_time_limit_stops_a_hanging_case(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "LIMIT", 0.3)

    def hang(path, progress=None):
        time.sleep(5)

    monkeypatch.setattr(cli, "load_scenario", hang)
    if SUBPROCESS:
        pytest.skip("the hanging reader is patched in-process")
    res = run_wmr(["simulate", tmp_path / "x.toml"], tmp_path)
    assert res.code is None and res.elapsed < 2
    with pytest.raises(AssertionError, match="did not end within"):
        check_properties(res)


# ----------------------------------------------------------------------------------------------
# round 3 (issue 24): obstacles and keep-outs, raster headers, generator options, re-plans, interrupts
# ----------------------------------------------------------------------------------------------

#: A planning base on a bounded analytic terrain (a Gaussian mound aside the path), so that keep-outs apply.
OBSTACLE_BASE = {**json.loads(json.dumps(BASES["plan"])),
                 "terrain": {"kind": "expression", "z": "0.3*exp(-((x - 2)**2 + (y - 3)**2)/0.3)",
                             "domain": [[-3.0, 3.0], [-1.5, 4.0]]}}
OBSTACLE_BASE["planner"]["max_iter"] = 60  # the base plan converges (31 iterations): a case may reach the files
STAR = [[math.cos(math.pi / 2 + 4 * math.pi * k / 5) + 2.0, math.sin(math.pi / 2 + 4 * math.pi * k / 5) + 2.0]
        for k in range(5)]
COORDINATE = st.one_of(st.floats(-3, 3, allow_nan=False),
                       st.sampled_from([True, False, float("nan"), float("inf"), 1e308, -7e5, 5e6, "1", [1.0]]))
POINT = st.one_of(st.lists(COORDINATE, min_size=2, max_size=2), st.sampled_from([[], [0.0], [1.0, 2.0, 3.0], "a", 1.0]))
OBSTACLE = st.one_of(
    st.fixed_dictionaries({"center": POINT, "radius": st.one_of(st.floats(0.01, 0.5), BAD)}),
    st.fixed_dictionaries({"vertices": st.one_of(st.lists(POINT, max_size=6),
                                                 st.sampled_from([STAR, [[2, 2], [3, 2], [3, 3], [2, 3]] * 2,
                                                                  [[2, 2], [3, 2], [2.5, 3]], [[2, 2], [3, 3], [3, 2], [2, 3]],
                                                                  [[2, 2], [2, 2], [3, 3]], "square"]))}),
    st.sampled_from([{"center": [2.0, 2.0], "radius": 0.3, "vertices": [[0, 0], [1, 0], [0, 1]]},
                     {"center": [2.0, 2.0], "radius": 0.3, "colour": "red"}, {}, {"center": [0.3, 0.5], "radius": 0.2}]))
KEEPOUT_KEYS = {"avoid_slope_above": [0.3, 0.6, 0, -1, True, float("nan"), "steep"],
                "avoid_curvature_above": [3.33, 0, "x"],
                "keepout_spacing": [0.1, 0.25, 2.0, 5.0, 100.0, 0, -0.1, float("inf")],
                "keepout_overreach": [0.3, 1e-9, -1, "far"], "keepout_max_polygons": [1, 64, 0, 2.5, True],
                "obstacle_margin": [0.0, 0.1, -1, 1e9]}


@st.composite
def obstacle_documents(draw):
    doc = json.loads(json.dumps(OBSTACLE_BASE))
    doc["obstacles"] = draw(st.lists(OBSTACLE, max_size=3))
    for key in draw(st.lists(st.sampled_from(sorted(KEEPOUT_KEYS)), max_size=3, unique=True)):
        doc["limits"][key] = draw(st.sampled_from(KEEPOUT_KEYS[key]))
    return doc


def plan_text(doc: dict) -> str:
    return dump_toml({s: t for s, t in doc.items() if isinstance(t, dict) or s == "obstacles"})


@budget("obstacles")
@given(doc=obstacle_documents())
def test_generated_obstacles_and_keepouts(doc):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scen = tmp / "plan.toml"
        scen.write_text(plan_text(doc))
        out, before = prepared_out(tmp)
        check_properties(run_wmr(["plan", scen, "--out", out, "--quiet"], tmp), out, before, "plan")


def check_single_file(res: Outcome, path: Path, before: bytes | None, complete) -> None:
    """The CLI properties of a command that writes one file ``path``: it is as it was (``before``, None for
    none), or a complete new one (``complete(path)`` reads it), and no temporary file is left beside it."""
    check_properties(res)
    left = [p.name for p in path.parent.glob(f".{path.stem}.*")]
    assert not left, f"temporary files left beside {path.name}: {left}"
    now = path.read_bytes() if path.is_file() else None
    if now != before:
        assert res.code == 0, f"{path.name} changed by a command that failed"
        complete(path)


def whole_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND", f"{path.name} is not a whole PNG"


RASTER_FAULTS = ["none", "truncated_half", "truncated_header", "huge_declared", "one_by_one", "all_nodata", "polar",
                 "antimeridian", "no_crs", "rotated", "holes", "garbage", "empty_file"]


@st.composite
def raster_cases(draw):
    fault = draw(st.sampled_from(RASTER_FAULTS))
    command = draw(st.sampled_from(["info", "show", "simulate"]))
    crop = draw(st.sampled_from([None, "inside", "across_180", "outside"]))
    return fault, command, crop


def write_raster(path: Path, fault: str) -> tuple:
    """A GeoTIFF with ``fault``; returns the centre (x, y) of its grid in its CRS (UTM for a geographic one)."""
    import rasterio
    from rasterio.transform import Affine, from_origin
    from rasterio.warp import transform as warp
    crs, nodata, shape = "EPSG:32632", None, (10, 12)
    transform = from_origin(500000.0, 5000010.0, 1.0, 1.0)
    z = 0.02 * np.sin(np.arange(shape[0] * shape[1]).reshape(shape) / 7.0)
    if fault == "huge_declared":  # a header of 100000 x 100000 cells in a file of a megabyte
        with rasterio.open(path, "w", driver="GTiff", width=100000, height=100000, count=1, dtype="float32", crs=crs,
                           transform=transform, tiled=True, compress="deflate", sparse_ok=True) as ds:
            ds.write(np.ones((256, 256), "float32"), 1, window=rasterio.windows.Window(0, 0, 256, 256))
        return 500005.0, 5000005.0
    if fault == "one_by_one":
        z = z[:1, :1]
    elif fault == "all_nodata":
        z, nodata = np.full(shape, -9999.0), -9999.0
    elif fault == "holes":
        z[3, 4], nodata = -9999.0, -9999.0
    elif fault in ("polar", "antimeridian"):
        crs, z = "EPSG:4326", 0.02 * np.sin(np.arange(90 * 120).reshape(90, 120) / 7.0)
        transform = from_origin(-180.0, 90.0, 3.0, 1.0 / 90) if fault == "polar" else \
            from_origin(179.5, -39.0, 1.0 / 120, 1.0 / 90)
    elif fault == "no_crs":
        crs = None
    elif fault == "rotated":
        transform = Affine(1.0, 0.2, 500000.0, 0.1, -1.0, 5000010.0)
    if fault in ("garbage", "empty_file"):
        path.write_bytes(b"" if fault == "empty_file" else b"II*\x00 not a tiff" * 5)
        return 500005.0, 5000005.0
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype="float64", crs=crs,
                       transform=transform, nodata=nodata) as ds:
        ds.write(z, 1)
    if fault.startswith("truncated"):
        data = path.read_bytes()
        path.write_bytes(data[:len(data) // 2] if fault == "truncated_half" else data[:300])
    if fault == "antimeridian":
        (x,), (y,) = warp("EPSG:4326", "EPSG:32760", [180.0], [-39.5])
        return x, y
    return 500006.0, 5000005.0


@budget("raster")
@given(case=raster_cases())
def test_generated_raster_headers(case):
    pytest.importorskip("rasterio")
    fault, command, crop = case
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dem = tmp / "dem.tif"
        cx, cy = write_raster(dem, fault)
        window = {None: None, "inside": [[cx - 3.0, cx + 3.0], [cy - 3.0, cy + 3.0]],
                  "across_180": [[cx - 4000.0, cx + 4000.0], [cy - 3000.0, cy + 3000.0]],
                  "outside": [[cx + 1e6, cx + 1e6 + 5.0], [cy, cy + 5.0]]}[crop]
        with memory_limit("300M"):
            if command == "simulate":
                doc = json.loads(json.dumps(BASES["wheel"]))
                doc["terrain"] = {"kind": "dem", "file": dem.name, **({"crop_x": window[0], "crop_y": window[1]}
                                                                      if window else {})}
                doc["initial"].update(ug=cx, vg=cy)
                doc["simulation"]["t_end"] = 0.05
                (tmp / "s.toml").write_text(toml_text(doc))
                out, before = prepared_out(tmp)
                check_properties(run_wmr(["simulate", tmp / "s.toml", "--out", out, "--quiet"], tmp), out, before,
                                 "simulate")
            elif command == "show":
                png = tmp / "map.png"
                png.write_bytes(b"an older map")
                res = run_wmr(["terrain", "show", dem, "--out", png], tmp)
                check_single_file(res, png, b"an older map", whole_png)
            else:
                check_properties(run_wmr(["terrain", "info", dem], tmp))


GENERATE_OPTIONS = {
    "--extent": [["0", "2", "0", "2"], ["0", "1", "0", "1"], ["2", "0", "0", "1"], ["0", "nan", "0", "1"]],
    "--spacing": [["0.05"], ["0.02"], ["0"], ["-1"], ["inf"]],
    "--roughness": [["0"], ["0.01"], ["-0.1"]],
    "--correlation": [["0.3"], ["0"], ["1e-9"]],
    "--seed": [["0"], ["7"], ["-1"], ["1.5"]],
    "--rocks": [["0"], ["5"], ["40"], ["-3"], ["1000000000000"], ["x"]],
    "--rock-height": [["0.03", "0.09"], ["0.09", "0.03"], ["0", "0.1"], ["nan", "1"]],
    "--rock-width": [["0.1", "0.2"], ["1e-6", "1e-6"], ["0.2", "0.1"], ["0.05", "0.05"], ["-1", "1"]],
    "--out": [["{t}.npz"], ["{t}.asc"], ["{t}.csv"], ["{t}.xyz"], [""], ["{t}"], ["/dev/null"], ["{folder}"]],
}
REQUIRED = ("--extent", "--spacing", "--roughness", "--correlation", "--out")


@st.composite
def generate_lines(draw):
    keys = [k for k in GENERATE_OPTIONS if k in REQUIRED and draw(st.integers(0, 9)) < 9]  # now and then one left out
    keys += draw(st.lists(st.sampled_from([k for k in GENERATE_OPTIONS if k not in REQUIRED]), max_size=4, unique=True))
    return [a for k in keys for a in [k, *draw(st.sampled_from(GENERATE_OPTIONS[k]))]]


def check_stones(argv: list, path: Path) -> None:
    """A terrain file written by ``argv`` reads back, and its stones did not vanish: on flat ground (roughness 0)
    with stones, a grid point is lifted by at least an eighth of the lowest stone's height."""
    from wmr_casadi.grids.files import read_grid
    _, _, z = read_grid(path)
    opts = {argv[k]: argv[k + 1:k + 3] for k in range(len(argv)) if argv[k].startswith("--")}
    rocks = int(opts.get("--rocks", ["0"])[0])
    if float(opts["--roughness"][0]) == 0 and rocks > 0:
        lowest = float(opts.get("--rock-height", ["0.03"])[0])
        assert z.max() >= lowest / 8 * (1 - 1e-9), f"{rocks} stones, but the highest point is {z.max():.3g} m"


@budget("generate")
@given(argv=generate_lines())
def test_generated_terrain_generator_options(argv):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "folder").mkdir()
        argv = [a.format(t=tmp / "t", folder=tmp / "folder") for a in argv]
        target = next((Path(argv[k + 1]) for k in range(len(argv) - 1) if argv[k] == "--out"), None)
        files = target is not None and target.suffix in (".npz", ".asc", ".csv")
        if files:
            np.savez(tmp / "older.npz", x=[0.0, 1.0], y=[0.0, 1.0], z=np.zeros((2, 2)))
            target.write_bytes((tmp / "older.npz").read_bytes())
        before = target.read_bytes() if files else None
        with memory_limit("300M"):
            res = run_wmr(["terrain", "generate", *argv], tmp)
        if files:
            check_single_file(res, target, before, lambda p: check_stones(argv, p))
        else:
            check_properties(res)
        assert not [p for p in tmp.iterdir() if p.name.startswith(".")], "a temporary file left in the folder"


# re-plans: the Python API, with its own properties ------------------------------------------------

#: How numpy prints its scalars and arrays (``np.float64(1.5)``, ``array([1.])``), never in a message.
NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|bool|complex|str)\w*\(|\barray\(")


def check_api_call(call, planner) -> object:
    """Run ``call()`` and assert the properties of a library call: it returns, or raises one of the library's
    errors (never AttributeError, IndexError, a bare TypeError) with a one-line message free of numpy reprs;
    one that raises leaves the planner's goal, vehicle and NLP parameters as they were."""
    goal, vehicle, params = planner.goal, planner.vehicle, np.array(planner._parameters(), copy=True)
    try:
        return call()
    except BaseException as exc:  # noqa: BLE001 - every exception is judged here
        assert isinstance(exc, WmrError), f"{type(exc).__name__}: {exc}"
        text = str(exc)
        assert text and "\n" not in text and not NUMPY_REPR.search(text), text
        assert planner.goal is goal and planner.vehicle is vehicle, "a call that raised changed the planner"
        assert np.array_equal(planner._parameters(), params), "a call that raised changed the NLP's parameters"
        return exc


@pytest.fixture(scope="module")
def replan_case():
    from wmr_casadi import FlatTerrain, Goal, Limits, Planner, PlannerSettings, Vehicle
    veh = Vehicle(FlatTerrain())
    planner = Planner(veh, Goal(0.0, 1.0, 0.05), Limits(tilt=0.1),
                      PlannerSettings(intervals=6, degree=2, max_iter=60, threads=1, jit=False))
    plan = planner.solve(veh.place(0.0, 0.0, math.pi / 2, phi3=0.0))
    assert plan.solver_converged, plan.message
    return planner, plan


@st.composite
def replan_arguments(draw):
    state = draw(st.one_of(st.tuples(st.integers(0, 6), st.integers(0, 20), st.sampled_from([0.0, 1e-3, 0.05, 0.3,
                                                                                             float("nan")])),
                           st.sampled_from(["short", "none", "strings", "trajectory"])))
    t = draw(st.one_of(st.floats(-1, 3, allow_nan=False),
                       st.sampled_from([float("nan"), float("inf"), -5, True, "1", None, np.float32(0.2), np.int64(1)])))
    previous = draw(st.sampled_from(["plan", "plan", "none", "trajectory", "empty_plan"]))
    goal = draw(st.sampled_from([None, None, (0.1, 1.0), (0.0, 1.2, 1.0), (np.float64(0.05), 1.0), (1e308, 0.0),
                                 "goal"]))
    return state, t, previous, goal


@budget("replan")
@given(args=replan_arguments())
def test_generated_replan_arguments(replan_case, args):
    from wmr_casadi import Goal
    from wmr_casadi.planning.plan import Plan
    planner, plan = replan_case
    state, t, previous, goal = args
    if isinstance(state, tuple):
        k, comp, d = state
        state = np.array(plan.states[k], float)
        state[comp] += d
    else:
        state = {"short": plan.states[2][:-1], "none": None, "strings": ["a"] * len(plan.states[2]),
                 "trajectory": plan.simulation}[state]
    previous = {"plan": plan, "none": None, "trajectory": plan.simulation,
                "empty_plan": Plan(success=False, status="", message="", t=plan.t, inputs=plan.inputs,
                                   states=plan.states, platform_p=plan.platform_p, final_time=1.0, objective=0.0,
                                   iterations=0, solve_time=0.0, goal=plan.goal, limits=plan.limits)}[previous]
    if isinstance(goal, tuple):
        goal = Goal(*goal[:2], 0.05, heading=goal[2] if len(goal) > 2 else None)

    def call():
        return planner.replan(state, t, previous, validate=False, goal=goal)

    try:
        got = check_api_call(call, planner)
    finally:
        planner.set_goal(Goal(0.0, 1.0, 0.05))  # the next case starts from the planner's own goal
    assert isinstance(got, (Plan, WmrError)), type(got)


# interrupts: what a signal leaves behind -----------------------------------------------------------

def processes_in(folder: Path) -> list:
    """The processes whose working folder is inside ``folder`` (compilers run in their build folders)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if Path(os.readlink(f"/proc/{pid}/cwd")).is_relative_to(folder):
                found.append(pid)
        except OSError:  # ended meanwhile, or not ours to see
            pass
    return found


def check_interrupt(code: int | None, stderr: str, folders: dict) -> None:
    """After a signal: exit status 0, 1 or 130 (with one error line unless 0), no process left working in the
    model cache, no temporary folder in it (``.build-*``) nor beside an output (``.NAME.*``)."""
    assert code in (0, 1, 130), f"exit status {code}: {stderr!r}"
    if code:
        lines = stderr.splitlines()
        assert lines and lines[-1].startswith("wmr: error:") and "Traceback" not in stderr, stderr
    cache = folders["cache"]
    for _ in range(20):  # a killed process leaves /proc a moment after it is reaped
        if not processes_in(cache):
            break
        time.sleep(0.05)
    assert not processes_in(cache), "processes left running in the model cache"
    assert not list(cache.glob(".build-*")) if cache.is_dir() else True, "build folders left in the model cache"
    for out in folders["outputs"]:
        assert not list(out.parent.glob(f".{out.stem}.*")), f"temporary files left beside {out.name}"


INTERRUPTED = {
    "sweep": lambda d: ["sweep", PROBLEMS / "vehicle_case3_bumps.toml", "--set", "vehicle.r1=0.0311,0.0321,0.0331",
                        "--workers", "2", "--out", d / "o"],
    "animate": lambda d: ["animate", d / "run.npz", "--out", d / "run.gif"],
    "simulate": lambda d: ["simulate", d / "long.toml", "--out", d / "o", "--quiet"],
    "generate": lambda d: ["terrain", "generate", "--extent", "0", "60", "0", "60", "--spacing", "0.02", "--roughness",
                           "0.01", "--correlation", "0.3", "--rocks", "3000", "--out", d / "t.npz"],
}


def interrupted_run(argv: list, folder: Path, cache: Path, delay: float) -> tuple:
    env = dict(os.environ, MPLBACKEND="Agg", WMR_JIT_CACHE=str(cache))
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", *map(str, argv)], cwd=folder, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    try:
        _, stderr = proc.communicate(timeout=LIMIT)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, stderr


@budget("interrupt")
@given(command=st.sampled_from(sorted(INTERRUPTED)), delay=st.floats(0.5, 4.0))
def test_generated_interrupts_leave_nothing_behind(command, delay):
    from wmr_casadi.simulation import jit
    if command == "sweep" and jit.compiler() is None:
        pytest.skip("no C compiler: nothing to leave running")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"   # cold: the sweep's workers compile
        if command == "animate":
            from wmr_casadi import FlatTerrain, Vehicle, VehicleSimulator
            veh = Vehicle(FlatTerrain())
            VehicleSimulator(veh, [0.7, 0.1, 0.0]).simulate(veh.place(0.0, 0.5, math.pi / 2), 20.0, 0.05).to_npz(
                tmp / "run.npz")
        if command == "simulate":
            (tmp / "long.toml").write_text((PROBLEMS / "vehicle_case1_flat.toml").read_text()
                                           .replace("t_end = 20.0", "t_end = 1000000.0")
                                           .replace("dt_out = 0.01", "dt_out = 20.0"))
        argv = INTERRUPTED[command](tmp)
        code, stderr = interrupted_run(argv, tmp, cache, delay)
        outputs = [tmp / "o", tmp / "run.gif", tmp / "t.npz"]
        check_interrupt(code, stderr, {"cache": cache, "outputs": outputs})


# the new properties catch broken variants ----------------------------------------------------------

def test_the_single_file_property_catches_a_half_written_or_stray_file(tmp_path):
    png = tmp_path / "map.png"
    png.write_bytes(b"an older map")
    ok = Outcome(0, "", "", 0.1)
    png.write_bytes(b"\x89PNG\r\n\x1a\nhalf")                  # replaced by half a file
    with pytest.raises(AssertionError, match="not a whole PNG"):
        check_single_file(ok, png, b"an older map", whole_png)
    png.write_bytes(b"an older map")
    (tmp_path / ".map.x1y2.tmp.png").write_bytes(b"left")     # a temporary file left
    with pytest.raises(AssertionError, match="temporary files left"):
        check_single_file(ok, png, b"an older map", whole_png)
    (tmp_path / ".map.x1y2.tmp.png").unlink()
    png.write_bytes(b"changed")                                 # changed by a command that failed
    with pytest.raises(AssertionError, match="changed by a command that failed"):
        check_single_file(Outcome(1, "", "wmr: error: bad\n", 0.1), png, b"an older map", whole_png)


def test_the_stones_property_catches_vanishing_stones(tmp_path, monkeypatch):
    # the generator before issue 24 reported "20 stones" of 1e-6 m on a 0.05 m grid, all heights 0
    from wmr_casadi.grids import generate
    argv = ["--extent", "0", "2", "0", "2", "--spacing", "0.05", "--roughness", "0", "--correlation", "0.3",
            "--rocks", "20", "--rock-width", "1e-6", "1e-6", "--out", str(tmp_path / "t.npz")]
    if SUBPROCESS:
        pytest.skip("the vanishing generator is patched in-process")
    monkeypatch.setattr(generate, "add_rocks", lambda x, y, z, *a, **kw: np.zeros_like(z))
    res = run_wmr(["terrain", "generate", *argv], tmp_path)
    assert res.code == 0
    with pytest.raises(AssertionError, match="20 stones, but the highest point is 0 m"):
        check_single_file(res, tmp_path / "t.npz", None, lambda p: check_stones(argv, p))


@pytest.mark.parametrize("breakage", ["attribute_error", "goal_changed", "numpy_repr", "two_lines"])
def test_the_api_properties_catch_a_broken_replan(replan_case, monkeypatch, breakage):
    from wmr_casadi import Goal
    from wmr_casadi.errors import InputError
    planner, plan = replan_case

    def broken(state, t, previous, validate=True, progress=None, goal=None, terrain=None):
        if breakage == "attribute_error":       # replan(previous=None) before issue 24
            return previous.warm_start
        if breakage == "goal_changed":          # a failed replan with a goal set it first
            planner.set_goal(goal)
            raise InputError("replan: `state` must be 21 finite numbers")
        if breakage == "numpy_repr":
            raise InputError(f"replan: `t` must be >= 0, got {np.float64(t)!r}")
        raise InputError("replan: bad\nsecond line")

    monkeypatch.setattr(planner, "replan", broken)
    try:
        with pytest.raises(AssertionError):
            check_api_call(lambda: planner.replan(plan.states[2], -1.5, None, goal=Goal(0.3, 2.0)), planner)
    finally:
        monkeypatch.undo()
        planner.set_goal(Goal(0.0, 1.0, 0.05))


@pytest.mark.parametrize("breakage", ["child_left", "build_folder_left", "temporary_output_left", "exit_3"])
def test_the_interrupt_properties_catch_what_a_signal_leaves(tmp_path, breakage):
    # a stand-in command that, on SIGINT, leaves what an interrupted sweep left before issue 24
    cache, out = tmp_path / "cache", tmp_path / "o"
    cache.mkdir()
    (cache / "building").mkdir()
    script = f"""
import os, signal, subprocess, sys, time
child = subprocess.Popen(["sleep", "30"], cwd={str(cache / 'building')!r}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) if {breakage == 'child_left'!r} else None
def stop(*a):
    if {breakage == 'build_folder_left'!r}:
        os.mkdir({str(cache / '.build-999-x')!r})
    if {breakage == 'temporary_output_left'!r}:
        os.mkdir({str(tmp_path / '.o.abc.tmp')!r})
    print("wmr: error: interrupted", file=sys.stderr)
    os._exit(3 if {breakage == 'exit_3'!r} else 130)
signal.signal(signal.SIGINT, stop)
print("ready", flush=True)
time.sleep(30)
"""
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "ready\n"
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=30)
        with pytest.raises(AssertionError):
            check_interrupt(proc.returncode, stderr, {"cache": cache, "outputs": [out]})
    finally:
        for pid in processes_in(cache):
            os.kill(int(pid), signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()


def test_the_obstacle_properties_catch_an_internal_error(tmp_path, monkeypatch):
    # an obstacle check that fails as a Python error (the kind of the pentagram's signed distance) is exit 3
    from wmr_casadi.planning import obstacles
    if SUBPROCESS:
        pytest.skip("the broken obstacle is patched in-process")

    def broken(self):
        raise AttributeError("'list' object has no attribute 'shape'")

    monkeypatch.setattr(obstacles.Obstacle, "__post_init__", broken)
    doc = json.loads(json.dumps(OBSTACLE_BASE))
    doc["obstacles"] = [{"vertices": STAR}]
    (tmp_path / "plan.toml").write_text(plan_text(doc))
    out, before = prepared_out(tmp_path)
    res = run_wmr(["plan", tmp_path / "plan.toml", "--out", out], tmp_path)
    with pytest.raises(AssertionError, match="exit status 3"):
        check_properties(res, out, before, "plan")


# ----------------------------------------------------------------------------------------------
# failures the generated suite found, kept as regular tests
# ----------------------------------------------------------------------------------------------

def test_found_a_4x4_dem_without_the_compiler(tmp_path):
    # a 4 x 4 bicubic DEM has one knot span; without the compiled model (jit = false) its span table
    # of one row made CasADi's interpolant fail: "internal error ... Need at least two grid points"
    x = y = np.linspace(-1.5, 1.5, 4)
    np.savez(tmp_path / "t.npz", x=x, y=y, z=0.02 * np.sin(2 * x)[:, None] * np.cos(2 * y)[None, :])
    doc = json.loads(json.dumps(BASES["wheel"]))
    doc["terrain"] = {"kind": "dem", "file": "t.npz"}
    doc["simulation"]["t_end"] = 0.05
    (tmp_path / "s.toml").write_text(toml_text(doc))
    out, before = prepared_out(tmp_path)
    res = run_wmr(["simulate", tmp_path / "s.toml", "--out", out], tmp_path)
    check_properties(res, out, before, "simulate")
    assert res.code == 0, res.stderr
    assert Trajectory.from_npz(out / "trajectory.npz").success


def test_found_casadi_and_numpy_warnings_after_the_error_line(tmp_path):
    # heights of 1e298 overflow: CasADi's "daeF failed: NaN detected" warnings and numpy's "overflow
    # encountered" RuntimeWarnings were printed around the one error line
    x = y = np.linspace(-1.5, 1.5, 4)
    np.savez(tmp_path / "t.npz", x=x, y=y, z=1e298 * np.sin(2 * x)[:, None] * np.cos(2 * y)[None, :])
    doc = json.loads(json.dumps(BASES["wheel"]))
    doc["terrain"] = {"kind": "dem", "file": "t.npz"}
    (tmp_path / "s.toml").write_text(toml_text(doc))
    out, before = prepared_out(tmp_path)
    res = run_wmr(["simulate", tmp_path / "s.toml", "--out", out], tmp_path)
    check_properties(res, out, before, "simulate")
    assert res.code == 1 and len(res.stderr.splitlines()) == 1
