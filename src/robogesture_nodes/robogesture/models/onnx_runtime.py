"""ONNX Runtime for the streaming stages: the same networks, less per-operator overhead.

The generator runs many small operators per chunk (batch 1-3, 30 frame tokens, d = 192), where
torch eager spends more time dispatching than multiplying. :class:`OnnxGenerator` exports the two
halves the stage calls -- :meth:`Generator.encode` (once per chunk, traced by the torch exporter)
and :meth:`Generator.velocity` (once per ODE step, written out with fused operators by
:mod:`robogesture.models.onnx_fused`) -- to ONNX graphs and runs them with ONNX Runtime; the ODE
loop and the guidance combination stay in :class:`~robogesture.models.inference.GeneratorStage`, so
steps, solver and guidance scales remain run-time choices.

Graphs are exported from the loaded weights on first use and cached under
``out/cache/onnx/<fingerprint>/`` (the fingerprint hashes the weights, the config and the exporter
versions), or ahead of time with ``robogesture export-onnx``. Both graphs take the guidance-pass
groups (:meth:`Generator.pass_groups`) as inputs, so one export serves every guidance mode.
Outputs match torch to float32 rounding (tests: ``test_models_onnx.py``).

:class:`OnnxAligner` does the same for the aligner: one graph per window length (the window of a
stage has one length, two more at most for fractional token rates), exported on first use.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .dit import Generator, GeneratorInputs
from .onnx_fused import build_velocity_graph

OPSET = 17
FORMAT = 3  # bump when the exported graphs change (3: the fused velocity graph)


class _EncodeGraph(nn.Module):
    """Generator.encode with flat tensor inputs and outputs (what the ONNX exporter traces)."""

    def __init__(self, gen: Generator) -> None:
        super().__init__()
        self.gen = gen

    def forward(self, *args: torch.Tensor) -> tuple[torch.Tensor, ...]:
        g = self.gen
        named = dict(zip(input_names(g.cfg, "encode"), args))
        inputs = GeneratorInputs(
            named["history"],
            named.get("first"),
            named.get("shallow"),
            named.get("deep"),
            named.get("global_semantic"),
            named.get("class_probs"),
            named.get("template"),
            named.get("beat"),
        )
        cond = g.encode(inputs, named["history_drop"], named["audio_drop"], (named["firsts"], named["rows"]))
        out = [cond.x_bias] + ([cond.semantic] if cond.semantic is not None else [])
        for kv in cond.kv:
            if kv is not None:
                out += list(kv)
        return (*out, modulations(g, named["taus"], cond.semantic, cond.x_bias.shape[0]))


def modulations(gen: Generator, taus: torch.Tensor, semantic: torch.Tensor | None, groups: int) -> torch.Tensor:
    """(n, G, P): the modulation of every group at each of the ``n`` flow times of a chunk
    (:meth:`Generator.modulations`, which velocity computes at every step), in one matrix product."""
    return gen.modulations(taus[:, None], semantic).expand(-1, groups, -1)


def _memory_blocks(cfg) -> list[int]:
    with_history = set(cfg.blocks_with_history())
    return [i for i in range(cfg.num_blocks) if cfg.use_audio or i in with_history]


def conditioning_names(cfg) -> list[str]:
    """The encode graph's outputs: the first block's input bias, the FiLM vector (if any), the K/V of
    every block with memory, and ``mods`` (n, G, P), the modulation at each flow time, of which a
    velocity call takes its own (G, P). The velocity graph's inputs are these but the FiLM vector."""
    names = ["x_bias"] + (["semantic"] if cfg.use_film or cfg.class_input else [])
    for i in _memory_blocks(cfg):
        names += [f"k{i}", f"v{i}"]
    return names + ["mods"]


def input_names(cfg, graph: str) -> list[str]:
    if graph == "encode":
        names = ["history"]
        if cfg.use_audio:
            names += ["first", "shallow", "deep"]
        if cfg.use_film:
            names.append("global_semantic")
        if cfg.class_input:
            names.append("class_probs")
        if cfg.template_input:
            names.append("template")
        if cfg.beat_input:
            names.append("beat")
        return names + ["history_drop", "audio_drop", "firsts", "rows", "taus"]
    cond = [n for n in conditioning_names(cfg) if n != "semantic"]  # (the FiLM vector is in mods)
    return ["x"] + cond + ["firsts", "rows"]


