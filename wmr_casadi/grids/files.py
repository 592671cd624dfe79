"""Terrain (DEM) files: reading height grids in common formats, and writing them.

:func:`read_grid` returns the arrays ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny)
of :class:`~wmr_casadi.geometry.dem.DEMTerrain`, with ``z[i, j]`` the height at
``(x[i], y[j])``, ``x`` and ``y`` strictly increasing, all in metres.  The
format is chosen by the file's extension:

``.npz``
    Arrays ``x``, ``y``, ``z`` as above (:func:`wmr_casadi.grids.npz.load_dem`).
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

Each extension has one entry in :data:`READERS` (its numpy reader, and whether GDAL reads it
instead when rasterio is installed) and in :data:`WRITERS`; the readers and writers themselves
are in :mod:`~wmr_casadi.grids.npz`, :mod:`~wmr_casadi.grids.ascii` and :mod:`~wmr_casadi.grids.geotiff`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import FileOpenError, InputError, InputTypeError, describe, echo, file_path, not_a_file
from ..resources import check_memory
from .ascii import read_asc, read_csv, write_asc, write_csv
from .checks import as_grid, axes_arg, crop_arg, number_pair, positive
from .geotiff import GEOTIFF_HINT, read_geotiff
from .npz import load_dem, read_npy, read_npz, write_npz
from .rasters import GDAL_HINT, fill_holes as fill, looks_like_degrees, rasterio_module, read_raster
from .splines import evaluate_spline, fit_memory, fit_spline, regular_axis

__all__ = ["read_grid", "read_dem", "DEMGrid", "write_grid", "resample_grid", "load_dem", "Reader", "READERS",
           "WRITERS", "READ_EXTENSIONS", "WRITE_EXTENSIONS", "GEOTIFF_HINT"]


# ---------------------------------------------------------------------------
# the formats
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Reader:
    """How the files of one extension are read.

    Attributes
    ----------
    read : callable or None
        ``read(path, src, axes) -> (x, y, z)``: the numpy reader, with ``src`` the file's name for
        messages and ``axes`` the caller's (:func:`~wmr_casadi.grids.checks.axes_arg`) or None;
        None for a format only GDAL reads.
    axes : bool
        The file holds only heights, so the caller's ``x``/``y`` or ``origin``/``spacing`` apply.
    gdal : callable or None
        ``gdal(path) -> bool``: whether GDAL reads the file instead of ``read`` when rasterio is
        installed; None for a format that is not a raster (``band`` and ``crs`` apply to rasters only).
    not_opened : str or None
        What a file GDAL cannot open is called (``"not a readable TIFF file"``); None keeps GDAL's words.
    """

    read: Callable | None
    axes: bool = False
    gdal: Callable[[Path], bool] | None = None
    not_opened: str | None = None


def _always(path: Path) -> bool:
    return True


def _has_prj(path: Path) -> bool:
    # an .asc without a CRS file is parsed here (exact line numbers in errors); with one, GDAL reads its CRS
    return path.with_suffix(".prj").is_file()


_TIFF = Reader(read_geotiff, gdal=_always, not_opened="not a readable TIFF file")
#: Each extension read -> its :class:`Reader`, in the order messages list them.
READERS: dict[str, Reader] = {
    ".npz": Reader(read_npz),
    ".npy": Reader(read_npy, axes=True),
    ".csv": Reader(read_csv, axes=True),
    ".asc": Reader(read_asc, gdal=_has_prj),
    ".tif": _TIFF,
    ".tiff": _TIFF,
}
#: Each extension written -> ``writer(path, x, y, z)``, given a checked grid.
WRITERS: dict[str, Callable] = {".npz": write_npz, ".asc": write_asc, ".csv": write_csv}
READ_EXTENSIONS = tuple(READERS)
WRITE_EXTENSIONS = tuple(WRITERS)
_ANY_RASTER = Reader(None, gdal=_always)  # a file of another extension that is not an .npz


def _reader_for(path: Path, src: str) -> tuple[str, Reader]:
    """The extension of ``path`` (``"raster"`` for a file GDAL is to read) and its reader."""
    ext = path.suffix.lower()
    if ext in READERS:
        return ext, READERS[ext]
    try:  # the first format read, under any name; else a raster by GDAL
        load_dem(path)
        return ".npz", READERS[".npz"]
    except InputError:
        if rasterio_module() is None:
            raise InputError(f"{src}: unknown extension {path.suffix!r} (allowed: {', '.join(READ_EXTENSIONS)}), "
                             f"and not a readable .npz file either; every raster format GDAL reads (.hgt, "
                             f".img, .vrt, .nc, ...) needs rasterio: {GDAL_HINT}") from None
    return "raster", _ANY_RASTER


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------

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
    """Read a height grid from a DEM file of any supported format (see the module docstring), with its CRS.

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
        :class:`~wmr_casadi.geometry.dem.DEMTerrain` of degree 3.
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
    keep_holes : bool
        Return the holes as NaN instead of refusing them (no ``resample`` then):
        for surveys of a file (``wmr terrain info``).

    Returns
    -------
    DEMGrid
        ``x`` (nx,) and ``y`` (ny,) strictly increasing (m), ``z`` (nx, ny) finite heights (m),
        ``z[i, j]`` at ``(x[i], y[j])``; the file's CRS and driver, the holes filled.

    Raises
    ------
    FileOpenError
        A file its reader cannot open (not of its format, a damaged header).
    UnreadableFileError
        A file its reader opens but cannot read (damaged, truncated, not text).
    InputError
        Unknown extension, empty file, non-numeric cells, wrong column counts, points not on a
        regular grid, holes (NaN or NODATA cells), bad options.  Messages name the file and, where
        it applies, the line.
    """
    path = file_path(path, "DEM file")
    src = f"DEM file {str(path)!r}"
    if not path.is_file():
        raise not_a_file(path, src)
    z_scale = positive(z_scale, "z_scale")
    xy_given = None if xy_scale is None else positive(xy_scale, "xy_scale")
    xy_scale = 1.0 if xy_given is None else xy_given
    if not isinstance(fill_holes, (bool, np.bool_)):
        raise InputTypeError(f"`fill_holes` must be true or false, got {describe(fill_holes)}")
    crop = crop_arg(crop)
    step = None if resample is None else number_pair(resample, "resample")
    axes = axes_arg(x, y, origin, spacing)
    ext, fmt = _reader_for(path, src)
    raster = fmt.gdal is not None
    # rasterio only where a raster may need it: importing it takes a quarter of a second
    gdal = raster and fmt.gdal(path) and rasterio_module() is not None
    if axes is not None and not fmt.axes:
        raise InputError(f"{src}: a {ext} file holds its own axes; `x`, `y`, "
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
        except FileOpenError as exc:
            if fmt.not_opened is not None:
                raise FileOpenError(f"{src}: {fmt.not_opened} ({exc})", path=path,
                                    reason=f"{fmt.not_opened} ({exc.reason})") from None
            if fmt is _ANY_RASTER:
                reason = (f"unknown extension {path.suffix!r} (allowed: {', '.join(READ_EXTENSIONS)}, or any "
                          f"raster GDAL reads), and not a readable .npz file either, nor a raster: {exc.reason}")
                raise FileOpenError(f"{src}: {reason}", path=path, reason=reason) from None
            raise
        gx, gy, gz = r.x, r.y, r.z
        meta = dict(crs=r.crs, driver=r.driver, filled=r.filled)
        if xy_given is None:
            _warn_degrees(gx, gy, src, r.crs)
        xy_scale = 1.0  # read_raster applied it
    else:
        for key, val in (("band", band), ("crs", crs)):
            if val is not None:  # a raster (checked above) that GDAL does not read here
                raise InputError(f"{src}: `{key}` needs rasterio (GDAL): {GDAL_HINT}"
                                 if rasterio_module() is None else f"{src}: `{key}` needs a CRS file "
                                 f"{path.with_suffix('.prj').name!r} next to it (an .asc has none)")
        gx, gy, gz = fmt.read(path, src, axes)
        if raster and xy_given is None:
            _warn_degrees(gx, gy, src, None)
    gx, gy, gz = as_grid(gx, gy, gz, src)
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


def read_grid(path: str | Path, **options):
    """:func:`read_dem`'s grid as plain arrays: ``x, y, z = read_grid(path, **options)``.

    Parameters
    ----------
    path : str or Path
        The DEM file.
    **options
        The keyword arguments of :func:`read_dem` (``x``, ``y``, ``origin``, ``spacing``, ``crop``,
        ``resample``, ``z_scale``, ``xy_scale``, ``band``, ``crs``, ``fill_holes``), documented there.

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
        As :func:`read_dem` (its subclasses :class:`~wmr_casadi.errors.FileOpenError` and
        :class:`~wmr_casadi.errors.UnreadableFileError` for files that cannot be read).
    """
    g = read_dem(path, **options)
    return g.x, g.y, g.z


def _warn_degrees(x, y, src: str, crs) -> None:
    if crs is None and looks_like_degrees(x, y):
        warnings.warn(f"{src}: has no CRS and its corners look like degrees (x in [{x[0]:.8g}, {x[-1]:.8g}], "
                      f"y in [{y[0]:.8g}, {y[-1]:.8g}], cells of {abs(x[1] - x[0]) if len(x) > 1 else 0:.3g}); "
                      f"they are taken as metres.  If they are longitude and latitude, give the file its CRS "
                      f"(a .prj file next to it, e.g. `gdalsrsinfo -o wkt EPSG:4326 > FILE.prj`) and read it "
                      f"with rasterio ({GDAL_HINT}), which reprojects it to metres", stacklevel=4)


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
    d = number_pair(spacing, "resample")
    x, y, z = as_grid(x, y, z, source)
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
        Heights (m), ``z[i, j]`` at ``(x[i], y[j])``; NaN for a hole (``NODATA_value`` in ``.asc``).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        An unknown extension, a bad grid, an infinite height, or no height at all (every one NaN).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in WRITERS:
        raise InputError(f"cannot write terrain file {str(path)!r}: unknown extension {path.suffix!r}; "
                         f"allowed: {', '.join(WRITE_EXTENSIONS)}")
    src = f"terrain for {str(path)!r}"
    x, y, z = as_grid(x, y, z, src)
    if np.isinf(z).any():
        i, j = np.argwhere(np.isinf(z))[0]
        raise InputError(f"{src}: `z` must be finite or NaN (a hole), got {echo(z[i, j])} at (x, y) = "
                         f"({x[i]:.10g}, {y[j]:.10g})")
    if np.isnan(z).all():
        raise InputError(f"{src}: every height is NaN: there is nothing to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    WRITERS[ext](path, x, y, z)
    return path
