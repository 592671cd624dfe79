"""Synthetic rough terrain: a stationary Gaussian random field with a Gaussian covariance.

The heights of :func:`generate_terrain` are a zero-mean Gaussian field with

    E[z(p) z(q)] = sigma^2 exp(-|p - q|^2 / ell^2),

``sigma`` the RMS roughness (m) and ``ell`` the correlation length (m): the
distance at which the correlation has fallen to 1/e.  The power spectral
density is ``S(k) = sigma^2 pi ell^2 exp(-|k|^2 ell^2 / 4)`` (k in rad/m), and
the RMS slope along each axis is ``sqrt(2) sigma / ell``.

Method: white noise on a periodic grid, filtered in Fourier space by the
square root of the discrete Fourier transform of the covariance sampled on
that grid, so that the covariance of the periodic field at every lag is the
requested one exactly (circulant embedding).  The periodic grid is larger than
the requested one by at least ``4 ell`` along each axis and then cut, so that
the wrap-around correlation between opposite edges is below ``exp(-16)``.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, InputTypeError, describe, echo
from ..resources import check_memory
from .splines import regular_axis

__all__ = ["generate_terrain", "add_rocks", "MAX_CELLS"]

MAX_CELLS = 2 ** 25  # cells of the padded periodic grid (about 0.5 GB of complex work arrays)


def _number(value, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"`{name}` must be a number, got {describe(value)}")
    if not math.isfinite(value):
        raise InputError(f"`{name}` must be finite, got {echo(value)}")
    if positive and value <= 0:
        raise InputError(f"`{name}` must be > 0 m, got {echo(value)}")
    if nonnegative and value < 0:
        raise InputError(f"`{name}` must be >= 0 m, got {echo(value)}")
    return float(value)


def _fast_len(n: int) -> int:
    """Smallest m >= n with no prime factor above 5 (a fast FFT size)."""
    m = max(1, n)
    while True:
        r = m
        for p in (2, 3, 5):
            while r % p == 0:
                r //= p
        if r == 1:
            return m
        m += 1


def generate_terrain(extent, spacing: float, roughness: float, correlation: float, seed: int = 0):
    """A seeded Gaussian random terrain with RMS ``roughness`` and correlation length ``correlation``.

    See the module docstring for the covariance and the method.

    Parameters
    ----------
    extent : array_like, shape (4,)
        ``(x0, x1, y0, y1)`` (m), ``x0 < x1``, ``y0 < y1``.
    spacing : float
        Grid spacing (m), > 0; the grid is ``x0 + spacing * k <= x1`` (likewise
        y), at least 4 points along each axis.
    roughness : float
        RMS height ``sigma`` (m), >= 0.
    correlation : float
        Correlation length ``ell`` (m), > 0: the covariance is
        ``sigma^2 exp(-r^2 / ell^2)``.  A spacing of ``ell / 4`` or finer
        resolves the surface well for the bicubic DEM spline.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same terrain.

    Returns
    -------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
        Heights (m), ``z[i, j]`` at ``(x[i], y[j])``.
    """
    arr = np.asarray(extent) if isinstance(extent, (list, tuple, np.ndarray)) else None
    if arr is None or arr.shape != (4,) or arr.dtype.kind not in "iuf" or not np.all(np.isfinite(arr)) \
            or not (arr[0] < arr[1] and arr[2] < arr[3]):
        raise InputError(f"`extent` must be (x0, x1, y0, y1) with x0 < x1 and y0 < y1, got {describe(extent)}")
    d = _number(spacing, "spacing", positive=True)
    sigma = _number(roughness, "roughness", nonnegative=True)
    ell = _number(correlation, "correlation", positive=True)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputTypeError(f"`seed` must be a non-negative integer, got {describe(seed)}")
    x0, x1, y0, y1 = map(float, arr)
    x, y = regular_axis(x0, x1, d), regular_axis(y0, y1, d)
    for name, a, lo, hi in (("x", x, x0, x1), ("y", y, y0, y1)):
        if len(a) < 4:
            raise InputError(f"`spacing` = {d:g} m gives {len(a)} grid point(s) along {name} in "
                             f"[{lo:g}, {hi:g}]; at least 4 are needed")
    pad = math.ceil(4.0 * ell / d)
    shape = (_fast_len(len(x) + pad), _fast_len(len(y) + pad))
    if shape[0] * shape[1] > MAX_CELLS:
        raise InputError(f"the terrain needs a periodic grid of {shape[0]} x {shape[1]} cells (the extent plus "
                         f"4 correlation lengths at spacing {d:g} m), more than {MAX_CELLS}; use a coarser "
                         f"`spacing`, a smaller `extent` or a smaller `correlation`")
    rng = np.random.default_rng(int(seed))
    noise = rng.standard_normal(shape)
    if sigma == 0:
        return x, y, np.zeros((len(x), len(y)))
    # covariance at the periodic lags (distance to the nearest image)
    lag = [d * np.minimum(np.arange(n), n - np.arange(n)) for n in shape]
    cov = sigma ** 2 * np.exp(-(lag[0][:, None] ** 2 + lag[1][None, :] ** 2) / ell ** 2)
    spectrum = np.fft.rfft2(cov).real  # real: cov is even
    amp = np.sqrt(np.clip(spectrum, 0.0, None))  # negative only at round-off level
    field = np.fft.irfft2(np.fft.rfft2(noise) * amp, s=shape)
    return x, y, field[:len(x), :len(y)].copy()


def _pair(value, name: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise InputError(f"`{name}` must be a pair (min, max) of lengths in m, got {describe(value)}")
    a, b = (_number(v, name, positive=True) for v in value)
    if a > b:
        raise InputError(f"`{name}` must be (min, max) with min <= max, got ({a:g}, {b:g})")
    return a, b


def add_rocks(x, y, z, count: int, height=(0.03, 0.09), width=(0.05, 0.10), seed: int = 0,
              keep_clear=None) -> np.ndarray:
    """Heights ``z`` with ``count`` seeded smooth stones added.

    Each stone is the bump ``A (1 - (2 r / w)^2)^3`` for ``r < w / 2`` (zero outside; twice
    continuously differentiable, so the DEM spline follows it), ``A`` uniform in ``height``,
    ``w`` (its full width at the base) uniform in ``width``, its centre uniform over the grid
    (outside the rectangle ``keep_clear`` if given).

    Parameters
    ----------
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    z : ndarray, shape (nx, ny)
    count : int
        Number of stones, >= 0.
    height, width : pair of float
        Ranges (m) of the stones' heights and base widths, ``0 < min <= max``; the narrowest stone
        spans at least two grid steps (else it could fall between the grid points and vanish).
    seed : int
        Seed of ``numpy.random.default_rng``.
    keep_clear : tuple ((x0, x1), (y0, y1)), optional
        No stone centre inside this rectangle (for example where a vehicle is placed).

    Returns
    -------
    ndarray, shape (nx, ny)

    Raises
    ------
    InputError
        A bad count, range or seed; stones narrower than two grid steps; or more stones than the
        memory limit lets be placed at once (:func:`~wmr_casadi.resources.check_memory`).
    """
    if not isinstance(count, (int, np.integer)) or isinstance(count, bool) or count < 0:
        raise InputTypeError(f"`rocks` must be a non-negative integer, got {describe(count)}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputTypeError(f"`seed` must be a non-negative integer, got {describe(seed)}")
    (h0, h1), (w0, w1) = _pair(height, "rock_height"), _pair(width, "rock_width")
    x, y = np.asarray(x, float), np.asarray(y, float)
    out = np.array(z, float, copy=True)
    if count == 0:
        return out
    step = max(float(np.diff(x).max()) if len(x) > 1 else 0.0, float(np.diff(y).max()) if len(y) > 1 else 0.0)
    if w0 < 2 * step * (1 - 1e-9):  # an arange grid's steps are a little uneven: round-off is no narrower stone
        raise InputError(f"`rock_width` min = {w0:g} m is narrower than two grid steps (2 x {step:g} m): such a "
                         f"stone can fall between the grid points and vanish; give stones at least {2 * step:g} m "
                         f"wide, or a finer `spacing` (a fifth of the narrowest stone or finer)")
    # the grid points a stone of the widest kind can cover along each axis, and the work of placing them all
    kx, ky = (int(np.max(np.searchsorted(a, a + w1, side="right") - np.arange(len(a)))) + 1 for a in (x, y))
    check_memory(8.0 * (6 * count + 4 * count * kx * ky),
                 f"`rocks` = {count} stones of up to {kx} x {ky} grid points each",
                 "give fewer stones, narrower ones or a coarser `spacing`")
    rng = np.random.default_rng(int(seed) + 7919)  # not the same stream as the field of the same seed
    stones = np.empty((0, 4))
    while len(stones) < count:  # (cx, cy, A, w) per stone, drawn in that order; those in keep_clear redrawn
        draw = rng.random((count - len(stones), 4)) * [x[-1] - x[0], y[-1] - y[0], h1 - h0, w1 - w0] + \
            [x[0], y[0], h0, w0]
        if keep_clear is not None:
            (a0, a1), (b0, b1) = keep_clear
            draw = draw[~((a0 <= draw[:, 0]) & (draw[:, 0] <= a1) & (b0 <= draw[:, 1]) & (draw[:, 1] <= b1))]
        stones = np.concatenate([stones, draw])
    cx, cy, A, w = stones.T
    i = np.searchsorted(x, cx - w / 2)[:, None] + np.arange(kx)    # (count, kx): the stone's columns
    j = np.searchsorted(y, cy - w / 2)[:, None] + np.arange(ky)
    i_ok, j_ok = i < len(x), j < len(y)
    i, j = np.minimum(i, len(x) - 1), np.minimum(j, len(y) - 1)
    r2 = ((x[i] - cx[:, None]) ** 2)[:, :, None] + ((y[j] - cy[:, None]) ** 2)[:, None, :]
    bump = A[:, None, None] * np.clip(1.0 - r2 * (2.0 / w[:, None, None]) ** 2, 0.0, None) ** 3
    bump *= i_ok[:, :, None] & j_ok[:, None, :]
    cells = i[:, :, None] * len(y) + j[:, None, :]
    out += np.bincount(cells.ravel(), weights=bump.ravel(), minlength=out.size).reshape(out.shape)
    return out
