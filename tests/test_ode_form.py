"""The vehicle integrated as an ODE (``IntegratorOptions(form='ode')``): the velocity unknowns z
solved inside the right-hand side instead of carried as algebraic states.

The reference for the right-hand side and its Jacobian is the B-spline model of
``Vehicle.velocity_system`` and ``Vehicle.ode`` with ``z = A^-1 b`` solved by CasADi's MX
``solve`` (an independent path: B-spline jets instead of span polynomials, MX AD instead of the
implicit-function Jacobian).  Runs are compared with the DAE form: both solve the same equations,
each to its tolerance, so they agree to the sum of their error bounds (steps times one tolerance
unit, see tests/test_vehicle.py).
"""
from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.models.designs import design
from wmr_casadi.errors import InputError, SimulationError
from wmr_casadi.simulation.integrators import IntegratorOptions
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.simulation.vehicle import VehicleSimulator
from helpers import tol_unit

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
RNG = np.random.default_rng(7)
U = [0.5, 0.4, 0.1]


def _dem() -> DEMTerrain:
    x, y = np.linspace(-1.5, 2.5, 15), np.linspace(-2.0, 4.0, 19)
    X, Y = np.meshgrid(x, y, indexing="ij")
    return DEMTerrain(x, y, 0.05 * np.sin(1.3 * X) * np.cos(0.9 * Y) + 0.02 * X)


@pytest.fixture(scope="module")
def dem_vehicle():
    veh = Vehicle(_dem())
    return veh, veh.place(0.4, 0.6, math.pi / 2)


@pytest.mark.parametrize("jit_on", [False, pytest.param(True, marks=pytest.mark.compile)])
def test_ode_right_hand_side_and_jacobian_match_the_bspline_model(dem_vehicle, jit_on):
    veh, pl = dem_vehicle
    sim = VehicleSimulator(veh, U, IntegratorOptions(form="ode", jit=jit_on))
    d = sim.problem
    assert "z" not in d and d["x"].numel() == veh.nx == 21
    f = ca.Function("f", [d["t"], d["x"], d["p"]], [d["ode"], ca.jacobian(d["ode"], d["x"])])
    xs = ca.MX.sym("x", veh.nx)
    A, b = veh.velocity_system(xs, ca.DM(U))
    ref = veh.ode(xs, ca.solve(A, b), ca.DM(U))
    f_ref = ca.Function("f_ref", [xs], [ref, ca.jacobian(ref, xs)])
    for _ in range(3):
        x = pl.x0 + 1e-3 * RNG.standard_normal(veh.nx)  # generic states, off the consistent manifold
        val, J = (np.array(v) for v in f(0.0, x, 0.0))
        val_ref, J_ref = (np.array(v) for v in f_ref(x))
        assert np.allclose(val, val_ref, rtol=0, atol=1e-12 * np.abs(val_ref).max())
        assert np.allclose(J, J_ref, rtol=0, atol=1e-11 * np.abs(J_ref).max())


@pytest.mark.compile
def test_ode_and_dae_runs_agree_and_the_ode_run_is_slip_free_at_the_samples(dem_vehicle):
    veh, pl = dem_vehicle
    opts = IntegratorOptions()
    a = VehicleSimulator(veh, U, IntegratorOptions(form="dae")).simulate(pl, 2.0, 0.02)
    b = VehicleSimulator(veh, U, IntegratorOptions(form="ode")).simulate(pl, 2.0, 0.02)
    assert a.success and b.success and len(a.t) == len(b.t) == 101
    bound = (a.stats["steps"] + b.stats["steps"]) * max(tol_unit(a, opts), tol_unit(b, opts))
    assert np.allclose(b.contact_coords, a.contact_coords, rtol=0, atol=bound)
    assert np.allclose(b.joints, a.joints, rtol=0, atol=bound)
    assert b.max_closure_residual() <= 1e-9
    # z at the samples solves A z = b exactly, so the model's own slip is round-off
    assert np.max(b.slip_speed) <= 1e-12
    X = np.concatenate([b.contact_coords.reshape(len(b.t), -1), b.joints], 1)
    k = 60
    z_k = veh.solve_velocities(X[k], np.array(U), b.t[k])
    assert np.allclose(np.array(veh.slip_speed(X[k], z_k, U)).ravel(), b.slip_speed[k], rtol=0, atol=1e-12)


