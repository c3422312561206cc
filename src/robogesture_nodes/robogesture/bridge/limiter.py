"""Position and velocity limits applied at the control rate, independently of the safety filter.

The filter upstream already produces feasible motion; the bridge checks again because it is the
last stage before the motors and must stay safe with any publisher on ``/robot/joint_cmd``.
Each tick the target is clamped to the joint limits, then to ``previous output +- v_max dt``.
"""

from __future__ import annotations

import numpy as np


class Limiter:
    """Clamp targets to ``[lower, upper]`` and to a per-joint velocity limit.

    Parameters
    ----------
    lower, upper, vel_limit:
        Per-joint arrays (rad, rad/s).
    dt:
        Nominal control period (s). A tick later than ``2 dt`` is only allowed ``2 dt`` worth of
        motion, so a stalled loop never turns into a jump.
    vel_scale:
        Fraction of the velocity limits to allow (0 < vel_scale <= 1).
    """

    def __init__(self, lower, upper, vel_limit, dt: float, vel_scale: float = 1.0) -> None:
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        if not (dt > 0 and 0 < vel_scale <= 1):
            raise ValueError(f"need dt > 0 and 0 < vel_scale <= 1 (got dt={dt}, vel_scale={vel_scale})")
        self.vel_limit = np.asarray(vel_limit, dtype=np.float64) * vel_scale
        if not (self.lower.shape == self.upper.shape == self.vel_limit.shape) or np.any(self.vel_limit <= 0):
            raise ValueError("lower, upper and vel_limit must have one positive entry per joint")
        self.dt = float(dt)
        self.q: np.ndarray | None = None  # previous output
        self.clamped = np.zeros(self.lower.shape, dtype=bool)

    def reset(self, q: np.ndarray) -> np.ndarray:
        """Start from ``q`` (clipped into the limits; NaN entries become the range centre)."""
        q = np.asarray(q, dtype=np.float64)
        q = np.where(np.isfinite(q), q, 0.5 * (self.lower + self.upper))
        self.q = np.clip(q, self.lower, self.upper)
        self.clamped[:] = False
        return self.q.copy()

    def __call__(self, target: np.ndarray, dt: float | None = None) -> np.ndarray:
        """Limited output for ``target`` after ``dt`` seconds (default: the nominal period)."""
        if self.q is None:
            raise RuntimeError("Limiter.reset(q) must be called before the first tick")
        step_dt = self.dt if dt is None else min(max(float(dt), 0.0), 2 * self.dt)
        target = np.asarray(target, dtype=np.float64)
        in_range = np.clip(target, self.lower, self.upper)
        reach = self.vel_limit * step_dt
        out = np.clip(in_range, self.q - reach, self.q + reach)
        self.clamped = np.abs(out - target) > 1e-12
        self.q = out
        return out.copy()
