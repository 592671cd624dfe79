"""Data that compiled models read at run time: DEM span tables and input signals.

The compiled DEM model (:func:`wmr_casadi.integrate.spline_dae`) is one C
function that the integrator calls directly.  Two kinds of data must not be
written into its source, or every DEM and every input would need its own
compile: the DEM's table of span polynomials (it can hold millions of numbers,
and CasADi copies a Function's inputs on every call) and the numbers of the
input signals.  Both stay in numpy arrays; their addresses are registered once
with the model's library, and two small C functions written here read them:

``wmr_span_rows_<m>x<ns>(q, id) -> c``
    the coefficients of the knot spans holding ``ns`` contact points, by the
    rule of :meth:`wmr_casadi.terrain.DEMTerrain.span_index`;
``wmr_signals_<nu>(T, id) -> (u, du/dT)``
    ``nu`` signals (:class:`wmr_casadi.signals.Signal`) at time ``T``.

Generated code calls them by name: :func:`source` is appended to it, so the
library holds the registries.  :func:`externals` gives the same functions as
CasADi externals of a small library of their own, for building the graphs
(CasADi needs their signatures).

A registered DEM table stays referenced (the library holds its address) until
its terrain is garbage collected; signal sets, which are small, stay for the
life of the process.  Registration is not thread-safe.
"""
from __future__ import annotations

import ctypes
import functools
import subprocess
import weakref
from typing import Sequence

import casadi as ca
import numpy as np

from . import jit

__all__ = ["source", "externals", "register_span_table", "register_signals", "SIGNAL_KINDS"]

#: Signal kinds as the C evaluator numbers them.
SIGNAL_KINDS = {"constant": 0, "poly": 1, "table": 2}

