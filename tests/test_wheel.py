"""Single toroidal wheel: closed-form motions, the independent slip audit, inputs, failures.

References come from physics-notes sections 2-3 and from hand derivations
written next to each test; none is read back from the code under test.

Tolerances on integrated quantities are normalised as in scipy's test_ivp:
``err / (atol + rtol * scale)``.  CVODES controls the *local* error of each
step to about one such unit; on these neutrally stable motions (a rotation of
the plane, a drift at constant speed) local errors do not grow exponentially,
so the global error is at most about the sum of the local errors: the bound
used is the number of integrator steps the run took.
"""
from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.results.audit import audit_poses
from wmr_casadi.geometry.contact import ContactModel
from wmr_casadi.errors import InputError, InputTypeError, SimulationError
from wmr_casadi.simulation.integrators import IntegratorOptions
from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.results.trajectory import Trajectory
from wmr_casadi.simulation.wheel import WheelSimulator
from helpers import n_steps

BUMPS = Path(__file__).resolve().parents[1] / "problems" / "bumps.npz"

R1, R2 = 0.05, 0.25                               # the paper's wheel (m)
Q0 = (np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi)  # the paper's initial contact coordinates
DEFAULT = IntegratorOptions()                      # rtol 1e-11, atol 1e-12
SKEW = "0.08*sin(1.1*x+0.3)*cos(0.9*y) + 0.03*x*y"  # f_x f_y != 0: non-orthogonal Monge patch


def circle(r1, r2, wx, wz, t):
    """Closed-form ground contact path of an upright torus on flat ground, from Q0.

    At Q0 the wheel frame is the world frame (R = I), the contact frame of the
    wheel is e1 = -x, e2 = +y, n1 = -z, and the centre is rho = r1 + r2 above
    the contact.  The wheel's angular velocity in the world is
    omega = wx e1 + wz n1 = (-wx, 0, -wz), so the rolling velocity of the centre
    (and of the contact) is omega x (0, 0, rho) = (0, rho wx, 0): along +y for
    wx > 0.  The heading turns at the world yaw rate -wz, so the path is a
    circle about C = p0 + (z x v0) / (-wz) = (rho wx / wz, 0) of signed radius
    R = rho wx / wz, traversed as p(t) = (R (1 - cos(wz t)), R sin(wz t)).
    """
    rho = r1 + r2
    R = rho * wx / wz
    th = wz * t
    return np.stack([R * (1 - np.cos(th)), R * np.sin(th)], -1), np.array([R, 0.0]), R


# --------------------------------------------------------------------------------------------
# flat ground: the circle (physics-notes section 3)
# --------------------------------------------------------------------------------------------

CIRCLE_CASES = [
    pytest.param(0.05, 0.25, 1.0, 0.5, id="paper"),           # radius 0.6 m, 0.3 m/s
    pytest.param(0.03, 0.40, -1.3, -0.7, id="backwards-right"),
    pytest.param(0.10, 0.20, 2.0, -1.5, id="negative-wz"),
]


