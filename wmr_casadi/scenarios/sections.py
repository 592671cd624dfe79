"""The sections every scenario kind shares: [terrain] and [simulation]."""
from __future__ import annotations

import contextlib
import contextvars
import math
from pathlib import Path
from typing import Iterator
import numpy as np
from ..errors import InputError, InputTypeError, WmrError, describe, file_path
from ..simulation.integrators import IntegratorOptions
from ..geometry.dem import DEMTerrain
from ..geometry.expressions import ExpressionTerrain
from ..geometry.terrain import BicubicPatch, FlatTerrain, InclinedPlane, RampTerrain, Terrain
from .schema import Section


TERRAIN_KINDS = ("flat", "incline", "ramp", "bicubic_patch", "dem", "expression")


#: The progress reporter of the DEM fits of the scenario being read (set by :func:`terrain_progress`).
_FIT_PROGRESS: contextvars.ContextVar = contextvars.ContextVar("wmr_fit_progress", default=None)


@contextlib.contextmanager
def terrain_progress(progress) -> Iterator[None]:
    """Report the DEM fits of the terrains built in the block to ``progress`` (see :class:`DEMTerrain`).

    The file readers between :func:`~wmr_casadi.scenarios.loader.load_scenario` and
    :func:`build_terrain` need not pass it on.
    """
    token = _FIT_PROGRESS.set(progress)
    try:
        yield
    finally:
        _FIT_PROGRESS.reset(token)


def build_terrain(sec: Section, base: Path) -> Terrain:
    """Make the terrain described by a ``[terrain]`` section (files relative to ``base``); a DEM fit
    reports to the progress of :func:`terrain_progress`."""
    kind = sec.string("kind", required=True, allowed=TERRAIN_KINDS)
    try:
        if kind == "flat":
            t = FlatTerrain(sec.number("height", 0.0), domain=sec.domain())
        elif kind == "incline":
            t = InclinedPlane(math.radians(sec.number("slope_deg", required=True)),
                              downhill=sec.vector("downhill", 2, [1.0, 0.0]),
                              origin=sec.vector("origin", 3, [0.0, 0.0, 0.0]), domain=sec.domain())
        elif kind == "ramp":
            t = RampTerrain(math.radians(sec.number("slope_deg", required=True)),
                            crease_point=sec.vector("crease_point", 2, [0.0, 0.0]),
                            uphill=sec.vector("uphill", 2, [1.0, 0.0]),
                            blend=sec.number("blend", 0.2, positive=True),
                            height=sec.number("height", 0.0), domain=sec.domain())
        elif kind == "bicubic_patch":
            coeffs, points = sec.matrix("coeffs", (4, 4)), sec.matrix("points", (4, 4))
            xr = sec.vector("x_range", 2, [0.0, 1.0])
            yr = sec.vector("y_range", 2, [0.0, 1.0])
            if (coeffs is None) == (points is None):
                raise InputError(f"{sec.source}: [terrain] kind 'bicubic_patch' needs exactly one of "
                                 f"`coeffs` or `points` (4x4)")
            t = BicubicPatch(coeffs, xr, yr) if coeffs is not None else BicubicPatch.from_points(points, xr, yr)
        elif kind == "dem":
            file = sec.string("file", required=True)
            degree = sec.integer("degree", 3, allowed=(3, 5))
            file = file_path(file, f"{sec.source}: [terrain] `file`")  # a URL is no file name to join
            path = (base / file) if not file.is_absolute() else file
            t = DEMTerrain.from_file(path, degree=degree, progress=_FIT_PROGRESS.get(), **dem_file_options(sec))
        else:
            t = ExpressionTerrain(sec.string("z", required=True), domain=sec.domain())
    except WmrError as exc:
        msg = str(exc)
        if not msg.startswith(sec.source):
            msg = f"{sec.source}: [terrain] {msg}"
        raise type(exc)(msg) from None
    sec.done()
    return t


def _number_or_pair(sec: Section, key: str):
    """A positive number, or a list ``[for x, for y]`` of two; None if absent."""
    if isinstance(sec.raw(key), list):
        val = sec.vector(key, 2)
        if np.any(val <= 0):
            raise InputError(f"{sec.where(key)} must be > 0, got {val.tolist()}")
        return val
    return sec.number(key, positive=True)


def dem_file_options(sec: Section) -> dict:
    """Options of :func:`wmr_casadi.terrain_files.read_grid` from a ``[terrain] kind = "dem"`` section.

    Keys: ``origin = [x0, y0]`` and ``spacing = d`` or ``[dx, dy]`` (axes of a .npy file or
    a CSV matrix of heights, in the file's units), ``crop_x = [xmin, xmax]``, ``crop_y``,
    ``resample = d`` or ``[dx, dy]`` (m), ``z_scale``, ``xy_scale`` (file units to metres),
    ``band`` (number or name), ``crs = "EPSG:..."`` (reproject into), ``fill_holes = true``.
    """
    opts: dict = {}
    origin, spacing = sec.vector("origin", 2), _number_or_pair(sec, "spacing")
    if (origin is None) != (spacing is None):
        missing = "spacing" if spacing is None else "origin"
        raise InputError(f"{sec.source}: [{sec.name}] `origin` and `spacing` go together; `{missing}` is missing")
    if origin is not None:
        opts.update(origin=origin, spacing=spacing)
    crop = []
    for key in ("crop_x", "crop_y"):
        r = sec.vector(key, 2)
        if r is not None and not r[0] < r[1]:
            raise InputError(f"{sec.where(key)} must be [min, max] with min < max, got {r.tolist()}")
        crop.append(r)
    if any(r is not None for r in crop):
        opts["crop"] = tuple(crop)
    resample = _number_or_pair(sec, "resample")
    if resample is not None:
        opts["resample"] = resample
    for key in ("z_scale", "xy_scale"):
        val = sec.number(key, positive=True)
        if val is not None:
            opts[key] = val
    band = sec.raw("band")
    if band is not None:
        opts["band"] = sec.string("band") if isinstance(band, str) else sec.integer("band")
    crs = sec.string("crs")
    if crs is not None:
        opts["crs"] = crs
    fill = sec.raw("fill_holes")
    if fill is not None:
        if not isinstance(fill, bool):
            raise InputTypeError(f"{sec.where('fill_holes')} must be true or false, got {describe(fill)}")
        opts["fill_holes"] = fill
    return opts


def simulation_section(data: dict, src: str, t_end_default: float):
    """Read ``[simulation]``: ``t_end``, ``dt_out`` and the integrator settings (every field of
    :class:`~wmr_casadi.simulation.integrators.IntegratorOptions`)."""
    sim = Section(data.get("simulation", {}), "simulation", src)
    t_end = sim.number("t_end", t_end_default, positive=True)
    dt_out = sim.number("dt_out", 0.01, positive=True)
    opts = integrator_options(sim)
    sim.done()
    if dt_out > t_end:
        raise InputError(f"{src}: [simulation] `dt_out` = {dt_out} must not exceed `t_end` = {t_end}")
    return t_end, dt_out, opts


def integrator_options(sec: Section) -> IntegratorOptions:
    """The integrator settings of a ``[simulation]`` section: every field of
    :class:`~wmr_casadi.simulation.integrators.IntegratorOptions`, by its name."""
    return sec.settings(IntegratorOptions)
