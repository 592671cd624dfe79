"""Scenario files and the `wmr simulate` command line.

The CLI is run as a subprocess (``sys.executable -m wmr_casadi.cli``), as a user
would run it; each call costs about a second (imports and figures).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.results.audit import audit_poses
from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.terrain import FlatTerrain
from helpers import assert_one_error_line, run_cli

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.mark.subprocess
def test_console_script_is_installed_next_to_the_interpreter():
    script = Path(sys.executable).parent / "wmr"
    assert script.is_file() and os.access(script, os.X_OK)
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "simulate" in proc.stdout


# --------------------------------------------------------------------------------------------
# the shipped scenarios
# --------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("name", ["wheel_flat.toml", pytest.param("wheel_bumps.toml", marks=pytest.mark.compile)])
def test_cli_simulates_shipped_scenario(tmp_path, name):
    out = tmp_path / "out"
    proc = run_cli("simulate", PROBLEMS / name, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr

    # both files: t_end = 10 s, dt_out = 0.01 s -> 1001 samples
    N = 1001
    with np.load(out / "trajectory.npz") as d:
        data = {k: d[k] for k in d.files}
    shapes = {"t": (N,), "r1": (), "r2": (), "wheel_R": (N, 1, 3, 3), "wheel_center": (N, 1, 3),
              "contact_point": (N, 1, 3), "ground_normal": (N, 1, 3), "contact_coords": (N, 1, 5)}
    for key, shape in shapes.items():
        assert data[key].shape == shape, key
    assert float(data["r1"]) == 0.05 and float(data["r2"]) == 0.25
    np.testing.assert_allclose(data["t"], np.linspace(0.0, 10.0, N), rtol=0, atol=1e-12)
    # rotations are rotations (orthonormal to round-off)
    R = data["wheel_R"][:, 0]
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape),
                               rtol=0, atol=1e-12)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) >= 3, pngs
    assert all((out / p).stat().st_size > 1000 for p in pngs)

    # the summary names the number of samples and the max slip, and that slip is the one an
    # independent audit of the written file finds (to the 3 printed digits)
    assert re.search(rf"\b{N} samples\b", proc.stdout), proc.stdout
    m = re.search(r"max relative slip ([0-9.]+e[-+][0-9]+)", proc.stdout)
    assert m, proc.stdout
    terrain = FlatTerrain() if name == "wheel_flat.toml" else DEMTerrain.from_file(PROBLEMS / "bumps.npz")
    a = audit_poses(data["t"], data["wheel_R"], data["wheel_center"], data["contact_point"],
                    0.05, 0.25, terrain=terrain)
    assert m.group(1) == f"{a.max_relative_slip:.2e}"
    assert a.max_relative_slip <= 1e-6
    if name == "wheel_flat.toml":
        # physics-notes section 3: circle of radius 0.6 m about (0.6, 0) (integration error ~1e-9 m)
        p = data["contact_point"][:, 0]
        np.testing.assert_allclose(np.hypot(p[:, 0] - 0.6, p[:, 1]), 0.6, rtol=0, atol=1e-7)


@pytest.mark.slow
@pytest.mark.subprocess
def test_cli_run_that_leaves_the_domain_writes_the_partial_trajectory(tmp_path):
    # wz = -0.5: contact on x(t) = -0.6 (1 - cos(t/2)), which reaches the edge x = -0.3 at
    # t* = 2 pi/3 = 2.094 s; with dt_out = 0.01 the samples inside are t = 0 .. 2.09 (210 of them).
    scen = tmp_path / "leave.toml"
    scen.write_text(BASE.replace('kind = "flat"', 'kind = "flat"\ndomain = [[-0.3, 3.0], [-3.0, 3.0]]')
                    .replace("omega = [1.0, 0.0, 0.5]", "omega = [1.0, 0.0, -0.5]")
                    .replace("t_end = 1.0", "t_end = 5.0"))
    out = tmp_path / "out"
    proc = run_cli("simulate", scen, "--out", out)
    assert proc.returncode != 0
    line = assert_one_error_line(proc)
    t_exit = 2 * np.pi / 3
    m = re.search(r"t = ([0-9.]+) s", line)
    assert m and abs(float(m.group(1)) - t_exit) <= 0.01, line
    with np.load(out / "trajectory.npz") as d:
        t, p = d["t"], d["contact_point"][:, 0]
    assert len(t) == int(np.floor(t_exit / 0.01)) + 1
    assert t[-1] <= t_exit < t[-1] + 0.01
    assert np.all(p[:, 0] >= -0.3)


# --------------------------------------------------------------------------------------------
# bad scenario files
# --------------------------------------------------------------------------------------------

BASE = """\
[wheel]
r1 = 0.05
r2 = 0.25

[terrain]
kind = "flat"

[motion]
omega = [1.0, 0.0, 0.5]

[initial]
ug = 0.0
vg = 0.0

