"""One vehicle description, the 6-DOF vehicle, and the slip that other designs pay (issue 6).

References: Gruebler's count written out here (F = 6 (n - j - 1) + sum f, paper eq. 4), the
paper's 3-DOF vehicle (whose motion a 6-DOF vehicle must be able to repeat), poses rebuilt in
numpy from the documented conventions (tests/test_vehicle.py), and the independent
finite-difference audit of the exported poses.  The least-slip solution is checked against a
slip computed here from the exported pose and the rates, not from the model's equations.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.apps import cli
from wmr_casadi.models.description import VehicleDescription, Wheel
from wmr_casadi.models.designs import DESIGNS, design
from wmr_casadi.apps.compare import compare_designs
from wmr_casadi.errors import InputError
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle, VehicleParams, steering_for_rates
from wmr_casadi.simulation.vehicle import VehicleSimulator
from helpers import M, Rx, Ry, Rz, rodrigues, tol_unit, vee_skew

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BUMPS = PROBLEMS / "bumps.npz"
PRM = VehicleParams()
SLIP_FREE = ("torus_tilt", "disk_vla_caster")
MUST_SLIP = ("torus_locked", "disk_fixed_axle", "disk_vla")


def gruebler(joints_per_wheel):
    """Gruebler's criterion for the instantaneous mechanism: links ground + platform + one per
    joint; joints: the free joints and one 3-DOF rolling contact per wheel."""
    K, W = sum(joints_per_wheel), len(joints_per_wheel)
    n, j, sum_f = 2 + K, K + W, K + 3 * W
    return 6 * (n - j - 1) + sum_f


# --------------------------------------------------------------------------------------------
# 1. The description and its DOF count
# --------------------------------------------------------------------------------------------

def test_gruebler_counts_of_the_designs():
    # free joints per wheel (spin, tilt, steer, axle that are not locked)
    expect = {"torus_tilt": [2, 2, 2],        # paper: n = 8, j = 9, sum f = 15, F = 3
              "torus_locked": [1, 1, 2], "disk_fixed_axle": [1, 1, 2],
              "disk_vla": [2, 1, 2], "disk_vla_caster": [2, 1, 2]}
    for name in DESIGNS:
        d = design(name, PRM)
        g = d.gruebler()
        assert g["dof"] == gruebler(expect[name]), name
    g = design("torus_tilt", PRM).gruebler()
    assert (g["n"], g["j"], g["sum_f"], g["dof"]) == (8, 9, 15, 3)        # the paper's figures
    g6 = PRM.description("6dof").gruebler()
    assert (g6["n"], g6["j"], g6["sum_f"], g6["dof"]) == (11, 12, 18, 6)  # paper, 6-DOF section
    assert design("disk_vla", PRM).gruebler()["dof"] == 2                 # the count
    assert PRM.description("6dof").actuated == ("theta1", "theta2", "theta3", "phi1", "phi2", "phi3")
    assert PRM.description("6dof").passive == ("delta1", "delta2", "delta3")


def test_wrong_number_of_actuated_joints_says_how_many_are_needed():
    m = PRM.centres()
    # tilts locked: F = 1, but theta1, theta2, phi3 are actuated (too many)
    with pytest.raises(InputError, match=r"needs exactly 1 actuated joint"):
        VehicleDescription([Wheel(m[0]), Wheel(m[1]), Wheel(m[2], spin="passive", steer="actuated")])
    # the 3-DOF vehicle with a passive caster in front: F = 3, only 2 actuated (too few)
    with pytest.raises(InputError, match=r"needs exactly 3 actuated joint\(s\)") as err:
        VehicleDescription([Wheel(m[0], tilt="passive"), Wheel(m[1], tilt="passive"),
                            Wheel(m[2], spin="passive", steer="passive", trail=0.1)])
    assert "Gruebler" in str(err.value) and "but 2 actuated" in str(err.value)
    # least-slip mode still needs at least F inputs
    with pytest.raises(InputError, match=r"needs at least 3"):
        VehicleDescription([Wheel(m[0], tilt="passive"), Wheel(m[1], tilt="passive"),
                            Wheel(m[2], spin="passive", steer="passive", trail=0.1)], slip="least")


@pytest.mark.parametrize("kw, match", [
    ({"spin": "locked"}, "cannot be locked"), ({"tilt": "free"}, "must be one of"),
    ({"shape": "cube"}, "shape"), ({"r1": 0.3, "r2": 0.25}, "0 < r1 < r2"),
    ({"steer": "passive"}, "trail"), ({"trail": -0.1}, "trail"), ({"mount": [0, 1]}, "mount")])
def test_bad_wheel_descriptions(kw, match):
    m = PRM.centres()
    args = {"mount": m[0], "tilt": "passive"}
    args.update(kw)
    with pytest.raises((InputError, TypeError), match=match):
        VehicleDescription([Wheel(**args), Wheel(m[1], tilt="passive"),
                            Wheel(m[2], spin="passive", steer="actuated")])


def test_placement_rejects_a_joint_the_vehicle_lacks():
    veh = Vehicle(FlatTerrain(), design("torus_locked", PRM))
    with pytest.raises(InputError, match=r"no joint `delta1`.*settable joints: \['phi3'\]"):
        veh.place(0.0, 0.0, math.pi / 2, delta1=0.1)


# --------------------------------------------------------------------------------------------
# 2. Flat ground with the steering of paper eq. 10: every design is slip-free
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def flat_comparison():
    t1, t2 = 0.7, 0.1
    phi = steering_for_rates(t1, t2, PRM.la, PRM.ls)
    return compare_designs(FlatTerrain(), [t1, t2, 0.0], {"x": 0.0, "y": 0.0, "heading": math.pi / 2, "phi3": phi},
                           5.0)


@pytest.mark.compile
def test_flat_ground_all_designs_slip_free(flat_comparison):
    for name in DESIGNS:
        run = flat_comparison.runs[name]
        assert run.success, (name, run.message)
        traj = run.trajectory
        # the model's least slip: zero up to the states' error, which the stabilisation (gamma = 5/s)
        # turns into velocity errors of gamma * a few tolerance units (m/s)
        assert run.figures["max_slip_speed"] <= 10 * PRM.gamma * tol_unit(traj), name
        # and the independent audit of the poses agrees
        assert traj.audit().max_relative_slip <= 1e-6, name
    # the VLA keeps its axle length on flat ground (no lateral mismatch to take up)
    for name in ("disk_vla", "disk_vla_caster"):
        f = flat_comparison.runs[name].figures
        assert abs(f["axle_length_min"] - 2 * PRM.la) <= 1e-8 and abs(f["axle_length_max"] - 2 * PRM.la) <= 1e-8


# --------------------------------------------------------------------------------------------
# 3. The bicubic terrain: who slips and who does not
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bumps_comparison():
    scen = load_scenario(PROBLEMS / "compare_bumps.toml")
    return compare_designs(scen.terrain, scen.inputs, scen.initial, 5.0, params=scen.params)


@pytest.mark.compile
def test_bumps_slip_free_designs_pass_the_audit(bumps_comparison):
    for name in SLIP_FREE:
        run = bumps_comparison.runs[name]
        assert run.success, run.message
        assert run.trajectory.audit().max_relative_slip <= 1e-6, name
        # closure of the wheel centres and orientations within the 1e-9
        assert run.trajectory.max_closure_residual() <= 1e-9, name
    # the caster really steers and the VLA's axle really slides
    caster = bumps_comparison.runs["disk_vla_caster"].trajectory
    phi = caster.joints[:, caster.joint_names.index("phi3")]
    assert np.ptp(phi) > 1e-3
    f = bumps_comparison.runs["disk_vla_caster"].figures
    lengths = np.linalg.norm(caster.wheel_center[:, 0] - caster.wheel_center[:, 1], axis=1)
    assert f["axle_length_min"] == pytest.approx(lengths.min(), abs=1e-12)
    assert f["axle_length_max"] - f["axle_length_min"] > 1e-4


@pytest.mark.compile
def test_bumps_locked_and_fixed_designs_slip_well_above_the_floor(bumps_comparison):
    floor = max(bumps_comparison.runs[n].trajectory.audit().max_relative_slip for n in SLIP_FREE)
    for name in MUST_SLIP:
        run = bumps_comparison.runs[name]
        assert run.success, run.message
        a = run.trajectory.audit()
        assert a.max_relative_slip > 1e3 * floor and a.max_relative_slip > 1e-4, name
        # the model's slip speed is what the poses show (independent finite differences)
        model = run.trajectory.slip_speed
        audit = a.slip_speed
        inner = slice(5, -5)   # the audit's interior (centred) stencils
        np.testing.assert_allclose(audit[inner], model[inner], rtol=0, atol=1e-3 * model.max())
        # and it keeps every wheel in contact while slipping
        assert np.max(np.abs(a.torus_distance)) <= 1e-9
        assert run.figures["slip_per_metre"] > 0


def _slip_numpy(traj, k, z, u, desc):
    """Material velocity at each contact from the exported pose at sample k, the platform twist
    z[:6] and the joint rates, with each wheel's angular velocity by central differences of
    R_i(s) = exp([Omega] s) R_p M Rz(phi_i(s)) Ry(delta_i(s)) Rx(theta_i(s))  (no axle, no trail)."""
    Om, V = z[0:3], z[3:6]
    Rp, P = traj.platform_R[k], traj.platform_p[k]
    vals = dict(zip(traj.joint_names, traj.joints[k]))
    rates = dict(zip(desc.actuated, u))
    rates.update(dict(zip(desc.passive, z[6:6 + len(desc.passive)])))
    h = 1e-5
    out = []
    for i, w in enumerate(desc.wheels):
        def ang(sym, s, default=0.0):
            name = f"{sym}{i + 1}"
            return vals.get(name, default) + s * rates.get(name, 0.0)

        def Ri(s):
            return rodrigues(Om, s) @ Rp @ M @ Rz(ang("phi", s, w.steer0)) @ Ry(ang("delta", s)) @ Rx(ang("theta", s))
        omega = vee_skew((Ri(h) - Ri(-h)) / (2 * h) @ Ri(0).T)
        c, p = traj.wheel_center[k, i], traj.contact_point[k, i]
        out.append(V + np.cross(Om, c - P) + np.cross(omega, p - c))
    return np.array(out)


@pytest.mark.compile
@pytest.mark.parametrize("name", ["torus_locked", "disk_fixed_axle"])
def test_least_slip_is_least(bumps_comparison, name):
    run = bumps_comparison.runs[name]
    traj = run.trajectory
    desc = design(name, PRM)
    veh = Vehicle(traj.terrain, desc)
    k = len(traj.t) // 2
    x = np.c_[traj.contact_coords.reshape(len(traj.t), -1), traj.joints][k]
    u = traj.inputs[k]
    z = veh.solve_velocities(x, u)
    nv = 6 + len(desc.passive)
    n = traj.ground_normal[k]

    def split(zv):
        s = _slip_numpy(traj, k, zv, u, desc)
        normal = np.einsum("wi,wi->w", n, s)
        return normal, s - normal[:, None] * n

    def cost(zv):
        return float(np.sum(split(zv)[1] ** 2))

    normal, tang = split(z[:nv])
    speed = np.linalg.norm(traj.wheel_center[k + 1] - traj.wheel_center[k - 1], axis=1) / (traj.t[k + 1] - traj.t[k - 1])
    assert np.max(np.abs(normal)) <= 1e-8 * speed.min()       # every wheel keeps contact
    # it is the model's slip, and it is not zero (this design must slip)
    np.testing.assert_allclose(np.linalg.norm(tang, axis=1), traj.slip_speed[k], rtol=1e-5, atol=1e-12)
    assert cost(z[:nv]) > 1e-10
    # directions that keep contact to first order: the null space of the normal components
    # (linear in the rates, so central differences are exact up to round-off)
    eps = 1e-4
    C = np.stack([(split(z[:nv] + eps * e)[0] - split(z[:nv] - eps * e)[0]) / (2 * eps) for e in np.eye(nv)], 1)
    _, sv, Vt = np.linalg.svd(C)
    N = Vt[len(sv):].T if len(sv) < nv else Vt[np.sum(sv > 1e-9 * sv[0]):].T
    assert N.shape[1] == nv - len(desc.wheels)
    rng = np.random.default_rng(3)
    c0 = cost(z[:nv])
    for _ in range(20):
        d = N @ rng.standard_normal(N.shape[1])
        d *= 1e-3 / np.linalg.norm(d)
        assert cost(z[:nv] + d) > c0 and cost(z[:nv] - d) > c0    # perturbing the rates adds slip
    # first-order optimality along those directions.  The model's slip also carries its closure
    # stabilisation, gamma times the closure residual (<= 1e-9) through lever arms up to 1 + ls,
    # which the slip rebuilt here from the poses does not: that bounds the projected gradient by
    # 2 |d slip / d rates| gamma 1e-9 (1 + ls) per wheel
    def grad(zv):
        return np.array([(cost(zv + eps * e) - cost(zv - eps * e)) / (2 * eps) for e in np.eye(nv)])
    Jt = np.stack([(split(z[:nv] + eps * e)[1] - split(z[:nv] - eps * e)[1]).ravel() / (2 * eps)
                   for e in np.eye(nv)], 1)
    bound = 2 * np.linalg.norm(Jt, 2) * PRM.gamma * 1e-9 * (1 + PRM.ls) * len(desc.wheels)
    assert np.max(np.abs(N.T @ grad(z[:nv]))) <= bound
    # and that discriminates: 1e-3 rad/s or m/s away along a contact-keeping direction it is far larger
    d = N @ rng.standard_normal(N.shape[1])
    assert np.max(np.abs(N.T @ grad(z[:nv] + 1e-3 * d / np.linalg.norm(d)))) > 100 * bound


# --------------------------------------------------------------------------------------------
# 4. The 6-DOF vehicle
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def six_dof_run():
    scen = load_scenario(PROBLEMS / "vehicle_6dof_bumps.toml")
    scen.t_end = 10.0
    return scen, scen.run()


@pytest.mark.compile
def test_six_dof_slip_free_closure_and_tilts(six_dof_run):
    scen, traj = six_dof_run
    assert traj.success
    assert traj.joint_names == ("theta1", "theta2", "theta3", "delta1", "delta2", "delta3", "phi1", "phi2", "phi3")
    assert traj.audit().max_relative_slip <= 1e-6
    assert traj.max_closure_residual() <= 1e-9
    # joint structure rebuilt here: R_p^T R_i = M Rz(phi_i) Ry(delta_i) Rx(theta_i) for all three
    J = dict(zip(traj.joint_names, traj.joints.T))
    rel = np.einsum("nji,nwjk->nwik", traj.platform_R, traj.wheel_R)
    for i in range(3):
        expect = M @ Rz(J[f"phi{i + 1}"]) @ Ry(J[f"delta{i + 1}"]) @ Rx(J[f"theta{i + 1}"])
        assert np.max(np.abs(rel[:, i] - expect)) <= 1e-9
    # every tilt moves: the terrain is felt at all three wheels
    assert np.all(np.max(np.abs(traj.joints[:, 3:6]), axis=0) > 1e-3)


@pytest.mark.compile
def test_six_dof_instantaneous_dof_count(six_dof_run):
    scen, traj = six_dof_run
    veh = scen.vehicle()
    x = np.c_[traj.contact_coords.reshape(len(traj.t), -1), traj.joints][len(traj.t) // 2]
    # 6 platform velocities + 9 joint rates, 3 contacts x 3 velocity conditions
    G = np.array(veh.constraint_jacobian(x, traj.inputs[0]))
    assert G.shape == (9, 15)
    s = np.linalg.svd(G, compute_uv=False)
    assert s[-1] / s[0] > 1e-8
    assert 15 - int(np.sum(s > 1e-8 * s[0])) == 6 == len(scen.inputs)


@pytest.mark.compile
def test_six_dof_repeats_the_three_dof_motion():
    # the 3-DOF vehicle's motion is a motion of the 6-DOF mechanism (phi1 = phi2 = 0, delta3 = 0):
    # driving the 6-DOF vehicle with the 3-DOF run's joint rates (theta3' from the velocity
    # solution, as a table) must reproduce it
    from wmr_casadi.models.signals import Signal
    scen = load_scenario(PROBLEMS / "compare_bumps.toml")
    T = 4.0
    v3 = scen.vehicle()
    tr3 = VehicleSimulator(v3, scen.inputs).simulate(v3.place(**scen.initial), T, 0.01)
    X = np.c_[tr3.contact_coords.reshape(len(tr3.t), -1), tr3.joints]
    th3 = np.array([v3.solve_velocities(x, u)[6] for x, u in zip(X, tr3.inputs)])   # z = (Om, V, theta3', ...)
    v6 = Vehicle(scen.terrain, scen.params.description("6dof"))
    pl6 = v6.place(scen.initial["x"], scen.initial["y"], scen.initial["heading"], phi3=scen.initial["phi3"])
    tr6 = VehicleSimulator(v6, [0.5, 0.4, Signal("table", tuple(th3), tuple(tr3.t)), 0.0, 0.0, 0.0]).simulate(
        pl6, T, 0.01)
    # the table is linear between 0.01 s knots: its error (h^2/8 |theta3''| ~ 1e-9 rad/s) and the
    # integrators' tolerance keep the two runs together to ~1e-7 m
    np.testing.assert_allclose(tr6.platform_p, tr3.platform_p, rtol=0, atol=1e-7)
    np.testing.assert_allclose(tr6.joints[:, 3:5], tr3.joints[:, 3:5], rtol=0, atol=1e-7)
    assert np.max(np.abs(tr6.joints[:, 5])) <= 1e-7                  # delta3 stays zero


# --------------------------------------------------------------------------------------------
# 5. wmr compare
# --------------------------------------------------------------------------------------------

@pytest.mark.compile
def test_wmr_compare_writes_json_table_and_figure(tmp_path, capsys):
    src = (PROBLEMS / "compare_bumps.toml").read_text().replace("t_end = 10.0", "t_end = 2.0")
    f = tmp_path / "cmp.toml"
    f.write_text(src.replace('file = "bumps.npz"', f'file = "{BUMPS.as_posix()}"'))
    assert cli.main(["compare", str(f), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "out" / "compare.json").read_text())
    assert set(DESIGNS) <= set(data["designs"])
    for name in ("torus_tilt", "torus_locked", "disk_fixed_axle", "disk_vla"):
        d = data["designs"][name]
        for key in ("max_slip_speed", "slip_per_metre", "max_slip_speed_per_wheel", "success"):
            assert key in d, (name, key)
        assert name in out
    assert data["designs"]["torus_locked"]["max_slip_speed"] > 1e3 * data["designs"]["torus_tilt"]["max_slip_speed"]
    assert "axle_length_min" in data["designs"]["disk_vla"]
    assert (tmp_path / "out" / "compare_slip.png").stat().st_size > 1000
    # each design's run, with the slip speed of every wheel over time
    for name in DESIGNS:
        run = np.load(tmp_path / "out" / f"{name}.npz")
        assert run["slip_speed"].shape == (len(run["t"]), 3)
        assert np.max(run["slip_speed"]) == pytest.approx(data["designs"][name]["max_slip_speed"], rel=1e-12)


def test_wmr_compare_rejects_a_wheel_file(tmp_path, capsys):
    assert cli.main(["compare", str(PROBLEMS / "wheel_flat.toml"), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wmr: error:") and "3dof vehicle" in err[0]


# --------------------------------------------------------------------------------------------
# 6. The planner works from a description: the 2-input VLA with its caster
# --------------------------------------------------------------------------------------------

@pytest.mark.compile
def test_planner_on_the_vla_caster_straight_goal_is_full_speed():
    # P's forward speed is at most rho * wheel_rate (rho = the disk radius r1 + r2), reached only
    # with both rear rates at the limit, so as for the paper's vehicle the fastest plan to a goal
    # straight ahead drives straight and stops at the backed-off goal disc:
    #     T* = (D - tol_eff) / (rho * wheel_rate),  tol_eff = 0.9 tol
    from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
    from wmr_casadi.planning.planner import Planner
    veh = Vehicle(FlatTerrain(), design("disk_vla_caster", PRM))
    start = veh.place(0.0, 0.5, math.pi / 2)
    D, tol, rate = 2.0, 0.02, 2.0
    planner = Planner(veh, Goal(0.0, 0.5 + D, tol), Limits(wheel_rate=rate), PlannerSettings(intervals=12))
    plan = planner.solve(start)
    assert plan.success and plan.solver_converged, plan.message
    assert plan.input_names == ("theta1_dot", "theta2_dot")
    assert plan.final_time == pytest.approx((D - 0.9 * tol) / ((PRM.r1 + PRM.r2) * rate), rel=1e-6)
    assert plan.simulation.audit().max_relative_slip <= 1e-6


# --------------------------------------------------------------------------------------------
# 7. Custom vehicles in scenario files
# --------------------------------------------------------------------------------------------

CUSTOM = f"""
[vehicle]
kind = "custom"

