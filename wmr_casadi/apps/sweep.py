"""Parameter sweeps: run every combination of overridden scenario keys, in parallel, into one table.

A sweep is a scenario file plus axes, each a key path of the file and a list of
values (``vehicle.r1 = 0.03, 0.05, 0.08``); the runs are the Cartesian product
of the axes.  Each run applies its overrides to the file's dictionary and builds
the scenario with :func:`wmr_casadi.scenario.scenario_from_dict`, so every value
goes through the scenario's own key checking.  Runs go to local worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`) or to a Dask cluster; what
is sent is the dictionary, the file's path and the overrides, never CasADi
objects (they cannot be pickled), and each worker builds its own model.

Every combination is built once in the calling process before any run starts
(building is cheap, running is not): a key the schema does not know rejects the
whole sweep with a message naming the combination, and a bad value (a negative
radius, a rate that is a string) becomes that run's error row without a run.
"""
from __future__ import annotations

import copy
import csv
import itertools
import math
import os
import re
import signal
import time
import tempfile
import tomllib
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np

from ..errors import InputError, InputTypeError, WmrError, describe
from ..scenarios.plan import PlanScenario
from ..scenarios.schema import UnknownKeyError, read_toml
from ..scenarios.loader import scenario_from_dict

__all__ = ["Axis", "Sweep", "SweepResult", "run_sweep", "parse_set", "split_values", "parse_value",
           "run_case", "run_pngs", "FIGURES", "PNGS"]

#: Columns of every row after the run number and the swept keys, in order.
FIGURES = ("success", "error", "t_final", "samples", "steps", "wall_time", "max_slip", "audit_resolved", "max_slip_speed",
           "max_contact_residual", "max_closure_residual", "max_tilt", "final_x", "final_y", "final_z",
           "final_heading", "transfers")

#: The key of a row that holds the run's figures as PNG bytes by name (``figures=True``; not a column).
PNGS = "_pngs"

#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = 10.0

_KEY_PART = re.compile(r"[A-Za-z0-9_-]+")
# a value that is not a TOML literal but looks like a plain word or file name is taken as a string
_BARE_WORD = re.compile(r"[A-Za-z0-9_.+\-/~:]+")


