"""A failed integrator call keeps what it computed (``run_grid``): no second pass over the grid.

CasADi writes each output column of an integrator when the solver reaches its time, and a failed
call leaves the columns before the failure written and its stats at the last of them.  ``run_grid``
keeps those samples and names the failure after the last one.  Before, the samples were dropped
and the grid integrated again one sample interval per call up to the failure, which the module
flag ``STEP_BY_STEP_ON_FAILURE`` restores: the reference here.  The two agree on the failure's
time and cause; their samples differ within the integrator's tolerance (the old ones restarted
the integrator at every sample, the new ones are one integrator run).

The closed-form case: ``x' = z``, ``0 = z^2 - (1 - t)`` (``z = sqrt(1 - t)``,
``x = 2/3 (1 - (1 - t)^1.5)``): the algebraic Jacobian ``2 z`` vanishes at t = 1 and there is no
solution after it, as a contact that becomes singular; its ODE form ``x' = sqrt(1 - t)`` is NaN
after t = 1.
"""
from __future__ import annotations

import io
import math
import re

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle
from wmr_casadi.progress import Progress
from wmr_casadi.simulation import integrators
from wmr_casadi.simulation.events import EventSettings
from wmr_casadi.simulation.integrators import IntegratorOptions, run_grid
from wmr_casadi.simulation.vehicle import VehicleSimulator
from wmr_casadi.simulation.wheel import WheelSimulator
from helpers import tolerance_units

TIMES = np.arange(0.0, 2.0, 0.07)          # 0.98 is the last sample before the singular time 1
BEFORE = TIMES[TIMES < 1.0]


def _singular_at_one(method: str):
    """The DAE (IDAS) or ODE (CVODES) above, its time offset ``p[0]``; and ``(x0, z0)``."""
    x, z, t, p = ca.SX.sym("x"), ca.SX.sym("z"), ca.SX.sym("t"), ca.SX.sym("p")
    T = t + p[0]
    if method == "idas":
        return {"x": x, "z": z, "p": p, "t": t, "ode": z, "alg": z ** 2 - (1 - T)}, ([0.0], [1.0])
    return {"x": x, "p": p, "t": t, "ode": ca.sqrt(1 - T)}, ([0.0], None)


def _exact(t):
    return 2.0 / 3.0 * (1.0 - (1.0 - t) ** 1.5)


class Calls:
    """Counts the integrator calls (and the failed ones) by wrapping ``integrators._call``."""

    def __init__(self, monkeypatch):
        self.n = self.failed = 0
        real = integrators._call

        def counted(F, args, sink):
            out = real(F, args, sink)
            self.n += 1
            self.failed += out[3] is not None
            return out
        monkeypatch.setattr(integrators, "_call", counted)


def _run(monkeypatch, old: bool, f, *args, **kwargs):
    """``f(*args, **kwargs)`` with the old recovery (``old``) or the new one, and its integrator calls."""
    monkeypatch.setattr(integrators, "STEP_BY_STEP_ON_FAILURE", old)
    calls = Calls(monkeypatch)
    out = f(*args, **kwargs)
    monkeypatch.undo()
    return out, calls


def _flag(message: str) -> str:
    """The solver's message without what SUNDIALS printed (its own time inside the call)."""
    return message.split(" (")[0]


@pytest.mark.parametrize("method", ["idas", "cvodes"])
def test_a_failed_call_keeps_its_samples_and_is_not_integrated_again(monkeypatch, method):
    dae, (x0, z0) = _singular_at_one(method)
    opts = IntegratorOptions(method=method, max_num_steps=500)
    new, calls_new = _run(monkeypatch, False, run_grid, dae, x0, z0, TIMES, opts)
    old, calls_old = _run(monkeypatch, True, run_grid, dae, x0, z0, TIMES, opts)
    # the failure after the last sample before t = 1, in both, with the same solver flag
    assert new.t.tolist() == old.t.tolist() == BEFORE.tolist()
    assert new.failed is not None and _flag(new.failed) == _flag(old.failed)
    assert ("IDA_TOO_MUCH_WORK" if method == "idas" else "CV_TOO_MUCH_WORK") in new.failed
    # one call; the old path made it too, then one per kept interval and the failing one again
    assert (calls_new.n, calls_new.failed) == (1, 1)
    assert (calls_old.n, calls_old.failed) == (1 + len(BEFORE), 2)
    # each within its global error bound (steps x one unit) of the closed form, so of each other
    unit = opts.atol + opts.rtol * np.max(np.abs(_exact(BEFORE)))
    for run in (new, old):
        assert np.max(np.abs(run.x[:, 0] - _exact(BEFORE))) <= run.stats["steps"] * unit
    assert tolerance_units(old.x, new.x, opts) <= new.stats["steps"] + old.stats["steps"]
    if method == "idas":
        assert np.max(np.abs(new.z[:, 0] - np.sqrt(1 - BEFORE))) <= new.stats["steps"] * unit
    # the steps are those up to the last sample: a run on the grid that ends there takes as many
    done = run_grid(dae, x0, z0, BEFORE, opts)
    assert done.failed is None and done.stats["steps"] == new.stats["steps"]
    assert tolerance_units(done.x, new.x, opts) <= 2 * new.stats["steps"]


