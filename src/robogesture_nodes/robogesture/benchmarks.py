"""``robogesture bench``: per-stage latency benchmarks, JSON out.

Each component registers a function returning a JSON-able dict (see ``COMPONENTS``); the keys the
issues fix are, e.g. ``"filter": {"per_frame_ms": {"median", "p99"}, "pairs": N}``. Benchmarks report;
they never assert wall-clock limits.
"""

from __future__ import annotations

import importlib
import logging
import os
import platform
import sys
import time

log = logging.getLogger(__name__)

# component -> "module:function"; the function takes (quick: bool) and returns a dict
COMPONENTS: dict[str, str] = {
    "filter": "robogesture.safety.bench:bench_filter",
    "tokenizer": "robogesture.audio.bench:bench_tokenizers",
    "aligner": "robogesture.models.bench:bench_aligner",
    "generator": "robogesture.models.bench:bench_generator",
    "stack": "robogesture.models.bench:bench_stack",
    "render": "robogesture.sim.render:bench_render",
    "collision": "robogesture.collision:bench_collision",
    "sim_bridge": "robogesture.sim.stage:bench_sim_bridge",
    "dialogue": "robogesture.dialogue.bench:bench_dialogue",
}


def hardware() -> dict[str, object]:
    import torch

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }


def calibration(quick: bool = False) -> dict[str, object]:
    """Machine figures that let benchmarks from different machines be compared as ratios: float32
    matmul throughput (512 x 512, GFLOP/s, median of repeats) at 1 and 2 torch threads, the forward
    time of a small transformer (6 pre-LN layers, d = 192, 4 heads, 30 tokens, batch 2: the
    generator's shape) at 1 and 2 threads, and the 1-minute load average when measured."""
    import statistics

    import torch

    before = torch.get_num_threads()
    reps = 5 if quick else 30
    out: dict[str, object] = {"load_avg_1m": round(os.getloadavg()[0], 2)}
    n = 512
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.manual_seed(0)
    layer = torch.nn.TransformerEncoderLayer(192, 4, 576, dropout=0.0, batch_first=True, norm_first=True)
    net = torch.nn.TransformerEncoder(layer, 6, enable_nested_tensor=False).eval()
    x = torch.randn(2, 30, 192)
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            times = []
            for i in range(reps + 2):
                t0 = time.perf_counter()
                torch.mm(a, b)
                if i >= 2:
                    times.append(time.perf_counter() - t0)
            out[f"matmul_gflops_{threads}t"] = round(2 * n**3 / statistics.median(times) / 1e9, 1)
            with torch.inference_mode():
                times = []
                for i in range(reps + 2):
                    t0 = time.perf_counter()
                    net(x)
                    if i >= 2:
                        times.append(time.perf_counter() - t0)
            out[f"transformer_forward_ms_{threads}t"] = round(1e3 * statistics.median(times), 3)
    finally:
        torch.set_num_threads(before)
    return out


def run(components: list[str] | None = None, quick: bool = False) -> dict[str, object]:
    names = components or list(COMPONENTS)
    unknown = [n for n in names if n not in COMPONENTS]
    if unknown:
        raise ValueError(f"unknown bench component(s) {unknown}; known: {sorted(COMPONENTS)}")
    result: dict[str, object] = {
        "hardware": {**hardware(), "calibration": calibration(quick)},
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    for name in names:
        module, func = COMPONENTS[name].split(":")
        log.info(f"[bench] {name} ...")
        t0 = time.perf_counter()
        try:
            result[name] = getattr(importlib.import_module(module), func)(quick=quick)
        except ImportError as exc:
            result[name] = {"error": f"unavailable: {exc}"}
        log.info(f"[bench] {name} done in {time.perf_counter() - t0:.1f} s")
    return result
