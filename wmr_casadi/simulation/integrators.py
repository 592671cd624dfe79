"""Running CasADi integrators over an output grid, with failure recovery.

A registry of methods (as in scipy's ``solve_ivp``) maps a name to the CasADi
plugin; the fast path integrates the whole output grid in one call (one
solver run, no restarts).  If that call fails, the samples it wrote before the
failure are kept and the failure is named after the last of them, with the
solver's message: the work is not done again.
"""
from __future__ import annotations

import contextlib
import os
import re
import tempfile
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import lookups
from ..interrupts import Interrupted, watch
from ..errors import InputError
from ..fields import Settings, setting
from .jit import compiled, compiled_on_demand
from ..progress import as_progress

__all__ = ["IntegratorOptions", "METHODS", "FORMS", "GridRun", "run_grid", "spline_dae", "eliminate_linear"]

#: Integrator methods: name -> (CasADi plugin, handles algebraic states).
METHODS = {"idas": ("idas", True), "cvodes": ("cvodes", False)}

#: How a model whose algebraic equations are linear in the algebraic states is integrated.
FORMS = ("dae", "ode")

#: True: a failed call's samples are dropped and the grid is integrated again from its start, one
#: integrator call per sample, up to the failure (the recovery before the failed call's own samples
#: were kept; it paid every failure twice).  Kept so that the tests can compare against it.
STEP_BY_STEP_ON_FAILURE = False


@dataclass
class IntegratorOptions(Settings):
    """Settings of the CasADi integrator (SUNDIALS IDAS or CVODES).

    :meth:`validate` checks each field; whether ``method`` can integrate the model's form
    (CVODES cannot take algebraic states) is checked when the integrator is built.
    """

    LABEL = "integrator"

    method: str = setting("auto", allowed=("auto", *METHODS))
    """'idas', 'cvodes', or 'auto' (CVODES for an ODE, IDAS for a DAE)."""
    rtol: float = setting(1e-11, above=0, below=1)
    """Relative tolerance.  Tight by default so that slip-free shows in exported poses, and because
    the wheel spin angles grow without bound (10 rad in 20 s): their error ``rtol * |theta|`` is a
    closure residual, and 1e-11 keeps it below 1e-9 over the paper's 20 s runs (1e-10 gave 2.8e-9
    for about 20 % fewer steps)."""
    atol: float = setting(1e-12, above=0, below=1)
    """Absolute tolerance."""
    max_num_steps: int = setting(20000, minimum=1)
    """Most internal steps allowed between two output samples.  Healthy runs take a few to a few
    hundred; a run heading into a singular configuration can take every step it is allowed
    before IDAS gives up, so this bounds how long a failure takes to report (about 2 s at
    100 us a step)."""
    expand: bool = setting(True)
    """Expand the DAE to SX (about 3x faster in IDAS); B-spline terrains stay call nodes."""
    jit: bool = setting(True)
    """Compile the model of a DEM terrain to C with the system compiler (cached on disk, see
    :mod:`wmr_casadi.jit` and :func:`spline_dae`; about 3x faster); without a compiler, or with
    ``WMR_JIT=0``, CasADi's virtual machine runs the same model."""
    form: str = setting("dae", allowed=FORMS)
    """How a vehicle's velocity unknowns ``z`` (platform twist, passive rates and, in least-slip
    mode, the contact multipliers) are integrated; the algebraic equations are linear in them,
    ``A(x) z = b(x, u)``.  ``'dae'``: as algebraic states of a semi-explicit index-1 DAE (IDAS).
    ``'ode'``: ``z = A^-1 b`` is solved inside the compiled right-hand side
    (:func:`eliminate_linear`) and only the differential states are integrated, as an ODE
    (CVODES unless ``method`` says otherwise).  The ODE form is a little faster, but at equal
    ``rtol`` CVODES's global error is larger than IDAS's (the README's benchmarks give both), so
    the DAE is the default.  The velocities exported with an ODE run solve
    ``A z = b`` exactly at each sample."""


