"""Independent slip and contact audit of exported wheel poses.

Nothing here reads the model's equations.  From the poses alone (rotation
``R`` and centre ``c`` of each wheel over time, the exported contact point
``p``), finite differences of fourth order give the velocity of the wheel's
material point at the contact (physics-notes section 3)

    v_slip = c' + omega x (p - c),    [omega]_x = R' R^T,

which must vanish for rolling without slip.  The contact point is checked
against the torus in closed form (distance from the tube) and against the
terrain (vertical distance from ``h(x, y)``); the wheel normal (closed form of
the torus) is compared with the terrain normal (finite differences of ``h``).

The audit knows its limits.  Finite differences see slip only where the samples resolve
the motion: where a wheel turns by a large angle between samples, they report slip that
is not there.  The error of the fifth-order stencils is estimated at every sample by the
difference from seventh-order ones (the usual embedded estimate, asymptotically the
error of the lower order), together with the rotation per sample; where that error
exceeds :data:`RESOLUTION_LIMIT` of the centre speed, or a wheel turns by more than
:data:`MAX_ROTATION_PER_SAMPLE` between samples, the audit is *unresolved* there and says
how often to sample instead of a slip it cannot see.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

__all__ = ["SlipAudit", "audit_poses", "fd_derivative", "clearance_check", "ClearanceCheck", "RESOLUTION_LIMIT",
           "MAX_ROTATION_PER_SAMPLE"]

#: Largest finite-difference error of the slip, relative to the centre speed, at which the audit
#: still judges slip: the library's slip-free threshold is a relative slip of 1e-6.
RESOLUTION_LIMIT = 1e-6
#: Largest rotation of a wheel between two samples (rad) at which the stencils still resolve it.
MAX_ROTATION_PER_SAMPLE = 0.5


def _fornberg(x0: float, x: np.ndarray) -> np.ndarray:
    """Weights of the first derivative at ``x0`` from values at nodes ``x`` (Fornberg 1988)."""
    n = len(x)
    c = np.zeros((n, 2))
    c1, c4 = 1.0, x[0] - x0
    c[0, 0] = 1.0
    for i in range(1, n):
        mn = min(i, 1)
        c2, c5, c4 = 1.0, c4, x[i] - x0
        for j in range(i):
            c3 = x[i] - x[j]
            c2 *= c3
            if j == i - 1:
                for k in range(mn, 0, -1):
                    c[i, k] = c1 * (k * c[i - 1, k - 1] - c5 * c[i - 1, k]) / c2
                c[i, 0] = -c1 * c5 * c[i - 1, 0] / c2
            for k in range(mn, 0, -1):
                c[j, k] = (c4 * c[j, k] - k * c[j, k - 1]) / c3
            c[j, 0] = c4 * c[j, 0] / c3
        c1 = c2
    return c[:, 1]


def fd_derivative(t: np.ndarray, y: np.ndarray, points: int = 5, breakpoints=()) -> np.ndarray:
    """Time derivative of samples ``y`` (N, ...) on the grid ``t`` (N,) by finite differences.

    Each derivative uses the ``points`` nearest samples (centred inside,
    one-sided at the ends); for 5 points the error is O(dt^4).  A stencil
    never straddles a time in ``breakpoints`` (where an input has a kink, or a
    contact moves to another point, and the motion is only once
    differentiable): a piece with fewer than ``points`` samples uses its own
    (a lower order), a single sample between two breakpoints the whole grid.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = len(t)
    if n < points:
        raise ValueError(f"finite differences need at least {points} samples, got {n}")
    out = np.empty_like(y)
    dt = np.diff(t)
    uniform = np.allclose(dt, dt[0], rtol=1e-9, atol=0)
    # smooth pieces [start, end] (sample indices) between breakpoints: a breakpoint at a sample (an
    # input's knot) belongs to both pieces; one between two samples (a contact transfer) splits them
    cuts = set()
    for b in breakpoints:
        if t[0] < b < t[-1]:
            j = int(np.searchsorted(t, b))
            near = j if abs(t[j] - b) <= abs(t[j - 1] - b) else j - 1
            cuts.add((near, near) if abs(t[near] - b) <= 1e-9 * dt[min(near, n - 2)] else (j - 1, j))
    cuts = sorted(cuts)
    starts = np.array([0] + [c[1] for c in cuts])
    ends = np.array([c[0] for c in cuts] + [n - 1])
    cache = {}
    for i in range(n):
        seg = int(np.searchsorted(ends, i))  # first piece whose end is >= i (a cut sample opens the left one)
        a, b = starts[seg], ends[seg]
        m = points
        if b - a + 1 < points:
            if b - a + 1 >= 2:
                m = b - a + 1    # a short piece between transfers: its own samples, a lower order
            else:
                a, b = 0, n - 1
        lo = min(max(i - m // 2, a), b - m + 1)
        idx = slice(lo, lo + m)
        if uniform and m == points:
            key = i - lo
            if key not in cache:
                cache[key] = _fornberg(float(key), np.arange(points, dtype=float)) / dt[0]
            w = cache[key]
        else:
            w = _fornberg(t[i], t[idx])
        out[i] = np.tensordot(w, y[idx], axes=(0, 0))
    return out


@dataclass
class SlipAudit:
    """Result of :func:`audit_poses`; arrays have shape (N, W) unless noted.

    Attributes
    ----------
    t : ndarray, shape (N,)
    slip_velocity : ndarray, shape (N, W, 3)
        Velocity of the wheel's material point at the contact (m/s, world).
    slip_speed : ndarray
        ``|slip_velocity|`` (m/s).
    centre_speed : ndarray
        Speed of the wheel centre (m/s).
    relative_slip : ndarray
        ``slip_speed / centre_speed`` (where the centre moves).
    torus_distance : ndarray
        Distance of the exported contact point from the torus (m).
    terrain_distance : ndarray or None
        Vertical distance of the contact point from the terrain (m).
    normal_angle : ndarray
        Angle between the wheel's outward normal and minus the ground normal (rad).
    fd_error : ndarray
        Estimated finite-difference error of the slip speed (m/s): the difference
        between the slip from 5-point and from 7-point stencils.
    rotation_per_sample : ndarray
        Angle the wheel turns between neighbouring samples (rad).
    resolved_mask : ndarray of bool
        Where the samples resolve the motion well enough to judge slip (see the
        module docstring); the slip elsewhere may be finite-difference error.
    dense_check : callable, optional
        Computes :attr:`clearance` when first asked for.
    """

    t: np.ndarray
    slip_velocity: np.ndarray
    slip_speed: np.ndarray
    centre_speed: np.ndarray
    relative_slip: np.ndarray
    torus_distance: np.ndarray
    terrain_distance: Optional[np.ndarray]
    normal_angle: np.ndarray
    notes: list = field(default_factory=list)
    fd_error: Optional[np.ndarray] = None
    rotation_per_sample: Optional[np.ndarray] = None
    resolved_mask: Optional[np.ndarray] = None
    dense_check: Optional[Callable] = field(default=None, repr=False)
    _clearance: Optional["ClearanceCheck"] = field(default=None, repr=False)

    @property
    def clearance(self) -> Optional["ClearanceCheck"]:
        """The dense clearance check of the poses (:func:`clearance_check`), computed on first use
        (it samples every torus every 5 mm at every sample: seconds to a minute for a long run);
        None without a terrain."""
        if self._clearance is None and self.dense_check is not None:
            self._clearance = self.dense_check()
        return self._clearance

    @property
    def max_penetration(self) -> float:
        """Depth (m) of the deepest point of any torus below the terrain over all samples (dense check)."""
        c = self.clearance
        return float("nan") if c is None else c.max_penetration

    @property
    def resolved(self) -> bool:
        """Whether every sample resolves the motion (the slip figures mean what they say)."""
        return self.resolved_mask is None or bool(np.all(self.resolved_mask))

    @property
    def max_fd_error(self) -> float:
        """Largest estimated finite-difference error of the relative slip (where the wheel moves)."""
        if self.fd_error is None or not self.fd_error.size:
            return 0.0
        floor = _floor(self.centre_speed)
        rel = np.where(self.centre_speed > floor, self.fd_error / np.maximum(self.centre_speed, floor), 0.0)
        return float(np.max(rel))

    def suggested_dt(self) -> float:
        """A sample spacing (s) at which this motion would be resolved everywhere; ``nan`` if it already is.

        The fifth-order error falls like ``dt**4``: the spacing shrinks by the fourth root of the
        error's excess over :data:`RESOLUTION_LIMIT` (with a factor 1/2 for safety); and where a
        wheel turns fast the estimate itself is not asymptotic, so the spacing also keeps every
        wheel's rotation between samples below 0.03 rad (about 200 samples a turn: the relative error
        of the 5-point stencils on a rolling wheel is about 0.3 (omega dt)^4, 2.4e-7 there).
        """
        if self.resolved:
            return float("nan")
        dt = float(np.min(np.diff(self.t)))
        excess = self.max_fd_error / RESOLUTION_LIMIT
        by_error = dt * 0.5 * excess ** -0.25 if excess > 1 else dt
        rot = float(np.max(self.rotation_per_sample, initial=0.0))
        by_rotation = dt * 0.03 / rot if rot > 0.03 else dt
        return min(by_error, by_rotation)

    def resolution_note(self) -> str:
        """One line on what the samples cannot resolve ('' where everything is resolved)."""
        if self.resolved:
            return ""
        bad = ~self.resolved_mask
        k = int(np.argmax(bad.any(axis=1)))
        return (f"audit unresolved at {int(bad.any(axis=1).sum())} of {len(self.t)} samples (from t = "
                f"{self.t[k]:.4g} s; rotation up to {float(np.max(self.rotation_per_sample)):.3g} rad per sample, "
                f"finite-difference error up to {self.max_fd_error:.2e} of the centre speed): the slip there "
                f"cannot be told from the sampling; sample at least every {self.suggested_dt():.3g} s to audit "
                f"this motion")

    @property
    def max_relative_slip(self) -> float:
        return float(np.max(self.relative_slip)) if self.relative_slip.size else 0.0

    @property
    def max_slip_speed(self) -> float:
        return float(np.max(self.slip_speed)) if self.slip_speed.size else 0.0

    @property
    def max_contact_residual(self) -> float:
        """Largest distance of the contact point from the torus or the terrain (m)."""
        vals = [np.max(np.abs(self.torus_distance))]
        if self.terrain_distance is not None:
            vals.append(np.max(np.abs(self.terrain_distance)))
        return float(max(vals))

    def per_wheel(self) -> dict:
        """Largest relative slip, slip speed, contact residual and normal angle of each wheel."""
        W = self.slip_speed.shape[1]
        out = {}
        for i in range(W):
            row = {"relative_slip": float(np.max(self.relative_slip[:, i])),
                   "slip_speed": float(np.max(self.slip_speed[:, i])),
                   "torus_distance": float(np.max(np.abs(self.torus_distance[:, i]))),
                   "normal_angle": float(np.max(self.normal_angle[:, i]))}
            if self.terrain_distance is not None:
                row["terrain_distance"] = float(np.max(np.abs(self.terrain_distance[:, i])))
            out[i + 1] = row
        return out

    def summary(self) -> str:
        text = (f"max relative slip {self.max_relative_slip:.2e}, max slip speed {self.max_slip_speed:.2e} m/s, "
                f"max contact residual {self.max_contact_residual:.2e} m, "
                f"max normal angle {float(np.max(self.normal_angle)):.2e} rad")
        note = self.resolution_note()
        return text + (f"; {note}" if note else "")


def _floor(centre_speed: np.ndarray) -> float:
    """Centre speed below which a wheel counts as standing (relative slip is not defined there)."""
    return max(1e-6 * float(np.max(centre_speed, initial=0.0)), 1e-12)


def _vee_skew(A: np.ndarray) -> np.ndarray:
    return 0.5 * np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0],
                           A[..., 1, 0] - A[..., 0, 1]], -1)