# --set parsing ---------------------------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """Split a list of TOML literals on the commas that are not inside brackets, braces or quotes.

    Parameters
    ----------
    text : str
        For example ``'0.1, [1, 2], {poly = [0, 1]}, "a,b"'``.

    Returns
    -------
    list of str
        The pieces, stripped (``['0.1', '[1, 2]', '{poly = [0, 1]}', '"a,b"']``).

    Raises
    ------
    InputError
        On an unclosed or unbalanced bracket, brace or quote.
    """
    pieces, depth, quote, start, k = [], [], None, 0, 0
    closing = {"]": "[", "}": "{"}
    while k < len(text):
        c = text[k]
        if quote is not None:
            if quote == '"' and c == "\\":
                k += 2  # an escaped character inside a basic string
                continue
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth.append(c)
        elif c in "]}":
            if not depth or depth.pop() != closing[c]:
                raise InputError(f"unbalanced {c!r} at character {k + 1} of {text!r}")
        elif c == "," and not depth:
            pieces.append(text[start:k].strip())
            start = k + 1
        k += 1
    if quote is not None:
        raise InputError(f"unclosed quote {quote} in {text!r}")
    if depth:
        raise InputError(f"unclosed {depth[-1]!r} in {text!r}")
    pieces.append(text[start:].strip())
    return pieces


def parse_value(text: str) -> Any:
    """One value of a ``--set`` list: a TOML literal, or a plain word taken as a string.

    ``0.05`` is a float, ``3`` an int, ``true`` a bool, ``"x"`` a string,
    ``[1, 2]`` an array, ``{poly = [0, 1]}`` an inline table; a word made of
    letters, digits and ``._-/+:~``, with a letter or ``/`` in it, that is not a
    literal (``coordinated``, ``a.npz``, ``dem/100x100.npz``) is the string itself.

    Raises
    ------
    InputError
        If the text is empty or neither a literal nor a plain word.
    """
    if not text:
        raise InputError("empty value (two commas in a row, or a trailing comma?)")
    if "\n" in text or "\r" in text:
        raise InputError(f"value {text!r} spans several lines")
    try:
        doc = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError as exc:
        if _BARE_WORD.fullmatch(text) and re.search(r"[A-Za-z/]", text):
            return text
        raise InputError(f"value {text!r} is not a TOML literal ({exc}); quote strings that are not "
                         f"plain words, e.g. '\"a b\"'") from None
    if set(doc) != {"v"}:  # e.g. a comment or a second assignment smuggled into the value
        raise InputError(f"value {text!r} is not a single TOML literal")
    return doc["v"]


def parse_set(spec: str) -> tuple[str, list]:
    """Parse one ``--set KEY=V1,V2,...``.

    Parameters
    ----------
    spec : str
        A dotted key path of the scenario file (``vehicle.r1``,
        ``inputs.theta2_dot``, ``terrain``), ``=``, and a comma-separated
        list of values (see :func:`split_values`, :func:`parse_value`).

    Returns
    -------
    key : str
    values : list
        At least one value.

    Raises
    ------
    InputError
        Naming the ``--set`` argument and what is wrong with it.
    """
    if not isinstance(spec, str):
        raise InputTypeError(f"--set must be a string KEY=V1,V2,..., got {describe(spec)}")
    if "=" not in spec:
        raise InputError(f"--set {spec!r}: expected KEY=V1,V2,... (e.g. vehicle.r1=0.03,0.05)")
    key, _, text = spec.partition("=")
    key = key.strip()
    try:
        _key_parts(key)
        values = [parse_value(v) for v in split_values(text)]
    except InputError as exc:
        raise InputError(f"--set {spec!r}: {exc}") from None
    return key, values


def _key_parts(key: str) -> tuple[str, ...]:
    parts = tuple(key.split("."))
    if not key or not all(_KEY_PART.fullmatch(p) for p in parts):
        raise InputError(f"key {key!r} must be a dotted path of names (letters, digits, _ and -), "
                         f"e.g. vehicle.r1")
    return parts


def apply_overrides(data: dict, overrides: Iterable[tuple[str, Any]], source: str = "scenario") -> dict:
    """A deep copy of a scenario dictionary with ``key.path = value`` overrides applied.

    Missing tables on the way are created (so ``simulation.t_end`` works in a
    file without ``[simulation]``); a key on the way that is not a table is an
    :class:`~wmr_casadi.scenario.UnknownKeyError` (the path does not exist in any scenario).
    """
    out = copy.deepcopy(data)
    for key, value in overrides:
        parts = _key_parts(key)
        node = out
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise UnknownKeyError(f"{source}: cannot set `{key}`: `{'.'.join(parts[:depth + 1])}` is "
                                 f"{describe(node)}, not a table")
        node[parts[-1]] = copy.deepcopy(value)
    return out


def _text(value: Any) -> str:
    """A value as written in the table: strings bare, the rest as TOML."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def _toml(value: Any) -> str:
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"' if isinstance(value, str) else _text(value)


# one run -----------------------------------------------------------------------------------------
def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "(no message)"
    return text if isinstance(exc, (WmrError, ValueError, TypeError, OSError)) else f"{type(exc).__name__}: {text}"


