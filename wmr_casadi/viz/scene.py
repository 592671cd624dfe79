"""Interactive 3-D scenes (plotly): the ground in hillshade colours, each wheel as its torus, the platform, the
contact and wheel-centre paths, contact transfers, obstacles and a plan's nodes, with a time slider and
play/pause; and the standalone HTML page of a scene (``wmr view``, ``view.html``).

Everything here works on numpy arrays (:class:`Ground`, :class:`RunLayer`); plotly is the optional
``explore`` extra, imported only by the functions that build a figure.

**Coordinates.**  The data are the terrain's local coordinates (the file's less ``origin``) and the axes'
tick labels and the hovers give the file's: WebGL draws in 32-bit floats, which near UTM coordinates
(5e6 m) are 0.5 m apart, so a wheel drawn there would be noise.  ``fig.layout.meta["origin"]`` is the
shift from the data to the file's coordinates.

**Ground.**  A grid larger than :data:`MAX_POINTS` nodes is thinned for display (every s-th node along
each axis and the last, :func:`~wmr_casadi.viz.meshes.thin_grid`): the heights drawn are the grid's
own at the nodes kept, and the figure says how much was left out.  Nothing is ever computed on it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..errors import InputError, InputTypeError, describe
from .meshes import frame_indices, positive_number, thin_grid
from .traces import (axis_ticks, goal_traces, nodes_trace, obstacle_traces, run_traces, terrain_trace,
                     time_controls, vehicle_traces)

__all__ = ["Ground", "RunLayer", "scene_dict", "scene_figure", "figure_json", "write_html", "plotly_objects",
           "PLOTLY_HINT", "MAX_POINTS", "FRAMES"]

#: What to install for the scenes.
PLOTLY_HINT = "pip install 'wmr-casadi[explore]'"
#: Largest number of ground nodes drawn: a 3601 x 3601 tile is drawn at every 6th node (601 x 601), its
#: heights and colours about 6 MB of the page, plotly.js 5 MB more.
MAX_POINTS = 400_000
#: Largest number of animation frames (each holds the wheels' meshes: about 20 kB).
FRAMES = 120
#: The page's plotly options: no plotly logo, a picture button that saves a PNG.
CONFIG = {"displaylogo": False, "responsive": True, "toImageButtonOptions": {"format": "png", "scale": 2}}


def plotly_objects(what: str = "an interactive scene"):
    """``plotly.graph_objects``, or an :class:`InputError` saying which extra to install.

    Parameters
    ----------
    what : str
        What needs plotly, for the message (``"Trajectory.show()"``).
    """
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise InputError(f"{what} needs plotly, which is not installed: {PLOTLY_HINT}") from None
    return go


@dataclass
class Ground:
    """Heights to draw, ``z[i, j]`` at ``(x[i], y[j])`` in the terrain's local coordinates (m).

    Attributes
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
    strides : tuple of int
        Every ``strides[0]``-th node along x (and the last) of the source grid is drawn, likewise y.
    full_shape : tuple of int
        The source grid's shape.
    source : str
        Where the heights come from, for the figure's note (``"the DEM's nodes"``).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    strides: tuple = (1, 1)
    full_shape: tuple = ()
    source: str = ""

    @classmethod
    def from_grid(cls, x, y, z, max_points: int = MAX_POINTS, source: str = "") -> "Ground":
        """A grid thinned to at most ``max_points`` nodes for display (the heights kept unchanged).

        Parameters
        ----------
        x : array_like, shape (nx,)
        y : array_like, shape (ny,)
        z : array_like, shape (nx, ny)
            Increasing x and y (local coordinates, m), at least 2 each; finite heights (m).
        max_points : int
            Largest number of nodes drawn.
        source : str
            Where the heights come from.
        """
        x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
        if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2 or z.shape != (len(x), len(y)):
            raise InputError(f"ground heights must be x (nx,), y (ny,) with nx, ny >= 2 and z (nx, ny), got "
                             f"{x.shape}, {y.shape}, {z.shape}")
        xs, ys, zs, strides = thin_grid(x, y, z, max_points)
        return cls(xs, ys, zs, strides, z.shape, source)

    @property
    def thinned(self) -> bool:
        """True if some nodes of the source grid are not drawn."""
        return tuple(self.strides) != (1, 1)

    def note(self) -> str:
        """One line on what the ground shows, and how much was left out for display."""
        nx, ny = self.z.shape
        what = f"ground: {self.source + ', ' if self.source else ''}{nx} x {ny} nodes"
        if self.thinned:
            fx, fy = self.full_shape
            what += (f", thinned for display: every {self.strides[0]}th node of {fx} x {fy} "
                     f"({nx * ny / (fx * fy):.1%} of them; the heights drawn are the grid's own)")
        return what


