"""The traces of an interactive scene (:mod:`wmr_casadi.viz.scene`), as plotly trace dicts made from numpy
arrays: the ground surface, the paths and their hovers, the contact transfers, the wheels and platform at one
sample (an animation frame), obstacles and keep-outs, the goal; the time slider and play/pause.

``ground`` is a :class:`~wmr_casadi.viz.scene.Ground` and ``run`` a :class:`~wmr_casadi.viz.scene.RunLayer`
(local coordinates); ``origin`` (2,) shifts positions to the file's coordinates for the hovers and ticks.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .meshes import grid_heights, torus_mesh

__all__ = ["terrain_colorscale", "terrain_rgb", "css_colour", "axis_ticks", "file_xy", "terrain_trace", "path_trace",
           "run_traces", "vehicle_traces", "obstacle_outline", "ground_heights", "obstacle_traces", "goal_traces",
           "nodes_trace", "time_controls", "TERRAIN_STOPS", "LAND", "WHEEL_COLOURS", "LIGHTING", "LIGHT"]

#: The ground's shading: ambient light and the diffuse light of one source, no specular shine.
LIGHTING = {"ambient": 0.55, "diffuse": 0.7, "specular": 0.0, "roughness": 1.0, "fresnel": 0.0}
#: Where the light is (scene coordinates: north-west and high, as a hillshade's).
LIGHT = {"x": -7e4, "y": 7e4, "z": 1e5}
#: The stops of matplotlib's ``terrain`` colormap (the colours of the PNG maps).
TERRAIN_STOPS = ((0.0, (0.2, 0.2, 0.6)), (0.15, (0.0, 0.6, 1.0)), (0.25, (0.0, 0.8, 0.4)),
                 (0.5, (1.0, 1.0, 0.6)), (0.75, (0.5, 0.36, 0.33)), (1.0, (1.0, 1.0, 1.0)))
#: The part of it used for the ground, low to high: its land colours (green, yellow, brown, a pale top),
#: not the sea's blues nor the white of the page.
LAND = (0.25, 0.92)
#: Wheel colours (dark, light), as the animation's.
WHEEL_COLOURS = (("#1f77b4", "#b0c4de"), ("#ff7f0e", "#ffdead"), ("#2ca02c", "#98fb98"))

def terrain_colorscale(stops: int = 24) -> list:
    """The ground's plotly colour scale: the land colours of matplotlib's ``terrain`` colormap (its levels
    :data:`LAND`) from the lowest height drawn to the highest.

    Returns
    -------
    list of [float, str]
        ``stops`` stops (position in [0, 1], ``"rgb(r, g, b)"``), increasing.
    """
    return [[k / (stops - 1), css_colour(terrain_rgb(LAND[0] + (LAND[1] - LAND[0]) * k / (stops - 1)))]
            for k in range(stops)]


def terrain_rgb(level: float) -> np.ndarray:
    """The colour of ``level`` in [0, 1] of matplotlib's ``terrain`` colormap, RGB (3,) in [0, 1]."""
    pos = [p for p, _ in TERRAIN_STOPS]
    return np.array([np.interp(level, pos, [c[k] for _, c in TERRAIN_STOPS]) for k in range(3)])


def css_colour(rgb) -> str:
    """RGB (3,) in [0, 1] as ``"rgb(r, g, b)"`` (0-255, clipped)."""
    r, g, b = (int(round(255 * min(max(v, 0.0), 1.0))) for v in rgb)
    return f"rgb({r}, {g}, {b})"


def axis_ticks(lo: float, hi: float, offset: float) -> dict:
    """Axis ticks at round numbers of the file's coordinates (``offset`` + local), placed at local ones.

    Returns
    -------
    dict
        ``tickmode``, ``tickvals`` (local) and ``ticktext`` (the file's numbers); empty for ``offset`` 0,
        where plotly's own ticks are the file's.
    """
    if offset == 0.0:
        return {}
    span = max(hi - lo, 1e-9)
    raw = span / 5
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = math.ceil((lo + offset) / step) * step
    vals = np.arange(first, hi + offset + 1e-9 * span, step)
    return {"tickmode": "array", "tickvals": vals - offset, "ticktext": [f"{v:.10g}" for v in vals]}


def file_xy(points: np.ndarray, origin) -> np.ndarray:
    """The x, y columns of ``points`` (..., 3) in the file's coordinates."""
    return points[..., :2] + np.asarray(origin, float)


