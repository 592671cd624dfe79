"""Rasters through GDAL (rasterio, the optional extra ``wmr-casadi[gdal]``): any format GDAL reads.

:func:`read_raster` reads one band of a georeferenced raster (GeoTIFF in any
compression, ESRI ASCII, SRTM ``.hgt``, Erdas ``.img``, VRT, NetCDF, ...) as
the cell-centre grid ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) in metres:

* holes are GDAL's own mask (NODATA compared in the band's own type, internal
  masks, alpha), returned as NaN; the band's scale and offset are applied;
* a projected CRS in feet (or any linear unit) is converted to metres; a
  geographic CRS (degrees) is reprojected by a cubic warp onto a regular
  metric grid, by default in the UTM zone of the grid's centre;
* with a crop only the window that holds it is read.

:func:`fill_holes` fills NaN cells by GDAL's FillNodata.  Nothing here
imports rasterio at module level: without it :func:`rasterio_module` is None
and the numpy readers of :mod:`wmr_casadi.grids.files` stand in where they can.
"""
from __future__ import annotations

import contextlib
import logging
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileOpenError, InputError, InputTypeError, UnreadableFileError, describe
from ..resources import check_memory

__all__ = ["GDAL_HINT", "RasterGrid", "read_raster", "fill_holes", "rasterio_module", "utm_crs",
           "looks_like_degrees"]

GDAL_HINT = "pip install 'wmr-casadi[gdal]'"
_PAD = 3   # source cells read around a crop window: the cubic kernels and the exact crop need them


@dataclass(frozen=True)
class RasterGrid:
    """One band of a raster as a cell-centre grid in metres.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Strictly increasing abscissae (m, in the terrain CRS).
    y : ndarray, shape (ny,)
        Strictly increasing ordinates (m).
    z : ndarray, shape (nx, ny)
        Heights with scale and offset applied; NaN where GDAL's mask says no data.
    crs : str or None
        The CRS of ``x``, ``y`` (``"EPSG:32632"`` or WKT); None if the file has none.
    driver : str
        GDAL's driver name (``"GTiff"``, ``"AAIGrid"``, ``"SRTMHGT"``, ``"HFA"``, ...).
    filled : int
        Cells filled by :func:`fill_holes` before a reprojection (0 otherwise).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    crs: str | None
    driver: str
    filled: int = 0


def rasterio_module():
    """The rasterio module, or None when the optional extra is not installed."""
    try:
        import rasterio
        import rasterio.crs
        import rasterio.enums
        import rasterio.errors
        import rasterio.fill
        import rasterio.transform
        import rasterio.warp
        import rasterio.windows
    except ImportError:
        return None
    return rasterio


def _need_rasterio(src: str, what: str):
    rio = rasterio_module()
    if rio is None:
        raise InputError(f"{src}: {what} needs rasterio (GDAL): {GDAL_HINT}")
    return rio


def utm_crs(lon: float, lat: float) -> str:
    """``"EPSG:326zz"`` (north) or ``"EPSG:327zz"`` (south): the UTM zone holding ``(lon, lat)`` (degrees);
    beyond UTM's band (84 degrees north, 80 south) the polar stereographic UPS, ``"EPSG:32661"`` or ``"EPSG:32761"``."""
    if lat > 84.0 or lat < -80.0:
        return "EPSG:32661" if lat > 0 else "EPSG:32761"
    lon = lon - 360.0 if lon > 180.0 else lon + 360.0 if lon < -180.0 else lon  # across the antimeridian: 180.5
    zone = min(60, max(1, int(math.floor((lon + 180.0) / 6.0)) + 1))
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def looks_like_degrees(x: np.ndarray, y: np.ndarray) -> bool:
    """True if cell-centre axes look like longitudes and latitudes: inside +-180, +-90, cells below 8 arcsec.

    Metric DEMs have cells of centimetres and more; geographic ones of 1 to 30
    arcsec (2.8e-4 to 8.3e-3 degrees), so the test is only a hint, for a warning.
    """
    steps = np.r_[np.diff(x), np.diff(y)]
    if not len(steps):
        return False
    return bool(np.all(np.abs(x) <= 180) and np.all(np.abs(y) <= 90) and np.max(np.abs(steps)) <= 1.0 / 450)


def _crs_text(crs) -> str:
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else crs.to_wkt()


