"""The Col metric and limit checks: the ONE implementation used by the evaluation, the data pipeline
and the filter's tests.

Col (paper, supplementary "Details on Evaluation Metrics"): the fraction of frames with at least one
upper-body self-contact closer than ``contact_threshold`` (-0.01 m), over the same pair set as the
safety filter (:class:`robogesture.collision.CollisionModel`: upper-body and hand pairs, parent-child
and rest-contact pairs excluded).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from robogesture.collision import CollisionModel
from robogesture.robot import RobotConfig


@lru_cache(maxsize=1)
def default_collision_model() -> CollisionModel:
    """A shared CollisionModel built from robot.yaml (built once per process)."""
    return CollisionModel()


def _as_trajectory(Q, dim: int) -> np.ndarray:
    Q = np.asarray(Q, dtype=np.float64)
    if Q.ndim == 1:
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != dim:
        raise ValueError(f"expected a trajectory of shape (T, {dim}), got {Q.shape}")
    return Q


def min_distances(Q, model: CollisionModel | None = None) -> np.ndarray:
    """Closest pair distance (m) of every frame of ``Q`` (T, D); NaN for non-finite frames."""
    cm = model or default_collision_model()
    Q = _as_trajectory(Q, cm.cfg.dim)
    out = np.full(len(Q), np.nan)
    for t, q in enumerate(Q):
        if np.all(np.isfinite(q)):
            out[t] = cm.distances_at(q).min()
    return out


def collision_frames(Q, model: CollisionModel | None = None, threshold: float | None = None) -> np.ndarray:
    """Per-frame bool mask: at least one checked pair closer than ``threshold``.

    Parameters
    ----------
    Q:
        (T, D) joint trajectory in config order (a single (D,) frame is accepted).
    model:
        Collision model (default: the shared one from robot.yaml; the filter's pair set).
    threshold:
        Contact threshold in m (default: robot.yaml ``collision.contact_threshold``, -0.01).

    Non-finite frames cannot be executed safely and count as collision frames.
    """
    cm = model or default_collision_model()
    thr = cm.contact_threshold if threshold is None else float(threshold)
    d = min_distances(Q, cm)
    return ~(d >= thr)  # NaN -> True


def collision_fraction(Q, model: CollisionModel | None = None, threshold: float | None = None) -> float:
    """The Col metric: fraction of frames of ``Q`` with a self-contact (0.0 for an empty trajectory)."""
    mask = collision_frames(Q, model, threshold)
    return float(mask.mean()) if mask.size else 0.0


@dataclass(frozen=True)
class LimitViolations:
    """Counts of violated entries (frame x joint) and the worst excess (rad, rad per frame)."""

    position: int
    velocity: int
    nonfinite: int
    max_position_excess: float
    max_velocity_excess: float

    @property
    def total(self) -> int:
        return self.position + self.velocity + self.nonfinite


def limit_violations(
    Q, cfg: RobotConfig | None = None, q_start=None, tol: float = 1e-9, velocity_scale: float = 1.0, stamps=None
) -> LimitViolations:
    """Joint-limit and velocity-limit (|q_t - q_{t-1}| <= vmax / fps) violations of ``Q`` (T, D).

    ``q_start``: the state before frame 0, if the first step should be checked too. ``stamps``
    (T,): the frames' times, when they are not all 1 / fps apart (a stream that goes on from one
    utterance to the next 0.04 s later): each step is then held to vmax x its own time step.
    """
    cfg = cfg or default_collision_model().cfg
    Q = _as_trajectory(Q, cfg.dim)
    finite = np.isfinite(Q)
    Qf = np.where(finite, Q, 0.0)
    pos_excess = np.maximum(Qf - cfg.upper, cfg.lower - Qf) * finite
    if q_start is not None:
        Qf = np.vstack([np.asarray(q_start, dtype=np.float64)[None], Qf])
        finite = np.vstack([np.ones((1, cfg.dim), bool), finite])
    step = np.abs(np.diff(Qf, axis=0))
    both = finite[1:] & finite[:-1]
    dt = np.full((len(step), 1), 1.0 / cfg.fps)
    if stamps is not None:
        t = np.asarray(stamps, dtype=np.float64)
        if q_start is not None or t.shape != (len(Q),):
            raise ValueError("stamps: one per frame of Q, and not with q_start")
        dt = np.diff(t)[:, None]
    vel_excess = (step - cfg.vel_limit * velocity_scale * dt) * both
    return LimitViolations(
        position=int(np.sum(pos_excess > tol)),
        velocity=int(np.sum(vel_excess > tol)),
        nonfinite=int(np.sum(~np.isfinite(Q))),
        max_position_excess=float(pos_excess.max(initial=0.0)),
        max_velocity_excess=float(vel_excess.max(initial=0.0)),
    )
