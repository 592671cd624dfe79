"""Terrain (DEM) files: reading height grids in common formats, and writing them.

:func:`read_grid` returns the arrays ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny)
of :class:`~wmr_casadi.terrain.DEMTerrain`, with ``z[i, j]`` the height at
``(x[i], y[j])``, ``x`` and ``y`` strictly increasing, all in metres.  The
format is chosen by the file's extension:

``.npz``
    Arrays ``x``, ``y``, ``z`` as above (:func:`wmr_casadi.terrain.load_dem`).
``.npy``
    The array ``z`` alone, shape (nx, ny), ``z[i, j]`` at ``(x[i], y[j])``;
    the caller gives the axes (``x`` and ``y``, or ``origin`` and ``spacing``).
``.csv`` (comma-separated; blank lines and lines starting with ``#`` are skipped)
    * a *point list*: three columns ``x, y, z``, optionally under a header row
      naming them (in any order); the points must fill a rectilinear grid
      (every distinct x with every distinct y, once), in any row order;
    * a *labelled grid*: the first row is a corner cell that is not a number
      (empty, or a label such as ``y\\x``) followed by the x values; every
      further row is a y value followed by the heights at (x, that y).  The
      x values and y values may run either way (a map's rows usually run
      north to south);
    * a *matrix of heights* when the caller gives the axes: the array ``z``
      as written by ``numpy.savetxt(path, z, delimiter=",")``, line i holding
      the heights at ``x[i]``, column j those at ``y[j]`` (as ``.npy``).
``.asc``
    ESRI ASCII grid: header ``ncols``, ``nrows``, ``xllcorner`` or
    ``xllcenter``, ``yllcorner`` or ``yllcenter``, ``cellsize`` (or ``dx``
    and ``dy``), optional ``NODATA_value``; then ``nrows`` rows of ``ncols``
    heights, the first row the northernmost (largest y), each row running
    west to east.  With ``*corner`` the grid points are the cell centres,
    half a cell inside the corner.
``.tif``, ``.tiff``
    GeoTIFF (by GDAL with rasterio; else by the optional package tifffile:
    ``pip install 'wmr-casadi[geotiff]'``), one band, north-up or south-up: the
    ModelPixelScale ``(sx, sy, sz)`` and ModelTiepoint ``(i, j, k, X, Y, Z)``
    tags give ``X(col) = X + (col - i + o) sx`` and ``Y(row) = Y - (row - j + o) sy``,
    with ``o = 1/2`` for pixel-is-area rasters (GeoTIFF's default) and 0 for
    pixel-is-point (GeoKey GTRasterTypeGeoKey = 2); the GDAL_NODATA tag marks holes.

Any other raster GDAL reads (``.hgt``, ``.img``, ``.vrt``, NetCDF, ...), and
GeoTIFF and ``.asc`` files with a ``.prj`` whenever rasterio is installed, go
through :mod:`wmr_casadi.grids.rasters` (the ``gdal`` extra): GDAL's masks,
scale and offset, CRS units converted to metres, geographic rasters
reprojected, windows read for crops.  Without it the numpy readers refuse
what they cannot be sure of and name the extra.

Units: the file's axes (and the ``x``, ``y``, ``origin``, ``spacing`` that
stand in for them) are in the file's horizontal units, its heights in its
vertical units; ``xy_scale`` and ``z_scale`` convert them to metres (0.3048
for feet).  ``crop`` and ``resample`` are in metres, applied after the scaling,
in this order: scale, crop, check for holes, resample.

:func:`write_grid` writes ``.npz``, ``.asc`` and ``.csv`` (point list) files.
"""
from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, InputTypeError, describe, not_a_file
from ..resources import check_memory
from .rasters import GDAL_HINT, fill_holes as fill, looks_like_degrees, rasterio_module, read_raster
from .splines import check_axis_values, evaluate_spline, fit_memory, fit_spline, regular_axis

__all__ = ["read_grid", "read_dem", "DEMGrid", "write_grid", "resample_grid", "READ_EXTENSIONS", "WRITE_EXTENSIONS"]

READ_EXTENSIONS = (".npz", ".npy", ".csv", ".asc", ".tif", ".tiff")
WRITE_EXTENSIONS = (".npz", ".asc", ".csv")
GEOTIFF_HINT = "pip install 'wmr-casadi[geotiff]'"
_GRID_HINT = ("resample them onto a regular grid first (for example with scipy.interpolate.griddata, "
              "or a GIS tool such as gdal_grid)")


# ---------------------------------------------------------------------------
# argument checks
# ---------------------------------------------------------------------------

def _positive(value, name: str) -> float:
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"`{name}` must be a number, got {describe(value)}")
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"`{name}` must be a finite number > 0, got {value!r}")
    return float(value)


def _pair(value, name: str, positive: bool = True) -> np.ndarray:
    """A number (used for both axes) or a pair ``(for x, for y)``."""
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.shape != (2,) or arr.dtype.kind not in "iuf":
            raise InputError(f"`{name}` must be a number or a pair of numbers (x, y), got {describe(value)}")
        arr = arr.astype(float)
        if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
            raise InputError(f"`{name}` must be finite{' and > 0' if positive else ''}, got {list(arr)}")
        return arr
    v = _positive(value, name) if positive else float(value)
    return np.array([v, v])


