"""Figures of the paper for single-wheel and vehicle runs (matplotlib, no screen needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

# matplotlib is imported by the first figure (see .canvas): a command that draws none never loads it,
# and one that only writes PNG files never loads pyplot
from .canvas import close_figure, legend, new_figure, new_subplots, save_png, title
from .maps import label_file_coordinates

__all__ = ["plot_wheel", "plot_vehicle", "plot_transfers", "plot_plan", "save_figures", "terrain_surface", "terrain_contours"]

WHEEL_COLOURS = ("tab:blue", "tab:orange", "tab:green")
#: Height of a 3-D figure's title over its axes (fraction of their height): above the legend and the
#: z tick labels, where matplotlib's search would put it, without the search (half of the 3-D draw)
TITLE_3D = 1.07
#: Fixed margins of the run figures, by shape (figure fractions, for their sizes and labels):
#: ``tight_layout`` or a constrained layout measures every tick label once more, which took more
#: than half of the time to write a run's figures
MARGINS = {"line": dict(left=0.15, right=0.97, bottom=0.14, top=0.91),        # 6 x 3.5 in, one axes
           "column": dict(left=0.13, right=0.97, bottom=0.08, top=0.95, hspace=0.15),  # 6 x 6, 3 x 1
           "plan": dict(left=0.13, right=0.9, bottom=0.09, top=0.94),         # 5.5 x 5.5, a colour bar
           "grid": dict(left=0.07, right=0.98, bottom=0.11, top=0.85, wspace=0.35, hspace=0.3)}  # 9 x 4.5, 2 x 3


def terrain_surface(ax, terrain, points=None, n: int = 60, pad: float = 0.5, alpha: float = 0.5):
    """Draw the terrain as a 3-D surface over the domain (or around ``points``)."""
    (x0, x1), (y0, y1) = terrain.plot_extent(points, pad)
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n), indexing="ij")
    Z = terrain.height(X, Y)
    ax.plot_surface(X, Y, Z, cmap="terrain", alpha=alpha, linewidth=0, antialiased=True)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    from matplotlib.ticker import MaxNLocator
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        # at most 6 round ticks an axis (up to 9 by default): the ticks and their labels are most of a 3-D draw
        axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    return ax


def terrain_contours(fig, ax, terrain, points, pad: float):
    """Height contours of the terrain around ``points`` (..., 3), with a colour bar: a plan view's background."""
    (x0, x1), (y0, y1) = terrain.plot_extent(points, pad)
    X, Y = np.meshgrid(np.linspace(x0, x1, 80), np.linspace(y0, y1, 80), indexing="ij")
    cs = ax.contourf(X, Y, terrain.height(X, Y), levels=20, cmap="terrain", alpha=0.6)
    fig.colorbar(cs, ax=ax, label="z (m)")


def _finish_plan_view(fig, ax, heading: str, tight: bool = True) -> None:
    """Equal axes, labels, legend and title of a plan view (x, y in metres); ``tight``: a tight layout."""
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    legend(ax, fontsize=7)
    title(ax, heading)
    if tight:
        fig.tight_layout()


def plot_wheel(traj) -> dict:
    """Single-wheel figures: terrain (paper fig. 5), u, v, psi over time (fig. 6), traces (fig. 7)."""
    figs = {}
    pts = np.concatenate([traj.contact_point.reshape(-1, 3), traj.wheel_center.reshape(-1, 3)])
    fig = new_figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    terrain_surface(ax, traj.terrain, pts if not traj.terrain.bounded() else None)
    title(ax, "Terrain", y=TITLE_3D)
    figs["terrain"] = fig

    fig, axes = new_subplots(3, 1, figsize=(6, 6), sharex=True, gridspec_kw=MARGINS["column"])
    for ax, k, label in zip(axes, (0, 1, 4), ("u (rad)", "v (rad)", "psi (rad)")):
        ax.plot(traj.t, traj.contact_coords[:, 0, k])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    title(axes[0], "Wheel contact coordinates")
    figs["coordinates"] = fig

    fig = new_figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    terrain_surface(ax, traj.terrain, pts, alpha=0.3)
    c, p = traj.wheel_center[:, 0], traj.contact_point[:, 0]
    ax.plot(c[:, 0], c[:, 1], c[:, 2], color="tab:red", label="wheel centre")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", label="contact point")
    ax.legend(loc="upper left")  # a 3-D view: its projected lines are not known before the draw
    title(ax, "Traces of wheel centre and contact point", y=TITLE_3D)
    figs["traces"] = fig
    figs.update(plot_transfers(traj))
    return figs


