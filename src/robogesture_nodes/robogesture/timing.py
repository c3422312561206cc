"""Latency measurement helpers shared by the benchmarks and the nodes' diagnostics."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np


def summarize_ms(samples_ms) -> dict[str, float]:
    """Median, p99, mean, max and count of a sequence of latencies in milliseconds."""
    a = np.asarray(list(samples_ms), dtype=np.float64)
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "mean": float("nan"), "max": float("nan"), "n": 0}
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "mean": float(a.mean()),
        "max": float(a.max()),
        "n": int(a.size),
    }


def time_calls(fn: Callable[[], object], repeats: int, warmup: int = 5) -> dict[str, float]:
    """Call ``fn`` ``warmup`` times untimed, then ``repeats`` times timed; summary in ms."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return summarize_ms(samples)


class RollingStats:
    """Fixed-size window of recent latencies (ms) for /diagnostics."""

    def __init__(self, size: int = 300) -> None:
        self._buf: deque[float] = deque(maxlen=size)

    def add(self, value_ms: float) -> None:
        self._buf.append(float(value_ms))

    def summary(self) -> dict[str, float]:
        return summarize_ms(self._buf)
