"""The interactive scenes (plotly) against the runs they draw: the arrays each trace holds are the run's own
exported arrays (wheel centres, contact points, contact events), in the terrain file's coordinates on a UTM DEM;
a DEM thinned for display keeps its own heights at the nodes it keeps, says how much it left out, and a
3601 x 3601 tile gives a page of at most 20 MB; without plotly every ``show()`` names the extra to install;
importing the package loads no plotly.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly")

from wmr_casadi import DEMTerrain, Vehicle, VehicleSimulator, load_scenario  # noqa: E402
from wmr_casadi.errors import InputError  # noqa: E402
from wmr_casadi.planning.plan import Plan  # noqa: E402
from wmr_casadi.planning.settings import Goal, Limits  # noqa: E402
from wmr_casadi.planning.obstacles import Obstacle  # noqa: E402
from wmr_casadi.viz.scene import Ground, scene_figure, write_html  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def trace(fig, name):
    found = [d for d in fig.data if d.name == name]
    assert len(found) == 1, (name, [d.name for d in fig.data])
    return found[0]


def frame_trace(fig, frame, name):
    """A moving trace of a frame: the frame's data follow its ``traces`` indices into ``fig.data``."""
    names = [fig.data[i].name for i in frame.traces]
    return frame.data[names.index(name)]


@pytest.fixture(scope="module")
def rocky():
    """20 s of the rocky field cut to 6 s: the paper's vehicle climbing stones, with contact transfers."""
    scen = load_scenario(PROBLEMS / "vehicle_rocky.toml")
    scen.t_end = 6.0
    traj = scen.run()
    assert traj.success and traj.contact_events is not None and len(traj.contact_events) >= 2
    return traj


@pytest.mark.slow
@pytest.mark.compile
def test_the_vehicle_of_each_frame_is_at_the_run_s_wheel_centres(rocky):
    fig = rocky.show(color="tilt")
    meta = fig.layout.meta
    assert len(fig.frames) == len(meta["frames"]) == 120 and meta["frames"][0] == 0
    assert meta["frames"][-1] == len(rocky.t) - 1
    for frame in fig.frames:
        k = int(frame.name)
        for i in range(3):
            tr = frame_trace(fig, frame, f"wheel {i + 1}")
            pts = np.stack([np.asarray(tr.x), np.asarray(tr.y), np.asarray(tr.z)], -1)[:-1, :-1]  # closed mesh
            assert np.allclose(pts.reshape(-1, 3).mean(0), rocky.wheel_center[k, i], rtol=0, atol=1e-12)
            # every mesh point is on the torus: r1 from the circle of radius r2 about the axle
            R, c = rocky.wheel_R[k, i], rocky.wheel_center[k, i]
            local = (pts.reshape(-1, 3) - c) @ R
            rho = np.hypot(local[:, 1], local[:, 2])
            assert np.allclose(np.hypot(rho - rocky.r2, local[:, 0]), rocky.r1, atol=1e-12)
        tri = frame_trace(fig, frame, "platform")
        assert np.array_equal(np.stack([tri.x, tri.y, tri.z], -1), rocky.wheel_center[k])
        dots = frame_trace(fig, frame, "contacts now")
        assert np.array_equal(np.stack([dots.x, dots.y, dots.z], -1), rocky.contact_point[k])
    # the slider steps are the frames, labelled with their times
    steps = fig.layout.sliders[0].steps
    assert [s.args[0][0] for s in steps] == [f.name for f in fig.frames]
    assert [float(s.label) for s in steps] == pytest.approx([rocky.t[int(f.name)] for f in fig.frames], abs=0.006)


