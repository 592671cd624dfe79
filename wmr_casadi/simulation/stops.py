"""Output grids and the checks that stop a run early (a wheel off the terrain, a singular contact), shared by every simulator."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import numpy as np
from ..errors import InputError, SimulationError, echo
from ..interrupts import Interrupted
from ..status import Status
from ..results.trajectory import Trajectory
from ..geometry.terrain import Terrain


def output_grid(t_end: float, dt_out: float, t0: float = 0.0) -> np.ndarray:
    """Output times ``t0, t0 + dt_out, ...`` ending exactly at ``t0 + t_end``.

    Raises
    ------
    InputError
        If ``t_end`` or ``dt_out`` is not positive and finite, or ``dt_out > t_end``.
    """
    for key, val in (("t_end", t_end), ("dt_out", dt_out)):
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not np.isfinite(val) or val <= 0:
            raise InputError(f"`{key}` must be a positive number, got {echo(val)}")
    if dt_out > t_end:
        raise InputError(f"`dt_out` = {echo(dt_out)} must not exceed `t_end` = {echo(t_end)}")
    n = t_end / dt_out
    if n > 1e6:
        raise InputError(f"`t_end / dt_out` = {n:.3g} samples is too many (at most 1e6)")
    steps = int(round(n))
    if abs(steps - n) < 1e-9 * max(1.0, n):
        return t0 + np.linspace(0.0, t_end, steps + 1)
    grid = np.arange(0.0, t_end, dt_out)
    return t0 + np.append(grid, t_end)


@dataclass
class StopChecks:
    """Limits that stop a run early (shared by wheel and vehicle)."""

    kmin_floor: float = 1e-3
    """Smallest eigenvalue of K1 + K* (1/m) below which a contact counts as singular."""
    kmin_drop: float = 0.02
    """On an integrator failure, a fall of kmin below this fraction of its start value names the cause."""


def first_stop(t, contact_xy, kmin, terrain: Terrain, checks: StopChecks, wheel_labels, contacts=None,
               coords=None):
    """First sample at which a wheel is off the terrain or its contact is singular.

    With ``contacts`` (one ContactModel a wheel) and ``coords`` (N, W, 5) a singular contact's message
    also gives the terrain's and the wheel's curvatures there (:func:`curvature_note`).

    Returns ``(index, cause, message)`` or ``None``.
    """
    N, W = kmin.shape
    inside = terrain.contains(contact_xy[..., 0], contact_xy[..., 1])
    bad_dom = ~inside
    bad_k = kmin <= checks.kmin_floor
    bad = bad_dom | bad_k
    if not bad.any():
        return None
    k = int(np.argmax(bad.any(axis=1)))
    i = int(np.argmax(bad[k]))
    if bad_dom[k, i]:
        x, y = contact_xy[k, i]
        return k, Status.DOMAIN, (f"{wheel_labels[i]} left the terrain at t = {t[k]:.4g} s: contact "
                             f"(x, y) = {terrain.describe_point(x, y, '.4g')} is outside {terrain.describe_domain()}")
    note = "" if contacts is None else "; " + curvature_note(contacts[i], coords[k, i], checks.kmin_floor)
    return k, Status.SINGULAR_CONTACT, (f"{wheel_labels[i]}: K1 + K* is singular at t = {t[k]:.4g} s (smallest "
                                   f"eigenvalue {kmin[k, i]:.3g} 1/m): the terrain's concave curvature matches "
                                   f"the wheel's, and Montana's equations do not hold there{note}")


def stop_run(traj: Trajectory, k: int, cause: str, message: str) -> Trajectory:
    """The first ``k`` samples of ``traj``, marked stopped: ``success`` False, ``status`` ``cause``, ``message``.

    Raises
    ------
    SimulationError
        If ``k`` is 0: the start itself fails, there is no trajectory to return.
    """
    if k < 1:
        raise SimulationError(message, t=float(traj.t[0]), cause=cause)
    part = truncate(traj, k)
    part.success, part.status, part.message = False, cause, message
    return part


def truncate(traj: Trajectory, k: int) -> Trajectory:
    """The trajectory's first ``k`` samples (all arrays cut along time)."""
    kw = {}
    for f in dataclasses.fields(traj):
        val = getattr(traj, f.name)
        if f.name == "contact_events" and val is not None and len(traj.t):
            kw[f.name] = val[val[:, 0] <= traj.t[k - 1]] if k >= 1 else val[:0]  # the transfers before the cut
        elif isinstance(val, np.ndarray) and val.ndim >= 1 and len(val) == len(traj.t) and f.name != "joint_names":
            kw[f.name] = val[:k]
    return dataclasses.replace(traj, **kw, _audit=None)


def interrupted_run(exc: Interrupted, trajectory) -> Interrupted:
    """``exc`` with its partial run (a GridRun) made a Trajectory by ``trajectory(run)``, marked stopped.

    ``status`` is ``'interrupted'`` and ``message`` names the time; a run
    interrupted before its first sample has no partial trajectory (None).
    """
    run = exc.partial
    traj = None
    if run is not None and not isinstance(run, tuple) and len(run.t):
        traj = trajectory(run)
        traj.success, traj.status = False, Status.INTERRUPTED
        traj.message = f"interrupted at t = {traj.t[-1]:.4g} s"
    exc.partial = traj
    return exc


