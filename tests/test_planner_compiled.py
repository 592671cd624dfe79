"""The compiled NLP: interval blocks generated as C, compiled and cached on disk, give the same
IPOPT iterates as CasADi's virtual machine, and a warm cache builds no graph.

References known before the code runs: the compiled C evaluates the same expression graphs as the
virtual machine (same operations in the same order up to the C compiler's floating-point
contraction), so the NLP's values agree to round-off and IPOPT takes the same steps: every
iterate's objective and constraint violation, and the final point, agree to 1e-10 relative.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.errors import InputError
from wmr_casadi.planning import collocation
from wmr_casadi.scenarios.loader import load_scenario

BUMPS_TILT = Path(__file__).resolve().parents[1] / "problems" / "plan_bumps_tilt.toml"

pytestmark = pytest.mark.needs_compiler


def _solve(compile_: bool):
    scen = load_scenario(BUMPS_TILT)
    scen.settings.intervals, scen.settings.threads, scen.settings.jit = 10, 1, compile_
    veh = scen.vehicle()
    planner = scen.planner(veh)
    plan = planner._solve_once(veh.place(**scen.initial))
    return planner, plan, planner._solver.stats()


@pytest.mark.slow
@pytest.mark.compile
def test_compiled_and_uncompiled_nlps_give_the_same_iterates():
    p_vm, plan_vm, st_vm = _solve(False)
    p_c, plan_c, st_c = _solve(True)
    assert p_c._interval.hessian.class_name() == "External"          # really compiled
    assert p_vm._interval.hessian.class_name() != "External"
    assert plan_vm.solver_converged and plan_c.solver_converged
    assert plan_c.iterations == plan_vm.iterations
    for key in ("obj", "inf_pr", "inf_du"):
        a, b = np.array(st_c["iterations"][key]), np.array(st_vm["iterations"][key])
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.max(np.abs(b)), err_msg=key)
    x_c, x_vm = plan_c.warm_start["x"], plan_vm.warm_start["x"]
    assert np.max(np.abs(x_c - x_vm)) <= 1e-10 * np.max(np.abs(x_vm))


@pytest.mark.compile
def test_a_warm_cache_builds_no_graph(monkeypatch):
    scen = load_scenario(BUMPS_TILT)
    veh = scen.vehicle()
    first = collocation.compiled_interval(veh, 3, 4)                  # built (or loaded) and cached
    def no_build(*args, **kwargs):
        raise AssertionError("the interval graph was built again")
    monkeypatch.setattr(collocation.IntervalBlock, "__init__", no_build)
    again = collocation.compiled_interval(veh, 3, 4)
    assert again.hessian.class_name() == "External"
    for name in ("n_vars", "n_residuals", "sites", "groups", "sizes", "offsets"):
        assert getattr(again, name) == getattr(first, name), name
    for name in ("tau", "jac_rows", "jac_cols", "hess_rows", "hess_cols"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    rng = np.random.default_rng(3)
    w = rng.standard_normal(first.n_vars)
    jets = rng.standard_normal((collocation.JET_SIZE, first.n_sites))
    none = np.zeros(0)                                                # no obstacles
    np.testing.assert_array_equal(np.array(again.residual(w, jets, none)), np.array(first.residual(w, jets, none)))


def test_an_hsl_solver_without_its_library_is_refused_by_name(tmp_path):
    scen = load_scenario(BUMPS_TILT)
    scen.settings.intervals, scen.settings.threads = 4, 1
    missing = tmp_path / "libhsl.so"                                  # known not to exist
    scen.settings.linear_solver, scen.settings.hsllib = "ma57", str(missing)
    with pytest.raises(InputError) as info:
        scen.planner(scen.vehicle())
    msg = str(info.value)
    assert msg.startswith("[planner] `linear_solver` = 'ma57' needs the HSL library"), msg
    assert repr(str(missing)) in msg and "'mumps'" in msg, msg


@pytest.mark.slow
@pytest.mark.compile
def test_another_linear_solver_finds_the_same_plan():
    """SPRAL (shipped with CasADi, as MUMPS is) factorises the same KKT systems: the converged plan
    is the same local solution, to the solver's tolerance (tol 1e-8 on the scaled KKT error)."""
    plans = {}
    for solver in ("mumps", "spral"):
        scen = load_scenario(BUMPS_TILT)
        scen.settings.intervals, scen.settings.threads, scen.settings.linear_solver = 10, 1, solver
        veh = scen.vehicle()
        planner = scen.planner(veh)
        assert planner._nlp_opts["ipopt.linear_solver"] == solver
        plans[solver] = planner._solve_once(veh.place(**scen.initial))
    a, b = plans["mumps"], plans["spral"]
    assert a.solver_converged and b.solver_converged
    assert abs(a.final_time - b.final_time) <= 1e-6 * a.final_time
    np.testing.assert_allclose(b.warm_start["x"], a.warm_start["x"], rtol=0, atol=1e-5 * np.max(np.abs(a.warm_start["x"])))