@pytest.mark.slow
@pytest.mark.compile
def test_paths_and_transfers_are_the_run_s_arrays(rocky):
    fig = rocky.show(color="slip_speed")
    lift = fig.layout.meta["lift"]
    for i in range(3):
        c = trace(fig, f"contact {i + 1}")
        cp = rocky.contact_point[:, i]
        assert np.array_equal(np.stack([c.x, c.y], -1), cp[:, :2])
        # drawn a little above the ground (the ground's surface would hide it), hovered at its own height
        assert 0 < lift < 0.002 and np.allclose(np.asarray(c.z) - lift, cp[:, 2], rtol=0, atol=1e-15)
        data = np.asarray(c.customdata)
        assert np.array_equal(data[:, 0], rocky.t) and np.array_equal(data[:, 3], cp[:, 2])   # time, height
        assert np.array_equal(np.asarray(c.line.color), rocky.slip_speed[:, i])     # the colouring signal
        assert np.array_equal(data[:, 4], rocky.slip_speed[:, i])
        w = trace(fig, f"centre {i + 1}")
        assert np.array_equal(np.stack([w.x, w.y, w.z], -1), rocky.wheel_center[:, i])
    P = trace(fig, "P")
    assert np.array_equal(np.stack([P.x, P.y, P.z], -1), rocky.platform_p)
    ev = rocky.contact_events
    tr = trace(fig, "transfers")
    assert np.array_equal(np.stack([tr.x, tr.y, tr.z], -1), ev[:, 5:8])
    data = np.asarray(tr.customdata)
    assert np.array_equal(data[:, 0], ev[:, 0]) and np.array_equal(data[:, 1], ev[:, 1] + 1)
    assert np.array_equal(data[:, 2:5], ev[:, 2:5])


@pytest.mark.slow
@pytest.mark.compile
def test_the_ground_of_a_run_on_a_dem_is_its_own_nodes_around_the_motion(rocky):
    fig = rocky.show()
    g = trace(fig, "terrain")
    terr = rocky.terrain
    ix = np.searchsorted(terr.x, np.asarray(g.x))
    iy = np.searchsorted(terr.y, np.asarray(g.y))
    assert np.array_equal(terr.x[ix], g.x) and np.array_equal(terr.y[iy], g.y)
    assert np.array_equal(np.asarray(g.z).T, terr.z[np.ix_(ix, iy)])
    pts = rocky.contact_point.reshape(-1, 3)
    assert g.x[0] < pts[:, 0].min() and g.x[-1] > pts[:, 0].max()
    assert g.y[0] < pts[:, 1].min() and g.y[-1] > pts[:, 1].max()
    assert fig.layout.meta["ground"]["strides"] == [1, 1]


def _utm_bumps(tmp_path) -> Path:
    with np.load(PROBLEMS / "bumps.npz") as d:
        x, y, z = d["x"] + 500000.0, d["y"] + 5000000.0, d["z"]
    path = tmp_path / "bumps_utm.npz"
    np.savez(path, x=x, y=y, z=z)
    return path


@pytest.mark.compile
def test_a_scene_on_a_utm_dem_is_in_the_file_s_coordinates(tmp_path):
    terrain = DEMTerrain.from_file(_utm_bumps(tmp_path))
    veh = Vehicle(terrain)
    traj = VehicleSimulator(veh, [0.5, 0.4, 0.0]).simulate(veh.place(500000.0, 5000000.5, math.pi / 2), 1.0, 0.02)
    assert traj.success and np.any(traj.origin)
    fig = traj.show(color="tilt")
    assert fig.layout.meta["origin"] == list(traj.origin)
    files = traj.file_coordinates()
    c = trace(fig, "contact 2")
    # drawn in the local coordinates (WebGL's float32 cannot resolve a wheel at 5e6 m), hovered in the file's
    assert np.array_equal(np.stack([c.x, c.y], -1), traj.contact_point[:, 1, :2])
    assert np.allclose(np.asarray(c.customdata)[:, 1:3], files["contact_point"][:, 1, :2], rtol=0, atol=1e-9)
    for axis, off in (("xaxis", traj.origin[0]), ("yaxis", traj.origin[1])):
        ax = getattr(fig.layout.scene, axis)
        labels = np.array([float(t) for t in ax.ticktext])
        assert np.allclose(labels, np.asarray(ax.tickvals) + off, rtol=0, atol=1e-6)
        assert labels.min() > 4e5
    g = trace(fig, "terrain")
    with np.load(tmp_path / "bumps_utm.npz") as d:
        fx, fz = d["x"], d["z"]
    ix = np.searchsorted(fx, np.asarray(g.x) + traj.origin[0] - 1e-6)
    assert np.allclose(fx[ix], np.asarray(g.x) + traj.origin[0], rtol=0, atol=1e-9)
    assert np.allclose(np.asarray(g.customdata)[0, :, 0], fx[ix], rtol=0, atol=1e-9)
    assert np.asarray(g.z).max() <= fz.max()