@pytest.mark.compile
def test_least_slip_design_through_the_ode_form():
    # least slip: z holds one KKT multiplier a wheel too (still linear in z); same motion both ways
    scen = load_scenario(PROBLEMS / "compare_bumps.toml")
    veh = Vehicle(scen.terrain, design("disk_vla", scen.params))
    assert veh.description.slip == "least" and veh.nz == 6 + veh.np + veh.nw
    pl = veh.place(**{k: v for k, v in scen.initial.items()})
    opts = IntegratorOptions()
    a = VehicleSimulator(veh, scen.inputs, IntegratorOptions(form="dae")).simulate(pl, 1.0, 0.02)
    b = VehicleSimulator(veh, scen.inputs, IntegratorOptions(form="ode")).simulate(pl, 1.0, 0.02)
    assert a.success and b.success
    bound = (a.stats["steps"] + b.stats["steps"]) * max(tol_unit(a, opts), tol_unit(b, opts))
    assert np.allclose(b.contact_coords, a.contact_coords, rtol=0, atol=bound)
    assert np.allclose(b.joints, a.joints, rtol=0, atol=bound)
    # the least slip speeds themselves: velocities, so gamma times the state bound
    assert np.allclose(b.slip_speed, a.slip_speed, rtol=0, atol=10 * veh.description.gamma * bound)


@pytest.mark.slow
@pytest.mark.compile
def test_ode_form_reports_a_singular_velocity_system(flat_vehicle):
    veh = flat_vehicle
    ode = IntegratorOptions(form="ode")
    # at phi3 = pi/2 A is singular whatever the inputs (see tests/test_vehicle.py)
    pl = veh.place(0.0, 0.5, math.pi / 2, math.pi / 2)
    with pytest.raises(SimulationError) as info:
        VehicleSimulator(veh, [0.5, -0.5, 0.0], ode).simulate(pl, 1.0, 0.01)
    assert info.value.cause == "singular_velocity" and "t = 0 s" in str(info.value)
    # steering into it: phi3 = pi/2 - 0.2 + 0.1 t is singular at t = 2 s
    pl = veh.place(0.0, 0.5, math.pi / 2, math.pi / 2 - 0.2)
    part = VehicleSimulator(veh, [0.5, -0.5, 0.1], ode).simulate(pl, 4.0, 0.01)
    assert part.success is False and part.status == "singular_velocity", part.message
    assert 2.0 - 0.02 <= part.t[-1] <= 2.0 and "\n" not in part.message


@pytest.mark.compile
def test_ode_form_failure_names_cvodes(flat_vehicle):
    pl = flat_vehicle.place(0.0, 0.5, math.pi / 2)
    part = VehicleSimulator(flat_vehicle, [0.5, 0.4, 0.0], IntegratorOptions(form="ode", max_num_steps=3)).simulate(
        pl, 1.0, 0.01)
    msg = part.message
    assert part.success is False and part.status == "integrator" and part.t.tolist() == [0.0]
    assert "CVODES: " in msg and "CV_TOO_MUCH_WORK" in msg and "\n" not in msg


def test_form_option_is_checked(tmp_path):
    with pytest.raises(InputError, match=r"`form` must be one of 'dae', 'ode'; got 'odes'"):
        IntegratorOptions(form="odes").validate()
    text = (PROBLEMS / "vehicle_case1_flat.toml").read_text()
    assert "[simulation]" in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("[simulation]", '[simulation]\nform = "implicit"'))
    with pytest.raises(InputError, match=r"form.*'dae', 'ode'.*'implicit'"):
        load_scenario(path)
    path.write_text(text.replace("[simulation]", '[simulation]\nform = "ode"'))
    assert load_scenario(path).options.form == "ode"
