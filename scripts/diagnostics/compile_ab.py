"""The generator's per-chunk step on torch eager, ONNX Runtime and torch.compile (inductor), interleaved.

    python scripts/diagnostics/compile_ab.py [--mode default|max-autotune-no-cudagraphs] [--calls N]

The shipped pair through the stages `robogesture bench` times (robogesture.models.bench), 2 threads;
the torch.compile stage is a torch one whose Generator.velocity is compiled (static shapes; the
compile and its warm-up are timed apart). Needs a C++ compiler (inductor builds its kernels).
reports/benchmarks.md quotes it.
"""

from __future__ import annotations

import argparse
import time

import torch

from robogesture.models import bench


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="default", help="torch.compile mode (default: inductor's default)")
    ap.add_argument("--calls", type=int, default=60, help="timed chunks per runtime")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg, feats, stages = bench.generator_ab()
    compiled, _ = bench._generator_stage(cfg, "torch")
    gen = compiled.model
    t0 = time.perf_counter()
    gen.velocity = torch.compile(gen.velocity, mode=None if args.mode == "default" else args.mode, dynamic=False)
    compiled.reset()
    compiled.step(feats)
    compiled.step(feats)
    print(f"torch.compile ({args.mode}) + warm-up: {time.perf_counter() - t0:.1f} s")
    stages["compiled"] = compiled
    bench.print_generator_ab(stages, feats, args.calls)


if __name__ == "__main__":
    main()
