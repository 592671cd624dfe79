"""The planner's arguments checked before anything is built or changed: a constructor's parts, a start
placement, a re-plan's state, time and plan.

Each check raises one line naming the argument, echoing the value and saying what is allowed, so
that a wrong type never surfaces as an ``AttributeError`` from deep inside, nor a state off the
vehicle's closure as IPOPT's iteration limit.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InputError, InputTypeError, describe, echo, is_number
from ..models.vehicle import Placement, Vehicle
from ..simulation.integrators import IntegratorOptions
from .plan import Plan
from .settings import Goal, Limits, PlannerSettings

__all__ = ["check_construction", "check_placement", "check_replan", "check_previous", "check_closure",
           "CLOSURE_TOLERANCE"]

#: Largest closure residual of a re-plan's state, as a share of the smallest wheel's outer radius: a
#: state simulated on the true ground and planned from on another map of it is off by the maps'
#: difference at the contacts (0.9 mm on the case-3 DEM against its 0.4 m resampling, 36 mm with a wheel
#: beside a 2 cm mound added to the map); a state farther off is not this vehicle's on this ground (another
#: vehicle's, its numbers out of order), and IPOPT, starting from it, ran to its iteration limit.
CLOSURE_TOLERANCE = 1.0 / 3.0


def _kind(value: Any, cls: type, name: str, hint: str = "") -> None:
    if not isinstance(value, cls):
        raise InputTypeError(f"`{name}` must be a {cls.__name__}{hint}, got {describe(value)}")


def check_construction(vehicle: Any, goal: Any, limits: Any, settings: Any, sim_options: Any, dt_out: Any) -> None:
    """Refuse constructor arguments of the wrong type (before any of them is used).

    Parameters
    ----------
    vehicle, goal, limits, settings, sim_options, dt_out
        As given to :class:`~wmr_casadi.planning.planner.Planner` (``settings`` and ``sim_options`` may be None).

    Raises
    ------
    InputTypeError
        Naming the argument, the value given and the type it must have.
    InputError
        ``dt_out`` not a positive number.
    """
    _kind(vehicle, Vehicle, "vehicle", " (Vehicle(terrain) or Vehicle(terrain, description))")
    _kind(goal, Goal, "goal", " (Goal(x, y, tolerance))")
    _kind(limits, Limits, "limits", " (Limits(tilt=...); Limits() for the defaults)")
    if settings is not None:
        hint = (f" (PlannerSettings(**{echo(settings)}) from a dict)" if isinstance(settings, dict)
                else " (PlannerSettings(intervals=...))")
        _kind(settings, PlannerSettings, "settings", hint)
    if sim_options is not None:
        _kind(sim_options, IntegratorOptions, "sim_options", " (IntegratorOptions(rtol=...))")
    if not is_number(dt_out) or not math.isfinite(dt_out) or dt_out <= 0:
        raise InputError(f"`dt_out` must be a positive number (s), got {describe(dt_out)}")


def check_placement(vehicle: Vehicle, placement: Any, name: str = "placement") -> None:
    """Refuse a start that is not a :class:`Placement` of ``vehicle``'s state size (a 6-DOF vehicle's
    placement given to a 3-DOF planner).

    Raises
    ------
    InputTypeError
        Not a Placement.
    InputError
        Its state has another size than the vehicle's.
    """
    _kind(placement, Placement, name, " (from Vehicle.place)")
    n = np.size(placement.x0)
    if n != vehicle.nx:
        raise InputError(f"`{name}` holds a state of {n} numbers, but vehicle '{vehicle.description.name}' has "
                         f"{vehicle.nx} ({', '.join(vehicle.layout.state_names)}); place this planner's vehicle "
                         f"(planner.vehicle.place(...))")


def check_replan(previous: Any, t: Any, intervals: int, degree: int) -> float:
    """A re-plan's ``previous`` (:func:`check_previous`) and ``t`` (s since its start), as a float: finite, >= 0.

    Parameters
    ----------
    previous : Plan
    t : float
    intervals, degree : int
        The planner's N and d.

    Returns
    -------
    float

    Raises
    ------
    InputTypeError, InputError
    """
    check_previous(previous, intervals, degree)
    if not is_number(t):
        raise InputTypeError(f"replan: `t` must be a number (s since the start of `previous`), got {describe(t)}")
    if not math.isfinite(t) or t < 0:
        raise InputError(f"replan: `t` must be a finite number >= 0 (s since the start of `previous`, whose final "
                         f"time is {previous.final_time:.4g} s), got {echo(t)}")
    return float(t)


def check_previous(previous: Any, intervals: int, degree: int) -> None:
    """Refuse a ``previous`` that is not a :class:`Plan` (a Trajectory, None).

    Raises
    ------
    InputTypeError
    """
    hint = (" (the plan being executed, from planner.solve or planner.replan; a Trajectory is its re-simulation, "
            "`plan.simulation`)")
    _kind(previous, Plan, "previous", hint)
    x = previous.warm_start.get("x") if isinstance(previous.warm_start, dict) else None
    if x is None:
        raise InputError(f"replan: `previous` must be a plan of this planner (N = {intervals}, degree {degree}), "
                         f"holding its solution (`warm_start`)")


def check_closure(placement: Placement, vehicle: Vehicle) -> None:
    """Refuse a re-plan's state whose closure residual exceeds :data:`CLOSURE_TOLERANCE`.

    Raises
    ------
    InputError
        Naming the residual and what it means.
    """
    most = CLOSURE_TOLERANCE * min(w.outer_radius for w in vehicle.description.wheels)
    if placement.residual > most:
        raise InputError(f"replan: `state` is not a configuration of vehicle '{vehicle.description.name}' on the "
                         f"planner's terrain: its closure residual (the platform's equations through the wheels' "
                         f"contacts) is {placement.residual:.3g}, more than {most:.3g} m (a third of the smallest "
                         f"wheel's radius); give the state of a run of this vehicle "
                         f"(np.r_[traj.contact_coords[k].ravel(), traj.joints[k]])")
