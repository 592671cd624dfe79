"""Contact transfer (issue 12): a wheel that meets the ground at a second point rolls on from there.

The references are computed here with numpy, without the model: in a vertical plane an upright
wheel of radius R = r1 + r2 rolling straight on a profile h(y) has its centre on the upper
envelope c(y) = max_s h(s) + sqrt(R^2 - (y - s)^2), with a kink where the maximiser s jumps
(physics-notes section 6); the transfers must happen at those kinks.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from helpers import DEFAULT, n_steps, slip_away_from_transfers
from wmr_casadi.geometry.surfaces import Torus
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.simulation.events import EventSettings
from wmr_casadi.simulation.wheel import WheelSimulator

R1, R2 = 0.05, 0.25
R = R1 + R2

# profiles h(y) as (casadi expression builder, numpy h, h', h'')
A_BUMP, W_BUMP, Y_BUMP = 0.04, 0.05, 0.6
D_TROUGH, W_TROUGH, Y_TROUGH = 0.05, 0.06, 0.6
A_STEP, W_STEP, Y_STEP = 0.05, 0.01, 0.6


def _gauss(amp, w, y0):
    def h(y, d=0):
        s = (y - y0) / w
        e = amp * np.exp(-s * s)
        return (e, e * (-2 * s / w), e * (4 * s * s - 2) / w ** 2)[d]
    return h, (lambda x, y: amp * ca.exp(-((y - y0) / w) ** 2))


def _step(amp, w, y0):
    def h(y, d=0):
        th = np.tanh((y - y0) / w)
        sech2 = 1 - th * th
        return (0.5 * amp * (1 + th), 0.5 * amp * sech2 / w, -amp * sech2 * th / w ** 2)[d]
    return h, (lambda x, y: 0.5 * amp * (1 + ca.tanh((y - y0) / w)))


PROFILES = {"bump": _gauss(A_BUMP, W_BUMP, Y_BUMP), "trough": _gauss(-D_TROUGH, W_TROUGH, Y_TROUGH),
            "step": _step(A_STEP, W_STEP, Y_STEP)}


def branch_maxima(h, y):
    """Local maxima ``s`` of f(s) = h(s) + sqrt(R^2 - (y - s)^2) for one ``y``: dense search, then Newton."""
    s = np.linspace(y - R * (1 - 1e-9), y + R * (1 - 1e-9), 6001)
    f = h(s) + np.sqrt(R * R - (y - s) ** 2)
    idx = np.nonzero((f[1:-1] >= f[:-2]) & (f[1:-1] >= f[2:]))[0] + 1
    out = []
    for k in idx:
        sk = s[k]
        for _ in range(30):   # Newton on f'(s) = 0
            d = y - sk
            q = np.sqrt(R * R - d * d)
            f1 = h(sk, 1) + d / q
            f2 = h(sk, 2) - R * R / q ** 3
            sk -= f1 / f2
        out.append((h(sk) + np.sqrt(R * R - (y - sk) ** 2), sk))
    return out


def envelope(h, y):
    """``(c(y), s*(y))``: the centre height and the touching ground point."""
    return max(branch_maxima(h, y))


def kinks(h, y0, y1):
    """The envelope's kinks in (y0, y1): ``(y_k, s_before, s_after, slope jump, ds_before/dy, ds_after/dy)``,
    ``before``/``after`` in the order of increasing y."""
    ys = np.linspace(y0, y1, 601)
    ss = np.array([envelope(h, y)[1] for y in ys])
    out = []
    for j in np.nonzero(np.abs(np.diff(ss)) > 0.01)[0]:
        a, b = ys[j], ys[j + 1]
        sa, sb = ss[j], ss[j + 1]

        def gap(y):
            br = branch_maxima(h, y)
            fa = max(br, key=lambda m: -abs(m[1] - sa))[0]
            fb = max(br, key=lambda m: -abs(m[1] - sb))[0]
            return fb - fa

        for _ in range(60):
            m = 0.5 * (a + b)
            if gap(m) < 0:
                a = m
            else:
                b = m
        yk = 0.5 * (a + b)
        br = branch_maxima(h, yk)
        s_a = min(br, key=lambda m: abs(m[1] - sa))[1]
        s_b = min(br, key=lambda m: abs(m[1] - sb))[1]

        def slope(s):   # dc/dy on a branch (envelope theorem) and ds/dy = -f_sy / f_ss
            d = yk - s
            q = np.sqrt(R * R - d * d)
            return -d / q, -(R * R / q ** 3) / (h(s, 2) - R * R / q ** 3)
        (ca_, dsa), (cb_, dsb) = slope(s_a), slope(s_b)
        out.append((yk, s_a, s_b, abs(cb_ - ca_), dsa, dsb))
    return out


def _wheel(profile: str, backwards: bool = False):
    h, expr = PROFILES[profile]
    sim = WheelSimulator(Torus(R1, R2), ExpressionTerrain(expr), [-1.0 if backwards else 1.0, 0.0, 0.0])
    y_start = 1.2 if backwards else 0.0
    q0 = (np.pi / 2, 3 * np.pi / 2, 0.0, y_start, -np.pi)
    return h, sim, sim.simulate(q0, t_end=4.0, dt_out=0.01)


@pytest.mark.parametrize("profile,backwards", [("bump", False), ("trough", False), ("step", False),
                                               ("bump", True)])
def test_upright_wheel_follows_the_upper_envelope(profile, backwards):
    h, sim, traj = _wheel(profile, backwards)
    assert traj.success, traj.message
    yc, zc = traj.wheel_center[:, 0, 1], traj.wheel_center[:, 0, 2]
    ref = np.array([envelope(h, y)[0] for y in yc])
    ev = traj.contact_events
    # global error: at most one tolerance unit (atol + rtol max|q|) a step, and each transfer puts the
    # new contact within 10 clearance_tol of the terrain (what the event loop accepts)
    unit = DEFAULT.atol + DEFAULT.rtol * float(np.max(np.abs(traj.contact_coords)))
    tol = n_steps(traj) * unit + len(ev) * 10 * sim.events.clearance_tol
    err = np.max(np.abs(zc - ref))
    assert err <= tol, f"centre height off the envelope by {err:.3g} m, tolerance {tol:.3g} m"
    assert np.max(np.abs(traj.wheel_center[:, 0, 0])) <= tol        # it rolls straight, upright
    ks = kinks(h, min(yc), max(yc))
    assert len(ev) == len(ks) >= 1
    if backwards:
        ks = [(yk, sb, sa, jump, dsb, dsa) for (yk, sa, sb, jump, dsa, dsb) in reversed(ks)]
    for row, (yk, s_old, s_new, jump, ds_old, ds_new) in zip(ev, ks):
        assert row[1] == 0
        # a clearance error e at the transfer moves it along y by e / (jump in dc/dy)
        dy = 2 * tol / jump
        # the transfer time lies between the samples on either side of the kink
        k = int(np.searchsorted(traj.t, row[0]))
        assert (yc[k - 1] - yk) * (yc[k] - yk) <= 0
        # row: t, wheel, old (x, y, z), new (x, y, z); the ground points on x = 0, at the kink's two maximisers
        assert abs(row[2]) <= tol and abs(row[5]) <= tol
        assert abs(row[3] - s_old) <= dy * max(1.0, abs(ds_old)), (row[3], s_old)
        assert abs(row[6] - s_new) <= dy * max(1.0, abs(ds_new)), (row[6], s_new)
        assert abs(row[4] - h(row[3])) <= tol and abs(row[7] - h(row[6])) <= tol
    # slip-free to the audit's resolution: where the samples cannot resolve the motion (the wheel
    # pivoting over the step's sharp top edge), the slip seen is within the audit's own error estimate
    a = traj.audit()
    ok = a.resolved_mask[:, 0]
    assert ok.mean() > 0.95
    assert np.max(a.relative_slip[ok, 0]) <= 1e-6
    assert np.all(a.slip_speed[~ok, 0] <= a.fd_error[~ok, 0] + 1e-6 * a.centre_speed[~ok, 0])


def test_events_off_keeps_one_contact_and_stops_at_the_swallowtail():
    """Without the search the contact runs into the swallowtail's cusp: a singular contact, named."""
    h, expr = PROFILES["bump"]
    sim = WheelSimulator(Torus(R1, R2), ExpressionTerrain(expr), [1.0, 0.0, 0.0])
    sim.events = EventSettings(enabled=False)
    traj = sim.simulate((np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi), t_end=4.0, dt_out=0.01)
    assert not traj.success and traj.status == "singular_contact"
    # it ran past the kink: the first transfer would have come earlier
    yk = kinks(h, 0.0, 1.2)[0][0]
    assert traj.wheel_center[-1, 0, 1] > yk
    # the stop says where and why: the ground's concave curvature along the path against the wheel's 1/R
    # (printed to 3 digits); the curvature of the profile from numpy: h'' / (1 + h'^2)^(3/2)
    msg = traj.message
    assert "more curved than the wheel" in msg
    xy = msg.split("the ground at (x, y) = (")[1].split(")")[0]
    yg = float(xy.split(",")[1])
    kappa_t = float(msg.rsplit("concave curvature ", 1)[1].split(" ")[0])
    kappa_w = float(msg.split("against the wheel's ")[1].split(" ")[0])

    def half_unit(v, digits):   # half a unit of the last printed digit
        return 0.5 * 10.0 ** (math.floor(math.log10(abs(v))) - digits + 1)
    assert abs(kappa_w - 1 / R) <= half_unit(kappa_w, 3)
    ys = np.linspace(yg - half_unit(yg, 4), yg + half_unit(yg, 4), 101)
    exact = h(ys, 2) / (1 + h(ys, 1) ** 2) ** 1.5
    assert exact.min() - half_unit(kappa_t, 3) <= kappa_t <= exact.max() + half_unit(kappa_t, 3), (kappa_t, exact)