def _range(value, name: str) -> tuple[float, float]:
    arr = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None or arr.shape != (2,) or arr.dtype.kind not in "iuf" or not np.all(np.isfinite(arr)) \
            or not arr[0] < arr[1]:
        raise InputError(f"`{name}` must be a range (min, max) of finite numbers with min < max, "
                         f"got {describe(value)}")
    return float(arr[0]), float(arr[1])


def _user_axis(value, name: str) -> np.ndarray:
    arr = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None or arr.ndim != 1 or arr.dtype.kind not in "iuf":
        raise InputError(f"`{name}` must be a 1-D array of numbers, got {describe(value)}")
    return arr.astype(float)


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------

def read_grid(path: str | Path, *, x=None, y=None, origin=None, spacing=None, crop=None, resample=None,
              z_scale: float = 1.0, xy_scale: float | None = None, band=None, crs: str | None = None,
              fill_holes: bool = False):
    """Read a height grid from a DEM file of any supported format (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The file; its extension (one of ``.npz, .npy, .csv, .asc, .tif, .tiff``)
        selects the format; a file with another extension is read as ``.npz``
        if it is one, else as a raster by GDAL (``.hgt``, ``.img``, ``.vrt``, ...;
        needs rasterio: ``pip install 'wmr-casadi[gdal]'``).  With rasterio
        installed, ``.asc`` and GeoTIFF files are read by GDAL too.
    x : array_like, shape (nx,), optional
        Grid abscissae, in the file's units, for a ``.npy`` file or a CSV
        matrix of heights; with ``y``.  Excludes ``origin``/``spacing``.
    y : array_like, shape (ny,), optional
        Grid ordinates, likewise.
    origin : array_like, shape (2,), optional
        ``(x0, y0)``: the position of ``z[0, 0]``, in the file's units; with
        ``spacing`` it gives ``x = x0 + dx * arange(nx)``, ``y = y0 + dy * arange(ny)``.
    spacing : float or array_like, shape (2,), optional
        ``dx = dy`` or ``(dx, dy)``, > 0, in the file's units.
    crop : tuple, optional
        ``((xmin, xmax), (ymin, ymax))`` in metres, in the file's coordinates
        (after ``xy_scale`` or the CRS's unit; for a reprojected raster in the
        target CRS): keep the grid points inside (bounds included; either range
        may be None for no limit).  A raster read by GDAL reads only the window
        that holds the crop.
    resample : float or array_like, shape (2,), optional
        A new spacing ``d`` or ``(dx, dy)`` in metres: the grid
        ``x[0] + dx * k <= x[-1]`` (likewise y), heights from the bicubic
        not-a-knot spline of the (cropped) data, the same spline as
        :class:`~wmr_casadi.terrain.DEMTerrain` of degree 3.
    z_scale : float
        Factor from the file's height unit to metres, > 0.
    xy_scale : float, optional
        Factor from the file's horizontal unit to metres, > 0 (1 by default);
        not for a raster whose CRS gives its unit.
    band : int or str, optional
        Raster band (1-based number, or GDAL's band name); band 1 by default.
    crs : str, optional
        A projected CRS such as ``"EPSG:32632"`` to reproject a raster into; a
        geographic raster (degrees) goes to the UTM zone of its centre by
        default (a warning names the resolution chosen).
    fill_holes : bool
        Fill holes (NaN, NODATA, masked cells) by GDAL's FillNodata, with a
        warning naming how many cells, instead of refusing them.

    Returns
    -------
    x : ndarray, shape (nx,)
        Strictly increasing abscissae (m).
    y : ndarray, shape (ny,)
        Strictly increasing ordinates (m).
    z : ndarray, shape (nx, ny)
        Finite heights (m), ``z[i, j]`` at ``(x[i], y[j])``.

    Raises
    ------
    InputError
        Unknown extension, unreadable or empty file, non-numeric cells, wrong
        column counts, points not on a regular grid, holes (NaN or NODATA
        cells), bad options.  Messages name the file and, where it applies,
        the line.
    """
    g = read_dem(path, x=x, y=y, origin=origin, spacing=spacing, crop=crop, resample=resample,
                 z_scale=z_scale, xy_scale=xy_scale, band=band, crs=crs, fill_holes=fill_holes)
    return g.x, g.y, g.z


