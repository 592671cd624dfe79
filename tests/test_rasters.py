"""Rasters read by GDAL (wmr_casadi.grids.rasters via read_grid / read_dem), and the numpy readers' guards.

Every file is written here by rasterio (or numpy for .hgt), and every read is
compared with rasterio's own masked, scaled read of the same file: heights to
1e-9 relative, coordinates as the geotransform gives them (cell centres).
The guards run with rasterio hidden (``sys.modules['rasterio'] = None``) and
must refuse what the numpy readers cannot read right.
"""
from __future__ import annotations

import sys
import tracemalloc

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from rasterio.transform import Affine, from_origin  # noqa: E402
from rasterio.enums import Resampling  # noqa: E402
from rasterio.warp import reproject, transform as warp_transform  # noqa: E402

from wmr_casadi.errors import InputError, InputTypeError  # noqa: E402
from wmr_casadi.geometry.dem import DEMTerrain  # noqa: E402
from wmr_casadi.grids.files import read_dem, read_grid  # noqa: E402
from wmr_casadi.grids.rasters import utm_crs  # noqa: E402
from wmr_casadi.scenarios.schema import Section  # noqa: E402
from wmr_casadi.scenarios.sections import build_terrain  # noqa: E402

ROWS, COLS = 7, 9
US_FOOT = 1200.0 / 3937.0


def heights(rows=ROWS, cols=COLS, seed=5):
    return 100.0 + np.random.default_rng(seed).normal(0.0, 2.0, (rows, cols))


def write(path, data, transform=from_origin(500000.0, 5000007.0, 1.0, 1.0), crs="EPSG:32632", driver="GTiff",
          nodata=None, mask=None, scale=None, offset=None, **kw):
    data = np.asarray(data)
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True):
        with rasterio.open(path, "w", driver=driver, width=data.shape[1], height=data.shape[0], count=1,
                           dtype=data.dtype, crs=crs, transform=transform, nodata=nodata, **kw) as ds:
            ds.write(data, 1)
            if mask is not None:
                ds.write_mask(mask)
            if scale is not None:
                ds.scales, ds.offsets = (scale,), (offset,)
    return path


def rasterio_read(path):
    """rasterio's own read: masked, scaled, as (x, y, z) with x, y increasing, z[i, j] at (x[i], y[j])."""
    with rasterio.open(path) as ds:
        a = ds.read(1, masked=True)
        z = np.ma.filled(a.astype(float) * ds.scales[0] + ds.offsets[0], np.nan)
        t = ds.transform
        x = t.c + (np.arange(ds.width) + 0.5) * t.a
        y = t.f + (np.arange(ds.height) + 0.5) * t.e
    z = z.T
    if y[1] < y[0]:
        y, z = y[::-1], z[:, ::-1]
    return x, y, z


def same(got, want, rtol=1e-9):
    (gx, gy, gz), (wx, wy, wz) = got, want
    np.testing.assert_allclose(gx, wx, rtol=1e-12, atol=0)
    np.testing.assert_allclose(gy, wy, rtol=1e-12, atol=0)
    np.testing.assert_allclose(gz, wz, rtol=rtol, atol=0)


@pytest.fixture
def no_rasterio(monkeypatch):
    monkeypatch.setitem(sys.modules, "rasterio", None)   # `import rasterio` raises ImportError


# --------------------------------------------------------------------------
# heights: nodata in the band's type, masks, scale and offset
# --------------------------------------------------------------------------

def test_float32_nodata_is_compared_in_float32(tmp_path):
    z = heights().astype(np.float32)
    z[2, 3] = z[5, 0] = np.float32(-3.4e38)
    p = write(tmp_path / "f32.tif", z, nodata=-3.39999999999999996e+38)
    with pytest.raises(InputError, match=r"2 grid cell\(s\) have no height .* \(x, y\) = \(500000.5, 5000001.5\)"):
        read_grid(p)                                       # row 5 = y[1], column 0 = x[0]
    with pytest.warns(UserWarning, match=r"filled 2 cell\(s\)"):
        x, y, filled = read_grid(p, fill_holes=True)
    wx, wy, wz = rasterio_read(p)
    assert np.isnan(wz).sum() == 2
    good = np.isfinite(wz)
    same((x, y, np.where(good, filled, np.nan)), (wx, wy, wz))
    assert np.all((filled[~good] > 90) & (filled[~good] < 110))   # filled from neighbours near 100 m
    # cropped away, the holes are no holes (column 0 and row 2 outside)
    x, y, zc = read_grid(p, crop=((500001.0, 500009.0), (5000000.0, 5000004.0)))
    assert len(x) == COLS - 1 and np.all(np.isfinite(zc))