def trajectory_figures(traj) -> dict:
    """The summary figures of a (possibly partial) trajectory, as in a sweep row.

    ``max_slip`` is the largest relative slip of any wheel from the independent
    audit of the exported poses (None, with ``audit_resolved`` False, where the
    samples are too coarse to resolve the motion: see :attr:`SlipAudit.resolved`), ``max_tilt`` the largest ``|delta_i|`` of any tilt joint
    of a vehicle or ``|u - pi/2|`` of a single wheel (its lean against the
    ground normal), the final pose that of P (vehicle) or of the wheel centre,
    ``final_heading`` the vehicle's heading (rad; none for a single wheel), ``transfers`` the
    contact transfers (:mod:`wmr_casadi.simulation.events`).
    """
    n = len(traj.t)
    fig = {"t_final": float(traj.t[-1]) if n else None, "samples": n,
           "steps": int(traj.stats.get("steps", -1)) if traj.stats.get("steps", -1) >= 0 else None,
           "transfers": 0 if traj.contact_events is None else int(len(traj.contact_events))}
    if n >= 5:  # the audit's finite differences need five samples
        a = traj.audit()
        # slip the samples cannot resolve is the sampling's, not the motion's: no figure then
        fig.update(max_slip=a.max_relative_slip if a.resolved else None, audit_resolved=a.resolved,
                   max_slip_speed=a.max_slip_speed if a.resolved else None,
                   max_contact_residual=a.max_contact_residual)
    if traj.closure is not None and n:
        fig["max_closure_residual"] = traj.max_closure_residual()
    if n and traj.joints is not None:
        fig["max_tilt"] = traj.max_tilt()
        P, fwd = traj.platform_p[-1], traj.platform_R[-1][:, 1]
        o = traj.origin  # the file's coordinates, as everything a run writes
        fig.update(final_x=float(P[0] + o[0]), final_y=float(P[1] + o[1]), final_z=float(P[2]),
                   final_heading=float(np.arctan2(fwd[1], fwd[0])))
    elif n:
        fig["max_tilt"] = float(np.max(np.abs(traj.contact_coords[:, 0, 0] - math.pi / 2)))
        c = traj.wheel_center[-1, 0]
        fig.update(final_x=float(c[0] + traj.origin[0]), final_y=float(c[1] + traj.origin[1]), final_z=float(c[2]))
    return fig


def run_pngs(traj) -> dict:
    """The figures ``wmr simulate`` draws of a run (:meth:`Trajectory.plot`), as PNG bytes by name.

    Drawn where the run ran (a worker) and sent back as bytes, so that the calling process writes
    them into its output folder, on a Dask cluster too.
    """
    with tempfile.TemporaryDirectory() as tmp:
        traj.plot(tmp)
        return {png.stem: png.read_bytes() for png in sorted(Path(tmp).glob("*.png"))}


def run_case(data: dict, path: str, overrides: Sequence[tuple[str, Any]], figures: bool = False) -> dict:
    """Build and run one combination; never raises for a failed run (the error is in the row).

    This is the pure function sent to the workers (local processes or Dask).

    Parameters
    ----------
    data : dict
        The scenario file's dictionary (not modified).
    path : str
        The scenario file's path (for messages and relative terrain files).
    overrides : sequence of (str, value)
        Dotted key paths and their values for this run.
    figures : bool
        Also draw the run's figures (:func:`run_pngs`) into the row's :data:`PNGS` key, for a run
        of at least five samples (as ``wmr simulate``).

    Returns
    -------
    dict
        The keys of :data:`FIGURES` (None where a figure does not apply).
    """
    row = dict.fromkeys(FIGURES)
    tic = time.perf_counter()
    try:
        scen = scenario_from_dict(apply_overrides(data, overrides, path), path)
        if isinstance(scen, PlanScenario):
            raise InputError(f"{path}: a planning problem ([goal] section); sweeps run simulations only")
        traj = scen.run()
        # a run that stops early is a failed row with its partial figures and the stop's message
        row.update(trajectory_figures(traj), success=traj.success,
                   error="" if traj.success else " ".join(traj.message.split()))
        if figures and len(traj.t) >= 5:
            row[PNGS] = run_pngs(traj)
    except Exception as exc:  # noqa: BLE001 - any failure of one run is recorded and the sweep goes on
        row.update(success=False, error=_one_line(exc))
    row["wall_time"] = time.perf_counter() - tic
    return row


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent stops the sweep, the workers must not print tracebacks;
    # SIGTERM (how the parent ends running workers) ends a worker at once, whatever handler it inherited
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


