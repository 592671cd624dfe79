"""Contact transfer: the run loop that moves a wheel's contact to a second point of the ground.

Montana's equations follow one contact point that moves smoothly.  Where the ground is more
concave than the wheel, or a stone rises ahead of it, the wheel meets the ground at a second
point first (physics-notes section 6).  The loop here keeps the fast path (one integrator call
over the output grid, :func:`~wmr_casadi.simulation.integrators.run_grid`), then checks each
sample for a second contact (:mod:`~wmr_casadi.simulation.second_contacts`): the local minima of
the wheel's clearance above the terrain other than the current contact.  At the first sample where
one is below the ground, the crossing is located between that sample and the one before, by
integrating again from there and root finding to :attr:`EventSettings.clearance_tol` in
clearance.  There the wheel's contact coordinates jump to the new point (the wheel pose, the
platform and the joints do not change; ``psi`` follows from ``R12(psi) = F2^T R_0w F1``), the
velocities are solved again, and the integration restarts on the rest of the grid.  The old point
must open under the new motion; if it would close as well the wheel is wedged, and the run stops.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Sequence

import casadi as ca
import numpy as np

from ..errors import SimulationError
from ..interrupts import Interrupted
from ..status import Status
from ..geometry.clearance import Candidate, contact_for_pose, torus_points
from .dae import scaled_dae
from .event_settings import EventSettings, EventsAttribute, event_settings
from .integrators import GridRun, IntegratorOptions, add_steps, run_grid
from .second_contacts import SampleHit, SecondContacts, WheelCandidate

__all__ = ["EventSettings", "event_settings", "EventsAttribute", "ContactEvent", "EventModel", "EventRun",
           "run_with_events", "with_events",
           "CHUNK", "OPENING"]

#: Least opening rate of the old point per m/s of centre speed (1/s): far below a real lift-off, above round-off
OPENING = 1e-6
#: Samples per integrator call after a transfer: a missed contact costs one piece again, each call a restart
CHUNK = 25
#: Steps per output interval on rough ground, 100x the ~20 one takes: bounds a failure's cost (hard ones are split)
ROUGH_STEPS = 2000


@dataclass
class ContactEvent:
    """One transfer: at time ``t`` wheel ``wheel`` (0-based) moved its contact from ``old`` to ``new``.

    ``old``, ``new`` (3,) are the ground points; ``old_uv``, ``new_uv`` (2,) the torus coordinates;
    ``centre`` (3,) the wheel centre at ``t``.
    """

    t: float
    wheel: int
    old: np.ndarray
    new: np.ndarray
    old_uv: np.ndarray
    new_uv: np.ndarray
    centre: np.ndarray

    def row(self) -> np.ndarray:
        """``(t, wheel, old x, y, z, new x, y, z)``: one row of ``contact_events``."""
        return np.r_[self.t, self.wheel, self.old, self.new]


@dataclass
class EventModel:
    """What the loop needs to know of a simulator.

    Attributes
    ----------
    dae : dict
        The DAE (or ODE) that :func:`run_grid` integrates; ``p[0]`` the time offset.
    options : IntegratorOptions
    contacts : list of ContactModel
        One per wheel (its torus and the terrain).
    slices : list of slice
        Each wheel's contact coordinates ``(u, v, ug, vg, psi)`` in ``x``.
    poses : callable
        ``poses(X (N, nx)) -> (R (N, W, 3, 3), c (N, W, 3), normal (N, W, 3))``.
    velocities : callable
        ``velocities(x (nx,), t) -> z (nz,)``: the algebraic state for a state (empty for an ODE).
    twists : callable
        ``twists(x, z, t) -> (omega (W, 3), cdot (W, 3))``: each wheel's angular velocity and
        centre velocity in the world.
    stop_index : callable or None
        ``stop_index(t (N,), X (N, nx)) -> int or None``: first sample at which the simulator will
        stop the run anyway (singular contact, off the map); no transfer is looked for after it.
    """

    dae: dict
    options: IntegratorOptions
    contacts: list
    slices: list
    poses: Callable
    velocities: Callable
    twists: Callable
    stop_index: Callable | None = None
    cache: dict = field(default_factory=dict)


@dataclass
class EventRun(GridRun):
    """A :class:`GridRun` with the transfers; ``stop`` is None or ``(cause, message)`` (a wedged wheel).

    ``reached`` is ``(t, x, z)``, the latest state the integrator reached after the last sample of a
    failed run (closer to the failure than the samples; None if not known)."""

    events: list = field(default_factory=list)
    stop: tuple | None = None
    reached: tuple | None = None


class _Sample(NamedTuple):
    """The state ``x``, ``z`` (``z`` empty for an ODE) at time ``t`` (s)."""

    t: float
    x: np.ndarray
    z: np.ndarray


class _Integrated(NamedTuple):
    """The state an integration reached and the integrator steps it took (-1: not known)."""

    x: np.ndarray
    z: np.ndarray
    steps: int


class _Hit(NamedTuple):
    """Second contacts to locate: they crossed the ground in ``(start.t, tb]``; the run's first ``keep``
    samples are kept, and ``before`` holds its states before ``start``, latest first (for a candidate seen late)."""

    keep: int
    candidates: list[WheelCandidate]
    start: _Sample
    tb: float
    before: list[_Sample]


class _Through(NamedTuple):
    """A failing interval integrated to its end in parts without a second contact (it was only too hard for
    one call): the state at its end and the steps."""

    x: np.ndarray
    z: np.ndarray
    steps: int


class _Crossing(NamedTuple):
    """Where a candidate's clearance crosses zero: time, state, the candidate there, steps from the bracket's start."""

    t: float
    x: np.ndarray
    z: np.ndarray
    candidate: Candidate
    steps: int


class _Trial(NamedTuple):
    """A trial time of the root finding: the candidate's clearance there (None where its basin is not apart
    from the contact), the state (None where the integrator failed) and the candidate."""

    t: float
    clearance: float | None
    state: _Integrated | None
    candidate: Candidate | None


class _Loop:
    """What runs with events on one model reuse (the search, the integrators), and how far the latest got."""

    def __init__(self, model: EventModel, settings: EventSettings):
        self.m, self.s = model, settings
        self.search = SecondContacts(model.contacts, model.slices, model.poses, settings)
        self.scaled = scaled_dae(model.dae)
        self.rough_options = dataclasses.replace(model.options,
                                                 max_num_steps=min(model.options.max_num_steps, ROUGH_STEPS))
        self.scaled_integrators: dict = {}
        #: the latest state an integration reached past a failure, a _Sample (see _search_failed_interval)
        self.reached = None

    # where is the state at time t (from a known sample) ----------------------------------------
    def state_at(self, a: _Sample, t: float, split: bool = True) -> _Integrated | None:
        """The state at ``t`` integrated from ``a``, or None if the integrator fails.

        On the step budget of the rough pieces (:data:`ROUGH_STEPS`); a span the budget does not cover
        is tried once more in two halves (``split``)."""
        if t <= a.t:
            return _Integrated(a.x, a.z, 0)
        p_rest = [a.t, t - a.t]
        run = run_grid(self.scaled, a.x, a.z if a.z.size else None, np.array([0.0, 1.0]), self.rough_options,
                       p_extra=p_rest, cache=self.scaled_integrators)
        if run.failed is None and len(run.t) == 2:
            return _Integrated(run.x[-1], run.z[-1], run.stats.get("steps", -1))
        if not split:
            return None
        mid = 0.5 * (a.t + t)
        first = self.state_at(a, mid, False)
        second = None if first is None else self.state_at(_Sample(mid, first.x, first.z), t, False)
        if second is None:
            return None
        return _Integrated(second.x, second.z, add_steps(first.steps, second.steps))

    # the crossing between two samples ------------------------------------------------------------
    def locate(self, hit: _Hit, wheel: int, cand: Candidate) -> _Crossing | None:
        """Where ``cand``'s clearance crosses zero in ``(hit.start.t, hit.tb]``, or None if the integrator
        fails on the way.

        Regula falsi with the Illinois rule (bisection while the clearance at the bracket's start is not
        known), on the clearance of the candidate's minimum, followed by Newton at each trial time.  If the
        candidate is below the ground at the start already (it was seen late), the bracket moves back to
        the earlier states ``hit.before`` until it is above the ground or not yet formed; the time found is
        then before ``hit.start.t``.
        """
        cl = self.search.clear[wheel]
        uv = cand.uv
        a, tb = hit.start, hit.tb

        def g(t) -> _Trial | None:
            """The trial at ``t``; its clearance None where the candidate's basin does not exist apart from
            the contact (not yet formed, or merged with it): it does not touch there."""
            st = self.state_at(a, t)
            if st is None:
                return None
            R, c, _ = self.m.poses(st.x[None])
            cd = cl.minimise(uv, R[0, wheel], c[0, wheel])
            uvc = st.x[self.m.slices[wheel]][0:2]
            if cd is None or np.linalg.norm(torus_points(cl.wheel.r1, cl.wheel.r2, *cd.uv)[0]
                                            - torus_points(cl.wheel.r1, cl.wheel.r2, *uvc)[0]) < cl.apart:
                return _Trial(t, None, st, cd)
            return _Trial(t, cd.clearance, st, cd)

        hi = g(tb)
        if hi is None or hi.clearance is None or hi.clearance >= 0:
            hi = _Trial(tb, cand.clearance, self.state_at(a, tb), cand)
            if hi.state is None:
                return None
        lo = g(a.t)
        back = list(hit.before)
        while lo is not None and lo.clearance is not None and lo.clearance < -self.s.clearance_tol and back:
            hi, tb = lo, a.t       # the crossing is before a.t: bracket from the state before
            uv = lo.candidate.uv
            a = back.pop(0)
            lo = g(a.t)
        glo = None if lo is None or lo.clearance is None or lo.clearance <= 0 else lo.clearance
        tlo, thi, ghi = a.t, tb, hi.clearance
        best, side = hi, 0
        for _ in range(200):
            if abs(best.clearance) <= self.s.clearance_tol or thi - tlo <= 1e-15 * max(1.0, abs(thi)):
                break
            tm = 0.5 * (tlo + thi) if glo is None else thi - ghi * (thi - tlo) / (ghi - glo)
            if not tlo < tm < thi:
                tm = 0.5 * (tlo + thi)
            res = g(tm)
            if res is None:
                return None
            if res.clearance is None:    # no separate minimum yet: the crossing is later
                tlo, glo, side = tm, None, 0
                continue
            uv = res.candidate.uv
            if res.clearance < 0:
                thi, ghi = tm, res.clearance
                if side == -1 and glo is not None:
                    glo *= 0.5
                side = -1
            else:
                tlo, glo = tm, res.clearance
                if side == 1:
                    ghi *= 0.5
                side = 1
            if abs(res.clearance) < abs(best.clearance):
                best = res
        if abs(best.clearance) > 10 * self.s.clearance_tol:
            return None                  # not converged: say so rather than transfer to a wrong point
        return _Crossing(best.t, best.state.x, best.state.z, best.candidate, best.state.steps)

    def opening(self, x, z, t, wheel, old_uv, new_point):
        """Normal rate (m/s) of the torus's material point at ``old_uv`` under the motion of ``(x, z)``."""
        R, c, _ = self.m.poses(x[None])
        R, c = R[0, wheel], c[0, wheel]
        om, cd = self.m.twists(x, z, t)
        X = c + R @ np.array(self.m.contacts[wheel].wheel.point(ca.DM(old_uv))).ravel()
        vel = cd[wheel] + np.cross(om[wheel], X - c)
        n = np.array(self.m.contacts[wheel].ground.geometry(ca.DM(X[:2]))[1])[:, 2]
        return float(n @ vel), X


