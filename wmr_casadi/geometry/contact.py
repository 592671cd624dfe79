"""Montana's contact kinematics for a wheel surface against a terrain surface.

Contact coordinates ``q = (u, v, ug, vg, psi)``: the contact point on the
wheel ``(u, v)``, on the ground ``(ug, vg)``, and the angle ``psi`` between the
two contact frames.  With the wheel's contact frame ``F1 = [e1 e2 n1]`` (in
{w}) and the ground's ``F2 = [e1' e2' n2]`` (in the world),

    R_0w   = F2 R12(psi) F1^T,   R12 = [[c, -s, 0], [-s, -c, 0], [0, 0, -1]]
    centre = X_ground(q2) - R_0w X_wheel(q1)

Montana's equations (paper eq. 2) in the general form with ``J`` in place of
the diagonal metric ``M`` (physics-notes section 2), for the wheel's angular
velocity ``w`` and the velocity ``vel`` of the wheel's material point at the
contact, both relative to the ground and in the wheel's contact frame:

    q1' = J1^-1 (K1 + K*)^-1 [(-wy, wx) - K* (vx, vy)]
    q2' = J2^-1 R_psi (K1 + K*)^-1 [(-wy, wx) + K1 (vx, vy)]
    psi' = wz + T1 J1 q1' + T2 J2 q2'          (and vz = 0)

with ``R_psi = [[c, -s], [-s, -c]]`` and ``K* = R_psi K2 R_psi``.  Rolling
without slip is ``vel = 0``.  ``K1 + K*`` must stay positive definite; its
smallest eigenvalue is returned so that callers can stop before it vanishes.
"""
from __future__ import annotations

import casadi as ca

from .surfaces import Surface

__all__ = ["ContactModel", "R12"]


def R12(psi):
    """Rotation from the wheel's contact frame to the ground's, for angle ``psi``."""
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(-s, -c, 0), ca.horzcat(0, 0, -1))


def _sym_min_eig(A):
    """Smallest eigenvalue of a symmetric 2x2 matrix (closed form)."""
    m = 0.5 * (A[0, 0] + A[1, 1])
    d = ca.sqrt((0.5 * (A[0, 0] - A[1, 1])) ** 2 + A[0, 1] ** 2)
    return m - d


class ContactModel:
    """Contact kinematics of ``wheel`` on ``ground`` as CasADi Functions.

    Parameters
    ----------
    wheel : Surface
        Surface 1, in the wheel frame {w} (for example a :class:`~wmr_casadi.surfaces.Torus`).
    ground : Surface
        Surface 2, in the world frame (a :class:`~wmr_casadi.terrain.Terrain`).

    Attributes
    ----------
    rates : casadi.Function
        ``rates(q, w, vel) -> (qdot, kmin)``: ``q`` (5,), ``w`` (3,), ``vel``
        (3,) in the wheel's contact frame; ``qdot`` (5,); ``kmin`` the
        smallest eigenvalue of ``K1 + K*`` (1/m).
    pose : casadi.Function
        ``pose(q) -> (R, centre, contact, normal, Fc)``: wheel rotation
        ``R_0w`` (3, 3), wheel centre (3,), ground contact point (3,), ground
        normal (3,), and the wheel's contact frame in the world ``Fc = R_0w F1``
        (3, 3).
    """

    def __init__(self, wheel: Surface, ground: Surface):
        self.wheel, self.ground = wheel, ground
        q = ca.SX.sym("q", 5)
        w = ca.SX.sym("w", 3)
        vel = ca.SX.sym("vel", 3)
        expr = self.expressions(q, w, vel)
        self.rates = ca.Function("contact_rates", [q, w, vel], [expr["qdot"], expr["kmin"]],
                                 ["q", "w", "vel"], ["qdot", "kmin"])
        self.pose = ca.Function("contact_pose", [q],
                                [expr["R"], expr["centre"], expr["contact"], expr["normal"], expr["Fc"]],
                                ["q"], ["R", "centre", "contact", "normal", "Fc"])

    def pose_expressions(self, q, ground_jet=None) -> dict:
        """Geometry of both surfaces at the contact and the wheel pose, as expressions of ``q`` (5,).

        ``ground_jet`` (6,) replaces the terrain's own evaluation by given
        values of ``h, hx, hy, hxx, hxy, hyy`` at ``(ug, vg)`` (spline terrains;
        the planner supplies their derivatives itself, see
        :meth:`wmr_casadi.terrain.DEMTerrain.local_geometry`).
        """
        X1, F1, J1, K1, T1 = self.wheel.geometry(q[0:2])
        if ground_jet is None:
            X2, F2, J2, K2, T2 = self.ground.geometry(q[2:4])
        else:
            g2 = self.ground.local_geometry(q[2:4], ground_jet)
            X2, F2, J2, K2, T2 = (g2[k] for k in ("X", "F", "J", "K", "T"))
        psi = q[4]
        R = ca.mtimes([F2, R12(psi), F1.T])
        centre = X2 - ca.mtimes(R, X1)
        return {"X1": X1, "F1": F1, "J1": J1, "K1": K1, "T1": T1, "X2": X2, "F2": F2, "J2": J2, "K2": K2,
                "T2": T2, "psi": psi, "R": R, "centre": centre, "contact": X2, "normal": F2[:, 2],
                "Fc": ca.mtimes(R, F1)}

    @staticmethod
    def rate_expressions(g: dict, w, vel=None) -> dict:
        """Montana's contact rates from the geometry ``g`` of :meth:`pose_expressions`."""
        c, s = ca.cos(g["psi"]), ca.sin(g["psi"])
        Rpsi = ca.vertcat(ca.horzcat(c, -s), ca.horzcat(-s, -c))
        Kstar = ca.mtimes([Rpsi, g["K2"], Rpsi])
        Ksum = g["K1"] + Kstar
        wt = ca.vertcat(-w[1], w[0])
        if vel is None:
            a = ca.solve(Ksum, wt)
            b = a
        else:
            vt = vel[0:2]
            a = ca.solve(Ksum, wt - ca.mtimes(Kstar, vt))
            b = ca.solve(Ksum, wt + ca.mtimes(g["K1"], vt))
        b = ca.mtimes(Rpsi, b)                 # J2 q2'
        q1dot = ca.solve(g["J1"], a)
        q2dot = ca.solve(g["J2"], b)
        psidot = w[2] + ca.mtimes(g["T1"], a) + ca.mtimes(g["T2"], b)
        return {"qdot": ca.vertcat(q1dot, q2dot, psidot), "kmin": _sym_min_eig(Ksum), "Kstar": Kstar}

    def expressions(self, q, w, vel=None, ground_jet=None) -> dict:
        """Contact rates and pose as expressions of the symbols ``q`` (5,), ``w`` (3,), ``vel`` (3,).

        This is the one place where the contact model is written; the single
        wheel, the vehicle DAE and the planner all embed these expressions.
        """
        g = self.pose_expressions(q, ground_jet)
        g.update(self.rate_expressions(g, w, vel))
        return g
