"""The test tiers: ``make test-fast`` runs exactly the tests that carry no tier marker, so none
marked slow; ``make test`` runs every test, and CI runs ``make test``; every marker that
pyproject.toml registers is used.

The commands are read as make would run them (``make -n``), and the tests they select from
pytest's own collection of the suite, in a separate process: the markers a test carries are
those of its function, class and module (``pytestmark``), as ``-m`` sees them.
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TIERS = {"slow", "notebook", "subprocess", "compile"}

needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")

# loaded into the collecting pytest with -p: writes every selected test's markers
PLUGIN = '''
import json, os


def pytest_collection_finish(session):
    with open(os.environ["TIERS_OUT"], "w") as fh:
        json.dump({item.nodeid: sorted({m.name for m in item.iter_markers()}) for item in session.items}, fh)
'''


def make_pytest_args(target: str) -> list[str]:
    """The arguments after ``python -m pytest`` in the recipe of ``make TARGET``."""
    res = subprocess.run(["make", "--no-print-directory", "-n", target], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stdout.splitlines() if "-m pytest" in line]
    assert len(lines) == 1, res.stdout
    argv = shlex.split(lines[0])
    return argv[argv.index("pytest") + 1:]


def collect(args: list[str], tmp: Path) -> dict[str, list[str]]:
    """Node id -> marker names of the tests ``pytest ARGS`` selects (collected, not run)."""
    (tmp / "tiers_plugin.py").write_text(PLUGIN)
    out = tmp / "selected.json"
    env = dict(os.environ, TIERS_OUT=str(out),
               PYTHONPATH=os.pathsep.join(p for p in (str(tmp), os.environ.get("PYTHONPATH")) if p))
    res = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "tiers_plugin",
                          "-p", "no:cacheprovider", *args], cwd=ROOT, capture_output=True, text=True,
                         env=env, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def full_suite(tmp_path_factory):
    args = make_pytest_args("test")
    # the whole suite: no marker expression, keyword or deselection narrows what `make test` runs
    assert not {"-m", "-k", "--deselect", "--ignore", "--ignore-glob"} & set(args), args
    return collect(args, tmp_path_factory.mktemp("full"))


@pytest.mark.slow
@pytest.mark.subprocess
@needs_make
def test_make_test_fast_runs_exactly_the_unmarked_tier(full_suite, tmp_path):
    fast = collect(make_pytest_args("test-fast"), tmp_path)
    assert fast, "make test-fast selects no test"
    assert [n for n in fast if "slow" in full_suite[n]] == [], "make test-fast selects tests marked slow"
    unmarked = {n for n, markers in full_suite.items() if not TIERS & set(markers)}
    assert set(fast) == unmarked, (sorted(set(fast) - unmarked)[:10], sorted(unmarked - set(fast))[:10])


@pytest.mark.slow
@pytest.mark.subprocess
@needs_make
def test_every_registered_marker_is_used(full_suite):
    lines = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["markers"]
    registered = {line.split(":")[0].strip() for line in lines}
    assert TIERS <= registered
    used = {m for markers in full_suite.values() for m in markers}
    assert registered - used == set(), "registered markers that no test carries"


def test_ci_runs_the_full_suite():
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "make test" in lines and not any(line.startswith("make test-fast") for line in lines)
