"""The terrain as the wheel sees it: the morphological closing of a height grid by a ball.

A wheel of outer radius ``R`` (``r1 + r2`` for a torus) whose centre is at ``p`` in the ground plane
cannot go lower than the dilation of the ground by a ball of radius ``R``,

    c(p) = max over |q - p| <= R of  z(q) + sqrt(R^2 - |q - p|^2),

and eroding ``c`` by the same ball gives the closing ``min over |t - p| <= R of c(t) - sqrt(R^2 - |t - p|^2)``:
the lowest surface with the same centre heights (physics notes, sections 6 and 8).  Troughs
narrower than the ball are filled by arcs of its radius, crests are kept.  For planning, the ball is
``R' = (1 + e) R`` with a margin ``e > 0``: the closed surface is then nowhere more concave than
``1 / R' < 1 / R``, so that a wheel of radius ``R`` touches it at one point that never conforms, and
its centre rides no lower than on the true ground, and higher by at most :attr:`ClosedSurface.bound`.

On a grid both operations are max-plus over the ball's grid offsets ``(i dx, j dy)`` with
``(i dx)^2 + (j dy)^2 <= R'^2``: one array maximum per offset, over the whole grid at once (about a
thousand for a 2 cm grid and a 0.36 m ball), with a few grid-sized work arrays (never an offset x
grid tensor).  An offset that falls outside the grid is skipped, not wrapped: the ball only takes
positions over the grid.  Dilation and erosion over the same finite set of positions are an
adjunction, so that the grid closing is exactly a closing: above the input everywhere, increasing,
idempotent, and ``dilate(closing, R') == dilate(z, R')`` at every node.  Near the edges (within
``R'``) the ball cannot come from outside, so the closing may fill more than that of the unbounded
terrain: still above the ground, and counted in the bound.

Accuracy.  At a node, the reported :attr:`~ClosedSurface.bound` is the exact excess of the wheel
centre on the closed grid over the true grid: ``max(dilate(closing, R) - dilate(z, R))``, zero for
``e = 0``.  For a wheel on an interpolant of the grid, at a node add the interpolant's chord
error of the wheel's circle (about ``h^2 / (8 R)``).  Between nodes the balls of the grid closing sit
at nodes only: where the wheel touches two points at once (a kink of ``c`` between nodes), the closed
surface is higher than the closing of the interpolated ground by an amount of first order in the
spacing, and so may be the wheel on it; :attr:`~ClosedSurface.bound_between_nodes` adds that term.

Curvature.  Every node of the closing is touched from above by the ball that erodes it, so the
closed profile's concave curvature is at most ``1 / R'``.  :func:`concave_curvature` reads the
normal curvature along each axis from second differences, and :func:`curvature_reading_bound`
gives the largest value that reading can take on a profile so touched (``1 / R'`` up to
``O(h^2 / R'^2)``, derived in its docstring).  On a 2-D grid the proof does not carry over: the
reading's cross-slope is a central difference, which at a ridge or a stone a few nodes wide is not the
slope of the touching ball, so readings above ``1 / R'`` occur there (measured on the issue's rocky
field at 2 cm: up to 3.5 1/m against 1/R' = 2.78, around stones two or three nodes wide); they are of
the grid, and tend to ``1 / R'`` as it is refined (a stone 8 cm wide on a slope: 2.84, 2.80, 2.79 at
2, 1, 0.5 cm).

The grids must be uniform along each axis (every DEM of this library is); a non-uniform axis is
refused, not resampled behind the user's back (:func:`wmr_casadi.grids.files.resample_grid` makes a
uniform one).  A ball too small to reach the next node along an axis would leave the grid
unchanged along it: refused too, with the spacing that would resolve it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, InputTypeError, describe, finite_number
from ..resources import check_memory

__all__ = ["ClosedSurface", "close_grid", "dilate", "erode", "ball_offsets", "grid_spacing",
           "concave_curvature", "curvature_reading_bound", "DEFAULT_MARGIN", "MAX_OFFSETS"]

DEFAULT_MARGIN = 0.2
"""The margin ``e`` of the planning ball, ``R' = (1 + e) R`` (physics notes, section 8)."""

