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

import csv
import itertools
import os
import shutil
import signal
import time
import tempfile
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from ..errors import InputError, WmrError, describe, file_path
from ..scenarios.plan import PlanScenario
from ..scenarios.schema import UnknownKeyError, read_toml
from ..scenarios.loader import scenario_from_dict
from ..simulation.jit import remove_builds
from .overrides import apply_overrides, key_parts, parse_set, value_text

__all__ = ["Axis", "Sweep", "SweepResult", "run_sweep", "run_case", "run_pngs", "row_metrics", "COLUMNS", "PNGS"]

#: Columns of every row after the run number and the swept keys, in order (the run's numbers, :func:`row_metrics`).
COLUMNS = ("success", "error", "t_final", "samples", "steps", "wall_time", "max_slip", "audit_resolved", "max_slip_speed",
           "max_contact_residual", "max_closure_residual", "max_tilt", "final_x", "final_y", "final_z",
           "final_heading", "transfers")

#: The key of a row that holds the run's figures as PNG bytes by name (``figures=True``; not a column).
PNGS = "_pngs"

#: Prefix of a worker's temporary folder of figures (then its process id and a dash).
FIGURES_PREFIX = "wmr-sweep-figures-"

#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = 10.0


# one run -----------------------------------------------------------------------------------------
def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "(no message)"
    return text if isinstance(exc, (WmrError, ValueError, TypeError, OSError)) else f"{type(exc).__name__}: {text}"


def row_metrics(traj) -> dict:
    """The columns of a sweep row from a (possibly partial) trajectory's :meth:`~Trajectory.metrics`.

    ``max_slip`` and ``max_slip_speed`` are the audit's largest relative slip and slip speed (None,
    with ``audit_resolved`` False, where the samples are too coarse to resolve the motion: the slip
    is then the sampling's, not the motion's); ``max_tilt`` the largest ``|delta_i|`` of any tilt joint
    of a vehicle or ``|u - pi/2|`` of a single wheel; ``final_x, final_y, final_z`` P (vehicle) or
    the wheel centre in the file's coordinates; ``final_heading`` the vehicle's heading (rad; none for
    a single wheel); ``transfers`` the contact transfers.
    """
    m = traj.metrics(dense=False)
    resolved = bool(m.audit_resolved)
    row = {"t_final": m.t_final, "samples": m.samples, "steps": m.steps, "transfers": m.transfers,
           "max_closure_residual": m.max_closure_residual, "max_tilt": m.max_tilt,
           "final_heading": m.final_heading}
    if m.audit_resolved is not None:
        row.update(max_slip=m.max_relative_slip if resolved else None, audit_resolved=resolved,
                   max_slip_speed=m.max_slip_speed if resolved else None,
                   max_contact_residual=m.max_contact_residual)
    if m.final_position is not None:
        row.update(zip(("final_x", "final_y", "final_z"), m.final_position))
    return {k: v for k, v in row.items() if v is not None}


def run_pngs(traj) -> dict:
    """The figures ``wmr simulate`` draws of a run (:meth:`Trajectory.plot`), as PNG bytes by name.

    Drawn where the run ran (a worker) and sent back as bytes, so that the calling process writes
    them into its output folder, on a Dask cluster too.
    """
    with tempfile.TemporaryDirectory(prefix=f"{FIGURES_PREFIX}{os.getpid()}-") as tmp:  # see _end_workers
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
        The keys of :data:`COLUMNS` (None where a figure does not apply).
    """
    row = dict.fromkeys(COLUMNS)
    tic = time.perf_counter()
    try:
        scen = scenario_from_dict(apply_overrides(data, overrides, path), path)
        if isinstance(scen, PlanScenario):
            raise InputError(f"{path}: a planning problem ([goal] section); sweeps run simulations only")
        traj = scen.run()
        # a run that stops early is a failed row with its partial numbers and the stop's message
        row.update(row_metrics(traj), success=traj.success,
                   error="" if traj.success else " ".join(traj.message.split()))
        if figures and len(traj.t) >= 5:
            row[PNGS] = run_pngs(traj)
    except Exception as exc:  # noqa: BLE001 - any failure of one run is recorded and the sweep goes on
        row.update(success=False, error=_one_line(exc))
    row["wall_time"] = time.perf_counter() - tic
    return row


def _worker_start() -> None:
    # each worker leads a process group of its own, so that ending the group ends the compilers it runs
    # too (see _end_workers); Ctrl-C is the parent's to handle (no tracebacks from the workers), and
    # SIGTERM ends a worker at once, whatever handler it inherited
    os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _end_workers(processes: Sequence) -> None:
    """End the worker processes and everything they started (compilers), and remove the temporary
    folders they leave: library builds in the compiled-model cache, figures in the system's temporary folder."""
    for proc in processes:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the worker's own group: it and its compilers
        except (ProcessLookupError, PermissionError):  # not yet a group of its own: it started nothing
            proc.kill()
    for proc in processes:  # gone before the caller exits: an orphan would hold its pipes open
        proc.join(timeout=5.0)
    pids = [proc.pid for proc in processes]
    remove_builds(pids)
    for pid in pids:
        for tmp in Path(tempfile.gettempdir()).glob(f"{FIGURES_PREFIX}{pid}-*"):
            shutil.rmtree(tmp, ignore_errors=True)