def run_with_events(model: EventModel, x0, z0, times: np.ndarray, settings: EventSettings | None = None,
                    progress=None) -> EventRun:
    """Integrate over the output grid ``times``, transferring contacts where a wheel meets the ground again.

    Parameters
    ----------
    model : EventModel
    x0 : array_like, shape (nx,)
    z0 : array_like, shape (nz,) or None
    times : ndarray, shape (N,)
    settings : EventSettings, optional
    progress : Progress or bool, optional
        Passed to each integrator run.

    Returns
    -------
    EventRun
        Samples at ``times`` (up to a failure or a stop), the transfers in time order, and the
        integrator steps summed over the pieces.  A sample after a transfer has the new contact
        coordinates; the transfer time itself is not a sample.  ``stop`` is ``(status, message)`` for a
        wedged wheel (``'wedged'``), too many transfers (``'events'``), a second contact whose time could
        not be located (``'integrator'``) or a velocity system singular after a transfer
        (``'singular_velocity'``); the samples up to there are kept.

    Raises
    ------
    SimulationError
        If a wheel is already inside the ground at the start (a point of its torus other than its
        contact below the terrain): there is nothing to integrate.
    """
    s = EventSettings() if settings is None else event_settings(settings)
    s.validate()
    times = np.asarray(times, float)
    x0 = np.asarray(x0, float).ravel()
    z0 = np.zeros(0) if z0 is None else np.asarray(z0, float).ravel()
    if not s.enabled:
        run = run_grid(model.dae, x0, z0 if z0.size else None, times, model.options, cache=model.cache,
                       progress=progress)
        reached = None
        if run.failed is not None and len(run.t) < len(times):   # how close to the failure it gets, to name it
            loop = _loop(model, s)
            _search_failed_interval(loop, run, times, look=False)
            reached = loop.reached if loop.reached.t > run.t[-1] else None
        return EventRun(run.t, run.x, run.z, run.failed, run.stats, reached=reached)
    loop = _loop(model, s)
    if loop.search.may_touch(x0[None]):
        inside = loop.search.first_hit(x0[None], 0, 1)
        if inside is not None:   # the placement puts a wheel into the ground somewhere else than its contact
            i, cd = inside.candidates[0]
            raise SimulationError(f"wheel {i + 1} is inside the ground at the start (t = {times[0]:.6g} s): its torus "
                                  f"point {_pt(cd.point)} is {-cd.clearance:.3g} m below the terrain; place the "
                                  f"vehicle where each wheel touches the ground at one point only",
                                  t=float(times[0]), cause="placement")
    # one integrator call over the whole grid where no second contact can occur; else (and after a
    # first transfer) pieces of CHUNK samples, so that a missed contact costs one piece
    smooth = loop.search.bounds is None or not loop.search.may_touch(x0[None])
    pieces = _Pieces(model, loop, s, times, progress, [x0], [z0])
    try:
        return pieces.integrate(_Sample(times[0], x0, z0), None if smooth else CHUNK)
    except Interrupted as exc:  # Ctrl-C: the samples kept so far, with the transfers before them
        exc.partial = pieces.result(None, -1)
        raise


