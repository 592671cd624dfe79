"""The DEM readers' shared checks: reading options, the axes a caller gives a file of heights, grid arrays.

Every format module (:mod:`~wmr_casadi.grids.npz`, :mod:`~wmr_casadi.grids.ascii`,
:mod:`~wmr_casadi.grids.geotiff`) and :mod:`wmr_casadi.grids.files` use these, so that one
option or one kind of grid is refused in the same words whatever the format.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, InputTypeError, describe, echo
from .splines import check_axis_values

__all__ = ["positive", "number_pair", "crop_arg", "axes_arg", "axes_for", "as_grid", "increasing"]


def positive(value, name: str) -> float:
    """``value`` as a float, or an error naming ``name`` unless it is a finite number > 0.

    Raises
    ------
    InputTypeError
        Not a number (bools refused).
    InputError
        Not finite, or not > 0.
    """
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"`{name}` must be a number, got {describe(value)}")
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"`{name}` must be a finite number > 0, got {echo(value)}")
    return float(value)


def number_pair(value, name: str, positive_only: bool = True) -> np.ndarray:
    """A number (used for both axes) or a pair ``(for x, for y)``, as an array (2,).

    Parameters
    ----------
    value : float or array_like, shape (2,)
        The option's value.
    name : str
        The option, for messages.
    positive_only : bool
        Refuse values <= 0.
    """
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.shape != (2,) or arr.dtype.kind not in "iuf":
            raise InputError(f"`{name}` must be a number or a pair of numbers (x, y), got {describe(value)}")
        arr = arr.astype(float)
        if not np.all(np.isfinite(arr)) or (positive_only and np.any(arr <= 0)):
            raise InputError(f"`{name}` must be finite{' and > 0' if positive_only else ''}, got {list(arr)}")
        return arr
    v = positive(value, name) if positive_only else float(value)
    return np.array([v, v])


def _range(value, name: str) -> tuple[float, float]:
    arr = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None or arr.shape != (2,) or arr.dtype.kind not in "iuf" or not np.all(np.isfinite(arr)) \
            or not arr[0] < arr[1]:
        raise InputError(f"`{name}` must be a range (min, max) of finite numbers with min < max, "
                         f"got {describe(value)}")
    return float(arr[0]), float(arr[1])


def _user_axis(value, name: str) -> np.ndarray:
    arr = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None or arr.ndim != 1 or arr.dtype.kind not in "iuf":
        raise InputError(f"`{name}` must be a 1-D array of numbers, got {describe(value)}")
    return arr.astype(float)


def crop_arg(crop):
    """``crop`` checked: None, or ``(x range or None, y range or None)`` of floats."""
    if crop is None:
        return None
    if not isinstance(crop, (list, tuple)) or len(crop) != 2:
        raise InputError(f"`crop` must be ((xmin, xmax), (ymin, ymax)), got {describe(crop)}")
    return tuple(None if r is None else _range(r, f"crop[{k}]") for k, r in enumerate(crop))


def axes_arg(x, y, origin, spacing):
    """The axes a caller gives: ``None`` or ``('xy', x, y)`` or ``('origin', (x0, y0), (dx, dy))``."""
    if (x is None) != (y is None):
        raise InputError("give both `x` and `y` (grid axes), or neither")
    if (origin is None) != (spacing is None):
        raise InputError("give both `origin` and `spacing` (grid axes), or neither")
    if x is not None and origin is not None:
        raise InputError("give the grid axes either as `x` and `y` or as `origin` and `spacing`, not both")
    if x is not None:
        return ("xy", _user_axis(x, "x"), _user_axis(y, "y"))
    if origin is not None:
        if not isinstance(origin, (list, tuple, np.ndarray)):
            raise InputError(f"`origin` must be a pair of numbers (x0, y0), got {describe(origin)}")
        return ("origin", number_pair(origin, "origin", positive_only=False), number_pair(spacing, "spacing"))
    return None


def axes_for(axes, shape: tuple, src: str):
    """The arrays ``x`` (nx,), ``y`` (ny,) of :func:`axes_arg`'s ``axes`` for heights of ``shape`` (nx, ny)."""
    if axes[0] == "xy":
        _, x, y = axes
        if (len(x), len(y)) != shape:
            raise InputError(f"{src}: the heights have shape {shape} but len(x), len(y) = {len(x)}, {len(y)}; "
                             f"z[i, j] is the height at (x[i], y[j])")
        return x, y
    _, (x0, y0), (dx, dy) = axes
    return x0 + dx * np.arange(shape[0]), y0 + dy * np.arange(shape[1])


def as_grid(x, y, z, src: str):
    """``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) as float arrays, with both axes finite and strictly increasing.

    Raises
    ------
    InputTypeError
        An array that does not hold numbers.
    InputError
        Wrong dimensions or shapes, an empty grid, a bad axis.
    """
    x, y, z = np.asarray(x), np.asarray(y), np.asarray(z)
    for name, a in (("x", x), ("y", y), ("z", z)):
        if a.dtype.kind not in "iuf":
            raise InputTypeError(f"{src}: `{name}` must hold numbers, got dtype {a.dtype}")
    x, y, z = x.astype(float), y.astype(float), z.astype(float)
    if x.ndim != 1 or y.ndim != 1:
        raise InputError(f"{src}: `x` and `y` must be one-dimensional, got shapes {x.shape}, {y.shape}")
    if z.shape != (len(x), len(y)):
        raise InputError(f"{src}: `z` must have shape (len(x), len(y)) = ({len(x)}, {len(y)}), got {z.shape}")
    if z.size == 0:
        raise InputError(f"{src}: the grid is empty")
    check_axis_values(x, "x", src)
    check_axis_values(y, "y", src)
    return x, y, z


def increasing(x, y, z):
    """Flip axes that run downwards (map rows north to south) so that both increase."""
    if len(x) > 1 and x[1] < x[0]:
        x, z = x[::-1], z[::-1, :]
    if len(y) > 1 and y[1] < y[0]:
        y, z = y[::-1], z[:, ::-1]
    return x, y, z