def _example_inputs(gen: Generator) -> tuple[tuple[torch.Tensor, ...], dict[str, torch.Tensor]]:
    """Example inputs of both graphs (3 rows in 2 groups, 3 flow times: every axis that varies,
    varies): the encode graph's in order, the velocity graph's by name (+ ``tau``, its flow time)."""
    cfg = gen.cfg
    B, H, T, D = 3, cfg.history_frames, cfg.chunk_frames, cfg.num_joints
    M = H + T
    g = torch.Generator().manual_seed(0)
    values = {
        "history": torch.randn(B, H, D, generator=g),
        "first": torch.randn(B, M, cfg.audio_dim, generator=g),
        "shallow": torch.randn(B, M, cfg.audio_dim, generator=g),
        "deep": torch.randn(B, M, cfg.audio_dim, generator=g),
        "global_semantic": torch.randn(B, cfg.semantic_dim, generator=g),
        "class_probs": torch.softmax(torch.randn(B, max(cfg.num_class_outputs, 1), generator=g), -1),
        "template": torch.zeros(B, T, 3, dtype=torch.int64),
        "beat": torch.rand(B, T, 2, generator=g),
        "history_drop": torch.tensor([False, True, True]),
        "audio_drop": torch.tensor([False, False, True]),
        "firsts": torch.tensor([0, 2]),
        "rows": torch.tensor([0, 0, 1]),
        "taus": torch.tensor([0.0, 0.25, 0.5]),
    }
    enc = tuple(values[n] for n in input_names(cfg, "encode"))
    with torch.inference_mode():
        cond = dict(zip(conditioning_names(cfg), (c.clone() for c in _EncodeGraph(gen)(*enc))))
    vel = {n: cond[n] for n in conditioning_names(cfg)}
    vel.update(
        x=torch.randn(1, T, D, generator=g).expand(B, -1, -1).contiguous(),
        tau=torch.full((B,), 0.25),
        mods=cond["mods"][1],
        firsts=values["firsts"],
        rows=values["rows"],
    )
    return enc, vel


def fingerprint(module: nn.Module) -> str:
    """Hash of a network's weights, buffers and config (and the exporter's versions): the cache key."""
    import onnx

    h = hashlib.sha256()
    h.update(
        json.dumps(
            {
                "cfg": repr(module.cfg),
                "torch": torch.__version__,
                "onnx": onnx.__version__,
                "opset": OPSET,
                "format": FORMAT,
            },
            sort_keys=True,
        ).encode()
    )
    for name, t in sorted(module.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().contiguous().numpy().tobytes())
    return h.hexdigest()[:20]


def export_generator(gen: Generator, out_dir: str | Path) -> Path:
    """Write ``encode.onnx`` and ``velocity.onnx`` (+ ``export.json``) for ``gen`` into ``out_dir``."""
    out = Path(out_dir)
    gen = gen.eval()
    enc_in, _ = _example_inputs(gen)
    cfg = gen.cfg
    t0 = time.perf_counter()
    shared = min(cfg.blocks_with_history(), default=cfg.num_blocks)  # Generator.shared_blocks
    per_group = {"firsts", "x_bias", "semantic"} | {f"{kv}{i}" for i in range(shared) for kv in "kv"}
    names = input_names(cfg, "encode")
    outputs = conditioning_names(cfg)
    # axis 0 of every tensor is the batch of guidance passes (rows) or of their groups
    axes = {n: {0: "groups" if n in per_group else "rows"} for n in names + outputs}
    axes.update(taus={0: "steps"}, mods={0: "steps", 1: "groups"})
    _export(_EncodeGraph(gen), enc_in, out / "encode.onnx", names, outputs, axes)
    _save(build_velocity_graph(gen), out / "velocity.onnx")
    meta = {
        "format": FORMAT,
        "opset": OPSET,
        "torch": torch.__version__,
        "export_s": round(time.perf_counter() - t0, 2),
    }
    (out / "export.json").write_text(json.dumps(meta, indent=1) + "\n")
    return out


def _default_cache() -> Path:
    from robogesture.paths import out_dir

    return out_dir() / "cache" / "onnx"


KEEP_EXPORTS = 32  # newest fingerprint folders kept in a cache (tests export many tiny models)


def _prune(cache: Path, keep: int = KEEP_EXPORTS) -> None:
    """Remove all but the ``keep`` most recently used fingerprint folders of ``cache``."""
    import shutil

    folders = sorted((d for d in cache.iterdir() if d.is_dir()), key=lambda d: d.stat().st_mtime, reverse=True)
    for old in folders[keep:]:
        shutil.rmtree(old, ignore_errors=True)