_REGISTRY_C = r"""
/* wmr_casadi lookups (wmr_casadi/lookups.py): registries of DEM span tables and input signals */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#ifndef casadi_int
#define casadi_int long long
#endif
#ifndef casadi_real
#define casadi_real double
#endif

/* grow an array of n_ items of size sz to hold one more; 0 if out of memory */
static void *wmr_grow(void *p, long long *cap, long long n, size_t sz) {
  if (n < *cap) return p;
  long long c = *cap ? 2 * *cap : 16;
  void *q = realloc(p, c * sz);
  if (q) *cap = c;
  return q;
}

typedef struct {
  const double *tab, *kx, *ky;
  long long nrow, ncol, nx, ny, uniform, off, nkx, nky;
  double x0, ix, y0, iy;
} wmr_span_t;
static wmr_span_t *wmr_spans = 0;
static long long wmr_nspans = 0, wmr_capspans = 0;

/* a table (nrow x ncol, row-major; row i * ny + j is span (i, j)); returns its id, -1 if out of memory */
long long wmr_span_register(const double *tab, long long nrow, long long ncol, long long nx, long long ny,
                            long long uniform, long long off, double x0, double ix, double y0, double iy,
                            const double *kx, long long nkx, const double *ky, long long nky) {
  wmr_span_t *p = (wmr_span_t *) wmr_grow(wmr_spans, &wmr_capspans, wmr_nspans, sizeof(wmr_span_t));
  if (!p) return -1;
  wmr_spans = p;
  wmr_span_t *s = wmr_spans + wmr_nspans;
  s->tab = tab; s->nrow = nrow; s->ncol = ncol; s->nx = nx; s->ny = ny; s->uniform = uniform; s->off = off;
  s->x0 = x0; s->ix = ix; s->y0 = y0; s->iy = iy; s->kx = kx; s->nkx = nkx; s->ky = ky; s->nky = nky;
  return wmr_nspans++;
}

/* forget table id: later lookups in it fail instead of reading freed memory */
void wmr_span_release(long long id) {
  if (id >= 0 && id < wmr_nspans) wmr_spans[id].tab = 0;
}

/* a span number clamped to [0, n - 1] as DEMTerrain.span_index clamps it (NaN goes to 0) */
static long long wmr_clamp(double f, long long n) {
  if (!(f >= 0.0)) return 0;
  if (f > (double) (n - 1)) return n - 1;
  return (long long) f;
}

/* the largest a with k[a] <= q (0 below k[0], n - 1 from k[n - 1] on) */
static long long wmr_bsearch(const double *k, long long n, double q) {
  long long lo = 0, hi = n - 1;
  if (!(q >= k[0])) return 0;
  if (q >= k[n - 1]) return n - 1;
  while (hi - lo > 1) {
    long long mid = lo + (hi - lo) / 2;
    if (k[mid] <= q) lo = mid; else hi = mid;
  }
  return lo;
}

static long long wmr_span_number(const wmr_span_t *s, double qx, double qy) {
  long long i, j;
  if (s->uniform) {
    i = wmr_clamp(floor((qx - s->x0) * s->ix) - (double) s->off, s->nx);
    j = wmr_clamp(floor((qy - s->y0) * s->iy) - (double) s->off, s->ny);
  } else {
    i = wmr_clamp((double) wmr_bsearch(s->kx, s->nkx, qx), s->nx);
    j = wmr_clamp((double) wmr_bsearch(s->ky, s->nky, qy), s->ny);
  }
  return i * s->ny + j;
}

static int wmr_span_rows(const casadi_real **arg, casadi_real **res, long long m, long long ns) {
  long long id, j;
  if (!res[0]) return 0;
  if (!arg[1]) return 1;
  id = (long long) arg[1][0];
  if (id < 0 || id >= wmr_nspans || !wmr_spans[id].tab || wmr_spans[id].ncol != m) return 1;
  for (j = 0; j < ns; ++j) {
    double qx = arg[0] ? arg[0][2 * j] : 0.0, qy = arg[0] ? arg[0][2 * j + 1] : 0.0;
    long long k = wmr_span_number(wmr_spans + id, qx, qy);
    memcpy(res[0] + m * j, wmr_spans[id].tab + m * k, m * sizeof(double));
  }
  return 0;
}

typedef struct {
  long long nu;
  const long long *kind, *off;
  const double *data;
} wmr_sig_t;
static wmr_sig_t *wmr_sigs = 0;
static long long wmr_nsigs = 0, wmr_capsigs = 0;

/* nu signals: kind[i] (0 constant, 1 poly, 2 table), numbers data[off[i] .. off[i + 1]) */
long long wmr_signals_register(long long nu, const long long *kind, const long long *off, const double *data) {
  wmr_sig_t *p = (wmr_sig_t *) wmr_grow(wmr_sigs, &wmr_capsigs, wmr_nsigs, sizeof(wmr_sig_t));
  if (!p) return -1;
  wmr_sigs = p;
  wmr_sigs[wmr_nsigs].nu = nu; wmr_sigs[wmr_nsigs].kind = kind; wmr_sigs[wmr_nsigs].off = off;
  wmr_sigs[wmr_nsigs].data = data;
  return wmr_nsigs++;
}

/* one signal and its time derivative at T, as Signal.expr and Signal.__call__ define it */
static void wmr_signal(long long kind, const double *d, long long n, double T, double *u, double *du) {
  long long k;
  if (kind == 0) {
    *u = d[0]; *du = 0.0;
  } else if (kind == 1) {  /* Horner for the value and the derivative */
    double v = d[n - 1], dv = 0.0;
    for (k = n - 2; k >= 0; --k) { dv = dv * T + v; v = v * T + d[k]; }
    *u = v; *du = dv;
  } else {  /* table: times d[0 .. N), values d[N .. 2N), linear, held outside */
    long long N = n / 2;
    const double *tt = d, *vv = d + N;
    if (!(T > tt[0])) { *u = vv[0]; *du = 0.0; return; }
    if (T >= tt[N - 1]) { *u = vv[N - 1]; *du = 0.0; return; }
    k = wmr_bsearch(tt, N, T);
    double slope = (vv[k + 1] - vv[k]) / (tt[k + 1] - tt[k]);
    *u = vv[k] + slope * (T - tt[k]); *du = slope;
  }
}

static int wmr_signals(const casadi_real **arg, casadi_real **res, long long nu) {
  long long id, i;
  double T, u, du;
  if (!arg[1]) return 1;
  id = (long long) arg[1][0];
  if (id < 0 || id >= wmr_nsigs || wmr_sigs[id].nu != nu) return 1;
  T = arg[0] ? arg[0][0] : 0.0;
  for (i = 0; i < nu; ++i) {
    const wmr_sig_t *s = wmr_sigs + id;
    wmr_signal(s->kind[i], s->data + s->off[i], s->off[i + 1] - s->off[i], T, &u, &du);
    if (res[0]) res[0][i] = u;
    if (res[1]) res[1][i] = du;
  }
  return 0;
}
"""

