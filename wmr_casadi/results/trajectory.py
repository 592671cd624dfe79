"""Result objects: trajectories with named signals, ``.plot()``, ``.to_npz()``, ``.audit()``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .audit import SlipAudit, audit_poses, clearance_check
from .metrics import RunMetrics, run_metrics
from ..errors import InputError, file_path, not_a_file
from ..layout import StateLayout
from ..status import Status, status_of

__all__ = ["Trajectory", "npz_path"]


def npz_path(path: str | Path, what: str = "trajectory") -> Path:
    """The file an ``.npz`` writer writes for ``path``: ``path`` itself if it ends in ``.npz``, else
    ``path`` with ``.npz`` appended (as ``numpy.savez`` does), its folder made if missing.

    Parameters
    ----------
    path : str or Path
    what : str
        What is written, for the message (``"trajectory"``, ``"plan"``).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``path`` or the file it names is a folder (numpy would write ``out.npz`` beside a folder ``out``).
    """
    given = Path(path)
    if given.is_dir():
        raise InputError(f"{what} file {str(given)!r} is a folder; give a file name ({str(given / (what + '.npz'))!r})")
    target = given if given.suffix == ".npz" else given.with_name(given.name + ".npz")
    if target.is_dir():
        raise InputError(f"{what} file {str(target)!r} (numpy adds .npz to {str(given)!r}) is a folder; give "
                         f"another file name")
    target.parent.mkdir(parents=True, exist_ok=True)
    return target

#: Arrays written by :meth:`Trajectory.to_npz` when present (W wheels, N samples).
NPZ_KEYS = ("t", "r1", "r2", "wheel_R", "wheel_center", "contact_point", "ground_normal", "contact_coords",
            "platform_R", "platform_p", "joints", "joint_names", "closure", "closure_names",
            "inputs", "input_names", "kmin", "breakpoints", "slip_speed", "terrain_x", "terrain_y", "terrain_z",
            "success", "status", "message", "contact_events", "origin", "crs")

#: Arrays every trajectory file holds (checked by :meth:`Trajectory.from_npz`).
REQUIRED_NPZ_KEYS = ("t", "r1", "r2", "wheel_R", "wheel_center", "contact_point", "ground_normal",
                     "contact_coords", "kmin")

#: Position arrays and their x, y columns (x, y alternating): shifted by the origin in files.
_POSITIONS = (("wheel_center", (0, 1)), ("contact_point", (0, 1)), ("contact_coords", (2, 3)),
              ("platform_p", (0, 1)), ("contact_events", (2, 3, 5, 6)))


def _shifted(arrays: dict, origin: np.ndarray) -> dict:
    """Copies of the position arrays in ``arrays`` (keys of ``_POSITIONS``) with ``origin`` (2,) added."""
    cols = dict(_POSITIONS)
    out = {}
    for key, val in arrays.items():
        if val is None:
            continue
        val = np.array(val, dtype=float)
        if val.size:
            for k, c in enumerate(cols[key]):
                val[..., c] += origin[k % 2]
        out[key] = val
    return out


#: Grid points per axis of the terrain heights saved with a trajectory.
TERRAIN_GRID_N = 60


@dataclass
class Trajectory:
    """A simulated motion of one wheel (W = 1) or a vehicle (W = 3).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    r1, r2 : float or ndarray, shape (W,)
        Torus radii (m), one value for all wheels or one per wheel (a thin
        disk is a torus with a vanishing tube, see :mod:`wmr_casadi.description`).
    wheel_R : ndarray, shape (N, W, 3, 3)
        Rotation of each wheel's body frame {w} in the world (axle = x; turns
        with the wheel's spin).
    wheel_center : ndarray, shape (N, W, 3)
    contact_point : ndarray, shape (N, W, 3)
        Contact point on the ground.
    ground_normal : ndarray, shape (N, W, 3)
    contact_coords : ndarray, shape (N, W, 5)
        ``u, v, ug, vg, psi`` of each wheel.
    kmin : ndarray, shape (N, W)
        Smallest eigenvalue of ``K1 + K*`` (1/m); zero means a singular contact.
    success : bool
        False if the run stopped before ``t_end`` (the arrays end at the last good sample).
    message : str
        ``'completed'``, or one line naming the time and the cause of the stop.
    status : Status
        :attr:`Status.COMPLETED` for a full run, else the cause of the stop (the table of
        :class:`wmr_casadi.status.Status`, each with its meaning); a ``str``, so ``'wedged'``
        compares equal to ``Status.WEDGED``.
    platform_R, platform_p, joints, joint_names, closure, closure_names, inputs, input_names
        Vehicle runs only: platform rotation (N, 3, 3), point P (N, 3), the
        free joints (N, nj) (for the 3-DOF vehicle theta1, theta2, theta3,
        delta1, delta2, phi3), constraint residuals (N, k) and the actuated
        rates (N, nu).
    slip_speed : ndarray, shape (N, W), optional
        Vehicle runs: the model's tangential slip speed of each wheel (m/s);
        zero for rolling without slip, the least slip for designs that must
        slip (the audit measures it independently from the poses).
    terrain : Terrain
        The terrain (not saved).
    breakpoints : tuple of float
        Times where an input has a kink (table knots); the audit's finite
        differences do not straddle them.
    stats : dict
        Wall times (s) and integrator steps.
    contact_events : ndarray, shape (E, 8), optional
        One row per contact transfer (:mod:`wmr_casadi.simulation.events`): time, wheel index
        (0-based), the old ground point (x, y, z), the new one; their times are also in
        ``breakpoints``.
    terrain_x, terrain_y, terrain_z : ndarray, shape (n,), (m,), (n, m), optional
        Terrain heights ``z[i, j] = h(x[i], y[j])`` sampled around the motion;
        set by :meth:`from_npz` (files hold them when the run had a terrain),
        else computed from ``terrain`` by :meth:`terrain_grid`.
    """

    t: np.ndarray
    r1: float
    r2: float
    wheel_R: np.ndarray
    wheel_center: np.ndarray
    contact_point: np.ndarray
    ground_normal: np.ndarray
    contact_coords: np.ndarray
    kmin: np.ndarray
    success: bool = True
    message: str = "completed"
    status: Status = Status.COMPLETED
    terrain: Any = None
    platform_R: Optional[np.ndarray] = None
    platform_p: Optional[np.ndarray] = None
    joints: Optional[np.ndarray] = None
    joint_names: tuple = ()
    closure: Optional[np.ndarray] = None
    closure_names: tuple = ()
    inputs: Optional[np.ndarray] = None
    input_names: tuple = ()
    breakpoints: tuple = ()
    slip_speed: Optional[np.ndarray] = None
    stats: dict = field(default_factory=dict)
    contact_events: Optional[np.ndarray] = None
    terrain_x: Optional[np.ndarray] = None
    terrain_y: Optional[np.ndarray] = None
    terrain_z: Optional[np.ndarray] = None
    origin: Optional[np.ndarray] = None
    crs: Optional[str] = None
    _audit: Optional[SlipAudit] = field(default=None, repr=False)

    def __post_init__(self):
        self.status = status_of(self.status, "`status`")
        # the terrain's local origin and CRS travel with the run (positions here are relative to it)
        if self.origin is None:
            self.origin = np.array(getattr(self.terrain, "file_origin", np.zeros(2)), dtype=float)
        self.origin = np.asarray(self.origin, dtype=float).reshape(2)
        if self.crs is None:
            self.crs = getattr(self.terrain, "crs", None)

    def file_coordinates(self) -> dict:
        """The position arrays shifted by :attr:`origin` into the terrain file's coordinates.

        Returns
        -------
        dict
            ``wheel_center``, ``contact_point`` (N, W, 3), ``contact_coords`` (N, W, 5)
            (``ug, vg`` shifted), ``platform_p`` (N, 3) for a vehicle, ``contact_events``
            (E, 8) if present: copies with x and y plus ``origin``.
        """
        return _shifted({k: getattr(self, k) for k, _ in _POSITIONS}, self.origin)

    @property
    def n_wheels(self) -> int:
        return self.wheel_R.shape[1]

    def __len__(self) -> int:
        return len(self.t)

    # named signals -----------------------------------------------------
    def signal(self, name: str) -> np.ndarray:
        """A named signal over time: ``'u1'``, ``'psi2'``, ``'delta1'``, ``'phi3'``, ``'x'``...

        Contact coordinates are ``u, v, ug, vg, psi`` followed by the wheel
        number (a single wheel also answers to the bare name); joints by their
        names; ``x, y, z`` is the point P (vehicle) or the wheel centre.
        """
        names = ["u", "v", "ug", "vg", "psi"]
        for k, base in enumerate(names):
            if name == base and self.n_wheels == 1:
                return self.contact_coords[:, 0, k]
            if name.startswith(base) and name[len(base):].isdigit():
                i = int(name[len(base):]) - 1
                if 0 <= i < self.n_wheels and name[len(base):] == str(i + 1):
                    return self.contact_coords[:, i, k]
        if name in self.joint_names:
            return self.joints[:, self.joint_names.index(name)]
        if name in self.input_names:
            return self.inputs[:, self.input_names.index(name)]
        if name in ("x", "y", "z"):
            pos = self.platform_p if self.platform_p is not None else self.wheel_center[:, 0]
            return pos[:, "xyz".index(name)]
        raise KeyError(f"no signal {name!r}; available: {', '.join(self.signal_names())}")

    @property
    def layout(self) -> StateLayout:
        """Which joint is which (by the names of the exported joints; vehicle runs only)."""
        if self.joints is None:
            raise AttributeError("a single-wheel trajectory has no joints")
        return StateLayout.from_joint_names(self.n_wheels, self.joint_names)

    def joint_values(self, kind: str) -> np.ndarray:
        """The joints of one kind (``'spin'``, ``'tilt'``, ``'steer'``, ``'axle'``) over time, shape (N, k)."""
        return self.joints[:, self.layout.joint_columns(kind)]

    def max_tilt(self) -> float:
        """Largest ``|delta_i|`` of any tilt joint over the run (rad; 0 without tilt joints)."""
        return float(np.max(np.abs(self.joint_values("tilt")), initial=0.0))

    def signal_names(self) -> list:
        names = ["x", "y", "z"]
        for i in range(self.n_wheels):
            suffix = "" if self.n_wheels == 1 else str(i + 1)
            names += [b + suffix for b in ("u", "v", "ug", "vg", "psi")]
        return names + list(self.joint_names) + list(self.input_names)

    # audit -------------------------------------------------------------
    def audit(self) -> SlipAudit:
        """Independent slip and contact audit of the exported poses (see :mod:`wmr_casadi.audit`)."""
        if self._audit is None:
            self._audit = audit_poses(self.t, self.wheel_R, self.wheel_center, self.contact_point,
                                      self.r1, self.r2, terrain=self.terrain,
                                      ground_normal=self.ground_normal, breakpoints=self.breakpoints)
            if self.terrain is not None:  # the dense penetration check, run when first asked for
                self._audit.dense_check = lambda: clearance_check(self.t, self.wheel_R, self.wheel_center,
                                                                  self.r1, self.r2, self.terrain)
        return self._audit

    def max_closure_residual(self) -> float:
        if self.closure is None or not self.closure.size:
            return 0.0
        return float(np.max(np.abs(self.closure)))

    def metrics(self, dense: bool = True) -> RunMetrics:
        """The numbers this run is judged by, computed once for the summary, a sweep row and
        ``compare.json`` (see :class:`~wmr_casadi.results.metrics.RunMetrics`).

        Parameters
        ----------
        dense : bool
            Whether a run with contact transfers also gets ``max_penetration`` from the dense
            clearance check.

        Returns
        -------
        RunMetrics
        """
        return run_metrics(self, dense=dense)

    def summary(self) -> str:
        """A few lines: samples, time span, slip, contact and closure residuals (from :meth:`metrics`)."""
        m = self.metrics()
        lines = [f"{'completed' if self.success else 'STOPPED'}: {m.samples} samples, "
                 f"t = {self.t[0]:g} .. {m.t_final:g} s"]
        if m.audit_resolved is not None:
            if self.n_wheels == 1:
                lines.append(f"max relative slip {m.max_relative_slip:.2e} "
                             f"(slip speed {m.max_slip_speed:.2e} m/s), "
                             f"max contact residual {m.max_contact_residual:.2e} m")
            else:
                for i, (slip, res) in enumerate(zip(m.relative_slip_per_wheel, m.contact_residual_per_wheel)):
                    lines.append(f"wheel {i + 1}: max relative slip {slip:.2e}, contact residual {res:.2e} m")
            if not m.audit_resolved:  # the slip above is then partly the sampling's, not the motion's
                lines.append(self.audit().resolution_note())
        if m.transfers:
            lines.append(f"contact transfers: {m.transfers} ("
                         + ", ".join(f"wheel {i + 1} {n}" for i, n in enumerate(m.transfers_per_wheel)) + ")")
            if m.max_penetration is not None:
                lines.append(f"deepest torus point below the terrain (dense check every 5 mm): "
                             f"{m.max_penetration:.2e} m")
        if self.closure is not None:
            lines.append(f"max closure residual {self.max_closure_residual():.2e}")
        if (m.max_model_slip_speed or 0.0) > 0:
            lines.append("model slip speed (max, m/s): " + ", ".join(
                f"wheel {i + 1} {v:.2e}" for i, v in enumerate(m.model_slip_speed_per_wheel)))
        if self.joints is not None:
            if m.max_joint:
                lines.append("max |tilt| " + ", ".join(f"{name} {v:.4f}" for name, v in m.max_joint.items()) + " rad")
            P = m.final_position
            steer = ", ".join(f"{name} {v:.4f}" for name, v in m.final_steer.items())
            lines.append(f"final pose: P = ({P[0]:.4f}, {P[1]:.4f}, {P[2]:.4f}) m, "
                         f"heading {np.degrees(m.final_heading):.2f} deg" + (f", {steer} rad" if steer else ""))
        if m.wall_time is not None:
            extra = f", integrator steps {m.steps}" if m.steps is not None else ""
            lines.append(f"wall time {1e3 * m.wall_time:.1f} ms{extra}")
        if not self.success:
            lines.append(f"{self.message} [{self.status}: {self.status.meaning}]")
        return "\n".join(lines)

    # output ------------------------------------------------------------
    def arrays(self) -> dict:
        """The exported arrays (the keys of :meth:`to_npz`)."""
        out = {}
        grid = self.terrain_grid()
        shifted = self.file_coordinates()
        for key in NPZ_KEYS:
            val = grid.get(key) if key.startswith("terrain_") else shifted.get(key, getattr(self, key))
            if val is None or (isinstance(val, tuple) and not val):
                continue
            out[key] = np.asarray(val)
        # the files hold the file's coordinates (x + origin); from_npz takes the origin off again
        for key, k in (("terrain_x", 0), ("terrain_y", 1)):
            if key in out:
                out[key] = out[key] + self.origin[k]
        return out

    def to_npz(self, path: str | Path) -> Path:
        """Write the trajectory's arrays to ``path`` (.npz).

        Keys: ``t`` (N,), ``r1``, ``r2``, ``wheel_R`` (N, W, 3, 3),
        ``wheel_center``, ``contact_point``, ``ground_normal`` (N, W, 3),
        ``contact_coords`` (N, W, 5), ``kmin`` (N, W); for a vehicle also
        ``platform_R`` (N, 3, 3), ``platform_p`` (N, 3), ``joints`` (N, nj),
        ``joint_names``, ``closure`` (N, k), ``closure_names``, ``inputs``
        (N, nu), ``input_names``, ``slip_speed`` (N, W); with a terrain also ``terrain_x`` (n,),
        ``terrain_y`` (m,), ``terrain_z`` (n, m), its heights around the motion
        (see :meth:`terrain_grid`), so that the file alone can be animated;
        and the run's ``success``, ``status`` and ``message`` (0-d arrays).

        Returns
        -------
        Path
            The file written: ``path``, with ``.npz`` appended if it does not end so (:func:`npz_path`).

        Raises
        ------
        InputError
            If ``path`` (or it with ``.npz``) is a folder.
        """
        path = npz_path(path, "trajectory")
        np.savez(path, **self.arrays())
        return path

    def terrain_grid(self, n: int = TERRAIN_GRID_N) -> dict:
        """Terrain heights on a grid covering the wheels and contacts, with a margin.

        The grid spans the wheel centres and contact points plus twice the
        wheel's outer radius ``r1 + r2`` on each side, clipped to the
        terrain's domain.

        Parameters
        ----------
        n : int
            Points per axis.

        Returns
        -------
        dict
            ``terrain_x`` (n,), ``terrain_y`` (n,), ``terrain_z`` (n, n) with
            ``terrain_z[i, j] = h(terrain_x[i], terrain_y[j])``; the stored grid
            if the trajectory has one (read from a file); empty without a terrain.
        """
        if self.terrain_z is not None:
            return {"terrain_x": self.terrain_x, "terrain_y": self.terrain_y, "terrain_z": self.terrain_z}
        if self.terrain is None or not len(self.t):
            return {}
        pts = np.concatenate([self.wheel_center.reshape(-1, 3), self.contact_point.reshape(-1, 3)])
        (x0, x1), (y0, y1) = self.terrain.plot_extent(pts, pad=2.0 * (self.r1 + self.r2))
        x, y = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
        X, Y = np.meshgrid(x, y, indexing="ij")
        return {"terrain_x": x, "terrain_y": y, "terrain_z": self.terrain.height(X, Y)}

    @classmethod
    def from_npz(cls, path: str | Path) -> "Trajectory":
        """Read a trajectory written by :meth:`to_npz` (or ``wmr simulate``, ``wmr plan``).

        Every array comes back exactly; the terrain itself is not stored
        (``terrain`` is None), but its sampled heights are, when the run had
        one.  ``stats`` is not stored either.  A file without ``success``,
        ``status`` and ``message`` (written before they were) reads as a
        completed run.

        Parameters
        ----------
        path : str or Path
            An ``.npz`` file with at least the keys of :data:`REQUIRED_NPZ_KEYS`.

        Raises
        ------
        InputError
            If the file does not exist, is not an ``.npz`` archive, lacks a
            required array, or its arrays have inconsistent shapes.
        """
        path = file_path(path, "trajectory file")
        if not path.is_file():
            raise not_a_file(path, f"trajectory file {str(path)!r}")
        with open(path, "rb") as fh:
            magic = fh.read(6)
        if magic == b"\x93NUMPY":
            raise InputError(f"trajectory file {str(path)!r} holds a single array (.npy); a trajectory is an "
                             f".npz archive written by `wmr simulate` or Trajectory.to_npz")
        if magic[:4] != b"PK\x03\x04":  # an .npz is a zip archive
            raise InputError(f"trajectory file {str(path)!r} is not a NumPy .npz archive (no zip header); "
                             f"a trajectory is written by `wmr simulate` or Trajectory.to_npz")
        try:
            npz = np.load(path, allow_pickle=False)
            data = {k: npz[k] for k in npz.files}
            npz.close()
        except Exception as exc:  # noqa: BLE001 - zip, pickle and format errors all mean "not a trajectory npz"
            raise InputError(f"trajectory file {str(path)!r} is not a readable NumPy .npz archive "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
        missing = [k for k in REQUIRED_NPZ_KEYS if k not in data]
        if missing:
            raise InputError(f"trajectory file {str(path)!r} lacks the array(s) {', '.join(missing)}; it has "
                             f"{', '.join(sorted(data)) or 'none'}; a trajectory file (from `wmr simulate`) "
                             f"needs {', '.join(REQUIRED_NPZ_KEYS)}")
        t = data["t"]
        if t.ndim != 1 or t.size < 1:
            raise InputError(f"trajectory file {str(path)!r}: `t` must have shape (N,), got {t.shape}")
        N = t.size
        R = data["wheel_R"]
        if R.ndim != 4 or R.shape[0] != N or R.shape[2:] != (3, 3):
            raise InputError(f"trajectory file {str(path)!r}: `wheel_R` must have shape (N, W, 3, 3) with "
                             f"N = {N}, got {R.shape}")
        W = R.shape[1]
        expect = {"wheel_center": (N, W, 3), "contact_point": (N, W, 3), "ground_normal": (N, W, 3),
                  "contact_coords": (N, W, 5), "kmin": (N, W), "r1": (), "r2": (), "platform_R": (N, 3, 3),
                  "platform_p": (N, 3)}
        for key, shape in expect.items():
            if key in data and data[key].shape != shape:
                raise InputError(f"trajectory file {str(path)!r}: `{key}` must have shape {shape} "
                                 f"(N = {N} samples, W = {W} wheels), got {data[key].shape}")
        if "terrain_z" in data:
            shape = (data.get("terrain_x", np.zeros(0)).size, data.get("terrain_y", np.zeros(0)).size)
            if data["terrain_z"].shape != shape:
                raise InputError(f"trajectory file {str(path)!r}: `terrain_z` must have shape (len(terrain_x), "
                                 f"len(terrain_y)) = {shape}, got {data['terrain_z'].shape}")
        kw = {}
        for key, val in data.items():
            if key not in NPZ_KEYS:
                continue  # unknown extra arrays are ignored
            if key in ("r1", "r2"):
                kw[key] = float(val)
            elif key.endswith("_names"):
                kw[key] = tuple(str(v) for v in val)
            elif key == "breakpoints":
                kw[key] = tuple(float(v) for v in val)
            elif key == "success":
                kw[key] = bool(val)
            elif key == "status":
                kw[key] = status_of(str(val), f"trajectory file {str(path)!r}: `status`")
            elif key in ("message", "crs"):
                kw[key] = str(val)
            else:
                kw[key] = val
        if "origin" in kw:  # the file holds the file's coordinates: back to those relative to the origin
            if np.shape(kw["origin"]) != (2,):
                raise InputError(f"trajectory file {str(path)!r}: `origin` must have shape (2,), got "
                                 f"{np.shape(kw['origin'])}")
            kw.update(_shifted({k: kw.get(k) for k, _ in _POSITIONS}, -np.asarray(kw["origin"], dtype=float)))
            for key, k in (("terrain_x", 0), ("terrain_y", 1)):
                if key in kw:
                    kw[key] = kw[key] - kw["origin"][k]
        return cls(**kw)

    def animate(self, out: str | Path | None = None, **options):
        """Animation of the wheels and platform over the terrain (see :func:`wmr_casadi.animation.animate`).

        Returns
        -------
        matplotlib.animation.FuncAnimation
            In Jupyter, ``IPython.display.HTML(anim.to_jshtml())`` shows it inline.
        """
        from ..viz.animation import animate
        return animate(self, out, **options)

    def show(self, color: Optional[str] = None, *, exaggeration: float = 1.0, frames: Optional[int] = None,
             time: Optional[float] = None, max_points: Optional[int] = None):
        """The run as an interactive 3-D scene (plotly; in Jupyter it renders where it is returned).

        The ground in hillshade colours at equal axis scales, each wheel as its torus and the platform
        triangle at the slider's time (play/pause moves them), the contact paths, the wheel-centre paths,
        P's path and the contact transfers (red diamonds), in the terrain file's coordinates.  On a DEM
        the ground is its own nodes around the motion (thinned for display beyond ``max_points``, as
        the figure says); ``fig.write_html(...)`` or ``wmr view`` makes a page of it.

        Parameters
        ----------
        color : str, optional
            Colour the contact paths by ``"tilt"``, ``"slip_speed"``, ``"kmin"``, ``"time"`` or any
            name of :meth:`signal` (see :func:`~wmr_casadi.results.views.path_colours`); the hover
            gives time and value.
        exaggeration : float
            Heights drawn this many times their scale (1: a true aspect ratio).
        frames : int, optional
            Animation frames (default ``min(N, 120)``; 0: no slider).
        time : float, optional
            The time at which the vehicle is first drawn (default the start).
        max_points : int, optional
            Largest number of ground nodes drawn (default 400 000).

        Returns
        -------
        plotly.graph_objects.Figure

        Raises
        ------
        InputError
            Without plotly (``pip install 'wmr-casadi[explore]'``), for an unknown ``color`` or a bad value.
        """
        from ..viz.scene import MAX_POINTS, plotly_objects
        plotly_objects("Trajectory.show()")
        from .views import trajectory_figure
        return trajectory_figure(self, color=color, exaggeration=exaggeration, frames=frames, time=time,
                                 max_points=MAX_POINTS if max_points is None else max_points)

    def plot(self, out_dir: str | Path | None = None, show_terrain: bool = True) -> dict:
        """The paper's figures for this run; with ``out_dir``, also saved as PNG.

        Returns
        -------
        dict of matplotlib Figures
        """
        from ..viz import plots
        figs = plots.plot_wheel(self) if self.n_wheels == 1 else plots.plot_vehicle(self)
        return plots.finish_figures(figs, out_dir, self.origin)