@dataclass
class RunLayer:
    """A run as the scene draws it (local coordinates, m; N samples, W wheels).

    Attributes
    ----------
    t : ndarray, shape (N,)
    r1, r2 : ndarray, shape (W,)
        Torus radii of each wheel.
    wheel_R : ndarray, shape (N, W, 3, 3)
    wheel_center, contact_point : ndarray, shape (N, W, 3)
    platform_p : ndarray, shape (N, 3), or None
        Point P (vehicles); the platform triangle is drawn between the first three wheel centres.
    events : ndarray, shape (E, 8), or None
        Contact transfers: time, wheel index, old ground point, new one.
    color : ndarray, shape (N, W), or None
        The signal the contact paths are coloured by (one column a wheel).
    color_label : str
        Its name and unit, for the colour bar and the hover (``"tilt (rad)"``).
    color_range : tuple of float, optional
        The colour bar's range; default the signal's.
    message : str
        ``"completed"`` or why the run stopped (shown in the figure's notes).
    """

    t: np.ndarray
    r1: np.ndarray
    r2: np.ndarray
    wheel_R: np.ndarray
    wheel_center: np.ndarray
    contact_point: np.ndarray
    platform_p: Optional[np.ndarray] = None
    events: Optional[np.ndarray] = None
    color: Optional[np.ndarray] = None
    color_label: str = ""
    color_range: Optional[tuple] = None
    message: str = "completed"

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        N = len(self.t)
        W = np.shape(self.wheel_center)[1] if np.ndim(self.wheel_center) == 3 else 0
        if N < 1 or np.shape(self.wheel_center) != (N, W, 3) or np.shape(self.contact_point) != (N, W, 3) \
                or np.shape(self.wheel_R) != (N, W, 3, 3):
            raise InputError(f"a run layer needs t (N,), wheel_center and contact_point (N, W, 3) and wheel_R "
                             f"(N, W, 3, 3), got {np.shape(self.t)}, {np.shape(self.wheel_center)}, "
                             f"{np.shape(self.contact_point)}, {np.shape(self.wheel_R)}")
        self.r1 = np.broadcast_to(np.asarray(self.r1, float), (W,)).copy()
        self.r2 = np.broadcast_to(np.asarray(self.r2, float), (W,)).copy()
        if self.color is not None and np.shape(self.color) != (N, W):
            raise InputError(f"the path colours must have shape (N, W) = ({N}, {W}), got {np.shape(self.color)}")

    @property
    def n_wheels(self) -> int:
        return self.wheel_center.shape[1]


def _check_exaggeration(value) -> float:
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"`exaggeration` must be a number, got {describe(value)}")
    return positive_number(value, "exaggeration")


def _box(ground: Optional[Ground], run: Optional[RunLayer], extra: Sequence[np.ndarray]):
    """The scene's box: the ground, the wheels (with their radius) and the extra points (K, 3)."""
    pts = [np.asarray(p, float).reshape(-1, 3) for p in extra if p is not None and np.size(p)]
    if run is not None:
        rho = float(np.max(run.r1 + run.r2))
        c = run.wheel_center.reshape(-1, 3)
        pts += [c - rho, c + rho, run.contact_point.reshape(-1, 3)]
    if ground is not None:
        pts.append(np.array([[ground.x[0], ground.y[0], ground.z.min()], [ground.x[-1], ground.y[-1], ground.z.max()]]))
    if not pts:
        return np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    return allp.min(0), allp.max(0)