_SPAN_C = r"""
/* @NAME@: (q[2 x @NS@], id) -> rows[@M@ x @NS@], the span polynomials at @NS@ contact points */
static const casadi_int @NAME@_sp_q[3] = {2, @NS@, 1};
static const casadi_int @NAME@_sp_id[3] = {1, 1, 1};
static const casadi_int @NAME@_sp_c[3] = {@M@, @NS@, 1};
casadi_int @NAME@_n_in(void) { return 2; }
casadi_int @NAME@_n_out(void) { return 1; }
const casadi_int *@NAME@_sparsity_in(casadi_int i) { return i == 0 ? @NAME@_sp_q : @NAME@_sp_id; }
const casadi_int *@NAME@_sparsity_out(casadi_int i) { return @NAME@_sp_c; }
int @NAME@(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  return wmr_span_rows(arg, res, @M@, @NS@);
}
"""

_SIGNAL_C = r"""
/* @NAME@: (T, id) -> (u[@NU@], dudT[@NU@]), the input signals at time T */
static const casadi_int @NAME@_sp_1[3] = {1, 1, 1};
static const casadi_int @NAME@_sp_u[3] = {@NU@, 1, 1};
casadi_int @NAME@_n_in(void) { return 2; }
casadi_int @NAME@_n_out(void) { return 2; }
const casadi_int *@NAME@_sparsity_in(casadi_int i) { return @NAME@_sp_1; }
const casadi_int *@NAME@_sparsity_out(casadi_int i) { return @NAME@_sp_u; }
int @NAME@(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  return wmr_signals(arg, res, @NU@);
}
"""


def _span_name(m: int, ns: int) -> str:
    return f"wmr_span_rows_{m}x{ns}"


def _signal_name(nu: int) -> str:
    return f"wmr_signals_{nu}"


def source(m: int, ns: int, nu: int) -> str:
    """C of the registries, of the span lookup for ``m`` coefficients at ``ns`` points and of ``nu`` signals.

    Parameters
    ----------
    m : int
        Numbers per span-table row: ``(k + 1)**2 + 4`` for a spline of degree ``k``.
    ns : int
        Contact points looked up per call.
    nu : int
        Input signals.

    Returns
    -------
    str
        C source to append to generated code (``extra_source`` of
        :func:`wmr_casadi.jit.compiled_library`).
    """
    span = _SPAN_C.replace("@NAME@", _span_name(m, ns)).replace("@NS@", str(ns)).replace("@M@", str(m))
    sig = _SIGNAL_C.replace("@NAME@", _signal_name(nu)).replace("@NU@", str(nu))
    return _REGISTRY_C + span + sig


def externals(m: int, ns: int, nu: int) -> tuple[ca.Function, ca.Function] | None:
    """The lookups as CasADi externals, or None without a compiler (or with ``WMR_JIT=0``).

    Only for building graphs of Functions compiled by :func:`wmr_casadi.jit.compiled_library`
    with ``extra_source=source(m, ns, nu)``: the data are registered with that library.

    Parameters
    ----------
    m, ns, nu : int
        As for :func:`source`.

    Returns
    -------
    rows : casadi.Function
        ``rows(q, id) -> c``, ``q`` (2, ns), ``c`` (m, ns): column ``j`` of ``c`` is the row of
        table ``id`` (:func:`register_span_table`) for the knot span holding ``q[:, j]``.
    signals : casadi.Function
        ``signals(T, id) -> (u, du/dT)``, each (nu,): the signals of set ``id``
        (:func:`register_signals`) at time ``T``.
    """
    try:
        lib = str(jit.build_library(source(m, ns, nu), "wmr_lookups"))
        return ca.external(_span_name(m, ns), lib), ca.external(_signal_name(nu), lib)
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return None


