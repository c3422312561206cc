"""``robogesture bench --only tokenizer``: streaming encode latency of one frame per backend.

Result: ``{"<backend>": {"frame_ms": .., "per_frame_ms": {"median": .., "p99": ..}, ...}}``. The
rvq_mel backend is the shipped model; mimi uses random weights written to a temporary folder and
loaded through moshi's real loader (its speed does not depend on the weight values).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..timing import time_calls


def _speech_like(sr: int, seconds: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(int(sr * seconds)) / sr
    env = 0.5 + 0.5 * np.sin(2 * np.pi * 4 * t) ** 2
    f0 = 120 + 30 * np.sin(2 * np.pi * 0.7 * t)
    voiced = sum(np.sin(2 * np.pi * k * np.cumsum(f0) / sr) / k for k in range(1, 12))
    return (0.2 * env * voiced + 0.02 * rng.standard_normal(t.size)).astype(np.float32)


def _bench_stream(tok, reps: int, warmup: int) -> dict:
    wav = _speech_like(tok.sample_rate, (reps + warmup + 1) * tok.frame_size / tok.sample_rate)
    frames = wav[: (reps + warmup) * tok.frame_size].reshape(-1, tok.frame_size)
    enc = tok.stream()
    it = iter(frames)
    stats = time_calls(lambda: enc.push(next(it)), repeats=reps, warmup=warmup)
    enc.close()
    return {
        "frame_ms": round(1e3 * tok.frame_size / tok.sample_rate, 3),
        "sample_rate": tok.sample_rate,
        "num_codebooks": tok.num_codebooks,
        "codebook_size": tok.codebook_size,
        "per_frame_ms": {k: round(v, 4) if isinstance(v, float) else v for k, v in stats.items()},
        "realtime_factor": round(stats["median"] / (1e3 * tok.frame_size / tok.sample_rate), 4),
    }


def _bench_blocks(tok, reps: int, warmup: int) -> dict:
    """A block tokenizer: the cost of pushing one block's audio (all of its codes come out)."""
    n = tok.block_frames
    wav = _speech_like(tok.sample_rate, (reps + warmup + 1) * n * tok.frame_size / tok.sample_rate)
    blocks = wav[: (reps + warmup) * n * tok.frame_size].reshape(-1, n * tok.frame_size)
    enc = tok.stream()
    it = iter(blocks)
    stats = time_calls(lambda: enc.push(next(it)), repeats=reps, warmup=warmup)
    enc.close()
    block_ms = 1e3 * n * tok.frame_size / tok.sample_rate
    return {
        "frame_ms": round(1e3 * tok.frame_size / tok.sample_rate, 3),
        "block_frames": n,
        "sample_rate": tok.sample_rate,
        "num_codebooks": tok.num_codebooks,
        "codebook_size": tok.codebook_size,
        "per_block_ms": {k: round(v, 4) if isinstance(v, float) else v for k, v in stats.items()},
        "realtime_factor": round(stats["median"] / block_ms, 4),
    }


def bench_tokenizers(quick: bool = False) -> dict:
    import os

    import torch

    from .tokenizer import load_config, make_tokenizer
    from .tokenizer.mimi import MimiTokenizer, make_random_weights

    out: dict = {}
    try:
        tok = make_tokenizer({"backend": "rvq_mel"})
        out["rvq_mel"] = _bench_stream(tok, reps=100 if quick else 1000, warmup=20)
    except (FileNotFoundError, ValueError) as exc:
        out["rvq_mel"] = {"error": str(exc)}
    try:
        tok = make_tokenizer({"backend": "whisper_rvq"})
        out["whisper_rvq"] = _bench_blocks(tok, reps=5 if quick else 50, warmup=2)
        out["whisper_rvq"]["threads"] = int(load_config()["whisper_rvq"].get("threads", 1))
    except (FileNotFoundError, ValueError, ImportError) as exc:
        out["whisper_rvq"] = {"error": str(exc)}
    threads_before = torch.get_num_threads()
    threads = int(load_config()["mimi"].get("threads") or threads_before)  # as the node would run it
    try:
        with tempfile.TemporaryDirectory(prefix="rg_mimi_") as tmp:
            path = make_random_weights(Path(tmp) / "mimi_random.safetensors", seed=0)
            mimi = MimiTokenizer(path, num_codebooks=8, threads=threads)
            out["mimi"] = _bench_stream(mimi, reps=10 if quick else 50, warmup=3)
            out["mimi"]["weights"] = "random (moshi get_mimi through a temporary safetensors file)"
            out["mimi"]["torch_threads"] = threads
    except (ImportError, RuntimeError) as exc:
        out["mimi"] = {"error": str(exc)}
    finally:
        torch.set_num_threads(threads_before)
    # other processes on a small machine change these numbers a lot: record how busy it was
    for entry in out.values():
        entry["load_avg_1m"] = round(os.getloadavg()[0], 2)
    return out