def _save(model, path: Path) -> None:
    """Write an ``onnx.ModelProto`` (under a temporary name, then moved: never half a file)."""
    import onnx

    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    onnx.save(model, str(tmp))
    tmp.replace(path)


def _export(
    module: nn.Module, example: tuple, path: Path, inputs: list[str], outputs: list[str], axes: dict | None = None
) -> None:
    """Trace ``module`` to ``path`` (written under a temporary name, then moved: never half a file)."""
    import warnings

    if not path.parent.is_dir():
        path.parent.mkdir(parents=True)
        _prune(path.parent.parent)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on Python-side shape arithmetic
        torch.onnx.export(
            module,
            example,
            str(tmp),
            input_names=inputs,
            output_names=outputs,
            dynamic_axes=axes or {},
            opset_version=OPSET,
            dynamo=False,
        )
    tmp.replace(path)


def _session(path: Path, num_threads: int):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = max(1, int(num_threads))
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    # idle worker threads sleep instead of spinning: the cores are shared with the other nodes
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.log_severity_level = 3
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


class OnnxGenerator:
    """The generator's encode / velocity through ONNX Runtime (numpy in, numpy out)."""

    def __init__(self, gen: Generator, num_threads: int = 1, cache_dir: str | Path | None = None) -> None:
        self.gen = gen.eval()
        self.cfg = gen.cfg
        self.directory = Path(cache_dir or _default_cache()) / fingerprint(gen)
        self.exported = False
        if not all((self.directory / f"{g}.onnx").is_file() for g in ("encode", "velocity")):
            export_generator(gen, self.directory)
            self.exported = True
        os.utime(self.directory)  # in use: the newest for the cache's pruning
        self.num_threads = int(num_threads)
        self._encode = _session(self.directory / "encode.onnx", num_threads)
        self._velocity = _session(self.directory / "velocity.onnx", num_threads)
        # the exporter drops inputs a graph does not use (encode: rows): feed what each graph has
        self._enc_names = [i.name for i in self._encode.get_inputs()]
        self._vel_names = [i.name for i in self._velocity.get_inputs()]
        self._cond_names = conditioning_names(self.cfg)

    def set_threads(self, n: int) -> None:
        if int(n) != self.num_threads:
            self.num_threads = int(n)
            self._encode = _session(self.directory / "encode.onnx", self.num_threads)
            self._velocity = _session(self.directory / "velocity.onnx", self.num_threads)

    def encode(
        self,
        inputs: GeneratorInputs,
        history_drop: torch.Tensor,
        audio_drop: torch.Tensor | None,
        groups: tuple[torch.Tensor, torch.Tensor],
        taus: list[float] | tuple[float, ...] = (0.0,),
    ) -> dict[str, np.ndarray]:
        """The conditioning of a batch of guidance passes (``inputs`` already repeated per pass),
        with the modulation at each of the chunk's flow times ``taus`` (:func:`flow.step_times`)."""
        B = inputs.history.shape[0]
        T = self.cfg.chunk_frames
        values = {
            "history": inputs.history,
            "first": inputs.first,
            "shallow": inputs.shallow,
            "deep": inputs.deep,
            "global_semantic": inputs.global_semantic,
            "class_probs": inputs.class_probs,
            "template": inputs.template if inputs.template is not None else torch.zeros(B, T, 3, dtype=torch.int64),
            "beat": inputs.beat,
            "history_drop": history_drop,
            "audio_drop": torch.zeros(B, dtype=torch.bool) if audio_drop is None else audio_drop,
            "firsts": groups[0],
            "rows": groups[1],
            "taus": torch.tensor([float(t) for t in taus], dtype=torch.float32),
        }
        feed = {n: np.ascontiguousarray(values[n].numpy()) for n in self._enc_names}
        out = dict(zip(self._cond_names, self._encode.run(None, feed)))
        out["firsts"], out["rows"] = values["firsts"].numpy(), values["rows"].numpy()
        mods = out.pop("mods")
        out["mods_at"] = {_tau_key(t): m for t, m in zip(taus, mods)}
        return out

    def velocity(self, x: np.ndarray, tau: np.ndarray, cond: dict) -> np.ndarray:
        """v at flow time ``tau`` (the same in every row: the rows are passes of one sample)."""
        mods = cond["mods_at"].get(_tau_key(tau[0]))
        if mods is None:  # a flow time encode was not told of: its modulation now (torch)
            semantic = cond.get("semantic")
            G = cond["x_bias"].shape[0]
            with torch.inference_mode():
                t = torch.tensor([float(tau[0])])
                sem = None if semantic is None else torch.from_numpy(semantic)
                mods = modulations(self.gen, t, sem, G)[0].numpy()
            cond["mods_at"][_tau_key(tau[0])] = mods
        feed = {n: cond[n] for n in self._vel_names if n not in ("x", "mods")}
        feed["x"] = np.ascontiguousarray(x, dtype=np.float32)
        feed["mods"] = mods
        return self._velocity.run(None, feed)[0]


