"""Ctrl-C (and, in the ``wmr`` command, SIGTERM) through CasADi's solvers.

CasADi looks for Ctrl-C inside IDAS's residual and IPOPT's callbacks, and turns
the ``KeyboardInterrupt`` it finds into a solver failure (``IDA_RES_FAIL``,
``NonIpopt_Exception_Thrown``).  Taken for a failure, an interrupt would be
retried or reported as an infeasible problem.  :func:`watch` counts the
signals that arrive while it is active, so that the code around a solver call
can tell an interrupt from a failure and raise :class:`Interrupted`, a
``KeyboardInterrupt`` that carries what was computed up to there.

This is the base layer: it imports nothing of the package.
"""
from __future__ import annotations

import contextlib
import functools
import signal
import threading
from typing import Any, Callable, Iterator

__all__ = ["Interrupted", "Watch", "watch", "on_signal", "received", "swallowed", "interruptible"]

_received = 0  # signals seen by on_signal since the process started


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
    """How many signals :func:`on_signal` has handled since the process started."""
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
    ``KeyboardInterrupt``) and put back after; elsewhere (another thread, a
    handler of the caller's own, SIGINT ignored) the handler is left alone and
    only signals that :func:`on_signal` handles are counted.

    Yields
    ------
    Watch
        ``fired`` tells whether a signal arrived.
    """
    mine = (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if mine:
        signal.signal(signal.SIGINT, on_signal)
    try:
        yield Watch()
    finally:
        if mine:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def swallowed(w: Watch, exc: BaseException | None = None, printed: list | None = None) -> bool:
    """True if a solver failure (or a solver that returned) was really an interrupt.

    Parameters
    ----------
    w : Watch
        The watch around the solver call.
    exc : exception, optional
        The solver's exception, if it raised.
    printed : list of str, optional
        What the solver wrote to stderr (CasADi names ``KeyboardInterrupt`` there).
    """
    if w.fired:
        return True
    texts = ([str(exc)] if exc is not None else []) + list(printed or [])
    return any("KeyboardInterrupt" in t for t in texts)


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
