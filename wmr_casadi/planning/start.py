"""Whether a plan can begin where the vehicle stands: clear of every obstacle and keep-out by the
margin, and not at a singular configuration of its velocity system."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from ..models.vehicle import Placement, Vehicle
from .arguments import check_placement
from .obstacles import Obstacle, clearance, point_text

__all__ = ["check_start"]


def check_start(vehicle: Vehicle, placement: Placement, obstacles: Sequence[Obstacle] = (),
                margin: float = 0.0) -> None:
    """Refuse a start whose footprint is within the margin of an obstacle, or where the vehicle's
    velocity equations are singular, saying which free motion makes them so (a plan cannot start
    there, nor its re-simulation).

    It needs no NLP, so a file's start is checked before the planner is built (with many obstacles
    the first build compiles for minutes).

    Parameters
    ----------
    vehicle : Vehicle
    placement : Placement
        The start.
    obstacles : sequence of Obstacle
        Obstacles and terrain keep-outs.
    margin : float
        ``limits.obstacle_margin`` (m).

    Raises
    ------
    InputError
        If the footprint (the triangle of the contacts) at the start is nearer an obstacle (a
        terrain keep-out included) than ``limits.obstacle_margin``, or if the smallest singular value
        of the velocity system ``A(x0)`` (nz, nz) is below 1e-6 of its largest.
    """
    check_placement(vehicle, placement)
    veh, lay = vehicle, vehicle.layout
    x0 = np.asarray(placement.x0, float)
    footprint = np.array([x0[lay.ground_point(i)] for i in range(veh.nw)])[None]
    for j, o in enumerate(obstacles):
        gap = float(clearance(o, footprint)[0])
        if gap < margin:
            where = ", ".join(point_text(veh.terrain)(px, py) for px, py in footprint[0])
            raise InputError(f"planning: the start is infeasible: its footprint (the contacts at {where}) is "
                             f"{gap:.4g} m from obstacle {j + 1} ({o.describe(veh.terrain)}), within obstacle_margin = "
                             f"{margin:g} m")
    A, _ = veh.velocity_system(placement.x0, np.zeros(veh.nu))
    _, sv, Vt = np.linalg.svd(np.array(A))
    if sv[-1] > 1e-6 * sv[0]:
        return
    names = ([f"Omega_{a}" for a in "xyz"] + [f"V_{a}" for a in "xyz"] + [f"{n}'" for n in lay.passive])
    mode = Vt[-1] / np.max(np.abs(Vt[-1]))
    mode = mode * np.sign(mode[np.argmax(np.abs(mode))])
    motion = ", ".join(f"{n} = {m:.3g}" for n, m in zip(names, mode) if abs(m) > 1e-3)
    desc = veh.description
    val = desc.per_wheel(np.asarray(placement.x0)[lay.joint_slice])
    tilting = all(wh.tilt == "passive" for wh in desc.wheels)
    parallel = np.ptp(np.asarray(val["steer"], float)) < 1e-9
    why = ("every wheel tilts freely and all the axles are parallel (equal steering angles): the vehicle "
           "can roll sideways on its wheels' tubes (the tilts turning together, the platform moving along "
           "its axles) with no wheel slipping, so the passive tilts are not determined by the inputs, and "
           "the rolling rates of the wheels are no longer independent; steer the wheels apart at the start "
           "(for example phi3 = 0.165 rad, the steering of paper eq. 10 for rear rates 0.5 and 0.4)"
           if tilting and parallel else
           "the inputs do not determine the passive rates there")
    raise InputError(f"planning: the start is a singular configuration of vehicle '{desc.name}' (smallest "
                     f"singular value {sv[-1]:.2e} of {sv[0]:.3g} in its velocity equations): the motion "
                     f"{motion} keeps every wheel rolling without slip with the inputs at zero; {why}")
