"""Ctrl-C (and, in the ``wmr`` command, SIGTERM) through CasADi's solvers.

CasADi looks for Ctrl-C inside IDAS's residual and IPOPT's callbacks, and turns
the ``KeyboardInterrupt`` it finds into a solver failure (``IDA_RES_FAIL``,
``NonIpopt_Exception_Thrown``).  Taken for a failure, an interrupt would be
retried or reported as an infeasible problem.  CasADi's error says so only in
its text, so :func:`watch` counts the signals that arrive while it is active:
the code around a solver call tells an interrupt from a failure by the count
and raises :class:`Interrupted`, a ``KeyboardInterrupt`` that carries what was
computed up to there.  :func:`stop_on_signals` makes SIGTERM stop a command as
Ctrl-C does, and ends the process (through a callback of the caller's) when a
signal is not taken up because the main thread is inside a long call into C.

This is the base layer: it imports nothing of the package.
"""
from __future__ import annotations

import contextlib
import functools
import os
import select
import signal
import threading
import time
from typing import Any, Callable, Iterator

__all__ = ["Interrupted", "Watch", "watch", "on_signal", "received", "interruptible",
           "stop_on_signals", "SIGNAL_GRACE"]

_received = 0  # signals counted since the process started (by on_signal, or a handler watch wrapped)

#: Seconds the main thread has to take up a signal before :func:`stop_on_signals` gives up on it.
SIGNAL_GRACE = 0.35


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


@contextlib.contextmanager
def stop_on_signals(on_stuck: Callable[[], None], grace: float = SIGNAL_GRACE) -> Iterator[None]:
    """SIGTERM (and SIGINT) stop the block as Ctrl-C does, and a signal not taken up in time calls ``on_stuck``.

    Both signals are counted by :func:`on_signal` (so that the solvers tell an interrupt from a
    failure) while the block runs, and the previous handlers are put back after it (a command may
    run in-process).  Python runs a signal handler only between bytecodes, so a signal that
    arrives during a long call into C (CasADi building a model graph, LAPACK fitting a large DEM)
    would wait for the call to return.  The C-level handler still writes the signal to a wakeup
    pipe at once: a watchdog thread reads it and, if the handler has not run within ``grace``
    seconds, calls ``on_stuck`` from that thread.  Outside the main thread (where no handler can
    be set) the block runs unguarded.

    Parameters
    ----------
    on_stuck : callable
        Called without arguments in the watchdog thread; it is meant to end the process (the
        application's to choose how: the temporary files it removes, what it says, the exit
        status).  If it returns, the watchdog waits for the next signal.
    grace : float, optional
        Seconds the main thread has to take up a signal (default :data:`SIGNAL_GRACE`).

    Yields
    ------
    None
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    r, w = os.pipe()
    os.set_blocking(w, False)
    old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    stop = threading.Event()
    base = received()

    def watchdog() -> None:
        arrived = 0
        while not stop.is_set():
            if not select.select([r], [], [], 0.1)[0]:
                continue
            try:
                arrived += len(os.read(r, 64))
            except OSError:
                return
            deadline = time.monotonic() + grace
            while received() - base < arrived and time.monotonic() < deadline and not stop.is_set():
                time.sleep(0.01)
            if received() - base < arrived and not stop.is_set():
                on_stuck()

    guard = threading.Thread(target=watchdog, name="wmr-signal-watchdog", daemon=True)
    guard.start()
    try:
        yield
    finally:
        stop.set()
        with contextlib.suppress(OSError):  # wakes the watchdog's select (else the block's end waits up to 0.1 s)
            os.write(w, b"\0")
        guard.join()
        signal.set_wakeup_fd(old_fd)
        os.close(r)
        os.close(w)
        for sig, handler in old.items():
            signal.signal(sig, handler)
