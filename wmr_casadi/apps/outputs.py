"""Output folders and files written atomically, and strict JSON.

A command builds its files in a temporary sibling of ``--out`` and moves them
in only when it has written its set (:meth:`OutputFolder.commit`): a command
that fails before that leaves the earlier files intact, and one that commits
replaces the files it writes and removes the owned files (glob patterns) of an
earlier run that it did not write this time (a failed plan's older
``trajectory.npz``, a vehicle's ``tilts.png`` after a wheel run).  Only a file
the manifest (:data:`MANIFEST`, in the folder) lists as written by a command of
this library, unchanged since, is ever removed: a user's own ``tilts.png`` stays.
Files written one at a time (:func:`replace_file`) get the permissions the
user's umask gives, as ``open`` would.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError, WmrError, echo

__all__ = ["OutputFolder", "OWNS", "PENDING", "MANIFEST", "strict", "write_json", "replace_file", "os_reason",
           "out_path", "user_mode", "read_manifest"]

#: The temporary folders and files not yet committed or discarded (the CLI removes them when it must
#: exit from inside a computation that does not return, see ``apps/console.py``).
PENDING: set = set()

#: The file in an output folder that lists what the library's commands wrote there (name, size and
#: modification time of each file): the only files a later run may remove.
MANIFEST = ".wmr-manifest.json"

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


def out_path(value: Any, option: str = "--out", folder: bool = False) -> Path:
    """The path an ``--out`` option names, refusing an empty or blank one (it would mean the current folder).

    Parameters
    ----------
    value : str or Path
        The option's value.
    option : str
        The option, for the message.
    folder : bool
        The option names a folder (the message then says how to name the current one).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``value`` is empty or only blanks.
    """
    if not str(value).strip():
        raise InputError(f"{option} {echo(str(value))}: must name a {'folder' if folder else 'file'}, not be empty"
                         + (f" (write `{option} .` for the current folder)" if folder else ""))
    return Path(value)


def user_mode() -> int:
    """The permission bits a new file gets from the user's umask (``0o644`` under umask 022)."""
    mask = os.umask(0)  # the only way to read it; set back at once
    os.umask(mask)
    return 0o666 & ~mask


def _locked_ancestor(path: Path) -> Path | None:
    """The nearest existing folder at or above ``path``, if it is not writable (else None)."""
    here = next((a for a in (path, *path.parents) if a.exists()), None)
    return here if here is not None and here.is_dir() and not os.access(here, os.W_OK | os.X_OK) else None


def _cannot_create(option: str, out: Path, folder: Path, exc: OSError) -> InputError:
    """The error for a folder that cannot be made under ``folder``: which existing folder refuses, and why."""
    denied = _locked_ancestor(folder)
    if denied is not None or isinstance(exc, PermissionError):
        where = denied or next((a for a in (folder, *folder.parents) if a.exists()), folder)
        return InputError(f"{option} {out}: cannot create it: the folder {where}/ is not writable "
                          f"(permission denied); choose a folder you can write to")
    return InputError(f"{option} {out}: cannot create the output folder in {folder}/ ({os_reason(exc)})")


def _dangling(option: str, out: Path) -> InputError | None:
    """The error for an ``out`` that is a symbolic link to nothing, else None."""
    if out.is_symlink() and not out.exists():
        return InputError(f"{option} {out}: is a symbolic link to {os.readlink(out)}, which does not exist; "
                          f"create that folder first, or give another {option}")
    return None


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


