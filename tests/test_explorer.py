"""The live explorer, driven through its widgets' own value API: a slider's new value re-simulates, and the
final pose is VehicleSimulator's with the same inputs, pose and duration; a run that stops early shows its
message and draws the motion up to the stop; one that cannot start shows its error and keeps the last motion.
Its redraw time is measured by benchmarks/explorer.py, not here.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly")
pytest.importorskip("ipywidgets")

from wmr_casadi import Vehicle, VehicleSimulator, load_scenario  # noqa: E402
from wmr_casadi.apps.explorer import Explorer  # noqa: E402
from wmr_casadi.errors import InputError, InputTypeError  # noqa: E402
from helpers import write_toml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


@pytest.fixture(scope="module")
def case3(tmp_path_factory):
    """Paper case 3 cut to 3 s."""
    data = tomllib.loads((PROBLEMS / "vehicle_case3_bumps.toml").read_text())
    data["terrain"]["file"] = str(PROBLEMS / "bumps.npz")
    data["simulation"]["t_end"] = 3.0
    return load_scenario(write_toml(tmp_path_factory.mktemp("ex") / "case3.toml", data))


def reference(scen, inputs, x, y, heading, t_end, phi3=0.0):
    veh = Vehicle(scen.terrain, scen.params.description(scen.vehicle_kind))
    placement = veh.place(x=x, y=y, heading=heading, phi3=phi3)
    return VehicleSimulator(veh, inputs, scen.options).simulate(placement, t_end, scen.dt_out)


@pytest.mark.compile
def test_a_slider_value_re_simulates_as_the_simulator_does(case3):
    ex = Explorer(case3, tilt_limit=0.05)
    assert set(ex.sliders) == {"theta1_dot", "theta2_dot", "phi3_dot", "x", "y", "heading", "phi3", "delta1", "delta2",
                               "t_end"}
    first = ex.trajectory
    ref = reference(case3, [0.5, 0.4, 0.0], 0.0, 0.5, math.pi / 2, 3.0)
    assert np.array_equal(first.platform_p[-1], ref.platform_p[-1])
    ex.sliders["theta2_dot"].value = 0.45
    ref = reference(case3, [0.5, 0.45, 0.0], 0.0, 0.5, math.pi / 2, 3.0)
    assert ex.trajectory is not first
    assert np.array_equal(ex.trajectory.platform_p[-1], ref.platform_p[-1])
    assert np.array_equal(ex.trajectory.joints[-1], ref.joints[-1])
    assert not np.allclose(first.platform_p[-1], ref.platform_p[-1], atol=1e-6)   # the change did move it
    # the pose and the duration (several sliders at once: one run)
    with ex.hold():
        ex.sliders["x"].value = 0.3
        ex.sliders["heading"].value = 1.5
        ex.sliders["phi3"].value = 0.05
        ex.sliders["t_end"].value = 2.0
    ref = reference(case3, [0.5, 0.45, 0.0], 0.3, 0.5, 1.5, 2.0, phi3=0.05)
    assert ex.trajectory.t[-1] == pytest.approx(2.0)
    assert np.array_equal(ex.trajectory.platform_p[-1], ref.platform_p[-1])
    # what is drawn is this run: its final time, its P path
    P = [d for d in ex.figure.data if d.name == "P"][0]
    assert np.array_equal(np.stack([P.x, P.y, P.z], -1), ex.trajectory.platform_p)
    tilts = ex.tilt_figure.data
    assert np.array_equal(tilts[0].y, ex.trajectory.joints[:, ex.trajectory.layout.joint_columns("tilt")[0]])
    assert f"largest |tilt| {ex.trajectory.max_tilt():.4g} rad" in ex.message
    assert ex.message.startswith("completed") and ("within" in ex.message or "beyond" in ex.message)
    # the widget draws the same figure (plotly's mime type in its Output)
    shown = ex._scene.outputs[0]["data"]["application/vnd.plotly.v1+json"]
    assert [d["name"] for d in shown["data"]] == [d.name for d in ex.figure.data]
    # the scenario the sliders set, for the planner or another run
    scen = ex.scenario()
    assert scen.initial["x"] == 0.3 and scen.initial["phi3"] == 0.05 and scen.t_end == 2.0
    assert scen.inputs[1].value == (0.45,)


@pytest.mark.compile
def test_table_inputs_get_a_slider_per_knot(case3):
    import dataclasses
    from wmr_casadi.models.signals import Signal
    table = Signal("table", (0.4, 0.5, 0.3), (0.0, 1.0, 2.0))
    scen = dataclasses.replace(case3, inputs=[Signal("constant", (0.5,)), table, Signal("constant", (0.0,))],
                               t_end=2.0)
    ex = Explorer(scen)
    assert {"theta2_dot[0]", "theta2_dot[1]", "theta2_dot[2]"} <= set(ex.sliders)
    assert ex.sliders["theta2_dot[1]"].description == "theta2_dot @ 1 s"
    ex.sliders["theta2_dot[1]"].value = 0.42
    ref = reference(case3, [0.5, {"t": [0.0, 1.0, 2.0], "value": [0.4, 0.42, 0.3]}, 0.0], 0.0, 0.5, math.pi / 2, 2.0)
    assert np.array_equal(ex.trajectory.platform_p[-1], ref.platform_p[-1])


@pytest.mark.compile
def test_a_run_that_stops_shows_its_message_and_an_error_keeps_the_last_motion(case3):
    ex = Explorer(case3)
    # from y = 4.8 the front wheel (1 m ahead of P) leaves the terrain (y <= 6) within 3 s
    ex.sliders["y"].value = 4.8
    traj = ex.trajectory
    assert not traj.success and traj.status == "domain"
    assert traj.message in ex.message and ex.message.startswith("stopped at t = ")
    assert "wheel 3" in ex._status.value
    P = [d for d in ex.figure.data if d.name == "P"][0]
    assert np.array_equal(np.asarray(P.y), traj.platform_p[:, 1])         # drawn up to the stop
    # from y = 5.5 the vehicle cannot be placed: the error, and the last motion still drawn
    ex.sliders["y"].value = 5.5
    assert ex.message.startswith("error: ") and "off the terrain" in ex.message
    assert "the last motion is still drawn" in ex.message
    assert ex.trajectory is traj
    assert np.array_equal(np.asarray([d for d in ex.figure.data if d.name == "P"][0].y), traj.platform_p[:, 1])


def test_bad_scenarios_and_values_are_named():
    with pytest.raises(InputTypeError, match="Explorer needs a vehicle simulation scenario"):
        Explorer(load_scenario(PROBLEMS / "wheel_flat.toml"))
    with pytest.raises(InputError, match="`tilt_limit` must be a positive number"):
        Explorer(PROBLEMS / "vehicle_case1_flat.toml", tilt_limit=-1.0)
