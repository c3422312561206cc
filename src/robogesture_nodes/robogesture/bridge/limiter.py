"""Position, velocity and acceleration limits applied at the control rate, independently of the filter.

The filter upstream already produces feasible motion; the bridge checks again because it is the
last stage before the motors and must stay safe with any publisher on ``/robot/joint_cmd``.
Each tick, per joint:

1. the target is clamped to the joint limits;
2. the wanted velocity is the target's own velocity (its change since the last tick) plus what
   closes the remaining gap: ``e / dt``, but never more than ``sqrt(2 a |e|)``, the fastest speed
   from which the joint can still brake to the target within the acceleration cap (no overshoot);
3. that velocity is clipped to the velocity cap, then to ``previous velocity +- a dt``;
4. the output is ``previous output + v dt``, clamped to the joint limits once more.

A stream that is itself within the caps is followed exactly (step 2 reduces to the target's
velocity); a jump becomes an accelerate-cruise-brake move that never exceeds the caps.
"""

from __future__ import annotations

import numpy as np


class Limiter:
    """Clamp targets to ``[lower, upper]``, a per-joint velocity cap and an acceleration cap.

    Parameters
    ----------
    lower, upper, vel_limit:
        Per-joint arrays (rad, rad/s).
    dt:
        Nominal control period (s). A tick later than ``2 dt`` is only allowed ``2 dt`` worth of
        motion, so a stalled loop never turns into a jump.
    vel_scale:
        Fraction of the velocity limits to allow (0 < vel_scale <= 1).
    acc_limit:
        Per-joint acceleration caps (rad/s^2); ``None`` = no acceleration limit.
    """

    def __init__(self, lower, upper, vel_limit, dt: float, vel_scale: float = 1.0, acc_limit=None) -> None:
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        if not (dt > 0 and 0 < vel_scale <= 1):
            raise ValueError(f"need dt > 0 and 0 < vel_scale <= 1 (got dt={dt}, vel_scale={vel_scale})")
        self._vel_caps = np.asarray(vel_limit, dtype=np.float64)
        self.vel_limit = self._vel_caps * vel_scale
        acc = np.full(self.lower.shape, np.inf) if acc_limit is None else np.asarray(acc_limit, dtype=np.float64)
        self.acc_limit = acc
        if not (self.lower.shape == self.upper.shape == self.vel_limit.shape == acc.shape) or np.any(
            self.vel_limit <= 0
        ):
            raise ValueError("lower, upper and vel_limit must have one positive entry per joint")
        if np.any(np.isnan(acc)) or np.any(acc <= 0):
            raise ValueError("acc_limit must have one positive entry per joint")
        self.dt = float(dt)
        self.q: np.ndarray | None = None  # previous output
        self.v = np.zeros(self.lower.shape)  # previous output velocity
        self._target: np.ndarray | None = None  # previous (range-clamped) target
        self.clamped = np.zeros(self.lower.shape, dtype=bool)

    def set_vel_scale(self, vel_scale: float) -> None:
        """Allow ``vel_scale`` (0 < vel_scale <= 1) of the velocity limits from the next tick on."""
        if not 0 < vel_scale <= 1:
            raise ValueError(f"need 0 < vel_scale <= 1, got {vel_scale}")
        self.vel_limit = self._vel_caps * float(vel_scale)

    def reset(self, q: np.ndarray) -> np.ndarray:
        """Start at rest from ``q`` (clipped into the limits; NaN entries become the range centre)."""
        q = np.asarray(q, dtype=np.float64)
        q = np.where(np.isfinite(q), q, 0.5 * (self.lower + self.upper))
        self.q = np.clip(q, self.lower, self.upper)
        self.v = np.zeros(self.lower.shape)
        self._target = None
        self.clamped[:] = False
        return self.q.copy()

    def _braking_speed(self, distance: np.ndarray, dt: float, share: float = 1.0) -> np.ndarray:
        """The fastest speed from which braking by ``a dt`` per tick stops within ``distance``.

        The discrete form of ``sqrt(2 a d)``: with ``v = m a dt + r`` (0 <= r <= a dt) the ticks
        travel ``(m + 1) r dt + a dt^2 m (m + 1) / 2``; the largest v with that <= d, braking at
        ``share`` x the acceleration cap. Infinite without an acceleration cap.
        """
        d = np.maximum(distance, 0.0)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            adt = share * self.acc_limit * dt
            m = np.floor(np.sqrt(0.25 + 2.0 * d / (adt * dt)) - 0.5)
            r = np.clip((d / dt - adt * m * (m + 1) / 2) / (m + 1), 0.0, adt)
            v = m * adt + r
        return np.where(np.isfinite(self.acc_limit), v, np.inf)

    def stopping_point(self) -> np.ndarray:
        """Where each joint comes to rest braking at its acceleration cap from its current velocity."""
        if self.q is None:
            raise RuntimeError("Limiter.reset(q) must be called first")
        with np.errstate(invalid="ignore", divide="ignore"):
            travel = np.where(self.v == 0, 0.0, self.v * np.abs(self.v) / (2.0 * self.acc_limit))
        return np.clip(self.q + travel, self.lower, self.upper)

    def __call__(self, target: np.ndarray, dt: float | None = None) -> np.ndarray:
        """Limited output for ``target`` after ``dt`` seconds (default: the nominal period)."""
        if self.q is None:
            raise RuntimeError("Limiter.reset(q) must be called before the first tick")
        step_dt = self.dt if dt is None else min(max(float(dt), 0.0), 2 * self.dt)
        target = np.asarray(target, dtype=np.float64)
        goal = np.clip(target, self.lower, self.upper)
        if step_dt <= 0:  # no time has passed: nothing may move
            self._target = goal
            self.clamped = np.abs(self.q - target) > 1e-12
            return self.q.copy()
        v_goal = (goal - self._target) / step_dt if self._target is not None else np.zeros_like(goal)
        self._target = goal
        e = goal - (self.q + v_goal * step_dt)  # the gap left if the joint moved with the target
        closing = np.sign(e) * np.fmin(np.abs(e) / step_dt, self._braking_speed(np.abs(e), step_dt))
        v = np.clip(v_goal + closing, -self.vel_limit, self.vel_limit)
        # never faster towards a joint limit than what still stops before it, planned at half the
        # acceleration cap: the margin keeps the braking within the cap when later ticks come late
        # (a longer step covers more distance than the plan assumed)
        v = np.clip(
            v,
            -self._braking_speed(self.q - self.lower, step_dt, 0.5),
            self._braking_speed(self.upper - self.q, step_dt, 0.5),
        )
        dv = self.acc_limit * step_dt
        v = np.clip(v, self.v - dv, self.v + dv)
        out = np.clip(self.q + v * step_dt, self.lower, self.upper)
        self.v = (out - self.q) / step_dt
        self.clamped = np.abs(out - target) > 1e-12
        self.q = out
        return out.copy()