def scene_dict(ground: Optional[Ground] = None, run: Optional[RunLayer] = None, *, origin=(0.0, 0.0),
                 crs: Optional[str] = None, title: str = "", exaggeration: float = 1.0,
                 frames: Optional[int] = None, time: Optional[float] = None, nodes: Optional[np.ndarray] = None,
                 goal: Optional[tuple] = None, obstacles: Sequence = (), notes: Sequence[str] = (),
                 mesh: tuple = (8, 20), height: int = 650) -> dict:
    """The interactive 3-D scene of a terrain, a run and a plan, as plotly's figure dict (numpy arrays in it).

    :func:`scene_figure` makes the Figure of it; :func:`figure_json` the JSON a notebook draws, without
    plotly's validation of every array (most of a small scene's time).

    Parameters
    ----------
    ground : Ground, optional
        The terrain heights to draw (hillshade colours; hover: x, y, z).
    run : RunLayer, optional
        The run: contact paths (coloured by ``run.color`` if given), wheel-centre paths, P, transfers,
        and the wheels and platform at one time, moved by the slider and play/pause.
    origin : array_like, shape (2,)
        Where the local (0, 0) is in the terrain file's coordinates (m): ticks and hovers show
        ``local + origin``.
    crs : str, optional
        The file's CRS, named on the axes.
    title : str
    exaggeration : float
        Heights drawn this many times their scale (ground and wheels alike); 1: equal scales.
    frames : int, optional
        Animation frames, at evenly spaced times (each at its nearest sample); default
        ``min(N, FRAMES)``; 0 or 1: no slider, the vehicle at ``time`` only.
    time : float, optional
        The time (s) at which the vehicle is first drawn (the nearest frame); default the start.
    nodes : ndarray, shape (M, 3), optional
        A plan's nodes (planned P), drawn as markers.
    goal : tuple of float, optional
        ``(x, y, tolerance)`` (local, m): a cross and the tolerance circle on the ground.
    obstacles : sequence
        Discs (``center``, ``radius``) and convex polygons (``vertices``) in local coordinates, keep-outs
        with a ``reason``: their outlines on the ground and low walls.
    notes : sequence of str
        Lines written in the figure's lower left corner (the ground's note comes first).
    mesh : tuple of int
        ``(n_tube, n_around)`` mesh lines of each torus.
    height : int
        The figure's height (px).

    Returns
    -------
    dict
        ``data``, ``layout``, ``frames``; ``layout["meta"]`` holds ``origin``, ``crs``, ``exaggeration``,
        ``lift`` (m: the contact paths, obstacles and goal are drawn that much above the ground, which would
        hide them), ``frames`` (the sample index of
        each frame; frame names are these indices) and ``ground`` (its shape, the source grid's
        shape and the strides).

    Raises
    ------
    InputError
        For a bad ``exaggeration``, ``frames`` or ``time``.
    """
    ex = _check_exaggeration(exaggeration)
    origin = np.asarray(origin, float).reshape(2)
    data, layout_frames, meta_frames = [], [], []
    lift = 0.0
    if ground is not None:
        lift = 0.002 * max(float(np.ptp(ground.z)), 1e-3) + 1e-3
        data.append(terrain_trace(ground, origin))
    wall = 0.3 if run is None else float(np.max(run.r1 + run.r2))
    data += obstacle_traces(obstacles, ground, wall, lift)
    if goal is not None:
        data += goal_traces(goal, ground, lift, origin)
    if nodes is not None and len(nodes):
        nodes = np.asarray(nodes, float)
        data.append(nodes_trace(nodes, origin))
    slider = None
    if run is not None:
        data += run_traces(run, origin, lift if ground is not None else 0.0)
        N = len(run.t)
        if frames is not None and (not isinstance(frames, (int, np.integer)) or isinstance(frames, bool)):
            raise InputTypeError(f"`frames` must be an integer, got {describe(frames)}")
        if frames is not None and frames < 0:
            raise InputError(f"`frames` must be 0 (no animation) or more, got {frames}")
        n_frames = min(N, FRAMES) if frames is None else min(int(frames), N)
        if time is not None and (not isinstance(time, (int, float, np.integer, np.floating))
                                 or isinstance(time, bool) or not math.isfinite(time)):
            raise InputError(f"`time` must be a number (s), got {describe(time)}")
        # without frames the one drawn is the sample nearest `time`
        idx = frame_indices(run.t, n_frames) if n_frames >= 2 else np.arange(N)
        start = 0 if time is None else int(np.argmin(np.abs(run.t[idx] - float(time))))
        if n_frames < 2:
            idx = idx[start:start + 1]
            start = 0
        first = len(data)
        moving = vehicle_traces(run, int(idx[start]), mesh)
        data += moving
        traces = list(range(first, first + len(moving)))
        if len(idx) >= 2:
            for k in idx:
                layout_frames.append({"name": str(int(k)), "traces": traces,
                                      "data": vehicle_traces(run, int(k), mesh, full=False)})
            meta_frames = [int(k) for k in idx]
            slider = time_controls(run.t, idx, start)
    lo, hi = _box(ground, run, [nodes] if nodes is not None else [])
    span = np.maximum(hi - lo, 1e-6)
    pad = 0.02 * span
    lo, hi = lo - pad, hi + pad
    span = hi - lo
    scale = max(span[0], span[1])
    unit = f"m, {crs}" if crs else "m"
    axes = {}
    for n, (name, off) in enumerate((("x", origin[0]), ("y", origin[1]), ("z", 0.0))):
        axes[f"{name}axis"] = {"title": {"text": f"{name} ({unit if n < 2 else 'm'})"},
                               "range": [float(lo[n]), float(hi[n])], **axis_ticks(float(lo[n]), float(hi[n]), off)}
    aspect = {"x": span[0] / scale, "y": span[1] / scale, "z": max(span[2] * ex / scale, 1e-3)}
    all_notes = ([ground.note()] if ground is not None else []) + list(notes)
    if ex != 1.0:
        all_notes.append(f"heights drawn {ex:g} times their scale")
    layout = {"title": {"text": title}, "height": height, "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
              "scene": {**axes, "aspectmode": "manual", "aspectratio": aspect,
                        "camera": {"eye": {"x": -0.9, "y": -1.25, "z": 0.8}}},
              "legend": {"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.6)"}, "uirevision": "scene",
              "meta": {"origin": [float(origin[0]), float(origin[1])], "crs": crs, "exaggeration": ex, "lift": lift,
                       "frames": meta_frames,
                       "ground": None if ground is None else
                       {"shape": list(ground.z.shape), "full_shape": list(ground.full_shape or ground.z.shape),
                        "strides": list(ground.strides), "source": ground.source}}}
    if all_notes:
        layout["annotations"] = [{"text": "<br>".join(all_notes), "xref": "paper", "yref": "paper", "x": 0.0,
                                  "y": 0.0, "xanchor": "left", "yanchor": "bottom", "showarrow": False,
                                  "align": "left", "font": {"size": 11, "color": "#555"}}]
    if slider is not None:
        layout.update(slider)
    return {"data": data, "layout": layout, "frames": layout_frames}


