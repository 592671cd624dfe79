"""Settings declared once (wmr_casadi.fields): every field of IntegratorOptions, PlannerSettings, Goal
and Limits is a key of its scenario section, read and checked by the field's declaration.

The valid and invalid values are derived from the declarations and the cases iterate over
``dataclasses.fields``, so that a new field is read from files and tested without being listed here.
"""
from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import textwrap
import tomllib
from pathlib import Path

import pytest

from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.fields import Settings, allowed_text, check_settings, setting, setting_specs
from wmr_casadi.planning.settings import Goal, Limits, PlannerSettings
from wmr_casadi.scenarios.loader import load_scenario
from wmr_casadi.scenarios.schema import Section, UnknownKeyError
from wmr_casadi.simulation.integrators import IntegratorOptions

try:
    from helpers import write_toml
except ImportError:  # before the helpers moved
    from toml_files import write_toml

ROOT = Path(__file__).resolve().parents[1]
PLAN_FILE = ROOT / "problems" / "plan_flat_side.toml"

#: section of a planning file -> (settings class, where the scenario keeps what it read)
SECTIONS = {
    "simulation": (IntegratorOptions, lambda scen: scen.options),
    "planner": (PlannerSettings, lambda scen: scen.settings),
    "goal": (Goal, lambda scen: scen.goal),
    "limits": (Limits, lambda scen: scen.limits),
}
#: keys of a section that are not fields of its settings class
OTHER_KEYS = {"simulation": {"t_end", "dt_out"}, "planner": {"compare_inputs"}, "goal": set(), "limits": set()}


def plan_data() -> dict:
    with open(PLAN_FILE, "rb") as fh:
        data = tomllib.load(fh)
    data.setdefault("simulation", {})
    return data


def every_field():
    return [(section, spec) for section, (cls, _) in SECTIONS.items() for spec in setting_specs(cls)]


def field_id(case) -> str:
    return f"{case[0]}.{case[1].name}"


def other_valid_value(spec, given=None):
    """A valid value of the setting that is neither its default nor ``given`` (the base file's)."""
    r = spec.rule
    if r.allowed is not None:
        return next(v for v in r.allowed if v != spec.default)
    if spec.type is bool:
        return not spec.default
    if spec.type is str:  # a free string (a path)
        return next(v for v in ("libcoinhsl.so", "libhsl.so") if v not in (spec.default, given))
    if spec.type is int:   # an optional count (None: chosen by the library) takes one above what is given
        base = spec.default if spec.default is not None else (given or r.minimum or 0)
        candidates = [base + 1, base + 2, base - 1]
    elif spec.required or spec.default is None:
        candidates = [(given or 0.0) + 0.25]
    else:
        candidates = [spec.default * 0.5, spec.default * 0.25] if spec.default else [0.5]
    return next(v for v in candidates if v not in (spec.default, given) and (r.maximum is None or v <= r.maximum))


def invalid_values(spec):
    """``(value, error type)`` pairs that the setting refuses: the wrong type, out of range, not allowed."""
    r = spec.rule
    if spec.type is bool:
        return [("yes", InputError), (1, InputError)]
    if spec.type is str:
        return [(3, InputTypeError)] + ([("bogus", InputError)] if r.allowed is not None else [])
    cases = [("abc", InputTypeError), (True, InputTypeError)]
    if spec.type is int:
        cases.append((2.5, InputTypeError))
    else:
        cases += [(math.inf, InputError), (math.nan, InputError)]
    bounds = [(r.minimum, -1), (r.above, 0), (r.maximum, 1), (r.below, 0)]
    for bound, step in bounds:
        if bound is not None:
            cases.append((spec.type(bound + step), InputError))
    return cases


def echo(value) -> str:
    return "nan" if isinstance(value, float) and math.isnan(value) else repr(value)


# --------------------------------------------------------------------------------------------
# the declarations
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls", [IntegratorOptions, PlannerSettings, Goal, Limits], ids=lambda c: c.__name__)
def test_every_field_has_a_docstring_and_a_declared_type(cls):
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    documented = {stmt.target.id for stmt, nxt in zip(body, body[1:])
                  if isinstance(stmt, ast.AnnAssign) and isinstance(nxt, ast.Expr)
                  and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)}
    names = [f.name for f in dataclasses.fields(cls)]
    assert set(names) <= documented, f"fields without a docstring: {set(names) - documented}"
    assert [s.name for s in setting_specs(cls)] == names
    assert issubclass(cls, Settings)
    cls(**{s.name: 1.0 for s in setting_specs(cls) if s.required}).validate()  # the defaults are valid


