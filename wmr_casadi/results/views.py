"""What the interactive scene of a run or a plan shows (:meth:`Trajectory.show`, :meth:`Plan.show`, ``wmr
view``): its ground, cut from the terrain around the motion, and the signal its paths are coloured by.

The scene itself is drawn by :mod:`wmr_casadi.viz.scene` from the numpy arrays made here.  The ground is
the DEM's own nodes where the run has a DEM (thinned for display only when there are too many), the
terrain's heights sampled finely enough to show stones under a wheel where it is analytic, and the
coarse heights a ``trajectory.npz`` stores where there is nothing else.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..errors import InputError, InputTypeError, describe
from ..viz.scene import MAX_POINTS, Ground, RunLayer, scene_dict, scene_figure

__all__ = ["COLOR_SIGNALS", "path_colours", "ground_box", "run_ground", "run_layer", "trajectory_figure", "plan_figure"]

#: The signals the paths can be coloured by (besides any name of :meth:`Trajectory.signal`), with their labels.
COLOR_SIGNALS = {"tilt": "largest |tilt| (rad)", "slip_speed": "slip speed (m/s)", "kmin": "kmin (1/m)",
                 "time": "t (s)"}


def path_colours(traj, color: Optional[str]) -> tuple:
    """The values the contact paths are coloured by, one column a wheel, and their label.

    Parameters
    ----------
    traj : Trajectory
    color : str or None
        ``"tilt"`` (the largest ``|delta_i|`` of the tilt joints at each sample; a single wheel's lean
        ``|u - pi/2|``), ``"slip_speed"`` (the model's, each wheel), ``"kmin"`` (each wheel), ``"time"``,
        or a name of :meth:`Trajectory.signal` (``"phi3"``, ``"z"``); None: no colouring.

    Returns
    -------
    values : ndarray, shape (N, W), or None
    label : str
    """
    if color is None:
        return None, ""
    if not isinstance(color, str):
        raise InputTypeError(f"`color` must be a signal name (str) or None, got {describe(color)}")
    N, W = len(traj.t), traj.n_wheels
    if color == "tilt":
        if traj.joints is None:
            values = np.abs(traj.contact_coords[:, :, 0] - math.pi / 2)
        else:
            tilt = np.abs(traj.joint_values("tilt"))
            values = np.broadcast_to(tilt.max(1, initial=0.0)[:, None], (N, W))
    elif color == "slip_speed":
        if traj.slip_speed is None:
            raise InputError("`color` 'slip_speed': this run has no model slip speed (a single-wheel run, or a "
                             "file without `slip_speed`); its audit measures slip: traj.audit()")
        values = traj.slip_speed
    elif color == "kmin":
        values = traj.kmin
    elif color == "time":
        values = np.broadcast_to(traj.t[:, None], (N, W))
    else:
        try:
            values = np.broadcast_to(np.asarray(traj.signal(color), float)[:, None], (N, W))
        except KeyError:
            raise InputError(f"`color` must be one of {', '.join(COLOR_SIGNALS)} or a signal of the run "
                             f"({', '.join(traj.signal_names())}), got {color!r}") from None
    label = COLOR_SIGNALS.get(color, color)
    if color == "tilt" and traj.joints is None:
        label = "lean |u - pi/2| (rad)"
    return np.array(values, dtype=float), label


def _around(points_xy: np.ndarray, pad: float) -> tuple:
    lo, hi = points_xy.min(0) - pad, points_xy.max(0) + pad
    return lo, hi


def _crop(x: np.ndarray, y: np.ndarray, z: np.ndarray, lo, hi):
    """The nodes of a grid inside the box ``lo``, ``hi`` (2,), and one more on each side."""
    i0, i1 = max(np.searchsorted(x, lo[0]) - 1, 0), min(np.searchsorted(x, hi[0], "right") + 1, len(x))
    j0, j1 = max(np.searchsorted(y, lo[1]) - 1, 0), min(np.searchsorted(y, hi[1], "right") + 1, len(y))
    if i1 - i0 < 2 or j1 - j0 < 2:
        return None
    return x[i0:i1], y[j0:j1], z[i0:i1, j0:j1]


def ground_box(traj, extra_xy: Optional[np.ndarray] = None) -> Optional[tuple]:
    """The rectangle the ground of a scene covers: the motion (and ``extra_xy`` (K, 2)) plus twice the wheel's
    outer radius or a tenth of the extent, whichever is more; local coordinates.

    Returns
    -------
    tuple of ndarray, shape (2,), or None
        ``(lo, hi)``; None with neither a run nor points.
    """
    pts = [] if traj is None else [traj.wheel_center.reshape(-1, 3)[:, :2], traj.contact_point.reshape(-1, 3)[:, :2]]
    if extra_xy is not None and len(extra_xy):
        pts.append(np.asarray(extra_xy, float).reshape(-1, 2))
    if not pts:
        return None
    xy = np.vstack(pts)
    rho = 0.3 if traj is None else float(np.max(np.asarray(traj.r1) + np.asarray(traj.r2)))
    pad = max(2 * rho, 0.1 * float(np.max(np.ptp(xy, axis=0))))
    return _around(xy, pad)


def run_ground(traj, max_points: int = MAX_POINTS, grid: Optional[tuple] = None,
               extra_xy: Optional[np.ndarray] = None) -> Optional[Ground]:
    """The ground under a run: the motion's extent plus a margin, in the run's local coordinates.

    Parameters
    ----------
    traj : Trajectory or None
    max_points : int
        Largest number of nodes drawn (more are thinned for display).
    grid : tuple of ndarray, optional
        ``(x (nx,), y (ny,), z (nx, ny))`` in the terrain file's coordinates (a DEM read by
        :func:`~wmr_casadi.grids.files.read_dem`): its nodes around the motion, instead of the run's terrain.
    extra_xy : ndarray, shape (K, 2), optional
        More points (local) the ground must cover: a plan's nodes, its goal, obstacles.

    Returns
    -------
    Ground or None
        None where there are no heights: no terrain, none stored, no ``grid``.
    """
    box = ground_box(traj, extra_xy)
    if box is None:
        return None
    lo, hi = box
    rho = 0.3 if traj is None else float(np.max(np.asarray(traj.r1) + np.asarray(traj.r2)))
    origin = np.zeros(2) if traj is None else np.asarray(traj.origin, float)
    terrain = None if traj is None else traj.terrain
    if grid is not None:
        gx, gy, gz = (np.asarray(a, float) for a in grid)
        cut = _crop(gx - origin[0], gy - origin[1], gz, lo, hi)
        if cut is None:
            raise InputError(f"the terrain grid (x in [{gx[0]:.10g}, {gx[-1]:.10g}], y in [{gy[0]:.10g}, "
                             f"{gy[-1]:.10g}]) does not cover the run (the file's coordinates)")
        return Ground.from_grid(*cut, max_points=max_points, source="the DEM file's nodes")
    if terrain is not None and getattr(terrain, "kind", None) == "dem" and hasattr(terrain, "z"):
        cut = _crop(terrain.x, terrain.y, terrain.z, lo, hi)
        if cut is not None:
            return Ground.from_grid(*cut, max_points=max_points, source="the DEM's nodes")
    if terrain is not None:
        (x0, x1), (y0, y1) = terrain.plot_extent(np.array([[*lo, 0.0], [*hi, 0.0]]), pad=0.0)
        # a quarter of the wheel's outer radius resolves a stone under it; the point budget caps it
        step = max(rho / 4, math.sqrt((x1 - x0) * (y1 - y0) / max_points))
        nx, ny = (max(2, int(math.ceil(span / step)) + 1) for span in (x1 - x0, y1 - y0))
        x, y = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
        X, Y = np.meshgrid(x, y, indexing="ij")
        return Ground.from_grid(x, y, terrain.height(X, Y), max_points=max_points,
                                source=f"the terrain's heights every {step:.3g} m")
    if traj is not None and traj.terrain_z is not None:
        return Ground.from_grid(traj.terrain_x, traj.terrain_y, traj.terrain_z, max_points=max_points,
                                source="the coarse heights stored with the run")
    return None


def run_layer(traj, color: Optional[str] = None, color_range: Optional[tuple] = None) -> RunLayer:
    """The arrays of a run as the scene draws them (local coordinates), its paths coloured by ``color``."""
    values, label = path_colours(traj, color)
    return RunLayer(t=traj.t, r1=traj.r1, r2=traj.r2, wheel_R=traj.wheel_R, wheel_center=traj.wheel_center,
                    contact_point=traj.contact_point, platform_p=traj.platform_p, events=traj.contact_events,
                    color=values, color_label=label, color_range=color_range, message=traj.message)


def _title(traj) -> str:
    if traj is None:
        return ""
    what = "wheel" if traj.n_wheels == 1 else "vehicle"
    span = f"t = {traj.t[0]:g} .. {traj.t[-1]:.4g} s, {len(traj.t)} samples"
    return f"{what} run, {span}" if traj.success else f"{what} run, stopped: {span}"


def trajectory_figure(traj, *, color: Optional[str] = None, exaggeration: float = 1.0,
                      frames: Optional[int] = None, time: Optional[float] = None, max_points: int = MAX_POINTS,
                      grid: Optional[tuple] = None, nodes: Optional[np.ndarray] = None, goal: Optional[tuple] = None,
                      obstacles: Sequence = (), color_range: Optional[tuple] = None, title: Optional[str] = None,
                      notes: Sequence[str] = (), origin=None, crs: Optional[str] = None, as_dict: bool = False):
    """The scene of a run (see :meth:`Trajectory.show` for the parameters); ``traj`` may be None for a plan
    without a re-simulation.  ``nodes`` (M, 3), ``goal`` ``(x, y, tolerance)`` and ``obstacles`` are in the
    run's local coordinates; ``origin`` and ``crs`` are the run's unless given.  ``as_dict``: plotly's figure
    dict (:func:`~wmr_casadi.viz.scene.scene_dict`) instead of the Figure."""
    extra = []
    if nodes is not None and len(nodes):
        extra.append(np.asarray(nodes, float)[:, :2])
    if goal is not None:
        extra.append(np.array([[goal[0] - goal[2], goal[1] - goal[2]], [goal[0] + goal[2], goal[1] + goal[2]]]))
    for ob in obstacles:
        if getattr(ob, "vertices", None) is not None:
            extra.append(np.asarray(ob.vertices, float))
        else:
            extra.append(np.asarray(ob.center, float) + ob.radius * np.array([[-1, -1], [1, 1]]))
    ground = run_ground(traj, max_points, grid, np.vstack(extra) if extra else None)
    layer = None if traj is None else run_layer(traj, color, color_range)
    notes = list(notes)
    if traj is not None and not traj.success:
        notes.append(f"{traj.message} [{traj.status}]")
    if ground is None and traj is not None:
        notes.append("no ground: the run has no terrain and its file stores no heights")
    if origin is None:
        origin = np.zeros(2) if traj is None else traj.origin
    if crs is None and traj is not None:
        crs = traj.crs
    make = scene_dict if as_dict else scene_figure
    return make(ground, layer, origin=origin, crs=crs, title=_title(traj) if title is None else title,
                exaggeration=exaggeration, frames=frames, time=time, nodes=nodes, goal=goal, obstacles=obstacles,
                notes=notes)


def plan_figure(plan, *, color: Optional[str] = "tilt", exaggeration: float = 1.0, frames: Optional[int] = None,
                time: Optional[float] = None, max_points: int = MAX_POINTS):
    """The scene of a plan (see :meth:`Plan.show`): its re-simulation, nodes, goal and obstacles."""
    sim = plan.simulation
    crange = None
    if color == "tilt" and sim is not None and plan.limits.tilt is not None:
        crange = (0.0, float(plan.limits.tilt))   # the colour bar ends at the limit
    title = f"plan: {plan.message}"
    notes = [] if sim is not None else ["no re-simulation: the plan's nodes only"]
    return trajectory_figure(sim, color=color if sim is not None else None, exaggeration=exaggeration,
                             frames=frames, time=time, max_points=max_points, nodes=plan.platform_p,
                             goal=(plan.goal.x, plan.goal.y, plan.goal.tolerance), obstacles=plan.obstacles,
                             color_range=crange, title=title, notes=notes, origin=plan.origin, crs=plan.crs)
