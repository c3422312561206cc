"""Where one call of the generator's ONNX velocity graph spends its time, by operator type.

    python scripts/diagnostics/onnx_profile.py [--models DIR] [--threads N] [--calls N]

Runs the shipped generator's velocity graph (the exported cache of robogesture.models.onnx_runtime)
on example inputs (2 guidance passes in 1 group, as the shipped history guidance runs) with ONNX
Runtime's profiler and prints the kernel time per operator type and call (reports/benchmarks.md).
"""

from __future__ import annotations

import argparse
import collections
import json
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from robogesture import paths
from robogesture.models.checkpoint import load_generator
from robogesture.models.onnx_runtime import OnnxGenerator, _example_inputs, input_names


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, default=None, help="folder with generator/ (default: models/)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--calls", type=int, default=100)
    args = ap.parse_args()
    gen, _, _ = load_generator((args.models or paths.models_dir()) / "generator")
    path = OnnxGenerator(gen, 1).directory / "velocity.onnx"
    _, vel = _example_inputs(gen)
    rows = torch.tensor([0, 0])  # history guidance: 2 passes, 1 group
    feed = {n: vel[n].detach().numpy() for n in input_names(gen.cfg, "velocity")}
    feed.update(x=feed["x"][:2], rows=rows.numpy(), firsts=np.array([0]))
    # the example has 3 rows in 2 groups: keep 1 group's tensors (axis 0 = 2) and 2 rows' (axis 0 = 3)
    for name in ("x_bias", "mods", *(n for n in feed if n[0] in "kv" and n[1:].isdigit())):
        feed[name] = feed[name][:1] if feed[name].shape[0] == 2 else feed[name][:2]
    so = ort.SessionOptions()
    so.intra_op_num_threads = args.threads
    so.enable_profiling = True
    so.profile_file_prefix = str(Path(tempfile.mkdtemp()) / "velocity")
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    for _ in range(10):
        sess.run(None, feed)
    for _ in range(args.calls):
        sess.run(None, feed)
    events = json.loads(Path(sess.end_profiling()).read_text())
    per_op: dict[str, float] = collections.defaultdict(float)
    count: collections.Counter = collections.Counter()
    runs, total = 0, 0.0
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            per_op[e["args"]["op_name"]] += e["dur"]
            count[e["args"]["op_name"]] += 1
        elif e.get("cat") == "Session" and e["name"] == "model_run":
            runs += 1
            total += e["dur"]
    kernels = sum(per_op.values())
    per_call, kernel_ms = total / runs / 1e3, kernels / runs / 1e3
    print(f"{path}: {runs} calls, {args.threads} thread(s); per call {per_call:.3f} ms, kernels {kernel_ms:.3f} ms")
    for op, t in sorted(per_op.items(), key=lambda kv: -kv[1]):
        print(f"  {op:24s} {t / runs / 1e3:7.3f} ms  {100 * t / kernels:5.1f} %  x{count[op] // runs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