# ----------------------------------------------------------------------------------------------
# the vehicle on generated ground: no point of any torus below the terrain, none floating
# ----------------------------------------------------------------------------------------------

def _drive(terrain, t_end, dt, rates=(1.0, 1.0, 0.0), y=0.5, kind="3dof"):
    from wmr_casadi import Vehicle, VehicleParams, VehicleSimulator
    veh = Vehicle(terrain, VehicleParams().description(kind))
    placement = veh.place(x=0.0, y=y, heading=math.pi / 2)
    inputs = list(rates) if kind == "3dof" else [rates[0], rates[1], rates[1], 0.0, 0.0, 0.0]
    sim = VehicleSimulator(veh, inputs)
    return sim.simulate(placement, t_end=t_end, dt_out=dt)


def _rocky(rocks=150, seed=1):
    from wmr_casadi import DEMTerrain
    from wmr_casadi.grids.generate import add_rocks
    from wmr_casadi.grids.splines import regular_axis
    x, y = regular_axis(-1.6, 1.6, 0.01), regular_axis(-0.6, 8.2, 0.01)
    z = add_rocks(x, y, np.zeros((len(x), len(y))), rocks, seed=seed, keep_clear=((-1.6, 1.6), (-0.6, 1.9)))
    # biquintic: on a bicubic DEM the motion's third derivative jumps at every knot (1 cm apart here),
    # and the audit's 5-point stencils then see about 1e-6 of relative slip that is not there
    return DEMTerrain(x, y, z, degree=5)


