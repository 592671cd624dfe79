"""A live explorer for Jupyter: sliders for a vehicle scenario's inputs, initial pose and duration; each change
re-simulates with the compiled model and redraws the 3-D scene and the tilt plot.

``Explorer(scenario)`` builds the vehicle once; a change of the inputs builds a new
:class:`~wmr_casadi.simulation.vehicle.VehicleSimulator` (its compiled model comes from the cache: one
library serves any inputs) and a change of the pose places the vehicle again.  A run that stops early is
drawn up to its stop with its message; one that cannot start (a placement off the terrain, a singular
start) shows its error and keeps the last motion drawn.  ``benchmarks/explorer.py`` measures a redraw.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from html import escape
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from ..errors import InputError, InputTypeError, WmrError, describe
from ..models.signals import Signal, as_signal
from ..results.views import trajectory_figure
from ..scenarios.loader import load_scenario
from ..scenarios.vehicle import VehicleScenario, place_initial
from ..simulation.vehicle import VehicleSimulator
from ..viz.scene import PLOTLY_HINT, figure_json, plotly_objects

__all__ = ["Explorer", "EXPLORER_FRAMES"]

#: Animation frames of the explorer's scene (fewer than a page's: each redraw builds them).
EXPLORER_FRAMES = 30
#: The pose sliders, in the order shown.
POSE = ("x", "y", "heading")


def _widgets():
    try:
        import ipywidgets
    except ImportError:
        raise InputError(f"Explorer needs ipywidgets, which is not installed: {PLOTLY_HINT}") from None
    return ipywidgets


def _knob(value: float) -> dict:
    """A slider's range and step around ``value``: wide enough to reverse a rate or double it."""
    span = max(1.0, 2.0 * abs(value))
    return {"min": value - span, "max": value + span, "step": span / 200}


