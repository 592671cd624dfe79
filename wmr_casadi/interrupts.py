"""Ctrl-C (and, in the ``wmr`` command, SIGTERM) through CasADi's solvers.

CasADi looks for Ctrl-C inside IDAS's residual and IPOPT's callbacks, and turns
the ``KeyboardInterrupt`` it finds into a solver failure (``IDA_RES_FAIL``,
``NonIpopt_Exception_Thrown``).  Taken for a failure, an interrupt would be
retried or reported as an infeasible problem.  CasADi's error says so only in
its text, so :func:`watch` counts the signals that arrive while it is active:
the code around a solver call tells an interrupt from a failure by the count
and raises :class:`Interrupted`, a ``KeyboardInterrupt`` that carries what was
computed up to there.

This is the base layer: it imports nothing of the package.
"""
from __future__ import annotations

import contextlib
import functools
import signal
import threading
from typing import Any, Callable, Iterator

__all__ = ["Interrupted", "Watch", "watch", "on_signal", "received", "interruptible"]

_received = 0  # signals counted since the process started (by on_signal, or a handler watch wrapped)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM in the ``wmr`` command) stopped a computation.

    A ``KeyboardInterrupt``, so that it propagates as one; ``partial`` is what
    was computed up to there (a :class:`~wmr_casadi.results.Trajectory` for a
    simulation, a plan for the planner) or None.
    """

    def __init__(self, message: str = "interrupted", partial: Any = None):
        super().__init__(message)
        self.partial = partial


def on_signal(signum: int, frame: Any) -> None:
    """Signal handler: count the signal, then raise ``KeyboardInterrupt`` as Python's own handler does."""
    global _received
    _received += 1
    raise KeyboardInterrupt


def received() -> int:
    """How many signals were counted since the process started (:func:`on_signal`, handlers :func:`watch` wraps)."""
    return _received


class Watch:
    """The signals counted since it was made (see :func:`watch`)."""

    def __init__(self) -> None:
        self._start = _received

    @property
    def fired(self) -> bool:
        """True if a counted signal arrived since the watch began."""
        return _received > self._start


@contextlib.contextmanager
def watch() -> Iterator[Watch]:
    """Count Ctrl-C while the block runs.

    In the main thread, with Python's default SIGINT handler in place, the
    handler is replaced by :func:`on_signal` for the block (it still raises
    ``KeyboardInterrupt``) and put back after; a handler of the caller's own is
    wrapped for the block, so that a ``KeyboardInterrupt`` it raises is counted
    too.  Elsewhere (another thread, SIGINT ignored) the handler is left alone:
    no Python handler runs there, so no solver sees an interrupt.

    Yields
    ------
    Watch
        ``fired`` tells whether a signal arrived.
    """
    previous = signal.getsignal(signal.SIGINT) if threading.current_thread() is threading.main_thread() else None
    if previous is signal.default_int_handler:
        replaced = on_signal
    elif callable(previous) and previous is not on_signal and not getattr(previous, "counts_interrupts", False):
        replaced = _counting(previous)
    else:  # not the main thread, SIG_IGN or SIG_DFL, or already counted
        replaced = None
    if replaced is not None:
        signal.signal(signal.SIGINT, replaced)
    try:
        yield Watch()
    finally:
        if replaced is not None:
            signal.signal(signal.SIGINT, previous)


def _counting(handler: Callable) -> Callable:
    """``handler`` that counts the ``KeyboardInterrupt`` it raises, as :func:`on_signal` does."""

    def counted(signum: int, frame: Any) -> Any:
        global _received
        try:
            return handler(signum, frame)
        except KeyboardInterrupt:
            _received += 1
            raise

    counted.counts_interrupts = True  # a nested watch does not wrap it again (one signal, one count)
    return counted


def interruptible(func: Callable) -> Callable:
    """Run ``func`` under :func:`watch`; raise :class:`Interrupted` (with ``func``'s result as
    ``partial``) if a signal arrived that a solver inside swallowed, and turn a plain
    ``KeyboardInterrupt`` into :class:`Interrupted` without a partial result."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with watch() as w:
            try:
                result = func(*args, **kwargs)
            except Interrupted:
                raise
            except KeyboardInterrupt:
                raise Interrupted() from None
        if w.fired:
            raise Interrupted(partial=result)
        return result

    return wrapper
