"""DEM terrains: a digital elevation model interpolated by a tensor B-spline (:class:`DEMTerrain`).

The height and its derivatives up to order two come from one never-inlined CasADi Function,
the *jet*, whose Jacobians are explicit derivative B-splines; the simulators read the spline's
polynomial pieces from a span table instead.  Each Function and table is built once per
terrain, when first needed (:func:`functools.cached_property`), except the jet, which the
terrain's surface is made of.
"""
from __future__ import annotations

from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError, echo
from ..grids.files import read_dem
from ..grids.splines import bspline_basis, check_axis_values, diff_coeffs, fit_spline, span_table_memory, ways_out
from ..progress import as_progress
from ..resources import check_memory
from .surfaces import geometry_expressions
from .terrain import JetTerrain, finite_vector, local_origin

__all__ = ["DEMTerrain"]


def _jet_all_outputs(dv) -> list:
    """``[jet (6,), D (12,), E (18,)]`` from ``dv(a, b)``, the expression of d^(a+b) h / dx^a dy^b
    (see :meth:`DEMTerrain.jet_derivatives`)."""
    jet = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    D = [dv(a + 1, b) if k == 0 else dv(a, b + 1) for (a, b) in jet for k in (0, 1)]
    E = [dv(a + i, b + j) for (a, b) in jet for (i, j) in ((2, 0), (1, 1), (0, 2))]
    return [ca.vertcat(*[dv(a, b) for a, b in jet]), ca.vertcat(*D), ca.vertcat(*E)]