MAX_OFFSETS = 200_000
"""Most ball offsets one operation takes (a 1 mm grid under a 0.25 m ball; about a minute per
operation on a 500 x 500 grid): beyond, the grid is far finer than the wheel needs."""

UNIFORM_RTOL = 1e-6
"""Relative spread of an axis's steps accepted as uniform (round-off of ``x0 + k d`` in UTM metres)."""

WORK_ARRAYS = 8
"""Grid-sized float arrays :func:`close_grid` holds at its peak (for the memory guard)."""


@dataclass(frozen=True)
class ClosedSurface:
    """A height grid closed by a ball of radius ``R' = (1 + e) R``, and what it costs the wheel."""

    x: np.ndarray
    """Abscissae (m), shape (nx,), uniform: those of the input grid."""
    y: np.ndarray
    """Ordinates (m), shape (ny,), uniform."""
    z: np.ndarray
    """The closed heights (m), shape (nx, ny), ``z[i, j]`` at ``(x[i], y[j])``; never below the input."""
    radius: float
    """``R'`` (m): the radius of the closing ball."""
    wheel_radius: float
    """``R`` (m): the wheel's outer radius (``r1 + r2``), the radius of the ball of the bound."""
    margin: float
    """``e``: ``radius = (1 + margin) * wheel_radius``."""
    centre_excess: np.ndarray
    """``dilate(z, R) - dilate(input, R)`` (m), shape (nx, ny), >= 0: how much higher the centre
    of a wheel of radius ``R`` placed at each node is on the closed grid than on the input."""
    bound: float
    """The largest of :attr:`centre_excess` (m): the wheel centre on the closed grid is at most this
    much higher than on the true grid, at any node; 0 for ``margin = 0`` (up to round-off)."""
    bound_at: tuple[float, float]
    """``(x, y)`` (m) of the node where :attr:`bound` is attained."""
    bound_between_nodes: float
    """An upper bound (m) of the same excess for a wheel centred anywhere over the bilinear
    interpolants of the two grids: ``bound + (S_closed + S_true) h / 2 + chord``, with ``S`` the
    largest slopes of the interpolants (the Lipschitz constants of the centre heights), ``h`` the
    cell diagonal and ``chord`` the interpolation error of the wheel's circle over one cell.  The
    first-order term is real where the wheel touches two points between nodes.  A smooth spline
    through the grid overshoots its slopes a little, so for splines this figure is an estimate."""
    max_fill: float
    """The largest depth filled, ``max(z - input)`` (m)."""
    max_fill_at: tuple[float, float]
    """``(x, y)`` (m) of the node where :attr:`max_fill` is attained."""


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------

def _axis(a, name: str) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"`{name}` must be a 1-D array of coordinates (m), got {describe(a)}") from None
    if arr.ndim != 1 or len(arr) < 1:
        raise InputError(f"`{name}` must be a 1-D array of at least one coordinate (m), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must hold finite coordinates, got {int(np.sum(~np.isfinite(arr)))} non-finite")
    if len(arr) > 1 and not np.all(np.diff(arr) > 0):
        raise InputError(f"`{name}` must be strictly increasing")
    return arr