def test_internal_mask_without_nodata(tmp_path):
    z = heights().astype(np.float32)
    mask = np.full(z.shape, 255, np.uint8)
    mask[0, 4] = 0                                         # top row = y[-1], column 4 = x[4]
    p = write(tmp_path / "mask.tif", z, mask=mask)
    with pytest.raises(InputError, match=r"1 grid cell\(s\) have no height .* index \(i, j\) = \(4, 6\)"):
        read_grid(p)
    with pytest.warns(UserWarning, match=r"filled 1 cell"):
        x, y, filled = read_grid(p, fill_holes=True)
    wx, wy, wz = rasterio_read(p)
    same((x, y, np.where(np.isfinite(wz), filled, np.nan)), (wx, wy, wz))


def test_scale_and_offset_are_applied(tmp_path):
    cm = np.arange(3736, 3736 + ROWS * COLS, dtype=np.int16).reshape(ROWS, COLS)
    cm[-1, -1] = 4381
    p = write(tmp_path / "cm.tif", cm, scale=0.01, offset=500.0)
    x, y, z = read_grid(p)
    same((x, y, z), rasterio_read(p))
    assert z.min() == pytest.approx(537.36, abs=1e-9) and z.max() == pytest.approx(543.81, abs=1e-9)


# --------------------------------------------------------------------------
# formats and orientation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name,opts", [("lzw.tif", {"compress": "lzw"}),
                                       ("deflate.tif", {"compress": "deflate", "predictor": 3}),
                                       ("zstd.tif", {"compress": "zstd"}),
                                       ("tiled.tif", {"tiled": True, "blockxsize": 16, "blockysize": 16}),
                                       ("g.img", {"driver": "HFA"})])
def test_compressed_and_other_formats(tmp_path, name, opts):
    z = heights(40, 50).astype(np.float64 if "predictor" not in opts else np.float32)
    p = write(tmp_path / name, z, **opts)
    g = read_dem(p)
    same((g.x, g.y, g.z), rasterio_read(p))
    assert g.crs == "EPSG:32632"
    assert g.driver == ("HFA" if name.endswith(".img") else "GTiff")


def test_south_up_reads_as_north_up(tmp_path):
    z = heights()
    north = write(tmp_path / "n.tif", z, transform=from_origin(10.0, 27.0, 2.0, 3.0))
    south = write(tmp_path / "s.tif", z[::-1], transform=Affine(2.0, 0, 10.0, 0, 3.0, 6.0))
    got_n, got_s = read_grid(north), read_grid(south)
    for a, b in zip(got_n, got_s):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(got_n[1], 6.0 + 3.0 * (np.arange(ROWS) + 0.5))
    crop = ((12.5, 20.0), (10.0, 20.0))                       # x centres 13..19, y centres 10.5..19.5
    for p in (north, south):
        x, y, z = read_grid(p, crop=crop)
        np.testing.assert_array_equal(x, [13.0, 15.0, 17.0, 19.0])
        np.testing.assert_array_equal(y, [10.5, 13.5, 16.5, 19.5])
        np.testing.assert_array_equal(z, got_n[2][1:5, 1:5])


