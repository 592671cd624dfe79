"""Terrains: height fields ``z = h(x, y)`` as Monge patches ``X(u, v) = (u, v, h(u, v))``.

Every terrain is a :class:`~wmr_casadi.surfaces.Surface` whose coordinates are
the world's ``x`` and ``y`` (so ``ug, vg`` of a contact are the contact's
horizontal position) with a known rectangular domain.  The parametrisation is
not orthogonal where ``h_x h_y != 0``; the general ``J``, ``K``, ``T`` of
:mod:`wmr_casadi.surfaces` handle that.

Kinds: :class:`FlatTerrain`, :class:`InclinedPlane`, :class:`RampTerrain`
(flat ground joined to an incline by a C2 blend) and :class:`BicubicPatch`; the
other kinds derive from :class:`Terrain` in their own modules:
:class:`~wmr_casadi.geometry.dem.DEMTerrain` (bicubic spline through a digital
elevation model) and :class:`~wmr_casadi.geometry.expressions.ExpressionTerrain`
(any CasADi expression).
"""
from __future__ import annotations

import abc
import math
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import InputError, describe, echo, finite_number
from .surfaces import Surface

__all__ = ["local_origin", "finite_vector", "Terrain", "JetTerrain", "FlatTerrain", "InclinedPlane", "RampTerrain",
           "BicubicPatch"]

INF = float("inf")


def _number(value, name: str) -> float:
    return finite_number(value, f"`{name}`")


def finite_vector(value, n: int, name: str) -> np.ndarray:
    """``value`` as a float array (n,), or an error naming the argument ``name`` unless it is ``n`` finite numbers."""
    arr = np.asarray(value, dtype=float) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None or arr.shape != (n,):
        raise InputError(f"`{name}` must be a list of {n} numbers, got {describe(value)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {list(arr)}")
    return arr


#: Grids whose corners are all within this distance (m) of (0, 0) keep their coordinates.
LOCAL_EXTENT = 1.0e4


def _shift(value, offset: float):
    """``value + offset``, a float for a scalar ``value`` (x + (-o) is x - o exactly in IEEE arithmetic)."""
    if np.ndim(value) == 0:
        return float(value) + float(offset)
    return np.asarray(value, dtype=float) + float(offset)


def _coordinate(v: float) -> str:
    """A file coordinate to 0.1 mm, without trailing zeros (``500002.5``)."""
    return np.format_float_positional(round(float(v), 4), trim="-")


