"""Paths of a run as GeoJSON, for GIS tools (QGIS, GDAL): the platform path and each wheel's contact path.

Coordinates are the terrain file's (the trajectory's arrays plus its origin),
``[x, y, z]`` in metres, in the terrain's CRS.  GeoJSON (RFC 7946) assumes
longitude and latitude; a projected CRS is named by the ``crs`` member of the
2008 specification, which QGIS and GDAL read.  A run without a CRS writes none
(local metres).
"""
from __future__ import annotations

import re
from typing import Any

import numpy as np

__all__ = ["path_geojson"]


def _crs_member(crs: str | None) -> dict | None:
    if not crs:
        return None
    m = re.fullmatch(r"EPSG:(\d+)", crs.strip(), re.IGNORECASE)
    name = f"urn:ogc:def:crs:EPSG::{m.group(1)}" if m else crs
    return {"type": "name", "properties": {"name": name}}


def _line(points: np.ndarray, props: dict) -> dict:
    pts = np.asarray(points, dtype=float)
    keep = np.all(np.isfinite(pts), axis=1)
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "LineString", "coordinates": pts[keep].round(6).tolist()}}


def path_geojson(traj: Any, name: str = "run") -> dict:
    """A GeoJSON FeatureCollection of the run's paths.

    Parameters
    ----------
    traj : Trajectory
        A wheel run (W = 1) or a vehicle run (with ``platform_p``).
    name : str
        Written as the collection's ``name``.

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "name", "crs"?, "features": [...]}``: for a
        vehicle first the LineString of P (``"path": "platform"``), then one
        LineString of the contact point per wheel (``"path": "contact"``,
        ``"wheel": 1..W``); coordinates (N, 3) in the file's coordinates.
    """
    files = traj.file_coordinates()
    features = []
    if files.get("platform_p") is not None:
        features.append(_line(files["platform_p"], {"path": "platform", "t_start": float(traj.t[0]),
                                                    "t_end": float(traj.t[-1])}))
    cp = files["contact_point"]
    for w in range(cp.shape[1]):
        features.append(_line(cp[:, w], {"path": "contact", "wheel": w + 1, "t_start": float(traj.t[0]),
                                         "t_end": float(traj.t[-1])}))
    out: dict = {"type": "FeatureCollection", "name": name}
    crs = _crs_member(getattr(traj, "crs", None))
    if crs is not None:
        out["crs"] = crs
    out["features"] = features
    return out
