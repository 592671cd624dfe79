"""The one table of run statuses (`wmr_casadi.status.Status`).

* Every status that any simulator can return is in the table: the test collects them from the
  source (every ``Status.X`` the package names, and every string literal that a stop tuple, a
  ``status`` assignment or a ``cause=`` passes), so a new stop written as a bare word fails here.
* Each member has one line of meaning, and the words are those that the files hold.
* Runs that end in different ways carry members of the table, and their summaries print the
  meaning; a trajectory file with a status outside the table is refused, naming the file and key.
"""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from wmr_casadi import FlatTerrain, Vehicle, VehicleSimulator
from wmr_casadi.errors import InputError
from wmr_casadi.results.trajectory import Trajectory
from wmr_casadi.status import Status, status_of

ROOT = Path(__file__).resolve().parents[1] / "wmr_casadi"
WORDS = ("completed", "domain", "singular_contact", "singular_velocity", "wedged", "events", "integrator",
         "interrupted")


def _literal_statuses(tree: ast.AST):
    """``(line, word)`` for each string literal used as a status: among the first two elements of a
    returned tuple or of one assigned to ``stop`` (``(status, message)``, ``(k, status, message)``),
    a value assigned to ``.status``, or a ``cause=`` / ``status=`` keyword."""
    for node in ast.walk(tree):
        values = []
        stop = isinstance(node, ast.Return) or (isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "stop" for t in node.targets))
        if stop and node.value is not None:   # the tuples it returns or assigns, nested ones too (``return None, (status, why)``)
            values += [e for t in ast.walk(node.value) if isinstance(t, ast.Tuple) for e in t.elts[:2]]
        if isinstance(node, ast.Assign):
            for target in node.targets:
                targets = target.elts if isinstance(target, ast.Tuple) else [target]
                vals = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
                values += [v for t, v in zip(targets, vals) if isinstance(t, ast.Attribute) and t.attr == "status"]
        if isinstance(node, ast.Call):
            values += [k.value for k in node.keywords if k.arg in ("cause", "status")]
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name.endswith("Run"):  # a run record (GridRun, EventRun) built with its status in place
                values += node.args
        for v in values:
            if isinstance(v, ast.Constant) and isinstance(v.value, str) and v.value.isidentifier():
                yield node.lineno, v.value


def _named_members(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "Status":
            yield node.lineno, node.attr


def test_every_status_the_package_returns_is_in_the_table():
    bare, unknown, named = [], [], set()
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "status.py":
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        for line, word in _literal_statuses(tree):
            # the planner's `status` is IPOPT's return status, not a run's; placement is an error cause
            if word in WORDS:
                bare.append(f"{path.relative_to(ROOT.parent)}:{line}: {word!r} (use Status.{word.upper()})")
        for line, attr in _named_members(tree):
            if attr in ("meaning", "stopped"):
                continue
            named.add(attr)
            if attr not in Status.__members__:
                unknown.append(f"{path.relative_to(ROOT.parent)}:{line}: Status.{attr}")
    assert not unknown, "statuses not in the table:\n" + "\n".join(unknown)
    assert not bare, "statuses written as bare words:\n" + "\n".join(bare)
    # every stop the simulators can make is named somewhere (a member nobody returns is dead)
    assert set(Status.__members__) - named - {"COMPLETED"} == set(), set(Status.__members__) - named


def test_the_collector_sees_a_bare_status(tmp_path):
    fake = ast.parse("def f():\n    return 'wedged', 'a message'\n"
                     "def e(t):\n    return GridRun(t, 'interrupted')\n"
                     "def g(t):\n    t.status = 'domain'\n"
                     "def h():\n    raise E('x', t=0.0, cause='singular_velocity')\n"
                     "def i():\n    stop = ('events', 'too many')\n    key = ('events', 1)\n"
                     "def j():\n    return None, ('wedged', 'why')\n")
    assert sorted(w for _, w in _literal_statuses(fake) if w in WORDS) == ["domain", "events", "interrupted", "singular_velocity",
                                                                 "wedged", "wedged"]


def test_the_table_words_and_meanings():
    assert tuple(s.value for s in Status) == WORDS
    for s in Status:
        assert s.meaning and "\n" not in s.meaning and s.meaning == s.meaning.strip()
        assert status_of(s.value) is s and s == s.value and str(s) == s.value
    assert not Status.COMPLETED.stopped and all(s.stopped for s in Status if s is not Status.COMPLETED)
    with pytest.raises(InputError, match=r"`status` 'stuck' is not a run status; allowed: completed, domain"):
        status_of("stuck", "`status`")


def _flat_run(inputs, t_end, domain=None):
    terrain = FlatTerrain() if domain is None else FlatTerrain(domain=domain)
    veh = Vehicle(terrain)
    return VehicleSimulator(veh, inputs).simulate(veh.place(0.0, 0.0, math.pi / 2), t_end=t_end, dt_out=0.05)


@pytest.mark.compile
def test_runs_carry_members_of_the_table_and_their_summaries_say_what_they_mean(tmp_path):
    done = _flat_run([1.0, 1.0, 0.0], 1.0)
    assert done.status is Status.COMPLETED and done.success
    # a flat square 2 m wide: driving ahead at 1 rad/s (0.3 m/s) leaves it within 10 s
    out = _flat_run([1.0, 1.0, 0.0], 10.0, domain=((-2.0, 2.0), (-2.0, 2.0)))
    assert not out.success and out.status is Status.DOMAIN
    assert out.summary().splitlines()[-1].endswith(f"[domain: {Status.DOMAIN.meaning}]")
    # the word is what the file holds, and it reads back as the member
    path = out.to_npz(tmp_path / "t.npz")
    assert str(np.load(path)["status"]) == "domain"
    assert Trajectory.from_npz(path).status is Status.DOMAIN


@pytest.mark.compile
def test_a_file_with_a_status_outside_the_table_is_refused(tmp_path):
    traj = _flat_run([1.0, 1.0, 0.0], 0.5)
    data = dict(np.load(traj.to_npz(tmp_path / "t.npz")))
    data["status"] = np.array("stuck")
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(InputError, match=r"bad\.npz'?: `status` 'stuck' is not a run status; allowed:"):
        Trajectory.from_npz(tmp_path / "bad.npz")
