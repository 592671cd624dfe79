"""Rough ground (issue 12): the issue's generated fields, driven 20 s, and the failures that remain, named.

On ground that nearly conforms to a wheel (its concave curvature close to the wheel's own), the second
contact forms a few centimetres from the current one, in a basin too shallow for the coarse grid, and
crosses zero only milliseconds before K1 + K* becomes singular.  The runs below used to stop there
(issue case 2 at 8.0 s, "the time of the contact could not be located"; the rolling field at 2.57 s, a
singular contact reported without a second one).  Each must now run its 20 s with no torus point below the
terrain and no wheel floating, by the dense check of the exported poses, which is independent of the
model's search.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmr_casadi import DEMTerrain, Vehicle, VehicleSimulator
from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.grids.generate import generate_terrain
from wmr_casadi.results.audit import clearance_check
from wmr_casadi.simulation.events import EventSettings
from wmr_casadi.simulation.wheel import WheelSimulator

R1, R2 = 0.05, 0.25
#: a Gaussian trough 5 cm deep, 6 cm wide (narrower than the wheel) across y = 0.6
D_TROUGH, W_TROUGH, Y_TROUGH = 0.05, 0.06, 0.6
TROUGH = ExpressionTerrain(lambda x, y: -D_TROUGH * ca.exp(-((y - Y_TROUGH) / W_TROUGH) ** 2))


def _straight_20s(terrain):
    """The paper's vehicle driving straight (theta1' = theta2' = 1 rad/s) from (0, 0.5) for 20 s.

    Sampled every 0.05 s (1.5 cm of travel): the dense check of every sample is most of a test's time,
    and a coarse grid makes the search see more candidates late (below the ground at their first sample),
    which the root finding must then bracket from the samples before."""
    veh = Vehicle(terrain)
    placement = veh.place(x=0.0, y=0.5, heading=math.pi / 2)
    return VehicleSimulator(veh, [1.0, 1.0, 0.0]).simulate(placement, t_end=20.0, dt_out=0.05)


def _on_the_ground(traj, terrain):
    cc = clearance_check(traj.t, traj.wheel_R, traj.wheel_center, traj.r1, traj.r2, terrain, spacing=0.005)
    assert cc.max_penetration <= 1e-6, f"a torus is {cc.max_penetration:.3g} m inside the ground"
    assert cc.max_gap <= 1e-6, f"a wheel floats {cc.max_gap:.3g} m above the ground"


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("correlation", [0.15, 0.25])
def test_issue_cases_run_20s_on_the_ground(correlation):
    """`wmr terrain generate --extent -3 8 -3 12 --spacing 0.05 --roughness 0.05 --correlation C --seed 3`
    (a bicubic DEM, as a scenario file reads it by default)."""
    terrain = DEMTerrain(*generate_terrain((-3.0, 8.0, -3.0, 12.0), 0.05, 0.05, correlation, seed=3))
    traj = _straight_20s(terrain)
    assert traj.success, traj.message
    assert traj.t[-1] == pytest.approx(20.0)
    assert len(traj.contact_events) >= 10
    _on_the_ground(traj, terrain)


@pytest.mark.slow
@pytest.mark.compile
def test_rolling_field_runs_20s_on_the_ground():
    """RMS 4 cm, correlation 0.3 m: the hollows' curvature reaches the wheels' (about 3.3 1/m) but mostly
    stays below it; the second contacts there form within 3 cm of the contact."""
    terrain = DEMTerrain(*generate_terrain((-1.6, 1.6, -0.6, 8.2), 0.05, 0.04, 0.3, seed=1))
    traj = _straight_20s(terrain)
    assert traj.success, traj.message
    assert len(traj.contact_events) >= 1
    _on_the_ground(traj, terrain)


def test_single_wheel_failure_names_the_contact_becoming_singular():
    """Without the search for second contacts, an upright wheel rolling across a trough narrower than itself
    keeps its contact on the trough's near wall until the wall conforms to the wheel (K1 + K* singular):
    CVODES gives up between two samples.  The stop is named a singular contact from the state nearest the
    failure that the integrator reaches (not from the last sample, where the wall is still far less curved),
    and the curvature it prints is the profile's own there, h'' / (1 + h'^2)^(3/2), computed here."""
    sim = WheelSimulator(Torus(R1, R2), TROUGH, [1.0, 0.0, 0.0])
    sim.events = EventSettings(enabled=False)
    traj = sim.simulate((np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi), t_end=4.0, dt_out=0.01)
    assert not traj.success and traj.status == "singular_contact", traj.message
    msg = traj.message
    assert msg.startswith(f"integration failed after t = {traj.t[-1]:.4g} s (the wheel's contact is becoming singular")
    assert "cause not identified" not in msg and "CV_TOO_MUCH_WORK" in msg
    t_reached = float(msg.split(" 1/m at t = ")[1].split(" s")[0])
    kmin_reached = float(msg.split("smallest eigenvalue ")[1].split(" ")[0])
    # between the last sample and the next one, with the contact much nearer singular than at the last sample
    assert traj.t[-1] < t_reached < traj.t[-1] + 0.01
    assert 0 < kmin_reached < 0.02 * traj.kmin[-1, 0]
    yg = float(msg.split("the ground at (x, y) = (")[1].split(")")[0].split(",")[1])
    kappa_t = float(msg.rsplit("concave curvature ", 1)[1].split(" ")[0])
    kappa_w = float(msg.split("against the wheel's ")[1].split(" ")[0])
    assert "approaching the wheel's curvature" in msg and kappa_t <= kappa_w

    def half_unit(v, digits):   # half a unit of the last printed digit
        return 0.5 * 10.0 ** (math.floor(math.log10(abs(v))) - digits + 1)
    assert abs(kappa_w - 1 / (R1 + R2)) <= half_unit(kappa_w, 3)
    ys = np.linspace(yg - half_unit(yg, 4), yg + half_unit(yg, 4), 101)
    e = -D_TROUGH * np.exp(-((ys - Y_TROUGH) / W_TROUGH) ** 2)        # h, and its derivatives in closed form
    h1 = e * (-2 * (ys - Y_TROUGH) / W_TROUGH ** 2)
    h2 = e * (4 * (ys - Y_TROUGH) ** 2 / W_TROUGH ** 4 - 2 / W_TROUGH ** 2)
    exact = h2 / (1 + h1 ** 2) ** 1.5
    assert exact.min() - half_unit(kappa_t, 3) <= kappa_t <= exact.max() + half_unit(kappa_t, 3), (kappa_t, exact)
    # the wheel is on the trough's near wall (behind its centre), where the wall steepens toward its bottom
    assert yg < 0.6 < traj.wheel_center[-1, 0, 1]


def test_single_wheel_crosses_the_trough_with_the_search():
    """The same wheel and trough with the search: it moves its contact to the far rim before that."""
    sim = WheelSimulator(Torus(R1, R2), TROUGH, [1.0, 0.0, 0.0])
    traj = sim.simulate((np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi), t_end=4.0, dt_out=0.01)
    assert traj.success, traj.message
    assert len(traj.contact_events) == 1 and traj.contact_events[0, 3] < 0.6 < traj.contact_events[0, 6]


@pytest.mark.parametrize("degree", [3, 5])
def test_ground_height_from_the_span_polynomials_is_the_spline(degree):
    """The search's numpy heights (Horner on the span table) against the B-spline's own evaluation, at random
    points and the domain's corners, on a uniform and on a non-uniform grid."""
    from wmr_casadi.geometry.clearance import ground_height
    x, y, z = generate_terrain((-1.0, 1.0, -1.0, 1.5), 0.05, 0.05, 0.25, seed=3)
    for xs in (x, np.r_[x[:10], x[10:] + 0.01 * np.linspace(0, 1, len(x) - 10) ** 2]):
        terrain = DEMTerrain(xs, y, z, degree=degree)
        (x0, x1), (y0, y1) = terrain.domain
        rng = np.random.default_rng(0)
        px, py = rng.uniform(x0, x1, 20000), rng.uniform(y0, y1, 20000)
        px[:4], py[:4] = [x0, x1, x0, x1], [y0, y1, y1, y0]
        ref = terrain.height(px, py)
        assert np.max(np.abs(ground_height(terrain, px, py) - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))
