"""Keep-out zones derived from the terrain: convex polygons around ground too steep or too concave.

The terrain's slope ``|grad h|`` (dimensionless, the tangent of the slope angle) and its largest
concave principal curvature (1/m, the curvature of :func:`~wmr_casadi.grids.survey.principal_curvatures`
that bends upwards, as ``wmr terrain info`` reports it) are sampled on a grid: a DEM's own nodes, or a
regular grid of ``keepout_spacing`` on any other terrain.  Each sample point stands for its grid cell
(the rectangle half-way to its neighbours).  The cells above a threshold are grouped into
8-connected groups, and each group is covered by convex polygons that contain all of its cells
(conservative): the polygon of a group is the smallest octagon with fixed edge directions (every
45 degrees) around its cells; where that octagon holds a sample point farther than
``keepout_overreach`` from every flagged one (a ring around a mound's flat top, an L-shaped patch),
the group is halved along its longer side and each connected part covered again.  The polygons are
:class:`KeepOut` obstacles, which the planner treats as any other (:mod:`wmr_casadi.planning.obstacles`).

Between sample points the threshold may be crossed unseen: the cover is conservative for the
sampled field, and a finer ``keepout_spacing`` refines it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError, describe, echo, finite_number
from ..geometry.dem import DEMTerrain
from ..geometry.terrain import Terrain
from ..grids.survey import principal_curvatures
from .obstacles import Obstacle, check_clear
from .settings import Limits

__all__ = ["KeepOut", "keepouts_from_terrain", "DEFAULT_SPACING", "MAX_SAMPLES"]

#: Sampling step (m) on terrains without a grid of their own (analytic terrains).
DEFAULT_SPACING = 0.1
#: Most sample points of one derivation (a 2000 x 2000 grid).
MAX_SAMPLES = 4_000_000
#: The polygons' edge directions: the octagon's outward normals, counter-clockwise from +x.
_NORMALS = np.array([(math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)) for k in range(8)])
_WHAT = {"slope": ("avoid_slope_above", "|grad h|", ""),
         "curvature": ("avoid_curvature_above", "concave curvature", " 1/m")}


@dataclass(frozen=True)
class KeepOut(Obstacle):
    """A convex polygon (``vertices``) of ground to keep out of, with why.

    Attributes
    ----------
    reason : str
        'slope' (``|grad h|`` above ``threshold``) or 'curvature' (the concave principal curvature
        above ``threshold``, 1/m).
    threshold : float
        The limit that the sampled ground inside exceeds.
    peak : float
        The largest sampled value inside.
    peak_at : tuple of float
        Where it is, ``(x, y)`` (m, the terrain's coordinates).
    """

    reason: str = "slope"
    threshold: float = 0.0
    peak: float = 0.0
    peak_at: tuple = (0.0, 0.0)

    def mapped(self, to) -> "KeepOut":
        """The same keep-out with every point moved by ``to(x, y) -> (x, y)``, its peak too."""
        return replace(super().mapped(to), peak_at=to(*self.peak_at))

    def describe(self, terrain: Terrain | None = None) -> str:
        """Why and where; with ``terrain``, in its file's coordinates (see :meth:`Obstacle.describe`)."""
        key, name, unit = _WHAT[self.reason]
        at = (f"({self.peak_at[0]:.4g}, {self.peak_at[1]:.4g})" if terrain is None
              else terrain.describe_point(*self.peak_at, fmt=".4g"))
        return (f"{self.reason} keep-out: {name} up to {self.peak:.3g}{unit} at {at}, "
                f"above {key} = {self.threshold:g}{unit}; {super().describe(terrain)}")


def keepouts_from_terrain(terrain: Terrain, avoid_slope_above: float | None = None,
                          avoid_curvature_above: float | None = None, *, keepout_spacing: float | None = None,
                          keepout_overreach: float | None = None,
                          keepout_max_polygons: int = Limits.keepout_max_polygons,
                          region=None, start=None, goal=None, margin: float = 0.0,
                          goal_tolerance: float = 0.0) -> tuple:
    """Convex keep-out polygons around the ground steeper than ``avoid_slope_above`` or more concave
    than ``avoid_curvature_above``.

    Parameters
    ----------
    terrain : Terrain
        Any height field; a :class:`~wmr_casadi.geometry.dem.DEMTerrain` is sampled at its nodes
        (unless ``keepout_spacing`` is given), with the spline's exact derivatives.
    avoid_slope_above : float, optional
        Largest slope ``|grad h|`` (> 0, dimensionless: 0.3 is 16.7 degrees) outside the keep-outs.
    avoid_curvature_above : float, optional
        Largest concave principal curvature (> 0, 1/m) outside the keep-outs; the wheel's
        ``1 / (r1 + r2)`` keeps it where it touches the ground at one point only.
    keepout_spacing : float, optional
        Sampling step (m, > 0); default: a DEM's own grid, else :data:`DEFAULT_SPACING`.
    keepout_overreach : float, optional
        How far (m, > 0) a polygon may reach past the flagged sample points (measured to sample
        points inside it); default three grid steps.  Smaller: more, tighter polygons.
    keepout_max_polygons : int
        Most polygons (>= 1; default that of :class:`~wmr_casadi.planning.settings.Limits`); more is an
        error that says what to change.
    region : ((xmin, xmax), (ymin, ymax)), optional
        Where to sample (m); default the terrain's domain, which must then be bounded.
    start, goal : (x, y), optional
        P at the start and the goal (m, the terrain's local coordinates): a keep-out that covers
        either is an error naming it.
    margin : float
        The footprint's least distance from every obstacle (``obstacle_margin``, m): the start is
        covered when P is nearer a keep-out than this (P lies inside the footprint).
    goal_tolerance : float
        The goal's tolerance (m): the goal is covered when even the point ``goal_tolerance`` from it
        is nearer than ``margin``.

    Returns
    -------
    tuple of KeepOut
        Slope keep-outs first, then curvature ones; empty when neither threshold is given.

    Raises
    ------
    InputTypeError
        A threshold or setting that is not a number, or a terrain that is not a height field.
    InputError
        A threshold or setting out of range, an unbounded terrain without ``region``, too many
        sample points or polygons, or a keep-out that covers the start or the goal.
    """
    limits = {"slope": _positive(avoid_slope_above, "avoid_slope_above", optional=True),
              "curvature": _positive(avoid_curvature_above, "avoid_curvature_above", optional=True)}
    limits = {k: v for k, v in limits.items() if v is not None}
    spacing = _positive(keepout_spacing, "keepout_spacing", optional=True)
    overreach = _positive(keepout_overreach, "keepout_overreach", optional=True)
    if not isinstance(keepout_max_polygons, (int, np.integer)) or isinstance(keepout_max_polygons, bool):
        raise InputTypeError(f"`keepout_max_polygons` must be an integer >= 1, got {describe(keepout_max_polygons)}")
    if keepout_max_polygons < 1:
        raise InputError(f"`keepout_max_polygons` must be an integer >= 1, got {echo(keepout_max_polygons)}")
    if not limits:
        return ()
    keys = " and ".join(f"`{_WHAT[k][0]}`" for k in limits)
    if not isinstance(terrain, Terrain):
        raise InputTypeError(f"{keys} need a terrain with a height field (a Terrain), got {describe(terrain)}")
    x, y = _sample_axes(terrain, region, spacing, keys)
    fields = _fields(terrain, x, y, tuple(limits))
    xlo, xhi = _cell_edges(x)
    ylo, yhi = _cell_edges(y)
    reach = overreach if overreach is not None else 3.0 * max(np.diff(x).max(), np.diff(y).max())
    out = []
    for reason, threshold in limits.items():
        f = fields[reason]
        mask = f > threshold
        near = _dilate(mask, reach, np.diff(x).max(), np.diff(y).max())
        for cells, poly in _cover(mask, near, x, y, (xlo, xhi, ylo, yhi), keepout_max_polygons - len(out),
                                  lambda: _too_many(reason, threshold, keepout_max_polygons, mask, x, y, reach)):
            vals = f[cells[:, 0], cells[:, 1]]
            k = int(np.argmax(vals))
            i, j = cells[k]
            out.append(KeepOut(vertices=poly, reason=reason,
                               threshold=float(threshold), peak=float(vals[k]),
                               peak_at=(float(x[i]), float(y[j]))))
    # messages give the file's coordinates
    check_clear(out, start, "the start", margin, 0.0, terrain, label="keep-out")
    check_clear(out, goal, "the goal", margin, goal_tolerance, terrain, label="keep-out")
    return tuple(out)


def _positive(value, key: str, optional: bool = False):
    if value is None and optional:
        return None
    v = finite_number(value, f"`{key}`")
    if v <= 0:
        raise InputError(f"`{key}` must be > 0, got {echo(value)}")
    return v


def _sample_axes(terrain: Terrain, region, spacing, keys: str) -> tuple:
    """The sample abscissae and ordinates: the DEM's nodes in ``region``, or a regular grid."""
    dom = np.array(terrain.domain, float)
    if region is None:
        if not np.all(np.isfinite(dom)):
            raise InputError(f"{keys} need a bounded terrain to sample (this one spans {terrain.describe_domain()}): "
                             f"give the terrain a domain ([terrain] `domain` = [[xmin, xmax], [ymin, ymax]]) "
                             f"or `region`")
        reg = dom
    else:
        try:
            reg = np.array(region, float)
        except (TypeError, ValueError):
            reg = np.zeros(0)
        if reg.shape != (2, 2) or not np.all(np.isfinite(reg)) or not (reg[0, 0] < reg[0, 1] and reg[1, 0] < reg[1, 1]):
            raise InputError(f"`region` must be ((xmin, xmax), (ymin, ymax)) with min < max, got {describe(region)}")
        reg = np.column_stack([np.maximum(reg[:, 0], dom[:, 0]), np.minimum(reg[:, 1], dom[:, 1])])
        if not (reg[0, 0] < reg[0, 1] and reg[1, 0] < reg[1, 1]):
            raise InputError(f"`region` {describe(region)} does not overlap the terrain ({terrain.describe_domain()})")
    sides = reg[:, 1] - reg[:, 0]
    if spacing is not None and spacing > sides.min() / 3:
        raise InputError(f"`keepout_spacing` = {spacing:g} m is too coarse for the {sides[0]:.4g} x {sides[1]:.4g} m "
                         f"it samples: it must be at most {sides.min() / 3:.4g} m (four points along each side), and "
                         f"finer than the slopes and hollows to keep out of (the default is {DEFAULT_SPACING:g} m, or "
                         f"a DEM's own grid)")
    if spacing is None and isinstance(terrain, DEMTerrain):
        axes = [a[(a >= lo) & (a <= hi)] for a, (lo, hi) in zip((terrain.x, terrain.y), reg)]
    else:
        step = spacing or DEFAULT_SPACING
        axes = [np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / step - 1e-9)) + 1)) for lo, hi in reg]
    n = len(axes[0]) * len(axes[1])
    if n > MAX_SAMPLES:
        raise InputError(f"{keys}: sampling {len(axes[0])} x {len(axes[1])} points is more than {MAX_SAMPLES}; "
                         f"give a coarser `keepout_spacing` (m) or a smaller `region`")
    if min(len(a) for a in axes) < 2:
        raise InputError(f"{keys}: the region {reg.tolist()} holds fewer than 2 grid points along an axis")
    return axes[0], axes[1]


