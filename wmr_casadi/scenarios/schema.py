"""Scenario files (TOML): a wheel or vehicle, a terrain, inputs, initial state, run settings.

Every key is checked: an unknown key, a missing required key or a value of the
wrong type is an error that names the file, the section and the key, echoes
the value and says what is allowed.  See ``problems/`` for examples.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ..errors import InputError, InputTypeError, WmrError, describe, not_a_file
from ..fields import check_value, setting_specs
from ..models.signals import as_signal

__all__ = ["UnknownKeyError", "Section", "read_toml", "check_sections"]

INF = float("inf")
S = TypeVar("S")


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

    def settings(self, cls: type[S]) -> S:
        """A settings dataclass with every field that this section sets, read by its declaration.

        Every field of ``cls`` (see :mod:`wmr_casadi.fields`) is a key of the section, with its
        type, range and allowed values; a field declared ``not_in_files`` is not.  Keys the
        section does not give keep their defaults, a field without a default is a required key.

        Parameters
        ----------
        cls : type
            A settings dataclass (:class:`~wmr_casadi.fields.Settings`), such as
            :class:`~wmr_casadi.planning.settings.PlannerSettings`.

        Returns
        -------
        object
            An instance of ``cls``, validated (``cls.validate``, which may check more than one
            field at a time) with its messages prefixed by the file and the section.

        Raises
        ------
        InputTypeError, InputError
            A key has the wrong type or a value its field does not allow (the message names the
            file, the section and the key, echoes the value and says what is allowed), or a
            required key is missing.
        """
        values = {}
        for spec in setting_specs(cls):
            if spec.rule.not_in_files is not None:
                continue
            val, given = self._get(spec.name, None, spec.required)
            if given:
                values[spec.name] = check_value(val, spec, self.where(spec.name))
        obj = cls(**values)
        obj.validate(f"{self.source}: [{self.name}]")
        return obj

    def raw(self, key: str, default: Any = None):
        val, _ = self._get(key, default, False)
        return val

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise UnknownKeyError(f"{self.source}: [{self.name}] has unknown key(s) {', '.join(map(repr, extra))}; "
                                  f"allowed: {', '.join(sorted(self.used))}")


def read_toml(path: Path) -> dict:
    if not path.is_file():
        raise not_a_file(path, f"scenario file {str(path)!r}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (TOML) file") from None


def check_sections(data: dict, allowed: tuple, src: str) -> None:
    extra = sorted(set(data) - set(allowed))
    if extra:
        raise UnknownKeyError(f"{src}: unknown section(s) {', '.join(f'[{k}]' for k in extra)}; "
                              f"allowed: {', '.join(f'[{k}]' for k in allowed)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise InputTypeError(f"{src}: `{k}` must be a table [{k}], got {describe(v)}")


