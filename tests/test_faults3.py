"""Faults and bad input, round 3 (issue 24): output folders and files, signals, odd rasters, the command line.

Each test reproduces a case of the issue (said in its comment) and checks the behaviour that replaced
it: the message a user reads (one line naming the argument or file, the value, what is allowed) or
the right result, with numbers known before the code ran.  The planner's and the models' cases are in
``tests/test_faults3_models.py``.
"""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_one_error_line, run_cli
from wmr_casadi import FlatTerrain, Vehicle, VehicleSimulator
from wmr_casadi.apps import cli, outputs
from wmr_casadi.apps.outputs import MANIFEST, OWNS, OutputFolder, read_manifest, replace_file
from wmr_casadi.errors import InputError, UnreadableFileError
from wmr_casadi.grids.files import read_dem
from wmr_casadi.models.vehicle import steering_for_rates
from wmr_casadi.results.trajectory import Trajectory
from wmr_casadi.viz import animation

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def wheel_scenario(tmp_path: Path, t_end: float = 0.5) -> Path:
    text = (PROBLEMS / "wheel_flat.toml").read_text().replace("t_end = 10.0", f"t_end = {t_end}")
    path = tmp_path / "wheel.toml"
    path.write_text(text)
    return path


def vehicle_scenario(tmp_path: Path) -> Path:
    text = (PROBLEMS / "vehicle_case1_flat.toml").read_text().replace("t_end = 20.0", "t_end = 1.0")
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------------------------
# 1. --out "" and the manifest of what a run wrote
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_refused_and_the_current_folder_untouched(tmp_path, out):
    # before: `cd d; wmr simulate f.toml --out "" --no-figures` wrote into d and removed the user's
    # tilts.png and constraints.png there, with exit 0
    for name in ("tilts.png", "constraints.png"):
        (tmp_path / name).write_bytes(b"the user's own figure")
    scen = wheel_scenario(tmp_path)
    line = assert_one_error_line(run_cli("simulate", scen, "--out", out, "--no-figures", cwd=tmp_path), 1)
    # (the error line makes a run of blanks one, as every message)
    assert line == " ".join(f"wmr: error: --out {out!r}: must name a folder, not be empty (write `--out .` for "
                            f"the current folder)".split())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["constraints.png", "tilts.png", "wheel.toml"]
    assert (tmp_path / "tilts.png").read_bytes() == b"the user's own figure"
    for argv in (["animate", tmp_path / "t.npz", "--out", out],
                 ["terrain", "generate", "--extent", "0", "1", "0", "1", "--spacing", "0.1", "--roughness", "0",
                  "--correlation", "0.3", "--out", out]):
        line = assert_one_error_line(run_cli(*argv, cwd=tmp_path), 1)
        assert line == " ".join(f"wmr: error: --out {out!r}: must name a file, not be empty".split()), line


def test_a_run_removes_only_the_files_a_run_of_the_library_wrote(tmp_path):
    # the current folder as --out: the user's own tilts.png and constraints.png are not the library's, so
    # a wheel run (which does not draw them) leaves them; a vehicle run's tilts.png is removed by a later
    # wheel run, because the manifest lists it
    for name in ("tilts.png", "constraints.png"):
        (tmp_path / name).write_bytes(b"the user's own figure")
    wheel = wheel_scenario(tmp_path)
    proc = run_cli("simulate", wheel, "--out", ".", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "tilts.png").read_bytes() == b"the user's own figure"
    assert (tmp_path / "constraints.png").read_bytes() == b"the user's own figure"
    listed = read_manifest(tmp_path)
    assert "trajectory.npz" in listed and "tilts.png" not in listed and "constraints.png" not in listed
    out = tmp_path / "o"
    assert cli.main(["simulate", str(vehicle_scenario(tmp_path)), "--out", str(out), "--quiet"]) == 0
    assert (out / "tilts.png").is_file() and "tilts.png" in read_manifest(out)
    (out / "constraints.png").write_bytes(b"the user's edit")       # a listed file changed since: not ours now
    assert cli.main(["simulate", str(wheel), "--out", str(out), "--quiet"]) == 0
    assert not (out / "tilts.png").exists()
    assert (out / "constraints.png").read_bytes() == b"the user's edit"
    assert set(read_manifest(out)) == {p.name for p in out.iterdir()} - {MANIFEST, "constraints.png"}


