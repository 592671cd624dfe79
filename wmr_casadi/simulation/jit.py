"""Compiling CasADi Functions to C with the system compiler, cached on disk.

The integrators spend their time in the model's residual and Jacobian.  CasADi's
virtual machine runs an SX graph several times slower than the same graph
compiled to C, so :func:`compiled` generates C for a group of Functions, builds
a shared library with the system C compiler and loads it back with
``casadi.external``.  Libraries are cached by a hash of the generated source, the
compiler command and version, the CasADi version and the machine (architecture and
operating system: a home folder shared by cluster nodes of different kinds keeps one
entry per kind), so that a model is compiled once per machine: later runs, and other
processes, load it in milliseconds.  Beside each library lies the SHA-256 of its bytes;
a library is loaded only after its bytes match it, because loading a truncated or
overwritten shared library can kill the process (a bus error) before Python can
report anything.  A bad entry is rebuilt, with one :class:`CacheWarning`.  If no compiler is
found or compiling fails, the Functions are returned unchanged (the virtual
machine gives the same numbers, only slower) and :data:`LAST_FALLBACK` says why.
:func:`compiled_library` also appends hand-written C (the lookups of
:mod:`wmr_casadi.lookups`) and returns the library's path; :func:`build_library`
builds a library from C alone.

Environment
-----------
``WMR_JIT=0``
    Never compile.
``WMR_JIT_CACHE``
    Cache directory (default ``$XDG_CACHE_HOME/wmr_casadi/jit`` or
    ``~/.cache/wmr_casadi/jit``).
``CC``
    The C compiler (default ``cc``, else ``gcc``).
"""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path
from typing import Sequence

import casadi as ca

__all__ = ["compiled", "compiled_library", "jit_enabled", "cache_dir", "compiler", "build_library", "LAST_FALLBACK",
           "STATS", "CacheWarning", "verified"]

#: Flags for the C compiler: -O1 compiled the vehicle model in half the time of -O2 and ran as fast.
CFLAGS = ["-O1", "-fPIC", "-shared"]

#: Why the last :func:`compiled` call returned the Functions uncompiled (None if it did not).
LAST_FALLBACK: str | None = None

#: Counters: libraries built, loaded from the cache, bad cache entries rebuilt, and the seconds spent compiling.
STATS = {"built": 0, "cached": 0, "rebuilt": 0, "compile_time": 0.0}


class CacheWarning(UserWarning):
    """A compiled library in the cache was damaged (its bytes do not match its checksum) and is rebuilt."""

_loaded: dict = {}


def jit_enabled() -> bool:
    """False if the environment variable ``WMR_JIT`` is ``0`` (or ``false``, ``no``, ``off``)."""
    return os.environ.get("WMR_JIT", "1").strip().lower() not in ("0", "false", "no", "off")


def cache_dir() -> Path:
    """Directory holding the compiled libraries (see the module's Environment)."""
    env = os.environ.get("WMR_JIT_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "wmr_casadi" / "jit"


def compiler() -> str | None:
    """The C compiler's path (``CC``, else ``cc``, else ``gcc``), or None; None too with ``WMR_JIT=0``."""
    return _compiler() if jit_enabled() else None


def build_library(source: str, tag: str) -> Path:
    """The shared library built from C ``source``, cached by a hash of the source and the compiler command.

    Parameters
    ----------
    source : str
        C source.
    tag : str
        Prefix of the library's file name.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    RuntimeError, OSError
        If there is no compiler (or ``WMR_JIT=0``) or the build fails.
    """
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC), or WMR_JIT=0")
    identity = "\n".join([cc, _compiler_version(cc), *CFLAGS, ca.__version__, *_machine()])
    key = hashlib.sha256((identity + "\n" + source).encode()).hexdigest()[:24]
    lib = cache_dir() / f"{tag}_{key}.so"
    if lib.exists():
        if verified(lib):
            STATS["cached"] += 1
            return lib
        warnings.warn(f"compiled model {lib} is damaged (its bytes do not match {_checksum_path(lib).name}); "
                      f"rebuilding it", CacheWarning, stacklevel=2)
        STATS["rebuilt"] += 1
    _build(cc, source, lib)
    return lib


def _machine() -> tuple:
    """What a compiled library depends on besides its source and compiler: the architecture and the OS."""
    return (platform.machine(), platform.system(), platform.libc_ver()[0] or "-", platform.libc_ver()[1] or "-")


