"""An audio source run in a thread of its own, into a node's stage (ROS-free).

The tokenizer and the listener node both stream audio from files (one utterance each), from text
through TTS, or from a microphone; :class:`SourceRunner` does it for both. The node passes its
clocks (:class:`SourceClock`: its ROS clock for the audio timeline), a sink that takes each
:class:`~robogesture.audio.sources.AudioBlock` with the wall time it was received, and a logger
(rclpy's or Python's: ``info`` / ``warning`` / ``error``). The rules:

- **Start.** A list of utterances first waits ``start_delay`` on the clock, then until
  ``subscribers()`` reports ``wait_for_subscribers`` consumers, at most ``wait_timeout`` s on the
  monotonic clock (wall time: the ROS clock may be paused); after that it warns and streams
  anyway. A live source (a microphone) starts at once.
- **Timeline.** Every block is stamped on the clock. The first utterance starts at the clock's time
  when its first block is ready (TTS synthesis happens before that), each next one
  ``utterance_gap`` after the previous one's last sample; with ``realtime`` not before the clock
  reaches that time, without it the timeline runs ahead of the clock. An utterance without audio
  is skipped. A live source stamps its own blocks.
- **Pacing.** With ``realtime`` a block goes to the sink when the clock reaches the audio time of
  its last sample, as a microphone would deliver it; without, at once (tests, offline runs).
- **Ids.** Utterance ``k`` (counted from 0 over the utterances streamed) of a source named ``n`` is
  ``n#k``; a live source's blocks keep the id it gives them.
- **End.** After the last utterance the state is ``done``; a live source streams until it ends or
  is stopped. :meth:`SourceRunner.stop` ends any wait at once; no block reaches the sink after it.
- **Errors.** A live source that cannot start (no such device), or an exception from a source or
  from the sink, ends the stream: state ``error``, :attr:`SourceRunner.error` says why, and it is
  logged. Nothing is raised: the node stays up and reports it on /diagnostics.

:class:`TopicIntake` is the part of the topic source both nodes share: the checks and the timeline
of audio chunks that arrive as messages (their own stamps kept). :func:`source_utterances` and
:func:`microphone` make a node's sources from its parameters.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from ..params import string_list
from ..utterance import JoinNamer
from .chunker import message_problem
from .sources import AudioBlock, AudioSource, FileSource, MicrophoneSource, TtsSource

Sink = Callable[[AudioBlock, float], None]  # (block on the audio timeline, wall time it was received)
POLL_S = 0.05  # the longest single wait: the clock is read again after it (a ROS clock may jump)
STATES = ("waiting", "streaming", "done", "error")


class _Quiet:
    """The logger of a runner given none."""

    def info(self, message: str) -> None: ...

    def warning(self, message: str) -> None: ...

    def error(self, message: str) -> None: ...


class SourceClock:
    """The clocks a runner reads and how it waits. Real time here; a test passes a simulated one.

    ``now``: the audio timeline's clock (a node's ROS clock); :meth:`monotonic` times the wait for
    subscribers; :meth:`wall` is the receive time handed to the sink (/pipeline/timing).
    """

    def __init__(self, now: Callable[[], float] = time.time) -> None:
        self._now = now

    def now(self) -> float:
        return self._now()

    def monotonic(self) -> float:
        return time.monotonic()

    def wall(self) -> float:
        return time.time()

    def wait(self, stop: threading.Event, seconds: float) -> bool:
        """Wait ``seconds`` or until ``stop`` is set; True when it is set."""
        return stop.wait(seconds)


def file_utterances(paths: Sequence[str], block_s: float) -> list[tuple[str, AudioSource]]:
    """One utterance per audio file, named after its stem. No file, or a missing or unreadable one,
    raises ValueError now (a configuration error), not once streaming has started."""
    if not paths:
        raise ValueError("no audio file given")
    out = []
    for path in paths:
        try:
            out.append((Path(path).stem, FileSource(path, block_s=block_s)))
        except (FileNotFoundError, ValueError) as exc:
            raise ValueError(str(exc)) from None
    return out


def tts_utterances(
    texts: Sequence[str], engine: str, voice: str | None, block_s: float
) -> list[tuple[str, AudioSource]]:
    """One utterance per non-blank text, spoken when its turn comes (named ``tts``); ValueError if none."""
    out = [("tts", TtsSource([t], engine=engine, voice=voice, block_s=block_s)) for t in texts if t.strip()]
    if not out:
        raise ValueError("no text given")
    return out


def source_utterances(
    source: str,
    audio_path: str | Sequence[str],
    text: str | Sequence[str] = "",
    engine: str = "",
    voice: str = "",
    block_s: float = 0.02,
) -> list[tuple[str, AudioSource]]:
    """The utterances of a node's ``source`` parameter: file, one per ``audio_path``; tts, one per
    ``text`` (``engine``, ``voice``: '' = the default one); none for a live or topic source. A
    missing file or no text raises ValueError naming the parameter, now: a configuration error
    (exit 2), not a runtime one."""
    try:
        if source == "file":
            return file_utterances(string_list(audio_path), block_s)
        if source == "tts":
            return tts_utterances(string_list(text), engine, voice or None, block_s)
    except ValueError as exc:
        raise ValueError(f"parameter {'audio_path' if source == 'file' else 'text'}: {exc}") from None
    return []


def microphone(
    source: str,
    device: str,
    sample_rate: int,
    channels: int,
    block_size: int,
    now: Callable[[], float],
    utterance_id: str,
) -> MicrophoneSource | None:
    """A node's microphone (``device`` '': the default input) when its ``source`` is mic, else None;
    its blocks are stamped on ``now`` (the node's ROS clock) under ``utterance_id``."""
    if source != "mic":
        return None
    return MicrophoneSource(device or None, sample_rate, channels, block_size, clock=now, utterance_id=utterance_id)


class SourceRunner:
    """Streams ``utterances`` (``(name, source)`` pairs, each source's blocks stamped from 0) or one
    ``live`` source into ``sink`` by the rules of the module doc, in a thread :meth:`start` starts
    (or in the caller's, :meth:`run`).

    ``state`` is one of :data:`STATES`; ``utterances`` counts the utterances streamed so far and
    ``t0`` is the clock time the first one started at (0 until then).
    """

    def __init__(
        self,
        sink: Sink,
        clock: SourceClock,
        *,
        utterances: Sequence[tuple[str, AudioSource]] = (),
        live: AudioSource | None = None,
        realtime: bool = True,
        start_delay: float = 0.0,
        utterance_gap: float = 0.5,
        wait_for_subscribers: int = 0,
        wait_timeout: float = 10.0,
        subscribers: Callable[[], int] | None = None,
        topic: str = "the output",
        logger=None,
    ) -> None:
        if (live is None) == (not utterances):
            raise ValueError("SourceRunner needs either utterances or a live source")
        if start_delay < 0 or utterance_gap < 0 or wait_timeout < 0 or wait_for_subscribers < 0:
            raise ValueError("start_delay, utterance_gap, wait_timeout and wait_for_subscribers must be >= 0")
        if wait_for_subscribers and subscribers is None:
            raise ValueError("wait_for_subscribers needs subscribers()")
        self.sink, self.clock, self.live = sink, clock, live
        self.sources = list(utterances)
        self.realtime, self.start_delay, self.utterance_gap = realtime, start_delay, utterance_gap
        self.wait_for_subscribers, self.wait_timeout = wait_for_subscribers, wait_timeout
        # each severity from a call site of its own: rclpy refuses two severities at one site
        self.subscribers, self.topic, self.logger = subscribers, topic, logger or _Quiet()
        self.state = "waiting"
        self.error = ""
        self.utterances = 0
        self.t0 = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ control
    def start(self, name: str = "audio-source") -> SourceRunner:
        self._thread = threading.Thread(target=self.run, name=name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """End the stream: every wait returns, a live source is closed, the thread joined."""
        self._stop.set()
        if self.live is not None:
            self.live.close()
        self.join(timeout)

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the thread to end; True when it has (or never ran). From the thread itself (a
        sink that stops the stream): False at once."""
        if self._thread is None:
            return True
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)
        return not self._thread.is_alive()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def run(self) -> None:
        """Stream until the end, an error or :meth:`stop` (never raises)."""
        try:
            if self.live is not None:
                self._run_live()
            else:
                self._run_utterances()
        except Exception as exc:  # noqa: BLE001 - reported (state, error, log); the node stays up
            self._fail(f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------ internals
    def _fail(self, why: str) -> None:
        self.state, self.error = "error", why
        self.logger.error(f"audio source failed: {why}")

    def _sleep_until(self, t: float) -> bool:
        """Wait until the clock reaches ``t``; False when stopped first."""
        while not self._stop.is_set():
            remaining = t - self.clock.now()
            if remaining <= 0:
                return True
            self.clock.wait(self._stop, min(remaining, POLL_S))
        return False

    def _wait_to_start(self) -> bool:
        if not self._sleep_until(self.clock.now() + self.start_delay):
            return False
        if self.wait_for_subscribers > 0:
            deadline = self.clock.monotonic() + self.wait_timeout
            while (n := self.subscribers()) < self.wait_for_subscribers:
                if self.clock.monotonic() > deadline:
                    self.logger.warning(
                        f"only {n} subscriber(s) on {self.topic} after {self.wait_timeout:g} s "
                        f"(wanted {self.wait_for_subscribers}): streaming anyway"
                    )
                    break
                if self.clock.wait(self._stop, POLL_S):
                    return False
        return not self._stop.is_set()

    def _run_utterances(self) -> None:
        if not self._wait_to_start():
            return
        self.state = "streaming"
        next_start: float | None = None
        for name, source in self.sources:
            blocks: Iterator[AudioBlock] = iter(source)
            first = next(blocks, None)  # TTS: the synthesis happens here, before the timeline starts
            if first is None:
                continue
            now = self.clock.now()
            if next_start is None:
                t0 = self.t0 = now
            else:  # realtime: not before the gap has passed; otherwise the timeline runs ahead
                t0 = max(now, next_start) if self.realtime else next_start
            uid = f"{name}#{self.utterances}"
            self.utterances += 1
            end = t0
            for b in itertools.chain([first], blocks):
                b = AudioBlock(b.samples, b.sample_rate, t0 + b.t0, b.seq, uid, b.end_of_utterance)
                end = b.t0 + len(b.samples) / b.sample_rate
                if self.realtime and not self._sleep_until(end):
                    return
                if self._stop.is_set():
                    return
                self.sink(b, self.clock.wall())
            next_start = end + self.utterance_gap
        self.state = "done"
        self.logger.info(f"end of the audio: {self.utterances} utterance(s) streamed")

    def _run_live(self) -> None:
        try:
            self.live.start()
        except Exception as exc:  # noqa: BLE001 - no device: reported, not fatal
            self.state, self.error = "error", str(exc)
            self.logger.error(self.error)
            return
        self.state = "streaming"
        self.utterances = 1
        self.t0 = self.clock.now()
        for block in self.live.blocks():
            if self._stop.is_set():
                break
            self.sink(block, self.clock.wall())


class ChunkRejected(ValueError):
    """An audio message dropped before any copy: ``reason`` (sample_rate | too_long) is the counter's key."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


class TopicIntake:
    """Audio chunks received as messages on a topic (AudioChunk: stamp, seq, utterance id, samples).

    :meth:`admit` first drops a message with a sample rate outside 8-96 kHz or more than
    ``max_chunk_s`` of audio (:func:`robogesture.audio.chunker.message_problem`; counted in
    ``rejected``), then places it on the timeline: a stamped chunk keeps its stamp; an unstamped one
    (stamp <= 0) continues the timeline of the utterance in progress (``None``: the consumer goes on
    where that utterance's last chunk ended) or, the first of an utterance, starts it at ``now()``.
    With ``join`` the first utterance met in flight goes on under a new id
    (:class:`robogesture.utterance.JoinNamer`).
    """

    def __init__(self, now: Callable[[], float], max_chunk_s: float, join: bool = False) -> None:
        if not (math.isfinite(max_chunk_s) and max_chunk_s > 0):
            raise ValueError(f"max_chunk_s must be > 0, got {max_chunk_s}")
        self.now, self.max_chunk_s = now, max_chunk_s
        self.joiner = JoinNamer() if join else None
        self.rejected = {"sample_rate": 0, "too_long": 0}
        self._utterance: str | None = None  # the utterance in progress

    @property
    def joins(self) -> int:
        return self.joiner.joins if self.joiner is not None else 0

    def admit(
        self, n_samples: int, sample_rate, utterance_id: str, seq: int, stamp: float, end_of_utterance: bool
    ) -> tuple[str, float | None]:
        """``(utterance id to use, audio time of the first sample or None)``, or :class:`ChunkRejected`."""
        problem = message_problem(n_samples, sample_rate, self.max_chunk_s)
        if problem is not None:  # the stream's state is untouched
            self.rejected[problem[0]] += 1
            raise ChunkRejected(*problem)
        uid = self.joiner.name(utterance_id, seq) if self.joiner is not None else utterance_id
        t0 = stamp if stamp > 0 else (None if uid == self._utterance else self.now())
        self._utterance = None if end_of_utterance else uid
        return uid, t0
