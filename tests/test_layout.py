"""The state layout names every slice, and what uses it takes the right columns for any description.

Known before the code ran, from the description's convention (joints ordered spins, tilts, steers,
axle joints, each over the wheels; 5 contact coordinates a wheel; z = platform twist then the
passive rates, then one multiplier a wheel in least-slip mode).
"""
import math

import numpy as np
import pytest

from wmr_casadi import FlatTerrain, Vehicle, VehicleDescription, VehicleParams, VehicleSimulator, Wheel
from wmr_casadi.apps.sweep import row_metrics as trajectory_figures
from wmr_casadi.layout import StateLayout

PAPER_3DOF = ("theta1", "theta2", "theta3", "delta1", "delta2", "phi3")
PAPER_6DOF = ("theta1", "theta2", "theta3", "delta1", "delta2", "delta3", "phi1", "phi2", "phi3")


def test_the_paper_vehicles():
    lay = VehicleParams().description("3dof").layout
    assert lay.joint_names == PAPER_3DOF
    assert lay.joint_columns("tilt") == [3, 4] and lay.joint_columns("steer") == [5]
    assert lay.joint_states("tilt") == [18, 19] and lay.contact_sites == [2, 7, 12]
    assert (lay.nx, lay.nu, lay.nz) == (21, 3, 9)
    assert lay.actuated == ("theta1", "theta2", "phi3") and lay.passive == ("theta3", "delta1", "delta2")
    assert lay.passive_rates == slice(6, 9) and lay.n_rigid_closure == 12 and lay.n_distance_closure == 3
    lay6 = VehicleParams().description("6dof").layout
    assert lay6.joint_names == PAPER_6DOF
    assert lay6.joint_columns("tilt") == [3, 4, 5] and lay6.joint_columns("steer") == [6, 7, 8]
    assert (lay6.nx, lay6.nu, lay6.nz) == (24, 6, 9)


def test_a_custom_and_a_least_slip_layout():
    wheels = [Wheel([1.0, -0.5, 0.0], shape="disk", r2=0.3, axle="passive"),
              Wheel([-1.0, -0.5, 0.0], shape="disk", r2=0.3),
              Wheel([0.0, 1.0, 0.0], shape="disk", r2=0.3, spin="passive", steer="passive", trail=0.15)]
    lay = VehicleDescription(wheels, name="vla_caster").layout
    assert lay.joint_names == ("theta1", "theta2", "theta3", "phi3", "s1")
    assert lay.joint_columns("tilt") == [] and lay.joint_columns("axle") == [4]
    assert lay.state_names[:5] == ("u1", "v1", "ug1", "vg1", "psi1") and lay.state_names[15:] == lay.joint_names
    least = VehicleDescription([Wheel(w.mount, shape="disk", r2=0.3) for w in wheels[:2]]
                               + [Wheel([0.0, 1.0, 0.0], shape="disk", r2=0.3)], slip="least").layout
    assert least.nz == 6 + 0 + 3 and least.multipliers == slice(6, 9)


def test_the_layout_of_a_trajectory_file_is_read_back_from_the_joint_names():
    desc = VehicleParams().description("6dof")
    back = StateLayout.from_joint_names(3, desc.joint_names)
    for kind in ("spin", "tilt", "steer", "axle"):
        assert back.joint_columns(kind) == desc.layout.joint_columns(kind)
    with pytest.raises(ValueError, match="joint name 'delta4'"):
        StateLayout.from_joint_names(3, ("theta1", "delta4"))


@pytest.mark.compile
@pytest.mark.parametrize("kind", ["6dof", "custom"])
def test_the_sweep_row_takes_every_tilt_joint_and_only_those(kind):
    """The sweep's max_tilt is the largest |delta_i| over the vehicle's tilt joints, found by name
    (the old joints[:, 3:5] missed delta3 of the 6-DOF vehicle and took other joints of custom ones)."""
    if kind == "6dof":
        desc = VehicleParams().description("6dof")
        inputs = [0.5, 0.4, 0.45620718977236646, 0.0, 0.0, 0.0]
        start = {"phi3": math.atan2(1.5 * 0.1, 1.0 * 0.9)}
    else:  # joints theta1..3, delta3, phi3, s1: the old columns 3:5 were delta3 and the steering phi3
        wheels = [Wheel([1.0, 0.0, 0.0], r1=0.05, r2=0.25, axle="passive"), Wheel([-1.0, 0.0, 0.0], r1=0.05, r2=0.25),
                  Wheel([0.0, 1.5, 0.0], r1=0.05, r2=0.25, spin="passive", tilt="passive", steer="actuated")]
        desc = VehicleDescription(wheels, name="front_tilt")
        inputs = [0.5, 0.5, 0.05]
        start = {"delta3": 0.02}
    terrain = FlatTerrain()
    veh = Vehicle(terrain, desc)
    traj = VehicleSimulator(veh, inputs).simulate(veh.place(0.0, 0.0, math.pi / 2, **start), t_end=2.0, dt_out=0.05)
    assert traj.success
    names = [n for n in traj.joint_names if n.startswith("delta")]
    expected = max(float(np.max(np.abs(traj.signal(n)))) for n in names)
    row = trajectory_figures(traj)
    assert row["max_tilt"] == expected
    if kind == "custom":
        assert traj.joint_names == ("theta1", "theta2", "theta3", "delta3", "phi3", "s1") and names == ["delta3"]
        old = float(np.max(np.abs(traj.joints[:, 3:5])))
        assert old > expected  # the steering (0.1 rad at the end) is larger than the tilt: 3:5 was wrong
