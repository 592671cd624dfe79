"""The planner's assembled derivatives equal CasADi's AD of the whole NLP (an independent computation).

The planner builds the NLP Jacobian and the Hessian of the Lagrangian from per-interval blocks,
with the chain rule through the spline terrain's height jets written out by hand and the Hessian
completed by symmetry from its nonlinear columns.  Here the same NLP (``planner._nlp``: objective
and constraints as plain expressions) is differentiated by CasADi directly and compared, at a
random point with random multipliers, on a DEM terrain (the jet path) and on an analytic one.
The Jacobian is compared with CasADi's AD; the Hessian with central differences of CasADi's AD
gradient of the Lagrangian (CasADi 3.8.2 aborts when it takes second derivatives through the
B-spline nodes of the DEM, so its own Hessian cannot serve as the reference there).
"""
import math

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
from wmr_casadi.planning.planner import Planner
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.models.vehicle import Vehicle

pytestmark = pytest.mark.compile

BUMPS = __import__("pathlib").Path(__file__).resolve().parents[1] / "problems" / "bumps.npz"


@pytest.mark.slow
@pytest.mark.parametrize("terrain, parameters", [(DEMTerrain.from_file(BUMPS), False), (DEMTerrain.from_file(BUMPS), True),
                                                 (ExpressionTerrain("0.05*sin(0.8*x+0.3)*cos(0.6*y) + 0.02*x*y"), False)],
                         ids=["dem", "dem-coefficients-as-parameters", "expression"])
def test_assembled_jacobian_and_hessian_equal_direct_ad(terrain, parameters):
    veh = Vehicle(terrain)
    planner = Planner(veh, Goal(0.2, 2.0, 0.02, heading=1.6), Limits(),
                      PlannerSettings(intervals=3, terrain_parameters=parameters))
    assert planner._terrain_parametric == parameters
    placement = veh.place(0.0, 0.5, math.pi / 2)
    rng = np.random.default_rng(1)
    v = planner.initial_guess(placement)
    v = v + 1e-3 * rng.standard_normal(v.shape)          # off the simulated trajectory
    nlp = planner._nlp
    V, P, pv = nlp["x"], nlp["p"], planner._parameters()   # the goal and the DEM enter as parameters
    ng = nlp["g"].numel()
    lam_f, lam_g = 0.7, rng.standard_normal(ng)
    lam = ca.MX.sym("lam", ng)
    sigma = ca.MX.sym("sigma")
    L = sigma * nlp["f"] + ca.dot(lam, nlp["g"])
    grad = ca.Function("grad", [V, P, sigma, lam], [ca.gradient(L, V)])
    J_ref = ca.Function("J", [V, P], [ca.jacobian(nlp["g"], V)])(v, pv)
    g_ours, J_ours = planner._nlp_opts["jac_g"](v, pv)
    H_ours = np.array(ca.densify(planner._nlp_opts["hess_lag"](v, pv, lam_f, lam_g)))
    g_ref = ca.Function("g", [V, P], [nlp["g"]])(v, pv)
    np.testing.assert_allclose(np.array(g_ours), np.array(g_ref), rtol=0, atol=1e-12)
    J_ref, J_ours = np.array(ca.densify(J_ref)), np.array(ca.densify(J_ours))
    # both are exact first derivatives: equal up to round-off (1e-9 of the largest entry)
    assert np.max(np.abs(J_ours - J_ref)) <= 1e-9 * np.max(np.abs(J_ref))
    # Hessian: columns by central differences of the AD gradient, step 1e-6 (truncation ~ 1e-12
    # times third derivatives, round-off ~ 1e-16 |grad| / 1e-6 ~ 1e-10): agreement to 1e-6 of the
    # largest entry is far below what a wrong chain-rule term would give (O(1) of its entries)
    n = len(v)
    step = 1e-6
    H_fd = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        H_fd[:, k] = (np.array(grad(v + e, pv, lam_f, lam_g)) - np.array(grad(v - e, pv, lam_f, lam_g))).ravel() / (2 * step)
    H_fd = np.triu(0.5 * (H_fd + H_fd.T))
    scale = np.max(np.abs(H_fd))
    assert scale > 0 and np.count_nonzero(np.abs(H_fd) > 1e-6 * scale) > 1000     # a real Hessian
    assert np.max(np.abs(H_ours - H_fd)) <= 1e-6 * scale


@pytest.mark.slow
def test_assembled_hessian_equals_casadi_hessian_on_an_analytic_terrain():
    # without spline call nodes CasADi can take the whole NLP's Hessian itself: exact agreement
    veh = Vehicle(ExpressionTerrain("0.05*sin(0.8*x+0.3)*cos(0.6*y) + 0.02*x*y"))
    planner = Planner(veh, Goal(0.2, 2.0, 0.02, heading=1.6), Limits(), PlannerSettings(intervals=3))
    rng = np.random.default_rng(2)
    v = planner.initial_guess(veh.place(0.0, 0.5, math.pi / 2))
    v = v + 1e-3 * rng.standard_normal(v.shape)
    nlp = planner._nlp
    lam = ca.MX.sym("lam", nlp["g"].numel())
    sigma = ca.MX.sym("sigma")
    L = sigma * nlp["f"] + ca.dot(lam, nlp["g"])
    lam_g = rng.standard_normal(nlp["g"].numel())
    pv = planner._parameters()
    H_ref = np.array(ca.densify(ca.Function("H", [nlp["x"], nlp["p"], sigma, lam],
                                            [ca.triu(ca.hessian(L, nlp["x"])[0])])(v, pv, 0.7, lam_g)))
    H_ours = np.array(ca.densify(planner._nlp_opts["hess_lag"](v, pv, 0.7, lam_g)))
    assert np.max(np.abs(H_ours - H_ref)) <= 1e-10 * np.max(np.abs(H_ref))