def _fields(terrain: Terrain, x: np.ndarray, y: np.ndarray, which: tuple) -> dict:
    """``slope`` |grad h| and ``curvature`` (the concave principal curvature) at the grid (nx, ny)."""
    if isinstance(terrain, DEMTerrain):
        jet = terrain.jet   # (h, hx, hy, hxx, hxy, hyy) from the spline's derivative B-splines
    else:
        q = ca.SX.sym("q", 2)
        z = terrain.point(q)[2]
        H = ca.hessian(z, q)[0]
        jet = ca.Function("height_jet", [q], [ca.vertcat(z, ca.gradient(z, q), H[0, 0], H[0, 1], H[1, 1])])
    X, Y = np.meshgrid(x, y, indexing="ij")
    q = np.vstack([X.ravel(), Y.ravel()])
    J = np.empty((6, q.shape[1]))
    chunk = 100_000   # a map per chunk: bounded memory for CasADi's work vectors
    for a in range(0, q.shape[1], chunk):
        b = min(a + chunk, q.shape[1])
        J[:, a:b] = np.array(jet.map(b - a)(q[:, a:b]))
    _, hx, hy, hxx, hxy, hyy = (r.reshape(X.shape) for r in J)
    out = {"slope": np.hypot(hx, hy)}
    if "curvature" in which:
        out["curvature"] = principal_curvatures(hx, hy, hxx, hxy, hyy)[0]
    return out