def _loop(model: EventModel, s: EventSettings) -> _Loop:
    """The :class:`_Loop` for ``s`` on ``model``, cleared for a new run; the screen, the clearance graphs
    and the integrators are built once (kept in ``model.cache``)."""
    key = ("events", repr(s))
    if key not in model.cache:
        model.cache[key] = _Loop(model, s)
    loop = model.cache[key]
    loop.reached = None
    return loop


@dataclass
class _Pieces:
    """The piecewise integration of :func:`run_with_events`: what it integrates, and the samples on the
    output grid (``xs``, ``zs``, from its start) and the transfers kept so far, which grow as it goes."""

    model: EventModel
    loop: _Loop
    settings: EventSettings
    times: np.ndarray
    progress: object
    xs: list
    zs: list
    events: list = field(default_factory=list)

    def keep(self, run: GridRun, stop: int) -> None:
        """Keep ``run``'s samples before ``stop`` (its first is the piece's start, kept already)."""
        self.xs.extend(run.x[1:stop])
        self.zs.extend(run.z[1:stop] if run.z.size else [np.zeros(0)] * (stop - 1))

    def result(self, failed: str | None, steps: int, stop: tuple | None = None,
               reached: _Sample | None = None) -> EventRun:
        """The run made of the samples and transfers kept so far."""
        n = len(self.xs)
        return EventRun(self.times[:n], np.array(self.xs), np.array(self.zs).reshape(n, -1), failed,
                        {"steps": steps, "events": len(self.events)}, self.events, stop, reached)

    def integrate(self, start: _Sample, chunk: int | None) -> EventRun:
        """The run from ``start``, at the grid's first time, in pieces of ``chunk`` samples (None: one piece
        up to a first transfer)."""
        model, loop, times = self.model, self.loop, self.times
        steps = 0
        k0 = 0                       # index in times of the last kept sample
        failed = None
        stop = None
        while True:
            grid = np.r_[start.t, times[k0 + 1:] if chunk is None else times[k0 + 1:k0 + 1 + chunk]]
            try:
                run = run_grid(model.dae, start.x, start.z if start.z.size else None, grid,
                               model.options if chunk is None else loop.rough_options, cache=model.cache,
                               progress=self.progress)
            except Interrupted as exc:
                # keep the samples the piece had reached; a root finder's re-integration (below) adds
                # none: its grid is not the output grid
                part = exc.partial
                if isinstance(part, GridRun) and len(part.t) > 1:
                    self.keep(part, len(part.t))
                raise
            steps = add_steps(steps, run.stats.get("steps", -1))
            n = len(run.t)
            end = n
            hit = None
            if n > 1 and loop.search.may_touch(run.x):
                if model.stop_index is not None:
                    ks = model.stop_index(run.t[1:], run.x[1:])
                    if ks is not None:
                        end = ks + 2          # the stop sample is kept; the simulator stops there
                at = loop.search.first_hit(run.x, 1, end)
                hit = None if at is None else _hit_at(at, run)
            through = None
            if hit is None and run.failed is not None and end == n and n < len(grid):
                hit = _search_failed_interval(loop, run, grid)
                if isinstance(hit, _Through):    # no second contact: the interval was only hard
                    through, hit = hit, None
            if hit is None:
                self.keep(run, n)
                failed = run.failed
                k0 += n - 1
                if through is not None:     # integrated in parts: the run goes on from the interval's end
                    self.xs.append(through.x)
                    self.zs.append(through.z)
                    steps = add_steps(steps, through.steps)
                    failed, k0 = None, k0 + 1
                if failed is not None or end < n or k0 >= len(times) - 1:
                    break
                start = _Sample(times[k0], self.xs[-1], self.zs[-1])
                continue
            # the first crossing of all the candidates below the ground at the sample (not the deepest's)
            found, (wheel, cand) = None, hit.candidates[0]
            for wi, ci in hit.candidates:
                f = loop.locate(hit, wi, ci)
                if f is not None and (found is None or f.t < found.t):
                    found, wheel, cand = f, wi, ci
            k = hit.keep
            if found is not None:   # a crossing before the bracket (a candidate seen late): the samples after it go
                k = min(k, int(np.searchsorted(run.t, found.t)))
            self.keep(run, k)       # the samples before the crossing
            if found is None:
                ta, tb = hit.start.t, hit.tb
                stop = (Status.INTEGRATOR, f"wheel {wheel + 1} meets the ground at a second point {_pt(cand.point)} "
                                      f"between t = {ta:.6g} and {tb:.6g} s, but the time of the contact could not be "
                                      f"located (the integrator failed on the way, or the second contact forms below "
                                      f"the ground); the run stops at t = {ta:.6g} s")
                break
            steps = add_steps(steps, found.steps)
            new, stop = self.transfer(wheel, found)
            if stop is not None:
                break
            k0 += k - 1
            # restart from the transfer; samples from times[k0 + 1] on come from the new piece
            start = new
            # a piece that ran into a missed contact integrates on past it (often into a failure that
            # burns the step budget): from now on the pieces are short
            chunk = CHUNK
            if new.t >= times[k0 + 1] - 1e-14:
                # the crossing is (to round-off) at the sample itself: keep that sample with the new contact
                k0 += 1
                self.xs.append(new.x)
                self.zs.append(new.z)
                if k0 >= len(times) - 1:
                    break
        r = loop.reached
        reached = r if failed is not None and r is not None and r.t > times[len(self.xs) - 1] else None
        return self.result(failed, steps, stop, reached)

    def transfer(self, wheel: int, found: _Crossing) -> tuple[_Sample | None, tuple | None]:
        """Move ``wheel``'s contact to the crossing ``found``: ``(state with the new contact, None)``, the
        transfer added to ``events``, or ``(None, (status, message))`` where the run stops instead."""
        model, s = self.model, self.settings
        t_star, xe, cd = found.t, found.x, found.candidate
        if len(self.events) >= s.max_events:
            return None, (Status.EVENTS, f"wheel {wheel + 1}: more than {s.max_events} contact transfers by "
                                    f"t = {t_star:.6g} s")
        old_q = xe[model.slices[wheel]].copy()
        R, c, normal = model.poses(xe[None])
        old_point = np.array(model.contacts[wheel].pose(ca.DM(old_q))[2]).ravel()
        q_new = contact_for_pose(model.contacts[wheel], R[0, wheel], cd.uv, cd.point)
        x_new = xe.copy()
        x_new[model.slices[wheel]] = q_new
        try:
            z_new = np.asarray(model.velocities(x_new, t_star), float).ravel()
        except Exception as exc:  # the velocity system singular at the new contact: a stop, named
            return None, (Status.SINGULAR_VELOCITY, f"wheel {wheel + 1}: after moving its contact to {_pt(cd.point)} "
                                               f"at t = {t_star:.6g} s: {exc}")
        rate, _ = self.loop.opening(x_new, z_new, t_star, wheel, old_q[:2], cd.point)
        speed = float(np.linalg.norm(model.twists(x_new, z_new, t_star)[1][wheel]))
        if rate <= OPENING * max(speed, 1e-3):
            how = (f"the old point would go {-rate:.3g} m/s into the ground" if rate < 0 else
                   f"the old point does not lift off (it opens at {rate:.2g} m/s): the wheel would roll on both")
            return None, (Status.WEDGED, f"wheel {wheel + 1} is wedged at t = {t_star:.6g} s: it touches the ground at "
                                    f"{_pt(old_point)} and at {_pt(cd.point)}, and the motion closes both ({how}); "
                                    f"a rigid wheel with one contact point has no motion here")
        self.events.append(ContactEvent(t_star, wheel, old_point, cd.point.copy(), old_q[:2].copy(), cd.uv.copy(),
                                        c[0, wheel].copy()))
        return _Sample(t_star, x_new, z_new), None


