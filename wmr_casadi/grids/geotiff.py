"""GeoTIFF without GDAL: one band read by the optional package tifffile, georeferenced from its tags.

Only what the tags say for sure is read: ModelPixelScale and ModelTiepoint, or an axis-aligned
ModelTransformation; pixel-is-area or pixel-is-point; GDAL_NODATA.  Masks, scale and offset,
and CRS units other than the metre are refused with the extra that reads them (rasterio).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError, UnreadableFileError
from ..resources import check_memory
from .checks import increasing
from .rasters import GDAL_HINT

__all__ = ["GEOTIFF_HINT", "read_geotiff"]

GEOTIFF_HINT = "pip install 'wmr-casadi[geotiff]'"


def read_geotiff(path: Path, src: str, axes=None):
    """A plain GeoTIFF by tifffile, refusing what only GDAL can read right (masks, scale/offset, CRS units).

    Returns ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) at the pixel centres (or points), NODATA as NaN;
    ``axes`` unused (the tags give them).

    Raises
    ------
    UnreadableFileError
        A file tifffile cannot read (damaged, or compressed in a way it cannot decode).
    InputError
        No tifffile; more than one band; georeferencing, masks or a CRS it cannot be sure of.
    """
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
            # the size the header declares, before any of it is read (the raster, its float64 copy, the NaN mask)
            check_memory(float(np.prod(page.shape)) * (np.dtype(page.dtype).itemsize + 9),
                         f"{src}: reading {' x '.join(map(str, page.shape))} cells (the size its header declares)",
                         "crop it first (gdal_translate -srcwin), or read it with rasterio, which reads only "
                         f"the window of a crop: {GDAL_HINT}")
            raster = page.asarray()
    except InputError:
        raise
    except Exception as exc:  # tifffile raises TiffFileError, ValueError, ... (and needs imagecodecs for LZW)
        reason = f"not a readable TIFF file without GDAL ({exc}); rasterio reads every compression: {GDAL_HINT}"
        raise UnreadableFileError(f"{src}: {reason}", path=path, reason=reason) from None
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
    return increasing(x, y, z.T)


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
