"""``robogesture bench``: per-stage latency benchmarks, JSON out.

Each component registers a function returning a JSON-able dict (see ``COMPONENTS``); the keys the
issues fix are, e.g. ``"filter": {"per_frame_ms": {"median", "p99"}, "pairs": N}``. Benchmarks report;
they never assert wall-clock limits.
"""

from __future__ import annotations

import importlib
import os
import platform
import sys
import time

# component -> "module:function"; the function takes (quick: bool) and returns a dict
COMPONENTS: dict[str, str] = {
    "filter": "robogesture.safety.bench:bench_filter",
    "tokenizer": "robogesture.audio.bench:bench_tokenizers",
    "aligner": "robogesture.models.bench:bench_aligner",
    "generator": "robogesture.models.bench:bench_generator",
    "stack": "robogesture.models.bench:bench_stack",
    "render": "robogesture_sim.render:bench_render",
    "collision": "robogesture.collision:bench_collision",
    "sim_bridge": "robogesture_sim.sim:bench_sim_bridge",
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


def run(components: list[str] | None = None, quick: bool = False, log=print) -> dict[str, object]:
    names = components or list(COMPONENTS)
    unknown = [n for n in names if n not in COMPONENTS]
    if unknown:
        raise ValueError(f"unknown bench component(s) {unknown}; known: {sorted(COMPONENTS)}")
    result: dict[str, object] = {"hardware": hardware(), "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    for name in names:
        module, func = COMPONENTS[name].split(":")
        log(f"[bench] {name} ...")
        t0 = time.perf_counter()
        try:
            result[name] = getattr(importlib.import_module(module), func)(quick=quick)
        except ImportError as exc:
            result[name] = {"error": f"unavailable: {exc}"}
        log(f"[bench] {name} done in {time.perf_counter() - t0:.1f} s")
    return result
