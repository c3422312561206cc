"""The generator's per-chunk step with its velocity graph's MatMuls in int8 (ONNX Runtime dynamic quantisation).

    python scripts/diagnostics/int8_ab.py [--calls N] [--chunks N]

The shipped pair through the stages `robogesture bench` times (robogesture.models.bench), 2 threads:
the float ONNX stage against the same stage whose velocity graph (onnx_fused's, from the ONNX
cache) has its MatMul weights quantised to int8, per output channel and per tensor. Prints the
largest joint difference from the float stage per chunk (the same chunks from the same state) and
the per-chunk medians, calls interleaved. The CPU here has AVX512-VNNI (int8) and no bf16/AMX.
reports/benchmarks.md quotes it.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import onnx
import torch
from onnxruntime.quantization import QuantType, quantize_dynamic

from robogesture.models import bench
from robogesture.models.onnx_runtime import _session


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=30, help="timed chunks per variant")
    ap.add_argument("--chunks", type=int, default=6, help="chunks compared with the float stage")
    args = ap.parse_args()
    torch.set_num_threads(2)
    cfg, feats, stages = bench.generator_ab(("onnx",))
    ref = stages["onnx"]
    source = ref._onnx.directory / "velocity.onnx"
    with tempfile.TemporaryDirectory() as tmp:
        for name, per_channel in (("int8 per channel", True), ("int8 per tensor", False)):
            out = Path(tmp) / f"velocity_{per_channel}.onnx"
            quantize_dynamic(
                str(source),
                str(out),
                weight_type=QuantType.QInt8,
                per_channel=per_channel,
                op_types_to_quantize=["MatMul"],
                extra_options={"DefaultTensorType": onnx.TensorProto.FLOAT},  # onnx_fused's contrib ops
            )
            st = bench._generator_stage(cfg, "onnx")[0]
            st._onnx._velocity = _session(out, 2)
            stages[name] = st
        for name, st in list(stages.items())[1:]:
            ref.reset()
            st.reset()
            diff = [
                float(np.max(np.abs(ref.step(feats).positions - st.step(feats).positions))) for _ in range(args.chunks)
            ]
            print(f"{name}: largest joint difference per chunk (rad) {[round(x, 4) for x in diff]}")
        bench.print_generator_ab(stages, feats, args.calls)


if __name__ == "__main__":
    main()
