"""The generator's velocity network written out as a compact ONNX graph (fused operators).

Traced from torch, one velocity call was about 850 ONNX operators after ORT's own fusions (the
adaLN modulation's slices and unsqueezes, the heads' reshapes and transposes, attention as matmuls
and a softmax, GELU as a polynomial) and computed the modulation vector from the flow time at every
call, reading its 8 MB weight each time. This module builds the same function from the weights
with about 30 operators per block:

- the modulation vector of each flow time comes in (``mods``, shape (groups, P)): the encode graph
  computes those of all the chunk's ODE steps in one matrix product
  (:func:`robogesture.models.onnx_runtime.modulations`); here it gets the ``+ 1`` of every scale and
  is cut with one ``Split`` per row layout (the blocks before the history: one row per group);
- LayerNorm is ONNX ``LayerNormalization``; GELU (tanh form) is ``com.microsoft.FastGelu`` with the
  bias of the layer before it;
- self- and cross-attention are ``com.microsoft.MultiHeadAttention``: Q, K, V split from one
  projection (its bias added inside the operator); the cross-attention takes the per-chunk
  keys/values as the encode graph gives them (batch, heads, keys, head_dim); the temporal biases
  (with each block's history offset) are constants.

Inputs: :func:`robogesture.models.onnx_runtime.input_names` (``velocity``); output ``v``. Measured
against the traced graph in reports/benchmarks.md; equal to :meth:`Generator.velocity` to float32
rounding (tests: ``test_models_onnx.py``).
"""

from __future__ import annotations

import numpy as np
import torch

from .dit import DiTBlock, Generator

MS = "com.microsoft"


class _Builder:
    def __init__(self) -> None:
        self.nodes: list = []
        self.inits: list = []
        self._n = 0

    def name(self, stem: str) -> str:
        self._n += 1
        return f"{stem}_{self._n}"

    def const(self, stem: str, value) -> str:
        from onnx import numpy_helper

        arr = np.ascontiguousarray(value)
        if arr.dtype == np.float64:
            arr = arr.astype(np.float32)
        n = self.name(stem)
        self.inits.append(numpy_helper.from_array(arr, n))
        return n

    def op(self, op_type: str, inputs: list[str], stem: str | None = None, outputs: int = 1, **attrs):
        from onnx import helper

        outs = [self.name(stem or op_type.lower()) for _ in range(outputs)]
        domain = MS if op_type in ("MultiHeadAttention", "FastGelu") else ""
        self.nodes.append(helper.make_node(op_type, inputs, outs, domain=domain, **attrs))
        return outs[0] if outputs == 1 else outs

    def linear(self, x: str, lin: torch.nn.Linear, stem: str, bias: bool = True) -> str:
        """x @ W^T (+ b)."""
        w = self.const(f"{stem}_w", _np(lin.weight).T)
        y = self.op("MatMul", [x, w], stem)
        if bias and lin.bias is not None:
            y = self.op("Add", [y, self.const(f"{stem}_b", _np(lin.bias))], stem)
        return y


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().float().numpy()


