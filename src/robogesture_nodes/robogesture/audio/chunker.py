"""The chunker: the ONE place where audio is mixed to mono, checked, resampled and framed.

Blocks of any length, rate, sample format and channel count go in (``push``); fixed frames of
``frame_size`` samples at the tokenizer's rate come out, each stamped on the audio timeline (the
time of its first sample). Bad input never raises and never loses accepted audio:

=========================  ===================================================================
input                      what happens (counter in ``stats``, event code)
=========================  ===================================================================
other sample rate          resampled by a streaming soxr resampler (``resampled_blocks``)
several channels           averaged to mono (``downmixed_blocks``)
NaN / Inf samples          block rejected; by default replaced by silence of the same length so
                           the timeline keeps its length (``rejected_nonfinite``, ``nonfinite``)
empty block                ignored (``empty_blocks``, ``empty``)
not a multiple of a frame  the remainder is buffered for the next block (``buffered_samples``)
clipping                   samples at or over ``clip_level`` counted; values beyond [-1, 1]
                           clamped (``clipped_samples``, ``clipping``)
long silence               reported once per silent stretch longer than ``long_silence_s``
                           (``long_silence_events``, ``long_silence``)
out of order (``seq``)     a block whose seq is not above the last accepted one is dropped
                           (``out_of_order``, ``out_of_order``); skipped seqs are counted
                           (``seq_gaps``)
time gap (``t0``)          a gap up to ``max_gap_fill_s`` is filled with silence, a larger one
                           restarts the timeline at the new ``t0`` (``gap_fill_s``,
                           ``timeline_jumps``)
not audio at all           dropped with an error event (``bad_input``)
=========================  ===================================================================

A new ``utterance_id`` (or ``end_of_utterance=True``) flushes the partial frame, zero-padded, as the
utterance's last frame (``Frame.valid`` < ``frame_size``); the next utterance starts a new
timeline and frame count.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .resample import StreamResampler, to_float32, to_mono

MESSAGE_RATES = (8000, 96000)  # Hz: the sample rates an audio message (AudioChunk) may have


def message_problem(n_samples: int, sample_rate, max_seconds: float) -> tuple[str, str] | None:
    """Why an incoming audio message must be dropped before it is even copied, or None: a sample
    rate outside 8-96 kHz, or more than ``max_seconds`` of audio in one message (a bound on the
    memory one message may take). (reason, detail)."""
    try:
        sr = float(sample_rate)
    except (TypeError, ValueError):
        sr = math.nan
    lo, hi = MESSAGE_RATES
    if not (math.isfinite(sr) and lo <= sr <= hi):
        return "sample_rate", f"sample rate {sample_rate!r} Hz outside {lo}-{hi} Hz"
    if n_samples > max_seconds * sr:
        return "too_long", f"{n_samples} samples = {n_samples / sr:.1f} s in one message (max_chunk_s {max_seconds:g})"
    return None


@dataclass
class ChunkerConfig:
    sample_rate: int = 16000  # output (tokenizer) rate
    frame_size: int = 320  # output samples per frame
    clip_level: float = 0.999
    silence_dbfs: float = -60.0
    long_silence_s: float = 5.0
    max_gap_fill_s: float = 1.0
    gap_tolerance_s: float = 0.005
    fill_rejected: bool = True
    max_channels: int = 32

    def __post_init__(self) -> None:
        if self.sample_rate <= 0 or self.frame_size <= 0:
            raise ValueError("ChunkerConfig: sample_rate and frame_size must be positive")
        if not 0.0 < self.clip_level <= 1.0:
            raise ValueError("ChunkerConfig: clip_level must be in (0, 1]")


@dataclass
class Frame:
    """One tokenizer frame of mono float32 audio on the audio timeline."""

    samples: np.ndarray
    sample_rate: int
    stamp: float  # audio time (s) of the first sample
    index: int  # frame number within the utterance
    utterance_id: str
    end_of_utterance: bool = False
    valid: int = 0  # real (not padding) samples; frame_size except on a flushed last frame


@dataclass
class ChunkerEvent:
    level: str  # "info" | "warn" | "error"
    code: str
    message: str
    wall_time: float = field(default_factory=time.time)


_COUNTERS = (
    "blocks_in",
    "blocks_accepted",
    "samples_in",
    "frames_out",
    "utterances",
    "rejected_nonfinite",
    "empty_blocks",
    "out_of_order",
    "seq_gaps",
    "clipped_samples",
    "over_range_samples",
    "downmixed_blocks",
    "resampled_blocks",
    "long_silence_events",
    "timeline_jumps",
    "bad_input",
)


class Chunker:
    """Mono mix, validate, resample and frame a stream of audio blocks (see the module docstring)."""

    def __init__(self, config: ChunkerConfig | None = None, max_events: int = 200) -> None:
        self.config = config or ChunkerConfig()
        self.stats: dict[str, float] = {k: 0 for k in _COUNTERS}
        self.stats["gap_fill_s"] = 0.0
        self.events: deque[ChunkerEvent] = deque(maxlen=max_events)
        self._new_events: list[ChunkerEvent] = []
        self._resampler: StreamResampler | None = None
        self._clock_end = 0.0  # audio time just after the last emitted frame
        self._start_utterance("", None)

    # ------------------------------------------------------------------ public API

    @property
    def frame_size(self) -> int:
        return self.config.frame_size

    @property
    def sample_rate(self) -> int:
        return self.config.sample_rate

    @property
    def utterance_id(self) -> str:
        return self._utt

    @property
    def buffered_samples(self) -> int:
        """Output-rate samples waiting for a full frame."""
        return int(self._buf.size)

    def push(
        self,
        samples,
        sample_rate: int,
        t0: float | None = None,
        seq: int | None = None,
        utterance_id: str | None = None,
        end_of_utterance: bool = False,
    ) -> list[Frame]:
        """Add one block; returns the frames it completed (possibly none)."""
        out: list[Frame] = []
        self.stats["blocks_in"] += 1
        if utterance_id is not None and utterance_id != self._utt:
            if self._utt_has_audio:
                out += self._finish_utterance()
            self._start_utterance(utterance_id, t0)
        block = self._validate(samples, sample_rate, seq)
        if block is not None:
            block = self._place_on_timeline(block, sample_rate, t0, out)
        if block is not None and block.size:
            self._accept(block, sample_rate, seq)
            out += self._emit()
        if end_of_utterance:
            out += self._finish_utterance()
            self._start_utterance(self._utt, None)
        return out

    def flush(self) -> list[Frame]:
        """End the current utterance: the buffered remainder comes out zero-padded."""
        out = self._finish_utterance() if self._utt_has_audio else []
        self._start_utterance(self._utt, None)
        return out

    def reset(self, utterance_id: str = "") -> None:
        """Drop buffered audio and start a new utterance (counters are kept)."""
        self._resampler = None
        self._start_utterance(utterance_id, None)

    def drain_events(self) -> list[ChunkerEvent]:
        """Events since the last call (for logs and /diagnostics)."""
        ev, self._new_events = self._new_events, []
        return ev

    def diagnostics(self) -> dict[str, float]:
        d = dict(self.stats)
        d["buffered_samples"] = self.buffered_samples
        d["silence_run_s"] = round(self._silence_run, 3)
        return d

    # ------------------------------------------------------------------ internals

    def _event(self, level: str, code: str, message: str) -> None:
        ev = ChunkerEvent(level, code, message)
        self.events.append(ev)
        self._new_events.append(ev)

    def _start_utterance(self, utterance_id: str, t0: float | None) -> None:
        self._utt = utterance_id
        self._utt_has_audio = False
        self._buf = np.zeros(0, np.float32)
        self._buf_valid_end = 0
        self._frame_index = 0
        self._t_start: float | None = t0
        self._next_in_t: float | None = t0  # expected t0 of the next block (native timeline)
        self._last_seq: int | None = None
        self._silence_run = 0.0
        self._silence_reported = False
        if self._resampler is not None:
            self._resampler = StreamResampler(self._resampler.in_rate, self.config.sample_rate)

    def _validate(self, samples, sample_rate, seq) -> np.ndarray | None:
        cfg = self.config
        try:
            sr_ok = sample_rate is not None and math.isfinite(float(sample_rate)) and int(sample_rate) > 0
        except (TypeError, ValueError):
            sr_ok = False
        if not sr_ok:
            self.stats["bad_input"] += 1
            self._event("error", "bad_sample_rate", f"block dropped: invalid sample rate {sample_rate!r}")
            return None
        if seq is not None and self._last_seq is not None and int(seq) <= self._last_seq:
            self.stats["out_of_order"] += 1
            self._event("warn", "out_of_order", f"block seq {seq} after seq {self._last_seq} dropped")
            return None
        try:
            a = np.asarray(samples)
            if a.dtype == object or a.dtype.kind not in "fiu":
                raise TypeError(f"dtype {a.dtype}")
            a = to_float32(a)
        except (TypeError, ValueError) as exc:
            self.stats["bad_input"] += 1
            self._event("error", "bad_samples", f"block dropped: not PCM audio ({exc})")
            return None
        if a.ndim == 2 and a.shape[0] <= cfg.max_channels < a.shape[1]:
            a = a.T  # (channels, frames) given: use the (frames, channels) layout
            self._event("info", "transposed", f"block of shape {a.T.shape} read as (channels, frames)")
        if a.ndim > 2 or (a.ndim == 2 and a.shape[1] > cfg.max_channels):
            self.stats["bad_input"] += 1
            self._event("error", "bad_shape", f"block dropped: shape {a.shape} is not (frames[, channels])")
            return None
        if a.size == 0:
            self.stats["empty_blocks"] += 1
            self._event("info", "empty", "empty block ignored")
            return None
        nonfinite = ~np.isfinite(a)
        if nonfinite.any():
            n_bad = int(nonfinite.sum())
            self.stats["rejected_nonfinite"] += 1
            what = "replaced by silence" if cfg.fill_rejected else "dropped"
            self._event("error", "nonfinite", f"block of {a.shape[0]} frames with {n_bad} NaN/Inf samples {what}")
            if not cfg.fill_rejected:
                if seq is not None:
                    self._last_seq = int(seq)
                return None
            a = np.zeros(a.shape[0], np.float32)
        mono, channels = to_mono(a)
        if channels > 1:
            self.stats["downmixed_blocks"] += 1
        mono = np.ascontiguousarray(mono, dtype=np.float32)
        over = np.abs(mono) > 1.0
        clipped = int(np.count_nonzero(np.abs(mono) >= cfg.clip_level))
        if clipped:
            self.stats["clipped_samples"] += clipped
            if over.any():
                self.stats["over_range_samples"] += int(over.sum())
                mono = np.clip(mono, -1.0, 1.0)
            self._event("warn", "clipping", f"{clipped} clipped samples in a block of {mono.size}")
        return mono

    def _place_on_timeline(self, block: np.ndarray, sample_rate: int, t0: float | None, out: list[Frame]):
        """Fill small gaps, restart on big jumps, drop blocks wholly in the past."""
        cfg = self.config
        sr = int(sample_rate)
        dur = block.size / sr
        if t0 is None or not math.isfinite(float(t0)):
            return block
        t0 = float(t0)
        if self._next_in_t is None:
            self._t_start = t0 if self._t_start is None else self._t_start
            self._next_in_t = t0
            return block
        gap = t0 - self._next_in_t
        tol = max(cfg.gap_tolerance_s, 0.5 / sr)
        if gap > tol:
            if gap <= cfg.max_gap_fill_s:
                self.stats["gap_fill_s"] += gap
                self._event("warn", "gap", f"{gap * 1e3:.1f} ms gap before a block filled with silence")
                fill = np.zeros(int(round(gap * sr)), np.float32)
                return np.concatenate([fill, block])
            self.stats["timeline_jumps"] += 1
            self._event("warn", "timeline_jump", f"audio time jumped {gap:.3f} s ahead: timeline restarted")
            out += self._finish_utterance()
            utt = self._utt
            self._start_utterance(utt, t0)
            return block
        if t0 + dur <= self._next_in_t - tol:
            self.stats["out_of_order"] += 1
            self._event(
                "warn",
                "out_of_order",
                f"block at t0={t0:.3f} s lies before the timeline ({self._next_in_t:.3f} s): dropped",
            )
            return None
        return block

    def _accept(self, block: np.ndarray, sample_rate: int, seq: int | None) -> None:
        cfg = self.config
        sr = int(sample_rate)
        if seq is not None:
            if self._last_seq is not None and int(seq) > self._last_seq + 1:
                self.stats["seq_gaps"] += int(seq) - self._last_seq - 1
                self._event("warn", "seq_gap", f"seq jumped from {self._last_seq} to {seq}")
            self._last_seq = int(seq)
        self.stats["blocks_accepted"] += 1
        self.stats["samples_in"] += block.size
        if not self._utt_has_audio:
            self._utt_has_audio = True
            self.stats["utterances"] += 1
            if self._t_start is None:
                self._t_start = self._clock_end
            if self._next_in_t is None:
                self._next_in_t = self._t_start
        self._next_in_t += block.size / sr
        self._track_silence(block, sr)
        if self._resampler is None or self._resampler.in_rate != sr:
            tail = self._resampler.flush() if self._resampler is not None else np.zeros(0, np.float32)
            if tail.size:
                self._append(tail)
            self._resampler = StreamResampler(sr, cfg.sample_rate)
        if not self._resampler.passthrough:
            self.stats["resampled_blocks"] += 1
        self._append(self._resampler.process(block))

    def _append(self, x: np.ndarray) -> None:
        if x.size:
            self._buf = np.concatenate([self._buf, x]) if self._buf.size else x.astype(np.float32, copy=True)

    def _track_silence(self, block: np.ndarray, sr: int) -> None:
        cfg = self.config
        rms = float(np.sqrt(np.mean(block.astype(np.float64) ** 2)))
        dbfs = 20.0 * math.log10(max(rms, 1e-12))
        if dbfs < cfg.silence_dbfs:
            self._silence_run += block.size / sr
            if self._silence_run >= cfg.long_silence_s and not self._silence_reported:
                self._silence_reported = True
                self.stats["long_silence_events"] += 1
                self._event("warn", "long_silence", f"{self._silence_run:.1f} s of silence (< {cfg.silence_dbfs} dBFS)")
        else:
            self._silence_run = 0.0
            self._silence_reported = False

    def _make_frame(self, samples: np.ndarray, valid: int, last: bool) -> Frame:
        cfg = self.config
        stamp = (self._t_start or 0.0) + self._frame_index * cfg.frame_size / cfg.sample_rate
        f = Frame(samples, cfg.sample_rate, stamp, self._frame_index, self._utt, last, valid)
        self._frame_index += 1
        self._clock_end = stamp + cfg.frame_size / cfg.sample_rate
        self.stats["frames_out"] += 1
        return f

    def _emit(self) -> list[Frame]:
        n = self.config.frame_size
        k = self._buf.size // n
        if k == 0:
            return []
        frames = [self._make_frame(self._buf[i * n : (i + 1) * n].copy(), n, False) for i in range(k)]
        self._buf = self._buf[k * n :].copy()
        return frames

    def _finish_utterance(self) -> list[Frame]:
        if self._resampler is not None:
            self._append(self._resampler.flush())
        frames = self._emit()
        n = self.config.frame_size
        if self._buf.size:
            valid = self._buf.size
            padded = np.zeros(n, np.float32)
            padded[:valid] = self._buf
            self._buf = np.zeros(0, np.float32)
            frames.append(self._make_frame(padded, valid, True))
        elif frames:
            frames[-1].end_of_utterance = True
        elif self._utt_has_audio:
            # everything already went out: an empty end marker keeps the utterance boundary visible
            frames.append(self._make_frame(np.zeros(n, np.float32), 0, True))
        return frames
