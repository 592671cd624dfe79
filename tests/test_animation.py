"""Animations (GIF frames, torus meshes, frame choice) and reading trajectories back from .npz.

Expected numbers come from the documented rules (frame count ``1 + round(fps *
duration / speed)``, evenly spaced frame times), from the torus's closed-form
distance function and from the arrays written before reading them back.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from wmr_casadi.viz import animation
from wmr_casadi.viz.animation import animate, frame_indices, torus_mesh
from wmr_casadi.apps.cli import main
from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.results.trajectory import NPZ_KEYS, Trajectory
from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.terrain import FlatTerrain
from wmr_casadi.models.vehicle import Vehicle, steering_for_rates
from wmr_casadi.simulation.vehicle import VehicleSimulator
from wmr_casadi.simulation.wheel import WheelSimulator

R1, R2 = 0.05, 0.25
SMALL = dict(figsize=(2.5, 2.0), dpi=40, mesh=(6, 12))   # cheap frames


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@pytest.fixture(scope="module")
def wheel_traj():
    """2 s of the paper's wheel on flat ground at 0.1 m above z = 0: 41 samples."""
    sim = WheelSimulator(Torus(R1, R2), FlatTerrain(height=0.1), omega=[1.0, 0.0, 0.5])
    return sim.simulate(t_end=2.0, dt_out=0.05)


@pytest.fixture(scope="module")
def vehicle_traj():
    """2 s of paper case 1 (flat ground, coordinated steering): 21 samples."""
    veh = Vehicle(FlatTerrain())
    pl = veh.place(0.0, 0.5, math.pi / 2, steering_for_rates(0.7, 0.1, 1.0, 1.5))
    return VehicleSimulator(veh, [0.7, 0.1, 0.0]).simulate(pl, 2.0, 0.1)


def gif_frames(path):
    im = Image.open(path)
    assert im.format == "GIF"
    frames = []
    for k in range(im.n_frames):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")).copy())
    return frames


# ------------------------------------------------------------------ torus mesh and frame choice
def test_torus_mesh_lies_on_the_torus_and_has_the_bottom_point():
    R = rot(2, 0.7) @ rot(0, -0.4) @ rot(1, 0.2)
    c = np.array([0.3, -1.2, 0.5])
    X, Y, Z = torus_mesh(R1, R2, R, c, n_tube=8, n_around=16)
    assert X.shape == (9, 17)
    P = np.stack([X, Y, Z], -1) - c
    local = P @ R                                   # R^T (p - c), row-wise
    np.testing.assert_allclose(Torus(R1, R2).distance(local), 0.0, atol=1e-14)
    # upright wheel (R = I): u = pi/2, v = 3 pi/2 is the bottom (0, 0, -(r1 + r2)); index 2 of 8, 12 of 16
    X, Y, Z = torus_mesh(R1, R2, np.eye(3), c, n_tube=8, n_around=16)
    np.testing.assert_allclose([X[2, 12], Y[2, 12], Z[2, 12]], c + [0, 0, -(R1 + R2)], atol=1e-15)


def test_simulated_contact_point_is_on_the_drawn_torus(wheel_traj):
    # the animation draws c + R X(u, v): the simulated contact point must be on that surface
    tr = wheel_traj
    local = np.einsum("nji,nj->ni", tr.wheel_R[:, 0], tr.contact_point[:, 0] - tr.wheel_center[:, 0])
    np.testing.assert_allclose(Torus(R1, R2).distance(local), 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.contact_point[:, 0, 2], 0.1, atol=1e-9)


def test_frame_indices_evenly_spaced_times():
    t = np.linspace(0.0, 2.0, 41)
    assert frame_indices(t, 5).tolist() == [0, 10, 20, 30, 40]
    assert len(frame_indices(t, fps=4.0)) == 1 + round(4 * 2.0)          # real time: 9 frames
    assert len(frame_indices(t, fps=4.0, speed=2.0)) == 1 + round(4 * 2.0 / 2)
    assert len(frame_indices(t, fps=100.0)) == 41                          # at most N
    # an uneven grid: nearest samples to 0, 1, 2 s
    tu = np.array([0.0, 0.1, 0.9, 1.2, 1.9, 2.0])
    assert frame_indices(tu, 3).tolist() == [0, 2, 5]


