"""`wmr plan` says when its first plan compiles the planner's model (issue 21, item 4): the planning
block of a spline terrain is compiled once per vehicle and obstacle structure and cached; whether a
plan will compile is known before the build, from the cache alone."""
from __future__ import annotations

from pathlib import Path

from wmr_casadi import FlatTerrain, Vehicle
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.planning import collocation
from wmr_casadi.planning.collocation import COMPILE_TIME_FILE, compile_needed

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_a_cold_cache_means_a_compile_and_a_cached_block_does_not(tmp_path, monkeypatch):
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path / "jit"))   # never the real cache
    monkeypatch.delenv("WMR_JIT", raising=False)
    veh = Vehicle(DEMTerrain.from_file(PROBLEMS / "bumps.npz"))
    if not collocation.jit.jit_enabled():   # no compiler here: nothing is ever compiled
        assert compile_needed(veh, 3, 4) is None
        return
    assert compile_needed(veh, 3, 4) == 60.0                 # no compile timed yet: about a minute
    folder = collocation.jit.cache_dir() / "planner"
    folder.mkdir(parents=True)
    (folder / COMPILE_TIME_FILE).write_text("41.5")
    assert compile_needed(veh, 3, 4) == 41.5                 # the last compile's time
    entry = collocation.cache_entry(veh, 3, 4, ())
    entry.write_bytes(b"")
    assert compile_needed(veh, 3, 4) is None                 # cached: no compile
    assert compile_needed(veh, 3, 4, (("disc",),)) == 41.5   # another obstacle structure is another block


def test_an_analytic_terrain_compiles_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path / "jit"))   # never the real cache
    assert compile_needed(Vehicle(FlatTerrain()), 3, 4) is None
