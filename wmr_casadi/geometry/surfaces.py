"""Parametrised surfaces as CasADi expression graphs.

A :class:`Surface` is built from a parametrisation ``X(u, v)`` alone.  The
point, the orthonormal contact frame, the metric ``J``, the curvature form
``K`` and the torsion form ``T`` all follow from it by automatic
differentiation (physics-notes section 1), in the general form that does not
need ``Xu . Xv = 0``:

    e1 = Xu/|Xu|,  n = Xu x Xv/|Xu x Xv|,  e2 = n x e1,  E = [e1 e2]
    J  = E^T [Xu Xv]                (2x2, upper triangular)
    K  = E^T [n_u n_v] J^-1         (symmetric; I/R on a sphere of radius R)
    T  = e2^T [e1_u e1_v] J^-1      (1x2)

The paper's printed ``K`` and ``T`` are dimensionally wrong and are not used.
"""
from __future__ import annotations

from typing import Callable

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError, describe, echo

__all__ = ["Surface", "Torus", "geometry_expressions"]

Param = Callable[[ca.SX, ca.SX], ca.SX]


def geometry_expressions(X: ca.SX, q: ca.SX) -> dict:
    """Differential geometry of ``X(q)`` as expressions of ``q = (u, v)``.

    Parameters
    ----------
    X : casadi.SX, shape (3, 1)
        The point as an expression of ``q``.
    q : casadi.SX, shape (2, 1)
        The symbolic surface coordinates.

    Returns
    -------
    dict
        ``X`` (3,), ``F`` (3, 3) = [e1 e2 n], ``J`` (2, 2), ``K`` (2, 2),
        ``T`` (1, 2).
    """
    Xq = ca.jacobian(X, q)
    Xu, Xv = Xq[:, 0], Xq[:, 1]
    N = ca.cross(Xu, Xv)
    n = N / ca.norm_2(N)
    e1 = Xu / ca.norm_2(Xu)
    e2 = ca.cross(n, e1)
    E = ca.horzcat(e1, e2)
    J = ca.mtimes(E.T, Xq)
    Jinv = ca.inv(J)
    K = ca.mtimes([E.T, ca.jacobian(n, q), Jinv])
    K = 0.5 * (K + K.T)  # symmetric in exact arithmetic; remove round-off asymmetry
    T = ca.mtimes([e2.T, ca.jacobian(e1, q), Jinv])
    return {"X": X, "F": ca.horzcat(e1, e2, n), "J": J, "K": K, "T": T}


class Surface:
    """A surface ``X(u, v)`` with its contact geometry as CasADi Functions.

    Parameters
    ----------
    param : callable
        ``param(u, v)`` returns the point, a CasADi expression of shape (3, 1)
        built from the SX scalars ``u`` and ``v``.
    name : str
        Name of the generated CasADi Functions.

    Attributes
    ----------
    geometry : casadi.Function
        ``geometry(q) -> (X, F, J, K, T)`` with ``q`` (2,), ``X`` (3,),
        ``F`` (3, 3) the frame [e1 e2 n], ``J`` (2, 2), ``K`` (2, 2),
        ``T`` (1, 2).  Call it on SX or MX symbols to embed the same graph in
        a larger model.
    point : casadi.Function
        ``point(q) -> X``.
    """

    def __init__(self, param: Param, name: str = "surface"):
        if not callable(param):
            raise InputTypeError(f"`param` must be callable as param(u, v), got {describe(param)}")
        u, v = ca.SX.sym("u"), ca.SX.sym("v")
        q = ca.vertcat(u, v)
        X = ca.vec(ca.SX(param(u, v)))
        if X.shape != (3, 1):
            raise InputError(f"`param(u, v)` must return 3 components, got shape {X.shape}")
        g = self._geometry(X, q)
        self.name = name
        self.point = ca.Function(f"{name}_point", [q], [X], ["q"], ["X"])
        self.geometry = ca.Function(
            f"{name}_geometry", [q], [g["X"], g["F"], g["J"], g["K"], g["T"]],
            ["q"], ["X", "F", "J", "K", "T"])

    def _geometry(self, X: ca.SX, q: ca.SX) -> dict:
        """Geometry expressions of ``X(q)``; subclasses may supply the derivatives another way."""
        return geometry_expressions(X, q)

    def evaluate(self, u: float, v: float) -> dict:
        """Numerical geometry at ``(u, v)``: dict of numpy arrays X, F, J, K, T."""
        out = self.geometry(ca.vertcat(u, v))
        return {k: np.array(val) for k, val in zip(["X", "F", "J", "K", "T"], out)}


