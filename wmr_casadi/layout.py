"""Where each quantity sits in a vehicle's state vectors: one :class:`StateLayout` per description.

The differential state ``x`` holds the contact coordinates ``(u, v, ug, vg, psi)`` of each
wheel (5 a wheel), then the free joints in joint order: spins, tilts, steers, axle joints,
each over the wheels.  The algebraic state ``z`` holds the platform twist (angular velocity
``Omega``, then the velocity ``V`` of P), the passive joint rates in joint order, and in
least-slip mode one contact multiplier per wheel.  The inputs are the actuated joint rates
in joint order.  Every module that indexes these vectors asks the layout, so that no index
is written by hand (a hand-written ``joints[:, 3:5]`` once took the wrong columns for the
6-DOF vehicle).

This is the base layer: it imports nothing from the package.
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["StateLayout", "JOINT_KINDS", "JOINT_MODES", "JOINT_SYMBOLS", "CONTACT_COORDS", "joint_name"]

#: Joint kinds in the order their values are stored (per kind, wheels in order).
JOINT_KINDS = ("spin", "tilt", "steer", "axle")
#: What a joint's rate is: an input, solved for, or held (a locked joint is not in the state).
JOINT_MODES = ("actuated", "passive", "locked")
#: The letter of each joint kind in joint names (``theta1``, ``delta2``, ``phi3``, ``s1``).
JOINT_SYMBOLS = {"spin": "theta", "tilt": "delta", "steer": "phi", "axle": "s"}
#: Names of a wheel's contact coordinates, in state order.
CONTACT_COORDS = ("u", "v", "ug", "vg", "psi")


def joint_name(kind: str, wheel: int) -> str:
    """Name of the joint of ``kind`` on wheel index ``wheel`` (0-based): ``joint_name('tilt', 0) == 'delta1'``."""
    return f"{JOINT_SYMBOLS[kind]}{wheel + 1}"


@dataclass(frozen=True)
class StateLayout:
    """Index map of ``x``, ``z``, the inputs and the exported ``joints`` array of one vehicle.

    Parameters
    ----------
    n_wheels : int
    joints : tuple of (name, kind, wheel, mode)
        The free joints in state order (see :mod:`wmr_casadi.models.description`).
    least_slip : bool
        Whether ``z`` ends with one contact multiplier per wheel.
    """

    n_wheels: int
    joints: tuple
    least_slip: bool = False
    joint_names: tuple = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "joints", tuple(tuple(j) for j in self.joints))
        object.__setattr__(self, "joint_names", tuple(j[0] for j in self.joints))

    @classmethod
    def from_joint_names(cls, n_wheels: int, names) -> "StateLayout":
        """The layout of exported joints by their names alone (modes unknown: ``None``), as a trajectory
        file has them; a name that no joint kind makes is refused."""
        by_symbol = {s: k for k, s in JOINT_SYMBOLS.items()}
        joints = []
        for n in names:
            sym = n.rstrip("0123456789")
            num = n[len(sym):]
            if sym not in by_symbol or not num.isdigit() or not 1 <= int(num) <= n_wheels:
                raise ValueError(f"joint name {n!r} is not one of {'/'.join(JOINT_SYMBOLS.values())} followed by "
                                 f"a wheel number 1..{n_wheels}")
            joints.append((n, by_symbol[sym], int(num) - 1, None))
        return cls(n_wheels, tuple(joints))

    # sizes -------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_contact(self) -> int:
        """Contact coordinates of all wheels (the first entries of ``x``)."""
        return 5 * self.n_wheels

    @property
    def nx(self) -> int:
        return self.n_contact + self.n_joints

    @property
    def actuated(self) -> tuple:
        """Names of the actuated joints (their rates are the inputs), in state order."""
        return tuple(j[0] for j in self.joints if j[3] == "actuated")

    @property
    def passive(self) -> tuple:
        """Names of the passive joints (their rates are in ``z``), in state order."""
        return tuple(j[0] for j in self.joints if j[3] == "passive")

    @property
    def nu(self) -> int:
        return len(self.actuated)

    @property
    def nz(self) -> int:
        return 6 + len(self.passive) + (self.n_wheels if self.least_slip else 0)

    @property
    def n_distance_closure(self) -> int:
        """Wheel-centre distance residuals (paper eq. 6), one per pair of wheels."""
        return self.n_wheels * (self.n_wheels - 1) // 2

    @property
    def n_rigid_closure(self) -> int:
        """Centre and orientation residuals of wheels 2..W against the platform (6 a wheel)."""
        return 6 * (self.n_wheels - 1)

    # x -----------------------------------------------------------------------
    def contact(self, i: int) -> slice:
        """``(u, v, ug, vg, psi)`` of wheel ``i`` in ``x``."""
        return slice(5 * i, 5 * i + 5)

    def ground_point(self, i: int) -> slice:
        """``(ug, vg)`` of wheel ``i`` in ``x``: where it touches the ground."""
        return slice(5 * i + 2, 5 * i + 4)

    def torus_u(self, i: int) -> int:
        """``u`` of wheel ``i`` in ``x`` (the torus's meridian angle at the contact)."""
        return 5 * i

    @property
    def contact_sites(self) -> list:
        """Index of ``ug`` of each wheel in ``x`` (``vg`` follows)."""
        return [5 * i + 2 for i in range(self.n_wheels)]

    @property
    def joint_slice(self) -> slice:
        """The joint values in ``x``."""
        return slice(self.n_contact, self.nx)

    def joint_columns(self, kind: str) -> list:
        """Columns of the joints of ``kind`` in the joint values (and in a trajectory's ``joints``)."""
        if kind not in JOINT_KINDS:
            raise ValueError(f"joint kind must be one of {JOINT_KINDS}, got {kind!r}")
        return [k for k, j in enumerate(self.joints) if j[1] == kind]

    def joint_states(self, kind: str) -> list:
        """Indices in ``x`` of the joints of ``kind``."""
        return [self.n_contact + k for k in self.joint_columns(kind)]

    def joint_column(self, name: str) -> int:
        """Column of joint ``name`` in the joint values."""
        if name not in self.joint_names:
            raise ValueError(f"no joint {name!r}; the joints: {list(self.joint_names)}")
        return self.joint_names.index(name)

    @property
    def state_names(self) -> tuple:
        """Names of the entries of ``x``: ``u1, v1, ug1, vg1, psi1, u2, ...``, then the joints."""
        return tuple(f"{c}{i + 1}" for i in range(self.n_wheels) for c in CONTACT_COORDS) + self.joint_names

    # z -----------------------------------------------------------------------
    angular_velocity = slice(0, 3)
    """The platform's angular velocity ``Omega`` (world frame) in ``z``."""
    velocity = slice(3, 6)
    """The velocity ``V`` of P (world frame) in ``z``."""

    @property
    def passive_rates(self) -> slice:
        """The passive joint rates in ``z``, in joint order."""
        return slice(6, 6 + len(self.passive))

    @property
    def multipliers(self) -> slice:
        """The least-slip contact multipliers in ``z`` (empty for slip-free vehicles)."""
        return slice(6 + len(self.passive), self.nz)

    def rate_sources(self) -> list:
        """For each joint in order, where its rate comes from: ``('u', k)`` (input ``k``) or ``('z', k)``."""
        out, ia, ip = [], 0, 6
        for j in self.joints:
            if j[3] == "actuated":
                out.append(("u", ia))
                ia += 1
            else:
                out.append(("z", ip))
                ip += 1
        return out
