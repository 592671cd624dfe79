"""The surface a plan is made on: the terrain itself, or the terrain as the wheel sees it.

On rough ground the true contact jumps (a second point of the ground takes over) and near a
conforming contact it sweeps metres per second while the wheel barely moves; collocated dynamics
are then non-smooth or nearly singular in the decision variables, and IPOPT does not converge.
The planner plans instead on the morphological *closing* of the DEM by a ball a little larger than
the wheel (radius ``R' = (1 + margin) R``, ``R`` the wheel's outer radius ``r1 + r2``): troughs
narrower than the wheel are bridged by arcs of radius ``R'``, crests are kept, so every wheel has
one contact that never conforms, and rides no lower than on the true ground
(:mod:`wmr_casadi.grids.closing`; physics notes, section 8).  The closing's error is bounded and
reported: the largest amount by which a wheel centre rides higher on it than on the true grid.

Only the plan uses the surface.  The re-simulation that judges a plan, and any execution, run on
the true terrain with contact transfers.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..errors import InputError
from ..geometry.dem import DEMTerrain
from ..geometry.terrain import Terrain
from ..grids.closing import close_grid, dilate
from ..grids.survey import grid_survey, principal_curvatures
from ..models.description import VehicleDescription
from ..models.vehicle import Placement, Vehicle
from .settings import Goal, PlannerSettings

__all__ = ["PlanSurface", "plan_surface", "start_on", "surface_tilt", "feature_length", "interval_count", "resolve_intervals", "aim_past",
           "SURFACES",
           "wheel_radius"]

#: ``plan_surface`` values: 'auto' (the closing where the ground is more concave than the closing
#: ball, else the terrain itself), 'closing' (always on a DEM), 'terrain' (never).
SURFACES = ("auto", "closing", "terrain")


@dataclass(frozen=True)
class PlanSurface:
    """The surface a plan is made on, and how far its wheel centres may be from the truth's."""

    kind: str
    """'terrain' (the true terrain) or 'closing'."""
    terrain: Terrain
    """The terrain the collocation uses."""
    radius: Optional[float] = None
    """The closing ball's radius R' (m); None for the terrain itself."""
    smoothing: float = 0.0
    """Standard deviation (m) of the Gaussian that rounds the closing's grid-scale kinks."""
    rise: float = 0.0
    """Largest height (m) by which a wheel centre (a ball of the wheel's outer radius) rests higher on
    the surface than on the true grid, over the grid's nodes."""
    drop: float = 0.0
    """Largest height (m) by which it rests lower (the rounding lowers sharp crests a little)."""
    filled: float = 0.0
    """Largest depth by which the surface lies above the true ground (m)."""
    reason: str = ""
    """Why this surface: the ground's largest concave curvature against the wheel's, or as asked."""

    @property
    def bound(self) -> float:
        """Largest difference (m) of a wheel centre's height between the surface and the truth."""
        return max(self.rise, self.drop)

    def describe(self) -> str:
        """One line for summaries."""
        if self.kind == "terrain":
            return f"the terrain itself ({self.reason})" if self.reason else "the terrain itself"
        return (f"the terrain as the wheel sees it (closing by a ball of radius {self.radius:.3g} m, rounded over "
                f"{self.smoothing:.2g} m; wheel centres {1e3 * self.drop:.0f} mm lower to {1e3 * self.rise:.0f} mm "
                f"higher than on the true ground; {self.reason})")


#: The closing's grid-scale kinks (max-plus over a ball's nodes) are rounded by a Gaussian of this
#: many grid steps, so that the spline through it reads no conforming curvature: a convolution with
#: a positive kernel keeps the closing's bound on the concave curvature; crests drop a little
#: (``PlanSurface.drop``).
SMOOTHING = 2.5

#: Where the ground is more concave than ``1 / (CONFORMING R)`` the true contact can jump ('auto'
#: plans on the closing there).
CONFORMING = 1.2

#: The closing margin by default: R' = 2 R.  A ball barely larger than the wheel bridges troughs
#: with arcs that nearly conform, along which the contact sweeps R' / (R' - R) times faster than the
#: wheel moves: the collocation would need very short intervals.
DEFAULT_MARGIN = 1.0


def gaussian_smooth(z: np.ndarray, dx: float, dy: float, sigma: float) -> np.ndarray:
    """``z`` convolved with a Gaussian of standard deviation ``sigma`` (m), edges reflected."""
    out = np.asarray(z, float)
    for axis, step in ((0, dx), (1, dy)):
        r = int(np.ceil(4 * sigma / step))
        k = np.exp(-0.5 * (np.arange(-r, r + 1) * step / sigma) ** 2)
        k /= k.sum()
        pad = [(0, 0), (0, 0)]
        pad[axis] = (r, r)
        zp = np.pad(out, pad, mode="reflect")
        out = np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), axis, zp)
    return out