def terrain_trace(ground, origin) -> dict:
    """The ground as a lit surface coloured by height; the hover gives x, y (the file's) and z.

    Parameters
    ----------
    ground : Ground
        ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny), local coordinates.
    origin : array_like, shape (2,)
        Where the local (0, 0) is in the file's coordinates; non-zero adds ``customdata`` (ny, nx, 2).
    """
    lo, hi = float(np.min(ground.z)), float(np.max(ground.z))
    tr = {"type": "surface", "name": "terrain", "x": ground.x, "y": ground.y, "z": ground.z.T,
          "colorscale": terrain_colorscale(), "cmin": lo, "cmax": hi if hi > lo else lo + 1e-9, "showscale": False,
          # a hillshade: a light fixed over the north-west of the ground (as the PNG maps' light), no shine
          "lighting": LIGHTING, "lightposition": LIGHT,
          "hovertemplate": "x %{x:.4f} m<br>y %{y:.4f} m<br>z %{z:.4f} m<extra>terrain</extra>"}
    if np.any(origin):
        X, Y = np.meshgrid(ground.x + origin[0], ground.y + origin[1])   # (ny, nx), as z.T
        tr["customdata"] = np.stack([X, Y], -1)
        tr["hovertemplate"] = ("x %{customdata[0]:.4f} m<br>y %{customdata[1]:.4f} m<br>z %{z:.4f} m"
                               "<extra>terrain</extra>")
    return tr


def path_trace(points: np.ndarray, t: np.ndarray, name: str, origin, colour: str, width: float,
               values=None, label: str = "", crange=None, colorbar: bool = False, dash: str = "solid",
               lift: float = 0.0) -> dict:
    """A path (N, 3) with a hover of time, file coordinates and, with ``values`` (N,), the colouring signal.

    ``lift`` (m) draws the path that much above its points (a path on the ground would fight the ground's
    surface for the same pixels); the hover gives the points' own height (``customdata[:, 3]``).
    """
    xy = file_xy(points, origin)
    cols = [t, xy[:, 0], xy[:, 1], points[:, 2]]
    hover = f"{name}<br>t = %{{customdata[0]:.3f}} s<br>x %{{customdata[1]:.4f}} m, y %{{customdata[2]:.4f}} m, " \
            f"z %{{customdata[3]:.4f}} m"
    line: dict = {"color": colour, "width": width, "dash": dash}
    if values is not None:
        cols.append(values)
        hover += f"<br>{label} = %{{customdata[4]:.4g}}"
        lo, hi = crange
        line = {"color": values, "colorscale": "Viridis", "cmin": lo, "cmax": hi, "width": width}
        if colorbar:
            line["colorbar"] = {"title": {"text": label}, "len": 0.6, "x": 1.0}
    out = {"type": "scatter3d", "mode": "lines", "name": name, "x": points[:, 0], "y": points[:, 1],
           "z": points[:, 2] + lift if lift else points[:, 2], "line": line, "customdata": np.stack(cols, -1),
           "hovertemplate": hover + "<extra></extra>"}
    if values is not None:
        # plotly cannot draw a legend sample of a line coloured by values: one grey entry stands for them all
        out.update(showlegend=False, legendgroup="coloured")
    return out


def run_traces(run, origin, lift: float = 0.0) -> list:
    """The paths of a run (contact paths ``lift`` above the ground, see :func:`path_trace`), P, the transfers."""
    out = []
    crange = None
    if run.color is not None:
        ok = run.color[np.isfinite(run.color)]
        crange = run.color_range or ((float(ok.min()), float(ok.max())) if ok.size else (0.0, 1.0))
        if crange[1] <= crange[0]:
            crange = (crange[0], crange[0] + 1e-12)
    for i in range(run.n_wheels):
        dark = WHEEL_COLOURS[i % len(WHEEL_COLOURS)][0]
        values = None if run.color is None else run.color[:, i]
        out.append(path_trace(run.contact_point[:, i], run.t, f"contact {i + 1}", origin, dark, 5, values,
                              run.color_label, crange, colorbar=i == 0, lift=lift))
    if run.color is not None:
        out.append({"type": "scatter3d", "mode": "lines", "name": f"contact paths, coloured by {run.color_label}",
                    "x": [None], "y": [None], "z": [None], "line": {"color": "#555", "width": 5},
                    "legendgroup": "coloured", "hoverinfo": "skip"})
    for i in range(run.n_wheels):
        out.append(path_trace(run.wheel_center[:, i], run.t, f"centre {i + 1}", origin,
                               WHEEL_COLOURS[i % len(WHEEL_COLOURS)][0], 2, dash="dot"))
    if run.platform_p is not None:
        out.append(path_trace(run.platform_p, run.t, "P", origin, "black", 3))
    if run.events is not None and len(run.events):
        ev = np.asarray(run.events, float)
        new, old = ev[:, 5:8], ev[:, 2:5]
        seg = np.full((3 * len(ev), 3), np.nan)
        seg[0::3], seg[1::3] = old, new
        out.append({"type": "scatter3d", "mode": "lines", "name": "transfer jumps", "x": seg[:, 0],
                    "y": seg[:, 1], "z": seg[:, 2], "line": {"color": "red", "width": 3}, "hoverinfo": "skip",
                    "showlegend": False})
        fo, fn = file_xy(old, origin), file_xy(new, origin)
        data = np.column_stack([ev[:, 0], ev[:, 1] + 1, fo, old[:, 2], fn])
        out.append({"type": "scatter3d", "mode": "markers", "name": "transfers", "x": new[:, 0], "y": new[:, 1],
                    "z": new[:, 2], "marker": {"symbol": "diamond", "size": 5, "color": "red"},
                    "customdata": data,
                    "hovertemplate": ("contact transfer of wheel %{customdata[1]:.0f} at t = %{customdata[0]:.4f} s"
                                      "<br>from (%{customdata[2]:.4f}, %{customdata[3]:.4f}, %{customdata[4]:.4f})"
                                      "<br>to (%{customdata[5]:.4f}, %{customdata[6]:.4f}, %{z:.4f})"
                                      "<extra></extra>")})
    return out


