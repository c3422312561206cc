"""The motion normalization a model is trained with: per-joint mean and (floored) std of the training motion."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from robogesture.data.windows import WindowSource

BLOCK = 65536  # frames summed at a time in float64: no full-size copy of a corpus' motion


def motion_normalization(
    sources: Mapping[str, WindowSource], weights: Mapping[str, float], std_floor: float, rest: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, std floored at ``std_floor``, rest pose) per joint, each corpus weighted as in the mixture."""
    D = len(rest)
    total, sq = np.zeros(D), np.zeros(D)
    count = 0.0
    for name, src in sources.items():
        w = float(weights.get(name, 1.0))
        for start in range(0, len(src.motion), BLOCK):
            m = src.motion[start : start + BLOCK].astype(np.float64)
            total += w * m.sum(axis=0)
            sq += w * (m * m).sum(axis=0)
        count += w * len(src.motion)
    mean = total / count
    std = np.sqrt(np.maximum(sq / count - mean * mean, 0.0))
    return mean.astype(np.float32), np.maximum(std, std_floor).astype(np.float32), np.asarray(rest, np.float32)
