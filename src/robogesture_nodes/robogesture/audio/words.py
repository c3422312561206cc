"""Words of a text and where they lie in speech: the word tokenization and word-time helpers.

:func:`text_words` is how the whole project counts words (the TTS engines' word lists, script tags,
splits, dialogue), so a word index means the same thing everywhere. The helpers below turn word
starts into (start, end) times: a word ends at the last voiced 10 ms frame before the next word.
"""

from __future__ import annotations

import re

import numpy as np

WORD_RE = re.compile(r"[\w'’\-]+", re.UNICODE)


def text_words(text: str) -> list[str]:
    """The words of ``text`` as the word lists of both TTS engines count them."""
    return WORD_RE.findall(text)


def word_spans(text: str) -> list[tuple[str, int, int]]:
    """``(word, first character, end character)`` of each word of ``text`` (:func:`text_words` order)."""
    return [(m.group(0), m.start(), m.end()) for m in WORD_RE.finditer(text)]


def voicing_floor(samples: np.ndarray) -> float:
    """The RMS below which a 10 ms frame counts as silent: 40 dB below the peak."""
    peak = float(np.max(np.abs(samples))) if samples.size else 0.0
    return max(peak * 0.01, 1e-5)


def voiced_end(samples: np.ndarray, sr: int, start: int, stop: int, floor: float) -> int:
    """Index just after the last 10 ms frame in samples[start:stop] whose RMS exceeds floor."""
    hop = max(1, sr // 100)
    seg = samples[start:stop]
    n = len(seg) // hop
    if n == 0:
        return stop
    rms = np.sqrt(np.mean(seg[: n * hop].reshape(n, hop).astype(np.float64) ** 2, axis=1))
    voiced = np.nonzero(rms > floor)[0]
    if voiced.size == 0:
        return min(stop, start + hop)
    return start + (int(voiced[-1]) + 1) * hop


def ends_from_starts(samples: np.ndarray, sr: int, starts: list[int]) -> list[int]:
    """Word ends: the last voiced frame before the next word's start (or the audio's end)."""
    floor = voicing_floor(samples)
    bounds = [*starts[1:], len(samples)]
    return [max(s, voiced_end(samples, sr, s, b, floor)) for s, b in zip(starts, bounds)]


def voiced_extent(samples: np.ndarray, sr: int, peak: float) -> tuple[int, int]:
    """First and end sample of the voiced part (10 ms frames above 1 % of ``peak``); all of it if none."""
    hop = max(1, sr // 100)
    n = len(samples) // hop
    if n == 0 or peak <= 0:
        return 0, len(samples)
    rms = np.sqrt(np.mean(samples[: n * hop].reshape(n, hop).astype(np.float64) ** 2, axis=1))
    voiced = np.nonzero(rms > peak * 0.01)[0]
    if voiced.size == 0:
        return 0, len(samples)
    return int(voiced[0]) * hop, (int(voiced[-1]) + 1) * hop


def sanitize_words(words: list[tuple[str, float, float]], duration: float) -> list[tuple[str, float, float]]:
    """Word times made consistent: starts non-decreasing, ``start <= end``, all inside ``[0, duration]``."""
    out: list[tuple[str, float, float]] = []
    last = 0.0
    for w, s, e in words:
        s = float(min(max(s, last), duration))
        e = float(min(max(e, s), duration))
        out.append((w, s, e))
        last = s
    return out
