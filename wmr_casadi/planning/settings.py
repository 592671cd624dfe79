"""What a plan must achieve and how it is transcribed: the goal, the limits, the planner's settings."""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional
from ..fields import Settings, setting


@dataclass
class Goal(Settings):
    """Where P must end."""

    LABEL = "goal"

    x: float = setting()
    """Goal x of P (m)."""
    y: float = setting()
    """Goal y of P (m)."""
    tolerance: float = setting(0.02, positive=True)
    """Largest horizontal distance of P from (x, y) at the end (m)."""
    heading: Optional[float] = setting(None)
    """Final heading (rad), or None for any."""
    heading_tolerance: float = setting(0.02, positive=True)
    """Largest heading error (rad) when a heading is given."""


@dataclass
class Limits(Settings):
    """Joint and actuator limits (all symmetric about zero)."""

    LABEL = "limits"

    tilt: float = setting(0.05, positive=True)
    """|delta_i| <= tilt (rad) for every tilt joint (delta1, delta2 on the 3-DOF vehicle)."""
    steering: float = setting(0.7, positive=True)
    """|phi_i| <= steering (rad) for every free steering joint (phi3 on the 3-DOF vehicle)."""
    wheel_rate: float = setting(2.0, positive=True)
    """|theta_i'| <= wheel_rate (rad/s) for every actuated wheel spin."""
    steering_rate: float = setting(0.5, positive=True)
    """|phi_i'| <= steering_rate (rad/s) for every actuated steering joint (and any other actuated
    joint that is not a wheel spin).  Every limit of this class can be overridden for one joint or
    input by its name (``Planner(joint_limits=...)``, ``[limits] delta1 = 0.02``)."""
    obstacle_margin: float = setting(0.0, minimum=0)
    """Least distance (m) between the platform footprint (the triangle of the wheel contacts) and
    every obstacle."""
    avoid_slope_above: Optional[float] = setting(None, positive=True)
    """Keep out of the ground steeper than this (``|grad h|``, dimensionless: 0.3 is 16.7 degrees):
    convex keep-out polygons made from the terrain
    (:func:`~wmr_casadi.planning.keepouts.keepouts_from_terrain`); None: no such keep-outs."""
    avoid_curvature_above: Optional[float] = setting(None, positive=True)
    """Keep out of the ground more concave than this (1/m; the wheel's ``1 / (r1 + r2)``: where it
    would touch the ground at a second point); None: no such keep-outs."""
    keepout_spacing: Optional[float] = setting(None, positive=True)
    """Sampling step (m) of the terrain keep-outs; None: a DEM's own grid, else 0.1 m."""
    keepout_overreach: Optional[float] = setting(None, positive=True)
    """How far (m) a keep-out polygon may reach past the flagged points; None: three grid steps."""
    keepout_max_polygons: int = setting(64, minimum=1)
    """Most terrain keep-out polygons (more is an error that says what to change)."""

    def keepout_settings(self) -> dict:
        """The keyword arguments of :func:`~wmr_casadi.planning.keepouts.keepouts_from_terrain` that
        these limits set."""
        return {k: getattr(self, k) for k in ("avoid_slope_above", "avoid_curvature_above", "keepout_spacing",
                                              "keepout_overreach", "keepout_max_polygons")}


