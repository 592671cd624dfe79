"""The numpy geometry that the drawings share: torus meshes, frame times, a grid thinned for display and
heights read off it.

The animation (matplotlib) and the interactive scenes (plotly) draw the same wheels at the same sample
times from these; nothing here imports a plotting package.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..errors import InputError, InputTypeError, describe

__all__ = ["torus_mesh", "frame_indices", "positive_number", "display_strides", "thin_grid", "grid_heights"]


def torus_mesh(r1: float, r2: float, R: np.ndarray, c: np.ndarray, n_tube: int = 10, n_around: int = 24):
    """World coordinates of a torus wheel mesh.

    Parameters
    ----------
    r1, r2 : float
        Tube radius and distance from the axle to the tube centre (m).
    R : array_like, shape (3, 3)
        Rotation of the wheel frame {w} (axle = x) in the world.
    c : array_like, shape (3,)
        Wheel centre (origin of {w}) in the world.
    n_tube, n_around : int
        Mesh lines in ``u`` (around the tube) and ``v`` (around the axle).

    Returns
    -------
    X, Y, Z : ndarray, shape (n_tube + 1, n_around + 1)
        ``c + R X(u, v)`` with ``X(u, v) = (r1 cos u, cos v (r2 + r1 sin u), sin v (r2 + r1 sin u))``;
        the last row and column repeat the first (a closed mesh), so the mean over the others is ``c``.
    """
    u = np.linspace(0.0, 2 * np.pi, n_tube + 1)[:, None]
    v = np.linspace(0.0, 2 * np.pi, n_around + 1)[None, :]
    rho = r2 + r1 * np.sin(u)
    P = np.stack(np.broadcast_arrays(r1 * np.cos(u), np.cos(v) * rho, np.sin(v) * rho), -1)  # (nu, nv, 3)
    W = P @ np.asarray(R, float).T + np.asarray(c, float)
    return W[..., 0], W[..., 1], W[..., 2]


def positive_number(val, name: str) -> float:
    """``val`` as a float if it is a finite number > 0, else an :class:`InputError` naming ``name``."""
    if not isinstance(val, (int, float, np.integer, np.floating)) or isinstance(val, bool) \
            or not np.isfinite(val) or val <= 0:
        raise InputError(f"`{name}` must be a positive number, got {val!r}")
    return float(val)


def frame_indices(t: np.ndarray, frames: Optional[int] = None, fps: float = 20.0, speed: float = 1.0) -> np.ndarray:
    """Sample indices of the frames: ``frames`` evenly spaced times, each at its nearest sample.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), increasing.
    frames : int, optional
        Number of frames, 2 <= frames <= N.  Default: the frames of real-time
        playback at ``fps`` and ``speed``, ``1 + round(fps * duration / speed)``,
        at most ``N``.
    fps : float
        Frames per second of the animation.
    speed : float
        Playback speed (2 plays twice as fast as real time); used only for the default ``frames``.

    Returns
    -------
    ndarray of int, shape (frames,)
        Strictly increasing sample indices, the first 0 and the last N - 1.
    """
    t = np.asarray(t, float)
    N = t.size
    if N < 2:
        raise InputError(f"an animation needs a trajectory of at least 2 samples, got {N}")
    positive_number(fps, "fps")
    positive_number(speed, "speed")
    if frames is None:
        frames = int(min(N, 1 + round(fps * (t[-1] - t[0]) / speed)))
        frames = max(frames, 2)
    elif not isinstance(frames, (int, np.integer)) or isinstance(frames, bool):
        raise InputTypeError(f"`frames` must be an integer, got {describe(frames)}")
    if not 2 <= frames <= N:
        raise InputError(f"`frames` must be between 2 and the number of samples N = {N}, got {frames}")
    target = np.linspace(t[0], t[-1], frames)
    right = np.clip(np.searchsorted(t, target), 1, N - 1)
    idx = np.where(target - t[right - 1] <= t[right] - target, right - 1, right)  # nearest sample
    if np.any(np.diff(idx) <= 0):
        # samples sparser than the frames somewhere (an uneven grid): evenly spaced indices instead
        idx = np.round(np.linspace(0, N - 1, frames)).astype(int)
    return idx


def display_strides(shape: tuple, max_points: int) -> tuple:
    """The smallest equal strides ``(s, s)`` that keep at most ``max_points`` nodes of a grid of ``shape``.

    Parameters
    ----------
    shape : tuple of int
        ``(nx, ny)``.
    max_points : int
        Largest number of nodes kept (>= 4).

    Returns
    -------
    tuple of int
        ``(sx, sy)``, both 1 when the grid fits.
    """
    nx, ny = shape
    s = max(1, math.ceil(math.sqrt(nx * ny / max_points)))
    while _kept(nx, s) * _kept(ny, s) > max_points:
        s += 1
    return s, s


def _kept(n: int, s: int) -> int:
    """Nodes kept of ``n`` at stride ``s``: every s-th and the last."""
    return len(range(0, n, s)) + (0 if (n - 1) % s == 0 else 1)


def thin_grid(x: np.ndarray, y: np.ndarray, z: np.ndarray, max_points: int):
    """Every ``s``-th node of a grid along each axis, and the last, for display: the heights kept are the
    grid's own (no averaging), and the extent is the grid's.

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
        Heights ``z[i, j]`` at ``(x[i], y[j])``.
    max_points : int
        Largest number of nodes kept (>= 4).

    Returns
    -------
    xs : ndarray, shape (mx,)
    ys : ndarray, shape (my,)
    zs : ndarray, shape (mx, my)
        ``z[ix][:, iy]``: the heights at the nodes kept, unchanged.
    strides : tuple of int
        ``(sx, sy)``; ``(1, 1)`` when nothing was thinned.
    """
    if not isinstance(max_points, (int, np.integer)) or isinstance(max_points, bool) or max_points < 4:
        raise InputError(f"`max_points` must be an integer >= 4, got {describe(max_points)}")
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z)
    sx, sy = display_strides(z.shape, int(max_points))
    ix = _indices(len(x), sx)
    iy = _indices(len(y), sy)
    return x[ix], y[iy], z[np.ix_(ix, iy)], (sx, sy)


def _indices(n: int, s: int) -> np.ndarray:
    idx = np.arange(0, n, s)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def grid_heights(x: np.ndarray, y: np.ndarray, z: np.ndarray, px, py) -> np.ndarray:
    """Bilinear heights of a grid at points (for drawing on the displayed ground, never for computing).

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
    px, py : array_like
        Points, broadcast together; those outside the grid take the nearest edge's heights.

    Returns
    -------
    ndarray
        The heights, of the broadcast shape.
    """
    px, py = np.broadcast_arrays(np.asarray(px, float), np.asarray(py, float))
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
    i = np.clip(np.searchsorted(x, px) - 1, 0, len(x) - 2)
    j = np.clip(np.searchsorted(y, py) - 1, 0, len(y) - 2)
    a = np.clip((px - x[i]) / (x[i + 1] - x[i]), 0.0, 1.0)
    b = np.clip((py - y[j]) / (y[j + 1] - y[j]), 0.0, 1.0)
    return ((1 - a) * (1 - b) * z[i, j] + a * (1 - b) * z[i + 1, j]
            + (1 - a) * b * z[i, j + 1] + a * b * z[i + 1, j + 1])
