"""What the ``wmr`` command shows on the terminal: one-line errors, one-line warnings of the library's
own, stderr without CasADi's warning lines, and the exit of a process stuck in a call into C.

Other packages' warnings and CasADi's are hidden unless ``--debug`` (see :func:`terminal`).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import sys
import warnings
from pathlib import Path
from typing import Iterator, TextIO

from .outputs import PENDING

__all__ = ["say_error", "show_warning", "QuietCasadi", "terminal", "exit_stuck", "PACKAGE_DIR"]

#: The package's folder: warnings raised from files below it are the library's own.
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def say_error(msg: str) -> None:
    """Print ``msg`` as the one line ``wmr: error: ...`` on stderr (its whitespace runs made one space).

    Parameters
    ----------
    msg : str
    """
    print(f"wmr: error: {' '.join(str(msg).split())}", file=sys.stderr)


def show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None:
    """A :func:`warnings.showwarning`: the library's warnings as one ``wmr: warning:`` line each.

    Other packages' warnings (and numpy's floating-point RuntimeWarnings, whatever line raised
    them) are not shown; ``--debug`` leaves Python's own display in place.

    Parameters
    ----------
    message : Warning or str
    category : type
        The warning's class.
    filename : str
        The file that raised it.
    lineno : int
    file : file-like, optional
        Unused: the line goes to stderr.
    line : str, optional
        Unused.
    """
    if issubclass(category, UserWarning) and Path(filename).resolve().is_relative_to(PACKAGE_DIR):
        print(f"wmr: warning: {' '.join(str(message).split())}", file=sys.stderr)


class QuietCasadi:
    """A stream without CasADi's own warning lines (``CasADi - ... WARNING(...)``), else ``stream``.

    The library reports the failures these lines are about itself, in its one error line.

    Parameters
    ----------
    stream : file-like
        Where everything else goes (sys.stderr).
    """

    def __init__(self, stream: TextIO):
        self._stream = stream
        self._line = ""  # CasADi writes a warning in pieces: held until its line ends

    def write(self, text: str) -> int:
        """Write ``text``, holding a line that may be CasADi's until it is known."""
        if not self._line and not "CasADi - ".startswith(text[:9]):
            return self._stream.write(text)
        self._line += text
        if "\n" in self._line or len(self._line) >= 9 and not self._line.startswith("CasADi - "):
            line, self._line = self._line, ""
            head, sep, rest = line.partition("\n")
            if not (head.startswith("CasADi - ") and "WARNING(" in head):
                self._stream.write(head + sep)
            if rest:
                self.write(rest)
        return len(text)

    def flush(self) -> None:
        """Write a held line unless it is CasADi's warning, then flush the stream."""
        if self._line:
            line, self._line = self._line, ""
            if not (line.startswith("CasADi - ") and "WARNING(" in line):
                self._stream.write(line)
        self._stream.flush()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def terminal(debug: bool) -> Iterator[None]:
    """The command's warnings and stderr for the block: filtered (see :func:`show_warning` and
    :class:`QuietCasadi`), or as Python and CasADi write them with ``debug``.

    Parameters
    ----------
    debug : bool
        ``--debug``: show everything.

    Yields
    ------
    None
    """
    quiet = contextlib.nullcontext() if debug else contextlib.redirect_stderr(QuietCasadi(sys.stderr))
    with warnings.catch_warnings(), quiet:
        if not debug:
            warnings.showwarning = show_warning
            warnings.simplefilter("always")
        yield


def exit_stuck() -> None:
    """End the process with exit status 130 from the signal watchdog's thread.

    Inside a long call into C there is nothing computed to keep: the temporary output folders are
    removed (the earlier output files stay) and one error line says so, on file descriptor 2
    directly (the main thread may be in the middle of a write to sys.stderr).
    """
    for tmp in list(PENDING):  # folders of OutputFolder, single files of replace_file
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
    os.write(2, b"wmr: error: interrupted during a long computation step (nothing computed yet "
                b"to keep; no output written)\n")
    os._exit(130)