def falling_to_singular(kmin: np.ndarray, checks: StopChecks) -> np.ndarray:
    """Per wheel, whether its contact was becoming singular at the last samples of ``kmin`` (N, W).

    True where ``kmin`` fell below ``checks.kmin_drop`` of its start value, or where its fall over
    the last two intervals, continued for two more, reaches the floor (IDAS gives up on the way to a
    singular contact before the samples show it).
    """
    k = np.asarray(kmin, float)
    low = k[-1] < checks.kmin_drop * k[0]
    if len(k) >= 3:
        fall = k[-1] - k[-3]
        low |= (fall < 0) & (k[-1] + fall <= checks.kmin_floor)
    return low


def curvature_note(contact, q, floor: float = StopChecks.kmin_floor) -> str:
    """Where and how a contact is singular: the ground more curved than the wheel, with both curvatures.

    ``contact`` is the wheel's :class:`~wmr_casadi.geometry.contact.ContactModel`, ``q`` (5,) its
    contact coordinates.  The direction is the eigenvector of ``K1 + K*`` for its smallest
    eigenvalue; there the terrain's concave curvature approaches the wheel's own.  Where it is still
    more than ``floor`` (1/m) below the wheel's, the note says the ground is approaching the wheel's
    curvature rather than more curved.
    """
    q = np.asarray(q, float)
    _, _, _, K1, _ = contact.wheel.geometry(q[0:2])
    _, _, _, K2, _ = contact.ground.geometry(q[2:4])
    c, s = np.cos(q[4]), np.sin(q[4])
    Rpsi = np.array([[c, -s], [-s, -c]])
    K1, Ks = np.array(K1), Rpsi @ np.array(K2) @ Rpsi
    w, V = np.linalg.eigh(K1 + Ks)
    d = V[:, 0]
    ground, wheel = -d @ Ks @ d, d @ K1 @ d
    # taken before the singular point itself (an integrator failure on the way), the ground is less curved
    # than the wheel there: say so, not more
    how = "more curved than the wheel" if ground >= wheel - floor else "approaching the wheel's curvature"
    ground_xy = getattr(contact.ground, "describe_point", None)  # the file's coordinates, as every message gives
    at = ground_xy(q[2], q[3], ".4g") if ground_xy is not None else f"({q[2]:.4g}, {q[3]:.4g})"
    return (f"the ground at (x, y) = {at} is {how}: concave curvature "
            f"{ground:.3g} 1/m against the wheel's {wheel:.3g} 1/m in that direction (K1 + K* smallest "
            f"eigenvalue {w[0]:.3g} 1/m)")


def becoming_singular(kmin: np.ndarray, coords: np.ndarray, contacts, labels, checks: StopChecks, t_last: float):
    """``(cause, why)`` for an integrator failure on the way to a singular contact, or None.

    Parameters
    ----------
    kmin : ndarray, shape (N, W)
        Smallest eigenvalue of each wheel's ``K1 + K*`` at the samples, and last at the latest state the
        integrator reached (at ``t_last``, s) if that is known.
    coords : ndarray, shape (W, 5)
        The contact coordinates at that last state.
    contacts : list of ContactModel
    labels : list of str
    checks : StopChecks
    t_last : float

    Returns
    -------
    tuple of str or None
        ``('singular_contact', why)`` naming the wheel, the curvatures there and ``kmin`` at ``t_last``
        against its start value (:func:`falling_to_singular`).
    """
    falling = falling_to_singular(kmin, checks)
    if not np.any(falling):
        return None
    i = int(np.argmin(np.where(falling, kmin[-1] / kmin[0], np.inf)))
    note = curvature_note(contacts[i], coords[i], checks.kmin_floor)
    return Status.SINGULAR_CONTACT, (f"{labels[i]}'s contact is becoming singular (K1 + K* smallest eigenvalue "
                                f"{kmin[-1, i]:.3g} 1/m at t = {t_last:.6g} s, the latest time reached, "
                                f"{kmin[0, i]:.3g} 1/m at the start): {note}")


def leaving(terrain: Terrain, ground: np.ndarray, rates: np.ndarray, dt: float, labels) -> tuple | None:
    """``('domain', why)`` if a contact ``ground`` (W, 2) moving at ``rates`` (W, 2) leaves the terrain within
    two output intervals ``dt`` (s), else None."""
    nxt = np.asarray(ground) + 2 * dt * np.asarray(rates)
    for i, (x, y) in enumerate(nxt):
        if not terrain.contains(x, y):
            return Status.DOMAIN, (f"{labels[i]} is about to leave the terrain {terrain.describe_domain()}: its "
                              f"contact at (x, y) = {terrain.describe_point(ground[i][0], ground[i][1], '.4g')} heads out of it")
    return None


def unidentified(t_reached: float, t_sample: float) -> str:
    """The last resort of a failure's diagnosis: no cause found, and how far past the last sample
    ``t_sample`` the integrator got (``t_reached``, s)."""
    past = f"; the integrator reached t = {t_reached:.6g} s" if t_reached > t_sample else ""
    return f"cause not identified: no contact becoming singular or leaving the terrain{past}"
