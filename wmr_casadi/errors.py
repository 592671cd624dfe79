"""Exceptions raised by wmr-casadi.

Every error the library raises on purpose derives from :class:`WmrError`, so
that the command line can print it as one line.  Input errors are also
``ValueError`` or ``TypeError``.  A run that stops early does not raise: the
simulators return its trajectory up to the stop with ``success`` False (see
:class:`wmr_casadi.results.Trajectory`); only a run that cannot start raises
:class:`SimulationError`.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np


class WmrError(Exception):
    """Base class of the library's own errors."""


class InputError(WmrError, ValueError):
    """An argument or a scenario key has a value that is not allowed."""


class InputTypeError(WmrError, TypeError):
    """An argument or a scenario key has the wrong type."""


class UnreadableFileError(InputError):
    """A file its reader (numpy, tifffile, GDAL) cannot read: damaged, truncated, or not of its format.

    Raised where the reader fails, so that a caller tells it from other bad input by its type.

    Parameters
    ----------
    message : str
        The whole message, naming the file.
    path : str or Path, optional
        The file.
    reason : str, optional
        What went wrong, without the label naming the file (for a caller that words the message anew).

    Attributes
    ----------
    path : str or None
        The file.
    reason : str or None
        What went wrong, without the label naming the file.
    """

    def __init__(self, message: str, *, path: Any = None, reason: str | None = None):
        super().__init__(message)
        self.path = None if path is None else str(path)
        self.reason = reason


class FileOpenError(UnreadableFileError):
    """The reader cannot open the file at all: a format it does not know, or a damaged header."""


class SimulationError(WmrError, RuntimeError):
    """A run failed at its start, so there is no trajectory to return.

    Raised when the velocity system is singular at the initial state (the
    inputs do not determine the motion) or the first sample already fails a
    stop check (a singular contact).  A run that stops later is not an error:
    ``simulate`` returns the trajectory up to the stop with ``success`` False,
    ``status`` the cause and ``message`` this same kind of text.

    Attributes
    ----------
    t : float
        Time (s) of the start, where the run failed.
    cause : str
        Short name of the cause: a :class:`~wmr_casadi.status.Status` (``'singular_velocity'``,
        ``'singular_contact'``, the values of :attr:`Trajectory.status`), or ``'placement'`` where
        the state after a contact transfer at the start cannot be placed.
    """

    def __init__(self, message: str, *, t: float, cause: str):
        super().__init__(message)
        self.t = t
        self.cause = cause


class PlacementError(WmrError, ValueError):
    """No consistent initial placement exists for the requested pose."""


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python numbers and lists (recursively), for messages."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v) for v in value)
    return value


def echo(value: Any) -> str:
    """A value as an error message shows it: ``-2.4``, ``[1.0, 2.0]``, ``'abc'``; never ``np.float64(-2.4)``."""
    return repr(plain(value))


def describe(value: Any) -> str:
    """Short echo of a bad value for an error message: ``'abc' (str)``, ``-2.4 (float)``; an object of
    another kind by its class alone (``a Trajectory``), whose repr would be long and say little."""
    plain_kinds = (type(None), bool, int, float, complex, str, bytes, list, tuple, dict, set, np.generic, np.ndarray)
    if not isinstance(value, plain_kinds):
        return f"a {type(value).__name__}"
    text = echo(value)
    if len(text) > 60:
        text = text[:57] + "..."
    kind = type(value).__name__ if not isinstance(value, (np.generic, np.ndarray)) else type(plain(value)).__name__
    return f"{text} ({kind})"


def is_number(value: Any) -> bool:
    """True for a real number: a Python or numpy integer or float, never a bool (``True`` is no coordinate)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def finite_number(value: Any, label: str) -> float:
    """``value`` as a float, or an error naming ``label`` if it is not a finite real number (bools refused).

    Raises
    ------
    InputTypeError
        ``value`` is not a number.
    InputError
        ``value`` is NaN or infinite.
    """
    if not is_number(value):
        raise InputTypeError(f"{label} must be a number, got {describe(value)}")
    if not math.isfinite(value):
        raise InputError(f"{label} must be finite, got {echo(value)}")
    return float(value)


_REMOTE = re.compile(r"^(?:[A-Za-z][A-Za-z0-9+.-]*://|/vsi[a-z0-9_]+/)")


def file_path(value: Any, label: str) -> Path:
    """``value`` as the local file's path it names; refused: not a path at all (None), or a remote file.

    Parameters
    ----------
    value : str or os.PathLike
        A file name.
    label : str
        What the file is, for messages (``"DEM file"``).

    Returns
    -------
    Path

    Raises
    ------
    InputTypeError
        ``value`` is not a str or a path (None, a number).
    InputError
        ``value`` is a URL (``https://``, ``s3://``) or a GDAL virtual file system path (``/vsicurl/``):
        only local files are read.
    """
    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise InputTypeError(f"{label} must be a file name (a str or a Path), got {describe(value)}")
    text = os.fspath(value)
    if isinstance(value, str) and _REMOTE.match(text):
        raise InputError(f"{label} {text!r} is a URL or a GDAL virtual file (/vsi...): only local files are "
                         f"read; download it first (curl -O, or gdal_translate for a raster)")
    return Path(text)


def not_a_file(path: Any, label: str) -> InputError:
    """The error for a ``path`` that is not a readable file: ``{label} is a folder, not a file`` or
    ``{label} does not exist`` (``label`` names it, e.g. ``scenario file 'a.toml'``)."""
    if os.path.isdir(path):
        return InputError(f"{label} is a folder, not a file")
    return InputError(f"{label} does not exist")