def plot_vehicle(traj) -> dict:
    """Vehicle figures: tilts (paper figs. 8, 12, 15), constraints (9, 13, 16), loci (10, 14, 17), the
    plan view, the platform's coordinates and, with contact transfers, :func:`plot_transfers`'s."""
    figs = {name: draw(traj) for name, draw in VEHICLE_FIGURES.items()}
    figs.update(plot_transfers(traj))
    return figs


def _tilts_figure(traj):
    """The lateral tilt of each tilt joint over time."""
    fig, ax = new_subplots(figsize=(6, 3.5), gridspec_kw=MARGINS["line"])
    for k in traj.layout.joint_columns("tilt"):
        ax.plot(traj.t, traj.joints[:, k], label=traj.joint_names[k])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("lateral tilt (rad)")
    if traj.layout.joint_columns("tilt"):
        legend(ax)
    ax.grid(True, alpha=0.3)
    title(ax, "Lateral tilts of the wheels")
    return fig


def _constraints_figure(traj):
    """The absolute residual of each closure equation over time (log scale)."""
    fig, ax = new_subplots(figsize=(6, 3.5), gridspec_kw=MARGINS["line"])
    floor = 1e-17
    for k, name in enumerate(traj.closure_names):
        ax.semilogy(traj.t, np.maximum(np.abs(traj.closure[:, k]), floor), label=name, lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|residual| (m or rad)")
    # a decade per major tick is enough to read residuals; the minor ticks of a dozen decades
    # took a third of the time to draw the figure
    from matplotlib.ticker import LogFormatter, NullLocator
    ax.yaxis.set_minor_locator(NullLocator())
    # labels 1e-10 rather than typeset powers: mathtext's parser costs a fifth of a second to build
    ax.yaxis.set_major_formatter(LogFormatter(labelOnlyBase=True))
    title(ax, "Constraint satisfaction")
    ax.legend(fontsize=6, ncol=2, loc="lower right")  # "best" searches all 15 x N points
    ax.grid(True, alpha=0.3)
    return fig


def _run_points(traj) -> np.ndarray:
    return np.concatenate([traj.contact_point.reshape(-1, 3), traj.wheel_center.reshape(-1, 3)])


def _loci_figure(traj):
    """The 3-D loci of the wheel centres, the contact points and P over the terrain."""
    fig = new_figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    terrain_surface(ax, traj.terrain, _run_points(traj), n=36, alpha=0.25)  # 36 x 36 quads: a third of the 3-D draw
    for i in range(traj.n_wheels):
        c, p = traj.wheel_center[:, i], traj.contact_point[:, i]
        ax.plot(c[:, 0], c[:, 1], c[:, 2], color=WHEEL_COLOURS[i], label=f"centre {i + 1}")
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=WHEEL_COLOURS[i], ls=":", label=f"contact {i + 1}")
    P = traj.platform_p
    ax.plot(P[:, 0], P[:, 1], P[:, 2], color="k", label="P")
    ax.legend(fontsize=7, loc="upper left")  # a 3-D view: its projected lines are not known before the draw
    title(ax, "Loci of wheel centres, contact points and P", y=TITLE_3D)
    return fig


def _plan_view_figure(traj):
    """The wheel centres, contact points and P seen from above, over the terrain's height contours."""
    fig, ax = new_subplots(figsize=(5.5, 5.5), gridspec_kw=MARGINS["plan"])
    terrain_contours(fig, ax, traj.terrain, _run_points(traj), 0.5)
    for i in range(traj.n_wheels):
        c, p = traj.wheel_center[:, i], traj.contact_point[:, i]
        ax.plot(c[:, 0], c[:, 1], color=WHEEL_COLOURS[i], label=f"centre {i + 1}")
        ax.plot(p[:, 0], p[:, 1], color=WHEEL_COLOURS[i], ls=":")
    P = traj.platform_p
    ax.plot(P[:, 0], P[:, 1], color="k", label="P")
    ax.plot(P[0, 0], P[0, 1], "ko", ms=4)
    _finish_plan_view(fig, ax, "Plan view", tight=False)
    return fig


