"""A single toroidal wheel rolling without slip on a terrain (paper section "single wheel").

The input is the wheel's angular velocity relative to the ground, in the
wheel's contact frame ``{e1, e2, n1}``: ``omega = (wx, wy, wz)``; each
component is a :class:`~wmr_casadi.signals.Signal`.  Where the wheel meets the
ground at a second point its contact moves there (:mod:`wmr_casadi.simulation.events`);
from then on ``omega`` is read in the contact frame of the new point.  The state is the
contact coordinates ``q = (u, v, ug, vg, psi)`` and obeys Montana's
equations with zero slip (an ODE, integrated by CVODES by default).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Sequence

import casadi as ca
import numpy as np

from ..geometry.contact import ContactModel
from ..errors import InputError, InputTypeError, describe, echo
from .dae import spline_dae
from .integrators import IntegratorOptions
from ..results.trajectory import Trajectory
from ..models.signals import as_signal, breakpoints
from ..geometry.surfaces import Torus
from ..geometry.terrain import JetTerrain, Terrain
from .stops import (StopChecks, becoming_singular, first_stop, interrupted_run, leaving, output_grid, stop_run,
                    unidentified)
from ..interrupts import Interrupted
from ..status import Status
from .events import EventModel, EventSettings, EventsAttribute, run_with_events, with_events

__all__ = ["WheelSimulator", "simulate_wheel", "output_grid", "PAPER_WHEEL_Q0"]

#: The paper's single-wheel initial contact coordinates (u, v, ug, vg, psi).
PAPER_WHEEL_Q0 = (np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi)


class WheelSimulator:
    """Reusable single-wheel simulator: builds the CasADi model once.

    Parameters
    ----------
    wheel : Torus
    terrain : Terrain
    omega : sequence of 3 signals
        ``(wx, wy, wz)`` (rad/s): numbers, ``{'poly': [...]}``,
        ``{'t': [...], 'value': [...]}`` or :class:`~wmr_casadi.signals.Signal`.
    options : IntegratorOptions, optional
    """

    #: How second contacts are found and located: an EventSettings, or a bool for its ``enabled``
    events = EventsAttribute()

    def __init__(self, wheel: Torus, terrain: Terrain, omega: Sequence, options: IntegratorOptions | None = None):
        if not isinstance(wheel, Torus):
            raise InputError(f"`wheel` must be a Torus, got {type(wheel).__name__}")
        if not isinstance(terrain, Terrain):
            raise InputError(f"`terrain` must be a Terrain, got {type(terrain).__name__}")
        if isinstance(omega, np.ndarray):
            omega = omega.tolist()
        if not isinstance(omega, (list, tuple)) or len(omega) != 3:
            raise InputError(f"`omega` must be 3 signals (wx, wy, wz), got {echo(omega)}")
        self.wheel, self.terrain = wheel, terrain
        self.omega = [as_signal(s, f"omega[{k}]") for k, s in enumerate(omega)]
        self.options = options or IntegratorOptions()
        self.options.validate()
        self.contact = ContactModel(wheel, terrain)
        q = ca.SX.sym("q", 5)
        t = ca.SX.sym("t")
        t0 = ca.SX.sym("t0")
        w = ca.vertcat(*[s.expr(t + t0) for s in self.omega])
        qdot, kmin = self.contact.rates(q, w, ca.DM.zeros(3))
        self._diag = ca.Function("wheel_diag", [q], [kmin])
        self._rhs = ca.Function("wheel_rhs", [q, t0, t], [qdot])
        if isinstance(terrain, JetTerrain):
            # spline terrain: same equations, Jacobian through the height jet given explicitly
            jet = ca.SX.sym("jet", 6, 1)
            ws = ca.SX.sym("w", 3)
            qdot_j = self.contact.expressions(q, ws, None, jet)["qdot"]
            self.dae = spline_dae(terrain, q, ca.SX(0, 1), t, t0, qdot_j, ca.SX(0, 1), jet, [2], ws, self.omega,
                                  self.options.jit)
            self.options = dataclasses.replace(self.options, expand=False)
        else:
            self.dae = {"x": q, "p": t0, "t": t, "ode": qdot}
        self._cache: dict = {}
        self.checks = StopChecks()
        #: How second contacts are found and located (``events.enabled = False``: one contact point for ever)
        self.events = EventSettings()
        self._maps: dict = {}

    def simulate(self, q0: Sequence[float] = PAPER_WHEEL_Q0, t_end: float = 10.0, dt_out: float = 0.01,
                 t0: float = 0.0, progress=None) -> Trajectory:
        """Integrate from the contact coordinates ``q0``.

        Parameters
        ----------
        q0 : array_like, shape (5,)
            Initial ``(u, v, ug, vg, psi)``, ``ug, vg`` in the terrain file's
            coordinates (the trajectory's are relative to ``terrain.file_origin``).
        t_end : float
            Duration (s).
        dt_out : float
            Output sample spacing (s).
        t0 : float
            Start time (s) at which the input signals are evaluated.
        progress : Progress or bool, optional
            Report simulated time and integrator steps (see :mod:`wmr_casadi.progress`);
            ``True`` reports on stderr if it is a terminal.

        Returns
        -------
        Trajectory
            A run that stops early is returned too, cut after its last good
            sample: ``success`` is True and ``status`` ``'completed'`` for a
            run to ``t_end``; otherwise ``success`` is False, ``status`` names
            the cause (``'domain'``: the wheel leaves the terrain,
            ``'singular_contact'``: K1 + K* becomes singular, ``'wedged'``: the
            wheel touches two points and the motion closes both, ``'integrator'``:
            the integrator fails for another reason) and ``message`` says
            where and when, in one line.

        Raises
        ------
        InputTypeError
            If ``q0`` is not a sequence of numbers (None, a string).
        InputError
            If ``q0``, ``t_end`` or ``dt_out`` is not allowed.
        KeyboardInterrupt
            :class:`~wmr_casadi.interrupts.Interrupted` on Ctrl-C, with the run up to there as
            ``partial`` (``status`` ``'interrupted'``).
        SimulationError
            If the contact is already singular at ``q0``: nothing to return.
        """
        if q0 is None or isinstance(q0, (str, bytes, dict)):
            raise InputTypeError(f"`q0` must be 5 numbers (u, v, ug, vg, psi), got {describe(q0)}")
        try:
            q0 = np.asarray(q0, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError(f"`q0` must be 5 finite numbers (u, v, ug, vg, psi), got {echo(q0)}") from None
        if q0.shape != (5,) or not np.all(np.isfinite(q0)):
            raise InputError(f"`q0` must be 5 finite numbers (u, v, ug, vg, psi), got {echo(q0.tolist())}")
        q0 = np.r_[q0[:2], self.terrain.to_local(q0[2], q0[3]), q0[4:]]  # a copy: the caller's q0 stays
        if not self.terrain.contains(q0[2], q0[3]):
            raise InputError(f"initial contact (ug, vg) = {self.terrain.describe_point(q0[2], q0[3])} is outside the terrain's "
                             f"domain {self.terrain.describe_domain()}")
        times = output_grid(t_end, dt_out, t0)
        tic = time.perf_counter()
        try:
            run = run_with_events(self._event_model(), q0, None, times, self.events, progress=progress)
        except Interrupted as exc:  # propagates, with the samples done as a trajectory
            raise interrupted_run(exc, lambda r: with_events(self._trajectory(r.t, r.x), getattr(r, "events", ()),
                                                             breakpoints(self.omega))) from None
        wall = time.perf_counter() - tic
        traj = with_events(self._trajectory(run.t, run.x), run.events, breakpoints(self.omega))
        traj.stats = {"wall_time": wall, "steps": run.stats.get("steps", -1)}
        if run.stop is not None:
            return stop_run(traj, len(traj.t), *run.stop)
        stop = first_stop(traj.t, traj.contact_coords[..., 2:4], traj.kmin, self.terrain, self.checks, ["wheel"],
                          [self.contact], traj.contact_coords)
        if stop is not None:
            k, cause, msg = stop
            return stop_run(traj, k, cause, msg)
        if run.failed is not None:
            cause, why = self._explain(traj, run, times)
            msg = (f"integration failed after t = {traj.t[-1]:.4g} s ({why}); "
                   f"integrator: {run.failed}")
            return stop_run(traj, len(traj.t), cause, msg)
        return traj

    def _mapped(self, f, N: int):
        if (f.name(), N) not in self._maps:
            self._maps[(f.name(), N)] = f.map(N)
        return self._maps[(f.name(), N)]

    def _poses(self, Q):
        N = len(Q)
        R, c, p, n, _ = self._mapped(self.contact.pose, N)(Q.T)
        R = np.array(R).reshape(3, N, 3).transpose(1, 0, 2)
        return R[:, None], np.array(c).T[:, None], np.array(n).T[:, None]

    def _twists(self, q, z, t):
        """The wheel's angular velocity (the input, in the contact frame) and centre velocity, world frame."""
        R, c, p, n, Fc = (np.array(a) for a in self.contact.pose(q))
        w = np.array([s(np.atleast_1d(t))[0] for s in self.omega])
        om = Fc @ w
        return om[None], np.cross(om, c.ravel() - p.ravel())[None]

    def _stop_index(self, t, Q):
        kmin = np.array(self._mapped(self._diag, len(Q))(Q.T)).reshape(-1, 1)
        stop = first_stop(t, Q[:, None, 2:4], kmin, self.terrain, self.checks, ["wheel"])
        return None if stop is None else stop[0]

    def _event_model(self) -> EventModel:
        if not hasattr(self, "_emodel"):
            self._emodel = EventModel(self.dae, self.options, [self.contact], [slice(0, 5)], self._poses,
                                      lambda x, t: np.zeros(0), self._twists, self._stop_index, self._cache)
        return self._emodel

    def _explain(self, traj, run, times):
        """Name the likely cause of an integrator failure, as the vehicle's does: a contact becoming singular
        (from the samples and the latest state the integrator reached), the wheel leaving the terrain, or,
        as a last resort, no cause found."""
        k = len(traj.t) - 1
        kmin, coords, t_last = traj.kmin, traj.contact_coords[-1], traj.t[-1]
        if run.reached is not None:   # the latest state the integrator reached, closer to the failure
            t_last, q_r = run.reached[0], run.reached[1]
            kmin = np.vstack([kmin, np.array(self._diag(q_r)).reshape(1, 1)])
            coords = q_r[None]
        cause = becoming_singular(kmin, coords, [self.contact], ["the wheel"], self.checks, t_last)
        if cause is not None:
            return cause
        if k + 1 < len(times):
            qdot = np.array(self._rhs(run.x[-1], 0.0, times[k])).ravel()
            cause = leaving(self.terrain, [run.x[-1][2:4]], [qdot[2:4]], times[k + 1] - times[k], ["the wheel"])
            if cause is not None:
                return cause
        return Status.INTEGRATOR, unidentified(t_last, traj.t[-1])

    def _trajectory(self, t, Q) -> Trajectory:
        N = len(t)
        R, c, p, n, _ = self.contact.pose.map(N)(Q.T)
        # CasADi's map stacks matrix outputs horizontally: (3, 3N) -> (N, 3, 3)
        R = np.array(R).reshape(3, N, 3).transpose(1, 0, 2)
        kmin = np.array(self._diag.map(N)(Q.T)).reshape(N, 1)
        return Trajectory(
            t=np.asarray(t), r1=self.wheel.r1, r2=self.wheel.r2,
            wheel_R=R[:, None], wheel_center=np.array(c).T[:, None], contact_point=np.array(p).T[:, None],
            ground_normal=np.array(n).T[:, None], contact_coords=Q[:, None, :], kmin=kmin,
            terrain=self.terrain)


def simulate_wheel(wheel: Torus, terrain: Terrain, omega: Sequence, q0: Sequence[float] = PAPER_WHEEL_Q0,
                   t_end: float = 10.0, dt_out: float = 0.01, options: IntegratorOptions | None = None
                   ) -> Trajectory:
    """One-shot single-wheel simulation (see :class:`WheelSimulator`).

    Returns
    -------
    Trajectory
        As :meth:`WheelSimulator.simulate`: a run that stops early comes back
        cut at the stop, with ``success`` False, ``status`` and ``message``.
    """
    return WheelSimulator(wheel, terrain, omega, options).simulate(q0, t_end, dt_out)