@functools.lru_cache(maxsize=None)
def _compiler_version(cc: str) -> str:
    """The first line of ``cc --version`` (an upgraded compiler builds new libraries)."""
    try:
        proc = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (proc.stdout.strip().splitlines() or ["unknown"])[0]


def _checksum_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verified(lib: str | Path) -> bool:
    """Whether the library's bytes match the checksum written beside it when it was built.

    Parameters
    ----------
    lib : str or Path
        A library of the cache.

    Returns
    -------
    bool
        False for a missing or unreadable library or checksum, or a mismatch.
    """
    lib = Path(lib)
    try:
        expected = _checksum_path(lib).read_text().strip()
        return expected == _digest(lib)
    except OSError:
        return False


def _compiler() -> str | None:
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def compiled(functions: Sequence[ca.Function], tag: str = "wmr") -> list:
    """The Functions compiled to C (one shared library), or unchanged if that is not possible.

    Parameters
    ----------
    functions : sequence of casadi.Function
        SX (or MX) Functions that CasADi can generate C for (no call nodes
        of interpolants with large tables: their data would be written into
        the source).  Names must be distinct and must not start with ``tag + "_"``.
    tag : str
        Prefix of the library's file name.

    Returns
    -------
    list of casadi.Function
        Same names, inputs and outputs, in the same order.
    """
    return compiled_library(functions, tag)[0]


def compiled_library(functions: Sequence[ca.Function], tag: str = "wmr",
                     extra_source: str = "") -> tuple[list, str | None]:
    """Like :func:`compiled`, and the library's path.

    Parameters
    ----------
    functions : sequence of casadi.Function
        As for :func:`compiled`.  A Function ``f`` whose library also defines
        ``jac_f`` gets its Jacobian from there (CasADi's rule for externals).
    tag : str
        Prefix of the library's file name.
    extra_source : str
        C appended to the generated code: the definitions of external
        functions that the Functions call (see :mod:`wmr_casadi.lookups`).

    Returns
    -------
    functions : list of casadi.Function
        Compiled, or unchanged if that was not possible (:data:`LAST_FALLBACK` says why).
    lib : str or None
        The library's path; None when the Functions came back uncompiled.
    """
    global LAST_FALLBACK
    LAST_FALLBACK = None
    functions = list(functions)
    if not jit_enabled():
        LAST_FALLBACK = "WMR_JIT=0"
        return functions, None
    if _compiler() is None:
        LAST_FALLBACK = "no C compiler found (set CC)"
        return functions, None
    # the generator prefixes its helpers with the file name (tag_sq, tag_fmin, ...)
    cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    source = cg.dump() + extra_source
    key = hashlib.sha256(source.encode()).hexdigest()
    if key in _loaded:
        out, lib = _loaded[key]
        return list(out), lib
    try:
        lib = str(build_library(source, tag))
        out = [ca.external(f.name(), lib) for f in functions]
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        LAST_FALLBACK = f"compiling failed: {' '.join(str(exc).split())[:400] or repr(exc)}"
        return functions, None
    _loaded[key] = (out, lib)
    return list(out), lib


def _build(cc: str, source: str, lib: Path) -> None:
    lib.parent.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    # build in a private directory, then rename: processes compiling the same model at once
    # never load a half-written library
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src = Path(tmp) / "model.c"
        src.write_text(source)
        out = Path(tmp) / lib.name
        # relative names: the library's bytes do not depend on the temporary directory, so that
        # processes building the same model at once write the same bytes as its checksum says
        proc = subprocess.run([cc, *CFLAGS, "-o", out.name, src.name, "-lm"], capture_output=True, text=True,
                              timeout=600, cwd=tmp)
        if proc.returncode != 0:
            lines = proc.stderr.strip().splitlines() or [""]
            first = next((ln for ln in lines if "error" in ln.lower()), lines[-1])
            raise RuntimeError(f"{cc} exited with {proc.returncode}: {first.strip()[:300]}")
        # the checksum first, then the library: a reader that finds the library finds its checksum
        digest = Path(tmp) / "checksum"
        digest.write_text(_digest(out) + "\n")
        os.replace(digest, _checksum_path(lib))
        os.replace(out, lib)
    STATS["built"] += 1
    STATS["compile_time"] += time.perf_counter() - tic