def _parse_crs(rio, value, src: str):
    if not isinstance(value, str):
        raise InputTypeError(f"{src}: `crs` must be a string such as 'EPSG:32632', got {describe(value)}")
    try:
        crs = rio.crs.CRS.from_user_input(value)
    except Exception as exc:  # rasterio raises CRSError for text PROJ cannot parse
        raise InputError(f"{src}: `crs` = {value!r} is not a CRS PROJ knows ({exc}); give e.g. 'EPSG:32632'") \
            from None
    if not crs.is_projected:
        raise InputError(f"{src}: `crs` = {value!r} must be a projected CRS (metres or feet), not a geographic one")
    return crs


def _unit_factor(crs, src: str) -> float:
    """Metres per unit of a projected CRS's axes."""
    try:
        name, factor = crs.linear_units_factor
    except Exception as exc:  # CRSError: no linear unit
        raise InputError(f"{src}: cannot tell the linear unit of its CRS {_crs_text(crs)} ({exc}); "
                         f"reproject it to a metric CRS first (gdalwarp -t_srs EPSG:...)") from None
    if not (factor > 0 and math.isfinite(factor)):
        raise InputError(f"{src}: the CRS unit {name!r} has the factor {factor!r} to metres")
    return float(factor)


def _local_crs(crs, src: str):
    """A local (engineering) CRS: None if its unit is the metre or unknown (taken as metres), else itself."""
    try:
        name, factor = crs.linear_units_factor
    except Exception:  # CRSError: no linear unit given
        return None
    return None if name in ("unknown", "metre", "meter") or factor == 1.0 else crs


def _band_index(ds, band, src: str) -> int:
    if band is None:
        if ds.count > 1:
            warnings.warn(f"{src}: has {ds.count} bands; reading band 1 (set `band` to a number or a band "
                          f"name to choose another)", stacklevel=4)
        return 1
    if isinstance(band, bool) or not isinstance(band, (int, str, np.integer)):
        raise InputTypeError(f"{src}: `band` must be a band number or a band name, got {describe(band)}")
    if isinstance(band, str):
        names = [d or "" for d in ds.descriptions]
        if band not in names:
            raise InputError(f"{src}: has no band named {band!r}; its bands are {names}")
        return names.index(band) + 1
    if not 1 <= int(band) <= ds.count:
        raise InputError(f"{src}: `band` = {band} is not one of its bands 1..{ds.count}")
    return int(band)


def _centres(transform, rows: int, cols: int):
    """Cell-centre coordinates in the file's units: x along columns, y along rows."""
    x = transform.c + (np.arange(cols) + 0.5) * transform.a
    y = transform.f + (np.arange(rows) + 0.5) * transform.e
    return x, y


def _window(rio, ds, bounds, src: str):
    """The window of ``ds`` holding ``bounds`` (left, bottom, right, top in the file's units), padded."""
    inv = ~ds.transform  # (x, y) -> (col, row); north-up and south-up alike
    cols, rows = zip(*(inv @ (bx, by) for bx in (bounds[0], bounds[2]) for by in (bounds[1], bounds[3])))
    r0, c0 = math.floor(min(rows)) - _PAD, math.floor(min(cols)) - _PAD
    r1, c1 = math.ceil(max(rows)) + _PAD, math.ceil(max(cols)) + _PAD
    r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, ds.height), min(c1, ds.width)
    if r1 - r0 < 1 or c1 - c0 < 1:
        raise InputError(f"{src}: the crop lies outside the raster (its bounds are {tuple(ds.bounds)} in the "
                         f"file's units)")
    return rio.windows.Window(c0, r0, c1 - c0, r1 - r0)


def _read_band(rio, ds, b: int, window, src: str):
    """Heights as float64 with NaN where GDAL's mask (nodata in the band's type, masks) says no data.

    The size its header declares is checked against the memory limit before anything is read (a
    header may declare far more cells than the file holds), and a GeoTIFF whose blocks end past the
    end of the file is refused as truncated.
    """
    rows, cols = (ds.height, ds.width) if window is None else (int(window.height), int(window.width))
    item = np.dtype(ds.dtypes[b - 1]).itemsize
    # the band as read, its mask, the heights in float64 and their scaled copy
    check_memory(float(rows) * cols * (item + 1 + 16), f"{src}: reading {rows} x {cols} cells of band {b} "
                 f"(the size its header declares)", "crop it (`crop_x`, `crop_y`)")
    _check_blocks(ds, b, src)
    try:
        data = ds.read(b, window=window, masked=True)
    except rio.errors.RasterioError as exc:  # a damaged or truncated file that GDAL could open
        reason = f"damaged or truncated: GDAL cannot read band {b} ({exc.__cause__ or exc})"
        raise UnreadableFileError(f"{src}: {reason}", path=ds.name, reason=reason) from None
    z = np.asarray(data.data, dtype=float) * float(ds.scales[b - 1]) + float(ds.offsets[b - 1])
    z[np.ma.getmaskarray(data)] = np.nan
    return z