def test_srtm_hgt_tile(tmp_path):
    # an SRTM3 tile: 1201 x 1201 big-endian int16, rows from the north, cell centres on whole arcs
    n = 1201
    z = (1000 + np.add.outer(np.arange(n), 2 * np.arange(n)) % 700).astype(">i2")
    z[600, 600] = -32768                                          # a void
    p = tmp_path / "N45E006.hgt"
    z.tofile(p)
    with rasterio.open(p) as ds:
        assert ds.driver == "SRTMHGT" and ds.crs.to_epsg() == 4326
        lon0 = ds.transform.c + 0.5 * ds.transform.a
    assert lon0 == pytest.approx(6.0, abs=1e-12)
    crop = ((300000.0, 300500.0), (5000000.0, 5000400.0))     # m in UTM 32N, away from the void
    with pytest.warns(UserWarning, match=r"reprojected from EPSG:4326 to EPSG:32632 by a cubic warp"):
        g = read_dem(p, crop=crop)
    assert g.crs == "EPSG:32632" and g.driver == "SRTMHGT"
    # rasterio's own masked read, warped by rasterio onto the same grid with the same kernel
    res = g.x[1] - g.x[0]
    dst = np.full((len(g.y), len(g.x)), np.nan)
    with rasterio.open(p) as ds:
        src = np.ma.filled(ds.read(1, masked=True).astype(float), np.nan)
        reproject(src, dst, src_transform=ds.transform, src_crs=ds.crs, src_nodata=np.nan,
                  dst_transform=Affine(res, 0, g.x[0] - res / 2, 0, -res, g.y[-1] + res / 2),
                  dst_crs="EPSG:32632", dst_nodata=np.nan, resampling=Resampling.cubic)
    np.testing.assert_allclose(g.z, dst[::-1].T, rtol=1e-9)
    assert g.x[0] >= 300000.0 and g.x[-1] <= 300500.0 and g.y[0] >= 5000000.0 and g.y[-1] <= 5000400.0
    assert g.x[-1] - g.x[0] == pytest.approx(500.0, abs=2 * (g.x[1] - g.x[0]))
    # the void is refused with its count
    with pytest.raises(InputError, match=r"1 raster cell\(s\) have no height .* \(lon, lat\) = \(6.5, 45.5\)"):
        read_dem(p)


# --------------------------------------------------------------------------
# metres: feet converted, degrees reprojected
# --------------------------------------------------------------------------

def test_us_survey_feet_are_converted(tmp_path):
    z = heights()
    p = write(tmp_path / "ft.tif", z, transform=from_origin(1.0e6, 2.0e5, 3.0, 3.0), crs="EPSG:2263")
    g = read_dem(p)
    wx, wy, wz = rasterio_read(p)
    np.testing.assert_allclose(g.x, wx * US_FOOT, rtol=1e-12)
    np.testing.assert_allclose(g.y, wy * US_FOOT, rtol=1e-12)
    np.testing.assert_allclose(g.z, wz, rtol=1e-12)            # vertical units are the file's
    assert g.x[-1] - g.x[0] == pytest.approx(8 * 3.0 * 0.3048006, rel=1e-6)
    assert g.crs == "EPSG:2263"
    with pytest.raises(InputError, match=r"its CRS EPSG:2263 gives its units; `xy_scale`"):
        read_grid(p, xy_scale=0.3048)


def analytic(E, N):
    """A smooth surface in UTM 32N metres: waves of 2 km and 3 km."""
    return 500.0 + 20.0 * np.sin(2 * np.pi * (E - 3.0e5) / 2000.0) * np.cos(2 * np.pi * (N - 4.98e6) / 3000.0)


def test_lonlat_dem_is_reprojected_to_utm(tmp_path):
    # 1 arcsec grid over 6.00..6.05 E, 45.00..45.04 N; heights of the analytic surface at each cell centre
    d = 1.0 / 3600.0
    cols, rows = 180, 144
    t = from_origin(6.0, 45.04, d, d)
    lon = t.c + (np.arange(cols) + 0.5) * d
    lat = t.f - (np.arange(rows) + 0.5) * d
    LON, LAT = np.meshgrid(lon, lat)
    E, N = warp_transform("EPSG:4326", "EPSG:32632", LON.ravel().tolist(), LAT.ravel().tolist())
    z = analytic(np.array(E), np.array(N)).reshape(rows, cols)
    p = write(tmp_path / "ll.tif", z, transform=t, crs="EPSG:4326")
    assert utm_crs(6.025, 45.02) == "EPSG:32632"
    with pytest.warns(UserWarning, match=r"EPSG:4326 to EPSG:32632 by a cubic warp onto a regular grid of "
                                         r"21.9 m"):
        g = read_dem(p)                                    # 1 arcsec of longitude at 45 N is 21.9 m
    assert g.crs == "EPSG:32632"
    np.testing.assert_allclose(np.diff(g.x), 21.9, rtol=1e-9)
    np.testing.assert_allclose(np.diff(g.y), 21.9, rtol=1e-9)
    assert np.all(np.isfinite(g.z))
    # extent: the box inside the cell centres' footprint in UTM (meridians converge: the west and
    # east edges lean), less two cells each side, each side rounded inward to a multiple of the cell
    left = warp_transform("EPSG:4326", "EPSG:32632", [lon[0]] * rows, lat.tolist())[0]
    right = warp_transform("EPSG:4326", "EPSG:32632", [lon[-1]] * rows, lat.tolist())[0]
    assert g.x[-1] - g.x[0] == pytest.approx(min(right) - max(left) - 4 * 21.9, abs=2 * 21.9)
    X, Y = np.meshgrid(g.x, g.y, indexing="ij")
    err = np.max(np.abs(g.z - analytic(X, Y)))
    # GDAL's cubic is Keys' cubic convolution, third order: error ~ A (2 pi h / L)^3 with A = 20 m,
    # h = 30.9 m (the source cell along y), L = 2 km: 0.018 m; measured 0.011 m (0.03 % of the 40 m relief)
    assert err < 0.03, err
    with pytest.warns(UserWarning, match="reprojected"):
        terrain = DEMTerrain.from_file(p)
    assert terrain.crs == "EPSG:32632"


