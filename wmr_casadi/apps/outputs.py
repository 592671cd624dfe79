"""Output folders and files written atomically, and strict JSON.

A command builds its files in a temporary sibling of ``--out`` and moves them
in only when it has written its set (:meth:`OutputFolder.commit`): a command
that fails before that leaves the earlier files intact, and one that commits
replaces only the files it owns (glob patterns), removing the owned files it
did not write this time (a failed plan's older ``trajectory.npz``, a vehicle's
``tilts.png`` after a wheel run).  Files of other kinds are never touched.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError, WmrError

__all__ = ["OutputFolder", "OWNS", "PENDING", "strict", "write_json", "replace_file", "os_reason"]

#: The temporary folders of the output folders not yet committed or discarded (the CLI removes them
#: when it must exit from inside a computation that does not return, see ``apps/console.py``).
PENDING: set = set()

#: The figures of ``wmr plan`` (named, not ``plan_*.png``: a run's ``plan_view.png`` is the simulation's).
PLAN_FIGURES = ("plan_inputs.png", "plan_tilts.png", "plan_path.png", "plan_map.png")
#: The figures of each run of ``wmr sweep --figures`` (``run03_tilts.png``).
SWEEP_RUN_FIGURES = "run[0-9]*_*.png"
#: The files each command owns in its --out folder (glob patterns; ``!`` marks kinds it leaves alone).
OWNS = {
    "simulate": ("trajectory.npz", "path.geojson", "view.html", "*.png", *(f"!{name}" for name in PLAN_FIGURES),
                 "!compare_*.png", "!sweep.png", f"!{SWEEP_RUN_FIGURES}"),
    "plan": ("plan.npz", "trajectory.npz", "path.geojson", "summary.json", "view.html", *PLAN_FIGURES),
    "compare": ("compare.json", "compare_*.png"),
    "sweep": ("sweep.csv", "sweep.png", SWEEP_RUN_FIGURES),
}


def os_reason(exc: OSError) -> str:
    """The reason of an OS error in words, without errno numbers (``permission denied``)."""
    return (exc.strerror or type(exc).__name__).lower()


def strict(value: Any) -> Any:
    """``value`` with every NaN or infinite float replaced by None (recursively), for strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # numpy scalars
        return strict(value.item())
    if hasattr(value, "tolist"):
        return strict(value.tolist())
    return value


def write_json(path: str | Path, data: Any, indent: int | None = 2) -> Path:
    """Write ``data`` as strict JSON (``null`` for a missing number; never ``NaN``).

    ``indent=None`` writes it on one line without spaces: json's C encoder then does the work (an
    indented dump runs in Python, five times slower on a path of thousands of points, and the file
    is three times larger).
    """
    path = Path(path)
    compact = (",", ":") if indent is None else None
    path.write_text(json.dumps(strict(data), indent=indent, separators=compact, allow_nan=False))
    return path


def replace_file(out: str | Path, write) -> Path:
    """Write one output file atomically: ``write(tmp)`` writes a temporary sibling with the same extension,
    which then replaces ``out``.

    Raises
    ------
    InputError
        If the folder of ``out`` cannot be created or written (the reason in words).
    """
    out = Path(out)
    if out.is_dir():
        raise InputError(f"--out {out}: is a folder; give a file name")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=out.suffix, dir=out.parent)
        os.close(fd)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write in the folder {out.parent}/ ({os_reason(exc)})") from None
    tmp = Path(name)
    try:
        try:
            write(tmp)
        except WmrError as exc:  # the message names the file the user gave, not the temporary one
            raise type(exc)(str(exc).replace(str(tmp), str(out))) from None
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


class OutputFolder:
    """The ``--out`` folder of a command, built in a temporary sibling and moved in by :meth:`commit`.

    Parameters
    ----------
    out : str or Path
        The folder.
    owns : sequence of str
        Glob patterns of the files the command owns (see :data:`OWNS`); a
        pattern starting with ``!`` excludes the files it matches.

    Raises
    ------
    InputError
        If ``out`` is a file, or its parent cannot be created or written.
    """

    def __init__(self, out: str | Path, owns: Sequence[str]):
        self.out = Path(out)
        self.owns = tuple(owns)
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"--out {self.out}: exists and is not a folder")
        parent = self.out.absolute().parent
        blocker = next((a for a in (parent, *parent.parents) if a.exists()), None)
        if blocker is not None and not blocker.is_dir():
            raise InputError(f"--out {self.out}: cannot create the output folder: {blocker} is a file")
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.dir = Path(tempfile.mkdtemp(prefix=f".{self.out.absolute().name}.", suffix=".tmp", dir=parent))
            PENDING.add(self.dir)
        except OSError as exc:
            raise InputError(f"--out {self.out}: cannot create the output folder in {parent}/ "
                             f"({os_reason(exc)})") from None
        self.committed = False

    def __truediv__(self, name: str) -> Path:
        return self.dir / name

    def owned(self, name: str) -> bool:
        """True if the command owns a file of this name."""
        take = [p for p in self.owns if not p.startswith("!")]
        drop = [p[1:] for p in self.owns if p.startswith("!")]
        return any(Path(name).match(p) for p in take) and not any(Path(name).match(p) for p in drop)

    def commit(self) -> None:
        """Move the files written into place; remove the owned files of ``out`` not written this time.

        Raises
        ------
        InputError
            If ``out`` cannot be created or written (the reason in words).
        """
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            new = {p.name for p in self.dir.iterdir() if p.is_file()}
            for old in self.out.iterdir():
                if old.is_file() and old.name not in new and self.owned(old.name):
                    old.unlink()
            for name in sorted(new):
                os.replace(self.dir / name, self.out / name)
        except OSError as exc:
            raise InputError(f"--out {self.out}: cannot write the output files ({os_reason(exc)})") from None
        finally:
            self.discard()
        self.committed = True

    def discard(self) -> None:
        """Remove the temporary folder (and what is left in it)."""
        shutil.rmtree(self.dir, ignore_errors=True)
        PENDING.discard(self.dir)

    def __enter__(self) -> "OutputFolder":
        return self

    def __exit__(self, *exc) -> None:
        if not self.committed:  # the command failed before its set was written: the earlier files stay
            self.discard()