# the sweep ---------------------------------------------------------------------------------------
@dataclass
class Axis:
    """One swept key: its dotted path, its values and how each is written in the table."""

    key: str
    values: list
    labels: list = field(default_factory=list)

    def __post_init__(self):
        if not self.labels:
            self.labels = [value_text(v) for v in self.values]


@dataclass
class SweepResult:
    """The rows of a sweep, by run number.

    Attributes
    ----------
    rows : list of dict
        One per finished run, sorted by ``run``: ``run``, the swept keys
        (numbers as numbers, other values as written), then :data:`COLUMNS`.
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
        """Write the rows to ``path`` (CSV, one header line; empty cells for numbers that do not apply)."""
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
        file = file_path(file, "scenario file")
        self.path = file.resolve()  # workers elsewhere (Dask) resolve relative terrain files from it
        self.data = read_toml(file)
        items = list(sets.items()) if isinstance(sets, Mapping) else [parse_set(s) for s in sets]
        self.axes: list[Axis] = []
        for key, values in items:
            key_parts(key)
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
        return ["run"] + [a.key for a in self.axes] + list(COLUMNS)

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

        def finish(i: int, numbers: dict) -> None:
            for name, png in (numbers.pop(PNGS, None) or {}).items():
                (out / f"run{i:0{width}d}_{name}.png").write_bytes(png)
            row = {"run": i, **cases[i][1], **numbers}
            result.rows.append(row)
            if writer is not None:
                writer.writerow(row)
                fh.flush()
            if on_row is not None:
                on_row(row, result)

        todo = [i for i in range(len(cases)) if i not in build_errors]
        try:
            for i, msg in build_errors.items():
                finish(i, {**dict.fromkeys(COLUMNS), "success": False, "error": msg})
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
            # an interrupted sweep keeps its table and ends at once: the figure (matplotlib's import and a
            # draw, about a second) is left out
            if result.rows and not result.interrupted:
                import matplotlib.pyplot as plt
                plt.close(result.plot(out / "sweep.png"))
        return result

    def _run_local(self, workers: int, todo: list, cases: list, finish, figures: bool = False) -> None:
        # Python's default start method (fork on Linux up to 3.13): a script need not guard its sweep with
        # `if __name__ == "__main__"` there, while it must where processes are spawned (macOS, Windows)
        pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), initializer=_worker_start)
        futures = {}
        try:
            futures = {pool.submit(run_case, self.data, str(self.path), cases[i][0], figures): i for i in todo}
            for fut in as_completed(futures):
                try:
                    result = fut.result()
                except BrokenProcessPool as exc:
                    result = {**dict.fromkeys(COLUMNS), "success": False,
                               "error": f"worker process died ({exc})"}
                finish(futures[fut], result)
        except BaseException:
            # stop now: the pool's own thread drops the queued runs (cancelling futures here races with it
            # in Python 3.11), and the running ones are ended (no public API for that before 3.14)
            running = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            _end_workers(running)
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
                    result = fut.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker fails that run, not the sweep
                    result = {**dict.fromkeys(COLUMNS), "success": False, "error": f"dask: {_one_line(exc)}"}
                finish(futures[fut], result)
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
