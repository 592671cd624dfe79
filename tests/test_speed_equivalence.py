"""The fast DEM path (span polynomials, compiled model) against the B-spline model it replaces."""
from __future__ import annotations

import gc

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.simulation import jit
from wmr_casadi.simulation import lookups
from wmr_casadi.simulation.integrators import IntegratorOptions
from wmr_casadi.models.signals import as_signal
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.simulation.vehicle import VehicleSimulator

RNG = np.random.default_rng(7)


def _dem(uniform: bool, degree: int = 3) -> DEMTerrain:
    x = np.linspace(-1.0, 2.0, 13)
    if not uniform:  # spacings between 0.6 and 1.4 times the uniform one
        x[1:-1] += RNG.uniform(-0.2, 0.2, 11) * 0.25
    y = np.linspace(-1.5, 3.0, 16)
    X, Y = np.meshgrid(x, y, indexing="ij")
    return DEMTerrain(x, y, 0.05 * np.sin(2 * X) * np.cos(1.5 * Y) + 0.01 * X * Y, degree=degree)


def _span_jets(dem: DEMTerrain, P: np.ndarray) -> np.ndarray:
    q = ca.SX.sym("q", 2)
    c = ca.SX.sym("c", dem.span_rows().size1_out(0))
    f = ca.Function("f", [q, c], [dem.span_jet(q, c)])
    qm = ca.MX.sym("q", 2)
    g = ca.Function("g", [qm], [f(qm, dem.span_table()(qm))])
    return np.array(g.map(len(P))(P.T)).T


@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("degree", [3, 5])
def test_span_polynomials_reproduce_the_bspline_jet(uniform, degree):
    dem = _dem(uniform, degree)
    assert dem.spans_uniform == uniform
    inner = np.c_[RNG.uniform(-1, 2, 300), RNG.uniform(-1.5, 3, 300)]
    on_knots = np.c_[dem.x[2:-2], np.full(len(dem.x) - 4, 0.37)]  # on span boundaries: either side is right
    corners = np.array([[-1.0, -1.5], [2.0, 3.0], [-1.0, 3.0]])
    P = np.r_[inner, on_knots, corners]
    got, want = _span_jets(dem, P), np.array(dem.jet.map(len(P))(P.T)).T
    scale = np.abs(want).max(axis=0)
    # round-off of the change to the power basis: a few ulps of the coefficients for
    # degree 3; the order-6 Vandermonde solves of degree 5 lose two more digits
    tol = 1e-13 if degree == 3 else 1e-11
    assert np.all(np.abs(got - want) <= tol * scale)


def test_span_jet_is_zero_outside_the_domain_like_the_bspline():
    dem = _dem(True)
    P = np.array([[-1.2, 0.0], [2.3, 0.0], [0.5, -1.7], [0.5, 3.4], [-5.0, 9.0]])
    assert np.all(np.array(dem.jet.map(len(P))(P.T)) == 0)  # what the B-spline gives there
    assert np.all(_span_jets(dem, P) == 0)


def _vehicle_and_state(jit_on: bool):
    dem = _dem(True)
    veh = Vehicle(dem)
    pl = veh.place(0.4, 0.6, np.pi / 2)
    sim = VehicleSimulator(veh, [0.5, 0.4, 0.1], IntegratorOptions(jit=jit_on))
    return veh, pl, sim


def _dae_functions(sim):
    d = sim.dae
    args = [d["t"], d["x"], d["z"], d["p"]]
    res = ca.Function("res", args, [d["ode"], d["alg"]])
    jac = ca.Function("dae_jac", args, [ca.jacobian(ca.vertcat(d["ode"], d["alg"]), ca.vertcat(d["x"], d["z"]))])
    return res, jac


@pytest.mark.parametrize("jit_on", [False, pytest.param(True, marks=pytest.mark.compile)])
def test_dae_residual_and_jacobian_match_the_bspline_model(jit_on):
    veh, pl, sim = _vehicle_and_state(jit_on)
    res, jac = _dae_functions(sim)
    u = np.array([0.5, 0.4, 0.1])
    x = pl.x0 + 1e-3 * RNG.standard_normal(veh.nx)  # a generic state, off the consistent manifold
    z = veh.solve_velocities(pl.x0, u) + 1e-2 * RNG.standard_normal(veh.nz)
    ode, alg = (np.array(v).ravel() for v in res(0.0, x, z, 0.0))
    # the model of Vehicle.ode/alg: the terrain's jet B-splines, their derivative B-splines for the Jacobian
    ode_ref, alg_ref = np.array(veh.ode(x, z, u)).ravel(), np.array(veh.alg(x, z, u)).ravel()
    assert np.allclose(ode, ode_ref, rtol=0, atol=1e-12 * np.abs(ode_ref).max())
    assert np.allclose(alg, alg_ref, rtol=0, atol=1e-12 * np.abs(alg_ref).max())
    J = np.array(jac(0.0, x, z, 0.0))
    xs, zs, us = ca.MX.sym("x", veh.nx), ca.MX.sym("z", veh.nz), ca.MX.sym("u", veh.nu)
    f = ca.vertcat(veh.ode(xs, zs, us), veh.alg(xs, zs, us))
    Jref = np.array(ca.Function("j", [xs, zs, us], [ca.jacobian(f, ca.vertcat(xs, zs))])(x, z, u))
    assert np.allclose(J, Jref, rtol=0, atol=1e-11 * np.abs(Jref).max())


