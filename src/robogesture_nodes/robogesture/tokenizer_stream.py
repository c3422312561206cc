"""The tokenizer node's stream logic (ROS-free): audio blocks -> token frames, and what it reports.

:class:`TokenizerStream` feeds each :class:`~robogesture.audio.sources.AudioBlock` (from a
:class:`~robogesture.audio.source_runner.SourceRunner` thread, or from the node's topic intake in
the executor: one lock serializes them) through :class:`robogesture.audio.frontend.AudioFrontEnd`
and hands every :class:`~robogesture.audio.frontend.TokenFrame` to ``emit`` with the wall time its
audio was received. The node publishes per tokenizer frame:

- one AudioChunk (stamp = audio time of its first sample, seq = frame index in the utterance, only
  the real samples);
- one AudioTokens with the codes the frame completed (a block tokenizer: one per block, with the
  block's first frame's seq and stamps; the last frame carries the last partial block and
  ``end_of_utterance``);
- one TimeReference on /pipeline/timing (audio time of the frame's end, wall time its audio was
  received).

Bad input is handled by the chunker (its events: ``on_event`` logs them; each is counted by code,
the last warnings and errors kept) and counted on /diagnostics; it never stops the stream. The
report (:meth:`TokenizerStream.status`) is ERROR once the audio source failed, WARN when audio
chunks were rejected since the last report; ``realtime_lag_ms`` is the publish time (``clock()``)
minus the audio time of each frame's end.

Set-up: :func:`chunker_options` (the ``chunker`` section of config/audio.yaml).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from robogesture import paths
from robogesture.audio.chunker import ChunkerEvent
from robogesture.audio.frontend import AudioFrontEnd, TokenFrame
from robogesture.audio.source_runner import SourceRunner, TopicIntake
from robogesture.audio.sources import AudioBlock
from robogesture.config_files import read_mapping
from robogesture.diagnostics import ERROR, OK, WARN, SinceLastReport, Status, by_key
from robogesture.timing import summarize_ms

REJECT_COUNTERS = ("rejected_nonfinite", "out_of_order", "bad_input")  # the chunker's


def chunker_options(path: str | Path | None = None) -> dict:
    """The ``chunker`` section of config/audio.yaml, or of the file ``path``; {} when there is no such
    file. ValueError for one that cannot be read or is not a YAML mapping."""
    path = Path(path or paths.config_path("audio.yaml"))
    if not path.is_file():
        return {}
    return read_mapping(path)[0].get("chunker") or {}


class TokenizerStream:
    """The front end on a stream of audio blocks (module doc). ``emit(frame, received_wall)``
    publishes a frame; ``clock()`` (s, the stamps' clock) times the lag; ``on_event(event)`` logs a
    chunker event."""

    def __init__(
        self,
        frontend: AudioFrontEnd,
        source: str,
        emit: Callable[[TokenFrame, float], None],
        clock: Callable[[], float],
        on_event: Callable[[ChunkerEvent], None] | None = None,
    ) -> None:
        self.frontend, self.source, self.emit, self.clock, self.on_event = frontend, source, emit, clock, on_event
        tok = frontend.tokenizer
        self.frame_s = tok.frame_size / tok.sample_rate
        self.lock = threading.Lock()  # the front end is fed from the source thread or the executor
        self.frames_published = 0
        self.processing_errors = 0
        self.realtime_lag_ms: deque[float] = deque(maxlen=500)
        self.block_ms: deque[float] = deque(maxlen=200)  # wall time of process() per input block
        self.events: deque[str] = deque(maxlen=5)  # the last warnings and errors, in words
        self.event_counts: dict[str, int] = {}
        self._since = SinceLastReport("rejects")

    def process(self, block: AudioBlock, received_wall: float) -> None:
        """One block (any thread): its chunker events, then every frame it completed, emitted."""
        t = time.perf_counter()
        with self.lock:
            frames = self.frontend.push_block(block)
            for ev in self.frontend.chunker.drain_events():
                self.event_counts[ev.code] = self.event_counts.get(ev.code, 0) + 1
                if self.on_event is not None:
                    self.on_event(ev)
                if ev.level != "info":
                    self.events.append(f"{ev.code}: {ev.message}")
            for f in frames:
                self.emit(f, received_wall)
                self.frames_published += 1
                self.realtime_lag_ms.append((self.clock() - (f.stamp + self.frame_s)) * 1e3)
            self.block_ms.append((time.perf_counter() - t) * 1e3)

    def note(self, event: str) -> None:
        """Something that happened to the input before the front end (a message dropped), in words."""
        self.events.append(event)

    def processing_error(self, event: str) -> None:
        """A block the front end failed on (counted; the stream goes on)."""
        self.processing_errors += 1
        self.events.append(event)

    def status(
        self,
        intake: TopicIntake,
        runner: SourceRunner | None,
        playback=None,
        playback_error: str = "",
        delay_updates: int = 0,
    ) -> Status:
        """The report: the topic ``intake``'s counts, the source ``runner``'s state (None: the topic
        source), the speaker ``playback``'s (a SpeakerPlayback, None when off) and how often its delay
        was updated."""
        with self.lock:
            d = self.frontend.diagnostics()
            lags = list(self.realtime_lag_ms)
            blocks = list(self.block_ms)
        lag, block = summarize_ms(lags), summarize_ms(blocks)
        rejects = int(sum(d.get(k, 0) for k in REJECT_COUNTERS)) + sum(intake.rejected.values())
        state = "listening" if runner is None else runner.state
        values: dict[str, object] = {
            "source": self.source,
            "state": state,
            "tokenizer": self.frontend.tokenizer.name,
            "frames_published": self.frames_published,
            "utterances_streamed": runner.utterances if runner else 0,
            "rejected_chunks": rejects,
            **{f"rejected_{k}": v for k, v in intake.rejected.items()},
            "processing_errors": self.processing_errors,
            "joined_utterances": intake.joins,
            **{k: v for k, v in d.items() if k != "tokenizer"},
            "realtime_lag_ms_median": lag["median"],
            "realtime_lag_ms_p99": lag["p99"],
            "block_ms_median": block["median"],  # one input block through the front end and out
            "block_ms_p99": block["p99"],
            "block_ms_max": round(max(blocks), 2) if blocks else "",
            "events": by_key(self.event_counts),
            "last_event": self.events[-1] if self.events else "",
        }
        if playback is not None:
            values.update(
                playback_delay_s=playback.delay_s,
                playback_delay_updates=delay_updates,
                playback_enabled=playback.enabled,
                playback_error=playback_error,
                **{f"playback_{k}": v for k, v in playback.stats.items()},
            )
        new_rejects = self._since.update({"rejects": rejects})["rejects"]
        if runner is not None and runner.error:
            return ERROR, f"audio source failed: {runner.error}", values
        if new_rejects:
            return WARN, f"{new_rejects} audio chunk(s) rejected since the last report", values
        return OK, f"{self.source}: {state}", values
