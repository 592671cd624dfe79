"""The overrides of a sweep (`wmr sweep --set KEY=V1,V2`): TOML literals split and parsed, key paths
checked, and applied to a copy of a scenario file's dictionary."""
from __future__ import annotations

import copy
import re
import tomllib
from typing import Any, Iterable

from ..errors import InputError, InputTypeError, describe
from ..scenarios.schema import UnknownKeyError

__all__ = ["split_values", "parse_value", "parse_set", "key_parts", "apply_overrides", "value_text",
           "toml_literal"]

_KEY_PART = re.compile(r"[A-Za-z0-9_-]+")
# a value that is not a TOML literal but looks like a plain word or file name is taken as a string
_BARE_WORD = re.compile(r"[A-Za-z0-9_.+\-/~:]+")


def split_values(text: str) -> list[str]:
    """Split a list of TOML literals on the commas that are not inside brackets, braces or quotes.

    Parameters
    ----------
    text : str
        For example ``'0.1, [1, 2], {poly = [0, 1]}, "a,b"'``.

    Returns
    -------
    list of str
        The pieces, stripped (``['0.1', '[1, 2]', '{poly = [0, 1]}', '"a,b"']``).

    Raises
    ------
    InputError
        On an unclosed or unbalanced bracket, brace or quote.
    """
    pieces, depth, quote, start, k = [], [], None, 0, 0
    closing = {"]": "[", "}": "{"}
    while k < len(text):
        c = text[k]
        if quote is not None:
            if quote == '"' and c == "\\":
                k += 2  # an escaped character inside a basic string
                continue
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth.append(c)
        elif c in "]}":
            if not depth or depth.pop() != closing[c]:
                raise InputError(f"unbalanced {c!r} at character {k + 1} of {text!r}")
        elif c == "," and not depth:
            pieces.append(text[start:k].strip())
            start = k + 1
        k += 1
    if quote is not None:
        raise InputError(f"unclosed quote {quote} in {text!r}")
    if depth:
        raise InputError(f"unclosed {depth[-1]!r} in {text!r}")
    pieces.append(text[start:].strip())
    return pieces


def parse_value(text: str) -> Any:
    """One value of a ``--set`` list: a TOML literal, or a plain word taken as a string.

    ``0.05`` is a float, ``3`` an int, ``true`` a bool, ``"x"`` a string,
    ``[1, 2]`` an array, ``{poly = [0, 1]}`` an inline table; a word made of
    letters, digits and ``._-/+:~``, with a letter or ``/`` in it, that is not a
    literal (``coordinated``, ``a.npz``, ``dem/100x100.npz``) is the string itself.

    Raises
    ------
    InputError
        If the text is empty or neither a literal nor a plain word.
    """
    if not text:
        raise InputError("empty value (two commas in a row, or a trailing comma?)")
    if "\n" in text or "\r" in text:
        raise InputError(f"value {text!r} spans several lines")
    try:
        doc = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError as exc:
        if _BARE_WORD.fullmatch(text) and re.search(r"[A-Za-z/]", text):
            return text
        raise InputError(f"value {text!r} is not a TOML literal ({exc}); quote strings that are not "
                         f"plain words, e.g. '\"a b\"'") from None
    if set(doc) != {"v"}:  # e.g. a comment or a second assignment smuggled into the value
        raise InputError(f"value {text!r} is not a single TOML literal")
    return doc["v"]


def parse_set(spec: str) -> tuple[str, list]:
    """Parse one ``--set KEY=V1,V2,...``.

    Parameters
    ----------
    spec : str
        A dotted key path of the scenario file (``vehicle.r1``,
        ``inputs.theta2_dot``, ``terrain``), ``=``, and a comma-separated
        list of values (see :func:`split_values`, :func:`parse_value`).

    Returns
    -------
    key : str
    values : list
        At least one value.

    Raises
    ------
    InputError
        Naming the ``--set`` argument and what is wrong with it.
    """
    if not isinstance(spec, str):
        raise InputTypeError(f"--set must be a string KEY=V1,V2,..., got {describe(spec)}")
    if "=" not in spec:
        raise InputError(f"--set {spec!r}: expected KEY=V1,V2,... (e.g. vehicle.r1=0.03,0.05)")
    key, _, text = spec.partition("=")
    key = key.strip()
    try:
        key_parts(key)
        values = [parse_value(v) for v in split_values(text)]
    except InputError as exc:
        raise InputError(f"--set {spec!r}: {exc}") from None
    return key, values


def key_parts(key: str) -> tuple[str, ...]:
    parts = tuple(key.split("."))
    if not key or not all(_KEY_PART.fullmatch(p) for p in parts):
        raise InputError(f"key {key!r} must be a dotted path of names (letters, digits, _ and -), "
                         f"e.g. vehicle.r1")
    return parts


def apply_overrides(data: dict, overrides: Iterable[tuple[str, Any]], source: str = "scenario") -> dict:
    """A deep copy of a scenario dictionary with ``key.path = value`` overrides applied.

    Missing tables on the way are created (so ``simulation.t_end`` works in a
    file without ``[simulation]``); a key on the way that is not a table is an
    :class:`~wmr_casadi.scenario.UnknownKeyError` (the path does not exist in any scenario).
    """
    out = copy.deepcopy(data)
    for key, value in overrides:
        parts = key_parts(key)
        node = out
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise UnknownKeyError(f"{source}: cannot set `{key}`: `{'.'.join(parts[:depth + 1])}` is "
                                 f"{describe(node)}, not a table")
        node[parts[-1]] = copy.deepcopy(value)
    return out


def value_text(value: Any) -> str:
    """A value as written in the table: strings bare, the rest as TOML."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_literal(v)}" for k, v in value.items()) + "}"
    return str(value)


def toml_literal(value: Any) -> str:
    """``value`` as a TOML literal: strings quoted and escaped, everything else as :func:`value_text`."""
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"' if isinstance(value, str) else value_text(value)
