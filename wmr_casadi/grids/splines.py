"""Tensor B-splines through a grid, in numpy: the basis, not-a-knot knots, the interpolating fit, regular axes."""
from __future__ import annotations

import math
import numpy as np
from ..errors import InputError


def check_axis_values(arr: np.ndarray, key: str, source: str) -> None:
    """Raise unless the grid axis ``arr`` (shape (n,), float) is finite and strictly increasing."""
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{source}: `{key}` must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    steps = np.diff(arr)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise InputError(f"{source}: `{key}` must be strictly increasing, but {key}[{k}] = {arr[k]!r} "
                         f"and {key}[{k + 1}] = {arr[k + 1]!r}")


def bspline_basis(knots: np.ndarray, degree: int, x: np.ndarray) -> np.ndarray:
    """B-spline basis matrix ``B[i, j] = N_j(x_i)`` by the Cox-de Boor recursion.

    Parameters
    ----------
    knots : ndarray, shape (m,)
        Non-decreasing knots with ``degree + 1`` repeated end knots.
    degree : int
    x : ndarray, shape (n,)
        Points inside ``[knots[0], knots[-1]]``.

    Returns
    -------
    ndarray, shape (n, m - degree - 1)
    """
    t = np.asarray(knots, float)
    x = np.asarray(x, float)
    B = ((t[:-1] <= x[:, None]) & (x[:, None] < t[1:])).astype(float)
    last = np.nonzero(t[:-1] < t[1:])[0].max()
    at_end = x >= t[-1]
    B[at_end, :] = 0.0
    B[at_end, last] = 1.0
    for d in range(1, degree + 1):
        left = t[d:-1] - t[:-d - 1]
        right = t[d + 1:] - t[1:-d]
        with np.errstate(divide="ignore", invalid="ignore"):
            wl = np.where(left > 0, (x[:, None] - t[:-d - 1]) / left, 0.0)
            wr = np.where(right > 0, (t[d + 1:] - x[:, None]) / right, 0.0)
        B = wl * B[:, :-1] + wr * B[:, 1:]
    return B


def diff_coeffs(C: np.ndarray, t: np.ndarray, k: int, axis: int):
    """Coefficients, knots and degree of the derivative of a B-spline along ``axis``."""
    C = np.moveaxis(C, axis, 0)
    span = (t[k + 1:-1] - t[1:-k - 1]).reshape(-1, *[1] * (C.ndim - 1))
    D = k * (C[1:] - C[:-1]) / span
    return np.moveaxis(D, 0, axis), t[1:-1], k - 1


def not_a_knot(x: np.ndarray, k: int) -> np.ndarray:
    h = (k + 1) // 2
    return np.r_[[x[0]] * (k + 1), x[h:len(x) - h], [x[-1]] * (k + 1)]


def regular_axis(a0: float, a1: float, d: float) -> np.ndarray:
    n = int(math.floor((a1 - a0) / d * (1 + 1e-12) + 1e-9)) + 1
    return a0 + d * np.arange(n)