def local_origin(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The origin (2,) that a grid's coordinates are taken relative to, for the integrators' sake.

    ``(0, 0)`` for a grid within :data:`LOCAL_EXTENT` of it; otherwise its
    lower-left corner rounded down to a multiple of 100 m.  Projected
    coordinates (UTM x ~ 5e5 m, y ~ 5e6 m) would make a relative tolerance
    of 1e-11 an absolute one of 5e-5 m, and cost the integrator many steps.

    Parameters
    ----------
    x : ndarray, shape (nx,)
        Increasing grid abscissae (m).
    y : ndarray, shape (ny,)
        Increasing grid ordinates (m).
    """
    if max(abs(x[0]), abs(x[-1]), abs(y[0]), abs(y[-1])) <= LOCAL_EXTENT:
        return np.zeros(2)
    return np.array([math.floor(x[0] / 100.0) * 100.0, math.floor(y[0] / 100.0) * 100.0])


class Terrain(Surface):
    """A height field ``z = h(x, y)`` on a rectangular domain.

    Parameters
    ----------
    height : callable
        ``height(x, y)`` returns a CasADi expression of the SX scalars x, y.
    domain : tuple of tuple of float
        ``((xmin, xmax), (ymin, ymax))``; infinite bounds are allowed.
    name : str
        Name of the generated CasADi Functions.
    """

    kind = "expression"
    #: Where the terrain's (0, 0) lies in its file's coordinates (m): x_file = x + file_origin[0]
    file_origin = np.zeros(2)
    #: The CRS of the file's coordinates ("EPSG:32632" or WKT), None if unknown
    crs: str | None = None

    def __init__(self, height: Callable, domain=((-INF, INF), (-INF, INF)), name: str = "terrain"):
        (x0, x1), (y0, y1) = domain
        if not (x0 < x1 and y0 < y1):
            raise InputError(f"terrain `domain` must have min < max on each axis, got {echo(domain)}")
        self.domain = ((float(x0), float(x1)), (float(y0), float(y1)))
        xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
        self._height_fun = ca.Function(f"{name}_height", [xs, ys], [height(xs, ys)], ["x", "y"], ["z"])
        super().__init__(lambda u, v: ca.vertcat(u, v, height(u, v)), name=name)

    # numerical helpers (vectorised over arrays of points)
    def height(self, x, y) -> np.ndarray:
        """Height ``h(x, y)`` at arrays of points (numpy broadcasting)."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        flat_x, flat_y = x.ravel(), y.ravel()
        if flat_x.size == 0:
            return np.zeros(x.shape)
        f = self._height_fun.map(flat_x.size)
        return np.array(f(flat_x[None, :], flat_y[None, :])).reshape(x.shape)

    def contains(self, x, y, margin: float = 0.0) -> np.ndarray:
        """True where ``(x, y)`` lies inside the domain shrunk by ``margin``."""
        (x0, x1), (y0, y1) = self.domain
        x, y = np.asarray(x), np.asarray(y)
        return (x >= x0 + margin) & (x <= x1 - margin) & (y >= y0 + margin) & (y <= y1 - margin)

    def to_local(self, x, y) -> tuple:
        """The terrain's coordinates of points given in its file's: ``(x, y) - file_origin``.

        Parameters
        ----------
        x, y : float or array_like
            File coordinates (m; UTM metres for a DEM in UTM), broadcast together.

        Returns
        -------
        tuple of (float, float) or (ndarray, ndarray)
            Floats for scalar input, else arrays of the broadcast shape.
        """
        return _shift(x, -self.file_origin[0]), _shift(y, -self.file_origin[1])

    def to_file(self, x, y) -> tuple:
        """The file's coordinates of points given in the terrain's: ``(x, y) + file_origin``
        (the inverse of :meth:`to_local`; messages and files give these).

        Parameters
        ----------
        x, y : float or array_like
            Terrain coordinates (m), broadcast together.

        Returns
        -------
        tuple of (float, float) or (ndarray, ndarray)
        """
        return _shift(x, self.file_origin[0]), _shift(y, self.file_origin[1])

    def bounded(self) -> bool:
        """True if the domain is finite."""
        return all(np.isfinite(self.domain).ravel())

    def describe_domain(self) -> str:
        """The domain in words, in the file's coordinates (as every message gives points)."""
        (x0, x1), (y0, y1) = self.domain
        if not np.any(self.file_origin):
            return f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]"
        (fx0, fx1), (fy0, fy1) = self.to_file(np.array([x0, x1]), np.array([y0, y1]))
        return (f"x in [{_coordinate(fx0)}, {_coordinate(fx1)}], y in [{_coordinate(fy0)}, {_coordinate(fy1)}] "
                f"(the file's coordinates)")

    def describe_point(self, x: float, y: float, fmt: str = "g") -> str:
        """``'(x, y)'`` for a point in the terrain's coordinates, written in its file's: with ``fmt``
        where the two agree, else to 0.1 mm (UTM coordinates have 7 digits before the point).

        Parameters
        ----------
        x, y : float
            The point (m, the terrain's coordinates).
        fmt : str
            Format of each number where the file's coordinates are the terrain's (``'g'``, ``'.4g'``).

        Returns
        -------
        str
        """
        if not np.any(self.file_origin):
            return f"({x:{fmt}}, {y:{fmt}})"
        fx, fy = self.to_file(x, y)
        return f"({_coordinate(fx)}, {_coordinate(fy)})"

    def plot_extent(self, points: np.ndarray | None = None, pad: float = 0.5):
        """A finite rectangle for plotting: the domain, or the points plus ``pad``."""
        (x0, x1), (y0, y1) = self.domain
        if points is not None and len(points):
            p = np.asarray(points).reshape(-1, 3)
            px0, px1 = p[:, 0].min() - pad, p[:, 0].max() + pad
            py0, py1 = p[:, 1].min() - pad, p[:, 1].max() + pad
            x0, x1 = max(x0, px0), min(x1, px1)
            y0, y1 = max(y0, py0), min(y1, py1)
        if not np.isfinite([x0, x1, y0, y1]).all():
            x0, x1, y0, y1 = -2.0, 2.0, -2.0, 2.0
        return (x0, x1), (y0, y1)


