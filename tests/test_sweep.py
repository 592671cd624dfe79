"""Parameter sweeps (`wmr sweep`, wmr_casadi.sweep): parsing, product, errors, Dask, interruption.

Scenarios are short versions (t_end = 1 s) of the shipped paper case 1 and the flat single
wheel, written into tmp_path, so that every run takes well under a second.

Known results used (problems/vehicle_case1_flat.toml, paper eq. 10): with the coordinated
steering on flat ground the tilts stay zero, P stays at the height r1 + r2, and the heading
turns at the yaw rate (r1 + r2) (theta1' - theta2') / (2 la).
"""
from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.scenarios.loader import load_scenario
from helpers import run_cli, write_toml
from wmr_casadi.apps.overrides import parse_set, parse_value, split_values
from wmr_casadi.apps.sweep import COLUMNS as FIGURES, Sweep, run_sweep

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
T_END = 1.0


def short(tmp_path: Path, name: str, **changes) -> Path:
    """A shipped scenario with t_end = 1 s (and ``section={key: value}`` changes) written to tmp_path."""
    data = tomllib.loads((PROBLEMS / name).read_text())
    data["simulation"]["t_end"] = T_END
    for section, table in changes.items():
        data.setdefault(section, {}).update(table)
    return write_toml(tmp_path / name, data)


@pytest.fixture
def case1(tmp_path):
    return short(tmp_path, "vehicle_case1_flat.toml")


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def yaw_heading(r1, r2, t1, t2, la=1.0, t=T_END):
    """Case 1 closed form: heading after t seconds from pi/2."""
    return math.pi / 2 + (r1 + r2) * (t1 - t2) / (2 * la) * t


# --------------------------------------------------------------------------------------------
# --set parsing
# --------------------------------------------------------------------------------------------

def test_set_values_are_toml_literals_split_on_top_level_commas():
    key, values = parse_set('inputs.theta1_dot={poly = [0, 1]}, 0.5, [[1, 2], [3, 4]], "a,b", 3, true')
    assert key == "inputs.theta1_dot"
    assert values == [{"poly": [0, 1]}, 0.5, [[1, 2], [3, 4]], "a,b", 3, True]
    assert [type(v) for v in values] == [dict, float, list, str, int, bool]
    # plain words are strings; a quoted comma, a bracket in a string and an escaped quote do not split
    assert parse_set("initial.phi3=coordinated,0.1")[1] == ["coordinated", 0.1]
    assert parse_set("terrain.file=dem/100x100.npz,b.npz")[1] == ["dem/100x100.npz", "b.npz"]
    assert split_values('"x]", "q\\",", \'[\'') == ['"x]"', '"q\\","', "'['"]
    assert parse_value("1e-3") == 0.001 and type(parse_value("-2")) is int


@pytest.mark.parametrize("spec, why", [
    ("vehicle.r1", "expected KEY=V1,V2"),
    ("=0.1", "dotted path"),
    ("vehicle..r1=0.1", "dotted path"),
    ("vehicle.r1=[0.1, 0.2", "unclosed '['"),
    ("vehicle.r1=0.1]", "unbalanced ']'"),
    ("vehicle.r1=0.03,,0.05", "empty value"),
    ('vehicle.r1="abc', "unclosed quote"),
    ("vehicle.r1=0.0.5", "not a TOML literal"),
    ("vehicle.r1=1 2", "not a TOML literal"),
])
def test_bad_set_syntax_is_a_clear_error(spec, why):
    with pytest.raises(InputError) as err:
        parse_set(spec)
    msg = str(err.value)
    assert msg.startswith(f"--set {spec!r}: ") and why in msg, msg


