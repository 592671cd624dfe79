"""`wmr simulate` on vehicle scenarios that stop early (run as a subprocess, as a user would).

Each call costs about a second (imports, model build and figures of the partial run).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import run_cli

pytestmark = [pytest.mark.compile, pytest.mark.subprocess]

# Straight ahead at 0.5 rad/s with rho = 0.3 m: 0.15 m/s.  P starts at y = 0.5 (axle midpoint at
# y = 0), so the front wheel's contact starts at y = 1.5 and crosses the domain's edge y = 2.5 at
# t* = 1 / 0.15 = 6.667 s: the last sample inside is t = 6.66 s (667 samples at dt = 0.01 s).
SCENARIO = """
[vehicle]
kind = "3dof"
la = 1.0
ls = 1.5
r1 = 0.05
r2 = 0.25

[terrain]
kind = "flat"
domain = [[-5.0, 5.0], [-5.0, 2.5]]

[inputs]
theta1_dot = 0.5
theta2_dot = 0.5
phi3_dot = 0.0

[initial]
x = 0.0
y = 0.5
heading = 1.5707963267948966
phi3 = 0.0

[simulation]
t_end = 10.0
dt_out = 0.01
"""
T_CROSS = 1.0 / 0.15


@pytest.mark.slow
def test_cli_vehicle_leaving_the_domain(tmp_path):
    f = tmp_path / "off_edge.toml"
    f.write_text(SCENARIO)
    out = tmp_path / "out"
    proc = run_cli("simulate", f, "--out", out)
    assert proc.returncode == 1, proc
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith("wmr: error:")
    assert "wheel 3" in line and "left the terrain" in line and "t = 6.67 s" in line, line
    # the partial run was written, and it is the straight run up to the last sample inside
    with np.load(out / "trajectory.npz") as d:
        t, cc, P = d["t"], d["contact_coords"], d["platform_p"]
        assert d["joint_names"].tolist() == ["theta1", "theta2", "theta3", "delta1", "delta2", "phi3"]
        # the file says the run stopped, why, and the message printed as the error line
        assert not d["success"] and str(d["status"]) == "domain" and f"wmr: error: {d['message']}" == line
    n = math.floor(T_CROSS / 0.01) + 1
    assert len(t) == n and t[-1] == pytest.approx(6.66, abs=1e-12)
    assert t[-1] <= T_CROSS < t[-1] + 0.01
    assert np.all(cc[:, :, 3] <= 2.5)
    # straight ahead at 0.15 m/s (1e-6 m: far above the run's integration error, ~1e-9 m)
    np.testing.assert_allclose(P[:, 1], 0.5 + 0.15 * t, rtol=0, atol=1e-6)
    np.testing.assert_allclose(cc[:, 2, 3], 1.5 + 0.15 * t, rtol=0, atol=1e-6)
    assert "partial trajectory up to t = 6.66 s" in proc.stdout


def test_cli_vehicle_idas_failure_prints_one_error_line(tmp_path):
    f = tmp_path / "steps.toml"
    f.write_text(SCENARIO.replace("dt_out = 0.01", "dt_out = 0.01\nmax_num_steps = 3"))
    proc = run_cli("simulate", f, "--out", tmp_path / "out")
    assert proc.returncode == 1, proc
    assert "Traceback" not in proc.stderr + proc.stdout
    line = proc.stderr.splitlines()[-1]
    assert line.startswith("wmr: error:") and "IDA_TOO_MUCH_WORK" in line and "t = 0 s" in line, proc.stderr
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
