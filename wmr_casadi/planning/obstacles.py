"""Obstacles in the ground plane: discs and convex polygons that the platform footprint keeps out of.

The footprint is the triangle (the convex hull) of the wheels' contact points, grown by the margin
``Limits.obstacle_margin``; it stays out of an obstacle exactly when its distance from the obstacle
is at least the margin.  The planner imposes that by a separating line per interval and obstacle
(:mod:`wmr_casadi.planning.collocation`); :func:`clearance` measures it on a run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import InputError, describe, echo, is_number
from ..geometry.terrain import Terrain

__all__ = ["Obstacle", "clearance", "signed_distance", "point_text", "check_clear", "check_on_terrain",
           "MAX_COORDINATE"]

#: Largest coordinate or radius of an obstacle (m): farther than any point of the Earth from a CRS's
#: origin; larger numbers overflow the planner's separating lines.
MAX_COORDINATE = 1.0e8


@dataclass(frozen=True)
class Obstacle:
    """A disc (``center``, ``radius``) or a convex polygon (``vertices``) in the ground plane (m).

    Attributes
    ----------
    center : tuple of float or None
        The disc's centre ``(x, y)``.
    radius : float or None
        The disc's radius.
    vertices : tuple of (float, float) or None
        The polygon's corners, in order (either sense; stored counter-clockwise).
    """

    center: tuple | None = None
    radius: float | None = None
    vertices: tuple | None = None

    def __post_init__(self):
        if (self.vertices is None) == (self.center is None):
            raise InputError(f"obstacle: give `center` and `radius` (a disc) or `vertices` (a convex polygon), "
                             f"got center = {echo(self.center)}, vertices = {echo(self.vertices)}")
        if self.vertices is None:
            object.__setattr__(self, "center", _point(self.center, "obstacle `center`"))
            r = self.radius
            if not is_number(r) or not math.isfinite(r) or not 0 < r <= MAX_COORDINATE:
                raise InputError(f"obstacle `radius` must be a finite number > 0 (m, at most {MAX_COORDINATE:g}), "
                                 f"got {describe(r)}")
            object.__setattr__(self, "radius", float(r))
            return
        if self.radius is not None:
            raise InputError(f"obstacle: a polygon takes no `radius`, got {echo(self.radius)}")
        raw = self.vertices
        if not isinstance(raw, (list, tuple, np.ndarray)) or len(raw) < 3:
            raise InputError(f"obstacle `vertices` must be at least 3 points [x, y] (m), got {describe(raw)}")
        v = np.array([_point(p, f"obstacle `vertices[{k}]`") for k, p in enumerate(raw)])
        e = np.roll(v, -1, axis=0) - v
        f = np.roll(e, -1, axis=0)
        cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
        # the turns at the corners: all one way, and once round in all (a pentagram turns all one way too,
        # twice round; a square traced twice likewise)
        winding = float(np.sum(np.arctan2(cross, np.einsum("ij,ij->i", e, f)))) / (2 * math.pi)
        if not (np.all(cross > 0) or np.all(cross < 0)) or abs(abs(winding) - 1.0) > 1e-6:
            why = (f"its edges cross (they wind {abs(winding):.0f} times round)" if np.all(cross > 0) or np.all(cross < 0)
                   else "its corners are not all turns one way (corners in order, no three in a line)")
            raise InputError(f"obstacle `vertices` must be a convex polygon: {why}, got {echo(v.tolist())}")
        if np.all(cross < 0):
            v = v[::-1]
        object.__setattr__(self, "vertices", tuple((float(a), float(b)) for a, b in v))

    @property
    def kind(self) -> str:
        """'disc' or 'polygon'."""
        return "disc" if self.vertices is None else "polygon"

    @property
    def structure(self) -> tuple:
        """What the transcription's graph depends on: ``('disc',)`` or ``('polygon', n_vertices)``."""
        return ("disc",) if self.vertices is None else ("polygon", len(self.vertices))

    @property
    def data(self) -> np.ndarray:
        """The numbers the transcription reads: ``(cx, cy, r)`` or the vertices ``(x1, y1, x2, ...)``."""
        return np.array([*self.center, self.radius]) if self.vertices is None else np.ravel(self.vertices)

    def mapped(self, to: Callable) -> "Obstacle":
        """The same obstacle with every point moved by ``to(x, y) -> (x, y)``, of the same class
        (``terrain.to_local`` takes a file's obstacle into the terrain's coordinates)."""
        if self.vertices is None:
            return replace(self, center=to(*self.center))
        return replace(self, vertices=tuple(to(a, b) for a, b in self.vertices))

    def shifted(self, dx: float, dy: float) -> "Obstacle":
        """The same obstacle moved by ``(dx, dy)`` (m), of the same class."""
        return self.mapped(lambda a, b: (a + dx, b + dy))

    def describe(self, terrain: Terrain | None = None) -> str:
        """The obstacle in words; with ``terrain``, in its file's coordinates (:meth:`Terrain.to_file`),
        so that a message gives the numbers of the file."""
        xy = point_text(terrain)
        if self.vertices is None:
            return f"disc at {xy(*self.center)}, radius {self.radius:g} m"
        return "polygon " + ", ".join(xy(a, b) for a, b in self.vertices)


