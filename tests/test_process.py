"""What a command process loads and builds: `wmr simulate --no-figures` imports neither matplotlib, nor the
planner, nor rasterio, nor plotly; the package facade loads its names on first use and still exports the same ones;
`wmr sweep` draws each run's figures only when asked (`--figures`); a compiled model in the cache is loaded
without building its graph (`jit.compiled_on_demand`), and gives the run that built it, bit for bit.

No test here is timed (the command's time is measured by `benchmarks/command.py`).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import casadi as ca
import pytest

from helpers import run_cli, write_toml
from wmr_casadi.apps.outputs import MANIFEST
from wmr_casadi.simulation import jit

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

#: The facade's names before it became lazy (the list of wmr_casadi/__init__.py at commit a33740d).
FACADE = ["WmrError", "InputError", "InputTypeError", "PlacementError", "SimulationError",
          "Surface", "Torus", "Terrain", "BicubicPatch", "DEMTerrain", "ExpressionTerrain", "FlatTerrain",
          "InclinedPlane", "RampTerrain", "read_grid", "read_dem", "write_grid", "generate_terrain",
          "Trajectory", "audit_poses", "VehicleDescription", "Wheel", "DESIGNS", "design",
          "Placement", "Vehicle", "VehicleParams", "steering_for_rates", "IntegratorOptions",
          "VehicleSimulator", "simulate_vehicle", "WheelSimulator", "simulate_wheel",
          "Plan", "Planner", "plan_motion", "Goal", "Limits", "PlannerSettings",
          "load_scenario", "scenario_from_dict", "compare_designs", "run_sweep"]

#: Where each name is defined (the imports of the eager facade).
DEFINED_IN = {
    "wmr_casadi.errors": ["InputError", "InputTypeError", "PlacementError", "SimulationError", "WmrError"],
    "wmr_casadi.geometry.surfaces": ["Surface", "Torus"],
    "wmr_casadi.geometry.terrain": ["BicubicPatch", "FlatTerrain", "InclinedPlane", "RampTerrain", "Terrain"],
    "wmr_casadi.geometry.dem": ["DEMTerrain"],
    "wmr_casadi.geometry.expressions": ["ExpressionTerrain"],
    "wmr_casadi.grids.files": ["read_dem", "read_grid", "write_grid"],
    "wmr_casadi.grids.generate": ["generate_terrain"],
    "wmr_casadi.results.audit": ["audit_poses"],
    "wmr_casadi.results.trajectory": ["Trajectory"],
    "wmr_casadi.models.description": ["VehicleDescription", "Wheel"],
    "wmr_casadi.models.designs": ["DESIGNS", "design"],
    "wmr_casadi.models.vehicle": ["Placement", "Vehicle", "VehicleParams", "steering_for_rates"],
    "wmr_casadi.simulation.integrators": ["IntegratorOptions"],
    "wmr_casadi.simulation.vehicle": ["VehicleSimulator", "simulate_vehicle"],
    "wmr_casadi.simulation.wheel": ["WheelSimulator", "simulate_wheel"],
    "wmr_casadi.planning.plan": ["Plan"],
    "wmr_casadi.planning.planner": ["Planner", "plan_motion"],
    "wmr_casadi.planning.settings": ["Goal", "Limits", "PlannerSettings"],
    "wmr_casadi.scenarios.loader": ["load_scenario", "scenario_from_dict"],
    "wmr_casadi.apps.compare": ["compare_designs"],
    "wmr_casadi.apps.sweep": ["run_sweep"],
}

#: Modules a `wmr simulate --no-figures` process must not load (prefixes).
NOT_LOADED = ("matplotlib", "wmr_casadi.planning", "wmr_casadi.viz", "rasterio", "scipy", "distributed",
              "wmr_casadi.apps.sweep", "wmr_casadi.apps.compare", "wmr_casadi.scenarios.plan", "plotly", "ipywidgets",
              "wmr_casadi.apps.view", "wmr_casadi.apps.explorer", "wmr_casadi.results.views")

# runs the command as `python -m wmr_casadi.apps.cli ARGS` does, then lists what the process loaded
COMMAND_PROBE = """
import json, runpy, sys
sys.argv = ["wmr", *json.loads(sys.argv[1])]
try:
    runpy.run_module("wmr_casadi.apps.cli", run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def run_python(code: str, *args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=300, env=dict(os.environ, MPLBACKEND="Agg"))
    assert proc.returncode == 0, proc.stderr
    return proc


def loaded_by(*argv) -> dict:
    return json.loads(run_python(COMMAND_PROBE, json.dumps([str(a) for a in argv])).stdout.splitlines()[-1])


@pytest.mark.compile
@pytest.mark.subprocess
def test_simulate_without_figures_loads_no_matplotlib_planner_or_rasterio(tmp_path):
    out = tmp_path / "o"
    probe = loaded_by("simulate", PROBLEMS / "vehicle_case3_bumps.toml", "--no-figures", "--out", out, "--quiet")
    assert probe["code"] == 0
    unwanted = [m for m in probe["modules"] if m.startswith(NOT_LOADED)]
    assert unwanted == []
    assert "wmr_casadi.simulation.vehicle" in probe["modules"]  # the probe did see the command's modules
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "path.geojson", "trajectory.npz"]


