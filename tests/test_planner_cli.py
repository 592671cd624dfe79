"""`wmr plan FILE --out DIR`, run as a subprocess as a user would (each call: imports, NLP build,
solve, re-simulation and figures, a few seconds).

Contents of the written files are checked against facts known without the planner: the start
placement on flat ground (P = (0, 0.5, rho), joints zero), the goal and its tolerance, the limits,
and the slip of the written poses by the independent audit (finite differences).
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.results.audit import audit_poses
from wmr_casadi.geometry.terrain import FlatTerrain
from helpers import assert_one_error_line, run_cli, write_toml

pytestmark = pytest.mark.subprocess

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
FLAT_SIDE = PROBLEMS / "plan_flat_side.toml"
RHO = 0.3
INPUT_NAMES = ["theta1_dot", "theta2_dot", "phi3_dot"]
STATE_NAMES = [f"{c}{i}" for i in (1, 2, 3) for c in ("u", "v", "ug", "vg", "psi")] + \
    ["theta1", "theta2", "theta3", "delta1", "delta2", "phi3"]
SUMMARY_KEYS = {"success", "solver_status", "iterations", "solve_time", "goal_error_plan",
                "goal_error_simulation", "max_tilt_simulation", "objective", "constraint_violations"}
PNG = b"\x89PNG\r\n\x1a\n"


def flat_side_data() -> dict:
    with open(FLAT_SIDE, "rb") as fh:
        return tomllib.load(fh)


# --------------------------------------------------------------------------------------------
# success on the shipped flat side-goal problem
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def flat_side_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("flat_side") / "out"
    proc = run_cli("plan", FLAT_SIDE, "--out", out)
    return proc, out


@pytest.mark.slow
@pytest.mark.compile
def test_cli_plan_succeeds(flat_side_run):
    proc, out = flat_side_run
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" or "Traceback" not in proc.stderr
    for name in ("plan_inputs.png", "plan_tilts.png", "plan_path.png"):
        f = out / name
        assert f.is_file(), name
        data = f.read_bytes()
        assert data[:8] == PNG and len(data) > 1000, name


@pytest.mark.slow
@pytest.mark.compile
def test_cli_plan_npz(flat_side_run):
    proc, out = flat_side_run
    assert proc.returncode == 0, proc.stderr
    cfg = flat_side_data()
    N = cfg["planner"]["intervals"]
    lim, goal = cfg["limits"], cfg["goal"]
    with np.load(out / "plan.npz") as d:
        data = {k: d[k] for k in d.files}
    M = N + 1
    assert data["t"].shape == (M,)
    assert data["inputs"].shape == (M, 3)
    assert data["states"].shape == (M, 21)
    assert data["platform_p"].shape == (M, 3)
    assert list(data["input_names"]) == INPUT_NAMES
    assert list(data["state_names"]) == STATE_NAMES
    # N equal intervals on [0, T], T within (0, t_max]
    T = data["t"][-1]
    assert 0 < T <= cfg["planner"]["t_max"]
    np.testing.assert_allclose(data["t"], np.linspace(0, T, M), rtol=0, atol=1e-12)
    # inputs inside the limits (IPOPT's bound relaxation is 1e-8 relative)
    assert np.max(np.abs(data["inputs"][:, :2])) <= lim["wheel_rate"] * (1 + 1e-7)
    assert np.max(np.abs(data["inputs"][:, 2])) <= lim["steering_rate"] * (1 + 1e-7)
    # the first node is the placement: P = (0, 0.5, rho) on flat ground, every joint zero
    np.testing.assert_allclose(data["platform_p"][0], [0.0, 0.5, RHO], rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["states"][0, 15:], 0.0, rtol=0, atol=1e-12)
    # the planned P ends within the backed-off tolerance 0.9 * 0.02 (+ IPOPT's 2.8e-7 m)
    end = data["platform_p"][-1]
    assert math.hypot(end[0] - goal["x"], end[1] - goal["y"]) <= 0.9 * goal["tolerance"] + 1e-6
    # the planned tilts within the backed-off limit, the steering within the limit
    assert np.max(np.abs(data["states"][:, 18:20])) <= 0.9 * lim["tilt"] + 1e-8
    assert np.max(np.abs(data["states"][:, 20])) <= lim["steering"]


@pytest.mark.slow
@pytest.mark.compile
def test_cli_trajectory_npz_and_summary(flat_side_run):
    proc, out = flat_side_run
    assert proc.returncode == 0, proc.stderr
    cfg = flat_side_data()
    goal, lim = cfg["goal"], cfg["limits"]
    with np.load(out / "plan.npz") as d:
        T_plan = float(d["t"][-1])
        t_nodes = d["t"]
    with np.load(out / "trajectory.npz") as d:
        tr = {k: d[k] for k in d.files}
    n = len(tr["t"])
    shapes = {"wheel_R": (n, 3, 3, 3), "wheel_center": (n, 3, 3), "contact_point": (n, 3, 3),
              "ground_normal": (n, 3, 3), "contact_coords": (n, 3, 5), "platform_R": (n, 3, 3),
              "platform_p": (n, 3), "joints": (n, 6), "inputs": (n, 3), "kmin": (n, 3)}
    for key, shape in shapes.items():
        assert tr[key].shape == shape, key
    assert list(tr["input_names"]) == INPUT_NAMES
    assert float(tr["r1"]) == 0.05 and float(tr["r2"]) == 0.25
    assert tr["t"][0] == 0.0 and tr["t"][-1] == pytest.approx(T_plan, rel=1e-12)
    # rotations are rotations
    R = tr["wheel_R"].reshape(-1, 3, 3)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape),
                               rtol=0, atol=1e-12)
    # the re-simulated inputs are the plan's, linear between the nodes
    with np.load(out / "plan.npz") as d:
        u_plan = d["inputs"]
    for k in range(3):
        np.testing.assert_allclose(tr["inputs"][:, k], np.interp(tr["t"], t_nodes, u_plan[:, k]),
                                   rtol=0, atol=1e-12)
    # independent audit of the written poses: slip-free (stencils kept off the input kinks)
    bp = tr.get("breakpoints", t_nodes)
    np.testing.assert_allclose(np.sort(bp), t_nodes, rtol=0, atol=1e-12)
    a = audit_poses(tr["t"], tr["wheel_R"], tr["wheel_center"], tr["contact_point"], 0.05, 0.25,
                    terrain=FlatTerrain(), breakpoints=t_nodes)
    assert a.max_relative_slip <= 1e-6, a.summary()
    # summary.json against the written trajectory
    s = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s), set(s)
    assert s["success"] is True
    assert s["solver_status"] == "Solve_Succeeded"
    assert isinstance(s["iterations"], int) and s["iterations"] > 0
    assert s["solve_time"] > 0
    Pf = tr["platform_p"][-1]
    err = math.hypot(Pf[0] - goal["x"], Pf[1] - goal["y"])
    assert s["goal_error_simulation"] == pytest.approx(err, abs=1e-12)
    assert err <= goal["tolerance"]
    assert s["goal_error_plan"] <= 0.9 * goal["tolerance"] + 1e-6
    tilt = float(np.max(np.abs(tr["joints"][:, 3:5])))
    assert s["max_tilt_simulation"] == pytest.approx(tilt, abs=1e-15)
    assert tilt <= lim["tilt"]
    # minimum time: objective = T + smoothing (>= 0); smoothing = 1e-3 * sum of squared changes of
    # the normalised inputs, each at most 2 in size: <= 1e-3 * 3 * N * 4
    N = cfg["planner"]["intervals"]
    assert T_plan <= s["objective"] <= T_plan + 1e-3 * 3 * N * 4
    assert all(v <= 1e-6 for v in s["constraint_violations"].values()), s["constraint_violations"]


# --------------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def infeasible_run(tmp_path_factory):
    # goal 30 m ahead, t_max = 5 s at wheel_rate 2: at most 0.6 m/s * 5 s = 3 m
    base = tmp_path_factory.mktemp("infeasible")
    data = flat_side_data()
    data["goal"].update(x=0.0, y=30.5)
    data["planner"].update(intervals=10, t_max=5.0)
    f = write_toml(base / "far.toml", data)
    out = base / "out"
    return run_cli("plan", f, "--out", out), out


@pytest.mark.slow
@pytest.mark.compile
def test_cli_infeasible_plan_one_error_line_and_best_iterate(infeasible_run):
    proc, out = infeasible_run
    line = assert_one_error_line(proc)
    assert "infeasible" in line
    m = re.search(r"IPOPT status (\w+)", line)
    assert m and m.group(1) in ("Infeasible_Problem_Detected", "Restoration_Failed"), line
    assert "most violated constraint group" in line
    # the best iterate is still written
    assert str(out / "plan.npz") in line
    with np.load(out / "plan.npz") as d:
        assert d["t"].shape == (11,) and d["inputs"].shape == (11, 3) and d["states"].shape == (11, 21)
        assert d["t"][-1] <= 5.0 * (1 + 1e-6)
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is False and s["solver_status"] == m.group(1)


@pytest.mark.slow
@pytest.mark.compile
def test_cli_infeasible_plan_lists_only_files_it_wrote(infeasible_run):
    proc, out = infeasible_run
    assert proc.returncode == 1
    m = re.search(r"^wrote (.*) in ", proc.stdout, re.M)
    assert m, proc.stdout
    names = re.findall(r"[\w.]+\.(?:npz|json)", m.group(1))
    assert names
    for name in names:
        assert (out / name).is_file(), f"stdout says {name} was written: {proc.stdout}"


def test_cli_bad_limits_key_is_one_line_naming_it(tmp_path):
    data = flat_side_data()
    data["limits"]["tilt"] = -0.05
    f = write_toml(tmp_path / "bad.toml", data)
    proc = run_cli("plan", f, "--out", tmp_path / "out")
    line = assert_one_error_line(proc)
    assert "[limits] `tilt`" in line and str(f) in line


def test_cli_negative_max_iter_is_one_line_naming_it(tmp_path):
    data = flat_side_data()
    data["planner"]["max_iter"] = -1
    f = write_toml(tmp_path / "bad.toml", data)
    proc = run_cli("plan", f, "--out", tmp_path / "out")
    line = assert_one_error_line(proc)
    assert "max_iter" in line
