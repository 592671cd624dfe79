"""One description for every vehicle: wheels, their mounts and joint chains, and the DOF count.

A vehicle is a platform carrying ``W`` wheels.  Each wheel hangs from its
mount point on the platform through a fixed chain of joints,

    platform --axle (prismatic, along platform x)--> --steer Rz(phi)--> --tilt Ry(delta)-->
             --spin Rx(theta)--> wheel,

so that ``R_wheel = R_p M Rz(phi) Ry(delta) Rx(theta)`` (``M = Rz(pi)``, see
:mod:`wmr_casadi.vehicle`) and ``centre = P + R_p (mount + s e_x)``.  Each joint
is ``"actuated"`` (its rate is an input), ``"passive"`` (its rate is solved
for) or ``"locked"`` (held at its value; for the prismatic joint, "locked"
means there is none).  Wheels are tori (``r1``, ``r2``) or thin disks of
radius ``r``.

Gruebler's criterion (paper eq. 4) for the instantaneous mechanism, with each
rolling contact a 3-DOF joint and each free joint a 1-DOF joint, gives
``F = 6 (n - j - 1) + sum f`` with ``n = 2 + K`` links (ground, platform and
one per free joint), ``j = K + W`` joints and ``sum f = K + 3 W``, ``K`` the
number of free (actuated or passive) joints: ``F = 6 - 3 W + K``.  A slip-free
vehicle needs exactly ``F`` actuated joints.

Thin disks are tori whose tube radius vanishes.  Montana's equations have a
finite limit as ``r1 -> 0`` but are written for a regular wheel surface, so a
disk is the torus with ``r1 = DISK_TUBE * r`` (1e-6 r): its pose differs from
the ideal disk by less than 1e-6 r and its rates by O(r1 / r).

A wheel's centre may trail its steering axis (a caster): then
``centre = P + R_p (mount + s e_x + Rz(phi) (0, -trail, 0))``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import InputError, InputTypeError, describe, echo, finite_number
from ..layout import JOINT_KINDS, JOINT_MODES, StateLayout, joint_name

__all__ = ["Wheel", "VehicleDescription", "JOINT_KINDS", "JOINT_MODES", "DISK_TUBE"]

#: Tube radius of a thin disk, relative to its radius.
DISK_TUBE = 1e-6


@dataclass
class Wheel:
    """One wheel of a :class:`VehicleDescription`.

    Attributes
    ----------
    mount : array_like, shape (3,)
        Wheel centre relative to P in the platform frame (m), with the
        prismatic joint (if any) at zero.
    shape : {'torus', 'disk'}
    r1, r2 : float
        Torus tube radius and axle-to-tube-centre distance (m); outer radius
        ``r1 + r2``.  For a disk, ``r2`` is its radius and ``r1`` is ignored.
    spin, tilt, steer, axle : {'actuated', 'passive', 'locked'}
        Joint modes.  ``spin`` may not be locked (a locked wheel skids).
    steer0 : float
        Angle (rad) of a locked steering joint.
    trail : float
        Caster trail (m): the wheel centre lies this far behind the steering
        axis, in the steered frame (``mount`` is then the point of the
        steering axis).  A passive steering joint needs ``trail > 0``: with
        the axis through the centre, steering turns the wheel about its
        contact normal, which no contact condition resists.
    """

    mount: Sequence[float]
    shape: str = "torus"
    r1: float = 0.05
    r2: float = 0.25
    spin: str = "actuated"
    tilt: str = "locked"
    steer: str = "locked"
    axle: str = "locked"
    steer0: float = 0.0
    trail: float = 0.0

    def validate(self, k: int) -> None:
        where = f"wheel {k + 1}"
        m = np.asarray(self.mount, dtype=float) if not isinstance(self.mount, str) else None
        if m is None or m.shape != (3,) or not np.all(np.isfinite(m)):
            raise InputError(f"{where}: `mount` must be 3 finite numbers (m, platform frame), got {echo(self.mount)}")
        self.mount = m
        if self.shape not in ("torus", "disk"):
            raise InputError(f"{where}: `shape` must be 'torus' or 'disk', got {self.shape!r}")
        self.r2 = finite_number(self.r2, f"{where}: `r2`" if self.shape == "torus" else f"{where}: `r` (disk radius)")
        if self.r2 <= 0:
            raise InputError(f"{where}: the wheel radius must be > 0, got {echo(self.r2)}")
        if self.shape == "torus":
            self.r1 = finite_number(self.r1, f"{where}: `r1`")
            if not 0 < self.r1 < self.r2:
                raise InputError(f"{where}: torus needs 0 < r1 < r2, got r1 = {echo(self.r1)}, r2 = {echo(self.r2)}")
        for kind in JOINT_KINDS:
            mode = getattr(self, kind)
            if mode not in JOINT_MODES:
                raise InputError(f"{where}: joint `{kind}` must be one of {list(JOINT_MODES)}, got {mode!r}")
        if self.spin == "locked":
            raise InputError(f"{where}: joint `spin` cannot be locked (the wheel could not roll); "
                             f"make it 'actuated' or 'passive'")
        self.steer0 = finite_number(self.steer0, f"{where}: `steer0`")
        self.trail = finite_number(self.trail, f"{where}: `trail`")
        if self.trail < 0:
            raise InputError(f"{where}: `trail` must be >= 0 (m behind the steering axis), got {echo(self.trail)}")
        if self.steer == "passive" and self.trail == 0:
            raise InputError(f"{where}: a passive steering joint needs a caster `trail` > 0; with the steering "
                             f"axis through the wheel centre the steering angle is undetermined")

    @property
    def torus_radii(self) -> tuple:
        """``(r1, r2)`` of the torus that models this wheel (a disk: a vanishing tube)."""
        if self.shape == "disk":
            t = DISK_TUBE * self.r2
            return t, self.r2 - t
        return self.r1, self.r2

    @property
    def outer_radius(self) -> float:
        return self.r2 if self.shape == "disk" else self.r1 + self.r2


@dataclass
class VehicleDescription:
    """A vehicle: wheels on a platform, each with its joint chain (see the module docstring).

    Parameters
    ----------
    wheels : sequence of Wheel
    gamma : float
        Closure stabilisation gain (1/s).
    name : str
    slip : {'none', 'least'}
        ``'none'``: rolling without slip, which needs exactly as many actuated
        joints as the Gruebler count gives.  ``'least'``: every wheel keeps
        contact and the platform and passive rates minimise the sum of squared
        slip speeds (for designs that cannot roll without slip, given more
        actuated joints than DOF).
    params : object, optional
        The parameters it was made from (for example a VehicleParams).
    """

    wheels: list
    gamma: float = 5.0
    name: str = "vehicle"
    slip: str = "none"
    params: object = None
    joint_names: tuple = field(init=False, default=())

    def __post_init__(self):
        if not isinstance(self.wheels, (list, tuple)) or not self.wheels:
            raise InputError(f"a vehicle needs a list of wheels, got {self.wheels!r}")
        for k, w in enumerate(self.wheels):
            if not isinstance(w, Wheel):
                raise InputTypeError(f"wheel {k + 1} must be a Wheel, got {describe(w)}")
            w.validate(k)
        self.gamma = finite_number(self.gamma, "vehicle `gamma`")
        if self.gamma <= 0:
            raise InputError(f"vehicle `gamma` must be > 0, got {echo(self.gamma)}")
        if self.slip not in ("none", "least"):
            raise InputError(f"vehicle `slip` must be 'none' or 'least', got {self.slip!r}")
        joints = []  # (name, kind, wheel index, mode)
        for kind in JOINT_KINDS:
            for i, w in enumerate(self.wheels):
                mode = getattr(w, kind)
                if mode != "locked":
                    joints.append((joint_name(kind, i), kind, i, mode))
        self.joints = joints
        self.joint_names = tuple(j[0] for j in joints)
        #: Where each quantity sits in the state vectors (see :mod:`wmr_casadi.layout`)
        self.layout = StateLayout(len(self.wheels), tuple(joints), self.slip == "least")
        self.check_dof()

    # counts ------------------------------------------------------------------
    @property
    def n_wheels(self) -> int:
        return len(self.wheels)

    @property
    def actuated(self) -> tuple:
        """Names of the actuated joints, in state order."""
        return self.layout.actuated

    @property
    def passive(self) -> tuple:
        """Names of the passive joints, in state order."""
        return self.layout.passive

    @property
    def input_names(self) -> tuple:
        return tuple(f"{n}_dot" for n in self.actuated)

    def gruebler(self) -> dict:
        """Gruebler's count: links ``n``, joints ``j``, joint freedoms ``sum_f`` and DOF ``F``."""
        K, W = len(self.joints), self.n_wheels
        n, j, sf = 2 + K, K + W, K + 3 * W
        return {"n": n, "j": j, "sum_f": sf, "dof": 6 * (n - j - 1) + sf}

    def check_dof(self) -> None:
        """Raise if the actuated joints do not match the instantaneous DOF count."""
        g = self.gruebler()
        F, na = g["dof"], len(self.actuated)
        count = (f"Gruebler: n = {g['n']} links, j = {g['j']} joints, sum f = {g['sum_f']}, "
                 f"F = 6 (n - j - 1) + sum f = {F}")
        if self.slip == "none" and na != F:
            raise InputError(f"vehicle '{self.name}' has {F} instantaneous DOF ({count}) but {na} actuated "
                             f"joint(s) {list(self.actuated)}: it needs exactly {F} actuated joint(s) for "
                             f"slip-free motion" + (" (or slip = 'least' to impose more inputs and minimise "
                                                    "the slip)" if na > F else ""))
        if self.slip == "least":
            # with slip the contacts keep only their normal condition: unknowns must cover those
            unknowns = 6 + len(self.passive)
            if na < F:
                raise InputError(f"vehicle '{self.name}' has {F} instantaneous DOF ({count}) but only {na} "
                                 f"actuated joint(s) {list(self.actuated)}: it needs at least {F}")
            if unknowns < self.n_wheels:
                raise InputError(f"vehicle '{self.name}': {unknowns} platform and passive rates cannot keep "
                                 f"{self.n_wheels} wheels in contact")

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` among the joint values (state order)."""
        if name not in self.joint_names:
            raise InputError(f"vehicle '{self.name}' has no joint {name!r}; its joints: {list(self.joint_names)}")
        return self.joint_names.index(name)

    def joints_of(self, kind: str) -> list:
        """Indices (among the joint values) of the free joints of one kind."""
        return self.layout.joint_columns(kind)

    def per_wheel(self, values, rates: bool = False) -> dict:
        """Joint values (or rates) by kind and wheel, ``{kind: [W items]}``, from ``values`` in joint
        order.  Locked joints are at their value (``steer0`` for steering, else 0), or at rate 0."""
        W = self.n_wheels
        out = {k: [0.0] * W for k in JOINT_KINDS}
        if not rates:
            out["steer"] = [w.steer0 for w in self.wheels]
        for k, (_, kind, i, _) in enumerate(self.joints):
            out[kind][i] = values[k]
        return out

    def mounts(self) -> np.ndarray:
        """Mount points, shape (W, 3)."""
        return np.stack([np.asarray(w.mount, float) for w in self.wheels])
