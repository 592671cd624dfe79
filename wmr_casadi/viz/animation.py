"""Animations of a trajectory: torus wheels and platform moving over the terrain (GIF, or MP4 with ffmpeg).

Each frame draws, in one 3-D matplotlib scene with fixed axes,

* the terrain: the heights sampled around the motion
  (:meth:`Trajectory.terrain_grid`, also stored in ``trajectory.npz``); a
  trajectory without a terrain and without stored heights is drawn with
  **no ground**;
* every wheel as a torus mesh ``c + R X(u, v)`` from ``r1``, ``r2``,
  ``wheel_R`` and ``wheel_center`` (the wheel-frame parametrisation of
  :class:`~wmr_casadi.surfaces.Torus`, axle = body x, outer radius
  ``r1 + r2``), in alternating sectors so that the spin shows;
* for a vehicle, the platform: the triangle of the three wheel centres
  (the mount points, fixed in the platform frame), point P and an arrow
  along the platform's forward axis ``platform_R[:, 1]``;
* the contact points (red dots) and the contact paths travelled so far.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Optional

import matplotlib
import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LightSource
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

from ..errors import InputError, echo
from ..progress import as_progress
from .maps import label_file_coordinates
# the wheels' meshes and the frame times are the interactive scene's too (viz.scene)
from .meshes import frame_indices, positive_number, torus_mesh

__all__ = ["animate", "frame_indices", "torus_mesh", "write_frames", "FORMATS"]

#: Output formats by file extension.
FORMATS = (".gif", ".mp4")

_WHEEL_COLOURS = (("tab:blue", "lightsteelblue"), ("tab:orange", "navajowhite"), ("tab:green", "palegreen"))


def _output_path(out) -> Path:
    path = Path(out)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise InputError(f"animation file {str(path)!r}: the extension must be one of "
                         f"{', '.join(FORMATS)} (GIF, or MP4 with ffmpeg), got {path.suffix or 'none'!r}")
    if ext == ".mp4" and _ffmpeg() is None:
        raise InputError(f"animation file {str(path)!r}: writing MP4 needs ffmpeg, which is not on the PATH; "
                         f"install ffmpeg or write a .gif")
    return path


def _ffmpeg() -> str | None:
    return shutil.which(matplotlib.rcParams["animation.ffmpeg_path"])


def animate(traj, out: str | Path | None = None, *, frames: Optional[int] = None, fps: float = 20.0,
            speed: float = 1.0, figsize=(6.4, 4.8), dpi: int = 80, elev: float = 30.0, azim: float = -60.0,
            mesh=(10, 24), progress=None) -> FuncAnimation:
    """Animate a trajectory: torus wheels, platform and contact points over the terrain.

    Parameters
    ----------
    traj : Trajectory
        A simulated run or one read by :meth:`Trajectory.from_npz`.
    out : str or Path, optional
        Write the animation there: ``.gif`` (Pillow) or ``.mp4`` (needs
        ``ffmpeg`` on the PATH).
    frames : int, optional
        Number of frames (2 <= frames <= N), at evenly spaced times from the
        first to the last sample (each frame shows the nearest sample).  By
        default ``1 + round(fps * duration / speed)``, at most N: real-time
        playback at ``speed`` 1.
    fps : float
        Frames per second of the playback.
    speed : float
        Playback speed relative to real time, for the default ``frames``.
    figsize : tuple of float
        Figure size (inches).
    dpi : int
        Resolution of the written frames.
    elev, azim : float
        View angles (degrees).
    mesh : tuple of int
        ``(n_tube, n_around)`` mesh lines of each torus.
    progress : Progress or bool, optional
        Report the frames written (see :mod:`wmr_casadi.progress`).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Not attached to pyplot (no window, no figure left open); in Jupyter
        show it with ``IPython.display.HTML(anim.to_jshtml())``.

    Raises
    ------
    InputError
        For an output extension other than ``.gif``/``.mp4``, an MP4 without
        ffmpeg, a bad ``frames``, ``fps`` or ``speed``.
    KeyboardInterrupt
        On Ctrl-C, at once: the frames drawn so far are dropped (no partial file is encoded).

    Notes
    -----
    Without a terrain (neither ``traj.terrain`` nor stored ``terrain_z``),
    no ground is drawn.  Pillow merges identical consecutive GIF frames, so a
    wheel that does not move gives fewer frames in the file.  A file is drawn by
    blitting: the ground and the axes once, then per frame only what moves over them
    (the ground is always behind the wheels, see :class:`_Scene`).
    """
    path = _output_path(out) if out is not None else None
    fps = positive_number(fps, "fps")
    positive_number(dpi, "dpi")
    if not (len(figsize) == 2 and all(positive_number(v, "figsize") for v in figsize)):
        raise InputError(f"`figsize` must be (width, height) in inches, got {echo(figsize)}")
    if not (len(mesh) == 2 and all(isinstance(m, (int, np.integer)) and m >= 3 for m in mesh)):
        raise InputError(f"`mesh` must be two integers >= 3 (n_tube, n_around), got {echo(mesh)}")
    idx = frame_indices(traj.t, frames, fps, speed)
    scene = _Scene(traj, figsize, elev, azim, mesh)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        sink = _GifFrames(path, fps) if path.suffix.lower() == ".gif" else _Mp4Frames(path, fps)
        write_frames(scene, idx, dpi, sink, as_progress(progress))
    anim = FuncAnimation(scene.fig, scene.draw, frames=list(idx), init_func=lambda: [], blit=False,
                         interval=1000.0 / fps, repeat=True, cache_frame_data=False)
    if path is not None:  # written already: no "deleted without rendering anything" warning when it is dropped
        anim._draw_was_started = True
    return anim


def write_frames(scene: "_Scene", idx, dpi: float, sink, progress=None) -> None:
    """Draw the frames ``idx`` of ``scene`` and hand each to ``sink`` (``add(rgba)``, ``finish()``, ``abort()``).

    The ground and the axes are drawn once; each frame restores them and draws the moving artists
    over them, in their fixed order.  On any exception (Ctrl-C) the sink is aborted, so that
    nothing is encoded after it.

    Parameters
    ----------
    scene : _Scene
    idx : sequence of int
        Sample indices of the frames.
    dpi : float
        Resolution of the frames.
    sink : object
        Receives ``(height, width, 4)`` uint8 frames.
    progress : Progress, optional
    """
    fig = scene.fig
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    moving = scene.moving
    for artist in moving:
        artist.set_visible(False)
    # the title is placed as the axes are drawn: drawn (unseen) with a text, so that it sits where a full
    # draw puts it
    scene.title.set_visible(True)
    scene.title.set_alpha(0.0)
    scene.update(int(idx[0]))
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    scene.title.set_alpha(None)
    for artist in moving:
        artist.set_visible(True)
    ax = scene.ax
    if progress is not None and progress.enabled:
        progress.start(f"writing {sink.path.name}")
    try:
        for n, k in enumerate(idx):
            scene.update(int(k))
            canvas.restore_region(background)
            for artist in moving:
                if hasattr(artist, "do_3d_projection"):
                    artist.do_3d_projection()
                ax.draw_artist(artist)
            sink.add(np.asarray(canvas.buffer_rgba()))
            if progress is not None and progress.enabled:
                progress.update(f"frame {n + 1} / {len(idx)}")
        sink.finish()
    except BaseException:
        sink.abort()
        raise
    finally:
        if progress is not None:
            progress.finish()


class _GifFrames:
    """GIF frames, each reduced to a palette as it comes (a byte a pixel), written by Pillow at the end."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps, self.frames = path, fps, []

    def add(self, rgba: np.ndarray) -> None:
        rgb = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
        self.frames.append(rgb.quantize(colors=255, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))

    def finish(self) -> None:
        self.frames[0].save(self.path, save_all=True, append_images=self.frames[1:],
                            duration=int(1000 / self.fps), loop=0)

    def abort(self) -> None:
        self.frames = []