@pytest.mark.subprocess
def test_a_planning_file_given_to_simulate_is_refused_as_before(tmp_path):
    # reading a planning file imports the planner (its [planner] section is checked with it)
    probe = loaded_by("simulate", PROBLEMS / "plan_flat_side.toml", "--out", tmp_path / "o", "--quiet")
    assert probe["code"] == 1 and "wmr_casadi.planning.planner" in probe["modules"]


@pytest.mark.subprocess
def test_import_of_the_package_loads_no_layer_and_names_load_on_use():
    code = """
import json, sys
import wmr_casadi
before = sorted(m for m in sys.modules if m.startswith("wmr_casadi."))
planner = wmr_casadi.Planner
from wmr_casadi.planning.planner import Planner
print(json.dumps({"before": before, "same": planner is Planner, "cached": "Planner" in vars(wmr_casadi),
                  "layer": wmr_casadi.simulation.__name__}))
"""
    out = json.loads(run_python(code).stdout.splitlines()[-1])
    assert out == {"before": [], "same": True, "cached": True, "layer": "wmr_casadi.simulation"}


def test_facade_exports_the_same_names_as_before():
    import importlib

    import wmr_casadi
    assert wmr_casadi.__all__ == FACADE
    assert sorted(n for names in DEFINED_IN.values() for n in names) == sorted(FACADE)
    for module, names in DEFINED_IN.items():
        mod = importlib.import_module(module)
        for name in names:
            assert getattr(wmr_casadi, name) is getattr(mod, name), name
    assert set(FACADE) <= set(dir(wmr_casadi))
    star: dict = {}
    exec("from wmr_casadi import *", star)
    assert set(star) - {"__builtins__"} == set(FACADE)
    with pytest.raises(AttributeError, match="no_such_name"):
        wmr_casadi.no_such_name  # noqa: B018
    assert not hasattr(wmr_casadi, "_private")


def _short_case1(tmp_path: Path) -> Path:
    data = tomllib.loads((PROBLEMS / "vehicle_case1_flat.toml").read_text())
    data["simulation"]["t_end"] = 0.5
    return write_toml(tmp_path / "case1.toml", data)


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
def test_sweep_draws_each_runs_figures_only_with_figures(tmp_path):
    from wmr_casadi.viz.plots import VEHICLE_FIGURES  # the figures `wmr simulate` writes of a vehicle run
    scen, out = _short_case1(tmp_path), tmp_path / "o"
    proc = run_cli("sweep", scen, "--set", "vehicle.r1=0.04,0.05", "--workers", "1", "--out", out, "--figures")
    assert proc.returncode == 0, proc.stderr
    expected = {"sweep.csv", "sweep.png"} | {f"run{i}_{name}.png" for i in (0, 1) for name in VEHICLE_FIGURES}
    assert {p.name for p in out.iterdir()} == expected | {MANIFEST}
    for name in expected - {"sweep.csv"}:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "each run's figures" in proc.stdout
    # without --figures: the table and its figure only, and the run figures of before are removed
    proc = run_cli("sweep", scen, "--set", "vehicle.r1=0.04,0.05", "--workers", "1", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in out.iterdir()} == {"sweep.csv", "sweep.png", MANIFEST}


def test_sweep_figures_need_an_output_folder(tmp_path):
    from wmr_casadi.apps.sweep import Sweep
    from wmr_casadi.errors import InputError
    with pytest.raises(InputError, match="figures.*out"):
        Sweep(_short_case1(tmp_path), ["vehicle.r1=0.04"]).run(figures=True)


# the compiled model found in the cache without building it ------------------------------------

def _probe(expr):
    x = ca.SX.sym("x", 2)
    return x, ca.Function("od_probe", [x], [expr(x)])


