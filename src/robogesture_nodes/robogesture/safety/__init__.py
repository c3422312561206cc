"""The MPC collision-avoidance safety filter (ROS-free) and the Col metric.

Used by the data pipeline (cleaning), the mpc_filter node (online) and the evaluation::

    from robogesture.safety import SafetyFilter, collision_fraction
    f = SafetyFilter()
    Q_safe, report = f.filter_trajectory(Q_ref)      # batch
    f.reset(q0); q = f.step(q_ref)                   # streaming, same code path
    collision_fraction(Q_safe)                       # Col metric, same pair set
"""

from robogesture.safety.config import FilterConfig, FilterConfigError
from robogesture.safety.filter import FilterReport, SafetyFilter, TrajectoryReport
from robogesture.safety.metrics import (
    LimitViolations,
    collision_fraction,
    collision_frames,
    limit_violations,
    min_distances,
)

__all__ = [
    "FilterConfig",
    "FilterConfigError",
    "FilterReport",
    "LimitViolations",
    "SafetyFilter",
    "TrajectoryReport",
    "collision_fraction",
    "collision_frames",
    "limit_violations",
    "min_distances",
]
