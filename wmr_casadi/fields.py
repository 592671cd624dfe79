"""Settings declared once: each field of a settings dataclass carries its default and its rule.

A settings class (:class:`~wmr_casadi.simulation.integrators.IntegratorOptions`,
:class:`~wmr_casadi.planning.settings.PlannerSettings`, ...) declares every field as::

    intervals: int = setting(40, minimum=2)
    '''Number of collocation intervals N.'''

that is: the type (the annotation), the default, the allowed values or range (the
arguments of :func:`setting`) and the docstring (the string literal under the field).
:func:`check_settings` checks an instance against these declarations, and
:meth:`wmr_casadi.scenarios.schema.Section.settings` reads every field from a scenario
file by them, so that the checks, the file keys and the error messages
(``planner `intervals` must be an integer >= 2, got 1``) are written once.
Checks that involve more than one field stay explicit code in the class's ``validate``.

This is the base layer: it imports only :mod:`wmr_casadi.errors`.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from typing import Any

import numpy as np

from .errors import InputError, InputTypeError, describe, echo

__all__ = ["Settings", "Rule", "SettingSpec", "setting", "setting_specs", "allowed_text", "check_value", "check_settings"]

_META = "wmr_setting"
#: The field types a setting may have (besides ``Optional[...]`` of one of them).
TYPES = (bool, int, float, str)


@dataclasses.dataclass(frozen=True)
class Rule:
    """What values a setting allows besides its type (the arguments of :func:`setting`)."""

    allowed: tuple | None = None
    """The allowed values, or None for any value of the type."""
    minimum: float | None = None
    """Smallest allowed value, or None."""
    maximum: float | None = None
    """Largest allowed value, or None."""
    above: float | None = None
    """Values must be greater than this (an open lower bound), or None."""
    below: float | None = None
    """Values must be less than this (an open upper bound), or None."""
    not_in_files: str | None = None
    """Why a scenario file cannot set this field (its values are not expressible in TOML), or
    None: a file sets it by its name."""


@dataclasses.dataclass(frozen=True)
class SettingSpec:
    """One field of a settings dataclass as :func:`setting_specs` reads it."""

    name: str
    """The field's name (the key in a scenario file)."""
    type: type
    """``bool``, ``int``, ``float`` or ``str`` (of ``Optional[...]``: the inner type)."""
    optional: bool
    """The annotation is ``Optional[...]``: None is allowed too (a file leaves the key out)."""
    required: bool
    """The field has no default."""
    default: Any
    """The default (``dataclasses.MISSING`` when ``required``; the factory's value for a
    ``default_factory``)."""
    rule: Rule
    """Allowed values and range."""


def setting(default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING,
            allowed: typing.Iterable | None = None, minimum: float | None = None,
            maximum: float | None = None, above: float | None = None, below: float | None = None,
            positive: bool = False, not_in_files: str | None = None) -> Any:
    """A dataclass field that carries the rule its values must keep.

    Parameters
    ----------
    default, default_factory
        As for :func:`dataclasses.field`; neither makes a required field.
    allowed : iterable, optional
        The only values allowed (for a ``str`` setting, its choices).
    minimum, maximum : float, optional
        Closed bounds: ``minimum <= value <= maximum``.
    above, below : float, optional
        Open bounds: ``above < value < below``.
    positive : bool
        Shorthand for ``above=0``.
    not_in_files : str, optional
        The reason why a scenario file cannot set this field (its values cannot be written in
        TOML); without it every field is a key of the file's section.

    Returns
    -------
    dataclasses.Field
        To be assigned to the annotated field in a ``@dataclass``.
    """
    if positive:
        if above is not None:
            raise ValueError("setting(): give `positive` or `above`, not both")
        above = 0
    rule = Rule(tuple(allowed) if allowed is not None else None, minimum, maximum, above, below, not_in_files)
    return dataclasses.field(default=default, default_factory=default_factory, metadata={_META: rule})


def _field_type(cls: type, name: str, hint: Any) -> tuple[type, bool]:
    """``(type, optional)`` of an annotation ``T`` or ``Optional[T]`` with ``T`` in :data:`TYPES`."""
    optional = False
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional, hint = len(args) < len(typing.get_args(hint)), (args[0] if len(args) == 1 else hint)
    if hint not in TYPES:
        raise TypeError(f"{cls.__name__}.{name}: a setting must be one of "
                        f"{', '.join(t.__name__ for t in TYPES)} (or Optional of one), not {hint!r}")
    return hint, optional


@functools.cache
def setting_specs(cls: type) -> tuple[SettingSpec, ...]:
    """The declaration of every field of the settings dataclass ``cls``, in field order.

    Parameters
    ----------
    cls : type
        A ``@dataclass`` whose fields are ``bool``, ``int``, ``float``, ``str`` or
        ``Optional`` of one of them; a field not made by :func:`setting` has no rule but its type.

    Returns
    -------
    tuple of SettingSpec
    """
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        typ, optional = _field_type(cls, f.name, hints[f.name])
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = dataclasses.MISSING
        specs.append(SettingSpec(f.name, typ, optional, default is dataclasses.MISSING, default,
                                 f.metadata.get(_META, Rule())))
    return tuple(specs)