# --------------------------------------------------------------------------------------------
# every field can be set from a file
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", every_field(), ids=field_id)
def test_a_file_sets_every_field(tmp_path, case):
    section, spec = case
    cls, read = SECTIONS[section]
    data = plan_data()
    given = data[section].get(spec.name)
    value = other_valid_value(spec, given)
    assert value != spec.default and value != given
    data[section][spec.name] = value
    if spec.name.startswith("avoid_"):  # terrain keep-outs sample the ground: it needs bounds
        data["terrain"]["domain"] = [[-20.0, 20.0], [-20.0, 20.0]]
    f = write_toml(tmp_path / "set.toml", data)
    got = read(load_scenario(f))
    assert isinstance(got, cls)
    assert getattr(got, spec.name) == value and type(getattr(got, spec.name)) is spec.type
    for other in setting_specs(cls):  # the other fields keep the file's value or the default
        if other.name != spec.name:
            assert getattr(got, other.name) == data[section].get(other.name, other.default)


def test_an_integer_given_for_a_float_setting_reads_as_a_float(tmp_path):
    data = plan_data()
    data["planner"]["t_max"] = 20
    data["goal"]["x"] = 1
    scen = load_scenario(write_toml(tmp_path / "ints.toml", data))
    assert scen.settings.t_max == 20.0 and type(scen.settings.t_max) is float
    assert scen.goal.x == 1.0 and type(scen.goal.x) is float


# --------------------------------------------------------------------------------------------
# invalid values are refused, naming the file, the section and the key
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", every_field(), ids=field_id)
def test_a_file_with_an_invalid_value_is_refused(tmp_path, case):
    section, spec = case
    for k, (value, exc) in enumerate(invalid_values(spec)):
        data = plan_data()
        data[section][spec.name] = value
        f = write_toml(tmp_path / f"bad{k}.toml", data)
        with pytest.raises(exc) as info:
            load_scenario(f)
        msg = str(info.value)
        assert type(info.value) is exc, msg
        assert msg.startswith(f"{f}: [{section}] `{spec.name}` must be {allowed_text(spec)}"), msg
        assert echo(value) in msg and "\n" not in msg
        assert f"[{section}] {section}" not in msg and f"[{section}] {cls_label(section)}" not in msg


def cls_label(section: str) -> str:
    return SECTIONS[section][0].LABEL


@pytest.mark.parametrize("section, key, value, exc, message", [
    ("planner", "intervals", 1, InputError, "[planner] `intervals` must be an integer >= 2, got 1"),
    ("planner", "intervals", 2.5, InputTypeError, "[planner] `intervals` must be an integer >= 2, got 2.5 (float)"),
    ("planner", "degree", 0, InputError, "[planner] `degree` must be an integer in 1..9, got 0"),
    ("planner", "backoff", 1.0, InputError, "[planner] `backoff` must be a number in [0, 1), got 1.0"),
    ("planner", "t_max", 0, InputError, "[planner] `t_max` must be a finite number > 0, got 0"),
    ("planner", "objective", "fast", InputError, "[planner] `objective` must be one of 'time', 'effort'; got 'fast'"),
    ("planner", "hessian", "bfgs", InputError,
     "[planner] `hessian` must be one of 'exact', 'limited-memory'; got 'bfgs'"),
    ("planner", "max_iter", -1, InputError, "[planner] `max_iter` must be an integer >= 1, got -1"),
    ("planner", "print_level", 13, InputError, "[planner] `print_level` must be an integer in 0..12, got 13"),
    ("limits", "tilt", -0.05, InputError, "[limits] `tilt` must be a finite number > 0, got -0.05"),
    ("limits", "tilt", "0.05", InputTypeError, "[limits] `tilt` must be a finite number > 0, got '0.05' (str)"),
    ("goal", "tolerance", -0.02, InputError, "[goal] `tolerance` must be a finite number > 0, got -0.02"),
    ("goal", "heading", "north", InputTypeError, "[goal] `heading` must be a finite number, got 'north' (str)"),
    ("simulation", "form", "implicit", InputError, "[simulation] `form` must be one of 'dae', 'ode'; got 'implicit'"),
    ("simulation", "method", "rk4", InputError,
     "[simulation] `method` must be one of 'auto', 'idas', 'cvodes'; got 'rk4'"),
    ("simulation", "rtol", 0, InputError, "[simulation] `rtol` must be a number in (0, 1), got 0"),
    ("simulation", "jit", "yes", InputError, "[simulation] `jit` must be true or false, got 'yes' (str)"),
    ("simulation", "max_num_steps", 0, InputError, "[simulation] `max_num_steps` must be an integer >= 1, got 0"),
])
def test_invalid_value_messages(tmp_path, section, key, value, exc, message):
    data = plan_data()
    data[section][key] = value
    f = write_toml(tmp_path / "bad.toml", data)
    with pytest.raises(exc) as info:
        load_scenario(f)
    assert str(info.value) == f"{f}: {message}"