@pytest.mark.compile
def test_compiled_and_interpreted_runs_agree():
    veh, pl, sim_c = _vehicle_and_state(True)
    _, _, sim_i = _vehicle_and_state(False)
    a = sim_c.simulate(pl, 1.0, 0.05)
    b = sim_i.simulate(pl, 1.0, 0.05)
    assert a.success and b.success and len(a.t) == len(b.t) == 21
    # the same arithmetic in the same order (no fast-math): equal up to the integrator's tolerance
    assert np.allclose(a.contact_coords, b.contact_coords, rtol=0, atol=1e-9)
    assert np.allclose(a.joints, b.joints, rtol=0, atol=1e-9)


def _square():
    v = ca.SX.sym("v", 2)
    return ca.Function("twice_test", [v], [ca.vertcat(v[0] ** 2 + ca.sin(v[1]), v[0] * v[1])])


@pytest.mark.compile
def test_compiled_function_gives_the_same_numbers_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path))
    f = _square()
    (g,) = jit.compiled([f], "wmr_test")
    if jit.LAST_FALLBACK is not None:
        pytest.skip(f"no compiled code here: {jit.LAST_FALLBACK}")
    assert g.name() == f.name() and g.is_a("External")
    v = [0.3, -1.2]
    assert np.array_equal(np.array(g(v)), np.array(f(v)))
    assert len(list(tmp_path.glob("wmr_test_*.so"))) == 1
    built = jit.STATS["built"]
    jit._loaded.clear()  # as in a new process: the library comes from the disk cache
    (h,) = jit.compiled([_square()], "wmr_test")
    assert jit.STATS["built"] == built and h.is_a("External")


def test_without_compiler_functions_come_back_unchanged(tmp_path, monkeypatch):
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path))
    f = _square()
    monkeypatch.setenv("WMR_JIT", "0")
    assert jit.compiled([f])[0] is f and jit.LAST_FALLBACK == "WMR_JIT=0"
    monkeypatch.setenv("WMR_JIT", "1")
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("PATH", str(tmp_path))  # neither cc nor gcc to be found
    assert jit.compiled([f])[0] is f and "no C compiler" in jit.LAST_FALLBACK
    assert not list(tmp_path.glob("*.so"))


def test_jit_option_is_checked():
    with pytest.raises(ValueError, match="jit"):
        IntegratorOptions(jit="yes").validate()


def test_closed_form_torus_geometry_equals_the_general_formulas():
    from wmr_casadi.geometry.surfaces import Torus, geometry_expressions

    r1, r2 = 0.07, 0.31
    torus = Torus(r1, r2)
    u, v = ca.SX.sym("u"), ca.SX.sym("v")
    q = ca.vertcat(u, v)
    rho = r2 + r1 * ca.sin(u)
    g = geometry_expressions(ca.vertcat(r1 * ca.cos(u), ca.cos(v) * rho, ca.sin(v) * rho), q)
    ref = ca.Function("ref", [q], [g[k] for k in ("X", "F", "J", "K", "T")])
    for qq in RNG.uniform(-7, 7, (50, 2)):
        for a, b in zip(torus.geometry(qq), ref(qq)):
            assert a.shape == b.shape
            assert np.allclose(np.array(a), np.array(b), rtol=0, atol=1e-12 * max(1.0, float(np.abs(np.array(b)).max())))


