"""The clips a tokenizer trains on: synthesised speech or a folder of audio files.

Synthesised speech: ``n`` sentences of the corpora's own script generator
(:func:`robogesture.data.scripts.make_sentences`, only sentences of the corpora's train split, so
their val/test sentences stay unheard), spoken by Piper and espeak-ng in turn with varied voices
and prosody (``tts.random_settings``), each kept clean and once augmented (speed/pitch, reverb,
noise, gain, pauses; ``augment.py``). A tenth of the utterances (files) is held out to measure the
quantiser on.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..augment import augment
from ..resample import resample, to_mono

log = logging.getLogger(__name__)

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")
TTS_ENGINES = ("piper", "espeak")
TTS_ENGINE_NOTES = ["piper (joe voice)", "espeak-ng (gmw English voices and variants)"]  # recorded in the cards


@dataclass
class Clip:
    samples: np.ndarray  # float32 mono at the tokenizer rate
    source: str  # "<engine>:<voice>[+aug]" or "folder:<path>"
    held_out: bool


def tts_corpus(
    n: int, seed: int, sample_rate: int, engines: tuple[str, ...] = TTS_ENGINES, progress: bool = True
) -> Iterator[Clip]:
    """``n`` synthesised utterances (alternating engines), each clean and once augmented."""
    from tqdm import tqdm

    from robogesture.data.scripts import make_sentences

    from .. import tts

    rng = np.random.default_rng(seed + 1)
    sentences = make_sentences(n, seed, split="train")
    for i, text in enumerate(tqdm(sentences, desc="tts corpus", unit="utt", disable=not progress)):
        engine = engines[i % len(engines)]
        settings = tts.random_settings(engine, rng)
        voice = settings.pop("voice", None)
        utt = tts.synthesize(text, engine=engine, voice=voice, seed=seed + i, **settings)
        clean = resample(utt.samples, utt.sample_rate, sample_rate)
        held = i % 10 == 9
        yield Clip(clean, f"{engine}:{voice or 'joe'}", held)
        yield Clip(augment(clean, sample_rate, rng), f"{engine}:{voice or 'joe'}+aug", held)


def folder_corpus(folder: str | Path, sample_rate: int, progress: bool = True) -> Iterator[Clip]:
    """Every audio file under ``folder``, mono, resampled; every tenth file held out."""
    import soundfile as sf
    from tqdm import tqdm

    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in AUDIO_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"no {'/'.join(AUDIO_SUFFIXES)} files under {folder}")
    for i, path in enumerate(tqdm(files, desc="corpus", unit="file", disable=not progress)):
        try:
            data, sr = sf.read(str(path), dtype="float32", always_2d=True)
        except (RuntimeError, sf.LibsndfileError) as exc:
            log.warning(f"skipping unreadable {path}: {exc}")
            continue
        mono, _ = to_mono(data)
        if not np.isfinite(mono).all() or mono.size < sr // 10:
            log.warning(f"skipping {path}: non-finite or shorter than 0.1 s")
            continue
        yield Clip(resample(mono, sr, sample_rate), f"folder:{path}", i % 10 == 9)


def count_sources(clips: Iterable[Clip], counts: dict[str, int]) -> Iterator[Clip]:
    """Pass ``clips`` through, counting them per kind in ``counts`` (``piper``, ``espeak+aug``, ``folder`` ...)."""
    for clip in clips:
        key = clip.source.split(":")[0] + ("+aug" if clip.source.endswith("+aug") else "")
        counts[key] = counts.get(key, 0) + 1
        yield clip
