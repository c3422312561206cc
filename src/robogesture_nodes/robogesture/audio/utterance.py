"""Synthesized speech with its word times: what every TTS engine returns (``tts.synthesize``)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Utterance:
    """Speech and where its words are.

    ``samples`` float32 mono in [-1, 1]; ``sample_rate`` in Hz; ``words`` a list of ``(word,
    start_s, end_s)`` (starts non-decreasing, ``start <= end``, inside ``[0, duration]``); ``text``
    the input text; ``settings`` every setting that produced the audio (engine, voice, prosody,
    seed and ``word_timing``: how the word times were obtained).
    """

    samples: np.ndarray
    sample_rate: int
    words: list[tuple[str, float, float]]
    text: str
    settings: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return len(self.samples) / float(self.sample_rate)

    def words_json(self) -> dict:
        return {
            "text": self.text,
            "sample_rate": self.sample_rate,
            "duration_s": self.duration,
            "words": [{"word": w, "start": round(s, 4), "end": round(e, 4)} for w, s, e in self.words],
            "settings": self.settings,
        }

    def save(self, wav_path: str | Path, words_path: str | Path | None = None) -> None:
        """Write a 16-bit PCM WAV and (default ``<wav>.words.json``) the word times."""
        import soundfile as sf

        wav_path = Path(wav_path)
        wav_path.parent.mkdir(parents=True, exist_ok=True)
        sf.write(str(wav_path), self.samples, self.sample_rate, subtype="PCM_16")
        words_path = Path(words_path) if words_path else wav_path.with_suffix(".words.json")
        words_path.write_text(json.dumps(self.words_json(), indent=1) + "\n")