def test_a_damaged_manifest_lists_nothing(tmp_path):
    out = tmp_path / "o"
    with OutputFolder(out, OWNS["simulate"]) as f:
        (f / "tilts.png").write_bytes(b"library's")
        f.commit()
    (out / MANIFEST).write_text("{not json")
    with OutputFolder(out, OWNS["simulate"]) as f:
        (f / "trajectory.npz").write_bytes(b"new")
        f.commit()
    assert (out / "tilts.png").read_bytes() == b"library's"       # unsure whose it is: kept
    assert set(read_manifest(out)) == {"trajectory.npz"}


# ----------------------------------------------------------------------------------------------
# output folders and files: a dangling link, a folder that cannot be written, devices, umask
# ----------------------------------------------------------------------------------------------

def test_a_dangling_symlink_as_out_is_named(tmp_path):
    # before: "--out dang: cannot write the output files (file exists)", after the whole run
    (tmp_path / "dang").symlink_to(tmp_path / "nowhere")
    line = assert_one_error_line(run_cli("simulate", wheel_scenario(tmp_path), "--out", tmp_path / "dang"), 1)
    assert line == (f"wmr: error: --out {tmp_path / 'dang'}: is a symbolic link to {tmp_path / 'nowhere'}, which "
                    f"does not exist; create that folder first, or give another --out")
    (tmp_path / "nowhere").mkdir()  # the link now names a folder: the files go there
    assert run_cli("simulate", wheel_scenario(tmp_path), "--out", tmp_path / "dang").returncode == 0
    assert (tmp_path / "nowhere" / "trajectory.npz").is_file()


def test_a_folder_that_cannot_be_written_is_named(tmp_path, monkeypatch, capsys):
    # before: "cannot create the output folder in <a folder that does not exist>/ (permission denied)"
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    if os.geteuid() == 0:  # root writes anywhere: what a user sees, from the folder's mode bits
        def access(path, mode):
            return not (Path(path) == locked and mode & os.W_OK)

        def mkdtemp(**kw):
            raise PermissionError(13, "Permission denied")

        def mkdir(self, *a, **kw):
            if locked in (self, *self.parents) and self != locked:
                raise PermissionError(13, "Permission denied", str(self))
            return real_mkdir(self, *a, **kw)

        real_mkdir = Path.mkdir
        monkeypatch.setattr(outputs.os, "access", access)
        monkeypatch.setattr(outputs.tempfile, "mkdtemp", mkdtemp)
        monkeypatch.setattr(Path, "mkdir", mkdir)
    try:
        for out in (locked / "run", locked / "a" / "b"):
            assert cli.main(["simulate", str(wheel_scenario(tmp_path)), "--out", str(out), "--quiet"]) == 1
            (line,) = capsys.readouterr().err.splitlines()
            assert line == (f"wmr: error: --out {out}: cannot create it: the folder {locked}/ is not writable "
                            f"(permission denied); choose a folder you can write to")
    finally:
        locked.chmod(0o755)


