"""Terrain maps: a hillshade with height contours and a scale bar, and paths drawn over it.

Used by ``wmr terrain show`` and by the path maps of ``wmr simulate`` and ``wmr plan``.
Coordinates are whatever the caller gives (the terrain file's, in metres).
"""
from __future__ import annotations

import math

import numpy as np

from .canvas import new_subplots, title as set_title

__all__ = ["hillshade", "shaded_relief", "terrain_map", "scale_length", "label_file_coordinates"]

#: Margins of :func:`terrain_map`'s 7.5 x 6.5 in figure (fractions); its equal axes are centred in them.
MAP_MARGINS = dict(left=0.13, right=0.95, bottom=0.09, top=0.94)
#: Largest number of grid points drawn along an axis (larger grids are thinned for the picture): about
#: the width of the map's axes in pixels (7.5 in at 110 dpi for a run's map, 130 for ``wmr terrain show``)
MAX_PIXELS = 800


def hillshade(x: np.ndarray, y: np.ndarray, z: np.ndarray, azimuth: float = 315.0,
              altitude: float = 45.0) -> np.ndarray:
    """Lambertian shading of the grid lit from ``azimuth`` (degrees clockwise from north) and ``altitude``.

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
        Heights (m); NaN holes stay NaN.

    Returns
    -------
    ndarray, shape (nx, ny)
        Brightness in [0, 1]: the cosine of the angle between the surface normal and the light.
    """
    hx, hy = np.gradient(z, x, y)
    az, alt = math.radians(azimuth), math.radians(altitude)
    light = np.array([math.sin(az) * math.cos(alt), math.cos(az) * math.cos(alt), math.sin(alt)])
    shade = (-hx * light[0] - hy * light[1] + light[2]) / np.sqrt(1 + hx ** 2 + hy ** 2)
    return np.clip(shade, 0.0, 1.0)


def shaded_relief(x: np.ndarray, y: np.ndarray, z: np.ndarray, tint: float = 0.35) -> np.ndarray:
    """The hillshade in grey under the heights in the ``terrain`` colours at opacity ``tint``, as one image.

    What drawing the two images over each other gives, blended here once: the figure then resamples
    one image instead of two.

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
        Heights (m); NaN holes are transparent, their neighbours unshaded.
    tint : float
        Opacity of the height colours over the grey shade.

    Returns
    -------
    ndarray, shape (nx, ny, 4)
        RGBA in [0, 1].
    """
    from matplotlib import colormaps
    shade = hillshade(x, y, z)
    # beside a hole the slope is unknown: no shade there (white, as the blank shade layer left it)
    shade = np.where(np.isfinite(shade), shade, 1.0)
    ok = np.isfinite(z)
    lo, hi = (np.min(z[ok]), np.max(z[ok])) if ok.any() else (0.0, 1.0)
    level = np.where(ok, (z - lo) / (hi - lo) if hi > lo else 0.0, 0.0)
    rgba = colormaps["terrain"](level)
    rgba[..., :3] = (1 - tint) * shade[..., None] + tint * rgba[..., :3]
    rgba[..., 3] = ok
    return rgba


def scale_length(width: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of about a fifth of ``width`` (m)."""
    target = max(width, 1e-9) / 5
    p = 10.0 ** math.floor(math.log10(target))
    return max(m * p for m in (1, 2, 5) if m * p <= target)


def _thin(x, y, z):
    sx, sy = max(1, math.ceil(len(x) / MAX_PIXELS)), max(1, math.ceil(len(y) / MAX_PIXELS))
    return x[::sx], y[::sy], z[::sx, ::sy]


def terrain_map(x: np.ndarray, y: np.ndarray, z: np.ndarray, *, paths: dict | None = None, title: str = "",
                crs: str | None = None, levels: int = 12):
    """A figure of the terrain seen from above: hillshade, height contours, scale bar, paths.

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
        Heights (m), ``z[i, j]`` at ``(x[i], y[j])``; NaN holes are left blank.
    paths : dict, optional
        ``{label: points (N, 2 or 3)}`` drawn as lines over the map (x, y of each point).
    title : str
    crs : str, optional
        Named in the axis labels.
    levels : int
        Number of contour levels.

    Returns
    -------
    matplotlib.figure.Figure
    """
    x, y, z = _thin(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
    fig, ax = new_subplots(figsize=(7.5, 6.5))
    ext = (x[0], x[-1], y[0], y[-1])
    ax.imshow(shaded_relief(x, y, z).transpose(1, 0, 2), origin="lower", extent=ext, interpolation="bilinear")
    if np.isfinite(z).any() and np.nanmax(z) > np.nanmin(z):
        cs = ax.contour(x, y, z.T, levels=levels, colors="k", linewidths=0.5, alpha=0.7)
        ax.clabel(cs, fontsize=7, fmt="%.4g")
    for label, pts in (paths or {}).items():
        pts = np.asarray(pts, float)
        ax.plot(pts[:, 0], pts[:, 1], lw=1.6, label=label)
    if paths:
        ax.legend(loc="upper right", fontsize=8)
    width = x[-1] - x[0]
    bar = scale_length(width)
    x0, y0 = x[0] + 0.05 * width, y[0] + 0.05 * (y[-1] - y[0])
    ax.plot([x0, x0 + bar], [y0, y0], color="k", lw=4, solid_capstyle="butt")
    ax.text(x0 + bar / 2, y0 + 0.02 * (y[-1] - y[0]), f"{bar:g} m", ha="center", va="bottom", fontsize=9)
    unit = f" (m{', ' + crs if crs else ''})"
    ax.set_xlabel("x" + unit)
    ax.set_ylabel("y" + unit)
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")
    set_title(ax, title)
    # fixed margins, room for 7-digit file coordinates: a tight layout drew the whole map once more
    fig.subplots_adjust(**MAP_MARGINS)
    return fig


def label_file_coordinates(figs: dict, origin) -> None:
    """Label the position axes (``x (m)``, ``y (m)``) of figures drawn in local coordinates with the file's.

    The tick labels read ``x + origin[0]`` and ``y + origin[1]``; the data stay local.  Nothing
    changes for an origin of None or (0, 0) (the file's coordinates are the local ones).

    Parameters
    ----------
    figs : dict of matplotlib Figures
    origin : array_like, shape (2,), or None
        The terrain's origin in the file's coordinates (m).
    """
    if origin is None or not np.any(origin):
        return
    from matplotlib.ticker import FuncFormatter
    ox, oy = float(origin[0]), float(origin[1])
    for fig in figs.values():
        for ax in fig.axes:
            for axis, label, o in ((ax.xaxis, ax.get_xlabel(), ox), (ax.yaxis, ax.get_ylabel(), oy)):
                if label == ("x (m)" if axis is ax.xaxis else "y (m)"):
                    axis.set_major_formatter(FuncFormatter(lambda v, _, o=o: f"{v + o:.10g}"))
