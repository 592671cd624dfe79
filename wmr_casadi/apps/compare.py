"""Comparisons: the design comparison (`wmr compare`), five designs on one terrain with the same inputs
and placement; the straight drive that `wmr plan` compares a plan with (:func:`comparison_drive`)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Sequence
import numpy as np
from ..models.description import VehicleDescription
from ..errors import InputError, SimulationError, WmrError, echo
from ..progress import Progress
from ..simulation.integrators import IntegratorOptions
from ..results.trajectory import Trajectory
from ..geometry.terrain import Terrain
from ..models.vehicle import Placement, Vehicle, VehicleParams
from ..simulation.vehicle import VehicleSimulator
from ..models.designs import DESIGNS, design
from .outputs import write_json
if TYPE_CHECKING:  # the planning files' module loads the planner, which `wmr compare` does not need
    from ..scenarios.plan import PlanScenario


@dataclass
class DesignRun:
    """One design's run and its slip figures.

    Attributes
    ----------
    name : str
    trajectory : Trajectory or None
        The run (up to where it stopped, if it did).
    success : bool
    message : str
    figures : dict
        ``max_slip_speed`` (m/s, largest over wheels and time), ``slip_per_metre``
        (distance slipped by all wheels per metre travelled by P),
        ``max_slip_speed_per_wheel``, ``max_relative_slip_audit`` (the
        independent finite-difference audit), ``distance`` (m, path of P),
        ``t_final`` (s), ``dof``, ``inputs`` and ``transfers`` (the contact transfers to a
        second point of the ground, :mod:`wmr_casadi.simulation.events`); for the VLA designs
        ``axle_length_min`` and ``axle_length_max`` (m, between the rear
        wheel centres).
    """

    name: str
    trajectory: Trajectory | None
    success: bool
    message: str
    figures: dict = field(default_factory=dict)


def _figures(traj: Trajectory, desc: VehicleDescription) -> dict:
    m = traj.metrics(dense=False)
    per_wheel = m.model_slip_speed_per_wheel
    if per_wheel is None:  # a design that reports no slip speed rolls without slip
        per_wheel = (0.0,) * desc.n_wheels if len(traj.t) else ()
    fig = {"max_slip_speed": max(per_wheel) if per_wheel else 0.0,
           "slip_per_metre": m.slip_per_metre if m.slip_per_metre is not None else
           (0.0 if m.distance else float("nan")),
           "max_slip_speed_per_wheel": list(per_wheel),
           "distance": m.distance if m.distance is not None else 0.0, "t_final": m.t_final or 0.0,
           "dof": desc.gruebler()["dof"], "inputs": list(desc.input_names), "transfers": m.transfers}
    if m.max_relative_slip is not None:
        fig["max_relative_slip_audit"] = m.max_relative_slip
    if "s1" in desc.joint_names:
        lengths = np.linalg.norm(traj.wheel_center[:, 0] - traj.wheel_center[:, 1], axis=1)
        fig["axle_length_min"], fig["axle_length_max"] = float(lengths.min()), float(lengths.max())
    return fig


@dataclass
class Comparison:
    """The designs run side by side (see :func:`compare_designs`)."""

    runs: dict

    def to_dict(self) -> dict:
        return {"designs": {n: {"success": r.success, "message": r.message, **r.figures}
                            for n, r in self.runs.items()}}

    def save(self, out_dir: str | Path) -> list:
        """Write ``compare.json`` and each design's run as ``NAME.npz`` (with ``slip_speed`` (N, W))."""
        out = Path(out_dir)
        paths = [self.to_json(out / "compare.json")]
        for name, run in self.runs.items():
            if run.trajectory is not None and len(run.trajectory.t):
                paths.append(run.trajectory.to_npz(out / f"{name}.npz"))
        return paths

    def to_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, self.to_dict())  # strict JSON: null for a missing number
        return path

    def table(self) -> str:
        """A plain-text table: one row a design."""
        head = f"{'design':<17}{'DOF':>4}{'inputs':>7}{'max slip (m/s)':>16}{'slip per metre':>16}" \
               f"{'audit rel. slip':>17}{'axle length (m)':>18}  status"
        rows = [head, "-" * len(head)]
        for n, r in self.runs.items():
            f = r.figures
            axle = (f"{f['axle_length_min']:.4f}-{f['axle_length_max']:.4f}" if "axle_length_min" in f else "-")
            audit = f"{f['max_relative_slip_audit']:.2e}" if "max_relative_slip_audit" in f else "-"
            rows.append(f"{n:<17}{f.get('dof', 0):>4}{len(f.get('inputs', [])):>7}{f.get('max_slip_speed', 0):>16.3e}"
                        f"{f.get('slip_per_metre', float('nan')):>16.3e}{audit:>17}{axle:>18}  "
                        f"{'ok' if r.success else 'STOPPED: ' + r.message}")
        return "\n".join(rows)

    def plot(self, out_dir: str | Path | None = None) -> dict:
        """Slip speed over time per design (the largest over the wheels)."""
        from ..viz import plots
        figs = plots.plot_comparison(self)
        if out_dir is not None:
            plots.save_figures(figs, out_dir)
        return figs


