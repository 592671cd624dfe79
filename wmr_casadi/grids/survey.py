"""What a height grid holds, for ``wmr terrain info``: extent, resolution, heights, holes, slope, curvature.

Slopes and curvatures come from second-order finite differences on the grid
(``numpy.gradient``), the derivatives the DEM spline matches to O(h^2) at the
grid points.  The curvature is the largest principal curvature of the surface
``(x, y, z(x, y))`` that bends upwards (a trough): where it exceeds the
wheel's ``1 / (r1 + r2)``, a torus of outer radius ``r1 + r2`` touches the
ground at a second point, outside the smooth single-contact theory.
"""
from __future__ import annotations

import numpy as np

__all__ = ["grid_survey", "principal_curvatures"]


def principal_curvatures(hx, hy, hxx, hxy, hyy):
    """Principal curvatures ``(k1, k2)`` (k1 >= k2, 1/m; > 0 bends upwards) of a height field.

    The eigenvalues of the shape operator ``I^-1 II`` of the Monge patch, with
    ``I = [[1 + hx^2, hx hy], [hx hy, 1 + hy^2]]`` and ``II = H / sqrt(1 + hx^2 + hy^2)``.

    Parameters
    ----------
    hx, hy, hxx, hxy, hyy : ndarray, shape (...)
        First and second derivatives of the height.

    Returns
    -------
    k1, k2 : ndarray, shape (...)
    """
    w = 1.0 + hx ** 2 + hy ** 2
    # I^-1 II has trace 2H (mean curvature) and determinant K (Gauss curvature)
    mean = ((1 + hy ** 2) * hxx - 2 * hx * hy * hxy + (1 + hx ** 2) * hyy) / (2 * w ** 1.5)
    gauss = (hxx * hyy - hxy ** 2) / w ** 2
    root = np.sqrt(np.maximum(mean ** 2 - gauss, 0.0))
    return mean + root, mean - root


def grid_survey(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> dict:
    """Facts about a grid ``z[i, j]`` at ``(x[i], y[j])`` that may hold NaN holes.

    Parameters
    ----------
    x : ndarray, shape (nx,)
        Increasing abscissae (m).
    y : ndarray, shape (ny,)
        Increasing ordinates (m).
    z : ndarray, shape (nx, ny)
        Heights (m), NaN for holes.

    Returns
    -------
    dict
        ``shape`` (nx, ny); ``extent`` ((x0, x1), (y0, y1)) m; ``step`` ((dx min, dx max), (dy min, dy max));
        ``z_range`` (min, max) or None; ``holes`` (count); ``first_hole`` (x, y) or None;
        ``max_slope`` (rad) and ``max_slope_at`` (x, y); ``max_concave`` (1/m, the largest
        upward principal curvature, 0 if none) and ``max_concave_at`` (x, y).  Slopes and
        curvatures are None for a grid of fewer than 3 points along an axis.
    """
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
    holes = ~np.isfinite(z)
    out = {"shape": z.shape, "extent": ((float(x[0]), float(x[-1])), (float(y[0]), float(y[-1]))),
           "step": tuple((float(np.diff(a).min()), float(np.diff(a).max())) if len(a) > 1 else (0.0, 0.0)
                         for a in (x, y)),
           "z_range": (float(np.nanmin(z)), float(np.nanmax(z))) if not holes.all() else None,
           "holes": int(holes.sum()), "first_hole": None,
           "max_slope": None, "max_slope_at": None, "max_concave": None, "max_concave_at": None}
    if holes.any():
        i, j = np.argwhere(holes)[0]
        out["first_hole"] = (float(x[i]), float(y[j]))
    if len(x) < 3 or len(y) < 3:
        return out
    hx, hy = np.gradient(z, x, y, edge_order=2)
    hxx, hxy = np.gradient(hx, x, y, edge_order=2)
    hyy = np.gradient(hy, y, axis=1, edge_order=2)
    slope = np.arctan(np.hypot(hx, hy))
    k1, _ = principal_curvatures(hx, hy, hxx, hxy, hyy)
    for key, field in (("max_slope", slope), ("max_concave", k1)):
        if np.all(np.isnan(field)):
            continue
        k = int(np.nanargmax(field))
        i, j = divmod(k, z.shape[1])
        out[key] = max(float(field[i, j]), 0.0)
        out[key + "_at"] = (float(x[i]), float(y[j]))
    return out