@pytest.mark.compile
def test_two_compiled_vehicle_models_in_one_process_keep_their_own_code():
    from wmr_casadi.models.vehicle import VehicleParams

    dem = _dem(True)
    u = np.array([0.5, 0.4, 0.1])
    for params in (VehicleParams(), VehicleParams(r1=0.04, r2=0.3, la=1.2)):
        veh = Vehicle(dem, params)
        pl = veh.place(0.4, 0.6, np.pi / 2)
        res, _ = _dae_functions(VehicleSimulator(veh, list(u), IntegratorOptions(jit=True)))
        z = veh.solve_velocities(pl.x0, u)
        ode = np.array(res(0.0, pl.x0, z, 0.0)[0]).ravel()
        ref = np.array(veh.ode(pl.x0, z, u)).ravel()
        assert np.allclose(ode, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.compile
@pytest.mark.needs_compiler
@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("degree", [3, 5])
def test_compiled_span_lookup_returns_the_rows_of_span_table(uniform, degree):
    """The C lookup the compiled model calls against DEMTerrain.span_table (MX): inside, on
    knots, on and outside the edges, and two DEMs registered with one library."""
    dems = [_dem(uniform, degree), _dem(uniform, degree)]
    dems[1] = DEMTerrain(dems[1].x + 0.3, dems[1].y - 0.2, dems[1].z, degree=degree)  # another table, shifted
    m, ns = dems[0].span_arrays()["table"].shape[1], 4
    rows, _ = lookups.externals(m, ns, 1)
    Q, tid = ca.MX.sym("q", 2, ns), ca.MX.sym("id")
    fun, lib = jit.compiled_library([ca.Function("rows", [Q, tid], [rows(Q, tid)])], "wmr_test_lookup",
                                    lookups.source(m, ns, 1))
    assert lib is not None, jit.LAST_FALLBACK
    inner = np.c_[RNG.uniform(-1, 2, 200), RNG.uniform(-1.5, 3, 200)]
    on_knots = np.c_[dems[0].x, np.full(len(dems[0].x), 0.37)]
    outside = np.array([[-7.0, 0.0], [9.0, 0.1], [0.2, -8.0], [0.3, 8.0], [-1.0, -1.5], [2.0, 3.0]])
    P = np.r_[inner, on_knots, outside]
    P = P[: len(P) // ns * ns]
    for dem in dems + dems[::-1]:  # registering again gives the same id
        tab = lookups.register_span_table(lib, dem.span_arrays())
        want = np.array(dem.span_table().map(len(P))(P.T))
        got = np.hstack([np.array(fun[0](P[k:k + ns].T, tab)) for k in range(0, len(P), ns)])
        assert np.array_equal(got, want)
    with pytest.raises(RuntimeError):
        fun[0](P[:ns].T, 10_000)  # an id never registered: the call fails, nothing is read
    # a table registered with its terrain as owner goes with the terrain
    dem = _dem(uniform, degree)
    tab = lookups.register_span_table(lib, dem.span_arrays(), owner=dem)
    assert np.array_equal(np.array(fun[0](P[:ns].T, tab)), np.array(dem.span_table().map(ns)(P[:ns].T)))
    del dem
    gc.collect()
    with pytest.raises(RuntimeError):
        fun[0](P[:ns].T, tab)


@pytest.mark.compile
@pytest.mark.needs_compiler
def test_compiled_signals_match_the_signal_expressions_and_their_derivatives():
    """The C signals the compiled model calls against Signal.expr (SX) and its time derivative."""
    sigs = [as_signal(0.7), as_signal({"poly": [0.1, -0.4, 0.25, 0.03]}),
            as_signal({"t": [0.0, 0.5, 1.25, 3.0], "value": [0.2, -0.1, 0.4, 0.4]}), as_signal({"poly": [2.0]})]
    nu = len(sigs)
    _, sig = lookups.externals(20, 1, nu)
    T, sid = ca.MX.sym("T"), ca.MX.sym("id")
    fun, lib = jit.compiled_library([ca.Function("sig", [T, sid], list(sig(T, sid)))], "wmr_test_signals",
                                    lookups.source(20, 1, nu))
    assert lib is not None, jit.LAST_FALLBACK
    sid = lookups.register_signals(lib, sigs)
    assert lookups.register_signals(lib, list(sigs)) == sid
    ts = ca.SX.sym("t")
    e = ca.vertcat(*[s.expr(ts) for s in sigs])
    ref = ca.Function("ref", [ts], [e, ca.jacobian(e, ts)])
    # off the table's knots (where the derivative jumps) and beyond both ends
    for t in np.r_[-0.7, RNG.uniform(0.01, 2.99, 40), 3.5, 12.0]:
        if np.min(np.abs(t - np.array(sigs[2].t))) < 1e-9:
            continue
        u, du = (np.array(v).ravel() for v in fun[0](t, sid))
        u_ref, du_ref = (np.array(v).ravel() for v in ref(t))
        assert np.allclose(u, u_ref, rtol=1e-14, atol=1e-15) and np.allclose(du, du_ref, rtol=1e-13, atol=1e-15)
    with pytest.raises(RuntimeError):
        fun[0](0.5, sid + 1000)


@pytest.mark.compile
@pytest.mark.needs_compiler
def test_with_a_compiler_the_dem_model_is_one_compiled_call():
    """What the integrator evaluates on a DEM: one call of the compiled model (no interpolant
    or wrapper in CasADi's virtual machine), and the interpolant path without jit."""
    veh, _, sim = _vehicle_and_state(True)
    graph = str(sim.dae["ode"]) + str(sim.dae["alg"])
    assert "wmr_dae(" in graph and "dem_span_rows" not in graph and "dae_inputs" not in graph
    graph = str(VehicleSimulator(veh, [0.5, 0.4, 0.1], IntegratorOptions(jit=False)).dae["ode"])
    assert "wmr_dae(" not in graph and "dae(" in graph