def compare_designs(terrain: Terrain, inputs: Sequence, initial: dict, t_end: float, dt_out: float = 0.01,
                    params: VehicleParams | None = None, options: IntegratorOptions | None = None,
                    designs: Sequence[str] = DESIGNS) -> Comparison:
    """Run the designs on one terrain with the same inputs and placement.

    Parameters
    ----------
    terrain : Terrain
    inputs : sequence of 3 signals
        ``theta1_dot, theta2_dot, phi3_dot``; the caster design takes the first two.
    initial : dict
        Placement keywords ``x, y, heading`` and optionally ``phi3`` (see
        :meth:`Vehicle.place`); tilts start at zero.
    t_end, dt_out : float
    params : VehicleParams, optional
    options : IntegratorOptions, optional
    designs : sequence of str
        A subset of :data:`DESIGNS`.

    Returns
    -------
    Comparison
        A run that stops (a wheel leaves the terrain, a singular configuration)
        keeps its figures up to there, with ``success`` False.
    """
    prm = params or VehicleParams()
    if len(inputs) != 3:
        raise InputError(f"`inputs` must be 3 signals (theta1_dot, theta2_dot, phi3_dot), got {echo(inputs)}")
    runs = {}
    for name in designs:
        desc = design(name, prm)
        veh = Vehicle(terrain, desc)
        place_kw = {k: v for k, v in initial.items() if k in ("x", "y", "heading", "phi3")}
        u = list(inputs[:2]) if name == "disk_vla_caster" else list(inputs)
        tic = time.perf_counter()
        try:
            placement = veh.place(**place_kw)
            traj = VehicleSimulator(veh, u, options).simulate(placement, t_end, dt_out)
            ok, msg = traj.success, traj.message
        except SimulationError as exc:  # the run cannot start: nothing computed
            traj, ok, msg = None, False, str(exc)
        except WmrError as exc:
            runs[name] = DesignRun(name, None, False, str(exc), {"dof": desc.gruebler()["dof"]})
            continue
        figs = _figures(traj, desc) if traj is not None and len(traj.t) else {}
        figs["wall_time"] = time.perf_counter() - tic
        runs[name] = DesignRun(name, traj, ok, msg, figs)
    return Comparison(runs)


def comparison_drive(veh: Vehicle, placement: Placement, scen: PlanScenario, final_time: float,
                     progress: Progress | None = None) -> Trajectory | None:
    """The straight drive of ``[planner] compare_inputs`` over the plan's time.

    Parameters
    ----------
    veh : Vehicle
    placement : Placement
        The plan's start.
    scen : PlanScenario
        Gives ``compare_inputs``, ``dt_out`` and the integrator options.
    final_time : float
        The plan's duration (s); a plan shorter than ``dt_out`` (a goal at the start) is compared
        on two samples.
    progress : Progress, optional

    Returns
    -------
    Trajectory or None
        None if there is nothing to compare (no ``compare_inputs``, a plan of zero length, a drive
        that cannot start); a drive that stops early is compared up to its stop.
    """
    if scen.compare_inputs is None or not final_time > 0:
        return None
    # at least two samples, even for a plan shorter than dt_out (a goal at the start)
    times = np.linspace(0.0, final_time, max(2, int(math.ceil(final_time / scen.dt_out - 1e-9)) + 1))
    try:
        return VehicleSimulator(veh, scen.compare_inputs, scen.options).simulate(placement, times=times,
                                                                                 progress=progress)
    except SimulationError:
        return None