class Explorer:
    """Sliders for a vehicle scenario, the 3-D scene of its run and the tilt plot, redrawn on every change.

    Parameters
    ----------
    scenario : VehicleScenario or str or Path
        A vehicle simulation (``[vehicle]``, ``[terrain]``, ``[inputs]``, ``[initial]``); a path is read by
        :func:`~wmr_casadi.scenarios.loader.load_scenario`.
    tilt_limit : float, optional
        A limit on ``|delta_i|`` (rad): drawn in the tilt plot, and the message says whether the run keeps it.
    color : str, optional
        What the contact paths are coloured by (as :meth:`Trajectory.show`).
    exaggeration : float
        Heights drawn this many times their scale.
    frames : int
        Animation frames of the scene.

    Attributes
    ----------
    sliders : dict of ipywidgets.FloatSlider
        By name: each constant input (``theta1_dot``), each knot of a table input (``theta1_dot[2]``) and
        coefficient of a polynomial one, ``x``, ``y``, ``heading`` (the file's coordinates), each other joint
        the scenario's ``[initial]`` gives (``phi3``: its starting angle) and ``t_end``.
        Setting a ``value`` (in the notebook or from code) re-simulates.
    trajectory : Trajectory or None
        The motion drawn: the last run (up to its stop), or the one before a run that could not start.
    message : str
        What the last change gave, in a line (also in the widget).
    redraw_time : float
        Wall time of the last change: simulation, figures and their JSON (s).
    widget : ipywidgets.VBox
        The explorer's widget (displayed when the Explorer is the value of a cell).
    """

    def __init__(self, scenario, *, tilt_limit: Optional[float] = None, color: Optional[str] = "tilt",
                 exaggeration: float = 1.0, frames: int = EXPLORER_FRAMES):
        w = _widgets()
        plotly_objects("Explorer")
        if isinstance(scenario, (str, Path)):
            scenario = load_scenario(scenario)
        if not isinstance(scenario, VehicleScenario):
            raise InputTypeError(f"Explorer needs a vehicle simulation scenario ([vehicle], [terrain], [inputs], "
                                 f"[initial]), got {describe(scenario)}")
        if tilt_limit is not None and not (isinstance(tilt_limit, (int, float)) and not isinstance(tilt_limit, bool)
                                           and math.isfinite(tilt_limit) and tilt_limit > 0):
            raise InputError(f"`tilt_limit` must be a positive number (rad) or None, got {describe(tilt_limit)}")
        self.base = scenario
        self.tilt_limit = tilt_limit
        self.color, self.exaggeration, self.frames = color, exaggeration, frames
        self.vehicle = scenario.vehicle()
        self.signals = [as_signal(s, n) for s, n in zip(scenario.inputs, self.vehicle.input_names)]
        self._placements: dict = {}
        self._holding = False
        self.trajectory = None
        self.message = ""
        self._scene_dict = self._tilt_dict = None
        self.redraw_time = float("nan")
        self.sliders: dict = {}
        for sig, name in zip(self.signals, self.vehicle.input_names):
            if sig.kind == "constant":
                self._slider(name, name, sig.value[0])
            else:
                for k, v in enumerate(sig.value):
                    label = f"{name} @ {sig.t[k]:g} s" if sig.kind == "table" else f"{name} c{k}"
                    self._slider(f"{name}[{k}]", label, v)
        domain = np.asarray(scenario.terrain.domain, float)
        for name in POSE:
            v = float(scenario.initial.get(name, 0.0 if name != "heading" else math.pi / 2))
            if name == "heading":
                knob = {"min": v - math.pi, "max": v + math.pi, "step": 0.005}
            else:
                k = POSE.index(name)
                lo, hi = domain[k] + scenario.terrain.file_origin[k]
                knob = {"min": lo, "max": hi, "step": (hi - lo) / 400} if np.isfinite([lo, hi]).all() else _knob(v)
            self._slider(name, name, v, knob)
        # the other joints of [initial] (phi3, delta1, ...): their starting angles (rad), or m for an axle
        self.joints = tuple(k for k, v in scenario.initial.items() if k not in POSE and isinstance(v, (int, float))
                            and not isinstance(v, bool))
        for name in self.joints:
            v = float(scenario.initial[name])
            self._slider(name, f"{name} at start", v, {"min": v - 1.0, "max": v + 1.0, "step": 0.001})
        dt = scenario.dt_out
        self._slider("t_end", "t_end (s)", scenario.t_end,
                     {"min": 2 * dt, "max": max(2 * scenario.t_end, 10 * dt), "step": dt})
        self._status = w.HTML()
        self._scene = w.Output()
        self._tilts = w.Output()
        start = POSE + self.joints + ("t_end",)
        inputs = [s for n, s in self.sliders.items() if n not in start]
        pose = [self.sliders[n] for n in start]
        self.widget = w.VBox([w.HBox([w.VBox(inputs), w.VBox(pose)]), self._status, self._scene, self._tilts])
        for s in self.sliders.values():
            s.observe(self._changed, names="value")
        self.update()

    def _slider(self, name: str, label: str, value: float, knob: Optional[dict] = None) -> None:
        w = _widgets()
        knob = knob or _knob(value)
        self.sliders[name] = w.FloatSlider(value=value, description=label, continuous_update=False,
                                           readout_format=".4g", style={"description_width": "initial"},
                                           layout=w.Layout(width="420px"), **knob)

    # the values the sliders set ---------------------------------------------------------------
    def inputs(self) -> list:
        """The input signals the sliders set, in the vehicle's input order.

        Returns
        -------
        list of Signal
        """
        out = []
        for sig, name in zip(self.signals, self.vehicle.input_names):
            if sig.kind == "constant":
                out.append(Signal("constant", (float(self.sliders[name].value),)))
            else:
                vals = tuple(float(self.sliders[f"{name}[{k}]"].value) for k in range(len(sig.value)))
                out.append(Signal(sig.kind, vals, sig.t))
        return out

    def initial(self) -> dict:
        """The ``[initial]`` the sliders set: x, y (the file's coordinates), heading and the scenario's other
        starting joints."""
        return {**self.base.initial, **{n: float(self.sliders[n].value) for n in POSE + self.joints}}

    def scenario(self) -> VehicleScenario:
        """The scenario the sliders set (inputs, initial pose, ``t_end``): to run again, or to plan from."""
        return dataclasses.replace(self.base, inputs=self.inputs(), initial=self.initial(),
                                   t_end=float(self.sliders["t_end"].value))

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Set several sliders, then re-simulate once: ``with explorer.hold(): ...``."""
        self._holding = True
        try:
            yield
        finally:
            self._holding = False
        self.update()

    def _changed(self, change) -> None:
        if not self._holding:
            self.update()

    # re-simulation and redraw -----------------------------------------------------------------
    def _placement(self, initial: dict):
        key = tuple(sorted(initial.items()))
        if key not in self._placements:
            self._placements = {key: place_initial(self.vehicle, initial, self.base.path)}  # the latest only
        return self._placements[key]

    def update(self) -> None:
        """Re-simulate with the sliders' values and redraw (called by every slider change)."""
        tic = time.perf_counter()
        try:
            placement = self._placement(self.initial())
            sim = VehicleSimulator(self.vehicle, self.inputs(), self.base.options)
            traj = sim.simulate(placement, float(self.sliders["t_end"].value), self.base.dt_out)
        except WmrError as exc:   # the run could not start: its error, and the last motion stays drawn
            kept = "" if self.trajectory is None else " (the last motion is still drawn)"
            self._show(f"error: {exc}{kept}", error=True)
            self.redraw_time = time.perf_counter() - tic
            return
        self.trajectory = traj
        self._draw(traj)
        self._show(self._verdict(traj), error=not traj.success)
        self.redraw_time = time.perf_counter() - tic

    def _verdict(self, traj) -> str:
        tilt = traj.max_tilt()
        P = traj.file_coordinates()["platform_p"][-1]
        what = f"largest |tilt| {tilt:.4g} rad"
        if self.tilt_limit is not None:
            what += f" ({'within' if tilt <= self.tilt_limit else 'beyond'} the limit {self.tilt_limit:g})"
        where = f"final P ({P[0]:.4f}, {P[1]:.4f}, {P[2]:.4f}) m"
        if not traj.success:
            return f"stopped at t = {traj.t[-1]:.4g} s: {traj.message} [{traj.status}]; {what}, {where}"
        return f"completed, t = {traj.t[-1]:.4g} s: {what}, {where}"

    def _show(self, text: str, error: bool = False) -> None:
        self.message = text
        colour = "#b00" if error else "#222"
        self._status.value = f'<span style="color:{colour}">{escape(text)}</span>'

    @property
    def figure(self):
        """The scene drawn, as a plotly Figure (built when asked for: the widget draws the figure's JSON)."""
        return None if self._scene_dict is None else plotly_objects("Explorer").Figure(self._scene_dict)

    @property
    def tilt_figure(self):
        """The tilt plot drawn, as a plotly Figure."""
        return None if self._tilt_dict is None else plotly_objects("Explorer").Figure(self._tilt_dict)

    def _draw(self, traj) -> None:
        frames = self.frames if len(traj.t) >= 2 else 0
        self._scene_dict = trajectory_figure(traj, color=self.color, exaggeration=self.exaggeration, frames=frames,
                                             time=float(traj.t[-1]), as_dict=True)
        self._tilt_dict = self._tilt_plot(traj)
        self._scene.outputs = (_display_data(self._scene_dict),)
        self._tilts.outputs = (_display_data(self._tilt_dict),)

    def _tilt_plot(self, traj) -> dict:
        data = [{"type": "scatter", "x": traj.t, "y": traj.joints[:, k], "mode": "lines", "name": traj.joint_names[k],
                 "hovertemplate": "t = %{x:.3f} s<br>%{y:.5g} rad"} for k in traj.layout.joint_columns("tilt")]
        if self.tilt_limit is not None:
            for sign in (1, -1):
                data.append({"type": "scatter", "x": [traj.t[0], traj.t[-1]], "y": [sign * self.tilt_limit] * 2,
                             "mode": "lines", "line": {"color": "red", "dash": "dash", "width": 1},
                             "name": "tilt limit", "showlegend": sign == 1, "hoverinfo": "skip"})
        return {"data": data, "layout": {"height": 260, "margin": {"l": 50, "r": 10, "t": 30, "b": 40},
                                         "title": {"text": "tilts"}, "xaxis": {"title": {"text": "t (s)"}},
                                         "yaxis": {"title": {"text": "tilt (rad)"}}}}

    def _ipython_display_(self) -> None:
        from IPython.display import display
        display(self.widget)


def _display_data(figure: dict) -> dict:
    """An output of an ipywidgets Output: the figure dict in plotly's mime type (what Jupyter draws)."""
    return {"output_type": "display_data", "metadata": {},
            "data": {"application/vnd.plotly.v1+json": figure_json(figure),
                     "text/plain": f"<plotly figure: {len(figure['data'])} traces>"}}
