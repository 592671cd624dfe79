"""The Python examples in README.md and the guide (docs/guide.md) run as written, in that order (output folders
redirected to a temporary one); the README stays a front page."""
import re
from pathlib import Path

import matplotlib
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.compile, pytest.mark.subprocess]

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text() + (ROOT / "docs" / "guide.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(ROOT)  # the examples name files in problems/
    namespace: dict = {}
    for code in blocks:
        exec(compile(code.replace('"out/', f'"{tmp_path}/'), "README.md", "exec"), namespace)
    # the examples' own results: a slip-free case 3 and a successful plan
    assert namespace["traj"].audit().max_relative_slip < 1e-6
    assert namespace["plan"].success
    assert (tmp_path / "case3" / "trajectory.npz").is_file()


def test_the_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for command in ("make demo", "make test"):
        assert command in text