class _Mp4Frames:
    """MP4 frames piped to ffmpeg as they come (raw RGBA); ended at once on abort."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps, self.proc = path, fps, None

    def add(self, rgba: np.ndarray) -> None:
        if self.proc is None:
            h, w = rgba.shape[:2]
            self.proc = subprocess.Popen(
                [_ffmpeg(), "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{w}x{h}",
                 "-r", f"{self.fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-vcodec", "libx264",
                 "-pix_fmt", "yuv420p", str(self.path)],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.proc.stdin.write(np.ascontiguousarray(rgba).tobytes())

    def finish(self) -> None:
        if self.proc is None:
            return
        _, err = self.proc.communicate()
        if self.proc.returncode != 0:
            raise InputError(f"animation file {str(self.path)!r}: ffmpeg failed ({' '.join(err.decode().split())[:300]})")

    def abort(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()


def _shaded(colours: np.ndarray, normals: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Face colours (n, 4) lit by ``light`` (3,), as mplot3d shades a surface: 0.3 to 1 of each colour."""
    length = np.linalg.norm(normals, axis=1)
    shade = np.where(length > 0, normals @ light / np.where(length > 0, length, 1.0), 0.0)
    out = colours.copy()
    out[:, :3] *= (0.3 + 0.7 * (shade + 1.0) / 2.0)[:, None]
    return out