@pytest.mark.parametrize("kw, kind, words", [
    (dict(frames=1), InputError, "between 2 and"),
    (dict(frames=42), InputError, "N = 41"),
    (dict(frames=3.0), InputTypeError, "integer"),
    (dict(fps=0.0), InputError, "fps"),
    (dict(speed=-1.0), InputError, "speed"),
])
def test_frame_indices_bad_arguments(kw, kind, words):
    with pytest.raises(kind, match=words):
        frame_indices(np.linspace(0.0, 2.0, 41), **kw)


# ------------------------------------------------------------------ GIF output
def test_wheel_gif_has_the_frames_and_the_wheel_moves(tmp_path, wheel_traj):
    out = tmp_path / "wheel.gif"
    anim = animate(wheel_traj, out, frames=5, fps=10.0, **SMALL)
    frames = gif_frames(out)
    assert len(frames) == 5
    assert frames[0].shape == (80, 100, 3)                          # 2.5 x 2.0 in at 40 dpi
    for a, b in zip(frames, frames[1:]):
        assert np.any(a != b)
    # the same animation inline: one PNG per frame in the HTML
    html = anim.to_jshtml()
    assert re.findall(r"new Array\((\d+)\)", html) == ["5"]


def test_default_frame_count_is_real_time_playback(tmp_path, wheel_traj):
    out = tmp_path / "rt.gif"
    wheel_traj.animate(out, fps=4.0, **SMALL)                       # 2 s at 4 fps
    assert Image.open(out).n_frames == 9


@pytest.mark.compile
def test_vehicle_gif_from_npz_alone(tmp_path, vehicle_traj):
    path = vehicle_traj.to_npz(tmp_path / "trajectory.npz")
    tr = Trajectory.from_npz(path)
    assert tr.terrain is None and tr.terrain_z is not None         # the ground comes from the file
    out = tmp_path / "veh.gif"
    tr.animate(out, frames=3, **SMALL)
    frames = gif_frames(out)
    assert len(frames) == 3 and np.any(frames[0] != frames[-1])


def test_mp4_needs_ffmpeg(tmp_path, wheel_traj, monkeypatch):
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="ffmpeg"):
        animate(wheel_traj, tmp_path / "a.mp4", frames=2, **SMALL)
    assert not (tmp_path / "a.mp4").exists()
    # with ffmpeg found, the MP4's frames go to the ffmpeg pipe (stood in for by a counter here)
    used = []

    class FakeFFMpeg:
        def __init__(self, path, fps):
            self.path = path
            used.append(fps)
            self.frames = []

        def add(self, rgba):
            self.frames.append(rgba.shape)

        def finish(self):                     # count the frames instead of encoding them
            used.append(self.frames)

        def abort(self):
            used.append("aborted")

    monkeypatch.setattr(animation.shutil, "which", lambda name: "/usr/bin/ffmpeg")
    monkeypatch.setattr(animation, "_Mp4Frames", FakeFFMpeg)
    animate(wheel_traj, tmp_path / "b.mp4", frames=2, fps=7.0, **SMALL)
    assert used == [7.0, [(80, 100, 4)] * 2]                        # 2.5 x 2.0 in at 40 dpi, RGBA


@pytest.mark.parametrize("name", ["a.png", "a", "a.gif.txt"])
def test_bad_output_extension(tmp_path, wheel_traj, name):
    with pytest.raises(InputError, match=r"\.gif, \.mp4"):
        animate(wheel_traj, tmp_path / name, frames=2, **SMALL)


# ------------------------------------------------------------------ npz round trip
@pytest.mark.compile
def test_npz_round_trip_is_exact(tmp_path, vehicle_traj):
    tr = vehicle_traj
    path = tr.to_npz(tmp_path / "v.npz")
    back = Trajectory.from_npz(path)
    for key in NPZ_KEYS:
        if key.startswith("terrain_"):
            continue
        a, b = getattr(tr, key), getattr(back, key)
        if isinstance(a, tuple):
            assert a == b, key
        elif a is None:
            assert b is None, key
        else:
            assert np.array_equal(np.asarray(a), np.asarray(b)), key
            assert np.asarray(a).dtype == np.asarray(b).dtype, key
    assert back.n_wheels == 3 and back.joint_names == tr.joint_names and back.r1 == R1
    # written again, the file holds the same arrays (the terrain heights included)
    again = back.to_npz(tmp_path / "v2.npz")
    with np.load(path) as d1, np.load(again) as d2:
        assert sorted(d1.files) == sorted(d2.files)
        for k in d1.files:
            assert np.array_equal(d1[k], d2[k]), k