def grid_spacing(x, y) -> tuple[float, float]:
    """The steps ``(dx, dy)`` (m) of a uniform rectilinear grid; ``inf`` along an axis of one point.

    Parameters
    ----------
    x : array_like, shape (nx,)
        Strictly increasing abscissae (m), uniformly spaced.
    y : array_like, shape (ny,)
        Strictly increasing ordinates (m), uniformly spaced.

    Returns
    -------
    dx, dy : float

    Raises
    ------
    InputError
        An axis is not 1-D, not finite, not increasing, or not uniform (steps spread by more than
        ``UNIFORM_RTOL`` of their mean): a non-uniform grid is refused, not resampled.
    """
    steps = []
    for name, a in (("x", _axis(x, "x")), ("y", _axis(y, "y"))):
        if len(a) == 1:
            steps.append(math.inf)        # a profile: no neighbour along this axis
            continue
        d = np.diff(a)
        mean = (a[-1] - a[0]) / (len(a) - 1)
        if np.max(np.abs(d - mean)) > UNIFORM_RTOL * mean:
            raise InputError(f"`{name}` must be uniformly spaced for the closing: its steps range from "
                             f"{d.min():.6g} to {d.max():.6g} m; resample the grid first "
                             "(wmr_casadi.grids.files.resample_grid)")
        steps.append(float(mean))
    return steps[0], steps[1]


def _heights(z, shape: tuple[int, int] | None, name: str = "z") -> np.ndarray:
    try:
        arr = np.array(z, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"`{name}` must be a 2-D array of heights (m), got {describe(z)}") from None
    if arr.ndim != 2 or (shape is not None and arr.shape != shape):
        want = f"shape (len(x), len(y)) = {shape}" if shape is not None else "a 2-D array"
        raise InputError(f"`{name}` must be {want}, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(f"`{name}` must hold finite heights: {int(bad.sum())} are NaN or infinite, the first "
                         f"at index ({i}, {j}); fill the holes first (read_dem(..., fill_holes=True))")
    return arr


def _positive(value, name: str) -> float:
    v = finite_number(value, f"`{name}`")
    if v <= 0:
        raise InputError(f"`{name}` must be > 0 (m), got {v!r}")
    return v


def _spacing_pair(spacing) -> tuple[float, float]:
    if not isinstance(spacing, (list, tuple, np.ndarray)) or len(spacing) != 2:
        raise InputError(f"`spacing` must be a pair (dx, dy) (m), got {describe(spacing)}")
    out = []
    for v in spacing:
        if isinstance(v, (float, np.floating)) and v == math.inf:
            out.append(math.inf)          # an axis of one point
        else:
            out.append(_positive(v, "spacing"))
    return out[0], out[1]


# --------------------------------------------------------------------------------------------
# max-plus over the ball's offsets
# --------------------------------------------------------------------------------------------

def ball_offsets(spacing: tuple[float, float], radius: float, shape: tuple[int, int]):
    """The grid offsets of a ball and the height of its upper cap there.

    Parameters
    ----------
    spacing : (float, float)
        ``(dx, dy)`` (m); ``inf`` for an axis of one point.
    radius : float
        The ball's radius (m), > 0.
    shape : (int, int)
        ``(nx, ny)`` of the grid: offsets of ``nx`` or more steps along x (likewise y) can reach no
        node and are left out.

    Returns
    -------
    di, dj : ndarray of int, shape (m,)
        Offsets in steps, with ``(di dx)^2 + (dj dy)^2 <= radius^2``; ``(0, 0)`` first.
    cap : ndarray, shape (m,)
        ``sqrt(radius^2 - (di dx)^2 - (dj dy)^2)`` (m).

    Raises
    ------
    InputError
        More than ``MAX_OFFSETS`` offsets.
    """
    dx, dy = _spacing_pair(spacing)
    r = _positive(radius, "radius")
    nx, ny = shape
    # reach in steps along each axis, at most the grid's extent
    mi = 0 if dx == math.inf else min(int(math.floor(r / dx)) + 1, nx - 1)
    mj = 0 if dy == math.inf else min(int(math.floor(r / dy)) + 1, ny - 1)
    box = (2 * mi + 1) * (2 * mj + 1)
    if box * math.pi / 4 > MAX_OFFSETS:
        raise InputError(f"a ball of radius {r:g} m on a grid of spacing ({dx:g}, {dy:g}) m has about "
                         f"{int(box * math.pi / 4)} offsets, more than {MAX_OFFSETS}; resample the grid "
                         "coarser (the wheel does not need it finer than a few mm)")
    di, dj = np.meshgrid(np.arange(-mi, mi + 1), np.arange(-mj, mj + 1), indexing="ij")
    di, dj = di.ravel(), dj.ravel()
    hx = 0.0 if dx == math.inf else dx
    hy = 0.0 if dy == math.inf else dy
    rho2 = (di * hx) ** 2 + (dj * hy) ** 2
    # an offset on the ball's equator (rho = r up to round-off) is in, with a cap of 0
    keep = rho2 <= r * r * (1 + 1e-12)
    di, dj, rho2 = di[keep], dj[keep], rho2[keep]
    order = np.argsort(rho2, kind="stable")       # (0, 0) first: it starts the maximum
    di, dj, rho2 = di[order], dj[order], rho2[order]
    return di, dj, np.sqrt(np.maximum(r * r - rho2, 0.0))


