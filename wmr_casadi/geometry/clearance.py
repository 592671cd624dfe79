"""Clearance of a torus wheel above a terrain, and the wheel's other candidate contacts.

For a wheel pose ``(R, c)`` (rotation of {w} in the world, centre) the torus point
``(u, v)`` sits at ``X = c + R X_w(u, v)``; its vertical clearance is

    g(u, v) = X_z - h(X_x, X_y).

At an interior local minimum of ``g`` with ``g = 0`` the two surfaces are tangent (there the
torus normal and the terrain normal are opposite), so the minima of ``g`` over the part of
the torus that faces the ground are the places where the wheel can touch: the current
contact, and candidates for a second one.  ``g`` is not convex over ``(u, v)``: a coarse
grid finds its basins, Newton on the CasADi graph (gradient and Hessian by AD) finds the
minima.  Only the outer half of the tube, ``0 <= u <= pi``, is searched: a point of the
inner half lies straight above a point of the outer half on the same meridian plane when
the wheel is near upright, so its vertical clearance is never the smaller one there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .contact import ContactModel
from .surfaces import Torus
from .terrain import JetTerrain, Terrain

__all__ = ["Clearance", "Candidate", "SpanBounds", "torus_points", "local_minima", "contact_for_pose",
           "ground_height"]


def torus_points(r1, r2, u, v):
    """Torus points ``X_w(u, v)`` and outward normals in {w}, closed form (paper eq. 3).

    Parameters
    ----------
    r1, r2 : float
    u, v : ndarray, same shape S

    Returns
    -------
    X, n : ndarray, shape S + (3,)
    """
    su, cu, sv, cv = np.sin(u), np.cos(u), np.sin(v), np.cos(v)
    rho = r2 + r1 * su
    X = np.stack([r1 * cu, cv * rho, sv * rho], -1)
    n = np.stack([cu, su * cv, su * sv], -1)
    return X, n


def local_minima(G: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Discrete local minima of ``G`` (..., nu, nv) over the last two axes.

    A point is a minimum if it is ``valid`` and not larger than any valid neighbour of
    its 3 x 3 block (points on the edges have fewer neighbours).

    Returns
    -------
    ndarray of bool, shape of ``G``
    """
    big = np.where(valid, G, np.inf)
    pad = np.pad(big, [(0, 0)] * (G.ndim - 2) + [(1, 1), (1, 1)], constant_values=np.inf)
    is_min = valid.copy()
    nu, nv = G.shape[-2:]
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            if du or dv:
                is_min &= big <= pad[..., 1 + du:1 + du + nu, 1 + dv:1 + dv + nv]
    return is_min


@dataclass
class Candidate:
    """A local minimum of a wheel's clearance: torus coordinates, clearance (m), ground point."""

    uv: np.ndarray
    clearance: float
    point: np.ndarray