@dataclass
class PlannerSettings(Settings):
    """Transcription and solver settings."""

    LABEL = "planner"

    intervals: Optional[int] = setting(None, minimum=2)
    """Number of collocation intervals N; None: chosen from the path's length and the smallest
    features of the surface planned on (:func:`~wmr_casadi.planning.surface.interval_count`)."""
    degree: int = setting(3, minimum=1, maximum=9)
    """Collocation degree d (Radau points)."""
    objective: str = setting("time", allowed=("time", "effort"))
    """'time' (free final time up to t_max) or 'effort' (fixed final time)."""
    t_max: float = setting(60.0, positive=True)
    """Largest final time (s); the fixed final time for 'effort'."""
    backoff: float = setting(0.1, minimum=0, below=1)
    """Fraction by which the plan tightens the tilt limit and the goal tolerance (and widens the
    obstacle margin), so that the re-simulation (which differs from the plan by the collocation
    error) stays inside."""
    smoothing: float = setting(1e-3, minimum=0)
    """Weight of the squared input changes (normalised by the limits) added to the objective."""
    check_points: int = setting(4, minimum=1)
    """Extra points per interval where the tilt limit is imposed on the collocation polynomial."""
    max_iter: int = setting(500, minimum=1)
    """IPOPT iteration limit."""
    refinements: int = setting(2, minimum=0)
    """Re-solves with tightened bounds when the re-simulation overshoots a limit between check points."""
    tol: float = setting(1e-8, positive=True)
    """IPOPT tolerance."""
    hessian: str = setting("exact", allowed=("exact", "limited-memory"))
    """'exact' or 'limited-memory' (IPOPT's hessian_approximation)."""
    print_level: int = setting(0, minimum=0, maximum=12)
    """IPOPT print level (0 = silent)."""
    threads: int = setting(min(2, os.cpu_count() or 1), minimum=1)
    """Threads that evaluate the interval blocks (residuals and their derivatives) in parallel."""
    jit: bool = setting(True)
    """Compile the interval blocks (residual, Jacobian, Hessian) to C and cache them on disk (spline
    terrains; :func:`~wmr_casadi.planning.collocation.compiled_interval`); the same numbers as CasADi's
    virtual machine, faster.  ``WMR_JIT=0`` or no compiler leaves them uncompiled."""
    mu_init: float = setting(1e-3, positive=True)
    """IPOPT's initial barrier parameter; the initial guess is a simulated, consistent motion, so a
    small value (IPOPT's default is 0.1) saves a third of the iterations."""
    linear_solver: str = setting("mumps", allowed=("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "spral"))
    """IPOPT's sparse linear solver.  Factorising the KKT matrix is most of a solve's time on these
    problems (about 200 Mflop per iteration at N = 50, degree 3).  MUMPS comes with CasADi; the HSL
    solvers (``ma*``) need the HSL library, which IPOPT loads at run time (see ``hsllib``); SPRAL
    comes with CasADi too but was five times slower than MUMPS on ``plan_bumps_tilt``."""
    hsllib: Optional[str] = setting(None)
    """Path (or name) of the HSL library for the ``ma*`` solvers; None: IPOPT's default,
    ``libhsl.so`` on the library search path."""
    plan_surface: str = setting("auto", allowed=("auto", "closing", "terrain"))
    """The surface the plan is made on (:mod:`wmr_casadi.planning.surface`): 'closing', the DEM as
    the wheel sees it (troughs narrower than the wheel bridged, so the collocated contact never
    jumps); 'terrain', the terrain itself; 'auto', the closing where the DEM is more concave than
    the closing ball, else the terrain.  The re-simulation that judges a plan always runs on the
    true terrain."""
    closing_margin: float = setting(1.0, positive=True, maximum=4.0)
    """The closing ball's radius is ``(1 + closing_margin)`` times the wheel's outer radius.  Above 0
    the surface never conforms to the wheel; the larger, the rounder the bridged troughs (along a
    bridging arc the contact moves ``R' / (R' - R)`` times as fast as the wheel, which short
    intervals must follow) and the higher the wheels ride over them."""
    terrain_parameters: bool = setting(False)
    """Make a DEM's spline coefficients parameters of the NLP, so that
    :meth:`~wmr_casadi.planning.planner.Planner.set_terrain` (a new map on the same grid) changes
    numbers only.  CasADi evaluates B-splines with parametric coefficients about 9x slower (the
    height jets then take most of each iteration), so off by default: ``set_terrain`` then rebuilds
    the NLP's graph from the cached compiled blocks instead."""
