"""Vehicle simulation: the vehicle DAE of :mod:`wmr_casadi.models.vehicle` integrated by IDAS (or CVODES on its ODE form)."""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Sequence
import casadi as ca
import numpy as np
from ..models.description import VehicleDescription
from ..errors import InputError, InputTypeError, describe
from .integrators import IntegratorOptions, eliminate_linear, spline_dae
from ..results.trajectory import Trajectory
from ..models.signals import as_signal, breakpoints
from ..geometry.terrain import Terrain
from .stops import StopChecks, curvature_note, falling_to_singular, first_stop, interrupted_run, output_grid, stop_run
from ..interrupts import Interrupted
from ..models.vehicle import Placement, Vehicle, VehicleParams
from .events import EventModel, EventSettings, event_breakpoints, run_with_events


class VehicleSimulator:
    """Reusable vehicle simulation for fixed inputs (builds the DAE once).

    Parameters
    ----------
    vehicle : Vehicle
    inputs : sequence of signals, one per actuated joint
        For the 3-DOF vehicle ``theta1_dot, theta2_dot, phi3_dot`` (rad/s;
        ``vehicle.input_names`` in general): numbers, ``{'poly': [...]}``,
        ``{'t': [...], 'value': [...]}`` or Signals; evaluated inside IDAS.
    options : IntegratorOptions, optional
    """

    def __init__(self, vehicle: Vehicle, inputs: Sequence, options: IntegratorOptions | None = None):
        names = vehicle.input_names
        if not isinstance(inputs, (list, tuple)) or len(inputs) != len(names):
            raise InputError(f"`inputs` must be {len(names)} signals ({', '.join(names)}), got {inputs!r}")
        self.vehicle = vehicle
        self.inputs = [as_signal(s, n) for s, n in zip(inputs, names)]
        self.options = options or IntegratorOptions()
        self.options.validate()
        if hasattr(vehicle.terrain, "span_jet"):
            self.options = dataclasses.replace(self.options, expand=False)
        self.form = self.options.form
        self._problems: dict = {}
        self._cache: dict = {}
        self._maps: dict = {}
        #: Limits that stop a run early (singular contact)
        self.checks = StopChecks()
        #: How second contacts are found and located (``events.enabled = False``: one contact point for ever)
        self.events = EventSettings()
        #: What the integrator runs: :attr:`dae`, or the ODE with z solved for (``options.form``)
        self.problem = self._problem(self.form)

    @property
    def dae(self) -> dict:
        """The semi-explicit index-1 DAE (``x``, ``z``, ``t``, ``p``, ``ode``, ``alg``) of the vehicle."""
        return self._problem("dae")

    def _problem(self, form: str) -> dict:
        """The DAE (``form`` 'dae') or the ODE with ``z`` solved for (``'ode'``), built once each."""
        if form in self._problems:
            return self._problems[form]
        veh = self.vehicle
        x = ca.SX.sym("x", veh.nx)
        z = ca.SX.sym("z", veh.nz)
        t = ca.SX.sym("t")
        t0 = ca.SX.sym("t0")
        u = ca.vertcat(*[s.expr(t + t0) for s in self.inputs])
        if hasattr(veh.terrain, "span_jet"):
            prob = self._spline_dae(x, z, t, t0, form == "ode")
        elif form == "ode":
            us = ca.SX.sym("u", veh.nu)
            kin = veh.kinematics(x, z, us)
            f = eliminate_linear(x, z, us, kin["xdot"], kin["alg"])[0]
            prob = {"x": x, "p": t0, "t": t, "ode": ca.substitute(f, us, u)}
        else:
            prob = {"x": x, "z": z, "p": t0, "t": t, "ode": veh.ode(x, z, u), "alg": veh.alg(x, z, u)}
        self._problems[form] = prob
        return prob

    def _spline_dae(self, x, z, t, t0, eliminate: bool = False) -> dict:
        """The same DAE (or with ``eliminate`` the ODE) for a spline terrain, with its Jacobian given to
        the integrator explicitly (see :func:`wmr_casadi.integrate.spline_dae`); the jets are those at
        the contacts."""
        veh = self.vehicle
        Js = ca.SX.sym("jets", 6, veh.nw)
        us = ca.SX.sym("u", veh.nu)
        kin = veh.kinematics(x, z, us, [Js[:, i] for i in range(veh.nw)])
        return spline_dae(veh.terrain, x, z, t, t0, kin["xdot"], kin["alg"], Js, veh.layout.contact_sites,
                          us, self.inputs, self.options.jit, eliminate)

    def u_at(self, t) -> np.ndarray:
        """Input values at times ``t``, shape (len(t), nu)."""
        return np.stack([s(np.atleast_1d(t)) for s in self.inputs], -1)

    def simulate(self, placement: Placement, t_end: float = 20.0, dt_out: float = 0.01,
                 t0: float = 0.0, times=None, progress=None) -> Trajectory:
        """Integrate from a consistent placement (see :meth:`Vehicle.place`).

        Parameters
        ----------
        placement : Placement
        t_end, dt_out : float
            Duration and output spacing (s).
        t0 : float
            Start time (s) at which the inputs are evaluated.
        times : array_like, shape (N,), optional
            Explicit output times (strictly increasing, ``times[0]`` the start);
            overrides ``t_end``, ``dt_out`` and ``t0``.
        progress : Progress or bool, optional
            Report simulated time and integrator steps (see :mod:`wmr_casadi.progress`).

        Returns
        -------
        Trajectory
            A run that stops early is returned too, cut after its last good
            sample: ``success`` is True and ``status`` ``'completed'`` for a
            run to the last output time; otherwise ``success`` is False,
            ``status`` names the cause (``'domain'``: a wheel leaves the
            terrain, ``'singular_contact'``: a wheel's K1 + K* becomes
            singular, ``'singular_velocity'``: the inputs no longer determine
            the motion, ``'wedged'``: a wheel touches two points and the motion
            closes both (see :mod:`wmr_casadi.simulation.events`), ``'integrator'``: IDAS or CVODES fails for another
            reason) and ``message`` says which wheel, where and when, in one line.

        Raises
        ------
        InputTypeError
            If ``placement`` is not a :class:`Placement`.
        InputError
            If ``t_end``, ``dt_out`` or ``times`` is not allowed.
        KeyboardInterrupt
            :class:`~wmr_casadi.interrupts.Interrupted` on Ctrl-C, with the run up to there as
            ``partial`` (``status`` ``'interrupted'``).
        SimulationError
            If the velocity system is singular (or a contact singular) at the
            start: nothing is computed, there is no trajectory to return.
        """
        if not isinstance(placement, Placement):
            raise InputTypeError(f"`placement` must be a Placement (from Vehicle.place), got {describe(placement)}")
        veh = self.vehicle
        if times is None:
            times = output_grid(t_end, dt_out, t0)
        else:
            times = np.asarray(times, float)
            if times.ndim != 1 or len(times) < 2 or np.any(np.diff(times) <= 0):
                raise InputError("`times` must be a strictly increasing 1-D array of at least 2 times")
            t0 = float(times[0])
        z0 = veh.solve_velocities(placement.x0, self.u_at(t0)[0], t0)
        ode = self.form == "ode"
        tic = time.perf_counter()
        try:
            run = run_with_events(self._event_model(), placement.x0, None if ode else z0, times, self.events,
                                  progress=progress)
        except Interrupted as exc:  # propagates, with the samples done as a trajectory
            raise interrupted_run(exc, lambda r: self.trajectory(r.t, r.x, None if ode else r.z)) from None
        wall = time.perf_counter() - tic
        A, b = self._velocity_samples(run.x, run.t)
        ratio = self._singular_ratios(A)
        if ode:  # the velocities at the samples, solved as in the right-hand side
            run.z = np.full((len(run.t), veh.nz), np.nan)
            ok = ratio > 1e-12
            run.z[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
            run.z[0] = z0
        traj = self.trajectory(run.t, run.x, run.z)
        traj.stats = {"wall_time": wall, "steps": run.stats.get("steps", -1),
                      "placement_time": placement.wall_time}
        traj.breakpoints = tuple(sorted(breakpoints(self.inputs) + event_breakpoints(run.events)))
        traj.contact_events = np.array([e.row() for e in run.events]).reshape(-1, 8)
        if run.stop is not None:
            return stop_run(traj, len(traj.t), *run.stop)
        labels = [f"wheel {i + 1}" for i in range(veh.nw)]
        stop = first_stop(traj.t, traj.contact_coords[..., 2:4], traj.kmin, veh.terrain, self.checks, labels,
                          veh.contacts, traj.contact_coords)
        sing = self._singular_velocity(ratio, traj.t)
        if sing is not None and (stop is None or sing[0] < stop[0]):
            stop = sing
        if stop is not None:
            k, cause, msg = stop
            return stop_run(traj, k, cause, msg)
        if run.failed is not None:
            k = len(traj.t)
            cause, why = self._explain(traj, run, times)
            return stop_run(traj, k, cause, f"integration failed after t = {traj.t[-1]:.4g} s ({why}); "
                                              f"{self._method_name()}: {run.failed}")
        return traj

    def _event_model(self) -> EventModel:
        """The simulator as the contact-event loop sees it (:mod:`wmr_casadi.simulation.events`)."""
        if not hasattr(self, "_emodel"):
            veh = self.vehicle
            x, z, u = ca.SX.sym("x", veh.nx), ca.SX.sym("z", veh.nz), ca.SX.sym("u", veh.nu)
            e = veh.kinematics(x, z, u)
            twist = ca.Function("wheel_twists", [x, z, u], [ca.horzcat(*e["omega"]), ca.horzcat(*e["cdot"])])
            ode = self.form == "ode"

            def velocities(xk, t):
                zk = veh.solve_velocities(xk, self.u_at(t)[0], t)
                return np.zeros(0) if ode else zk

            def twists(xk, zk, t):
                uk = self.u_at(t)[0]
                if not zk.size:
                    zk = veh.solve_velocities(xk, uk, t)
                om, cd = twist(xk, zk, uk)
                return np.array(om).T, np.array(cd).T

            def poses(X):
                tr = self.trajectory(np.zeros(len(X)), X)
                return tr.wheel_R, tr.wheel_center, tr.ground_normal

            def stop_index(t, X):
                kmin = np.array(self._mapped(veh.outputs, len(X))(X.T)[7]).T
                stop = first_stop(t, X[:, :veh.layout.n_contact].reshape(len(X), veh.nw, 5)[..., 2:4], kmin,
                                  veh.terrain, self.checks, [f"wheel {i + 1}" for i in range(veh.nw)])
                return None if stop is None else stop[0]

            self._emodel = EventModel(self.problem, self.options, list(veh.contacts),
                                      [veh.layout.contact(i) for i in range(veh.nw)], poses, velocities, twists,
                                      stop_index, self._cache)
        return self._emodel

    def _method_name(self) -> str:
        method = self.options.method
        if method == "auto":
            method = "cvodes" if self.form == "ode" else "idas"
        return method.upper()

    def _velocity_samples(self, X, t):
        """``A`` (N, nz, nz) and ``b`` (N, nz) of the velocity system at the samples."""
        veh = self.vehicle
        N = len(t)
        A, b = self._mapped(veh.velocity_system, N)(X.T, self.u_at(t).T)
        return np.array(A).reshape(veh.nz, N, veh.nz).transpose(1, 0, 2), np.array(b).T

    @staticmethod
    def _singular_ratios(A):
        s = np.linalg.svd(A, compute_uv=False)
        return s[:, -1] / s[:, 0]

    def _singular_velocity(self, ratio, t):
        bad = ratio <= 1e-9
        if not bad.any():
            return None
        k = int(np.argmax(bad))
        return k, "singular_velocity", (f"the velocity equations are singular at t = {t[k]:.4g} s (singular value "
                                        f"ratio {ratio[k]:.2e}): the inputs no longer determine the motion")

    def _explain(self, traj, run, times):
        k = len(traj.t) - 1
        kmin = traj.kmin
        falling = falling_to_singular(kmin, self.checks)
        if np.any(falling):
            i = int(np.argmin(np.where(falling, kmin[-1] / kmin[0], np.inf)))
            note = curvature_note(self.vehicle.contacts[i], traj.contact_coords[-1, i])
            return "singular_contact", f"wheel {i + 1}'s contact is becoming singular: {note}"
        ratios = []
        for xk, tk in ((run.x[0], traj.t[0]), (run.x[-1], traj.t[-1])):
            A, _ = self.vehicle.velocity_system(xk, self.u_at(tk)[0])
            s = np.linalg.svd(np.array(A), compute_uv=False)
            ratios.append(s[-1] / s[0])
        # the conditioning fell by orders of magnitude on the way to the failure
        if ratios[1] < 1e-6 or (ratios[1] < 1e-3 and ratios[1] < 0.1 * ratios[0]):
            return "singular_velocity", (f"the velocity equations are becoming singular (singular value ratio "
                                         f"{ratios[1]:.1e}, {ratios[0]:.1e} at the start)")
        if k + 1 < len(times):
            dt = times[k + 1] - times[k]
            xd = np.array(self.vehicle.ode(run.x[-1], run.z[-1], self.u_at(traj.t[-1])[0])).ravel()
            for i in range(self.vehicle.nw):
                ground = self.vehicle.layout.ground_point(i)
                nxt = run.x[-1][ground] + 2 * dt * xd[ground]
                if not self.vehicle.terrain.contains(nxt[0], nxt[1]):
                    return "domain", f"wheel {i + 1} is about to leave the terrain"
        return "integrator", "cause not identified"

    def _mapped(self, f, N: int):
        # building a mapped Function costs milliseconds; runs on one grid reuse it
        key = (f.name(), N)
        if key not in self._maps:
            self._maps[key] = f.map(N)
        return self._maps[key]

    def trajectory(self, t, X, Z=None) -> Trajectory:
        """Trajectory (poses, joints, residuals) from sampled states ``X`` (N, nx) and ``Z`` (N, nz)."""
        veh = self.vehicle
        N, W = len(t), veh.nw
        o = self._mapped(veh.outputs, N)(X.T)
        R = np.array(o[0]).reshape(3, N, W, 3).transpose(1, 2, 0, 3)  # (3, N*W*3) -> (N, W, 3, 3)
        c = np.array(o[1]).reshape(3, N, W).transpose(1, 2, 0)
        p = np.array(o[2]).reshape(3, N, W).transpose(1, 2, 0)
        n = np.array(o[3]).reshape(3, N, W).transpose(1, 2, 0)
        Rp = np.array(o[4]).reshape(3, N, 3).transpose(1, 0, 2)
        P = np.array(o[5]).T
        closure = np.array(o[6]).T
        kmin = np.array(o[7]).T
        U = self.u_at(t)
        slip = None
        if Z is not None:
            slip = np.array(self._mapped(veh.slip_speed, N)(X.T, Z.T, U.T)).T
        radii = np.array([w.torus_radii for w in veh.description.wheels])
        r1 = float(radii[0, 0]) if np.all(radii[:, 0] == radii[0, 0]) else radii[:, 0]
        r2 = float(radii[0, 1]) if np.all(radii[:, 1] == radii[0, 1]) else radii[:, 1]
        return Trajectory(
            t=np.asarray(t), r1=r1, r2=r2, wheel_R=R, wheel_center=c, contact_point=p,
            ground_normal=n, contact_coords=X[:, :veh.layout.n_contact].reshape(N, W, 5), kmin=kmin, terrain=veh.terrain,
            platform_R=Rp, platform_p=P, joints=X[:, veh.layout.joint_slice], joint_names=veh.joint_names, closure=closure,
            closure_names=veh.closure_names, inputs=U, input_names=veh.input_names, slip_speed=slip)


def simulate_vehicle(terrain: Terrain, inputs: Sequence, x: float = 0.0, y: float = 0.0,
                     heading: float = math.pi / 2, phi3: float | None = None, t_end: float = 20.0,
                     dt_out: float = 0.01, params: VehicleParams | VehicleDescription | None = None,
                     options: IntegratorOptions | None = None, delta1: float | None = None,
                     delta2: float | None = None, **joints: float) -> Trajectory:
    """One-shot vehicle simulation: place the vehicle, then integrate (see :class:`VehicleSimulator`).

    Returns
    -------
    Trajectory
        As :meth:`VehicleSimulator.simulate`: a run that stops early comes back
        cut at the stop, with ``success`` False, ``status`` and ``message``.

    Raises
    ------
    PlacementError
        If no consistent placement exists at the requested pose.
    """
    veh = Vehicle(terrain, params)
    placement = veh.place(x, y, heading, phi3, delta1, delta2, **joints)
    return VehicleSimulator(veh, inputs, options).simulate(placement, t_end, dt_out)