def _max_plus(z: np.ndarray, di, dj, cap) -> np.ndarray:
    """``out[p] = max over offsets q with p + q on the grid of z[p + q] + cap(q)``, offset by offset."""
    nx, ny = z.shape
    out = z + cap[0]                   # the offset (0, 0): every node has it
    tmp = np.empty_like(z)
    for a, b, v in zip(di[1:].tolist(), dj[1:].tolist(), cap[1:].tolist()):
        # the nodes p whose p + (a, b) is on the grid; skipped, not wrapped, elsewhere
        i0, i1 = max(0, -a), min(nx, nx - a)
        j0, j1 = max(0, -b), min(ny, ny - b)
        dst, t = out[i0:i1, j0:j1], tmp[i0:i1, j0:j1]
        np.add(z[i0 + a:i1 + a, j0 + b:j1 + b], v, out=t)
        np.maximum(dst, t, out=dst)
    return out


def dilate(z, spacing: tuple[float, float], radius: float) -> np.ndarray:
    """Dilation of a height grid by a ball: the heights of the ball's centre resting on it.

    ``out[p] = max over nodes q of the grid with |q - p| <= radius of z[q] + sqrt(radius^2 - |q - p|^2)``.

    Parameters
    ----------
    z : array_like, shape (nx, ny)
        Finite heights (m), ``z[i, j]`` at ``(x0 + i dx, y0 + j dy)``.
    spacing : (float, float)
        ``(dx, dy)`` (m), > 0 (``inf`` for an axis of one point).
    radius : float
        The ball's radius (m), > 0.

    Returns
    -------
    ndarray, shape (nx, ny)
    """
    z = _heights(z, None)
    return _max_plus(z, *ball_offsets(spacing, radius, z.shape))


def erode(c, spacing: tuple[float, float], radius: float) -> np.ndarray:
    """Erosion of a grid by a ball: the lowest points of the balls centred on ``c``.

    ``out[p] = min over nodes t with |t - p| <= radius of c[t] - sqrt(radius^2 - |t - p|^2)``;
    ``erode(dilate(z))`` is the closing.  Arguments and result as :func:`dilate`.
    """
    c = _heights(c, None, "c")
    # the ball is symmetric, so the min-minus is the max-plus of the negated grid
    return -_max_plus(-c, *ball_offsets(spacing, radius, c.shape))


