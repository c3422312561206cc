"""Temporal blending of semantic gesture instances into the beat motion (paper: fifth-order).

A gesture placed at onset time ``t0`` (its keyword's start minus the 0.4 s lead) starts at frame
``round(t0 * fps)``. On the joints it owns, the executed motion is
``beat + w(t) * (gesture - beat)`` with the instance's blend weight ``w`` (quintic smoothstep
6s^5 - 15s^4 + 10s^3 in over the preparation, 1 over stroke and hold, quintic out over the
retraction); elsewhere the beat motion continues. Per-frame labels carry the class id over the
gesture's interval ``[start, end)`` (0 elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robogesture.gestures.generator import GestureInstance


@dataclass
class BlendedGesture:
    instance: GestureInstance
    start_frame: int

    @property
    def end_frame(self) -> int:
        return self.start_frame + len(self.instance)


def onset_frame(onset_s: float, fps: int) -> int:
    return int(round(onset_s * fps))


def blend(beat: np.ndarray, gestures: list[BlendedGesture]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fuse gestures into ``beat`` (n, D). Returns motion (n, D), labels (n,) int and weight (n,).

    Gestures must not overlap and must lie inside the clip (the scheduler guarantees both); a
    violation raises ``ValueError`` rather than silently cutting a gesture.
    """
    Q = np.array(beat, dtype=float, copy=True)
    n = len(Q)
    labels = np.zeros(n, dtype=np.int16)
    weight = np.zeros(n)
    last_end = 0
    for g in sorted(gestures, key=lambda g: g.start_frame):
        a, b = g.start_frame, g.end_frame
        if a < 0 or b > n:
            raise ValueError(f"gesture {g.instance.name} [{a}, {b}) lies outside the clip of {n} frames")
        if a < last_end:
            raise ValueError(
                f"gesture {g.instance.name} starts at frame {a}, before the previous one ends ({last_end})"
            )
        inst = g.instance
        m = inst.mask
        w = inst.weight[:, None]
        Q[a:b, m] += w * (inst.q[:, m] - Q[a:b, m])
        labels[a:b] = inst.class_id
        weight[a:b] = inst.weight
        last_end = b
    return Q, labels, weight


def chunk_labels(labels: np.ndarray, chunk: int, min_frames: int | None = None) -> list[int]:
    """Class of each chunk: the most frequent non-zero label if it covers >= ``min_frames`` (default chunk/3)."""
    min_frames = chunk // 3 if min_frames is None else min_frames
    out = []
    for k in range(0, len(labels), chunk):
        seg = labels[k : k + chunk]
        nz = seg[seg > 0]
        if nz.size == 0:
            out.append(0)
            continue
        vals, counts = np.unique(nz, return_counts=True)
        j = int(np.argmax(counts))
        out.append(int(vals[j]) if counts[j] >= min_frames else 0)
    return out
