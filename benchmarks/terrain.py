"""Terrain benchmark: large DEMs (fit time, spline-table memory), tile windows, .asc reading, local origin.

Run with ``make bench`` (or ``python benchmarks/terrain.py``).  Rows:

* ``fit``: DEMTerrain on an n x n grid (bicubic fit) and its span table (built once,
  when a simulator first needs it): wall time and the table's memory;
* ``window``: a 300 m x 300 m crop of a 3601 x 3601 GeoTIFF tile (1 m cells, tiled,
  Deflate), read through rasterio windows, against the full read;
* ``asc``: a 2000 x 2000 ESRI ASCII grid, by the numpy parser (no CRS file);
* ``origin``: the paper's vehicle for 6 s on problems/bumps.npz moved to UTM
  coordinates, with the automatic local origin and with none (origin = (0, 0)).
"""
from __future__ import annotations

import math
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmr_casadi.geometry.dem import DEMTerrain  # noqa: E402
from wmr_casadi.grids.files import read_dem, write_grid  # noqa: E402
from wmr_casadi.grids.rasters import rasterio_module  # noqa: E402
from wmr_casadi.models.vehicle import Vehicle  # noqa: E402
from wmr_casadi.simulation.vehicle import VehicleSimulator  # noqa: E402


def surface(n: int, h: float):
    x = h * np.arange(n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return x, x.copy(), 0.3 * np.sin(X / 7.0) * np.cos(Y / 5.0) + 0.01 * X


def timed(call):
    """Wall time of one call, then the peak of numpy/Python memory of a second (tracemalloc slows it)."""
    tic = time.perf_counter()
    call()
    wall = time.perf_counter() - tic
    tracemalloc.start()
    out = call()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return wall, peak, out


def fits(sizes=(250, 500, 1000)):
    print(f"{'fit':8s} {'grid':>11s} {'fit':>8s} {'span table':>11s} {'table MB':>9s}")
    for n in sizes:
        x, y, z = surface(n, 1.0)
        tic = time.perf_counter()
        t = DEMTerrain(x, y, z)
        fit = time.perf_counter() - tic
        tic = time.perf_counter()
        table = t.span_arrays()["table"]
        span = time.perf_counter() - tic
        print(f"{'':8s} {n:5d}x{n:<5d} {fit:7.2f}s {span:10.2f}s {table.nbytes / 1e6:9.1f}")


def window(tmp: Path):
    rio = rasterio_module()
    if rio is None:
        print("window   (rasterio not installed: pip install 'wmr-casadi[gdal]')")
        return
    from rasterio.transform import from_origin
    n = 3601
    p = tmp / "tile.tif"
    z = (np.add.outer(np.arange(n, dtype=np.float32), np.arange(n, dtype=np.float32)) * 0.01).astype(np.float32)
    with rio.open(p, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32", crs="EPSG:32632",
                  transform=from_origin(6.0e5, 5.4e6, 1.0, 1.0), tiled=True, blockxsize=256, blockysize=256,
                  compress="deflate") as ds:
        ds.write(z, 1)
    del z
    crop = ((601000.0, 601300.0), (5398000.0, 5398300.0))
    for label, opts in (("300 m", {"crop": crop}), ("full", {})):
        wall, peak, g = timed(lambda: read_dem(p, **opts))
        print(f"window   3601x3601 tile, {label:6s}: {len(g.x)} x {len(g.y)} points in {wall:6.3f} s, "
              f"peak {peak / 1e6:7.1f} MB (numpy)")


def asc(tmp: Path, n: int = 2000):
    x, y, z = surface(n, 0.5)
    p = write_grid(tmp / "big.asc", x, y, z)
    wall, peak, _ = timed(lambda: read_dem(p))
    print(f"asc      {n}x{n} ESRI ASCII grid (numpy parser): {wall:6.2f} s, peak {peak / 1e6:7.1f} MB")


def origin():
    d = np.load(ROOT / "problems" / "bumps.npz")
    shift = np.array([560012.0, 5400034.0])
    print(f"{'origin':8s} {'terrain':28s} {'steps':>7s} {'wall':>8s} {'closure':>9s}")
    for label, x, y, o in (("local grid", d["x"], d["y"], "auto"),
                           ("UTM, local origin (auto)", d["x"] + shift[0], d["y"] + shift[1], "auto"),
                           ("UTM, origin (0, 0)", d["x"] + shift[0], d["y"] + shift[1], (0.0, 0.0))):
        t = DEMTerrain(x, y, d["z"], origin=o)
        veh = Vehicle(t)
        start = (0.0, 0.5) if label == "local grid" else (shift[0], shift[1] + 0.5)
        pl = veh.place(x=start[0], y=start[1], heading=math.pi / 2)
        sim = VehicleSimulator(veh, [0.5, 0.4, 0.0])
        sim.simulate(pl, t_end=0.5, dt_out=0.05)  # warm-up: the model build is not timed
        tic = time.perf_counter()
        tr = sim.simulate(pl, t_end=6.0, dt_out=0.05)
        wall = time.perf_counter() - tic
        print(f"{'':8s} {label:28s} {tr.stats.get('steps', -1):7d} {1e3 * wall:6.0f}ms {tr.max_closure_residual():9.2e}")


def main():
    fits()
    with tempfile.TemporaryDirectory() as tmp:
        window(Path(tmp))
        asc(Path(tmp))
    origin()


if __name__ == "__main__":
    main()