@pytest.mark.subprocess
def test_cli_bad_set_syntax_is_one_line_and_writes_nothing(case1, tmp_path):
    proc = run_cli("sweep", case1, "--set", "vehicle.r1=[0.03,0.05", "--out", tmp_path / "o")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == ["wmr: error: --set 'vehicle.r1=[0.03,0.05': unclosed '[' in "
                                        "'[0.03,0.05'"]
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# keys the schema does not know: rejected before any run
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("spec, words", [
    ("vehicle.r3=0.1,0.2", ["run 0 (inputs.theta2_dot=0.2, vehicle.r3=0.1)", "[vehicle] has unknown key(s) 'r3'", "allowed:"]),
    ("vehicel.r1=0.1", ["run 0 (inputs.theta2_dot=0.2, vehicel.r1=0.1)", "unknown section(s) [vehicel]"]),
    ("vehicle.r1.x=0.1", ["cannot set `vehicle.r1.x`: `vehicle.r1` is 0.05 (float), not a table"]),
])
def test_unknown_key_rejects_the_sweep_before_any_run(case1, tmp_path, spec, words):
    out = tmp_path / "o"
    calls = []
    with pytest.raises(InputError) as err:
        run_sweep(case1, ["inputs.theta2_dot=0.2,0.3", spec], out=out, on_row=lambda r, res: calls.append(r))
    msg = str(err.value)
    assert msg.startswith("sweep rejected before any run: ") and all(w in msg for w in words), msg
    assert calls == [] and not out.exists()


@pytest.mark.subprocess
def test_cli_unknown_key_is_one_line(case1, tmp_path):
    proc = run_cli("sweep", case1, "--set", "vehicle.r3=0.1", "--out", tmp_path / "o")
    lines = proc.stderr.splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("wmr: error: sweep rejected before any run: run 0 (vehicle.r3=0.1):")
    assert "unknown key(s) 'r3'" in lines[0]


def test_planning_files_are_rejected(tmp_path):
    with pytest.raises(InputError, match="planning problem"):
        Sweep(PROBLEMS / "plan_flat_side.toml", ["goal.x=0.5,1.0"]).check()


def test_a_key_given_twice_and_terrain_twice_are_errors(case1):
    with pytest.raises(InputError, match="'vehicle.r1' is given twice"):
        Sweep(case1, ["vehicle.r1=0.03", "vehicle.r1=0.05"])
    with pytest.raises(InputError, match="by --terrain and --set"):
        Sweep(case1, ["terrain.file=a.npz"], terrain=["b.npz"])


# --------------------------------------------------------------------------------------------
# the product, a bad value, figures against closed forms and a direct run
# --------------------------------------------------------------------------------------------

@pytest.mark.compile
@pytest.mark.subprocess
def test_six_runs_six_rows_one_bad_value(case1, tmp_path):
    out = tmp_path / "o"
    seen = []
    res = run_sweep(case1, ["vehicle.r1=0.05,0.2", "vehicle.r2=0.1,0.25,0.3"], out=out, workers=2,
                    on_row=lambda row, r: seen.append(row["run"]))
    assert not res.interrupted and res.n_runs == 6 and sorted(seen) == list(range(6))
    assert [(r["run"], r["vehicle.r1"], r["vehicle.r2"]) for r in res.rows] == [
        (0, 0.05, 0.1), (1, 0.05, 0.25), (2, 0.05, 0.3), (3, 0.2, 0.1), (4, 0.2, 0.25), (5, 0.2, 0.3)]
    # only r1 = 0.2 > r2 = 0.1 is not a torus; it gets the scenario's own message and no figures
    bad = res.rows[3]
    assert [r["run"] for r in res.failed] == [3]
    assert bad["error"].endswith("[vehicle] torus `r2` must be > r1 = 0.2, got 0.1")
    assert all(bad[k] is None for k in FIGURES if k not in ("success", "error"))
    for r in res.rows:
        if r is bad:
            continue
        r1, r2 = r["vehicle.r1"], r["vehicle.r2"]
        assert r["success"] and r["error"] == ""
        assert r["samples"] == 101 and r["t_final"] == pytest.approx(T_END, abs=1e-12)
        assert r["final_heading"] == pytest.approx(yaw_heading(r1, r2, 0.7, 0.1), abs=1e-8)
        assert r["final_z"] == pytest.approx(r1 + r2, abs=1e-10)
        assert r["max_tilt"] < 1e-8 and r["max_slip"] < 1e-6 and r["max_closure_residual"] < 1e-8
    # the table on disk: same rows, in run order, every column
    disk = read_csv(out / "sweep.csv")
    assert list(disk[0]) == res.columns == ["run", "vehicle.r1", "vehicle.r2", *FIGURES]
    assert [int(d["run"]) for d in disk] == list(range(6))
    for d, r in zip(disk, res.rows):
        for k in res.columns:
            if isinstance(r[k], float):
                assert float(d[k]) == r[k]
            else:
                assert d[k] == ("" if r[k] is None else str(r[k]))
    assert (out / "sweep.png").stat().st_size > 0


