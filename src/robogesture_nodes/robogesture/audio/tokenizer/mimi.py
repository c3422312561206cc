"""``mimi``: Kyutai's Mimi codec (the paper's tokenizer) through moshi's real loader.

24 kHz audio, 80 ms frames (1920 samples, 12.5 Hz), 8 of its 32 residual codebooks of 2048
(the first one distilled from WavLM, the others acoustic). The weights are a local file loaded by
``moshi.models.loaders.get_mimi(path)``: nothing is downloaded. With pretrained weights (from a
Hugging Face cache: ``kyutai/moshiko-pytorch-bf16``, file
``tokenizer-e351c8d8-checkpoint125.safetensors``) set ``mimi.weights`` in config/tokenizer.yaml.

Streaming uses Mimi's own streaming context (one open stream per loaded model); ``encode`` runs
the whole clip without it. The two are not guaranteed to agree bit for bit: the offline path
runs the convolutions and the transformer over the whole sequence, the streaming path frame by
frame, and a tiny float difference can flip a nearest-codeword choice (most likely in the later,
finer codebooks whose residuals are small). Measured with random weights on 2-4 s of speech and
noise: 100 % equal codes in all 8 codebooks; the test asserts >= 90 % on the first.

``make_random_weights(path)`` writes a Mimi weights file with random, non-zero codebooks placed on
the distribution of the random encoder's latents, so tests and the benchmark exercise the real
loader and codes that vary from frame to frame without pretrained weights.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .base import Tokenizer, TokenizerSpec

SAMPLE_RATE = 24000
FRAME_SIZE = 1920
CODEBOOK_SIZE = 2048
MAX_CODEBOOKS = 32


def load_mimi(weights: str | Path, num_codebooks: int = 8, device: str = "cpu"):
    """The moshi MimiModel from a local weights file (safetensors or a moshi checkpoint)."""
    try:
        from moshi.models import loaders
    except ImportError as exc:
        raise RuntimeError(
            "the mimi tokenizer needs the moshi package (pip install --no-deps moshi==0.2.13, "
            "then einops sentencepiece 'sphn<0.3' 'huggingface-hub<1.0' safetensors)"
        ) from exc
    path = Path(weights).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"Mimi weights not found: {path}. Point mimi.weights in config/tokenizer.yaml at a local "
            "tokenizer-e351c8d8-checkpoint125.safetensors (see docs/AUDIO.md)"
        )
    if not 1 <= num_codebooks <= MAX_CODEBOOKS:
        raise ValueError(f"mimi num_codebooks must be in 1..{MAX_CODEBOOKS}")
    model = loaders.get_mimi(str(path), device=device, num_codebooks=num_codebooks)
    model.eval()
    return model


class _MimiStream:
    """An open Mimi streaming context (the backend state of a StreamingEncoder)."""

    def __init__(self, model) -> None:
        self.context = model.streaming(1)
        self.context.__enter__()
        self.open = True

    def close(self) -> None:
        if self.open:
            self.context.__exit__(None, None, None)
            self.open = False


class MimiTokenizer(Tokenizer):
    def __init__(self, weights: str | Path, num_codebooks: int = 8, device: str = "cpu", threads: int | None = None):
        import torch

        if threads:
            torch.set_num_threads(int(threads))
        self.device = device
        self.model = load_mimi(weights, num_codebooks, device)
        if int(self.model.sample_rate) != SAMPLE_RATE or int(self.model.frame_size) != FRAME_SIZE:
            raise RuntimeError(f"unexpected Mimi geometry: {self.model.sample_rate} Hz, frame {self.model.frame_size}")
        self.weights = Path(weights)
        self._active: _MimiStream | None = None
        self.spec = TokenizerSpec(
            "mimi", SAMPLE_RATE, FRAME_SIZE, int(self.model.num_codebooks), int(self.model.cardinality)
        )

    def _run(self, wav: np.ndarray) -> np.ndarray:
        import torch

        x = torch.from_numpy(np.ascontiguousarray(wav, dtype=np.float32)).to(self.device)[None, None]
        with torch.no_grad():
            codes = self.model.encode(x)  # (1, K, frames)
        return codes[0].T.contiguous().cpu().numpy().astype(np.int32)

    def _encode_offline(self, wav: np.ndarray) -> np.ndarray:
        if self._active is not None and self._active.open:
            # the model is inside a stream: run this clip with the streaming states set aside
            saved = _detach_streaming(self.model)
            try:
                return self._run(wav)
            finally:
                _restore_streaming(saved)
        return self._run(wav)

    def new_state(self) -> _MimiStream:
        if self._active is not None and self._active.open:
            raise RuntimeError("a Mimi model serves one stream at a time: reset() or close() the open one first")
        self._active = _MimiStream(self.model)
        return self._active

    def close_state(self, state: Any) -> None:
        if isinstance(state, _MimiStream):
            state.close()
            if self._active is state:
                self._active = None

    def encode_frames(self, state: _MimiStream, frames: np.ndarray) -> np.ndarray:
        if not state.open:
            raise RuntimeError("this Mimi stream was closed")
        return self._run(frames.reshape(-1))


def _detach_streaming(model) -> list[tuple[Any, Any]]:
    saved: list[tuple[Any, Any]] = []

    def take(_name, module):
        saved.append((module, module._streaming_state))
        module._streaming_state = None

    model._apply_named_streaming(take)
    return saved


def _restore_streaming(saved: list[tuple[Any, Any]]) -> None:
    for module, state in saved:
        module._streaming_state = state


def make_random_weights(path: str | Path, seed: int = 0) -> Path:
    """Write random Mimi weights with non-zero, data-placed codebooks to ``path`` (safetensors).

    The network keeps moshi's random initialisation; every codebook of every quantiser is set to
    random points around the distribution of the (residual) latents of a calibration signal, stage
    after stage, and marked initialised, so codes vary with the input.
    """
    import torch
    from moshi.models import loaders
    from safetensors.torch import save_file

    gen = torch.Generator().manual_seed(int(seed))
    torch.manual_seed(int(seed))
    model = loaders.get_mimi(None, device="cpu", num_codebooks=MAX_CODEBOOKS)
    model.eval()
    rng = np.random.default_rng(seed)
    t = np.arange(SAMPLE_RATE * 2) / SAMPLE_RATE
    calib = 0.2 * rng.standard_normal(t.size) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) + 0.2 * np.sin(
        2 * np.pi * (100 + 400 * t) * t
    )
    x = torch.from_numpy(calib.astype(np.float32))[None, None]
    with torch.no_grad():
        emb = model._encode_to_unquantized_latent(x)  # (1, D, T)
        for rvq in (model.quantizer.rvq_first, model.quantizer.rvq_rest):
            residual = rvq.input_proj(emb)
            for layer in rvq.vq.layers:
                r = layer.project_in(residual.transpose(1, 2))  # (1, T, d)
                flat = r.reshape(-1, r.shape[-1])
                mu, sigma = flat.mean(0), flat.std(0).clamp(min=1e-6)
                cb = layer._codebook
                entries = mu + sigma * torch.randn(cb.codebook_size, flat.shape[-1], generator=gen)
                cb.cluster_usage.fill_(1.0)
                cb.embedding_sum.copy_(entries)
                cb._initialized.fill_(1.0)
                cb.register_buffer("_embedding", None, persistent=False)
                codes = layer.encode(residual)
                residual = residual - layer.decode(codes)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_file({k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}, str(path))
    return path