@pytest.mark.parametrize("r1, r2, wx, wz", CIRCLE_CASES)
def test_flat_ground_contact_runs_on_closed_form_circle(r1, r2, wx, wz):
    sim = WheelSimulator(Torus(r1, r2), FlatTerrain(), omega=[wx, 0.0, wz])
    dt = 0.01
    tr = sim.simulate(q0=Q0, t_end=10.0, dt_out=dt)
    t = tr.t
    p = tr.contact_point[:, 0]
    rho = r1 + r2
    ref, centre, R = circle(r1, r2, wx, wz, t)

    # u' = 0 exactly on flat ground with wy = 0 ((K1 + K*)^-1 (-wy, wx) has no u part):
    # only round-off, far below one atol.
    assert np.max(np.abs(tr.signal("u") - np.pi / 2)) <= DEFAULT.atol

    # The claimed initial heading, from the first two samples: (p1 - p0)/dt = v0 + a dt/2 + O(dt^2)
    # with |a| = V^2/|R| = rho |wx wz|; allow |a| dt (twice the leading term).
    v0 = (p[1, :2] - p[0, :2]) / dt
    assert np.linalg.norm(v0 - [0.0, rho * wx]) <= rho * abs(wx * wz) * dt

    # Radius and centre at every sample, and the full position (radius, centre, speed, phase).
    # Scale: |ug|, |vg| never exceed 2|R| on this circle.
    scale = DEFAULT.atol + DEFAULT.rtol * 2 * abs(R)
    radius_err = np.abs(np.linalg.norm(p[:, :2] - centre, axis=1) - abs(R))
    pos_err = np.max(np.abs(p[:, :2] - ref), axis=1)
    assert np.max(radius_err) / scale <= n_steps(tr)
    assert np.max(pos_err) / scale <= n_steps(tr)

    # The run is long enough to test the circle, not a short arc: wz t_end >= 5 rad.
    assert abs(wz) * t[-1] >= 5.0
    # Upright wheel: contact on z = 0 and the centre straight above it at rho (round-off only).
    assert np.max(np.abs(p[:, 2])) <= 1e-12
    assert np.max(np.abs(tr.wheel_center[:, 0] - p - [0.0, 0.0, rho])) <= 1e-12


def test_flat_circle_error_decreases_with_tolerance():
    r1, r2, wx, wz = R1, R2, 1.0, 0.5
    sim_errors = []
    for rtol, atol in [(1e-6, 1e-8), (1e-8, 1e-10), (1e-10, 1e-12)]:
        opts = IntegratorOptions(rtol=rtol, atol=atol)
        tr = WheelSimulator(Torus(r1, r2), FlatTerrain(), [wx, 0.0, wz], options=opts).simulate(Q0, 10.0, 0.01)
        ref, _, R = circle(r1, r2, wx, wz, tr.t)
        err = np.max(np.abs(tr.contact_point[:, 0, :2] - ref))
        # at every tolerance the error stays within the normalised global bound ...
        assert err / (atol + rtol * 2 * abs(R)) <= n_steps(tr)
        sim_errors.append(err)
    # ... and it falls with the tolerance: strictly at each step, and by at least sqrt(1e4) = 100
    # over the 1e4 tightening (any convergent error control gives err ~ tol^a with a >= 1/2).
    assert sim_errors[0] > sim_errors[1] > sim_errors[2]
    assert sim_errors[2] < sim_errors[0] / 100


# --------------------------------------------------------------------------------------------
# uneven terrain: the independent audit of the exported poses
# --------------------------------------------------------------------------------------------

def _terrains():
    return [pytest.param(lambda: ExpressionTerrain(SKEW), id="expression-skew"),
            pytest.param(lambda: DEMTerrain.from_file(BUMPS), id="dem-bumps", marks=pytest.mark.compile)]


@pytest.mark.parametrize("make_terrain", _terrains())
def test_audit_finds_no_slip_on_non_orthogonal_terrain(make_terrain):
    terrain = make_terrain()
    tr = WheelSimulator(Torus(R1, R2), terrain, [1.0, 0.0, 0.5]).simulate(Q0, 10.0, 0.01)
    a = tr.audit()

    # The test is meaningful: the path crosses ground where f_x f_y != 0 (non-orthogonal
    # parametrisation) and the wheel tilts (u leaves pi/2).
    p = tr.contact_point[:, 0]
    h = 1e-5
    fx = (terrain.height(p[:, 0] + h, p[:, 1]) - terrain.height(p[:, 0] - h, p[:, 1])) / (2 * h)
    fy = (terrain.height(p[:, 0], p[:, 1] + h) - terrain.height(p[:, 0], p[:, 1] - h)) / (2 * h)
    assert np.max(np.abs(fx * fy)) > 1e-3
    assert np.max(np.abs(tr.signal("u") - np.pi / 2)) > 1e-3

    # Relative slip: 5-point differences at dt = 0.01 s have truncation ~dt^4 |y^(5)| ~ 1e-8 x
    # (|omega|^5 rho ~ 0.5) ~ 5e-9 m/s; integration errors (~1e-9 m, smooth) add less than
    # 1e-9/dt = 1e-7 m/s; relative to 0.3 m/s both stay below 1e-6.
    assert a.max_relative_slip <= 1e-6
    # Contact residuals: the pose is an algebraic function of q (contact = X_ground(q2),
    # centre = X_ground - R X_wheel), so only round-off, far below 1e-9 m.
    assert np.max(np.abs(a.torus_distance)) <= 1e-9
    assert np.max(np.abs(a.terrain_distance)) <= 1e-9
    # Normal angle: the audit's terrain normal uses central differences of step 1e-5 m
    # (error ~ 1e-10 |f'''| + eps |f| / 1e-5 ~ 1e-11 rad); 1e-7 rad leaves a wide margin.
    assert np.max(a.normal_angle) <= 1e-7