def test_chosen_crs_and_its_errors(tmp_path):
    d = 1.0 / 3600.0
    p = write(tmp_path / "ll.tif", heights(60, 60), transform=from_origin(6.0, 45.02, d, d), crs="EPSG:4326")
    with pytest.warns(UserWarning, match=r"to EPSG:3035"):
        assert read_dem(p, crs="EPSG:3035").crs == "EPSG:3035"
    with pytest.warns(UserWarning, match=r"to EPSG:32631"):   # from a scenario file's [terrain] crs
        t = build_terrain(Section(dict(kind="dem", file="ll.tif", crs="EPSG:32631"), "terrain", "s.toml"), tmp_path)
    assert t.crs == "EPSG:32631" and np.all(t.origin > 0)
    with pytest.raises(InputError, match=r"`crs` = 'EPSG:4258' must be a projected CRS"):
        read_dem(p, crs="EPSG:4258")
    with pytest.raises(InputError, match=r"`crs` = 'nonsense' is not a CRS PROJ knows"):
        read_dem(p, crs="nonsense")
    plain = write(tmp_path / "plain.tif", heights(), crs=None, transform=from_origin(0, 7, 1, 1))
    with pytest.raises(InputError, match=r"has no CRS, so `crs` cannot reproject it"):
        read_dem(plain, crs="EPSG:32632")
    assert read_dem(plain).crs is None


# --------------------------------------------------------------------------
# big tiles: only the window is read
# --------------------------------------------------------------------------

def test_crop_reads_only_the_window_of_a_large_tile(tmp_path):
    n = 3601
    z = (np.add.outer(np.arange(n, dtype=np.float32), np.arange(n, dtype=np.float32)) * 0.01).astype(np.float32)
    p = write(tmp_path / "big.tif", z, transform=from_origin(600000.0, 5400000.0, 1.0, 1.0), tiled=True,
              blockxsize=256, blockysize=256, compress="deflate")
    del z
    crop = ((601000.0, 601300.0), (5398000.0, 5398300.0))
    tracemalloc.start()
    g = read_dem(p, crop=crop)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 8e6, peak                                # the full tile is 52 MB as float32, 104 MB as float64
    np.testing.assert_allclose(g.x, 601000.5 + np.arange(300))    # centres inside the crop
    np.testing.assert_allclose(g.y, 5398000.5 + np.arange(300))
    with rasterio.open(p) as ds:                          # rasterio's own read of the same cells
        win = rasterio.windows.from_bounds(601000.0, 5398000.0, 601300.0, 5398300.0, ds.transform)
        want = ds.read(1, window=win).astype(float)[::-1].T
    np.testing.assert_allclose(g.z, want, rtol=1e-12)


# --------------------------------------------------------------------------
# bands, georeferencing, scenario keys
# --------------------------------------------------------------------------