class DEMTerrain(JetTerrain):
    """Terrain from a digital elevation model, interpolated by a tensor B-spline.

    ``z[i, j]`` is the height at ``(x[i], y[j])``.  The spline (degree 3 by
    default, "not-a-knot" end conditions) passes through every grid point.
    The coefficients are fitted here with two dense 1-D solves (a 1000x1000
    grid takes well under a second, where CasADi's own lsqr fit takes
    minutes) and evaluated by ``casadi.Function.bspline``.  The height and its
    derivatives up to order two come from one never-inlined Function, the
    *jet* (a B-spline cannot be evaluated inside SX); its Jacobian, and the
    next one, are explicit derivative B-splines, so that K and the
    integrator's Jacobians are exact and their cost does not grow with the
    grid.

    Parameters
    ----------
    x : array_like, shape (nx,)
        Strictly increasing grid abscissae (m), at least ``degree + 1`` of them.
    y : array_like, shape (ny,)
        Strictly increasing grid ordinates (m).
    z : array_like, shape (nx, ny)
        Finite heights (m).
    degree : int
        Spline degree, 3 (bicubic) or 5.
    source : str
        Where the data came from, for error messages (for example a file name).
    progress : Progress or bool, optional
        Reports a long fit (see :mod:`wmr_casadi.progress`).
    origin : "auto" or array_like, shape (2,)
        The point ``(x0, y0)`` of the given coordinates that becomes the
        terrain's ``(0, 0)``: :attr:`x` is ``x - x0``, and the models
        integrate in these local coordinates.  ``"auto"``:
        :func:`local_origin` (``(0, 0)`` for a grid near it, else its
        lower-left corner rounded to 100 m).  Placements
        (:meth:`Vehicle.place`, :meth:`WheelSimulator.simulate`), goals, files
        and figures use the given coordinates; a :class:`Trajectory` holds
        local arrays with this ``origin``.

    Raises
    ------
    InputError
        For a bad grid, or one whose fit or span table would take more memory than
        :func:`wmr_casadi.resources.memory_limit` (the message says how much, and what to do).
    """

    kind = "dem"

    def __init__(self, x, y, z, degree: int = 3, source: str = "DEM", progress=None, origin="auto"):
        if degree not in (3, 5):
            raise InputError(f"{source}: `degree` must be 3 or 5, got {echo(degree)}")
        x = self._axis(x, "x", degree, source)
        y = self._axis(y, "y", degree, source)
        self.origin = local_origin(x, y) if isinstance(origin, str) and origin == "auto" else \
            finite_vector(origin, 2, "origin")
        self.file_origin = self.origin  # the name every terrain has (InclinedPlane's `origin` is a point)
        x, y = x - self.origin[0], y - self.origin[1]
        z = np.asarray(z)
        if z.dtype.kind not in "iuf":
            raise InputTypeError(f"{source}: `z` must be an array of numbers, got dtype {z.dtype}")
        z = z.astype(float)
        if z.shape != (len(x), len(y)):
            raise InputError(f"{source}: `z` must have shape (len(x), len(y)) = ({len(x)}, {len(y)}), got {z.shape}")
        bad = np.argwhere(~np.isfinite(z))
        if len(bad):
            i, j = bad[0]
            raise InputError(f"{source}: `z` must be finite, got {echo(z[i, j])} at index ({i}, {j}) "
                             f"and {len(bad) - 1} more")
        self.x, self.y, self.z, self.degree = x, y, z, degree  # x, y relative to `origin`
        # the span table is built when a simulator first needs it: refuse a grid too large for it now
        check_memory(span_table_memory(len(x), len(y), degree),
                     f"{source}: the span table of a degree-{degree} spline on {len(x)} x {len(y)} points",
                     ways_out(degree))
        self._coeffs, self._knots = fit_spline(x, y, z, degree, source=source, progress=as_progress(progress))
        self.jet = self._jet_function()
        super().__init__(lambda u, v: self.jet(ca.vertcat(u, v))[0],
                         ((x[0], x[-1]), (y[0], y[-1])), name="dem")

    # The spline's derivatives are B-splines again, with differenced coefficients.
    # CasADi's own derivative of a B-spline node re-reads all coefficients on every
    # call (its cost grows with the DEM and dominated the integrator), so the
    # derivatives are made here, explicitly, and chained by custom Jacobians:
    #   jet(q)  = (h, hx, hy, hxx, hxy, hyy)       d jet / dq  from jet and order 3
    #   jet3(q) = (hxxx, hxxy, hxyy, hyyy)        d jet3 / dq from order 4
    #   jet4(q) = order-4 derivatives             d jet4 / dq = 0 (not needed)
    def _spline_parts(self, a: int, b: int):
        """Coefficients, knots and degrees ``(C, tx, ty, dx, dy)`` of d^(a+b) h / dx^a dy^b, or None
        where it vanishes."""
        k = self.degree
        if a > k or b > k:
            return None
        C, (tx, ty) = self._coeffs, self._knots
        dx = dy = k
        for _ in range(a):
            C, tx, dx = diff_coeffs(C, tx, dx, 0)
        for _ in range(b):
            C, ty, dy = diff_coeffs(C, ty, dy, 1)
        return C, tx, ty, dx, dy

    def _spline(self, a: int, b: int):
        """B-spline Function of d^(a+b) h / dx^a dy^b, or None where it vanishes."""
        parts = self._spline_parts(a, b)
        if parts is None:
            return None
        C, tx, ty, dx, dy = parts
        return ca.Function.bspline(f"dem_d{a}{b}", [tx.tolist(), ty.tolist()], C.ravel(order="F").tolist(),
                                   [dx, dy], 1, {"lookup_mode": ["binary", "binary"]})

    def height(self, x, y) -> np.ndarray:
        """Height ``h(x, y)`` at arrays of points (numpy broadcasting), from the height B-spline alone
        (the jet evaluates five derivative splines besides; this is about five times faster)."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        if x.size == 0:
            return np.zeros(x.shape)
        inside = self.contains(x, y)
        out = np.zeros(x.shape)   # zero outside the domain, as the jet gives
        if inside.any():
            out[inside] = np.array(self._height_spline(np.vstack([x[inside], y[inside]]))).ravel()
        return out

    @cached_property
    def _height_spline(self) -> ca.Function:
        """The B-spline Function of the height alone (for :meth:`height`)."""
        return self._spline(0, 0)

    def _order(self, q, n: int, c=None) -> list:
        """Derivatives of order n at q: entries (n, 0), (n-1, 1), ..., (0, n); with the spline
        coefficients ``c`` (:meth:`spline_coefficients`) as an input if given."""
        out = []
        for a in range(n, -1, -1):
            if c is None:
                f = self._spline(a, n - a)
                out.append(f(q) if f is not None else ca.MX(1, 1))
                continue
            parts, start = self._coefficient_slices[a, n - a]
            if parts is None:
                out.append(ca.MX(1, 1))
                continue
            C, tx, ty, dx, dy = parts
            out.append(ca.bspline(q, c[start:start + C.size], [tx.tolist(), ty.tolist()], [dx, dy], 1,
                                  {"lookup_mode": ["binary", "binary"]}))
        return out

    @cached_property
    def _coefficient_slices(self) -> dict:
        """``{(a, b): (parts of _spline_parts, start in spline_coefficients())}``, orders 0 to 4."""
        slices, start = {}, 0
        for n in range(5):
            for a in range(n, -1, -1):
                parts = self._spline_parts(a, n - a)
                slices[a, n - a] = (parts, start)
                start += 0 if parts is None else parts[0].size
        return slices

    def _jet_function(self, parametric: bool = False) -> ca.Function:
        """The jet Function ``q -> (h, hx, hy, hxx, hxy, hyy)``, or ``(q, c) -> jet`` with the spline
        coefficients an input.  Its derivatives in ``q`` are explicit derivative splines (custom
        Jacobians), so CasADi never differentiates a B-spline node itself (in 3.8.2 the derivatives of
        a B-spline with coefficients as an input abort or are zero); in ``c`` they are given as zero:
        nothing differentiates in the terrain's coefficients."""
        nc = len(self.spline_coefficients()) if parametric else 0
        q, c = ca.MX.sym("q", 2), ca.MX.sym("c", nc)
        q3, c3, o4, o3, o6 = ca.MX.sym("q", 2), ca.MX.sym("c", nc), ca.MX.sym("o", 5), ca.MX.sym("o", 4), ca.MX.sym("o", 6)
        args, args3 = ([q, c], [q3, c3]) if parametric else ([q], [q3])
        names, jac_names = (["q", "c"], ["jac_o_q", "jac_o_c"]) if parametric else (["q"], ["jac_o_q"])
        coeffs = c if parametric else None
        suffix = "_parametric" if parametric else ""

        def with_c(jac_q, rows):  # the Jacobian outputs: in q, and (zero) in c
            return [jac_q, ca.MX(rows, nc)] if parametric else [jac_q]

        opts = {"never_inline": True, "jac_penalty": 0}
        jac4 = ca.Function(f"jac_dem_jet4{suffix}", args3 + [o4], with_c(ca.DM.zeros(5, 2), 5), names + ["out_o"],
                           jac_names)
        jet4 = ca.Function(f"dem_jet4{suffix}", args, [ca.vertcat(*self._order(q, 4, coeffs))], names, ["o"],
                           dict(opts, custom_jacobian=jac4))
        d4 = jet4(*args3)
        jac3 = ca.Function(f"jac_dem_jet3{suffix}", args3 + [o3], with_c(ca.horzcat(d4[0:4], d4[1:5]), 4),
                           names + ["out_o"], jac_names)
        jet3 = ca.Function(f"dem_jet3{suffix}", args, [ca.vertcat(*self._order(q, 3, coeffs))], names, ["o"],
                           dict(opts, custom_jacobian=jac3))
        d3 = jet3(*args3)
        # rows of d jet/dq: (h)->(hx, hy); (hx)->(hxx, hxy); (hy)->(hxy, hyy); order 2 -> order 3
        J = ca.vertcat(ca.horzcat(o6[1], o6[2]), ca.horzcat(o6[3], o6[4]), ca.horzcat(o6[4], o6[5]),
                       ca.horzcat(d3[0], d3[1]), ca.horzcat(d3[1], d3[2]), ca.horzcat(d3[2], d3[3]))
        jac = ca.Function(f"jac_dem_jet{suffix}", args3 + [o6], with_c(J, 6), names + ["out_o"], jac_names)
        h = self._order(q, 0, coeffs) + self._order(q, 1, coeffs) + self._order(q, 2, coeffs)
        return ca.Function(f"dem_jet{suffix}", args, [ca.vertcat(*h)], names, ["jet"], dict(opts, custom_jacobian=jac))

    def _geometry(self, X, q) -> dict:
        return self.local_geometry(q, self.jet(q))

    def local_geometry(self, q, jet) -> dict:
        """Point, frame, J, K, T at ``q`` from the height jet ``(h, hx, hy, hxx, hxy, hyy)`` there.

        Automatic differentiation of the local second-order Taylor patch
        ``X(q + d) = (u + du, v + dv, h + hx du + ...)`` at ``d = 0``: exact to
        second order, which is all that the point, frame, J, K and T need.
        """
        return dict(zip(("X", "F", "J", "K", "T"), self._local(q, jet)))

    @cached_property
    def _local(self) -> ca.Function:
        """``(q, jet) -> (X, F, J, K, T)`` of :meth:`local_geometry`."""
        qs, js, d = ca.SX.sym("q", 2), ca.SX.sym("jet", 6), ca.SX.sym("d", 2)
        hl = (js[0] + js[1] * d[0] + js[2] * d[1]
              + 0.5 * js[3] * d[0] ** 2 + js[4] * d[0] * d[1] + 0.5 * js[5] * d[1] ** 2)
        g = geometry_expressions(ca.vertcat(qs[0] + d[0], qs[1] + d[1], hl), d)
        out = [ca.substitute(g[k], d, ca.DM.zeros(2)) for k in ("X", "F", "J", "K", "T")]
        return ca.Function("dem_local_geometry", [qs, js], out)

    def jet_derivatives(self) -> ca.Function:
        """``jet_all(q) -> (jet (6,), D (12,), E (18,))``: the jet, its first and second derivatives.

        ``D[2 i + a]`` is d jet_i / dq_a; ``E[3 i : 3 i + 3]`` is (d2/dx2, d2/dxdy, d2/dy2) of jet_i,
        for jet = (h, hx, hy, hxx, hxy, hyy).  One call gives everything a second-order
        method needs at one contact (the planner's exact Hessian).
        """
        return self._jet_all

    @cached_property
    def _jet_all(self) -> ca.Function:
        """The Function of :meth:`jet_derivatives`."""
        q = ca.MX.sym("q", 2)
        o = {n: self._order(q, n) for n in range(5)}
        return ca.Function("dem_jet_all", [q], _jet_all_outputs(lambda a, b: o[a + b][b]), ["q"], ["jet", "D", "E"])

    # The planner's terrain parameters: the coefficients of the derivative splines are linear in
    # the heights, so a DEM on the same grid changes only numbers, not the NLP's graph.
    def spline_coefficients(self) -> np.ndarray:
        """The coefficients of every derivative spline of orders 0 to 4, concatenated.

        Returns
        -------
        ndarray, shape (n,)
            The input ``c`` of :meth:`parametric_jet_derivatives` (of this terrain, or of any
            terrain for which :meth:`same_grid` is true).
        """
        parts = [part for part, _ in self._coefficient_slices.values() if part is not None]
        return np.concatenate([part[0].ravel(order="F") for part in parts])

    def parametric_jet_derivatives(self) -> ca.Function:
        """``jet_all_p(q (2,), c (n,)) -> (jet (6,), D (12,), E (18,))``: :meth:`jet_derivatives`
        with the spline coefficients ``c`` (:meth:`spline_coefficients`) an input.  For values only:
        :meth:`parametric_jet` is the differentiable jet."""
        return self._jet_all_p

    @cached_property
    def _jet_all_p(self) -> ca.Function:
        """The Function of :meth:`parametric_jet_derivatives`."""
        q = ca.MX.sym("q", 2)
        c = ca.MX.sym("c", len(self.spline_coefficients()))
        o = {n: self._order(q, n, c) for n in range(5)}
        return ca.Function("dem_jet_all_parametric", [q, c], _jet_all_outputs(lambda a, b: o[a + b][b]),
                           ["q", "c"], ["jet", "D", "E"])

    def parametric_jet(self) -> ca.Function:
        """``jet_p(q (2,), c (n,)) -> jet (6,)``: :attr:`jet` with the spline coefficients an input,
        differentiable twice in ``q`` (explicit derivative splines; its derivative in ``c`` is
        given as zero)."""
        return self._jet_p

    @cached_property
    def _jet_p(self) -> ca.Function:
        """The Function of :meth:`parametric_jet`."""
        return self._jet_function(parametric=True)

    def same_grid(self, other) -> bool:
        """True if ``other`` is a DEMTerrain on this grid (points, degree and origin), so that its
        :meth:`spline_coefficients` fit this terrain's :meth:`parametric_jet_derivatives`."""
        return (isinstance(other, DEMTerrain) and other.degree == self.degree
                and np.array_equal(other.x, self.x) and np.array_equal(other.y, self.y)
                and np.array_equal(other.origin, self.origin))

    # The simulators' fast path: on each knot span the spline is one polynomial, so one
    # table lookup (the span's coefficients) replaces the six to twenty derivative splines
    # per contact, and the jet and all its derivatives follow inside SX from the polynomial.
    @cached_property
    def _spans(self) -> dict:
        """The span table and how a point finds its span (see :meth:`span_arrays`)."""
        k = self.degree
        (tx, ty), C = self._knots, self._coeffs
        per_axis = []
        for t, grid in ((tx, self.x), (ty, self.y)):
            u = np.unique(t)
            a, b = u[:-1], u[1:]
            sig = np.arange(k + 1) / k
            pts = (a[:, None] + sig[None, :] * (b - a)[:, None]).ravel()
            B = bspline_basis(t, k, pts).reshape(len(a), k + 1, -1)
            # the basis functions that live on span m are m..m+k (end knots repeated k+1 times)
            idx = np.arange(len(a))[:, None] + np.arange(k + 1)[None, :]
            Bl = np.take_along_axis(B, idx[:, None, :], axis=2)  # (span, sample, local basis)
            V = np.vander(sig, k + 1, increasing=True)           # V[i, p] = sig_i**p
            A = np.linalg.solve(V[None], Bl)                     # (span, power, local basis)
            step = np.diff(grid)
            uniform = bool(np.allclose(step, step[0], rtol=1e-9, atol=0.0))
            per_axis.append((u, a, 1.0 / (b - a), A, uniform, float(grid[0]), float(step[0])))
        (ux, ax, ix, Ax, unx, x0, hx), (uy, ay, iy, Ay, uny, y0, hy) = per_axis
        nx, ny, n = len(ax), len(ay), (k + 1) ** 2
        W = np.lib.stride_tricks.sliding_window_view(C, (k + 1, k + 1))  # (spx, spy, i, j)
        # P[m, l] = Ax[m] W[m, l] Ay[l]^T, stored transposed so that the power of s runs fastest
        table = np.empty((nx, ny, n + 4))
        table[..., :n] = (Ay[None] @ (Ax[:, None] @ W).transpose(0, 1, 3, 2)).reshape(nx, ny, n)
        table[..., n], table[..., n + 1] = ax[:, None], ix[:, None]
        table[..., n + 2], table[..., n + 3] = ay[None, :], iy[None, :]
        return {"table": table.reshape(nx * ny, n + 4), "nx": nx, "ny": ny, "knots": (ux, uy),
                "uniform": unx and uny, "origin": (x0, y0), "step": (hx, hy),
                "off": (k + 1) // 2 - 1}  # on a uniform grid the first span covers off + 1 cells

    @property
    def spans_uniform(self) -> bool:
        """True if the grid is uniform on both axes (then :meth:`span_index` works on SX)."""
        return self._spans["uniform"]

    def span_index(self, q):
        """Number ``i * ny_spans + j`` (a float) of the knot span holding ``q`` (2,), clamped to the domain.

        On a uniform grid this is a closed form (SX or MX); otherwise ``q`` must
        be MX (a binary search through interpolants).
        """
        d = self._spans
        off = d["off"]
        if d["uniform"]:
            (x0, y0), (hx, hy) = d["origin"], d["step"]
            fi, fj = ca.floor((q[0] - x0) * (1.0 / hx)) - off, ca.floor((q[1] - y0) * (1.0 / hy)) - off
        else:
            fx, fy = self._span_lookup
            fi, fj = ca.floor(fx(q[0])), ca.floor(fy(q[1]))
        i = ca.fmin(ca.fmax(fi, 0), d["nx"] - 1)
        j = ca.fmin(ca.fmax(fj, 0), d["ny"] - 1)
        return i * d["ny"] + j

    @cached_property
    def _span_lookup(self) -> list:
        """The interpolants ``knot -> its number`` along x and y, for :meth:`span_index` off a uniform grid."""
        opts = {"lookup_mode": ["binary"]}
        return [ca.interpolant(f"dem_span_{a}", "linear", [u], np.arange(len(u), dtype=float), opts)
                for a, u in zip("xy", self._spans["knots"])]

    def span_rows(self) -> ca.Function:
        """``rows(k) -> c``: the coefficients of span number ``k`` (see :meth:`span_table`, :meth:`span_index`).

        A linear interpolant over the span numbers, read at an integer, returns
        a row of the table exactly (weights 1 and 0) at a cost that does not
        grow with the grid.  Called on a row of ``n`` numbers it returns ``n``
        columns.
        """
        return self._span_rows

    @cached_property
    def _span_rows(self) -> ca.Function:
        """The interpolant of :meth:`span_rows`."""
        tab = self._spans["table"]  # CasADi keeps its own copy (the compiled path reads this one)
        if len(tab) == 1:  # one span (a 4 x 4 bicubic grid): an interpolant needs two grid points
            tab = np.vstack([tab, tab])
        return ca.interpolant("dem_span_rows", "linear", [np.arange(len(tab), dtype=float)], tab.ravel(),
                              {"lookup_mode": ["exact"]})

    def span_arrays(self) -> dict:
        """The span table and how a point finds its span, as arrays (for compiled lookups).

        The rule is that of :meth:`span_index`, which :mod:`wmr_casadi.lookups`
        repeats in C.

        Returns
        -------
        dict
            ``table`` (nx * ny, (k + 1)**2 + 4): row ``i * ny + j`` for span
            ``(i, j)``, as :meth:`span_table` gives it; ``nx``, ``ny``;
            ``uniform``; on a uniform grid ``origin``, ``step`` and ``off``
            (``i = floor((x - x0) / hx) - off``, clamped); otherwise ``knots``
            (the distinct knots of each axis: ``i`` is the last with
            ``knot[i] <= x``, clamped).
        """
        d = self._spans
        return {"table": d["table"], "nx": d["nx"], "ny": d["ny"], "uniform": d["uniform"],
                "origin": d["origin"], "step": d["step"], "off": d["off"], "knots": d["knots"]}

    def span_table(self) -> ca.Function:
        """``span(q) -> c``: the polynomial piece of the spline on the knot span holding ``q``.

        ``c`` has ``(k + 1)**2 + 4`` entries for degree ``k``: the coefficients
        ``P[a, b]`` (``a`` fastest) of ``h = sum P[a, b] s**a t**b`` in the span's
        scaled coordinates ``s = (x - x0) * ix``, ``t = (y - y0) * iy`` (both in
        [0, 1] on the span), then ``x0, ix, y0, iy``.  Outside the domain it is
        the nearest span's.

        Returns
        -------
        casadi.Function
            ``q`` (2,) -> ``c`` ((k + 1)**2 + 4,).
        """
        q = ca.MX.sym("q", 2)
        return ca.Function("dem_span", [q], [self.span_rows()(self.span_index(q))], ["q"], ["c"])

    def span_jet(self, q, c):
        """The jet ``(h, hx, hy, hxx, hxy, hyy)`` at ``q`` (2,) from its span's coefficients ``c`` (see :meth:`span_table`).

        Works on SX: ``c`` is held constant, so derivatives of the result with
        respect to ``q`` are those of the spline inside the span (higher orders
        included).  Outside the domain (by more than 1e-9 span widths) the jet is
        zero, as :attr:`jet` gives.

        Returns
        -------
        casadi.SX, shape (6, 1)
        """
        k = self.degree
        n = (k + 1) ** 2
        s = (q[0] - c[n]) * c[n + 1]
        t = (q[1] - c[n + 2]) * c[n + 3]
        h = 0
        for b in range(k, -1, -1):  # Horner in t over Horner in s
            hb = 0
            for a in range(k, -1, -1):
                hb = hb * s + c[b * (k + 1) + a]
            h = h * t + hb
        g = ca.gradient(h, q)
        H = ca.jacobian(g, q)
        # inside the span up to round-off (the span is the nearest one to q): written
        # without the domain's numbers, so that compiled code serves any DEM
        tol = 1e-9
        inside = (s >= -tol) * (s <= 1 + tol) * (t >= -tol) * (t <= 1 + tol)
        return inside * ca.vertcat(h, g[0], g[1], H[0, 0], H[0, 1], H[1, 1])

    @staticmethod
    def _axis(a, key: str, degree: int, source: str) -> np.ndarray:
        arr = np.asarray(a)
        if arr.dtype.kind not in "iuf":
            raise InputTypeError(f"{source}: `{key}` must be an array of numbers, got dtype {arr.dtype}")
        if arr.ndim != 1:
            raise InputError(f"{source}: `{key}` must be one-dimensional, got shape {arr.shape}")
        arr = arr.astype(float)
        if len(arr) < degree + 1:
            raise InputError(f"{source}: `{key}` needs at least {degree + 1} points for a degree-{degree} "
                             f"spline, got {len(arr)}")
        check_axis_values(arr, key, source)
        return arr

    @classmethod
    def from_file(cls, path: str | Path, degree: int = 3, progress=None, **options) -> "DEMTerrain":
        """Load a DEM file of any format of :func:`wmr_casadi.grids.files.read_dem`.

        ``.npz`` (arrays ``x`` (nx,), ``y`` (ny,), ``z`` (nx, ny)), ``.npy``,
        ``.csv``, ``.asc`` (ESRI ASCII grid), ``.tif``/``.tiff`` (GeoTIFF);
        ``options`` (``origin``, ``spacing``, ``x``, ``y``, ``crop``,
        ``resample``, ``z_scale``, ``xy_scale``, ``band``, ``crs``,
        ``fill_holes``) are passed to ``read_dem``; any raster GDAL reads
        works with rasterio installed.  The terrain's :attr:`crs` is the
        file's (None for a file without one).
        """
        g = read_dem(path, **options)
        terrain = cls(g.x, g.y, g.z, degree=degree, source=str(path), progress=progress)
        terrain.crs = g.crs
        return terrain


    def show(self, *, exaggeration: float = 1.0, max_points: int | None = None):
        """The DEM as an interactive 3-D scene (plotly): its nodes in hillshade colours at equal axis
        scales (heights ``exaggeration`` times), in the file's coordinates; a grid of more than
        ``max_points`` nodes (default 400 000) is thinned for display, as the figure says.

        Parameters
        ----------
        exaggeration : float
            Factor on the heights as drawn.
        max_points : int, optional
            Most nodes drawn.

        Returns
        -------
        plotly.graph_objects.Figure

        Raises
        ------
        InputError
            Without plotly (``pip install 'wmr-casadi[explore]'``), or for a bad value.
        """
        from ..viz.scene import MAX_POINTS, Ground, plotly_objects, scene_figure
        plotly_objects("DEMTerrain.show()")
        ground = Ground.from_grid(self.x, self.y, self.z, MAX_POINTS if max_points is None else max_points,
                                  source="the DEM's nodes")
        return scene_figure(ground, origin=self.file_origin, crs=self.crs, exaggeration=exaggeration)