def _ground_checks(traj, terrain):
    from wmr_casadi.results.audit import clearance_check
    cc = clearance_check(traj.t, traj.wheel_R, traj.wheel_center, traj.r1, traj.r2, terrain, spacing=0.005)
    assert cc.max_penetration <= 1e-6, f"a torus is {cc.max_penetration:.3g} m inside the ground"
    assert cc.max_gap <= 1e-6, f"a wheel floats {cc.max_gap:.3g} m above the ground"
    slip, share = slip_away_from_transfers(traj)
    assert slip <= 1.0 and share > 0.5, (slip, share)


@pytest.mark.slow
@pytest.mark.compile
def test_vehicle_on_a_rocky_field_climbs_stones_and_comes_down():
    terrain = _rocky()
    traj = _drive(terrain, 20.0, 0.02)
    assert traj.success, traj.message
    ev = traj.contact_events
    up = (np.abs(ev[:, 4]) <= 1e-6) & (ev[:, 7] > 0.01)      # from the flat ground onto a stone
    down = (ev[:, 4] > 0.01) & (np.abs(ev[:, 7]) <= 1e-6)    # from a stone back to the ground
    assert up.sum() >= 3 and down.sum() >= 3
    assert set(ev[:, 1].astype(int)) == {0, 1, 2}              # every wheel met stones
    _ground_checks(traj, terrain)


@pytest.mark.slow
@pytest.mark.compile
def test_vehicle_on_a_rough_field():
    from wmr_casadi import DEMTerrain
    from wmr_casadi.grids.generate import generate_terrain
    terrain = DEMTerrain(*generate_terrain((-1.6, 1.6, -0.6, 8.2), 0.05, 0.035, 0.3, seed=3), degree=5)
    traj = _drive(terrain, 20.0, 0.02)
    assert traj.success, traj.message
    assert len(traj.contact_events) >= 1
    _ground_checks(traj, terrain)


