"""The DAE as the integrators take it, built from a simulator's equations.

On a spline terrain the DAE's Jacobian goes through the span polynomials and is handed to the
integrator explicitly (:func:`spline_dae`), compiled to C where a compiler is found; a model whose
algebraic equations are linear in the velocity unknowns can be integrated as an ODE with them solved
for (:func:`eliminate_linear`); and the contact-event loop's root finding integrates the DAE rescaled to
a unit interval (:func:`scaled_dae`).
"""
from __future__ import annotations

import casadi as ca

from . import lookups
from ..errors import InputError
from .jit import compiled, compiled_on_demand

__all__ = ["eliminate_linear", "spline_dae", "scaled_dae"]


def eliminate_linear(x, z, u, ode, alg):
    """The right-hand side and its Jacobians with the algebraic states solved for.

    ``alg`` must be linear in ``z``: ``alg = A z - b`` with ``A = d alg / dz`` and
    ``b = -alg(z = 0)`` functions of ``x`` and ``u`` only.  Then ``z = A^-1 b`` (a
    symbolic QR on the structure of ``A``, in SX so that it compiles with the model)
    and, by the implicit function theorem, ``dz/dx = -A^-1 d alg/dx`` and
    ``dz/du = -A^-1 d alg/du`` at that ``z``: one factorisation serves all of them, and
    the Jacobian costs a third of the operations that AD through the solve would.

    Parameters
    ----------
    x : casadi.SX, shape (nx, 1)
    z : casadi.SX, shape (nz, 1)
    u : casadi.SX, shape (nu, 1)
    ode : casadi.SX, shape (nx, 1)
        ``x' = ode(x, z, u)``.
    alg : casadi.SX, shape (nz, 1)
        ``0 = alg(x, z, u)``, linear in ``z``.

    Returns
    -------
    f : casadi.SX, shape (nx, 1)
        ``ode(x, z(x, u), u)``.
    f_x : casadi.SX, shape (nx, nx)
    f_u : casadi.SX, shape (nx, nu)
    z_of_x : casadi.SX, shape (nz, 1)
        ``z(x, u)``.
    """
    nx = x.numel()
    A = ca.jacobian(alg, z)
    b = -ca.substitute(alg, z, ca.DM.zeros(z.numel()))
    if ca.depends_on(b, z):  # z inside a call node that substitute() does not reach
        raise InputError("eliminate_linear: `alg` at z = 0 still depends on z (a call node takes z); "
                         "build it without call nodes in z")
    rhs = ca.horzcat(b, -ca.jacobian(alg, x), -ca.jacobian(alg, u))
    Z = ca.solve(A, rhs)
    zs, Sx, Su = Z[:, 0], Z[:, 1:1 + nx], Z[:, 1 + nx:]
    oz = ca.jacobian(ode, z)
    f, fx, fu = ca.substitute([ode, ca.jacobian(ode, x) + ca.mtimes(oz, Sx), ca.jacobian(ode, u) + ca.mtimes(oz, Su)],
                              [z], [zs])
    return f, fx, fu, zs


