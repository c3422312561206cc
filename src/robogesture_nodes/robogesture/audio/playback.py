"""Optional speaker playback, delayed by the playout delay so speech and gesture stay in sync.

A motion frame for audio time ``t`` is commanded at ``t + playout_delay``; ``SpeakerPlayback``
plays the audio sample of time ``t`` at the same moment. Audio times are on ``clock()``'s time
base plus ``origin`` (set ``origin`` to ``clock()`` at the start when stamps count from 0).

The output device is optional: when none exists (or PortAudio cannot open it), ``start()``
returns False, ``error`` says why, and ``play()`` just counts what it would have played.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from .resample import StreamResampler


class SpeakerPlayback:
    def __init__(
        self,
        delay_s: float,
        sample_rate: int = 16000,
        device: str | int | None = None,
        clock: Callable[[], float] = time.time,
        origin: float = 0.0,
        block_size: int = 320,
        resync_s: float = 0.05,
        latency: str | float = "high",
    ) -> None:
        if delay_s < 0:
            raise ValueError("playout delay must be >= 0")
        self.delay_s, self.sample_rate, self.device = float(delay_s), int(sample_rate), device
        self.clock, self.origin, self.block_size, self.resync_s = clock, float(origin), int(block_size), resync_s
        self.latency = latency
        self.enabled = False
        self.error: str | None = None
        self._segments: deque[tuple[int, np.ndarray]] = deque()  # (wall sample index, samples)
        self._lock = threading.Lock()
        self._cursor: int | None = None
        self._stream = None
        self._resamplers: dict[int, StreamResampler] = {}
        self.stats = {"played_samples": 0, "late_samples": 0, "skipped_samples": 0, "underflows": 0}

    def start(self) -> bool:
        """Open the output device; False (with ``error`` set) when there is none."""
        try:
            import sounddevice as sd

            self._stream = sd.OutputStream(
                device=self.device,
                samplerate=self.sample_rate,
                channels=1,
                dtype="float32",
                blocksize=self.block_size,
                latency=self.latency,
                callback=self._callback,
            )
            self._stream.start()
        except Exception as exc:  # noqa: BLE001 - PortAudio raises several types; all mean "no speaker"
            self._stream = None
            self.enabled = False
            self.error = f"speaker playback disabled: {type(exc).__name__}: {exc}"
            return False
        self.enabled = True
        self.error = None
        return True

    def play(self, samples: np.ndarray, stamp: float, sample_rate: int | None = None) -> None:
        """Schedule mono ``samples`` whose first sample has audio time ``stamp``."""
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        sr = int(sample_rate or self.sample_rate)
        if sr != self.sample_rate:
            rs = self._resamplers.setdefault(sr, StreamResampler(sr, self.sample_rate))
            x = rs.process(x)
        if not self.enabled:
            self.stats["skipped_samples"] += x.size
            return
        x = np.nan_to_num(np.clip(x, -1.0, 1.0))
        start = int(round((self.origin + stamp + self.delay_s) * self.sample_rate))
        with self._lock:
            self._segments.append((start, x))

    def _callback(self, outdata, frames, time_info, status) -> None:
        out = outdata[:, 0]
        out.fill(0.0)
        if status.output_underflow:
            self.stats["underflows"] += 1
        try:  # the first sample of this buffer leaves the DAC this much later
            latency = max(0.0, float(time_info.outputBufferDacTime - time_info.currentTime))
        except (AttributeError, TypeError):
            latency = 0.0
        if latency > 1.0:  # some host APIs report times on another base: ignore them
            latency = 0.0
        now = int(round((self.clock() + latency) * self.sample_rate))
        with self._lock:
            if self._cursor is None or abs(self._cursor - now) > self.resync_s * self.sample_rate:
                self._cursor = now
            lo, hi = self._cursor, self._cursor + frames
            while self._segments:
                start, seg = self._segments[0]
                end = start + seg.size
                if end <= lo:  # wholly in the past
                    self.stats["late_samples"] += seg.size
                    self._segments.popleft()
                    continue
                if start >= hi:
                    break
                a, b = max(start, lo), min(end, hi)
                if start < lo:
                    self.stats["late_samples"] += lo - start
                out[a - lo : b - lo] = seg[a - start : b - start]
                self.stats["played_samples"] += b - a
                if end <= hi:
                    self._segments.popleft()
                else:
                    self._segments[0] = (hi, seg[hi - start :])
                    break
            self._cursor = hi

    @property
    def pending_s(self) -> float:
        with self._lock:
            return sum(s.size for _, s in self._segments) / self.sample_rate

    def close(self) -> None:
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            except Exception:  # noqa: BLE001 - closing a dead stream
                pass
            self._stream = None
        self.enabled = False
