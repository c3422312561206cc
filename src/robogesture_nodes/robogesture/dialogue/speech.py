"""The reply spoken sentence by sentence: the first sentence's audio is ready as soon as it is made.

:func:`split_sentences` cuts a reply into sentences (long ones at a comma), and
:class:`SentenceStreamer` synthesizes them in a background thread with :func:`robogesture.audio.tts.synthesize`
(Piper's bundled voice, or espeak-ng), one sentence ahead of the consumer, so the consumer can
start streaming sentence 1 while sentence 2 is being made. A sentence that fails to synthesize is
skipped and reported (``errors``); the rest still comes out.

The tag's tempo (:data:`robogesture.dialogue.responder.DEFAULT_STYLES`) may also set the speaking
rate: Piper ``length_scale = 1 / tempo``, espeak ``rate = 175 * tempo``.
"""

from __future__ import annotations

import queue
import re
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from robogesture.audio.words import text_words

_SPLIT_RE = re.compile(r"(?<=[.!?])\s+(?=\S)")


def split_sentences(text: str, max_words: int = 18) -> list[str]:
    """Sentences of ``text``; one longer than ``max_words`` is split at commas into parts."""
    out: list[str] = []
    for s in _SPLIT_RE.split(str(text or "").strip()):
        s = s.strip()
        if not text_words(s):
            continue
        if len(text_words(s)) <= max_words or "," not in s:
            out.append(s)
            continue
        part = ""
        for piece in re.split(r"(?<=,)\s+", s):
            cand = f"{part} {piece}".strip()
            if part and len(text_words(cand)) > max_words:
                out.append(part)
                part = piece
            else:
                part = cand
        if part:
            out.append(part)
    return out


@dataclass
class SpokenSentence:
    index: int
    text: str
    samples: np.ndarray  # float32 mono
    sample_rate: int
    synth_s: float  # wall time the synthesis took
    ready_at: float  # time.monotonic() when it was ready
    last: bool
    words: list[tuple[str, float, float]] = field(default_factory=list)  # (word, start_s, end_s) in the sentence


def prosody_for(engine: str, tempo: float) -> dict[str, float]:
    """Speaking-rate settings for a tempo factor (1 = the voice's normal rate)."""
    tempo = float(min(max(tempo, 0.5), 2.0))
    if engine == "piper":
        return {"length_scale": round(1.0 / tempo, 3)}
    if engine == "espeak":
        return {"rate": int(round(175 * tempo))}
    raise ValueError(f"unknown TTS engine {engine!r}")


class SentenceStreamer:
    """Iterate over :class:`SpokenSentence` of ``text`` while later ones are synthesized.

    ``lookahead`` sentences are made ahead of the consumer (1: the next one while the current one
    plays). ``pause_after_s`` > 0: once the sentences made hold that much audio, the worker waits
    ``pause_s`` before it starts the next one (ahead of real time, the gesture chain's first chunk
    of the audio already made needs the CPU first); the first sentence counts ``first_credit_s``
    more toward it (the pause the speaker may put after a short one). :meth:`close` stops the worker
    after the sentence in progress.
    """

    def __init__(
        self,
        text: str,
        engine: str = "piper",
        voice: str | None = None,
        seed: int = 0,
        lookahead: int = 1,
        max_words: int = 18,
        pause_after_s: float = 0.0,
        pause_s: float = 0.0,
        first_credit_s: float = 0.0,
        **prosody,
    ) -> None:
        self.sentences = split_sentences(text, max_words)
        self.engine, self.voice, self.seed, self.prosody = engine, voice, int(seed), prosody
        self.errors: list[str] = []
        self.t_start = time.monotonic()
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(lookahead)))
        self._stop = threading.Event()
        self.pause_after_s, self.pause_s = float(pause_after_s), float(pause_s)
        self.first_credit_s = float(first_credit_s)
        self._resume_at = 0.0  # time.monotonic() before which no next sentence is started
        self._thread = threading.Thread(target=self._work, name="tts-sentences", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        from robogesture.audio import tts

        n, made_s = len(self.sentences), 0.0
        for i, s in enumerate(self.sentences):
            while not self._stop.is_set() and time.monotonic() < self._resume_at:
                self._stop.wait(min(0.02, self._resume_at - time.monotonic()))
            if self._stop.is_set():
                break
            t = time.perf_counter()
            try:
                u = tts.synthesize(s, engine=self.engine, voice=self.voice, seed=self.seed + i, **self.prosody)
                x = np.asarray(u.samples, np.float32)
                if not np.all(np.isfinite(x)):
                    raise ValueError("non-finite samples")
                item = SpokenSentence(
                    i,
                    s,
                    x,
                    int(u.sample_rate),
                    time.perf_counter() - t,
                    time.monotonic(),
                    i == n - 1,
                    [(str(w), float(a), float(b)) for w, a, b in u.words],
                )
            except Exception as exc:  # noqa: BLE001 - one bad sentence must not silence the reply
                self.errors.append(f"sentence {i}: {type(exc).__name__}: {exc}")
                item = SpokenSentence(
                    i, s, np.zeros(0, np.float32), 22050, time.perf_counter() - t, time.monotonic(), i == n - 1
                )
            credit = self.first_credit_s if i == 0 else 0.0
            before, made_s = made_s, made_s + item.samples.size / item.sample_rate + credit
            if self.pause_after_s > 0 and before < self.pause_after_s <= made_s:
                self._resume_at = time.monotonic() + self.pause_s
            while not self._stop.is_set():
                try:
                    self._queue.put(item, timeout=0.1)
                    break
                except queue.Full:
                    continue
        self._put_end()

    def _put_end(self) -> None:
        while not self._stop.is_set():
            try:
                self._queue.put(None, timeout=0.1)
                return
            except queue.Full:
                continue

    WAITING = "waiting"  # what :meth:`get` returns while the next sentence is still being synthesized

    def get(self, timeout: float = 0.1) -> SpokenSentence | str | None:
        """The next sentence; :attr:`WAITING` if none is ready within ``timeout``; None at the end."""
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            if self._stop.is_set() or not self._thread.is_alive() and self._queue.empty():
                return None
            return self.WAITING
        return item

    def __iter__(self) -> Iterator[SpokenSentence]:
        while (item := self.get()) is not None:
            if item is not self.WAITING:
                yield item

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
