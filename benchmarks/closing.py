"""Closing benchmark: the planning surface (wmr_casadi.grids.closing) of rough, rocky DEMs.

Run with ``make bench`` (or ``python benchmarks/closing.py``); numpy only, one process.  The ground
is the issue's rocky field: a Gaussian random field (RMS 3.5 cm, correlation 0.5 m) with one stone
(3-9 cm high, 5-10 cm wide) per 0.5 m^2.  The wheel is the paper's (R = r1 + r2 = 0.3 m), the ball
R' = 1.2 R.  Columns: the ball offsets (R', R), the closing by R' (dilation and erosion), the bound
(two dilations by R), the whole ``close_grid`` call, its peak numpy memory (tracemalloc, on a
second call), the bound and the largest fill.
"""
from __future__ import annotations

import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmr_casadi.grids.closing import ball_offsets, close_grid, dilate, erode  # noqa: E402
from wmr_casadi.grids.generate import add_rocks, generate_terrain  # noqa: E402

R, E = 0.3, 0.2
CASES = (("10 m at 2 cm", 10.0, 0.02), ("5 m at 1 cm", 5.0, 0.01), ("20 m at 2 cm", 20.0, 0.02))


def field(side: float, step: float):
    x, y, z = generate_terrain((0.0, side - step, 0.0, side - step), step, 0.035, 0.5, seed=1)
    return x, y, add_rocks(x, y, z, int(2 * side * side), seed=1)


def main():
    print(f"{'closing':14s} {'grid':>11s} {'offsets':>10s} {'closing':>8s} {'bound':>7s} {'total':>7s} "
          f"{'peak MB':>8s} {'bound mm':>9s} {'fill mm':>8s}")
    for label, side, step in CASES:
        x, y, z = field(side, step)
        n_big = len(ball_offsets((step, step), (1 + E) * R, z.shape)[0])
        n_small = len(ball_offsets((step, step), R, z.shape)[0])
        tic = time.perf_counter()
        closed = erode(dilate(z, (step, step), (1 + E) * R), (step, step), (1 + E) * R)
        t_close = time.perf_counter() - tic
        tic = time.perf_counter()
        dilate(closed, (step, step), R) - dilate(z, (step, step), R)
        t_bound = time.perf_counter() - tic
        tic = time.perf_counter()
        surf = close_grid(x, y, z, R, margin=E)
        t_total = time.perf_counter() - tic
        tracemalloc.start()
        close_grid(x, y, z, R, margin=E)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"{label:14s} {z.shape[0]:5d}x{z.shape[1]:<5d} {n_big:5d}/{n_small:<4d} {t_close:7.2f}s "
              f"{t_bound:6.2f}s {t_total:6.2f}s {peak / 1e6:8.1f} {1e3 * surf.bound:9.1f} {1e3 * surf.max_fill:8.1f}")


if __name__ == "__main__":
    main()