def build_velocity_graph(gen: Generator):
    """An ``onnx.ModelProto`` computing ``gen.velocity`` (module docstring)."""
    from onnx import TensorProto, helper

    from .onnx_runtime import OPSET, _memory_blocks, input_names

    cfg = gen.cfg
    d, D, T, heads = cfg.d_model, cfg.num_joints, cfg.chunk_frames, cfg.num_heads
    dh = d // heads
    nb, mods = cfg.num_blocks, DiTBlock.MODS
    shared = gen.shared_blocks
    memory = set(_memory_blocks(cfg))
    b = _Builder()
    ones = b.const("ones", np.ones(d, np.float32))
    eps = 1e-6

    def norm(x: str) -> str:
        return b.op("LayerNormalization", [x, ones], "ln", axis=-1, epsilon=eps)

    def modulate(x: str, shift: str, scale1: str) -> str:  # x * (1 + scale) + shift; the 1 is in scale1
        return b.op("Add", [b.op("Mul", [norm(x), scale1], "mod"), shift], "mod")

    # the rows that run the blocks before the history: one per group
    x = b.op("Gather", ["x", "firsts"], "x_g", axis=0)
    h = b.op("Add", [b.linear(x, gen.x_in, "x_in"), "x_bias"], "h")

    # the modulation of every block at this flow time (G, P), from the encode graph; + 1 on every
    # scale: per block (shift, scale, gate) x 3, then the final (shift, scale)
    ones_at = np.zeros((nb * mods + 2) * d, np.float32)
    for i in range(nb):
        for j in (1, 4, 7):
            ones_at[(i * mods + j) * d : (i * mods + j + 1) * d] = 1.0
    ones_at[(nb * mods + 1) * d :] = 1.0
    m = b.op("Add", ["mods", b.const("scale_one", ones_at)], "mods")

    def split(mtensor: str, parts: int, stem: str) -> list[str]:
        r = b.op("Reshape", [mtensor, b.const("shape", np.array([0, parts, d], np.int64))], stem)
        return b.op("Split", [r], stem, outputs=parts, axis=1) if parts > 1 else [r]  # each (rows, 1, d)

    # the blocks before the history run one row per group, the others one per row
    pieces: list[str] = []
    post = m
    if shared > 0:
        sizes = b.const("sizes", np.array([shared * mods * d, ((nb - shared) * mods + 2) * d], np.int64))
        pre, post = b.op("Split", [m, sizes], "mods", outputs=2, axis=1)
        pieces += split(pre, shared * mods, "mods_pre")
    pieces += split(b.op("Gather", [post, "rows"], "mods_rows", axis=0), (nb - shared) * mods + 2, "mods_post")

    self_bias = None
    if gen.self_bias is not None:
        self_bias = b.const("self_bias", _np(gen.self_bias)[None])  # (1, heads, T, T)

    for i, block in enumerate(gen.blocks):
        if i == shared:
            h = b.op("Gather", [h, "rows"], "h_rows", axis=0)
        s1, c1, g1, s2, c2, g2, s3, c3, g3 = pieces[i * mods : (i + 1) * mods]
        # self-attention
        a = modulate(h, s1, c1)
        qkv = block.attn.qkv
        q, k, v = b.op("Split", [b.linear(a, qkv, f"b{i}_qkv", bias=False)], f"b{i}_qkv", outputs=3, axis=-1)
        att_in = [q, k, v, b.const(f"b{i}_qkv_b", _np(qkv.bias)), ""] + ([self_bias] if self_bias is not None else [])
        y = b.op("MultiHeadAttention", att_in, f"b{i}_self", num_heads=heads)
        y = b.linear(y, block.attn.out, f"b{i}_self_out")
        h = b.op("Add", [h, b.op("Mul", [y, g1], "gate")], "res")
        # cross-attention on the per-chunk keys/values
        if i in memory:
            a = modulate(h, s2, c2)
            cb = gen._cross_bias(i)
            q = b.linear(a, block.cross.q, f"b{i}_q")
            att_in = [q, f"k{i}", f"v{i}", "", ""]
            if cb is not None:
                att_in.append(b.const(f"b{i}_cross_bias", _np(cb)[None]))
            y = b.op("MultiHeadAttention", att_in, f"b{i}_cross", num_heads=heads)
            y = b.linear(y, block.cross.out, f"b{i}_cross_out")
            h = b.op("Add", [h, b.op("Mul", [y, g2], "gate")], "res")
        # MLP
        a = modulate(h, s3, c3)
        fc1, fc2 = block.mlp.fc1, block.mlp.fc2
        y = b.linear(a, fc1, f"b{i}_fc1", bias=False)  # its bias goes into FastGelu
        y = b.op("FastGelu", [y, b.const(f"b{i}_fc1_b", _np(fc1.bias))], f"b{i}_gelu")
        y = b.linear(y, fc2, f"b{i}_fc2")
        h = b.op("Add", [h, b.op("Mul", [y, g3], "gate")], "res")
    if shared >= nb:
        h = b.op("Gather", [h, "rows"], "h_rows", axis=0)
    shift, scale1 = pieces[-2], pieces[-1]
    v = b.linear(modulate(h, shift, scale1), gen.out, "out")
    b.nodes.append(helper.make_node("Identity", [v], ["v"]))

    f32, i64 = TensorProto.FLOAT, TensorProto.INT64
    shapes = {"x": (f32, ["rows", T, D]), "firsts": (i64, ["groups"]), "rows": (i64, ["rows"])}
    shapes["x_bias"] = (f32, ["groups", T, d])
    shapes["mods"] = (f32, ["groups", (nb * mods + 2) * d])
    for i in memory:
        batch = "groups" if i < shared else "rows"
        shapes[f"k{i}"] = (f32, [batch, heads, None, dh])
        shapes[f"v{i}"] = (f32, [batch, heads, None, dh])
    inputs = [helper.make_tensor_value_info(n, *shapes[n]) for n in input_names(cfg, "velocity")]
    outputs = [helper.make_tensor_value_info("v", f32, ["rows", T, D])]
    graph = helper.make_graph(b.nodes, "velocity_fused", inputs, outputs, b.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET), helper.make_opsetid(MS, 1)])
    model.ir_version = 8
    return model