def _one_stone():
    """Flat ground with one stone 5 cm high, 8 cm wide, in wheel 1's track (x = 1) at y = 1.2."""
    from wmr_casadi import DEMTerrain
    from wmr_casadi.grids.splines import regular_axis
    x, y = regular_axis(-1.6, 1.6, 0.01), regular_axis(-0.6, 3.6, 0.01)
    r2 = ((x[:, None] - 1.0) ** 2 + (y[None, :] - 1.2) ** 2) * (2 / 0.08) ** 2
    return DEMTerrain(x, y, 0.05 * np.clip(1 - r2, 0, None) ** 3, degree=5)


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("backwards", [False, True])
def test_wheel_climbs_a_stone_and_comes_down_either_way(backwards):
    terrain = _one_stone()
    rates = (-1.0, -1.0, 0.0) if backwards else (1.0, 1.0, 0.0)
    traj = _drive(terrain, 7.0, 0.01, rates, y=2.4 if backwards else 0.2)
    assert traj.success, traj.message
    ev = traj.contact_events
    assert len(ev) == 2 and np.all(ev[:, 1] == 0)                  # wheel 1 only
    assert abs(ev[0, 4]) <= 1e-6 and ev[0, 7] > 0.01                # onto the stone
    assert ev[1, 4] > 0.01 and abs(ev[1, 7]) <= 1e-6                # and back down
    # the stone is met on the side the wheel comes from
    sign = -1 if backwards else 1
    assert sign * (1.2 - ev[0, 6]) > 0 and sign * (ev[1, 3] - 1.2) > 0
    _ground_checks(traj, terrain)


@pytest.mark.slow
def test_a_wheel_turning_on_the_spot_into_a_stone_is_wedged():
    """Spinning about the ground normal, the wheel's flank sweeps into a stone: rolling on the stone would
    push the first point into the ground.  The stop names the wheel, the time and both points; the time
    is where the turning torus first touches the stone, found here by a dense search over the angle."""
    from wmr_casadi.results.audit import clearance_check
    sx, sy, A, w = 0.1, 0.11, 0.06, 0.1
    expr = lambda x, y: A * ca.fmax(0, 1 - ((x - sx) ** 2 + (y - sy) ** 2) * (2 / w) ** 2) ** 3  # noqa: E731
    terrain = ExpressionTerrain(expr)
    sim = WheelSimulator(Torus(R1, R2), terrain, [0.0, 0.0, 1.0])
    traj = sim.simulate((np.pi / 2, 3 * np.pi / 2, 0.0, 0.0, -np.pi), t_end=3.0, dt_out=0.01)
    assert not traj.success and traj.status == "wedged"
    assert "wheel 1 is wedged at t = " in traj.message and "(0.0000, 0.0000, 0.0000)" in traj.message
    t_wedge = float(traj.message.split("t = ")[1].split(" s")[0])
    # the wheel turns about the vertical through the origin at 1 rad/s, clockwise seen from above (about
    # the wheel's contact normal, which points down): its pose after time th is Rz(-th) R0
    R0, c0 = traj.wheel_R[0, 0], traj.wheel_center[0, 0]

    def gap(th):
        Rz = np.array([[np.cos(th), np.sin(th), 0], [-np.sin(th), np.cos(th), 0], [0, 0, 1]])
        cc = clearance_check([0.0], (Rz @ R0)[None, None], c0[None, None], R1, R2, terrain, spacing=0.002)
        return float(np.min(cc.clearance))   # the ground contact itself gives 0: the stone makes it negative

    lo, hi = 0.0, 1.0
    assert gap(lo) > -1e-9 and gap(hi) < -1e-3
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > -1e-9 else (lo, mid)
    # the check's own resolution: 1e-9 m of clearance at the rate the flank closes (about 0.09 m/s)
    assert abs(t_wedge - hi) <= 1e-6 + 1e-9 / 0.05 + 1e-6
    assert len(traj.t) == int(t_wedge / 0.01) + 1          # the samples up to the wedge are kept


