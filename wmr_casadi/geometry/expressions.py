"""Terrains from an expression: ``z = f(x, y)`` as a callable, or as text from a scenario file.

Text is parsed by :mod:`ast` and evaluated on a whitelist (numbers, ``x``, ``y``, ``pi``,
``e``, arithmetic and common functions), never by ``eval``: a scenario file cannot run code.
"""
from __future__ import annotations

import ast
import math
from typing import Callable

import casadi as ca

from ..errors import InputError, InputTypeError, describe
from .terrain import INF, Terrain

__all__ = ["ExpressionTerrain"]


# Whitelist for terrain expressions read from scenario files (no eval of arbitrary code).
_FUNCS = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "log": ca.log,
          "sqrt": ca.sqrt, "tanh": ca.tanh, "sinh": ca.sinh, "cosh": ca.cosh, "atan": ca.atan,
          "atan2": ca.atan2, "abs": ca.fabs, "fmin": ca.fmin, "fmax": ca.fmax}
_NARGS = {"atan2": 2, "fmin": 2, "fmax": 2}
_CONSTS = {"pi": math.pi, "e": math.e}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a ** b}


def _compile_expression(text: str, name: str) -> Callable:
    """``f(x, y)``, the expression ``text`` (the value of the argument ``name``) on CasADi scalars, checked here."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise InputError(f"`{name}` is not a valid expression: {text!r} ({exc.msg})") from None

    def ev(node, env):
        if isinstance(node, ast.Expression):
            return ev(node.body, env)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id in env:
                return env[node.id]
            if node.id in _CONSTS:
                return _CONSTS[node.id]
            raise InputError(f"`{name}`: unknown name {node.id!r} in {text!r}; allowed: x, y, "
                             f"{', '.join(sorted(_CONSTS))}, functions {', '.join(sorted(_FUNCS))}")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            left, right = ev(node.left, env), ev(node.right, env)
            try:
                return _BINOPS[type(node.op)](left, right)
            except (ArithmeticError, ValueError) as exc:
                raise InputError(f"`{name}`: {ast.unparse(node)!r} in {text!r} cannot be evaluated "
                                 f"({exc})") from None
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            val = ev(node.operand, env)
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCS \
                and not node.keywords:
            want = _NARGS.get(node.func.id, 1)
            if len(node.args) != want:
                raise InputError(f"`{name}`: {node.func.id}() takes {want} argument(s), got {len(node.args)} "
                                 f"in {text!r}")
            return _FUNCS[node.func.id](*[ev(a, env) for a in node.args])
        raise InputError(f"`{name}`: {ast.unparse(node)!r} is not allowed in a terrain expression "
                         f"(numbers, x, y, + - * / **, and the functions {', '.join(sorted(_FUNCS))})")

    ev(tree, {"x": ca.SX.sym("x"), "y": ca.SX.sym("y")})  # validate once, eagerly
    return lambda x, y: ev(tree, {"x": x, "y": y})


class ExpressionTerrain(Terrain):
    """Terrain ``z = f(x, y)`` from any CasADi expression (analytic studies, tests).

    Parameters
    ----------
    f : callable or str
        ``f(x, y)`` returning a CasADi expression, or a string such as
        ``"0.1*sin(x)*cos(y)"`` (numbers, x, y, arithmetic and common functions).
    domain : tuple, optional
        ``((xmin, xmax), (ymin, ymax))``; unbounded by default.
    """

    kind = "expression"

    def __init__(self, f, domain=((-INF, INF), (-INF, INF))):
        if isinstance(f, str):
            self.text = f
            f = _compile_expression(f, "z")
        elif not callable(f):
            raise InputTypeError(f"terrain expression must be callable or a string, got {describe(f)}")
        else:
            self.text = None
        super().__init__(f, domain, name="expression")