@pytest.mark.compile
@pytest.mark.subprocess
def test_row_equals_running_the_scenario_directly(tmp_path):
    case = short(tmp_path, "vehicle_case1_flat.toml")
    res = run_sweep(case, {"vehicle.r1": np.array([0.04, 0.06]), "inputs.theta2_dot": [0.2, 0.3]}, workers=2)
    row = next(r for r in res.rows if r["vehicle.r1"] == 0.06 and r["inputs.theta2_dot"] == 0.3)
    # the same scenario as a file of its own, run here with load_scenario and audited here
    (tmp_path / "direct").mkdir()
    direct = short(tmp_path / "direct", "vehicle_case1_flat.toml", vehicle={"r1": 0.06}, inputs={"theta2_dot": 0.3})
    traj = load_scenario(direct).run()
    audit = traj.audit()
    fwd = traj.platform_R[-1][:, 1]
    expect = {"samples": len(traj.t), "t_final": traj.t[-1], "steps": traj.stats["steps"],
              "max_slip": max(w["relative_slip"] for w in audit.per_wheel().values()),
              "max_slip_speed": float(np.max(audit.slip_speed)),
              "max_tilt": float(np.max(np.abs([traj.signal("delta1"), traj.signal("delta2")]))),
              "max_closure_residual": float(np.max(np.abs(traj.closure))),
              "final_x": traj.signal("x")[-1], "final_y": traj.signal("y")[-1], "final_z": traj.signal("z")[-1],
              "final_heading": math.atan2(fwd[1], fwd[0])}
    for k, v in expect.items():
        assert row[k] == pytest.approx(v, rel=1e-9, abs=1e-15), k
    assert row["final_heading"] == pytest.approx(yaw_heading(0.06, 0.25, 0.7, 0.3), abs=1e-8)


@pytest.mark.subprocess
def test_run_that_stops_early_records_error_and_partial_figures(tmp_path):
    # the flat wheel rolls on a circle of radius 0.6 m through the origin at 0.3 m/s: inside a
    # 0.7 m square for 0.5 s, but after 3 s (0.9 m of arc, a chord of 0.82 m) it has left it
    wheel = short(tmp_path, "wheel_flat.toml", terrain={"domain": [[-0.35, 0.35], [-0.35, 0.35]]})
    res = run_sweep(wheel, ["simulation.t_end=0.5,3.0"], workers=1)
    ok, stopped = res.rows
    assert ok["success"] and ok["samples"] == 51
    assert ok["max_tilt"] < 1e-8 and ok["final_z"] == pytest.approx(0.3, abs=1e-9)  # upright, r1 + r2 up
    assert not stopped["success"] and "terrain" in stopped["error"] and "\n" not in stopped["error"]
    assert 0.5 < stopped["t_final"] < 3.0 and stopped["samples"] == round(stopped["t_final"] / 0.01) + 1
    assert stopped["max_slip"] < 1e-6 and stopped["final_x"] is not None