[[vehicle.wheels]]
mount = [1.0, -0.5, 0.0]
shape = "disk"
r = 0.3
axle = "passive"

[[vehicle.wheels]]
mount = [-1.0, -0.5, 0.0]
shape = "disk"
r = 0.3

[[vehicle.wheels]]
mount = [0.0, 1.0, 0.0]
shape = "disk"
r = 0.3
spin = "passive"
steer = "passive"
trail = 0.15

[terrain]
kind = "dem"
file = "{BUMPS.as_posix()}"

[inputs]
theta1_dot = 0.5
theta2_dot = 0.4

[initial]
x = 0.0
y = 0.5

[simulation]
t_end = 2.0
"""


@pytest.mark.compile
def test_custom_vehicle_file_is_the_vla_caster_design(tmp_path):
    # the file spells out disk_vla_caster for the paper's geometry (mounts relative to P = ls/3
    # ahead of the axle midpoint, disk radius r1 + r2, caster trail 0.1 ls): same motion
    f = tmp_path / "rover.toml"
    f.write_text(CUSTOM)
    scen = load_scenario(f)
    assert scen.vehicle().description.input_names == ("theta1_dot", "theta2_dot")
    traj = scen.run()
    veh = Vehicle(scen.terrain, design("disk_vla_caster", PRM))
    ref = VehicleSimulator(veh, [0.5, 0.4]).simulate(veh.place(0.0, 0.5, math.pi / 2), 2.0, 0.01)
    # two builds of one model: IDAS may step differently by round-off, so they agree to the
    # integration error (a few tolerance units over these 2 s, not bit for bit)
    np.testing.assert_allclose(traj.platform_p, ref.platform_p, rtol=0, atol=10 * tol_unit(traj))
    assert traj.audit().max_relative_slip <= 1e-6


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace("[[vehicle.wheels]]", "[[vehicle.wheel]]"), "needs `wheels`, a list of"),
    (lambda s: s.replace("mount = [0.0, 1.0, 0.0]\n", ""), r"\[vehicle.wheels\[2\]\] is missing the required key `mount`"),
    (lambda s: s.replace("trail = 0.15", "trail = 0.15\ncolour = 1"), r"colour"),
    (lambda s: s.replace('steer = "passive"', 'steer = "actuated"'), r"needs exactly 2 actuated joint"),
    (lambda s: s.replace("y = 0.5", "y = 0.5\ndelta1 = 0.1"), r"delta1"),
    (lambda s: s.replace('shape = "disk"\nr = 0.3\naxle', 'shape = "disk"\naxle'), r"`r`"),
])
def test_custom_vehicle_file_errors(tmp_path, capsys, edit, match):
    f = tmp_path / "rover.toml"
    f.write_text(edit(CUSTOM))
    assert cli.main(["simulate", str(f), "--out", str(tmp_path / "o")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wmr: error:"), err
    assert str(f) in err[0]
    import re
    assert re.search(match, err[0]), err[0]