@pytest.mark.slow
@pytest.mark.compile
def test_the_6dof_vehicle_transfers_too():
    """The same loop serves every description: the 6-DOF vehicle (all wheels steered and tilted) on a
    curve, with a stone on wheel 1's path (where its centre is at 6 s on flat ground)."""
    from wmr_casadi import DEMTerrain, Vehicle, VehicleParams, VehicleSimulator
    from wmr_casadi.grids.splines import regular_axis
    x, y = regular_axis(-2.6, 1.6, 0.01), regular_axis(-0.6, 3.6, 0.01)
    r2 = ((x[:, None] - 0.96) ** 2 + (y[None, :] - 0.90) ** 2) * (2 / 0.08) ** 2
    terrain = DEMTerrain(x, y, 0.05 * np.clip(1 - r2, 0, None) ** 3, degree=5)
    veh = Vehicle(terrain, VehicleParams().description("6dof"))
    placement = veh.place(x=0.0, y=0.5, heading=math.pi / 2, phi3=0.16514867741462685)
    traj = VehicleSimulator(veh, [0.5, 0.4, 0.45620718977236646, 0.0, 0.0, 0.0]).simulate(
        placement, t_end=8.0, dt_out=0.01)
    assert traj.success, traj.message
    ev = traj.contact_events
    assert len(ev) == 2 and np.all(ev[:, 1] == 0)
    assert abs(ev[0, 4]) <= 1e-6 and ev[0, 7] > 0.01 and ev[1, 4] > 0.01 and abs(ev[1, 7]) <= 1e-6
    _ground_checks(traj, terrain)


@pytest.mark.slow
def test_contact_events_round_trip_through_trajectory_npz(tmp_path):
    from wmr_casadi import Trajectory
    _, _, traj = _wheel("bump")
    back = Trajectory.from_npz(traj.to_npz(tmp_path / "trajectory.npz"))
    assert back.contact_events.shape == (2, 8)
    assert np.array_equal(back.contact_events, traj.contact_events)
    assert set(traj.contact_events[:, 0]) <= set(back.breakpoints)
    assert "contact transfers: 2 (wheel 1 2)" in traj.summary()


@pytest.mark.subprocess
def test_terrain_generate_adds_seeded_stones(tmp_path):
    from helpers import run_cli
    args = ["terrain", "generate", "--extent", "0", "2", "0", "2", "--spacing", "0.01", "--roughness", "0",
            "--correlation", "0.5", "--rocks", "5", "--rock-height", "0.03", "0.09", "--rock-width", "0.05", "0.1",
            "--seed", "2"]
    runs = [run_cli(*args, "--out", str(tmp_path / f"r{k}.npz")) for k in range(2)]
    assert all(p.returncode == 0 for p in runs), runs[0].stderr
    z, zb = (np.load(tmp_path / f"r{k}.npz")["z"] for k in range(2))
    assert np.array_equal(z, zb)                      # seeded
    # five stones on flat ground: nothing below it, nothing higher than five stacked, the highest at least
    # one stone's smallest height (a stone's peak lies on the grid to within half a spacing: (1 - r^2)^3)
    assert z.min() == 0.0 and 0.03 * (1 - (0.005 * 2 / 0.05) ** 2) ** 3 <= z.max() <= 5 * 0.09
    # the area they cover: at most five of the widest, at least a quarter of one of the narrowest (a stone
    # centred at a corner of the field)
    area = np.mean(z > 0) * 4.0
    assert math.pi * 0.025 ** 2 / 4 <= area <= 5 * math.pi * 0.05 ** 2


@pytest.mark.slow
@pytest.mark.compile
def test_a_wheel_placed_into_a_stone_is_refused_at_the_start():
    """Newton alone makes each wheel touch at its contact; a stone 5 cm ahead of wheel 1's contact then
    reaches into its torus (the torus is 4 mm above the ground there), and a run from there cannot start.
    The placement itself rests wheel 1 on the stone instead: its contact moves onto the stone's flank."""
    from wmr_casadi import DEMTerrain, Vehicle, VehicleSimulator
    from wmr_casadi.errors import SimulationError
    from wmr_casadi.grids.splines import regular_axis
    x, y = regular_axis(-1.6, 1.6, 0.01), regular_axis(-0.6, 2.6, 0.01)
    r2 = ((x[:, None] - 1.0) ** 2 + (y[None, :] - 0.05) ** 2) * (2 / 0.08) ** 2
    terrain = DEMTerrain(x, y, 0.05 * np.clip(1 - r2, 0, None) ** 3, degree=5)   # the stone ends at y = 0.01
    newton_only = Vehicle(terrain)
    newton_only._rest_on_highest = lambda rf, sol: sol       # the placement equations alone
    placement = newton_only.place(x=0.0, y=0.5, heading=math.pi / 2)
    assert abs(placement.x0[3]) < 0.01                   # wheel 1 touches the ground near y = 0, behind the stone
    with pytest.raises(SimulationError, match="wheel 1 is inside the ground at the start") as err:
        VehicleSimulator(newton_only, [1.0, 1.0, 0.0]).simulate(placement, t_end=1.0)
    assert err.value.cause == "placement"
    veh = Vehicle(terrain)
    placement = veh.place(x=0.0, y=0.5, heading=math.pi / 2)
    assert 0.01 < placement.x0[3] < 0.05 and abs(placement.x0[2] - 1.0) < 0.04     # on the stone's near flank
    traj = VehicleSimulator(veh, [1.0, 1.0, 0.0]).simulate(placement, t_end=0.2, dt_out=0.01)
    assert traj.success, traj.message
    _at_rest(traj, terrain)