def spline_dae(terrain, x, z, t, p, ode, alg, jets, sites, u=None, signals=(), jit: bool = False,
               eliminate: bool = False) -> dict:
    """A DAE on a spline terrain whose Jacobian is handed to the integrator explicitly.

    ``ode`` and ``alg`` are SX expressions of ``x``, ``z``, ``t``, ``p``, of
    the inputs ``u`` (if given; their values are the ``signals``, a sequence of
    :class:`~wmr_casadi.signals.Signal`, at time ``t + p[0]``) and of the
    terrain's height jets ``jets`` (6, ns) at ``ns`` contact sites; site ``k``
    sits at ``(x[sites[k]], x[sites[k] + 1])``.

    On each knot span the spline is one polynomial, so each site costs one
    table lookup that returns the span's coefficients; the jets are written in
    SX from them (:meth:`~wmr_casadi.terrain.DEMTerrain.span_jet`) and the
    Jacobian is the SX Jacobian with the coefficients held constant, exact
    inside a span.  (Evaluating six derivative B-splines per site, and up to
    twenty for the Jacobian, cost more than the rest of the model.)

    With ``jit`` and a C compiler the residual and its Jacobian are each one
    compiled function that the integrator calls directly, the span lookup and
    the input signals included (:mod:`wmr_casadi.lookups`: the DEM's table and
    the signals' numbers are read in place, so one library serves any DEM and
    any inputs).  This keeps CasADi's virtual machine out of the integrator's
    loop, where it took a sixth of a run.  Otherwise the lookup is an
    interpolant call (:meth:`~wmr_casadi.terrain.DEMTerrain.span_rows`) and
    the model runs in the virtual machine: the same numbers, slower.

    With ``eliminate`` (``alg`` linear in ``z``), ``z`` is solved for inside the
    model (:func:`eliminate_linear`) and the result is an ODE in ``x`` alone,
    its Jacobian ``df/dx + df/dz dz/dx`` taken through the span polynomials as
    above.

    Returns
    -------
    dict
        An MX DAE (``x``, ``z``, ``p``, ``t``, ``ode``, ``alg``) for
        :func:`casadi.integrator` (with ``expand`` False).
    """
    nx, nz, ns = x.numel(), z.numel(), len(sites)
    if u is None:
        u = ca.SX.sym("u", 0)
    nu = u.numel()
    if len(signals) != nu:
        raise InputError(f"spline_dae: {len(signals)} signals for {nu} inputs")
    m = terrain.span_arrays()["table"].shape[1]
    C = ca.SX.sym("c", m, ns)
    local = ca.horzcat(*[terrain.span_jet(x[i:i + 2], C[:, k]) for k, i in enumerate(sites)])
    ode, alg = ca.substitute([ode, alg], [ca.vec(jets)], [ca.vec(local)])
    dudt, dudp = ca.SX.sym("dudt", nu), ca.SX.sym("dudp", nu, p.numel())
    blocks = {}  # the Jacobian's blocks as separate outputs: no slicing outside the compiled code
    if eliminate:
        ode, Jx, Ju, _ = eliminate_linear(x, z, u, ode, alg)
        z, alg = ca.SX.sym("z", 0), ca.SX(0, 1)
        nz = 0
        blocks.update({("ode", "x"): Jx, ("ode", "t"): ca.mtimes(Ju, dudt), ("ode", "p"): ca.mtimes(Ju, dudp)})
    else:
        for o, e in (("ode", ode), ("alg", alg)):
            Ju = ca.jacobian(e, u)
            blocks.update({(o, "x"): ca.jacobian(e, x), (o, "z"): ca.jacobian(e, z),
                           (o, "t"): ca.mtimes(Ju, dudt), (o, "p"): ca.mtimes(Ju, dudp)})
    keys = sorted(blocks)
    name = "ode_spans" if eliminate else "dae_spans"

    def spans(cse: bool) -> tuple:
        # with cse (a tenth of a second for the Jacobian) only where they are built; without, they
        # identify the compiled model in the cache (jit.compiled_on_demand)
        return (ca.Function(name, [x, z, u, C], [ode, alg], {"cse": cse}),
                ca.Function(name + "_jac", [x, z, u, dudt, dudp, C], [blocks[k] for k in keys], {"cse": cse}))

    tm, xm, zm, pm = ca.MX.sym("t"), ca.MX.sym("x", nx), ca.MX.sym("z", nz), ca.MX.sym("p", p.numel())
    ins, size = ["t", "x", "z", "p"], {"t": 1, "x": nx, "z": nz, "p": p.numel()}
    rows = {"ode": nx, "alg": nz}
    parts = (terrain, sites, spans, keys, tm, xm, zm, pm, ins, size, rows)
    ext = lookups.externals(m, ns, nu) if jit else None
    out = None if ext is None else _compiled_spline_dae(*parts, ext, signals, (m, ns, nu))
    if out is None:
        # the inputs and, on a uniform grid, the span numbers in one small SX Function: each node
        # of the MX graph costs about as much as a hundred SX operations
        u_expr = ca.vertcat(*[s.expr(t + p[0]) for s in signals]) if nu else ca.SX(0, 1)
        idx = [ca.horzcat(*[terrain.span_index(x[i:i + 2]) for i in sites])] if terrain.spans_uniform else []
        f_pre = ca.Function("dae_inputs", [t, p, x], [u_expr, ca.jacobian(u_expr, t), ca.jacobian(u_expr, p)] + idx)
        pre = f_pre(tm, pm, xm)
        if not idx:
            pre.append(ca.horzcat(*[terrain.span_index(xm[i:i + 2]) for i in sites]))
        out = _vm_spline_dae(*parts, pre, jit)
    if not nz:
        out.pop("z")
        out.pop("alg")
    return out


def _jac_outputs(blocks: dict, ins, size, rows) -> tuple[list, list]:
    """The Jacobian's outputs in CasADi's order (output-major), structural zeros where there is no block."""
    outs, names = [], []
    for o in rows:
        for i in ins:
            outs.append(blocks.get((o, i), ca.MX(rows[o], size[i])))
            names.append(f"jac_{o}_{i}")
    return outs, names