@pytest.fixture(scope="module")
def paper_flat_run():
    return WheelSimulator(Torus(R1, R2), FlatTerrain(), [1.0, 0.0, 0.5]).simulate(Q0, 10.0, 0.01)


def _audit(tr, centre=None, contact=None, terrain="same", ground_normal=None):
    return audit_poses(tr.t, tr.wheel_R, tr.wheel_center if centre is None else centre,
                       tr.contact_point if contact is None else contact, tr.r1, tr.r2,
                       terrain=tr.terrain if terrain == "same" else terrain, ground_normal=ground_normal)


def _slide(tr, velocity):
    """The run's poses translated rigidly (centre and contact point) by velocity * t: a wheel that
    slides at `velocity` on top of its rolling.  Shifting the centre alone would also change
    omega x (p - c) by -t omega x velocity, so it is not a pure slip of known size."""
    shift = np.asarray(velocity)[None, None, :] * tr.t[:, None, None]
    return tr.wheel_center + shift, tr.contact_point + shift


def test_audit_detects_a_sliding_drift(paper_flat_run):
    tr = paper_flat_run
    base = _audit(tr)
    drift = 1e-4                                        # m/s, along world x
    c, p = _slide(tr, [drift, 0.0, 0.0])
    a = _audit(tr, centre=c, contact=p)
    # The differences of a linear function are exact, so slip = slip0 + (1e-4, 0, 0):
    # by the triangle inequality | |slip| - 1e-4 | <= |slip0| (+ round-off).
    assert np.max(np.abs(a.slip_speed[:, 0] - drift)) <= base.max_slip_speed + 1e-12
    # Relative slip = 1e-4 / centre speed, the centre speed being rho wx = 0.3 m/s changed by at
    # most the drift (relative 1e-4/0.3 = 3.3e-4); slip0 adds 1.5e-9/1e-4 ~ 2e-5 relative.
    np.testing.assert_allclose(a.relative_slip[:, 0], drift / 0.3, rtol=1e-3)


@pytest.mark.compile
def test_audit_detects_a_centre_drift_on_the_dem():
    tr = WheelSimulator(Torus(R1, R2), DEMTerrain.from_file(BUMPS), [1.0, 0.0, 0.5]).simulate(Q0, 5.0, 0.01)
    base = _audit(tr)
    c, p = _slide(tr, [1e-4, 0.0, 0.0])
    a = _audit(tr, centre=c, contact=p)
    assert np.max(np.abs(a.slip_speed[:, 0] - 1e-4)) <= base.max_slip_speed + 1e-12
    # The brief's variant: the centre alone drifts by 1e-4 m/s * t.  Then
    # slip = slip0 + d - t omega x d, with |omega x d| <= |omega| |d|, |omega| = |(1, 0, 0.5)|:
    # at t = 0 the slip is d; it stays between 0 and |d| (1 + |omega| t) + |slip0|.
    c_only = tr.wheel_center.copy()
    c_only[:, 0, 0] += 1e-4 * tr.t
    a = _audit(tr, centre=c_only)
    wmag = np.hypot(1.0, 0.5)
    assert abs(a.slip_speed[0, 0] - 1e-4) <= base.max_slip_speed + 1e-12
    assert np.all(a.slip_speed[:, 0] <= 1e-4 * (1 + wmag * tr.t) + base.max_slip_speed + 1e-12)
    assert a.max_relative_slip > 100 * base.max_relative_slip


