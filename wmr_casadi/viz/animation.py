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
from pathlib import Path
from typing import Optional

import matplotlib
import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..errors import InputError, echo
from ..progress import as_progress
from .maps import label_file_coordinates
# the wheels' meshes and the frame times are the interactive scene's too (viz.scene)
from .meshes import frame_indices, positive_number, torus_mesh

__all__ = ["animate", "frame_indices", "torus_mesh", "FORMATS"]

#: Output formats by file extension.
FORMATS = (".gif", ".mp4")

_WHEEL_COLOURS = (("tab:blue", "lightsteelblue"), ("tab:orange", "navajowhite"), ("tab:green", "palegreen"))


def _output_path(out) -> Path:
    path = Path(out)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise InputError(f"animation file {str(path)!r}: the extension must be one of "
                         f"{', '.join(FORMATS)} (GIF, or MP4 with ffmpeg), got {path.suffix or 'none'!r}")
    if ext == ".mp4" and shutil.which(matplotlib.rcParams["animation.ffmpeg_path"]) is None:
        raise InputError(f"animation file {str(path)!r}: writing MP4 needs ffmpeg, which is not on the PATH; "
                         f"install ffmpeg or write a .gif")
    return path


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

    Notes
    -----
    Without a terrain (neither ``traj.terrain`` nor stored ``terrain_z``),
    no ground is drawn.  Pillow merges identical consecutive GIF frames, so a
    wheel that does not move gives fewer frames in the file.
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
    anim = FuncAnimation(scene.fig, scene.draw, frames=list(idx), init_func=lambda: [], blit=False,
                         interval=1000.0 / fps, repeat=True, cache_frame_data=False)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = PillowWriter(fps=fps) if path.suffix.lower() == ".gif" else FFMpegWriter(fps=fps)
        rep = as_progress(progress)
        callback = None
        if rep is not None and rep.enabled:
            rep.start(f"writing {path.name}")
            callback = lambda i, n: rep.update(f"frame {i + 1} / {n}")  # noqa: E731
        try:
            anim.save(str(path), writer=writer, dpi=dpi, progress_callback=callback)
        finally:
            if rep is not None:
                rep.finish()
    return anim


class _Scene:
    """The figure of an animation: static ground and axes, moving wheels, platform and contacts."""

    def __init__(self, traj, figsize, elev, azim, mesh):
        self.traj = traj
        self.mesh = tuple(int(m) for m in mesh)
        self.fig = Figure(figsize=figsize)
        # fixed drawing order (ground, wheels, marks): mplot3d's depth sort of whole collections
        # put the large ground surface in front of the wheels
        self.ax = ax = self.fig.add_subplot(projection="3d", computed_zorder=False)
        self.moving: list = []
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
        self.sectors = (np.arange(nv)[None, :] // 3 + np.zeros((nu, 1), int)) % 2

    def draw(self, k: int):
        tr, ax = self.traj, self.ax
        for artist in self.moving:
            artist.remove()
        self.moving = []
        W = tr.wheel_center.shape[1]
        for i in range(W):
            X, Y, Z = torus_mesh(tr.r1, tr.r2, tr.wheel_R[k, i], tr.wheel_center[k, i], *self.mesh)
            dark, light = _WHEEL_COLOURS[i % len(_WHEEL_COLOURS)]
            colours = np.where(self.sectors[..., None] == 1, matplotlib.colors.to_rgba(dark),
                               matplotlib.colors.to_rgba(light))
            self.moving.append(ax.plot_surface(X, Y, Z, facecolors=colours, linewidth=0.2, edgecolor="0.3",
                                               shade=True, rstride=1, cstride=1, zorder=2))
            path = tr.contact_point[:k + 1, i]
            self.moving += ax.plot(path[:, 0], path[:, 1], path[:, 2], color=dark, lw=1.0, zorder=1)
        cp = tr.contact_point[k]
        self.moving.append(ax.scatter(cp[:, 0], cp[:, 1], cp[:, 2], color="red", s=18, depthshade=False,
                                      zorder=4))
        if tr.platform_p is not None and W >= 3:
            tri = Poly3DCollection([tr.wheel_center[k, :3]], facecolor=(0.4, 0.4, 0.4, 0.5), edgecolor="k", zorder=3)
            ax.add_collection3d(tri)
            self.moving.append(tri)
            P = tr.platform_p[k]
            fwd = tr.platform_R[k][:, 1] * 0.5 * (tr.r1 + tr.r2)
            self.moving += ax.plot([P[0], P[0] + fwd[0]], [P[1], P[1] + fwd[1]], [P[2], P[2] + fwd[2]],
                                   color="k", lw=2, zorder=4)
            self.moving.append(ax.scatter([P[0]], [P[1]], [P[2]], color="k", s=12, depthshade=False, zorder=4))
        self.title.set_text(f"t = {tr.t[k]:.2f} s")
        return self.moving
