"""Progress lines: shown only on a terminal, silenced by quiet; the chunked integration they need.

No timing assertions: the delay and interval are set to zero (every update is
written) or to a value no test can reach (nothing is written).  Chunked and
one-call integrations are compared as in ``tests/test_wheel.py``: each step's
local error is about one unit ``atol + rtol * |y|``, so on these neutrally
stable motions the two runs differ by at most the sum of their steps in units
of ``atol + rtol * max|y|`` (the largest state sets the scale, as errors pass
between coupled states).
"""
from __future__ import annotations

import dataclasses
import io
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import wmr_casadi.progress as progress_mod
from wmr_casadi.apps.cli import main
from wmr_casadi.progress import Progress, as_progress
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle, steering_for_rates
from wmr_casadi.simulation.vehicle import VehicleSimulator
from wmr_casadi.simulation.wheel import WheelSimulator
from helpers import tolerance_units

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
LINE = re.compile(r"t = ([0-9.e+-]+) / ([0-9.e+-]+) s \((\d+)%\), (\d+) integrator steps")


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def shown(stream) -> list:
    """The successive contents of the progress line."""
    return [part for part in re.split(r"[\r\n]", stream.getvalue()) if part.strip()]


# ------------------------------------------------------------------ the reporter alone
def test_reporter_writes_one_updating_line_on_a_tty():
    s = FakeTTY()
    p = Progress("job", stream=s, delay=0, interval=0)
    assert p.enabled
    p.start("phase")
    p.update("step 1")
    p.update("step 2 of many")
    p.update("step 3")
    p.finish()
    text = s.getvalue()
    assert text.startswith("\r") and text.endswith("\n") and text.count("\n") == 1
    lines = shown(s)
    assert [ln.split(" [")[0] for ln in lines] == ["job: phase: step 1", "job: phase: step 2 of many",
                                                  "job: phase: step 3", "job: phase: step 3"]
    # a shorter line blanks what is left of the longer one before it
    assert len(lines[2]) >= len(lines[1])


@pytest.mark.parametrize("kw", [dict(stream="plain"), dict(stream="tty", quiet=True),
                                dict(stream="tty", enabled=False), dict(stream="tty", delay=1e9)])
def test_reporter_silent(kw):
    s = FakeTTY() if kw.pop("stream") == "tty" else io.StringIO()
    p = Progress(stream=s, interval=0, **{"delay": 0, **kw})
    p.start("x")
    for k in range(5):
        p.update(f"update {k}")
    p.finish()
    assert s.getvalue() == ""


def test_reporter_throttles_by_interval():
    s = FakeTTY()
    p = Progress(stream=s, delay=0, interval=1e9)
    for k in range(5):
        p.update(f"update {k}")
    p.finish()
    # the first update, then (at finish) the last one
    assert [ln.split(" [")[0] for ln in shown(s)] == ["update 0", "update 4"]


def test_as_progress():
    assert as_progress(None) is None and as_progress(False) is None
    assert isinstance(as_progress(True), Progress)
    p = Progress()
    assert as_progress(p) is p
    with pytest.raises(TypeError, match="progress"):
        as_progress("yes")


# ------------------------------------------------------------------ simulation
@pytest.fixture(scope="module")
def bumps_wheel():
    return WheelSimulator(Torus(0.05, 0.25), DEMTerrain.from_file(PROBLEMS / "bumps.npz"), omega=[1.0, 0.0, 0.5])


@pytest.mark.compile
def test_wheel_progress_reports_time_and_steps(bumps_wheel):
    s = FakeTTY()
    tr = bumps_wheel.simulate(t_end=4.0, dt_out=0.01, progress=Progress(stream=s, delay=0, interval=0))
    lines = [LINE.search(ln) for ln in shown(s)]
    assert len(lines) >= 3 and all(lines), shown(s)                  # chunks, then the last line again
    t_shown = np.array([float(m.group(1)) for m in lines[:-1]])
    assert np.all(np.diff(t_shown) > 0) and t_shown[-1] == 4.0
    # every reported time is an output sample (chunks end on the grid): 4 significant digits
    np.testing.assert_allclose(t_shown, np.round(t_shown / 0.01) * 0.01, rtol=5e-4)
    assert all(float(m.group(2)) == 4.0 for m in lines)
    percent = [int(m.group(3)) for m in lines[:-1]]
    assert np.all(np.abs(np.array(percent) - 25 * t_shown) <= 0.5 + 1e-9)   # t / 4 s in percent
    steps = [int(m.group(4)) for m in lines]
    assert all(b > a for a, b in zip(steps[:-2], steps[1:-1]))       # summed over the chunks
    assert steps[-1] == tr.stats["steps"] and lines[-1].group(1) == "4"


