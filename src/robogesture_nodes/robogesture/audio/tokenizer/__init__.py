"""Tokenizer backends behind one interface, chosen by ``backend`` in config/tokenizer.yaml.

    tok = make_tokenizer()                 # the configured backend ("rvq_mel" by default)
    tok = make_tokenizer({"backend": "mimi", "mimi": {"weights": "/path/mimi.safetensors"}})
    spec = tokenizer_spec()                # frame rate, codebooks ... without loading weights

Backends: ``rvq_mel`` (the project's embedded residual VQ over causal log-mel, 16 kHz, 50 Hz,
8 x 256), ``whisper_rvq`` (3 semantic codebooks over whisper-base encoder states + 5 of rvq_mel's,
16 kHz, 50 Hz, 8 x 256, codes in 1 s blocks) and ``mimi`` (moshi's Mimi, 24 kHz, 12.5 Hz, 8 x 2048). Consumers such as the aligner
size themselves from ``tokenizer_spec`` so a backend switch is one config value.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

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
    merged = copy.deepcopy(DEFAULT_CONFIG)
    if config is None:
        from ... import paths

        try:
            config = paths.config_path(CONFIG_NAME)
        except FileNotFoundError:
            return merged
    if isinstance(config, (str, Path)):
        import yaml

        config = yaml.safe_load(Path(config).read_text()) or {}
    for key, value in dict(config).items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key].update(value)
        else:
            merged[key] = value
    backend = merged.get("backend")
    if backend not in BACKENDS:
        raise ValueError(f"tokenizer backend {backend!r} is not one of {BACKENDS}")
    return merged


def _resolve(path: str | Path) -> Path:
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    from ... import paths

    return paths.project_root() / p


def make_tokenizer(config: dict | str | Path | None = None) -> Tokenizer:
    """Build the configured backend (loads its weights)."""
    cfg = load_config(config)
    backend = cfg["backend"]
    if backend == "rvq_mel":
        from .rvq_mel import RvqMelTokenizer

        return RvqMelTokenizer.load(_resolve(cfg["rvq_mel"]["model_dir"]))
    if backend == "whisper_rvq":
        from .whisper_rvq import WhisperRvqTokenizer

        w = cfg["whisper_rvq"]
        return WhisperRvqTokenizer.load(_resolve(w["model_dir"]), int(w.get("threads", 1)))
    from .mimi import MimiTokenizer

    m = cfg["mimi"]
    if not m.get("weights"):
        raise ValueError(
            "tokenizer backend 'mimi' needs mimi.weights: a local Mimi safetensors file "
            "(tokenizer-e351c8d8-checkpoint125.safetensors); see docs/AUDIO.md"
        )
    return MimiTokenizer(_resolve(m["weights"]), int(m.get("num_codebooks", 8)), m.get("device", "cpu"), m.get("threads"))


def tokenizer_spec(config: dict | str | Path | None = None) -> TokenizerSpec:
    """The configured backend's geometry, read from its config (no weights loaded)."""
    cfg = load_config(config)
    if cfg["backend"] == "rvq_mel":
        model_dir = _resolve(cfg["rvq_mel"]["model_dir"])
        path = model_dir / "config.json"
        if not path.is_file():
            raise FileNotFoundError(f"rvq_mel tokenizer config not found: {path}")
        c = json.loads(path.read_text())
        return TokenizerSpec("rvq_mel", int(c["sample_rate"]), int(c["hop"]), int(c["num_codebooks"]), int(c["codebook_size"]))
    if cfg["backend"] == "whisper_rvq":
        path = _resolve(cfg["whisper_rvq"]["model_dir"]) / "config.json"
        if not path.is_file():
            raise FileNotFoundError(f"whisper_rvq tokenizer config not found: {path}")
        c = json.loads(path.read_text())
        return TokenizerSpec("whisper_rvq", int(c["sample_rate"]), int(c["frame_size"]), int(c["num_codebooks"]),
                             int(c["codebook_size"]))  # fmt: skip
    from .mimi import CODEBOOK_SIZE, FRAME_SIZE, SAMPLE_RATE

    return TokenizerSpec("mimi", SAMPLE_RATE, FRAME_SIZE, int(cfg["mimi"].get("num_codebooks", 8)), CODEBOOK_SIZE)
