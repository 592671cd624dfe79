"""Result objects: :class:`Trajectory` (named signals, ``.plot()``, ``.to_npz()``, ``.audit()``) and the
independent finite-difference slip audit.

Layer 2: imports the base and :mod:`wmr_casadi.viz`.
"""

from .audit import SlipAudit, audit_poses
from .trajectory import Trajectory

__all__ = ["Trajectory", "SlipAudit", "audit_poses"]
