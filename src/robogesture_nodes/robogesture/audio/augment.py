"""Speech augmentation so models trained on TTS do not learn one voice or one room.

``augment(wav, sr, rng)`` applies a random chain: speed and pitch together (resampling, like a tape
running faster or slower), gain, additive white or pink noise at a random SNR, a simple synthetic
room (exponentially decaying noise impulse response) and random leading/trailing pauses. Each
step is also available on its own, and :func:`telephone` (an 8 kHz phone line) for tests. Output stays float32 at
``sr``, peak below 1.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from .resample import resample


def change_speed(wav: np.ndarray, sr: int, factor: float) -> np.ndarray:
    """Play ``factor`` times faster (pitch rises by the same ratio)."""
    if factor <= 0:
        raise ValueError("speed factor must be positive")
    return resample(wav, int(round(sr * factor)), sr)


def add_noise(wav: np.ndarray, rng: np.random.Generator, snr_db: float, colour: str = "white") -> np.ndarray:
    noise = rng.standard_normal(wav.size)
    if colour == "pink":  # 1/f power: shape white noise in the frequency domain
        spec = np.fft.rfft(noise)
        f = np.arange(spec.size, dtype=np.float64)
        f[0] = 1.0
        noise = np.fft.irfft(spec / np.sqrt(f), n=wav.size)
    p_sig = float(np.mean(wav.astype(np.float64) ** 2)) or 1e-10
    p_noise = float(np.mean(noise**2)) or 1e-10
    scale = np.sqrt(p_sig / (p_noise * 10 ** (snr_db / 10)))
    return (wav + scale * noise).astype(np.float32)


def room_impulse(sr: int, rng: np.random.Generator, rt60: float) -> np.ndarray:
    """Direct path plus exponentially decaying noise reaching -60 dB at ``rt60`` seconds."""
    n = max(1, int(rt60 * sr))
    t = np.arange(n) / sr
    tail = rng.standard_normal(n) * np.exp(-6.9078 * t / rt60)
    tail[: int(0.003 * sr)] = 0.0  # a few ms before the first reflections
    ir = 0.3 * tail / (np.sqrt(np.sum(tail**2)) + 1e-9)
    ir[0] = 1.0
    return ir.astype(np.float32)


def add_reverb(wav: np.ndarray, sr: int, rng: np.random.Generator, rt60: float) -> np.ndarray:
    wet = fftconvolve(wav, room_impulse(sr, rng, rt60))[: wav.size]
    return wet.astype(np.float32)


def telephone(wav: np.ndarray, sr: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """A narrowband phone line: 8 kHz, the 300-3400 Hz band, 8-bit mu-law, a little line noise.
    Returns float32 at 8000 Hz (peak 0.5)."""
    y = resample(np.asarray(wav, np.float64), sr, 8000)
    spec = np.fft.rfft(y)
    f = np.fft.rfftfreq(y.size, 1 / 8000)
    spec[(f < 300) | (f > 3400)] = 0
    y = np.fft.irfft(spec, y.size)
    y = 0.5 * y / (np.abs(y).max() + 1e-9)
    if rng is not None:
        y = y + 0.003 * rng.standard_normal(y.size)
    mu = 255.0
    code = np.round(np.sign(y) * np.log1p(mu * np.abs(np.clip(y, -1, 1))) / np.log1p(mu) * 127) / 127
    return (np.sign(code) * np.expm1(np.abs(code) * np.log1p(mu)) / mu).astype(np.float32)


def augment(wav: np.ndarray, sr: int, rng: np.random.Generator) -> np.ndarray:
    """One random augmentation of a speech clip (see the module docstring)."""
    x = np.asarray(wav, dtype=np.float32)
    if rng.random() < 0.8:
        x = change_speed(x, sr, float(rng.uniform(0.88, 1.12)))
    if rng.random() < 0.5:
        x = add_reverb(x, sr, rng, float(rng.uniform(0.15, 0.7)))
    pre = np.zeros(int(rng.uniform(0.0, 0.4) * sr), np.float32)
    post = np.zeros(int(rng.uniform(0.0, 0.4) * sr), np.float32)
    x = np.concatenate([pre, x, post])
    if rng.random() < 0.6:
        x = add_noise(x, rng, float(rng.uniform(12.0, 40.0)), str(rng.choice(["white", "pink"])))
    peak = float(np.max(np.abs(x))) or 1.0
    gain_db = float(rng.uniform(-20.0, 0.0))
    return (x / peak * 0.95 * 10 ** (gain_db / 20)).astype(np.float32)
