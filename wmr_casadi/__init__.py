"""wmr-casadi: kinematics of wheeled mobile robots with toroidal wheels on uneven terrain.

The package is built in layers; each imports only from the layers below it (README, "Layout"):

* :mod:`wmr_casadi.errors`, :mod:`wmr_casadi.progress`, :mod:`wmr_casadi.layout` -- the base
* :mod:`wmr_casadi.grids` -- DEM files and numpy splines; :mod:`wmr_casadi.viz` -- figures, animations
* :mod:`wmr_casadi.geometry` -- surfaces, terrains, contact; :mod:`wmr_casadi.results` -- trajectories, audit
* :mod:`wmr_casadi.models` -- vehicle descriptions, signals, the kinematics graph, placement
* :mod:`wmr_casadi.simulation` -- integrators, the compiled model, the wheel and vehicle simulators
* :mod:`wmr_casadi.planning` -- slip-free planning under joint limits
* :mod:`wmr_casadi.scenarios` -- TOML scenario files
* :mod:`wmr_casadi.apps` -- the ``wmr`` command, sweeps, the design comparison

This module is the facade: the names a user needs, from any layer.
"""
__version__ = "0.1.0"

from .errors import InputError, InputTypeError, PlacementError, SimulationError, WmrError
from .geometry.surfaces import Surface, Torus
from .geometry.terrain import (BicubicPatch, DEMTerrain, ExpressionTerrain, FlatTerrain, InclinedPlane,
                               RampTerrain, Terrain)
from .grids.files import read_dem, read_grid, write_grid
from .grids.generate import generate_terrain
from .results.audit import audit_poses
from .results.trajectory import Trajectory
from .models.description import VehicleDescription, Wheel
from .models.designs import DESIGNS, design
from .models.vehicle import Placement, Vehicle, VehicleParams, steering_for_rates
from .simulation.integrators import IntegratorOptions
from .simulation.vehicle import VehicleSimulator, simulate_vehicle
from .simulation.wheel import WheelSimulator, simulate_wheel
from .planning.planner import Plan, Planner, plan_motion
from .planning.settings import Goal, Limits, PlannerSettings
from .scenarios.loader import load_scenario, scenario_from_dict
from .apps.compare import compare_designs
from .apps.sweep import run_sweep

__all__ = ["WmrError", "InputError", "InputTypeError", "PlacementError", "SimulationError",
           "Surface", "Torus", "Terrain", "BicubicPatch", "DEMTerrain", "ExpressionTerrain", "FlatTerrain",
           "InclinedPlane", "RampTerrain", "read_grid", "read_dem", "write_grid", "generate_terrain",
           "Trajectory", "audit_poses", "VehicleDescription", "Wheel", "DESIGNS", "design",
           "Placement", "Vehicle", "VehicleParams", "steering_for_rates", "IntegratorOptions",
           "VehicleSimulator", "simulate_vehicle", "WheelSimulator", "simulate_wheel",
           "Plan", "Planner", "plan_motion", "Goal", "Limits", "PlannerSettings",
           "load_scenario", "scenario_from_dict", "compare_designs", "run_sweep"]