class Clearance:
    """Vertical clearance of one torus above a terrain, as CasADi Functions, and its minima.

    Parameters
    ----------
    wheel : Torus
    terrain : Terrain
    nu, nv : int
        Coarse grid over ``u`` in [0, pi] and ``v`` over the lower half of the wheel, for the
        search of minima.

    Attributes
    ----------
    newton : casadi.Function
        ``newton(uv (2,), R (3, 3), c (3,)) -> (g, grad (2,), hess (2, 2), X (3,), n_z)``:
        the clearance, its derivatives in ``(u, v)``, the world point and the world
        ``z`` of the torus's outward normal there.
    """

    def __init__(self, wheel: Torus, terrain: Terrain, nu: int = 13, nv: int = 49):
        self.wheel, self.terrain = wheel, terrain
        self.nu, self.nv = nu, nv
        self.apart = 1e-4
        self._newton = None
        self._maps: dict = {}
        self.u_grid = np.linspace(0.0, np.pi, nu)
        #: offsets of the v grid from the wheel's lowest direction: the half of the wheel below its centre
        self.v_offsets = np.linspace(-0.5 * np.pi, 0.5 * np.pi, nv)

    @property
    def newton(self) -> ca.Function:
        """The clearance graph (built when first needed: the coarse grid alone is numpy)."""
        if self._newton is None:
            uv, c = ca.SX.sym("uv", 2), ca.SX.sym("c", 3)
            R = ca.SX.sym("R", 3, 3)
            X = c + ca.mtimes(R, self.wheel.point(uv))
            g = X[2] - self.terrain.point(X[0:2])[2]
            H, grad = ca.hessian(g, uv)
            nz = ca.mtimes(R[2, :], ca.vertcat(ca.cos(uv[0]), ca.sin(uv[0]) * ca.cos(uv[1]),
                                               ca.sin(uv[0]) * ca.sin(uv[1])))
            self._newton = ca.Function("clearance_newton", [uv, R, c], [g, grad, H, X, nz],
                                       ["uv", "R", "c"], ["g", "grad", "hess", "X", "nz"])
        return self._newton

    def grid(self, R: np.ndarray, c: np.ndarray, skip=None):
        """Clearance on the coarse grid for poses ``R`` (M, 3, 3), ``c`` (M, 3).

        The grid is ``u`` in [0, pi] by ``v`` over the half of the wheel below its centre (centred
        on the wheel's lowest direction, ``v_low``).

        Parameters
        ----------
        skip : callable, optional
            ``skip(X (M, nu, nv, 3)) -> bool (M, nu, nv)``: points known not to be near the
            ground (a height bound of the terrain); their clearance is not evaluated (``inf``).

        Returns
        -------
        G : ndarray, shape (M, nu, nv)
            Vertical clearance (m); ``inf`` outside the terrain's domain or where skipped.
        down : ndarray of bool, shape (M, nu, nv)
            Where the torus's outward normal points down (the ground-facing part).
        U, V : ndarray, shape (M, nu, nv)
            The grid's torus coordinates.
        """
        d = -R[:, 2, :]                                  # world down in each wheel frame
        v_low = np.arctan2(d[:, 2], d[:, 1])
        U = np.broadcast_to(self.u_grid[None, :, None], (len(R), self.nu, self.nv))
        V = np.broadcast_to(v_low[:, None, None] + self.v_offsets[None, None, :], U.shape)
        G, down = self._at(R, c, U, V, skip)
        return G, down, U, V

    def _at(self, R, c, U, V, skip=None):
        """Clearance ``G`` and ground-facing mask at the torus points ``(U, V)`` (M, a, b) of poses ``R``, ``c``."""
        Xw, nw = torus_points(self.wheel.r1, self.wheel.r2, U, V)
        X = np.einsum("mij,muvj->muvi", R, Xw) + c[:, None, None, :]
        nz = np.einsum("mj,muvj->muv", R[:, 2, :], nw)
        use = self.terrain.contains(X[..., 0], X[..., 1])
        if skip is not None:
            use &= ~skip(X)
        G = np.full(X.shape[:-1], np.inf)
        if use.any():
            G[use] = X[..., 2][use] - ground_height(self.terrain, X[..., 0][use], X[..., 1][use])
        return G, nz < 0

    def softness(self, R, c, uv):
        """The contact's smallest relative curvature and the directions of the clearance's Hessian there.

        With ``M = diag(r1, r2 + r1 sin u)`` (the torus's metric), ``M^-1 H M^-1`` of the clearance's Hessian
        ``H`` at the contact is its curvature relative to the ground (1/m; ``K1 + K*`` for a wheel near upright):
        where its smallest eigenvalue is small the ground nearly conforms to the wheel in that direction.

        Parameters
        ----------
        R : ndarray, shape (M, 3, 3)
        c : ndarray, shape (M, 3)
        uv : ndarray, shape (M, 2)
            The contacts' torus coordinates.

        Returns
        -------
        kappa : ndarray, shape (M,)
            Smallest eigenvalue (1/m).
        soft, stiff : ndarray, shape (M, 2)
            Steps in ``(u, v)`` of one metre on the torus along the soft and the stiff direction.
        """
        n = len(R)
        key = ("newton_map", n)
        if key not in self._maps:
            self._maps = {key: self.newton.map(n)}      # one size at a time: the chunks of a run share it
        out = self._maps[key](uv.T, np.concatenate(list(R), axis=1), c.T)
        H = np.array(out[2]).reshape(2, n, 2).transpose(1, 0, 2)
        minv = np.stack([np.full(n, 1.0 / self.wheel.r1), 1.0 / (self.wheel.r2 + self.wheel.r1 * np.sin(uv[:, 0]))], -1)
        A = minv[:, :, None] * H * minv[:, None, :]
        w, E = np.linalg.eigh(A)
        return w[:, 0], minv * E[:, :, 0], minv * E[:, :, 1]

    def band(self, R, c, uv, soft, stiff, half_length: float = 0.12, ds: float = 0.003,
             half_width: float = 0.015, dt: float = 0.005, below: float = 0.03) -> list:
        """Starts for Newton at the discrete minima of the clearance on a fine band around each contact.

        Where the ground nearly conforms to the wheel, a second minimum of the clearance forms a few
        centimetres from the contact along its soft direction, in a basin too shallow and too close for
        the coarse grid to separate from the contact (it crosses zero shortly before ``K1 + K*`` becomes
        singular).  The band is ``2 half_length`` (m on the torus) along ``soft`` by ``2 half_width``
        along ``stiff`` around the contact, sampled every ``ds`` by ``dt``; the contact's own grid points
        and the band's ends are left out.

        Parameters
        ----------
        R : ndarray, shape (M, 3, 3)
        c : ndarray, shape (M, 3)
        uv : ndarray, shape (M, 2)
        soft, stiff : ndarray, shape (M, 2)
            From :meth:`softness`.
        below : float
            Only minima with a clearance below this (m).

        Returns
        -------
        list of ndarray
            Per pose, the starts ``(k, 2)`` in torus coordinates (possibly none).
        """
        s = np.arange(-half_length, half_length + 0.5 * ds, ds)
        t = np.arange(-half_width, half_width + 0.5 * dt, dt)
        U = uv[:, 0, None, None] + s[None, None, :] * soft[:, 0, None, None] + t[None, :, None] * stiff[:, 0, None, None]
        V = uv[:, 1, None, None] + s[None, None, :] * soft[:, 1, None, None] + t[None, :, None] * stiff[:, 1, None, None]
        G, down = self._at(R, c, U, V)
        # the contact's own points and the band's ends compare with their neighbours but are no starts
        keep = (np.abs(s)[None, :] > 1.5 * ds) | (np.abs(t)[:, None] > 1.5 * dt)
        keep[:, [0, -1]] = False
        mins = local_minima(G, down) & keep[None] & (G < below)
        return [np.stack([U[m][mins[m]], V[m][mins[m]]], -1) for m in range(len(R))]

    def minimise(self, uv0, R, c, iterations: int = 30, tol: float = 1e-13):
        """Newton on the clearance from ``uv0`` for one pose: a local minimum, or None.

        Steps are limited to 0.2 rad; where the Hessian is not positive definite the step
        follows the gradient.  None if it does not converge, leaves ``0 <= u <= pi`` by more
        than a step, reaches a point whose normal does not point down, or leaves the map.
        """
        uv = np.array(uv0, float)
        R, c = np.asarray(R, float), np.asarray(c, float)
        for _ in range(iterations):
            g, grad, H, X, nz = self.newton(uv, R, c)
            grad, H = np.array(grad).ravel(), np.array(H)
            if not np.all(np.isfinite(grad)):
                return None
            try:
                w = np.linalg.eigvalsh(H)
                step = -np.linalg.solve(H, grad) if w[0] > 0 else -grad / max(abs(w[-1]), 1e-3 * self.wheel.r1)
            except np.linalg.LinAlgError:
                step = -grad / self.wheel.r1
            n = np.linalg.norm(step)
            if n > 0.2:
                step *= 0.2 / n
            uv = uv + step
            if not -0.2 <= uv[0] <= np.pi + 0.2:
                return None
            if n < tol:
                break
        else:
            return None
        g, grad, H, X, nz = self.newton(uv, R, c)
        X = np.array(X).ravel()
        if float(nz) >= 0 or not self.terrain.contains(X[0], X[1]):
            return None
        if np.linalg.eigvalsh(np.array(H))[0] <= 0:
            return None
        uv[1] = uv[1] % (2 * np.pi)
        return Candidate(uv, float(g), X)

    def candidates(self, R, c, uv_contact, starts=None, apart: float = 1e-4):
        """Local minima of the clearance other than the current contact, for one pose.

        Parameters
        ----------
        R : ndarray, shape (3, 3)
        c : ndarray, shape (3,)
        uv_contact : ndarray, shape (2,)
            Torus coordinates of the current contact.
        starts : ndarray, shape (k, 2), optional
            Torus coordinates to start Newton from; by default every ground-facing local
            minimum of the coarse grid (:meth:`grid`, :func:`local_minima`).
        apart : float
            A minimum closer than this (m, on the torus) to the current contact is that contact.

        Returns
        -------
        list of Candidate
        """
        if starts is None:
            G, down, U, V = (a[0] for a in self.grid(np.asarray(R)[None], np.asarray(c)[None]))
            m = local_minima(G, down)
            starts = np.stack([U[m], V[m]], -1)
        out: list = []
        Xc, _ = torus_points(self.wheel.r1, self.wheel.r2, *np.asarray(uv_contact, float))
        for uv0 in starts:
            cand = self.minimise(uv0, R, c)
            if cand is None:
                continue
            Xk, _ = torus_points(self.wheel.r1, self.wheel.r2, *cand.uv)
            if np.linalg.norm(Xk - Xc) < apart:
                continue
            if any(np.linalg.norm(Xk - torus_points(self.wheel.r1, self.wheel.r2, *o.uv)[0]) < apart for o in out):
                continue
            out.append(cand)
        return out

    def deepest(self, R, c, uv_contact, refine_below: float = 0.03):
        """The point of the torus deepest below the ground other than its contact, for one pose, or None.

        Newton (:meth:`candidates`) starts only from the coarse grid's minima that are lower than
        ``refine_below`` (m) and are not the grid points next to the current contact (unless those are
        below the ground), so a wheel on ground less curved than itself costs one numpy evaluation of
        the grid.

        Parameters
        ----------
        R : ndarray, shape (3, 3)
        c : ndarray, shape (3,)
        uv_contact : ndarray, shape (2,)

        Returns
        -------
        Candidate or None
            The local minimum of the clearance with the most negative clearance; None if none is below 0.
        """
        G, down, U, V = (a[0] for a in self.grid(np.asarray(R)[None], np.asarray(c)[None]))
        du = np.abs(U - uv_contact[0])
        dv = np.abs((V - uv_contact[1] + np.pi) % (2 * np.pi) - np.pi)
        # the grid minima next to the contact are the contact itself, unless they are below the ground (the
        # contact is then not a minimum of the clearance: a saddle, with the ground more curved than the wheel)
        near = (du <= np.pi / (self.nu - 1)) & (dv <= np.pi / (self.nv - 1)) & (G >= 0)
        m = local_minima(G, down) & (G < refine_below) & ~near
        if not m.any():
            return None
        below = [cd for cd in self.candidates(R, c, uv_contact, np.stack([U[m], V[m]], -1)) if cd.clearance < 0]
        return min(below, key=lambda cd: cd.clearance, default=None)


