"""Are the shipped problems' runs and plans bitwise those of another commit?

    .venv/bin/python benchmarks/compare_runs.py REF [--only NAME ...] [--keep DIR]

Checks out ``REF`` (a commit, tag or branch) in a temporary git worktree, runs every
``problems/*.toml`` with ``wmr simulate`` / ``wmr plan`` / ``wmr compare`` in that checkout and in
this one (each in its own process, the checkout first on ``PYTHONPATH``), and compares every array
of every ``.npz`` written, byte for byte (wall times excepted).  A refactor that claims to change
no number is checked this way; it prints one line per file and exits 1 on any difference.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TIMES = {"wall_time", "solve_time"}


def _command(path: Path) -> str:
    name = path.stem
    if name.startswith("plan_"):
        return "plan"
    if name.startswith("compare_"):
        return "compare"
    return "simulate"


def run_all(checkout: Path, out: Path, only: list[str]) -> None:
    """Every shipped problem of ``checkout`` (its own ``problems/``) into ``out/NAME``."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"}
    for path in sorted((checkout / "problems").glob("*.toml")):
        if only and path.stem not in only:
            continue
        cmd = _command(path)
        argv = [sys.executable, "-c", "import sys; from wmr_casadi.apps.cli import main; sys.exit(main())",
                cmd, str(path), "--out", str(out / path.stem)]
        argv += ["--no-figures", "--quiet"] if cmd == "simulate" else ["--quiet"] if cmd == "plan" else []
        done = subprocess.run(argv, cwd=checkout, env=env, capture_output=True, text=True)
        print(f"  {checkout.name}: {cmd} {path.name}: exit {done.returncode}", flush=True)


def compare(ref: Path, new: Path) -> int:
    """Print one line per ``.npz`` under ``ref``; the number of files that differ or are missing."""
    bad = 0
    for f in sorted(ref.rglob("*.npz")):
        rel = f.relative_to(ref)
        g = new / rel
        if not g.exists():
            print(f"MISSING {rel}")
            bad += 1
            continue
        with np.load(f) as a, np.load(g) as b:
            keys = set(a.files) | set(b.files)
            diff = sorted(k for k in keys - TIMES if k not in a.files or k not in b.files or a[k].dtype != b[k].dtype
                          or a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes())
        print(f"{'DIFF' if diff else 'same'} {rel} {' '.join(diff)}")
        bad += bool(diff)
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref", help="the commit to compare with")
    ap.add_argument("--only", nargs="+", default=[], metavar="NAME", help="problem names (file stems)")
    ap.add_argument("--keep", default=None, help="keep the outputs in this folder")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(args.keep or tmp)
        worktree = tmp / "ref_checkout"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(worktree), args.ref],
                       check=True, capture_output=True)
        try:
            run_all(worktree, tmp / "ref", args.only)
            run_all(ROOT, tmp / "new", args.only)
            bad = compare(tmp / "ref", tmp / "new")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(worktree)],
                           capture_output=True)
    print("every array bitwise equal" if not bad else f"{bad} file(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