@pytest.mark.compile
def test_compiled_on_demand_builds_only_when_the_cache_lacks_the_library(tmp_path, monkeypatch):
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path))
    monkeypatch.setattr(jit, "_loaded", {})  # as in a new process
    built = []

    def build_of(expr):
        def build():
            built.append(expr)
            x, f = _probe(expr)
            return [ca.Function("od_probe", [x], [expr(x)], {"cse": True})]
        return build

    sin = lambda x: ca.sin(x[0]) * x[1]  # noqa: E731
    (g,), lib = jit.compiled_on_demand(["od_probe"], [_probe(sin)[1]], build_of(sin), "odprobe")
    if lib is None:
        pytest.skip(f"no compiled code here: {jit.LAST_FALLBACK}")
    assert built == [sin] and g.is_a("External") and float(g([1.0, 2.0])) == math.sin(1.0) * 2.0
    monkeypatch.setattr(jit, "_loaded", {})
    (h,), again = jit.compiled_on_demand(["od_probe"], [_probe(sin)[1]], build_of(sin), "odprobe")
    assert built == [sin] and again == lib and float(h([1.0, 2.0])) == math.sin(1.0) * 2.0
    # another graph, or another context, is another library
    cos = lambda x: ca.cos(x[0]) * x[1]  # noqa: E731
    (k,), other = jit.compiled_on_demand(["od_probe"], [_probe(cos)[1]], build_of(cos), "odprobe")
    assert built == [sin, cos] and other != lib and float(k([1.0, 2.0])) == math.cos(1.0) * 2.0
    jit.compiled_on_demand(["od_probe"], [_probe(sin)[1]], build_of(sin), "odprobe", context="other sizes")
    assert built == [sin, cos, sin]


# a damaged library is found between two processes, as a user meets it: a library loaded in this
# process and then truncated would kill it (a bus error), as loading a truncated one would
ON_DEMAND_PROBE = """
import json, warnings
import casadi as ca
from wmr_casadi.apps.outputs import MANIFEST
from wmr_casadi.simulation import jit
x = ca.SX.sym("x", 2)
f = ca.Function("od_probe", [x], [x[0] * x[1] + 1.0])
built = []
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    (g,), lib = jit.compiled_on_demand(["od_probe"], [f], lambda: built.append(1) or [f], "odprobe")
print(json.dumps({"lib": lib, "value": float(g([2.0, 3.0])), "built": len(built), "stats": jit.STATS,
                  "warnings": [str(w.message) for w in caught if w.category is jit.CacheWarning]}))
"""


@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.needs_compiler
def test_a_damaged_library_found_by_the_index_is_rebuilt(tmp_path):
    env = dict(os.environ, WMR_JIT_CACHE=str(tmp_path / "cache"), WMR_JIT="1")
    script = tmp_path / "probe.py"  # a file: compiled_on_demand knows `build` by its source file
    script.write_text(ON_DEMAND_PROBE)

    def probe():
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr  # a bus error would be -7 (SIGBUS)
        return json.loads(proc.stdout.splitlines()[-1])

    first = probe()
    assert first["built"] == 1 and first["stats"]["built"] == 1 and first["value"] == 7.0
    assert probe()["built"] == 0  # found by the index: not built
    lib = Path(first["lib"])
    data = lib.read_bytes()
    lib.write_bytes(data[:len(data) // 3])
    second = probe()
    assert second["built"] == 1 and second["stats"]["rebuilt"] == 1 and second["value"] == 7.0
    assert len(second["warnings"]) == 1 and "damaged" in second["warnings"][0]
    assert second["lib"] == str(lib) and lib.read_bytes() == data


RUN_HASH = """
import hashlib, json, sys
import numpy as np
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.apps.outputs import MANIFEST
from wmr_casadi.simulation import jit
traj = load_scenario(sys.argv[1]).run()
h = hashlib.sha256()
for name in ("t", "contact_coords", "joints", "slip_speed", "kmin", "closure", "platform_p", "wheel_R"):
    h.update(np.ascontiguousarray(getattr(traj, name)).tobytes())
print(json.dumps({"hash": h.hexdigest(), "stats": jit.STATS, "samples": len(traj.t)}))
"""


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.needs_compiler
def test_a_run_from_the_cache_is_bitwise_the_run_that_built_it(tmp_path):
    data = tomllib.loads((PROBLEMS / "vehicle_case3_bumps.toml").read_text())
    data["simulation"]["t_end"] = 1.0
    data["terrain"]["file"] = str(PROBLEMS / data["terrain"]["file"])
    scen = write_toml(tmp_path / "case3.toml", data)
    env = dict(os.environ, WMR_JIT_CACHE=str(tmp_path / "cache"), WMR_JIT="1")

    def run():
        proc = subprocess.run([sys.executable, "-c", RUN_HASH, str(scen)], capture_output=True, text=True,
                              env=env, timeout=600)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.splitlines()[-1])

    first, second = run(), run()
    assert first["stats"]["built"] >= 2 and second["stats"]["built"] == 0  # the model and its outputs
    assert first["samples"] == second["samples"] == 101 and first["hash"] == second["hash"]
