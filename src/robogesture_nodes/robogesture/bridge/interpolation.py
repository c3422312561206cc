"""A buffer of stamped joint targets, sampled at the bridge's control times.

Commands arrive at the motion frame rate (30 Hz), each stamped with the time it should be reached;
the bridge runs faster (200 Hz sim, 50 Hz real robot) and asks for the target at its own control
time ``t``. Between two frames the target is interpolated, linearly or with a cubic Hermite curve
whose tangents are finite differences of the neighbouring frames (Catmull-Rom on a non-uniform
grid; one-sided at the ends of the buffer). Outside the buffered span the nearest frame is held
(velocity 0): the buffer never extrapolates.
"""

from __future__ import annotations

import bisect

import numpy as np

METHODS = ("linear", "cubic")


class CommandBuffer:
    """Time-ordered joint targets ``(stamp, q)``, config order.

    Parameters
    ----------
    dim:
        Number of joints.
    method:
        ``"linear"`` or ``"cubic"``.
    max_frames:
        Capacity; the oldest frames are dropped when it is exceeded.
    """

    def __init__(self, dim: int, method: str = "linear", max_frames: int = 256) -> None:
        if method not in METHODS:
            raise ValueError(f"interpolation must be one of {METHODS}, got {method!r}")
        if dim <= 0 or max_frames < 2:
            raise ValueError("need dim > 0 and max_frames >= 2")
        self.dim = dim
        self.method = method
        self.max_frames = max_frames
        self._t: list[float] = []
        self._q: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def newest_stamp(self) -> float | None:
        return self._t[-1] if self._t else None

    def clear(self) -> None:
        self._t.clear()
        self._q.clear()

    def push(self, stamp: float, q: np.ndarray) -> None:
        """Insert a frame in time order; a frame with an existing stamp replaces it."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.dim,) or not np.all(np.isfinite(q)) or not np.isfinite(stamp):
            raise ValueError(f"frame must be a finite ({self.dim},) array with a finite stamp")
        stamp = float(stamp)
        k = bisect.bisect_left(self._t, stamp)
        if k < len(self._t) and self._t[k] == stamp:
            self._q[k] = q.copy()
            return
        self._t.insert(k, stamp)
        self._q.insert(k, q.copy())
        if len(self._t) > self.max_frames:
            del self._t[0], self._q[0]

    def prune(self, t: float) -> None:
        """Drop frames no longer needed to sample at times >= ``t``.

        Keeps the last frame at or before ``t`` (the left end of the current segment) and, for
        cubic tangents, the one before it.
        """
        k = bisect.bisect_right(self._t, t) - 1  # last frame with stamp <= t
        keep_from = max(0, k - (1 if self.method == "cubic" else 0))
        if keep_from > 0:
            del self._t[:keep_from], self._q[:keep_from]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Target position and velocity at time ``t``; ``None`` when the buffer is empty."""
        n = len(self._t)
        if n == 0:
            return None
        if t <= self._t[0]:
            return self._q[0].copy(), np.zeros(self.dim)
        if t >= self._t[-1]:
            return self._q[-1].copy(), np.zeros(self.dim)
        k = bisect.bisect_right(self._t, t) - 1  # t0 <= t < t1
        t0, t1 = self._t[k], self._t[k + 1]
        q0, q1 = self._q[k], self._q[k + 1]
        h = t1 - t0
        s = (t - t0) / h
        if self.method == "linear":
            return q0 + s * (q1 - q0), (q1 - q0) / h
        m0, m1 = self._tangent(k), self._tangent(k + 1)
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        q = h00 * q0 + h10 * h * m0 + h01 * q1 + h11 * h * m1
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        dq = (d00 * q0 + d01 * q1) / h + d10 * m0 + d11 * m1
        return q, dq

    def _tangent(self, k: int) -> np.ndarray:
        lo, hi = max(k - 1, 0), min(k + 1, len(self._t) - 1)
        return (self._q[hi] - self._q[lo]) / (self._t[hi] - self._t[lo])