@dataclass
class GridRun:
    """Samples of a run on an output grid.

    ``x`` (N, nx) and ``z`` (N, nz) hold the samples that were computed;
    ``failed`` is None or the integrator's message (cleaned to one line) for
    the interval after the last sample.
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    failed: str | None = None
    stats: dict = field(default_factory=dict)


@contextlib.contextmanager
def captured_stderr(sink: list):
    """Collect what C code writes to file descriptor 2 (SUNDIALS prints its errors there).

    The library reports failures itself, as one line; the captured text is
    appended to ``sink`` so that IDAS's own words can be part of that line.
    """
    try:
        fd = os.dup(2)
    except OSError:  # no usable stderr (some embedded interpreters)
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(fd, 2)
            os.close(fd)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace").strip()
            if text:
                sink.append(text)


def _call(F, args: dict, sink: list) -> tuple[np.ndarray, np.ndarray, dict, str | None]:
    """Run the integrator ``F`` on ``args`` (``x0``, ``z0``, ``p``; the rest zero).

    Returns the samples ``xf`` (k, nx) and ``zf`` (k, nz) computed, the run's stats and
    None, or the failure's message (:func:`clean_message`, or that the solution became NaN)
    for the interval after the ``k`` samples.  The results are written straight into numpy
    arrays (a CasADi function buffer): converting the returned matrices cost a noticeable
    share of a run.  A failed call keeps what it wrote: CasADi copies each output column
    when the solver reaches its time, and its stats (steps) are those at the last column
    written (seen with IDAS and CVODES in CasADi 3.8.2).  What SUNDIALS prints goes to ``sink``.
    """
    buf, trigger = F.buffer()
    arrays = []  # the buffer reads and writes these: keep them alive until it has run
    for i, name in enumerate(F.name_in()):
        a = np.ascontiguousarray(np.ravel(args.get(name, np.zeros(F.nnz_in(i)))), dtype=float)
        if a.size != F.nnz_in(i):
            raise InputError(f"integrator input `{name}` has {a.size} values, expected {F.nnz_in(i)}")
        arrays.append(a)
        buf.set_arg(i, memoryview(a))
    out = {}
    for i, name in enumerate(F.name_out()):
        # NaN until written: the integrator fills the samples in order, so after an interrupt the
        # rows without NaN are the samples computed up to there
        out[name] = np.full(F.nnz_out(i), np.nan)
        buf.set_res(i, memoryview(out[name]))
    shape = {name: F.size1_out(name) for name in ("xf", "zf")}

    def samples():
        xs = out["xf"].reshape(-1, shape["xf"])  # column-major nx x N: sample k is row k
        zs = out["zf"].reshape(-1, shape["zf"]) if shape["zf"] else np.zeros((len(xs), 0))
        return xs, zs

    failed = None
    with watch() as w:
        try:
            with captured_stderr(sink):
                trigger()
        except RuntimeError as exc:  # a solver failure, or CasADi's report of a counted interrupt
            interrupted = w.fired
            if not interrupted:
                failed = clean_message(exc, sink)
        except KeyboardInterrupt:
            interrupted = True
        else:
            interrupted = w.fired
    xs, zs = samples()
    done = np.all(np.isfinite(xs), axis=1) & np.all(np.isfinite(zs), axis=1)
    k = int(np.argmin(done)) if not done.all() else len(done)
    if interrupted:  # never a failure: hand on the samples done
        raise Interrupted(partial=(xs[:k].copy(), zs[:k].copy()))
    if failed is None and k < len(xs):
        failed = "the solution became NaN or inf"
    return xs[:k], zs[:k], buf.stats(), failed


def _interrupted_run(times: np.ndarray, xs: list, zs: list, exc: Interrupted) -> Interrupted:
    """``exc`` with the samples before it (rows ``xs``, ``zs``) and those of the interrupted call as a GridRun."""
    if isinstance(exc.partial, GridRun):  # a run from the last of xs: its first sample is that one
        xs = list(xs) + list(exc.partial.x[1:])
        zs = list(zs) + list(exc.partial.z[1:])
    elif isinstance(exc.partial, tuple):  # the rows after the last of xs
        xs = list(xs) + list(exc.partial[0])
        zs = list(zs) + list(exc.partial[1])
    k = len(xs)
    exc.partial = GridRun(times[:k], np.array(xs).reshape(k, -1), np.array(zs).reshape(k, -1), "interrupted",
                          {"steps": -1})
    return exc


def clean_message(exc: BaseException, printed: list | None = None) -> str:
    """The SUNDIALS flag and its text from a CasADi exception (and what SUNDIALS printed), on one line."""
    text = str(exc)
    flags = re.findall(r"\b(?:IDA|CV|IDAS|CVODE)_[A-Z_]+\b", text)
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    detail = next((ln for ln in reversed(lines) if any(f in ln for f in flags)), lines[-1] if lines else text)
    detail = re.sub(r"^.*?\.cpp:\d+: ", "", detail)
    detail = re.sub(r"\s+", " ", detail)
    if flags and flags[-1] not in detail:
        detail = f"{flags[-1]}: {detail}"
    if printed:
        said = " ".join(" ".join(printed[-1].split()).split(", ,"))
        said = re.sub(r"^\[[A-Z]+ ERROR\]\s*\w*\s*", "", said)
        detail = f"{detail} ({said[:200]})"
    return detail[:400]


def _build(dae: dict, grid: np.ndarray, opts: IntegratorOptions, algebraic: bool):
    method = opts.method
    if method == "auto":
        method = "idas" if algebraic else "cvodes"
    plugin, handles_alg = METHODS[method]
    if algebraic and not handles_alg:
        raise InputError(f"integrator method {method!r} cannot integrate a DAE with algebraic states; use 'idas'")
    o = {"abstol": opts.atol, "reltol": opts.rtol, "max_num_steps": opts.max_num_steps,
         "expand": opts.expand}
    # dense LU (LAPACK): a third fewer instructions per step than the default sparse QR on the
    # 30-state vehicle DAE (the Jacobian is a third full, too dense for CSparse to win)
    o["linear_solver"] = "lapacklu"
    # without row and column equilibration, as SUNDIALS's own dense solver: the Newton matrix's
    # scale is set by cj = alpha / h on the differential rows alone, which partial pivoting
    # handles; the equilibration cost 5 % of a case-3 run
    o["linear_solver_options"] = {"equilibration": False}
    if method == "idas":
        o["calc_ic"] = True
        # z = z(x) for an index-1 DAE: its error is controlled through x.  Including
        # z in IDAS's local error test made steps 300x smaller on the vehicle.
        o["suppress_algebraic"] = True
    o["disable_internal_warnings"] = True  # SUNDIALS prints to stderr otherwise; we report failures ourselves
    return ca.integrator("wmr_" + method, plugin, dae, 0.0, list(grid), o)


def run_grid(dae: dict, x0: np.ndarray, z0: np.ndarray | None, times: np.ndarray,
             opts: IntegratorOptions, p_extra=None, cache: dict | None = None, progress=None) -> GridRun:
    """Integrate ``dae`` over the output grid ``times``.

    Parameters
    ----------
    dae : dict
        CasADi DAE with keys ``x``, ``z`` (optional), ``p``, ``t``, ``ode``,
        ``alg``.  ``p[0]`` must be the time offset: the model's time is
        ``t + p[0]``, so that one integrator serves any start time.
    x0 : array_like, shape (nx,)
    z0 : array_like, shape (nz,) or None
    times : array_like, shape (N,)
        Output times; ``times[0]`` is the initial time.
    opts : IntegratorOptions
    p_extra : array_like, optional
        The rest of ``p``.
    cache : dict, optional
        Integrators built earlier for this ``dae``, keyed by grid and options;
        a repeated run on the same grid then skips the build (tens of ms).
    progress : Progress or bool, optional
        If given and enabled (see :mod:`wmr_casadi.progress`), the grid is
        integrated in chunks of about :data:`PROGRESS_WALL` seconds of wall
        time, one integrator call each (restarted from the last sample, steps
        summed), and the simulated time and steps are reported after each;
        otherwise (the default) the whole grid is one integrator call.

    Returns
    -------
    GridRun
        The samples up to the last one the integrator reached; if it failed, ``failed`` is its
        message for the interval after them and ``stats['steps']`` the steps up to that sample.
        The samples are those of the failed call (not integrated again, see
        :data:`STEP_BY_STEP_ON_FAILURE`).
    """
    times = np.asarray(times, float)
    algebraic = "z" in dae and dae["z"].numel() > 0
    nz = dae["z"].numel() if algebraic else 0
    p_rest = [] if p_extra is None else list(np.ravel(p_extra))
    x0 = np.asarray(x0, float).ravel()
    z0v = np.zeros(nz) if z0 is None else np.asarray(z0, float).ravel()
    progress = as_progress(progress)
    if progress is not None and progress.enabled and len(times) > 2:
        return _run_chunks(dae, x0, z0v, times, opts, p_rest, algebraic, cache, progress)
    F = _integrator(dae, times[1:] - times[0], opts, algebraic, cache)
    args = {"x0": x0, "p": [times[0]] + p_rest}
    if algebraic:
        args["z0"] = z0v
    try:
        xs, zs, stats, failed = _call(F, args, [])
    except Interrupted as exc:
        raise _interrupted_run(times, [x0], [z0v], exc) from None
    if failed is not None and STEP_BY_STEP_ON_FAILURE:
        return _step_by_step(dae, x0, z0v, times, opts, p_rest, algebraic)
    k = len(xs) + 1
    return GridRun(times[:k], np.vstack([x0, xs]), np.vstack([z0v, zs]), failed, {"steps": _steps(stats)})


def _integrator(dae: dict, grid: np.ndarray, opts: IntegratorOptions, algebraic: bool, cache: dict | None):
    """The integrator for the relative output grid ``grid``, from ``cache`` when built before."""
    key = (grid.size, float(grid[0]) if grid.size else 0.0, float(grid[-1]) if grid.size else 0.0,
           hash(grid.round(12).tobytes()), opts.method, opts.rtol, opts.atol, opts.max_num_steps, opts.expand)
    if cache is not None and key in cache:
        return cache[key]
    F = _build(dae, grid, opts, algebraic)
    if cache is not None:
        cache[key] = F
    return F


#: Wall time (s) aimed at per integrator call when progress is reported.
PROGRESS_WALL = 0.25


def _run_chunks(dae, x0, z0, times, opts, p_rest, algebraic, cache, progress) -> GridRun:
    """``run_grid`` in chunks of the output grid, reporting after each (only when progress is shown).

    The first chunk is 1/32 of the grid; a chunk's size doubles while a chunk
    takes less than half of :data:`PROGRESS_WALL` and halves when it takes
    more than twice that, so that a fast run makes a handful of calls and a
    slow one reports every fraction of a second.  Sizes stay powers of two
    times the first, so that few integrators are built (on a uniform grid one
    per size: the model time is offset by ``p[0]``).  Each restart of the
    integrator costs some small steps; the result agrees with the one-call
    run to the integrator's tolerance.
    """
    n = len(times) - 1
    size = max(1, n // 32)
    xs, zs, steps = [x0], [z0], 0
    cache = {} if cache is None else cache
    span = times[-1] - times[0]
    progress.start("simulating")
    try:
        a = 0
        while a < n:
            b = min(n, a + size)
            chunk = times[a:b + 1]
            tic = time.perf_counter()
            F = _integrator(dae, chunk[1:] - chunk[0], opts, algebraic, cache)
            args = {"x0": xs[-1], "p": [chunk[0]] + p_rest}
            if algebraic:
                args["z0"] = zs[-1]
            cx, cz, chunk_stats, message = _call(F, args, [])
            k_steps = _steps(chunk_stats)
            steps = -1 if steps < 0 or k_steps < 0 else steps + k_steps
            if message is not None and STEP_BY_STEP_ON_FAILURE:
                rest = _step_by_step(dae, xs[-1], zs[-1], chunk, opts, p_rest, algebraic)
                cx, cz, message, steps = rest.x[1:], rest.z[1:], rest.failed, -1
            xs.extend(cx)
            zs.extend(cz)
            if message is not None:  # the chunks done so far and the failing chunk's samples before the failure
                k = len(xs)
                return GridRun(times[:k], np.array(xs), np.array(zs).reshape(k, -1), message, {"steps": steps})
            wall = time.perf_counter() - tic
            if wall < 0.5 * PROGRESS_WALL:
                size *= 2
            elif wall > 2 * PROGRESS_WALL and size > 1:
                size //= 2
            a = b
            progress.update(f"t = {chunk[-1]:.4g} / {times[-1]:.4g} s "
                            f"({100 * (chunk[-1] - times[0]) / span:.0f}%), {steps} integrator steps")
    except KeyboardInterrupt as exc:  # keep the chunks done, and the samples of the interrupted one
        raise _interrupted_run(times, xs, zs, exc if isinstance(exc, Interrupted) else Interrupted()) from None
    finally:
        progress.finish()
    return GridRun(times, np.array(xs), np.array(zs).reshape(n + 1, -1), None, {"steps": steps})


def _steps(stats: dict) -> int:
    for key in ("nsteps", "n_steps"):
        if key in stats:
            return int(stats[key])
    return -1


def _step_by_step(dae, x0, z0, times, opts, p_rest, algebraic) -> GridRun:
    """The grid ``times`` integrated one sample interval per call, up to the first that fails
    (the old recovery, see :data:`STEP_BY_STEP_ON_FAILURE`): every sample is a restart."""
    xs, zs = [x0], [z0]
    failed = None
    cache = {}
    steps = 0  # summed over the kept intervals (the contact-event loop bounds its error by them)
    for k in range(len(times) - 1):
        dt = times[k + 1] - times[k]
        key = round(dt, 15)
        if key not in cache:
            cache[key] = _build(dae, np.array([dt]), opts, algebraic)
        F = cache[key]
        args = {"x0": xs[-1], "p": [times[k]] + p_rest}
        if algebraic:
            args["z0"] = zs[-1]
        try:
            x, z, st, failed = _call(F, args, [])
        except Interrupted as exc:
            raise _interrupted_run(times, xs, zs, exc) from None
        if failed is not None:
            break
        xs.append(x.ravel())
        zs.append(z.ravel())
        steps = -1 if steps < 0 or _steps(st) < 0 else steps + _steps(st)
    n = len(xs)
    return GridRun(times[:n], np.array(xs), np.array(zs).reshape(n, -1), failed, {"steps": steps})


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
