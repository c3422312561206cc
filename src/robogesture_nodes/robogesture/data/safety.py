"""The pipeline's safety-optimization step: clean a trajectory with the MPC filter, count collisions.

One small adapter around the project's safety filter (``robogesture.safety``): its batch API
``SafetyFilter(collision=...).filter_trajectory(Q) -> (Q_safe, report)`` and its collision metric
``collision_frames(Q)`` (a frame collides when any checked pair is below the Col threshold,
-0.01 m). With the filter switched off (config/synth.yaml ``safety.use_filter: false``) the step
only counts colliding frames, and the pipeline rejects colliding samples instead of writing them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robogesture.robot import RobotConfig
from robogesture.safety.filter import SafetyFilter
from robogesture.safety.metrics import collision_frames


@dataclass
class SafetyResult:
    q: np.ndarray
    collision_frames_before: int
    collision_frames_after: int
    filtered: bool  # True when the MPC filter ran
    report: dict


class SafetyStep:
    """Collision counting + (unless switched off) MPC filtering of whole trajectories.

    Parameters
    ----------
    collision:
        The collision model (the filter's pair set); shared with the gesture generator.
    use_filter:
        Clean with the MPC filter (config/synth.yaml ``safety.use_filter``).
    """

    def __init__(self, collision, use_filter: bool = True) -> None:
        self.collision = collision
        self.cfg: RobotConfig = collision.cfg
        self.filter = SafetyFilter(collision=collision) if use_filter else None

    @property
    def available(self) -> bool:
        return self.filter is not None

    def colliding(self, Q: np.ndarray) -> np.ndarray:
        """Boolean mask (n,) of frames with a self-collision (the Col metric, threshold -0.01 m)."""
        return np.asarray(collision_frames(Q, self.collision), dtype=bool)

    def __call__(self, Q: np.ndarray) -> SafetyResult:
        before = self.colliding(Q)
        if self.filter is None:
            return SafetyResult(Q, int(before.sum()), int(before.sum()), False, {"error": "disabled in config"})
        q_safe, report = self.filter.filter_trajectory(Q)
        # the filter already measured every output frame's closest pair (same pair set and threshold)
        return SafetyResult(
            np.asarray(q_safe, dtype=float),
            int(before.sum()),
            int(report.collision_frames_after),
            True,
            report.summary(),
        )
