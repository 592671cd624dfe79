"""A wheeled vehicle of any description on uneven terrain: its kinematics as one CasADi graph, and placement.

Conventions
-----------
* Platform frame {p}: ``x`` along the rear axle (towards wheel 1, the vehicle's
  right), ``y`` forward, ``z`` up.  Wheel 1 is at ``(+la, 0, 0)``, wheel 2 at
  ``(-la, 0, 0)``, wheel 3 (steered) at ``(0, ls, 0)``.  The reference point
  P is ``p_ahead`` (default ``ls/3``) ahead of the axle midpoint, in the plane
  of the wheel centres.
* Heading: angle of the platform's forward axis ``y`` from world ``+x``,
  counter-clockwise.  ``R_p = Rz(heading - pi/2) Rx(pitch) Ry(roll)``.
* Joints: ``R_wheel_i = R_p M Rz(phi_i) Ry(delta_i) Rx(theta_i)`` with the
  constant mounting ``M = Rz(pi)``: every wheel's axle (torus ``x``) points to
  the platform's left, so that a positive rate ``theta_i'`` rolls the vehicle
  forward (+y), and a positive steering ``phi_3`` turns left (counter-clockwise
  about the platform's ``z``).  A positive tilt ``delta_i`` leans the top of
  the wheel to the platform's left.  Rear wheels: passive ``delta_1, delta_2``,
  ``phi = 0``; front wheel: steering ``phi_3``, no tilt.  Actuated:
  ``theta1', theta2', phi3'``; passive: ``delta1, delta2, theta3``.

Formulation (why semi-explicit index 1)
----------------------------------------
Differential states ``x`` (21): the contact coordinates ``(u, v, ug, vg, psi)``
of the three wheels and the joints ``theta1, theta2, theta3, delta1, delta2,
phi3``.  Contact is built into the contact coordinates (Montana), so each
wheel stays on the terrain exactly.  Algebraic states ``z`` (9): the
platform's angular velocity ``Omega`` and the velocity ``V`` of P (world
frame) and the passive rates in joint order, ``theta3', delta1', delta2'``.  The algebraic
equations are the no-slip and no-separation conditions of all three wheels,

    v_i = c_i' + omega_i x (p_i - c_i) = 0        (3 per wheel, 9 in all)

with the wheel velocities carried by the rigid platform and its joints.  They
are linear in ``z`` with a 9x9 matrix that is regular away from singular
configurations (the Gruebler count: 3 instantaneous DOF for 3 inputs), so
the DAE is index 1 and IDAS integrates it directly; velocity-level unknowns as
algebraic variables avoid the paper's symbolic differentiation of eq. 6 into
18 ODEs and keep one copy of the geometry (the contact graphs of
:mod:`wmr_casadi.contact`).

The platform pose is taken from wheel 1: ``R_p = R_1 (M Ry(delta1) Rx(theta1))^T``,
``P = c_1 - R_p c_1^p``.  The rest of the closure (wheels 2 and 3: centre
fixed in the platform, orientation equal to ``R_p`` times their joint
rotations; 12 conditions) holds at velocity level and would drift at
position level; a first-order stabilisation (gain ``gamma``, 1/s) in the
velocities that wheels 2 and 3 receive makes the drift decay instead of
accumulate.  All closure residuals, and the paper's distance constraints
(eq. 6), are exported over time.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..geometry.clearance import Clearance, contact_for_pose
from ..geometry.contact import ContactModel
from .description import VehicleDescription, Wheel
from ..errors import InputError, PlacementError, SimulationError, echo, is_number
from ..status import Status
from ..geometry.surfaces import Torus
from ..geometry.terrain import JetTerrain, Terrain

__all__ = ["VehicleParams", "Vehicle", "Placement", "JOINT_NAMES", "INPUT_NAMES", "steering_for_rates"]

JOINT_NAMES = ("theta1", "theta2", "theta3", "delta1", "delta2", "phi3")
INPUT_NAMES = ("theta1_dot", "theta2_dot", "phi3_dot")


def Rx(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def Ry(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def Rz(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


MOUNT = np.diag([-1.0, -1.0, 1.0])  # Rz(pi): wheel axles point to the platform's left


def _vee_skew(A):
    return 0.5 * ca.vertcat(A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1])


def steering_for_rates(theta1_dot: float, theta2_dot: float, la: float, ls: float) -> float:
    """Steering angle that makes constant rear rates slip-free with zero tilt on flat ground (paper eq. 10)."""
    return math.atan2(ls * (theta1_dot - theta2_dot), la * (theta1_dot + theta2_dot))


@dataclass
class VehicleParams:
    """Geometry of the paper's three-wheeled vehicle (paper values by default)."""

    la: float = 1.0
    """Half the rear axle length (m): wheels 1 and 2 at x = +la and -la."""
    ls: float = 1.5
    """Distance of the front wheel centre ahead of the axle midpoint (m)."""
    r1: float = 0.05
    """Torus tube radius (m)."""
    r2: float = 0.25
    """Distance from the axle to the tube centre (m)."""
    p_ahead: float | None = None
    """Distance of P ahead of the axle midpoint (m); None means ls/3."""
    gamma: float = 5.0
    """Closure stabilisation gain (1/s): position drift decays like exp(-gamma t)."""

    def validate(self) -> None:
        for key in ("la", "ls", "r1", "r2", "gamma"):
            val = getattr(self, key)
            if not is_number(val) or not math.isfinite(val) or val <= 0:
                raise InputError(f"vehicle `{key}` must be a positive number, got {echo(val)}")
            setattr(self, key, float(val))  # a numpy scalar as a plain float, for the model's graph
        if self.p_ahead is not None and (not is_number(self.p_ahead) or not math.isfinite(self.p_ahead)):
            raise InputError(f"vehicle `p_ahead` must be a number, got {echo(self.p_ahead)}")
        if self.r2 + self.r1 >= self.la:
            raise InputError(f"vehicle: the rear wheels would overlap: r1 + r2 = {self.r1 + self.r2:g} "
                             f"must be < la = {self.la:g}")

    @property
    def ahead(self) -> float:
        return self.ls / 3.0 if self.p_ahead is None else float(self.p_ahead)

    def centres(self) -> np.ndarray:
        """Wheel centres relative to P in the platform frame, shape (3, 3) (one row a wheel)."""
        a = self.ahead
        return np.array([[self.la, -a, 0.0], [-self.la, -a, 0.0], [0.0, self.ls - a, 0.0]])

    def description(self, kind: str = "3dof") -> VehicleDescription:
        """The vehicle as a :class:`~wmr_casadi.description.VehicleDescription`.

        ``'3dof'``: the paper's vehicle (actuated theta1, theta2, phi3; passive
        delta1, delta2, theta3).  ``'6dof'``: all three wheels steered and
        tilted (actuated theta1..3, phi1..3; passive delta1..3).
        """
        self.validate()
        m = self.centres()
        if kind == "3dof":
            wheels = [Wheel(m[0], r1=self.r1, r2=self.r2, tilt="passive"),
                      Wheel(m[1], r1=self.r1, r2=self.r2, tilt="passive"),
                      Wheel(m[2], r1=self.r1, r2=self.r2, spin="passive", steer="actuated")]
        elif kind == "6dof":
            wheels = [Wheel(m[i], r1=self.r1, r2=self.r2, tilt="passive", steer="actuated") for i in range(3)]
        else:
            raise InputError(f"vehicle `kind` must be '3dof' or '6dof', got {kind!r}")
        return VehicleDescription(wheels, gamma=self.gamma, name=kind, params=self)


