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

from ..interrupts import Interrupted, watch
from ..status import Status
from ..errors import InputError
from ..fields import Settings, setting
from ..progress import as_progress

__all__ = ["IntegratorOptions", "METHODS", "FORMS", "GridRun", "run_grid", "add_steps"]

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
    :mod:`wmr_casadi.jit` and :func:`~wmr_casadi.simulation.dae.spline_dae`; about 3x faster); without
    a compiler, or with ``WMR_JIT=0``, CasADi's virtual machine runs the same model."""
    form: str = setting("dae", allowed=FORMS)
    """How a vehicle's velocity unknowns ``z`` (platform twist, passive rates and, in least-slip
    mode, the contact multipliers) are integrated; the algebraic equations are linear in them,
    ``A(x) z = b(x, u)``.  ``'dae'``: as algebraic states of a semi-explicit index-1 DAE (IDAS).
    ``'ode'``: ``z = A^-1 b`` is solved inside the compiled right-hand side
    (:func:`~wmr_casadi.simulation.dae.eliminate_linear`) and only the differential states are
    integrated, as an ODE (CVODES unless ``method`` says otherwise).  The ODE form is a little
    faster, but at equal ``rtol`` CVODES's global error is larger than IDAS's (the README's
    benchmarks give both), so the DAE is the default.  The velocities exported with an ODE run
    solve ``A z = b`` exactly at each sample."""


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
    exc.partial = GridRun(times[:k], np.array(xs).reshape(k, -1), np.array(zs).reshape(k, -1), Status.INTERRUPTED,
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
            steps = add_steps(steps, _steps(chunk_stats))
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


def add_steps(total: int, more: int) -> int:
    """The integrator steps of two runs (or pieces of one) together.

    Parameters
    ----------
    total, more : int
        Step counts; -1 where a run did not report its steps.

    Returns
    -------
    int
        ``total + more``, or -1 if either count is not known (a sum would look like a real count).
    """
    return -1 if total < 0 or more < 0 else total + more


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
        steps = add_steps(steps, _steps(st))
    n = len(xs)
    return GridRun(times[:n], np.array(xs), np.array(zs).reshape(n, -1), failed, {"steps": steps})