@pytest.mark.compile
@pytest.mark.subprocess
def test_cli_terrain_files_are_swept(tmp_path):
    wheel = short(tmp_path, "wheel_flat.toml")
    x = y = np.linspace(-2.0, 2.0, 21)
    dems = []
    for h in (0.0, 0.2):
        dems.append(tmp_path / f"level{h}.npz")
        np.savez(dems[-1], x=x, y=y, z=np.full((21, 21), h))
    out = tmp_path / "o"
    proc = run_cli("sweep", wheel.name, "--terrain", dems[0].name, dems[1].name, "--out", out,
                   "--workers", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and "(2 runs, 0 failed)" in proc.stdout
    rows = read_csv(out / "sweep.csv")
    assert [r["terrain.file"] for r in rows] == [dems[0].name, dems[1].name]
    for r, h in zip(rows, (0.0, 0.2)):
        # on level ground at height h the upright wheel's centre is r1 + r2 = 0.3 m above it
        assert r["success"] == "True" and float(r["final_z"]) == pytest.approx(h + 0.3, abs=1e-8)
    assert (out / "sweep.png").is_file()


# --------------------------------------------------------------------------------------------
# Dask gives the same table
# --------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
def test_dask_gives_the_same_table(case1, tmp_path):
    from distributed import LocalCluster
    sets = ["vehicle.r1=0.04,0.2", "inputs.theta2_dot=0.2,0.3", "vehicle.r2=0.1,0.25"]
    local = run_sweep(case1, sets, workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = run_sweep(case1, sets, scheduler=cluster.scheduler_address, out=tmp_path / "dask")
    assert len(remote.rows) == len(local.rows) == 8 and len(local.failed) == 2  # r1 = 0.2 > r2 = 0.1
    for a, b in zip(local.rows, remote.rows):
        for k in local.columns:
            if k == "wall_time":
                continue
            if isinstance(a[k], float):
                assert b[k] == pytest.approx(a[k], rel=1e-12, abs=1e-15), k
            else:
                assert b[k] == a[k], k
    assert len(read_csv(tmp_path / "dask" / "sweep.csv")) == 8


def test_unreachable_scheduler_is_a_clear_error(case1, tmp_path, monkeypatch):
    monkeypatch.setattr("wmr_casadi.apps.sweep.DASK_CONNECT_TIMEOUT", 1.0)
    with pytest.raises(InputError, match="^--scheduler 'tcp://127.0.0.1:1': cannot connect to a Dask scheduler"):
        Sweep(case1, ["vehicle.r1=0.04"]).run(tmp_path / "o", scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# interruption keeps the finished rows
# --------------------------------------------------------------------------------------------

@pytest.mark.compile
@pytest.mark.subprocess
def test_interrupted_sweep_keeps_finished_rows(case1, tmp_path):
    out = tmp_path / "o"

    def stop_after_two(row, result):
        if len(result.rows) == 2:
            raise KeyboardInterrupt  # as Ctrl-C would, in the parent, between two rows

    res = run_sweep(case1, ["vehicle.r1=0.03,0.04,0.05", "inputs.theta2_dot=0.2,0.3"], out=out, workers=1,
                    on_row=stop_after_two)
    assert res.interrupted and res.n_runs == 6 and len(res.rows) == 2
    disk = read_csv(out / "sweep.csv")
    assert [int(d["run"]) for d in disk] == [r["run"] for r in res.rows]
    for d, r in zip(disk, res.rows):
        assert d["success"] == "True" and float(d["final_heading"]) == pytest.approx(
            yaw_heading(r["vehicle.r1"], 0.25, 0.7, r["inputs.theta2_dot"]), abs=1e-8)


@pytest.mark.subprocess
def test_ctrl_c_stops_the_cli_cleanly(tmp_path):
    wheel = short(tmp_path, "wheel_flat.toml")
    out = tmp_path / "o"
    values = ",".join(f"{0.4 + 0.02 * k:.2f}" for k in range(40))
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "sweep", wheel, "--set",
                             f"simulation.t_end={values}", "--out", out, "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        for _ in range(1200):  # wait for the first finished row (at most a minute)
            # rows are flushed as they finish into the folder's temporary sibling, moved in at the end
            if any(len(f.read_text().splitlines()) >= 2 for f in tmp_path.glob(".o.*.tmp/sweep.csv")):
                break
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group, workers included
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wmr: error: interrupted: kept the "), stderr
    rows = read_csv(out / "sweep.csv")
    assert 1 <= len(rows) < 40 and f"kept the {len(rows)} of 40 runs" in lines[0]
    for r in rows:
        assert r["success"] == "True" and int(r["samples"]) == round(float(r["simulation.t_end"]) / 0.01) + 1