def _at_rest(traj, terrain):
    """At the first sample no torus point is below the ground and no wheel floats (the dense check)."""
    from wmr_casadi.results.audit import clearance_check
    cc = clearance_check(traj.t[:1], traj.wheel_R[:1], traj.wheel_center[:1], traj.r1, traj.r2, terrain,
                         spacing=0.005)
    assert cc.max_penetration <= 1e-6 and cc.max_gap <= 1e-6, (cc.max_penetration, cc.max_gap)


@pytest.mark.compile
def test_placement_on_rough_ground_rests_each_wheel_on_the_highest_point():
    """On a generated rough field (RMS 5 cm, correlation 0.15 m: hollows more curved than the wheels) the
    placement equations alone put wheel 2 at a point whose clearance is not a minimum (K1 + K* not
    positive: a run cannot start there); the placement moves that contact to the lowest point of the
    torus and solves again, and then every wheel rests on the ground at one point."""
    from wmr_casadi import DEMTerrain, Vehicle, VehicleSimulator
    from wmr_casadi.errors import SimulationError
    from wmr_casadi.grids.generate import generate_terrain
    terrain = DEMTerrain(*generate_terrain((-1.6, 1.6, -0.8, 1.8), 0.05, 0.05, 0.15, seed=4))
    newton_only = Vehicle(terrain)
    newton_only._rest_on_highest = lambda rf, sol: sol
    with pytest.raises(SimulationError, match="wheel 2"):
        VehicleSimulator(newton_only, [1.0, 1.0, 0.0]).simulate(newton_only.place(0.0, 0.5, math.pi / 2), t_end=0.1)
    veh = Vehicle(terrain)
    traj = VehicleSimulator(veh, [1.0, 1.0, 0.0]).simulate(veh.place(0.0, 0.5, math.pi / 2), t_end=0.1,
                                                           dt_out=0.01)
    assert len(traj.t) >= 2
    _at_rest(traj, terrain)


def test_an_interrupt_after_a_transfer_keeps_the_whole_run_so_far(monkeypatch):
    """Ctrl-C in a piece after a transfer: the partial trajectory holds every sample before it (not only
    the interrupted piece's) on the output grid, and the transfer that happened."""
    from wmr_casadi.interrupts import Interrupted
    from wmr_casadi.simulation import events as events_mod
    h, sim, full = _wheel("bump")
    t_first = float(full.contact_events[0, 0])
    real = events_mod.run_grid

    def interrupting(dae, x0, z0, grid, *args, **kw):
        run = real(dae, x0, z0, grid, *args, **kw)
        if grid[0] > t_first + 0.05 and len(run.t) > 3:   # a piece well after the first transfer
            run.t, run.x, run.z = run.t[:3], run.x[:3], run.z[:3]
            raise Interrupted(partial=run)
        return run

    monkeypatch.setattr(events_mod, "run_grid", interrupting)
    with pytest.raises(Interrupted) as err:
        sim.simulate(full.contact_coords[0, 0], t_end=4.0, dt_out=0.01)
    part = err.value.partial
    assert part is not None and part.status == "interrupted"
    n = len(part.t)
    assert full.t[n - 1] > t_first and n < len(full.t)
    np.testing.assert_array_equal(part.t, full.t[:n])     # the output grid, from the start
    # the samples are those of the uninterrupted run (same pieces up to there)
    np.testing.assert_allclose(part.wheel_center, full.wheel_center[:n], rtol=0, atol=1e-9)
    assert len(part.contact_events) >= 1 and part.contact_events[0, 0] == pytest.approx(t_first, abs=1e-12)
    assert t_first in part.breakpoints
