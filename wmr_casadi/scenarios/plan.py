"""Planning files: a vehicle file with [goal], [limits] and [planner] sections."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional
from ..errors import InputError, WmrError
from ..simulation.integrators import IntegratorOptions
from ..models.description import VehicleDescription
from ..models.vehicle import Placement, Vehicle
from ..planning.keepouts import keepouts_from_terrain
from ..planning.obstacles import Obstacle
from ..planning.planner import Planner
from ..planning.start import check_start
from ..planning.settings import Goal, Limits, PlannerSettings
from ..planning.surface import SURFACES
from .schema import Section
from .vehicle import place_initial, read_vehicle_parts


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
    description: Optional[VehicleDescription] = None
    """The vehicle (``[vehicle] kind`` '3dof', '6dof' or 'custom'); None: the 3-DOF vehicle of ``params``."""
    joint_limits: dict = field(default_factory=dict)
    """Limits of single joints and inputs by name (``[limits] delta1 = 0.02``, ``theta1_dot = 1.5``)."""
    obstacles: tuple = ()
    """The ``[[obstacles]]`` (:class:`~wmr_casadi.planning.obstacles.Obstacle`), in file order."""

    def vehicle(self) -> Vehicle:
        return Vehicle(self.terrain, self.description or self.params)

    def placement(self, vehicle: Vehicle) -> Placement:
        """The start of ``[initial]`` (errors name the file and the section)."""
        return place_initial(vehicle, self.initial, self.path)

    def planner(self, vehicle: Vehicle | None = None, placement: Placement | None = None) -> Planner:
        """The file's planner; with ``placement``, the start is checked first (:func:`check_start`), so
        that an infeasible start is named before the NLP is built (a first build with many obstacles
        compiles for minutes)."""
        vehicle = vehicle or self.vehicle()
        # the terrain keep-outs were made on reading (errors name the file): they are in `obstacles`
        if placement is not None:
            check_start(vehicle, placement, self.obstacles, self.limits.obstacle_margin)
        return Planner(vehicle, self.goal, self.limits, self.settings, self.options, self.dt_out,
                       joint_limits=self.joint_limits, obstacles=self.obstacles, keepouts=(), start=placement)


#: Keys of a planning file's [terrain] that are planner settings (the surface the plan is made on).
SURFACE_KEYS = ("plan_surface", "closing_margin")


def plan_scenario(data: dict, path: Path) -> PlanScenario:
    """A planning file: a vehicle file (without [inputs]) with ``[goal]``, ``[limits]`` and ``[planner]``.

    Every field of :class:`~wmr_casadi.planning.settings.Goal`, ``Limits`` and ``PlannerSettings``
    is a key of its section, by its name; ``[limits]`` also takes the limit of any tilt or steering
    joint (``delta1 = 0.02``) or input (``theta1_dot = 1.5``) of the vehicle by its name, over the
    class limits (``tilt``, ``steering``, ``wheel_rate``, ``steering_rate``); ``[planner]`` also takes
    ``compare_inputs`` (the inputs of the straight drive that the figures compare the plan with).
    Each ``[[obstacles]]`` table is a disc (``center = [x, y]``, ``radius``) or a convex polygon
    (``vertices = [[x, y], ...]``) that the footprint keeps ``[limits] obstacle_margin`` from.
    ``[limits] avoid_slope_above`` (``|grad h|``) and ``avoid_curvature_above`` (1/m) add keep-out
    polygons made from the terrain (:func:`~wmr_casadi.planning.keepouts.keepouts_from_terrain`, with
    its ``keepout_spacing``, ``keepout_overreach`` and ``keepout_max_polygons``) after them.
    ``[terrain] plan_surface`` and ``closing_margin`` (or the same keys in ``[planner]``) choose the
    surface the plan is made on (:mod:`wmr_casadi.planning.surface`).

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
    # [terrain] plan_surface and closing_margin say how the planner sees the terrain: planner settings
    tsec = data.get("terrain")
    surface = {}
    if isinstance(tsec, dict):
        surface = {k: tsec[k] for k in SURFACE_KEYS if k in tsec}
        data = {**data, "terrain": {k: v for k, v in tsec.items() if k not in SURFACE_KEYS}}
    if surface:   # checked here so that a bad value is named in the section it was written in
        ts = Section(surface, "terrain", src)
        ts.string("plan_surface", allowed=SURFACES)
        ts.number("closing_margin", None, positive=True)
    parts = read_vehicle_parts(data, path)
    terrain = parts.terrain
    g = Section(data["goal"], "goal", src)
    goal = g.settings(Goal)
    g.done()
    lsec = Section(data.get("limits", {}), "limits", src)
    limits = lsec.settings(Limits)
    desc = parts.description or parts.params.description(parts.vehicle_kind)
    lay = desc.layout
    named = [lay.joint_names[k] for kind in ("tilt", "steer") for k in lay.joint_columns(kind)]
    joint_limits = {n: lsec.number(n, positive=True) for n in named + list(desc.input_names) if lsec.has(n)}
    lsec.done()
    planner = data.get("planner", {})
    twice = [k for k in surface if isinstance(planner, dict) and k in planner]
    if twice:
        raise InputError(f"{src}: `{twice[0]}` is given in [terrain] and in [planner]; give it once")
    p = Section({**planner, **surface} if isinstance(planner, dict) else planner, "planner", src)
    settings = p.settings(PlannerSettings)
    compare = p.signals("compare_inputs", desc.input_names)
    p.done()
    # [initial], [goal] and [[obstacles]] are in the file's coordinates, the model in the terrain's
    # (a UTM DEM's local origin)
    obstacles = tuple(ob.mapped(terrain.to_local) for ob in _obstacles(data.get("obstacles", []), src))
    if not terrain.contains(*terrain.to_local(goal.x, goal.y)):
        raise InputError(f"{src}: [goal] ({goal.x:.10g}, {goal.y:.10g}) is outside the terrain "
                         f"({terrain.describe_domain()})")
    if limits.avoid_slope_above is not None or limits.avoid_curvature_above is not None:
        obstacles += _keepouts(terrain, parts.initial, goal, limits, src)
    return PlanScenario(path, parts.params, terrain, parts.initial, goal, limits, settings, parts.dt_out,
                        parts.options, compare, desc, joint_limits, obstacles)


