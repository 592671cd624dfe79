"""Vehicle scenario files: ``[vehicle]``, ``[terrain]``, ``[inputs]``, ``[initial]``, ``[simulation]``."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, WmrError, echo
from ..simulation.integrators import IntegratorOptions
from .schema import Section, check_sections
from .sections import build_terrain, simulation_section
from ..geometry.terrain import Terrain
from ..models.description import JOINT_MODES, VehicleDescription, Wheel
from ..models.vehicle import Placement, Vehicle, VehicleParams, steering_for_rates
from ..simulation.vehicle import VehicleSimulator

__all__ = ["VehicleScenario", "vehicle_scenario"]


@dataclass
class VehicleScenario:
    """A vehicle scenario read from a file (see ``problems/vehicle_case*.toml``)."""

    path: Path
    params: VehicleParams
    terrain: Terrain
    inputs: list
    initial: dict
    t_end: float
    dt_out: float
    options: IntegratorOptions = field(default_factory=IntegratorOptions)
    vehicle_kind: str = "3dof"
    """``[vehicle] kind``: '3dof' (the paper's vehicle), '6dof' (all wheels steered and tilted) or
    'custom' (``[[vehicle.wheels]]`` tables)."""
    description: VehicleDescription | None = None
    """The vehicle of a 'custom' file."""

    def vehicle(self) -> Vehicle:
        if self.description is not None:
            return Vehicle(self.terrain, self.description)
        return Vehicle(self.terrain, self.params.description(self.vehicle_kind))

    def run(self, progress=None):
        """Place the vehicle and simulate; returns a Trajectory, cut at the stop if the run stops early.

        See :meth:`VehicleSimulator.simulate` for ``success``, ``status`` and ``message``;
        ``progress`` is passed to it."""
        veh = self.vehicle()
        placement = place_initial(veh, self.initial, self.path)
        return VehicleSimulator(veh, self.inputs, self.options).simulate(placement, self.t_end, self.dt_out,
                                                                  progress=progress)


@dataclass
class VehicleParts:
    """What vehicle simulation files and planning files share: the vehicle, the terrain, the start."""

    params: VehicleParams
    description: VehicleDescription | None
    vehicle_kind: str
    terrain: Terrain
    initial: dict
    inputs: list | None
    t_end: float
    dt_out: float
    options: IntegratorOptions


def is_planning(data: dict) -> bool:
    """Whether a vehicle file is a planning problem (it has a [goal], [limits] or [planner] section)."""
    return any(k in data for k in PLANNING_SECTIONS)


PLANNING_SECTIONS = ("goal", "limits", "planner")


def place_initial(vehicle: Vehicle, initial: dict, path: Path) -> Placement:
    """The placement of a file's ``[initial]`` section, its errors naming the file and the section.

    Raises
    ------
    WmrError
        As :meth:`Vehicle.place`, prefixed ``"FILE: [initial]"``.
    """
    try:
        return vehicle.place(**initial)
    except WmrError as exc:
        raise type(exc)(f"{path}: [initial] {exc}") from None


def vehicle_scenario(data: dict, path: Path) -> "VehicleScenario":
    """A vehicle simulation file (``[vehicle]``, ``[terrain]``, ``[inputs]``, ``[initial]``, ``[simulation]``)."""
    parts = read_vehicle_parts(data, path)
    return VehicleScenario(path, parts.params, parts.terrain, parts.inputs, parts.initial, parts.t_end,
                           parts.dt_out, parts.options, vehicle_kind=parts.vehicle_kind,
                           description=parts.description)


def read_vehicle_parts(data: dict, path: Path) -> VehicleParts:
    """Read the sections of a vehicle file that simulation and planning files share (checked key by key)."""
    src = str(path)
    planning = is_planning(data)
    allowed = ("vehicle", "terrain", "inputs", "initial", "simulation")
    if planning:
        allowed = ("vehicle", "terrain", "initial", "goal", "limits", "planner", "simulation", "obstacles")
    # [[obstacles]] is a list of tables (read by scenarios.plan)
    check_sections({k: v for k, v in data.items() if not (planning and k == "obstacles")}, allowed, src)
    for req in ("terrain", "initial") + (("inputs",) if not planning else ("goal",)):
        if req not in data:
            raise InputError(f"{src}: missing section [{req}]")
    v = Section(data.get("vehicle", {}), "vehicle", src)
    vkind = v.string("kind", "3dof", allowed=("3dof", "6dof", "custom"))
    desc = None
    if vkind == "custom":
        desc = _custom_description(v, src)
        params = VehicleParams()
    else:
        params = VehicleParams(la=v.number("la", 1.0, positive=True), ls=v.number("ls", 1.5, positive=True),
                               r1=v.number("r1", 0.05, positive=True), r2=v.number("r2", 0.25, positive=True),
                               p_ahead=v.number("p_ahead", None), gamma=v.number("gamma", 5.0, positive=True))
    v.done()
    try:
        params.validate()
        if params.r2 <= params.r1:
            raise InputError(f"torus `r2` must be > r1 = {echo(params.r1)}, got {echo(params.r2)}")
    except WmrError as exc:
        raise type(exc)(f"{src}: [vehicle] {exc}") from None
    terrain = build_terrain(Section(data["terrain"], "terrain", src), path.parent)
    ini = Section(data["initial"], "initial", src)
    initial = {"x": ini.number("x", required=True), "y": ini.number("y", required=True),
               "heading": ini.number("heading", math.pi / 2)}
    joints_of = desc if desc is not None else params.description(vkind)
    # the free non-spin joints by name (0 unless given); phi3 may also be "coordinated" (below)
    for name, kind, _, _ in joints_of.joints:
        if kind != "spin" and name != "phi3":
            initial[name] = ini.number(name, 0.0)
    phi3 = ini.raw("phi3", 0.0)
    inputs = None
    if not planning:
        s = Section(data["inputs"], "inputs", src)
        names = joints_of.input_names
        inputs = [s.signal(n, required=True) for n in names]
        s.done()
    if phi3 == "coordinated":
        # paper eq. 10: the steering that makes constant rear rates slip-free without tilt on flat ground
        if vkind != "3dof" or inputs is None or any(sig.kind != "constant" for sig in inputs[:2]):
            raise InputError(f"{src}: [initial] `phi3` = \"coordinated\" needs the 3dof vehicle and constant "
                             f"theta1_dot and theta2_dot")
        phi3 = steering_for_rates(inputs[0].value[0], inputs[1].value[0], params.la, params.ls)
    elif not isinstance(phi3, (int, float)) or isinstance(phi3, bool) or not math.isfinite(phi3):
        raise InputError(f"{src}: [initial] `phi3` must be a number (rad) or \"coordinated\", got {echo(phi3)}")
    initial["phi3"] = float(phi3)
    ini.done()
    t_end, dt_out, opts = simulation_section(data, src, 20.0)
    if desc is not None and "phi3" not in desc.joint_names:
        if initial.pop("phi3") != 0.0:
            raise InputError(f"{src}: [initial] `phi3`: the vehicle has no free joint phi3; its joints: "
                             f"{list(desc.joint_names)}")
    return VehicleParts(params, desc, vkind, terrain, initial, inputs, t_end, dt_out, opts)


WHEEL_KEYS = ("mount", "shape", "r1", "r2", "r", "spin", "tilt", "steer", "axle", "steer0", "trail")


def _custom_description(v: Section, src: str) -> VehicleDescription:
    """A ``kind = "custom"`` vehicle: ``[[vehicle.wheels]]`` tables (see :class:`Wheel`)."""
    raw = v.raw("wheels", None)
    if not isinstance(raw, list) or not raw or not all(isinstance(w, dict) for w in raw):
        raise InputError(f"{src}: [vehicle] kind 'custom' needs `wheels`, a list of [[vehicle.wheels]] tables "
                         f"(keys {', '.join(WHEEL_KEYS)}), got {raw!r}")
    wheels = []
    for k, w in enumerate(raw):
        sec = Section(w, f"vehicle.wheels[{k}]", src)
        shape = sec.string("shape", "torus", allowed=("torus", "disk"))
        kw = {"mount": sec.vector("mount", 3, required=True), "shape": shape}
        if shape == "disk":
            kw["r2"] = sec.number("r", required=True, positive=True)
        else:
            kw["r1"] = sec.number("r1", required=True, positive=True)
            kw["r2"] = sec.number("r2", required=True, positive=True)
        for joint, default in (("spin", "actuated"), ("tilt", "locked"), ("steer", "locked"), ("axle", "locked")):
            kw[joint] = sec.string(joint, default, allowed=JOINT_MODES)
        kw["steer0"] = sec.number("steer0", 0.0)
        kw["trail"] = sec.number("trail", 0.0, minimum=0.0)
        sec.done()
        wheels.append(Wheel(**kw))
    slip = v.string("slip", "none", allowed=("none", "least"))
    try:
        return VehicleDescription(wheels, gamma=v.number("gamma", 5.0, positive=True), name=v.string("name", "custom"),
                                  slip=slip)
    except WmrError as exc:
        raise type(exc)(f"{src}: [vehicle] {exc}") from None