def scene_figure(ground: Optional[Ground] = None, run: Optional[RunLayer] = None, **options):
    """The interactive 3-D scene as a plotly Figure: :func:`scene_dict` (its parameters and meta).

    Returns
    -------
    plotly.graph_objects.Figure

    Raises
    ------
    InputError
        Without plotly (naming the extra to install), or for a bad option.
    """
    go = plotly_objects("an interactive scene")
    return go.Figure(scene_dict(ground, run, **options))


def figure_json(figure: dict) -> dict:
    """A figure dict as JSON values, each numpy array as plotly.js's typed-array spec (``dtype``, base64
    ``bdata``, ``shape``): what a notebook's plotly renderer draws.

    Parameters
    ----------
    figure : dict
        A plotly figure dict (:func:`scene_dict`), numpy arrays anywhere in it.

    Returns
    -------
    dict
    """
    import base64

    def enc(v):
        if isinstance(v, np.ndarray):
            if v.dtype.kind in "fiub" and v.size:
                a = np.ascontiguousarray(v, dtype=np.float64 if v.dtype.kind == "f" else np.int32)
                spec = {"dtype": "f8" if a.dtype.kind == "f" else "i4", "bdata": base64.b64encode(a).decode()}
                if a.ndim > 1:
                    spec["shape"] = ", ".join(map(str, a.shape))
                return spec
            return [enc(x) for x in v.tolist()]
        if isinstance(v, dict):
            return {k: enc(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [enc(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return enc(figure)


def write_html(fig, path: str | Path, title: str = "wmr scene") -> Path:
    """Write ``fig`` as one self-contained HTML page: plotly.js inside, nothing loaded from elsewhere.

    Parameters
    ----------
    fig : plotly.graph_objects.Figure
    path : str or Path
        The page (its folder must exist).
    title : str
        The page's title.

    Returns
    -------
    Path
    """
    import html
    path = Path(path)
    text = fig.to_html(include_plotlyjs=True, full_html=True, config=CONFIG, auto_play=False,
                       include_mathjax=False, default_width="100%", default_height=f"{fig.layout.height or 650}px")
    text = text.replace("<head>", f"<head><title>{html.escape(title)}</title>", 1)
    path.write_text(text, encoding="utf-8")
    return path
