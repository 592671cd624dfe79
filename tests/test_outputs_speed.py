"""What the fast output path of `wmr simulate` must keep doing (behaviour only: the speed itself is in
`benchmarks/command.py`, never in a timed test).

Every figure is still written as a valid PNG of its figure's size (fixed margins: no tight bounding box
crops it), `--no-figures` writes no figure and loads no matplotlib, the figures of a command are bare
Agg figures unless pyplot is in use, and the legend corner and the compact JSON give what they say.
"""
from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi.apps.outputs import MANIFEST, OWNS, OutputFolder, write_json
from wmr_casadi.viz.canvas import PNG_DPI, close_figure, free_corner, new_figure, new_subplots
from wmr_casadi.viz.maps import shaded_relief
from helpers import run_cli

ROOT = Path(__file__).resolve().parents[1]
CASE3 = ROOT / "problems" / "vehicle_case3_bumps.toml"


def _short_case3() -> str:
    """Paper case 3 on the bumps DEM, shortened to 2 s (200 samples), the DEM named by its absolute path."""
    text = CASE3.read_text()
    for old, new in (('file = "bumps.npz"', f'file = "{(ROOT / "problems" / "bumps.npz").as_posix()}"'),
                     ("t_end = 10.0", "t_end = 2.0")):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


#: The figures of a vehicle run on a DEM and their sizes in inches (figsize in viz/plots.py, viz/maps.py).
FIGURES = {"path_map": (7.5, 6.5), "tilts": (6, 3.5), "constraints": (6, 3.5), "loci_3d": (6, 5),
           "plan_view": (5.5, 5.5), "platform": (9, 4.5)}

# runs `wmr simulate` in this process and reports which matplotlib modules it loaded
PROBE = """
import json, sys
from wmr_casadi.apps.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "matplotlib": "matplotlib" in sys.modules,
                  "pyplot": "matplotlib.pyplot" in sys.modules}))
"""


def _probe(*args) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert data[12:16] == b"IHDR" and data[-8:-4] == b"IEND", path  # the whole file, up to its last chunk
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("case3") / "case3_short.toml"
    path.write_text(_short_case3())
    return path


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
def test_every_figure_is_a_whole_png_of_its_size_drawn_without_pyplot(scenario, tmp_path):
    out = tmp_path / "out"
    loaded = _probe("simulate", scenario, "--out", out, "--quiet")
    assert loaded == {"code": 0, "matplotlib": True, "pyplot": False}
    names = {p.stem for p in out.glob("*.png")}
    assert names == set(FIGURES)
    for name, (w, h) in FIGURES.items():
        # fixed margins: the file is the whole figure, width x height inches at the command's dpi
        assert _png_size(out / f"{name}.png") == (round(w * PNG_DPI), round(h * PNG_DPI)), name
    # the compact path.geojson holds the run's paths: P, then each wheel's contact, at every sample
    gj = json.loads((out / "path.geojson").read_text())
    assert [f["properties"]["path"] for f in gj["features"]] == ["platform", "contact", "contact", "contact"]
    with np.load(out / "trajectory.npz") as d:
        P = d["platform_p"]
    line = np.array(gj["features"][0]["geometry"]["coordinates"])
    assert line.shape == P.shape == (201, 3)
    np.testing.assert_allclose(line, P, rtol=0, atol=5e-7)  # written to 6 decimals


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
def test_no_figures_writes_the_data_only_loads_no_matplotlib_and_drops_the_old_figures(scenario, tmp_path):
    out = tmp_path / "out"
    proc = run_cli("simulate", scenario, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert {p.stem for p in out.glob("*.png")} == set(FIGURES)
    # files of other commands and of the user stay: a plan's figure, a note
    (out / "plan_inputs.png").write_bytes(b"plan's")
    (out / "notes.txt").write_text("mine")
    before = np.load(out / "trajectory.npz")["t"]
    loaded = _probe("simulate", scenario, "--out", out, "--quiet", "--no-figures")
    assert loaded == {"code": 0, "matplotlib": False, "pyplot": False}
    # the run's old figures would describe an older run: gone, plan_view.png included (not a plan's)
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "notes.txt", "path.geojson", "plan_inputs.png",
                                                      "trajectory.npz"]
    assert (out / "plan_inputs.png").read_bytes() == b"plan's"
    np.testing.assert_array_equal(np.load(out / "trajectory.npz")["t"], before)
    json.loads((out / "path.geojson").read_text())


@pytest.mark.compile
@pytest.mark.subprocess
def test_no_figures_is_said_in_the_wrote_line(scenario, tmp_path):
    proc = run_cli("simulate", scenario, "--out", tmp_path / "o", "--quiet", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1].endswith("and path.geojson (no figures: --no-figures) in "
                                                 f"{tmp_path / 'o'}/")