def _num(x: float) -> str:
    return f"{x:g}"


def _range_text(spec: SettingSpec) -> str:
    r = spec.rule
    low = (r.minimum, "[") if r.minimum is not None else (r.above, "(") if r.above is not None else None
    high = (r.maximum, "]") if r.maximum is not None else (r.below, ")") if r.below is not None else None
    if low and high:
        if spec.type is int and low[1] == "[" and high[1] == "]":
            return f" in {_num(low[0])}..{_num(high[0])}"
        return f" in {low[1]}{_num(low[0])}, {_num(high[0])}{high[1]}"
    if low:
        return f" {'>=' if low[1] == '[' else '>'} {_num(low[0])}"
    if high:
        return f" {'<=' if high[1] == ']' else '<'} {_num(high[0])}"
    return ""


def allowed_text(spec: SettingSpec) -> str:
    """What a setting allows, as its error messages say it.

    Parameters
    ----------
    spec : SettingSpec
        One of :func:`setting_specs`.

    Returns
    -------
    str
        ``"one of 'dae', 'ode'"``, ``"an integer >= 2"``, ``"a number in [0, 1)"``,
        ``"a finite number > 0"``, ``"true or false"`` (an optional setting also takes None;
        a file leaves its key out).
    """
    r = spec.rule
    if r.allowed is not None:
        text = f"one of {', '.join(map(repr, r.allowed))}"
    elif spec.type is bool:
        text = "true or false"
    elif spec.type is str:
        text = "a string"
    else:
        rng = _range_text(spec)
        if spec.type is int:
            text = "an integer" + rng
        else:
            text = ("a number" if " in " in rng else "a finite number") + rng
    return text


def _has_type(value: Any, typ: type) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return typ is bool
    if typ is int:
        return isinstance(value, (int, np.integer))
    if typ is float:
        return isinstance(value, (int, float, np.integer, np.floating))
    return isinstance(value, typ)


def _in_range(value: Any, r: Rule) -> bool:
    if isinstance(value, float) and not math.isfinite(value):
        return False
    return ((r.minimum is None or value >= r.minimum) and (r.maximum is None or value <= r.maximum)
            and (r.above is None or value > r.above) and (r.below is None or value < r.below))


def check_value(value: Any, spec: SettingSpec, where: str) -> Any:
    """``value`` checked against the declaration ``spec`` (and made a float for a float setting).

    Parameters
    ----------
    value
        The value given for the setting.
    spec : SettingSpec
        Its declaration (one of :func:`setting_specs`).
    where : str
        What error messages call it: ``"planner `intervals`"``, or with a file and a section,
        ``"plan.toml: [planner] `intervals`"``.

    Returns
    -------
    object
        ``value`` (a float for a float setting, an int for an int setting).

    Raises
    ------
    InputTypeError
        ``value`` has the wrong type (a number for a string, a string for a number).
    InputError
        ``value`` is out of range or not one of the allowed values (or not true or false for a
        boolean setting); the message echoes it and says what is allowed.
    """
    if value is None and spec.optional:
        return None
    what = allowed_text(spec)
    sep = ";" if spec.rule.allowed is not None else ","
    if not _has_type(value, spec.type):
        # a boolean's allowed values are true and false: another value is not allowed rather than
        # of the wrong type (as `jit = "yes"` has always been reported)
        err = InputError if spec.type is bool else InputTypeError
        raise err(f"{where} must be {what}{sep} got {describe(value)}")
    converted = spec.type(value)
    if (spec.rule.allowed is not None and converted not in spec.rule.allowed) or not _in_range(converted, spec.rule):
        raise InputError(f"{where} must be {what}{sep} got {echo(value)}")
    return converted


def check_settings(obj: Any, label: str) -> None:
    """Check every field of the settings dataclass instance ``obj`` against its declaration.

    Parameters
    ----------
    obj
        An instance of a dataclass declared with :func:`setting` fields.
    label : str
        What error messages call ``obj``, followed by the field's name in backquotes:
        ``"planner"`` gives ``planner `intervals` must be an integer >= 2, got 1`` and
        ``"plan.toml: [planner]"`` gives ``plan.toml: [planner] `intervals` must be ...``.

    Raises
    ------
    InputTypeError, InputError
        As :func:`check_value`, for the first field that breaks its rule.
    """
    for spec in setting_specs(type(obj)):
        check_value(getattr(obj, spec.name), spec, f"{label} `{spec.name}`")


class Settings:
    """Base of the settings dataclasses: :meth:`validate` checks every field by its declaration.

    A subclass names itself in error messages by ``LABEL`` and overrides :meth:`validate`
    (calling this one first) for the checks that involve more than one field.
    """

    LABEL = "settings"

    def validate(self, label: str | None = None) -> None:
        """Check every field against its declaration (:func:`check_settings`).

        Parameters
        ----------
        label : str, optional
            What error messages call these settings, followed by the field's name; ``LABEL``
            by default (``"planner"``), ``"FILE: [section]"`` when they were read from a file.

        Raises
        ------
        InputTypeError, InputError
            A field has the wrong type or a value it does not allow.
        """
        check_settings(self, self.LABEL if label is None else label)