class FlatTerrain(Terrain):
    """Horizontal plane ``z = height``.

    Parameters
    ----------
    height : float
        Height of the plane (m).
    domain : tuple, optional
        ``((xmin, xmax), (ymin, ymax))``; unbounded by default.
    """

    kind = "flat"

    def __init__(self, height: float = 0.0, domain=((-INF, INF), (-INF, INF))):
        self.z0 = _number(height, "height")
        super().__init__(lambda x, y: self.z0 + 0 * x, domain, name="flat")


class InclinedPlane(Terrain):
    """Plane of slope angle ``slope`` falling along ``downhill``.

    ``h(x, y) = z0 - tan(slope) * ((x, y) - origin) . d``, with ``d`` the unit
    downhill direction.

    Parameters
    ----------
    slope : float
        Slope angle (rad), ``0 <= slope < pi/2``.
    downhill : array_like, shape (2,)
        Horizontal direction in which the plane falls (normalised here).
    origin : array_like, shape (3,)
        A point ``(x, y, z)`` on the plane.
    domain : tuple, optional
        ``((xmin, xmax), (ymin, ymax))``; unbounded by default.
    """

    kind = "incline"

    def __init__(self, slope: float, downhill=(1.0, 0.0), origin=(0.0, 0.0, 0.0),
                 domain=((-INF, INF), (-INF, INF))):
        self.slope = _number(slope, "slope")
        if not 0 <= self.slope < math.pi / 2:
            raise InputError(f"`slope` must be in [0, pi/2) rad, got {echo(slope)}")
        d = finite_vector(downhill, 2, "downhill")
        if np.linalg.norm(d) == 0:
            raise InputError("`downhill` must be a non-zero direction, got [0, 0]")
        self.downhill = d / np.linalg.norm(d)
        self.origin = finite_vector(origin, 3, "origin")
        t = math.tan(self.slope)
        dx, dy = self.downhill
        ox, oy, oz = self.origin
        super().__init__(lambda x, y: oz - t * ((x - ox) * dx + (y - oy) * dy), domain, name="incline")


class RampTerrain(Terrain):
    """Flat ground that turns into an incline across a straight crease, blended C2.

    Let ``s`` be the signed distance from the crease line, positive uphill.
    The height is ``tan(slope) * B(s)`` with ``B(s) = 0`` for ``s <= -blend``,
    ``B(s) = s`` for ``s >= blend``, and in between the integral of the
    cubic smoothstep, so that slope and curvature are continuous (C2): a
    toroidal wheel can cross the crease inside the smooth theory.  The largest
    curvature, in the middle of the blend, is ``3 tan(slope) / (4 blend)``.

    Parameters
    ----------
    slope : float
        Slope of the incline (rad), ``0 <= slope < pi/2``.
    crease_point : array_like, shape (2,)
        A point ``(x, y)`` on the crease line.
    uphill : array_like, shape (2,)
        Horizontal direction, normal to the crease, in which the incline rises.
    blend : float
        Half-width of the blend (m), ``> 0``.
    height : float
        Height of the flat part (m).
    domain : tuple, optional
        ``((xmin, xmax), (ymin, ymax))``; unbounded by default.
    """

    kind = "ramp"

    def __init__(self, slope: float, crease_point=(0.0, 0.0), uphill=(1.0, 0.0), blend: float = 0.2,
                 height: float = 0.0, domain=((-INF, INF), (-INF, INF))):
        self.slope = _number(slope, "slope")
        if not 0 <= self.slope < math.pi / 2:
            raise InputError(f"`slope` must be in [0, pi/2) rad, got {echo(slope)}")
        self.blend = _number(blend, "blend")
        if self.blend <= 0:
            raise InputError(f"`blend` must be > 0 m, got {echo(blend)}")
        self.crease_point = finite_vector(crease_point, 2, "crease_point")
        d = finite_vector(uphill, 2, "uphill")
        if np.linalg.norm(d) == 0:
            raise InputError("`uphill` must be a non-zero direction, got [0, 0]")
        self.uphill = d / np.linalg.norm(d)
        self.z0 = _number(height, "height")
        t, b = math.tan(self.slope), self.blend
        (cx, cy), (dx, dy) = self.crease_point, self.uphill

        def h(x, y):
            s = (x - cx) * dx + (y - cy) * dy
            w = (ca.fmin(ca.fmax(s, -b), b) + b) / (2 * b)  # 0..1 across the blend
            inside = 2 * b * (w ** 3 - 0.5 * w ** 4)          # integral of 3w^2 - 2w^3
            return self.z0 + t * (inside + ca.fmax(s - b, 0))

        super().__init__(h, domain, name="ramp")