def audit_poses(t, wheel_R, wheel_center, contact_point, r1: float, r2: float, terrain=None,
                ground_normal=None, fd_step: float = 1e-5, breakpoints=()) -> SlipAudit:
    """Audit exported poses for slip and contact, by finite differences.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), strictly increasing, N >= 5.
    wheel_R : array_like, shape (N, W, 3, 3)
        Rotation of each wheel frame {w} in the world.
    wheel_center : array_like, shape (N, W, 3)
    contact_point : array_like, shape (N, W, 3)
        The contact point on the ground.
    r1, r2 : float
        Torus radii (m).
    terrain : Terrain, optional
        If given, the contact is checked against ``terrain.height`` and the
        ground normal is taken from finite differences of it.
    ground_normal : array_like, shape (N, W, 3), optional
        Used for the normal check when no terrain is given.
    fd_step : float
        Step (m) of the central differences of the terrain height.
    breakpoints : sequence of float
        Times where the inputs have kinks (table knots): no stencil straddles them.
    """
    t = np.asarray(t, float)
    R = np.asarray(wheel_R, float)
    c = np.asarray(wheel_center, float)
    p = np.asarray(contact_point, float)
    def slip_velocity(points):
        Rdot = fd_derivative(t, R, points=points, breakpoints=breakpoints)
        omega = _vee_skew(np.einsum("nwij,nwkj->nwik", Rdot, R))
        cdot = fd_derivative(t, c, points=points, breakpoints=breakpoints)
        return cdot + np.cross(omega, p - c), omega, cdot

    slip, omega, cdot = slip_velocity(5)
    slip_speed = np.linalg.norm(slip, axis=-1)
    centre_speed = np.linalg.norm(cdot, axis=-1)
    floor = _floor(centre_speed)
    moving = centre_speed > floor
    relative = np.where(moving, slip_speed / np.maximum(centre_speed, floor), 0.0)
    # the embedded error estimate: 5-point against 7-point stencils (3 against 5 on short runs,
    # which overestimates the 5-point error)
    if len(t) >= 7:
        fd_error = np.linalg.norm(slip - slip_velocity(7)[0], axis=-1)
    else:
        fd_error = np.linalg.norm(slip_velocity(3)[0] - slip, axis=-1)
    rotation = np.linalg.norm(omega, axis=-1) * np.gradient(t)[:, None]
    resolved = ((fd_error <= RESOLUTION_LIMIT * np.maximum(centre_speed, floor)) | ~moving) & \
        (rotation <= MAX_ROTATION_PER_SAMPLE)

    # contact point in each wheel frame, against the torus in closed form
    pw = np.einsum("nwji,nwj->nwi", R, p - c)
    rho = np.hypot(pw[..., 1], pw[..., 2])
    torus_distance = np.hypot(rho - r2, pw[..., 0]) - r1
    tube = np.stack([np.zeros_like(rho), r2 * pw[..., 1] / rho, r2 * pw[..., 2] / rho], -1)
    n_w = (pw - tube) / np.linalg.norm(pw - tube, axis=-1, keepdims=True)
    n_wheel = np.einsum("nwij,nwj->nwi", R, n_w)

    terrain_distance = None
    if terrain is not None:
        x, y = p[..., 0], p[..., 1]
        terrain_distance = p[..., 2] - terrain.height(x, y)
        hx = (terrain.height(x + fd_step, y) - terrain.height(x - fd_step, y)) / (2 * fd_step)
        hy = (terrain.height(x, y + fd_step) - terrain.height(x, y - fd_step)) / (2 * fd_step)
        n_g = np.stack([-hx, -hy, np.ones_like(hx)], -1)
        n_g /= np.linalg.norm(n_g, axis=-1, keepdims=True)
    elif ground_normal is not None:
        n_g = np.asarray(ground_normal, float)
    else:
        n_g = -n_wheel
    cosang = np.clip(np.sum(n_wheel * -n_g, axis=-1), -1.0, 1.0)
    # arccos loses precision near 1; use the cross product's norm there
    angle = np.arctan2(np.linalg.norm(np.cross(n_wheel, -n_g), axis=-1), cosang)
    return SlipAudit(t, slip, slip_speed, centre_speed, relative, torus_distance, terrain_distance, angle,
                     fd_error=fd_error, rotation_per_sample=rotation, resolved_mask=resolved)


