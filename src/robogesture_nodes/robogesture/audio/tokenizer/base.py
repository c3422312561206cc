"""The tokenizer interface: offline ``encode`` and a streaming encoder with explicit state.

A tokenizer turns mono audio at its ``sample_rate`` into integer codes, one row of
``num_codebooks`` codes per frame of ``frame_size`` samples (first codebook coarse, the others
residual). Frame ``k`` covers samples ``[k * frame_size, (k + 1) * frame_size)``; a frame's codes may
depend on earlier audio but never on audio after its block, so streaming gives the codes of
``encode``. Frame-by-frame backends have blocks of one frame; a block backend (``block_frames``
> 1, e.g. ``whisper_rvq``'s 1 s blocks starting at the utterance's first frame) returns the codes of
a block once all of its frames are in, and ``flush`` returns the last partial one.

    codes = tok.encode(wav)                       # offline: (frames, codebooks) int32
    enc = tok.stream()                            # streaming: StreamingEncoder
    for block in blocks:
        rows = enc.push(block)                    # codes of the frames this block completed
    rows = enc.flush()                            # last partial frame, zero-padded (+ a partial block)
    enc.reset()                                   # next utterance
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TokenizerSpec:
    """What a consumer (the aligner, the node) needs to know about a backend's codes."""

    name: str
    sample_rate: int
    frame_size: int
    num_codebooks: int
    codebook_size: int

    @property
    def frame_rate(self) -> float:
        return self.sample_rate / self.frame_size

    @property
    def frame_ms(self) -> float:
        return 1e3 * self.frame_size / self.sample_rate

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "sample_rate": self.sample_rate,
            "frame_size": self.frame_size,
            "frame_rate": self.frame_rate,
            "num_codebooks": self.num_codebooks,
            "codebook_size": self.codebook_size,
        }


@dataclass
class StreamState:
    """Streaming state: samples of an unfinished frame, frames done, the backend's own state."""

    pending: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    frames_done: int = 0
    backend: Any = None


class Tokenizer(ABC):
    """A streaming audio tokenizer backend."""

    spec: TokenizerSpec

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def sample_rate(self) -> int:
        return self.spec.sample_rate

    @property
    def frame_size(self) -> int:
        return self.spec.frame_size

    @property
    def frame_rate(self) -> float:
        return self.spec.frame_rate

    @property
    def num_codebooks(self) -> int:
        return self.spec.num_codebooks

    @property
    def codebook_size(self) -> int:
        return self.spec.codebook_size

    @property
    def block_frames(self) -> int:
        """Frames whose codes come out together when streaming (1: every frame at once)."""
        return 1

    def encode(self, wav: np.ndarray, pad_end: bool = False) -> np.ndarray:
        """Codes ``(frames, num_codebooks)`` int32 of a whole clip (mono float32 at sample_rate).

        Only complete frames are encoded unless ``pad_end``: then a last partial frame is
        zero-padded (as ``StreamingEncoder.flush`` does).
        """
        x = check_wav(wav)
        n = x.size // self.frame_size
        if pad_end and x.size % self.frame_size:
            n += 1
            x = np.concatenate([x, np.zeros(n * self.frame_size - x.size, np.float32)])
        if n == 0:
            return np.zeros((0, self.num_codebooks), np.int32)
        return self._encode_offline(x[: n * self.frame_size])

    def stream(self) -> StreamingEncoder:
        return StreamingEncoder(self)

    @abstractmethod
    def _encode_offline(self, wav: np.ndarray) -> np.ndarray:
        """Codes of ``wav`` whose length is a whole number of frames."""

    @abstractmethod
    def new_state(self) -> Any:
        """Fresh backend streaming state (start of an utterance)."""

    @abstractmethod
    def encode_frames(self, state: Any, frames: np.ndarray) -> np.ndarray:
        """Streaming step: ``frames`` ``(n, frame_size)`` in time order -> codes ``(m, K)``; updates state.

        ``m == n`` for frame-by-frame backends; a block backend (``block_frames > 1``) returns the
        codes of the blocks completed so far, in order, and keeps the rest for later.
        """

    def flush_state(self, state: Any) -> np.ndarray:
        """Codes of the frames still held back (a block backend's partial block) at the end of an utterance."""
        return np.zeros((0, self.num_codebooks), np.int32)

    def close_state(self, state: Any) -> None:  # noqa: B027 - optional hook
        """Release what ``new_state`` acquired (a streaming context, for instance)."""


class StreamingEncoder:
    """Frame in, codes out: push any number of samples, get the codes of completed frames."""

    def __init__(self, tokenizer: Tokenizer) -> None:
        self.tokenizer = tokenizer
        self.state = StreamState(backend=tokenizer.new_state())

    @property
    def frames_done(self) -> int:
        return self.state.frames_done

    def push(self, samples: np.ndarray) -> np.ndarray:
        tok = self.tokenizer
        x = check_wav(samples)
        buf = np.concatenate([self.state.pending, x]) if self.state.pending.size else x
        n = buf.size // tok.frame_size
        self.state.pending = buf[n * tok.frame_size :].copy()
        if n == 0:
            return np.zeros((0, tok.num_codebooks), np.int32)
        frames = np.ascontiguousarray(buf[: n * tok.frame_size].reshape(n, tok.frame_size))
        codes = tok.encode_frames(self.state.backend, frames)
        self.state.frames_done += n
        return codes

    def flush(self) -> np.ndarray:
        """Codes of the zero-padded partial frame (if any) and of every frame still held back in a
        block; then call ``reset`` for a new utterance."""
        tok = self.tokenizer
        codes = np.zeros((0, tok.num_codebooks), np.int32)
        if self.state.pending.size:
            codes = self.push(np.zeros(tok.frame_size - self.state.pending.size, np.float32))
        return np.concatenate([codes, tok.flush_state(self.state.backend)])

    def reset(self) -> None:
        self.tokenizer.close_state(self.state.backend)
        self.state = StreamState(backend=self.tokenizer.new_state())

    def close(self) -> None:
        self.tokenizer.close_state(self.state.backend)
        self.state.backend = None


def check_wav(wav: np.ndarray) -> np.ndarray:
    """Mono float32, finite: tokenizers accept nothing else (the chunker prepares it)."""
    x = np.asarray(wav)
    if x.ndim != 1:
        raise ValueError(f"tokenizer input must be mono 1-D audio, got shape {x.shape} (use the Chunker)")
    x = np.ascontiguousarray(x, dtype=np.float32)
    if x.size and not np.isfinite(x).all():
        raise ValueError("tokenizer input contains NaN/Inf samples (the Chunker rejects those)")
    return x
