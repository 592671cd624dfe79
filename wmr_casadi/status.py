"""How a run ended: the one table of stop statuses that every simulator, file and command reads.

A :class:`Status` is a ``str`` (``Status.WEDGED == "wedged"``), so a trajectory file stores the
plain word and a caller may compare with either.  Every status a simulator can return is a member;
:func:`status_of` refuses any other word, so a file or a caller cannot bring in one that no code
knows how to read.

This is a base module: it imports only :mod:`wmr_casadi.errors`.
"""
from __future__ import annotations

import enum

from .errors import InputError, echo

__all__ = ["Status", "status_of"]


class Status(enum.StrEnum):
    """The end of a run: completed, or the cause of its stop.

    Each member's :attr:`meaning` is the one line that summaries and the command print.
    """

    COMPLETED = "completed"
    DOMAIN = "domain"
    SINGULAR_CONTACT = "singular_contact"
    SINGULAR_VELOCITY = "singular_velocity"
    WEDGED = "wedged"
    EVENTS = "events"
    INTEGRATOR = "integrator"
    INTERRUPTED = "interrupted"

    @property
    def meaning(self) -> str:
        """One line saying what the status means."""
        return _MEANINGS[self]

    @property
    def stopped(self) -> bool:
        """Whether the run ended before its end time."""
        return self is not Status.COMPLETED


_MEANINGS = {
    Status.COMPLETED: "the run reached its end time",
    Status.DOMAIN: "a wheel's contact left the terrain's domain",
    Status.SINGULAR_CONTACT: "a contact became singular: K1 + K* lost rank (the ground as curved as the wheel)",
    Status.SINGULAR_VELOCITY: "the velocity equations became singular: the inputs fix no unique motion",
    Status.WEDGED: "a wheel touches the ground at two points and the motion closes both",
    Status.EVENTS: "more contact transfers than the run allows (EventSettings.max_events)",
    Status.INTEGRATOR: "the integrator failed for a cause not identified as one of the above",
    Status.INTERRUPTED: "the run was stopped by Ctrl-C or SIGTERM",
}


def status_of(value: object, what: str = "status") -> Status:
    """The :class:`Status` named by ``value``.

    Parameters
    ----------
    value : str or Status
        A status word (``'wedged'``) or member.
    what : str
        How the value is named in the error (a file's key, an argument).

    Returns
    -------
    Status

    Raises
    ------
    InputError
        (a ``ValueError``) if ``value`` is not one of the table's words; the message lists them.
    """
    try:
        return Status(value)
    except ValueError:
        raise InputError(f"{what} {echo(value)} is not a run status; allowed: "
                         f"{', '.join(s.value for s in Status)}") from None
