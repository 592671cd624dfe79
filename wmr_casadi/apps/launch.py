"""The ``wmr`` program's entry point: a signal while its modules load ends it as one later would.

Loading the command's modules (numpy, CasADi) takes about a second, before :func:`~wmr_casadi.apps.cli.main`
sets its own handlers; Python's default one would print a traceback there and exit with -2.  The
command line module is run as the program (as ``python -m wmr_casadi.apps.cli`` runs it), whose first
lines make Ctrl-C and SIGTERM end it with exit status 130 and the one error line of an interrupt that
had nothing to keep, until those handlers are set.
"""
from __future__ import annotations

import runpy

__all__ = ["main"]


def main() -> int:
    """Run ``wmr`` with the command line of the process (the console script's entry point).

    Returns
    -------
    int
        The exit status (the program ends by ``SystemExit`` with it).
    """
    runpy.run_module("wmr_casadi.apps.cli", run_name="__main__", alter_sys=True)
    return 0
