"""wmr-casadi: kinematics of wheeled mobile robots with toroidal wheels on uneven terrain.

The main entry points, one module per concept:

* :mod:`wmr_casadi.surfaces` -- :class:`Surface` (contact geometry by AD), :class:`Torus`
* :mod:`wmr_casadi.terrain` -- flat, incline, ramp, bicubic patch, DEM spline, expression terrains
* :mod:`wmr_casadi.contact` -- Montana's contact equations
* :mod:`wmr_casadi.wheel` -- single-wheel simulation
* :mod:`wmr_casadi.vehicle` -- the three-wheeled vehicle: DAE, placement, IDAS simulation
* :mod:`wmr_casadi.planner` -- slip-free planning under tilt limits (direct collocation)
* :mod:`wmr_casadi.audit` -- independent slip audit of exported poses
* :mod:`wmr_casadi.scenario` -- TOML scenario files; :mod:`wmr_casadi.cli` -- the ``wmr`` command
"""
__version__ = "0.1.0"

from .surfaces import Surface, Torus  # noqa: E402,F401
from .terrain import (BicubicPatch, DEMTerrain, ExpressionTerrain, FlatTerrain, InclinedPlane,  # noqa: E402,F401
                      RampTerrain)
from .vehicle import Vehicle, VehicleParams, VehicleSimulator, simulate_vehicle  # noqa: E402,F401
from .wheel import WheelSimulator, simulate_wheel  # noqa: E402,F401
from .planner import Goal, Limits, Planner, PlannerSettings, plan_motion  # noqa: E402,F401
from .scenario import load_scenario  # noqa: E402,F401

__all__ = ["Surface", "Torus", "BicubicPatch", "DEMTerrain", "ExpressionTerrain", "FlatTerrain", "InclinedPlane",
           "RampTerrain", "Vehicle", "VehicleParams", "VehicleSimulator", "simulate_vehicle", "WheelSimulator",
           "simulate_wheel", "Goal", "Limits", "Planner", "PlannerSettings", "plan_motion", "load_scenario"]