@pytest.mark.parametrize("section", list(SECTIONS))
def test_an_unknown_key_lists_every_field(tmp_path, section):
    data = plan_data()
    data[section]["speed"] = 3
    f = write_toml(tmp_path / "unknown.toml", data)
    with pytest.raises(UnknownKeyError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: [{section}] has unknown key(s) 'speed'; allowed: "), msg
    allowed = set(msg.rpartition("allowed: ")[2].split(", "))
    assert allowed == {f.name for f in dataclasses.fields(SECTIONS[section][0])} | OTHER_KEYS[section]


def test_a_missing_goal_coordinate_is_named(tmp_path):
    data = plan_data()
    del data["goal"]["y"]
    f = write_toml(tmp_path / "nogoal.toml", data)
    with pytest.raises(InputError, match=re.escape(f"{f}: [goal] is missing the required key `y`")):
        load_scenario(f)


# --------------------------------------------------------------------------------------------
# the same checks on the Python objects
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("obj, message", [
    (PlannerSettings(intervals=1), "planner `intervals` must be an integer >= 2, got 1"),
    (PlannerSettings(threads=0), "planner `threads` must be an integer >= 1, got 0"),
    (PlannerSettings(smoothing=-1e-3), "planner `smoothing` must be a finite number >= 0, got -0.001"),
    (IntegratorOptions(form="odes"), "integrator `form` must be one of 'dae', 'ode'; got 'odes'"),
    (IntegratorOptions(atol=1.0), "integrator `atol` must be a number in (0, 1), got 1.0"),
    (Limits(wheel_rate=math.inf), "limits `wheel_rate` must be a finite number > 0, got inf"),
    (Goal(0.0, math.nan), "goal `y` must be a finite number, got nan"),
    (Goal(0.0, 1.0, heading_tolerance=0.0), "goal `heading_tolerance` must be a finite number > 0, got 0.0"),
])
def test_validate_names_the_object_and_the_field(obj, message):
    with pytest.raises(InputError) as info:
        obj.validate()
    assert str(info.value) == message


def test_optional_setting_takes_none_and_numpy_numbers():
    import numpy as np
    Goal(0.0, 1.0, heading=None).validate()
    Goal(np.float64(0.5), 1.0, heading=np.float32(0.25)).validate()
    PlannerSettings(intervals=np.int64(12)).validate()
    with pytest.raises(InputTypeError, match="got True"):
        PlannerSettings(intervals=True).validate()


# --------------------------------------------------------------------------------------------
# the mechanism on a made-up settings class
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass
class Window(Settings):
    """A made-up settings class: one cross-field check, one field no file can set."""

    LABEL = "window"

    low: float = setting(0.0)
    """Lower end."""
    high: float = setting(1.0)
    """Upper end."""
    count: int = setting(3, allowed=(3, 5))
    """How many."""
    callback: str = setting("", not_in_files="a Python callable in real life")
    """Set from Python only."""

    def validate(self, label: str | None = None) -> None:
        super().validate(label)
        label = self.LABEL if label is None else label
        if not self.low < self.high:
            raise InputError(f"{label} `low` = {self.low} must be < `high` = {self.high}")


def test_section_reads_a_settings_class_and_prefixes_its_cross_field_checks():
    sec = Section({"low": 2, "high": 3.5, "count": 5}, "window", "w.toml")
    win = sec.settings(Window)
    sec.done()
    assert (win.low, win.high, win.count, win.callback) == (2.0, 3.5, 5, "")
    with pytest.raises(InputError) as info:
        Section({"low": 2.0}, "window", "w.toml").settings(Window)
    assert str(info.value) == "w.toml: [window] `low` = 2.0 must be < `high` = 1.0"
    with pytest.raises(InputError) as info:
        Window(low=5.0).validate()
    assert str(info.value) == "window `low` = 5.0 must be < `high` = 1.0"
    with pytest.raises(InputError, match=re.escape("w.toml: [window] `count` must be one of 3, 5; got 4")):
        Section({"count": 4}, "window", "w.toml").settings(Window)


def test_a_field_excluded_from_files_is_an_unknown_key():
    sec = Section({"callback": "f"}, "window", "w.toml")
    sec.settings(Window)
    with pytest.raises(UnknownKeyError, match=r"unknown key\(s\) 'callback'; allowed: count, high, low$"):
        sec.done()
    check_settings(Window(callback="f"), "window")


def test_a_field_type_that_settings_cannot_check_is_refused():
    @dataclasses.dataclass
    class Bad(Settings):
        items: list = dataclasses.field(default_factory=list)

    with pytest.raises(TypeError, match=r"Bad.items: a setting must be one of bool, int, float, str"):
        setting_specs(Bad)