[simulation]
t_end = 1.0
dt_out = 0.01
"""


def test_base_scenario_is_valid(tmp_path):
    # guard for the error cases below: each differs from this valid file by one edit
    f = tmp_path / "ok.toml"
    f.write_text(BASE)
    scen = load_scenario(f)
    assert scen.wheel.r1 == 0.05 and scen.wheel.r2 == 0.25
    np.testing.assert_allclose(scen.q0, [np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi])
    assert len(scen.run().t) == 101


def _write_nan_dem(tmp_path):
    x, y = np.linspace(0, 1, 6), np.linspace(0, 1, 7)
    z = np.zeros((6, 7))
    z[2, 3] = np.nan
    np.savez(tmp_path / "holes.npz", x=x, y=y, z=z)


def _section_removed(text, name):
    return re.sub(rf"\[{name}\]\n(?:[^\[]*\n)?", "", text)


BAD = {
    # id: (edit of BASE, exception, substrings of the message besides the file name)
    "unknown-key": (lambda s: s.replace("r2 = 0.25", "r2 = 0.25\nradius = 0.3"), InputError,
                    ["[wheel]", "'radius'"]),
    "wrong-type": (lambda s: s.replace("r1 = 0.05", 'r1 = "a"'), InputTypeError, ["[wheel]", "`r1`", "'a'"]),
    "missing-terrain": (lambda s: _section_removed(s, "terrain"), InputError, ["[terrain]"]),
    "unknown-section": (lambda s: s + "\n[wheels]\nr1 = 1.0\n", InputError, ["[wheels]"]),
    "terrain-kind": (lambda s: s.replace('kind = "flat"', 'kind = "moon"'), InputError, ["`kind`", "'moon'"]),
    "dem-missing": (lambda s: s.replace('kind = "flat"', 'kind = "dem"\nfile = "nowhere.npz"'), InputError,
                    ["nowhere.npz", "does not exist"]),
    "dem-nan": (lambda s: s.replace('kind = "flat"', 'kind = "dem"\nfile = "holes.npz"'), InputError,
                ["holes.npz", "finite", "(2, 3)"]),
    "r2-not-above-r1": (lambda s: s.replace("r2 = 0.25", "r2 = 0.05"), InputError, ["[wheel]", "`r2`"]),
    "omega-entry": (lambda s: s.replace("omega = [1.0, 0.0, 0.5]", 'omega = [1.0, "fast", 0.5]'),
                    InputTypeError, ["[motion]", "omega[1]", "'fast'"]),
    "omega-keys": (lambda s: s.replace("omega = [1.0, 0.0, 0.5]", "omega = [1.0, 0.0, {poly = [1], x = 2}]"),
                   InputError, ["[motion]", "omega[2]", "'x'"]),
    "omega-length": (lambda s: s.replace("omega = [1.0, 0.0, 0.5]", "omega = [1.0, 0.5]"), InputError,
                     ["[motion]", "`omega`"]),
    "invalid-toml": (lambda s: s.replace("r1 = 0.05", "r1 = = 0.05"), InputError, ["not valid TOML"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_is_reported_with_file_and_key(tmp_path, case):
    edit, exc, parts = BAD[case]
    text = edit(BASE)
    assert text != BASE
    _write_nan_dem(tmp_path)
    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    with pytest.raises(exc) as info:
        load_scenario(f)
    msg = str(info.value)
    assert isinstance(info.value, ValueError if exc is InputError else TypeError)
    for part in [str(f)] + parts:
        assert part in msg, (part, msg)


@pytest.mark.subprocess
@pytest.mark.parametrize("case", ["unknown-key", "dem-nan", "invalid-toml"])
def test_cli_reports_bad_scenario_on_one_line(tmp_path, case):
    edit, _, parts = BAD[case]
    _write_nan_dem(tmp_path)
    f = tmp_path / f"{case}.toml"
    f.write_text(edit(BASE))
    out = tmp_path / "out"
    proc = run_cli("simulate", f, "--out", out)
    line = assert_one_error_line(proc)
    for part in [str(f)] + parts:
        assert part in line, (part, line)
    assert not (out / "trajectory.npz").exists()


@pytest.mark.subprocess
def test_cli_reports_missing_scenario_file(tmp_path):
    proc = run_cli("simulate", tmp_path / "absent.toml", "--out", tmp_path / "out")
    line = assert_one_error_line(proc)
    assert "absent.toml" in line and "does not exist" in line


def test_integrator_failure_is_a_stopped_run(tmp_path):
    # max_num_steps = 5 cannot cover even the first 0.01 s from a cold start (CVODES starts with
    # steps ~1e-6 s), so the integrator itself fails: cause 'integrator', partial run = q0 only.
    f = tmp_path / "steps.toml"
    f.write_text(BASE.replace("dt_out = 0.01", "dt_out = 0.01\nmax_num_steps = 5"))
    part = load_scenario(f).run()
    assert part.success is False and part.status == "integrator"
    assert part.t.tolist() == [0.0] and "integration failed after t = 0 s" in part.message


@pytest.mark.subprocess
def test_cli_integrator_failure_prints_one_error_line(tmp_path):
    f = tmp_path / "steps.toml"
    f.write_text(BASE.replace("dt_out = 0.01", "dt_out = 0.01\nmax_num_steps = 5"))
    proc = run_cli("simulate", f, "--out", tmp_path / "out")
    line = assert_one_error_line(proc)
    assert "integration failed" in line


@pytest.mark.subprocess
def test_cli_refuses_the_wrong_command_for_a_file(tmp_path):
    # a planning file given to `simulate`, and a simulation file given to `plan`: errors (exit 1: the
    # command's statuses are 0, 1 and 130), one line naming the file and the right command, nothing written
    for cmd, name, hint in (("simulate", "plan_flat_side.toml", "wmr plan"),
                            ("plan", "wheel_flat.toml", "not a planning problem")):
        out = tmp_path / cmd
        proc = run_cli(cmd, PROBLEMS / name, "--out", out)
        assert proc.returncode == 1
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("wmr: error:") and hint in lines[0]
        assert name in lines[0]
        assert not (out / "trajectory.npz").exists()
