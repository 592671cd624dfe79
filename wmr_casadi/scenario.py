"""Scenario files (TOML): a wheel or vehicle, a terrain, inputs, initial state, run settings.

Every key is checked: an unknown key, a missing required key or a value of the
wrong type is an error that names the file, the section and the key, echoes
the value and says what is allowed.  See ``problems/`` for examples.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, InputTypeError, WmrError, describe
from .integrate import FORMS, IntegratorOptions
from .signals import as_signal
from .surfaces import Torus
from .terrain import (BicubicPatch, DEMTerrain, ExpressionTerrain, FlatTerrain, InclinedPlane, RampTerrain,
                      Terrain)

__all__ = ["load_scenario", "scenario_from_dict", "UnknownKeyError", "WheelScenario", "Section", "build_terrain"]

INF = float("inf")


class UnknownKeyError(InputError):
    """A section or key that the scenario schema does not know (so that a sweep can reject it up front)."""


class Section:
    """Typed access to one table of a scenario file; unknown keys are reported by :meth:`done`."""

    def __init__(self, data: dict, name: str, source: str):
        if not isinstance(data, dict):
            raise InputTypeError(f"{source}: [{name}] must be a table, got {describe(data)}")
        self.data, self.name, self.source = dict(data), name, source
        self.used: set = set()

    def where(self, key: str) -> str:
        return f"{self.source}: [{self.name}] `{key}`"

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any, required: bool):
        self.used.add(key)
        if key not in self.data:
            if required:
                raise InputError(f"{self.source}: [{self.name}] is missing the required key `{key}`")
            return default, False
        return self.data[key], True

    def number(self, key: str, default: Any = None, *, required: bool = False, positive: bool = False,
               minimum: float | None = None) -> float:
        val, given = self._get(key, default, required)
        if not given:
            return val
        if not isinstance(val, (int, float)) or isinstance(val, bool):
            raise InputTypeError(f"{self.where(key)} must be a number, got {describe(val)}")
        if not math.isfinite(val):
            raise InputError(f"{self.where(key)} must be finite, got {val!r}")
        if positive and val <= 0:
            raise InputError(f"{self.where(key)} must be > 0, got {val!r}")
        if minimum is not None and val < minimum:
            raise InputError(f"{self.where(key)} must be >= {minimum}, got {val!r}")
        return float(val)

    def integer(self, key: str, default: Any = None, *, required: bool = False, allowed=None) -> int:
        val, given = self._get(key, default, required)
        if not given:
            return val
        if not isinstance(val, int) or isinstance(val, bool):
            raise InputTypeError(f"{self.where(key)} must be an integer, got {describe(val)}")
        if allowed is not None and val not in allowed:
            raise InputError(f"{self.where(key)} must be one of {list(allowed)}, got {val!r}")
        return val

    def string(self, key: str, default: Any = None, *, required: bool = False, allowed=None) -> str:
        val, given = self._get(key, default, required)
        if not given:
            return val
        if not isinstance(val, str):
            raise InputTypeError(f"{self.where(key)} must be a string, got {describe(val)}")
        if allowed is not None and val not in allowed:
            raise InputError(f"{self.where(key)} must be one of {', '.join(map(repr, allowed))}; got {val!r}")
        return val

    def vector(self, key: str, n: int, default: Any = None, *, required: bool = False) -> np.ndarray:
        val, given = self._get(key, default, required)
        if not given:
            return val
        ok = isinstance(val, list) and len(val) == n and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in val)
        if not ok:
            raise InputTypeError(f"{self.where(key)} must be a list of {n} numbers, got {describe(val)}")
        if not all(math.isfinite(x) for x in val):
            raise InputError(f"{self.where(key)} must be finite, got {val!r}")
        return np.array(val, dtype=float)

    def matrix(self, key: str, shape: tuple, *, required: bool = False):
        val, given = self._get(key, None, required)
        if not given:
            return None
        try:
            arr = np.array(val, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != shape:
            raise InputError(f"{self.where(key)} must be a {shape[0]}x{shape[1]} array of numbers, "
                             f"got {describe(val)}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{self.where(key)} must be finite")
        return arr

    def domain(self, key: str = "domain"):
        val, given = self._get(key, None, False)
        if not given:
            return ((-INF, INF), (-INF, INF))
        try:
            arr = np.array(val, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (2, 2) or not (arr[0, 0] < arr[0, 1] and arr[1, 0] < arr[1, 1]):
            raise InputError(f"{self.where(key)} must be [[xmin, xmax], [ymin, ymax]] with min < max, "
                             f"got {describe(val)}")
        return ((arr[0, 0], arr[0, 1]), (arr[1, 0], arr[1, 1]))

    def signal(self, key: str, default: Any = None, *, required: bool = False):
        """An input signal (number, ``{poly = [...]}`` or ``{t = [...], value = [...]}``)."""
        val, _ = self._get(key, default, required)
        if val is None:
            return None
        try:
            return as_signal(val, key)
        except WmrError as exc:
            raise type(exc)(f"{self.source}: [{self.name}] {exc}") from None

    def signals(self, key: str, names: tuple, *, required: bool = False):
        """A list of ``len(names)`` input signals, such as ``omega = [wx, wy, wz]``; None if absent."""
        val, given = self._get(key, None, required)
        if not given:
            return None
        if not isinstance(val, list) or len(val) != len(names):
            raise InputError(f"{self.where(key)} must be a list of {len(names)} signals ({', '.join(names)}), "
                             f"got {describe(val)}")
        try:
            return [as_signal(v, f"{key}[{k}]") for k, v in enumerate(val)]
        except WmrError as exc:
            raise type(exc)(f"{self.source}: [{self.name}] {exc}") from None

    def raw(self, key: str, default: Any = None):
        val, _ = self._get(key, default, False)
        return val

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise UnknownKeyError(f"{self.source}: [{self.name}] has unknown key(s) {', '.join(map(repr, extra))}; "
                                  f"allowed: {', '.join(sorted(self.used))}")


TERRAIN_KINDS = ("flat", "incline", "ramp", "bicubic_patch", "dem", "expression")


def build_terrain(sec: Section, base: Path) -> Terrain:
    """Make the terrain described by a ``[terrain]`` section (files relative to ``base``)."""
    kind = sec.string("kind", required=True, allowed=TERRAIN_KINDS)
    try:
        if kind == "flat":
            t = FlatTerrain(sec.number("height", 0.0), domain=sec.domain())
        elif kind == "incline":
            t = InclinedPlane(math.radians(sec.number("slope_deg", required=True)),
                              downhill=sec.vector("downhill", 2, [1.0, 0.0]),
                              origin=sec.vector("origin", 3, [0.0, 0.0, 0.0]), domain=sec.domain())
        elif kind == "ramp":
            t = RampTerrain(math.radians(sec.number("slope_deg", required=True)),
                            crease_point=sec.vector("crease_point", 2, [0.0, 0.0]),
                            uphill=sec.vector("uphill", 2, [1.0, 0.0]),
                            blend=sec.number("blend", 0.2, positive=True),
                            height=sec.number("height", 0.0), domain=sec.domain())
        elif kind == "bicubic_patch":
            coeffs, points = sec.matrix("coeffs", (4, 4)), sec.matrix("points", (4, 4))
            xr = sec.vector("x_range", 2, [0.0, 1.0])
            yr = sec.vector("y_range", 2, [0.0, 1.0])
            if (coeffs is None) == (points is None):
                raise InputError(f"{sec.source}: [terrain] kind 'bicubic_patch' needs exactly one of "
                                 f"`coeffs` or `points` (4x4)")
            t = BicubicPatch(coeffs, xr, yr) if coeffs is not None else BicubicPatch.from_points(points, xr, yr)
        elif kind == "dem":
            file = sec.string("file", required=True)
            degree = sec.integer("degree", 3, allowed=(3, 5))
            path = (base / file) if not Path(file).is_absolute() else Path(file)
            t = DEMTerrain.from_file(path, degree=degree, **dem_file_options(sec))
        else:
            t = ExpressionTerrain(sec.string("z", required=True), domain=sec.domain())
    except WmrError as exc:
        msg = str(exc)
        if not msg.startswith(sec.source):
            msg = f"{sec.source}: [terrain] {msg}"
        raise type(exc)(msg) from None
    sec.done()
    return t


def _number_or_pair(sec: Section, key: str):
    """A positive number, or a list ``[for x, for y]`` of two; None if absent."""
    if isinstance(sec.raw(key), list):
        val = sec.vector(key, 2)
        if np.any(val <= 0):
            raise InputError(f"{sec.where(key)} must be > 0, got {val.tolist()}")
        return val
    return sec.number(key, positive=True)


def dem_file_options(sec: Section) -> dict:
    """Options of :func:`wmr_casadi.terrain_files.read_grid` from a ``[terrain] kind = "dem"`` section.

    Keys: ``origin = [x0, y0]`` and ``spacing = d`` or ``[dx, dy]`` (axes of a .npy file or
    a CSV matrix of heights, in the file's units), ``crop_x = [xmin, xmax]``, ``crop_y``,
    ``resample = d`` or ``[dx, dy]`` (m), ``z_scale``, ``xy_scale`` (file units to metres).
    """
    opts: dict = {}
    origin, spacing = sec.vector("origin", 2), _number_or_pair(sec, "spacing")
    if (origin is None) != (spacing is None):
        missing = "spacing" if spacing is None else "origin"
        raise InputError(f"{sec.source}: [{sec.name}] `origin` and `spacing` go together; `{missing}` is missing")
    if origin is not None:
        opts.update(origin=origin, spacing=spacing)
    crop = []
    for key in ("crop_x", "crop_y"):
        r = sec.vector(key, 2)
        if r is not None and not r[0] < r[1]:
            raise InputError(f"{sec.where(key)} must be [min, max] with min < max, got {r.tolist()}")
        crop.append(r)
    if any(r is not None for r in crop):
        opts["crop"] = tuple(crop)
    resample = _number_or_pair(sec, "resample")
    if resample is not None:
        opts["resample"] = resample
    for key in ("z_scale", "xy_scale"):
        val = sec.number(key, positive=True)
        if val is not None:
            opts[key] = val
    return opts


def simulation_section(data: dict, src: str, t_end_default: float):
    """Read ``[simulation]``: ``t_end``, ``dt_out`` and the integrator settings."""
    sim = Section(data.get("simulation", {}), "simulation", src)
    t_end = sim.number("t_end", t_end_default, positive=True)
    dt_out = sim.number("dt_out", 0.01, positive=True)
    opts = integrator_options(sim)
    sim.done()
    if dt_out > t_end:
        raise InputError(f"{src}: [simulation] `dt_out` = {dt_out} must not exceed `t_end` = {t_end}")
    return t_end, dt_out, opts


def integrator_options(sec: Section) -> IntegratorOptions:
    opts = IntegratorOptions()
    opts.method = sec.string("method", opts.method, allowed=("auto", "idas", "cvodes"))
    opts.rtol = sec.number("rtol", opts.rtol, positive=True)
    opts.atol = sec.number("atol", opts.atol, positive=True)
    opts.max_num_steps = sec.integer("max_num_steps", opts.max_num_steps)
    opts.form = sec.string("form", opts.form, allowed=FORMS)
    try:
        opts.validate()
    except InputError as exc:
        raise InputError(f"{sec.source}: [{sec.name}] {exc}") from None
    return opts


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
    kind: str = "wheel"

    def simulator(self):
        from .wheel import WheelSimulator
        return WheelSimulator(self.wheel, self.terrain, self.omega, self.options)

    def run(self, progress=None):
        """Simulate; returns a Trajectory (raises SimulationError with the partial run).

        ``progress`` is passed to :meth:`WheelSimulator.simulate`."""
        return self.simulator().simulate(self.q0, self.t_end, self.dt_out, progress=progress)


def _read(path: Path) -> dict:
    if not path.is_file():
        raise InputError(f"scenario file {str(path)!r} does not exist")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (TOML) file") from None


def _check_sections(data: dict, allowed: tuple, src: str) -> None:
    extra = sorted(set(data) - set(allowed))
    if extra:
        raise UnknownKeyError(f"{src}: unknown section(s) {', '.join(f'[{k}]' for k in extra)}; "
                              f"allowed: {', '.join(f'[{k}]' for k in allowed)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise InputTypeError(f"{src}: `{k}` must be a table [{k}], got {describe(v)}")


def load_scenario(path: str | Path):
    """Read a scenario file.

    Parameters
    ----------
    path : str or Path
        A TOML file with a ``[wheel]`` section (single wheel) or a
        ``[vehicle]`` section (vehicle; with ``[goal]`` it is also a planning
        problem).

    Returns
    -------
    WheelScenario or VehicleScenario or PlanScenario
    """
    path = Path(path)
    return scenario_from_dict(_read(path), path)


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
        return _wheel_scenario(data, path)
    if "vehicle" in data:
        from .vehicle_scenario import vehicle_scenario
        return vehicle_scenario(data, path)
    raise InputError(f"{src}: needs a [wheel] section (single wheel) or a [vehicle] section; "
                     f"found {', '.join(f'[{k}]' for k in data) or 'nothing'}")


def _wheel_scenario(data: dict, path: Path) -> WheelScenario:
    src = str(path)
    _check_sections(data, ("wheel", "terrain", "motion", "initial", "simulation"), src)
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
    if not terrain.contains(q0[2], q0[3]):
        raise InputError(f"{src}: [initial] contact (ug, vg) = ({q0[2]:g}, {q0[3]:g}) is outside the terrain "
                         f"({terrain.describe_domain()})")
    return WheelScenario(path, wheel, terrain, omega, q0, t_end, dt_out, opts)
