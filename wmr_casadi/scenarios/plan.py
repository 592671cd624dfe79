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
    """A planning file: a vehicle file (without [inputs]) with ``[goal]``, ``[limits]`` and ``[planner]``.

    Every field of :class:`~wmr_casadi.planning.settings.Goal`, ``Limits`` and ``PlannerSettings``
    is a key of its section, by its name; ``[planner]`` also takes ``compare_inputs`` (the inputs
    of the straight drive that the figures compare the plan with).

    Parameters
    ----------
    data : dict
        The file's contents, as ``tomllib`` reads them.
    path : Path
        The file (named in error messages).

    Returns
    -------
    PlanScenario
    """
    src = str(path)
    parts = read_vehicle_parts(data, path)
    terrain = parts.terrain
    g = Section(data["goal"], "goal", src)
    goal = g.settings(Goal)
    g.done()
    lsec = Section(data.get("limits", {}), "limits", src)
    limits = lsec.settings(Limits)
    lsec.done()
    p = Section(data.get("planner", {}), "planner", src)
    settings = p.settings(PlannerSettings)
    compare = p.signals("compare_inputs", INPUT_NAMES)
    p.done()
    if not terrain.contains(goal.x, goal.y):
        raise InputError(f"{src}: [goal] ({goal.x:g}, {goal.y:g}) is outside the terrain "
                         f"({terrain.describe_domain()})")
    return PlanScenario(path, parts.params, terrain, parts.initial, goal, limits, settings, parts.dt_out,
                        parts.options, compare)
