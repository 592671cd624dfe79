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
import inspect
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca

__all__ = ["compiled", "compiled_library", "compiled_on_demand", "jit_enabled", "cache_dir", "compiler", "build_library", "LAST_FALLBACK",
           "STATS", "CacheWarning", "verified", "remove_builds", "BUILD_PREFIX"]

#: Flags for the C compiler: -O1 compiled the vehicle model in half the time of -O2 and ran as fast.
CFLAGS = ["-O1", "-fPIC", "-shared"]

#: Why the last :func:`compiled` call returned the Functions uncompiled (None if it did not).
LAST_FALLBACK: str | None = None

#: Counters: libraries built, loaded from the cache, bad cache entries rebuilt, and the seconds spent compiling.
STATS = {"built": 0, "cached": 0, "rebuilt": 0, "compile_time": 0.0}


#: Prefix of the folders in the cache where a library is being built (then the process id and a dash).
BUILD_PREFIX = ".build-"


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
    key = hashlib.sha256((_build_identity(cc) + "\n" + source).encode()).hexdigest()[:24]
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


def _build_identity(cc: str) -> str:
    """What a library's bytes depend on besides its source: the compiler, its flags, CasADi, the machine."""
    return "\n".join([cc, _compiler_version(cc), *CFLAGS, ca.__version__, *_machine()])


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
    key = _functions_key(functions, tag, extra_source)
    if key is not None and key in _loaded:
        out, lib = _loaded[key]
        return list(out), lib
    try:
        lib = _indexed(tag, key)
        if lib is None:
            # the generator prefixes its helpers with the file name (tag_sq, tag_fmin, ...)
            cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
            for f in functions:
                cg.add(f)
            lib = str(build_library(cg.dump() + extra_source, tag))
            _index(tag, key, lib)
        out = [ca.external(f.name(), lib) for f in functions]
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        LAST_FALLBACK = f"compiling failed: {' '.join(str(exc).split())[:400] or repr(exc)}"
        return functions, None
    if key is not None:
        _loaded[key] = (out, lib)
    return list(out), lib


def compiled_on_demand(names: Sequence[str], identity: Sequence[ca.Function], build: Callable[[], Sequence[ca.Function]],
                       tag: str = "wmr", extra_source: str = "", context: str = "") -> tuple[list, str | None]:
    """Like :func:`compiled_library` of ``build()``, without calling ``build`` when the cache holds its library.

    Building some Functions costs more than loading their library: the vehicle model's Jacobian with
    common subexpressions eliminated takes a tenth of a second, its source as long again.  Here the
    library is found by cheaper Functions that determine what ``build`` returns (the same graphs
    before that elimination), the code that builds from them and ``context``.

    Parameters
    ----------
    names : sequence of str
        The names of the Functions ``build`` returns, in order.
    identity : sequence of casadi.Function
        Functions whose serializations, with ``context``, the source file of ``build`` and this
        module's, determine ``build()`` exactly.
    build : callable
        Returns the Functions to compile (as for :func:`compiled_library`); defined in a file (a
        ``build`` without one is called every time).
    tag, extra_source : str
        As for :func:`compiled_library`.
    context : str
        Whatever else ``build`` depends on (sizes, indices).

    Returns
    -------
    functions : list of casadi.Function
        Compiled (from the cache, or built and compiled), or ``build()`` unchanged if compiling is
        not possible (:data:`LAST_FALLBACK` says why).
    lib : str or None
        As for :func:`compiled_library`.
    """
    global LAST_FALLBACK
    if not jit_enabled() or _compiler() is None:
        return compiled_library(build(), tag, extra_source)
    try:
        code = Path(inspect.getsourcefile(build) or "").read_text()
    except (OSError, TypeError):  # code typed in (python -c): nothing to know it by, so built each time
        return compiled_library(build(), tag, extra_source)
    key = _functions_key(identity, tag, "\n".join([extra_source, context, *names, code, Path(__file__).read_text()]))
    if key is not None and key in _loaded:
        out, lib = _loaded[key]
        return list(out), lib
    lib = _indexed(tag, key)
    if lib is None:
        out, lib = compiled_library(build(), tag, extra_source)
        if lib is None:
            return out, None
        _index(tag, key, lib)
    else:
        LAST_FALLBACK = None
        out = [ca.external(name, lib) for name in names]
    if key is not None:
        _loaded[key] = (out, lib)
    return list(out), lib


def _functions_key(functions: Sequence[ca.Function], tag: str, extra_source: str) -> str | None:
    """A hash of what the generated source of ``functions`` is made from, or None if one cannot be serialized.

    For one CasADi version the C that :class:`casadi.CodeGenerator` writes is a function of the
    Functions, and a Function's serialization holds all of it: hashing the serializations finds the
    library without generating its source (a third of the cost of generating the vehicle model's).
    """
    h = hashlib.sha256("\n".join([tag, _build_identity(_compiler()), extra_source]).encode())
    for f in functions:
        try:
            h.update(b"\0" + f.serialize().encode())
        except RuntimeError:  # a Function CasADi cannot serialize: the source is generated and hashed
            return None
    return h.hexdigest()


def _index_path(tag: str, key: str) -> Path:
    return cache_dir() / "index" / f"{tag}_{key[:32]}"


def _indexed(tag: str, key: str | None) -> str | None:
    """The library recorded for the Functions of ``key`` (:func:`_index`), if it is there and whole.

    A library whose bytes do not match its checksum is not returned: the source is generated again
    and :func:`build_library` rebuilds it (with its :class:`CacheWarning`).
    """
    if key is None:
        return None
    try:
        lib = cache_dir() / _index_path(tag, key).read_text().strip()
    except OSError:
        return None
    if lib.parent != cache_dir() or not verified(lib):
        return None
    STATS["cached"] += 1
    return str(lib)


def _index(tag: str, key: str | None, lib: str) -> None:
    """Record that the Functions of ``key`` are compiled in ``lib`` (its file name, in the cache folder)."""
    if key is None:
        return
    path = _index_path(tag, key)
    # written whole, then renamed: a process reading it at the same time sees the old entry or the new
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(Path(lib).name + "\n")
        os.replace(tmp, path)
    except OSError:  # the library is there all the same: the next process generates its source again
        tmp.unlink(missing_ok=True)


def remove_builds(pids) -> int:
    """Remove the build folders that processes ``pids`` left in the cache (they were ended while compiling).

    Parameters
    ----------
    pids : iterable of int
        Processes that have ended.

    Returns
    -------
    int
        How many folders were removed.
    """
    removed = 0
    for pid in pids:
        for tmp in cache_dir().glob(f"{BUILD_PREFIX}{int(pid)}-*"):
            shutil.rmtree(tmp, ignore_errors=True)
            removed += 1
    return removed


def _build(cc: str, source: str, lib: Path) -> None:
    lib.parent.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    # build in a private directory, then rename: processes compiling the same model at once
    # never load a half-written library; its name holds the process id, so that whoever ends this
    # process (a sweep ending its workers) can remove it (see remove_builds)
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=f"{BUILD_PREFIX}{os.getpid()}-") as tmp:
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
