"""Acoustic onsets: the ONE definition used by the beat target and by the BC metric.

- ``onset_strength(wav, sr, fps)``: the paper's ``Norm(Onset(wav))`` channel of the beat target
  ``B_target``: librosa's spectral-flux onset envelope, max-pooled onto the motion frame grid
  (frame ``k`` covers ``[(k - 0.5) / fps, (k + 0.5) / fps)``) and scaled to [0, 1].
- ``onset_times(wav, sr)``: audio beats for Beat Consistency: ``librosa.onset.onset_detect``
  (``units="time"``) on the same envelope.

Both use a 10 ms envelope hop. librosa compiles numba functions on first use (about 15 s in a
fresh environment); ``robogesture.audio`` points ``NUMBA_CACHE_DIR`` at a user cache so later
processes reuse them.
"""

from __future__ import annotations

import math

import numpy as np

ENVELOPE_HOP_S = 0.01


def _check(wav: np.ndarray, sr: int) -> np.ndarray:
    x = np.asarray(wav, dtype=np.float32)
    if x.ndim != 1:
        raise ValueError(f"onset: expected mono 1-D audio, got shape {x.shape}")
    if sr <= 0:
        raise ValueError(f"onset: invalid sample rate {sr}")
    if x.size and not np.isfinite(x).all():
        raise ValueError("onset: audio contains NaN/Inf samples")
    return x


def onset_envelope(wav: np.ndarray, sr: int) -> tuple[np.ndarray, float]:
    """librosa onset-strength envelope and its frame rate (Hz); frame i is at time i / rate."""
    import librosa

    x = _check(wav, sr)
    hop = max(1, int(round(sr * ENVELOPE_HOP_S)))
    if x.size < hop:
        return np.zeros(0, np.float32), sr / hop
    env = librosa.onset.onset_strength(y=x, sr=sr, hop_length=hop)
    return np.asarray(env, np.float32), sr / hop


def onset_strength(wav: np.ndarray, sr: int, fps: float, n_frames: int | None = None) -> np.ndarray:
    """Onset strength per motion frame, in [0, 1]; ``n_frames`` defaults to ceil(duration * fps)."""
    x = _check(wav, sr)
    if fps <= 0:
        raise ValueError(f"onset_strength: invalid fps {fps}")
    if n_frames is None:
        n_frames = int(math.ceil(x.size / sr * fps - 1e-9))
    out = np.zeros(max(int(n_frames), 0), np.float32)
    env, rate = onset_envelope(x, sr)
    if env.size == 0 or out.size == 0:
        return out
    # envelope frame j -> motion frame round(j / rate * fps); keep the strongest onset per frame
    target = np.rint(np.arange(env.size) / rate * fps).astype(np.int64)
    keep = (target >= 0) & (target < out.size)
    np.maximum.at(out, target[keep], env[keep])
    peak = float(out.max())
    if peak > 0:
        out /= peak
    return np.clip(out, 0.0, 1.0)


def onset_times(wav: np.ndarray, sr: int) -> np.ndarray:
    """Onset times in seconds (librosa onset_detect on the envelope above, units="time")."""
    import librosa

    x = _check(wav, sr)
    env, rate = onset_envelope(x, sr)
    if env.size == 0 or not np.any(env > 0):
        return np.zeros(0, np.float64)
    hop = max(1, int(round(sr * ENVELOPE_HOP_S)))
    return np.asarray(librosa.onset.onset_detect(onset_envelope=env, sr=sr, hop_length=hop, units="time"), np.float64)
