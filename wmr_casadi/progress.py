"""Progress of long runs, on one updating line of a terminal.

A :class:`Progress` writes nothing until a phase (an integration, a solve)
has run for ``delay`` seconds of wall time, then rewrites a single line with
``\\r`` at most every ``interval`` seconds; :meth:`Progress.finish` ends the
line.  By default it is enabled only when its stream is a terminal, so that
logs, pipes, CI and notebooks stay clean; ``quiet=True`` silences it.

Producers (:func:`wmr_casadi.integrate.run_grid`, the planner) take a
``progress`` argument and call ``start``, ``update`` and ``finish``; they do
extra work to report (integrating in chunks, an IPOPT callback) only when
``progress.enabled`` is true.
"""
from __future__ import annotations

import sys
import time
from typing import IO, Optional, Union

__all__ = ["Progress", "as_progress", "DELAY", "INTERVAL"]

#: Default wall time (s) a phase runs before its first progress line.
DELAY = 1.0
#: Default least wall time (s) between two rewrites of the line.
INTERVAL = 0.1


class Progress:
    """A one-line progress reporter.

    Parameters
    ----------
    label : str
        Prefix of every line (e.g. the scenario file).
    stream : file-like, optional
        Where to write (default: ``sys.stderr`` at the time of each write).
    enabled : bool, optional
        Force reporting on or off; by default on only if ``stream.isatty()``.
    quiet : bool
        Disable reporting (overrides ``enabled``).
    delay : float, optional
        Wall time (s) a phase must run before its first line appears (default :data:`DELAY`).
    interval : float, optional
        Least wall time (s) between two rewrites of the line (default :data:`INTERVAL`).
    """

    def __init__(self, label: str = "", *, stream: Optional[IO[str]] = None, enabled: Optional[bool] = None,
                 quiet: bool = False, delay: Optional[float] = None, interval: Optional[float] = None):
        self.label = str(label)
        self._stream = stream
        if quiet:
            enabled = False
        elif enabled is None:
            enabled = _isatty(self.stream)
        self.enabled = bool(enabled)
        self.delay = float(DELAY if delay is None else delay)
        self.interval = float(INTERVAL if interval is None else interval)
        self.phase = ""
        self._t0 = time.perf_counter()
        self._last_write = None   # wall time of the last rewrite; None: nothing shown in this phase
        self._pending = ""        # the latest message (written by finish if it was throttled)
        self._width = 0           # length of the line on screen, to blank a longer previous line

    @property
    def stream(self) -> IO[str]:
        return self._stream if self._stream is not None else sys.stderr

    def start(self, phase: str = "") -> None:
        """Begin a phase (its name leads the line); restarts the ``delay`` clock."""
        if self._last_write is not None:
            self.finish()
        self.phase = str(phase)
        self._t0 = time.perf_counter()
        self._last_write = None
        self._pending = ""

    def update(self, message: str) -> None:
        """Show ``message`` (e.g. ``'t = 3.2 / 10 s, 812 steps'``) if the phase is old enough."""
        if not self.enabled:
            return
        self._pending = str(message)
        now = time.perf_counter()
        if now - self._t0 < self.delay:
            return
        if self._last_write is not None and now - self._last_write < self.interval:
            return
        self._write(now)

    def finish(self) -> None:
        """End the phase: show its last message and end the line (only if a line was shown)."""
        if not self.enabled or self._last_write is None:
            self._last_write = None
            return
        self._write(time.perf_counter())
        self.stream.write("\n")
        self.stream.flush()
        self._last_write = None
        self._width = 0

    def _write(self, now: float) -> None:
        head = ": ".join(part for part in (self.label, self.phase) if part)
        text = f"{head}: {self._pending}" if head else self._pending
        text += f" [{now - self._t0:.1f} s]"
        pad = " " * max(0, self._width - len(text))
        self.stream.write("\r" + text + pad)
        self.stream.flush()
        self._width = len(text)
        self._last_write = now

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.finish()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # closed or unusual streams
        return False


def as_progress(progress: Union[None, bool, Progress]) -> Optional[Progress]:
    """Normalise a ``progress`` argument: None/False -> None, True -> ``Progress()``, or the reporter itself."""
    if progress is None or progress is False:
        return None
    if progress is True:
        return Progress()
    if isinstance(progress, Progress):
        return progress
    from .errors import InputTypeError, describe
    raise InputTypeError(f"`progress` must be None, a bool or a wmr_casadi.progress.Progress, got {describe(progress)}")