class _Scene:
    """The figure of an animation: static ground and axes, moving wheels, platform and contacts.

    The moving artists are made once and moved by :meth:`update`.  They are drawn in a fixed order
    over the ground (``computed_zorder=False``): mplot3d's depth sort of whole collections put the
    large ground surface in front of the wheels, and the fixed order lets a file's frames be blitted.
    """

    def __init__(self, traj, figsize, elev, azim, mesh):
        self.traj = traj
        self.mesh = tuple(int(m) for m in mesh)
        self.fig = Figure(figsize=figsize)
        self.ax = ax = self.fig.add_subplot(projection="3d", computed_zorder=False)
        rho = traj.r1 + traj.r2
        pts = np.concatenate([traj.wheel_center.reshape(-1, 3), traj.contact_point.reshape(-1, 3)])
        lo, hi = pts.min(0) - rho, pts.max(0) + rho
        grid = traj.terrain_grid() if hasattr(traj, "terrain_grid") else {}
        if grid:
            X, Y = np.meshgrid(grid["terrain_x"], grid["terrain_y"], indexing="ij")
            Z = grid["terrain_z"]
            ax.plot_surface(X, Y, Z, cmap="terrain", alpha=0.8, linewidth=0, antialiased=False, zorder=0)
            # the box holds the whole ground: mplot3d does not clip surfaces to the axes
            lo = np.minimum(lo, [X.min(), Y.min(), Z.min()])
            hi = np.maximum(hi, [X.max(), Y.max(), Z.max()])
        span = np.maximum(hi - lo, 1e-3)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(span))  # equal scales: round wheels
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        # drawn in the terrain's coordinates, labelled in the file's
        label_file_coordinates({"animation": ax.figure}, getattr(traj, "origin", None))
        self.title = ax.set_title("")
        # sector colours: alternate every 3 mesh cells around the axle, so the spin is visible
        nu, nv = self.mesh
        sectors = ((np.arange(nv)[None, :] // 3 + np.zeros((nu, 1), int)) % 2).ravel()
        self.light = LightSource(azdeg=225, altdeg=19.4712).direction  # mplot3d's default light
        W = traj.wheel_center.shape[1]
        self.colours, self.wheels, self.paths = [], [], []
        for i in range(W):
            dark, light = _WHEEL_COLOURS[i % len(_WHEEL_COLOURS)]
            self.colours.append(np.where(sectors[:, None] == 1, matplotlib.colors.to_rgba(dark),
                                         matplotlib.colors.to_rgba(light)))
            wheel = Poly3DCollection([], linewidth=0.2, edgecolor="0.3", zorder=2)
            ax.add_collection3d(wheel)
            self.wheels.append(wheel)
            self.paths += ax.plot([], [], [], color=dark, lw=1.0, zorder=1)
        self.contacts = ax.scatter([0.0] * W, [0.0] * W, [0.0] * W, color="red", s=18, depthshade=False, zorder=4)
        self.moving = [*self.paths, *self.wheels]
        self.platform = None
        if traj.platform_p is not None and W >= 3:
            self.platform = Poly3DCollection([np.zeros((3, 3))], facecolor=(0.4, 0.4, 0.4, 0.5), edgecolor="k",
                                             zorder=3)
            ax.add_collection3d(self.platform)
            (self.arrow,) = ax.plot([], [], [], color="k", lw=2, zorder=4)
            self.point = ax.scatter([0.0], [0.0], [0.0], color="k", s=12, depthshade=False, zorder=4)
            self.moving += [self.platform, self.contacts, self.arrow, self.point]
        else:
            self.moving.append(self.contacts)
        self.moving.append(self.title)

    def update(self, k: int) -> None:
        """Move the artists to sample ``k``."""
        tr = self.traj
        nu, nv = self.mesh
        for i, wheel in enumerate(self.wheels):
            X, Y, Z = torus_mesh(tr.r1, tr.r2, tr.wheel_R[k, i], tr.wheel_center[k, i], nu, nv)
            G = np.stack([X, Y, Z], -1)                              # (nu + 1, nv + 1, 3)
            # each cell's corners in plot_surface's order, and its normal as mplot3d computes it
            quads = np.stack([G[:-1, :-1], G[:-1, 1:], G[1:, 1:], G[1:, :-1]], 2).reshape(-1, 4, 3)
            normals = np.cross(quads[:, 0] - quads[:, 1], quads[:, 1] - quads[:, 2])
            wheel.set_verts(quads)
            wheel.set_facecolor(_shaded(self.colours[i], normals, self.light))
            path = tr.contact_point[:k + 1, i]
            self.paths[i].set_data_3d(path[:, 0], path[:, 1], path[:, 2])
        cp = tr.contact_point[k]
        self.contacts.set_offsets(cp[:, :2])
        self.contacts.set_3d_properties(cp[:, 2], "z")
        if self.platform is not None:
            self.platform.set_verts([tr.wheel_center[k, :3]])
            P = tr.platform_p[k]
            fwd = tr.platform_R[k][:, 1] * 0.5 * (tr.r1 + tr.r2)
            self.arrow.set_data_3d([P[0], P[0] + fwd[0]], [P[1], P[1] + fwd[1]], [P[2], P[2] + fwd[2]])
            self.point.set_offsets([P[:2]])
            self.point.set_3d_properties([P[2]], "z")
        self.title.set_text(f"t = {tr.t[k]:.2f} s")

    def draw(self, k: int):
        """:meth:`update` for :class:`~matplotlib.animation.FuncAnimation`; the moving artists."""
        self.update(k)
        return self.moving
