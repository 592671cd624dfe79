"""The notebooks run from top to bottom without error (their cells assert their own checks),
and are kept in git without outputs."""
import json
import shutil
import subprocess
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

pytestmark = pytest.mark.notebook

ROOT = Path(__file__).parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

# long enough for a slow CI runner (the slowest cell, a planner solve, takes ~10 s here), short enough to catch a hang
CELL_TIMEOUT = 240


def tracked_notebooks() -> list:
    """The notebooks git tracks (all of notebooks/*.ipynb when this is not a git checkout)."""
    git = shutil.which("git")
    if git is not None:
        res = subprocess.run([git, "ls-files", "--", "notebooks/*.ipynb"], cwd=ROOT, capture_output=True, text=True)
        if res.returncode == 0 and res.stdout.strip():
            return sorted(ROOT / line for line in res.stdout.split())
    return NOTEBOOKS


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.subprocess
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path):
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


def test_notebooks_in_git_have_no_outputs():
    paths = tracked_notebooks()
    assert paths, "no notebooks found"
    dirty = []
    for path in paths:
        # the raw JSON, not nbformat's reading of it: what would be committed
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        for k, cell in enumerate(cells):
            if cell["cell_type"] == "code" and (cell.get("outputs") or cell.get("execution_count") is not None):
                dirty.append(f"{path.name} cell {k}")
    assert not dirty, ("notebooks must be committed without outputs and execution counts "
                       "(jupyter nbconvert --clear-output --inplace notebooks/*.ipynb): " + ", ".join(dirty))


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_lab_installs_the_lab_extra_and_opens_the_notebooks():
    # dry run only: prints the commands, starts no server
    res = subprocess.run(["make", "-n", "-B", "lab"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    install = [k for k, line in enumerate(lines) if "pip install" in line and "'.[test,lab]'" in line]
    launch = [k for k, line in enumerate(lines) if line.strip().endswith("jupyter lab notebooks/")]
    assert install and launch and install[0] < launch[0], res.stdout
