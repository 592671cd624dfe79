"""Tensor B-splines through a grid, in numpy: the basis, not-a-knot knots, the interpolating fit, regular axes.

The fit is the one of :class:`wmr_casadi.geometry.dem.DEMTerrain` and of
:func:`wmr_casadi.grids.files.resample_grid`, written once here.  Its memory follows from the
grid's size alone, so it is estimated (:func:`fit_memory`, :func:`span_table_memory`) and checked
against :func:`wmr_casadi.resources.memory_limit` before anything is allocated.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, echo
from ..progress import Progress
from ..resources import check_memory


def ways_out(degree: int) -> str:
    """What to say when a fit of ``degree`` is too large: the ways to a smaller one."""
    coarser = "crop the grid (`crop_x`, `crop_y` in [terrain]) or resample it coarser (`resample`)"
    return coarser + (", or use degree 3 instead of 5" if degree > 3 else "")


def check_axis_values(arr: np.ndarray, key: str, source: str) -> None:
    """Raise unless the grid axis ``arr`` (shape (n,), float) is finite and strictly increasing."""
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{source}: `{key}` must be finite, got {echo(arr[~np.isfinite(arr)][0])}")
    steps = np.diff(arr)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise InputError(f"{source}: `{key}` must be strictly increasing, but {key}[{k}] = {echo(arr[k])} "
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


def fit_memory(nx: int, ny: int) -> float:
    """Bytes the interpolating fit of an ``nx`` x ``ny`` grid takes at its peak (estimate).

    The dense basis matrices and the Cox-de Boor recursion (about four ``n x n`` arrays for
    the longer axis), and the heights, the coefficients and LAPACK's copies (four ``nx x ny``).
    """
    return 8.0 * (4 * max(nx, ny) ** 2 + 4 * nx * ny)


def span_table_memory(nx: int, ny: int, degree: int) -> float:
    """Bytes of the span-polynomial table of a degree-``degree`` spline on an ``nx`` x ``ny`` grid, with
    the intermediate products of its construction (estimate; see ``DEMTerrain``'s span data)."""
    spans = max(nx - degree, 1) * max(ny - degree, 1)
    return 8.0 * spans * (4 * (degree + 1) ** 2 + 8)


def fit_spline(x: np.ndarray, y: np.ndarray, z: np.ndarray, degree: int, *, source: str = "DEM",
               progress: Progress | None = None) -> tuple:
    """Coefficients of the tensor B-spline of ``degree`` with not-a-knot ends through a grid.

    Parameters
    ----------
    x : ndarray, shape (nx,)
        Strictly increasing abscissae, ``nx >= degree + 1``.
    y : ndarray, shape (ny,)
        Strictly increasing ordinates.
    z : ndarray, shape (nx, ny)
        Finite heights ``z[i, j]`` at ``(x[i], y[j])``.
    degree : int
    source : str
        Name of the data for messages.
    progress : Progress, optional
        Reports the two solves of a long fit.

    Returns
    -------
    C : ndarray, shape (nx, ny)
        The coefficients.
    knots : tuple of two ndarrays
        The knots along x and along y.

    Raises
    ------
    InputError
        If the fit would take more memory than :func:`wmr_casadi.resources.memory_limit`.
    """
    nx, ny = len(x), len(y)
    check_memory(fit_memory(nx, ny), f"{source}: fitting a degree-{degree} spline to {nx} x {ny} points",
                 ways_out(degree))
    kx, ky = not_a_knot(x, degree), not_a_knot(y, degree)
    if progress is not None:
        progress.start(f"fitting the {nx} x {ny} DEM spline")
        progress.update("along x")
    C = np.linalg.solve(bspline_basis(kx, degree, x), z)
    if progress is not None:
        progress.update("along y")
    C = np.linalg.solve(bspline_basis(ky, degree, y), C.T).T
    if progress is not None:
        progress.finish()
    return C, (kx, ky)


def evaluate_spline(C: np.ndarray, knots: tuple, degree: int, xq: np.ndarray, yq: np.ndarray) -> np.ndarray:
    """Heights of the spline (``C``, ``knots`` of :func:`fit_spline`) on the grid ``xq`` (mx,) x ``yq`` (my,),
    shape (mx, my)."""
    return bspline_basis(knots[0], degree, xq) @ C @ bspline_basis(knots[1], degree, yq).T