def vehicle_traces(run, k: int, mesh: tuple, full: bool = True) -> list:
    """The moving parts at sample ``k``: each wheel's torus, the platform triangle and outline, the contacts.

    ``full`` False gives only their positions (an animation frame: the rest stays as first drawn).
    """
    out = []
    nu, nv = mesh
    sectors = ((np.arange(nv + 1)[None, :] // 3) % 2 + np.zeros((nu + 1, 1))).astype(float)
    for i in range(run.n_wheels):
        X, Y, Z = torus_mesh(run.r1[i], run.r2[i], run.wheel_R[k, i], run.wheel_center[k, i], nu, nv)
        tr = {"type": "surface", "x": X, "y": Y, "z": Z}
        if full:
            dark, light = WHEEL_COLOURS[i % len(WHEEL_COLOURS)]
            tr.update(name=f"wheel {i + 1}", surfacecolor=sectors, colorscale=[[0, dark], [1, light]], cmin=0,
                      cmax=1, showscale=False, hoverinfo="skip", showlegend=False)
        out.append(tr)
    if run.platform_p is not None and run.n_wheels >= 3:
        c = run.wheel_center[k, :3]
        tri = {"type": "mesh3d", "x": c[:, 0], "y": c[:, 1], "z": c[:, 2]}
        ring = np.vstack([c, c[:1], run.platform_p[k][None]])  # the triangle, then P
        edge = {"type": "scatter3d", "x": ring[:, 0], "y": ring[:, 1], "z": ring[:, 2]}
        if full:
            tri.update(name="platform", i=[0], j=[1], k=[2], color="grey", opacity=0.5, hoverinfo="skip",
                       flatshading=True)
            edge.update(name="platform edges", mode="lines+markers", line={"color": "black", "width": 4},
                        marker={"size": [0, 0, 0, 0, 4], "color": "black"}, hoverinfo="skip", showlegend=False)
        out += [tri, edge]
    cp = run.contact_point[k]
    dots = {"type": "scatter3d", "x": cp[:, 0], "y": cp[:, 1], "z": cp[:, 2]}
    if full:
        dots.update(name="contacts now", mode="markers", marker={"size": 4, "color": "red"}, hoverinfo="skip")
    out.append(dots)
    return out


def obstacle_outline(ob) -> tuple:
    """An obstacle's outline (K, 2), its kind (``"obstacle"`` or ``"keep-out"``) and its label."""
    reason = getattr(ob, "reason", None)   # a keep-out made from the terrain says why (planning.keepouts)
    if getattr(ob, "vertices", None) is not None:
        v = np.asarray(ob.vertices, float)
        ring = np.vstack([v, v[:1]])
        # edges cut into short pieces, so that the outline follows the ground
        pts = [a + (b - a) * s for a, b in zip(ring[:-1], ring[1:]) for s in np.linspace(0, 1, 12)[:-1]]
        out = np.vstack(pts + [ring[:1]])
    else:
        a = np.linspace(0.0, 2 * np.pi, 73)
        out = np.asarray(ob.center, float) + ob.radius * np.column_stack([np.cos(a), np.sin(a)])
    return out, ("obstacle" if reason is None else "keep-out"), ("obstacle" if reason is None else
                                                                 f"keep-out ({reason})")


def ground_heights(ground, xy: np.ndarray, lift: float) -> np.ndarray:
    """The displayed ground's heights (bilinear) at points ``xy`` (K, 2), plus ``lift``: (K,); ``lift``
    alone without a ground."""
    if ground is None:
        return np.full(len(xy), lift)
    return grid_heights(ground.x, ground.y, ground.z, xy[:, 0], xy[:, 1]) + lift


def obstacle_traces(obstacles: Sequence, ground, wall: float, lift: float) -> list:
    """Each obstacle's outline on the ground and a wall ``wall`` m high along it (grey; keep-outs orange)."""
    out = []
    for n, ob in enumerate(obstacles, 1):
        xy, kind, label = obstacle_outline(ob)
        z0 = ground_heights(ground, xy, lift)
        colour = "dimgrey" if kind == "obstacle" else "darkorange"
        K = len(xy)
        # a low wall along the outline: seen from any side, and not hiding the ground inside
        a = np.arange(K - 1)   # each piece of the outline: two triangles up to the top edge
        i = np.r_[a, a + 1]
        j = np.r_[a + 1, K + a + 1]
        k = np.r_[K + a, K + a]
        out.append({"type": "mesh3d", "name": f"{kind} {n}", "x": np.r_[xy[:, 0], xy[:, 0]],
                    "y": np.r_[xy[:, 1], xy[:, 1]], "z": np.r_[z0, z0 + wall], "i": i, "j": j, "k": k,
                    "color": colour, "opacity": 0.35, "hovertemplate": f"{label} {n}<extra></extra>",
                    "showlegend": n == 1 or kind == "keep-out"})
        out.append({"type": "scatter3d", "mode": "lines", "name": f"{kind} {n} outline", "x": xy[:, 0],
                    "y": xy[:, 1], "z": z0, "line": {"color": colour, "width": 4}, "hoverinfo": "skip",
                    "showlegend": False})
    return out


def goal_traces(goal: tuple, ground, lift: float, origin) -> list:
    """The goal ``(x, y, tolerance)`` (local, m): its tolerance circle on the ground and a cross."""
    gx, gy, tol = goal
    a = np.linspace(0.0, 2 * np.pi, 49)
    xy = np.column_stack([gx + tol * np.cos(a), gy + tol * np.sin(a)])
    z = ground_heights(ground, xy, lift)
    gz = float(ground_heights(ground, np.array([[gx, gy]]), lift)[0])
    fx, fy = gx + origin[0], gy + origin[1]
    return [{"type": "scatter3d", "mode": "lines", "name": "goal", "x": xy[:, 0], "y": xy[:, 1], "z": z,
             "line": {"color": "red", "width": 4}, "hoverinfo": "skip", "showlegend": False},
            {"type": "scatter3d", "mode": "markers", "name": "goal", "x": [gx], "y": [gy], "z": [gz],
             "marker": {"symbol": "cross", "size": 6, "color": "red"},
             "hovertemplate": f"goal ({fx:.4f}, {fy:.4f}), tolerance {tol:g} m<extra></extra>"}]


def nodes_trace(nodes: np.ndarray, origin) -> dict:
    """A plan's nodes (M, 3): black diamonds, hover in the file's coordinates."""
    return {"type": "scatter3d", "mode": "markers", "name": "P (plan nodes)", "x": nodes[:, 0], "y": nodes[:, 1],
            "z": nodes[:, 2], "marker": {"symbol": "diamond", "size": 3, "color": "black"},
            "customdata": file_xy(nodes, origin),
            "hovertemplate": "plan node<br>x %{customdata[0]:.4f} m, y %{customdata[1]:.4f} m, z %{z:.4f} m"
                             "<extra></extra>"}


def time_controls(t: np.ndarray, idx: np.ndarray, start: int) -> dict:
    """The time slider and the play/pause buttons of the frames ``idx`` (sample indices)."""
    duration = (t[idx[-1]] - t[idx[0]]) / max(len(idx) - 1, 1)
    frame_ms = max(30.0, 1000.0 * duration)   # real time where the browser keeps up
    steps = [{"label": f"{t[k]:.2f}", "method": "animate",
              "args": [[str(int(k))], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                       "transition": {"duration": 0}}]} for k in idx]
    play = {"label": "play", "method": "animate",
            "args": [None, {"frame": {"duration": frame_ms, "redraw": True}, "fromcurrent": True,
                            "transition": {"duration": 0}}]}
    pause = {"label": "pause", "method": "animate",
             "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
                               "transition": {"duration": 0}}]}
    return {"sliders": [{"active": start, "steps": steps, "x": 0.12, "len": 0.86, "y": 0.02, "yanchor": "top",
                         "currentvalue": {"prefix": "t = ", "suffix": " s"}, "pad": {"t": 10}}],
            "updatemenus": [{"type": "buttons", "buttons": [play, pause], "direction": "left", "x": 0.0,
                             "y": 0.02, "xanchor": "left", "yanchor": "top", "pad": {"t": 10}}]}