def _pt(p) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in p) + ")"


def _sample(run: GridRun, j: int) -> _Sample:
    """Sample ``j`` of ``run``."""
    return _Sample(run.t[j], run.x[j], run.z[j] if run.z.size else np.zeros(0))


def _hit_at(at: SampleHit, run: GridRun) -> _Hit:
    """The hit at sample ``k = at.k`` of ``run``: the crossings are in ``(t[k - 1], t[k]]``, the samples before kept."""
    k = at.k
    return _Hit(k, at.candidates, _sample(run, k - 1), run.t[k], [_sample(run, j) for j in range(k - 2, -1, -1)])


def _search_failed_interval(loop: _Loop, run: GridRun, grid: np.ndarray, parts: int = 16, halvings: int = 12,
                            look: bool = True) -> _Hit | _Through | None:
    """The integrator failed after the last sample: step through the failing interval in ``parts`` and
    look for a second contact there (a missed one is what makes a contact singular).  Where a part cannot
    be integrated, the step is halved toward the failure, at most ``halvings`` times: on ground that
    nearly conforms to the wheel the second contact crosses zero only shortly before the contact becomes
    singular.

    Returns the :class:`_Hit` (every sample of the run kept, the crossing inside the interval), a
    :class:`_Through` if the parts reach the interval's end without a second contact, or None if they
    cannot.  With ``look`` False no second contact is looked for (only how far the integrator gets).
    The latest state reached is kept as ``loop.reached``, for the diagnosis of the failure."""
    ta, tb = run.t[-1], grid[len(run.t)]
    prev = _sample(run, len(run.t) - 1)
    earlier = [_sample(run, j) for j in range(len(run.t) - 2, -1, -1)]
    loop.reached = prev
    part = (tb - ta) / parts
    targets = list(np.linspace(ta, tb, parts + 1)[1:])
    step, steps = part, 0
    while targets:
        t_new = min(prev.t + step, targets[0])
        st = loop.state_at(prev, t_new, split=False)   # the halving here is the split
        if st is None:
            step = 0.5 * (t_new - prev.t)
            if step < part / 2 ** halvings:
                return None
            continue
        steps = add_steps(steps, st.steps)
        hit = loop.search.first_hit(np.array([prev.x, st.x]), 1, 2) if look else None
        if hit is not None:     # every sample of the run is kept; the crossing is inside the failing interval
            return _Hit(len(run.t), hit.candidates, prev, t_new, earlier)
        earlier.insert(0, prev)
        prev = loop.reached = _Sample(t_new, st.x, st.z)
        if t_new >= targets[0]:
            targets.pop(0)
        step = min(part, 2 * step)      # past a hard stretch the parts grow back
    return _Through(prev.x, prev.z, steps)


def with_events(traj, events: Sequence[ContactEvent], input_breakpoints: Sequence[float] = ()):
    """``traj`` with its transfers: ``contact_events`` (E, 8), and ``breakpoints`` the input kinks and the
    transfer times (the audit's finite differences must straddle neither)."""
    traj.contact_events = np.array([e.row() for e in events]).reshape(-1, 8)
    traj.breakpoints = tuple(sorted(tuple(input_breakpoints) + tuple(float(e.t) for e in events)))
    return traj
