"""Start points of the planner's NLP: a simulated straight drive, or a previous plan shifted in time.

:func:`initial_guess` drives the vehicle with every joint but the wheel spins held
(:func:`forward_inputs`); :func:`shifted_guess` and :func:`shifted_multipliers` move a plan being
executed (and its multipliers) by the time since its start, for a re-plan from the state of the
running vehicle (:func:`placement_of`).  Every guess is a vector ``V`` of a
:class:`~wmr_casadi.planning.transcription.Transcription`.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, InputTypeError, SimulationError, describe
from ..models.vehicle import Placement, Vehicle
from ..simulation.integrators import IntegratorOptions
from ..simulation.vehicle import VehicleSimulator
from .collocation import lagrange_weights
from .plan import Plan
from .settings import Goal

__all__ = ["forward_inputs", "initial_guess", "placement_of", "shifted_guess", "shifted_multipliers"]


def forward_inputs(vehicle: Vehicle, placement: Placement) -> np.ndarray:
    """The inputs that drive P forward at 1 m/s with every joint but the wheel spins held, on flat ground.

    The platform moves in its plane (P's forward speed 1, its sideways speed and yaw rate by least
    squares, so that no wheel with a held steering joint moves along its axle; a caster follows),
    every actuated spin rolls its wheel at its centre's forward speed over its outer radius, and
    every other actuated rate is zero.  On the 3-DOF vehicle with phi3 = 0: ``(1/rho, 1/rho, 0)``.

    Parameters
    ----------
    vehicle : Vehicle
    placement : Placement
        The joint values (steering angles, axle offsets) are read from ``placement.x0``.

    Returns
    -------
    ndarray, shape (nu,)
        Input rates per unit speed of P (rad/s per m/s).
    """
    desc, lay = vehicle.description, vehicle.layout
    val = desc.per_wheel(np.asarray(placement.x0)[lay.joint_slice])
    rows, rhs, forward = [], [], []
    for i, wh in enumerate(desc.wheels):
        phi, s_ax = float(val["steer"][i]), float(val["axle"][i])
        c = np.asarray(wh.mount, float) + np.array([s_ax, 0.0, 0.0]) + wh.trail * np.array([math.sin(phi), -math.cos(phi), 0.0])
        # centre velocity (vx - w c_y, 1 + w c_x) in the platform plane; the axle along (cos phi, sin phi)
        forward.append((c, phi))
        if wh.steer != "passive":
            rows.append([math.cos(phi), c[0] * math.sin(phi) - c[1] * math.cos(phi)])
            rhs.append(-math.sin(phi))
    vx, w = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0] if rows else (0.0, 0.0)
    kinds = {j[0]: (j[1], j[2]) for j in lay.joints}
    out = np.zeros(lay.nu)
    for k, name in enumerate(lay.actuated):
        kind, i = kinds[name]
        if kind == "spin":
            c, phi = forward[i]
            out[k] = (-(vx - w * c[1]) * math.sin(phi) + (1.0 + w * c[0]) * math.cos(phi)) / \
                desc.wheels[i].outer_radius
    return out


def initial_guess(transcription, goal: Goal, sim_options: IntegratorOptions, placement: Placement) -> np.ndarray:
    """A simulated drive with every joint but the wheel spins held (:func:`forward_inputs`; on the
    3-DOF vehicle with phi3 = 0, equal rear rates), at the top speed the rate limits allow (for
    'effort', the speed that covers the goal's distance in t_max), for the goal's distance.

    Parameters
    ----------
    transcription : Transcription
        The NLP (its vehicle, settings, N, d and rate limits).
    goal : Goal
        Local coordinates.
    sim_options : IntegratorOptions
        For the simulated drive.
    placement : Placement
        The start.

    Returns
    -------
    ndarray, shape (size of V,)
    """
    tr = transcription
    veh, s = tr.vehicle, tr.settings
    N, d = tr.N, tr.d
    dist = math.hypot(goal.x - placement.platform_p[0], goal.y - placement.platform_p[1])
    per_speed = forward_inputs(veh, placement)
    rates = np.array(tr.rate_limits())
    moving = np.abs(per_speed) > 1e-12
    speed = float(np.min(rates[moving] / np.abs(per_speed[moving]))) if moving.any() else 0.0
    T = s.t_max if s.objective == "effort" else min(max(dist / max(speed, 1e-300), 0.1), s.t_max)
    if s.objective == "effort":
        speed = min(speed, dist / T)
    times = np.unique(np.concatenate([np.linspace(0, T, N + 1)[:, None] + T / N * tr.tau[None, :]]).ravel())
    times = times[times <= T + 1e-12]
    u_straight = list(speed * per_speed)
    sim = VehicleSimulator(veh, u_straight, sim_options)
    try:  # a drive that stops early gives its samples up to the stop; later nodes hold the last one
        traj = sim.simulate(placement, times=times)
        xs = np.c_[traj.contact_coords.reshape(len(traj.t), veh.layout.n_contact), traj.joints]
    except SimulationError:  # it cannot start: every node holds the placement
        xs = placement.x0[None, :]
    def at(tq):
        k = min(int(np.searchsorted(times, tq - 1e-12)), len(xs) - 1)
        return xs[k]
    X = np.stack([at(T * k / N) for k in range(N + 1)], 1)
    XC = np.stack([at(T * (k + tr.tau[j]) / N) for k in range(N) for j in range(1, d + 1)], 1)
    return _guess(tr, T, X, XC, np.tile(np.array(u_straight)[:, None], (1, N + 1)))


def _guess(tr, T: float, X: np.ndarray, XC: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``V`` from the final time, the node states ``X`` (nx, N+1), the collocation states ``XC``
    (nx, N d) and the node inputs ``U`` (nu, N+1): the algebraic states solve the velocity
    equations at the collocation points (inputs linear between the nodes), the multipliers are zero."""
    veh, N, d = tr.vehicle, tr.N, tr.d
    tau = np.tile(tr.tau[1:], N)
    k = np.repeat(np.arange(N), d)
    UC = U[:, k] + (U[:, k + 1] - U[:, k]) * tau
    A, b = veh.velocity_system.map(N * d)(XC, UC)
    A = np.array(A).reshape(veh.nz, N * d, veh.nz).transpose(1, 0, 2)
    ZC = np.linalg.solve(A, np.array(b).T[..., None])[..., 0].T
    return tr.pack({"T": [T], "X": X, "XC": XC, "ZC": ZC, "U": U,
                    "MU": np.zeros((veh.layout.n_rigid_closure, N)), "S": _separating_lines(tr, X)})


def _separating_lines(tr, X: np.ndarray) -> np.ndarray:
    """A separating line ``(a_x, a_y, b)`` (|a| = 1) of each obstacle in each interval, shape (3 n_obs, N):
    across the direction from the contacts' centroid at the interval's first node to the obstacle's
    centre, half-way between the two."""
    lay, N = tr.vehicle.layout, tr.N
    out = np.zeros((3 * len(tr.obstacles), N))
    for k in range(N):
        q = np.stack([X[lay.ground_point(i), k] for i in range(lay.n_wheels)])     # (W, 2)
        for j, o in enumerate(tr.obstacles):
            pts = np.array([o.center]) if o.vertices is None else np.asarray(o.vertices)
            a = pts.mean(0) - q.mean(0)
            a = a / max(np.linalg.norm(a), 1e-12)
            near = np.min(pts @ a) - (o.radius or 0.0)
            out[3 * j:3 * j + 3, k] = [a[0], a[1], 0.5 * (np.max(q @ a) + near)]
    return out


def placement_of(vehicle: Vehicle, state) -> Placement:
    """The :class:`Placement` of a full state ``x`` (nx,) of a running vehicle (contact coordinates,
    then the joints: ``np.r_[traj.contact_coords[k].ravel(), traj.joints[k]]``), its platform pose
    from the vehicle's outputs and ``residual`` its largest closure residual.

    Parameters
    ----------
    vehicle : Vehicle
    state : array_like, shape (nx,)

    Returns
    -------
    Placement

    Raises
    ------
    InputError
        If ``state`` is not ``nx`` finite numbers.
    """
    veh = vehicle
    try:
        x = np.asarray(state, float).ravel()
    except (TypeError, ValueError):  # not numbers at all: a Trajectory, strings
        raise InputTypeError(f"replan: `state` must be {veh.nx} finite numbers (the state "
                             f"{veh.layout.state_names[0]}, ..., {veh.layout.state_names[-1]}), got "
                             f"{describe(state)}") from None
    if x.shape != (veh.nx,) or not np.all(np.isfinite(x)):
        raise InputError(f"replan: `state` must be {veh.nx} finite numbers (the state {veh.layout.state_names[0]}, "
                         f"..., {veh.layout.state_names[-1]}), got shape {x.shape}")
    o = veh.outputs(x)
    return Placement(x, np.zeros(veh.nz), np.array(o[4]), np.array(o[5]).ravel(),
                     float(np.max(np.abs(np.array(o[6])))))


def shifted_guess(transcription, previous: Plan, t: float, state=None, align: bool = False) -> np.ndarray:
    """``V`` from ``previous`` shifted by ``t`` (s): the remaining ``T - t`` of it on the transcription's N
    intervals, its states from its collocation polynomials, its inputs linear between its nodes;
    the first node at ``state`` (nx,) when given.

    Parameters
    ----------
    transcription : Transcription
    previous : Plan
        A plan of this transcription (same N and d).
    t : float
        Time since the start of ``previous`` (s).
    state : array_like, shape (nx,), optional
    align : bool
        Move every state of the guess by the difference between ``state`` and the shifted plan's first
        node: a start re-placed on a surrogate surface has its wheel spins at zero and its contacts
        where the surface puts them, and the rest of the guess must follow it.

    Returns
    -------
    ndarray, shape (size of V,)

    Raises
    ------
    InputError
        If ``previous`` is not a plan of this transcription.
    """
    tr = transcription
    N, d = tr.N, tr.d
    x = previous.warm_start.get("x")
    if x is None or len(x) != tr.variables.size:
        raise InputError(f"replan: `previous` must be a plan of this planner (N = {N}, degree {d})")
    parts = tr.unpack(np.asarray(x))
    Tp = float(parts["T"][0, 0])
    Tn = max(Tp - t, 0.05 * Tp, 1e-2)
    hp = Tp / N

    def states_at(times):
        # a node's state is the node variable (the polynomial's end differs from it by the closure
        # projection), so the interval of a time starts at or just before it
        out = []
        for s in np.clip(times, 0.0, Tp):
            i = int(s / hp + 1e-9)
            if i >= N:
                out.append(parts["X"][:, N])
                continue
            Y = np.c_[parts["X"][:, i], parts["XC"][:, i * d:(i + 1) * d]]
            out.append(Y @ lagrange_weights(tr.tau, [max(s - i * hp, 0.0) / hp])[:, 0])
        return np.stack(out, 1)

    nodes = t + Tn * np.arange(N + 1) / N
    colloc = t + Tn * (np.arange(N)[:, None] + tr.tau[None, 1:]).ravel() / N
    X, XC = states_at(nodes), states_at(colloc)
    if state is not None:
        state = np.asarray(state, float).ravel()
        if align:
            offset = (state - X[:, 0])[:, None]
            X, XC = X + offset, XC + offset
        X[:, 0] = state
    U = np.stack([np.interp(nodes, previous.t, previous.inputs[:, k]) for k in range(tr.vehicle.nu)])
    return _guess(tr, Tn, X, XC, U)


def shifted_multipliers(transcription, previous: Plan, t: float, T_new: float) -> tuple[np.ndarray, np.ndarray]:
    """``lam_g`` and ``lam_x`` of ``previous`` moved with its time shift: each new interval (node)
    takes the multipliers of the previous interval (node) where it starts, in time.

    Parameters
    ----------
    transcription : Transcription
    previous : Plan
        A plan of this transcription.
    t : float
        Time since the start of ``previous`` (s).
    T_new : float
        The new plan's final time (s), as in its guess.

    Returns
    -------
    lam_g : ndarray, shape (nG,)
    lam_x : ndarray, shape (size of V,)
    """
    tr = transcription
    N, nc = tr.N, tr.interval.n_residuals
    Tp = float(previous.final_time)
    node = np.minimum(np.rint((t + T_new * np.arange(N + 1) / N) / Tp * N).astype(int), N)
    interval = np.minimum(((t + T_new * np.arange(N) / N) / Tp * N + 1e-9).astype(int), N - 1)
    lam_g = np.asarray(previous.warm_start["lam_g"])
    lam_g = np.concatenate([lam_g[:N * nc].reshape(N, nc)[interval].ravel(), lam_g[N * nc:]])
    lx = tr.unpack(np.asarray(previous.warm_start["lam_x"]))
    d = tr.d
    cols = (interval[:, None] * d + np.arange(d)[None, :]).ravel()
    moved = {"T": lx["T"], "X": lx["X"][:, node], "XC": lx["XC"][:, cols], "ZC": lx["ZC"][:, cols],
             "U": lx["U"][:, node], "MU": lx["MU"][:, interval], "S": lx["S"][:, interval]}
    return lam_g, tr.pack(moved)
