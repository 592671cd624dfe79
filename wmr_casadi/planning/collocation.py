"""Radau collocation of the vehicle's kinematics: one interval's blocks and the NLP's variable layout.

:class:`IntervalBlock` collocates one interval of the planner's transcription (see
:mod:`wmr_casadi.planning.transcription`) on its local variables and builds, once, the Functions of its
residual and of its exact first and second derivatives; the NLP's are block copies of these.
:class:`VariableLayout` says where every block of the NLP's variable vector ``V`` sits, and which
entries of ``V`` are an interval's local variables.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from pathlib import Path

import casadi as ca
import numpy as np

from ..geometry.terrain import JetTerrain
from ..simulation import jit

__all__ = ["INTERVAL_VARIABLES", "JET_SIZE", "IntervalBlock", "VariableLayout", "compiled_interval",
           "compile_needed", "cache_entry", "lagrange_weights"]

#: The local variables of one interval, in the order of its vector ``w``: the interval's length
#: ``h`` (the NLP passes ``T / N``, its final time over the number of intervals, so that one block
#: serves every ``N``), the state
#: at the interval's first node, the states and algebraic states at the collocation points
#: (column-major), the inputs at both nodes, the state at the next node and the projection
#: multipliers of the closure at the next node and the separating lines ``(a_x, a_y, b)`` of the
#: obstacles (3 an obstacle).
INTERVAL_VARIABLES = ("T", "Xk", "Xc", "Zc", "Uk", "Uk1", "Xk1", "mu", "S")
#: Entries of a terrain height jet ``(h, hx, hy, hxx, hxy, hyy)`` at one contact.
JET_SIZE = 6


class IntervalBlock:
    """One interval of Radau collocation: its residual, the bounds and the derivative Functions.

    The residual holds, in order, the groups ``dynamics`` (collocation equations, (nx d,)),
    ``no-slip`` (the algebraic equations at the collocation points), ``continuity`` (next node =
    end of the collocation polynomial + ``G^T mu``, (nx,)), ``closure`` (the rigid closure
    residuals at the next node), ``tilt`` and ``steering`` (the joint angles at the check points
    between the nodes).

    On a spline terrain (one with ``jet_derivatives``) the height jets at the ``(d + 1) W``
    contact sites of the interval (the collocation points and the next node) are inputs of the
    Functions, with their first and second derivatives; the chain rule through them is written
    out here, since letting CasADi differentiate through the spline's call nodes costs ~50x more.

    Parameters
    ----------
    vehicle : Vehicle
    degree : int
        ``d``, the Radau collocation degree.
    check_points : int
        Points per interval, strictly between the nodes, where the tilts and the steering are bounded.
    obstacles : tuple
        The kind of each obstacle: ``('disc',)`` or ``('polygon', n_vertices)``
        (:attr:`~wmr_casadi.planning.obstacles.Obstacle.structure`); their numbers are the input ``O``.

    Attributes
    ----------
    tau : ndarray, shape (d+1,)
        0 and the Radau roots: where the collocation polynomial's values sit in the interval.
    sizes, offsets : dict
        Size of each of :data:`INTERVAL_VARIABLES` and its first index in ``w``.
    n_vars : int
        Size of ``w``.
    n_residuals : int
        Size of the residual ``c``.
    groups : list of (str, int, int)
        Name, start and stop of each residual group in ``c``.
    uses_jets : bool
        Whether the terrain's height jets enter as inputs.
    sites : list of int, length n_sites
        Index in ``w`` of ``ug`` at each contact site (``vg`` follows): collocation points first,
        then the next node, wheels in order at each.  Empty without jets (``n_sites = 0``).
    residual : Function
        ``(w (n_vars,), jets (6, n_sites), O (n_obstacle_data,)) -> c (n_residuals,)``; ``O`` holds the
        obstacles' numbers (:attr:`~wmr_casadi.planning.obstacles.Obstacle.data`, in order).
    jacobian : Function
        ``(w, jets, D (12, n_sites), O) -> nonzeros of dc/dw`` at ``(jac_rows, jac_cols)``; ``D`` is
        the derivative of each site's jet in its ``(ug, vg)`` (terrain ``jet_derivatives``).
    hessian : Function
        ``(w, lam (n_residuals,), jets, D, E (18, n_sites), O) -> nonzeros of the upper triangle of
        the Hessian of lam . c`` at ``(hess_rows, hess_cols)``; ``E`` holds the second derivatives.
    jac_rows, jac_cols, hess_rows, hess_cols : ndarray of int
    """

    def __init__(self, vehicle, degree: int, check_points: int, obstacles: tuple = ()):
        lay = vehicle.layout
        nx, nz, nu, d = vehicle.nx, vehicle.nz, vehicle.nu, degree
        roots = ca.collocation_points(d, "radau")
        self.tau = tau = np.r_[0.0, roots]
        C, D, _ = ca.collocation_coeff(roots)  # (d+1, d) derivative and (d+1,) end-point weights
        C, D = np.array(C), np.array(D).ravel()
        extra = (np.arange(check_points) + 0.5) / check_points
        lagrange = lagrange_weights(tau, extra)  # weights at the check points (d+1, ne)

        T = ca.SX.sym("T")
        Xk, Xk1 = ca.SX.sym("Xk", nx), ca.SX.sym("Xk1", nx)
        Xc, Zc = ca.SX.sym("Xc", nx, d), ca.SX.sym("Zc", nz, d)
        Uk, Uk1 = ca.SX.sym("Uk", nu), ca.SX.sym("Uk1", nu)
        mu = ca.SX.sym("mu", lay.n_rigid_closure)
        self.obstacles = tuple(tuple(o) for o in obstacles)
        S = ca.SX.sym("S", 3 * len(self.obstacles))
        O = ca.SX.sym("O", sum(3 if o[0] == "disc" else 2 * o[1] for o in self.obstacles))
        parts = dict(zip(INTERVAL_VARIABLES, (T, Xk, ca.vec(Xc), ca.vec(Zc), Uk, Uk1, Xk1, mu, S)))
        self.sizes = {name: int(e.numel()) for name, e in parts.items()}
        self.offsets = dict(zip(INTERVAL_VARIABLES, np.cumsum([0] + list(self.sizes.values())[:-1]).tolist()))
        w = ca.vertcat(*parts.values())
        self.n_vars = int(w.numel())

        self.uses_jets = isinstance(vehicle.terrain, JetTerrain)
        n_wheels = lay.n_wheels
        points = [self.offsets["Xc"] + j * nx for j in range(d)] + [self.offsets["Xk1"]]
        self.sites = [p + k for p in points for k in lay.contact_sites] if self.uses_jets else []
        self.n_sites = len(self.sites)
        jets = ca.SX.sym("jets", JET_SIZE, self.n_sites)
        # the jets of the wheels at point j (collocation point, or the next node for j = d)
        jets_at = (lambda j: [jets[:, j * n_wheels + i] for i in range(n_wheels)]) if self.uses_jets \
            else (lambda j: None)

        h = T  # the interval's length (T / N in the NLP)
        Zall = ca.horzcat(Xk, Xc)
        coll, alg = [], []
        for j in range(d):
            uj = Uk + (Uk1 - Uk) * tau[j + 1]
            kin = vehicle.kinematics(Xc[:, j], Zc[:, j], uj, jets_at(j))
            coll.append(ca.mtimes(Zall, ca.DM(C[:, j])) - h * kin["xdot"])
            alg.append(kin["alg"])
        closure = vehicle.kinematics(Xk1, ca.SX.zeros(nz), ca.SX.zeros(nu), jets_at(d))["closure"]
        closure = closure[lay.n_distance_closure:]
        G = ca.jacobian(closure, Xk1)
        cont = Xk1 - ca.mtimes(Zall, ca.DM(D)) - ca.mtimes(G.T, mu)
        tilt_extra = ca.vec(ca.mtimes(Zall[lay.joint_states("tilt"), :], ca.DM(lagrange)))
        steer_extra = ca.vec(ca.mtimes(Zall[lay.joint_states("steer"), :], ca.DM(lagrange)))
        blocks = [("dynamics", ca.vertcat(*coll)), ("no-slip", ca.vertcat(*alg)), ("continuity", cont),
                  ("closure", closure), ("tilt", tilt_extra), ("steering", steer_extra)]
        # obstacles: one separating line a . q = b per obstacle and interval, |a| <= 1, with every contact
        # point at the nodes, collocation points and check points at least the margin on one side (a . q - b
        # <= -margin, in the bounds) and the obstacle on the other: the footprint (their convex hull) then
        # keeps the margin from the obstacle over the whole interval
        ground = [r for i in range(lay.n_wheels) for r in (5 * i + 2, 5 * i + 3)]
        points = ca.horzcat(Zall, Xk1)[ground, :]
        points = ca.horzcat(points, ca.mtimes(Zall[ground, :], ca.DM(lagrange)))
        self.obstacle_rows, start_o = [], 0
        for j, o in enumerate(self.obstacles):
            a, b = S[3 * j:3 * j + 2], S[3 * j + 2]
            foot = ca.vec(ca.mtimes(ca.kron(ca.DM.eye(lay.n_wheels), a.T), points) - b)
            if o[0] == "disc":
                side = ca.dot(a, O[start_o:start_o + 2]) - b - O[start_o + 2]
                start_o += 3
            else:
                V = ca.reshape(O[start_o:start_o + 2 * o[1]], 2, o[1])
                side = (ca.mtimes(a.T, V) - b).T
                start_o += 2 * o[1]
            blocks.append((f"obstacle {j + 1}", ca.vertcat(foot, side, ca.dot(a, a))))
            self.obstacle_rows.append((int(foot.numel()), int(side.numel())))
        c = ca.vertcat(*[e for _, e in blocks])
        self.n_residuals = int(c.numel())
        self.groups, start = [], 0
        for name, e in blocks:
            self.groups.append((name, start, start + int(e.numel())))
            start += int(e.numel())

        lam = ca.SX.sym("lam", self.n_residuals)
        Ds, Es = ca.SX.sym("D", 2 * JET_SIZE, self.n_sites), ca.SX.sym("E", 3 * JET_SIZE, self.n_sites)
        # L is linear in each of T (through h), the algebraic states, the inputs and mu, and has no
        # products among the last three: the columns of T, of the states at the collocation points
        # and the next node (and of the jets) give the whole Hessian
        nonlinear = [i for name in ("T", "Xc", "Xk1", "S") for i in range(self.offsets[name],
                                                                     self.offsets[name] + self.sizes[name])]
        if self.uses_jets:
            Jc, Hc = self._jet_chain_rule(c, w, lam, jets, Ds, Es, nonlinear)
        else:
            Jc = ca.jacobian(c, w)
            Hc = ca.triu(_hessian_from_columns(ca.dot(lam, c), w, nonlinear))
        self.jac_rows, self.jac_cols = (np.asarray(a, int) for a in Jc.sparsity().get_triplet())
        self.hess_rows, self.hess_cols = (np.asarray(a, int) for a in Hc.sparsity().get_triplet())
        self.residual = ca.Function("interval_residual", [w, jets, O], [c])
        # common-subexpression elimination makes the big derivative blocks ~25% cheaper
        self.jacobian = ca.Function("interval_jacobian", [w, jets, Ds, O], [ca.vertcat(*Jc.nonzeros())],
                                    {"cse": True})
        self.hessian = ca.Function("interval_hessian", [w, lam, jets, Ds, Es, O], [ca.vertcat(*Hc.nonzeros())],
                                   {"cse": True})

    def _jet_chain_rule(self, c, w, lam, jets, Ds, Es, nonlinear: list):
        """Jacobian ``dc/dw`` and upper Hessian of ``lam . c`` in ``w``, through the jets' dependence on ``w``."""
        n, jv = self.n_vars, ca.vec(jets)
        # B = d jets / d w: jet entry i of site s depends on (ug, vg) of that site
        B = ca.SX(JET_SIZE * self.n_sites, n)
        for si, li in enumerate(self.sites):
            for i in range(JET_SIZE):
                B[JET_SIZE * si + i, li] = Ds[2 * i, si]
                B[JET_SIZE * si + i, li + 1] = Ds[2 * i + 1, si]
        Jc = ca.jacobian(c, w) + ca.mtimes(ca.jacobian(c, jv), B)
        Lg = ca.dot(lam, c)
        y = ca.vertcat(w, jv)
        Hy = _hessian_from_columns(Lg, y, nonlinear + list(range(n, n + JET_SIZE * self.n_sites)))
        gJ = ca.gradient(Lg, jv)
        HwJB = ca.mtimes(Hy[:n, n:], B)
        Hfull = Hy[:n, :n] + HwJB + HwJB.T + ca.mtimes([B.T, Hy[n:, n:], B])
        # the jets' own curvature in (ug, vg), weighted by the gradient of L in the jets
        Msite = ca.SX(n, n)
        for si, li in enumerate(self.sites):
            for i in range(JET_SIZE):
                g_i = gJ[JET_SIZE * si + i]
                exx, exy, eyy = Es[3 * i, si], Es[3 * i + 1, si], Es[3 * i + 2, si]
                Msite[li, li] += g_i * exx
                Msite[li, li + 1] += g_i * exy
                Msite[li + 1, li] += g_i * exy
                Msite[li + 1, li + 1] += g_i * eyy
        return Jc, ca.triu(Hfull + Msite)

    def bounds(self, tilt, steering, margin: float = 0.0):
        """Lower and upper bounds of the residual, shape (n_residuals,) each: the tilt and steering
        groups within ``+-tilt`` and ``+-steering``; each obstacle's group: the contact points at least
        ``margin`` (m) on their side of the separating line, the obstacle on the other, ``|a|^2 <= 1``;
        every other group zero.

        ``tilt`` and ``steering`` are one bound for every joint of the kind (float) or one a joint
        (array, shape (n_tilt,) or (n_steer,), in state order)."""
        bound = {"tilt": tilt, "steering": steering}
        lower, upper = [], []
        rows = dict(zip((f"obstacle {j + 1}" for j in range(len(self.obstacles))), self.obstacle_rows))
        for name, _, _ in self.groups:
            if name in rows:
                nf, ns = rows[name]
                lower.append(np.r_[np.full(nf, -np.inf), np.zeros(ns), -np.inf])
                upper.append(np.r_[np.full(nf, -margin), np.full(ns, np.inf), 1.0])
            else:
                upper.append(self.group_values(name, bound.get(name, 0.0)))
                lower.append(-upper[-1])
        return np.concatenate(lower), np.concatenate(upper)

    def group_values(self, name: str, values) -> np.ndarray:
        """``values`` (a float, or one a joint of the group 'tilt' or 'steering') at every row of the
        group ``name``, shape (rows,): the rows hold the joints at each check point in turn."""
        a, b = next((a, b) for n, a, b in self.groups if n == name)
        per = np.atleast_1d(np.asarray(values, float))
        return np.full(b - a, float(per[0])) if per.size == 1 else np.tile(per, (b - a) // max(per.size, 1))


def lagrange_weights(tau, points) -> np.ndarray:
    """Weights of the Lagrange polynomial through the nodes ``tau`` (d+1,) at ``points`` (m,), in
    interval units: shape (d+1, m); a polynomial with values ``Y`` (n, d+1) at ``tau`` is ``Y @ W`` there."""
    tau, points = np.asarray(tau, float), np.atleast_1d(np.asarray(points, float))
    n = len(tau)
    return np.array([[np.prod([(te - tau[m]) / (tau[r] - tau[m]) for m in range(n) if m != r]) for te in points]
                     for r in range(n)])


#: The attributes of an :class:`IntervalBlock` besides its Functions, as the disk cache keeps them.
_BLOCK_FIELDS = ("tau", "sizes", "offsets", "n_vars", "uses_jets", "sites", "n_sites", "n_residuals", "groups",
                 "obstacles", "obstacle_rows", "jac_rows", "jac_cols", "hess_rows", "hess_cols")
#: The modules whose code makes the interval's graph: a change to any of them invalidates the cache.
_GRAPH_SOURCES = ("planning/collocation.py", "models/vehicle.py", "models/description.py", "geometry/contact.py",
                  "geometry/surfaces.py", "geometry/terrain.py", "layout.py")


def _block_key(vehicle, degree: int, check_points: int, obstacles: tuple) -> str:
    """Hash of everything an interval block of a spline terrain depends on: the vehicle description,
    ``d``, the check points, the obstacles' kinds, the terrain class, the code that builds the graph and
    CasADi's version."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    desc = vehicle.description
    h.update(repr((repr(desc.wheels), desc.gamma, desc.slip, type(vehicle.terrain).__name__, degree,
                   check_points, tuple(tuple(o) for o in obstacles), ca.__version__)).encode())
    for name in _GRAPH_SOURCES:
        h.update((root / name).read_bytes())
    return h.hexdigest()[:32]


def cache_entry(vehicle, degree: int, check_points: int, obstacles: tuple) -> Path:
    """The disk-cache file of the compiled interval block for these arguments (:func:`compiled_interval`)."""
    return jit.cache_dir() / "planner" / f"{_block_key(vehicle, degree, check_points, obstacles)}.npz"


def compile_needed(vehicle, degree: int, check_points: int, obstacles: tuple = ()) -> float | None:
    """Whether :func:`compiled_interval` will compile the block for these arguments, and for about how
    long: None if the disk cache holds it (or nothing is compiled), else the seconds the last
    compile here took (60 if none was timed yet).

    Parameters
    ----------
    vehicle : Vehicle
    degree, check_points : int
    obstacles : tuple
        As for :class:`IntervalBlock`.

    Returns
    -------
    float or None
    """
    if not (isinstance(vehicle.terrain, JetTerrain) and jit.jit_enabled()) or \
            cache_entry(vehicle, degree, check_points, obstacles).is_file():
        return None
    try:
        return float((jit.cache_dir() / "planner" / COMPILE_TIME_FILE).read_text())
    except (OSError, ValueError):
        return 60.0


#: The file in the cache's planner folder that holds how long the last block compile took (s).
COMPILE_TIME_FILE = "last_compile_seconds"


def compiled_interval(vehicle, degree: int, check_points: int, obstacles: tuple = ()) -> IntervalBlock:
    """The interval block with its Functions compiled to C, from the disk cache when it holds them.

    On a spline terrain (height jets as inputs) the block depends on the vehicle description and the
    transcription only, so its compiled library and attributes are cached together
    (``<jit cache>/planner/KEY.npz``, beside the libraries of :mod:`wmr_casadi.simulation.jit`):
    a second build loads them without building the graph.  The residual's library also holds its
    Jacobian, so that CasADi can differentiate the NLP's constraints through it.  Elsewhere (an
    analytic terrain's graph is part of the block), or without a compiler or with ``WMR_JIT=0``,
    the block is built as :class:`IntervalBlock` and left uncompiled.

    Parameters
    ----------
    vehicle : Vehicle
    degree, check_points : int
    obstacles : tuple
        As for :class:`IntervalBlock`.

    Returns
    -------
    IntervalBlock
    """
    if not (isinstance(vehicle.terrain, JetTerrain) and jit.jit_enabled()):
        return IntervalBlock(vehicle, degree, check_points, obstacles)
    meta = cache_entry(vehicle, degree, check_points, obstacles)
    names = ("interval_residual", "interval_jacobian", "interval_hessian")
    if meta.is_file():
        try:
            with np.load(meta, allow_pickle=False) as data:
                lib = str(data["library"])
                attrs = json.loads(str(data["attributes"]))
                arrays = {k: np.asarray(data[k], int) for k in ("jac_rows", "jac_cols", "hess_rows", "hess_cols")}
            if jit.verified(lib):
                block = IntervalBlock.__new__(IntervalBlock)
                for k, v in attrs.items():
                    setattr(block, k, v)
                block.tau = np.asarray(attrs["tau"], float)
                block.groups = [tuple(g) for g in attrs["groups"]]
                block.obstacles = tuple(tuple(o) for o in attrs["obstacles"])
                block.obstacle_rows = [tuple(r) for r in attrs["obstacle_rows"]]
                for k, v in arrays.items():
                    setattr(block, k, v)
                block.residual, block.jacobian, block.hessian = (ca.external(n, lib) for n in names)
                return block
        except (OSError, KeyError, ValueError, RuntimeError):
            pass  # a damaged or stale entry: build again
    tic = time.perf_counter()
    block = IntervalBlock(vehicle, degree, check_points, obstacles)
    funcs, lib = jit.compiled_library([block.residual, block.residual.jacobian(), block.jacobian, block.hessian],
                                      "wmr_plan")
    if lib is None:
        return block
    with contextlib.suppress(OSError):   # the estimate compile_needed gives next time
        meta.parent.mkdir(parents=True, exist_ok=True)
        (meta.parent / COMPILE_TIME_FILE).write_text(f"{time.perf_counter() - tic:.1f}")
    block.residual, _, block.jacobian, block.hessian = funcs
    attrs = {k: getattr(block, k) for k in _BLOCK_FIELDS if k not in ("jac_rows", "jac_cols", "hess_rows", "hess_cols")}
    attrs["tau"] = [float(t) for t in block.tau]
    meta.parent.mkdir(parents=True, exist_ok=True)
    tmp = meta.with_suffix(f".{os.getpid()}.{id(block)}.tmp.npz")  # written whole, then renamed
    np.savez(tmp, library=np.array(lib), attributes=np.array(json.dumps(attrs)),
             **{k: getattr(block, k) for k in ("jac_rows", "jac_cols", "hess_rows", "hess_cols")})
    tmp.replace(meta)
    return block


def _hessian_from_columns(L, y, cols: list):
    """Hessian of the scalar ``L`` in ``y`` when every second derivative involves ``y[cols]``.

    The other variables enter ``L`` linearly, so their block of the Hessian is zero and the
    full Hessian follows by symmetry from its columns ``cols`` (fewer AD directions).
    """
    n = y.numel()
    g = ca.gradient(L, y)
    Hc = ca.jacobian(g, y[cols])            # (n, len(cols))
    E = ca.DM(ca.Sparsity.triplet(n, len(cols), cols, list(range(len(cols)))), 1.0)  # embeds columns
    A = ca.mtimes(Hc, E.T)                  # columns cols of H, zero elsewhere
    S = ca.mtimes([E, Hc[cols, :], E.T])    # the (cols, cols) block, counted twice below
    return A + A.T - S


class VariableLayout:
    """Where each block of the NLP's variable vector ``V = (T, X, XC, ZC, U, MU, S)`` sits.

    Each block is a matrix stored column-major: ``T`` (1, 1) the final time, ``X`` (nx, N+1) the
    states at the nodes, ``XC`` (nx, N d) and ``ZC`` (nz, N d) the states and algebraic states at
    the collocation points (interval-major), ``U`` (nu, N+1) the inputs at the nodes, ``MU``
    (n_rigid_closure, N) the closure projection multipliers of each interval, ``S`` (3 n_obstacles, N)
    the separating line ``(a_x, a_y, b)`` of each obstacle in each interval.

    Parameters
    ----------
    vehicle : Vehicle
    intervals : int
        ``N``.
    degree : int
        ``d``.
    obstacles : int
        Number of obstacles.

    Attributes
    ----------
    shapes : list of (str, (int, int))
        Name and shape of each block, in the order of ``V``.
    offsets : dict
        First index of each block in ``V``.
    size : int
        Size of ``V``.
    interval_index : ndarray of int, shape (n_vars, N)
        Column ``k``: the index in ``V`` of each entry of interval ``k``'s local variables ``w``
        (in the order of :data:`INTERVAL_VARIABLES`).
    """

    def __init__(self, vehicle, intervals: int, degree: int, obstacles: int = 0):
        N, d = intervals, degree
        self.intervals, self.degree = N, d
        self.shapes = [("T", (1, 1)), ("X", (vehicle.nx, N + 1)), ("XC", (vehicle.nx, N * d)),
                       ("ZC", (vehicle.nz, N * d)), ("U", (vehicle.nu, N + 1)),
                       ("MU", (vehicle.layout.n_rigid_closure, N)), ("S", (3 * obstacles, N))]
        self.offsets, start = {}, 0
        for name, (rows, cols) in self.shapes:
            self.offsets[name] = start
            start += rows * cols
        self.size = start
        self.interval_index = np.stack([self._interval_entries(k) for k in range(N)], 1)

    def columns(self, name: str, cols) -> np.ndarray:
        """Indices in ``V`` of the entries of columns ``cols`` (an int or a sequence) of block ``name``."""
        rows = dict(self.shapes)[name][0]
        return np.concatenate([self.offsets[name] + k * rows + np.arange(rows) for k in np.atleast_1d(cols)])

    def _interval_entries(self, k: int) -> np.ndarray:
        d = self.degree
        collocation = range(k * d, (k + 1) * d)
        where = {"T": self.columns("T", 0), "Xk": self.columns("X", k), "Xc": self.columns("XC", collocation),
                 "Zc": self.columns("ZC", collocation), "Uk": self.columns("U", k),
                 "Uk1": self.columns("U", k + 1), "Xk1": self.columns("X", k + 1), "mu": self.columns("MU", k),
                 "S": self.columns("S", k)}
        return np.concatenate([where[name] for name in INTERVAL_VARIABLES])

    def interval_variables(self, V):
        """The local variables of every interval, as a matrix (n_vars, N) of entries of ``V`` (size,)."""
        return ca.reshape(V[self.interval_index.ravel(order="F").tolist()], self.interval_index.shape[0],
                          self.intervals)

    def site_index(self, sites: list) -> np.ndarray:
        """Indices in ``V`` of ``(ug, vg)`` at the local ``sites`` of every interval, shape (2, N len(sites)),
        interval-major (the columns of interval 0 first)."""
        idx = self.interval_index
        return np.stack([np.stack([idx[li, k], idx[li + 1, k]]) for k in range(self.intervals) for li in sites], 1)

    def pack(self, parts: dict) -> np.ndarray:
        """``V`` (size,) from its blocks ``parts`` (name -> array of the block's shape)."""
        return np.concatenate([np.ravel(np.asarray(parts[k], float), order="F") for k, _ in self.shapes])

    def unpack(self, v: np.ndarray) -> dict:
        """The blocks of ``v`` (size,): name -> array of the block's shape."""
        return {name: np.asarray(v[self.offsets[name]:self.offsets[name] + rows * cols]).reshape((rows, cols),
                                                                                                  order="F")
                for name, (rows, cols) in self.shapes}
