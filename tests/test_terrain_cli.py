"""`wmr terrain info`, `wmr terrain show`, and the path.geojson / path map of `wmr simulate` on a UTM DEM.

The DEM is problems/bumps.npz moved to UTM 32N coordinates and written as a
GeoTIFF by rasterio, so the CRS, the local origin and the shift back into the
file's coordinates are all on the path a user takes.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from rasterio.transform import from_origin  # noqa: E402

from wmr_casadi.apps import cli  # noqa: E402
from wmr_casadi.grids.survey import grid_survey, principal_curvatures  # noqa: E402
from wmr_casadi.results.trajectory import Trajectory  # noqa: E402
from helpers import write_toml  # noqa: E402

BUMPS = Path(__file__).resolve().parents[1] / "problems" / "bumps.npz"
SHIFT = (560012.0, 5400034.0)


def utm_bumps(path):
    d = np.load(BUMPS)
    x, y, z = d["x"], d["y"], d["z"]
    h = x[1] - x[0]
    with rasterio.open(path, "w", driver="GTiff", width=len(x), height=len(y), count=1, dtype="float64",
                       crs="EPSG:32632", transform=from_origin(x[0] + SHIFT[0] - h / 2, y[-1] + SHIFT[1] + h / 2,
                                                               h, h)) as ds:
        ds.write(z[:, ::-1].T, 1)                            # row 0 = north
    return path


def test_principal_curvatures_of_a_sphere_and_a_cylinder():
    # a bowl z = R - sqrt(R^2 - x^2 - y^2) at (x, y) = (0.3, 0.4), R = 2: both curvatures 1/R, upwards
    R, x, y = 2.0, 0.3, 0.4
    w = math.sqrt(R * R - x * x - y * y)
    hx, hy = x / w, y / w
    hxx, hyy, hxy = (R * R - y * y) / w ** 3, (R * R - x * x) / w ** 3, x * y / w ** 3
    k1, k2 = principal_curvatures(hx, hy, hxx, hxy, hyy)
    assert k1 == pytest.approx(0.5, rel=1e-12) and k2 == pytest.approx(0.5, rel=1e-12)
    # a trough z = c y^2 at y = 0: curvatures 2c and 0
    k1, k2 = principal_curvatures(0.0, 0.0, 0.0, 0.0, 2 * 0.7)
    assert (k1, k2) == (pytest.approx(1.4), pytest.approx(0.0))


def test_survey_of_a_plane_and_a_trough():
    x, y = np.linspace(0, 10, 41), np.linspace(-2, 2, 17)
    X, Y = np.meshgrid(x, y, indexing="ij")
    s = grid_survey(x, y, 0.1 * X + 0.2 * Y)
    assert s["max_slope"] == pytest.approx(math.atan(math.hypot(0.1, 0.2)), rel=1e-12)
    assert s["max_concave"] == pytest.approx(0.0, abs=1e-12)
    s = grid_survey(x, y, 0.5 * Y ** 2)                        # curvature 1/m at y = 0, less off the axis
    assert s["max_concave"] == pytest.approx(1.0, rel=1e-9) and s["max_concave_at"][1] == 0.0
    z = 0.5 * Y ** 2
    z[3, 4] = np.nan
    s = grid_survey(x, y, z)
    assert s["holes"] == 1 and s["first_hole"] == (x[3], y[4])


def test_terrain_info_prints_what_the_file_holds(tmp_path, capsys):
    p = utm_bumps(tmp_path / "bumps_utm.tif")
    assert cli.main(["terrain", "info", str(p)]) == 0
    out = capsys.readouterr().out
    d = np.load(BUMPS)
    s = grid_survey(d["x"], d["y"], d["z"])                    # the same grid, read independently
    assert "driver GTiff" in out and "CRS EPSG:32632" in out
    assert f"grid 61 x 81 points, x in [{SHIFT[0] - 3:.10g}, {SHIFT[0] + 3:.10g}] m" in out
    assert "resolution dx 0.1 m, dy 0.1 m" in out
    assert f"heights {d['z'].min():.6g} to {d['z'].max():.6g} m" in out
    assert "holes none" in out
    assert f"largest slope {math.degrees(s['max_slope']):.3g} deg" in out
    assert f"largest concave curvature {s['max_concave']:.4g} 1/m" in out
    assert "1/(r1 + r2) = 3.333 1/m" in out


def test_terrain_show_writes_a_png(tmp_path, capsys):
    p = utm_bumps(tmp_path / "bumps_utm.tif")
    out = tmp_path / "terrain.png"
    assert cli.main(["terrain", "show", str(p), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "hillshade of 61 x 81 points" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.compile
def test_simulate_on_a_utm_dem_writes_geojson_in_its_crs(tmp_path, capsys):
    utm_bumps(tmp_path / "bumps_utm.tif")
    scen = write_toml(tmp_path / "s.toml", {
        "vehicle": {"kind": "3dof"}, "terrain": {"kind": "dem", "file": "bumps_utm.tif"},
        "inputs": {"theta1_dot": 0.5, "theta2_dot": 0.4, "phi3_dot": 0.0},
        "initial": {"x": SHIFT[0], "y": SHIFT[1] + 0.5, "heading": math.pi / 2, "phi3": 0.0},
        "simulation": {"t_end": 2.0, "dt_out": 0.05}})
    out = tmp_path / "run"
    assert cli.main(["simulate", str(scen), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"final pose: P = ({SHIFT[0]:.0f}." in printed or f"final pose: P = ({SHIFT[0] - 1:.0f}." in printed
    gj = json.loads((out / "path.geojson").read_text())
    assert gj["type"] == "FeatureCollection"
    assert gj["crs"] == {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32632"}}
    kinds = [(f["properties"]["path"], f["properties"].get("wheel")) for f in gj["features"]]
    assert kinds == [("platform", None), ("contact", 1), ("contact", 2), ("contact", 3)]
    traj = Trajectory.from_npz(out / "trajectory.npz")
    files = traj.file_coordinates()
    for f in gj["features"]:
        assert f["type"] == "Feature" and f["geometry"]["type"] == "LineString"
        c = np.array(f["geometry"]["coordinates"])
        assert c.shape == (len(traj.t), 3)
        want = files["platform_p"] if f["properties"]["path"] == "platform" else \
            files["contact_point"][:, f["properties"]["wheel"] - 1]
        np.testing.assert_allclose(c, want, rtol=0, atol=1e-6)
    # the path starts where it was placed, in UTM metres
    assert gj["features"][0]["geometry"]["coordinates"][0][:2] == pytest.approx([SHIFT[0], SHIFT[1] + 0.5], abs=1e-9)
    assert (out / "path_map.png").read_bytes()[:4] == b"\x89PNG"