def wheel_radius(description: VehicleDescription) -> float:
    """The largest outer radius ``r1 + r2`` of the vehicle's wheels (m; a disk's ``r2``)."""
    return max(w.r2 + (w.r1 if w.shape == "torus" else 0.0) for w in description.wheels)


def plan_surface(terrain: Terrain, description: VehicleDescription, kind: str = "auto",
                 margin: float = DEFAULT_MARGIN) -> PlanSurface:
    """The surface to plan on for a vehicle on ``terrain``.

    Parameters
    ----------
    terrain : Terrain
        The true terrain.  Only a DEM has a closing; any other terrain is planned on as it is.
    description : VehicleDescription
        The vehicle (its largest wheel sets the ball).
    kind : {'auto', 'closing', 'terrain'}
        'auto': the closing where the DEM's largest concave curvature (on its grid) exceeds
        ``1 / (1.2 R)`` (a second contact can form there), else the terrain; 'closing': the
        closing on any DEM.
    margin : float
        ``R' = (1 + margin) R``; above 0 so that the closing never conforms to the wheel.

    Returns
    -------
    PlanSurface

    Raises
    ------
    InputError
        For an unknown ``kind``, a ``margin`` that is not positive, or 'closing' on a terrain that
        is not a DEM.
    """
    if kind not in SURFACES:
        raise InputError(f"`plan_surface` must be one of {', '.join(SURFACES)}, got {kind!r}")
    if not (isinstance(margin, (int, float)) and not isinstance(margin, bool) and np.isfinite(margin) and margin > 0):
        raise InputError(f"`closing_margin` must be a number > 0 (the closing ball is (1 + margin) times the "
                         f"wheel's radius), got {margin!r}")
    if kind == "terrain":
        return PlanSurface("terrain", terrain, reason="as asked")
    if not isinstance(terrain, DEMTerrain):
        if kind == "closing":
            raise InputError(f"`plan_surface` = 'closing' needs a DEM terrain, got a {type(terrain).__name__}")
        return PlanSurface("terrain", terrain, reason="not a DEM")
    R = wheel_radius(description)
    radius = (1.0 + margin) * R
    x, y = terrain.x, terrain.y
    concave = grid_survey(x, y, terrain.z)["max_concave"] or 0.0
    why = f"the ground's largest concave curvature {concave:.3g} 1/m, the wheel's {1 / R:.3g} 1/m"
    if kind == "auto" and concave <= 1.0 / (CONFORMING * R):
        return PlanSurface("terrain", terrain, reason=why)
    step = float(max(x[1] - x[0], y[1] - y[0]))
    if kind == "auto" and step >= radius:   # a ball between two nodes cannot bridge anything the grid holds
        return PlanSurface("terrain", terrain, reason=f"the grid's step {step:.3g} m is not below the ball's "
                                                       f"radius {radius:.3g} m")
    closed = close_grid(x, y, terrain.z, R, margin)
    dx, dy = float(x[1] - x[0]), float(y[1] - y[0])
    sigma = SMOOTHING * max(dx, dy)
    z = gaussian_smooth(closed.z, dx, dy, sigma)
    # quintic: the plan's Hessian needs continuous third derivatives of the heights (a cubic's jump at
    # every knot, which IPOPT's Newton steps cycle on)
    surface = DEMTerrain(x, y, z, degree=5, source="the closing of the DEM", origin=np.zeros(2))
    # the closed grid is in the terrain's local coordinates: carry the file's origin and CRS over
    surface.origin = surface.file_origin = terrain.file_origin
    surface.crs = terrain.crs
    # a ball wheel's centre on the surface against the truth's, at every node
    excess = dilate(z, (dx, dy), R) - dilate(terrain.z, (dx, dy), R)
    return PlanSurface("closing", surface, radius=radius, smoothing=sigma, rise=float(max(excess.max(), 0.0)),
                       drop=float(max(-excess.min(), 0.0)), filled=float(np.max(z - terrain.z)), reason=why)


def start_on(model: Vehicle, placement: Placement, truth: Vehicle) -> Placement:
    """The start of a plan on ``model``'s surface for a vehicle placed on the true terrain: P's
    position and heading and every joint but the wheel spins as in ``placement``, the contacts and
    the height where the surface puts them.

    Parameters
    ----------
    model : Vehicle
        On the surface planned on.
    placement : Placement
        On ``truth``'s terrain.
    truth : Vehicle
        On the true terrain.

    Returns
    -------
    Placement
        ``placement`` itself where the model is the true vehicle.
    """
    if model is truth:
        return placement
    lay = truth.layout
    joints = placement.x0[lay.n_contact:]
    given = {name: float(joints[k]) for k, (name, kind, _, _) in enumerate(lay.joints) if kind != "spin"}
    fwd = placement.platform_R[:, 1]
    x, y = truth.terrain.to_file(placement.platform_p[0], placement.platform_p[1])
    return model.place(x, y, float(np.arctan2(fwd[1], fwd[0])), **given)


