"""Text DEM files: CSV (a point list, a labelled grid, or a matrix of heights) and ESRI ASCII grids, read and written.

The layouts are those of :mod:`wmr_casadi.grids.files`.  Errors name the file, the line and
the column of the first cell that is wrong.
"""
from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError, UnreadableFileError
from .checks import axes_for, increasing
from .rasters import GDAL_HINT

__all__ = ["read_csv", "read_asc", "write_csv", "write_asc"]

_GRID_HINT = ("resample them onto a regular grid first (for example with scipy.interpolate.griddata, "
              "or a GIS tool such as gdal_grid)")


def _text_lines(path: Path, src: str):
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise UnreadableFileError(f"{src}: not a text file", path=path, reason="not a text file") from None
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


def read_csv(path: Path, src: str, axes):
    """``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) from a CSV file: a point list, a labelled grid, or (with
    the caller's ``axes``, :func:`~.checks.axes_arg`) a matrix of heights.

    Raises
    ------
    UnreadableFileError
        Not a text file.
    InputError
        Empty, non-numeric cells, wrong column counts, points not on a grid.
    """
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
        x, y = axes_for(axes, z.shape, src)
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
    return increasing(x, y, zt.T)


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


def read_asc(path: Path, src: str, axes=None):
    """``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny) from an ESRI ASCII grid without a CRS file, NODATA as NaN;
    ``axes`` unused (the header gives them).

    Raises
    ------
    UnreadableFileError
        Not a text file.
    InputError
        A bad header or body, or a ``.prj`` next to the file (only GDAL reads it).
    """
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



def write_csv(path: Path, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
    """Write a grid (checked by the caller) as a CSV point list with the header ``x,y,z``, y varying fastest."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    np.savetxt(path, np.c_[X.ravel(), Y.ravel(), z.ravel()], delimiter=",", fmt="%.17g",
               header="x,y,z", comments="")


def write_asc(path: Path, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
    """Write a grid (checked by the caller) as an ESRI ASCII grid with ``xllcenter``, ``yllcenter``.

    Raises
    ------
    InputError
        The spacing is not one and the same along x and y.
    """
    d = np.r_[np.diff(x), np.diff(y)]
    cell = float((x[-1] - x[0]) / (len(x) - 1)) if len(x) > 1 else float(np.mean(d))
    if np.max(np.abs(d - cell)) > 1e-9 * max(cell, np.max(np.abs(np.r_[x, y]))):
        raise InputError(f"cannot write {str(path)!r}: an ESRI ASCII grid needs one uniform spacing along "
                         f"x and y, got steps from {d.min():g} to {d.max():g} m")
    head = (f"ncols {len(x)}\nnrows {len(y)}\nxllcenter {x[0]:.17g}\nyllcenter {y[0]:.17g}\n"
            f"cellsize {cell:.17g}\n")
    holes = np.isnan(z)
    if holes.any():  # a hole is NODATA, which every reader knows (GDAL reads `nan` as 0)
        nodata = -9999.0
        while np.any(z == nodata):
            nodata *= 10.0
        head += f"NODATA_value {nodata:.17g}\n"
        z = np.where(holes, nodata, z)
    with open(path, "w") as fh:
        fh.write(head)
        np.savetxt(fh, z[:, ::-1].T, fmt="%.17g")  # first row = largest y (north)