class Torus(Surface):
    """Toroidal wheel, paper eq. 3, in the wheel frame {w} (axle = x axis).

    ``X(u, v) = (r1 cos u, cos v (r2 + r1 sin u), sin v (r2 + r1 sin u))``.
    At ``u = pi/2, v = 3 pi/2`` the point is the bottom of an upright wheel,
    ``(0, 0, -(r1 + r2))``.

    Parameters
    ----------
    r1 : float
        Tube radius (m), ``r1 > 0``.
    r2 : float
        Distance from the axle to the tube centre (m), ``r2 > r1``.
    """

    def __init__(self, r1: float, r2: float):
        for key, val in (("r1", r1), ("r2", r2)):
            if not isinstance(val, (int, float, np.integer, np.floating)) or isinstance(val, bool):
                raise InputTypeError(f"torus `{key}` must be a number, got {describe(val)}")
            if not np.isfinite(val):
                raise InputError(f"torus `{key}` must be finite, got {echo(val)}")
        if r1 <= 0:
            raise InputError(f"torus `r1` must be > 0 (tube radius), got {echo(r1)}")
        if r2 <= r1:
            raise InputError(f"torus `r2` must be > r1 = {echo(r1)} (else the torus self-intersects), got {echo(r2)}")
        self.r1, self.r2 = float(r1), float(r2)

        def param(u, v):
            rho = self.r2 + self.r1 * ca.sin(u)
            return ca.vertcat(self.r1 * ca.cos(u), ca.cos(v) * rho, ca.sin(v) * rho)

        super().__init__(param, name="torus")

    def _geometry(self, X: ca.SX, q: ca.SX) -> dict:
        """Closed forms (physics-notes section 1 worked out for eq. 3); AD of the general
        formulas gives the same numbers with about five times the operations.

        With ``rho = r2 + r1 sin u``: ``e1 = Xu / r1``, ``n = (cos u, sin u cos v,
        sin u sin v)``, ``e2 = (0, -sin v, cos v)``, ``J = diag(r1, rho)``,
        ``K = diag(1 / r1, sin u / rho)``, ``T = (0, cos u / rho)``.
        """
        su, cu, sv, cv = ca.sin(q[0]), ca.cos(q[0]), ca.sin(q[1]), ca.cos(q[1])
        rho = self.r2 + self.r1 * su
        Xc = ca.vertcat(self.r1 * cu, cv * rho, sv * rho)
        F = ca.horzcat(ca.vertcat(-su, cu * cv, cu * sv), ca.vertcat(0, -sv, cv), ca.vertcat(cu, su * cv, su * sv))
        J = ca.densify(ca.diag(ca.vertcat(self.r1, rho)))  # dense, as geometry_expressions gives them
        K = ca.densify(ca.diag(ca.vertcat(1.0 / self.r1, su / rho)))
        T = ca.horzcat(0, cu / rho)
        return {"X": Xc, "F": F, "J": J, "K": K, "T": T}

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p`` (..., 3) in {w} from the torus (closed form)."""
        p = np.asarray(p, dtype=float)
        rho = np.hypot(p[..., 1], p[..., 2])
        return np.hypot(rho - self.r2, p[..., 0]) - self.r1

    def normal(self, p: np.ndarray) -> np.ndarray:
        """Outward unit normal at points ``p`` (..., 3) in {w} on (or near) the torus."""
        p = np.asarray(p, dtype=float)
        rho = np.hypot(p[..., 1], p[..., 2])
        centre = np.stack([np.zeros_like(rho), self.r2 * p[..., 1] / rho, self.r2 * p[..., 2] / rho], -1)
        d = p - centre
        return d / np.linalg.norm(d, axis=-1, keepdims=True)
