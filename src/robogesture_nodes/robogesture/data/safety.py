"""The pipeline's safety-optimization step: clean a trajectory with the MPC filter, count collisions.

One small adapter around the project's safety filter (``robogesture.safety``): its batch API
``SafetyFilter(cfg).filter_trajectory(Q) -> (Q_safe, report)`` and its collision metric
``collision_frames(Q)``. Until that package exists the step still counts colliding frames with the
collision model (a frame collides when any checked pair is below the Col threshold, -0.01 m) but
cannot clean them; the pipeline then rejects colliding samples instead of writing them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robogesture.robot import RobotConfig


@dataclass
class SafetyResult:
    q: np.ndarray
    collision_frames_before: int
    collision_frames_after: int
    filtered: bool  # True when the MPC filter ran
    report: dict


class SafetyStep:
    """Collision counting + (when available) MPC filtering of whole trajectories.

    Parameters
    ----------
    collision:
        The collision model (the filter's pair set); shared with the gesture generator.
    use_filter:
        Clean with the MPC filter (when the package exists).
    """

    def __init__(self, collision, use_filter: bool = True) -> None:
        self.collision = collision
        self.cfg: RobotConfig = collision.cfg
        self.filter = None
        self.filter_error = "" if use_filter else "disabled in config"
        if use_filter:
            try:
                from robogesture.safety.filter import SafetyFilter

                self.filter = SafetyFilter(collision=collision)
            except ImportError as exc:
                self.filter_error = f"safety filter unavailable: {exc}"
        try:
            from robogesture.safety.metrics import collision_frames

            self._metric = collision_frames
        except ImportError:
            self._metric = None

    @property
    def available(self) -> bool:
        return self.filter is not None

    def colliding(self, Q: np.ndarray) -> np.ndarray:
        """Boolean mask (n,) of frames with a self-collision (the Col metric, threshold -0.01 m)."""
        if self._metric is not None:
            return np.asarray(self._metric(Q, self.collision), dtype=bool)
        thr = self.cfg.collision.contact_threshold
        return np.array([not (self.collision.min_distance(q)[0] >= thr) for q in Q], dtype=bool)

    def __call__(self, Q: np.ndarray) -> SafetyResult:
        before = self.colliding(Q)
        if self.filter is None:
            return SafetyResult(Q, int(before.sum()), int(before.sum()), False, {"error": self.filter_error})
        q_safe, report = self.filter.filter_trajectory(Q)
        # the filter already measured every output frame's closest pair (same pair set and threshold)
        after = getattr(report, "collision_frames_after", None)
        if after is None:
            after = int(self.colliding(q_safe).sum())
        summary = report.summary() if hasattr(report, "summary") else {}
        return SafetyResult(np.asarray(q_safe, dtype=float), int(before.sum()), int(after), True, summary)
