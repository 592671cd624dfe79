"""Reading a scenario file: the kind of problem is told by its sections ([wheel], [vehicle], [goal])."""
from __future__ import annotations

from pathlib import Path
from ..errors import InputError, InputTypeError, describe, file_path
from .schema import read_toml
from .sections import terrain_progress
from .vehicle import is_planning, vehicle_scenario
from .wheel import wheel_scenario


def load_scenario(path: str | Path, progress=None):
    """Read a scenario file.

    Parameters
    ----------
    path : str or Path
        A TOML file with a ``[wheel]`` section (single wheel) or a
        ``[vehicle]`` section (vehicle; with ``[goal]`` it is also a planning
        problem).
    progress : Progress or bool, optional
        Reports the fit of a DEM terrain that takes longer than a second
        (see :mod:`wmr_casadi.progress`).

    Returns
    -------
    WheelScenario or VehicleScenario or PlanScenario
    """
    path = file_path(path, "scenario file")
    with terrain_progress(progress):
        return scenario_from_dict(read_toml(path), path)


def scenario_from_dict(data: dict, path: str | Path):
    """Build a scenario from the already-read contents of a scenario file.

    Parameters
    ----------
    data : dict
        The TOML document as read by ``tomllib`` (sections are dicts); it is
        checked key by key exactly as :func:`load_scenario` checks a file.
    path : str or Path
        Where the file is (or would be): names it in error messages, and
        files it refers to (``[terrain] file``) are relative to its folder.

    Returns
    -------
    WheelScenario or VehicleScenario or PlanScenario
    """
    path = Path(path)
    src = str(path)
    if not isinstance(data, dict):
        raise InputTypeError(f"{src}: a scenario must be a table of sections, got {describe(data)}")
    if "wheel" in data:
        return wheel_scenario(data, path)
    if "vehicle" in data:
        if is_planning(data):
            from .plan import plan_scenario  # the planner is imported by the files that plan only
            return plan_scenario(data, path)
        return vehicle_scenario(data, path)
    raise InputError(f"{src}: needs a [wheel] section (single wheel) or a [vehicle] section; "
                     f"found {', '.join(f'[{k}]' for k in data) or 'nothing'}")
