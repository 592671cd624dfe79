"""The standalone page: `wmr simulate` writes view.html beside its PNGs (not with --no-figures), `wmr view` writes
one of a trajectory.npz or a plan.npz, and the page, opened in headless Chromium with the network off, draws the
scene in the terrain's colours, logs no JavaScript error and loads nothing but itself.  `wmr view` on a file
that is not a run names the file and what it lacks.

The browser tests need Chromium (the Debian package ``chromium``, which ``.ci/run`` installs) and are skipped
without it.
"""
from __future__ import annotations

import io
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly")

from helpers import assert_one_error_line, chromium, render_page, run_cli, write_toml  # noqa: E402

pytestmark = pytest.mark.subprocess

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

needs_chromium = pytest.mark.skipif(chromium() is None, reason="no chromium on the PATH (the Debian package "
                                    "`chromium`; .ci/run installs it)")


def terrain_share(png: bytes) -> tuple:
    """The share of the screenshot's pixels in the land colours of matplotlib's ``terrain`` colormap (levels
    0.2 to 1, at any brightness from a shadow to full light, and coloured: not grey), and of pixels not white."""
    from matplotlib import colormaps
    from PIL import Image
    px = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float)[::3, ::3].reshape(-1, 3) / 255
    pal = colormaps["terrain"](np.linspace(0.2, 1.0, 96))[:, :3]
    s = (px @ pal.T) / np.sum(pal * pal, 1)                     # the best brightness for each palette colour
    res = np.linalg.norm(px[:, None, :] - s[:, :, None] * pal[None], axis=2)
    best = res.argmin(1)
    bright = s[np.arange(len(px)), best]
    coloured = px.max(1) - px.min(1) > 0.08
    land = (res.min(1) < 0.03) & coloured & (bright > 0.3) & (bright < 1.15)
    return float(land.mean()), float((np.abs(px - 1).max(1) > 0.05).mean())


@pytest.fixture(scope="module")
def case3(tmp_path_factory):
    """`wmr simulate` of paper case 3 cut to 2 s, with its figures: the folder."""
    tmp = tmp_path_factory.mktemp("case3")
    data = tomllib.loads((PROBLEMS / "vehicle_case3_bumps.toml").read_text())
    data["terrain"]["file"] = str(PROBLEMS / "bumps.npz")
    data["simulation"]["t_end"] = 2.0
    out = tmp / "out"
    proc = run_cli("simulate", write_toml(tmp / "case3.toml", data), "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "view.html" in proc.stdout
    return out


@pytest.mark.slow
@pytest.mark.compile
@needs_chromium
def test_the_page_of_a_run_draws_the_scene_offline_without_errors(case3):
    page = case3 / "view.html"
    text = page.read_text(encoding="utf-8")
    assert "<script src=" not in text                      # plotly.js is inside the page
    run = render_page(page)
    assert run.errors == [], "\n".join(run.errors + run.console)
    assert run.requests == [page.resolve().as_uri()], run.requests   # nothing from outside
    land, drawn = terrain_share(run.screenshot)
    assert drawn > 0.15, drawn                              # not a blank page
    assert land > 0.05 and land > 0.3 * drawn, (land, drawn)  # much of what is drawn is the terrain


@pytest.mark.slow
@pytest.mark.compile
@needs_chromium
def test_the_page_works_with_a_plan_and_without_the_ground(tmp_path, case3):
    # a plan.npz beside its re-simulation (here the run of case 3, its P every 0.5 s as the nodes)
    from wmr_casadi import Trajectory
    traj = Trajectory.from_npz(case3 / "trajectory.npz")
    (tmp_path / "p").mkdir()
    traj.to_npz(tmp_path / "p" / "trajectory.npz")
    np.savez(tmp_path / "p" / "plan.npz", t=traj.t[::50], inputs=traj.inputs[::50], states=np.zeros((5, 21)),
             platform_p=traj.platform_p[::50], origin=np.zeros(2), crs=np.array(""))
    proc = run_cli("view", tmp_path / "p" / "plan.npz", "--out", tmp_path / "plan.html", "--color", "none")
    assert proc.returncode == 0, proc.stderr
    assert "plotly.js inside" in proc.stdout
    run = render_page(tmp_path / "plan.html")
    assert run.errors == [], "\n".join(run.errors + run.console)
    assert len(run.requests) == 1
    assert terrain_share(run.screenshot)[0] > 0.05


@pytest.mark.slow
@pytest.mark.compile
def test_simulate_writes_view_html_only_with_figures(tmp_path, case3):
    from wmr_casadi.apps.outputs import MANIFEST, OWNS, OutputFolder
    assert OutputFolder(tmp_path, OWNS["simulate"]).owned("view.html")
    assert OutputFolder(tmp_path, OWNS["plan"]).owned("view.html")
    names = {p.name for p in case3.iterdir()}
    assert {"view.html", "trajectory.npz", "tilts.png"} <= names
    # --no-figures removes the page of an earlier run, which would show another run
    data = tomllib.loads((PROBLEMS / "vehicle_case1_flat.toml").read_text())
    data["simulation"]["t_end"] = 0.5
    scen = write_toml(tmp_path / "case1.toml", data)
    out = tmp_path / "o"
    assert run_cli("simulate", scen, "--out", out, "--quiet").returncode == 0
    assert (out / "view.html").is_file()
    assert run_cli("simulate", scen, "--out", out, "--quiet", "--no-figures").returncode == 0
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "path.geojson", "trajectory.npz"]


