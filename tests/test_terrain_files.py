"""Terrain files (wmr_casadi.terrain_files), the random terrain generator and `wmr terrain generate`.

Every format is written here by hand, with the format's own conventions (ESRI
rows north to south, GeoTIFF row 0 at the top, ...), from one grid of random
heights on an asymmetric grid (9 x 7 points), so that a transposed or flipped
reader gives a different surface.  The grid values are multiples of 1/4 and
the heights are written with 17 significant digits, so a correct reader
returns exactly the arrays of the .npz and the DEM splines agree to round-off
(1e-12).
"""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import tifffile
from wmr_casadi.apps import cli
from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.scenarios.schema import Section
from wmr_casadi.scenarios.sections import build_terrain
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.grids.files import read_grid, resample_grid, write_grid
from wmr_casadi.grids.generate import generate_terrain
from helpers import write_toml


X = 1.0 + 0.25 * np.arange(9)        # 1.0 .. 3.0
Y = -2.0 + 0.25 * np.arange(7)       # -2.0 .. -0.5
Z = np.random.default_rng(7).normal(0.0, 0.05, (9, 7))
H = 0.25
TOL = 1e-12


def off_grid_points(n=12, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(X[0], X[-1], n), rng.uniform(Y[0], Y[-1], n)


@pytest.fixture(scope="module")
def reference():
    """DEMTerrain of the .npz, its heights and upward normals at random off-grid points."""
    t = DEMTerrain(X, Y, Z)
    px, py = off_grid_points()
    normals = np.array([t.evaluate(a, b)["F"][:, 2] for a, b in zip(px, py)])
    return t.height(px, py), normals


def same_surface(terrain, reference):
    px, py = off_grid_points()
    h_ref, n_ref = reference
    np.testing.assert_allclose(terrain.height(px, py), h_ref, rtol=0, atol=TOL)
    normals = np.array([terrain.evaluate(a, b)["F"][:, 2] for a, b in zip(px, py)])
    np.testing.assert_allclose(normals, n_ref, rtol=0, atol=TOL)


def fmt(v):
    return f"{v:.17g}"


# --------------------------------------------------------------------------
# writers with each format's own conventions (independent of write_grid)
# --------------------------------------------------------------------------

def write_npz(p):
    np.savez(p, x=X, y=Y, z=Z)


def write_npy(p):
    np.save(p, Z)


def write_csv_matrix(p):
    np.savetxt(p, Z, delimiter=",", fmt="%.17g")  # line i = x[i], column j = y[j]


def write_csv_labelled(p):
    lines = ["y\\x," + ",".join(fmt(v) for v in X)]
    for j in range(len(Y) - 1, -1, -1):           # map layout: north (largest y) first
        lines.append(fmt(Y[j]) + "," + ",".join(fmt(Z[i, j]) for i in range(len(X))))
    p.write_text("\n".join(lines) + "\n")


def write_csv_points(p, header="z,x,y", seed=0):
    pts = [(Z[i, j], X[i], Y[j]) for i in range(len(X)) for j in range(len(Y))]
    order = np.random.default_rng(seed).permutation(len(pts))   # any row order
    lines = ([header] if header else []) + [",".join(fmt(v) for v in pts[k]) for k in order]
    p.write_text("\n".join(lines) + "\n")


def write_csv_points_noheader(p):
    pts = [(X[i], Y[j], Z[i, j]) for j in range(len(Y)) for i in range(len(X))]
    p.write_text("# exported points\n" + "\n".join(",".join(fmt(v) for v in q) for q in pts) + "\n")


def asc_text(z, x, y, corner=True, nodata=None, scale=1.0):
    """ESRI ASCII grid: first data row = largest y; each row west to east."""
    cs = (x[1] - x[0]) / scale
    head = [f"ncols {len(x)}", f"nrows {len(y)}"]
    if corner:
        head += [f"xllcorner {fmt(x[0] / scale - cs / 2)}", f"yllcorner {fmt(y[0] / scale - cs / 2)}"]
    else:
        head += [f"XLLCENTER {fmt(x[0] / scale)}", f"YLLCENTER {fmt(y[0] / scale)}"]
    head.append(f"cellsize {fmt(cs)}")
    if nodata is not None:
        head.append(f"NODATA_value {nodata}")
    rows = [" ".join(fmt(z[i, j] / scale) for i in range(len(x))) for j in range(len(y) - 1, -1, -1)]
    return "\n".join(head + rows) + "\n"


def write_asc(p):
    p.write_text(asc_text(Z, X, Y, nodata=-9999))


def write_asc_center(p):
    p.write_text(asc_text(Z, X, Y, corner=False))


def write_tif_area(p):
    # row 0 = north; the tie point is the top-left corner of the top-left pixel (pixel is area)
    raster = Z[:, ::-1].T.copy()
    tags = [(33550, "d", 3, (H, H, 0.0), False),
            (33922, "d", 6, (0.0, 0.0, 0.0, X[0] - H / 2, Y[-1] + H / 2, 0.0), False)]
    tifffile.imwrite(p, raster, extratags=tags)


def write_tif_point(p):
    # pixel is point (GTRasterTypeGeoKey 1025 = 2): the tie point is the centre of pixel (2, 1)
    raster = Z[:, ::-1].T.copy()
    geokeys = (1, 1, 0, 1, 1025, 0, 1, 2)
    tags = [(33550, "d", 3, (H, H, 0.0), False),
            (33922, "d", 6, (2.0, 1.0, 0.0, X[2], Y[-2], 0.0), False),
            (34735, "H", len(geokeys), geokeys, False)]
    tifffile.imwrite(p, raster, extratags=tags)


AXES = {"origin": (1.0, -2.0), "spacing": 0.25}
FORMATS = {
    "npz": ("g.npz", write_npz, {}),
    "npy_origin": ("g.npy", write_npy, AXES),
    "npy_xy": ("g.npy", write_npy, {"x": X, "y": Y}),
    "csv_matrix": ("g.csv", write_csv_matrix, AXES),
    "csv_labelled": ("g.csv", write_csv_labelled, {}),
    "csv_points_header": ("g.csv", write_csv_points, {}),
    "csv_points_plain": ("g.csv", write_csv_points_noheader, {}),
    "asc_corner": ("g.asc", write_asc, {}),
    "asc_center": ("g.asc", write_asc_center, {}),
    "tif_area": ("g.tif", write_tif_area, {}),
    "tiff_point": ("g.tiff", write_tif_point, {}),
}


@pytest.mark.parametrize("name", list(FORMATS))
def test_every_format_loads_to_the_surface_of_the_npz(tmp_path, name, reference):
    fname, writer, opts = FORMATS[name]
    path = tmp_path / fname
    writer(path)
    x, y, z = read_grid(path, **opts)
    np.testing.assert_allclose(x, X, rtol=0, atol=TOL)
    np.testing.assert_allclose(y, Y, rtol=0, atol=TOL)
    np.testing.assert_allclose(z, Z, rtol=0, atol=TOL)
    same_surface(DEMTerrain.from_file(path, **opts), reference)


def test_asc_rows_run_north_to_south_on_an_asymmetric_grid(tmp_path):
    p = tmp_path / "a.asc"
    p.write_text("ncols 4\nnrows 3\nxllcorner 10\nyllcorner 20\ncellsize 2\n"
                 "1 2 3 4\n5 6 7 8\n9 10 11 12\n")
    x, y, z = read_grid(p)
    np.testing.assert_array_equal(x, [11, 13, 15, 17])   # cell centres: corner + cellsize / 2
    np.testing.assert_array_equal(y, [21, 23, 25])
    assert z.shape == (4, 3)
    assert z[0, 2] == 1 and z[3, 2] == 4                  # first row: north (y = 25), west to east
    assert z[0, 0] == 9 and z[3, 0] == 12                 # last row: south (y = 21)
    assert z[1, 1] == 6


def test_geotiff_with_unequal_pixel_sizes(tmp_path):
    p = tmp_path / "a.tif"
    raster = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])   # 2 rows (north first), 3 columns
    tifffile.imwrite(p, raster, extratags=[(33550, "d", 3, (0.5, 2.0, 0.0), False),
                                           (33922, "d", 6, (0.0, 0.0, 0.0, 100.0, 50.0, 0.0), False)])
    x, y, z = read_grid(p)
    np.testing.assert_array_equal(x, [100.25, 100.75, 101.25])
    np.testing.assert_array_equal(y, [47.0, 49.0])
    np.testing.assert_array_equal(z, [[4.0, 1.0], [5.0, 2.0], [6.0, 3.0]])


