"""The registry of DEM formats (wmr_casadi.grids.files.READERS, WRITERS) and the readers' failures.

Every extension of the registry reads a file of its format to the same grid, every extension
written reads back, and the messages that list the formats list the registry.  A file a reader
cannot open or read (garbage, a truncated GeoTIFF) arrives as the library's own exception type
(:class:`FileOpenError`, :class:`UnreadableFileError`, both ``InputError``) naming the file, by
GDAL and without it, and keeps its type through a scenario's ``[terrain]``.
"""
from __future__ import annotations

import re
import sys

import numpy as np
import pytest
import tifffile

from wmr_casadi.errors import FileOpenError, InputError, UnreadableFileError, WmrError
from wmr_casadi.grids.files import READ_EXTENSIONS, READERS, WRITE_EXTENSIONS, WRITERS, read_dem, read_grid, write_grid
from wmr_casadi.scenarios.schema import Section
from wmr_casadi.scenarios.sections import build_terrain

X = 1.0 + 0.25 * np.arange(9)
Y = -2.0 + 0.25 * np.arange(7)
Z = np.random.default_rng(11).normal(0.0, 0.05, (9, 7))
AXES = {"origin": (1.0, -2.0), "spacing": 0.25}


def write_tif(path):
    tags = [(33550, "d", 3, (0.25, 0.25, 0.0), False),
            (33922, "d", 6, (0.0, 0.0, 0.0, X[0] - 0.125, Y[-1] + 0.125, 0.0), False)]
    tifffile.imwrite(path, Z[:, ::-1].T.copy(), extratags=tags)  # row 0 = north
    return {}


def write_npy(path):
    np.save(path, Z)
    return AXES


def write_with_write_grid(path):
    write_grid(path, X, Y, Z)
    return {}


#: One sample writer per extension read: a format added to the registry needs one here.
SAMPLES = {".npz": write_with_write_grid, ".npy": write_npy, ".csv": write_with_write_grid,
           ".asc": write_with_write_grid, ".tif": write_tif, ".tiff": write_tif}


def rasterio_hidden(monkeypatch):
    monkeypatch.setitem(sys.modules, "rasterio", None)  # `import rasterio` raises ImportError


@pytest.mark.parametrize("gdal", [True, False], ids=["rasterio", "numpy"])
@pytest.mark.parametrize("ext", list(SAMPLES))
def test_every_extension_of_the_registry_reads_its_format(tmp_path, monkeypatch, ext, gdal):
    if gdal:
        pytest.importorskip("rasterio")
    else:
        rasterio_hidden(monkeypatch)
    path = tmp_path / f"g{ext}"
    opts = SAMPLES[ext](path)
    x, y, z = read_grid(path, **opts)
    np.testing.assert_allclose(x, X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y, Y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(z, Z, rtol=0, atol=1e-12)


def test_the_registry_is_every_format_read_and_written(tmp_path, monkeypatch):
    assert list(SAMPLES) == list(READERS) and READ_EXTENSIONS == tuple(READERS)
    assert WRITE_EXTENSIONS == tuple(WRITERS) and set(WRITERS) <= set(READERS)
    for ext in WRITERS:
        x, y, z = read_grid(write_grid(tmp_path / f"w{ext}", X, Y, Z))
        np.testing.assert_allclose(z, Z, rtol=0, atol=1e-12)
    rasterio_hidden(monkeypatch)  # the message without GDAL lists the registry alone
    (tmp_path / "g.xyz").write_text("0 0 1\n")
    with pytest.raises(InputError, match=rf"unknown extension '.xyz' \(allowed: {re.escape(', '.join(READERS))}\)"):
        read_grid(tmp_path / "g.xyz")
    with pytest.raises(InputError, match=rf"allowed: {re.escape(', '.join(WRITERS))}$"):
        write_grid(tmp_path / "g.tif", X, Y, Z)


def named(exc: BaseException, path) -> bool:
    return str(path) in str(exc) and exc.path == str(path)


def test_a_file_gdal_cannot_open_or_read_is_the_librarys_error_naming_it(tmp_path):
    pytest.importorskip("rasterio")
    good = tmp_path / "good.tif"
    write_tif(good)
    data = good.read_bytes()
    cases = {"garbage.tif": (b"not a tiff at all", FileOpenError, r"not a readable TIFF file \(.*GDAL cannot open it"),
             "garbage.hgt": (b"garbage" * 10, FileOpenError, r"unknown extension '.hgt' .* nor a raster: GDAL cannot "
                                                             r"open it"),
             "truncated.tif": (data[:len(data) // 2], UnreadableFileError, r"truncated: the file holds \d+ bytes, but its "
                                                                            r"header places the last block")}
    for name, (content, kind, pattern) in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(kind, match=pattern) as caught:
            read_dem(path)
        assert isinstance(caught.value, (WmrError, ValueError)) and named(caught.value, path), caught.value
        assert caught.value.reason and not caught.value.reason.startswith("DEM file")


@pytest.mark.parametrize("name, content, opts, pattern", [
    ("garbage.npz", b"garbage", {}, r"is not a readable .npz file"),
    ("garbage.npy", b"garbage", AXES, r"not a readable .npy file"),
    ("garbage.tif", b"not a tiff at all", {}, r"not a readable TIFF file without GDAL"),
    ("binary.csv", b"\xff\xfe\x00\x81", {}, r"not a text file"),
])
def test_a_file_numpy_or_tifffile_cannot_read_is_an_unreadable_file_error(tmp_path, monkeypatch, name, content,
                                                                          opts, pattern):
    rasterio_hidden(monkeypatch)
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(UnreadableFileError, match=pattern) as caught:
        read_grid(path, **opts)
    assert named(caught.value, path)


def test_the_type_survives_a_scenarios_terrain_section(tmp_path):
    pytest.importorskip("rasterio")
    (tmp_path / "bad.tif").write_bytes(b"not a tiff at all")
    with pytest.raises(FileOpenError, match=r"not a readable TIFF file") as caught:
        build_terrain(Section({"kind": "dem", "file": "bad.tif"}, "terrain", "s.toml"), tmp_path)
    assert "bad.tif" in str(caught.value)