def test_audit_detects_contact_offsets(paper_flat_run):
    tr = paper_flat_run
    d = 1e-6
    # Raising the centre by d moves the (fixed) ground contact point d out of the upright torus,
    # along its normal: torus distance +d exactly (up to round-off).
    c = tr.wheel_center.copy()
    c[:, 0, 2] += d
    a = _audit(tr, centre=c)
    np.testing.assert_allclose(a.torus_distance[:, 0], d, rtol=0, atol=1e-13)
    # Raising the contact point by d puts it d above the flat ground and d inside the torus.
    p = tr.contact_point.copy()
    p[:, 0, 2] += d
    a = _audit(tr, contact=p)
    np.testing.assert_allclose(a.terrain_distance[:, 0], d, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.torus_distance[:, 0], -d, rtol=0, atol=1e-13)
    # A ground normal tilted by alpha about x (no terrain given) shows as a normal angle alpha.
    alpha = 1e-3
    n = np.broadcast_to([0.0, -np.sin(alpha), np.cos(alpha)], tr.ground_normal.shape)
    a = _audit(tr, terrain=None, ground_normal=n)
    np.testing.assert_allclose(a.normal_angle[:, 0], alpha, rtol=1e-6)


def test_montana_slip_form_gives_the_audited_slip_velocity():
    """Integrate q' = rates(q, w, vel) with a constant slip vel = (vx, vy, 0) (own CVODES).

    The audit must then find the material point of the wheel at the contact moving at
    Fc @ vel (Fc = the wheel's contact frame in the world, from the model's pose), so
    its speed is |vel|: this checks the slip form of Montana's equations and the audit.
    """
    terrain = ExpressionTerrain(SKEW)
    cm = ContactModel(Torus(R1, R2), terrain)
    w = np.array([1.0, 0.2, 0.5])
    vel = np.array([0.02, -0.01, 0.0])
    q = ca.MX.sym("q", 5)
    t = np.linspace(0.0, 5.0, 501)
    F = ca.integrator("slip", "cvodes", {"x": q, "ode": cm.rates(q, w, vel)[0]}, 0.0, list(t[1:]),
                      {"abstol": 1e-12, "reltol": 1e-10})
    Q = np.vstack([Q0, np.array(F(x0=Q0)["xf"]).T])
    N = len(t)
    R, c, p, _, Fc = cm.pose.map(N)(Q.T)
    R = np.array(R).reshape(3, N, 3).transpose(1, 0, 2)       # map stacks (3, 3N)
    Fc = np.array(Fc).reshape(3, N, 3).transpose(1, 0, 2)
    a = audit_poses(t, R[:, None], np.array(c).T[:, None], np.array(p).T[:, None], R1, R2, terrain=terrain)
    expected = np.einsum("nij,j->ni", Fc, vel)
    # The audit's own error budget (see the no-slip test): ~1e-7 m/s at worst, here on a
    # slip of 0.022 m/s; a sign error in vel would be off by 0.045 m/s.
    assert np.max(np.abs(a.slip_velocity[:, 0] - expected)) <= 1e-7
    np.testing.assert_allclose(a.slip_speed[:, 0], np.linalg.norm(vel), rtol=0, atol=1e-7)
    # vz = 0: the wheel still touches both surfaces.
    assert np.max(np.abs(a.torus_distance)) <= 1e-9
    assert np.max(np.abs(a.terrain_distance)) <= 1e-9


# --------------------------------------------------------------------------------------------
# inputs of time, evaluated inside the integrator
# --------------------------------------------------------------------------------------------
# On flat ground with u = pi/2 the torsion terms vanish (T1 = [0, cos u/(r2 + r1 sin u)] = 0,
# T2 = 0), so psi' = wz exactly and psi(t) = psi0 + integral of wz.  An input sampled per output
# step (piecewise constant) would be off by ~ |wz'| dt t / 2 ~ 2.5e-3 rad here.

