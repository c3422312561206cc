"""Chunk classes from known words: the robot's own speech steers its gestures (aligner ``semantics``).

When the robot speaks its own TTS, the words and their times are known exactly. For such speech
the class a motion chunk should perform is read from the text the way the corpus labels it:

1. each trigger phrase of the gesture library in a sentence (the corpus tagger's longest-match
   scan, :func:`robogesture.data.tagging.find_triggers`) places a gesture ``lead_s`` (0.4 s, paper)
   before its keyword's start, lasting its class's nominal duration; a gesture that would overlap
   the previous one is dropped (the corpus' schedule rule);
2. a chunk's class is the class covering the most of its frames if that is at least a third of
   them (:func:`robogesture.data.blending.chunk_labels`, how the training labels were made).

A phrase that several classes use stays ambiguous (all candidates); :func:`fuse` lets the audio
head choose among them. Modes (:data:`MODES`): ``audio`` = the aligner's head alone; ``text`` =
the text's class (probability 1; the audio head where the words are unknown); ``fused`` =
``text_weight`` x the text's class distribution + (1 - ``text_weight``) x the audio head's, and the
audio head alone where the words are unknown. Times are seconds on the audio timeline (the stamps
of the audio chunks), as the speaker publishes them.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from robogesture.data.blending import chunk_labels
from robogesture.data.tagging import find_triggers
from robogesture.gestures.library import GestureLibrary

MODES = ("audio", "text", "fused")


@dataclass(frozen=True)
class TextGesture:
    """A gesture the words call for: candidate class names, the trigger and its keyword time."""

    classes: tuple[str, ...]
    trigger: str
    keyword_start: float
    start: float  # onset = keyword_start - lead_s
    end: float


class TextSemantics:
    """Word times per utterance -> gestures -> the class of each motion chunk (module docstring).

    ``class_ids``: class name -> the aligner's output id (1..N; 0 = none). ``keep``: utterances
    remembered (the oldest is forgotten first).
    """

    def __init__(
        self,
        library: GestureLibrary,
        class_ids: dict[str, int],
        fps: float,
        chunk_frames: int,
        lead_s: float = 0.4,
        min_gap_s: float = 0.1,
        keep: int = 8,
    ) -> None:
        if not (fps > 0 and chunk_frames > 0):
            raise ValueError("fps and chunk_frames must be positive")
        self.library, self.class_ids = library, dict(class_ids)
        self.fps, self.chunk_frames, self.lead_s, self.min_gap_s, self.keep = (
            float(fps),
            int(chunk_frames),
            float(lead_s),
            float(min_gap_s),
            int(keep),
        )
        self._utts: OrderedDict[str, list[TextGesture]] = OrderedDict()
        self._spans: dict[str, tuple[float, float]] = {}

    def add_sentence(self, utterance_id: str, words: list[tuple[str, float, float]]) -> list[TextGesture]:
        """Add one sentence's words ``(word, start_s, end_s)``; returns the gestures it adds.
        Raises ``ValueError`` for malformed words (nothing is added then)."""
        clean = []
        for w in words:
            if not (isinstance(w, (list, tuple)) and len(w) == 3 and isinstance(w[0], str)):
                raise ValueError(f"a word is (text, start_s, end_s), got {w!r}")
            s, e = float(w[1]), float(w[2])
            if not (np.isfinite(s) and np.isfinite(e) and e >= s):
                raise ValueError(f"word {w[0]!r}: times {w[1]!r}..{w[2]!r} are not a finite interval")
            clean.append((w[0], s, e))
        gestures = self._utts.setdefault(utterance_id, [])
        self._utts.move_to_end(utterance_id)
        while len(self._utts) > self.keep:
            old, _ = self._utts.popitem(last=False)
            self._spans.pop(old, None)
        if clean:
            lo, hi = self._spans.get(utterance_id, (np.inf, -np.inf))
            self._spans[utterance_id] = (min(lo, clean[0][1]), max(hi, clean[-1][2]))
        added = []
        last_end = gestures[-1].end if gestures else -np.inf
        for i, n, cands in find_triggers([w for w, _, _ in clean], self.library):
            known = tuple(c for c in cands if c in self.class_ids)
            if not known:
                continue
            t_kw = clean[i][1]
            start = t_kw - self.lead_s
            if start < last_end + self.min_gap_s:
                continue
            dur = float(np.median([self.library[c].nominal_duration for c in known]))
            g = TextGesture(known, " ".join(w for w, _, _ in clean[i : i + n]), t_kw, start, start + dur)
            gestures.append(g)
            added.append(g)
            last_end = g.end
        return added

    def known(self, utterance_id: str) -> bool:
        """Whether the words of this utterance were given (then a chunk without a trigger is 'none')."""
        return utterance_id in self._utts

    def gestures(self, utterance_id: str) -> list[TextGesture]:
        return list(self._utts.get(utterance_id, []))

    def chunk_classes(self, utterance_id: str, t0: float, frames: int | None = None) -> tuple[str, ...]:
        """Candidate classes of the chunk whose motion frame 0 is at audio time ``t0`` (() = none)."""
        frames = self.chunk_frames if frames is None else int(frames)
        gestures = self._utts.get(utterance_id, [])
        if not gestures or frames <= 0:
            return ()
        t = t0 + np.arange(frames) / self.fps
        labels = np.zeros(frames, np.int64)
        for k, g in enumerate(gestures, start=1):
            labels[(t >= g.start) & (t < g.end)] = k
        k = chunk_labels(labels, frames, min_frames=self.chunk_frames // 3)[0]
        return gestures[k - 1].classes if k else ()


def fuse(
    mode: str,
    text_classes: tuple[str, ...] | None,
    class_ids: dict[str, int],
    audio_probs: np.ndarray,
    text_weight: float = 0.8,
) -> np.ndarray:
    """The chunk's class distribution (num_outputs,) under ``mode``.

    ``text_classes``: the text's candidates (() = none), or None where the words are unknown (the
    audio head then decides alone). ``audio_probs``: the semantic head's softmax (num_outputs,).
    """
    if mode not in MODES:
        raise ValueError(f"semantics must be one of {MODES}, got {mode!r}")
    p_audio = np.asarray(audio_probs, np.float64)
    if mode == "audio" or text_classes is None:
        return p_audio.astype(np.float32)
    p_text = np.zeros_like(p_audio)
    ids = [class_ids[c] for c in text_classes if 0 < class_ids.get(c, -1) < p_audio.size]
    if not ids:
        p_text[0] = 1.0
    elif mode == "text":
        p_text[ids[0] if len(ids) == 1 else ids[int(np.argmax(p_audio[ids]))]] = 1.0  # the audio breaks a tie
    else:
        w = p_audio[ids] + 1e-6
        p_text[ids] = w / w.sum()  # among the candidates, as the audio head prefers them
    if mode == "text":
        return p_text.astype(np.float32)
    return (text_weight * p_text + (1.0 - text_weight) * p_audio).astype(np.float32)


__all__ = ["MODES", "TextGesture", "TextSemantics", "fuse"]