def test_npz_terrain_grid_covers_the_motion(tmp_path, wheel_traj):
    with np.load(wheel_traj.to_npz(tmp_path / "w.npz")) as d:
        x, y, z = d["terrain_x"], d["terrain_y"], d["terrain_z"]
    assert x.shape == (60,) and y.shape == (60,) and z.shape == (60, 60)
    np.testing.assert_array_equal(z, 0.1)                           # FlatTerrain(height=0.1)
    pts = np.concatenate([wheel_traj.wheel_center[:, 0], wheel_traj.contact_point[:, 0]])
    margin = 2 * (R1 + R2)
    assert x[0] == pytest.approx(pts[:, 0].min() - margin, abs=1e-12)
    assert x[-1] == pytest.approx(pts[:, 0].max() + margin, abs=1e-12)
    assert y[0] == pytest.approx(pts[:, 1].min() - margin, abs=1e-12)
    assert y[-1] == pytest.approx(pts[:, 1].max() + margin, abs=1e-12)


def test_from_npz_errors(tmp_path, wheel_traj):
    with pytest.raises(InputError, match="does not exist"):
        Trajectory.from_npz(tmp_path / "none.npz")
    (tmp_path / "text.npz").write_text("t,x\n0,1\n")
    with pytest.raises(InputError, match="not a NumPy .npz archive"):
        Trajectory.from_npz(tmp_path / "text.npz")
    np.save(tmp_path / "one.npy", np.zeros(3))
    with pytest.raises(InputError, match="single array"):
        Trajectory.from_npz(tmp_path / "one.npy")
    np.savez(tmp_path / "plan.npz", t=np.zeros(3), inputs=np.zeros((3, 3)))
    with pytest.raises(InputError, match="lacks the array.*wheel_R"):
        Trajectory.from_npz(tmp_path / "plan.npz")
    data = wheel_traj.arrays()
    data["contact_point"] = data["contact_point"][:-1]
    np.savez(tmp_path / "cut.npz", **data)
    with pytest.raises(InputError, match=r"`contact_point` must have shape \(41, 1, 3\)"):
        Trajectory.from_npz(tmp_path / "cut.npz")


# ------------------------------------------------------------------ command line
def test_cli_animate_writes_gif(tmp_path, wheel_traj, capsys):
    path = wheel_traj.to_npz(tmp_path / "trajectory.npz")
    out = tmp_path / "anim.gif"
    assert main(["animate", str(path), "--out", str(out), "--frames", "3", "--dpi", "30", "--quiet"]) == 0
    assert Image.open(out).n_frames == 3
    cap = capsys.readouterr()
    assert cap.err == "" and f"wrote {out}" in cap.out


@pytest.mark.parametrize("make, extra, words", [
    (None, [], "does not exist"),
    ("traj", ["--out", "x.png"], "x.png: unknown extension '.png'; allowed: .gif, .mp4"),
    ("traj", ["--frames", "1"], "--frames must be at least 2"),
    ("plan", [], "lacks the array"),
])
def test_cli_animate_errors_are_one_line(tmp_path, wheel_traj, capsys, make, extra, words):
    path = tmp_path / "in.npz"
    if make == "traj":
        wheel_traj.to_npz(path)
    elif make == "plan":
        np.savez(path, t=np.zeros(3), inputs=np.zeros((3, 3)))
    rc = main(["animate", str(path), *[str(tmp_path / e) if e.endswith(".png") else e for e in extra]])
    err = capsys.readouterr().err
    assert rc != 0
    assert err.count("\n") == 1 and err.startswith("wmr: error: ") and words in err
    assert "Traceback" not in err
    assert not list(Path(tmp_path).glob("*.gif"))
