"""The espeak-ng TTS engine: voices, prosody, and word times from espeak-ng's word events.

The library itself runs in a helper process (:mod:`robogesture.audio.espeak_ng`) that speaks every
request from a freshly initialised state, so equal inputs give equal samples. This module checks the
prosody, turns the helper's 16-bit PCM and WORD events into an :class:`Utterance` with word times
(:func:`word_times`), and maps an espeak-ng rendering's word times onto other audio of the same text
(:func:`relative_spans`, the Piper engine's fallback).
"""

from __future__ import annotations

import numpy as np

from . import espeak_ng
from .utterance import Utterance
from .words import ends_from_starts, text_words, voiced_end, voiced_extent, voicing_floor, word_spans

# gmw (built-in) English voices; mbrola voices need an external binary and are left out
ESPEAK_LANGUAGES = (
    "en-us",
    "en-gb",
    "en-gb-scotland",
    "en-gb-x-rp",
    "en-gb-x-gbclan",
    "en-gb-x-gbcwmd",
    "en-029",
    "en-us-nyc",
)
ESPEAK_VARIANTS = ("", "m1", "m2", "m3", "m4", "m5", "m6", "m7", "f1", "f2", "f3", "f4", "f5")
ESPEAK_VOICES = tuple(f"{lang}+{v}" if v else lang for lang in ESPEAK_LANGUAGES for v in ESPEAK_VARIANTS)


def synthesize(
    text: str, voice: str, rate: int = 175, pitch: int = 50, pitch_range: int = 50, word_gap: int = 0
) -> Utterance:
    """Speak ``text`` with espeak-ng ``voice``: ``rate`` words per minute (80..450), ``pitch`` and
    ``pitch_range`` 0..99, ``word_gap`` extra pause between words in 10 ms units."""
    if not 80 <= int(rate) <= 450:
        raise ValueError(f"espeak rate {rate} outside 80..450 words per minute")
    if not (0 <= int(pitch) <= 99 and 0 <= int(pitch_range) <= 99):
        raise ValueError("espeak pitch and pitch_range must be in 0..99")
    res = espeak_ng.speak(text, voice, rate, pitch, pitch_range, word_gap)
    sr = int(res["sample_rate"])
    samples = np.frombuffer(res["pcm16"], dtype=np.int16).astype(np.float32) / 32768.0
    words = word_times(text, samples, sr, res["words"])
    settings = {
        "engine": "espeak",
        "voice": voice,
        "rate": int(rate),
        "pitch": int(pitch),
        "pitch_range": int(pitch_range),
        "word_gap": int(word_gap),
        "word_timing": "espeak_events",
    }
    return Utterance(samples.astype(np.float32), sr, words, text, settings)


def random_settings(rng: np.random.Generator) -> dict:
    """Varied espeak-ng voice and prosody for data making (voice included)."""
    return {
        "voice": str(rng.choice(ESPEAK_VOICES)),
        "rate": int(rng.integers(130, 230)),
        "pitch": int(rng.integers(25, 80)),
        "pitch_range": int(rng.integers(20, 90)),
        "word_gap": int(rng.choice([0, 0, 0, 1, 2])),
    }


def word_times(
    text: str, samples: np.ndarray, sr: int, events: list[tuple[int, int, int]]
) -> list[tuple[str, float, float]]:
    """Map espeak-ng WORD events ``(character position from 1, length, first sample)`` onto the words of ``text``.

    espeak-ng reports one event per spoken word with its character position, but may speak one
    text word as several (``42``: "forty two") or fold a short word into its neighbour (no event
    for "the" in "on the left"). So: events that point inside a word are continuations and
    dropped; each text word belongs to the last event at or before its first character; words
    sharing an event split its voiced time by character count.
    """
    spans = word_spans(text)
    if not spans:
        return []
    marks: list[tuple[int, int]] = []  # (character position from 0, first sample)
    for pos, _length, sample in events:
        p = max(pos - 1, 0)  # espeak counts characters from 1
        if any(s0 < p < s1 for _, s0, s1 in spans):
            continue
        if marks and p <= marks[-1][0]:
            continue
        marks.append((p, int(min(max(sample, 0), len(samples)))))
    if not marks:
        marks = [(0, 0)]
    owner = [max([k for k, (p, _) in enumerate(marks) if p <= s0], default=0) for _, s0, _ in spans]
    used = sorted(set(owner))
    group_start = {k: marks[k][1] for k in used}
    group_stop = {k: (marks[used[i + 1]][1] if i + 1 < len(used) else len(samples)) for i, k in enumerate(used)}
    floor = voicing_floor(samples)
    starts: list[int] = []
    for k in used:
        members = [i for i, o in enumerate(owner) if o == k]
        a = group_start[k]
        b = max(a, voiced_end(samples, sr, a, group_stop[k], floor)) if len(members) > 1 else a
        chars = np.asarray([len(spans[i][0]) + 1 for i in members], dtype=np.float64)
        offsets = np.concatenate([[0.0], np.cumsum(chars)[:-1]]) / chars.sum()
        starts.extend(int(round(a + f * (b - a))) for f in offsets)
    ends = ends_from_starts(samples, sr, starts)
    return [(w, s / sr, e / sr) for (w, _, _), s, e in zip(spans, starts, ends)]


def relative_spans(text: str, audio: np.ndarray, sr: int) -> list[tuple[int, int]]:
    """Word sample spans for ``audio`` (another engine's speech of ``text``) taken from an espeak-ng
    rendering of ``text``, stretched to fit.

    The voiced extent of both renderings is matched linearly; when espeak-ng's word list does not
    match the text's, each word gets a character-proportional share of the voiced extent.
    """
    words = text_words(text)
    ref = synthesize(text, "en-us")
    peak = float(np.max(np.abs(audio))) if audio.size else 0.0
    a0, a1 = voiced_extent(audio, sr, peak)
    if len(ref.words) == len(words) and ref.words:
        r0, r1 = voiced_extent(ref.samples, ref.sample_rate, float(np.max(np.abs(ref.samples))))
        scale = (a1 - a0) / max(r1 - r0, 1)

        def to_audio(t):
            return int(round(a0 + (t * ref.sample_rate - r0) * scale * sr / ref.sample_rate))

        return [(to_audio(s), to_audio(e)) for _, s, e in ref.words]
    lengths = np.asarray([len(w) + 1 for w in words], dtype=np.float64)
    edges = a0 + np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum() * (a1 - a0)
    return [(int(edges[i]), int(edges[i + 1])) for i in range(len(words))]
