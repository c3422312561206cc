"""The model benchmarks run at the default size and report the keys `robogesture bench` promises.

Values are not checked (speed belongs in the benchmark report, not in tests)."""

from __future__ import annotations

import math

from robogesture import benchmarks
from robogesture.models import bench


def test_components_are_registered():
    for name, func in (("aligner", "bench_aligner"), ("generator", "bench_generator"), ("stack", "bench_stack")):
        assert benchmarks.COMPONENTS[name] == f"robogesture.models.bench:{func}"


def test_bench_reports_median_and_p99_per_chunk():
    aligner = bench.bench_aligner(quick=True)
    generator = bench.bench_generator(quick=True)
    stack = bench.bench_stack(quick=True)
    for result in (aligner, generator, stack):
        ms = result["per_chunk_ms"]
        assert ms["n"] > 0 and all(math.isfinite(ms[k]) and ms[k] > 0 for k in ("median", "p99"))
    assert generator["steps"] >= 1 and generator["passes"] in (1, 2, 3)
    assert aligner["params"] > 0 and generator["params"] > 0
    assert {"aligner", "generator"} <= set(stack["includes"])
