"""Helpers shared by the tests: numpy rotations from the documented conventions, tolerance units,
TOML writing, running the ``wmr`` command.  Tests import them from here, never from each other
(tests/test_layers.py checks that)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from wmr_casadi.simulation.integrators import IntegratorOptions

DEFAULT = IntegratorOptions()                          # rtol 1e-11, atol 1e-12
M = np.diag([-1.0, -1.0, 1.0])                         # Rz(pi), the documented wheel mounting


# --------------------------------------------------------------------------------------------
# numpy rotations, written from the documented conventions only
# --------------------------------------------------------------------------------------------

def Rx(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[o, z, z], [z, c, -s], [z, s, c]]), (0, 1), (-2, -1))


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[c, z, s], [z, o, z], [-s, z, c]]), (0, 1), (-2, -1))


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[c, -s, z], [s, c, z], [z, z, o]]), (0, 1), (-2, -1))


def rodrigues(w, s):
    """exp([w]_x s)."""
    th = np.linalg.norm(w) * s
    if th == 0:
        return np.eye(3)
    k = w / np.linalg.norm(w)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def vee_skew(A):
    return 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])


# --------------------------------------------------------------------------------------------
# tolerance units: errors compared with what the integrator's error control promises
# --------------------------------------------------------------------------------------------

def tol_unit(traj, opts=DEFAULT):
    """One tolerance unit ``atol + rtol * max|x|`` over a vehicle run's contact coordinates and joints."""
    X = np.concatenate([traj.contact_coords.reshape(len(traj.t), -1), traj.joints], 1)
    return opts.atol + opts.rtol * float(np.max(np.abs(X)))


def tolerance_units(a, b, opts):
    """Largest difference of two runs' states (N, n) in units of atol + rtol * max|y|."""
    return np.max(np.abs(a - b)) / (opts.atol + opts.rtol * np.max(np.abs(a)))


def n_steps(traj) -> int:
    """The integrator steps a run reports (the tests' global error bound is steps x one unit)."""
    steps = traj.stats.get("steps", -1)
    assert steps > 0, "the run must report its integrator steps (used as the global error bound)"
    return steps


def slip_away_from_transfers(traj, margin: int = 3):
    """Largest slip away from transfers (``margin`` samples), where the audit resolves the motion (with
    ``margin`` resolved samples on either side), in units of what the audit can see there: its
    resolution limit (1e-6 of the centre speed) plus its own estimate of the finite-difference error;
    and the share of the samples away from transfers that this covers."""
    a = traj.audit()
    away = np.ones(len(traj.t), bool)
    dt = traj.t[1] - traj.t[0]
    for te in traj.contact_events[:, 0]:
        away[np.abs(traj.t - te) <= (margin + 0.5) * dt] = False
    away[:margin] = away[-margin:] = False          # one-sided stencils at the ends
    ok = a.resolved_mask & away[:, None]            # where the audit resolves the motion, with a margin
    for s in range(1, margin + 1):
        ok[s:] &= a.resolved_mask[:-s]
        ok[:-s] &= a.resolved_mask[s:]
    units = a.slip_speed / (1e-6 * a.centre_speed + a.fd_error)
    return float(np.max(units[ok])), float(ok[away].mean())


# --------------------------------------------------------------------------------------------
# scenario files (the standard library only reads TOML) and the command line
# --------------------------------------------------------------------------------------------

def _fmt(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{" + ", ".join(f"{json.dumps(k)} = {_fmt(x)}" for k, x in v.items()) + "}"
    return repr(v)  # floats as Python writes them: nan and inf are TOML too


def dump_toml(data: dict) -> str:
    """TOML text of ``{section: {key: value}}`` (numbers, strings, booleans and lists of them); a
    section that is a list of tables is written as an array of tables (``[[obstacles]]``)."""
    out = []
    for section, table in data.items():
        for t, header in ([(t, f"[[{section}]]") for t in table] if isinstance(table, list)
                          else [(table, f"[{section}]")]):
            out.append(header)
            out += [f"{k} = {_fmt(v)}" for k, v in t.items()]
            out.append("")
    return "\n".join(out)


def write_toml(path: Path, data: dict) -> Path:
    path.write_text(dump_toml(data))
    return path


def run_cli(*args, timeout=300, **kw):
    """``python -m wmr_casadi.apps.cli ARGS`` in a subprocess (figures without a screen)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "wmr_casadi.apps.cli", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=timeout, **kw)


def assert_one_error_line(proc, code=1):
    """The command failed with ``code`` and one line ``wmr: error: ...`` on stderr, no traceback."""
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("wmr: error: "), proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    return lines[0]