def contact_for_pose(contact: ContactModel, R: np.ndarray, uv: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Contact coordinates ``(u, v, ug, vg, psi)`` of a wheel with rotation ``R`` touching at torus point ``uv``.

    The ground point is the world point's ``(x, y)``; ``psi`` solves ``R12(psi) = F2^T R F1``
    (physics-notes section 2), read from its first row ``(cos psi, -sin psi)``.

    Parameters
    ----------
    contact : ContactModel
    R : ndarray, shape (3, 3)
        The wheel's rotation (unchanged by the transfer).
    uv : ndarray, shape (2,)
        The new contact on the torus.
    point : ndarray, shape (3,)
        Its world position (on the terrain to the located clearance).

    Returns
    -------
    ndarray, shape (5,)
    """
    F1 = np.array(contact.wheel.geometry(ca.DM(uv))[1])
    F2 = np.array(contact.ground.geometry(ca.DM(point[:2]))[1])
    M = F2.T @ R @ F1
    psi = math.atan2(-M[0, 1], M[0, 0])
    return np.array([uv[0], uv[1], point[0], point[1], psi])


class SpanBounds:
    """Upper bounds of a spline terrain's height and concave curvature on each knot span.

    From the span polynomials ``h = sum P[a, b] s^a t^b`` (``s, t`` in [0, 1] on a span, see
    :meth:`~wmr_casadi.geometry.dem.DEMTerrain.span_table`): a polynomial is at most its
    constant term plus its positive other coefficients there, so

    * ``hmax`` bounds the height on the span;
    * ``kmax`` bounds the largest eigenvalue of the height's Hessian (Gershgorin, with bounds of
      ``h_xx``, ``h_yy`` and ``|h_xy|``): where it is below the wheel's own curvature the
      ground is nowhere more concave than the wheel.

    Parameters
    ----------
    terrain : DEMTerrain
    """

    def __init__(self, terrain):
        d = terrain.span_arrays()
        tab = d["table"]
        n = tab.shape[1] - 4
        k = int(round(math.sqrt(n))) - 1
        P = tab[:, :n].reshape(-1, k + 1, k + 1)          # P[span, b, a]
        ix, iy = tab[:, n + 1], tab[:, n + 3]

        def upper(C):   # C[span, b, a]: coefficients of a polynomial in s^a t^b
            pos = np.clip(C, 0.0, None)
            return C[:, 0, 0] + pos.sum(axis=(1, 2)) - pos[:, 0, 0]

        def shift(C, da, db):   # coefficients of d^(da + db) / ds^da dt^db
            out = C.copy()
            for _ in range(da):
                out = out[:, :, 1:] * np.arange(1, out.shape[2])[None, None, :]
            for _ in range(db):
                out = out[:, 1:, :] * np.arange(1, out.shape[1])[None, :, None]
            return out

        hxx = ix ** 2 * upper(shift(P, 2, 0))
        hyy = iy ** 2 * upper(shift(P, 0, 2))
        hxy = ix * iy * np.abs(shift(P, 1, 1)).sum(axis=(1, 2))
        self.nx, self.ny = d["nx"], d["ny"]
        self.hmax = upper(P).reshape(self.nx, self.ny)
        self.kmax = (np.maximum(hxx, hyy) + hxy).reshape(self.nx, self.ny)
        self._d = d

    def _index(self, v, axis: int) -> np.ndarray:
        return span_index(self._d, v, axis)

    def footprint(self, centre: np.ndarray, radius: float):
        """``(hmax, kmax)`` over the spans within ``radius`` of ``centre`` (M, 3) horizontally, each (M,)."""
        c = np.atleast_2d(centre)
        i0, i1 = self._index(c[:, 0] - radius, 0), self._index(c[:, 0] + radius, 0)
        j0, j1 = self._index(c[:, 1] - radius, 1), self._index(c[:, 1] + radius, 1)
        h = np.empty(len(c))
        kk = np.empty(len(c))
        for m in range(len(c)):
            h[m] = self.hmax[i0[m]:i1[m] + 1, j0[m]:j1[m] + 1].max()
            kk[m] = self.kmax[i0[m]:i1[m] + 1, j0[m]:j1[m] + 1].max()
        return h, kk


def span_index(d: dict, v, axis: int) -> np.ndarray:
    """Span numbers along ``axis`` (0: x, 1: y) of the coordinates ``v``, by the rule of
    :meth:`~wmr_casadi.geometry.dem.DEMTerrain.span_arrays` ``d`` (clamped to the grid)."""
    if d["uniform"]:
        i = np.floor((np.asarray(v) - d["origin"][axis]) / d["step"][axis]).astype(int) - d["off"]
    else:
        i = np.searchsorted(d["knots"][axis], v, side="right") - 1
    return np.clip(i, 0, (d["nx"], d["ny"])[axis] - 1)


def ground_height(terrain: Terrain, x, y, chunk: int = 200_000) -> np.ndarray:
    """Heights ``h(x, y)`` at arrays of points inside the domain: on a spline terrain from its span
    polynomials in numpy (Horner's rule; the same spline as ``terrain.height`` to round-off, about
    2.4 times faster than the B-spline's own evaluation for 2e5 points), elsewhere ``terrain.height``.

    Parameters
    ----------
    terrain : Terrain
    x, y : ndarray, same shape
        Points inside ``terrain.domain`` (outside, a spline's nearest span is extended).
    chunk : int
        Points per block (each needs its span's row of the table).

    Returns
    -------
    ndarray, shape of ``x``
    """
    if not isinstance(terrain, JetTerrain):
        return terrain.height(x, y)
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    d = terrain.span_arrays()
    tab = d["table"]
    n = tab.shape[1] - 4
    k1 = int(round(math.sqrt(n)))
    fx, fy = x.ravel(), y.ravel()
    out = np.empty(fx.size)
    for a in range(0, fx.size, chunk):
        xs, ys = fx[a:a + chunk], fy[a:a + chunk]
        rows = tab[span_index(d, xs, 0) * d["ny"] + span_index(d, ys, 1)]
        s = (xs - rows[:, n]) * rows[:, n + 1]
        t = (ys - rows[:, n + 2]) * rows[:, n + 3]
        P = rows[:, :n].reshape(-1, k1, k1)            # P[point, b, a]: h = sum P[b, a] s^a t^b
        hb = P[:, :, -1]
        for p in range(k1 - 2, -1, -1):
            hb = hb * s[:, None] + P[:, :, p]
        h = hb[:, -1]
        for p in range(k1 - 2, -1, -1):
            h = h * t + hb[:, p]
        out[a:a + chunk] = h
    return out.reshape(x.shape)