def close_grid(x, y, z, wheel_radius: float, margin: float = DEFAULT_MARGIN) -> ClosedSurface:
    """The planning surface: the closing of a grid by a ball of radius ``(1 + margin) * wheel_radius``.

    Parameters
    ----------
    x : array_like, shape (nx,)
        Strictly increasing, uniformly spaced abscissae (m); one point for a profile along y.
    y : array_like, shape (ny,)
        Likewise the ordinates (m).
    z : array_like, shape (nx, ny)
        Finite heights (m), ``z[i, j]`` at ``(x[i], y[j])``.
    wheel_radius : float
        ``R`` (m), > 0: the wheel's outer radius, ``r1 + r2`` for a torus.
    margin : float
        ``e`` >= 0: the closing ball is ``R' = (1 + e) R``.  ``e = 0`` gives the closing that the
        wheel itself sees (conforming in the filled troughs); the default 0.2 caps the concave
        curvature at ``1 / (1.2 R)``.

    Returns
    -------
    ClosedSurface
        The closed heights, the radii, the bound on the wheel centre's excess and the largest fill.

    Raises
    ------
    InputError
        A bad axis or height grid (non-uniform, non-finite, wrong shape), ``wheel_radius`` <= 0,
        ``margin`` < 0, a ball ``R'`` shorter than the grid step along an axis of two or more points
        (the closing would leave the grid unchanged along it), too many offsets, or too much memory.
    """
    dx, dy = grid_spacing(x, y)
    x, y = np.asarray(x, float).copy(), np.asarray(y, float).copy()
    z = _heights(z, (len(x), len(y)))
    R = _positive(wheel_radius, "wheel_radius")
    e = finite_number(margin, "`margin`")
    if e < 0:
        raise InputError(f"`margin` must be >= 0 (the closing ball is (1 + margin) * wheel_radius), got {e!r}")
    Rp = (1.0 + e) * R
    for name, d in (("x", dx), ("y", dy)):
        if d != math.inf and Rp < d:
            raise InputError(f"the closing ball (1 + margin) * wheel_radius = {Rp:g} m is shorter than the grid "
                             f"step along {name}, {d:g} m: it reaches no neighbour, and the closing would be "
                             f"the input; resample the grid to a step of at most {Rp / 2:g} m "
                             "(wmr_casadi.grids.files.resample_grid)")
    check_memory(8.0 * WORK_ARRAYS * z.size, f"closing a {z.shape[0]} x {z.shape[1]} grid",
                 "crop the grid or resample it coarser")
    big = ball_offsets((dx, dy), Rp, z.shape)
    closed = -_max_plus(-_max_plus(z, *big), *big)
    # closed >= z holds exactly in arithmetic; round-off of (z + cap) - cap could break it by an ulp
    np.maximum(closed, z, out=closed)
    wheel = ball_offsets((dx, dy), R, z.shape)
    excess = _max_plus(closed, *wheel)
    excess -= _max_plus(z, *wheel)
    np.maximum(excess, 0.0, out=excess)   # >= 0 in arithmetic: closed >= z and dilation is increasing
    fill = closed - z
    kb, kf = np.unravel_index(np.argmax(excess), z.shape), np.unravel_index(np.argmax(fill), z.shape)
    bound = float(excess[kb])
    return ClosedSurface(
        x=x, y=y, z=closed, radius=Rp, wheel_radius=R, margin=e, centre_excess=excess,
        bound=bound, bound_at=(float(x[kb[0]]), float(y[kb[1]])),
        bound_between_nodes=bound + _between_nodes((dx, dy), R, closed, z),
        max_fill=float(fill[kf]), max_fill_at=(float(x[kf[0]]), float(y[kf[1]])))


def _cell_slope(z: np.ndarray, dx: float, dy: float) -> float:
    """Largest gradient norm of the bilinear interpolant of ``z`` (its Lipschitz constant).

    On a cell the interpolant's x-slope is a mean of the cell's two x-differences (likewise y), so its
    gradient norm is at most the norm of the largest of each."""
    sx = np.abs(np.diff(z, axis=0)) / dx if z.shape[0] > 1 else np.zeros((1, z.shape[1]))
    sy = np.abs(np.diff(z, axis=1)) / dy if z.shape[1] > 1 else np.zeros((z.shape[0], 1))
    if sx.shape[1] > 1:
        sx = np.maximum(sx[:, 1:], sx[:, :-1])
    if sy.shape[0] > 1:
        sy = np.maximum(sy[1:], sy[:-1])
    return float(math.hypot(sx.max(), sy.max()))


