"""Resource guards: estimate the memory of a large allocation before making it, and refuse it in time.

A DEM fit, a resample and the spline's span table each allocate dense arrays whose size
follows from the grid alone, so their memory is known before any of it is taken.  Beyond
:func:`memory_limit` the work is refused with the estimate and the ways out, instead of
swapping the machine for minutes.

Environment
-----------
``WMR_MEMORY_LIMIT``
    The limit: bytes with an optional suffix (``500M``, ``8G``), or a share of the
    machine's memory (``40%``).  Default: half of the physical memory.

This is the base layer: it imports only :mod:`wmr_casadi.errors`.
"""
from __future__ import annotations

import os
import re

from .errors import InputError

__all__ = ["memory_limit", "physical_memory", "check_memory", "format_bytes", "DEFAULT_SHARE"]

#: Default share of the physical memory one allocation may take.
DEFAULT_SHARE = 0.5

_UNITS = {"": 1, "K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}


def physical_memory() -> int | None:
    """The machine's physical memory in bytes, or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit() -> int:
    """Largest number of bytes one guarded allocation may take (see the module's Environment).

    Raises
    ------
    InputError
        If ``WMR_MEMORY_LIMIT`` is set to something that is not a size or a percentage.
    """
    text = os.environ.get("WMR_MEMORY_LIMIT", "").strip()
    total = physical_memory()
    if not text:
        return int(DEFAULT_SHARE * total) if total else 8 * 2 ** 30
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*%", text)
    if m:
        if total is None:
            raise InputError(f"WMR_MEMORY_LIMIT = {text!r}: the machine's memory is unknown, give a size such as 8G")
        return int(float(m.group(1)) / 100 * total)
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([KMGT]?)B?", text, flags=re.I)
    if not m:
        raise InputError(f"WMR_MEMORY_LIMIT = {text!r} is not a size: give bytes with an optional suffix "
                         f"(500M, 8G) or a share of the memory (40%)")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def format_bytes(n: float) -> str:
    """``1.5 GB``-style text for a number of bytes (powers of 1024)."""
    for unit in ("B", "KB", "MB", "GB"):
        if abs(n) < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TB"


def check_memory(nbytes: float, what: str, ways_out: str) -> None:
    """Refuse work whose arrays would take more than :func:`memory_limit`.

    Parameters
    ----------
    nbytes : float
        Estimated memory of the work (bytes).
    what : str
        What would be allocated, for the message (``"site.asc: fitting a degree-5 spline to
        3000 x 3000 points"``).
    ways_out : str
        What the user can do instead (``"crop the grid (crop_x, crop_y), ..."``).

    Raises
    ------
    InputError
        If ``nbytes`` exceeds the limit; the message gives the estimate, the limit and the ways out.
    """
    limit = memory_limit()
    if nbytes > limit:
        raise InputError(f"{what} needs about {format_bytes(nbytes)} of memory, more than the limit of "
                         f"{format_bytes(limit)}; {ways_out}, or raise the limit with WMR_MEMORY_LIMIT "
                         f"(now {os.environ.get('WMR_MEMORY_LIMIT') or f'{DEFAULT_SHARE:.0%} of the memory'})")
