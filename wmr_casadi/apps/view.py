"""``wmr view FILE --out view.html``: a run (``trajectory.npz``) or a plan (``plan.npz``) as one
self-contained interactive page; and the ``view.html`` that ``wmr simulate`` and ``wmr plan`` write.

The page holds plotly.js and the figure of :mod:`wmr_casadi.viz.scene`: it opens offline and can be
mailed.  A ``trajectory.npz`` stores only coarse heights around the motion (60 x 60); ``--terrain
DEM`` draws the DEM file's own nodes instead (read, not fitted), as the live run's page does.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError, not_a_file
from ..grids.files import read_dem
from ..results.trajectory import REQUIRED_NPZ_KEYS, Trajectory
from ..results.views import ground_box, plan_figure, trajectory_figure
from ..viz.scene import PLOTLY_HINT, plotly_objects, write_html
from .outputs import replace_file

__all__ = ["PLAN_KEYS", "read_view_source", "view_figure", "write_view", "write_run_view", "write_plan_view",
           "run_view"]

#: The arrays of a ``plan.npz`` that its page draws.
PLAN_KEYS = ("t", "inputs", "states", "platform_p")


def _arrays(path: Path) -> dict:
    """The arrays of an ``.npz`` file, or an error naming the file and what it is instead."""
    if not path.is_file():
        raise not_a_file(path, f"`wmr view` file {str(path)!r}")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if magic != b"PK\x03\x04":
        raise InputError(f"{path}: not a run or a plan: it is not a NumPy .npz archive; `wmr view` draws a "
                         f"trajectory.npz (from `wmr simulate` or `wmr plan`) or a plan.npz (from `wmr plan`)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except Exception as exc:  # noqa: BLE001 - zip, pickle and format errors all mean "not a run"
        raise InputError(f"{path}: not a readable NumPy .npz archive ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]})") from None


def read_view_source(path: str | Path) -> dict:
    """What ``wmr view`` draws from ``path``: a run, or a plan's nodes with the run beside it.

    Returns
    -------
    dict
        ``kind`` (``"run"`` or ``"plan"``), ``traj`` (Trajectory or None), ``nodes`` (M, 3) local or None,
        ``origin`` (2,), ``crs``, ``notes`` (lines for the figure).

    Raises
    ------
    InputError
        For a file that is neither, naming the file and the arrays it lacks.
    """
    path = Path(path)
    data = _arrays(path)
    if all(k in data for k in PLAN_KEYS) and "wheel_R" not in data:
        origin = np.asarray(data.get("origin", np.zeros(2)), float).reshape(2)
        crs = str(data["crs"]) if "crs" in data and str(data["crs"]) else None
        nodes = np.array(data["platform_p"], float)
        if nodes.ndim != 2 or nodes.shape[1] != 3:
            raise InputError(f"{path}: `platform_p` must have shape (M, 3), got {nodes.shape}")
        nodes[:, :2] -= origin
        beside = path.with_name("trajectory.npz")
        traj = Trajectory.from_npz(beside) if beside.is_file() else None
        notes = ["plan.npz holds neither the goal nor the obstacles: the page `wmr plan` writes draws them"]
        if traj is None:
            notes.append(f"no re-simulation: {beside.name} is not beside {path.name}")
        return {"kind": "plan", "traj": traj, "nodes": nodes, "origin": origin, "crs": crs, "notes": notes}
    missing = [k for k in REQUIRED_NPZ_KEYS if k not in data]
    if missing:
        lacks_plan = [k for k in PLAN_KEYS if k not in data]
        raise InputError(f"{path}: not a run or a plan: it lacks the arrays {', '.join(missing)} of a run "
                         f"(trajectory.npz, from `wmr simulate` or `wmr plan`) and {', '.join(lacks_plan) or 'none'}"
                         f" of a plan (plan.npz, from `wmr plan`); it holds {', '.join(sorted(data)) or 'none'}")
    traj = Trajectory.from_npz(path)
    return {"kind": "run", "traj": traj, "nodes": None, "origin": traj.origin, "crs": traj.crs, "notes": []}


def view_figure(path: str | Path, terrain: Optional[str | Path] = None, color: Optional[str] = None,
                exaggeration: float = 1.0, frames: Optional[int] = None):
    """The scene of a ``trajectory.npz`` or ``plan.npz`` (see :func:`read_view_source`).

    Parameters
    ----------
    path : str or Path
    terrain : str or Path, optional
        A DEM file (any format of :func:`~wmr_casadi.grids.files.read_dem`) whose nodes around the motion
        are the ground, in place of the coarse heights the run stores.
    color, exaggeration, frames
        As :meth:`Trajectory.show`.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    plotly_objects("`wmr view`")
    src = read_view_source(path)
    grid = None
    notes = list(src["notes"])
    if terrain is not None:
        crop = None
        box = ground_box(src["traj"], src["nodes"][:, :2] if src["nodes"] is not None else None)
        if box is not None:   # read only the part of the DEM the page draws (a window of a large raster)
            (lo, hi), o = box, src["origin"]
            m = 0.05 * (hi - lo)
            crop = ((lo[0] - m[0] + o[0], hi[0] + m[0] + o[0]), (lo[1] - m[1] + o[1], hi[1] + m[1] + o[1]))
        g = read_dem(terrain, crop=crop)
        grid = (g.x, g.y, g.z)
        notes.append(f"ground from {Path(terrain).name}")
    traj = src["traj"]
    title = f"{Path(path).name}" + ("" if traj is None else f": {len(traj.t)} samples, t = {traj.t[0]:g} .. "
                                    f"{traj.t[-1]:.4g} s" + ("" if traj.success else ", stopped"))
    return trajectory_figure(traj, color=color if traj is not None else None, exaggeration=exaggeration,
                             frames=frames, grid=grid, nodes=src["nodes"], title=title, notes=notes,
                             origin=src["origin"], crs=src["crs"])


def write_view(fig, out: str | Path, title: str) -> Path:
    """Write the page of ``fig`` to ``out`` atomically (a temporary sibling, then renamed)."""
    return replace_file(out, lambda tmp: write_html(fig, tmp, title))


def _page(make_figure, path: Path, title: str) -> Optional[Path]:
    try:
        plotly_objects()
    except InputError:
        warnings.warn(f"{path.name} not written: the interactive page needs plotly ({PLOTLY_HINT})", stacklevel=3)
        return None
    return write_html(make_figure(), path, title)


def write_run_view(traj, path: Path, title: str) -> Optional[Path]:
    """``view.html`` of a run (its contact paths coloured by tilt), beside the PNGs of ``wmr simulate``;
    without plotly a warning saying what to install, and no page."""
    return _page(lambda: trajectory_figure(traj, color="tilt"), path, title)


def write_plan_view(plan, path: Path, title: str) -> Optional[Path]:
    """``view.html`` of a plan (see :meth:`Plan.show`), beside the PNGs of ``wmr plan``; without plotly a
    warning, and no page."""
    return _page(lambda: plan_figure(plan), path, title)


def run_view(file: str | Path, out: Optional[str | Path] = None, terrain: Optional[str | Path] = None,
             color: Optional[str] = "tilt", exaggeration: float = 1.0, frames: Optional[int] = None) -> Path:
    """The work of ``wmr view``: the page of ``file`` written to ``out`` (default ``view.html`` beside it).

    Returns
    -------
    Path
        The page written.
    """
    fig = view_figure(file, terrain=terrain, color=color, exaggeration=exaggeration, frames=frames)
    out = Path(out) if out is not None else Path(file).with_name("view.html")
    return write_view(fig, out, f"wmr view: {Path(file).name}")