@dataclass
class ClearanceCheck:
    """Result of :func:`clearance_check`: the smallest vertical clearance of each torus above the terrain.

    Attributes
    ----------
    t : ndarray, shape (N,)
    clearance : ndarray, shape (N, W)
        Smallest ``z - h(x, y)`` over the ground-facing half of each torus (m); negative is a
        point below the ground.
    spacing : float
        Largest distance (m) between neighbouring points of the dense sampling.
    """

    t: np.ndarray
    clearance: np.ndarray
    spacing: float

    @property
    def max_penetration(self) -> float:
        """Depth (m) of the deepest torus point below the terrain over all samples (0 if none)."""
        return float(max(0.0, -np.min(self.clearance))) if self.clearance.size else 0.0

    @property
    def max_gap(self) -> float:
        """Largest smallest-clearance (m): how far a wheel floats above the ground at worst."""
        return float(np.max(self.clearance)) if self.clearance.size else 0.0


def _torus_world(R, c, r1, r2, u, v):
    """World points of the torus at ``(u, v)`` (..., k) for poses ``R`` (..., 3, 3), ``c`` (..., 3)."""
    rho = r2 + r1 * np.sin(u)
    Xw = np.stack([r1 * np.cos(u), np.cos(v) * rho, np.sin(v) * rho], -1)
    return np.einsum("...ij,...kj->...ki", R, Xw) + c[..., None, :]


