"""Vehicle simulation: the vehicle DAE of :mod:`wmr_casadi.models.vehicle` integrated by IDAS (or CVODES on its ODE form)."""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Sequence
import casadi as ca
import numpy as np
from ..models.description import VehicleDescription
from ..errors import InputError, InputTypeError, describe, echo
from .dae import eliminate_linear, spline_dae
from .integrators import IntegratorOptions
from ..results.trajectory import Trajectory
from ..models.signals import as_signal, breakpoints
from ..geometry.terrain import JetTerrain, Terrain
from .stops import (StopChecks, becoming_singular, first_stop, interrupted_run, leaving, output_grid, stop_run,
                    unidentified)
from ..interrupts import Interrupted
from ..status import Status
from ..models.vehicle import Placement, Vehicle, VehicleParams
from .jit import compiled
from .events import EventModel, EventSettings, EventsAttribute, run_with_events, with_events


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

    #: How second contacts are found and located: an EventSettings, or a bool for its ``enabled``
    events = EventsAttribute()

    def __init__(self, vehicle: Vehicle, inputs: Sequence, options: IntegratorOptions | None = None):
        names = vehicle.input_names
        if not isinstance(inputs, (list, tuple)) or len(inputs) != len(names):
            raise InputError(f"`inputs` must be {len(names)} signals ({', '.join(names)}), got {echo(inputs)}")
        self.vehicle = vehicle
        self.inputs = [as_signal(s, n) for s, n in zip(inputs, names)]
        self.options = options or IntegratorOptions()
        self.options.validate()
        if isinstance(vehicle.terrain, JetTerrain):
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
        if isinstance(veh.terrain, JetTerrain):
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
            raise interrupted_run(exc, lambda r: with_events(self.trajectory(r.t, r.x, None if ode else r.z),
                                                             getattr(r, "events", ()),
                                                             breakpoints(self.inputs))) from None
        wall = time.perf_counter() - tic
        state = self._state_samples(run.x, run.t)  # the outputs and the velocity system, in one call
        A, b = state[1], state[2]
        ratio = self._singular_ratios(A)
        if ode:  # the velocities at the samples, solved as in the right-hand side
            run.z = np.full((len(run.t), veh.nz), np.nan)
            ok = ratio > 1e-12
            run.z[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
            run.z[0] = z0
        traj = with_events(self._trajectory(run.t, run.x, run.z, state), run.events, breakpoints(self.inputs))
        traj.stats = {"wall_time": wall, "steps": run.stats.get("steps", -1),
                      "placement_time": placement.wall_time}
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
                kmin = self._state_samples(X, t)[0][7][..., 0]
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

    def _state_samples(self, X, t):
        """What the samples ``X`` (N, nx) at times ``t`` give without the velocities.

        Returns
        -------
        outputs : list of ndarray
            Those of :attr:`Vehicle.outputs`, each (N, rows, cols).
        A : ndarray, shape (N, nz, nz)
        b : ndarray, shape (N, nz)
            The velocity system ``A z = b``.
        C : ndarray, shape (N, nw, m)
            The span rows at the contacts (m = 0 unless compiled on a spline terrain).
        """
        C = self._span_rows(X)
        o = self._samples("state", X, self.u_at(t), C)
        return o[:8], o[8], o[9][..., 0], C

    @staticmethod
    def _singular_ratios(A):
        """``s_min / s_max`` of each ``A`` (N, n, n) where it is at most 1e-8, a smaller positive bound elsewhere.

        The exact ratio is only compared with 1e-9 and 1e-12 (and reported where it falls below):
        ``1 / (|A|_F |A^-1|_F)`` is between ``ratio / n`` and ``ratio``, and an LU inverse costs a
        third of the SVDs, which are then taken only where the bound cannot decide.
        """
        try:
            bound = 1.0 / (np.linalg.norm(A, axis=(1, 2)) * np.linalg.norm(np.linalg.inv(A), axis=(1, 2)))
        except np.linalg.LinAlgError:  # an exactly singular sample
            bound = np.zeros(len(A))
        ratio = np.where(np.isfinite(bound), bound, 0.0)
        near = ratio <= 1e-8
        if near.any():
            s = np.linalg.svd(A[near], compute_uv=False)
            ratio[near] = s[:, -1] / s[:, 0]
        return ratio

    def _singular_velocity(self, ratio, t):
        bad = ratio <= 1e-9
        if not bad.any():
            return None
        k = int(np.argmax(bad))
        return k, Status.SINGULAR_VELOCITY, (f"the velocity equations are singular at t = {t[k]:.4g} s (singular value "
                                        f"ratio {ratio[k]:.2e}): the inputs no longer determine the motion")

    def _explain(self, traj, run, times):
        k = len(traj.t) - 1
        veh = self.vehicle
        labels = [f"wheel {i + 1}" for i in range(veh.nw)]
        kmin, coords, t_last = traj.kmin, traj.contact_coords[-1], traj.t[-1]
        if run.reached is not None:   # the latest state the integrator reached, closer to the failure
            t_last, x_r = run.reached[0], run.reached[1]
            kmin = np.vstack([kmin, self._state_samples(x_r[None], np.array([t_last]))[0][7][..., 0]])
            coords = x_r[:veh.layout.n_contact].reshape(veh.nw, 5)
        cause = becoming_singular(kmin, coords, veh.contacts, labels, self.checks, t_last)
        if cause is not None:
            return cause
        ratios = [self._conditioning(run.x[0], traj.t[0]), self._conditioning(run.x[-1], traj.t[-1])]
        # the conditioning fell by orders of magnitude on the way to the failure
        if ratios[1] < 1e-6 or (ratios[1] < 1e-3 and ratios[1] < 0.1 * ratios[0]):
            return Status.SINGULAR_VELOCITY, (f"the velocity equations are becoming singular (singular value ratio "
                                         f"{ratios[1]:.1e}, {ratios[0]:.1e} at the start)")
        runaway = self._runaway_rates(run, traj)
        if runaway is not None:
            return Status.SINGULAR_VELOCITY, runaway
        if k + 1 < len(times):
            xd = np.array(veh.ode(run.x[-1], run.z[-1], self.u_at(traj.t[-1])[0])).ravel()
            sites = [veh.layout.ground_point(i) for i in range(veh.nw)]
            cause = leaving(veh.terrain, [run.x[-1][g] for g in sites], [xd[g] for g in sites],
                            times[k + 1] - times[k], labels)
            if cause is not None:
                return cause
        return Status.INTEGRATOR, unidentified(t_last, traj.t[-1])

    def _conditioning(self, x, t: float) -> float:
        """Singular value ratio ``s_min / s_max`` of the velocity equations at state ``x`` and time ``t``."""
        A, _ = self.vehicle.velocity_system(x, self.u_at(t)[0])
        s = np.linalg.svd(np.array(A), compute_uv=False)
        return float(s[-1] / s[0])

    def _runaway_rates(self, run, traj, back: int = 3):
        """A message if the passive joint rates blow up over the last ``back`` samples, else None.

        Near a singular configuration of the mechanism the passive rates grow like ``1 / (t* - t)``: the
        integrator fails before the conditioning of the velocity equations at the last sample shows it.
        Named so when the largest passive rate grew tenfold over the last ``back`` samples to at least
        1 rad/s (or m/s) while the singular value ratio of the velocity equations fell.
        """
        lay = self.vehicle.layout
        rates = run.z[:, lay.passive_rates] if run.z.ndim == 2 else np.zeros((len(run.t), 0))
        if len(run.t) <= back or not rates.shape[1] or not np.all(np.isfinite(rates[-back - 1:])):
            return None
        now, then = np.abs(rates[-1]), np.abs(rates[-back - 1])
        j = int(np.argmax(now))
        if not (now[j] >= 1.0 and now[j] >= 10 * max(then.max(), 1e-12)):
            return None
        ratios = [self._conditioning(run.x[k], run.t[k]) for k in (-back - 1, -1)]
        if not ratios[1] < ratios[0]:
            return None
        name = lay.passive[j]
        unit = "m/s" if lay.joints[lay.joint_column(name)][1] == "axle" else "rad/s"
        return (f"the passive joint rates grow without bound: {name}' reaches {rates[-1, j]:.3g} {unit} at t = "
                f"{run.t[-1]:.4g} s, {now[j] / max(then.max(), 1e-12):.3g} times the largest passive rate "
                f"{run.t[-1] - run.t[-back - 1]:.3g} s before, while the singular value ratio of the velocity "
                f"equations fell from {ratios[0]:.2e} to {ratios[1]:.2e}: the mechanism is running into a "
                f"singular configuration, where the inputs no longer determine the motion")

    def _samplers(self) -> dict:
        """The output stage's Functions of one sample, dense outputs: ``state(x, u, C)`` (those of
        :attr:`Vehicle.outputs`, then ``A`` and ``b`` of the velocity system), ``slip(x, z, u, C)``
        and ``span(q)`` (a contact's span number; None when ``C`` is empty).

        ``C`` (m, nw) holds the spline span rows at the contacts (m = 0 on other terrains); the
        kinematics are :class:`Vehicle`'s own graph with the height jets from those rows, so that
        the Functions are SX and compile with the model (``options.jit``). Without ``jit`` they are
        the model's Functions as they are, in CasADi's virtual machine.
        """
        if getattr(self, "_stage", None) is not None:
            return self._stage
        veh, W = self.vehicle, self.vehicle.nw
        x, z, u = ca.SX.sym("x", veh.nx), ca.SX.sym("z", veh.nz), ca.SX.sym("u", veh.nu)
        span = None
        if self.options.jit and isinstance(veh.terrain, JetTerrain) and hasattr(veh, "outputs_jets"):
            C = ca.SX.sym("C", veh.terrain.span_arrays()["table"].shape[1], W)
            sites = veh.layout.contact_sites
            jets = ca.horzcat(*[veh.terrain.span_jet(x[k:k + 2], C[:, i]) for i, k in enumerate(sites)])
            state = [*veh.outputs_jets(x, jets), *veh.velocity_system_jets(x, u, jets)]
            slip = [veh.slip_speed_jets(x, z, u, jets)]
            # a closed form on a uniform grid (compiled with the rest), a binary search otherwise
            q = (ca.SX if veh.terrain.span_arrays()["uniform"] else ca.MX).sym("q", 2)
            span = ca.Function("sim_span", [q], [veh.terrain.span_index(q)])
        else:
            C = ca.SX.sym("C", 0, W)
            state = [*veh.outputs(x), *veh.velocity_system(x, u)]
            slip = [veh.slip_speed(x, z, u)]
        funs = [ca.Function("sim_state", [x, u, C], [ca.densify(o) for o in state]),
                ca.Function("sim_slip", [x, z, u, C], [ca.densify(o) for o in slip])]
        if span is not None and span.is_a("SXFunction"):
            funs.append(span)
        if self.options.jit:
            funs = compiled(funs, "wmr_outputs")
        self._stage = dict(state=funs[0], slip=funs[1], span=funs[2] if len(funs) > 2 else span)
        return self._stage

    def _span_rows(self, X):
        """The span rows at the contacts of the samples ``X`` (N, nx): (N, nw, m), read from the table."""
        span = self._samplers()["span"]
        if span is None:
            return np.zeros((len(X), self.vehicle.nw, 0))
        q = np.stack([X[:, k:k + 2] for k in self.vehicle.layout.contact_sites], 1)
        k = self._call(self._mapped(span, q.shape[0] * q.shape[1]), [q])[0]
        return self.vehicle.terrain.span_arrays()["table"][k.astype(np.intp)].reshape(len(X), self.vehicle.nw, -1)

    def _samples(self, name: str, X, *args) -> list:
        """One output-stage Function (see :meth:`_samplers`) at the samples ``X`` (N, nx) and
        ``args`` (N, ...) each: its outputs as arrays (N, rows, cols), no DM in between."""
        f = self._samplers()[name]
        N = len(X)
        outs = self._call(self._mapped(f, N), [X, *args])
        # output i of the map is (rows, cols N) in column-major order: (N, cols, rows) in numpy's
        return [o.reshape(N, f.size2_out(i), f.size1_out(i)).transpose(0, 2, 1) for i, o in enumerate(outs)]

    @staticmethod
    def _call(f, args) -> list:
        """``f`` on C-ordered arrays (N, ...) that are its inputs (.., N) in column-major order,
        written into new arrays through CasADi's buffer interface (no conversions)."""
        buf, run = f.buffer()
        args = [np.ascontiguousarray(a, float).ravel() for a in args]
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        outs = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
        for i, o in enumerate(outs):
            buf.set_res(i, memoryview(o))
        run()
        return outs

    def _mapped(self, f, N: int):
        # building a mapped Function costs milliseconds; runs on one grid reuse it
        key = (f.name(), N)
        if key not in self._maps:
            self._maps[key] = f.map(N)
        return self._maps[key]

    def trajectory(self, t, X, Z=None) -> Trajectory:
        """Trajectory (poses, joints, residuals) from sampled states ``X`` (N, nx) and ``Z`` (N, nz)."""
        return self._trajectory(t, X, Z, None)

    def _trajectory(self, t, X, Z, state) -> Trajectory:
        """:meth:`trajectory`, with the outputs from :meth:`_state_samples` if ``state`` is given."""
        veh = self.vehicle
        N, W = len(t), veh.nw
        o, _, _, C = self._state_samples(X, t) if state is None else state
        R = o[0].reshape(N, 3, W, 3).transpose(0, 2, 1, 3)  # (N, 3, 3 W) -> (N, W, 3, 3)
        c, p, n = (o[k].transpose(0, 2, 1) for k in (1, 2, 3))
        Rp = o[4]
        P, closure, kmin = (o[k][..., 0] for k in (5, 6, 7))
        U = self.u_at(t)
        slip = None
        if Z is not None:
            slip = self._samples("slip", X, np.asarray(Z, float), U, C)[0][..., 0]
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
