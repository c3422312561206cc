"""The generator's per-chunk step on torch eager, ONNX Runtime and OpenVINO (the same ONNX graphs), interleaved.

    python scripts/diagnostics/openvino_ab.py [--calls N] [--threads N]

The shipped pair through the stages `robogesture bench` times (robogesture.models.bench); the
OpenVINO stage is the ONNX one whose two sessions (encode, velocity) are the same .onnx files
compiled by OpenVINO's CPU plugin (float32 inference precision). Needs `pip install openvino`
(not a dependency of the project). Prints per-chunk medians and the largest output difference
from ONNX Runtime on the same chunks.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from robogesture.models import bench


class OpenVinoSession:
    """``run(None, feed)`` like an ONNX Runtime session, on an OpenVINO compiled model."""

    def __init__(self, path, threads: int) -> None:
        import openvino as ov

        core = ov.Core()
        cfg = {"INFERENCE_NUM_THREADS": threads, "PERFORMANCE_HINT": "LATENCY", "INFERENCE_PRECISION_HINT": "f32"}
        self.compiled = core.compile_model(core.read_model(str(path)), "CPU", cfg)
        self.request = self.compiled.create_infer_request()
        self.n_out = len(self.compiled.outputs)

    def run(self, _names, feed: dict) -> list[np.ndarray]:
        self.request.infer(feed)
        return [np.array(self.request.get_output_tensor(i).data, copy=True) for i in range(self.n_out)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=40, help="timed chunks per runtime")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg, feats, stages = bench.generator_ab()
    ov_stage = bench._generator_stage(cfg, "onnx")[0]
    t0 = time.perf_counter()
    onnx = ov_stage._onnx
    onnx._encode = OpenVinoSession(onnx.directory / "encode.onnx", args.threads)
    onnx._velocity = OpenVinoSession(onnx.directory / "velocity.onnx", args.threads)
    print(f"OpenVINO compile: {time.perf_counter() - t0:.1f} s")
    stages["openvino"] = ov_stage
    # the same chunks on ONNX Runtime and OpenVINO from the same state: the largest difference
    a, b = bench._generator_stage(cfg, "onnx")[0], ov_stage
    a.reset(), b.reset()
    diff = 0.0
    for _ in range(4):
        diff = max(diff, float(np.max(np.abs(a.step(feats).positions - b.step(feats).positions))))
    print(f"largest output difference OpenVINO - ONNX Runtime over 4 chunks: {diff:.2e}")
    bench.print_generator_ab(stages, feats, args.calls)


if __name__ == "__main__":
    main()
