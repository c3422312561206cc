"""``robogesture bench`` components "aligner", "generator" and "stack" (per 1-s chunk, median/p99).

They time the streaming stages (:class:`AlignerStage`, :class:`GeneratorStage`) exactly as the
nodes call them, at the default size of config/model.yaml with the default steps and guidance.
Shipped weights in models/aligner and models/generator are used when they exist; otherwise the
networks are randomly initialised (same compute; reported as ``"weights": "random"``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import paths
from ..timing import summarize_ms, time_calls
from .aligner import Aligner
from .config import RUNTIMES, ModelConfig, load_model_config
from .dit import Generator
from .inference import AlignerFeatures, AlignerStage, GeneratorStage
from .joints import JointSpace


def _model_config() -> tuple[ModelConfig, str]:
    root = paths.project_root()
    cfg = load_model_config(paths.config_path("model.yaml"), root=root)
    tok = root / (cfg.tokenizer_config or "")
    source = str(cfg.tokenizer_config) if cfg.tokenizer_config and tok.is_file() else "model.yaml fallback values"
    return cfg, source


def _joints(num_joints: int) -> JointSpace:
    from .data_sources import default_joint_space

    return default_joint_space(num_joints)


def _aligner_stage(cfg: ModelConfig, runtime: str = "") -> tuple[AlignerStage, str]:
    shipped = paths.models_dir() / "aligner"
    inf = cfg.inference
    if (shipped / "model.safetensors").is_file():
        return AlignerStage.from_dir(shipped, inf.num_threads, inf.topk, runtime=runtime), "shipped"
    torch.manual_seed(0)
    return AlignerStage(Aligner(cfg.aligner), inf.num_threads, inf.topk, runtime=runtime), "random"


def _generator_stage(cfg: ModelConfig, runtime: str = "") -> tuple[GeneratorStage, str]:
    shipped = paths.models_dir() / "generator"
    if (shipped / "model.safetensors").is_file():
        return GeneratorStage.from_dir(shipped, {"runtime": runtime} if runtime else None), "shipped"
    torch.manual_seed(0)
    gen = Generator(cfg.generator)
    return GeneratorStage(
        gen, _joints(cfg.generator.num_joints), dataclasses.replace(cfg.inference, runtime=runtime)
    ), "random"


def _by_runtime(stages: dict[str, Any], call, repeats: int) -> dict[str, Any]:
    """Per-chunk wall time of the same stage on each runtime, calls interleaved (a drifting load hits
    all alike); ``speedup`` = torch's median / this runtime's."""
    for st in stages.values():
        for _ in range(3):
            call(st)
    times: dict[str, list[float]] = {n: [] for n in stages}
    for _ in range(repeats):
        for n, st in stages.items():
            t0 = time.perf_counter()
            call(st)
            times[n].append((time.perf_counter() - t0) * 1e3)
    base = float(np.median(times["torch"])) if "torch" in times else None
    return {
        n: {"per_chunk_ms": summarize_ms(t), "speedup": None if base is None else round(base / float(np.median(t)), 3)}
        for n, t in times.items()
    }


def generator_ab(runtimes: tuple[str, ...] = ("torch", "onnx")) -> tuple[ModelConfig, AlignerFeatures, dict]:
    """What the runtime comparisons of scripts/diagnostics step: the model config, aligner features
    of random codes (:func:`_features_for`) and the shipped (else random) generator stage per runtime."""
    cfg, _ = _model_config()
    aligner, _ = _aligner_stage(cfg)
    return cfg, _features_for(aligner, cfg), {rt: _generator_stage(cfg, rt)[0] for rt in runtimes}


def print_generator_ab(stages: dict[str, GeneratorStage], feats: AlignerFeatures, calls: int) -> dict[str, Any]:
    """Every stage reset, then :func:`_by_runtime` on one chunk step each (interleaved, as the bench);
    prints the per-chunk median, p99 and speedup against ``torch`` (if there is one) and returns them."""
    for st in stages.values():
        st.reset()
    result = _by_runtime(stages, lambda st: st.step(feats), calls)
    for n, r in result.items():
        ms, up = r["per_chunk_ms"], r["speedup"]
        print(
            f"{n:17s} per chunk median {ms['median']:6.2f} ms, p99 {ms['p99']:6.2f} ms" + (f", x{up:.2f}" if up else "")
        )
    return result


def _random_codes(cfg: ModelConfig, frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, cfg.aligner.codebook_size, size=(frames, cfg.aligner.num_codebooks))


def _timed(fn, repeats: int, warmup: int) -> tuple[dict[str, float], dict[str, float]]:
    """(wall-clock, process-CPU) summaries in ms. CPU time counts all threads of the process; on a
    busy machine it shows the work done where the wall clock also shows the waiting."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - w0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return summarize_ms(wall), summarize_ms(cpu)


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _params(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def bench_aligner(quick: bool = False) -> dict[str, Any]:
    cfg, tok_source = _model_config()
    stage, weights = _aligner_stage(cfg)
    codes = _random_codes(cfg, stage.cfg.window_frames)
    timing, cpu = _timed(lambda: stage.process_window(codes), repeats=30 if quick else 300, warmup=5)
    stages = {rt: stage if rt == stage.runtime else _aligner_stage(cfg, rt)[0] for rt in RUNTIMES}
    return {
        "per_chunk_ms": timing,
        "per_chunk_cpu_ms": cpu,
        "runtime": stage.runtime,
        "by_runtime": _by_runtime(stages, lambda st: st.process_window(codes), 30 if quick else 300),
        "load_avg_1m": _load(),
        "params": _params(stage.model),
        "weights": weights,
        "window_token_frames": stage.cfg.window_frames,
        "num_codebooks": stage.cfg.num_codebooks,
        "codebook_size": stage.cfg.codebook_size,
        "frame_rate": stage.cfg.frame_rate,
        "tokenizer_config": tok_source,
        "threads": torch.get_num_threads(),
    }


def _features_for(stage: AlignerStage, cfg: ModelConfig) -> AlignerFeatures:
    return stage.process_window(_random_codes(cfg, stage.cfg.window_frames, seed=1))


def bench_generator(quick: bool = False) -> dict[str, Any]:
    cfg, _ = _model_config()
    a_stage, _ = _aligner_stage(cfg)
    g_stage, weights = _generator_stage(cfg)
    feats = _features_for(a_stage, cfg)
    repeats = 10 if quick else 150

    def one() -> None:
        g_stage.step(feats)

    g_stage.reset()
    timing, cpu = _timed(one, repeats=repeats, warmup=3)
    inf = g_stage.cfg
    stages = {rt: g_stage if rt == g_stage.runtime else _generator_stage(cfg, rt)[0] for rt in RUNTIMES}
    for st in stages.values():
        st.reset()
    result: dict[str, Any] = {
        "per_chunk_ms": timing,
        "per_chunk_cpu_ms": cpu,
        "runtime": g_stage.runtime,
        "by_runtime": _by_runtime(stages, lambda st: st.step(feats), repeats),
        "load_avg_1m": _load(),
        "steps": inf.steps,
        "solver": inf.solver,
        "guidance": inf.guidance,
        "history_scale": inf.history_scale,
        "passes": g_stage.guidance.passes,
        "params": _params(g_stage.model),
        "weights": weights,
        "threads": torch.get_num_threads(),
    }
    if not quick:
        variants = {}
        for steps in (4, 8):
            for guidance in ("none", "history"):
                s = GeneratorStage(
                    g_stage.model,
                    g_stage.joints,
                    dataclasses.replace(inf, steps=steps, guidance=guidance, runtime=g_stage.runtime),
                )
                variants[f"steps{steps}_{guidance}"] = time_calls(lambda s=s: s.step(feats), repeats=40, warmup=2)[
                    "median"
                ]
        result["median_ms_by_variant"] = variants
    others = compare_generators()
    if others:
        result["by_model"] = _bench_models(others, feats, repeats)
    return result


def compare_generators() -> dict[str, Path]:
    """``ROBOGESTURE_BENCH_GENERATORS`` = ``name=DIR,name=DIR`` (``robogesture bench --generators``):
    generators timed side by side in the generator component."""
    spec = os.environ.get("ROBOGESTURE_BENCH_GENERATORS", "").strip()
    out: dict[str, Path] = {}
    for item in filter(None, (x.strip() for x in spec.split(","))):
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--generators: expected name=DIR items, got {item!r}")
        if not (Path(path) / "model.safetensors").is_file():
            raise ValueError(f"--generators: no trained generator in {path}")
        out[name] = Path(path)
    return out


def _bench_models(dirs: dict[str, Path], feats: AlignerFeatures, repeats: int) -> dict[str, Any]:
    """Per-chunk wall time of each generator, their calls interleaved (so drifting load hits all
    alike), each at its own exported inference settings; ``ratio`` to the first one named."""
    stages = {n: GeneratorStage.from_dir(d) for n, d in dirs.items()}
    for st in stages.values():
        st.reset()
        for _ in range(3):
            st.step(feats)
    times: dict[str, list[float]] = {n: [] for n in stages}
    for _ in range(repeats):
        for n, st in stages.items():
            t0 = time.perf_counter()
            st.step(feats)
            times[n].append((time.perf_counter() - t0) * 1e3)
    first = next(iter(stages))
    base = float(np.median(times[first]))
    return {
        n: {
            "dir": str(dirs[n]),
            "per_chunk_ms": summarize_ms(t),
            "ratio": round(float(np.median(t)) / base, 3),
            "class_input": bool(stages[n].model.cfg.class_input),
            "passes": stages[n].guidance.passes,
            "steps": stages[n].cfg.steps,
        }
        for n, t in times.items()
    }


def _speech_like(sr: int, seconds: float, seed: int = 0) -> np.ndarray:
    """Voiced, amplitude-modulated test signal (the tokenizer's cost does not depend on content)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(sr * seconds)) / sr
    f0 = 120 + 30 * np.sin(2 * np.pi * 0.7 * t)
    voiced = sum(np.sin(2 * np.pi * k * np.cumsum(f0) / sr) / k for k in range(1, 10))
    env = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * t) ** 2
    return (0.2 * env * voiced + 0.01 * rng.standard_normal(t.size)).astype(np.float32)


def bench_stack(quick: bool = False) -> dict[str, Any]:
    """Tokenizer + aligner + generator + safety filter for one 1-s chunk, streaming.

    Per chunk: 1 s of audio into the streaming tokenizer, its codes into the aligner stage, one
    generator step, the 30 frames through the filter. A part that cannot be built here (missing
    weights or module) is listed under ``missing`` and left out. With random generator weights the
    motion is the rest pose plus noise of 0.05 rad (normalisation set so), not the noise the
    untrained network would give in radians.
    """
    cfg, _ = _model_config()
    a_stage, wa = _aligner_stage(cfg)
    g_stage, wg = _generator_stage(cfg)
    missing: list[str] = []
    try:
        from robogesture.audio.tokenizer import make_tokenizer

        tokenizer = make_tokenizer()
        if (tokenizer.num_codebooks, tokenizer.codebook_size) != (a_stage.cfg.num_codebooks, a_stage.cfg.codebook_size):
            raise ValueError("tokenizer geometry differs from the aligner's")
        encoder = tokenizer.stream()
    except (FileNotFoundError, ValueError) as exc:
        missing.append(f"tokenizer ({exc})")
        encoder = None
    try:
        from robogesture.safety.filter import SafetyFilter

        safety = SafetyFilter()
        if safety.dim != g_stage.model.cfg.num_joints:
            raise ValueError("filter and generator disagree on the number of joints")
    except (FileNotFoundError, ValueError) as exc:
        missing.append(f"filter ({exc})")
        safety = None
    if wg == "random" and safety is not None:
        rest = torch.tensor(np.array(safety.cfg.rest), dtype=torch.float32)
        g_stage.model.set_normalization(rest, torch.full_like(rest, 0.05), rest)
    fr, chunk_s = a_stage.cfg.frame_rate, a_stage.chunk_seconds
    repeats = 5 if quick else 100
    warm = 3
    a_stage.reset()
    g_stage.reset()
    if safety is not None:
        safety.reset(g_stage.history[-1].astype(np.float64))
    if encoder is not None:
        sr = tokenizer.sample_rate
        audio = _speech_like(sr, (repeats + warm + 1) * chunk_s)
        per_chunk_samples = int(round(chunk_s * sr))
    else:
        codes = _random_codes(cfg, int(math.ceil((repeats + warm + 2) * chunk_s * fr)), seed=2)
    cursor = 0
    samples, parts = [], {"tokenizer": [], "aligner": [], "generator": [], "filter": []}
    for i in range(repeats + warm):
        t0 = time.perf_counter()
        if encoder is not None:
            block = audio[i * per_chunk_samples : (i + 1) * per_chunk_samples]
            rows = encoder.push(block)
        else:
            end = int(math.ceil((i + 1) * chunk_s * fr - 1e-6))
            rows, cursor = codes[cursor:end], end
        t1 = time.perf_counter()
        feats = a_stage.push(np.asarray(rows))
        t2 = time.perf_counter()
        chunks = [g_stage.step(f) for f in feats]
        t3 = time.perf_counter()
        if safety is not None:
            for c in chunks:
                safety.filter_chunk(c.positions)
        t4 = time.perf_counter()
        if i >= warm:
            samples.append((t4 - t0) * 1e3)
            for name, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                parts[name].append(dt * 1e3)
    included = [
        n
        for n, ok in (
            ("tokenizer", encoder is not None),
            ("aligner", True),
            ("generator", True),
            ("filter", safety is not None),
        )
        if ok
    ]
    return {
        "per_chunk_ms": summarize_ms(samples),
        "parts_median_ms": {n: float(np.median(v)) for n, v in parts.items() if n in included},
        "includes": included,
        "missing": missing,
        "weights": {"aligner": wa, "generator": wg},
        "threads": torch.get_num_threads(),
        "load_avg_1m": _load(),
    }


def bench_training(quick: bool = False, batch_size: int = 64, threads: int = 2) -> dict[str, Any]:
    """Training throughput (samples/s) of the default-size models on synthetic batches.

    Not a registered ``robogesture bench`` component (training is not on the robot's path); run it
    with ``python -c "from robogesture.models.bench import bench_training as b; print(b())"``.
    """
    from .config import TrainConfig
    from .synthetic import SyntheticGestureData
    from .train import DataBundle, Trainer

    cfg, _ = _model_config()
    joints = _joints(cfg.generator.num_joints)
    data = SyntheticGestureData(
        cfg.aligner, joints, utterances=max(2, batch_size // 8), seconds=12.0, batch_size=batch_size, seed=0
    )
    mean, std = data.motion_statistics()
    batch = next(data(0))
    out: dict[str, Any] = {"batch_size": batch_size, "threads": threads}
    import tempfile

    for name, kw in (
        ("stage1", {"stage": 1}),
        ("stage2", {"stage": 2}),
        ("stage2_frozen_aligner", {"stage": 2, "freeze_aligner": True}),
    ):
        train_cfg = TrainConfig(max_steps=100, batch_size=batch_size, num_threads=threads, val_batches=0, **kw)
        with tempfile.TemporaryDirectory() as tmp:
            trainer = Trainer(
                cfg,
                train_cfg,
                DataBundle(data, joints, None, (mean, std, mean)),
                tmp,
                progress=False,
            )
            timing, cpu = _timed(lambda t=trainer: t.train_step(batch), repeats=3 if quick else 10, warmup=1)
        out[name] = {
            "ms_per_step": timing,
            "cpu_ms_per_step": cpu,
            "samples_per_s": batch_size / (timing["median"] / 1e3),
            "samples_per_cpu_s": batch_size / (cpu["median"] / 1e3),
        }
    out["load_avg_1m"] = _load()
    return out
