"""The model benchmarks run at the default size and report the keys `robogesture bench` promises.

Values are not checked (speed belongs in the benchmark report, not in tests)."""

from __future__ import annotations

import math

import pytest

from robogesture import benchmarks, paths
from robogesture.models import bench

pytestmark = pytest.mark.slow  # default-size models timed: ~2 min (not in ./scripts/test.sh --fast)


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
    for result in (aligner, generator):  # both runtimes timed in the same run; the default named
        assert result["runtime"] in ("onnx", "torch") and set(result["by_runtime"]) == {"onnx", "torch"}
        for r in result["by_runtime"].values():
            ms = r["per_chunk_ms"]
            assert ms["n"] > 0 and ms["median"] > 0 and ms["p99"] >= ms["median"] and r["speedup"] > 0
        assert result["by_runtime"]["torch"]["speedup"] == 1.0


def test_generators_are_timed_side_by_side(tmp_path, monkeypatch):
    from robogesture.models.checkpoint import save_generator
    from robogesture.models.config import load_model_config
    from robogesture.models.dit import Generator
    from robogesture.models.joints import JointSpace

    cfg = load_model_config(paths.config_path("model.yaml"))
    dirs = {}
    for name, class_input in (("plain", False), ("classes", True)):
        gcfg = cfg.generator.__class__(
            **{
                **cfg.generator.__dict__,
                "class_input": class_input,
                "num_class_outputs": cfg.aligner.num_outputs if class_input else 0,
            }
        )
        dirs[name] = save_generator(tmp_path / name, Generator(gcfg), JointSpace.from_robot_config(), cfg.inference)
    monkeypatch.setenv("ROBOGESTURE_BENCH_GENERATORS", ",".join(f"{n}={d}" for n, d in dirs.items()))
    result = bench.bench_generator(quick=True)["by_model"]
    assert list(result) == ["plain", "classes"] and result["plain"]["ratio"] == 1.0
    assert result["classes"]["class_input"] and not result["plain"]["class_input"]
    assert all(r["per_chunk_ms"]["n"] > 0 and r["per_chunk_ms"]["p99"] > 0 for r in result.values())
    monkeypatch.setenv("ROBOGESTURE_BENCH_GENERATORS", f"x={tmp_path / 'missing'}")
    with pytest.raises(ValueError, match="no trained generator"):
        bench.compare_generators()


def test_bench_json_carries_a_machine_calibration():
    from robogesture.benchmarks import run

    hw = run(["generator"], quick=True)["hardware"]
    cal = hw["calibration"]
    for key in ("matmul_gflops_1t", "matmul_gflops_2t", "transformer_forward_ms_1t", "transformer_forward_ms_2t"):
        assert math.isfinite(cal[key]) and cal[key] > 0, key
    assert "load_avg_1m" in cal and hw["cpu"]