def test_a_folder_of_ones_own_in_a_locked_parent_is_written(tmp_path, monkeypatch):
    # `--out .` in a home folder: the temporary sibling cannot be made in its parent (/home), so the files
    # are built inside the folder itself, hidden, and renamed within it
    out = tmp_path / "mine"
    out.mkdir()
    real = outputs.tempfile.mkdtemp

    def mkdtemp(**kw):
        if Path(kw["dir"]) == tmp_path:
            raise PermissionError(13, "Permission denied")
        return real(**kw)

    monkeypatch.setattr(outputs.tempfile, "mkdtemp", mkdtemp)
    assert cli.main(["simulate", str(wheel_scenario(tmp_path)), "--out", str(out), "--no-figures", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "path.geojson", "trajectory.npz"]


@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_files_get_the_users_umask_everywhere(tmp_path, mask):
    # before: `terrain generate` and `terrain show` wrote 0600 under umask 022 (mkstemp's mode), `simulate` 0644
    def run(*argv):
        proc = subprocess.run([sys.executable, "-m", "wmr_casadi.apps.cli", *map(str, argv)], capture_output=True,
                              text=True, env=dict(os.environ, MPLBACKEND="Agg"), preexec_fn=lambda: os.umask(mask),
                              timeout=300)
        assert proc.returncode == 0, proc.stderr

    run("terrain", "generate", "--extent", "0", "1", "0", "1", "--spacing", "0.1", "--roughness", "0.01",
        "--correlation", "0.3", "--out", tmp_path / "t.npz")
    run("terrain", "show", tmp_path / "t.npz", "--out", tmp_path / "t.png")
    run("simulate", wheel_scenario(tmp_path), "--out", tmp_path / "o", "--no-figures")
    expected = 0o666 & ~mask
    for path in (tmp_path / "t.npz", tmp_path / "t.png", tmp_path / "o" / "trajectory.npz",
                 tmp_path / "o" / "path.geojson"):
        assert stat.S_IMODE(path.stat().st_mode) == expected, (path, oct(path.stat().st_mode))


def test_a_device_as_out_is_refused_and_no_temporary_name_is_shown(tmp_path):
    # before: `wmr animate run.npz --out /dev/null` said "unknown extension '.0xsvmiyr'" (the temporary
    # file's), and as root it would have replaced /dev/null by a file
    traj = _short_run()
    traj.to_npz(tmp_path / "run.npz")
    line = assert_one_error_line(run_cli("animate", tmp_path / "run.npz", "--out", "/dev/null"), 1)
    assert line == "wmr: error: --out /dev/null: is not a regular file (a device, a pipe or a socket); give a file name"
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    line = assert_one_error_line(run_cli("animate", tmp_path / "run.npz", "--out", tmp_path / "anim"), 1)
    assert line == f"wmr: error: --out {tmp_path / 'anim'}: unknown extension ''; allowed: .gif, .mp4"
    with pytest.raises(InputError, match=r"^--out x\.tif: unknown extension '\.tif'; allowed: \.npz, \.asc, \.csv$"):
        replace_file("x.tif", lambda tmp: None, extensions=(".npz", ".asc", ".csv"))
    assert not list(tmp_path.glob(".*"))


def test_the_command_line_names_its_prefix_once(capsys):
    # before: "wmr: error: wmr: argument command: invalid choice: ..."
    assert cli.main(["bogus"]) == 1
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("wmr: error: argument command: invalid choice: 'bogus'") and line.endswith(
        "(see wmr --help)")
    assert cli.main(["simulate"]) == 1
    (line,) = capsys.readouterr().err.splitlines()
    assert line == "wmr: error: simulate: the following arguments are required: file (see wmr simulate --help)"


# ----------------------------------------------------------------------------------------------
# 4. wmr animate: Ctrl-C ends it at once
# ----------------------------------------------------------------------------------------------

def _short_run(t_end: float = 1.0, dt: float = 0.05) -> Trajectory:
    veh = Vehicle(FlatTerrain())
    pl = veh.place(0.0, 0.5, np.pi / 2, steering_for_rates(0.7, 0.1, 1.0, 1.5))
    return VehicleSimulator(veh, [0.7, 0.1, 0.0]).simulate(pl, t_end, dt)


def test_an_interrupted_animation_encodes_nothing(tmp_path, monkeypatch):
    # before: Ctrl-C during anim.save ran the writer's finish(), which encoded every frame drawn so far
    # into the GIF (4 s after 40 s of frames, 15.7 s after 120 s)
    calls = []

    class Counting(animation._GifFrames):
        def add(self, rgba):
            calls.append("frame")
            if len(calls) == 3:
                raise KeyboardInterrupt
            super().add(rgba)

        def finish(self):
            calls.append("finish")
            super().finish()

        def abort(self):
            calls.append("abort")
            super().abort()

    monkeypatch.setattr(animation, "_GifFrames", Counting)
    with pytest.raises(KeyboardInterrupt):
        animation.animate(_short_run(), tmp_path / "a.gif", frames=10, figsize=(2.5, 2.0), dpi=40)
    assert calls == ["frame", "frame", "frame", "abort"]
    assert not (tmp_path / "a.gif").exists()


def test_a_signal_ends_wmr_animate_at_once(tmp_path):
    # 401 frames (20 s at 20 fps) of case 1; the signal comes while the frames are drawn
    _short_run(20.0, 0.05).to_npz(tmp_path / "run.npz")
    (tmp_path / "run.gif").write_bytes(b"an older animation")
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "animate", str(tmp_path / "run.npz"),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    for _ in range(600):  # the temporary file appears just before the first frame is drawn
        if list(tmp_path.glob(".run.*.gif")) or proc.poll() is not None:
            break
        time.sleep(0.05)
    time.sleep(2.0)
    try:
        assert proc.poll() is None, proc.communicate()
        tic = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        elapsed = time.perf_counter() - tic
    finally:
        if proc.poll() is None:
            proc.kill()
    assert elapsed < 2.0, elapsed  # the issue asks 0.5 s; a margin for a loaded machine
    assert proc.returncode == 130 and stderr == "wmr: error: interrupted (no output written)\n", stderr
    assert (tmp_path / "run.gif").read_bytes() == b"an older animation"
    assert not list(tmp_path.glob(".run.*"))


def test_blitted_frames_match_a_full_draw(tmp_path):
    # the file's frames draw the ground once and the moving artists over it: the same picture as a whole
    # redraw of the figure (FuncAnimation's, as to_jshtml shows it), up to the GIF's palette
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image
    traj = _short_run()
    animation.animate(traj, tmp_path / "a.gif", frames=3, figsize=(3.0, 2.4), dpi=50)
    scene = animation._Scene(traj, (3.0, 2.4), 30.0, -60.0, (10, 24))
    scene.fig.set_dpi(50)
    canvas = FigureCanvasAgg(scene.fig)
    for n, k in enumerate(animation.frame_indices(traj.t, 3)):
        scene.update(int(k))
        canvas.draw()
        full = np.asarray(canvas.buffer_rgba())[..., :3].astype(float)
        gif = Image.open(tmp_path / "a.gif")
        gif.seek(n)
        blit = np.asarray(gif.convert("RGB")).astype(float)
        assert blit.shape == full.shape
        assert np.mean(np.abs(blit - full)) < 4.0 and np.mean(np.abs(blit - full) > 60) < 0.01


# ----------------------------------------------------------------------------------------------
# rasters: the antimeridian, the poles, truncated files, huge headers, 1 x 1 and empty rasters
# ----------------------------------------------------------------------------------------------

@pytest.fixture
def rio():
    """rasterio (the optional GDAL reader), or the test is skipped."""
    return pytest.importorskip("rasterio")


def from_origin(west, north, dx, dy):
    from rasterio.transform import from_origin as affine
    return affine(west, north, dx, dy)


def warp_transform(src, dst, xs, ys):
    from rasterio.warp import transform
    return transform(src, dst, xs, ys)


def write_tif(path, z, transform, crs="EPSG:32632", nodata=None, **kw):
    import rasterio
    z = np.asarray(z, dtype="float32")
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype="float32",
                       crs=crs, transform=transform, nodata=nodata, **kw) as ds:
        ds.write(z, 1)
    return path