def _tau_key(t) -> float:
    return round(float(t), 5)


ALIGNER_OUTPUTS = ("first", "shallow", "deep", "beat", "logits", "global_semantic", "pooled")


class _AlignerGraph(nn.Module):
    def __init__(self, aligner) -> None:
        super().__init__()
        self.aligner = aligner

    def forward(self, codes: torch.Tensor, code_pad: torch.Tensor, resample: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.aligner(codes, code_pad, resample)
        return tuple(getattr(out, n) for n in ALIGNER_OUTPUTS)


class OnnxAligner:
    """The aligner's forward for one window (batch 1) through ONNX Runtime.

    Called like the module with ``codes`` (1, L, K), ``code_pad`` (1, L) or None, ``resample``
    (M, L) or None; returns an :class:`~robogesture.models.aligner.AlignerOutput` of tensors. A
    window without padding is given an all-False mask (the same result: every key is attended)."""

    def __init__(self, aligner, num_threads: int = 1, cache_dir: str | Path | None = None) -> None:
        self.model = aligner.eval()
        self.cfg = aligner.cfg
        self.directory = Path(cache_dir or _default_cache()) / fingerprint(aligner)
        self.num_threads = int(num_threads)
        self.exported = False
        self._sessions: dict[int, object] = {}
        self.session(self.cfg.window_frames)  # the stage's usual window: exported (or loaded) now

    def set_threads(self, n: int) -> None:
        if int(n) != self.num_threads:
            self.num_threads = int(n)
            lengths = list(self._sessions)
            self._sessions.clear()
            for length in lengths:  # rebuilt now (from the cached files), not on the stream's next chunk
                self.session(length)

    def session(self, length: int):
        if length not in self._sessions:
            path = self.directory / f"aligner_L{length}.onnx"
            if not path.is_file():
                K, M = self.cfg.num_codebooks, self.cfg.window_motion_frames
                example = (
                    torch.zeros(1, length, K, dtype=torch.int64),
                    torch.zeros(1, length, dtype=torch.bool),
                    torch.full((M, length), 1.0 / length),
                )
                _export(
                    _AlignerGraph(self.model), example, path, ["codes", "code_pad", "resample"], list(ALIGNER_OUTPUTS)
                )
                self.exported = True
            os.utime(self.directory)  # in use: the newest for the cache's pruning
            self._sessions[length] = _session(path, self.num_threads)
        return self._sessions[length]

    def __call__(self, codes: torch.Tensor, code_pad: torch.Tensor | None = None, resample: torch.Tensor | None = None):
        from .aligner import AlignerOutput

        L = codes.shape[1]
        if codes.shape[0] != 1:
            raise ValueError("OnnxAligner runs one window at a time (batch 1)")
        if resample is None:
            if L != self.cfg.window_frames:
                raise ValueError(f"window of {L} token frames needs an explicit resample matrix")
            resample = self.model.default_resample
        pad = torch.zeros(1, L, dtype=torch.bool) if code_pad is None else code_pad
        feed = {
            "codes": codes.numpy().astype(np.int64),
            "code_pad": pad.numpy(),
            "resample": np.ascontiguousarray(resample.numpy(), dtype=np.float32),
        }
        sess = self.session(L)
        names = {i.name for i in sess.get_inputs()}
        out = dict(
            zip(
                ALIGNER_OUTPUTS,
                (torch.from_numpy(a) for a in sess.run(None, {k: v for k, v in feed.items() if k in names})),
            )
        )
        return AlignerOutput(
            out["first"],
            out["shallow"],
            out["deep"],
            out["beat"],
            out["logits"],
            out["global_semantic"],
            None,
            out["pooled"],
        )
