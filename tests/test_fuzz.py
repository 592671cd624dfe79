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
options and good and bad values.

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
from wmr_casadi.errors import InputError
from wmr_casadi.results.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
#: Examples per generator; 0: the small budget of ``make test``.
FUZZ = int(os.environ.get("WMR_FUZZ_EXAMPLES", "0") or 0)
SUBPROCESS = os.environ.get("WMR_FUZZ_SUBPROCESS", "") == "1"
#: Seconds a case may take (its model build included).
LIMIT = float(os.environ.get("WMR_FUZZ_LIMIT", "40"))
SMALL = {"scenario": 14, "dem": 10, "argv": 16}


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

FILES = ["{wheel}", "{missing}", "{folder}", "{text}", "{npz}", PROBLEMS / "plan_flat_side.toml", ""]
OPTIONS = {
    "simulate": [["--out", "{out}"], ["--quiet"], ["--out"], ["--bogus"], ["--out", "{text}"]],
    "plan": [["--out", "{out}"], ["--quiet"]],
    "compare": [["--out", "{out}"]],
    "sweep": [["--out", "{out}"], ["--workers", "1"], ["--workers", "0"], ["--workers", "x"],
              ["--set", "simulation.t_end=0.05,0.1"], ["--set", "nokey=1"], ["--set", "wheel.r1="],
              ["--set", "wheel.r1=[1,"], ["--set", "wheel.r1=abc,0.05"], ["--terrain", "{missing}"]],
    "animate": [["--out", "{out}/a.gif"], ["--frames", "1"], ["--frames", "3"], ["--fps", "-1"],
                ["--out", "{out}/a.xyz"], ["--speed", "0"]],
    "terrain": [["generate"], ["--extent", "0", "1", "0", "1"], ["--extent", "1", "0", "0", "1"], ["--spacing", "0.1"],
                ["--spacing", "0"], ["--spacing", "nan"], ["--roughness", "0.01"], ["--roughness", "-1"],
                ["--correlation", "0.3"], ["--seed", "3"], ["--out", "{out}/t.npz"], ["--out", "{out}/t.xyz"],
                ["info"], ["bogus"]],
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
        names = {"wheel": wheel, "missing": tmp / "missing.toml", "folder": tmp / "folder", "text": tmp / "text.txt",
                 "npz": tmp / "run.npz", "out": out}
        argv = [str(a).format(**names) for a in argv]
        res = run_wmr(argv, tmp)
        command = argv[0] if argv and argv[0] in COMPLETE else None
        check_properties(res, out, before, command)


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
