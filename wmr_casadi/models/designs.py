"""The slip that other designs pay: the paper's vehicle against locked tilts, thin disks and the VLA.

Every design is a :class:`~wmr_casadi.description.VehicleDescription` built
from the same :class:`~wmr_casadi.vehicle.VehicleParams` (same mounts, same
outer wheel radius ``r1 + r2``) and driven on the same terrain, from the same
placement, by the same inputs:

``torus_tilt``
    The paper's 3-DOF vehicle: torus wheels, passive tilts on the rear
    wheels.  Slip-free.
``torus_locked``
    The same wheels with the tilt joints locked at zero (1 DOF for 3 inputs).
``disk_fixed_axle``
    Thin disks of radius ``r1 + r2`` on a rigid axle, no tilt joint.
``disk_vla``
    Thin disks with an unactuated prismatic joint in the rear axle (the
    variable-length axle of Choi, Sreenivasan and Davis) at wheel 1.  Gruebler
    gives 2 DOF, so with all three inputs imposed it must slip.
``disk_vla_caster``
    The VLA with the front steering passive (a caster driven by theta1',
    theta2', its wheel centre trailing the steering axis by ``0.1 ls``; the
    axis sits where the other designs have the front wheel centre): 2 inputs
    for 2 DOF, slip-free.

Designs that cannot roll without slip get the least-slip treatment: at each
instant, the platform and passive rates that keep every wheel in contact and
minimise the sum of squared slip speeds (``slip = 'least'``).
"""
from __future__ import annotations



from .description import VehicleDescription, Wheel
from ..errors import InputError
from .vehicle import VehicleParams

__all__ = ["DESIGNS", "design"]

#: Caster trail of ``disk_vla_caster``, relative to ``ls``: its wheel centre trails the steering axis.
CASTER_TRAIL = 0.1

#: The designs compared by :func:`compare_designs`, in report order.
DESIGNS = ("torus_tilt", "torus_locked", "disk_fixed_axle", "disk_vla", "disk_vla_caster")


def design(name: str, params: VehicleParams | None = None) -> VehicleDescription:
    """The description of design ``name`` (one of :data:`DESIGNS`) for the given geometry."""
    prm = params or VehicleParams()
    prm.validate()
    if name not in DESIGNS:
        raise InputError(f"design must be one of {list(DESIGNS)}, got {name!r}")
    if name == "torus_tilt":
        return prm.description("3dof")
    m = prm.centres()
    disk = name.startswith("disk")
    shape = {"shape": "disk", "r2": prm.r1 + prm.r2} if disk else {"r1": prm.r1, "r2": prm.r2}
    axle = "passive" if name.startswith("disk_vla") else "locked"
    steer = "passive" if name == "disk_vla_caster" else "actuated"
    wheels = [Wheel(m[0], axle=axle, **shape), Wheel(m[1], **shape),
              Wheel(m[2], spin="passive", steer=steer, trail=CASTER_TRAIL * prm.ls if steer == "passive" else 0.0,
                    **shape)]
    slip = "none" if name == "disk_vla_caster" else "least"
    return VehicleDescription(wheels, gamma=prm.gamma, name=name, slip=slip, params=prm)


