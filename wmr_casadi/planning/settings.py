"""What a plan must achieve and how it is transcribed: the goal, the limits, the planner's settings."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional
from ..errors import InputError


@dataclass
class Goal:
    """Where P must end."""

    x: float
    """Goal x of P (m)."""
    y: float
    """Goal y of P (m)."""
    tolerance: float = 0.02
    """Largest horizontal distance of P from (x, y) at the end (m)."""
    heading: Optional[float] = None
    """Final heading (rad), or None for any."""
    heading_tolerance: float = 0.02
    """Largest heading error (rad) when a heading is given."""


@dataclass
class Limits:
    """Joint and actuator limits (all symmetric about zero)."""

    tilt: float = 0.05
    """|delta_i| <= tilt (rad) for every tilt joint (delta1, delta2 on the 3-DOF vehicle)."""
    steering: float = 0.7
    """|phi_i| <= steering (rad) for every free steering joint (phi3 on the 3-DOF vehicle)."""
    wheel_rate: float = 2.0
    """|theta_i'| <= wheel_rate (rad/s) for every actuated wheel spin."""
    steering_rate: float = 0.5
    """|phi_i'| <= steering_rate (rad/s) for every actuated steering joint."""


@dataclass
class PlannerSettings:
    """Transcription and solver settings."""

    intervals: int = 40
    """Number of collocation intervals N."""
    degree: int = 3
    """Collocation degree d (Radau points)."""
    objective: str = "time"
    """'time' (free final time up to t_max) or 'effort' (fixed final time)."""
    t_max: float = 60.0
    """Largest final time (s); the fixed final time for 'effort'."""
    backoff: float = 0.1
    """Fraction by which the plan tightens the tilt limit and the goal tolerance, so that the
    re-simulation (which differs from the plan by the collocation error) stays inside."""
    smoothing: float = 1e-3
    """Weight of the squared input changes (normalised by the limits) added to the objective."""
    check_points: int = 4
    """Extra points per interval where the tilt limit is imposed on the collocation polynomial."""
    max_iter: int = 500
    """IPOPT iteration limit."""
    refinements: int = 2
    """Re-solves with tightened bounds when the re-simulation overshoots a limit between check points."""
    tol: float = 1e-8
    """IPOPT tolerance."""
    hessian: str = "exact"
    """'exact' or 'limited-memory' (IPOPT's hessian_approximation)."""
    print_level: int = 0
    """IPOPT print level (0 = silent)."""
    threads: int = min(2, os.cpu_count() or 1)
    """Threads that evaluate the interval blocks (residuals and their derivatives) in parallel."""
    mu_init: float = 1e-3
    """IPOPT's initial barrier parameter; the initial guess is a simulated, consistent motion, so a
    small value (IPOPT's default is 0.1) saves a third of the iterations."""

    def validate(self) -> None:
        if not isinstance(self.intervals, int) or self.intervals < 2:
            raise InputError(f"planner `intervals` must be an integer >= 2, got {self.intervals!r}")
        if not isinstance(self.degree, int) or not 1 <= self.degree <= 9:
            raise InputError(f"planner `degree` must be an integer in 1..9, got {self.degree!r}")
        if self.objective not in ("time", "effort"):
            raise InputError(f"planner `objective` must be 'time' or 'effort', got {self.objective!r}")
        if not (isinstance(self.t_max, (int, float)) and self.t_max > 0 and math.isfinite(self.t_max)):
            raise InputError(f"planner `t_max` must be a positive number, got {self.t_max!r}")
        if not 0 <= self.backoff < 1:
            raise InputError(f"planner `backoff` must be in [0, 1), got {self.backoff!r}")
        for key, low in (("max_iter", 1), ("check_points", 1), ("threads", 1), ("refinements", 0)):
            val = getattr(self, key)
            if not isinstance(val, int) or isinstance(val, bool) or val < low:
                raise InputError(f"planner `{key}` must be an integer >= {low}, got {val!r}")
        for key in ("tol", "smoothing", "mu_init"):
            val = getattr(self, key)
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val) or val < 0 \
                    or (key != "smoothing" and val == 0):
                raise InputError(f"planner `{key}` must be a {'non-negative' if key == 'smoothing' else 'positive'} "
                                 f"number, got {val!r}")
        if self.hessian not in ("exact", "limited-memory"):
            raise InputError(f"planner `hessian` must be 'exact' or 'limited-memory', got {self.hessian!r}")