def _check_blocks(ds, b: int, src: str) -> None:
    """Refuse a GeoTIFF whose last block of band ``b`` ends past the end of the file (GDAL's block offsets)."""
    if ds.driver != "GTiff":
        return
    try:
        (r, c), _ = list(ds.block_windows(b))[-1]
        offset = int(ds.get_tag_item(f"BLOCK_OFFSET_{c}_{r}", "TIFF", bidx=b) or 0)
        size = int(ds.get_tag_item(f"BLOCK_SIZE_{c}_{r}", "TIFF", bidx=b) or 0)
        length = Path(ds.name).stat().st_size
    except (OSError, ValueError, IndexError):  # not a local file, or no offsets to compare: the read will tell
        return
    if offset + size > length:
        reason = (f"truncated: the file holds {length} bytes, but its header places the last block of band {b} "
                  f"at bytes {offset} to {offset + size}")
        raise UnreadableFileError(f"{src}: {reason}", path=ds.name, reason=reason)


@contextlib.contextmanager
def _gdal_warnings():
    """The warnings GDAL logs (through rasterio's logger) while the block runs, as a list of texts."""
    said: list = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            said.append(record.getMessage())

    log = logging.getLogger("rasterio._env")
    handler = Collect(logging.WARNING)
    log.addHandler(handler)
    try:
        yield said
    finally:
        log.removeHandler(handler)


def read_raster(path: str | Path, *, band=None, crop=None, crs=None, xy_scale: float | None = None,
                fill: bool = False, keep_holes: bool = False) -> RasterGrid:
    """Read one band of a raster GDAL can open as a grid in metres.

    Parameters
    ----------
    path : str or Path
        The raster file.
    band : int or str, optional
        Band number (1-based) or band name (GDAL's description); band 1 by default.
    crop : tuple, optional
        ``((xmin, xmax), (ymin, ymax))`` in metres in the terrain CRS (either
        range may be None): only the window holding it is read (padded by a
        few cells; the caller keeps the exact points).
    crs : str, optional
        A projected CRS (``"EPSG:32632"``) to reproject into; a geographic
        raster goes to the UTM zone of its centre by default.
    xy_scale : float, optional
        Metres per file unit, only for a raster without a CRS.
    fill : bool
        Fill holes (:func:`fill_holes`) before a reprojection; without a
        reprojection the caller fills after cropping.
    keep_holes : bool
        Reproject a raster with holes anyway (they stay NaN, a little wider),
        instead of refusing it: for a survey of the file.

    Returns
    -------
    RasterGrid
        ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) with NaN holes, the CRS, the driver.

    Raises
    ------
    FileOpenError
        A file GDAL cannot open.
    UnreadableFileError
        A file GDAL opens but cannot read (damaged, truncated).
    InputError
        A rotated or ungeoreferenced raster, a bad band, a CRS that cannot be
        made metric, holes in a raster to reproject.
    """
    src = f"DEM file {str(path)!r}"
    rio = _need_rasterio(src, "reading this raster")
    try:
        with rio.Env(AAIGRID_DATATYPE="Float64"), _gdal_warnings() as said:  # ASCII grids are float32 otherwise
            ds = rio.open(path)
    except Exception as exc:  # RasterioIOError for anything GDAL cannot open
        reason = f"GDAL cannot open it: {exc}"
        raise FileOpenError(f"{src}: {reason}", path=path, reason=reason) from None
    with ds:
        lost = [m for m in said if "IO error" in m]  # a tag past the end of the file: GDAL ignores it
        if lost:
            reason = f"damaged or truncated: GDAL could not read all of its header ({lost[0].split(': ', 1)[-1]})"
            raise UnreadableFileError(f"{src}: {reason}", path=path, reason=reason)
        b = _band_index(ds, band, src)
        t = ds.transform
        if t.b != 0 or t.d != 0:
            raise InputError(f"{src}: its grid is rotated or sheared (geotransform {tuple(t)[:6]}); warp it onto "
                             f"a north-up grid first (gdalwarp)")
        if t.is_identity and ds.crs is None:
            raise InputError(f"{src}: has no georeferencing (no geotransform, no CRS); give it one "
                             f"(gdal_translate -a_ullr ... -a_srs ...) or save the heights as .npy with "
                             f"`origin` and `spacing`")
        target = None if crs is None else _parse_crs(rio, crs, src)
        file_crs = ds.crs
        local = file_crs is not None and not (file_crs.is_projected or file_crs.is_geographic)
        if local:  # an engineering CRS: its unit is all it says
            file_crs = _local_crs(file_crs, src)
        if file_crs is None:
            if target is not None:
                raise InputError(f"{src}: has no CRS, so `crs` cannot reproject it; give the file its CRS "
                                 f"(a .prj file next to it, or gdal_edit.py -a_srs EPSG:...)")
            return _plain(rio, ds, b, crop, 1.0 if xy_scale is None else xy_scale, None, src)
        if xy_scale is not None:
            raise InputError(f"{src}: its CRS {_crs_text(file_crs)} gives its units; `xy_scale` = {xy_scale!r} "
                             f"applies only to files without a CRS")
        if local:
            if target is not None:
                raise InputError(f"{src}: its CRS is a local one, so `crs` cannot reproject it")
            return _plain(rio, ds, b, crop, _unit_factor(file_crs, src), None, src)
        if file_crs.is_geographic and target is None:
            lon, lat = (ds.bounds.left + ds.bounds.right) / 2, (ds.bounds.bottom + ds.bounds.top) / 2
            target = rio.crs.CRS.from_user_input(utm_crs(lon, lat))
        if target is None or target == file_crs:
            return _plain(rio, ds, b, crop, _unit_factor(file_crs, src), _crs_text(file_crs), src)
        return _warp(rio, ds, b, crop, target, fill, keep_holes, src)


