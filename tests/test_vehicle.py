"""The three-wheeled 3-DOF vehicle: closed forms, an independent audit of the exported poses,
the Gruebler count, placement, runs that stop, and the exported file.

References come from physics-notes sections 3 and 4, from the conventions stated in the
docstring of :mod:`wmr_casadi.vehicle` (platform x = rear axle towards wheel 1 on the right,
y forward, z up; ``R_wheel_i = R_p M Rz(phi_i) Ry(delta_i) Rx(theta_i)``, ``M = Rz(pi)``) and
from hand derivations written next to each test.  Nothing is read back from the model's own
equations: rotations are rebuilt here in numpy, and slip is measured by finite differences of
the exported poses (``Trajectory.audit``) or of poses built here.

Tolerances on integrated quantities are normalised as in scipy's test_ivp: IDAS keeps the
local error of each state to about ``atol + rtol * |x|``; we use one *tolerance unit*
``unit = atol + rtol * max|x|`` over the 21 states of the run.  These motions are neutrally
stable (a rotation of the plane, a drift), so local errors add up at most linearly: the global
error of an angle is bounded by ``steps * unit`` (steps = IDAS steps of the run), and that of a
position by ``L * steps * unit`` with ``L`` the largest lever arm (m) that turns an angle error
into a position error.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import PlacementError, SimulationError
from wmr_casadi.simulation.integrators import IntegratorOptions
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.geometry.terrain import FlatTerrain, InclinedPlane
from wmr_casadi.models.vehicle import Vehicle, VehicleParams, steering_for_rates
from wmr_casadi.simulation.vehicle import VehicleSimulator
from helpers import M, Rx, Ry, Rz, n_steps, rodrigues, tol_unit, vee_skew

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BUMPS = PROBLEMS / "bumps.npz"
SKEW = "0.05*sin(0.8*x+0.3)*cos(0.6*y) + 0.02*x*y"   # f_x f_y != 0: non-orthogonal Monge patch
DEFAULT = IntegratorOptions()                          # rtol 1e-11, atol 1e-12
JOINTS = ["theta1", "theta2", "theta3", "delta1", "delta2", "phi3"]
CLOSURE = ["d12", "d13", "d23", "c2_x", "c2_y", "c2_z", "c3_x", "c3_y", "c3_z",
           "R2_x", "R2_y", "R2_z", "R3_x", "R3_y", "R3_z"]


# --------------------------------------------------------------------------------------------
# numpy helpers, written from the documented conventions only (the rotations: tests/helpers.py)
# --------------------------------------------------------------------------------------------

def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def design_centres(la, ls, a):
    """Wheel centres relative to P in the platform frame (module docstring)."""
    return np.array([[la, -a, 0.0], [-la, -a, 0.0], [0.0, ls - a, 0.0]])


def joint_rotations(joints):
    """M Rz(phi_i) Ry(delta_i) Rx(theta_i) for the three wheels, (N, 3, 3, 3); phi1 = phi2 = delta3 = 0."""
    th1, th2, th3, d1, d2, ph3 = joints.T
    zero = np.zeros_like(th1)
    out = []
    for th, de, ph in ((th1, d1, zero), (th2, d2, zero), (th3, zero, ph3)):
        out.append(M @ Rz(ph) @ Ry(de) @ Rx(th))
    return np.stack(out, 1)


# sum of |weights| (times dt) of the one-sided 5-point first derivative (-25/12, 4, -3, 4/3, -1/4)
FD_GAIN = 32.0 / 3.0


def assert_no_slip(traj, rel=1e-6):
    """Relative slip <= rel, or below the audit's noise floor.

    The audit differentiates exported poses whose integration error is about one tolerance
    unit and not smooth during IDAS's start-up steps; through the one-sided stencil at the
    first samples that gives a slip-speed noise of FD_GAIN * unit / dt (it scales with rtol:
    1.6e-6 relative on a 0.05 m/s wheel at rtol 1e-10, 1e-8 at rtol 1e-12).
    """
    a = traj.audit()
    dt = float(np.min(np.diff(traj.t)))
    floor = FD_GAIN * tol_unit(traj) / dt
    ok = a.slip_speed <= np.maximum(rel * a.centre_speed, floor)
    assert np.all(ok), (a.relative_slip.max(axis=0), floor)
    # away from the first and last two samples (centred stencils) the plain criterion holds
    assert np.max(a.relative_slip[2:-2]) <= rel


def torus_lowest_point(R, c, n, r1, r2):
    """Point of the torus (axle = R[:, 0], centre c) furthest along -n, in closed form.

    The tube's centre circle lies in the wheel plane (normal = axle); its point furthest along
    -n is c - r2 * (unit projection of n on the wheel plane); the torus point is r1 further
    along -n.
    """
    axle = R[:, 0]
    proj = n - (n @ axle) * axle
    return c - r2 * proj / np.linalg.norm(proj) - r1 * n


# --------------------------------------------------------------------------------------------
# shared runs (module cache: each is computed once)
# --------------------------------------------------------------------------------------------

_RUNS: dict = {}


def cached(key, make):
    if key not in _RUNS:
        _RUNS[key] = make()
    return _RUNS[key]


def run_case1(case):
    def make():
        prm = VehicleParams(la=case["la"], ls=case["ls"], r1=case["r1"], r2=case["r2"], p_ahead=case["p_ahead"])
        veh = Vehicle(FlatTerrain(), prm)
        phi3 = steering_for_rates(case["t1"], case["t2"], prm.la, prm.ls)
        pl = veh.place(case["x"], case["y"], case["heading"], phi3)
        traj = VehicleSimulator(veh, [case["t1"], case["t2"], 0.0]).simulate(pl, case["t_end"], 0.01)
        return traj, phi3
    return cached(("case1", case["id"]), make)


def run_skew_coordinated():
    def make():
        veh = Vehicle(ExpressionTerrain(SKEW))
        pl = veh.place(0.0, 0.5, math.pi / 2, steering_for_rates(0.7, 0.1, 1.0, 1.5))
        return VehicleSimulator(veh, [0.7, 0.1, 0.0]).simulate(pl, 20.0, 0.01)
    return cached("skew", make)


def run_scenario(name, t_end):
    def make():
        scen = load_scenario(PROBLEMS / name)
        scen.t_end = t_end
        return scen.run(), scen.params
    return cached(("scenario", name, t_end), make)


# --------------------------------------------------------------------------------------------
# 1. Case 1: flat ground, constant rear rates, steering from paper eq. 10
# --------------------------------------------------------------------------------------------

CASE1 = [
    # the paper's case 1 (physics-notes section 3): tan phi3 = 1.125, yaw rate 0.09 rad/s,
    # axle-midpoint radius 4/3 m, P radius 1.424 m
    dict(id="paper", t1=0.7, t2=0.1, la=1.0, ls=1.5, r1=0.05, r2=0.25, p_ahead=None, a=0.5,
         x=0.0, y=0.5, heading=math.pi / 2, t_end=20.0),
    # theta2' > theta1': turns right; other geometry, heading and start point
    dict(id="right_turn", t1=0.2, t2=0.6, la=0.8, ls=1.2, r1=0.04, r2=0.2, p_ahead=0.3, a=0.3,
         x=1.0, y=-2.0, heading=0.3, t_end=20.0),
    # larger vehicle, P *behind* the rear axle, heading in the third quadrant
    dict(id="long_P_behind", t1=1.0, t2=0.5, la=1.2, ls=2.0, r1=0.06, r2=0.3, p_ahead=-0.25, a=-0.25,
         x=-1.0, y=3.0, heading=-2.0, t_end=15.0),
    # reversing: both rates negative; eq. 10 (atan2) steers the front wheel round to ~pi - 0.36
    dict(id="reverse", t1=-0.3, t2=-0.5, la=1.0, ls=1.5, r1=0.05, r2=0.25, p_ahead=None, a=0.5,
         x=0.0, y=0.0, heading=1.0, t_end=20.0),
]


def case1_reference(case):
    """Closed forms of physics-notes section 3 for a case of CASE1."""
    rho = case["r1"] + case["r2"]
    t1, t2, la, ls, a, h = case["t1"], case["t2"], case["la"], case["ls"], case["a"], case["heading"]
    w = rho * (t1 - t2) / (2 * la)                  # yaw rate
    R = la * (t1 + t2) / (t1 - t2)                  # signed radius of the axle midpoint (left > 0)
    fwd0 = np.array([math.cos(h), math.sin(h)])
    left0 = np.array([-math.sin(h), math.cos(h)])
    mid0 = np.array([case["x"], case["y"]]) - a * fwd0
    C = mid0 + R * left0                            # centre of the turn
    return dict(rho=rho, w=w, R=R, C=C, mid0=mid0, fwd0=fwd0, left0=left0,
                theta3_dot=(t1 + t2) / (2 * math.cos(math.atan2(ls * (t1 - t2), la * (t1 + t2)))))


def test_steering_for_rates_is_paper_eq10():
    # tan phi3 = ls (t1 - t2) / (la (t1 + t2)): the paper's case 1 gives atan(1.125)
    assert steering_for_rates(0.7, 0.1, 1.0, 1.5) == pytest.approx(math.atan(1.125), abs=1e-15)
    assert steering_for_rates(0.2, 0.6, 0.8, 1.2) == pytest.approx(math.atan(1.2 * -0.4 / (0.8 * 0.8)), abs=1e-15)
    assert steering_for_rates(0.5, 0.5, 1.0, 1.5) == 0.0          # straight ahead
    assert steering_for_rates(0.5, -0.5, 1.0, 1.5) == pytest.approx(math.pi / 2, abs=1e-15)  # spin in place


@pytest.mark.compile
@pytest.mark.parametrize("case", CASE1, ids=[c["id"] for c in CASE1])
def test_case1_closed_forms(case):
    traj, phi3 = run_case1(case)
    ref = case1_reference(case)
    t, Rp, P = traj.t, traj.platform_R, traj.platform_p
    unit, steps = tol_unit(traj), n_steps(traj)
    L = abs(ref["R"]) + abs(case["a"]) + case["ls"]          # largest lever arm (m)

    # heading convention at t = 0: forward axis (cos h, sin h, 0), right axis (sin h, -cos h, 0), z up
    h = case["heading"]
    np.testing.assert_allclose(Rp[0], np.array([[math.sin(h), math.cos(h), 0],
                                                [-math.cos(h), math.sin(h), 0],
                                                [0, 0, 1]]), rtol=0, atol=1e-12)

    # tilts stay zero, phi3 stays at eq. 10 (phi3' = 0)
    tilt = np.max(np.abs(traj.joints[:, 3:5]))
    assert tilt / unit <= steps, (tilt, unit, steps)
    np.testing.assert_allclose(traj.joints[:, 5], phi3, rtol=0, atol=1e-14)

    # the platform stays level: z axis up (same bound as the tilts: both are angle errors)
    zdev = np.max(np.abs(Rp[:, :, 2] - [0, 0, 1]))
    assert zdev / unit <= steps, zdev

    # yaw from the exported platform_R (forward axis), unwrapped: h + w t
    yaw = np.unwrap(np.arctan2(Rp[:, 1, 1], Rp[:, 0, 1]))
    err_yaw = np.max(np.abs(yaw - (h + ref["w"] * t)))
    assert err_yaw / unit <= steps, (err_yaw, unit, steps)
    assert abs(ref["w"] * t[-1]) > 0.5                       # the run turns far enough to tell
    assert np.sign(yaw[-1] - yaw[0]) == np.sign(case["t1"] - case["t2"])   # t1 > t2 turns left

    # axle midpoint on its circle about C, at the closed-form position; P on radius sqrt(R^2 + a^2)
    mid = P - Rp @ np.array([0.0, case["a"], 0.0])
    d_mid = np.linalg.norm(mid[:, :2] - ref["C"], axis=1)
    d_P = np.linalg.norm(P[:, :2] - ref["C"], axis=1)
    assert np.max(np.abs(d_mid - abs(ref["R"]))) / unit <= L * steps
    assert np.max(np.abs(d_P - math.hypot(ref["R"], case["a"]))) / unit <= L * steps
    expect = ref["C"] + np.einsum("nij,j->ni", Rz(ref["w"] * t)[:, :2, :2], ref["mid0"] - ref["C"])
    assert np.max(np.abs(mid[:, :2] - expect)) / unit <= L * steps
    if case["id"] == "paper":  # the numbers of physics-notes section 3
        assert ref["w"] == pytest.approx(0.09) and ref["R"] == pytest.approx(4 / 3)
        assert np.mean(d_P) == pytest.approx(1.424, abs=5e-4)

    # height of P: rho (flat ground at z = 0, upright wheels)
    assert np.max(np.abs(P[:, 2] - ref["rho"])) / unit <= L * steps

    # the passive front wheel: its centre moves at (-w ls, v) in platform coordinates
    # (v = rho (t1 + t2)/2), which by eq. 10 is (v / cos phi3) times its rolling direction
    # (-sin phi3, cos phi3); so theta3' = (t1 + t2) / (2 cos phi3), of magnitude
    # sqrt(((t1+t2)/2)^2 + (ls (t1-t2)/(2 la))^2)
    assert abs(ref["theta3_dot"]) == pytest.approx(
        math.hypot((case["t1"] + case["t2"]) / 2, case["ls"] * (case["t1"] - case["t2"]) / (2 * case["la"])))
    err_th3 = np.max(np.abs(traj.joints[:, 2] - ref["theta3_dot"] * t))
    assert err_th3 / unit <= steps

    # and no wheel slips (independent finite-difference audit of the exported poses)
    assert_no_slip(traj)


# --------------------------------------------------------------------------------------------
# 2. Uneven terrain: case 2 (ramp), case 3 (DEM, 5 s) and a skewed analytic terrain
# --------------------------------------------------------------------------------------------

def uneven_run(name):
    if name == "case2_incline":
        return run_scenario("vehicle_case2_incline.toml", 10.0)
    if name == "case3_bumps":
        return run_scenario("vehicle_case3_bumps.toml", 5.0)   # DEM: ~1 s for 5 s, keep it short
    return run_skew_coordinated(), VehicleParams()


UNEVEN = ["case2_incline", "case3_bumps", "skew_coordinated"]


@pytest.mark.compile
@pytest.mark.parametrize("name", UNEVEN)
def test_uneven_terrain_no_slip_and_rigid_closure(name):
    traj, prm = uneven_run(name)
    assert traj.success and len(traj.t) > 100
    N = len(traj.t)
    Rp, P, c, Rw = traj.platform_R, traj.platform_p, traj.wheel_center, traj.wheel_R

    # no slip: independent finite-difference audit of the exported poses (5-point differences at
    # dt = 0.01 s resolve slip to ~1e-8 relative; the model's slip is ~1e-10, see the wheel tests)
    audit = traj.audit()
    per_wheel = audit.relative_slip.max(axis=0)
    assert np.all(per_wheel <= 1e-6), per_wheel
    # and the wheel touches the ground tangentially: wheel normal (closed form of the torus) against
    # the terrain normal (central differences of h, step 1e-5 m: error ~1e-10)
    assert np.max(audit.normal_angle) <= 1e-7

    # platform rotations are rotations
    np.testing.assert_allclose(np.einsum("nji,njk->nik", Rp, Rp), np.broadcast_to(np.eye(3), Rp.shape),
                               rtol=0, atol=1e-12)

    # Closure bound: the 1e-9 (m for centres, and for rotation-matrix entries).  The
    # closure residuals are relations between states that IDAS does not integrate; the model's
    # first-order stabilisation makes position drift decay rather than accumulate, so what is
    # left is the states' local error, about one tolerance unit (rtol |theta| for the spin
    # angles, which reach 5-14 rad here): measured 1.05e-9 at rtol 1e-10 on the DEM, hence the
    # default rtol 1e-11.
    bound = 1e-9

    # wheel centres fixed in the platform (for wheel 1 this holds by construction, since the model
    # defines P from wheel 1; wheels 2 and 3 are the real closure)
    cp = design_centres(prm.la, prm.ls, prm.ahead)
    local = np.einsum("nji,nwj->nwi", Rp, c - P[:, None, :])
    assert np.max(np.abs(local - cp)) <= bound, np.max(np.abs(local - cp), axis=(0, 2))

    # joint structure: R_p^T R_i = M Rz(phi_i) Ry(delta_i) Rx(theta_i), rebuilt here
    expect = joint_rotations(traj.joints)
    rel = np.einsum("nji,nwjk->nwik", Rp, Rw)
    assert np.max(np.abs(rel - expect)) <= bound, np.max(np.abs(rel - expect), axis=(0, 2, 3))

    # paper eq. 6: the three centre distances are constant
    pairs = [(0, 1), (0, 2), (1, 2)]
    dist = np.stack([np.linalg.norm(c[:, i] - c[:, j], axis=1) for i, j in pairs], 1)
    design = np.array([np.linalg.norm(cp[i] - cp[j]) for i, j in pairs])
    np.testing.assert_allclose(dist, np.broadcast_to(design, (N, 3)), rtol=0, atol=bound)
    np.testing.assert_allclose(design, [2 * prm.la, math.hypot(prm.la, prm.ls), math.hypot(prm.la, prm.ls)])
    # and the exported closure columns d12, d13, d23 are these residuals
    d_cols = traj.closure[:, [list(traj.closure_names).index(k) for k in ("d12", "d13", "d23")]]
    np.testing.assert_allclose(d_cols, dist - design, rtol=0, atol=1e-12)

    # the terrain is felt: the passive tilts move
    assert np.max(np.abs(traj.joints[:, 3:5])) > 1e-3


@pytest.mark.compile
def test_case2_wheels_stay_on_their_pieces():
    # the scenario's premise (its comment): wheel 1 on the incline proper (x > 0.7), wheels 2
    # and 3 on the flat part (x < 0.3), so no wheel crosses the blend inside these 10 s
    traj, _ = run_scenario("vehicle_case2_incline.toml", 10.0)
    xs = traj.contact_coords[:, :, 2]
    assert np.all(xs[:, 0] > 0.7) and np.all(xs[:, 1:] < 0.3)
    # on the incline the contact height is tan(10 deg) (x - 0.5) (the ramp's closed form there)
    z1 = traj.contact_point[:, 0, 2]
    np.testing.assert_allclose(z1, math.tan(math.radians(10)) * (xs[:, 0] - 0.5), rtol=0, atol=1e-12)


@pytest.mark.compile
def test_skewed_terrain_tilts_come_from_the_terrain_only():
    # same inputs and coordinated steering (eq. 10) on flat ground and on the skewed terrain: on
    # flat ground the tilts stay at integration-error level (case-1 bound steps * unit); on the
    # terrain (amplitude 0.05 m, slopes up to ~0.1) they reach the 1e-2 rad the terrain asks for
    flat, _ = run_case1(CASE1[0])
    skew = run_skew_coordinated()
    flat_tilt = np.max(np.abs(flat.joints[:, 3:5]))
    assert flat_tilt <= n_steps(flat) * tol_unit(flat)
    skew_tilt = np.max(np.abs(skew.joints[:, 3:5]))
    assert skew_tilt > 1e-3
    assert skew_tilt > 1e5 * flat_tilt


# --------------------------------------------------------------------------------------------
# 3. Gruebler count on uneven terrain
# --------------------------------------------------------------------------------------------

CONFIGS = [(0.0, 0.5, math.pi / 2, 0.0, 0.0, 0.0),
           (0.7, 2.0, 1.9, 0.35, 0.04, -0.03),
           (-1.0, 3.5, 1.2, -0.5, 0.0, 0.0)]


@pytest.fixture(scope="module")
def dem_vehicle():
    return Vehicle(DEMTerrain.from_file(BUMPS))


@pytest.fixture(scope="module")
def skew_vehicle():
    return Vehicle(ExpressionTerrain(SKEW))


def numpy_contact_slip(traj0, z, u):
    """Velocity of each wheel's material point at its contact, from the exported pose at t = 0 and
    the platform twist / joint rates (z, u), with the wheel's angular velocity taken by central
    differences of R_i(s) = exp([Omega] s) R_p M Rz(phi_i(s)) Ry(delta_i(s)) Rx(theta_i(s))."""
    Om, V = z[0:3], z[3:6]
    rates = np.array([u[0], u[1], z[6], z[7], z[8], u[2]])   # theta1..3, delta1, delta2, phi3 (z: theta3', delta1', delta2')
    Rp, P = traj0.platform_R[0], traj0.platform_p[0]
    q0 = traj0.joints[0]
    h = 1e-5
    out, speeds = [], []
    for i in range(3):
        def Ri(s):
            return rodrigues(Om, s) @ Rp @ joint_rotations((q0 + s * rates)[None])[0, i]
        Rdot = (Ri(h) - Ri(-h)) / (2 * h)
        omega = vee_skew(Rdot @ Ri(0).T)
        c, p = traj0.wheel_center[0, i], traj0.contact_point[0, i]
        cdot = V + np.cross(Om, c - P)
        out.append(cdot + np.cross(omega, p - c))
        speeds.append(np.linalg.norm(cdot))
    return np.array(out), np.array(speeds)


@pytest.mark.compile
@pytest.mark.parametrize("terrain", ["dem", "skew"])
@pytest.mark.parametrize("cfg", CONFIGS, ids=["start", "steered_tilted", "steered_right"])
def test_gruebler_count_three_dof_for_three_inputs(terrain, cfg, request):
    veh = request.getfixturevalue(f"{terrain}_vehicle")
    pl = veh.place(*cfg)
    assert pl.residual < 1e-9
    u0 = np.array([0.5, 0.4, 0.1])
    # independent count (physics-notes section 4): platform 6 + joints 6 = 12 velocities;
    # 3 contacts x (2 no-slip + 1 no-separation) = 9 velocity constraints
    n_vel, n_con = 6 + 6, 3 * (2 + 1)
    G = np.array(veh.constraint_jacobian(pl.x0, u0))
    assert G.shape == (n_con, n_vel)
    s = np.linalg.svd(G, compute_uv=False)
    assert s[-1] / s[0] > 1e-8                          # full row rank 9
    null_dim = n_vel - int(np.sum(s > 1e-8 * s[0]))
    assert null_dim == 3 == len(u0)                     # 3 instantaneous DOF for 3 inputs
    A, b = veh.velocity_system(pl.x0, u0)
    A, b = np.array(A), np.array(b).ravel()
    np.testing.assert_array_equal(A, G[:, :9])
    sa = np.linalg.svd(A, compute_uv=False)
    assert sa[-1] / sa[0] > 1e-8                        # the passive/platform block is regular

    # what A z = b means, checked without the model: the solved twist and passive rates make every
    # wheel's contact point (material) velocity vanish, by finite differences of poses built here
    # (central differences, h = 1e-5 s: error ~h^2 |omega|^3 + 1e-16/h, below 1e-9 relative)
    z = veh.solve_velocities(pl.x0, u0)
    sim = VehicleSimulator(veh, list(u0))
    traj0 = sim.trajectory(np.array([0.0]), pl.x0[None, :])
    # the exported pose at the placement has the documented joint structure
    rel = np.einsum("ji,wjk->wik", traj0.platform_R[0], traj0.wheel_R[0])
    np.testing.assert_allclose(rel, joint_rotations(traj0.joints)[0], rtol=0, atol=1e-12)
    slip, speed = numpy_contact_slip(traj0, z, u0)
    assert np.all(speed > 0.05)                         # the wheels do move (rates ~0.5 rad/s, rho 0.3)
    assert np.max(np.linalg.norm(slip, axis=1) / speed) <= 1e-8


# --------------------------------------------------------------------------------------------
# 4. Placement
# --------------------------------------------------------------------------------------------

def placed_traj(veh, pl):
    return VehicleSimulator(veh, [0.0, 0.0, 0.0]).trajectory(np.array([0.0]), pl.x0[None, :])


@pytest.mark.compile
@pytest.mark.parametrize("x, y, heading, phi3", [(0.0, 0.5, math.pi / 2, 0.0), (1.5, -2.0, 2.5, 0.4),
                                                 (-3.0, 4.0, -2.8, -0.6), (0.2, 0.1, 0.0, 1.2)])
def test_placement_on_flat_ground(flat_vehicle, x, y, heading, phi3):
    veh = flat_vehicle
    prm = veh.params
    rho = prm.r1 + prm.r2
    pl = veh.place(x, y, heading, phi3)
    assert pl.residual < 1e-9
    # P at (x, y, rho); R_p = Rz(heading - pi/2) (level platform)
    np.testing.assert_allclose(pl.platform_p, [x, y, rho], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pl.platform_R, Rz(heading - math.pi / 2), rtol=0, atol=1e-12)
    q = pl.x0[:15].reshape(3, 5)
    # contact on the tread: u = pi/2, v = 3 pi/2 (physics-notes: the paper's start point)
    np.testing.assert_allclose(wrap(q[:, 0] - math.pi / 2), 0, atol=1e-10)
    np.testing.assert_allclose(wrap(q[:, 1] - 3 * math.pi / 2), 0, atol=1e-10)
    # ground contacts right below the design centres
    cp = design_centres(prm.la, prm.ls, prm.ahead)
    ground = np.array([x, y]) + (Rz(heading - math.pi / 2) @ cp.T).T[:, :2]
    np.testing.assert_allclose(q[:, 2:4], ground, rtol=0, atol=1e-10)
    # psi: R_0w = F2 R12(psi) F1^T with F2 = I, F1 = diag(-1, 1, -1) at (pi/2, 3pi/2) gives
    # R_0w = Rz(pi - psi); the joints give R_0w = Rz(heading - pi/2) M Rz(phi) = Rz(heading + pi/2 + phi),
    # so psi = pi/2 - heading - phi
    phis = np.array([0.0, 0.0, phi3])
    np.testing.assert_allclose(wrap(q[:, 4] - (math.pi / 2 - heading - phis)), 0, atol=1e-10)
    assert np.all(np.abs(q[:, 4]) <= math.pi)                # stored wrapped
    np.testing.assert_allclose(pl.x0[15:], [0, 0, 0, 0, 0, phi3], atol=0)
    # exported wheel rotations: R_p M Rz(phi_i)
    tr = placed_traj(veh, pl)
    np.testing.assert_allclose(tr.wheel_R[0], Rz(heading - math.pi / 2) @ M @ Rz(phis), rtol=0, atol=1e-10)


@pytest.mark.compile
def test_placement_with_tilted_rear_wheels(flat_vehicle):
    # Both rear wheels tilted by d about the platform's forward axis (pitched by p, no roll by
    # symmetry).  With heading pi/2 the world is the yawed frame, and wheel i's axle is
    # a = Rx(p) M Ry(d) e_x = (-cos d, sin p sin d, -cos p sin d).  A torus with axle a rests on
    # the plane z = 0 with its centre at r1 + r2 sqrt(1 - a_z^2); the front wheel (axle (-1, 0, 0))
    # at r1 + r2.  The pitch closes the triangle: sin p = (h_front - h_rear) / ls, a fixed point
    # found here by iteration; P (a ahead of the axle) is at h_rear + a sin p.
    veh, d = flat_vehicle, 0.2
    prm = veh.params
    pl = veh.place(0.0, 0.5, math.pi / 2, 0.0, d, d)
    assert pl.residual < 1e-9
    p = 0.0
    for _ in range(50):
        h_rear = prm.r1 + prm.r2 * math.sqrt(1 - (math.cos(p) * math.sin(d)) ** 2)
        p = math.asin((prm.r1 + prm.r2 - h_rear) / prm.ls)
    # close to, but not equal to, the small-pitch value r2 (1 - cos d) / ls (3.1e-8 rad apart)
    assert p == pytest.approx(prm.r2 * (1 - math.cos(d)) / prm.ls, abs=1e-7)
    assert pl.platform_p[2] == pytest.approx(h_rear + prm.ahead * math.sin(p), abs=1e-12)
    np.testing.assert_allclose(pl.platform_R, Rx(p), atol=1e-12)
    tr = placed_traj(veh, pl)
    np.testing.assert_allclose(tr.wheel_center[0, :, 2], [h_rear, h_rear, prm.r1 + prm.r2], atol=1e-12)
    # each exported contact point is the torus' lowest point, and that is on the ground (z = 0)
    for i in range(3):
        low = torus_lowest_point(tr.wheel_R[0, i], tr.wheel_center[0, i], np.array([0, 0, 1.0]), prm.r1, prm.r2)
        np.testing.assert_allclose(low, tr.contact_point[0, i], atol=1e-12)
        assert abs(low[2]) < 1e-12
    # positive tilt leans the top of the wheel to the platform's left (-x here): the contact lies to
    # the right (+x) of the centre, by r2 |a_z| |a_x| / sqrt(1 - a_z^2)
    az, ax = math.cos(p) * math.sin(d), math.cos(d)
    dx = tr.contact_point[0, :2, 0] - tr.wheel_center[0, :2, 0]
    np.testing.assert_allclose(dx, prm.r2 * az * ax / math.sqrt(1 - az ** 2), atol=1e-12)
    assert np.all(dx > 0)


@pytest.mark.compile
@pytest.mark.parametrize("heading", [math.pi / 2, 0.0, 2.2])
def test_placement_on_inclined_plane(heading):
    s = 0.1
    veh = Vehicle(InclinedPlane(slope=s, downhill=(0, -1)))   # h = tan(s) y
    prm = veh.params
    rho = prm.r1 + prm.r2
    pl = veh.place(0.3, 1.0, heading)
    assert pl.residual < 1e-9
    n = np.array([0.0, -math.sin(s), math.cos(s)])            # plane normal
    np.testing.assert_allclose(pl.platform_R[:, 2], n, rtol=0, atol=1e-12)
    # the forward axis points along the heading, horizontally
    f = pl.platform_R[:, 1]
    assert math.atan2(f[1], f[0]) == pytest.approx(float(wrap(heading)), abs=1e-12)
    if heading == math.pi / 2:                                # straight uphill: pitch = slope
        np.testing.assert_allclose(f, [0, math.cos(s), math.sin(s)], atol=1e-12)
    # upright wheels: the centres (and P) are rho from the plane along its normal
    assert pl.platform_p[2] == pytest.approx(math.tan(s) * 1.0 + rho / math.cos(s), abs=1e-12)
    tr = placed_traj(veh, pl)
    for i in range(3):
        low = torus_lowest_point(tr.wheel_R[0, i], tr.wheel_center[0, i], n, prm.r1, prm.r2)
        np.testing.assert_allclose(low, tr.contact_point[0, i], atol=1e-12)
        assert low[2] == pytest.approx(math.tan(s) * low[1], abs=1e-12)
    # closure holds at the placement (all 15 residuals)
    assert np.max(np.abs(tr.closure)) < 1e-9


def test_placement_errors():
    box = Vehicle(FlatTerrain(domain=((-1, 1), (-1, 1))))
    with pytest.raises(PlacementError, match=r"P = \(5, 0\).*outside") as info:
        box.place(5.0, 0.0, math.pi / 2)
    assert "x in [-1, 1], y in [-1, 1]" in str(info.value)
    # P inside, the front wheel (1.5 m ahead of the axle, P 0.5 ahead) outside: y = 0.2 + 1.0 = 1.2
    narrow = Vehicle(FlatTerrain(domain=((-2, 2), (-2, 1))))
    with pytest.raises(PlacementError, match="wheel 3") as info:
        narrow.place(0.0, 0.2, math.pi / 2)
    assert "wheel 1" not in str(info.value) and "wheel 2" not in str(info.value)
    # heading 0 (forward = +x, right = -y): wheel 1 at y = -1.2 - la = -2.2 is off, P and the
    # other wheels are inside
    with pytest.raises(PlacementError, match="wheel 1") as info:
        narrow.place(0.0, -1.2, 0.0)
    assert isinstance(info.value, ValueError)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="`x`"):
            box.place(bad, 0.0, 0.0)
    with pytest.raises(ValueError, match="`heading`"):
        box.place(0.0, 0.0, float("nan"))


# --------------------------------------------------------------------------------------------
# 5. Runs that stop
# --------------------------------------------------------------------------------------------

# straight ahead at 0.5 rad/s with rho = 0.3: 0.15 m/s.  P starts at y = 0.5, so the front
# wheel's contact starts at y = 0.5 - ls/3 + ls = 1.5 and crosses y = 2.5 at t* = 1 / 0.15 s
DOMAIN_YMAX = 2.5
T_CROSS = (DOMAIN_YMAX - 1.5) / 0.15


@pytest.mark.compile
def test_driving_off_the_domain_stops_with_the_partial_run():
    veh = Vehicle(FlatTerrain(domain=((-5, 5), (-5, DOMAIN_YMAX))))
    pl = veh.place(0.0, 0.5, math.pi / 2)
    dt = 0.01
    part = VehicleSimulator(veh, [0.5, 0.5, 0.0]).simulate(pl, 10.0, dt)
    assert part.success is False and part.status == "domain"
    msg = part.message
    assert "wheel 3" in msg and "\n" not in msg
    m = re.search(r"at t = ([0-9.]+) s", msg)
    assert m, msg
    # the message names the first sample past t*; the run ends at the last sample before it
    assert T_CROSS < float(m.group(1)) <= T_CROSS + dt + 1e-9
    assert part.t[-1] <= T_CROSS < part.t[-1] + dt + 1e-9
    assert len(part.t) == int(math.floor(T_CROSS / dt)) + 1
    xy = part.contact_coords[:, :, 2:4]
    assert np.all(xy[..., 1] <= DOMAIN_YMAX)
    # the partial run is the straight-line motion: P_y = 0.5 + 0.15 t, front contact 1.5 + 0.15 t
    # (bound as in case 1: lever arm ls times steps times one tolerance unit)
    bound = veh.params.ls * n_steps(part) * tol_unit(part)
    np.testing.assert_allclose(part.platform_p[:, 1], 0.5 + 0.15 * part.t, rtol=0, atol=bound)
    np.testing.assert_allclose(xy[:, 2, 1], 1.5 + 0.15 * part.t, rtol=0, atol=bound)
    np.testing.assert_allclose(xy[:, :2, 1], np.broadcast_to((0.15 * part.t)[:, None], (len(part.t), 2)),
                               rtol=0, atol=bound)


def test_singular_velocity_at_perpendicular_front_wheel(flat_vehicle):
    # With phi3 = pi/2 the front wheel's rolling direction is the platform's x axis. Then the
    # platform can translate sideways with the rear wheels locked (their contacts slide sideways
    # through the passive tilts delta1', delta2' -- a tilt rate moves a torus' contact laterally)
    # and the front wheel rolling along x (theta3'): a non-zero z with A z = 0.  So A is singular,
    # whatever the inputs; spin-in-place rates (t1 = -t2) even ask for exactly this steering by eq. 10.
    veh = flat_vehicle
    u = [0.5, -0.5, 0.0]
    pl = veh.place(0.0, 0.5, math.pi / 2, steering_for_rates(0.5, -0.5, 1.0, 1.5))
    A = np.array(veh.velocity_system(pl.x0, u)[0])
    _, s, Vt = np.linalg.svd(A)
    assert s[-1] / s[0] < 1e-12
    nullv = Vt[-1] / np.max(np.abs(Vt[-1]))
    Om, V = nullv[0:3], nullv[3:6]
    assert np.max(np.abs(Om)) < 1e-12                     # no rotation
    assert abs(V[0]) > 0.1 and np.max(np.abs(V[1:])) < 1e-12  # sideways translation (platform x = world x)
    assert nullv[6] == pytest.approx(nullv[7], abs=1e-12) and abs(nullv[8]) > 0.1
    # away from pi/2 the system is regular, and its conditioning falls as phi3 -> pi/2
    ratios = []
    for ph in (0.0, 1.0, 1.5):
        A = np.array(veh.velocity_system(veh.place(0.0, 0.5, math.pi / 2, ph).x0, u)[0])
        sv = np.linalg.svd(A, compute_uv=False)
        ratios.append(sv[-1] / sv[0])
    assert ratios[0] > ratios[1] > ratios[2] > 1e-3

    with pytest.raises(SimulationError) as info:
        veh.solve_velocities(pl.x0, u, t=3.5)
    assert info.value.cause == "singular_velocity" and "t = 3.5 s" in str(info.value)
    with pytest.raises(SimulationError) as info:
        VehicleSimulator(veh, u).simulate(pl, 1.0, 0.01)
    assert info.value.cause == "singular_velocity"
    assert "t = 0 s" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.compile
def test_steering_into_the_singularity_is_reported_as_singular_velocity(flat_vehicle):
    # phi3 = pi/2 - 0.2 + 0.1 t reaches the singular steering pi/2 at t_s = 2 s (spin in place, so
    # the inputs are consistent there); IDAS cannot pass the singular point.
    veh = flat_vehicle
    pl = veh.place(0.0, 0.5, math.pi / 2, math.pi / 2 - 0.2)
    part = VehicleSimulator(veh, [0.5, -0.5, 0.1]).simulate(pl, 4.0, 0.01)
    t_s = 2.0
    assert t_s - 0.02 <= part.t[-1] <= t_s                # it stops there, not earlier or later
    assert part.success is False and part.status == "singular_velocity", part.message
    times = [float(v) for v in re.findall(r"t = ([0-9.]+) s", part.message)]
    assert any(abs(v - t_s) <= 0.02 for v in times), part.message


@pytest.mark.compile
def test_idas_failure_names_time_and_idas_message(flat_vehicle):
    pl = flat_vehicle.place(0.0, 0.5, math.pi / 2)
    part = VehicleSimulator(flat_vehicle, [0.5, 0.4, 0.0], IntegratorOptions(max_num_steps=3)).simulate(pl, 1.0, 0.01)
    msg = part.message
    assert part.success is False and part.status == "integrator"
    assert "\n" not in msg
    # 3 steps cannot cover the first 0.01 s from a cold start: only t = 0 is computed
    assert part.t.tolist() == [0.0]
    assert "after t = 0 s" in msg
    assert "IDA_TOO_MUCH_WORK" in msg and "IDAS" in msg


# --------------------------------------------------------------------------------------------
# 6. The exported file
# --------------------------------------------------------------------------------------------

@pytest.mark.compile
def test_vehicle_npz_export(tmp_path):
    traj, _ = run_case1(CASE1[0])
    N = len(traj.t)
    assert N == 2001                                      # 20 s at 0.01 s
    path = traj.to_npz(tmp_path / "run.npz")
    with np.load(path) as d:
        data = {k: d[k] for k in d.files}
    shapes = {"t": (N,), "r1": (), "r2": (), "wheel_R": (N, 3, 3, 3), "wheel_center": (N, 3, 3),
              "contact_point": (N, 3, 3), "ground_normal": (N, 3, 3), "contact_coords": (N, 3, 5),
              "platform_R": (N, 3, 3), "platform_p": (N, 3), "joints": (N, 6), "closure": (N, 15)}
    for key, shape in shapes.items():
        assert key in data, key
        assert data[key].shape == shape, (key, data[key].shape)
    assert data["joint_names"].tolist() == JOINTS
    assert data["closure_names"].tolist() == CLOSURE
    assert float(data["r1"]) == 0.05 and float(data["r2"]) == 0.25
    np.testing.assert_allclose(data["t"], np.linspace(0, 20, N), rtol=0, atol=1e-12)
    for key in ("wheel_R", "platform_p", "joints", "closure"):
        np.testing.assert_array_equal(data[key], getattr(traj, key))
    # flat ground: every ground normal is +z
    np.testing.assert_allclose(data["ground_normal"], np.broadcast_to([0, 0, 1.0], (N, 3, 3)), atol=1e-14)
    # the file alone is enough to re-check the joint structure
    rel = np.einsum("nji,nwjk->nwik", data["platform_R"], data["wheel_R"])
    np.testing.assert_allclose(rel, joint_rotations(data["joints"]), rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.compile
def test_case3_over_the_papers_20_s_is_slip_free_through_its_fast_transient():
    # With the paper's uncoordinated inputs the rear tilts pass 2 rad and, near t = 13 s, wheel 1
    # swings over quickly (its centre reaches ~2.2 m/s while P moves at ~0.15 m/s).  Finite
    # differences at 0.01 s cannot follow that (their error grows like dt^4 times the fifth
    # derivative); at 1e-4 s they resolve it.  Slip-free means: <= 1e-6 everywhere at a grid
    # fine enough for the motion.
    from wmr_casadi.results.audit import audit_poses
    scen = load_scenario(PROBLEMS / "vehicle_case3_bumps.toml")
    veh = scen.vehicle()
    pl = veh.place(**scen.initial)
    fine = np.arange(12.0, 13.5 + 1e-12, 1e-4)
    times = np.r_[np.linspace(0.0, 11.9, 1191), fine, np.linspace(13.6, 20.0, 641)]
    traj = VehicleSimulator(veh, scen.inputs).simulate(pl, times=times)
    assert traj.success and traj.t[-1] == 20.0
    assert np.max(np.abs(traj.joints[:, 3:5])) > 1.5          # the tilts do pass 1.5 rad
    assert traj.max_closure_residual() <= 1e-9
    for lo, hi in ((0.0, 11.9), (12.0, 13.5), (13.6, 20.0)):
        m = (traj.t >= lo - 1e-9) & (traj.t <= hi + 1e-9)
        a = audit_poses(traj.t[m], traj.wheel_R[m], traj.wheel_center[m], traj.contact_point[m], traj.r1,
                        traj.r2, terrain=traj.terrain, ground_normal=traj.ground_normal[m])
        assert a.max_relative_slip <= 1e-6, (lo, hi, a.max_relative_slip)
    # the transient is real: the wheel-1 centre is ten times faster than P there
    m = (traj.t >= 12.0) & (traj.t <= 13.5)
    v1 = np.linalg.norm(np.diff(traj.wheel_center[m, 0], axis=0), axis=1) / 1e-4
    assert v1.max() > 1.0


@pytest.mark.compile
@pytest.mark.parametrize("terrain", ["dem", "skew"])
def test_compiled_outputs_agree_with_the_virtual_machine(terrain, request):
    # the output stage compiled (poses, closure, kmin, velocity system and slip from the span rows
    # on a DEM) gives the numbers of the model's Functions in CasADi's virtual machine
    veh = request.getfixturevalue(f"{terrain}_vehicle")
    scen = load_scenario(PROBLEMS / "vehicle_case3_bumps.toml")
    pl = veh.place(**scen.initial)
    fast = VehicleSimulator(veh, scen.inputs)
    vm = VehicleSimulator(veh, scen.inputs, IntegratorOptions(jit=False))
    traj = fast.simulate(pl, 4.0, 0.01)
    assert traj.success
    assert fast._samplers()["state"].is_a("External")   # compiled (a C compiler is part of the test setup)
    X = np.concatenate([traj.contact_coords.reshape(len(traj.t), -1), traj.joints], 1)
    Z = np.stack([veh.solve_velocities(x, u, t) for x, u, t in zip(X, traj.inputs, traj.t)])
    a, b = fast.trajectory(traj.t, X, Z), vm.trajectory(traj.t, X, Z)
    for name in ("wheel_R", "wheel_center", "contact_point", "ground_normal", "platform_R", "platform_p",
                 "closure", "kmin", "slip_speed"):
        u, v = getattr(a, name), getattr(b, name)
        assert u.shape == v.shape, name
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(v).max()), err_msg=name)
    for u, v in zip(fast._state_samples(X, traj.t)[1:3], vm._state_samples(X, traj.t)[1:3]):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-12 * np.abs(v).max())
    # the ratio bound decides as the SVD does
    A = vm._state_samples(X, traj.t)[1]
    s = np.linalg.svd(A, compute_uv=False)
    exact = s[:, -1] / s[:, 0]
    bound = VehicleSimulator._singular_ratios(A)
    assert np.all(bound <= exact * (1 + 1e-12)) and np.all(bound >= exact / veh.nz)
    near = A.copy()
    near[0, :, 0] = near[0, :, 1] * (1 + 1e-13)   # two columns all but equal: the SVD's ratio is reported
    r = VehicleSimulator._singular_ratios(near)
    s0 = np.linalg.svd(near[0], compute_uv=False)
    assert r[0] == s0[-1] / s0[0] and r[0] <= 1e-9


def test_a_placement_that_fails_by_the_edge_of_a_dem_says_so():
    # P 0.5 m ahead of the rear axle at y = 0.5: the rear wheels stand on the DEM's edge y = 0, where
    # the spline ends (the jet is zero outside), and Newton does not converge on this rough field
    from wmr_casadi.grids.generate import generate_terrain
    x, y, z = generate_terrain((0.0, 4.0, 0.0, 6.5), 0.05, 0.03, 0.5, seed=1)
    veh = Vehicle(DEMTerrain(x + 500000.0, y + 4500000.0, z))          # UTM-like: a local origin
    with pytest.raises(PlacementError) as info:
        veh.place(500002.0, 4500000.5, math.pi / 2)
    msg = str(info.value)
    assert msg.startswith("placement: no consistent placement found at P = (500002, 4500000.5)"), msg
    assert "wheel 1 is within its outer radius (0.3 m) of the terrain's edge" in msg, msg