def surface_tilt(surface: PlanSurface, vehicle: Vehicle) -> float:
    """How much a tilt joint may differ between the surface and the truth through the platform's
    roll (rad): wheel centres up to ``surface.bound`` apart in height across the narrowest pair of
    wheels.  The lean of a wheel on a bridged trough may differ more; the re-simulation judges that."""
    if surface.bound <= 0:
        return 0.0
    mounts = np.array([w.mount for w in vehicle.description.wheels], dtype=float)[:, :2]
    gaps = [np.hypot(*(a - b)) for i, a in enumerate(mounts) for b in mounts[i + 1:]]
    return float(np.arctan2(surface.bound, min(gaps)))


#: Intervals of a planner that is given neither their number nor a start to measure the path from.
DEFAULT_INTERVALS = 40

#: Fewest and most intervals the planner chooses by itself (:func:`interval_count`).
INTERVALS_RANGE = (16, 120)


def feature_length(surface: PlanSurface, description: VehicleDescription) -> float:
    """The longest collocation interval (m of P's path) that resolves the surface: a quarter of the
    wheel's outer radius plus the smallest radius of curvature of the ground (over the DEM's grid,
    at least its spacing), since a wheel's contact crosses a feature of radius ``r`` while its
    centre moves about ``R + r``.  A terrain without a grid has no features: ``inf``."""
    R = wheel_radius(description)
    t = surface.terrain
    if not isinstance(t, DEMTerrain):
        return math.inf
    hx, hy = np.gradient(t.z, t.x, t.y, edge_order=2)
    hxx, hxy = np.gradient(hx, t.x, t.y, edge_order=2)
    hyy = np.gradient(hy, t.y, axis=1, edge_order=2)
    k1, k2 = principal_curvatures(hx, hy, hxx, hxy, hyy)
    kmax = float(max(np.max(np.abs(k1)), np.max(np.abs(k2)), 1e-12))
    step = float(max(t.x[1] - t.x[0], t.y[1] - t.y[0]))
    return (R + max(1.0 / kmax, step)) / 4


def interval_count(surface: PlanSurface, description: VehicleDescription, distance: float) -> int:
    """How many intervals resolve the surface over a path of about ``1.2 distance`` (m), within
    :data:`INTERVALS_RANGE` (:func:`feature_length`)."""
    lo, hi = INTERVALS_RANGE
    return int(min(hi, max(lo, math.ceil(1.2 * distance / feature_length(surface, description)))))


def resolve_intervals(settings: PlannerSettings, surface: PlanSurface, vehicle: Vehicle, goal: Goal,
                      start: Placement | None) -> PlannerSettings:
    """``settings`` with its number of intervals: as given (with a warning where they are too long to
    resolve the surface), else :func:`interval_count` over the distance from ``start`` to ``goal``
    (:data:`DEFAULT_INTERVALS` without a start).

    Parameters
    ----------
    settings : PlannerSettings
    surface : PlanSurface
    vehicle : Vehicle
        On the true terrain.
    goal : Goal
        In the terrain's coordinates.
    start : Placement or None

    Returns
    -------
    PlannerSettings
    """
    if start is None:   # no path to measure
        return settings if settings.intervals is not None else replace(settings, intervals=DEFAULT_INTERVALS)
    P = np.asarray(start.platform_p[:2], float)
    distance = float(np.hypot(goal.x - P[0], goal.y - P[1]))
    longest = feature_length(surface, vehicle.description)
    if settings.intervals is None:
        return replace(settings, intervals=interval_count(surface, vehicle.description, distance))
    length = 1.2 * distance / settings.intervals
    if length > 2 * longest:
        warnings.warn(f"planner `intervals` = {settings.intervals}: intervals of about {length:.2g} m of path "
                      f"do not resolve {surface.describe().split(' (')[0]} (features need at most {longest:.2g} m: "
                      f"about {interval_count(surface, vehicle.description, distance)} intervals, or leave "
                      f"`intervals` out to have them chosen); the solver may not converge", stacklevel=3)
    return settings


def aim_past(aim: Goal, goal: Goal, reached) -> Goal:
    """The next aim of a plan made on a surrogate whose re-simulation ended P at ``reached`` (3,)
    instead of ``goal``: ``aim`` moved by the miss.  Rolling without slip over the true ground
    covers a different arc than over the surrogate (bridged troughs are shorter); that drift is
    smooth in the aim, so the fixed point ``aim + (goal - reached)`` converges in a few re-solves."""
    return replace(aim, x=float(aim.x + goal.x - reached[0]), y=float(aim.y + goal.y - reached[1]))
