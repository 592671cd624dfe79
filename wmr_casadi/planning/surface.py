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

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import InputError
from ..geometry.dem import DEMTerrain
from ..geometry.terrain import Terrain
from ..grids.closing import close_grid
from ..grids.survey import grid_survey
from ..models.description import VehicleDescription
from ..models.vehicle import Placement, Vehicle

__all__ = ["PlanSurface", "plan_surface", "start_on", "surface_tilt", "SURFACES", "wheel_radius"]

#: ``plan_surface`` values: 'auto' (the closing where the ground is more concave than the closing
#: ball, else the terrain itself), 'closing' (always on a DEM), 'terrain' (never).
SURFACES = ("auto", "closing", "terrain")


@dataclass(frozen=True)
class PlanSurface:
    """The surface a plan is made on, and how far it may be from the truth."""

    kind: str
    """'terrain' (the true terrain) or 'closing'."""
    terrain: Terrain
    """The terrain the collocation uses."""
    radius: Optional[float] = None
    """The closing ball's radius R' (m); None for the terrain itself."""
    bound: float = 0.0
    """Largest rise of a wheel centre on the surface over the true grid (m): the surrogate's error."""
    filled: float = 0.0
    """Largest depth by which the surface lies above the true ground (m)."""
    reason: str = ""
    """Why this surface: the ground's largest concave curvature against the ball's, or as asked."""

    def describe(self) -> str:
        """One line for summaries."""
        if self.kind == "terrain":
            return f"the terrain itself ({self.reason})" if self.reason else "the terrain itself"
        return (f"the terrain as the wheel sees it (closing by a ball of radius {self.radius:.3g} m; wheel "
                f"centres at most {self.bound:.2g} m higher than on the true ground; {self.reason})")


SMOOTHING = 1.25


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
                 margin: float = 0.2) -> PlanSurface:
    """The surface to plan on for a vehicle on ``terrain``.

    Parameters
    ----------
    terrain : Terrain
        The true terrain.  Only a DEM has a closing; any other terrain is planned on as it is.
    description : VehicleDescription
        The vehicle (its largest wheel sets the ball).
    kind : {'auto', 'closing', 'terrain'}
        'auto': the closing where the DEM's largest concave curvature exceeds the ball's ``1 / R'``
        (a second contact can form there), else the terrain; 'closing': the closing on any DEM.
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
    why = f"the ground's largest concave curvature {concave:.3g} 1/m against the ball's {1 / radius:.3g} 1/m"
    if kind == "auto" and concave <= 1.0 / radius:
        return PlanSurface("terrain", terrain, reason=why)
    closed = close_grid(x, y, terrain.z, R, margin)
    h = float(x[1] - x[0])
    z = gaussian_smooth(closed.z, h, float(y[1] - y[0]), SMOOTHING * h)
    surface = DEMTerrain(x, y, z, degree=3, source="the closing of the DEM", origin=np.zeros(2))
    # the closed grid is in the terrain's local coordinates: carry the file's origin and CRS over
    surface.origin = surface.file_origin = terrain.file_origin
    surface.crs = terrain.crs
    return PlanSurface("closing", surface, radius=radius, bound=float(closed.bound), filled=float(closed.max_fill),
                       reason=why)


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