def _plain(rio, ds, b, crop, factor, crs_text, src) -> RasterGrid:
    window = None
    if crop is not None and (crop[0] is not None or crop[1] is not None):
        (l, r), (bo, to) = [((-np.inf, np.inf) if c is None else c) for c in crop]
        full = ds.bounds
        bounds = (max(l / factor, full.left), max(bo / factor, min(full.bottom, full.top)),
                  min(r / factor, full.right), min(to / factor, max(full.bottom, full.top)))
        if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            raise InputError(f"{src}: the crop {crop} (m) lies outside the raster, which covers "
                             f"x in [{full.left * factor:g}, {full.right * factor:g}], "
                             f"y in [{min(full.bottom, full.top) * factor:g}, {max(full.bottom, full.top) * factor:g}] m")
        window = _window(rio, ds, bounds, src)
    z = _read_band(rio, ds, b, window, src)
    transform = ds.transform if window is None else ds.window_transform(window)
    x, y = _centres(transform, *z.shape)
    z = z.T
    if len(x) > 1 and x[1] < x[0]:
        x, z = x[::-1], z[::-1, :]
    if len(y) > 1 and y[1] < y[0]:  # north-up: rows run south
        y, z = y[::-1], z[:, ::-1]
    return RasterGrid(x * factor, y * factor, z, crs_text, ds.driver)


def _edges(rio, ds, window, target, n: int = 64):
    """The inner box (left, bottom, right, top) of the window's cell-centre footprint in ``target``."""
    transform = ds.window_transform(window)
    xs, ys = _centres(transform, int(window.height), int(window.width))
    xi, yi = np.linspace(xs[0], xs[-1], n), np.linspace(ys[0], ys[-1], n)
    sides = {"left": (np.full(n, xs[0]), yi), "right": (np.full(n, xs[-1]), yi),
             "top": (xi, np.full(n, ys[0])), "bottom": (xi, np.full(n, ys[-1]))}
    pts = {k: rio.warp.transform(ds.crs, target, list(a), list(c)) for k, (a, c) in sides.items()}
    lefts, rights = np.array(pts["left"][0]), np.array(pts["right"][0])
    tops, bottoms = np.array(pts["top"][1]), np.array(pts["bottom"][1])
    if xs[-1] < xs[0]:
        lefts, rights = rights, lefts
    if ys[-1] > ys[0]:  # south-up
        tops, bottoms = bottoms, tops
    return lefts.max(), bottoms.max(), rights.min(), tops.min()