@pytest.mark.compile
def test_wheel_chunked_equals_one_call(bumps_wheel):
    one = bumps_wheel.simulate(t_end=4.0, dt_out=0.01)
    chunked = bumps_wheel.simulate(t_end=4.0, dt_out=0.01, progress=Progress(stream=FakeTTY(), delay=1e9))
    assert chunked.stats["steps"] > 0
    err = tolerance_units(one.contact_coords[:, 0], chunked.contact_coords[:, 0], bumps_wheel.options)
    assert 0 < err <= one.stats["steps"] + chunked.stats["steps"]
    # progress off (no terminal): the one-call path, bit for bit
    quiet = bumps_wheel.simulate(t_end=4.0, dt_out=0.01, progress=Progress(stream=io.StringIO()))
    assert np.array_equal(quiet.contact_coords, one.contact_coords)
    assert quiet.stats["steps"] == one.stats["steps"]


@pytest.mark.compile
def test_vehicle_chunked_equals_one_call():
    veh = Vehicle(FlatTerrain())
    pl = veh.place(0.0, 0.5, math.pi / 2, steering_for_rates(0.7, 0.1, 1.0, 1.5))
    sim = VehicleSimulator(veh, [0.7, 0.1, 0.0])
    one = sim.simulate(pl, 5.0, 0.01)
    s = FakeTTY()
    chunked = sim.simulate(pl, 5.0, 0.01, progress=Progress(stream=s, delay=0, interval=0))
    states = lambda tr: np.concatenate([tr.contact_coords.reshape(len(tr.t), -1), tr.joints], 1)  # noqa: E731
    err = tolerance_units(states(one), states(chunked), sim.options)
    assert err <= one.stats["steps"] + chunked.stats["steps"]
    last = LINE.search(shown(s)[-1])
    assert last and float(last.group(1)) == 5.0 and int(last.group(4)) == chunked.stats["steps"]


# ------------------------------------------------------------------ planning
@pytest.mark.slow
@pytest.mark.compile
def test_planner_reports_every_ipopt_iteration():
    scen = load_scenario(PROBLEMS / "plan_flat_side.toml")
    scen.settings = dataclasses.replace(scen.settings, intervals=8)
    veh = scen.vehicle()
    planner = scen.planner(veh)
    pl = veh.place(**scen.initial)
    s = FakeTTY()
    plan = planner.solve(pl, progress=Progress(stream=s, delay=0, interval=0))
    its = [ln for ln in shown(s) if "IPOPT iteration" in ln]
    solves = sum(1 for ln in its if "IPOPT iteration 0 " in ln)
    # each solve reports iterations 0..iter_count, and its last line once more at finish
    assert len(its) == plan.iterations + 2 * solves, its[-3:]
    assert solves >= 1
    assert any(LINE.search(ln) for ln in shown(s))                   # the re-simulation
    # not a terminal: nothing, and the same plan
    s2 = io.StringIO()
    plan2 = planner.solve(pl, progress=Progress(stream=s2, delay=0, interval=0))
    assert s2.getvalue() == "" and plan2.iterations == plan.iterations
    np.testing.assert_array_equal(plan2.inputs, plan.inputs)


# ------------------------------------------------------------------ command line
@pytest.mark.parametrize("quiet", [False, True])
def test_cli_simulate_quiet(tmp_path, monkeypatch, capsys, quiet):
    monkeypatch.setattr(progress_mod, "DELAY", 0.0)
    monkeypatch.setattr(progress_mod, "INTERVAL", 0.0)
    err = FakeTTY()
    monkeypatch.setattr(sys, "stderr", err)
    args = ["simulate", str(PROBLEMS / "wheel_flat.toml"), "--out", str(tmp_path / "out")]
    assert main(args + (["--quiet"] if quiet else [])) == 0
    if quiet:
        assert err.getvalue() == ""
    else:
        last = LINE.search(shown(err)[-1])
        assert shown(err)[-1].startswith("wmr simulate: simulating: ")
        assert last and float(last.group(1)) == 10.0
    assert "completed" in capsys.readouterr().out