@dataclass(frozen=True)
class DEMGrid:
    """A height grid read from a file, with where it came from.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Strictly increasing abscissae (m), in the file's coordinates.
    y : ndarray, shape (ny,)
        Strictly increasing ordinates (m).
    z : ndarray, shape (nx, ny)
        Finite heights (m).
    crs : str or None
        The CRS of ``x``, ``y`` (``"EPSG:32632"`` or WKT), None if the file has none (metres assumed).
    driver : str
        ``"numpy"`` for the numpy readers, else GDAL's driver name (``"GTiff"``, ``"SRTMHGT"``, ...).
    filled : int
        Holes filled (``fill_holes``).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    crs: str | None = None
    driver: str = "numpy"
    filled: int = 0


def read_dem(path: str | Path, *, x=None, y=None, origin=None, spacing=None, crop=None, resample=None,
             z_scale: float = 1.0, xy_scale: float | None = None, band=None, crs: str | None = None,
             fill_holes: bool = False, keep_holes: bool = False) -> DEMGrid:
    """:func:`read_grid`, returning the grid with its CRS and driver (:class:`DEMGrid`).

    With ``keep_holes`` the holes are returned as NaN instead of refused (no
    ``resample`` then): for surveys of a file (``wmr terrain info``).
    """
    path = Path(path)
    src = f"DEM file {str(path)!r}"
    ext = path.suffix.lower()
    if not path.is_file():
        raise not_a_file(path, src)
    z_scale = _positive(z_scale, "z_scale")
    xy_given = None if xy_scale is None else _positive(xy_scale, "xy_scale")
    xy_scale = 1.0 if xy_given is None else xy_given
    if not isinstance(fill_holes, (bool, np.bool_)):
        raise InputTypeError(f"`fill_holes` must be true or false, got {describe(fill_holes)}")
    crop = _crop_arg(crop)
    step = None if resample is None else _pair(resample, "resample")
    axes = _axes_arg(x, y, origin, spacing)
    # rasterio only where a raster may need it: importing it takes a quarter of a second
    if ext not in READ_EXTENSIONS:  # read as .npz, as before other formats were known, else by GDAL
        try:
            load_dem(path)
            ext = ".npz"
        except InputError:
            if rasterio_module() is None:
                raise InputError(f"{src}: unknown extension {path.suffix!r} (allowed: {', '.join(READ_EXTENSIONS)}), "
                                 f"and not a readable .npz file either; every raster format GDAL reads (.hgt, "
                                 f".img, .vrt, .nc, ...) needs rasterio: {GDAL_HINT}") from None
            ext = "gdal"
    raster = ext in (".asc", ".tif", ".tiff", "gdal")
    # an .asc without a CRS file is parsed here (exact line numbers in errors); with one, GDAL reads its CRS
    gdal = raster and (ext != ".asc" or path.with_suffix(".prj").is_file()) and rasterio_module() is not None
    if axes is not None and ext not in (".npy", ".csv"):
        raise InputError(f"{src}: a {ext if ext != 'gdal' else 'raster'} file holds its own axes; `x`, `y`, "
                         f"`origin` and `spacing` apply only to .npy files and CSV matrices of heights")
    for key, val in (("band", band), ("crs", crs)):
        if val is not None and not raster:
            raise InputError(f"{src}: `{key}` applies only to raster files (.asc, GeoTIFF, any GDAL format), "
                             f"not to {ext}")
    meta = {}
    if gdal:
        try:
            r = read_raster(path, band=band, crop=crop, crs=crs, xy_scale=xy_given, fill=fill_holes,
                            keep_holes=keep_holes)
        except InputError as exc:
            if ext in (".tif", ".tiff") and "GDAL cannot open" in str(exc):
                raise InputError(f"{src}: not a readable TIFF file ({exc})") from None
            if ext == "gdal" and "GDAL cannot open" in str(exc):
                raise InputError(f"{src}: unknown extension {path.suffix!r} (allowed: {', '.join(READ_EXTENSIONS)}, "
                                 f"or any raster GDAL reads), and not a readable .npz file either, nor a raster: "
                                 f"{str(exc)[len(src) + 2:]}") from None
            raise
        gx, gy, gz = r.x, r.y, r.z
        meta = dict(crs=r.crs, driver=r.driver, filled=r.filled)
        if xy_given is None:
            _warn_degrees(gx, gy, src, r.crs)
        xy_scale = 1.0  # read_raster applied it
    elif raster:
        for key, val in (("band", band), ("crs", crs)):
            if val is not None:
                raise InputError(f"{src}: `{key}` needs rasterio (GDAL): {GDAL_HINT}"
                                 if rasterio_module() is None else f"{src}: `{key}` needs a CRS file "
                                 f"{path.with_suffix('.prj').name!r} next to it (an .asc has none)")
        gx, gy, gz = _read_asc(path, src) if ext == ".asc" else _read_geotiff(path, src)
        if xy_given is None:
            _warn_degrees(gx, gy, src, None)
    elif ext == ".npz":
        gx, gy, gz = load_dem(path)
    elif ext == ".npy":
        gx, gy, gz = _read_npy(path, src, axes)
    else:
        gx, gy, gz = _read_csv(path, src, axes)
    gx, gy, gz = _as_grid(gx, gy, gz, src)
    gx, gy, gz = gx * xy_scale, gy * xy_scale, gz * z_scale
    if crop is not None:
        gx, gy, gz = _crop(gx, gy, gz, crop, src)
    if fill_holes and not np.all(np.isfinite(gz)):
        gz, n = fill(gz, src)
        meta["filled"] = meta.get("filled", 0) + n
    if keep_holes:
        return DEMGrid(gx, gy, gz, **meta)
    _check_holes(gx, gy, gz, str(path))  # worded as DEMTerrain's own check, "<file>: `z` must be finite"
    if step is not None:
        gx, gy, gz = resample_grid(gx, gy, gz, step, source=src)
    return DEMGrid(gx, gy, gz, **meta)


def _warn_degrees(x, y, src: str, crs) -> None:
    if crs is None and looks_like_degrees(x, y):
        warnings.warn(f"{src}: has no CRS and its corners look like degrees (x in [{x[0]:.8g}, {x[-1]:.8g}], "
                      f"y in [{y[0]:.8g}, {y[-1]:.8g}], cells of {abs(x[1] - x[0]) if len(x) > 1 else 0:.3g}); "
                      f"they are taken as metres.  If they are longitude and latitude, give the file its CRS "
                      f"(a .prj file next to it, e.g. `gdalsrsinfo -o wkt EPSG:4326 > FILE.prj`) and read it "
                      f"with rasterio ({GDAL_HINT}), which reprojects it to metres", stacklevel=4)


def resample_grid(x, y, z, spacing, *, source: str = "DEM"):
    """Resample a grid to a new spacing with the bicubic not-a-knot spline through it.

    The spline is the one of ``DEMTerrain(x, y, z, degree=3)``; a bicubic
    polynomial is reproduced exactly (up to round-off).

    Parameters
    ----------
    x : array_like, shape (nx,)
        Strictly increasing abscissae, ``nx >= 4``.
    y : array_like, shape (ny,)
        Strictly increasing ordinates, ``ny >= 4``.
    z : array_like, shape (nx, ny)
        Finite heights.
    spacing : float or array_like, shape (2,)
        New spacing ``d`` or ``(dx, dy)``, > 0.
    source : str
        Name of the data for error messages.

    Returns
    -------
    xn : ndarray, shape (mx,)
        ``x[0] + dx * arange(mx)``, the last point at most ``x[-1]``.
    yn : ndarray, shape (my,)
        Likewise for y.
    zn : ndarray, shape (mx, my)
        The spline's heights there.
    """
    d = _pair(spacing, "resample")
    x, y, z = _as_grid(x, y, z, source)
    for name, a in (("x", x), ("y", y)):
        if len(a) < 4:
            raise InputError(f"{source}: resampling needs at least 4 grid points along {name} "
                             f"(a cubic spline), got {len(a)}")
    xn, yn = regular_axis(x[0], x[-1], d[0]), regular_axis(y[0], y[-1], d[1])
    for name, a, dd in (("x", xn, d[0]), ("y", yn, d[1])):
        if len(a) > 20000:
            raise InputError(f"{source}: `resample` = {dd:g} m gives {len(a)} points along {name}; "
                             f"the limit is 20000")
    mx, my, nx, ny = len(xn), len(yn), len(x), len(y)
    # the new grid, the evaluation's dense bases and their product, on top of the fit
    need = fit_memory(nx, ny) + 8.0 * (4 * mx * nx + 4 * my * ny + mx * ny + 2 * mx * my)
    check_memory(need, f"{source}: resampling the {nx} x {ny} grid to {mx} x {my} points ({d[0]:g} x {d[1]:g} m)",
                 "resample coarser, or crop the grid first (`crop_x`, `crop_y`)")
    C, knots = fit_spline(x, y, z, 3, source=source)
    return xn, yn, evaluate_spline(C, knots, 3, xn, yn)


def write_grid(path: str | Path, x, y, z) -> Path:
    """Write a height grid; the extension selects the format.

    ``.npz``: arrays x, y, z.  ``.asc``: ESRI ASCII grid with ``xllcenter``,
    ``yllcenter`` (needs a uniform spacing, equal along x and y).  ``.csv``:
    a point list with the header ``x,y,z``, y varying fastest.  Numbers are
    written with 17 significant digits, so that reading gives the same values.

    Parameters
    ----------
    path : str or Path
        Output file (``.npz``, ``.asc`` or ``.csv``); its folder is created.
    x : array_like, shape (nx,)
        Strictly increasing abscissae (m).
    y : array_like, shape (ny,)
        Strictly increasing ordinates (m).
    z : array_like, shape (nx, ny)
        Heights (m), ``z[i, j]`` at ``(x[i], y[j])``.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in WRITE_EXTENSIONS:
        raise InputError(f"cannot write terrain file {str(path)!r}: unknown extension {path.suffix!r}; "
                         f"allowed: {', '.join(WRITE_EXTENSIONS)}")
    x, y, z = _as_grid(x, y, z, f"terrain for {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if ext == ".npz":
        np.savez(path, x=x, y=y, z=z)
    elif ext == ".csv":
        X, Y = np.meshgrid(x, y, indexing="ij")
        np.savetxt(path, np.c_[X.ravel(), Y.ravel(), z.ravel()], delimiter=",", fmt="%.17g",
                   header="x,y,z", comments="")
    else:
        d = np.r_[np.diff(x), np.diff(y)]
        cell = float((x[-1] - x[0]) / (len(x) - 1)) if len(x) > 1 else float(np.mean(d))
        if np.max(np.abs(d - cell)) > 1e-9 * max(cell, np.max(np.abs(np.r_[x, y]))):
            raise InputError(f"cannot write {str(path)!r}: an ESRI ASCII grid needs one uniform spacing along "
                             f"x and y, got steps from {d.min():g} to {d.max():g} m")
        head = (f"ncols {len(x)}\nnrows {len(y)}\nxllcenter {x[0]:.17g}\nyllcenter {y[0]:.17g}\n"
                f"cellsize {cell:.17g}\n")
        with open(path, "w") as fh:
            fh.write(head)
            np.savetxt(fh, z[:, ::-1].T, fmt="%.17g")  # first row = largest y (north)
    return path


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def _crop_arg(crop):
    if crop is None:
        return None
    if not isinstance(crop, (list, tuple)) or len(crop) != 2:
        raise InputError(f"`crop` must be ((xmin, xmax), (ymin, ymax)), got {describe(crop)}")
    return tuple(None if r is None else _range(r, f"crop[{k}]") for k, r in enumerate(crop))


def _axes_arg(x, y, origin, spacing):
    """``None`` or ``('xy', x, y)`` or ``('origin', (x0, y0), (dx, dy))``."""
    if (x is None) != (y is None):
        raise InputError("give both `x` and `y` (grid axes), or neither")
    if (origin is None) != (spacing is None):
        raise InputError("give both `origin` and `spacing` (grid axes), or neither")
    if x is not None and origin is not None:
        raise InputError("give the grid axes either as `x` and `y` or as `origin` and `spacing`, not both")
    if x is not None:
        return ("xy", _user_axis(x, "x"), _user_axis(y, "y"))
    if origin is not None:
        if not isinstance(origin, (list, tuple, np.ndarray)):
            raise InputError(f"`origin` must be a pair of numbers (x0, y0), got {describe(origin)}")
        return ("origin", _pair(origin, "origin", positive=False), _pair(spacing, "spacing"))
    return None


def _axes_for(axes, shape, src: str):
    if axes[0] == "xy":
        _, x, y = axes
        if (len(x), len(y)) != shape:
            raise InputError(f"{src}: the heights have shape {shape} but len(x), len(y) = {len(x)}, {len(y)}; "
                             f"z[i, j] is the height at (x[i], y[j])")
        return x, y
    _, (x0, y0), (dx, dy) = axes
    return x0 + dx * np.arange(shape[0]), y0 + dy * np.arange(shape[1])


def _as_grid(x, y, z, src: str):
    x, y, z = np.asarray(x), np.asarray(y), np.asarray(z)
    for name, a in (("x", x), ("y", y), ("z", z)):
        if a.dtype.kind not in "iuf":
            raise InputTypeError(f"{src}: `{name}` must hold numbers, got dtype {a.dtype}")
    x, y, z = x.astype(float), y.astype(float), z.astype(float)
    if x.ndim != 1 or y.ndim != 1:
        raise InputError(f"{src}: `x` and `y` must be one-dimensional, got shapes {x.shape}, {y.shape}")
    if z.shape != (len(x), len(y)):
        raise InputError(f"{src}: `z` must have shape (len(x), len(y)) = ({len(x)}, {len(y)}), got {z.shape}")
    if z.size == 0:
        raise InputError(f"{src}: the grid is empty")
    check_axis_values(x, "x", src)
    check_axis_values(y, "y", src)
    return x, y, z


def _increasing(x, y, z):
    """Flip axes that run downwards (map rows north to south) so that both increase."""
    if len(x) > 1 and x[1] < x[0]:
        x, z = x[::-1], z[::-1, :]
    if len(y) > 1 and y[1] < y[0]:
        y, z = y[::-1], z[:, ::-1]
    return x, y, z


def _crop(x, y, z, crop, src):
    keep = []
    for name, a, r, k in (("x", x, crop[0], 0), ("y", y, crop[1], 1)):
        if r is None:
            keep.append(np.ones(len(a), bool))
            continue
        tol = 1e-9 * max(1.0, abs(r[0]), abs(r[1]))
        m = (a >= r[0] - tol) & (a <= r[1] + tol)
        if m.sum() < 2:
            raise InputError(f"{src}: `crop[{k}]` = ({r[0]:g}, {r[1]:g}) keeps {int(m.sum())} grid point(s) along "
                             f"{name}; the data covers {name} in [{a[0]:g}, {a[-1]:g}]")
        keep.append(m)
    return x[keep[0]], y[keep[1]], z[np.ix_(keep[0], keep[1])]


def _check_holes(x, y, z, src):
    bad = np.argwhere(~np.isfinite(z))
    if len(bad):
        i, j = bad[0]
        raise InputError(f"{src}: `z` must be finite, but {len(bad)} grid cell(s) have no height (NaN or "
                         f"NODATA), the first at "
                         f"index (i, j) = ({i}, {j}), (x, y) = ({x[i]:.10g}, {y[j]:.10g}); fill the holes "
                         f"first (for example by interpolation in a GIS tool) or `crop` them away")


# ---------------------------------------------------------------------------
# formats
# ---------------------------------------------------------------------------

def _read_npy(path: Path, src: str, axes):
    if axes is None:
        raise InputError(f"{src}: a .npy file holds only the heights z (nx, ny); give its axes as `origin` "
                         f"and `spacing` (scenario keys too) or as arrays `x` and `y`")
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError, OSError, ... for bad files
        raise InputError(f"{src}: not a readable .npy file: {exc}") from None
    if not isinstance(z, np.ndarray) or z.ndim != 2:
        raise InputError(f"{src}: must hold one 2-D array z (nx, ny), got "
                         f"{'an archive' if not isinstance(z, np.ndarray) else f'shape {z.shape}'}")
    x, y = _axes_for(axes, z.shape, src)
    return x, y, z


def _text_lines(path: Path, src: str):
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise InputError(f"{src}: not a text file") from None
    return text.splitlines()


def _num(cell: str, src: str, lineno: int, col: int) -> float:
    try:
        return float(cell)
    except ValueError:
        what = "an empty cell" if not cell.strip() else f"{cell.strip()!r} is not a number"
        raise InputError(f"{src}: line {lineno}, column {col}: {what}") from None


def _is_num(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def _read_csv(path: Path, src: str, axes):
    rows = [(k + 1, [c.strip() for c in cells]) for k, cells in
            enumerate(csv.reader(_text_lines(path, src)))
            if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#")]
    if not rows:
        raise InputError(f"{src}: empty file (no data rows)")
    line0, first = rows[0]
    numeric = [_is_num(c) for c in first]
    if axes is not None:
        if not all(numeric):
            raise InputError(f"{src}: line {line0} is not all numbers; a CSV matrix of heights (with axes "
                             f"given by `origin`/`spacing` or `x`/`y`) has no header")
        z = _matrix(rows, src, len(first), "the first row")
        x, y = _axes_for(axes, z.shape, src)
        return x, y, z
    if not any(numeric):
        names = [c.lower() for c in first]
        if sorted(names) != ["x", "y", "z"]:
            raise InputError(f"{src}: line {line0}: header {first}; a point list has the header x, y, z "
                             f"(any order), a labelled grid starts with a corner cell and the x values")
        order = [names.index(n) for n in ("x", "y", "z")]
        return _point_list(rows[1:], src, order)
    if not numeric[0] and all(numeric[1:]):
        return _labelled_grid(rows, src)
    if not all(numeric):
        col = numeric.index(False)
        _num(first[col], src, line0, col + 1)
    if len(first) == 3:
        return _point_list(rows, src, [0, 1, 2])
    raise InputError(f"{src}: {len(first)} columns of numbers and no axes; a CSV terrain is a point list "
                     f"(3 columns x, y, z), a labelled grid (first row: a corner cell such as 'y\\x', then "
                     f"the x values; each further row: its y value, then the heights), or a matrix of "
                     f"heights with the axes given (`origin` and `spacing`, or `x` and `y`)")


def _matrix(rows, src: str, ncols: int, ref: str) -> np.ndarray:
    out = np.empty((len(rows), ncols))
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != ncols:
            raise InputError(f"{src}: line {lineno} has {len(cells)} columns; {ref} has {ncols}")
        out[r] = [_num(c, src, lineno, k + 1) for k, c in enumerate(cells)]
    return out


def _labelled_grid(rows, src: str):
    line0, first = rows[0]
    if len(rows) < 2:
        raise InputError(f"{src}: a labelled grid needs rows of heights below its header line {line0}")
    x = np.array([_num(c, src, line0, k + 2) for k, c in enumerate(first[1:])])
    body = _matrix(rows[1:], src, len(first), f"the header (line {line0})")
    y, zt = body[:, 0], body[:, 1:]
    for name, a, where in (("x", x, f"line {line0}"), ("y", y, "column 1")):
        d = np.diff(a)
        if len(a) > 1 and not (np.all(d > 0) or np.all(d < 0)):
            raise InputError(f"{src}: the {name} values ({where}) must be strictly increasing or strictly "
                             f"decreasing, got {a.tolist()[:8]}{' ...' if len(a) > 8 else ''}")
    return _increasing(x, y, zt.T)


def _cluster(v: np.ndarray):
    """Distinct values of ``v`` up to round-off, and the index of each entry's value."""
    order = np.argsort(v, kind="stable")
    s = v[order]
    tol = 1e-9 * max(1.0, float(np.max(np.abs(s))))
    new = np.r_[True, np.diff(s) > tol]
    label_sorted = np.cumsum(new) - 1
    labels = np.empty(len(v), int)
    labels[order] = label_sorted
    centres = np.bincount(label_sorted, weights=s) / np.bincount(label_sorted)
    return centres, labels


def _point_list(rows, src: str, order):
    if not rows:
        raise InputError(f"{src}: a point list needs rows x, y, z below its header; found none")
    pts = np.empty((len(rows), 3))
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != 3:
            raise InputError(f"{src}: line {lineno} has {len(cells)} columns; a point list needs 3 columns "
                             f"x, y, z")
        pts[r] = [_num(cells[k], src, lineno, k + 1) for k in order]
    lines = np.array([ln for ln, _ in rows])
    for k, name in ((0, "x"), (1, "y")):
        bad = ~np.isfinite(pts[:, k])
        if bad.any():
            raise InputError(f"{src}: line {lines[bad][0]}: {name} = {pts[bad][0, k]!r} is not a finite number")
    xs, ix = _cluster(pts[:, 0])
    ys, iy = _cluster(pts[:, 1])
    if len(xs) * len(ys) > 2 * len(pts):  # checked first: scattered points would make a huge grid
        raise InputError(f"{src}: the points are not on a regular grid: {len(pts)} points have {len(xs)} "
                         f"distinct x and {len(ys)} distinct y values (a grid would need {len(xs) * len(ys)} "
                         f"points); {_GRID_HINT}")
    cell = ix * len(ys) + iy
    counts = np.bincount(cell, minlength=len(xs) * len(ys))
    if np.any(counts > 1):
        c = int(np.argmax(counts > 1))
        dup = lines[cell == c][:2]
        raise InputError(f"{src}: the point (x, y) = ({xs[c // len(ys)]:.10g}, {ys[c % len(ys)]:.10g}) appears "
                         f"more than once (lines {dup[0]} and {dup[1]})")
    empty = int(np.sum(counts == 0))
    z = np.full((len(xs), len(ys)), np.nan)
    z[ix, iy] = pts[:, 2]
    if empty:  # a grid with missing points: name the first hole
        i, j = divmod(int(np.argmax(counts == 0)), len(ys))
        raise InputError(f"{src}: the points lie on a {len(xs)} x {len(ys)} grid but {empty} grid point(s) are "
                         f"missing, the first at (x, y) = ({xs[i]:.10g}, {ys[j]:.10g}); fill the holes or "
                         f"{_GRID_HINT}")
    return xs, ys, z


_ASC_KEYS = ("ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize", "dx", "dy",
             "nodata_value")


def _read_asc(path: Path, src: str):
    lines = _text_lines(path, src)
    head, k = {}, 0
    while k < len(lines):
        parts = lines[k].split()
        if not parts:
            k += 1
            continue
        key = parts[0].lower()
        if key not in _ASC_KEYS and _is_num(parts[0]):  # a data row, even one starting with nan or inf
            break
        if key not in _ASC_KEYS:
            raise InputError(f"{src}: line {k + 1}: unknown header key {parts[0]!r}; allowed: ncols, nrows, "
                             f"xllcorner or xllcenter, yllcorner or yllcenter, cellsize (or dx and dy), "
                             f"NODATA_value")
        if len(parts) != 2:
            raise InputError(f"{src}: line {k + 1}: a header line is 'key value', got {lines[k].strip()!r}")
        head[key] = (_num(parts[1], src, k + 1, 2), k + 1)
        k += 1
    if not head and k >= len(lines):
        raise InputError(f"{src}: empty file")

    def need(*keys):
        got = [kk for kk in keys if kk in head]
        if len(got) != 1:
            raise InputError(f"{src}: the header needs {' or '.join(keys)} (exactly one), "
                             f"found {got or 'none'}")
        return got[0], head[got[0]][0]

    ncols_v, nrows_v = need("ncols")[1], need("nrows")[1]
    for name, v in (("ncols", ncols_v), ("nrows", nrows_v)):
        if v != int(v) or v < 1:
            raise InputError(f"{src}: `{name}` must be a positive integer, got {v:g}")
    ncols, nrows = int(ncols_v), int(nrows_v)
    xkey, x0 = need("xllcorner", "xllcenter")
    ykey, y0 = need("yllcorner", "yllcenter")
    if "cellsize" in head:
        if "dx" in head or "dy" in head:
            raise InputError(f"{src}: the header has both cellsize and dx/dy; give one")
        dx = dy = head["cellsize"][0]
    else:
        dx, dy = need("dx", "cellsize")[1], need("dy", "cellsize")[1]
    if not (dx > 0 and dy > 0 and math.isfinite(dx) and math.isfinite(dy)):
        raise InputError(f"{src}: the cell size must be > 0, got {dx:g}, {dy:g}")
    try:  # one C parse of the whole body; the line-by-line pass below only names what is wrong
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)  # numpy's way of saying "stopped early"
            values = np.fromstring("\n".join(lines[k:]), dtype=float, sep=" ")
    except (ValueError, DeprecationWarning):
        values = None
    if values is None or len(values) != ncols * nrows:
        values, starts = [], []
        for lineno in range(k, len(lines)):
            parts = lines[lineno].split()
            if parts:
                starts.append((lineno + 1, len(parts)))
                values += [_num(p, src, lineno + 1, c + 1) for c, p in enumerate(parts)]
    if not len(values):
        raise InputError(f"{src}: no heights below the header (ncols {ncols}, nrows {nrows})")
    if len(values) != ncols * nrows:
        bad = next(((ln, n) for ln, n in starts if n != ncols), None)
        where = f"line {bad[0]} has {bad[1]} values where ncols = {ncols}; " if bad else ""
        raise InputError(f"{src}: {where}the file has {len(values)} heights, the header says nrows x ncols = "
                         f"{nrows} x {ncols} = {nrows * ncols}")
    grid = np.array(values).reshape(nrows, ncols)  # grid[r, c]: row r from the north
    if "nodata_value" in head:
        grid[grid == head["nodata_value"][0]] = np.nan
    x = x0 + dx * (np.arange(ncols) + (0.5 if xkey == "xllcorner" else 0.0))
    y = y0 + dy * (np.arange(nrows) + (0.5 if ykey == "yllcorner" else 0.0))
    if path.with_suffix(".prj").is_file():  # a CRS the numpy reader cannot interpret: refuse, never guess
        raise InputError(f"{src}: has a CRS file {path.with_suffix('.prj').name!r}, which only GDAL can read "
                         f"(its unit may be feet or degrees): {GDAL_HINT}")
    return x, y, grid[::-1, :].T  # the last row is the southernmost, y[0]


def _read_geotiff(path: Path, src: str):
    """A plain GeoTIFF by tifffile, refusing what only GDAL can read right (masks, scale/offset, CRS units)."""
    try:
        import tifffile
    except ImportError:
        raise InputError(f"{src}: reading GeoTIFF needs the optional package tifffile: {GEOTIFF_HINT}, "
                         f"or rasterio, which reads every GeoTIFF: {GDAL_HINT}") from None
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            tags = {t.code: t.value for t in page.tags.values()}
            masked = any(int(getattr(p, "subfiletype", 0)) & 4 for p in tif.pages[1:])
            raster = page.asarray()
    except Exception as exc:  # tifffile raises TiffFileError, ValueError, ... (and needs imagecodecs for LZW)
        raise InputError(f"{src}: not a readable TIFF file without GDAL ({exc}); rasterio reads every "
                         f"compression: {GDAL_HINT}") from None
    if masked:
        raise InputError(f"{src}: has an internal mask of missing cells, which only GDAL applies: {GDAL_HINT}")
    meta = str(tags.get(42112, ""))
    if 'role="scale"' in meta or 'role="offset"' in meta:
        raise InputError(f"{src}: its GDAL metadata gives a scale or offset for the heights, which only GDAL "
                         f"applies: {GDAL_HINT}")
    _check_geokeys(tags.get(34735), src)
    raster = np.asarray(raster)
    if raster.ndim == 3 and raster.shape[-1] == 1:  # one sample per pixel, interleaved; never squeeze rows
        raster = raster[..., 0]
    if raster.ndim != 2:
        raise InputError(f"{src}: must hold one band of heights, got an image of shape {raster.shape}")
    nrows, ncols = raster.shape
    off = 0.0 if _raster_type(tags.get(34735)) == 2 else 0.5  # pixel-is-point: no half-cell shift
    if 33550 in tags and 33922 in tags:
        scale, tie = np.asarray(tags[33550], float), np.asarray(tags[33922], float)
        if len(tie) != 6:
            raise InputError(f"{src}: has {len(tie) // 6} tie points; only one (a north-up grid) is supported")
        sx, sy = scale[0], scale[1]
        if sx == 0 or sy == 0 or not np.isfinite([sx, sy]).all():
            raise InputError(f"{src}: ModelPixelScale must be non-zero, got {tuple(scale)}")
        i0, j0, _, X0, Y0, _ = tie
        x = X0 + (np.arange(ncols) - i0 + off) * sx
        y = Y0 - (np.arange(nrows) - j0 + off) * sy
    elif 34264 in tags:
        m = np.asarray(tags[34264], float)
        if m.shape != (16,) or m[1] != 0 or m[4] != 0 or m[0] == 0 or m[5] == 0:
            raise InputError(f"{src}: its ModelTransformation {tuple(m[:8])} is rotated or sheared; warp it "
                             f"onto a north-up grid first (gdalwarp), or read it with rasterio: {GDAL_HINT}")
        # axis-aligned (north-up or south-up): X = m0 col + m3, Y = m5 row + m7
        x = m[3] + (np.arange(ncols) + off) * m[0]
        y = m[7] + (np.arange(nrows) + off) * m[5]
    else:
        raise InputError(f"{src}: not a georeferenced GeoTIFF: it lacks the ModelPixelScale and ModelTiepoint "
                         f"tags and a ModelTransformation")
    z = raster.astype(float)
    nodata = tags.get(42113)
    if nodata is not None:
        try:
            value = float(str(nodata).strip("\x00 "))
        except ValueError:
            raise InputError(f"{src}: the GDAL_NODATA tag {nodata!r} is not a number") from None
        if math.isnan(value):
            hole = np.isnan(z)
        else:
            # compared in the band's own type (GDAL's rule): float32 -3.4e38 is not float64 -3.4e38
            with np.errstate(over="ignore", invalid="ignore"):
                cast = np.array(value).astype(raster.dtype) if raster.dtype.kind == "f" else value
            hole = raster == cast
        z[hole] = np.nan
    return _increasing(x, y, z.T)


# GeoKeys: GTModelType 1024 (1 projected, 2 geographic, 3 geocentric), ProjectedCSType 3072,
# ProjLinearUnits 3076 (9001 metre); UTM on WGS 84 (326zz, 327zz) is in metres
def _check_geokeys(keys, src: str) -> None:
    """Refuse a CRS the numpy reader cannot be sure is metric (geographic, feet, unknown units)."""
    if keys is None:
        return
    keys = [int(k) for k in keys]
    geo = {keys[k]: keys[k + 3] for k in range(4, len(keys) - 3, 4) if keys[k + 1] == 0}
    model = geo.get(1024)
    if model is None:
        return
    if model == 2:
        raise InputError(f"{src}: its CRS is geographic (degrees); reprojecting it to metres needs GDAL: "
                         f"{GDAL_HINT}")
    if model != 1:
        raise InputError(f"{src}: its CRS (GeoTIFF model type {model}) is not a projected one: {GDAL_HINT}")
    unit, code = geo.get(3076), geo.get(3072)
    utm = code is not None and (32601 <= code <= 32660 or 32701 <= code <= 32760)
    if unit != 9001 and not (unit is None and utm):
        what = {9002: "feet", 9003: "US survey feet"}.get(unit, f"unit code {unit}" if unit else "an unknown unit")
        raise InputError(f"{src}: its projected CRS{f' EPSG:{code}' if code else ''} is in {what}; converting "
                         f"it needs GDAL: {GDAL_HINT}")


def _raster_type(keys) -> int:
    """GTRasterTypeGeoKey (1025) from a GeoKeyDirectory: 1 pixel-is-area (default), 2 pixel-is-point."""
    if keys is None:
        return 1
    keys = list(keys)
    for k in range(4, len(keys) - 3, 4):
        if keys[k] == 1025 and keys[k + 1] == 0:
            return int(keys[k + 3])
    return 1


def load_dem(path: str | Path):
    """Read arrays ``x``, ``y``, ``z`` from an ``.npz`` DEM file, with clear errors."""
    path = Path(path)
    if not path.is_file():
        raise not_a_file(path, f"DEM file {str(path)!r}")
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises OSError, ValueError, BadZipFile... for bad files
        raise InputError(f"DEM file {str(path)!r} is not a readable .npz file: {exc}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(f"DEM file {str(path)!r} holds a single array; it must be an .npz with arrays x, y, z")
    with data:
        missing = [k for k in ("x", "y", "z") if k not in data.files]
        if missing:
            raise InputError(f"DEM file {str(path)!r} lacks the array(s) {missing}; it has {data.files}")
        try:
            return data["x"], data["y"], data["z"]
        except Exception as exc:
            raise InputError(f"DEM file {str(path)!r}: cannot read its arrays: {exc}") from None