def _source_bounds(rio, ds, target, box, n: int = 21):
    """The bounds (left, bottom, right, top) in the file's CRS of the rectangle ``box`` of ``target``.

    Its sides are sampled (``n`` points each); longitudes are taken on the raster's side of the
    antimeridian (a raster of 179.5 to 180.5 degrees: a point at -179.9 is 180.1 there), so that a
    crop across 180 degrees holds the raster's columns on both sides of it.
    """
    left, bottom, right, top = box
    t = np.linspace(0.0, 1.0, n)
    xs = np.r_[left + (right - left) * t, np.full(n, right), right - (right - left) * t, np.full(n, left)]
    ys = np.r_[np.full(n, bottom), bottom + (top - bottom) * t, np.full(n, top), top - (top - bottom) * t]
    X, Y = (np.asarray(v, float) for v in rio.warp.transform(target, ds.crs, list(xs), list(ys)))
    if ds.crs.is_geographic:
        centre = (ds.bounds.left + ds.bounds.right) / 2
        X = centre + (X - centre + 180.0) % 360.0 - 180.0
    ok = np.isfinite(X) & np.isfinite(Y)
    return X[ok].min(), Y[ok].min(), X[ok].max(), Y[ok].max()


def _cell_metres(rio, ds, target, factor):
    """The smaller side (m) of a source cell at the raster's centre, measured in ``target``."""
    t = ds.transform
    cx, cy = t.c + t.a * ds.width / 2, t.f + t.e * ds.height / 2
    X, Y = rio.warp.transform(ds.crs, target, [cx, cx + t.a, cx], [cy, cy, cy + t.e])
    dx = math.hypot(X[1] - X[0], Y[1] - Y[0]) * factor
    dy = math.hypot(X[2] - X[0], Y[2] - Y[0]) * factor
    d = min(dx, dy)
    return float(f"{d:.3g}") if d > 0 else d  # rounded to 3 digits, so that the grid has a readable spacing


def _warp(rio, ds, b, crop, target, fill, keep_holes, src) -> RasterGrid:
    factor = _unit_factor(target, f"{src}: `crs`")
    res_m = _cell_metres(rio, ds, target, factor)
    res = res_m / factor  # in the target's units
    window = rio.windows.Window(0, 0, ds.width, ds.height)
    box = None
    if crop is not None and (crop[0] is not None or crop[1] is not None):
        (l, r), (bo, to) = [((-np.inf, np.inf) if c is None else c) for c in crop]
        inner = _edges(rio, ds, window, target)
        box = (max(l / factor, inner[0]), max(bo / factor, inner[1]),
               min(r / factor, inner[2]), min(to / factor, inner[3]))
        if not (box[0] < box[2] and box[1] < box[3]):
            raise InputError(f"{src}: the crop {crop} (m, in {_crs_text(target)}) lies outside the raster, "
                             f"whose footprint there is x in [{inner[0] * factor:.10g}, {inner[2] * factor:.10g}], "
                             f"y in [{inner[1] * factor:.10g}, {inner[3] * factor:.10g}] m")
        window = _window(rio, ds, _source_bounds(rio, ds, target, box), src)
    zs = _read_band(rio, ds, b, window, src)
    filled = 0
    holes = np.isnan(zs)
    if holes.any() and not keep_holes:
        if not fill:
            r, c = np.argwhere(holes)[0]
            xs, ys = _centres(ds.window_transform(window), *zs.shape)
            X, Y = rio.warp.transform(ds.crs, target, [xs[c]], [ys[r]])
            raise InputError(f"{src}: `z` must be finite, but {int(holes.sum())} raster cell(s) have no height "
                             f"(NODATA or masked), the first at (lon, lat) = ({xs[c]:.10g}, {ys[r]:.10g}), "
                             f"(x, y) = ({X[0] * factor:.10g}, {Y[0] * factor:.10g}) m in {_crs_text(target)}; "
                             f"set `fill_holes = true` to fill them, or `crop` them away")
        zs, filled = fill_holes(zs, src)
    inner = _edges(rio, ds, window, target)
    # two source cells inside the footprint: the cubic kernel there sees only data
    margin = 2 * res
    left, bottom, right, top = inner[0] + margin, inner[1] + margin, inner[2] - margin, inner[3] - margin
    if box is not None:
        left, bottom, right, top = max(left, box[0]), max(bottom, box[1]), min(right, box[2]), min(top, box[3])
    xg = res * np.arange(math.ceil(left / res), math.floor(right / res) + 1)
    yg = res * np.arange(math.ceil(bottom / res), math.floor(top / res) + 1)
    if len(xg) < 2 or len(yg) < 2:
        raise InputError(f"{src}: reprojected to {_crs_text(target)} at {res_m:g} m, "
                         f"{_no_rectangle(ds, (left, bottom, right, top), factor, box is not None)}")
    check_memory(8.0 * 3 * len(xg) * len(yg), f"{src}: reprojecting to a grid of {len(xg)} x {len(yg)} points "
                 f"({res_m:g} m)", "crop it (`crop_x`, `crop_y`)")
    dst_t = rio.transform.Affine(res, 0.0, xg[0] - res / 2, 0.0, -res, yg[-1] + res / 2)
    dst = np.full((len(yg), len(xg)), np.nan)
    rio.warp.reproject(source=zs, destination=dst, src_transform=ds.window_transform(window), src_crs=ds.crs,
                       src_nodata=np.nan, dst_transform=dst_t, dst_crs=target, dst_nodata=np.nan,
                       resampling=rio.enums.Resampling.cubic)
    warnings.warn(f"{src}: reprojected from {_crs_text(ds.crs)} to {_crs_text(target)} by a cubic warp onto a "
                  f"regular grid of {res_m:g} m ({len(xg)} x {len(yg)} points); set `crs` in [terrain] for another "
                  f"CRS, `resample` for another spacing", stacklevel=3)
    return RasterGrid(xg * factor, yg * factor, dst[::-1, :].T, _crs_text(target), ds.driver, filled)


