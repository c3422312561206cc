"""Tokenizer backends behind one interface, chosen by ``backend`` in config/tokenizer.yaml.

    tok = make_tokenizer()                 # the configured backend ("rvq_mel" by default)
    tok = make_tokenizer({"backend": "mimi", "mimi": {"weights": "/path/mimi.safetensors"}})
    spec = tokenizer_spec()                # frame rate, codebooks ... without loading weights

Backends: ``rvq_mel`` (the project's embedded residual VQ over causal log-mel, 16 kHz, 50 Hz,
8 x 256), ``whisper_rvq`` (3 semantic codebooks over whisper-base encoder states + 5 of rvq_mel's,
16 kHz, 50 Hz, 8 x 256, codes in 1 s blocks) and ``mimi`` (moshi's Mimi, 24 kHz, 12.5 Hz, 8 x 2048). Consumers such as
the aligner size themselves from ``tokenizer_spec`` so a backend switch is one config value.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

from ... import paths
from ...config_files import deep_merge, read_mapping
from .base import StreamingEncoder, StreamState, Tokenizer, TokenizerSpec

BACKENDS = ("rvq_mel", "whisper_rvq", "mimi")
CONFIG_NAME = "tokenizer.yaml"

DEFAULT_CONFIG: dict[str, Any] = {
    "backend": "rvq_mel",
    "rvq_mel": {"model_dir": "models/tokenizer_rvq"},
    "whisper_rvq": {"model_dir": "models/tokenizer_whisper_rvq", "threads": 1},
    "mimi": {"weights": None, "num_codebooks": 8, "device": "cpu", "threads": 1},
}

__all__ = [
    "BACKENDS",
    "StreamState",
    "StreamingEncoder",
    "Tokenizer",
    "TokenizerSpec",
    "load_config",
    "make_tokenizer",
    "tokenizer_spec",
]


def load_config(config: dict | str | Path | None = None) -> dict[str, Any]:
    """The tokenizer config: defaults, overridden by config/tokenizer.yaml (or the given dict/file)."""
    if config is None:
        try:
            config = paths.config_path(CONFIG_NAME)
        except FileNotFoundError:
            return copy.deepcopy(DEFAULT_CONFIG)
    if isinstance(config, (str, Path)):
        config, _ = read_mapping(config)
    merged = deep_merge(DEFAULT_CONFIG, dict(config))
    backend = merged.get("backend")
    if backend not in BACKENDS:
        raise ValueError(f"tokenizer backend {backend!r} is not one of {BACKENDS}")
    return merged


def make_tokenizer(config: dict | str | Path | None = None) -> Tokenizer:
    """Build the configured backend (loads its weights)."""
    cfg = load_config(config)
    backend = cfg["backend"]
    if backend == "rvq_mel":
        from .rvq_mel import RvqMelTokenizer

        return RvqMelTokenizer.load(paths.resolve(cfg["rvq_mel"]["model_dir"]))
    if backend == "whisper_rvq":
        from .whisper_rvq import WhisperRvqTokenizer

        w = cfg["whisper_rvq"]
        return WhisperRvqTokenizer.load(paths.resolve(w["model_dir"]), int(w.get("threads", 1)))
    from .mimi import MimiTokenizer

    m = cfg["mimi"]
    if not m.get("weights"):
        raise ValueError(
            "tokenizer backend 'mimi' needs mimi.weights: a local Mimi safetensors file "
            "(tokenizer-e351c8d8-checkpoint125.safetensors); see docs/AUDIO.md"
        )
    return MimiTokenizer(
        paths.resolve(m["weights"]), int(m.get("num_codebooks", 8)), m.get("device", "cpu"), m.get("threads")
    )


def tokenizer_spec(config: dict | str | Path | None = None) -> TokenizerSpec:
    """The configured backend's geometry, read from its config (no weights loaded)."""
    cfg = load_config(config)
    if cfg["backend"] == "rvq_mel":
        model_dir = paths.resolve(cfg["rvq_mel"]["model_dir"])
        path = model_dir / "config.json"
        if not path.is_file():
            raise FileNotFoundError(f"rvq_mel tokenizer config not found: {path}")
        c = json.loads(path.read_text())
        return TokenizerSpec(
            "rvq_mel", int(c["sample_rate"]), int(c["hop"]), int(c["num_codebooks"]), int(c["codebook_size"])
        )
    if cfg["backend"] == "whisper_rvq":
        path = paths.resolve(cfg["whisper_rvq"]["model_dir"]) / "config.json"
        if not path.is_file():
            raise FileNotFoundError(f"whisper_rvq tokenizer config not found: {path}")
        c = json.loads(path.read_text())
        return TokenizerSpec(
            "whisper_rvq", int(c["sample_rate"]), int(c["frame_size"]), int(c["num_codebooks"]), int(c["codebook_size"])
        )
    from .mimi import CODEBOOK_SIZE, FRAME_SIZE, SAMPLE_RATE

    return TokenizerSpec("mimi", SAMPLE_RATE, FRAME_SIZE, int(cfg["mimi"].get("num_codebooks", 8)), CODEBOOK_SIZE)
