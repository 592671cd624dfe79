"""Exceptions raised by wmr-casadi.

Every error the library raises on purpose derives from :class:`WmrError`, so
that the command line can print it as one line.  Input errors are also
``ValueError`` or ``TypeError``; failures of a run carry what was computed up
to the failure.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np


class WmrError(Exception):
    """Base class of the library's own errors."""


class InputError(WmrError, ValueError):
    """An argument or a scenario key has a value that is not allowed."""


class InputTypeError(WmrError, TypeError):
    """An argument or a scenario key has the wrong type."""


class SimulationError(WmrError, RuntimeError):
    """A run stopped early.

    Attributes
    ----------
    t : float
        Time (s) of the last sample that was computed correctly.
    cause : str
        Short name of the cause: ``'domain'``, ``'singular_contact'``,
        ``'singular_velocity'``, ``'integrator'``.
    result : object or None
        The trajectory up to ``t`` (a :class:`wmr_casadi.results.Trajectory`).
    """

    def __init__(self, message: str, *, t: float, cause: str, result: Any = None):
        super().__init__(message)
        self.t = t
        self.cause = cause
        self.result = result


class PlacementError(WmrError, ValueError):
    """No consistent initial placement exists for the requested pose."""


def describe(value: Any) -> str:
    """Short echo of a bad value for an error message: ``'abc' (str)``."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def finite_number(value: Any, label: str) -> float:
    """``value`` as a float, or an error naming ``label`` if it is not a finite real number (bools refused).

    Raises
    ------
    InputTypeError
        ``value`` is not a number.
    InputError
        ``value`` is NaN or infinite.
    """
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"{label} must be a number, got {describe(value)}")
    if not math.isfinite(value):
        raise InputError(f"{label} must be finite, got {value!r}")
    return float(value)

