"""Generator per-chunk time: ONNX Runtime, torch eager, and torch eager without the shared guidance
prefix (the code path before the runtime work), interleaved in one run.

    python scripts/diagnostics/runtime_ab.py [REPEATS]     # after . scripts/env.sh; models/ weights

Prints median / p99 ms per variant and the ratios to torch eager without the shared prefix.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from robogesture.models.dit import Generator
from robogesture.models.inference import AlignerStage, GeneratorStage
from robogesture.paths import models_dir


def main() -> int:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    a = AlignerStage.from_dir(models_dir() / "aligner", 1, runtime="torch")
    codes = np.random.default_rng(0).integers(0, a.cfg.codebook_size, size=(a.cfg.window_frames, a.cfg.num_codebooks))
    feats = a.process_window(codes)
    stages = {
        name: GeneratorStage.from_dir(models_dir() / "generator", {"runtime": rt, "num_threads": 2})
        for name, rt in (("onnx", "onnx"), ("torch", "torch"), ("torch_no_shared_prefix", "torch"))
    }
    real = Generator.__dict__["pass_groups"]  # the staticmethod object
    times: dict[str, list[float]] = {n: [] for n in stages}
    for i in range(repeats + 3):
        for name, st in stages.items():
            Generator.pass_groups = staticmethod(lambda a, b: None) if name == "torch_no_shared_prefix" else real
            t0 = time.perf_counter()
            st.step(feats)
            if i >= 3:
                times[name].append((time.perf_counter() - t0) * 1e3)
    Generator.pass_groups = real
    base = float(np.median(times["torch_no_shared_prefix"]))
    for name, t in times.items():
        med, p99 = float(np.median(t)), float(np.percentile(t, 99))
        print(
            f"{name:24s} median {med:6.1f} ms  p99 {p99:6.1f} ms  x{base / med:.2f} vs torch without the shared prefix"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