# the sweep ---------------------------------------------------------------------------------------
@dataclass
class Axis:
    """One swept key: its dotted path, its values and how each is written in the table."""

    key: str
    values: list
    labels: list = field(default_factory=list)

    def __post_init__(self):
        if not self.labels:
            self.labels = [_text(v) for v in self.values]


@dataclass
class SweepResult:
    """The rows of a sweep, by run number.

    Attributes
    ----------
    rows : list of dict
        One per finished run, sorted by ``run``: ``run``, the swept keys
        (numbers as numbers, other values as written), then :data:`FIGURES`.
    columns : list of str
    axes : list of Axis
    n_runs : int
        Number of combinations (rows may be fewer if interrupted).
    interrupted : bool
        True if the sweep was stopped (Ctrl-C) before every run finished.
    """

    columns: list
    axes: list
    n_runs: int
    rows: list = field(default_factory=list)
    interrupted: bool = False

    @property
    def failed(self) -> list:
        """The rows of the runs that did not succeed."""
        return [r for r in self.rows if not r["success"]]

    def to_csv(self, path: str | Path) -> Path:
        """Write the rows to ``path`` (CSV, one header line; empty cells for figures that do not apply)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, self.columns)
            w.writeheader()
            w.writerows(self.rows)
        os.replace(tmp, path)  # a reader never sees a half-written table
        return path

    def plot(self, path: str | Path | None = None):
        """Max slip and max tilt against the first numeric swept key, one line per value of the others.

        Failed runs are left out (their number is in the title). With
        ``path``, the figure is also saved as PNG.

        Returns
        -------
        matplotlib Figure
        """
        from ..viz import plots  # matplotlib is imported by the commands that draw, not by every sweep worker
        fig = plots.plot_sweep(self.rows, self.axes, self.interrupted)
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, dpi=110)
        return fig


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Sweep:
    """A scenario file and the axes to sweep.

    Parameters
    ----------
    file : str or Path
        Scenario file (wheel or vehicle simulation; planning files are
        rejected).
    sets : sequence of str or mapping of str to sequence
        ``"KEY=V1,V2"`` strings as on the command line (values are TOML
        literals, see :func:`parse_set`) or ``{"vehicle.r1": [0.03, 0.05]}``.
    terrain : sequence of str or Path, optional
        DEM files to sweep (relative to the current folder): the axis
        ``terrain.file``, with ``terrain.kind = "dem"``.

    Raises
    ------
    InputError
        For bad syntax, a key given twice, an unreadable file.
    """

    def __init__(self, file: str | Path, sets: Sequence[str] | Mapping[str, Sequence] = (),
                 terrain: Sequence[str | Path] = ()):
        self.path = Path(file).resolve()  # workers elsewhere (Dask) resolve relative terrain files from it
        self.data = read_toml(Path(file))
        items = list(sets.items()) if isinstance(sets, Mapping) else [parse_set(s) for s in sets]
        self.axes: list[Axis] = []
        for key, values in items:
            _key_parts(key)
            if isinstance(values, np.ndarray):
                values = values.tolist()  # plain Python numbers, as TOML would give
            if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not len(values):
                raise InputError(f"sweep key {key!r}: needs a non-empty list of values, got {describe(values)}")
            self._add(Axis(key, list(values)))
        self.fixed: list[tuple[str, Any]] = []
        if terrain:
            files = [str(Path(f).resolve()) for f in terrain]
            self._add(Axis("terrain.file", files, [str(f) for f in terrain]))
            self.fixed.append(("terrain.kind", "dem"))

    def _add(self, axis: Axis) -> None:
        if any(a.key == axis.key for a in self.axes):
            raise InputError(f"sweep key {axis.key!r} is given twice" +
                             (" (by --terrain and --set)" if axis.key == "terrain.file" else ""))
        self.axes.append(axis)

    @property
    def columns(self) -> list:
        return ["run"] + [a.key for a in self.axes] + list(FIGURES)

    def cases(self) -> list[tuple[list, dict]]:
        """Every combination: ``(overrides, labels)``; ``labels`` are the row's swept columns (numbers as
        numbers, other values as written, e.g. ``[1, 2]``)."""
        out = []
        for combo in itertools.product(*(range(len(a.values)) for a in self.axes)):
            overrides = self.fixed + [(a.key, a.values[k]) for a, k in zip(self.axes, combo)]
            out.append((overrides, {a.key: a.values[k] if _is_number(a.values[k]) else a.labels[k]
                                    for a, k in zip(self.axes, combo)}))
        return out

    def check(self) -> dict:
        """Build every combination's scenario (no run); the build errors of bad values, by run number.

        Raises
        ------
        InputError
            If a combination names a key or section the schema does not know,
            or the file is a planning problem: the whole sweep is wrong.
        """
        errors = {}
        for i, (overrides, labels) in enumerate(self.cases()):
            where = f"run {i} ({', '.join(f'{k}={v}' for k, v in labels.items()) or 'no overrides'})"
            try:
                scen = scenario_from_dict(apply_overrides(self.data, overrides, str(self.path)), self.path)
            except UnknownKeyError as exc:
                raise InputError(f"sweep rejected before any run: {where}: {exc}") from None
            except (WmrError, ValueError, TypeError, OSError) as exc:
                errors[i] = _one_line(exc)
                continue
            if isinstance(scen, PlanScenario):
                raise InputError(f"{self.path}: a planning problem ([goal] section); `wmr sweep` runs wheel "
                                 f"and vehicle simulations only")
        return errors

    def run(self, out: str | Path | None = None, *, workers: int | None = None, scheduler: Any = None,
            on_row: Optional[Callable[[dict, SweepResult], None]] = None, figures: bool = False) -> SweepResult:
        """Check every combination, then run them in parallel.

        Parameters
        ----------
        out : str or Path, optional
            Folder for ``sweep.csv`` (each row written and flushed as its run
            finishes; rewritten in run order at the end) and ``sweep.png``.
        workers : int, optional
            Local worker processes (default: the number of CPUs).
        scheduler : str or distributed.Client, optional
            Run on this Dask scheduler (address such as ``tcp://host:8786``)
            instead; its workers must import ``wmr_casadi`` and see the
            scenario's files at the same paths.
        on_row : callable, optional
            ``on_row(row, result)`` after each finished row (progress output).
        figures : bool
            Also write each run's figures into ``out``, as ``wmr simulate`` draws them, named
            ``run<N>_<figure>.png`` (``run03_tilts.png``); off by default, as they cost about a
            second a run, more than a short run itself.

        Returns
        -------
        SweepResult
            With ``interrupted`` set if Ctrl-C stopped the sweep; the rows
            finished until then are kept (and written).

        Raises
        ------
        InputError
            If ``workers`` is not a positive integer, or ``figures`` is asked for without ``out``.
        """
        if figures and out is None:
            raise InputError("`figures` writes each run's figures into `out`: give an output folder")
        if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
            raise InputError(f"workers must be a positive integer, got {describe(workers)}")
        cases = self.cases()
        result = SweepResult(self.columns, self.axes, len(cases))
        build_errors = self.check()
        dask = self._connect(scheduler) if scheduler is not None else None  # before any file is written
        out = Path(out) if out is not None else None
        fh = writer = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            fh = open(out / "sweep.csv", "w", newline="")
            writer = csv.DictWriter(fh, result.columns)
            writer.writeheader()
            fh.flush()

        width = len(str(len(cases) - 1))

        def finish(i: int, figures: dict) -> None:
            for name, png in (figures.pop(PNGS, None) or {}).items():
                (out / f"run{i:0{width}d}_{name}.png").write_bytes(png)
            row = {"run": i, **cases[i][1], **figures}
            result.rows.append(row)
            if writer is not None:
                writer.writerow(row)
                fh.flush()
            if on_row is not None:
                on_row(row, result)

        todo = [i for i in range(len(cases)) if i not in build_errors]
        try:
            for i, msg in build_errors.items():
                finish(i, {**dict.fromkeys(FIGURES), "success": False, "error": msg})
            if dask is not None:
                self._run_dask(dask[0], todo, cases, finish, figures)
            elif todo:
                self._run_local(workers or os.cpu_count() or 1, todo, cases, finish, figures)
        except KeyboardInterrupt:
            result.interrupted = True
        finally:
            if dask is not None and dask[1]:
                dask[0].close()
            if fh is not None:
                fh.close()
            result.rows.sort(key=lambda r: r["run"])
        if out is not None:
            result.to_csv(out / "sweep.csv")
            if result.rows:
                import matplotlib.pyplot as plt
                plt.close(result.plot(out / "sweep.png"))
        return result

    def _run_local(self, workers: int, todo: list, cases: list, finish, figures: bool = False) -> None:
        # Python's default start method (fork on Linux up to 3.13): a script need not guard its sweep with
        # `if __name__ == "__main__"` there, while it must where processes are spawned (macOS, Windows)
        pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), initializer=_ignore_sigint)
        futures = {}
        try:
            futures = {pool.submit(run_case, self.data, str(self.path), cases[i][0], figures): i for i in todo}
            for fut in as_completed(futures):
                try:
                    figures = fut.result()
                except BrokenProcessPool as exc:
                    figures = {**dict.fromkeys(FIGURES), "success": False,
                               "error": f"worker process died ({exc})"}
                finish(futures[fut], figures)
        except BaseException:
            # stop now: the pool's own thread drops the queued runs (cancelling futures here races with it
            # in Python 3.11), and the running ones are ended (no public API for that before 3.14)
            running = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in running:
                proc.terminate()
            for proc in running:  # gone before the caller exits: an orphan would hold its pipes open
                proc.join(timeout=1.0)
            raise
        pool.shutdown()

    @staticmethod
    def _connect(scheduler: Any):
        """A Dask client for ``scheduler`` (an address, or a client used as is), and whether it is ours."""
        if hasattr(scheduler, "submit"):
            return scheduler, False
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--scheduler needs Dask: pip install 'wmr-casadi[dask]' "
                             "(or 'dask[distributed]')") from None
        try:
            return Client(scheduler, timeout=DASK_CONNECT_TIMEOUT), True
        except (OSError, ValueError, TypeError) as exc:
            raise InputError(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler "
                             f"({' '.join(str(exc).split())})") from None

    def _run_dask(self, client: Any, todo: list, cases: list, finish, figures: bool = False) -> None:
        from distributed import as_completed as dask_completed
        tag = uuid.uuid4().hex[:8]
        futures = {}
        try:
            futures = {client.submit(run_case, self.data, str(self.path), cases[i][0], figures, pure=False,
                                     key=f"wmr-sweep-{tag}-{i}"): i for i in todo}
            for fut in dask_completed(list(futures)):
                try:
                    figures = fut.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker fails that run, not the sweep
                    figures = {**dict.fromkeys(FIGURES), "success": False, "error": f"dask: {_one_line(exc)}"}
                finish(futures[fut], figures)
        except BaseException:
            client.cancel(list(futures))
            raise


def run_sweep(file: str | Path, sets: Sequence[str] | Mapping[str, Sequence] = (), *,
              terrain: Sequence[str | Path] = (), out: str | Path | None = None, workers: int | None = None,
              scheduler: Any = None, on_row: Optional[Callable[[dict, SweepResult], None]] = None,
              figures: bool = False) -> SweepResult:
    """Run every combination of the swept keys of a scenario file (see :class:`Sweep` and :meth:`Sweep.run`).

    Examples
    --------
    >>> res = run_sweep("problems/vehicle_case1_flat.toml",
    ...                 ["vehicle.r1=0.03,0.05", "inputs.theta2_dot=0.2,0.3"], out="out/sweep")  # doctest: +SKIP
    >>> [(r["vehicle.r1"], r["max_tilt"]) for r in res.rows]  # doctest: +SKIP
    """
    return Sweep(file, sets, terrain).run(out, workers=workers, scheduler=scheduler, on_row=on_row, figures=figures)