def _between_nodes(spacing, R: float, closed: np.ndarray, z: np.ndarray) -> float:
    """What :attr:`ClosedSurface.bound_between_nodes` adds to the bound at the nodes.

    A wheel centre's height over a surface is a maximum of the surface's translates, so it has the
    surface's Lipschitz constant: from the nearest node (at most half a diagonal ``h / 2`` away) the
    excess grows by at most ``(S_closed + S_true) h / 2``.  At the node itself the wheel on the closed
    interpolant can exceed the wheel on the closed nodes by the bilinear interpolation error of its
    circle ``b`` over the cell of the contact: at most ``(hx^2 |b_xx| + hy^2 |b_yy|) / 8``, and at most
    the spread of ``b`` over the cell, the contact being where the circle's slope is at most
    ``S_closed`` (offset ``u <= R S / sqrt(1 + S^2)`` from the centre) and the cell within ``h`` of it.
    ``inf`` if that cell may reach past the circle (``u + h >= R``: slopes too steep for the argument)."""
    hx, hy = (0.0 if d == math.inf else d for d in spacing)
    s_c, s_z = _cell_slope(closed, hx or 1.0, hy or 1.0), _cell_slope(z, hx or 1.0, hy or 1.0)
    h = math.hypot(hx, hy)
    u = R * s_c / math.sqrt(1.0 + s_c * s_c)
    if u + h >= R:
        return math.inf
    curvature = R * R / (R * R - (u + h) ** 2) ** 1.5      # the largest of |b_xx|, |b_yy| on the cell
    spread = math.sqrt(R * R - max(u - h, 0.0) ** 2) - math.sqrt(R * R - (u + h) ** 2)
    chord = min((hx * hx + hy * hy) / 8.0 * curvature, spread)
    return (s_c + s_z) * h / 2.0 + chord


# --------------------------------------------------------------------------------------------
# concave curvature of a grid
# --------------------------------------------------------------------------------------------

def concave_curvature(x, y, z) -> tuple[float, float]:
    """The largest concave (upward) normal curvature of a grid along x and along y (1/m, >= 0).

    At an interior node along x the reading is ``z_xx / ((1 + z_x^2) sqrt(1 + z_x^2 + z_y^2))``: the
    normal curvature of the surface in the x direction (never above the largest principal
    curvature), with ``z_xx`` the second difference, ``z_x`` the central difference and ``z_y`` the
    central (one-sided at an edge) difference across.  For a profile (heights varying along one axis)
    it is the curvature of the profile.  See :func:`curvature_reading_bound` for what it reads on a
    closed profile.

    Parameters
    ----------
    x : array_like, shape (nx,)
    y : array_like, shape (ny,)
        Uniform axes (m), as :func:`close_grid`.
    z : array_like, shape (nx, ny)
        Finite heights (m).

    Returns
    -------
    along_x, along_y : float
        0 along an axis of fewer than 3 points, or where nothing bends upwards.
    """
    spacing = grid_spacing(x, y)
    z = _heights(z, (np.size(x), np.size(y)))
    out = []
    for axis in (0, 1):
        d, other = spacing[axis], 1 - axis
        n = z.shape[axis]
        if n < 3:
            out.append(0.0)
            continue
        zt = np.moveaxis(z, axis, 0)
        second = (zt[2:] - 2.0 * zt[1:-1] + zt[:-2]) / d ** 2
        along = (zt[2:] - zt[:-2]) / (2.0 * d)
        if z.shape[other] > 1:
            across = np.moveaxis(np.gradient(z, spacing[other], axis=other), axis, 0)[1:-1]
        else:
            across = 0.0
        k = second / ((1.0 + along ** 2) * np.sqrt(1.0 + along ** 2 + across ** 2))
        out.append(max(float(k.max()), 0.0))
    return out[0], out[1]