def _rough_grid(nx=420, ny=300, seed=7):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 41.9, nx)
    y = np.cumsum(rng.uniform(0.05, 0.15, ny))        # a rectilinear axis: uneven steps
    z = rng.normal(0.0, 0.02, (nx, ny)) + 0.1 * np.sin(x[:, None] / 3.0) * np.cos(y[None, :] / 2.0)
    return x, y, z


def test_a_dem_thinned_for_display_keeps_its_heights_at_the_nodes_it_keeps():
    x, y, z = _rough_grid()
    terrain = DEMTerrain(x, y, z)
    fig = terrain.show(max_points=5000, exaggeration=3.0)
    g = trace(fig, "terrain")
    gx, gy, gz = np.asarray(g.x), np.asarray(g.y), np.asarray(g.z).T
    assert len(gx) * len(gy) <= 5000
    s = math.ceil(math.sqrt(420 * 300 / 5000))                    # the smallest equal stride that fits
    while (len(range(0, 420, s)) + 1) * (len(range(0, 300, s)) + 1) > 5000:
        s += 1
    ix = np.r_[np.arange(0, 420, s), 419]
    iy = np.r_[np.arange(0, 300, s), 299]
    assert np.array_equal(gx, x[ix]) and np.array_equal(gy, y[iy])   # the extent is the DEM's
    assert np.array_equal(gz, z[np.ix_(ix, iy)])                     # its own heights, no averaging
    meta = fig.layout.meta
    assert meta["ground"] == {"shape": [len(ix), len(iy)], "full_shape": [420, 300], "strides": [s, s],
                              "source": "the DEM's nodes"}
    note = fig.layout.annotations[0].text
    assert f"every {s}th node of 420 x 300" in note and "heights drawn 3 times their scale" in note
    # equal scales: the aspect ratio is the extent's, heights times the exaggeration
    a = fig.layout.scene.aspectratio
    rx, ry, rz = (np.ptp(r) for r in (fig.layout.scene.xaxis.range, fig.layout.scene.yaxis.range,
                                      fig.layout.scene.zaxis.range))
    assert a.y / a.x == pytest.approx(ry / rx) and a.z / a.x == pytest.approx(3.0 * rz / rx)
    # a small DEM is drawn whole
    small = DEMTerrain(x[:40], y[:30], z[:40, :30]).show()
    assert np.array_equal(np.asarray(trace(small, "terrain").z).T, z[:40, :30])
    assert "thinned" not in small.layout.annotations[0].text


def test_a_3601_tile_gives_a_page_of_at_most_20_mb(tmp_path):
    n = 3601
    a = np.arange(n, dtype=float)
    z = 300.0 + 30.0 * np.sin(a / 170.0)[:, None] * np.cos(a / 130.0)[None, :] + 0.01 * a[:, None]
    origin = (500000.0, 5000000.0)                                # UTM: the hover carries file coordinates too
    ground = Ground.from_grid(a, a, z, source="a 1 m tile")
    assert ground.strides == (6, 6) and ground.z.shape == (601, 601)
    assert np.array_equal(ground.z, z[::6, ::6])                   # 3600 is a multiple of 6: the last node kept
    fig = scene_figure(ground, origin=origin, crs="EPSG:32632")
    page = write_html(fig, tmp_path / "tile.html")
    assert page.stat().st_size <= 20e6
    assert "every 6th node of 3601 x 3601" in fig.layout.annotations[0].text


