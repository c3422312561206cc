"""Modality-eclipse diagnostics (paper, supplementary "Empirical Study on Modality Eclipse").

Three probes of whether the generator follows the audio or coasts on its motion history:

- :func:`swap_sensitivity`: on N validation samples, keep the history and swap the audio for another
  sample's (audio-swap MSE), or keep the audio and swap the history (history-swap MSE); the output
  change is the MSE against the unperturbed output, and ``ratio`` = history / audio (paper: Full 2.04,
  Only-DiT 4.57; lower is more audio-driven).
- :func:`audio_shuffle_fgd`: FGD of the generated clips against real motion with the right audio
  (``normal_fgd``) and with the audio shuffled across clips (``shuffle_fgd``); a model driven by the
  audio degrades (paper: Full +8.53).
- :func:`gradient_ratio`: G_hist = |dL/dE_hist| against G_audio = |dL/dE_audio| (paper: Full 0.55),
  aggregated from a per-batch gradient-norm function such as
  ``GestureModel.conditioning_grad_norms``; :func:`input_grad_norms` computes the same figures for
  any differentiable loss of (history, audio) tensors.

The generator is passed in as a plain callable, so these work with the inference stages of
:mod:`robogesture.models` or with anything else. A callable must be deterministic (fixed noise
seed): every probe reruns the unperturbed input and reports the difference as ``noise_floor_mse``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from robogesture.evaluation.motion_metrics import MetricError, fgd

# generate(histories (B, H, D), audio conditions (B items)) -> motion (B, T, D)
ChunkGenerator = Callable[[np.ndarray, Sequence[Any]], np.ndarray]
# generate_clips(audio_order) -> clips: clip k uses sample k's motion context and sample audio_order[k]'s audio
ClipGenerator = Callable[[np.ndarray], Sequence[np.ndarray]]


def derangement(n: int, seed: int = 0) -> np.ndarray:
    """A random permutation of range(n) with no fixed point (n >= 2), reproducible from ``seed``."""
    if n < 2:
        raise MetricError(f"a swap needs at least 2 samples, got {n}")
    rng = np.random.default_rng(seed)
    while True:
        p = rng.permutation(n)
        if not np.any(p == np.arange(n)):
            return p


def _take(items: Any, index: np.ndarray) -> Any:
    """``items`` reordered by ``index`` (arrays and tensors by fancy indexing, sequences as lists)."""
    if hasattr(items, "shape") and hasattr(items, "__getitem__") and not isinstance(items, (list, tuple)):
        try:
            return items[index]
        except (TypeError, IndexError):
            pass
    return [items[int(i)] for i in index]


def _run(generate: ChunkGenerator, hist: np.ndarray, audio: Any, batch_size: int, slots: bool = False) -> np.ndarray:
    """``generate`` over ``hist``/``audio`` in batches; with ``slots`` it also gets the batch's sample
    positions (``generate(h, a, idx)``), so a sampler can draw each position's own noise and a swap
    changes only the swapped condition, never the noise."""
    out = []
    n = len(hist)
    for s in range(0, n, batch_size):
        idx = np.arange(s, min(n, s + batch_size))
        args = (hist[idx], _take(audio, idx)) + ((idx,) if slots else ())
        y = np.asarray(generate(*args), dtype=np.float64)
        if y.ndim != 3 or y.shape[0] != len(idx):
            raise MetricError(f"generator returned shape {y.shape} for a batch of {len(idx)}")
        if not np.all(np.isfinite(y)):
            raise MetricError("generator output contains NaN or Inf")
        out.append(y)
    return np.concatenate(out, axis=0)


def _mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.square(a - b)))


@dataclass
class SwapSensitivity:
    audio_swap_mse: float
    history_swap_mse: float
    ratio: float | None  # history / audio; None when the audio swap changes nothing
    samples: int
    noise_floor_mse: float
    seed: int

    def as_dict(self) -> dict:
        return asdict(self)


def swap_sensitivity(
    generate: ChunkGenerator, histories, audios: Sequence[Any], seed: int = 0, batch_size: int = 16, slots: bool = False
) -> SwapSensitivity:
    """Audio-swap and history-swap output MSE (one fixed derangement used for both swaps).

    ``histories`` (N, H, D) are the past-motion contexts and ``audios`` N per-sample audio
    conditionings (whatever ``generate`` takes: code windows, feature arrays ...). With ``slots``,
    ``generate`` also receives the sample positions (its noise per position; see ``_run``).
    """
    hist = np.asarray(histories)
    if hist.ndim != 3:
        raise MetricError(f"histories: expected (samples, frames, joints), got {hist.shape}")
    if len(audios) != len(hist):
        raise MetricError(f"{len(hist)} histories but {len(audios)} audio conditions")
    perm = derangement(len(hist), seed)
    base = _run(generate, hist, audios, batch_size, slots)
    again = _run(generate, hist, audios, batch_size, slots)
    a_swap = _run(generate, hist, _take(audios, perm), batch_size, slots)
    h_swap = _run(generate, hist[perm], audios, batch_size, slots)
    audio_mse, hist_mse = _mse(a_swap, base), _mse(h_swap, base)
    ratio = hist_mse / audio_mse if audio_mse > 0 else None
    return SwapSensitivity(audio_mse, hist_mse, ratio, len(hist), _mse(again, base), seed)


@dataclass
class ShuffleFGD:
    normal_fgd: float
    shuffle_fgd: float
    delta: float  # shuffled - normal; larger means more audio-driven
    clips: int
    seed: int


Featurizer = Callable[[Sequence[np.ndarray]], np.ndarray]


def audio_shuffle_fgd(
    generate_clips: ClipGenerator, num_clips: int, real_features, featurize: Featurizer, seed: int = 0
) -> ShuffleFGD:
    """FGD with matched audio and with the audio shuffled across clips (a derangement from ``seed``).

    ``featurize`` maps a list of clips to FGD features (N, F) (e.g. ``MotionEncoder.clip_features``);
    ``real_features`` are the real motion's features.
    """
    normal = list(generate_clips(np.arange(num_clips)))
    shuffled = list(generate_clips(derangement(num_clips, seed)))
    if len(normal) != num_clips or len(shuffled) != num_clips:
        raise MetricError(f"generate_clips returned {len(normal)}/{len(shuffled)} clips, expected {num_clips}")
    f_norm = np.asarray(featurize(normal), np.float64)
    f_shuf = np.asarray(featurize(shuffled), np.float64)
    a, b = fgd(real_features, f_norm), fgd(real_features, f_shuf)
    return ShuffleFGD(a, b, b - a, num_clips, seed)


# ------------------------------------------------------------------------------------ gradients
def input_grad_norms(loss_fn: Callable[[Any, Any], Any], hist, audio) -> dict[str, float]:
    """G_hist and G_audio for a differentiable ``loss_fn(hist, audio)`` of two (B, ...) tensors.

    The loss is taken as given (sum it over samples so the figures do not depend on the batch
    size); the result is the per-sample L2 norm of each gradient, averaged over the batch -- the
    definition ``GestureModel.conditioning_grad_norms`` uses.
    """
    import torch

    h = torch.as_tensor(hist, dtype=torch.float32).detach().clone().requires_grad_(True)
    a = torch.as_tensor(audio, dtype=torch.float32).detach().clone().requires_grad_(True)
    with torch.enable_grad():
        loss = loss_fn(h, a)
        g_h, g_a = torch.autograd.grad(loss, [h, a], allow_unused=True)
    gh = 0.0 if g_h is None else float(g_h.flatten(1).norm(dim=1).mean())
    ga = 0.0 if g_a is None else float(g_a.flatten(1).norm(dim=1).mean())
    return {"G_hist": gh, "G_audio": ga, "ratio": gh / ga if ga > 0 else math.nan}


def _batch_size(batch: Any) -> int:
    size = getattr(batch, "size", None)
    if isinstance(size, int):
        return size
    try:
        return len(batch)
    except TypeError:
        return 1


@dataclass
class GradientRatio:
    grad_hist: float
    grad_audio: float | None  # None: the model has no audio input (Only-DiT)
    ratio: float | None
    samples: int
    batches: int


def gradient_ratio(grad_fn: Callable[[Any], Mapping[str, float]], batches: Iterable[Any]) -> GradientRatio:
    """Sample-weighted means of G_hist and G_audio over ``batches`` and their ratio (ratio of means,
    as in the paper's table: 0.134 / 0.245 = 0.55)."""
    sh = sa = 0.0
    n = nb = 0
    no_audio = False
    for batch in batches:
        g = grad_fn(batch)
        w = _batch_size(batch)
        gh, ga = float(g["G_hist"]), float(g["G_audio"])
        if not math.isfinite(gh):
            raise MetricError(f"gradient function returned G_hist = {gh}")
        if not math.isfinite(ga):
            no_audio = True
            ga = 0.0
        sh += w * gh
        sa += w * ga
        n += w
        nb += 1
    if n == 0:
        raise MetricError("gradient_ratio: no batches")
    mh, ma = sh / n, sa / n
    if no_audio:
        return GradientRatio(mh, None, None, n, nb)
    return GradientRatio(mh, ma, mh / ma if ma > 0 else None, n, nb)