def curvature_reading_bound(radius: float, spacing: float, slope: float) -> float:
    """The largest reading of :func:`concave_curvature` on a profile touched from above by discs of ``radius``.

    Hypothesis: a profile ``f`` on nodes of step ``d`` such that at every node ``p`` some disc of
    radius ``r`` centred at a node ``t`` has ``f(p') <= a(p')`` for every node ``p'`` within ``r`` of
    ``t`` and ``f(p) = a(p)``, ``a(s) = c - sqrt(r^2 - (s - t)^2)`` its lower arc; its one-sided
    slopes ``|f(p +- d) - f(p)| / d`` are at most ``S``.  The closing by a ball of radius ``r`` of a
    profile has it (the disc is the ball that erodes ``p``).

    Claim: at every interior node the reading ``k = D2 f / (d^2 (1 + s_f^2)^(3/2))`` (``D2`` the
    second difference, ``s_f`` the central difference) is at most ``max over 0 <= u <= u_max`` of the
    reading of the arc itself at horizontal offset ``u`` from its centre, ``u_max = d + r S / sqrt(1 + S^2)``.

    Proof.  The offset ``u = p - t`` is a multiple of ``d``; the node next to ``p`` towards ``t`` is
    under the arc, so ``S >= (a(p) - a(p - d sign u)) / d >= (|u| - d) / sqrt(r^2 - (|u| - d)^2)``,
    which gives ``|u| <= u_max``; then both neighbours of ``p`` are within ``r`` of ``t`` when
    ``u_max + d <= r``.  Write ``f(p +- d) = a(p +- d) - delta+-`` with ``delta+- >= 0``, ``P`` their
    sum and ``Q`` their difference: ``D2 f = D2 a - P`` and ``s_f = s_a - Q / (2 d)`` with
    ``|Q| <= P``.  For a given ``P`` the reading is largest when ``|s_f|`` is smallest, at least
    ``max(0, |s_a| - P / (2 d))``.  Along ``P = 2 d tau``, ``d log k / d tau = -2 d / D2 f +
    3 v / (1 + v^2)`` with ``v = |s_a| - tau``, negative while ``D2 f > 0`` if ``D2 a < 4 d / 3``
    (``3 v / (1 + v^2) <= 3 / 2``); past ``tau = |s_a|`` only the numerator falls.  So the reading is
    largest at ``P = 0``: that of the arc.  The maximum over ``u`` is taken over 4097 offsets; the
    arc's reading is smooth in ``u`` and varies by ``O(d^2 / r^2)`` over the range, so the sampling
    misses at most a relative 1e-9 of it.

    Parameters
    ----------
    radius : float
        ``r`` (m), > 0.
    spacing : float
        ``d`` (m), > 0.
    slope : float
        ``S`` >= 0, the largest one-sided slope of the profile.

    Returns
    -------
    float
        The bound (1/m): ``(1 / r) (1 + d^2 / (4 r^2) + ...)`` for small ``d``.

    Raises
    ------
    InputError
        The hypotheses of the proof fail (``u_max + d > r`` or ``D2 a >= 4 d / 3``): the grid is too
        coarse for that radius and slope, and no bound is claimed.
    """
    r = _positive(radius, "radius")
    d = _positive(spacing, "spacing")
    s = finite_number(slope, "`slope`")
    if s < 0:
        raise InputError(f"`slope` must be >= 0, got {s!r}")
    u_max = d + r * s / math.sqrt(1.0 + s * s)
    if u_max + d > r:
        raise InputError(f"no curvature bound: a disc of radius {r:g} m touching a profile of step {d:g} m and "
                         f"slope up to {s:g} may not reach both neighbours of a node ({u_max + d:g} m > {r:g} m)")
    u = np.linspace(0.0, u_max, 4097)

    def arc(v):
        return np.sqrt(r * r - v * v)

    second = 2.0 * arc(u) - arc(u + d) - arc(u - d)
    if np.any(second >= 4.0 * d / 3.0):
        raise InputError(f"no curvature bound: the grid step {d:g} m is too coarse for a disc of radius {r:g} m "
                         f"at slopes up to {s:g}")
    s_a = (arc(u - d) - arc(u + d)) / (2.0 * d)
    return float(np.max(second / (d * d * (1.0 + s_a ** 2) ** 1.5)))