def test_a_chunk_that_fails_keeps_its_samples(monkeypatch):
    """With progress shown the grid is integrated in chunks; the failing chunk keeps its samples too."""
    dae, (x0, z0) = _singular_at_one("idas")
    opts = IntegratorOptions(method="idas", max_num_steps=500)
    one = run_grid(dae, x0, z0, TIMES, opts)
    progress = Progress("test", stream=io.StringIO(), enabled=True)
    chunked, calls = _run(monkeypatch, False, run_grid, dae, x0, z0, TIMES, opts, progress=progress)
    assert chunked.t.tolist() == BEFORE.tolist() and _flag(chunked.failed) == _flag(one.failed)
    assert calls.failed == 1                       # the failing chunk, once
    assert chunked.stats["steps"] > 0              # known: summed over the chunks up to the failure
    assert tolerance_units(one.x, chunked.x, opts) <= one.stats["steps"] + chunked.stats["steps"]


def _states(traj) -> np.ndarray:
    parts = [traj.contact_coords.reshape(len(traj.t), -1)]
    if getattr(traj, "joints", None) is not None:
        parts.append(traj.joints)
    return np.concatenate(parts, 1)


def _masked(message: str) -> str:
    """The message with its numbers masked, and what SUNDIALS printed dropped."""
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", message.split(" (At t = ")[0])


def _steering_into_the_singularity():
    # as in test_vehicle.py: phi3 reaches the singular steering pi/2 at t = 2 s; IDAS cannot pass it
    veh = Vehicle(FlatTerrain())
    pl = veh.place(0.0, 0.5, math.pi / 2, math.pi / 2 - 0.2)
    return VehicleSimulator(veh, [0.5, -0.5, 0.1]).simulate(pl, 4.0, 0.01)


def _wheel_into_a_trough():
    # as in test_rough_cases.py: without the search the contact on the trough's wall becomes singular
    trough = ExpressionTerrain(lambda x, y: -0.05 * ca.exp(-((y - 0.6) / 0.06) ** 2))
    sim = WheelSimulator(Torus(0.05, 0.25), trough, [1.0, 0.0, 0.0])
    sim.events = EventSettings(enabled=False)
    return sim.simulate((np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi), t_end=4.0, dt_out=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("case, status", [pytest.param(_steering_into_the_singularity, "singular_velocity",
                                                       marks=pytest.mark.compile),
                                          (_wheel_into_a_trough, "singular_contact")])
def test_a_simulation_that_fails_stops_where_it_did_with_fewer_calls(monkeypatch, case, status):
    new, calls_new = _run(monkeypatch, False, case)
    old, calls_old = _run(monkeypatch, True, case)
    assert new.status == old.status == status, (new.message, old.message)
    assert new.t.tolist() == old.t.tolist()                 # the same samples, the same failure time
    after = re.compile(r"^integration failed after t = ([0-9.]+) s ")
    assert after.match(new.message).group(1) == after.match(old.message).group(1)
    # the same words; the numbers of the state nearest the failure (a singular point) may differ
    assert _masked(new.message) == _masked(old.message), (new.message, old.message)
    opts = IntegratorOptions()
    assert tolerance_units(_states(old), _states(new), opts) <= old.stats["steps"] + new.stats["steps"]
    # the old path integrated every sample before the first failure again, one call each
    assert calls_old.n - calls_new.n >= len(new.t) - 1
    assert calls_new.failed < calls_old.failed