def test_bands_by_number_and_name(tmp_path):
    p = tmp_path / "two.tif"
    with rasterio.open(p, "w", driver="GTiff", width=COLS, height=ROWS, count=2, dtype="float64",
                       crs="EPSG:32632", transform=from_origin(0, 7, 1, 1)) as ds:
        ds.write(heights(), 1)
        ds.write(heights(seed=6), 2)
        ds.set_band_description(2, "dtm")
    with pytest.warns(UserWarning, match=r"has 2 bands; reading band 1"):
        z1 = read_grid(p)[2]
    np.testing.assert_array_equal(z1, heights()[::-1].T)
    np.testing.assert_array_equal(read_grid(p, band=2)[2], heights(seed=6)[::-1].T)
    np.testing.assert_array_equal(read_grid(p, band="dtm")[2], heights(seed=6)[::-1].T)
    with pytest.raises(InputError, match=r"has no band named 'dsm'; its bands are \['', 'dtm'\]"):
        read_grid(p, band="dsm")
    with pytest.raises(InputError, match=r"`band` = 3 is not one of its bands 1..2"):
        read_grid(p, band=3)


def test_rotated_raster_is_refused(tmp_path):
    p = write(tmp_path / "rot.tif", heights(), transform=Affine(0.8, -0.6, 0.0, 0.6, 0.8, 0.0))
    with pytest.raises(InputError, match=r"rotated or sheared .*gdalwarp"):
        read_grid(p)


def test_scenario_keys_reach_the_reader(tmp_path):
    z = heights().astype(np.float32)
    z[3, 3] = -9999.0
    write(tmp_path / "h.tif", z, nodata=-9999.0)

    def terrain(**keys):
        return build_terrain(Section(dict(kind="dem", file="h.tif", **keys), "terrain", "s.toml"), tmp_path)

    with pytest.raises(InputError, match=r"s.toml: \[terrain\] .*1 grid cell\(s\) have no height"):
        terrain()
    with pytest.warns(UserWarning, match=r"filled 1 cell"):
        t = terrain(fill_holes=True, band=1)
    assert t.crs == "EPSG:32632"
    with pytest.raises(InputTypeError, match=r"`fill_holes` must be true or false, got 'yes'"):
        terrain(fill_holes="yes")


# --------------------------------------------------------------------------
# ESRI ASCII grids
# --------------------------------------------------------------------------

def test_asc_data_rows_may_start_with_nan(tmp_path):
    p = tmp_path / "nan.asc"
    p.write_text("ncols 4\nnrows 4\nxllcenter 0\nyllcenter 0\ncellsize 1\n"
                 "nan 1 2 3\n1 2 3 4\n2 3 4 5\n3 4 5 6\n")
    with pytest.raises(InputError, match=r"1 grid cell\(s\) have no height .* \(x, y\) = \(0, 3\)"):
        read_grid(p)


def test_asc_in_degrees_gets_a_warning_and_with_a_prj_is_reprojected(tmp_path):
    d = 1.0 / 3600.0
    head = f"ncols 40\nnrows 30\nxllcorner 6.0\nyllcorner 45.0\ncellsize {d!r}\n"
    rows = "\n".join(" ".join(f"{100 + r + c:.1f}" for c in range(40)) for r in range(30))
    p = tmp_path / "deg.asc"
    p.write_text(head + rows + "\n")
    with pytest.warns(UserWarning, match=r"corners look like degrees .*gdalsrsinfo -o wkt EPSG:4326 > FILE.prj"):
        read_grid(p)
    p.with_suffix(".prj").write_text(rasterio.crs.CRS.from_epsg(4326).to_wkt())
    with pytest.warns(UserWarning, match=r"reprojected from EPSG:4326 to EPSG:32632"):
        g = read_dem(p)
    assert g.crs == "EPSG:32632" and g.driver == "AAIGrid"
    assert 20 < g.x[1] - g.x[0] < 23


def test_asc_with_a_prj_in_feet_is_read_by_gdal(tmp_path):
    p = tmp_path / "ft.asc"
    p.write_text("ncols 4\nnrows 4\nxllcorner 1000000\nyllcorner 200000\ncellsize 3\n"
                 + "\n".join(" ".join(f"{0.123456789012345 * (r + 2 * c):.15f}" for c in range(4)) for r in range(4))
                 + "\n")
    p.with_suffix(".prj").write_text(rasterio.crs.CRS.from_epsg(2263).to_wkt())
    g = read_dem(p)
    np.testing.assert_allclose(g.x, (1000001.5 + 3 * np.arange(4)) * US_FOOT, rtol=1e-12)
    assert g.z[0, -1] == pytest.approx(0.0, abs=1e-15)      # float64, not GDAL's float32 default
    assert g.z[3, 0] == pytest.approx(0.123456789012345 * 9, rel=1e-14)