def test_unit_scales_convert_feet_to_metres(tmp_path, reference):
    ft = 0.3048
    p = tmp_path / "feet.asc"
    p.write_text(asc_text(Z, X, Y, corner=False, scale=ft))
    x, y, z = read_grid(p, z_scale=ft, xy_scale=ft)
    np.testing.assert_allclose(x, X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y, Y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(z, Z, rtol=0, atol=1e-12)
    x, y, z = read_grid(p)                                # unscaled: the file's numbers
    np.testing.assert_allclose(x, X / ft, rtol=1e-13)
    np.testing.assert_allclose(z, Z / ft, rtol=1e-13)


def test_other_extensions_are_read_as_npz(tmp_path):
    with open(tmp_path / "g.dem", "wb") as fh:
        np.savez(fh, x=X, y=Y, z=Z)
    x, y, z = read_grid(tmp_path / "g.dem")
    np.testing.assert_array_equal(z, Z)


def test_write_grid_round_trip(tmp_path):
    for ext in (".npz", ".asc", ".csv"):
        p = write_grid(tmp_path / f"w{ext}", X, Y, Z)
        x, y, z = read_grid(p)
        np.testing.assert_allclose(x, X, rtol=0, atol=TOL)
        np.testing.assert_allclose(y, Y, rtol=0, atol=TOL)
        np.testing.assert_array_equal(z, Z)


# --------------------------------------------------------------------------
# crop and resample
# --------------------------------------------------------------------------

def test_crop_keeps_the_grid_points_inside(tmp_path):
    p = tmp_path / "g.npz"
    write_npz(p)
    x, y, z = read_grid(p, crop=((1.5, 2.5), (-1.5, -0.75)))
    np.testing.assert_array_equal(x, X[2:7])
    np.testing.assert_array_equal(y, Y[2:6])
    np.testing.assert_array_equal(z, Z[2:7, 2:6])
    x, y, z = read_grid(p, crop=(None, (-1.1, 0.0)))       # y only; -1.1 is between grid lines
    np.testing.assert_array_equal(x, X)
    np.testing.assert_array_equal(y, Y[4:])


def test_crop_removes_a_hole_at_the_edge(tmp_path):
    z = Z.copy()
    z[0, 3] = np.nan
    np.savez(tmp_path / "h.npz", x=X, y=Y, z=z)
    with pytest.raises(InputError, match="no height"):
        read_grid(tmp_path / "h.npz")
    x, _, zc = read_grid(tmp_path / "h.npz", crop=((1.25, 3.0), None))
    np.testing.assert_array_equal(x, X[1:])
    np.testing.assert_array_equal(zc, Z[1:])


def bicubic(x, y):
    a = np.array([[0.3, -0.2, 0.1, 0.02], [0.1, 0.05, -0.03, 0.01],
                  [-0.04, 0.02, 0.01, -0.005], [0.01, -0.003, 0.002, 0.001]])
    return sum(a[i, j] * x ** i * y ** j for i in range(4) for j in range(4))


def test_resample_reproduces_a_bicubic_polynomial(tmp_path):
    p = tmp_path / "poly.npz"
    np.savez(p, x=X, y=Y, z=bicubic(X[:, None], Y[None, :]))
    x, y, z = read_grid(p, resample=0.1)
    np.testing.assert_allclose(x, 1.0 + 0.1 * np.arange(21), rtol=0, atol=1e-14)  # 1.0 .. 3.0
    np.testing.assert_allclose(y, -2.0 + 0.1 * np.arange(16), rtol=0, atol=1e-14)  # -2.0 .. -0.5
    np.testing.assert_allclose(z, bicubic(x[:, None], y[None, :]), rtol=0, atol=1e-12)
    x, y, z = read_grid(p, resample=(0.3, 0.4))             # steps that do not divide the extent
    np.testing.assert_allclose(x, 1.0 + 0.3 * np.arange(7), rtol=0, atol=1e-14)    # last 2.8 <= 3.0
    np.testing.assert_allclose(y, -2.0 + 0.4 * np.arange(4), rtol=0, atol=1e-14)   # last -0.8 <= -0.5
    np.testing.assert_allclose(z, bicubic(x[:, None], y[None, :]), rtol=0, atol=1e-12)


def test_resample_evaluates_the_dem_spline():
    xn, yn, zn = resample_grid(X, Y, Z, 0.1)
    t = DEMTerrain(X, Y, Z)        # independent evaluation: CasADi's B-spline of the same fit
    np.testing.assert_allclose(zn, t.height(xn[:, None], yn[None, :]), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------

def test_scattered_points_are_not_a_grid(tmp_path):
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 5, (60, 3))
    p = tmp_path / "scatter.csv"
    p.write_text("x,y,z\n" + "\n".join(",".join(map(str, r)) for r in pts))
    with pytest.raises(InputError) as err:
        read_grid(p)
    msg = str(err.value)
    assert "scatter.csv" in msg and "not on a regular grid" in msg
    assert "60 points have 60 distinct x and 60 distinct y" in msg
    assert "griddata" in msg and "resample them onto a regular grid first" in msg


def test_point_list_with_a_missing_point_names_it(tmp_path):
    p = tmp_path / "m.csv"
    write_csv_points(p)
    lines = p.read_text().splitlines()
    gone = [ln for ln in lines[1:] if ln.split(",")[1:] == [fmt(X[4]), fmt(Y[2])]]
    assert len(gone) == 1
    p.write_text("\n".join(ln for ln in lines if ln != gone[0]))
    with pytest.raises(InputError, match=r"9 x 7 grid but 1 grid point\(s\) are missing, the first at "
                                         r"\(x, y\) = \(2, -1.5\)"):
        read_grid(p)


def test_duplicate_point_is_named(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text("x,y,z\n0,0,1\n1,0,1\n0,1,1\n0,0,2\n1,1,3\n")
    with pytest.raises(InputError, match=r"\(x, y\) = \(0, 0\) appears more than once \(lines 2 and 5\)"):
        read_grid(p)


def test_nan_hole_names_count_index_and_coordinates(tmp_path):
    z = Z.copy()
    z[3, 2] = np.nan
    z[6, 5] = np.nan
    np.savez(tmp_path / "hole.npz", x=X, y=Y, z=z)
    with pytest.raises(InputError) as err:
        read_grid(tmp_path / "hole.npz")
    msg = str(err.value)
    assert "hole.npz: `z` must be finite, but 2 grid cell(s) have no height" in msg
    assert "index (i, j) = (3, 2), (x, y) = (1.75, -1.5)" in msg


def test_asc_nodata_is_a_hole(tmp_path):
    text = asc_text(Z, X, Y, nodata=-9999).splitlines()
    # data row 0 is y[-1]; put NODATA at column 2 of the second data row: (x[2], y[-2])
    first_data = 6
    cells = text[first_data + 1].split()
    cells[2] = "-9999"
    text[first_data + 1] = " ".join(cells)
    (tmp_path / "n.asc").write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"1 grid cell\(s\) have no height .* index \(i, j\) = \(2, 5\), "
                                         r"\(x, y\) = \(1.5, -0.75\)"):
        read_grid(tmp_path / "n.asc")


@pytest.mark.parametrize("name, text, opts, pattern", [
    ("cols.csv", "x,y,z\n0,0,1\n1,0,2,5\n", {},
     r"cols.csv'?: line 3 has 4 columns; a point list needs 3 columns x, y, z"),
    ("nonnum.csv", "x,y,z\n0,0,1\n1,abc,2\n", {}, r"nonnum.csv'?: line 3, column 2: 'abc' is not a number"),
    ("emptycell.csv", "0,0,1\n1,,2\n", {}, r"line 2, column 2: an empty cell"),
    ("empty.csv", "\n# nothing\n", {}, r"empty.csv'?: empty file"),
    ("wide.csv", "1,2,3,4\n5,6,7,8\n", {}, r"4 columns of numbers and no axes"),
    ("header.csv", "east,north,height\n0,0,1\n", {}, r"header .* a point list has the header x, y, z"),
    ("matrix.csv", "1,2,3,4\n5,6,7\n", AXES, r"line 2 has 3 columns; the first row has 4"),
    ("ragged.csv", "y\\x,0,1,2\n0,1,2,3\n1,4,5\n", {}, r"line 3 has 3 columns; the header \(line 1\) has 4"),
    ("npy.npy", None, {}, r"holds only the heights z .* `origin`"),
    ("g.xyz", "0 0 1\n", {}, r"unknown extension '.xyz' \(allowed: .npz, .npy, .csv, .asc, .tif, .tiff[^)]*\), "
                              r"and not a readable .npz file either"),
    ("count.asc", "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n", {},
     r"line 7 has 2 values where ncols = 3; the file has 5 heights, the header says nrows x ncols = 2 x 3 = 6"),
    ("key.asc", "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nfoo 2\n1 2 3\n4 5 6\n", {},
     r"line 6: unknown header key 'foo'"),
    ("nox.asc", "ncols 3\nnrows 2\nyllcorner 0\ncellsize 1\n1 2 3\n4 5 6\n", {},
     r"needs xllcorner or xllcenter"),
    ("empty.asc", "", {}, r"empty.asc'?: empty file"),
    ("axes.asc", "ncols 1\n", AXES, r"a \.asc file holds its own axes"),
    ("bad.tif", "not a tiff", {}, r"bad.tif'?: not a readable TIFF file"),
])
def test_bad_files_get_clear_errors(tmp_path, name, text, opts, pattern):
    p = tmp_path / name
    if text is None:
        np.save(p, Z)
    else:
        p.write_text(text)
    with pytest.raises(InputError, match=pattern):
        read_grid(p, **opts)


def test_bad_options_are_named(tmp_path):
    p = tmp_path / "g.npz"
    write_npz(p)
    with pytest.raises(InputError, match=r"`xy_scale` must be a finite number > 0, got -1"):
        read_grid(p, xy_scale=-1)
    with pytest.raises(InputError, match=r"`crop\[0\]` must be a range \(min, max\)"):
        read_grid(p, crop=((2.0, 1.0), None))
    with pytest.raises(InputError, match=r"`crop\[1\]` = \(5, 6\) keeps 0 grid point\(s\) along y; "
                                         r"the data covers y in \[-2, -0.5\]"):
        read_grid(p, crop=(None, (5.0, 6.0)))
    with pytest.raises(InputError, match=r"`resample` must be a finite number > 0, got 0"):
        read_grid(p, resample=0)
    with pytest.raises(InputError, match=r"give both `origin` and `spacing`"):
        read_grid(tmp_path / "g.npz", origin=(0, 0))
    np.save(tmp_path / "z.npy", Z)
    with pytest.raises(InputError, match=r"shape \(9, 7\) but len\(x\), len\(y\) = 7, 9"):
        read_grid(tmp_path / "z.npy", x=Y, y=X)


@pytest.mark.parametrize("gdal", [True, False], ids=["rasterio", "numpy"])
def test_geotiff_nodata_and_unsupported_georeferencing(tmp_path, monkeypatch, gdal):
    if not gdal:
        monkeypatch.setitem(sys.modules, "rasterio", None)   # the numpy reader, as without the gdal extra
    raster = Z[:, ::-1].T.copy()
    raster[0, 4] = -9999.0                                 # top row = y[-1], column 4 = x[4]
    geo = [(33550, "d", 3, (H, H, 0.0), False),
           (33922, "d", 6, (0.0, 0.0, 0.0, X[0] - H / 2, Y[-1] + H / 2, 0.0), False)]
    tifffile.imwrite(tmp_path / "n.tif", raster, extratags=geo + [(42113, "s", 0, "-9999", False)])
    with pytest.raises(InputError, match=r"1 grid cell\(s\) have no height .* index \(i, j\) = \(4, 6\), "
                                         r"\(x, y\) = \(2, -0.5\)"):
        read_grid(tmp_path / "n.tif")
    rotated = np.eye(4)
    rotated[0, :2], rotated[1, :2] = (0.6, -0.8), (0.8, 0.6)   # a turn of 53 degrees
    matrix = (34264, "d", 16, tuple(rotated.ravel()), False)
    tifffile.imwrite(tmp_path / "m.tif", raster, extratags=[matrix])
    with pytest.raises(InputError, match=r"m.tif'?: .*rotated or sheared"):
        read_grid(tmp_path / "m.tif")
    if gdal:  # GDAL reads band 1 of an RGB image (tests/test_rasters.py); the numpy reader refuses it
        return
    tifffile.imwrite(tmp_path / "rgb.tif", np.zeros((7, 9, 3), np.uint8), extratags=geo)
    with pytest.raises(InputError, match=r"one band of heights, got an image of shape \(7, 9, 3\)"):
        read_grid(tmp_path / "rgb.tif")


def test_geotiff_without_tifffile_names_the_extra(tmp_path, monkeypatch):
    p = tmp_path / "g.tif"
    write_tif_area(p)
    monkeypatch.setitem(sys.modules, "tifffile", None)   # import tifffile now raises ImportError
    monkeypatch.setitem(sys.modules, "rasterio", None)   # and rasterio, which would read it
    with pytest.raises(InputError, match=r"g.tif'?: reading GeoTIFF needs the optional package tifffile: "
                                         r"pip install 'wmr-casadi\[geotiff\]'"):
        read_grid(p)


# --------------------------------------------------------------------------
# scenario keys
# --------------------------------------------------------------------------

def terrain_from(tmp_path, **keys):
    return build_terrain(Section(dict(kind="dem", **keys), "terrain", "s.toml"), tmp_path)


def test_scenario_dem_accepts_the_formats_and_options(tmp_path, reference):
    write_npy(tmp_path / "g.npy")
    same_surface(terrain_from(tmp_path, file="g.npy", origin=[1.0, -2.0], spacing=0.25), reference)
    same_surface(terrain_from(tmp_path, file="g.npy", origin=[1, -2], spacing=[0.25, 0.25]), reference)
    write_asc(tmp_path / "g.asc")
    same_surface(terrain_from(tmp_path, file="g.asc", degree=3), reference)
    t = terrain_from(tmp_path, file="g.asc", crop_x=[1.5, 2.5], crop_y=[-1.5, -0.75], degree=3)
    assert t.domain == ((1.5, 2.5), (-1.5, -0.75))
    np.savez(tmp_path / "poly.npz", x=X, y=Y, z=bicubic(X[:, None], Y[None, :]))
    t = terrain_from(tmp_path, file="poly.npz", resample=0.1)
    np.testing.assert_allclose(t.x, 1.0 + 0.1 * np.arange(21), atol=1e-14)
    ft = 0.3048
    (tmp_path / "feet.asc").write_text(asc_text(Z, X, Y, scale=ft))
    t = terrain_from(tmp_path, file="feet.asc", z_scale=ft, xy_scale=ft)
    np.testing.assert_allclose(t.z, Z, atol=1e-12)


@pytest.mark.parametrize("keys, pattern", [
    (dict(file="g.npy", origin=[1.0, -2.0], spacing=-0.25), r"s.toml: \[terrain\] `spacing` must be > 0, got -0.25"),
    (dict(file="g.npy", origin=[1.0, -2.0], spacing=[0.25, 0.0]),
     r"s.toml: \[terrain\] `spacing` must be > 0, got \[0.25, 0.0\]"),
    (dict(file="g.npy", origin=[1.0], spacing=0.25), r"s.toml: \[terrain\] `origin` must be a list of 2 numbers"),
    (dict(file="g.npy", spacing=0.25), r"s.toml: \[terrain\] `origin` and `spacing` go together; `origin` is missing"),
    (dict(file="g.npy"), r"s.toml: \[terrain\] DEM file .*g.npy'?: a .npy file holds only the heights"),
    (dict(file="g.npz", crop_x=[2.0, 1.0]), r"s.toml: \[terrain\] `crop_x` must be \[min, max\] with min < max"),
    (dict(file="g.npz", crop_y="all"), r"s.toml: \[terrain\] `crop_y` must be a list of 2 numbers"),
    (dict(file="g.npz", resample=0), r"s.toml: \[terrain\] `resample` must be > 0, got 0"),
    (dict(file="g.npz", z_scale="ft"), r"s.toml: \[terrain\] `z_scale` must be a number, got 'ft'"),
    (dict(file="g.npz", xy_scale=-3.0), r"s.toml: \[terrain\] `xy_scale` must be > 0, got -3.0"),
    (dict(file="g.npz", origin=[0.0, 0.0], spacing=1.0), r"s.toml: \[terrain\] DEM file .* holds its own axes"),
    (dict(file="g.npz", crop=[1, 2]), r"s.toml: \[terrain\] has unknown key\(s\) 'crop'; allowed: .*crop_x"),
])
def test_scenario_keys_are_validated(tmp_path, keys, pattern):
    write_npy(tmp_path / "g.npy")
    write_npz(tmp_path / "g.npz")
    with pytest.raises((InputError, InputTypeError), match=pattern):
        terrain_from(tmp_path, **keys)


def wheel_scenario(tmp_path, terrain):
    return write_toml(tmp_path / "w.toml", {
        "wheel": {"r1": 0.05, "r2": 0.25}, "terrain": terrain, "motion": {"omega": [1.0, 0.0, 0.5]},
        "initial": {"ug": 2.0, "vg": -1.25}, "simulation": {"t_end": 0.1, "dt_out": 0.05}})


def test_wheel_scenario_on_an_asc_terrain(tmp_path, reference):
    write_asc(tmp_path / "g.asc")
    scen = load_scenario(wheel_scenario(tmp_path, {"kind": "dem", "file": "g.asc"}))
    same_surface(scen.terrain, reference)


def test_cli_bad_terrain_file_is_one_error_line(tmp_path, capsys):
    pts = np.random.default_rng(2).uniform(0, 5, (40, 3))
    (tmp_path / "scatter.csv").write_text("\n".join(",".join(map(str, r)) for r in pts))
    path = wheel_scenario(tmp_path, {"kind": "dem", "file": "scatter.csv"})
    rc = cli.main(["simulate", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc != 0
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wmr: error:"), err
    assert "scatter.csv" in lines[0] and "not on a regular grid" in lines[0] and "Traceback" not in err


# --------------------------------------------------------------------------
# generator
# --------------------------------------------------------------------------

def test_generator_is_reproducible_by_seed():
    a = generate_terrain((0, 5, 0, 4), 0.1, 0.02, 0.5, seed=4)
    b = generate_terrain((0, 5, 0, 4), 0.1, 0.02, 0.5, seed=4)
    c = generate_terrain((0, 5, 0, 4), 0.1, 0.02, 0.5, seed=5)
    np.testing.assert_allclose(a[0], 0.1 * np.arange(51), atol=1e-14)
    np.testing.assert_allclose(a[1], 0.1 * np.arange(41), atol=1e-14)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)
    assert np.max(np.abs(a[2] - c[2])) > 0.01


def lattice_rho(mx, my, d, ell):
    return np.exp(-((mx * d) ** 2 + (my * d) ** 2) / ell ** 2)


def test_generator_matches_rms_and_correlation_length():
    """Sample RMS and correlation length against the requested ones, within 4 standard errors.

    The standard errors follow from the requested covariance alone, rho(r) = exp(-r^2/ell^2)
    on the lattice (sums over lags m, N grid points, N_h pairs at lag h):
    * sample variance s^2 = mean(z^2): Var(s^2) / sigma^4 = (2 / N) sum_m rho(m)^2;
      the RMS s has half that relative spread (here 1.1 %);
    * rho_hat(h) = mean(z_p z_(p+h)) / s^2 (Bartlett's formula):
      Var = (1/N_h) sum_m [rho(m)^2 + rho(m+h) rho(m-h) + 2 rho(h)^2 rho(m)^2 - 4 rho(h) rho(m) rho(m+h)];
      at the lag h = ell, ell_hat = h / sqrt(-ln rho_hat) and d ell_hat = (e ell / 2) d rho (here 1.5 %).
    The edge effects of a 400 x 400 grid are neglected (lags that matter are < 1.5 m of 40 m).
    """
    sigma, ell, d, L = 0.02, 0.5, 0.1, 40.0
    x, y, z = generate_terrain((0, L, 0, L), d, sigma, ell, seed=11)
    n, h = len(x), 5                            # lag h cells = ell
    m = np.arange(-40, 41)
    MX, MY = np.meshgrid(m, m, indexing="ij")
    rho = lattice_rho(MX, MY, d, ell)
    se_rms = 0.5 * sigma * math.sqrt(2.0 * np.sum(rho ** 2) / n ** 2)
    rms = math.sqrt(np.mean(z ** 2))
    assert abs(rms - sigma) < 4 * se_rms, (rms, se_rms)
    rh = math.exp(-1.0)
    for axis, (ax, ay) in (("x", (h, 0)), ("y", (0, h))):
        plus, minus = lattice_rho(MX + ax, MY + ay, d, ell), lattice_rho(MX - ax, MY - ay, d, ell)
        bartlett = np.sum(rho ** 2 + plus * minus + 2 * rh ** 2 * rho ** 2 - 4 * rh * rho * plus)
        se_rho = math.sqrt(bartlett / ((n - h) * n))
        se_ell = math.e * ell / 2 * se_rho
        a, b = (z[:-h], z[h:]) if axis == "x" else (z[:, :-h], z[:, h:])
        rho_hat = np.mean(a * b) / np.mean(z ** 2)
        ell_hat = h * d / math.sqrt(-math.log(rho_hat))
        assert abs(ell_hat - ell) < 4 * se_ell, (axis, ell_hat, se_ell)
    assert 0.005 < se_ell < 0.01 and 1e-4 < se_rms < 3e-4   # the spreads stated in the docstring


def test_generator_rejects_bad_arguments():
    with pytest.raises(InputError, match=r"`extent` must be \(x0, x1, y0, y1\)"):
        generate_terrain((0, 1, 2), 0.1, 0.02, 0.5)
    with pytest.raises(InputError, match=r"`roughness` must be >= 0 m, got -0.1"):
        generate_terrain((0, 1, 0, 1), 0.1, -0.1, 0.5)
    with pytest.raises(InputError, match=r"`correlation` must be > 0 m, got 0"):
        generate_terrain((0, 1, 0, 1), 0.1, 0.02, 0)
    with pytest.raises(InputError, match=r"gives 2 grid point\(s\) along x in \[0, 1\]; at least 4"):
        generate_terrain((0, 1, 0, 5), 0.6, 0.02, 0.5)
    with pytest.raises(InputTypeError, match=r"`seed` must be a non-negative integer"):
        generate_terrain((0, 1, 0, 1), 0.1, 0.02, 0.5, seed=1.5)


@pytest.mark.parametrize("ext", [".npz", ".asc", ".csv"])
def test_cli_generate_writes_a_file_that_loads(tmp_path, capsys, ext):
    out = tmp_path / "sub" / f"rough{ext}"
    rc = cli.main(["terrain", "generate", "--extent", "0", "4", "-1", "2", "--spacing", "0.1",
                   "--roughness", "0.02", "--correlation", "0.5", "--seed", "3", "--out", str(out)])
    assert rc == 0
    assert f"wrote {out}: 41 x 31 grid" in capsys.readouterr().out
    x, y, z = generate_terrain((0, 4, -1, 2), 0.1, 0.02, 0.5, seed=3)
    t = DEMTerrain.from_file(out)
    np.testing.assert_allclose(t.x, x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t.y, y, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(t.z, z)


def test_cli_generate_bad_arguments_are_one_error_line(tmp_path, capsys):
    rc = cli.main(["terrain", "generate", "--extent", "0", "4", "0", "3", "--spacing", "0.1",
                   "--roughness", "-0.02", "--correlation", "0.5", "--out", str(tmp_path / "g.npz")])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1 and err.startswith("wmr: error:") and "`roughness`" in err
    rc = cli.main(["terrain", "generate", "--extent", "0", "4", "0", "3", "--spacing", "0.1",
                   "--roughness", "0.02", "--correlation", "0.5", "--out", str(tmp_path / "g.tif")])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1 and "unknown extension '.tif'; allowed: .npz, .asc, .csv" in err