@pytest.mark.compile
def test_show_without_plotly_names_the_extra(monkeypatch, rocky):
    for name in [m for m in sys.modules if m == "plotly" or m.startswith("plotly.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, "plotly", None)
    extra = r"pip install 'wmr-casadi\[explore\]'"
    with pytest.raises(InputError, match=r"Trajectory.show\(\) needs plotly.*" + extra):
        rocky.show()
    with pytest.raises(InputError, match=r"DEMTerrain.show\(\) needs plotly.*" + extra):
        rocky.terrain.show()
    plan = Plan(success=False, status="x", message="m", t=np.zeros(2), inputs=np.zeros((2, 3)),
                states=np.zeros((2, 21)), platform_p=np.zeros((2, 3)), final_time=1.0, objective=0.0, iterations=0,
                solve_time=0.0, goal=Goal(0.0, 1.0, 0.1), limits=Limits())
    with pytest.raises(InputError, match=r"Plan.show\(\) needs plotly.*" + extra):
        plan.show()


@pytest.mark.slow
@pytest.mark.compile
def test_a_plan_scene_draws_its_nodes_goal_and_obstacles(rocky):
    plan = Plan(success=True, status="Solve_Succeeded", message="planned", t=np.linspace(0, 6, 4),
                inputs=np.zeros((4, 3)), states=np.zeros((4, 21)), platform_p=rocky.platform_p[::100],
                final_time=6.0, objective=6.0, iterations=5, solve_time=1.0, goal=Goal(0.0, 2.3, 0.05),
                limits=Limits(tilt=0.01), simulation=rocky,
                obstacles=(Obstacle(center=(0.9, 1.5), radius=0.2),
                           Obstacle(vertices=((-1.2, 1.0), (-0.8, 1.0), (-1.0, 1.6)))))
    fig = plan.show()
    nodes = trace(fig, "P (plan nodes)")
    assert np.array_equal(np.stack([nodes.x, nodes.y, nodes.z], -1), plan.platform_p)
    assert trace(fig, "contact 1").line.cmax == 0.01          # tilt coloured up to the limit
    disc = trace(fig, "obstacle 1 outline")
    assert np.allclose(np.hypot(np.asarray(disc.x) - 0.9, np.asarray(disc.y) - 1.5), 0.2)
    tri = trace(fig, "obstacle 2 outline")
    assert {(round(a, 9), round(b, 9)) for a, b in zip(tri.x, tri.y)} >= {(-1.2, 1.0), (-0.8, 1.0), (-1.0, 1.6)}
    goal = [d for d in fig.data if d.name == "goal" and d.mode == "markers"][0]
    assert (goal.x[0], goal.y[0]) == (0.0, 2.3)
    assert fig.layout.title.text == "plan: planned"


@pytest.mark.compile
def test_colour_signals_and_bad_values_are_named(rocky):
    fig = rocky.show(color="kmin", frames=0, time=3.0)
    assert np.array_equal(np.asarray(trace(fig, "contact 3").line.color), rocky.kmin[:, 2])
    assert len(fig.frames) == 0 and not fig.layout.sliders
    k = int(np.argmin(np.abs(rocky.t - 3.0)))
    w = trace(fig, "wheel 1")
    pts = np.stack([np.asarray(w.x), np.asarray(w.y), np.asarray(w.z)], -1)[:-1, :-1]
    assert np.allclose(pts.reshape(-1, 3).mean(0), rocky.wheel_center[k, 0], atol=1e-12)
    tilt = trace(rocky.show(color="tilt", frames=0), "contact 1").line.color
    assert np.array_equal(np.asarray(tilt), np.abs(rocky.joint_values("tilt")).max(1))
    with pytest.raises(InputError, match="`color` must be one of tilt, slip_speed, kmin, time or a signal.*got 'nope'"):
        rocky.show(color="nope")
    with pytest.raises(InputError, match="`exaggeration` must be a positive number"):
        rocky.show(exaggeration=0)


@pytest.mark.subprocess
def test_importing_the_package_and_the_results_loads_no_plotly():
    code = ("import sys, json\nimport wmr_casadi\nfrom wmr_casadi import Trajectory, DEMTerrain\n"
            "from wmr_casadi.planning.plan import Plan\nimport wmr_casadi.apps.cli\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('plotly', 'ipywidgets'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == []


@pytest.mark.slow
@pytest.mark.compile
def test_the_scene_of_a_run_read_back_from_its_file_matches_the_live_one(tmp_path, rocky):
    from wmr_casadi import Trajectory
    rocky.to_npz(tmp_path / "trajectory.npz")
    back = Trajectory.from_npz(tmp_path / "trajectory.npz")
    live, read = rocky.show(color="tilt"), back.show(color="tilt")
    for name in ("contact 1", "centre 2", "P", "transfers"):   # the points (time, place) and their hovers
        a, b = trace(live, name), trace(read, name)
        assert np.array_equal(np.stack([a.x, a.y], -1), np.stack([b.x, b.y], -1))
        assert np.array_equal(np.asarray(a.customdata), np.asarray(b.customdata))
    assert "coarse heights stored with the run" in read.layout.annotations[0].text
