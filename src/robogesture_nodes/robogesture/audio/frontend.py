"""The tokenizer stage: chunker + streaming tokenizer, one object for the tokenizer node.

``AudioFrontEnd.push(...)`` takes any audio block and returns one ``TokenFrame`` per tokenizer
frame completed: the frame's audio (for /audio/chunk) and its codes (for /audio/tokens), both
stamped on the audio timeline. A new utterance (new id, or after ``end_of_utterance``) resets the
streaming tokenizer state. Diagnostics combine the chunker's counters with the encode latency.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..timing import RollingStats
from .chunker import Chunker, ChunkerConfig, Frame
from .sources import AudioBlock
from .tokenizer import Tokenizer


@dataclass
class TokenFrame:
    frame: Frame
    codes: np.ndarray  # (1, K) int32, or (0, K) for an empty end-of-utterance marker

    @property
    def stamp(self) -> float:
        return self.frame.stamp

    @property
    def end_of_utterance(self) -> bool:
        return self.frame.end_of_utterance


class AudioFrontEnd:
    def __init__(self, tokenizer: Tokenizer, chunker_options: dict | None = None) -> None:
        opts = dict(chunker_options or {})
        opts.update(sample_rate=tokenizer.sample_rate, frame_size=tokenizer.frame_size)
        self.tokenizer = tokenizer
        self.chunker = Chunker(ChunkerConfig(**opts))
        self.encoder = tokenizer.stream()
        self.latency = RollingStats()
        self._utt: str | None = None

    def push(
        self,
        samples,
        sample_rate: int,
        t0: float | None = None,
        seq: int | None = None,
        utterance_id: str | None = None,
        end_of_utterance: bool = False,
    ) -> list[TokenFrame]:
        frames = self.chunker.push(samples, sample_rate, t0, seq, utterance_id, end_of_utterance)
        return [self._encode(f) for f in frames]

    def push_block(self, block: AudioBlock) -> list[TokenFrame]:
        return self.push(block.samples, block.sample_rate, block.t0, block.seq, block.utterance_id, block.end_of_utterance)

    def flush(self) -> list[TokenFrame]:
        return [self._encode(f) for f in self.chunker.flush()]

    def _encode(self, frame: Frame) -> TokenFrame:
        if self._utt is not None and frame.utterance_id != self._utt:
            self.encoder.reset()
        self._utt = frame.utterance_id
        if frame.valid == 0:
            codes = np.zeros((0, self.tokenizer.num_codebooks), np.int32)
        else:
            t = time.perf_counter()
            codes = self.encoder.push(frame.samples)
            self.latency.add((time.perf_counter() - t) * 1e3)
        if frame.end_of_utterance:
            self.encoder.reset()
            self._utt = None
        return TokenFrame(frame, codes)

    def diagnostics(self) -> dict[str, float]:
        d = self.chunker.diagnostics()
        lat = self.latency.summary()
        d.update(encode_ms_median=lat["median"], encode_ms_p99=lat["p99"], tokenizer=self.tokenizer.name)
        return d

    def close(self) -> None:
        self.encoder.close()
