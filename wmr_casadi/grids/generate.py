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

from ..errors import InputError, InputTypeError, describe
from .splines import regular_axis

__all__ = ["generate_terrain", "add_rocks", "MAX_CELLS"]

MAX_CELLS = 2 ** 25  # cells of the padded periodic grid (about 0.5 GB of complex work arrays)


def _number(value, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputTypeError(f"`{name}` must be a number, got {describe(value)}")
    if not math.isfinite(value):
        raise InputError(f"`{name}` must be finite, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"`{name}` must be > 0 m, got {value!r}")
    if nonnegative and value < 0:
        raise InputError(f"`{name}` must be >= 0 m, got {value!r}")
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
        Ranges (m) of the stones' heights and base widths, ``0 < min <= max``.
    seed : int
        Seed of ``numpy.random.default_rng``.
    keep_clear : tuple ((x0, x1), (y0, y1)), optional
        No stone centre inside this rectangle (for example where a vehicle is placed).

    Returns
    -------
    ndarray, shape (nx, ny)
    """
    if not isinstance(count, (int, np.integer)) or isinstance(count, bool) or count < 0:
        raise InputTypeError(f"`rocks` must be a non-negative integer, got {describe(count)}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputTypeError(f"`seed` must be a non-negative integer, got {describe(seed)}")
    (h0, h1), (w0, w1) = _pair(height, "rock_height"), _pair(width, "rock_width")
    x, y = np.asarray(x, float), np.asarray(y, float)
    out = np.array(z, float, copy=True)
    rng = np.random.default_rng(int(seed) + 7919)  # not the same stream as the field of the same seed
    placed = 0
    while placed < count:
        cx, cy = rng.uniform(x[0], x[-1]), rng.uniform(y[0], y[-1])
        A, w = rng.uniform(h0, h1), rng.uniform(w0, w1)
        if keep_clear is not None:
            (a0, a1), (b0, b1) = keep_clear
            if a0 <= cx <= a1 and b0 <= cy <= b1:
                continue
        placed += 1
        i = slice(np.searchsorted(x, cx - w / 2), np.searchsorted(x, cx + w / 2, side="right"))
        j = slice(np.searchsorted(y, cy - w / 2), np.searchsorted(y, cy + w / 2, side="right"))
        r2 = ((x[i, None] - cx) ** 2 + (y[None, j] - cy) ** 2) * (2.0 / w) ** 2
        out[i, j] += A * np.clip(1.0 - r2, 0.0, None) ** 3
    return out
