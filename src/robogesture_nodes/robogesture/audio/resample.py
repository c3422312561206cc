"""Sample format conversion, mono mixing and (streaming) resampling.

Resampling uses libsoxr (the ``soxr`` package, a dependency of librosa). Its streaming resampler
compensates its own filter delay, so resampling a signal block by block gives exactly the samples
of resampling it in one go: the audio timeline is preserved.
"""

from __future__ import annotations

import numpy as np
import soxr

QUALITY = "HQ"


def to_float32(samples: np.ndarray) -> np.ndarray:
    """PCM of any common dtype -> float32 in [-1, 1] scale (integers are scaled, floats kept)."""
    a = np.asarray(samples)
    if a.dtype == np.float32:
        return a
    if a.dtype.kind == "f":
        return a.astype(np.float32)
    if a.dtype == np.int16:
        return a.astype(np.float32) / 32768.0
    if a.dtype == np.int32:
        return (a.astype(np.float64) / 2147483648.0).astype(np.float32)
    if a.dtype == np.uint8:
        return (a.astype(np.float32) - 128.0) / 128.0
    if a.dtype.kind in "iu":
        info = np.iinfo(a.dtype)
        return (a.astype(np.float64) / max(abs(info.min), info.max)).astype(np.float32)
    raise TypeError(f"unsupported sample dtype {a.dtype}")


def to_mono(samples: np.ndarray) -> tuple[np.ndarray, int]:
    """Average the channels of a ``(frames, channels)`` array; returns (mono, channels).

    A 1-D array is already mono. A 2-D array is read as ``(frames, channels)`` (the soundfile and
    sounddevice layout).
    """
    a = np.asarray(samples)
    if a.ndim == 1:
        return a, 1
    if a.ndim != 2:
        raise ValueError(f"audio must be 1-D or (frames, channels), got shape {a.shape}")
    if a.shape[1] == 1:
        return a[:, 0], 1
    return a.mean(axis=1, dtype=np.float64).astype(a.dtype if a.dtype.kind == "f" else np.float32), a.shape[1]


def resample(samples: np.ndarray, in_rate: int, out_rate: int) -> np.ndarray:
    """Resample a whole mono float32 clip (identical to streaming it through StreamResampler)."""
    x = np.ascontiguousarray(samples, dtype=np.float32)
    if in_rate == out_rate:
        return x
    return soxr.resample(x, in_rate, out_rate, quality=QUALITY).astype(np.float32, copy=False)


class StreamResampler:
    """Block-by-block mono resampler; ``flush()`` returns the samples still held at the end."""

    def __init__(self, in_rate: int, out_rate: int) -> None:
        if in_rate <= 0 or out_rate <= 0:
            raise ValueError(f"sample rates must be positive, got {in_rate} -> {out_rate}")
        self.in_rate = int(in_rate)
        self.out_rate = int(out_rate)
        self._stream = None
        if self.in_rate != self.out_rate:
            self._stream = soxr.ResampleStream(self.in_rate, self.out_rate, 1, dtype="float32", quality=QUALITY)

    @property
    def passthrough(self) -> bool:
        return self._stream is None

    def process(self, samples: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(samples, dtype=np.float32)
        if self._stream is None:
            return x
        return self._stream.resample_chunk(x)

    def flush(self) -> np.ndarray:
        if self._stream is None:
            return np.zeros(0, np.float32)
        out = self._stream.resample_chunk(np.zeros(0, np.float32), last=True)
        self._stream = soxr.ResampleStream(self.in_rate, self.out_rate, 1, dtype="float32", quality=QUALITY)
        return out
