"""Single-wheel scenario files: [wheel], [terrain], [motion], [initial], [simulation]."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
import numpy as np
from ..errors import InputError, WmrError
from ..simulation.integrators import IntegratorOptions
from ..geometry.surfaces import Torus
from ..geometry.terrain import Terrain
from ..simulation.wheel import WheelSimulator
from .schema import Section, check_sections
from .sections import build_terrain, simulation_section


@dataclass
class WheelScenario:
    """A single-wheel scenario read from a file (see ``problems/wheel_*.toml``)."""

    path: Path
    wheel: Torus
    terrain: Terrain
    omega: list
    q0: np.ndarray
    t_end: float
    dt_out: float
    options: IntegratorOptions = field(default_factory=IntegratorOptions)

    def simulator(self):
        return WheelSimulator(self.wheel, self.terrain, self.omega, self.options)

    def run(self, progress=None):
        """Simulate; returns a Trajectory, cut at the stop if the run stops early.

        See :meth:`WheelSimulator.simulate` for ``success``, ``status`` and ``message``;
        ``progress`` is passed to it."""
        return self.simulator().simulate(self.q0, self.t_end, self.dt_out, progress=progress)


def wheel_scenario(data: dict, path: Path) -> WheelScenario:
    src = str(path)
    check_sections(data, ("wheel", "terrain", "motion", "initial", "simulation"), src)
    for req in ("terrain", "motion"):
        if req not in data:
            raise InputError(f"{src}: missing section [{req}]")
    w = Section(data["wheel"], "wheel", src)
    r1, r2 = w.number("r1", required=True), w.number("r2", required=True)
    w.done()
    try:
        wheel = Torus(r1, r2)
    except WmrError as exc:
        raise type(exc)(f"{src}: [wheel] {exc}") from None
    terrain = build_terrain(Section(data["terrain"], "terrain", src), path.parent)
    m = Section(data["motion"], "motion", src)
    omega = m.signals("omega", ("wx", "wy", "wz"), required=True)
    m.done()
    ini = Section(data.get("initial", {}), "initial", src)
    q0 = np.array([ini.number("u", math.pi / 2), ini.number("v", 3 * math.pi / 2), ini.number("ug", 0.0),
                   ini.number("vg", 0.0), ini.number("psi", -math.pi)])
    ini.done()
    t_end, dt_out, opts = simulation_section(data, src, 10.0)
    if not terrain.contains(*terrain.to_local(q0[2], q0[3])):   # [initial] is in the file's coordinates
        raise InputError(f"{src}: [initial] contact (ug, vg) = ({q0[2]:.10g}, {q0[3]:.10g}) is outside the terrain "
                         f"({terrain.describe_domain()})")
    return WheelScenario(path, wheel, terrain, omega, q0, t_end, dt_out, opts)