def _cell_edges(a: np.ndarray) -> tuple:
    """Each sample's cell along one axis: half-way to its neighbours, half a step past the ends."""
    mid = 0.5 * (a[1:] + a[:-1])
    return np.r_[a[0] - (mid[0] - a[0]), mid], np.r_[mid, a[-1] + (a[-1] - mid[-1])]


def _dilate(mask: np.ndarray, reach: float, dx: float, dy: float) -> np.ndarray:
    """The grid points within ``reach`` of a flagged one (with the largest steps: never farther)."""
    out = mask.copy()
    na, nb = int(reach // dx), int(reach // dy)
    nx, ny = mask.shape
    for a in range(-min(na, nx - 1), min(na, nx - 1) + 1):  # a shift past the grid reaches no point of it
        for b in range(-min(nb, ny - 1), min(nb, ny - 1) + 1):
            if (a or b) and (a * dx) ** 2 + (b * dy) ** 2 <= reach ** 2:
                src = mask[max(0, -a):nx - max(0, a), max(0, -b):ny - max(0, b)]
                out[max(0, a):nx - max(0, -a), max(0, b):ny - max(0, -b)] |= src
    return out


def _components(mask: np.ndarray) -> list:
    """The 8-connected groups of ``mask``, each an array (n, 2) of indices, in order of their first cell.

    Vectorised union-find: hook each edge's larger root under its smaller, then compress paths.
    """
    if not mask.any():
        return []
    nx, ny = mask.shape
    idx = np.arange(mask.size).reshape(mask.shape)
    pairs = []
    for da, db in ((1, 0), (0, 1), (1, 1), (1, -1)):   # neighbour (i + da, j + db) of (i, j)
        j0, j1 = max(0, -db), ny - max(0, db)
        both = mask[:nx - da, j0:j1] & mask[da:, j0 + db:j1 + db]
        pairs.append((idx[:nx - da, j0:j1][both], idx[da:, j0 + db:j1 + db][both]))
    p = np.concatenate([u for u, _ in pairs])
    q = np.concatenate([v for _, v in pairs])
    parent = np.arange(mask.size)
    while True:
        rp, rq = parent[p], parent[q]
        lo, hi = np.minimum(rp, rq), np.maximum(rp, rq)
        todo = lo != hi
        if not todo.any():
            break
        np.minimum.at(parent, hi[todo], lo[todo])
        while True:   # every entry points at its root again
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    flat = idx[mask]
    roots = parent[flat]
    order = np.argsort(roots, kind="stable")
    _, starts = np.unique(roots[order], return_index=True)
    groups = np.split(flat[order], starts[1:])
    groups.sort(key=lambda g: g[0])
    return [np.column_stack(np.unravel_index(g, mask.shape)) for g in groups]


def _octagon(cells: np.ndarray, xlo, xhi, ylo, yhi) -> tuple:
    """The smallest octagon with the edge normals :data:`_NORMALS` around the cells (n, 2):
    its corners, counter-clockwise, with coincident ones merged (a single cell gives its square)."""
    i, j = cells[:, 0], cells[:, 1]
    nx, ny = _NORMALS[:, 0, None], _NORMALS[:, 1, None]
    h = (np.maximum(nx * xlo[i], nx * xhi[i]) + np.maximum(ny * ylo[j], ny * yhi[j])).max(axis=1)
    verts = []
    for k in range(8):
        m = (k + 1) % 8
        verts.append(np.linalg.solve(np.array([_NORMALS[k], _NORMALS[m]]), np.array([h[k], h[m]])))
    tol = 1e-9 * max(1.0, float(np.abs(verts).max()))
    out = []
    for v in verts:
        if not out or np.abs(v - out[-1]).max() > tol:
            out.append(v)
    if len(out) > 1 and np.abs(out[0] - out[-1]).max() <= tol:
        out.pop()
    return tuple((float(a), float(b)) for a, b in out)


def _inside(vertices: tuple, x: np.ndarray, y: np.ndarray) -> tuple:
    """Indices (I, J) of the grid points in (or on) the convex polygon."""
    v = np.asarray(vertices)
    ia = np.flatnonzero((x >= v[:, 0].min() - 1e-9) & (x <= v[:, 0].max() + 1e-9))
    jb = np.flatnonzero((y >= v[:, 1].min() - 1e-9) & (y <= v[:, 1].max() + 1e-9))
    X, Y = np.meshgrid(x[ia], y[jb], indexing="ij")
    e = np.roll(v, -1, axis=0) - v
    ok = np.ones(X.shape, bool)
    for (ex, ey), (vx, vy) in zip(e, v):
        ok &= ex * (Y - vy) - ey * (X - vx) >= -1e-9 * math.hypot(ex, ey)
    I, J = np.nonzero(ok)
    return ia[I], jb[J]


def _cover(mask, near, x, y, edges, room: int, too_many):
    """Groups of flagged cells (n, 2) and their octagons, which hold no grid point outside ``near``: each
    connected group, halved along its longer side until it does (a single cell always does)."""
    todo = _components(mask)[::-1]
    done = []
    while todo:
        cells = todo.pop()
        poly = _octagon(cells, *edges)
        I, J = _inside(poly, x, y)
        if len(cells) == 1 or near[I, J].all():
            done.append((cells, poly))
            if len(done) > room:
                raise too_many()
            continue
        ext = [edges[1][cells[:, 0]].max() - edges[0][cells[:, 0]].min(),
               edges[3][cells[:, 1]].max() - edges[2][cells[:, 1]].min()]
        spans = [np.ptp(cells[:, 0]), np.ptp(cells[:, 1])]
        axis = int(np.argmax([e if s > 0 else -1.0 for e, s in zip(ext, spans)]))
        cut = cells[:, axis].min() + (spans[axis] + 1) // 2
        parts = []
        for half in (cells[cells[:, axis] < cut], cells[cells[:, axis] >= cut]):
            lo = half.min(axis=0)
            sub = np.zeros(tuple(half.max(axis=0) - lo + 1), bool)
            sub[half[:, 0] - lo[0], half[:, 1] - lo[1]] = True
            parts += [c + lo for c in _components(sub)]
        todo += parts[::-1]
    return done


def _too_many(reason: str, threshold: float, most: int, mask, x, y, reach: float) -> InputError:
    key, name, unit = _WHAT[reason]
    step = max(np.diff(x).max(), np.diff(y).max())
    return InputError(f"`keepout_max_polygons` = {most}: covering the ground where {name} > {key} = "
                      f"{threshold:g}{unit} ({int(mask.sum())} of {mask.size} grid points, step {step:.3g} m) "
                      f"takes more convex polygons; raise `{key}`, let each polygon reach farther past the "
                      f"flagged points (`keepout_overreach`, now {reach:.3g} m), sample more coarsely "
                      f"(`keepout_spacing`), or raise `keepout_max_polygons`")