@pytest.mark.parametrize("t0", [0.0, 3.0])
def test_polynomial_input_integrates_to_closed_form_psi(t0):
    sim = WheelSimulator(Torus(R1, R2), FlatTerrain(), [1.0, 0.0, {"poly": [0.5, 0.05]}])
    tr = sim.simulate(Q0, t_end=10.0, dt_out=0.01, t0=t0)
    t = tr.t
    assert t[0] == t0 and abs(t[-1] - (t0 + 10.0)) < 1e-12
    # the signal is a function of absolute time: integral of 0.5 + 0.05 s from t0 to t
    ref = -np.pi + 0.5 * (t - t0) + 0.025 * (t ** 2 - t0 ** 2)
    err = np.abs(tr.signal("psi") - ref) / (DEFAULT.atol + DEFAULT.rtol * np.abs(ref))
    assert np.max(err) <= n_steps(tr)


def test_table_input_integrates_to_piecewise_quadratic_psi():
    # wz: 0.5 -> 1.0 over [0, 5], 1.0 -> 0.2 over [5, 10], held at 0.2 after 10 s
    sim = WheelSimulator(Torus(R1, R2), FlatTerrain(), [1.0, 0.0, {"t": [0, 5, 10], "value": [0.5, 1.0, 0.2]}])
    tr = sim.simulate(Q0, t_end=12.0, dt_out=0.01)
    t = tr.t
    a, b = np.minimum(t, 5.0), np.clip(t - 5.0, 0.0, 5.0)
    integral = (0.5 * a + 0.1 * a ** 2 / 2                      # slope 0.1 on [0, 5]
                + 1.0 * b - 0.16 * b ** 2 / 2                   # slope -0.16 on [5, 10]
                + 0.2 * np.maximum(t - 10.0, 0.0))              # constant after the table
    assert abs(integral[t == 10.0][0] - 6.75) < 1e-12           # 3.75 + 5 - 2 by hand
    ref = -np.pi + integral
    err = np.abs(tr.signal("psi") - ref) / (DEFAULT.atol + DEFAULT.rtol * np.abs(ref))
    assert np.max(err) <= n_steps(tr)


# --------------------------------------------------------------------------------------------
# runs that must stop: leaving the terrain, singular contact
# --------------------------------------------------------------------------------------------

def _message_time(msg: str) -> float:
    m = re.search(r"t = ([-+0-9.eE]+) s", msg)
    assert m, f"the message does not name the time: {msg!r}"
    return float(m.group(1))


def test_leaving_a_flat_domain_stops_at_the_closed_form_exit_time():
    # wz < 0: the circle of radius 0.6 m about (-0.6, 0) gives x(t) = -0.6 (1 - cos(t/2)),
    # which reaches x = -0.3 when cos(t/2) = 1/2: t* = 2 pi / 3 s.
    terrain = FlatTerrain(domain=((-0.3, 3.0), (-3.0, 3.0)))
    dt = 0.01
    t_exit = 2 * np.pi / 3
    part = WheelSimulator(Torus(R1, R2), terrain, [1.0, 0.0, -0.5]).simulate(Q0, t_end=5.0, dt_out=dt)
    assert part.success is False and part.status == "domain"
    assert "left the terrain" in part.message and "\n" not in part.message
    # the partial run holds every sample up to the last one inside: t[-1] <= t* < t[-1] + dt
    assert part.t[-1] <= t_exit < part.t[-1] + dt
    assert len(part.t) == int(np.floor(t_exit / dt)) + 1
    assert np.all(terrain.contains(part.contact_point[:, 0, 0], part.contact_point[:, 0, 1]))
    # the message names the time of the first sample outside (to its 4 printed digits)
    assert abs(_message_time(part.message) - t_exit) <= dt
    assert "-0.3" in part.message