class BicubicPatch(Terrain):
    """Bicubic patch ``h = sum_ij a_ij s^i r^j`` over a rectangle (paper section 2).

    ``s = (x - x0)/(x1 - x0)`` and ``r = (y - y0)/(y1 - y0)`` run over [0, 1].

    Parameters
    ----------
    coeffs : array_like, shape (4, 4)
        Algebraic coefficients ``a_ij`` (row i: power of s, column j: power of r).
    x_range, y_range : tuple of float
        ``(x0, x1)`` and ``(y0, y1)``: the patch's rectangle, also its domain.
    """

    kind = "bicubic_patch"

    def __init__(self, coeffs, x_range=(0.0, 1.0), y_range=(0.0, 1.0)):
        a = np.asarray(coeffs, dtype=float) if isinstance(coeffs, (list, tuple, np.ndarray)) else None
        if a is None or a.shape != (4, 4):
            raise InputError(f"bicubic patch `coeffs` must be a 4x4 array, got {describe(coeffs)}")
        if not np.all(np.isfinite(a)):
            raise InputError("bicubic patch `coeffs` must be finite")
        (x0, x1), (y0, y1) = finite_vector(x_range, 2, "x_range"), finite_vector(y_range, 2, "y_range")
        self.coeffs = a

        def h(x, y):
            s, r = (x - x0) / (x1 - x0), (y - y0) / (y1 - y0)
            return sum(a[i, j] * s ** i * r ** j for i in range(4) for j in range(4))

        super().__init__(h, ((x0, x1), (y0, y1)), name="bicubic_patch")

    @classmethod
    def from_points(cls, z, x_range=(0.0, 1.0), y_range=(0.0, 1.0)) -> "BicubicPatch":
        """Patch through 16 heights ``z[i, j]`` at ``s = i/3, r = j/3`` (i, j = 0..3).

        Parameters
        ----------
        z : array_like, shape (4, 4)
            Heights on the uniform 4x4 grid of the rectangle.
        """
        z = np.asarray(z, dtype=float) if isinstance(z, (list, tuple, np.ndarray)) else None
        if z is None or z.shape != (4, 4):
            raise InputError(f"bicubic patch `points` must be a 4x4 array of heights, got {describe(z)}")
        V = np.vander(np.arange(4) / 3.0, 4, increasing=True)  # V[i, k] = s_i^k
        a = np.linalg.solve(V, np.linalg.solve(V, z).T).T          # z = V a V^T
        return cls(a, x_range, y_range)


class JetTerrain(Terrain, abc.ABC):
    """A terrain whose height and derivatives come from a spline *jet* Function, with span tables for
    compiled models: the capability the collocation, the compiled simulators and the clearance
    bounds ask for by type (``isinstance(terrain, JetTerrain)``).  :class:`DEMTerrain` is one.
    """

    @abc.abstractmethod
    def jet_derivatives(self) -> ca.Function:
        """``q (2,) -> (jet (6,), D (12,), E (18,))``: the jet ``(h, hx, hy, hxx, hxy, hyy)`` and its first and second derivatives in ``q``."""

    @abc.abstractmethod
    def parametric_jet(self) -> ca.Function:
        """``(q (2,), c (n,)) -> jet (6,)``: the jet with the spline coefficients an input, differentiable twice in ``q``."""

    @abc.abstractmethod
    def parametric_jet_derivatives(self) -> ca.Function:
        """:meth:`jet_derivatives` with the coefficients as an input ``c``."""

    @abc.abstractmethod
    def spline_coefficients(self) -> np.ndarray:
        """The spline coefficients, shape (n,): the ``c`` of the parametric jets."""

    @abc.abstractmethod
    def same_grid(self, other) -> bool:
        """Whether ``other`` is on this grid (points, degree, origin), so that its coefficients fit the parametric jets."""

    @abc.abstractmethod
    def span_arrays(self) -> dict:
        """The span table and how a point finds its span, as arrays (for compiled lookups)."""

    @abc.abstractmethod
    def span_rows(self) -> ca.Function:
        """``rows(k) -> c``: the polynomial coefficients of span number ``k``."""

    @abc.abstractmethod
    def span_jet(self, q, c):
        """The jet at ``q`` (2,) from its span's coefficients ``c``, as an expression (SX works)."""
