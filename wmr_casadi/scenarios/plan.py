"""Planning files: a vehicle file with [goal], [limits] and [planner] sections."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional
from ..errors import InputError
from ..simulation.integrators import IntegratorOptions
from ..models.vehicle import INPUT_NAMES, Vehicle
from ..planning.planner import Planner
from ..planning.settings import Goal, Limits, PlannerSettings
from .schema import Section
from .vehicle import read_vehicle_parts


@dataclass
class PlanScenario:
    """A planning problem read from a file (``[goal]``, ``[limits]``, ``[planner]`` sections)."""

    path: Path
    params: object
    terrain: object
    initial: dict
    goal: Goal
    limits: Limits
    settings: PlannerSettings
    dt_out: float
    options: IntegratorOptions
    compare_inputs: Optional[list] = None

    def vehicle(self) -> Vehicle:
        return Vehicle(self.terrain, self.params)

    def planner(self, vehicle: Vehicle | None = None) -> Planner:
        return Planner(vehicle or self.vehicle(), self.goal, self.limits, self.settings, self.options, self.dt_out)


def plan_scenario(data: dict, path: Path) -> PlanScenario:
    """A planning file: a vehicle file (without [inputs]) with ``[goal]``, ``[limits]`` and ``[planner]``."""
    src = str(path)
    parts = read_vehicle_parts(data, path)
    terrain = parts.terrain
    g = Section(data["goal"], "goal", src)
    heading = g.number("heading", None)
    goal = Goal(x=g.number("x", required=True), y=g.number("y", required=True),
                tolerance=g.number("tolerance", 0.02, positive=True), heading=heading,
                heading_tolerance=g.number("heading_tolerance", 0.02, positive=True))
    g.done()
    lsec = Section(data.get("limits", {}), "limits", src)
    limits = Limits(**{k: lsec.number(k, getattr(Limits, k), positive=True)
                       for k in ("tilt", "steering", "wheel_rate", "steering_rate")})
    lsec.done()
    p = Section(data.get("planner", {}), "planner", src)
    d = PlannerSettings()
    settings = PlannerSettings(intervals=p.integer("intervals", d.intervals), degree=p.integer("degree", d.degree),
                               objective=p.string("objective", d.objective, allowed=("time", "effort")),
                               t_max=p.number("t_max", d.t_max, positive=True),
                               backoff=p.number("backoff", d.backoff, minimum=0.0),
                               max_iter=p.integer("max_iter", d.max_iter),
                               hessian=p.string("hessian", d.hessian, allowed=("exact", "limited-memory")))
    compare = p.signals("compare_inputs", INPUT_NAMES)
    p.done()
    try:
        settings.validate()
    except InputError as exc:
        raise InputError(f"{src}: [planner] {exc}") from None
    if not terrain.contains(goal.x, goal.y):
        raise InputError(f"{src}: [goal] ({goal.x:g}, {goal.y:g}) is outside the terrain "
                         f"({terrain.describe_domain()})")
    return PlanScenario(path, parts.params, terrain, parts.initial, goal, limits, settings, parts.dt_out,
                        parts.options, compare)