@pytest.mark.compile
def test_leaving_the_dem_stops_with_domain_error():
    # Start 0.2 m from the DEM's edge x = 3, turning towards it (wz > 0: circle about
    # (2.8 + 0.6, 0)).  On flat ground x = 3 is reached when 0.6 (1 - cos(t/2)) = 0.2,
    # t = 2 acos(2/3) = 1.682 s; the bumps (curvature <= 0.3 1/m against the wheel's
    # 3.3 1/m, slopes <= ~0.1) change the ground speed and the path by ~10 %.
    dem = DEMTerrain.from_file(BUMPS)
    dt = 0.01
    part = WheelSimulator(Torus(R1, R2), dem, [1.0, 0.0, 0.5]).simulate(
        (np.pi / 2, 3 * np.pi / 2, 2.8, 0.0, -np.pi), t_end=5.0, dt_out=dt)
    assert part.success is False and part.status == "domain"
    x = part.contact_point[:, 0, 0]
    assert np.all(dem.contains(x, part.contact_point[:, 0, 1]))
    # the last sample inside is within one sample's travel (<= 1.2 x 0.3 m/s x dt) of the edge
    assert 3.0 - x[-1] <= 1.2 * 0.3 * dt
    t_flat = 2 * np.arccos(2 / 3)
    assert abs(part.t[-1] - t_flat) <= 0.1 * t_flat
    assert abs(_message_time(part.message) - (part.t[-1] + dt)) <= 1e-3 * part.t[-1]


def test_singular_contact_in_a_trough_of_matching_curvature():
    """z = a(y) x^2 with a = 5 + 5 y; the wheel rolls along the trough's floor x = 0.

    Along x = 0 the ground is level with K2 = diag(-2 a(y), 0) in (x, y) and K1 =
    diag(1/r1, 1/(r1 + r2)) = diag(20, 10/3) (e1 along the axle, i.e. x).  From Q0 the
    contact moves along +y (see `circle`) at rho wx = 0.3 m/s (the y row of K1 + K*
    is that of K1), so y = 0.3 t and the smallest eigenvalue of K1 + K* is
    min(20 - 2 a(y), 10/3) = min(10 - 3 t, 10/3): it vanishes at t = 1/0.3 s.
    """
    dt = 0.01
    t_sing = 1 / 0.3
    part = WheelSimulator(Torus(R1, R2), ExpressionTerrain("(5 + 5*y)*x**2"), [1.0, 0.0, 0.0]).simulate(
        Q0, t_end=5.0, dt_out=dt)
    assert part.success is False and part.status == "singular_contact"
    t, p = part.t, part.contact_point[:, 0]
    # direction of travel and speed, against y = 0.3 t (a constant rate: normalised bound)
    assert np.max(np.abs(p[:, 0])) <= 1e-12
    assert np.max(np.abs(p[:, 1] - 0.3 * t) / (DEFAULT.atol + DEFAULT.rtol * np.abs(p[:, 1]))) <= len(t)
    # the stop is just before the singularity (the last good sample is within one spacing)
    assert t_sing - dt < t[-1] <= t_sing
    assert abs(_message_time(part.message) - t_sing) <= dt
    assert "singular" in part.message
    # the reported smallest eigenvalue follows the closed form (round-off and the y error x 10)
    np.testing.assert_allclose(part.kmin[:, 0], np.minimum(10 - 3 * t, 10 / 3), rtol=0, atol=1e-9)


def test_a_contact_singular_at_the_start_raises():
    # z = 10 x^2: across the trough the ground curves as tightly as the tube (2 a = 1/r1 = 20 1/m)
    # already at q0, so not even the first sample is good: nothing to return
    with pytest.raises(SimulationError) as info:
        WheelSimulator(Torus(R1, R2), ExpressionTerrain("10*x**2"), [1.0, 0.0, 0.0]).simulate(
            Q0, t_end=1.0, dt_out=0.01)
    assert info.value.cause == "singular_contact" and "t = 0 s" in str(info.value)


def test_a_full_run_is_completed(paper_flat_run):
    tr = paper_flat_run
    assert tr.success is True and tr.status == "completed" and tr.message == "completed"
    assert tr.t[-1] == 10.0