def _keepouts(terrain, initial: dict, goal: Goal, limits: Limits, src: str) -> tuple:
    """The keep-outs of ``[limits] avoid_slope_above`` / ``avoid_curvature_above`` (and the ``keepout_*``
    settings), refused where one covers the start or the goal; errors name the file and the section."""
    # the file's coordinates; the keep-outs are in the terrain's, as obstacles are
    start = terrain.to_local(initial["x"], initial["y"]) if "x" in initial and "y" in initial else None
    try:
        return keepouts_from_terrain(terrain, **limits.keepout_settings(), start=start,
                                     goal=terrain.to_local(goal.x, goal.y), margin=limits.obstacle_margin,
                                     goal_tolerance=goal.tolerance)
    except WmrError as exc:
        raise type(exc)(f"{src}: [limits] {exc}") from None


def _obstacles(raw, src: str) -> tuple:
    """The ``[[obstacles]]`` tables as Obstacles (each a disc or a convex polygon), checked key by key."""
    if not isinstance(raw, list) or not all(isinstance(o, dict) for o in raw):
        raise InputError(f"{src}: `obstacles` must be [[obstacles]] tables (center and radius, or vertices), "
                         f"got {raw!r}")
    out = []
    for k, table in enumerate(raw):
        sec = Section(table, f"obstacles[{k}]", src)
        center, radius = sec.vector("center", 2), sec.number("radius", None)
        vertices = sec.raw("vertices", None)
        sec.done()
        try:
            out.append(Obstacle(center=None if center is None else tuple(center), radius=radius, vertices=vertices))
        except WmrError as exc:
            raise type(exc)(f"{src}: [[obstacles]] {k + 1}: {exc}") from None
    return tuple(out)
