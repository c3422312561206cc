"""The aligner's beat target: how strongly each motion frame moves and how strongly its audio sets in.

``beat`` (frames, 2) = [Norm(||qdot||_2), Norm(onset strength)]. The joint speed is the 2-norm of the
joint velocity (central differences of the ground-truth motion, rad/s at the corpus' frame rate,
which is the motion rate, so "Resample" is the identity); the onset channel is
:func:`robogesture.audio.onset.onset_strength` on the motion frame grid. Norm (per utterance,
robust): divide by the ``percentile`` (default 95th) percentile of the utterance's curve, floored
(``speed_floor`` rad/s, ``onset_floor``) so that a still or silent utterance stays near 0 instead
of amplifying noise, and clip to [0, 1].
"""

from __future__ import annotations

import numpy as np


def robust_unit(x: np.ndarray, percentile: float, floor: float) -> np.ndarray:
    """``x / max(percentile(x), floor)`` clipped to [0, 1] (float32)."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return np.zeros(0, np.float32)
    scale = max(float(np.percentile(x, percentile)), float(floor))
    return np.clip(x / scale, 0.0, 1.0).astype(np.float32)


def joint_speed(motion: np.ndarray, fps: float) -> np.ndarray:
    """||qdot||_2 per frame (rad/s): central differences of the (frames, D) motion (one-sided at the ends)."""
    q = np.asarray(motion, dtype=np.float64)
    if q.shape[0] < 2:
        return np.zeros(q.shape[0], np.float64)
    return np.linalg.norm(np.gradient(q, axis=0), axis=1) * float(fps)


def beat_target(
    motion: np.ndarray,
    audio: np.ndarray,
    sample_rate: int,
    fps: float,
    percentile: float = 95.0,
    speed_floor: float = 0.1,
    onset_floor: float = 0.05,
) -> np.ndarray:
    """The utterance's beat target (frames, 2): [Norm(joint speed), Norm(onset strength)] in [0, 1]."""
    from robogesture.audio.onset import onset_strength

    n = int(np.asarray(motion).shape[0])
    speed = robust_unit(joint_speed(motion, fps), percentile, speed_floor)
    onset = robust_unit(onset_strength(audio, sample_rate, fps, n_frames=n), percentile, onset_floor)
    return np.stack([speed, onset], axis=1)