#: (library, what) -> (id, the arrays kept alive while the library may read them)
_REGISTERED: dict = {}
_LL, _DBL, _PTR = ctypes.c_longlong, ctypes.c_double, ctypes.c_void_p


@functools.lru_cache(maxsize=None)
def _dll(lib: str):
    return ctypes.CDLL(lib)  # the handle CasADi opened for this path: the same statics


def register_span_table(lib: str, spans: dict, owner: object | None = None) -> int:
    """Register a DEM's span table with the compiled library ``lib``.

    Parameters
    ----------
    lib : str
        Path of a library built with :func:`source` appended.
    spans : dict
        :meth:`wmr_casadi.terrain.DEMTerrain.span_arrays`.
    owner : object, optional
        The terrain.  The table is released when the owner is garbage collected: its
        arrays are freed, and a model still calling the lookup for it fails (an
        integrator error) instead of reading freed memory.  Without an owner the table
        stays for the life of the process.

    Returns
    -------
    int
        The table's id in ``lib``; registering the same table again returns the same id.
    """
    key = (lib, "span", id(spans["table"]))
    if key in _REGISTERED:
        return _REGISTERED[key][0]
    f = _dll(lib).wmr_span_register
    f.argtypes = [_PTR, _LL, _LL, _LL, _LL, _LL, _LL, _DBL, _DBL, _DBL, _DBL, _PTR, _LL, _PTR, _LL]
    f.restype = _LL
    tab = np.ascontiguousarray(spans["table"], dtype=float)
    kx, ky = (np.ascontiguousarray(k, dtype=float) for k in spans["knots"])
    (x0, y0), (hx, hy) = spans["origin"], spans["step"]
    # 1 / step exactly as span_index computes it, so that both floor the same number
    slot = f(tab.ctypes.data, tab.shape[0], tab.shape[1], spans["nx"], spans["ny"], int(spans["uniform"]),
             spans["off"], x0, 1.0 / hx, y0, 1.0 / hy, kx.ctypes.data, kx.size, ky.ctypes.data, ky.size)
    if slot < 0:
        raise MemoryError("could not register the DEM's span table with the compiled model")
    _REGISTERED[key] = (slot, (tab, kx, ky, spans["table"]))
    if owner is not None:
        weakref.finalize(owner, _release_span_table, lib, key, slot)
    return slot


def _release_span_table(lib: str, key, slot: int) -> None:
    f = _dll(lib).wmr_span_release
    f.argtypes = [_LL]
    f(slot)
    _REGISTERED.pop(key, None)


def register_signals(lib: str, signals: Sequence) -> int:
    """Register input signals with the compiled library ``lib``.

    Parameters
    ----------
    lib : str
        Path of a library built with :func:`source` appended.
    signals : sequence of Signal
        :class:`~wmr_casadi.signals.Signal`, in input order.

    Returns
    -------
    int
        The set's id in ``lib``; the same numbers again give the same id.
    """
    kinds = np.array([SIGNAL_KINDS[s.kind] for s in signals], dtype=np.int64)
    numbers = [tuple(s.t) + tuple(s.value) if s.kind == "table" else tuple(s.value) for s in signals]
    off = np.cumsum([0] + [len(n) for n in numbers]).astype(np.int64)
    data = np.array([v for n in numbers for v in n], dtype=float)
    key = (lib, "signals", kinds.tobytes(), data.tobytes())
    if key in _REGISTERED:
        return _REGISTERED[key][0]
    f = _dll(lib).wmr_signals_register
    f.argtypes = [_LL, _PTR, _PTR, _PTR]
    f.restype = _LL
    data = data if data.size else np.zeros(1)
    slot = f(len(signals), kinds.ctypes.data, off.ctypes.data, data.ctypes.data)
    if slot < 0:
        raise MemoryError("could not register the input signals with the compiled model")
    _REGISTERED[key] = (slot, (kinds, off, data))
    return slot