def _platform_figure(traj):
    """The platform's six coordinates over time (:func:`platform_coordinates`)."""
    fig, axes = new_subplots(2, 3, figsize=(9, 4.5), sharex=True, gridspec_kw=MARGINS["grid"])
    coords = platform_coordinates(traj.platform_R, traj.platform_p)
    for ax, (name, unit) in zip(axes.ravel(), PLATFORM_COORDINATES):
        ax.plot(traj.t, coords[name])
        title(ax, f"{name} ({unit})", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Platform coordinates (P and R_p = Rz(heading - pi/2) Rx(pitch) Ry(roll))", fontsize=10)
    return fig


#: The figures of a vehicle run, by file name (without ``.png``), each drawn by its function of the
#: trajectory (returning a matplotlib Figure).
VEHICLE_FIGURES = {"tilts": _tilts_figure, "constraints": _constraints_figure, "loci_3d": _loci_figure,
                   "plan_view": _plan_view_figure, "platform": _platform_figure}


def plot_transfers(traj) -> dict:
    """Where and when contacts moved to another point of the ground (empty without transfers).

    ``centre_heights``: each wheel centre's height over time, a vertical line at each transfer of
    that wheel; ``transfer_points``: the plan view of the contact paths with each transfer's old
    point (open circle) joined to its new one (dot).
    """
    ev = traj.contact_events
    if ev is None or not len(ev):
        return {}
    figs = {}
    fig, ax = new_subplots(figsize=(6, 3.5), gridspec_kw=MARGINS["line"])
    for i in range(traj.n_wheels):
        col = WHEEL_COLOURS[i % len(WHEEL_COLOURS)]
        ax.plot(traj.t, traj.wheel_center[:, i, 2], color=col, label=f"centre {i + 1}")
        for te in ev[ev[:, 1] == i, 0]:
            ax.axvline(te, color=col, ls=":", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("z (m)")
    title(ax, f"Wheel centre heights ({len(ev)} contact transfers, dotted)")
    legend(ax, fontsize=7)
    ax.grid(True, alpha=0.3)
    figs["centre_heights"] = fig

    fig, ax = new_subplots(figsize=(5.5, 5.5), gridspec_kw=MARGINS["plan"])
    pts = np.concatenate([traj.contact_point.reshape(-1, 3), traj.wheel_center.reshape(-1, 3)])
    if traj.terrain is not None:
        terrain_contours(fig, ax, traj.terrain, pts, 0.3)
    for i in range(traj.n_wheels):
        col = WHEEL_COLOURS[i % len(WHEEL_COLOURS)]
        p = traj.contact_point[:, i]
        ax.plot(p[:, 0], p[:, 1], color=col, lw=0.8, label=f"contact {i + 1}")
        e = ev[ev[:, 1] == i]
        for row in e:
            ax.plot([row[2], row[5]], [row[3], row[6]], color=col, lw=0.8)
        ax.plot(e[:, 2], e[:, 3], "o", mfc="none", color=col, ms=5)
        ax.plot(e[:, 5], e[:, 6], "o", color=col, ms=3)
    _finish_plan_view(fig, ax, "Contact transfers (open: old point, filled: new)", tight=False)
    figs["transfer_points"] = fig
    return figs


#: The platform's six coordinates plotted by :func:`plot_vehicle`, with units.
PLATFORM_COORDINATES = (("x", "m"), ("y", "m"), ("z", "m"), ("roll", "rad"), ("pitch", "rad"), ("heading", "rad"))


def platform_coordinates(R: np.ndarray, P: np.ndarray) -> dict:
    """P's position and the platform angles of ``R_p = Rz(heading - pi/2) Rx(pitch) Ry(roll)``.

    Parameters
    ----------
    R : ndarray, shape (N, 3, 3)
    P : ndarray, shape (N, 3)

    Returns
    -------
    dict of ndarray, shape (N,)
        ``x, y, z, roll, pitch, heading`` (heading unwrapped).
    """
    # row 3 of Rz Rx(pitch) Ry(roll) is (-cos(pitch) sin(roll), sin(pitch), cos(pitch) cos(roll))
    pitch = np.arcsin(np.clip(R[:, 2, 1], -1.0, 1.0))
    roll = np.arctan2(-R[:, 2, 0], R[:, 2, 2])
    heading = np.unwrap(np.arctan2(-R[:, 0, 1], R[:, 1, 1])) + np.pi / 2
    return {"x": P[:, 0], "y": P[:, 1], "z": P[:, 2], "roll": roll, "pitch": pitch, "heading": heading}


def plot_plan(plan, compare=None) -> dict:
    """Planner figures: inputs over time, tilts with the limit lines, the path over the terrain.

    ``compare`` is an optional trajectory (for example the straight drive) drawn beside the plan.
    """
    figs = {}
    names = plan.input_names
    fig, axes = new_subplots(len(names), 1, figsize=(6, 2 * len(names)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    lims = [plan.limits.wheel_rate if n.startswith("theta") else plan.limits.steering_rate for n in names]
    for k, ax in enumerate(axes):
        ax.plot(plan.t, plan.inputs[:, k], marker=".", ms=3)
        ax.axhline(lims[k], color="r", ls="--", lw=0.8)
        ax.axhline(-lims[k], color="r", ls="--", lw=0.8)
        ax.set_ylabel(names[k] + " (rad/s)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title("Planned inputs (piecewise linear)")
    fig.tight_layout()
    figs["plan_inputs"] = fig

    fig, ax = new_subplots(figsize=(6, 3.5))
    sim = plan.simulation
    tilts = [k for k, n in enumerate(plan.state_names) if n.startswith("delta")]
    if sim is not None:
        for k in sim.layout.joint_columns("tilt"):
            ax.plot(sim.t, sim.joints[:, k], label=f"{sim.joint_names[k]} (plan, re-simulated)")
    for j, k in enumerate(tilts):
        ax.plot(plan.t, plan.states[:, k], "k.", ms=3, label="plan nodes" if j == 0 else None)
    if compare is not None:
        for k in compare.layout.joint_columns("tilt"):
            ax.plot(compare.t, compare.joints[:, k], ls=":", label=f"{compare.joint_names[k]} (straight drive)")
    ax.axhline(plan.limits.tilt, color="r", ls="--", lw=0.8, label="tilt limit")
    ax.axhline(-plan.limits.tilt, color="r", ls="--", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tilt (rad)")
    legend(ax, fontsize=7)
    ax.grid(True, alpha=0.3)
    ax.set_title("Lateral tilts and their limits")
    fig.tight_layout()
    figs["plan_tilts"] = fig

    fig, ax = new_subplots(figsize=(5.5, 5.5))
    terr = sim.terrain if sim is not None else None
    pts = plan.platform_p
    if terr is not None:
        terrain_contours(fig, ax, terr, np.concatenate([sim.contact_point.reshape(-1, 3), pts]), 0.7)
        for i in range(sim.n_wheels):
            ax.plot(sim.contact_point[:, i, 0], sim.contact_point[:, i, 1],
                    color=WHEEL_COLOURS[i % len(WHEEL_COLOURS)], lw=0.8, label=f"contact {i + 1}")
        ax.plot(sim.platform_p[:, 0], sim.platform_p[:, 1], "k", label="P (re-simulated)")
    ax.plot(pts[:, 0], pts[:, 1], "k.", ms=3, label="P (plan nodes)")
    from matplotlib.patches import Circle, Polygon
    labelled = set()
    for ob in getattr(plan, "obstacles", ()):  # discs (center, radius), convex polygons, terrain keep-outs
        if getattr(ob, "vertices", None) is not None:
            shape = Polygon(np.asarray(ob.vertices, float), closed=True)
        else:
            shape = Circle(tuple(ob.center), ob.radius)
        reason = getattr(ob, "reason", None)   # a keep-out made from the terrain says why (planning.keepouts)
        label = "obstacles" if reason is None else f"keep-out ({reason})"
        shape.set(facecolor="0.5" if reason is None else "tab:orange", alpha=0.5, edgecolor="k",
                  label=None if label in labelled else label)
        labelled.add(label)
        ax.add_patch(shape)
    if compare is not None:
        ax.plot(compare.platform_p[:, 0], compare.platform_p[:, 1], "m:", label="P (straight drive)")
    circ = np.linspace(0, 2 * np.pi, 60)
    ax.plot(plan.goal.x + plan.goal.tolerance * np.cos(circ), plan.goal.y + plan.goal.tolerance * np.sin(circ),
            "r", lw=1)
    ax.plot(plan.goal.x, plan.goal.y, "r+", ms=10, label="goal")
    _finish_plan_view(fig, ax, "Planned path")
    figs["plan_path"] = fig
    return figs


def finish_figures(figs: dict, out_dir=None, origin=None) -> dict:
    """The figures of a run or a plan drawn in local coordinates, labelled in the file's (``origin`` (2,),
    see :func:`~wmr_casadi.viz.maps.label_file_coordinates`) and, with ``out_dir``, saved as PNG."""
    label_file_coordinates(figs, origin)
    if out_dir is not None:
        save_figures(figs, out_dir)
    return figs


def save_figures(figs: dict, out_dir, prefix: str = "") -> list:
    """Save each figure as ``out_dir/<prefix><name>.png``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figs.items():
        path = out / f"{prefix}{name}.png"
        save_png(fig, path)
        close_figure(fig)
        paths.append(path)
    return paths


def plot_comparison(comparison) -> dict:
    """Slip speed over time, per design (largest over the wheels): the paper's argument made visible."""
    fig, ax = new_subplots(figsize=(7, 4))
    floor = 1e-16
    for name, run in comparison.runs.items():
        tr = run.trajectory
        if tr is None or tr.slip_speed is None or not len(tr.t):
            continue
        ax.semilogy(tr.t, np.maximum(np.max(tr.slip_speed, axis=1), floor), label=name, lw=1.2)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("largest wheel slip speed (m/s)")
    ax.set_title("Slip speed by design (same terrain, inputs and placement)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return {"compare_slip": fig}


def plot_sweep(rows: list, axes: list, interrupted: bool = False):
    """Max slip and max tilt of a sweep's rows against the first numeric swept key, one line per value
    of the others (failed runs left out, their number in the title).

    Parameters
    ----------
    rows : list of dict
        The sweep's rows (``run``, the swept keys, ``success``, ``max_slip``, ``max_tilt``...).
    axes : list
        The swept axes, each with ``key``, ``values`` and ``labels``.
    interrupted : bool
        Whether the sweep was interrupted (said in the title).

    Returns
    -------
    matplotlib Figure
    """
    ok = [r for r in rows if r["success"]]
    fig, axs = new_subplots(1, 2, figsize=(10, 4))
    xaxis = next((a for a in axes if all(_is_number(v) for v in a.values)), None)
    if xaxis is None and axes:
        xaxis = axes[0]
    others = [a for a in axes if a is not xaxis]
    numeric = xaxis is not None and all(_is_number(v) for v in xaxis.values)

    def xpos(row):
        # by index where the values are not all numbers (a row holds a number or its label)
        if xaxis is None:
            return row["run"]
        val = row[xaxis.key]
        if numeric:
            return val
        for k, (v, label) in enumerate(zip(xaxis.values, xaxis.labels)):
            if val == label or (_is_number(val) and _is_number(v) and val == v):
                return k
        return row["run"]

    groups: dict = {}
    for r in ok:
        groups.setdefault(tuple(r[a.key] for a in others), []).append(r)
    for name, ax, unit in (("max_slip", axs[0], "relative slip"), ("max_tilt", axs[1], "rad")):
        for label, rows in groups.items():
            pts = sorted((xpos(r), r[name]) for r in rows if r[name] is not None)
            if not pts:
                continue
            text = ", ".join(f"{a.key}={v}" for a, v in zip(others, label)) or None
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=text)
        vals = [r[name] for r in ok if r[name] is not None]
        if name == "max_slip" and vals and min(vals) > 0:
            ax.set_yscale("log")
        ax.set_ylabel(f"{name.replace('_', ' ')} ({unit})")
        ax.set_xlabel(xaxis.key if xaxis is not None else "run")
        if numeric and len(set(xaxis.values)) <= 10:
            ax.set_xticks(sorted(set(xaxis.values)))
        if xaxis is not None and not numeric:
            ax.set_xticks(range(len(xaxis.labels)), xaxis.labels, rotation=20, fontsize=8)
        if len(groups) > 1:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    n_failed = len(rows) - len(ok)
    fig.suptitle(f"sweep: {len(ok)} runs" + (f" ({n_failed} failed, not shown)" if n_failed else "")
                 + (" - interrupted" if interrupted else ""))
    fig.tight_layout()
    return fig


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