def replace_file(out: str | Path, write, extensions: Sequence[str] | None = None, option: str = "--out") -> Path:
    """Write one output file atomically: ``write(tmp)`` writes a temporary sibling with the same extension,
    which then replaces ``out`` with the permissions of the user's umask (:func:`user_mode`).

    Parameters
    ----------
    out : str or Path
        The file.
    write : callable
        ``write(tmp)`` writes the file's contents to the path ``tmp``.
    extensions : sequence of str, optional
        The extensions the writer knows (``(".gif", ".mp4")``): another one is refused before anything is
        written, naming ``out`` (never the temporary file).
    option : str
        The option that named ``out``, for messages.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    InputError
        If ``out`` is empty, a folder, or a device or other special file, has an extension not in
        ``extensions``, or its folder cannot be created or written (the reason in words).
    """
    out = out_path(out, option)
    if out.is_dir():
        raise InputError(f"{option} {out}: is a folder; give a file name")
    if out.exists() and not out.is_file():  # replacing /dev/null by a file would break the system's
        raise InputError(f"{option} {out}: is not a regular file (a device, a pipe or a socket); give a file name")
    bad = _dangling(option, out)
    if bad is not None:
        raise bad
    if extensions is not None and out.suffix.lower() not in extensions:
        raise InputError(f"{option} {out}: unknown extension {out.suffix!r}; allowed: {', '.join(extensions)}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=f".tmp{out.suffix}", dir=out.parent)
        os.close(fd)
    except OSError as exc:
        raise _cannot_create(option, out, out.parent, exc) from None
    tmp = Path(name)
    PENDING.add(tmp)
    try:
        try:
            write(tmp)
        except WmrError as exc:  # the message names the file the user gave, not the temporary one
            raise type(exc)(str(exc).replace(str(tmp), str(out))) from None
        os.chmod(tmp, user_mode())  # mkstemp makes it 0600, whatever the umask
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
        PENDING.discard(tmp)
    return out


class OutputFolder:
    """The ``--out`` folder of a command, built in a temporary sibling and moved in by :meth:`commit`.

    Parameters
    ----------
    out : str or Path
        The folder (not empty: ``.`` is the current one).
    owns : sequence of str
        Glob patterns of the files the command owns (see :data:`OWNS`); a
        pattern starting with ``!`` excludes the files it matches.

    Raises
    ------
    InputError
        If ``out`` is empty, a file or a symbolic link to nothing, or its parent cannot be created or
        written.
    """

    def __init__(self, out: str | Path, owns: Sequence[str]):
        self.out = out_path(out, folder=True)
        self.owns = tuple(owns)
        self.committed = False
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"--out {self.out}: exists and is not a folder")
        bad = _dangling("--out", self.out)
        if bad is not None:
            raise bad
        # beside the folder the link names, if it is one: the files are then renamed within one file system
        parent = (self.out.resolve() if self.out.is_symlink() else self.out.absolute()).parent
        blocker = next((a for a in (parent, *parent.parents) if a.exists()), None)
        if blocker is not None and not blocker.is_dir():
            raise InputError(f"--out {self.out}: cannot create the output folder: {blocker} is a file")
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.dir = Path(tempfile.mkdtemp(prefix=f".{self.out.absolute().name}.", suffix=".tmp", dir=parent))
        except OSError as exc:
            # a folder the user may write in whose parent is not theirs (`--out .` in a home folder): the
            # files are built inside it, hidden, and renamed within it
            if not (self.out.is_dir() and os.access(self.out, os.W_OK | os.X_OK)):
                raise _cannot_create("--out", self.out, parent, exc) from None
            try:
                self.dir = Path(tempfile.mkdtemp(prefix=".wmr-tmp.", suffix=".tmp", dir=self.out))
            except OSError as inner:
                raise _cannot_create("--out", self.out, self.out, inner) from None
        PENDING.add(self.dir)

    def __truediv__(self, name: str) -> Path:
        return self.dir / name

    def owned(self, name: str) -> bool:
        """True if the command owns a file of this name."""
        take = [p for p in self.owns if not p.startswith("!")]
        drop = [p[1:] for p in self.owns if p.startswith("!")]
        return any(Path(name).match(p) for p in take) and not any(Path(name).match(p) for p in drop)

    def commit(self) -> None:
        """Move the files written into place; remove the owned files of an earlier run not written this time.

        A file is removed only if the manifest lists it and it is unchanged since (same size and
        modification time): a file of the same name that the user made or changed stays.

        Raises
        ------
        InputError
            If ``out`` cannot be created or written (the reason in words).
        """
        try:
            try:
                self.out.mkdir(parents=True, exist_ok=True)
            except PermissionError as exc:
                raise _cannot_create("--out", self.out, self.out.absolute().parent, exc) from None
            new = {p.name for p in self.dir.iterdir() if p.is_file()} - {MANIFEST}
            listed = read_manifest(self.out)
            for name, mark in list(listed.items()):
                old = self.out / name
                now = _mark(old)
                if now is None:  # gone: nothing to list
                    listed.pop(name)
                    continue
                if name in new or not self.owned(name):
                    continue
                if now == mark:
                    old.unlink()
                listed.pop(name)  # removed, or no longer the library's file
            for name in sorted(new):
                os.replace(self.dir / name, self.out / name)
            for name in new:
                listed[name] = _mark(self.out / name)
            _write_manifest(self.out, self.dir, listed)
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


def _mark(path: Path) -> list | None:
    """``[size, modification time in ns]`` of a regular file, or None (missing, or not a regular file)."""
    try:
        st = path.lstat()
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns] if stat.S_ISREG(st.st_mode) else None


def read_manifest(folder: str | Path) -> dict:
    """What the library's commands wrote in ``folder``: ``{name: [size, mtime_ns]}`` (:data:`MANIFEST`).

    A missing, unreadable or malformed manifest lists nothing: then nothing is removed.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    dict
    """
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text())
        files = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    if not isinstance(files, dict):
        return {}
    return {name: mark for name, mark in files.items()
            if isinstance(name, str) and "/" not in name and name not in ("", ".", "..", MANIFEST)
            and isinstance(mark, list) and len(mark) == 2 and all(isinstance(v, int) for v in mark)}


def _write_manifest(folder: Path, tmp_dir: Path, files: dict) -> None:
    """Write the manifest of ``folder`` whole (in ``tmp_dir``, then renamed), listing ``files``."""
    tmp = tmp_dir / MANIFEST
    tmp.write_text(json.dumps({"about": "the files wmr wrote here; a later run removes only these",
                               "files": dict(sorted(files.items()))}, indent=1))
    os.replace(tmp, folder / MANIFEST)
