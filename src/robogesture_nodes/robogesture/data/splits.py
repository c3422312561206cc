"""Train / val / test splits, disjoint by sentence AND by voice/prosody setting.

- The sentence decides the split: ``split_of_text`` hashes the normalized text (lower case, words
  only) with a salt into [0, 1) and cuts it by the configured ratios. The same sentence always lands
  in the same split, whatever the seed or the corpus.
- Voice/prosody *settings* are discrete cells: an espeak-ng voice (accent + variant), or a Piper
  (length_scale bin, noise_scale bin) cell. ``config/synth.yaml`` ``tts.held_out`` assigns some
  cells to test and some to val (test wins where both match); all others are train. A sample draws
  its setting only from its split's cells, so val/test voices and prosody are never heard in train.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass

import numpy as np

from robogesture.audio.words import text_words

SPLITS = ("train", "val", "test")


def normalize_text(text: str) -> str:
    return " ".join(re.sub(r"[^\w']", "", w.lower().replace("’", "'")) for w in text_words(text))


def split_of_text(text: str, ratios: dict[str, float], salt: str = "") -> str:
    """Deterministic split of a sentence from the hash of its normalized text."""
    h = hashlib.sha256((salt + "\0" + normalize_text(text)).encode()).digest()
    u = int.from_bytes(h[:8], "big") / 2**64
    total = sum(ratios[s] for s in SPLITS)
    acc = 0.0
    for s in SPLITS:
        acc += ratios[s] / total
        if u < acc:
            return s
    return SPLITS[-1]


@dataclass(frozen=True)
class Setting:
    """A discrete voice/prosody cell."""

    engine: str
    voice: str  # espeak voice name, or "joe" for Piper
    cell: tuple[int, int] | None = None  # Piper (length bin, noise bin)

    @property
    def id(self) -> str:
        if self.engine == "piper":
            return f"piper:{self.voice}:L{self.cell[0]}N{self.cell[1]}"
        return f"espeak:{self.voice}"


class SettingsGrid:
    """All voice/prosody cells of ``config/synth.yaml`` ``tts`` with their split."""

    def __init__(self, tts_cfg: dict) -> None:
        self.cfg = tts_cfg
        es, pi = tts_cfg["espeak"], tts_cfg["piper"]
        held = tts_cfg.get("held_out", {})
        self.cells: dict[str, list[Setting]] = {s: [] for s in SPLITS}
        self.split_of: dict[str, str] = {}
        for lang in es["languages"]:
            for var in es["variants"]:
                st = Setting("espeak", f"{lang}+{var}" if var else lang)
                self._add(st, self._espeak_split(lang, var, held))
        for lb in range(len(pi["length_scale_bins"])):
            for nb in range(len(pi["noise_scale_bins"])):
                st = Setting("piper", "joe", (lb, nb))
                self._add(st, self._piper_split(lb, nb, held))
        for s in SPLITS:
            for engine in ("espeak", "piper"):
                if not any(c.engine == engine for c in self.cells[s]):
                    raise ValueError(f"tts.held_out leaves split {s!r} without any {engine} setting")

    def _add(self, st: Setting, split: str) -> None:
        self.cells[split].append(st)
        self.split_of[st.id] = split

    @staticmethod
    def _espeak_split(lang: str, var: str, held: dict) -> str:
        for split in ("test", "val"):
            h = held.get(split, {})
            if lang in h.get("espeak_languages", []) or (var and var in h.get("espeak_variants", [])):
                return split
        return "train"

    @staticmethod
    def _piper_split(lb: int, nb: int, held: dict) -> str:
        for split in ("test", "val"):
            h = held.get(split, {})
            if lb in h.get("piper_length_bins", []) or [lb, nb] in [list(c) for c in h.get("piper_cells", [])]:
                return split
        return "train"

    def draw(self, split: str, rng: np.random.Generator) -> tuple[Setting, dict]:
        """A setting of ``split`` (engine by ``piper_fraction``) and concrete TTS keyword arguments."""
        engine = "piper" if rng.random() < float(self.cfg.get("piper_fraction", 0.35)) else "espeak"
        cells = [c for c in self.cells[split] if c.engine == engine]
        st = cells[int(rng.integers(len(cells)))]
        if engine == "espeak":
            es = self.cfg["espeak"]
            kwargs = {
                "voice": st.voice,
                "rate": int(rng.integers(es["rate"][0], es["rate"][1] + 1)),
                "pitch": int(rng.integers(es["pitch"][0], es["pitch"][1] + 1)),
                "pitch_range": int(rng.integers(es["pitch_range"][0], es["pitch_range"][1] + 1)),
                "word_gap": int(rng.choice(es["word_gap"])),
            }
        else:
            pi = self.cfg["piper"]
            lo, hi = pi["length_scale_bins"][st.cell[0]]
            nlo, nhi = pi["noise_scale_bins"][st.cell[1]]
            kwargs = {
                "length_scale": float(rng.uniform(lo, hi)),
                "noise_scale": float(rng.uniform(nlo, nhi)),
                "noise_w": float(rng.uniform(*pi["noise_w"])),
                "sentence_silence": float(rng.uniform(*pi["sentence_silence"])),
            }
        return st, kwargs