def _compiled_spline_dae(terrain, sites, spans, keys, tm, xm, zm, pm, ins, size, rows, ext, signals, dims):
    """The DAE as one compiled external ``wmr_dae(t, x, z, p, dem, sig)``, its library holding ``jac_wmr_dae``
    (CasADi's rule for an external's Jacobian); None if compiling failed.  From the cache, its graph
    is not built (:func:`~wmr_casadi.simulation.jit.compiled_on_demand`)."""
    name = "wmr_dae" if rows["alg"] else "wmr_ode"

    def build() -> list:
        f_res, f_jac = spans(True)
        rows_of, signals_at = ext
        dem, sig = ca.MX.sym("dem"), ca.MX.sym("sig")
        T = tm + pm[0]
        if dims[2]:
            uv, du = signals_at(T, sig)
        else:
            uv, du = ca.MX(0, 1), ca.MX(0, 1)
        Cm = rows_of(ca.horzcat(*[xm[i:i + 2] for i in sites]), dem)
        o_ode, o_alg = f_res(xm, zm, uv, Cm)
        blocks = dict(zip(keys, f_jac(xm, zm, uv, du, ca.mtimes(du, ca.jacobian(T, pm)), Cm)))
        # the nominal outputs are not used: declared structurally empty, so that CasADi need not
        # evaluate the residual before each Jacobian
        seeds = [ca.MX.sym("out_ode", ca.Sparsity(rows["ode"], 1)), ca.MX.sym("out_alg", ca.Sparsity(rows["alg"], 1))]
        ins6, size6 = ins + ["dem", "sig"], dict(size, dem=1, sig=1)
        outs, names = _jac_outputs(blocks, ins6, size6, rows)
        res = ca.Function(name, [tm, xm, zm, pm, dem, sig], [o_ode, o_alg], ins6, ["ode", "alg"])
        jac = ca.Function("jac_" + name, [tm, xm, zm, pm, dem, sig] + seeds, outs, ins6 + ["out_ode", "out_alg"],
                          names)
        return [res, jac]

    funs, lib = compiled_on_demand([name, "jac_" + name], spans(False), build, "wmr_dae", lookups.source(*dims),
                                   repr((list(sites), keys, dims, rows, size)))
    if lib is None:
        return None
    o = funs[0](tm, xm, zm, pm, lookups.register_span_table(lib, terrain.span_arrays(), owner=terrain),
                lookups.register_signals(lib, signals))
    return {"x": xm, "p": pm, "t": tm, "ode": o[0], "z": zm, "alg": o[1]}


def _vm_spline_dae(terrain, sites, spans, keys, tm, xm, zm, pm, ins, size, rows, pre, compile_model):
    """The DAE with the lookup an interpolant call and a custom Jacobian, in CasADi's virtual machine
    (its SX parts compiled if ``compile_model``); ``pre`` holds the inputs, their derivatives and the span numbers."""
    f_res, f_jac = spans(True)
    if compile_model:
        f_res, f_jac = compiled([f_res, f_jac], "wmr_dae")
    uv, du_dt, du_dp, k = pre
    Cm = terrain.span_rows().map(len(sites))(k)  # one Map node: cheaper than ns calls
    o_ode, o_alg = f_res(xm, zm, uv, Cm)
    blocks = dict(zip(keys, f_jac(xm, zm, uv, du_dt, du_dp, Cm)))
    um = ca.MX.sym("u", 0)
    ins5, size5 = ins + ["u"], dict(size, u=0)
    rows4 = dict(rows, quad=0, zero=0)
    outs, names = _jac_outputs(blocks, ins5, size5, rows4)
    seeds = [ca.MX.sym("o_" + o, n) for o, n in rows4.items()]
    jac = ca.Function("jac_dae", [tm, xm, zm, pm, um] + seeds, outs,
                      ins5 + ["out_ode", "out_alg", "out_quad", "out_zero"], names)
    inner = ca.Function("dae", [tm, xm, zm, pm, um], [o_ode, o_alg, ca.MX(0, 1), ca.MX(0, 1)], ins5,
                        ["ode", "alg", "quad", "zero"],
                        {"never_inline": True, "custom_jacobian": jac, "jac_penalty": 0})
    res = inner(tm, xm, zm, pm, um)
    return {"x": xm, "p": pm, "t": tm, "ode": res[0], "z": zm, "alg": res[1]}


def scaled_dae(dae: dict) -> dict:
    """The DAE on ``tau`` in [0, 1] for a step of length ``s`` from ``t_a``: ``p = (0, t_a, s, p...)``.

    One integrator over the grid [0, 1] then serves every step of the contact-event loop's root finding.

    Parameters
    ----------
    dae : dict
        A DAE (or ODE) as :func:`~wmr_casadi.simulation.integrators.run_grid` takes it, ``p[0]`` its
        time offset.

    Returns
    -------
    dict
        The same system in ``tau``, its ``p`` two longer.
    """
    x, p, t = dae["x"], dae["p"], dae["t"]
    z = dae.get("z", ca.MX(0, 1) if isinstance(x, ca.MX) else ca.SX(0, 1))
    alg = dae.get("alg", type(x)(0, 1))
    f = ca.Function("dae_scaled_inner", [x, z, p, t], [dae["ode"], alg])
    sym = type(x)
    xs, zs, ts = sym.sym("x", x.numel()), sym.sym("z", z.numel()), sym.sym("tau")
    ps = sym.sym("p", p.numel() + 2)
    ode, al = f(xs, zs, ca.vertcat(ps[1], ps[3:]), ts * ps[2])
    out = {"x": xs, "p": ps, "t": ts, "ode": ps[2] * ode}
    if z.numel():
        out.update(z=zs, alg=al)
    return out