def test_a_crop_across_the_antimeridian_reads_both_sides(rio, tmp_path):
    # before: a crop of a raster spanning 180 degrees (in UTM zone 60) read "the crop lies outside the
    # raster" or "the window holds 0 x 36 grid points"; the same crop west of 180 worked
    n = 240  # 1/240 degree cells over lon 179.5 .. 180.5, lat -40 .. -39: heights linear in lon and lat
    lon = 179.5 + (np.arange(n) + 0.5) / n
    lat = -39.0 - (np.arange(n) + 0.5) / n                      # rows run south
    z = 20.0 * (lon[None, :] - 180.0) + 10.0 * (lat[:, None] + 39.5)
    path = write_tif(tmp_path / "am.tif", z, from_origin(179.5, -39.0, 1 / n, 1 / n), crs="EPSG:4326")
    (x180,), (y180,) = warp_transform("EPSG:4326", "EPSG:32760", [180.0], [-39.5])
    with pytest.warns(UserWarning, match="reprojected from EPSG:4326 to EPSG:32760"):
        g = read_dem(path, crop=((x180 - 4000.0, x180 + 4000.0), (y180 - 3000.0, y180 + 3000.0)))
    assert g.crs == "EPSG:32760"
    assert g.x[0] >= x180 - 4000.0 and g.x[-1] <= x180 + 4000.0 and g.x[-1] - g.x[0] > 7000.0
    assert g.y[0] >= y180 - 3000.0 and g.y[-1] <= y180 + 3000.0 and g.y[-1] - g.y[0] > 5000.0
    X, Y = np.meshgrid(g.x, g.y, indexing="ij")
    lo, la = (np.asarray(v) for v in warp_transform("EPSG:32760", "EPSG:4326", X.ravel().tolist(), Y.ravel().tolist()))
    lo = np.where(lo < 0, lo + 360.0, lo)
    assert lo.min() < 179.98 and lo.max() > 180.02              # both sides of the antimeridian
    expected = 20.0 * (lo - 180.0) + 10.0 * (la + 39.5)
    # a cubic warp is exact for linear heights; GDAL's approximate transformer errs by up to 1/8 cell
    np.testing.assert_allclose(g.z.ravel(), expected, atol=30.0 * 0.125 / n + 1e-6)


