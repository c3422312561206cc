"""Hand pose presets: normalized BrainCo channels -> the hand joints of ``config/robot.yaml``.

A preset (``config/gestures/hands.yaml``) gives the six actuated channels of a Revo2 hand, 0 = open
.. 1 = closed, as the real hand is commanded. Each channel drives one proximal joint linearly over
its range (``lower + v * (upper - lower)``); the distal (and thumb tip) joints follow through the
robot's couplings, so every pose this module returns respects them.
"""

from __future__ import annotations

import numpy as np

from robogesture.robot import RobotConfig

# BrainCo Revo2 actuated channels (0 = open .. 1 = closed)
CHANNELS = ("thumb", "thumb_rot", "index", "middle", "ring", "pinky")
_DRIVEN = {
    "thumb": "thumb_proximal",
    "thumb_rot": "thumb_metacarpal",
    "index": "index_proximal",
    "middle": "middle_proximal",
    "ring": "ring_proximal",
    "pinky": "pinky_proximal",
}


def channel_joints(cfg: RobotConfig, side: str) -> np.ndarray:
    """Config indices of the joints the six channels drive, in ``CHANNELS`` order."""
    return np.array([cfg.index(f"{side}_{_DRIVEN[c]}") for c in CHANNELS], dtype=np.intp)


def apply_hand(cfg: RobotConfig, q: np.ndarray, side: str, channels: dict[str, float] | np.ndarray) -> np.ndarray:
    """Copy of ``q`` (D,) with hand ``side`` set to ``channels`` (a preset dict or a 6-vector), couplings applied."""
    values = np.array([channels[c] for c in CHANNELS] if isinstance(channels, dict) else channels, dtype=float)
    if values.shape != (len(CHANNELS),) or not np.all(np.isfinite(values)):
        raise ValueError(f"hand channels must be {len(CHANNELS)} finite values, got {values!r}")
    values = np.clip(values, 0.0, 1.0)
    idx = channel_joints(cfg, side)
    out = np.array(q, dtype=float, copy=True)
    out[idx] = np.minimum(cfg.lower[idx] + values * (cfg.upper[idx] - cfg.lower[idx]), driver_max(cfg)[idx])
    return cfg.apply_coupling(out)


def driver_max(cfg: RobotConfig) -> np.ndarray:
    """Upper bound per joint so that every coupled joint stays inside its range *without clipping*.

    (The distal ranges of the joint table end slightly below ratio x the proximal range; capping the
    driver keeps ``distal == ratio * proximal`` exact, so blends of hand poses stay coupled.)
    """
    top = cfg.upper.copy()
    for c in cfg.couplings:
        k, i = cfg.index(c.of), cfg.index(c.joint)
        top[k] = min(top[k], cfg.upper[i] / c.ratio)
    return top


def hand_channels(cfg: RobotConfig, q: np.ndarray, side: str) -> np.ndarray:
    """The six normalized channel values of hand ``side`` in pose ``q`` (inverse of :func:`apply_hand`)."""
    idx = channel_joints(cfg, side)
    q = np.asarray(q, dtype=float)
    return (q[..., idx] - cfg.lower[idx]) / (cfg.upper[idx] - cfg.lower[idx])