@pytest.mark.slow
@pytest.mark.compile
def test_wmr_view_of_a_run_with_the_dem_file_as_ground(tmp_path, case3):
    from wmr_casadi.apps.view import view_figure
    out = tmp_path / "v.html"
    proc = run_cli("view", case3 / "trajectory.npz", "--out", out, "--terrain", PROBLEMS / "bumps.npz",
                   "--exaggeration", "2")
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and f"wrote {out}" in proc.stdout
    fig = view_figure(case3 / "trajectory.npz", terrain=PROBLEMS / "bumps.npz")
    g = [d for d in fig.data if d.name == "terrain"][0]
    with np.load(PROBLEMS / "bumps.npz") as d:
        x, y, z = d["x"], d["y"], d["z"]
    ix, iy = np.searchsorted(x, np.asarray(g.x)), np.searchsorted(y, np.asarray(g.y))
    assert np.array_equal(x[ix], g.x) and np.array_equal(np.asarray(g.z).T, z[np.ix_(ix, iy)])
    # without --terrain: the coarse heights the file stores, and the default page beside the file
    import shutil
    shutil.copy(case3 / "trajectory.npz", tmp_path / "trajectory.npz")
    proc = run_cli("view", tmp_path / "trajectory.npz")
    assert proc.returncode == 0 and (tmp_path / "view.html").is_file()


def test_wmr_view_of_a_file_that_is_not_a_run_names_the_file_and_what_it_lacks(tmp_path):
    line = assert_one_error_line(run_cli("view", PROBLEMS / "bumps.npz", "--out", tmp_path / "v.html"))
    assert str(PROBLEMS / "bumps.npz") in line and "not a run or a plan" in line
    assert "lacks the arrays t, r1, r2, wheel_R, wheel_center" in line and "it holds x, y, z" in line
    line = assert_one_error_line(run_cli("view", PROBLEMS / "vehicle_case3_bumps.toml"))
    assert "vehicle_case3_bumps.toml" in line and "not a NumPy .npz archive" in line
    line = assert_one_error_line(run_cli("view", tmp_path / "missing.npz"))
    assert "missing.npz" in line and "does not exist" in line
    assert not (tmp_path / "v.html").exists()


@pytest.mark.slow
@pytest.mark.compile
def test_wmr_view_without_plotly_names_the_extra(tmp_path, case3, monkeypatch, capsys):
    import sys
    from wmr_casadi.apps import cli
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    assert cli.main(["view", str(case3 / "trajectory.npz"), "--out", str(tmp_path / "v.html")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "wmr: error: `wmr view` needs plotly, which is not installed: pip install 'wmr-casadi[explore]'"
