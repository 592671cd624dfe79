"""Second contacts in a run's samples: points of a wheel's torus below the ground other than its contact.

The contact-event loop (:mod:`wmr_casadi.simulation.events`) asks two things of the samples: whether
a second contact is possible near the wheels at all (a screen on the terrain's concavity, so that a run
on smooth ground never builds the search), and the first sample where one is below the ground: a local
minimum of a wheel's clearance above the terrain (:class:`~wmr_casadi.geometry.clearance.Clearance`)
other than the current contact.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import casadi as ca
import numpy as np

from ..fields import Settings
from ..geometry.clearance import Candidate, Clearance, SpanBounds, local_minima

__all__ = ["WheelCandidate", "SampleHit", "SecondContacts"]


class WheelCandidate(NamedTuple):
    """A second contact of one wheel.

    Attributes
    ----------
    wheel : int
        The wheel (0-based).
    candidate : Candidate
        The local minimum of its clearance.
    """

    wheel: int
    candidate: Candidate


class SampleHit(NamedTuple):
    """The first sample where a wheel has a candidate below the ground.

    Attributes
    ----------
    k : int
        The sample's index.
    candidates : list of WheelCandidate
        Every wheel's every candidate below the ground at that sample.
    """

    k: int
    candidates: list[WheelCandidate]


class SecondContacts:
    """The search for second contacts in the samples of a run.

    Parameters
    ----------
    contacts : list of ContactModel
        One per wheel (its torus and the terrain).
    slices : list of slice
        Each wheel's contact coordinates ``(u, v, ug, vg, psi)`` in ``x``.
    poses : callable
        ``poses(X (N, nx)) -> (R (N, W, 3, 3), c (N, W, 3), normal (N, W, 3))``.
    settings : EventSettings
        Its ``grid_u``, ``grid_v``, ``refine_below`` and ``clearance_tol`` are used.

    Attributes
    ----------
    bounds : SpanBounds or None
        Bounds of the span polynomials on a spline terrain (None on others).
    kappa : list of float
        Per wheel, the least concavity of the ground (1/m) that can touch it at a second point.
    """

    def __init__(self, contacts: list, slices: list, poses: Callable, settings: Settings):
        self.contacts, self.slices, self.poses, self.s = contacts, slices, poses, settings
        self._clear = None
        terrain = contacts[0].ground
        # the screen: no search where the ground is less concave than the wheel (a circle of radius R
        # touches a profile with h'' < 1/R at one point only; half that for the torus's flanks).  On
        # spline terrains from bounds of the span polynomials, on others from samples of the Hessian
        self.bounds = SpanBounds(terrain) if hasattr(terrain, "span_arrays") else None
        self.kappa = [0.5 / (c.wheel.r1 + c.wheel.r2) for c in contacts]
        self.reach = max(c.wheel.r1 + c.wheel.r2 for c in contacts)
        self._hess = None

    @property
    def clear(self) -> list:
        """One :class:`Clearance` per wheel (built when first needed: a smooth run never needs them)."""
        if self._clear is None:
            self._clear = [Clearance(c.wheel, c.ground, self.s.grid_u, self.s.grid_v) for c in self.contacts]
        return self._clear

    def may_touch(self, X: np.ndarray) -> bool:
        """Whether a second contact is possible anywhere near the wheels' contacts in the samples ``X``.

        Parameters
        ----------
        X : ndarray, shape (N, nx)

        Returns
        -------
        bool
            False if the ground there is nowhere concave enough to touch a wheel twice (:attr:`kappa`).
        """
        if self.bounds is not None:
            return float(self.bounds.kmax.max()) >= min(self.kappa)
        terrain = self.contacts[0].ground
        xy = np.concatenate([X[:, sl][:, 2:4] for sl in self.slices])
        (x0, x1), (y0, y1) = terrain.domain
        lo = np.maximum(xy.min(axis=0) - self.reach, (x0, y0))
        hi = np.minimum(xy.max(axis=0) + self.reach, (x1, y1))
        # sampled every centimetre (coarser on a large area: at most 250 000 points)
        step = max(0.01, float(np.sqrt(np.prod(hi - lo) / 2.5e5)))
        gx, gy = (np.linspace(a, b, max(2, int(np.ceil((b - a) / step)) + 1)) for a, b in zip(lo, hi))
        if self._hess is None:
            q = ca.SX.sym("q", 2)
            H = ca.hessian(terrain.point(q)[2], q)[0]
            lam = 0.5 * (H[0, 0] + H[1, 1]) + ca.sqrt(0.25 * (H[0, 0] - H[1, 1]) ** 2 + H[0, 1] ** 2)
            self._hess = ca.Function("terrain_concavity", [q], [lam])
            # a plane or an incline: the same curvature everywhere, one evaluation says it all
            self._hess_const = not ca.depends_on(lam, q)
        if self._hess_const:
            return float(self._hess(ca.DM.zeros(2))) >= min(self.kappa)
        G = np.stack(np.meshgrid(gx, gy, indexing="ij"), 0).reshape(2, -1)
        lam = np.array(self._hess.map(G.shape[1])(G)).ravel()
        return bool(np.max(lam, initial=-np.inf) >= min(self.kappa))

    def first_hit(self, X: np.ndarray, start: int, end: int) -> SampleHit | None:
        """The first sample in ``[start, end)`` where a wheel has a candidate below the ground.

        Parameters
        ----------
        X : ndarray, shape (N, nx)
        start, end : int
            The samples searched, ``X[start:end]``.

        Returns
        -------
        SampleHit or None
            None if no wheel has one there.
        """
        W = len(self.clear)
        chunk = 128
        for a in range(start, end, chunk):
            b = min(end, a + chunk)
            R, c, _ = self.poses(X[a:b])
            best = None
            for i in range(W):
                cl = self.clear[i]
                rows = np.arange(b - a)
                skip = None
                if self.bounds is not None:
                    hmax, kmax = self.bounds.footprint(c[:, i], cl.wheel.r1 + cl.wheel.r2)
                    rows = rows[kmax >= self.kappa[i]]        # elsewhere the ground is less curved than the wheel
                    if not rows.size:
                        continue
                    lim = hmax[rows] + self.s.refine_below

                    def skip(Xg, lim=lim):   # points higher than the ground can reach there
                        return Xg[..., 2] > lim[:, None, None]
                G, down, U, V = cl.grid(R[rows, i], c[rows, i], skip)
                uvc = X[a:b, self.slices[i]][rows, 0:2]
                mins = local_minima(G, down) & (G < self.s.refine_below)
                # the grid minima next to the current contact are the contact itself: not refined
                du = np.abs(U - uvc[:, 0, None, None])
                dv = np.abs((V - uvc[:, 1, None, None] + np.pi) % (2 * np.pi) - np.pi)
                mins &= ~((du <= np.pi / (cl.nu - 1)) & (dv <= np.pi / (cl.nv - 1)))
                starts = [np.stack([U[m][mins[m]], V[m][mins[m]]], -1) for m in range(len(rows))]
                # where the ground nearly conforms to the wheel (relative curvature below half the wheel's
                # own), a second minimum forms close to the contact, unseen by the coarse grid: a fine band
                kap, soft, stiff = cl.softness(R[rows, i], c[rows, i], uvc)
                gated = np.nonzero(kap < self.kappa[i])[0]
                if gated.size:
                    near_starts = cl.band(R[rows[gated], i], c[rows[gated], i], uvc[gated], soft[gated],
                                          stiff[gated], below=self.s.refine_below)
                    for m, extra in zip(gated, near_starts):
                        starts[m] = np.concatenate([starts[m], extra])
                for m in (m for m in range(len(rows)) if len(starts[m])):
                    r = rows[m]
                    if best is not None and a + r > best.k:
                        break
                    starts_m = starts[m]
                    cands = cl.candidates(R[r, i], c[r, i], uvc[m], starts_m)
                    neg = [cd for cd in cands if cd.clearance < -self.s.clearance_tol]
                    if neg:   # every wheel's every candidate below the ground at the first such sample
                        if best is None or a + r < best.k:
                            best = SampleHit(a + r, [WheelCandidate(i, cd) for cd in neg])
                        else:
                            best.candidates.extend(WheelCandidate(i, cd) for cd in neg)
                        break
            if best is not None:
                return best
        return None
