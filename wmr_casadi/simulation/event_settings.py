"""How a simulator looks for second contacts: :class:`EventSettings`, and the simulators' ``events``
attribute, which takes them or a bool (``sim.events = False`` turns the search off, as
``EventSettings(enabled=False)`` does).  The search itself is :mod:`wmr_casadi.simulation.events`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputTypeError, describe
from ..fields import Settings, setting

__all__ = ["EventSettings", "event_settings", "EventsAttribute"]


@dataclass
class EventSettings(Settings):
    """How second contacts are searched for and located."""

    LABEL = "contact events"

    enabled: bool = setting(True)
    """Search for second contacts and transfer the contact there (off: one contact point for ever)."""
    grid_u: int = setting(13, minimum=3)
    """Coarse grid points over the tube angle ``u`` in [0, pi]."""
    grid_v: int = setting(49, minimum=5)
    """Coarse grid points over the wheel angle ``v`` on the lower half of the wheel."""
    refine_below: float = setting(0.03, above=0)
    """Coarse basins whose clearance on the grid is below this (m) are refined by Newton; it bounds how much
    the grid can overestimate a minimum between its points (about ``curvature * spacing^2 / 2``)."""
    clearance_tol: float = setting(1e-10, above=0)
    """The root finding aims at ``|clearance| <= clearance_tol`` (m) at the new point; a transfer it cannot
    locate to ten times this stops the run (status ``'integrator'``, saying so)."""
    max_events: int = setting(1000, minimum=0)
    """Most transfers in one run (a run that needs more stops with status ``'events'``)."""


def event_settings(value) -> EventSettings:
    """``value`` as :class:`EventSettings`: itself, or for a bool ``EventSettings(enabled=value)``.

    Raises
    ------
    InputTypeError
        Anything else (``sim.events = "off"``).
    """
    if isinstance(value, EventSettings):
        return value
    if isinstance(value, (bool, np.bool_)):
        return EventSettings(enabled=bool(value))
    raise InputTypeError(f"`events` must be an EventSettings (EventSettings(enabled=False) turns the search for "
                         f"second contacts off), or true or false, got {describe(value)}")


class EventsAttribute:
    """A simulator's ``events`` attribute: set to an :class:`EventSettings` or a bool (:func:`event_settings`)."""

    def __set_name__(self, owner, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, obj, objtype=None):
        return self if obj is None else getattr(obj, self.slot)

    def __set__(self, obj, value) -> None:
        setattr(obj, self.slot, event_settings(value))
