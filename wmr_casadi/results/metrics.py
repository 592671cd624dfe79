"""The numbers a run is judged by, computed once: what the summary prints, a sweep row holds and
``compare.json`` reports all come from :func:`run_metrics` (through :meth:`Trajectory.metrics`).

Every slip figure is the independent audit's (from the exported poses), except the ``model_*``
ones, which are the model's own slip speed (non-zero only for designs that must slip).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Optional

import numpy as np

from ..status import Status

__all__ = ["RunMetrics", "run_metrics", "AUDIT_MIN_SAMPLES"]

#: Samples the audit's five-point finite differences need; shorter runs have no slip figures.
AUDIT_MIN_SAMPLES = 5


@dataclass(frozen=True)
class RunMetrics:
    """The figures of one (possibly partial) run.  ``None`` where a figure does not apply.

    Positions are in the terrain file's coordinates (the run's ``origin`` added), as in every
    file a run writes.
    """

    status: Status
    """How the run ended (the table of :class:`~wmr_casadi.status.Status`)."""
    success: bool
    """Whether the run reached its end time."""
    samples: int
    """Number of output samples."""
    t_final: Optional[float]
    """Time of the last sample (s)."""
    steps: Optional[int]
    """Integrator steps, where the simulator counted them."""
    wall_time: Optional[float]
    """Wall time of the integration (s), where measured."""
    audit_resolved: Optional[bool]
    """Whether every sample resolves the motion (the audit's slip then means what it says)."""
    max_relative_slip: Optional[float]
    """Largest relative slip of any wheel from the audit (contact-point speed over centre speed)."""
    max_slip_speed: Optional[float]
    """Largest slip speed of any wheel from the audit (m/s)."""
    max_contact_residual: Optional[float]
    """Largest distance of a contact point from its torus or the terrain (m)."""
    relative_slip_per_wheel: Optional[tuple]
    """The audit's largest relative slip of each wheel."""
    contact_residual_per_wheel: Optional[tuple]
    """Largest contact residual of each wheel (m)."""
    max_closure_residual: Optional[float]
    """Largest loop-closure residual of a vehicle."""
    model_slip_speed_per_wheel: Optional[tuple]
    """The model's largest slip speed of each wheel (m/s; zero for rolling without slip)."""
    distance: Optional[float]
    """Length of the path of P, or of the wheel centre (m)."""
    slip_per_metre: Optional[float]
    """Distance slipped by all wheels (the model's slip speed, integrated) per metre of ``distance``."""
    max_tilt: Optional[float]
    """Largest ``|delta_i|`` of any tilt joint, or a single wheel's lean ``|u - pi/2|`` (rad)."""
    max_joint: Optional[dict]
    """Largest ``|value|`` of each tilt joint, by name (rad)."""
    final_position: Optional[tuple]
    """P (vehicle) or the wheel centre at the last sample, ``(x, y, z)`` (m)."""
    final_heading: Optional[float]
    """The vehicle's heading at the last sample (rad, from the x axis)."""
    final_steer: Optional[dict]
    """Each steering joint at the last sample, by name (rad)."""
    transfers: int
    """Contact transfers to a second point of the ground."""
    transfers_per_wheel: tuple
    """Contact transfers of each wheel."""
    max_penetration: Optional[float]
    """Deepest torus point below the terrain (m; the dense check), for runs with transfers."""

    @property
    def max_model_slip_speed(self) -> Optional[float]:
        """The model's largest slip speed of any wheel (m/s)."""
        v = self.model_slip_speed_per_wheel
        return None if v is None else (max(v) if v else 0.0)

    def as_dict(self) -> dict:
        """The figures as plain Python values (``status`` as its word), for JSON."""
        out = asdict(self)
        out["status"] = str(self.status)
        return out


def _number(x: Any) -> float:
    return float(x)


def run_metrics(traj, dense: bool = True) -> RunMetrics:
    """The figures of ``traj`` (a :class:`~wmr_casadi.results.trajectory.Trajectory`).

    Parameters
    ----------
    traj : Trajectory
        A run, possibly stopped early or read back from a file.
    dense : bool
        Whether a run with contact transfers and a terrain gets ``max_penetration`` (the dense
        clearance check, about a microsecond a point).

    Returns
    -------
    RunMetrics
    """
    n = len(traj.t)
    W = traj.n_wheels
    steps = traj.stats.get("steps", -1)
    ev = traj.contact_events
    per = tuple(int(v) for v in np.bincount(ev[:, 1].astype(int), minlength=W)) if ev is not None and len(ev) \
        else (0,) * W
    audited = n >= AUDIT_MIN_SAMPLES
    a = traj.audit() if audited else None
    rows = a.per_wheel() if audited and W > 1 else None
    vehicle = traj.joints is not None
    fig: dict = dict(
        status=traj.status, success=bool(traj.success), samples=n,
        t_final=float(traj.t[-1]) if n else None,
        steps=int(steps) if steps >= 0 else None,
        wall_time=_number(traj.stats["wall_time"]) if "wall_time" in traj.stats else None,
        audit_resolved=a.resolved if audited else None,
        max_relative_slip=a.max_relative_slip if audited else None,
        max_slip_speed=a.max_slip_speed if audited else None,
        max_contact_residual=a.max_contact_residual if audited else None,
        relative_slip_per_wheel=(tuple(r["relative_slip"] for r in rows.values()) if rows is not None
                                 else (a.max_relative_slip,) if audited else None),
        contact_residual_per_wheel=(tuple(max(r["torus_distance"], r.get("terrain_distance", 0))
                                          for r in rows.values()) if rows is not None
                                    else (a.max_contact_residual,) if audited else None),
        max_closure_residual=traj.max_closure_residual() if traj.closure is not None and n else None,
        model_slip_speed_per_wheel=None, distance=None, slip_per_metre=None,
        max_tilt=None, max_joint=None, final_position=None, final_heading=None, final_steer=None,
        transfers=0 if ev is None else int(len(ev)), transfers_per_wheel=per, max_penetration=None)
    if traj.slip_speed is not None and n:
        fig["model_slip_speed_per_wheel"] = tuple(float(v) for v in np.max(traj.slip_speed, axis=0))
    if n:
        path = traj.platform_p if vehicle else traj.wheel_center[:, 0]
        dist = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
        fig["distance"] = dist
        if traj.slip_speed is not None:
            slipped = float(np.sum(np.trapezoid(traj.slip_speed, traj.t, axis=0))) if n > 1 else 0.0
            fig["slip_per_metre"] = slipped / dist if dist > 0 else float("nan")
    if n and vehicle:
        fig["max_tilt"] = traj.max_tilt()
        fig["max_joint"] = {traj.joint_names[k]: float(np.max(np.abs(traj.joints[:, k])))
                            for k in traj.layout.joint_columns("tilt")}
        P, fwd = traj.platform_p[-1], traj.platform_R[-1][:, 1]
        o = traj.origin
        fig["final_position"] = (float(P[0] + o[0]), float(P[1] + o[1]), float(P[2]))
        fig["final_heading"] = float(np.arctan2(fwd[1], fwd[0]))
        fig["final_steer"] = {traj.joint_names[k]: float(traj.joints[-1, k])
                              for k in traj.layout.joint_columns("steer")}
    elif n:
        fig["max_tilt"] = float(np.max(np.abs(traj.contact_coords[:, 0, 0] - math.pi / 2)))
        c, o = traj.wheel_center[-1, 0], traj.origin
        fig["final_position"] = (float(c[0] + o[0]), float(c[1] + o[1]), float(c[2]))
    if dense and fig["transfers"] and audited and traj.terrain is not None:
        fig["max_penetration"] = a.max_penetration
    return RunMetrics(**fig)