def _point(value, label: str) -> tuple:
    """``value`` as ``(x, y)`` of two finite real numbers of at most :data:`MAX_COORDINATE` (bools refused)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(is_number(c) for c in value):
        raise InputError(f"{label} must be [x, y], two numbers (m), got {describe(value)}")
    if not all(math.isfinite(c) and abs(c) <= MAX_COORDINATE for c in value):
        raise InputError(f"{label} must be finite numbers of at most {MAX_COORDINATE:g} m, got {echo(value)}")
    return float(value[0]), float(value[1])


def check_on_terrain(obstacles, terrain: Terrain) -> None:
    """Refuse an obstacle that lies wholly outside a bounded terrain.

    The contacts stay on the terrain, so the footprint never meets such an obstacle: it is a mistake
    of coordinates (local ones on a DEM in UTM, or the other way round).

    Parameters
    ----------
    obstacles : sequence of Obstacle
        In the terrain's coordinates.
    terrain : Terrain

    Raises
    ------
    InputError
        Naming the first such obstacle, in the file's coordinates, and the terrain's extent.
    """
    if not terrain.bounded():
        return
    (x0, x1), (y0, y1) = terrain.domain
    for k, o in enumerate(obstacles):
        if o.vertices is None:
            (cx, cy), r = o.center, o.radius
            lo, hi = (cx, cy), (cx, cy)
        else:
            v = np.asarray(o.vertices)
            lo, hi, r = v.min(axis=0), v.max(axis=0), 0.0
        gap = math.hypot(max(x0 - hi[0], 0.0, lo[0] - x1), max(y0 - hi[1], 0.0, lo[1] - y1)) - r
        if gap > 0:
            raise InputError(f"obstacle {k + 1} ({o.describe(terrain)}) lies {gap:.4g} m outside the terrain "
                             f"({terrain.describe_domain()}): the platform never meets it there; give its "
                             f"coordinates in the terrain file's numbers, as the start's and the goal's")


def point_text(terrain: Terrain | None = None) -> Callable:
    """``(x, y) -> '(x, y)'`` for a point in the terrain's coordinates, written in its file's
    (:meth:`Terrain.describe_point`); without a terrain, as given."""
    if terrain is None:
        return lambda a, b: f"({a:g}, {b:g})"
    return terrain.describe_point


def check_clear(obstacles, point, what: str, margin: float, tolerance: float = 0.0,
                terrain: Terrain | None = None, label: str = "obstacle") -> None:
    """Refuse an obstacle that P, inside the footprint, cannot keep ``margin`` from anywhere within
    ``tolerance`` of ``point`` (2,) (the distance from a convex set is 1-Lipschitz: within the
    tolerance it is at most the distance plus the tolerance).

    Parameters
    ----------
    obstacles : sequence of Obstacle
    point : array_like, shape (2,), or None
        P at the start or the goal (m, the terrain's coordinates); None: nothing to check.
    what : str
        Its name in the message ('the goal').
    margin, tolerance : float
        ``obstacle_margin`` and the point's tolerance (m).
    terrain : Terrain, optional
        The terrain of the coordinates: the message gives its file's numbers.
    label : str
        What the message calls an obstacle ('obstacle', 'keep-out').

    Raises
    ------
    InputError
        Naming the first obstacle that covers the point.
    """
    if point is None:
        return
    p = np.asarray(point, float)
    for k, o in enumerate(obstacles):
        sd = float(signed_distance(o, p))
        if sd + tolerance < margin:
            where = f"{-sd:.4g} m inside it" if sd < 0 else f"{sd:.4g} m from it"
            end = f" and P end within {tolerance:g} m of it" if tolerance else ""
            raise InputError(f"planning is infeasible: {label} {k + 1} ({o.describe(terrain)}) covers {what} "
                             f"{point_text(terrain)(p[0], p[1])}: {what} is {where}, but the platform footprint "
                             f"must keep obstacle_margin = {margin:g} m from it{end}")


def signed_distance(obstacle: Obstacle, points) -> np.ndarray:
    """Distance of ``points`` (..., 2) from the obstacle (m), negative inside: shape (...)."""
    p = np.asarray(points, float)
    if obstacle.vertices is None:
        return np.linalg.norm(p - np.asarray(obstacle.center), axis=-1) - obstacle.radius
    v = np.asarray(obstacle.vertices)
    e = np.roll(v, -1, axis=0) - v
    rel = p[..., None, :] - v                                           # (..., n, 2)
    s = np.clip(np.einsum("...ni,ni->...n", rel, e) / np.einsum("ni,ni->n", e, e), 0.0, 1.0)
    d = np.linalg.norm(rel - s[..., None] * e, axis=-1).min(axis=-1)
    inside = np.all(e[:, 0] * rel[..., 1] - e[:, 1] * rel[..., 0] >= 0, axis=-1)
    return np.where(inside, -d, d)


def _segment_distance(a, b, c, d) -> np.ndarray:
    """Distance between segments a-b and c-d, each (..., 2): 0 where they cross, else the least of the
    four point-segment distances."""
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    crossing = (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)
    def point_seg(p, q0, q1):
        e = q1 - q0
        t = np.clip(np.einsum("...i,...i->...", p - q0, e) / np.maximum(np.einsum("...i,...i->...", e, e), 1e-300),
                    0.0, 1.0)
        return np.linalg.norm(p - q0 - t[..., None] * e, axis=-1)
    dist = np.minimum.reduce([point_seg(a, c, d), point_seg(b, c, d), point_seg(c, a, b), point_seg(d, a, b)])
    return np.where(crossing, 0.0, dist)


def clearance(obstacle: Obstacle, footprint) -> np.ndarray:
    """Distance between the footprint triangles ``footprint`` (M, W, 2) (the contact points) and the
    obstacle, at each of the M samples (m); 0 where they overlap."""
    f = np.asarray(footprint, float)
    W = f.shape[1]
    edges = [(f[:, i], f[:, (i + 1) % W]) for i in range(W)]
    if obstacle.vertices is None:
        c = np.broadcast_to(np.asarray(obstacle.center), f[:, 0].shape)
        d = np.min([_segment_distance(a, b, c, c) for a, b in edges], axis=0)
        inside = _inside_triangle(f, c)
        return np.where(inside, 0.0, np.maximum(d - obstacle.radius, 0.0))
    v = np.asarray(obstacle.vertices)
    n = len(v)
    d = np.min([_segment_distance(a, b, np.broadcast_to(v[j], a.shape), np.broadcast_to(v[(j + 1) % n], a.shape))
                for a, b in edges for j in range(n)], axis=0)
    overlap = np.any(signed_distance(obstacle, f) <= 0, axis=1) | np.any(
        [_inside_triangle(f, np.broadcast_to(v[j], f[:, 0].shape)) for j in range(n)], axis=0)
    return np.where(overlap, 0.0, d)


def _inside_triangle(f, p) -> np.ndarray:
    """Whether points ``p`` (M, 2) lie in the convex polygons ``f`` (M, W, 2) (either orientation)."""
    W = f.shape[1]
    cr = np.stack([(f[:, (i + 1) % W, 0] - f[:, i, 0]) * (p[:, 1] - f[:, i, 1])
                   - (f[:, (i + 1) % W, 1] - f[:, i, 1]) * (p[:, 0] - f[:, i, 0]) for i in range(W)], 1)
    return np.all(cr >= 0, axis=1) | np.all(cr <= 0, axis=1)
