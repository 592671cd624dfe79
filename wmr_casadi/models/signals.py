"""Input signals of time: constant, polynomial or a table interpolated linearly.

A signal is evaluated *inside* the integrator as a CasADi expression of the
DAE's time variable.  Sampling it per output step would make the input
piecewise constant and restart the solver at every sample (about 100x slower,
see casadi-notes).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError, describe, echo

__all__ = ["Signal", "as_signal", "breakpoints"]


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


@dataclass(frozen=True)
class Signal:
    """A scalar function of time.

    Parameters
    ----------
    kind : {'constant', 'poly', 'table'}
        ``'constant'``: ``value[0]``; ``'poly'``: sum of ``value[k] t**k``;
        ``'table'``: linear interpolation of ``value`` over ``t``, held
        constant outside ``[t[0], t[-1]]``.
    value : tuple of float
        Constant, polynomial coefficients (lowest order first) or table values.
    t : tuple of float
        Table times (strictly increasing); empty for the other kinds.
    """

    kind: str
    value: tuple
    t: tuple = ()

    def expr(self, t: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The signal as a CasADi expression of the symbolic time ``t``."""
        if self.kind == "constant":
            return self.value[0] + 0 * t
        if self.kind == "poly":
            out = 0 * t + self.value[-1]
            for c in reversed(self.value[:-1]):  # Horner
                out = out * t + c
            return out
        # Table: piecewise-linear written with if_else-free clamped sums, so it
        # stays a plain SX expression (no call node, expandable, differentiable).
        tt, vv = np.asarray(self.t), np.asarray(self.value)
        out = vv[0] + 0 * t
        for k in range(len(tt) - 1):
            slope = (vv[k + 1] - vv[k]) / (tt[k + 1] - tt[k])
            out = out + slope * (ca.fmin(ca.fmax(t, tt[k]), tt[k + 1]) - tt[k])
        return out

    def __call__(self, t: Any) -> np.ndarray:
        """Evaluate numerically at times ``t`` (array_like)."""
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            return np.full_like(t, self.value[0])
        if self.kind == "poly":
            return np.polynomial.polynomial.polyval(t, self.value)
        return np.interp(t, self.t, self.value)

    def breakpoints(self) -> tuple:
        """Times where the signal has a kink (table knots)."""
        return self.t if self.kind == "table" else ()


def as_signal(spec: Any, name: str = "signal") -> Signal:
    """Make a :class:`Signal` from a number, ``{'poly': [...]}`` or ``{'t': [...], 'value': [...]}``.

    Parameters
    ----------
    spec : float or dict or Signal
        The signal's description (the form used in scenario files).
    name : str
        Name used in error messages (the argument or the file key).

    Raises
    ------
    InputError, InputTypeError
        If the description is not one of the allowed forms.
    """
    allowed = "a number, {poly = [c0, c1, ...]} or {t = [...], value = [...]}"
    if isinstance(spec, Signal):
        return spec
    if _is_number(spec):
        if not np.isfinite(spec):
            raise InputError(f"`{name}` must be finite, got {describe(spec)}")
        return Signal("constant", (float(spec),))
    if not isinstance(spec, dict):
        raise InputTypeError(f"`{name}` must be {allowed}, got {describe(spec)}")
    keys = set(spec)
    if keys == {"poly"}:
        coeffs = _numbers(spec["poly"], f"{name}.poly")
        if len(coeffs) == 0:
            raise InputError(f"`{name}.poly` needs at least one coefficient, got []")
        return Signal("poly", tuple(coeffs))
    if keys == {"t", "value"}:
        tt = _numbers(spec["t"], f"{name}.t")
        vv = _numbers(spec["value"], f"{name}.value")
        if len(tt) != len(vv):
            raise InputError(
                f"`{name}.t` and `{name}.value` must have the same length, got {len(tt)} and {len(vv)}")
        if len(tt) < 2:
            raise InputError(f"`{name}.t` needs at least 2 points, got {len(tt)}")
        if np.any(np.diff(tt) <= 0):
            raise InputError(f"`{name}.t` must be strictly increasing, got {list(tt)}")
        return Signal("table", tuple(vv), tuple(tt))
    raise InputError(f"`{name}` has keys {sorted(keys)}; it must be {allowed}")


def breakpoints(signals: Sequence[Signal]) -> tuple:
    """All kink times of several signals, sorted (see :meth:`Signal.breakpoints`)."""
    return tuple(sorted({b for sig in signals for b in sig.breakpoints()}))


def _numbers(seq: Any, name: str) -> list:
    if not isinstance(seq, (list, tuple, np.ndarray)):
        raise InputTypeError(f"`{name}` must be a list of numbers, got {describe(seq)}")
    out = []
    for k, x in enumerate(seq):
        if not _is_number(x):
            raise InputTypeError(f"`{name}[{k}]` must be a number, got {describe(x)}")
        if not np.isfinite(x):
            raise InputError(f"`{name}[{k}]` must be finite, got {echo(x)}")
        out.append(float(x))
    return out

