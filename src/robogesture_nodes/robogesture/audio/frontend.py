"""The tokenizer stage: chunker + streaming tokenizer, one object for the tokenizer node.

``AudioFrontEnd.push(...)`` takes any audio block and returns one ``TokenFrame`` per tokenizer
frame completed: the frame's audio (for /audio/chunk) and the codes that frame completed (for
/audio/tokens), both stamped on the audio timeline. With a frame-by-frame tokenizer those are the
frame's own codes; with a block tokenizer (``block_frames`` > 1) most frames complete no codes and
the frame that completes a block carries the whole block's (``codes_seq`` / ``codes_stamp``: its
first frame). The utterance's last frame also carries its last partial block. A new utterance (new
id, or after ``end_of_utterance``) resets the streaming tokenizer state. Diagnostics combine the
chunker's counters with the encode latency.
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
    codes: np.ndarray  # (n, K) int32: n = 1 frame by frame; 0 for an empty end-of-utterance marker
    codes_seq: int = -1  # frame index of codes[0] (-1: the frame's own)
    codes_stamp: float | None = None  # audio time of codes[0] (None: the frame's own)

    def __post_init__(self) -> None:
        if self.codes_seq < 0:
            self.codes_seq = self.frame.index
        if self.codes_stamp is None:
            self.codes_stamp = self.frame.stamp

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
        self._waiting: list[tuple[int, float]] = []  # (index, stamp) of frames whose codes are held back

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
        return self.push(
            block.samples, block.sample_rate, block.t0, block.seq, block.utterance_id, block.end_of_utterance
        )

    def flush(self) -> list[TokenFrame]:
        return [self._encode(f) for f in self.chunker.flush()]

    def _encode(self, frame: Frame) -> TokenFrame:
        if self._utt is not None and frame.utterance_id != self._utt:
            self._reset()  # (the chunker ends every utterance with an end-of-utterance frame first)
        self._utt = frame.utterance_id
        codes = np.zeros((0, self.tokenizer.num_codebooks), np.int32)
        t = time.perf_counter()
        if frame.valid > 0:
            self._waiting.append((frame.index, frame.stamp))
            codes = self.encoder.push(frame.samples)
        if frame.end_of_utterance:
            codes = np.concatenate([codes, self.encoder.flush()])
        if len(codes) or frame.valid > 0:
            self.latency.add((time.perf_counter() - t) * 1e3)
        first = self._waiting[0] if len(codes) else (frame.index, frame.stamp)
        del self._waiting[: len(codes)]
        if frame.end_of_utterance:
            self._reset()
        return TokenFrame(frame, codes, first[0], first[1])

    def _reset(self) -> None:
        self.encoder.reset()
        self._utt = None
        self._waiting = []

    def diagnostics(self) -> dict[str, float]:
        d = self.chunker.diagnostics()
        lat = self.latency.summary()
        d.update(encode_ms_median=lat["median"], encode_ms_p99=lat["p99"], tokenizer=self.tokenizer.name)
        return d

    def close(self) -> None:
        self.encoder.close()