def test_stopped_run_file_keeps_success_status_and_message(tmp_path):
    terrain = FlatTerrain(domain=((-0.3, 3.0), (-3.0, 3.0)))
    part = WheelSimulator(Torus(R1, R2), terrain, [1.0, 0.0, -0.5]).simulate(Q0, t_end=5.0, dt_out=0.01)
    assert not part.success
    back = Trajectory.from_npz(part.to_npz(tmp_path / "stopped.npz"))
    assert back.success is False and back.status == "domain" and back.message == part.message
    np.testing.assert_array_equal(back.t, part.t)
    # a file written before these keys existed reads as a completed run
    old = {k: v for k, v in part.arrays().items() if k not in ("success", "status", "message")}
    np.savez(tmp_path / "old.npz", **old)
    back = Trajectory.from_npz(tmp_path / "old.npz")
    assert back.success is True and back.status == "completed" and back.message == "completed"


# --------------------------------------------------------------------------------------------
# bad arguments
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bounded_flat_sim():
    return WheelSimulator(Torus(R1, R2), FlatTerrain(domain=((-1.0, 1.0), (-1.0, 1.0))), [1.0, 0.0, 0.5])


@pytest.mark.parametrize("kwargs, match", [
    (dict(q0=[np.pi / 2, 3 * np.pi / 2, 0.0]), r"`q0`"),
    (dict(q0=[np.pi / 2, 3 * np.pi / 2, 0.0, np.nan, -np.pi]), r"`q0`"),
    (dict(q0=[np.pi / 2, 3 * np.pi / 2, 2.0, 0.0, -np.pi]), r"\(ug, vg\) = \(2, 0\) is outside"),
    (dict(t_end=0.0), r"`t_end`"),
    (dict(t_end=-1.0), r"`t_end`"),
    (dict(t_end=1.0, dt_out=2.0), r"`dt_out`"),
    (dict(dt_out=0.0), r"`dt_out`"),
])
def test_bad_simulate_arguments_are_named(bounded_flat_sim, kwargs, match):
    args = dict(q0=Q0, t_end=1.0, dt_out=0.1) | kwargs
    with pytest.raises(InputError, match=match):
        bounded_flat_sim.simulate(**args)


def test_non_numeric_q0_is_an_input_error_naming_q0(bounded_flat_sim):
    with pytest.raises((InputError, InputTypeError), match=r"`q0`"):
        bounded_flat_sim.simulate(q0=["a", 3 * np.pi / 2, 0.0, 0.0, -np.pi], t_end=1.0, dt_out=0.1)


@pytest.mark.parametrize("omega, exc, match", [
    ([1.0, 0.0], InputError, r"`omega`"),
    ([1.0, 0.0, {"x": [1.0]}], InputError, r"`omega\[2\]` has keys \['x'\]"),
    ([1.0, {"poly": [0.1], "t": [0, 1]}, 0.5], InputError, r"`omega\[1\]`"),
    ([1.0, 0.0, {"t": [0, 2, 1], "value": [1, 2, 3]}], InputError, r"`omega\[2\]\.t` must be strictly increasing"),
    ([1.0, 0.0, {"t": [0, 1], "value": [1, 2, 3]}], InputError, r"`omega\[2\]\.t` and `omega\[2\]\.value`"),
    ([1.0, 0.0, "fast"], InputTypeError, r"`omega\[2\]`"),
    ([np.nan, 0.0, 0.5], InputError, r"`omega\[0\]` must be finite"),
])
def test_bad_omega_is_named(omega, exc, match):
    with pytest.raises(exc, match=match):
        WheelSimulator(Torus(R1, R2), FlatTerrain(), omega)


def test_input_errors_are_value_and_type_errors():
    # the documented contract: InputError is a ValueError, InputTypeError a TypeError
    with pytest.raises(ValueError):
        WheelSimulator(Torus(R1, R2), FlatTerrain(), [1.0, 0.0])
    with pytest.raises(TypeError):
        WheelSimulator(Torus(R1, R2), FlatTerrain(), [1.0, 0.0, "fast"])
