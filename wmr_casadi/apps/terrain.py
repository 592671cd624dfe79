"""``wmr terrain info FILE`` and ``wmr terrain show FILE --out PNG``; the path files of simulate and plan.

``info`` prints the driver, CRS, extent in metres, resolution, height range,
holes, the largest slope and the largest concave curvature against the
default wheel's ``1 / (r1 + r2)``.  ``show`` draws the hillshade map.
:func:`write_path_outputs` writes ``path.geojson`` and the path map of a run.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grids.files import read_dem
from ..grids.survey import grid_survey
from ..models.vehicle import VehicleParams
from ..results.geojson import path_geojson
from .outputs import out_path, replace_file, write_json

__all__ = ["add_terrain_commands", "cmd_terrain_info", "cmd_terrain_show", "write_path_outputs", "info_lines",
           "SHOW_EXTENSIONS"]

#: The image formats of ``wmr terrain show`` (matplotlib's writers, by the extension of --out).
SHOW_EXTENSIONS = (".png", ".pdf", ".svg")


def _options(args) -> dict:
    opts = {}
    if getattr(args, "band", None) is not None:
        opts["band"] = int(args.band) if str(args.band).isdigit() else args.band
    if getattr(args, "crs", None):
        opts["crs"] = args.crs
    return opts


def info_lines(path: str | Path, **options) -> list:
    """The lines ``wmr terrain info`` prints for a DEM file (``options`` as :func:`read_dem`'s)."""
    g = read_dem(path, keep_holes=True, **options)
    s = grid_survey(g.x, g.y, g.z)
    (x0, x1), (y0, y1) = s["extent"]
    (dx0, dx1), (dy0, dy1) = s["step"]
    p = VehicleParams()
    wheel = 1.0 / (p.r1 + p.r2)

    def step(a, b, n):
        if n < 2:
            return "none (one point)"
        # round-off of large coordinates (1e-9 m at 5e6 m) is no unevenness
        return f"{a:.6g} m" if math.isclose(a, b, rel_tol=1e-6) else f"{a:.6g} to {b:.6g} m"

    lines = [f"file {path}",
             f"driver {g.driver}",
             f"CRS {g.crs or 'none (coordinates taken as metres)'}",
             f"grid {s['shape'][0]} x {s['shape'][1]} points, x in [{x0:.10g}, {x1:.10g}] m, "
             f"y in [{y0:.10g}, {y1:.10g}] m ({x1 - x0:.6g} x {y1 - y0:.6g} m)",
             f"resolution dx {step(dx0, dx1, len(g.x))}, dy {step(dy0, dy1, len(g.y))}"]
    zr = s["z_range"]
    lines.append(f"heights {zr[0]:.6g} to {zr[1]:.6g} m" if zr else "heights: none (every cell is a hole)")
    if s["holes"]:
        hx, hy = s["first_hole"]
        lines.append(f"holes {s['holes']} cell(s), the first at (x, y) = ({hx:.10g}, {hy:.10g}); fill them with "
                     f"`fill_holes = true` in [terrain], or crop them away")
    else:
        lines.append("holes none")
    if s["max_slope"] is not None:
        ax, ay = s["max_slope_at"]
        lines.append(f"largest slope {math.degrees(s['max_slope']):.3g} deg at ({ax:.10g}, {ay:.10g})")
        cx, cy = s["max_concave_at"]
        k = s["max_concave"]
        verdict = ("a wheel touches the ground at a second point there" if k > wheel else
                   "below it everywhere: one contact point per wheel")
        lines.append(f"largest concave curvature {k:.4g} 1/m at ({cx:.10g}, {cy:.10g}); the default wheel's "
                     f"1/(r1 + r2) = {wheel:.4g} 1/m (r1 = {p.r1:g}, r2 = {p.r2:g} m): {verdict}")
    return lines


def cmd_terrain_info(args) -> int:
    for line in info_lines(args.file, **_options(args)):
        print(line)
    return 0


def cmd_terrain_show(args) -> int:
    import matplotlib.pyplot as plt
    from ..viz.maps import terrain_map
    out = out_path(args.out)
    g = read_dem(args.file, keep_holes=True, **_options(args))
    src = f"DEM file {str(args.file)!r}"
    if len(g.x) < 2 or len(g.y) < 2:
        raise InputError(f"{src}: holds {len(g.x)} x {len(g.y)} grid point(s); a map needs at least 2 x 2 "
                         f"(`wmr terrain info` shows what it holds)")
    if not np.isfinite(g.z).any():
        raise InputError(f"{src}: every one of its {g.z.size} cells is a hole (NODATA, masked or NaN): there is "
                         f"no height to show (`wmr terrain info` shows what it holds)")
    fig = terrain_map(g.x, g.y, g.z, title=Path(args.file).name, crs=g.crs)
    out = replace_file(out, lambda tmp: fig.savefig(tmp, dpi=130), extensions=SHOW_EXTENSIONS)
    plt.close(fig)
    print(f"wrote {out}: hillshade of {len(g.x)} x {len(g.y)} points with contours and a scale bar")
    return 0


def add_terrain_commands(tsub) -> None:
    """Add ``info`` and ``show`` to the ``wmr terrain`` sub-parsers ``tsub``."""
    i = tsub.add_parser("info", help="what a DEM file holds: driver, CRS, extent, resolution, heights, holes, "
                                     "slope, curvature")
    s = tsub.add_parser("show", help="draw a DEM file: hillshade, contours, scale bar")
    for p in (i, s):
        p.add_argument("file", help="DEM file (.npz, .asc, GeoTIFF, .hgt, ... any raster GDAL reads)")
        p.add_argument("--band", default=None, help="raster band number or name (default 1)")
        p.add_argument("--crs", default=None, help="projected CRS to reproject into (e.g. EPSG:32632)")
    s.add_argument("--out", required=True, help="output image (.png, .pdf or .svg)")
    i.set_defaults(func=cmd_terrain_info)
    s.set_defaults(func=cmd_terrain_show)


def write_path_outputs(traj, folder: Path, map_name: str | None = "path_map.png") -> list:
    """Write ``path.geojson`` (paths in the DEM's CRS) and, on a DEM terrain, the path over its hillshade.

    Parameters
    ----------
    traj : Trajectory
    folder : Path
        The output folder.
    map_name : str or None
        File name of the map; None: no map (``wmr simulate --no-figures``).

    Returns
    -------
    list of str
        The names of the files written.
    """
    folder = Path(folder)
    write_json(folder / "path.geojson", path_geojson(traj, name="path"), indent=None)  # thousands of points
    names = ["path.geojson"]
    terrain = traj.terrain
    if map_name is not None and terrain is not None and hasattr(terrain, "z") and len(traj.t):
        from ..viz.canvas import close_figure, save_png
        from ..viz.maps import terrain_map
        files = traj.file_coordinates()
        o = traj.origin
        paths = {}
        if "platform_p" in files:
            paths["P"] = files["platform_p"]
        for w in range(files["contact_point"].shape[1]):
            paths[f"contact {w + 1}"] = files["contact_point"][:, w]
        fig = terrain_map(terrain.x + o[0], terrain.y + o[1], terrain.z, paths=paths, title="path over the terrain",
                          crs=traj.crs)
        save_png(fig, folder / map_name)  # a hillshade: zlib level 6 took half the time
        close_figure(fig)
        names.append(map_name)
    return names
