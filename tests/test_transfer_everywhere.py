"""Contact transfer wherever the model runs (issue 12, item 4): `wmr compare`, a custom description in a
scenario file, a sweep, and the re-simulation that validates a plan.

One terrain serves them all: flat ground with one stone 5 cm high and 8 cm wide at (1.0, 0.4), in the
track of the right rear wheel (wheel 1, at x = +la = 1 for a vehicle placed at x = 0 heading +y).  A
wheel that crosses it meets it at a second point ahead (onto the stone) and, behind it, the flat ground
at a second point (back down): two transfers of wheel 1, the first onto a point above the ground and
the second onto the flat ground (z = 0).  A track that misses the stone has none.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import dump_toml, slip_away_from_transfers
from wmr_casadi.apps import cli
from wmr_casadi.grids.splines import regular_axis

pytestmark = pytest.mark.slow

STONE = (1.0, 0.4, 0.05, 0.08)        # centre x, y, height, base width (m)
T_END = 2.6                           # s: wheel 1 (from y = -0.1 at 0.3 m/s) is past the stone by then


@pytest.fixture(scope="module")
def stone_file(tmp_path_factory):
    sx, sy, A, w = STONE
    x, y = regular_axis(-1.6, 1.6, 0.01), regular_axis(-0.8, 2.6, 0.01)
    r2 = ((x[:, None] - sx) ** 2 + (y[None, :] - sy) ** 2) * (2 / w) ** 2
    path = tmp_path_factory.mktemp("stone") / "stone.npz"
    np.savez(path, x=x, y=y, z=A * np.clip(1 - r2, 0, None) ** 3)
    return path


def _scenario(stone_file, vehicle=None, inputs=None):
    return {"vehicle": vehicle or {"kind": "3dof"},
            "terrain": {"kind": "dem", "file": stone_file.as_posix(), "degree": 5},
            "inputs": inputs or {"theta1_dot": 1.0, "theta2_dot": 1.0, "phi3_dot": 0.0},
            "initial": {"x": 0.0, "y": 0.4, "heading": math.pi / 2},
            "simulation": {"t_end": T_END, "dt_out": 0.01}}


def _up_and_down(ev):
    """Wheel 1 onto the stone (from the flat ground), then back onto the flat ground behind it."""
    ev = np.asarray(ev)
    assert ev.shape == (2, 8), ev
    assert np.all(ev[:, 1] == 0)
    assert abs(ev[0, 4]) <= 1e-6 and ev[0, 7] > 0.01             # onto the stone, ahead of the contact
    assert ev[1, 4] > 0.01 and abs(ev[1, 7]) <= 1e-6             # down onto the ground behind it
    sx, sy, _, w = STONE
    assert ev[0, 6] < sy < ev[1, 6] and np.all(np.abs(ev[:, [2, 5]] - sx) <= w / 2 + 0.05)


@pytest.mark.compile
def test_wmr_compare_on_a_stone(stone_file, tmp_path, capsys):
    """Every design crosses the stone (the same wheel 1 track); the slip-free ones stay slip-free away from
    the transfers, and compare.json counts the transfers."""
    f = tmp_path / "cmp.toml"
    f.write_text(dump_toml(_scenario(stone_file)))
    assert cli.main(["compare", str(f), "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    data = json.loads((tmp_path / "out" / "compare.json").read_text())["designs"]
    from wmr_casadi import Trajectory
    for name, d in data.items():
        assert d["success"], (name, d["message"])
        traj = Trajectory.from_npz(tmp_path / "out" / f"{name}.npz")
        assert d["transfers"] == len(traj.contact_events) == 2, name
        _up_and_down(traj.contact_events)
    for name in ("torus_tilt", "disk_vla_caster"):
        traj = Trajectory.from_npz(tmp_path / "out" / f"{name}.npz")
        assert data[name]["max_slip_speed"] <= 1e-8, name          # the model's own slip: none
        slip, share = slip_away_from_transfers(traj)
        assert slip <= 1.0 and share > 0.5, (name, slip, share)
    # the locked tilts and the disks on a rigid axle must slip to get over it (issue 10's comparison)
    for name in ("torus_locked", "disk_fixed_axle"):
        assert data[name]["max_slip_speed"] > 1e-3, name


CUSTOM_WHEELS = [
    {"mount": [1.0, -0.5, 0.0], "shape": "disk", "r": 0.3, "axle": "passive"},
    {"mount": [-1.0, -0.5, 0.0], "shape": "disk", "r": 0.3},
    {"mount": [0.0, 1.0, 0.0], "shape": "disk", "r": 0.3, "spin": "passive", "steer": "passive", "trail": 0.15},
]


@pytest.mark.compile
def test_custom_vehicle_file_crosses_the_stone(stone_file, tmp_path, capsys):
    """A `kind = "custom"` description (the VLA with a caster, spelled out wheel by wheel) in `wmr simulate`:
    wheel 1's disk goes onto the stone and back, slip-free away from the transfers."""
    text = dump_toml(_scenario(stone_file, {"kind": "custom"}, {"theta1_dot": 1.0, "theta2_dot": 1.0}))
    for w in CUSTOM_WHEELS:
        text += "\n[[vehicle.wheels]]\n" + dump_toml({"x": w}).split("\n", 1)[1]
    f = tmp_path / "rover.toml"
    f.write_text(text)
    assert cli.main(["simulate", str(f), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "contact transfers: 2 (wheel 1 2" in out
    from wmr_casadi import Trajectory
    traj = Trajectory.from_npz(tmp_path / "out" / "trajectory.npz")
    assert traj.success and traj.joints.shape[1] == len(traj.joint_names)
    assert "s1" in traj.joint_names                                 # the custom axle joint
    _up_and_down(traj.contact_events)
    slip, share = slip_away_from_transfers(traj)
    assert slip <= 1.0 and share > 0.5, (slip, share)


@pytest.mark.compile
@pytest.mark.subprocess
def test_sweep_counts_transfers(stone_file, tmp_path):
    """Two placements: wheel 1's track over the stone (two transfers) and 0.5 m to its left (none)."""
    from helpers import write_toml
    from wmr_casadi.apps.sweep import run_sweep
    f = write_toml(tmp_path / "drive.toml", _scenario(stone_file))
    res = run_sweep(f, ["initial.x=0.0,-0.5"], out=tmp_path / "out", workers=1)
    rows = {r["initial.x"]: r for r in res.rows}
    assert all(r["success"] for r in rows.values()), rows
    assert rows[0.0]["transfers"] == 2 and rows[-0.5]["transfers"] == 0
    import csv
    with open(tmp_path / "out" / "sweep.csv") as fh:
        table = {float(r["initial.x"]): int(r["transfers"]) for r in csv.DictReader(fh)}
    assert table == {0.0: 2, -0.5: 0}


@pytest.mark.compile
def test_a_plan_whose_resimulation_transfers_says_so_and_is_judged_on_that_motion(stone_file):
    """The plan's model has one contact per wheel: across the stone its wheel 1 goes through the stone,
    while the re-simulation climbs onto it and comes down (two transfers).  The summary counts them, and
    the verdict is the limits checked on the re-simulated motion: each limit the re-simulation breaks
    (recomputed here from its joints and its final P) is named, and only those."""
    from wmr_casadi import DEMTerrain, Vehicle
    from wmr_casadi.planning.planner import Planner
    from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
    veh = Vehicle(DEMTerrain.from_file(stone_file, degree=5))
    start = veh.place(0.0, 0.4, math.pi / 2)
    goal, limits = Goal(0.0, 1.4, 0.15), Limits(tilt=0.1)
    # planned on the terrain itself, where the stone is (the default, 'auto', would plan over its closing)
    plan = Planner(veh, goal, limits, PlannerSettings(intervals=8, jit=False, plan_surface="terrain")).solve(start)
    summary = plan.summary_dict()
    assert summary["contact_transfers_simulation"] == 2
    _up_and_down(plan.simulation.contact_events)
    assert "moved a wheel's contact to a second point of the ground 2 times" in plan.message
    traj = plan.simulation
    broken = []
    for k, name in enumerate(traj.joint_names):
        if name.startswith("delta") and np.max(np.abs(traj.joints[:, k])) > limits.tilt * (1 + 1e-9):
            broken.append(f"tilt {name} reaches")
    miss = math.hypot(traj.platform_p[-1, 0] - goal.x, traj.platform_p[-1, 1] - goal.y)
    if miss > goal.tolerance * (1 + 1e-9):
        broken.append("misses the goal")
    for what in ("tilt delta1 reaches", "tilt delta2 reaches", "misses the goal"):
        assert (what in plan.message) == (what in broken), (what, plan.message)
    assert plan.success == (not broken)
    # here the plan keeps its tilts within the backed-off limit, the re-simulation over the stone does not
    assert np.max(np.abs(plan.states[:, [n.startswith("delta") for n in plan.state_names]])) <= 0.9 * limits.tilt + 1e-9
    assert broken and not plan.success


@pytest.mark.compile
def test_the_6dof_vehicle_running_into_a_singular_configuration_on_the_rocky_field_is_named():
    """The 6-DOF vehicle with constant inputs on the shipped rocky field: after wheel 3 climbs a stone its
    passive tilts run away (the three tilt rates grow like 1 / (t* - t)) and IDAS fails a few ms after the
    last sample.  The stop names that, not 'cause not identified'; the finite differences of the exported
    tilts show the same growth over the last samples."""
    from pathlib import Path
    from wmr_casadi import DEMTerrain, Vehicle, VehicleParams, VehicleSimulator
    terrain = DEMTerrain.from_file(Path(__file__).parent.parent / "problems" / "rocky_field.npz", degree=5)
    veh = Vehicle(terrain, VehicleParams().description("6dof"))
    placement = veh.place(x=0.0, y=0.5, heading=math.pi / 2, phi3=0.16514867741462685)
    traj = VehicleSimulator(veh, [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]).simulate(placement, t_end=3.0, dt_out=0.02)
    assert not traj.success and traj.status == "singular_velocity", traj.message
    assert "cause not identified" not in traj.message and "grow without bound" in traj.message
    assert len(traj.contact_events) >= 1 and traj.contact_events[-1, 1] == 2      # wheel 3 met a stone
    tilts = traj.joints[:, [n.startswith("delta") for n in traj.joint_names]]
    fd = np.abs(np.diff(tilts, axis=0)) / np.diff(traj.t)[:, None]
    assert fd[-1].max() >= 5 * fd[-4].max() and fd[-1].max() >= 1.0, fd[-4:]