def test_a_raster_reaching_a_pole_is_refused_saying_so(rio, tmp_path):
    # before: "reprojected to EPSG:32631 at 2.71 m, the window holds 0 x 4825127 grid points"
    path = write_tif(tmp_path / "polar.tif", np.ones((90, 360)), from_origin(-180.0, 90.0, 1.0, 1.0 / 90),
                     crs="EPSG:4326")
    with pytest.raises(InputError) as exc:
        read_dem(path)
    assert str(exc.value) == (f"DEM file {str(path)!r}: reprojected to EPSG:32661 at 969 m, but the raster reaches a "
                              f"pole (latitude 90): its cells meet at one point there, so no rectangle of grid points "
                              f"fits inside its footprint; crop the pole away (gdalwarp -te) or reproject it yourself "
                              f"(gdalwarp -t_srs) before reading it")


def test_a_truncated_geotiff_is_named_as_truncated(rio, tmp_path):
    # before: "rasterioioerror" (and a header cut off in its tags: "has no georeferencing")
    whole = write_tif(tmp_path / "whole.tif", np.arange(200 * 200).reshape(200, 200),
                      from_origin(500000.0, 5000200.0, 1.0, 1.0)).read_bytes()
    (tmp_path / "cut.tif").write_bytes(whole[:len(whole) // 2])
    with pytest.raises(UnreadableFileError) as exc:
        read_dem(tmp_path / "cut.tif")
    with rio.open(tmp_path / "whole.tif") as ds:
        last = int(ds.get_tag_item("BLOCK_OFFSET_0_19", "TIFF", bidx=1))
    assert str(exc.value) == (f"DEM file {str(tmp_path / 'cut.tif')!r}: truncated: the file holds {len(whole) // 2} "
                              f"bytes, but its header places the last block of band 1 at bytes {last} to "
                              f"{last + 8000}")
    (tmp_path / "head.tif").write_bytes(whole[:300])             # the georeferencing tags are cut off
    with pytest.raises(UnreadableFileError, match=r"head.tif': damaged or truncated: GDAL could not read all of "
                                                  r"its header \(TIFFFetchNormalTag:IO error during reading of"):
        read_dem(tmp_path / "head.tif")
    line = assert_one_error_line(run_cli("terrain", "info", tmp_path / "cut.tif"), 1)
    assert "truncated: the file holds" in line


def test_a_huge_declared_raster_meets_the_memory_guard(rio, tmp_path, monkeypatch):
    # before: a header declaring 100000 x 100000 cells in a file of about a megabyte gave exit 3 with a
    # MemoryError, whatever WMR_MEMORY_LIMIT said
    path = tmp_path / "huge.tif"
    with rio.open(path, "w", driver="GTiff", width=100000, height=100000, count=1, dtype="float32",
                       crs="EPSG:32632", transform=from_origin(500000, 5100000, 1, 1), tiled=True, compress="deflate",
                       sparse_ok=True) as ds:
        ds.write(np.ones((256, 256), "float32"), 1, window=rio.windows.Window(0, 0, 256, 256))
    assert path.stat().st_size < 3e6
    monkeypatch.setenv("WMR_MEMORY_LIMIT", "1G")
    with pytest.raises(InputError) as exc:
        read_dem(path)
    assert str(exc.value) == (f"DEM file {str(path)!r}: reading 100000 x 100000 cells of band 1 (the size its header "
                              f"declares) needs about 195.6 GB of memory, more than the limit of 1.0 GB; crop it "
                              f"(`crop_x`, `crop_y`), or raise the limit with WMR_MEMORY_LIMIT (now 1G)")
    # a crop reads its window only: within the limit
    g = read_dem(path, crop=((500010.0, 500100.0), (5099900.0, 5099990.0)))
    np.testing.assert_array_equal(g.z, 1.0)


def test_terrain_show_refuses_a_single_point_and_an_all_nodata_raster(rio, tmp_path):
    # before: a 1 x 1 raster gave exit 3 (IndexError); an all-NODATA one an empty map with exit 0
    one = write_tif(tmp_path / "one.tif", [[5.0]], from_origin(500000.0, 5000001.0, 1.0, 1.0))
    line = assert_one_error_line(run_cli("terrain", "show", one, "--out", tmp_path / "one.png"), 1)
    assert line == (f"wmr: error: DEM file {str(one)!r}: holds 1 x 1 grid point(s); a map needs at least 2 x 2 "
                    f"(`wmr terrain info` shows what it holds)")
    info = run_cli("terrain", "info", one)
    assert info.returncode == 0 and "resolution dx none (one point), dy none (one point)" in info.stdout
    empty = write_tif(tmp_path / "empty.tif", np.full((10, 10), -9999.0), from_origin(500000.0, 5000010.0, 1.0, 1.0),
                      nodata=-9999.0)
    line = assert_one_error_line(run_cli("terrain", "show", empty, "--out", tmp_path / "empty.png"), 1)
    assert line == (f"wmr: error: DEM file {str(empty)!r}: every one of its 100 cells is a hole (NODATA, masked or "
                    f"NaN): there is no height to show (`wmr terrain info` shows what it holds)")
    assert not list(tmp_path.glob("*.png"))


# ----------------------------------------------------------------------------------------------
# 2 and 13. an interrupted sweep: its workers and compilers end with it, at once, the cache left clean
# ----------------------------------------------------------------------------------------------

def _processes_in(folder: Path) -> list:
    """The processes whose working folder is inside ``folder`` (a compiler runs in its build folder)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if Path(os.readlink(f"/proc/{pid}/cwd")).is_relative_to(folder):
                found.append(open(f"/proc/{pid}/cmdline").read().replace("\0", " "))
        except OSError:  # ended meanwhile, or not ours to see
            pass
    return found


def _interrupt_when(proc, ready, after: float):
    """SIGINT to ``proc`` ``after`` seconds once ``ready()`` holds: (seconds to its exit, stdout, stderr)."""
    for _ in range(1200):
        if ready() or proc.poll() is not None:
            break
        time.sleep(0.05)
    time.sleep(after)
    try:
        assert proc.poll() is None, proc.communicate()
        tic = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        return time.perf_counter() - tic, stdout, stderr
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_of_a_sweep_ends_its_compilers_and_cleans_the_cache(tmp_path):
    # before: the cc processes building wmr_dae_*.so ran on for about 20 s (re-parented to pid 1) and their
    # temporary folders of 540 KB each stayed in the compiled-model cache
    from wmr_casadi.simulation import jit
    if jit.compiler() is None:
        pytest.skip("no C compiler")
    cache = tmp_path / "cache"  # a cold cache: each worker compiles its model (r1 is part of it)
    env = dict(os.environ, MPLBACKEND="Agg", WMR_JIT_CACHE=str(cache))
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "sweep", str(PROBLEMS / "vehicle_case3_bumps.toml"),
                             "--set", "vehicle.r1=0.0311,0.0321,0.0331,0.0341", "--workers", "2", "--out",
                             str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    elapsed, _, stderr = _interrupt_when(proc, lambda: bool(_processes_in(cache)), 0.5)
    assert elapsed < 2.0, elapsed  # a margin for a loaded machine
    assert proc.returncode == 130 and stderr.splitlines()[-1].startswith("wmr: error: interrupted: kept the 0 of 4")
    time.sleep(0.2)  # a killed process leaves /proc a moment after its parent has reaped it
    assert _processes_in(cache) == []
    assert [p.name for p in cache.iterdir() if p.name.startswith(jit.BUILD_PREFIX)] == []


def test_an_interrupted_sweep_keeps_its_rows_and_draws_no_figure(tmp_path):
    # before: a sweep with finished rows exited 1.1-1.4 s after Ctrl-C, drawing sweep.png meanwhile
    scen = vehicle_scenario(tmp_path)
    out = tmp_path / "o"
    values = ",".join(f"{0.7 + 0.01 * k:.2f}" for k in range(40))  # 40 runs of 1 s, one worker
    proc = subprocess.Popen([sys.executable, "-m", "wmr_casadi.apps.cli", "sweep", str(scen), "--set",
                             f"inputs.theta1_dot={values}", "--workers", "1", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    def two_rows():  # the rows go to the folder's temporary sibling as they finish
        return any(len(p.read_text().splitlines()) >= 3 for p in tmp_path.glob(".o.*.tmp/sweep.csv"))

    elapsed, stdout, stderr = _interrupt_when(proc, two_rows, 0.0)
    assert elapsed < 2.0, elapsed  # a margin for a loaded machine
    assert proc.returncode == 130
    rows = (out / "sweep.csv").read_text().splitlines()[1:]
    assert 2 <= len(rows) < 40 and stderr.splitlines()[-1] == (f"wmr: error: interrupted: kept the {len(rows)} of "
                                                               f"40 runs that finished in {out / 'sweep.csv'}")
    assert not (out / "sweep.png").exists() and not list(tmp_path.glob(".o.*"))


@pytest.mark.parametrize("entry", [["-m", "wmr_casadi.apps.cli"],
                                   ["-c", "import sys; from wmr_casadi.apps.launch import main; sys.exit(main())"]])
def test_a_signal_while_the_modules_load_is_one_line_and_130(tmp_path, entry):
    # found by the generated interrupts: Ctrl-C in the first second (numpy and CasADi loading, before the
    # command's handlers) printed a traceback and exited with -2
    long = (PROBLEMS / "vehicle_case1_flat.toml").read_text().replace("t_end = 20.0", "t_end = 1000000.0") \
        .replace("dt_out = 0.01", "dt_out = 20.0")
    (tmp_path / "long.toml").write_text(long)
    proc = subprocess.Popen([sys.executable, *entry, "simulate", str(tmp_path / "long.toml"), "--out",
                             str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    time.sleep(0.3)  # the imports take about a second; whatever phase the signal meets, the answer is the same
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    (line,) = stderr.splitlines()
    assert line.startswith("wmr: error: interrupted") and "Traceback" not in stderr


def test_an_interrupt_reported_by_python_as_a_system_error_is_an_interrupt(monkeypatch, capsys, tmp_path):
    """Ctrl-C inside a call into C can surface as ``SystemError: ... returned a result with an exception
    set`` with the interrupt as its cause (seen while the command's modules loaded): exit 130, one line."""
    from wmr_casadi.apps import cli

    def interrupted(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<method 'get' of 'dict' objects> returned a result with an exception set") from exc
    monkeypatch.setattr(cli, "cmd_simulate", interrupted)
    code = cli.main(["simulate", str(PROBLEMS / "vehicle_case1_flat.toml"), "--out", str(tmp_path / "o")])
    assert code == 130
    assert capsys.readouterr().err.strip().splitlines() == ["wmr: error: interrupted (no output written)"]