def test_plan_and_simulate_own_their_own_figures(tmp_path):
    # plan_view.png is a run's figure, not one of `wmr plan`'s plan_*.png
    with OutputFolder(tmp_path / "a", OWNS["simulate"]) as sim, OutputFolder(tmp_path / "b", OWNS["plan"]) as plan:
        for name in ("plan_view.png", "tilts.png", "path_map.png"):
            assert sim.owned(name) and not plan.owned(name), name
        for name in ("plan_inputs.png", "plan_tilts.png", "plan_path.png", "plan_map.png"):
            assert plan.owned(name) and not sim.owned(name), name
        assert not sim.owned("compare_slip.png") and not sim.owned("sweep.png")


def test_figures_are_pyplots_where_pyplot_is_in_use():
    import matplotlib.pyplot as plt
    fig = new_figure(figsize=(2, 1))
    assert plt.fignum_exists(fig.number)  # shown by plt.show() and a notebook, as before
    close_figure(fig)
    assert not plt.fignum_exists(fig.number)


def test_the_legend_goes_to_the_corner_free_of_points_on_the_axes_scale():
    fig, ax = new_subplots(figsize=(4, 3))
    ax.plot([0.9] * 5, [1e-1] * 5, "o")
    ax.set_xlim(0, 1)
    ax.set_ylim(1e-10, 1)
    # linear: y = 0.1 is 10 % up (lower right); the first free corner of the list is upper right
    assert free_corner(ax) == "upper right"
    # log: 1e-1 is nine decades of ten up, in the upper right: the next free one is upper left
    ax.set_yscale("log")
    assert free_corner(ax) == "upper left"
    # points in every corner (boxes 0.45 wide, 0.4 high): the one with the fewest wins
    ax.set_yscale("linear")
    ax.plot([0.05, 0.05, 0.95, 0.95, 0.9], [0.95, 0.05, 0.95, 0.05, 0.9], "o")
    ax.plot(np.linspace(0, 0.3, 4), np.full(4, 0.1), "o")
    counts = {"upper right": 2, "upper left": 1, "lower left": 1 + 4, "lower right": 5 + 1}
    assert free_corner(ax) == min(counts, key=counts.get) == "upper left"
    close_figure(fig)


def test_the_legend_corner_takes_an_axhline_at_its_axes_ends():
    fig, ax = new_subplots(figsize=(4, 3))
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 1)
    ax.axhline(0.9)           # from x = 0 to 1 in axes fractions: the two upper corners
    ax.plot([9.0], [0.1], "o")  # the lower right
    # read as data (x = 0 and 1 of 10) both ends would be in the upper left, leaving the upper right free
    assert free_corner(ax) == "lower left"
    # an obstacle's outline there: the three other corners hold one point each, the first of them wins
    from matplotlib.patches import Circle
    ax.add_patch(Circle((1.0, 0.15), 0.05))
    assert free_corner(ax) == "upper right"
    close_figure(fig)


def test_compact_json_is_the_same_data_on_one_line(tmp_path):
    data = {"type": "FeatureCollection", "a": [1.5, math.nan, [2, math.inf]], "b": "x"}
    write_json(tmp_path / "i.json", data)
    write_json(tmp_path / "c.json", data, indent=None)
    text = (tmp_path / "c.json").read_text()
    assert "\n" not in text and " " not in text.replace('"x"', "")
    assert json.loads(text) == json.loads((tmp_path / "i.json").read_text()) == {
        "type": "FeatureCollection", "a": [1.5, None, [2, None]], "b": "x"}


def test_the_map_blends_shade_and_height_colours_as_the_two_layers_did():
    from matplotlib import colormaps
    x, y = np.linspace(0, 4, 5), np.linspace(0, 3, 4)
    X, Y = np.meshgrid(x, y, indexing="ij")
    z = 0.1 * X  # a plane rising along x: slope 0.1 everywhere
    z[2, 2] = np.nan
    rgba = shaded_relief(x, y, z)
    # lit from the north-west at 45 deg: (0.1 sin(45) cos(315 deg) ... ) in closed form
    light = np.array([math.sin(math.radians(315)), math.cos(math.radians(315)), 1.0]) * math.sqrt(0.5)
    shade = (-0.1 * light[0] + light[2]) / math.sqrt(1 + 0.01)
    lo, hi = 0.0, 0.4
    far = (0, 0)  # far from the hole: grey shade at 65 %, the height colour at 35 %
    expect = 0.65 * shade + 0.35 * np.array(colormaps["terrain"]((z[far] - lo) / (hi - lo))[:3])
    np.testing.assert_allclose(rgba[far][:3], expect, atol=1e-12)
    assert rgba[far][3] == 1.0
    assert rgba[2, 2, 3] == 0.0  # the hole is transparent
    # its neighbours have no slope to shade: white under the colour, as the blank grey layer left them
    expect = 0.65 + 0.35 * np.array(colormaps["terrain"]((z[1, 2] - lo) / (hi - lo))[:3])
    np.testing.assert_allclose(rgba[1, 2][:3], expect, atol=1e-12)
