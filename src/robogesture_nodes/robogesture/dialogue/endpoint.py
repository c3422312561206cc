"""Energy-based voice-activity endpointing: a stream of audio in, one segment per utterance out.

The paper's ASR closes a user query after ``T_idle`` of silence (0.5 s). :class:`Endpointer`
does that on the audio timeline: every ``frame_s`` frame gets an energy in dBFS; a frame is voiced
when it is ``margin_db`` above the tracked noise floor AND above ``min_dbfs``. ``onset_s`` of
consecutive voiced frames open an utterance (with ``preroll_s`` of audio before them); it closes
when ``idle_s`` of audio passed without a voiced frame (reason ``idle``), when it reaches
``max_utterance_s`` (``max_length``) or when the stream ends (``flush``). Utterances with less than
``min_speech_s`` of voiced audio are dropped (a click, a cough) and counted.

**Speculative segments** (``speculate_s`` > 0, the paper's ``max(ASR, T_idle)``): once ``speculate_s``
of silence followed the last voiced frame (less than ``idle_s``), the utterance so far comes out
once as a segment with reason ``speculative`` (the utterance goes on), so the recognizer can work
during the rest of ``T_idle``. If the utterance then ends at ``idle_s`` with no voiced frame in
between, its final segment has the same ``t_speech_start`` and ``t_speech_end``
(:meth:`Segment.key`) and the listener uses the speculative transcript; if speech resumed, the
speculation is wasted (a new pause speculates again). Speculative segments are not counted as
segments.

The noise floor follows quiet frames quickly and loud ones slowly, so a steady background noise
stops counting as speech within a few seconds; what still gets through is judged by the
recognizer (its own Silero VAD and confidence, :mod:`robogesture.dialogue.asr`).
Everything is numpy; times are seconds on the caller's clock (the stamp of the first sample).
:class:`StreamEndpointer` feeds it blocks as a source delivers them (any rate, stamped or not).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robogesture.audio.resample import StreamResampler, to_float32, to_mono


@dataclass
class EndpointConfig:
    sample_rate: int = 16000
    frame_s: float = 0.02
    idle_s: float = 0.5  # T_idle: silence that ends an utterance
    onset_s: float = 0.06  # voiced audio that starts one
    min_speech_s: float = 0.25  # voiced audio an utterance needs to be kept
    max_utterance_s: float = 15.0
    preroll_s: float = 0.2  # audio kept before the onset
    speculate_s: float = 0.0  # silence after which the utterance so far is offered to the recognizer (0 = off)
    margin_db: float = 12.0  # above the noise floor
    min_dbfs: float = -45.0  # absolute floor for "voiced"
    initial_noise_dbfs: float = -70.0
    noise_fall: float = 0.2  # per-frame smoothing toward a quieter frame
    noise_rise: float = 0.004  # ... toward a louder one (slow: speech must not raise it much)

    def __post_init__(self) -> None:
        if self.sample_rate <= 0 or self.frame_s <= 0:
            raise ValueError("EndpointConfig: sample_rate and frame_s must be positive")
        if not 0 <= self.speculate_s < self.idle_s:
            raise ValueError(f"EndpointConfig: speculate_s ({self.speculate_s}) must be in [0, idle_s)")
        if self.idle_s < self.frame_s:
            raise ValueError(f"EndpointConfig: idle_s ({self.idle_s}) must be at least one frame ({self.frame_s})")
        if self.max_utterance_s <= self.min_speech_s:
            raise ValueError("EndpointConfig: max_utterance_s must exceed min_speech_s")


@dataclass
class Segment:
    """One endpointed utterance."""

    samples: np.ndarray  # float32 mono at the config's rate (preroll + speech + trailing idle)
    t_start: float  # audio time of samples[0]
    t_speech_start: float  # first voiced frame
    t_speech_end: float  # end of the last voiced frame: "the end of the user's speech"
    t_endpoint: float  # audio time at which the endpoint was decided (t_speech_end + idle_s for "idle")
    voiced_s: float
    reason: str  # idle | max_length | flush
    peak_dbfs: float
    sample_rate: int = 16000

    @property
    def seconds(self) -> float:
        return self.samples.size / float(self.sample_rate)

    @property
    def key(self) -> tuple[float, float]:
        """What a speculative segment and the final one of the same speech share."""
        return (round(self.t_speech_start, 4), round(self.t_speech_end, 4))


class Endpointer:
    """Feed blocks with :meth:`push`; finished utterances come back as :class:`Segment` lists."""

    def __init__(self, config: EndpointConfig | None = None) -> None:
        self.config = cfg = config or EndpointConfig()
        self.frame = max(1, int(round(cfg.frame_s * cfg.sample_rate)))
        self._frame_s = self.frame / cfg.sample_rate
        self.noise_dbfs = cfg.initial_noise_dbfs
        self.stats = dict.fromkeys(("segments", "dropped_short", "max_length_cuts", "rejected_blocks", "frames"), 0)
        self._pending = np.zeros(0, np.float32)
        self._t_pending: float | None = None  # audio time of _pending[0]
        self._history: list[np.ndarray] = []  # preroll frames while idle
        self._reset_utterance()

    # ------------------------------------------------------------------ public
    def push(self, samples: np.ndarray, t0: float | None = None) -> list[Segment]:
        """Add mono float samples at the config's rate whose first sample has audio time ``t0``.

        ``t0=None`` continues the timeline; a ``t0`` more than a frame off the timeline ends the
        utterance in progress (as :meth:`flush`) and restarts the timeline there. Non-finite or
        non-1-D input is rejected (counted) and leaves the state as it was.
        """
        x = np.asarray(samples, dtype=np.float32)
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            self.stats["rejected_blocks"] += 1
            return []
        out: list[Segment] = []
        given = t0 is not None and math.isfinite(t0)
        if self._t_pending is not None and given:
            expected = self._t_pending + self._pending.size / self.config.sample_rate
            if abs(float(t0) - expected) > self._frame_s:  # the timeline jumped: what was said has ended
                out += self.flush()
        if self._t_pending is None:
            self._t_pending = float(t0) if given else 0.0
        self._pending = np.concatenate([self._pending, x]) if self._pending.size else x.copy()
        n = self._pending.size // self.frame
        for k in range(n):
            f = self._pending[k * self.frame : (k + 1) * self.frame]
            seg = self._frame(f, self._t_pending + k * self._frame_s)
            if seg is not None:
                out.append(seg)
        if n:
            self._pending = self._pending[n * self.frame :].copy()
            self._t_pending += n * self._frame_s
        return out

    def flush(self) -> list[Segment]:
        """End of stream: the utterance in progress (if long enough) comes out with reason ``flush``."""
        out: list[Segment] = []
        if self._pending.size and self._t_pending is not None:
            f = np.pad(self._pending, (0, self.frame - self._pending.size))
            seg = self._frame(f, self._t_pending)
            if seg is not None:
                out.append(seg)
        self._pending = np.zeros(0, np.float32)
        self._t_pending = None
        if self._in_speech:
            seg = self._close("flush", self._t_last_end)
            if seg is not None:
                out.append(seg)
        self._history = []
        return out

    @property
    def in_speech(self) -> bool:
        return self._in_speech

    # ------------------------------------------------------------------ internals
    def _reset_utterance(self) -> None:
        self._in_speech = False
        self._run = 0  # consecutive voiced frames while idle
        self._frames: list[np.ndarray] = []
        self._t_utt_start = 0.0
        self._t_speech_start = 0.0
        self._t_last_voiced_end = 0.0
        self._voiced = 0
        self._peak = -120.0
        self._t_last_end = 0.0
        self._speculated = False  # this pause was offered to the recognizer already

    def _frame(self, f: np.ndarray, t: float) -> Segment | None:
        cfg = self.config
        self.stats["frames"] += 1
        e = 10.0 * math.log10(float(np.mean(f.astype(np.float64) ** 2)) + 1e-12)
        voiced = e > max(self.noise_dbfs + cfg.margin_db, cfg.min_dbfs)
        rate = cfg.noise_fall if e < self.noise_dbfs else cfg.noise_rise * (0.5 if self._in_speech else 1.0)
        self.noise_dbfs += rate * (e - self.noise_dbfs)
        t_end = t + self._frame_s
        self._t_last_end = t_end
        if not self._in_speech:
            self._history.append(f)
            self._run = self._run + 1 if voiced else 0
            keep = int(round(cfg.preroll_s / self._frame_s)) + self._run
            del self._history[: max(0, len(self._history) - keep)]
            if self._run * self._frame_s >= cfg.onset_s - 1e-9:
                self._in_speech = True
                self._frames = list(self._history)
                self._history = []
                self._t_utt_start = t_end - len(self._frames) * self._frame_s
                self._t_speech_start = t_end - self._run * self._frame_s
                self._voiced = self._run
                self._t_last_voiced_end = t_end
                self._peak = e
            return None
        self._frames.append(f)
        if voiced:
            self._voiced += 1
            self._t_last_voiced_end = t_end
            self._peak = max(self._peak, e)
            self._speculated = False
        if t_end - self._t_last_voiced_end >= cfg.idle_s - 1e-9:
            return self._close("idle", t_end)
        if (
            cfg.speculate_s > 0
            and not self._speculated
            and t_end - self._t_last_voiced_end >= cfg.speculate_s - 1e-9
            and self._voiced * self._frame_s >= cfg.min_speech_s - 1e-9
        ):
            self._speculated = True
            return self._segment("speculative", t_end)
        if t_end - self._t_utt_start >= cfg.max_utterance_s - 1e-9:
            self.stats["max_length_cuts"] += 1
            return self._close("max_length", t_end)
        return None

    def _segment(self, reason: str, t_decided: float) -> Segment:
        return Segment(
            np.concatenate(self._frames).astype(np.float32) if self._frames else np.zeros(0, np.float32),
            self._t_utt_start,
            self._t_speech_start,
            self._t_last_voiced_end,
            t_decided,
            self._voiced * self._frame_s,
            reason,
            self._peak,
            self.config.sample_rate,
        )

    def _close(self, reason: str, t_decided: float) -> Segment | None:
        cfg = self.config
        seg = self._segment(reason, t_decided)
        voiced_s = seg.voiced_s
        self._reset_utterance()
        if voiced_s < cfg.min_speech_s - 1e-9:
            self.stats["dropped_short"] += 1
            return None
        self.stats["segments"] += 1
        return seg


class StreamEndpointer:
    """The :class:`Endpointer` on audio blocks as a source delivers them (the listener node's intake).

    - A block is mixed to mono and resampled to the endpointer's rate (one streaming resampler,
      restarted when the input rate changes or the timeline jumps).
    - Its ``t0`` places it on the timeline; ``None`` continues where the previous block ended (the
      first block: ``now()``). A ``t0`` more than ``max_jump_s`` off that ends the utterance in
      progress: a new stretch of audio, not a continuation of what was being said.
    - A block with NaN/Inf is ignored (counted in ``rejected``); one that ``muted(t0)`` says not to
      listen to (the robot's own voice playing) becomes silence of its length (counted in ``muted``),
      so the timeline goes on.
    - ``final`` (the stream ended: end of a file or of a topic's utterance) closes the utterance in
      progress and ends the timeline.

    Not thread-safe: a node feeding it from two threads holds a lock.
    """

    def __init__(
        self,
        endpointer: Endpointer,
        now: Callable[[], float],
        muted: Callable[[float], bool] | None = None,
        max_jump_s: float = 0.25,
    ) -> None:
        self.endpointer, self.now, self.muted, self.max_jump_s = endpointer, now, muted, max_jump_s
        self.rate = endpointer.config.sample_rate
        self.rejected = 0  # blocks with NaN/Inf
        self.muted_blocks = 0
        self._resampler: StreamResampler | None = None
        self._next_t: float | None = None  # audio time of the next sample (continuing timelines)

    def push(self, samples, sample_rate: int, t0: float | None, final: bool = False) -> list[Segment]:
        """The utterances this block completed (``samples``: float, any rate, mono or (n, channels))."""
        x, _ = to_mono(to_float32(np.asarray(samples)))
        if x.size and not np.all(np.isfinite(x)):
            self.rejected += 1
            x = np.zeros(0, np.float32)
        segs: list[Segment] = []
        if t0 is not None and self._next_t is not None and abs(t0 - self._next_t) > self.max_jump_s:
            segs += self.endpointer.flush()  # a jump in the timeline ends what was being said
            self._resampler = None
        if int(sample_rate) != self.rate:
            if self._resampler is None or self._resampler.in_rate != int(sample_rate):
                self._resampler = StreamResampler(int(sample_rate), self.rate)
            x = self._resampler.process(x)
        if t0 is None:
            t0 = self._next_t if self._next_t is not None else self.now()
        if x.size:
            if self.muted is not None and self.muted(t0):
                self.muted_blocks += 1
                x = np.zeros_like(x)  # keeps the timeline; the robot's own voice is not a user
            segs += self.endpointer.push(x, t0)
        self._next_t = t0 + x.size / self.rate
        if final:
            segs += self.endpointer.flush()
            self._next_t = None
        return segs
