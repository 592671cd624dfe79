"""wmr-casadi: kinematics of wheeled mobile robots with toroidal wheels on uneven terrain.

The package is built in layers; each imports only from the layers below it (docs/layout.md):

* :mod:`wmr_casadi.errors`, :mod:`wmr_casadi.progress`, :mod:`wmr_casadi.layout` -- the base
* :mod:`wmr_casadi.grids` -- DEM files and numpy splines; :mod:`wmr_casadi.viz` -- figures, animations
* :mod:`wmr_casadi.geometry` -- surfaces, terrains, contact; :mod:`wmr_casadi.results` -- trajectories, audit
* :mod:`wmr_casadi.models` -- vehicle descriptions, signals, the kinematics graph, placement
* :mod:`wmr_casadi.simulation` -- integrators, the compiled model, the wheel and vehicle simulators
* :mod:`wmr_casadi.planning` -- slip-free planning under joint limits
* :mod:`wmr_casadi.scenarios` -- TOML scenario files
* :mod:`wmr_casadi.apps` -- the ``wmr`` command, sweeps, the design comparison

This module is the facade: the names a user needs, from any layer, each imported on first use.
"""
__version__ = "0.1.0"

import importlib

# The names load on first use (PEP 562): ``import wmr_casadi`` alone costs nothing, and a command
# imports only the layers it runs (``wmr simulate`` neither the planner nor matplotlib).
_SOURCES = {
    ".errors": ("InputError", "InputTypeError", "PlacementError", "SimulationError", "WmrError"),
    ".geometry.surfaces": ("Surface", "Torus"),
    ".geometry.terrain": ("BicubicPatch", "FlatTerrain", "InclinedPlane", "RampTerrain", "Terrain"),
    ".geometry.dem": ("DEMTerrain",),
    ".geometry.expressions": ("ExpressionTerrain",),
    ".grids.files": ("read_dem", "read_grid", "write_grid"),
    ".grids.generate": ("generate_terrain",),
    ".results.audit": ("audit_poses",),
    ".results.trajectory": ("Trajectory",),
    ".models.description": ("VehicleDescription", "Wheel"),
    ".models.designs": ("DESIGNS", "design"),
    ".models.vehicle": ("Placement", "Vehicle", "VehicleParams", "steering_for_rates"),
    ".simulation.integrators": ("IntegratorOptions",),
    ".simulation.vehicle": ("VehicleSimulator", "simulate_vehicle"),
    ".simulation.wheel": ("WheelSimulator", "simulate_wheel"),
    ".planning.plan": ("Plan",),
    ".planning.planner": ("Planner", "plan_motion"),
    ".planning.settings": ("Goal", "Limits", "PlannerSettings"),
    ".scenarios.loader": ("load_scenario", "scenario_from_dict"),
    ".apps.compare": ("compare_designs",),
    ".apps.sweep": ("run_sweep",),
}
#: Each public name -> the module that defines it.
_WHERE = {name: module for module, names in _SOURCES.items() for name in names}
#: The layers, reachable as attributes (``wmr_casadi.planning``) as when the facade imported them all.
_PACKAGES = ("grids", "viz", "geometry", "results", "models", "simulation", "planning", "scenarios", "apps")

__all__ = ["WmrError", "InputError", "InputTypeError", "PlacementError", "SimulationError",
           "Surface", "Torus", "Terrain", "BicubicPatch", "DEMTerrain", "ExpressionTerrain", "FlatTerrain",
           "InclinedPlane", "RampTerrain", "read_grid", "read_dem", "write_grid", "generate_terrain",
           "Trajectory", "audit_poses", "VehicleDescription", "Wheel", "DESIGNS", "design",
           "Placement", "Vehicle", "VehicleParams", "steering_for_rates", "IntegratorOptions",
           "VehicleSimulator", "simulate_vehicle", "WheelSimulator", "simulate_wheel",
           "Plan", "Planner", "plan_motion", "Goal", "Limits", "PlannerSettings",
           "load_scenario", "scenario_from_dict", "compare_designs", "run_sweep"]


def __getattr__(name: str):
    """A public name or a layer, imported on first use and kept (PEP 562).

    Raises
    ------
    AttributeError
        If ``name`` is neither (the message lists where the public names are: ``__all__``).
    """
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name], __name__), name)
    elif name in _PACKAGES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r} (its public names: wmr_casadi.__all__)")
    globals()[name] = value
    return value


def __dir__() -> list:
    """The loaded names, the public names and the layers (what ``dir(wmr_casadi)`` lists)."""
    return sorted(set(globals()) | set(__all__) | set(_PACKAGES))
