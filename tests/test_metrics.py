"""One set of numbers per run: `Trajectory.metrics()` against independent computations from the
exported arrays, and the summary, the sweep row and `compare.json` against `metrics()`.

Numbers known before the code runs: the final pose is the last exported P plus the terrain's
origin; the largest tilt of each joint is the largest |value| of its column; the per-wheel relative
slip is the independent audit's (finite differences of the poses); the model's slip speed is the
largest of its exported column; the path length is the sum of the steps of P; the heading is the
angle of the platform's forward axis.  Each is computed here from the arrays, not by the library's
summary code.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.apps.compare import compare_designs
from wmr_casadi.apps.sweep import row_metrics
from wmr_casadi.scenarios.loader import load_scenario

pytestmark = pytest.mark.compile

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.fixture(scope="module")
def comparison():
    scen = load_scenario(PROBLEMS / "compare_bumps.toml")
    # the tilting torus (slip-free) and the variable-length axle with disks (pays slip on bumps)
    return compare_designs(scen.terrain, scen.inputs, scen.initial, t_end=3.0, dt_out=scen.dt_out,
                           params=scen.params, designs=("torus_tilt", "disk_vla"))


def _independent(traj) -> dict:
    tilt = [k for k, n in enumerate(traj.joint_names) if n.startswith("delta")]
    steer = [k for k, n in enumerate(traj.joint_names) if n.startswith("phi")]
    fwd = traj.platform_R[-1][:, 1]
    return {
        "final_position": (traj.platform_p[-1, 0] + traj.origin[0], traj.platform_p[-1, 1] + traj.origin[1],
                           traj.platform_p[-1, 2]),
        "final_heading": math.atan2(fwd[1], fwd[0]),
        "max_joint": {traj.joint_names[k]: float(np.abs(traj.joints[:, k]).max()) for k in tilt},
        "final_steer": {traj.joint_names[k]: float(traj.joints[-1, k]) for k in steer},
        "relative_slip_per_wheel": tuple(r["relative_slip"] for r in traj.audit().per_wheel().values()),
        "model_slip_speed_per_wheel": tuple(float(v) for v in traj.slip_speed.max(axis=0)),
        "distance": float(np.linalg.norm(np.diff(traj.platform_p, axis=0), axis=1).sum()),
        "t_final": float(traj.t[-1]),
        "samples": len(traj.t),
    }


@pytest.mark.parametrize("name", ["torus_tilt", "disk_vla"])
def test_metrics_equal_independent_computations(comparison, name):
    traj = comparison.runs[name].trajectory
    m = traj.metrics()
    for key, want in _independent(traj).items():
        assert getattr(m, key) == pytest.approx(want, rel=1e-12, abs=0), key
    assert m.max_tilt == max(m.max_joint.values(), default=0.0)  # disks on a VLA have no tilt joint
    assert m.max_relative_slip == max(m.relative_slip_per_wheel)
    assert m.status == "completed" and m.success and m.transfers == 0


@pytest.mark.parametrize("name", ["torus_tilt", "disk_vla"])
def test_summary_sweep_row_and_compare_json_report_the_metrics(comparison, name, tmp_path):
    run = comparison.runs[name]
    traj = run.trajectory
    m = traj.metrics()
    # the summary prints them
    text = traj.summary()
    for i, slip in enumerate(m.relative_slip_per_wheel):
        assert f"wheel {i + 1}: max relative slip {slip:.2e}," in text
    P = m.final_position
    assert f"final pose: P = ({P[0]:.4f}, {P[1]:.4f}, {P[2]:.4f}) m, heading {math.degrees(m.final_heading):.2f} deg" in text
    if m.max_joint:
        assert "max |tilt| " + ", ".join(f"{k} {v:.4f}" for k, v in m.max_joint.items()) + " rad" in text
    else:
        assert "max |tilt|" not in text
    if name == "disk_vla":
        assert "model slip speed (max, m/s): " + ", ".join(
            f"wheel {i + 1} {v:.2e}" for i, v in enumerate(m.model_slip_speed_per_wheel)) in text
    # the sweep row holds them
    row = row_metrics(traj)
    assert (row["final_x"], row["final_y"], row["final_z"]) == P
    assert row["max_tilt"] == m.max_tilt and row["final_heading"] == m.final_heading
    assert row["samples"] == m.samples and row["t_final"] == m.t_final and row["transfers"] == m.transfers
    assert row["max_slip"] == (m.max_relative_slip if m.audit_resolved else None)
    # compare.json reports them (strict JSON read back)
    comparison.save(tmp_path)
    design = json.loads((tmp_path / "compare.json").read_text())["designs"][name]
    assert design["max_slip_speed"] == m.max_model_slip_speed
    assert design["max_slip_speed_per_wheel"] == list(m.model_slip_speed_per_wheel)
    assert design["slip_per_metre"] == m.slip_per_metre and design["distance"] == m.distance
    assert design["max_relative_slip_audit"] == m.max_relative_slip and design["t_final"] == m.t_final
    assert design["transfers"] == m.transfers


def test_the_slip_per_metre_is_the_integrated_slip_over_the_path(comparison):
    """Independent of the metrics code: the trapezoid rule by hand."""
    traj = comparison.runs["disk_vla"].trajectory
    s, t = traj.slip_speed, traj.t
    slipped = sum(float(np.sum((s[1:, i] + s[:-1, i]) / 2 * np.diff(t))) for i in range(s.shape[1]))
    assert traj.metrics().slip_per_metre == pytest.approx(slipped / _independent(traj)["distance"], rel=1e-12)
    assert traj.metrics().slip_per_metre > 1e-4  # the disks do slip on the bumps


def test_a_partial_run_has_no_audit_figures_below_five_samples(comparison):
    from wmr_casadi.simulation.stops import truncate
    part = truncate(comparison.runs["torus_tilt"].trajectory, 3)
    m = part.metrics()
    assert m.samples == 3 and m.audit_resolved is None and m.max_relative_slip is None
    P = part.platform_p[-1]
    assert m.final_position == (P[0] + part.origin[0], P[1] + part.origin[1], P[2])
    text = part.summary()
    assert "relative slip" not in text and re.search(r"final pose: P = \(", text)