def clearance_check(t, wheel_R, wheel_center, r1, r2, terrain, spacing: float = 0.005,
                    refine: int = 6) -> ClearanceCheck:
    """Smallest clearance of every torus above the terrain, from the exported poses alone.

    The ground-facing half of each torus (the outer half of the tube, ``0 <= u <= pi``, over the
    half of the wheel below its centre) is sampled with neighbouring points at most ``spacing``
    apart; from each sample's four lowest local minima of the grid a few Newton steps on finite
    differences of the same function find the minima between the grid points (a grid alone overestimates it by about
    ``curvature * spacing^2 / 8``).  Nothing of the model is used: the torus in closed form and
    ``terrain.height``.

    Parameters
    ----------
    t : array_like, shape (N,)
    wheel_R : array_like, shape (N, W, 3, 3)
    wheel_center : array_like, shape (N, W, 3)
    r1, r2 : float or array_like, shape (W,)
    terrain : Terrain
    spacing : float
        Largest distance between neighbouring sample points on the torus (m).
    refine : int
        Newton steps from each of the lowest grid minima.

    Returns
    -------
    ClearanceCheck
    """
    R = np.asarray(wheel_R, float)
    c = np.asarray(wheel_center, float)
    N, W = c.shape[:2]
    r1s, r2s = np.broadcast_to(r1, (W,)), np.broadcast_to(r2, (W,))
    out = np.empty((N, W))
    for i in range(W):
        a, b = float(r1s[i]), float(r2s[i])
        nu = int(np.ceil(np.pi * a / spacing)) + 1
        nv = int(np.ceil(np.pi * (a + b) / spacing)) + 1
        uu = np.linspace(0.0, np.pi, nu)
        off = np.linspace(-0.5 * np.pi, 0.5 * np.pi, nv)
        d = -R[:, i, 2, :]                                   # world down in the wheel frame
        v_low = np.arctan2(d[:, 2], d[:, 1])

        def gap(u, v, rows):
            X = _torus_world(R[rows, i], c[rows, i], a, b, u, v)
            inside = terrain.contains(X[..., 0], X[..., 1])
            g = np.full(X.shape[:-1], np.inf)
            g[inside] = X[..., 2][inside] - terrain.height(X[..., 0][inside], X[..., 1][inside])
            return g

        U = np.repeat(uu, nv)[None, :]
        step = max(1, int(2e6 // (nu * nv)))                # samples per chunk: bounded memory
        M = 4                                               # the lowest local minima refined per sample
        best_u, best_v, grid_min = np.empty((N, M)), np.empty((N, M)), np.empty(N)
        for s0 in range(0, N, step):
            rows = np.arange(s0, min(N, s0 + step))
            V = v_low[rows, None] + np.tile(off, nu)[None, :]
            g = gap(np.broadcast_to(U, V.shape), V, rows)
            grid_min[rows] = np.min(g, axis=1)
            G = g.reshape(len(rows), nu, nv)
            pad = np.pad(G, [(0, 0), (1, 1), (1, 1)], constant_values=np.inf)
            is_min = np.ones(G.shape, bool)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if di or dj:
                        is_min &= G <= pad[:, 1 + di:1 + di + nu, 1 + dj:1 + dj + nv]
            score = np.where(is_min.reshape(len(rows), -1), g, np.inf)
            k = np.argsort(score, axis=1)[:, :M]
            k = np.where(np.isfinite(np.take_along_axis(score, k, 1)), k, k[:, :1])   # fewer minima: repeat
            best_u[rows], best_v[rows] = U[0, k], np.take_along_axis(V, k, 1)
        # Newton on central differences (steps of a tenth of the spacing), from each of the lowest minima
        uv = np.stack([best_u.ravel(), best_v.ravel()], -1)
        hs = np.array([0.1 * spacing / a, 0.1 * spacing / (a + b)])
        rows = np.repeat(np.arange(N), M)
        for _ in range(refine):
            du, dv = hs
            pts = np.array([[0, 0], [du, 0], [-du, 0], [0, dv], [0, -dv], [du, dv], [du, -dv], [-du, dv], [-du, -dv]])
            P = uv[:, None, :] + pts[None]
            g = gap(P[..., 0], P[..., 1], rows)
            g0 = g[:, 0]
            gu, gv = (g[:, 1] - g[:, 2]) / (2 * du), (g[:, 3] - g[:, 4]) / (2 * dv)
            guu, gvv = (g[:, 1] - 2 * g0 + g[:, 2]) / du ** 2, (g[:, 3] - 2 * g0 + g[:, 4]) / dv ** 2
            guv = (g[:, 5] - g[:, 6] - g[:, 7] + g[:, 8]) / (4 * du * dv)
            det = guu * gvv - guv ** 2
            ok = (det > 0) & (guu > 0) & np.isfinite(det)
            su = np.where(ok, -(gvv * gu - guv * gv) / np.where(ok, det, 1.0), 0.0)
            sv = np.where(ok, -(guu * gv - guv * gu) / np.where(ok, det, 1.0), 0.0)
            lim = 2 * np.array([spacing / a, spacing / (a + b)])
            uv = uv + np.stack([np.clip(su, -lim[0], lim[0]), np.clip(sv, -lim[1], lim[1])], -1)
            uv[:, 0] = np.clip(uv[:, 0], 0.0, np.pi)
        g_ref = gap(uv[:, None, 0], uv[:, None, 1], rows)[:, 0].reshape(N, M).min(axis=1)
        out[:, i] = np.minimum(g_ref, grid_min)   # a refinement that wandered off never makes it larger
    return ClearanceCheck(np.asarray(t, float), out, spacing)