@dataclass
class Placement:
    """A consistent initial configuration (all closure and contact conditions hold).

    Attributes
    ----------
    x0 : ndarray, shape (nx,)
        DAE state: contact coordinates of the wheels (5 each) then the joints.
    z0 : ndarray, shape (nz,)
        Algebraic state at t0 (platform twist and passive rates).
    platform_R : ndarray, shape (3, 3)
    platform_p : ndarray, shape (3,)
    residual : float
        Largest residual of the placement equations.
    wall_time : float
        Time to solve (s).
    """

    x0: np.ndarray
    z0: np.ndarray
    platform_R: np.ndarray
    platform_p: np.ndarray
    residual: float
    wall_time: float = 0.0


def _closure_names(W: int) -> tuple:
    pairs = [f"d{i + 1}{j + 1}" for i in range(W) for j in range(i + 1, W)]
    return tuple(pairs + [f"c{i + 1}_{a}" for i in range(1, W) for a in "xyz"]
                 + [f"R{i + 1}_{a}" for i in range(1, W) for a in "xyz"])


class Vehicle:
    """A wheeled vehicle on a terrain, as named CasADi Functions.

    Parameters
    ----------
    terrain : Terrain
    params : VehicleParams or VehicleDescription, optional
        The paper's 3-DOF vehicle by default; a :class:`VehicleDescription`
        for any other (see :mod:`wmr_casadi.description`).

    Attributes
    ----------
    description : VehicleDescription
    contacts : list of ContactModel
        The wheel/terrain contact model of each wheel (one per wheel shape).
    nx, nz, nu : int
        Numbers of differential states (5 per wheel, then the free joints),
        algebraic states (platform twist, passive rates, and in least-slip
        mode one contact multiplier per wheel) and inputs (actuated rates).
    ode, alg : casadi.Function
        ``(x, z, u) -> xdot`` and ``-> residual`` of the DAE.
    outputs : casadi.Function
        ``x -> (wheel poses, platform pose, closure, kmin)``.
    """

    def __init__(self, terrain: Terrain, params: VehicleParams | VehicleDescription | None = None):
        if not isinstance(terrain, Terrain):
            raise InputError(f"`terrain` must be a Terrain, got {type(terrain).__name__}")
        if isinstance(params, VehicleDescription):
            desc = params
        elif params is None or isinstance(params, VehicleParams):
            desc = (params or VehicleParams()).description("3dof")
        else:
            raise InputError(f"`params` must be a VehicleParams or a VehicleDescription, got {type(params).__name__}")
        self.description = desc
        self.params = desc.params
        self.terrain = terrain
        W = desc.n_wheels
        models: dict = {}
        self.contacts = []
        for w in desc.wheels:
            radii = w.torus_radii
            if radii not in models:
                models[radii] = ContactModel(Torus(*radii), terrain)
            self.contacts.append(models[radii])
        self._clearances = None      # one Clearance a wheel, for the placement on rough ground
        #: Where each quantity sits in ``x``, ``z`` and the inputs (see :mod:`wmr_casadi.layout`)
        self.layout = lay = desc.layout
        self.nw = W
        self.nj = lay.n_joints
        self.nx = lay.nx
        self.np = len(lay.passive)
        self.nz = lay.nz
        self.nu = lay.nu
        self.joint_names = desc.joint_names
        self.input_names = desc.input_names
        self.closure_names = _closure_names(W)
        self._build()

    # model ---------------------------------------------------------------
    def _build(self) -> None:
        x = ca.SX.sym("x", self.nx)
        z = ca.SX.sym("z", self.nz)
        u = ca.SX.sym("u", self.nu)
        e = self.kinematics(x, z, u)
        W = self.nw
        self.ode = ca.Function("vehicle_ode", [x, z, u], [e["xdot"]], ["x", "z", "u"], ["xdot"])
        self.alg = ca.Function("vehicle_alg", [x, z, u], [e["alg"]], ["x", "z", "u"], ["alg"])
        self.slip_speed = ca.Function("vehicle_slip_speed", [x, z, u], [e["slip_speed"]], ["x", "z", "u"],
                                      ["slip_speed"])
        # alg is linear in z: alg = A(x) z - b(x, u).  Evaluate at z = 0 by calling the
        # Function (substitute() does not reach into the call nodes of spline terrains).
        zero = ca.DM.zeros(self.nz)
        jac = ca.Function("j", [x, z, u], [ca.jacobian(e["alg"], ca.vertcat(z, u))])
        G = jac(x, zero, u)
        if not isinstance(self.terrain, JetTerrain):
            self.velocity_system = ca.Function("vehicle_velocity_system", [x, u],
                                               [G[:, :self.nz], -self.alg(x, zero, u)], ["x", "u"], ["A", "b"])
        else:
            # same equations with the terrain jets as inputs: no AD through the spline's call nodes
            Js = ca.SX.sym("jets", 6, W)
            e_j = self.kinematics(x, z, u, [Js[:, i] for i in range(W)])
            alg_j = e_j["alg"]
            f_j = ca.Function("vehicle_velocity_system_jets", [x, u, Js],
                              [ca.jacobian(alg_j, z), -ca.substitute(alg_j, z, ca.DM.zeros(self.nz))])
            #: :attr:`velocity_system`, :attr:`outputs` and :attr:`slip_speed` with the height jets at the
            #: contacts as their last input, (6, nw): pure SX, so that they compile (the simulator's outputs)
            self.velocity_system_jets = f_j
            self.outputs_jets = ca.Function("vehicle_outputs_jets", [x, Js], self.output_expressions(e_j))
            self.slip_speed_jets = ca.Function("vehicle_slip_speed_jets", [x, z, u, Js], [e_j["slip_speed"]])
            xm, um = ca.MX.sym("x", self.nx), ca.MX.sym("u", self.nu)
            jets = ca.horzcat(*[self.terrain.jet(xm[k:k + 2]) for k in self.layout.contact_sites])
            self.velocity_system = ca.Function("vehicle_velocity_system", [xm, um], f_j(xm, um, jets),
                                               ["x", "u"], ["A", "b"])
        self.constraint_jacobian = ca.Function("vehicle_constraint_jacobian", [x, u], [G], ["x", "u"], ["G"])
        self.outputs = ca.Function("vehicle_outputs", [x], self.output_expressions(e),
                                   ["x"], ["wheel_R", "wheel_center", "contact", "normal", "Rp", "P",
                                           "closure", "kmin"])
        self.closure_residual = ca.Function("vehicle_closure", [x], [e["closure"]], ["x"], ["closure"])

    @staticmethod
    def output_expressions(e: dict) -> list:
        """The outputs of :attr:`outputs` from a :meth:`kinematics` dict ``e``.

        Returns
        -------
        list of casadi.SX
            Wheel rotations (3, 3 nw), centres, contact points and normals (3, nw each), the
            platform's rotation (3, 3) and position (3,), the closure residuals and each wheel's
            ``kmin`` (nw,).
        """
        return [ca.horzcat(*e["R"]), ca.horzcat(*e["c"]), ca.horzcat(*e["p"]), ca.horzcat(*e["n"]),
                e["Rp"], e["P"], e["closure"], ca.vertcat(*e["kmin"])]

    def _mount_point(self, i: int, axle, steer):
        """Wheel i's centre relative to P in the platform frame: ``mount + s e_x + Rz(phi) (0, -trail, 0)``."""
        w = self.description.wheels[i]
        return (ca.DM(w.mount) + axle * ca.DM([1.0, 0.0, 0.0])
                + ca.mtimes(Rz(steer), ca.DM([0.0, -w.trail, 0.0])))

    def kinematics(self, x, z, u, jets=None) -> dict:
        """The vehicle's kinematic relations as expressions of ``x`` (nx,), ``z`` (nz,), ``u`` (nu,).

        This one graph is what IDAS integrates and what the planner collocates.
        ``jets`` (one vector of 6 per wheel) optionally supplies the terrain's
        height jet at each wheel's contact (spline terrains).
        """
        desc = self.description
        W = self.nw
        lay = self.layout
        q = [x[lay.contact(i)] for i in range(W)]
        jv = x[lay.joint_slice]
        jrate = [u[k] if src == "u" else z[k] for src, k in lay.rate_sources()]
        val = desc.per_wheel([jv[k] for k in range(self.nj)])
        rate = desc.per_wheel(jrate, rates=True)
        Om, V = z[lay.angular_velocity], z[lay.velocity]
        M = ca.DM(MOUNT)
        ex = ca.DM([1.0, 0.0, 0.0])
        e = [self.contacts[i].pose_expressions(q[i], None if jets is None else jets[i]) for i in range(W)]
        R = [ei["R"] for ei in e]
        c = [ei["centre"] for ei in e]
        Rj = [ca.mtimes([M, Rz(val["steer"][i]), Ry(val["tilt"][i]), Rx(val["spin"][i])]) for i in range(W)]
        mnt = [self._mount_point(i, val["axle"][i], val["steer"][i]) for i in range(W)]
        # rate of the mount point in the platform: the axle joint and the caster trail swinging with phi
        mnt_dot = [ex * rate["axle"][i] + ca.cross(ca.DM([0.0, 0.0, 1.0]) * rate["steer"][i],
                                                   ca.mtimes(Rz(val["steer"][i]), ca.DM([0.0, -w.trail, 0.0])))
                   for i, w in enumerate(desc.wheels)]
        # the platform pose from wheel 1
        Rp = ca.mtimes(R[0], Rj[0].T)
        P = c[0] - ca.mtimes(Rp, mnt[0])
        slips, omegas, cdots, closure_pos, closure_rot = [], [], [], [], []
        for i in range(W):
            ph, de = val["steer"][i], val["tilt"][i]
            # joint angular velocity of wheel i relative to the platform, in platform coordinates
            wj = ca.mtimes(M, ca.vertcat(0, 0, rate["steer"][i])
                           + ca.mtimes(Rz(ph), ca.vertcat(0, rate["tilt"][i], 0))
                           + ca.mtimes([Rz(ph), Ry(de), ca.vertcat(rate["spin"][i], 0, 0)]))
            arm = ca.mtimes(Rp, mnt[i])
            err_c = c[i] - (P + arm)
            err_R = _vee_skew(ca.mtimes(R[i], ca.mtimes(Rp, Rj[i]).T))
            omega = Om + ca.mtimes(Rp, wj) - desc.gamma * err_R
            cdot = V + ca.cross(Om, arm) + ca.mtimes(Rp, mnt_dot[i]) - desc.gamma * err_c
            slips.append(cdot + ca.cross(omega, e[i]["contact"] - c[i]))
            omegas.append(omega)
            cdots.append(cdot)
            if i > 0:
                closure_pos.append(err_c)
                closure_rot.append(err_R)
        normals = [ei["normal"] for ei in e]
        if desc.slip == "none":
            alg = ca.vertcat(*slips)
            vels = [None] * W
            tangential = slips
        else:
            # least slip keeping contact: minimise sum |P_i s_i|^2 subject to n_i . s_i = 0 over the
            # platform and passive rates (the KKT conditions, linear in z: still index 1)
            nv = lay.multipliers.start
            lam = z[lay.multipliers]
            S = ca.vertcat(*slips)
            A = ca.jacobian(S, z)[:, :nv]
            tangential = [slips[i] - normals[i] * ca.dot(normals[i], slips[i]) for i in range(W)]
            stat = ca.mtimes(A[0:3, :].T, tangential[0] + normals[0] * lam[0])
            for i in range(1, W):
                stat += ca.mtimes(A[3 * i:3 * i + 3, :].T, tangential[i] + normals[i] * lam[i])
            alg = ca.vertcat(stat, *[ca.dot(normals[i], slips[i]) for i in range(W)])
            vels = [ca.mtimes(e[i]["Fc"].T, slips[i]) for i in range(W)]
        qdot = []
        for i in range(W):
            w_contact = ca.mtimes(e[i]["Fc"].T, omegas[i])
            e[i].update(self.contacts[i].rate_expressions(e[i], w_contact, vels[i]))
            qdot.append(e[i]["qdot"])
        dist = []
        for i in range(W):
            for j in range(i + 1, W):
                dist.append(ca.norm_2(c[i] - c[j]) - ca.norm_2(mnt[i] - mnt[j]))
        closure = ca.vertcat(*dist, *closure_pos, *closure_rot)
        jdot = []
        for (_, kind, i, _) in desc.joints:
            jdot.append(rate[kind][i])
        xdot = ca.vertcat(*qdot, *jdot)
        kmin = [ei["kmin"] for ei in e]  # depends on the geometry only, not on the angular velocity
        return {"xdot": xdot, "alg": alg, "R": R, "c": c, "p": [ei["contact"] for ei in e], "n": normals,
                "Rp": Rp, "P": P, "closure": closure, "kmin": kmin, "omega": omegas, "cdot": cdots,
                "slip_speed": ca.vertcat(*[ca.norm_2(s) for s in tangential])}

    # placement -----------------------------------------------------------
    def place(self, x: float, y: float, heading: float, phi3: float | None = None, delta1: float | None = None,
              delta2: float | None = None, **joints: float) -> Placement:
        """Consistent initial placement from P's horizontal position, heading and joint angles.

        Solves for the height of P, the platform's pitch and roll and the
        contact coordinates of every wheel (6 equations a wheel: its centre and
        orientation; the paper's eqs. 7-8 with the closure of physics-notes
        section 4) by Newton's method from a flat-terrain guess.  On rough ground each wheel then rests
        on the highest ground under it: where another point of its torus is below the ground, its
        contact moves there and Newton solves again (:meth:`_rest_on_highest`), so that no torus
        reaches into the ground and none floats.

        Parameters
        ----------
        x, y : float
            Horizontal position of P (m), in the terrain file's coordinates (the
            placement returned is relative to ``terrain.file_origin``).
        heading : float
            Angle of the platform's forward axis from world +x (rad, counter-clockwise).
        phi3, delta1, delta2, **joints : float
            Initial values (rad, or m for an axle joint ``s1``...) of the free
            joints by name; those not given start at 0 (wheel spins always do).

        Raises
        ------
        PlacementError
            If a wheel would be off the terrain or Newton's method finds no
            placement.
        """
        given = {k: v for k, v in (("phi3", phi3), ("delta1", delta1), ("delta2", delta2)) if v is not None}
        given.update(joints)
        for key, val in (("x", x), ("y", y), ("heading", heading), *given.items()):
            if not is_number(val) or not math.isfinite(val):
                raise InputError(f"placement `{key}` must be a finite number, got {echo(val)}")
        desc = self.description
        settable = [n for n, kind, _, _ in desc.joints if kind != "spin"]
        for key, val in given.items():
            if key not in settable:
                if val == 0.0 and key in ("phi3", "delta1", "delta2"):
                    continue  # the 3-DOF defaults, harmless on a vehicle without that joint
                raise InputError(f"placement: vehicle '{desc.name}' has no joint `{key}` to set; "
                                 f"its settable joints: {settable}")
        tic = time.perf_counter()
        heading = float(heading)
        x, y = self.terrain.to_local(float(x), float(y))
        W = self.nw
        jval = np.array([float(given.get(n, 0.0)) if kind != "spin" else 0.0 for n, kind, _, _ in desc.joints])
        per = desc.per_wheel(jval)
        yaw = heading - math.pi / 2
        cz, sz = math.cos(yaw), math.sin(yaw)
        Rz0 = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        mounts = np.stack([np.array(self._mount_point(i, per["axle"][i], per["steer"][i])).ravel()
                           for i in range(W)])
        xy = np.array([x, y]) + (Rz0 @ mounts.T).T[:, :2]
        inside = self.terrain.contains(xy[:, 0], xy[:, 1])
        if not self.terrain.contains(x, y):
            raise PlacementError(f"placement: P = {self.terrain.describe_point(x, y)} is outside the terrain "
                                 f"({self.terrain.describe_domain()})")
        for i in range(W):
            if not inside[i]:
                raise PlacementError(f"placement: wheel {i + 1} at {self.terrain.describe_point(*xy[i], '.4g')} would be off "
                                     f"the terrain ({self.terrain.describe_domain()})")
        # unknowns w = [zP, pitch, roll, q1, ..., qW]
        w = ca.SX.sym("w", 3 + 5 * W)
        zP, pitch, roll = w[0], w[1], w[2]
        Rp = ca.mtimes([ca.DM(Rz0), Rx(pitch), Ry(roll)])
        P = ca.vertcat(x, y, zP)
        res = []
        lay = self.layout
        for i in range(W):
            qi = w[3:][lay.contact(i)]
            R, c, _, _, _ = self.contacts[i].pose(qi)
            Rt = ca.mtimes([Rp, ca.DM(MOUNT), Rz(per["steer"][i]), Ry(per["tilt"][i]), Rx(per["spin"][i])])
            res.append(c - (P + ca.mtimes(Rp, ca.DM(mounts[i]))))
            res.append(_vee_skew(ca.mtimes(R, Rt.T)))
        G = ca.vertcat(*res)
        g_fun = ca.Function("g", [w], [G])
        rf = ca.rootfinder("placement", "newton", g_fun, {"abstol": 1e-13, "max_iter": 50, "error_on_fail": False})
        h = self.terrain.height(xy[:, 0], xy[:, 1])
        # flat-terrain guess: least-squares plane through the ground points below the wheels
        A = np.c_[xy, np.ones(W)]
        coef = np.linalg.lstsq(A, h, rcond=None)[0]
        n = np.array([-coef[0], -coef[1], 1.0])
        n /= np.linalg.norm(n)
        nb = Rz0.T @ n  # normal in the yawed frame
        pitch0 = math.atan2(nb[1], nb[2])
        roll0 = -math.atan2(nb[0], math.hypot(nb[1], nb[2]))
        rho = max(wh.outer_radius for wh in desc.wheels)
        z0 = coef @ np.array([x, y, 1.0]) + rho / n[2]
        guess = [z0, pitch0, roll0]
        for i in range(W):
            psi0 = _wrap(math.pi / 2 - heading - per["steer"][i])
            guess += [math.pi / 2 - per["tilt"][i], 3 * math.pi / 2, xy[i, 0], xy[i, 1], psi0]
        sol = self._rest_on_highest(rf, np.array(rf(guess)).ravel())
        resid = np.array(g_fun(sol)).ravel()
        err = float(np.max(np.abs(resid))) if np.all(np.isfinite(resid)) else float("inf")
        if not (err < 1e-9):
            # a wheel by the edge of a DEM may need ground beyond it: say so rather than guess
            near = [i for i in range(W) if not self.terrain.contains(xy[i, 0], xy[i, 1], margin=rho)]
            why = (f"wheel {near[0] + 1} is within its outer radius ({rho:g} m) of the terrain's edge "
                   f"({self.terrain.describe_domain()}): start farther inside" if near else
                   "a wheel may be unable to touch the ground there")
            fx, fy = self.terrain.to_file(x, y)
            raise PlacementError(f"placement: no consistent placement found at P = ({fx:.10g}, {fy:.10g}), "
                                 f"heading {heading:g} rad (Newton residual {err:.2e}); {why}")
        qs = sol[3:].reshape(W, 5)
        for i in range(W):
            if not self.terrain.contains(qs[i, 2], qs[i, 3]):
                raise PlacementError(f"placement: wheel {i + 1}'s contact {self.terrain.describe_point(qs[i, 2], qs[i, 3], '.4g')} is off "
                                     f"the terrain ({self.terrain.describe_domain()})")
            if not 0 < qs[i, 0] < math.pi:
                raise PlacementError(f"placement: wheel {i + 1} touches the ground with the inner side of the "
                                     f"torus (u = {qs[i, 0]:.3g}); no physical placement")
            qs[i, 4] = _wrap(qs[i, 4])
        x0 = np.r_[qs.ravel(), jval]
        Rp_num = Rz0 @ np.array(Rx(sol[1])) @ np.array(Ry(sol[2]))
        return Placement(x0, np.zeros(self.nz), Rp_num, np.array([x, y, sol[0]]), err,
                         time.perf_counter() - tic)

    def _rest_on_highest(self, rf, sol: np.ndarray, rounds: int = 8) -> np.ndarray:
        """Move each wheel's contact to the point of its torus deepest below the ground, and solve again.

        Newton on the placement equations makes each wheel tangent to the ground at its contact; on
        rough ground another point of the torus may then be below the ground (the flank of a stone
        ahead, the far rim of a trough).  The physical placement rests each wheel on the highest ground
        under it: the contact moves to the deepest local minimum of the clearance
        (:meth:`~wmr_casadi.geometry.clearance.Clearance.deepest`) and the placement is solved again from
        there, for a few rounds (a wheel lifted may let another sink).

        Parameters
        ----------
        rf : casadi.Function
            The placement's Newton solver, unknowns ``w = [zP, pitch, roll, q1, ..., qW]`` (3 + 5 W,).
        sol : ndarray, shape (3 + 5 W,)
            Its solution.

        Returns
        -------
        ndarray, shape (3 + 5 W,)
            The solution after the last round (unchanged where no wheel reaches below the ground).
        """
        if self._clearances is None:
            self._clearances = [Clearance(c.wheel, c.ground) for c in self.contacts]
        lay = self.layout
        for _ in range(rounds):
            if not np.all(np.isfinite(sol)):
                break
            guess, moved = sol.copy(), False
            for i, cl in enumerate(self._clearances):
                q = sol[3:][lay.contact(i)]
                R, c = (np.array(a) for a in self.contacts[i].pose(ca.DM(q))[:2])
                deep = cl.deepest(R, c.ravel(), q[:2])
                if deep is not None and deep.clearance < -1e-12:
                    guess[3:][lay.contact(i)] = contact_for_pose(self.contacts[i], R, deep.uv, deep.point)
                    moved = True
            if not moved:
                break
            sol = np.array(rf(guess)).ravel()
        return sol

    def solve_velocities(self, x0, u0, t: float = 0.0) -> np.ndarray:
        """The algebraic state (platform twist, passive rates) at state ``x0`` and inputs ``u0``."""
        A, b = self.velocity_system(x0, u0)
        A, b = np.array(A), np.array(b).ravel()
        s = np.linalg.svd(A, compute_uv=False)
        if s[-1] <= 1e-10 * s[0]:
            raise SimulationError(f"the velocity equations are singular at t = {t:.4g} s (smallest singular "
                                  f"value {s[-1]:.2e} of {s[0]:.2e}): the inputs do not determine the motion",
                                  t=t, cause=Status.SINGULAR_VELOCITY)
        return np.linalg.solve(A, b)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