def _no_rectangle(ds, box, factor: float, cropped: bool) -> str:
    """Why no grid of two points by two fits the reprojected raster: the pole, or its footprint's inner box."""
    geo = ds.crs.is_geographic
    if geo and max(abs(ds.bounds.top), abs(ds.bounds.bottom)) >= 90.0 - 1e-9:
        return ("but the raster reaches a pole (latitude 90): its cells meet at one point there, so no rectangle "
                "of grid points fits inside its footprint; crop the pole away (gdalwarp -te) or reproject it "
                "yourself (gdalwarp -t_srs) before reading it")
    w, h = (box[2] - box[0]) * factor, (box[3] - box[1]) * factor
    what = "the crop" if cropped else "the raster's footprint"
    return (f"and the largest rectangle of its axes inside {what} measures {max(w, 0.0):.4g} x {max(h, 0.0):.4g} m, "
            f"less than two grid steps along {'x' if w < h else 'y'}; "
            f"{'crop a larger area' if cropped else 'give `crs` a CRS in which the raster is less skewed'}")


def fill_holes(z: np.ndarray, src: str = "DEM"):
    """Fill the NaN cells of a grid by GDAL's FillNodata (inverse-distance interpolation, then smoothing).

    Parameters
    ----------
    z : ndarray, shape (n, m)
        Heights with NaN holes.
    src : str
        Name of the data for messages.

    Returns
    -------
    z : ndarray, shape (n, m)
        A copy with every hole filled.
    count : int
        How many cells were filled (a warning names it too).
    """
    rio = _need_rasterio(src, "`fill_holes`")
    holes = ~np.isfinite(z)
    count = int(holes.sum())
    if count == 0:
        return z, 0
    if count == z.size:
        raise InputError(f"{src}: every cell is a hole; there is nothing to fill from")
    out = np.where(holes, 0.0, z)
    # the search reaches across the whole grid, so that every hole is filled
    out = rio.fill.fillnodata(out, mask=(~holes).astype(np.uint8), max_search_distance=float(max(z.shape)),
                              smoothing_iterations=2)
    warnings.warn(f"{src}: filled {count} cell(s) without a height by GDAL's FillNodata (inverse-distance "
                  f"interpolation, 2 smoothing passes)", stacklevel=3)
    return np.asarray(out, dtype=float), count