# --------------------------------------------------------------------------
# without rasterio: refuse, never misread
# --------------------------------------------------------------------------

@pytest.mark.parametrize("case", ["mask", "scale", "lonlat", "feet"])
def test_numpy_reader_refuses_what_it_cannot_be_sure_of(tmp_path, case):
    z = heights().astype(np.float32)
    mask = np.full(z.shape, 255, np.uint8)
    mask[1, 1] = 0
    files = {"mask": lambda p: write(p, z, mask=mask),
             "scale": lambda p: write(p, z.astype(np.int16), scale=0.01, offset=500.0),
             "lonlat": lambda p: write(p, z, crs="EPSG:4326", transform=from_origin(6, 45, 1 / 3600, 1 / 3600)),
             "feet": lambda p: write(p, z, crs="EPSG:2263", transform=from_origin(1e6, 2e5, 3, 3))}
    p = files[case](tmp_path / f"{case}.tif")
    sys.modules["rasterio"] = None
    try:
        with pytest.raises(InputError, match=r"pip install 'wmr-casadi\[gdal\]'"):
            read_grid(p)
    finally:
        sys.modules["rasterio"] = rasterio


def test_numpy_reader_refuses_lzw_or_reads_it_exactly(tmp_path):
    # tifffile decodes LZW only with imagecodecs (not in the geotiff extra): refused, or read right
    p = write(tmp_path / "lzw.tif", heights().astype(np.float32), compress="lzw")
    want = rasterio_read(p)
    sys.modules["rasterio"] = None
    try:
        try:
            got = read_grid(p)
        except InputError as exc:
            assert "pip install 'wmr-casadi[gdal]'" in str(exc)
        else:
            same(got, want)
    finally:
        sys.modules["rasterio"] = rasterio


def test_numpy_reader_reads_plain_utm_south_up_and_one_row(tmp_path, no_rasterio):
    z = heights()
    p = write(tmp_path / "utm.tif", z)
    np.testing.assert_array_equal(read_grid(p)[2], z[::-1].T)
    s = write(tmp_path / "s.tif", z[::-1], transform=Affine(2.0, 0, 10.0, 0, 3.0, 6.0), crs=None)
    x, y, zs = read_grid(s)
    np.testing.assert_allclose(y, 6.0 + 3.0 * (np.arange(ROWS) + 0.5))
    np.testing.assert_array_equal(zs, z[::-1].T)             # row 0 of the file is the south
    one = write(tmp_path / "row.tif", z[:1], crs=None, transform=from_origin(0, 1, 1, 1))
    x, y, zr = read_grid(one)
    assert zr.shape == (COLS, 1)                           # a grid of one row, not "an image of shape (9,)"
    with pytest.raises(InputError, match=r"`y` needs at least 4 points for a degree-3 spline, got 1"):
        DEMTerrain.from_file(one)


def test_without_rasterio_other_rasters_and_options_name_the_extra(tmp_path, no_rasterio):
    p = tmp_path / "N45E006.hgt"
    np.zeros((1201, 1201), ">i2").tofile(p)
    with pytest.raises(InputError, match=r"every raster format GDAL reads .* needs rasterio: "
                                         r"pip install 'wmr-casadi\[gdal\]'"):
        read_grid(p)
    asc = tmp_path / "g.asc"
    asc.write_text("ncols 4\nnrows 4\nxllcenter 0\nyllcenter 0\ncellsize 1\n" + "1 2 3 4\n" * 4)
    with pytest.raises(InputError, match=r"`crs` needs rasterio"):
        read_grid(asc, crs="EPSG:32632")
    asc.with_name("h.asc").write_text("ncols 4\nnrows 4\nxllcenter 0\nyllcenter 0\ncellsize 1\nNODATA_value -1\n"
                                      + "1 2 3 4\n" * 3 + "1 -1 3 4\n")
    with pytest.raises(InputError, match=r"`fill_holes` needs rasterio"):
        read_grid(asc.with_name("h.asc"), fill_holes=True)
    asc.with_suffix(".prj").write_text("PROJCS[...]")
    with pytest.raises(InputError, match=r"has a CRS file 'g.prj', which only GDAL can read"):
        read_grid(asc)
